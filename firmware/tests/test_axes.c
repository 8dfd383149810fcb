/* test_axes.c - several shaped axes (docs/firmware.md "Axes"): each axis is the one-axis net of
 * its own input (checked against a device driven on axis 0 alone), a sample carries all axes,
 * stops and the link watchdog act on every axis in the same tick, an unshaped axis passes its
 * accepted input through, the radio payload and the JOYSTICK command with their axes checked,
 * per-axis telemetry and outputs, and the mailbox never yields half a sample. */
#include "fw_test_util.h"

static tdev_t T, R;

#if CRANE_AXES < 3
#error "test_axes.c is written for a build of at least three axes (wire.json build.axes)"
#endif

/* A 3-tap table (qualify q, link timeout 20 ticks: below a nonzero q) into force on t. */
static void load3(tdev_t *t, uint16_t q)
{
    uint8_t b[64];
    const uint16_t d[3] = {0, 7, 19}, g[3] = {9000, 16000, 7768};
    uint32_t len = make_table(b, 3, d, g, q, 0, 20, 1);
    assert_int_equal(load_via_protocol(t, b, len), 0);
    fw_device_tick(&t->dev);
    assert_int_equal(fw_device_pending(&t->dev), 0);
}

/* The input of axis k at tick n of the independence test: different runs per axis, a short one
 * (spurious) among them, reversals, releases. */
static int16_t input_of(unsigned k, int n)
{
    switch (k) {
    case 0:
        return (int16_t)(n < 60 ? 12000 : n < 90 ? -5000 : 0);
    case 1:
        return (int16_t)(n < 10 ? 0 : n < 14 ? 30000 : n < 40 ? 0 : n < 120 ? 250 * (n - 40) : 0);
    default:
        return (int16_t)(n % 37 < 25 ? -20000 + 400 * (n % 37) : 0);
    }
}

/* Each axis computes exactly what axis 0 computes alone from the same input sequence: the axes
 * share the table and the flags, nothing else. */
static void each_axis_is_the_one_axis_net_of_its_input(void **st)
{
    (void)st;
    int16_t y[CRANE_AXES][200];
    uint8_t s[CRANE_AXES][200];
    tdev_new(&T);
    load3(&T, 25);
    for (int n = 0; n < 200; n++) {
        int16_t v[CRANE_AXES] = {0};
        for (unsigned k = 0; k < 3; k++) {
            v[k] = input_of(k, n);
        }
        assert_int_equal(fw_device_joystick_axes(&T.dev, v, CRANE_AXES), WIRE_ERR_OK);
        const int16_t y0 = fw_device_tick(&T.dev);
        assert_int_equal(y0, fw_device_axis_output(&T.dev, 0));
        for (unsigned k = 0; k < CRANE_AXES; k++) {
            y[k][n] = fw_device_axis_output(&T.dev, k);
            s[k][n] = fw_device_axis_state(&T.dev, k);
        }
    }
    uint32_t spurious = fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS);
    uint32_t alone = 0;
    for (unsigned k = 0; k < 3; k++) {
        tdev_new(&R);
        load3(&R, 25);
        int moved = 0;
        for (int n = 0; n < 200; n++) {
            fw_device_joystick(&R.dev, input_of(k, n));
            int16_t yr = fw_device_tick(&R.dev);
            assert_int_equal(y[k][n], yr);
            assert_int_equal(s[k][n], fw_device_state(&R.dev));
            moved |= yr != 0;
        }
        assert_true(moved);
        alone += fw_device_counter(&R.dev, FW_COUNTER_SPURIOUS);
    }
    assert_int_equal(spurious, alone); /* axis 1's 4-tick run: spurious on its own axis only */
    assert_int_equal(alone, 1);
}

/* A held input comes out exactly on every axis, each its own value; the device state is the most
 * active axis's. */
