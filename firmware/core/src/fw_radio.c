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
 * Accepted: RX64 (0x80: src64[8], rssi, options, data) and RX16 (0x81:
 * src16[2], rssi, options, data) whose data is exactly the version 2 joystick
 * payload of wire.json (magic, version, seq, flags, axes, value, check) with a
 * valid magic, version, check, no unknown flag bit, axes 1 and a value in
 * -32767..32767; the value and its flags (STOP, ENABLE) are posted to the tick
 * (fw_input_post_radio). Everything else that forms a frame - bad checksum,
 * length 0 or above FW_XBEE_MAX_DATA, another frame type, a payload of the
 * wrong size or content (a version 1 payload: no enable bit, so it never
 * drives), a frame cut short by a new delimiter (mode 2) - is dropped and
 * counted in radio_dropped. Bytes outside frames are ignored.
 * A valid sample whose seq is not the previous seq + 1 (mod 2^16) counts one
 * sequence gap (the first sample after init does not); it is used anyway.
 */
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

static void frame_done(fw_device_t *dev)
{
    fw_xbee_t *xb = &dev->xbee;
    uint32_t hdr;
    if (xb->data[0] == XB_RX64) {
        hdr = XB_RX64_HDR;
    } else if (xb->data[0] == XB_RX16) {
        hdr = XB_RX16_HDR;
    } else {
        drop(dev);
        return;
    }
    if (xb->len != hdr + WIRE_JOY_PAYLOAD_SIZE) {
        drop(dev);
        return;
    }
    const uint8_t *p = xb->data + hdr;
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
    uint16_t seq = fw_ld16(p + WIRE_JOY_OFF_SEQ);
    if (xb->have_seq && seq != (uint16_t)(xb->last_seq + 1u)) {
        fw_count(dev, FW_COUNTER_RADIO_SEQ_GAPS);
    }
    xb->have_seq = 1u;
    xb->last_seq = seq;
    fw_count(dev, FW_COUNTER_RADIO_SAMPLES);
    fw_input_post_radio(dev, value, flags);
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
