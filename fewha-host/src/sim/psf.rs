//! Long-exposure point-spread functions by FFT (the optional check of the Marechal
//! Strehl).
//!
//! The complex pupil field `P exp(2 pi i W / lambda)` of a residual wavefront `W` (nm) on the
//! evaluation grid is zero-padded by [`PADDING`], Fourier transformed, and its intensity
//! accumulated over the evaluated steps. The Strehl ratio is the peak of the mean image over
//! the peak of the diffraction-limited image `(sum P)^2` (tip-tilt residuals blur the long
//! exposure, as they should).

use super::pupil::PupilGrid;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Zero padding of the pupil grid (2: Nyquist sampling of the PSF).
pub const PADDING: usize = 2;

/// The long-exposure PSF of one direction.
#[derive(Clone)]
pub struct Psf {
    n: usize,
    fft: Arc<dyn Fft<f64>>,
    field: Vec<Complex<f64>>,
    column: Vec<Complex<f64>>,
    sum: Vec<f64>,
    count: usize,
    reference_peak: f64,
}

impl std::fmt::Debug for Psf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Psf").field("n", &self.n).field("count", &self.count).finish()
    }
}

impl Psf {
    /// An empty accumulator for wavefronts on `grid`.
    pub fn new(grid: &PupilGrid) -> Self {
        let n = grid.n * PADDING;
        let inside = grid.inside as f64;
        Self {
            n,
            fft: FftPlanner::new().plan_fft_forward(n),
            field: vec![Complex::new(0.0, 0.0); n * n],
            column: vec![Complex::new(0.0, 0.0); n],
            sum: vec![0.0; n * n],
            count: 0,
            reference_peak: inside * inside,
        }
    }

    /// Adds the image of one residual wavefront (nm) at `wavelength` (m).
    pub fn add(&mut self, grid: &PupilGrid, wavefront: &[f32], wavelength: f64) {
        let n = self.n;
        let k = 2.0 * std::f64::consts::PI * 1e-9 / wavelength;
        self.field.fill(Complex::new(0.0, 0.0));
        for i in 0..grid.n {
            for j in 0..grid.n {
                if grid.mask[i * grid.n + j] {
                    self.field[i * n + j] = Complex::from_polar(1.0, k * wavefront[i * grid.n + j] as f64);
                }
            }
        }
        for row in self.field.chunks_exact_mut(n) {
            self.fft.process(row);
        }
        for j in 0..n {
            for i in 0..n {
                self.column[i] = self.field[i * n + j];
            }
            self.fft.process(&mut self.column);
            for i in 0..n {
                self.field[i * n + j] = self.column[i];
            }
        }
        for (s, f) in self.sum.iter_mut().zip(&self.field) {
            *s += f.norm_sqr();
        }
        self.count += 1;
    }

    /// Strehl ratio of the long-exposure image.
    pub fn strehl(&self) -> f64 {
        let peak = self.sum.iter().copied().fold(0.0, f64::max);
        peak / self.count.max(1) as f64 / self.reference_peak
    }

    /// The mean image, centred (zero frequency in the middle), normalised to the
    /// diffraction-limited peak; `n x n` with `n` = [`Psf::size`].
    pub fn image(&self) -> Vec<f32> {
        let n = self.n;
        let norm = self.count.max(1) as f64 * self.reference_peak;
        let mut out = vec![0.0f32; n * n];
        for i in 0..n {
            for j in 0..n {
                out[((i + n / 2) % n) * n + (j + n / 2) % n] = (self.sum[i * n + j] / norm) as f32;
            }
        }
        out
    }

    /// Pixels per side.
    pub fn size(&self) -> usize {
        self.n
    }
}
