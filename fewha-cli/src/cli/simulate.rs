//! `fewha simulate`: the closed-loop simulation of a scenario, its report, and its files.

use super::{load_scenario, report, CliError, SimulateArgs};
use crate::pictures::write_pictures;
use fewha_core::LoopMode;
use fewha_host::files::fits::Card;
use fewha_host::files::{Replaceable, Staged};
use fewha_host::output::console::StdoutError;
use fewha_host::output::progress::ProgressLog;
use fewha_host::output::run_dir::previous_run;
use fewha_host::output::run_files;
use fewha_host::output::seeds::{run_seeds, seed_list, SeedStatistics};
use fewha_host::output::summary::{to_json, ConfigurationSummary, Summary, TelemetryRows};
use fewha_host::output::telemetry::{Keep, Telemetry, TelemetryLayout};
use fewha_host::presets::Scenario;
use fewha_host::sim::budget::run_with_budget;
use fewha_host::sim::run::{run_within as simulate, Observer, RunResult};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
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
    fn setup(&mut self, what: &str) {
        fewha_host::note!("fewha: {what}");
    }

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

/// The run's summary in a run directory.
pub const SUMMARY_FILE: &str = "summary.json";

/// The effective scenario in a run directory, loadable by `--config` to reproduce the run.
pub const SCENARIO_FILE: &str = "scenario.toml";

