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
