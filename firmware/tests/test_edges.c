/* test_edges.c - the core's boundaries, each checked against a stated property through the
 * public API (crane_fw.h, the native port, the wire protocol): the serial RX ring exactly full,
 * a maximum-length frame, resynchronisation after a stray SYNC, the 16-bit wrap of the radio
 * sequence check, the overrun check's exact limits, RESET_COUNTERS' overflow baseline, the
 * TELEMETRY argument check, the INT16_MIN clamp of the bench input, NULL data in the CRCs.
 * (These are the boundaries a mutation run found unchecked: docs/testing.md.) */
#include "fw_test_util.h"

static tdev_t T;

/* Poll and take until nothing moves; count the reply frames with command cmd | 0x80, and
 * the telemetry samples (async frames), parsing the TX stream by its LEN bytes. */
static void drain(tdev_t *t, uint8_t cmd, uint32_t *replies, uint32_t *telemetry)
{
    uint8_t out[1024];
    for (int guard = 0; guard < 1000; guard++) {
        int handled = fw_device_poll(&t->dev);
        uint32_t got = fw_device_tx_take(&t->dev, out, sizeof out);
        uint32_t i = 0;
        while (i + 6 <= got) {
            assert_int_equal(out[i], WIRE_SERIAL_SYNC);
            if (replies != NULL && out[i + 2] == (uint8_t)(cmd | WIRE_SERIAL_REPLY_BIT)) {
                (*replies)++;
            }
            if (telemetry != NULL && out[i + 2] == WIRE_ASYNC_TELEMETRY_SAMPLE) {
                (*telemetry)++;
            }
            i += out[i + 1] + 4u;
        }
        assert_int_equal(i, got); /* whole frames only */
        if (handled == 0 && got == 0) {
            return;
        }
    }
    fail_msg("drain did not settle");
}

/* The RX ring holds exactly FW_RX_RING_BYTES unread bytes: all of them are kept, the next one
 * is lost and counted (never written over the oldest unread byte). Three rounds, so the ring
 * indices wrap. */
static void rx_ring_exact_full(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t f[16];
    uint32_t flen = make_frame(f, WIRE_CMD_INFO, 9, NULL, 0);
    const uint32_t frames = FW_RX_RING_BYTES / flen;
    const uint32_t pad = FW_RX_RING_BYTES - frames * flen;
    for (uint32_t round = 1; round <= 3; round++) {
        for (uint32_t k = 0; k < frames; k++) {
            feed_serial(&T, f, flen);
        }
        for (uint32_t k = 0; k < pad; k++) {
            fw_device_serial_byte(&T.dev, 0x00); /* noise between frames: not counted */
        }
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), round - 1u);
        fw_device_serial_byte(&T.dev, 0x00); /* one past full */
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), round);
        for (unsigned c = 0; c < FW_COUNTER_COUNT; c++) { /* and no other counter */
            if (c != FW_COUNTER_SERIAL_DROPPED) {
                assert_int_equal(fw_device_counter(&T.dev, c), 0);
            }
        }
        uint32_t replies = 0;
        drain(&T, WIRE_CMD_INFO, &replies, NULL);
        assert_int_equal(replies, frames);
    }
}

/* A frame of the largest LEN (WIRE_SERIAL_MAX_LEN, WIRE_SERIAL_MAX_FRAME bytes on the wire) is
 * a frame like any other: executed (here: an unknown command, answered as such), not dropped;
 * one byte longer is dropped. Back to back with a short frame, both are answered. */
static void maximum_length_frame(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t pl[WIRE_SERIAL_MAX_PAYLOAD];
    for (uint32_t i = 0; i < sizeof pl; i++) {
        pl[i] = (uint8_t)(i * 7u); /* includes SYNC bytes inside the payload */
    }
    uint8_t f[2 * WIRE_SERIAL_MAX_FRAME];
    uint32_t n = make_frame(f, 0x33, 1, pl, WIRE_SERIAL_MAX_PAYLOAD);
    assert_int_equal(n, WIRE_SERIAL_MAX_FRAME);
    uint32_t m = make_frame(f + n, WIRE_CMD_INFO, 2, NULL, 0);
    feed_serial(&T, f, n + m);
    uint32_t unknown = 0, info = 0;
    uint8_t out[600];
    fw_device_poll(&T.dev);
    uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
    for (uint32_t i = 0; i + 6 <= got; i += out[i + 1] + 4u) {
        if (out[i + 2] == (0x33 | WIRE_SERIAL_REPLY_BIT)) {
            unknown++;
            assert_int_equal(out[i + 4], WIRE_ERR_UNKNOWN_COMMAND);
        }
        info += out[i + 2] == (WIRE_CMD_INFO | WIRE_SERIAL_REPLY_BIT);
    }
    assert_int_equal(unknown, 1);
    assert_int_equal(info, 1);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 0);
    /* the same maximum frame with a WRITE_TABLE: staged whole when the staging buffer (the
     * largest table or table set) holds it, else answered BAD_OFFSET */
    uint8_t rep[260];
    put16(pl, 0);
    if (WIRE_SERIAL_MAX_PAYLOAD - 2u <= FW_TABLE_MAX_BYTES) {
        assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 3, pl, WIRE_SERIAL_MAX_PAYLOAD, rep), WIRE_WRITE_TABLE_REP_SIZE);
        assert_int_equal(rep[0], WIRE_ERR_OK);
        assert_int_equal(rep[WIRE_WRITE_TABLE_REP_OFF_LENGTH], WIRE_SERIAL_MAX_PAYLOAD - 2u);
    } else {
        assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 3, pl, WIRE_SERIAL_MAX_PAYLOAD, rep), 1);
        assert_int_equal(rep[0], WIRE_ERR_BAD_OFFSET);
    }
    /* LEN = max + 1: dropped, and the frame after it still answered */
    uint8_t over[2] = {WIRE_SERIAL_SYNC, (uint8_t)(WIRE_SERIAL_MAX_LEN + 1u)};
    feed_serial(&T, over, 2);
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 4, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 1);
}

/* A stray SYNC before a good frame costs only itself (one dropped frame), whatever the byte
 * after it makes of the length: the frame's own SYNC (LEN 126: decided once 130 bytes are in),
 * a valid short LEN (decided by the CRC), or an invalid LEN (decided at once). */
static void stray_sync_before_good_frame(void **st)
{
    (void)st;
    const uint8_t after[3][2] = {{0, 0}, {1, 0x03}, {1, 0x00}}; /* {count, byte} after the stray SYNC */
    for (int c = 0; c < 3; c++) {
        tdev_new(&T);
        uint8_t f[16];
        uint32_t n = make_frame(f, WIRE_CMD_INFO, 5, NULL, 0);
        fw_device_serial_byte(&T.dev, WIRE_SERIAL_SYNC);
        if (after[c][0]) {
            fw_device_serial_byte(&T.dev, after[c][1]);
        }
        feed_serial(&T, f, n);
        uint8_t z[140];
        memset(z, 0, sizeof z); /* enough bytes for any LEN the stray SYNC may have claimed */
        feed_serial(&T, z, sizeof z);
        uint32_t replies = 0;
        drain(&T, WIRE_CMD_INFO, &replies, NULL);
        assert_int_equal(replies, 1);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 1);
    }
}

/* The radio sequence is 16-bit: 0xFFFF -> 0x0000 is no gap and newer (serial-number
 * arithmetic); a skip is one gap; a repeat is not newer: dropped as stale, no sample. */
static void radio_sequence_wraps(void **st)
{
    (void)st;
    tdev_new(&T);
    tdev_pair(&T, 0xFFFDu);
    const uint16_t seqs[] = {0xFFFE, 0xFFFF, 0x0000, 0x0001, 0x0003, 0x0003, 0x0004, 0x0002};
    const uint32_t samples[] = {1, 2, 3, 4, 5, 5, 6, 6};
    const uint32_t gaps[] = {0, 0, 0, 0, 1, 1, 1, 1};
    const uint32_t stale[] = {0, 0, 0, 0, 0, 1, 1, 2};
    for (unsigned i = 0; i < sizeof seqs / sizeof seqs[0]; i++) {
        uint8_t d[40], x[100];
        uint32_t n = make_rx(d, 1, seqs[i], (int16_t)(100 + i));
        uint32_t m = make_xbee(x, d, n, 2);
        feed_radio(&T, x, m);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), samples[i]);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SEQ_GAPS), gaps[i]);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_STALE), stale[i]);
    }
}

/* A scripted timer: each call returns the next value. */
static uint32_t g_times[32];
static unsigned g_next;
static uint32_t script_timer(void *ctx)
{
    (void)ctx;
    return g_times[g_next++ % 32u];
}

/* The overrun check at its exact limits (per = 1000 timer units): a tick may start up to
 * per + per/8 after the previous start and may run exactly per; one unit more is an overrun,
 * and a tick late at both ends counts once. The timer may wrap; the first tick has no
 * previous start. */
static void overrun_limits(void **st)
{
    (void)st;
    static fw_device_t dev;
    fw_port_t p;
    memset(&p, 0, sizeof p);
    p.timer_now = script_timer;
    p.timer_per_tick = 1000;
    p.tick_us = TICK_US;
    fw_device_init(&dev, &p);
    const uint32_t b = 0xFFFFF000u; /* wraps during the script */
    /* pairs (start, end) per tick and the overrun count after it */
    const uint32_t script[][3] = {
        {b + 0, b + 1000, 0},          /* first tick: runs exactly one period */
        {b + 1125, b + 2125, 0},       /* starts exactly per + per/8 later */
        {b + 2251, b + 2300, 1},       /* starts per + per/8 + 1 later */
        {b + 3376, b + 4377, 2},       /* on time, runs per + 1 */
        {b + 4502, b + 5503, 3},       /* late and long: one overrun */
        {b + 5502, b + 5600, 3},       /* early is fine */
        {b + 6627, b + 7627, 3},       /* exactly at both limits, across the wrap */
    };
    g_next = 0;
    for (unsigned k = 0; k < sizeof script / sizeof script[0]; k++) {
        g_times[2 * k] = script[k][0];
        g_times[2 * k + 1] = script[k][1];
    }
    for (unsigned k = 0; k < sizeof script / sizeof script[0]; k++) {
        fw_device_tick(&dev);
        assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), script[k][2]);
    }
    assert_int_equal(g_next, 2u * (sizeof script / sizeof script[0]));

    /* one timer unit per tick: limits 1 (start) and 1 (run) */
    p.timer_per_tick = 1;
    fw_device_init(&dev, &p);
    const uint32_t one[][3] = {{10, 11, 0}, {11, 12, 0}, {13, 13, 1}, {14, 16, 2}};
    g_next = 0;
    for (unsigned k = 0; k < 4; k++) {
        g_times[2 * k] = one[k][0];
        g_times[2 * k + 1] = one[k][1];
    }
    for (unsigned k = 0; k < 4; k++) {
        fw_device_tick(&dev);
        assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), one[k][2]);
    }
    /* timer_per_tick 0 (or no timer) disables the check: the timer is not even read */
    p.timer_per_tick = 0;
    fw_device_init(&dev, &p);
    g_next = 0;
    for (unsigned k = 0; k < 4; k++) {
        fw_device_tick(&dev);
    }
    assert_int_equal(g_next, 0);
    assert_int_equal(fw_device_counter(&dev, FW_COUNTER_OVERRUNS), 0);
}

