/* test_actuator.c - the output stage's actuator compensation (wire.json table_set.actuator,
 * docs/firmware.md "Actuator compensation"): the validator's bounds (each field one past its
 * bound and at it), the section's length and axes, the ACTUATOR flag refused on a 'TAPS' table;
 * in the tick: the jump past the band with hysteresis, per-side scale, the rate limit, the
 * immediate stop bypassing it, and a set without the section leaving the output unchanged. Sets
 * are written here by an own writer (the header offsets of test_sets.c, the block by hand). */
#include "fw_test_util.h"

#include "../core/src/fw_internal.h" /* fw_table_claimed_len */

static tdev_t T;

/* A set of one table (one tap of 1.0 at delay 0), rope source NONE, qualify 0, with (nblk > 0)
 * the ACTUATOR flag and nblk blocks of 7 u16 each (dp, dn, sp, sn, engage, release, rate). */
typedef struct blk {
    uint16_t dp, dn, sp, sn, on, off, rate;
} blk_t;

static uint32_t make_act_set(uint8_t *buf, uint16_t flags, const blk_t *b, uint32_t nblk, uint16_t claim_axes)
{
    memset(buf, 0, 256);
    put32(buf + 0, 0x54455354u); /* 'TSET' */
    put16(buf + 4, 1);           /* layout */
    put16(buf + 6, 1);           /* one table */
    put32(buf + 8, TICK_US);
    put16(buf + 16, 20);         /* link timeout */
    put16(buf + 18, (uint16_t)(flags | (nblk ? 0x0004u : 0u)));
    put32(buf + 20, 7);          /* sequence */
    uint32_t pos = 44;
    put16(buf + pos, 1);         /* num_taps */
    put16(buf + pos + 2, 0);
    put16(buf + pos + 4, 32768);
    pos += 6;
    if (nblk) {
        put16(buf + pos, claim_axes);
        pos += 2;
        for (uint32_t i = 0; i < nblk; i++) {
            const uint16_t f[7] = {b[i].dp, b[i].dn, b[i].sp, b[i].sn, b[i].on, b[i].off, b[i].rate};
            for (unsigned k = 0; k < 7; k++) {
                put16(buf + pos + 2 * k, f[k]);
            }
            pos += 14;
        }
    }
    put32(buf + pos, ref_crc32(buf, pos));
    return pos + 4;
}

static const blk_t NEUTRAL = {0, 0, 32768, 32768, 1, 0, 0};

static int validate_blk(blk_t b)
{
    uint8_t buf[256];
    uint32_t len = make_act_set(buf, 0, &b, 1, 1);
    return fw_table_validate(buf, len, TICK_US);
}

/* Validate a one-block set of the NEUTRAL block with rate r, the image claiming tick_us and
 * validated at it. */
static int validate_rate_at(uint16_t r, uint32_t tick_us)
{
    uint8_t buf[256];
    blk_t b = NEUTRAL;
    b.rate = r;
    uint32_t len = make_act_set(buf, 0, &b, 1, 1);
    put32(buf + 8, tick_us);
    reseal(buf, len);
    return fw_table_validate(buf, len, tick_us);
}

