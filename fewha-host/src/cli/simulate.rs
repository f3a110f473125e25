//! `fewha simulate`: the closed-loop simulation of a scenario, its report, and its files.

use super::{load_scenario, report, CliError, SimulateArgs};
use crate::files::fits::{write_file, Card, ImageHdu};
use crate::files::Staged;
use crate::output::plots::{rms_over_time_png, strehl_map_png};
use crate::output::progress::ProgressLog;
use crate::output::summary::{to_json, ConfigurationSummary, Summary, TelemetryRows};
use crate::output::telemetry::{Keep, Telemetry, TelemetryLayout};
use crate::presets::ARCSEC;
use crate::sim::budget::run_with_budget;
use crate::sim::psf::PADDING;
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
        let (result, budget) = run_with_budget(&scenario, &mut watch, max_bytes, &|| STOP.load(Ordering::SeqCst))?;
        (result, budget)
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
    if let Some(staged) = out {
        let dir = staged.dir();
        dir.write("summary.json", to_json(&summary).as_bytes())?;
        // The effective scenario (after --steps): `--config` on it reproduces the run.
        dir.write(SCENARIO_FILE, crate::files::scenario::to_toml(&scenario).as_bytes())?;
        let provenance = summary.provenance.cards();
        let arcsec: Vec<[f64; 2]> = summary.probes.iter().map(|p| p.direction_arcsec).collect();
        let strehl: Vec<f64> = summary.probes.iter().map(|p| p.strehl).collect();
        let title = format!("{}: Strehl at {:.2} um", summary.scenario, summary.wavelength_um);
        let map = strehl_map_png(&arcsec, &strehl, &title).map_err(|e| CliError::failed(format!("Strehl map: {e}")))?;
        dir.write("strehl_map.png", &map)?;
        let n = result.rms_series.first().map_or(0, Vec::len);
        let mean: Vec<f64> = result.rms_series.iter().map(|v| v.iter().sum::<f64>() / n.max(1) as f64).collect();
        let centre = nearest_to_axis(&sim.probes);
        let on_axis: Vec<f64> = result.rms_series.iter().map(|v| v[centre]).collect();
        let plot = rms_over_time_png(
            &result.times,
            &[("field mean", mean), ("closest to axis", on_axis)],
            &format!("{}: residual RMS", summary.scenario),
        )
        .map_err(|e| CliError::failed(format!("RMS plot: {e}")))?;
        dir.write("rms.png", &plot)?;
        if let Some(t) = &watch.telemetry {
            let mut run = vec![
                Card::new("COMPLETE", summary.complete, "the run did all its steps (F: interrupted)"),
                Card::new("NSTEPS", summary.steps, "steps asked for"),
                Card::new("STEPSRUN", summary.steps_done, "steps run"),
            ];
            run.extend(provenance.iter().cloned());
            t.write_fits_with(dir, &run)?;
        }
        if let Some(first) = result.psfs.first() {
            let n = first.size();
            let images: Vec<f32> = result.psfs.iter().flat_map(|p| p.image()).collect();
            let hdu = ImageHdu::f32("PSF", &[result.psfs.len(), n, n], &images)
                .card(Card::new("WAVELEN", sim.wavelength, "wavelength [m]"))
                .card(Card::new(
                    "PIXSCALE",
                    sim.wavelength / (PADDING as f64 * scenario.reconstructor.telescope.diameter as f64) / ARCSEC,
                    "arcsec per pixel",
                ))
                .card(Card::comment(
                    "long-exposure PSFs per probe (probe order of summary.json), normalised to the diffraction peak",
                ));
            write_file(dir, "psf.fits", &provenance, &[hdu])?;
        }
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
                "wrote summary.json, {SCENARIO_FILE}, strehl_map.png, rms.png, slopes.fits, commands.fits, residuals.fits to {}",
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

fn nearest_to_axis(probes: &[[f64; 2]]) -> usize {
    let r = |p: &[f64; 2]| p[0] * p[0] + p[1] * p[1];
    (0..probes.len()).min_by(|&a, &b| r(&probes[a]).total_cmp(&r(&probes[b]))).unwrap_or(0)
}
