//! Properties of the wavelet transform: orthogonality (W^T W = W W^T = I), the adjoint
//! identity, the documented sum order (bit-exact against a naive transcription of the module
//! docs), scratch independence, the Mallat layout of `classify`, and robustness.
#![allow(clippy::panic)] // a test reports a failure by panicking

use fewha_core::internals::wavelet::{
    band_count, band_row, block_count, block_of, classify, forward_2d, forward_levels_split, inverse_2d,
    inverse_2d_into, inverse_2d_into_split, inverse_levels_split, max_levels, row_band, row_scratch_len, scratch_len,
    Orientation, Wavelet,
};
use proptest::prelude::*;

const ALL: [Wavelet; Wavelet::ALL.len()] = Wavelet::ALL;

/// Deterministic values in [-1, 1) (splitmix64).
fn random_vec(seed: u64, len: usize) -> Vec<f32> {
    let mut state = seed;
    (0..len)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            ((z >> 40) as f32) / ((1u64 << 23) as f32) - 1.0
        })
        .collect()
}

/// Levels worth testing for n = 2^m: 0, 1, 2 and m.
fn level_set(m: u32) -> Vec<u32> {
    let mut v: Vec<u32> = [0, 1, 2, m].into_iter().filter(|&l| l <= m).collect();
    v.dedup();
    v
}

fn fwd(w: Wavelet, levels: u32, n: usize, x: &[f32]) -> Vec<f32> {
    let mut d = x.to_vec();
    let mut s = vec![0.0f32; scratch_len(n)];
    forward_2d(w, levels, n, &mut d, &mut s);
    d
}

fn inv(w: Wavelet, levels: u32, n: usize, x: &[f32]) -> Vec<f32> {
    let mut d = x.to_vec();
    let mut s = vec![0.0f32; scratch_len(n)];
    inverse_2d(w, levels, n, &mut d, &mut s);
    d
}

fn max_rel_err(got: &[f32], want: &[f32]) -> f64 {
    let scale = want.iter().fold(0.0f64, |m, &v| m.max(f64::from(v).abs()));
    let err = got.iter().zip(want).fold(0.0f64, |m, (&g, &w)| m.max((f64::from(g) - f64::from(w)).abs()));
    if scale == 0.0 {
        err
    } else {
        err / scale
    }
}

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| f64::from(x) * f64::from(y)).sum()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn orthogonality_round_trips() {
    let mut worst = 0.0f64;
    for (wi, &w) in ALL.iter().enumerate() {
        for m in 0..=7u32 {
            let n = 1usize << m;
            for levels in level_set(m) {
                let seed = 1000 * wi as u64 + 10 * u64::from(m) + u64::from(levels);
                let x = random_vec(seed, n * n);
                // W^T W x = x and Parseval.
                let c = fwd(w, levels, n, &x);
                let nx = dot(&x, &x);
                let nc = dot(&c, &c);
                assert!((nx - nc).abs() <= 1e-5 * nx, "{w:?} n={n} J={levels}: {nx} vs {nc}");
                let e1 = max_rel_err(&inv(w, levels, n, &c), &x);
                // W W^T y = y.
                let y = random_vec(seed ^ 0xABCD, n * n);
                let e2 = max_rel_err(&fwd(w, levels, n, &inv(w, levels, n, &y)), &y);
                assert!(e1 <= 1e-5 && e2 <= 1e-5, "{w:?} n={n} J={levels}: {e1:e} {e2:e}");
                worst = worst.max(e1).max(e2);
            }
        }
    }
    println!("orthogonality: max rel round-trip err {worst:.3e}");
}

