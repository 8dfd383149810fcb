/*
 * selftest.c - the semihosting self-test (crane_fw_selftest.elf): the core's checks on the
 * target CPU under QEMU, exit status 0 when all pass (SYS_EXIT_EXTENDED), 1 when a check
 * fails, 2 on a hard fault.
 *
 * Run: qemu-system-arm -M mps2-an385 -display none -monitor none -icount shift=6
 *          -semihosting-config enable=on,target=native -kernel crane_fw_selftest.elf
 *
 * The expected values are computed here, independently of the core: a bitwise CRC-32 and
 * CRC-16 (checked against the standard check values of "123456789"), a table encoder written
 * from wire_gen.h offsets, the protocol frames built and parsed here, and a direct reference
 * convolution of the accepted input (spurious runs removed) with round-to-nearest (ties up).
 *   0. Start-up: initialised .data words hold their values (the reset handler copied them).
 *   1. CRCs: fw_crc32/fw_crc16 against the check values and the bitwise references.
 *   2. Table validation: a good table accepted; one corruption per error code rejected with that
 *      code.
 *   3. Table store: WRITE_TABLE chunks + COMMIT through the serial protocol into the reserved
 *      code-memory slots, the pending table swapped in at an idle tick; reboot (fw_device_init of
 *      a fresh device) picks the newest valid slot; a second table goes to the other slot and
 *      wins; a torn copy of the newest slot makes the older one win.
 *   3b. COMMIT queue: on a port copy whose flash work "stops the tick", a COMMIT while moving
 *      touches no slot and is answered only at the first poll at rest.
 *   4. Convolution: 300 ticks of a known input (a spurious tap shorter than the qualify time,
 *      steps, a sign change, a release, a spurious tap of Q - 1 ticks during the drain, rounding
 *      ties) against the reference of the gate and the convolution, sample by sample.
 *   5. SysTick: real 5 ms interrupts run the tick: 12 ticks of a held input, outputs against
 *      the reference, each of the 11 periods (from the SysTick counter's own phase, not the
 *      interrupt's arrival) against 125000 counts of the 25 MHz timer, no overrun counted.
 *
 * The timing checks need a deterministic clock: ctest runs QEMU with -icount shift=6 (one
 * instruction per 64 ns, no faster than the 25 MHz Cortex-M3's one per 40 ns clock).
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "board.h"
#include "crane_fw.h"
#include "fw_device_def.h"
#include "handlers.h"
#include "mps2_regs.h"
#include "semihost.h"

static fw_device_t g_dev;  /* the device the SysTick handler runs */
/* The board's services and facts for the core, as main.c builds them. */
static const fw_port_t g_port = {
    .ctx = NULL,
    .slot_size = MPS2_SLOT_SIZE,
    .flash_erase = mps2_flash_erase,
    .flash_program = mps2_flash_program,
    .flash_read = mps2_flash_read,
    .dac_write = mps2_dac_write,
    .axis_write = mps2_axis_write,
    .timer_now = mps2_timer_now,
    .timer_per_tick = MPS2_CLOCKS_PER_TICK,
    .board = WIRE_BOARD_MPS2_AN385,
    .tick_us = MPS2_TICK_US,
    .flash_stalls_tick = 0u, /* the slots are RAM in QEMU: flash work never stops the tick */
};
/* Initialised data: its value reaches RAM only through the reset handler's .data copy (QEMU
 * loads the ELF at the load addresses, i.e. the image in code memory). */
static volatile uint32_t g_data_probe[2] = {0x12345678u, 0x9ABCDEF0u};
static fw_device_t g_boot; /* a second device for "reboot" checks */
static uint32_t g_checks, g_failures;

/* ---------------- output ---------------- */

static void put(const char *s) { semihost_puts(s); }

static void put_i(int32_t v)
{
    char buf[12];
    char *p = buf + sizeof buf - 1;
    uint32_t u = v < 0 ? (uint32_t)0 - (uint32_t)v : (uint32_t)v;
    *p = '\0';
    do {
        *--p = (char)('0' + u % 10u);
        u /= 10u;
    } while (u);
    if (v < 0) {
        *--p = '-';
    }
    put(p);
}

static void check_eq(int32_t got, int32_t want, const char *what)
{
    g_checks++;
    if (got != want) {
        g_failures++;
        put("FAIL ");
        put(what);
        put(": got ");
        put_i(got);
        put(", want ");
        put_i(want);
        put("\n");
    }
}

