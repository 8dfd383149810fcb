/* test_sets.c - the table set (wire.json table_set): its validator (every error code, each
 * bound the tick relies on), the parse and the table selection with hysteresis, the rope
 * sources and faults, and the store: a power cut at every byte of a set write leaves the old
 * or the new image. Sets are built here by an own writer (make_set), not by the core. */
#include "fw_test_util.h"

#include <stdlib.h>

#include "../core/src/fw_internal.h" /* white-box: fw_table_parse reads nothing past an image */

static tdev_t T;

/* Offsets of the set header written out by hand from wire.json (the table header's 28 bytes,
 * then rope_source u8, robust_index u8, hysteresis u16, adc 4 mA u16, adc 20 mA u16, 4 mA mm u16,
 * 20 mA mm u16, stale ticks u16, unshaped axes u8, reserved u8: 44 bytes). */
enum { S_SRC = 28, S_ROBUST = 29, S_HYST = 30, S_C4 = 32, S_C20 = 34, S_L4 = 36, S_L20 = 38, S_STALE = 40,
       S_UNSHAPED = 42, S_RES = 43, S_HDR = 44 };

typedef struct set_spec {
    uint32_t n;                 /* tables */
    uint32_t taps[16];          /* taps per table */
    uint16_t delay[16][32], gain[16][32];
    uint16_t bp[15];
    uint8_t src, robust;
    uint16_t hyst, c4, c20, l4, l20, stale, qualify, timeout;
    uint16_t deadband; /* Q15 */
    uint32_t seq;
} set_spec_t;

static uint32_t make_set(uint8_t *buf, const set_spec_t *s)
{
    uint32_t pos = S_HDR + 2u * (s->n - 1u);
    memset(buf, 0, 2048);
    put32(buf + 0, 0x54455354u); /* 'TSET' */
    put16(buf + 4, 1);
    put16(buf + 6, s->n);
    put32(buf + 8, TICK_US);
    put16(buf + 12, s->qualify);
    put16(buf + 14, s->deadband);
    put16(buf + 16, s->timeout);
    put32(buf + 20, s->seq);
    buf[S_SRC] = s->src;
    buf[S_ROBUST] = s->robust;
    put16(buf + S_HYST, s->hyst);
    put16(buf + S_C4, s->c4);
    put16(buf + S_C20, s->c20);
    put16(buf + S_L4, s->l4);
    put16(buf + S_L20, s->l20);
    put16(buf + S_STALE, s->stale);
    for (uint32_t i = 0; i + 1u < s->n; i++) {
        put16(buf + S_HDR + 2u * i, s->bp[i]);
    }
    for (uint32_t i = 0; i < s->n; i++) {
        put16(buf + pos, s->taps[i]);
        pos += 2u;
        for (uint32_t k = 0; k < s->taps[i]; k++) {
            put16(buf + pos, s->delay[i][k]);
            put16(buf + pos + 2u, s->gain[i][k]);
            pos += 4u;
        }
    }
    put32(buf + pos, ref_crc32(buf, pos));
    return pos + 4u;
}

/* Three two-tap tables (delays 0/10, 0/20, 0/30, gains 1/2 each), breakpoints 2000 and 5000 mm,
 * hysteresis 100 mm, the robust table 2, rope length by COMMAND (stale after 50 ticks). */
static set_spec_t three(uint32_t seq)
{
    set_spec_t s;
    memset(&s, 0, sizeof s);
    s.n = 3;
    for (uint32_t i = 0; i < 3; i++) {
        s.taps[i] = 2;
        s.delay[i][1] = (uint16_t)(10u * (i + 1u));
        s.gain[i][0] = 16384;
        s.gain[i][1] = 16384;
    }
    s.bp[0] = 2000;
    s.bp[1] = 5000;
    s.src = WIRE_ROPE_SRC_COMMAND;
    s.robust = 2;
    s.hyst = 100;
    s.stale = 50;
    s.timeout = 20;
    s.seq = seq;
    return s;
}

/* three() with the rope length on the ADC: a 150 ohm shunt on a 3.3 V reference (4 mA = 745
 * counts, 20 mA = 3724), 1000 mm at 4 mA, 10000 mm at 20 mA. */
static set_spec_t adc_three(uint32_t seq)
{
    set_spec_t s = three(seq);
    s.src = WIRE_ROPE_SRC_ADC;
    s.stale = 0;
    s.c4 = 745;
    s.c20 = 3724;
    s.l4 = 1000;
    s.l20 = 10000;
    return s;
}

static int validate(const set_spec_t *s)
{
    uint8_t b[2048];
    uint32_t len = make_set(b, s);
    return fw_table_validate(b, len, TICK_US);
}

/* The rope's stale bound (stale ticks x tick_us <= WIRE_ROPE_MAX_STALE_US) at ticks that do and
 * do not divide it, against the 64-bit product computed here: the validator compares by the
 * quotient (docs/proofs.md), which must give the same answer at every boundary. */
static void stale_bound_matches_the_product(void **st)
{
    (void)st;
    static uint8_t b[2048];
    for (size_t i = 0; i < sizeof BOUND_TICKS_US / sizeof BOUND_TICKS_US[0]; i++) {
        const uint32_t k = BOUND_TICKS_US[i];
        const uint32_t q = k == 0u ? 0u : WIRE_ROPE_MAX_STALE_US / k; /* k = 0: no division */
        const uint32_t cand[] = {0u, 1u, q == 0u ? 0u : q - 1u, q, q + 1u, 65535u};
        for (size_t j = 0; j < sizeof cand / sizeof cand[0]; j++) {
            set_spec_t v = three(1);
            v.timeout = 0; /* no link timeout to refuse first at the long ticks */
            v.stale = (uint16_t)(cand[j] > 65535u ? 65535u : cand[j]);
            const uint32_t len = make_set(b, &v);
            put32(b + 8, k); /* the sample period */
            reseal(b, len);
            const int want = v.stale >= 1u && (uint64_t)v.stale * k <= WIRE_ROPE_MAX_STALE_US
                                 ? WIRE_ERR_OK : WIRE_ERR_BAD_ROPE_CAL;
            assert_int_equal(fw_table_validate(b, len, k), want);
        }
    }
}

