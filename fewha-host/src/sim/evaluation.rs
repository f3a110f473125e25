//! Evaluation of the correction: the residual wavefront in each probe direction on a pupil
//! grid finer than the subapertures, piston removed; its RMS in nm, split into the tip-tilt
//! (the least-squares plane over the pupil) and the rest; the Strehl ratio by the extended
//! Marechal approximation `S = exp(-(2 pi sigma / lambda)^2)` of the piston-removed RMS;
//! long-exposure means over the evaluated steps after the settling time. The uncorrected
//! (seeing-limited) values come from the same samples without the mirrors.

use super::atmosphere::Turbulence;
use super::mirrors::TrueMirrors;
use super::modes::RADIAL_ORDERS;
use super::pupil::PupilGrid;

/// A residual's variance per Zernike radial order, 1 first, nm^2.
pub type OrderVariances = [f64; RADIAL_ORDERS];

/// The RMS of a residual wavefront (nm): piston removed, piston and tip-tilt removed, and of
/// the tip-tilt alone (`tip_tilt^2 + tip_tilt_removed^2 = piston_removed^2`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Residual {
    /// Piston removed.
    pub piston_removed: f64,
    /// Piston and the least-squares plane (tip and tilt) removed.
    pub tip_tilt_removed: f64,
    /// The least-squares plane without its piston.
    pub tip_tilt: f64,
}

/// The [`Residual`] of a wavefront sampled on `grid`: the plane `p + a x + b y` fitted by least
/// squares over the pupil's points (normal equations in f64, `x`, `y` in grid steps from the
/// centre), its piston and its slopes removed.
pub fn residual(grid: &PupilGrid, wavefront: &[f32]) -> Residual {
    let centre = (grid.n as f64 - 1.0) / 2.0;
    // Sums of 1, x, y, xx, xy, yy and of w, wx, wy, ww over the pupil.
    let mut g = [0.0f64; 6];
    let mut m = [0.0f64; 4];
    for (i, (w, inside)) in wavefront.iter().zip(&grid.mask).enumerate() {
        if *inside {
            let (x, y, w) = ((i % grid.n) as f64 - centre, (i / grid.n) as f64 - centre, *w as f64);
            g = [g[0] + 1.0, g[1] + x, g[2] + y, g[3] + x * x, g[4] + x * y, g[5] + y * y];
            m = [m[0] + w, m[1] + w * x, m[2] + w * y, m[3] + w * w];
        }
    }
    let n = g[0].max(1.0);
    let mean = m[0] / n;
    let piston_removed = at_least_zero(m[3] / n - mean * mean);
    let normal = [[g[0], g[1], g[2]], [g[1], g[3], g[4]], [g[2], g[4], g[5]]];
    let fitted =
        solve3(normal, [m[0], m[1], m[2]]).map_or(m[0] * m[0] / n, |c| c[0] * m[0] + c[1] * m[1] + c[2] * m[2]);
    // Between 0 and the piston-removed variance (NaN when that is: f64::min drops NaN).
    let tip_tilt_removed =
        if piston_removed.is_nan() { f64::NAN } else { at_least_zero(((m[3] - fitted) / n).min(piston_removed)) };
    Residual {
        piston_removed: piston_removed.sqrt(),
        tip_tilt_removed: tip_tilt_removed.sqrt(),
        tip_tilt: at_least_zero(piston_removed - tip_tilt_removed).sqrt(),
    }
}

/// `x` clamped below at 0 (rounding can make a variance slightly negative), NaN kept: a
/// wavefront that is not finite has no RMS, not an RMS of 0 (`f64::max` would drop the NaN).
fn at_least_zero(x: f64) -> f64 {
    if x.is_nan() {
        x
    } else {
        x.max(0.0)
    }
}

/// `A c = b` for a symmetric positive definite 3 x 3 `A` by Cramer's rule; `None` when `A` is
/// singular (a pupil of fewer than three non-collinear points).
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.is_nan() || d.abs() <= f64::MIN_POSITIVE {
        return None;
    }
    let column = |k: usize| {
        let mut m = a;
        for (row, v) in m.iter_mut().zip(b) {
            row[k] = v;
        }
        det(m) / d
    };
    Some([column(0), column(1), column(2)])
}

