//! Bilinear propagation P (docs/design.md §3.1): a source grid (layer or mirror) interpolated onto a
//! target grid (a WFS node grid or an actuator grid), applied as two separable 1-D passes.
//!
//! Because the target's x coordinate depends only on its column and y only on its row,
//! `P = R_y (x) R_x`, each factor a 1-D interpolation with two non-zeros per row. An
//! [`Axis`] holds, per target column (or row), the source index `i` and the weights of
//! source points `i` and `i + 1`; its `i` is non-decreasing along the axis. Points outside a
//! mirror's grid carry zero weights (a mirror's bilinear influence ends one pitch beyond its
//! last actuator); layer footprints must lie inside their grid, so layers never need that.
//!
//! Forward: `t[r][j] = w0x[j] s[r][ix[j]] + w1x[j] s[r][ix[j]+1]` for the source rows in use,
//! then `out[i][j] = w0y[i] t[iy[i]][j] + w1y[i] t[iy[i]+1][j]` (assigned, or added to `out`
//! when accumulating several sources in order).
//! Adjoint: the transposed passes in reverse order, each a scatter-add in ascending target
//! index, which adds the contributions to every source point in ascending target order (so
//! a gather over the same order, as on a GPU, gives the same bits).

use crate::simd;

/// One axis of a separable interpolation.
#[derive(Clone, Copy, Debug)]
pub struct Axis<'a> {
    /// Source index `i` per target point (`i + 1` is the second source point).
    pub index: &'a [u32],
    /// Weight of source point `i`.
    pub w0: &'a [f32],
    /// Weight of source point `i + 1`.
    pub w1: &'a [f32],
}

impl Axis<'_> {
    /// Target points on this axis.
    #[inline]
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether the axis has no target points.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The end of the run of consecutive source indices starting at target point `j0`.
    #[inline]
    fn run_end(&self, j0: usize) -> usize {
        let mut j1 = j0 + 1;
        while j1 < self.index.len() && self.index[j1] == self.index[j1 - 1] + 1 {
            j1 += 1;
        }
        j1
    }

    /// The number of runs of consecutive source indices.
    #[inline]
    fn runs(&self) -> usize {
        let steps = self.index.windows(2).filter(|w| w[1] != w[0] + 1).count();
        if self.index.is_empty() {
            0
        } else {
            steps + 1
        }
    }

    /// The source rows (or columns) touched, as `first..last + 1` (empty for an empty axis).
    #[inline]
    fn source_span(&self) -> core::ops::Range<usize> {
        match (self.index.first(), self.index.last()) {
            (Some(&a), Some(&b)) => a as usize..b as usize + 2,
            _ => 0..0,
        }
    }
}

/// A separable 2-D interpolation from an `source_n x source_n` grid onto a target grid of
/// `y.len()` rows and `x.len()` columns.
#[derive(Clone, Copy, Debug)]
pub struct Separable<'a> {
    /// Source grid points per side.
    pub source_n: usize,
    /// Column (x) axis.
    pub x: Axis<'a>,
    /// Row (y) axis.
    pub y: Axis<'a>,
}

