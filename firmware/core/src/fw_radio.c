/*
 * fw_radio.c - XBee 802.15.4 API frame parser for the radio UART (O(1) per byte, ISR).
 *
 * Frame: 0x7E, length (u16 big endian, bytes of frame data), frame data
 * (type first), checksum (0xFF - low byte of the sum of the frame data).
 * API mode 1: bytes are raw; a 0x7E inside a frame is data, frames are
 * parsed by their length. API mode 2: after the delimiter every 0x7E, 0x7D,
 * 0x11, 0x13 travels as 0x7D, byte ^ 0x20; a raw 0x7E always starts a new
 * frame (the one in progress is dropped as truncated).
 *
 * Accepted frames: RX64 (0x80: src64[8], rssi, options, data) and RX16 (0x81:
 * src16[2], rssi, options, data) whose data is exactly the version 2 joystick
 * payload of wire.json (magic, version, session, seq, flags, axes, value,
 * check), or version 3 (the same, then rope_mm before the check: a table set's
 * RADIO rope length), with a valid magic, version for its size, check, no
 * unknown flag bit, axes 1 and a value in -32767..32767. Everything else that forms a frame - bad checksum,
 * length 0 or above FW_XBEE_MAX_DATA, another frame type, a payload of the
 * wrong size or content (a version 1 payload: no enable bit, so it never
 * drives), a frame cut short by a new delimiter (mode 2) - is dropped and
 * counted in radio_dropped. Bytes outside frames are ignored.
 * Every valid sample then goes through accept_sample, the one accept path:
 * broadcasts, sources other than the paired remote's 64-bit address (RX16
 * included: a 16-bit address is a setting anyone can copy), samples not newer
 * than the last (session, seq) of the remote, and a new session until it is
 * written to the pairing record are dropped and counted; only the rest reach
 * the tick (fw_input_post_radio) and feed the link watchdog.
 *
 * Also accepted: I/O sample frames (0x82 from a 64-bit, 0x83 from a 16-bit source,
 * wire.json radio.io_sample) of a remote module that samples the joystick on its own
 * AD0 pin: decoded by io_decode (count, channel mask, DIO and ADC samples), the newest
 * ADC sample turned into Q15 by the table's calibration (adc_to_q15), ENABLE and STOP
 * from the DIO lines, then accept_sample like any sample (pairing, broadcasts) with no
 * sequence: no gap or staleness check, only the link watchdog bounds how long one frame
 * is held (docs/firmware.md "XBee I/O samples").
 */
#include <string.h>

#include "fw_internal.h"

enum { FW_XB_HUNT = 0, FW_XB_LEN_HI, FW_XB_LEN_LO, FW_XB_DATA, FW_XB_SUM };

#define XB_DELIM 0x7Eu
#define XB_ESC 0x7Du
#define XB_RX64 0x80u
#define XB_RX16 0x81u
#define XB_RX64_HDR 11u /* type, src64[8], rssi, options */
#define XB_RX16_HDR 5u  /* type, src16[2], rssi, options */

void fw_radio_reset(fw_device_t *dev)
{
    uint8_t mode = dev->xbee.api_mode;
    dev->xbee.phase = FW_XB_HUNT;
    dev->xbee.escaped = 0u;
    dev->xbee.len = 0u;
    dev->xbee.pos = 0u;
    dev->xbee.sum = 0u;
    dev->xbee.api_mode = mode;
}

void fw_device_set_api_mode(fw_device_t *dev, uint8_t api_mode)
{
    if (dev == NULL || (api_mode != 1u && api_mode != 2u)) {
        return;
    }
    dev->xbee.api_mode = api_mode;
    fw_radio_reset(dev);
}

static void drop(fw_device_t *dev) { fw_count(dev, FW_COUNTER_RADIO_DROPPED); }

/* The one accept path: every joystick sample the radio delivers, whatever its frame type,
 * passes here with its decoded source, value, flags and (when the frame carries one) its
 * sequence. In order: a broadcast (RX options) is dropped (radio_broadcast); during a teach-in
 * a unicast sample from a 64-bit source is captured for the main loop and drives nothing; a
 * sample not from the paired remote's 64-bit address, or any while unpaired, is dropped
 * (radio_foreign); a sequence not newer than the last seen of the remote is dropped
 * (radio_stale); a sample of a new session is dropped until the main loop has written the
 * session to the pairing record (radio_session_wait); the rest is posted to the tick. Only a
 * posted sample feeds the link watchdog. */
