/* QEMU virt: RAM from 0x4000_0000. The image, its statics, then one stack per core. */
ENTRY(_start)

MEMORY
{
    RAM : ORIGIN = 0x40000000, LENGTH = 256M
}

CORES = 4;
STACK_SIZE = 0x100000; /* 1 MiB per core */

SECTIONS
{
    .text : ALIGN(4096) {
        KEEP(*(.text.boot))
        *(.text .text.*)
    } > RAM
    .rodata : ALIGN(16) { *(.rodata .rodata.*) } > RAM
    .data : ALIGN(16) { *(.data .data.*) } > RAM
    .bss (NOLOAD) : ALIGN(16) {
        __bss_start = .;
        *(.bss .bss.*) *(COMMON)
        . = ALIGN(16);
        __bss_end = .;
    } > RAM
    .stacks (NOLOAD) : ALIGN(4096) {
        __stacks_start = .;
        . += CORES * STACK_SIZE;
        __stacks_end = .;
    } > RAM
    /DISCARD/ : { *(.ARM.exidx*) *(.note*) *(.comment*) }
}
