/* fw_table.c - validation and parsing of the taps table (wire.json "table") and of the table
 * set (wire.json "table_set"); both are one image, told apart by the magic.
 *
 * Validation order of a taps table (first failing check wins; host/table.py validate_table
 * mirrors it):
 *   1. shorter than the header                    BAD_LENGTH
 *   2. magic ('TAPS'; 'TSET' goes to the set checks below)  BAD_MAGIC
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
 *
 * Validation order of a table set (the same checks where the fields are the same):
 *   1, 2 as above; 3. layout version != table_set.layout_version   BAD_VERSION
 *   4. shorter than the set header                BAD_LENGTH
 *   5. num_tables 0 or above CRANE_MAX_TABLES     TOO_MANY_TABLES
 *   6. walking the tables in order: a table head past the end      BAD_LENGTH,
 *      its num_taps 0 or above CRANE_MAX_TAPS, or all taps so far above CRANE_SET_MAX_TAPS
 *                                                 TOO_MANY_TAPS;
 *      then length != the walked length + 4       BAD_LENGTH
 *   7. CRC-32 BAD_CRC; 8. flags BAD_FLAGS; 9. period BAD_PERIOD
 *  10. table by table: delays BAD_DELAYS, last delay DELAY_TOO_LONG, gain sum BAD_GAIN_SUM
 *  11. link timeout BAD_LINK_TIMEOUT; 12. joystick ADC calibration BAD_ADC_CAL (as 12, 13 above)
 *  13. rope_source not in table_set.rope_sources, NONE with more than one table, or reserved
 *      not 0                                      BAD_ROPE_SOURCE;
 *      unshaped_axes with a bit at or above CRANE_AXES  BAD_AXES
 *  14. robust_index >= num_tables                 BAD_ROBUST_INDEX
 *  15. breakpoints not strictly increasing from above 0, or 2 x hysteresis_mm not below every
 *      gap between neighbouring breakpoints (0, the lower end of table 0, counts as one)  BAD_BREAKPOINTS
 *  16. the rope source's calibration              BAD_ROPE_CAL:
 *      NONE: hysteresis and every calibration field 0;
 *      ADC: adc_20ma <= rope.adc_max_lsb, adc_20ma - adc_4ma >= rope.adc_span_min_lsb, the NAMUR
 *           thresholds (fw_rope_thresholds) within 1 .. adc_max_lsb - 1 (so a dead loop reading 0
 *           and a saturated ADC are faults), rope_4ma_mm != rope_20ma_mm, stale ticks 0;
 *      COMMAND, RADIO: rope_stale_ticks 1 .. rope.max_stale_us in ticks (rounded down), ADC fields 0.
 *  17. the ACTUATOR flag's section (docs/firmware.md "Actuator compensation"): walked in 6 (its head
 *      past the end BAD_LENGTH, num_axes 0 or above CRANE_AXES BAD_ACTUATOR, the blocks counted in
 *      the length); here block by block: a dead band above deadband_max_q15, a scale outside
 *      scale_min_q15 .. scale_max_q15, engage 0 or above engage_max_q15, release not below engage,
 *      or a nonzero rate with rate x (max_full_travel_us / tick) < 32767   BAD_ACTUATOR.
 *      A 'TAPS' table with the ACTUATOR flag is BAD_FLAGS (check 7: WIRE_TABLE_FLAGS_KNOWN).
 */
#include <string.h>

#include "fw_internal.h"

/*@ // The little-endian u16 of a tap's delay and gain (wire.json table.tap), as fw_ld16 reads it.
    logic integer tap_delay(uint8_t *taps, integer i) =
        taps[WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_DELAY_TICKS] +
        256 * taps[WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_DELAY_TICKS + 1];
    logic integer tap_gain(uint8_t *taps, integer i) =
        taps[WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_GAIN_Q15] +
        256 * taps[WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_GAIN_Q15 + 1];
    // The sum of the gains of taps 0 .. k - 1.
    logic integer gain_sum(uint8_t *taps, integer k) =
        k <= 0 ? 0 : gain_sum(taps, k - 1) + tap_gain(taps, k - 1);
*/

/*@ requires 1 <= n <= CRANE_SET_MAX_TAPS;
    requires \valid_read(taps + (0 .. WIRE_TABLE_TAP_SIZE * n - 1));
    assigns \nothing;
    // What the tick relies on for each table: delays from 0, strictly increasing, the last one
    // inside the ring; the gains summing to exactly one (32768).
    ensures accepted_bounds: \result == WIRE_ERR_OK ==>
        tap_delay(taps, 0) == 0 &&
        (\forall integer i; 0 < i < n ==> tap_delay(taps, i - 1) < tap_delay(taps, i)) &&
        tap_delay(taps, n - 1) < CRANE_RING_TICKS &&
        gain_sum(taps, n) == WIRE_TABLE_GAIN_ONE_Q15;
*/
static int check_taps(const uint8_t *taps, uint32_t n)
{
    uint32_t prev = 0u;
    uint32_t gain_sum = 0u;
    /*@ loop invariant 0 <= i <= n;
        loop invariant i > 0 ==> prev == tap_delay(taps, i - 1) && tap_delay(taps, 0) == 0;
        loop invariant \forall integer k; 0 < k < i ==> tap_delay(taps, k - 1) < tap_delay(taps, k);
        loop assigns i, prev;
        loop variant n - i; */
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
    /*@ loop invariant 0 <= i <= n;
        loop invariant gain_sum == gain_sum(taps, i) && gain_sum <= 65535 * i;
        loop assigns i, gain_sum;
        loop variant n - i; */
    for (uint32_t i = 0; i < n; i++) {
        gain_sum += fw_ld16(taps + WIRE_TABLE_TAP_SIZE * i + WIRE_TAP_OFF_GAIN_Q15); /* <= 255 * 65535: no wrap */
    }
    if (gain_sum != WIRE_TABLE_GAIN_ONE_Q15) {
        return WIRE_ERR_BAD_GAIN_SUM;
    }
    return WIRE_ERR_OK;
}

