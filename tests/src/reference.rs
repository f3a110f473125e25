//! The host side of the reference sequence (`fewha_core::reference`): the per-step lines that
//! the firmware prints under QEMU, computed here with any executor, so that `cargo xtask equiv`
//! and the golden test compare like with like.

use fewha_core::reference::{fingerprint, SlopeSequence, StepLine, CONFIG, MAORY, MAORY_STEPS, SEED, STEPS};
use fewha_core::{Config, Executor, Frame};
use fewha_host::storage::Storage;

/// One step's outcome, in the firmware's line format ([`StepLine`]).
pub fn line(k: usize, frame: &Frame, iterations: u32, fingerprint: (u64, u64)) -> String {
    StepLine::of(k, frame, iterations, fingerprint).to_string()
}

/// The reference sequence on `exec`: one line per step.
pub fn run<E: Executor>(exec: &E) -> Result<Vec<String>, fewha_core::Error> {
    run_config(CONFIG, STEPS, exec)
}

/// The MAORY sequence (`fewha_core::reference::MAORY`, [`MAORY_STEPS`] steps) on `exec`, as the
/// Cortex-A53 firmware runs it: one line per step.
pub fn run_maory<E: Executor>(exec: &E) -> Result<Vec<String>, fewha_core::Error> {
    run_config(MAORY, MAORY_STEPS, exec)
}

/// The reference slope sequence (`SlopeSequence::new(SEED)`, sized to the configuration) fed
/// for `steps` closed-loop steps to `preset`'s reconstructor on `exec`: one line per step, as
/// [`run`] (the Python tests compare `ltao-small`'s with `tests/data/ltao_small_steps.txt`).
pub fn run_preset<E: Executor>(
    preset: &fewha_host::presets::Preset,
    steps: usize,
    exec: &E,
) -> Result<Vec<String>, fewha_core::Error> {
    run_config(preset.config(), steps, exec)
}

/// The reference slope sequence for `steps` closed-loop steps of `cfg` on `exec`.
fn run_config<E: Executor>(cfg: Config<'_>, steps: usize, exec: &E) -> Result<Vec<String>, fewha_core::Error> {
    let mut storage = Storage::new(&cfg)?;
    let mut r = storage.build(cfg)?;
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; cfg.slope_len()];
    let mut lines = Vec::with_capacity(steps);
    for k in 0..steps {
        sequence.fill(&mut slopes);
        let status = r.step(exec, &slopes)?;
        lines.push(line(k, &status.frame, status.iterations, fingerprint(r.state())));
    }
    Ok(lines)
}

/// The reference sequence on the GPU.
pub struct GpuRun {
    /// One line per step, as [`run`] (the state read back every step).
    pub lines: Vec<String>,
    /// The adapter's name.
    pub adapter: String,
    /// Whether it is lavapipe (bit-identical required).
    pub lavapipe: bool,
    /// The largest difference of a command against the serial core's, relative to the step's
    /// largest command magnitude.
    pub max_relative: f32,
}

/// The reference sequence on the GPU beside the core's serial executor. `Err` with the reason
/// when there is no adapter.
pub fn run_gpu() -> Result<GpuRun, fewha_gpu::GpuError> {
    run_gpu_config(CONFIG, STEPS)
}

/// The MAORY sequence on the GPU beside the core's serial executor ([`run_maory`]).
pub fn run_gpu_maory() -> Result<GpuRun, fewha_gpu::GpuError> {
    run_gpu_config(MAORY, MAORY_STEPS)
}

/// The reference slope sequence for `steps` steps of `cfg` on the GPU beside the core's serial
/// executor.
fn run_gpu_config(cfg: Config<'static>, steps: usize) -> Result<GpuRun, fewha_gpu::GpuError> {
    use fewha_gpu::GpuError;
    let gpu = fewha_gpu::Gpu::new()?;
    let (adapter, lavapipe) = (gpu.info.name.clone(), gpu.is_lavapipe());
    let mut storage = Storage::new(&cfg).expect("layout");
    let mut r = storage.build(cfg).map_err(GpuError::Core)?;
    let mut device = fewha_gpu::GpuReconstructor::new(gpu, r.plan())?;
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; cfg.slope_len()];
    let mut commands = vec![0.0f32; cfg.command_len()];
    let mut state = vec![0.0f32; r.plan().layout().state_len()];
    let mut lines = Vec::with_capacity(steps);
    let mut max_relative = 0.0f32;
    for k in 0..steps {
        sequence.fill(&mut slopes);
        let status = device.step(r.plan(), &slopes, &mut commands, Some(&mut state))?;
        r.step(&fewha_core::Serial, &slopes).map_err(GpuError::Core)?;
        max_relative = max_relative.max(crate::gpu::relative_difference(r.state().commands(), &commands));
        let fp = (fewha_core::hash::hash(&commands), fewha_core::hash::hash(&state));
        lines.push(line(k, &status.frame, status.iterations, fp));
    }
    Ok(GpuRun { lines, adapter, lavapipe, max_relative })
}
