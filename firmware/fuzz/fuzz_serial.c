/*
 * fuzz_serial.c - libFuzzer harness of the serial protocol: bytes into fw_device_serial_byte,
 * interleaved with fw_device_poll, fw_device_tick and fw_device_tx_take, on the native RAM
 * flash port.
 *
 * Input: byte 0 configures the run, byte 1 the tx_take size, the rest is the protocol stream.
 *   byte 0 bit 0     flash_stalls_tick (COMMIT's flash work waits for rest)
 *   byte 0 bit 1     a port without flash (tables in RAM only)
 *   byte 0 bit 2     slot A preloaded with fuzz_make_table (else erased: the NO_DRIVE default)
 *   byte 0 bits 3-4  poll after every 1, 4, 32 or 256 stream bytes
 *   byte 0 bits 5-7  tick after every 1 << k stream bytes
 *   byte 1 bits 0-4  bytes per fw_device_tx_take call: 8 k + 1 (1..249)
 *   byte 1 bits 5-7  one fw_device_tx_take after every 1 << k stream bytes (so the reply queue
 *                    can fill up and the device must wait for the host)
 * After the stream, up to 600 rounds of poll + tick + tx_take (past the 400-tick flash wait).
 *
 * Checks: every byte the device sends belongs to a well-formed frame with a good CRC-16; each
 * frame is a reply (CMD | 0x80, a known status first, only the status when not OK, the reply's
 * size for a known command) or a TELEMETRY_SAMPLE; every request in the stream (framed here
 * independently) gets exactly one reply, in order, with its SEQ; the tick invariants of fuzz_common.h; counters
 * never decrease except across an executed RESET_COUNTERS; after a reboot from the same flash the
 * table in force is one that validates, with the sequence the device reports.
 */
#include "fuzz_common.h"

/* The requests in the input stream, framed independently of fw_protocol.c by the rules of
 * docs/protocol.md (as host.wire.FrameParser): bytes before a SYNC skipped, a LEN outside
 * 2..250 or a bad CRC-16 drops the frame and the search restarts after its SYNC. Every request
 * framed here must get exactly one reply, in order, with its SEQ and CMD | 0x80. */
#define MAX_REQUESTS 4096u
typedef struct req_parser {
    uint8_t buf[WIRE_SERIAL_MAX_FRAME];
    uint32_t have;
    uint8_t cmd[MAX_REQUESTS], seq[MAX_REQUESTS];
    uint32_t count;      /* requests framed */
    uint32_t resets;     /* RESET_COUNTERS requests framed */
    uint32_t answered;   /* replies matched to them */
} req_parser_t;

static void req_drop(req_parser_t *r, uint32_t n)
{
    uint32_t i = n;
    while (i < r->have && r->buf[i] != WIRE_SERIAL_SYNC) {
        i++;
    }
    memmove(r->buf, r->buf + i, r->have - i);
    r->have -= i;
}

static void req_feed(req_parser_t *r, uint8_t b)
{
    if (r->have == 0u && b != WIRE_SERIAL_SYNC) {
        return;
    }
    r->buf[r->have++] = b;
    for (;;) {
        if (r->have <= WIRE_FRAME_HDR_OFF_LEN) {
            return;
        }
        uint32_t len = r->buf[WIRE_FRAME_HDR_OFF_LEN];
        if (len < WIRE_SERIAL_MIN_LEN || len > WIRE_SERIAL_MAX_LEN) {
            req_drop(r, 1u);
            continue;
        }
        if (r->have < len + WIRE_SERIAL_OVERHEAD) {
            return;
        }
        uint16_t crc = fuzz_ld16(r->buf + WIRE_FRAME_OFF_CRC(len));
        if (crc != fw_crc16(r->buf + WIRE_FRAME_CRC_FROM, WIRE_FRAME_CRC_SPAN(len))) {
            req_drop(r, 1u);
            continue;
        }
        if (r->count < MAX_REQUESTS) {
            r->cmd[r->count] = r->buf[WIRE_FRAME_HDR_OFF_CMD];
            r->seq[r->count] = r->buf[WIRE_FRAME_HDR_OFF_SEQ];
        }
        r->resets += r->buf[WIRE_FRAME_HDR_OFF_CMD] == WIRE_CMD_RESET_COUNTERS;
        r->count++;
        req_drop(r, len + WIRE_SERIAL_OVERHEAD);
    }
}

