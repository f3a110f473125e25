//! Lane-wise vector helpers for the row passes of the kernels, at the build's SIMD width.
//!
//! [`F32s`] is `wide::f32x16` when the build targets AVX-512 (`target_feature = "avx512f"`,
//! as the host's native builds do on such a CPU) and `wide::F32s` everywhere else (AVX2,
//! SSE, NEON, or plain scalar arrays on a microcontroller): `wide` picks the instructions
//! at compile time, so the width is a property of the build.
//!
//! Only lane-wise multiply and add are used (docs/design.md §3.9): each lane computes exactly the
//! scalar expression of the same element, in the same order, so a helper gives the same bits
//! as its scalar definition (next to each helper) on every target and at every width; the
//! tail shorter than [`LANES`] runs the scalar definition itself. No `mul_add`, no horizontal
//! reductions.

/// The vector type of the kernels' row passes in this build.
#[cfg(target_feature = "avx512f")]
pub type F32s = wide::f32x16;
/// The vector type of the kernels' row passes in this build.
#[cfg(not(target_feature = "avx512f"))]
pub type F32s = wide::f32x8;

/// Lanes of [`F32s`].
pub const LANES: usize = core::mem::size_of::<F32s>() / core::mem::size_of::<f32>();

#[inline(always)]
pub(crate) fn load(s: &[f32]) -> F32s {
    let mut a = [0.0f32; LANES];
    a.copy_from_slice(&s[..LANES]);
    F32s::from(a)
}

#[inline(always)]
pub(crate) fn store(d: &mut [f32], v: F32s) {
    d[..LANES].copy_from_slice(&v.to_array());
}

/// One element or one vector of [`LANES`] elements: what the column-chunk loops of the
/// kernels (docs/design.md §3.1) are written over, so a vector chunk and a scalar column run the
/// same expression.
pub(crate) trait Lanes: Copy + core::ops::Add<Output = Self> + core::ops::Mul<Output = Self> {
    /// All zeros.
    const ZERO: Self;
    /// Every lane `a`.
    fn splat(a: f32) -> Self;
    /// The first elements of `s` (one, or [`LANES`]).
    fn load(s: &[f32]) -> Self;
    /// Into the first elements of `d`.
    fn store(self, d: &mut [f32]);
}

impl Lanes for f32 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn splat(a: f32) -> Self {
        a
    }
    #[inline(always)]
    fn load(s: &[f32]) -> Self {
        s[0]
    }
    #[inline(always)]
    fn store(self, d: &mut [f32]) {
        d[0] = self;
    }
}

impl Lanes for F32s {
    const ZERO: Self = F32s::ZERO;
    #[inline(always)]
    fn splat(a: f32) -> Self {
        F32s::splat(a)
    }
    #[inline(always)]
    fn load(s: &[f32]) -> Self {
        load(s)
    }
    #[inline(always)]
    fn store(self, d: &mut [f32]) {
        store(d, self)
    }
}

/// All-ones lanes where `mask[i] != 0` (the first `LANES` bytes), for `blend` selects.
#[inline(always)]
pub(crate) fn lit_lanes(mask: &[u8]) -> F32s {
    let m: [f32; LANES] = core::array::from_fn(|i| mask[i] as f32);
    F32s::from(m).simd_ne(F32s::ZERO)
}

/// `out[i] = 0 + a * u[i]` (the first term of a sum that starts from zero: `0 + x` is `x`
/// except that it turns `-0` into `+0`, which the sum's definition includes).
#[inline]
pub fn scaled_from_zero(out: &mut [f32], u: &[f32], a: f32) {
    let n = out.len().min(u.len());
    let body = n - n % LANES;
    let va = F32s::splat(a);
    let mut i = 0;
    while i < body {
        store(&mut out[i..], F32s::ZERO + va * load(&u[i..]));
        i += LANES;
    }
    for (o, u) in out[body..n].iter_mut().zip(&u[body..n]) {
        *o = 0.0 + a * *u;
    }
}

/// `out[i] = out[i] + a * u[i]`.
#[inline]
pub fn add_scaled(out: &mut [f32], u: &[f32], a: f32) {
    let n = out.len().min(u.len());
    let body = n - n % LANES;
    let va = F32s::splat(a);
    let mut i = 0;
    while i < body {
        let o = load(&out[i..]);
        store(&mut out[i..], o + va * load(&u[i..]));
        i += LANES;
    }
    for (o, u) in out[body..n].iter_mut().zip(&u[body..n]) {
        *o += a * *u;
    }
}

/// `out[i] = (out[i] + a[i] * u[i]) + b[i] * v[i]` (the transposed x pass within a run: each
/// source point receives the `w1` term of the target before it, then the `w0` term of its own).
#[inline]
pub fn add_weighted_pair(out: &mut [f32], a: &[f32], u: &[f32], b: &[f32], v: &[f32]) {
    let n = out.len().min(a.len()).min(b.len()).min(u.len()).min(v.len());
    let body = n - n % LANES;
    let mut i = 0;
    while i < body {
        let o = load(&out[i..]);
        store(&mut out[i..], (o + load(&a[i..]) * load(&u[i..])) + load(&b[i..]) * load(&v[i..]));
        i += LANES;
    }
    for i in body..n {
        out[i] = (out[i] + a[i] * u[i]) + b[i] * v[i];
    }
}