/* The header checks common to a table and a set (same offsets): 7, 8 before the taps (known: the
 * flags a 'TAPS' table or a 'TSET' set may carry) ... */
/*@ requires \valid_read(img + (0 .. WIRE_TABLE_HEADER_SIZE - 1));
    assigns \nothing; */
static int check_flags_period(const uint8_t *img, uint32_t tick_us, uint32_t known)
{
    if ((fw_ld16(img + WIRE_TABLE_HDR_OFF_FLAGS) & ~known) != 0u) {
        return WIRE_ERR_BAD_FLAGS;
    }
    if (fw_ld32(img + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US) != tick_us) {
        return WIRE_ERR_BAD_PERIOD;
    }
    return WIRE_ERR_OK;
}

/* ... and 12, 13 after them. */
/*@ // The u16 header field at offset off of an image, as fw_ld16 reads it.
    logic integer hdr16(uint8_t *img, integer off) = img[off] + 256 * img[off + 1];
*/
/*@ requires \valid_read(img + (0 .. WIRE_TABLE_HEADER_SIZE - 1));
    assigns \nothing;
    // What the tick and the radio ISR rely on when it accepts a header: the link timeout within
    // WIRE_LINK_MAX_TIMEOUT_US and below a nonzero qualify time; no ADC calibration (span and
    // centre 0) or one that adc_to_q15 may divide by and stays inside the 10-bit ADC range.
    // (timeout ticks <= floor(WIRE_LINK_MAX_TIMEOUT_US / tick_us): timeout ticks x tick_us <= the limit)
    ensures timeout_in_range: \result == WIRE_ERR_OK ==>
        (tick_us == 0 || hdr16(img, WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS) <= WIRE_LINK_MAX_TIMEOUT_US / tick_us) &&
        (hdr16(img, WIRE_TABLE_HDR_OFF_QUALIFY_TICKS) == 0 ||
         hdr16(img, WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS) < hdr16(img, WIRE_TABLE_HDR_OFF_QUALIFY_TICKS));
    ensures adc_cal: \result == WIRE_ERR_OK ==>
        (hdr16(img, WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB) == 0 ==> hdr16(img, WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB) == 0) &&
        (hdr16(img, WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB) != 0 ==>
            WIRE_IO_SPAN_MIN_LSB <= hdr16(img, WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB) <=
                hdr16(img, WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB) &&
            hdr16(img, WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB) + hdr16(img, WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB) <=
                WIRE_IO_ADC_MAX_LSB);
    ensures codes: \result == WIRE_ERR_OK || \result == WIRE_ERR_BAD_LINK_TIMEOUT || \result == WIRE_ERR_BAD_ADC_CAL;
*/
static int check_timeout_adc(const uint8_t *img, uint32_t tick_us)
{
    uint32_t qualify = fw_ld16(img + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS);
    uint32_t timeout = fw_ld16(img + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS);
    /* timeout x tick_us > WIRE_LINK_MAX_TIMEOUT_US, as a quotient (for whole numbers s k > M <=>
     * s > floor(M / k), k > 0; at k = 0 the product is 0: no bound): linear arithmetic for WP's
     * provers, which took 7 s on the 64-bit product's bound idle and timed out on it under load. */
    const uint32_t max_timeout = tick_us != 0u ? WIRE_LINK_MAX_TIMEOUT_US / tick_us : UINT32_MAX;
    if (timeout > max_timeout || (qualify > 0u && timeout >= qualify)) {
        return WIRE_ERR_BAD_LINK_TIMEOUT;
    }
    uint32_t centre = fw_ld16(img + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB);
    uint32_t span = fw_ld16(img + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB);
    if (span == 0u ? centre != 0u
                   : (span < WIRE_IO_SPAN_MIN_LSB || centre < span || centre + span > WIRE_IO_ADC_MAX_LSB)) {
        return WIRE_ERR_BAD_ADC_CAL;
    }
    return WIRE_ERR_OK;
}

/*@ // The fault thresholds of an ADC rope calibration (counts), as fw_rope_thresholds computes them.
    logic integer rope_below(integer c4, integer c20) =
        (c20 - c4) * (1000 * WIRE_ROPE_LOOP_MIN_MA - WIRE_ROPE_FAULT_BELOW_UA) /
        (1000 * WIRE_ROPE_LOOP_MAX_MA - 1000 * WIRE_ROPE_LOOP_MIN_MA);
    logic integer rope_lo(integer c4, integer c20) =
        c4 > rope_below(c4, c20) ? c4 - rope_below(c4, c20) : 0;
    logic integer rope_hi(integer c4, integer c20) =
        c4 + (c20 - c4) * (WIRE_ROPE_FAULT_ABOVE_UA - 1000 * WIRE_ROPE_LOOP_MIN_MA) /
        (1000 * WIRE_ROPE_LOOP_MAX_MA - 1000 * WIRE_ROPE_LOOP_MIN_MA);
*/
/*@ requires \valid(lo) && \valid(hi) && \separated(lo, hi);
    requires c4 <= c20 <= WIRE_ROPE_ADC_MAX_LSB;
    assigns *lo, *hi;
    ensures *lo == rope_lo(c4, c20) && *hi == rope_hi(c4, c20);
*/
void fw_rope_thresholds(uint32_t c4, uint32_t c20, uint32_t *lo, uint32_t *hi)
{
    /* count(I) = c4 + (c20 - c4) (I - 4 mA) / 16 mA, exact rational; a count is a fault when
     * count < count(fault_below) <=> count < c4 - floor(d (4 mA - below) / 16 mA) = lo (c4 is an
     * integer, so the ceiling of c4 - x is c4 - floor(x)), or count > count(fault_above) <=>
     * count > c4 + floor(d (above - 4 mA) / 16 mA) = hi. d <= 4095: products < 2^27. lo may be
     * "negative": it is returned as 0 then (the validator refuses lo < 1). */
    const uint32_t d = c20 - c4;
    const uint32_t min_ua = 1000u * WIRE_ROPE_LOOP_MIN_MA;
    const uint32_t span_ua = 1000u * WIRE_ROPE_LOOP_MAX_MA - min_ua;
    const uint32_t below = d * (min_ua - WIRE_ROPE_FAULT_BELOW_UA) / span_ua;
    const uint32_t above = d * (WIRE_ROPE_FAULT_ABOVE_UA - min_ua) / span_ua;
    *lo = c4 > below ? c4 - below : 0u;
    *hi = c4 + above;
}

