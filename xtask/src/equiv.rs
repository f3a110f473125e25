//! `cargo xtask equiv`: the reference sequence (`fewha_core::reference`) on every platform,
//! step by step. The firmware runs under QEMU on the emulated Cortex-M4F; the host runs the
//! core's serial executor, the thread pool with 1, 2 and 7 threads and the GPU executor
//! (`fewha-equiv`, from the test suite's build), and the core alone built for the x86-64
//! baseline, AVX2 and AVX-512 (the `reference_lines` example). The table shows the serial
//! executor's fingerprints (hash of the mirror commands and of the whole state) and, for every
//! other platform, `=` where its line is identical; any difference fails.

use std::path::Path;
use std::process::Command;

use crate::firmware;

/// The workspace's target directory (`CARGO_TARGET_DIR`, else `target/` under the root).
fn target_dir(root: &Path) -> std::path::PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), std::path::PathBuf::from)
}

/// Runs the host executors and returns `(name, lines)` per executor. `fewha-equiv` is taken
/// from the test suite's own build (`cargo test --workspace --no-run`, a no-op after the test
/// step), so that no second feature set of the workspace is compiled.
fn host_blocks(cargo: &str, root: &Path) -> Result<Vec<(String, Vec<String>)>, String> {
    println!("$ cargo test --workspace --no-run && target/debug/fewha-equiv");
    let built = Command::new(cargo)
        .current_dir(root)
        .args(["test", "--workspace", "--no-run", "--quiet"])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !built.success() {
        return Err("the test suite did not build".to_string());
    }
    let target = target_dir(root);
    let out = Command::new(target.join("debug/fewha-equiv"))
        .current_dir(root)
        .output()
        .map_err(|e| format!("cannot run fewha-equiv: {e}"))?;
    if !out.status.success() {
        return Err(format!("fewha-equiv failed: {}", String::from_utf8_lossy(&out.stderr).trim()));
    }
    let mut blocks: Vec<(String, Vec<String>)> = Vec::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        if let Some(name) = line.strip_prefix("executor ") {
            blocks.push((name.to_string(), Vec::new()));
        } else if let Some((_, lines)) = blocks.last_mut() {
            lines.push(line.to_string());
        }
    }
    if blocks.is_empty() {
        return Err("fewha-equiv printed nothing".to_string());
    }
    Ok(blocks)
}

/// The instruction sets the core's reference sequence is built for on an x86-64 host, as
/// `(column, -C target-cpu, the CPU flag it needs)`: the portable baseline (SSE2), AVX2 and
/// AVX-512. No kernel uses FMA and every sum has a fixed order, so all must give the same bits.
const X86_WIDTHS: [(&str, &str, &str); 3] =
    [("x86-64", "x86-64", "sse2"), ("avx2", "x86-64-v3", "avx2"), ("avx512", "x86-64-v4", "avx512f")];

/// Whether this CPU has `flag` (from /proc/cpuinfo; false where that is unreadable).
fn cpu_has(flag: &str) -> bool {
    std::fs::read_to_string("/proc/cpuinfo")
        .map(|info| info.lines().any(|l| l.starts_with("flags") && l.split_whitespace().any(|w| w == flag)))
        .unwrap_or(false)
}

/// The core's reference lines (the `reference_lines` example, serial executor) built for each
/// SIMD width of [`X86_WIDTHS`] that this CPU can run, each in its own target directory. A
/// width the CPU lacks is a note, not a failure (it cannot be run here).
fn simd_blocks(cargo: &str, root: &Path, notes: &mut Vec<String>) -> Result<Vec<(String, Vec<String>)>, String> {
    if !cfg!(target_arch = "x86_64") {
        notes.push("SIMD widths: not an x86-64 host; only the default build was compared".to_string());
        return Ok(Vec::new());
    }
    let target = target_dir(root);
    let mut blocks = Vec::new();
    for (name, cpu, flag) in X86_WIDTHS {
        if !cpu_has(flag) {
            notes.push(format!("SIMD width {name}: this CPU has no {flag}; not run"));
            continue;
        }
        println!("$ RUSTFLAGS='-C target-cpu={cpu}' cargo run --release -p fewha-core --example reference_lines");
        let out = Command::new(cargo)
            .current_dir(root)
            .env("RUSTFLAGS", format!("-C target-cpu={cpu}"))
            .env("CARGO_TARGET_DIR", target.join("simd").join(name))
            .args(["run", "--quiet", "--release", "-p", "fewha-core", "--example", "reference_lines"])
            .output()
            .map_err(|e| format!("cannot run cargo: {e}"))?;
        if !out.status.success() {
            return Err(format!("the {name} build failed: {}", String::from_utf8_lossy(&out.stderr).trim()));
        }
        let lines = String::from_utf8_lossy(&out.stdout).lines().map(str::to_string).collect();
        blocks.push((name.to_string(), lines));
    }
    Ok(blocks)
}

