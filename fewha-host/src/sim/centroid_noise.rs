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
//! - detector noise: `sigma_det^2 = (sigma_e^2 + F B) p^2 N_w^2 (N_w^2 - 1) / (12 N^2)`, the read
//!   noise `sigma_e` (e- rms) and the background's Poisson noise (`B` e- per pixel and frame,
//!   sky and dark) of every pixel weighted by its squared coordinate: the sum over the window
//!   of `x^2` is `N_w p^2 N_w (N_w^2 - 1) / 12`.
//!
//! The two add (with a detector's excess noise factor F, a variance factor, on the photon
//! term and on B); the window is assumed to hold the spot (a truncated spot biases the centroid
//! towards the window's centre, which this budget does not model).
//!
//! For a centre of gravity weighted by a Gaussian of `N_W` pixels FWHM (its gain calibrated
//! out), with the spot `N_T = FWHM / p` pixels across (Thomas et al. 2006, eqs. 22 and 23,
//! written as angles):
//!
//! - `sigma_ph^2 = sigma_spot^2 / N * (N_T^2 + N_W^2)^4 / ((2 N_T^2 + N_W^2)^2 N_W^4)`;
//! - `sigma_det^2 = pi p^2 (sigma_e^2 + B) / (128 (ln 2)^2 N^2) * (N_T^2 + N_W^2)^4 / N_W^4`.
//!
//! (TIPTOP's `NoiseVariance`, astro-p3 1.6.4 `aoSystem/sensor.py`, writes the same in
//! radians of phase at the sensing wavelength with the spot's diffraction width
//! `N_D = lambda / (d p)` pixels, but takes `N_D` as at least 1: for MORFEO's LGS, `N_D` =
//! 0.18, so its noise variance is 0.18^2 of the
//! physical one. This module has no `N_D`: its formulas are the angles themselves.)

use core::fmt;

/// The FWHM of a Gaussian in units of its standard deviation, `2 sqrt(2 ln 2)`.
pub const FWHM_PER_SIGMA: f64 = 2.354_820_045_030_949_3;

/// A centroiding algorithm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Centroid {
    /// A plain centre of gravity over a square window of `window` pixels across.
    Cog {
        /// Pixels across the window.
        window: usize,
    },
    /// A centre of gravity weighted by a Gaussian of `weight_fwhm` pixels FWHM centred on the
    /// reference position, its gain (the weighting's response to a shift) calibrated out, as
    /// TIPTOP's `wcog` (`WindowRadiusWCoG` is this FWHM).
    WeightedCog {
        /// The weighting function's FWHM, pixels.
        weight_fwhm: f64,
    },
}