#define CHECK(cond, what) check_eq((cond) ? 1 : 0, 1, what)

/* ---------------- independent references ---------------- */

static uint32_t ref_crc32(const uint8_t *p, uint32_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (uint32_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int b = 0; b < 8; b++) {
            c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
        }
    }
    return ~c;
}

static uint16_t ref_crc16(const uint8_t *p, uint32_t n)
{
    uint16_t c = 0xFFFFu;
    for (uint32_t i = 0; i < n; i++) {
        c = (uint16_t)(c ^ ((uint16_t)p[i] << 8));
        for (int b = 0; b < 8; b++) {
            c = (c & 0x8000u) ? (uint16_t)((c << 1) ^ 0x1021u) : (uint16_t)(c << 1);
        }
    }
    return c;
}

static void st16(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void st32(uint8_t *p, uint32_t v)
{
    st16(p, v);
    st16(p + 2, v >> 16);
}

static uint32_t ld32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* ---------------- tables ---------------- */

typedef struct {
    unsigned n;
    uint16_t delay[8];
    uint16_t gain[8];
    uint16_t qualify;
    uint16_t link_timeout;
    uint32_t sequence;
} test_table_t;

/* Table 1: three taps, unequal gains (so an index mix-up shows), qualify 6 ticks, link timeout
 * 5 ticks (below the qualify time, as validation requires). */
static const test_table_t T1 = {3u, {0u, 9u, 21u}, {6000u, 17000u, 9768u}, 6u, 5u, 7u};
/* Table 2: four taps, qualify 3 ticks, a newer sequence. */
static const test_table_t T2 = {4u, {0u, 4u, 11u, 30u}, {8192u, 4096u, 12288u, 8192u}, 3u, 2u, 8u};

static uint32_t seal(uint8_t *buf, uint32_t len)
{
    st32(buf + len - WIRE_TABLE_CRC_SIZE, ref_crc32(buf, len - WIRE_TABLE_CRC_SIZE));
    return len;
}

static uint32_t encode(uint8_t *buf, const test_table_t *t)
{
    uint32_t len = WIRE_TABLE_HEADER_SIZE + WIRE_TABLE_TAP_SIZE * t->n + WIRE_TABLE_CRC_SIZE;
    memset(buf, 0, len);
    st32(buf + WIRE_TABLE_HDR_OFF_MAGIC, WIRE_TABLE_MAGIC);
    st16(buf + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION, WIRE_TABLE_LAYOUT_VERSION);
    st16(buf + WIRE_TABLE_HDR_OFF_NUM_TAPS, t->n);
    st32(buf + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US, MPS2_TICK_US);
    st16(buf + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS, t->qualify);
    st16(buf + WIRE_TABLE_HDR_OFF_DEADBAND_Q15, 0u);
    st16(buf + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS, t->link_timeout);
    st16(buf + WIRE_TABLE_HDR_OFF_FLAGS, 0u);
    st32(buf + WIRE_TABLE_HDR_OFF_SEQUENCE, t->sequence);
    for (unsigned i = 0; i < t->n; i++) {
        uint8_t *tap = buf + WIRE_TABLE_HEADER_SIZE + WIRE_TABLE_TAP_SIZE * i;
        st16(tap + WIRE_TAP_OFF_DELAY_TICKS, t->delay[i]);
        st16(tap + WIRE_TAP_OFF_GAIN_Q15, t->gain[i]);
    }
    return seal(buf, len);
}

/* ---------------- protocol ---------------- */

static uint8_t g_frame_seq;

/* Send one request frame, run poll, and parse the reply; returns its status byte or -1 if the
 * reply is missing or malformed. The reply payload (after the status) goes to out[0..*out_len). */
static int transact(fw_device_t *dev, uint8_t cmd, const uint8_t *payload, uint32_t len, uint8_t *out,
                    uint32_t *out_len)
{
    uint8_t f[WIRE_SERIAL_MAX_FRAME];
    uint8_t seq = ++g_frame_seq;
    f[0] = WIRE_SERIAL_SYNC;
    f[1] = (uint8_t)(len + 2u);
    f[2] = cmd;
    f[3] = seq;
    memcpy(f + 4, payload, len);
    st16(f + 4 + len, ref_crc16(f + 1, len + 3u));
    for (uint32_t i = 0; i < len + 6u; i++) {
        fw_device_serial_byte(dev, f[i]);
    }
    for (int i = 0; i < 4 && fw_device_poll(dev) > 0; i++) {
    }
    uint8_t r[WIRE_SERIAL_MAX_FRAME + 8u];
    uint32_t n = 0;
    for (uint32_t got; (got = fw_device_tx_take(dev, r + n, (uint32_t)sizeof r - n)) > 0u;) {
        n += got;
    }
    if (n < 7u || r[0] != WIRE_SERIAL_SYNC || r[1] + 4u != n || r[2] != (cmd | WIRE_SERIAL_REPLY_BIT) ||
        r[3] != seq) {
        return -1;
    }
    if ((uint32_t)(r[n - 2u] | (r[n - 1u] << 8)) != ref_crc16(r + 1, n - 3u)) {
        return -1;
    }
    if (out != NULL && out_len != NULL) {
        *out_len = n - 7u;
        memcpy(out, r + 5, *out_len);
    }
    return r[4];
}

/* Write a table in chunks of `chunk` bytes and commit it; returns the COMMIT status. */
static int write_and_commit(fw_device_t *dev, const uint8_t *img, uint32_t len, uint32_t chunk, uint8_t *slot)
{
    uint8_t p[WIRE_SERIAL_MAX_PAYLOAD];
    uint8_t out[WIRE_SERIAL_MAX_PAYLOAD];
    uint32_t out_len = 0;
    for (uint32_t off = 0; off < len; off += chunk) {
        uint32_t n = len - off < chunk ? len - off : chunk;
        st16(p + WIRE_WRITE_TABLE_REQ_OFF_OFFSET, off);
        memcpy(p + WIRE_WRITE_TABLE_REQ_OFF_DATA, img + off, n);
        int st = transact(dev, WIRE_CMD_WRITE_TABLE, p, WIRE_WRITE_TABLE_REQ_SIZE + n, out, &out_len);
        if (st != WIRE_ERR_OK) {
            return st;
        }
    }
    st16(p + WIRE_COMMIT_REQ_OFF_LENGTH, len);
    st32(p + WIRE_COMMIT_REQ_OFF_CRC32, ref_crc32(img, len - WIRE_TABLE_CRC_SIZE)); /* the table's own CRC */
    int st = transact(dev, WIRE_CMD_COMMIT, p, WIRE_COMMIT_REQ_SIZE, out, &out_len);
    if (st == WIRE_ERR_OK) {
        if (out_len != WIRE_COMMIT_REP_SIZE - 1u ||
            ld32(out + WIRE_COMMIT_REP_OFF_SEQUENCE - 1u) != ld32(img + WIRE_TABLE_HDR_OFF_SEQUENCE)) {
            return -1; /* the reply must name the committed table's sequence */
        }
        *slot = out[WIRE_COMMIT_REP_OFF_SLOT - 1u];
    }
    return st;
}

/* ---------------- reference convolution ---------------- */

/* y[n] = round(sum_i g_i * a[n - d_i] / 32768), ties toward +inf, where a is the gate's accepted
 * input: a[k] = u[k] once the nonzero run containing k has lasted Q samples at k (from its Q-th
 * sample on), else 0 - a start waits for qualification, a zero passes at once. */
static int16_t ref_output(const int16_t *u, uint32_t count, uint32_t n, const test_table_t *t)
{
    int64_t acc = 0;
    for (unsigned i = 0; i < t->n; i++) {
        int64_t k = (int64_t)n - t->delay[i];
        if (k < 0 || (uint64_t)k >= count) {
            continue;
        }
        int32_t v = u[k];
        if (v != 0) {
            uint32_t a = (uint32_t)k;
            while (a > 0u && u[a - 1u] != 0) {
                a--;
            }
            if ((uint32_t)k - a + 1u < t->qualify) {
                v = 0; /* not accepted (yet) at k */
            }
        }
        acc += (int64_t)t->gain[i] * v;
    }
    int64_t y = acc + 16384;
    return (int16_t)(y >= 0 ? y / 32768 : -((-y + 32767) / 32768)); /* floor division */
}

/* ---------------- the checks ---------------- */

static void test_crc(void)
{
    static const uint8_t check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    check_eq((int32_t)ref_crc32(check, 9), (int32_t)0xCBF43926u, "ref CRC-32 check value");
    check_eq(ref_crc16(check, 9), 0x29B1, "ref CRC-16/CCITT-FALSE check value");
    check_eq((int32_t)fw_crc32(check, 9), (int32_t)0xCBF43926u, "fw_crc32 check value");
    check_eq(fw_crc16(check, 9), 0x29B1, "fw_crc16 check value");
    uint8_t buf[200];
    for (uint32_t i = 0; i < sizeof buf; i++) {
        buf[i] = (uint8_t)(i * 37u + 11u);
    }
    check_eq((int32_t)fw_crc32(buf, sizeof buf), (int32_t)ref_crc32(buf, sizeof buf), "fw_crc32 vs bitwise");
    check_eq(fw_crc16(buf, sizeof buf), ref_crc16(buf, sizeof buf), "fw_crc16 vs bitwise");
}

static void test_validation(void)
{
    uint8_t good[FW_TABLE_MAX_BYTES], b[FW_TABLE_MAX_BYTES];
    const uint32_t len = encode(good, &T1);
    const uint32_t tap0 = WIRE_TABLE_HEADER_SIZE;
    check_eq(fw_table_validate(good, len, MPS2_TICK_US), WIRE_ERR_OK, "valid table accepted");

    memcpy(b, good, len);
    b[WIRE_TABLE_HDR_OFF_MAGIC] ^= 0x01u;
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_BAD_MAGIC, "bad magic");

    memcpy(b, good, len);
    st16(b + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION, WIRE_TABLE_LAYOUT_VERSION + 1u);
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_BAD_VERSION, "bad version");

    memcpy(b, good, len);
    st16(b + WIRE_TABLE_HDR_OFF_NUM_TAPS, CRANE_MAX_TAPS + 1u);
    check_eq(fw_table_validate(b, len, MPS2_TICK_US), WIRE_ERR_TOO_MANY_TAPS, "too many taps");

    check_eq(fw_table_validate(good, len - 1u, MPS2_TICK_US), WIRE_ERR_BAD_LENGTH, "truncated table");

    memcpy(b, good, len);
    b[len - 1u] ^= 0x80u;
    check_eq(fw_table_validate(b, len, MPS2_TICK_US), WIRE_ERR_BAD_CRC, "bad CRC");

    memcpy(b, good, len);
    b[tap0 + WIRE_TABLE_TAP_SIZE + WIRE_TAP_OFF_GAIN_Q15] ^= 0x04u; /* a flipped bit, CRC left */
    check_eq(fw_table_validate(b, len, MPS2_TICK_US), WIRE_ERR_BAD_CRC, "corrupt gain caught by CRC");

    memcpy(b, good, len);
    st16(b + WIRE_TABLE_HDR_OFF_FLAGS, 4u);
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_BAD_FLAGS, "unknown flag set");
    st16(b + WIRE_TABLE_HDR_OFF_FLAGS, WIRE_TABLE_FLAG_STOP_IMMEDIATE);
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_OK, "known flag set");

    memcpy(b, good, len);
    st16(b + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS, T1.qualify);
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_BAD_LINK_TIMEOUT, "link timeout = qualify");

    check_eq(fw_table_validate(good, len, 4000u), WIRE_ERR_BAD_PERIOD, "period differs from tick");

    memcpy(b, good, len);
    st16(b + tap0 + 2u * WIRE_TABLE_TAP_SIZE + WIRE_TAP_OFF_DELAY_TICKS, T1.delay[1]); /* repeated */
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_BAD_DELAYS, "delays not increasing");

    memcpy(b, good, len);
    st16(b + tap0 + 2u * WIRE_TABLE_TAP_SIZE + WIRE_TAP_OFF_DELAY_TICKS, CRANE_RING_TICKS);
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_DELAY_TOO_LONG, "delay beyond ring");
    st16(b + tap0 + 2u * WIRE_TABLE_TAP_SIZE + WIRE_TAP_OFF_DELAY_TICKS, CRANE_RING_TICKS - 1u);
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_OK, "longest delay that fits");

    memcpy(b, good, len);
    st16(b + tap0 + WIRE_TAP_OFF_GAIN_Q15, T1.gain[0] + 1u);
    check_eq(fw_table_validate(b, seal(b, len), MPS2_TICK_US), WIRE_ERR_BAD_GAIN_SUM, "gains sum to 1 + 2^-15");
}