/* The port's DAC receives every tick's output, and nothing else. */
static void dac_gets_every_output(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t delays[2] = {0, 3};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64];
    uint32_t len = make_table(tab, 2, delays, gains, 0, 0, 50, 1);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    for (int k = 0; k < 50 && fw_device_pending(&T.dev); k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_pending(&T.dev), 0);
    uint32_t writes = T.np.dac_writes;
    for (int k = 0; k < 8; k++) {
        fw_device_joystick(&T.dev, (int16_t)(1000 * (k + 1)));
        int16_t y = fw_device_tick(&T.dev);
        assert_int_equal(T.np.dac, y);
        assert_int_equal(T.np.dac_writes, writes + (uint32_t)k + 1u);
    }
    assert_int_equal(T.np.dac, 6500); /* half of x[n] = 8000 plus half of x[n-3] = 5000 */
}

/* RESET_COUNTERS starts every counter from zero, the RX-overflow part of serial_dropped
 * included; later losses count from there. */
static void reset_counters_baseline(void **st)
{
    (void)st;
    tdev_new(&T);
    for (uint32_t i = 0; i < FW_RX_RING_BYTES + 3u; i++) {
        fw_device_serial_byte(&T.dev, 0x00);
    }
    drain(&T, 0, NULL, NULL);
    uint8_t bad[2] = {WIRE_SERIAL_SYNC, 0x00}; /* and one dropped frame */
    feed_serial(&T, bad, 2);
    drain(&T, 0, NULL, NULL);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 4);
    uint8_t rep[260];
    assert_int_equal(transact(&T, 0x33, 7, NULL, 0, rep), 1); /* an error ... */
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_UNKNOWN_COMMAND);
    uint8_t off[2] = {0, 1};
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 8, off, 2, rep), 1); /* ... stays past an OK */
    assert_int_equal(rep[0], WIRE_ERR_OK);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_UNKNOWN_COMMAND);
    assert_int_equal(transact(&T, WIRE_CMD_RESET_COUNTERS, 1, NULL, 0, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    for (unsigned c = 0; c < FW_COUNTER_COUNT; c++) {
        assert_int_equal(fw_device_counter(&T.dev, c), 0);
    }
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_OK); /* RESET_COUNTERS clears it */
    assert_int_equal(transact(&T, WIRE_CMD_STATUS, 2, NULL, 0, rep), WIRE_STATUS_REP_SIZE);
    const uint8_t *sd = rep + WIRE_STATUS_REP_OFF_SERIAL_DROPPED;
    assert_int_equal(sd[0] | sd[1] << 8 | sd[2] << 16 | (uint32_t)sd[3] << 24, 0);
    for (uint32_t i = 0; i < FW_RX_RING_BYTES + 2u; i++) {
        fw_device_serial_byte(&T.dev, 0x00);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 2);
}

/* TELEMETRY: enable must be 0 or 1 (else BAD_REQUEST and nothing changes), decimation 0 means
 * every tick, d means one sample every d ticks; disabling stops the stream. */
static void telemetry_arguments(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t rep[260];
    uint8_t bad[2] = {2, 1};
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 1, bad, 2, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    uint8_t shortreq[1] = {1};
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 2, shortreq, 1, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    uint32_t tel = 0;
    for (int k = 0; k < 10; k++) {
        fw_device_tick(&T.dev);
    }
    drain(&T, 0, NULL, &tel);
    assert_int_equal(tel, 0);
    const uint8_t cases[][3] = {{1, 3, 4}, {1, 0, 12}, {1, 1, 12}, {1, 12, 1}, {0, 1, 0}}; /* enable, decim, samples in 12 ticks */
    for (unsigned c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        uint8_t req[2] = {cases[c][0], cases[c][1]};
        assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, (uint8_t)(3 + c), req, 2, rep), 1);
        assert_int_equal(rep[0], WIRE_ERR_OK);
        drain(&T, 0, NULL, NULL);
        tel = 0;
        for (int k = 0; k < 12; k++) {
            fw_device_tick(&T.dev);
            drain(&T, 0, NULL, &tel);
        }
        assert_int_equal(tel, cases[c][2]); /* 12 is a multiple of every decimation here */
    }
}

/* The bench input clamps INT16_MIN to -32767 (the Q15 range is symmetric); every other value
 * passes unchanged (through a one-tap table of gain 1: output = input). */
static void bench_input_clamp(void **st)
{
    (void)st;
    tdev_new(&T);
    load_one_tap(&T);
    const int16_t in[] = {INT16_MIN, -32767, -1, 0, 1, 32767};
    const int16_t want[] = {-32767, -32767, -1, 0, 1, 32767};
    for (unsigned i = 0; i < sizeof in / sizeof in[0]; i++) {
        fw_device_joystick(&T.dev, in[i]);
        assert_int_equal(fw_device_tick(&T.dev), want[i]);
        assert_int_equal(fw_device_input(&T.dev), want[i]);
    }
}

/* NULL data reads as no data: the CRCs of the empty string. */
static void crc_null_is_empty(void **st)
{
    (void)st;
    assert_int_equal(fw_crc32(NULL, 9), 0x00000000u);
    assert_int_equal(fw_crc16(NULL, 9), 0xFFFFu);
}

/* Every entry point refuses a NULL device (and the tick and poll a device never initialised)
 * with its neutral result, touching nothing. */
static void null_and_uninitialised_devices(void **st)
{
    (void)st;
    fw_port_t p;
    memset(&p, 0, sizeof p);
    assert_int_equal(fw_device_init(NULL, &p), WIRE_ERR_BAD_REQUEST);
    assert_int_equal(fw_device_tick(NULL), 0);
    assert_int_equal(fw_device_poll(NULL), 0);
    uint8_t buf[8];
    assert_int_equal(fw_device_tx_take(NULL, buf, sizeof buf), 0);
    fw_device_radio_byte(NULL, 0x7E);
    fw_device_serial_byte(NULL, 0x7E);
    fw_device_set_api_mode(NULL, 1);
    fw_device_joystick(NULL, 5);
    assert_int_equal(fw_device_state(NULL), 0);
    assert_int_equal(fw_device_input(NULL), 0);
    assert_int_equal(fw_device_output(NULL), 0);
    assert_int_equal(fw_device_ticks(NULL), 0);
    assert_int_equal(fw_device_counter(NULL, 0), 0);
    assert_int_equal(fw_device_active_sequence(NULL), 0);
    assert_int_equal(fw_device_active_slot(NULL), 0xFF);
    assert_int_equal(fw_device_pending(NULL), 0);
    assert_int_equal(fw_device_last_error(NULL), 0);
    assert_int_equal(fw_device_rope_mm(NULL), 0);
    assert_int_equal(fw_device_table_index(NULL), 0);
    assert_int_equal(fw_device_rope_fault(NULL), 0);
    assert_int_equal(fw_device_rope_length(NULL, 1000), WIRE_ERR_WRONG_ROPE_SOURCE);
    assert_int_equal(fw_table_validate(NULL, 100, TICK_US), WIRE_ERR_BAD_LENGTH);
    /* a device whose init never ran: tick and poll do nothing */
    static fw_device_t raw;
    memset(&raw, 0, sizeof raw);
    fw_device_serial_byte(&raw, 0x7E);
    assert_int_equal(fw_device_tick(&raw), 0);
    assert_int_equal(fw_device_poll(&raw), 0);
    assert_int_equal(fw_device_ticks(&raw), 0);
    /* a real device: no buffer, nothing taken; a counter index out of range reads 0 */
    tdev_new(&T);
    uint8_t rep[260];
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 1, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    fw_device_serial_byte(&T.dev, 0x7E);
    uint8_t f[16];
    feed_serial(&T, f, make_frame(f, WIRE_CMD_INFO, 2, NULL, 0) - 1u);
    assert_int_equal(fw_device_tx_take(&T.dev, NULL, 100), 0);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_COUNT), 0);
}

/* After init the radio parser is in API mode 2 (escaped), as crane_fw.h documents: INFO says 2
 * and an escaped frame is decoded; mode 1 must be selected explicitly. Other modes are ignored. */
static void default_api_mode_is_2(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t rep[260];
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 1, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_RADIO_API_MODE], 2);
    uint8_t d[40], x[100];
    tdev_pair(&T, 0x7D10u);
    uint32_t n = make_rx(d, 1, 0x7D11, 0x137E); /* every escaped byte in the payload */
    uint32_t m = make_xbee(x, d, n, 2);
    feed_radio(&T, x, m);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0x137E);
    fw_device_set_api_mode(&T.dev, 3); /* ignored */
    fw_device_set_api_mode(&T.dev, 0); /* ignored */
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 2, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_RADIO_API_MODE], 2);
    fw_device_set_api_mode(&T.dev, 1);
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 3, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_RADIO_API_MODE], 1);
}

static uint32_t rd16(const uint8_t *p) { return (uint32_t)(p[0] | p[1] << 8); }

static uint32_t g_clock;
static uint32_t clock_timer(void *ctx)
{
    (void)ctx;
    return g_clock;
}
static int16_t tick_after(tdev_t *t, uint32_t units)
{
    g_clock += units;
    return fw_device_tick(&t->dev);
}