pub(super) fn run(args: &SimulateArgs) -> Result<(), CliError> {
    let (name, scenario) = effective_scenario(args)?;
    let sim = &scenario.simulation;
    // Fail on an unusable output directory before the run, not after it.
    let replace = args.force.then_some(&previous_run as Replaceable<'_>);
    let out = args.out.as_ref().map(|path| Staged::begin(path, replace)).transpose()?;
    // The first signal stops the loop at the next step; the results so far are kept. (A
    // handler may already be installed when several runs share a process: keep it.)
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    print_header(args, &name, &scenario)?;

    let telemetry = out.as_ref().map(|_| telemetry_for(args, &scenario));
    let log = (!std::io::stderr().is_terminal()).then(|| ProgressLog::new(LOG_EVERY));
    let mut watch = Watch { bar: progress_bar(sim.steps)?, telemetry, log };
    let max_bytes = args.max_memory.map(|mib| mib.saturating_mul(1 << 20));
    let (result, budget) = if args.budget {
        run_with_budget(&scenario, &mut watch, max_bytes, &|| STOP.load(Ordering::SeqCst))
            .map_err(|e| super::run_error(e, &scenario))?
    } else {
        (simulate(&scenario, &mut watch, max_bytes).map_err(|e| super::run_error(e, &scenario))?, None)
    };
    watch.bar.finish_and_clear();

    let rows =
        watch.telemetry.as_ref().map(|t| TelemetryRows { kept: t.len(), dropped: t.dropped(), every: t.keep().every });
    let mut summary = Summary::of_run(name.clone(), &scenario, &result, rows)?;
    summary.budget = budget;
    let seeds = further_seeds(args, &name, &scenario, &summary, max_bytes)?;
    if let Some((list, all)) = &seeds {
        summary.seeds = Some(SeedStatistics::of(list.clone(), all));
    }
    say_dropped_rows(args, &summary);
    if result.out_of_screen > 0 {
        fewha_host::note!("fewha: warning: {} samples fell outside the phase screens", result.out_of_screen);
    }

    // The report first: a run directory that cannot be moved into place (its files are then
    // kept where they were staged) must not cost the table. A standard output that cannot be
    // written (a full disk) must not cost the run directory: its error comes after the move.
    let printed = print_results(args, &summary, &result).and_then(|()| match &seeds {
        Some((list, all)) if !args.json => fewha_host::out!("{}", report::seeds(list, all)),
        _ => Ok(()),
    });
    let written = match out {
        Some(staged) => {
            let run = Finished { scenario: &scenario, result: &result, summary: &summary };
            Some(write_run_directory(args, staged, &run, watch.telemetry.as_ref(), printed.is_ok())?)
        }
        None => None,
    };
    let place = |what: &str| {
        written.as_ref().map_or(String::new(), |p| format!("; {what} is in {} ({})", p.display(), SUMMARY_FILE))
    };
    printed.map_err(|e| CliError::failed(format!("{e}{}", place("the run"))))?;
    outcome(&summary, &place)
}

/// Every seed of a run and its summary, the first's first.
type Seeds = (Vec<u64>, Vec<Summary>);

/// With `--seeds N` above 1: the runs of the seeds after the first (said on stderr), and
/// every seed with its summary, the first's first. `None` with one seed, or when a run was
/// stopped (the first seed's results stand).
fn further_seeds(
    args: &SimulateArgs,
    name: &str,
    scenario: &Scenario,
    summary: &Summary,
    max_bytes: Option<u64>,
) -> Result<Option<Seeds>, CliError> {
    if args.seeds <= 1 || !summary.complete || STOP.load(Ordering::SeqCst) {
        return Ok(None);
    }
    let list = seeds_of(args, scenario)?;
    fewha_host::note!("fewha: running seeds {} to {} ({} more runs)", list[1], list[list.len() - 1], list.len() - 1);
    let stop = || STOP.load(Ordering::SeqCst);
    let all = run_seeds(scenario, name, summary, &list, max_bytes, args.budget, &stop)
        .map_err(|e| super::run_error(e, scenario))?;
    if all.is_none() {
        fewha_host::note!("fewha: interrupted: the statistics over the seeds are left out");
    }
    Ok(all.map(|all| (list, all)))
}

/// The `--seeds` seeds from the scenario's, checked against the range a scenario file holds.
fn seeds_of(args: &SimulateArgs, scenario: &Scenario) -> Result<Vec<u64>, CliError> {
    let first = scenario.simulation.seed;
    seed_list(first, args.seeds)
        .ok_or_else(|| CliError::usage(format!("--seeds {}: the seeds after {first} pass 2^63 - 1", args.seeds)))
}

/// The scenario of `args` with `--zenith-angle`, `--steps` and `--seed` applied (and checked again), and its
/// name.
fn effective_scenario(args: &SimulateArgs) -> Result<(String, Scenario), CliError> {
    let (name, mut scenario) = load_scenario(&args.scenario)?;
    if let Some(degrees) = args.zenith_angle {
        let flag = |e: &dyn std::fmt::Display| CliError::usage(format!("--zenith-angle {degrees}: {e}"));
        scenario = fewha_host::sim::zenith::observe_at(&scenario, degrees.to_radians()).map_err(|e| flag(&e))?;
        // The layer grids must still cover the longer ranges' footprints.
        fewha_host::sim::check::check(&scenario).map_err(|e| flag(&e))?;
    }
    if let Some(steps) = args.steps {
        let steps = steps as usize;
        let shortened = scenario.set_steps(steps);
        // The error, if any, comes first; the adjustment is said once the run is accepted.
        fewha_host::sim::check::check(&scenario).map_err(|e| CliError::usage(format!("--steps {steps}: {e}")))?;
        if let Some(before) = shortened {
            fewha_host::note!(
                "fewha: note: --steps {steps}: settling time shortened from {before} to {} steps (a quarter of the run)",
                scenario.simulation.settle
            );
        }
    }
    if let Some(seed) = args.seed {
        scenario.simulation.seed = seed;
    }
    seeds_of(args, &scenario)?;
    Ok((name, scenario))
}

/// The configuration table (on stderr with `--json`, where stdout is the JSON alone).
fn print_header(args: &SimulateArgs, name: &str, scenario: &Scenario) -> Result<(), CliError> {
    // `load_scenario` has validated the configuration.
    let cfg = scenario.reconstructor.config();
    let configuration = ConfigurationSummary::new(&scenario.reconstructor)?;
    let alpha = cfg.alpha();
    let control = &scenario.reconstructor.control;
    let loop_desc = match control.loop_mode {
        LoopMode::Closed => format!("closed loop, gain {}", control.gain),
        LoopMode::Open => format!("open loop, gain {}", control.gain),
    };
    let header =
        report::configuration(name, &configuration, alpha, &loop_desc) + &report::atmosphere(&scenario.simulation);
    if args.json {
        fewha_host::note!("{}", header.trim_end());
    } else {
        fewha_host::out!("{header}")?;
    }
    Ok(())
}

fn progress_bar(steps: usize) -> Result<ProgressBar, CliError> {
    let bar = ProgressBar::new(steps as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps ({eta} left)")
            .map_err(|e| CliError::failed(format!("progress bar: {e}")))?
            .progress_chars("=> "),
    );
    Ok(bar)
}

/// The telemetry of a run directory within `--telemetry-mib`, said before the run.
fn telemetry_for(args: &SimulateArgs, scenario: &Scenario) -> Telemetry {
    let sim = &scenario.simulation;
    let layout = TelemetryLayout::from_scenario(scenario);
    let budget = (args.telemetry_mib as usize).saturating_mul(1 << 20);
    let keep = Keep::within(budget, sim.evaluate_every.max(1), &layout);
    let recorded = sim.steps.div_ceil(keep.every);
    let kept = keep.last.min(recorded);
    let which = if kept == recorded {
        format!("all {recorded} rows the run records")
    } else {
        format!("the last {kept} of the {recorded} rows the run records")
    };
    fewha_host::note!(
        "fewha: telemetry: one row every {} steps, keeping {which} (at most {:.1} MiB; --telemetry-mib {})",
        keep.every,
        (kept * layout.row_bytes()) as f64 / (1u64 << 20) as f64,
        args.telemetry_mib
    );
    Telemetry::new(layout, keep)
}

fn say_dropped_rows(args: &SimulateArgs, summary: &Summary) {
    if let Some(rows) = summary.telemetry.as_ref().filter(|rows| rows.dropped > 0) {
        fewha_host::note!(
            "fewha: note: telemetry keeps the last {} of {} recorded steps (one every {}; {} MiB cap, --telemetry-mib), the first {} were dropped",
            rows.kept,
            rows.kept + rows.dropped,
            rows.every,
            args.telemetry_mib,
            rows.dropped
        );
    }
}

/// The results table (and the error budget's) or the JSON summary, on stdout.
fn print_results(args: &SimulateArgs, summary: &Summary, result: &RunResult) -> Result<(), StdoutError> {
    if args.json {
        return fewha_host::outln!("{}", to_json(summary));
    }
    fewha_host::out!("{}", report::results(summary, result.bad_frames, result.threads))?;
    match (&summary.budget, &summary.not_measured) {
        (Some(budget), None) => fewha_host::out!("{}", report::budget(budget)),
        _ => Ok(()),
    }
}

/// A finished run: what it ran and what it measured.
struct Finished<'a> {
    scenario: &'a Scenario,
    result: &'a RunResult,
    summary: &'a Summary,
}

