/*
 * main.c - the mbed LPC1768 firmware: the device, its port, its interrupt handlers and the main
 * loop. This file owns the device (g_dev) and builds the fw_port_t from the board drivers of
 * board.c; board.c knows neither the device nor the core's policies.
 *
 * Interrupts (all at one NVIC priority, so they never preempt one another; prototypes in
 * handlers.h, placed in the vector table by startup.c):
 *   TIMER0_IRQHandler  every 5 ms: acknowledge MR0, fw_device_tick(&g_dev) (which writes the DAC)
 *   UART0_IRQHandler   protocol UART (USB serial, /dev/ttyACM0 on the host): every received byte
 *                      -> fw_device_serial_byte; a THRE interrupt only wakes the main loop
 *   UART1_IRQHandler   XBee UART: every received byte -> fw_device_radio_byte
 * Main loop: fw_device_poll (protocol commands; the flash work of a COMMIT, which the core runs
 * only while the net is at rest because an IAP call stops the tick), then moves the bytes of
 * fw_device_tx_take into the UART0 FIFO, then sleeps (wfi) until the next interrupt. A COMMIT
 * waiting for rest does not block the loop: ticks, telemetry and the UARTs go on meanwhile.
 *
 * crane_timing_setup() is for cycle counting under an emulator (hil/timing.py): it sets up the
 * memory and g_dev exactly like reset does, but touches no clock or peripheral register.
 */
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "crane_fw.h"
#include "handlers.h"

#ifndef CRANE_XBEE_API_MODE
#define CRANE_XBEE_API_MODE 2 /* XBee AP=2 (escaped); the build sets it (CMake CRANE_XBEE_API_MODE) */
#endif
#include "fw_device_def.h"
#include "lpc1768_regs.h"

/* The three axes' future-output rings (4096 int32 ticks, 16 KB each) do not fit one RAM region
 * beside the rest of the device: this build places them itself (CRANE_RINGS_EXTERNAL), two in the
 * 32 KB AHB SRAM and the third in local SRAM with g_dev (lpc1768.ld). */
#if CRANE_AXES > 3
#error "the LPC1768 has room for three 16 KB rings (lpc1768.ld)"
#endif
__attribute__((section(".ahb_bss"))) static int32_t g_ring_ahb[CRANE_AXES > 2 ? 2 : CRANE_AXES][CRANE_RING_TICKS];
#if CRANE_AXES > 2
static int32_t g_ring_local[CRANE_RING_TICKS];
#endif
fw_device_t g_dev;

/* The board's services and facts for the core. Building it touches no register. */
static const fw_port_t g_port = {
    .ctx = NULL,
    .slot_size = LPC1768_SLOT_SIZE,
    .flash_erase = lpc1768_flash_erase,
    .flash_program = lpc1768_flash_program,
    .rope_adc = lpc1768_rope_adc,
    .flash_read = lpc1768_flash_read,
    .dac_write = lpc1768_dac_write,
    .timer_now = lpc1768_timer_now,
    .timer_counter = &T1_TC, /* the same clock, read by the tick without a call */
    .timer_per_tick = LPC1768_CYCLES_PER_TICK,
    .board = WIRE_BOARD_LPC1768,
    .tick_us = LPC1768_TICK_US,
    .flash_stalls_tick = 1u, /* IAP calls run with interrupts masked (board.c) */
    .pair_slots = 2u, /* the pairing records in flash sectors 6 and 7 (port slots 2 and 3) */
    .axis_write = lpc1768_axis_write, /* axes 1 and 2: PWM1 channels (board.c) */
#if CRANE_AXES > 2
    .rings = {g_ring_ahb[0], g_ring_ahb[1], g_ring_local},
#elif CRANE_AXES > 1
    .rings = {g_ring_ahb[0], g_ring_ahb[1]},
#else
    .rings = {g_ring_ahb[0]},
#endif
};

static volatile uint32_t g_wake;        /* set by every handler: the main loop has work */
static uint8_t g_tx_buf[64];            /* bytes taken from the core, not yet in the FIFO */
static uint32_t g_tx_len, g_tx_pos;