/* STATUS reports every read-out, each in its own field: a scenario makes every counter a
 * different known number (overruns 1, spurious 2, link losses 3, serial drops 4, radio drops 5,
 * sequence gaps 6, telemetry drops 7, foreign 8, broadcast 9, stale 10, session wait 11) and the
 * other fields distinct known values. */
static void status_reports_every_field(void **st)
{
    (void)st;
    memset(&T, 0, sizeof T);
    memset(T.flash, 0xFF, sizeof T.flash);
    fw_native_port_ram(&T.np, T.flash, SLOT, TICK_US);
    T.np.port.timer_now = clock_timer;
    T.np.port.timer_per_tick = 1000;
    fw_device_init(&T.dev, &T.np.port);
    tdev_pair(&T, 99u); /* one sample waits for its session to be written: radio_session_wait 1 */
    const uint16_t delays[2] = {0, 4};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64], rep[260];
    uint32_t len = make_table(tab, 2, delays, gains, 11, 0, 10, 9); /* timeout 10 < qualify 11 */
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    while (fw_device_pending(&T.dev)) {
        tick_after(&T, 1000);
    }
    tick_after(&T, 1126); /* one overrun */
    for (int k = 0; k < 2; k++) { /* two spurious runs: 1 tick < qualify 11 */
        fw_device_joystick(&T.dev, 500);
        tick_after(&T, 1000);
        fw_device_joystick(&T.dev, 0);
        tick_after(&T, 1000);
    }
    for (int k = 0; k < 3; k++) { /* three link losses: no sample for 12 > 10 ticks; each
                                    * sample held for the timeout is a spurious run too */
        fw_device_joystick(&T.dev, 300);
        for (int i = 0; i < 12; i++) {
            tick_after(&T, 1000);
        }
    }
    uint8_t bad[2] = {WIRE_SERIAL_SYNC, 0x00};
    for (int k = 0; k < 4; k++) { /* four dropped serial frames */
        feed_serial(&T, bad, 2);
    }
    fw_device_poll(&T.dev);
    uint8_t x[100], d[40];
    const uint8_t txstatus[3] = {0x89, 0x01, 0x00};
    for (int k = 0; k < 5; k++) { /* five dropped radio frames (not RX frames) */
        feed_radio(&T, x, make_xbee(x, txstatus, 3, 2));
    }
    for (int k = 0; k < 7; k++) { /* seven samples, each skipping one: six gaps */
        feed_radio(&T, x, make_xbee(x, d, make_rx(d, 1, (uint16_t)(100 + 2 * k), 0), 2));
    }
    for (int k = 0; k < 8; k++) { /* eight RX16 samples: no 64-bit source, foreign */
        feed_radio(&T, x, make_xbee(x, d, make_rx(d, 0, (uint16_t)(200 + k), 0), 2));
    }
    for (int k = 0; k < 9; k++) { /* nine broadcasts of the paired remote (RX options 0x02) */
        uint32_t n = make_rx(d, 1, (uint16_t)(300 + k), 0);
        d[10] = (uint8_t)WIRE_RX_OPT_ADDRESS_BROADCAST;
        feed_radio(&T, x, make_xbee(x, d, n, 2));
    }
    for (int k = 0; k < 10; k++) { /* ten replays of the last sample: stale */
        feed_radio(&T, x, make_xbee(x, d, make_rx(d, 1, (uint16_t)(100 + 2 * 6), 0), 2));
    }
    for (int k = 0; k < 10; k++) { /* ten samples of a new session before the main loop ran */
        feed_radio(&T, x, make_xbee(x, d, make_rx_sess(d, 1, TEST_SESSION + 1u, (uint16_t)k, 0, JOY_ENABLE), 2));
    }
    uint8_t on[2] = {1, 1};
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 3, on, 2, rep), 1);
    /* nothing taken: the 256-byte queue (one byte kept free) holds `fit` whole samples; `fit` + 7
     * ticks drop 7 */
    const int fit = (int)((FW_TX_TELEM_BYTES - 1u) / (FW_TELEM_SAMPLE_BYTES + 6u)); /* + SYNC, LEN, CMD, SEQ, CRC16 */
    for (int k = 0; k < fit + 7 - 1; k++) {
        fw_device_joystick(&T.dev, 1234);
        tick_after(&T, 1000);
    }
    fw_device_joystick(&T.dev, 1000);
    assert_int_equal(tick_after(&T, 1000), 1117); /* the change passes at once: 1234 - 234 / 2 */
    uint8_t pl[WIRE_SERIAL_MAX_PAYLOAD];
    assert_int_equal(transact(&T, 0x33, 4, pl, 0, rep), 1); /* last error: unknown command */
    len = make_table(tab, 2, delays, gains, 11, 0, 10, 10);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK); /* pending: a part is due */

    assert_int_equal(transact(&T, WIRE_CMD_STATUS, 5, NULL, 0, rep), WIRE_STATUS_REP_SIZE);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_STATUS], WIRE_ERR_OK);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_STATE], WIRE_STATE_SHAPE);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_TICK), fw_device_ticks(&T.dev));
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_OVERRUNS), 1);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_SPURIOUS), 5);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_LINK_LOSSES), 3);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_SERIAL_DROPPED), 4);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_RADIO_DROPPED), 5);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_RADIO_SEQ_GAPS), 6);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_TELEMETRY_DROPPED), 7);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_RADIO_FOREIGN), 8);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_RADIO_BROADCAST), 9);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_RADIO_STALE), 10);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_RADIO_SESSION_WAIT), 11);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_LAST_ERROR], WIRE_ERR_UNKNOWN_COMMAND);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_ACTIVE_SLOT], 0);
    assert_int_equal(rd32(rep + WIRE_STATUS_REP_OFF_ACTIVE_SEQUENCE), 9);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_PENDING], 1);
    assert_int_equal(rd16(rep + WIRE_STATUS_REP_OFF_INPUT), 1000);
    assert_int_equal(rd16(rep + WIRE_STATUS_REP_OFF_OUTPUT), 1117);
    /* and the read-outs say the same */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_OVERRUNS), 1);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_TELEMETRY_DROPPED), 7);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_UNKNOWN_COMMAND);
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_SHAPE);
    assert_int_equal(fw_device_output(&T.dev), 1117);
    /* RESET_COUNTERS starts every one of them (each nonzero here) from zero */
    assert_int_equal(transact(&T, WIRE_CMD_RESET_COUNTERS, 6, NULL, 0, rep), 1);
    for (unsigned c = 0; c < FW_COUNTER_COUNT; c++) {
        assert_int_equal(fw_device_counter(&T.dev, c), 0);
    }
}

/* INFO reports the build: protocol and firmware versions, board, limits, tick, radio mode. */
static void info_reports_every_field(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t rep[260];
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 1, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_STATUS], WIRE_ERR_OK);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_PROTOCOL_VERSION], WIRE_PROTOCOL_VERSION);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_FW_MAJOR], CRANE_FW_VERSION_MAJOR);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_FW_MINOR], CRANE_FW_VERSION_MINOR);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_FW_PATCH], CRANE_FW_VERSION_PATCH);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_BOARD], WIRE_BOARD_NATIVE);
    assert_int_equal(rd16(rep + WIRE_INFO_REP_OFF_MAX_TAPS), CRANE_MAX_TAPS);
    assert_int_equal(rd16(rep + WIRE_INFO_REP_OFF_RING_TICKS), CRANE_RING_TICKS);
    assert_int_equal(rd32(rep + WIRE_INFO_REP_OFF_TICK_US), TICK_US);
    /* the larger of a single table of CRANE_MAX_TAPS and a set of CRANE_MAX_TABLES tables with
     * CRANE_SET_MAX_TAPS taps (header, breakpoints, a tap count per table, taps, CRC) */
    const uint32_t single = WIRE_TABLE_HEADER_SIZE + 4u * CRANE_MAX_TAPS + 4u;
    const uint32_t set = WIRE_SET_HEADER_SIZE + 2u * (CRANE_MAX_TABLES - 1u) + 2u * CRANE_MAX_TABLES + 4u * CRANE_SET_MAX_TAPS + 4u;
    assert_int_equal(rd16(rep + WIRE_INFO_REP_OFF_TABLE_MAX_BYTES), set > single ? set : single);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_MAX_TABLES], CRANE_MAX_TABLES);
    assert_int_equal(rd16(rep + WIRE_INFO_REP_OFF_SET_MAX_TAPS), CRANE_SET_MAX_TAPS);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_CHUNK_MAX_BYTES], WIRE_SERIAL_MAX_PAYLOAD - 2);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_RADIO_API_MODE], 2);
    /* the board id is the port's (not a constant of the core) */
    memset(&T, 0, sizeof T);
    fw_port_t p;
    memset(&p, 0, sizeof p);
    p.board = WIRE_BOARD_MPS2_AN385;
    p.tick_us = 2000;
    fw_device_init(&T.dev, &p);
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 2, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_BOARD], WIRE_BOARD_MPS2_AN385);
    assert_int_equal(rd32(rep + WIRE_INFO_REP_OFF_TICK_US), 2000);
}

/* A table of CRANE_MAX_TAPS taps (the largest image) loads and reads back whole; one tap more
 * is refused. READ_TABLE returns exactly the bytes asked for when they exist. */
