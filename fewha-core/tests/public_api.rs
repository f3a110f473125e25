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

/// The pupil's masks of every sensor of `cfg`, concatenated (what `subaperture_masks` takes).
fn measured_masks(cfg: &Config) -> Vec<u8> {
    let mut all = Vec::new();
    for w in cfg.wfs {
        let n = w.subapertures as usize;
        let (mut active, mut cells) = (vec![0u8; n * n], vec![0u8; w.illumination_scratch_len()]);
        w.active_subapertures(&cfg.telescope, &mut active, &mut cells).expect("buffers of the right lengths");
        all.extend(active);
    }
    all
}

/// `steps` steps of the reference sequence on `cfg`, with the slopes `poison` marks set to
/// NaN: the commands' bits after each step.
fn run_bits(cfg: Config<'static>, steps: usize, poison: &[usize]) -> Vec<Vec<u32>> {
    let mut r = reconstructor(cfg);
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; cfg.slope_len()];
    (0..steps)
        .map(|_| {
            sequence.fill(&mut slopes);
            for &i in poison {
                slopes[i] = f32::NAN;
            }
            assert!(!r.step(&Serial, &slopes).expect("a step").is_bad());
            r.commands().iter().map(|v| v.to_bits()).collect()
        })
        .collect()
}

#[test]
fn given_masks_equal_to_the_pupils_give_the_same_bits() {
    let masks: &'static [u8] = measured_masks(&CONFIG).leak();
    let given = Config { subaperture_masks: Some(masks), ..CONFIG };
    assert_eq!(run_bits(given, 4, &[]), run_bits(CONFIG, 4, &[]));
    let r = reconstructor(given);
    for g in 0..CONFIG.wfs.len() {
        assert_eq!(r.plan().operators().active(g), CONFIG.subaperture_mask_of(masks, g), "wfs {g}");
    }
}

#[test]
fn a_subaperture_the_given_mask_leaves_out_is_never_read() {
    let mut masks = measured_masks(&CONFIG);
    // The first active subaperture of sensor 0: its x and y slopes.
    let s = masks.iter().position(|&v| v == 1).expect("an active subaperture");
    masks[s] = 0;
    let n = CONFIG.wfs[0].subapertures as usize;
    let given = Config { subaperture_masks: Some(masks.leak()), ..CONFIG };
    let poisoned = run_bits(given, 3, &[s, s + n * n]);
    assert_eq!(poisoned, run_bits(given, 3, &[]), "NaN slopes of the dropped subaperture changed the commands");
    assert_ne!(poisoned, run_bits(CONFIG, 3, &[]), "dropping a subaperture changed nothing");
}

#[test]
fn a_given_subaperture_the_pupil_leaves_dark_is_modelled_fully_lit() {
    let mut masks = measured_masks(&CONFIG);
    // A corner of sensor 0: outside the annulus.
    assert_eq!(masks[0], 0);
    masks[0] = 1;
    let given = Config { subaperture_masks: Some(masks.leak()), ..CONFIG };
    let r = reconstructor(given);
    assert_eq!(r.plan().operators().active(0)[0], 1);
    assert!(run_bits(given, 2, &[]).iter().flatten().all(|b| f32::from_bits(*b).is_finite()));
}

#[test]
fn given_masks_are_validated() {
    let good = measured_masks(&CONFIG);
    let invalid = |masks: Vec<u8>| {
        let cfg = Config { subaperture_masks: Some(masks.leak()), ..CONFIG };
        match cfg.validate() {
            Err(Error::InvalidParameter { field, .. }) => format!("{field}"),
            other => panic!("accepted: {other:?}"),
        }
    };
    assert_eq!(invalid(good[1..].to_vec()), "config.subaperture_masks");
    let mut two = good.clone();
    two[0] = 2;
    assert_eq!(invalid(two), "config.subaperture_masks");
    let mut dark = good.clone();
    let n0 = CONFIG.wfs[0].subapertures as usize;
    dark[..n0 * n0].fill(0);
    assert_eq!(invalid(dark), "wfs[0].subaperture_mask");
    assert_eq!(Config { subaperture_masks: Some(good.leak()), ..CONFIG }.validate(), Ok(()));
}

/// The reference configuration with round spots (no elongation model), leaked for `'static`.
fn round_spots() -> Config<'static> {
    let wfs: Vec<_> = CONFIG.wfs.iter().map(|w| fewha_core::Wfs { elongation: None, ..*w }).collect();
    Config { wfs: wfs.leak(), ..CONFIG }
}

/// `noise_sigma^2 I` on every subaperture, scaled by `scale(g)` per sensor.
fn round_covariances(cfg: &Config, scale: impl Fn(usize) -> f32) -> Vec<f32> {
    let mut all = Vec::new();
    for (g, w) in cfg.wfs.iter().enumerate() {
        let v = scale(g) * w.noise_sigma * w.noise_sigma;
        let n = w.subapertures as usize * w.subapertures as usize;
        all.extend((0..n).flat_map(|_| [v, 0.0, v]));
    }
    all
}

