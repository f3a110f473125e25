//! LGS spot elongation in the noise model (docs/design.md §3.3): the plan's 2 x 2 blocks are symmetric
//! positive definite and are the inverses of the covariances the physics gives (dense f64
//! oracle), the core's `C^-1` equals the dense `P B P`, and the simulation's elongated noise
//! has that covariance.

use fewha_core::Wfs;
use fewha_host::sim::sensors::SensorModel;
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_mcao_elongated, Rng};
use fewha_tests::dense::{elongated_covariance, noise_of, relative_error, widen};
use nalgebra::{DVector, Matrix2};
use rand::SeedableRng;

#[test]
fn blocks_are_spd_inverses_of_the_physical_covariances() {
    let preset = small_mcao_elongated();
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let r = storage.build(cfg).expect("plan");
    let mut worst = 0.0f64;
    let mut most_elongated = 1.0f64;
    for (g, wfs) in cfg.wfs.iter().enumerate() {
        let noise = r.plan().operators().noise(g);
        if wfs.elongation.is_none() {
            assert!(noise.blocks.is_empty(), "a round spot has no blocks");
            continue;
        }
        for (s, block) in noise.blocks.chunks_exact(3).enumerate() {
            if noise.active[s] == 0 {
                assert_eq!(block, [0.0, 0.0, 0.0]);
                continue;
            }
            let b = Matrix2::new(block[0] as f64, block[1] as f64, block[1] as f64, block[2] as f64);
            assert!(b[(0, 0)] > 0.0 && b.determinant() > 0.0, "block {s} of WFS {g} is not SPD: {b}");
            let c = elongated_covariance(&cfg.telescope, wfs, s);
            let error = (b * c - Matrix2::identity()).norm();
            worst = worst.max(error);
            let eigen = c.symmetric_eigenvalues();
            most_elongated = most_elongated.max(eigen.max() / eigen.min());
        }
    }
    println!("|B C - I| at most {worst:.2e}; largest variance ratio {most_elongated:.2}");
    assert!(worst < 1e-6);
    assert!(most_elongated > 2.0, "the test configuration should elongate noticeably");
}

#[test]
fn core_noise_weighting_equals_the_dense_p_b_p() {
    let preset = small_mcao_elongated();
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let r = storage.build(cfg).expect("plan");
    let mut rng = Rng(3);
    for (g, wfs) in cfg.wfs.iter().enumerate() {
        let noise = r.plan().operators().noise(g);
        let slopes = rng.vector(wfs.slope_len());
        let mut applied = slopes.clone();
        let mut partials = vec![0.0f32; 2 * fewha_core::internals::reduce::block_count(wfs.slope_len() / 2)];
        noise.apply(&mut applied, &mut partials);
        let dense = noise_of(&cfg.telescope, wfs, noise.active) * DVector::from_vec(widen(&slopes));
        let e = relative_error(&widen(&applied), dense.as_slice());
        println!("WFS {g}: relative error {e:.2e}");
        assert!(e < 1e-5, "WFS {g}: C^-1 s differs from the dense P B P s: {e}");
        let m = noise_of(&cfg.telescope, wfs, noise.active);
        assert!((&m - m.transpose()).norm() <= 1e-12 * m.norm(), "P B P is symmetric");
    }
}

#[test]
fn simulated_elongated_noise_has_the_modelled_covariance() {
    let preset = small_mcao_elongated();
    let wfs: Wfs = preset.wfs[0];
    let model = SensorModel::with_elongation(&preset.telescope, &wfs, 4, 1.0, wfs.elongation);
    let n = wfs.slope_len();
    let samples = 20_000;
    let ns = wfs.subapertures as usize;
    // Subaperture (2, 6), far from the launch position on this laser's side.
    let s = 2 * ns + 6;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut sum = Matrix2::<f64>::zeros();
    let mut slopes = vec![0.0f32; n];
    for _ in 0..samples {
        slopes.fill(0.0);
        model.perturb(&mut rng, 0.0, true, &mut slopes);
        let v = nalgebra::Vector2::new(slopes[s] as f64, slopes[ns * ns + s] as f64);
        sum += v * v.transpose();
    }
    let empirical = sum / samples as f64;
    let expected = elongated_covariance(&preset.telescope, &wfs, s);
    let error = (empirical - expected).norm() / expected.norm();
    println!("empirical covariance {empirical:.4}, model {expected:.4}: relative error {error:.3}");
    assert!(error < 0.05, "{error}");
}
