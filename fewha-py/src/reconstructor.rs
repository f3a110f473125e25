//! `fewha.Reconstructor`: the real-time step of a scenario's configuration on the serial
//! executor, the host's thread team or the GPU, with the GIL released while it computes.

use crate::errors;
use crate::host_map::{host_slopes, HostMap};
use crate::scenario::{layer_coordinates, Scenario};
use crate::slopes;
use fewha_core::layout::{Region, StateRegions};
use fewha_core::{BadFrame, Breakdown, Frame, Reconstructor as CoreReconstructor, Serial, StepStatus};
#[cfg(feature = "gpu")]
use fewha_gpu::{Gpu, GpuReconstructor};
use fewha_host::executor::Team;
use fewha_host::layers::layer_phases;
use fewha_host::presets::Preset;
use fewha_host::storage::Storage;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use ouroboros::self_referencing;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The executors this build has (`fewha.EXECUTORS`): "gpu" only with the `gpu` feature.
#[cfg(feature = "gpu")]
pub const EXECUTORS: (&str, &str, &str) = ("serial", "threads", "gpu");
/// The executors this build has (`fewha.EXECUTORS`): "gpu" only with the `gpu` feature.
#[cfg(not(feature = "gpu"))]
pub const EXECUTORS: (&str, &str) = ("serial", "threads");

/// The configuration, its arenas and the core reconstructor built in them.
#[self_referencing]
struct Engine {
    preset: Preset,
    storage: Storage,
    #[borrows(preset, mut storage)]
    #[not_covariant]
    reconstructor: CoreReconstructor<'this>,
}

/// Where the steps run.
enum Backend {
    Serial,
    /// The team is used from one thread at a time (it is not `Sync`): the lock says so.
    Threads(std::sync::Mutex<Team>),
    /// The device keeps the state; `state` is read back with every step.
    #[cfg(feature = "gpu")]
    Gpu {
        gpu: Box<GpuReconstructor>,
        commands: Vec<f32>,
        state: Vec<f32>,
    },
}

/// The real-time reconstructor of a scenario's configuration.
///
/// `Reconstructor(scenario, executor="serial", threads=None)` builds the plan (the
/// operators' tables, once) and a zero state. `executor` is where every step runs:
///
/// - `"serial"`: the core's serial executor, on the calling thread;
/// - `"threads"`: the host's thread team (`threads` threads, all cores by default), the
///   same bits as serial;
/// - `"gpu"`: the whole step on the GPU (wgpu); bit-identical to serial on lavapipe, within
///   a documented bound elsewhere. Only in a build with the `gpu` feature (`fewha.EXECUTORS`
///   lists what this build has); otherwise it raises `DeviceError`.
///
/// `step(slopes)` turns one slope vector (nm, `scenario.slope_count` values: all sensors in
/// order, each its x then y slopes) into new mirror commands and returns a `StepResult`. A bad
/// frame (a non-finite slope on an active subaperture, a PCG breakdown, a non-finite command)
/// is a status in the result, never an exception; the commands then hold.
#[pyclass(module = "fewha")]
pub struct Reconstructor {
    engine: Engine,
    backend: Backend,
    executor: &'static str,
    threads: usize,
    /// Where c, r, b, a^(0) and a^(-1) lie in the state vector (the plan's layout; the GPU's
    /// read-back state has the same).
    regions: StateRegions,
    mirror_sides: Vec<usize>,
    slope_count: usize,
    /// `step_host`'s fewha-ordered slopes (made once, reused every step).
    host_scratch: Vec<f32>,
    /// The `HostMap` whose measured slopes `host_scratch` last held (its other values are 0).
    host_scratch_map: Option<u64>,
}