/// A chunk of [`LANES`] interpolation targets whose sources lie in a window of `2 * LANES`
/// source values from the first target's: with AVX-512 each row's pair of operands is two
/// loads of the window and two lane permutes, whatever the pattern of repeated indices (the
/// cone-compressed footprints of high layers repeat one in every few).
#[derive(Clone, Copy)]
pub(crate) struct Window {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    at: safe_arch::m512i,
}

impl Window {
    /// The window of the targets `index[..LANES]` (non-decreasing) in a row of `n` source
    /// values, and the source value it starts at, where this build has lane permutes and the
    /// sources fit. The window starts at the first target's source, or earlier where that
    /// would run past the row's end (a coarse source, such as a mirror's actuator grid).
    #[inline(always)]
    pub(crate) fn of(index: &[u32], n: usize) -> Option<(Self, usize)> {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
        {
            use safe_arch::{m512i, set_splat_i32_m512i, sub_i32_m512i};
            let lanes: [u32; LANES] = index.get(..LANES)?.try_into().ok()?;
            let base = (lanes[0] as usize).min(n.checked_sub(2 * LANES)?);
            if lanes[LANES - 1] as usize + 1 - base >= 2 * LANES {
                return None;
            }
            let at = sub_i32_m512i(m512i::from(lanes), set_splat_i32_m512i(base as i32));
            Some((Self { at }, base))
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
        {
            let _ = (index, n);
            None
        }
    }

    /// `w0[j] * src[at[j]] + w1[j] * src[at[j] + 1]` per lane (`src` starts at the window and
    /// holds at least `2 * LANES` values).
    #[inline(always)]
    pub(crate) fn interpolate(&self, w0: F32s, w1: F32s, src: &[f32]) -> F32s {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
        {
            use safe_arch::{add_i32_m512i, cast_to_m512_from_m512i, cast_to_m512i_from_m512, m512};
            use safe_arch::{set_splat_i32_m512i, shuffle_abv_i32_all_m512i};
            let floats =
                |v: &[f32]| -> m512 { m512::from(<[f32; LANES]>::try_from(&v[..LANES]).unwrap_or([0.0; LANES])) };
            let lo = cast_to_m512i_from_m512(floats(src));
            let hi = cast_to_m512i_from_m512(floats(&src[LANES..]));
            let u = cast_to_m512_from_m512i(shuffle_abv_i32_all_m512i(lo, self.at, hi));
            let next = add_i32_m512i(self.at, set_splat_i32_m512i(1));
            let v = cast_to_m512_from_m512i(shuffle_abv_i32_all_m512i(lo, next, hi));
            let (u, v): ([f32; LANES], [f32; LANES]) = (u.into(), v.into());
            w0 * F32s::from(u) + w1 * F32s::from(v)
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
        {
            let _ = (w0, w1, src);
            F32s::ZERO
        }
    }
}

/// Most targets and source points per row of [`interpolate_adjoint_rows`].
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
const ADJOINT_CAP: usize = 1024;

/// The transposed x pass of a bilinear interpolation as a gather, for the rows `rows`:
/// `acc[r][i] += w1[j] t[r][j]` for the targets `j` with `index[j] = i - 1`, then
/// `+= w0[j] t[r][j]` for those with `index[j] = i`, each group in ascending `j` (the order of
/// the scatter in ascending target, so the same bits). `acc` has row stride `n`, `tmp` row
/// stride `index.len()`.
///
/// With AVX-512, sixteen source points at a time, chunk by chunk over all the rows: a
/// chunk's (at most four) terms per source come from a window of 32 targets, so its lane
/// permutes, presence masks and window weights are formed once and held in registers, and
/// each row forms the window's products `w t` and adds the permuted terms under the masks. A
/// ragged end is the last sixteen sources with the lanes an earlier chunk did masked off.
/// Returns false, having done nothing, where that does not apply (no AVX-512, fewer than 32
/// targets or 16 sources, a source interval holding more than two targets, or rows beyond the
/// capacity): the caller then scatters.
#[allow(clippy::too_many_arguments)]
// The integer compare's operator constant is stable since Rust 1.89, like every AVX-512
// intrinsic `wide` itself uses in these builds: an AVX-512 build needs 1.89 either way.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "avx512f"), allow(clippy::incompatible_msrv))]
pub fn interpolate_adjoint_rows(
    acc: &mut [f32],
    n: usize,
    rows: core::ops::Range<usize>,
    tmp: &[f32],
    index: &[u32],
    w0: &[f32],
    w1: &[f32],
) -> bool {
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
    {
        let _ = (acc, n, rows, tmp, index, w0, w1);
        false
    }
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    {
        use safe_arch::{add_i32_m512i, add_m512, blend_varying_m512, cast_to_m512_from_m512i, mul_m512};
        use safe_arch::{cast_to_m512i_from_m512, cmp_int_op, cmp_op_mask_i32, m512, m512i, mmask16};
        use safe_arch::{set_splat_i32_m512i, shuffle_abv_i32_all_m512i, sub_i32_m512i};
        const W: usize = 16;
        let nt = index.len().min(w0.len()).min(w1.len());
        if nt < 2 * W || nt + 2 * W > ADJOINT_CAP {
            return false;
        }
        // Sources lo..hi; `first[k]` is the first target whose index is at least i = lo + k - 1.
        let lo = index[0] as usize;
        let hi = index[nt - 1] as usize + 2;
        let count = hi - lo + 2 * W + 2;
        if hi - lo < W || count > ADJOINT_CAP || hi > n || rows.end * n > acc.len() || rows.end * nt > tmp.len() {
            return false;
        }
        let mut first = [0u32; ADJOINT_CAP];
        let mut j = 0;
        for (k, f) in first[..count].iter_mut().enumerate() {
            while j < nt && (index[j] as usize) + 1 < lo + k {
                j += 1;
            }
            *f = j as u32;
        }
        if first[..count].windows(2).any(|f| f[1] - f[0] > 2) {
            return false;
        }
        let word = |v: &[u32]| -> m512i { m512i::from(<[u32; W]>::try_from(&v[..W]).unwrap_or([0; W])) };
        let floats = |v: &[f32]| -> m512 { m512::from(<[f32; W]>::try_from(&v[..W]).unwrap_or([0.0; W])) };
        let one = set_splat_i32_m512i(1);
        let lt = |x: m512i, y: m512i| cmp_op_mask_i32::<{ cmp_int_op!(Lt) }>(x, y);
        // Source i gets the terms of targets first[k-1]..first[k] (w1) then first[k]..first[k+1]
        // (w0), k = i - lo + 1: the scalar definition, for sources no chunk covers.
        let source = |acc: &mut [f32], i: usize| {
            let k = i - lo + 1;
            let (a, b, c) = (first[k - 1] as usize, first[k] as usize, first[k + 1] as usize);
            for r in rows.clone() {
                let t = &tmp[r * nt..(r + 1) * nt];
                let s = &mut acc[r * n + i];
                for j in a..b {
                    *s += w1[j] * t[j];
                }
                for j in b..c {
                    *s += w0[j] * t[j];
                }
            }
        };
        // Chunks of W sources from `lo`, then the ragged end's last W sources with the lanes
        // below `done` masked off.
        let chunk = |acc: &mut [f32], i: usize, done: usize| {
            let k = i - lo + 1;
            // The window of targets, kept inside the row of `nt`.
            let base = (first[k - 1] as usize).min(nt - 2 * W);
            if first[k + W] as usize - base > 2 * W {
                for i in done.max(i)..i + W {
                    source(acc, i);
                }
                return;
            }
            let (previous, current, next) = (word(&first[k - 1..]), word(&first[k..]), word(&first[k + 1..]));
            let at = set_splat_i32_m512i(base as i32);
            let (s1, s3) = (sub_i32_m512i(previous, at), sub_i32_m512i(current, at));
            let keep: mmask16 = if done > i { !0u16 << (done - i) } else { !0 };
            let terms = [
                (true, s1, lt(previous, current) & keep),
                (true, add_i32_m512i(s1, one), lt(add_i32_m512i(previous, one), current) & keep),
                (false, s3, lt(current, next) & keep),
                (false, add_i32_m512i(s3, one), lt(add_i32_m512i(current, one), next) & keep),
            ];
            let (a_lo, a_hi) = (floats(&w0[base..]), floats(&w0[base + W..]));
            let (b_lo, b_hi) = (floats(&w1[base..]), floats(&w1[base + W..]));
            for r in rows.clone() {
                let t = &tmp[r * nt + base..];
                let (t_lo, t_hi) = (floats(t), floats(&t[W..]));
                let (c0_lo, c0_hi) =
                    (cast_to_m512i_from_m512(mul_m512(a_lo, t_lo)), cast_to_m512i_from_m512(mul_m512(a_hi, t_hi)));
                let (c1_lo, c1_hi) =
                    (cast_to_m512i_from_m512(mul_m512(b_lo, t_lo)), cast_to_m512i_from_m512(mul_m512(b_hi, t_hi)));
                let out = &mut acc[r * n + i..r * n + i + W];
                let mut v = floats(out);
                for (of_w1, slot, present) in terms {
                    let (low, high) = if of_w1 { (c1_lo, c1_hi) } else { (c0_lo, c0_hi) };
                    let term = cast_to_m512_from_m512i(shuffle_abv_i32_all_m512i(low, slot, high));
                    v = blend_varying_m512(v, add_m512(v, term), present);
                }
                let v: [f32; W] = v.into();
                out.copy_from_slice(&v);
            }
        };
        let mut i = lo;
        while i + W <= hi {
            chunk(acc, i, i);
            i += W;
        }
        if i < hi {
            chunk(acc, hi - W, i);
        }
        true
    }
}
