//! `fewha.Scenario`: a reconstructor configuration and its simulation settings, from a
//! built-in preset, a TOML file or a TOML string, with its geometry readable as Python values.

use crate::errors;
use fewha_core::config::GuideStar;
use fewha_host::files::scenario as toml_file;
use fewha_host::presets::{self as host_presets, Scenario as HostScenario, ARCSEC};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// Centred grid coordinates `x_j = (j - (n - 1) / 2) delta` (the core's convention for mirrors).
pub fn centred(n: usize, spacing: f64) -> Vec<f64> {
    (0..n).map(|j| (j as f64 - (n as f64 - 1.0) / 2.0) * spacing).collect()
}

/// A layer grid's coordinates: centred, or with node `n / 2` on the axis (its `grid_origin`).
pub fn layer_coordinates(layer: &fewha_core::Layer) -> Vec<f64> {
    (0..layer.size as usize).map(|j| layer.coordinate(j)).collect()
}

/// A scenario: the reconstructor's configuration (`[telescope]`, `[[wfs]]`, `[[layers]]`,
/// `[[dms]]`, `[mode]`, `[solver]`, `[control]`) and the simulation's settings
/// (`[simulation]`), exactly what `fewha preset NAME` prints and `fewha simulate --config`
/// reads.
///
/// Make one with `Scenario.preset("maory")`, `Scenario.from_file(path)`,
/// `Scenario.from_toml(text)` or `Scenario.from_dict(values)`; `Scenario(x)` takes a preset
/// name or a path. The `[simulation]` table is optional: without it the scenario is the
/// reconstructor's alone, with the default simulation settings. Every value is
/// checked when it is made: a value out of range raises `fewha.ConfigurationError` naming its
/// key as the file writes it (`control.gain`, `simulation.atmosphere.r0`, `dms[3].height`,
/// tables counted from 1), the value in the key's unit and the accepted range.
///
/// Units: heights and lengths in metres, directions in arcseconds, noise in nm of optical
/// path difference across a subaperture; slopes and commands in nm.
#[pyclass(module = "fewha", frozen)]
pub struct Scenario {
    pub(crate) name: String,
    pub(crate) inner: HostScenario,
}

impl Scenario {
    /// Checks the whole scenario as every command of the CLI does (the reconstructor's ranges,
    /// the core's validation and the simulation's settings, in the file's keys).
    fn checked(name: String, inner: HostScenario) -> PyResult<Self> {
        fewha_host::sim::check::check(&inner).map_err(errors::setting)?;
        Ok(Self { name, inner })
    }
}

#[pymethods]
impl Scenario {
    /// A built-in preset (`fewha.presets()` lists them) or, when `source` is not a preset
    /// name, a TOML file at that path.
    #[new]
    fn new(source: &str) -> PyResult<Self> {
        match host_presets::scenario(source) {
            Some(s) => Self::checked(source.to_string(), s),
            None => Self::from_file(std::path::PathBuf::from(source)),
        }
    }

