//! The multi-core executor: the secondary cores, started through PSCI, wait on an atomic phase
//! counter, claim jobs of the published phase from a shared cursor, and report when they are
//! through; core 0 publishes each phase, claims jobs too, and returns when every core is done.
//!
//! No allocation and no lock: the phase is three words (the type-erased jobs, their count and
//! the function that runs one), the hand-over is a counter increment, the end is a counter
//! that every secondary bumps once per phase. Which core runs which job differs from run to
//! run, but each job is the core's kernel on its own unit writing only its own buffers, so the
//! results are the bits of the serial executor (`cargo xtask equiv` checks it).

use core::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};
use fewha_core::{Executor, Job};

/// The MPIDR affinity-0 number of the calling core (QEMU virt: 0 .. cores).
pub fn this_core() -> usize {
    let mpidr: u64;
    // SAFETY: reads an identification register.
    unsafe { core::arch::asm!("mrs {}, mpidr_el1", out(reg) mpidr, options(nomem, nostack)) };
    (mpidr & 0xff) as usize
}

/// The cores the linker script has stacks for.
pub const MAX_CORES: usize = 4;

const PSCI_CPU_ON: u64 = 0xC400_0003;

/// PSCI `CPU_ON` for core `core` at `_start` (the conduit of QEMU virt at EL1 is HVC).
/// 0 on success; a negative PSCI code (for example: no such core) otherwise.
fn cpu_on(core: usize) -> i64 {
    extern "C" {
        fn _start();
    }
    let mut result = PSCI_CPU_ON;
    // SAFETY: the PSCI call; the entry point is this image's reset entry.
    unsafe {
        core::arch::asm!(
            "hvc #0",
            inout("x0") result,
            in("x1") core as u64,
            in("x2") _start as *const () as u64,
            in("x3") 0u64,
            options(nostack)
        )
    };
    result as i64
}

/// What core 0 and the secondaries share.
struct Shared {
    /// Bumped once per phase.
    epoch: AtomicUsize,
    /// The phase's jobs (`*mut [J]` as a thin pointer), its length, and `run_one::<J>`.
    jobs: AtomicPtr<()>,
    len: AtomicUsize,
    run_one: AtomicPtr<()>,
    /// The next job to claim.
    next: AtomicUsize,
    /// Secondaries through with the current phase.
    finished: AtomicUsize,
    /// Secondaries that have entered their loop.
    started: AtomicUsize,
}

static SHARED: Shared = Shared {
    epoch: AtomicUsize::new(0),
    jobs: AtomicPtr::new(core::ptr::null_mut()),
    len: AtomicUsize::new(0),
    run_one: AtomicPtr::new(core::ptr::null_mut()),
    next: AtomicUsize::new(0),
    finished: AtomicUsize::new(0),
    started: AtomicUsize::new(0),
};

/// Runs job `i` of the `J` array at `jobs`.
///
/// # Safety
/// `jobs` points to a live `[J]` of more than `i` elements that no one else touches at `i`.
unsafe fn run_one<J: Job>(jobs: *mut (), i: usize) {
    // SAFETY: the caller's contract.
    unsafe { (*jobs.cast::<J>().add(i)).run() }
}

/// Claims and runs jobs of the published phase until none is left.
fn claim() {
    let len = SHARED.len.load(Ordering::Acquire);
    let jobs = SHARED.jobs.load(Ordering::Acquire);
    // SAFETY: core 0 stored `run_one::<J>` for the `J` of `jobs` before publishing the phase.
    let run: unsafe fn(*mut (), usize) =
        unsafe { core::mem::transmute::<*mut (), unsafe fn(*mut (), usize)>(SHARED.run_one.load(Ordering::Acquire)) };
    loop {
        let i = SHARED.next.fetch_add(1, Ordering::AcqRel);
        if i >= len {
            break;
        }
        // SAFETY: the cursor gives index `i` to this core alone; the jobs live until core 0
        // has seen every secondary finish the phase.
        unsafe { run(jobs, i) };
    }
}

/// The loop of a secondary core: every phase, claim jobs, then report.
#[no_mangle]
extern "C" fn secondary_main(_core: u64) -> ! {
    let mut seen = SHARED.epoch.load(Ordering::Acquire);
    SHARED.started.fetch_add(1, Ordering::AcqRel);
    loop {
        let now = SHARED.epoch.load(Ordering::Acquire);
        if now == seen {
            // Sleep until an event: core 0 signals (`sev`) after every new phase; an event
            // sent before the `wfe` is latched, so none is missed.
            // SAFETY: a hint instruction.
            unsafe { core::arch::asm!("wfe", options(nomem, nostack)) };
            continue;
        }
        seen = now;
        #[cfg(feature = "fault-check")]
        // SAFETY: the deliberate undefined instruction of the fault check.
        unsafe {
            core::arch::asm!("udf #0")
        };
        claim();
        SHARED.finished.fetch_add(1, Ordering::AcqRel);
    }
}

/// Core 0 and `cores - 1` secondaries.
pub struct Cores {
    cores: usize,
}

impl Cores {
    /// Starts up to `wanted - 1` secondaries (the ones PSCI starts) and waits until they run.
    pub fn start(wanted: usize) -> Cores {
        let mut cores = 1;
        for core in 1..wanted.min(MAX_CORES) {
            if cpu_on(core) != 0 {
                break;
            }
            cores += 1;
        }
        while SHARED.started.load(Ordering::Acquire) + 1 < cores {
            core::hint::spin_loop();
        }
        Cores { cores }
    }

    /// Cores in the team, core 0 included.
    pub fn count(&self) -> usize {
        self.cores
    }
}

impl Executor for Cores {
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
        SHARED.jobs.store(jobs.as_mut_ptr().cast(), Ordering::Relaxed);
        SHARED.len.store(jobs.len(), Ordering::Relaxed);
        SHARED.run_one.store(run_one::<J> as *mut (), Ordering::Relaxed);
        SHARED.next.store(0, Ordering::Relaxed);
        SHARED.finished.store(0, Ordering::Relaxed);
        SHARED.epoch.fetch_add(1, Ordering::AcqRel);
        // SAFETY: a hint instruction (wakes the secondaries waiting in `wfe`).
        unsafe { core::arch::asm!("dsb ish", "sev", options(nostack)) };
        claim();
        while SHARED.finished.load(Ordering::Acquire) + 1 < self.cores {
            core::hint::spin_loop();
        }
    }
}
