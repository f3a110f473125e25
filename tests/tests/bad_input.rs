//! Bad input in the real-time step (docs/design.md §4, errors; docs/design.md §2, inactive subapertures):
//!
//! - a non-finite slope on an active subaperture rejects the frame, names the sensor and the
//!   index, leaves the whole state bit-identical, and the loop continues exactly as if the
//!   frame had never arrived;
//! - anything (NaN, infinity, huge values) on an inactive subaperture is never read: the step
//!   is bit-identical to the same step with 0 in that slot;
//! - the scratch contents on entry do not matter (a NaN-filled scratch gives the same bits).

use fewha_core::config::Control;
use fewha_core::{BadFrame, Config, Frame, Layout, Plan, PlanStorage, Serial, State, StepStatus};
use fewha_host::presets::Preset;
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_ltao, small_mcao, small_moao, Rng};

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Every mode, in closed and in open loop.
fn presets() -> Vec<(&'static str, Preset)> {
    let mut all = vec![("mcao closed", small_mcao()), ("ltao closed", small_ltao()), ("moao closed", small_moao())];
    for (name, mut p) in [("mcao open", small_mcao()), ("ltao open", small_ltao()), ("moao open", small_moao())] {
        p.control = Control::open(0.5);
        all.push((name, p));
    }
    all
}

/// Active and inactive subaperture indices (into n_s^2) of every WFS.
fn masks(plan: &Plan) -> Vec<(Vec<usize>, Vec<usize>)> {
    (0..plan.config().wfs.len())
        .map(|g| {
            let a = plan.operators().active(g);
            let active = (0..a.len()).filter(|&i| a[i] != 0).collect();
            let inactive = (0..a.len()).filter(|&i| a[i] == 0).collect();
            (active, inactive)
        })
        .collect()
}

/// Good slope frames for `cfg`, deterministic.
fn frames(cfg: &Config, seed: u64, count: usize) -> Vec<Vec<f32>> {
    let mut rng = Rng(seed);
    (0..count).map(|_| rng.vector(cfg.slope_len()).iter().map(|v| 20.0 * v).collect()).collect()
}

#[track_caller]
fn assert_good(status: StepStatus, what: &str) {
    assert_eq!(status.frame, Frame::Good, "{what}: {status:?}");
    assert!(status.residual_norm.is_finite(), "{what}: {status:?}");
}

/// The slot of subaperture `sub` of WFS g in the full slope vector, x (half 0) or y (half 1).
fn slot(cfg: &Config, g: usize, half: usize, sub: usize) -> (usize, u32) {
    let ns = cfg.wfs[g].subapertures as usize;
    let index = half * ns * ns + sub;
    (cfg.slope_offset(g) + index, index as u32)
}

// ---------------------------------------------------------------- (a) active, rejected

/// One poisoned frame: values put into (wfs, half, which active subaperture), and the sensor
/// and index the step must report (the first in configuration order).
struct Poison {
    name: &'static str,
    put: Vec<(usize, usize, usize, f32)>,
    report: (usize, usize, usize),
}

fn poisons() -> Vec<Poison> {
    vec![
        Poison { name: "NaN, WFS 1 x", put: vec![(1, 0, 3, f32::NAN)], report: (1, 0, 3) },
        Poison { name: "+inf, WFS 0 y", put: vec![(0, 1, 5, f32::INFINITY)], report: (0, 1, 5) },
        Poison { name: "-inf, NGS", put: vec![(2, 1, 0, f32::NEG_INFINITY)], report: (2, 1, 0) },
        Poison {
            name: "NaN in WFS 2 and +inf in WFS 1: the first is reported",
            put: vec![(2, 0, 1, f32::NAN), (1, 1, 7, f32::INFINITY), (1, 1, 9, f32::NAN)],
            report: (1, 1, 7),
        },
        Poison {
            name: "x before y within a sensor",
            put: vec![(0, 1, 0, f32::NAN), (0, 0, 20, f32::NAN)],
            report: (0, 0, 20),
        },
        Poison { name: "negative NaN payload", put: vec![(1, 0, 0, f32::from_bits(0xFFC0_0001))], report: (1, 0, 0) },
    ]
}