static void largest_table_and_partial_reads(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t delays[CRANE_MAX_TAPS + 1], gains[CRANE_MAX_TAPS + 1];
    for (unsigned i = 0; i <= CRANE_MAX_TAPS; i++) {
        delays[i] = (uint16_t)(3 * i);
        gains[i] = 1024; /* 32 x 1024 = 32768 */
    }
    uint8_t tab[WIRE_TABLE_HEADER_SIZE + 4 * (CRANE_MAX_TAPS + 1) + 4], rep[260];
    uint32_t len = make_table(tab, CRANE_MAX_TAPS, delays, gains, 0, 0, 20, 5);
    assert_int_equal(len, WIRE_TABLE_HEADER_SIZE + 4 * CRANE_MAX_TAPS + 4);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    uint8_t rq[4] = {1, 0, 0, 255}; /* the staging buffer, from 0, as much as fits */
    int n = transact(&T, WIRE_CMD_READ_TABLE, 7, rq, 4, rep);
    assert_int_equal(n, 3 + (int)len);
    assert_memory_equal(rep + 3, tab, len);
    rq[0] = 0; /* the table in force: the default until the swap */
    rq[3] = 5;
    n = transact(&T, WIRE_CMD_READ_TABLE, 8, rq, 4, rep);
    assert_int_equal(n, 3 + 5);
    put16(rq + 1, WIRE_TABLE_BYTES(1u) - 2u);
    rq[3] = 10; /* the default table has WIRE_TABLE_BYTES(1) bytes: 2 from 2 before its end */
    n = transact(&T, WIRE_CMD_READ_TABLE, 9, rq, 4, rep);
    assert_int_equal(n, 3 + 2);
    assert_int_equal(rd16(rep + 1), WIRE_TABLE_BYTES(1u) - 2u);
    rq[0] = 2; /* no such buffer */
    assert_int_equal(transact(&T, WIRE_CMD_READ_TABLE, 10, rq, 4, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    /* one tap more does not fit the staging buffer */
    len = make_table(tab, CRANE_MAX_TAPS + 1, delays, gains, 0, 0, 20, 6);
    assert_int_not_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
}

/* COMMIT while a table is pending is BUSY and changes nothing; a COMMIT of a staged table that
 * fails validation is answered once, with the reason, and changes nothing either. */
static void commit_busy_and_invalid(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t delays[2] = {0, 4};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64], req[8], rep[260];
    fw_device_joystick(&T.dev, 2000);
    for (int k = 0; k < 3; k++) {
        fw_device_tick(&T.dev);
    }
    uint32_t len = make_table(tab, 2, delays, gains, 0, 0, 50, 3);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    assert_int_equal(fw_device_pending(&T.dev), 1); /* input still moving: not idle */
    uint32_t programs = T.np.flash.programs;
    uint32_t len2 = make_table(tab, 2, delays, gains, 0, 0, 50, 4);
    assert_int_equal(load_via_protocol(&T, tab, len2), WIRE_ERR_BUSY);
    assert_int_equal(T.np.flash.programs, programs);
    fw_device_joystick(&T.dev, 0);
    for (int k = 0; k < 100 && fw_device_pending(&T.dev); k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_active_sequence(&T.dev), 3);
    /* gains not summing to 1.0, CRC resealed: staged fine, refused at COMMIT */
    const uint16_t badg[2] = {16384, 16383};
    len = make_table(tab, 2, delays, badg, 0, 0, 50, 8);
    uint8_t pl[120];
    put16(pl, 0);
    memcpy(pl + 2, tab, len);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, pl, 2 + len - 4, rep), WIRE_WRITE_TABLE_REP_SIZE);
    assert_int_equal(rep[WIRE_WRITE_TABLE_REP_OFF_STATUS], WIRE_ERR_OK); /* the reply echoes the chunk */
    assert_int_equal(rd16(rep + WIRE_WRITE_TABLE_REP_OFF_OFFSET), 0);
    assert_int_equal(rep[WIRE_WRITE_TABLE_REP_OFF_LENGTH], len - 4);
    for (uint32_t k = len - 4; k < len + 8; k++) { /* the chunk's bytes and none after them */
        assert_int_equal(T.dev.staging[k], 0);
    }
    put16(pl, len - 4); /* a second chunk: offset and length echoed */
    memcpy(pl + 2, tab + len - 4, 4);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 3, pl, 2 + 4, rep), WIRE_WRITE_TABLE_REP_SIZE);
    assert_int_equal(rd16(rep + WIRE_WRITE_TABLE_REP_OFF_OFFSET), len - 4);
    assert_int_equal(rep[WIRE_WRITE_TABLE_REP_OFF_LENGTH], 4);
    put16(req, len);
    put32(req + 2, ref_crc32(tab, len - 4));
    uint8_t f[32], out[600];
    feed_serial(&T, f, make_frame(f, WIRE_CMD_COMMIT, 2, req, 6));
    fw_device_poll(&T.dev);
    uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
    assert_int_equal(got, 6 + 1); /* one reply, status only */
    assert_int_equal(out[4], WIRE_ERR_BAD_GAIN_SUM);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    assert_int_equal(T.np.flash.programs, programs);
    assert_int_equal(fw_device_active_sequence(&T.dev), 3);
}

/* fw_device_tx_take in pieces of any size gives the same byte stream as in one piece, never
 * more than asked for (each piece into a buffer of exactly that size: ASan checks the bound). */
static void tx_take_in_small_pieces(void **st)
{
    (void)st;
    static tdev_t twin;
    uint8_t whole[4096], pieces[4096];
    uint32_t nw = 0, np = 0;
    for (int dev = 0; dev < 2; dev++) {
        tdev_t *t = dev ? &twin : &T;
        tdev_new(t);
        uint8_t on[2] = {1, 1}, f[16];
        feed_serial(t, f, make_frame(f, WIRE_CMD_TELEMETRY, 1, on, 2));
        fw_device_poll(&t->dev);
        for (int k = 0; k < 12; k++) {
            fw_device_joystick(&t->dev, (int16_t)(100 * k));
            fw_device_tick(&t->dev);
            if (k % 3 == 0) {
                feed_serial(t, f, make_frame(f, WIRE_CMD_INFO, (uint8_t)k, NULL, 0));
                fw_device_poll(&t->dev);
            }
        }
    }
    nw = fw_device_tx_take(&T.dev, whole, sizeof whole);
    assert_true(nw > 200);
    for (uint32_t size = 1; np < nw; size = size % 7u + 1u) {
        uint8_t *buf = test_malloc(size);
        uint32_t got = fw_device_tx_take(&twin.dev, buf, size);
        assert_true(got <= size);
        assert_true(got > 0);
        memcpy(pieces + np, buf, got);
        np += got;
        test_free(buf);
    }
    assert_int_equal(np, nw);
    assert_memory_equal(pieces, whole, nw);
    assert_int_equal(fw_device_tx_take(&twin.dev, pieces, sizeof pieces), 0);
}

/* Selecting an API mode takes effect at once and restarts the parser (a frame half received
 * in the old mode is forgotten); 1 and 2 are the only modes. */
static void api_mode_switch_restarts_parser(void **st)
{
    (void)st;
    tdev_new(&T);
    tdev_pair(&T, 0u);
    uint8_t d[40], x[100], rep[260];
    uint32_t n = make_rx(d, 1, 1, 0x7D11); /* escaped bytes in mode 2, raw in mode 1 */
    uint32_t m = make_xbee(x, d, n, 2);
    feed_radio(&T, x, 6); /* half a frame in mode 2 */
    fw_device_set_api_mode(&T.dev, 1);
    m = make_xbee(x, d, n, 1);
    feed_radio(&T, x, m);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0x7D11);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 1);
    n = make_rx(d, 1, 2, 0x137E);
    m = make_xbee(x, d, n, 1);
    feed_radio(&T, x, 5); /* half a frame in mode 1 */
    fw_device_set_api_mode(&T.dev, 2);
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 1, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_RADIO_API_MODE], 2);
    m = make_xbee(x, d, n, 2);
    feed_radio(&T, x, m);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0x137E);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 2);
    fw_device_set_api_mode(&T.dev, 3);
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 2, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_RADIO_API_MODE], 2);
}

/* A one-tap table (the smallest) is found in flash at boot like any other. */
static void one_tap_table_survives_reboot(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t delays[1] = {0};
    const uint16_t gains[1] = {32768};
    uint8_t tab[64];
    uint32_t len = make_table(tab, 1, delays, gains, 31, 0, 30, 21);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    tdev_boot(&T);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_OK);
    assert_int_equal(fw_device_active_slot(&T.dev), 0);
    assert_int_equal(fw_device_active_sequence(&T.dev), 21);
}

/* The built-in table (no valid flash) is exactly: one tap of gain 1.0 at delay 0, qualify 0,
 * deadband 0, link timeout = 100 ms rounded to ticks (at most 65535 and at most 1 s), flags
 * NO_DRIVE, sequence 0, a valid CRC:
 * compared byte for byte with an image built independently, for several tick periods. */
static void default_table_image(void **st)
{
    (void)st;
    const uint32_t ticks_us[] = {5000, 1000, 3000, 6000, 7000, 40000, 1, 250000, 1500000};
    for (unsigned c = 0; c < sizeof ticks_us / sizeof ticks_us[0]; c++) {
        uint32_t tick = ticks_us[c];
        memset(&T, 0, sizeof T);
        memset(T.flash, 0xFF, sizeof T.flash);
        fw_native_port_ram(&T.np, T.flash, SLOT, tick);
        assert_int_equal(fw_device_init(&T.dev, &T.np.port), WIRE_ERR_BAD_MAGIC); /* erased slots */
        assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_BAD_MAGIC);
        double want = 100000.0 / (double)tick + 0.5;
        uint32_t timeout = want >= 65535.0 ? 65535u : want < 1.0 ? 1u : (uint32_t)want; /* 1..65535 ticks */
        if ((double)timeout * (double)tick > 1e6) {
            timeout = 1000000u / tick; /* never above 1 s: 0 ticks on a tick above 1 s */
        }
        const uint16_t delays[1] = {0};
        const uint16_t gains[1] = {32768};
        uint8_t ref[64], rep[260];
        uint32_t len = make_table(ref, 1, delays, gains, 0, 0, (uint16_t)timeout, 0);
        put32(ref + 8, tick);
        put16(ref + 18, 2); /* NO_DRIVE */
        reseal(ref, len);
        uint8_t rq[4] = {0, 0, 0, 255};
        int n = transact(&T, WIRE_CMD_READ_TABLE, 1, rq, 4, rep);
        assert_int_equal(n, 3 + (int)len);
        assert_memory_equal(rep + 3, ref, len);
        assert_int_equal(fw_table_validate(rep + 3, len, tick), WIRE_ERR_OK);
    }
}

/* A COMMIT whose flash programming fails is answered once with FLASH_ERROR and changes
 * nothing: no table pending, the table in force stays, also after a reboot. */
