//! Project automation for fewha, in matklad's `cargo xtask` style: one std-only binary with
//! subcommands, reached through the cargo alias in `.cargo/config.toml`.
//!
//! - `cargo xtask test [--strict] [-- ARGS]`: every check, in order, with a summary table.
//! - `cargo xtask cross`: builds `fewha-core` alone for the bare-metal targets.
//! - `cargo xtask equiv`: the reference sequence on the firmware (QEMU) and every host
//!   executor, step by step, as a table; fails on any difference.
//! - `cargo xtask footprint [...]`: the static-memory audit (buffers, worst cases, the
//!   firmware's ELF sections and stack high-water mark).
//! - `cargo xtask bench [--steps N] [--quick]`: the paper's benchmark studies on the CPU.
//! - `cargo xtask gpu [--steps N]`: the GPU checks and benchmark for a machine with a GPU.
//! - `cargo xtask tidy`: the source-hygiene checks (also run by `cargo test` as a `#[test]`).
//! - `cargo xtask codegen [--check]`: writes (or checks) the GPU kernels' generated WGSL header.

mod bench;
mod codegen;
mod equiv;
mod firmware;
mod firmware_a53;
mod footprint;
mod gpu;
mod python;
mod steps;
mod tidy;

use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "\
usage: cargo xtask <command> [options]

