/*
 * mps2.ld - memory layout for QEMU's mps2-an385 (Cortex-M3).
 *
 * Code memory: 4 MB at 0 (in QEMU a RAM the guest can write). The firmware sits at the bottom;
 * the top 16 KB are reserved for the two pairing-record slots and the two taps-table slots, 4 KB each:
 *   0x003FC000 pairing record A (port slot 2: .pair_slot_a, crane_pair_slot_a)
 *   0x003FD000 pairing record B (port slot 3: .pair_slot_b, crane_pair_slot_b)
 *   0x003FE000 slot A (.taps_slot_a, crane_taps_slot_a)
 *   0x003FF000 slot B (.taps_slot_b, crane_taps_slot_b)
 * They are loaded from the ELF like the code (erased = 0xFF, or whatever table the host patched
 * into the ELF), and the board's flash driver rewrites them at run time.
 * Data memory: 4 MB at 0x20000000; .data is copied there from its load image in code memory by
 * the reset handler (QEMU loads the ELF by its load addresses).
 */
ENTRY(Reset_Handler)

STACK_SIZE = 8192;

MEMORY
{
    CODE   (rx)  : ORIGIN = 0x00000000, LENGTH = 0x003FC000
    PAIR_A (rw)  : ORIGIN = 0x003FC000, LENGTH = 4K
    PAIR_B (rw)  : ORIGIN = 0x003FD000, LENGTH = 4K
    SLOT_A (rw)  : ORIGIN = 0x003FE000, LENGTH = 4K
    SLOT_B (rw)  : ORIGIN = 0x003FF000, LENGTH = 4K
    RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
    .isr_vector :
    {
        KEEP(*(.isr_vector))
    } > CODE

    .text :
    {
        *(.text*)
        *(.rodata*)
        *(.eh_frame*)
        . = ALIGN(4);
    } > CODE

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > CODE

    .data : ALIGN(4)
    {
        __data_start = .;
        *(.data*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > CODE
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4)
    {
        __bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    .stack (NOLOAD) : ALIGN(8)
    {
        __stack_limit = .;
        . = . + STACK_SIZE;
        __stack_top = .;
    } > RAM

    .taps_slot_a :
    {
        KEEP(*(.taps_slot_a))
    } > SLOT_A

    .taps_slot_b :
    {
        KEEP(*(.taps_slot_b))
    } > SLOT_B

    .pair_slot_a :
    {
        KEEP(*(.pair_slot_a))
    } > PAIR_A

    .pair_slot_b :
    {
        KEEP(*(.pair_slot_b))
    } > PAIR_B
}

ASSERT(SIZEOF(.taps_slot_a) == 4K, "mps2-an385: taps slot A must be 4 KB")
ASSERT(SIZEOF(.taps_slot_b) == 4K, "mps2-an385: taps slot B must be 4 KB")
ASSERT(SIZEOF(.pair_slot_a) == 4K, "mps2-an385: pairing slot A must be 4 KB")
ASSERT(SIZEOF(.pair_slot_b) == 4K, "mps2-an385: pairing slot B must be 4 KB")