impl Separable<'_> {
    /// Scratch elements the passes need: source rows x target columns.
    pub const fn scratch_len(source_n: usize, target_columns: usize) -> usize {
        source_n * target_columns
    }

    /// `out = P src` (or `out += P src` when `accumulate`). `src` is `source_n^2`, `out` is
    /// `y.len() * x.len()`, `tmp` at least `source_n * x.len()`.
    pub fn apply(&self, src: &[f32], tmp: &mut [f32], out: &mut [f32], accumulate: bool) {
        self.apply_rows(src, tmp, out, accumulate, 0..self.y.len());
    }

    /// The source rows that the target rows `rows` interpolate between (empty for none).
    pub fn source_rows(&self, rows: core::ops::Range<usize>) -> core::ops::Range<usize> {
        match (self.y.index.get(rows.start), rows.end.checked_sub(1).and_then(|i| self.y.index.get(i))) {
            (Some(&a), Some(&b)) if rows.start < rows.end => a as usize..b as usize + 2,
            _ => 0..0,
        }
    }

    /// The target rows `rows` of `out = P src` (or `+=`): `out` holds those rows, `tmp` at
    /// least [`Self::source_rows`]`(rows).len() * x.len()`. Every target row is its own
    /// blend of two x-interpolated source rows, so row blocks are separate units with the
    /// same bits as the whole (the source rows two blocks share are interpolated by both,
    /// each into its own `tmp`, by the same expression).
    pub fn apply_rows(
        &self,
        src: &[f32],
        tmp: &mut [f32],
        out: &mut [f32],
        accumulate: bool,
        rows: core::ops::Range<usize>,
    ) {
        let nx = self.x.len();
        let n = self.source_n;
        let sources = self.source_rows(rows.clone());
        let s0 = sources.start;
        // x pass over the source rows in use. Long runs of consecutive source indices (low
        // layers, mirrors): run by run, each a contiguous, vectorised loop over every row.
        // Short runs (the cone-compressed footprints of high layers, a repeated index every
        // few targets): a row at a time through `simd::interpolate`, which gathers across
        // runs. The same arithmetic per element either way.
        if self.x.runs() * simd::LANES > nx {
            for r in sources {
                let t = &mut tmp[(r - s0) * nx..(r - s0 + 1) * nx];
                simd::interpolate(t, self.x.index, self.x.w0, self.x.w1, &src[r * n..]);
            }
        } else {
            let mut j0 = 0;
            while j0 < nx {
                let j1 = self.x.run_end(j0);
                let i0 = self.x.index[j0] as usize;
                let (w0, w1) = (&self.x.w0[j0..j1], &self.x.w1[j0..j1]);
                for r in sources.clone() {
                    let s = &src[r * n + i0..r * n + i0 + (j1 - j0) + 1];
                    let t = &mut tmp[(r - s0) * nx + j0..(r - s0) * nx + j1];
                    simd::weighted_pair(t, w0, w1, &s[..j1 - j0], &s[1..]);
                }
                j0 = j1;
            }
        }
        // y pass, whole rows at a time.
        for (i, out_row) in rows.zip(out.chunks_exact_mut(nx)) {
            let r = self.y.index[i] as usize - s0;
            let (a, b) = (self.y.w0[i], self.y.w1[i]);
            let t0 = &tmp[r * nx..(r + 1) * nx];
            let t1 = &tmp[(r + 1) * nx..(r + 2) * nx];
            if accumulate {
                simd::blend_add(out_row, t0, t1, a, b);
            } else {
                simd::blend(out_row, t0, t1, a, b);
            }
        }
    }

    /// `acc += P^T y`. `y` is `y.len() * x.len()`, `acc` is `source_n^2`, `tmp` at least
    /// `source_n * x.len()`.
    pub fn apply_adjoint(&self, y: &[f32], tmp: &mut [f32], acc: &mut [f32]) {
        self.apply_adjoint_rows(y, tmp, acc, 0..self.source_n);
    }

    /// The source rows `rows` of `acc += P^T y`: `acc` holds those rows (`rows.len() *
    /// source_n`), `tmp` at least `rows.len() * x.len()`. The rows of the source grid are
    /// independent (each its own gather over the target rows, then its own x pass), so row
    /// blocks of one grid are separate units with the same bits as the whole.
    pub fn apply_adjoint_rows(&self, y: &[f32], tmp: &mut [f32], acc: &mut [f32], rows: core::ops::Range<usize>) {
        let nx = self.x.len();
        let n = self.source_n;
        let span = self.y.source_span();
        let r0 = rows.start;
        let rows = span.start.max(rows.start)..span.end.min(rows.end);
        if rows.is_empty() {
            return;
        }
        // Transposed y pass as a gather: intermediate row `r` collects, in ascending target
        // row `i`, `w1y[i] y_i` for `iy[i] + 1 == r` and `w0y[i] y_i` for `iy[i] == r`
        // (`iy` never decreases, so these rows are one contiguous range), starting from
        // zero: the same additions in the same order as scattering every target row into
        // a zeroed intermediate, without the zeroing and with one row written at a time.
        let ny = self.y.len();
        let mut first = 0;
        for r in rows.clone() {
            while first < ny && (self.y.index[first] as usize) + 1 < r {
                first += 1;
            }
            let t = &mut tmp[(r - r0) * nx..(r - r0 + 1) * nx];
            let mut started = false;
            let mut i = first;
            while i < ny && self.y.index[i] as usize <= r {
                let w = if self.y.index[i] as usize == r { self.y.w0[i] } else { self.y.w1[i] };
                let y_row = &y[i * nx..(i + 1) * nx];
                if started {
                    simd::add_scaled(t, y_row, w);
                } else {
                    simd::scaled_from_zero(t, y_row, w);
                    started = true;
                }
                i += 1;
            }
            if !started {
                t.fill(0.0);
            }
        }
        // From here on rows are counted from `r0`, as `acc` and `tmp` are.
        let rows = rows.start - r0..rows.end - r0;
        // Transposed x pass: scatter in ascending target column. Run by run (consecutive
        // source indices) the scatter becomes, per source point inside the run,
        // `s[i] = (s[i] + w1[j-1] t[j-1]) + w0[j] t[j]`: the same additions in the same order
        // as the plain scatter, but contiguous, so the loop vectorises.
        // Short runs with AVX-512: the same sums as a gather per source point (see
        // `simd::interpolate_adjoint_rows`).
        if self.x.runs() * simd::LANES > nx
            && simd::interpolate_adjoint_rows(acc, n, rows.clone(), tmp, self.x.index, self.x.w0, self.x.w1)
        {
            return;
        }
        let mut j0 = 0;
        while j0 < nx {
            let j1 = self.x.run_end(j0);
            let i0 = self.x.index[j0] as usize;
            let len = j1 - j0;
            let (w0, w1) = (&self.x.w0[j0..j1], &self.x.w1[j0..j1]);
            for r in rows.clone() {
                let t = &tmp[r * nx + j0..r * nx + j1];
                let s = &mut acc[r * n + i0..r * n + i0 + len + 1];
                let (head, rest) = s.split_at_mut(1);
                let (middle, tail) = rest.split_at_mut(len - 1);
                head[0] += w0[0] * t[0];
                simd::add_weighted_pair(middle, &w1[..len - 1], &t[..len - 1], &w0[1..], &t[1..]);
                tail[0] += w1[len - 1] * t[len - 1];
            }
            j0 = j1;
        }
    }
}
