//! The soak (`cargo xtask soak`): at least 10^5 closed-loop steps of the reference
//! configuration (`fewha_core::reference`) with bad frames injected, checking that
//!
//! - every injected bad frame is reported as one, and every other frame is good;
//! - the state stays finite and the residual norm bounded (within a factor of the fault-free
//!   run's largest);
//! - the carried PCG residual stays within tolerance of the true one (`Plan::residual_drift`,
//!   checked every `--check-every` steps);
//! - the monitored run is bit-identical to an unmonitored twin fed the same frames;
//! - after a fault that resets the warm start, the loop returns to normal: the residual slopes
//!   the sensors see come back within 1 % of those of a run that never saw the faults, within
//!   [`RECOVERY_LIMIT`] steps. (The commands themselves keep differing in the modes no sensor
//!   sees, which the warm-started PCG carries from step to step.)
//!
//! The loop is closed through a model plant: the measured slopes are the turbulence's
//! (a drifting pseudo-random sequence) minus `Gamma P^DM a^(-1)` computed with the plan's own
//! operators, so the mirrors really correct what is measured and the loop is stable.

use std::ops::ControlFlow;
use std::process::ExitCode;

use fewha_core::hash::fold;
use fewha_core::hash::FNV_OFFSET;
use fewha_core::reference::{SlopeSequence, CONFIG, SEED};
use fewha_core::{Config, Frame, Plan, Reconstructor, Serial, State};
use fewha_host::storage::Storage;

/// The residual norm of the faulted run must stay within this factor of the fault-free run's
/// largest.
const RESIDUAL_GROWTH: f32 = 10.0;
/// Largest accepted drift of the carried residual, relative to ||b||.
const DRIFT_TOLERANCE: f32 = 1e-2;
/// Most steps a reset may take until the residual slopes are back within 1 % of the fault-free
/// run's.
const RECOVERY_LIMIT: usize = 50;
/// Largest accepted mirror or layer piston, relative to the commands' RMS, with the piston
/// removal.
const PISTON_LIMIT: f64 = 1e-5;
/// The commands' null-space RMS (relative to their RMS) over the whole run must stay within
/// this factor of its largest over the first tenth of the run.
const UNSEEN_GROWTH: f64 = 1.5;

/// The orthonormal basis of the commands that no sensor sees: the right singular vectors of
/// the interaction matrix `Gamma P^DM` (all sensors) with singular values below 1e-6 of the
/// largest.
fn unseen_basis(plan: &Plan) -> nalgebra::DMatrix<f64> {
    let cfg = plan.config();
    let (rows, cols) = (cfg.slope_len(), cfg.command_len());
    let mut g = nalgebra::DMatrix::<f64>::zeros(rows, cols);
    let (zero, mut a, mut out) = (vec![0.0f32; rows], vec![0.0f32; cols], vec![0.0f32; rows]);
    let mut wave = Vec::new();
    for j in 0..cols {
        a.fill(0.0);
        a[j] = 1.0;
        measure(plan, &zero, &a, &mut out, &mut wave);
        for (i, v) in out.iter().enumerate() {
            g[(i, j)] = -f64::from(*v);
        }
    }
    let svd = nalgebra::linalg::SVD::new(g.clone(), false, true);
    let v_t = svd.v_t.expect("the SVD's right vectors");
    let largest = svd.singular_values.max();
    // Singular values past the row count are zero: include those rows of V^T too.
    let unseen: Vec<usize> =
        (0..cols).filter(|&k| svd.singular_values.get(k).is_none_or(|s| *s < 1e-6 * largest)).collect();
    let mut basis = nalgebra::DMatrix::<f64>::zeros(cols, unseen.len());
    for (c, &k) in unseen.iter().enumerate() {
        basis.set_column(c, &v_t.row(k).transpose());
    }
    basis
}

