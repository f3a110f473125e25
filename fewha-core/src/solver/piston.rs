//! The pistons no sensor sees, removed every step (docs/design.md §3.10).
//!
//! A Shack-Hartmann sensor measures gradients, so a constant on a layer or on a mirror gives
//! no slope at all: the data term of M has no restoring force on it, only `alpha D` at the
//! coarsest scale, which at a small alpha is next to nothing. The preconditioner then
//! amplifies the rounding in the residual's piston by `1 / (alpha D)`, and the warm-started
//! loop carries what the PCG put there for ever. Two projections keep these modes at zero,
//! with [`crate::Control::remove_piston`]:
//!
//! - **layers**, in the PCG: the preconditioned residual `z = J^-1 r` loses each layer's piston
//!   (the PCG runs with the symmetric preconditioner `Pi J^-1 Pi`, Pi the orthogonal projection
//!   off the layer pistons), so no search direction and hence no update of c has one. In the
//!   orthonormal periodic wavelet basis the piston of layer l is the mean of its approximation
//!   block (the top-left `n >> J` square; one coefficient at full depth);
//! - **mirrors**, after the control law: each mirror's mean over its actuator grid is subtracted
//!   from its new commands.
//!
//! Every mean is the core's sum of the block in row-major order ([`region_sum`]) times the
//! f32 reciprocal of its element count, so the GPU's kernels give the same bits.

use crate::config::Config;
use crate::reduce::{region_sum, Region};

/// The piston block of layer l in the coefficient vector: its approximation block.
pub fn layer_region(cfg: &Config, l: usize) -> Region {
    let n = cfg.layers.get(l).map_or(0, |layer| layer.size as usize);
    let side = n >> cfg.levels_of(l);
    Region { base: cfg.coefficient_offset(l), side, stride: n }
}

/// The whole actuator grid of mirror m, from the start of its own commands.
pub fn mirror_region(cfg: &Config, m: usize) -> Region {
    let side = cfg.dms.get(m).map_or(0, |dm| dm.actuators as usize);
    Region { base: 0, side, stride: side }
}

/// `1 / count` rounded to f32 (the factor of every mean here).
pub fn reciprocal(count: usize) -> f32 {
    1.0 / count.max(1) as f32
}

/// The mean of `region` of `v`.
pub fn region_mean(v: &[f32], region: Region) -> f32 {
    region_sum(v, region) * reciprocal(region.count())
}

/// Subtracts the mean of `region` of `x` from it.
pub fn remove_mean(x: &mut [f32], region: Region) {
    let mean = region_mean(x, region);
    for k in 0..region.count() {
        if let Some(v) = x.get_mut(region.at(k)) {
            *v -= mean;
        }
    }
}

/// Removes every layer's piston from a coefficient-shaped vector.
pub fn remove_layer_pistons(cfg: &Config, x: &mut [f32]) {
    for l in 0..cfg.layers.len() {
        remove_mean(x, layer_region(cfg, l));
    }
}

/// Removes the mean of mirror m's new commands `a` (its own slice).
pub fn remove_mirror_piston(cfg: &Config, m: usize, a: &mut [f32]) {
    remove_mean(a, mirror_region(cfg, m));
}
