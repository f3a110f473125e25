//! Centroid noise from a photon budget: the noise-equivalent angle (NEA) of a Shack-Hartmann
//! subaperture's centre of gravity, from its detected photons, spot size, pixel scale, window,
//! read noise and background, and the slope noise (nm of optical path per subaperture, the
//! core's `noise_sigma`) that follows. A real system calibrates its noise weights from the
//! same figure; the presets set both the simulated noise and the reconstructor's weights from
//! it (docs/simulation.md, "Noise from a photon budget").
//!
//! For a plain centre of gravity over an `N_w x N_w` window of pixels of angular size `p`,
//! background-subtracted, with `N` detected signal photo-electrons, per axis (Rousset 1999,
//! "Wave-front sensors", in Roddier (ed.), *Adaptive Optics in Astronomy*, ch. 5; Thomas et
//! al. 2006, MNRAS 371, 323, section 2):
//!
//! - photon noise: `sigma_ph^2 = (sigma_spot^2 + p^2 / 12) / N`, each photon's pixel-centre
//!   coordinate having the spot's variance (`sigma_spot = FWHM / (2 sqrt(2 ln 2))` for a
//!   Gaussian spot) plus the pixel's quantisation variance;
//! - detector noise: `sigma_det^2 = (sigma_e^2 + B) p^2 N_w^2 (N_w^2 - 1) / (12 N^2)`, the read
//!   noise `sigma_e` (e- rms) and the background's Poisson noise (`B` e- per pixel and frame,
//!   sky and dark) of every pixel weighted by its squared coordinate: the sum over the window
//!   of `x^2` is `N_w p^2 N_w (N_w^2 - 1) / 12`.
//!
//! The two add; the window is assumed to hold the spot (a truncated spot biases the centroid
//! towards the window's centre, which this budget does not model).

use core::fmt;

/// The FWHM of a Gaussian in units of its standard deviation, `2 sqrt(2 ln 2)`.
pub const FWHM_PER_SIGMA: f64 = 2.354_820_045_030_949_3;

/// One subaperture's photon budget per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotonBudget {
    /// Detected signal photo-electrons per subaperture per frame.
    pub photons: f64,
    /// The spot's full width at half maximum (a Gaussian spot), radians.
    pub spot_fwhm: f64,
    /// The angular size of one pixel, radians.
    pub pixel_scale: f64,
    /// Pixels across the (square) centre-of-gravity window.
    pub window: usize,
    /// Read noise, e- rms per pixel and frame.
    pub read_noise: f64,
    /// Background (sky and dark current), e- per pixel and frame, subtracted on average.
    pub background: f64,
}

/// A budget value out of its range: the field and why.
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetError {
    /// The field, as [`PhotonBudget`] names it.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What is accepted.
    pub accepted: &'static str,
}

impl fmt::Display for BudgetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: is {}; accepted: {}", self.field, self.value, self.accepted)
    }
}

impl std::error::Error for BudgetError {}

