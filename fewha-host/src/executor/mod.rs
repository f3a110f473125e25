//! The host's executors: where the core's per-unit jobs of each phase run.
//!
//! Both only decide where jobs run. Every job is the core's own kernel on its own unit, jobs
//! of a phase write disjoint buffers, and every sum is the core's fixed-order block sum, so
//! the results are bit-identical to [`fewha_core::Serial`] for any number of threads.
//!
//! - [`Team`]: a team of threads kept hot for the real-time loop. Workers spin on a phase
//!   counter between phases (and park after a configurable idle time), jobs are claimed from
//!   one atomic counter, and a phase ends when its last job is done: a hand-over costs a
//!   cache line, not a wake-up. The executor for a control loop that owns its cores.
//! - [`Rayon`], [`InPool`], [`GlobalPool`]: rayon's work-stealing pool, for reconstruction
//!   mixed with other parallel work (the simulation harness shares the global pool).

mod pool;
mod team;

pub use pool::{GlobalPool, InPool, Rayon};
pub use team::{Team, TeamError};

/// Most threads a [`Team`] is asked for, by the CLI (`bench --threads`) and by Python
/// (`Reconstructor(..., threads=)`), checked before any thread starts: far beyond the cores
/// of any machine this runs on, far below a process's thread limit.
pub const MAX_THREADS: usize = 1024;
