/*
 * eva_radio.c - Eva harness of the radio parser (XBee API frames in mode 1 or 2: data frames and
 * I/O-sample frames, the joystick payloads, pairing and replay) and of the tick, on a device with
 * the built-in default table and no port services: any radio byte, any API mode, ticks, in any
 * order and number (docs/proofs.md "Eva"). Not part of any build: only tools/prove.py reads it.
 *
 * Precision, not assumptions (docs/proofs.md "Eva"): the parser's bounds are relations between its
 * fields (pos < len <= FW_XBEE_MAX_DATA while the phase is DATA, len <= FW_XBEE_MAX_DATA in SUM),
 * which Eva's intervals keep only while the states of different phases stay apart. So the states
 * are split by the parser phase after every call (and inside fw_device_radio_byte at the two
 * places that pick the next phase from len and pos, kept through the return by
 * -eva-interprocedural-splits and -eva-interprocedural-history, tools/prove.py), and the widening
 * of pos and len stops first at the buffer's bounds instead of at 32767 or 65535. Splits and
 * widening hints only choose where Eva joins states: they assume nothing about the values.
 */
#include <string.h>

#include "__fc_builtin.h"
#include "fw_internal.h"

static fw_device_t dev;

int main(void)
{
    fw_port_t port;
    memset(&port, 0, sizeof port);
    (void)fw_device_init(&dev, &port);
    /*@ loop widen_hints dev.xbee.pos, FW_XBEE_MAX_DATA - 1, FW_XBEE_MAX_DATA;
        loop widen_hints dev.xbee.len, 0, 1, FW_XBEE_MAX_DATA; */
    while (Frama_C_nondet(0, 1)) {
        switch (Frama_C_interval(0, 2)) {
        case 0:
            (void)fw_device_tick(&dev);
            /*@ split dev.xbee.phase; */
            break;
        case 1:
            fw_device_radio_byte(&dev, (uint8_t)Frama_C_interval(0, 255));
            /*@ split dev.xbee.phase; */
            break;
        default:
            fw_device_set_api_mode(&dev, (uint8_t)Frama_C_interval(0, 255));
            /*@ split dev.xbee.phase; */
            break;
        }
    }
    return 0;
}
