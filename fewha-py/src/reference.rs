//! The deterministic slope sequence every platform derives identically
//! (`fewha_core::reference::SlopeSequence`) and the FNV-1a fingerprint the equivalence checks
//! print, so that a Python loop can be compared with the Rust executors line for line.

use fewha_core::hash::{fold, FNV_OFFSET};
use fewha_core::reference::{SlopeSequence, SEED};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// `steps` frames of `n` slopes of the reference sequence (a fixed pattern with a drifting
/// amplitude plus SplitMix64 noise, integer arithmetic only), from `seed` (the reference
/// seed by default), as a (steps, n) float32 array.
#[pyfunction]
#[pyo3(signature = (n, steps, seed = None))]
pub fn reference_sequence<'py>(
    py: Python<'py>,
    n: usize,
    steps: usize,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    if n.checked_mul(steps).is_none_or(|total| total > 1 << 28) {
        return Err(PyValueError::new_err(format!("n x steps: {n} x {steps} is more than 2^28 values")));
    }
    let mut sequence = SlopeSequence::new(seed.unwrap_or(SEED));
    let mut flat = vec![0.0f32; n * steps];
    for frame in flat.chunks_exact_mut(n.max(1)) {
        sequence.fill(frame);
    }
    PyArray1::from_vec(py, flat).reshape([steps, n])
}

/// The FNV-1a hash of the bits of a float32 vector (the `commands` and `state` fingerprints
/// of the reference lines).
#[pyfunction]
pub fn fingerprint(values: PyReadonlyArray1<'_, f32>) -> PyResult<u64> {
    let slice = values.as_slice().map_err(|e| PyValueError::new_err(format!("values: {e}")))?;
    Ok(fold(FNV_OFFSET, slice))
}
