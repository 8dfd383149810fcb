/*
 * board.h - the LPC1768 board layer: clock, tick timer, the two UARTs, the DAC, the running timer
 * and the IAP flash slots. Hardware drivers only; the device and its fw_port_t live in main.c.
 */
#ifndef LPC1768_BOARD_H
#define LPC1768_BOARD_H

#include <stdint.h>

#include "wire_gen.h" /* the board facts of wire.json; generated, no core dependency */

/* Clock, tick and the cycles of one tick (the tick's budget) from wire.json boards. */
#define LPC1768_CCLK_HZ WIRE_BOARD_LPC1768_CLOCK_HZ         /* PLL0: 12 MHz crystal x 24 / 3 */
#define LPC1768_TICK_US WIRE_BOARD_LPC1768_TICK_US          /* one fw_device_tick per tick */
#define LPC1768_CYCLES_PER_TICK WIRE_BOARD_LPC1768_CYCLES_PER_TICK
#define LPC1768_UART_BAUD 115200u          /* UART0, the protocol (UART1 runs at the radio module's rate) */
#define LPC1768_SLOT_SIZE 4096u         /* one 4 KB flash sector per taps slot */
#define LPC1768_SLOT_A_SECTOR 4u        /* 0x4000 */
#define LPC1768_SLOT_B_SECTOR 5u        /* 0x5000 */
#define LPC1768_PAIR_A_SECTOR 6u        /* 0x6000: pairing record A (port slot 2) */
#define LPC1768_PAIR_B_SECTOR 7u        /* 0x7000: pairing record B (port slot 3) */
#define LPC1768_PORT_SLOTS 4u           /* port slots 0, 1 (taps tables) and 2, 3 (pairing records) */
#define LPC1768_IAP_PAGE 256u           /* smallest IAP "copy RAM to flash" unit */

/* The taps-table slots, 4 KB each, in flash sectors 4 and 5 (defined in slots.c). */
extern const uint8_t crane_taps_slot_a[LPC1768_SLOT_SIZE];
extern const uint8_t crane_taps_slot_b[LPC1768_SLOT_SIZE];
/* The pairing-record slots (port slots 2 and 3), 4 KB each, in flash sectors 6 and 7 (slots.c). */
extern const uint8_t crane_pair_slot_a[LPC1768_SLOT_SIZE];
extern const uint8_t crane_pair_slot_b[LPC1768_SLOT_SIZE];

/* The drivers main.c puts into the core's fw_port_t (the ctx argument is not used). Each touches
 * only its hardware. flash_erase and flash_program mask interrupts for every IAP ROM call (about
 * 100 ms per sector erase, 1 ms per 256-byte page): the tick stops meanwhile. */
int lpc1768_flash_erase(void *ctx, unsigned slot);
int lpc1768_flash_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data, uint32_t len);
const uint8_t *lpc1768_flash_read(void *ctx, unsigned slot);
void lpc1768_dac_write(void *ctx, int16_t command_q15);
uint32_t lpc1768_rope_adc(void *ctx);  /* last 12-bit count of the rope loop on p15, > 4095: none */
uint32_t lpc1768_timer_now(void *ctx); /* TIMER1's TC at CCLK: LPC1768_CYCLES_PER_TICK per tick */

/* Clock: PLL0 to 96 MHz from the 12 MHz crystal; flash accelerator at 5 clocks; peripheral
 * clocks: TIMER0 and TIMER1 = CCLK, UART0/UART1/DAC = CCLK/4 = 24 MHz. Returns 0, or -1 if the crystal or
 * the PLL did not come up within its time limit (the chip then stays on the 4 MHz IRC, and the
 * flash drivers refuse every write: the IAP's timing argument assumes 96 MHz). */
int lpc1768_clock_init(void);

