//! The turbulence prior: the diagonal D of docs/design.md §3.5 and the physical default of alpha.
//!
//! # D
//!
//! `(D_l)_lambda = kappa_l * gamma_l^-1 * 2^((11/3) j(lambda))`, where gamma_l is the layer's
//! C_n^2 fraction and j the coefficient's scale (0 for the approximation and the coarsest
//! details, J - 1 for the finest; [`crate::wavelet::classify`]). This is the diagonal
//! H^(11/6)-norm approximation of the Kolmogorov inverse covariance. `kappa_l` is 1 when
//! every layer has the same size, spacing and levels (the benchmark case, exactly the D of
//! docs/design.md §3.5); otherwise it carries the physical ratio of layer l's coefficient
//! variances to layer 0's (derived below), so that one scalar alpha stays right for all layers.
//!
//! # The physical alpha
//!
//! The MAP estimate weighs the data term `||s - A phi||^2 / sigma^2` against
//! `c^T C_c^-1 c`. Take a layer of n x n samples with spacing delta, period T = n delta,
//! phase power spectrum `gamma 0.023 r0^(-5/3) f^(-11/3)` rad^2 at 500 nm
//! (`(500 nm / 2 pi)^2` converts to nm^2 of optical path). For samples phi_i, Parseval and
//! orthonormality give `E sum c^2 = E sum phi_i^2 = n^2 E phi^2`. A level whose detail
//! blocks hold `4^j'` coefficients each (j' = j + m - J, its physical scale counted from the
//! period) covers the annulus of frequencies `2^(j'-1)/T .. 2^j'/T`, whose phase variance is
//! `integral 2 pi f PSD df = gamma 0.023 r0^(-5/3) 2 pi (3/5) (1 - 2^(-5/3)) (2^(j'-1)/T)^(-5/3)`,
//! shared by its `3 * 4^j'` coefficients. Hence the coefficient variance
//!
//! ```text
//! var_j = gamma n^2 (T / r0)^(5/3) c0 2^(-(11/3) j'),
//! c0 = 0.023 * 2 pi * (3/5) * (1 - 2^(-5/3)) * 2^(5/3) / 3 * (500 / (2 pi))^2  [nm^2]
//!    ~= 398
//! ```
//!
//! and `C_c^-1 = diag(1 / var_j) = alpha D` with
//! `alpha = 2^((11/3)(m - J)) / (c0 n^2 (T / r0)^(5/3))` for layer 0, in the unit where the
//! noise weighting is `sigma^-2` with sigma in nm of OPD across a subaperture (the slope unit
//! of docs/design.md §2). With full decomposition (J = m) the first factor is 1. The band edges
//! make this an estimate within a small factor; the user tunes `scale` around it in closed-loop
//! simulation.

use crate::config::{Config, Layer, Regularization};

/// c0 of the derivation above, in nm^2 (phase at 500 nm converted to optical path).
pub fn variance_constant() -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    let band = two_pi * 0.6 * (1.0 - libm::pow(2.0, -5.0 / 3.0)) * libm::pow(2.0, 5.0 / 3.0) / 3.0;
    let to_nm = 500.0 / two_pi;
    0.023 * band * to_nm * to_nm
}

/// `2^((11/3)(m - J)) / (n^2 (T / r0)^(5/3))` for a layer: its inverse coefficient variance
/// at j = 0 in units of `1 / (gamma c0)`.
fn layer_precision(layer: &Layer, levels: u32, r0: f64) -> f64 {
    let n = layer.size as f64;
    let m = layer.size.trailing_zeros() as f64;
    let period = n * layer.spacing as f64;
    libm::pow(2.0, (11.0 / 3.0) * (m - levels as f64)) / (n * n * libm::pow(period / r0, 5.0 / 3.0))
}

/// The physical default of alpha (see the module docs), for slopes and phase in nm of OPD.
pub fn physical_alpha(cfg: &Config) -> f64 {
    match cfg.layers.first() {
        Some(layer) => layer_precision(layer, cfg.levels_of(0), cfg.solver.r0 as f64) / variance_constant(),
        None => 1.0,
    }
}

impl Config<'_> {
    /// The physical default of the prior weight alpha for this configuration's first layer
    /// and `solver.r0`, for slopes and phase in nm of optical path (the derivation is in
    /// docs/design.md §3.5); 1 without layers. `Regularization::Physical { scale }` uses
    /// `scale` times this.
    pub fn physical_alpha(&self) -> f64 {
        physical_alpha(self)
    }

    /// The prior weight alpha that `solver.regularization` gives: `scale` times
    /// [`Config::physical_alpha`], or the fixed value, in f64. A plan keeps it rounded to
    /// f32 ([`crate::Plan::alpha`]), and refuses one that is not a normal positive f32.
    pub fn alpha(&self) -> f64 {
        match self.solver.regularization {
            Regularization::Physical { scale } => physical_alpha(self) * scale as f64,
            Regularization::Fixed(alpha) => alpha as f64,
        }
    }
}

/// kappa_l: layer l's precision relative to layer 0's (1 for identical layers).
pub fn layer_factor(cfg: &Config, l: usize) -> f64 {
    let r0 = cfg.solver.r0 as f64;
    match (cfg.layers.first(), cfg.layers.get(l)) {
        (Some(first), Some(layer)) => {
            // Identical inputs give identical bits, so identical layers get exactly 1.
            layer_precision(layer, cfg.levels_of(l), r0) / layer_precision(first, cfg.levels_of(0), r0)
        }
        _ => 1.0,
    }
}

/// `D` at scale j of a layer with C_n^2 fraction gamma and factor kappa.
pub fn prior_weight(kappa: f64, gamma: f64, j: u32) -> f64 {
    kappa / gamma * libm::pow(2.0, (11.0 / 3.0) * j as f64)
}
