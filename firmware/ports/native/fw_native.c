/* fw_native.c - RAM flash port and batch runner of the native build (see fw_native.h). */
#include "fw_native.h"

#include <string.h>

size_t fw_native_port_size(void) { return sizeof(fw_native_port_t); }

/* Slots 0, 1: the table slots in mem; 2, 3: the pairing records in pair_mem (NULL: none). */
static uint8_t *slot_mem(fw_native_flash_t *f, unsigned slot, uint32_t *size)
{
    if (slot <= 1u && f->mem != NULL) {
        *size = f->slot_size;
        return f->mem + (size_t)slot * f->slot_size;
    }
    if ((slot == 2u || slot == 3u) && f->pair_mem != NULL) {
        *size = FW_NATIVE_PAIR_SLOT_BYTES;
        return f->pair_mem + (size_t)(slot - 2u) * FW_NATIVE_PAIR_SLOT_BYTES;
    }
    return NULL;
}

static int ram_erase(void *ctx, unsigned slot)
{
    fw_native_port_t *np = ctx;
    fw_native_flash_t *f = &np->flash;
    uint32_t size = 0u;
    uint8_t *m = slot_mem(f, slot, &size);
    if (m == NULL || f->dead) {
        return -1;
    }
    memset(m, 0xFF, size);
    f->erases++;
    return 0;
}

static int ram_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data, uint32_t len)
{
    fw_native_port_t *np = ctx;
    fw_native_flash_t *f = &np->flash;
    uint32_t size = 0u;
    uint8_t *m = slot_mem(f, slot, &size);
    if (m == NULL || f->dead || data == NULL || offset > size || len > size - offset) {
        return -1;
    }
    f->programs++;
    uint8_t *dst = m + offset;
    for (uint32_t i = 0; i < len; i++) {
        if (f->budget == 0) {
            f->dead = 1u; /* power gone part way through */
            return -1;
        }
        if (f->budget > 0) {
            f->budget--;
        }
        dst[i] = (uint8_t)(dst[i] & data[i]);
        f->bytes_programmed++;
    }
    return 0;
}

static const uint8_t *ram_read(void *ctx, unsigned slot)
{
    fw_native_port_t *np = ctx;
    uint32_t size = 0u;
    return slot_mem(&np->flash, slot, &size);
}

static void ram_dac(void *ctx, int16_t v)
{
    fw_native_port_t *np = ctx;
    np->dac = v;
    np->dac_writes++;
}

static void ram_axis(void *ctx, unsigned axis, int16_t v)
{
    fw_native_port_t *np = ctx;
    if (axis < CRANE_AXES) {
        np->axis_out[axis] = v;
    }
    np->axis_writes++;
}

static uint32_t ram_rope_adc(void *ctx)
{
    const fw_native_port_t *np = ctx;
    return np->rope_adc_lsb;
}

void fw_native_set_rope_adc(fw_native_port_t *np, uint32_t count)
{
    if (np != NULL) {
        np->rope_adc_lsb = count;
    }
}

const fw_port_t *fw_native_port_ram(fw_native_port_t *np, uint8_t *mem, uint32_t slot_size, uint32_t tick_us)
{
    if (np == NULL) {
        return NULL;
    }
    memset(np, 0, sizeof *np);
    np->port.ctx = np;
    np->port.slot_size = slot_size;
    if (mem != NULL) {
        np->port.flash_erase = ram_erase;
        np->port.flash_program = ram_program;
        np->port.flash_read = ram_read;
    }
    np->port.dac_write = ram_dac;
    np->port.axis_write = ram_axis;
    np->port.rope_adc = ram_rope_adc;
    np->rope_adc_lsb = WIRE_ROPE_ADC_MAX_LSB + 1u; /* no conversion yet: an ADC set reads a rope fault */
    np->port.board = WIRE_BOARD_NATIVE;
    np->port.tick_us = tick_us ? tick_us : WIRE_TICK_DEFAULT_PERIOD_US;
    np->port.flash_stalls_tick = 0u; /* RAM flash: erase and program never stop the tick */
    np->flash.mem = mem;
    np->flash.slot_size = slot_size;
    np->flash.budget = -1;
    return &np->port;
}

void fw_native_port_pair(fw_native_port_t *np, uint8_t *pair_mem)
{
    if (np == NULL) {
        return;
    }
    np->flash.pair_mem = pair_mem;
    np->port.pair_slots = pair_mem != NULL && np->port.flash_read != NULL ? 2u : 0u;
}

void fw_native_flash_cut_after(fw_native_port_t *np, int32_t bytes)
{
    if (np == NULL) {
        return;
    }
    np->flash.budget = bytes < 0 ? -1 : bytes;
    np->flash.dead = 0u;
}

uint32_t fw_native_run(fw_device_t *dev, const int16_t *inputs, int16_t *outputs, uint8_t *states, int16_t *accepted,
                       uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        if (inputs != NULL && inputs[i] != FW_NATIVE_NO_SAMPLE) {
            fw_device_joystick(dev, inputs[i]);
        }
        int16_t y = fw_device_tick(dev);
        if (outputs != NULL) {
            outputs[i] = y;
        }
        if (states != NULL) {
            states[i] = fw_device_state(dev);
        }
        if (accepted != NULL) {
            accepted[i] = fw_device_input(dev);
        }
    }
    return n;
}

uint32_t fw_native_run_axes(fw_device_t *dev, const int16_t *inputs, int16_t *outputs, uint8_t *states, uint32_t n)
{
    for (uint32_t i = 0; inputs != NULL && i < n; i++) { /* check first: all or nothing */
        for (uint32_t k = 1; k < CRANE_AXES; k++) {
            if (inputs[i * CRANE_AXES] != FW_NATIVE_NO_SAMPLE && inputs[i * CRANE_AXES + k] == INT16_MIN) {
                return 0u;
            }
        }
    }
    for (uint32_t i = 0; i < n; i++) {
        if (inputs != NULL && inputs[i * CRANE_AXES] != FW_NATIVE_NO_SAMPLE) {
            (void)fw_device_joystick_axes(dev, inputs + (size_t)i * CRANE_AXES, CRANE_AXES);
        }
        (void)fw_device_tick(dev);
        for (uint32_t k = 0; k < CRANE_AXES; k++) {
            if (outputs != NULL) {
                outputs[(size_t)i * CRANE_AXES + k] = fw_device_axis_output(dev, k);
            }
            if (states != NULL) {
                states[(size_t)i * CRANE_AXES + k] = fw_device_axis_state(dev, k);
            }
        }
    }
    return n;
}
