//! The 2-D periodized DWT kernels: forward (analysis) and its exact transpose (synthesis).
//!
//! See the module docs of [`crate::wavelet`] for the definitions, the pass order and the sum
//! order; every loop here evaluates exactly those sums, element by element, in that order.
//! Wrapped indices `(2 o + h - k) mod s` and `(t + k - h) mod s` are computed per row (column
//! passes) or come from periodically padded polyphase buffers (row passes), which stays exact
//! when the filter is longer than the signal (the padding then repeats the signal).

use super::{max_levels, row_scratch_len, Wavelet, PAD};
use crate::simd::{load, store, F32s, LANES};

/// A one-buffer scratch of [`super::scratch_len`]`(n)` as the `*_split` kernels take it:
/// the level block (its first `n^2` values) and the rows after it. A scratch too short for
/// that leaves a block or rows too short, which the kernels' preconditions refuse.
fn split_scratch(n: usize, scratch: &mut [f32]) -> (&mut [f32], &mut [f32]) {
    scratch.split_at_mut(n.saturating_mul(n).min(scratch.len()))
}

/// The kernels' preconditions, for a level block of `block` and row buffers of `rows`
/// elements; when false they do nothing.
fn valid_split(levels: u32, n: usize, data: &[f32], block: usize, rows: usize) -> bool {
    n.is_power_of_two()
        && levels <= max_levels(n)
        && n.checked_mul(n) == Some(data.len())
        && block >= data.len()
        && rows >= row_scratch_len(n)
}

/// Calls `$pass::<N>` with `N` = the taps of wavelet `$w` divided by `$per` (1: taps, 2: taps
/// per parity), one instance per wavelet. The match is exhaustive: a new [`Wavelet`] is a
/// compile error here until it has its arm.
macro_rules! per_wavelet {
    ($w:expr, $per:literal, $pass:ident($($arg:expr),* $(,)?)) => {
        match $w {
            Wavelet::Db1 => $pass::<{ Wavelet::Db1.taps() / $per }>($($arg),*),
            Wavelet::Db2 => $pass::<{ Wavelet::Db2.taps() / $per }>($($arg),*),
            Wavelet::Db3 => $pass::<{ Wavelet::Db3.taps() / $per }>($($arg),*),
            Wavelet::Db4 => $pass::<{ Wavelet::Db4.taps() / $per }>($($arg),*),
        }
    };
}

/// `i - 1 mod s` for `i < s`.
#[inline(always)]
fn dec_wrap(i: usize, s: usize) -> usize {
    if i == 0 {
        s - 1
    } else {
        i - 1
    }
}

/// `i + 1 mod s` for `i < s`.
#[inline(always)]
fn inc_wrap(i: usize, s: usize) -> usize {
    if i + 1 == s {
        0
    } else {
        i + 1
    }
}

/// In place: grid values (`n x n`, row-major, row = y) -> Mallat-layout coefficients. `W`.
///
/// `levels` levels of the periodized 2-D DWT with wavelet `w` (see the `wavelet` module): per
/// level the column pass then the row pass on the top-left `s x s` block, `s = n >> l`.
/// `scratch` needs [`super::scratch_len`]`(n)` elements; its contents on entry are irrelevant.
/// Does nothing when a precondition fails (see the module docs).
pub fn forward_2d(w: Wavelet, levels: u32, n: usize, data: &mut [f32], scratch: &mut [f32]) {
    forward_levels(w, levels, 0, n, data, scratch);
}

/// Levels `first .. levels` of [`forward_2d`] (the finer ones already done, for example by
/// [`forward_finest_columns`] and [`forward_finest_rows`] in row blocks).
pub fn forward_levels(w: Wavelet, levels: u32, first: u32, n: usize, data: &mut [f32], scratch: &mut [f32]) {
    let (block, rows) = split_scratch(n, scratch);
    forward_levels_split(w, levels, first, n, data, block, rows);
}

