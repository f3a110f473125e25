//! The scenario file's error messages (issue 30, classes 7-11): every key of a scenario set
//! out of range in the TOML text is refused naming exactly that key as the file writes it
//! (tables counted from 1), the value in the key's unit and the accepted range; through the
//! CLI the same message comes with exit code 2.

use fewha_host::files::scenario::{from_toml, to_toml};
use fewha_host::files::Problem;
use fewha_host::presets::scenario;
use std::process::Command;
use toml::Value;

/// The key as the scenario file writes it, for a path of names and 0-based array indices.
fn written(path: &[Step]) -> String {
    let mut key = String::new();
    for step in path {
        match step {
            Step::Name(n) if key.is_empty() => key.push_str(n),
            Step::Name(n) => {
                key.push('.');
                key.push_str(n);
            }
            Step::Index(i) => key.push_str(&format!("[{}]", i + 1)),
        }
    }
    key
}

#[derive(Clone, Debug)]
enum Step {
    Name(String),
    Index(usize),
}

/// Every leaf of the document: its path and value (arrays of tables are walked into).
fn leaves(value: &Value, prefix: &mut Vec<Step>, out: &mut Vec<(Vec<Step>, Value)>) {
    match value {
        Value::Table(t) => {
            for (k, v) in t {
                prefix.push(Step::Name(k.clone()));
                leaves(v, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(items) if items.iter().all(Value::is_table) && !items.is_empty() => {
            for (i, v) in items.iter().enumerate() {
                prefix.push(Step::Index(i));
                leaves(v, prefix, out);
                prefix.pop();
            }
        }
        other => out.push((prefix.clone(), other.clone())),
    }
}

fn at<'a>(doc: &'a mut Value, path: &[Step]) -> &'a mut Value {
    path.iter().fold(doc, |v, step| match step {
        Step::Name(n) => &mut v[n.as_str()],
        Step::Index(i) => &mut v[*i],
    })
}

/// The out-of-range replacement of a leaf and the key the error must name; `None` for leaves
/// with no out-of-range value (strings, booleans).
fn out_of_range(path: &[Step], value: &Value, float: f64) -> Option<(Value, String)> {
    let key = written(path);
    let name = key.rsplit('.').next().unwrap_or_default().to_string();
    match value {
        // The true atmosphere's fractions must sum to 1: the sum is refused first.
        Value::Float(_) if name == "fraction" => Some((Value::Float(float), "simulation.atmosphere.layers".into())),
        Value::Float(_) => Some((Value::Float(float), key)),
        Value::Integer(_) if name == "seed" => Some((Value::Integer(-1), key)),
        // Beyond every integer range, inside u32.
        Value::Integer(_) => Some((Value::Integer(1 << 31), key)),
        Value::String(s) if name == "levels" && s == "full" => Some((Value::Integer(1 << 31), key)),
        // A direction [x, y], a list of directions, a list of values: its first entry.
        Value::Array(items) if items.first().is_some_and(Value::is_array) => {
            let mut items = items.clone();
            items[0][0] = Value::Float(float);
            Some((Value::Array(items), format!("{key}[1]")))
        }
        Value::Array(items) if items.len() == 2 && (name.ends_with("_arcsec") || name == "launch") => {
            let mut items = items.clone();
            items[0] = Value::Float(float);
            Some((Value::Array(items), key))
        }
        Value::Array(items) if !items.is_empty() => {
            let mut items = items.clone();
            items[0] = Value::Float(float);
            Some((Value::Array(items), format!("{key}[1]")))
        }
        _ => None,
    }
}

/// The strongest evidence of class 8: every key of the scenarios that use every section
/// (MCAO, MCAO with the least-squares fit, elongated spots, LTAO), set out of range (1e30, NaN;
/// 2^31 or -1 for integers) in the TOML text, is refused naming exactly that key.
#[test]
fn every_key_out_of_range_is_named_exactly() {
    let mut checked = 0;
    for name in ["maory-l9m3", "maory-elongated", "ltao-small"] {
        let text = to_toml(&scenario(name).expect("preset"));
        let doc: Value = toml::from_str(&text).expect("parses");
        let mut all = Vec::new();
        leaves(&doc, &mut Vec::new(), &mut all);
        for (path, value) in &all {
            for float in [1e30, f64::NAN] {
                let Some((replacement, key)) = out_of_range(path, value, float) else { continue };
                let mut changed = doc.clone();
                *at(&mut changed, path) = replacement;
                let changed = toml::to_string(&changed).expect("serialises");
                let message = match from_toml(&changed) {
                    Err(e) => match e.problem() {
                        Problem::Structure(m) => m.clone(),
                        other => panic!("{name}: {key} = {float}: not a value error: {other}"),
                    },
                    Ok(_) => panic!("{name}: {key} = {float} was accepted"),
                };
                assert!(message.starts_with(&format!("{key}: ")), "{name}: {key} = {float}: {message}");
                assert!(
                    message.contains("accepted: ") || key == "simulation.atmosphere.layers",
                    "{name}: no range: {message}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 400, "{checked}");
}

/// Rows of (scenario, line as printed, changed line, the whole message): the value in the
/// key's unit, the range, the key as written.
const MESSAGES: &[(&str, &str, &str, &str)] = &[
    (
        "maory",
        "lgs_jitter_arcsec = 0.1",
        "lgs_jitter_arcsec = -1.0",
        "simulation.lgs_jitter_arcsec: is -1 arcsec; accepted: [0, 10] arcsec",
    ),
    (
        "maory",
        "height = 12659.282\nactuators = 54",
        "height = inf\nactuators = 54",
        "dms[6].height: is inf m; accepted: [0, 90000] m",
    ),
    ("maory", "seed = 1", "seed = -1", "simulation.seed: is -1; accepted: [0, 9223372036854775807]"),
    (
        "maory",
        "evaluate_every = 5",
        "evaluate_every = 100000",
        "simulation.evaluate_every: is 100000; accepted: [1, 700] (the 700 steps after simulation.settle = 100 of simulation.steps = 800; more evaluates nothing)",
    ),
    (
        "maory",
        "evaluate_every = 5",
        "evaluate_every = 9223372036854775807",
        "simulation.evaluate_every: is 9223372036854775807; accepted: [1, 700] (the 700 steps after simulation.settle = 100 of simulation.steps = 800; more evaluates nothing)",
    ),
    ("maory", "outer_scale = 25.0", "outer_scale = 1e9", "simulation.atmosphere.outer_scale: is 1000000000 m; accepted: [1, 1000] m"),
    ("maory", "wavelengths_um = [2.2,", "wavelengths_um = [22.0,", "simulation.wavelengths_um[1]: is 22 um; accepted: [0.3, 5] um"),
    ("maory", "alpha_scale = 32.0", "alpha_scale = -1.0", "solver.alpha_scale: is -1; accepted: [0.000000000001, 1000000000000]"),
    ("maory", "levels = \"full\"", "levels = 9", "solver.levels: is 9; accepted: \"full\" or [1, 7] (log2 of the smallest layers[].size)"),
    ("maory", "loop_rate = 500.0", "loop_rate = 1e7", "simulation.loop_rate: is 10000000 Hz; accepted: [1, 100000] Hz"),
    ("maory", "diameter = 39.0", "diameter = 1e5", "telescope.diameter: is 100000 m; accepted: [0.1, 100] m"),
    (
        "maory",
        "height = 90000.0",
        "height = 10000.0",
        "wfs[1].height: is 10000 m, not above layers[6].height = 12659.282 m; accepted: above every layer and mirror height (the cone would invert)",
    ),
    (
        "maory",
        "wind_direction_deg = 137.507764",
        "wind_direction_deg = 1e6",
        "simulation.atmosphere.layers[2].wind_direction_deg: is 1000000 deg; accepted: [-360, 360] deg",
    ),
    ("maory", "noise_sigma = 20.0", "noise_sigma = 0.0", "wfs[1].noise_sigma: is 0 nm; accepted: [0.001, 10000] nm"),
    ("maory", "r0 = 0.157\nwavelet", "r0 = 157.0\nwavelet", "solver.r0: is 157 m; accepted: [0.01, 10] m"),
    (
        "maory-elongated",
        "spot_size_arcsec = 1.1\nweight",
        "spot_size_arcsec = 60.0\nweight",
        "wfs[1].elongation.spot_size_arcsec: is 60 arcsec; accepted: (0, 10] arcsec",
    ),
];

#[test]
fn messages_name_the_key_the_value_in_its_unit_and_the_range() {
    for (name, line, changed, expected) in MESSAGES {
        let text = to_toml(&scenario(name).expect("preset"));
        assert!(text.contains(line), "{name}: no `{line}`");
        match from_toml(&text.replacen(line, changed, 1)) {
            Err(e) => assert_eq!(e.to_string(), *expected, "{changed}"),
            Ok(_) => panic!("{changed} was accepted"),
        }
    }
}

fn fewha(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fewha")).args(args).output().expect("run fewha")
}

/// Through the CLI: exit code 2, and the one error line is the file, then the message.
#[test]
fn the_cli_gives_the_same_messages_with_exit_code_2() {
    let dir = std::env::temp_dir().join(format!("fewha-messages-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = to_toml(&scenario("maory").expect("preset"));
    for (i, (name, line, changed, expected)) in MESSAGES.iter().enumerate().filter(|(_, r)| r.0 == "maory").take(6) {
        let _ = name;
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, text.replacen(line, changed, 1)).expect("write");
        let p = path.to_str().expect("utf-8");
        for command in [&["simulate", "--steps", "3"][..], &["footprint"][..]] {
            let mut args = command.to_vec();
            args.extend(["--config", p]);
            let o = fewha(&args);
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
            let wanted = format!("fewha: {p}: {expected}");
            assert!(stderr.lines().any(|l| l == wanted), "{args:?}: wanted `{wanted}`, got:\n{stderr}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Class 9: the thread count has one bound, `fewha_host::executor::MAX_THREADS`, which the
/// CLI's `bench --threads` applies before anything starts.
#[test]
fn the_thread_count_is_bounded_by_the_shared_constant() {
    assert_eq!(fewha_host::executor::MAX_THREADS, 1024);
    let above = (fewha_host::executor::MAX_THREADS + 1).to_string();
    let o = fewha(&["bench", "--preset", "ltao-small", "--threads", &above]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("1..=1024"), "{}", String::from_utf8_lossy(&o.stderr));
}
