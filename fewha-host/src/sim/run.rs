//! The closed (or open) loop: frozen-flow atmosphere, sensors, the core's reconstructor,
//! mirrors with the two-step delay, and the evaluation in the probe directions.
//!
//! Timing of step t (docs/design.md §3.8, the paper's Fig. 1): the slopes read at t were integrated
//! while the mirrors held the shape applied at t - 1; the reconstructor turns them into the
//! shape applied at t + 1; the residual evaluated at t is the atmosphere at t minus the shape
//! applied at t. In open loop the sensors see the atmosphere alone.

use super::atmosphere::{screen_side, wind_velocity, Turbulence, GENERATION_BYTES_PER_SAMPLE};
use super::evaluation::{self, ProbeStatistics};
use super::fitting::MirrorFit;
use super::psf::{Psf, PsfSet};
use super::pupil::PupilGrid;
use super::scenario::Scenario;
use super::sensors::{Applied, SensorModel};
use crate::executor::GlobalPool;
use crate::storage::Storage;
use fewha_core::{Error, LoopMode, StepOptions};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::time::Instant;

/// What a run measured.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Long-exposure statistics per probe direction.
    pub probes: Vec<ProbeStatistics>,
    /// Time (s) of each evaluation.
    pub times: Vec<f64>,
    /// Corrected residual RMS (nm) per evaluation, per probe.
    pub rms_series: Vec<Vec<f64>>,
    /// Reconstruction time of each step, ms.
    pub step_ms: Vec<f64>,
    /// Threads of the reconstruction's thread pool.
    pub threads: usize,
    /// Wall time of the rest of each step (atmosphere, sensors, evaluation), ms.
    pub simulation_ms: Vec<f64>,
    /// Frames the reconstructor rejected.
    pub bad_frames: usize,
    /// The prior weight used.
    pub alpha: f32,
    /// Samples that fell outside the phase screens (0 for a correct run).
    pub out_of_screen: u64,
    /// Long-exposure point-spread functions per evaluation wavelength (when the settings ask
    /// for them): corrected and uncorrected per probe, and the diffraction limit.
    pub psfs: Vec<PsfSet>,
    /// The corrected residual wavefront (nm, on the evaluation grid, piston included) per
    /// probe at the last evaluation.
    pub last_residuals: Vec<Vec<f32>>,
    /// The mean corrected residual wavefront per probe over the evaluations after the
    /// settling time (nm): what a long exposure keeps (static and slow aberrations).
    pub mean_residuals: Vec<Vec<f32>>,
    /// The uncorrected RMS (nm, piston removed) per evaluation, per probe.
    pub open_rms_series: Vec<Vec<f64>>,
    /// The last commands applied (nm).
    pub last_commands: Vec<f32>,
    /// Steps run: the settings' `steps`, or fewer when the observer stopped the run.
    pub steps_done: usize,
}

impl RunResult {
    /// The field's long-exposure residual, nm: the RMS of the mean piston-removed variance
    /// over the probes (0 without probes).
    pub fn field_rms(&self) -> f64 {
        (self.probes.iter().map(|p| p.rms().powi(2)).sum::<f64>() / self.probes.len().max(1) as f64).sqrt()
    }

    /// Whether evaluation `e` (an index of `times`) is in the long exposure: the
    /// evaluations after the settling time are the last `count` of them.
    pub fn settled(&self, e: usize) -> bool {
        let averaged = self.probes.first().map_or(0, |p| p.count);
        e + averaged >= self.times.len()
    }
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The reconstructor's configuration.
    #[error("invalid configuration: {0}")]
    Core(#[from] Error),
    /// A simulation setting (see [`super::check`]).
    #[error("invalid scenario: {0}")]
    Setting(#[from] super::check::SettingError),
    /// A layer's screen would exceed the largest screen side (a long run in a fast wind).
    #[error(
        "simulation.atmosphere.layers[{layer}]: its phase screen would be wider than {max} samples over a run of {seconds:.1} s; shorten the run (steps), slow the wind, or sample more coarsely (wfs_oversampling)"
    )]
    ScreenTooWide {
        /// The layer, from 1.
        layer: usize,
        /// The run, seconds.
        seconds: f64,
        /// The largest side.
        max: usize,
    },
    /// The run would need more memory than the machine has available (estimated before
    /// anything large is allocated).
    #[error(
        "the run needs about {needed_mib} MiB for {what}, more than the limit of {available_mib} MiB (--max-memory, or four fifths of the memory available); shorten the run (steps), slow the wind, sample more coarsely (wfs_oversampling, pupil_samples), or turn off psf"
    )]
    Memory {
        /// What needs it.
        what: &'static str,
        /// The estimate, MiB.
        needed_mib: u64,
        /// The limit, MiB.
        available_mib: u64,
    },
}

