//! Von Karman theory for the simulated screens: the phase structure function in closed form
//! and a screen's measured one, and from their ratio the r0 a screen realises (its figure
//! beside the requested one in the summary: docs/simulation.md, "The realised atmosphere").
//!
//! For the generator's PSD `C r0^(-5/3) (f^2 + 1/L0^2)^(-11/6)` (`C` =
//! [`PSD_COEFFICIENT`]) the structure function is (Gradshteyn & Ryzhik 6.565.4)
//! `D(r) = (12 pi / 5) C (L0/r0)^(5/3) [1 - 2^(1/6) / Gamma(5/6) x^(5/6) K_{5/6}(x)]`,
//! `x = 2 pi r / L0`, rad^2 at 500 nm. r0 enters only as `r0^(-5/3)`, so a screen whose
//! structure function is `q` times the theory's realises `r0 q^(-3/5)`.

use std::f64::consts::PI;

use super::atmosphere::{NM_PER_RAD, PSD_COEFFICIENT};

/// Gamma(5/6).
pub const GAMMA_5_6: f64 = 1.128_787_029_908_126;

/// The separations (samples) the realised r0 is measured at: small against the outer scale,
/// where the structure function is steep in r0 and the screen has many pairs.
pub const REALISED_LAGS: [usize; 3] = [2, 3, 4];

/// Modified Bessel function of the second kind, `K_nu(x)`, x > 0, from its integral
/// `int_0^inf exp(-x cosh t) cosh(nu t) dt` (trapezoid rule, spectrally accurate).
pub fn bessel_k(nu: f64, x: f64) -> f64 {
    let t_max = (60.0 / x).max(1.0).acosh() + 1.0;
    let h = 0.005;
    let steps = (t_max / h).ceil() as usize;
    let f = |t: f64| (-x * t.cosh()).exp() * (nu * t).cosh();
    let mut sum = 0.5 * f(0.0);
    for k in 1..=steps {
        sum += f(k as f64 * h);
    }
    sum * h
}

/// The von Karman phase structure function at separation `r` (m), rad^2 at 500 nm.
pub fn structure_function(r: f64, r0: f64, l0: f64) -> f64 {
    if r == 0.0 {
        return 0.0;
    }
    let x = 2.0 * PI * r / l0;
    let c = 2f64.powf(1.0 / 6.0) / GAMMA_5_6;
    12.0 * PI / 5.0
        * PSD_COEFFICIENT
        * (l0 / r0).powf(5.0 / 3.0)
        * (1.0 - c * x.powf(5.0 / 6.0) * bessel_k(5.0 / 6.0, x))
}

/// A screen's measured structure function (nm^2) at separations `lags` (samples), over all
/// pairs along x and along y.
pub fn measured_structure_function(screen: &[f32], n: usize, lags: &[usize]) -> Vec<f64> {
    lags.iter()
        .map(|&lag| {
            if lag >= n {
                return f64::NAN;
            }
            let mut sum = 0.0f64;
            let mut count = 0usize;
            for i in 0..n {
                for j in 0..n - lag {
                    let dx = (screen[i * n + j + lag] - screen[i * n + j]) as f64;
                    sum += dx * dx;
                }
                count += n - lag;
            }
            for i in 0..n - lag {
                for j in 0..n {
                    let dy = (screen[(i + lag) * n + j] - screen[i * n + j]) as f64;
                    sum += dy * dy;
                }
                count += n;
            }
            sum / count as f64
        })
        .collect()
}

/// The r0 (m, 500 nm) that a screen of `n x n` samples of `spacing` metres (nm of OPD)
/// realises, for the outer scale `l0`: its structure function at [`REALISED_LAGS`] over the
/// theory's for `r0`, summed over the lags, as `r0 q^(-3/5)`. Infinite for a flat screen
/// (a layer of no strength), NaN for one too small to measure.
pub fn realised_r0(screen: &[f32], n: usize, spacing: f64, r0: f64, l0: f64) -> f64 {
    if !r0.is_finite() {
        return f64::INFINITY;
    }
    let measured = measured_structure_function(screen, n, &REALISED_LAGS);
    let theory: f64 =
        REALISED_LAGS.iter().map(|&lag| structure_function(lag as f64 * spacing, r0, l0) * NM_PER_RAD.powi(2)).sum();
    let q = measured.iter().sum::<f64>() / theory;
    if q == 0.0 {
        f64::INFINITY
    } else {
        r0 * q.powf(-0.6)
    }
}
