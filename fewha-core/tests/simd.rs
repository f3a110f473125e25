//! The `wide` row helpers and the vector Shack-Hartmann kernels equal their scalar
//! definitions bit for bit (any length, so both the vector body, 8 or 16 lanes as the build
//! has them, and the scalar tail are covered, and any f32 bit pattern, NaN and infinities
//! included; a NaN result must be a NaN, of any payload: which operand's payload an add of
//! two NaNs keeps is the hardware's and the operand order LLVM chose, not the definition's).
#![allow(clippy::panic, clippy::unwrap_used)]

use fewha_core::internals::simd::{add_scaled, add_weighted_pair, scaled_from_zero};
use proptest::prelude::*;

/// The bits of each value, every NaN as the one canonical quiet NaN.
fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| if x.is_nan() { f32::NAN.to_bits() } else { x.to_bits() }).collect()
}

fn vectors(n: usize) -> impl Strategy<Value = (Vec<f32>, Vec<f32>, Vec<f32>)> {
    let any = prop_oneof![4 => -1e3f32..1e3, 1 => any::<u32>().prop_map(f32::from_bits)];
    (prop::collection::vec(any.clone(), n), prop::collection::vec(any.clone(), n), prop::collection::vec(any, n))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn helpers_equal_the_scalar_definition((u, v, o) in (0usize..70).prop_flat_map(vectors), a in -4.0f32..4.0, b in -4.0f32..4.0) {
        let mut simd = o.clone();
        scaled_from_zero(&mut simd, &u, a);
        let scalar: Vec<f32> = u.iter().map(|u| 0.0 + a * *u).collect();
        prop_assert_eq!(bits(&simd), bits(&scalar));

        let mut simd = o.clone();
        add_scaled(&mut simd, &u, b);
        let scalar: Vec<f32> = o.iter().zip(&u).map(|(o, u)| *o + b * *u).collect();
        prop_assert_eq!(bits(&simd), bits(&scalar));

        // Per-element weights (the run-wise transposed x pass): u, v as weights too.
        let mut simd = o.clone();
        add_weighted_pair(&mut simd, &v, &u, &u, &v);
        let scalar: Vec<f32> = (0..u.len()).map(|i| (o[i] + v[i] * u[i]) + u[i] * v[i]).collect();
        prop_assert_eq!(bits(&simd), bits(&scalar));
    }
}

/// The Shack-Hartmann module docs transcribed naively: per subaperture, each fine column's lit
/// cells' slopes summed top to bottom from 0, the column sums left to right from 0, times the
/// scale (0 when the scale is 0).
fn naive_gamma(ns: usize, k: usize, lit: &[u8], scale: &[f32], w: &[f32]) -> Vec<f32> {
    let (nf, nn) = (ns * k, ns * k + 1);
    let mut out = vec![0.0f32; 2 * ns * ns];
    for s in 0..ns * ns {
        let (si, sj) = (s / ns, s % ns);
        let (mut x, mut y) = (0.0f32, 0.0f32);
        for j in sj * k..(sj + 1) * k {
            let (mut column_x, mut column_y) = (0.0f32, 0.0f32);
            for i in si * k..(si + 1) * k {
                let (a, b, c, e) = (w[i * nn + j], w[i * nn + j + 1], w[(i + 1) * nn + j], w[(i + 1) * nn + j + 1]);
                let on = lit[i * nf + j] != 0;
                column_x += if on { ((b - a) + (e - c)) * 0.5 } else { 0.0 };
                column_y += if on { ((c - a) + (e - b)) * 0.5 } else { 0.0 };
            }
            x += column_x;
            y += column_y;
        }
        out[s] = if scale[s] == 0.0 { 0.0 } else { scale[s] * x };
        out[ns * ns + s] = if scale[s] == 0.0 { 0.0 } else { scale[s] * y };
    }
    out
}

/// Gamma^T per node: cells (p-1, q-1), (p-1, q), (p, q-1), (p, q) in that order.
fn naive_gamma_adjoint(ns: usize, k: usize, lit: &[u8], scale: &[f32], g: &[f32]) -> Vec<f32> {
    let (nf, nn) = (ns * k, ns * k + 1);
    let cell = |i: isize, j: isize| -> (f32, f32) {
        if i < 0 || j < 0 || i >= nf as isize || j >= nf as isize || lit[i as usize * nf + j as usize] == 0 {
            return (0.0, 0.0);
        }
        let s = (i as usize / k) * ns + j as usize / k;
        (scale[s] * g[s], scale[s] * g[ns * ns + s])
    };
    let mut out = vec![0.0f32; nn * nn];
    for p in 0..nn as isize {
        for q in 0..nn as isize {
            let (a, a1, b, b1) = (cell(p - 1, q - 1), cell(p - 1, q), cell(p, q - 1), cell(p, q));
            let mut acc = 0.0f32;
            acc += (a.0 + a.1) * 0.5;
            acc += (a1.1 - a1.0) * 0.5;
            acc += (b.0 - b.1) * 0.5;
            acc -= (b1.0 + b1.1) * 0.5;
            out[p as usize * nn + q as usize] = acc;
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    /// The vector Gamma and Gamma^T equal the naive transcription bit for bit, for any size
    /// (body and tail), mask and scale: small k, and the NGS' large k with fine rows longer
    /// than one chunk of column sums.
    #[test]
    fn shack_hartmann_equals_the_naive_definition(
        (ns, k) in prop_oneof![(1usize..20, 1usize..4), (1usize..4, 20usize..90)],
        seed in any::<u64>(),
    ) {
        use fewha_core::internals::operators::shack_hartmann::ShackHartmann;
        let (nf, nn) = (ns * k, ns * k + 1);
        let mut state = seed | 1;
        let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
        let lit: Vec<u8> = (0..nf * nf).map(|_| (next() % 4 != 0) as u8).collect();
        let scale: Vec<f32> = (0..ns * ns).map(|_| if next() % 5 == 0 { 0.0 } else { (next() % 1000) as f32 * 1e-3 }).collect();
        let wave: Vec<f32> = (0..nn * nn).map(|_| (next() % 20001) as f32 * 1e-2 - 100.0).collect();
        let slopes: Vec<f32> = (0..2 * ns * ns).map(|_| (next() % 2001) as f32 * 1e-2 - 10.0).collect();
        let sh = ShackHartmann { subapertures: ns, k, illuminated: &lit, scale: &scale };
        let mut out = vec![f32::NAN; 2 * ns * ns];
        sh.apply(&wave, &mut out);
        prop_assert_eq!(bits(&out), bits(&naive_gamma(ns, k, &lit, &scale, &wave)));
        let mut adjoint = vec![f32::NAN; nn * nn];
        let mut scratch = vec![f32::NAN; ShackHartmann::adjoint_scratch_len(nf)];
        sh.apply_adjoint(&slopes, &mut adjoint, &mut scratch);
        prop_assert_eq!(bits(&adjoint), bits(&naive_gamma_adjoint(ns, k, &lit, &scale, &slopes)));
    }
}
