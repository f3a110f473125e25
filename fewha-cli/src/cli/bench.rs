//! `fewha bench`: the reconstruction-step benchmark (see [`crate::bench`]).

use super::{CliError, ScenarioArgs, SizingArgs};
use crate::bench::{self, bandwidth, mvm, BenchResult, ExecutorKind};
use clap::{Args, ValueEnum};
use fewha_core::Footprint;
use fewha_host::presets::{maory_sized, Preset};
use fewha_host::storage::Storage;
use std::time::Duration;

/// Where the benchmark runs the reconstruction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(super) enum ExecutorArg {
    /// The core's serial executor.
    Serial,
    /// The thread pool.
    Rayon,
    /// The hot team of threads.
    Team,
    /// The GPU executor.
    Gpu,
}

#[derive(Args, Debug)]
pub(super) struct BenchArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    sizing: SizingArgs,
    /// Threads of the thread pool or team (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=fewha_host::executor::MAX_THREADS as u64))]
    threads: Option<u64>,
    /// serial, rayon, team or gpu (the GPU executor needs the `gpu` feature, on by default).
    #[arg(long, value_enum, default_value = "rayon")]
    executor: ExecutorArg,
    /// Timed steps (1 to 10^7).
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    steps: u64,
    /// Untimed warm-up steps (0 to 10^6).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    warmup: u64,
    /// Also measure the dense MVM baseline and extrapolate it to this size.
    #[arg(long)]
    mvm: bool,
    /// Then time every phase of 300 more steps: wall time and time inside the jobs per kind
    /// of phase (kernels against scheduling; CPU executors).
    #[arg(long)]
    phases: bool,
    /// Then measure this machine's streaming bandwidth per thread (`y = y + a x`), one thread
    /// alone and all the threads at once: for a working set that fits a core's private caches
    /// (256 KiB) and for a thread's share of this configuration's buffers (its footprint
    /// divided by the threads).
    #[arg(long)]
    memory: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `--phases` lists the jobs of the phases with at most this many, one by one.
const MAX_JOBS_LISTED: usize = 16;

/// The `--memory` working set that fits a core's private caches on current CPUs.
const PRIVATE_CACHE_SET: usize = 256 * 1024;

fn active_slopes(preset: &Preset) -> Result<(usize, usize), CliError> {
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg)?;
    let r = storage.build(cfg)?;
    let active: usize = (0..cfg.wfs.len()).map(|g| 2 * r.plan().active_count(g) as usize).sum();
    Ok((cfg.command_len(), active))
}

pub(super) fn run(args: &BenchArgs) -> Result<(), CliError> {
    let (name, scenario) = super::load_scenario(&args.scenario)?;
    let preset = args.sizing.apply(scenario.reconstructor)?;
    let name = args.sizing.label(&name, &preset);
    let iterations = preset.solver.iterations;
    let threads =
        args.threads.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |t| t as usize);
    let executor = match args.executor {
        ExecutorArg::Serial => ExecutorKind::Serial,
        ExecutorArg::Rayon => ExecutorKind::Rayon,
        ExecutorArg::Team => ExecutorKind::Team,
        ExecutorArg::Gpu => ExecutorKind::Gpu,
    };
    // A configuration the plan refuses is bad input (2); a device failure failed (1).
    let result = bench::run(&preset, executor, threads, args.steps as usize, args.warmup as usize, args.phases)
        .map_err(|e| match e {
            bench::BenchError::Core(e) => CliError::from(e),
            other => CliError::failed(other.to_string()),
        })?;

    let mvm = if args.mvm { Some(mvm_baseline(&preset, iterations, result.threads)?) } else { None };
    let memory = if args.memory { memory_bandwidth(&preset, result.threads)? } else { Vec::new() };
    let (mvm_points, mvm_target) = mvm.unwrap_or_default();
    if args.json {
        let json = serde_json::json!({
            "case": name, "result": result, "mvm": mvm_points, "mvm_extrapolated": mvm_target, "memory": memory,
        });
        fewha_host::outln!("{}", serde_json::to_string_pretty(&json).map_err(|e| CliError::failed(e.to_string()))?)?;
        return Ok(());
    }
    print_step(args, &name, &result)?;
    print_phases(&result)?;
    print_memory(&memory)?;
    print_mvm(&result, &mvm_points, mvm_target)
}

/// The dense MVM's time extrapolated to a system: `(rows, columns, ms)`.
type Extrapolated = (usize, usize, f64);

/// The dense MVM baseline: measured on MAORY-sized systems of n_s = 16 .. 48, and
/// extrapolated to `preset`'s commands x valid slopes.
fn mvm_baseline(
    preset: &Preset,
    iterations: u32,
    threads: usize,
) -> Result<(Vec<mvm::MvmPoint>, Option<Extrapolated>), CliError> {
    let mut points = Vec::new();
    for ns in [16, 24, 32, 40, 48] {
        let (rows, columns) = active_slopes(&maory_sized(preset.layers.len(), iterations, ns))?;
        points.push(mvm::measure(rows, columns, threads, 20));
    }
    let (rows, columns) = active_slopes(preset)?;
    let target = mvm::extrapolate(&points, rows, columns).map(|ms| (rows, columns, ms));
    Ok((points, target))
}

/// The streaming bandwidth per thread for a working set in a core's private caches and for
/// a thread's share of this configuration's buffers (as a team splits the units).
fn memory_bandwidth(preset: &Preset, threads: usize) -> Result<Vec<bandwidth::Bandwidth>, CliError> {
    let share = Footprint::new(&preset.config())?.total_bytes() / threads.max(1);
    Ok([PRIVATE_CACHE_SET, share]
        .into_iter()
        .map(|bytes| bandwidth::measure(bytes, threads, Duration::from_millis(200)))
        .collect())
}