/* Checks 13-16 of a set of n tables whose breakpoints start at bp. */
/*@ // The lower rope length (mm) of breakpoint i, as fw_ld16 reads it.
    logic integer bp16(uint8_t *bp, integer i) =
        bp[WIRE_SET_BREAKPOINT_SIZE * i + WIRE_SET_BP_OFF_LOWER_MM] +
        256 * bp[WIRE_SET_BREAKPOINT_SIZE * i + WIRE_SET_BP_OFF_LOWER_MM + 1];
    // Breakpoint i lies more than twice the hysteresis h above the one before it (or above 0).
    predicate bp_step(uint8_t *bp, integer i, integer h) =
        bp16(bp, i) > (i == 0 ? 0 : bp16(bp, i - 1)) + 2 * h;
*/
/*@ requires 1 <= n <= WIRE_BUILD_DEFAULT_MAX_TABLES;
    requires \valid_read(img + (0 .. WIRE_SET_HEADER_SIZE - 1));
    requires \valid_read(bp + (0 .. WIRE_SET_BREAKPOINT_SIZE * (n - 1) - 1));
    assigns \nothing;
    // What the table choice and the rope source rely on when the set is accepted: a known source
    // (none only for one table), the unshaped axes and the robust table within range, ...
    ensures source: \result == WIRE_ERR_OK ==>
        img[WIRE_SET_HDR_OFF_ROPE_SOURCE] <= WIRE_ROPE_SRC_RADIO &&
        (img[WIRE_SET_HDR_OFF_ROPE_SOURCE] == WIRE_ROPE_SRC_NONE ==> n == 1) &&
        img[WIRE_SET_HDR_OFF_RESERVED] == 0;
    ensures axes: \result == WIRE_ERR_OK ==> img[WIRE_SET_HDR_OFF_UNSHAPED_AXES] < (1 << CRANE_AXES);
    ensures robust: \result == WIRE_ERR_OK ==> img[WIRE_SET_HDR_OFF_ROBUST_INDEX] < n;
    // ... breakpoints rising by more than twice the hysteresis (the bands of the table choice are
    // disjoint and ordered) ...
    ensures breakpoints: \result == WIRE_ERR_OK ==>
        \forall integer i; 0 <= i < n - 1 ==> bp_step(bp, i, hdr16(img, WIRE_SET_HDR_OFF_HYSTERESIS_MM));
    // ... an ADC calibration whose fault thresholds are inside the ADC's range, a stale time for
    // a commanded or radio rope length of at least one tick and at most WIRE_ROPE_MAX_STALE_US.
    ensures adc: \result == WIRE_ERR_OK && img[WIRE_SET_HDR_OFF_ROPE_SOURCE] == WIRE_ROPE_SRC_ADC ==>
        hdr16(img, WIRE_SET_HDR_OFF_ROPE_ADC_20MA_LSB) <= WIRE_ROPE_ADC_MAX_LSB &&
        hdr16(img, WIRE_SET_HDR_OFF_ROPE_ADC_20MA_LSB) >=
            hdr16(img, WIRE_SET_HDR_OFF_ROPE_ADC_4MA_LSB) + WIRE_ROPE_ADC_SPAN_MIN_LSB &&
        hdr16(img, WIRE_SET_HDR_OFF_ROPE_4MA_MM) != hdr16(img, WIRE_SET_HDR_OFF_ROPE_20MA_MM) &&
        rope_lo(hdr16(img, WIRE_SET_HDR_OFF_ROPE_ADC_4MA_LSB), hdr16(img, WIRE_SET_HDR_OFF_ROPE_ADC_20MA_LSB)) >= 1 &&
        rope_hi(hdr16(img, WIRE_SET_HDR_OFF_ROPE_ADC_4MA_LSB), hdr16(img, WIRE_SET_HDR_OFF_ROPE_ADC_20MA_LSB)) <=
            WIRE_ROPE_ADC_MAX_LSB - 1;
    // (stale ticks <= floor(WIRE_ROPE_MAX_STALE_US / tick_us): stale ticks x tick_us <= the limit)
    ensures stale: \result == WIRE_ERR_OK && img[WIRE_SET_HDR_OFF_ROPE_SOURCE] >= WIRE_ROPE_SRC_COMMAND ==>
        1 <= hdr16(img, WIRE_SET_HDR_OFF_ROPE_STALE_TICKS) &&
        (tick_us == 0 || hdr16(img, WIRE_SET_HDR_OFF_ROPE_STALE_TICKS) <= WIRE_ROPE_MAX_STALE_US / tick_us);
    ensures codes: \result == WIRE_ERR_OK || \result == WIRE_ERR_BAD_ROPE_SOURCE || \result == WIRE_ERR_BAD_AXES ||
        \result == WIRE_ERR_BAD_ROBUST_INDEX || \result == WIRE_ERR_BAD_BREAKPOINTS || \result == WIRE_ERR_BAD_ROPE_CAL;
*/
static int check_rope(const uint8_t *img, uint32_t n, const uint8_t *bp, uint32_t tick_us)
{
    const uint32_t src = img[WIRE_SET_HDR_OFF_ROPE_SOURCE];
    if ((src != WIRE_ROPE_SRC_NONE && src != WIRE_ROPE_SRC_ADC && src != WIRE_ROPE_SRC_COMMAND &&
         src != WIRE_ROPE_SRC_RADIO) ||
        (src == WIRE_ROPE_SRC_NONE && n > 1u) || img[WIRE_SET_HDR_OFF_RESERVED] != 0u) {
        return WIRE_ERR_BAD_ROPE_SOURCE;
    }
    if (img[WIRE_SET_HDR_OFF_UNSHAPED_AXES] >= (1u << CRANE_AXES)) {
        return WIRE_ERR_BAD_AXES;
    }
    if (img[WIRE_SET_HDR_OFF_ROBUST_INDEX] >= n) {
        return WIRE_ERR_BAD_ROBUST_INDEX;
    }
    const uint32_t h = fw_ld16(img + WIRE_SET_HDR_OFF_HYSTERESIS_MM);
    /*@ assert h_field: h == hdr16(img, WIRE_SET_HDR_OFF_HYSTERESIS_MM); */
    uint32_t prev = 0u;
    /*@ loop invariant 0 <= i <= n - 1;
        loop invariant prev == (i == 0 ? 0 : bp16(bp, i - 1));
        loop invariant steps: \forall integer j; 0 <= j < i ==> bp_step(bp, j, h);
        loop assigns i, prev;
        loop variant n - 1 - i; */
    for (uint32_t i = 0; i + 1u < n; i++) {
        uint32_t b = fw_ld16(bp + WIRE_SET_BREAKPOINT_SIZE * i + WIRE_SET_BP_OFF_LOWER_MM);
        if (b <= prev || 2u * h >= b - prev) {
            return WIRE_ERR_BAD_BREAKPOINTS;
        }
        prev = b;
    }
    /*@ assert all_steps: \forall integer j; 0 <= j < n - 1 ==> bp_step(bp, j, h); */
    const uint32_t c4 = fw_ld16(img + WIRE_SET_HDR_OFF_ROPE_ADC_4MA_LSB);
    const uint32_t c20 = fw_ld16(img + WIRE_SET_HDR_OFF_ROPE_ADC_20MA_LSB);
    const uint32_t l4 = fw_ld16(img + WIRE_SET_HDR_OFF_ROPE_4MA_MM);
    const uint32_t l20 = fw_ld16(img + WIRE_SET_HDR_OFF_ROPE_20MA_MM);
    const uint32_t stale = fw_ld16(img + WIRE_SET_HDR_OFF_ROPE_STALE_TICKS);
    /*@ assert stale_field: stale == hdr16(img, WIRE_SET_HDR_OFF_ROPE_STALE_TICKS); */
    const uint32_t adc_any = c4 | c20 | l4 | l20;
    int ok;
    if (src == WIRE_ROPE_SRC_NONE) {
        ok = h == 0u && adc_any == 0u && stale == 0u;
    } else if (src == WIRE_ROPE_SRC_ADC) {
        ok = stale == 0u && c20 <= WIRE_ROPE_ADC_MAX_LSB && c20 >= c4 + WIRE_ROPE_ADC_SPAN_MIN_LSB && l4 != l20;
        if (ok) {
            uint32_t lo, hi;
            fw_rope_thresholds(c4, c20, &lo, &hi);
            ok = lo >= 1u && hi <= WIRE_ROPE_ADC_MAX_LSB - 1u;
        }
    } else {
        /* stale x tick_us <= WIRE_ROPE_MAX_STALE_US, as a quotient: for whole numbers s k <= M <=>
         * s <= floor(M / k) (k > 0), and at k = 0 the product is 0. The same answer as the 64-bit
         * product, in a form WP's provers check by linear arithmetic (they time out on the
         * product's bound on a loaded machine). */
        const uint32_t max_stale = tick_us != 0u ? WIRE_ROPE_MAX_STALE_US / tick_us : UINT32_MAX;
        ok = adc_any == 0u && stale >= 1u && stale <= max_stale;
        /*@ assert stale_ok: ok != 0 ==> 1 <= stale && (tick_us == 0 || stale <= WIRE_ROPE_MAX_STALE_US / tick_us); */
    }
    return ok ? WIRE_ERR_OK : WIRE_ERR_BAD_ROPE_CAL;
}

