//! The host fuzzed like the core: a scenario file with one value mutated (to 0, negative,
//! NaN, infinite, huge, the wrong type, a list of the wrong length, or removed, sections
//! included) goes through `simulate --steps 3`, `footprint`, `bench --steps 2` and
//! `reconstruct`; each ends in a successful run or a named error (exit code 0, 1 or 2),
//! never a panic (101) or an abort (a signal).
//!
//! Then hostile files (issue 30, classes 4 and 5): scenarios that are devices, endless
//! FIFOs or sparse files over the bound, and slope files that are devices, FIFOs, or FITS and
//! `.npy` headers stating sizes the file does not have (huge or overflowing `NAXISn`
//! products, `GCOUNT = 0`, huge `PCOUNT`, bad `BITPIX`, nested tuples, header lengths past
//! the end), cut at a random length and sometimes streamed through a FIFO. None holds a valid
//! slope vector, so each must be a named error naming the file (exit 1 or 2): never a run
//! (exit 0), a panic or an abort.

mod common;

use common::{fits_empty_primary, fits_header, fits_integer, mkfifo, npy_v2, Feeder};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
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

/// Header values that attack a size computation.
const ATTACKS: [i128; 12] = [
    -1,
    (1 << 31) - 1,
    1 << 32,
    1 << 61,
    1 << 62,
    (1 << 63) - 1,
    1 << 63,
    1 << 64,
    -(1 << 63),
    4611686018427387905,
    1 << 33,
    1 << 40,
];
const BITPIX: [i128; 9] = [8, 16, 32, 64, -32, -64, 0, -17, 1 << 40];

/// A header size: small (0 to 3: products of at most 3^4, never the slope count, so no
/// generated file is a valid slope vector) or an attack, half and half.
fn size(p: &mut Picks) -> i128 {
    if p.below(2) == 0 {
        p.below(4) as i128
    } else {
        p.of(&ATTACKS)
    }
}

/// Picks from `choices` in turn (wrapping), so one generated vector drives a whole case.
struct Picks<'a>(&'a [u64], usize);

impl Picks<'_> {
    fn next(&mut self) -> u64 {
        self.1 += 1;
        self.0[(self.1 - 1) % self.0.len()]
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn of<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.below(items.len())]
    }
}

/// A FITS file whose header states attacking sizes, with up to 3 KiB of data and cut at a
/// random length.
fn hostile_fits(p: &mut Picks) -> Vec<u8> {
    let axes: Vec<i128> = (0..1 + p.below(4)).map(|_| size(p)).collect();
    let mut cards = Vec::new();
    let in_extension = p.below(2) == 0;
    if in_extension {
        cards.push(format!("XTENSION= '{:<8}'", p.of(&["IMAGE", "BINTABLE", "TABLE", "OTHER"])));
    } else {
        cards.push("SIMPLE  =                    T".into());
    }
    cards.push(fits_integer("BITPIX", p.of(&BITPIX)));
    cards.push(fits_integer("NAXIS", if p.below(8) == 0 { size(p) } else { axes.len() as i128 }));
    for (i, &n) in axes.iter().enumerate() {
        cards.push(fits_integer(&format!("NAXIS{}", i + 1), n));
    }
    if in_extension {
        for keyword in ["PCOUNT", "GCOUNT"] {
            if p.below(4) != 0 {
                cards.push(fits_integer(keyword, size(p)));
            }
        }
    }
    let mut file = if in_extension { fits_empty_primary() } else { Vec::new() };
    file.extend(fits_header(&cards.iter().map(String::as_str).collect::<Vec<_>>()));
    file.extend((0..p.below(3 * 1024)).map(|i| i as u8));
    let keep = file.len() - p.below(file.len().min(4000));
    file.truncate(keep);
    file
}

