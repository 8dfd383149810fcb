/*
 * board.h - the mps2-an385 (QEMU) board layer: SysTick tick, CMSDK UART0/UART1, a CMSDK timer as
 * free-running clock, the taps-table slots in reserved code memory. Hardware drivers only; the
 * device and its fw_port_t live in main.c (and selftest.c).
 */
#ifndef MPS2_BOARD_H
#define MPS2_BOARD_H

#include <stdint.h>

#include "wire_gen.h" /* the board facts of wire.json; generated, no core dependency */
#ifndef CRANE_AXES
#define CRANE_AXES WIRE_BUILD_DEFAULT_AXES /* as crane_fw.h: the build's shaped axes */
#endif

/* Tick and the system clock cycles of one tick from wire.json boards. */
#define MPS2_TICK_US WIRE_BOARD_MPS2_AN385_TICK_US
#define MPS2_CLOCKS_PER_TICK WIRE_BOARD_MPS2_AN385_CYCLES_PER_TICK
#define MPS2_SYSTICK_RVR (MPS2_CLOCKS_PER_TICK - 1u) /* SysTick reload; CSR = 7 */
#define MPS2_UART_BAUD 115200u
#define MPS2_SLOT_SIZE 4096u

/* The taps-table slots in the reserved top 8 KB of code memory (slots.c). Not const: the board's
 * flash driver writes them (in QEMU the code memory is RAM). */
extern uint8_t crane_taps_slot_a[MPS2_SLOT_SIZE];
extern uint8_t crane_taps_slot_b[MPS2_SLOT_SIZE];
/* The pairing-record slots (port slots 2 and 3) below them (slots.c). */
extern uint8_t crane_pair_slot_a[MPS2_SLOT_SIZE];
extern uint8_t crane_pair_slot_b[MPS2_SLOT_SIZE];
#define MPS2_PORT_SLOTS 4u /* port slots 0, 1 (taps tables) and 2, 3 (pairing records) */

/* The drivers main.c (and selftest.c) put into the core's fw_port_t; ctx is not used. The
 * "flash" behaves like NOR flash: erase sets a slot to 0xFF, program can only clear bits
 * (stored = old & new), so a core that programs without erasing is caught by its own verify;
 * it is RAM in QEMU, so flash work does not stop the tick. dac_write records the value (there
 * is no DAC). */
int mps2_flash_erase(void *ctx, unsigned slot);
int mps2_flash_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data, uint32_t len);
const uint8_t *mps2_flash_read(void *ctx, unsigned slot);
void mps2_dac_write(void *ctx, int16_t command_q15);
uint32_t mps2_timer_now(void *ctx); /* mps2_clock_now: MPS2_CLOCKS_PER_TICK per tick */

/* The last value dac_write received and the number of calls. */
extern volatile int16_t mps2_dac_last;
extern volatile uint32_t mps2_dac_writes;
/* axis_write (axes 1 ..): records each axis's last command (no output hardware; the telemetry
 * reports every axis) and counts the calls. */
void mps2_axis_write(void *ctx, unsigned axis, int16_t command_q15);
extern volatile int16_t mps2_axis_last[CRANE_AXES];
extern volatile uint32_t mps2_axis_writes;

/* Free-running 25 MHz counter (CMSDK timer 0 counting down from 0xFFFFFFFF, inverted). */
uint32_t mps2_clock_now(void);

/* CMSDK timer 0 free-running (no interrupt), the SysTick priority. */
void mps2_clock_init(void);

/* mps2_clock_init, then UART0 and UART1 at 115200 with RX interrupts and a
 * UART0 TX interrupt (wakes the main loop); NVIC: the four handlers at one priority. */
void mps2_peripherals_init(void);

/* SysTick every 5 ms from the 25 MHz processor clock (RVR = 124999, CSR = 7), same priority as
 * the UART handlers. */
void mps2_systick_start(void);
void mps2_systick_stop(void);

#endif /* MPS2_BOARD_H */