static void tick_until_active(fw_device_t *dev, uint32_t sequence)
{
    for (int i = 0; i < 50 && (fw_device_pending(dev) || fw_device_active_sequence(dev) != sequence); i++) {
        (void)fw_device_tick(dev);
    }
}

static void test_store(void)
{
    uint8_t img1[FW_TABLE_MAX_BYTES], img2[FW_TABLE_MAX_BYTES];
    const uint32_t len1 = encode(img1, &T1), len2 = encode(img2, &T2);
    const fw_port_t *port = &g_port;
    uint8_t slot = 0xEEu;

    /* Erased slots: the built-in default table. */
    CHECK(port->flash_erase(port->ctx, 0u) == 0 && port->flash_erase(port->ctx, 1u) == 0, "erase both slots");
    CHECK(fw_device_init(&g_dev, port) != WIRE_ERR_OK, "boot on erased slots reports no table");
    check_eq(fw_device_active_slot(&g_dev), 0xFF, "erased slots: default table");

    /* A first table through the protocol, 3 chunks of up to 20 bytes. */
    check_eq(write_and_commit(&g_dev, img1, len1, 20u, &slot), WIRE_ERR_OK, "commit T1");
    check_eq(slot, 0, "T1 goes to slot A");
    CHECK(memcmp(crane_taps_slot_a, img1, len1) == 0, "slot A holds T1 byte for byte");
    check_eq(fw_device_pending(&g_dev), 1, "T1 pending before the next tick");
    tick_until_active(&g_dev, T1.sequence);
    check_eq(fw_device_pending(&g_dev), 0, "T1 swapped in at an idle tick");
    check_eq((int32_t)fw_device_active_sequence(&g_dev), (int32_t)T1.sequence, "T1 in force");

    /* A bad commit leaves T1 in force: a staged table with a wrong gain sum. */
    uint8_t bad[FW_TABLE_MAX_BYTES];
    memcpy(bad, img2, len2);
    st16(bad + WIRE_TABLE_HEADER_SIZE + WIRE_TAP_OFF_GAIN_Q15, T2.gain[0] - 1u);
    seal(bad, len2);
    check_eq(write_and_commit(&g_dev, bad, len2, 64u, &slot), WIRE_ERR_BAD_GAIN_SUM, "bad table rejected");
    check_eq((int32_t)fw_device_active_sequence(&g_dev), (int32_t)T1.sequence, "T1 stays after a rejection");

    /* Reboot: slot A wins. */
    check_eq(fw_device_init(&g_boot, port), WIRE_ERR_OK, "reboot finds a valid slot");
    check_eq(fw_device_active_slot(&g_boot), 0, "reboot: slot A");
    check_eq((int32_t)fw_device_active_sequence(&g_boot), (int32_t)T1.sequence, "reboot: T1");

    /* A newer table goes to the idle slot B and wins at the next boot. */
    check_eq(write_and_commit(&g_dev, img2, len2, 64u, &slot), WIRE_ERR_OK, "commit T2");
    check_eq(slot, 1, "T2 goes to slot B");
    CHECK(memcmp(crane_taps_slot_b, img2, len2) == 0, "slot B holds T2 byte for byte");
    CHECK(memcmp(crane_taps_slot_a, img1, len1) == 0, "slot A still holds T1");
    tick_until_active(&g_dev, T2.sequence);
    check_eq((int32_t)fw_device_active_sequence(&g_dev), (int32_t)T2.sequence, "T2 in force");
    check_eq(fw_device_init(&g_boot, port), WIRE_ERR_OK, "reboot with two valid slots");
    check_eq(fw_device_active_slot(&g_boot), 1, "reboot: the newer slot B");
    check_eq((int32_t)fw_device_active_sequence(&g_boot), (int32_t)T2.sequence, "reboot: T2");

    /* A torn write of slot B (power cut after half the bytes): slot A's T1 wins. */
    CHECK(port->flash_erase(port->ctx, 1u) == 0, "erase slot B");
    CHECK(port->flash_program(port->ctx, 1u, 0u, img2, len2 / 2u) == 0, "program half of T2");
    (void)fw_device_init(&g_boot, port);
    check_eq(fw_device_active_slot(&g_boot), 0, "torn slot B: slot A wins");
    check_eq((int32_t)fw_device_active_sequence(&g_boot), (int32_t)T1.sequence, "torn slot B: T1");

    /* Leave T1 as the only table and boot g_dev from it for the convolution checks. */
    CHECK(port->flash_erase(port->ctx, 1u) == 0, "erase slot B again");
    check_eq(fw_device_init(&g_dev, port), WIRE_ERR_OK, "boot T1 for the convolution");
    check_eq((int32_t)fw_device_active_sequence(&g_dev), (int32_t)T1.sequence, "T1 for the convolution");
}