/// The step time, flops and achieved rate, and the operators' times.
fn print_step(args: &BenchArgs, name: &str, r: &BenchResult) -> Result<(), CliError> {
    fewha_host::outln!(
        "fewha bench: {name} (L = {}, M = {}, n_s = {}, {} PCG iterations), {:?} executor, {} thread(s), {} steps after {} warm-up",
        r.layers, r.mirrors, r.subapertures, r.iterations, r.executor, r.threads, r.steps, args.warmup
    )?;
    fewha_host::outln!(
        "  step time: min {:.3} ms, median {:.3} ms, p99 {:.3} ms, p99.9 {:.3} ms, max {:.3} ms",
        r.min_ms,
        r.median_ms,
        r.p99_ms,
        r.p999_ms,
        r.max_ms
    )?;
    let [w, p, g, v] = r.flops_by_operator;
    fewha_host::outln!(
        "  flops per step: {:.2} M (W {:.2} M, P {:.2} M, Gamma {:.2} M, vectors {:.2} M)",
        r.flops as f64 / 1e6,
        w as f64 / 1e6,
        p as f64 / 1e6,
        g as f64 / 1e6,
        v as f64 / 1e6
    )?;
    if let Some(adapter) = &r.adapter {
        fewha_host::outln!("  adapter: {adapter}; achieved {:.2} GFLOP/s", r.gflops)?;
    } else {
        fewha_host::outln!(
        "  achieved {:.2} GFLOP/s; measured peak {:.1} GFLOP/s on {} thread(s) (unfused mul + add, {} lanes): {:.1} % of peak",
        r.gflops,
        r.peak_gflops,
        r.threads,
        crate::bench::peak::LANES,
        100.0 * r.gflops / r.peak_gflops
    )?;
    }
    fewha_host::outln!(
        "  operators (CPU kernels): W^T + W on one layer {:.1} us, P (one sensor, one layer) {:.1} us, Gamma (one sensor) {:.1} us",
        r.wavelet_us, r.propagation_us, r.shack_hartmann_us
    )?;
    Ok(())
}

/// The phases of a step (`--phases`): wall time, time in jobs, and each job's time.
fn print_phases(r: &BenchResult) -> Result<(), CliError> {
    if r.phases.is_empty() {
        return Ok(());
    }
    fewha_host::outln!(
        "  phases, per step (300 more steps; `in jobs` is summed over threads, `beyond` is wall - in jobs / threads):"
    )?;
    fewha_host::outln!(
        "    {:<28} {:>7} {:>6} {:>10} {:>12} {:>10}",
        "kind",
        "phases",
        "jobs",
        "wall us",
        "in jobs us",
        "beyond us"
    )?;
    let (mut wall, mut in_jobs) = (0.0, 0.0);
    for f in &r.phases {
        fewha_host::outln!(
            "    {:<28} {:>7.1} {:>6.1} {:>10.1} {:>12.1} {:>10.1}",
            f.kind,
            f.phases_per_step,
            f.jobs_per_phase,
            f.wall_us,
            f.in_jobs_us,
            f.wall_us - f.in_jobs_us / r.threads as f64
        )?;
        wall += f.wall_us;
        in_jobs += f.in_jobs_us;
    }
    fewha_host::outln!(
        "    {:<28} {:>7} {:>6} {:>10.1} {:>12.1} {:>10.1}",
        "all phases",
        "",
        "",
        wall,
        in_jobs,
        wall - in_jobs / r.threads as f64
    )?;
    fewha_host::outln!("  mean time of each job per phase, us (by the job's index in its phase):")?;
    for f in r.phases.iter().filter(|f| f.per_job_us.len() <= MAX_JOBS_LISTED) {
        let jobs: Vec<String> = f.per_job_us.iter().map(|us| format!("{us:.1}")).collect();
        fewha_host::outln!("    {:<28} {}", f.kind, jobs.join(" "))?;
    }
    Ok(())
}

fn print_memory(memory: &[bandwidth::Bandwidth]) -> Result<(), CliError> {
    if memory.is_empty() {
        return Ok(());
    }
    fewha_host::outln!("  streaming bandwidth per thread (y = y + a x, each thread its own two vectors):")?;
    for m in memory {
        fewha_host::outln!(
            "    {:>9.1} KiB: {:.1} GB/s alone, {:.1} GB/s with {} thread(s) at once ({:+.0} %)",
            m.bytes_per_thread as f64 / 1024.0,
            m.alone_gbs,
            m.together_gbs,
            m.threads,
            m.change_percent()
        )?;
    }
    Ok(())
}

fn print_mvm(r: &BenchResult, points: &[mvm::MvmPoint], target: Option<Extrapolated>) -> Result<(), CliError> {
    if points.is_empty() {
        return Ok(());
    }
    fewha_host::outln!("  dense MVM baseline (commands x valid slopes, {} thread(s)):", r.threads)?;
    for m in points {
        fewha_host::outln!("    {:>6} x {:>6}: {:.3} ms", m.rows, m.columns, m.median_ms)?;
    }
    if let Some((rows, columns, ms)) = target {
        fewha_host::outln!(
            "    {rows:>6} x {columns:>6}: {ms:.1} ms extrapolated (FEWHA: {:.3} ms median)",
            r.median_ms
        )?;
    }
    Ok(())
}
