//! The matrix-free operators of FEWHA, each a kernel over one unit (one layer, one WFS, one
//! mirror): propagation P, the Shack-Hartmann operator Gamma, the noise weighting C_eta^-1,
//! and the prior (D and the physical alpha). The wavelet transform W is in
//! [`crate::wavelet`]. Kernels take validated views of the plan and plain slices.

pub mod noise;
pub mod prior;
pub mod propagation;
pub mod shack_hartmann;
