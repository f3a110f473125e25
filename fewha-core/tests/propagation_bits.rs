//! The propagation kernels against their scalar definitions, bit for bit (docs/design.md §3.1,
//! §3.9): `P` (assigned and accumulated) and `P^T` on random separable interpolations (any
//! pattern of consecutive, repeated and skipped source indices, zero and negative weights,
//! signed zeros in the data) and on any block of rows. Every fast path of the kernels (vector
//! chunks over consecutive sources, permuted windows, fused transposed passes, the gather of
//! cone-compressed footprints) must give exactly these bits.
#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)]

use fewha_core::internals::operators::propagation::{Axis, Separable};
use proptest::prelude::*;

/// One axis: its index (non-decreasing) and weights.
#[derive(Clone, Debug)]
struct AxisTable {
    index: Vec<u32>,
    w0: Vec<f32>,
    w1: Vec<f32>,
}

impl AxisTable {
    fn axis(&self) -> Axis<'_> {
        Axis { index: &self.index, w0: &self.w0, w1: &self.w1 }
    }
}

/// A value for the data or weights: mostly ordinary, sometimes an exact `+0`, `-0` or `1`.
fn value() -> impl Strategy<Value = f32> {
    prop_oneof![8 => -2.0f32..2.0, 1 => Just(0.0f32), 1 => Just(-0.0f32), 1 => Just(1.0f32)]
}

/// How an axis's index steps.
#[derive(Clone, Copy, Debug)]
enum Steps {
    /// Always by 1 (no compression).
    Consecutive,
    /// By 0 or 1, a 0 never twice in a row: at most two targets per source interval (a
    /// cone-compressed footprint, where the adjoint's gather applies).
    Pairs,
    /// By 0, 1 or 2 (repeats and skips: any pattern).
    Any,
    /// By 0 and 1 in turn: every source interval holds two targets (a footprint compressed to
    /// one half, beyond what the adjoint's permuted window holds).
    Halving,
}

/// An axis of `targets` points whose index starts at `start` and steps as `Steps` says.
fn axis(targets: usize) -> impl Strategy<Value = (AxisTable, usize)> {
    let steps = prop::collection::vec(prop_oneof![6 => Just(1u32), 2 => Just(0u32), 1 => Just(2u32)], targets);
    let kind = prop_oneof![Just(Steps::Consecutive), Just(Steps::Pairs), Just(Steps::Any), Just(Steps::Halving)];
    (0u32..6, steps, kind, prop::collection::vec(value(), targets), prop::collection::vec(value(), targets)).prop_map(
        move |(start, steps, kind, w0, w1)| {
            let mut index: Vec<u32> = Vec::with_capacity(targets);
            let mut i = start;
            for (k, s) in steps.iter().enumerate() {
                if k > 0 {
                    let repeated = k > 1 && index[k - 1] == index[k - 2];
                    i += match kind {
                        Steps::Consecutive => 1,
                        Steps::Pairs if repeated => 1,
                        Steps::Pairs => (*s).min(1),
                        Steps::Any => *s,
                        Steps::Halving => (k % 2 == 0).into(),
                    };
                }
                index.push(i);
            }
            let source_n = *index.last().unwrap() as usize + 2 + start as usize % 3;
            (AxisTable { index, w0, w1 }, source_n)
        },
    )
}

/// A separable interpolation with a square source grid large enough for both axes.
fn interpolation() -> impl Strategy<Value = (AxisTable, AxisTable, usize)> {
    (1usize..90, 1usize..40)
        .prop_flat_map(|(nx, ny)| (axis(nx), axis(ny)))
        .prop_map(|((x, nx_source), (y, ny_source))| (x, y, nx_source.max(ny_source)))
}

/// `P src`, element by element, as docs/design.md §3.1 defines it: the x pass, then the y
/// pass `w0y t[iy] + w1y t[iy + 1]`, added to `out` as `out + (..)` when accumulating.
fn forward_definition(p: &Separable, src: &[f32], out: &mut [f32], accumulate: bool, rows: std::ops::Range<usize>) {
    let (n, nx) = (p.source_n, p.x.len());
    let t = |r: usize, j: usize| {
        let i = p.x.index[j] as usize;
        p.x.w0[j] * src[r * n + i] + p.x.w1[j] * src[r * n + i + 1]
    };
    for (k, i) in rows.enumerate() {
        let r = p.y.index[i] as usize;
        for j in 0..nx {
            let value = p.y.w0[i] * t(r, j) + p.y.w1[i] * t(r + 1, j);
            let o = &mut out[k * nx + j];
            *o = if accumulate { *o + value } else { value };
        }
    }
}