/* Every error code of the set checks, from one valid set changed in one field at a time. */
static void validator_error_codes(void **st)
{
    (void)st;
    set_spec_t s = three(1);
    assert_int_equal(validate(&s), WIRE_ERR_OK);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    /* length: one byte short, one byte more, shorter than the set header */
    assert_int_equal(fw_table_validate(b, len - 1u, TICK_US), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_table_validate(b, len + 1u, TICK_US), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_table_validate(b, S_HDR - 1u, TICK_US), WIRE_ERR_BAD_LENGTH);
    b[4] = 2; /* layout version */
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_VERSION);
    len = make_set(b, &s);
    b[len - 1] ^= 1u;
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_CRC);
    assert_int_equal(fw_table_validate(b, len, TICK_US + 1u), WIRE_ERR_BAD_CRC);
    len = make_set(b, &s);
    assert_int_equal(fw_table_validate(b, len, TICK_US + 1u), WIRE_ERR_BAD_PERIOD);
    /* the order: the rope section is checked after the length and the CRC (set_walk's second
     * pass), so a bad rope source behind a stale CRC or a wrong length reports those */
    b[WIRE_SET_HDR_OFF_ROPE_SOURCE] = 7u;
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_CRC);
    reseal(b, len);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_ROPE_SOURCE);
    assert_int_equal(fw_table_validate(b, len - 1u, TICK_US), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_table_claimed_len(b, len), len); /* the claimed length is the walk's alone */
    len = make_set(b, &s);

    set_spec_t v;
    uint8_t z[2048];
    memcpy(z, b, len);
    put16(z + 6, 0);
    assert_int_equal(fw_table_validate(z, len, TICK_US), WIRE_ERR_TOO_MANY_TABLES);
    put16(z + 6, CRANE_MAX_TABLES + 1u);
    assert_int_equal(fw_table_validate(z, len, TICK_US), WIRE_ERR_TOO_MANY_TABLES);
    /* a table of 0 taps, and one claiming more taps than the image holds */
    v = s;
    v.taps[1] = 0;
    assert_int_equal(validate(&v), WIRE_ERR_TOO_MANY_TAPS);
    memcpy(z, b, len);
    put16(z + S_HDR + 4u + 2u + 8u, 300); /* table 1's tap count */
    assert_int_equal(fw_table_validate(z, len, TICK_US), WIRE_ERR_TOO_MANY_TAPS);
    put16(z + S_HDR + 4u + 2u + 8u, 8);
    assert_int_equal(fw_table_validate(z, len, TICK_US), WIRE_ERR_BAD_LENGTH);
    /* taps: delays, ring, gains of the second table */
    v = s;
    v.delay[1][1] = 0;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_DELAYS);
    v = s;
    v.delay[1][1] = CRANE_RING_TICKS;
    assert_int_equal(validate(&v), WIRE_ERR_DELAY_TOO_LONG);
    v = s;
    v.delay[1][1] = CRANE_RING_TICKS - 1u;
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    v = s;
    v.gain[2][1] = 16383;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_GAIN_SUM);
    /* common header rules */
    v = s;
    v.qualify = 20; /* timeout 20 not below qualify 20 */
    assert_int_equal(validate(&v), WIRE_ERR_BAD_LINK_TIMEOUT);
    /* rope source */
    v = s;
    v.src = WIRE_ROPE_SRC_RADIO + 1u; /* the first value not in table_set.rope_sources */
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_SOURCE);
    v = s;
    v.src = WIRE_ROPE_SRC_NONE;
    v.stale = 0;
    v.hyst = 0;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_SOURCE); /* NONE with three tables */
    memcpy(z, b, len);
    z[S_RES] = 1;
    reseal(z, len);
    assert_int_equal(fw_table_validate(z, len, TICK_US), WIRE_ERR_BAD_ROPE_SOURCE);
    /* unshaped_axes: any of the build's axes may pass through, no bit above them */
    memcpy(z, b, len);
    z[S_UNSHAPED] = (uint8_t)((1u << CRANE_AXES) - 1u);
    reseal(z, len);
    assert_int_equal(fw_table_validate(z, len, TICK_US), WIRE_ERR_OK);
    if (CRANE_AXES < 8) {
        z[S_UNSHAPED] = (uint8_t)(1u << CRANE_AXES);
        reseal(z, len);
        assert_int_equal(fw_table_validate(z, len, TICK_US), WIRE_ERR_BAD_AXES);
    }
    v = s;
    v.robust = 3;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROBUST_INDEX);
    /* breakpoints: equal, decreasing, 0, and the hysteresis against the smallest gap */
    v = s;
    v.bp[1] = 2000;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_BREAKPOINTS);
    v = s;
    v.bp[0] = 0;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_BREAKPOINTS);
    v = s;
    v.hyst = 1000; /* 2 x 1000 = the gap 0..2000 */
    assert_int_equal(validate(&v), WIRE_ERR_BAD_BREAKPOINTS);
    v.hyst = 999;
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    /* calibration: COMMAND stale 0, too long, ADC fields set */
    v = s;
    v.stale = 0;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    v.stale = (uint16_t)(WIRE_ROPE_MAX_STALE_US / TICK_US);
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    v.stale++;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    v = s;
    v.l4 = 1;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    /* the hysteresis against the first gap at its bound (2 x 999 = 1998 < 1999), and against
     * the second gap alone (2000 .. 2500: 2 x 250 = 500 is not below it) */
    v = s;
    v.hyst = 999;
    v.bp[0] = 1999;
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    v.bp[0] = 1998;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_BREAKPOINTS);
    v = s;
    v.hyst = 250;
    v.bp[1] = 2500;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_BREAKPOINTS);
    v.bp[1] = 2501;
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    /* rope source NONE: one table and nothing of a rope length (hysteresis, calibration, staleness) */
    set_spec_t one = s;
    one.n = 1;
    one.src = WIRE_ROPE_SRC_NONE;
    one.robust = 0;
    one.hyst = 0;
    one.stale = 0;
    assert_int_equal(validate(&one), WIRE_ERR_OK);
    v = one;
    v.n = 2;
    v.bp[0] = 2000;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_SOURCE);
    v = one;
    v.hyst = 1;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    v = one;
    v.stale = 1;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    uint16_t *cal[4] = {&v.c4, &v.c20, &v.l4, &v.l20};
    for (int k = 0; k < 4; k++) {
        v = one;
        *cal[k] = 1;
        assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    }
}

/* ADC calibration: span, the NAMUR thresholds inside 1 .. 4094, lengths not equal. With a
 * 150 ohm shunt and a 3.3 V reference: 4 mA = 0.6 V = 745 counts, 20 mA = 3.0 V = 3724. */
static void validator_adc_calibration(void **st)
{
    (void)st;
    set_spec_t s = adc_three(1);
    assert_int_equal(validate(&s), WIRE_ERR_OK);
    set_spec_t v = s;
    v.stale = 1;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    v = s;
    v.l20 = v.l4;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    v = s;
    v.l4 = 10000; /* a decreasing mapping is fine */
    v.l20 = 1000;
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    v = s;
    v.c20 = (uint16_t)(v.c4 + WIRE_ROPE_ADC_SPAN_MIN_LSB - 1u);
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    v.c20++;
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    v = s;
    v.c20 = 4096;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    /* thresholds: 20.5 mA at 4095 or above refused; at 4094 accepted (span 16 mA over d counts:
     * hi = c4 + floor(d * 16.5 / 16)) */
    v = s;
    v.c4 = 100;
    v.c20 = 3971; /* d = 3871: hi = 100 + floor(3871 * 1.03125) = 100 + 3991 = 4091 */
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    v.c20 = 3973; /* d = 3873: hi = 100 + floor(3994.03) = 4094, the last count allowed */
    assert_int_equal(validate(&v), WIRE_ERR_OK);
    v.c20 = 3974; /* d = 3874: hi = 100 + 3995 = 4095 */
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    /* lo = c4 - floor(d * 0.2 / 16) must be >= 1: c4 = 40, d = 3200 gives lo = 0 */
    v = s;
    v.c4 = 40;
    v.c20 = 3240;
    assert_int_equal(validate(&v), WIRE_ERR_BAD_ROPE_CAL);
    v.c4 = 41;
    v.c20 = 3241;
    assert_int_equal(validate(&v), WIRE_ERR_OK);
}