/// The hex fields after `key` in a step line.
fn field<'a>(line: &'a str, key: &str) -> &'a str {
    let mut words = line.split_whitespace();
    words.by_ref().find(|w| *w == key);
    words.next().unwrap_or("?")
}

/// Builds and runs everything, prints the table; `Err` on any difference.
pub fn run(cargo: &str, root: &Path) -> Result<(), String> {
    let elf = firmware::build(cargo, root)?;
    let fw = firmware::run(&elf)?;
    let mut blocks = host_blocks(cargo, root)?;
    let (reference_name, reference) = blocks.remove(0);
    let mut others = vec![("firmware".to_string(), fw.steps)];
    // The GPU block: bit-identical on lavapipe; elsewhere its hashes differ and its largest
    // relative command difference must be under the documented bound.
    let mut notes = Vec::new();
    others.extend(simd_blocks(cargo, root, &mut notes)?);
    let mut differences = Vec::new();
    for (name, mut lines) in blocks {
        if name != "gpu" {
            others.push((name, lines));
            continue;
        }
        match lines.first().and_then(|l| l.strip_prefix("skip ")) {
            Some(reason) => {
                notes.push(format!("GPU: SKIP ({reason})"));
                if std::env::var_os("FEWHA_REQUIRE_GPU").is_some() {
                    differences.push(format!("no GPU and FEWHA_REQUIRE_GPU is set: {reason}"));
                }
            }
            None => {
                let trailer = lines.pop().unwrap_or_default();
                let mut words = trailer.split_whitespace().skip(1);
                let kind = words.next().unwrap_or("?").to_string();
                let relative: f64 = words.next().and_then(|w| w.parse().ok()).unwrap_or(f64::INFINITY);
                // The documented bound, as fewha-equiv states it (`fewha_tests::gpu::RELATIVE_BOUND`).
                let bound: f64 = words.next().and_then(|w| w.parse().ok()).unwrap_or(0.0);
                let adapter = words.collect::<Vec<_>>().join(" ");
                notes.push(format!("GPU: {adapter}: largest relative command difference {relative:.3e}"));
                if kind == "lavapipe" {
                    others.push(("gpu".to_string(), lines));
                } else if relative > bound {
                    differences.push(format!("GPU {adapter}: relative difference {relative:e} above {bound:e}"));
                } else {
                    notes.push(format!("GPU: not lavapipe, so not compared bit for bit (bound {bound:e})"));
                }
            }
        }
    }

    println!(
        "\nreference sequence, {} steps: {reference_name} fingerprints, `=` where a platform's line is identical",
        reference.len()
    );
    print!("  {:>4}  {:<16}  {:<16}", "step", "commands", "state");
    for (name, _) in &others {
        print!("  {name:>9}");
    }
    println!();
    for (k, line) in reference.iter().enumerate() {
        print!("  {k:>4}  {:<16}  {:<16}", field(line, "commands"), field(line, "state"));
        for (name, lines) in &others {
            match lines.get(k) {
                Some(l) if l == line => print!("  {:>9}", "="),
                Some(l) => {
                    print!("  {:>9}", "DIFF");
                    differences.push(format!("step {k}: {name} `{l}` against {reference_name} `{line}`"));
                }
                None => {
                    print!("  {:>9}", "missing");
                    differences.push(format!("step {k}: {name} has no line"));
                }
            }
        }
        println!();
    }
    for (name, lines) in &others {
        if lines.len() > reference.len() {
            differences.push(format!("{name} has {} steps, {reference_name} {}", lines.len(), reference.len()));
        }
    }
    if reference.iter().any(|l| !l.contains(" good ")) {
        differences.push("the reference sequence had a bad frame".to_string());
    }
    for note in &notes {
        println!("{note}");
    }
    let fault = firmware::check_fault_handler(cargo, root)?;
    println!("HardFault handler: a deliberate undefined instruction gave `{fault}` and a failing exit");
    if differences.is_empty() {
        println!("all equal: {} platforms x {} steps", others.len() + 1, reference.len());
        Ok(())
    } else {
        for d in &differences {
            eprintln!("  {d}");
        }
        Err(format!("{} difference(s) between the platforms", differences.len()))
    }
}