/*@ // The u16 field at offset off of actuator block i of the section at sec.
    logic integer act16(uint8_t *sec, integer i, integer off) =
        hdr16(sec, WIRE_ACT_HEAD_SIZE + WIRE_ACT_SIZE * i + off);
    // Whole ticks of tick_us in WIRE_ACT_MAX_FULL_TRAVEL_US (none at a tick of 0).
    logic integer act_travel(integer tick_us) = tick_us != 0 ? WIRE_ACT_MAX_FULL_TRAVEL_US / tick_us : 0;
    // Block i within the bounds the output stage (tick_actuator) relies on: dead bands and
    // scales inside their ranges, an engage threshold above 0 and above the release one, and a
    // rate limit of 0 (none) or one that reaches full scale within WIRE_ACT_MAX_FULL_TRAVEL_US:
    // rate x travel >= 32767, written rate > floor(32766 / travel) (the same for whole numbers).
    predicate act_ok(uint8_t *sec, integer i, integer tick_us) =
        act16(sec, i, WIRE_ACT_OFF_DEADBAND_POS_Q15) <= WIRE_ACT_DEADBAND_MAX_Q15 &&
        act16(sec, i, WIRE_ACT_OFF_DEADBAND_NEG_Q15) <= WIRE_ACT_DEADBAND_MAX_Q15 &&
        WIRE_ACT_SCALE_MIN_Q15 <= act16(sec, i, WIRE_ACT_OFF_SCALE_POS_Q15) <= WIRE_ACT_SCALE_MAX_Q15 &&
        WIRE_ACT_SCALE_MIN_Q15 <= act16(sec, i, WIRE_ACT_OFF_SCALE_NEG_Q15) <= WIRE_ACT_SCALE_MAX_Q15 &&
        0 < act16(sec, i, WIRE_ACT_OFF_ENGAGE_Q15) <= WIRE_ACT_ENGAGE_MAX_Q15 &&
        act16(sec, i, WIRE_ACT_OFF_RELEASE_Q15) < act16(sec, i, WIRE_ACT_OFF_ENGAGE_Q15) &&
        (act16(sec, i, WIRE_ACT_OFF_RATE_Q15_PER_TICK) == 0 ||
         (act_travel(tick_us) > 0 && act16(sec, i, WIRE_ACT_OFF_RATE_Q15_PER_TICK) > 32766 / act_travel(tick_us)));
*/
/*@ requires axes <= CRANE_AXES;
    requires \valid_read(sec + (0 .. WIRE_ACT_HEAD_SIZE + WIRE_ACT_SIZE * axes - 1));
    assigns \nothing;
    ensures accepted_blocks: \result == WIRE_ERR_OK ==>
        \forall integer i; 0 <= i < axes ==> act_ok(sec, i, tick_us);
    ensures codes: \result == WIRE_ERR_OK || \result == WIRE_ERR_BAD_ACTUATOR;
*/
/* Check 17: the blocks of an actuator section at sec (its head, then blocks 0 .. axes - 1; axes
 * is the head's num_axes, which the walk has read and bounded). */
