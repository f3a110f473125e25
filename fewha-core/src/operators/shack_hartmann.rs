//! The Shack-Hartmann operator Gamma (DESIGN 3.2) and its adjoint.
//!
//! The wavefront lives on the sensor's node grid of `k n_s + 1` points per side. Each
//! subaperture is `k x k` fine cells; the slope of an illuminated fine cell with corners
//! `a = w[i][j]`, `b = w[i][j+1]`, `c = w[i+1][j]`, `e = w[i+1][j+1]` is
//!
//! ```text
//! sx = ((b - a) + (e - c)) * 0.5,   sy = ((c - a) + (e - b)) * 0.5
//! ```
//!
//! the exact mean gradient of the bilinear wavefront over the cell times the cell size.
//! A subaperture's slope is `scale * sum of its illuminated cells' slopes` (row-major cell
//! order), with `scale = k / (illuminated cells)`: the mean fine slope scaled to a whole
//! subaperture, i.e. the exact mean gradient over the illuminated part times d. Inactive
//! subapertures have `scale = 0` and give 0. For k = 1 this is the paper's model.
//!
//! The adjoint is written as a gather per node over its four neighbouring cells in a fixed
//! order (the cell whose corner e, c, b, a the node is), so it parallelises over nodes.

/// A view of one sensor's masks and scales from the plan.
#[derive(Clone, Copy, Debug)]
pub struct ShackHartmann<'a> {
    /// Subapertures per side, n_s.
    pub subapertures: usize,
    /// Fine cells per subaperture side, k.
    pub k: usize,
    /// Per fine cell ((k n_s)^2, row-major): 1 when illuminated.
    pub illuminated: &'a [u8],
    /// Per subaperture (n_s^2): k / illuminated cells, 0 when inactive.
    pub scale: &'a [f32],
}

impl ShackHartmann<'_> {
    /// Nodes per side.
    #[inline]
    pub fn nodes(&self) -> usize {
        self.subapertures * self.k + 1
    }

    /// `slopes = Gamma wavefront`; `slopes` is `[sx (n_s^2) | sy (n_s^2)]`.
    pub fn apply(&self, wavefront: &[f32], slopes: &mut [f32]) {
        let ns = self.subapertures;
        let k = self.k;
        let nf = ns * k;
        let nn = nf + 1;
        let (sx, sy) = slopes.split_at_mut(ns * ns);
        for si in 0..ns {
            for sj in 0..ns {
                let s = si * ns + sj;
                let scale = self.scale[s];
                if scale == 0.0 {
                    sx[s] = 0.0;
                    sy[s] = 0.0;
                    continue;
                }
                let mut gx = 0.0f32;
                let mut gy = 0.0f32;
                for a in 0..k {
                    let i = si * k + a;
                    let top = &wavefront[i * nn..(i + 1) * nn];
                    let bottom = &wavefront[(i + 1) * nn..(i + 2) * nn];
                    let mask = &self.illuminated[i * nf..(i + 1) * nf];
                    for b in 0..k {
                        let j = sj * k + b;
                        if mask[j] != 0 {
                            let (w00, w01) = (top[j], top[j + 1]);
                            let (w10, w11) = (bottom[j], bottom[j + 1]);
                            gx += ((w01 - w00) + (w11 - w10)) * 0.5;
                            gy += ((w10 - w00) + (w11 - w01)) * 0.5;
                        }
                    }
                }
                sx[s] = scale * gx;
                sy[s] = scale * gy;
            }
        }
    }

    /// The weighted contributions `(gx, gy)` of fine cell (i, j), or `None` when the cell is
    /// outside the grid or not illuminated.
    #[inline]
    fn cell(&self, weights: (&[f32], &[f32]), i: isize, j: isize) -> Option<(f32, f32)> {
        let nf = (self.subapertures * self.k) as isize;
        if i < 0 || j < 0 || i >= nf || j >= nf {
            return None;
        }
        let (i, j) = (i as usize, j as usize);
        if self.illuminated[i * nf as usize + j] == 0 {
            return None;
        }
        let s = (i / self.k) * self.subapertures + j / self.k;
        let scale = self.scale[s];
        Some((scale * weights.0[s], scale * weights.1[s]))
    }

    /// `wavefront = Gamma^T slopes` (assigned).
    pub fn apply_adjoint(&self, slopes: &[f32], wavefront: &mut [f32]) {
        let ns = self.subapertures;
        let nn = self.nodes();
        let weights = slopes.split_at(ns * ns);
        for p in 0..nn {
            for q in 0..nn {
                let (p_, q_) = (p as isize, q as isize);
                let mut acc = 0.0f32;
                // Node is corner e (bottom-right) of cell (p-1, q-1).
                if let Some((gx, gy)) = self.cell(weights, p_ - 1, q_ - 1) {
                    acc += (gx + gy) * 0.5;
                }
                // Corner c (bottom-left) of cell (p-1, q).
                if let Some((gx, gy)) = self.cell(weights, p_ - 1, q_) {
                    acc += (gy - gx) * 0.5;
                }
                // Corner b (top-right) of cell (p, q-1).
                if let Some((gx, gy)) = self.cell(weights, p_, q_ - 1) {
                    acc += (gx - gy) * 0.5;
                }
                // Corner a (top-left) of cell (p, q).
                if let Some((gx, gy)) = self.cell(weights, p_, q_) {
                    acc -= (gx + gy) * 0.5;
                }
                wavefront[p * nn + q] = acc;
            }
        }
    }
}
