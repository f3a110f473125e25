//! The noise weighting C_eta^-1 of one sensor (docs/design.md §3.3), applied in place to its slopes.
//!
//! `sigma^-2` on active subapertures and 0 on inactive ones, applied as a select so that a
//! NaN in an inactive slot never propagates. For a tip-tilt-blind (laser) sensor the weighting
//! is `sigma^-2 Pi`, where Pi subtracts the mean x-slope and the mean y-slope over the active
//! subapertures (symmetric and idempotent, so the system stays symmetric). The means use the
//! core's block sums (`reduce`) over the selected (zeroed) vectors, then one IEEE
//! division by the active count.
//!
//! With an elongated laser spot (docs/design.md §3.3), B the block-diagonal 2 x 2 inverse
//! covariances `[[a, b], [b, c]]` per subaperture (from the plan), the weighting is B for a
//! sensor that sees tip-tilt, and for a tip-tilt-blind one the exact MAP weight
//!
//! ```text
//! C^-1 = B - B T (T^T B T)^-1 T^T B
//! ```
//!
//! (T the tip-tilt columns: ones on the active x slopes, ones on the active y slopes; the limit
//! of a tip-tilt covariance growing without bound, docs/design.md §3.3). Applied as: select;
//! `u = B s` per subaperture (`(x, y) = (a x + b y, b x + c y)`); `t = (sum u_x, sum u_y)`
//! by the core's block sums; `l = G^-1 t` (`G^-1` from the plan,
//! `l_x = g00 t_x + g01 t_y`, `l_y = g01 t_x + g11 t_y`); then on the active subapertures
//! `x = u_x - (a l_x + b l_y)`, `y = u_y - (b l_x + c l_y)`, 0 elsewhere. For a round spot
//! (B = sigma^-2 I) this is `sigma^-2 Pi`, the round path above. With
//! `ElongatedWeight::Projected` the weight is `Pi B Pi` instead (select, project, the blocks,
//! project again).

use crate::reduce::{combine, sum_partials};

/// A view of one sensor's noise model from the plan.
#[derive(Clone, Copy, Debug)]
pub struct NoiseWeighting<'a> {
    /// Per subaperture: 1 when active.
    pub active: &'a [u8],
    /// Number of active subapertures.
    pub active_count: u32,
    /// `1 / sigma^2`.
    pub inverse_variance: f32,
    /// Project out the mean slopes (LGS tip-tilt blindness).
    pub tip_tilt_blind: bool,
    /// `[a, b, c]` per subaperture then `[g00, g01, g11]` of `(T^T B T)^-1` for an elongated
    /// spot, or empty (round spot).
    pub blocks: &'a [f32],
    /// With blocks and tip-tilt blindness: `Pi B Pi` instead of the exact MAP weight.
    pub projected: bool,
}

impl NoiseWeighting<'_> {
    /// Selects the active slopes (zeroing the rest) in place.
    pub fn select(&self, slopes: &mut [f32]) {
        let n = self.active.len();
        for half in slopes.chunks_exact_mut(n) {
            for (s, a) in half.iter_mut().zip(self.active) {
                *s = if *a != 0 { *s } else { 0.0 };
            }
        }
    }

    /// Pi: subtracts the mean over active subapertures from each half (x, y) of already
    /// selected slopes, in place; `partials` needs `2 * block_count(n_s^2)` elements.
    pub fn project_tip_tilt(&self, slopes: &mut [f32], partials: &mut [f32]) {
        if self.active_count == 0 {
            return;
        }
        let n = self.active.len();
        let count = self.active_count as f32;
        let half_partials = partials.len() / 2;
        for (half, part) in slopes.chunks_exact_mut(n).zip(partials.chunks_exact_mut(half_partials)) {
            sum_partials(half, part);
            let mean = combine(part) / count;
            for (s, a) in half.iter_mut().zip(self.active) {
                *s = if *a != 0 { *s - mean } else { 0.0 };
            }
        }
    }

    /// `slopes = C_eta^-1 slopes` in place.
    pub fn apply(&self, slopes: &mut [f32], partials: &mut [f32]) {
        self.select(slopes);
        if self.blocks.is_empty() {
            if self.tip_tilt_blind {
                self.project_tip_tilt(slopes, partials);
            }
            let w = self.inverse_variance;
            for s in slopes.iter_mut() {
                *s *= w;
            }
            return;
        }
        if self.tip_tilt_blind && self.projected {
            // Pi B Pi: project, the blocks, project again.
            self.project_tip_tilt(slopes, partials);
            self.apply_blocks(slopes);
            self.project_tip_tilt(slopes, partials);
            return;
        }
        self.apply_blocks(slopes);
        if self.tip_tilt_blind {
            self.remove_weighted_tip_tilt(slopes, partials);
        }
    }

    /// The exact MAP weight's tip-tilt term on `u = B s` (selected): `u - B T G^-1 T^T u`.
    fn remove_weighted_tip_tilt(&self, slopes: &mut [f32], partials: &mut [f32]) {
        let n = self.active.len();
        let half_partials = partials.len() / 2;
        let mut t = [0.0f32; 2];
        for ((half, part), t) in slopes.chunks_exact(n).zip(partials.chunks_exact_mut(half_partials)).zip(&mut t) {
            sum_partials(half, part);
            *t = combine(part);
        }
        let g = match self.blocks.get(3 * n..3 * n + 3) {
            Some(&[g00, g01, g11]) => [g00, g01, g11],
            _ => [0.0; 3],
        };
        let lx = g[0] * t[0] + g[1] * t[1];
        let ly = g[1] * t[0] + g[2] * t[1];
        let (sx, sy) = slopes.split_at_mut(n);
        for (((x, y), block), a) in sx.iter_mut().zip(sy.iter_mut()).zip(self.blocks.chunks_exact(3)).zip(self.active) {
            let (ba, bb, bc) = (block[0], block[1], block[2]);
            let (cx, cy) = (ba * lx + bb * ly, bb * lx + bc * ly);
            *x = if *a != 0 { *x - cx } else { 0.0 };
            *y = if *a != 0 { *y - cy } else { 0.0 };
        }
    }

    /// `(x, y) = (a x + b y, b x + c y)` per subaperture, with the plan's blocks.
    pub fn apply_blocks(&self, slopes: &mut [f32]) {
        let n = self.active.len();
        let (sx, sy) = slopes.split_at_mut(n);
        for ((x, y), block) in sx.iter_mut().zip(sy.iter_mut()).zip(self.blocks.chunks_exact(3)) {
            let (a, b, c) = (block[0], block[1], block[2]);
            let (u, v) = (*x, *y);
            *x = a * u + b * v;
            *y = b * u + c * v;
        }
    }
}
