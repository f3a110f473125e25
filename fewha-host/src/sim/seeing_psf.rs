//! The seeing-limited long-exposure PSF, analytic: the telescope's OTF (the annular pupil's
//! autocorrelation) times the atmosphere's, `exp(-D(rho) / 2)` with von Karman's phase
//! structure function at the wavelength (docs/simulation.md, "The uncorrected PSF").
//!
//! A simulated open-loop PSF is an FFT image of `lambda / (2 D)` pixels on the evaluation
//! pupil's sampling, whose field of view (`lambda` over the pupil's sample spacing) is
//! smaller than the seeing disc at short wavelengths: the halo wraps around. The ensemble
//! long exposure is radially symmetric, so its figures are one-dimensional integrals with no
//! field of view: the peak `P(0) = 2 pi / lambda^2 int O(rho) rho d rho`, the profile `P(t)`
//! by the Hankel transform with `J0(2 pi t rho / lambda)`, and the encircled energy
//! `EE(t) = 2 pi t / lambda int O(rho) J1(2 pi t rho / lambda) d rho`.

use super::von_karman::structure_function;
use std::f64::consts::PI;

/// Integration points over the pupil's separations (trapezoid; the integrands' oscillations
/// at the largest angles searched have more than ten points each).
const POINTS: usize = 20_000;

/// The seeing-limited long-exposure PSF's figures at one wavelength.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeeingPsf {
    /// Peak over the diffraction-limited peak.
    pub strehl: f64,
    /// Full width at half maximum, radians.
    pub fwhm: f64,
    /// Radius enclosing half the light, radians.
    pub ee50_radius: f64,
}

/// The area common to two discs of radii `a` and `b` whose centres are `d` apart.
fn overlap(a: f64, b: f64, d: f64) -> f64 {
    if d >= a + b {
        return 0.0;
    }
    if d <= (a - b).abs() {
        return PI * a.min(b).powi(2);
    }
    let alpha = ((d * d + a * a - b * b) / (2.0 * d * a)).clamp(-1.0, 1.0).acos();
    let beta = ((d * d + b * b - a * a) / (2.0 * d * b)).clamp(-1.0, 1.0).acos();
    a * a * (alpha - alpha.sin() * alpha.cos()) + b * b * (beta - beta.sin() * beta.cos())
}

/// The annular pupil's OTF at separation `rho` (m), 1 at 0: the area of the pupil and its
/// copy shifted by `rho` in common, over the pupil's area.
pub fn telescope_otf(diameter: f64, obstruction: f64, rho: f64) -> f64 {
    let (outer, inner) = (diameter / 2.0, obstruction * diameter / 2.0);
    let area = PI * (outer * outer - inner * inner);
    let common = overlap(outer, outer, rho) - 2.0 * overlap(outer, inner, rho) + overlap(inner, inner, rho);
    (common / area).max(0.0)
}

impl SeeingPsf {
    /// The figures of an annular telescope (`diameter` m, `obstruction` a fraction of it)
    /// through an atmosphere of Fried parameter `r0` (m at 500 nm) and outer scale `l0`
    /// (m), at `wavelength` (m). `r0` infinite gives the diffraction-limited PSF.
    pub fn new(diameter: f64, obstruction: f64, r0: f64, l0: f64, wavelength: f64) -> Self {
        let r0_here = r0 * (wavelength / 500e-9).powf(1.2);
        let step = diameter / POINTS as f64;
        let rho: Vec<f64> = (0..=POINTS).map(|k| k as f64 * step).collect();
        let telescope: Vec<f64> = rho.iter().map(|&r| telescope_otf(diameter, obstruction, r)).collect();
        let otf: Vec<f64> = rho
            .iter()
            .zip(&telescope)
            .map(|(&r, &t)| if r0_here.is_finite() { t * (-0.5 * structure_function(r, r0_here, l0)).exp() } else { t })
            .collect();
        let trapezoid = |f: &dyn Fn(usize) -> f64| -> f64 {
            (0..=POINTS).map(|k| if k == 0 || k == POINTS { 0.5 * f(k) } else { f(k) }).sum::<f64>() * step
        };
        // The profile up to a constant: P(t) ~ int O(rho) J0(2 pi t rho / lambda) rho d rho.
        let profile = |t: f64| trapezoid(&|k| otf[k] * libm::j0(2.0 * PI * t * rho[k] / wavelength) * rho[k]);
        let peak = profile(0.0);
        let diffraction_peak = trapezoid(&|k| telescope[k] * rho[k]);
        let encircled =
            |t: f64| 2.0 * PI * t / wavelength * trapezoid(&|k| otf[k] * libm::j1(2.0 * PI * t * rho[k] / wavelength));
        // Both figures lie below the larger of the seeing's and the diffraction's scale.
        let widest = 4.0 * wavelength / diameter + if r0_here.is_finite() { 3.0 * wavelength / r0_here } else { 0.0 };
        let half_width = bisect(&|t| profile(t) - 0.5 * peak, widest);
        let ee50_radius = bisect(&|t| 0.5 - encircled(t), widest);
        Self { strehl: peak / diffraction_peak, fwhm: 2.0 * half_width, ee50_radius }
    }
}

/// The first zero of `f` on `(0, upper)`, `f(0) > 0`, found by stepping out then bisecting.
fn bisect(f: &dyn Fn(f64) -> f64, upper: f64) -> f64 {
    let steps = 40;
    let mut lo = 0.0;
    let mut hi = upper;
    for k in 1..=steps {
        let t = upper * k as f64 / steps as f64;
        if f(t) <= 0.0 {
            hi = t;
            break;
        }
        lo = t;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without an atmosphere: the Airy pattern (FWHM 1.029 lambda / D, half the light within
    /// 0.535 lambda / D, Strehl 1).
    #[test]
    fn without_an_atmosphere_the_airy_pattern() {
        let (d, lambda) = (8.0, 2.2e-6);
        let psf = SeeingPsf::new(d, 0.0, f64::INFINITY, 25.0, lambda);
        approx::assert_relative_eq!(psf.strehl, 1.0, max_relative = 1e-9);
        approx::assert_relative_eq!(psf.fwhm / (lambda / d), 1.029, max_relative = 2e-3);
        approx::assert_relative_eq!(psf.ee50_radius / (lambda / d), 0.5348, max_relative = 2e-3);
        assert_eq!(telescope_otf(d, 0.3, 0.0), 1.0);
        assert_eq!(telescope_otf(d, 0.3, d), 0.0);
    }

    /// Seeing-limited: the FWHM of a large telescope is Tokovinin's fit of the von Karman
    /// long exposure (within his fit's 2 %), and grows as the outer scale does.
    #[test]
    fn the_seeing_disc_has_tokovinins_width() {
        let (d, r0, l0, lambda) = (38.5, 0.157, 25.0, 0.5e-6);
        let psf = SeeingPsf::new(d, 0.28, r0, l0, lambda);
        let tokovinin = 0.976 * lambda / r0 * (1.0 - 2.183 * (r0 / l0).powf(0.356)).sqrt();
        approx::assert_relative_eq!(psf.fwhm, tokovinin, max_relative = 0.02);
        let wider = SeeingPsf::new(d, 0.28, r0, 1e4, lambda);
        assert!(wider.fwhm > psf.fwhm && (wider.fwhm / (0.976 * lambda / r0) - 1.0).abs() < 0.05);
        // The peak: the seeing's OTF integral, about (r0 / D)^2 of the diffraction's.
        assert!(psf.strehl > 0.2 * (r0 / d).powi(2) && psf.strehl < 5.0 * (r0 / d).powi(2), "{}", psf.strehl);
    }
}
