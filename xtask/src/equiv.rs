//! `cargo xtask equiv`: the reference sequence (`fewha_core::reference`) on every platform,
//! step by step. The firmware runs under QEMU on the emulated Cortex-M4F; the host runs the
//! core's serial executor and the thread pool with 1, 2 and 7 threads (`fewha-equiv`, built
//! in the test profile so that it reuses the test suite's build). The
//! table shows the serial executor's fingerprints (hash of the mirror commands and of the
//! whole state) and, for every other platform, `=` where its line is identical; any
//! difference fails.

use std::path::Path;
use std::process::Command;

use crate::firmware;

/// Runs the host executors and returns `(name, lines)` per executor.
fn host_blocks(cargo: &str, root: &Path) -> Result<Vec<(String, Vec<String>)>, String> {
    println!("$ cargo run --profile test -p fewha-tests --bin fewha-equiv");
    let out = Command::new(cargo)
        .current_dir(root)
        .args(["run", "--quiet", "--profile", "test", "-p", "fewha-tests", "--bin", "fewha-equiv"])
        .output()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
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
    others.extend(blocks);

    println!(
        "\nreference sequence, {} steps: {reference_name} fingerprints, `=` where a platform's line is identical",
        reference.len()
    );
    print!("  {:>4}  {:<16}  {:<16}", "step", "commands", "state");
    for (name, _) in &others {
        print!("  {name:>9}");
    }
    println!();
    let mut differences = Vec::new();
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