/// `forward_levels` with its scratch in two buffers: `block` (at least `n^2`: each
/// level's intermediate) and `rows` (at least [`row_scratch_len`]`(n)`: the row pass's padded
/// polyphase rows). The same bits. Does nothing when a precondition fails.
pub fn forward_levels_split(
    w: Wavelet,
    levels: u32,
    first: u32,
    n: usize,
    data: &mut [f32],
    block: &mut [f32],
    rows: &mut [f32],
) {
    if !valid_split(levels, n, data, block.len(), rows.len()) {
        return;
    }
    let lo = w.dec_lo();
    let hi = w.dec_hi();
    for l in first..levels {
        let s = n >> l;
        let block = &mut block[..s * s];
        per_wavelet!(w, 1, analysis_columns(lo, hi, n, s, data, block, 0..s / 2));
        per_wavelet!(w, 1, analysis_rows(lo, hi, n, s, block, data, rows, 0..s));
    }
}

/// The preconditions the finest-level passes share (besides their input's length): `n` a
/// power of two of at least 2, `rows` within `0 .. end`, every output holding `rows.len()`
/// rows of `n`, and a row pass's `tmp` at least `2 n + 8` elements.
fn finest_valid(n: usize, rows: &core::ops::Range<usize>, end: usize, outputs: &[usize], tmp: Option<usize>) -> bool {
    let need = rows.len() * n;
    n.is_power_of_two()
        && n >= 2
        && rows.end <= end
        && outputs.iter().all(|&len| len >= need)
        && tmp.is_none_or(|len| len >= 2 * n + 4 * PAD)
}

/// The finest level's column pass of [`forward_2d`] for the output rows `rows` of each band
/// (`rows` within `0 .. n/2`): `data` is the `n x n` grid, `low` and `high` hold rows `rows`
/// and `n/2 + rows` of the level's `n x n` intermediate (the first `n^2` elements of the
/// transform's scratch). Row blocks are independent units with the bits of the whole pass.
pub fn forward_finest_columns(
    w: Wavelet,
    n: usize,
    data: &[f32],
    low: &mut [f32],
    high: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    if data.len() != n * n || !finest_valid(n, &rows, n / 2, &[low.len(), high.len()], None) {
        return;
    }
    let (lo, hi) = (w.dec_lo(), w.dec_hi());
    per_wavelet!(w, 1, analysis_columns_into(lo, hi, n, n, data, low, high, rows));
}

/// The finest level's row pass of [`forward_2d`] for the rows `rows`: `block` is the whole
/// intermediate ([`forward_finest_columns`]), `out` holds rows `rows` of the grid, `tmp`
/// at least `2 n + 8` elements of the block's own.
pub fn forward_finest_rows(
    w: Wavelet,
    n: usize,
    block: &[f32],
    out: &mut [f32],
    tmp: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    if block.len() < n * n || !finest_valid(n, &rows, n, &[out.len()], Some(tmp.len())) {
        return;
    }
    let (lo, hi) = (w.dec_lo(), w.dec_hi());
    per_wavelet!(w, 1, analysis_rows(lo, hi, n, n, block, out, tmp, rows));
}

/// In place: the exact transpose of [`forward_2d`] (= its inverse up to rounding). `W^T = W^-1`.
///
/// Levels from the coarsest to the finest, per level the transposed row pass then the
/// transposed column pass, each output sample a gather in the documented order.
/// `scratch` needs [`super::scratch_len`]`(n)` elements; its contents on entry are irrelevant.
/// Does nothing when a precondition fails (see the module docs).
pub fn inverse_2d(w: Wavelet, levels: u32, n: usize, data: &mut [f32], scratch: &mut [f32]) {
    inverse_levels(w, levels, 0, n, data, scratch);
}

