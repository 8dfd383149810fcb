/* fw_table.c - validation and parsing of the taps table (layout: wire.json "table").
 *
 * Validation order (first failing check wins; host/table.py validate_table mirrors it):
 *   1. shorter than the header                    BAD_LENGTH
 *   2. magic                                      BAD_MAGIC
 *   3. layout version                             BAD_VERSION
 *   4. num_taps 0 or above CRANE_MAX_TAPS         TOO_MANY_TAPS
 *   5. length != header + 4 * num_taps + 4        BAD_LENGTH
 *   6. CRC-32                                     BAD_CRC
 *   7. a flag bit not in table.flags              BAD_FLAGS
 *   8. sample_period_us != device tick            BAD_PERIOD
 *   9. delays not 0, strictly increasing          BAD_DELAYS
 *  10. last delay >= ring ticks                   DELAY_TOO_LONG
 *  11. gains do not sum to exactly 32768          BAD_GAIN_SUM
 *  12. link timeout above link.max_timeout_us (ticks x tick_us), or qualify_ticks > 0 and
 *      link_timeout_ticks >= qualify_ticks        BAD_LINK_TIMEOUT
 *      (one frame is held for the timeout: that run must stay shorter than the qualify time)
 *  13. adc_span_lsb 0 with adc_centre_lsb not 0, or adc_span_lsb in 1..span_min_lsb-1, or
 *      centre < span, or centre + span > adc_max_lsb  BAD_ADC_CAL
 *      (the calibration of the XBee I/O-sample joystick, wire.json radio.io_sample)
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
    if ((fw_ld16(table + WIRE_TABLE_HDR_OFF_FLAGS) & ~(uint32_t)WIRE_TABLE_FLAGS_KNOWN) != 0u) {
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
    if (prev >= (uint32_t)CRANE_RING_TICKS) {
        return WIRE_ERR_DELAY_TOO_LONG;
    }
    for (uint32_t i = 0; i < n; i++) {
        gain_sum += fw_ld16(taps + WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_GAIN_Q15); /* <= 255 * 65535: no wrap */
    }
    if (gain_sum != WIRE_TABLE_GAIN_ONE_Q15) {
        return WIRE_ERR_BAD_GAIN_SUM;
    }
    uint32_t qualify = fw_ld16(table + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS);
    uint32_t timeout = fw_ld16(table + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS);
    if ((uint64_t)timeout * tick_us > (uint64_t)WIRE_LINK_MAX_TIMEOUT_US || (qualify > 0u && timeout >= qualify)) {
        return WIRE_ERR_BAD_LINK_TIMEOUT;
    }
    uint32_t centre = fw_ld16(table + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB);
    uint32_t span = fw_ld16(table + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB);
    if (span == 0u ? centre != 0u
                   : (span < WIRE_IO_SPAN_MIN_LSB || centre < span || centre + span > WIRE_IO_ADC_MAX_LSB)) {
        return WIRE_ERR_BAD_ADC_CAL;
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
    taps->flags = fw_ld16(table + WIRE_TABLE_HDR_OFF_FLAGS);
    taps->sequence = fw_ld32(table + WIRE_TABLE_HDR_OFF_SEQUENCE);
    taps->adc_centre_lsb = fw_ld16(table + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB);
    taps->adc_span_lsb = fw_ld16(table + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB);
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
    if ((uint64_t)timeout * per > (uint64_t)WIRE_LINK_MAX_TIMEOUT_US) {
        timeout = WIRE_LINK_MAX_TIMEOUT_US / per; /* within the validator's bound on any tick */
    }
    /* Zero from the memset: qualify_ticks, deadband_q15, sequence, adc_centre_lsb and
     * adc_span_lsb (span 0: I/O-sample frames do not drive), the reserved bytes, the tap's delay. */
    memset(buf, 0, FW_TABLE_MAX_BYTES);
    fw_st32(buf + WIRE_TABLE_HDR_OFF_MAGIC, WIRE_TABLE_MAGIC);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION, WIRE_TABLE_LAYOUT_VERSION);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_NUM_TAPS, 1u);
    fw_st32(buf + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US, tick_us);
    fw_st16(buf + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS, (uint16_t)timeout);
    /* NO_DRIVE: a board with no valid table for its crane does not move it. The one tap of
     * 1.0 would pass the raw input (an unshaped 30,000-count step on a link loss); with
     * NO_DRIVE the gate accepts nothing and the output stays 0 until a designed table is
     * committed. */
    fw_st16(buf + WIRE_TABLE_HDR_OFF_FLAGS, (uint16_t)WIRE_TABLE_FLAG_NO_DRIVE);
    fw_st16(buf + WIRE_TABLE_HEADER_SIZE + WIRE_TAP_OFF_GAIN_Q15, (uint16_t)WIRE_TABLE_GAIN_ONE_Q15);
    fw_st32(buf + len - WIRE_TABLE_CRC_SIZE, fw_crc32(buf, len - WIRE_TABLE_CRC_SIZE));
    return (uint16_t)len;
}
