/*
 * cmsis_compiler.h - the few CMSIS-Core compiler definitions that CMSIS-DSP's headers need, for
 * bench/tick.py only (the cmsisdsp sdist carries CMSIS-DSP, not CMSIS-Core, whose
 * cmsis_compiler.h its arm_math_types.h includes on GCC). Written for this bench, not copied:
 * each macro gives what CMSIS-Core's GCC header gives, the intrinsics as the one Cortex-M3
 * instruction CMSIS-Core emits for them (SSAT, CLZ), so ARM's kernel is measured as it would be
 * built in a firmware that uses CMSIS.
 */
#ifndef CRANE_BENCH_CMSIS_COMPILER_H
#define CRANE_BENCH_CMSIS_COMPILER_H

#include <stdint.h>

#define __STATIC_FORCEINLINE static inline __attribute__((always_inline))
#define __STATIC_INLINE static inline
#define __ALIGNED(x) __attribute__((aligned(x)))
#define __WEAK __attribute__((weak))
#define __PACKED __attribute__((packed))

/* Signed saturation to ARG2 bits: the SSAT instruction (ARMv7-M, no DSP extension needed). */
#define __SSAT(ARG1, ARG2)                                                                          \
    __extension__({                                                                                 \
        int32_t __r, __a = (ARG1);                                                                  \
        __asm("ssat %0, %1, %2" : "=r"(__r) : "I"(ARG2), "r"(__a) : "cc");                          \
        __r;                                                                                        \
    })

/* Count leading zeros: CLZ (32 for 0, as the instruction gives). */
#define __CLZ(x) ((uint8_t)((x) == 0u ? 32u : (uint32_t)__builtin_clz(x)))

#endif /* CRANE_BENCH_CMSIS_COMPILER_H */
