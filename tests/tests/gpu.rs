//! The GPU executor (`fewha-gpu`) against the core's serial executor, step by step: on lavapipe
//! (Mesa's software Vulkan, which CI installs) the mirror commands and the whole state must be
//! identical bit for bit; on any other adapter the commands must agree within
//! [`fewha_tests::gpu::RELATIVE_BOUND`]. Bad frames must behave as on the CPU.
//!
//! Without an adapter the tests print `SKIP` with the reason and pass, unless
//! `FEWHA_REQUIRE_GPU` is set (as `cargo xtask test --strict` does), when they fail.

use fewha_core::{BadFrame, Frame, Reconstruct};
use fewha_host::presets::scenario;
use fewha_tests::configs::{
    small_fit, small_ltao, small_mcao, small_mcao_elongated, small_mcao_elongated_projected, small_moao, Rng,
};
use fewha_tests::gpu::{compare, gpu_or_skip};

const GOLDEN: &str = include_str!("../data/reference_steps.txt");

#[test]
fn the_reference_sequence_on_the_gpu_gives_the_firmware_lines() {
    let Some(_) = gpu_or_skip() else { return };
    let run = fewha_tests::reference::run_gpu().expect("the GPU runs the reference sequence");
    let golden: Vec<&str> = GOLDEN.lines().collect();
    println!("{}: largest relative command difference {:.3e}", run.adapter, run.max_relative);
    if run.lavapipe {
        assert_eq!(run.lines, golden, "lavapipe against the firmware's lines");
        assert_eq!(run.max_relative, 0.0);
    } else {
        assert_eq!(run.lines.len(), golden.len());
        assert!(run.max_relative <= fewha_tests::gpu::RELATIVE_BOUND, "{}", run.max_relative);
    }
}

#[test]
fn every_mode_and_loop_matches_the_core_step_by_step() {
    let Some(_) = gpu_or_skip() else { return };
    let mut open = small_mcao();
    open.control = fewha_core::Control::open(0.5);
    let ltao = scenario("ltao-small").expect("preset").reconstructor;
    let mut delayed = small_mcao();
    delayed.control = delayed.control.with_delay(3);
    let mut immediate = small_ltao();
    immediate.control = immediate.control.with_delay(1);
    let mut fit_delayed = small_fit(4);
    fit_delayed.control = fit_delayed.control.with_delay(4);
    for (name, preset) in [
        ("small_mcao", small_mcao()),
        ("small_ltao", small_ltao()),
        ("small_moao", small_moao()),
        ("open loop", open),
        ("ltao-small", ltao),
        ("elongated", small_mcao_elongated()),
        ("elongated-projected", small_mcao_elongated_projected()),
        ("L > M fit", small_fit(4)),
        ("L > M fit, converging", small_fit(60)),
        ("delay 3", delayed),
        ("delay 1", immediate),
        ("L > M fit, delay 4", fit_delayed),
    ] {
        let mut rng = Rng(7);
        let n = preset.config().slope_len();
        let frames: Vec<Vec<f32>> = (0..8).map(|_| rng.vector(n).iter().map(|v| 20.0 * v).collect()).collect();
        let outcome = compare(&preset, &frames).expect("the GPU runs");
        println!("{name}: {}", outcome.summary);
    }
}

#[test]
fn bad_frames_behave_as_on_the_cpu() {
    let Some(_) = gpu_or_skip() else { return };
    for delay in [2, 3] {
        let mut preset = small_mcao();
        preset.control = preset.control.with_delay(delay);
        bad_frames_of(&preset);
    }
}

/// A NaN frame and a breakdown frame among good ones: the same verdicts, commands and state
/// (the command history included) as the CPU's.
fn bad_frames_of(preset: &fewha_host::presets::Preset) {
    let n = preset.config().slope_len();
    let mut rng = Rng(11);
    let mut frames: Vec<Vec<f32>> = (0..10).map(|_| rng.vector(n).iter().map(|v| 20.0 * v).collect()).collect();
    // A NaN on an active subaperture (rejected before anything runs), then slopes so large that
    // the PCG's scalars overflow (a breakdown on the device), then good frames again.
    frames[3][20] = f32::NAN; // the subaperture at (2, 4) of the first LGS, inside the pupil
    frames[5].iter_mut().for_each(|s| *s *= 1e36);
    let run = compare(preset, &frames).expect("the GPU runs");
    println!("bad frames, delay {}: {} ({:?})", preset.control.delay, run.summary, run.frames);
    assert!(matches!(run.frames[3], Frame::Bad(BadFrame::NonFiniteSlope { wfs: 0, index: 20 })), "{:?}", run.frames[3]);
    assert!(matches!(run.frames[5], Frame::Bad(_)), "{:?}", run.frames[5]);
    assert!(run.frames.iter().filter(|f| **f == Frame::Good).count() == 8);
}

/// Steps `frames` through any executor's reconstructor and returns the commands after each.
fn commands_through<R: fewha_core::Reconstruct>(r: &mut R, frames: &[Vec<f32>]) -> Vec<Vec<u32>>
where
    R::Error: std::fmt::Debug,
{
    frames
        .iter()
        .map(|f| {
            r.step(f).expect("a valid frame");
            r.commands().iter().map(|a| a.to_bits()).collect()
        })
        .collect()
}

#[test]
fn the_core_and_the_gpu_look_the_same_through_reconstruct() {
    let Some(gpu) = gpu_or_skip() else { return };
    let preset = small_mcao();
    let cfg = preset.config();
    let mut rng = Rng(11);
    let frames: Vec<Vec<f32>> = (0..3).map(|_| rng.vector(cfg.slope_len())).collect();
    let mut storage = fewha_host::storage::Storage::new(&cfg).expect("layout");
    let mut core = storage.build(cfg).expect("plan");
    let plan = *core.plan();
    let lavapipe = gpu.is_lavapipe();
    let mut device = fewha_gpu::GpuReconstructor::new(gpu, &plan).expect("the GPU builds");
    let mut cpu = core.on(&fewha_core::Serial);
    let mut on_gpu = device.on(&plan);
    let (a, b) = (commands_through(&mut cpu, &frames), commands_through(&mut on_gpu, &frames));
    if lavapipe {
        assert_eq!(a, b, "bit-identical on lavapipe");
    }
    // A reset is a cold start on both: the same first step again.
    cpu.reset();
    on_gpu.reset();
    assert!(on_gpu.commands().iter().all(|&c| c == 0.0));
    let (a2, b2) = (commands_through(&mut cpu, &frames[..1]), commands_through(&mut on_gpu, &frames[..1]));
    assert_eq!(a2[0], a[0], "the core after reset repeats its first step");
    if lavapipe {
        assert_eq!(b2[0], b[0], "the GPU after reset repeats its first step");
    }
}
