/*
 * handlers.h - the LPC1768 reset, fault and interrupt handlers, declared once for the vector
 * table (startup.c) and for the files that define them:
 *   startup.c  Reset_Handler (memory set-up, then main), Default_Handler (every other vector)
 *   main.c     main and the three interrupt handlers of the device
 * Dependencies run one way: main.c uses board.h (drivers) and this header; startup.c uses this
 * header and board.h (to zero the DAC on a fault); board.c depends on neither.
 */
#ifndef LPC1768_HANDLERS_H
#define LPC1768_HANDLERS_H

/* startup.c */
void Reset_Handler(void);
void Default_Handler(void);
void MemManage_Handler(void);  /* the stack guard's fault: SP back to the top, then Default_Handler */
/* Copy .data and zero .bss (the reset handler's memory set-up; also crane_timing_setup's). */
void lpc1768_init_memory(void);

/* main.c; all three at one NVIC priority (lpc1768_peripherals_init), so none preempts another. */
int main(void);
void TIMER0_IRQHandler(void);  /* every 5 ms: the tick */
void UART0_IRQHandler(void);   /* protocol UART (USB serial) */
void UART1_IRQHandler(void);   /* XBee UART */

/* main.c: memory and device set-up exactly as at reset, touching no register (hil/timing.py). */
void crane_timing_setup(void);

#endif /* LPC1768_HANDLERS_H */