/* Fail safe after lpc1768_clock_init returned -1: on the 4 MHz IRC, DAC and PWM at zero speed,
 * no tick, no radio, flash writes refused, UART0 at the board's fault_baud (wire.json) with its RX
 * interrupt, then interrupts on (board.c). */
void lpc1768_failsafe_init(void);
#define LPC1768_IRC_HZ 4000000u /* the internal RC oscillator (UM10360 4.4.1: 4 MHz, 1 %) */

/* Peripherals: pins, UART0 and UART1 (RX interrupt), DAC at mid-scale, TIMER1 free-running
 * (the overrun check's clock), TIMER0 match every 5 ms with interrupt; NVIC priorities; then
 * interrupts on. */
void lpc1768_peripherals_init(void);

/* DAC output at mid-scale (zero speed); safe from any context. */
void lpc1768_dac_zero(void);
/* At reset the DAC pin and the PWM pins are GPIO inputs with pull-ups (UM10360 8.5: PINSEL 00,
 * PINMODE 00), so an RC-filtered PWM output would rise to 3.3 V, full speed forward, until the
 * peripherals are set up: main's second call puts every output at zero speed first thing (on
 * the reset clock, the IRC: the PWM at 833 Hz until the PLL runs, 50 % all the same). */
void lpc1768_outputs_at_boot(void);
/* Every axis at zero speed: the DAC at mid-scale, PWM1.1 and PWM1.2 at 50 % duty of the period
 * in force (latched at the next period); safe from any context, the fault handlers' stop. */
void lpc1768_outputs_zero(void);
/* The stack overflow guard: an MPU no-access region over the 32 bytes below the stack
 * (lpc1768.ld __stack_guard) and MemManage enabled; main calls it first. */
void lpc1768_stack_guard_init(void);

/* Q15 command -> 10-bit DAC code: code = (q15 + 32768) >> 6 (floor), so 0 -> 512 (mid-scale,
 * zero speed), +32767 -> 1023, -32767 -> 0; one code = 64 Q15 units = 1/512 of full speed.
 * Vout = code / 1024 * 3.3 V. No saturation needed: every int16 maps into 0..1023. */
static inline uint32_t lpc1768_dac_code(int16_t command_q15)
{
    return ((uint32_t)((int32_t)command_q15 + 32768)) >> 6;
}

/* Axes 1 and 2 (fw_port_t.axis_write): PWM1.1 on p26 and PWM1.2 on p25, each RC-filtered to an
 * analog speed command like the DAC's (docs/real-board.md). PCLK_PWM1 = CCLK / 4 = 24 MHz, the
 * period MR0 = LPC1768_PWM_PERIOD counts (20 kHz); duty = (q15 + 32768) * LPC1768_PWM_PERIOD >> 16
 * counts (floor), so 0 -> 600 (50 %, 1.65 V after the filter, zero speed), +32767 -> 1199,
 * -32767 -> 0; one count = 54.6 Q15 units = 1/600 of full speed (about 10.2 bits, as the DAC's 10).
 * (q15 + 32768) * 1200 <= 65535 * 1200 < 2^27: no overflow. Other axes are ignored. */
#define LPC1768_PWM_PERIOD WIRE_BOARD_LPC1768_PWM_PERIOD_COUNTS
static inline uint32_t lpc1768_pwm_counts(int16_t command_q15)
{
    return ((uint32_t)((int32_t)command_q15 + 32768) * LPC1768_PWM_PERIOD) >> 16;
}
void lpc1768_axis_write(void *ctx, unsigned axis, int16_t command_q15);
/* PWM1.1 (P2.0 = p26) and PWM1.2 (P2.1 = p25) at zero speed (50 % duty), 20 kHz, running
 * (lpc1768_peripherals_init calls it; the timing harness too, hil/timing.py). */
void lpc1768_pwm_init(void);

/* Status code of the last IAP call (0 = CMD_SUCCESS), for a debugger. */
extern volatile uint32_t lpc1768_iap_last_status;

#endif /* LPC1768_BOARD_H */