/// Levels `levels - 1` down to `last` of [`inverse_2d`] (the finer ones left, for example for
/// [`inverse_finest_rows`] and [`inverse_finest_columns`] in row blocks).
pub fn inverse_levels(w: Wavelet, levels: u32, last: u32, n: usize, data: &mut [f32], scratch: &mut [f32]) {
    let (block, rows) = split_scratch(n, scratch);
    inverse_levels_split(w, levels, last, n, data, block, rows);
}

/// `inverse_levels` with its scratch in two buffers, as [`forward_levels_split`].
pub fn inverse_levels_split(
    w: Wavelet,
    levels: u32,
    last: u32,
    n: usize,
    data: &mut [f32],
    block: &mut [f32],
    rows: &mut [f32],
) {
    if valid_split(levels, n, data, block.len(), rows.len()) {
        synthesis_levels(w, levels, last, n, None, data, block, rows);
    }
}

/// [`inverse_2d`] out of place: `grid` becomes `W^T coefficients` (both `n x n`), the same
/// bits, without first copying the coefficients into `grid`: each level reads its
/// approximation (the coarser levels' output) from `grid` and its details from
/// `coefficients`. Does nothing when a precondition fails.
pub fn inverse_2d_into(w: Wavelet, levels: u32, n: usize, coefficients: &[f32], grid: &mut [f32], scratch: &mut [f32]) {
    let (block, rows) = split_scratch(n, scratch);
    inverse_2d_into_split(w, levels, n, coefficients, grid, block, rows);
}

/// [`inverse_2d_into`] with its scratch in two buffers, as [`forward_levels_split`].
pub fn inverse_2d_into_split(
    w: Wavelet,
    levels: u32,
    n: usize,
    coefficients: &[f32],
    grid: &mut [f32],
    block: &mut [f32],
    rows: &mut [f32],
) {
    if !valid_split(levels, n, coefficients, block.len(), rows.len()) || grid.len() != coefficients.len() {
        return;
    }
    if levels == 0 {
        grid.copy_from_slice(coefficients);
        return;
    }
    synthesis_levels(w, levels, 0, n, Some(coefficients), grid, block, rows);
}

/// Levels `levels - 1` down to `last` of `W^T` into `grid`: per level the transposed row pass
/// then the transposed column pass. The row pass reads `grid` in place, or, given
/// `coefficients`, reads those, with the approximation of every level but the coarsest taken
/// from `grid` (the coarser levels' output). `block` holds each level's intermediate, `rows`
/// the row pass's padded rows.
#[allow(clippy::too_many_arguments)]
fn synthesis_levels(
    w: Wavelet,
    levels: u32,
    last: u32,
    n: usize,
    coefficients: Option<&[f32]>,
    grid: &mut [f32],
    block: &mut [f32],
    rows: &mut [f32],
) {
    let lo = w.dec_lo();
    let hi = w.dec_hi();
    for l in (last..levels).rev() {
        let s = n >> l;
        let block = &mut block[..s * s];
        let (src, approximation) = match coefficients {
            Some(c) => (c, (l + 1 < levels).then_some(&*grid)),
            None => (&*grid, None),
        };
        per_wavelet!(w, 2, synthesis_rows(lo, hi, n, s, src, approximation, block, rows, 0..s));
        per_wavelet!(w, 2, synthesis_columns(lo, hi, n, s, block, grid, 0..s));
    }
}

/// The finest level's transposed row pass of [`inverse_2d`] for the rows `rows`: `data` the
/// `n x n` coefficients, `out` rows `rows` of the level's `n x n` intermediate, `tmp` at
/// least `2 n + 8` elements of the block's own.
pub fn inverse_finest_rows(
    w: Wavelet,
    n: usize,
    data: &[f32],
    out: &mut [f32],
    tmp: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    if data.len() != n * n || !finest_valid(n, &rows, n, &[out.len()], Some(tmp.len())) {
        return;
    }
    let (lo, hi) = (w.dec_lo(), w.dec_hi());
    per_wavelet!(w, 2, synthesis_rows(lo, hi, n, n, data, None, out, tmp, rows));
}