impl PhotonBudget {
    /// Checks every field: photons, spot size and pixel scale finite and positive, a window of
    /// at least 2 pixels, read noise and background finite and non-negative.
    pub fn check(&self) -> Result<(), BudgetError> {
        let positive = [("photons", self.photons), ("spot_fwhm", self.spot_fwhm), ("pixel_scale", self.pixel_scale)];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(BudgetError { field, value, accepted: "finite and > 0" });
            }
        }
        for (field, value) in [("read_noise", self.read_noise), ("background", self.background)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(BudgetError { field, value, accepted: "finite and >= 0" });
            }
        }
        if self.window < 2 {
            return Err(BudgetError { field: "window", value: self.window as f64, accepted: "at least 2 pixels" });
        }
        Ok(())
    }

    /// The spot's standard deviation, radians.
    pub fn spot_sigma(&self) -> f64 {
        self.spot_fwhm / FWHM_PER_SIGMA
    }

    /// The photon-noise variance of the centroid per axis, rad^2.
    pub fn photon_variance(&self) -> f64 {
        let p = self.pixel_scale;
        (self.spot_sigma().powi(2) + p * p / 12.0) / self.photons
    }

    /// The read-noise and background variance of the centroid per axis, rad^2.
    pub fn detector_variance(&self) -> f64 {
        let (p, w) = (self.pixel_scale, self.window as f64);
        let per_pixel = self.read_noise.powi(2) + self.background;
        per_pixel * p * p * w * w * (w * w - 1.0) / (12.0 * self.photons * self.photons)
    }

    /// The noise-equivalent angle per axis (the centroid's standard deviation), radians.
    pub fn nea(&self) -> Result<f64, BudgetError> {
        self.check()?;
        Ok((self.photon_variance() + self.detector_variance()).sqrt())
    }

    /// The slope noise of a subaperture `subaperture` metres across, nm of optical path
    /// difference across it (the core's `noise_sigma`): the NEA times the subaperture size.
    pub fn slope_sigma_nm(&self, subaperture: f64) -> Result<f64, BudgetError> {
        if !(subaperture.is_finite() && subaperture > 0.0) {
            return Err(BudgetError { field: "subaperture", value: subaperture, accepted: "finite and > 0 m" });
        }
        Ok(self.nea()? * subaperture * 1e9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::units::ARCSEC;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Normal, Poisson, StandardNormal};

    /// The centroid error's variance per axis over `trials` simulated frames of `budget`: a
    /// Gaussian spot at a random sub-pixel position, each photon drawn and binned (Poisson
    /// number, photons outside the window lost), Poisson background subtracted on average,
    /// Gaussian read noise, a plain centre of gravity over the window.
    fn monte_carlo_variance(budget: &PhotonBudget, trials: usize, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (w, p) = (budget.window, budget.pixel_scale);
        let half = w as f64 * p / 2.0;
        let photons = Poisson::new(budget.photons).expect("positive");
        let background = (budget.background > 0.0).then(|| Poisson::new(budget.background).expect("positive"));
        let read = Normal::new(0.0, budget.read_noise.max(1e-300)).expect("finite");
        let sigma = budget.spot_sigma();
        let mut image = vec![0.0f64; w * w];
        let mut sum = 0.0;
        for _ in 0..trials {
            image.fill(0.0);
            let centre = [rng.random_range(-p / 2.0..p / 2.0), rng.random_range(-p / 2.0..p / 2.0)];
            let n: f64 = rng.sample(photons);
            for _ in 0..n as usize {
                let x = centre[0] + sigma * rng.sample::<f64, _>(StandardNormal) + half;
                let y = centre[1] + sigma * rng.sample::<f64, _>(StandardNormal) + half;
                if (0.0..2.0 * half).contains(&x) && (0.0..2.0 * half).contains(&y) {
                    image[(y / p) as usize * w + (x / p) as usize] += 1.0;
                }
            }
            for v in image.iter_mut() {
                if let Some(b) = background {
                    *v += rng.sample::<f64, _>(b) - budget.background;
                }
                if budget.read_noise > 0.0 {
                    *v += rng.sample(read);
                }
            }
            let (mut total, mut moment) = (0.0, 0.0);
            for (k, v) in image.iter().enumerate() {
                let x = ((k % w) as f64 + 0.5) * p - half;
                total += v;
                moment += x * v;
            }
            let error = moment / total - centre[0];
            sum += error * error;
        }
        sum / trials as f64
    }

    /// The budget's NEA against brute-force centroids of simulated spots, within 4 %, in the
    /// photon-limited regime, the read-noise-limited regime (MORFEO's LGS: 270 photons, 3 e-)
    /// and with background.
    #[test]
    fn the_nea_matches_simulated_centroids() {
        let lgs = PhotonBudget {
            photons: 270.0,
            spot_fwhm: 2.5 * ARCSEC,
            pixel_scale: 1.2 * ARCSEC,
            window: 8,
            read_noise: 3.0,
            background: 0.0,
        };
        let cases = [
            ("photon-limited", PhotonBudget { read_noise: 0.0, photons: 1000.0, ..lgs }),
            ("read-noise-limited", lgs),
            ("with background", PhotonBudget { read_noise: 0.5, background: 4.0, photons: 500.0, ..lgs }),
        ];
        let ratios: Vec<(&str, f64)> = cases
            .iter()
            .enumerate()
            .map(|(i, (name, budget))| {
                let simulated = monte_carlo_variance(budget, 20_000, 7 + i as u64).sqrt();
                (*name, simulated / budget.nea().expect("valid"))
            })
            .collect();
        assert!(ratios.iter().all(|(_, r)| (r - 1.0).abs() < 0.04), "simulated / NEA: {ratios:?}");
        // The read-noise term dominates MORFEO's LGS budget with this window.
        assert!(lgs.detector_variance() > 10.0 * lgs.photon_variance());
    }

    /// The slope noise is the NEA times the subaperture, and every field out of range is named.
    #[test]
    fn slope_sigma_and_errors() {
        let b = PhotonBudget {
            photons: 100.0,
            spot_fwhm: 1.0 * ARCSEC,
            pixel_scale: 0.5 * ARCSEC,
            window: 6,
            read_noise: 0.0,
            background: 0.0,
        };
        let nea = b.nea().expect("valid");
        approx::assert_relative_eq!(b.slope_sigma_nm(0.5).expect("valid"), nea * 0.5e9, max_relative = 1e-12);
        // sigma_spot^2 / N alone when the pixels are fine.
        let fine = PhotonBudget { pixel_scale: 1e-4 * ARCSEC, window: 100_000, ..b };
        approx::assert_relative_eq!(fine.nea().expect("valid"), fine.spot_sigma() / 10.0, max_relative = 1e-6);
        for (bad, field) in [
            (PhotonBudget { photons: 0.0, ..b }, "photons"),
            (PhotonBudget { spot_fwhm: f64::NAN, ..b }, "spot_fwhm"),
            (PhotonBudget { pixel_scale: -1.0, ..b }, "pixel_scale"),
            (PhotonBudget { window: 1, ..b }, "window"),
            (PhotonBudget { read_noise: -0.1, ..b }, "read_noise"),
            (PhotonBudget { background: f64::INFINITY, ..b }, "background"),
        ] {
            assert_eq!(bad.nea().map_err(|e| e.field), Err(field));
        }
        assert_eq!(b.slope_sigma_nm(0.0).map_err(|e| e.field), Err("subaperture"));
    }
}