static void test_validator_bounds(void **state)
{
    (void)state;
    blk_t b = NEUTRAL;
    assert_int_equal(validate_blk(b), WIRE_ERR_OK);
    {
        /* the order: the blocks are checked after the length and the CRC (set_walk's second
         * pass), so a bad block behind a stale CRC reports the CRC, and the claimed length is the
         * walk's alone */
        uint8_t buf[256];
        blk_t bad = NEUTRAL;
        bad.on = 0;
        const uint32_t len = make_act_set(buf, 0, &bad, 1, 1);
        assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_ACTUATOR);
        assert_int_equal(fw_table_claimed_len(buf, len), len);
        buf[len - 1u] ^= 1u;
        assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_CRC);
    }
    b.dp = WIRE_ACT_DEADBAND_MAX_Q15;
    assert_int_equal(validate_blk(b), WIRE_ERR_OK);
    b.dp++;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b = NEUTRAL;
    b.dn = WIRE_ACT_DEADBAND_MAX_Q15 + 1u;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b = NEUTRAL;
    b.sp = WIRE_ACT_SCALE_MIN_Q15;
    b.sn = WIRE_ACT_SCALE_MAX_Q15;
    assert_int_equal(validate_blk(b), WIRE_ERR_OK);
    b.sp = WIRE_ACT_SCALE_MIN_Q15 - 1u;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b.sp = WIRE_ACT_SCALE_MAX_Q15 + 1u;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b = NEUTRAL;
    b.sn = WIRE_ACT_SCALE_MIN_Q15 - 1u;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b.sn = WIRE_ACT_SCALE_MAX_Q15 + 1u;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b = NEUTRAL;
    b.on = 0;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b.on = WIRE_ACT_ENGAGE_MAX_Q15;
    b.off = WIRE_ACT_ENGAGE_MAX_Q15 - 1u;
    assert_int_equal(validate_blk(b), WIRE_ERR_OK);
    b.off = WIRE_ACT_ENGAGE_MAX_Q15; /* release not below engage */
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b.on = WIRE_ACT_ENGAGE_MAX_Q15 + 1u;
    b.off = 0;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    /* the rate: 0 (none) or full scale within max_full_travel_us */
    const uint32_t ticks = WIRE_ACT_MAX_FULL_TRAVEL_US / TICK_US;
    const uint16_t min_rate = (uint16_t)((32767u + ticks - 1u) / ticks);
    b = NEUTRAL;
    b.rate = min_rate;
    assert_int_equal(validate_blk(b), WIRE_ERR_OK);
    b.rate = (uint16_t)(min_rate - 1u);
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b.rate = 1u;
    assert_int_equal(validate_blk(b), WIRE_ERR_BAD_ACTUATOR);
    b.rate = 65535u;
    assert_int_equal(validate_blk(b), WIRE_ERR_OK);
    /* the bound exactly: at a 3937 us tick, 127 ticks fit max_full_travel_us; 258 x 127 = 32766 is
     * one count short of full scale (refused), 259 x 127 crosses it (accepted) */
    assert_int_equal(WIRE_ACT_MAX_FULL_TRAVEL_US / 3937u, 127u);
    assert_int_equal(validate_rate_at(258u, 3937u), WIRE_ERR_BAD_ACTUATOR);
    assert_int_equal(validate_rate_at(259u, 3937u), WIRE_ERR_OK);
    /* the bound met with equality: at a 2300 us tick 217 ticks fit max_full_travel_us, and
     * 151 x 217 = 32767 is full scale exactly (accepted: "rate x ticks >= 32767"); 150 x 217 is not */
    assert_int_equal(WIRE_ACT_MAX_FULL_TRAVEL_US / 2300u, 217u);
    assert_int_equal(151u * 217u, 32767u);
    assert_int_equal(validate_rate_at(150u, 2300u), WIRE_ERR_BAD_ACTUATOR);
    assert_int_equal(validate_rate_at(151u, 2300u), WIRE_ERR_OK);
    /* a tick of 0 us (an image claiming it, validated at it): no division, every rate refused, none
     * needed */
    assert_int_equal(validate_rate_at(65535u, 0u), WIRE_ERR_BAD_ACTUATOR);
    assert_int_equal(validate_rate_at(0u, 0u), WIRE_ERR_OK);
}

/* The rate bound (rate x whole ticks in WIRE_ACT_MAX_FULL_TRAVEL_US >= 32767, or rate 0) against the
 * 64-bit product computed here, at rates around each tick's boundary: the validator compares by
 * the quotient (docs/proofs.md), which must give the same answer everywhere. */
static void test_rate_bound_matches_the_product(void **state)
{
    (void)state;
    static const uint32_t ticks[] = {0u, 1u, 7u, 997u, 2300u, 3937u, 4999u, 5000u, 10007u, 123457u};
    unsigned compared = 0;
    for (size_t i = 0; i < sizeof ticks / sizeof ticks[0]; i++) {
        const uint32_t k = ticks[i];
        if (validate_rate_at(0u, k) != WIRE_ERR_OK) {
            continue; /* another check refuses the set at this tick */
        }
        const uint64_t t = k != 0u ? WIRE_ACT_MAX_FULL_TRAVEL_US / k : 0u;
        const uint32_t edge = t != 0u ? (uint32_t)((32767u + t - 1u) / t) : 65535u; /* smallest rate */
        const uint32_t cand[] = {1u, edge > 1u ? edge - 1u : 1u, edge, edge + 1u, 65535u};
        for (size_t j = 0; j < sizeof cand / sizeof cand[0]; j++) {
            const uint16_t r = (uint16_t)(cand[j] > 65535u ? 65535u : cand[j]);
            const int want = (uint64_t)r * t >= 32767u ? WIRE_ERR_OK : WIRE_ERR_BAD_ACTUATOR;
            assert_int_equal(validate_rate_at(r, k), want);
            compared++;
        }
    }
    assert_true(compared >= 40u); /* at least 8 of the ticks were compared */
}