#[test]
fn non_finite_active_slope_rejects_the_frame_and_holds_the_state() {
    for (name, preset) in presets() {
        let cfg = preset.config();
        let good = frames(&cfg, 11, 10);

        // The reference run never sees a bad frame.
        let mut storage_ref = Storage::new(&cfg).expect("layout");
        let mut reference = storage_ref.build(cfg).unwrap();
        let (plan_ref, state_ref, scratch_ref) = reference.parts();
        let mut expected = Vec::new();
        for s in &good {
            assert_good(plan_ref.step(&Serial, state_ref, scratch_ref, s).unwrap(), name);
            expected.push(bits(state_ref.as_slice()));
        }

        let mut storage = Storage::new(&cfg).expect("layout");
        let mut r = storage.build(cfg).unwrap();
        let (plan, state, scratch) = r.parts();
        let masks = masks(plan);
        for (k, s) in good[..5].iter().enumerate() {
            assert_good(plan.step(&Serial, state, scratch, s).unwrap(), name);
            assert_eq!(bits(state.as_slice()), expected[k], "{name}: step {k}");
        }
        assert!(state.commands().iter().any(|&a| a != 0.0), "{name}: the mirrors moved");
        assert!(state.previous_commands().iter().any(|&a| a != 0.0));

        for poison in poisons() {
            let mut slopes = good[5].clone();
            for &(g, half, which, value) in &poison.put {
                let (at, _) = slot(&cfg, g, half, masks[g].0[which]);
                slopes[at] = value;
            }
            let (g, half, which) = poison.report;
            let (_, index) = slot(&cfg, g, half, masks[g].0[which]);
            let before = bits(state.as_slice());
            let status = plan.step(&Serial, state, scratch, &slopes).unwrap();
            let what = format!("{name}: {}", poison.name);
            assert_eq!(status.frame, Frame::Bad(BadFrame::NonFiniteSlope { wfs: g as u32, index }), "{what}");
            assert!(status.is_bad());
            assert_eq!(status.iterations, 0, "{what}: no PCG iteration may run");
            assert!(status.residual_norm.is_nan(), "{what}");
            assert_eq!(plan.check_slopes(&slopes), Some(BadFrame::NonFiniteSlope { wfs: g as u32, index }));
            assert_eq!(bits(state.as_slice()), before, "{what}: the state changed");
        }

        // Good frames continue exactly as if the bad ones had never arrived.
        for (k, s) in good.iter().enumerate().skip(5) {
            assert_good(plan.step(&Serial, state, scratch, s).unwrap(), name);
            assert_eq!(bits(state.as_slice()), expected[k], "{name}: step {k} after the bad frames");
        }
    }
}

