//! Deformable mirrors in the simulation: bilinear influence on the actuator grid (the
//! surface is the bilinear interpolant of the commands, falling to zero one pitch beyond the
//! edge actuators), conjugated at the mirror's height and seen through the cone of a laser
//! guide star. Commands and surfaces are nanometres of optical path.

use fewha_core::config::Dm;

/// Per-axis bilinear sampling weights of one mirror at a regular line of points.
struct AxisWeights {
    index: Vec<usize>,
    w0: Vec<f64>,
    w1: Vec<f64>,
}

impl AxisWeights {
    /// Weights of points `x0 + j step` (j < count) on an axis of `n` actuators of `pitch`,
    /// centred; outside the influence both weights are zero.
    fn new(n: usize, pitch: f64, x0: f64, step: f64, count: usize) -> Self {
        let mut a = AxisWeights { index: vec![0; count], w0: vec![0.0; count], w1: vec![0.0; count] };
        let half = (n as f64 - 1.0) / 2.0;
        for j in 0..count {
            let pos = (x0 + j as f64 * step) / pitch + half;
            let i = pos.floor();
            let f = pos - i;
            let i = i as i64;
            // Contributions of actuators i and i + 1, each only if it exists.
            let (mut idx, mut w0, mut w1) = (0usize, 0.0, 0.0);
            if i >= 0 && (i as usize) < n {
                idx = i as usize;
                w0 = 1.0 - f;
            }
            if i + 1 >= 0 && ((i + 1) as usize) < n {
                if w0 == 0.0 {
                    // Only actuator i + 1: store it as the first point.
                    idx = (i + 1) as usize;
                    w0 = f;
                } else {
                    w1 = f;
                }
            }
            a.index[j] = idx;
            a.w0[j] = w0;
            a.w1[j] = w1;
        }
        a
    }
}

/// Adds (`sign = 1`) or subtracts (`sign = -1`) the surface of `dm` with `commands`, sampled at
/// the grid `(x0 + j step, y0 + i step)` (nx x ny, row-major, in the mirror's conjugate plane),
/// to `out`.
#[allow(clippy::too_many_arguments)]
pub fn add_surface(
    dm: &Dm,
    commands: &[f32],
    x0: f64,
    y0: f64,
    step: f64,
    nx: usize,
    ny: usize,
    sign: f64,
    out: &mut [f32],
) {
    let n = dm.actuators as usize;
    let pitch = dm.pitch as f64;
    let ax = AxisWeights::new(n, pitch, x0, step, nx);
    let ay = AxisWeights::new(n, pitch, y0, step, ny);
    let value = |r: usize, c: usize| commands[r * n + c] as f64;
    for i in 0..ny {
        let (r, a0, a1) = (ay.index[i], ay.w0[i], ay.w1[i]);
        if a0 == 0.0 && a1 == 0.0 {
            continue;
        }
        let row = &mut out[i * nx..(i + 1) * nx];
        for (j, o) in row.iter_mut().enumerate() {
            let (c, b0, b1) = (ax.index[j], ax.w0[j], ax.w1[j]);
            if b0 == 0.0 && b1 == 0.0 {
                continue;
            }
            let mut v = a0 * b0 * value(r, c);
            if b1 != 0.0 {
                v += a0 * b1 * value(r, c + 1);
            }
            if a1 != 0.0 {
                v += a1 * b0 * value(r + 1, c);
                if b1 != 0.0 {
                    v += a1 * b1 * value(r + 1, c + 1);
                }
            }
            *o += (sign * v) as f32;
        }
    }
}

/// Subtracts the surfaces of all mirrors (`commands` concatenated in mirror order) from the
/// `n x n` grid `out`; `grid(h)` gives the grid's `(x0, y0, step)` in the plane conjugated to
/// height `h` (direction offset and cone compression included).
pub fn subtract_mirrors(
    dms: &[Dm],
    commands: &[f32],
    grid: impl Fn(f64) -> (f64, f64, f64),
    n: usize,
    out: &mut [f32],
) {
    let mut offset = 0;
    for dm in dms {
        let (x0, y0, step) = grid(dm.height as f64);
        add_surface(dm, &commands[offset..offset + dm.len()], x0, y0, step, n, n, -1.0, out);
        offset += dm.len();
    }
}

/// One mirror's surface sampled at an `nx x ny` grid, as a linear map from its commands (f64),
/// with its exact transpose: the least-squares fit of the error budget
/// ([`super::fitting`]) works with both. The same bilinear influence as [`add_surface`].
pub struct SurfaceSampling {
    actuators: usize,
    x: AxisWeights,
    y: AxisWeights,
}

impl SurfaceSampling {
    /// `dm` sampled at `(x0 + j step, y0 + i step)`, `j < nx`, `i < ny`.
    pub fn new(dm: &Dm, x0: f64, y0: f64, step: f64, nx: usize, ny: usize) -> Self {
        let n = dm.actuators as usize;
        let pitch = dm.pitch as f64;
        Self { actuators: n, x: AxisWeights::new(n, pitch, x0, step, nx), y: AxisWeights::new(n, pitch, y0, step, ny) }
    }

    /// Calls `f(sample, actuator, weight)` for every non-zero influence weight.
    fn for_each_weight(&self, mut f: impl FnMut(usize, usize, f64)) {
        let (n, nx) = (self.actuators, self.x.index.len());
        for i in 0..self.y.index.len() {
            let (r, a0, a1) = (self.y.index[i], self.y.w0[i], self.y.w1[i]);
            for j in 0..nx {
                let (c, b0, b1) = (self.x.index[j], self.x.w0[j], self.x.w1[j]);
                let sample = i * nx + j;
                for (row, a) in [(r, a0), (r + 1, a1)] {
                    for (col, b) in [(c, b0), (c + 1, b1)] {
                        if a != 0.0 && b != 0.0 {
                            f(sample, row * n + col, a * b);
                        }
                    }
                }
            }
        }
    }

    /// `out[sample] += surface(commands)[sample]`.
    pub fn apply(&self, commands: &[f64], out: &mut [f64]) {
        self.for_each_weight(|s, a, w| out[s] += w * commands[a]);
    }

    /// The transpose: `commands[actuator] += sum over samples of weight * values[sample]`.
    pub fn adjoint(&self, values: &[f64], commands: &mut [f64]) {
        self.for_each_weight(|s, a, w| commands[a] += w * values[s]);
    }
}
