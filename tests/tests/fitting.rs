//! The least-squares fit of MCAO with more layers than mirrors (docs/design.md §3.8) against a dense
//! f64 least-squares solve: the CG on the normal equations, run long from zero, reaches the
//! minimum-norm minimiser of `sum_t w_t || mask (P^DM_t a - P^L_t phi) ||^2`; a few
//! warm-started iterations per step track it in closed loop.

use fewha_core::internals::solver::least_squares;
use fewha_core::internals::solver::system::inverse_transform;
use fewha_core::internals::solver::workspace::carve;
use fewha_core::{Mode, Serial};
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_fit, Rng};
use fewha_tests::dense::{relative_error, widen};
use nalgebra::{DMatrix, DVector};

#[test]
fn cg_fit_reaches_the_dense_least_squares_solution() {
    let preset = small_fit(200);
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let r = storage.build(cfg).expect("plan");
    let plan = r.plan();
    let layout = *plan.layout();
    let Mode::McaoFit { directions, weights, .. } = cfg.mode else { panic!("a fit configuration") };
    let mut rng = Rng(21);
    let c: Vec<f32> = rng.vector(cfg.coefficient_len()).iter().map(|v| 50.0 * v).collect();
    let mut scratch = vec![0.0f32; layout.scratch_len()];
    let (_, mut ws) = carve(&cfg, &layout, &mut scratch);

    // The fit, from zero.
    let mut x = vec![0.0f32; cfg.command_len()];
    least_squares::fit(plan.operators(), &Serial, &c, &mut x, &mut ws);
    let fitted: Vec<f32> = ws.dms.iter().flat_map(|d| d.fitted.iter().copied()).collect();
    assert_eq!(fitted, x, "the fitted commands are the CG's x");

    // Dense: rows sqrt(w_t) mask P^DM_t, targets sqrt(w_t) mask P^L_t phi.
    inverse_transform(plan.operators(), &Serial, &c, &mut ws, None);
    let phi = ws.grids.to_vec();
    let n_e = cfg.fit_grid_side();
    let mask = plan.operators().pupil_mask();
    let inside: Vec<usize> = (0..n_e * n_e).filter(|&k| mask[k] != 0).collect();
    let rows = directions.len() * inside.len();
    let mut a = DMatrix::<f64>::zeros(rows, cfg.command_len());
    let mut b = DVector::<f64>::zeros(rows);
    let mut image = vec![0.0f32; n_e * n_e];
    for (t, w) in weights.iter().enumerate() {
        let s = (*w as f64).sqrt();
        for (l, layer) in cfg.layers.iter().enumerate() {
            let o = cfg.coefficient_offset(l);
            plan.operators().direction_layer_propagation(t, l).apply(&phi[o..o + layer.len()], &mut image, l > 0);
        }
        for (i, k) in inside.iter().enumerate() {
            b[t * inside.len() + i] = s * image[*k] as f64;
        }
        for (m, dm) in cfg.dms.iter().enumerate() {
            let mut unit = vec![0.0f32; dm.len()];
            for j in 0..dm.len() {
                unit[j] = 1.0;
                plan.operators().direction_mirror_propagation(t, m).apply(&unit, &mut image, false);
                unit[j] = 0.0;
                for (i, k) in inside.iter().enumerate() {
                    a[(t * inside.len() + i, cfg.command_offset(m) + j)] = s * image[*k] as f64;
                }
            }
        }
    }
    let y_dense = a.transpose() * &b;
    let ey = relative_error(&widen(ws.least_squares.y), y_dense.as_slice());
    println!("y: relative error {ey:.2e}");
    let svd = a.clone().svd(true, true);
    let sv = &svd.singular_values;
    let positive: Vec<f64> = sv.iter().copied().filter(|v| *v > 1e-7 * sv.max()).collect();
    println!(
        "A: {} of {} singular values above 1e-7 max, condition {:.2e}",
        positive.len(),
        sv.len(),
        sv.max() / positive.iter().copied().fold(f64::INFINITY, f64::min)
    );
    let minimum_norm = svd.solve(&b, 1e-7 * svd.singular_values.max()).expect("SVD solve");
    let e = relative_error(&widen(&x), minimum_norm.as_slice());
    let objective = |v: &DVector<f64>| (&a * v - &b).norm_squared();
    let (ours, best) = (objective(&DVector::from_vec(widen(&x))), objective(&minimum_norm));
    println!("fit: relative error {e:.2e} against the minimum-norm solution; objective {ours:.6e} vs {best:.6e}");
    assert!(e < 1e-3, "the CG fit differs from the dense least-squares solution: {e}");
    assert!((ours - best) / best < 1e-5, "objective {ours} vs {best}");
}