/// The default memory limit of a run: four fifths of the memory available, bytes.
pub fn memory_limit() -> Option<u64> {
    available_memory().map(|a| a / 10 * 8)
}

/// Memory the system reports available (`MemAvailable` in `/proc/meminfo`), bytes; `None`
/// where it cannot tell.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// Something that watches a run: called after every step with (step, steps).
pub trait Observer {
    /// The run is setting something up that takes long enough to be said (the phase
    /// screens), before the first step: `what` says what and how much memory it takes.
    fn setup(&mut self, _what: &str) {}
    /// A step finished.
    fn step(&mut self, _step: usize, _steps: usize) {}
    /// Whether the run should stop now (asked after every step; an interrupted run returns
    /// what it measured, with `steps_done` short of the steps asked for).
    fn stop(&self) -> bool {
        false
    }
    /// The slopes and commands of a step (for telemetry).
    fn frame(&mut self, _step: usize, _slopes: &[f32], _commands: &[f32], _rms: Option<&[f64]>) {}
}

/// An observer that ignores everything.
pub struct Quiet;
impl Observer for Quiet {}

/// What a run simulates: everything (`Effects::ALL`, the run as configured), or the same run
/// with one or more effects removed, for the error budget's variant runs
/// ([`super::budget`]). A removed random effect is still drawn, so that every other random
/// value of the run stays the same.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Effects {
    /// The laser sensors' measurement noise.
    pub lgs_noise: bool,
    /// The natural sensors' measurement noise.
    pub ngs_noise: bool,
    /// The lasers' up-link tip-tilt jitter.
    pub lgs_jitter: bool,
    /// The loop's two-step delay and its controller. Without them each step's commands are
    /// reconstructed from what the sensors see of the atmosphere at that step (open loop)
    /// and evaluated at once, with gain 1.
    pub delay: bool,
    /// The configured PCG iterations; without the limit every step runs
    /// [`CONVERGED_ITERATIONS`] (a converged solve).
    pub iteration_limit: bool,
    /// The sensors and the reconstructor; without them the mirrors take the least-squares
    /// fit of the true atmosphere over the probe directions ([`super::fitting`]).
    pub sensing: bool,
}

impl Effects {
    /// The run as configured.
    pub const ALL: Effects = Effects {
        lgs_noise: true,
        ngs_noise: true,
        lgs_jitter: true,
        delay: true,
        iteration_limit: true,
        sensing: true,
    };
}

/// PCG iterations per step of a converged solve (the error budget's; the warm start makes
/// each step's solve converge well within them).
pub const CONVERGED_ITERATIONS: u32 = 40;

/// Runs `scenario` for its configured number of steps, after checking every setting, within
/// four fifths of the memory the system reports available.
pub fn run(scenario: &Scenario, observer: &mut dyn Observer) -> Result<RunResult, RunError> {
    run_within(scenario, observer, None)
}

/// [`run`] with a memory limit in bytes (`None`: four fifths of the available memory): the
/// screens, PSF accumulators and probe wavefronts are estimated before anything large is
/// allocated, and a run beyond the limit is refused with the estimate.
pub fn run_within(
    scenario: &Scenario,
    observer: &mut dyn Observer,
    max_bytes: Option<u64>,
) -> Result<RunResult, RunError> {
    run_variant(scenario, observer, max_bytes, Effects::ALL)
}

