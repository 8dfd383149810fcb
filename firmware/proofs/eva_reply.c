/*
 * eva_reply.c - Eva harness of the reply queue (docs/proofs.md "Eva"): fw_tx_put_reply with any
 * head and tail of the queue, any command, sequence and payload up to one byte more than the
 * largest. Its writes outside its locals must be the reply ring and its head only (tools/prove.py
 * checks Eva's outputs): the A/B store's WP proof takes fw_tx_put_reply's `assigns` from here.
 * Not part of any build: only tools/prove.py reads it.
 */
#include "__fc_builtin.h"
#include "fw_internal.h"

static fw_device_t dev;
static uint8_t payload[WIRE_SERIAL_MAX_PAYLOAD + 1u];

int main(void)
{
    Frama_C_make_unknown((char *)payload, sizeof payload);
    dev.txr_head = Frama_C_unsigned_int_interval(0u, UINT32_MAX);
    dev.txr_tail = Frama_C_unsigned_int_interval(0u, UINT32_MAX);
    const uint32_t len = Frama_C_unsigned_int_interval(0u, sizeof payload);
    return fw_tx_put_reply(&dev, (uint8_t)Frama_C_interval(0, 255), (uint8_t)Frama_C_interval(0, 255), payload, len);
}
