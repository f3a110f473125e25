//! The reconstructed layers of a coefficient vector: `phi_l = W^T c_l` for every layer, in
//! the coefficient layout (what `fewha reconstruct` writes and the Python package's
//! `Reconstructor.layers` returns), on heap buffers around the core's
//! [`Config::layer_phases`].

use fewha_core::{Config, Error};

/// `phi = W^T c`, layer by layer: one grid of `n_l x n_l` values per layer, in the layout of
/// `coefficients` (a vector of `cfg.coefficient_len()` values; a shorter one is read as far
/// as it goes, the rest zero).
///
/// # Errors
///
/// The first invalid field of `cfg` ([`Config::validate`]).
pub fn layer_phases(cfg: &Config, coefficients: &[f32]) -> Result<Vec<f32>, Error> {
    let mut phi = vec![0.0f32; cfg.coefficient_len()];
    for (p, c) in phi.iter_mut().zip(coefficients) {
        *p = *c;
    }
    let mut scratch = vec![0.0; cfg.layer_phases_scratch_len()];
    cfg.layer_phases(&mut phi, &mut scratch)?;
    Ok(phi)
}
