/*
 * board.c - LPC1768 clock, peripherals, DAC, the running timer and the IAP flash driver. Hardware
 * only: no device, no policy; main.c puts these drivers into the fw_port_t of the core.
 *
 * Flash programming through the IAP ROM (UM10360 ch. 32):
 * - While the ROM erases or programs, the flash cannot be read, and the vector table and every
 *   handler live in flash, so interrupts are masked (PRIMASK) for each IAP call. A 4 KB sector
 *   erase takes about 100 ms and a 256-byte page about 1 ms: ticks are not serviced meanwhile
 *   (TIMER0 keeps counting; one tick interrupt stays pending, the others are lost; the core's
 *   overrun check sees the late tick through TIMER1's running count and counts it). The DAC keeps
 *   its last value. That is the board fact main.c reports as fw_port_t.flash_stalls_tick; the
 *   core then runs a COMMIT's flash work only while the net is at rest.
 * - "Copy RAM to flash" writes whole 256-byte pages from word-aligned RAM; the driver merges the
 *   new bytes into a RAM copy of the page and writes the page. Bytes outside the request are
 *   rewritten with their current contents (unchanged cells). Flash bits only go 1 -> 0, and a
 *   16-byte flash line should be programmed once between erases, so a request that would change
 *   a line that is no longer erased (not all 0xFF) is refused (-1) instead of corrupting it.
 * - The IAP ROM uses the top 32 bytes of the 32 KB local SRAM and up to 128 bytes of the caller's
 *   stack; lpc1768.ld keeps everything of ours in the first 8 KB.
 */
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "lpc1768_regs.h"

#define IAP_CMD_PREPARE 50u
#define IAP_CMD_COPY 51u
#define IAP_CMD_ERASE 52u
#define IAP_CMD_SUCCESS 0u
#define FLASH_LINE 16u

volatile uint32_t lpc1768_iap_last_status;

/* Set when the clock did not come up (lpc1768_clock_init returned -1): the IAP's timing argument
 * assumes 96 MHz, so the flash drivers refuse every erase and program from then on. */
static uint8_t g_clock_fault;

typedef void (*iap_entry_t)(uint32_t *command, uint32_t *result);

static uint32_t irq_save(void)
{
    uint32_t primask;
    __asm volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask)::"memory");
    return primask;
}

static void irq_restore(uint32_t primask)
{
    __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}

/* One IAP ROM call with interrupts masked; returns the ROM's status code (0 = CMD_SUCCESS). */
static uint32_t iap_call(uint32_t cmd, uint32_t p1, uint32_t p2, uint32_t p3, uint32_t p4)
{
    uint32_t command[5] = {cmd, p1, p2, p3, p4};
    uint32_t result[5] = {0u, 0u, 0u, 0u, 0u};
    uint32_t primask = irq_save();
    ((iap_entry_t)IAP_ENTRY)(command, result);
    irq_restore(primask);
    lpc1768_iap_last_status = result[0];
    return result[0];
}

/* Port slots 0, 1: taps tables A, B; 2, 3: pairing records A, B (slot < LPC1768_PORT_SLOTS). */
static const uint8_t *slot_base(unsigned slot)
{
    static const uint8_t *const base[LPC1768_PORT_SLOTS] = {crane_taps_slot_a, crane_taps_slot_b,
                                                            crane_pair_slot_a, crane_pair_slot_b};
    return base[slot];
}

static uint32_t slot_sector(unsigned slot)
{
    static const uint8_t sector[LPC1768_PORT_SLOTS] = {LPC1768_SLOT_A_SECTOR, LPC1768_SLOT_B_SECTOR,
                                                       LPC1768_PAIR_A_SECTOR, LPC1768_PAIR_B_SECTOR};
    return sector[slot];
}

int lpc1768_flash_erase(void *ctx, unsigned slot)
{
    (void)ctx;
    if (slot >= LPC1768_PORT_SLOTS || g_clock_fault) {
        return -1;
    }
    const uint32_t sector = slot_sector(slot);
    if (iap_call(IAP_CMD_PREPARE, sector, sector, 0u, 0u) != IAP_CMD_SUCCESS) {
        return -1;
    }
    if (iap_call(IAP_CMD_ERASE, sector, sector, LPC1768_CCLK_HZ / 1000u, 0u) != IAP_CMD_SUCCESS) {
        return -1;
    }
    const volatile uint32_t *words = (const volatile uint32_t *)(const void *)slot_base(slot);
    for (uint32_t i = 0; i < LPC1768_SLOT_SIZE / 4u; i++) {
        if (words[i] != 0xFFFFFFFFu) {
            return -1;
        }
    }
    return 0;
}

