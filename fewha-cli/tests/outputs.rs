//! Where results go, end to end through the `fewha` binary (docs/reliability.md, "Outputs"):
//! output targets that are not a plain new file, a run directory's life from the first check
//! to the final move, standard output closed or full, and results that were never measured.
//! Each test asserts the exact outcome: the exit code, the message, what is left on disk.

mod common;

use common::npy;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn fewha(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fewha")).args(args).output().expect("run fewha")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fewha-outputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `ltao-small` as a file, and a slope vector of `value` (or a sine when `None`) for it.
fn inputs(dir: &Path, value: Option<f32>) -> (PathBuf, PathBuf) {
    let o = fewha(&["preset", "ltao-small"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let config = dir.join("ltao.toml");
    std::fs::write(&config, &o.stdout).expect("write config");
    let n = fewha_host::presets::scenario("ltao-small").expect("preset").reconstructor.config().slope_len();
    let data: Vec<u8> =
        (0..n).flat_map(|i| value.unwrap_or_else(|| ((i as f32) * 0.37).sin() * 50.0).to_le_bytes()).collect();
    let slopes = dir.join("s.npy");
    std::fs::write(&slopes, npy("<f4", n, &data)).expect("write slopes");
    (config, slopes)
}

fn reconstruct(config: &Path, slopes: &Path, out: &Path, flags: &[&str]) -> Output {
    let mut args = vec!["reconstruct", "--config", s(config), "--slopes", s(slopes), "--out", s(out)];
    args.extend(flags);
    fewha(&args)
}

fn is_char_device(p: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::symlink_metadata(p).map(|m| m.file_type().is_char_device()).unwrap_or(false)
}

// ---- class 1: output targets that are not a plain new file ---------------------------------

/// A character device (a `/dev/null` made with `mknod` here, never the real one) and a FIFO
/// are written in place and stay what they are; a block device is refused.
#[test]
fn reconstruct_writes_devices_and_fifos_in_place_and_never_replaces_them() {
    let dir = temp_dir("devices");
    let (config, slopes) = inputs(&dir, None);
    let null = dir.join("null");
    let made = Command::new("mknod").args([s(&null), "c", "1", "3"]).status().map(|s| s.success()).unwrap_or(false);
    if made {
        let o = reconstruct(&config, &slopes, &null, &[]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(is_char_device(&null), "the device node was replaced");
        // A block device is not an output.
        let block = dir.join("block");
        if Command::new("mknod").args([s(&block), "b", "7", "200"]).status().map(|s| s.success()).unwrap_or(false) {
            let o = reconstruct(&config, &slopes, &block, &[]);
            assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
            assert!(text(&o.stderr).contains("it is a block device"), "{}", text(&o.stderr));
        }
    } else {
        eprintln!("note: mknod is not permitted here (not root); the character-device case is not run");
    }
    let fifo = dir.join("fifo");
    assert!(Command::new("mkfifo").arg(s(&fifo)).status().expect("mkfifo").success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            std::fs::File::open(fifo).expect("open fifo").read_to_end(&mut bytes).expect("read fifo");
            bytes
        })
    };
    let o = reconstruct(&config, &slopes, &fifo, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let bytes = reader.join().expect("reader");
    assert!(bytes.starts_with(b"SIMPLE  ="), "the FIFO got no FITS file");
    assert_eq!(bytes.len() % 2880, 0);
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::symlink_metadata(&fifo).expect("fifo").file_type().is_fifo(), "the FIFO was replaced");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A path ending in `/`, a directory, an existing file without `--force` and a dangling
/// symbolic link are refused before the solve (exit 2), naming why; `--force` replaces a
/// regular file, and through a symbolic link the file it points to (the link stays).
#[test]
fn reconstruct_refuses_directories_existing_files_and_dangling_links() {
    let dir = temp_dir("targets");
    let (config, slopes) = inputs(&dir, None);
    for (out, says) in
        [(format!("{}/sub/", dir.display()), "it names a directory"), (dir.display().to_string(), "it is a directory")]
    {
        let o = reconstruct(&config, &slopes, Path::new(&out), &[]);
        assert_eq!(o.status.code(), Some(2), "{out}: {}", text(&o.stderr));
        assert!(text(&o.stderr).starts_with("fewha: ") && text(&o.stderr).contains(says), "{}", text(&o.stderr));
    }
    assert!(!dir.join("sub").exists(), "a refused output left a directory");
    let existing = dir.join("old.fits");
    std::fs::write(&existing, b"keep me").expect("write");
    let o = reconstruct(&config, &slopes, &existing, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("it exists (give --force to replace it)"), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&existing).expect("read"), b"keep me");
    let link = dir.join("link.fits");
    std::os::unix::fs::symlink(&existing, &link).expect("symlink");
    let o = reconstruct(&config, &slopes, &link, &["--force"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(std::fs::symlink_metadata(&link).expect("link").file_type().is_symlink(), "the link was replaced");
    assert!(std::fs::read(&existing).expect("read").starts_with(b"SIMPLE  ="), "the linked file was not written");
    let dangling = dir.join("dangling.fits");
    std::os::unix::fs::symlink(dir.join("missing/x.fits"), &dangling).expect("symlink");
    let o = reconstruct(&config, &slopes, &dangling, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("symbolic link to a path that does not exist"), "{}", text(&o.stderr));
    assert!(!dir.join("missing").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A command refused after its output was checked (here: slopes that overflow the solve)
/// leaves none of the directories it created for the output.
#[test]
fn a_refused_reconstruct_leaves_no_directory_behind() {
    let dir = temp_dir("leftover");
    let (config, slopes) = inputs(&dir, Some(3e38));
    let o = reconstruct(&config, &slopes, &dir.join("new/deeper/out.fits"), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(!dir.join("new").exists(), "left behind: {:?}", names(&dir));
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- class 2: where results go after the work is done --------------------------------------

fn simulate(out: &Path, flags: &[&str]) -> Output {
    let mut args = vec!["simulate", "--preset", "ltao-small", "--steps", "8", "--out", s(out)];
    args.extend(flags);
    fewha(&args)
}

/// `--out` a symbolic link to an empty directory writes into that directory (the link
/// stays); a dangling link is refused before the run (exit 2).
#[test]
fn a_symlinked_out_is_followed_and_a_dangling_one_refused_before_the_run() {
    let dir = temp_dir("symlinks");
    std::fs::create_dir(dir.join("real")).expect("mkdir");
    std::os::unix::fs::symlink(dir.join("real"), dir.join("link")).expect("symlink");
    let o = simulate(&dir.join("link"), &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(dir.join("real/summary.json").is_file());
    assert!(std::fs::symlink_metadata(dir.join("link")).expect("link").file_type().is_symlink());
    std::os::unix::fs::symlink(dir.join("nowhere"), dir.join("dangling")).expect("symlink");
    let started = Instant::now();
    let o = simulate(&dir.join("dangling"), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("symbolic link to a path that does not exist"), "{}", text(&o.stderr));
    assert!(!text(&o.stdout).contains("Strehl"), "the run started before the refusal");
    assert!(started.elapsed() < Duration::from_secs(30));
    assert_eq!(names(&dir), vec!["dangling", "link", "real"], "left behind");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--force` replaces a previous fewha run's directory and nothing else: a directory with a
/// file no run writes (a decoy thesis) is refused before the run and left as it was.
#[test]
fn force_replaces_only_a_previous_run() {
    let dir = temp_dir("force");
    let thesis = dir.join("thesis");
    std::fs::create_dir(&thesis).expect("mkdir");
    std::fs::write(thesis.join("thesis.tex"), b"three years").expect("write");
    let o = simulate(&thesis, &["--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("--force replaces only a previous fewha run's directory")
            && text(&o.stderr).contains("thesis.tex"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(std::fs::read(thesis.join("thesis.tex")).expect("read"), b"three years");
    let run = dir.join("run");
    assert!(simulate(&run, &[]).status.success());
    let before = std::fs::read(run.join("summary.json")).expect("read");
    let o = simulate(&run, &["--force", "--seed", "7"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let after = std::fs::read(run.join("summary.json")).expect("read");
    assert_ne!(before, after, "the previous run was not replaced");
    assert!(text(&after).contains("\"seed\": 7"), "--seed did not reach the run");
    for name in names(&run) {
        assert!(fewha_host::output::run_dir::RUN_FILES.contains(&name.as_str()), "{name} is not in RUN_FILES");
    }
    assert_eq!(names(&dir), vec!["run", "thesis"], "left behind");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Starts `fewha simulate --preset ltao-small` for `steps` into `out`, and waits until its
/// staging directory exists.
fn start_run(out: &Path, steps: &str) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_fewha"))
        .args(["simulate", "--preset", "ltao-small", "--steps", steps, "--out", s(out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fewha");
    let parent = out.parent().expect("parent");
    let started = Instant::now();
    while !names(parent).iter().any(|n| n.contains("fewha-staging")) && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// A second run on the same `--out` while the first is under way is refused at its start
/// (exit 2, naming the lock), with or without `--force`; the first run finishes whole.
#[test]
fn a_second_writer_is_refused_while_the_first_runs() {
    let dir = temp_dir("concurrent");
    let out = dir.join("run");
    let first = start_run(&out, "2000");
    for flags in [&[][..], &["--force"][..]] {
        let o = simulate(&out, flags);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
        assert!(text(&o.stderr).contains("another fewha run"), "{}", text(&o.stderr));
    }
    let o = first.wait_with_output().expect("wait");
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary");
    assert!(summary.contains("\"steps_done\": 2000"), "the first run's directory is not whole");
    assert_eq!(names(&dir), vec!["run"], "a lock or staging directory was left");
    let _ = std::fs::remove_dir_all(&dir);
}

/// When the finished run cannot be moved into place (here: someone put a file of their own
/// into the target during the run), the table is printed anyway, the staged directory is
/// kept and its path said (exit 1), and the other file is untouched.
#[test]
fn a_failed_move_keeps_the_staged_directory_and_prints_the_table_first() {
    let dir = temp_dir("move");
    let out = dir.join("run");
    let child = start_run(&out, "600");
    std::fs::create_dir(&out).expect("mkdir");
    std::fs::write(out.join("mine.txt"), b"not fewha's").expect("write");
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("Strehl at"), "the table was not printed: {}", text(&o.stdout));
    let stderr = text(&o.stderr);
    let kept = stderr.split("kept in ").nth(1).expect("the kept path is said").lines().next().expect("line").trim();
    assert!(Path::new(kept).join("summary.json").is_file(), "{stderr}");
    assert_eq!(std::fs::read(out.join("mine.txt")).expect("read"), b"not fewha's");
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- class 3: standard output closed or full -----------------------------------------------

/// `> /dev/full` is exit 1 with one message, never a panic; `--help` too.
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
    for args in [&["preset", "maory"][..], &["--help"], &["preset"], &["footprint", "--preset", "ltao-small", "--json"]]
    {
        let o = Command::new(env!("CARGO_BIN_EXE_fewha")).args(args).stdout(full()).output().expect("run");
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o.stderr));
        let stderr = text(&o.stderr);
        assert!(stderr.contains("cannot write to standard output") && !stderr.contains("panicked"), "{stderr}");
    }
}

/// A reader that goes away (`| head -1`) ends the output quietly: no message, no panic,
/// exit 0, and the run's directory is still written.
#[test]
fn a_closed_pipe_ends_quietly_and_the_run_still_finishes() {
    let dir = temp_dir("pipe");
    let out = dir.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_fewha"))
        .args(["simulate", "--preset", "ltao-small", "--steps", "40", "--out", s(&out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout")).read_line(&mut first).expect("read");
    // The reader is gone (dropped with the BufReader).
    let o = child.wait_with_output().expect("wait");
    assert!(!first.is_empty());
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(!text(&o.stderr).contains("panicked") && !text(&o.stderr).contains("stdout"), "{}", text(&o.stderr));
    assert!(out.join("summary.json").is_file());
    let o = Command::new("sh")
        .args(["-c", &format!("{} preset maory | head -1 >/dev/null", env!("CARGO_BIN_EXE_fewha"))])
        .output()
        .expect("sh");
    assert!(o.stderr.is_empty(), "{}", text(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- classes 6, 7 and 10: extreme numbers, empty results, small inconsistencies -----------

/// Finite slopes that overflow the solve (all 3e38) are refused with the reason (exit 2),
/// not a panic; nothing is written.
#[test]
fn overflowing_finite_slopes_are_refused_by_reconstruct() {
    let dir = temp_dir("overflow");
    let (config, slopes) = inputs(&dir, Some(3e38));
    let out = dir.join("out.fits");
    let o = reconstruct(&config, &slopes, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let stderr = text(&o.stderr);
    assert!(stderr.contains("overflow single precision") && !stderr.contains("panicked"), "{stderr}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run interrupted before its long exposure began measured nothing: the table says so,
/// `summary.json` has `null` figures and `not_measured`, and the exit is non-zero (130).
#[test]
fn a_run_interrupted_before_the_long_exposure_reports_nothing_measured() {
    let dir = temp_dir("unmeasured");
    let out = dir.join("run");
    let child = start_run(&out, "20000");
    std::thread::sleep(Duration::from_millis(500));
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill").success());
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("not measured: the run was interrupted"), "{}", text(&o.stdout));
    assert!(text(&o.stderr).contains("nothing measured"), "{}", text(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary")).expect("json");
    assert!(summary["not_measured"].as_str().expect("not_measured").contains("interrupted"));
    assert!(summary["probes"][0]["strehl"].is_null() && summary["probes"][0]["rms_nm"].is_null(), "{summary}");
    assert_eq!(summary["bad_frames"], 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `reconstruct` writes where its result comes from (version, commit, date, the scenario
/// and slopes files, the row), says when the solve has not converged and how to converge it;
/// the settling time has its unit in `summary.json`; the setup says its memory before the
/// run and the telemetry line what it keeps.
#[test]
fn results_say_where_they_come_from_and_what_they_are() {
    let dir = temp_dir("provenance");
    let (config, slopes) = inputs(&dir, None);
    let out = dir.join("out.fits");
    let o = reconstruct(&config, &slopes, &out, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("has not converged") && text(&o.stderr).contains("--tolerance"));
    let header = text(&std::fs::read(&out).expect("read")[..2880]);
    for card in ["FEWHAVER=", "COMMIT  =", "DATE    =", "SCENARIO=", "SLOPES  =", "SLOPEROW=", "RELRES  ="] {
        assert!(header.contains(card), "{card} missing");
    }
    let o =
        reconstruct(&config, &slopes, &dir.join("converged.fits"), &["--tolerance", "1e-3", "--iterations", "4000"]);
    assert!(o.status.success() && !text(&o.stderr).contains("has not converged"), "{}", text(&o.stderr));
    let run = dir.join("run");
    let o = simulate(&run, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stderr = text(&o.stderr);
    assert!(stderr.contains("setting up: 3 phase screens") && stderr.contains("MiB"), "{stderr}");
    assert!(stderr.contains("keeping all 4 rows the run records"), "{stderr}");
    let summary = std::fs::read_to_string(run.join("summary.json")).expect("summary");
    assert!(summary.contains("\"settle_steps\": 2") && summary.contains("\"bad_frames\": 0"), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}
