//! `cargo xtask gpu [--steps N]`: the one prepared script for a machine with a real GPU (and
//! for lavapipe here): builds in release, then
//!
//! 1. the reference sequence on every executor, the GPU included (`fewha-equiv`): on lavapipe
//!    identical lines, elsewhere the largest relative command difference against the bound;
//! 2. the GPU against the core on the MAORY reconstructor for 20 steps (`--gpu-preset maory`);
//! 3. `fewha bench --executor gpu --preset maory` and, on the same machine, the thread pool
//!    with all cores, for the comparison.
//!
//! About two minutes after the build on a GPU; `--steps` sets the timed steps (default 2000).

use std::path::Path;
use std::process::{Command, ExitCode};

fn run(label: &str, mut cmd: Command) -> bool {
    println!("\n==> {label}");
    match cmd.status() {
        Ok(s) if s.success() => true,
        Ok(s) => {
            eprintln!("{label}: exited with {s}");
            false
        }
        Err(e) => {
            eprintln!("{label}: cannot start: {e}");
            false
        }
    }
}

/// Runs the script.
pub fn run_all(root: &Path, args: &[String]) -> ExitCode {
    let steps = match args {
        [] => "2000".to_string(),
        [flag, n] if flag == "--steps" && n.parse::<usize>().is_ok() => n.clone(),
        _ => {
            eprintln!("usage: cargo xtask gpu [--steps N]");
            return ExitCode::from(2);
        }
    };
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(&cargo);
    build.current_dir(root).args(["build", "--release", "-p", "fewha-cli", "-p", "fewha-tests", "--bins"]);
    if !run("release build", build) {
        return ExitCode::FAILURE;
    }
    let bin = |name: &str| root.join("target/release").join(name);
    let mut ok = true;
    let equiv = Command::new(bin("fewha-equiv"));
    ok &= run("reference sequence: serial, thread pool, GPU (per-step lines)", equiv);
    let mut maory = Command::new(bin("fewha-equiv"));
    maory.args(["--gpu-preset", "maory", "20"]);
    ok &= run("MAORY reconstructor: GPU against the core, 20 steps", maory);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()).to_string();
    let mut gpu = Command::new(bin("fewha"));
    gpu.args(["bench", "--executor", "gpu", "--preset", "maory", "--steps", &steps, "--warmup", "50"]);
    ok &= run("fewha bench --executor gpu --preset maory", gpu);
    let mut cpu = Command::new(bin("fewha"));
    cpu.args(["bench", "--executor", "rayon", "--threads", &cores, "--preset", "maory", "--steps", &steps]);
    ok &= run(&format!("fewha bench --executor rayon --threads {cores} --preset maory (same machine)"), cpu);
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