static void accept_sample(fw_device_t *dev, const fw_radio_src_t *src, const int16_t *values, unsigned n,
                          uint8_t flags, const fw_radio_seq_t *seq, int32_t rope_mm)
{
    fw_pair_t *pr = &dev->pair;
    if ((src->options & (WIRE_RX_OPT_ADDRESS_BROADCAST | WIRE_RX_OPT_PAN_BROADCAST)) != 0u) {
        fw_count(dev, FW_COUNTER_RADIO_BROADCAST);
        return;
    }
    if (pr->teach) {
        if (src->has64 && pr->taught_count == pr->taught_seen) { /* the first capture wins */
            memcpy(pr->teach_addr64, src->addr64, sizeof pr->teach_addr64);
            pr->teach_has_session = seq != NULL;
            pr->teach_session = seq != NULL ? seq->session : 0u;
            pr->taught_count = (uint8_t)(pr->taught_count + 1u);
        }
        fw_count(dev, FW_COUNTER_RADIO_FOREIGN);
        return;
    }
    if (!pr->paired || !src->has64 || memcmp(src->addr64, pr->addr64, sizeof pr->addr64) != 0) {
        fw_count(dev, FW_COUNTER_RADIO_FOREIGN);
        return;
    }
    if (seq != NULL) {
        if (pr->cur_gen != pr->gen) { /* a new pairing: its remote's tracking starts afresh */
            pr->cur_gen = pr->gen;
            pr->cur_valid = 0u;
        }
        if (pr->cur_valid && seq->session == pr->cur_session) {
            if (!fw_newer16(seq->seq, pr->last_seq)) {
                fw_count(dev, FW_COUNTER_RADIO_STALE);
                return;
            }
            if (seq->seq != (uint16_t)(pr->last_seq + 1u)) {
                fw_count(dev, FW_COUNTER_RADIO_SEQ_GAPS);
            }
        } else {
            /* The first sample of a session: newer than the one tracked, or else than the
             * record's; the record's own session again only if it was written in this boot. */
            int ok;
            if (pr->cur_valid) {
                ok = fw_newer16(seq->session, pr->cur_session);
            } else if (!pr->session_known) {
                ok = 1;
            } else {
                ok = fw_newer16(seq->session, pr->session) || (pr->live && seq->session == pr->session);
            }
            if (!ok) {
                fw_count(dev, FW_COUNTER_RADIO_STALE);
                return;
            }
            pr->cur_valid = 1u;
            pr->cur_session = seq->session;
        }
        pr->last_seq = seq->seq;
        if (!(pr->live && pr->session_known && pr->session == seq->session)) {
            pr->want_session = seq->session; /* then the count: the main loop reads both */
            pr->want_count = (uint8_t)(pr->want_count + 1u);
            fw_count(dev, FW_COUNTER_RADIO_SESSION_WAIT);
            return;
        }
    }
    fw_count(dev, FW_COUNTER_RADIO_SAMPLES);
    /* A version 3 payload: its rope length too (before the sample), for a set that takes it
     * (read through active_idx as rx_io reads the table: one valid set). */
    if (rope_mm >= 0 && dev->taps[dev->active_idx].rope_source == WIRE_ROPE_SRC_RADIO) {
        uint32_t count = ((dev->rope_radio_mail >> 24) + 1u) & 0xFFu;
        dev->rope_radio_mail = (count << 24) | (uint32_t)rope_mm;
    }
    fw_input_post_radio(dev, values, n, flags);
}

/* A data frame's RF data (RX64, RX16): exactly a joystick payload of wire.json, version 2 or
 * version 3 (the same fields and checks, then rope_mm before the check), with 1 .. CRANE_AXES
 * values (value, then one i16 per further axis), checked; the version byte tells the versions
 * apart, the size must then be the one of its version and axes count. */