/// The finest level's transposed column pass of [`inverse_2d`] for the grid rows `rows`:
/// `block` the whole intermediate ([`inverse_finest_rows`]), `out` rows `rows` of the grid.
pub fn inverse_finest_columns(w: Wavelet, n: usize, block: &[f32], out: &mut [f32], rows: core::ops::Range<usize>) {
    if block.len() < n * n || !finest_valid(n, &rows, n, &[out.len()], None) {
        return;
    }
    let (lo, hi) = (w.dec_lo(), w.dec_hi());
    per_wavelet!(w, 2, synthesis_columns(lo, hi, n, n, block, out, rows));
}

/// Column pass (along y): `src` is the top-left `s x s` block of an array of row stride `n`,
/// `dst` an `s x s` array of row stride `s`. Output row `o` (low-pass) and `s/2 + o`
/// (high-pass) accumulate input rows `(2 o + h - k) mod s`, `k` ascending, whole rows at once.
fn analysis_columns<const F: usize>(
    lo: &[f32],
    hi: &[f32],
    n: usize,
    s: usize,
    src: &[f32],
    dst: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    let (dst_a, dst_d) = dst.split_at_mut(s / 2 * s);
    analysis_columns_into::<F>(lo, hi, n, s, src, dst_a, dst_d, rows);
}

/// [`analysis_columns`] for the output rows `rows`, `out_a` and `out_d` holding rows `rows` of
/// the low and the high band (row stride `s`).
///
/// One instance per filter length `F` (const generics), so that the taps unroll.
#[allow(clippy::too_many_arguments)]
fn analysis_columns_into<const F: usize>(
    lo: &[f32],
    hi: &[f32],
    n: usize,
    s: usize,
    src: &[f32],
    dst_a: &mut [f32],
    dst_d: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    let h = F / 2;
    let body = s - s % LANES;
    let (lo, hi): ([f32; F], [f32; F]) = (core::array::from_fn(|k| lo[k]), core::array::from_fn(|k| hi[k]));
    let o0 = rows.start;
    for o in rows {
        let out_a = &mut dst_a[(o - o0) * s..(o - o0 + 1) * s];
        let out_d = &mut dst_d[(o - o0) * s..(o - o0 + 1) * s];
        let mut rows = [0usize; F];
        let mut r = (2 * o + h) % s;
        for row in rows.iter_mut() {
            *row = r * n;
            r = dec_wrap(r, s);
        }
        // Vectors of columns in registers, taps ascending: the same sums as the scalar loop
        // below, lane by lane; two vectors at a time while they fit (four independent sums
        // in flight instead of two), then one.
        let mut c = 0;
        while c + 2 * LANES <= body {
            analysis_column_vectors::<F, 2>(&lo, &hi, src, &rows, c, out_a, out_d);
            c += 2 * LANES;
        }
        while c < body {
            analysis_column_vectors::<F, 1>(&lo, &hi, src, &rows, c, out_a, out_d);
            c += LANES;
        }
        for c in body..s {
            let (mut a, mut d) = (0.0f32, 0.0f32);
            for k in 0..F {
                let x = src[rows[k] + c];
                a += lo[k] * x;
                d += hi[k] * x;
            }
            out_a[c] = a;
            out_d[c] = d;
        }
    }
}

/// `U` vectors of columns from `c` of one output row pair of [`analysis_columns_into`]: the
/// sums over the taps `k` ascending of the input rows `rows[k]`, into `out_a` and `out_d`.
#[inline(always)]
fn analysis_column_vectors<const F: usize, const U: usize>(
    lo: &[f32; F],
    hi: &[f32; F],
    src: &[f32],
    rows: &[usize; F],
    c: usize,
    out_a: &mut [f32],
    out_d: &mut [f32],
) {
    let (mut a, mut d) = ([F32s::ZERO; U], [F32s::ZERO; U]);
    for k in 0..F {
        for u in 0..U {
            let x = load(&src[rows[k] + c + u * LANES..]);
            a[u] += F32s::splat(lo[k]) * x;
            d[u] += F32s::splat(hi[k]) * x;
        }
    }
    for u in 0..U {
        store(&mut out_a[c + u * LANES..], a[u]);
        store(&mut out_d[c + u * LANES..], d[u]);
    }
}

