//! `fewha.HostMap`: a host simulator's slope vector into fewha's and fewha's commands into
//! the host's, compiled once so that `Reconstructor.step_host` does both around the step in
//! one call, without the GIL (docs/python.md, "Inside a host simulator").
//!
//! The slopes: host slope `i`, less its reference `reference[i]` (what the host's sensor
//! reads on a flat wavefront; 0 unless given), times `scale[i]` (nm of fewha's slope per host
//! unit) lands at index `destination[i]` of fewha's vector, every other fewha slope is 0 (what
//! `fewha.hosts.SlopeMap.to_fewha` computes, the same float32 bits). The commands: each block
//! is given as a dense matrix (its rows host actuators, its columns one fewha mirror's
//! commands, contiguous from `column_start`), its rows placed at `placement` in a vector of
//! `outputs` host commands (the rest 0): the fits of `fewha.hosts.InfluenceFit`, block by
//! block as `fewha.hosts.Loop.host_commands` applies them. It is stored as 16-bit integers
//! with a scale per row: each host command is within `0.5 * s_i * sum_j |a_j|` of the float32
//! product (`s_i` the row's largest magnitude over 32767; a relative 1e-4 where the float32
//! fit's own error against the host's mirror is 10 %), summed in eight float32 lanes.

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyAnyMethods, PyDict};
use std::sync::atomic::{AtomicU64, Ordering};

/// The next map's identity.
static NEXT_ID: AtomicU64 = AtomicU64::new(0);

/// One fit, as it is applied: the commands its matrix reads (the columns not wholly zero)
/// and its rows, each stored as 16-bit integers times its own float32 scale (the row's largest
/// magnitude over 32767). The host's own work between two steps evicts the matrices from the
/// caches, so each step reads them from memory: half the bytes of float32, a quarter fewer
/// columns at the MORFEO-like example (docs/python.md, "The adapter's overhead").
struct Block {
    /// fewha command indices of the columns kept.
    used: Vec<u32>,
    /// `placement.len() x used.len()`, row-major.
    matrix: Vec<i16>,
    row_scale: Vec<f32>,
    /// Each row's index in the host's command vector.
    placement: Vec<u32>,
}

/// The compiled conversions of one host's slopes and commands.
#[pyclass(module = "fewha", frozen)]
pub struct HostMap {
    destination: Vec<u32>,
    /// Runs of equal scale: `(end, scale)`, host slopes `previous end..end` scaled by `scale`.
    scale_runs: Vec<(usize, f64)>,
    /// Each host slope's reference (host units), subtracted before the scale, when given.
    reference: Option<Vec<f64>>,
    /// This map's identity among the maps made in this process (`Reconstructor.step_host`
    /// zeroes its unmeasured slopes once per map, not every step).
    id: u64,
    slope_count: usize,
    command_count: usize,
    blocks: Vec<Block>,
    outputs: usize,
    /// The widest block's kept columns (the gathered commands' length).
    widest: usize,
    host: String,
}

fn err(host: &str, message: String) -> PyErr {
    PyValueError::new_err(format!("{host}: {message}"))
}

/// `value` as contiguous numbers of `dtype` (a copy by numpy when it is not already).
fn array<'py>(py: Python<'py>, value: &Bound<'py, PyAny>, dtype: &str, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", dtype)?;
    py.import("numpy")?
        .getattr("ascontiguousarray")?
        .call((value,), Some(&kwargs))
        .map_err(|e| PyValueError::new_err(format!("{name}: not an array of numbers ({})", e.value(py))))
}

fn indices(py: Python<'_>, value: &Bound<'_, PyAny>, name: &str, bound: usize, host: &str) -> PyResult<Vec<u32>> {
    let a = array(py, value, "int64", name)?;
    let a: PyReadonlyArray1<'_, i64> = a.extract().map_err(|_| err(host, format!("{name}: expected a 1-D array")))?;
    let a = a.as_slice().map_err(|e| err(host, format!("{name}: {e}")))?;
    a.iter()
        .map(|&i| {
            u32::try_from(i)
                .ok()
                .filter(|&i| (i as usize) < bound)
                .ok_or_else(|| err(host, format!("{name}: index {i} is outside [0, {bound})")))
        })
        .collect()
}

/// `value` as `len` finite float64 values, one per host slope (`name` in the errors).
fn per_slope(py: Python<'_>, value: &Bound<'_, PyAny>, name: &str, len: usize, host: &str) -> PyResult<Vec<f64>> {
    let a = array(py, value, "float64", name)?;
    let a: PyReadonlyArray1<'_, f64> = a.extract().map_err(|_| err(host, format!("{name}: expected a 1-D array")))?;
    let a = a.as_slice().map_err(|e| err(host, format!("{name}: {e}")))?.to_vec();
    if a.len() != len {
        return Err(err(host, format!("{} values of {name} for {len} slopes", a.len())));
    }
    if let Some(i) = a.iter().position(|v| !v.is_finite()) {
        return Err(err(host, format!("{name} {i} is {}; expected a finite number", a[i])));
    }
    Ok(a)
}