static void rx_data(fw_device_t *dev, const fw_radio_src_t *src, const uint8_t *p, uint32_t n)
{
    if (n < WIRE_JOY_PAYLOAD_SIZE) {
        drop(dev);
        return;
    }
    const int v3 = p[WIRE_JOY_OFF_VERSION] == WIRE_JOY3_VERSION;
    const uint32_t axes = p[WIRE_JOY_OFF_AXES];
    if (p[WIRE_JOY_OFF_MAGIC] != WIRE_JOY_MAGIC || (!v3 && p[WIRE_JOY_OFF_VERSION] != WIRE_JOY_VERSION) ||
        axes < 1u || axes > CRANE_AXES) {
        drop(dev);
        return;
    }
    /* the size of its version and axes count, formed once axes is in range: n then equals one of
     * a few small sizes, which bounds every read below on n alone (Eva) */
    const uint32_t want = (v3 ? WIRE_JOY3_PAYLOAD_SIZE : WIRE_JOY_PAYLOAD_SIZE) + 2u * (axes - 1u);
    if (n != want) {
        drop(dev);
        return;
    }
    uint8_t check = 0u;
    for (uint32_t i = WIRE_JOY_CHECK_FIRST; i < n - 1u; i++) { /* check bytes [1, n - 1): both versions */
        check ^= p[i];
    }
    int16_t values[CRANE_AXES] = {0}; /* axes of them set below (Eva cannot tie the reads to axes) */
    int bad = p[n - 1u] != check;
    for (uint32_t i = 0; i < axes; i++) {
        values[i] = (int16_t)fw_ld16(p + WIRE_JOY_OFF_VALUE + 2u * i);
        bad |= values[i] == INT16_MIN;
    }
    const uint8_t flags = p[WIRE_JOY_OFF_FLAGS];
    if (bad || (flags & ~(uint32_t)WIRE_JOY_FLAGS_KNOWN) != 0u) {
        drop(dev);
        return;
    }
    fw_radio_seq_t seq;
    seq.session = fw_ld16(p + WIRE_JOY_OFF_SESSION);
    seq.seq = fw_ld16(p + WIRE_JOY_OFF_SEQ);
    /* version 3: rope_mm is the two bytes before the check, after the last value */
    accept_sample(dev, src, values, axes, flags, &seq, v3 ? (int32_t)fw_ld16(p + n - 3u) : -1);
}

/* ---------------- XBee I/O samples (the joystick on the remote module's ADC) ---------------- */

#define XB_IO_MASK_ADC_SHIFT 9u      /* channel mask bits 9..14: A0..A5 */
#define XB_IO_MASK_ADC_BITS 0x3Fu
#define XB_IO_MASK_RESERVED 0x8000u
#define XB_IO_HDR 3u                 /* count, channel mask (u16 big-endian) */
#define XB_IO_NEED ((1u << (XB_IO_MASK_ADC_SHIFT + WIRE_IO_ADC_CHANNEL)) | (1u << WIRE_IO_ENABLE_DIO) | \
                    (1u << WIRE_IO_STOP_DIO))

/* A big-endian 16-bit word of an I/O sample frame (the channel mask, the DIO word, an ADC value). */
/*@ requires \valid_read(p + (0 .. 1));
    assigns \nothing; */
static inline uint32_t ld16_be(const uint8_t *p) { return ((uint32_t)p[0] << 8) | p[1]; }

static uint32_t bits_set(uint32_t v)
{
    uint32_t n = 0u;
    for (; v != 0u; v &= v - 1u) {
        n++;
    }
    return n;
}

/*
 * Decode the sample data of the I/O sample frame f of n bytes, which starts at f[at] (after
 * type, src, rssi, options): f[at] count, f[at + 1 .. at + 2] channel mask (big-endian), then
 * count samples of [DIO word if any D bit: always
 * here, the required mask has the enable and stop lines] and one big-endian value per ADC bit,
 * lowest channel first. Accepts only a frame whose mask has
 * the joystick's ADC channel and the enable and stop lines, no reserved bit, 1..max_samples
 * samples, a length of exactly at + 3 + count x sample size, and every ADC value <= adc_max_lsb.
 * Returns 1 with *raw = the newest sample of the joystick channel and *flags = ENABLE if
 * every sample shows the enable line active, STOP if any sample shows the stop line active
 * (a STOP press shorter than the packet interval is not lost); else 0 (dropped).
 * Work: count <= max_samples samples of <= 6 values each; n <= FW_XBEE_MAX_DATA.
 */