static void held_inputs_come_out_exactly_on_every_axis(void **st)
{
    (void)st;
    tdev_new(&T);
    load3(&T, 0);
    const int16_t v[3] = {32767, -32767, 1};
    for (int n = 0; n < 30; n++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
    }
    for (unsigned k = 0; k < 3; k++) {
        assert_int_equal(fw_device_axis_output(&T.dev, k), v[k]);
        assert_int_equal(fw_device_axis_input(&T.dev, k), v[k]);
        assert_int_equal(fw_device_axis_state(&T.dev, k), WIRE_STATE_SHAPE);
    }
    /* only axis 2 released: it drains while the others shape; the device reports SHAPE */
    const int16_t w[3] = {32767, -32767, 0};
    fw_device_joystick_axes(&T.dev, w, 3);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_state(&T.dev, 2), WIRE_STATE_DRAIN);
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_SHAPE);
    /* all released: DRAIN until the last delay, then QUALIFY with every output 0 */
    fw_device_joystick_axes(&T.dev, (const int16_t[3]){0, 0, 0}, 3);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_DRAIN);
    for (int n = 0; n < 20; n++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        assert_int_equal(fw_device_axis_output(&T.dev, k), 0);
    }
}

/* RX64 frame data (source TEST_REMOTE64, as make_rx_sess writes it) around a version 2 payload
 * whose axes field says `axes` and which carries `nvals` values (they may disagree: a bad
 * payload), written out by hand; returns its length. */
static uint32_t make_rx_axes(uint8_t *d, uint16_t seq, uint8_t flags, uint8_t axes, uint32_t nvals,
                             const int16_t *values)
{
    uint32_t o = 0;
    d[o++] = 0x80;
    for (int i = 0; i < 8; i++) {
        d[o++] = (uint8_t)(0x10 + i);
    }
    d[o++] = 0x28; /* rssi */
    d[o++] = 0x00; /* options */
    uint8_t *p = d + o;
    p[0] = 0x4A;
    p[1] = 2;
    put16(p + 2, TEST_SESSION);
    put16(p + 4, seq);
    p[6] = flags;
    p[7] = axes;
    for (uint32_t k = 0; k < nvals; k++) {
        put16(p + 8 + 2 * k, (uint16_t)values[k]);
    }
    const uint32_t plen = 8u + 2u * nvals + 1u;
    uint8_t c = 0;
    for (uint32_t i = 1; i + 1 < plen; i++) {
        c ^= p[i];
    }
    p[plen - 1] = c;
    return o + plen;
}

/* STOP, enable dropped and the link timeout stop every axis in the tick of the event; a sample
 * of fewer axes zeroes the axes it does not carry (a release of those axes). */
static void stops_and_link_loss_stop_every_axis_at_once(void **st)
{
    (void)st;
    for (int ev = 0; ev < 4; ev++) {
        tdev_new(&T);
        load3(&T, 0);
        tdev_pair(&T, 100);
        uint8_t d[64], x[160];
        uint16_t seq = 101;
        const int16_t vals[3] = {10000, -20000, 3000};
        for (int n = 0; n < 25; n++) {
            uint8_t flags = JOY_ENABLE;
            uint8_t axes = 3;
            if (n == 24 && ev == 0) {
                flags = JOY_ENABLE | JOY_STOP;
            } else if (n == 24 && ev == 1) {
                flags = 0;
            } else if (n == 24 && ev == 3) {
                axes = 1;
            }
            const uint32_t len = make_rx_axes(d, seq++, flags, axes, axes, vals);
            if (!(n == 24 && ev == 2)) { /* ev 2: the remote goes silent */
                feed_radio(&T, x, make_xbee(x, d, len, 2));
            }
            fw_device_tick(&T.dev);
        }
        if (ev == 2) {
            for (int n = 0; n < 19; n++) {
                fw_device_tick(&T.dev); /* 20 ticks of silence: the timeout expires in the last */
            }
            assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_LINK_LOSSES), 1);
        }
        const int16_t before[3] = {10000, -20000, 3000};
        for (unsigned k = 0; k < 3; k++) {
            int released = ev != 3 || k > 0;
            assert_int_equal(fw_device_axis_input(&T.dev, k), released ? 0 : before[k]);
            assert_int_equal(fw_device_axis_state(&T.dev, k), released ? WIRE_STATE_DRAIN : WIRE_STATE_SHAPE);
        }
    }
}

