//! `fewha bench`: the time distribution of the reconstruction step (median, p99, p99.9, max
//! over many warm steps), its exact flop count, the achieved GFLOP/s against this machine's
//! measured peak, per-operator times (W, P, Gamma as in the paper's operator figure), and
//! the dense-MVM baseline. Benchmarks, not tests: run them on a quiet machine.
//!
//! The slopes are a deterministic pseudo-random sequence (a fixed pattern plus a slow drift
//! and noise), so warm-started iterations see a changing right-hand side as in a loop.

pub mod bandwidth;
pub mod flops;
pub mod mvm;
pub mod peak;
pub mod phases;

use fewha_core::internals::wavelet;
use fewha_core::{Error, Plan, Reconstruct, Serial};
use fewha_host::executor::{Rayon, Team};
use fewha_host::presets::Preset;
use fewha_host::storage::Storage;
use std::time::Instant;

/// Where the reconstruction runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum ExecutorKind {
    /// The core's serial executor.
    Serial,
    /// The thread pool.
    Rayon,
    /// The hot team of threads.
    Team,
    /// The GPU executor (`fewha-gpu`): the whole step on the device (needs the `gpu` feature).
    Gpu,
}

/// Why a benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The configuration or a step input.
    #[error("{0}")]
    Core(#[from] Error),
    /// The GPU (no adapter, a device failure).
    #[cfg(feature = "gpu")]
    #[error("{0}")]
    Gpu(#[from] fewha_gpu::GpuError),
    /// The GPU executor was asked for, but this build of the CLI has no GPU support.
    #[cfg(not(feature = "gpu"))]
    #[error("the GPU executor is not in this build: build fewha-cli with the `gpu` feature (on by default)")]
    NoGpuSupport,
    /// The thread pool.
    #[error("cannot start the thread pool: {0}")]
    Pool(String),
}

/// The figures of one benchmark case.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchResult {
    /// The executor.
    pub executor: ExecutorKind,
    /// Threads.
    pub threads: usize,
    /// Reconstructed layers.
    pub layers: usize,
    /// Mirrors.
    pub mirrors: usize,
    /// Subapertures across of the largest sensor.
    pub subapertures: u32,
    /// PCG iterations per step.
    pub iterations: u32,
    /// Timed steps.
    pub steps: usize,
    /// Fastest step, ms (on a shared machine the least disturbed figure).
    pub min_ms: f64,
    /// Median step time, ms.
    pub median_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// 99.9th percentile, ms.
    pub p999_ms: f64,
    /// Slowest step, ms.
    pub max_ms: f64,
    /// Flops of one step.
    pub flops: u64,
    /// Flops by operator: wavelet, propagation, Shack-Hartmann, vector.
    pub flops_by_operator: [u64; 4],
    /// Achieved GFLOP/s at the median.
    pub gflops: f64,
    /// Measured peak GFLOP/s on the same threads (unfused multiply + add at the build's SIMD width).
    pub peak_gflops: f64,
    /// The GPU adapter (GPU executor only).
    pub adapter: Option<String>,
    /// Median time of one W^T + W pair on one layer, microseconds (CPU kernels).
    pub wavelet_us: f64,
    /// Median time of one P application (sensor 1, layer 1), microseconds.
    pub propagation_us: f64,
    /// Median time of one Gamma application (sensor 1), microseconds.
    pub shack_hartmann_us: f64,
    /// Per kind of phase, its time per step (`--phases`; empty otherwise and for the GPU).
    pub phases: Vec<phases::PhaseFigures>,
}