/// Elements per block of the (de)interleaving copies: whole fixed-size arrays, which the
/// compiler turns into vector shuffles.
const SHUFFLE_BLOCK: usize = 8;

/// `out[2 u] = even[u]`, `out[2 u + 1] = odd[u]` (plain copies).
#[inline]
fn interleave(even: &[f32], odd: &[f32], out: &mut [f32]) {
    let mut pairs = out.chunks_exact_mut(2 * SHUFFLE_BLOCK);
    let mut e = even.chunks_exact(SHUFFLE_BLOCK);
    let mut o = odd.chunks_exact(SHUFFLE_BLOCK);
    for ((pair, e), o) in (&mut pairs).zip(&mut e).zip(&mut o) {
        let block: [f32; 2 * SHUFFLE_BLOCK] = core::array::from_fn(|i| if i % 2 == 0 { e[i / 2] } else { o[i / 2] });
        pair.copy_from_slice(&block);
    }
    for ((pair, &e), &o) in pairs.into_remainder().chunks_exact_mut(2).zip(e.remainder()).zip(o.remainder()) {
        pair[0] = e;
        pair[1] = o;
    }
}

/// `even[u] = x[2 u]`, `odd[u] = x[2 u + 1]` (plain copies).
#[inline]
fn deinterleave(x: &[f32], even: &mut [f32], odd: &mut [f32]) {
    let mut pairs = x.chunks_exact(2 * SHUFFLE_BLOCK);
    let mut e = even.chunks_exact_mut(SHUFFLE_BLOCK);
    let mut o = odd.chunks_exact_mut(SHUFFLE_BLOCK);
    for ((pair, e), o) in (&mut pairs).zip(&mut e).zip(&mut o) {
        let evens: [f32; SHUFFLE_BLOCK] = core::array::from_fn(|i| pair[2 * i]);
        let odds: [f32; SHUFFLE_BLOCK] = core::array::from_fn(|i| pair[2 * i + 1]);
        e.copy_from_slice(&evens);
        o.copy_from_slice(&odds);
    }
    for ((pair, e), o) in pairs.remainder().chunks_exact(2).zip(e.into_remainder()).zip(o.into_remainder()) {
        *e = pair[0];
        *o = pair[1];
    }
}

/// Fills the periodic padding of `ext = [PAD pad | len values | PAD pad]` from its interior:
/// afterwards `ext[PAD + i] = interior[i mod len]` for every `i` in `-PAD .. len + PAD`.
fn pad_periodic(ext: &mut [f32], len: usize) {
    for j in 0..PAD {
        ext[j] = ext[PAD + (j + PAD * len - PAD) % len];
        ext[PAD + len + j] = ext[PAD + j % len];
    }
}