/* The core's COMMIT queue on the target CPU, on a port that says its flash work stops the tick
 * (as the LPC1768's does): a COMMIT while the crane moves touches no slot and gets no reply
 * until the net is at rest, then is programmed and answered at the first poll after. */
static void test_flash_queue(void)
{
    fw_port_t stalling = g_port;
    stalling.flash_stalls_tick = 1u;
    uint8_t img2[FW_TABLE_MAX_BYTES];
    const uint32_t len2 = encode(img2, &T2);
    uint8_t slot = 0xEEu;
    check_eq(fw_device_init(&g_boot, &stalling), WIRE_ERR_OK, "queue: boot T1 on a stalling port");
    for (uint32_t k = 0; k < 10u; k++) {
        fw_device_joystick(&g_boot, 12000);
        (void)fw_device_tick(&g_boot);
    }
    check_eq(fw_device_state(&g_boot), WIRE_STATE_SHAPE, "queue: moving");
    check_eq(write_and_commit(&g_boot, img2, len2, 64u, &slot), -1, "queue: no COMMIT reply while moving");
    const uint8_t commit_seq = g_frame_seq;
    uint32_t erased = 0u;
    for (uint32_t i = 0; i < MPS2_SLOT_SIZE; i++) {
        erased += crane_taps_slot_b[i] == 0xFFu;
    }
    check_eq((int32_t)erased, (int32_t)MPS2_SLOT_SIZE, "queue: slot B untouched while moving");
    uint8_t r[WIRE_SERIAL_MAX_FRAME + 8u];
    uint32_t silent = 0u;
    for (uint32_t k = 0; k < 30u; k++) {
        fw_device_joystick(&g_boot, 12000);
        (void)fw_device_tick(&g_boot);
        (void)fw_device_poll(&g_boot);
        silent += fw_device_tx_take(&g_boot, r, (uint32_t)sizeof r) == 0u;
    }
    check_eq((int32_t)silent, 30, "queue: still waiting while moving");
    /* Released at tick k = 1 (the first zero input): the stop starts at once and T1 is at rest
     * at k = 1 + last delay = 22 (docs/firmware.md); the reply comes at that poll, not one earlier. */
    int32_t answered_after = -1;
    uint32_t n = 0u;
    for (int32_t k = 1; k <= 60 && answered_after < 0; k++) {
        fw_device_joystick(&g_boot, 0);
        (void)fw_device_tick(&g_boot);
        const int at_rest = fw_device_state(&g_boot) == WIRE_STATE_QUALIFY && fw_device_output(&g_boot) == 0;
        (void)fw_device_poll(&g_boot);
        n = fw_device_tx_take(&g_boot, r, (uint32_t)sizeof r);
        if (n > 0u) {
            answered_after = at_rest ? k : -2;
        }
    }
    check_eq(answered_after, (int32_t)(1u + T1.delay[T1.n - 1u]), "queue: answered at the first poll at rest");
    CHECK(n == WIRE_COMMIT_REP_SIZE + 6u && r[2] == (WIRE_CMD_COMMIT | WIRE_SERIAL_REPLY_BIT) && r[3] == commit_seq &&
              r[4] == WIRE_ERR_OK && r[4 + WIRE_COMMIT_REP_OFF_SLOT] == 1u,
          "queue: the COMMIT reply, OK, slot B");
    CHECK(memcmp(crane_taps_slot_b, img2, len2) == 0, "queue: slot B holds T2 byte for byte");
    tick_until_active(&g_boot, T2.sequence);
    check_eq((int32_t)fw_device_active_sequence(&g_boot), (int32_t)T2.sequence, "queue: T2 in force");
    CHECK(g_port.flash_erase(g_port.ctx, 1u) == 0, "queue: erase slot B again");
}

