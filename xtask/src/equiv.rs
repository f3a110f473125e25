//! `cargo xtask equiv`: the reference sequence (`fewha_core::reference`) on every platform,
//! step by step. The firmware runs under QEMU on the emulated Cortex-M4F; the host runs the
//! core's serial executor, the thread pool with 1, 2 and 7 threads and the GPU executor
//! (`fewha-equiv`, from the test suite's build), and the core alone built for the x86-64
//! baseline, AVX2 and AVX-512 (`reference_lines`, the package `tests/reference-lines`). The
//! table shows the serial executor's fingerprints (hash of the mirror commands and of the
//! whole state) and, for every other platform, `=` where its line is identical; any
//! difference fails.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::{firmware, firmware_a53};

/// Runs the host executors and returns `(name, lines)` per executor. `fewha-equiv` is taken
/// from the test suite's own build ([`crate::workspace::test_suite_binary`]).
fn host_blocks(cargo: &str, root: &Path, args: &[&str]) -> Result<Vec<(String, Vec<String>)>, String> {
    let equiv = crate::workspace::test_suite_binary(cargo, root, "fewha-equiv")?;
    println!("$ target/debug/fewha-equiv {}", args.join(" "));
    let out = Command::new(equiv)
        .args(args)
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

/// The core's reference lines (`reference_lines` of `tests/reference-lines`, serial executor,
/// nothing but the core) built for each
/// SIMD width of [`X86_WIDTHS`] that this CPU can run, each in its own target directory. A
/// width the CPU lacks is a note, not a failure (it cannot be run here).
fn simd_blocks(cargo: &str, root: &Path, notes: &mut Vec<String>) -> Result<Vec<(String, Vec<String>)>, String> {
    if !cfg!(target_arch = "x86_64") {
        notes.push("SIMD widths: not an x86-64 host; only the default build was compared".to_string());
        return Ok(Vec::new());
    }
    let target = crate::workspace::target_dir(root);
    let mut blocks = Vec::new();
    for (name, cpu, flag) in X86_WIDTHS {
        if !cpu_has(flag) {
            notes.push(format!("SIMD width {name}: this CPU has no {flag}; not run"));
            continue;
        }
        println!("$ RUSTFLAGS='-C target-cpu={cpu}' cargo run --release -p fewha-reference-lines");
        let out = Command::new(cargo)
            .current_dir(root)
            .env("RUSTFLAGS", format!("-C target-cpu={cpu}"))
            .env("CARGO_TARGET_DIR", target.join("simd").join(name))
            .args(["run", "--quiet", "--release", "-p", "fewha-reference-lines"])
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

/// Splits the GPU block off `blocks` into `others` (lavapipe: compared bit for bit) or into a
/// note and a bound check (another adapter).
fn sort_blocks(
    blocks: Vec<(String, Vec<String>)>,
    others: &mut Vec<(String, Vec<String>)>,
    notes: &mut Vec<String>,
    differences: &mut Vec<String>,
) {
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
}

/// Prints one table: the reference's fingerprints and `=` per platform where its line is the
/// same; every difference, missing or extra line goes to `differences`.
fn table(
    title: &str,
    (reference_name, reference): (&str, &[String]),
    others: &[(String, Vec<String>)],
    differences: &mut Vec<String>,
) {
    println!(
        "\n{title}, {} steps: {reference_name} fingerprints, `=` where a platform's line is identical",
        reference.len()
    );
    let width = others.iter().map(|(n, _)| n.len()).max().unwrap_or(9).max(9);
    print!("  {:>4}  {:<16}  {:<16}", "step", "commands", "state");
    for (name, _) in others {
        print!("  {name:>width$}");
    }
    println!();
    for (k, line) in reference.iter().enumerate() {
        print!("  {k:>4}  {:<16}  {:<16}", field(line, "commands"), field(line, "state"));
        for (name, lines) in others {
            match lines.get(k) {
                Some(l) if l == line => print!("  {:>width$}", "="),
                Some(l) => {
                    print!("  {:>width$}", "DIFF");
                    differences.push(format!("{title}: step {k}: {name} `{l}` against {reference_name} `{line}`"));
                }
                None => {
                    print!("  {:>width$}", "missing");
                    differences.push(format!("{title}: step {k}: {name} has no line"));
                }
            }
        }
        println!();
    }
    for (name, lines) in others {
        if lines.len() > reference.len() {
            differences.push(format!(
                "{title}: {name} has {} steps, {reference_name} {}",
                lines.len(),
                reference.len()
            ));
        }
    }
    if reference.iter().any(|l| !l.contains(" good ")) {
        differences.push(format!("{title}: the sequence had a bad frame"));
    }
}

/// The Cortex-A53 firmware's one-core run, started before the reference table: under
/// `-icount` QEMU runs one host thread for about a minute, which the reference table's builds
/// and runs share the machine with instead of waiting for it.
struct OneCoreRun {
    elf: PathBuf,
    run: std::thread::JoinHandle<Result<firmware_a53::Output, String>>,
}

/// Builds the Cortex-A53 firmware and starts its one-core run; `None` (with a note) without
/// QEMU for aarch64.
fn start_one_core_run(cargo: &str, root: &Path, notes: &mut Vec<String>) -> Result<Option<OneCoreRun>, String> {
    if let Some(reason) = firmware_a53::qemu_missing() {
        notes.push(format!("MAORY on the Cortex-A53: SKIP ({reason})"));
        return Ok(None);
    }
    let elf = firmware_a53::build(cargo, root, &[])?;
    let for_run = elf.clone();
    let run = std::thread::spawn(move || firmware_a53::run(&for_run, 1, true));
    Ok(Some(OneCoreRun { elf, run }))
}

/// The MAORY sequence on the Cortex-A53 firmware (1 core under `-icount`, for the instruction
/// counts, started by [`start_one_core_run`]; 4 cores) and the host's executors: the second
/// table.
fn maory(
    cargo: &str,
    root: &Path,
    started: Option<OneCoreRun>,
    notes: &mut Vec<String>,
    differences: &mut Vec<String>,
) -> Result<usize, String> {
    let Some(OneCoreRun { elf, run }) = started else {
        return Ok(0);
    };
    let four = firmware_a53::run(&elf, 4, false)?;
    let one = run.join().map_err(|_| "the one-core QEMU run's thread panicked".to_string())??;
    if four.cores != 4 {
        differences.push(format!("the Cortex-A53 firmware started {} of 4 cores", four.cores));
    }
    let mut blocks = host_blocks(cargo, root, &["--maory"])?;
    let (reference_name, reference) = blocks.remove(0);
    let mut others = vec![("a53-1core".to_string(), one.steps.clone()), ("a53-4cores".to_string(), four.steps.clone())];
    sort_blocks(blocks, &mut others, notes, differences);
    table("MAORY sequence (L = M = 6, n_s = 80, 4 iterations)", (&reference_name, &reference), &others, differences);
    let per_step: Vec<u64> = one.costs.iter().map(|t| t * firmware_a53::INSTRUCTIONS_PER_TICK).collect();
    let (lo, hi) = (per_step.iter().min().copied().unwrap_or(0), per_step.iter().max().copied().unwrap_or(0));
    notes.push(format!(
        "Cortex-A53, one core, QEMU -icount shift=0: {:.1} M instructions per step (min {lo}, max {hi}); plan built on the \
         target in {:.2} G instructions",
        per_step.iter().sum::<u64>() as f64 / per_step.len().max(1) as f64 / 1e6,
        (one.plan_ticks * firmware_a53::INSTRUCTIONS_PER_TICK) as f64 / 1e9
    ));
    notes.push(format!("Cortex-A53 stacks (painted): one core {:?} B, four cores {:?} B", one.stacks, four.stacks));
    let fault = firmware_a53::check_fault_handler(cargo, root)?;
    notes.push(format!(
        "Cortex-A53 vectors: a deliberate undefined instruction on a secondary gave `{fault}` and a failing exit"
    ));
    Ok(others.len() + 1)
}

/// Builds and runs everything, prints the tables; `Err` on any difference.
pub fn run(cargo: &str, root: &Path) -> Result<(), String> {
    let mut notes = Vec::new();
    let one_core_run = start_one_core_run(cargo, root, &mut notes)?;
    let elf = firmware::build(cargo, root)?;
    let fw = firmware::run(&elf)?;
    let mut blocks = host_blocks(cargo, root, &[])?;
    let (reference_name, reference) = blocks.remove(0);
    let mut others = vec![("firmware".to_string(), fw.steps)];
    // The GPU block: bit-identical on lavapipe; elsewhere its hashes differ and its largest
    // relative command difference must be under the documented bound.
    others.extend(simd_blocks(cargo, root, &mut notes)?);
    let mut differences = Vec::new();
    sort_blocks(blocks, &mut others, &mut notes, &mut differences);
    table("reference sequence", (&reference_name, &reference), &others, &mut differences);
    let fault = firmware::check_fault_handler(cargo, root)?;
    notes.push(format!("HardFault handler: a deliberate undefined instruction gave `{fault}` and a failing exit"));
    let maory_platforms = maory(cargo, root, one_core_run, &mut notes, &mut differences)?;
    for note in &notes {
        println!("{note}");
    }
    if differences.is_empty() {
        println!(
            "all equal: {} platforms x {} steps (reference), {maory_platforms} platforms x 20 steps (MAORY)",
            others.len() + 1,
            reference.len()
        );
        Ok(())
    } else {
        for d in &differences {
            eprintln!("  {d}");
        }
        Err(format!("{} difference(s) between the platforms", differences.len()))
    }
}
