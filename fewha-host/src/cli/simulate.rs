//! `fewha simulate`: the closed-loop simulation of a scenario, its report, and its files.

use super::{load_scenario, report, CliError, SimulateArgs};
use crate::files::fits::Card;
use crate::files::Staged;
use crate::output::progress::ProgressLog;
use crate::output::run_files;
use crate::output::summary::{to_json, ConfigurationSummary, Summary, TelemetryRows};
use crate::output::telemetry::{Keep, Telemetry, TelemetryLayout};
use crate::sim::budget::run_with_budget;
use crate::sim::run::{run_within as simulate, Observer};
use fewha_core::internals::operators::prior::physical_alpha;
use fewha_core::{LoopMode, Regularization};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Set by SIGINT or SIGTERM: the run stops at the next step and keeps what it measured.
static STOP: AtomicBool = AtomicBool::new(false);

struct Watch {
    bar: ProgressBar,
    telemetry: Option<Telemetry>,
    /// Without a terminal (a log file, a batch job) the bar is hidden: a line on stderr
    /// every `LOG_EVERY` instead.
    log: Option<ProgressLog>,
}

/// How often a run without a terminal says where it is.
const LOG_EVERY: Duration = Duration::from_secs(10);

impl Observer for Watch {
    fn step(&mut self, step: usize, steps: usize) {
        self.bar.inc(1);
        if let Some(log) = &mut self.log {
            log.step(step, steps);
        }
    }

    fn stop(&self) -> bool {
        STOP.load(Ordering::SeqCst)
    }

    fn frame(&mut self, step: usize, slopes: &[f32], commands: &[f32], rms: Option<&[f64]>) {
        if let Some(t) = &mut self.telemetry {
            t.record_frame(step, slopes, commands, rms);
        }
    }
}

/// The effective scenario in a run directory, loadable by `--config` to reproduce the run.
pub const SCENARIO_FILE: &str = "scenario.toml";