#define CONV_TICKS 300u

static void test_convolution(void)
{
    static int16_t u[CONV_TICKS];
    /* A spurious tap (4 < Q = 6 ticks), a pause, a step, a larger step, a reversal, release,
     * a spurious tap of Q - 1 ticks during the drain, a second activation of exactly Q ticks (accepted), then +-1024, whose first outputs
     * (only tap 0 in the window) are exact ties +-187.5. */
    for (uint32_t n = 0; n < CONV_TICKS; n++) {
        int16_t v = 0;
        if (n >= 5u && n < 9u) {
            v = 30000;
        } else if (n >= 20u && n < 60u) {
            v = 12345;
        } else if (n >= 60u && n < 90u) {
            v = 32767;
        } else if (n >= 90u && n < 120u) {
            v = -32767;
        } else if (n >= 120u && n < 125u) {
            v = -777;
        } else if (n >= 140u && n < 145u) {
            v = 15000; /* Q - 1 ticks during the drain: spurious */
        } else if (n >= 170u && n < 176u) {
            v = 2001;
        } else if (n >= 200u && n < 216u) {
            v = 1024; /* 6000 * 1024 / 32768 = 187.5: a rounding tie */
        } else if (n >= 250u && n < 266u) {
            v = -1024; /* -187.5 */
        }
        u[n] = v;
    }
    const uint32_t spurious0 = fw_device_counter(&g_dev, FW_COUNTER_SPURIOUS);
    uint32_t mismatches = 0, first_bad = 0;
    int16_t got_bad = 0, want_bad = 0;
    int32_t max_abs = 0;
    for (uint32_t n = 0; n < CONV_TICKS; n++) {
        fw_device_joystick(&g_dev, u[n]);
        int16_t y = fw_device_tick(&g_dev);
        int16_t want = ref_output(u, CONV_TICKS, n, &T1);
        if (y != want) {
            if (mismatches++ == 0u) {
                first_bad = n;
                got_bad = y;
                want_bad = want;
            }
        }
        int32_t a = y < 0 ? -y : y;
        max_abs = a > max_abs ? a : max_abs;
        if (n < 5u + T1.qualify + 1u) {
            check_eq(y, 0, "no output before or during the spurious tap");
        }
        if (n == 200u + T1.qualify) {
            check_eq(y, 188, "tie +187.5 rounds to 188");
        }
        if (n == 250u + T1.qualify) {
            check_eq(y, -187, "tie -187.5 rounds to -187 (ties toward +inf)");
        }
    }
    if (mismatches) {
        put("convolution: first mismatch at tick ");
        put_i((int32_t)first_bad);
        put(": got ");
        put_i(got_bad);
        put(", want ");
        put_i(want_bad);
        put("\n");
    }
    check_eq((int32_t)mismatches, 0, "convolution samples differing from the reference");
    check_eq(max_abs, 32767, "output reaches, never exceeds, full scale");
    check_eq((int32_t)(fw_device_counter(&g_dev, FW_COUNTER_SPURIOUS) - spurious0), 2, "two spurious activations");
    check_eq(fw_device_state(&g_dev), WIRE_STATE_QUALIFY, "back to QUALIFY after the drain");
}

