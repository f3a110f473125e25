//! The supported entry points a host uses besides the step, each against what the plan or
//! the step computes itself: the layer phases `phi = W^T c` ([`Config::layer_phases`]), the
//! right-hand side b of a slope vector ([`Reconstructor::right_hand_side`]), the
//! active-subaperture masks without a plan ([`fewha_core::Wfs::active_subapertures`]) and the
//! prior weight alpha ([`Config::alpha`], [`Config::physical_alpha`]).

use fewha_core::internals::wavelet;
use fewha_core::reference::{SlopeSequence, CONFIG, SEED};
use fewha_core::{Buffers, Config, Error, Layout, Reconstructor, Regularization, Serial, Solver};

/// A reconstructor of `cfg` on heap buffers.
fn reconstructor(cfg: Config<'static>) -> Reconstructor<'static> {
    let layout = Layout::new(&cfg).expect("a layout");
    let buffers = Buffers {
        plan_f32: vec![0.0; layout.plan_f32_len()].leak(),
        plan_u32: vec![0; layout.plan_u32_len()].leak(),
        plan_u8: vec![0; layout.plan_u8_len()].leak(),
        state: vec![0.0; layout.state_len()].leak(),
        scratch: vec![0.0; layout.scratch_len()].leak(),
    };
    Reconstructor::new(cfg, buffers).expect("a valid configuration")
}

/// A reconstructor that has run three steps of the reference sequence (non-zero c and
/// commands), and the slopes of a fourth.
fn stepped() -> (Reconstructor<'static>, Vec<f32>) {
    let mut r = reconstructor(CONFIG);
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; CONFIG.slope_len()];
    for _ in 0..3 {
        sequence.fill(&mut slopes);
        assert!(!r.step(&Serial, &slopes).expect("a step").is_bad());
    }
    sequence.fill(&mut slopes);
    (r, slopes)
}

#[test]
fn layer_phases_are_the_inverse_transform_of_each_layer() {
    let (r, _) = stepped();
    let c = r.state().coefficients().to_vec();
    assert!(c.iter().any(|v| *v != 0.0));
    let mut phases = c.clone();
    let mut scratch = vec![f32::NAN; CONFIG.layer_phases_scratch_len()];
    CONFIG.layer_phases(&mut phases, &mut scratch).expect("phases");
    for (l, layer) in CONFIG.layers.iter().enumerate() {
        let (n, o) = (layer.size as usize, CONFIG.coefficient_offset(l));
        let mut grid = c[o..o + n * n].to_vec();
        let mut own = vec![0.0; wavelet::scratch_len(n)];
        wavelet::inverse_2d(CONFIG.basis.wavelet, CONFIG.levels_of(l), n, &mut grid, &mut own);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&phases[o..o + n * n]), bits(&grid), "layer {l}");
        // W is orthonormal: the grid keeps the coefficients' energy, but not their values.
        let energy = |v: &[f32]| v.iter().map(|x| (*x as f64).powi(2)).sum::<f64>();
        let (e_c, e_phi) = (energy(&c[o..o + n * n]), energy(&phases[o..o + n * n]));
        assert!((e_phi - e_c).abs() <= 1e-4 * e_c, "layer {l}: {e_phi} vs {e_c}");
        assert_ne!(bits(&phases[o..o + n * n]), bits(&c[o..o + n * n]), "layer {l} was transformed");
    }
}

#[test]
fn layer_phases_refuse_wrong_buffers_and_invalid_configurations() {
    let len = CONFIG.coefficient_len();
    let need = CONFIG.layer_phases_scratch_len();
    assert_eq!(need, wavelet::scratch_len(16));
    let mut scratch = vec![0.0; need];
    let mut long = vec![0.0; len + 1];
    assert_eq!(
        CONFIG.layer_phases(&mut long, &mut scratch),
        Err(Error::BufferLength { buffer: "phases", expected: len, found: len + 1 })
    );
    let mut phases = vec![0.0; len];
    assert_eq!(
        CONFIG.layer_phases(&mut phases, &mut scratch[..need - 1]),
        Err(Error::BufferLength { buffer: "scratch", expected: need, found: need - 1 })
    );
    let invalid = Config { solver: Solver::new(0), ..CONFIG };
    assert!(matches!(invalid.layer_phases(&mut phases, &mut scratch), Err(Error::InvalidParameter { .. })));
}

