/*
 * crane_fw.h - the public interface of the portable firmware core.
 *
 * This header is the contract between the core (firmware/core), the ports
 * (firmware/ports/native, lpc1768, mps2-an385) and the Python side, which
 * loads the native shared library (libcrane_fw.so) with ctypes. Keep every
 * function here callable from ctypes: plain integers, pointers and byte
 * buffers, no callbacks on the tick path, no structs passed by value.
 *
 * Byte layouts (taps table, serial frames, joystick payload), error codes,
 * state numbers, counter indices (FW_COUNTER_*), board ids and facts, and
 * the build defaults come from firmware/spec/wire.json through the generated
 * header wire_gen.h; nothing here repeats them.
 *
 * Rules for everything behind this header: no heap, no floating point,
 * fixed-size buffers whose bounds are checked, C11, -Wall -Wextra -Werror.
 */
#ifndef CRANE_FW_H
#define CRANE_FW_H

#include <stddef.h>
#include <stdint.h>

#include "wire_gen.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Firmware version reported by INFO. */
#define CRANE_FW_VERSION_MAJOR 0
#define CRANE_FW_VERSION_MINOR 1
#define CRANE_FW_VERSION_PATCH 0

/* Build limits: CMake passes them (from wire.json "build", or a -D override). */
#ifndef CRANE_MAX_TAPS
#define CRANE_MAX_TAPS WIRE_BUILD_DEFAULT_MAX_TAPS
#endif
#ifndef CRANE_RING_TICKS
#define CRANE_RING_TICKS WIRE_BUILD_DEFAULT_RING_TICKS /* power of two */
#endif
#ifndef CRANE_MAX_TABLES
#define CRANE_MAX_TABLES WIRE_BUILD_DEFAULT_MAX_TABLES /* tables in a table set */
#endif
#ifndef CRANE_SET_MAX_TAPS
#define CRANE_SET_MAX_TAPS WIRE_BUILD_DEFAULT_SET_MAX_TAPS /* taps of all the tables of a set */
#endif
#ifndef CRANE_AXES
#define CRANE_AXES WIRE_BUILD_DEFAULT_AXES /* shaped axes (wire.json build.axes: bridge, trolley, hoist) */
#endif

/* ------------------------------------------------------------------------
 * Board services a port provides: hardware drivers and board facts, no
 * policy. The flash functions are called from the main loop only
 * (fw_device_init, fw_device_poll); dac_write (once) and timer_now or timer_counter (at the
 * start and at the end) are called from the tick. Any pointer may be NULL
 * where the board lacks the service (then the core keeps the table in RAM
 * only, skips the DAC, or skips the overrun check).
 * ---------------------------------------------------------------------- */
typedef struct fw_port {
    void *ctx;
    /* Flash slots 0 (A) and 1 (B) for the taps table, each slot_size bytes. */
    uint32_t slot_size;
    int (*flash_erase)(void *ctx, unsigned slot);                       /* 0 ok */
    int (*flash_program)(void *ctx, unsigned slot, uint32_t offset,
                         const uint8_t *data, uint32_t len);            /* 0 ok */
    const uint8_t *(*flash_read)(void *ctx, unsigned slot);             /* memory-mapped view */
    /* Called once per tick with the shaped command (Q15 of full speed). */
    void (*dac_write)(void *ctx, int16_t command_q15);
    /* Free-running timer for overrun detection; NULL disables the check.
     * timer_per_tick is the number of timer units in one tick. */
    uint32_t (*timer_now)(void *ctx);
    /* The same clock as a memory-mapped up-counter (a peripheral timer's counter register) that
     * the tick reads itself instead of calling timer_now: two loads a tick instead of two calls
     * through a pointer. When set, timer_now is never called (it may then be NULL). */
    const volatile uint32_t *timer_counter;
    uint32_t timer_per_tick;
    uint8_t board;          /* a wire.json board id */
    /* 1 when an erase or program stops the tick (interrupts masked while the
     * flash is busy, the DAC holding its last value). The core then starts the
     * flash work of a COMMIT only while the net is at rest (state QUALIFY,
     * input and output zero), waiting for that up to FW_FLASH_IDLE_WAIT_US
     * (fw_device_def.h) of ticks before it answers FLASH_ERROR. (Placed in the
     * padding after board: the struct keeps its size.) */
    uint8_t flash_stalls_tick;
    /* 2 when the port has two pairing-record slots, 2 and 3, reached through the same flash
     * functions (each at least WIRE_PAIR_SIZE bytes); 0: the pairing lives in RAM only and a
     * reset leaves the board unpaired (no radio input drives). In the padding too. */
    uint8_t pair_slots;
    uint32_t tick_us;       /* the board's tick period in microseconds */
    /* The rope-length ADC of a table set with rope_source ADC (wire.json table_set): the last
     * 12-bit count of the 4-20 mA loop's shunt, or a value above WIRE_ROPE_ADC_MAX_LSB when there
     * is none yet. Called once per tick from the tick; must not block (return the last
     * conversion). NULL: the board has no rope ADC (an ADC set reads a rope fault). */
    uint32_t (*rope_adc)(void *ctx);
    /* The outputs of axes 1 .. CRANE_AXES - 1 (axis 0 is dac_write's): called once per tick and
     * axis from the tick, with the axis number and its shaped command (Q15 of full speed). NULL:
     * the board drives axis 0 only (the others are computed and reported, not output). */
    void (*axis_write)(void *ctx, unsigned axis, int16_t command_q15);
    /* Where the axes' future-output rings live: CRANE_AXES pointers to CRANE_RING_TICKS int32
     * each (cleared by fw_device_init), or NULL for the device's own (fw_device_def.h). A build
     * with CRANE_RINGS_EXTERNAL has none of its own: every pointer must be given. */
    int32_t *rings[CRANE_AXES];
} fw_port_t;

