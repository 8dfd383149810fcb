/*
 * lpc1768_probe.c - a tiny LPC1768 image for the tests of the boot-level emulator
 * (tests/qemu/test_lpc1768_emulator.py, hil/lpc1768_sim.py). Not part of the firmware.
 *
 * It boots like the real image (vector table at 0, checksum patched after the link, SP from
 * word 0, PC from word 1), stays on the 4 MHz IRC, and runs one scenario chosen by probe_mode (a
 * flash word the test writes before the run). Interrupt handlers log (number, SP, LR) and, for the
 * frame scenario, the eight words at SP, into probe_log; main records what it saw in probe_out.
 *   1 frame     registers and flags set to known values, SP 4 bytes off an 8-byte boundary, TIMER0
 *               pended through ISPR: the handler logs its frame; main logs the registers after
 *   2 tail      TIMER0 and TIMER1 pended at once at one priority: TIMER1 tail-chains
 *   3 preempt   TIMER1 at a better priority pended inside TIMER0's handler: it preempts (nested)
 *   4 wait      TIMER0 at a worse priority pended inside TIMER1's handler: it waits for the exit
 *   5 masked    TIMER0 pended with PRIMASK set: not taken until cpsie
 *   6 sleep     DWT on, TIMER0 to match in 1 ms, wfi: CYCCNT and TC read before and after
 */
#include <stdint.h>

#define REG32(a) (*(volatile uint32_t *)(uintptr_t)(a))
#define NVIC_ISER0 REG32(0xE000E100u)
#define NVIC_ISPR0 REG32(0xE000E200u)
#define NVIC_IPR(n) (*(volatile uint8_t *)(uintptr_t)(0xE000E400u + (n)))
#define DEMCR REG32(0xE000EDFCu)
#define DWT_CTRL REG32(0xE0001000u)
#define DWT_CYCCNT REG32(0xE0001004u)
#define T0_IR REG32(0x40004000u)
#define T0_TCR REG32(0x40004004u)
#define T0_TC REG32(0x40004008u)
#define T0_PR REG32(0x4000400Cu)
#define T0_MCR REG32(0x40004014u)
#define T0_MR0 REG32(0x40004018u)

extern uint32_t __stack_top, __bss_start, __bss_end;

__attribute__((section(".probe_mode"), used)) const volatile uint32_t probe_mode = 0u;
volatile uint32_t probe_log[64];
volatile uint32_t probe_n;
volatile uint32_t probe_out[16];
volatile uint32_t probe_done;
volatile uint32_t t0_runs, t1_runs;

void Reset_Handler(void);
void Default_Handler(void);
void TIMER0_IRQHandler(void);
void TIMER1_IRQHandler(void);
int main(void);

__attribute__((section(".isr_vector"), used)) void (*const probe_vectors[16 + 35])(void) = {
    (void (*)(void))(uintptr_t)&__stack_top, Reset_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, 0, 0, 0, 0, Default_Handler, Default_Handler, 0,
    Default_Handler, Default_Handler,
    Default_Handler, TIMER0_IRQHandler, TIMER1_IRQHandler,
};

void Reset_Handler(void)
{
    for (uint32_t *p = &__bss_start; p < &__bss_end;) {
        *p++ = 0u;
    }
    (void)main();
    for (;;) {
        __asm volatile("wfi");
    }
}

void Default_Handler(void)
{
    for (;;) {
    }
}

static void log_entry(uint32_t irq, uint32_t sp, uint32_t lr)
{
    uint32_t n = probe_n;
    if (n + 11u <= 64u) {
        probe_log[n] = irq;
        probe_log[n + 1u] = sp;
        probe_log[n + 2u] = lr;
        probe_n = n + 3u;
    }
}

/* The handlers' bodies, called with the SP and LR the handler was entered with. */
void t0_body(uint32_t sp, uint32_t lr);
void t0_body(uint32_t sp, uint32_t lr)
{
    log_entry(0u, sp, lr);
    t0_runs++;
    T0_IR = 0x3Fu;
    if (probe_mode == 1u) {
        const volatile uint32_t *frame = (const volatile uint32_t *)(uintptr_t)sp;
        for (uint32_t i = 0; i < 8u; i++) {
            probe_out[8u + i] = frame[i];
        }
    } else if (probe_mode == 3u) {
        NVIC_ISPR0 = 1u << 2; /* TIMER1, a better priority: preempts here */
        __asm volatile("nop\n\tb 1f\n1:" ::: "memory");
        probe_out[0] = t1_runs; /* 1: it ran before this handler went on */
    } else if (probe_mode == 6u) {
        probe_out[4] = DWT_CYCCNT;
        probe_out[5] = T0_TC;
    }
}

