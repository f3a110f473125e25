//! The thread-pool executor: runs the core's per-unit jobs of each phase on a rayon pool.
//!
//! Allocation: a phase started from outside the pool is handed to it through rayon's
//! injector queue, which allocates a block every few dozen hand-overs. The real-time loop
//! therefore runs inside the pool, `pool.install(|exec| loop { plan.step(exec, ..) })`: there
//! each phase's jobs go to the worker deques, whose buffers are reused, and a step allocates
//! nothing (the no-allocation test counts it).

use fewha_core::{Executor, Job};
use rayon::prelude::*;
use rayon::{ThreadPool, ThreadPoolBuilder};

/// Runs the jobs of each phase in parallel on its own pool of `threads` threads.
pub struct Rayon {
    pool: ThreadPool,
}

impl Rayon {
    /// A pool of `threads` threads (at least 1), every one of them started: a no-op has run
    /// on each before this returns, so each has done its first-use setup (thread-local state,
    /// its registration with the work-stealing queues), which allocates. No step of a
    /// real-time loop pays for a thread's first appearance (on a loaded machine a thread may
    /// otherwise first run in the middle of the loop).
    pub fn new(threads: usize) -> Result<Self, rayon::ThreadPoolBuildError> {
        let pool =
            ThreadPoolBuilder::new().num_threads(threads.max(1)).thread_name(|i| format!("fewha-{i}")).build()?;
        pool.broadcast(|_| ());
        Ok(Self { pool })
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Runs `f` on one of the pool's threads, with an executor for the steps it runs there:
    /// the allocation-free way to run a loop of steps.
    pub fn install<R: Send>(&self, f: impl FnOnce(&InPool) -> R + Send) -> R {
        self.pool.install(|| f(&InPool))
    }
}

/// Runs jobs on rayon's global pool (the pool the simulation's own parallel loops use, so
/// the two never compete for the cores).
#[derive(Clone, Copy, Debug)]
pub struct GlobalPool;

impl Executor for GlobalPool {
    fn run<J: Job>(&self, jobs: &mut [J]) {
        InPool.run(jobs)
    }

    fn threads(&self) -> usize {
        rayon::current_num_threads()
    }
}

/// The executor of code already running on a pool's thread (see [`Rayon::install`]).
#[derive(Clone, Copy, Debug)]
pub struct InPool;

impl Executor for InPool {
    fn run<J: Job>(&self, jobs: &mut [J]) {
        match jobs {
            [] => {}
            [only] => only.run(),
            _ => jobs.par_iter_mut().with_max_len(1).for_each(|job| job.run()),
        }
    }

    fn threads(&self) -> usize {
        rayon::current_num_threads()
    }
}

impl Executor for Rayon {
    fn run<J: Job>(&self, jobs: &mut [J]) {
        self.pool.install(|| InPool.run(jobs))
    }

    fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
}