int lpc1768_flash_program(void *ctx, unsigned slot, uint32_t offset, const uint8_t *data,
                                 uint32_t len)
{
    static uint32_t page_words[LPC1768_IAP_PAGE / 4u]; /* IAP source: word-aligned RAM */
    uint8_t *page = (uint8_t *)page_words;
    (void)ctx;
    if (slot >= LPC1768_PORT_SLOTS || g_clock_fault || data == NULL || offset > LPC1768_SLOT_SIZE ||
        len > LPC1768_SLOT_SIZE - offset) {
        return -1;
    }
    const uint8_t *base = slot_base(slot);
    while (len > 0u) {
        const uint32_t page_off = offset & ~(LPC1768_IAP_PAGE - 1u);
        const uint32_t in_page = offset - page_off;
        const uint32_t n = (len < LPC1768_IAP_PAGE - in_page) ? len : LPC1768_IAP_PAGE - in_page;
        const volatile uint8_t *flash = (const volatile uint8_t *)(base + page_off);
        for (uint32_t i = 0; i < LPC1768_IAP_PAGE; i++) {
            page[i] = flash[i];
        }
        uint32_t changed_lines = 0u; /* bit k: 16-byte line k of this page changes */
        for (uint32_t i = 0; i < n; i++) {
            const uint8_t cur = page[in_page + i];
            const uint8_t want = data[i];
            if (cur != want) {
                changed_lines |= 1u << ((in_page + i) / FLASH_LINE);
                page[in_page + i] = want;
            }
        }
        for (uint32_t line = 0; line < LPC1768_IAP_PAGE / FLASH_LINE; line++) {
            if ((changed_lines >> line) & 1u) {
                for (uint32_t i = 0; i < FLASH_LINE; i++) {
                    if (flash[line * FLASH_LINE + i] != 0xFFu) {
                        return -1; /* this line was already programmed: erase first */
                    }
                }
            }
        }
        if (changed_lines != 0u) {
            const uint32_t sector = slot_sector(slot);
            const uint32_t dst = (uint32_t)(uintptr_t)(base + page_off);
            if (iap_call(IAP_CMD_PREPARE, sector, sector, 0u, 0u) != IAP_CMD_SUCCESS) {
                return -1;
            }
            if (iap_call(IAP_CMD_COPY, dst, (uint32_t)(uintptr_t)page_words, LPC1768_IAP_PAGE,
                         LPC1768_CCLK_HZ / 1000u) != IAP_CMD_SUCCESS) {
                return -1;
            }
            for (uint32_t i = 0; i < LPC1768_IAP_PAGE; i++) {
                if (flash[i] != page[i]) {
                    return -1;
                }
            }
        }
        offset += n;
        data += n;
        len -= n;
    }
    return 0;
}

const uint8_t *lpc1768_flash_read(void *ctx, unsigned slot)
{
    (void)ctx;
    return slot >= LPC1768_PORT_SLOTS ? NULL : slot_base(slot);
}

void lpc1768_dac_write(void *ctx, int16_t command_q15)
{
    (void)ctx;
    DAC_CR = lpc1768_dac_code(command_q15) << 6; /* VALUE bits 15:6, BIAS 0 */
}

void lpc1768_dac_zero(void)
{
    DAC_CR = lpc1768_dac_code(0) << 6;
}

void lpc1768_outputs_at_boot(void)
{
    PINSEL1 = (PINSEL1 & ~(3u << 20)) | (2u << 20); /* P0.26 = AOUT (p18), no pull resistor */
    PINMODE1 = (PINMODE1 & ~(3u << 20)) | (2u << 20);
    lpc1768_dac_zero();
    SC_PCONP |= PCONP_PCPWM1;
    lpc1768_pwm_init(); /* P2.0, P2.1 leave their reset state (GPIO in, pull-up: 3.3 V, full speed) */
}

void lpc1768_outputs_zero(void)
{
    lpc1768_dac_zero();
    PWM1_MR1 = PWM1_MR0 / 2u; /* 50 % duty of the period in force (normal or fault mode) */
    PWM1_MR2 = PWM1_MR0 / 2u;
    PWM1_LER = (1u << 1) | (1u << 2);
}

