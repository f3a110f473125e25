//! The Shack-Hartmann operator Gamma (docs/design.md §3.2) and its adjoint.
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
//! A subaperture's slope is `scale * sum of its illuminated cells' slopes`, with
//! `scale = k / (illuminated cells)`: the mean fine slope scaled to a whole subaperture, i.e.
//! the exact mean gradient over the illuminated part times d. Inactive subapertures have
//! `scale = 0` and give 0. For k = 1 this is the paper's model.
//!
//! The sum's order (docs/design.md §3.2): each of the subaperture's k fine columns is summed
//! top to bottom from `+0.0`, then the k column sums left to right from `+0.0`. The column
//! sums of a whole row of subapertures are independent lanes, so the k > 1 sensors (the NGS,
//! k = 40 or 80) vectorise instead of being one chain of k^2 dependent additions.
//!
//! The adjoint is written as a gather per node over its four neighbouring cells in a fixed
//! order (the cell whose corner e, c, b, a the node is), so it parallelises over nodes.

use crate::simd::{lit_lanes, load, store, F32s, LANES};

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
    ///
    /// Every lit cell contributes its slopes and every unlit one `+0.0` (adding `+0.0` leaves
    /// the bits unchanged, since a sum that starts from `+0.0` is never `-0.0`), in the order of
    /// the module docs; then `s = scale * sum`, or 0 for an inactive subaperture. For k = 1
    /// both sums have one term, so a subaperture's sum is `0 + cell` computed in one
    /// vectorised pass per cell row.
    pub fn apply(&self, wavefront: &[f32], slopes: &mut [f32]) {
        let ns = self.subapertures;
        let (sx, sy) = slopes.split_at_mut(ns * ns);
        sx.fill(0.0);
        sy.fill(0.0);
        if self.k == 1 {
            self.sum_cells_k1(wavefront, sx, sy);
        } else {
            self.sum_cells_by_columns(wavefront, sx, sy);
        }
        for ((x, y), scale) in sx.iter_mut().zip(sy.iter_mut()).zip(self.scale) {
            *x = if *scale == 0.0 { 0.0 } else { *scale * *x };
            *y = if *scale == 0.0 { 0.0 } else { *scale * *y };
        }
    }

    /// k = 1: `sx[i][j] = 0 + cell(i, j)` (the same for y), a whole cell row at a time.
    fn sum_cells_k1(&self, wavefront: &[f32], sx: &mut [f32], sy: &mut [f32]) {
        let nf = self.subapertures;
        let nn = nf + 1;
        for i in 0..nf {
            let top = &wavefront[i * nn..(i + 1) * nn];
            let bottom = &wavefront[(i + 1) * nn..(i + 2) * nn];
            let mask = &self.illuminated[i * nf..(i + 1) * nf];
            let gx = &mut sx[i * nf..(i + 1) * nf];
            let gy = &mut sy[i * nf..(i + 1) * nf];
            accumulate_cell_row(top, bottom, mask, gx, gy);
        }
    }

    /// k > 1: per row of subapertures and per chunk of [`COLUMN_CHUNK`] fine columns, the
    /// column sums over the k fine rows (one lane per column), then each column sum added to
    /// its subaperture's sum, columns left to right.
    fn sum_cells_by_columns(&self, wavefront: &[f32], sx: &mut [f32], sy: &mut [f32]) {
        let (ns, k) = (self.subapertures, self.k);
        let nf = ns * k;
        let nn = nf + 1;
        let mut column_x = [0.0f32; COLUMN_CHUNK];
        let mut column_y = [0.0f32; COLUMN_CHUNK];
        for si in 0..ns {
            let gx = &mut sx[si * ns..(si + 1) * ns];
            let gy = &mut sy[si * ns..(si + 1) * ns];
            let mut c0 = 0;
            while c0 < nf {
                let width = COLUMN_CHUNK.min(nf - c0);
                let (cx, cy) = (&mut column_x[..width], &mut column_y[..width]);
                cx.fill(0.0);
                cy.fill(0.0);
                for i in si * k..(si + 1) * k {
                    let top = &wavefront[i * nn + c0..i * nn + c0 + width + 1];
                    let bottom = &wavefront[(i + 1) * nn + c0..(i + 1) * nn + c0 + width + 1];
                    let mask = &self.illuminated[i * nf + c0..i * nf + c0 + width];
                    accumulate_cell_row(top, bottom, mask, cx, cy);
                }
                for (j, (x, y)) in cx.iter().zip(cy.iter()).enumerate() {
                    let sj = (c0 + j) / k;
                    gx[sj] += *x;
                    gy[sj] += *y;
                }
                c0 += width;
            }
        }
    }

    /// Scratch elements [`Self::apply_adjoint`] needs: two rows of padded cell weights.
    pub const fn adjoint_scratch_len(fine_cells: usize) -> usize {
        4 * (fine_cells + 2)
    }

    /// The weighted `(gx, gy)` of the cells of row `i` into `gx[1..=nf]`, `gy[1..=nf]` (0 for
    /// cells that are not illuminated; the pads at 0 and nf + 1 stay 0).
    fn cell_row(&self, weights: (&[f32], &[f32]), i: usize, gx: &mut [f32], gy: &mut [f32]) {
        let (ns, k) = (self.subapertures, self.k);
        let nf = ns * k;
        let mask = &self.illuminated[i * nf..(i + 1) * nf];
        let subaperture_row = (i / k) * ns;
        let scale = &self.scale[subaperture_row..subaperture_row + ns];
        let wx = &weights.0[subaperture_row..subaperture_row + ns];
        let wy = &weights.1[subaperture_row..subaperture_row + ns];
        let (gx, gy) = (&mut gx[1..=nf], &mut gy[1..=nf]);
        // Per subaperture the weights `scale * w`, on each of its k cells of this row that is
        // lit. One cell per subaperture (k = 1, the finest sensors) is one flat loop.
        if k == 1 {
            let cells = gx.iter_mut().zip(gy.iter_mut()).zip(mask);
            for (((gx, gy), lit), (s, (x, y))) in cells.zip(scale.iter().zip(wx.iter().zip(wy))) {
                let lit = *lit != 0;
                *gx = if lit { *s * *x } else { 0.0 };
                *gy = if lit { *s * *y } else { 0.0 };
            }
            return;
        }
        let subapertures = gx.chunks_exact_mut(k).zip(gy.chunks_exact_mut(k)).zip(mask.chunks_exact(k));
        for (((gx, gy), lit), (s, (x, y))) in subapertures.zip(scale.iter().zip(wx.iter().zip(wy))) {
            let (wx, wy) = (*s * *x, *s * *y);
            for ((gx, gy), lit) in gx.iter_mut().zip(gy.iter_mut()).zip(lit) {
                let lit = *lit != 0;
                *gx = if lit { wx } else { 0.0 };
                *gy = if lit { wy } else { 0.0 };
            }
        }
    }

    /// `wavefront = Gamma^T slopes` (assigned); `scratch` has at least
    /// [`Self::adjoint_scratch_len`] elements.
    ///
    /// Node (p, q) gathers, in this order, from cell (p-1, q-1) (it is that cell's corner e),
    /// (p-1, q) (corner c), (p, q-1) (corner b) and (p, q) (corner a), each with its weighted
    /// slopes `(gx, gy) = scale * C^-1 s` of its subaperture. Missing or unlit cells contribute
    /// `+0.0`, which leaves the sum's bits unchanged (it starts at `+0.0`, so it is never
    /// `-0.0`): the result is exactly the sum over the lit neighbours.
    pub fn apply_adjoint(&self, slopes: &[f32], wavefront: &mut [f32], scratch: &mut [f32]) {
        let ns = self.subapertures;
        let nf = ns * self.k;
        let nn = nf + 1;
        let weights = slopes.split_at(ns * ns);
        let w = nf + 2;
        // Zero both rows: the pads are never written afterwards.
        let rows = &mut scratch[..4 * w];
        rows.fill(0.0);
        let (above, below) = rows.split_at_mut(2 * w);
        let (mut ax, mut ay) = above.split_at_mut(w);
        let (mut bx, mut by) = below.split_at_mut(w);
        for p in 0..nn {
            if p < nf {
                self.cell_row(weights, p, bx, by);
            } else {
                bx.fill(0.0);
                by.fill(0.0);
            }
            let row = &mut wavefront[p * nn..(p + 1) * nn];
            // Eight nodes at a time (the same four terms in the same order, lane by lane).
            let body = nn - nn % LANES;
            let half = F32s::splat(0.5);
            let mut q = 0;
            while q < body {
                let (a0, b0) = ((load(&ax[q..]), load(&ay[q..])), (load(&bx[q..]), load(&by[q..])));
                let (a1, b1) = ((load(&ax[q + 1..]), load(&ay[q + 1..])), (load(&bx[q + 1..]), load(&by[q + 1..])));
                let mut acc = F32s::ZERO;
                acc += (a0.0 + a0.1) * half;
                acc += (a1.1 - a1.0) * half;
                acc += (b0.0 - b0.1) * half;
                acc -= (b1.0 + b1.1) * half;
                store(&mut row[q..], acc);
                q += LANES;
            }
            for (q, out) in row.iter_mut().enumerate().skip(body) {
                let mut acc = 0.0f32;
                acc += (ax[q] + ay[q]) * 0.5;
                acc += (ay[q + 1] - ax[q + 1]) * 0.5;
                acc += (bx[q] - by[q]) * 0.5;
                acc -= (bx[q + 1] + by[q + 1]) * 0.5;
                *out = acc;
            }
            core::mem::swap(&mut ax, &mut bx);
            core::mem::swap(&mut ay, &mut by);
        }
    }
}