void TIMER0_IRQHandler(void)
{
    T0_IR = 1u; /* acknowledge MR0 */
    g_wake = 1u; /* before the tick, so that the tick is a tail call (the main loop runs only after the handler) */
    (void)fw_device_tick(&g_dev);
}

void UART0_IRQHandler(void)
{
    (void)UART_IIR(UART0_BASE); /* reading IIR clears a THRE interrupt */
    while (UART_LSR(UART0_BASE) & UART_LSR_RDR) {
        fw_device_serial_byte(&g_dev, (uint8_t)UART_RBR(UART0_BASE));
    }
    if (UART_LSR(UART0_BASE) & UART_LSR_THRE) {
        UART_IER(UART0_BASE) = UART_IER_RBR; /* FIFO drained: the main loop refills it */
    }
    g_wake = 1u;
}

void UART1_IRQHandler(void)
{
    (void)UART_IIR(UART1_BASE);
    while (UART_LSR(UART1_BASE) & UART_LSR_RDR) {
        fw_device_radio_byte(&g_dev, (uint8_t)UART_RBR(UART1_BASE));
    }
    g_wake = 1u;
}

/* Move queued reply/telemetry bytes into the UART0 TX FIFO (16 bytes whenever it is empty). If
 * bytes remain, enable the THRE interrupt so the loop wakes when the FIFO has drained.
 * Main-loop context only (the only caller of fw_device_tx_take). External so that the image
 * keeps it as a function of its own (tests/qemu runs it under Unicorn). */
void lpc1768_uart0_tx_pump(void);
void lpc1768_uart0_tx_pump(void)
{
    for (;;) {
        if (g_tx_pos == g_tx_len) {
            g_tx_len = fw_device_tx_take(&g_dev, g_tx_buf, (uint32_t)sizeof g_tx_buf);
            g_tx_pos = 0u;
            if (g_tx_len == 0u) {
                return;
            }
        }
        if (!(UART_LSR(UART0_BASE) & UART_LSR_THRE)) {
            UART_IER(UART0_BASE) = UART_IER_RBR | UART_IER_THRE;
            if (!(UART_LSR(UART0_BASE) & UART_LSR_THRE)) {
                return; /* the THRE interrupt will wake us */
            }
            continue;
        }
        for (uint32_t n = 0; n < UART_FIFO_SIZE && g_tx_pos < g_tx_len; n++) {
            UART_THR(UART0_BASE) = g_tx_buf[g_tx_pos++];
        }
    }
}

/* Sleep until an interrupt unless one already came since g_wake was cleared. The check runs
 * with PRIMASK set; wfi still wakes on a pending interrupt, which then runs after cpsie. */
static void sleep_until_interrupt(void)
{
    __asm volatile("cpsid i" ::: "memory");
    if (!g_wake) {
        __asm volatile("wfi");
    }
    __asm volatile("cpsie i" ::: "memory");
}

void crane_timing_setup(void)
{
    lpc1768_init_memory();
    (void)fw_device_init(&g_dev, &g_port);
    fw_device_set_api_mode(&g_dev, CRANE_XBEE_API_MODE);
}

int main(void)
{
    lpc1768_stack_guard_init();
    lpc1768_outputs_at_boot();
    const int clock_ok = lpc1768_clock_init() == 0;
    (void)fw_device_init(&g_dev, &g_port);
    fw_device_set_api_mode(&g_dev, CRANE_XBEE_API_MODE);
    if (clock_ok) {
        lpc1768_peripherals_init();
    } else {
        /* The crystal or PLL did not start: the divisors of 96 MHz would give 4800 baud and a
         * 120 ms tick on the IRC. Fail safe instead: outputs at zero speed, no tick, no radio;
         * STATUS reports board_fault CLOCK at the fault rate (docs/real-board.md "Clock fault"). */
        fw_device_board_fault(&g_dev, WIRE_BOARD_FAULT_CLOCK);
        lpc1768_failsafe_init();
    }
    for (;;) {
        g_wake = 0u;
        (void)fw_device_poll(&g_dev);
        lpc1768_uart0_tx_pump();
        sleep_until_interrupt();
    }
}
