/*
 * main.c - the mps2-an385 firmware (crane_fw_mps2.elf) for QEMU: the same core as the LPC1768.
 * This file owns the device (g_dev) and builds its fw_port_t from the drivers of board.c.
 *
 *   SysTick_Handler  every 5 ms: fw_device_tick(&g_dev)
 *   UART0RX_Handler  protocol UART: received bytes -> fw_device_serial_byte
 *   UART0TX_Handler  a byte went out: wakes the main loop to send the next
 *   UART1RX_Handler  radio UART (XBee API frames): received bytes -> fw_device_radio_byte
 * Main loop: fw_device_poll, move fw_device_tx_take bytes into UART0, then wfi (an idle loop
 * without wfi would make QEMU burn a host core).
 */
#include <stdint.h>

#include "board.h"
#include "crane_fw.h"

#ifndef CRANE_XBEE_API_MODE
#define CRANE_XBEE_API_MODE 2 /* XBee AP=2 (escaped); the build sets it (CMake CRANE_XBEE_API_MODE) */
#endif
#include "fw_device_def.h"
#include "handlers.h"
#include "mps2_regs.h"

fw_device_t g_dev;

/* The board's services and facts for the core. */
static const fw_port_t g_port = {
    .ctx = NULL,
    .slot_size = MPS2_SLOT_SIZE,
    .flash_erase = mps2_flash_erase,
    .flash_program = mps2_flash_program,
    .flash_read = mps2_flash_read,
    .dac_write = mps2_dac_write,
    .axis_write = mps2_axis_write,
    .timer_now = mps2_timer_now,
    .timer_per_tick = MPS2_CLOCKS_PER_TICK,
    .board = WIRE_BOARD_MPS2_AN385,
    .tick_us = MPS2_TICK_US,
    .flash_stalls_tick = 0u, /* the slots are RAM in QEMU: flash work never stops the tick */
    .pair_slots = 2u, /* the pairing records below the taps slots (port slots 2 and 3) */
};

static volatile uint32_t g_wake;
static uint8_t g_tx_buf[64];
static uint32_t g_tx_len, g_tx_pos;

void SysTick_Handler(void)
{
    (void)fw_device_tick(&g_dev);
    g_wake = 1u;
}

void UART0RX_Handler(void)
{
    UART_INTCLEAR(UART0_BASE) = UART_INT_RX;
    while (UART_STATE(UART0_BASE) & UART_STATE_RXFULL) {
        fw_device_serial_byte(&g_dev, (uint8_t)UART_DATA(UART0_BASE));
    }
    g_wake = 1u;
}

void UART0TX_Handler(void)
{
    UART_INTCLEAR(UART0_BASE) = UART_INT_TX;
    g_wake = 1u;
}

void UART1RX_Handler(void)
{
    UART_INTCLEAR(UART1_BASE) = UART_INT_RX;
    while (UART_STATE(UART1_BASE) & UART_STATE_RXFULL) {
        fw_device_radio_byte(&g_dev, (uint8_t)UART_DATA(UART1_BASE));
    }
    g_wake = 1u;
}

/* Send queued bytes while the UART takes them; a full TX buffer raises the TX interrupt when it
 * empties, which wakes the loop. */
static void uart0_tx_pump(void)
{
    for (;;) {
        if (g_tx_pos == g_tx_len) {
            g_tx_len = fw_device_tx_take(&g_dev, g_tx_buf, (uint32_t)sizeof g_tx_buf);
            g_tx_pos = 0u;
            if (g_tx_len == 0u) {
                return;
            }
        }
        if (UART_STATE(UART0_BASE) & UART_STATE_TXFULL) {
            return;
        }
        UART_DATA(UART0_BASE) = g_tx_buf[g_tx_pos++];
    }
}

int main(void)
{
    (void)fw_device_init(&g_dev, &g_port);
    fw_device_set_api_mode(&g_dev, CRANE_XBEE_API_MODE);
    mps2_peripherals_init();
    mps2_systick_start();
    __asm volatile("cpsie i" ::: "memory");
    for (;;) {
        g_wake = 0u;
        (void)fw_device_poll(&g_dev);
        uart0_tx_pump();
        __asm volatile("cpsid i" ::: "memory");
        if (!g_wake) {
            __asm volatile("wfi");
        }
        __asm volatile("cpsie i" ::: "memory");
    }
}
