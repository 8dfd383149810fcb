/*
 * startup.c - mps2-an385 vector table and reset handler.
 *
 * Every handler is a weak alias of Default_Handler; main.c (the firmware) and selftest.c (the
 * semihosting self-test) define the ones they use.
 */
#include <stdint.h>

#include "handlers.h"

/* Linker script symbols (mps2.ld). */
extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end, __stack_top;

#define WEAK_HANDLER(name) void name(void) __attribute__((weak, alias("Default_Handler")))
WEAK_HANDLER(NMI_Handler);
WEAK_HANDLER(HardFault_Handler);
WEAK_HANDLER(MemManage_Handler);
WEAK_HANDLER(BusFault_Handler);
WEAK_HANDLER(UsageFault_Handler);
WEAK_HANDLER(SVC_Handler);
WEAK_HANDLER(PendSV_Handler);
WEAK_HANDLER(SysTick_Handler);
WEAK_HANDLER(UART0RX_Handler);
WEAK_HANDLER(UART0TX_Handler);
WEAK_HANDLER(UART1RX_Handler);
WEAK_HANDLER(UART1TX_Handler);

typedef void (*vector_t)(void);

/* 16 system exceptions + 32 AN385 interrupts. */
__attribute__((section(".isr_vector"), used))
const vector_t mps2_vectors[16 + 32] = {
    (vector_t)(uintptr_t)&__stack_top,
    Reset_Handler,
    NMI_Handler,
    HardFault_Handler,
    MemManage_Handler,
    BusFault_Handler,
    UsageFault_Handler,
    0, 0, 0, 0,
    SVC_Handler,
    Default_Handler, /* DebugMon */
    0,
    PendSV_Handler,
    SysTick_Handler,
    UART0RX_Handler, /* 0 */
    UART0TX_Handler, /* 1 */
    UART1RX_Handler, /* 2 */
    UART1TX_Handler, /* 3 */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 4-7 */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 8-11 */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 12-15 */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 16-19 */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 20-23 */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 24-27 */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, /* 28-31 */
};

void mps2_init_memory(void)
{
    const uint32_t *src = &__data_load;
    for (uint32_t *dst = &__data_start; dst < &__data_end;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &__bss_start; dst < &__bss_end;) {
        *dst++ = 0u;
    }
}

__attribute__((noreturn)) void Reset_Handler(void)
{
    mps2_init_memory();
    (void)main();
    for (;;) {
        __asm volatile("wfi");
    }
}

/* An unexpected exception: interrupts off, stop (sleeping, so QEMU does not burn a core). */
void Default_Handler(void)
{
    __asm volatile("cpsid i" ::: "memory");
    for (;;) {
        __asm volatile("wfi");
    }
}