void t1_body(uint32_t sp, uint32_t lr);
void t1_body(uint32_t sp, uint32_t lr)
{
    log_entry(1u, sp, lr);
    t1_runs++;
    if (probe_mode == 4u) {
        NVIC_ISPR0 = 1u << 1; /* TIMER0, a worse priority: waits */
        for (volatile uint32_t i = 0; i < 20u; i++) {
        }
        probe_out[0] = t0_runs; /* 0: it did not run inside this handler */
    }
}

__attribute__((naked)) void TIMER0_IRQHandler(void)
{
    __asm volatile("mov r0, sp\n\tmov r1, lr\n\tpush {r4, lr}\n\tbl t0_body\n\tpop {r4, pc}\n");
}

__attribute__((naked)) void TIMER1_IRQHandler(void)
{
    __asm volatile("mov r0, sp\n\tmov r1, lr\n\tpush {r4, lr}\n\tbl t1_body\n\tpop {r4, pc}\n");
}

/* Scenario 1: known registers and flags, SP = 8k + 4, TIMER0 pended; the values after the return
 * are stored in probe_out[0..7]. probe_ret is where the interrupt is taken (the next block). */
__attribute__((naked)) void probe_frame(void);
__attribute__((naked)) void probe_frame(void)
{
    __asm volatile(
        "push {r4-r7, lr}\n\t"
        "mov r7, sp\n\t"                  /* 8k + 4: 8-aligned at the call, 20 bytes pushed */
        "ldr r4, =0xE000E200\n\t"        /* ISPR0 */
        "movs r5, #2\n\t"                 /* TIMER0 */
        "ldr r0, =0x11111111\n\t"
        "ldr r1, =0x22222222\n\t"
        "ldr r2, =0x33333333\n\t"
        "ldr r3, =0x44444444\n\t"
        "ldr r6, =0x55555555\n\t"
        "mov r12, r6\n\t"
        "ldr r6, =0x66666667\n\t"
        "mov lr, r6\n\t"
        "mov r6, #0xA0000000\n\t"        /* N and C */
        "msr APSR_nzcvq, r6\n\t"
        "str r5, [r4]\n\t"
        "b probe_ret\n\t"
        ".global probe_ret\n"
        "probe_ret:\n\t"
        "mrs r6, APSR\n\t"
        "ldr r4, =probe_out\n\t"
        "str r0, [r4, #0]\n\t"
        "str r1, [r4, #4]\n\t"
        "str r2, [r4, #8]\n\t"
        "str r3, [r4, #12]\n\t"
        "mov r5, r12\n\t"
        "str r5, [r4, #16]\n\t"
        "mov r5, lr\n\t"
        "str r5, [r4, #20]\n\t"
        "str r6, [r4, #24]\n\t"
        "mov r5, sp\n\t"
        "str r5, [r4, #28]\n\t"
        "mov sp, r7\n\t"
        "pop {r4-r7, pc}\n\t"
        ".ltorg\n");
}

int main(void)
{
    const uint32_t mode = probe_mode;
    NVIC_IPR(1) = 2u << 3;
    NVIC_IPR(2) = 2u << 3;
    if (mode == 3u || mode == 4u) {
        NVIC_IPR(2) = 1u << 3; /* TIMER1 better than TIMER0 */
    }
    NVIC_ISER0 = (1u << 1) | (1u << 2);
    if (mode == 1u) {
        probe_frame();
    } else if (mode == 2u) {
        NVIC_ISPR0 = (1u << 1) | (1u << 2);
        __asm volatile("nop\n\tb 1f\n1:" ::: "memory");
    } else if (mode == 3u) {
        NVIC_ISPR0 = 1u << 1;
        __asm volatile("nop\n\tb 1f\n1:" ::: "memory");
    } else if (mode == 4u) {
        NVIC_ISPR0 = 1u << 2;
        __asm volatile("nop\n\tb 1f\n1:" ::: "memory");
    } else if (mode == 5u) {
        __asm volatile("cpsid i" ::: "memory");
        NVIC_ISPR0 = 1u << 1;
        for (volatile uint32_t i = 0; i < 50u; i++) {
        }
        probe_out[0] = t0_runs; /* 0: masked */
        __asm volatile("cpsie i\n\tnop\n\tb 1f\n1:" ::: "memory");
        probe_out[1] = t0_runs; /* 1: taken after cpsie */
    } else if (mode == 6u) {
        DEMCR |= 1u << 24;
        DWT_CYCCNT = 0u;
        DWT_CTRL |= 1u;
        T0_TCR = 2u;
        T0_PR = 0u;
        T0_MR0 = 999u; /* PCLK = 4 MHz / 4 = 1 MHz: 1 ms */
        T0_MCR = 1u | 4u; /* interrupt and stop on MR0 */
        probe_out[0] = DWT_CYCCNT;
        probe_out[1] = T0_TC;
        T0_TCR = 1u;
        while (t0_runs == 0u) {
            __asm volatile("wfi");
        }
        probe_out[2] = DWT_CYCCNT;
        probe_out[3] = T0_TC;
    }
    probe_done = 1u;
    return 0;
}
