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

use std::process::ExitCode;

use fewha_core::hash::fold;
use fewha_core::hash::FNV_OFFSET;
use fewha_core::reference::{SlopeSequence, CONFIG, SEED};
use fewha_core::{Config, Frame, Plan, Serial, State};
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

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str, default: usize| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let (steps, check_every, bad_every) =
        (value("--steps", 100_000), value("--check-every", 100), value("--bad-every", 997));
    let n = CONFIG.slope_len();
    let keep_piston = Config { control: CONFIG.control.with_piston_removal(false), ..CONFIG };
    let mut stores = [0, 1, 2, 3].map(|_| Storage::new(&CONFIG).expect("layout"));
    let [sa, sb, sc, sd] = &mut stores;
    let built = (sa.build(CONFIG), sb.build(CONFIG), sc.build(CONFIG), sd.build(keep_piston));
    let (Ok(mut a), Ok(mut b), Ok(mut c), Ok(mut d)) = built else {
        eprintln!("error: the reference configuration does not build");
        return ExitCode::FAILURE;
    };
    let basis = unseen_basis(a.plan());
    // Largest unseen figures [null space, mirror piston, layer piston] of the faulted run (with
    // the removal) and of the twin without it, and the residual slopes' mean square of the two
    // fault-free runs (with and without).
    let (mut unseen_on, mut unseen_off) = ([0.0f64; 3], [0.0f64; 3]);
    let mut trend: Vec<(usize, [f64; 3], [f64; 3])> = Vec::new();
    let (mut seen_on, mut seen_off) = (0.0f64, 0.0f64);
    let mut unmoved = vec![0.0f32; n];
    let mut max_drift_kept = 0.0f32;
    let mut unseen_early = 0.0f64;
    let mut sequence = SlopeSequence::new(SEED);
    let (mut turbulence, mut frame, mut clean) = (vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]);
    let mut wave = Vec::new();
    let first_active = a.plan().operators().active(0).iter().position(|x| *x != 0).unwrap_or(0);
    let (mut injected, mut reported, mut checks) = (0usize, 0usize, 0usize);
    let (mut max_drift, mut max_residual, mut max_command) = (0.0f32, 0.0f32, 0.0f64);
    let (mut recovery_worst, mut resets) = (0usize, 0usize);
    let mut pending_recovery: Option<usize> = None;
    let mut slow_recoveries = 0usize;
    let mut clean_residual = 0.0f32;
    let mut failures = Vec::new();
    for k in 0..steps {
        // The drift restarts the sequence's amplitude every 4096 steps (bounded turbulence).
        if k % 4096 == 0 {
            sequence = SlopeSequence::new(SEED ^ k as u64);
        }
        sequence.fill(&mut turbulence);
        measure(a.plan(), &turbulence, a.state().previous_commands(), &mut frame, &mut wave);
        measure(c.plan(), &turbulence, c.state().previous_commands(), &mut clean, &mut wave);
        measure(d.plan(), &turbulence, d.state().previous_commands(), &mut unmoved, &mut wave);
        let fault = k > 0 && k % bad_every == 0;
        if fault {
            injected += 1;
            match (k / bad_every) % 3 {
                0 => frame[cfg_slot(first_active)] = f32::NAN,
                1 => frame[CONFIG.slope_offset(1)..CONFIG.slope_offset(1) + CONFIG.wfs[1].slope_len()].fill(f32::NAN),
                _ => frame.iter_mut().for_each(|s| *s = 1e36),
            }
        }
        let sa = a.step(&Serial, &frame);
        let sb = b.step(&Serial, &frame);
        let scl = c.step(&Serial, &clean);
        let sd = d.step(&Serial, &unmoved);
        seen_on += rms(&clean).powi(2);
        seen_off += rms(&unmoved).powi(2);
        let (Ok(sa), Ok(sb), Ok(scl), Ok(_)) = (sa, sb, scl, sd) else {
            failures.push(format!("step {k}: an error from the step"));
            break;
        };
        if sa.is_bad() {
            reported += 1;
            if matches!(
                sa.frame,
                Frame::Bad(fewha_core::BadFrame::Breakdown(_) | fewha_core::BadFrame::NonFiniteCommand { .. })
            ) {
                resets += 1;
                pending_recovery = Some(k);
            }
        }
        if sa.is_bad() != fault || scl.is_bad() {
            failures.push(format!("step {k}: fault {fault}, reported {:?} (clean run {:?})", sa.frame, scl.frame));
        }
        let same_status = sa.frame == sb.frame
            && sa.iterations == sb.iterations
            && sa.residual_norm.to_bits() == sb.residual_norm.to_bits();
        if !same_status || state_hash(a.state()) != state_hash(b.state()) {
            failures.push(format!("step {k}: the monitored run differs from its twin"));
            break;
        }
        if !a.state().as_slice().iter().all(|v| v.is_finite()) {
            failures.push(format!("step {k}: the state is not finite"));
            break;
        }
        if !sa.is_bad() {
            max_residual = max_residual.max(sa.residual_norm);
            if !sa.residual_norm.is_finite() {
                failures.push(format!("step {k}: residual norm {}", sa.residual_norm));
            }
        }
        clean_residual = clean_residual.max(scl.residual_norm);
        max_command = max_command.max(rms(a.state().commands()));
        if let Some(at) = pending_recovery.filter(|at| k > *at) {
            // What the sensors see (the closed-loop residual slopes), against the fault-free run.
            let (seen, seen_clean) = (rms(&frame), rms(&clean));
            if std::env::var_os("FEWHA_SOAK_TRACE").is_some() && [1, 2, 3, 5, 10, 20, 40].contains(&(k - at)) {
                eprintln!("reset at {at}: +{} steps: residual slopes {seen:.3e} against {seen_clean:.3e}", k - at);
            }
            if seen <= 1.01 * seen_clean {
                recovery_worst = recovery_worst.max(k - at);
                pending_recovery = None;
            } else if k - at > RECOVERY_LIMIT {
                slow_recoveries += 1;
                failures.push(format!("step {k}: no recovery within {RECOVERY_LIMIT} steps of the reset at {at}"));
                pending_recovery = None;
            }
        }
        if k % check_every == 0 {
            let (on, off) = (unseen(a.plan(), a.state(), &basis), unseen(d.plan(), d.state(), &basis));
            for i in 0..3 {
                unseen_on[i] = unseen_on[i].max(on[i]);
                unseen_off[i] = unseen_off[i].max(off[i]);
            }
            if on[1..].iter().any(|v| v.is_nan() || *v > PISTON_LIMIT) {
                failures.push(format!("step {k}: pistons {:?} of the commands' RMS, above {PISTON_LIMIT:e}", &on[1..]));
            }
            if k <= steps / 10 {
                unseen_early = unseen_early.max(on[0]);
            }
            if k % (steps / 10).max(1) == 0 {
                trend.push((k, on, off));
            }
            checks += 1;
            match a.residual_drift(&Serial) {
                Ok(d) => {
                    max_drift = max_drift.max(d);
                    if d.is_nan() || d > DRIFT_TOLERANCE {
                        failures.push(format!("step {k}: residual drift {d:e} above {DRIFT_TOLERANCE:e}"));
                    }
                }
                Err(e) => failures.push(format!("step {k}: {e}")),
            }
            if let Ok(drift) = d.residual_drift(&Serial) {
                max_drift_kept = max_drift_kept.max(drift);
            }
        }
    }
    println!("fewha soak: {steps} closed-loop steps of the reference configuration (model plant)");
    println!("  bad frames injected {injected}, reported {reported}; warm-start resets {resets}");
    println!(
        "  recovery after a reset: residual slopes within 1 % of the fault-free run after at most {recovery_worst} steps; {slow_recoveries} of {resets} resets took longer than {RECOVERY_LIMIT} steps"
    );
    println!("  true-residual checks {checks}: largest drift ||(b - M c) - r|| / ||b|| = {max_drift:.3e} (tolerance {DRIFT_TOLERANCE:e}; {max_drift_kept:.3e} without the piston removal)");
    println!(
        "  largest residual norm {max_residual:.3e} ({:.2} x the fault-free run's largest, limit {RESIDUAL_GROWTH}); largest command RMS {max_command:.3e}",
        max_residual / clean_residual
    );
    if max_residual.is_nan() || max_residual > RESIDUAL_GROWTH * clean_residual {
        failures.push(format!(
            "the residual norm reached {max_residual:e}, above {RESIDUAL_GROWTH} x the fault-free {clean_residual:e}"
        ));
    }
    println!(
        "  unseen modes ({} null-space modes of {} commands), largest relative to the commands' RMS:",
        basis.ncols(),
        CONFIG.command_len()
    );
    println!(
        "    with the piston removal    null space {:.2e} ({:.2e} in the first tenth, limit x {UNSEEN_GROWTH}), mirror piston {:.2e}, layer piston {:.2e} (limit {PISTON_LIMIT:e})",
        unseen_on[0], unseen_early, unseen_on[1], unseen_on[2]
    );
    if unseen_on[0].is_nan() || unseen_on[0] > UNSEEN_GROWTH * unseen_early {
        failures.push(format!(
            "the commands' null-space RMS grew to {:.3e} of their RMS, from {unseen_early:.3e} in the first tenth",
            unseen_on[0]
        ));
    }
    println!(
        "    without (fault-free twin)  null space {:.2e}, mirror piston {:.2e}, layer piston {:.2e}",
        unseen_off[0], unseen_off[1], unseen_off[2]
    );
    for (k, on, off) in &trend {
        println!(
            "    step {k:>7}: with {:.2e} {:.2e} {:.2e}  without {:.2e} {:.2e} {:.2e}",
            on[0], on[1], on[2], off[0], off[1], off[2]
        );
    }
    println!(
        "  residual slopes RMS of the fault-free runs: with the removal {:.6e}, without {:.6e} (ratio {:.6})",
        (seen_on / steps as f64).sqrt(),
        (seen_off / steps as f64).sqrt(),
        (seen_on / seen_off).sqrt()
    );
    println!(
        "  monitored run bit-identical to the unmonitored twin: {}",
        if failures.iter().any(|f| f.contains("twin")) { "NO" } else { "yes" }
    );
    if injected != reported {
        failures.push(format!("{injected} bad frames injected but {reported} reported"));
    }
    if failures.is_empty() {
        println!("result: ok");
        ExitCode::SUCCESS
    } else {
        for f in failures.iter().take(20) {
            eprintln!("  {f}");
        }
        println!("result: FAIL ({} problems)", failures.len());
        ExitCode::FAILURE
    }
}

/// The slope index of subaperture `s`'s x slope in sensor 0.
fn cfg_slot(s: usize) -> usize {
    CONFIG.slope_offset(0) + s
}
