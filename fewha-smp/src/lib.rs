//! A team of cores for [`fewha_core::Executor`] without an operating system: `no_std`, no
//! allocation, no lock.
//!
//! One core (the caller of [`fewha_core::Reconstructor::step`]) publishes each phase; every
//! other core runs [`Shared::secondary_loop`]: it waits on an atomic phase counter, claims jobs
//! of the published phase from a shared atomic cursor, and bumps a finished counter; the
//! publishing core claims jobs too and returns once every secondary has finished, which is the
//! phase's barrier. A phase is three words (the type-erased jobs, their count and the function
//! that runs one), so the hand-over is a counter increment and nothing is allocated. Which
//! core runs which job differs from run to run, but every job is the core's kernel on its own
//! unit writing only its own buffers, so the results are the serial executor's bits.
//!
//! Starting the secondaries is the platform's business; on AArch64, [`psci::cpu_on`] does it
//! (tests/firmware-a53 runs MAORY on four emulated Cortex-A53 cores with it), and idle
//! secondaries sleep in `wfe` until the publisher's `sev`. Elsewhere the waits spin, which
//! lets the host's tests drive the same code with threads as the secondaries.

#![no_std]
// The hand-over erases the lifetime and type of the caller's jobs: the one thing safe Rust
// cannot say is "this pointer is valid until every secondary has finished the phase".
#![allow(unsafe_code)]
// `core::` paths where the item is in core (clippy: the crate is no_std and allocation-free).
#![deny(clippy::std_instead_of_core, clippy::std_instead_of_alloc, clippy::alloc_instead_of_core)]

use core::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};
use fewha_core::{Executor, Job};

#[cfg(target_arch = "aarch64")]
pub mod psci;

/// What the publishing core and the secondaries share: a `static` of the program.
pub struct Shared {
    /// Bumped once per phase.
    epoch: AtomicUsize,
    /// The phase's jobs (a `*mut J` as `*mut ()`), their count, and `run_one::<J>`.
    jobs: AtomicPtr<()>,
    len: AtomicUsize,
    run_one: AtomicPtr<()>,
    /// The next job to claim.
    next: AtomicUsize,
    /// Secondaries through with the current phase.
    finished: AtomicUsize,
    /// Secondaries that have entered their loop.
    started: AtomicUsize,
    /// Ends the secondaries' loops (tests; a real-time loop never stops).
    stop: AtomicBool,
}

impl Default for Shared {
    fn default() -> Self {
        Self::new()
    }
}

/// Runs job `i` of the `J` array at `jobs`.
///
/// # Safety
/// `jobs` points to a live `[J]` of more than `i` elements that no one else touches at `i`.
unsafe fn run_one<J: Job>(jobs: *mut (), i: usize) {
    // SAFETY: the caller's contract.
    unsafe { (*jobs.cast::<J>().add(i)).run() }
}

/// Waits for an event (AArch64: `wfe`; elsewhere a spin hint).
#[inline(always)]
fn wait_for_event() {
    #[cfg(target_arch = "aarch64")]
    // SAFETY: a hint instruction.
    unsafe {
        core::arch::asm!("wfe", options(nomem, nostack))
    };
    #[cfg(not(target_arch = "aarch64"))]
    core::hint::spin_loop();
}

/// Wakes the cores waiting for an event (AArch64: `dsb ish; sev`).
#[inline(always)]
fn send_event() {
    #[cfg(target_arch = "aarch64")]
    // SAFETY: a barrier and a hint instruction.
    unsafe {
        core::arch::asm!("dsb ish", "sev", options(nostack))
    };
}

impl Shared {
    /// Nothing published, no secondary started.
    pub const fn new() -> Self {
        Shared {
            epoch: AtomicUsize::new(0),
            jobs: AtomicPtr::new(core::ptr::null_mut()),
            len: AtomicUsize::new(0),
            run_one: AtomicPtr::new(core::ptr::null_mut()),
            next: AtomicUsize::new(0),
            finished: AtomicUsize::new(0),
            started: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
        }
    }

    /// Claims and runs jobs of the published phase until none is left.
    fn claim(&self) {
        let len = self.len.load(Ordering::Acquire);
        let jobs = self.jobs.load(Ordering::Acquire);
        let run_one = self.run_one.load(Ordering::Acquire);
        if run_one.is_null() {
            return;
        }
        // SAFETY: the publisher stored `run_one::<J>` for the `J` of `jobs` before the epoch.
        let run: unsafe fn(*mut (), usize) =
            unsafe { core::mem::transmute::<*mut (), unsafe fn(*mut (), usize)>(run_one) };
        loop {
            let i = self.next.fetch_add(1, Ordering::AcqRel);
            if i >= len {
                break;
            }
            // SAFETY: the cursor gives index `i` to this core alone; the jobs live until the
            // publisher has seen every secondary finish the phase.
            unsafe { run(jobs, i) };
        }
    }

    /// The loop of a secondary core: for every phase, claim jobs, then report. Returns only
    /// after [`Shared::stop`].
    pub fn secondary_loop(&self) {
        let mut seen = self.epoch.load(Ordering::Acquire);
        self.started.fetch_add(1, Ordering::AcqRel);
        loop {
            let now = self.epoch.load(Ordering::Acquire);
            if now == seen {
                if self.stop.load(Ordering::Acquire) {
                    return;
                }
                // An event sent before the wait is latched, so no phase is missed.
                wait_for_event();
                continue;
            }
            seen = now;
            self.claim();
            self.finished.fetch_add(1, Ordering::AcqRel);
        }
    }

    /// Makes every [`Shared::secondary_loop`] return once idle.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Release);
        send_event();
    }

    /// Secondaries that have entered their loop.
    pub fn started(&self) -> usize {
        self.started.load(Ordering::Acquire)
    }
}

/// The publishing core and `cores - 1` secondaries running [`Shared::secondary_loop`].
pub struct Team<'s> {
    shared: &'s Shared,
    cores: usize,
}

impl<'s> Team<'s> {
    /// A team of `cores` cores (at least 1) once `cores - 1` secondaries run the loop of
    /// `shared`: waits until they have entered it.
    pub fn new(shared: &'s Shared, cores: usize) -> Self {
        let cores = cores.max(1);
        while shared.started() + 1 < cores {
            core::hint::spin_loop();
        }
        Team { shared, cores }
    }

    /// Cores in the team, the publisher included.
    pub fn cores(&self) -> usize {
        self.cores
    }
}

impl Executor for Team<'_> {
    fn threads(&self) -> usize {
        self.cores
    }

    fn run<J: Job>(&self, jobs: &mut [J]) {
        if self.cores == 1 || jobs.len() <= 1 {
            for job in jobs {
                job.run();
            }
            return;
        }
        let s = self.shared;
        // Every secondary finished the previous phase (the wait below), so they are all
        // waiting for the epoch: the words can change.
        s.jobs.store(jobs.as_mut_ptr().cast(), Ordering::Relaxed);
        s.len.store(jobs.len(), Ordering::Relaxed);
        s.run_one.store(run_one::<J> as *mut (), Ordering::Relaxed);
        s.next.store(0, Ordering::Relaxed);
        s.finished.store(0, Ordering::Relaxed);
        s.epoch.fetch_add(1, Ordering::AcqRel);
        send_event();
        s.claim();
        while s.finished.load(Ordering::Acquire) + 1 < self.cores {
            core::hint::spin_loop();
        }
    }
}
