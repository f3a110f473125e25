//! The Python exceptions of fewha and the conversions of every Rust error into one of them.
//!
//! - `fewha.ConfigurationError` (a `ValueError`): a configuration or scenario value the core or
//!   the simulation checks refuse; its `field` attribute is the scenario file's key as the
//!   file writes it (`control.gain`, `simulation.atmosphere.r0`, `wfs[2].noise_sigma`, tables
//!   counted from 1);
//! - `OSError`: a scenario file the system could not read;
//! - `fewha.DeviceError` (a `RuntimeError`): the GPU could not be opened or failed;
//! - `ValueError`: a wrong argument of a call (length, dtype, shape), with the argument named.
//!
//! Bad frames are not exceptions: a step reports them in its `StepResult`, as in Rust.

use fewha_host::files::{FileError, Problem};
use fewha_host::sim::check::SettingError;
use fewha_host::sim::run::RunError;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    _fewha,
    ConfigurationError,
    PyValueError,
    "A configuration or scenario value is out of range; `field` names it as the Rust error does."
);
pyo3::create_exception!(_fewha, DeviceError, PyRuntimeError, "The GPU could not be opened, or a step on it failed.");

/// A `ConfigurationError` with its `field` attribute set.
pub fn configuration(field: Option<String>, message: String) -> PyErr {
    Python::attach(|py| {
        let err = ConfigurationError::new_err(message);
        let _ = err.value(py).setattr("field", field);
        err
    })
}

/// The field a core error names, if it names one.
fn core_field(e: &fewha_core::Error) -> Option<String> {
    match e {
        fewha_core::Error::InvalidParameter { field, .. } => Some(field.to_string()),
        _ => None,
    }
}

/// A core error: a `ConfigurationError` with the field path.
pub fn core(e: fewha_core::Error) -> PyErr {
    configuration(core_field(&e), e.to_string())
}

/// A core error of `preset`'s configuration (its validation or its plan's build), in the
/// scenario file's keys.
pub fn core_of(e: &fewha_core::Error, preset: &fewha_host::presets::Preset) -> PyErr {
    setting(fewha_host::sim::check::core_error(e, preset))
}

/// A scenario file or text that cannot be used: `OSError` when it could not be read, else a
/// `ConfigurationError`.
pub fn file(e: FileError) -> PyErr {
    match e.problem() {
        Problem::Io { .. } => PyOSError::new_err(e.to_string()),
        // A scenario's value and structure errors are `KEY: reason`.
        Problem::Structure(m) => {
            let key = m.split_once(": ").map(|(k, _)| k).filter(|k| !k.contains(' ')).map(str::to_string);
            configuration(key, e.to_string())
        }
        _ => configuration(None, e.to_string()),
    }
}

/// A simulation setting out of range.
pub fn setting(e: SettingError) -> PyErr {
    configuration(Some(e.field.clone()), e.to_string())
}

/// Why a simulation could not run.
pub fn run(e: RunError) -> PyErr {
    match e {
        RunError::Core(e) => core(e),
        RunError::Setting(e) => setting(e),
        RunError::Memory { .. } => pyo3::exceptions::PyMemoryError::new_err(e.to_string()),
        other => configuration(None, other.to_string()),
    }
}

/// `executor="gpu"` in a build without the GPU executor.
#[cfg(not(feature = "gpu"))]
pub fn no_gpu() -> PyErr {
    DeviceError::new_err(
        "executor: \"gpu\": this build of fewha has no GPU executor (fewha.EXECUTORS); \
         build it with the `gpu` feature: MATURIN_PEP517_ARGS=\"--features gpu\" pip install ./fewha-py",
    )
}

/// A GPU failure.
#[cfg(feature = "gpu")]
pub fn device(e: fewha_gpu::GpuError) -> PyErr {
    match e {
        fewha_gpu::GpuError::Core(e) => core(e),
        other => DeviceError::new_err(other.to_string()),
    }
}
