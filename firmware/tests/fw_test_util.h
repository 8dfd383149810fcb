/* fw_test_util.h - helpers of the C unit tests: table images built independently of the
 * core (own little-endian writer, the core's CRC checked separately against known vectors),
 * a RAM-flash device, and frame/XBee encoders. */
#ifndef FW_TEST_UTIL_H
#define FW_TEST_UTIL_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "fw_device_def.h"
#include "fw_native.h"

#define TICK_US 5000u
#define SLOT 512u

typedef struct tdev {
    fw_device_t dev;
    fw_native_port_t np;
    uint8_t flash[2 * SLOT];
} tdev_t;

static inline void put16(uint8_t *p, uint32_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

/* Reference CRC-32 (zlib), written out independently of fw_crc32: byte-table free, MSB-first
 * reflected form computed on the fly. */
static inline uint32_t ref_crc32(const uint8_t *d, uint32_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (uint32_t i = 0; i < n; i++) {
        c ^= d[i];
        for (int k = 0; k < 8; k++) {
            c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
        }
    }
    return ~c;
}

/* Build a table image; returns its length (ADC calibration 0/0: I/O-sample frames do not drive). */
static inline uint32_t make_table(uint8_t *buf, uint32_t n, const uint16_t *delays, const uint16_t *gains,
                                  uint16_t qualify, uint16_t deadband, uint16_t timeout, uint32_t seq)
{
    const uint32_t h = WIRE_TABLE_HEADER_SIZE;
    memset(buf, 0, h + 4 * n + 4);
    put32(buf + 0, WIRE_TABLE_MAGIC);
    put16(buf + 4, WIRE_TABLE_LAYOUT_VERSION);
    put16(buf + 6, n);
    put32(buf + 8, TICK_US);
    put16(buf + 12, qualify);
    put16(buf + 14, deadband);
    put16(buf + 16, timeout);
    put16(buf + 18, 0);
    put32(buf + 20, seq);
    put16(buf + 24, 0); /* adc_centre_lsb */
    put16(buf + 26, 0); /* adc_span_lsb */
    for (uint32_t i = 0; i < n; i++) {
        put16(buf + h + 4 * i, delays[i]);
        put16(buf + h + 2 + 4 * i, gains[i]);
    }
    uint32_t len = h + 4 * n + 4;
    put32(buf + len - 4, ref_crc32(buf, len - 4));
    return len;
}

static inline uint32_t rd32(const uint8_t *p) { return p[0] | p[1] << 8 | p[2] << 16 | (uint32_t)p[3] << 24; }

static inline void reseal(uint8_t *buf, uint32_t len) { put32(buf + len - 4, ref_crc32(buf, len - 4)); }

/* Ticks (us) at which the validator's tick bounds (limit / tick) are checked against the product:
 * 0, ticks that divide the 1 s limits and ticks that do not, one above them, the largest. */
static const uint32_t BOUND_TICKS_US[] = {0u, 1u, 7u, 2300u, 4999u, 5000u, 5001u, 999999u, 1000000u, 1000001u,
                                          0xFFFFFFFFu};

static inline void tdev_boot(tdev_t *t)
{
    fw_native_port_ram(&t->np, t->flash, SLOT, TICK_US);
    fw_device_init(&t->dev, &t->np.port);
}

static inline void tdev_new(tdev_t *t)
{
    memset(t, 0, sizeof *t);
    memset(t->flash, 0xFF, sizeof t->flash);
    tdev_boot(t);
}

/* A fresh device on a port whose flash work stalls the tick (as the LPC1768's IAP calls do). */
static inline void tdev_new_stalling(tdev_t *t)
{
    memset(t, 0, sizeof *t);
    memset(t->flash, 0xFF, sizeof t->flash);
    fw_native_port_ram(&t->np, t->flash, SLOT, TICK_US);
    t->np.port.flash_stalls_tick = 1u;
    fw_device_init(&t->dev, &t->np.port);
}

/* A frame (SYNC LEN CMD SEQ PAYLOAD CRC16) into out; returns its length. */
static inline uint32_t make_frame(uint8_t *out, uint8_t cmd, uint8_t seq, const uint8_t *pl, uint32_t n)
{
    out[0] = 0x7E;
    out[1] = (uint8_t)(n + 2);
    out[2] = cmd;
    out[3] = seq;
    if (n) {
        memcpy(out + 4, pl, n);
    }
    uint16_t c = 0xFFFF;
    for (uint32_t i = 1; i < n + 4; i++) {
        c ^= (uint16_t)(out[i] << 8);
        for (int k = 0; k < 8; k++) {
            c = (c & 0x8000u) ? (uint16_t)((c << 1) ^ 0x1021u) : (uint16_t)(c << 1);
        }
    }
    put16(out + 4 + n, c);
    return n + 6;
}

static inline void feed_serial(tdev_t *t, const uint8_t *d, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        fw_device_serial_byte(&t->dev, d[i]);
    }
}