/// Row pass (along x): `src` is an `s x s` array of row stride `s`, `dst` the top-left
/// `s x s` block of an array of row stride `n`, `tmp` at least `s + 4 PAD` elements. Within
/// each row, output `o` (low-pass) and `s/2 + o` (high-pass) accumulate inputs
/// `x[(2 o + h - k) mod s]`, `k` ascending. With `h - k = 2 q + p` that input is
/// `phase_p[(o + q) mod s/2]` (`phase_0 = x[0], x[2], ..`, `phase_1 = x[1], x[3], ..`), so each tap
/// is one contiguous, vectorisable loop over `o`.
///
/// One instance per filter length `F` (const generics), so that the taps unroll; each tap's
/// phase and offset are fixed before the rows are visited.
#[allow(clippy::too_many_arguments)]
fn analysis_rows<const F: usize>(
    lo: &[f32],
    hi: &[f32],
    n: usize,
    s: usize,
    src: &[f32],
    dst: &mut [f32],
    tmp: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    let half = s / 2;
    let h = F / 2;
    let width = half + 2 * PAD;
    let (even, rest) = tmp.split_at_mut(width);
    let odd = &mut rest[..width];
    // Tap k reads phase (h - k) mod 2 from offset (h - k + 2 PAD) / 2 (>= 0).
    let taps: [(f32, f32, bool, usize); F] = core::array::from_fn(|k| {
        let shifted = h + 2 * PAD - k;
        (lo[k], hi[k], shifted % 2 == 0, shifted / 2)
    });
    let body = half - half % LANES;
    let r0 = rows.start;
    for r in rows {
        let x = &src[r * s..(r + 1) * s];
        deinterleave(x, &mut even[PAD..PAD + half], &mut odd[PAD..PAD + half]);
        pad_periodic(even, half);
        pad_periodic(odd, half);
        let (out_a, out_d) = dst[(r - r0) * n..(r - r0) * n + s].split_at_mut(half);
        let (even, odd): (&[f32], &[f32]) = (&*even, &*odd);
        let mut o = 0;
        while o < body {
            let (mut a, mut d) = (F32s::ZERO, F32s::ZERO);
            for &(l, g, is_even, start) in &taps {
                let phase = if is_even { even } else { odd };
                let x = load(&phase[start + o..]);
                a += F32s::splat(l) * x;
                d += F32s::splat(g) * x;
            }
            store(&mut out_a[o..], a);
            store(&mut out_d[o..], d);
            o += LANES;
        }
        for o in body..half {
            let (mut a, mut d) = (0.0f32, 0.0f32);
            for &(l, g, is_even, start) in &taps {
                let phase = if is_even { even } else { odd };
                a += l * phase[start + o];
                d += g * phase[start + o];
            }
            out_a[o] = a;
            out_d[o] = d;
        }
    }
}

/// Transposed row pass: `src` is the top-left `s x s` block (row stride `n`) holding, per row,
/// `s/2` approximations `a` then `s/2` details `d`; `dst` is `s x s` with row stride `s`;
/// `tmp` at least `2 s + 4 PAD` elements. With `approximation`, rows `0 .. s/2` take their
/// `a` from it instead (same layout: the coarser levels' output of an out-of-place
/// transform). Output `x[2 u + p]` gathers, `k` ascending over the
/// taps with `p + k - h = 2 r` even, `lo[k] * a[(u + r) mod s/2]` then
/// `hi[k] * d[(u + r) mod s/2]`: the documented gather with the odd-`m` taps skipped.
///
/// One instance per half filter length `T` (const generics), so that the taps unroll: per
/// parity `p`, the `T` taps `k = (h + p) mod 2, + 2, ..` ascending, each with its weights and
/// its offset into the padded `a` and `d` rows, fixed before the rows are visited.
#[allow(clippy::too_many_arguments)]
fn synthesis_rows<const T: usize>(
    lo: &[f32],
    hi: &[f32],
    n: usize,
    s: usize,
    src: &[f32],
    approximation: Option<&[f32]>,
    dst: &mut [f32],
    tmp: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    let half = s / 2;
    let h = T;
    let width = half + 2 * PAD;
    let (a_ext, rest) = tmp.split_at_mut(width);
    let (d_ext, rest) = rest.split_at_mut(width);
    let (y_even, rest) = rest.split_at_mut(half);
    let y_odd = &mut rest[..half];
    // Taps k = (h + p) mod 2, + 2, ..: p + k - h + 2 PAD = 2 (r + PAD) >= 0.
    let parity = |p: usize| -> [(f32, f32, usize); T] {
        core::array::from_fn(|j| {
            let k = (h + p) % 2 + 2 * j;
            (lo[k], hi[k], (p + k + 2 * PAD - h) / 2)
        })
    };
    let taps = [parity(0), parity(1)];
    let body = half - half % LANES;
    let r0 = rows.start;
    for r in rows {
        let (a, d) = src[r * n..r * n + s].split_at(half);
        let a = match approximation {
            Some(grid) if r < half => &grid[r * n..r * n + half],
            _ => a,
        };
        a_ext[PAD..PAD + half].copy_from_slice(a);
        d_ext[PAD..PAD + half].copy_from_slice(d);
        pad_periodic(a_ext, half);
        pad_periodic(d_ext, half);
        for (p, taps) in taps.iter().enumerate() {
            let y: &mut [f32] = if p == 0 { &mut *y_even } else { &mut *y_odd };
            let mut u = 0;
            while u < body {
                let mut acc = F32s::ZERO;
                for &(l, g, start) in taps {
                    let at = start + u;
                    acc += F32s::splat(l) * load(&a_ext[at..]);
                    acc += F32s::splat(g) * load(&d_ext[at..]);
                }
                store(&mut y[u..], acc);
                u += LANES;
            }
            for (u, yv) in y.iter_mut().enumerate().skip(body) {
                let mut acc = 0.0f32;
                for &(l, g, start) in taps {
                    let at = start + u;
                    acc += l * a_ext[at];
                    acc += g * d_ext[at];
                }
                *yv = acc;
            }
        }
        interleave(y_even, y_odd, &mut dst[(r - r0) * s..(r - r0 + 1) * s]);
    }
}

