//! Deformable mirrors in the simulation: bilinear influence on the actuator grid (the
//! surface is the bilinear interpolant of the commands, falling to zero one pitch beyond the
//! edge actuators; the reconstructor's model) or Gaussian influence functions of a given
//! coupling, driven through a least-squares map from the reconstructor's bilinear commands
//! ([`TrueMirrors`]); conjugated at the mirror's height and seen through the cone of a laser
//! guide star. Commands and surfaces are nanometres of optical path (docs/simulation.md,
//! "Mirror influence functions").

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

/// The influence functions of the simulated (true) mirrors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Influence {
    /// Bilinear, the reconstructor's own model ([`add_surface`]).
    Bilinear,
    /// Separable Gaussian `c^(dx^2 + dy^2)` (`dx`, `dy` the distances in pitches): `coupling`
    /// `c` is the influence's value at the neighbouring actuator, `exp(-(x / w)^2)` with
    /// `w = pitch / sqrt(-ln c)` ([`gaussian_width`]); cut where it falls below
    /// [`GAUSSIAN_CUT`].
    Gaussian {
        /// The value at one pitch, in (0, [`MAX_COUPLING`]].
        coupling: f64,
    },
}

/// Where a Gaussian influence function is cut (relative to its peak).
pub const GAUSSIAN_CUT: f64 = 1e-4;
/// The largest coupling the Gaussian model takes (its support, cut at [`GAUSSIAN_CUT`], is
/// then 6 pitches each side).
pub const MAX_COUPLING: f64 = 0.75;

/// The `1/e` half-width `w` of a Gaussian influence `exp(-(x / w)^2)` whose value at one
/// `pitch` is `coupling`.
pub fn gaussian_width(pitch: f64, coupling: f64) -> f64 {
    pitch / (-coupling.ln()).sqrt()
}

/// Actuators each side of a point that a Gaussian influence of `coupling` reaches.
fn gaussian_reach(coupling: f64) -> usize {
    (GAUSSIAN_CUT.ln() / coupling.ln()).sqrt().ceil() as usize
}

/// Per-axis Gaussian sampling weights of one mirror at a regular line of points: point `j`
/// takes actuators `first[j] ..` with the `taps` weights of row `j` (0 past the edge).
struct GaussianAxis {
    taps: usize,
    first: Vec<usize>,
    weights: Vec<f64>,
}

impl GaussianAxis {
    fn new(n: usize, pitch: f64, coupling: f64, x0: f64, step: f64, count: usize) -> Self {
        let reach = gaussian_reach(coupling) as i64;
        let taps = 2 * reach as usize + 1;
        let (mut first, mut weights) = (vec![0usize; count], vec![0.0; count * taps]);
        let half = (n as f64 - 1.0) / 2.0;
        for j in 0..count {
            let pos = (x0 + j as f64 * step) / pitch + half;
            let lo = (pos - reach as f64).ceil().max(0.0) as i64;
            first[j] = lo as usize;
            for t in 0..taps {
                let k = lo + t as i64;
                let d = pos - k as f64;
                if k < n as i64 && d.abs() <= reach as f64 {
                    weights[j * taps + t] = coupling.powf(d * d);
                }
            }
        }
        Self { taps, first, weights }
    }

    /// `(actuator, weight)` of point `j`.
    fn of(&self, j: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let w = &self.weights[j * self.taps..(j + 1) * self.taps];
        w.iter().enumerate().filter(|(_, w)| **w != 0.0).map(move |(t, w)| (self.first[j] + t, *w))
    }
}

/// Adds `sign` times the Gaussian surface of `dm` with actuator values `drive` (f64, the
/// mirror's own commands) on the grid of [`add_surface`]: separable, rows then columns.
#[allow(clippy::too_many_arguments)]
fn add_gaussian_surface(
    dm: &Dm,
    coupling: f64,
    drive: &[f64],
    (x0, y0, step): (f64, f64, f64),
    nx: usize,
    ny: usize,
    sign: f64,
    out: &mut [f32],
) {
    let n = dm.actuators as usize;
    let pitch = dm.pitch as f64;
    let ax = GaussianAxis::new(n, pitch, coupling, x0, step, nx);
    let ay = GaussianAxis::new(n, pitch, coupling, y0, step, ny);
    // rows[r][j]: actuator row r sampled at column j.
    let mut rows = vec![0.0f64; n * nx];
    for r in 0..n {
        let (values, row) = (&drive[r * n..(r + 1) * n], &mut rows[r * nx..(r + 1) * nx]);
        for (j, v) in row.iter_mut().enumerate() {
            *v = ax.of(j).map(|(c, w)| w * values[c]).sum();
        }
    }
    for i in 0..ny {
        let line = &mut out[i * nx..(i + 1) * nx];
        for (r, w) in ay.of(i) {
            let row = &rows[r * nx..(r + 1) * nx];
            for (o, v) in line.iter_mut().zip(row) {
                *o += (sign * w * v) as f32;
            }
        }
    }
}