/* A port's own rings (fw_port_t.rings, as the LPC1768 places them in its AHB SRAM): the device
 * uses them, not its embedded ones, and init clears them whatever they held; a port without them
 * gets the device's own. A JOYSTICK of INT16_MIN on any axis is refused. */
static int32_t ext_ring[CRANE_AXES][CRANE_RING_TICKS];

static void a_ports_own_rings_are_used_and_cleared(void **st)
{
    (void)st;
    memset(&T, 0, sizeof T);
    memset(T.flash, 0xFF, sizeof T.flash);
    fw_native_port_ram(&T.np, T.flash, SLOT, TICK_US);
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        for (unsigned i = 0; i < CRANE_RING_TICKS; i++) {
            ext_ring[k][i] = 0x5A5A5A5A; /* what a RAM holds at power-up */
        }
        T.np.port.rings[k] = ext_ring[k];
    }
    fw_device_init(&T.dev, &T.np.port);
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        assert_ptr_equal(T.dev.axis[k].fut, ext_ring[k]);
        for (unsigned i = 0; i < CRANE_RING_TICKS; i++) {
            assert_int_equal(ext_ring[k][i], 0);
        }
    }
    load3(&T, 0);
    const int16_t v[3] = {0, 20000, 0};
    for (int n = 0; n < 3; n++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
    }
    int written = 0;
    for (unsigned i = 0; i < CRANE_RING_TICKS; i++) {
        written |= ext_ring[1][i] != 0; /* the parts still due (delays 7 and 19) are in the port's ring */
    }
    assert_true(written);
    for (int n = 0; n < 30; n++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_axis_output(&T.dev, 1), 20000);
    tdev_new(&R); /* no port rings: the device's own */
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        assert_ptr_equal(R.dev.axis[k].fut, R.dev.ring[k]);
    }
    for (unsigned k = 0; k < 3; k++) {
        int16_t bad[3] = {100, 100, 100};
        bad[k] = INT16_MIN;
        assert_int_equal(fw_device_joystick_axes(&R.dev, bad, 3), WIRE_ERR_BAD_REQUEST);
    }
}

/* STATUS's state is the most active axis's (SHAPE over DRAIN over QUALIFY), whichever axis it
 * is; the per-axis read-outs answer 0 for an axis the build lacks or no device. */
static void the_device_state_is_the_most_active_axis_and_readouts_are_bounded(void **st)
{
    (void)st;
    tdev_new(&T);
    load3(&T, 0);
    const int16_t v[3] = {0, 0, 15000};
    assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_state(&T.dev, 0), WIRE_STATE_QUALIFY);
    assert_int_equal(fw_device_axis_state(&T.dev, 2), WIRE_STATE_SHAPE);
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_SHAPE);
    const int16_t r[3] = {0, 0, 0};
    assert_int_equal(fw_device_joystick_axes(&T.dev, r, 3), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_state(&T.dev, 2), WIRE_STATE_DRAIN);
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_DRAIN);
    assert_int_equal(fw_device_state(NULL), WIRE_STATE_QUALIFY);
    assert_int_equal(fw_device_axis_state(&T.dev, CRANE_AXES), 0);
    assert_int_equal(fw_device_axis_input(&T.dev, CRANE_AXES), 0);
    assert_int_equal(fw_device_axis_output(&T.dev, CRANE_AXES), 0);
    assert_int_equal(fw_device_axis_state(NULL, 2), 0);
    assert_int_equal(fw_device_axis_input(NULL, 2), 0);
    assert_int_equal(fw_device_axis_output(NULL, 2), 0);
}

