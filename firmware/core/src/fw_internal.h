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
/*@ requires \valid_read(p + (0 .. 3));
    assigns \nothing; */
static inline uint32_t fw_ld32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
/*@ requires \valid(p + (0 .. 1));
    assigns p[0 .. 1]; */
static inline void fw_st16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}
/*@ requires \valid(p + (0 .. 3));
    assigns p[0 .. 3]; */
static inline void fw_st32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

/* 1 when a[0 .. len - 1] == b[0 .. len - 1] (memcmp's answer as a yes or no, in a form WP reads
 * without libc's char-pointer casts). */
/*@ requires \valid_read(a + (0 .. len - 1)) && \valid_read(b + (0 .. len - 1));
    assigns \nothing;
    ensures \result == 1 <==> (\forall integer i; 0 <= i < len ==> a[i] == b[i]); */
static inline int fw_same_bytes(const uint8_t *a, const uint8_t *b, uint32_t len)
{
    /*@ loop invariant 0 <= i <= len;
        loop invariant \forall integer j; 0 <= j < i ==> a[j] == b[j];
        loop assigns i;
        loop variant len - i; */
    for (uint32_t i = 0; i < len; i++) {
        if (a[i] != b[i]) {
            return 0;
        }
    }
    return 1;
}

/* Count an event on a counter (one writer per counter). */
/*@ requires \valid(dev) && which < FW_COUNTER_COUNT;
    assigns dev->counters[which]; */
static inline void fw_count(fw_device_t *dev, unsigned which) { dev->counters[which] = dev->counters[which] + 1u; }

/* CRC-16/CCITT-FALSE continued from crc (start with 0xFFFF). */
/*@ requires data == \null || \valid_read(data + (0 .. len - 1));
    assigns \nothing; */
uint16_t fw_crc16_update(uint16_t crc, const uint8_t *data, uint32_t len);

/* Parse a table image that fw_table_validate accepted. Any bytes parse safely: only the buffer's
 * FW_TABLE_MAX_BYTES are read and each table recorded lies in the tap pool (a valid image parses
 * whole). (Its assigns clause is checked by Eva's outputs, eva_parse.c, not WP: docs/proofs.md
 * "The A/B store".) */
/*@ requires \valid(taps) && \valid_read(table + (0 .. FW_TABLE_MAX_BYTES - 1));
    assigns *taps; */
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

/* Queue a frame on a TX queue; returns 0 when queued, -1 when there is no room (nothing written).
 * (fw_tx_put_reply's assigns clause is checked by Eva's outputs, eva_reply.c, not WP.) */
/*@ requires \valid(dev) && \valid_read(payload + (0 .. len - 1));
    assigns dev->tx_reply[0 .. FW_TX_REPLY_BYTES - 1], dev->txr_head; */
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
/*@ requires \valid_read(dev);
    assigns \nothing; */
int fw_net_at_rest(const fw_device_t *dev);
/* Serial-number arithmetic (RFC 1982): a is newer than b (1 .. 2^(n-1) - 1 ahead, mod 2^n). */
static inline int fw_newer16(uint16_t a, uint16_t b) { return (int16_t)(uint16_t)(a - b) > 0; }
/*@ assigns \nothing; */
static inline int fw_newer32(uint32_t a, uint32_t b) { return (int32_t)(uint32_t)(a - b) > 0; }

/* Reset the radio parser (keeps the api mode). */
void fw_radio_reset(fw_device_t *dev);

/* Flash slots of a port: 0 (A) and 1 (B) for the taps table, 2 and 3 for the pairing record. */
#define FW_FLASH_SLOTS 4u

#ifdef __FRAMAC__
/* The port's flash services as the proofs of the A/B store see them (Frama-C only; docs/proofs.md
 * "The A/B store"). A ghost cell per slot stands for the slot's bytes: a service that may change
 * them (wholly, in part when the power is cut, or not at all when it fails) assigns that slot's
 * cell and no other, and says nothing of what the bytes become; a read changes nothing and gives
 * NULL or a view of fw_flash_slot_bytes bytes (at least the port's slot_size) for a table slot, of
 * a whole record for a pairing slot. The store's
 * contracts require the port's pointers to be these three (or NULL: no flash). */
//@ ghost unsigned fw_flash_cell[FW_FLASH_SLOTS];
//@ ghost uint32_t fw_flash_slot_bytes;
/*@ requires slot < FW_FLASH_SLOTS;
    assigns fw_flash_cell[slot]; */
int fw_spec_flash_erase(void *ctx, unsigned slot);
/*@ requires slot < FW_FLASH_SLOTS && \valid_read(data + (0 .. len - 1));
    assigns fw_flash_cell[slot]; */
int fw_spec_flash_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data, uint32_t len);
/*@ requires slot < FW_FLASH_SLOTS;
    assigns \nothing;
    ensures \result == \null || \valid_read(\result + (0 .. (slot <= 1u ? fw_flash_slot_bytes : WIRE_PAIR_SIZE) - 1)); */
const uint8_t *fw_spec_flash_read(void *ctx, unsigned slot);
/*@ predicate fw_store_port(fw_port_t pt) =
      (pt.flash_erase == \null || pt.flash_erase == &fw_spec_flash_erase) &&
      (pt.flash_program == \null || pt.flash_program == &fw_spec_flash_program) &&
      (pt.flash_read == \null || pt.flash_read == &fw_spec_flash_read) &&
      pt.slot_size <= fw_flash_slot_bytes;
*/
#endif

#endif /* FW_INTERNAL_H */
