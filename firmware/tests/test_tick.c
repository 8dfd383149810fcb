/* test_tick.c - the tick's own structure (issue 16, "The tick near its bound"): the unrolled tap
 * loop for every tap count, against a convolution written independently here; the port's clock
 * read from a counter register (fw_port_t.timer_counter) instead of timer_now; the at-rest and
 * idle tests that read several axis fields at once (every field counts); the out-of-line phases
 * (a swap, telemetry) reached from the common tick. */
#include "fw_test_util.h"

static tdev_t T;

static void load(const uint16_t *d, const uint16_t *g, uint32_t n, uint16_t q, uint16_t to)
{
    uint8_t b[WIRE_TABLE_HEADER_SIZE + 4u * CRANE_MAX_TAPS + 4u];
    uint32_t len = make_table(b, n, d, g, q, 0, to, fw_device_active_sequence(&T.dev) + 1u);
    assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
    for (int i = 0; i < 5000 && fw_device_pending(&T.dev); i++) {
        fw_device_joystick(&T.dev, 0);
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_pending(&T.dev), 0);
}

/* floor((acc + 2^14) / 2^15), saturated to +-32767: the output stage's rounding, by division. */
static int16_t ref_round(int64_t acc)
{
    int64_t num = acc + 16384;
    int64_t q = num / 32768;
    if (num % 32768 != 0 && num < 0) {
        q -= 1;
    }
    return (int16_t)(q > 32767 ? 32767 : q < -32767 ? -32767 : q);
}

/* Every tap count 1 .. CRANE_MAX_TAPS (each residue of the four-tap passes, and the loop with and
 * without a first partial pass): random strictly increasing delays and gains summing to 1.0, a
 * random input with changes, holds and returns to zero (qualify 0: every nonzero run is
 * accepted at once, a zero ends it), and the output equals sum_k g_k x(n - d_k) rounded, tick
 * by tick, through the ring's wrap (more ticks than the ring holds). */
static void scatter_every_tap_count(void **st)
{
    (void)st;
    uint32_t s = 12345u;
    static int16_t u[CRANE_RING_TICKS + 700];
    const int ticks = (int)(sizeof u / sizeof u[0]);
    for (uint32_t n = 1; n <= CRANE_MAX_TAPS; n++) {
        tdev_new(&T);
        uint16_t d[CRANE_MAX_TAPS], g[CRANE_MAX_TAPS];
        uint32_t left = 32768u, at = 0u;
        for (uint32_t k = 0; k < n; k++) {
            d[k] = (uint16_t)at;
            at += 1u + rnd(&s) % 9u;
            g[k] = (uint16_t)(k + 1u == n ? left : rnd(&s) % (left / (n - k) + 1u));
            left -= g[k];
        }
        load(d, g, n, 0, 200);
        int16_t x = 0;
        for (int t = 0; t < ticks; t++) {
            uint32_t r = rnd(&s) % 16u;
            if (r < 3u) {
                x = 0;
            } else if (r < 9u) {
                x = (int16_t)((int32_t)(rnd(&s) % 65535u) - 32767);
            } /* else held */
            u[t] = x;
            fw_device_joystick(&T.dev, x);
            int16_t y = fw_device_tick(&T.dev);
            int64_t acc = 0;
            for (uint32_t k = 0; k < n; k++) {
                acc += t >= d[k] ? (int64_t)g[k] * u[t - d[k]] : 0;
            }
            if (y != ref_round(acc)) {
                fail_msg("%u taps, tick %d: output %d, reference %d", (unsigned)n, t, y, ref_round(acc));
            }
        }
    }
}

/* timer_counter: the tick reads the counter at its start and at its end (the DAC write comes in
 * between, so the fake DAC moves the counter to the tick's end time) and never calls timer_now;
 * the overrun limits are those of timer_now's (test_edges.c overrun_limits: start at most
 * per + per/8 after the previous start, run at most per, one overrun a tick, across the wrap). */
static volatile uint32_t g_counter;
static uint32_t g_end_time;
static unsigned g_timer_now_calls;
static uint32_t forbidden_timer_now(void *ctx)
{
    (void)ctx;
    g_timer_now_calls++;
    return 0u;
}
static void dac_moves_counter(void *ctx, int16_t v)
{
    (void)ctx;
    (void)v;
    g_counter = g_end_time;
}