/* On a port whose flash work stalls the tick, a COMMIT waits while any axis moves, not only
 * axis 0 (here the hoist moves, the bridge is at rest), and runs once every axis is at rest. */
static void commit_waits_for_every_axis_to_rest(void **st)
{
    (void)st;
    memset(&T, 0, sizeof T);
    memset(T.flash, 0xFF, sizeof T.flash);
    fw_native_port_ram(&T.np, T.flash, SLOT, TICK_US);
    T.np.port.flash_stalls_tick = 1u;
    fw_device_init(&T.dev, &T.np.port);
    const uint16_t d[2] = {0, 4}, g[2] = {16384, 16384};
    uint8_t tab[64], pl[120], req[8], rep[260], f[32], out[600];
    const uint32_t len = make_table(tab, 2, d, g, 0, 0, 50, 3);
    put16(pl, 0);
    memcpy(pl + 2, tab, len);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, pl, 2 + len, rep), WIRE_WRITE_TABLE_REP_SIZE);
    const int16_t moving[3] = {0, 0, 5000};
    assert_int_equal(fw_device_joystick_axes(&T.dev, moving, 3), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    put16(req, len);
    put32(req + 2, ref_crc32(tab, len - 4));
    feed_serial(&T, f, make_frame(f, WIRE_CMD_COMMIT, 2, req, 6));
    for (int k = 0; k < 30; k++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, moving, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
        fw_device_poll(&T.dev);
        assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), 0); /* waiting */
    }
    assert_int_equal(T.np.flash.programs, 0);
    const int16_t rest[3] = {0, 0, 0};
    uint32_t got = 0;
    for (int k = 0; k < 30 && got == 0; k++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, rest, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
        fw_device_poll(&T.dev);
        got = fw_device_tx_take(&T.dev, out, sizeof out);
    }
    assert_true(got > 0u);
    assert_int_equal(out[2], WIRE_CMD_COMMIT | WIRE_SERIAL_REPLY_BIT);
    assert_int_equal(out[4], WIRE_ERR_OK);
    assert_int_equal(T.np.flash.programs, 1);
    assert_int_equal(fw_device_axis_state(&T.dev, 2), WIRE_STATE_QUALIFY);
}

/* A board fault (a crystal that did not start) stops every axis as a link loss does: the input
 * reads 0 in the same tick, each moving axis makes its shaped stop, and no later sample drives;
 * the fault counts once, unknown bits are ignored, STATUS reports both. */
