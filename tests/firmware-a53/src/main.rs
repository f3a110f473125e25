//! fewha-core as bare-metal firmware on a multi-core Cortex-A53 (QEMU `virt`), at MAORY size.
//!
//! Every buffer is a `static` sized by the core's `const fn`s for `fewha_core::reference::MAORY`
//! (L = M = 6, n_s = 80, 4 PCG iterations), and the program links without an allocator. Core 0
//! builds the plan on the target, starts every other core QEMU provides (`-smp N`, through
//! PSCI) as a `fewha_smp` team (the core's `Executor`), runs the MAORY closed-loop
//! sequence and prints, through semihosting, one line per step with the fingerprint (hash of
//! the mirror commands and of the whole state) in the format every platform prints; `cargo
//! xtask equiv` compares them with the host's executors, bit for bit.
//!
//! Output (parsed by xtask; keep the format):
//!
//! ```text
//! footprint plan <bytes> state <bytes> scratch <bytes> total <bytes>
//! inputs <bytes of the firmware's own slope buffer>
//! cores <n>
//! plan ticks <virtual-counter ticks of the plan build>
//! step <k> <good|bad> iterations <n> commands <hex16> state <hex16>
//! cost <k> ticks <virtual-counter ticks of the step>
//! stack core <c> <bytes used>
//! done
//! ```
//!
//! Under `qemu -icount shift=0` a virtual-counter tick (62.5 MHz) is 16 instructions of
//! all the cores together. Any error, panic or exception on any core prints a line and exits
//! QEMU with a failure status.

#![no_std]
#![no_main]

mod boot;
mod cores;
mod mmu;
mod semihosting;
mod stack;

use core::cell::UnsafeCell;
use fewha_core::footprint::Class;
use fewha_core::reference::{SlopeSequence, StepLine, MAORY, MAORY_STEPS, SEED};
use fewha_core::{arenas, Footprint, Layout};

/// The layout of MAORY; a configuration beyond the core's capacities fails to compile here.
const LAYOUT: Layout = match Layout::new(&MAORY) {
    Ok(layout) => layout,
    Err(_) => panic!("MAORY exceeds the core's capacities"),
};
const FOOTPRINT: Footprint = Footprint::of(&MAORY, &LAYOUT);
const SLOPES: usize = MAORY.slope_len();

/// The five arenas, sized at compile time.
type MaoryArenas = arenas!(LAYOUT);

// MAORY must fit the 256 MiB the runner gives the board, with the stacks.
const _: () = assert!(FOOTPRINT.total_bytes() < 64 * 1024 * 1024);

/// A static that core 0 alone takes, once.
struct Once<T>(UnsafeCell<T>, core::sync::atomic::AtomicBool);

// SAFETY: `take` hands out the one `&mut` at most once.
unsafe impl<T> Sync for Once<T> {}

impl<T> Once<T> {
    const fn new(value: T) -> Self {
        Once(UnsafeCell::new(value), core::sync::atomic::AtomicBool::new(false))
    }

    // The flag makes the `&mut` unique, which the signature cannot say.
    #[allow(clippy::mut_from_ref)]
    fn take(&'static self) -> &'static mut T {
        if self.1.swap(true, core::sync::atomic::Ordering::AcqRel) {
            fail(&"a static taken twice");
        }
        // SAFETY: the flag above lets this run once.
        unsafe { &mut *self.0.get() }
    }
}

static ARENAS: Once<MaoryArenas> = Once::new(MaoryArenas::new());
static SLOPE_BUFFER: Once<[f32; SLOPES]> = Once::new([0.0; SLOPES]);

/// Prints `what` and exits QEMU with a failure status.
fn fail(what: &dyn core::fmt::Debug) -> ! {
    println!("error {:?}", what);
    semihosting::exit(1)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    println!("panic core {}: {}", cores::this_core(), info);
    semihosting::exit(1)
}

/// The virtual counter (CNTVCT_EL0).
fn ticks() -> u64 {
    let t: u64;
    // SAFETY: reads the virtual counter, which EL1 may read.
    unsafe { core::arch::asm!("isb", "mrs {}, cntvct_el0", out(reg) t, options(nomem, nostack)) };
    t
}

#[no_mangle]
extern "C" fn primary_main() -> ! {
    let arenas = ARENAS.take();
    let slopes = SLOPE_BUFFER.take();
    println!(
        "footprint plan {} state {} scratch {} total {}",
        FOOTPRINT.total(Class::Plan),
        FOOTPRINT.total(Class::State),
        FOOTPRINT.total(Class::Scratch),
        FOOTPRINT.total_bytes()
    );
    println!("inputs {}", core::mem::size_of_val(slopes));
    stack::paint_secondaries();
    let team = cores::start();
    println!("cores {}", team.cores());

    let started = ticks();
    let mut reconstructor = arenas.reconstructor(MAORY).unwrap_or_else(|e| fail(&e));
    println!("plan ticks {}", ticks() - started);

    let mut sequence = SlopeSequence::new(SEED);
    let mut deepest = 0usize;
    for k in 0..MAORY_STEPS {
        sequence.fill(slopes);
        let sp = stack::paint_below_here();
        let started = ticks();
        let status = reconstructor.step(&team, slopes);
        let spent = ticks() - started;
        deepest = deepest.max(stack::used_below(sp));
        let status = status.unwrap_or_else(|e| fail(&e));
        println!("{}", StepLine::new(k, &status, reconstructor.state()));
        println!("cost {k} ticks {spent}");
    }
    println!("stack core 0 {}", deepest + stack::frame_of_core0(stack::paint_below_here()));
    for core in 1..team.cores() {
        println!("stack core {core} {}", stack::used_by_secondary(core));
    }
    println!("done");
    semihosting::exit(0)
}
