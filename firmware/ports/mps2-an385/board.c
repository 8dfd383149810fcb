/*
 * board.c - mps2-an385 (QEMU) drivers and peripheral set-up; no device, no policy.
 */
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "mps2_regs.h"

volatile int16_t mps2_dac_last;
volatile uint32_t mps2_dac_writes;

/* Port slots 0, 1: taps tables A, B; 2, 3: pairing records A, B (slot < MPS2_PORT_SLOTS). */
static uint8_t *slot_base(unsigned slot)
{
    static uint8_t *const base[MPS2_PORT_SLOTS] = {crane_taps_slot_a, crane_taps_slot_b, crane_pair_slot_a,
                                                   crane_pair_slot_b};
    return base[slot];
}

int mps2_flash_erase(void *ctx, unsigned slot)
{
    (void)ctx;
    if (slot >= MPS2_PORT_SLOTS) {
        return -1;
    }
    volatile uint8_t *p = slot_base(slot);
    for (uint32_t i = 0; i < MPS2_SLOT_SIZE; i++) {
        p[i] = 0xFFu;
    }
    return 0;
}

int mps2_flash_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data, uint32_t len)
{
    (void)ctx;
    if (slot >= MPS2_PORT_SLOTS || data == NULL || offset > MPS2_SLOT_SIZE || len > MPS2_SLOT_SIZE - offset) {
        return -1;
    }
    volatile uint8_t *p = slot_base(slot) + offset;
    for (uint32_t i = 0; i < len; i++) {
        p[i] = (uint8_t)(p[i] & data[i]); /* NOR flash: programming only clears bits */
    }
    return 0;
}

const uint8_t *mps2_flash_read(void *ctx, unsigned slot)
{
    (void)ctx;
    return slot >= MPS2_PORT_SLOTS ? NULL : slot_base(slot);
}

void mps2_dac_write(void *ctx, int16_t command_q15)
{
    (void)ctx;
    mps2_dac_last = command_q15;
    mps2_dac_writes = mps2_dac_writes + 1u;
}

volatile int16_t mps2_axis_last[CRANE_AXES];
volatile uint32_t mps2_axis_writes;

void mps2_axis_write(void *ctx, unsigned axis, int16_t command_q15)
{
    (void)ctx;
    if (axis < CRANE_AXES) {
        mps2_axis_last[axis] = command_q15;
    }
    mps2_axis_writes = mps2_axis_writes + 1u;
}

uint32_t mps2_clock_now(void)
{
    return ~TIMER_VALUE(TIMER0_BASE);
}

uint32_t mps2_timer_now(void *ctx)
{
    (void)ctx;
    return mps2_clock_now();
}

static void uart_init(uint32_t base, uint32_t ctrl)
{
    UART_CTRL(base) = 0u;
    UART_BAUDDIV(base) = MPS2_SYSCLK_HZ / MPS2_UART_BAUD; /* 217; QEMU needs >= 16 to transmit */
    UART_INTCLEAR(base) = UART_INT_TX | UART_INT_RX;
    UART_CTRL(base) = ctrl;
}

#define HANDLER_PRIORITY (2u << 5) /* one priority for all handlers: no preemption among them */

void mps2_clock_init(void)
{
    TIMER_CTRL(TIMER0_BASE) = 0u;
    TIMER_RELOAD(TIMER0_BASE) = 0xFFFFFFFFu;
    TIMER_VALUE(TIMER0_BASE) = 0xFFFFFFFFu;
    TIMER_CTRL(TIMER0_BASE) = 1u; /* enable, no interrupt, internal clock */
    SCB_SHPR3 = (SCB_SHPR3 & 0x00FFFFFFu) | (HANDLER_PRIORITY << 24);
}

void mps2_peripherals_init(void)
{
    mps2_clock_init();

    uart_init(UART0_BASE, UART_CTRL_TXEN | UART_CTRL_RXEN | UART_CTRL_RXIRQ | UART_CTRL_TXIRQ);
    uart_init(UART1_BASE, UART_CTRL_TXEN | UART_CTRL_RXEN | UART_CTRL_RXIRQ);

    NVIC_IPR_BYTE(IRQ_UART0_RX) = HANDLER_PRIORITY;
    NVIC_IPR_BYTE(IRQ_UART0_TX) = HANDLER_PRIORITY;
    NVIC_IPR_BYTE(IRQ_UART1_RX) = HANDLER_PRIORITY;
    NVIC_ISER0 = (1u << IRQ_UART0_RX) | (1u << IRQ_UART0_TX) | (1u << IRQ_UART1_RX);
}

void mps2_systick_start(void)
{
    SYST_CSR = 0u;
    SYST_RVR = MPS2_SYSTICK_RVR;
    SYST_CVR = 0u;
    SYST_CSR = 7u; /* processor clock, interrupt, enable */
}

void mps2_systick_stop(void)
{
    SYST_CSR = 0u;
}
