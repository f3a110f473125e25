//! The multi-core bare-metal firmware (`tests/firmware-a53`) from the host: building it,
//! running it under QEMU (`virt`, Cortex-A53, `-smp N`) under a timeout, parsing its
//! semihosting output. It runs the MAORY sequence (`fewha_core::reference::MAORY`).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The firmware's target.
pub const TARGET: &str = "aarch64-unknown-none";

/// Seconds QEMU may run before it is killed (a MAORY run takes about 20 s on the two-core VM).
const QEMU_TIMEOUT_S: &str = "600";

/// Virtual-counter ticks per second on QEMU `virt` (CNTFRQ_EL0, 62.5 MHz): under `-icount
/// shift=0` one instruction is one nanosecond, so a tick is 16 instructions.
pub const INSTRUCTIONS_PER_TICK: u64 = 16;

/// Stack bound per core (of the 1 MiB each has): the footprint audit fails above it.
pub const STACK_BOUND: usize = 256 * 1024;

/// What the firmware printed.
pub struct Output {
    /// The core's footprint as computed on the target: plan, state, scratch, total bytes.
    pub footprint: [usize; 4],
    /// Bytes of the firmware's own slope buffer.
    pub inputs: usize,
    /// Cores the run used.
    pub cores: usize,
    /// Virtual-counter ticks of the plan build on the target.
    pub plan_ticks: u64,
    /// The per-step lines (`step k ...`).
    pub steps: Vec<String>,
    /// Virtual-counter ticks per step.
    pub costs: Vec<u64>,
    /// Stack high-water mark per core, bytes.
    pub stacks: Vec<usize>,
}

/// Why it cannot run here, if it cannot.
pub fn qemu_missing() -> Option<String> {
    let ok = Command::new("qemu-system-aarch64")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    (!ok).then(|| "qemu-system-aarch64 not found (Debian package qemu-system-arm)".to_string())
}

/// The firmware's package directory.
pub fn dir(root: &Path) -> PathBuf {
    root.join("tests/firmware-a53")
}

/// Builds the firmware in release (with `features`) and returns the ELF's path.
///
/// Every feature set builds in the firmware's one target directory: the features are the
/// firmware crate's own, so its dependencies (the core above all) are built once. The ELF of
/// a build with features is a copy named after them (`fewha-firmware-a53-fault-check`), since
/// cargo links each build's ELF to the same place.
pub fn build(cargo: &str, root: &Path, features: &[&str]) -> Result<PathBuf, String> {
    let target_dir = "target";
    let mut cmd = Command::new(cargo);
    cmd.current_dir(dir(root)).args(["build", "--release", "--target", TARGET, "--target-dir", target_dir]);
    if !features.is_empty() {
        cmd.args(["--features", &features.join(",")]);
    }
    cmd.env_remove("CARGO_TARGET_DIR");
    eprintln!("$ (cd tests/firmware-a53 && cargo build --release --target {TARGET} {})", features.join(" "));
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("the Cortex-A53 firmware did not build".to_string());
    }
    let elf = dir(root).join(target_dir).join(TARGET).join("release/fewha-firmware-a53");
    if features.is_empty() {
        return Ok(elf);
    }
    let copy = elf.with_file_name(format!("fewha-firmware-a53-{}", features.join("-")));
    std::fs::copy(&elf, &copy).map_err(|e| format!("copying {} to {}: {e}", elf.display(), copy.display()))?;
    Ok(copy)
}

/// Runs the ELF on `cores` emulated cores (with `icount`: one instruction per nanosecond of
/// virtual time, so that the counter counts instructions) and parses its output; fails on a
/// non-zero exit (an error, a panic or an exception on any core, which the firmware reports),
/// on a timeout, or on missing lines.
pub fn run(elf: &Path, cores: usize, icount: bool) -> Result<Output, String> {
    let smp = cores.to_string();
    let mut cmd = Command::new("timeout");
    cmd.args([QEMU_TIMEOUT_S, "qemu-system-aarch64", "-machine", "virt", "-cpu", "cortex-a53", "-smp", &smp]).args([
        "-m",
        "256M",
        "-nographic",
        "-nic",
        "none",
        "-semihosting",
    ]);
    if icount {
        cmd.args(["-icount", "shift=0"]);
    }
    cmd.arg("-kernel").arg(elf).stdin(Stdio::null());
    let shown = if icount { " -icount shift=0" } else { "" };
    eprintln!("$ timeout {QEMU_TIMEOUT_S} qemu-system-aarch64 -machine virt -cpu cortex-a53 -smp {cores}{shown} ... -kernel {}", elf.display());
    let out = cmd.output().map_err(|e| format!("cannot run QEMU: {e}"))?;
    // QEMU's semihosting console for this machine is its standard error.
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    crate::firmware::outcome(&text, &out, QEMU_TIMEOUT_S, &["error", "panic", "fault"])?;
    parse(&text)
}

