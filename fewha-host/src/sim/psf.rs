//! Long-exposure point-spread functions by FFT, and the figures AO people read off them:
//! Strehl ratio (peak against the diffraction-limited peak), FWHM and encircled energy.
//!
//! The complex pupil field `P exp(2 pi i W / lambda)` of a residual wavefront `W` (nm) on the
//! evaluation grid is zero-padded by [`PADDING`], Fourier transformed, and its intensity
//! accumulated over the evaluated steps. Pixels are `lambda / (PADDING D)` on the sky. The
//! image is normalised to unit sum (each pixel the fraction of the light it receives; the
//! sum is exactly the pupil's energy by Parseval), so the diffraction-limited image's peak is
//! `inside / N^2` for `inside` pupil points on an `N x N` padded grid, and the Strehl ratio
//! is the image's peak over that (tip-tilt residuals blur the long exposure, as they should).

use super::pupil::PupilGrid;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Zero padding of the pupil grid (2: Nyquist sampling of the PSF).
pub const PADDING: usize = 2;

/// The long-exposure PSF of one direction at one wavelength.
#[derive(Clone)]
pub struct Psf {
    n: usize,
    wavelength: f64,
    fft: Arc<dyn Fft<f64>>,
    field: Vec<Complex<f64>>,
    column: Vec<Complex<f64>>,
    sum: Vec<f64>,
    count: usize,
    inside: f64,
    /// Pixel size on the sky, radians: `lambda / (PADDING D)`.
    pixel: f64,
}

impl std::fmt::Debug for Psf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Psf")
            .field("n", &self.n)
            .field("wavelength", &self.wavelength)
            .field("count", &self.count)
            .finish()
    }
}

impl Psf {
    /// An empty accumulator for wavefronts on `grid` at `wavelength` (m).
    pub fn new(grid: &PupilGrid, wavelength: f64) -> Self {
        let n = grid.n * PADDING;
        Self {
            n,
            wavelength,
            fft: FftPlanner::new().plan_fft_forward(n),
            field: vec![Complex::new(0.0, 0.0); n * n],
            column: vec![Complex::new(0.0, 0.0); n],
            sum: vec![0.0; n * n],
            count: 0,
            inside: grid.inside as f64,
            // The padded grid spans N steps of the pupil grid: PADDING D.
            pixel: wavelength / (n as f64 * grid.step),
        }
    }

    /// The diffraction-limited PSF of `grid` at `wavelength` (a flat wavefront).
    pub fn diffraction_limited(grid: &PupilGrid, wavelength: f64) -> Self {
        let mut psf = Self::new(grid, wavelength);
        psf.add(grid, &vec![0.0; grid.n * grid.n]);
        psf
    }

    /// Bytes one accumulator holds for a pupil grid of `pupil_samples` across.
    pub fn bytes(pupil_samples: usize) -> u64 {
        let n = (pupil_samples * PADDING) as u64;
        n * n * 24 + n * 16
    }

    /// The wavelength, m.
    pub fn wavelength(&self) -> f64 {
        self.wavelength
    }