/* The stack's guard: MPU region 0 over the 32 bytes below __stack_limit, no access, never
 * executable; the background map stays the default for privileged code (PRIVDEFENA), so nothing
 * else changes. MemManage is enabled so a push into the guard is a MemManage fault
 * (MemManage_Handler, startup.c), not an escalation. */
extern uint32_t __stack_guard;
void lpc1768_stack_guard_init(void)
{
    MPU_CTRL = 0u;
    MPU_RNR = 0u;
    MPU_RBAR = (uint32_t)(uintptr_t)&__stack_guard; /* 32-byte aligned (lpc1768.ld) */
    MPU_RASR = MPU_RASR_XN | MPU_RASR_SIZE_32B | MPU_RASR_ENABLE;
    MPU_CTRL = MPU_CTRL_PRIVDEFENA | MPU_CTRL_ENABLE;
    SCB_SHCSR |= SHCSR_MEMFAULTENA;
    __asm volatile("dsb\n\tisb" ::: "memory");
}

void lpc1768_axis_write(void *ctx, unsigned axis, int16_t command_q15)
{
    (void)ctx;
    if (axis == 1u) {
        PWM1_MR1 = lpc1768_pwm_counts(command_q15);
        PWM1_LER = 1u << 1; /* take MR1 at the next period */
    } else if (axis == 2u) {
        PWM1_MR2 = lpc1768_pwm_counts(command_q15);
        PWM1_LER = 1u << 2;
    }
}

/* PWM1.1 and PWM1.2 running with period MR0 = period_counts at 50 % duty (zero speed). */
static void pwm_start(uint32_t period_counts)
{
    PWM1_TCR = PWM_TCR_RESET;
    PWM1_CTCR = 0u;
    PWM1_PR = 0u;
    PWM1_MR0 = period_counts;
    PWM1_MR1 = period_counts / 2u;
    PWM1_MR2 = period_counts / 2u;
    PWM1_MCR = PWM_MCR_MR0R;       /* reset on MR0: the period */
    PWM1_LER = (1u << 0) | (1u << 1) | (1u << 2);
    PWM1_PCR = PWM_PCR_ENA1 | PWM_PCR_ENA2; /* single edge, outputs on */
    PINSEL4 = (PINSEL4 & ~((3u << 0) | (3u << 2))) | (1u << 0) | (1u << 2); /* P2.0 PWM1.1, P2.1 PWM1.2 */
    PWM1_TCR = PWM_TCR_CE | PWM_TCR_PWMEN;
}

void lpc1768_pwm_init(void)
{
    /* Powered with the other peripherals (lpc1768_peripherals_init; on after reset anyway), PCLK_PWM1
     * stays CCLK / 4 (PCLKSEL0 bits 13:12 = 00, written only before PLL0 connects). Zero speed is
     * lpc1768_pwm_counts(0) = LPC1768_PWM_PERIOD / 2: 50 % duty. */
    pwm_start(LPC1768_PWM_PERIOD);
}

/* The wall clock of the core's overrun check: TIMER1's TC, free-running at CCLK (480000 counts
 * per tick, wrapping every 44.7 s; the core takes differences mod 2^32). Not the DWT cycle
 * counter: the core clock, and CYCCNT with it, stops while the CPU sleeps in wfi, and the main
 * loop sleeps between interrupts, so CYCCNT would count only the cycles the CPU ran and a tick
 * that starts late while the CPU sleeps would never be an overrun. A peripheral timer runs on in
 * Sleep mode (UM10360 4.8.1: only Deep-sleep and below stop the peripheral clocks). */
uint32_t lpc1768_timer_now(void *ctx)
{
    (void)ctx;
    return T1_TC;
}

static void pll0_feed(void)
{
    SC_PLL0FEED = 0xAAu;
    SC_PLL0FEED = 0x55u;
}

/* Poll reg until every bit of mask is set: at most WAIT_POLLS reads, about 8 cycles each, so
 * about 0.5 s on the 4 MHz IRC (the crystal starts in a few ms, the PLL locks in well under 1 ms):
 * a dead crystal reaches the fail-safe in 0.5 s. (It was 2,000,000 polls, "> 0.5 s": 4 s.) */
#define WAIT_POLLS 250000u
static int wait_bits(volatile uint32_t *reg, uint32_t mask)
{
    for (uint32_t i = 0; i < WAIT_POLLS; i++) {
        if ((*reg & mask) == mask) {
            return 0;
        }
    }
    return -1;
}