#define SYSTICK_TICKS 12u

static volatile uint32_t g_systick_count;
static volatile int16_t g_systick_in;
static volatile int16_t g_systick_out[SYSTICK_TICKS];
static volatile uint32_t g_systick_expiry[SYSTICK_TICKS]; /* when the period began, clocks */
static volatile uint32_t g_systick_width[SYSTICK_TICKS];  /* the uncertainty of that, clocks */
static volatile uint32_t g_systick_late[SYSTICK_TICKS];   /* handler entry after it, clocks */

void SysTick_Handler(void)
{
    /* When did this SysTick period begin? Not "now" (that adds the interrupt's delivery
     * latency, which is the host's on QEMU), but now minus what the SysTick counter has
     * counted down since its reload: RVR - CVR clocks. The CVR read is bracketed by two reads
     * of the free-running clock, so the instant is known to within their distance. */
    const uint32_t t0 = mps2_clock_now();
    const uint32_t cvr = SYST_CVR;
    const uint32_t t1 = mps2_clock_now();
    uint32_t k = g_systick_count;
    if (k < SYSTICK_TICKS) {
        fw_device_joystick(&g_dev, g_systick_in); /* a sample every tick, as the radio sends */
    }
    int16_t y = fw_device_tick(&g_dev);
    if (k < SYSTICK_TICKS) {
        g_systick_out[k] = y;
        g_systick_late[k] = MPS2_SYSTICK_RVR - cvr;
        g_systick_expiry[k] = t0 - g_systick_late[k];
        g_systick_width[k] = t1 - t0;
    }
    g_systick_count = k + 1u;
}