static void a_board_fault_stops_every_axis_and_never_drives_again(void **st)
{
    (void)st;
    tdev_new(&T);
    load3(&T, 0);
    const int16_t v[3] = {12000, -8000, 3000};
    for (int n = 0; n < 30; n++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
    }
    for (unsigned k = 0; k < 3; k++) {
        assert_int_equal(fw_device_axis_output(&T.dev, k), v[k]); /* held: the input exactly */
    }
    assert_int_equal(fw_device_board_faults(&T.dev), 0);
    fw_device_board_fault(&T.dev, (uint8_t)(WIRE_BOARD_FAULT_CLOCK | 0x80u));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_CLOCK_FAULTS), 1); /* counted at once */
    fw_device_board_fault(&T.dev, WIRE_BOARD_FAULT_CLOCK);
    fw_device_board_fault(&T.dev, 0x80u);
    assert_int_equal(fw_device_board_faults(&T.dev), WIRE_BOARD_FAULT_CLOCK);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_CLOCK_FAULTS), 1); /* once */
    assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    for (unsigned k = 0; k < 3; k++) {
        assert_int_equal(fw_device_axis_input(&T.dev, k), 0);
        assert_int_equal(fw_device_axis_state(&T.dev, k), WIRE_STATE_DRAIN);
        /* the shaped stop: the first tap's part of the change (9000 of 32768) comes off at once:
         * y = round(v (32768 - 9000) / 2^15), ties toward +inf (floor of + 2^14 by the shift) */
        assert_int_equal(fw_device_axis_output(&T.dev, k),
                         (int16_t)(((int64_t)v[k] * (32768 - 9000) + 16384) >> 15));
    }
    for (int n = 0; n < 100; n++) {
        assert_int_equal(fw_device_joystick_axes(&T.dev, v, 3), WIRE_ERR_OK);
        fw_device_tick(&T.dev);
    }
    for (unsigned k = 0; k < 3; k++) {
        assert_int_equal(fw_device_axis_output(&T.dev, k), 0);
        assert_int_equal(fw_device_axis_state(&T.dev, k), WIRE_STATE_QUALIFY);
    }
    uint8_t rep[WIRE_SERIAL_MAX_PAYLOAD];
    assert_int_equal(transact(&T, WIRE_CMD_STATUS, 9, NULL, 0, rep), WIRE_STATUS_REP_SIZE);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_BOARD_FAULT], WIRE_BOARD_FAULT_CLOCK);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_CLOCK_FAULTS], 1);
    fw_device_board_fault(NULL, WIRE_BOARD_FAULT_CLOCK); /* no device: nothing */
    assert_int_equal(fw_device_board_faults(NULL), 0);
}

/* A table set's unshaped_axes: those axes pass their accepted input through at once (after the
 * qualify time), the others are shaped by the table; both stop at once. */
static void unshaped_axis_passes_the_accepted_input_through(void **st)
{
    (void)st;
    /* a set of one table (rope source NONE), header fields written out by hand (test_sets.c's
     * offsets): taps 0/10/20, qualify 3, unshaped axis 2 */
    uint8_t b[128];
    memset(b, 0, sizeof b);
    put32(b + 0, WIRE_SET_MAGIC);
    put16(b + 4, WIRE_SET_LAYOUT_VERSION);
    put16(b + 6, 1);
    put32(b + 8, TICK_US);
    put16(b + 12, 3);
    put16(b + 16, 2); /* link timeout below the qualify time */
    put32(b + 20, 1);
    b[42] = 1u << 2; /* unshaped_axes */
    uint32_t o = 44;
    put16(b + o, 3);
    o += 2;
    const uint16_t d[3] = {0, 10, 20}, g[3] = {8192, 16384, 8192};
    for (int i = 0; i < 3; i++) {
        put16(b + o, d[i]);
        put16(b + o + 2, g[i]);
        o += 4;
    }
    uint32_t len = o + 4;
    reseal(b, len);
    assert_int_equal(fw_table_validate(b, len, TICK_US), WIRE_ERR_OK);
    tdev_new(&T);
    assert_int_equal(load_via_protocol(&T, b, len), 0);
    fw_device_tick(&T.dev);
    const int16_t v[3] = {16000, 16000, 16000};
    for (int n = 0; n < 40; n++) {
        fw_device_joystick_axes(&T.dev, v, 3);
        fw_device_tick(&T.dev);
        int16_t shaped = fw_device_axis_output(&T.dev, 0);
        int16_t raw = fw_device_axis_output(&T.dev, 2);
        assert_int_equal(raw, n < 2 ? 0 : 16000);             /* accepted at the 3rd tick, whole */
        assert_int_equal(fw_device_axis_output(&T.dev, 1), shaped);
        assert_int_equal(shaped, n < 2 ? 0 : n < 12 ? 4000 : n < 22 ? 12000 : 16000);
    }
    fw_device_joystick_axes(&T.dev, (const int16_t[3]){0, 0, 0}, 3);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_output(&T.dev, 2), 0);     /* the unshaped stop: at once */
    assert_int_equal(fw_device_axis_state(&T.dev, 2), WIRE_STATE_QUALIFY);
    assert_int_equal(fw_device_axis_output(&T.dev, 0), 12000); /* the shaped one drains */
}