/* The whole device state. Its full definition lives in fw_device_def.h so a
 * port can place one statically; Python allocates fw_device_size() bytes
 * (8-byte aligned) instead. */
typedef struct fw_device fw_device_t;

/* Size in bytes of fw_device_t (for ctypes: allocate a buffer this big). */
size_t fw_device_size(void);

/* Initialise: pick the newest valid flash slot (else the built-in default
 * table: one tap of gain 1.0 at delay 0, qualify 0), clear all counters.
 * Returns an error code (wire.json errors); OK when a slot was loaded, and
 * still a usable device otherwise. */
int fw_device_init(fw_device_t *dev, const fw_port_t *port);

/* The 5 ms timer interrupt body: read the joystick sample (all axes), run the watchdog and
 * deadband, then per axis the gate, the scattered convolution and the net's state; swap in a
 * pending table at the first tick with no part due; call dac_write (axis 0) and axis_write (the
 * others); queue telemetry. Integer only, bounded time. Returns axis 0's shaped command.
 *
 * Per axis (docs/firmware.md "The net"): the gate passes the input once a nonzero run has lasted
 * qualify_ticks (a shorter run is spurious and never moves anything) and zero at once (a stop is
 * never delayed); each change dx of the accepted input a is scattered forward as g_k * dx to the
 * tick n + d_k, so with one table y[n] = round(sum_k g_k * a[n - d_k] / 32768) exactly, and a held
 * input comes out exactly. Fixed point: input/output Q15 int16 (-32767..32767), gains unsigned
 * Q15 summing to exactly 32768, parts Q30 in int32, their sum in int64, rounding to nearest with
 * ties toward +inf, saturated to full scale. */
int16_t fw_device_tick(fw_device_t *dev);

/* A byte received on the radio UART (XBee API frames). ISR-safe, O(1). Only samples of the
 * paired remote (the pairing record, PAIR_* commands) that are newer than the last accepted
 * one drive; see docs/firmware.md "Pairing and replay". */
void fw_device_radio_byte(fw_device_t *dev, uint8_t byte);
/* Select the XBee API mode of the radio UART: 1 or 2 (escaped). Default 2. */
void fw_device_set_api_mode(fw_device_t *dev, uint8_t api_mode);

/* The board reports faults of its own (wire.json board_faults bits, WIRE_BOARD_FAULT_*; e.g.
 * CLOCK: the crystal or PLL did not start at boot). Bits only add up (a fault stays until
 * reset); each new bit counts once (CLOCK: FW_COUNTER_CLOCK_FAULTS); unknown bits are ignored.
 * While any is set the tick never drives: every axis reads 0, as a link loss (a moving net
 * makes its shaped stop). STATUS board_fault reports them. Main loop or init only. */
void fw_device_board_fault(fw_device_t *dev, uint8_t fault_bits);

/* A byte received on the protocol UART. ISR-safe, O(1): bytes are framed
 * here; complete frames are executed by fw_device_poll. */
