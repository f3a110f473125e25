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