static int check_actuator(const uint8_t *sec, uint32_t axes, uint32_t tick_us)
{
    /*@ loop invariant 0 <= i <= axes;
        loop invariant \forall integer j; 0 <= j < i ==> act_ok(sec, j, tick_us);
        loop assigns i;
        loop variant axes - i; */
    for (uint32_t i = 0; i < axes; i++) {
        const uint8_t *b = sec + WIRE_ACT_HEAD_SIZE + WIRE_ACT_SIZE * i;
        const uint32_t dp = fw_ld16(b + WIRE_ACT_OFF_DEADBAND_POS_Q15);
        const uint32_t dn = fw_ld16(b + WIRE_ACT_OFF_DEADBAND_NEG_Q15);
        const uint32_t sp = fw_ld16(b + WIRE_ACT_OFF_SCALE_POS_Q15);
        const uint32_t sn = fw_ld16(b + WIRE_ACT_OFF_SCALE_NEG_Q15);
        const uint32_t on = fw_ld16(b + WIRE_ACT_OFF_ENGAGE_Q15);
        const uint32_t off = fw_ld16(b + WIRE_ACT_OFF_RELEASE_Q15);
        const uint32_t rate = fw_ld16(b + WIRE_ACT_OFF_RATE_Q15_PER_TICK);
        /* rate 0 is no limit; else full scale within max_full_travel_us: ticks in it x rate >= 32767,
         * compared as rate > floor(32766 / ticks) (for whole numbers the same; linear for WP's
         * provers, which time out on the product's bound). A tick of 0 us (fw_table_validate is
         * public: any tick may be asked) gives no ticks: every nonzero rate refused, no division by 0. */
        const uint32_t travel_ticks = tick_us != 0u ? WIRE_ACT_MAX_FULL_TRAVEL_US / tick_us : 0u;
        if (dp > WIRE_ACT_DEADBAND_MAX_Q15 || dn > WIRE_ACT_DEADBAND_MAX_Q15 || sp < WIRE_ACT_SCALE_MIN_Q15 ||
            sp > WIRE_ACT_SCALE_MAX_Q15 || sn < WIRE_ACT_SCALE_MIN_Q15 || sn > WIRE_ACT_SCALE_MAX_Q15 || on == 0u ||
            on > WIRE_ACT_ENGAGE_MAX_Q15 || off >= on ||
            (rate != 0u && (travel_ticks == 0u || rate <= 32766u / travel_ticks))) {
            return WIRE_ERR_BAD_ACTUATOR;
        }
        /*@ assert dp_field: dp == act16(sec, i, WIRE_ACT_OFF_DEADBAND_POS_Q15); */
        /*@ assert dn_field: dn == act16(sec, i, WIRE_ACT_OFF_DEADBAND_NEG_Q15); */
        /*@ assert sp_field: sp == act16(sec, i, WIRE_ACT_OFF_SCALE_POS_Q15); */
        /*@ assert sn_field: sn == act16(sec, i, WIRE_ACT_OFF_SCALE_NEG_Q15); */
        /*@ assert on_field: on == act16(sec, i, WIRE_ACT_OFF_ENGAGE_Q15); */
        /*@ assert off_field: off == act16(sec, i, WIRE_ACT_OFF_RELEASE_Q15); */
        /*@ assert rate_field: rate == act16(sec, i, WIRE_ACT_OFF_RATE_Q15_PER_TICK); */
        /*@ assert travel_field: travel_ticks == act_travel(tick_us); */
        /*@ assert block_ok: act_ok(sec, i, tick_us); */
    }
    return WIRE_ERR_OK;
}

/* The walk of check 6 over a set image of avail bytes (its header readable): WIRE_ERR_OK and
 * *claimed the length the set claims, or the error (a table head, a table's taps or the actuator
 * section past avail: BAD_LENGTH; a table or tap count out of range; num_axes out of range),
 * *claimed then untouched. With checks (validate_set, once the claimed length and the CRC have
 * passed) it also runs checks 13-17 in their order as it reaches their parts: each table's taps,
 * the link timeout and ADC, the rope fields, the actuator blocks; it returns the first failure.
 * Each table's and the section's extent is tested against avail before its parts are read: a
 * test on one variable at a time once k (or axes) is singled out by a split, so that Eva bounds
 * every read of the checks (docs/proofs.md "Eva"; the split on k only where
 * CRANE_EVA_SPLIT_WALK is defined: it costs the whole-core analysis minutes). For a walk the
 * claimed length check would pass, it never fails. */
