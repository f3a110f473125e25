//! `cargo xtask python` and the `python` step of `cargo xtask test`: the Python package built
//! as a user builds it, into a fresh virtual environment (`pip install ./fewha-py`, which fetches
//! maturin from the package index and compiles the extension in release mode), then its pytest
//! tests (`fewha-py/tests`) against this checkout's CLI (`FEWHA_CLI`, the debug `fewha` the
//! test step built) and the golden files in `tests/data`.

use std::path::{Path, PathBuf};
use std::process::Command;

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

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from)
}

fn run(cmd: &mut Command) -> Result<(), String> {
    let shown = format!("{cmd:?}");
    println!("$ {shown}");
    match cmd.status() {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => Err(format!("{shown} failed ({s})")),
        Err(e) => Err(format!("{shown} could not start: {e}")),
    }
}

/// Checks the extension's sources (rustfmt, clippy: it is its own workspace, outside the
/// root's fmt and clippy steps), builds the package into a fresh environment and runs the
/// tests.
pub fn run_tests(cargo: &str, root: &Path) -> Result<(), String> {
    let target = target_dir(root);
    let manifest = root.join("fewha-py").join("Cargo.toml");
    run(Command::new(cargo).current_dir(root).arg("fmt").arg("--manifest-path").arg(&manifest).arg("--check"))?;
    run(Command::new(cargo)
        .current_dir(root)
        .env("CARGO_TARGET_DIR", target.join("python"))
        .args(["clippy", "--release", "--manifest-path"])
        .arg(&manifest)
        .args(["--", "-D", "warnings"]))?;
    let venv = target.join("python-venv");
    if venv.exists() {
        std::fs::remove_dir_all(&venv).map_err(|e| format!("removing {}: {e}", venv.display()))?;
    }
    run(Command::new(interpreter()).arg("-m").arg("venv").arg(&venv))?;
    let bin = venv.join("bin");
    let pip = |args: &[&str]| {
        let mut cmd = Command::new(bin.join("python"));
        cmd.current_dir(root).args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check"]).args(args);
        // The extension's release build has its own target directory beside the workspace's.
        cmd.env("CARGO_TARGET_DIR", target.join("python"));
        cmd
    };
    // astropy: the test that reads every FITS file a run writes (verify, checksums, WCS).
    run(&mut pip(&["numpy", "pytest", "astropy"]))?;
    run(&mut pip(&["./fewha-py"]))?;
    // The CLI the summary comparison runs (built by the test step; a no-op then).
    run(Command::new(cargo).current_dir(root).args(["build", "-p", "fewha-cli", "--bin", "fewha"]))?;
    let cli = target.join("debug").join("fewha");
    let mut pytest = Command::new(bin.join("python"));
    pytest.current_dir(root).args(["-m", "pytest", "-q", "-rs", "fewha-py/tests"]).env("FEWHA_CLI", &cli);
    run(&mut pytest)
}