static void commit_flash_error_changes_nothing(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t delays[2] = {0, 4};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64];
    uint32_t len = make_table(tab, 2, delays, gains, 0, 0, 50, 3);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    for (int k = 0; k < 100 && fw_device_pending(&T.dev); k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_active_sequence(&T.dev), 3);
    len = make_table(tab, 2, delays, gains, 0, 0, 50, 4);
    uint8_t pl[120], req[8], rep[260], f[32], out[600];
    put16(pl, 0);
    memcpy(pl + 2, tab, len);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, pl, 2 + len, rep), WIRE_WRITE_TABLE_REP_SIZE);
    fw_native_flash_cut_after(&T.np, 0); /* the board dies at the first programmed byte */
    put16(req, len);
    put32(req + 2, ref_crc32(tab, len - 4));
    feed_serial(&T, f, make_frame(f, WIRE_CMD_COMMIT, 2, req, 6));
    fw_device_poll(&T.dev);
    assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), 6 + 1); /* one reply, status only */
    assert_int_equal(out[4], WIRE_ERR_FLASH_ERROR);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    for (int k = 0; k < 100; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_active_sequence(&T.dev), 3);
    fw_native_flash_cut_after(&T.np, -1);
    tdev_boot(&T);
    assert_int_equal(fw_device_active_sequence(&T.dev), 3);
}

/* The flash work runs only as COMMIT queues it: for a table slot not in force, with no table
 * pending. A queued work that breaks that (white-box: COMMIT never queues one) is answered
 * FLASH_ERROR with its request's sequence and writes no flash slot: the slot in force keeps its
 * table across a reboot, the pairing slots are never programmed as a table. */
static uint8_t g_pair_mem[2u * FW_NATIVE_PAIR_SLOT_BYTES];
static void flash_work_refused_unless_as_queued(void **st)
{
    (void)st;
    const uint16_t delays[2] = {0, 4};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64], pl[120], rep[260], out[64];
    for (unsigned c = 0; c < 4u; c++) {
        tdev_new(&T);
        uint32_t len = make_table(tab, 2, delays, gains, 0, 0, 50, 3);
        assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
        for (int k = 0; k < 100 && fw_device_pending(&T.dev); k++) {
            fw_device_tick(&T.dev);
        }
        const uint8_t in_force = T.dev.slot_of[T.dev.active_idx];
        assert_true(in_force <= 1u);
        len = make_table(tab, 2, delays, gains, 0, 0, 50, 4);
        put16(pl, 0);
        memcpy(pl + 2, tab, len);
        assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, pl, 2 + len, rep), WIRE_WRITE_TABLE_REP_SIZE);
        T.dev.flash_queued = 1u;
        T.dev.flash_req_seq = 9u;
        T.dev.flash_slot = (uint8_t)(1u - in_force); /* as COMMIT queues it, but for the case's break: */
        if (c == 0u) {
            T.dev.flash_slot = in_force; /* the slot in force */
        } else if (c == 1u) {
            T.dev.pending = 1u; /* a table already pending */
        } else if (c == 2u) {
            T.dev.flash_slot = 2u; /* a pairing slot, which this port now has: it must keep its bytes */
            memset(g_pair_mem, 0xA5, sizeof g_pair_mem);
            fw_native_port_pair(&T.np, g_pair_mem);
        } else {
            T.dev.active_idx = 2u; /* no table in force */
        }
        fw_device_poll(&T.dev);
        assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), 6 + 1); /* one reply, status only */
        assert_int_equal(out[2], (uint8_t)(WIRE_CMD_COMMIT | WIRE_SERIAL_REPLY_BIT));
        assert_int_equal(out[3], 9);
        assert_int_equal(out[4], WIRE_ERR_FLASH_ERROR);
        assert_int_equal(T.dev.flash_queued, 0);
        for (unsigned k = 0; c == 2u && k < sizeof g_pair_mem; k++) {
            assert_int_equal(g_pair_mem[k], 0xA5); /* never erased nor programmed */
        }
        tdev_boot(&T); /* both table slots as before: the table of sequence 3 again */
        assert_int_equal(fw_device_active_sequence(&T.dev), 3);
    }
}

/* A port that trusts the core: it programs whatever it is asked to, and records the extent. */
#define SMALL_SLOT WIRE_TABLE_BYTES(3u) /* a slot that holds a 3-tap table exactly */
static uint8_t g_small[2][SMALL_SLOT];
static uint32_t g_small_extent;
static int small_erase(void *ctx, unsigned slot)
{
    (void)ctx;
    memset(g_small[slot & 1u], 0xFF, SMALL_SLOT);
    return 0;
}
static int small_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data, uint32_t len)
{
    (void)ctx;
    if (offset + len > g_small_extent) {
        g_small_extent = offset + len;
    }
    for (uint32_t i = 0; i < len && offset + i < SMALL_SLOT; i++) {
        g_small[slot & 1u][offset + i] &= data[i];
    }
    return 0;
}
static const uint8_t *small_read(void *ctx, unsigned slot)
{
    (void)ctx;
    return g_small[slot & 1u];
}

/* A table larger than the port's flash slot is refused (FLASH_ERROR) without asking the port
 * to program past the slot; one that fits is programmed and verified. */
static void commit_larger_than_slot(void **st)
{
    (void)st;
    static tdev_t t;
    memset(&t, 0, sizeof t);
    memset(g_small, 0xFF, sizeof g_small);
    g_small_extent = 0;
    fw_port_t p;
    memset(&p, 0, sizeof p);
    p.slot_size = SMALL_SLOT;
    p.flash_erase = small_erase;
    p.flash_program = small_program;
    p.flash_read = small_read;
    p.tick_us = TICK_US;
    fw_device_init(&t.dev, &p);
    const uint16_t delays[4] = {0, 2, 4, 6};
    const uint16_t gains[4] = {8192, 8192, 8192, 8192};
    uint8_t tab[64];
    uint32_t len = make_table(tab, 4, delays, gains, 0, 0, 50, 3); /* 4 taps: one more than fits */
    assert_int_equal(load_via_protocol(&t, tab, len), WIRE_ERR_FLASH_ERROR);
    assert_true(g_small_extent <= SMALL_SLOT);
    assert_int_equal(fw_device_pending(&t.dev), 0);
    const uint16_t g3[3] = {16384, 8192, 8192};
    len = make_table(tab, 3, delays, g3, 0, 0, 50, 4); /* 3 taps: fits exactly */
    assert_int_equal(len, SMALL_SLOT);
    assert_int_equal(load_via_protocol(&t, tab, len), WIRE_ERR_OK);
    assert_int_equal(g_small_extent, SMALL_SLOT);
    assert_int_equal(fw_device_pending(&t.dev), 1);
}

/* A port with no services at all (NULL): the default tick, the built-in table, tables in RAM. */
static void init_without_port(void **st)
{
    (void)st;
    memset(&T, 0, sizeof T);
    assert_int_equal(fw_device_init(&T.dev, NULL), WIRE_ERR_FLASH_ERROR); /* no flash to load from */
    uint8_t rep[260];
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 1, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_int_equal(rd32(rep + WIRE_INFO_REP_OFF_TICK_US), WIRE_TICK_DEFAULT_PERIOD_US);
    fw_device_joystick(&T.dev, 777);
    assert_int_equal(fw_device_tick(&T.dev), 0); /* the built-in table does not drive */
    assert_int_equal(fw_device_input(&T.dev), 777);
    assert_int_equal(fw_device_active_slot(&T.dev), 0xFF);
    /* no flash: a COMMIT keeps the table in RAM, and it comes into force */
    fw_device_joystick(&T.dev, 0);
    for (int k = 0; k < 30; k++) {
        fw_device_tick(&T.dev);
    }
    const uint16_t delays[2] = {0, 2};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64];
    uint32_t len = make_table(tab, 2, delays, gains, 0, 0, 50, 7);
    put32(tab + 8, WIRE_TICK_DEFAULT_PERIOD_US);
    reseal(tab, len);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    for (int k = 0; k < 10 && fw_device_pending(&T.dev); k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_active_sequence(&T.dev), 7);
    fw_device_joystick(&T.dev, 1000);
    assert_int_equal(fw_device_tick(&T.dev), 500); /* half the first tap */
}

/* Flash slots the port cannot show (flash_read NULL) are skipped: none readable is
 * FLASH_ERROR with the built-in table; a readable valid one is loaded. */
static const uint8_t *g_slots[2];
static const uint8_t *pick_read(void *ctx, unsigned slot)
{
    (void)ctx;
    return slot < 2u ? g_slots[slot] : NULL;
}
static void init_skips_unreadable_slots(void **st)
{
    (void)st;
    static fw_device_t dev;
    fw_port_t p;
    memset(&p, 0, sizeof p);
    p.slot_size = SLOT;
    p.flash_read = pick_read;
    p.tick_us = TICK_US;
    g_slots[0] = g_slots[1] = NULL;
    assert_int_equal(fw_device_init(&dev, &p), WIRE_ERR_FLASH_ERROR);
    assert_int_equal(fw_device_last_error(&dev), WIRE_ERR_FLASH_ERROR); /* init's result, for STATUS */
    assert_int_equal(fw_device_active_slot(&dev), 0xFF);
    static uint8_t img[SLOT];
    memset(img, 0xFF, sizeof img);
    const uint16_t delays[1] = {0};
    const uint16_t gains[1] = {32768};
    make_table(img, 1, delays, gains, 0, 0, 20, 12);
    g_slots[1] = img;
    assert_int_equal(fw_device_init(&dev, &p), WIRE_ERR_OK);
    assert_int_equal(fw_device_active_slot(&dev), 1);
    assert_int_equal(fw_device_active_sequence(&dev), 12);
    /* the same valid table in both slots (not reachable through COMMIT): slot A is kept */
    g_slots[0] = img;
    assert_int_equal(fw_device_init(&dev, &p), WIRE_ERR_OK);
    assert_int_equal(fw_device_active_slot(&dev), 0);
}

/* A slot smaller than the largest table is never read past its end, even when its header
 * claims more taps than fit (the image is then rejected by its length). */