static void pll0_off(void)
{
    if (SC_PLL0STAT & PLL0STAT_PLLC) {
        SC_PLL0CON = 1u; /* disconnect, keep enabled */
        pll0_feed();
    }
    SC_PLL0CON = 0u; /* disable */
    pll0_feed();
}

int lpc1768_clock_init(void)
{
    SC_FLASHCFG = (4u << 12) | 0x03Au; /* FLASHTIM = 5 CPU clocks, valid up to 100 MHz */
    /* A warm start (a debugger's reset, a jump to the reset vector) may find PLL0 connected:
     * disconnect and disable it first. */
    pll0_off();
    /* Errata PCLKSELx.1: the peripheral clock dividers are written only while PLL0 is not
     * connected: after the disconnect above, before the connect below. */
    SC_PCLKSEL0 = (1u << 2) | (1u << 4); /* TIMER0, TIMER1 = CCLK; UART0, UART1, DAC, the rest CCLK/4 */
    SC_PCLKSEL1 = 0u;

    SC_SCS = SCS_OSCEN; /* main oscillator on, range 1-20 MHz */
    if (wait_bits(&SC_SCS, SCS_OSCSTAT) != 0) {
        g_clock_fault = 1u;
        return -1;
    }
    SC_CLKSRCSEL = 1u; /* PLL0 input = main oscillator (12 MHz) */
    /* Fcco = 2 * M * Fin / N = 2 * 12 * 12 MHz / 1 = 288 MHz (range 275-550 MHz). */
    SC_PLL0CFG = (12u - 1u) | ((1u - 1u) << 16);
    pll0_feed();
    SC_PLL0CON = 1u; /* enable */
    pll0_feed();
    SC_CCLKCFG = 3u - 1u; /* CCLK = 288 MHz / 3 = 96 MHz */
    if (wait_bits(&SC_PLL0STAT, PLL0STAT_PLOCK) != 0) {
        g_clock_fault = 1u;
        return -1;
    }
    SC_PLL0CON = 3u; /* enable and connect */
    pll0_feed();
    if (wait_bits(&SC_PLL0STAT, PLL0STAT_PLLE | PLL0STAT_PLLC) != 0) {
        g_clock_fault = 1u;
        return -1;
    }
    return 0;
}

/* The UARTs run from PCLK = CCLK / 4 = 24 MHz at PCLK / (16 x DL x (1 + DIVADDVAL / MULVAL)).
 * UART0 (the protocol, through the mbed's USB interface chip): 115200 nominal, DL 13 and no
 * fractional divider -> 115385 baud (+0.16 %). UART1 (the XBee): the module's real rate, not its
 * nominal one: an XBee S1 at BD 7 clocks its UART from 16 MHz and runs at 16e6 / (16 x 9) =
 * 111,111.1 baud (wire.json radio.module_uart_*); 115385 was 3.85 % fast, the documented cause of
 * dropped API frames. DL 9, DIVADDVAL 1, MULVAL 2: 24e6 / (16 x 9 x 1.5) = 111,111.1 exactly
 * (checked below in integers). 8N1 both, FIFOs on, RX interrupt at every byte. */
#define UART_PCLK_HZ (LPC1768_CCLK_HZ / 4u)
#define UART0_DL ((UART_PCLK_HZ + 8u * LPC1768_UART_BAUD) / (16u * LPC1768_UART_BAUD))
#define UART1_DL 9u
#define UART1_DIVADDVAL 1u
#define UART1_MULVAL 2u
_Static_assert((uint64_t)UART_PCLK_HZ * UART1_MULVAL * WIRE_RADIO_MODULE_UART_DIVISOR ==
                   (uint64_t)WIRE_RADIO_MODULE_UART_CLOCK_HZ * UART1_DL * (UART1_MULVAL + UART1_DIVADDVAL),
               "UART1 must run at exactly the radio module's rate");
_Static_assert(UART1_MULVAL >= 1u && UART1_MULVAL <= 15u && UART1_DIVADDVAL < UART1_MULVAL,
               "UM10360 14.4.12: 1 <= MULVAL <= 15, DIVADDVAL < MULVAL");
_Static_assert(UART1_DIVADDVAL == 0u || UART1_DL >= 3u, "UM10360: DL >= 3 with a fractional divider");