/// `value` as `expected` finite numbers (a 1-D array or a sequence), as float32; the errors
/// name the argument.
fn numbers(py: Python<'_>, value: &Bound<'_, PyAny>, name: &str, expected: usize) -> PyResult<Vec<f32>> {
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let array = py
        .import("numpy")?
        .getattr("asarray")?
        .call((value,), Some(&kwargs))
        .map_err(|e| PyValueError::new_err(format!("{name}: not an array of numbers ({})", e.value(py))))?;
    let values: Vec<f64> =
        array.getattr("ravel")?.call0()?.extract().map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    let ndim: usize = array.getattr("ndim")?.extract()?;
    if ndim != 1 || values.len() != expected {
        let shape = array.getattr("shape")?.str()?.to_string();
        return Err(PyValueError::new_err(format!(
            "{name}: shape {shape}: expected {expected} values in a 1-D vector"
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}: value {i} is {}; expected finite numbers", values[i])));
    }
    Ok(values.into_iter().map(|v| v as f32).collect())
}

fn slice(v: &[f32], region: Region) -> &[f32] {
    v.get(region.range()).unwrap_or(&[])
}

#[pymethods]
impl Reconstructor {
    #[new]
    #[pyo3(signature = (scenario, executor = "serial", threads = None))]
    fn new(py: Python<'_>, scenario: &Scenario, executor: &str, threads: Option<usize>) -> PyResult<Self> {
        // The thread count first, before anything is allocated or started; the same bound
        // as the CLI's `bench --threads`.
        let most = fewha_host::executor::MAX_THREADS;
        if let Some(t) = threads.filter(|t| !(1..=most).contains(t)) {
            return Err(PyValueError::new_err(format!("threads: is {t}; accepted: [1, {most}]")));
        }
        let preset = scenario.inner.reconstructor.clone();
        fewha_host::sim::check::check_reconstructor(&preset).map_err(errors::setting)?;
        let cfg = preset.config();
        let storage = Storage::new(&cfg).map_err(|e| errors::core_of(&e, &preset))?;
        let mirror_sides = preset.dms.iter().map(|d| d.actuators as usize).collect();
        let slope_count = cfg.slope_len();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get()).min(most);
        let threads = match (executor, threads) {
            ("threads", t) => t.unwrap_or(cores),
            (_, _) => 1,
        };
        // The plan build (220 ms for MAORY) runs without the GIL.
        let engine = py
            .detach(|| {
                EngineTryBuilder {
                    preset,
                    storage,
                    reconstructor_builder: |preset: &Preset, storage: &mut Storage| storage.build(preset.config()),
                }
                .try_build()
            })
            .map_err(|e| errors::core_of(&e, &scenario.inner.reconstructor))?;
        let regions = engine.with_reconstructor(|r| r.plan().layout().state);
        let (backend, name) = match executor {
            "serial" => (Backend::Serial, "serial"),
            "threads" => {
                let team = Team::new(threads).map_err(|e| PyValueError::new_err(format!("threads: {e}")))?;
                (Backend::Threads(std::sync::Mutex::new(team)), "threads")
            }
            #[cfg(feature = "gpu")]
            "gpu" => {
                let gpu = py.detach(|| {
                    let device = Gpu::new()?;
                    engine.with_reconstructor(|r| GpuReconstructor::new(device, r.plan()))
                });
                let gpu = gpu.map_err(errors::device)?;
                let (commands, state) = engine
                    .with_reconstructor(|r| (vec![0.0; r.commands().len()], vec![0.0; r.state().as_slice().len()]));
                (Backend::Gpu { gpu: Box::new(gpu), commands, state }, "gpu")
            }
            #[cfg(not(feature = "gpu"))]
            "gpu" => return Err(errors::no_gpu()),
            other => {
                return Err(PyValueError::new_err(format!(
                    "executor: {other:?}: expected \"serial\", \"threads\" or \"gpu\""
                )))
            }
        };
        let host_scratch = vec![0.0; slope_count];
        Ok(Self {
            engine,
            backend,
            executor: name,
            threads,
            regions,
            mirror_sides,
            slope_count,
            host_scratch,
            host_scratch_map: None,
        })
    }

    /// One time step: the slope vector (nm; float32, read in place when contiguous; another
    /// dtype is converted with a warning unless `convert=True`) to new commands. The GIL is
    /// released while it computes.
    ///
    /// Raises `ValueError` (naming `slopes`) for a wrong length, shape or dtype; a bad frame
    /// is reported in the returned `StepResult` (`good` is False, `kind` and `reason` say
    /// why), not raised.
    #[pyo3(signature = (slopes, *, convert = false))]
    fn step(&mut self, py: Python<'_>, slopes: &Bound<'_, PyAny>, convert: bool) -> PyResult<StepResult> {
        let input = slopes::take(py, slopes, self.slope_count, convert)?;
        let values = input.as_slice()?;
        let address = values.as_ptr() as usize;
        let (status, seconds) = py.detach(|| {
            let start = std::time::Instant::now();
            let status = self.step_slice(values);
            (status, start.elapsed().as_secs_f64())
        });
        let commands = self.commands_vec();
        StepResult::new(py, status?, commands, &self.mirror_sides, (input.borrowed, address), seconds * 1e3)
    }

    /// One time step inside a host simulator, the conversions included: the host's `slopes`
    /// (its own order and units, float64; read in place when contiguous float64) through
    /// `map` (a `fewha.HostMap`) into fewha's, the step, and fewha's new commands through the
    /// map's fits into the host's command vector, all in one call without the GIL.
    ///
    /// Returns `(commands, good, compute_ms)`: the host's commands (float64; the held ones
    /// after a bad frame, as `step` holds), whether the frame was good, and the time of the
    /// step itself. Raises `ValueError` when the map was made for another configuration or
    /// the slope count is not the map's.
    fn step_host<'py>(
        &mut self,
        py: Python<'py>,
        map: &HostMap,
        slopes: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, bool, f64)> {
        let commands = self.engine.with_reconstructor(|r| r.commands().len());
        map.check(self.slope_count, commands)?;
        let input = host_slopes(py, slopes)?;
        let values = input.as_slice().map_err(|e| PyValueError::new_err(format!("slopes: {e}")))?;
        let mut scratch = core::mem::take(&mut self.host_scratch);
        // The unmeasured slopes are zeroed when the map changes; the same map writes the
        // same destinations every step.
        let zero_unmeasured = self.host_scratch_map != Some(map.id());
        self.host_scratch_map = None;
        let outcome = py.detach(|| {
            map.scatter(values, &mut scratch, zero_unmeasured)?;
            let start = std::time::Instant::now();
            let status = self.step_slice(&scratch);
            let seconds = start.elapsed().as_secs_f64();
            let status = status?;
            Ok::<_, PyErr>((self.with_commands(|c| map.commands(c)), !status.is_bad(), seconds * 1e3))
        });
        self.host_scratch = scratch;
        if outcome.is_ok() {
            self.host_scratch_map = Some(map.id());
        }
        let (host, good, ms) = outcome?;
        Ok((PyArray1::from_vec(py, host), good, ms))
    }

    /// A cold start with flat mirrors (zero state).
    fn reset(&mut self) {
        self.engine.with_reconstructor_mut(|r| r.reset());
        #[cfg(feature = "gpu")]
        if let Backend::Gpu { gpu, commands, state } = &mut self.backend {
            gpu.reset();
            commands.fill(0.0);
            state.fill(0.0);
        }
    }

    /// The latest commands a^(0) (nm, all mirrors in order), a float32 copy.
    #[getter]
    fn commands<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.commands_vec())
    }

    /// The carried state, as float32 copies: `coefficients` (the wavelet coefficients c of
    /// every layer, in order), `residual` (the carried PCG residual r), `rhs` (the latest
    /// right-hand side b), `commands` (a^(0)) and `previous_commands` (a^(-1), ...,
    /// a^(1 - delay), newest first: `control.delay - 1` command vectors, a^(-1) alone with
    /// the default two-step delay).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let whole = self.state_vec();
        let d = PyDict::new(py);
        let r = self.regions;
        for (name, at) in [
            ("coefficients", r.coefficients),
            ("residual", r.residual),
            ("rhs", r.rhs),
            ("commands", r.commands),
            ("previous_commands", r.previous_commands),
        ] {
            d.set_item(name, PyArray1::from_slice(py, slice(&whole, at)))?;
        }
        Ok(d)
    }

    /// The forward model fewha assumes for its mirrors: the slopes (nm, all sensors in order,
    /// x then y each; 0 on inactive subapertures) that the mirror commands `commands` (nm, all
    /// mirrors in order, `scenario.command_count` values) give, `Gamma P^DM a`: the term the
    /// closed-loop step adds to the measured slopes. Compare it with a host's own interaction
    /// matrix (sign, axes, gain).
    fn mirror_slopes<'py>(&self, py: Python<'py>, commands: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let count = self.engine.with_reconstructor(|r| r.plan().config().command_len());
        let commands = numbers(py, commands, "commands", count)?;
        let slopes = py.detach(|| {
            self.engine.with_reconstructor(|r| {
                let plan = r.plan();
                let mut slopes = vec![0.0; plan.config().slope_len()];
                let mut scratch = vec![0.0; plan.mirror_slopes_scratch_len()];
                plan.mirror_slopes(&commands, &mut slopes, &mut scratch).map(|()| slopes)
            })
        });
        Ok(PyArray1::from_vec(py, slopes.map_err(errors::core)?))
    }

    /// fewha's interaction matrix of mirror `mirror` (all mirrors when None): one column per
    /// actuator, the `mirror_slopes` of a 1 nm poke, a (slope_count, actuators) float32
    /// array. Memory: slope_count x actuators x 4 bytes.
    #[pyo3(signature = (mirror = None))]
    fn interaction_matrix<'py>(&self, py: Python<'py>, mirror: Option<usize>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (columns, rows) = self.engine.with_reconstructor(|r| {
            let cfg = r.plan().config();
            let columns = match mirror {
                None => Ok(0..cfg.command_len()),
                Some(m) if m < cfg.dms.len() => Ok(cfg.command_offset(m)..cfg.command_offset(m) + cfg.dms[m].len()),
                Some(m) => Err(PyValueError::new_err(format!("mirror: is {m}; there are {} (from 0)", cfg.dms.len()))),
            };
            (columns, cfg.slope_len())
        });
        let columns = columns?;
        let matrix = py.detach(|| {
            self.engine.with_reconstructor(|r| {
                let plan = r.plan();
                let mut matrix = vec![0.0f32; rows * columns.len()];
                let (mut poke, mut slopes) = (vec![0.0; plan.config().command_len()], vec![0.0; rows]);
                let mut scratch = vec![0.0; plan.mirror_slopes_scratch_len()];
                for (j, actuator) in columns.clone().enumerate() {
                    poke[actuator] = 1.0;
                    plan.mirror_slopes(&poke, &mut slopes, &mut scratch)?;
                    poke[actuator] = 0.0;
                    for (i, s) in slopes.iter().enumerate() {
                        matrix[i * columns.len() + j] = *s;
                    }
                }
                Ok::<_, fewha_core::Error>(matrix)
            })
        });
        PyArray1::from_vec(py, matrix.map_err(errors::core)?).reshape([rows, columns.len()])
    }

    /// The whole state vector (float32 copy), in the order of Rust's `State::as_slice`: what
    /// the reference lines fingerprint.
    fn state_vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.state_vec())
    }

    /// The reconstructed layers phi_l = W^T c_l of the latest step: one dict per layer with
    /// `phase` (an n x n float64 array in `unit`: "nm" of optical path, or "m"), `x_m` (the
    /// grid's coordinates, the same along y) and `height_m`.
    #[pyo3(signature = (unit = "nm"))]
    fn layers<'py>(&self, py: Python<'py>, unit: &str) -> PyResult<Bound<'py, PyList>> {
        let scale = match unit {
            "nm" => 1.0,
            "m" => 1e-9,
            other => return Err(PyValueError::new_err(format!("unit: {other:?}: expected \"nm\" or \"m\""))),
        };
        let whole = self.state_vec();
        let coefficients = slice(&whole, self.regions.coefficients);
        let list = PyList::empty(py);
        self.engine.with_preset(|preset| -> PyResult<()> {
            let cfg = preset.config();
            let phi = layer_phases(&cfg, coefficients).map_err(errors::core)?;
            for (l, layer) in preset.layers.iter().enumerate() {
                let (n, o) = (layer.size as usize, cfg.coefficient_offset(l));
                let phase: Vec<f64> =
                    phi.get(o..o + n * n).unwrap_or(&[]).iter().map(|v| f64::from(*v) * scale).collect();
                let d = PyDict::new(py);
                d.set_item("phase", PyArray1::from_vec(py, phase).reshape([n, n])?)?;
                d.set_item("x_m", PyArray1::from_vec(py, layer_coordinates(layer)))?;
                d.set_item("height_m", layer.height)?;
                list.append(d)?;
            }
            Ok(())
        })?;
        Ok(list)
    }

    /// Where the steps run: "serial", "threads" or "gpu".
    #[getter]
    fn executor(&self) -> &'static str {
        self.executor
    }

    /// Threads of the "threads" executor (1 otherwise).
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// The prior weight alpha of the plan.
    #[getter]
    fn alpha(&self) -> f32 {
        self.engine.with_reconstructor(|r| r.plan().alpha())
    }

    fn __repr__(&self) -> String {
        format!("Reconstructor(executor={:?}, threads={}, slopes={})", self.executor, self.threads, self.slope_count)
    }
}

