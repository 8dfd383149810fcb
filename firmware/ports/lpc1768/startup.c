/*
 * startup.c - LPC1768 vector table, reset handler and fault handlers.
 *
 * The reset handler copies .data from flash, zeroes .bss and .ahb_bss, then calls main(). Word 7 of the vector
 * table (offset 0x1C) is left 0 here and set by mbed_checksum.py after the link so that the first
 * eight words sum to zero: the LPC17xx boot ROM only starts user code with a valid checksum.
 */
#include <stdint.h>

#include "board.h"
#include "handlers.h"

/* Linker script symbols (lpc1768.ld). */
extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end, __stack_top;
extern uint32_t __ahb_bss_start, __ahb_bss_end;

/* The handlers are declared in handlers.h; any interrupt without one lands in Default_Handler. */

typedef void (*vector_t)(void);

/* 16 system exceptions + 35 LPC17xx interrupts (UM10360 table 50). */
__attribute__((section(".isr_vector"), used))
const vector_t lpc1768_vectors[16 + 35] = {
    (vector_t)(uintptr_t)&__stack_top,
    Reset_Handler,
    Default_Handler, /* NMI */
    Default_Handler, /* HardFault */
    MemManage_Handler, /* MemManage: the stack guard */
    Default_Handler, /* BusFault */
    Default_Handler, /* UsageFault */
    0,               /* checksum of words 0-6, set after the link */
    0, 0, 0,         /* reserved */
    Default_Handler, /* SVCall */
    Default_Handler, /* DebugMon */
    0,               /* reserved */
    Default_Handler, /* PendSV */
    Default_Handler, /* SysTick */
    Default_Handler,   /* 0 WDT */
    TIMER0_IRQHandler, /* 1 TIMER0: the 5 ms tick */
    Default_Handler,   /* 2 TIMER1 */
    Default_Handler,   /* 3 TIMER2 */
    Default_Handler,   /* 4 TIMER3 */
    UART0_IRQHandler,  /* 5 UART0: protocol (USB serial) */
    UART1_IRQHandler,  /* 6 UART1: XBee */
    Default_Handler,   /* 7 UART2 */
    Default_Handler,   /* 8 UART3 */
    Default_Handler,   /* 9 PWM1 */
    Default_Handler,   /* 10 I2C0 */
    Default_Handler,   /* 11 I2C1 */
    Default_Handler,   /* 12 I2C2 */
    Default_Handler,   /* 13 SPI */
    Default_Handler,   /* 14 SSP0 */
    Default_Handler,   /* 15 SSP1 */
    Default_Handler,   /* 16 PLL0 */
    Default_Handler,   /* 17 RTC */
    Default_Handler,   /* 18 EINT0 */
    Default_Handler,   /* 19 EINT1 */
    Default_Handler,   /* 20 EINT2 */
    Default_Handler,   /* 21 EINT3 */
    Default_Handler,   /* 22 ADC */
    Default_Handler,   /* 23 BOD */
    Default_Handler,   /* 24 USB */
    Default_Handler,   /* 25 CAN */
    Default_Handler,   /* 26 GPDMA */
    Default_Handler,   /* 27 I2S */
    Default_Handler,   /* 28 ENET */
    Default_Handler,   /* 29 RIT */
    Default_Handler,   /* 30 MCPWM */
    Default_Handler,   /* 31 QEI */
    Default_Handler,   /* 32 PLL1 */
    Default_Handler,   /* 33 USBActivity */
    Default_Handler,   /* 34 CANActivity */
};

/* Code read protection word at 0x2FC: 0xFFFFFFFF = no protection, ISP stays available. */
__attribute__((section(".crp"), used)) const uint32_t lpc1768_crp_word = 0xFFFFFFFFu;

void lpc1768_init_memory(void)
{
    const uint32_t *src = &__data_load;
    for (uint32_t *dst = &__data_start; dst < &__data_end;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &__bss_start; dst < &__bss_end;) {
        *dst++ = 0u;
    }
    for (uint32_t *dst = &__ahb_bss_start; dst < &__ahb_bss_end;) { /* the AHB SRAM's .bss (g_dev) */
        *dst++ = 0u;
    }
}

__attribute__((noreturn)) void Reset_Handler(void)
{
    lpc1768_init_memory();
    (void)main();
    for (;;) {
        __asm volatile("wfi");
    }
}

/* An unexpected exception: stop with every axis at zero speed (the DAC at mid-scale, the PWM
 * outputs at 50 %), interrupts off, until a reset. */
__attribute__((noreturn)) void Default_Handler(void)
{
    __asm volatile("cpsid i" ::: "memory");
    lpc1768_outputs_zero();
    for (;;) {
    }
}

/* A MemManage fault: on this board only the stack guard raises one (lpc1768_stack_guard_init),
 * a push below __stack_limit. The stacking of this exception faulted too, so SP still points
 * into the guard and any push here would fault again (a HardFault, then lockup with the outputs
 * where they were). So: no push before SP is back at the top of the stack, which is free (nothing
 * returns from here), then the same stop as Default_Handler. */
__attribute__((naked, noreturn)) void MemManage_Handler(void)
{
    __asm volatile("ldr r0, =__stack_top\n\t"
                   "mov sp, r0\n\t"
                   "b Default_Handler\n\t"
                   ".ltorg" ::: "memory");
}
