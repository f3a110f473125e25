//! The layer phases of a coefficient vector, `phi_l = W^T c_l` for every layer l: the
//! turbulence a reconstructor estimated, as grids (what the host's `fewha reconstruct` writes
//! and the Python package's `Reconstructor.layers` returns). In place in the caller's
//! buffer, with a caller scratch of [`Config::layer_phases_scratch_len`] elements (the
//! scratch contract of RustFFT's `process_with_scratch`): nothing is allocated.

use super::Config;
use crate::error::Error;
use crate::wavelet;

impl Config<'_> {
    /// Elements of the scratch [`Config::layer_phases`] needs: the wavelet transform's
    /// scratch of the largest layer.
    pub const fn layer_phases_scratch_len(&self) -> usize {
        let mut len = 0;
        let mut l = 0;
        while l < self.layers.len() {
            let need = wavelet::scratch_len(self.layers[l].size as usize);
            if need > len {
                len = need;
            }
            l += 1;
        }
        len
    }

    /// Turns the coefficient vector in `buffer` ([`Config::coefficient_len`] elements, for
    /// example [`crate::State::coefficients`]) into the layer phases `phi_l = W^T c_l`, in
    /// place: layer l's `n_l x n_l` grid, row-major, where its coefficients were
    /// ([`Config::coefficient_offset`]), in the unit of the coefficients (nm of optical path
    /// for the core's slopes). The same transform and rounding as the reconstructor's `W^T`.
    /// `scratch` has at least [`Config::layer_phases_scratch_len`] elements; its contents on
    /// entry do not matter and are unspecified on return.
    ///
    /// # Errors
    ///
    /// - [`Error::InvalidParameter`] naming the first invalid field ([`Config::validate`]);
    /// - [`Error::BufferLength`] for a `buffer` of another length or a shorter `scratch`.
    pub fn layer_phases(&self, buffer: &mut [f32], scratch: &mut [f32]) -> Result<(), Error> {
        self.validate()?;
        Error::check_len("phases", self.coefficient_len(), buffer.len())?;
        let need = self.layer_phases_scratch_len();
        if scratch.len() < need {
            return Err(Error::BufferLength { buffer: "scratch", expected: need, found: scratch.len() });
        }
        for (l, layer) in self.layers.iter().enumerate() {
            let n = layer.size as usize;
            let offset = self.coefficient_offset(l);
            if let (Some(grid), Some(scratch)) =
                (buffer.get_mut(offset..offset + n * n), scratch.get_mut(..wavelet::scratch_len(n)))
            {
                wavelet::inverse_2d(self.basis.wavelet, self.levels_of(l), n, grid, scratch);
            }
        }
        Ok(())
    }
}