#if CRANE_AXES >= 3
/* A rope fault stops every axis, not axis 0 alone, and a table the rope length selects waits
 * until no part is due on any axis (here axis 1 moves, axis 0 is at rest). */
static void rope_fault_and_swap_cover_every_axis(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev); /* the set comes into force (no rope length yet: the robust table) */
    assert_int_equal(fw_device_rope_length(&T.dev, 1500), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_table_index(&T.dev), 0);
    const int16_t v[3] = {0, 12000, -9000};
    for (int n = 0; n < 40; n++) { /* qualify 0: axes 1 and 2 drive; the length kept fresh */
        assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
        assert_int_equal(fw_device_rope_length(&T.dev, 1500), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_axis_output(&T.dev, 1), 12000);
    /* axis 1 changes speed (its second part due 10 ticks later), then a longer rope selects
     * table 1: it waits for axis 1's part although axis 0 is at rest */
    const int16_t w[3] = {0, 6000, -9000};
    assert_int_equal(fw_device_joystick_axes(&T.dev, w, 3), WIRE_ERR_OK);
    assert_int_equal(fw_device_rope_length(&T.dev, 1500), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    int waited = 0;
    while (fw_device_table_index(&T.dev) == 0 && waited < 20) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, w, 3), WIRE_ERR_OK);
        assert_int_equal(fw_device_rope_length(&T.dev, 2500), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
        waited++;
    }
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    assert_in_range(waited, 8, 11); /* until the part 10 ticks after the change was delivered */
    assert_int_equal(fw_device_axis_output(&T.dev, 1), 6000);
    /* the length goes stale: a rope fault, every axis reads 0 at once */
    for (int n = 0; n < 60; n++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, w, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    for (unsigned k = 0; k < 3; k++) {
        assert_int_equal(fw_device_axis_input(&T.dev, k), 0);
    }
}

/* A cleared rope fault lets the crane drive again only once every axis reads zero: an axis held
 * (axis 2 here, axes 0 and 1 at rest), or held exactly at the deadband (which drives: |x| below
 * it reads zero, at it does not), keeps every axis blocked; released, the next activation drives. */
static void a_rope_fault_clears_only_when_every_axis_is_released(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    s.deadband = 1000;
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 1); /* no rope length yet */
    const int16_t held[2][3] = {{0, 0, 12000}, {0, 0, 1000}};
    for (int h = 0; h < 2; h++) {
        for (int n = 0; n < 60; n++) { /* no length for 60 ticks: stale (50), a fault */
            assert_int_equal(fw_device_joystick_axes(&T.dev, held[h], 3), WIRE_ERR_OK);
            fw_device_tick(&T.dev);
        }
        assert_int_equal(fw_device_rope_fault(&T.dev), 1);
        for (int n = 0; n < 20; n++) { /* the length is back, the stick still held */
            assert_int_equal(fw_device_joystick_axes(&T.dev, held[h], 3), WIRE_ERR_OK);
            assert_int_equal(fw_device_rope_length(&T.dev, 1500), WIRE_ERR_OK);
            fw_device_tick(&T.dev);
            assert_int_equal(fw_device_rope_fault(&T.dev), 2);
            for (unsigned k = 0; k < 3; k++) {
                assert_int_equal(fw_device_axis_input(&T.dev, k), 0);
                assert_int_equal(fw_device_axis_output(&T.dev, k), 0);
            }
        }
    }
    const int16_t zero[3] = {0, 0, 0};
    assert_int_equal(fw_device_joystick_axes(&T.dev, zero, 3), WIRE_ERR_OK);
    assert_int_equal(fw_device_rope_length(&T.dev, 1500), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_joystick_axes(&T.dev, held[1], 3), WIRE_ERR_OK);
    assert_int_equal(fw_device_rope_length(&T.dev, 1500), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_input(&T.dev, 2), 1000); /* at the deadband: drives */
}
#endif

/* The tick's selection: plain at the first tick, then with the hysteresis band; a fault picks
 * the robust table; the selected table comes into force only at a tick with no part due. */
static void selection_and_faults(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    /* no rope length yet: a fault, the robust table, counted once */
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    assert_int_equal(fw_device_table_index(&T.dev), 2);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_ROPE_FAULTS), 1);
    const struct { uint16_t mm; uint8_t idx; } steps[] = {
        {1500, 0}, {2050, 0}, {2099, 0}, {2100, 1}, {1950, 1}, {1901, 1}, {1899, 0}, {6000, 2}, {4950, 2},
        {4899, 1}, {0, 0}, {65535, 2}, {2100, 1}};
    for (unsigned i = 0; i < sizeof steps / sizeof steps[0]; i++) {
        assert_int_equal(fw_device_rope_length(&T.dev, steps[i].mm), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_rope_mm(&T.dev), steps[i].mm);
        assert_int_equal(fw_device_table_index(&T.dev), steps[i].idx);
        assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    }
    /* stale: 50 ticks after the last value (it was read at age 0) */
    for (int k = 1; k < 50; k++) {
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    }
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    assert_int_equal(fw_device_table_index(&T.dev), 2);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_ROPE_FAULTS), 2);
    uint8_t status[WIRE_STATUS_REP_SIZE];
    assert_int_equal(transact(&T, WIRE_CMD_STATUS, 7, NULL, 0, status), WIRE_STATUS_REP_SIZE);
    assert_int_equal(rd32(status + WIRE_STATUS_REP_OFF_ROPE_FAULTS), 2);
    assert_int_equal(status[WIRE_STATUS_REP_OFF_ROPE_FAULT], 1);
    assert_int_equal(status[WIRE_STATUS_REP_OFF_TABLE_INDEX], 2);
    /* cleared while the stick is held: driving waits for a release */
    fw_device_joystick(&T.dev, 10000);
    fw_device_rope_length(&T.dev, 1000);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 2);
    assert_int_equal(fw_device_table_index(&T.dev), 0);
    for (int k = 0; k < 10; k++) {
        fw_device_rope_length(&T.dev, 1000);
        assert_int_equal(fw_device_tick(&T.dev), 0);
        assert_int_equal(fw_device_input(&T.dev), 0);
    }
    fw_device_joystick(&T.dev, 0);
    fw_device_rope_length(&T.dev, 1000);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    fw_device_joystick(&T.dev, 10000);
    fw_device_rope_length(&T.dev, 1000);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 10000);
    /* moving: table 0's second tap is due in 10 ticks; a new rope length waits for it */
    assert_int_equal(fw_device_output(&T.dev), 5000);
    for (int k = 1; k < 10; k++) {
        fw_device_rope_length(&T.dev, 6000);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_table_index(&T.dev), 0);
        assert_int_equal(fw_device_output(&T.dev), 5000);
    }
    fw_device_rope_length(&T.dev, 6000);
    fw_device_tick(&T.dev); /* the last part is delivered in this tick */
    assert_int_equal(fw_device_output(&T.dev), 10000);
    fw_device_rope_length(&T.dev, 6000);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_table_index(&T.dev), 2);
    /* the release is shaped by table 2 (delays 0, 30) */
    fw_device_joystick(&T.dev, 0);
    for (int k = 0; k < 30; k++) {
        fw_device_rope_length(&T.dev, 6000);
        assert_int_equal(fw_device_tick(&T.dev), 5000);
    }
    fw_device_rope_length(&T.dev, 6000);
    assert_int_equal(fw_device_tick(&T.dev), 0);
    /* ROPE_LENGTH while the set takes no command: refused */
    tdev_new(&T);
    load_one_tap(&T);
    uint8_t req[2], rep[8];
    put16(req, 1234);
    assert_int_equal(transact(&T, WIRE_CMD_ROPE_LENGTH, 9, req, 2, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_WRONG_ROPE_SOURCE);
}

