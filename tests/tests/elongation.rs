//! LGS spot elongation in the noise model (docs/design.md §3.3): the plan's 2 x 2 blocks are symmetric
//! positive definite and are the inverses of the covariances the physics gives (dense f64
//! oracle), the core's `C^-1` equals the dense MAP weight `B - B T (T^T B T)^-1 T^T B` (blind to
//! tip-tilt), and the simulation's elongated noise
//! has that covariance. Given per-subaperture covariances (`Config::noise_covariances`, a
//! host's calibrated noise) take the same path: the core's weight equals the dense one built
//! from them.

use fewha_core::Wfs;
use fewha_host::sim::sensors::SensorModel;
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_mcao_elongated, Rng};
use fewha_tests::dense::{elongated_covariance, noise_of_config, relative_error, widen};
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
        for (s, block) in noise.blocks.chunks_exact(3).take(noise.active.len()).enumerate() {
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
fn core_noise_weighting_equals_the_dense_map_weight() {
    check_against_dense(small_mcao_elongated());
}

#[test]
fn the_projected_weight_equals_the_dense_p_b_p() {
    check_against_dense(fewha_tests::configs::small_mcao_elongated_projected());
}

#[test]
fn given_covariances_weigh_as_the_dense_map_weight() {
    check_against_dense(fewha_tests::configs::small_mcao_given_noise());
}

fn check_against_dense(preset: fewha_host::presets::Preset) {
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
        assert_eq!(!noise.blocks.is_empty(), cfg.noise_blocks_of(g), "WFS {g}: blocks where the config has them");
        let dense = noise_of_config(&cfg, g, noise.active) * DVector::from_vec(widen(&slopes));
        let e = relative_error(&widen(&applied), dense.as_slice());
        println!("WFS {g}: relative error {e:.2e}");
        assert!(e < 1e-5, "WFS {g}: C^-1 s differs from the dense MAP weight: {e}");
        let m = noise_of_config(&cfg, g, noise.active);
        assert!((&m - m.transpose()).norm() <= 1e-12 * m.norm(), "the weight is symmetric");
        if wfs.tip_tilt_blind {
            // Blind to tip-tilt: C^-1 T = 0 (dense), and the core's weight of a pure tip-tilt
            // vanishes to f32 rounding.
            let n = noise.active.len();
            let mut tilt = vec![0.0f32; 2 * n];
            for (i, a) in noise.active.iter().enumerate() {
                if *a != 0 {
                    tilt[i] = 1.0;
                    tilt[n + i] = -0.5;
                }
            }
            let dense_tilt = &m * DVector::from_vec(widen(&tilt));
            assert!(dense_tilt.norm() <= 1e-9 * m.norm(), "WFS {g}: dense C^-1 T is not 0");
            let mut core_tilt = tilt.clone();
            noise.apply(&mut core_tilt, &mut partials);
            let size: f64 = noise.blocks.iter().map(|v| (*v as f64).abs()).fold(0.0, f64::max) * (n as f64).sqrt();
            let left = core_tilt.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
            assert!(
                left <= 1e-5 * size.max(noise.inverse_variance as f64 * (n as f64).sqrt()),
                "WFS {g}: core C^-1 T = {left:e}"
            );
        }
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