static int io_decode(const uint8_t *f, uint32_t at, uint32_t n, uint16_t *raw, uint8_t *flags)
{
    if (at + XB_IO_HDR > n) {
        return 0;
    }
    const uint32_t count = f[at];
    const uint32_t mask = ld16_be(f + at + 1u);
    if (count == 0u || count > WIRE_IO_MAX_SAMPLES || (mask & XB_IO_MASK_RESERVED) != 0u ||
        (mask & XB_IO_NEED) != XB_IO_NEED) {
        return 0;
    }
    const uint32_t adc_bits = (mask >> XB_IO_MASK_ADC_SHIFT) & XB_IO_MASK_ADC_BITS;
    const uint32_t nadc = bits_set(adc_bits);
    const uint32_t joy = bits_set(adc_bits & ((1u << WIRE_IO_ADC_CHANNEL) - 1u)); /* its index */
    /* Each sample: the DIO word (XB_IO_NEED has D lines), then the nadc values, big-endian words
     * read at the one position at in the frame, tested against n before each word, and at == n
     * after the last: a length of exactly at + 3 + count x (2 + 2 nadc), the frames a length
     * check first would accept (every refusal here returns 0), with every read bounded by that
     * test on at alone (Eva: an index into the frame itself, whatever the header's size). */
    uint32_t enable = 1u, stop = 0u, value = 0u;
    at += XB_IO_HDR;
    for (uint32_t i = 0; i < count; i++) {
        if (at + 2u > n) { /* the DIO word inside the frame */
            return 0;
        }
        const uint32_t dio = ld16_be(f + at);
        at += 2u;
        for (uint32_t j = 0; j < nadc; j++) {
            if (at + 2u > n) { /* this value inside the frame */
                return 0;
            }
            const uint32_t v = ld16_be(f + at);
            at += 2u;
            if (v > WIRE_IO_ADC_MAX_LSB) {
                return 0;
            }
            if (j == joy) {
                value = v;
            }
        }
        enable &= (uint32_t)(((dio >> WIRE_IO_ENABLE_DIO) & 1u) == WIRE_IO_ENABLE_ACTIVE_LEVEL);
        stop |= (uint32_t)(((dio >> WIRE_IO_STOP_DIO) & 1u) == WIRE_IO_STOP_ACTIVE_LEVEL);
    }
    if (at != n) {
        return 0;
    }
    *raw = (uint16_t)value;
    *flags = (uint8_t)((enable ? WIRE_JOY_FLAG_ENABLE : 0u) | (stop ? WIRE_JOY_FLAG_STOP : 0u));
    return 1;
}

/*
 * A 10-bit ADC reading to Q15 of full speed with the table's calibration:
 *   q = round((raw - centre) x 32767 / span), halves away from zero, saturated to +-32767.
 * Bounds (the validator guarantees span_min_lsb <= span, span <= centre, centre + span <=
 * adc_max_lsb; io_decode guarantees raw <= adc_max_lsb = 1023):
 *   |d| = |raw - centre| <= 1023, so |d| x 32767 <= 1023 x 32767 = 33,520,641 < 2^31 and
 *   |d| x 32767 + span / 2 <= 33,520,641 + 511 < 2^31: no int32/uint32 overflow.
 *   |d| <= span gives (|d| x 32767 + span / 2) / span <= 32767 + (span / 2) / span < 32768,
 *   i.e. <= 32767 in integers: inside the calibrated range the result is never clamped and
 *   d = +-span maps to exactly +-32767; beyond it (a stick past its calibrated end, a drifted
 *   centre) the quotient is clamped to 32767. -32768 is never produced (INT16_MIN is not a
 *   speed: wire.json value range -32767..32767).
 *   Rounding: (m + floor(span / 2)) / span rounds m / span to nearest, ties (odd span never
 *   ties; even span: m / span = k + 1/2) up in magnitude, so q(-d) = -q(d) exactly.
 * Integer division (UDIV on the Cortex-M3, 2..12 cycles) in the radio ISR; no float.
 */
static int16_t adc_to_q15(uint32_t raw, uint32_t centre, uint32_t span)
{
    const uint32_t mag = raw >= centre ? raw - centre : centre - raw;
    uint32_t q = (mag * (uint32_t)INT16_MAX + span / 2u) / span;
    if (q > (uint32_t)INT16_MAX) {
        q = (uint32_t)INT16_MAX;
    }
    return raw >= centre ? (int16_t)q : (int16_t)-(int32_t)q;
}

/* An I/O sample frame f of n bytes (0x82/0x83), its sample data from f[at] (after source, rssi
 * and options; io_decode indexes the frame itself, so that Eva bounds its reads): a joystick
 * sample for accept_sample (no sequence) if io_decode accepts it and the table in force has a
 * calibration (span > 0); else dropped and counted.
 * The table is read from the radio ISR: taps[active_idx] is only ever replaced in the
 * other slot (a pending commit parses into taps[!active_idx]) and swapped by one byte store
 * of the tick, so both fields read here belong to one valid table. */
