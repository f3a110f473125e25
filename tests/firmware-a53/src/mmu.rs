//! An identity map with the MMU and caches on, as on real hardware: with the MMU off every data
//! access is Device memory, where unaligned and exclusive accesses fault and nothing is cached.
//!
//! 4 KiB granule, 39-bit addresses (T0SZ = 25), one level-1 table of 1 GiB blocks: the first
//! gigabyte (QEMU virt's devices) Device-nGnRnE and never executable, the second (RAM, from
//! 0x4000_0000) Normal write-back, inner shareable.

use core::cell::UnsafeCell;

#[repr(C, align(4096))]
struct Table(UnsafeCell<[u64; 512]>);

// SAFETY: written by core 0 before any other core starts, read-only afterwards.
unsafe impl Sync for Table {}

static LEVEL1: Table = Table(UnsafeCell::new([0; 512]));

const BLOCK: u64 = 0b01;
const ACCESS_FLAG: u64 = 1 << 10;
const INNER_SHAREABLE: u64 = 0b11 << 8;
const NEVER_EXECUTE: u64 = (1 << 53) | (1 << 54);
/// MAIR index 0: Device-nGnRnE; index 1: Normal, inner and outer write-back, allocating.
const MAIR: u64 = 0xff << 8;
const NORMAL: u64 = 1 << 2;
/// T0SZ 25, walks inner/outer write-back cacheable, inner shareable, 4 KiB granule, no TTBR1
/// walks (EPD1), 40-bit physical addresses.
const TCR: u64 = 25 | (0b01 << 8) | (0b01 << 10) | (0b11 << 12) | (1 << 23) | (0b010 << 32);
const SCTLR_M: u64 = 1 << 0;
const SCTLR_A: u64 = 1 << 1;
const SCTLR_C: u64 = 1 << 2;
const SCTLR_I: u64 = 1 << 12;

/// Turns the MMU and the caches on for the calling core (core 0 first fills the table).
#[no_mangle]
extern "C" fn mmu_enable() {
    let table = LEVEL1.0.get();
    if crate::cores::this_core() == 0 {
        // SAFETY: no other core runs yet, and this one does not use the MMU yet.
        unsafe {
            (*table)[0] = BLOCK | ACCESS_FLAG | NEVER_EXECUTE;
            for gib in 1..4u64 {
                (*table)[gib as usize] = (gib << 30) | BLOCK | ACCESS_FLAG | INNER_SHAREABLE | NORMAL;
            }
        }
    }
    // SAFETY: the architected sequence for enabling stage-1 translation with an identity map
    // of all the memory this program touches, so that no address changes meaning.
    unsafe {
        core::arch::asm!(
            "dsb ish",
            "msr mair_el1, {mair}",
            "msr tcr_el1, {tcr}",
            "msr ttbr0_el1, {table}",
            "isb",
            "tlbi vmalle1",
            "dsb ish",
            "isb",
            "mrs {sctlr}, sctlr_el1",
            "orr {sctlr}, {sctlr}, {on}",
            "bic {sctlr}, {sctlr}, {off}",
            "msr sctlr_el1, {sctlr}",
            "isb",
            mair = in(reg) MAIR,
            tcr = in(reg) TCR,
            table = in(reg) table as u64,
            sctlr = out(reg) _,
            on = in(reg) SCTLR_M | SCTLR_C | SCTLR_I,
            off = in(reg) SCTLR_A,
            options(nostack)
        );
    }
}