pub(super) fn run(args: &SimulateArgs) -> Result<(), CliError> {
    let (name, mut scenario) = load_scenario(&args.scenario)?;
    if let Some(steps) = args.steps {
        let steps = steps as usize;
        if let Some(before) = scenario.set_steps(steps) {
            eprintln!(
                "fewha: note: --steps {steps}: settling time shortened from {before} to {} steps (a quarter of the run)",
                scenario.simulation.settle
            );
        }
        crate::sim::check::check(&scenario).map_err(|e| CliError::usage(format!("--steps {steps}: {e}")))?;
    }
    let sim = &scenario.simulation;
    // Fail on an unusable output directory before the run, not after it.
    let out = args.out.as_ref().map(|path| Staged::begin(path, args.force)).transpose()?;
    // The first signal stops the loop at the next step; the results so far are kept. (A
    // handler may already be installed when several runs share a process: keep it.)
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    // `load_scenario` has validated the configuration.
    let cfg = scenario.reconstructor.config();

    let configuration = ConfigurationSummary::new(&scenario.reconstructor)?;
    let alpha = match cfg.solver.regularization {
        Regularization::Physical { scale } => physical_alpha(&cfg) * scale as f64,
        Regularization::Fixed(alpha) => alpha as f64,
    };
    let control = &scenario.reconstructor.control;
    let loop_desc = match control.loop_mode {
        LoopMode::Closed => format!("closed loop, gain {}", control.gain),
        LoopMode::Open => format!("open loop, gain {}", control.gain),
    };
    let header = report::configuration(&name, &configuration, alpha, &loop_desc);
    if args.json {
        eprint!("{header}");
    } else {
        print!("{header}");
    }

    let bar = ProgressBar::new(sim.steps as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps ({eta} left)")
            .map_err(|e| CliError::failed(format!("progress bar: {e}")))?
            .progress_chars("=> "),
    );
    let telemetry = match &out {
        Some(_) => {
            let layout = TelemetryLayout::from_scenario(&scenario);
            let budget = (args.telemetry_mib as usize).saturating_mul(1 << 20);
            let keep = Keep::within(budget, sim.evaluate_every.max(1), &layout);
            let recorded = sim.steps.div_ceil(keep.every);
            eprintln!(
                "fewha: telemetry: every {} steps, the last {} of {recorded} recorded rows ({:.1} MiB; --telemetry-mib {})",
                keep.every,
                keep.last.min(recorded),
                (keep.last.min(recorded) * layout.row_bytes()) as f64 / (1u64 << 20) as f64,
                args.telemetry_mib
            );
            Some(Telemetry::new(layout, keep))
        }
        None => None,
    };
    let log = (!std::io::stderr().is_terminal()).then(|| ProgressLog::new(LOG_EVERY));
    let mut watch = Watch { bar, telemetry, log };
    let max_bytes = args.max_memory.map(|mib| mib.saturating_mul(1 << 20));
    let (result, budget) = if args.budget {
        run_with_budget(&scenario, &mut watch, max_bytes, &|| STOP.load(Ordering::SeqCst))?
    } else {
        (simulate(&scenario, &mut watch, max_bytes)?, None)
    };
    watch.bar.finish_and_clear();

    let rows =
        watch.telemetry.as_ref().map(|t| TelemetryRows { kept: t.len(), dropped: t.dropped(), every: t.keep().every });
    let mut summary = Summary::of_run(name, &scenario, &result, rows)?;
    summary.budget = budget;
    if let Some(rows) = &summary.telemetry {
        if rows.dropped > 0 {
            eprintln!(
                "fewha: note: telemetry keeps the last {} of {} recorded steps (one every {}; {} MiB cap, --telemetry-mib), the first {} were dropped",
                rows.kept,
                rows.kept + rows.dropped,
                rows.every,
                args.telemetry_mib,
                rows.dropped
            );
        }
    }
    if result.out_of_screen > 0 {
        eprintln!("fewha: warning: {} samples fell outside the phase screens", result.out_of_screen);
    }

    let mut written = None;
    let mut science = Vec::new();
    if let Some(staged) = out {
        let dir = staged.dir();
        dir.write("summary.json", to_json(&summary).as_bytes())?;
        // The effective scenario (after --steps): `--config` on it reproduces the run.
        dir.write(SCENARIO_FILE, crate::files::scenario::to_toml(&scenario).as_bytes())?;
        let provenance = summary.provenance.cards();
        if let Some(t) = &watch.telemetry {
            let mut run = vec![
                Card::new("COMPLETE", summary.complete, "the run did all its steps (F: interrupted)"),
                Card::new("NSTEPS", summary.steps, "steps asked for"),
                Card::new("STEPSRUN", summary.steps_done, "steps run"),
            ];
            run.extend(provenance.iter().cloned());
            t.write_fits_with(dir, &run)?;
        }
        science = run_files::write(dir, &scenario, &result, &summary, &provenance)
            .map_err(|e| CliError::failed(format!("run files: {e}")))?;
        written = Some(staged.commit()?);
    }

    if args.json {
        println!("{}", to_json(&summary));
    } else {
        print!("{}", report::results(&summary, result.bad_frames, result.threads));
        if let Some(budget) = &summary.budget {
            print!("{}", report::budget(budget));
        }
        if let Some(path) = &written {
            println!(
                "wrote summary.json, {SCENARIO_FILE}, slopes.fits, commands.fits, residuals.fits, {} to {}",
                science.join(", "),
                path.display()
            );
        }
    }
    if !summary.complete {
        let place = written
            .map_or(String::new(), |p| format!("; what it measured is in {} (\"complete\": false)", p.display()));
        return Err(CliError {
            message: format!("interrupted after {} of {} steps{place}", summary.steps_done, summary.steps),
            code: 130,
        });
    }
    Ok(())
}
