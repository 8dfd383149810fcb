/*
 * fuzz_radio.c - libFuzzer harness of the XBee API parser and the joystick payload:
 * bytes into fw_device_radio_byte (API mode 1 or 2), with fw_device_tick between them.
 * Whatever frame types the parser accepts (data frames RX16/RX64, I/O sample frames) go
 * through the same public entry point, so this harness needs no change when types are added.
 *
 * Input: byte 0 configures the run, the rest is the radio UART stream.
 *   byte 0 bit 0     API mode 2 (escaped) when set, else mode 1
 *   byte 0 bits 1-3  tick after every 1 << k stream bytes
 *   byte 0 bit 4     slot A preloaded with fuzz_make_table (else erased: the NO_DRIVE default)
 *   byte 0 bit 5     paired with FUZZ_REMOTE64 (PAIR_SET over the serial protocol first; the main
 *                    loop's fw_device_poll after every tick, which writes a new remote session):
 *                    else unpaired, where no sample may be accepted at all
 * After the stream, 64 more ticks (past the link timeout and the table's last delay).
 *
 * Checks: the tick invariants of fuzz_common.h; counters never decrease (no RESET_COUNTERS on
 * this path); a sample is accepted only at a byte where an independent reading of the stream
 * ends a frame with a good checksum, for a data frame only with a valid v2 payload, and the
 * tick then reads its value (0 with STOP or without ENABLE); one byte completes at most one frame (radio_samples + radio_dropped grow by at most
 * 1 per byte); no motion without a valid sample (the input stays 0 until radio_samples grows);
 * with the erased-flash default the output stays 0; with the known table the held-input promises
 * (fuzz_check_held); nothing is ever sent on the protocol UART without telemetry enabled.
 */
#include "fuzz_common.h"

static fuzz_board_t board;

/* The remote a paired run is paired with: the RX64 source of the committed seeds. */
#define FUZZ_REMOTE64 0x0013A20040A00001ull

/* PAIR_SET FUZZ_REMOTE64 through the serial protocol (frame built here: SYNC, LEN, CMD, SEQ,
 * payload, CRC-16 of wire.json), the reply taken and checked OK. */
static void pair_board(void)
{
    uint8_t f[4 + WIRE_PAIR_SET_REQ_SIZE + 2];
    f[0] = WIRE_SERIAL_SYNC;
    f[1] = (uint8_t)(2u + WIRE_PAIR_SET_REQ_SIZE);
    f[2] = WIRE_CMD_PAIR_SET;
    f[3] = 1u;
    for (unsigned i = 0; i < 8u; i++) {
        f[4 + WIRE_PAIR_SET_REQ_OFF_ADDR64 + i] = (uint8_t)(FUZZ_REMOTE64 >> (8u * i));
    }
    uint16_t crc = fw_crc16(f + 1, 3u + WIRE_PAIR_SET_REQ_SIZE);
    f[4 + WIRE_PAIR_SET_REQ_SIZE] = (uint8_t)crc;
    f[5 + WIRE_PAIR_SET_REQ_SIZE] = (uint8_t)(crc >> 8);
    for (unsigned i = 0; i < sizeof f; i++) {
        fw_device_serial_byte(&board.dev, f[i]);
    }
    fw_device_poll(&board.dev);
    uint8_t rep[16];
    uint32_t n = fw_device_tx_take(&board.dev, rep, sizeof rep);
    FUZZ_CHECK(n == 7u && rep[2] == (WIRE_CMD_PAIR_SET | WIRE_SERIAL_REPLY_BIT) && rep[4] == WIRE_ERR_OK,
               "PAIR_SET not answered OK (%u bytes, status %u)", n, n > 4u ? rep[4] : 0u);
}

/* An independent reading of the stream (the XBee API frame of platform-facts.md and the v2
 * joystick payload of wire.json): it says at which bytes a frame with a good checksum ends and
 * whether its RF data is a valid joystick sample. The device may refuse more (pairing, replay,
 * a later rule), never accept a frame this reading does not end, nor a data frame (RX64/RX16)
 * whose payload is not a valid sample, nor post another value. Other frame types it accepts (I/O
 * samples) are checked for their framing only. */
typedef struct ref_xbee {
    uint8_t mode;
    uint8_t in_frame, esc;
    uint32_t got;            /* bytes of length + data + checksum received */
    uint32_t len;
    uint8_t data[FW_XBEE_MAX_DATA];
    uint8_t sum;
} ref_xbee_t;