/// A naive transcription of the module docs: the 1-D formulas with `% N` indices, applied to
/// copied columns and rows. The kernels must reproduce it bit for bit (docs/design.md §3.9).
fn reference(w: Wavelet, levels: u32, n: usize, data: &mut [f32], inverse: bool) {
    let (lo, hi) = (w.dec_lo(), w.dec_hi());
    let f = lo.len();
    let h = f / 2;
    let analysis = |x: &[f32]| -> Vec<f32> {
        let len = x.len();
        let mut out = vec![0.0f32; len];
        for o in 0..len / 2 {
            let (mut a, mut d) = (0.0f32, 0.0f32);
            for k in 0..f {
                let v = x[(2 * o + h + f * len - k) % len];
                a += lo[k] * v;
                d += hi[k] * v;
            }
            out[o] = a;
            out[len / 2 + o] = d;
        }
        out
    };
    let synthesis = |c: &[f32]| -> Vec<f32> {
        let len = c.len();
        let mut out = vec![0.0f32; len];
        for (t, y) in out.iter_mut().enumerate() {
            let mut acc = 0.0f32;
            for k in 0..f {
                let m = (t + k + f * len - h) % len;
                if m % 2 == 0 {
                    acc += lo[k] * c[m / 2];
                    acc += hi[k] * c[len / 2 + m / 2];
                }
            }
            *y = acc;
        }
        out
    };
    let column_pass = |data: &mut [f32], s: usize, op: &dyn Fn(&[f32]) -> Vec<f32>| {
        for c in 0..s {
            let col: Vec<f32> = (0..s).map(|r| data[r * n + c]).collect();
            for (r, v) in op(&col).into_iter().enumerate() {
                data[r * n + c] = v;
            }
        }
    };
    let row_pass = |data: &mut [f32], s: usize, op: &dyn Fn(&[f32]) -> Vec<f32>| {
        for r in 0..s {
            let out = op(&data[r * n..r * n + s]);
            data[r * n..r * n + s].copy_from_slice(&out);
        }
    };
    if inverse {
        for l in (0..levels).rev() {
            row_pass(data, n >> l, &synthesis);
            column_pass(data, n >> l, &synthesis);
        }
    } else {
        for l in 0..levels {
            column_pass(data, n >> l, &analysis);
            row_pass(data, n >> l, &analysis);
        }
    }
}

#[test]
fn kernels_follow_the_documented_sum_order_bit_for_bit() {
    for (wi, &w) in ALL.iter().enumerate() {
        for m in 0..=6u32 {
            let n = 1usize << m;
            for levels in 0..=m {
                let x = random_vec(77 + 100 * wi as u64 + u64::from(m), n * n);
                let mut r = x.clone();
                reference(w, levels, n, &mut r, false);
                assert_eq!(bits(&fwd(w, levels, n, &x)), bits(&r), "fwd {w:?} n={n} J={levels}");
                let mut r = x.clone();
                reference(w, levels, n, &mut r, true);
                assert_eq!(bits(&inv(w, levels, n, &x)), bits(&r), "inv {w:?} n={n} J={levels}");
                // Out of place, onto a grid of NaNs: the same bits.
                let mut grid = vec![f32::NAN; n * n];
                let mut scratch = vec![f32::NAN; scratch_len(n)];
                inverse_2d_into(w, levels, n, &x, &mut grid, &mut scratch);
                assert_eq!(bits(&grid), bits(&r), "inv into {w:?} n={n} J={levels}");
            }
        }
    }
}

#[test]
fn dirty_scratch_gives_identical_bits() {
    for &w in &ALL {
        for m in 0..=6u32 {
            let n = 1usize << m;
            for levels in 0..=m {
                let x = random_vec(5 + u64::from(m), n * n);
                for inverse in [false, true] {
                    let run = |fill: f32, extra: usize| {
                        let mut d = x.clone();
                        let mut s = vec![fill; scratch_len(n) + extra];
                        if inverse {
                            inverse_2d(w, levels, n, &mut d, &mut s);
                        } else {
                            forward_2d(w, levels, n, &mut d, &mut s);
                        }
                        bits(&d)
                    };
                    let clean = run(0.0, 0);
                    assert_eq!(run(f32::NAN, 0), clean, "{w:?} n={n} J={levels} inv={inverse}");
                    assert_eq!(run(f32::INFINITY, 3), clean, "{w:?} n={n} J={levels}");
                }
            }
        }
    }
}

#[test]
fn constant_field_has_only_an_approximation() {
    // Low-pass filters sum to sqrt 2, high-pass filters to 0: a constant c maps to c * 2^J on
    // the approximation block and (up to rounding) 0 on every detail.
    for &w in &ALL {
        for m in 1..=6u32 {
            let n = 1usize << m;
            for levels in 1..=m {
                let c = fwd(w, levels, n, &vec![1.0f32; n * n]);
                let approx = (1u64 << levels) as f32;
                for (idx, &v) in c.iter().enumerate() {
                    let (_, o) = classify(n, levels, idx / n, idx % n);
                    let want = if o == Orientation::Approximation { approx } else { 0.0 };
                    assert!((v - want).abs() <= 1e-5 * approx, "{w:?} n={n} J={levels} {idx}: {v}");
                }
            }
        }
    }
}