/* Send one request, poll, and return the reply's payload length (payload copied to rep). -1 if none. */
static inline int transact(tdev_t *t, uint8_t cmd, uint8_t seq, const uint8_t *pl, uint32_t n, uint8_t *rep)
{
    uint8_t f[300];
    uint32_t len = make_frame(f, cmd, seq, pl, n);
    feed_serial(t, f, len);
    fw_device_poll(&t->dev);
    uint8_t out[600];
    uint32_t got = fw_device_tx_take(&t->dev, out, sizeof out);
    uint32_t i = 0;
    while (i + 6 <= got) {
        uint32_t flen = out[i + 1];
        if (out[i + 2] == (uint8_t)(cmd | 0x80) && out[i + 3] == seq) {
            memcpy(rep, out + i + 4, flen - 2);
            return (int)(flen - 2);
        }
        i += flen + 4;
    }
    return -1;
}

/* Load a table through WRITE_TABLE + COMMIT; returns the COMMIT status. */
static inline int load_via_protocol(tdev_t *t, const uint8_t *tab, uint32_t len)
{
    uint8_t req[260], rep[260];
    uint32_t off = 0;
    while (off < len) {
        uint32_t n = len - off > 100 ? 100 : len - off;
        put16(req, off);
        memcpy(req + 2, tab + off, n);
        int r = transact(t, WIRE_CMD_WRITE_TABLE, 1, req, 2 + n, rep);
        if (r < 1 || rep[0] != 0) {
            return r < 1 ? -1 : rep[0];
        }
        off += n;
    }
    put16(req, len);
    put32(req + 2, ref_crc32(tab, len - 4)); /* COMMIT names the table by its own CRC */
    int r = transact(t, WIRE_CMD_COMMIT, 2, req, 6, rep);
    return r < 1 ? -1 : rep[0];
}

/* Load a one-tap table (gain 1.0, qualify 0: output = input) and let it come into force: the
 * built-in default table of an erased board does not drive (NO_DRIVE). */
static inline void load_one_tap(tdev_t *t)
{
    uint8_t b[64];
    const uint16_t d[1] = {0}, g[1] = {32768};
    uint32_t len = make_table(b, 1, d, g, 0, 0, 20, 1);
    assert_int_equal(load_via_protocol(t, b, len), 0);
    fw_device_tick(&t->dev);
    assert_int_equal(fw_device_pending(&t->dev), 0);
}

/* XBee frame (API mode 1 or 2) around frame data; returns its length. */
static inline uint32_t make_xbee(uint8_t *out, const uint8_t *data, uint32_t n, int mode)
{
    uint8_t raw[200];
    raw[0] = (uint8_t)(n >> 8);
    raw[1] = (uint8_t)n;
    memcpy(raw + 2, data, n);
    uint8_t sum = 0;
    for (uint32_t i = 0; i < n; i++) {
        sum = (uint8_t)(sum + data[i]);
    }
    raw[2 + n] = (uint8_t)(0xFF - sum);
    uint32_t o = 0;
    out[o++] = 0x7E;
    for (uint32_t i = 0; i < n + 3; i++) {
        uint8_t b = raw[i];
        if (mode == 2 && (b == 0x7E || b == 0x7D || b == 0x11 || b == 0x13)) {
            out[o++] = 0x7D;
            out[o++] = (uint8_t)(b ^ 0x20);
        } else {
            out[o++] = b;
        }
    }
    return o;
}

/* The remote the tests pair with: the RX64 source make_rx_flags writes (0x10 .. 0x17, big
 * endian), and the session its payloads carry. */
#define TEST_REMOTE64 0x1011121314151617ull
#define TEST_SESSION 1u

/* RX16 (or RX64 when rx64) frame data carrying a version 2 joystick payload (written out by hand:
 * magic, version, session, seq, flags, axes, nvals values, check; axes may differ from nvals to
 * forge a bad count); returns its length. */
