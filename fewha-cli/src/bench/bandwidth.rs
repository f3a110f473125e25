//! The machine's streaming bandwidth for the access pattern of the PCG's vector updates
//! (`y = y + a x` on the kernels' own vector type), per thread, on one thread alone and on
//! every thread at once, each thread streaming its own buffers.
//!
//! This is what decides how far a multi-threaded step can scale: the arithmetic peak
//! ([`super::peak`]) scales with the cores, but a working set beyond a core's private caches
//! streams through a shared level (L3, or memory) that the threads split between them. A
//! working set that fits the private caches measures the cores' own streaming rate; one the
//! size of the step's buffers measures what the step's vector passes can get.

use fewha_core::internals::simd::{F32s, LANES};
use std::sync::Barrier;
use std::time::{Duration, Instant};

/// One working-set size, measured alone and with all threads at once.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Bandwidth {
    /// Bytes of the two streamed vectors of one thread.
    pub bytes_per_thread: usize,
    /// Threads streaming at once in the second measurement.
    pub threads: usize,
    /// GB/s (read x, read y, write y) of one thread alone.
    pub alone_gbs: f64,
    /// GB/s of the slowest thread while all of them stream at once.
    pub together_gbs: f64,
}

impl Bandwidth {
    /// A thread's rate with the others streaming against its rate alone, in percent
    /// (negative: slower together).
    pub fn change_percent(&self) -> f64 {
        100.0 * (self.together_gbs / self.alone_gbs - 1.0)
    }
}

/// `y = y + a x`, whole vectors (the lengths are multiples of [`LANES`]).
fn stream(a: f32, x: &[f32], y: &mut [f32]) {
    let a = F32s::splat(a);
    for (xs, ys) in x.chunks_exact(LANES).zip(y.chunks_exact_mut(LANES)) {
        let (mut xv, mut yv) = ([0.0f32; LANES], [0.0f32; LANES]);
        xv.copy_from_slice(xs);
        yv.copy_from_slice(ys);
        ys.copy_from_slice(&(F32s::from(yv) + a * F32s::from(xv)).to_array());
    }
}

/// Median GB/s of one thread over repeated passes on its own buffers, for about `time`,
/// starting when every thread sharing `start` has arrived (the median, not the best pass:
/// a sustained rate, as the step's passes see it).
fn rate(bytes: usize, time: Duration, start: &Barrier) -> f64 {
    let len = (bytes / 2 / 4).div_ceil(LANES).max(1) * LANES;
    let x = vec![1.0f32; len];
    let mut y = vec![0.0f32; len];
    // Once through to fault the pages in and warm what caches can hold.
    stream(1e-7, &x, &mut y);
    start.wait();
    let moved = (3 * len * 4) as f64;
    let begun = Instant::now();
    let mut rates = Vec::new();
    while begun.elapsed() < time || rates.is_empty() {
        let pass = Instant::now();
        stream(std::hint::black_box(1e-7), std::hint::black_box(&x), &mut y);
        rates.push(moved / pass.elapsed().as_secs_f64() / 1e9);
    }
    std::hint::black_box(&y);
    rates.sort_by(f64::total_cmp);
    rates[rates.len() / 2]
}

/// Streaming bandwidth of `bytes_per_thread` (two vectors) per thread: one thread alone,
/// then `threads` at once, each for about `time`.
pub fn measure(bytes_per_thread: usize, threads: usize, time: Duration) -> Bandwidth {
    let threads = threads.max(1);
    let alone = rate(bytes_per_thread, time, &Barrier::new(1));
    let start = Barrier::new(threads);
    let together = std::thread::scope(|scope| {
        let running: Vec<_> = (0..threads).map(|_| scope.spawn(|| rate(bytes_per_thread, time, &start))).collect();
        running.into_iter().map(|t| t.join().unwrap_or(f64::NAN)).fold(f64::INFINITY, f64::min)
    });
    Bandwidth { bytes_per_thread, threads, alone_gbs: alone, together_gbs: together }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_positive_and_finite() {
        let b = measure(64 * 1024, 2, Duration::from_millis(5));
        assert_eq!(b.threads, 2);
        for gbs in [b.alone_gbs, b.together_gbs] {
            assert!(gbs.is_finite() && gbs > 0.0, "{b:?}");
        }
    }

    #[test]
    fn the_stream_is_y_plus_a_x() {
        let x: Vec<f32> = (0..3 * LANES).map(|i| i as f32).collect();
        let mut y = vec![1.0f32; 3 * LANES];
        stream(0.5, &x, &mut y);
        for (i, v) in y.iter().enumerate() {
            assert_eq!(*v, 1.0 + 0.5 * i as f32);
        }
    }
}