static uint8_t g_tight[2][SMALL_SLOT];
static const uint8_t *tight_read(void *ctx, unsigned slot)
{
    (void)ctx;
    return g_tight[slot & 1u];
}
static void init_reads_only_the_slot(void **st)
{
    (void)st;
    static fw_device_t dev;
    fw_port_t p;
    memset(&p, 0, sizeof p);
    p.slot_size = SMALL_SLOT;
    p.flash_read = tight_read;
    p.tick_us = TICK_US;
    memset(g_tight, 0xFF, sizeof g_tight);
    const uint16_t delays[4] = {0, 2, 4, 6};
    const uint16_t gains[4] = {8192, 8192, 8192, 8192};
    uint8_t tab[64];
    make_table(tab, 4, delays, gains, 0, 0, 50, 3); /* 44 bytes: claims more than the 40 of a slot */
    memcpy(g_tight[1], tab, SMALL_SLOT);   /* slot B is last in memory: reading past it is caught */
    memcpy(g_tight[0], tab, SMALL_SLOT);
    assert_int_equal(fw_device_init(&dev, &p), WIRE_ERR_BAD_LENGTH);
    assert_int_equal(fw_device_active_slot(&dev), 0xFF);
    g_tight[0][4] = 9; /* a wrong layout version is reported as such, whatever the length */
    assert_int_equal(fw_device_init(&dev, &p), WIRE_ERR_BAD_VERSION);
    /* slots smaller than a header: nothing read past them */
    static uint8_t tiny[2][4];
    memset(tiny, 0xFF, sizeof tiny);
    g_slots[0] = tiny[0];
    g_slots[1] = tiny[1];
    p.flash_read = pick_read;
    p.slot_size = 4;
    assert_int_equal(fw_device_init(&dev, &p), WIRE_ERR_BAD_LENGTH);
}

/* Parse a TX byte stream into frames: each must have SYNC, a LEN, a good CRC-16. Returns the count. */
static uint32_t whole_frames(const uint8_t *b, uint32_t n)
{
    uint32_t i = 0, frames = 0;
    while (i < n) {
        assert_int_equal(b[i], WIRE_SERIAL_SYNC);
        uint32_t len = b[i + 1];
        assert_true(i + len + 4u <= n);
        assert_int_equal(fw_crc16(b + i + 1, len + 1u), (uint16_t)(b[i + len + 2] | b[i + len + 3] << 8));
        i += len + 4u;
        frames++;
    }
    return frames;
}

/* The telemetry queue at its exact limit: a sample frame is queued when the free space is
 * exactly its size and dropped (counted) when one byte short, never written over unsent bytes. */
static void telemetry_queue_exact_limit(void **st)
{
    (void)st;
    const uint32_t frame = FW_TELEM_SAMPLE_BYTES + 6u;
    for (uint32_t shortfall = 0; shortfall <= 1u; shortfall++) {
        tdev_new(&T);
        uint8_t on[2] = {1, 1}, rep[260];
        assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 1, on, 2, rep), 1);
        uint32_t fit = FW_TX_TELEM_BYTES / frame;
        for (uint32_t k = 0; k < fit + 1u; k++) {
            fw_device_tick(&T.dev);
        }
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_TELEMETRY_DROPPED), 1);
        /* take bytes until exactly frame - shortfall bytes are free */
        uint8_t stream[2 * FW_TX_TELEM_BYTES];
        uint32_t freed = frame - shortfall - (FW_TX_TELEM_BYTES - fit * frame);
        uint32_t got = fw_device_tx_take(&T.dev, stream, freed);
        assert_int_equal(got, freed);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_TELEMETRY_DROPPED), 1u + shortfall);
        got += fw_device_tx_take(&T.dev, stream + got, sizeof stream - got);
        assert_int_equal(whole_frames(stream, got), fit + 1u - shortfall);
    }
}

/* A frame once started is sent to its end: a reply queued while a telemetry frame is half
 * taken comes after that frame, not inside it (replies go first only between frames). */
static void frames_never_interleave(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t on[2] = {1, 1}, rep[260], f[16], stream[600];
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 1, on, 2, rep), 1);
    fw_device_tick(&T.dev); /* one telemetry frame queued */
    uint32_t got = fw_device_tx_take(&T.dev, stream, 5);
    assert_int_equal(got, 5);
    feed_serial(&T, f, make_frame(f, WIRE_CMD_INFO, 2, NULL, 0));
    fw_device_poll(&T.dev); /* a reply queued behind the half-sent frame */
    got += fw_device_tx_take(&T.dev, stream + got, sizeof stream - got);
    assert_int_equal(whole_frames(stream, got), 2);
    assert_int_equal(stream[2], WIRE_ASYNC_TELEMETRY_SAMPLE);
    assert_int_equal(stream[FW_TELEM_SAMPLE_BYTES + 6 + 2], WIRE_CMD_INFO | WIRE_SERIAL_REPLY_BIT);
}

/* The deadband (docs/protocol.md): |input| below deadband_q15 reads as zero, |input| equal to it
 * passes unchanged, on both sides of zero. */
static void deadband_boundary(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t delays[1] = {0};
    const uint16_t gains[1] = {32768};
    uint8_t tab[64];
    uint32_t len = make_table(tab, 1, delays, gains, 0, 100, 50, 2);
    assert_int_equal(load_via_protocol(&T, tab, len), WIRE_ERR_OK);
    for (int k = 0; k < 10 && fw_device_pending(&T.dev); k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_pending(&T.dev), 0);
    const int16_t in[] = {100, 99, -99, -100, 0, 1, -1, 32767, -32767};
    const int16_t want[] = {100, 0, 0, -100, 0, 0, 0, 32767, -32767};
    for (unsigned i = 0; i < sizeof in / sizeof in[0]; i++) {
        fw_device_joystick(&T.dev, in[i]);
        assert_int_equal(fw_device_tick(&T.dev), want[i]);
        assert_int_equal(fw_device_input(&T.dev), want[i]);
    }
}

static void load_and_swap(tdev_t *t, const uint8_t *tab, uint32_t len)
{
    assert_int_equal(load_via_protocol(t, tab, len), WIRE_ERR_OK);
    for (int k = 0; k < 3000 && fw_device_pending(&t->dev); k++) {
        fw_device_tick(&t->dev);
    }
    assert_int_equal(fw_device_pending(&t->dev), 0);
}

/* A table of CRANE_MAX_TAPS taps in force convolves exactly those taps: a held input comes out
 * exactly (the gains sum to 1.0), whichever table buffer it was loaded into. */
static void largest_table_output_exact(void **st)
{
    (void)st;
    tdev_new(&T);
    uint16_t delays[CRANE_MAX_TAPS], gains[CRANE_MAX_TAPS];
    for (unsigned i = 0; i < CRANE_MAX_TAPS; i++) {
        delays[i] = (uint16_t)(3 * i);
        gains[i] = 32768 / CRANE_MAX_TAPS;
    }
    uint8_t tab[WIRE_TABLE_HEADER_SIZE + 4 * CRANE_MAX_TAPS + 4];
    const uint16_t d2[2] = {0, 1};
    const uint16_t g2[2] = {16384, 16384};
    for (uint32_t round = 0; round < 2; round++) {
        uint32_t len = make_table(tab, 2, d2, g2, 0, 0, 200, 10 + 2 * round); /* a small one first */
        load_and_swap(&T, tab, len);
        len = make_table(tab, CRANE_MAX_TAPS, delays, gains, 0, 0, 200, 11 + 2 * round);
        load_and_swap(&T, tab, len);
        for (int k = 0; k < 3 * CRANE_MAX_TAPS + 5; k++) {
            fw_device_joystick(&T.dev, 30000);
            fw_device_tick(&T.dev);
        }
        assert_int_equal(fw_device_output(&T.dev), 30000);
        fw_device_joystick(&T.dev, -30000);
        for (int k = 0; k < 3 * CRANE_MAX_TAPS + 5; k++) {
            fw_device_joystick(&T.dev, -30000);
            fw_device_tick(&T.dev);
        }
        assert_int_equal(fw_device_output(&T.dev), -30000);
        fw_device_joystick(&T.dev, 0);
        for (int k = 0; k < 3 * CRANE_MAX_TAPS + 5; k++) {
            fw_device_tick(&T.dev);
        }
    }
}

/* A telemetry sample (docs/protocol.md TELEMETRY_SAMPLE: unasked, SEQ 0) carries the tick, the
 * state, the accepted input and the output of the tick that queued it. */
static void telemetry_sample_content(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t d2[2] = {0, 4};
    const uint16_t g2[2] = {16384, 16384};
    uint8_t tab[64], rep[260], out[64];
    load_and_swap(&T, tab, make_table(tab, 2, d2, g2, 0, 0, 50, 5));
    uint8_t on[2] = {1, 1};
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 1, on, 2, rep), 1);
    for (int k = 0; k < 12; k++) {
        fw_device_joystick(&T.dev, (int16_t)(k < 8 ? 1000 * (k + 1) : 0));
        fw_device_tick(&T.dev);
        uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
        assert_int_equal(got, FW_TELEM_SAMPLE_BYTES + 6u);
        assert_int_equal(whole_frames(out, got), 1);
        assert_int_equal(out[2], WIRE_ASYNC_TELEMETRY_SAMPLE);
        assert_int_equal(out[3], 0); /* SEQ 0 */
        const uint8_t *p = out + 4;
        assert_int_equal(rd32(p + WIRE_TELEMETRY_SAMPLE_OFF_TICK), fw_device_ticks(&T.dev) - 1u);
        assert_int_equal(p[WIRE_TELEMETRY_SAMPLE_OFF_STATE], fw_device_state(&T.dev));
        assert_int_equal((int16_t)rd16(p + WIRE_TELEMETRY_SAMPLE_OFF_INPUT), fw_device_input(&T.dev));
        assert_int_equal((int16_t)rd16(p + WIRE_TELEMETRY_SAMPLE_OFF_OUTPUT), fw_device_output(&T.dev));
        if (k >= 4 && k < 8) {
            assert_int_not_equal(fw_device_input(&T.dev), fw_device_output(&T.dev)); /* swaps would show */
        }
    }
}

/* A COMMIT that does not name the staged table (wrong length or CRC) is answered once with
 * COMMIT_MISMATCH and changes nothing, even when the staged bytes are a valid table; a staged
 * image too short to hold a CRC is a mismatch, one that holds only a CRC is BAD_LENGTH. */
