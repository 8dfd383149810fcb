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
 * check) with a valid magic, version, check, no unknown flag bit, axes 1 and a
 * value in -32767..32767. Everything else that forms a frame - bad checksum,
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
static void accept_sample(fw_device_t *dev, const fw_radio_src_t *src, int16_t value, uint8_t flags,
                          const fw_radio_seq_t *seq)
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
    fw_input_post_radio(dev, value, flags);
}

/* A data frame's RF data (RX64, RX16): exactly the joystick payload of wire.json, checked. */
static void rx_data(fw_device_t *dev, const fw_radio_src_t *src, const uint8_t *p, uint32_t n)
{
    if (n != WIRE_JOY_PAYLOAD_SIZE) {
        drop(dev);
        return;
    }
    uint8_t check = 0u;
    for (uint32_t i = WIRE_JOY_CHECK_FIRST; i < WIRE_JOY_CHECK_END; i++) {
        check ^= p[i];
    }
    int16_t value = (int16_t)fw_ld16(p + WIRE_JOY_OFF_VALUE);
    const uint8_t flags = p[WIRE_JOY_OFF_FLAGS];
    if (p[WIRE_JOY_OFF_MAGIC] != WIRE_JOY_MAGIC || p[WIRE_JOY_OFF_VERSION] != WIRE_JOY_VERSION ||
        p[WIRE_JOY_OFF_CHECK] != check || (flags & ~(uint32_t)WIRE_JOY_FLAGS_KNOWN) != 0u ||
        p[WIRE_JOY_OFF_AXES] != WIRE_JOY_AXES || value == INT16_MIN) {
        drop(dev);
        return;
    }
    fw_radio_seq_t seq;
    seq.session = fw_ld16(p + WIRE_JOY_OFF_SESSION);
    seq.seq = fw_ld16(p + WIRE_JOY_OFF_SEQ);
    accept_sample(dev, src, value, flags, &seq);
}

/* Frame-type dispatch: decode the source (64-bit address, or 16-bit, and the RX options byte)
 * of the frame types the board accepts; everything else is dropped. */
static void frame_done(fw_device_t *dev)
{
    const fw_xbee_t *xb = &dev->xbee;
    const uint8_t *d = xb->data;
    fw_radio_src_t src;
    memset(&src, 0, sizeof src);
    if (d[0] == XB_RX64 && xb->len >= XB_RX64_HDR) {
        src.has64 = 1u;
        memcpy(src.addr64, d + 1, sizeof src.addr64);
        src.options = d[10];
        rx_data(dev, &src, d + XB_RX64_HDR, xb->len - XB_RX64_HDR);
    } else if (d[0] == XB_RX16 && xb->len >= XB_RX16_HDR) {
        src.addr16 = (uint16_t)((d[1] << 8) | d[2]);
        src.options = d[4];
        rx_data(dev, &src, d + XB_RX16_HDR, xb->len - XB_RX16_HDR);
    } else {
        drop(dev);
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
        xb->len = (uint16_t)(byte << 8);
        xb->phase = FW_XB_LEN_LO;
        break;
    case FW_XB_LEN_LO:
        xb->len = (uint16_t)(xb->len | byte);
        if (xb->len == 0u || xb->len > FW_XBEE_MAX_DATA) {
            drop(dev);
            fw_radio_reset(dev);
        } else {
            xb->phase = FW_XB_DATA;
        }
        break;
    case FW_XB_DATA:
        xb->data[xb->pos++] = byte; /* pos < len <= FW_XBEE_MAX_DATA */
        xb->sum = (uint8_t)(xb->sum + byte);
        if (xb->pos >= xb->len) {
            xb->phase = FW_XB_SUM;
        }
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
