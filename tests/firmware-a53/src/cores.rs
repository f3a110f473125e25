//! The cores of the board: core 0 starts the others with PSCI `CPU_ON` at `_start`, and each
//! secondary runs the loop of a `fewha_smp` team (the `Executor` every step of this firmware
//! runs on, docs/design.md §4.6).

use fewha_smp::psci::{self, Conduit};
use fewha_smp::{Shared, Team};

/// The MPIDR affinity-0 number of the calling core (QEMU virt: 0 .. cores).
pub fn this_core() -> usize {
    let mpidr: u64;
    // SAFETY: reads an identification register.
    unsafe { core::arch::asm!("mrs {}, mpidr_el1", out(reg) mpidr, options(nomem, nostack)) };
    (mpidr & 0xff) as usize
}

/// The cores the linker script has stacks for.
pub const MAX_CORES: usize = 4;

/// What the team's cores share.
static SHARED: Shared = Shared::new();

/// The loop of a secondary core, entered from `_start` with the MMU on.
#[no_mangle]
extern "C" fn secondary_main(_core: u64) -> ! {
    #[cfg(feature = "fault-check")]
    // SAFETY: the deliberate undefined instruction of the fault check.
    unsafe {
        core::arch::asm!("udf #0")
    };
    SHARED.secondary_loop();
    loop {
        core::hint::spin_loop();
    }
}

/// Starts every core PSCI starts, up to [`MAX_CORES`] (QEMU `-smp N`: N of them; PSCI refuses
/// a core the machine lacks), and returns the team once they run its loop.
pub fn start() -> Team<'static> {
    extern "C" {
        fn _start();
    }
    let mut cores = 1;
    for core in 1..MAX_CORES {
        // SAFETY: `_start` sets up the new core's stack, FP/SIMD, vectors and MMU first.
        if unsafe { psci::cpu_on(Conduit::Hvc, core as u64, _start as *const () as u64, 0) } != 0 {
            break;
        }
        cores += 1;
    }
    Team::new(&SHARED, cores)
}