enum { REF_NONE = 0, REF_GOOD_OTHER, REF_GOOD_SAMPLE, REF_GOOD_NOT_SAMPLE };

static int16_t ref_values[CRANE_AXES]; /* the sample of the last REF_GOOD_SAMPLE (Q15, axes it lacks 0), ... */
static uint8_t ref_flags;    /* ... and its flags */

static int ref_payload(const uint8_t *d, uint32_t len)
{
    uint32_t hdr;
    if (d[0] == 0x80u) {
        hdr = 1u + 8u + 2u;          /* type, src64, rssi, options */
    } else if (d[0] == 0x81u) {
        hdr = 1u + 2u + 2u;          /* type, src16, rssi, options */
    } else {
        return REF_GOOD_OTHER;
    }
    /* wire.json radio: version 2 (magic, version, session, seq, flags, axes, axes x i16, check) or
     * version 3 (the same with rope_mm before the check); 1 .. CRANE_AXES axes; the check is the
     * XOR of every byte from version up to it. Read here from the field offsets alone. */
    const uint8_t *p = d + hdr;
    if (len < hdr + WIRE_JOY_SIZE) {
        return REF_GOOD_NOT_SAMPLE;
    }
    const uint32_t n = len - hdr;
    const uint32_t axes = p[WIRE_JOY_OFF_AXES];
    const int v3 = p[WIRE_JOY_OFF_VERSION] == WIRE_JOY3_VERSION;
    if (axes < 1u || axes > CRANE_AXES || (!v3 && p[WIRE_JOY_OFF_VERSION] != WIRE_JOY_VERSION) ||
        n != (v3 ? WIRE_JOY3_SIZE : WIRE_JOY_SIZE) + 2u * (axes - 1u) || p[WIRE_JOY_OFF_MAGIC] != WIRE_JOY_MAGIC) {
        return REF_GOOD_NOT_SAMPLE;
    }
    uint8_t x = 0u;
    for (unsigned i = 1u; i + 1u < n; i++) {
        x ^= p[i];
    }
    if (p[n - 1u] != x || (p[WIRE_JOY_OFF_FLAGS] & ~WIRE_JOY_FLAGS_KNOWN) != 0u) {
        return REF_GOOD_NOT_SAMPLE;
    }
    int16_t v[CRANE_AXES] = {0};
    for (uint32_t k = 0; k < axes; k++) {
        v[k] = (int16_t)fuzz_ld16(p + WIRE_JOY_OFF_VALUE + 2u * k);
        if (v[k] == INT16_MIN) {
            return REF_GOOD_NOT_SAMPLE;
        }
    }
    memcpy(ref_values, v, sizeof v);
    ref_flags = p[WIRE_JOY_OFF_FLAGS];
    return REF_GOOD_SAMPLE;
}

/* One byte; returns REF_* for a frame that ends with it. */
static int ref_byte(ref_xbee_t *r, uint8_t b)
{
    if (b == 0x7Eu && (r->mode == 2u || !r->in_frame)) {
        r->in_frame = 1u;    /* mode 2: a raw delimiter always starts a frame */
        r->esc = 0u;
        r->got = 0u;
        r->sum = 0u;
        return REF_NONE;
    }
    if (!r->in_frame) {
        return REF_NONE;
    }
    if (r->mode == 2u) {
        if (b == 0x7Du) {
            r->esc = 1u;
            return REF_NONE;
        }
        if (r->esc) {
            b ^= 0x20u;
            r->esc = 0u;
        }
    }
    r->got++;
    if (r->got == 1u) {
        r->len = (uint32_t)b << 8;
    } else if (r->got == 2u) {
        r->len |= b;
        if (r->len == 0u || r->len > FW_XBEE_MAX_DATA) {
            r->in_frame = 0u;
        }
    } else if (r->got <= 2u + r->len) {
        r->data[r->got - 3u] = b;
        r->sum = (uint8_t)(r->sum + b);
    } else {
        r->in_frame = 0u;
        if ((uint8_t)(r->sum + b) == 0xFFu) {
            return ref_payload(r->data, r->len);
        }
    }
    return REF_NONE;
}

static ref_xbee_t ref;

