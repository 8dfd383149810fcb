/* test_tick.c - the tick's own structure (issue 16, "The tick near its bound"): the unrolled tap
 * loop for every tap count, against a convolution written independently here. */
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(scatter_every_tap_count),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