/* Radio payloads of 1 .. CRANE_AXES values drive; more axes than the build, an axes count that
 * does not match the size, or a -32768 on any axis are dropped and counted. */
static void radio_payload_axes_are_checked(void **st)
{
    (void)st;
    tdev_new(&T);
    load3(&T, 0);
    tdev_pair(&T, 100);
    uint16_t seq = 101;
    struct {
        uint8_t axes;
        uint32_t nvals;
        int16_t v2;
        int drives;
    } cases[] = {{2, 2, 700, 1}, {3, 3, 800, 1}, {CRANE_AXES + 1, CRANE_AXES + 1, 900, 0}, {2, 3, 900, 0},
                 {3, 2, 900, 0}, {0, 0, 900, 0}, {2, 2, INT16_MIN, 0}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        uint8_t d[64], x[160];
        int16_t vals[CRANE_AXES + 1];
        for (uint32_t k = 0; k < cases[c].nvals; k++) {
            vals[k] = (int16_t)(k == 1 ? cases[c].v2 : 500);
        }
        const uint32_t len = make_rx_axes(d, seq++, JOY_ENABLE, cases[c].axes, cases[c].nvals, vals);
        uint32_t dropped = fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED);
        feed_radio(&T, x, make_xbee(x, d, len, 2));
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), dropped + (cases[c].drives ? 0u : 1u));
        if (cases[c].drives) {
            assert_int_equal(fw_device_axis_input(&T.dev, 1), cases[c].v2);
            assert_int_equal(fw_device_axis_input(&T.dev, 2), cases[c].nvals > 2 ? 500 : 0);
        }
    }
}

