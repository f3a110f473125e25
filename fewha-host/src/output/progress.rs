//! A progress line on stderr every few seconds, for a run nobody watches on a terminal (a
//! log file, a batch job, a Python session): `fewha: step N of M (P %), E s elapsed, about L s
//! left`, the time left from the mean step time so far.

use std::time::{Duration, Instant};

/// The progress line of one run.
#[derive(Clone, Copy, Debug)]
pub struct ProgressLog {
    started: Instant,
    last: Instant,
    every: Duration,
}

impl ProgressLog {
    /// A run starting now, saying where it is at most once per `every`.
    pub fn new(every: Duration) -> Self {
        let now = Instant::now();
        Self { started: now, last: now, every }
    }

    /// Step `step` (from 0) of `steps` is done: prints the line when `every` has passed since
    /// the last one.
    pub fn step(&mut self, step: usize, steps: usize) {
        if self.last.elapsed() < self.every {
            return;
        }
        self.last = Instant::now();
        let done = step + 1;
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = elapsed / done as f64 * steps.saturating_sub(done) as f64;
        eprintln!(
            "fewha: step {done} of {steps} ({:.0} %), {elapsed:.0} s elapsed, about {left:.0} s left",
            100.0 * done as f64 / steps.max(1) as f64
        );
    }
}
