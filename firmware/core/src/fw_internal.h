/* fw_internal.h - helpers shared by the core's source files (not part of the API). */
#ifndef FW_INTERNAL_H
#define FW_INTERNAL_H

#include "fw_device_def.h"

#define FW_RING_MASK ((uint32_t)CRANE_RING_TICKS - 1u)

/* Little-endian loads and stores (byte-wise: no alignment assumed). */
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
static inline void fw_count(fw_device_t *dev, unsigned which) { dev->counters[which] = dev->counters[which] + 1u; }

/* CRC-16/CCITT-FALSE continued from crc (start with 0xFFFF). */
uint16_t fw_crc16_update(uint16_t crc, const uint8_t *data, uint32_t len);

/* Parse a table image that fw_table_validate accepted. */
void fw_table_parse(fw_taps_t *taps, const uint8_t *table);
/* Build the built-in default table image into buf (FW_TABLE_MAX_BYTES); returns its length. */
uint16_t fw_table_default(uint8_t *buf, uint32_t tick_us);
/* Length a table image claims from its header, or 0 if it cannot be a table of this build. */
uint32_t fw_table_claimed_len(const uint8_t *table, uint32_t avail);

/* Queue a frame on a TX queue; returns 0 when queued, -1 when there is no room (nothing written). */
int fw_tx_put_reply(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *payload, uint32_t len);
int fw_tx_put_telem(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *payload, uint32_t len);
uint32_t fw_tx_reply_free(const fw_device_t *dev);

/* Post a bench sample to the input mailbox (main-loop context). */
void fw_input_post_bench(fw_device_t *dev, int16_t value_q15);
/* Post a radio sample with its wire.json joystick flags (radio ISR context): the one way radio
 * input and its STOP and ENABLE bits reach the tick. */
void fw_input_post_radio(fw_device_t *dev, int16_t value_q15, uint8_t flags);

/* Reset the radio parser (keeps the api mode). */
void fw_radio_reset(fw_device_t *dev);

#endif /* FW_INTERNAL_H */