/// `acc += P^T y` for the source rows `rows` (`acc` holds them): the transposed y pass as a
/// scatter of every target row in ascending order into a zeroed row (its first term `0 + x`),
/// then the transposed x pass as a scatter in ascending target column.
fn adjoint_definition(p: &Separable, y: &[f32], acc: &mut [f32], rows: std::ops::Range<usize>) {
    let (n, nx, ny) = (p.source_n, p.x.len(), p.y.len());
    for (k, r) in rows.enumerate() {
        let mut t = vec![0.0f32; nx];
        let mut fed = false;
        for i in 0..ny {
            let iy = p.y.index[i] as usize;
            let w = if iy == r {
                p.y.w0[i]
            } else if iy + 1 == r {
                p.y.w1[i]
            } else {
                continue;
            };
            for (t, y) in t.iter_mut().zip(&y[i * nx..(i + 1) * nx]) {
                *t = if fed { *t + w * *y } else { 0.0 + w * *y };
            }
            fed = true;
        }
        if !fed && !(p.y.index[0] as usize..p.y.index[ny - 1] as usize + 2).contains(&r) {
            continue; // outside the rows any target touches: left as it is
        }
        let row = &mut acc[k * n..(k + 1) * n];
        for (j, t) in t.iter().enumerate() {
            let i = p.x.index[j] as usize;
            row[i] += p.x.w0[j] * *t;
            row[i + 1] += p.x.w1[j] * *t;
        }
    }
}

fn data(seed: u64, len: usize) -> Vec<f32> {
    let mut s = seed | 1;
    (0..len)
        .map(|k| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            match s % 11 {
                0 => 0.0,
                1 => -0.0,
                _ => (s >> 40) as f32 / (1u64 << 23) as f32 - 1.0 + k as f32 * 1e-3,
            }
        })
        .collect()
}

/// Where `a` and `b` first differ in bits (`None`: nowhere), with both values.
fn first_difference(a: &[f32], b: &[f32]) -> Option<(usize, f32, f32)> {
    a.iter().zip(b).enumerate().find(|(_, (a, b))| a.to_bits() != b.to_bits()).map(|(k, (a, b))| (k, *a, *b))
}

/// Runs `fast` and `slow` on the row blocks `0..len`, `start..len` and `0..start` of an output
/// of `width` elements per row (the same pseudo-random contents before both) and compares
/// their bits.
fn same_on_blocks(
    (len, width, start): (usize, usize, usize),
    seed: u64,
    fast: impl Fn(std::ops::Range<usize>, &mut [f32]),
    slow: impl Fn(std::ops::Range<usize>, &mut [f32]),
) -> Result<(), TestCaseError> {
    for rows in [0..len, start..len, 0..start] {
        let before = data(seed, rows.len() * width);
        let (mut a, mut b) = (before.clone(), before);
        fast(rows.clone(), &mut a);
        slow(rows.clone(), &mut b);
        prop_assert_eq!(first_difference(&a, &b), None, "rows {:?} of {}", rows, len);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn forward_is_its_definition((x, y, n) in interpolation(), seed in any::<u64>(), cut in 0.0f64..1.0, accumulate in any::<bool>()) {
        let p = Separable { source_n: n, x: x.axis(), y: y.axis() };
        let (nx, ny) = (p.x.len(), p.y.len());
        let src = data(seed, n * n);
        same_on_blocks(
            (ny, nx, (cut * ny as f64) as usize),
            seed ^ 0x55,
            |rows, out| p.apply_rows(&src, out, accumulate, rows),
            |rows, out| forward_definition(&p, &src, out, accumulate, rows),
        )?;
    }

    #[test]
    fn adjoint_is_its_definition((x, y, n) in interpolation(), seed in any::<u64>(), cut in 0.0f64..1.0) {
        let p = Separable { source_n: n, x: x.axis(), y: y.axis() };
        let (nx, ny) = (p.x.len(), p.y.len());
        let psi = data(seed, ny * nx);
        same_on_blocks(
            (n, n, (cut * n as f64) as usize),
            seed ^ 0xaa,
            |rows, acc| p.apply_adjoint_rows(&psi, &mut vec![f32::NAN; Separable::scratch_len(n, nx)], acc, rows),
            |rows, acc| adjoint_definition(&p, &psi, acc, rows),
        )?;
    }
}