#[test]
fn every_active_slot_is_checked() {
    // Each active slot (x and y) of each sensor, poisoned alone, is found and named.
    let preset = small_mcao();
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let r = storage.build(cfg).unwrap();
    let plan = r.plan();
    let masks = masks(plan);
    let good = frames(&cfg, 12, 1).remove(0);
    assert_eq!(plan.check_slopes(&good), None);
    for (g, (active, _)) in masks.iter().enumerate() {
        assert_eq!(active.len(), plan.active_count(g) as usize);
        for half in 0..2 {
            for &sub in active {
                let (at, index) = slot(&cfg, g, half, sub);
                let mut s = good.clone();
                s[at] = f32::NAN;
                assert_eq!(
                    plan.check_slopes(&s),
                    Some(BadFrame::NonFiniteSlope { wfs: g as u32, index }),
                    "WFS {g} half {half} subaperture {sub}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------- (b) inactive, ignored

#[test]
fn anything_on_an_inactive_subaperture_is_ignored() {
    let values = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, -1e30, 1e20, f32::from_bits(0x7FA0_0000)];
    for (name, preset) in presets() {
        let cfg = preset.config();
        let good = frames(&cfg, 21, 64);
        let mut frames_used = 0;

        let mut storage_a = Storage::new(&cfg).expect("layout");
        let mut storage_b = Storage::new(&cfg).expect("layout");
        let mut ra = storage_a.build(cfg).unwrap();
        let mut rb = storage_b.build(cfg).unwrap();
        let (plan_a, state_a, scratch_a) = ra.parts();
        let (plan_b, state_b, scratch_b) = rb.parts();
        let masks = masks(plan_a);
        assert!(
            masks.iter().any(|(_, inactive)| !inactive.is_empty()),
            "{name}: the preset has no inactive subaperture to test"
        );

        let mut step = |poisoned: &[f32], clean: &[f32], what: &str| {
            assert_good(plan_a.step(&Serial, state_a, scratch_a, poisoned).unwrap(), what);
            assert_good(plan_b.step(&Serial, state_b, scratch_b, clean).unwrap(), what);
            assert_eq!(bits(state_a.as_slice()), bits(state_b.as_slice()), "{what}");
        };

        // Warm up so that the closed loop has non-zero commands to propagate.
        for s in &good[..3] {
            step(s, s, name);
        }
        frames_used += 3;

        for (g, (_, inactive)) in masks.iter().enumerate() {
            for half in 0..2 {
                for (v, &value) in values.iter().enumerate() {
                    if inactive.is_empty() {
                        continue;
                    }
                    let sub = inactive[(v * 7 + half * 3) % inactive.len()];
                    let (at, _) = slot(&cfg, g, half, sub);
                    let mut poisoned = good[frames_used % good.len()].clone();
                    frames_used += 1;
                    let mut clean = poisoned.clone();
                    poisoned[at] = value;
                    clean[at] = 0.0;
                    step(&poisoned, &clean, &format!("{name}: WFS {g} half {half} subaperture {sub} = {value}"));
                }
            }
        }

        // Every inactive slot of every sensor at once, x and y.
        for value in [f32::NAN, f32::INFINITY, f32::MAX] {
            let mut poisoned = good[frames_used % good.len()].clone();
            frames_used += 1;
            let mut clean = poisoned.clone();
            for (g, (_, inactive)) in masks.iter().enumerate() {
                for half in 0..2 {
                    for &sub in inactive {
                        let (at, _) = slot(&cfg, g, half, sub);
                        poisoned[at] = value;
                        clean[at] = 0.0;
                    }
                }
            }
            step(&poisoned, &clean, &format!("{name}: every inactive slot = {value}"));
        }
        assert!(state_a.commands().iter().any(|&a| a != 0.0), "{name}");
    }
}

// ---------------------------------------------------------------- (c) dirty scratch

#[test]
fn scratch_contents_on_entry_do_not_matter() {
    for (name, preset) in presets() {
        let cfg = preset.config();
        let good = frames(&cfg, 31, 6);
        let mut storage_a = Storage::new(&cfg).expect("layout");
        let mut storage_b = Storage::new(&cfg).expect("layout");
        let mut ra = storage_a.build(cfg).unwrap();
        let mut rb = storage_b.build(cfg).unwrap();
        let (plan_a, state_a, scratch_a) = ra.parts();
        let (plan_b, state_b, scratch_b) = rb.parts();
        let mut garbage = Rng(99);
        for (k, s) in good.iter().enumerate() {
            // Alternate NaN with random bit patterns (NaNs, infinities, subnormals, huge).
            if k % 2 == 0 {
                scratch_a.fill(f32::NAN);
            } else {
                scratch_a.iter_mut().for_each(|v| *v = f32::from_bits(garbage.next_u64() as u32));
            }
            scratch_b.fill(0.0);
            let what = format!("{name}: step {k}");
            assert_good(plan_a.step(&Serial, state_a, scratch_a, s).unwrap(), &what);
            assert_good(plan_b.step(&Serial, state_b, scratch_b, s).unwrap(), &what);
            assert_eq!(bits(state_a.as_slice()), bits(state_b.as_slice()), "{what}");
        }
    }
}

/// The plan arenas (f32, u32, u8) built by `Plan::new` from arenas and scratch pre-filled
/// by `fill` (0 for a clean build).
fn plan_bits(cfg: Config, dirty: bool) -> (Vec<u32>, Vec<u32>, Vec<u8>, u32) {
    let l = Layout::new(&cfg).expect("layout");
    let (f, u, b, w) = if dirty { (f32::NAN, u32::MAX, 0xA5u8, f32::from_bits(0xFFC0_1234)) } else { (0.0, 0, 0, 0.0) };
    let mut f32s = vec![f; l.plan_f32_len()];
    let mut u32s = vec![u; l.plan_u32_len()];
    let mut u8s = vec![b; l.plan_u8_len()];
    let mut scratch = vec![w; l.scratch_len()];
    let alpha = {
        let plan =
            Plan::new(cfg, PlanStorage { f32s: &mut f32s, u32s: &mut u32s, u8s: &mut u8s }, &mut scratch).unwrap();
        plan.alpha().to_bits()
    };
    (bits(&f32s), u32s, u8s, alpha)
}

#[test]
fn plan_build_does_not_depend_on_prior_buffer_contents() {
    // A firmware may reuse its static arenas: the plan must write every element it reads.
    for (name, preset) in presets() {
        let cfg = preset.config();
        let clean = plan_bits(cfg, false);
        let dirty = plan_bits(cfg, true);
        assert_eq!(clean.3, dirty.3, "{name}: alpha");
        assert_eq!(clean.2, dirty.2, "{name}: plan.u8");
        assert_eq!(clean.1, dirty.1, "{name}: plan.u32");
        let differ: Vec<usize> = (0..clean.0.len()).filter(|&i| clean.0[i] != dirty.0[i]).collect();
        assert!(
            differ.is_empty(),
            "{name}: plan.f32 differs at {} of {} elements, first {:?}",
            differ.len(),
            clean.0.len(),
            &differ[..differ.len().min(8)]
        );
    }
}

#[test]
fn state_new_resets_a_dirty_buffer() {
    let preset = small_mcao();
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let r = storage.build(cfg).unwrap();
    let plan = r.plan();
    let mut buffer = vec![f32::NAN; plan.layout().state_len()];
    let state = State::new(plan, &mut buffer).unwrap();
    assert!(state.as_slice().iter().all(|v| v.to_bits() == 0));
}
