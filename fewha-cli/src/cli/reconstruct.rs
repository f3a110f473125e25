//! `fewha reconstruct`: the offline solve of `M c = b` from one slope vector, writing the
//! reconstructed layers phi = W^T c and the fitted mirror commands as FITS.
//!
//! Cold (`--cold`): one solve of N iterations from c = 0. Warm (the default): the real-time
//! loop's way, ceil(N / k) steps of the configuration's k iterations each on the same
//! slopes, each warm-started from the previous one (a restarted PCG). Both run the core's
//! step in open loop with gain 1, so the commands are the fitted a~ = F W^T c.

use super::{CliError, ReconstructArgs};
use fewha_core::config::MAX_ITERATIONS;
use fewha_core::{BadFrame, Breakdown, Config, Control, Frame, Reconstructor, Serial, StepOptions};
use fewha_host::files::fits::write_output;
use fewha_host::files::fits::{Card, ImageHdu};
use fewha_host::files::{read_array, scenario, OutputFile};
use fewha_host::layers::layer_phases;
use fewha_host::output::provenance::{fits_text, Provenance};
use fewha_host::presets::{Preset, Scenario};
use fewha_host::storage::Storage;
use std::time::Instant;

pub(super) fn run(args: &ReconstructArgs) -> Result<(), CliError> {
    let scenario = scenario::read_file(&args.config)?;
    // The whole file is checked (as every command does) before anything is derived from it
    // (a zero iteration count would divide by 0), although only its reconstructor is used.
    fewha_host::sim::check::check(&scenario)?;
    if let Some(t) = args.tolerance {
        if !(t > 0.0 && t < 1.0) {
            return Err(CliError::usage(format!("--tolerance {t}: must be between 0 and 1 (a relative residual)")));
        }
    }
    let schedule = Schedule::of(args, &scenario.reconstructor)?;
    let cfg = schedule.preset.config();
    cfg.validate()?;

    let slopes = read_slopes(args, &cfg)?;
    // Where the result goes, checked before the solve (a directory, an existing file without
    // --force, a dangling link are refused now, not after the work).
    let out = OutputFile::prepare(&args.out, args.force)?;
    // Said once every input is accepted (an error comes first, alone).
    schedule.say_rounding(args);

    let mut storage = Storage::new(&cfg)?;
    let mut r = storage.build(cfg).map_err(|e| {
        CliError::usage(format!(
            "invalid scenario: {}",
            fewha_host::sim::check::core_error(&e, &scenario.reconstructor)
        ))
    })?;
    let rhs_norm = rhs_norm(&mut r, &slopes)?;
    if !rhs_norm.is_finite() {
        // Finite slopes whose right-hand side overflows single precision: no iterate of the
        // solve can be finite (the real-time step reports such a frame as bad).
        let largest = slopes.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        return Err(CliError::usage(format!(
            "{}: the slopes (largest magnitude {largest:e} nm) overflow single precision in the right-hand side b = W A^T C^-1 s: there is nothing to solve; slopes are nm of optical path difference across a subaperture (a few hundred nm for real turbulence)",
            args.slopes.display()
        )));
    }
    let solve = iterate(args, &schedule, &mut r, &slopes, rhs_norm)?;
    let written = Written { alpha: r.plan().alpha(), rhs_norm };
    write_result(args, &scenario, r.plan().config(), out, solve, &written)
}

/// How the solve runs: the configuration (open loop, gain 1; a `--cold` solve's iteration
/// count), the steps and the iterations per step.
struct Schedule {
    preset: Preset,
    /// The configuration's iterations per step.
    per_step: u32,
    /// The iterations asked for.
    total: u32,
    /// The steps run: 1 for `--cold`, else enough steps of `per_step` for `total`.
    steps: u32,
}

impl Schedule {
    fn of(args: &ReconstructArgs, reconstructor: &Preset) -> Result<Self, CliError> {
        let mut preset = reconstructor.clone();
        let per_step = preset.solver.iterations;
        // At least 1: clap's range for the flag, validation for the configuration's.
        let total = args.iterations.unwrap_or(per_step);
        if args.cold && total > MAX_ITERATIONS {
            return Err(CliError::usage(format!(
                "--iterations {total}: a --cold solve runs 1 to {MAX_ITERATIONS} iterations (warm-started steps, without --cold, up to 100000)"
            )));
        }
        let steps = if args.cold {
            preset.solver.iterations = total;
            1
        } else {
            total.div_ceil(per_step)
        };
        preset.control = Control::open(1.0);
        Ok(Self { preset, per_step, total, steps })
    }