/* The telemetry sample of a set (wire.json TELEMETRY_SAMPLE) carries the table in force and the
 * rope fault state after its tick, as STATUS does: the table follows the rope length with its
 * hysteresis, the robust table and fault 1 once the length is stale, fault 2 after it clears
 * until a release. */
static void telemetry_reports_table_and_fault(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048], rep[16], out[64];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    const uint8_t on[2] = {1, 1};
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 1, on, 2, rep), 1);
    /* per tick: the rope length posted (0: none), the stick, the table and fault expected */
    const struct { uint16_t mm; int16_t joy; uint8_t idx, fault; } steps[] = {
        {0, 0, 2, 1}, {1500, 0, 0, 0}, {2100, 0, 1, 0}, {6000, 0, 2, 0}, {4899, 0, 1, 0}};
    unsigned k = 0;
    for (unsigned i = 0; i < sizeof steps / sizeof steps[0]; i++, k++) {
        if (steps[i].mm != 0u) {
            assert_int_equal(fw_device_rope_length(&T.dev, steps[i].mm), WIRE_ERR_OK);
        }
        fw_device_joystick(&T.dev, steps[i].joy);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), FW_TELEM_SAMPLE_BYTES + 6u);
        assert_int_equal(out[2], WIRE_ASYNC_TELEMETRY_SAMPLE);
        assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_TABLE_INDEX], steps[i].idx);
        assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_ROPE_FAULT], steps[i].fault);
        assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_TABLE_INDEX], fw_device_table_index(&T.dev));
        assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_ROPE_FAULT], fw_device_rope_fault(&T.dev));
    }
    /* stale (50 ticks without a length) while the stick is held: fault 1 and the robust table */
    for (int n = 0; n < 50; n++) {
        fw_device_joystick(&T.dev, 8000);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), FW_TELEM_SAMPLE_BYTES + 6u);
    }
    assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_ROPE_FAULT], 1);
    assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_TABLE_INDEX], 2);
    /* a fresh length with the stick still held: cleared, driving blocked (2); the robust table
     * stays in force while the stop's parts are due (30 ticks of table 2), then table 0 */
    for (int n = 0; n <= 30; n++) {
        fw_device_joystick(&T.dev, 8000);
        fw_device_rope_length(&T.dev, 1000);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), FW_TELEM_SAMPLE_BYTES + 6u);
        assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_ROPE_FAULT], 2);
        assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_TABLE_INDEX], fw_device_table_index(&T.dev));
        if (n == 0) {
            assert_int_equal(fw_device_table_index(&T.dev), 2);
        }
    }
    assert_int_equal(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_TABLE_INDEX], 0);
    assert_int_equal((int16_t)(out[4 + WIRE_TELEMETRY_SAMPLE_OFF_INPUT] | (out[5 + WIRE_TELEMETRY_SAMPLE_OFF_INPUT] << 8)), 0);
}

/* The ADC source: mapped length (truncated toward zero), faults exactly outside the thresholds,
 * no ADC reading (the native port's initial state) a fault. */
static void adc_source(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = adc_three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    /* thresholds: d = 2979; lo = 745 - floor(2979 / 80) = 745 - 37 = 708;
     * hi = 745 + floor(2979 * 33 / 32) = 745 + 3072 = 3817 */
    const struct { uint32_t c; int fault; } cases[] = {
        {707, 1}, {708, 0}, {745, 0}, {3724, 0}, {2000, 0}, {3817, 0}, {3818, 1}, {0, 1}, {4095, 1}, {4096, 1}};
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        fw_native_set_rope_adc(&T.np, cases[i].c);
        fw_device_tick(&T.dev);
        fw_device_tick(&T.dev); /* a cleared fault needs the input 0 (it is) */
        assert_int_equal(fw_device_rope_fault(&T.dev) != 0, cases[i].fault);
        if (!cases[i].fault) {
            int32_t want = 1000 + ((int32_t)cases[i].c - 745) * 9000 / 2979; /* C division: toward zero */
            assert_int_equal(fw_device_rope_mm(&T.dev), want);
        }
    }
}

/* A power cut at every byte of a set's write leaves the old image (a set, or a single table) or
 * the new set in force after the reboot, byte for byte. */
static void power_cut_at_every_byte_of_a_set(void **st)
{
    (void)st;
    uint8_t olds[2048], news[2048];
    set_spec_t so = three(5), sn = three(6);
    sn.delay[0][1] = 12;
    uint32_t lo = make_set(olds, &so), ln = make_set(news, &sn);
    uint8_t single[64];
    const uint16_t d[2] = {0, 7}, g[2] = {16384, 16384};
    uint32_t ls = make_table(single, 2, d, g, 0, 0, 20, 5);
    unsigned old_seen = 0, new_seen = 0;
    for (int variant = 0; variant < 2; variant++) {
        const uint8_t *old = variant ? single : olds;
        uint32_t ol = variant ? ls : lo;
        for (uint32_t cut = 0; cut <= ln + 1u; cut++) {
            tdev_new(&T);
            assert_int_equal(load_via_protocol(&T, old, ol), WIRE_ERR_OK);
            fw_device_tick(&T.dev);
            fw_native_flash_cut_after(&T.np, (int32_t)cut);
            int r = load_via_protocol(&T, news, ln);
            assert_int_equal(r == WIRE_ERR_OK, cut >= ln);
            fw_native_flash_cut_after(&T.np, -1);
            tdev_boot(&T);
            uint32_t seq = fw_device_active_sequence(&T.dev);
            assert_int_equal(seq, cut >= ln ? 6u : 5u);
            cut >= ln ? new_seen++ : old_seen++;
            const uint8_t *want = cut >= ln ? news : old;
            uint32_t wl = cut >= ln ? ln : ol;
            uint8_t req[4] = {0, 0, 0, 200}, rep[260];
            assert_int_equal(transact(&T, WIRE_CMD_READ_TABLE, 3, req, 4, rep), 3 + (int)wl);
            assert_memory_equal(rep + 3, want, wl);
        }
    }
    assert_true(old_seen > 0 && new_seen > 0);
}

