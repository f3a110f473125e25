//! The one declaration of xtask's commands and flags (clap derive): `main` parses the command
//! line with it, `cargo xtask help` and every `--help` print it, and [`command_table`] renders
//! it as the markdown table that `cargo xtask docs` writes into README.md and docs/design.md
//! (and `cargo xtask tidy` checks there).
//!
//! A command's doc comment is its help: the first line is the one-line summary (the table's
//! "what" column), the paragraphs after it the long help of `cargo xtask help COMMAND`.

use clap::{Args, CommandFactory, Parser, Subcommand};

/// Project automation for fewha: `cargo xtask <command>` (the alias is in `.cargo/config.toml`).
#[derive(Debug, Parser)]
#[command(name = "xtask", bin_name = "cargo xtask")]
pub struct Xtask {
    /// The command; none prints this help.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Every check in order, then a summary table (ok / FAIL / SKIP with the reason, seconds
    /// per step).
    ///
    /// The steps: toolchain (rustup targets and components), fmt, codegen --check, clippy
    /// (fewha-core with -D warnings, then the rest, then the CLI and the Python extension
    /// without their gpu features), the test suite (`cargo test --workspace ARGS`), the cross
    /// build, equiv (the firmwares, the SIMD builds and lavapipe against the host) and python
    /// (the package and its tests).
    /// Exits non-zero if a step failed, or, with --strict, if a step was skipped.
    Test {
        /// A skipped step fails the run, and the GPU checks may not skip (FEWHA_REQUIRE_GPU).
        #[arg(long)]
        strict: bool,
        /// Extra arguments for `cargo test --workspace` (after `--`, e.g. `-- --release`).
        #[arg(last = true, value_name = "ARGS")]
        args: Vec<String>,
    },
    /// Builds fewha-core alone, in release, for the bare-metal targets.
    ///
    /// thumbv7em-none-eabihf, thumbv7m-none-eabi, aarch64-unknown-none and
    /// riscv32imac-unknown-none-elf, installing missing targets first.
    Cross,
    /// The reference sequence on the firmwares (QEMU), the SIMD builds and every host executor,
    /// step by step, as a table; fails on any difference.
    ///
    /// The Cortex-M4F firmware (mps2-an386), the host's serial executor, thread pool and team
    /// (1, 2, 7 threads), the GPU (bit for bit on lavapipe) and the core built for the x86-64
    /// baseline, AVX2 and AVX-512; then MAORY on the Cortex-A53 firmware (1 and 4 cores).
    Equiv,
    /// The Python package as a user installs it (`pip install "./fewha-py[soapy,specula]"`
    /// into a fresh virtual environment) and its pytest tests.
    ///
    /// Bit equality with the Rust lines, the CLI's summary, bad input, the GIL released,
    /// zero-copy slopes, fewha inside soapy and SPECULA (the calibration checks and a short
    /// LTAO loop against each host's own reconstructor). The package is built with its
    /// default features (no GPU executor);
    /// the fmt and clippy steps check the extension's sources with and without `gpu`.
    Python {
        /// Build the package with its `gpu` feature (`MATURIN_PEP517_ARGS="--features gpu"`);
        /// the GPU test may then not skip.
        #[arg(long)]
        gpu: bool,
    },
    /// The static-memory audit: every buffer of the configuration, the MAORY worst cases, and
    /// the firmwares' ELF statics and stacks.
    ///
    /// Without a scenario the configuration is the firmware's reference configuration. For the
    /// firmwares, the ELF's .data/.bss against the core's footprint and the stack high-water
    /// mark of one step (under QEMU).
    Footprint(FootprintArgs),
    /// The device-machine script: the GPU against the core (reference sequence, MAORY), and
    /// `fewha bench --executor gpu` beside the thread pool.
    Gpu {
        /// Timed steps of each benchmark.
        #[arg(long, value_name = "N", default_value_t = 2000)]
        steps: usize,
    },
    /// At least 10^5 closed-loop steps with injected bad frames (not in `test`).
    ///
    /// State finite, residual bounded, the carried PCG residual against the true one, recovery
    /// after a reset, the unseen modes, bit-identical to an unmonitored twin. Runs the release
    /// `fewha-soak`.
    Soak(SoakArgs),
    /// Writes fewha-gpu/src/generated.wgsl (the GPU kernels' WGSL header) from
    /// fewha-gpu/src/abi.rs.
    ///
    /// The header holds the record offsets, shared constants, bindings and kernel argument
    /// structs.
    Codegen {
        /// Write nothing; fail if the committed file differs.
        #[arg(long)]
        check: bool,
    },
    /// Writes the generated blocks of the docs: the command table (README.md,
    /// docs/design.md) and the arena table (docs/design.md, from fewha-core's layout doc).
    Docs {
        /// Write nothing; fail if a block differs.
        #[arg(long)]
        check: bool,
    },
    /// The source-hygiene checks, listing the findings (also run by `cargo test`).
    ///
    /// Module docs, whitespace, design-section references, the tests the reliability catalogue
    /// names, the generated doc blocks, and every `cargo xtask` command line in the docs. What
    /// clippy can check (no std in the no_std crates, no panics, mul_add or reduce_add in the
    /// core) is clippy's: see clippy.toml.
    Tidy,
    /// The benchmark studies (threads, layers, iterations, n_s, operators, dense MVM) with the
    /// release `fewha bench`.
    Bench {
        /// Timed steps per case.
        #[arg(long, value_name = "N", default_value_t = 2000)]
        steps: usize,
        /// One case per study.
        #[arg(long)]
        quick: bool,
    },
}

