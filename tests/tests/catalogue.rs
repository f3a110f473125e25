//! The entries of the bad-input catalogue (docs/reliability.md) that other test files do
//! not already show: a whole sensor missing, finite slopes so large that the step overflows
//! (direct fitting and the least-squares fit), and an exactly zero residual.

use fewha_core::{BadFrame, Frame, Serial};
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_fit, small_mcao, Rng};

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn frames(n: usize, count: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = Rng(seed);
    (0..count).map(|_| rng.vector(n).iter().map(|v| 20.0 * v).collect()).collect()
}

#[test]
fn a_whole_sensor_missing_rejects_the_frame_and_names_its_first_active_slope() {
    let preset = small_mcao();
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let mut r = storage.build(cfg).expect("plan");
    for f in frames(cfg.slope_len(), 3, 1) {
        r.step(&Serial, &f).expect("step");
    }
    let before = bits(r.state().as_slice());
    let mut frame = frames(cfg.slope_len(), 1, 2).remove(0);
    let (offset, len) = (cfg.slope_offset(1), cfg.wfs[1].slope_len());
    frame[offset..offset + len].fill(f32::NAN);
    let first_active =
        r.plan().operators().active(1).iter().position(|a| *a != 0).expect("an active subaperture") as u32;
    let status = r.step(&Serial, &frame).expect("step");
    assert_eq!(status.frame, Frame::Bad(BadFrame::NonFiniteSlope { wfs: 1, index: first_active }));
    assert_eq!(bits(r.state().as_slice()), before, "the state is untouched");
}

#[test]
fn overflowing_slopes_are_a_bad_frame_that_holds_the_mirrors_and_resets_the_warm_start() {
    for preset in [small_mcao(), small_fit(4)] {
        let cfg = preset.config();
        let mut storage = Storage::new(&cfg).expect("layout");
        let mut r = storage.build(cfg).expect("plan");
        for f in frames(cfg.slope_len(), 4, 3) {
            r.step(&Serial, &f).expect("step");
        }
        let commands = bits(r.state().commands());
        let previous = bits(r.state().previous_commands());
        let huge = vec![1e36f32; cfg.slope_len()];
        let status = r.step(&Serial, &huge).expect("step");
        assert!(
            matches!(status.frame, Frame::Bad(BadFrame::Breakdown(_)) | Frame::Bad(BadFrame::NonFiniteCommand { .. })),
            "{status:?}"
        );
        assert!(status.residual_norm.is_nan());
        assert_eq!(bits(r.state().commands()), commands, "the mirrors hold");
        assert_eq!(bits(r.state().previous_commands()), previous);
        assert!(r.state().coefficients().iter().all(|c| *c == 0.0), "c reset");
        assert!(r.state().residual().iter().all(|c| *c == 0.0), "r reset");
        assert!(r.state().rhs().iter().all(|c| *c == 0.0), "b_old reset");
        // Good frames afterwards are good again, and everything stays finite.
        for f in frames(cfg.slope_len(), 3, 4) {
            let s = r.step(&Serial, &f).expect("step");
            assert_eq!(s.frame, Frame::Good);
        }
        assert!(r.state().as_slice().iter().all(|v| v.is_finite()));
    }
}

#[test]
fn a_zero_residual_stops_the_pcg_early_without_error() {
    let preset = small_mcao();
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let mut r = storage.build(cfg).expect("plan");
    let status = r.step(&Serial, &vec![0.0; cfg.slope_len()]).expect("step");
    assert_eq!(status.frame, Frame::Good);
    assert_eq!(status.iterations, 0, "rho = 0 at the first iteration");
    assert_eq!(status.residual_norm, 0.0);
    assert!(r.state().commands().iter().all(|a| *a == 0.0));
}

#[test]
fn the_true_residual_check_is_small_and_changes_nothing() {
    let preset = small_mcao();
    let cfg = preset.config();
    let (mut s1, mut s2) = (Storage::new(&cfg).expect("layout"), Storage::new(&cfg).expect("layout"));
    let (mut a, mut b) = (s1.build(cfg).expect("plan"), s2.build(cfg).expect("plan"));
    let mut worst = 0.0f32;
    for (k, f) in frames(cfg.slope_len(), 40, 12).iter().enumerate() {
        a.step(&Serial, f).expect("step");
        b.step(&Serial, f).expect("step");
        if k % 3 == 0 {
            worst = worst.max(a.residual_drift(&Serial).expect("drift"));
        }
        assert_eq!(bits(a.state().as_slice()), bits(b.state().as_slice()), "step {k}: monitoring changed the loop");
    }
    println!("largest drift of the carried residual over 40 steps: {worst:.2e}");
    assert!(worst > 0.0 && worst < 1e-4, "{worst}");
}

#[test]
fn run_time_gain_and_iterations_are_checked_and_act_like_the_configuration() {
    use fewha_core::{Error, Field, StepOptions};
    let preset = small_mcao();
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let mut r = storage.build(cfg).expect("plan");
    let f = frames(cfg.slope_len(), 1, 13).remove(0);
    let before = bits(r.state().as_slice());
    for (options, field) in [
        (StepOptions { iterations: Some(0), gain: None, ..StepOptions::default() }, Field::of("step", "iterations")),
        (
            StepOptions { iterations: Some(10_001), gain: None, ..StepOptions::default() },
            Field::of("step", "iterations"),
        ),
        (StepOptions { iterations: None, gain: Some(0.0), ..StepOptions::default() }, Field::of("step", "gain")),
        (StepOptions { iterations: None, gain: Some(1.5), ..StepOptions::default() }, Field::of("step", "gain")),
        (StepOptions { iterations: None, gain: Some(f32::NAN), ..StepOptions::default() }, Field::of("step", "gain")),
        (StepOptions { tolerance: Some(0.0), ..StepOptions::default() }, Field::of("step", "tolerance")),
        (StepOptions { tolerance: Some(1.0), ..StepOptions::default() }, Field::of("step", "tolerance")),
        (StepOptions { tolerance: Some(f32::NAN), ..StepOptions::default() }, Field::of("step", "tolerance")),
    ] {
        match r.step_with(&Serial, &f, &options) {
            Err(Error::InvalidParameter { field: got, .. }) => assert_eq!(got, field),
            other => panic!("{options:?}: expected an error naming {field}, got {other:?}"),
        }
        assert_eq!(bits(r.state().as_slice()), before, "a rejected option touches nothing");
    }
    // An override gives the bits of a plan configured with the same values.
    let mut other = small_mcao();
    other.solver.iterations = 7;
    other.control.gain = 0.25;
    let mut storage2 = Storage::new(&other.config()).expect("layout");
    let mut r2 = storage2.build(other.config()).expect("plan");
    let options = StepOptions { iterations: Some(7), gain: Some(0.25), ..StepOptions::default() };
    for f in frames(cfg.slope_len(), 5, 14) {
        let s1 = r.step_with(&Serial, &f, &options).expect("step");
        let s2 = r2.step(&Serial, &f).expect("step");
        assert_eq!((s1.frame, s1.iterations), (s2.frame, s2.iterations));
        assert_eq!(bits(r.state().as_slice()), bits(r2.state().as_slice()));
    }
}
