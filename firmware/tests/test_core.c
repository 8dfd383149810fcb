/* test_core.c - CRCs, table validation, the scattered convolution, the gate and its stops. */
#include "fw_test_util.h"

static tdev_t T;

static void crc_known_vectors(void **st)
{
    (void)st;
    const uint8_t v[] = "123456789";
    assert_int_equal(fw_crc32(v, 9), 0xCBF43926u);   /* published check value of CRC-32 */
    assert_int_equal(fw_crc16(v, 9), 0x29B1u);       /* published check value of CRC-16/CCITT-FALSE */
    uint8_t buf[300];
    uint32_t s = 1;
    for (unsigned i = 0; i < sizeof buf; i++) {
        buf[i] = (uint8_t)rnd(&s);
    }
    assert_int_equal(fw_crc32(buf, sizeof buf), ref_crc32(buf, sizeof buf));
}

/* The link timeout's bound (timeout ticks x tick_us <= WIRE_LINK_MAX_TIMEOUT_US) at ticks that do
 * and do not divide it, against the 64-bit product computed here: the validator compares by the
 * quotient (docs/proofs.md), which must give the same answer at every boundary. */
static void link_timeout_bound_matches_the_product(void **st)
{
    (void)st;
    uint8_t b[512];
    uint16_t d[1] = {0}, g[1] = {32768u};
    for (size_t i = 0; i < sizeof BOUND_TICKS_US / sizeof BOUND_TICKS_US[0]; i++) {
        const uint32_t k = BOUND_TICKS_US[i];
        const uint32_t q = k == 0u ? 0u : WIRE_LINK_MAX_TIMEOUT_US / k; /* k = 0: no division */
        const uint32_t cand[] = {0u, 1u, q == 0u ? 0u : q - 1u, q, q + 1u, 65535u};
        for (size_t j = 0; j < sizeof cand / sizeof cand[0]; j++) {
            const uint16_t t = (uint16_t)(cand[j] > 65535u ? 65535u : cand[j]);
            uint32_t len = make_table(b, 1, d, g, 0, 0, t, 1);
            put32(b + 8, k); /* the sample period */
            reseal(b, len);
            const int want = (uint64_t)t * k <= WIRE_LINK_MAX_TIMEOUT_US ? WIRE_ERR_OK : WIRE_ERR_BAD_LINK_TIMEOUT;
            assert_int_equal(fw_table_validate(b, len, k), want);
        }
    }
}

