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
//!
//! The kernels run these definitions column chunk by column chunk over all the rows, the
//! chunk's weights and the x-interpolated rows in registers (docs/design.md §3.1); every path
//! gives every element the definition's bits (`tests/propagation_bits.rs`).

use crate::simd::{self, F32s, Lanes, Window, LANES};

/// Whether each index is the one before plus one (consecutive targets take consecutive
/// source points).
#[inline]
fn consecutive(index: &[u32]) -> bool {
    index.windows(2).all(|w| w[1] == w[0] + 1)
}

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

    /// The y pass of one column chunk of an interpolation (column `col` of `out`, row stride
    /// `stride`): for each target row `i` of `rows` (`out` holds those rows),
    /// `out[i] = w0[i] t(index[i]) + w1[i] t(index[i] + 1)`, or that added to `out[i]`, where
    /// `t(r)` is source row `r` of `src` (row stride `n`) x-interpolated by `x_row`. The index
    /// never decreases, so each source row's `t` is formed once and kept while the rows use it.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn blend_rows<V: Lanes, const ADD: bool>(
        &self,
        (rows, consecutive): (core::ops::Range<usize>, bool),
        src: &[f32],
        n: usize,
        out: &mut [f32],
        stride: usize,
        col: usize,
        x_row: impl Fn(&[f32]) -> V,
    ) {
        let (index, w0, w1) = (&self.index[rows.clone()], &self.w0[rows.clone()], &self.w1[rows]);
        let (Some(&first), Some(&last)) = (index.first(), index.last()) else { return };
        let (first, last) = (first as usize, last as usize);
        let blend = |o: &mut [f32], a: f32, b: f32, t0: V, t1: V| {
            let o = &mut o[col..];
            let value = V::splat(a) * t0 + V::splat(b) * t1;
            if ADD {
                (V::load(o) + value).store(o);
            } else {
                value.store(o);
            }
        };
        let out_rows = out.chunks_exact_mut(stride);
        if consecutive {
            // Consecutive source rows (no cone compression along y): each target row takes
            // the next source row.
            let mut sources = src[first * n..(last + 2) * n].chunks_exact(n);
            let Some(row) = sources.next() else { return };
            let mut t0 = x_row(row);
            for ((o, (&a, &b)), row) in out_rows.zip(w0.iter().zip(w1)).zip(sources) {
                let t1 = x_row(row);
                blend(o, a, b, t0, t1);
                t0 = t1;
            }
            return;
        }
        let row = |r: usize| &src[r * n..(r + 1) * n];
        let mut held = None;
        let (mut t0, mut t1) = (V::ZERO, V::ZERO);
        for ((o, &r), (&a, &b)) in out_rows.zip(index).zip(w0.iter().zip(w1)) {
            let r = r as usize;
            match held {
                Some(h) if h == r => {}
                Some(h) if h + 1 == r => {
                    t0 = t1;
                    t1 = x_row(row(r + 1));
                }
                _ => {
                    t0 = x_row(row(r));
                    t1 = x_row(row(r + 1));
                }
            }
            held = Some(r);
            blend(o, a, b, t0, t1);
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
    /// Scratch elements the adjoint needs (its transposed y pass where it is not fused):
    /// source rows x target columns.
    pub const fn scratch_len(source_n: usize, target_columns: usize) -> usize {
        source_n * target_columns
    }

    /// `out = P src` (or `out += P src` when `accumulate`). `src` is `source_n^2`, `out` is
    /// `y.len() * x.len()`. No scratch: the x-interpolated rows live in registers.
    pub fn apply(&self, src: &[f32], out: &mut [f32], accumulate: bool) {
        self.apply_rows(src, out, accumulate, 0..self.y.len());
    }

    /// The target rows `rows` of `out = P src` (or `+=`): `out` holds those rows. Every
    /// target row is its own blend of two x-interpolated source rows, so row blocks are
    /// separate units with the same bits as the whole (the source rows two blocks share are
    /// interpolated by both, by the same expression).
    pub fn apply_rows(&self, src: &[f32], out: &mut [f32], accumulate: bool, rows: core::ops::Range<usize>) {
        // One instance per mode, so the row loops carry no branch on it.
        if accumulate {
            self.apply_rows_into::<true>(src, out, rows);
        } else {
            self.apply_rows_into::<false>(src, out, rows);
        }
    }

    /// [`Self::apply_rows`], adding to `out` with `ADD`.
    fn apply_rows_into<const ADD: bool>(&self, src: &[f32], out: &mut [f32], rows: core::ops::Range<usize>) {
        let nx = self.x.len();
        let n = self.source_n;
        let (index, w0, w1) = (self.x.index, self.x.w0, self.x.w1);
        // Column chunks of LANES targets, each over all the rows before the next: the chunk's
        // x weights stay in registers, every source row is x-interpolated once into a pair of
        // registers and blended straight into `out`. A chunk over consecutive source indices
        // reads them as they lie; one across the repeated indices of a cone-compressed footprint
        // permutes them out of a window (AVX-512); any other chunk, and the last columns, run
        // column by column. Every element is the same expression either way.
        let rows_consecutive = self.y.index.get(rows.clone()).is_some_and(consecutive);
        let mut c = 0;
        while c + LANES <= nx {
            let i = index[c] as usize;
            let (a, b) = (F32s::load(&w0[c..]), F32s::load(&w1[c..]));
            if consecutive(&index[c..c + LANES]) {
                let x_row = |row: &[f32]| a * F32s::load(&row[i..]) + b * F32s::load(&row[i + 1..]);
                self.y.blend_rows::<_, ADD>((rows.clone(), rows_consecutive), src, n, out, nx, c, x_row);
            } else if let Some((window, base)) = Window::of(&index[c..], n) {
                let x_row = |row: &[f32]| window.interpolate(a, b, &row[base..]);
                self.y.blend_rows::<_, ADD>((rows.clone(), rows_consecutive), src, n, out, nx, c, x_row);
            } else {
                for j in c..c + LANES {
                    self.column::<ADD>(src, out, (rows.clone(), rows_consecutive), j);
                }
            }
            c += LANES;
        }
        for j in c..nx {
            self.column::<ADD>(src, out, (rows.clone(), rows_consecutive), j);
        }
    }

    /// Target column `j` of [`Self::apply_rows`], one element at a time.
    #[inline(always)]
    fn column<const ADD: bool>(&self, src: &[f32], out: &mut [f32], rows: (core::ops::Range<usize>, bool), j: usize) {
        let (n, i) = (self.source_n, self.x.index[j] as usize);
        let (a, b) = (self.x.w0[j], self.x.w1[j]);
        let x_row = |row: &[f32]| a * row[i] + b * row[i + 1];
        self.y.blend_rows::<_, ADD>(rows, src, n, out, self.x.len(), j, x_row);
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
        if consecutive(self.y.index) && self.x.runs() * LANES <= nx {
            self.adjoint_consecutive(y, acc, rows, r0);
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
        // A compressed x axis (more than one run) with AVX-512: the same sums as a gather per
        // source point, chunk by chunk over all the rows (`simd::interpolate_adjoint_rows`).
        if self.x.runs() > 1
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

    /// [`Self::apply_adjoint_rows`] when the y axis takes consecutive source rows (no cone
    /// compression along y) and x has few runs: both passes fused, chunk by chunk of source
    /// columns over all the rows. Source row `r` is fed by target rows `i = r - iy0 - 1`
    /// (weight `w1y`) and `i = r - iy0` (weight `w0y`), so its transposed y pass is
    /// `t = (0 + w1y[i-1] y[i-1]) + w0y[i] y[i]` (a missing term left out), and each target
    /// row's values are loaded once and carried to the next source row. Within a run of
    /// consecutive source indices, source point `s = i0 + k` takes
    /// `acc[s] = (acc[s] + w1x[j-1] t[j-1]) + w0x[j] t[j]` (`j = j0 + k`), the run's first
    /// point only `w0x[j0] t[j0]` and the point after its last only `w1x[j1-1] t[j1-1]`: the
    /// additions of the scatter in ascending target column, in the same order.
    fn adjoint_consecutive(&self, y: &[f32], acc: &mut [f32], rows: core::ops::Range<usize>, r0: usize) {
        let nx = self.x.len();
        let (w0, w1) = (self.x.w0, self.x.w1);
        let mut j0 = 0;
        while j0 < nx {
            let j1 = self.x.run_end(j0);
            let i0 = self.x.index[j0] as usize;
            let len = j1 - j0;
            self.adjoint_columns::<f32, false, true>(y, acc, rows.clone(), r0, i0, (0, 0.0), (j0, w0[j0]));
            let mut k = 1;
            while k + LANES <= len {
                let j = j0 + k;
                let (a, b) = (F32s::load(&w1[j - 1..]), F32s::load(&w0[j..]));
                self.adjoint_columns::<F32s, true, true>(y, acc, rows.clone(), r0, i0 + k, (j - 1, a), (j, b));
                k += LANES;
            }
            while k < len {
                let j = j0 + k;
                self.adjoint_columns::<f32, true, true>(
                    y,
                    acc,
                    rows.clone(),
                    r0,
                    i0 + k,
                    (j - 1, w1[j - 1]),
                    (j, w0[j]),
                );
                k += 1;
            }
            self.adjoint_columns::<f32, true, false>(
                y,
                acc,
                rows.clone(),
                r0,
                i0 + len,
                (j1 - 1, w1[j1 - 1]),
                (0, 0.0),
            );
            j0 = j1;
        }
    }

    /// One chunk of [`Self::adjoint_consecutive`]: for every source row `r` of `rows` (`acc`
    /// holds rows from `r0`), column `s` of `acc` becomes `(acc + a t(ja)) + b t(jb)`, the
    /// `a` term only with `A`, the `b` term only with `B`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn adjoint_columns<V: Lanes, const A: bool, const B: bool>(
        &self,
        y: &[f32],
        acc: &mut [f32],
        rows: core::ops::Range<usize>,
        r0: usize,
        s: usize,
        (ja, a): (usize, V),
        (jb, b): (usize, V),
    ) {
        let (nx, n, ny) = (self.x.len(), self.source_n, self.y.len());
        let (w0, w1) = (self.y.w0, self.y.w1);
        let iy0 = self.y.index.first().map_or(0, |&i| i as usize);
        // `t` at both columns from the feeding target rows (`lo`: weight w1y, `hi`: w0y).
        let update = |o: &mut [f32], lo: Option<(&[f32], f32)>, hi: Option<(&[f32], f32)>| {
            let t = |j: usize| {
                let mut t = V::ZERO;
                if let Some((row, w)) = lo {
                    t = t + V::splat(w) * V::load(&row[j..]);
                }
                if let Some((row, w)) = hi {
                    t = t + V::splat(w) * V::load(&row[j..]);
                }
                t
            };
            let o = &mut o[s..];
            let mut v = V::load(o);
            if A {
                v = v + a * t(ja);
            }
            if B {
                v = v + b * t(jb);
            }
            v.store(o);
        };
        // The target rows feeding source row `r`, where they exist.
        let feeders = |r: usize| {
            let fed = |i: usize, w: &[f32]| (&y[i * nx..(i + 1) * nx], w[i]);
            let lo = (r > iy0 && r - iy0 - 1 < ny).then(|| fed(r - iy0 - 1, w1));
            let hi = (r >= iy0 && r - iy0 < ny).then(|| fed(r - iy0, w0));
            (lo, hi)
        };
        // Source rows fed by both a lower and an upper target row, between the edge rows.
        let inner = rows.start.max(iy0 + 1)..rows.end.min(iy0 + ny);
        for r in rows.start..inner.start.min(rows.end) {
            let (lo, hi) = feeders(r);
            update(&mut acc[(r - r0) * n..(r - r0 + 1) * n], lo, hi);
        }
        if !inner.is_empty() {
            let (first, count) = (inner.start - iy0, inner.len());
            let acc_rows = acc[(inner.start - r0) * n..].chunks_exact_mut(n);
            let lower = y[(first - 1) * nx..].chunks_exact(nx).zip(&w1[first - 1..]);
            let upper = y[first * nx..].chunks_exact(nx).zip(&w0[first..]);
            // `update` with both terms, written out: through its options this loop runs 15 %
            // slower.
            for ((o, (lo, &wl)), (hi, &wh)) in acc_rows.zip(lower).zip(upper).take(count) {
                let (l, h) = (V::splat(wl), V::splat(wh));
                let o = &mut o[s..];
                let mut v = V::load(o);
                if A {
                    v = v + a * ((V::ZERO + l * V::load(&lo[ja..])) + h * V::load(&hi[ja..]));
                }
                if B {
                    v = v + b * ((V::ZERO + l * V::load(&lo[jb..])) + h * V::load(&hi[jb..]));
                }
                v.store(o);
            }
        }
        for r in inner.end.max(rows.start)..rows.end {
            let (lo, hi) = feeders(r);
            update(&mut acc[(r - r0) * n..(r - r0 + 1) * n], lo, hi);
        }
    }
}
