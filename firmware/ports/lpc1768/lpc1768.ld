/*
 * lpc1768.ld - memory layout of the mbed LPC1768 image.
 *
 * Flash (512 KB at 0): sectors 0-3 (0x0000-0x3FFF, 16 KB) hold the vector table, code, read-only
 * data and the initial values of .data; the linker fails if they do not fit, so the 16 KB flash
 * budget is enforced here as well as by size_check.py. Sector 4 (0x4000) and sector 5 (0x5000),
 * 4 KB each, are the two taps-table slots A and B, written at run time by the IAP ROM and patched
 * offline by the host (sections .taps_slot_a/.taps_slot_b, symbols crane_taps_slot_a/_b).
 * Sectors 6 (0x6000) and 7 (0x7000), 4 KB each, are the pairing records A and B (port slots 2
 * and 3: sections .pair_slot_a/.pair_slot_b), shipped erased (unpaired).
 *
 * RAM: three shaped axes, each with a future-output ring of CRANE_RING_TICKS = 4096 int32 slots
 * (16 KB), need 48 KB, more than either RAM region holds, so main.c places the rings itself
 * (CRANE_RINGS_EXTERNAL): axes 0 and 1 fill the AHB SRAM, the two 16 KB banks at 0x2007C000 and
 * 0x20080000, contiguous, as one 32 KB region (section .ahb_bss, NOLOAD, zeroed by the reset
 * handler; fw_device_init clears the rings anyway); axis 2's ring, the rest of the device (g_dev:
 * the table-set images and their parsed forms, the queues) and the main stack take the local
 * SRAM, whose budget is 28 KB for .data + .bss (0x10000000-0x10006FFF) plus the stack. The top 32
 * bytes of local SRAM (0x10007FE0-) belong to the IAP ROM.
 *
 * 0x2FC: the code read protection word; it is fixed at 0xFFFFFFFF (no CRP) so that no code or data
 * can land there by accident and lock the part.
 */
ENTRY(Reset_Handler)

/* Kept although nothing in the firmware calls them: the entry points of the emulator timing
 * harness (hil/timing.py runs crane_timing_setup, then TIMER0_IRQHandler once per tick) and the
 * core's read-outs it may call between ticks. --gc-sections keeps sections of EXTERN symbols. */
EXTERN(crane_timing_setup fw_device_joystick fw_device_state fw_device_input fw_device_output
       fw_device_ticks fw_device_counter fw_device_active_sequence fw_device_active_slot
       fw_device_pending fw_device_set_api_mode fw_device_size fw_device_axes fw_device_axis_state
       fw_device_axis_input fw_device_axis_output lpc1768_pwm_init)

STACK_SIZE = 2048; /* worst path estimated with -fstack-usage: ~0.8 KB (poll -> COMMIT -> IAP + one handler) */

MEMORY
{
    FLASH  (rx)  : ORIGIN = 0x00000000, LENGTH = 16K
    SLOT_A (r)   : ORIGIN = 0x00004000, LENGTH = 4K
    SLOT_B (r)   : ORIGIN = 0x00005000, LENGTH = 4K
    PAIR_A (r)   : ORIGIN = 0x00006000, LENGTH = 4K
    PAIR_B (r)   : ORIGIN = 0x00007000, LENGTH = 4K
    RAM    (rwx) : ORIGIN = 0x10000000, LENGTH = 32K - 32
    AHBRAM (rwx) : ORIGIN = 0x2007C000, LENGTH = 32K
}

SECTIONS
{
    .isr_vector :
    {
        KEEP(*(.isr_vector))
        /* Small startup code fills part of the gap up to the CRP word. */
        *(.text.Reset_Handler)
        *(.text.Default_Handler)
        . = 0x2FC;
        KEEP(*(.crp))
    } > FLASH

    .text :
    {
        *(.text*)
        *(.rodata*)
        *(.eh_frame*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    .data : ALIGN(4)
    {
        __data_start = .;
        *(.data*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4)
    {
        __bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    /* The stack grows down towards .bss; its lowest 32 bytes are the MPU's no-access guard
     * (board.c lpc1768_stack_guard_init: one 32-byte region, so 32-byte aligned): a push into
     * it faults (MemManage) before anything of .bss is overwritten. */
    .stack (NOLOAD) : ALIGN(32)
    {
        __stack_guard = .;
        . = . + 32;
        __stack_limit = .;
        . = . + STACK_SIZE;
        __stack_top = .;
    } > RAM

    .ahb_bss (NOLOAD) : ALIGN(8)
    {
        __ahb_bss_start = .;
        *(.ahb_bss*)
        . = ALIGN(4);
        __ahb_bss_end = .;
    } > AHBRAM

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

ASSERT(__data_end - __data_start + __bss_end - __bss_start <= 28K, "LPC1768: .data + .bss exceed the 28 KB local RAM budget")
ASSERT(__ahb_bss_end - __ahb_bss_start <= 32K, "LPC1768: .ahb_bss exceeds the 32 KB of AHB SRAM")
ASSERT(SIZEOF(.taps_slot_a) == 4K, "LPC1768: taps slot A must fill flash sector 4 exactly")
ASSERT(SIZEOF(.taps_slot_b) == 4K, "LPC1768: taps slot B must fill flash sector 5 exactly")
ASSERT(SIZEOF(.pair_slot_a) == 4K, "LPC1768: pairing slot A must fill flash sector 6 exactly")
ASSERT(SIZEOF(.pair_slot_b) == 4K, "LPC1768: pairing slot B must fill flash sector 7 exactly")
