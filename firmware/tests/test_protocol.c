/* test_protocol.c - serial framing and commands, TX queues, the XBee radio parser. */
#include "fw_test_util.h"

static tdev_t T;

static void info_and_status(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t rep[260];
    int n = transact(&T, WIRE_CMD_INFO, 5, NULL, 0, rep);
    assert_int_equal(n, WIRE_INFO_REP_SIZE);
    assert_int_equal(rep[0], 0);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_BOARD], WIRE_BOARD_NATIVE);
    assert_int_equal(rep[WIRE_INFO_REP_OFF_MAX_TAPS] | rep[WIRE_INFO_REP_OFF_MAX_TAPS + 1] << 8, CRANE_MAX_TAPS);
    n = transact(&T, WIRE_CMD_STATUS, 6, NULL, 0, rep);
    assert_int_equal(n, WIRE_STATUS_REP_SIZE);
    assert_int_equal(rep[WIRE_STATUS_REP_OFF_ACTIVE_SLOT], 0xFF);
    /* a payload where none belongs: BAD_REQUEST, status only */
    uint8_t junk[3] = {1, 2, 3};
    n = transact(&T, WIRE_CMD_STATUS, 7, junk, 3, rep);
    assert_int_equal(n, 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    n = transact(&T, 0x33, 8, NULL, 0, rep);
    assert_int_equal(n, 1);
    assert_int_equal(rep[0], WIRE_ERR_UNKNOWN_COMMAND);
    uint8_t neg[2] = {0x00, 0x80}; /* -32768 is not a joystick value */
    n = transact(&T, WIRE_CMD_JOYSTICK, 9, neg, 2, rep);
    assert_int_equal(rep[0], WIRE_ERR_BAD_REQUEST);
    uint8_t v[2] = {0x10, 0x27}; /* 10000 */
    n = transact(&T, WIRE_CMD_JOYSTICK, 10, v, 2, rep);
    assert_int_equal(rep[0], 0);
    assert_int_equal(fw_device_tick(&T.dev), 0); /* the built-in table does not drive */
    assert_int_equal(fw_device_input(&T.dev), 10000);
}

static void bad_frames_dropped_and_counted(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t f[300], rep[260];
    uint32_t n = make_frame(f, WIRE_CMD_INFO, 1, NULL, 0);
    /* bad CRC */
    f[n - 2] ^= 0x01; /* (flipping the last byte of this frame would make it 0x7E, a SYNC) */
    feed_serial(&T, f, n);
    fw_device_poll(&T.dev);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 1);
    /* bad LEN (0 and 251) */
    uint8_t b0[2] = {0x7E, 0x00}, b1[2] = {0x7E, 251};
    feed_serial(&T, b0, 2);
    feed_serial(&T, b1, 2);
    fw_device_poll(&T.dev);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 3);
    uint8_t out[64];
    assert_int_equal(fw_device_tx_take(&T.dev, out, sizeof out), 0);
    /* a truncated frame followed by a good one: only the truncated one is lost */
    uint32_t m = make_frame(f, WIRE_CMD_STATUS, 2, NULL, 0);
    feed_serial(&T, f, m - 3);
    int r = transact(&T, WIRE_CMD_INFO, 3, NULL, 0, rep);
    assert_int_equal(r, WIRE_INFO_REP_SIZE);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED), 4);
}

static void fuzz_serial_never_breaks(void **st)
{
    (void)st;
    tdev_new(&T);
    uint32_t s = 12345;
    uint8_t out[512], rep[260];
    for (int round = 0; round < 2000; round++) {
        uint8_t buf[64];
        uint32_t n = rnd(&s) % 64u;
        for (uint32_t i = 0; i < n; i++) {
            uint32_t r = rnd(&s);
            buf[i] = (r & 7u) == 0 ? 0x7E : (uint8_t)(r >> 8);
        }
        feed_serial(&T, buf, n);
        fw_device_poll(&T.dev);
        fw_device_tick(&T.dev);
        (void)fw_device_tx_take(&T.dev, out, sizeof out);
    }
    /* the parser is still in step: flush with a long run of non-SYNC bytes and ask */
    uint8_t z[300];
    memset(z, 0, sizeof z);
    feed_serial(&T, z, sizeof z);
    fw_device_poll(&T.dev);
    (void)fw_device_tx_take(&T.dev, out, sizeof out);
    assert_int_equal(transact(&T, WIRE_CMD_INFO, 77, NULL, 0, rep), WIRE_INFO_REP_SIZE);
    assert_true(fw_device_counter(&T.dev, FW_COUNTER_SERIAL_DROPPED) > 0);
}

