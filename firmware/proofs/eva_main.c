/*
 * eva_main.c - the closed program Frama-C Eva analyses (docs/proofs.md "Absence of runtime
 * errors"). Not part of any build: only scripts/prove.sh reads it.
 *
 * One device, initialised from two flash slots of arbitrary contents (Frama_C_make_unknown: every
 * byte any value, so every image the validator accepts is among them, and every image it
 * refuses too), then an unbounded sequence of the core's entry points in any order with any
 * arguments: the tick, a protocol byte, a radio byte, fw_device_poll, fw_device_tx_take, the
 * bench joystick, a rope length, a board fault, an API mode. Eva's abstraction of the loop
 * covers every finite sequence, so an alarm-free run means no runtime error for any input
 * bytes in any interleaving the main loop and the ISRs can produce between whole calls.
 *
 * The port's services are stubs whose behaviour is stated in ACSL before each: what the core
 * may assume of a port (docs/proofs.md lists them); Eva checks each stub against its contract.
 * The flash services are the A/B store proofs' fw_spec_* functions (fw_internal.h), so that the
 * store's `port` precondition (fw_store_port) holds of this port and Eva checks it at every call:
 * their contracts there are theirs too, flash_mem the bytes their ghost cells stand for, and
 * fw_flash_slot_bytes the size of every slot's view.
 */
#include <string.h>

#include "__fc_builtin.h"
#include "fw_internal.h"

/* Every slot is a view of EVA_SLOT_BYTES: the port's slot_size is at most that (its contract). */
#define EVA_SLOT_BYTES (FW_TABLE_MAX_BYTES + 64u)
#define EVA_SLOTS 4u /* table slots 0, 1 and pairing-record slots 2, 3 */

static uint8_t flash_mem[EVA_SLOTS][EVA_SLOT_BYTES];
static volatile uint32_t timer_reg;
static fw_device_t dev;
static int ctx_token;

/*@ ensures \result == 0 || \result == -1; */
int fw_spec_flash_erase(void *ctx, unsigned slot)
{
    (void)ctx;
    if (slot < EVA_SLOTS) {
        Frama_C_make_unknown((char *)flash_mem[slot], EVA_SLOT_BYTES); /* an erase may be cut: any bytes */
    }
    return Frama_C_interval(-1, 0);
}

/*@ ensures \result == 0 || \result == -1; */
int fw_spec_flash_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data, uint32_t len)
{
    (void)ctx;
    (void)data;
    if (slot < EVA_SLOTS && offset <= EVA_SLOT_BYTES && len <= EVA_SLOT_BYTES - offset) {
        Frama_C_make_unknown((char *)flash_mem[slot] + offset, len); /* cut or failing: any bytes */
    }
    return Frama_C_interval(-1, 0);
}

/* NULL or the slot's bytes; its contract is the core's (fw_internal.h) */
const uint8_t *fw_spec_flash_read(void *ctx, unsigned slot)
{
    (void)ctx;
    if (slot >= EVA_SLOTS || Frama_C_nondet(0, 1)) {
        return NULL;
    }
    return flash_mem[slot];
}

/*@ assigns \nothing; */
static void stub_dac_write(void *ctx, int16_t command_q15)
{
    (void)ctx;
    (void)command_q15;
}

/*@ assigns \nothing; */
static void stub_axis_write(void *ctx, unsigned axis, int16_t command_q15)
{
    (void)ctx;
    (void)axis;
    (void)command_q15;
}

/*@ assigns \result \from \nothing; */
static uint32_t stub_timer_now(void *ctx)
{
    (void)ctx;
    return Frama_C_unsigned_int_interval(0u, UINT32_MAX);
}

/*@ assigns \result \from \nothing; */
static uint32_t stub_rope_adc(void *ctx)
{
    (void)ctx;
    return Frama_C_unsigned_int_interval(0u, UINT32_MAX);
}