#[test]
fn given_covariances_weigh_per_subaperture() {
    let cfg = round_spots();
    // sigma^2 I given: the same weights as the round model, to rounding (another path).
    let same = Config { noise_covariances: Some(round_covariances(&cfg, |_| 1.0).leak()), ..cfg };
    let round = run_bits(cfg, 4, &[]);
    let given = run_bits(same, 4, &[]);
    let worst = round
        .iter()
        .flatten()
        .zip(given.iter().flatten())
        .map(|(a, b)| (f32::from_bits(*a) - f32::from_bits(*b)).abs())
        .fold(0.0, f32::max);
    let size = round.iter().flatten().map(|a| f32::from_bits(*a).abs()).fold(0.0, f32::max);
    assert!(worst <= 1e-4 * size, "sigma^2 I given moved the commands by {worst} of {size}");
    // Four times the variance on sensor 0 is noise_sigma doubled there.
    let quieter =
        Config { noise_covariances: Some(round_covariances(&cfg, |g| if g == 0 { 4.0 } else { 1.0 }).leak()), ..cfg };
    let mut doubled: Vec<_> = cfg.wfs.to_vec();
    doubled[0].noise_sigma *= 2.0;
    let doubled = run_bits(Config { wfs: doubled.leak(), ..cfg }, 4, &[]);
    let quieter = run_bits(quieter, 4, &[]);
    let worst = doubled
        .iter()
        .flatten()
        .zip(quieter.iter().flatten())
        .map(|(a, b)| (f32::from_bits(*a) - f32::from_bits(*b)).abs())
        .fold(0.0, f32::max);
    assert!(worst <= 1e-4 * size, "4 sigma^2 given differs from 2 sigma by {worst}");
    assert_ne!(quieter, round);
}

#[test]
fn given_covariances_are_validated() {
    let cfg = round_spots();
    let field = |c: Config| match c.validate() {
        Err(Error::InvalidParameter { field, .. }) => format!("{field}"),
        other => panic!("accepted: {other:?}"),
    };
    let good = round_covariances(&cfg, |_| 1.0);
    assert_eq!(Config { noise_covariances: Some(good.clone().leak()), ..cfg }.validate(), Ok(()));
    assert_eq!(field(Config { noise_covariances: Some(good[3..].to_vec().leak()), ..cfg }), "config.noise_covariances");
    for bad in [[1.0, 2.0, 1.0], [-1.0, 0.0, 1.0], [f32::NAN, 0.0, 1.0], [1.0, 0.0, 0.0]] {
        let mut c = good.clone();
        c[..3].copy_from_slice(&bad);
        assert_eq!(field(Config { noise_covariances: Some(c.leak()), ..cfg }), "wfs[0].noise_covariance", "{bad:?}");
    }
    // A subaperture the given mask leaves out is not read.
    let mut masks = measured_masks(&cfg);
    let s = masks.iter().position(|&v| v == 1).expect("an active subaperture");
    masks[s] = 0;
    let mut c = good.clone();
    c[3 * s] = f32::NAN;
    let masked = Config { subaperture_masks: Some(masks.leak()), noise_covariances: Some(c.leak()), ..cfg };
    assert_eq!(masked.validate(), Ok(()));
    // Not together with an elongation model.
    let elongated = CONFIG.wfs.iter().position(|w| w.elongation.is_some()).expect("an elongated sensor");
    let both = Config { noise_covariances: Some(good.leak()), ..CONFIG };
    assert_eq!(field(both), format!("wfs[{elongated}].noise_covariance"));
}

/// The forward model is the one the closed-loop step uses: the right-hand side of the
/// measured slopes through a^(-1) is, bit for bit, the open-loop right-hand side of the
/// measured slopes plus `mirror_slopes(a^(-1))`.
#[test]
fn mirror_slopes_are_the_closed_loops_pseudo_open_loop_term() {
    let (mut closed, slopes) = stepped();
    let previous = closed.state().previous_commands().to_vec();
    assert!(previous.iter().any(|v| *v != 0.0));
    let mut b_closed = vec![0.0; CONFIG.coefficient_len()];
    closed.right_hand_side(&Serial, &slopes, &mut b_closed).expect("b");

    let plan = closed.plan();
    let mut mirror = vec![f32::NAN; CONFIG.slope_len()];
    let mut scratch = vec![f32::NAN; plan.mirror_slopes_scratch_len()];
    plan.mirror_slopes(&previous, &mut mirror, &mut scratch).expect("mirror slopes");
    let pseudo_open: Vec<f32> = slopes.iter().zip(&mirror).map(|(s, m)| s + m).collect();
    let mut open = reconstructor(Config { control: fewha_core::Control::open(0.5), ..CONFIG });
    let mut b_open = vec![0.0; CONFIG.coefficient_len()];
    open.right_hand_side(&Serial, &pseudo_open, &mut b_open).expect("b");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&b_closed), bits(&b_open));

    // Inactive subapertures give 0; a flat (piston) command gives no slope.
    for g in 0..CONFIG.wfs.len() {
        let (o, n) = (CONFIG.slope_offset(g), CONFIG.wfs[g].subapertures as usize);
        let active = plan.operators().active(g);
        for (s, a) in mirror[o..o + 2 * n * n].iter().zip(active.iter().chain(active)) {
            assert!(*a != 0 || *s == 0.0, "wfs {g}: an inactive subaperture's slope {s}");
        }
    }
    // (The ground mirror's: the other's grid ends inside the off-axis footprints, where the
    // bilinear model is 0.)
    let mut flat = vec![0.0f32; CONFIG.command_len()];
    flat[..CONFIG.dms[0].len()].fill(100.0);
    plan.mirror_slopes(&flat, &mut mirror, &mut scratch).expect("mirror slopes");
    assert!(
        mirror.iter().all(|s| s.abs() < 1e-3),
        "a piston gave slopes up to {:?}",
        mirror.iter().fold(0.0f32, |m, s| m.max(s.abs()))
    );
    // Wrong lengths are refused.
    assert!(matches!(
        plan.mirror_slopes(&flat[1..], &mut mirror, &mut scratch),
        Err(Error::BufferLength { buffer: "commands", .. })
    ));
    assert!(matches!(
        plan.mirror_slopes(&flat, &mut mirror[1..], &mut scratch),
        Err(Error::BufferLength { buffer: "slopes", .. })
    ));
}