static uint32_t umax(uint32_t a, uint32_t b) { return a > b ? a : b; }

static void test_systick(void)
{
    static int16_t u[SYSTICK_TICKS];
    const int16_t held = -20000;
    for (uint32_t i = 0; i < SYSTICK_TICKS; i++) {
        u[i] = held;
    }
    check_eq(fw_device_init(&g_dev, &g_port), WIRE_ERR_OK, "boot T1 for the SysTick run");
    g_systick_in = held; /* posted by the handler before every tick */
    const uint32_t dac0 = mps2_dac_writes;
    const uint32_t axis0 = mps2_axis_writes;
    g_systick_count = 0u;
    const uint32_t t_start = mps2_clock_now();
    mps2_systick_start();
    /* A busy wait, no wfi: under -icount (the ctest command line) the virtual clock of a guest
     * that never sleeps is its instruction count alone, so the host's load cannot move it; a
     * sleeping guest's virtual clock follows the host's while it sleeps. */
    while (g_systick_count < SYSTICK_TICKS) {
        if ((uint32_t)(mps2_clock_now() - t_start) > MPS2_SYSCLK_HZ * 10u) {
            break; /* 10 s of the 25 MHz clock: SysTick is not running */
        }
    }
    mps2_systick_stop();
    check_eq((int32_t)g_systick_count, SYSTICK_TICKS, "SysTick interrupts ran the tick");
    check_eq((int32_t)fw_device_ticks(&g_dev), SYSTICK_TICKS, "device tick count");
    check_eq((int32_t)(mps2_dac_writes - dac0), SYSTICK_TICKS, "one dac_write per tick");
    check_eq((int32_t)(mps2_axis_writes - axis0), (int32_t)(SYSTICK_TICKS * (CRANE_AXES - 1u)),
             "one axis_write per tick for each axis after axis 0");
    for (uint32_t n = 0; n < SYSTICK_TICKS; n++) {
        check_eq(g_systick_out[n], ref_output(u, SYSTICK_TICKS, n, &T1), "SysTick-driven output");
    }
    /* The 11 periods between the first and the last tick, in clocks of the independent 25 MHz
     * timer, each against 125000. The tolerance is derived, not guessed: each period's start is
     * known to within its bracket (g_systick_width) plus one count of each counter read. Under
     * -icount the clock is deterministic (instructions x 2^shift ns): no period may be lost and
     * the core's own overrun check, which times the tick with the same clock, must count none. */
    uint32_t worst_err = 0, worst_tol = 0, worst_late = 0, bad = 0;
    for (uint32_t n = 0; n + 1u < SYSTICK_TICKS; n++) {
        const uint32_t d = g_systick_expiry[n + 1u] - g_systick_expiry[n];
        const uint32_t err = d > MPS2_CLOCKS_PER_TICK ? d - MPS2_CLOCKS_PER_TICK : MPS2_CLOCKS_PER_TICK - d;
        const uint32_t tol = g_systick_width[n] + g_systick_width[n + 1u] + 2u;
        bad += err > tol ? 1u : 0u;
        worst_err = umax(worst_err, err);
        worst_tol = umax(worst_tol, tol);
    }
    for (uint32_t n = 0; n < SYSTICK_TICKS; n++) {
        worst_late = umax(worst_late, g_systick_late[n]);
    }
    const uint32_t span = g_systick_expiry[SYSTICK_TICKS - 1u] - g_systick_expiry[0];
    put("systick: 11 periods took ");
    put_i((int32_t)span);
    put(" clocks (nominal ");
    put_i((int32_t)((SYSTICK_TICKS - 1u) * MPS2_CLOCKS_PER_TICK));
    put("), worst period error ");
    put_i((int32_t)worst_err);
    put(" of a tolerance of ");
    put_i((int32_t)worst_tol);
    put(" clocks, handler entry at most ");
    put_i((int32_t)worst_late);
    put(" clocks after the period began\n");
    check_eq((int32_t)bad, 0, "tick periods differing from 125000 clocks by more than their tolerance");
    check_eq((int32_t)fw_device_counter(&g_dev, FW_COUNTER_OVERRUNS), 0, "no overrun under a deterministic clock");
}

void HardFault_Handler(void)
{
    put("FAIL hard fault\n");
    semihost_exit(2u);
}

int main(void)
{
    mps2_clock_init(); /* no UART interrupts in the self-test */
    __asm volatile("cpsie i" ::: "memory");
    put("crane_fw self-test on mps2-an385 (Cortex-M3)\n");
    check_eq((int32_t)g_data_probe[0], 0x12345678, ".data copied by the reset handler");
    check_eq((int32_t)g_data_probe[1], (int32_t)0x9ABCDEF0u, ".data copied (second word)");
    test_crc();
    test_validation();
    test_store();
    test_flash_queue();
    test_convolution();
    test_systick();
    put(g_failures ? "self-test FAILED: " : "self-test passed: ");
    put_i((int32_t)(g_checks - g_failures));
    put(" of ");
    put_i((int32_t)g_checks);
    put(" checks\n");
    semihost_exit(g_failures ? 1u : 0u);
}
