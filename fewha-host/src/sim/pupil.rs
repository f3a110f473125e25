//! The simulation's own pupil geometry (kept apart from the core's, so that each can catch
//! the other's mistakes): regular sample grids over the aperture and the annular mask.

/// A square grid of `n x n` points with spacing `step`, centred on the axis, over the
/// telescope aperture; `mask` marks the points inside the annulus.
#[derive(Clone, Debug)]
pub struct PupilGrid {
    /// Points per side.
    pub n: usize,
    /// Spacing, metres.
    pub step: f64,
    /// Coordinate of the first point (both axes), metres.
    pub origin: f64,
    /// Row-major: inside the annular pupil.
    pub mask: Vec<bool>,
    /// Number of points inside.
    pub inside: usize,
}

impl PupilGrid {
    /// `n` points across `diameter`, at the centres of `n x n` equal cells.
    pub fn cell_centres(diameter: f64, obstruction: f64, n: usize) -> Self {
        let step = diameter / n as f64;
        Self::new(diameter, obstruction, n, step, -diameter / 2.0 + step / 2.0)
    }

    fn new(diameter: f64, obstruction: f64, n: usize, step: f64, origin: f64) -> Self {
        let outer = diameter / 2.0;
        let inner = obstruction * diameter / 2.0;
        let mut mask = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let (x, y) = (origin + j as f64 * step, origin + i as f64 * step);
                let r = (x * x + y * y).sqrt();
                mask.push(r <= outer && r >= inner);
            }
        }
        let inside = mask.iter().filter(|m| **m).count();
        Self { n, step, origin, mask, inside }
    }
}

impl PupilGrid {
    /// The mean of `values` (one per grid point) over the points inside the pupil, in grid
    /// order (0 for a pupil without points).
    pub fn mean_inside<T: Copy + Into<f64>>(&self, values: &[T]) -> f64 {
        let sum: f64 = values.iter().zip(&self.mask).filter(|(_, m)| **m).map(|(v, _)| (*v).into()).sum();
        sum / self.inside.max(1) as f64
    }

    /// The mean of `x^2` over the points inside (that of `y^2` is the same), m^2: a tilt of
    /// `theta` rad along x has the RMS `theta sqrt(mean x^2)` over the pupil
    /// (`D^2 (1 + obstruction^2) / 16` for the continuous annulus).
    pub fn mean_square_coordinate(&self) -> f64 {
        let x = |k: usize| self.origin + (k % self.n) as f64 * self.step;
        let sum: f64 = self.mask.iter().enumerate().filter(|(_, m)| **m).map(|(k, _)| x(k) * x(k)).sum();
        sum / self.inside.max(1) as f64
    }

    /// The RMS tip-tilt jitter per axis, radians, of a tip-tilt residual of `rms_nm` over this
    /// pupil (the least-squares plane's RMS: `theta_x^2 + theta_y^2 = rms^2 / mean x^2`, and
    /// the per-axis value is their mean's square root).
    pub fn jitter_per_axis(&self, rms_nm: f64) -> f64 {
        rms_nm * 1e-9 / (2.0 * self.mean_square_coordinate()).sqrt()
    }
}

/// Whether the point (x, y) is inside the annulus.
pub fn in_annulus(x: f64, y: f64, diameter: f64, obstruction: f64) -> bool {
    let r = (x * x + y * y).sqrt();
    r <= diameter / 2.0 && r >= obstruction * diameter / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sampled annulus's mean x^2 is the continuous one's, D^2 (1 + e^2) / 16, to 1 %; a
    /// tilt of theta along x, as a residual RMS, is a jitter of theta / sqrt(2) per axis.
    #[test]
    fn jitter_of_a_tilt() {
        let (d, e) = (8.0, 0.14);
        let grid = PupilGrid::cell_centres(d, e, 64);
        let continuous = d * d * (1.0 + e * e) / 16.0;
        assert!((grid.mean_square_coordinate() / continuous - 1.0).abs() < 0.01);
        let theta = 5e-8;
        let tilt: Vec<f64> = (0..64 * 64).map(|k| theta * (grid.origin + (k % 64) as f64 * grid.step) * 1e9).collect();
        let rms = grid.mean_inside(&tilt.iter().map(|v| v * v).collect::<Vec<_>>()).sqrt();
        let jitter = grid.jitter_per_axis(rms);
        assert!((jitter / (theta / 2f64.sqrt()) - 1.0).abs() < 1e-9, "{jitter}");
    }
}