static void uart_init(uint32_t base, uint32_t dl, uint32_t divaddval, uint32_t mulval)
{
    UART_LCR(base) = 0x83u; /* 8 data bits, 1 stop, no parity, DLAB = 1 */
    UART_DLL(base) = dl & 0xFFu;
    UART_DLM(base) = (dl >> 8) & 0xFFu;
    UART_FDR(base) = (mulval << 4) | divaddval;
    UART_LCR(base) = 0x03u; /* DLAB = 0 */
    UART_FCR(base) = 0x07u; /* FIFO on, both reset, RX trigger 1 byte */
    (void)UART_IIR(base);
    UART_IER(base) = UART_IER_RBR;
}

/* The rope-length ADC (fw_port_t.rope_adc): the 4-20 mA loop's shunt on p15 (P0.23, AD0.0),
 * converted continuously (burst mode, AD0.0 only, ADC clock 24 MHz / 2 = 12 MHz <= 13 MHz: one
 * conversion per 65 clocks, 5.4 us). The tick reads the last result register: DONE is set by
 * every conversion since the last read, so in a running ADC it is always set 5 ms later; a read
 * without DONE means the ADC stopped and returns "no conversion" (above 4095: a rope fault)
 * rather than an old value. */
uint32_t lpc1768_rope_adc(void *ctx)
{
    (void)ctx;
    const uint32_t r = ADC_DR0;
    return (r & ADC_DR_DONE) != 0u ? (r >> 4) & WIRE_ROPE_ADC_MAX_LSB : WIRE_ROPE_ADC_MAX_LSB + 1u; /* RESULT 15:4 */
}

static void rope_adc_init(void)
{
    /* Power first, then PDN (UM10360 ch. 29). PCLK_ADC is CCLK / 4 = 24 MHz: PCLKSEL0 bits 25:24
     * stay 00 from lpc1768_clock_init (PCLKSEL is written only before PLL0 connects, erratum). */
    SC_PCONP |= PCONP_PCADC;
    PINSEL1 = (PINSEL1 & ~(3u << 14)) | (1u << 14); /* P0.23 = AD0.0 */
    PINMODE1 = (PINMODE1 & ~(3u << 14)) | (2u << 14); /* no pull resistor on the shunt */
    ADC_INTEN = 0u;
    ADC_CR = (1u << 0) | (1u << 8) | ADC_CR_BURST | ADC_CR_PDN; /* SEL AD0.0, CLKDIV 1 */
}

void lpc1768_peripherals_init(void)
{
    SC_PCONP |= PCONP_PCTIM0 | PCONP_PCTIM1 | PCONP_PCUART0 | PCONP_PCUART1 | PCONP_PCPWM1;
    rope_adc_init();

    /* P0.2 TXD0, P0.3 RXD0 (USB serial via the mbed interface chip); P0.15 TXD1 (p13),
     * P0.16 RXD1 (p14) for the XBee; P0.26 AOUT (p18) without pull resistor. */
    PINSEL0 = (PINSEL0 & ~((3u << 4) | (3u << 6) | (3u << 30))) | (1u << 4) | (1u << 6) | (1u << 30);
    PINSEL1 = (PINSEL1 & ~((3u << 0) | (3u << 20))) | (1u << 0) | (2u << 20);
    PINMODE1 = (PINMODE1 & ~(3u << 20)) | (2u << 20);

    lpc1768_dac_zero();
    lpc1768_pwm_init();
    uart_init(UART0_BASE, UART0_DL, 0u, 1u);
    uart_init(UART1_BASE, UART1_DL, UART1_DIVADDVAL, UART1_MULVAL);

    T1_TCR = 2u; /* reset */
    T1_CTCR = 0u; /* timer mode: TC counts PCLK_TIMER1 = CCLK */
    T1_PR = 0u;
    T1_MCR = 0u; /* no match: free-running over 2^32 */
    T1_TCR = 1u; /* run */

    T0_TCR = 2u; /* reset */
    T0_CTCR = 0u; /* timer mode */
    T0_PR = 0u;
    T0_MR0 = LPC1768_CYCLES_PER_TICK - 1u; /* TC counts 0..479999 at 96 MHz = 5 ms */
    T0_MCR = 3u; /* interrupt and reset on MR0 */
    T0_IR = 0x3Fu;

    /* One priority for the three handlers: they never preempt one another, so the core's
     * ISR-side functions (tick, serial byte, radio byte) never interleave. */
    NVIC_IPR_BYTE(IRQ_TIMER0) = 2u << 3;
    NVIC_IPR_BYTE(IRQ_UART0) = 2u << 3;
    NVIC_IPR_BYTE(IRQ_UART1) = 2u << 3;
    NVIC_ISER0 = (1u << IRQ_TIMER0) | (1u << IRQ_UART0) | (1u << IRQ_UART1);

    T0_TCR = 1u; /* run */
    __asm volatile("cpsie i" ::: "memory");
}

