//! The standard method FEWHA replaces: a dense reconstructor matrix R (commands x valid
//! slopes) applied to the slope vector, `a = R s`, timed at sizes that fit in memory and
//! extrapolated to a target size. The MVM is memory bound: each entry of R is read once per
//! step, so its time grows with the entry count (and the fit here is linear in it).

use rayon::prelude::*;
use std::time::Instant;
use wide::f32x8;

/// One measured size.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct MvmPoint {
    /// Rows (commands).
    pub rows: usize,
    /// Columns (valid slopes).
    pub columns: usize,
    /// Median time of `a = R s`, ms.
    pub median_ms: f64,
}

fn row_dot(row: &[f32], s: &[f32]) -> f32 {
    let mut acc = f32x8::ZERO;
    let (chunks, rest) = (row.chunks_exact(8), row.len() % 8);
    let tail = &row[row.len() - rest..];
    for (r, x) in chunks.zip(s.chunks_exact(8)) {
        acc += f32x8::from(<[f32; 8]>::try_from(r).unwrap_or([0.0; 8]))
            * f32x8::from(<[f32; 8]>::try_from(x).unwrap_or([0.0; 8]));
    }
    let mut total: f32 = acc.to_array().iter().sum();
    for (r, x) in tail.iter().zip(&s[s.len() - rest..]) {
        total += r * x;
    }
    total
}

/// Times `a = R s` for a `rows x columns` matrix on `threads` threads (median of `repeats`).
pub fn measure(rows: usize, columns: usize, threads: usize, repeats: usize) -> MvmPoint {
    let matrix: Vec<f32> = (0..rows * columns).map(|i| ((i % 97) as f32 - 48.0) * 1e-3).collect();
    let s: Vec<f32> = (0..columns).map(|i| (i as f32 * 0.1).sin()).collect();
    let mut a = vec![0.0f32; rows];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().ok();
    let mut times = Vec::with_capacity(repeats);
    for _ in 0..repeats.max(1) {
        let started = Instant::now();
        let apply = |a: &mut [f32]| {
            a.par_iter_mut().zip(matrix.par_chunks_exact(columns)).for_each(|(a, row)| *a = row_dot(row, &s))
        };
        match &pool {
            Some(pool) => pool.install(|| apply(&mut a)),
            None => apply(&mut a),
        }
        times.push(started.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(&a);
    }
    times.sort_by(f64::total_cmp);
    MvmPoint { rows, columns, median_ms: times[times.len() / 2] }
}

/// The time at `rows x columns` extrapolated linearly in the entry count from the largest
/// measured point.
pub fn extrapolate(points: &[MvmPoint], rows: usize, columns: usize) -> Option<f64> {
    let largest = points.iter().max_by_key(|p| p.rows * p.columns)?;
    Some(largest.median_ms * (rows * columns) as f64 / (largest.rows * largest.columns) as f64)
}
