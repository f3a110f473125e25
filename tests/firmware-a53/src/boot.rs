//! Reset entry, per-core stacks, FP/SIMD, the exception vector table.
//!
//! Every core enters at `_start` at EL1 (core 0 from QEMU's loader, the others through
//! PSCI `CPU_ON`): it takes its stack from the top of `.stacks` by its MPIDR affinity-0
//! number, enables FP/SIMD (CPACR_EL1.FPEN) before any Rust code runs, installs the vectors,
//! and (core 0 only) zeroes `.bss`; then the MMU and caches ([`crate::mmu`]) and Rust.

core::arch::global_asm!(
    r#"
    .section .text.boot, "ax"
    .global _start
_start:
    mrs     x19, mpidr_el1
    and     x19, x19, #0xff
    ldr     x1, =__stacks_end
    ldr     x2, =0x100000
    mul     x3, x19, x2
    sub     x1, x1, x3
    mov     sp, x1
    mov     x1, #(3 << 20)
    msr     cpacr_el1, x1
    isb
    ldr     x1, =vectors
    msr     vbar_el1, x1
    isb
    cbnz    x19, 3f
    ldr     x1, =__bss_start
    ldr     x2, =__bss_end
1:  cmp     x1, x2
    b.hs    2f
    stp     xzr, xzr, [x1], #16
    b       1b
2:  bl      mmu_enable
    bl      primary_main
    b       .
3:  bl      mmu_enable
    mov     x0, x19
    bl      secondary_main
    b       .

    .section .text.vectors, "ax"
    .balign 2048
vectors:
    .irp kind, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15
    .balign 128
    mov     x0, #\kind
    mrs     x1, esr_el1
    mrs     x2, elr_el1
    mrs     x3, far_el1
    b       exception_entry
    .endr
"#
);

/// The 16 vector entries' names: (current EL with SP_EL0, with SP_ELx, lower EL AArch64,
/// lower EL AArch32) x (synchronous, IRQ, FIQ, SError).
const KINDS: [&str; 4] = ["synchronous", "IRQ", "FIQ", "SError"];

/// Any exception on any core: a report and a failed exit (nothing here expects one).
#[no_mangle]
extern "C" fn exception_entry(kind: u64, esr: u64, elr: u64, far: u64) -> ! {
    let core = crate::cores::this_core();
    crate::semihosting::print_fmt(format_args!(
        "fault core {core} {} exception (vector {kind}) esr {esr:#x} elr {elr:#x} far {far:#x}",
        KINDS[(kind % 4) as usize]
    ));
    crate::semihosting::exit(1)
}
