//! The Python extension module `fewha._fewha` (re-exported by the `fewha` package): the
//! reconstructor, the scenario and the simulation of the Rust crates, with numpy arrays at
//! the edges. See `fewha-py/README.md` and `docs/python.md`.
//!
//! - [`scenario`]: `fewha.Scenario` and `fewha.presets()`;
//! - [`reconstructor`]: `fewha.Reconstructor` and `fewha.StepResult`;
//! - [`host_map`]: `fewha.HostMap`, a host simulator's slopes and commands converted in Rust;
//! - [`simulate`]: `fewha.simulate` and `fewha.SimulationResult`;
//! - [`reference`]: the reference slope sequence and the fingerprint of the equivalence lines;
//! - [`slopes`]: the slope argument (zero-copy float32, converted otherwise);
//! - [`errors`]: the exceptions and the conversion of every Rust error.

mod errors;
mod host_map;
mod reconstructor;
mod reference;
mod scenario;
mod simulate;
mod slopes;

use pyo3::prelude::*;

/// FEWHA atmospheric tomography for adaptive optics (the Rust reconstructor, its simulator
/// and its GPU executor).
#[pymodule]
fn _fewha(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<reconstructor::Reconstructor>()?;
    m.add_class::<reconstructor::StepResult>()?;
    m.add_class::<simulate::SimulationResult>()?;
    m.add_class::<host_map::HostMap>()?;
    m.add_function(wrap_pyfunction!(scenario::presets, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(reference::reference_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(reference::fingerprint, m)?)?;
    m.add("ConfigurationError", m.py().get_type::<errors::ConfigurationError>())?;
    m.add("DeviceError", m.py().get_type::<errors::DeviceError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("EXECUTORS", reconstructor::EXECUTORS)?;
    Ok(())
}