/// Every row of a band crosses the same blocks at the same columns as the band's first row
/// (what lets the plan keep alpha D and J^-1 as one row per band), and `block_of` numbers the
/// blocks below `block_count`, each block used.
#[test]
fn rows_of_a_band_share_their_blocks() {
    for m in 0..=9u32 {
        let n = 1usize << m;
        for levels in 0..=m {
            let mut seen = vec![false; block_count(levels)];
            for row in 0..n {
                let band = row_band(n, levels, row);
                assert!(band < band_count(levels), "n={n} J={levels} row {row}: band {band}");
                let first = band_row(n, levels, band);
                assert!(first <= row && row_band(n, levels, first) == band, "n={n} J={levels} row {row}");
                for col in 0..n {
                    let block = block_of(n, levels, row, col);
                    assert_eq!(block, block_of(n, levels, first, col), "n={n} J={levels} ({row},{col})");
                    seen[block] = true;
                }
            }
            assert!(seen.iter().all(|&s| s), "n={n} J={levels}: a block without a coefficient");
        }
    }
}

#[test]
fn classify_counts_and_blocks() {
    for m in 0..=8u32 {
        let n = 1usize << m;
        assert_eq!(max_levels(n), m);
        for levels in 0..=m {
            let a = n >> levels;
            // counts[j][orientation]
            let mut counts = vec![[0usize; 4]; levels.max(1) as usize];
            for row in 0..n {
                for col in 0..n {
                    let (j, o) = classify(n, levels, row, col);
                    assert!(j < levels.max(1), "n={n} J={levels} ({row},{col}) j={j}");
                    counts[j as usize][o as usize] += 1;
                    // Block geometry: approximation top-left, H bottom-left, V top-right.
                    let b = a << j;
                    match o {
                        Orientation::Approximation => assert!(row < a && col < a),
                        Orientation::Horizontal => assert!(row >= b && row < 2 * b && col < b),
                        Orientation::Vertical => assert!(row < b && col >= b && col < 2 * b),
                        Orientation::Diagonal => {
                            assert!(row >= b && row < 2 * b && col >= b && col < 2 * b)
                        }
                    }
                }
            }
            assert_eq!(counts[0][0], a * a, "approximation, n={n} J={levels}");
            for (j, c) in counts.iter().enumerate() {
                if j > 0 {
                    assert_eq!(c[0], 0);
                }
                let want = if levels == 0 { 0 } else { (1usize << (2 * j)) * a * a };
                assert_eq!(&c[1..], &[want; 3], "n={n} J={levels} j={j}");
            }
        }
    }
    // Out of range: no panic, sensible answers.
    assert_eq!(classify(8, 3, 100, 0), (2, Orientation::Horizontal));
    assert_eq!(classify(8, 9, 0, 0), (0, Orientation::Approximation));
    assert_eq!(classify(0, 1, 5, 5).1, Orientation::Approximation);
    assert_eq!(classify(12, 2, 11, 11).1, Orientation::Diagonal);
    assert_eq!(max_levels(0), 0);
    assert_eq!(max_levels(1), 0);
}

/// The `*_split` forms (the level block and the rows in separate buffers, as the solver lends
/// them) give the bits of the one-buffer forms, whatever the buffers held; a block or rows too
/// short leave the data untouched.
#[test]
fn split_scratch_gives_identical_bits() {
    for &w in &ALL {
        for m in 0..=6u32 {
            let n = 1usize << m;
            for levels in 0..=m {
                let x = random_vec(11 + u64::from(m), n * n);
                let (want_fwd, want_inv) = (fwd(w, levels, n, &x), inv(w, levels, n, &x));
                let case = format!("{w:?} n={n} J={levels}");
                let (mut block, mut rows) = (vec![f32::NAN; n * n + 5], vec![f32::NAN; row_scratch_len(n)]);
                let mut d = x.clone();
                forward_levels_split(w, levels, 0, n, &mut d, &mut block, &mut rows);
                assert_eq!(bits(&d), bits(&want_fwd), "forward {case}");
                let mut d = x.clone();
                inverse_levels_split(w, levels, 0, n, &mut d, &mut block, &mut rows);
                assert_eq!(bits(&d), bits(&want_inv), "inverse {case}");
                let mut grid = vec![f32::NAN; n * n];
                inverse_2d_into_split(w, levels, n, &x, &mut grid, &mut block, &mut rows);
                assert_eq!(bits(&grid), bits(&want_inv), "inverse into {case}");
                if n > 1 {
                    let mut d = x.clone();
                    forward_levels_split(w, levels, 0, n, &mut d, &mut block[..n * n - 1], &mut rows);
                    inverse_levels_split(w, levels, 0, n, &mut d, &mut block, &mut rows[..row_scratch_len(n) - 1]);
                    assert_eq!(bits(&d), bits(&x), "short buffers {case}");
                }
            }
        }
    }
}

