//! The dense f64 oracle (docs/design.md §3.7): the matrix-free M and b against their
//! dense assembly, M symmetric positive definite, the PCG against a direct Cholesky solve, the
//! fused PCG of Algorithm 2 against textbook PCG, and the warm restart's carried residual
//! against the true residual.

use fewha_core::{Control, Serial};
use fewha_host::presets::Preset;
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_ltao, small_ltao_node_on_axis, small_mcao, small_mcao_elongated, small_moao, Rng};
use fewha_tests::dense::{apply_matrix_free, relative_error, rhs_matrix_free, widen, DenseSystem};
use nalgebra::DVector;

fn slopes_for(preset: &Preset, rng: &mut Rng) -> Vec<f32> {
    rng.vector(preset.config().slope_len()).iter().map(|v| v * 3.0).collect()
}

#[test]
fn matrix_free_system_and_rhs_equal_dense_assembly() {
    for preset in [small_mcao(), small_ltao(), small_ltao_node_on_axis(), small_moao(), small_mcao_elongated()] {
        let mut storage = Storage::new(&preset.config()).expect("layout");
        let r = storage.build(preset.config()).expect("plan");
        let dense = DenseSystem::assemble(r.plan());
        let mut rng = Rng(7);
        let x = rng.vector(preset.config().coefficient_len());
        let mf = widen(&apply_matrix_free(r.plan(), &x));
        let reference = &dense.system * DVector::from_vec(widen(&x));
        let e = relative_error(&mf, reference.as_slice());
        println!("M x: relative error {e:.2e}");
        assert!(e < 1e-5, "M x differs from the dense assembly: {e}");

        let s = slopes_for(&preset, &mut rng);
        let b = widen(&rhs_matrix_free(r.plan(), &s));
        let e = relative_error(&b, dense.rhs(&s).as_slice());
        println!("b: relative error {e:.2e}");
        assert!(e < 1e-5, "b differs from the dense assembly: {e}");
    }
}

#[test]
fn matrix_free_system_is_symmetric_positive_definite() {
    for preset in [small_mcao(), small_mcao_elongated()] {
        symmetric_positive_definite(&preset);
    }
}

fn symmetric_positive_definite(preset: &Preset) {
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let r = storage.build(preset.config()).expect("plan");
    let n = preset.config().coefficient_len();
    // Assemble M column by column from the matrix-free operator itself.
    let mut m = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut e = vec![0.0f32; n];
    for k in 0..n {
        e[k] = 1.0;
        let col = apply_matrix_free(r.plan(), &e);
        e[k] = 0.0;
        for (i, v) in col.iter().enumerate() {
            m[(i, k)] = *v as f64;
        }
    }
    let asymmetry = (&m - m.transpose()).norm() / m.norm();
    println!("||M - M^T|| / ||M|| = {asymmetry:.2e}");
    assert!(asymmetry < 1e-6);
    let symmetric = (&m + m.transpose()) * 0.5;
    let eigen = symmetric.symmetric_eigenvalues();
    let (min, max) = (eigen.min(), eigen.max());
    println!("eigenvalues of M: min {min:.3e}, max {max:.3e}, condition {:.3e}", max / min);
    assert!(min > 0.0, "M is not positive definite: smallest eigenvalue {min}");
}

/// One cold step of `iterations` PCG iterations in open loop with gain 1: the state's c.
fn cold_solve(preset: &Preset, iterations: u32, slopes: &[f32]) -> Vec<f32> {
    let mut p = preset.clone();
    p.solver.iterations = iterations;
    p.control = Control::open(1.0);
    let mut storage = Storage::new(&p.config()).expect("layout");
    let mut r = storage.build(p.config()).expect("plan");
    let status = r.step(&Serial, slopes).expect("step");
    assert!(!status.is_bad(), "{status:?}");
    r.state().coefficients().to_vec()
}