static void test_section_length_and_axes(void **state)
{
    (void)state;
    uint8_t buf[256];
    blk_t b[CRANE_AXES + 1];
    for (unsigned i = 0; i <= CRANE_AXES; i++) {
        b[i] = NEUTRAL;
    }
    uint32_t len = make_act_set(buf, 0, b, CRANE_AXES, CRANE_AXES);
    assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_OK);
    len = make_act_set(buf, 0, b, CRANE_AXES + 1u, CRANE_AXES + 1u);
    assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_ACTUATOR);
    len = make_act_set(buf, 0, b, 1, 0); /* num_axes 0 */
    assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_ACTUATOR);
    assert_int_equal(fw_table_claimed_len(buf, len), 0u); /* no length claimed: boot reports the reason */
    len = make_act_set(buf, 0, b, CRANE_AXES + 1u, CRANE_AXES + 1u);
    assert_int_equal(fw_table_claimed_len(buf, len), 0u);
    len = make_act_set(buf, 0, b, CRANE_AXES, CRANE_AXES);
    assert_int_equal(fw_table_claimed_len(buf, len), len);
    /* every block is checked, not only the first: one bad field in the last axis's block (and in
     * each axis's in turn) refuses the set */
    for (unsigned ax = 0; ax < CRANE_AXES; ax++) {
        b[ax].on = 0u;
        len = make_act_set(buf, 0, b, CRANE_AXES, CRANE_AXES);
        assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_ACTUATOR);
        b[ax] = NEUTRAL;
        b[ax].rate = 1u;
        len = make_act_set(buf, 0, b, CRANE_AXES, CRANE_AXES);
        assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_ACTUATOR);
        b[ax] = NEUTRAL;
    }
    /* an image that ends exactly where the head ends: the head is inside it and is read, so a
     * num_axes of 0 is reported as such (BAD_ACTUATOR), one of 1 as the missing block (BAD_LENGTH) */
    len = make_act_set(buf, 0, b, 1, 0);
    assert_int_equal(fw_table_validate(buf, 44u + 6u + 2u, TICK_US), WIRE_ERR_BAD_ACTUATOR);
    len = make_act_set(buf, 0, b, 1, 1);
    assert_int_equal(fw_table_validate(buf, 44u + 6u + 2u, TICK_US), WIRE_ERR_BAD_LENGTH);
    len = make_act_set(buf, 0, b, 1, 2); /* claims two blocks, holds one */
    assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_LENGTH);
    /* the flag with no room for the head: the image ends one byte into it */
    len = make_act_set(buf, 0, b, 0, 0);
    put16(buf + 18, 0x0004u);
    reseal(buf, len);
    assert_int_equal(fw_table_validate(buf, 51u, TICK_US), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_table_claimed_len(buf, 51u), 0u);
    /* with the CRC read as the head: its num_axes is not 1 .. CRANE_AXES, or the length is wrong */
    assert_int_not_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_OK);
    /* a 'TAPS' table may not carry the flag */
    const uint16_t d[1] = {0}, g[1] = {32768};
    len = make_table(buf, 1, d, g, 0, 0, 20, 1);
    set_table_flags(buf, len, 0x0004u);
    assert_int_equal(fw_table_validate(buf, len, TICK_US), WIRE_ERR_BAD_FLAGS);
}

static void load_blk(blk_t b, uint16_t flags)
{
    uint8_t buf[256];
    tdev_new(&T);
    uint32_t len = make_act_set(buf, flags, &b, 1, 1);
    assert_int_equal(load_via_protocol(&T, buf, len), 0);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_pending(&T.dev), 0);
}

static int16_t step(int16_t x)
{
    fw_device_joystick(&T.dev, x);
    return fw_device_tick(&T.dev);
}

static void test_jump_hysteresis_and_scale(void **state)
{
    (void)state;
    const blk_t b = {4000, 2000, 16384, 49152, 200, 50, 0}; /* scale 0.5 positive, 1.5 negative */
    load_blk(b, 0);
    assert_int_equal(step(0), 0);
    assert_int_equal(step(199), 100);        /* round(199 / 2) = 99.5 -> 100 (half up), not engaged */
    assert_int_equal(step(200), 4100);       /* engaged: D + 100 */
    assert_int_equal(step(51), 4026);        /* still engaged: round(25.5) = 26 */
    assert_int_equal(step(50), 25);          /* released at release */
    assert_int_equal(step(199), 100);        /* not engaged again below engage */
    assert_int_equal(step(-200), -2300);     /* the other side: -(2000 + 300) */
    assert_int_equal(step(200), 4100);       /* a sign change engages the new side at engage */
    assert_int_equal(step(-100), -150);      /* a sign change below engage: not engaged */
    assert_int_equal(step(32767), 20384);    /* 4000 + round(32767 / 2) */
    assert_int_equal(step(-32767), -32767);  /* 2000 + 49151 saturates at full scale */
    assert_int_equal(fw_device_axis_command(&T.dev, 0), -32767);
    assert_int_equal(step(0), 0);            /* zero in, zero out, the same tick */
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
    /* a zero releases the jump: engaged at 200, then 0, then 150 (above release, below engage)
     * is not engaged */
    assert_int_equal(step(200), 4100);
    assert_int_equal(step(0), 0);
    assert_int_equal(step(150), 75);
    assert_int_equal(step(0), 0);
}

