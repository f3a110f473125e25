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

/// All-ones lanes where `mask[i] != 0` (the first `LANES` bytes), for `blend` selects.
#[inline(always)]
pub(crate) fn lit_lanes(mask: &[u8]) -> F32s {
    let m: [f32; LANES] = core::array::from_fn(|i| mask[i] as f32);
    F32s::from(m).simd_ne(F32s::ZERO)
}

/// `out[i] = a * u[i] + b * v[i]`.
#[inline]
pub fn blend(out: &mut [f32], u: &[f32], v: &[f32], a: f32, b: f32) {
    let n = out.len().min(u.len()).min(v.len());
    let body = n - n % LANES;
    let (va, vb) = (F32s::splat(a), F32s::splat(b));
    let mut i = 0;
    while i < body {
        store(&mut out[i..], va * load(&u[i..]) + vb * load(&v[i..]));
        i += LANES;
    }
    for ((o, u), v) in out[body..n].iter_mut().zip(&u[body..n]).zip(&v[body..n]) {
        *o = a * *u + b * *v;
    }
}

/// `out[i] = out[i] + (a * u[i] + b * v[i])`.
#[inline]
pub fn blend_add(out: &mut [f32], u: &[f32], v: &[f32], a: f32, b: f32) {
    let n = out.len().min(u.len()).min(v.len());
    let body = n - n % LANES;
    let (va, vb) = (F32s::splat(a), F32s::splat(b));
    let mut i = 0;
    while i < body {
        let o = load(&out[i..]);
        store(&mut out[i..], o + (va * load(&u[i..]) + vb * load(&v[i..])));
        i += LANES;
    }
    for ((o, u), v) in out[body..n].iter_mut().zip(&u[body..n]).zip(&v[body..n]) {
        *o += a * *u + b * *v;
    }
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

/// `out[j] = w0[j] * src[index[j]] + w1[j] * src[index[j] + 1]` for every `j < out.len()`
/// (`index` non-decreasing): the x pass of a bilinear interpolation over one source row
/// (`src` starts at the row; it may run on past it, those values are never selected).
///
/// With AVX-512, sixteen targets at a time whose sources lie in a window of 32: two loads of
/// the window and two lane permutes form `src[index[j]]` and `src[index[j] + 1]`, whatever the
/// pattern of repeated indices (the cone-compressed footprints of high layers repeat one in
/// every few). Elsewhere, and for a window that does not fit, run by run of consecutive
/// indices. Each element is the same two rounded products and one addition either way.
#[inline]
pub fn interpolate(out: &mut [f32], index: &[u32], w0: &[f32], w1: &[f32], src: &[f32]) {
    let n = out.len().min(index.len()).min(w0.len()).min(w1.len());
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    let done = interpolate_permuted(&mut out[..n], &index[..n], &w0[..n], &w1[..n], src);
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
    let done = 0;
    interpolate_runs(&mut out[done..n], &index[done..n], &w0[done..n], &w1[done..n], src);
}

/// [`interpolate`] run by run of consecutive source indices (contiguous reads per run).
#[inline]
fn interpolate_runs(out: &mut [f32], index: &[u32], w0: &[f32], w1: &[f32], src: &[f32]) {
    let n = out.len();
    let mut j0 = 0;
    while j0 < n {
        let i0 = index[j0] as usize;
        let mut j1 = j0 + 1;
        while j1 < n && index[j1] == index[j1 - 1] + 1 {
            j1 += 1;
        }
        let s = &src[i0..i0 + (j1 - j0) + 1];
        let terms = out[j0..j1].iter_mut().zip(&w0[j0..j1]).zip(&w1[j0..j1]);
        for (((o, a), b), (u, v)) in terms.zip(s.iter().zip(&s[1..])) {
            *o = *a * *u + *b * *v;
        }
        j0 = j1;
    }
}

/// The AVX-512 chunks of [`interpolate`]: returns how many leading targets it wrote (whole
/// chunks of 16, up to the first whose window does not fit): each chunk permutes its two
/// operands out of a window of 32 source values.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
#[inline]
fn interpolate_permuted(out: &mut [f32], index: &[u32], w0: &[f32], w1: &[f32], src: &[f32]) -> usize {
    use safe_arch::{add_i32_m512i, add_m512, cast_to_m512_from_m512i, cast_to_m512i_from_m512};
    use safe_arch::{m512, m512i, mul_m512, set_splat_i32_m512i, shuffle_abv_i32_all_m512i, sub_i32_m512i};
    const W: usize = 16;
    let floats = |v: &[f32]| -> m512 {
        let a: [f32; W] = v[..W].try_into().unwrap_or([0.0; W]);
        m512::from(a)
    };
    let one = set_splat_i32_m512i(1);
    let mut j = 0;
    while j + W <= out.len() {
        let base = index[j] as usize;
        let last = index[j + W - 1] as usize;
        if last + 1 - base >= 2 * W || base + 2 * W > src.len() {
            break;
        }
        let lo = cast_to_m512i_from_m512(floats(&src[base..]));
        let hi = cast_to_m512i_from_m512(floats(&src[base + W..]));
        let lanes: [u32; W] = index[j..j + W].try_into().unwrap_or([0; W]);
        let at = sub_i32_m512i(m512i::from(lanes), set_splat_i32_m512i(base as i32));
        let u = cast_to_m512_from_m512i(shuffle_abv_i32_all_m512i(lo, at, hi));
        let v = cast_to_m512_from_m512i(shuffle_abv_i32_all_m512i(lo, add_i32_m512i(at, one), hi));
        let value: [f32; W] = add_m512(mul_m512(floats(&w0[j..]), u), mul_m512(floats(&w1[j..]), v)).into();
        out[j..j + W].copy_from_slice(&value);
        j += W;
    }
    j
}