static void table_validation_codes(void **st)
{
    (void)st;
    uint8_t b[200];
    uint16_t d[3] = {0, 10, 20}, g[3] = {8192, 16384, 8192};
    uint32_t len = make_table(b, 3, d, g, 20, 0, 19, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    assert_int_equal(fw_table_validate(b, 23, TICK_US), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_table_validate(b, len - 1, TICK_US), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_table_validate(b, len, 1000), WIRE_ERR_BAD_PERIOD);
    b[len - 1] ^= 1;
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_CRC);
    b[0] ^= 1;
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_MAGIC); /* magic checked before CRC */
    len = make_table(b, 3, d, g, 20, 0, 19, 1);
    put16(b + 4, WIRE_TABLE_LAYOUT_VERSION + 1u), reseal(b, len);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_VERSION);
    len = make_table(b, 3, d, g, 20, 0, 19, 1);
    for (uint16_t f = 1; f <= 3; f++) { /* STOP_IMMEDIATE, NO_DRIVE */
        set_table_flags(b, len, f);
        assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    }
    for (unsigned bit = 2; bit < 16u; bit++) {
        set_table_flags(b, len, (uint16_t)(1u << bit));
        assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_FLAGS);
    }
    uint16_t dz[3] = {0, 10, 10}, d1[3] = {1, 10, 20};
    len = make_table(b, 3, dz, g, 20, 0, 19, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_DELAYS);
    len = make_table(b, 3, d1, g, 20, 0, 19, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_DELAYS);
    /* F holds delays 0 .. ring - 1; the qualify time needs no ring space any more */
    uint16_t dl[3] = {0, 10, CRANE_RING_TICKS - 1};
    len = make_table(b, 3, dl, g, 60000, 0, 19, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    dl[2] = CRANE_RING_TICKS;
    len = make_table(b, 3, dl, g, 0, 0, 19, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_DELAY_TOO_LONG);
    /* link timeout: at most 1 s (200 ticks of 5 ms), and below a nonzero qualify time */
    len = make_table(b, 3, d, g, 0, 0, 200, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    len = make_table(b, 3, d, g, 0, 0, 201, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_LINK_TIMEOUT);
    len = make_table(b, 3, d, g, 0, 0, 65535, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_LINK_TIMEOUT);
    assert_int_equal(fw_table_validate(b, len, 15u), WIRE_ERR_BAD_PERIOD); /* the period first */
    len = make_table(b, 3, d, g, 20, 0, 20, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_LINK_TIMEOUT);
    len = make_table(b, 3, d, g, 20, 0, 0, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    /* the smallest nonzero qualify time: 1 tick needs a link timeout of 0 */
    len = make_table(b, 3, d, g, 1, 0, 1, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_LINK_TIMEOUT);
    len = make_table(b, 3, d, g, 1, 0, 0, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    len = make_table(b, 3, d, g, 201, 0, 200, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    uint16_t gl[3] = {8192, 16384, 8191};
    len = make_table(b, 3, d, gl, 20, 0, 20, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_GAIN_SUM); /* the gains first */
    uint16_t gb[3] = {8192, 16384, 8191};
    len = make_table(b, 3, d, gb, 20, 0, 19, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_BAD_GAIN_SUM);
    len = make_table(b, 0, d, g, 20, 0, 19, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_TOO_MANY_TAPS);
    uint16_t dm[CRANE_MAX_TAPS + 1], gm[CRANE_MAX_TAPS + 1];
    for (unsigned i = 0; i <= CRANE_MAX_TAPS; i++) {
        dm[i] = (uint16_t)i;
        gm[i] = 0;
    }
    gm[0] = 32768;
    len = make_table(b, CRANE_MAX_TAPS, dm, gm, 0, 0, 20, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    len = make_table(b, CRANE_MAX_TAPS + 1, dm, gm, 0, 0, 20, 1);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_TOO_MANY_TAPS);
    assert_int_equal(fw_table_validate(NULL, 0, TICK_US), WIRE_ERR_BAD_LENGTH);
}

static void load(const uint16_t *d, const uint16_t *g, uint32_t n, uint16_t q, uint16_t db, uint16_t to)
{
    uint8_t b[200];
    uint32_t len = make_table(b, n, d, g, q, db, to, fw_device_active_sequence(&T.dev) + 1);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    for (int i = 0; i < 3000 && fw_device_pending(&T.dev); i++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_pending(&T.dev), 0);
}

/* A held input comes out exactly, for every input value, through an uneven 5-tap table. */
static void held_input_is_exact(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t d[5] = {0, 3, 7, 12, 13}, g[5] = {1, 9999, 12345, 7, 10416};
    load(d, g, 5, 0, 0, 200);
    for (int32_t x = -32767; x <= 32767; x += 1) {
        if (x == 0) {
            continue;
        }
        fw_device_joystick(&T.dev, (int16_t)x);
        int16_t y = 0;
        for (int k = 0; k < 14; k++) {
            y = fw_device_tick(&T.dev);
        }
        if (y != x) {
            fail_msg("held %d came out %d", x, y);
        }
    }
}

/* Output equals an independent integer convolution and stays in the input range. */
static void output_is_reference_convolution(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t d[4] = {0, 5, 11, 30}, g[4] = {5000, 11000, 9000, 7768};
    load(d, g, 4, 0, 0, 200);
    static int16_t u[4000];
    uint32_t s = 7;
    for (int n = 0; n < 4000; n++) {
        int32_t v = (int32_t)(rnd(&s) % 65535u) - 32767;
        if (v == 0) {
            v = 1; /* keep one run: qualify 0 accepts everything anyway */
        }
        u[n] = (int16_t)v;
        fw_device_joystick(&T.dev, u[n]);
        int16_t y = fw_device_tick(&T.dev);
        int64_t acc = 0;
        int32_t lo = 32767, hi = -32767;
        for (int i = 0; i < 4; i++) {
            int k = n - d[i];
            int32_t x = k >= 0 ? u[k] : 0;
            acc += (int64_t)g[i] * x;
            lo = x < lo ? x : lo;
            hi = x > hi ? x : hi;
        }
        /* floor((acc + 16384) / 32768) with exact integer floor division */
        int64_t num = acc + 16384;
        int64_t q = num / 32768;
        if (num % 32768 != 0 && num < 0) {
            q -= 1;
        }
        assert_int_equal(y, q);
        assert_true(y >= lo && y <= hi);
    }
}

/* Spurious taps never move the output; a run of Q ticks or more is accepted at its Q-th tick
 * (qualification delays the start by Q - 1 ticks) and its release stops it in the same tick. */
static void spurious_and_qualified(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t d[2] = {0, 8}, g[2] = {16384, 16384};
    load(d, g, 2, 10, 0, 9);
    for (int len = 1; len < 10; len++) {
        for (int k = 0; k < 40; k++) {
            fw_device_joystick(&T.dev, k < len ? 20000 : 0);
            assert_int_equal(fw_device_tick(&T.dev), 0);
            assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
        }
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS), 9);
    /* 15 ticks: accepted at tick 9 (the 10th), released at tick 15, QUALIFY at 15 + 8. */
    for (int run = 10; run <= 15; run += 5) {
        int16_t y[40];
        uint8_t s[40];
        for (int k = 0; k < 40; k++) {
            fw_device_joystick(&T.dev, k < run ? 20000 : 0);
            y[k] = fw_device_tick(&T.dev);
            s[k] = fw_device_state(&T.dev);
        }
        for (int k = 0; k < 40; k++) {
            int32_t a = (k >= 9 && k < run) ? 20000 : 0;
            int32_t b = (k - 8 >= 9 && k - 8 < run) ? 20000 : 0;
            assert_int_equal(y[k], (a + b) / 2);
            uint8_t want = k < 9 ? WIRE_STATE_QUALIFY : k < run ? WIRE_STATE_SHAPE : k < run + 8 ? WIRE_STATE_DRAIN : WIRE_STATE_QUALIFY;
            assert_int_equal(s[k], want);
        }
        assert_int_equal(y[run - 1], 10000); /* only tap 0 of the accepted step so far */
        assert_true(y[run] < y[run - 1]); /* the stop starts in the release tick */
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS), 9);
}

/* A spurious tap during DRAIN leaves the drain untouched. */
static void spurious_during_drain(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t d[2] = {0, 20}, g[2] = {16384, 16384};
    load(d, g, 2, 5, 0, 4);
    int16_t y1[60], y2[60];
    for (int pass = 0; pass < 2; pass++) {
        for (int k = 0; k < 60; k++) {
            int16_t v = k < 10 ? 10000 : 0;
            if (pass == 1 && k >= 20 && k < 24) {
                v = -30000; /* 4 ticks < Q = 5 while draining */
            }
            fw_device_joystick(&T.dev, v);
            (pass ? y2 : y1)[k] = fw_device_tick(&T.dev);
        }
    }
    assert_memory_equal(y1, y2, sizeof y1);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS), 1);
}

