//! Stack high-water marks, per core, by painting: the stacks are filled with a pattern before
//! use, and the lowest word that lost it is the deepest the core has been.

use crate::cores::MAX_CORES;

/// The word the stacks are painted with.
const PAINT: u64 = 0xC0DE_F00D_C0DE_F00D;

/// Bytes of each core's stack (the linker script's STACK_SIZE).
pub const STACK_SIZE: usize = 0x10_0000;

extern "C" {
    static __stacks_end: u64;
}

/// The top (initial stack pointer) of core `core`'s stack.
fn top(core: usize) -> usize {
    core::ptr::addr_of!(__stacks_end) as usize - core * STACK_SIZE
}

fn paint(from: usize, to: usize) {
    let mut at = from;
    while at < to {
        // SAFETY: `at` lies in a stack region nothing uses at this moment; volatile, so the
        // writes are not elided.
        unsafe { core::ptr::write_volatile(at as *mut u64, PAINT) };
        at += 8;
    }
}

/// The lowest address above `from` that no longer holds the paint (or `to`).
fn lowest_used(from: usize, to: usize) -> usize {
    let mut at = from;
    // SAFETY: reads inside a stack region.
    while at < to && unsafe { core::ptr::read_volatile(at as *const u64) } == PAINT {
        at += 8;
    }
    at
}

/// Paints the whole stacks of the secondaries, before they start.
pub fn paint_secondaries() {
    for core in 1..MAX_CORES {
        paint(top(core) - STACK_SIZE, top(core));
    }
}

/// Paints core 0's stack from its bottom to 256 bytes below the current stack pointer;
/// returns that stack pointer.
#[inline(never)]
pub fn paint_below_here() -> usize {
    let sp: usize;
    // SAFETY: reads the stack pointer.
    unsafe { core::arch::asm!("mov {}, sp", out(reg) sp, options(nomem, nostack)) };
    paint(top(0) - STACK_SIZE, sp - 256);
    sp
}

/// Bytes of core 0's stack used below `sp` since [`paint_below_here`].
#[inline(never)]
pub fn used_below(sp: usize) -> usize {
    sp - lowest_used(top(0) - STACK_SIZE, sp)
}

/// Bytes of core 0's stack above `sp` (the frames of the callers).
pub fn frame_of_core0(sp: usize) -> usize {
    top(0) - sp
}

/// Bytes of secondary `core`'s stack it has used since [`paint_secondaries`].
pub fn used_by_secondary(core: usize) -> usize {
    top(core) - lowest_used(top(core) - STACK_SIZE, top(core))
}