#[test]
fn the_right_hand_side_is_the_one_the_next_step_forms() {
    let (mut r, slopes) = stepped();
    let mut b = vec![f32::NAN; CONFIG.coefficient_len()];
    r.right_hand_side(&Serial, &slopes, &mut b).expect("b");
    let before = r.state().as_slice().to_vec();
    // Only read: the state is as it was; the closed loop's b uses its previous commands.
    assert_eq!(r.state().as_slice(), &before[..]);
    assert!(b.iter().all(|v| v.is_finite()) && b.iter().any(|v| *v != 0.0));
    r.step(&Serial, &slopes).expect("a step");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&b), bits(r.state().rhs()));
    let mut short = vec![0.0; CONFIG.coefficient_len() - 1];
    assert!(matches!(r.right_hand_side(&Serial, &slopes, &mut short), Err(Error::BufferLength { buffer: "rhs", .. })));
    assert!(matches!(
        r.right_hand_side(&Serial, &slopes[1..], &mut b),
        Err(Error::BufferLength { buffer: "slopes", .. })
    ));
}

#[test]
fn active_subapertures_are_the_plans_masks() {
    let r = reconstructor(CONFIG);
    for (g, wfs) in CONFIG.wfs.iter().enumerate() {
        let ns = wfs.subapertures as usize * wfs.subapertures as usize;
        let mut active = vec![7u8; ns];
        let mut scratch = vec![7u8; wfs.illumination_scratch_len()];
        let count = wfs.active_subapertures(&CONFIG.telescope, &mut active, &mut scratch).expect("masks");
        assert_eq!(count, r.plan().active_count(g), "WFS {g}");
        assert_eq!(&active[..], r.plan().operators().active(g), "WFS {g}");
        assert_eq!(active.iter().filter(|a| **a == 1).count(), count as usize);
    }
    // The 8 x 8 sensor behind the obstructed pupil: the corners and the centre are dark.
    let wfs = &CONFIG.wfs[0];
    let mut active = vec![0u8; 64];
    let mut scratch = vec![0u8; wfs.illumination_scratch_len() + 5];
    let count = wfs.active_subapertures(&CONFIG.telescope, &mut active, &mut scratch).expect("masks");
    assert!(count > 0 && count < 64 && active[0] == 0, "{count}");
    assert_eq!(
        wfs.active_subapertures(&CONFIG.telescope, &mut active[..63], &mut scratch),
        Err(Error::BufferLength { buffer: "active", expected: 64, found: 63 })
    );
    let short = wfs.illumination_scratch_len() - 1;
    assert_eq!(
        wfs.active_subapertures(&CONFIG.telescope, &mut active, &mut scratch[..short]),
        Err(Error::BufferLength { buffer: "scratch", expected: short + 1, found: short })
    );
}

#[test]
fn alpha_is_the_plans_and_follows_the_regularization() {
    let r = reconstructor(CONFIG);
    assert_eq!(r.plan().alpha(), CONFIG.alpha() as f32);
    let physical = CONFIG.physical_alpha();
    assert!(physical.is_finite() && physical > 0.0);
    let scaled = Config {
        solver: Solver { regularization: Regularization::Physical { scale: 3.0 }, ..CONFIG.solver },
        ..CONFIG
    };
    assert_eq!(scaled.alpha(), 3.0 * physical);
    let fixed = Config { solver: Solver { regularization: Regularization::Fixed(0.25), ..CONFIG.solver }, ..CONFIG };
    assert_eq!(fixed.alpha(), 0.25);
    assert_eq!(fixed.physical_alpha(), physical);
    // The coefficient variances scale with r0^(-5/3): twice r0, 2^(5/3) times alpha.
    let calmer = Config { solver: Solver { r0: 2.0 * CONFIG.solver.r0, ..CONFIG.solver }, ..CONFIG };
    let ratio = calmer.physical_alpha() / physical;
    assert!((ratio - 2f64.powf(5.0 / 3.0)).abs() < 1e-9, "{ratio}");
}
