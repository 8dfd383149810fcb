/*
 * lpc1768_regs.h - the few LPC1768 and Cortex-M3 registers this port uses, by address
 * (NXP UM10360 rev. 4, ARMv7-M ARM). Register level on purpose: no vendor headers.
 */
#ifndef LPC1768_REGS_H
#define LPC1768_REGS_H

#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* System control block (UM10360 ch. 3, 4). */
#define SC_BASE        0x400FC000u
#define SC_FLASHCFG    REG32(SC_BASE + 0x000u)
#define SC_PLL0CON     REG32(SC_BASE + 0x080u)
#define SC_PLL0CFG     REG32(SC_BASE + 0x084u)
#define SC_PLL0STAT    REG32(SC_BASE + 0x088u)
#define SC_PLL0FEED    REG32(SC_BASE + 0x08Cu)
#define SC_PCONP       REG32(SC_BASE + 0x0C4u)
#define SC_CCLKCFG     REG32(SC_BASE + 0x104u)
#define SC_CLKSRCSEL   REG32(SC_BASE + 0x10Cu)
#define SC_SCS         REG32(SC_BASE + 0x1A0u)
#define SC_PCLKSEL0    REG32(SC_BASE + 0x1A8u)
#define SC_PCLKSEL1    REG32(SC_BASE + 0x1ACu)

#define PLL0STAT_PLLE  (1u << 24)
#define PLL0STAT_PLLC  (1u << 25)
#define PLL0STAT_PLOCK (1u << 26)
#define SCS_OSCEN      (1u << 5)
#define SCS_OSCSTAT    (1u << 6)
#define PCONP_PCTIM0   (1u << 1)
#define PCONP_PCTIM1   (1u << 2)
#define PCONP_PCUART0  (1u << 3)
#define PCONP_PCUART1  (1u << 4)
#define PCONP_PCADC    (1u << 12)

/* Pin connect block (ch. 8). */
#define PINSEL0        REG32(0x4002C000u)
#define PINSEL1        REG32(0x4002C004u)
#define PINMODE1       REG32(0x4002C044u)

/* TIMER0 (ch. 21). */
#define T0_BASE        0x40004000u
#define T0_IR          REG32(T0_BASE + 0x00u)
#define T0_TCR         REG32(T0_BASE + 0x04u)
#define T0_TC          REG32(T0_BASE + 0x08u)
#define T0_PR          REG32(T0_BASE + 0x0Cu)
#define T0_MCR         REG32(T0_BASE + 0x14u)
#define T0_MR0         REG32(T0_BASE + 0x18u)
#define T0_CTCR        REG32(T0_BASE + 0x70u)

/* TIMER1 (ch. 21, the same layout): free-running at CCLK, the wall clock of the overrun check. */
#define T1_BASE        0x40008000u
#define T1_TCR         REG32(T1_BASE + 0x04u)
#define T1_TC          REG32(T1_BASE + 0x08u)
#define T1_PR          REG32(T1_BASE + 0x0Cu)
#define T1_MCR         REG32(T1_BASE + 0x14u)
#define T1_CTCR        REG32(T1_BASE + 0x70u)

/* UART0 (ch. 14) and UART1 (ch. 15): the same layout for the registers used here. */
#define UART0_BASE     0x4000C000u
#define UART1_BASE     0x40010000u
#define UART_RBR(b)    REG32((b) + 0x00u)
#define UART_THR(b)    REG32((b) + 0x00u)
#define UART_DLL(b)    REG32((b) + 0x00u)
#define UART_DLM(b)    REG32((b) + 0x04u)
#define UART_IER(b)    REG32((b) + 0x04u)
#define UART_IIR(b)    REG32((b) + 0x08u)
#define UART_FCR(b)    REG32((b) + 0x08u)
#define UART_LCR(b)    REG32((b) + 0x0Cu)
#define UART_LSR(b)    REG32((b) + 0x14u)
#define UART_FDR(b)    REG32((b) + 0x28u)