/* Radio sample with flags, then one tick; returns the output. */
static int16_t radio_tick(uint16_t seq, int16_t v, uint8_t flags)
{
    uint8_t d[40], x[100];
    uint32_t n = make_rx_flags(d, 1, seq, v, flags);
    feed_radio(&T, x, make_xbee(x, d, n, 2));
    return fw_device_tick(&T.dev);
}

/* Every stop starts in the tick of its event: release, STOP (shaped), enable dropped, link loss
 * (in the tick the timeout expires); STOP under STOP_IMMEDIATE zeroes the output at once and a
 * new move waits until the old parts are dropped. A version 1 payload never drives. */
static void stops_never_wait(void **st)
{
    (void)st;
    uint16_t d[3] = {0, 30, 60}, g[3] = {8192, 16384, 8192};
    for (int ev = 0; ev < 5; ev++) {
        tdev_new(&T);
        uint8_t b[64];
        uint32_t len = make_table(b, 3, d, g, 40, 0, 20, 1);
        if (ev == 4) {
            set_table_flags(b, len, WIRE_TABLE_FLAG_STOP_IMMEDIATE);
        }
        assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
        tdev_pair(&T, 0xFFFFu);
        uint16_t seq = 0;
        int16_t y = 0;
        for (int k = 0; k < 200; k++) { /* accepted at tick 39, held: y = 12000 from tick 99 */
            y = radio_tick(seq++, 12000, JOY_ENABLE);
        }
        assert_int_equal(y, 12000);
        assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_SHAPE);
        int16_t y0;
        if (ev == 0) {
            y0 = radio_tick(seq++, 0, JOY_ENABLE);               /* release */
        } else if (ev == 1 || ev == 4) {
            y0 = radio_tick(seq++, 12000, JOY_ENABLE | JOY_STOP); /* STOP, stick still held */
        } else if (ev == 2) {
            y0 = radio_tick(seq++, 12000, 0);                    /* enable (dead-man) let go */
        } else {
            for (int k = 0; k < 19; k++) {                       /* link loss: no more frames */
                assert_int_equal(fw_device_tick(&T.dev), 12000);
            }
            y0 = fw_device_tick(&T.dev);                         /* the 20th tick: timeout */
            assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_LINK_LOSSES), 1);
        }
        assert_int_equal(fw_device_input(&T.dev), 0);
        if (ev == 4) {
            assert_int_equal(y0, 0); /* immediate */
        } else {
            assert_int_equal(y0, 12000 - 3000); /* the first tap of the shaped stop, same tick */
            assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_DRAIN);
        }
        for (int k = 0; k < 120; k++) {
            int16_t yk = ev == 3 ? fw_device_tick(&T.dev)
                                 : radio_tick(seq++, ev == 0 ? 0 : 12000, ev == 0 ? JOY_ENABLE : ev == 2 ? 0 : JOY_ENABLE | JOY_STOP);
            int32_t want = ev == 4 ? 0 : k + 1 < 30 ? 9000 : k + 1 < 60 ? 3000 : 0;
            assert_int_equal(yk, want);
            if (ev == 4) { /* at a held speed nothing is left in F: at rest at once */
                assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
            }
        }
        assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
        assert_int_equal(fw_device_output(&T.dev), 0);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS), 0);
    }
    /* Immediate stop in mid-ramp, then a new move: it waits for the drop of the old parts. */
    tdev_new(&T);
    uint8_t b[64];
    uint32_t len = make_table(b, 3, d, g, 0, 0, 20, 1);
    set_table_flags(b, len, WIRE_TABLE_FLAG_STOP_IMMEDIATE);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    tdev_pair(&T, 0xFFFFu);
    uint16_t seq = 0;
    for (int k = 0; k < 10; k++) {
        radio_tick(seq++, 20000, JOY_ENABLE);
    }
    assert_int_equal(radio_tick(seq++, 20000, JOY_ENABLE | JOY_STOP), 0);
    for (int k = 1; k <= 70; k++) {
        int16_t yk = radio_tick(seq++, 20000, JOY_ENABLE); /* stick held, STOP let go */
        /* the parts of the old move (due up to tick 0 + 60) are dropped until then; the
         * stick held since tick 11 is accepted at tick 61 (k = 51) */
        assert_int_equal(yk, k < 51 ? 0 : 5000);
    }
    /* A version 1 payload (no enable bit) is dropped: no motion. */
    tdev_new(&T);
    uint8_t dv[40], x[100];
    uint32_t n = make_rx_v1(dv, 1, 20000);
    for (int k = 0; k < 5; k++) {
        feed_radio(&T, x, make_xbee(x, dv, n, 2));
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 5);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 0);
}