static void write_and_read_table_chunks(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t req[260], rep[260];
    /* non-contiguous chunk */
    put16(req, 10);
    req[2] = 1;
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 1, req, 3, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_OFFSET);
    /* out of range: contiguous chunks up to 10 bytes short of the buffer, then 11 bytes */
    memset(req + 2, 0xAB, 200);
    uint32_t at = 0u;
    while (at + 10u < FW_TABLE_MAX_BYTES) {
        uint32_t n = FW_TABLE_MAX_BYTES - 10u - at < 200u ? FW_TABLE_MAX_BYTES - 10u - at : 200u;
        put16(req, (uint16_t)at);
        assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 2, req, 2 + n, rep), WIRE_WRITE_TABLE_REP_SIZE);
        assert_int_equal(rep[0], WIRE_ERR_OK);
        at += n;
    }
    put16(req, (uint16_t)at);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 2, req, 2 + 11, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_OFFSET);
    /* the 10 bytes that fill it exactly are taken; then not one more */
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 2, req, 2 + 10, rep), WIRE_WRITE_TABLE_REP_SIZE);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    put16(req, (uint16_t)FW_TABLE_MAX_BYTES);
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 2, req, 2 + 1, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_BAD_OFFSET);
    /* staging read-back */
    put16(req, 0);
    for (int i = 0; i < 50; i++) {
        req[2 + i] = (uint8_t)i;
    }
    assert_int_equal(transact(&T, WIRE_CMD_WRITE_TABLE, 3, req, 52, rep), WIRE_WRITE_TABLE_REP_SIZE);
    uint8_t rq[4] = {1, 10, 0, 100};
    int n = transact(&T, WIRE_CMD_READ_TABLE, 4, rq, 4, rep);
    assert_int_equal(n, 3 + 40);
    assert_int_equal(rep[3], 10);
    rq[1] = 60; /* past the end: no bytes, status ok */
    n = transact(&T, WIRE_CMD_READ_TABLE, 5, rq, 4, rep);
    assert_int_equal(n, 3);
    assert_int_equal(rep[0], 0);
    /* COMMIT with a wrong CRC or length */
    put16(req, 50);
    put32(req + 2, 0x12345678u);
    assert_int_equal(transact(&T, WIRE_CMD_COMMIT, 6, req, 6, rep), 1);
    assert_int_equal(rep[0], WIRE_ERR_COMMIT_MISMATCH);
}

/* Telemetry every tick with a small queue: frames never interleave, drops are counted. */
static void telemetry_and_replies_do_not_interleave(void **st)
{
    (void)st;
    tdev_new(&T);
    uint8_t rep[260];
    uint8_t on[2] = {1, 1};
    assert_int_equal(transact(&T, WIRE_CMD_TELEMETRY, 1, on, 2, rep), 1);
    uint8_t f[64];
    uint8_t stream[20000];
    uint32_t got = 0;
    for (int k = 0; k < 400; k++) {
        fw_device_joystick(&T.dev, (int16_t)(k * 50));
        fw_device_tick(&T.dev);
        if (k % 3 == 0) {
            uint32_t m = make_frame(f, WIRE_CMD_STATUS, (uint8_t)k, NULL, 0);
            feed_serial(&T, f, m);
            fw_device_poll(&T.dev);
        }
        /* a slow consumer: 7 bytes a tick */
        got += fw_device_tx_take(&T.dev, stream + got, 7);
    }
    got += fw_device_tx_take(&T.dev, stream + got, (uint32_t)(sizeof stream - got));
    uint32_t i = 0, replies = 0, samples = 0;
    while (i < got) {
        assert_int_equal(stream[i], 0x7E);
        uint32_t len = stream[i + 1];
        assert_true(i + len + 4 <= got);
        assert_int_equal(fw_crc16(stream + i + 1, len + 1), stream[i + 2 + len] | stream[i + 3 + len] << 8);
        if (stream[i + 2] == (WIRE_CMD_STATUS | 0x80)) {
            replies++;
        } else {
            assert_int_equal(stream[i + 2], WIRE_ASYNC_TELEMETRY_SAMPLE);
            samples++;
        }
        i += len + 4;
    }
    assert_int_equal(i, got);
    assert_true(replies > 0 && samples > 0);
    assert_int_equal(samples + fw_device_counter(&T.dev, FW_COUNTER_TELEMETRY_DROPPED), 400);
    assert_true(fw_device_counter(&T.dev, FW_COUNTER_TELEMETRY_DROPPED) > 0);
}