/* A set with another rope source starts stale (a fault until its own first value), and the
 * same source carries its value across a commit (a re-commit while moving does not stop). */
static void swap_between_rope_sources(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    fw_device_rope_length(&T.dev, 3000);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    /* the same source again (sequence 2): no fault at the swap, the value stays */
    s.seq = 2;
    len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    assert_int_equal(fw_device_active_sequence(&T.dev), 2);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    /* RADIO (sequence 3): stale from the swap, whatever the command mailbox held */
    s.seq = 3;
    s.src = WIRE_ROPE_SRC_RADIO;
    len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_active_sequence(&T.dev), 3);
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    assert_int_equal(fw_device_table_index(&T.dev), 2);
    assert_int_equal(fw_device_rope_length(&T.dev, 1000), WIRE_ERR_WRONG_ROPE_SOURCE);
}

/* A rope fault, then a single table (rope source NONE) coming into force: the fault clears
 * (the single table needs no rope length), the stick must read 0 once, then the crane drives
 * through table 0 of the new image. */
static void a_fault_ends_with_a_single_table(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 1); /* no rope length yet */
    const uint16_t d[2] = {0, 7}, g[2] = {16384, 16384};
    len = make_table(b, 2, d, g, 0, 0, 20, 2);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_joystick(&T.dev, 8000); /* held through the fault: blocked */
    assert_int_equal(fw_device_tick(&T.dev), 0); /* the swap */
    assert_int_equal(fw_device_active_sequence(&T.dev), 2);
    assert_int_equal(fw_device_rope_fault(&T.dev), 2); /* cleared; waiting for a 0 */
    assert_int_equal(fw_device_table_index(&T.dev), 0);
    assert_int_equal(fw_device_tick(&T.dev), 0);
    assert_int_equal(fw_device_rope_fault(&T.dev), 2);
    fw_device_joystick(&T.dev, 0);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_table_index(&T.dev), 0);
    fw_device_joystick(&T.dev, 8000);
    assert_int_equal(fw_device_tick(&T.dev), 4000); /* the new table's first tap */
    for (int k = 1; k < 7; k++) {
        assert_int_equal(fw_device_tick(&T.dev), 4000);
    }
    assert_int_equal(fw_device_tick(&T.dev), 8000);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_ROPE_FAULTS), 1);
}

/* The hysteresis keeps the table in force near a breakpoint; a table that was not chosen by the
 * rope length is no history for it: after a swap to a new set and after a fault (the robust
 * table) the rope length selects afresh. Three tables, breakpoints 2000 / 5000, h = 100. */
static void a_swap_and_a_cleared_fault_select_afresh(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    fw_device_rope_length(&T.dev, 1500);
    fw_device_tick(&T.dev);
    fw_device_rope_length(&T.dev, 2050); /* inside the band: table 0 stays */
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_table_index(&T.dev), 0);
    s.seq = 2;
    len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev); /* the swap: 2050 mm is table 1's, whatever was in force */
    assert_int_equal(fw_device_active_sequence(&T.dev), 2);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    fw_device_rope_length(&T.dev, 2050);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    fw_device_rope_length(&T.dev, 4950); /* up to the band below 5000 mm: table 1 stays */
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    /* stale: the robust table 2; cleared at 4950 mm (inside table 2's widened band): table 1 */
    for (int k = 0; k < 50; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    assert_int_equal(fw_device_table_index(&T.dev), 2);
    fw_device_rope_length(&T.dev, 4950);
    fw_device_tick(&T.dev); /* the stick reads 0: cleared in the same tick */
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    fw_device_rope_length(&T.dev, 4950);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
}

/* A swap to a set of another rope source and back: a length posted before the first swap is no
 * value of the second COMMAND set, which starts in a fault until ROPE_LENGTH arrives. */
static void a_length_posted_before_a_swap_is_not_the_next_sets(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    for (int k = 0; k < 3; k++) { /* several posts: the mailbox count is not 0 */
        fw_device_rope_length(&T.dev, 3000);
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_table_index(&T.dev), 1);
    s.seq = 2;
    s.src = WIRE_ROPE_SRC_RADIO;
    len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    assert_int_equal(fw_device_rope_length(&T.dev, 1000), WIRE_ERR_OK); /* still the COMMAND set's */
    fw_device_tick(&T.dev); /* the swap to RADIO: no radio length yet */
    assert_int_equal(fw_device_active_sequence(&T.dev), 2);
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    s.seq = 3;
    s.src = WIRE_ROPE_SRC_COMMAND;
    len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    for (int k = 0; k < 5; k++) {
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_active_sequence(&T.dev), 3);
        assert_int_equal(fw_device_rope_fault(&T.dev), 1);
        assert_int_equal(fw_device_table_index(&T.dev), 2);
    }
    fw_device_rope_length(&T.dev, 1000);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 0);
    assert_int_equal(fw_device_table_index(&T.dev), 0);
}

/* The ADC length is clamped to 0..65535 mm: the 4 mA length 0 and the 20 mA length 65535 (and
 * the encoder the other way round) put the 3.8 mA and 20.5 mA ends of the accepted range past
 * both. d = 2979 counts; accepted 708..3817 (adc_source). */
static void adc_length_is_clamped(void **st)
{
    (void)st;
    const struct { uint16_t l4, l20; uint32_t c; uint16_t mm; } cases[] = {
        {0, 65535, 708, 0},         /* -37 * 65535 / 2979 = -813 */
        {0, 65535, 744, 0},         /* -1 * 65535 / 2979 = -21 */
        {0, 65535, 745, 0},
        {0, 65535, 746, 21},        /* 65535 / 2979 = 21.99: toward zero */
        {0, 65535, 3724, 65535},
        {0, 65535, 3725, 65535},    /* 65557 */
        {0, 65535, 3817, 65535},    /* 3072 * 65535 / 2979 = 67580 */
        {0, 65535, 3723, 65513},    /* 2978 * 65535 / 2979 = 65513.0 */
        {65535, 0, 708, 65535},     /* 65535 + 813 */
        {65535, 0, 3817, 0},        /* 65535 - 67580 */
        {65535, 0, 3724, 0},
        {65535, 0, 3723, 22},       /* 65535 - 65513 */
        {62556, 65535, 3724, 65535}, /* 1 mm a count: 62556 + (c - 745) */
        {62556, 65535, 3725, 65535}, /* 65536: the first length past the clamp */
    };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        tdev_new(&T);
        set_spec_t s = adc_three(1);
        s.l4 = cases[i].l4;
        s.l20 = cases[i].l20;
        uint8_t b[2048];
        uint32_t len = make_set(b, &s);
        assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
        fw_native_set_rope_adc(&T.np, cases[i].c);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_rope_fault(&T.dev), 0);
        assert_int_equal(fw_device_rope_mm(&T.dev), cases[i].mm);
    }
}