/* The output stage saturates: a table whose gains sum above 1.0 (which validation refuses, so
 * it is placed in the parsed table by hand) gives full scale, never a wrapped value. */
static void output_saturates(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t d[2] = {0, 10}, g[2] = {16384, 16384};
    load(d, g, 2, 0, 0, 20);
    fw_taps_t *t = &T.dev.taps[T.dev.active_idx];
    t->gain[0] = 32768;
    t->gain[1] = 32768; /* sum 2.0 */
    T.dev.taps[T.dev.active_idx].flags = 0;
    for (int sgn = 1; sgn >= -1; sgn -= 2) {
        int16_t y = 0;
        for (int k = 0; k < 30; k++) {
            fw_device_joystick(&T.dev, (int16_t)(sgn * 32767));
            y = fw_device_tick(&T.dev);
            assert_true(y != INT16_MIN);
            if (k < 10) {
                assert_int_equal(y, sgn * 32767); /* 1.0 * x already */
            }
        }
        assert_int_equal(y, sgn * 32767); /* 2.0 * x saturated, not wrapped */
        for (int k = 0; k < 30; k++) {
            fw_device_joystick(&T.dev, 0);
            fw_device_tick(&T.dev);
        }
        assert_int_equal(fw_device_output(&T.dev), 0);
    }
}

