//! The fitting error of the error budget: the true turbulence projected optimally onto the
//! mirrors, with no sensor in between.
//!
//! At each evaluated step the mirror commands `c` minimise the residual variance summed over
//! the probe directions, `sum_p || Pi (w_p - H_p c) ||^2`, where `w_p` is the atmosphere's
//! wavefront in probe `p` on the evaluation grid, `H_p` the mirrors' surfaces seen in that
//! direction (the simulation's bilinear influence, [`SurfaceSampling`]) and `Pi` the piston
//! removal over the pupil: the normal equations `sum_p H_p^T Pi H_p c = sum_p H_p^T Pi w_p`
//! are solved by conjugate gradients in f64, warm-started from the previous step's fit.
//! Mirror modes that no probe sees (each mirror's piston, actuators outside every
//! footprint) lie in the null space; CG from a point of the range never leaves it.

use super::evaluation::conjugate_plane;
use super::mirrors::SurfaceSampling;
use super::pupil::PupilGrid;
use fewha_core::config::Dm;
use rayon::prelude::*;

/// CG iterations per fitted step (warm-started).
pub const FIT_ITERATIONS: usize = 40;
/// CG stops earlier once the residual norm falls below this fraction of the right-hand side's.
pub const FIT_TOLERANCE: f64 = 1e-7;

/// The least-squares fit of the mirrors over a set of probe directions.
pub struct MirrorFit {
    /// Per probe, per mirror: the sampling and the mirror's offset in the command vector.
    samplings: Vec<Vec<(SurfaceSampling, usize)>>,
    grid: PupilGrid,
    /// Commands in all (the length of `commands`, which the fit takes out while it runs).
    actuators: usize,
    commands: Vec<f64>,
}

impl MirrorFit {
    /// The fit of `dms` seen from the probe directions `probes` (radians) on `grid`.
    pub fn new(dms: &[Dm], grid: &PupilGrid, probes: &[[f64; 2]]) -> Self {
        let samplings = probes
            .iter()
            .map(|theta| {
                let mut offset = 0;
                let plane = conjugate_plane(grid, *theta);
                dms.iter()
                    .map(|dm| {
                        let (x0, y0, step) = plane(dm.height as f64);
                        let s = (SurfaceSampling::new(dm, x0, y0, step, grid.n, grid.n), offset);
                        offset += dm.len();
                        s
                    })
                    .collect()
            })
            .collect();
        let len = dms.iter().map(|d| d.len()).sum();
        Self { samplings, grid: grid.clone(), actuators: len, commands: vec![0.0; len] }
    }

    /// `Pi v` in place: zero outside the pupil, the mean inside removed.
    fn remove_piston(&self, v: &mut [f64]) {
        let mean = self.grid.mean_inside(v);
        for (x, m) in v.iter_mut().zip(&self.grid.mask) {
            *x = if *m { *x - mean } else { 0.0 };
        }
    }