/// The simulated mirrors: the reconstructor's mirrors (heights, grids, pitches) with the true
/// [`Influence`]. The reconstructor's commands are for its bilinear model; [`Self::drive`]
/// turns them into the true actuators' values, as a real system's fitting step targets its
/// mirrors' influence: for Gaussian mirrors, per axis the least-squares map `F` from the
/// bilinear to the Gaussian influence over the mirror's span (one pitch beyond the edge
/// actuators), computed once, and `drive = F A F^T` for the commands `A` (n x n, rows along y).
pub struct TrueMirrors {
    dms: Vec<Dm>,
    influence: Influence,
    /// Per mirror, `F` (n x n, row-major) for Gaussian mirrors.
    fits: Vec<Vec<f64>>,
}

impl TrueMirrors {
    /// `dms` with `influence`.
    pub fn new(dms: &[Dm], influence: Influence) -> Self {
        let fits = match influence {
            Influence::Bilinear => Vec::new(),
            Influence::Gaussian { coupling } => dms.iter().map(|dm| bilinear_to_gaussian(dm, coupling)).collect(),
        };
        Self { dms: dms.to_vec(), influence, fits }
    }

    /// The mirrors.
    pub fn dms(&self) -> &[Dm] {
        &self.dms
    }

    /// The true actuators' values for the reconstructor's `commands` (all mirrors in order),
    /// into `drive` (the same length): a copy for bilinear mirrors.
    pub fn drive(&self, commands: &[f32], drive: &mut [f32]) {
        if self.fits.is_empty() {
            drive.copy_from_slice(commands);
            return;
        }
        let mut offset = 0;
        for (dm, fit) in self.dms.iter().zip(&self.fits) {
            let n = dm.actuators as usize;
            let a = &commands[offset..offset + n * n];
            // t = A F^T, then drive = F t.
            let mut t = vec![0.0f64; n * n];
            for r in 0..n {
                for c in 0..n {
                    t[r * n + c] = (0..n).map(|k| f64::from(a[r * n + k]) * fit[c * n + k]).sum();
                }
            }
            for r in 0..n {
                for c in 0..n {
                    drive[offset + r * n + c] = (0..n).map(|k| fit[r * n + k] * t[k * n + c]).sum::<f64>() as f32;
                }
            }
            offset += n * n;
        }
    }

    /// Subtracts the mirrors' surfaces with the actuator values `drive` ([`Self::drive`]) from
    /// the `n x n` grid `out`; `grid(h)` as in [`subtract_mirrors`].
    pub fn subtract(&self, drive: &[f32], grid: impl Fn(f64) -> (f64, f64, f64), n: usize, out: &mut [f32]) {
        let Influence::Gaussian { coupling } = self.influence else {
            subtract_mirrors(&self.dms, drive, grid, n, out);
            return;
        };
        let mut offset = 0;
        for dm in &self.dms {
            let values: Vec<f64> = drive[offset..offset + dm.len()].iter().map(|v| f64::from(*v)).collect();
            add_gaussian_surface(dm, coupling, &values, grid(dm.height as f64), n, n, -1.0, out);
            offset += dm.len();
        }
    }
}

/// The per-axis least-squares map from `dm`'s bilinear influence to its Gaussian one:
/// `F = argmin |G F - B|^2` over points a sixteenth of a pitch apart across the span, `G`
/// and `B` the Gaussian and bilinear influences of every actuator at the points (n x n,
/// row-major; `F[k][j]` the Gaussian actuator k's value for a unit bilinear command j).
fn bilinear_to_gaussian(dm: &Dm, coupling: f64) -> Vec<f64> {
    let n = dm.actuators as usize;
    let pitch = dm.pitch as f64;
    let half_span = ((n as f64 - 1.0) / 2.0 + 1.0) * pitch;
    let step = pitch / 16.0;
    let count = (2.0 * half_span / step).round() as usize + 1;
    let gaussian = GaussianAxis::new(n, pitch, coupling, -half_span, step, count);
    let bilinear = AxisWeights::new(n, pitch, -half_span, step, count);
    // Normal equations G^T G F = G^T B.
    let (mut gram, mut rhs) = (vec![0.0f64; n * n], vec![0.0f64; n * n]);
    for j in 0..count {
        let g: Vec<(usize, f64)> = gaussian.of(j).collect();
        let mut b = [(bilinear.index[j], bilinear.w0[j]), (bilinear.index[j] + 1, bilinear.w1[j])];
        if b[1].1 == 0.0 {
            b[1] = (0, 0.0);
        }
        for &(k, gk) in &g {
            for &(l, gl) in &g {
                gram[k * n + l] += gk * gl;
            }
            for &(l, bl) in b.iter().filter(|(_, w)| *w != 0.0) {
                rhs[k * n + l] += gk * bl;
            }
        }
    }
    cholesky_solve(&mut gram, n, &mut rhs);
    rhs
}