/// A `.npy` file whose header attacks the parser: nested tuples, huge shapes, a header
/// length past the end or beyond the bound, another dtype; up to 3 KiB of data.
fn hostile_npy(p: &mut Picks) -> Vec<u8> {
    let shape = match p.below(3) {
        0 => format!("{}{}", "(".repeat(p.below(40_000)), ")".repeat(p.below(40_000))),
        1 => {
            format!("({})", (0..p.below(70)).map(|_| size(p).unsigned_abs().to_string() + ",").collect::<String>())
        }
        _ => format!("({},)", p.next()),
    };
    let descr = p.of(&["<f4", ">f8", "<i4", "|b1", "O", "<c16"]);
    let fortran = p.of(&["True", "False", "1"]);
    let header = format!("{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': {shape}, }}\n");
    let claimed = match p.below(4) {
        0 => header.len() as u32,
        1 => header.len() as u32 + p.below(100) as u32,
        2 => p.of(&[0, 1, 65_536, 65_537, u32::MAX]),
        _ => (header.len() as u32).saturating_sub(p.below(100) as u32),
    };
    let mut file = npy_v2(claimed, header.as_bytes());
    file[6] = p.of(&[2, 2, 2, 1, 3, 4]);
    file.extend((0..p.below(3 * 1024)).map(|i| i as u8));
    file
}

