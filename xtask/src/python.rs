//! `cargo xtask python` and the `python` step of `cargo xtask test`: the Python package built
//! as a user builds it, into a fresh virtual environment (`pip install "./fewha-py[soapy,specula]"`,
//! which fetches maturin from the package index and compiles the extension in release mode, with
//! the default features: no GPU executor, so no wgpu or naga; the extras are the host simulators
//! the adapters' tests run in), then its pytest tests (`fewha-py/tests`)
//! against this checkout's CLI (`FEWHA_CLI`, the `fewha` of the test suite's build) and the
//! golden files in `tests/data`. `--gpu` builds the package with its `gpu` feature
//! (`MATURIN_PEP517_ARGS="--features gpu"`), which the GPU test then requires.

use std::path::Path;
use std::process::Command;

use crate::workspace::{target_dir, test_suite_binary};

/// The interpreter: `$FEWHA_PYTHON`, else `python3`.
pub fn interpreter() -> String {
    std::env::var("FEWHA_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// Why the step cannot run here (no interpreter, or one without `venv`).
pub fn missing() -> Option<String> {
    let python = interpreter();
    match Command::new(&python).args(["-c", "import venv, ensurepip"]).output() {
        Ok(out) if out.status.success() => None,
        Ok(_) => Some(format!("{python} has no venv/ensurepip (Debian: apt install python3-venv)")),
        Err(e) => Some(format!("no {python}: {e}")),
    }
}

/// Runs `cmd` after echoing it, and says how long it took.
fn run(cmd: &mut Command) -> Result<(), String> {
    let shown = format!("{cmd:?}");
    println!("$ {shown}");
    let start = std::time::Instant::now();
    let status = cmd.status();
    println!("  ({:.1} s)", start.elapsed().as_secs_f64());
    match status {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => Err(format!("{shown} failed ({s})")),
        Err(e) => Err(format!("{shown} could not start: {e}")),
    }
}

/// Builds the package into a fresh environment and runs the tests; `gpu` builds it with the
/// `gpu` feature. (The extension's sources are a member of the workspace: the fmt and clippy
/// steps check them, with and without `gpu`.)
pub fn run_tests(cargo: &str, root: &Path, gpu: bool) -> Result<(), String> {
    let target = target_dir(root);
    let venv = target.join("python-venv");
    if venv.exists() {
        std::fs::remove_dir_all(&venv).map_err(|e| format!("removing {}: {e}", venv.display()))?;
    }
    run(Command::new(interpreter()).arg("-m").arg("venv").arg(&venv))?;
    let bin = venv.join("bin");
    let pip = |args: &[&str]| {
        let mut cmd = Command::new(bin.join("python"));
        cmd.current_dir(root).args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check"]).args(args);
        // The extension's release build goes into the workspace's target directory.
        cmd.env("CARGO_TARGET_DIR", &target);
        cmd
    };
    // astropy: the test that reads every FITS file a run writes (verify, checksums, WCS).
    // pytest-xdist: the host simulators' test files run beside the others (one per core).
    run(&mut pip(&["numpy", "pytest", "pytest-xdist", "astropy"]))?;
    // The host simulators' extras: fewha.soapy's and fewha.specula's tests run in them.
    let mut install = pip(&["./fewha-py[soapy,specula]"]);
    if gpu {
        install.env("MATURIN_PEP517_ARGS", "--features gpu");
    }
    run(&mut install)?;
    // The CLI the summary comparison runs.
    let cli = test_suite_binary(cargo, root, "fewha")?;
    let mut pytest = Command::new(bin.join("python"));
    pytest
        .current_dir(root)
        .args(["-m", "pytest", "-q", "-rs", "--durations=10", "-n", "2", "--dist", "loadfile", "fewha-py/tests"])
        .env("FEWHA_CLI", &cli);
    // The extras are installed: the host adapters' tests must run, not skip.
    pytest.env("FEWHA_REQUIRE_HOSTS", "1");
    if !gpu {
        // The default build has no GPU executor: the GPU test checks the error that says so.
        pytest.env_remove("FEWHA_REQUIRE_GPU");
    }
    run(&mut pytest)
}