impl Reconstructor {
    fn step_slice(&mut self, values: &[f32]) -> PyResult<StepStatus> {
        let backend = &mut self.backend;
        self.engine.with_reconstructor_mut(|r| match backend {
            Backend::Serial => r.step(&Serial, values).map_err(errors::core),
            Backend::Threads(team) => {
                let team =
                    team.get_mut().map_err(|_| PyValueError::new_err("the thread team failed in an earlier step"))?;
                r.step(&*team, values).map_err(errors::core)
            }
            #[cfg(feature = "gpu")]
            Backend::Gpu { gpu, commands, state } => {
                gpu.step(r.plan(), values, commands, Some(state)).map_err(errors::device)
            }
        })
    }

    fn commands_vec(&self) -> Vec<f32> {
        self.with_commands(<[f32]>::to_vec)
    }

    /// `f` of the latest commands, where they lie (the GPU's read-back copy or the state).
    fn with_commands<T>(&self, f: impl FnOnce(&[f32]) -> T) -> T {
        #[cfg(feature = "gpu")]
        if let Backend::Gpu { commands, .. } = &self.backend {
            return f(commands);
        }
        self.engine.with_reconstructor(|r| f(r.commands()))
    }

    fn state_vec(&self) -> Vec<f32> {
        #[cfg(feature = "gpu")]
        if let Backend::Gpu { state, .. } = &self.backend {
            return state.clone();
        }
        self.engine.with_reconstructor(|r| r.state().as_slice().to_vec())
    }
}