/// The small system with a strong prior (alpha x 1e5): a well-conditioned variant on which
/// f32 PCG can converge to 1e-4 in the Euclidean norm. With the physical alpha and noise
/// (about 1 nm on 1 m subapertures) half of the preconditioned spectrum of this 2-LGS system
/// lies below 1e-3 (modes the sensors cannot see, set by the weak prior), and the Euclidean
/// error is dominated by layer pistons whose right-hand side is f32 rounding amplified by
/// `1 / (alpha d)`; that case is checked in the energy norm below.
fn well_conditioned(mut preset: Preset) -> Preset {
    preset.solver.regularization = fewha_core::Regularization::Physical { scale: 1e5 };
    preset
}

#[test]
fn pcg_reaches_the_direct_solution() {
    for preset in [well_conditioned(small_mcao()), well_conditioned(small_ltao())] {
        let mut storage = Storage::new(&preset.config()).expect("layout");
        let r = storage.build(preset.config()).expect("plan");
        let dense = DenseSystem::assemble(r.plan());
        let s = slopes_for(&preset, &mut Rng(11));
        let direct = dense.solve(&dense.rhs(&s)).expect("Cholesky");
        let mut last = f64::INFINITY;
        for iterations in [10, 50, 100, 200] {
            let c = widen(&cold_solve(&preset, iterations, &s));
            let e = relative_error(&c, direct.as_slice());
            let energy = dense.energy_error(&c, direct.as_slice());
            println!("{iterations} iterations: relative error to the direct solve {e:.2e} (energy norm {energy:.2e})");
            last = e;
        }
        assert!(last <= 1e-4, "PCG did not reach the direct solution: {last}");
    }
}

/// `preset` with realistic noise (30 times the small systems' sigma), its dense system and
/// its direct solution for a random slope vector, and the energy-norm error of cold solves
/// of each of `iterations` (which must decrease).
fn energy_errors(mut preset: Preset, iterations: &[u32]) -> (DenseSystem, nalgebra::DVector<f64>, Vec<f64>) {
    for w in preset.wfs.iter_mut() {
        w.noise_sigma *= 30.0; // 30 nm on the LGS, 15 nm on the NGS: a realistic SNR
    }
    for c in preset.noise_covariances.iter_mut().flatten() {
        *c *= 900.0; // the same SNR for given covariances
    }
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let r = storage.build(preset.config()).expect("plan");
    let dense = DenseSystem::assemble(r.plan());
    let s: Vec<f32> = Rng(11).vector(preset.config().slope_len()).iter().map(|v| v * 300.0).collect();
    let direct = dense.solve(&dense.rhs(&s)).expect("Cholesky");
    let mut errors = Vec::new();
    for &n in iterations {
        let c = widen(&cold_solve(&preset, n, &s));
        let e = dense.energy_error(&c, direct.as_slice());
        println!("{n} iterations: energy-norm error {e:.3e}");
        assert!(errors.last().is_none_or(|p| e < *p), "the energy-norm error must decrease: {e} after {errors:?}");
        errors.push(e);
    }
    (dense, direct, errors)
}

#[test]
fn pcg_converges_in_energy_norm_with_the_physical_alpha() {
    let (_, _, errors) = energy_errors(small_mcao(), &[4, 8, 50, 200, 400]);
    let last = errors.last().copied().unwrap_or(f64::INFINITY);
    assert!(last < 1e-2, "energy-norm error after 400 iterations: {last}");
}

#[test]
fn fused_pcg_equals_textbook_pcg() {
    let preset = well_conditioned(small_mcao());
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let r = storage.build(preset.config()).expect("plan");
    let dense = DenseSystem::assemble(r.plan());
    let s = slopes_for(&preset, &mut Rng(5));
    let b = dense.rhs(&s);
    let mut jinv = vec![0.0f32; preset.config().coefficient_len()];
    r.plan().inverse_preconditioner().expand_into(&mut jinv);
    let jinv = DVector::from_vec(widen(&jinv));
    // Textbook PCG in f64 from c = 0.
    let n = b.len();
    let mut c = DVector::zeros(n);
    let mut res = b.clone();
    let mut z = res.component_mul(&jinv);
    let mut p = z.clone();
    let mut rho = res.dot(&z);
    for k in 1..=8u32 {
        let q = &dense.system * &p;
        let alpha = rho / p.dot(&q);
        c += alpha * &p;
        res -= alpha * &q;
        z = res.component_mul(&jinv);
        let rho_new = res.dot(&z);
        p = &z + (rho_new / rho) * &p;
        rho = rho_new;
        let fused = widen(&cold_solve(&preset, k, &s));
        let e = relative_error(&fused, c.as_slice());
        println!("iterate {k}: fused (f32) vs textbook (f64) relative difference {e:.2e}");
        // f32 rounding of the fused recurrences grows with the iterate on this system whose
        // preconditioned condition number is about 1e4: 6e-6 at the first iterate, about
        // 1.5e-4 at the eighth.
        assert!(e < 5e-4, "iterate {k} differs: {e}");
    }
}