/// What a hostile case gives the command: a path, and a writer to keep alive for a FIFO.
fn hostile_input(p: &mut Picks, dir: &Path, case: u32, scenario: bool) -> (PathBuf, Option<Feeder>) {
    let extension = if scenario { "toml" } else { p.of(&["fits", "npy"]) };
    let path = dir.join(format!("hostile-{case}.{extension}"));
    let _ = std::fs::remove_file(&path);
    let device = p.of(&["/dev/zero", "/dev/urandom"]);
    // Crafted headers five times in eight, devices, FIFOs fed forever and sparse files once each.
    match p.below(8) {
        // A device under the name.
        0 => {
            std::os::unix::fs::symlink(device, &path).expect("symlink");
            (path, None)
        }
        // A FIFO fed forever.
        1 => {
            mkfifo(&path);
            let command = p.of(&["cat /dev/zero", "cat /dev/urandom", "yes 'x = 1'", "yes SIMPLE"]);
            let feeder = Feeder::start(&path, command);
            (path, Some(feeder))
        }
        // A sparse regular file beyond the bound.
        2 => {
            let bound: u64 = if scenario { 4 << 20 } else { 4 << 30 };
            let size = bound + 1 + p.next() % (1 << 36);
            std::fs::File::create(&path).and_then(|f| f.set_len(size)).expect("sparse file");
            (path, None)
        }
        // A crafted header, as a file or through a FIFO that ends.
        _ => {
            let bytes = match (scenario, extension) {
                (true, _) => (0..p.below(1 << 16)).map(|_| p.next() as u8).collect(),
                (false, "fits") => hostile_fits(p),
                _ => hostile_npy(p),
            };
            if p.below(3) == 0 {
                let source = dir.join(format!("hostile-{case}.bytes"));
                std::fs::write(&source, bytes).expect("write");
                mkfifo(&path);
                let feeder = Feeder::start(&path, &format!("cat '{}'", source.display()));
                (path, Some(feeder))
            } else {
                std::fs::write(&path, bytes).expect("write");
                (path, None)
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn a_hostile_file_gives_a_named_error(choices in prop::collection::vec(any::<u64>(), 24), scenario in any::<bool>(), case in any::<u32>()) {
        let (text, _, dir) = fixture();
        let config = dir.join(format!("hostile-config-{case}.toml"));
        std::fs::write(&config, &text).expect("write");
        let out = dir.join(format!("hostile-out-{case}.fits"));
        let mut picks = Picks(&choices, 0);
        let (input, feeder) = hostile_input(&mut picks, &dir, case, scenario);
        let (c, i, o) = (config.to_str().expect("utf-8"), input.to_str().expect("utf-8"), out.to_str().expect("utf-8"));
        let args: Vec<&str> = if scenario {
            vec!["footprint", "--config", i]
        } else {
            vec!["reconstruct", "--config", c, "--slopes", i, "--out", o]
        };
        let result = run(&args);
        drop(feeder);
        let stderr = String::from_utf8_lossy(&result.stderr);
        if std::env::var_os("FEWHA_FUZZ_VERBOSE").is_some() { eprintln!("{args:?} -> {:?}: {}", result.status.code(), stderr.trim_end()); }
        prop_assert!(matches!(result.status.code(), Some(1 | 2)), "{args:?}: exit {:?}\n{stderr}", result.status.code());
        prop_assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        prop_assert!(stderr.starts_with(&format!("fewha: {i}: ")), "{args:?}: the file is not named: {stderr}");
        prop_assert_eq!(stderr.lines().count(), 1, "{:?}: {}", args, stderr);
        prop_assert!(!out.exists(), "{args:?}: an output was written");
        for path in [&config, &input, &dir.join(format!("hostile-{case}.bytes"))] {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// The slope vectors of the output fuzz: valid, overflowing, extreme but finite.
fn extreme_slopes(kind: usize, n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let sine = ((i as f32) * 0.37).sin() * 50.0;
            match kind {
                0 => sine,
                1 => 3e38,
                2 => {
                    if i % 2 == 0 {
                        f32::MAX
                    } else {
                        -f32::MAX
                    }
                }
                3 => {
                    if i == n / 2 {
                        1e38
                    } else {
                        sine
                    }
                }
                4 => 1e-38,
                5 => f32::from_bits(1),
                _ => 0.0,
            }
        })
        .collect()
}

/// What `--out` names in the output fuzz.
const OUTPUT_KINDS: usize = 10;

/// Makes output kind `kind` at `base` (a fresh name); returns the `--out` argument and, for a
/// FIFO, the thread that reads it.
fn output_target(kind: usize, base: &Path) -> (String, Option<std::thread::JoinHandle<Vec<u8>>>) {
    use std::io::Read;
    let s = |p: &Path| p.to_str().expect("utf-8").to_string();
    match kind {
        0 => (s(base), None),
        1 => (s(&base.join("nested/deeper.fits")), None),
        2 => {
            std::fs::write(base, b"an existing file").expect("write");
            (s(base), None)
        }
        3 => {
            std::fs::create_dir(base).expect("mkdir");
            (s(base), None)
        }
        4 => (format!("{}/", s(base)), None),
        5 => {
            std::os::unix::fs::symlink(base.with_file_name("missing").join("x.fits"), base).expect("symlink");
            (s(base), None)
        }
        6 => {
            std::fs::write(base.with_extension("target"), b"linked").expect("write");
            std::os::unix::fs::symlink(base.with_extension("target"), base).expect("symlink");
            (s(base), None)
        }
        7 => {
            mkfifo(base);
            let fifo = base.to_path_buf();
            let reader = std::thread::spawn(move || {
                let mut bytes = Vec::new();
                // Opening blocks until fewha opens it for writing; a refused run never does, and
                // the test opens it itself afterwards to release this thread.
                if let Ok(mut f) = std::fs::File::open(&fifo) {
                    let _ = f.read_to_end(&mut bytes);
                }
                bytes
            });
            (s(base), Some(reader))
        }
        8 => {
            // A character device of its own (/dev/null's numbers), where mknod is allowed.
            let made =
                Command::new("mknod").args([&s(base), "c", "1", "3"]).status().map(|s| s.success()).unwrap_or(false);
            if !made {
                std::fs::write(base, b"an existing file").expect("write");
            }
            (s(base), None)
        }
        _ => {
            std::fs::create_dir(base.with_extension("dir")).expect("mkdir");
            std::os::unix::fs::symlink(base.with_extension("dir"), base).expect("symlink");
            (s(base), None)
        }
    }
}

/// The kind of file `path` is (not following a link).
fn file_kind(path: &Path) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::symlink_metadata(path) {
        Err(_) => "missing",
        Ok(m) if m.file_type().is_symlink() => "link",
        Ok(m) if m.file_type().is_dir() => "directory",
        Ok(m) if m.file_type().is_fifo() => "fifo",
        Ok(m) if m.file_type().is_char_device() => "device",
        Ok(_) => "file",
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    /// `reconstruct` with every kind of output target, extreme finite slopes, and a standard
    /// output that is normal, full or closed: a result (exit 0, a FITS file with finite data
    /// where the target says) or a named error (exit 1 or 2); never a panic or a signal; a
    /// FIFO, a device, a directory or a link stays what it was.
    #[test]
    fn any_output_target_slopes_and_stdout_give_a_result_or_a_named_error(target in 0..OUTPUT_KINDS, slopes in 0usize..7, stdout in 0usize..3, force in any::<bool>(), case in any::<u32>()) {
        let (text, _, dir) = fixture();
        let work = dir.join(format!("output-{case}"));
        let _ = std::fs::remove_dir_all(&work);
        std::fs::create_dir_all(&work).expect("mkdir");
        let config = work.join("ltao.toml");
        std::fs::write(&config, &text).expect("write");
        let n = fewha_host::presets::scenario("ltao-small").expect("preset").reconstructor.config().slope_len();
        let data: Vec<u8> = extreme_slopes(slopes, n).iter().flat_map(|v| v.to_le_bytes()).collect();
        let input = work.join("s.npy");
        std::fs::write(&input, common::npy("<f4", n, &data)).expect("write");
        let base = work.join("out.fits");
        let (out, reader) = output_target(target, &base);
        let before = file_kind(&base);
        let mut command = Command::new(env!("CARGO_BIN_EXE_fewha"));
        command.args(["reconstruct", "--config", config.to_str().expect("utf-8"), "--slopes", input.to_str().expect("utf-8"), "--out", &out]);
        if force {
            command.arg("--force");
        }
        match stdout {
            0 => command.stdout(std::process::Stdio::piped()),
            1 => command.stdout(std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full")),
            _ => {
                let (reader, writer) = std::io::pipe().expect("pipe");
                drop(reader);
                command.stdout(writer)
            }
        };
        let o = command.stderr(std::process::Stdio::piped()).output().expect("run fewha");
        if let Some(r) = reader {
            // Release the reader of a FIFO fewha never opened: a non-blocking open for writing
            // meets a reader still waiting in open(), and fails at once (ENXIO) when the reader
            // has gone (O_NONBLOCK is 0o4000 on Linux).
            use std::os::unix::fs::OpenOptionsExt;
            let _ = std::fs::OpenOptions::new().write(true).custom_flags(0o4000).open(&base);
            let bytes = r.join().expect("reader");
            prop_assert!(o.status.code() != Some(0) || bytes.starts_with(b"SIMPLE  ="), "exit 0 but the FIFO got no FITS file");
        }
        let stderr = String::from_utf8_lossy(&o.stderr);
        let what = format!("target {target} ({before}), slopes {slopes}, stdout {stdout}, force {force}");
        prop_assert!(matches!(o.status.code(), Some(0..=2)), "{what}: exit {:?}\n{stderr}", o.status.code());
        prop_assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        let after = file_kind(&base);
        let allowed: &[&str] = match (before, target) {
            ("missing", 0) => &["missing", "file"],
            ("missing", 1) => &["missing", "directory"],
            _ => &[before],
        };
        prop_assert!(allowed.contains(&after), "{what}: the target was {before} and is {after}");
        match o.status.code() {
            Some(0) => {
                // Only a normal or closed standard output ends well, and then with a real result.
                prop_assert!(stdout != 1, "{what}: exit 0 with a full standard output");
                let written = match target { 0 => Some(base.clone()), 1 => Some(base.join("nested/deeper.fits")), 2 => Some(base.clone()), 6 => Some(base.with_extension("target")), _ => None };
                if let Some(path) = written {
                    let image = fewha_host::files::fits::read(&path);
                    prop_assert!(image.as_ref().is_ok_and(|i| i.data.iter().all(|v| v.is_finite())), "{what}: exit 0 without a finite result in {}", path.display());
                }
            }
            _ => {
                prop_assert!(stderr.starts_with("fewha: "), "{what}: no named error: {stderr}");
                if stdout == 0 && target == 1 {
                    prop_assert!(!base.exists(), "{what}: a refused run left its directories");
                }
            }
        }
        let _ = std::fs::remove_dir_all(&work);
    }
}