/// Solves `A X = B` in place (`b` becomes X) for a symmetric positive-definite `a` (n x n,
/// row-major; overwritten by its Cholesky factor) and `b` with n columns.
fn cholesky_solve(a: &mut [f64], n: usize, b: &mut [f64]) {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        let d = d.max(f64::MIN_POSITIVE).sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for c in 0..n {
        // L y = b, then L^T x = y, column c of b.
        for i in 0..n {
            let mut s = b[i * n + c];
            for k in 0..i {
                s -= a[i * n + k] * b[k * n + c];
            }
            b[i * n + c] = s / a[i * n + i];
        }
        for i in (0..n).rev() {
            let mut s = b[i * n + c];
            for k in i + 1..n {
                s -= a[k * n + i] * b[k * n + c];
            }
            b[i * n + c] = s / a[i * n + i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn dm(n: u32, pitch: f32) -> Dm {
        Dm { height: 0.0, actuators: n, pitch }
    }

    /// A Gaussian mirror's single poke: 1 at the actuator, the coupling one pitch away along
    /// an axis, its square on the diagonal, width `pitch / sqrt(-ln c)`.
    #[test]
    fn gaussian_coupling() {
        let (n, pitch, coupling) = (9usize, 0.5f64, 0.2);
        let mirror = TrueMirrors::new(&[dm(n as u32, pitch as f32)], Influence::Gaussian { coupling });
        let mut drive = vec![0.0f32; n * n];
        drive[4 * n + 4] = 1.0;
        // Sampled at the actuators themselves.
        let x0 = -4.0 * pitch;
        let mut surface = vec![0.0f32; n * n];
        mirror.subtract(&drive, |_| (x0, x0, pitch), n, &mut surface);
        let at = |r: usize, c: usize| -f64::from(surface[r * n + c]);
        assert_relative_eq!(at(4, 4), 1.0, max_relative = 1e-6);
        for (r, c) in [(4, 5), (4, 3), (3, 4), (5, 4)] {
            assert_relative_eq!(at(r, c), coupling, max_relative = 1e-6);
        }
        assert_relative_eq!(at(5, 5), coupling * coupling, max_relative = 1e-6);
        let w = gaussian_width(pitch, coupling);
        assert_relative_eq!((-(pitch / w).powi(2)).exp(), coupling, max_relative = 1e-12);
        assert_eq!(gaussian_reach(0.2), 3);
    }

    /// The fitted drive makes the Gaussian mirror follow the bilinear shape: a tilt and a
    /// smooth shape to 1 %, over the actuators' span; a bilinear mirror's drive is the
    /// commands themselves.
    #[test]
    fn fitted_drive_follows_the_bilinear_shape() {
        let (n, pitch) = (17usize, 0.5f32);
        let mirrors = [dm(n as u32, pitch)];
        let gaussian = TrueMirrors::new(&mirrors, Influence::Gaussian { coupling: 0.2 });
        let bilinear = TrueMirrors::new(&mirrors, Influence::Bilinear);
        let half = (n as f64 - 1.0) / 2.0;
        type Shape = Box<dyn Fn(f64, f64) -> f64>;
        let shapes: [(&str, Shape); 2] =
            [("tilt", Box::new(|x, _| x)), ("smooth", Box::new(|x, y| (0.4 * x).sin() * (0.3 * y + 0.5).cos() * 3.0))];
        for (name, f) in shapes {
            let commands: Vec<f32> =
                (0..n * n).map(|k| f((k % n) as f64 - half, (k / n) as f64 - half) as f32).collect();
            let mut drive = vec![0.0f32; n * n];
            bilinear.drive(&commands, &mut drive);
            assert_eq!(drive, commands);
            gaussian.drive(&commands, &mut drive);
            // Sampled four times per pitch inside the outer actuators.
            let (m, step) = (4 * (n - 3) + 1, f64::from(pitch) / 4.0);
            let x0 = -(half - 1.0) * f64::from(pitch);
            let (mut g, mut b) = (vec![0.0f32; m * m], vec![0.0f32; m * m]);
            gaussian.subtract(&drive, |_| (x0, x0, step), m, &mut g);
            bilinear.subtract(&commands, |_| (x0, x0, step), m, &mut b);
            let diff: f64 = g.iter().zip(&b).map(|(g, b)| f64::from(g - b).powi(2)).sum::<f64>().sqrt();
            let norm: f64 = b.iter().map(|b| f64::from(*b).powi(2)).sum::<f64>().sqrt();
            assert!(diff / norm < 0.01, "{name}: relative difference {}", diff / norm);
        }
    }
}
