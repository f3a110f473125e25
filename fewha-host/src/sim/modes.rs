//! The residual's modal spectrum: its variance per Zernike radial order (docs/simulation.md,
//! "The modal spectrum").
//!
//! The Zernike polynomials up to [`RADIAL_ORDERS`] are sampled on the evaluation pupil and
//! orthonormalised over its points (modified Gram-Schmidt in f64, piston first), so that on
//! the annular, discrete pupil each mode's coefficient is an exact projection and the modes'
//! variances add up: the modes are the annular pupil's Zernike-like modes, each labelled by
//! the radial order of the polynomial it starts from. What the orders do not hold (the
//! residual beyond order [`RADIAL_ORDERS`]) is the piston-removed variance less their sum.
//! A grid finer than [`MAX_POINTS_ACROSS`] is read every few points: the orders are smooth,
//! and what lies beyond them adds to each mode only its variance over the points read.

use super::pupil::PupilGrid;

/// The highest Zernike radial order of the spectrum (90 modes besides the piston).
pub const RADIAL_ORDERS: usize = 12;

/// The most grid points across the modes are sampled on.
pub const MAX_POINTS_ACROSS: usize = 64;

/// The orthonormal modes of one pupil grid.
#[derive(Clone, Debug)]
pub struct ModalBasis {
    /// Each mode's radial order (1 to [`RADIAL_ORDERS`]).
    orders: Vec<usize>,
    /// `orders.len()` rows of the pupil's inside points, each of mean square 1 over them.
    values: Vec<f64>,
    /// The grid index of each inside point.
    points: Vec<usize>,
}

/// The Zernike polynomial `(n, m)` (`|m| <= n`, `n - |m|` even; cos for `m >= 0`, sin
/// below) at polar `(rho, theta)`, unnormalised.
fn zernike(n: usize, m: i64, rho: f64, theta: f64) -> f64 {
    let k = m.unsigned_abs() as usize;
    let mut radial = 0.0;
    for s in 0..=(n - k) / 2 {
        let sign = if s % 2 == 0 { 1.0 } else { -1.0 };
        let c = factorial(n - s) / (factorial(s) * factorial((n + k) / 2 - s) * factorial((n - k) / 2 - s));
        radial += sign * c * rho.powi((n - 2 * s) as i32);
    }
    let angular = if m > 0 {
        (k as f64 * theta).cos()
    } else if m < 0 {
        (k as f64 * theta).sin()
    } else {
        1.0
    };
    radial * angular
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|v| v as f64).product()
}

impl ModalBasis {
    /// The modes of `grid`'s pupil (of radius `radius` m), orders 1 to `orders`.
    pub fn new(grid: &PupilGrid, radius: f64, orders: usize) -> Self {
        let stride = grid.n.div_ceil(MAX_POINTS_ACROSS).max(1);
        let points: Vec<usize> = (0..grid.n * grid.n)
            .filter(|&i| (i % grid.n).is_multiple_of(stride) && (i / grid.n).is_multiple_of(stride))
            .filter(|&i| grid.mask.get(i).copied().unwrap_or(false))
            .collect();
        let polar: Vec<(f64, f64)> = points
            .iter()
            .map(|&i| {
                let x = grid.origin + (i % grid.n) as f64 * grid.step;
                let y = grid.origin + (i / grid.n) as f64 * grid.step;
                (x.hypot(y) / radius, y.atan2(x))
            })
            .collect();
        let count = points.len().max(1) as f64;
        let mut accepted: Vec<Vec<f64>> = Vec::new();
        let mut labels = Vec::new();
        for n in 0..=orders {
            for m in (-(n as i64)..=n as i64).step_by(2) {
                let mut v: Vec<f64> = polar.iter().map(|&(r, t)| zernike(n, m, r, t)).collect();
                for u in &accepted {
                    let dot = v.iter().zip(u).map(|(a, b)| a * b).sum::<f64>() / count;
                    v.iter_mut().zip(u).for_each(|(a, b)| *a -= dot * b);
                }
                let norm = (v.iter().map(|a| a * a).sum::<f64>() / count).sqrt();
                // A mode the discrete pupil cannot tell from the ones before is left out.
                if norm > 1e-9 {
                    v.iter_mut().for_each(|a| *a /= norm);
                    accepted.push(v);
                    labels.push(n);
                }
            }
        }
        // The piston (order 0) only orthogonalises the rest.
        let keep: Vec<usize> = (0..labels.len()).filter(|&k| labels[k] > 0).collect();
        let orders_of = keep.iter().map(|&k| labels[k]).collect();
        let values = keep.iter().flat_map(|&k| accepted[k].iter().copied()).collect();
        Self { orders: orders_of, values, points }
    }

