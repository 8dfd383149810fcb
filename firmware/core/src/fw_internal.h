/* fw_internal.h - helpers shared by the core's source files (not part of the API). */
#ifndef FW_INTERNAL_H
#define FW_INTERNAL_H

#include "fw_device_def.h"

#define FW_RING_MASK ((uint32_t)CRANE_RING_TICKS - 1u)

/* Little-endian loads and stores (byte-wise: no alignment assumed). */
/*@ requires \valid_read(p + (0 .. 1));
    assigns \nothing;
    ensures \result == p[0] + 256 * p[1]; */
static inline uint16_t fw_ld16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t fw_ld32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline void fw_st16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}
static inline void fw_st32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

/* Count an event on a counter (one writer per counter). */
/*@ requires \valid(dev) && which < FW_COUNTER_COUNT;
    assigns dev->counters[which]; */
static inline void fw_count(fw_device_t *dev, unsigned which) { dev->counters[which] = dev->counters[which] + 1u; }

/* CRC-16/CCITT-FALSE continued from crc (start with 0xFFFF). */
uint16_t fw_crc16_update(uint16_t crc, const uint8_t *data, uint32_t len);

/* Parse a table image that fw_table_validate accepted. */
void fw_table_parse(fw_taps_t *taps, const uint8_t *table);
/* Build the built-in default table image into buf (FW_TABLE_MAX_BYTES); returns its length. */
uint16_t fw_table_default(uint8_t *buf, uint32_t tick_us);
/* The NAMUR thresholds of a rope ADC calibration (counts c4 at 4 mA, c20 > c4 at 20 mA): a count
 * below *lo or above *hi is a current outside wire.json rope.fault_below_ua .. fault_above_ua. */
void fw_rope_thresholds(uint32_t c4, uint32_t c20, uint32_t *lo, uint32_t *hi);
/* The table a rope length selects: from table cur with the set's hysteresis (fresh = 0), or
 * without a history (fresh = 1: the plain breakpoints). O(log num_tables). */
uint8_t fw_set_select(const fw_taps_t *t, uint8_t cur, uint16_t mm, int fresh);
/* Length a table image claims from its header, or 0 if it cannot be a table of this build. */
uint32_t fw_table_claimed_len(const uint8_t *table, uint32_t avail);

/* Queue a frame on a TX queue; returns 0 when queued, -1 when there is no room (nothing written). */
int fw_tx_put_reply(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *payload, uint32_t len);
int fw_tx_put_telem(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *payload, uint32_t len);
uint32_t fw_tx_reply_free(const fw_device_t *dev);

/* Post a bench sample (ENABLE) to its mailbox (main-loop context): values[0 .. n - 1] for axes
 * 0 .. n - 1 (n <= CRANE_AXES), the other axes 0; -32768 is posted as -32767. */
void fw_input_post_bench(fw_device_t *dev, const int16_t *values_q15, unsigned n);
/* Post a radio sample with its wire.json joystick flags (radio ISR context): the one way radio
 * input and its STOP and ENABLE bits reach the tick. Values as fw_input_post_bench's. */
void fw_input_post_radio(fw_device_t *dev, const int16_t *values_q15, unsigned n, uint8_t flags);

/* The source of a radio frame, as its frame type gives it: the 64-bit address (big endian,
 * as on the air) when the frame has one (has64 = 1; a 16-bit source is never paired, so its
 * address is not kept); and the RX options byte (platform facts: 0x02 address broadcast, 0x04
 * PAN broadcast). */
typedef struct fw_radio_src {
    uint8_t has64;
    uint8_t options;
    uint8_t addr64[8];
} fw_radio_src_t;

/* The sequence a joystick sample carries (absent for frames without one: pass NULL). */
typedef struct fw_radio_seq {
    uint16_t session; /* the remote's session (0 while the payload has none) */
    uint16_t seq;     /* the sample's sequence within its session */
} fw_radio_seq_t;

/* Pairing (fw_pair.c, main loop): load the newest valid record at init; run the record writes
 * the radio ISR and PAIR_TEACH asked for (at rest where the flash stops the tick). */
void fw_pair_init(fw_device_t *dev);
void fw_pair_service(fw_device_t *dev);
/* The PAIR_* command handlers (fw_protocol.c's dispatch table names them). */
void cmd_pair_get(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len);
void cmd_pair_set(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len);
void cmd_pair_clear(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len);
void cmd_pair_teach(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len);
/* Nothing in motion: every axis in state QUALIFY, its input and output zero (the outputs at zero speed). */
int fw_net_at_rest(const fw_device_t *dev);
/* Serial-number arithmetic (RFC 1982): a is newer than b (1 .. 2^(n-1) - 1 ahead, mod 2^n). */
static inline int fw_newer16(uint16_t a, uint16_t b) { return (int16_t)(uint16_t)(a - b) > 0; }
static inline int fw_newer32(uint32_t a, uint32_t b) { return (int32_t)(uint32_t)(a - b) > 0; }

/* Reset the radio parser (keeps the api mode). */
void fw_radio_reset(fw_device_t *dev);

#endif /* FW_INTERNAL_H */