static void timer_counter_is_read_not_called(void **st)
{
    (void)st;
    static fw_device_t dev;
    fw_port_t p;
    memset(&p, 0, sizeof p);
    p.timer_now = forbidden_timer_now;
    p.timer_counter = &g_counter;
    p.timer_per_tick = 1000;
    p.tick_us = TICK_US;
    p.dac_write = dac_moves_counter;
    fw_device_init(&dev, &p);
    const uint32_t b = 0xFFFFF000u;
    const uint32_t script[][3] = {
        {b + 0, b + 1000, 0}, {b + 1125, b + 2125, 0}, {b + 2251, b + 2300, 1}, {b + 3376, b + 4377, 2},
        {b + 4502, b + 5503, 3}, {b + 5502, b + 5600, 3}, {b + 6627, b + 7627, 3},
    };
    g_timer_now_calls = 0;
    for (unsigned k = 0; k < sizeof script / sizeof script[0]; k++) {
        g_counter = script[k][0];
        g_end_time = script[k][1];
        fw_device_tick(&dev);
        assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), script[k][2]);
    }
    assert_int_equal(g_timer_now_calls, 0u);
    /* a counter alone (no timer_now) is a timer too; timer_per_tick 0 still disables the check */
    p.timer_now = NULL;
    fw_device_init(&dev, &p);
    g_counter = 10u;
    g_end_time = 1011u; /* runs per + 1 */
    fw_device_tick(&dev);
    assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), 1u);
    p.timer_per_tick = 0;
    fw_device_init(&dev, &p);
    fw_device_tick(&dev);
    assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), 0u);
}

/* White-box: one field of an axis at rest made nonzero, on each axis in turn, so that exactly that
 * field tells the tick the axis is not at rest (fw_device.c axis_at_rest reads run_len, accepted,
 * drain_left, discard_left at once, then y_acc): the tick must run the axis's phases, as their
 * observable effect shows, and leave the other axes at rest. */
static void every_field_keeps_an_axis_out_of_rest(void **st)
{
    (void)st;
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        for (unsigned f = 0; f < 5u; f++) {
            tdev_new(&T);
            const uint16_t d[2] = {0, 6}, g[2] = {16384, 16384};
            load(d, g, 2, 3, 2);
            fw_device_tick(&T.dev);
            fw_axis_t *ax = &T.dev.axis[k];
            const uint32_t spurious = fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS);
            switch (f) {
            case 0u: ax->run_len = 1u; break;          /* a run of one tick, not accepted */
            case 1u: ax->accepted = 1000; break;       /* a held speed, no part due */
            case 2u: ax->drain_left = 3u; break;       /* parts may be due */
            case 3u: ax->discard_left = 3u; break;     /* parts being dropped */
            default: ax->y_acc = 5000 * 32768; break;  /* an output */
            }
            fw_device_tick(&T.dev); /* no sample: every axis reads 0 */
            const uint8_t st_k = fw_device_axis_state(&T.dev, k);
            switch (f) {
            case 0u: /* the run ends: spurious */
                assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS), spurious + 1u);
                assert_int_equal(ax->run_len, 0u);
                break;
            case 1u: /* released: the stop's tap-0 part is delivered now, tap 1's is due */
                assert_int_equal(ax->accepted, 0);
                assert_int_equal(st_k, WIRE_STATE_DRAIN);
                assert_int_equal(ax->drain_left, 6u);
                break;
            case 2u:
                assert_int_equal(ax->drain_left, 2u);
                assert_int_equal(st_k, WIRE_STATE_DRAIN);
                break;
            case 3u:
                assert_int_equal(ax->discard_left, 2u);
                assert_int_equal(st_k, WIRE_STATE_DRAIN);
                break;
            default:
                assert_int_equal(fw_device_axis_output(&T.dev, k), 5000);
                break;
            }
            for (unsigned i = 0; i < CRANE_AXES; i++) {
                if (i != k) {
                    assert_int_equal(fw_device_axis_state(&T.dev, i), WIRE_STATE_QUALIFY);
                    assert_int_equal(fw_device_axis_output(&T.dev, i), 0);
                }
            }
        }
    }
}

/* A committed table waits for a tick with no part due on any axis: drain_left or discard_left of
 * any one axis holds it (fw_device.c axis_idle reads the two at once), for exactly as many ticks. */
static void swap_waits_for_every_axis(void **st)
{
    (void)st;
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        for (unsigned f = 0; f < 2u; f++) {
            tdev_new(&T);
            const uint16_t d[1] = {0}, g[1] = {32768};
            load(d, g, 1, 0, 20);
            uint8_t b[64];
            const uint32_t len = make_table(b, 1, d, g, 0, 0, 20, fw_device_active_sequence(&T.dev) + 1u);
            const uint32_t seq = fw_device_active_sequence(&T.dev) + 1u;
            assert_int_equal(load_via_protocol(&T, b, len), WIRE_ERR_OK);
            assert_int_equal(fw_device_pending(&T.dev), 1);
            if (f == 0u) {
                T.dev.axis[k].drain_left = 3u;
            } else {
                T.dev.axis[k].discard_left = 3u;
            }
            for (int n = 0; n < 3; n++) {
                fw_device_tick(&T.dev);
                assert_int_equal(fw_device_pending(&T.dev), 1);
            }
            fw_device_tick(&T.dev);
            assert_int_equal(fw_device_pending(&T.dev), 0);
            assert_int_equal(fw_device_active_sequence(&T.dev), seq);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(scatter_every_tap_count),
        cmocka_unit_test(timer_counter_is_read_not_called),
        cmocka_unit_test(every_field_keeps_an_axis_out_of_rest),
        cmocka_unit_test(swap_waits_for_every_axis),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