static void commit_mismatch_changes_nothing(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t delays[2] = {0, 4};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64], pl[120], req[8], rep[260], f[32], out[600];
    uint32_t len = make_table(tab, 2, delays, gains, 0, 0, 50, 3);
    put16(pl, 0);
    memcpy(pl + 2, tab, len);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, pl, 2 + len, rep), WIRE_WRITE_TABLE_REP_SIZE);
    const uint32_t lens[2] = {len, len - 1};
    const uint32_t crcs[2] = {ref_crc32(tab, len - 4) ^ 1u, ref_crc32(tab, len - 4)};
    for (int c = 0; c < 2; c++) {
        put16(req, lens[c]);
        put32(req + 2, crcs[c]);
        feed_serial(&T, f, make_frame(f, WIRE_CMD_COMMIT, (uint8_t)(2 + c), req, 6));
        for (int k = 0; k < 5; k++) {
            fw_device_poll(&T.dev);
            fw_device_tick(&T.dev);
        }
        assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), 6 + 1); /* one reply, status only */
        assert_int_equal(out[4], WIRE_ERR_COMMIT_MISMATCH);
        assert_int_equal(fw_device_pending(&T.dev), 0);
        assert_int_equal(T.np.flash.programs, 0);
        assert_int_equal(fw_device_active_slot(&T.dev), 0xFF);
    }
    /* 3 bytes staged: too short for a CRC; 4 bytes whose "CRC of nothing" (0) matches: BAD_LENGTH */
    for (uint32_t n = 3; n <= 4; n++) {
        put16(pl, 0);
        memset(pl + 2, 0, n);
        assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 4, pl, 2 + n, rep), WIRE_WRITE_TABLE_REP_SIZE);
        put16(req, n);
        put32(req + 2, 0);
        assert_int_equal(transact(&T, WIRE_CMD_COMMIT, 5, req, 6, rep), 1);
        assert_int_equal(rep[0], n == 3 ? WIRE_ERR_COMMIT_MISMATCH : WIRE_ERR_BAD_LENGTH);
    }
}

/* Every command refuses a payload of the wrong length with BAD_REQUEST (status only); a
 * WRITE_TABLE chunk of no data is a valid chunk. */
static void request_lengths(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t pl[16], rep[260];
    memset(pl, 0, sizeof pl);
    const struct { uint8_t cmd; uint32_t len; } bad[] = {
        {WIRE_CMD_INFO, 1}, {WIRE_CMD_READ_TABLE, 3}, {WIRE_CMD_READ_TABLE, 5}, {WIRE_CMD_WRITE_TABLE, 1},
        {WIRE_CMD_WRITE_TABLE, 0}, {WIRE_CMD_COMMIT, 5}, {WIRE_CMD_COMMIT, 7}, {WIRE_CMD_STATUS, 1},
        {WIRE_CMD_TELEMETRY, 3}, {WIRE_CMD_JOYSTICK, 1}, {WIRE_CMD_JOYSTICK, 3}, {WIRE_CMD_RESET_COUNTERS, 1},
    };
    for (unsigned i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(transact(&T, bad[i].cmd, (uint8_t)i, pl, bad[i].len, rep), 1);
        assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    }
    put16(pl, 0);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 50, pl, 2, rep), WIRE_WRITE_TABLE_REP_SIZE);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    assert_int_equal(rep[WIRE_WRITE_TABLE_REP_OFF_LENGTH], 0);
}

/* A port whose flash work stalls the tick: a COMMIT waits while the net moves, and is answered
 * FLASH_ERROR once, after FW_FLASH_IDLE_WAIT_US of ticks in motion; other frames wait behind it
 * and are then served. At rest the same COMMIT runs at once. */
static void commit_waits_for_rest(void **st)
{
    (void)st;
    tdev_new_stalling(&T);
    const uint16_t delays[2] = {0, 4};
    const uint16_t gains[2] = {16384, 16384};
    uint8_t tab[64], pl[120], req[8], rep[260], f[32], out[600];
    uint32_t len = make_table(tab, 2, delays, gains, 0, 0, 50, 3);
    put16(pl, 0);
    memcpy(pl + 2, tab, len);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, pl, 2 + len, rep), WIRE_WRITE_TABLE_REP_SIZE);
    fw_device_joystick(&T.dev, 3000);
    fw_device_tick(&T.dev);
    put16(req, len);
    put32(req + 2, ref_crc32(tab, len - 4));
    feed_serial(&T, f, make_frame(f, WIRE_CMD_COMMIT, 2, req, 6));
    feed_serial(&T, f, make_frame(f, WIRE_CMD_INFO, 3, NULL, 0));
    const uint32_t wait = FW_FLASH_IDLE_WAIT_US / TICK_US;
    uint32_t commits = 0, infos = 0, at = 0, info_at = 0;
    for (uint32_t k = 0; k < wait + 20u; k++) {
        fw_device_joystick(&T.dev, 3000); /* in motion all along */
        fw_device_tick(&T.dev);
        fw_device_poll(&T.dev);
        uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
        for (uint32_t i = 0; i < got; i += out[i + 1] + 4u) {
            if (out[i + 2] == (WIRE_CMD_COMMIT | WIRE_SERIAL_REPLY_BIT)) {
                commits++;
                at = k;
                assert_int_equal(out[i + 4], WIRE_ERR_FLASH_ERROR);
            }
            if (out[i + 2] == (WIRE_CMD_INFO | WIRE_SERIAL_REPLY_BIT)) {
                infos++;
                info_at = k;
            }
        }
    }
    assert_int_equal(commits, 1);
    assert_int_equal(infos, 1);
    assert_int_equal(info_at, at); /* the frame behind it is served in the same poll */
    assert_true(at + 2u >= wait && at <= wait + 2u);
    assert_int_equal(T.np.flash.programs, 0);
    /* at rest: runs at once */
    fw_device_joystick(&T.dev, 0);
    for (int k = 0; k < 20; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
    assert_int_equal(transact(&T, WIRE_CMD_COMMIT, 4, req, 6, rep), WIRE_COMMIT_REP_SIZE);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    assert_int_equal(T.np.flash.programs, 1);
}

/* A frame is executed when the reply queue has room for the largest reply
 * (WIRE_SERIAL_MAX_FRAME bytes), exactly (the staging filled with a single table's largest image): with 258 bytes of replies waiting (254 free) the next
 * request is answered at once, with 259 waiting it waits for the host to take them. */
static void reply_queue_room_boundary(void **st)
{
    (void)st;
    for (uint32_t extra = 0; extra <= 1u; extra++) {
        tdev_new(&T);
        uint8_t pl[2 + FW_SINGLE_MAX_BYTES], rep[260], f[32], out[600];
        put16(pl, 0);
        memset(pl + 2, 0x5A, FW_SINGLE_MAX_BYTES);
        assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, pl, 2 + 100, rep), WIRE_WRITE_TABLE_REP_SIZE);
        put16(pl, 100);
        assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 2, pl, 2 + FW_SINGLE_MAX_BYTES - 100, rep),
                         WIRE_WRITE_TABLE_REP_SIZE);
        /* two READ_TABLE replies of 6 + 3 + n bytes: (9 + FW_SINGLE_MAX_BYTES) + the rest of 258 (+ 1)
         * bytes waiting */
        const uint8_t n1 = FW_SINGLE_MAX_BYTES, n2 = (uint8_t)(258u - (9u + FW_SINGLE_MAX_BYTES) - 9u + extra);
        uint8_t rq[4] = {1, 0, 0, n1};
        feed_serial(&T, f, make_frame(f, WIRE_CMD_READ_TABLE, 3, rq, 4));
        rq[3] = n2;
        feed_serial(&T, f, make_frame(f, WIRE_CMD_READ_TABLE, 4, rq, 4));
        assert_int_equal(fw_device_poll(&T.dev), 2);
        feed_serial(&T, f, make_frame(f, WIRE_CMD_INFO, 5, NULL, 0));
        assert_int_equal(fw_device_poll(&T.dev), extra ? 0 : 1);
        uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
        assert_int_equal(whole_frames(out, got), extra ? 2u : 3u);
        assert_int_equal(fw_device_poll(&T.dev), extra ? 1 : 0); /* room now */
    }
}

/* Only RX64 (0x80) and RX16 (0x81) frames carry joystick payloads: another frame type with an
 * RX16-shaped body and a valid joystick payload is dropped and counted (0x82/0x83 are I/O sample
 * frames, and that body is not a valid I/O sample: test_io_samples.c). */
static void radio_other_frame_types_dropped(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint8_t types[] = {0x82, 0x83, 0x90, 0x00, 0x7F, 0xFF};
    for (unsigned i = 0; i < sizeof types; i++) {
        uint8_t d[40], x[100];
        uint32_t n = make_rx(d, 0, (uint16_t)i, 1111);
        d[0] = types[i];
        feed_radio(&T, x, make_xbee(x, d, n, 2));
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), i + 1u);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 0);
    }
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0);
}

/* In API mode 2 only a raw 0x7E starts a frame: outside a frame, an escaped 0x7E (0x7D 0x5E) is
 * noise like any other byte, and the frame body after it is ignored (not a sample, not a drop). */
static void radio_escaped_delimiter_is_not_a_start(void **st)
{
    (void)st;
    tdev_new(&T);
    tdev_pair(&T, 0u);
    uint8_t d[40], x[100];
    uint32_t n = make_rx(d, 1, 1, 2222);
    uint32_t m = make_xbee(x, d, n, 2);
    fw_device_radio_byte(&T.dev, 0x7D);
    fw_device_radio_byte(&T.dev, 0x5E);
    feed_radio(&T, x + 1, m - 1);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 0);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 0);
    feed_radio(&T, x, m); /* the real frame after it */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 1);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 2222);
}

/* Mode 1 parses frames by their length: a 1-byte and a FW_XBEE_MAX_DATA-byte frame are frames
 * (dropped whole as no RX frame, even when their data is 0x7E bytes), one byte more is dropped
 * at its length, and so is a length with a nonzero high byte, whatever follows. */
static void radio_length_limits(void **st)
{
    (void)st;
    tdev_new(&T);
    fw_device_set_api_mode(&T.dev, 1);
    tdev_pair(&T, 0u);
    uint8_t d[FW_XBEE_MAX_DATA + 1], x[300], r[40];
    memset(d, 0x7E, sizeof d);
    uint32_t m = make_xbee(x, d, 1, 1);
    feed_radio(&T, x, m);
    fw_device_radio_byte(&T.dev, 0x00);
    fw_device_radio_byte(&T.dev, 0x00);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 1);
    m = make_xbee(x, d, FW_XBEE_MAX_DATA, 1);
    feed_radio(&T, x, m);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 2);
    memset(d, 0x00, sizeof d);
    m = make_xbee(x, d, FW_XBEE_MAX_DATA + 1, 1);
    feed_radio(&T, x, m);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 3);
    uint32_t n = make_rx(r, 1, 1, 3333); /* a valid RX64 body behind a length of 0x0100 + n */
    m = make_xbee(x, r, n, 1);
    x[1] = 0x01;
    feed_radio(&T, x, m);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 4);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 0);
    m = make_xbee(x, r, n, 1);
    feed_radio(&T, x, m);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 1);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 4);
}