/// What one step did, as Rust's `StepStatus`, with the new commands.
///
/// - `good`: whether new commands were computed (`frame` is "good" or "bad");
/// - `kind`: for a bad frame, Rust's `BadFrame` variant ("NonFiniteSlope", "Breakdown",
///   "NonFiniteCommand"), `reason` its text (sensors and indices from 1, as the CLI prints),
///   `wfs` and `index` (from 0, as in Rust) where the variant has them;
/// - `iterations`: PCG iterations run; `residual_norm`: the carried residual's norm (NaN on a
///   bad frame);
/// - `commands`: the commands after the step (nm, float32; the held ones after a bad frame);
///   `mirrors`: the same per mirror as n_a x n_a arrays;
/// - `borrowed`: whether the slopes were read in place (a contiguous float32 array);
///   `slopes_address` the address of the memory the step read (the caller's array's
///   `ctypes.data` when borrowed);
/// - `compute_ms`: the time of the Rust step itself (without the GIL), milliseconds.
#[pyclass(module = "fewha", frozen, get_all)]
pub struct StepResult {
    good: bool,
    frame: &'static str,
    kind: Option<&'static str>,
    reason: Option<String>,
    wfs: Option<u32>,
    index: Option<u32>,
    iterations: u32,
    residual_norm: f32,
    commands: Py<PyArray1<f32>>,
    mirrors: Py<PyList>,
    borrowed: bool,
    slopes_address: usize,
    compute_ms: f64,
}