static req_parser_t reqs;

static fuzz_board_t board;
static fuzz_board_t rebooted;

/* Strict parser of the device's output: a frame per SYNC, no byte outside a frame. */
typedef struct out_parser {
    uint8_t buf[WIRE_SERIAL_MAX_FRAME];
    uint32_t have;
    uint32_t replies;
    uint32_t resets;     /* RESET_COUNTERS replies with status OK */
    uint32_t reset_replies; /* RESET_COUNTERS replies, any status */
} out_parser_t;

static uint32_t reply_size(uint8_t cmd)
{
    switch (cmd) {
    case WIRE_CMD_INFO: return WIRE_INFO_REP_SIZE;
    case WIRE_CMD_WRITE_TABLE: return WIRE_WRITE_TABLE_REP_SIZE;
    case WIRE_CMD_COMMIT: return WIRE_COMMIT_REP_SIZE;
    case WIRE_CMD_STATUS: return WIRE_STATUS_REP_SIZE;
    case WIRE_CMD_TELEMETRY: return WIRE_TELEMETRY_REP_SIZE;
    case WIRE_CMD_JOYSTICK: return WIRE_JOYSTICK_REP_SIZE;
    case WIRE_CMD_RESET_COUNTERS: return WIRE_RESET_COUNTERS_REP_SIZE;
    default: return 0u;  /* variable (READ_TABLE) or a command this harness does not know */
    }
}

static void check_frame(out_parser_t *p, const uint8_t *f, uint32_t len)
{
    uint8_t cmd = f[WIRE_FRAME_HDR_OFF_CMD];
    const uint8_t *pl = f + WIRE_FRAME_OFF_PAYLOAD;
    uint32_t n = WIRE_FRAME_PAYLOAD_LEN(len);
    if (cmd == WIRE_ASYNC_TELEMETRY_SAMPLE) {
        FUZZ_CHECK(n == FW_TELEM_SAMPLE_BYTES, "telemetry of %u bytes", n);
        FUZZ_CHECK(pl[WIRE_TELEMETRY_SAMPLE_OFF_STATE] < WIRE_STATE_COUNT, "telemetry state %u",
                   pl[WIRE_TELEMETRY_SAMPLE_OFF_STATE]);
        int16_t out = (int16_t)fuzz_ld16(pl + WIRE_TELEMETRY_SAMPLE_OFF_OUTPUT);
        int16_t in = (int16_t)fuzz_ld16(pl + WIRE_TELEMETRY_SAMPLE_OFF_INPUT);
        FUZZ_CHECK(out != INT16_MIN && in != INT16_MIN, "telemetry input %d output %d", in, out);
        return;
    }
    FUZZ_CHECK(cmd & WIRE_SERIAL_REPLY_BIT, "frame cmd 0x%02x neither reply nor telemetry", cmd);
    FUZZ_CHECK(n >= 1u, "reply 0x%02x without a status", cmd);
    uint8_t status = pl[0];
    uint8_t req = (uint8_t)(cmd & ~WIRE_SERIAL_REPLY_BIT);
    FUZZ_CHECK(status < WIRE_ERR_COUNT, "reply 0x%02x status %u", cmd, status);
    p->replies++;
    p->reset_replies += req == WIRE_CMD_RESET_COUNTERS;
    /* The next request in order gets this reply: its SEQ, its CMD | 0x80. (Not checked after
     * a protocol RX ring overflow: then the device saw other bytes than the stream.) */
    if (board.dev.rx_overflow == 0u) {
        FUZZ_CHECK(reqs.answered < reqs.count, "reply 0x%02x seq %u to no request", cmd, f[WIRE_FRAME_HDR_OFF_SEQ]);
        uint32_t k = reqs.answered++;
        if (k < MAX_REQUESTS) {
            FUZZ_CHECK(cmd == (uint8_t)(reqs.cmd[k] | WIRE_SERIAL_REPLY_BIT) && f[WIRE_FRAME_HDR_OFF_SEQ] == reqs.seq[k],
                       "reply 0x%02x seq %u to request %u (0x%02x seq %u)", cmd, f[WIRE_FRAME_HDR_OFF_SEQ], k,
                       reqs.cmd[k], reqs.seq[k]);
        }
    }
    if (status != WIRE_ERR_OK) {
        FUZZ_CHECK(n == 1u, "error reply 0x%02x (status %u) of %u bytes", cmd, status, n);
        return;
    }
    uint32_t want = reply_size(req);
    if (want != 0u) {
        FUZZ_CHECK(n == want, "reply 0x%02x of %u bytes, expected %u", cmd, n, want);
    }
    if (req == WIRE_CMD_READ_TABLE) {
        FUZZ_CHECK(n >= WIRE_READ_TABLE_REP_SIZE, "READ_TABLE reply of %u bytes", n);
    }
    if (req == WIRE_CMD_RESET_COUNTERS) {
        p->resets++;
    }
}

