//! `cargo xtask codegen [--check]`: writes `fewha-gpu/src/generated.wgsl`, the WGSL header of
//! the GPU kernels (record word offsets, shared constants, bindings, the kernels' argument
//! structs), from the one Rust source of those declarations, `fewha-gpu/src/abi.rs`; with
//! `--check` it writes nothing and fails if the committed file differs (a step of `cargo xtask
//! test`).
//!
//! xtask compiles `abi.rs` itself, by path (`#[path]`), instead of depending on `fewha-gpu` or
//! running one of its binaries: either of those would build wgpu first, minutes on a small
//! machine, for a file rendered from a few constant tables. `abi.rs` is self-contained for this
//! reason (the standard library only). `fewha-gpu`'s own tests check the same file against the
//! same function, so a stale header fails `cargo test` too.

use std::fs;
use std::path::Path;

#[path = "../../fewha-gpu/src/abi.rs"]
#[allow(dead_code)]
mod abi;

/// The first line where `a` and `b` differ (1-based), and the two lines.
fn first_difference(a: &str, b: &str) -> (usize, String, String) {
    let (mut la, mut lb) = (a.lines(), b.lines());
    let mut n = 1;
    loop {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => n += 1,
            (x, y) => return (n, x.unwrap_or("<end of file>").into(), y.unwrap_or("<end of file>").into()),
        }
    }
}

/// Writes the header, or with `check` compares it with the committed one.
pub fn run(root: &Path, check: bool) -> Result<(), String> {
    let path = root.join(abi::GENERATED_PATH);
    let rendered = abi::wgsl();
    if check {
        let committed = fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        if committed == rendered {
            println!("codegen: {} is up to date", abi::GENERATED_PATH);
            return Ok(());
        }
        let (line, was, now) = first_difference(&committed, &rendered);
        eprintln!("codegen: {}:{line}: committed `{was}`, rendered `{now}`", abi::GENERATED_PATH);
        return Err(format!(
            "{} differs from what fewha-gpu/src/abi.rs renders (first at line {line}): run `cargo xtask codegen` \
             and commit the file",
            abi::GENERATED_PATH
        ));
    }
    if fs::read_to_string(&path).is_ok_and(|committed| committed == rendered) {
        println!("codegen: {} is up to date", abi::GENERATED_PATH);
        return Ok(());
    }
    fs::write(&path, rendered).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    println!("codegen: wrote {}", abi::GENERATED_PATH);
    Ok(())
}