    /// Adds the image of one residual wavefront (nm).
    pub fn add(&mut self, grid: &PupilGrid, wavefront: &[f32]) {
        let n = self.n;
        let k = 2.0 * std::f64::consts::PI * 1e-9 / self.wavelength;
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

    /// Images accumulated.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The total of the accumulated intensities: `count N^2 inside` (Parseval).
    fn total(&self) -> f64 {
        self.count.max(1) as f64 * (self.n * self.n) as f64 * self.inside.max(1.0)
    }

    /// Strehl ratio of the long-exposure image: its peak over the diffraction-limited peak.
    pub fn strehl(&self) -> f64 {
        let peak = self.sum.iter().copied().fold(0.0, f64::max);
        peak / self.total() / self.diffraction_peak()
    }

    /// The peak of the diffraction-limited image in this normalisation: `inside / N^2`.
    pub fn diffraction_peak(&self) -> f64 {
        self.inside / (self.n * self.n) as f64
    }

    /// The mean image, centred (zero frequency at pixel `(N/2, N/2)`), normalised to unit
    /// sum; `N x N` with `N` = [`Psf::size`], row-major.
    pub fn image(&self) -> Vec<f32> {
        self.centred().into_iter().map(|v| v as f32).collect()
    }

    fn centred(&self) -> Vec<f64> {
        let n = self.n;
        let norm = self.total();
        let mut out = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                out[((i + n / 2) % n) * n + (j + n / 2) % n] = self.sum[i * n + j] / norm;
            }
        }
        out
    }

    /// Pixels per side.
    pub fn size(&self) -> usize {
        self.n
    }

    /// Pixel size on the sky, radians: `lambda / (PADDING D)`.
    pub fn pixel_radians(&self) -> f64 {
        self.pixel
    }

    /// The figures of the image, in pixels: FWHM and encircled energies.
    pub fn figures(&self) -> PsfFigures {
        figures(&self.centred(), self.n)
    }
}

/// What a PSF image says, lengths in pixels (multiply by the pixel size).
#[derive(Clone, Debug, PartialEq)]
pub struct PsfFigures {
    /// Full width at half maximum: the mean of the widths along x and y through the peak,
    /// each from the half-maximum crossings interpolated linearly between pixels.
    pub fwhm: f64,
    /// Radius about the optical axis (pixel `(N/2, N/2)`) enclosing half the light.
    pub ee50_radius: f64,
    /// Encircled energy within `EE_RADII` pixels of the axis.
    pub encircled: Vec<f64>,
}

/// Radii (pixels, so `PADDING` pixels per `lambda / D`) of the encircled-energy curve:
/// 0.5 to 50 `lambda / D`.
pub const EE_RADII: [f64; 12] = [1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0, 48.0, 100.0];

/// The encircled energy of a centred `n x n` image (about pixel `(n/2, n/2)`) at any radius
/// up to `n / 2` pixels, from its transfer function: for an image sampled without aliasing
/// (an FFT PSF is band-limited), `EE(r) = (1 / n^2) sum_f Re OTF(f) r J1(2 pi |f| r) / |f|`
/// over the FFT's frequencies f (cycles per pixel; `pi r^2` at f = 0), the exact integral of
/// the interpolated image over the disc. The OTF is summed in bins of `1 / (16 n)` in `|f|`
/// once, so that each radius costs a few thousand Bessel functions. (Whole pixels put a
/// Nyquist-sampled diffraction-limited EE50 at exactly 1 pixel, 0.500 lambda / D, where the
/// 0.28-obstructed pupil's is 0.586.)
struct EncircledEnergy {
    /// Mean `|f|` of each bin, and the sum of `Re OTF / n^2` over it.
    bins: Vec<(f64, f64)>,
}

impl EncircledEnergy {
    const BINS_PER_UNIT: f64 = 16.0;

    fn new(image: &[f64], n: usize) -> Self {
        let fft = FftPlanner::<f64>::new().plan_fft_forward(n);
        // The image with its centre pixel at index 0 (the inverse of fftshift).
        let half = n / 2;
        let mut field: Vec<Complex<f64>> = vec![Complex::new(0.0, 0.0); n * n];
        for i in 0..n {
            for j in 0..n {
                field[((i + n - half) % n) * n + (j + n - half) % n] = Complex::new(image[i * n + j], 0.0);
            }
        }
        for row in field.chunks_exact_mut(n) {
            fft.process(row);
        }
        let mut column = vec![Complex::new(0.0, 0.0); n];
        for j in 0..n {
            for i in 0..n {
                column[i] = field[i * n + j];
            }
            fft.process(&mut column);
            for i in 0..n {
                field[i * n + j] = column[i];
            }
        }
        let frequency = |k: usize| if k <= n / 2 { k as f64 } else { k as f64 - n as f64 } / n as f64;
        let width = 1.0 / (Self::BINS_PER_UNIT * n as f64);
        let count = (core::f64::consts::FRAC_1_SQRT_2 / width).ceil() as usize + 2;
        let (mut sum_f, mut members, mut otf) = (vec![0.0; count], vec![0usize; count], vec![0.0; count]);
        let scale = 1.0 / (n * n) as f64;
        for i in 0..n {
            for j in 0..n {
                let f = frequency(i).hypot(frequency(j));
                // Bin 0 holds f = 0 alone.
                let b = if f == 0.0 { 0 } else { 1 + (f / width) as usize };
                sum_f[b] += f;
                members[b] += 1;
                otf[b] += field[i * n + j].re * scale;
            }
        }
        let bins = (0..count).filter(|&b| members[b] > 0).map(|b| (sum_f[b] / members[b] as f64, otf[b])).collect();
        Self { bins }
    }

