//! Where the workspace's builds are, shared by the steps that run what an earlier step built.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace's target directory (`CARGO_TARGET_DIR`, else `target/` under the root).
pub fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from)
}

/// The test suite's build of the binary `name` (`target/debug/NAME`): `cargo test --workspace
/// --exclude fewha-py --no-run` first, a no-op after the test step, so that no second feature
/// set of the workspace is compiled (a `cargo build -p` of one package resolves other features
/// and rebuilds wgpu and everything above it).
pub fn test_suite_binary(cargo: &str, root: &Path, name: &str) -> Result<PathBuf, String> {
    println!("$ cargo test --workspace --exclude fewha-py --no-run   # then target/debug/{name}");
    let built = Command::new(cargo)
        .current_dir(root)
        .args(["test", "--workspace", "--exclude", "fewha-py", "--no-run", "--quiet"])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !built.success() {
        return Err("the test suite did not build".to_string());
    }
    let path = target_dir(root).join("debug").join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!("the test suite's build has no {}", path.display()))
    }
}