/* The saturation's boundary: a dead band of 1 on a scale of 1.0 takes full input to m = 32767 + 1 =
 * 32768 exactly, one past full scale (the int16 the output is stored in would read it as -32768,
 * full reverse): it must come out as +-32767, and 32767 itself unchanged. */
static void test_saturation_one_past_full_scale(void **state)
{
    (void)state;
    const blk_t b = {1, 1, 32768, 32768, 1, 0, 0};
    load_blk(b, 0);
    assert_int_equal(step(32767), 32767);    /* 32767 + 1 = 32768 -> 32767 */
    assert_int_equal(step(32766), 32767);    /* 32766 + 1 = 32767: at full scale, unchanged */
    assert_int_equal(step(-32767), -32767);  /* -(32767 + 1) -> -32767 */
    assert_int_equal(fw_device_axis_command(&T.dev, 0), -32767);
    assert_int_equal(step(0), 0);
}

static void test_rate_limit_and_stops(void **state)
{
    (void)state;
    const blk_t b = {3000, 3000, 32768, 32768, 10, 0, 1000};
    load_blk(b, 0);
    int16_t prev = 0;
    for (int k = 0; k < 40; k++) {
        int16_t y = step(30000);
        assert_true(y - prev <= 1000 && y - prev >= 0);
        prev = y;
    }
    assert_int_equal(prev, 32767);           /* 3000 + 30000 saturated */
    /* release: the command is 0 at once, the output follows at the rate, state DRAIN until 0 */
    assert_int_equal(step(0), 31767);
    assert_int_equal(fw_device_axis_command(&T.dev, 0), 0);
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_DRAIN);
    int ticks = 1;
    while (fw_device_output(&T.dev) != 0) {
        step(0);
        ticks++;
    }
    assert_int_equal(ticks, 33);                 /* ceil(32767 / 1000) */
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);

    /* STOP under STOP_IMMEDIATE: zero in the same tick, the rate limit bypassed */
    load_blk(b, WIRE_TABLE_FLAG_STOP_IMMEDIATE);
    tdev_pair(&T, 0xFFFFu);
    uint8_t d[64], x[160];
    for (uint16_t k = 0; k < 40; k++) {
        uint32_t n = make_rx_flags(d, 1, k, 30000, JOY_ENABLE);
        feed_radio(&T, x, make_xbee(x, d, n, T.dev.xbee.api_mode));
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_output(&T.dev), 32767);
    uint32_t n = make_rx_flags(d, 1, 40, 30000, JOY_ENABLE | JOY_STOP);
    feed_radio(&T, x, make_xbee(x, d, n, T.dev.xbee.api_mode));
    assert_int_equal(fw_device_tick(&T.dev), 0);
    assert_int_equal(fw_device_output(&T.dev), 0);
}

static void test_no_section_passes_the_command(void **state)
{
    (void)state;
    assert_int_equal(fw_device_axis_command(NULL, 0), 0); /* read-outs of nothing are 0 */
    tdev_new(&T);
    assert_int_equal(fw_device_axis_command(&T.dev, CRANE_AXES), 0);
    uint8_t buf[256];
    tdev_new(&T);
    uint32_t len = make_act_set(buf, 0, NULL, 0, 0);
    assert_int_equal(load_via_protocol(&T, buf, len), 0);
    fw_device_tick(&T.dev);
    const int16_t xs[] = {1, -1, 300, 32767, -32767, 0};
    for (unsigned i = 0; i < sizeof xs / sizeof xs[0]; i++) {
        assert_int_equal(step(xs[i]), xs[i]);
        assert_int_equal(fw_device_axis_command(&T.dev, 0), xs[i]);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_validator_bounds),
        cmocka_unit_test(test_rate_bound_matches_the_product),
        cmocka_unit_test(test_section_length_and_axes),
        cmocka_unit_test(test_jump_hysteresis_and_scale),
        cmocka_unit_test(test_saturation_one_past_full_scale),
        cmocka_unit_test(test_rate_limit_and_stops),
        cmocka_unit_test(test_no_section_passes_the_command),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
