//! The bare-metal firmware (`tests/firmware`) from the host: building it, running it under
//! QEMU (`mps2-an386`, Cortex-M4F) under a timeout, parsing its semihosting output, and
//! reading the sizes of its static sections from the ELF.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use object::{Object, ObjectSection};

/// The firmware's target.
pub const TARGET: &str = "thumbv7em-none-eabihf";

/// Seconds QEMU may run before it is killed (the firmware takes well under one).
const QEMU_TIMEOUT_S: &str = "120";

/// What the firmware printed.
pub struct Output {
    /// The core's footprint as computed on the target: plan, state, scratch, total bytes.
    pub footprint: [usize; 4],
    /// Bytes of the firmware's own input buffer (the slopes), outside the core's footprint.
    pub inputs: usize,
    /// The per-step lines (`step k ...`).
    pub steps: Vec<String>,
    /// Deepest stack use of one step below its caller's frame, bytes.
    pub stack_step: usize,
    /// Stack in use by `main` (and the reset handler) at the call of a step, bytes.
    pub stack_frame: usize,
}

/// Why QEMU cannot run here, if it cannot.
pub fn qemu_missing() -> Option<String> {
    let probe = |program: &str| {
        Command::new(program)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if !probe("qemu-system-arm") {
        return Some("qemu-system-arm not found (Debian package qemu-system-arm)".to_string());
    }
    if !probe("timeout") {
        return Some("`timeout` not found (coreutils)".to_string());
    }
    None
}

/// The firmware's package directory.
pub fn dir(root: &Path) -> PathBuf {
    root.join("tests/firmware")
}

/// Builds the firmware in release and returns the ELF's path. Runs cargo inside the firmware's
/// directory, so that its `.cargo/config.toml` (target, linker script) applies.
pub fn build(cargo: &str, root: &Path) -> Result<PathBuf, String> {
    build_with(cargo, root, "target", &[])
}

/// [`build`] into `target_dir` (relative to the firmware) with extra cargo arguments.
fn build_with(cargo: &str, root: &Path, target_dir: &str, extra: &[&str]) -> Result<PathBuf, String> {
    let dir = dir(root);
    let mut cmd = Command::new(cargo);
    cmd.current_dir(&dir).args(["build", "--release", "--target", TARGET, "--target-dir", target_dir]).args(extra);
    // A target directory inherited from the workspace build would mix the two workspaces.
    cmd.env_remove("CARGO_TARGET_DIR");
    eprintln!("$ (cd tests/firmware && cargo build --release --target {TARGET} {})", extra.join(" "));
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("the firmware did not build".to_string());
    }
    Ok(dir.join(target_dir).join(TARGET).join("release/fewha-firmware"))
}

