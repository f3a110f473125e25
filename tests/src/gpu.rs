//! Running the GPU executor beside the core's serial executor, frame by frame, for the GPU
//! tests and `cargo xtask equiv`.

use fewha_core::hash::hash;
use fewha_core::{Frame, Serial};
use fewha_gpu::{Gpu, GpuError, GpuReconstructor};
use fewha_host::presets::Preset;
use fewha_host::storage::Storage;

/// The documented bound on adapters other than lavapipe: the largest difference of a command
/// against the core's, relative to the largest command magnitude of that step. Their
/// compilers may contract `a * b + c` into a fused multiply-add and round divisions and square
/// roots within a few ulp (Vulkan's precision rules), so the bits differ; four warm-started PCG
/// iterations keep those differences at the level of f32 rounding amplified by the condition
/// of the few iterations.
pub const RELATIVE_BOUND: f32 = 1e-3;

/// The largest difference of `gpu` against `core`, relative to the largest magnitude in `core`
/// (the measure [`RELATIVE_BOUND`] bounds).
pub fn relative_difference(core: &[f32], gpu: &[f32]) -> f32 {
    let scale = core.iter().fold(0.0f32, |m, a| m.max(a.abs())).max(f32::MIN_POSITIVE);
    core.iter().zip(gpu).fold(0.0f32, |m, (a, b)| m.max((a - b).abs())) / scale
}

/// A GPU adapter, or `None` after printing `SKIP` and the reason; panics instead when
/// `FEWHA_REQUIRE_GPU` is set (strict runs must not skip).
pub fn gpu_or_skip() -> Option<Gpu> {
    match Gpu::new() {
        Ok(gpu) => Some(gpu),
        Err(e) if std::env::var_os("FEWHA_REQUIRE_GPU").is_some() => {
            panic!("FEWHA_REQUIRE_GPU is set but there is no GPU: {e}")
        }
        Err(e) => {
            eprintln!("SKIP: {e} (install mesa-vulkan-drivers for lavapipe)");
            None
        }
    }
}

/// The outcome of [`compare`].
pub struct Comparison {
    /// One line: steps, bit-identical or within the bound, the adapter, the largest relative
    /// command difference.
    pub summary: String,
    /// The frame verdicts (identical on both sides, or `compare` panics).
    pub frames: Vec<Frame>,
}

/// Steps the core and the GPU through `frames` of `preset` side by side; on lavapipe asserts
/// identical commands, state bits, statuses and residual norms at every step, elsewhere
/// identical verdicts and commands within [`RELATIVE_BOUND`].
pub fn compare(preset: &Preset, frames: &[Vec<f32>]) -> Result<Comparison, GpuError> {
    let gpu = Gpu::new()?;
    let lavapipe = gpu.is_lavapipe();
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let mut r = storage.build(preset.config()).map_err(GpuError::Core)?;
    let mut device = GpuReconstructor::new(gpu, r.plan())?;
    let mut worst = 0.0f32;
    let mut gpu_state = vec![0.0f32; r.plan().layout().state_len()];
    let mut gpu_commands = vec![0.0f32; r.plan().config().command_len()];
    let mut verdicts = Vec::new();
    for (k, slopes) in frames.iter().enumerate() {
        let cpu_status = r.step(&Serial, slopes).map_err(GpuError::Core)?;
        let status = device.step(r.plan(), slopes, &mut gpu_commands, Some(&mut gpu_state))?;
        let cpu_commands = r.state().commands();
        assert_eq!(status.frame, cpu_status.frame, "step {k}: verdicts differ");
        assert_eq!(status.iterations, cpu_status.iterations, "step {k}: iterations differ");
        let relative = relative_difference(cpu_commands, &gpu_commands);
        worst = worst.max(relative);
        if lavapipe {
            assert_eq!(hash(&gpu_commands), hash(cpu_commands), "step {k}: commands differ");
            assert_eq!(hash(&gpu_state), hash(r.state().as_slice()), "step {k}: states differ");
            if cpu_status.frame == Frame::Good {
                assert_eq!(status.residual_norm.to_bits(), cpu_status.residual_norm.to_bits(), "step {k}: residual");
            }
        } else {
            assert!(relative <= RELATIVE_BOUND, "step {k}: relative difference {relative} above the bound");
        }
        verdicts.push(status.frame);
    }
    let summary = format!(
        "{} steps, {} on {}, largest relative command difference {worst:.3e}",
        frames.len(),
        if lavapipe { "bit-identical" } else { "within the bound" },
        device.adapter_info().name
    );
    Ok(Comparison { summary, frames: verdicts })
}