/* Fail safe when the clock did not come up (lpc1768_clock_init returned -1): the chip runs on its
 * 4 MHz IRC, the outputs hold zero speed, nothing ticks and the radio is off, and the protocol
 * answers on UART0 at the board's fault_baud (wire.json boards, 57600) so a host can read STATUS
 * board_fault.
 * - PLL0 off and disconnected, CCLK = IRC / 1 = 4 MHz (CLKSRCSEL = IRC, CCLKCFG = 0); PCLKSEL
 *   written with PLL0 disconnected (erratum): UART0 and PWM1 at CCLK, the rest CCLK / 4.
 * - DAC at mid-scale (zero speed); PWM1.1 and PWM1.2 at 50 % duty (zero speed after the RC
 *   filter) and 20 kHz as in normal running: period IRC / 20 kHz = 200 counts.
 * - UART0 at fault_baud from PCLK = 4 MHz: DL 4, DIVADDVAL 1, MULVAL 12: 4e6 / (16 x 4 x 13/12) =
 *   57,692 baud (+0.16 %; the IRC itself is within 1 %). RX interrupt only; TIMER0 and UART1
 *   stay off, so no tick runs and no radio sample arrives. */
#define FAULT_PWM_PERIOD (LPC1768_IRC_HZ / (WIRE_BOARD_LPC1768_PWM_CLOCK_HZ / LPC1768_PWM_PERIOD))
#define FAULT_UART0_DL 4u
#define FAULT_UART0_DIVADDVAL 1u
#define FAULT_UART0_MULVAL 12u
/* |baud / fault_baud - 1| < 0.5 %, in integers: |IRC M - 16 DL (M + D) f| x 200 < 16 DL (M + D) f. */
#define FAULT_UART0_DEN ((uint64_t)16u * FAULT_UART0_DL * (FAULT_UART0_MULVAL + FAULT_UART0_DIVADDVAL) * \
                         WIRE_BOARD_LPC1768_FAULT_BAUD)
#define FAULT_UART0_NUM ((uint64_t)LPC1768_IRC_HZ * FAULT_UART0_MULVAL)
_Static_assert((FAULT_UART0_NUM > FAULT_UART0_DEN ? FAULT_UART0_NUM - FAULT_UART0_DEN : FAULT_UART0_DEN - FAULT_UART0_NUM) *
                   200u < FAULT_UART0_DEN,
               "UART0 in the fault mode must be within 0.5 % of the board's fault_baud");
_Static_assert(FAULT_PWM_PERIOD * (WIRE_BOARD_LPC1768_PWM_CLOCK_HZ / LPC1768_PWM_PERIOD) == LPC1768_IRC_HZ,
               "the fault mode's PWM keeps the normal PWM frequency");

void lpc1768_failsafe_init(void)
{
    g_clock_fault = 1u;
    pll0_off();
    SC_CLKSRCSEL = 0u; /* PLL0 input and CCLK source: the internal RC oscillator */
    SC_CCLKCFG = 0u;   /* CCLK = 4 MHz */
    SC_PCLKSEL0 = (1u << 6) | (1u << 12); /* UART0 = CCLK, PWM1 = CCLK; the rest CCLK / 4 */
    SC_PCLKSEL1 = 0u;
    SC_PCONP |= PCONP_PCUART0 | PCONP_PCPWM1;
    PINSEL0 = (PINSEL0 & ~((3u << 4) | (3u << 6))) | (1u << 4) | (1u << 6); /* TXD0, RXD0 */
    PINSEL1 = (PINSEL1 & ~(3u << 20)) | (2u << 20);                         /* AOUT */
    PINMODE1 = (PINMODE1 & ~(3u << 20)) | (2u << 20);
    lpc1768_dac_zero();
    pwm_start(FAULT_PWM_PERIOD);
    uart_init(UART0_BASE, FAULT_UART0_DL, FAULT_UART0_DIVADDVAL, FAULT_UART0_MULVAL);
    NVIC_IPR_BYTE(IRQ_UART0) = 2u << 3;
    NVIC_ISER0 = 1u << IRQ_UART0;
    __asm volatile("cpsie i" ::: "memory");
}