/* A table image exactly one header long is judged on its header (its magic first), one byte
 * shorter is BAD_LENGTH. */
static void table_header_length(void **st)
{
    (void)st;
    uint8_t h[WIRE_TABLE_HEADER_SIZE];
    memset(h, 0, sizeof h);
    assert_int_equal(fw_table_validate(h, WIRE_TABLE_HEADER_SIZE, TICK_US), WIRE_ERR_BAD_MAGIC);
    assert_int_equal(fw_table_validate(h, WIRE_TABLE_HEADER_SIZE - 1u, TICK_US), WIRE_ERR_BAD_LENGTH);
    /* delays must rise strictly from 0 at every tap, the second one included */
    uint8_t tab[64];
    const uint16_t gains[3] = {10000, 10000, 12768};
    const uint16_t bad[3][3] = {{0, 0, 5}, {0, 5, 5}, {1, 2, 3}};
    for (int c = 0; c < 3; c++) {
        uint32_t len = make_table(tab, 3, bad[c], gains, 0, 0, 20, 1);
        assert_int_equal(fw_table_validate(tab, len, TICK_US), WIRE_ERR_BAD_DELAYS);
    }
    const uint16_t good[3] = {0, 1, 2};
    assert_int_equal(fw_table_validate(tab, make_table(tab, 3, good, gains, 0, 0, 20, 1), TICK_US), WIRE_ERR_OK);
}

/* Rounding to nearest, ties up (docs/firmware.md), at the exact boundary: with gains 1 and 32767
 * the accumulator takes every residue, so acc = 16383 gives 0, acc = 16384 gives 1 and
 * acc = -16384 gives 0, -16385 gives -1. */
static void rounding_boundary(void **st)
{
    (void)st;
    tdev_new(&T);
    const uint16_t delays[2] = {0, 1};
    const uint16_t gains[2] = {1, 32767};
    uint8_t tab[64];
    load_and_swap(&T, tab, make_table(tab, 2, delays, gains, 0, 0, 50, 2));
    const int16_t x[] = {16383, 0, 16384, 0, -16384, 0, -16385, 0};
    /* floor((x[n] + 32767 x[n-1] + 2^14) / 2^15), computed apart (exact integers) */
    const int16_t want[] = {0, 16383, 1, 16384, 0, -16383, -1, -16384};
    for (unsigned i = 0; i < sizeof x / sizeof x[0]; i++) {
        fw_device_joystick(&T.dev, x[i]);
        assert_int_equal(fw_device_tick(&T.dev), want[i]);
    }
}

/* A fresh board with a one-tap table (gain 1.0 at delay 0, no qualify time, link timeout 50):
 * output = input. The erased-flash default drives nothing (NO_DRIVE), so tests of the input
 * path load this first. */
static void new_passthrough(tdev_t *t)
{
    tdev_new(t);
    const uint16_t delays[1] = {0};
    const uint16_t gains[1] = {32768};
    uint8_t tab[64];
    load_and_swap(t, tab, make_table(tab, 1, delays, gains, 0, 0, 50, 2));
}

/* A refused request changes nothing and is answered once (docs/protocol.md: one reply per
 * request): a JOYSTICK of INT16_MIN (not a joystick value) gets exactly one reply frame,
 * BAD_REQUEST, and posts no sample: the input stays at the last accepted value. */
static void joystick_int16_min_refused_once(void **st)
{
    (void)st;
    new_passthrough(&T);
    uint8_t f[16], pl[2];
    put16(pl, 1234u);
    feed_serial(&T, f, make_frame(f, WIRE_CMD_JOYSTICK, 1, pl, 2));
    uint32_t replies = 0;
    drain(&T, WIRE_CMD_JOYSTICK, &replies, NULL);
    assert_int_equal(replies, 1);
    assert_int_equal(fw_device_tick(&T.dev), 1234);
    put16(pl, 0x8000u); /* -32768 */
    feed_serial(&T, f, make_frame(f, WIRE_CMD_JOYSTICK, 2, pl, 2));
    fw_device_poll(&T.dev);
    uint8_t out[64];
    uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
    assert_int_equal(got, 7u); /* one frame: SYNC LEN CMD SEQ STATUS CRC16 */
    assert_int_equal(out[2], (uint8_t)(WIRE_CMD_JOYSTICK | WIRE_SERIAL_REPLY_BIT));
    assert_int_equal(out[3], 2);
    assert_int_equal(out[4], WIRE_ERR_BAD_REQUEST);
    assert_int_equal(fw_device_tick(&T.dev), 1234);
    assert_int_equal(fw_device_input(&T.dev), 1234);
}

/* The link watchdog's age saturates instead of wrapping: 2^32 ticks (248 days at 5 ms) without a
 * sample must not make the last one fresh again. White-box: the age is set just below
 * saturation (ticking 2^32 times is no test), then two ticks must leave it saturated and the input
 * zero; a wrap would read the held 1000 as fresh and drive again. */
static void sample_age_saturates(void **st)
{
    (void)st;
    new_passthrough(&T);
    fw_device_joystick(&T.dev, 1000);
    assert_int_equal(fw_device_tick(&T.dev), 1000);
    T.dev.sample_age = FW_TICKS_SATURATED - 1u;
    assert_int_equal(fw_device_tick(&T.dev), 0);
    assert_int_equal(T.dev.sample_age, FW_TICKS_SATURATED);
    assert_int_equal(fw_device_tick(&T.dev), 0);
    assert_int_equal(T.dev.sample_age, FW_TICKS_SATURATED);
    assert_int_equal(fw_device_input(&T.dev), 0);
}

/* The output stage saturates at +-32767 (a second line of defence: a validated table keeps
 * |Y| <= 32767 * 2^15, so this is white-box): an accumulator half an LSB beyond full scale, which
 * rounding alone would take to 32768 (-32768 as int16), reads full scale; half an LSB inside it
 * rounds normally (ties up). */
static void output_saturates_beyond_full_scale(void **st)
{
    (void)st;
    new_passthrough(&T);
    const int32_t full = 32767 * 32768;
    const int32_t half = 16384;
    const int32_t acc[] = {full + half, full, full - half - 1, -full - half, -full, -full + half};
    const int16_t want[] = {32767, 32767, 32766, -32767, -32767, -32766};
    for (unsigned i = 0; i < sizeof acc / sizeof acc[0]; i++) {
        T.dev.axis[0].y_acc = acc[i];
        assert_int_equal(fw_device_tick(&T.dev), want[i]);
    }
}

/* Y is kept within +-2^62 on the saturated paths (tick_deliver's y_kept: then Y += part, |part| <
 * 2^31, never overflows int64 for any table): an accumulator beyond the limit is set to it, one at
 * the limit or inside it is kept exactly, and the output reads full scale throughout. White-box:
 * no table reaches it in a test's ticks. */
static void accumulator_kept_within_limit(void **st)
{
    (void)st;
    new_passthrough(&T);
    const int64_t lim = (int64_t)1 << 62;
    const int64_t acc[] = {lim + 1, INT64_MAX, lim, lim - 1, -lim - 1, INT64_MIN + 1, -lim, -lim + 1};
    const int64_t kept[] = {lim, lim, lim, lim - 1, -lim, -lim, -lim, -lim + 1};
    const int16_t want[] = {32767, 32767, 32767, 32767, -32767, -32767, -32767, -32767};
    for (unsigned i = 0; i < sizeof acc / sizeof acc[0]; i++) {
        T.dev.axis[0].y_acc = acc[i];
        assert_int_equal(fw_device_tick(&T.dev), want[i]);
        assert_true(T.dev.axis[0].y_acc == kept[i]);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(rx_ring_exact_full),
        cmocka_unit_test(maximum_length_frame),
        cmocka_unit_test(stray_sync_before_good_frame),
        cmocka_unit_test(radio_sequence_wraps),
        cmocka_unit_test(overrun_limits),
        cmocka_unit_test(dac_gets_every_output),
        cmocka_unit_test(reset_counters_baseline),
        cmocka_unit_test(telemetry_arguments),
        cmocka_unit_test(bench_input_clamp),
        cmocka_unit_test(crc_null_is_empty),
        cmocka_unit_test(null_and_uninitialised_devices),
        cmocka_unit_test(default_api_mode_is_2),
        cmocka_unit_test(status_reports_every_field),
        cmocka_unit_test(info_reports_every_field),
        cmocka_unit_test(largest_table_and_partial_reads),
        cmocka_unit_test(commit_busy_and_invalid),
        cmocka_unit_test(tx_take_in_small_pieces),
        cmocka_unit_test(api_mode_switch_restarts_parser),
        cmocka_unit_test(one_tap_table_survives_reboot),
        cmocka_unit_test(default_table_image),
        cmocka_unit_test(commit_flash_error_changes_nothing),
        cmocka_unit_test(flash_work_refused_unless_as_queued),
        cmocka_unit_test(commit_larger_than_slot),
        cmocka_unit_test(init_without_port),
        cmocka_unit_test(init_skips_unreadable_slots),
        cmocka_unit_test(init_reads_only_the_slot),
        cmocka_unit_test(telemetry_queue_exact_limit),
        cmocka_unit_test(frames_never_interleave),
        cmocka_unit_test(deadband_boundary),
        cmocka_unit_test(largest_table_output_exact),
        cmocka_unit_test(telemetry_sample_content),
        cmocka_unit_test(commit_mismatch_changes_nothing),
        cmocka_unit_test(request_lengths),
        cmocka_unit_test(commit_waits_for_rest),
        cmocka_unit_test(reply_queue_room_boundary),
        cmocka_unit_test(radio_other_frame_types_dropped),
        cmocka_unit_test(radio_escaped_delimiter_is_not_a_start),
        cmocka_unit_test(radio_length_limits),
        cmocka_unit_test(table_header_length),
        cmocka_unit_test(rounding_boundary),
        cmocka_unit_test(joystick_int16_min_refused_once),
        cmocka_unit_test(sample_age_saturates),
        cmocka_unit_test(output_saturates_beyond_full_scale),
        cmocka_unit_test(accumulator_kept_within_limit),
    };
    return cmocka_run_group_tests_name("edges", tests, NULL, NULL);
}
