//! The steps of `cargo xtask test` and `cargo xtask cross`, and the runner that times them and
//! prints the summary table.
//!
//! A step is an entry in a list: a name, a `skip_if` probe that returns the reason the step
//! cannot run on this machine (a missing tool, driver or emulator), and the function that runs
//! it. To add a check (equivalence under QEMU, the GPU executor on lavapipe, ...), write a probe
//! and a run function and add a [`Step`] to [`TEST_STEPS`]; the runner, the summary and
//! `--strict` (which turns every skip into a failure) need no change.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::Instant;

/// The bare-metal targets `fewha-core` must build for.
pub const TARGETS: &[&str] =
    &["thumbv7em-none-eabihf", "thumbv7m-none-eabi", "aarch64-unknown-none", "riscv32imac-unknown-none-elf"];

/// The rustup components the checks need.
const COMPONENTS: &[&str] = &["rustfmt", "clippy"];

/// What every step sees.
pub struct Ctx {
    /// The workspace root; every command runs there.
    pub root: PathBuf,
    /// The cargo to run: `$CARGO` when set (it is, under `cargo run`), else `cargo`.
    pub cargo: String,
    /// Extra arguments for `cargo test --workspace` (those after `--`).
    pub test_args: Vec<String>,
    /// Whether the python step builds the package with its `gpu` feature.
    pub python_gpu: bool,
}

impl Ctx {
    /// A context for the workspace at `root`.
    pub fn new(root: PathBuf, test_args: Vec<String>) -> Ctx {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
        Ctx { root, cargo, test_args, python_gpu: false }
    }

    /// The same, with the python step building the package with (`true`) or without its `gpu`
    /// feature.
    pub fn with_python_gpu(self, python_gpu: bool) -> Ctx {
        Ctx { python_gpu, ..self }
    }

    fn cargo(&self) -> Command {
        let mut cmd = Command::new(&self.cargo);
        cmd.current_dir(&self.root);
        cmd
    }
}

/// One named step.
pub struct Step {
    /// The name shown in the log and the summary.
    pub name: &'static str,
    /// `Some(reason)` when the step cannot run here; probed just before the step would run, so
    /// an earlier step (the toolchain) can still make it runnable.
    pub skip_if: fn(&Ctx) -> Option<String>,
    /// Runs the step; `Err` carries a one-line reason.
    pub run: fn(&Ctx) -> Result<(), String>,
}

/// `cargo xtask test`, in order.
pub const TEST_STEPS: &[Step] = &[
    Step { name: "toolchain", skip_if: skip_without_rustup, run: run_toolchain },
    Step { name: "fmt", skip_if: skip_without_rustfmt, run: run_fmt },
    Step { name: "codegen", skip_if: never, run: run_codegen_check },
    Step { name: "clippy-core", skip_if: skip_without_clippy, run: run_clippy_core },
    Step { name: "clippy", skip_if: skip_without_clippy, run: run_clippy_rest },
    Step { name: "no-gpu", skip_if: skip_without_clippy, run: run_clippy_without_gpu },
    Step { name: "test", skip_if: never, run: run_test },
    CROSS,
    EQUIV,
    PYTHON,
];

/// `cargo xtask python`.
pub const PYTHON_STEPS: &[Step] = &[PYTHON];

const PYTHON: Step = Step { name: "python", skip_if: skip_without_python, run: run_python };

fn skip_without_python(_: &Ctx) -> Option<String> {
    crate::python::missing()
}

fn run_python(ctx: &Ctx) -> Result<(), String> {
    crate::python::run_tests(&ctx.cargo, &ctx.root, ctx.python_gpu)
}

/// `cargo xtask cross`.
pub const CROSS_STEPS: &[Step] = &[CROSS];

const CROSS: Step = Step { name: "cross", skip_if: skip_cross, run: run_cross };

/// `cargo xtask equiv`.
pub const EQUIV_STEPS: &[Step] = &[EQUIV];

const EQUIV: Step = Step { name: "equiv", skip_if: skip_without_qemu, run: run_equiv };

enum Outcome {
    Ok,
    Fail(String),
    Skip(String),
}

