/*
 * fuzz_common.h - shared parts of the libFuzzer harnesses (docs/testing.md "Fuzzing the
 * firmware"): a device over the native RAM flash port, a known good table to preload, and the
 * invariants every harness asserts after each tick.
 *
 * Everything goes through the public API (crane_fw.h, fw_native.h); byte layouts come from
 * wire_gen.h. A broken invariant calls FUZZ_CHECK's abort(), which libFuzzer reports as a crash
 * with the input that caused it.
 */
#ifndef FUZZ_COMMON_H
#define FUZZ_COMMON_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "crane_fw.h"
#include "fw_device_def.h"
#include "fw_native.h"

#define FUZZ_CHECK(cond, ...)                                                        \
    do {                                                                             \
        if (!(cond)) {                                                               \
            fprintf(stderr, "fuzz invariant broken: %s (%s:%d): ", #cond, __FILE__, __LINE__); \
            fprintf(stderr, __VA_ARGS__);                                            \
            fputc('\n', stderr);                                                     \
            abort();                                                                 \
        }                                                                            \
    } while (0)

/* One flash slot: room for the largest table of the build. */
#define FUZZ_SLOT_BYTES 2048u
#if FUZZ_SLOT_BYTES < FW_TABLE_MAX_BYTES
#error "FUZZ_SLOT_BYTES must hold the largest table"
#endif

static inline void fuzz_st16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static inline void fuzz_st32(uint8_t *p, uint32_t v)
{
    for (unsigned i = 0; i < 4u; i++) {
        p[i] = (uint8_t)(v >> (8u * i));
    }
}

static inline uint16_t fuzz_ld16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static inline uint32_t fuzz_ld32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* The table the radio and serial harnesses may preload into slot A: three uneven taps (delays
 * 0, 3, 7), qualify 4 ticks, link timeout 2 ticks (below qualify), sequence 1. Small delays so a
 * short input reaches every state. Returns the image length. */
#define FUZZ_TABLE_TAPS 3u
#define FUZZ_TABLE_QUALIFY 4u
#define FUZZ_TABLE_MAX_DELAY 7u
static inline uint32_t fuzz_make_table(uint8_t *out, uint32_t tick_us)
{
    static const uint16_t delays[FUZZ_TABLE_TAPS] = {0u, 3u, FUZZ_TABLE_MAX_DELAY};
    static const uint16_t gains[FUZZ_TABLE_TAPS] = {WIRE_TABLE_GAIN_ONE_Q15 / 2u, WIRE_TABLE_GAIN_ONE_Q15 / 4u,
                                                    WIRE_TABLE_GAIN_ONE_Q15 / 4u};
    uint32_t len = WIRE_TABLE_BYTES(FUZZ_TABLE_TAPS);
    memset(out, 0, len);
    fuzz_st32(out + WIRE_TABLE_HDR_OFF_MAGIC, WIRE_TABLE_MAGIC);
    fuzz_st16(out + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION, WIRE_TABLE_LAYOUT_VERSION);
    fuzz_st16(out + WIRE_TABLE_HDR_OFF_NUM_TAPS, FUZZ_TABLE_TAPS);
    fuzz_st32(out + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US, tick_us);
    fuzz_st16(out + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS, FUZZ_TABLE_QUALIFY);
    fuzz_st16(out + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS, 2u);
    fuzz_st32(out + WIRE_TABLE_HDR_OFF_SEQUENCE, 1u);
    /* an XBee ADC joystick calibration (mid-scale centre, a span inside the range) so that I/O
     * sample frames reach the accept path as data frames do */
    fuzz_st16(out + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB, (uint16_t)((WIRE_IO_ADC_MAX_LSB + 1u) / 2u));
    fuzz_st16(out + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB, (uint16_t)((WIRE_IO_ADC_MAX_LSB + 1u) / 2u - 12u));
    for (unsigned k = 0; k < FUZZ_TABLE_TAPS; k++) {
        uint8_t *tap = out + WIRE_TABLE_HEADER_SIZE + WIRE_TABLE_TAP_SIZE * k;
        fuzz_st16(tap + WIRE_TAP_OFF_DELAY_TICKS, delays[k]);
        fuzz_st16(tap + WIRE_TAP_OFF_GAIN_Q15, gains[k]);
    }
    fuzz_st32(out + len - WIRE_TABLE_CRC_SIZE, fw_crc32(out, len - WIRE_TABLE_CRC_SIZE));
    return len;
}

/* A device over the native RAM flash port (slots erased, or slot A holding `image`). */
typedef struct fuzz_board {
    fw_native_port_t np;
    uint8_t flash[2u * FUZZ_SLOT_BYTES];
    _Alignas(8) fw_device_t dev;
    int init_rc;
} fuzz_board_t;

static inline void fuzz_board_init(fuzz_board_t *b, const uint8_t *image, uint32_t image_len, uint32_t tick_us,
                                   int with_flash, uint8_t flash_stalls_tick)
{
    memset(b->flash, 0xFF, sizeof b->flash);
    if (image != NULL && image_len <= FUZZ_SLOT_BYTES) {
        memcpy(b->flash, image, image_len);
    }
    const fw_port_t *port = fw_native_port_ram(&b->np, with_flash ? b->flash : NULL, FUZZ_SLOT_BYTES, tick_us);
    b->np.port.flash_stalls_tick = flash_stalls_tick;
    b->init_rc = fw_device_init(&b->dev, port);
}

/* What the harnesses track across ticks to check the invariants. */
typedef struct fuzz_track {
    uint32_t ticks;                         /* fw_device_ticks after the last tick */
    uint32_t counters[FW_COUNTER_COUNT];    /* last read-outs (since the last RESET_COUNTERS) */
    int32_t max_abs_input;                  /* largest |input| of any tick so far (axis 0) */
    int32_t axis_max_abs_input[CRANE_AXES]; /* the same per axis */
    int16_t last_input;
    uint32_t input_run;                     /* ticks the input has had its present value */
} fuzz_track_t;

static inline void fuzz_track_init(fuzz_track_t *t, const fw_device_t *dev)
{
    memset(t, 0, sizeof *t);
    t->ticks = fw_device_ticks(dev);
    for (unsigned i = 0; i < FW_COUNTER_COUNT; i++) {
        t->counters[i] = fw_device_counter(dev, i);
    }
}

/* Counters never decrease (unless `reset`: a RESET_COUNTERS was executed since the last look). */
static inline void fuzz_check_counters(fuzz_track_t *t, const fw_device_t *dev, int reset)
{
    for (unsigned i = 0; i < FW_COUNTER_COUNT; i++) {
        uint32_t c = fw_device_counter(dev, i);
        FUZZ_CHECK(reset || c >= t->counters[i], "counter %u went from %u to %u", i, t->counters[i], c);
        t->counters[i] = c;
    }
}

/* After one fw_device_tick that returned y: the promises of docs/firmware.md "Proofs". */
static inline void fuzz_check_tick(fuzz_track_t *t, const fw_device_t *dev, int16_t y)
{
    int16_t x = fw_device_input(dev);
    uint8_t st = fw_device_state(dev);
    FUZZ_CHECK(fw_device_ticks(dev) == t->ticks + 1u, "ticks %u after %u", fw_device_ticks(dev), t->ticks);
    t->ticks = fw_device_ticks(dev);
    /* Q15 range, never -32768 (saturation, proof 6) and the tick's result is the read-out. */
    FUZZ_CHECK(y >= -32767 && y <= 32767, "output %d", y);
    FUZZ_CHECK(x >= -32767 && x <= 32767, "input %d", x);
    FUZZ_CHECK(fw_device_output(dev) == y, "read-out %d != tick %d", fw_device_output(dev), y);
    FUZZ_CHECK(st < WIRE_STATE_COUNT, "state %u", st);
    /* QUALIFY means nothing accepted, nothing due: the output is exactly 0 (proof 3). */
    FUZZ_CHECK(st != WIRE_STATE_QUALIFY || y == 0, "state QUALIFY with output %d", y);
    /* The shaped command is a weighted mean of accepted inputs (each 0 or the input): never beyond
     * the largest input seen (proof 4). It is the output unless an actuator block compensates the
     * axis (docs/firmware.md "Actuator compensation"), whose output is only bounded by full scale
     * (checked above) and is 0 in QUALIFY. */
    int32_t ax = x < 0 ? -(int32_t)x : x;
    if (ax > t->max_abs_input) {
        t->max_abs_input = ax;
    }
    const int16_t c = fw_device_axis_command(dev, 0);
    int32_t ay = c < 0 ? -(int32_t)c : c;
    FUZZ_CHECK(ay <= t->max_abs_input, "|output| %d above every input (max %d)", ay, t->max_abs_input);
    /* The same promises for every axis, each on its own input and output. */
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        const int16_t xk = fw_device_axis_input(dev, k), yk = fw_device_axis_output(dev, k);
        const uint8_t sk = fw_device_axis_state(dev, k);
        FUZZ_CHECK(xk >= -32767 && xk <= 32767 && yk >= -32767 && yk <= 32767, "axis %u: input %d output %d", k,
                   xk, yk);
        FUZZ_CHECK(sk < WIRE_STATE_COUNT && (sk != WIRE_STATE_QUALIFY || yk == 0), "axis %u: state %u output %d", k,
                   sk, yk);
        FUZZ_CHECK(sk <= st || st == WIRE_STATE_SHAPE, "axis %u: state %u beside the device's %u", k, sk, st);
        const int16_t ck = fw_device_axis_command(dev, k);
        const int32_t axk = xk < 0 ? -(int32_t)xk : xk, ayk = ck < 0 ? -(int32_t)ck : ck;
        if (axk > t->axis_max_abs_input[k]) {
            t->axis_max_abs_input[k] = axk;
        }
        FUZZ_CHECK(ayk <= t->axis_max_abs_input[k], "axis %u: |output| %d above every input (max %d)", k, ayk,
                   t->axis_max_abs_input[k]);
    }
    if (x == t->last_input && t->ticks > 1u) {
        t->input_run++;
    } else {
        t->input_run = 1u;
        t->last_input = x;
    }
}

/* With one known table in force (qualify q, last delay d, flags): an input held long enough comes
 * out exactly (proof 3), a zero input held past the last delay gives 0, NO_DRIVE never moves;
 * y is the shaped command of axis 0 (fw_device_axis_command: the output before an actuator
 * block's compensation, which the proofs are about). */
static inline void fuzz_check_held(const fuzz_track_t *t, int16_t y, uint32_t q, uint32_t d, uint16_t flags)
{
    if (flags & WIRE_TABLE_FLAG_NO_DRIVE) {
        FUZZ_CHECK(y == 0, "NO_DRIVE table with output %d", y);
        return;
    }
    if (t->last_input == 0 && t->input_run >= d + 2u) {
        FUZZ_CHECK(y == 0, "input 0 for %u ticks (last delay %u) but output %d", t->input_run, d, y);
    }
    if (t->last_input != 0 && t->input_run >= q + d + 2u) {
        FUZZ_CHECK(y == t->last_input, "input %d held %u ticks (qualify %u, last delay %u) but output %d",
                   t->last_input, t->input_run, q, d, y);
    }
}

#endif /* FUZZ_COMMON_H */
