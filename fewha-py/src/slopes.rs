//! The slope argument of `Reconstructor.step`: a contiguous 1-D float32 array is read where
//! it lies (no copy); any other array-like is converted by numpy (`ascontiguousarray`, a
//! copy), with a `UserWarning` for another dtype unless `convert=True`. A wrong length,
//! shape or dtype raises `ValueError` naming `slopes`.

use numpy::{PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::{PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyAnyMethods;

/// The slopes of one step: the caller's float32 array itself, or the copy numpy made.
pub struct Slopes<'py> {
    array: PyReadonlyArray1<'py, f32>,
    /// Whether `array` is the caller's own (read in place).
    pub borrowed: bool,
}

impl Slopes<'_> {
    /// The values.
    pub fn as_slice(&self) -> PyResult<&[f32]> {
        self.array.as_slice().map_err(|e| PyValueError::new_err(format!("slopes: {e}")))
    }
}

/// Takes `value` as the slope vector of `expected` values.
pub fn take<'py>(py: Python<'py>, value: &Bound<'py, PyAny>, expected: usize, convert: bool) -> PyResult<Slopes<'py>> {
    if let Ok(array) = value.extract::<PyReadonlyArray1<'py, f32>>() {
        if array.is_c_contiguous() {
            check_len(array.len(), expected)?;
            return Ok(Slopes { array, borrowed: true });
        }
    }
    let numpy = py.import("numpy")?;
    let asarray = numpy
        .getattr("asarray")?
        .call1((value,))
        .map_err(|e| PyValueError::new_err(format!("slopes: not an array of numbers ({})", e.value(py))))?;
    let kind: String = asarray.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        let dtype = asarray.getattr("dtype")?.str()?.to_string();
        return Err(PyValueError::new_err(format!("slopes: dtype {dtype}: expected float32 (or a real number type)")));
    }
    let ndim: usize = asarray.getattr("ndim")?.extract()?;
    if ndim != 1 {
        let shape = asarray.getattr("shape")?.str()?.to_string();
        return Err(PyValueError::new_err(format!(
            "slopes: shape {shape}: expected a 1-D vector of {expected} values (all sensors, x then y slopes each)"
        )));
    }
    let dtype = asarray.getattr("dtype")?.str()?.to_string();
    if !convert && dtype != "float32" {
        PyErr::warn(
            py,
            &py.get_type::<PyUserWarning>(),
            &std::ffi::CString::new(format!(
                "slopes: converting {dtype} to float32 (a copy each step); pass float32, or convert=True to silence this"
            ))
            .unwrap_or_default(),
            1,
        )?;
    }
    let float32 = numpy.getattr("float32")?;
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", float32)?;
    let converted = numpy.getattr("ascontiguousarray")?.call((asarray,), Some(&kwargs))?;
    let array: PyReadonlyArray1<'py, f32> = converted.extract()?;
    check_len(array.len(), expected)?;
    Ok(Slopes { array, borrowed: false })
}

fn check_len(found: usize, expected: usize) -> PyResult<()> {
    if found != expected {
        return Err(PyValueError::new_err(format!(
            "slopes: {found} values, but the configuration has {expected} (all sensors in order, x then y slopes of every subaperture)"
        )));
    }
    Ok(())
}