/// `cargo xtask footprint`'s flags, passed on to `fewha footprint`.
#[derive(Debug, Args)]
pub struct FootprintArgs {
    /// A built-in scenario.
    #[arg(long, value_name = "NAME", conflicts_with = "config")]
    pub preset: Option<String>,
    /// A scenario file.
    #[arg(long, value_name = "FILE")]
    pub config: Option<String>,
    /// Reconstructed layers (and mirrors) of the MAORY family.
    #[arg(long, value_name = "L")]
    pub layers: Option<u32>,
    /// PCG iterations.
    #[arg(long, value_name = "N")]
    pub iterations: Option<u32>,
    /// LGS subapertures across.
    #[arg(long, value_name = "NS")]
    pub subapertures: Option<u32>,
    /// Print JSON instead of the tables.
    #[arg(long)]
    pub json: bool,
}

impl FootprintArgs {
    /// The selection flags for `fewha footprint` (all but `--json`).
    pub fn selection(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut push = |flag: &str, value: Option<String>| {
            if let Some(value) = value {
                out.push(flag.to_string());
                out.push(value);
            }
        };
        push("--preset", self.preset.clone());
        push("--config", self.config.clone());
        push("--layers", self.layers.map(|v| v.to_string()));
        push("--iterations", self.iterations.map(|v| v.to_string()));
        push("--subapertures", self.subapertures.map(|v| v.to_string()));
        out
    }
}

/// `cargo xtask soak`'s flags, passed on to `fewha-soak`.
#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Closed-loop steps (default 100000).
    #[arg(long, value_name = "N")]
    pub steps: Option<usize>,
    /// Steps between two true-residual and unseen-mode checks (default 100).
    #[arg(long, value_name = "K")]
    pub check_every: Option<usize>,
    /// Steps between two injected bad frames (default 997).
    #[arg(long, value_name = "B")]
    pub bad_every: Option<usize>,
}

impl SoakArgs {
    /// The flags for `fewha-soak`.
    pub fn forwarded(&self) -> Vec<String> {
        [("--steps", self.steps), ("--check-every", self.check_every), ("--bad-every", self.bad_every)]
            .into_iter()
            .filter_map(|(flag, value)| value.map(|v| [flag.to_string(), v.to_string()]))
            .flatten()
            .collect()
    }
}

/// The usage line of every command, `help` included, as `(usage, summary)`: `test [--strict]
/// [-- ARGS]`, `footprint [--preset NAME | --config FILE] ...`.
pub fn commands() -> Vec<(String, String)> {
    let mut top = Xtask::command();
    top.build();
    let mut rows = Vec::new();
    for sub in top.get_subcommands() {
        let summary = sub.get_about().map(|s| s.to_string()).unwrap_or_default();
        let summary = summary.trim_end_matches('.').to_string();
        rows.push((usage(sub), summary));
    }
    rows
}

/// `name [--flag] [--option VALUE | --other VALUE] [-- ARGS]` for one command.
fn usage(cmd: &clap::Command) -> String {
    let mut parts: Vec<(Vec<clap::Id>, String)> = Vec::new();
    for arg in cmd.get_arguments() {
        let Some(long) = arg.get_long() else {
            if arg.is_positional() {
                let name = value_name(arg);
                let shown = if arg.is_last_set() { format!("-- {name}") } else { name };
                parts.push((vec![arg.get_id().clone()], shown));
            }
            continue;
        };
        if long == "help" || arg.is_hide_set() {
            continue;
        }
        let shown =
            if arg.get_action().takes_values() { format!("--{long} {}", value_name(arg)) } else { format!("--{long}") };
        // An option that conflicts with an earlier one (either declaring the conflict) shares
        // its brackets: `[--a A | --b B]`.
        let rivals: Vec<&clap::Id> = cmd.get_arg_conflicts_with(arg).into_iter().map(clap::Arg::get_id).collect();
        let rival = parts.iter_mut().find(|(ids, _)| {
            ids.iter().any(|id| {
                rivals.contains(&id)
                    || cmd.get_arguments().any(|a| a.get_id() == id && cmd.get_arg_conflicts_with(a).contains(&arg))
            })
        });
        match rival {
            Some((ids, text)) => {
                ids.push(arg.get_id().clone());
                text.push_str(" | ");
                text.push_str(&shown);
            }
            None => parts.push((vec![arg.get_id().clone()], shown)),
        }
    }
    let mut line = cmd.get_name().to_string();
    for (_, text) in parts {
        line.push_str(&format!(" [{text}]"));
    }
    if cmd.has_subcommands() {
        line.push_str(" [COMMAND]"); // `help`
    }
    line
}