    /// A built-in preset by name (`fewha.presets()`).
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        let s = host_presets::scenario(name).ok_or_else(|| {
            let names: Vec<&str> = host_presets::SCENARIOS.iter().map(|(n, _)| *n).collect();
            errors::configuration(
                Some("preset".into()),
                format!("preset: no built-in scenario {name:?} (there are: {})", names.join(", ")),
            )
        })?;
        Self::checked(name.to_string(), s)
    }

    /// A scenario file in the TOML format `fewha preset NAME` prints.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        let s = toml_file::read_file(&path).map_err(errors::file)?;
        Self::checked(path.display().to_string(), s)
    }

    /// A scenario from TOML text.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        // `parse`, then the checks: a value error keeps its key in `field`.
        let s = toml_file::parse(text).map_err(errors::file)?;
        Self::checked("<string>".to_string(), s)
    }

    /// A scenario from Python values: a dict with the scenario file's tables and keys
    /// (`to_dict()` gives one to start from), numbers, strings, booleans, lists and numpy
    /// arrays. Read exactly as the TOML file is: the same keys, units, defaults (a dict
    /// without "simulation" is a reconstruction-only scenario with the default simulation
    /// settings) and `ConfigurationError`s naming the key.
    #[staticmethod]
    fn from_dict(py: Python<'_>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        // numpy arrays and scalars become lists and numbers (`tolist()`); anything else JSON
        // cannot hold is a TypeError naming its type.
        let kwargs = PyDict::new(py);
        kwargs.set_item("default", py.import("operator")?.getattr("methodcaller")?.call1(("tolist",))?)?;
        kwargs.set_item("allow_nan", false)?;
        let json = py.import("json")?.getattr("dumps")?.call((values,), Some(&kwargs)).map_err(|e| {
            PyValueError::new_err(format!("values: not a table of numbers, strings, booleans and lists: {e}"))
        })?;
        let table: toml::Table = serde_json::from_str(&json.extract::<String>()?)
            .map_err(|e| PyValueError::new_err(format!("values: not a scenario table: {e}")))?;
        let s = toml_file::from_table(&table).map_err(errors::file)?;
        Self::checked("<dict>".to_string(), s)
    }

    /// The scenario as a dict of the scenario file's tables and keys (the TOML `to_toml()`
    /// writes, as Python values); `Scenario.from_dict` reads it back to the same scenario.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&toml_file::to_table(&self.inner))
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("scenario: {e}")))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The preset name or the file it came from.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// The scenario as TOML (what `fewha preset NAME` prints; `from_toml` reads it back).
    fn to_toml(&self) -> String {
        toml_file::to_toml(&self.inner)
    }

    /// Length of the slope vector: all sensors in order, each its x slopes then its y slopes
    /// (n_s^2 each, row-major over the subapertures).
    #[getter]
    fn slope_count(&self) -> usize {
        self.inner.reconstructor.config().slope_len()
    }

    /// Length of the command vector: all mirrors in order, each n_a^2 values row-major.
    #[getter]
    fn command_count(&self) -> usize {
        self.inner.reconstructor.config().command_len()
    }

    /// Telescope diameter, m.
    #[getter]
    fn diameter(&self) -> f32 {
        self.inner.reconstructor.telescope.diameter
    }

    /// Central obstruction (fraction of the diameter).
    #[getter]
    fn obstruction(&self) -> f32 {
        self.inner.reconstructor.telescope.obstruction
    }

    /// The wavefront sensors in slope-vector order: one dict each with `kind` ("laser" or
    /// "natural"), `direction_arcsec` (x, y), `height_m` (None for a natural star),
    /// `subapertures` (n_s across), `active` (n_s x n_s bool array: the subapertures the
    /// reconstructor uses; the others are never read), `slope_offset` and `slope_count` (its
    /// slice of the slope vector), `noise_sigma_nm`, `noise_covariance_nm2` (n_s x n_s x 3
    /// float32 array of `[c_xx, c_xy, c_yy]` per subaperture where the scenario gives them,
    /// else None: the weight is `noise_sigma_nm`), `tip_tilt_blind`, `elongated`. `active` is
    /// the given mask where the scenario gives one (`[[wfs]]`'s `active` rows, or a numpy mask
    /// in `from_dict`), else the pupil's.
    #[getter]
    fn sensors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let preset = &self.inner.reconstructor;
        let cfg = preset.config();
        let masks = preset.active_masks();
        let list = PyList::empty(py);
        for (g, w) in preset.wfs.iter().enumerate() {
            let d = PyDict::new(py);
            let (kind, height) = match w.guide_star {
                GuideStar::Natural => ("natural", None),
                GuideStar::Laser { height } => ("laser", Some(height)),
            };
            let n = w.subapertures as usize;
            d.set_item("kind", kind)?;
            d.set_item("direction_arcsec", (w.direction[0] as f64 / ARCSEC, w.direction[1] as f64 / ARCSEC))?;
            d.set_item("height_m", height)?;
            d.set_item("subapertures", n)?;
            let active: Vec<bool> = masks.get(g).map_or(vec![false; n * n], |m| m.iter().map(|v| *v != 0).collect());
            d.set_item("active", PyArray1::from_vec(py, active).reshape([n, n])?)?;
            d.set_item("slope_offset", cfg.slope_offset(g))?;
            d.set_item("slope_count", w.slope_len())?;
            d.set_item("noise_sigma_nm", w.noise_sigma)?;
            match &preset.noise_covariances {
                Some(all) => {
                    let own = cfg.noise_covariance_of(all, g).to_vec();
                    d.set_item("noise_covariance_nm2", PyArray1::from_vec(py, own).reshape([n, n, 3])?)?
                }
                None => d.set_item("noise_covariance_nm2", py.None())?,
            }
            d.set_item("tip_tilt_blind", w.tip_tilt_blind)?;
            d.set_item("elongated", w.elongation.is_some())?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The reconstructed layers: one dict each with `height_m`, `cn2_fraction`, `size` (n,
    /// the grid is n x n), `spacing_m`, `grid_origin` ("centred" or "node_on_axis") and `x_m`
    /// (the grid's coordinates, the same along y).
    #[getter]
    fn layers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for l in &self.inner.reconstructor.layers {
            let d = PyDict::new(py);
            d.set_item("height_m", l.height)?;
            d.set_item("cn2_fraction", l.cn2_fraction)?;
            d.set_item("size", l.size)?;
            d.set_item("spacing_m", l.spacing)?;
            let origin = match l.origin {
                fewha_core::GridOrigin::Centred => "centred",
                fewha_core::GridOrigin::NodeOnAxis => "node_on_axis",
            };
            d.set_item("grid_origin", origin)?;
            d.set_item("x_m", PyArray1::from_vec(py, layer_coordinates(l)))?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The deformable mirrors in command-vector order: one dict each with `height_m`,
    /// `actuators` (n_a across), `pitch_m`, `x_m` (actuator coordinates, the same along y),
    /// `command_offset` and `command_count` (its slice of the command vector).
    #[getter]
    fn mirrors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let cfg = self.inner.reconstructor.config();
        let list = PyList::empty(py);
        for (m, dm) in self.inner.reconstructor.dms.iter().enumerate() {
            let d = PyDict::new(py);
            d.set_item("height_m", dm.height)?;
            d.set_item("actuators", dm.actuators)?;
            d.set_item("pitch_m", dm.pitch)?;
            d.set_item("x_m", PyArray1::from_vec(py, centred(dm.actuators as usize, dm.pitch as f64)))?;
            d.set_item("command_offset", cfg.command_offset(m))?;
            d.set_item("command_count", dm.len())?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The `[simulation]` table as a dict: its keys, units and values exactly as the scenario
    /// file writes them (docs/simulation.md's key table), straight from the settings'
    /// declaration, so a new key needs no code here.
    #[getter]
    fn simulation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner.simulation)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("simulation settings: {e}")))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The simulation's probe directions, arcsec, as an (n, 2) array.
    #[getter]
    fn probes_arcsec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.inner.simulation.probes.iter().flat_map(|p| [p[0] / ARCSEC, p[1] / ARCSEC]).collect();
        PyArray1::from_vec(py, flat).reshape([self.inner.simulation.probes.len(), 2])
    }

    /// Time steps the simulation runs.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.simulation.steps
    }

    /// Loop rate, Hz.
    #[getter]
    fn loop_rate_hz(&self) -> f64 {
        self.inner.simulation.loop_rate
    }

    fn __repr__(&self) -> String {
        let p = &self.inner.reconstructor;
        format!(
            "Scenario({:?}: {} sensors, {} layers, {} mirrors, {} slopes, {} commands)",
            self.name,
            p.wfs.len(),
            p.layers.len(),
            p.dms.len(),
            p.config().slope_len(),
            p.config().command_len()
        )
    }
}

/// The names of the built-in scenarios, with a line on each.
#[pyfunction]
pub fn presets() -> Vec<(&'static str, &'static str)> {
    host_presets::SCENARIOS.to_vec()
}