    /// `sum_p H_p^T Pi f_p`, with `f_p` = `field(p, buffer)` filled per probe.
    fn gather(&self, field: impl Fn(usize, &mut [f64]) + Sync) -> Vec<f64> {
        let n = self.actuators;
        self.samplings
            .par_iter()
            .enumerate()
            .map(|(p, mirrors)| {
                let mut v = vec![0.0; self.grid.n * self.grid.n];
                field(p, &mut v);
                self.remove_piston(&mut v);
                let mut out = vec![0.0; n];
                for (s, offset) in mirrors {
                    s.adjoint(&v, &mut out[*offset..]);
                }
                out
            })
            .reduce(
                || vec![0.0; n],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                    a
                },
            )
    }

    /// `sum_p H_p^T Pi H_p c`.
    fn normal(&self, c: &[f64]) -> Vec<f64> {
        self.gather(|p, v| {
            for (s, offset) in &self.samplings[p] {
                s.apply(&c[*offset..], v);
            }
        })
    }

    /// Fits the mirrors to the atmosphere's wavefronts `waves` (nm, one per probe, on the
    /// grid) and returns the commands (nm), warm-started from the last fit.
    pub fn fit(&mut self, waves: &[Vec<f32>]) -> Vec<f32> {
        let b = self.gather(|p, v| v.iter_mut().zip(&waves[p]).for_each(|(x, w)| *x = *w as f64));
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let b_norm = dot(&b, &b).sqrt();
        let mut c = std::mem::take(&mut self.commands);
        let ac = self.normal(&c);
        let mut r: Vec<f64> = b.iter().zip(&ac).map(|(b, a)| b - a).collect();
        let mut p = r.clone();
        let mut rr = dot(&r, &r);
        for _ in 0..FIT_ITERATIONS {
            if rr.sqrt() <= FIT_TOLERANCE * b_norm || rr == 0.0 {
                break;
            }
            let ap = self.normal(&p);
            let pap = dot(&p, &ap);
            if pap.is_nan() || pap <= 0.0 {
                break;
            }
            let alpha = rr / pap;
            c.iter_mut().zip(&p).for_each(|(c, p)| *c += alpha * p);
            r.iter_mut().zip(&ap).for_each(|(r, a)| *r -= alpha * a);
            let rr_new = dot(&r, &r);
            let beta = rr_new / rr;
            p.iter_mut().zip(&r).for_each(|(p, r)| *p = r + beta * *p);
            rr = rr_new;
        }
        self.commands = c;
        self.commands.iter().map(|c| *c as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::mirrors::add_surface;

    /// The sampling is the f64 twin of `add_surface`, and `adjoint` its exact transpose.
    #[test]
    fn the_sampling_matches_the_surface_and_its_adjoint_is_its_transpose() {
        let dm = Dm::new(0.0, 9, 1.0);
        let (n, step, x0) = (23, 0.37, -4.1);
        let sampling = SurfaceSampling::new(&dm, x0, x0 + 0.2, step, n, n);
        let c: Vec<f64> = (0..dm.len()).map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.3).collect();
        let mut mine = vec![0.0; n * n];
        sampling.apply(&c, &mut mine);
        let cf: Vec<f32> = c.iter().map(|v| *v as f32).collect();
        let mut theirs = vec![0.0f32; n * n];
        add_surface(&dm, &cf, x0, x0 + 0.2, step, n, n, 1.0, &mut theirs);
        for (a, b) in mine.iter().zip(&theirs) {
            assert!((a - *b as f64).abs() < 1e-5, "{a} vs {b}");
        }
        let v: Vec<f64> = (0..n * n).map(|i| ((i * 13 % 7) as f64) - 3.0).collect();
        let mut back = vec![0.0; dm.len()];
        sampling.adjoint(&v, &mut back);
        let lhs: f64 = mine.iter().zip(&v).map(|(a, b)| a * b).sum();
        let rhs: f64 = c.iter().zip(&back).map(|(a, b)| a * b).sum();
        assert!((lhs - rhs).abs() <= 1e-10 * lhs.abs().max(1.0), "{lhs} vs {rhs}");
    }

    /// A wavefront that the mirror can make exactly is fitted exactly (up to piston).
    #[test]
    fn a_wavefront_in_the_mirrors_range_is_fitted_exactly() {
        let grid = PupilGrid::cell_centres(8.0, 0.1, 32);
        let dm = Dm::new(0.0, 9, 1.0);
        let c: Vec<f32> = (0..dm.len()).map(|i| ((i * 29 % 13) as f32 - 6.0) * 10.0).collect();
        let mut wave = vec![0.0f32; grid.n * grid.n];
        add_surface(&dm, &c, grid.origin, grid.origin, grid.step, grid.n, grid.n, 1.0, &mut wave);
        let mut fit = MirrorFit::new(std::slice::from_ref(&dm), &grid, &[[0.0, 0.0]]);
        let mut commands = fit.fit(&[wave.clone()]);
        for _ in 0..5 {
            commands = fit.fit(&[wave.clone()]);
        }
        let mut residual = wave.clone();
        add_surface(&dm, &commands, grid.origin, grid.origin, grid.step, grid.n, grid.n, -1.0, &mut residual);
        let rms = crate::sim::evaluation::residual(&grid, &residual).piston_removed;
        let scale = crate::sim::evaluation::residual(&grid, &wave).piston_removed;
        assert!(rms < 1e-4 * scale, "residual {rms} nm of {scale} nm");
    }
}