fn value_name(arg: &clap::Arg) -> String {
    match arg.get_value_names() {
        Some([name, ..]) => name.to_string(),
        _ => arg.get_id().to_string().to_uppercase(),
    }
}

/// The markdown table of the commands, as `cargo xtask docs` writes it into the docs.
pub fn command_table() -> String {
    let mut out = String::from("| command | what |\n|---|---|\n");
    for (usage, summary) in commands() {
        // A `|` inside a table cell, code span or not, is written `\|` (GFM).
        out.push_str(&format!("| `cargo xtask {}` | {} |\n", usage.replace('|', "\\|"), summary.replace('|', "\\|")));
    }
    out
}

/// The flags a command takes (`--strict`, `--steps`, ...), `None` for an unknown command.
pub fn flags_of(name: &str) -> Option<Vec<String>> {
    let mut top = Xtask::command();
    top.build();
    let sub = top.find_subcommand(name)?;
    Some(sub.get_arguments().filter_map(|a| a.get_long().map(|l| format!("--{l}"))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Xtask, clap::Error> {
        Xtask::try_parse_from(std::iter::once("xtask").chain(args.iter().copied()))
    }

    #[test]
    fn declaration_is_consistent() {
        Xtask::command().debug_assert();
    }

    #[test]
    fn every_command_parses_as_before() {
        match parse(&["test", "--strict", "--", "--release", "-q"]).map(|x| x.command) {
            Ok(Some(Command::Test { strict: true, args })) => assert_eq!(args, ["--release", "-q"]),
            other => panic!("{other:?}"),
        }
        assert!(matches!(parse(&[]).map(|x| x.command), Ok(None)));
        for name in ["cross", "equiv", "python", "tidy"] {
            assert!(parse(&[name]).is_ok(), "{name}");
            assert!(parse(&[name, "extra"]).is_err(), "{name} takes no arguments");
        }
        assert!(matches!(
            parse(&["codegen", "--check"]).map(|x| x.command),
            Ok(Some(Command::Codegen { check: true }))
        ));
        assert!(matches!(parse(&["gpu"]).map(|x| x.command), Ok(Some(Command::Gpu { steps: 2000 }))));
        assert!(parse(&["gpu", "--steps", "x"]).is_err());
        assert!(matches!(
            parse(&["bench", "--steps", "50", "--quick"]).map(|x| x.command),
            Ok(Some(Command::Bench { steps: 50, quick: true }))
        ));
        match parse(&["soak", "--steps", "2000", "--bad-every", "50"]).map(|x| x.command) {
            Ok(Some(Command::Soak(s))) => assert_eq!(s.forwarded(), ["--steps", "2000", "--bad-every", "50"]),
            other => panic!("{other:?}"),
        }
        match parse(&["footprint", "--preset", "maory", "--layers", "9", "--json"]).map(|x| x.command) {
            Ok(Some(Command::Footprint(f))) => {
                assert!(f.json);
                assert_eq!(f.selection(), ["--preset", "maory", "--layers", "9"]);
            }
            other => panic!("{other:?}"),
        }
        assert!(parse(&["footprint", "--preset", "maory", "--config", "x.toml"]).is_err());
        assert!(parse(&["unknown"]).is_err());
    }

    #[test]
    fn usage_lines() {
        let rows = commands();
        let usage =
            |name: &str| rows.iter().map(|(u, _)| u.as_str()).find(|u| u.split(' ').next() == Some(name)).unwrap_or("");
        assert_eq!(usage("test"), "test [--strict] [-- ARGS]");
        assert_eq!(
            usage("footprint"),
            "footprint [--preset NAME | --config FILE] [--layers L] [--iterations N] [--subapertures NS] [--json]"
        );
        assert_eq!(usage("bench"), "bench [--steps N] [--quick]");
        assert_eq!(usage("tidy"), "tidy");
        assert_eq!(usage("help"), "help [COMMAND]");
        assert!(rows.iter().all(|(_, summary)| !summary.is_empty()));
        assert_eq!(
            flags_of("soak"),
            Some(vec!["--steps".into(), "--check-every".into(), "--bad-every".into(), "--help".into()])
        );
        assert_eq!(flags_of("nope"), None);
    }
}