/// Transposed column pass: `src` is `s x s` with row stride `s` (rows `0..s/2` low-pass,
/// `s/2..s` high-pass); `dst` the top-left `s x s` block of an array of row stride `n`.
/// Output row `t` gathers, `k` ascending, rows `o = ((t + k - h) mod s) / 2` where that index
/// is even, whole rows at once.
///
/// One instance per half filter length `T` (const generics): of the `2 T` consecutive indices
/// `m` of an output row exactly `T` are even.
fn synthesis_columns<const T: usize>(
    lo: &[f32],
    hi: &[f32],
    n: usize,
    s: usize,
    src: &[f32],
    dst: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    let half = s / 2;
    let f = 2 * T;
    let h = T;
    let m0 = s - h % s;
    let body = s - s % LANES;
    let (src_a, src_d) = src.split_at(half * s);
    let t0 = rows.start;
    for t in rows {
        let out = &mut dst[(t - t0) * n..(t - t0) * n + s];
        // The (weights, source row) of this output row's taps with an even index, ascending:
        // exactly `T` of the `2 T` consecutive indices (`s` is even, so wrapping keeps the
        // parities alternating), so the array is full and the tap loops unroll.
        let mut taps = [(0.0f32, 0.0f32, 0usize); T];
        let mut count = 0;
        let mut m = (t + m0) % s;
        for k in 0..f {
            if m % 2 == 0 && count < T {
                taps[count] = (lo[k], hi[k], (m / 2) * s);
                count += 1;
            }
            m = inc_wrap(m, s);
        }
        let rows: [(&[f32], &[f32]); T] = core::array::from_fn(|j| {
            let row = taps[j].2;
            (&src_a[row..row + s], &src_d[row..row + s])
        });
        let weights: [(F32s, F32s); T] = core::array::from_fn(|j| (F32s::splat(taps[j].0), F32s::splat(taps[j].1)));
        let mut c = 0;
        while c < body {
            let mut y = F32s::ZERO;
            for (&(l, g), &(a, d)) in weights.iter().zip(&rows) {
                y += l * load(&a[c..]);
                y += g * load(&d[c..]);
            }
            store(&mut out[c..], y);
            c += LANES;
        }
        for (c, out) in out.iter_mut().enumerate().skip(body) {
            let mut y = 0.0f32;
            for &(l, g, row) in &taps {
                y += l * src_a[row + c];
                y += g * src_d[row + c];
            }
            *out = y;
        }
    }
}