/* JOYSTICK carries 1 .. CRANE_AXES values; an odd length, more values, or -32768: BAD_REQUEST. */
static void joystick_command_takes_every_axis(void **st)
{
    (void)st;
    tdev_new(&T);
    load3(&T, 0);
    uint8_t req[2 * (CRANE_AXES + 1)], rep[16];
    for (unsigned k = 0; k < CRANE_AXES + 1u; k++) {
        put16(req + 2 * k, (uint16_t)(1000 * (k + 1)));
    }
    assert_int_equal(transact(&T, WIRE_CMD_JOYSTICK, 1, req, 2 * CRANE_AXES, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    for (unsigned k = 0; k < CRANE_AXES; k++) {
        assert_int_equal(fw_device_axis_input(&T.dev, k), 1000 * (int)(k + 1));
    }
    assert_int_equal(transact(&T, WIRE_CMD_JOYSTICK, 2, req, 2 * CRANE_AXES + 2, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    assert_int_equal(transact(&T, WIRE_CMD_JOYSTICK, 3, req, 3, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    put16(req + 2, 0x8000);
    assert_int_equal(transact(&T, WIRE_CMD_JOYSTICK, 4, req, 4, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_input(&T.dev, 1), 2000); /* the refused requests posted nothing */
    assert_int_equal(fw_device_joystick_axes(&T.dev, (const int16_t[1]){0}, 0), WIRE_ERR_BAD_REQUEST);
    assert_int_equal(fw_device_joystick_axes(&T.dev, (const int16_t[2]){0, INT16_MIN}, 2), WIRE_ERR_BAD_REQUEST);
}

/* INFO reports the axes; a telemetry sample carries every axis's state, input and output (as
 * serial.telemetry_axis), and the port's axis outputs get every axis but 0 once per tick. */
static void info_telemetry_and_outputs_cover_every_axis(void **st)
{
    (void)st;
    tdev_new(&T);
    load3(&T, 0);
    uint8_t rep[260], on[2] = {1, 1}, out[128];
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 1, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_AXES], CRANE_AXES);
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 2, on, 2, rep), 1);
    fw_device_tx_take(&T.dev, out, sizeof out);
    uint32_t writes = T.np.axis_writes;
    const int16_t v[3] = {3000, -6000, 9000};
    for (int n = 0; n < 25; n++) {
        fw_device_joystick_axes(&T.dev, v, 3);
        fw_device_tick(&T.dev);
        uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
        assert_int_equal(got, FW_TELEM_SAMPLE_BYTES + 6u);
        assert_int_equal(FW_TELEM_SAMPLE_BYTES, WIRE_TELEMETRY_SAMPLE_SIZE + 5u * (CRANE_AXES - 1u));
        const uint8_t *p = out + 4;
        assert_int_equal(p[WIRE_TELEMETRY_SAMPLE_OFF_STATE], fw_device_axis_state(&T.dev, 0));
        assert_int_equal((int16_t)(p[7] | p[8] << 8), fw_device_axis_output(&T.dev, 0));
        for (unsigned k = 1; k < CRANE_AXES; k++) {
            const uint8_t *q = p + WIRE_TELEMETRY_SAMPLE_OFF_MORE_AXES + 5u * (k - 1u); /* state, input, output */
            assert_int_equal(q[0], fw_device_axis_state(&T.dev, k));
            assert_int_equal((int16_t)(q[1] | q[2] << 8), fw_device_axis_input(&T.dev, k));
            assert_int_equal((int16_t)(q[3] | q[4] << 8), fw_device_axis_output(&T.dev, k));
            assert_int_equal(T.np.axis_out[k], fw_device_axis_output(&T.dev, k));
        }
    }
    assert_int_equal(T.np.axis_writes - writes, 25u * (CRANE_AXES - 1u));
    assert_int_equal(T.np.axis_out[2], 9000);
}

/* The mailbox: a sample the writer is still writing (seq odd) is not taken; taken whole at the
 * next tick once the writer has finished. */
static void a_sample_being_written_is_taken_whole_later(void **st)
{
    (void)st;
    tdev_new(&T);
    load3(&T, 0);
    fw_device_joystick_axes(&T.dev, (const int16_t[3]){100, 200, 300}, 3);
    fw_device_tick(&T.dev);
    /* the writer interrupted half way: seq odd, axis 0 new, axis 1 still old */
    T.dev.bench_mail.seq += 1u;
    T.dev.bench_mail.value[0] = 111;
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_input(&T.dev, 0), 100);
    assert_int_equal(fw_device_axis_input(&T.dev, 1), 200);
    T.dev.bench_mail.value[1] = 222;
    T.dev.bench_mail.value[2] = 333;
    T.dev.bench_mail.seq += 1u; /* finished */
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_axis_input(&T.dev, 0), 111);
    assert_int_equal(fw_device_axis_input(&T.dev, 1), 222);
    assert_int_equal(fw_device_axis_input(&T.dev, 2), 333);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_LINK_LOSSES), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(each_axis_is_the_one_axis_net_of_its_input),
        cmocka_unit_test(held_inputs_come_out_exactly_on_every_axis),
        cmocka_unit_test(stops_and_link_loss_stop_every_axis_at_once),
        cmocka_unit_test(a_ports_own_rings_are_used_and_cleared),
        cmocka_unit_test(commit_waits_for_every_axis_to_rest),
        cmocka_unit_test(the_device_state_is_the_most_active_axis_and_readouts_are_bounded),
        cmocka_unit_test(a_board_fault_stops_every_axis_and_never_drives_again),
        cmocka_unit_test(unshaped_axis_passes_the_accepted_input_through),
        cmocka_unit_test(radio_payload_axes_are_checked),
        cmocka_unit_test(joystick_command_takes_every_axis),
        cmocka_unit_test(info_telemetry_and_outputs_cover_every_axis),
        cmocka_unit_test(a_sample_being_written_is_taken_whole_later),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