/*@ requires WIRE_SET_HEADER_SIZE <= avail;
    requires \valid_read(img + (0 .. avail - 1));
    requires \valid(claimed);
    assigns *claimed;
    // (what validate_set's reads of the CRC rely on)
    ensures claimed: \result == WIRE_ERR_OK ==>
        WIRE_SET_HEADER_SIZE + WIRE_TABLE_CRC_SIZE <= *claimed <= avail + WIRE_TABLE_CRC_SIZE;
*/
static int set_walk(const uint8_t *img, uint32_t avail, uint32_t tick_us, int checks, uint32_t *claimed)
{
    const uint32_t n = fw_ld16(img + WIRE_SET_HDR_OFF_NUM_TABLES);
    if (n == 0u || n > (uint32_t)CRANE_MAX_TABLES) {
        return WIRE_ERR_TOO_MANY_TABLES;
    }
    uint32_t pos = WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * (n - 1u);
    uint32_t total = 0u;
    int err;
    // (loop unroll 0, for Eva: its automatic unrolling of the n tables took twice the time, no gain)
    /*@ loop unroll 0;
        loop invariant 0 <= i <= n && total <= CRANE_SET_MAX_TAPS;
        loop invariant pos_at: pos == WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * (n - 1) +
            WIRE_SET_TABLE_HEAD_SIZE * i + WIRE_TABLE_TAP_SIZE * total;
        loop invariant inside: i > 0 ==> pos <= avail;
        loop assigns i, pos, total, err;
        loop variant n - i; */
    for (uint32_t i = 0; i < n; i++) {
        if (pos + WIRE_SET_TABLE_HEAD_SIZE > avail) {
            return WIRE_ERR_BAD_LENGTH;
        }
        const uint32_t k = fw_ld16(img + pos + WIRE_SET_TAB_OFF_NUM_TAPS);
        total += k;
        if (k == 0u || k > (uint32_t)CRANE_MAX_TAPS || total > (uint32_t)CRANE_SET_MAX_TAPS) {
            return WIRE_ERR_TOO_MANY_TAPS;
        }
#ifdef CRANE_EVA_SPLIT_WALK /* (tools/prove.py, eva_validate.c only: docs/proofs.md "Eva") */
        //@ split k;
#endif
        pos += WIRE_SET_TABLE_HEAD_SIZE; /* <= avail: no wrap */
        if (pos + WIRE_TABLE_TAP_SIZE * k > avail) {
            return WIRE_ERR_BAD_LENGTH; /* (else claimed > avail: the same answer, later) */
        }
        if (checks && (err = check_taps(img + pos, k)) != WIRE_ERR_OK) {
            return err;
        }
#ifdef CRANE_EVA_SPLIT_WALK
        //@ merge k;
        //@ slevel merge;
#endif
        pos += WIRE_TABLE_TAP_SIZE * k; /* <= avail (tested above): no wrap */
    }
    if (checks) {
        if ((err = check_timeout_adc(img, tick_us)) != WIRE_ERR_OK) {
            return err;
        }
        if ((err = check_rope(img, n, img + WIRE_SET_HEADER_SIZE, tick_us)) != WIRE_ERR_OK) {
            return err;
        }
    }
    if ((fw_ld16(img + WIRE_TABLE_HDR_OFF_FLAGS) & WIRE_TABLE_FLAG_ACTUATOR) != 0u) {
        if (pos + WIRE_ACT_HEAD_SIZE > avail) {
            return WIRE_ERR_BAD_LENGTH;
        }
        const uint32_t axes = fw_ld16(img + pos + WIRE_ACT_HEAD_OFF_NUM_AXES);
        if (axes == 0u || axes > (uint32_t)CRANE_AXES) {
            return WIRE_ERR_BAD_ACTUATOR;
        }
        //@ split axes;
        if (pos + WIRE_ACT_HEAD_SIZE + WIRE_ACT_SIZE * axes > avail) {
            return WIRE_ERR_BAD_LENGTH; /* (else claimed > avail) */
        }
        if (checks && (err = check_actuator(img + pos, axes, tick_us)) != WIRE_ERR_OK) {
            return err;
        }
        pos += WIRE_ACT_HEAD_SIZE + WIRE_ACT_SIZE * axes; /* the last of the walk: its states split by axes end here */
    }
    *claimed = pos + WIRE_TABLE_CRC_SIZE;
    return WIRE_ERR_OK;
}

/*@ requires WIRE_TABLE_HEADER_SIZE <= len;
    requires \valid_read(img + (0 .. len - 1));
    assigns \nothing; */
static int validate_set(const uint8_t *img, uint32_t len, uint32_t tick_us)
{
    if (fw_ld16(img + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION) != WIRE_SET_LAYOUT_VERSION) {
        return WIRE_ERR_BAD_VERSION;
    }
    if (len < WIRE_SET_HEADER_SIZE) {
        return WIRE_ERR_BAD_LENGTH;
    }
    uint32_t want = 0u; /* written by set_walk when it returns OK */
    int err = set_walk(img, len, tick_us, 0, &want);
    if (err != WIRE_ERR_OK) {
        return err;
    }
    if (len != want) {
        return WIRE_ERR_BAD_LENGTH;
    }
    uint32_t body = len - WIRE_TABLE_CRC_SIZE;
    if (fw_ld32(img + body) != fw_crc32(img, body)) {
        return WIRE_ERR_BAD_CRC;
    }
    if ((err = check_flags_period(img, tick_us, WIRE_SET_FLAGS_KNOWN)) != WIRE_ERR_OK) {
        return err;
    }
    return set_walk(img, len, tick_us, 1, &want); /* checks 13-17, along the walk that passed */
}

