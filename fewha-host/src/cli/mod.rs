//! The `fewha` command line (the `fewha` binary is a thin wrapper around [`main`]).
//!
//! Every failure is reported as one message on stderr naming the problem, with exit code 1
//! (2 for a command-line usage error, from clap); output files are written atomically, so a
//! failed run leaves no half files.

mod bench;
mod footprint;
mod preset;
mod reconstruct;
mod report;
mod simulate;

use crate::files::{scenario as scenario_file, FileError};
use crate::presets::{self, Scenario};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// FEWHA: real-time atmospheric tomography for the adaptive optics of extremely large
/// telescopes.
#[derive(Parser, Debug)]
#[command(name = "fewha", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the closed-loop simulation of a scenario and print the Strehl table.
    Simulate(SimulateArgs),
    /// Solve M c = b offline from a slope vector (FITS or .npy) and write layers and commands.
    Reconstruct(ReconstructArgs),
    /// Benchmark the reconstruction step (time distribution, flops, peak, operators, MVM).
    Bench(bench::BenchArgs),
    /// Print the memory footprint of a configuration: every buffer, plan, state and scratch.
    Footprint(footprint::FootprintArgs),
    /// Print a built-in scenario as TOML, or list them.
    Preset {
        /// The scenario to print (omit to list them).
        name: Option<String>,
    },
}

/// Which scenario to use.
#[derive(Args, Debug, Clone, Default)]
struct ScenarioArgs {
    /// A built-in scenario (see `fewha preset`).
    #[arg(long, conflicts_with = "config")]
    preset: Option<String>,
    /// A scenario file in the TOML format that `fewha preset NAME` prints.
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Args, Debug, Default)]
struct SimulateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Number of time steps (overrides the scenario's).
    #[arg(long)]
    steps: Option<usize>,
    /// Write summary.json, the Strehl map and RMS plots (PNG) and telemetry (FITS) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ReconstructArgs {
    /// The scenario file (its reconstructor part is used).
    #[arg(long)]
    config: PathBuf,
    /// The slope vector: FITS or NumPy .npy, all sensors concatenated, x then y slopes.
    #[arg(long)]
    slopes: PathBuf,
    /// PCG iterations in all (default: the configuration's).
    #[arg(long)]
    iterations: Option<u32>,
    /// One solve of all iterations from c = 0 (default: warm-started steps of the
    /// configuration's iterations each, as the real-time loop runs).
    #[arg(long)]
    cold: bool,
    /// The output FITS file (layers and commands).
    #[arg(long)]
    out: PathBuf,
}

/// The MAORY-family overrides of `bench` and `footprint`: with `--layers` or
/// `--subapertures` the reconstructor becomes [`presets::maory_sized`] of that size.
#[derive(Args, Debug, Clone, Default)]
struct SizingArgs {
    /// MAORY family: reconstructed layers = mirrors (1..=9).
    #[arg(long)]
    layers: Option<usize>,
    /// PCG iterations per step.
    #[arg(long)]
    iterations: Option<u32>,
    /// MAORY family: LGS subapertures across (80 .. 300).
    #[arg(long)]
    subapertures: Option<u32>,
}

impl SizingArgs {
    /// `preset` with the overrides applied.
    fn apply(&self, mut preset: presets::Preset) -> Result<presets::Preset, CliError> {
        let iterations = self.iterations.unwrap_or(preset.solver.iterations);
        if self.layers.is_some() || self.subapertures.is_some() {
            let layers = self.layers.unwrap_or(preset.layers.len());
            let ns = self.subapertures.unwrap_or(80);
            if !(1..=9).contains(&layers) {
                return Err(CliError(format!("--layers {layers}: the MAORY family has 1 to 9 layers")));
            }
            preset = presets::maory_sized(layers, iterations, ns);
        }
        preset.solver.iterations = iterations;
        Ok(preset)
    }
}

/// An error of the command line, already phrased for the user.
#[derive(Debug)]
pub struct CliError(pub String);

impl From<FileError> for CliError {
    fn from(e: FileError) -> Self {
        CliError(e.to_string())
    }
}

impl From<fewha_core::Error> for CliError {
    fn from(e: fewha_core::Error) -> Self {
        CliError(format!("invalid configuration: {e}"))
    }
}

/// The scenario named by `--preset` or read from `--config` (default: `maory`).
fn load_scenario(args: &ScenarioArgs) -> Result<(String, Scenario), CliError> {
    match (&args.preset, &args.config) {
        (_, Some(path)) => Ok((path.display().to_string(), scenario_file::read_file(path)?)),
        (name, None) => {
            let name = name.as_deref().unwrap_or("maory");
            presets::scenario(name).map(|s| (name.to_string(), s)).ok_or_else(|| {
                let known: Vec<&str> = presets::SCENARIOS.iter().map(|(n, _)| *n).collect();
                CliError(format!("unknown preset `{name}` (known: {})", known.join(", ")))
            })
        }
    }
}

/// Runs the command line.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => simulate::run(&SimulateArgs::default()),
        Some(Command::Simulate(args)) => simulate::run(&args),
        Some(Command::Reconstruct(args)) => reconstruct::run(&args),
        Some(Command::Bench(args)) => bench::run(&args),
        Some(Command::Footprint(args)) => footprint::run(&args),
        Some(Command::Preset { name }) => preset::run(name.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError(message)) => {
            eprintln!("fewha: {message}");
            ExitCode::FAILURE
        }
    }
}