/// Runs `steps` in order, keeps going after a failure, prints the summary, and returns the exit
/// code: failure if a step failed, or, when `strict`, if a step was skipped.
pub fn run_all(ctx: &Ctx, steps: &[Step], strict: bool) -> ExitCode {
    let mut results: Vec<(&'static str, Outcome, f64)> = Vec::new();
    for (i, step) in steps.iter().enumerate() {
        println!("\n==> [{}/{}] {}", i + 1, steps.len(), step.name);
        let start = Instant::now();
        let outcome = match (step.skip_if)(ctx) {
            Some(reason) => Outcome::Skip(reason),
            None => match (step.run)(ctx) {
                Ok(()) => Outcome::Ok,
                Err(reason) => Outcome::Fail(reason),
            },
        };
        let secs = start.elapsed().as_secs_f64();
        match &outcome {
            Outcome::Ok => println!("==> {}: ok ({secs:.1} s)", step.name),
            Outcome::Fail(reason) => println!("==> {}: FAIL: {reason} ({secs:.1} s)", step.name),
            Outcome::Skip(reason) => println!("==> {}: SKIP: {reason}", step.name),
        }
        results.push((step.name, outcome, secs));
    }

    let failed = results.iter().filter(|(_, o, _)| matches!(o, Outcome::Fail(_))).count();
    let skipped = results.iter().filter(|(_, o, _)| matches!(o, Outcome::Skip(_))).count();
    let rows: Vec<(&str, &str, String, String)> = results
        .iter()
        .map(|(name, outcome, secs)| {
            let (result, reason) = match outcome {
                Outcome::Ok => ("ok", String::new()),
                Outcome::Fail(reason) => ("FAIL", format!("({reason})")),
                Outcome::Skip(reason) => ("SKIP", format!("({reason})")),
            };
            (*name, result, format!("{secs:.1}"), reason)
        })
        .collect();
    let name_w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0).max(4);
    let secs_w = rows.iter().map(|r| r.2.len()).max().unwrap_or(0).max(3);
    println!("\nsummary");
    println!("  {:<name_w$}  result  {:>secs_w$}", "step", "s");
    for (name, result, secs, reason) in &rows {
        let line = format!("  {name:<name_w$}  {result:<6}  {secs:>secs_w$}  {reason}");
        println!("{}", line.trim_end());
    }
    let total: f64 = results.iter().map(|r| r.2).sum();
    println!("  {} ok, {failed} failed, {skipped} skipped in {total:.1} s", results.len() - failed - skipped);
    if failed > 0 {
        println!("result: FAIL");
        ExitCode::FAILURE
    } else if strict && skipped > 0 {
        println!("result: FAIL (--strict: {skipped} step(s) skipped)");
        ExitCode::FAILURE
    } else {
        println!("result: ok");
        ExitCode::SUCCESS
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers

/// Runs `cmd` with inherited output, after echoing it.
fn run(mut cmd: Command) -> Result<(), String> {
    let shown = show(&cmd);
    println!("$ {shown}");
    match cmd.status() {
        Ok(status) if status.success() => Ok(()),
        Ok(status) => match status.code() {
            Some(code) => Err(format!("`{shown}` exited with code {code}")),
            None => Err(format!("`{shown}` ended by {status}")),
        },
        Err(err) => Err(format!("`{shown}` could not start: {err}")),
    }
}

/// Runs `cmd` quietly and returns its stdout if it succeeded.
fn capture(mut cmd: Command) -> Option<String> {
    let out = cmd.stdin(Stdio::null()).stderr(Stdio::null()).output().ok()?;
    if out.status.success() {
        Some(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        None
    }
}

fn show(cmd: &Command) -> String {
    let mut shown = cmd.get_program().to_string_lossy().into_owned();
    if let Some(name) = Path::new(&shown).file_name() {
        // `$CARGO` is a full path into the toolchain; `cargo` reads better.
        if name == "cargo" {
            shown = "cargo".to_string();
        }
    }
    for arg in cmd.get_args() {
        shown.push(' ');
        shown.push_str(&arg.to_string_lossy());
    }
    shown
}

fn have_rustup() -> bool {
    capture(rustup(&["--version"])).is_some()
}

fn rustup(args: &[&str]) -> Command {
    let mut cmd = Command::new("rustup");
    cmd.args(args);
    cmd
}

/// Installs the rustup targets that are missing (no-op without rustup).
fn ensure_targets() -> Result<(), String> {
    if !have_rustup() {
        return Ok(());
    }
    let installed =
        capture(rustup(&["target", "list", "--installed"])).ok_or("`rustup target list --installed` failed")?;
    let missing: Vec<&str> = TARGETS.iter().copied().filter(|t| !installed.lines().any(|l| l.trim() == *t)).collect();
    if missing.is_empty() {
        println!("targets installed: {}", TARGETS.join(", "));
        return Ok(());
    }
    let mut cmd = rustup(&["target", "add"]);
    cmd.args(&missing);
    run(cmd)
}

/// Installs the rustup components that are missing.
fn ensure_components() -> Result<(), String> {
    let installed =
        capture(rustup(&["component", "list", "--installed"])).ok_or("`rustup component list --installed` failed")?;
    let missing: Vec<&str> = COMPONENTS
        .iter()
        .copied()
        .filter(|c| !installed.lines().any(|l| l.trim() == *c || l.trim().starts_with(&format!("{c}-"))))
        .collect();
    if missing.is_empty() {
        println!("components installed: {}", COMPONENTS.join(", "));
        return Ok(());
    }
    let mut cmd = rustup(&["component", "add"]);
    cmd.args(&missing);
    run(cmd)
}

/// Whether the standard library for `target` is installed (asks `$RUSTC` or `rustc`, not
/// rustup).
fn target_installed(target: &str) -> bool {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_string());
    let mut cmd = Command::new(rustc);
    cmd.args(["--print", "target-libdir", "--target", target]);
    match capture(cmd) {
        Some(dir) => Path::new(dir.trim()).is_dir(),
        None => false,
    }
}

// ---------------------------------------------------------------------------------------------
// Probes

fn never(_: &Ctx) -> Option<String> {
    None
}

fn skip_without_rustup(_: &Ctx) -> Option<String> {
    if have_rustup() {
        None
    } else {
        Some("rustup not found; targets and components not checked".to_string())
    }
}

fn skip_without_rustfmt(ctx: &Ctx) -> Option<String> {
    let mut cmd = ctx.cargo();
    cmd.args(["fmt", "--version"]);
    match capture(cmd) {
        Some(_) => None,
        None => Some("rustfmt not installed".to_string()),
    }
}

fn skip_without_clippy(ctx: &Ctx) -> Option<String> {
    let mut cmd = ctx.cargo();
    cmd.args(["clippy", "--version"]);
    match capture(cmd) {
        Some(_) => None,
        None => Some("clippy not installed".to_string()),
    }
}

fn skip_cross(_: &Ctx) -> Option<String> {
    if have_rustup() {
        return None; // missing targets get installed
    }
    let missing: Vec<&str> = TARGETS.iter().copied().filter(|t| !target_installed(t)).collect();
    if missing.is_empty() {
        None
    } else {
        Some(format!("no rustup, and targets not installed: {}", missing.join(", ")))
    }
}

fn skip_without_qemu(_: &Ctx) -> Option<String> {
    if let Some(reason) = crate::firmware::qemu_missing() {
        return Some(reason);
    }
    if !have_rustup() && !target_installed(crate::firmware::TARGET) {
        return Some(format!("no rustup, and target {} not installed", crate::firmware::TARGET));
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Steps

fn run_toolchain(_: &Ctx) -> Result<(), String> {
    ensure_components()?;
    ensure_targets()
}

fn run_fmt(ctx: &Ctx) -> Result<(), String> {
    let mut cmd = ctx.cargo();
    cmd.args(["fmt", "--all", "--", "--check"]);
    run(cmd)?;
    // The firmwares are their own workspaces, outside `--all`.
    for manifest in ["tests/firmware/Cargo.toml", "tests/firmware-a53/Cargo.toml"] {
        let mut cmd = ctx.cargo();
        cmd.args(["fmt", "--manifest-path", manifest, "--", "--check"]);
        run(cmd)?;
    }
    Ok(())
}

fn run_codegen_check(ctx: &Ctx) -> Result<(), String> {
    println!("$ cargo xtask codegen --check");
    crate::codegen::run(&ctx.root, true)
}

fn run_clippy_core(ctx: &Ctx) -> Result<(), String> {
    let mut cmd = ctx.cargo();
    cmd.args(["clippy", "-p", "fewha-core", "--all-targets", "--", "-D", "warnings"]);
    run(cmd)
}

fn run_clippy_rest(ctx: &Ctx) -> Result<(), String> {
    // The core was linted (warnings denied) by the step before; warnings are allowed here, but
    // errors (including lints a crate sets to `deny`) fail the step.
    // fewha-py's `gpu` feature on, so that its GPU executor's sources are linted too (the
    // no-gpu step lints the CLI and the extension without it, which the python step builds).
    let mut cmd = ctx.cargo();
    cmd.args(["clippy", "--workspace", "--exclude", "fewha-core", "--all-targets", "--features", "fewha-py/gpu"]);
    run(cmd)
}

fn run_test(ctx: &Ctx) -> Result<(), String> {
    let mut cmd = ctx.cargo();
    // fewha-py's tests are the Python ones (the python step); its cdylib has no Rust tests.
    cmd.args(["test", "--workspace", "--exclude", "fewha-py"]);
    cmd.args(&ctx.test_args);
    run(cmd)
}

/// The CLI and the Python extension without their `gpu` features (no wgpu): they must build
/// and lint clean. (The extension keeps `extension-module`, its other default feature.)
fn run_clippy_without_gpu(ctx: &Ctx) -> Result<(), String> {
    let mut cmd = ctx.cargo();
    cmd.args(["clippy", "-p", "fewha-cli", "-p", "fewha-py", "--no-default-features"]);
    cmd.args(["--features", "fewha-py/extension-module", "--all-targets", "--", "-D", "warnings"]);
    run(cmd)
}

fn run_cross(ctx: &Ctx) -> Result<(), String> {
    ensure_targets()?;
    // The core alone: a workspace-wide build for a bare-metal target fails on the std crates
    // and would merge their features into the core's.
    let mut failed = Vec::new();
    for target in TARGETS {
        let mut cmd = ctx.cargo();
        cmd.args(["build", "-p", "fewha-core", "--target", target, "--release"]);
        if let Err(reason) = run(cmd) {
            eprintln!("cross: {target}: {reason}");
            failed.push(*target);
        }
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(format!("fewha-core did not build for {}", failed.join(", ")))
    }
}

fn run_equiv(ctx: &Ctx) -> Result<(), String> {
    ensure_targets()?;
    crate::equiv::run(&ctx.cargo, &ctx.root)
}