/// Quantises one row to 16 bits: the integers and the scale they are multiplied by.
fn quantise(row: &[f32], out: &mut [i16]) -> f32 {
    let largest = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let scale = if largest > 0.0 { largest / f32::from(i16::MAX) } else { 1.0 };
    for (q, v) in out.iter_mut().zip(row) {
        // |v / scale| <= 32767 by construction; the cast saturates anyway.
        *q = (v / scale).round() as i16;
    }
    scale
}

/// `sum_k row[k] * x[k]` in eight float32 lanes, then the lanes in order.
#[inline]
fn row_dot(row: &[i16], x: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut lanes = [0.0f32; LANES];
    let (rows, rest) = (row.chunks_exact(LANES), row.len() % LANES);
    let tail = row.len() - rest;
    for (r, v) in rows.zip(x.chunks_exact(LANES)) {
        for ((l, a), b) in lanes.iter_mut().zip(r).zip(v) {
            *l += f32::from(*a) * b;
        }
    }
    let mut total = lanes.iter().sum::<f32>();
    for (a, b) in row[tail..].iter().zip(&x[tail..]) {
        total += f32::from(*a) * b;
    }
    total
}

#[pymethods]
impl HostMap {
    /// `HostMap(destination, scale, slope_count, blocks, outputs, host="the host",
    /// reference=None)`: `destination` (int) and `scale` (float) one per host slope,
    /// `slope_count` fewha's slope count; `blocks` a sequence of `(matrix, column_start,
    /// placement)` (a 2-D float32 matrix, the first of its mirror's commands, its rows' host
    /// indices below `outputs`), whose columns cover fewha's commands in order. `host` names
    /// the host in the errors; `reference` (float, one per host slope) is subtracted from the
    /// host's slopes before the scale.
    #[new]
    #[pyo3(signature = (destination, scale, slope_count, blocks, outputs, host = "the host".to_string(), reference = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        destination: &Bound<'_, PyAny>,
        scale: &Bound<'_, PyAny>,
        slope_count: usize,
        blocks: &Bound<'_, PyAny>,
        outputs: usize,
        host: String,
        reference: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let destination = indices(py, destination, "destination", slope_count, &host)?;
        let scale = per_slope(py, scale, "scale", destination.len(), &host)?;
        let reference = reference.map(|r| per_slope(py, r, "reference", destination.len(), &host)).transpose()?;
        let mut scale_runs: Vec<(usize, f64)> = Vec::new();
        for (i, &s) in scale.iter().enumerate() {
            match scale_runs.last_mut() {
                Some((end, last)) if *last == s => *end = i + 1,
                _ => scale_runs.push((i + 1, s)),
            }
        }
        let mut compiled = Vec::new();
        let mut next_column = 0;
        for (b, block) in blocks.try_iter()?.enumerate() {
            let (matrix, column_start, placement): (Bound<'_, PyAny>, usize, Bound<'_, PyAny>) = block?
                .extract()
                .map_err(|_| err(&host, format!("block {b}: expected (matrix, column_start, placement)")))?;
            let matrix = array(py, &matrix, "float32", "matrix")?;
            let matrix: PyReadonlyArray2<'_, f32> =
                matrix.extract().map_err(|_| err(&host, format!("block {b}: the matrix must be 2-D")))?;
            let [rows, columns] = [matrix.shape()[0], matrix.shape()[1]];
            let matrix = matrix.as_slice().map_err(|e| err(&host, format!("block {b}: {e}")))?;
            if let Some(i) = matrix.iter().position(|v| !v.is_finite()) {
                return Err(err(&host, format!("block {b}: matrix value {i} is {}", matrix[i])));
            }
            if column_start != next_column {
                return Err(err(
                    &host,
                    format!("block {b}: starts at command {column_start}, the blocks before end at {next_column}"),
                ));
            }
            let placement = indices(py, &placement, "placement", outputs, &host)?;
            if placement.len() != rows {
                return Err(err(&host, format!("block {b}: {} placements for {rows} rows", placement.len())));
            }
            compiled.push(Block::new(matrix, rows, columns, column_start, placement)?);
            next_column += columns;
        }
        let widest = compiled.iter().map(|b| b.used.len()).max().unwrap_or(0);
        Ok(Self {
            destination,
            scale_runs,
            reference,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            slope_count,
            command_count: next_column,
            blocks: compiled,
            outputs,
            widest,
            host,
        })
    }

    /// Host slopes the map takes.
    #[getter]
    fn host_slopes(&self) -> usize {
        self.destination.len()
    }

    /// fewha's slope count.
    #[getter]
    fn slope_count(&self) -> usize {
        self.slope_count
    }

    /// fewha's command count the blocks cover.
    #[getter]
    fn command_count(&self) -> usize {
        self.command_count
    }

    /// The host's command count.
    #[getter]
    fn outputs(&self) -> usize {
        self.outputs
    }

    fn __repr__(&self) -> String {
        format!(
            "HostMap({}: {} slopes -> {}, {} commands -> {} in {} blocks)",
            self.host,
            self.destination.len(),
            self.slope_count,
            self.command_count,
            self.outputs,
            self.blocks.len()
        )
    }
}

