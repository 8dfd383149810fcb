/*
 * dense_fir.c - the direct (dense) FIR the sparse tap table replaces, for the
 * HIL timing comparison only (hil/timing.py compiles it with arm-none-eabi-gcc
 * -O2 -mcpu=cortex-m3 -mthumb at run time and runs it under Unicorn).
 *
 * y[n] = sum_{k=0}^{len-1} h[k] * x[n-k] over the same delay line as the
 * firmware: a ring of DFIR_RING_TICKS int16 samples. The coefficients are the
 * shaper's taps spread on the 5 ms grid (h[d_i] = g_i, every other h[k] = 0),
 * so len = last delay + 1: the cost of not exploiting the zeros.
 *
 * Q formats: x in Q15 of full speed (int16), h unsigned Q15 (32768 = 1.0),
 * accumulator int32: the h[k] are >= 0 and sum to 32768, so
 * |acc| <= 32768 * 32767 < 2^31 and the sum cannot overflow. Rounding: add
 * 2^14, arithmetic shift right by 15 (round to nearest, ties toward +inf).
 * No saturation is needed: the result is a convex combination of inputs.
 * The table is ordinary data written by the host, never a compile-time
 * constant, so the compiler cannot specialise the loop.
 */
#include <stdint.h>

#ifndef DFIR_RING_TICKS
#error "DFIR_RING_TICKS: pass the firmware build's ring length (hil/timing.py passes INFO's ring_ticks)"
#endif

int16_t dfir_ring[DFIR_RING_TICKS];
uint16_t dfir_h_q15[DFIR_RING_TICKS];
volatile uint32_t dfir_len = 1;
uint32_t dfir_pos;

int16_t dense_fir_tick(int16_t x_q15);

int16_t dense_fir_tick(int16_t x_q15)
{
    uint32_t pos = (dfir_pos + 1u) & (DFIR_RING_TICKS - 1u);
    uint32_t len = dfir_len;
    int32_t acc = 0;
    dfir_pos = pos;
    dfir_ring[pos] = x_q15;
    if (len > DFIR_RING_TICKS) {
        len = DFIR_RING_TICKS;
    }
    for (uint32_t k = 0; k < len; k++) {
        acc += (int32_t)dfir_h_q15[k] * (int32_t)dfir_ring[(pos - k) & (DFIR_RING_TICKS - 1u)];
    }
    return (int16_t)((acc + (1 << 14)) >> 15);
}