static inline uint32_t make_rx_vals(uint8_t *d, int rx64, uint16_t session, uint16_t seq, uint8_t flags,
                                    uint8_t axes, uint32_t nvals, const int16_t *values)
{
    uint32_t o = 0;
    d[o++] = rx64 ? 0x80 : 0x81;
    for (int i = 0; i < (rx64 ? 8 : 2); i++) {
        d[o++] = (uint8_t)(0x10 + i);
    }
    d[o++] = 0x28; /* rssi */
    d[o++] = 0x00; /* options */
    uint8_t *p = d + o;
    p[0] = 0x4A;
    p[1] = 2;
    put16(p + 2, session);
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

/* The same with one value (axes 1) and the given flags and session. */
static inline uint32_t make_rx_sess(uint8_t *d, int rx64, uint16_t session, uint16_t seq, int16_t value, uint8_t flags)
{
    return make_rx_vals(d, rx64, session, seq, flags, 1, 1, &value);
}

static inline uint32_t make_rx_flags(uint8_t *d, int rx64, uint16_t seq, int16_t value, uint8_t flags)
{
    return make_rx_sess(d, rx64, TEST_SESSION, seq, value, flags);
}

#define JOY_ENABLE 0x01u
#define JOY_STOP 0x02u

/* The same with ENABLE set (a normal sample). */
static inline uint32_t make_rx(uint8_t *d, int rx64, uint16_t seq, int16_t value)
{
    return make_rx_flags(d, rx64, seq, value, JOY_ENABLE);
}

/* A version 1 payload (magic, seq, value, check: no version byte, no enable bit). */
static inline uint32_t make_rx_v1(uint8_t *d, uint16_t seq, int16_t value)
{
    uint32_t o = 0;
    d[o++] = 0x81;
    d[o++] = 0x10;
    d[o++] = 0x11;
    d[o++] = 0x28;
    d[o++] = 0x00;
    uint8_t *p = d + o;
    p[0] = 0x4A;
    put16(p + 1, seq);
    put16(p + 3, (uint16_t)value);
    p[5] = (uint8_t)(p[1] ^ p[2] ^ p[3] ^ p[4]);
    return o + 6;
}

/* Set a table image's flags field and reseal it. */
static inline void set_table_flags(uint8_t *buf, uint32_t len, uint16_t flags)
{
    put16(buf + 18, flags);
    put32(buf + len - 4, ref_crc32(buf, len - 4));
}

static inline void feed_radio(tdev_t *t, const uint8_t *d, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        fw_device_radio_byte(&t->dev, d[i]);
    }
}

/* Pair the device with TEST_REMOTE64 (PAIR_SET) and start its session TEST_SESSION as a remote
 * does when switched on: one sample at rest (value 0, seq `before`), which the main loop writes
 * to the pairing record; the session's samples from seq before + 1 on drive. */
static inline void tdev_pair(tdev_t *t, uint16_t before)
{
    uint8_t req[8], rep[32], d[64], x[160];
    for (int i = 0; i < 8; i++) {
        req[i] = (uint8_t)(TEST_REMOTE64 >> (8 * i));
    }
    assert_int_equal(transact(t, WIRE_CMD_PAIR_SET, 9, req, 8, rep), 1);
    assert_int_equal(rep[0], 0);
    uint32_t n = make_rx_sess(d, 1, TEST_SESSION, before, 0, JOY_ENABLE);
    feed_radio(t, x, make_xbee(x, d, n, t->dev.xbee.api_mode));
    fw_device_poll(&t->dev);
    assert_int_equal(t->dev.pair.live, 1);
    assert_int_equal(t->dev.pair.session, TEST_SESSION);
}

/* DIO words: enable line (DIO1) held = 0, stop line (DIO2) closed = 0; released / pressed = 1. */
#define DIO_DRIVE 0x0000u
#define DIO_NO_ENABLE (1u << WIRE_IO_ENABLE_DIO)
#define DIO_STOP (1u << WIRE_IO_STOP_DIO)
/* The joystick's channel mask: A0, D1 (enable), D2 (stop). */
#define MASK_JOY ((1u << (9 + WIRE_IO_ADC_CHANNEL)) | (1u << WIRE_IO_ENABLE_DIO) | (1u << WIRE_IO_STOP_DIO))

/* I/O sample frame data: 0x82 (src64 = TEST_REMOTE64) or 0x83 (src16), rssi, options 0, count, mask, then per
 * sample the DIO word (if any D bit) and nadc ADC values (adc[i * nadc + j]). Returns its length. */
static inline uint32_t make_io(uint8_t *d, int rx64, uint32_t count, uint32_t mask, const uint16_t *dio,
                        const uint16_t *adc)
{
    uint32_t o = 0;
    d[o++] = rx64 ? 0x82 : 0x83;
    for (int i = 0; i < (rx64 ? 8 : 2); i++) {
        d[o++] = (uint8_t)(0x10 + i);
    }
    d[o++] = 0x28;
    d[o++] = 0x00;
    d[o++] = (uint8_t)count;
    d[o++] = (uint8_t)(mask >> 8);
    d[o++] = (uint8_t)mask;
    uint32_t nadc = 0;
    for (uint32_t b = 9; b <= 14; b++) {
        nadc += (mask >> b) & 1u;
    }
    for (uint32_t i = 0; i < count; i++) {
        if (mask & 0x1FFu) {
            d[o++] = (uint8_t)(dio[i] >> 8);
            d[o++] = (uint8_t)dio[i];
        }
        for (uint32_t j = 0; j < nadc; j++) {
            d[o++] = (uint8_t)(adc[i * nadc + j] >> 8);
            d[o++] = (uint8_t)adc[i * nadc + j];
        }
    }
    return o;
}

/* Deterministic pseudo-random numbers (xorshift32). */
static inline uint32_t rnd(uint32_t *s)
{
    uint32_t x = *s;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    return *s = x;
}

#endif
