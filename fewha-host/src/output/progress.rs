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
    /// When the first step ended, and which it was: the time left is estimated from the
    /// steps measured after it, never from the setup before the first step.
    first: Option<(Instant, usize)>,
}

impl ProgressLog {
    /// A run starting now, saying where it is at most once per `every`.
    pub fn new(every: Duration) -> Self {
        let now = Instant::now();
        Self { started: now, last: now, every, first: None }
    }

    /// Step `step` (from 0) of `steps` is done: prints the line when `every` has passed since
    /// the last one.
    pub fn step(&mut self, step: usize, steps: usize) {
        let now = Instant::now();
        let (first_at, first) = *self.first.get_or_insert((now, step));
        if now.duration_since(self.last) < self.every {
            return;
        }
        self.last = now;
        let done = step + 1;
        let elapsed = self.started.elapsed().as_secs_f64();
        let measured = step - first;
        let left = if measured == 0 {
            "the time left is not known yet".to_string()
        } else {
            let per_step = now.duration_since(first_at).as_secs_f64() / measured as f64;
            format!("about {:.0} s left", per_step * steps.saturating_sub(done) as f64)
        };
        crate::note!(
            "fewha: step {done} of {steps} ({:.0} %), {elapsed:.0} s elapsed, {left}",
            100.0 * done as f64 / steps.max(1) as f64
        );
    }
}