commands:
  test [--strict] [-- ARGS]  run every check in order: toolchain (targets, rustfmt, clippy),
                             fmt, codegen --check, clippy (core with -D warnings, then the
                             rest, then the CLI without its gpu feature), the test suite
                             (`cargo test --workspace ARGS`), the cross build, equiv
                             (the firmware, the SIMD builds and lavapipe against the host),
                             and python (the package and its tests); prints a summary table. Exits non-zero if a step failed, or,
                             with --strict, if a step was skipped.
  cross                      build fewha-core alone, in release, for the bare-metal targets
                             (thumbv7em-none-eabihf, thumbv7m-none-eabi, aarch64-unknown-none,
                             riscv32imac-unknown-none-elf), installing missing targets first
  equiv                      the reference closed-loop sequence on the firmware under QEMU
                             (mps2-an386, Cortex-M4F) and on the host's serial executor and
                             thread pool (1, 2, 7 threads): a table of per-step hashes of the
                             mirror commands and the state; fails on any difference
  python                     the Python package as a user installs it (`pip install ./fewha-py`
                             into a fresh virtual environment) and its pytest tests: bit
                             equality with the Rust lines, the CLI's summary, bad input, the
                             GIL released, zero-copy slopes
  footprint [--preset NAME | --config FILE] [--layers L] [--iterations N]
            [--subapertures NS] [--json]
                             every buffer of the configuration (default: the firmware's),
                             the MAORY worst cases, and for the firmware the ELF's .data/.bss
                             against the table and the stack high-water mark of one step
  gpu [--steps N]            the device-machine script: the GPU against the core (reference
                             sequence, MAORY), and `fewha bench --executor gpu` beside the
                             thread pool on the same machine
  soak [--steps N]           at least 10^5 closed-loop steps with injected bad frames: state
                             finite, residual bounded, the carried PCG residual against the
                             true one, bit-identical to an unmonitored twin (not in `test`)
  codegen [--check]          write fewha-gpu/src/generated.wgsl (the WGSL header: record
                             offsets, shared constants, bindings, kernel argument structs)
                             from fewha-gpu/src/abi.rs; --check writes nothing and fails if
                             the committed file differs
  tidy                       run the source-hygiene checks (module docs, no std/alloc, no
                             panics or FMA in the core, whitespace, design-section references,
                             the tests the reliability catalogue names) and list the findings
  bench [--steps N] [--quick] the benchmark studies (threads, layers, iterations, n_s,
                             operators, dense MVM) with the release `fewha bench`
  help                       print this text
";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (command, rest) = match args.split_first() {
        Some((command, rest)) => (command.as_str(), rest),
        None => ("help", &[][..]),
    };
    match command {
        "help" | "-h" | "--help" => {
            print!("{USAGE}");
            ExitCode::SUCCESS
        }
        "test" => {
            let mut strict = false;
            let mut extra = Vec::new();
            let mut iter = rest.iter();
            while let Some(arg) = iter.next() {
                match arg.as_str() {
                    "--strict" => strict = true,
                    "--" => {
                        extra.extend(iter.by_ref().cloned());
                    }
                    other => return usage_error(&format!("unknown option to `test`: {other}")),
                }
            }
            if strict {
                // Strict runs must not skip the GPU checks (tests and equiv read this).
                std::env::set_var("FEWHA_REQUIRE_GPU", "1");
            }
            let ctx = steps::Ctx::new(workspace_root(), extra);
            steps::run_all(&ctx, steps::TEST_STEPS, strict)
        }
        "cross" => {
            if let Some(other) = rest.first() {
                return usage_error(&format!("`cross` takes no arguments, got {other}"));
            }
            let ctx = steps::Ctx::new(workspace_root(), Vec::new());
            steps::run_all(&ctx, steps::CROSS_STEPS, false)
        }
        "equiv" => {
            if let Some(other) = rest.first() {
                return usage_error(&format!("`equiv` takes no arguments, got {other}"));
            }
            let ctx = steps::Ctx::new(workspace_root(), Vec::new());
            steps::run_all(&ctx, steps::EQUIV_STEPS, true)
        }
        "python" => {
            if let Some(other) = rest.first() {
                return usage_error(&format!("`python` takes no arguments, got {other}"));
            }
            let ctx = steps::Ctx::new(workspace_root(), Vec::new());
            steps::run_all(&ctx, steps::PYTHON_STEPS, true)
        }
        "footprint" => footprint::run(&workspace_root(), rest),
        "gpu" => gpu::run_all(&workspace_root(), rest),
        "soak" => soak(rest),
        "tidy" => {
            if let Some(other) = rest.first() {
                return usage_error(&format!("`tidy` takes no arguments, got {other}"));
            }
            let problems = tidy::check_all(&workspace_root());
            if problems.is_empty() {
                println!("tidy: ok");
                ExitCode::SUCCESS
            } else {
                for problem in &problems {
                    eprintln!("{problem}");
                }
                eprintln!("tidy: {} problem(s)", problems.len());
                ExitCode::FAILURE
            }
        }
        "bench" => bench::run(&workspace_root(), rest),
        "codegen" => {
            let check = match rest {
                [] => false,
                [flag] if flag == "--check" => true,
                [other, ..] => return usage_error(&format!("unknown option to `codegen`: {other}")),
            };
            match codegen::run(&workspace_root(), check) {
                Ok(()) => ExitCode::SUCCESS,
                Err(reason) => {
                    eprintln!("error: {reason}");
                    ExitCode::FAILURE
                }
            }
        }
        other => usage_error(&format!("unknown command: {other}")),
    }
}

/// `cargo xtask soak [--steps N] [--check-every K] [--bad-every B]`: the release soak binary.
fn soak(args: &[String]) -> ExitCode {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = std::process::Command::new(cargo)
        .current_dir(workspace_root())
        .args(["run", "--release", "-p", "fewha-tests", "--bin", "fewha-soak", "--"])
        .args(args)
        .status();
    match status {
        Ok(s) if s.success() => ExitCode::SUCCESS,
        _ => ExitCode::FAILURE,
    }
}

fn usage_error(message: &str) -> ExitCode {
    eprintln!("error: {message}\n");
    eprint!("{USAGE}");
    ExitCode::from(2)
}

/// The workspace root: the parent of this crate's manifest directory.
pub fn workspace_root() -> PathBuf {
    let manifest_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    match manifest_dir.parent() {
        Some(root) => root.to_path_buf(),
        None => manifest_dir,
    }
}
