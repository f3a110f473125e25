//! Bilinear propagation P (DESIGN 3.1): a source grid (layer or mirror) interpolated onto a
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
        let nx = self.x.len();
        let n = self.source_n;
        let rows = self.y.source_span();
        // x pass over the source rows in use.
        for r in rows.clone() {
            let s = &src[r * n..(r + 1) * n];
            let t = &mut tmp[r * nx..(r + 1) * nx];
            for (j, t) in t.iter_mut().enumerate() {
                let i = self.x.index[j] as usize;
                *t = self.x.w0[j] * s[i] + self.x.w1[j] * s[i + 1];
            }
        }
        // y pass, whole rows at a time.
        for (i, out_row) in out.chunks_exact_mut(nx).enumerate() {
            let r = self.y.index[i] as usize;
            let (a, b) = (self.y.w0[i], self.y.w1[i]);
            let t0 = &tmp[r * nx..(r + 1) * nx];
            let t1 = &tmp[(r + 1) * nx..(r + 2) * nx];
            if accumulate {
                for ((o, u), v) in out_row.iter_mut().zip(t0).zip(t1) {
                    *o += a * *u + b * *v;
                }
            } else {
                for ((o, u), v) in out_row.iter_mut().zip(t0).zip(t1) {
                    *o = a * *u + b * *v;
                }
            }
        }
    }

    /// `acc += P^T y`. `y` is `y.len() * x.len()`, `acc` is `source_n^2`, `tmp` at least
    /// `source_n * x.len()`.
    pub fn apply_adjoint(&self, y: &[f32], tmp: &mut [f32], acc: &mut [f32]) {
        let nx = self.x.len();
        let n = self.source_n;
        let rows = self.y.source_span();
        if rows.is_empty() {
            return;
        }
        for t in &mut tmp[rows.start * nx..rows.end * nx] {
            *t = 0.0;
        }
        // Transposed y pass: scatter whole rows in ascending target row.
        for (i, y_row) in y.chunks_exact(nx).enumerate() {
            let r = self.y.index[i] as usize;
            let (a, b) = (self.y.w0[i], self.y.w1[i]);
            let (t0, t1) = tmp[r * nx..(r + 2) * nx].split_at_mut(nx);
            for ((u, v), w) in t0.iter_mut().zip(t1.iter_mut()).zip(y_row) {
                *u += a * *w;
                *v += b * *w;
            }
        }
        // Transposed x pass: scatter in ascending target column.
        for r in rows {
            let t = &tmp[r * nx..(r + 1) * nx];
            let s = &mut acc[r * n..(r + 1) * n];
            for (j, t) in t.iter().enumerate() {
                let i = self.x.index[j] as usize;
                s[i] += self.x.w0[j] * *t;
                s[i + 1] += self.x.w1[j] * *t;
            }
        }
    }
}