impl StepResult {
    fn new(
        py: Python<'_>,
        status: StepStatus,
        commands: Vec<f32>,
        sides: &[usize],
        (borrowed, slopes_address): (bool, usize),
        compute_ms: f64,
    ) -> PyResult<Self> {
        let mirrors = PyList::empty(py);
        let mut at = 0;
        for &n in sides {
            let part = commands.get(at..at + n * n).unwrap_or(&[]);
            mirrors.append(PyArray1::from_slice(py, part).reshape([n, n])?)?;
            at += n * n;
        }
        let (kind, wfs, index) = match status.frame {
            Frame::Good => (None, None, None),
            Frame::Bad(BadFrame::NonFiniteSlope { wfs, index }) => (Some("NonFiniteSlope"), Some(wfs), Some(index)),
            Frame::Bad(BadFrame::Breakdown(_)) => (Some("Breakdown"), None, None),
            Frame::Bad(BadFrame::NonFiniteCommand { index }) => (Some("NonFiniteCommand"), None, Some(index)),
            Frame::Bad(_) => (Some("Other"), None, None),
        };
        let reason = match status.frame {
            Frame::Good => status.stopped.map(|b: Breakdown| format!("stopped early: {}", BadFrame::Breakdown(b))),
            Frame::Bad(b) => Some(b.to_string()),
        };
        Ok(Self {
            good: !status.is_bad(),
            frame: if status.is_bad() { "bad" } else { "good" },
            kind,
            reason,
            wfs,
            index,
            iterations: status.iterations,
            residual_norm: status.residual_norm,
            commands: PyArray1::from_vec(py, commands).unbind(),
            mirrors: mirrors.unbind(),
            borrowed,
            slopes_address,
            compute_ms,
        })
    }
}

#[pymethods]
impl StepResult {
    fn __repr__(&self) -> String {
        match &self.reason {
            Some(r) if !self.good => format!("StepResult(bad: {r})"),
            _ => format!("StepResult(good, {} iterations, residual {:.4e})", self.iterations, self.residual_norm),
        }
    }
}