/// [`run_within`] with some effects removed ([`Effects`]).
pub fn run_variant(
    scenario: &Scenario,
    observer: &mut dyn Observer,
    max_bytes: Option<u64>,
    effects: Effects,
) -> Result<RunResult, RunError> {
    super::check::check(scenario)?;
    let mut preset = scenario.reconstructor.clone();
    if !effects.delay {
        preset.control.loop_mode = LoopMode::Open;
    }
    let options = StepOptions {
        gain: (!effects.delay).then_some(1.0),
        iterations: (!effects.iteration_limit).then_some(CONVERGED_ITERATIONS),
        keep_last_iterate: !effects.iteration_limit,
        ..StepOptions::default()
    };
    let preset = &preset;
    let sim = &scenario.simulation;
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg)?;
    let mut recon = storage.build(cfg)?;
    // The reconstruction runs on rayon's global pool, like the sensors and the evaluation
    // (bit-identical to the serial executor).
    let threads = rayon::current_num_threads();
    let pool = GlobalPool;

    let telescope = &preset.telescope;
    let diameter = telescope.diameter as f64;
    let finest = preset
        .wfs
        .iter()
        .map(|w| diameter / (w.subapertures as f64 * sim.wfs_oversampling as f64))
        .fold(f64::INFINITY, f64::min);
    let sensors: Vec<SensorModel> = preset
        .wfs
        .iter()
        .map(|w| {
            let truth = sim.elongated_spots.and_then(|e| e.for_sensor(w));
            SensorModel::with_elongation(telescope, w, sim.wfs_oversampling, finest, truth)
        })
        .collect();
    let grid = scenario.evaluation_grid();

    // Every direction any light comes from: sensors and probes.
    let max_angle = sensors
        .iter()
        .map(|s| s.direction)
        .chain(sim.probes.iter().copied())
        .map(|d| (d[0] * d[0] + d[1] * d[1]).sqrt())
        .fold(0.0, f64::max);
    let duration = sim.steps as f64 / sim.loop_rate;
    let radius = move |h: f64| diameter / 2.0 + max_angle * h + 2.0 * finest;
    // The screens are the run's big allocation: size them first and refuse a run that cannot
    // fit, instead of aborting in the allocator.
    let mut screen_bytes = 0u64;
    let mut largest = 0u64;
    let mut widest = 0u64;
    for (l, layer) in sim.atmosphere.layers.iter().enumerate() {
        let side = screen_side(radius(layer.height), wind_velocity(layer), duration, finest).ok_or(
            RunError::ScreenTooWide { layer: l + 1, seconds: duration, max: super::atmosphere::MAX_SCREEN_SIDE },
        )? as u64;
        screen_bytes += side * side * 4;
        widest = widest.max(side);
        largest = largest.max(side * side * GENERATION_BYTES_PER_SAMPLE as u64);
    }
    let probes = sim.probes.len() as u64;
    let pupil = (grid.n * grid.n) as u64;
    // PSF accumulators: per wavelength a corrected and an uncorrected one per probe and the
    // diffraction limit, each a complex f64 field and an f64 sum per padded sample.
    let psf_bytes =
        if sim.psf { sim.wavelengths.len() as u64 * (2 * probes + 1) * Psf::bytes(sim.pupil_samples) } else { 0 };
    // Per probe: corrected and uncorrected wavefronts (f32) and the mean residual (f64).
    let needed =
        screen_bytes + largest * threads.min(sim.atmosphere.layers.len()) as u64 + psf_bytes + probes * pupil * 16;
    let limit = max_bytes.or_else(memory_limit);
    observer.setup(&format!(
        "setting up: {} phase screens (the widest {widest} x {widest} samples) and the evaluation, about {} MiB{}",
        sim.atmosphere.layers.len(),
        needed.div_ceil(1 << 20),
        limit.map_or(String::new(), |l| format!(" (limit {} MiB)", l >> 20))
    ));
    if let Some(limit) = limit {
        if needed > limit {
            return Err(RunError::Memory {
                what: if sim.psf { "the phase screens and the PSFs" } else { "the phase screens" },
                needed_mib: needed >> 20,
                available_mib: limit >> 20,
            });
        }
    }
    let mut turbulence = Turbulence::new(&sim.atmosphere, finest, &radius, duration, sim.seed);

    let dt = 1.0 / sim.loop_rate;
    let n_act = cfg.command_len();
    let mut current = vec![0.0f32; n_act];
    let mut previous = vec![0.0f32; n_act];
    let mut slopes = vec![0.0f32; cfg.slope_len()];
    let mut waves: Vec<Vec<f32>> = sensors.iter().map(|s| vec![0.0; s.nodes() * s.nodes()]).collect();
    let mut rngs: Vec<ChaCha8Rng> =
        (0..sensors.len()).map(|g| ChaCha8Rng::seed_from_u64(sim.seed ^ (0x5EED_0000 + g as u64))).collect();
    let mut result = RunResult {
        probes: Vec::new(),
        times: Vec::new(),
        rms_series: Vec::new(),
        step_ms: Vec::with_capacity(sim.steps),
        threads,
        simulation_ms: Vec::with_capacity(sim.steps),
        bad_frames: 0,
        alpha: recon.plan().alpha(),
        out_of_screen: 0,
        psfs: Vec::new(),
        last_residuals: Vec::new(),
        mean_residuals: Vec::new(),
        open_rms_series: Vec::new(),
        last_commands: Vec::new(),
        steps_done: 0,
    };
    let psfs: Vec<PsfSet> = if sim.psf {
        sim.wavelengths.iter().map(|&w| PsfSet::new(&grid, w, sim.probes.len())).collect()
    } else {
        Vec::new()
    };
    let pupil_points = grid.n * grid.n;
    let mut sums = Accumulators {
        waves: sim.probes.iter().map(|_| vec![0.0; pupil_points]).collect(),
        open: sim.probes.iter().map(|_| vec![0.0; pupil_points]).collect(),
        stats: vec![ProbeStatistics::default(); sim.probes.len()],
        psfs,
        mean_sums: sim.probes.iter().map(|_| vec![0.0; pupil_points]).collect(),
    };
    let closed = preset.control.loop_mode == LoopMode::Closed;
    let dms = &preset.dms[..];

    let mut fit = (!effects.sensing).then(|| MirrorFit::new(dms, &grid, &sim.probes));
    let applied = |s: &SensorModel| Applied {
        jitter: effects.lgs_jitter,
        noise: if s.laser_height.is_some() { effects.lgs_noise } else { effects.ngs_noise },
    };

    for t in 0..sim.steps {
        let step_started = Instant::now();
        if t > 0 {
            turbulence.advance(dt);
        }
        // Sensors, in parallel; each has its own random stream, so results do not depend on
        // the thread count.
        if effects.sensing {
            let mut chunks = Vec::with_capacity(sensors.len());
            let mut rest = &mut slopes[..];
            for s in &sensors {
                let (head, tail) = rest.split_at_mut(s.slope_len());
                chunks.push(head);
                rest = tail;
            }
            let mirrors = if closed { Some((dms, &previous[..])) } else { None };
            let turbulence = &turbulence;
            sensors.par_iter().zip(waves.par_iter_mut()).zip(rngs.par_iter_mut()).zip(chunks.into_par_iter()).for_each(
                |(((sensor, wave), rng), out)| {
                    sensor.wavefront(turbulence, mirrors, wave);
                    sensor.slopes(wave, out);
                    sensor.perturb_some(rng, sim.lgs_jitter, sim.noise, applied(sensor), out);
                },
            );
        }
        let evaluated = t % sim.evaluate_every.max(1) == 0;
        let evaluation = Evaluation {
            grid: &grid,
            turbulence: &turbulence,
            probes: &sim.probes,
            dms,
            settled: t >= sim.settle,
            wavelengths: &sim.wavelengths,
        };
        // The atmosphere at t in the probe directions, for the evaluation whichever shape it
        // evaluates (and for the fitting run's fit).
        if evaluated {
            evaluation.open_waves(&mut sums.open);
        }
        let mut simulated = step_started.elapsed().as_secs_f64() * 1e3;
        // With the delay, the residual at t is that of the shape applied at t (before this
        // step's reconstruction); the fitting run fits the atmosphere at t.
        if evaluated && effects.delay {
            if let Some(fit) = &mut fit {
                current = fit.fit(&sums.open);
            }
            let started = Instant::now();
            evaluation.record(&current, &mut sums, t as f64 * dt, &mut result);
            simulated += started.elapsed().as_secs_f64() * 1e3;
        }
        if effects.sensing {
            let started = Instant::now();
            let status = recon.step_with(&pool, &slopes, &options)?;
            result.step_ms.push(started.elapsed().as_secs_f64() * 1e3);
            if status.is_bad() {
                result.bad_frames += 1;
            }
            std::mem::swap(&mut previous, &mut current);
            current.copy_from_slice(recon.state().commands());
        }
        // Without the delay, this step's commands correct this step's atmosphere.
        if evaluated && !effects.delay {
            let started = Instant::now();
            evaluation.record(&current, &mut sums, t as f64 * dt, &mut result);
            simulated += started.elapsed().as_secs_f64() * 1e3;
        }
        result.simulation_ms.push(simulated);
        let rms_now = if evaluated { result.rms_series.last().map(|v| v.as_slice()) } else { None };
        observer.frame(t, &slopes, &current, rms_now);
        observer.step(t, sim.steps);
        result.steps_done = t + 1;
        if observer.stop() {
            break;
        }
    }
    let evaluations = sums.stats.first().map_or(0, |s| s.count).max(1) as f64;
    result.mean_residuals =
        sums.mean_sums.iter().map(|sum| sum.iter().map(|v| (v / evaluations) as f32).collect()).collect();
    result.last_residuals = sums.waves;
    result.last_commands = current;
    result.probes = sums.stats;
    result.psfs = sums.psfs;
    result.out_of_screen = turbulence.out_of_screen_samples();
    Ok(result)
}

