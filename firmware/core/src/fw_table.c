/* fw_table.c - validation and parsing of the taps table (layout: wire.json "table").
 *
 * Validation order (first failing check wins; host/table.py validate_table mirrors it):
 *   1. shorter than the header                    BAD_LENGTH
 *   2. magic                                      BAD_MAGIC
 *   3. layout version                             BAD_VERSION
 *   4. num_taps 0 or above CRANE_MAX_TAPS         TOO_MANY_TAPS
 *   5. length != header + 4 * num_taps + 4        BAD_LENGTH
 *   6. CRC-32                                     BAD_CRC
 *   7. flags != 0                                 BAD_FLAGS
 *   8. sample_period_us != device tick            BAD_PERIOD
 *   9. delays not 0, strictly increasing          BAD_DELAYS
 *  10. last delay + qualify_ticks >= ring ticks   DELAY_TOO_LONG
 *  11. gains do not sum to exactly 32768          BAD_GAIN_SUM
 */
#include <string.h>

#include "fw_internal.h"

int fw_table_validate(const uint8_t *table, uint32_t len, uint32_t tick_us)
{
    if (table == NULL || len < WIRE_TABLE_HEADER_SIZE) {
        return WIRE_ERR_BAD_LENGTH;
    }
    if (fw_ld32(table + WIRE_TABLE_HDR_OFF_MAGIC) != WIRE_TABLE_MAGIC) {
        return WIRE_ERR_BAD_MAGIC;
    }
    if (fw_ld16(table + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION) != WIRE_TABLE_LAYOUT_VERSION) {
        return WIRE_ERR_BAD_VERSION;
    }
    uint32_t n = fw_ld16(table + WIRE_TABLE_HDR_OFF_NUM_TAPS);
    if (n == 0u || n > (uint32_t)CRANE_MAX_TAPS) {
        return WIRE_ERR_TOO_MANY_TAPS;
    }
    if (len != WIRE_TABLE_BYTES(n)) {
        return WIRE_ERR_BAD_LENGTH;
    }
    uint32_t body = len - WIRE_TABLE_CRC_SIZE;
    if (fw_ld32(table + body) != fw_crc32(table, body)) {
        return WIRE_ERR_BAD_CRC;
    }
    if (fw_ld16(table + WIRE_TABLE_HDR_OFF_FLAGS) != 0u) {
        return WIRE_ERR_BAD_FLAGS;
    }
    if (fw_ld32(table + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US) != tick_us) {
        return WIRE_ERR_BAD_PERIOD;
    }
    const uint8_t *taps = table + WIRE_TABLE_HEADER_SIZE;
    uint32_t prev = 0u;
    uint32_t gain_sum = 0u;
    for (uint32_t i = 0; i < n; i++) {
        uint32_t d = fw_ld16(taps + WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_DELAY_TICKS);
        if ((i == 0u && d != 0u) || (i > 0u && d <= prev)) {
            return WIRE_ERR_BAD_DELAYS;
        }
        prev = d;
    }
    uint32_t qualify = fw_ld16(table + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS);
    if (prev + qualify >= (uint32_t)CRANE_RING_TICKS) {
        return WIRE_ERR_DELAY_TOO_LONG;
    }
    for (uint32_t i = 0; i < n; i++) {
        gain_sum += fw_ld16(taps + WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_GAIN_Q15); /* <= 255 * 65535: no wrap */
    }
    if (gain_sum != WIRE_TABLE_GAIN_ONE_Q15) {
        return WIRE_ERR_BAD_GAIN_SUM;
    }
    return WIRE_ERR_OK;
}

uint32_t fw_table_claimed_len(const uint8_t *table, uint32_t avail)
{
    if (table == NULL || avail < WIRE_TABLE_HEADER_SIZE) {
        return 0u;
    }
    uint32_t n = fw_ld16(table + WIRE_TABLE_HDR_OFF_NUM_TAPS);
    if (n == 0u || n > (uint32_t)CRANE_MAX_TAPS) {
        return 0u;
    }
    uint32_t len = WIRE_TABLE_BYTES(n);
    return len <= avail ? len : 0u;
}

void fw_table_parse(fw_taps_t *taps, const uint8_t *table)
{
    memset(taps, 0, sizeof *taps);
    taps->num_taps = fw_ld16(table + WIRE_TABLE_HDR_OFF_NUM_TAPS);
    taps->qualify_ticks = fw_ld16(table + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS);
    taps->deadband_q15 = fw_ld16(table + WIRE_TABLE_HDR_OFF_DEADBAND_Q15);
    taps->link_timeout_ticks = fw_ld16(table + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS);
    taps->sequence = fw_ld32(table + WIRE_TABLE_HDR_OFF_SEQUENCE);
    for (uint32_t i = 0; i < taps->num_taps && i < (uint32_t)CRANE_MAX_TAPS; i++) {
        const uint8_t *t = table + WIRE_TABLE_HEADER_SIZE + WIRE_TABLE_TAP_SIZE * i;
        taps->delay[i] = fw_ld16(t + WIRE_TAP_OFF_DELAY_TICKS);
        taps->gain[i] = fw_ld16(t + WIRE_TAP_OFF_GAIN_Q15);
    }
    taps->max_delay = taps->num_taps ? taps->delay[taps->num_taps - 1u] : 0u;
}

uint16_t fw_table_default(uint8_t *buf, uint32_t tick_us)
{
    uint32_t len = WIRE_TABLE_BYTES(1u);
    uint32_t per = tick_us ? tick_us : WIRE_TICK_DEFAULT_PERIOD_US;
    uint32_t timeout = (FW_DEFAULT_LINK_TIMEOUT_US + per / 2u) / per;
    if (timeout == 0u) {
        timeout = 1u;
    }
    if (timeout > 0xFFFFu) {
        timeout = 0xFFFFu;
    }
    memset(buf, 0, FW_TABLE_MAX_BYTES);
    fw_st32(buf + WIRE_TABLE_HDR_OFF_MAGIC, WIRE_TABLE_MAGIC);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION, WIRE_TABLE_LAYOUT_VERSION);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_NUM_TAPS, 1u);
    fw_st32(buf + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US, tick_us);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS, 0u);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_DEADBAND_Q15, 0u);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS, (uint16_t)timeout);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_FLAGS, 0u);
    fw_st32(buf + WIRE_TABLE_HDR_OFF_SEQUENCE, 0u);
    fw_st16(buf + WIRE_TABLE_HEADER_SIZE + WIRE_TAP_OFF_DELAY_TICKS, 0u);
    fw_st16(buf + WIRE_TABLE_HEADER_SIZE + WIRE_TAP_OFF_GAIN_Q15, (uint16_t)WIRE_TABLE_GAIN_ONE_Q15);
    fw_st32(buf + len - WIRE_TABLE_CRC_SIZE, fw_crc32(buf, len - WIRE_TABLE_CRC_SIZE));
    return (uint16_t)len;
}
