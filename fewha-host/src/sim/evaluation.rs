//! Evaluation of the correction: the residual wavefront in each probe direction on a pupil
//! grid finer than the subapertures, piston removed; its RMS in nm; the Strehl ratio by the
//! extended Marechal approximation `S = exp(-(2 pi sigma / lambda)^2)`; long-exposure means
//! over the evaluated steps after the settling time. The uncorrected (seeing-limited) values
//! come from the same samples without the mirrors.

use super::atmosphere::Turbulence;
use super::mirrors::subtract_mirrors;
use super::pupil::PupilGrid;
use fewha_core::config::Dm;

/// The residual RMS (nm, piston removed) of a wavefront sampled on `grid`.
pub fn rms(grid: &PupilGrid, wavefront: &[f32]) -> f64 {
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for (w, m) in wavefront.iter().zip(&grid.mask) {
        if *m {
            let v = *w as f64;
            sum += v;
            sum2 += v * v;
        }
    }
    let n = grid.inside as f64;
    let mean = sum / n;
    (sum2 / n - mean * mean).max(0.0).sqrt()
}

/// Extended Marechal Strehl of an RMS `sigma` (nm) at `wavelength` (m).
pub fn strehl(sigma_nm: f64, wavelength: f64) -> f64 {
    let phase = 2.0 * std::f64::consts::PI * sigma_nm * 1e-9 / wavelength;
    (-phase * phase).exp()
}

/// The wavefront in direction `theta` (radians) from a natural (infinitely far) source, on
/// `grid`: the atmosphere, minus the mirrors when given.
pub fn wavefront(
    grid: &PupilGrid,
    turbulence: &Turbulence,
    theta: [f64; 2],
    mirrors: Option<(&[Dm], &[f32])>,
    out: &mut [f32],
) {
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
    if let Some((dms, commands)) = mirrors {
        let plane = |h: f64| (grid.origin + theta[0] * h, grid.origin + theta[1] * h, grid.step);
        subtract_mirrors(dms, commands, plane, grid.n, out);
    }
}

/// Long-exposure statistics of one probe direction.
#[derive(Clone, Debug, Default)]
pub struct ProbeStatistics {
    /// Sum of the instantaneous Strehl ratios (corrected).
    pub strehl_sum: f64,
    /// Sum of the residual variances (corrected), nm^2.
    pub variance_sum: f64,
    /// Sum of the instantaneous Strehl ratios without correction.
    pub open_strehl_sum: f64,
    /// Sum of the uncorrected variances, nm^2.
    pub open_variance_sum: f64,
    /// Evaluations averaged.
    pub count: usize,
}

impl ProbeStatistics {
    /// Adds one evaluation.
    pub fn add(&mut self, corrected_rms: f64, open_rms: f64, wavelength: f64) {
        self.strehl_sum += strehl(corrected_rms, wavelength);
        self.variance_sum += corrected_rms * corrected_rms;
        self.open_strehl_sum += strehl(open_rms, wavelength);
        self.open_variance_sum += open_rms * open_rms;
        self.count += 1;
    }

    /// Long-exposure Strehl (mean of the instantaneous values).
    pub fn strehl(&self) -> f64 {
        self.strehl_sum / self.count.max(1) as f64
    }

    /// RMS of the residual over the evaluations, nm.
    pub fn rms(&self) -> f64 {
        (self.variance_sum / self.count.max(1) as f64).sqrt()
    }

    /// Uncorrected Strehl.
    pub fn open_strehl(&self) -> f64 {
        self.open_strehl_sum / self.count.max(1) as f64
    }

    /// Uncorrected RMS, nm.
    pub fn open_rms(&self) -> f64 {
        (self.open_variance_sum / self.count.max(1) as f64).sqrt()
    }
}