static void out_feed(out_parser_t *p, const uint8_t *data, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        uint8_t b = data[i];
        if (p->have == 0u) {
            FUZZ_CHECK(b == WIRE_SERIAL_SYNC, "byte 0x%02x between frames", b);
        }
        p->buf[p->have++] = b;
        if (p->have == WIRE_FRAME_HDR_OFF_LEN + 1u) {
            uint8_t len = p->buf[WIRE_FRAME_HDR_OFF_LEN];
            FUZZ_CHECK(len >= WIRE_SERIAL_MIN_LEN && len <= WIRE_SERIAL_MAX_LEN, "sent LEN %u", len);
        }
        if (p->have > WIRE_FRAME_HDR_OFF_LEN) {
            uint32_t len = p->buf[WIRE_FRAME_HDR_OFF_LEN];
            if (p->have == len + WIRE_SERIAL_OVERHEAD) {
                uint16_t crc = fuzz_ld16(p->buf + WIRE_FRAME_OFF_CRC(len));
                uint16_t want = fw_crc16(p->buf + WIRE_FRAME_CRC_FROM, WIRE_FRAME_CRC_SPAN(len));
                FUZZ_CHECK(crc == want, "sent CRC 0x%04x, computed 0x%04x", crc, want);
                check_frame(p, p->buf, len);
                p->have = 0u;
            }
        }
    }
}


/* One fw_device_tx_take of at most chunk bytes; returns the bytes taken. */
static uint32_t take(out_parser_t *p, uint32_t chunk)
{
    uint8_t buf[256];
    uint32_t n = fw_device_tx_take(&board.dev, buf, chunk);
    FUZZ_CHECK(n <= chunk, "tx_take gave %u of at most %u", n, chunk);
    out_feed(p, buf, n);
    return n;
}

static void take_all(out_parser_t *p, uint32_t chunk)
{
    while (take(p, chunk) != 0u) {
    }
}

/* Counters may go down only across a RESET_COUNTERS: one answered OK since the last look, or
 * one framed whose reply is not taken yet (the device ran it, the reply waits in its queue), or
 * after an RX overflow (the device framed other bytes than the stream). */
