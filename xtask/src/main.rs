//! Project automation for fewha, in matklad's `cargo xtask` style: one binary with
//! subcommands, reached through the cargo alias in `.cargo/config.toml`.
//!
//! The commands and their flags are declared once, in [`flags`]: `cargo xtask help` lists
//! them, `cargo xtask help COMMAND` (or `COMMAND --help`) explains one, and `cargo xtask docs`
//! writes the same list into README.md and docs/design.md (`cargo xtask tidy` checks it
//! there). This file only dispatches.

mod bench;
mod codegen;
mod docs;
mod equiv;
mod firmware;
mod firmware_a53;
mod flags;
mod footprint;
mod gpu;
mod python;
mod steps;
mod tidy;
mod workspace;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, Parser};

use flags::{Command, Xtask};

fn main() -> ExitCode {
    let Some(command) = Xtask::parse().command else {
        // No command: the help, as `cargo xtask help` prints it.
        let _ = Xtask::command().print_help();
        return ExitCode::SUCCESS;
    };
    let root = workspace_root();
    match command {
        Command::Test { strict, args } => {
            if strict {
                // Strict runs must not skip the GPU checks (tests and equiv read this).
                std::env::set_var("FEWHA_REQUIRE_GPU", "1");
            }
            steps::run_all(&steps::Ctx::new(root, args), steps::TEST_STEPS, strict)
        }
        Command::Cross => steps::run_all(&steps::Ctx::new(root, Vec::new()), steps::CROSS_STEPS, false),
        Command::Equiv => steps::run_all(&steps::Ctx::new(root, Vec::new()), steps::EQUIV_STEPS, true),
        Command::Python { gpu } => {
            steps::run_all(&steps::Ctx::new(root, Vec::new()).with_python_gpu(gpu), steps::PYTHON_STEPS, true)
        }
        Command::Footprint(args) => footprint::run(&root, &args),
        Command::Gpu { steps } => gpu::run_all(&root, steps),
        Command::Soak(args) => soak(&root, &args.forwarded()),
        Command::Codegen { check } => report(codegen::run(&root, check)),
        Command::Docs { check } => report(docs::run(&root, check)),
        Command::Tidy => tidy(&root),
        Command::Bench { steps, quick } => bench::run(&root, steps, quick),
    }
}

/// `cargo xtask tidy`: the findings, one a line.
fn tidy(root: &std::path::Path) -> ExitCode {
    let problems = tidy::check_all(root);
    if problems.is_empty() {
        println!("tidy: ok");
        return ExitCode::SUCCESS;
    }
    for problem in &problems {
        eprintln!("{problem}");
    }
    eprintln!("tidy: {} problem(s)", problems.len());
    ExitCode::FAILURE
}

/// The release soak binary with `args`.
fn soak(root: &std::path::Path, args: &[String]) -> ExitCode {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = std::process::Command::new(cargo)
        .current_dir(root)
        .args(["run", "--release", "-p", "fewha-tests", "--bin", "fewha-soak", "--"])
        .args(args)
        .status();
    match status {
        Ok(s) if s.success() => ExitCode::SUCCESS,
        _ => ExitCode::FAILURE,
    }
}

/// Success, or the error on stderr and a failure.
fn report(result: Result<(), String>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(reason) => {
            eprintln!("error: {reason}");
            ExitCode::FAILURE
        }
    }
}

/// The workspace root: the parent of this crate's manifest directory.
pub fn workspace_root() -> PathBuf {
    let manifest_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    match manifest_dir.parent() {
        Some(root) => root.to_path_buf(),
        None => manifest_dir,
    }
}