/* A set found in flash at boot has no table in force to be a history for the hysteresis: the
 * first ADC count selects afresh. 1093 counts are 2051 mm, inside the band above 2000 mm
 * (h = 100): table 1 from a fresh start, where table 0 would have kept table 0. */
static void boot_selects_afresh(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = adc_three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    tdev_boot(&T);
    fw_native_set_rope_adc(&T.np, 1093);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_active_sequence(&T.dev), 1);
    assert_int_equal(fw_device_rope_mm(&T.dev), 2051);
    assert_int_equal(fw_device_table_index(&T.dev), 1);
}

/* An XBee I/O sample (the joystick on the remote module's ADC) carries no rope length: under a
 * RADIO set it drives (after its fault has cleared) but never clears the rope fault. */
static void io_samples_carry_no_rope_length(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    s.src = WIRE_ROPE_SRC_RADIO;
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    put16(b + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB, 512);
    put16(b + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB, 400);
    reseal(b, len);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    tdev_pair(&T, 0);
    uint8_t d[64], x[160];
    const uint16_t dio = DIO_DRIVE;
    const uint16_t raw = 512;
    for (int k = 0; k < 10; k++) {
        uint32_t n = make_io(d, 1, 1, MASK_JOY, &dio, &raw);
        feed_radio(&T, x, make_xbee(x, d, n, 2));
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_rope_fault(&T.dev), 1);
        assert_int_equal(fw_device_table_index(&T.dev), 2);
    }
    assert_true(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES) >= 10u);
}

/* The walk over the tables: the set's tap total at its bound (16 tables of 16 taps = 256, the
 * build's CRANE_SET_MAX_TAPS) is accepted and one tap more refused; an image cut anywhere (the
 * bytes after the cut zero, as an erased or short buffer may hold) is BAD_LENGTH, never a read
 * of a table head past the cut; a head that ends at the cut is read (its tap count judged). */
static void walk_bounds(void **st)
{
    (void)st;
    assert_int_equal(CRANE_SET_MAX_TAPS, 256);
    set_spec_t s = three(1);
    s.n = 16;
    for (uint32_t i = 0; i < 16; i++) {
        s.taps[i] = 16;
        for (uint32_t k = 0; k < 16; k++) {
            s.delay[i][k] = (uint16_t)(5u * k);
            s.gain[i][k] = 2048;
        }
        if (i < 15u) {
            s.bp[i] = (uint16_t)(1000u * (i + 1u));
        }
    }
    s.robust = 15;
    assert_int_equal(validate(&s), WIRE_ERR_OK);
    s.taps[7] = 17;
    s.delay[7][16] = 80;
    s.gain[7][16] = 0;
    assert_int_equal(validate(&s), WIRE_ERR_TOO_MANY_TAPS);

    /* one table at the build's CRANE_MAX_TAPS (32) is accepted; a head claiming 33 is refused */
    set_spec_t w = three(1);
    w.taps[1] = CRANE_MAX_TAPS;
    for (uint32_t k = 0; k < CRANE_MAX_TAPS; k++) {
        w.delay[1][k] = (uint16_t)(3u * k);
        w.gain[1][k] = 1024;
    }
    assert_int_equal(CRANE_MAX_TAPS, 32);
    assert_int_equal(validate(&w), WIRE_ERR_OK);
    uint8_t wb[2048];
    uint32_t wl = make_set(wb, &w);
    put16(wb + S_HDR + 4u + 2u + 8u, CRANE_MAX_TAPS + 1u); /* table 1's head */
    assert_int_equal(fw_table_validate(wb, wl, TICK_US), WIRE_ERR_TOO_MANY_TAPS);

    set_spec_t t = three(1);
    uint8_t b[2048], z[2048];
    uint32_t len = make_set(b, &t);
    for (uint32_t cut = S_HDR; cut < len; cut++) {
        memset(z, 0, sizeof z);
        memcpy(z, b, cut);
        assert_int_equal(fw_table_validate(z, cut, TICK_US), WIRE_ERR_BAD_LENGTH);
    }
    /* table 1's head (after 4 breakpoint bytes and table 0's 2 + 8) claims 0 taps; cut after it */
    const uint32_t head1 = S_HDR + 4u + 2u + 8u;
    memcpy(z, b, len);
    put16(z + head1, 0);
    assert_int_equal(fw_table_validate(z, head1 + 2u, TICK_US), WIRE_ERR_TOO_MANY_TAPS);
    assert_int_equal(fw_table_validate(z, head1 + 1u, TICK_US), WIRE_ERR_BAD_LENGTH);
    /* the set header is judged whole before its table count: shorter is BAD_LENGTH, exactly its
     * size goes on to the count */
    memcpy(z, b, len);
    put16(z + 6, 0);
    assert_int_equal(fw_table_validate(z, S_HDR - 1u, TICK_US), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_table_validate(z, S_HDR, TICK_US), WIRE_ERR_TOO_MANY_TABLES);
}

/* A boot finding no valid image reports the first slot's reason: a sealed set of no tables is
 * TOO_MANY_TABLES (not a length error of a length it does not claim). */
static void boot_reports_the_first_slots_reason(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    put16(b + 6, 0);
    reseal(b, len);
    memcpy(T.flash, b, len);
    tdev_boot(&T);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_TOO_MANY_TABLES);
    assert_int_equal(fw_device_active_sequence(&T.dev), 0); /* the built-in default */
    /* a sealed set whose table 1 has no taps: TOO_MANY_TAPS */
    s.taps[1] = 0;
    len = make_set(b, &s);
    tdev_new(&T);
    memcpy(T.flash, b, len);
    tdev_boot(&T);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_TOO_MANY_TAPS);
}

/* The parse reads each table's own taps and nothing past the image: a set of three and a
 * single table, each in a heap block of exactly its length (ASan guards the bytes after it),
 * parse to their fields and taps. */