static void radio_modes_and_errors(void **st)
{
    (void)st;
    for (int mode = 1; mode <= 2; mode++) {
        tdev_new(&T);
        fw_device_set_api_mode(&T.dev, (uint8_t)mode);
        uint8_t d[40], x[100];
        /* seq/value chosen to need escapes in mode 2: 0x7E, 0x7D, 0x11, 0x13 */
        uint16_t seqs[4] = {0x117E, 0x117F, 0x1180, 0x1182};
        int16_t vals[4] = {0x137D, -0x2000, 0x7E7E, 100};
        tdev_pair(&T, 0x117Du);
        for (int i = 0; i < 4; i++) {
            uint32_t n = make_rx(d, 1, seqs[i], vals[i]);
            uint32_t m = make_xbee(x, d, n, mode);
            feed_radio(&T, x, m);
            fw_device_tick(&T.dev);
            assert_int_equal(fw_device_input(&T.dev), vals[i]);
        }
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 4);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SEQ_GAPS), 1); /* 0x1180 -> 0x1182 */
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 0);
        /* an RX16 frame (no 64-bit source) is a valid frame from a foreign source */
        uint32_t n = make_rx(d, 0, 0x1183, 5);
        feed_radio(&T, x, make_xbee(x, d, n, mode));
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_FOREIGN), 1);
        /* bad checksum */
        n = make_rx(d, 1, 0x1183, 5);
        uint32_t m = make_xbee(x, d, n, mode);
        x[m - 1] ^= 0x01;
        if (x[m - 1] == 0x7E || x[m - 1] == 0x7D || x[m - 1] == 0x11 || x[m - 1] == 0x13) {
            x[m - 1] ^= 0x02;
        }
        feed_radio(&T, x, m);
        /* unknown type (TX status) */
        uint8_t ts[3] = {0x89, 0x01, 0x00};
        m = make_xbee(x, ts, 3, mode);
        feed_radio(&T, x, m);
        /* wrong payload length */
        n = make_rx(d, 1, 0x1184, 5);
        d[n] = 0;
        m = make_xbee(x, d, n + 1, mode);
        feed_radio(&T, x, m);
        /* bad joystick check byte */
        n = make_rx(d, 1, 0x1185, 5);
        d[n - 1] ^= 0x5A;
        m = make_xbee(x, d, n, mode);
        feed_radio(&T, x, m);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 4);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 4);
        /* still in step */
        n = make_rx(d, 1, 0x1186, -777);
        m = make_xbee(x, d, n, mode);
        feed_radio(&T, x, m);
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_input(&T.dev), -777);
        if (mode == 1) {
            /* a payload holding 0x7E raw is parsed by length in mode 1 */
            n = make_rx(d, 1, 0x7E7E, 0x7E7E);
            m = make_xbee(x, d, n, 1);
            feed_radio(&T, x, m);
            fw_device_tick(&T.dev);
            assert_int_equal(fw_device_input(&T.dev), 0x7E7E);
        } else {
            /* mode 2: a frame cut by a new delimiter is dropped, the new one taken */
            n = make_rx(d, 1, 0x1187, 42);
            m = make_xbee(x, d, n, 2);
            feed_radio(&T, x, m - 4);
            feed_radio(&T, x, m);
            fw_device_tick(&T.dev);
            assert_int_equal(fw_device_input(&T.dev), 42);
            assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 5);
        }
    }
}

static void fuzz_radio_never_breaks(void **st)
{
    (void)st;
    for (int mode = 1; mode <= 2; mode++) {
        tdev_new(&T);
        fw_device_set_api_mode(&T.dev, (uint8_t)mode);
        tdev_pair(&T, 0u);
        uint32_t s = 99u + (uint32_t)mode;
        for (int i = 0; i < 50000; i++) {
            uint32_t r = rnd(&s);
            fw_device_radio_byte(&T.dev, (r & 15u) == 0 ? 0x7E : (uint8_t)(r >> 8));
            if ((i & 63) == 0) {
                fw_device_tick(&T.dev);
            }
        }
        /* a resync point, then a valid frame is taken */
        uint8_t d[40], x[100];
        uint32_t n = make_rx(d, 1, 1, 321);
        uint32_t m = make_xbee(x, d, n, mode);
        for (int k = 0; k < 200; k++) {
            fw_device_radio_byte(&T.dev, 0x00); /* finish any frame in progress */
        }
        feed_radio(&T, x, m);
        feed_radio(&T, x, m); /* the first may end a pending frame's length; the second must land */
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_input(&T.dev), 321);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(info_and_status),
        cmocka_unit_test(bad_frames_dropped_and_counted),
        cmocka_unit_test(fuzz_serial_never_breaks),
        cmocka_unit_test(write_and_read_table_chunks),
        cmocka_unit_test(telemetry_and_replies_do_not_interleave),
        cmocka_unit_test(radio_modes_and_errors),
        cmocka_unit_test(fuzz_radio_never_breaks),
    };
    return cmocka_run_group_tests_name("protocol", tests, NULL, NULL);
}