    /// The energy within `r` pixels of the centre.
    fn at(&self, r: f64) -> f64 {
        self.bins
            .iter()
            .map(|&(f, otf)| {
                let kernel = if f == 0.0 {
                    core::f64::consts::PI * r * r
                } else {
                    r * libm::j1(2.0 * core::f64::consts::PI * f * r) / f
                };
                otf * kernel
            })
            .sum()
    }
}

/// The [`PsfFigures`] of a centred, unit-sum `n x n` image.
pub fn figures(image: &[f64], n: usize) -> PsfFigures {
    let (mut peak_at, mut peak) = (0, f64::MIN);
    for (k, v) in image.iter().enumerate() {
        if *v > peak {
            peak = *v;
            peak_at = k;
        }
    }
    let (pi, pj) = (peak_at / n, peak_at % n);
    let half = peak / 2.0;
    // The distance from the peak along a line to where it first falls below half the peak.
    let crossing = |value: &dyn Fn(usize) -> f64, limit: usize| -> f64 {
        let mut previous = peak;
        for step in 1..=limit {
            let v = value(step);
            if v < half {
                return step as f64 - 1.0 + (previous - half) / (previous - v);
            }
            previous = v;
        }
        limit as f64
    };
    let width_x = crossing(&|s| image[pi * n + pj + s], n - 1 - pj) + crossing(&|s| image[pi * n + pj - s], pj);
    let width_y = crossing(&|s| image[(pi + s) * n + pj], n - 1 - pi) + crossing(&|s| image[(pi - s) * n + pj], pi);
    // Encircled energy about the axis: the pixels sorted by distance, the cumulative sum read
    // at each radius (a pixel counts whole when its centre is inside).
    let c = (n / 2) as f64;
    let mut by_radius: Vec<(f64, f64)> =
        image.iter().enumerate().map(|(k, v)| (((k / n) as f64 - c).hypot((k % n) as f64 - c), *v)).collect();
    by_radius.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cumulative = Vec::with_capacity(by_radius.len());
    let mut total = 0.0;
    for (r, v) in &by_radius {
        total += v;
        cumulative.push((*r, total));
    }
    let within = |radius: f64| -> f64 {
        let k = cumulative.partition_point(|(r, _)| *r <= radius);
        if k == 0 {
            0.0
        } else {
            cumulative[k - 1].1
        }
    };
    // Below half the box the encircled energy is the image's own, at any radius (from its
    // transfer function); beyond, whole pixels (the light there is what is left).
    let exact = EncircledEnergy::new(image, n);
    let limit = n as f64 / 2.0;
    let encircled_at = |r: f64| if r <= limit { exact.at(r) } else { within(r) };
    let ee50_radius = if exact.at(limit) >= 0.5 {
        let (mut lo, mut hi) = (0.0, limit);
        for _ in 0..48 {
            let mid = 0.5 * (lo + hi);
            if exact.at(mid) < 0.5 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    } else {
        // Half the light lies beyond half the box: whole pixels, interpolated.
        match cumulative.iter().position(|(_, e)| *e >= 0.5) {
            Some(0) | None => cumulative.first().map_or(0.0, |c| c.0),
            Some(k) => {
                let (r0, e0) = cumulative[k - 1];
                let (r1, e1) = cumulative[k];
                if e1 > e0 {
                    r0 + (0.5 - e0) / (e1 - e0) * (r1 - r0)
                } else {
                    r1
                }
            }
        }
    };
    PsfFigures {
        fwhm: 0.5 * (width_x + width_y),
        ee50_radius,
        encircled: EE_RADII.iter().map(|&r| encircled_at(r)).collect(),
    }
}

/// The PSFs of one wavelength: per probe the corrected and the uncorrected (open-loop) long
/// exposures, and the diffraction limit.
#[derive(Clone, Debug)]
pub struct PsfSet {
    /// Corrected, per probe.
    pub corrected: Vec<Psf>,
    /// Uncorrected (the atmosphere alone), per probe.
    pub open: Vec<Psf>,
    /// The diffraction-limited PSF.
    pub diffraction: Psf,
}

impl PsfSet {
    /// Empty accumulators for `probes` directions at `wavelength`.
    pub fn new(grid: &PupilGrid, wavelength: f64, probes: usize) -> Self {
        Self {
            corrected: (0..probes).map(|_| Psf::new(grid, wavelength)).collect(),
            open: (0..probes).map(|_| Psf::new(grid, wavelength)).collect(),
            diffraction: Psf::diffraction_limited(grid, wavelength),
        }
    }

    /// The wavelength, m.
    pub fn wavelength(&self) -> f64 {
        self.diffraction.wavelength()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The diffraction-limited PSF has Strehl 1, unit sum, and a core of the width theory
    /// gives for an annulus (about lambda / D: 2 pixels at Nyquist sampling).
    #[test]
    fn the_diffraction_limit_has_unit_strehl_and_sum_and_a_core_of_lambda_over_d() {
        let grid = PupilGrid::cell_centres(8.0, 0.14, 64);
        let psf = Psf::diffraction_limited(&grid, 2.2e-6);
        assert!((psf.strehl() - 1.0).abs() < 1e-12);
        let image = psf.centred();
        assert!((image.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let peak = image.iter().copied().fold(0.0, f64::max);
        assert!((peak - psf.diffraction_peak()).abs() < 1e-15);
        let f = psf.figures();
        // An unobstructed disc: FWHM 1.029 lambda/D; a 14 % obstruction narrows it slightly.
        assert!(f.fwhm > 0.95 * 2.0 && f.fwhm < 1.06 * 2.0, "FWHM {} px", f.fwhm);
        // Half the light within about 0.5 lambda / D (an Airy disc: 0.535 lambda / D).
        assert!(f.ee50_radius > 0.8 && f.ee50_radius < 1.3, "EE50 {} px", f.ee50_radius);
        // The 0.28-obstructed pupil (the ELT's, MORFEO's) on 128 samples: EE50 0.586 lambda /
        // D (the OTF-integrated encircled energy of the analytic annulus, 0.5859; whole
        // pixels gave exactly 1 pixel, 0.500), and the unobstructed disc's Airy value 0.5348
        // (1 - J0^2 - J1^2 = 1/2 at pi r D / lambda = 1.680).
        for (obstruction, ee50) in [(0.28, 0.5859), (0.0, 0.5348)] {
            let grid = PupilGrid::cell_centres(38.5, obstruction, 128);
            let f = Psf::diffraction_limited(&grid, 2.2e-6).figures();
            let in_lambda_over_d = f.ee50_radius / PADDING as f64;
            assert!(
                (in_lambda_over_d - ee50).abs() < 0.005,
                "obstruction {obstruction}: EE50 {in_lambda_over_d} lambda/D"
            );
        }
        assert!(f.encircled.windows(2).all(|w| w[1] >= w[0]));
        assert!(*f.encircled.last().unwrap() > 0.97);
    }
}