static void parse_reads_only_the_image(void **st)
{
    (void)st;
    static fw_taps_t taps;
    set_spec_t s = three(9);
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    uint8_t *img = malloc(len);
    assert_non_null(img);
    memcpy(img, b, len);
    fw_table_parse(&taps, img);
    free(img);
    assert_int_equal(taps.num_tables, 3);
    assert_int_equal(taps.sequence, 9);
    assert_int_equal(taps.rope_source, WIRE_ROPE_SRC_COMMAND);
    assert_int_equal(taps.lower_mm[1], 2000);
    assert_int_equal(taps.lower_mm[2], 5000);
    for (unsigned i = 0; i < 3u; i++) {
        assert_int_equal(taps.tab[i].first, 2u * i);
        assert_int_equal(taps.tab[i].num_taps, 2);
        assert_int_equal(taps.tab[i].max_delay, 10u * (i + 1u));
        assert_int_equal(taps.delay[2u * i + 1u], 10u * (i + 1u));
        assert_int_equal(taps.gain[2u * i], 16384);
    }
    /* the largest set: 16 tables of 16 taps fill the pool exactly */
    set_spec_t big = three(10);
    big.n = 16;
    big.robust = 15;
    for (uint32_t i = 0; i < 16u; i++) {
        big.taps[i] = 16;
        for (uint32_t k = 0; k < 16u; k++) {
            big.delay[i][k] = (uint16_t)(5u * k + i);
            big.gain[i][k] = 2048;
        }
        big.delay[i][0] = 0;
        if (i < 15u) {
            big.bp[i] = (uint16_t)(1000u * (i + 1u));
        }
    }
    len = make_set(b, &big);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    img = malloc(len);
    assert_non_null(img);
    memcpy(img, b, len);
    fw_table_parse(&taps, img);
    free(img);
    assert_int_equal(taps.num_tables, 16);
    assert_int_equal(taps.lower_mm[15], 15000);
    for (unsigned i = 0; i < 16u; i++) {
        assert_int_equal(taps.tab[i].first, 16u * i);
        assert_int_equal(taps.tab[i].max_delay, 75u + i);
        for (unsigned k = 1; k < 16u; k++) {
            assert_int_equal(taps.delay[16u * i + k], 5u * k + i);
        }
    }
    assert_int_equal(taps.gain[FW_POOL_TAPS - 1u], 2048);
    const uint16_t d[1] = {0}, g[1] = {32768};
    len = make_table(b, 1, d, g, 3, 0, 20, 4);
    img = malloc(len);
    assert_non_null(img);
    memcpy(img, b, len);
    fw_table_parse(&taps, img);
    free(img);
    assert_int_equal(taps.num_tables, 1);
    assert_int_equal(taps.qualify_ticks, 3);
    assert_int_equal(taps.tab[0].num_taps, 1);
    assert_int_equal(taps.gain[0], 32768);
}

/* A buffer of FW_TABLE_MAX_BYTES, every byte 0xFF after a set's magic, in a heap block of exactly
 * that (ASan guards the bytes after it). */
static uint8_t *any_set(void)
{
    uint8_t *img = malloc(FW_TABLE_MAX_BYTES);
    assert_non_null(img);
    memset(img, 0xFF, FW_TABLE_MAX_BYTES);
    memcpy(img, "TSET", 4); /* WIRE_SET_MAGIC, little-endian */
    return img;
}

/* The parse of any bytes (an image the validator refused) stays inside its buffer and records
 * only what the tick can index: a buffer of FW_TABLE_MAX_BYTES in a heap block of exactly that
 * (ASan guards the bytes after it), every byte 0xFF after a set's magic (65535 tables of 65535
 * taps, every flag, robust table 255, an actuator section of 65535 axes at the buffer's end), then
 * a single table of 65535 taps. */
static void parse_of_any_bytes_stays_in_its_buffer(void **st)
{
    (void)st;
    static fw_taps_t taps;
    uint8_t *img = any_set();
    fw_table_parse(&taps, img);
    assert_int_equal(taps.num_tables, CRANE_MAX_TABLES);
    assert_true(taps.robust_index < taps.num_tables);
    uint32_t sum = 0u;
    for (unsigned i = 0; i < taps.num_tables; i++) {
        assert_int_equal(taps.tab[i].first, sum); /* each table where the one before ends */
        sum += taps.tab[i].num_taps;
        assert_true(sum <= FW_POOL_TAPS);
    }
    assert_int_equal(sum, FW_POOL_TAPS); /* the pool fills: the buffer holds more taps than it */
    assert_int_equal(taps.tab[0].num_taps, FW_POOL_TAPS);
    assert_int_equal(taps.tab[0].max_delay, 0xFFFFu);
    for (unsigned i = 1; i < taps.num_tables; i++) {
        assert_int_equal(taps.tab[i].max_delay, 0); /* no tap: no duration */
    }
    assert_int_equal(taps.robust_index, 0); /* 255 is no table: the first */
    assert_int_equal(taps.act_axes, 0); /* no whole actuator block fits after the tables */
    memcpy(img, "TAPS", 4);
    fw_table_parse(&taps, img);
    assert_int_equal(taps.num_tables, 1);
    assert_int_equal(taps.tab[0].first, 0);
    assert_int_equal(taps.tab[0].num_taps, FW_POOL_TAPS);
    free(img);
}

/* The parse of any bytes at its edges: the robust table one past the last, the ADC thresholds
 * only for counts that allow them, an actuator section right after the header of a set of no
 * tables, no more actuator blocks than CRANE_AXES, and a block that ends exactly at the buffer's
 * end parsed (one that would end past it not). */