static void watchdog_and_deadband(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t d[1] = {0}, g[1] = {32768};
    load(d, g, 1, 0, 300, 20);
    fw_device_joystick(&T.dev, 299);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0); /* inside the deadband */
    fw_device_joystick(&T.dev, -300);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), -300);
    fw_device_joystick(&T.dev, 5000);
    for (int k = 0; k < 20; k++) {
        assert_int_equal(fw_device_tick(&T.dev), 5000); /* held 20 ticks = 100 ms */
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_LINK_LOSSES), 0);
    for (int k = 0; k < 50; k++) {
        assert_int_equal(fw_device_tick(&T.dev), 0);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_LINK_LOSSES), 1); /* once per loss */
    fw_device_joystick(&T.dev, 5000);
    assert_int_equal(fw_device_tick(&T.dev), 5000);
    for (int k = 0; k < 50; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_LINK_LOSSES), 2);
}

static uint32_t g_timer;
static uint32_t g_step[8];
static unsigned g_call;
static uint32_t fake_timer(void *ctx)
{
    (void)ctx;
    g_timer += g_step[g_call++ % 8u];
    return g_timer;
}

static void overrun_detection(void **st)
{
    (void)st;
    static fw_device_t dev;
    fw_port_t p;
    memset(&p, 0, sizeof p);
    p.timer_now = fake_timer;
    p.timer_per_tick = 1000;
    p.tick_us = TICK_US;
    fw_device_init(&dev, &p);
    /* calls alternate start, end: on time (start +1000, run 100) */
    for (unsigned i = 0; i < 8; i += 2) {
        g_step[i] = 900;
        g_step[i + 1] = 100;
    }
    g_call = 0;
    for (int k = 0; k < 20; k++) {
        fw_device_tick(&dev);
    }
    assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), 0);
    g_step[3] = 1200; /* one tick runs long (and so the next one starts late) */
    g_call = 0;
    for (int k = 0; k < 4; k++) {
        fw_device_tick(&dev);
    }
    assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(crc_known_vectors),
        cmocka_unit_test(table_validation_codes),
        cmocka_unit_test(link_timeout_bound_matches_the_product),
        cmocka_unit_test(held_input_is_exact),
        cmocka_unit_test(output_is_reference_convolution),
        cmocka_unit_test(spurious_and_qualified),
        cmocka_unit_test(spurious_during_drain),
        cmocka_unit_test(stops_never_wait),
        cmocka_unit_test(output_saturates),
        cmocka_unit_test(watchdog_and_deadband),
        cmocka_unit_test(overrun_detection),
    };
    return cmocka_run_group_tests_name("core", tests, NULL, NULL);
}
