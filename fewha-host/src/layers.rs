//! The reconstructed layers of a coefficient vector: `phi_l = W^T c_l` for every layer, in
//! the coefficient layout (what `fewha reconstruct` writes and the Python package's
//! `Reconstructor.layers` returns).

use fewha_core::internals::wavelet;
use fewha_core::Config;

/// `phi = W^T c`, layer by layer: one grid of `n_l x n_l` values per layer, in the layout of
/// `coefficients` (a vector of `cfg.coefficient_len()` values; a shorter one is read as far
/// as it goes, the rest zero).
pub fn layer_phases(cfg: &Config, coefficients: &[f32]) -> Vec<f32> {
    let mut phi = vec![0.0f32; cfg.coefficient_len()];
    for (p, c) in phi.iter_mut().zip(coefficients) {
        *p = *c;
    }
    for (l, layer) in cfg.layers.iter().enumerate() {
        let n = layer.size as usize;
        let o = cfg.coefficient_offset(l);
        let mut scratch = vec![0.0; wavelet::scratch_len(n)];
        if let Some(grid) = phi.get_mut(o..o + n * n) {
            wavelet::inverse_2d(cfg.basis.wavelet, cfg.levels_of(l), n, grid, &mut scratch);
        }
    }
    phi
}