/// Runs the ELF under QEMU and parses its output; fails on a non-zero exit (an error, a panic
/// or a HardFault, which the firmware reports), on a timeout, or on missing lines.
pub fn run(elf: &Path) -> Result<Output, String> {
    let mut cmd = Command::new("timeout");
    cmd.args([QEMU_TIMEOUT_S, "qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(elf)
        .stdin(Stdio::null());
    eprintln!("$ timeout {QEMU_TIMEOUT_S} qemu-system-arm -machine mps2-an386 ... -kernel {}", elf.display());
    let out = cmd.output().map_err(|e| format!("cannot run QEMU: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    outcome(&text, &out, QEMU_TIMEOUT_S, &["error", "panicked"])?;
    parse(&text)
}

/// A firmware run's verdict from its semihosting `text` and QEMU's exit: the first line that
/// starts with one of `failures` (what the firmware prints before a failing exit), a timeout,
/// or any other non-zero exit is an `Err`.
pub fn outcome(text: &str, out: &std::process::Output, timeout_s: &str, failures: &[&str]) -> Result<(), String> {
    if let Some(error) = text.lines().find(|l| failures.iter().any(|f| l.starts_with(f))) {
        return Err(format!("the firmware reported: {error}"));
    }
    match out.status.code() {
        Some(0) => Ok(()),
        Some(124) => Err(format!("QEMU timed out after {timeout_s} s")),
        code => Err(format!(
            "QEMU exited with {code:?}: {}{}",
            text.lines().last().unwrap_or(""),
            String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
        )),
    }
}

/// Builds the firmware with the `fault-check` feature (an undefined instruction after the first
/// line) and checks that the HardFault handler reports it and QEMU exits with a failure.
pub fn check_fault_handler(cargo: &str, root: &Path) -> Result<String, String> {
    // The firmware's own target directory: only the firmware crate differs with the feature,
    // so its dependencies (the core above all) are the normal build's. Cargo links the normal
    // ELF back in place at the next plain build; the faulting one is run from its copy.
    let built = build_with(cargo, root, "target", &["--features", "fault-check"])?;
    let elf = built.with_file_name("fewha-firmware-fault-check");
    std::fs::copy(&built, &elf).map_err(|e| format!("copying {} to {}: {e}", built.display(), elf.display()))?;
    match run(&elf) {
        Err(reason) if reason.contains("HardFault") => Ok(reason),
        Err(reason) => Err(format!("the faulting firmware failed, but not through the HardFault handler: {reason}")),
        Ok(_) => Err("the faulting firmware exited with success".to_string()),
    }
}

fn parse(text: &str) -> Result<Output, String> {
    let numbers = |line: &str| -> Vec<usize> { line.split_whitespace().filter_map(|w| w.parse().ok()).collect() };
    let footprint = text
        .lines()
        .find(|l| l.starts_with("footprint "))
        .map(numbers)
        .and_then(|n| <[usize; 4]>::try_from(n).ok())
        .ok_or("the firmware printed no footprint line")?;
    let inputs = match text.lines().find(|l| l.starts_with("inputs ")).map(numbers).as_deref() {
        Some([bytes]) => *bytes,
        _ => return Err("the firmware printed no inputs line".to_string()),
    };
    let (stack_step, stack_frame) = match text.lines().find(|l| l.starts_with("stack ")).map(numbers).as_deref() {
        Some([step, frame]) => (*step, *frame),
        _ => return Err("the firmware printed no stack line".to_string()),
    };
    if !text.lines().any(|l| l == "done") {
        return Err("the firmware did not finish (no `done` line)".to_string());
    }
    let steps = text.lines().filter(|l| l.starts_with("step ")).map(str::to_string).collect();
    Ok(Output { footprint, inputs, steps, stack_step, stack_frame })
}

/// Sizes of the ELF's static sections: (`.data`, `.bss`, `.uninit`) in bytes.
pub fn static_sections(elf: &Path) -> Result<(u64, u64, u64), String> {
    let bytes = std::fs::read(elf).map_err(|e| format!("cannot read {}: {e}", elf.display()))?;
    let file = object::File::parse(&*bytes).map_err(|e| format!("{} is not an ELF: {e}", elf.display()))?;
    let size = |name: &str| file.section_by_name(name).map_or(0, |s| s.size());
    Ok((size(".data"), size(".bss"), size(".uninit")))
}

#[cfg(test)]
mod tests {
    #[test]
    fn parses_the_firmware_output() {
        let text =
            "footprint plan 1 state 2 scratch 3 total 6\ninputs 8\nstep 0 good iterations 4 commands 00 state 11\n\
                    stack 100 frame 20\ndone\n";
        let out = super::parse(text).expect("parses");
        assert_eq!(out.footprint, [1, 2, 3, 6]);
        assert_eq!(out.inputs, 8);
        assert_eq!(out.steps.len(), 1);
        assert_eq!((out.stack_step, out.stack_frame), (100, 20));
        assert!(super::parse("footprint plan 1 state 2 scratch 3 total 6\nstack 1 frame 2\n").is_err());
    }
}