    /// Says when warm-started steps run more iterations than asked for.
    fn say_rounding(&self, args: &ReconstructArgs) {
        let Self { per_step, total, steps, .. } = *self;
        if !args.cold && !total.is_multiple_of(per_step) {
            fewha_host::note!(
                "fewha: note: --iterations {total}: {steps} warm-started steps of the configuration's {per_step} iterations run {} iterations (--cold runs exactly {total})",
                steps * per_step
            );
        }
    }
}

/// ||b|| for the relative residual (open loop: b = W A^T C^-1 s).
fn rhs_norm(r: &mut Reconstructor<'_>, slopes: &[f32]) -> Result<f64, CliError> {
    let mut b = vec![0.0f32; r.plan().config().coefficient_len()];
    r.right_hand_side(&Serial, slopes, &mut b)?;
    Ok(b.iter().map(|v| (*v as f64) * (*v as f64)).sum::<f64>().sqrt())
}

/// What the solve ended with: the iterate written and how it was reached.
struct Solve {
    coefficients: Vec<f32>,
    commands: Vec<f32>,
    iterations: u32,
    residual: f32,
    steps_run: u32,
    /// What ended the solve (short enough for the STOP card, 68 characters).
    stop: String,
}

/// Runs the steps of `schedule` on `slopes` until the iterations, the tolerance or a
/// breakdown end the solve; returns the iterate to write (warm-started steps: the step of
/// the smallest residual, as far past convergence at a tiny alpha the f32 iteration loses
/// orthogonality and its residual grows again).
fn iterate(
    args: &ReconstructArgs,
    schedule: &Schedule,
    r: &mut Reconstructor<'_>,
    slopes: &[f32],
    rhs_norm: f64,
) -> Result<Solve, CliError> {
    let (steps, total) = (schedule.steps, schedule.total);
    // A breakdown (rounding far past convergence) ends the solve with the last good iterate
    // and a stated reason instead of throwing the converged result away.
    let tolerance = args.tolerance.filter(|_| args.cold).map(|t| t as f32);
    let options = StepOptions { keep_last_iterate: true, tolerance, ..StepOptions::default() };
    let mut last = Solve::empty();
    let mut best: Option<Solve> = None;
    let mut progress = Progress::new(steps);
    for step in 0..steps {
        let status = r.step_with(&Serial, slopes, &options)?;
        if let Frame::Bad(reason) = status.frame {
            return Err(CliError::usage(format!("{}: the frame was rejected: {reason}", args.slopes.display())));
        }
        last.iterations += status.iterations;
        last.residual = status.residual_norm;
        last.steps_run = step + 1;
        // (A NaN residual is never the best: no usable iterate.)
        if !args.cold && last.residual < best.as_ref().map_or(f32::INFINITY, |b| b.residual) {
            let state = r.state();
            let (coefficients, commands) = (state.coefficients().to_vec(), state.commands().to_vec());
            best = Some(Solve { coefficients, commands, stop: String::new(), ..last });
        }
        if args.cold && status.stopped.is_none() && status.iterations < total {
            last.stop = format!("the tolerance {:e} (preconditioned)", args.tolerance.unwrap_or(0.0));
        }
        if let Some(breakdown) = status.stopped {
            say_breakdown(args, breakdown, &mut last);
            break;
        }
        if let Some(t) = args.tolerance {
            if f64::from(last.residual) <= t * rhs_norm {
                let relative = relative_residual(last.residual, rhs_norm);
                last.stop = format!("the tolerance {t:e} (relative residual {relative:.3e})");
                break;
            }
        }
        progress.say(step, &last);
    }
    if args.cold {
        // No usable iterate at all (the first iteration broke down): nothing is written.
        if !last.residual.is_finite() {
            return Err(first_iteration_broke_down(args, &last));
        }
        last.coefficients = r.state().coefficients().to_vec();
        last.commands = r.state().commands().to_vec();
        return Ok(last);
    }
    let Some(best) = best else { return Err(first_iteration_broke_down(args, &last)) };
    if best.steps_run < last.steps_run {
        fewha_host::note!(
            "fewha: note: the residual was smallest after step {} ({:.4e}, against {:.4e} at the end); that step's result is written",
            best.steps_run,
            best.residual,
            last.residual
        );
        let stop = format!("{}; best step {}", last.stop, best.steps_run);
        return Ok(Solve { iterations: best.steps_run * schedule.per_step, stop, ..best });
    }
    last.coefficients = best.coefficients;
    last.commands = best.commands;
    Ok(last)
}