int fw_table_validate(const uint8_t *table, uint32_t len, uint32_t tick_us)
{
    if (table == NULL || len < WIRE_TABLE_HEADER_SIZE) {
        return WIRE_ERR_BAD_LENGTH;
    }
    const uint32_t magic = fw_ld32(table + WIRE_TABLE_HDR_OFF_MAGIC);
    if (magic == WIRE_SET_MAGIC) {
        return validate_set(table, len, tick_us);
    }
    if (magic != WIRE_TABLE_MAGIC) {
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
    int err = check_flags_period(table, tick_us, WIRE_TABLE_FLAGS_KNOWN);
    if (err == WIRE_ERR_OK) {
        err = check_taps(table + WIRE_TABLE_HEADER_SIZE, n);
    }
    if (err == WIRE_ERR_OK) {
        err = check_timeout_adc(table, tick_us);
    }
    return err;
}

uint32_t fw_table_claimed_len(const uint8_t *table, uint32_t avail)
{
    if (table == NULL || avail < WIRE_TABLE_HEADER_SIZE) {
        return 0u;
    }
    uint32_t len = 0u; /* written by set_walk when it returns OK (Eva cannot tie the two) */
    if (fw_ld32(table + WIRE_TABLE_HDR_OFF_MAGIC) == WIRE_SET_MAGIC) {
        if (avail < WIRE_SET_HEADER_SIZE || set_walk(table, avail, 0u, 0, &len) != WIRE_ERR_OK) {
            return 0u;
        }
    } else {
        uint32_t n = fw_ld16(table + WIRE_TABLE_HDR_OFF_NUM_TAPS);
        if (n == 0u || n > (uint32_t)CRANE_MAX_TAPS) {
            return 0u;
        }
        len = WIRE_TABLE_BYTES(n);
    }
    return len <= avail ? len : 0u;
}

/* Parse taps of one table (k taps from byte at of the image) into the set's pool at first: as many
 * as the pool holds from first (all k of a validated set: CRANE_SET_MAX_TAPS <= FW_POOL_TAPS) and
 * as the image buffer holds (all of a validated image), so that for any bytes the parse reads
 * only its buffer and the table it records, delay[first .. first + num_taps - 1], lies in the
 * pool. Returns the offset after the last tap parsed. */
/*@ requires \valid(taps) && i < CRANE_MAX_TABLES && first <= FW_POOL_TAPS;
    requires \valid_read(table + (0 .. FW_TABLE_MAX_BYTES - 1));
    assigns taps->tab[i], taps->delay[first .. FW_POOL_TAPS - 1], taps->gain[first .. FW_POOL_TAPS - 1];
    ensures in_pool: taps->tab[i].first == first && first + taps->tab[i].num_taps <= FW_POOL_TAPS;
    ensures counted: taps->tab[i].num_taps <= k;
*/
static uint32_t parse_tab(fw_taps_t *taps, unsigned i, uint32_t first, const uint8_t *table, uint32_t at, uint32_t k)
{
    fw_tab_t *tb = &taps->tab[i];
    uint32_t last = 0u;
    uint32_t j = 0u;
    /*@ loop invariant in_pool: 0 <= j <= k && p == first + j && p <= FW_POOL_TAPS;
        loop assigns j, p, at, last, taps->delay[first .. FW_POOL_TAPS - 1], taps->gain[first .. FW_POOL_TAPS - 1];
        loop variant k - j; */
    for (uint32_t p = first; j < k && p < (uint32_t)FW_POOL_TAPS && at <= FW_TABLE_MAX_BYTES - WIRE_TABLE_TAP_SIZE;
         j++, p++, at += WIRE_TABLE_TAP_SIZE) {
        last = fw_ld16(table + at + WIRE_TAP_OFF_DELAY_TICKS);
        taps->delay[p] = (uint16_t)last;
        taps->gain[p] = fw_ld16(table + at + WIRE_TAP_OFF_GAIN_Q15);
    }
    tb->first = (uint16_t)first;
    tb->num_taps = (uint16_t)j;
    tb->max_delay = (uint16_t)last;
    return at;
}

/* The ADC rope calibration (its 4 mA count, its span, its fault thresholds), where the counts
 * allow it: 4 mA < 20 mA <= 4095 (always in a valid set: check 15). */
/*@ requires \valid(taps);
    assigns taps->rope_adc_lo_lsb, taps->rope_adc_hi_lsb, taps->rope_adc_4ma_lsb, taps->rope_adc_span_lsb;
*/
static void parse_rope_cal(fw_taps_t *taps, uint32_t c4, uint32_t c20)
{
    if (c4 < c20 && c20 <= WIRE_ROPE_ADC_MAX_LSB) {
        uint32_t lo, hi;
        fw_rope_thresholds(c4, c20, &lo, &hi);
        taps->rope_adc_lo_lsb = (uint16_t)lo;
        taps->rope_adc_hi_lsb = (uint16_t)hi;
        taps->rope_adc_4ma_lsb = (uint16_t)c4;
        taps->rope_adc_span_lsb = (uint16_t)(c20 - c4 - 1u);
    }
}

void fw_table_parse(fw_taps_t *taps, const uint8_t *table)
{
    memset(taps, 0, sizeof *taps);
    taps->qualify_ticks = fw_ld16(table + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS);
    taps->deadband_q15 = fw_ld16(table + WIRE_TABLE_HDR_OFF_DEADBAND_Q15);
    taps->link_timeout_ticks = fw_ld16(table + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS);
    taps->flags = fw_ld16(table + WIRE_TABLE_HDR_OFF_FLAGS);
    taps->sequence = fw_ld32(table + WIRE_TABLE_HDR_OFF_SEQUENCE);
    taps->adc_centre_lsb = fw_ld16(table + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB);
    taps->adc_span_lsb = fw_ld16(table + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB);
    if (fw_ld32(table + WIRE_TABLE_HDR_OFF_MAGIC) != WIRE_SET_MAGIC) { /* a taps table: a set of one */
        taps->num_tables = 1u;
        taps->rope_source = WIRE_ROPE_SRC_NONE;
        (void)parse_tab(taps, 0u, 0u, table, WIRE_TABLE_HEADER_SIZE, fw_ld16(table + WIRE_TABLE_HDR_OFF_NUM_TAPS));
        return;
    }
    const uint32_t n = fw_ld16(table + WIRE_SET_HDR_OFF_NUM_TABLES);
    taps->rope_source = table[WIRE_SET_HDR_OFF_ROPE_SOURCE];
    taps->unshaped_axes = table[WIRE_SET_HDR_OFF_UNSHAPED_AXES];
    taps->hysteresis_mm = fw_ld16(table + WIRE_SET_HDR_OFF_HYSTERESIS_MM);
    taps->rope_stale_ticks = fw_ld16(table + WIRE_SET_HDR_OFF_ROPE_STALE_TICKS);
    taps->rope_4ma_mm = fw_ld16(table + WIRE_SET_HDR_OFF_ROPE_4MA_MM);
    taps->rope_20ma_mm = fw_ld16(table + WIRE_SET_HDR_OFF_ROPE_20MA_MM);
    if (taps->rope_source == WIRE_ROPE_SRC_ADC) {
        parse_rope_cal(taps, fw_ld16(table + WIRE_SET_HDR_OFF_ROPE_ADC_4MA_LSB),
                       fw_ld16(table + WIRE_SET_HDR_OFF_ROPE_ADC_20MA_LSB));
    }
    const uint32_t nt = n < (uint32_t)CRANE_MAX_TABLES ? n : (uint32_t)CRANE_MAX_TABLES;
    for (uint32_t i = 1; i < nt; i++) {
        taps->lower_mm[i] = fw_ld16(table + WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * (i - 1u));
    }
    /* The tables, each where the one before it ends; the parse stops at the buffer's end. first
     * never passes the pool's end (parse_tab's in_pool): the loop's test says so to Eva, whose
     * widening of the sum would lose it. */
    uint32_t pos = WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * (nt > 0u ? nt - 1u : 0u);
    uint32_t first = 0u;
    uint32_t got = 0u;
    while (got < nt && pos <= FW_TABLE_MAX_BYTES - WIRE_SET_TABLE_HEAD_SIZE && first <= (uint32_t)FW_POOL_TAPS) {
        pos = parse_tab(taps, got, first, table, pos + WIRE_SET_TABLE_HEAD_SIZE, fw_ld16(table + pos + WIRE_SET_TAB_OFF_NUM_TAPS));
        first += taps->tab[got].num_taps;
        got++;
    }
    /* What the tick indexes with, within what was parsed: all n tables of a valid set (checks 5
     * and 14), robust_index among them. */
    taps->num_tables = (uint8_t)got;
    taps->robust_index = table[WIRE_SET_HDR_OFF_ROBUST_INDEX] < got ? table[WIRE_SET_HDR_OFF_ROBUST_INDEX] : 0u;
    if ((taps->flags & WIRE_TABLE_FLAG_ACTUATOR) != 0u && pos <= FW_TABLE_MAX_BYTES - WIRE_ACT_HEAD_SIZE) {
        const uint32_t axes = fw_ld16(table + pos + WIRE_ACT_HEAD_OFF_NUM_AXES);
        uint32_t at = pos + WIRE_ACT_HEAD_SIZE;
        for (uint32_t i = 0; i < axes && i < (uint32_t)CRANE_AXES && at <= FW_TABLE_MAX_BYTES - WIRE_ACT_SIZE;
             i++, at += WIRE_ACT_SIZE) {
            const uint8_t *b = table + at;
            fw_act_t *a = &taps->act[i];
            a->deadband[0] = fw_ld16(b + WIRE_ACT_OFF_DEADBAND_POS_Q15);
            a->deadband[1] = fw_ld16(b + WIRE_ACT_OFF_DEADBAND_NEG_Q15);
            a->scale[0] = fw_ld16(b + WIRE_ACT_OFF_SCALE_POS_Q15);
            a->scale[1] = fw_ld16(b + WIRE_ACT_OFF_SCALE_NEG_Q15);
            a->engage = fw_ld16(b + WIRE_ACT_OFF_ENGAGE_Q15);
            a->release = fw_ld16(b + WIRE_ACT_OFF_RELEASE_Q15);
            a->rate = fw_ld16(b + WIRE_ACT_OFF_RATE_Q15_PER_TICK);
            taps->act_axes = (uint8_t)(taps->act_axes | (1u << i));
        }
    }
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

/* The largest i in 0 .. n - 1 with lower[i] <= v (lower[0] = 0 <= v, lower strictly increasing):
 * binary search, ceil(log2 n) steps. */
static uint32_t table_at(const uint16_t *lower, uint32_t n, uint32_t v)
{
    uint32_t lo = 0u;
    uint32_t hi = n - 1u;
    while (lo < hi) {
        uint32_t mid = (lo + hi + 1u) / 2u;
        if (lower[mid] <= v) {
            lo = mid;
        } else {
            hi = mid - 1u;
        }
    }
    return lo;
}

uint8_t fw_set_select(const fw_taps_t *t, uint8_t cur, uint16_t mm, int fresh)
{
    const uint32_t n = t->num_tables;
    const uint32_t h = t->hysteresis_mm;
    if (n <= 1u) {
        return 0u;
    }
    if (fresh || cur >= n) {
        return (uint8_t)table_at(t->lower_mm, n, mm);
    }
    /* Up past lower[j] only when mm >= lower[j] + h; down past lower[j] only when mm + h < lower[j].
     * Going up, the new table is the largest j with lower[j] + h <= mm; going down, the largest j
     * with lower[j] <= mm + h (every breakpoint above it passed by more than h). Since 2h is below
     * every gap, the two never both apply and the result is the table whose band, widened by h
     * on each side, holds mm. */
    if (cur + 1u < n && (uint32_t)mm >= (uint32_t)t->lower_mm[cur + 1u] + h) {
        return (uint8_t)table_at(t->lower_mm, n, (uint32_t)mm - h);
    }
    if (cur > 0u && (uint32_t)mm + h < t->lower_mm[cur]) {
        return (uint8_t)table_at(t->lower_mm, n, (uint32_t)mm + h);
    }
    return cur;
}
