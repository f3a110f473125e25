//! The 2 x 2 inverse noise covariance of each subaperture of a sensor with an elongated laser
//! spot (docs/design.md §3.3, [`crate::config::Elongation`]), computed at setup in f64.
//!
//! For the subaperture centred at `x` (docs/design.md §2: `x_j = -D/2 + (j + 1/2) d`), with
//! `v = x - launch`, `r = |v|`, `(cos, sin) = v / r` and `e = r thickness / (H^2 spot_size)`,
//! the covariance is `sigma^2 R diag(1 + e^2, 1) R^T`, so its inverse is
//!
//! ```text
//! [[a, b], [b, c]] = sigma^-2 [[cos^2 q + sin^2, cos sin (q - 1)], [cos sin (q - 1), sin^2 q + cos^2]]
//! ```
//!
//! with `q = 1 / (1 + e^2)`: symmetric positive definite (eigenvalues `sigma^-2 q` radially and
//! `sigma^-2` tangentially). At the launch position itself (r = 0) the spot is round.
//!
//! After the blocks comes `G^-1 = (T^T B T)^-1` as `[g00, g01, g11]`, T the two tip-tilt
//! columns over the active subapertures: `G = [[sum a, sum b], [sum b, sum c]]`, summed in f64
//! over the stored (f32) blocks so that the weight of [`crate::operators::noise`] is blind to
//! exactly the tip-tilt of the blocks it applies, and inverted in f64 (zeros when singular, no
//! active subaperture).
//!
//! Given covariances ([`crate::config::Config::noise_covariances`], a host's calibrated
//! per-subaperture noise) take the same path: each block is the f64 inverse of the given
//! `[[c_xx, c_xy], [c_xy, c_yy]]`, then the same `G^-1`.

use crate::config::{GuideStar, Telescope, Wfs};

/// Writes `[a, b, c]` per subaperture into `out` (zeros for inactive ones), then
/// `[g00, g01, g11]` of `(T^T B T)^-1`: `3 n_s^2 + 3` values.
pub fn inverse_covariance(telescope: &Telescope, wfs: &Wfs, active: &[u8], out: &mut [f32]) {
    let (Some(e), GuideStar::Laser { height }) = (wfs.elongation, wfs.guide_star) else {
        out.fill(0.0);
        return;
    };
    let ns = wfs.subapertures as usize;
    let d = telescope.diameter as f64 / ns as f64;
    let h2 = height as f64 * height as f64;
    let sigma = wfs.noise_sigma as f64;
    let w = 1.0 / (sigma * sigma);
    let per_metre = e.sodium_thickness as f64 / (h2 * e.spot_size as f64);
    let (blocks, inverse) = out.split_at_mut(out.len().saturating_sub(3));
    for (s, (block, on)) in blocks.chunks_exact_mut(3).zip(active).enumerate() {
        if *on == 0 {
            block.fill(0.0);
            continue;
        }
        let x = -(telescope.diameter as f64) / 2.0 + ((s % ns) as f64 + 0.5) * d - e.launch[0] as f64;
        let y = -(telescope.diameter as f64) / 2.0 + ((s / ns) as f64 + 0.5) * d - e.launch[1] as f64;
        let r = libm::sqrt(x * x + y * y);
        let (cos, sin) = if r > 0.0 { (x / r, y / r) } else { (1.0, 0.0) };
        let elongation = r * per_metre;
        let q = 1.0 / (1.0 + elongation * elongation);
        block[0] = (w * (cos * cos * q + sin * sin)) as f32;
        block[1] = (w * (cos * sin * (q - 1.0))) as f32;
        block[2] = (w * (sin * sin * q + cos * cos)) as f32;
    }
    tip_tilt_inverse(blocks, inverse);
}

/// Writes the inverse of each given `[c_xx, c_xy, c_yy]` of `covariances` (validated) into
/// `out` (zeros for inactive subapertures), then `[g00, g01, g11]` of `(T^T B T)^-1`.
pub fn given_inverse_covariance(covariances: &[f32], active: &[u8], out: &mut [f32]) {
    let (blocks, inverse) = out.split_at_mut(out.len().saturating_sub(3));
    for ((block, given), on) in blocks.chunks_exact_mut(3).zip(covariances.chunks_exact(3)).zip(active) {
        match invert_block(given) {
            Some(b) if *on != 0 => block.copy_from_slice(&b),
            _ => block.fill(0.0),
        }
    }
    tip_tilt_inverse(blocks, inverse);
}

/// The inverse `[a, b, c]` of a covariance block `[c_xx, c_xy, c_yy]`, in f64 then rounded,
/// or `None` unless the block is finite and positive definite with a finite normal f32
/// inverse.
pub fn invert_block(block: &[f32]) -> Option<[f32; 3]> {
    let [xx, xy, yy] = [block[0] as f64, block[1] as f64, block[2] as f64];
    let det = xx * yy - xy * xy;
    if !(xx.is_finite() && xy.is_finite() && yy.is_finite() && xx > 0.0 && det > 0.0) {
        return None;
    }
    let inverse = [(yy / det) as f32, (-xy / det) as f32, (xx / det) as f32];
    let normal = |v: f32| v.is_finite() && v.abs() >= f32::MIN_POSITIVE;
    (normal(inverse[0]) && normal(inverse[2]) && inverse[1].is_finite()).then_some(inverse)
}

/// `[g00, g01, g11]` of `(T^T B T)^-1` from the stored (f32) blocks (inactive ones are zero),
/// summed and inverted in f64.
fn tip_tilt_inverse(blocks: &[f32], inverse: &mut [f32]) {
    let (mut g00, mut g01, mut g11) = (0.0f64, 0.0f64, 0.0f64);
    for block in blocks.chunks_exact(3) {
        g00 += block[0] as f64;
        g01 += block[1] as f64;
        g11 += block[2] as f64;
    }
    let det = g00 * g11 - g01 * g01;
    let g = if det > 0.0 && det.is_finite() { [g11 / det, -g01 / det, g00 / det] } else { [0.0; 3] };
    for (o, v) in inverse.iter_mut().zip(g) {
        *o = v as f32;
    }
}