/// Writes the run directory (summary, effective scenario, telemetry, science files and
/// pictures) into its staging directory and moves it into place; returns where it is.
fn write_run_directory(
    args: &SimulateArgs,
    staged: Staged,
    run: &Finished<'_>,
    telemetry: Option<&Telemetry>,
    say_written: bool,
) -> Result<PathBuf, CliError> {
    let Finished { scenario, result, summary } = *run;
    let dir = staged.dir();
    dir.write(SUMMARY_FILE, to_json(summary).as_bytes())?;
    // The effective scenario (after --steps): `--config` on it reproduces the run.
    dir.write(SCENARIO_FILE, fewha_host::files::scenario::to_toml(scenario).as_bytes())?;
    let provenance = summary.provenance.cards();
    if let Some(t) = telemetry {
        let mut cards = vec![
            Card::new("COMPLETE", summary.complete, "the run did all its steps (F: interrupted)"),
            Card::new("NSTEPS", summary.steps, "steps asked for"),
            Card::new("STEPSRUN", summary.steps_done, "steps run"),
        ];
        cards.extend(provenance.iter().cloned());
        t.write_fits_with(dir, &cards)?;
    }
    let (mut science, maps) = run_files::write(dir, scenario, result, &provenance)
        .map_err(|e| CliError::failed(format!("run files: {e}")))?;
    science.extend(
        write_pictures(dir, scenario, result, summary, &maps)
            .map_err(|e| CliError::failed(format!("run files: {e}")))?,
    );
    let path = staged.commit(args.force.then_some(&previous_run as Replaceable<'_>))?;
    if !args.json && say_written {
        fewha_host::outln!(
            "wrote summary.json, {SCENARIO_FILE}, slopes.fits, commands.fits, residuals.fits, {} to {}",
            science.join(", "),
            path.display()
        )?;
    }
    Ok(path)
}

/// The exit status of a finished run: an interrupted run (130), nothing measured, or every
/// frame rejected are errors; `place` says where the run's files are.
fn outcome(summary: &Summary, place: &dyn Fn(&str) -> String) -> Result<(), CliError> {
    if !summary.complete {
        let measured = summary.not_measured.as_ref().map_or(String::new(), |why| format!(": nothing measured: {why}"));
        return Err(CliError {
            message: format!(
                "interrupted after {} of {} steps{measured}{}",
                summary.steps_done,
                summary.steps,
                place("what it did (\"complete\": false)")
            ),
            code: 130,
        });
    }
    if let Some(why) = &summary.not_measured {
        return Err(CliError::failed(format!("nothing was measured: {why}{}", place("the run"))));
    }
    if summary.bad_frames == summary.steps_done && summary.bad_frames > 0 {
        return Err(CliError::failed(format!(
            "every frame ({} of {}) was rejected by the reconstructor: the mirrors never moved, and the figures are those of the uncorrected atmosphere{}",
            summary.bad_frames,
            summary.steps_done,
            place("the run")
        )));
    }
    Ok(())
}