    /// The highest radial order held.
    pub fn radial_orders(&self) -> usize {
        self.orders.iter().copied().max().unwrap_or(0)
    }

    /// Adds each radial order's variance of `wavefront` (nm^2, on the grid) to `sums` (one
    /// per order, 1 first); a wavefront that is not finite adds NaN.
    pub fn add_order_variances(&self, wavefront: &[f32], sums: &mut [f64]) {
        let count = self.points.len().max(1) as f64;
        for (row, &order) in self.values.chunks_exact(self.points.len().max(1)).zip(&self.orders) {
            let c = row
                .iter()
                .zip(&self.points)
                .map(|(z, &i)| z * f64::from(wavefront.get(i).copied().unwrap_or(f32::NAN)))
                .sum::<f64>()
                / count;
            if let Some(s) = sums.get_mut(order - 1) {
                *s += c * c;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> PupilGrid {
        PupilGrid::cell_centres(8.0, 0.14, 64)
    }

    /// A wavefront of one radial order comes back in that order, whole; a sum of orders in
    /// each; the orders never hold more than the piston-removed variance.
    #[test]
    fn a_mode_comes_back_in_its_order() {
        let g = grid();
        let basis = ModalBasis::new(&g, 4.0, RADIAL_ORDERS);
        assert_eq!(basis.radial_orders(), RADIAL_ORDERS);
        assert_eq!(basis.orders.len(), (RADIAL_ORDERS + 1) * (RADIAL_ORDERS + 2) / 2 - 1);
        let wave = |f: &dyn Fn(f64, f64) -> f64| -> Vec<f32> {
            (0..g.n * g.n)
                .map(|i| {
                    let (x, y) = (g.origin + (i % g.n) as f64 * g.step, g.origin + (i / g.n) as f64 * g.step);
                    f(x / 4.0, y / 4.0) as f32
                })
                .collect()
        };
        // A tilt of 100 nm peak over the radius, plus a constant: order 1 only.
        let tilt = wave(&|x, _| 7.0 + 100.0 * x);
        let mut sums = vec![0.0; RADIAL_ORDERS];
        basis.add_order_variances(&tilt, &mut sums);
        let piston_removed = crate::sim::evaluation::residual(&g, &tilt).piston_removed.powi(2);
        approx::assert_relative_eq!(sums[0], piston_removed, max_relative = 1e-6);
        assert!(sums[1..].iter().all(|&s| s < 1e-9 * piston_removed), "{sums:?}");
        // Focus and coma: orders 2 and 3 (on the annulus coma has a tilt part, which order 1
        // takes), and nothing beyond.
        let mixed = wave(&|x, y| 50.0 * (2.0 * (x * x + y * y) - 1.0) + 30.0 * (3.0 * (x * x + y * y) - 2.0) * x);
        let mut sums = vec![0.0; RADIAL_ORDERS];
        basis.add_order_variances(&mixed, &mut sums);
        let total = crate::sim::evaluation::residual(&g, &mixed).piston_removed.powi(2);
        assert!(sums[1] > 0.5 * total && sums[2] > 0.05 * total, "{sums:?}");
        approx::assert_relative_eq!(sums.iter().sum::<f64>(), total, max_relative = 1e-6);
        // A wavefront beyond the orders: the orders hold less than its variance.
        let fine = wave(&|x, y| 10.0 * (40.0 * x).sin() * (37.0 * y).cos());
        let mut sums = vec![0.0; RADIAL_ORDERS];
        basis.add_order_variances(&fine, &mut sums);
        let total = crate::sim::evaluation::residual(&g, &fine).piston_removed.powi(2);
        assert!(sums.iter().sum::<f64>() < 0.5 * total);
    }
}
