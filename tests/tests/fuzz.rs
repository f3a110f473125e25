//! Property-based fuzzing of the reliability guarantees: arbitrary configurations (dimensions, counts,
//! every f32 field from arbitrary bit patterns) are either rejected by validation with an error
//! or build a plan; arbitrary slope frames (arbitrary f32 bit patterns, arbitrary lengths) give
//! an error or a step status. Never a panic: proptest fails the test on one.

use fewha_core::config::{Control, Dm, GuideStar, Layer, Levels, LoopMode, Regularization, Solver, Telescope, Wfs};
use fewha_core::{Elongation, Frame, Serial, Wavelet};
use fewha_host::presets::Preset;
use fewha_host::storage::Storage;
use fewha_tests::configs::small_mcao;
use proptest::prelude::*;

/// An f32 from arbitrary bits once in twenty, a plausible value otherwise (so that a fair
/// share of the configurations is valid and reaches the plan and the step).
fn any_f32(plausible: std::ops::Range<f32>) -> impl Strategy<Value = f32> {
    prop_oneof![1 => any::<u32>().prop_map(f32::from_bits), 19 => plausible]
}

/// Mostly the sizes of the small configuration, sometimes anything, zero or absurd.
fn size(usual: u32) -> impl Strategy<Value = u32> {
    prop_oneof![16 => Just(usual), 2 => 0u32..40, 1 => Just(u32::MAX), 1 => Just(9000u32)]
}

fn wfs() -> impl Strategy<Value = Wfs> {
    (
        size(8),
        prop_oneof![8 => Just(1u32), 1 => 0u32..6],
        (any_f32(-1e-4..1e-4), any_f32(-1e-4..1e-4)),
        prop_oneof![Just(None), any_f32(3e4..1e5).prop_map(Some)],
        any_f32(0.01..10.0),
        any::<bool>(),
        any_f32(0.1..1.0),
        prop_oneof![3 => Just(None), 1 => (any_f32(-5.0..5.0), any_f32(0.0..2e4), any_f32(1e-6..1e-5)).prop_map(Some)],
    )
        .prop_map(|(ns, k, (dx, dy), height, sigma, tt, threshold, elongation)| Wfs {
            subapertures: ns,
            nodes_per_subaperture: k,
            direction: [dx, dy],
            guide_star: match height {
                Some(height) => GuideStar::Laser { height },
                None => GuideStar::Natural,
            },
            noise_sigma: sigma,
            tip_tilt_blind: tt,
            illumination_threshold: threshold,
            elongation: elongation.map(|(x, t, s)| Elongation {
                launch: [x, 0.0],
                sodium_thickness: t,
                spot_size: s,
                weight: Default::default(),
            }),
        })
}

fn layer() -> impl Strategy<Value = Layer> {
    (any_f32(0.0..8e3), any_f32(0.05..1.0), size(16), any_f32(0.9..1.1)).prop_map(|(h, f, n, s)| Layer::new(h, f, n, s))
}

fn dm() -> impl Strategy<Value = Dm> {
    (any_f32(0.0..8e3), size(9), any_f32(0.9..1.1)).prop_map(|(h, n, p)| Dm::new(h, n, p))
}

fn preset() -> impl Strategy<Value = Preset> {
    (
        (any_f32(7.5..8.5), any_f32(0.0..0.3)),
        prop::collection::vec(wfs(), 1..4),
        prop::collection::vec(layer(), 1..4),
        prop::collection::vec(dm(), 1..4),
        (0u32..12, any_f32(0.05..0.3), prop_oneof![Just(None), any_f32(1e-12..1e-6).prop_map(Some)]),
        (any::<bool>(), any_f32(0.05..1.0)),
        (0u8..4, prop::bool::weighted(0.9)),
    )
        .prop_map(
            |((d, obstruction), wfs, mut layers, dms, (iterations, r0, alpha), (closed, gain), (mode, normalise))| {
                // Usually a profile that sums to 1, as validation demands.
                let total: f32 = layers.iter().map(|l| l.cn2_fraction).sum();
                if normalise && total.is_finite() && total > 0.0 {
                    layers.iter_mut().for_each(|l| l.cn2_fraction /= total);
                }
                let mut p = small_mcao();
                p.telescope = Telescope::new(d, obstruction);
                p.wfs = wfs;
                p.layers = layers;
                p.dms = dms;
                p.solver = Solver {
                    iterations,
                    regularization: alpha.map_or(Regularization::Physical { scale: 1.0 }, Regularization::Fixed),
                    r0,
                };
                p.basis = fewha_core::Basis { wavelet: Wavelet::Db3, levels: Levels::Full };
                p.control =
                    Control { loop_mode: if closed { LoopMode::Closed } else { LoopMode::Open }, gain, ..p.control };
                match mode {
                    1 => p.mode = fewha_host::presets::PresetMode::Ltao([1e-5, 0.0]),
                    2 => p.mode = fewha_host::presets::PresetMode::Moao(vec![[0.0, 0.0]; p.dms.len()]),
                    3 => {
                        p.mode = fewha_host::presets::PresetMode::McaoFit(fewha_host::presets::LeastSquaresFit {
                            directions: vec![[0.0, 0.0], [2e-5, 0.0]],
                            weights: vec![1.0, 0.5],
                            iterations: 3,
                        })
                    }
                    _ => {}
                }
                p
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    /// Validation decides; a configuration it accepts builds a plan or reports a plan-time
    /// error (footprint, no active subaperture, alpha out of range), and then steps.
    #[test]
    fn arbitrary_configurations_give_an_error_or_a_plan(p in preset()) {
        let cfg = p.config();
        if let Err(e) = cfg.validate() {
            eprintln!("fuzz: rejected: {e}");
            return Ok(());
        }
        let mut storage = Storage::new(&cfg).expect("layout");
        let built = storage.build(cfg);
        if let Err(e) = &built {
            eprintln!("fuzz: plan error: {e}");
        }
        if let Ok(mut r) = built {
            eprintln!("fuzz: built a plan");
            let slopes = vec![1.0f32; cfg.slope_len()];
            let status = r.step(&Serial, &slopes);
            prop_assert!(status.is_ok());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, failure_persistence: None, ..ProptestConfig::default() })]

    /// Arbitrary bit patterns in a frame: a status, never a panic; the state stays finite
    /// whatever arrives (bad frames hold it, good ones keep it finite).
    #[test]
    fn arbitrary_frames_give_a_status(bits in prop::collection::vec(any::<u32>(), 264), extra in 0usize..3, short in any::<bool>()) {
        let preset = small_mcao();
        let cfg = preset.config();
        let mut storage = Storage::new(&cfg).expect("layout");
        let mut r = storage.build(cfg).expect("plan");
        let mut frame: Vec<f32> = bits.iter().map(|b| f32::from_bits(*b)).collect();
        prop_assert_eq!(frame.len(), cfg.slope_len());
        for _ in 0..2 {
            let status = r.step(&Serial, &frame).expect("right length");
            if status.frame == Frame::Good {
                prop_assert!(r.state().as_slice().iter().all(|v| v.is_finite()));
            }
        }
        // Wrong lengths are errors.
        frame.extend(std::iter::repeat_n(0.0, extra + 1));
        if short {
            frame.truncate(cfg.slope_len() - 1);
        }
        prop_assert!(r.step(&Serial, &frame).is_err());
        prop_assert!(r.state().as_slice().iter().all(|v| v.is_finite()));
    }
}