static void tick_once(fuzz_track_t *t, int preload, int paired)
{
    int16_t y = fw_device_tick(&board.dev);
    if (paired) {
        fw_device_poll(&board.dev); /* the main loop: writes a new remote session to the record */
    }
    fuzz_check_tick(t, &board.dev, y);
    fuzz_check_counters(t, &board.dev, 0);
    if (t->counters[FW_COUNTER_RADIO_SAMPLES] == 0u) {
        FUZZ_CHECK(fw_device_input(&board.dev) == 0 && y == 0, "input %d output %d without a valid sample",
                   fw_device_input(&board.dev), y);
    }
    if (preload) {
        fuzz_check_held(t, y, FUZZ_TABLE_QUALIFY, FUZZ_TABLE_MAX_DELAY, 0u);
    } else {
        fuzz_check_held(t, y, 0u, 0u, WIRE_TABLE_FLAG_NO_DRIVE);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1u) {
        return 0;
    }
    uint8_t cfg = data[0];
    uint8_t api_mode = (cfg & 1u) ? 2u : 1u;
    uint32_t tick_n = 1u << ((cfg >> 1) & 7u);
    int preload = (cfg & 0x10u) != 0;
    int paired = (cfg & 0x20u) != 0;
    uint8_t table[FW_TABLE_MAX_BYTES];
    uint32_t table_len = fuzz_make_table(table, WIRE_TICK_DEFAULT_PERIOD_US);
    fuzz_board_init(&board, preload ? table : NULL, table_len, 0u, 1, 0u);
    FUZZ_CHECK(!preload || board.init_rc == WIRE_ERR_OK, "preloaded table refused: %d", board.init_rc);
    fw_device_set_api_mode(&board.dev, api_mode);
    if (paired) {
        pair_board();
    }

    fuzz_track_t t;
    fuzz_track_init(&t, &board.dev);
    memset(&ref, 0, sizeof ref);
    ref.mode = api_mode;
    int posted = 0;           /* a data-frame sample was accepted since the last tick: its values */
    int16_t posted_values[CRANE_AXES] = {0};
    uint8_t posted_flags = 0u;
    for (size_t i = 1; i < size; i++) {
        uint32_t samples_before = fw_device_counter(&board.dev, FW_COUNTER_RADIO_SAMPLES);
        uint32_t frames_before = samples_before + fw_device_counter(&board.dev, FW_COUNTER_RADIO_DROPPED);
        fw_device_radio_byte(&board.dev, data[i]);
        int verdict = ref_byte(&ref, data[i]);
        uint32_t samples_after = fw_device_counter(&board.dev, FW_COUNTER_RADIO_SAMPLES);
        uint32_t frames_after = samples_after + fw_device_counter(&board.dev, FW_COUNTER_RADIO_DROPPED);
        FUZZ_CHECK(frames_after - frames_before <= 1u, "one byte ended %u frames", frames_after - frames_before);
        if (samples_after != samples_before) {
            FUZZ_CHECK(paired, "byte %zu: a sample accepted by an unpaired board", i);
            FUZZ_CHECK(verdict == REF_GOOD_SAMPLE || verdict == REF_GOOD_OTHER,
                       "byte %zu: a sample accepted where no good frame ends, or from a bad payload (%d)", i, verdict);
            if (verdict == REF_GOOD_SAMPLE) {
                posted = 1;
                memcpy(posted_values, ref_values, sizeof posted_values);
                posted_flags = ref_flags;
            } else {
                posted = 0;   /* another frame type: its value is the device's own reading */
            }
        }
        if (i % tick_n == 0u) {
            tick_once(&t, preload, paired);
            if (posted) {
                /* The newest sample is the input of this tick, on every axis: its values with
                 * ENABLE and no STOP, else 0. */
                const int drive = (posted_flags & WIRE_JOY_FLAG_ENABLE) && !(posted_flags & WIRE_JOY_FLAG_STOP);
                for (unsigned k = 0; k < CRANE_AXES; k++) {
                    int16_t want = drive ? posted_values[k] : 0;
                    FUZZ_CHECK(fw_device_axis_input(&board.dev, k) == want, "axis %u: sample %d flags 0x%02x read as %d",
                               k, posted_values[k], posted_flags, fw_device_axis_input(&board.dev, k));
                }
            }
            posted = 0;
        }
    }
    for (unsigned r = 0; r < 64u; r++) {
        tick_once(&t, preload, paired);
    }
    /* 64 ticks of silence: past the link timeout and the last delay, the crane is at rest. */
    FUZZ_CHECK(fw_device_output(&board.dev) == 0 && fw_device_state(&board.dev) == WIRE_STATE_QUALIFY,
               "after 64 silent ticks output %d state %u", fw_device_output(&board.dev),
               fw_device_state(&board.dev));
    uint8_t buf[16];
    FUZZ_CHECK(fw_device_tx_take(&board.dev, buf, sizeof buf) == 0u, "protocol output without a request");
    return 0;
}