/// Steps of the phase-timing pass (after the timed steps, on the same reconstructor).
const PHASE_STEPS: usize = 300;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn median_us(repeats: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..repeats)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Runs `warmup + steps` calls of `step` with drifting pseudo-random slopes of `n` values;
/// returns the times (ms) of the last `steps`.
fn time_steps<S, E>(n: usize, steps: usize, warmup: usize, mut step: S) -> Result<Vec<f64>, E>
where
    S: FnMut(&[f32]) -> Result<(), E>,
{
    let base: Vec<f32> = (0..n).map(|i| 80.0 * ((i as f32) * 0.37).sin()).collect();
    let mut seed = 0x1234_5678u32;
    let mut frame = base.clone();
    let mut times = Vec::with_capacity(steps);
    for k in 0..warmup + steps {
        for (f, b) in frame.iter_mut().zip(&base) {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            *f = *b * (1.0 + 1e-3 * k as f32) + 10.0 * ((seed >> 8) as f32 / (1 << 24) as f32 - 0.5);
        }
        let started = Instant::now();
        step(&frame)?;
        if k >= warmup {
            times.push(started.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(times)
}

/// The timed steps of `reconstructor` on `exec`, then, when `with_phases`, the phase figures
/// of `PHASE_STEPS` more (after a few untimed ones; empty otherwise).
fn time_with_phases<E: fewha_core::Executor>(
    reconstructor: &mut fewha_core::Reconstructor,
    exec: &E,
    slopes: usize,
    (steps, warmup): (usize, usize),
    with_phases: bool,
) -> Result<(Vec<f64>, Vec<phases::PhaseFigures>), Error> {
    let times = time_reconstructor(&mut reconstructor.on(exec), slopes, steps, warmup)?;
    if !with_phases {
        return Ok((times, Vec::new()));
    }
    let timer = phases::PhaseTimer::new(exec);
    time_reconstructor(&mut reconstructor.on(&timer), slopes, 10, 0)?;
    timer.clear();
    time_reconstructor(&mut reconstructor.on(&timer), slopes, PHASE_STEPS, 0)?;
    Ok((times, timer.figures(PHASE_STEPS)))
}

/// `time_steps` of any executor's reconstructor.
fn time_reconstructor<R: Reconstruct>(
    reconstructor: &mut R,
    slopes: usize,
    steps: usize,
    warmup: usize,
) -> Result<Vec<f64>, R::Error> {
    time_steps(slopes, steps, warmup, |frame| reconstructor.step(frame).map(|_| ()))
}

/// `time_steps` of the GPU executor's step, and the adapter.
#[cfg(feature = "gpu")]
fn time_gpu(plan: &Plan, steps: usize, warmup: usize) -> Result<(Vec<f64>, String), BenchError> {
    let gpu = fewha_gpu::Gpu::new()?;
    let adapter = format!("{} ({:?})", gpu.info.name, gpu.info.backend);
    let mut device = fewha_gpu::GpuReconstructor::new(gpu, plan)?;
    let times = time_reconstructor(&mut device.on(plan), plan.config().slope_len(), steps, warmup)?;
    Ok((times, adapter))
}

/// Without the `gpu` feature there is no GPU executor: an error, not a panic.
#[cfg(not(feature = "gpu"))]
fn time_gpu(_: &Plan, _: usize, _: usize) -> Result<(Vec<f64>, String), BenchError> {
    Err(BenchError::NoGpuSupport)
}

/// Runs `warmup` then `steps` timed steps of `preset` on `executor` with `threads`, and with
/// `with_phases` then the phase-timing pass (CPU executors).
pub fn run(
    preset: &Preset,
    executor: ExecutorKind,
    threads: usize,
    steps: usize,
    warmup: usize,
    with_phases: bool,
) -> Result<BenchResult, BenchError> {
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg)?;
    let mut r = storage.build(cfg)?;
    let plan = *r.plan();
    let slopes = cfg.slope_len();
    let mut adapter = None;
    let counts = (steps, warmup);
    let (mut times, phase_table) = match executor {
        ExecutorKind::Serial => time_with_phases(&mut r, &Serial, slopes, counts, with_phases)?,
        ExecutorKind::Rayon => {
            let pool = Rayon::new(threads).map_err(|e| BenchError::Pool(e.to_string()))?;
            pool.install(|exec| time_with_phases(&mut r, exec, slopes, counts, with_phases))?
        }
        ExecutorKind::Team => {
            let team = Team::new(threads).map_err(|e| BenchError::Pool(e.to_string()))?;
            time_with_phases(&mut r, &team, slopes, counts, with_phases)?
        }
        ExecutorKind::Gpu => {
            let (times, name) = time_gpu(&plan, steps, warmup)?;
            adapter = Some(name);
            (times, Vec::new())
        }
    };
    times.sort_by(f64::total_cmp);
    let flops = flops::step_flops(&plan);
    let median = percentile(&times, 0.5);
    let used_threads = if matches!(executor, ExecutorKind::Rayon | ExecutorKind::Team) { threads } else { 1 };

    // Per-operator times on the first layer and sensor.
    let layer = &cfg.layers[0];
    let nl = layer.size as usize;
    let mut grid = vec![0.5f32; nl * nl];
    let mut wscratch = vec![0.0f32; wavelet::scratch_len(nl)];
    let wavelet_us = median_us(200, || {
        wavelet::inverse_2d(cfg.basis.wavelet, cfg.levels_of(0), nl, &mut grid, &mut wscratch);
        wavelet::forward_2d(cfg.basis.wavelet, cfg.levels_of(0), nl, &mut grid, &mut wscratch);
    });
    let nodes = cfg.wfs[0].nodes();
    let mut wave = vec![0.0f32; nodes * nodes];
    let p = plan.operators().propagation(0, 0);
    let propagation_us = median_us(200, || p.apply(&grid, &mut wave, false));
    let sh = plan.operators().shack_hartmann(0);
    let mut slopes = vec![0.0f32; cfg.wfs[0].slope_len()];
    let shack_hartmann_us = median_us(200, || sh.apply(&wave, &mut slopes));

    Ok(BenchResult {
        executor,
        threads: used_threads,
        layers: cfg.layers.len(),
        mirrors: cfg.dms.len(),
        subapertures: cfg.wfs.iter().map(|w| w.subapertures).max().unwrap_or(0),
        iterations: cfg.solver.iterations,
        steps,
        min_ms: times.first().copied().unwrap_or(f64::NAN),
        median_ms: median,
        p99_ms: percentile(&times, 0.99),
        p999_ms: percentile(&times, 0.999),
        max_ms: times.last().copied().unwrap_or(f64::NAN),
        flops: flops.total(),
        flops_by_operator: [flops.wavelet, flops.propagation, flops.shack_hartmann, flops.vector],
        gflops: flops.total() as f64 / (median * 1e-3) / 1e9,
        // The CPU peak is the reference for the CPU executors only.
        peak_gflops: if executor == ExecutorKind::Gpu { f64::NAN } else { peak::measure(used_threads) },
        adapter,
        wavelet_us,
        propagation_us,
        shack_hartmann_us,
        phases: phase_table,
    })
}
