/*
 * eva_radio.c - Eva harness of the radio parser (XBee API frames in mode 1 or 2: data frames and
 * I/O-sample frames, the joystick payloads, pairing and replay) and of the tick, on a device with
 * the built-in default table and no port services: any radio byte, any API mode, ticks, in any
 * order and number (docs/proofs.md "Eva"). Not part of any build: only tools/prove.py reads it.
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
    while (Frama_C_nondet(0, 1)) {
        switch (Frama_C_interval(0, 2)) {
        case 0:
            (void)fw_device_tick(&dev);
            break;
        case 1:
            fw_device_radio_byte(&dev, (uint8_t)Frama_C_interval(0, 255));
            break;
        default:
            fw_device_set_api_mode(&dev, (uint8_t)Frama_C_interval(0, 255));
            break;
        }
    }
    return 0;
}
