/*
 * fw_native.h - the native (host PC) port: a RAM flash for tests and Python,
 * and a batch tick runner for simulation speed. Exported by libcrane_fw.so
 * next to everything of crane_fw.h.
 */
#ifndef FW_NATIVE_H
#define FW_NATIVE_H

#include "crane_fw.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Sentinel in fw_native_run's input array: no joystick sample this tick. */
#define FW_NATIVE_NO_SAMPLE INT16_MIN

/* A simulated NOR flash of two slots in caller memory (2 * slot_size bytes).
 * Erase sets a slot to 0xFF; programming can only clear bits (new = old & data).
 * A power cut can be armed: after `budget` more programmed bytes nothing more
 * is written and every later erase/program fails, as on a dead board. */
/* Bytes of each of the two pairing-record slots (2 and 3) of fw_native_port_pair. */
#define FW_NATIVE_PAIR_SLOT_BYTES 64u

typedef struct fw_native_flash {
    uint8_t *mem;
    uint8_t *pair_mem;      /* the pairing-record slots 2 and 3 (2 * FW_NATIVE_PAIR_SLOT_BYTES), or NULL */
    uint32_t slot_size;
    int32_t budget;         /* bytes still programmable before the cut; < 0: no cut armed */
    uint32_t erases;
    uint32_t programs;      /* program calls */
    uint32_t bytes_programmed;
    uint8_t dead;           /* the cut happened */
} fw_native_flash_t;

typedef struct fw_native_port {
    fw_port_t port;
    fw_native_flash_t flash;
    int16_t dac;            /* last dac_write value */
    uint32_t dac_writes;
    int16_t axis_out[CRANE_AXES]; /* last axis_write value of axes 1.. (axis_out[0] stays 0) */
    uint32_t axis_writes;
    uint32_t rope_adc_lsb;  /* what the rope ADC reads (fw_native_set_rope_adc) */
} fw_native_port_t;

/* Bytes of a fw_native_port_t (for ctypes). */
size_t fw_native_port_size(void);

/* Build a port over caller memory `mem` (2 * slot_size bytes, kept as is:
 * pass 0xFF bytes for an erased flash). tick_us 0 means the default tick.
 * mem NULL: a port without flash (tables in RAM only). Returns np->port. */
const fw_port_t *fw_native_port_ram(fw_native_port_t *np, uint8_t *mem, uint32_t slot_size, uint32_t tick_us);

/* Give the port its two pairing-record slots (2 and 3) in caller memory pair_mem
 * (2 * FW_NATIVE_PAIR_SLOT_BYTES bytes, 0xFF = erased; the same power cut applies), or none
 * (NULL: the pairing lives in RAM only). Call after fw_native_port_ram, before fw_device_init. */
void fw_native_port_pair(fw_native_port_t *np, uint8_t *pair_mem);

/* Set what the port's rope ADC (fw_port_t.rope_adc) returns from now on: a 12-bit count (a
 * value above WIRE_ROPE_ADC_MAX_LSB: no conversion, the initial state). */
void fw_native_set_rope_adc(fw_native_port_t *np, uint32_t count);

/* Arm a power cut after `bytes` more programmed bytes (< 0 disarms, revives). */
void fw_native_flash_cut_after(fw_native_port_t *np, int32_t bytes);

/* Run n ticks. inputs (may be NULL): per tick a joystick sample posted before
 * the tick (FW_NATIVE_NO_SAMPLE: none). outputs, states, accepted (each may be
 * NULL): the shaped command, the state and the accepted input of each tick.
 * Returns n. */
uint32_t fw_native_run(fw_device_t *dev, const int16_t *inputs, int16_t *outputs, uint8_t *states, int16_t *accepted,
                       uint32_t n);

/* Run n ticks of every axis. inputs (may be NULL): n rows of CRANE_AXES values, row i posted as
 * one bench sample before tick i (a row whose first value is FW_NATIVE_NO_SAMPLE: none; the other
 * values must not be -32768). outputs, states (each may be NULL): n rows of CRANE_AXES, each
 * axis's shaped command and state. Returns n, or 0 (nothing run) for a bad value. */
uint32_t fw_native_run_axes(fw_device_t *dev, const int16_t *inputs, int16_t *outputs, uint8_t *states, uint32_t n);

#ifdef __cplusplus
}
#endif

#endif /* FW_NATIVE_H */