/// What the evaluations accumulate: per probe the corrected and the uncorrected wavefront of
/// the last evaluation, the long-exposure statistics, the PSFs and the sums of the corrected
/// wavefronts (for the mean residual).
struct Accumulators {
    waves: Vec<Vec<f32>>,
    open: Vec<Vec<f32>>,
    stats: Vec<ProbeStatistics>,
    psfs: Vec<PsfSet>,
    mean_sums: Vec<Vec<f64>>,
}

/// The evaluation of one step: the residual in every probe direction of the shape on the
/// mirrors, its statistics after the settling time, and the PSFs.
struct Evaluation<'a> {
    grid: &'a PupilGrid,
    turbulence: &'a Turbulence,
    probes: &'a [[f64; 2]],
    dms: &'a [fewha_core::config::Dm],
    settled: bool,
    wavelengths: &'a [f64],
}

impl Evaluation<'_> {
    /// The atmosphere alone in every probe direction.
    fn open_waves(&self, waves: &mut [Vec<f32>]) {
        let (grid, turbulence) = (self.grid, self.turbulence);
        self.probes
            .par_iter()
            .zip(waves.par_iter_mut())
            .for_each(|(theta, wave)| evaluation::wavefront(grid, turbulence, *theta, wave));
    }

    /// Evaluates the shape `commands` at time `time` into `result` and `sums`, on the
    /// atmosphere [`Self::open_waves`] left in `sums.open`.
    fn record(&self, commands: &[f32], sums: &mut Accumulators, time: f64, result: &mut RunResult) {
        let Accumulators { waves, open, stats, psfs, mean_sums } = sums;
        let (grid, dms) = (self.grid, self.dms);
        let values: Vec<(evaluation::Residual, evaluation::Residual)> = self
            .probes
            .par_iter()
            .zip(waves.par_iter_mut())
            .zip(open.par_iter())
            .map(|((theta, wave), open)| {
                wave.copy_from_slice(open);
                evaluation::correct(grid, *theta, dms, commands, wave);
                (evaluation::residual(grid, wave), evaluation::residual(grid, open))
            })
            .collect();
        if self.settled {
            for set in psfs.iter_mut() {
                let (corrected, uncorrected) = (&mut set.corrected, &mut set.open);
                corrected.par_iter_mut().zip(waves.par_iter()).for_each(|(psf, wave)| psf.add(grid, wave));
                uncorrected.par_iter_mut().zip(open.par_iter()).for_each(|(psf, wave)| psf.add(grid, wave));
            }
            for (s, (corrected, open)) in stats.iter_mut().zip(&values) {
                s.add(*corrected, *open, self.wavelengths);
            }
            for (sum, wave) in mean_sums.iter_mut().zip(waves.iter()) {
                sum.iter_mut().zip(wave).for_each(|(s, w)| *s += *w as f64);
            }
        }
        result.times.push(time);
        result.rms_series.push(values.iter().map(|v| v.0.piston_removed).collect());
        result.open_rms_series.push(values.iter().map(|v| v.1.piston_removed).collect());
    }
}
