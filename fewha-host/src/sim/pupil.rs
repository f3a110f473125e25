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
}

/// Whether the point (x, y) is inside the annulus.
pub fn in_annulus(x: f64, y: f64, diameter: f64, obstruction: f64) -> bool {
    let r = (x * x + y * y).sqrt();
    r <= diameter / 2.0 && r >= obstruction * diameter / 2.0
}
