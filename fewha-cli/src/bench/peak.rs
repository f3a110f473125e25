//! The machine's measured arithmetic peak for the kind of code fewha runs: unfused f32
//! multiply and add on the kernels' own vector type (`wide::f32x16` in an AVX-512 build,
//! `wide::F32s` otherwise; no FMA, as docs/design.md §3.9 requires), on every thread at once.

use fewha_core::internals::simd::F32s;
/// The f32 lanes of the kernels' vector type (what the peak's FLOP count multiplies by).
pub use fewha_core::internals::simd::LANES;
use rayon::prelude::*;
use std::time::Instant;

/// Independent accumulators per thread, enough to hide the add and multiply latencies.
const CHAINS: usize = 12;

fn kernel(iterations: usize) -> f32 {
    let mut acc = [F32s::splat(1.0); CHAINS];
    let b = F32s::splat(0.999_999);
    let c = F32s::splat(1e-7);
    for _ in 0..iterations {
        for a in acc.iter_mut() {
            *a = *a * b + c;
        }
    }
    acc.iter().fold(0.0, |s, a| s + a.to_array().iter().sum::<f32>())
}

/// Peak GFLOP/s on `threads` threads (best of a few runs of about 0.1 s each).
pub fn measure(threads: usize) -> f64 {
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build() {
        Ok(pool) => pool,
        Err(_) => return f64::NAN,
    };
    let iterations = 2_000_000;
    let flops_per_thread = (iterations * CHAINS * LANES * 2) as f64;
    let mut best = 0.0f64;
    for _ in 0..3 {
        let started = Instant::now();
        let sink: f32 = pool
            .install(|| (0..threads.max(1)).into_par_iter().map(|_| kernel(std::hint::black_box(iterations))).sum());
        let seconds = started.elapsed().as_secs_f64();
        std::hint::black_box(sink);
        best = best.max(flops_per_thread * threads.max(1) as f64 / seconds / 1e9);
    }
    best
}
