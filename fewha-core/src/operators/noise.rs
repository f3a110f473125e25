//! The noise weighting C_eta^-1 of one sensor (docs/design.md §3.3), applied in place to its slopes.
//!
//! `sigma^-2` on active subapertures and 0 on inactive ones, applied as a select so that a
//! NaN in an inactive slot never propagates. For a tip-tilt-blind (laser) sensor the weighting
//! is `sigma^-2 Pi`, where Pi subtracts the mean x-slope and the mean y-slope over the active
//! subapertures (symmetric and idempotent, so the system stays symmetric). The means use the
//! core's block sums (`reduce`) over the selected (zeroed) vectors, then one IEEE
//! division by the active count.
//!
//! With an elongated laser spot (docs/design.md §3.3) the weighting is `Pi B Pi` instead, B the
//! block-diagonal 2 x 2 inverse covariances `[[a, b], [b, c]]` per subaperture (from the plan):
//! select, project, `(x, y) = (a x + b y, b x + c y)` per subaperture (zero blocks on inactive
//! ones), project again. Symmetric, since Pi and B are.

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
    /// `[a, b, c]` per subaperture for an elongated spot, or empty (round spot).
    pub blocks: &'a [f32],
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
        if self.tip_tilt_blind {
            self.project_tip_tilt(slopes, partials);
        }
        if self.blocks.is_empty() {
            let w = self.inverse_variance;
            for s in slopes.iter_mut() {
                *s *= w;
            }
            return;
        }
        self.apply_blocks(slopes);
        if self.tip_tilt_blind {
            self.project_tip_tilt(slopes, partials);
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