static int counters_may_reset(const out_parser_t *out, uint32_t resets_seen)
{
    return out->resets != resets_seen || reqs.resets > out->reset_replies || board.dev.rx_overflow != 0u;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 2u) {
        return 0;
    }
    uint8_t cfg = data[0];
    uint32_t chunk = 8u * (data[1] & 0x1Fu) + 1u;
    uint32_t take_n = 1u << (data[1] >> 5);
    static const uint32_t poll_every[4] = {1u, 4u, 32u, 256u};
    uint32_t poll_n = poll_every[(cfg >> 3) & 3u];
    uint32_t tick_n = 1u << ((cfg >> 5) & 7u);
    int with_flash = !(cfg & 2u);
    uint8_t table[FW_TABLE_MAX_BYTES];
    uint32_t table_len = fuzz_make_table(table, WIRE_TICK_DEFAULT_PERIOD_US);
    fuzz_board_init(&board, (cfg & 4u) ? table : NULL, table_len, 0u, with_flash, (uint8_t)(cfg & 1u));

    fuzz_track_t t;
    fuzz_track_init(&t, &board.dev);
    out_parser_t out;
    memset(&out, 0, sizeof out);
    memset(&reqs, 0, sizeof reqs);
    uint32_t resets_seen = 0u;

    const uint8_t *stream = data + 2;
    size_t n = size - 2u;
    for (size_t i = 0; i < n; i++) {
        fw_device_serial_byte(&board.dev, stream[i]);
        req_feed(&reqs, stream[i]);
        if ((i + 1u) % poll_n == 0u) {
            int handled = fw_device_poll(&board.dev);
            FUZZ_CHECK(handled >= 0, "poll returned %d", handled);
        }
        if ((i + 1u) % tick_n == 0u) {
            int16_t y = fw_device_tick(&board.dev);
            fuzz_check_tick(&t, &board.dev, y);
        }
        if ((i + 1u) % take_n == 0u) {
            (void)take(&out, chunk);
        }
        fuzz_check_counters(&t, &board.dev, counters_may_reset(&out, resets_seen));
        resets_seen = out.resets;
    }
    /* Drain: until 8 rounds in a row handle no frame, send nothing, find the net at rest (state
     * QUALIFY, input and output 0: a COMMIT on a port whose flash stalls the tick waits for that)
     * and every request answered; at most 600 rounds: past a COMMIT's 400-tick wait for rest. */
    for (unsigned r = 0, idle = 0; r < 600u && idle < 8u; r++) {
        int handled = fw_device_poll(&board.dev);
        int16_t y = fw_device_tick(&board.dev);
        fuzz_check_tick(&t, &board.dev, y);
        uint32_t replies = out.replies;
        take_all(&out, chunk);
        fuzz_check_counters(&t, &board.dev, counters_may_reset(&out, resets_seen));
        resets_seen = out.resets;
        int quiet = handled == 0 && replies == out.replies && out.have == 0u && fw_device_pending(&board.dev) == 0u &&
                    fw_device_state(&board.dev) == WIRE_STATE_QUALIFY && fw_device_input(&board.dev) == 0 &&
                    fw_device_output(&board.dev) == 0 && (reqs.answered == reqs.count || board.dev.rx_overflow != 0u);
        idle = quiet ? idle + 1u : 0u;
    }
    FUZZ_CHECK(out.have == 0u, "device output ends inside a frame (%u bytes)", out.have);
    if (board.dev.rx_overflow == 0u) {
        FUZZ_CHECK(reqs.answered == reqs.count, "%u requests, %u replies", reqs.count, reqs.answered);
    }

    /* Reboot from the same flash: the table in force validates and is the one the slot holds. */
    if (with_flash) {
        memcpy(rebooted.flash, board.flash, sizeof board.flash);
        const fw_port_t *port = fw_native_port_ram(&rebooted.np, rebooted.flash, FUZZ_SLOT_BYTES, 0u);
        rebooted.init_rc = fw_device_init(&rebooted.dev, port);
        uint8_t slot = fw_device_active_slot(&rebooted.dev);
        if (slot != FW_SLOT_NONE) {
            FUZZ_CHECK(slot <= 1u, "active slot %u", slot);
            const uint8_t *img = rebooted.flash + (size_t)slot * FUZZ_SLOT_BYTES;
            uint32_t len = WIRE_TABLE_BYTES(fuzz_ld16(img + WIRE_TABLE_HDR_OFF_NUM_TAPS));
            FUZZ_CHECK(len <= FUZZ_SLOT_BYTES, "slot table of %u bytes", len);
            FUZZ_CHECK(fw_table_validate(img, len, WIRE_TICK_DEFAULT_PERIOD_US) == WIRE_ERR_OK,
                       "boot chose slot %u, which does not validate", slot);
            FUZZ_CHECK(fuzz_ld32(img + WIRE_TABLE_HDR_OFF_SEQUENCE) == fw_device_active_sequence(&rebooted.dev),
                       "boot reports sequence %u, slot holds %u", fw_device_active_sequence(&rebooted.dev),
                       fuzz_ld32(img + WIRE_TABLE_HDR_OFF_SEQUENCE));
        } else {
            FUZZ_CHECK(rebooted.init_rc != WIRE_ERR_OK, "no slot in force but init said OK");
        }
    }
    return 0;
}
