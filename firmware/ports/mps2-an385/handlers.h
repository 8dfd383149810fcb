/*
 * handlers.h - the mps2-an385 reset and exception handlers, declared once for the vector table
 * (startup.c) and for the images that define them. startup.c defines Reset_Handler and
 * Default_Handler and makes every other handler a weak alias of Default_Handler; the firmware
 * (main.c: SysTick, UART0RX, UART0TX, UART1RX) and the self-test (selftest.c: SysTick,
 * HardFault) define the ones they use. Dependencies run one way: main.c and selftest.c use
 * board.h (drivers) and this header; startup.c uses this header only; board.c neither.
 */
#ifndef MPS2_HANDLERS_H
#define MPS2_HANDLERS_H

/* startup.c */
void Reset_Handler(void);
void Default_Handler(void);
/* Copy .data and zero .bss (the reset handler's memory set-up). */
void mps2_init_memory(void);

/* main.c or selftest.c */
int main(void);
void NMI_Handler(void);
void HardFault_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);
void SVC_Handler(void);
void PendSV_Handler(void);
void SysTick_Handler(void);   /* every 5 ms (mps2_systick_start): the tick */
void UART0RX_Handler(void);   /* protocol UART */
void UART0TX_Handler(void);
void UART1RX_Handler(void);   /* radio UART (XBee API frames) */
void UART1TX_Handler(void);

#endif /* MPS2_HANDLERS_H */