/// Extended Marechal Strehl of an RMS `sigma` (nm) at `wavelength` (m).
pub fn strehl(sigma_nm: f64, wavelength: f64) -> f64 {
    let phase = 2.0 * std::f64::consts::PI * sigma_nm * 1e-9 / wavelength;
    (-phase * phase).exp()
}

/// The atmosphere's wavefront in direction `theta` (radians) from a natural (infinitely far)
/// source, on `grid` (the mirrors' correction: [`correct`]).
pub fn wavefront(grid: &PupilGrid, turbulence: &Turbulence, theta: [f64; 2], out: &mut [f32]) {
    for (l, layer) in turbulence.layers().iter().enumerate() {
        let h = layer.height;
        turbulence.sample_grid(
            l,
            grid.origin + theta[0] * h,
            grid.origin + theta[1] * h,
            grid.step,
            grid.n,
            grid.n,
            out,
            l > 0,
        );
    }
}

/// Subtracts from `wave`, sampled on `grid` in direction `theta`, the surfaces of `mirrors`
/// with the actuator values `drive` ([`TrueMirrors::drive`]) as that direction sees them.
pub fn correct(grid: &PupilGrid, theta: [f64; 2], mirrors: &TrueMirrors, drive: &[f32], wave: &mut [f32]) {
    mirrors.subtract(drive, conjugate_plane(grid, theta), grid.n, wave);
}

/// The evaluation grid seen in direction `theta` in the plane conjugated to height `h`:
/// `(x0, y0, step)` (a natural source: no cone compression).
pub fn conjugate_plane(grid: &PupilGrid, theta: [f64; 2]) -> impl Fn(f64) -> (f64, f64, f64) + '_ {
    move |h: f64| (grid.origin + theta[0] * h, grid.origin + theta[1] * h, grid.step)
}

/// Long-exposure statistics of one probe direction.
#[derive(Clone, Debug, Default)]
pub struct ProbeStatistics {
    /// Sums of the instantaneous Strehl ratios (corrected), one per evaluation wavelength.
    pub strehl_sums: Vec<f64>,
    /// Sums of the residual variances (corrected), nm^2: piston removed, tip-tilt removed,
    /// tip-tilt.
    pub variance_sum: [f64; 3],
    /// Sums of the instantaneous Strehl ratios without correction, per wavelength.
    pub open_strehl_sums: Vec<f64>,
    /// The same sums of the uncorrected variances, nm^2.
    pub open_variance_sum: [f64; 3],
    /// Evaluations averaged.
    pub count: usize,
    /// Sums of the corrected residual's variance per Zernike radial order (1 first), nm^2
    /// ([`super::modes`]).
    pub order_sums: OrderVariances,
    /// The same without correction.
    pub open_order_sums: OrderVariances,
}

/// The squares of a residual's three RMS values, added to `sum`.
fn add_variances(sum: &mut [f64; 3], r: Residual) {
    for (s, v) in sum.iter_mut().zip([r.piston_removed, r.tip_tilt_removed, r.tip_tilt]) {
        *s += v * v;
    }
}

impl ProbeStatistics {
    /// Adds one evaluation at the evaluation wavelengths `wavelengths` (m; the same list at
    /// every call).
    pub fn add(&mut self, corrected: Residual, open: Residual, wavelengths: &[f64]) {
        self.strehl_sums.resize(wavelengths.len(), 0.0);
        self.open_strehl_sums.resize(wavelengths.len(), 0.0);
        for (k, &w) in wavelengths.iter().enumerate() {
            self.strehl_sums[k] += strehl(corrected.piston_removed, w);
            self.open_strehl_sums[k] += strehl(open.piston_removed, w);
        }
        add_variances(&mut self.variance_sum, corrected);
        add_variances(&mut self.open_variance_sum, open);
        self.count += 1;
    }

    /// Adds one evaluation's variances per radial order, corrected and uncorrected (after
    /// [`Self::add`] of the same evaluation).
    pub fn add_orders(&mut self, corrected: &OrderVariances, open: &OrderVariances) {
        for (sums, values) in [(&mut self.order_sums, corrected), (&mut self.open_order_sums, open)] {
            sums.iter_mut().zip(values).for_each(|(s, v)| *s += v);
        }
    }