impl HostMap {
    /// Checks that the map fits a reconstructor of `slopes` slopes and `commands` commands.
    pub fn check(&self, slopes: usize, commands: usize) -> PyResult<()> {
        if (self.slope_count, self.command_count) != (slopes, commands) {
            return Err(err(
                &self.host,
                format!(
                    "the map was made for {} slopes and {} commands, the reconstructor has {slopes} and {commands}",
                    self.slope_count, self.command_count
                ),
            ));
        }
        Ok(())
    }

    /// This map's identity: two maps made apart never share it.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The host's `slopes` as fewha's into `out` (`slope_count` values). Only the measured
    /// slopes are written: with `zero_unmeasured` every other value is set to 0 first, which
    /// a caller that keeps `out` between calls of the same map needs only once.
    pub fn scatter(&self, slopes: &[f64], out: &mut [f32], zero_unmeasured: bool) -> PyResult<()> {
        if slopes.len() != self.destination.len() {
            return Err(err(
                &self.host,
                format!(
                    "gave {} slopes, its sensors' valid subapertures make {}",
                    slopes.len(),
                    self.destination.len()
                ),
            ));
        }
        if zero_unmeasured {
            out.fill(0.0);
        }
        let mut start = 0;
        for &(end, scale) in &self.scale_runs {
            let destination = self.destination.get(start..end).unwrap_or(&[]);
            let values = slopes.get(start..end).unwrap_or(&[]);
            match &self.reference {
                None => {
                    for (&d, &v) in destination.iter().zip(values) {
                        if let Some(o) = out.get_mut(d as usize) {
                            *o = (v * scale) as f32;
                        }
                    }
                }
                Some(reference) => {
                    let reference = reference.get(start..end).unwrap_or(&[]);
                    for ((&d, &v), &r) in destination.iter().zip(values).zip(reference) {
                        if let Some(o) = out.get_mut(d as usize) {
                            *o = ((v - r) * scale) as f32;
                        }
                    }
                }
            }
            start = end;
        }
        Ok(())
    }

    /// The host's commands of fewha's `commands` (`outputs` values).
    pub fn commands(&self, commands: &[f32]) -> Vec<f64> {
        let mut out = vec![0.0; self.outputs];
        let mut gathered = vec![0.0f32; self.widest];
        for block in &self.blocks {
            let x = gathered.get_mut(..block.used.len()).unwrap_or(&mut []);
            for (g, &c) in x.iter_mut().zip(&block.used) {
                *g = commands.get(c as usize).copied().unwrap_or(0.0);
            }
            let rows = block.matrix.chunks_exact(block.used.len().max(1));
            for ((row, &scale), &at) in rows.zip(&block.row_scale).zip(&block.placement) {
                if let Some(o) = out.get_mut(at as usize) {
                    *o = f64::from(row_dot(row, x) * scale);
                }
            }
        }
        out
    }
}

impl Block {
    /// The block of the float32 `rows x columns` `matrix` of commands `column_start..`.
    fn new(matrix: &[f32], rows: usize, columns: usize, column_start: usize, placement: Vec<u32>) -> PyResult<Self> {
        let used: Vec<usize> = (0..columns)
            .filter(|&j| (0..rows).any(|i| matrix.get(i * columns + j).is_some_and(|v| *v != 0.0)))
            .collect();
        let mut quantised = vec![0i16; rows * used.len()];
        let mut row = vec![0.0f32; used.len()];
        let mut row_scale = Vec::with_capacity(rows);
        for (i, q) in quantised.chunks_exact_mut(used.len().max(1)).enumerate() {
            for (r, &j) in row.iter_mut().zip(&used) {
                *r = matrix.get(i * columns + j).copied().unwrap_or(0.0);
            }
            row_scale.push(quantise(&row, q));
        }
        let used = used
            .into_iter()
            .map(|j| u32::try_from(column_start + j))
            .collect::<Result<_, _>>()
            .map_err(|_| PyValueError::new_err("a block's commands lie beyond 2^32"))?;
        Ok(Self { used, matrix: quantised, row_scale, placement })
    }
}

/// `value` as float64 host slopes, read in place when it already is a contiguous float64
/// vector.
pub fn host_slopes<'py>(py: Python<'py>, value: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArray1<'py, f64>> {
    if let Ok(a) = value.extract::<PyReadonlyArray1<'py, f64>>() {
        if a.is_c_contiguous() {
            return Ok(a);
        }
    }
    let numpy = py.import("numpy")?;
    let flat = numpy
        .getattr("ravel")?
        .call1((value,))
        .map_err(|e| PyValueError::new_err(format!("slopes: not an array of numbers ({})", e.value(py))))?;
    array(py, &flat, "float64", "slopes")?.extract().map_err(|e: PyErr| PyValueError::new_err(format!("slopes: {e}")))
}