#[test]
fn invalid_preconditions_leave_data_untouched() {
    let x = random_vec(9, 64);
    let cases: [(u32, usize, usize, usize); 5] = [
        (4, 8, 64, 64), // levels > log2 n
        (1, 3, 9, 9),   // n not a power of two (data 9 elements)
        (1, 8, 63, 64), // data too short
        (1, 8, 64, 63), // scratch too short
        (1, 0, 0, 0),   // n = 0
    ];
    for &w in &ALL {
        for &(levels, n, dlen, slen) in &cases {
            for inverse in [false, true] {
                let mut d = x[..dlen].to_vec();
                let mut s = vec![0.0f32; slen];
                if inverse {
                    inverse_2d(w, levels, n, &mut d, &mut s);
                } else {
                    forward_2d(w, levels, n, &mut d, &mut s);
                }
                assert_eq!(bits(&d), bits(&x[..dlen]), "{w:?} {levels} {n} {dlen} {slen}");
            }
        }
        // n = 1 at level 0 (scratch of 1, or even empty scratch is too short: untouched).
        let mut d = vec![3.5f32];
        forward_2d(w, 0, 1, &mut d, &mut [0.0]);
        inverse_2d(w, 0, 1, &mut d, &mut [0.0]);
        assert_eq!(d, [3.5]);
    }
}

fn case() -> impl Strategy<Value = (usize, u32, u32, Vec<f32>, Vec<f32>)> {
    (0usize..4, 0u32..=6).prop_flat_map(|(wi, m)| {
        let len = 1usize << (2 * m);
        (Just(wi), Just(m), 0..=m, prop::collection::vec(-1e3f32..1e3, len), prop::collection::vec(-1e3f32..1e3, len))
    })
}

proptest! {
    // No regression files: integration tests have no lib.rs for proptest to anchor them to.
    #![proptest_config(ProptestConfig {
        cases: 200,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// <W x, y> == <x, W^T y> (dots in f64; tolerance relative to |x| |y|).
    #[test]
    fn adjoint_identity((wi, m, levels, x, y) in case()) {
        let w = ALL[wi];
        let n = 1usize << m;
        let lhs = dot(&fwd(w, levels, n, &x), &y);
        let rhs = dot(&x, &inv(w, levels, n, &y));
        let scale = (dot(&x, &x) * dot(&y, &y)).sqrt();
        prop_assert!((lhs - rhs).abs() <= 1e-5 * scale + 1e-30,
            "{:?} n={} J={}: {} vs {} (scale {})", w, n, levels, lhs, rhs, scale);
    }

    /// classify agrees with where a unit coefficient's synthesis lives: the inverse of a
    /// unit coefficient of scale j has unit norm, and forward maps it back onto that index.
    #[test]
    fn unit_coefficient_round_trip(wi in 0usize..4, m in 1u32..=5, lv in 0u32..=5, idx in 0usize..1024) {
        let w = ALL[wi];
        let n = 1usize << m;
        let levels = lv.min(m);
        let idx = idx % (n * n);
        let mut e = vec![0.0f32; n * n];
        e[idx] = 1.0;
        let field = inv(w, levels, n, &e);
        prop_assert!((dot(&field, &field) - 1.0).abs() <= 1e-5);
        let back = fwd(w, levels, n, &field);
        prop_assert!(max_rel_err(&back, &e) <= 1e-5);
        let (j, _) = classify(n, levels, idx / n, idx % n);
        prop_assert!(j < levels.max(1));
    }
}

#[test]
fn the_name_table_covers_the_family() {
    for (i, w) in Wavelet::ALL.into_iter().enumerate() {
        assert_eq!(w as usize, i, "{w:?}: ALL is in declaration order");
        assert_eq!(Wavelet::NAMES[i], w.name(), "{w:?}");
        assert_eq!(Wavelet::from_name(w.name()), Some(w), "{w:?}");
        assert_eq!(w.name(), format!("db{}", w.taps() / 2), "{w:?}: Daubechies dbK has 2 K taps");
    }
    assert_eq!(Wavelet::from_name("db7"), None);
    assert_eq!(Wavelet::from_name("DB3"), None);
    assert_eq!(Some(Wavelet::MAX_TAPS), Wavelet::ALL.iter().map(|w| w.taps()).max());
}