/// Fine columns whose sums are held at once by the k > 1 forward operator (a multiple of every
/// SIMD width).
const COLUMN_CHUNK: usize = 64;

/// `gx[j] += lit ? cell_x(j) : +0.0` (the same for y) for the `gx.len()` cells between the node
/// rows `top` and `bottom` (one node more than cells), lane by lane: the same expressions as
/// the scalar tail, in the same order, at every SIMD width.
#[inline(always)]
fn accumulate_cell_row(top: &[f32], bottom: &[f32], mask: &[u8], gx: &mut [f32], gy: &mut [f32]) {
    let cells = gx.len();
    let body = cells - cells % LANES;
    let half = F32s::splat(0.5);
    let mut j = 0;
    while j < body {
        let (w00, w01) = (load(&top[j..]), load(&top[j + 1..]));
        let (w10, w11) = (load(&bottom[j..]), load(&bottom[j + 1..]));
        let cx = ((w01 - w00) + (w11 - w10)) * half;
        let cy = ((w10 - w00) + (w11 - w01)) * half;
        let lit = lit_lanes(&mask[j..]);
        let (x, y) = (load(&gx[j..]) + lit.select(cx, F32s::ZERO), load(&gy[j..]) + lit.select(cy, F32s::ZERO));
        store(&mut gx[j..], x);
        store(&mut gy[j..], y);
        j += LANES;
    }
    let corners =
        top[body..cells].iter().zip(&top[body + 1..]).zip(bottom[body..cells].iter().zip(&bottom[body + 1..]));
    let (gx, gy, mask) = (&mut gx[body..], &mut gy[body..], &mask[body..cells]);
    for (((x, y), m), ((w00, w01), (w10, w11))) in gx.iter_mut().zip(gy.iter_mut()).zip(mask).zip(corners) {
        let cx = ((*w01 - *w00) + (*w11 - *w10)) * 0.5;
        let cy = ((*w10 - *w00) + (*w11 - *w01)) * 0.5;
        *x += if *m != 0 { cx } else { 0.0 };
        *y += if *m != 0 { cy } else { 0.0 };
    }
}
