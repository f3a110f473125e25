//! Executors decide where per-unit kernels run; they never do arithmetic themselves.
//!
//! A step is a fixed sequence of phases; each phase is a list of independent [`Job`]s (one per
//! layer, per WFS, per DM, or per chunk of a vector, where chunks are whole reduction blocks).
//! Jobs of one phase write disjoint buffers and read only what earlier phases wrote, so an
//! executor may run them in any order or concurrently: the results are the same bits.
//! [`Serial`] runs them in order on the calling core; the host crate provides a thread-pool
//! executor and the GPU crate its own.

/// One unit of work of a phase.
pub trait Job: Send {
    /// Runs the unit.
    fn run(&mut self);
}

/// Runs the jobs of a phase.
pub trait Executor {
    /// Runs every job of `jobs` exactly once, returning when all are done.
    fn run<J: Job>(&self, jobs: &mut [J]);

    /// How many jobs it runs at once. Where this exceeds a phase's natural units (6 layers,
    /// 9 sensors), the core splits units further (row blocks) so that every thread has
    /// work; the split changes no result (docs/design.md §4.3).
    fn threads(&self) -> usize {
        1
    }
}

/// Runs jobs one after the other on the calling thread: the core's reference executor.
#[derive(Clone, Copy, Debug, Default)]
pub struct Serial;

impl Executor for Serial {
    #[inline]
    fn run<J: Job>(&self, jobs: &mut [J]) {
        for job in jobs {
            job.run();
        }
    }
}

/// The jobs of one phase, at most `N` of them. A job beyond the capacity (which the layout's
/// bounds on the unit counts rule out) is run at once on the calling thread instead of being
/// dropped: the jobs of a phase are independent, so that costs concurrency, never results.
pub(crate) struct Phase<J, const N: usize> {
    jobs: heapless::Vec<J, N>,
}

impl<J: Job, const N: usize> Phase<J, N> {
    /// No jobs yet.
    pub(crate) const fn new() -> Self {
        Self { jobs: heapless::Vec::new() }
    }

    /// Adds a job (or, beyond the capacity, runs it now).
    pub(crate) fn push(&mut self, job: J) {
        if let Err(mut job) = self.jobs.push(job) {
            job.run();
        }
    }

    /// Runs the phase's jobs on `exec`.
    pub(crate) fn run<E: Executor>(mut self, exec: &E) {
        exec.run(&mut self.jobs);
    }
}