    /// The RMS per radial order over the evaluations, nm (corrected, uncorrected; 1 first;
    /// empty before the first evaluation).
    pub fn order_rms(&self) -> (Vec<f64>, Vec<f64>) {
        if self.count == 0 {
            return (Vec::new(), Vec::new());
        }
        let n = self.count as f64;
        let rms = |sums: &[f64]| sums.iter().map(|s| (s / n).sqrt()).collect();
        (rms(&self.order_sums), rms(&self.open_order_sums))
    }

    fn mean_rms(&self, sums: &[f64; 3]) -> Residual {
        let rms = |v: f64| (v / self.averaged()).sqrt();
        Residual { piston_removed: rms(sums[0]), tip_tilt_removed: rms(sums[1]), tip_tilt: rms(sums[2]) }
    }

    /// Long-exposure Strehl at the headline (first) wavelength (mean of the instantaneous
    /// values).
    pub fn strehl(&self) -> f64 {
        self.strehl_at(0)
    }

    /// Long-exposure Strehl at evaluation wavelength `k` (NaN before any evaluation: not
    /// measured).
    pub fn strehl_at(&self, k: usize) -> f64 {
        self.strehl_sums.get(k).map_or(f64::NAN, |s| s / self.averaged())
    }

    /// Uncorrected long-exposure Strehl at evaluation wavelength `k`.
    pub fn open_strehl_at(&self, k: usize) -> f64 {
        self.open_strehl_sums.get(k).map_or(f64::NAN, |s| s / self.averaged())
    }

    /// The evaluations averaged, as the divisor of a mean: NaN for none, so that every
    /// figure of a probe that was never evaluated is NaN (not measured), never 0 or 1.
    fn averaged(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.count as f64
        }
    }

    /// RMS of the residual over the evaluations, nm: piston removed, tip-tilt removed,
    /// tip-tilt.
    pub fn residual(&self) -> Residual {
        self.mean_rms(&self.variance_sum)
    }

    /// RMS of the piston-removed residual over the evaluations, nm.
    pub fn rms(&self) -> f64 {
        self.residual().piston_removed
    }

    /// Uncorrected Strehl at the headline wavelength.
    pub fn open_strehl(&self) -> f64 {
        self.open_strehl_at(0)
    }

    /// Uncorrected RMS over the evaluations, nm (the three parts).
    pub fn open_residual(&self) -> Residual {
        self.mean_rms(&self.open_variance_sum)
    }

    /// Uncorrected piston-removed RMS, nm.
    pub fn open_rms(&self) -> f64 {
        self.open_residual().piston_removed
    }
}

/// Radius of the central field whose means MAORY's requirement is stated for, arcsec.
pub const CENTRAL_RADIUS_ARCSEC: f64 = 30.0;

/// Whether a direction (arcsec) lies in the central 1 arcmin diameter, with a little slack
/// so that probes placed at exactly 30" by a computation count.
pub fn in_central_arcmin(direction_arcsec: [f64; 2]) -> bool {
    direction_arcsec[0].hypot(direction_arcsec[1]) <= CENTRAL_RADIUS_ARCSEC * (1.0 + 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wavefront that is not finite has no RMS: NaN, never the 0 that `f64::max` would
    /// make of it (which reported Strehl 1 for an overflowing atmosphere); and a probe never
    /// evaluated has NaN figures, not 0 or 1.
    #[test]
    fn a_wavefront_that_is_not_finite_has_no_rms() {
        let grid = PupilGrid::cell_centres(8.0, 0.0, 16);
        let finite: Vec<f32> = (0..256).map(|i| (i % 7) as f32).collect();
        let r = residual(&grid, &finite);
        assert!(r.piston_removed > 0.0 && r.piston_removed.is_finite());
        for bad in [f32::NAN, f32::INFINITY] {
            let mut w = finite.clone();
            w.iter_mut().for_each(|v| *v = bad);
            let r = residual(&grid, &w);
            assert!(r.piston_removed.is_nan() && r.tip_tilt.is_nan() && r.tip_tilt_removed.is_nan(), "{bad}: {r:?}");
        }
        let never = ProbeStatistics::default();
        assert!(never.strehl().is_nan() && never.rms().is_nan() && never.open_strehl().is_nan());
    }
}