int main(void)
{
    fw_port_t port;
    memset(&port, 0, sizeof port);
    //@ ghost fw_flash_slot_bytes = EVA_SLOT_BYTES;
    for (unsigned s = 0; s < EVA_SLOTS; s++) {
        Frama_C_make_unknown((char *)flash_mem[s], EVA_SLOT_BYTES);
    }
    port.ctx = &ctx_token;
    port.slot_size = Frama_C_unsigned_int_interval(0u, EVA_SLOT_BYTES);
    if (Frama_C_nondet(0, 1)) {
        port.flash_erase = fw_spec_flash_erase;
        port.flash_program = fw_spec_flash_program;
        port.flash_read = fw_spec_flash_read;
    }
    if (Frama_C_nondet(0, 1)) {
        port.dac_write = stub_dac_write;
        port.axis_write = stub_axis_write;
    }
    if (Frama_C_nondet(0, 1)) {
        port.timer_now = stub_timer_now;
    } else if (Frama_C_nondet(0, 1)) {
        port.timer_counter = &timer_reg;
    }
    port.timer_per_tick = Frama_C_unsigned_int_interval(0u, UINT32_MAX);
    port.board = (uint8_t)Frama_C_interval(0, 255);
    port.flash_stalls_tick = (uint8_t)Frama_C_interval(0, 1);
    port.pair_slots = (uint8_t)(Frama_C_nondet(0, 1) ? 2 : 0);
    port.tick_us = Frama_C_unsigned_int_interval(0u, UINT32_MAX);
    if (Frama_C_nondet(0, 1)) {
        port.rope_adc = stub_rope_adc;
    }
    (void)fw_device_init(&dev, &port);

    uint8_t out[64];
    int16_t values[CRANE_AXES];
    /* Where Eva's widening of this loop stops for each axis's accumulator (a hint assumes
     * nothing): +-2^62, tick_deliver's y_bounded, which its y_kept keeps. Without them the
     * widening jumps to the int64 range and y_bounded is left open. */
    /*@ widen_hints dev.axis[0].y_acc, 4611686018427387904, -4611686018427387904; */
#if CRANE_AXES > 1
    /*@ widen_hints dev.axis[1].y_acc, 4611686018427387904, -4611686018427387904; */
#endif
#if CRANE_AXES > 2
    /*@ widen_hints dev.axis[2].y_acc, 4611686018427387904, -4611686018427387904; */
#endif
#if CRANE_AXES > 3
    /*@ widen_hints dev.axis[3].y_acc, 4611686018427387904, -4611686018427387904; */
#endif
#if CRANE_AXES > 4
    /*@ widen_hints dev.axis[4].y_acc, 4611686018427387904, -4611686018427387904; */
#endif
#if CRANE_AXES > 5
    /*@ widen_hints dev.axis[5].y_acc, 4611686018427387904, -4611686018427387904; */
#endif
#if CRANE_AXES > 6
    /*@ widen_hints dev.axis[6].y_acc, 4611686018427387904, -4611686018427387904; */
#endif
#if CRANE_AXES > 7
    /*@ widen_hints dev.axis[7].y_acc, 4611686018427387904, -4611686018427387904; */
#endif
#if CRANE_AXES > 8
#error "eva_main.c: a widening hint for each axis past the eighth"
#endif
    while (Frama_C_nondet(0, 1)) {
        switch (Frama_C_interval(0, 9)) {
        case 0:
            (void)fw_device_tick(&dev);
            break;
        case 1:
            fw_device_serial_byte(&dev, (uint8_t)Frama_C_interval(0, 255));
            break;
        case 2:
            fw_device_radio_byte(&dev, (uint8_t)Frama_C_interval(0, 255));
            break;
        case 3:
            (void)fw_device_poll(&dev);
            break;
        case 4:
            (void)fw_device_tx_take(&dev, out, Frama_C_unsigned_int_interval(0u, sizeof out));
            break;
        case 5:
            fw_device_joystick(&dev, (int16_t)Frama_C_interval(INT16_MIN, INT16_MAX));
            break;
        case 6:
            for (unsigned i = 0; i < CRANE_AXES; i++) {
                values[i] = (int16_t)Frama_C_interval(INT16_MIN, INT16_MAX);
            }
            (void)fw_device_joystick_axes(&dev, values, Frama_C_unsigned_int_interval(0u, CRANE_AXES + 1u));
            break;
        case 7:
            (void)fw_device_rope_length(&dev, (uint16_t)Frama_C_interval(0, 65535));
            break;
        case 8:
            fw_device_board_fault(&dev, (uint8_t)Frama_C_interval(0, 255));
            break;
        default:
            fw_device_set_api_mode(&dev, (uint8_t)Frama_C_interval(0, 255));
            break;
        }
    }
    return 0;
}