#[test]
fn warm_restart_keeps_the_carried_residual_close_to_the_true_one() {
    let preset = small_mcao();
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let mut r = storage.build(preset.config()).expect("plan");
    let dense = DenseSystem::assemble(r.plan());
    let mut rng = Rng(3);
    let base = slopes_for(&preset, &mut rng);
    let mut worst = 0.0f64;
    for step in 0..60 {
        // Slowly evolving slopes, as frozen flow gives.
        let noise = rng.vector(base.len());
        let s: Vec<f32> = base.iter().zip(&noise).map(|(b, n)| b * (1.0 + 0.02 * step as f32) + 0.3 * n).collect();
        let status = r.step(&Serial, &s).expect("step");
        assert!(!status.is_bad());
        // In closed loop the step solved with pseudo-open-loop slopes; the state's b is the
        // right-hand side it used, and the true residual is b - M c.
        let b = DVector::from_vec(widen(r.state().rhs()));
        let c = DVector::from_vec(widen(r.state().coefficients()));
        let truth = &b - &dense.system * &c;
        let drift = relative_error(&widen(r.state().residual()), truth.as_slice()) * truth.norm() / b.norm();
        worst = worst.max(drift);
    }
    println!("60 warm steps: max ||r - (b - M c)|| / ||b|| = {worst:.2e}");
    assert!(worst < 1e-4, "carried residual drifted: {worst}");
}

/// Given per-subaperture noise covariances: the step converges to the dense direct solution
/// of the system they weight (printed: the energy-norm errors after 4, 50, 400 and 800
/// iterations; as with elongation, the weights J^-1 does not see slow the tail).
#[test]
fn given_noise_covariances_converge_to_their_direct_solution() {
    let (_, _, errors) = energy_errors(fewha_tests::configs::small_mcao_given_noise(), &[4, 50, 400, 800]);
    let last = errors.last().copied().unwrap_or(f64::INFINITY);
    assert!(last < 1e-2, "energy-norm error after 800 iterations: {last}");
}

/// Both weights of an elongated tip-tilt-blind sensor (the exact MAP weight and `Pi B Pi`)
/// converge to their own dense direct solutions in the energy norm; printed: the error after
/// 4, 8, 50, 200 and 800 cold iterations for each, and how far apart the two solutions are.
#[test]
fn both_elongated_weights_converge_to_their_direct_solutions() {
    let mut solutions = Vec::new();
    for (name, preset) in [
        ("exact MAP", fewha_tests::configs::small_mcao_elongated()),
        ("Pi B Pi", fewha_tests::configs::small_mcao_elongated_projected()),
    ] {
        println!("{name}:");
        let (dense, direct, errors) = energy_errors(preset, &[4, 8, 50, 200, 800]);
        let last = errors.last().copied().unwrap_or(f64::INFINITY);
        assert!(last < 1e-2, "{name}: energy-norm error after 800 iterations: {last}");
        solutions.push((dense, direct));
    }
    let (map, map_solution) = &solutions[0];
    let apart = map.energy_error(solutions[1].1.as_slice(), map_solution.as_slice());
    println!("the Pi B Pi solution is {apart:.3e} from the MAP one in the MAP system's energy norm");
    assert!(apart > 1e-6, "the two weights should differ with elongation");
}
