//! fewha-core as bare-metal firmware on a Cortex-M4F (QEMU `mps2-an386`).
//!
//! Every buffer is a `static` sized by the core's `const fn`s for the reference configuration
//! (`fewha_core::reference::CONFIG`), and the program links without a global allocator, so it
//! proves that the core allocates nothing. It runs the reference closed-loop sequence and
//! prints, through semihosting, one line per step with the fingerprint (hash of the mirror
//! commands and of the whole state), then the stack high-water mark of a step measured by
//! painting the stack. `cargo xtask equiv` compares the lines with the host's executors;
//! `cargo xtask footprint` compares the ELF's `.bss`/`.data` with the core's footprint table.
//!
//! Output (parsed by xtask; keep the format):
//!
//! ```text
//! footprint plan <bytes> state <bytes> scratch <bytes> total <bytes>
//! inputs <bytes of the firmware's own slope buffer>
//! step <k> <good|bad> iterations <n> commands <hex16> state <hex16>
//! stack <bytes of the deepest step below the caller's frame> frame <bytes of main's frame>
//! done
//! ```
//!
//! Any error, panic or HardFault prints a line and exits QEMU with a failure status.

#![no_std]
#![no_main]
// The fault-check build stops at the undefined instruction; the rest is unreachable there.
#![cfg_attr(feature = "fault-check", allow(unreachable_code, unused_variables, unused_mut))]

use core::ptr::addr_of;

use cortex_m::singleton;
use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hprintln};
use fewha_core::footprint::Class;
use fewha_core::reference::{SlopeSequence, StepLine, CONFIG, SEED, STEPS};
use fewha_core::{arenas, Footprint, Layout, Reconstructor, Serial};
use panic_semihosting as _;

/// The layout of the reference configuration; a configuration beyond the core's capacities
/// fails to compile here.
const LAYOUT: Layout = match Layout::new(&CONFIG) {
    Ok(layout) => layout,
    Err(_) => panic!("the reference configuration exceeds the core's capacities"),
};
const FOOTPRINT: Footprint = Footprint::of(&CONFIG, &LAYOUT);
const SLOPES: usize = CONFIG.slope_len();

/// The five arenas, sized at compile time.
type ReferenceArenas = arenas!(LAYOUT);

// The reference configuration must fit the board's 4 MiB of RAM with room for the stack.
const _: () = assert!(FOOTPRINT.total_bytes() < 1024 * 1024);

/// The word the stack is painted with before a step.
const PAINT: u32 = 0xC0DE_F00D;

/// How far below the current stack pointer the stack is painted (bounded by the statics).
const PAINT_WINDOW: usize = 256 * 1024;

extern "C" {
    /// End of the statics (`.bss`, `.data`, `.uninit`), from cortex-m-rt's linker script.
    static __sheap: u32;
    /// Top of the stack (end of RAM), from cortex-m-rt's linker script.
    static _stack_start: u32;
}

/// Exits QEMU with a failure status after printing `what`.
fn fail(what: &dyn core::fmt::Debug) -> ! {
    hprintln!("error {:?}", what);
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}

/// The lowest address the stack may be painted down to: the end of the statics, or the
/// window below `sp`.
fn paint_floor(sp: usize) -> usize {
    let statics_end = addr_of!(__sheap) as usize;
    statics_end.max(sp.saturating_sub(PAINT_WINDOW))
}

/// Paints the stack from the floor up to 256 bytes below the current stack pointer (this
/// function's own frame stays untouched). Returns the stack pointer at the call.
#[inline(never)]
fn paint_stack() -> usize {
    let sp = cortex_m::register::msp::read() as usize;
    let top = sp - 256;
    let mut at = paint_floor(sp);
    while at < top {
        // SAFETY: `at` lies between the end of the statics and 256 bytes below the live stack
        // pointer: memory nothing uses at this moment. Volatile, so the writes are not elided.
        unsafe { core::ptr::write_volatile(at as *mut u32, PAINT) };
        at += 4;
    }
    sp
}

/// Bytes of stack used below `sp` since [`paint_stack`]: the distance from `sp` to the lowest
/// word that no longer holds the paint.
#[inline(never)]
fn stack_used_below(sp: usize) -> usize {
    let mut at = paint_floor(sp);
    // SAFETY: reads of the painted region, which lies inside RAM below the live stack.
    while at < sp && unsafe { core::ptr::read_volatile(at as *const u32) } == PAINT {
        at += 4;
    }
    sp - at
}

#[entry]
fn main() -> ! {
    let arenas = singleton!(: ReferenceArenas = ReferenceArenas::new()).unwrap_or_else(|| fail(&"arenas"));
    let slopes = singleton!(: [f32; SLOPES] = [0.0; SLOPES]).unwrap_or_else(|| fail(&"slopes"));

    let footprint = FOOTPRINT;
    hprintln!(
        "footprint plan {} state {} scratch {} total {}",
        footprint.total(Class::Plan),
        footprint.total(Class::State),
        footprint.total(Class::Scratch),
        footprint.total_bytes()
    );
    hprintln!("inputs {}", core::mem::size_of_val(slopes));
    #[cfg(feature = "fault-check")]
    cortex_m::asm::udf();

    // The reconstructor (the plan's descriptor and the views of its state and scratch) lives
    // in static memory too, like its arenas.
    let built = arenas.reconstructor(CONFIG).unwrap_or_else(|e| fail(&e));
    let reconstructor: &'static mut Reconstructor<'static> =
        singleton!(: Option<Reconstructor<'static>> = None).unwrap_or_else(|| fail(&"reconstructor")).insert(built);

    let mut sequence = SlopeSequence::new(SEED);
    let mut deepest = 0usize;
    let mut frame = 0usize;
    for k in 0..STEPS {
        sequence.fill(slopes);
        let sp = paint_stack();
        let status = reconstructor.step(&Serial, slopes);
        deepest = deepest.max(stack_used_below(sp));
        frame = frame.max(addr_of!(_stack_start) as usize - sp);
        let status = status.unwrap_or_else(|e| fail(&e));
        hprintln!("{}", StepLine::new(k, &status, reconstructor.state()));
    }
    hprintln!("stack {} frame {}", deepest, frame);
    hprintln!("done");
    debug::exit(debug::EXIT_SUCCESS);
    #[allow(clippy::empty_loop)]
    loop {}
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    hprintln!("error HardFault at pc {:#010x}", frame.pc());
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}