void fw_device_serial_byte(fw_device_t *dev, uint8_t byte);

/* Main-loop work: execute received protocol frames, and run the flash work a
 * COMMIT queued once the port allows it (see fw_port_t.flash_stalls_tick);
 * while that work waits, later frames wait behind it. Never called from the
 * tick. Returns the number of frames handled. */
int fw_device_poll(fw_device_t *dev);

/* Take up to max bytes queued for the protocol UART (replies, telemetry).
 * Returns the number of bytes copied. */
uint32_t fw_device_tx_take(fw_device_t *dev, uint8_t *buf, uint32_t max);

/* Bench/simulation input: as if a valid radio joystick sample (with ENABLE) arrived now; axis 0
 * takes value_q15, the other axes 0. */
void fw_device_joystick(fw_device_t *dev, int16_t value_q15);
/* The same with one value per axis: values[0 .. n - 1] for axes 0 .. n - 1 (the rest read 0).
 * Returns OK, or BAD_REQUEST (nothing posted) for n 0 or above CRANE_AXES, or a value -32768. */
int fw_device_joystick_axes(fw_device_t *dev, const int16_t *values_q15, unsigned n);

/* The rope length (mm) for a table set whose rope_source is COMMAND (the ROPE_LENGTH command
 * does the same): main-loop context. Returns OK, or WRONG_ROPE_SOURCE (nothing posted). */
int fw_device_rope_length(fw_device_t *dev, uint16_t length_mm);

/* Read-outs for tests and simulation (the same numbers STATUS reports). */
uint8_t  fw_device_state(const fw_device_t *dev);        /* wire.json states: SHAPE if any axis shapes, else
                                                            DRAIN if any drains, else QUALIFY */
int16_t  fw_device_input(const fw_device_t *dev);        /* axis 0: input of the last tick (after the watchdog, deadband, STOP, enable) */
int16_t  fw_device_output(const fw_device_t *dev);       /* axis 0: shaped output of the last tick */
unsigned fw_device_axes(void);                           /* CRANE_AXES of this build */
uint8_t  fw_device_axis_state(const fw_device_t *dev, unsigned axis);  /* per axis (0 for an axis the build lacks) */
int16_t  fw_device_axis_input(const fw_device_t *dev, unsigned axis);
int16_t  fw_device_axis_output(const fw_device_t *dev, unsigned axis);
/* The shaped command y of an axis before the output stage's actuator compensation (equal to its
 * output when the table set in force has no ACTUATOR block for it). */
int16_t  fw_device_axis_command(const fw_device_t *dev, unsigned axis);
uint32_t fw_device_ticks(const fw_device_t *dev);
uint32_t fw_device_counter(const fw_device_t *dev, unsigned which); /* FW_COUNTER_* (wire_gen.h) */
uint32_t fw_device_active_sequence(const fw_device_t *dev);
uint8_t  fw_device_active_slot(const fw_device_t *dev);  /* 0, 1 or 0xFF: built-in default, no slot */
uint8_t  fw_device_pending(const fw_device_t *dev);
uint8_t  fw_device_last_error(const fw_device_t *dev);
uint16_t fw_device_rope_mm(const fw_device_t *dev);     /* last valid rope length (mm) */
uint8_t  fw_device_table_index(const fw_device_t *dev); /* table of the set in force for new increments */
uint8_t  fw_device_rope_fault(const fw_device_t *dev);  /* 0 ok, 1 fault, 2 cleared but waiting for a release */
uint8_t  fw_device_board_faults(const fw_device_t *dev); /* the board_fault bits (WIRE_BOARD_FAULT_*) set so far */

/* Validate a table image without touching any device (the same check
 * COMMIT and boot apply). Returns an error code, OK when usable. */
/*@ requires table == \null || \valid_read(table + (0 .. len - 1));
    assigns \result \from indirect: table, table[0 .. len - 1], len, tick_us; */
int fw_table_validate(const uint8_t *table, uint32_t len, uint32_t tick_us);

/* CRC-32 (IEEE, = zlib.crc32) and CRC-16/CCITT-FALSE, as used on the wire. */
/*@ requires data == \null || \valid_read(data + (0 .. len - 1));
    assigns \nothing; */
uint32_t fw_crc32(const uint8_t *data, uint32_t len);
uint16_t fw_crc16(const uint8_t *data, uint32_t len);

#ifdef __cplusplus
}
#endif

#endif /* CRANE_FW_H */
