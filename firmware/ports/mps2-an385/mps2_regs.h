/*
 * mps2_regs.h - the registers of QEMU's mps2-an385 this port uses (ARM AN385, CMSDK APB
 * peripherals, ARMv7-M system registers), by address.
 */
#ifndef MPS2_REGS_H
#define MPS2_REGS_H

#include <stdint.h>

#include "wire_gen.h"

#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

#define MPS2_SYSCLK_HZ WIRE_BOARD_MPS2_AN385_CLOCK_HZ /* wire.json boards */

/* CMSDK APB UART: UART0 = protocol, UART1 = XBee radio. */
#define UART0_BASE 0x40004000u
#define UART1_BASE 0x40005000u
#define UART_DATA(b)      REG32((b) + 0x00u)
#define UART_STATE(b)     REG32((b) + 0x04u)
#define UART_CTRL(b)      REG32((b) + 0x08u)
#define UART_INTSTATUS(b) REG32((b) + 0x0Cu)
#define UART_INTCLEAR(b)  REG32((b) + 0x0Cu)
#define UART_BAUDDIV(b)   REG32((b) + 0x10u)
#define UART_STATE_TXFULL (1u << 0)
#define UART_STATE_RXFULL (1u << 1)
#define UART_CTRL_TXEN    (1u << 0)
#define UART_CTRL_RXEN    (1u << 1)
#define UART_CTRL_TXIRQ   (1u << 2)
#define UART_CTRL_RXIRQ   (1u << 3)
#define UART_INT_TX       (1u << 0)
#define UART_INT_RX       (1u << 1)

/* CMSDK APB timer 0: a free-running down-counter at SYSCLK (overrun detection, self-test). */
#define TIMER0_BASE 0x40000000u
#define TIMER_CTRL(b)   REG32((b) + 0x00u)
#define TIMER_VALUE(b)  REG32((b) + 0x04u)
#define TIMER_RELOAD(b) REG32((b) + 0x08u)

/* SysTick and NVIC. */
#define SYST_CSR REG32(0xE000E010u)
#define SYST_RVR REG32(0xE000E014u)
#define SYST_CVR REG32(0xE000E018u)
#define NVIC_ISER0 REG32(0xE000E100u)
#define NVIC_IPR_BYTE(irq) (*(volatile uint8_t *)(uintptr_t)(0xE000E400u + (irq)))
#define SCB_SHPR3 REG32(0xE000ED20u) /* bits 31:24 SysTick priority */

/* Interrupt numbers of the AN385 (UART RX/TX pairs). */
#define IRQ_UART0_RX 0u
#define IRQ_UART0_TX 1u
#define IRQ_UART1_RX 2u
#define IRQ_UART1_TX 3u

#endif /* MPS2_REGS_H */