impl Solve {
    fn empty() -> Self {
        Self {
            coefficients: Vec::new(),
            commands: Vec::new(),
            iterations: 0,
            residual: f32::NAN,
            steps_run: 0,
            stop: String::from("the iterations asked for"),
        }
    }
}

/// ||r|| / ||b||; b = 0 (all-zero slopes) has the solution c = 0 and nothing left: 0.
fn relative_residual(residual: f32, rhs_norm: f64) -> f64 {
    if rhs_norm > 0.0 {
        f64::from(residual) / rhs_norm
    } else {
        0.0
    }
}

fn first_iteration_broke_down(args: &ReconstructArgs, last: &Solve) -> CliError {
    CliError::usage(format!(
        "{}: the solve broke down in its first iteration ({}), before any usable iterate; nothing is written",
        args.slopes.display(),
        last.stop
    ))
}

/// Says a breakdown and records it as what ended the solve.
fn say_breakdown(args: &ReconstructArgs, breakdown: Breakdown, last: &mut Solve) {
    let kind = match breakdown {
        Breakdown::NonPositive { .. } => "curvature",
        _ => "not finite",
    };
    fewha_host::note!(
        "fewha: note: {} in step {}; the last good iterate (after {} iterations) is written{}",
        BadFrame::Breakdown(breakdown),
        last.steps_run,
        last.iterations,
        if args.cold {
            " (a cold f32 solve run far past convergence loses orthogonality: --tolerance stops it at convergence)"
        } else {
            ""
        }
    );
    last.stop = format!("breakdown at iteration {} ({kind})", last.iterations + 1);
}

/// A long solve says where it is (every 5 s, on stderr).
struct Progress {
    steps: u32,
    started: Instant,
    last_report: Instant,
}

impl Progress {
    fn new(steps: u32) -> Self {
        let now = Instant::now();
        Self { steps, started: now, last_report: now }
    }

    fn say(&mut self, step: u32, last: &Solve) {
        if self.last_report.elapsed().as_secs() < 5 {
            return;
        }
        self.last_report = Instant::now();
        let elapsed = self.started.elapsed().as_secs_f64();
        fewha_host::note!(
            "fewha: step {} of {}, {} iterations, residual norm {:.4e}, {elapsed:.0} s elapsed, about {:.0} s left",
            step + 1,
            self.steps,
            last.iterations,
            last.residual,
            elapsed / (step + 1) as f64 * (self.steps - step - 1) as f64
        );
    }
}

/// The plan's figures the output states.
struct Written {
    alpha: f32,
    rhs_norm: f64,
}

/// Writes phi = W^T c layer by layer and the commands, with the provenance and the solve's
/// cards, and says what was written.
fn write_result(
    args: &ReconstructArgs,
    scenario: &Scenario,
    cfg: &Config<'_>,
    out: OutputFile,
    solve: Solve,
    written: &Written,
) -> Result<(), CliError> {
    let phi = layer_phases(cfg, &solve.coefficients)?;
    let images = result_images(cfg, &phi, &solve.commands);
    let Solve { iterations, residual, steps_run, ref stop, .. } = solve;
    let relative = relative_residual(residual, written.rhs_norm);
    // Where the result comes from: fewha's version and commit, the date, the scenario file (as
    // SCENARIO), the slopes file and row.
    let mut cards = Provenance::now(&args.config.display().to_string(), scenario, None).cards();
    cards.extend([
        Card::new("SLOPES", fits_text(&args.slopes.display().to_string()), "the slopes file"),
        Card::new("SLOPEROW", args.row.unwrap_or(1) as i64, "its row (from 1)"),
        Card::new("ITERS", iterations as i64, "PCG iterations run"),
        Card::new("STEPS", steps_run as i64, "warm-started steps run"),
        Card::new("RELRES", relative, "||r|| / ||b|| at the end"),
        Card::new("STOP", stop.as_str(), "what ended the solve"),
        Card::new("COLD", args.cold, "one solve from c = 0"),
        Card::new("RESIDUAL", residual as f64, "norm of the carried PCG residual"),
        Card::new("ALPHA", written.alpha as f64, "prior weight"),
    ]);
    let path = write_output(out, &cards, &images)?;
    fewha_host::outln!(
        "wrote {}: {} layers and {} mirrors after {iterations} PCG iterations in {steps_run} step(s), residual norm {residual:.4e} (relative {relative:.3e}); stopped by {stop}",
        path.display(),
        cfg.layers.len(),
        cfg.dms.len()
    )?;
    if args.tolerance.is_none() && relative > NOT_CONVERGED {
        fewha_host::note!(
            "fewha: note: the relative residual is {relative:.2} after {iterations} iterations: the solve has not converged (the real-time loop's iteration count, warm-started over time); for a converged solve give --tolerance 1e-4 (and --iterations up to 100000)"
        );
    }
    Ok(())
}

