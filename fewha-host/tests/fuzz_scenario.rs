//! The host fuzzed like the core: a scenario file with one value mutated (to 0, negative,
//! NaN, infinite, huge, the wrong type, a list of the wrong length, or removed, sections
//! included) goes through `simulate --steps 3`, `footprint`, `bench --steps 2` and
//! `reconstruct`; each ends in a successful run or a named error (exit code 0, 1 or 2),
//! never a panic (101) or an abort (a signal).

mod common;

use proptest::prelude::*;
use std::path::PathBuf;
use std::process::Command;
use toml::Value;

/// Every value of the table (leaves and sub-tables), as paths of keys and array indices.
fn paths(value: &Value, prefix: &mut Vec<Key>, out: &mut Vec<Vec<Key>>) {
    match value {
        Value::Table(table) => {
            for (k, v) in table {
                prefix.push(Key::Name(k.clone()));
                out.push(prefix.clone());
                paths(v, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(items) if items.iter().all(|i| i.is_table()) => {
            for (i, v) in items.iter().enumerate() {
                prefix.push(Key::Index(i));
                paths(v, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug)]
enum Key {
    Name(String),
    Index(usize),
}

/// The replacements tried; `None` removes the key.
fn mutation(kind: usize) -> Option<Value> {
    Some(match kind {
        0 => Value::Float(0.0),
        1 => Value::Float(-1.0),
        2 => Value::Float(f64::NAN),
        3 => Value::Float(f64::INFINITY),
        4 => Value::Float(-f64::INFINITY),
        5 => Value::Float(1e300),
        6 => Value::Integer(0),
        7 => Value::Integer(-1),
        8 => Value::Integer(i64::MAX),
        9 => Value::Integer(1 << 40),
        10 => Value::String("x".into()),
        11 => Value::Boolean(true),
        12 => Value::Array(Vec::new()),
        13 => Value::Array(vec![Value::Float(1.0), Value::Float(2.0), Value::Float(3.0)]),
        14 => Value::Array(vec![Value::Float(f64::NAN), Value::Float(0.0)]),
        _ => return None,
    })
}

const MUTATIONS: usize = 16;

fn apply(doc: &mut Value, path: &[Key], replacement: Option<Value>) {
    let (last, parents) = path.split_last().expect("non-empty path");
    let mut at = doc;
    for key in parents {
        at = match key {
            Key::Name(k) => &mut at[k.as_str()],
            Key::Index(i) => &mut at[*i],
        };
    }
    if let (Key::Name(k), Value::Table(table)) = (last, at) {
        match replacement {
            Some(v) => {
                table.insert(k.clone(), v);
            }
            None => {
                table.remove(k);
            }
        }
    }
}

fn fixture() -> (String, Vec<Vec<Key>>, PathBuf) {
    let text = fewha_host::files::scenario::to_toml(&fewha_host::presets::scenario("ltao-small").expect("preset"));
    let doc: Value = toml::from_str(&text).expect("the preset parses");
    let mut all = Vec::new();
    paths(&doc, &mut Vec::new(), &mut all);
    let dir = std::env::temp_dir().join(format!("fewha-fuzz-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    (text, all, dir)
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fewha")).args(args).output().expect("run fewha")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 192, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn a_mutated_scenario_gives_a_run_or_a_named_error(pick in any::<prop::sample::Index>(), kind in 0..MUTATIONS, case in any::<u32>()) {
        let (text, all, dir) = fixture();
        let path = &all[pick.index(all.len())];
        let mut doc: Value = toml::from_str(&text).expect("parses");
        apply(&mut doc, path, mutation(kind));
        let mutated = toml::to_string(&doc).unwrap_or_else(|_| String::from("not = [valid"));
        let config = dir.join(format!("case-{case}.toml"));
        std::fs::write(&config, &mutated).expect("write");
        let slopes = dir.join(format!("slopes-{case}.npy"));
        let n = fewha_host::presets::scenario("ltao-small").expect("preset").reconstructor.config().slope_len();
        std::fs::write(&slopes, common::npy("<f4", n, &vec![0u8; 4 * n])).expect("write slopes");
        let out = dir.join(format!("out-{case}.fits"));
        let c = config.to_str().expect("utf-8");
        let commands: [Vec<&str>; 4] = [
            vec!["simulate", "--config", c, "--steps", "3"],
            vec!["footprint", "--config", c],
            vec!["bench", "--config", c, "--steps", "2", "--warmup", "0"],
            vec!["reconstruct", "--config", c, "--slopes", slopes.to_str().expect("utf-8"), "--out", out.to_str().expect("utf-8")],
        ];
        for args in &commands {
            let o = run(args);
            let stderr = String::from_utf8_lossy(&o.stderr);
            if std::env::var_os("FEWHA_FUZZ_VERBOSE").is_some() { eprintln!("{} {:?} -> {:?}: {}", args[0], path.last(), o.status.code(), stderr.lines().last().unwrap_or("")); }
            prop_assert!(
                matches!(o.status.code(), Some(0..=2)),
                "{args:?} on {path:?} = {:?}: exit {:?}\n{stderr}", mutation(kind), o.status.code()
            );
            prop_assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
            if o.status.code() != Some(0) {
                prop_assert!(stderr.starts_with("fewha: ") || stderr.starts_with("error: "), "{args:?}: unnamed error: {stderr}");
            }
        }
        let _ = std::fs::remove_file(&config);
        let _ = std::fs::remove_file(&slopes);
        let _ = std::fs::remove_file(&out);
    }
}