/// Builds the firmware with `fault-check` (an undefined instruction on a secondary core once
/// the team runs) and checks that the vectors report it and QEMU exits with a failure.
pub fn check_fault_handler(cargo: &str, root: &Path) -> Result<String, String> {
    let elf = build(cargo, root, &["fault-check"])?;
    match run(&elf, 4, false) {
        Err(reason) if reason.contains("fault core") => Ok(reason),
        Err(reason) => Err(format!("the faulting firmware failed, but not through the vectors: {reason}")),
        Ok(_) => Err("the faulting firmware exited with success".to_string()),
    }
}

fn parse(text: &str) -> Result<Output, String> {
    let numbers = |line: &str| -> Vec<u64> { line.split_whitespace().filter_map(|w| w.parse().ok()).collect() };
    let single = |prefix: &str| -> Option<u64> {
        match text.lines().find(|l| l.starts_with(prefix)).map(numbers).as_deref() {
            Some([n]) => Some(*n),
            _ => None,
        }
    };
    let footprint = text
        .lines()
        .find(|l| l.starts_with("footprint "))
        .map(numbers)
        .and_then(|n| <[u64; 4]>::try_from(n).ok())
        .ok_or("the firmware printed no footprint line")?
        .map(|n| n as usize);
    let inputs = single("inputs ").ok_or("the firmware printed no inputs line")? as usize;
    let cores = single("cores ").ok_or("the firmware printed no cores line")? as usize;
    let plan_ticks = single("plan ticks ").ok_or("the firmware printed no plan line")?;
    if !text.lines().any(|l| l == "done") {
        return Err("the firmware did not finish (no `done` line)".to_string());
    }
    let steps: Vec<String> = text.lines().filter(|l| l.starts_with("step ")).map(str::to_string).collect();
    let costs: Vec<u64> =
        text.lines().filter(|l| l.starts_with("cost ")).filter_map(|l| numbers(l).get(1).copied()).collect();
    let mut stacks = Vec::new();
    for line in text.lines().filter(|l| l.starts_with("stack core ")) {
        match numbers(line).as_slice() {
            [core, bytes] if *core as usize == stacks.len() => stacks.push(*bytes as usize),
            _ => return Err(format!("unexpected stack line `{line}`")),
        }
    }
    if stacks.len() != cores || costs.len() != steps.len() {
        return Err(format!(
            "{} stack lines for {cores} cores, {} costs for {} steps",
            stacks.len(),
            costs.len(),
            steps.len()
        ));
    }
    Ok(Output { footprint, inputs, cores, plan_ticks, steps, costs, stacks })
}

#[cfg(test)]
mod tests {
    #[test]
    fn parses_the_firmware_output() {
        let text = "footprint plan 1 state 2 scratch 3 total 6\ninputs 8\ncores 2\nplan ticks 99\n\
                    step 0 good iterations 4 commands 00 state 11\ncost 0 ticks 7\nstack core 0 100\n\
                    stack core 1 50\ndone\n";
        let out = super::parse(text).expect("parses");
        assert_eq!(out.footprint, [1, 2, 3, 6]);
        assert_eq!((out.inputs, out.cores, out.plan_ticks), (8, 2, 99));
        assert_eq!(
            (out.steps.len(), out.costs.as_slice(), out.stacks.as_slice()),
            (1, &[7u64][..], &[100usize, 50][..])
        );
        assert!(super::parse("footprint plan 1 state 2 scratch 3 total 6\ninputs 8\ncores 2\n").is_err());
    }
}