/// The images of the result: `PHIn` per layer (`phi`, W^T c), `DMn` per mirror.
fn result_images<'a>(cfg: &Config<'_>, phi: &'a [f32], commands: &'a [f32]) -> Vec<ImageHdu<'a>> {
    let mut images = Vec::new();
    for (l, layer) in cfg.layers.iter().enumerate() {
        let n = layer.size as usize;
        let o = cfg.coefficient_offset(l);
        images.push(
            ImageHdu::f32(&format!("PHI{}", l + 1), &[n, n], &phi[o..o + n * n])
                .unit("nm")
                .card(Card::new("HEIGHT", layer.height as f64, "layer height [m]"))
                .card(Card::new("SPACING", layer.spacing as f64, "grid spacing [m]")),
        );
    }
    for (m, dm) in cfg.dms.iter().enumerate() {
        let n = dm.actuators as usize;
        let o = cfg.command_offset(m);
        images.push(
            ImageHdu::f32(&format!("DM{}", m + 1), &[n, n], &commands[o..o + n * n])
                .unit("nm")
                .card(Card::new("HEIGHT", dm.height as f64, "conjugation height [m]"))
                .card(Card::new("PITCH", dm.pitch as f64, "actuator pitch [m]")),
        );
    }
    images
}

/// A relative residual above this is said not to be converged.
const NOT_CONVERGED: f64 = 1e-2;

/// The slope vector of `args.slopes` (the row `--row` of a 2-D file), checked against the
/// configuration: its unit, its length, every finite value within single precision.
fn read_slopes(args: &ReconstructArgs, cfg: &Config<'_>) -> Result<Vec<f32>, CliError> {
    let array = read_array(&args.slopes)?;
    if let Some(unit) = array.unit.as_deref().filter(|u| !u.is_empty() && *u != "nm") {
        return Err(CliError::usage(format!(
            "{}: BUNIT = '{unit}', but slopes are nm of optical path difference across a subaperture",
            args.slopes.display()
        )));
    }
    let shape = array.shape.clone();
    let values = match (shape.as_slice(), args.row) {
        ([rows, columns], row) if *columns == cfg.slope_len() => {
            let row = match row {
                Some(r) => r as usize,
                None if *rows == 1 => 1,
                None => {
                    return Err(CliError::usage(format!(
                        "{}: {rows} rows of slopes; choose one with --row (1 to {rows})",
                        args.slopes.display()
                    )))
                }
            };
            if row > *rows {
                return Err(CliError::usage(format!("--row {row}: {} has {rows} rows", args.slopes.display())));
            }
            array.data[(row - 1) * columns..row * columns].to_vec()
        }
        (_, Some(row)) => {
            return Err(CliError::usage(format!(
                "--row {row}: {} is not a 2-D array of {}-value rows (shape {shape:?})",
                args.slopes.display(),
                cfg.slope_len()
            )))
        }
        _ => array.data,
    };
    if values.len() != cfg.slope_len() {
        return Err(CliError::usage(format!(
            "{}: {} values (shape {:?}), but the configuration has {} slopes ({} sensors, x then y slopes of every subaperture)",
            args.slopes.display(),
            values.len(),
            shape,
            cfg.slope_len(),
            cfg.wfs.len()
        )));
    }
    let slopes: Vec<f32> = values.iter().map(|v| *v as f32).collect();
    // NaN or infinite values are the step's to judge (ignored on an inactive subaperture, a
    // bad frame naming the slope on an active one); a finite value beyond f32 is refused here.
    if let Some(i) = slopes.iter().zip(&values).position(|(s, v)| v.is_finite() && !s.is_finite()) {
        return Err(CliError::usage(format!(
            "{}: slope {} is {}, beyond single precision (at most {:e} nm)",
            args.slopes.display(),
            i + 1,
            values[i],
            f32::MAX
        )));
    }
    Ok(slopes)
}