static void rx_io(fw_device_t *dev, const fw_radio_src_t *src, const uint8_t *f, uint32_t at, uint32_t n)
{
    const fw_taps_t *t = &dev->taps[dev->active_idx];
    uint16_t raw = 0u;
    uint8_t flags = 0u;
    if (t->adc_span_lsb == 0u || !io_decode(f, at, n, &raw, &flags)) {
        drop(dev);
        return;
    }
    const int16_t value = adc_to_q15(raw, t->adc_centre_lsb, t->adc_span_lsb);
    accept_sample(dev, src, &value, 1u, flags, NULL, -1); /* the module's one stick: axis 0 */
}

/* Frame-type dispatch: the accepted types are data (RX64, RX16) and I/O samples (0x82, 0x83),
 * each from a 64-bit source (type, src64[8], rssi, options) or a 16-bit one (type, src16[2],
 * rssi, options); the source is decoded once, the same way for both kinds; everything else is
 * dropped. */
static void frame_done(fw_device_t *dev)
{
    const fw_xbee_t *xb = &dev->xbee;
    const uint8_t *d = xb->data;
    const int data = d[0] == XB_RX64 || d[0] == XB_RX16;
    const int has64 = d[0] == XB_RX64 || d[0] == WIRE_IO_FRAME_TYPE_64;
    const uint32_t hdr = has64 ? XB_RX64_HDR : XB_RX16_HDR;
    if (!(data || d[0] == WIRE_IO_FRAME_TYPE_64 || d[0] == WIRE_IO_FRAME_TYPE_16) || xb->len < hdr) {
        drop(dev);
        return;
    }
    fw_radio_src_t src;
    memset(&src, 0, sizeof src);
    src.has64 = (uint8_t)has64;
    if (has64) {
        memcpy(src.addr64, d + 1, sizeof src.addr64);
    }
    src.options = d[hdr - 1u]; /* the options byte ends the header */
    if (data) {
        rx_data(dev, &src, d + hdr, xb->len - hdr);
    } else {
        rx_io(dev, &src, d, hdr, xb->len);
    }
}

void fw_device_radio_byte(fw_device_t *dev, uint8_t byte)
{
    if (dev == NULL) {
        return;
    }
    fw_xbee_t *xb = &dev->xbee;
    if (xb->api_mode == 2u) {
        if (byte == XB_DELIM) {
            if (xb->phase != FW_XB_HUNT) {
                drop(dev); /* cut short by a new frame */
            }
            fw_radio_reset(dev);
            xb->phase = FW_XB_LEN_HI;
            return;
        }
        if (xb->phase == FW_XB_HUNT) {
            return;
        }
        if (byte == XB_ESC) {
            xb->escaped = 1u;
            return;
        }
        if (xb->escaped) {
            byte ^= 0x20u;
            xb->escaped = 0u;
        }
    }
    switch (xb->phase) {
    case FW_XB_HUNT:
        if (byte == XB_DELIM) {
            fw_radio_reset(dev);
            xb->phase = FW_XB_LEN_HI;
        }
        break;
    case FW_XB_LEN_HI:
        xb->len_hi = byte;
        xb->phase = FW_XB_LEN_LO;
        break;
    case FW_XB_LEN_LO: {
        /* len holds only an accepted length, so every reader sees len <= FW_XBEE_MAX_DATA (Eva
         * bounds the frame's reads by it) */
        const uint32_t len = ((uint32_t)xb->len_hi << 8) | byte;
        if (len == 0u || len > FW_XBEE_MAX_DATA) {
            drop(dev);
            fw_radio_reset(dev);
        } else {
            xb->len = (uint16_t)len;
            xb->phase = FW_XB_DATA;
        }
        /*@ split xb->phase; */ /* Eva: keep a dropped header apart from a frame's (eva_radio.c) */
        break;
    }
    case FW_XB_DATA:
        /* always so (pos < len <= FW_XBEE_MAX_DATA): the bound stated on pos alone, for Eva */
        if (xb->pos < FW_XBEE_MAX_DATA) {
            xb->data[xb->pos] = byte;
        }
        xb->pos++;
        xb->sum = (uint8_t)(xb->sum + byte);
        if (xb->pos >= xb->len) {
            xb->phase = FW_XB_SUM;
        }
        /*@ split xb->phase; */ /* Eva: keep the last data byte apart from the others */
        break;
    case FW_XB_SUM:
        if ((uint8_t)(xb->sum + byte) != 0xFFu) {
            drop(dev);
        } else {
            frame_done(dev);
        }
        fw_radio_reset(dev);
        break;
    default:
        fw_radio_reset(dev);
        break;
    }
}