#define UART_LSR_RDR   (1u << 0)
#define UART_LSR_THRE  (1u << 5)
#define UART_IER_RBR   (1u << 0)
#define UART_IER_THRE  (1u << 1)
#define UART_FIFO_SIZE 16u

/* ADC (ch. 29): ADCR SEL 7:0, CLKDIV 15:8, BURST 16, PDN 21, START 26:24 (000 in burst mode);
 * ADINTEN 0 in burst mode; ADDR0: RESULT 15:4, OVERRUN 30, DONE 31 (cleared by the read). */
#define ADC_CR         REG32(0x40034000u)
#define ADC_INTEN      REG32(0x4003400Cu)
#define ADC_DR0        REG32(0x40034010u)
#define ADC_CR_BURST   (1u << 16)
#define ADC_CR_PDN     (1u << 21)
#define ADC_DR_DONE    (1u << 31)

/* PWM1 (ch. 24): single-edge PWM, MR0 the period, MR1/MR2 the duty of PWM1.1/PWM1.2, taken over
 * at the next period start once their LER bits are set. */
#define PWM1_BASE      0x40018000u
#define PWM1_IR        REG32(PWM1_BASE + 0x00u)
#define PWM1_TCR       REG32(PWM1_BASE + 0x04u)
#define PWM1_PR        REG32(PWM1_BASE + 0x0Cu)
#define PWM1_MCR       REG32(PWM1_BASE + 0x14u)
#define PWM1_MR0       REG32(PWM1_BASE + 0x18u)
#define PWM1_MR1       REG32(PWM1_BASE + 0x1Cu)
#define PWM1_MR2       REG32(PWM1_BASE + 0x20u)
#define PWM1_PCR       REG32(PWM1_BASE + 0x4Cu)
#define PWM1_LER       REG32(PWM1_BASE + 0x50u)
#define PWM1_CTCR      REG32(PWM1_BASE + 0x70u)
#define PWM_TCR_CE     (1u << 0)
#define PWM_TCR_RESET  (1u << 1)
#define PWM_TCR_PWMEN  (1u << 3)
#define PWM_MCR_MR0R   (1u << 1)
#define PWM_PCR_ENA1   (1u << 9)
#define PWM_PCR_ENA2   (1u << 10)
#define PCONP_PCPWM1   (1u << 6)
#define PINSEL4        REG32(0x4002C010u)

/* DAC (ch. 30): VALUE in bits 15:6, BIAS bit 16. */
#define DAC_CR         REG32(0x4008C000u)

/* Cortex-M3 core peripherals. */
#define NVIC_ISER0     REG32(0xE000E100u)
#define NVIC_ICER0     REG32(0xE000E180u)
#define NVIC_IPR_BYTE(irq) (*(volatile uint8_t *)(uintptr_t)(0xE000E400u + (irq)))
#define SCB_VTOR       REG32(0xE000ED08u)
#define SCB_SHCSR      REG32(0xE000ED24u)
#define SHCSR_MEMFAULTENA (1u << 16)
/* MPU (ARMv7-M B3.5; the LPC1768 has one, 8 regions). */
#define MPU_CTRL       REG32(0xE000ED94u)
#define MPU_RNR        REG32(0xE000ED98u)
#define MPU_RBAR       REG32(0xE000ED9Cu)
#define MPU_RASR       REG32(0xE000EDA0u)
#define MPU_CTRL_ENABLE     (1u << 0)
#define MPU_CTRL_PRIVDEFENA (1u << 2)
#define MPU_RASR_ENABLE     (1u << 0)
#define MPU_RASR_SIZE_32B   (4u << 1)  /* SIZE = log2(32) - 1 */
#define MPU_RASR_XN         (1u << 28) /* AP (bits 26:24) = 000: no access */

/* Interrupt numbers (UM10360 table 50). */
#define IRQ_TIMER0 1u
#define IRQ_UART0  5u
#define IRQ_UART1  6u

/* IAP ROM entry (ch. 32), Thumb address. */
#define IAP_ENTRY 0x1FFF1FF1u

#endif /* LPC1768_REGS_H */