/// One subaperture's photon budget per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotonBudget {
    /// Detected signal photo-electrons per subaperture per frame.
    pub photons: f64,
    /// The spot's full width at half maximum (a Gaussian spot), radians.
    pub spot_fwhm: f64,
    /// The angular size of one pixel, radians.
    pub pixel_scale: f64,
    /// How the spot's position is estimated.
    pub centroid: Centroid,
    /// Read noise, e- rms per pixel and frame.
    pub read_noise: f64,
    /// Background (sky and dark current), e- per pixel and frame, subtracted on average.
    pub background: f64,
    /// The detector's excess noise factor, as a variance factor on the photon and background
    /// noise (1 for a CCD or CMOS; TIPTOP's `ExcessNoiseFactor`, 1.3 for MORFEO's LO sensors).
    pub excess: f64,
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
        if !(self.excess.is_finite() && self.excess >= 1.0) {
            return Err(BudgetError { field: "excess", value: self.excess, accepted: "finite and >= 1" });
        }
        match self.centroid {
            Centroid::Cog { window } if window < 2 => {
                Err(BudgetError { field: "window", value: window as f64, accepted: "at least 2 pixels" })
            }
            Centroid::WeightedCog { weight_fwhm } if !(weight_fwhm.is_finite() && weight_fwhm >= 1.0) => {
                Err(BudgetError { field: "weight_fwhm", value: weight_fwhm, accepted: "finite and >= 1 pixel" })
            }
            _ => Ok(()),
        }
    }

    /// The spot's standard deviation, radians.
    pub fn spot_sigma(&self) -> f64 {
        self.spot_fwhm / FWHM_PER_SIGMA
    }

    /// The photon-noise variance of the centroid per axis, rad^2.
    pub fn photon_variance(&self) -> f64 {
        let p = self.pixel_scale;
        self.excess
            * match self.centroid {
                Centroid::Cog { .. } => (self.spot_sigma().powi(2) + p * p / 12.0) / self.photons,
                Centroid::WeightedCog { weight_fwhm } => {
                    let (t2, w2) = ((self.spot_fwhm / p).powi(2), weight_fwhm * weight_fwhm);
                    self.spot_sigma().powi(2) / self.photons * (t2 + w2).powi(4) / ((2.0 * t2 + w2).powi(2) * w2 * w2)
                }
            }
    }

    /// The read-noise and background variance of the centroid per axis, rad^2.
    pub fn detector_variance(&self) -> f64 {
        let p = self.pixel_scale;
        let per_pixel = self.read_noise.powi(2) + self.excess * self.background;
        let n2 = self.photons * self.photons;
        match self.centroid {
            Centroid::Cog { window } => {
                let w = window as f64;
                per_pixel * p * p * w * w * (w * w - 1.0) / (12.0 * n2)
            }
            Centroid::WeightedCog { weight_fwhm } => {
                let (t2, w2) = ((self.spot_fwhm / p).powi(2), weight_fwhm * weight_fwhm);
                let ln2 = core::f64::consts::LN_2;
                per_pixel * p * p * core::f64::consts::PI / (128.0 * ln2 * ln2 * n2) * (t2 + w2).powi(4) / (w2 * w2)
            }
        }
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
    /// Gaussian read noise, then the budget's centroid (a weighted one over a window of four
    /// weighting FWHMs); the estimates' gain is calibrated by regression on the true
    /// positions, as a real system calibrates it.
    fn monte_carlo_variance(budget: &PhotonBudget, trials: usize, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = budget.pixel_scale;
        let (w, weight) = match budget.centroid {
            Centroid::Cog { window } => (window, None),
            Centroid::WeightedCog { weight_fwhm } => (2 * (2.0 * weight_fwhm).ceil() as usize, Some(weight_fwhm * p)),
        };
        let half = w as f64 * p / 2.0;
        let photons = Poisson::new(budget.photons).expect("positive");
        let background = (budget.background > 0.0).then(|| Poisson::new(budget.background).expect("positive"));
        let read = Normal::new(0.0, budget.read_noise.max(1e-300)).expect("finite");
        let sigma = budget.spot_sigma();
        let coordinate = |k: usize| (k as f64 + 0.5) * p - half;
        // The weighting at every pixel (1 for a plain centre of gravity).
        let weights: Vec<f64> = (0..w * w)
            .map(|k| {
                weight.map_or(1.0, |fwhm| {
                    let r2 = coordinate(k % w).powi(2) + coordinate(k / w).powi(2);
                    (-4.0 * core::f64::consts::LN_2 * r2 / (fwhm * fwhm)).exp()
                })
            })
            .collect();
        let mut image = vec![0.0f64; w * w];
        let (mut estimates, mut truths) = (Vec::with_capacity(trials), Vec::with_capacity(trials));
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
            for (k, (v, g)) in image.iter().zip(&weights).enumerate() {
                total += g * v;
                moment += g * coordinate(k % w) * v;
            }
            estimates.push(moment / total);
            truths.push(centre[0]);
        }
        let gain =
            estimates.iter().zip(&truths).map(|(e, t)| e * t).sum::<f64>() / truths.iter().map(|t| t * t).sum::<f64>();
        estimates.iter().zip(&truths).map(|(e, t)| (e / gain - t).powi(2)).sum::<f64>() / trials as f64
    }

    /// The budget's NEA against brute-force centroids of simulated spots, within 5 %: the
    /// plain centre of gravity photon-limited, read-noise-limited (MORFEO's LGS: 270 photons,
    /// 2.5" spot, 1.2" pixels, 3 e-; an 8 x 8 window) and with background; the weighted one
    /// photon- and read-noise-limited on well-sampled spots (4 pixels FWHM, weighting 6).
    #[test]
    fn the_nea_matches_simulated_centroids() {
        let lgs = PhotonBudget {
            photons: 270.0,
            spot_fwhm: 2.5 * ARCSEC,
            pixel_scale: 1.2 * ARCSEC,
            centroid: Centroid::Cog { window: 8 },
            read_noise: 3.0,
            background: 0.0,
            excess: 1.0,
        };
        let sampled = PhotonBudget {
            photons: 1000.0,
            spot_fwhm: 1.0 * ARCSEC,
            pixel_scale: 0.25 * ARCSEC,
            centroid: Centroid::WeightedCog { weight_fwhm: 6.0 },
            read_noise: 0.0,
            background: 0.0,
            excess: 1.0,
        };
        let cases = [
            ("cog, photon-limited", PhotonBudget { read_noise: 0.0, photons: 1000.0, ..lgs }),
            ("cog, read-noise-limited", lgs),
            ("cog, with background", PhotonBudget { read_noise: 0.5, background: 4.0, photons: 500.0, ..lgs }),
            ("wcog, photon-limited", sampled),
            ("wcog, read-noise-limited", PhotonBudget { read_noise: 3.0, photons: 300.0, ..sampled }),
        ];
        let ratios: Vec<(&str, f64)> = cases
            .iter()
            .enumerate()
            .map(|(i, (name, budget))| {
                let simulated = monte_carlo_variance(budget, 20_000, 7 + i as u64).sqrt();
                (*name, simulated / budget.nea().expect("valid"))
            })
            .collect();
        assert!(ratios.iter().all(|(_, r)| (r - 1.0).abs() < 0.05), "simulated / NEA: {ratios:?}");
        // The read-noise term dominates MORFEO's LGS budget with a plain 8 x 8 window.
        assert!(lgs.detector_variance() > 10.0 * lgs.photon_variance());
    }

    /// The slope noise is the NEA times the subaperture, and every field out of range is named.
    #[test]
    fn slope_sigma_and_errors() {
        let b = PhotonBudget {
            photons: 100.0,
            spot_fwhm: 1.0 * ARCSEC,
            pixel_scale: 0.5 * ARCSEC,
            centroid: Centroid::Cog { window: 6 },
            read_noise: 0.0,
            background: 0.0,
            excess: 1.0,
        };
        let nea = b.nea().expect("valid");
        approx::assert_relative_eq!(b.slope_sigma_nm(0.5).expect("valid"), nea * 0.5e9, max_relative = 1e-12);
        // The excess noise factor scales the photon noise's variance.
        let amplified = PhotonBudget { excess: 1.3, ..b };
        approx::assert_relative_eq!(amplified.photon_variance(), 1.3 * b.photon_variance(), max_relative = 1e-12);
        // sigma_spot^2 / N alone when the pixels are fine.
        let fine = PhotonBudget { pixel_scale: 1e-4 * ARCSEC, centroid: Centroid::Cog { window: 100_000 }, ..b };
        approx::assert_relative_eq!(fine.nea().expect("valid"), fine.spot_sigma() / 10.0, max_relative = 1e-6);
        for (bad, field) in [
            (PhotonBudget { photons: 0.0, ..b }, "photons"),
            (PhotonBudget { spot_fwhm: f64::NAN, ..b }, "spot_fwhm"),
            (PhotonBudget { pixel_scale: -1.0, ..b }, "pixel_scale"),
            (PhotonBudget { centroid: Centroid::Cog { window: 1 }, ..b }, "window"),
            (PhotonBudget { centroid: Centroid::WeightedCog { weight_fwhm: 0.5 }, ..b }, "weight_fwhm"),
            (PhotonBudget { read_noise: -0.1, ..b }, "read_noise"),
            (PhotonBudget { background: f64::INFINITY, ..b }, "background"),
            (PhotonBudget { excess: 0.5, ..b }, "excess"),
        ] {
            assert_eq!(bad.nea().map_err(|e| e.field), Err(field));
        }
        assert_eq!(b.slope_sigma_nm(0.0).map_err(|e| e.field), Err("subaperture"));
    }
}
