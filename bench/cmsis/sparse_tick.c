/*
 * sparse_tick.c - CMSIS-DSP's arm_fir_sparse_q15 called once per tick with blockSize 1, for
 * bench/tick.py (compiled with the board build's flags, -O2 -mcpu=cortex-m3 -mthumb, and run
 * under the same Unicorn counter as the firmware's tick).
 *
 * The host writes the taps (cs_coeffs: Q15 gains; cs_delays: delays in ticks, increasing),
 * cs_num_taps and cs_max_delay, calls cs_init, then cs_tick(x) once per tick: it returns
 * y(n) = sat16(sum_k g_k x(n - d_k) >> 15), CMSIS's 32-bit accumulator truncated (the core
 * rounds to nearest instead: the two differ by at most one LSB). The counted call is cs_tick,
 * i.e. the kernel plus this wrapper's few instructions (the bench reports them with it).
 */
#include <stddef.h>

#include "arm_math.h"

#define CS_MAX_TAPS 64
#define CS_MAX_DELAY 4096

arm_fir_sparse_instance_q15 cs_S;
q15_t cs_coeffs[CS_MAX_TAPS];
int32_t cs_delays[CS_MAX_TAPS];
q15_t cs_state[CS_MAX_DELAY + 1];
q15_t cs_scratch_in[1];
q31_t cs_scratch_out[1];
volatile uint32_t cs_num_taps = 2;
volatile uint32_t cs_max_delay = 1;

void *memset(void *s, int c, size_t n);
void *memset(void *s, int c, size_t n) /* arm_fir_sparse_init_q15 clears the state (not counted) */
{
    volatile unsigned char *p = s; /* volatile: GCC would make this loop a call of memset itself */
    while (n-- > 0u) {
        *p++ = (unsigned char)c;
    }
    return s;
}

void cs_init(void);
void cs_init(void)
{
    arm_fir_sparse_init_q15(&cs_S, (uint16_t)cs_num_taps, cs_coeffs, cs_state, cs_delays,
                            (uint16_t)cs_max_delay, 1u);
}

int32_t cs_tick(int32_t x);
int32_t cs_tick(int32_t x)
{
    q15_t in = (q15_t)x;
    q15_t out;
    arm_fir_sparse_q15(&cs_S, &in, &out, cs_scratch_in, cs_scratch_out, 1u);
    return out;
}