/// The unseen-mode figures of one state: the RMS of the commands' projection on `basis`, the
/// largest mirror piston and the largest layer piston (each a mean over its grid), all relative
/// to the commands' RMS.
fn unseen(plan: &Plan, state: &State, basis: &nalgebra::DMatrix<f64>) -> [f64; 3] {
    let cfg = plan.config();
    let commands = state.commands();
    let scale = rms(commands).max(f64::MIN_POSITIVE);
    let a = nalgebra::DVector::from_iterator(commands.len(), commands.iter().map(|v| f64::from(*v)));
    let projection = basis.transpose() * &a;
    let null = (projection.norm_squared() / commands.len() as f64).sqrt();
    let mean = |v: &[f32]| v.iter().map(|x| f64::from(*x)).sum::<f64>() / v.len().max(1) as f64;
    let mirror = (0..cfg.dms.len())
        .map(|m| mean(&commands[cfg.command_offset(m)..cfg.command_offset(m) + cfg.dms[m].len()]).abs())
        .fold(0.0, f64::max);
    // A layer's piston: the mean of its approximation block times k / n (orthonormal basis).
    let layer = (0..cfg.layers.len())
        .map(|l| {
            let n = cfg.layers[l].size as usize;
            let k = n >> cfg.levels_of(l);
            let o = cfg.coefficient_offset(l);
            let c = state.coefficients();
            let block: Vec<f32> = (0..k * k).map(|i| c[o + (i / k) * n + i % k]).collect();
            (mean(&block) * k as f64 / n as f64).abs()
        })
        .fold(0.0, f64::max);
    [null / scale, mirror / scale, layer / scale]
}

/// `out = turbulence - Gamma sum_m P^DM_m a`, per sensor (the model plant).
fn measure(plan: &Plan, turbulence: &[f32], commands: &[f32], out: &mut [f32], wave: &mut Vec<f32>) {
    let cfg = plan.config();
    for (g, w) in cfg.wfs.iter().enumerate() {
        let nodes = w.nodes();
        wave.resize(nodes * nodes, 0.0);
        for (m, dm) in cfg.dms.iter().enumerate() {
            let p = plan.operators().mirror_propagation(g, m);
            let o = cfg.command_offset(m);
            p.apply(&commands[o..o + dm.len()], wave, m > 0);
        }
        let o = cfg.slope_offset(g);
        let s = &mut out[o..o + w.slope_len()];
        plan.operators().shack_hartmann(g).apply(wave, s);
        for (s, t) in s.iter_mut().zip(&turbulence[o..o + w.slope_len()]) {
            *s = *t - *s;
        }
    }
}