static void parse_of_any_bytes_at_its_edges(void **st)
{
    (void)st;
    static fw_taps_t taps;
    uint8_t *img = any_set();
    img[S_ROBUST] = CRANE_MAX_TABLES; /* 16 tables parsed: index 16 is none of them */
    fw_table_parse(&taps, img);
    assert_int_equal(taps.num_tables, CRANE_MAX_TABLES);
    assert_int_equal(taps.robust_index, 0);
    img[S_ROBUST] = CRANE_MAX_TABLES - 1u;
    fw_table_parse(&taps, img);
    assert_int_equal(taps.robust_index, CRANE_MAX_TABLES - 1u);

    /* ADC counts: a calibration (4 mA count, span less one, thresholds as fw_rope_thresholds
     * computes them) only when 4 mA < 20 mA <= 4095, else all four 0 */
    img[S_SRC] = WIRE_ROPE_SRC_ADC;
    fw_table_parse(&taps, img); /* both counts 65535 */
    assert_int_equal(taps.rope_adc_lo_lsb, 0);
    assert_int_equal(taps.rope_adc_hi_lsb, 0);
    assert_int_equal(taps.rope_adc_4ma_lsb, 0);
    assert_int_equal(taps.rope_adc_span_lsb, 0);
    put16(img + S_C4, 4000);
    put16(img + S_C20, 4000); /* no span */
    fw_table_parse(&taps, img);
    assert_int_equal(taps.rope_adc_lo_lsb, 0);
    assert_int_equal(taps.rope_adc_hi_lsb, 0);
    assert_int_equal(taps.rope_adc_4ma_lsb, 0);
    put16(img + S_C20, 4096); /* above the ADC's range */
    fw_table_parse(&taps, img);
    assert_int_equal(taps.rope_adc_hi_lsb, 0);
    assert_int_equal(taps.rope_adc_4ma_lsb, 0);
    uint32_t lo, hi;
    put16(img + S_C4, 4094);
    put16(img + S_C20, 4095); /* a span of one count, at the range's top */
    fw_rope_thresholds(4094, 4095, &lo, &hi);
    fw_table_parse(&taps, img);
    assert_int_equal(taps.rope_adc_lo_lsb, lo);
    assert_int_equal(taps.rope_adc_hi_lsb, hi);
    assert_int_equal(taps.rope_adc_4ma_lsb, 4094);
    assert_int_equal(taps.rope_adc_span_lsb, 0);
    put16(img + S_C4, 100);
    fw_table_parse(&taps, img);
    assert_int_equal(taps.rope_adc_4ma_lsb, 100);
    assert_int_equal(taps.rope_adc_span_lsb, 4095 - 100 - 1);
    assert_true(lo > 0u);
    free(img);

    /* no tables, the actuator flag: the section's head right after the set header, its first
     * block after that (bytes numbered so that an offset off by one reads other values) */
    img = any_set();
    for (uint32_t i = S_HDR; i < FW_TABLE_MAX_BYTES; i++) {
        img[i] = (uint8_t)(i * 7u);
    }
    put16(img + 6, 0); /* num_tables */
    put16(img + S_HDR, 1); /* num_axes */
    fw_table_parse(&taps, img);
    assert_int_equal(taps.num_tables, 0);
    assert_int_equal(taps.act_axes, 1);
    const uint8_t *b = img + S_HDR + WIRE_ACT_HEAD_SIZE;
    assert_int_equal(taps.act[0].deadband[0], b[WIRE_ACT_OFF_DEADBAND_POS_Q15] | b[WIRE_ACT_OFF_DEADBAND_POS_Q15 + 1] << 8);
    assert_int_equal(taps.act[0].rate, b[WIRE_ACT_OFF_RATE_Q15_PER_TICK] | b[WIRE_ACT_OFF_RATE_Q15_PER_TICK + 1] << 8);
    free(img);

    /* one table of one tap, 65535 axes: CRANE_AXES blocks, no more */
    img = any_set();
    put16(img + 6, 1);
    put16(img + S_HDR, 1);
    fw_table_parse(&taps, img);
    assert_int_equal(taps.num_tables, 1);
    assert_int_equal(taps.tab[0].num_taps, 1);
    assert_int_equal(taps.act_axes, (1u << CRANE_AXES) - 1u);
    free(img);

    /* 16 tables holding T taps in all (table 0; the others none) end where one actuator block
     * ends exactly at the buffer's end: it is parsed; with T + 1 taps it would end past it */
    const uint32_t heads = S_HDR + 2u * (CRANE_MAX_TABLES - 1u) + 2u * CRANE_MAX_TABLES + WIRE_ACT_HEAD_SIZE;
    const uint32_t room = FW_TABLE_MAX_BYTES - WIRE_ACT_SIZE - heads;
    assert_int_equal(room % 4u, 0);
    const uint32_t t_all = room / 4u;
    assert_true(t_all < FW_POOL_TAPS);
    for (uint32_t extra = 0; extra < 2u; extra++) {
        img = any_set();
        put16(img + S_HDR + 2u * (CRANE_MAX_TABLES - 1u), (uint16_t)(t_all + extra));
        for (uint32_t i = 1, at = S_HDR + 2u * (CRANE_MAX_TABLES - 1u) + 2u + 4u * (t_all + extra); i < CRANE_MAX_TABLES;
             i++, at += 2u) {
            put16(img + at, 0);
        }
        fw_table_parse(&taps, img);
        assert_int_equal(taps.num_tables, CRANE_MAX_TABLES);
        assert_int_equal(taps.tab[0].num_taps, t_all + extra);
        assert_int_equal(taps.act_axes, extra == 0u ? 1u : 0u);
        free(img);
    }
}

/* A board whose table slot is smaller than a set header reports a stored image's own error
 * (here its layout version), not a length it never claimed. */
static void a_small_slot_reports_the_images_error(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    uint8_t b[2048];
    make_set(b, &s);
    put16(b + 4, 7); /* layout version */
    memcpy(T.flash, b, 40);
    fw_native_port_ram(&T.np, T.flash, 40u, TICK_US);
    fw_device_init(&T.dev, &T.np.port);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_BAD_VERSION);
    /* a set whose fifth table head lies past the 512-byte slot, with a bad layout version: the
     * version is the reason (the length walk has no say in it) */
    tdev_new(&T);
    s.n = 5;
    for (uint32_t i = 0; i < 5u; i++) {
        s.taps[i] = 32;
        for (uint32_t k = 0; k < 32u; k++) {
            s.delay[i][k] = (uint16_t)k;
            s.gain[i][k] = 1024;
        }
        if (i < 4u) {
            s.bp[i] = (uint16_t)(1000u * (i + 1u));
        }
    }
    make_set(b, &s);
    put16(b + 4, 7);
    memcpy(T.flash, b, SLOT);
    tdev_boot(&T);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_BAD_VERSION);
}

/* A set of one table with a rope source: nothing to select (table 0 whatever the length), but
 * the length's faults still stop the crane. */
static void a_one_table_set_with_a_rope_source(void **st)
{
    (void)st;
    tdev_new(&T);
    set_spec_t s = three(1);
    s.n = 1;
    s.robust = 0;
    uint8_t b[2048];
    uint32_t len = make_set(b, &s);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    const uint16_t mm[] = {0, 1000, 2500, 9000, 65535};
    for (unsigned i = 0; i < sizeof mm / sizeof mm[0]; i++) {
        fw_device_rope_length(&T.dev, mm[i]);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_rope_fault(&T.dev), 0);
        assert_int_equal(fw_device_table_index(&T.dev), 0);
    }
    for (int k = 0; k < 50; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_rope_fault(&T.dev), 1);
    assert_int_equal(fw_device_table_index(&T.dev), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(validator_error_codes),
        cmocka_unit_test(stale_bound_matches_the_product),
        cmocka_unit_test(validator_adc_calibration),
        cmocka_unit_test(selection_and_faults),
#if CRANE_AXES >= 3
        cmocka_unit_test(rope_fault_and_swap_cover_every_axis),
        cmocka_unit_test(a_rope_fault_clears_only_when_every_axis_is_released),
#endif
        cmocka_unit_test(telemetry_reports_table_and_fault),
        cmocka_unit_test(adc_source),
        cmocka_unit_test(power_cut_at_every_byte_of_a_set),
        cmocka_unit_test(swap_between_rope_sources),
        cmocka_unit_test(a_fault_ends_with_a_single_table),
        cmocka_unit_test(a_swap_and_a_cleared_fault_select_afresh),
        cmocka_unit_test(a_length_posted_before_a_swap_is_not_the_next_sets),
        cmocka_unit_test(adc_length_is_clamped),
        cmocka_unit_test(boot_selects_afresh),
        cmocka_unit_test(io_samples_carry_no_rope_length),
        cmocka_unit_test(walk_bounds),
        cmocka_unit_test(boot_reports_the_first_slots_reason),
        cmocka_unit_test(parse_reads_only_the_image),
        cmocka_unit_test(parse_of_any_bytes_stays_in_its_buffer),
        cmocka_unit_test(parse_of_any_bytes_at_its_edges),
        cmocka_unit_test(a_small_slot_reports_the_images_error),
        cmocka_unit_test(a_one_table_set_with_a_rope_source),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