fn rms(v: &[f32]) -> f64 {
    (v.iter().map(|x| (*x as f64).powi(2)).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn state_hash(state: &State) -> u64 {
    fold(FNV_OFFSET, state.as_slice())
}

/// The soak's options: `--steps N`, `--check-every K`, `--bad-every B`.
struct Options {
    /// Closed-loop steps.
    steps: usize,
    /// Steps between two true-residual and unseen-mode checks.
    check_every: usize,
    /// Steps between two injected bad frames.
    bad_every: usize,
}

impl Options {
    /// The options from the command line (a flag without a valid number keeps its default).
    fn from_args() -> Options {
        let args: Vec<String> = std::env::args().skip(1).collect();
        let value = |flag: &str, default: usize| {
            args.iter()
                .position(|a| a == flag)
                .and_then(|i| args.get(i + 1))
                .and_then(|v| v.parse().ok())
                .unwrap_or(default)
        };
        Options {
            steps: value("--steps", 100_000),
            check_every: value("--check-every", 100),
            bad_every: value("--bad-every", 997),
        }
    }
}

/// The four closed loops the soak runs side by side.
struct Loops<'a> {
    /// The monitored run, fed the faulted frames.
    monitored: Reconstructor<'a>,
    /// Its unmonitored twin, fed the same frames.
    twin: Reconstructor<'a>,
    /// A run that never sees a fault.
    clean: Reconstructor<'a>,
    /// A fault-free run without the piston removal.
    kept_piston: Reconstructor<'a>,
}

/// The slopes of one step: the turbulence and what each loop's sensors measure.
struct Frames {
    turbulence: Vec<f32>,
    /// The monitored run's (and its twin's) frame, faults injected.
    faulted: Vec<f32>,
    /// The fault-free run's frame.
    clean: Vec<f32>,
    /// The frame of the run without the piston removal.
    kept_piston: Vec<f32>,
    /// The model plant's wavefront work space.
    wave: Vec<f32>,
}

impl Frames {
    fn new(n: usize) -> Frames {
        Frames {
            turbulence: vec![0.0; n],
            faulted: vec![0.0; n],
            clean: vec![0.0; n],
            kept_piston: vec![0.0; n],
            wave: Vec::new(),
        }
    }

    /// Every loop's frame: the turbulence minus what its mirrors corrected.
    fn measure(&mut self, loops: &Loops) {
        let Frames { turbulence, faulted, clean, kept_piston, wave } = self;
        let m = &loops.monitored;
        measure(m.plan(), turbulence, m.state().previous_commands(), faulted, wave);
        let c = &loops.clean;
        measure(c.plan(), turbulence, c.state().previous_commands(), clean, wave);
        let d = &loops.kept_piston;
        measure(d.plan(), turbulence, d.state().previous_commands(), kept_piston, wave);
    }
}

/// What the soak measured, and what went wrong.
#[derive(Default)]
struct Tally {
    /// Largest unseen figures [null space, mirror piston, layer piston] of the faulted run
    /// (with the removal) and of the twin without it.
    unseen_on: [f64; 3],
    unseen_off: [f64; 3],
    /// The unseen figures at every tenth of the run: (step, with, without).
    trend: Vec<(usize, [f64; 3], [f64; 3])>,
    /// The residual slopes' summed mean square of the two fault-free runs (with and without).
    seen_on: f64,
    seen_off: f64,
    /// Largest carried-residual drift of the run without the piston removal.
    max_drift_kept: f32,
    /// Largest null-space figure over the first tenth of the run.
    unseen_early: f64,
    injected: usize,
    reported: usize,
    checks: usize,
    max_drift: f32,
    max_residual: f32,
    max_command: f64,
    /// Most steps a reset took to recover.
    recovery_worst: usize,
    resets: usize,
    /// The step of the latest reset not yet recovered from.
    pending_recovery: Option<usize>,
    slow_recoveries: usize,
    /// Largest residual norm of the fault-free run.
    clean_residual: f32,
    failures: Vec<String>,
}

fn main() -> ExitCode {
    let options = Options::from_args();
    let keep_piston = Config { control: CONFIG.control.with_piston_removal(false), ..CONFIG };
    let mut stores = [0, 1, 2, 3].map(|_| Storage::new(&CONFIG).expect("layout"));
    let [sa, sb, sc, sd] = &mut stores;
    let built = (sa.build(CONFIG), sb.build(CONFIG), sc.build(CONFIG), sd.build(keep_piston));
    let (Ok(monitored), Ok(twin), Ok(clean), Ok(kept_piston)) = built else {
        eprintln!("error: the reference configuration does not build");
        return ExitCode::FAILURE;
    };
    let mut loops = Loops { monitored, twin, clean, kept_piston };
    let basis = unseen_basis(loops.monitored.plan());
    let tally = soak(&options, &mut loops, &basis);
    report(&options, tally, &basis)
}

/// Runs the closed loops for `options.steps` steps (or until a failure that ends the run).
fn soak(options: &Options, loops: &mut Loops, basis: &nalgebra::DMatrix<f64>) -> Tally {
    let mut tally = Tally::default();
    let mut sequence = SlopeSequence::new(SEED);
    let mut frames = Frames::new(CONFIG.slope_len());
    let first_active = loops.monitored.plan().operators().active(0).iter().position(|x| *x != 0).unwrap_or(0);
    for k in 0..options.steps {
        // The drift restarts the sequence's amplitude every 4096 steps (bounded turbulence).
        if k % 4096 == 0 {
            sequence = SlopeSequence::new(SEED ^ k as u64);
        }
        sequence.fill(&mut frames.turbulence);
        frames.measure(loops);
        let fault = k > 0 && k % options.bad_every == 0;
        if fault {
            tally.injected += 1;
            inject_fault(&mut frames.faulted, k / options.bad_every, first_active);
        }
        if step(k, fault, loops, &frames, &mut tally).is_break() {
            break;
        }
        if k % options.check_every == 0 {
            check(k, options.steps, loops, basis, &mut tally);
        }
    }
    tally
}

/// The `fault`-th injected fault, in turn: one NaN slope, a whole sensor of NaN, and slopes
/// so large that the step overflows.
fn inject_fault(frame: &mut [f32], fault: usize, first_active: usize) {
    match fault % 3 {
        0 => frame[cfg_slot(first_active)] = f32::NAN,
        1 => frame[CONFIG.slope_offset(1)..CONFIG.slope_offset(1) + CONFIG.wfs[1].slope_len()].fill(f32::NAN),
        _ => frame.iter_mut().for_each(|s| *s = 1e36),
    }
}

/// Step `k` of every loop and the per-step checks; `Break` ends the run.
fn step(k: usize, fault: bool, loops: &mut Loops, frames: &Frames, tally: &mut Tally) -> ControlFlow<()> {
    let sa = loops.monitored.step(&Serial, &frames.faulted);
    let sb = loops.twin.step(&Serial, &frames.faulted);
    let scl = loops.clean.step(&Serial, &frames.clean);
    let sd = loops.kept_piston.step(&Serial, &frames.kept_piston);
    tally.seen_on += rms(&frames.clean).powi(2);
    tally.seen_off += rms(&frames.kept_piston).powi(2);
    let (Ok(sa), Ok(sb), Ok(scl), Ok(_)) = (sa, sb, scl, sd) else {
        tally.failures.push(format!("step {k}: an error from the step"));
        return ControlFlow::Break(());
    };
    if sa.is_bad() {
        tally.reported += 1;
        if matches!(
            sa.frame,
            Frame::Bad(fewha_core::BadFrame::Breakdown(_) | fewha_core::BadFrame::NonFiniteCommand { .. })
        ) {
            tally.resets += 1;
            tally.pending_recovery = Some(k);
        }
    }
    if sa.is_bad() != fault || scl.is_bad() {
        tally.failures.push(format!("step {k}: fault {fault}, reported {:?} (clean run {:?})", sa.frame, scl.frame));
    }
    let same_status = sa.frame == sb.frame
        && sa.iterations == sb.iterations
        && sa.residual_norm.to_bits() == sb.residual_norm.to_bits();
    if !same_status || state_hash(loops.monitored.state()) != state_hash(loops.twin.state()) {
        tally.failures.push(format!("step {k}: the monitored run differs from its twin"));
        return ControlFlow::Break(());
    }
    if !loops.monitored.state().as_slice().iter().all(|v| v.is_finite()) {
        tally.failures.push(format!("step {k}: the state is not finite"));
        return ControlFlow::Break(());
    }
    if !sa.is_bad() {
        tally.max_residual = tally.max_residual.max(sa.residual_norm);
        if !sa.residual_norm.is_finite() {
            tally.failures.push(format!("step {k}: residual norm {}", sa.residual_norm));
        }
    }
    tally.clean_residual = tally.clean_residual.max(scl.residual_norm);
    tally.max_command = tally.max_command.max(rms(loops.monitored.state().commands()));
    track_recovery(k, frames, tally);
    ControlFlow::Continue(())
}

/// After a reset: whether the residual slopes the sensors see are back within 1 % of the
/// fault-free run's, and in how many steps.
fn track_recovery(k: usize, frames: &Frames, tally: &mut Tally) {
    let Some(at) = tally.pending_recovery.filter(|at| k > *at) else {
        return;
    };
    let (seen, seen_clean) = (rms(&frames.faulted), rms(&frames.clean));
    if std::env::var_os("FEWHA_SOAK_TRACE").is_some() && [1, 2, 3, 5, 10, 20, 40].contains(&(k - at)) {
        eprintln!("reset at {at}: +{} steps: residual slopes {seen:.3e} against {seen_clean:.3e}", k - at);
    }
    if seen <= 1.01 * seen_clean {
        tally.recovery_worst = tally.recovery_worst.max(k - at);
        tally.pending_recovery = None;
    } else if k - at > RECOVERY_LIMIT {
        tally.slow_recoveries += 1;
        tally.failures.push(format!("step {k}: no recovery within {RECOVERY_LIMIT} steps of the reset at {at}"));
        tally.pending_recovery = None;
    }
}

/// The periodic checks at step `k` of `steps`: the unseen modes and pistons, and the carried
/// residual against the true one.
fn check(k: usize, steps: usize, loops: &mut Loops, basis: &nalgebra::DMatrix<f64>, tally: &mut Tally) {
    let (a, d) = (&mut loops.monitored, &mut loops.kept_piston);
    let (on, off) = (unseen(a.plan(), a.state(), basis), unseen(d.plan(), d.state(), basis));
    for i in 0..3 {
        tally.unseen_on[i] = tally.unseen_on[i].max(on[i]);
        tally.unseen_off[i] = tally.unseen_off[i].max(off[i]);
    }
    if on[1..].iter().any(|v| v.is_nan() || *v > PISTON_LIMIT) {
        tally.failures.push(format!("step {k}: pistons {:?} of the commands' RMS, above {PISTON_LIMIT:e}", &on[1..]));
    }
    if k <= steps / 10 {
        tally.unseen_early = tally.unseen_early.max(on[0]);
    }
    if k % (steps / 10).max(1) == 0 {
        tally.trend.push((k, on, off));
    }
    tally.checks += 1;
    match a.residual_drift(&Serial) {
        Ok(d) => {
            tally.max_drift = tally.max_drift.max(d);
            if d.is_nan() || d > DRIFT_TOLERANCE {
                tally.failures.push(format!("step {k}: residual drift {d:e} above {DRIFT_TOLERANCE:e}"));
            }
        }
        Err(e) => tally.failures.push(format!("step {k}: {e}")),
    }
    if let Ok(drift) = d.residual_drift(&Serial) {
        tally.max_drift_kept = tally.max_drift_kept.max(drift);
    }
}

/// Prints the figures, judges the run's bounds and returns the exit code.
fn report(options: &Options, mut tally: Tally, basis: &nalgebra::DMatrix<f64>) -> ExitCode {
    let steps = options.steps;
    let t = &mut tally;
    println!("fewha soak: {steps} closed-loop steps of the reference configuration (model plant)");
    println!("  bad frames injected {}, reported {}; warm-start resets {}", t.injected, t.reported, t.resets);
    println!(
        "  recovery after a reset: residual slopes within 1 % of the fault-free run after at most {} steps; {} of {} resets took longer than {RECOVERY_LIMIT} steps",
        t.recovery_worst, t.slow_recoveries, t.resets
    );
    println!("  true-residual checks {}: largest drift ||(b - M c) - r|| / ||b|| = {:.3e} (tolerance {DRIFT_TOLERANCE:e}; {:.3e} without the piston removal)", t.checks, t.max_drift, t.max_drift_kept);
    let (max_residual, clean_residual) = (t.max_residual, t.clean_residual);
    println!(
        "  largest residual norm {max_residual:.3e} ({:.2} x the fault-free run's largest, limit {RESIDUAL_GROWTH}); largest command RMS {:.3e}",
        max_residual / clean_residual,
        t.max_command
    );
    if max_residual.is_nan() || max_residual > RESIDUAL_GROWTH * clean_residual {
        t.failures.push(format!(
            "the residual norm reached {max_residual:e}, above {RESIDUAL_GROWTH} x the fault-free {clean_residual:e}"
        ));
    }
    report_unseen(t, basis);
    println!(
        "  residual slopes RMS of the fault-free runs: with the removal {:.6e}, without {:.6e} (ratio {:.6})",
        (t.seen_on / steps as f64).sqrt(),
        (t.seen_off / steps as f64).sqrt(),
        (t.seen_on / t.seen_off).sqrt()
    );
    println!(
        "  monitored run bit-identical to the unmonitored twin: {}",
        if t.failures.iter().any(|f| f.contains("twin")) { "NO" } else { "yes" }
    );
    if t.injected != t.reported {
        t.failures.push(format!("{} bad frames injected but {} reported", t.injected, t.reported));
    }
    if t.failures.is_empty() {
        println!("result: ok");
        ExitCode::SUCCESS
    } else {
        for f in t.failures.iter().take(20) {
            eprintln!("  {f}");
        }
        println!("result: FAIL ({} problems)", t.failures.len());
        ExitCode::FAILURE
    }
}

/// The unseen-mode figures, with and without the piston removal, and their trend; judges the
/// null space's growth.
fn report_unseen(t: &mut Tally, basis: &nalgebra::DMatrix<f64>) {
    println!(
        "  unseen modes ({} null-space modes of {} commands), largest relative to the commands' RMS:",
        basis.ncols(),
        CONFIG.command_len()
    );
    let (on, early) = (t.unseen_on, t.unseen_early);
    println!(
        "    with the piston removal    null space {:.2e} ({early:.2e} in the first tenth, limit x {UNSEEN_GROWTH}), mirror piston {:.2e}, layer piston {:.2e} (limit {PISTON_LIMIT:e})",
        on[0], on[1], on[2]
    );
    if on[0].is_nan() || on[0] > UNSEEN_GROWTH * early {
        t.failures.push(format!(
            "the commands' null-space RMS grew to {:.3e} of their RMS, from {early:.3e} in the first tenth",
            on[0]
        ));
    }
    let off = t.unseen_off;
    println!(
        "    without (fault-free twin)  null space {:.2e}, mirror piston {:.2e}, layer piston {:.2e}",
        off[0], off[1], off[2]
    );
    for (k, on, off) in &t.trend {
        println!(
            "    step {k:>7}: with {:.2e} {:.2e} {:.2e}  without {:.2e} {:.2e} {:.2e}",
            on[0], on[1], on[2], off[0], off[1], off[2]
        );
    }
}

/// The slope index of subaperture `s`'s x slope in sensor 0.
fn cfg_slot(s: usize) -> usize {
    CONFIG.slope_offset(0) + s
}
