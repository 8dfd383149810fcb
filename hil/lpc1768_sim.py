"""The LPC1768 image run from reset under Unicorn, as on silicon: a boot-level emulator.

Where :mod:`hil.emu` and :mod:`hil.timing` *call functions* of the ELF, this module starts the
Cortex-M3 the way the chip does and lets the image run by itself:

* **Boot**: the ELF's PT_LOAD segments are written at their *load* addresses only (``.data``
  stays in flash until the reset handler copies it; RAM powers up filled with a pattern, so a
  ``.bss`` that is not zeroed shows), the vector checksum is checked as the boot ROM does
  (words 0..7 sum to 0, else the ROM would stay in ISP mode), then SP = vector 0, PC = vector 1:
  ``Reset_Handler``, the startup's ``.data``/``.bss``/``.ahb_bss`` set-up, ``main``.
* **Time**: one CCLK cycle per cycle of :mod:`hil.cm3_cycles` (counted per basic block with
  ``UC_HOOK_BLOCK`` and costs decoded once per block; a taken last branch costs its refill).
  CCLK is what SC's registers make of the 4 MHz IRC, the 12 MHz crystal and PLL0. ``wfi`` sleeps
  until the next wake-up: the time jumps to the next peripheral event, the peripherals' clocks
  run, the core's does not, so **DWT CYCCNT stops in Sleep** as on the chip (defect 1 of
  issue 16). IAP ROM calls take their flash time (100 ms a sector erase, 1 ms a 256-byte page)
  as CPU time (the ROM runs; the image masks interrupts around them).
* **Exceptions** as the Cortex-M3 takes them: at a basic-block boundary (one instruction later
  at most than the silicon; inside an IT block it waits for the block's end) an enabled pending
  interrupt whose group priority is better than the execution priority (the active exceptions,
  PRIMASK, BASEPRI) is entered: the 8-word frame R0-R3, R12, LR, return address, xPSR pushed
  below SP (8-byte aligned, xPSR bit 9 set when aligning), LR = EXC_RETURN (0xFFFFFFF9 from
  thread mode, 0xFFFFFFF1 nested), PC from the vector table (VTOR), 12 cycles. The return is a
  branch to EXC_RETURN: Unicorn's fetch there faults (execute-never region) and the interrupt
  hook unstacks (12 cycles), or tail-chains to a pending interrupt that may now run (6 cycles,
  no unstacking). A pending interrupt of equal or lower priority waits; PRIMASK holds it until
  ``cpsie``. Interrupt lines are level-sensitive: pending latched on assertion, again at the
  return if still asserted.
* **Peripherals** (register pages under memory hooks; every other address of them, and of the
  APB/AHB/PPB regions, is plain RAM): SC (PCONP, PCLKSEL0/1 with the PCLKSELx.1 erratum, CLKSRCSEL,
  CCLKCFG, SCS with OSCEN/OSCSTAT after :attr:`SimConfig.osc_startup_s` or never, PLL0 CON/CFG/STAT
  with the feed sequence and PLOCK after :attr:`SimConfig.pll_lock_s`, FLASHCFG), TIMER0 and
  TIMER1 (TC through the prescaler at the PCLK of PCLKSEL0, MR0 interrupt/reset/stop, IR, CTCR
  timer mode), UART0 and UART1 (:class:`Uart`: divisors with DLAB, the fractional divider, FIFOs,
  THRE/TEMT from a shift register and a 16-byte TX FIFO at the character time, the THRE
  interrupt with the UM10360 start-up delay, RX through :mod:`hil.lpc1768_serial` at the
  sender's rate sampled at the UART's, RDA/RLS interrupts, overruns), the DAC (every DACR write
  logged with its time), PWM1 (MR1/MR2 logged when LER takes them at the period's end), ADC
  ADDR0 in burst mode, NVIC (ISER/ICER/ISPR/ICPR/IABR, IPR, STIR), SCB (ICSR, VTOR, AIRCR's
  PRIGROUP, CCR.STKALIGN, SHPR, SHCSR, CFSR, HFSR, MMFAR, DEMCR) and DWT (CTRL, CYCCNT).
* **The MPU** (MPU_CTRL, RNR, RBAR, RASR; 8 regions; privileged access only, as the image runs):
  a data access that a region's AP denies (000 no access, 101..111 read-only; the highest region
  number decides; outside every region the default map, PRIVDEFENA) is a MemManage fault
  (CFSR.DACCVIOL, MMFAR) taken at the end of its basic block with SP as the faulting instruction
  found it; an exception frame that would be stacked into a denied region is not written
  (MSTKERR) and MemManage is taken instead, the interrupted exception left pending. MemManage
  goes to its handler when SHCSR.MEMFAULTENA is set and its priority beats the execution
  priority, else it escalates to HardFault (HFSR.FORCED); a fault in the HardFault handler is a
  lockup (the run stops). Not modelled: instruction fetches (XN, IACCVIOL), subregions,
  unprivileged code, the background region without PRIVDEFENA.

Not modelled: the boot ROM's own code (its hand-over state is set directly), wake-up latency,
flash wait states and the accelerator beyond the cycle table, bus contention, the UART's
character time-out interrupt (CTI) and auto-baud, SysTick (the port does not use it: a write that
enables it is a warning), deep sleep and power-down, BusFault and UsageFault (an unmapped access,
an undefined instruction, a lockup or ``Default_Handler``, unless
:attr:`SimConfig.stop_at_default_handler` is False, stop the run with
:class:`hil.emu.EmulationError`).

Example (the image built by ``hil.timing.ensure_lpc1768_elf()``)::

    sim = Lpc1768Sim(elf)
    sim.run_for_s(0.05)                      # boot: clock, device, peripherals
    sim.cclk_hz, sim.uart1.baud()            # 96 MHz and the radio UART's rate
    port = HostSerial(sim)                   # the PC end of UART0 at 115200
    Exchange(port, clock=sim.now_s).request("INFO").fields()["max_taps"]
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from capstone import CS_ARCH_ARM, CS_MODE_MCLASS, CS_MODE_THUMB, Cs
from unicorn import (UC_ARCH_ARM, UC_HOOK_BLOCK, UC_HOOK_INTR, UC_HOOK_MEM_READ,
                     UC_HOOK_MEM_UNMAPPED, UC_HOOK_MEM_WRITE, UC_MEM_WRITE, UC_MODE_THUMB, Uc, UcError)
from unicorn.arm_const import (UC_ARM_REG_BASEPRI, UC_ARM_REG_CONTROL, UC_ARM_REG_LR,
                               UC_ARM_REG_PC, UC_ARM_REG_PRIMASK, UC_ARM_REG_R0, UC_ARM_REG_R1,
                               UC_ARM_REG_R2, UC_ARM_REG_R3, UC_ARM_REG_R12, UC_ARM_REG_SP,
                               UC_ARM_REG_XPSR, UC_CPU_ARM_CORTEX_M3)

from hil import cm3_cycles
from hil.emu import EmulationError, read_elf
from hil.lpc1768_serial import Line, LineReceiver, RxChar, SerialFormat
from host import wire

__all__ = ["SimConfig", "Lpc1768Sim", "HostSerial", "ExceptionEvent", "DacWrite", "PwmLatch",
           "IapCall", "Uart", "Timer", "IRC_HZ", "CRYSTAL_HZ", "XBEE_S1_BD7_BAUD", "HOST_BAUD",
           "REGISTERS", "EmulationError", "radio_frame", "TrapezoidRun", "board_exchange", "load_and_pair",
           "native_codes", "drive_trapezoid", "describe", "main"]

#: The LPC1768's internal RC oscillator, the clock after reset (Hz).
IRC_HZ = 4_000_000
#: The mbed LPC1768's crystal on the main oscillator (Hz).
CRYSTAL_HZ = 12_000_000
RTC_HZ = 32_768
#: The serial rate an XBee Series 1 really produces at BD=7 ("115200"): its 16 MHz clock
#: divided by 16 x 9 = 111,111 baud (-3.5 %; wire.json radio, ``host.wire.RADIO_UART_BAUD``).
XBEE_S1_BD7_BAUD: float = wire.RADIO_UART_BAUD
#: The PC end of UART0 (the mbed interface chip's USB serial at the host's 115200).
HOST_BAUD = 115_200.0
#: The time of flash operations of the IAP ROM (LPC176x datasheet: sector erase 100 ms, a
#: 256-byte page 1 ms); the others are taken as 20 us.
IAP_ERASE_S = 0.100
IAP_PAGE_S = 0.001
IAP_OTHER_S = 20e-6
IAP_ENTRY = 0x1FFF1FF0
#: A cycle count larger than any run.
NEVER = 1 << 62
#: The address emulation is started with as its end: nothing lives there.
_UNTIL = 0xFFFFFFFE
_WFI = b"\x30\xbf"
_PRIO_BITS_MASK = 0xF8          # the LPC17xx implements 5 priority bits (7:3)
_EXC_ENTRY = cm3_cycles.EXCEPTION_ENTRY_CYCLES
_EXC_EXIT = cm3_cycles.EXCEPTION_EXIT_CYCLES
_TAIL_CHAIN = 6                  # Cortex-M3 TRM: tail-chaining
_PAGE = 0x1000                   # one register page
_PAGE_MASK = _PAGE - 1
_XPSR_LOW = (1 << 10) - 1        # xPSR bits 9:0: the exception number and the stack-alignment bit
_DAC_CODE_MASK = (1 << 10) - 1   # DACR VALUE: 10 bits
_ADC_RESULT_MASK = (1 << 12) - 1
#: Events within this of a cycle's time are due at that cycle (s; a cycle is >= 10 ns).
_T_EPS = 1e-12

#: Base addresses and register offsets of everything this emulator models (UM10360; the
#: register test checks them against NXP's CMSIS header as it checks the port's own).
REGISTERS: dict[str, int] = {
    "SC": 0x400FC000, "SC.FLASHCFG": 0x000, "SC.PLL0CON": 0x080, "SC.PLL0CFG": 0x084,
    "SC.PLL0STAT": 0x088, "SC.PLL0FEED": 0x08C, "SC.PCON": 0x0C0, "SC.PCONP": 0x0C4,
    "SC.CCLKCFG": 0x104, "SC.CLKSRCSEL": 0x10C, "SC.SCS": 0x1A0, "SC.PCLKSEL0": 0x1A8,
    "SC.PCLKSEL1": 0x1AC,
    "TIMER0": 0x40004000, "TIMER1": 0x40008000, "TIM.IR": 0x00, "TIM.TCR": 0x04, "TIM.TC": 0x08,
    "TIM.PR": 0x0C, "TIM.PC": 0x10, "TIM.MCR": 0x14, "TIM.MR0": 0x18, "TIM.CTCR": 0x70,
    "UART0": 0x4000C000, "UART1": 0x40010000, "UART.RBR": 0x00, "UART.THR": 0x00, "UART.DLL": 0x00,
    "UART.DLM": 0x04, "UART.IER": 0x04, "UART.IIR": 0x08, "UART.FCR": 0x08, "UART.LCR": 0x0C,
    "UART.LSR": 0x14, "UART.SCR": 0x1C, "UART.FDR": 0x28,
    "PWM1": 0x40018000, "PWM.IR": 0x00, "PWM.TCR": 0x04, "PWM.TC": 0x08, "PWM.PR": 0x0C,
    "PWM.MCR": 0x14, "PWM.MR0": 0x18, "PWM.MR1": 0x1C, "PWM.MR2": 0x20, "PWM.PCR": 0x4C,
    "PWM.LER": 0x50, "PWM.CTCR": 0x70,
    "ADC": 0x40034000, "ADC.ADCR": 0x00, "ADC.ADINTEN": 0x0C, "ADC.ADDR0": 0x10,
    "DAC": 0x4008C000, "DAC.DACR": 0x00,
    "NVIC.ISER0": 0xE000E100, "NVIC.ICER0": 0xE000E180, "NVIC.ISPR0": 0xE000E200,
    "NVIC.ICPR0": 0xE000E280, "NVIC.IABR0": 0xE000E300, "NVIC.IP0": 0xE000E400,
    "NVIC.STIR": 0xE000EF00, "SCB.ICSR": 0xE000ED04, "SCB.VTOR": 0xE000ED08,
    "SCB.AIRCR": 0xE000ED0C, "SCB.SCR": 0xE000ED10, "SCB.CCR": 0xE000ED14,
    "CoreDebug.DEMCR": 0xE000EDFC, "DWT.CTRL": 0xE0001000, "DWT.CYCCNT": 0xE0001004,
}

#: Interrupt numbers of the peripherals modelled (UM10360 table 50).
IRQ_TIMER0, IRQ_TIMER1, IRQ_UART0, IRQ_UART1, IRQ_PWM1, IRQ_ADC = 1, 2, 5, 6, 9, 22
NUM_IRQS = 35
#: System exceptions as the emulator numbers them (exception number - 16, like the interrupts'):
#: HardFault (3) and MemManage (4).
EXC_HARDFAULT, EXC_MEMMANAGE = 3 - 16, 4 - 16
#: The LPC1768's MPU regions (ARMv7-M PMSA, MPU_TYPE.DREGION).
MPU_REGIONS = 8
#: CFSR's MemManage bits and HFSR.FORCED (ARMv7-M B3.2.15, B3.2.16).
MMFSR_DACCVIOL, MMFSR_MSTKERR, MMFSR_MMARVALID = 1 << 1, 1 << 4, 1 << 7
HFSR_FORCED = 1 << 30


@dataclass
class SimConfig:
    """How the board behaves where the image has no say.

    ``crystal_starts``: False for a crystal that never starts (SCS.OSCSTAT never sets).
    ``osc_startup_s``: from OSCEN to OSCSTAT (s). ``pll_lock_s``: from PLL0 enabled (fed) to
    PLOCK (s). ``ram_fill``: the byte SRAM holds at power-up (None: zeros). ``adc0_counts``: the
    12-bit result ADDR0 returns while the ADC converts in burst mode. ``trace_exceptions``:
    keep every exception entry/exit in :attr:`Lpc1768Sim.exceptions`. ``warm_start``: start the
    image as a boot loader or debugger would that left PLL0 enabled and connected at 96 MHz
    (crystal running, CCLKCFG 2) with the peripheral clock dividers at their reset values, instead
    of from a power-on reset (4 MHz IRC). ``stop_at_default_handler``: False lets the image run
    on into ``Default_Handler`` (it zeroes the outputs and spins) instead of stopping the run
    there with an EmulationError; :attr:`Lpc1768Sim.default_handler_entries` counts the entries.
    """

    crystal_starts: bool = True
    osc_startup_s: float = 1e-3
    pll_lock_s: float = 100e-6
    ram_fill: int | None = 0xA5
    adc0_counts: int = 0
    trace_exceptions: bool = False
    warm_start: bool = False
    stop_at_default_handler: bool = True


@dataclass(frozen=True)
class ExceptionEvent:
    """One exception entry (``kind`` "entry", or "tail" when tail-chained) or return ("exit"):
    the interrupt, the cycle and time (s) it happened at, the stack pointer of the frame, the
    eight stacked words (R0, R1, R2, R3, R12, LR, return address, xPSR) and EXC_RETURN."""

    kind: str
    irq: int
    cycles: int
    t_s: float
    frame_sp: int
    frame: tuple[int, ...]
    exc_return: int


@dataclass(frozen=True)
class DacWrite:
    """A DACR write: time (s), CCLK cycle, the value written, its 10-bit code (VALUE, bits 15:6),
    BIAS, and the interrupt active at the time (-1: thread mode)."""

    t_s: float
    cycles: int
    value: int
    code: int
    bias: int
    irq: int


@dataclass(frozen=True)
class PwmLatch:
    """PWM1 match registers taken over by LER at the end of a period: time (s), MR0 (the period),
    MR1 and MR2 (counts)."""

    t_s: float
    mr0: int
    mr1: int
    mr2: int


@dataclass(frozen=True)
class IapCall:
    """One IAP ROM call: time (s) it started, its five command words, the status returned, and
    the time it took (s, the ROM running with the flash busy)."""

    t_s: float
    command: tuple[int, ...]
    status: int
    duration_s: float


def _merge(old: int, off: int, size: int, value: int) -> int:
    """A ``size``-byte write of ``value`` at byte ``off & 3`` merged into the 32-bit ``old``."""
    if size >= 4:
        return value & 0xFFFFFFFF
    shift = 8 * (off & 3)
    mask = ((1 << (8 * size)) - 1) << shift
    return (old & ~mask) | ((value << shift) & mask)


class Peripheral:
    """One 4 KB register page. ``read(off)`` returns a modelled register's value (None: the
    offset is plain RAM), ``write(off, size, value)`` acts on a write; ``next_cycle`` is the
    CCLK cycle of its next own event (NEVER if none), ``fire(cycle)`` handles that event."""

    def __init__(self, sim: "Lpc1768Sim", name: str, base: int) -> None:
        self.sim = sim
        self.name = name
        self.base = base
        self.next_cycle = NEVER

    def read(self, off: int) -> int | None:
        """The value of the register at byte offset ``off`` (word-aligned) for a read now, or None
        for plain memory. Subclasses model their registers; reads may have side effects (RBR pops
        the RX FIFO, IIR clears THRE). Example: ``sim.uart0.read(0x14) & 0x20`` (LSR.THRE)."""
        return None

    def write(self, off: int, size: int, value: int) -> None:
        """Act on a ``size``-byte write of ``value`` at byte offset ``off`` (the memory keeps the
        bytes too). Example, as a debugger would: ``sim.dwt.write(0x000, 4, 1)`` (CYCCNTENA)."""
        return None

    def fire(self, cycle: int) -> None:
        """Handle this peripheral's event due at CCLK cycle ``cycle`` (<= the present cycle)."""
        self.next_cycle = NEVER

    def sync(self, cycle: int) -> None:
        """Bring counters up to ``cycle`` (before a clock change)."""
        return None

    def reschedule(self) -> None:
        """Recompute :attr:`next_cycle` (after a clock change)."""
        return None


# ------------------------------------------------------------------------------------------
# System control: clocks, power, PLL0
# ------------------------------------------------------------------------------------------
class SystemControl(Peripheral):
    """SC (UM10360 ch. 3, 4): the clock tree from the IRC, the main oscillator and PLL0 to
    CCLK and the peripheral clocks, PCONP, FLASHCFG."""

    PCONP_RESET = 0x042887DE     # UM10360 table 46: the peripherals powered after reset

    def __init__(self, sim: "Lpc1768Sim") -> None:
        super().__init__(sim, "SC", REGISTERS["SC"])
        self.flashcfg = 0x303A
        self.pll_con = 0            # in force (fed)
        self.pll_cfg = 0
        self.con_written = 0        # written, waiting for a feed
        self.cfg_written = 0
        self.connected = False
        self.pll_lock_at: float | None = None
        self.osc_on_at: float | None = None
        self.pconp = self.PCONP_RESET
        self.pcon = 0
        self.cclkcfg = 0
        self.clksrcsel = 0
        self.scs = 0
        self.pclksel = [0, 0]
        self._fed_aa = False
        self.feeds = 0

    # --- state read by the others -----------------------------------------------------------
    def osc_running(self, t_s: float) -> bool:
        """SCS.OSCSTAT: the main oscillator is enabled and has started."""
        return bool(self.scs & 0x20) and self.osc_on_at is not None and t_s >= self.osc_on_at

    def pll_locked(self, t_s: float) -> bool:
        """PLL0STAT.PLOCK."""
        return bool(self.pll_con & 1) and self.pll_lock_at is not None and t_s >= self.pll_lock_at

    def sysclk_hz(self) -> float:
        """The PLL0 input (and CCLK source when PLL0 is bypassed) from CLKSRCSEL (0 when the
        selected oscillator does not run)."""
        sel = self.clksrcsel & 3
        if sel == 1:
            return float(CRYSTAL_HZ) if self.osc_running(self.sim.now_s()) else 0.0
        return float(RTC_HZ) if sel == 2 else float(IRC_HZ)

    def fcco_hz(self) -> float:
        """PLL0's output: Fcco = 2 x M x Fin / N (M = MSEL + 1, N = NSEL + 1)."""
        m = (self.pll_cfg & 0x7FFF) + 1
        n = ((self.pll_cfg >> 16) & 0xFF) + 1
        return 2.0 * m * self.sysclk_hz() / n

    def cclk_hz(self) -> float:
        """CCLK = (Fcco if PLL0 is connected, else the PLL0 input) / (CCLKCFG + 1)."""
        src = self.fcco_hz() if self.connected else self.sysclk_hz()
        return src / ((self.cclkcfg & 0xFF) + 1)

    def pclk_div(self, reg: int, shift: int) -> int:
        """A peripheral clock divider from PCLKSELn bits ``shift + 1 : shift``: 00 -> 4,
        01 -> 1, 10 -> 2, 11 -> 8."""
        return (4, 1, 2, 8)[(self.pclksel[reg] >> shift) & 3]

    def powered(self, bit: int) -> bool:
        """PCONP bit ``bit`` set."""
        return bool(self.pconp >> bit & 1)

    # --- registers -----------------------------------------------------------------------
    def read(self, off: int) -> int | None:
        if off != 0x08C:
            self._fed_aa = False          # any other SC access between 0xAA and 0x55 breaks a feed
        return self._value(off)

    def _value(self, off: int) -> int | None:
        now = self.sim.now_s()
        if off == 0x000:
            return self.flashcfg
        if off == 0x080:
            return self.pll_con & 3
        if off == 0x084:
            return self.pll_cfg
        if off == 0x088:
            return ((self.pll_cfg & 0x7FFF) | (self.pll_cfg & 0xFF0000) | (self.pll_con & 1) << 24
                    | int(self.connected) << 25 | int(self.pll_locked(now)) << 26)
        if off == 0x0C0:
            return self.pcon
        if off == 0x0C4:
            return self.pconp
        if off == 0x104:
            return self.cclkcfg
        if off == 0x10C:
            return self.clksrcsel
        if off == 0x1A0:
            return (self.scs & 0x3F) | int(self.osc_running(now)) << 6
        if off in (0x1A8, 0x1AC):
            return self.pclksel[(off - 0x1A8) // 4]
        return None

    def write(self, off: int, size: int, value: int) -> None:
        sim = self.sim
        now = sim.now_s()
        value = _merge(self._value(off & ~3) or 0, off, size, value) if off & ~3 != 0x08C else value
        off &= ~3
        if off != 0x08C:
            self._fed_aa = False
        if off == 0x000:
            self.flashcfg = value
            self._check_flash()
        elif off == 0x080:
            self.con_written = value & 3
        elif off == 0x084:
            self.cfg_written = value & 0xFF7FFF
        elif off == 0x08C:
            if value & 0xFF == 0xAA:
                self._fed_aa = True
            elif value & 0xFF == 0x55 and self._fed_aa:
                self._fed_aa = False
                self._feed(now)
            else:
                self._fed_aa = False
        elif off == 0x0C0:
            self.pcon = value
            if value & 3:
                sim.warn(f"PCON = {value:#x}: power-down and deep-sleep modes are not modelled")
        elif off == 0x0C4:
            sim.clock_change(lambda: setattr(self, "pconp", value))
        elif off == 0x104:
            sim.clock_change(lambda: setattr(self, "cclkcfg", value & 0xFF))
        elif off == 0x10C:
            if self.pll_con & 1 or self.connected:
                sim.warn("CLKSRCSEL written with PLL0 enabled or connected (UM10360: disconnect and "
                         "disable PLL0 first)")
            sim.clock_change(lambda: setattr(self, "clksrcsel", value & 3))
        elif off == 0x1A0:
            if value & 0x20 and not self.scs & 0x20:
                self.osc_on_at = now + sim.config.osc_startup_s if sim.config.crystal_starts else None
            if not value & 0x20:
                self.osc_on_at = None
            self.scs = value & 0x3F
        elif off in (0x1A8, 0x1AC):
            reg = (off - 0x1A8) // 4
            if self.connected:
                sim.warn(f"PCLKSEL{reg} = {value:#010x} written with PLL0 connected: ignored "
                         f"(erratum PCLKSELx.1: set the peripheral clocks before connecting PLL0)")
                return
            sim.clock_change(lambda: self.pclksel.__setitem__(reg, value))

    def _feed(self, now: float) -> None:
        """A valid feed (0xAA then 0x55): PLL0CON and PLL0CFG come into force."""
        sim = self.sim
        self.feeds += 1
        new_con, new_cfg = self.con_written, self.cfg_written

        def apply() -> None:
            was_enabled = bool(self.pll_con & 1)
            if new_cfg != self.pll_cfg:
                if was_enabled:
                    sim.warn("PLL0CFG changed while PLL0 is enabled: lock is lost")
                    self.pll_lock_at = now + sim.config.pll_lock_s
                self.pll_cfg = new_cfg
            if new_con & 1 and not was_enabled:
                self.pll_lock_at = now + sim.config.pll_lock_s if self.sysclk_hz() > 0 else None
                fcco = self.fcco_hz()
                if not 275e6 <= fcco <= 550e6:
                    sim.warn(f"PLL0 enabled with Fcco = {fcco / 1e6:.1f} MHz, outside 275-550 MHz")
            if not new_con & 1:
                if self.connected:
                    sim.warn("PLL0 disabled while connected")
                self.pll_lock_at = None
                self.connected = False
            if new_con & 2 and new_con & 1:
                if self.pll_locked(now):
                    self.connected = True
                else:
                    sim.warn("PLL0 connect fed before PLOCK: not connected")
            elif not new_con & 2:
                self.connected = False
            self.pll_con = new_con

        sim.clock_change(apply)

    def _check_flash(self) -> None:
        """FLASHCFG's FLASHTIM against CCLK (UM10360 table 9: 1 clock per started 20 MHz)."""
        cclk = self.cclk_hz()
        need = max(1, math.ceil(cclk / 20e6 - 1e-9))
        have = ((self.flashcfg >> 12) & 0xF) + 1
        if cclk > 100e6:
            self.sim.warn(f"CCLK {cclk / 1e6:.1f} MHz above the LPC1768's 100 MHz")
        if have < need and have != 6:
            self.sim.warn(f"FLASHCFG gives {have} clocks per flash access, CCLK "
                          f"{cclk / 1e6:.1f} MHz needs {need}")


# ------------------------------------------------------------------------------------------
# Timers: TIMER0, TIMER1 and the PWM1 counter
# ------------------------------------------------------------------------------------------
class Timer(Peripheral):
    """A 32-bit timer (UM10360 ch. 21): TC counts PCLK / (PR + 1) while TCR.CE is set and
    TCR.RESET clear (and the timer is powered, CTCR in timer mode); when TC reaches MR0 the MCR
    actions happen: IR bit 0 (an interrupt), reset (TC counts 0..MR0: a period of MR0 + 1),
    stop. Counters are computed from the CCLK cycle when read; a match is an event."""

    def __init__(self, sim: "Lpc1768Sim", name: str, base: int, irq: int, pconp_bit: int,
                 pclk_shift: int) -> None:
        super().__init__(sim, name, base)
        self.irq = irq
        self.pconp_bit = pconp_bit
        self.pclk_shift = pclk_shift
        self.ir = self.tcr = self.tc = self.pr = self.pc = self.mcr = self.ctcr = 0
        self.mr = [0, 0, 0, 0]
        self._t = 0                 # CCLK cycle of the counters' last update
        self._res = 0               # CCLK cycles into the current PCLK
        self.matches = 0            #: MR0 matches so far
        self.match_cycles: list[int] = []   #: CCLK cycle of every MR0 match
        self._late: list[int] = []  # one-shot delays (cycles) of the next matches' IR bit
        self._ir_at = NEVER         # when a delayed IR bit 0 sets

    # --- counting --------------------------------------------------------------------------
    def counting(self) -> bool:
        """TC counts: powered (PCONP), TCR.CE set and TCR.RESET clear, CTCR in timer mode."""
        return (self.sim.sc.powered(self.pconp_bit) and self.tcr & 3 == 1 and self.ctcr & 3 == 0)

    def pdiv(self) -> int:
        """CCLK cycles per PCLK of this timer (PCLKSEL0: 4, 1, 2 or 8)."""
        return self.sim.sc.pclk_div(0, self.pclk_shift)

    def sync(self, cycle: int) -> None:
        if cycle <= self._t:
            return
        if not self.counting():
            self._t, self._res = cycle, 0
            return
        pdiv = self.pdiv()
        pclks, self._res = divmod(cycle - self._t + self._res, pdiv)
        self._t = cycle
        if pclks:
            inc, self.pc = divmod(self.pc + pclks, self.pr + 1)
            if inc:
                self.tc = self._tc_after(inc)

    def _tc_after(self, inc: int) -> int:
        tc = self.tc
        if self.mcr & 2:                              # reset on MR0: 0..MR0
            m = self.mr[0]
            if tc > m:                                # MR0 below TC: up to the 32-bit wrap first
                to_wrap = (1 << 32) - tc
                if inc < to_wrap:
                    return tc + inc
                return (inc - to_wrap) % (m + 1)
            return (tc + inc) % (m + 1)
        return (tc + inc) & 0xFFFFFFFF

    def _counts_to_match(self) -> int:
        """TC increments from now until TC == MR0 (a full period when it is there already)."""
        m = self.mr[0]
        if self.mcr & 2 and self.tc <= m:
            n = m - self.tc
            return n if n else m + 1
        n = (m - self.tc) & 0xFFFFFFFF
        return n if n else 1 << 32

    def _match_event_wanted(self) -> bool:
        """Whether the next MR0 match does something (an interrupt, a reset or a stop)."""
        return bool(self.mcr & 7)

    def reschedule(self) -> None:
        nxt = self._ir_at
        if self.counting() and self._match_event_wanted():
            n = self._counts_to_match()
            k = (n - 1) * (self.pr + 1) + (self.pr + 1 - self.pc)   # PCLKs to the n-th increment
            nxt = min(nxt, self._t - self._res + k * self.pdiv())
        self.next_cycle = nxt
        self.sim.events_changed()

    def fire(self, cycle: int) -> None:
        if self._ir_at <= cycle:
            self._ir_at = NEVER
            self.ir |= 1
            self._line()
        if self.next_cycle <= cycle and self.counting() and self._match_event_wanted():
            self.sync(cycle)
            if self.tc == self.mr[0]:
                self._match(cycle)
        self.reschedule()

    def _match(self, cycle: int) -> None:
        self.matches += 1
        self.match_cycles.append(cycle)
        if self.mcr & 1:
            if self._late:
                self._ir_at = cycle + self._late.pop(0)
            else:
                self.ir |= 1
                self._line()
        if self.mcr & 4:                     # stop on MR0
            self.tcr &= ~1
            if self.mcr & 2:
                self.tc = 0

    def _line(self) -> None:
        self.sim.nvic.set_line(self.irq, bool(self.ir & 0x3F))

    def delay_next_match_irq(self, seconds: float) -> None:
        """Fault injection: the next MR0 match sets IR (its interrupt) ``seconds`` late, once;
        the counter itself resets on time. Models a tick interrupt that reaches the core late.
        Example: ``sim.timer0.delay_next_match_irq(0.002)`` (the next tick 2 ms late)."""
        self._late.append(max(0, int(round(seconds * self.sim.cclk_hz))))

    def next_match_s(self) -> float:
        """The time (s) of the next MR0 match (inf if none is due). Example: frames timed 1 ms after
        a tick: ``t = sim.timer0.next_match_s() + 0.001``."""
        self.sim.run_events()
        self.reschedule()
        c = self.next_cycle
        return math.inf if c >= NEVER else self.sim.time_at(c)

    # --- registers -----------------------------------------------------------------------
    def read(self, off: int) -> int | None:
        self.sync(self.sim.cycles)
        if off == 0x00:
            return self.ir
        if off == 0x04:
            return self.tcr
        if off == 0x08:
            return self.tc
        if off == 0x0C:
            return self.pr
        if off == 0x10:
            return self.pc
        if off == 0x14:
            return self.mcr
        if 0x18 <= off <= 0x24:
            return self.mr[(off - 0x18) // 4]
        if off == 0x70:
            return self.ctcr
        return None

    def write(self, off: int, size: int, value: int) -> None:
        self.sync(self.sim.cycles)
        cur = self.read(off & ~3)
        if cur is None:
            return
        value = _merge(cur, off, size, value)
        off &= ~3
        if not self.sim.sc.powered(self.pconp_bit):
            self.sim.warn(f"{self.name} register {off:#x} written while the timer is not powered (PCONP)")
        if off == 0x00:
            self.ir &= ~value
            self._line()
        elif off == 0x04:
            self.tcr = value & 3
            if value & 2:
                self.tc = self.pc = 0
                self._res = 0
        elif off == 0x08:
            self.tc = value
        elif off == 0x0C:
            self.pr = value
            self.pc = min(self.pc, value)
        elif off == 0x10:
            self.pc = min(value, self.pr)
        elif off == 0x14:
            self.mcr = value & ((1 << 12) - 1)
            if value & 0xFF8:
                self.sim.warn(f"{self.name}.MCR = {value:#x}: only MR0's actions are modelled")
        elif 0x18 <= off <= 0x24:
            self.mr[(off - 0x18) // 4] = value
        elif off == 0x70:
            self.ctcr = value & 0xF
            if value & 3:
                self.sim.warn(f"{self.name}.CTCR = {value:#x}: counter mode is not modelled (stopped)")
        self.reschedule()


class Pwm1(Timer):
    """PWM1 (UM10360 ch. 24) as far as the port uses it: the counter of :class:`Timer` (reset
    on MR0 is the period), MR1/MR2 shadowed and taken over when LER's bits are set at the end of
    the period (:attr:`latches`); the outputs themselves are not modelled."""

    def __init__(self, sim: "Lpc1768Sim") -> None:
        super().__init__(sim, "PWM1", REGISTERS["PWM1"], IRQ_PWM1, 6, 12)
        self.shadow = [0] * 7
        self.ler = 0
        self.pcr = 0
        self.latches: list[PwmLatch] = []

    def counting(self) -> bool:
        return self.sim.sc.powered(self.pconp_bit) and self.tcr & 3 == 1 and self.ctcr & 3 == 0

    def _match_event_wanted(self) -> bool:
        # the reset on MR0 needs no event (the counter is computed when read): only a waiting
        # latch or the MR0 interrupt does, so a running PWM costs no event per 50 us period
        return bool(self.ler or self.mcr & 5)

    def fire(self, cycle: int) -> None:
        if self.next_cycle <= cycle and self.counting():
            self.sync(cycle)
            if self.tc == self.mr[0]:
                self.matches += 1
                if self.mcr & 1:
                    self.ir |= 1
                    self._line()
                if self.ler:
                    for ch in range(3):
                        if self.ler >> ch & 1:
                            self.mr[ch] = self.shadow[ch]
                    self.ler = 0
                    self.latches.append(PwmLatch(self.sim.time_at(cycle), self.mr[0], self.mr[1], self.mr[2]))
        self.reschedule()

    def read(self, off: int) -> int | None:
        if off == 0x4C:
            return self.pcr
        if off == 0x50:
            return self.ler
        if 0x18 <= off <= 0x24:
            return self.shadow[(off - 0x18) // 4]
        return super().read(off)

    def write(self, off: int, size: int, value: int) -> None:
        self.sync(self.sim.cycles)
        off4 = off & ~3
        if off4 == 0x4C:
            self.pcr = value
        elif off4 == 0x50:
            self.ler |= value & 0x7F
        elif 0x18 <= off4 <= 0x24:
            self.shadow[(off4 - 0x18) // 4] = value
        elif off4 == 0x04:
            self.tcr = value & 0xB
            if value & 2:
                self.tc = self.pc = 0
                self._res = 0
        else:
            super().write(off, size, value)
            return
        self.reschedule()

    def _line(self) -> None:
        self.sim.nvic.set_line(self.irq, bool(self.ir & 0x73F))


# ------------------------------------------------------------------------------------------
# UART0 / UART1
# ------------------------------------------------------------------------------------------
class Uart(Peripheral):
    """A 16550-style LPC17xx UART (UM10360 ch. 14, 15) with 16-byte FIFOs.

    TX: a THR write clears the THRE interrupt and goes into the TX FIFO; the shift register
    takes the first byte at once when idle and sends each for one character time (the
    divisors, FDR and LCR at the UART's PCLK); LSR.THRE = TX FIFO empty, LSR.TEMT = FIFO and
    shift register empty. The THRE interrupt is set when the FIFO empties, at once if it held two
    or more bytes since the last time, else one character time minus the stop bits later (the
    UM10360 start-up condition). Sent frames go to :attr:`tx_line`.

    RX: :meth:`feed` puts bytes on :attr:`rx_line` at the sender's rate; each character is
    sampled with this UART's rate and format (:class:`hil.lpc1768_serial.LineReceiver`) and
    enters the RX FIFO at its stop-bit sample (overrun: lost, LSR.OE). RDA (FIFO at the FCR
    trigger level) and RLS interrupts per IER; IIR reports the highest and a read clears THRE.
    """

    def __init__(self, sim: "Lpc1768Sim", name: str, base: int, irq: int, pconp_bit: int,
                 pclk_shift: int) -> None:
        super().__init__(sim, name, base)
        self.irq = irq
        self.pconp_bit = pconp_bit
        self.pclk_shift = pclk_shift
        self.dll, self.dlm, self.ier, self.lcr, self.fcr, self.fdr, self.scr = 1, 0, 0, 0, 0, 0x10, 0
        self.rx_fifo: list[tuple[int, int]] = []      # (byte, LSR error bits of that byte)
        self.oe = False
        self.tx_fifo: list[int] = []
        self.tsr_busy = False
        self.tsr_end_s = -math.inf
        self.thre_int = False
        self._thre_at = math.inf
        self._held_two = False
        self.tx_line = Line()
        self.rx_line = Line()
        self._rx = LineReceiver(self.rx_line)
        self._rx_next: RxChar | None = None
        self.rx_lost = 0
        self.framing_errors = 0
        self.tx_overflows = 0
        self.received: list[RxChar] = []     #: every character that entered the RX FIFO
        self._fmt_key: tuple | None = None
        self._fmt: SerialFormat | None = None

    # --- rate and format ---------------------------------------------------------------------
    def pclk_hz(self) -> float:
        """This UART's PCLK (Hz): CCLK divided as PCLKSEL0 says."""
        return self.sim.cclk_hz / self.sim.sc.pclk_div(0, self.pclk_shift)

    def divisor(self) -> int:
        """DLM:DLL (0 counts as 1)."""
        return max(1, self.dlm << 8 | self.dll)

    def baud(self) -> float:
        """PCLK / (16 x DL x (1 + DIVADDVAL / MULVAL)) (bit/s). Example: DL 9, FDR 0x21 at 24 MHz:
        ``sim.uart1.baud()`` = 111,111.1."""
        mul, divadd = max(1, self.fdr >> 4 & 0xF), self.fdr & 0xF
        return self.pclk_hz() / (16.0 * self.divisor() * (1.0 + divadd / mul))

    def fmt(self) -> SerialFormat:
        """The character format LCR and the divisors give now. Example: 8N1 at 115,385 baud:
        ``sim.uart0.fmt().char_s`` = 86.7e-6 s."""
        key = (self.dll, self.dlm, self.fdr, self.lcr & 0x3F, self.sim.cclk_hz,
               self.sim.sc.pclksel[0] >> self.pclk_shift & 3)
        if key != self._fmt_key:
            self._fmt_key, self._fmt = key, self._make_fmt()
        return self._fmt

    def _make_fmt(self) -> SerialFormat:
        data = 5 + (self.lcr & 3)
        stop = (1.5 if data == 5 else 2.0) if self.lcr & 4 else 1.0
        parity = ("odd", "even", "mark", "space")[self.lcr >> 4 & 3] if self.lcr & 8 else None
        return SerialFormat(self.baud(), data, parity, stop)

    def trigger(self) -> int:
        """The RX trigger level (bytes) FCR[7:6] sets for the RDA interrupt."""
        return (1, 4, 8, 14)[self.fcr >> 6 & 3]

    # --- events ------------------------------------------------------------------------------
    def reschedule(self) -> None:
        t = min(self.tsr_end_s if self.tsr_busy else math.inf, self._thre_at,
                self._rx_next.t if self._rx_next is not None else math.inf)
        self.next_cycle = NEVER if t == math.inf else self.sim.cycles_at(t)
        self.sim.events_changed()

    def fire(self, cycle: int) -> None:
        now = self.sim.time_at(cycle) + _T_EPS
        while True:
            t_tx = self.tsr_end_s if self.tsr_busy else math.inf
            t_rx = self._rx_next.t if self._rx_next is not None else math.inf
            t = min(t_tx, self._thre_at, t_rx)
            if t > now:
                break
            if t == self._thre_at:
                self._thre_at = math.inf
                self.thre_int = True
            elif t == t_tx:
                self.tsr_busy = False
                if self.tx_fifo:
                    self._start_tx(t_tx)
            else:
                self._rx_arrival(now)
        self._line()
        self.reschedule()

    def _start_tx(self, t: float) -> None:
        b = self.tx_fifo.pop(0)
        frame = self.tx_line.add(max(t, self.tx_line.free_s), b, self.fmt())
        self.tsr_busy = True
        self.tsr_end_s = frame.end
        if not self.tx_fifo:
            if self._held_two:
                self.thre_int = True
            else:
                fmt = self.fmt()
                self._thre_at = t + fmt.char_s - fmt.stop_bits / fmt.baud
            self._held_two = False

    def _plan_rx(self) -> None:
        if not self.sim.sc.powered(self.pconp_bit):
            self._rx_next = None
            return
        self._rx_next = self._rx.next_char(self.fmt())

    def _rx_arrival(self, now: float) -> None:
        c = self._rx.next_char(self.fmt())     # with what is on the line now
        if c is None or c.t > now:
            self._rx_next = c
            return
        self._rx.commit(c)
        err = (4 if c.parity_error else 0) | (8 if c.framing_error else 0)
        if c.framing_error:
            self.framing_errors += 1
        if len(self.rx_fifo) >= 16:
            self.oe = True
            self.rx_lost += 1
        else:
            self.rx_fifo.append((c.byte, err))
            self.received.append(c)
        self._plan_rx()

    def feed(self, data: bytes, fmt: SerialFormat, at_s: float | None = None) -> float:
        """The far end sends ``data`` in ``fmt`` (its own rate) from ``at_s`` (s; default now,
        or when its previous bytes are out). Returns when the last stop bit ends (s).
        Example, the XBee: ``sim.uart1.feed(radio_frame(0, 1000), SerialFormat(XBEE_S1_BD7_BAUD))``."""
        t = self.sim.now_s() if at_s is None else max(at_s, self.sim.now_s())
        end = self.rx_line.send(data, fmt, t)
        self._plan_rx()
        self.reschedule()
        return end

    # --- interrupt ---------------------------------------------------------------------------
    def _iid(self) -> int:
        if self.ier & 4 and (self.oe or (self.rx_fifo and self.rx_fifo[0][1])):
            return 0x06
        if self.ier & 1 and len(self.rx_fifo) >= self.trigger():
            return 0x04
        if self.ier & 2 and self.thre_int:
            return 0x02
        return 0x01

    def _line(self) -> None:
        self.sim.nvic.set_line(self.irq, self._iid() != 0x01)

    # --- registers ----------------------------------------------------------------------------
    def read(self, off: int) -> int | None:
        dlab = self.lcr & 0x80
        if off == 0x00:
            if dlab:
                return self.dll
            b = 0
            if self.rx_fifo:
                b = self.rx_fifo.pop(0)[0]
                self._line()
            return b
        if off == 0x04:
            return self.dlm if dlab else self.ier
        if off == 0x08:
            iid = self._iid()
            if iid == 0x02:
                self.thre_int = False
                self._line()
            return iid | (0xC0 if self.fcr & 1 else 0)
        if off == 0x0C:
            return self.lcr
        if off == 0x14:
            v = 0
            if self.rx_fifo:
                v |= 1 | self.rx_fifo[0][1]
            if self.oe:
                v |= 2
            if not self.tx_fifo:
                v |= 0x20
                if not self.tsr_busy:
                    v |= 0x40
            if any(e for _, e in self.rx_fifo):
                v |= 0x80
            self.oe = False
            self._line()
            return v
        if off == 0x1C:
            return self.scr
        if off == 0x28:
            return self.fdr
        return None

    def write(self, off: int, size: int, value: int) -> None:
        off &= ~3
        value &= 0xFF if off != 0x04 else (1 << 10) - 1
        dlab = self.lcr & 0x80
        if not self.sim.sc.powered(self.pconp_bit):
            self.sim.warn(f"{self.name} register {off:#x} written while the UART is not powered (PCONP)")
            return
        if off == 0x00:
            if dlab:
                self.dll = value
                return
            if not self.fcr & 1:
                self.sim.warn(f"{self.name}: THR written with the FIFOs off (UM10360: FCR[0] must be 1)")
            self.thre_int = False
            self._thre_at = math.inf
            if len(self.tx_fifo) >= 16:
                self.tx_overflows += 1
                self.sim.warn(f"{self.name}: THR written with the TX FIFO full: byte {value:#04x} lost")
            else:
                self.tx_fifo.append(value)
                if len(self.tx_fifo) >= 2:
                    self._held_two = True
                if not self.tsr_busy:
                    self._start_tx(self.sim.now_s())
        elif off == 0x04:
            if dlab:
                self.dlm = value & 0xFF
            else:
                self.ier = value & 0x307
        elif off == 0x08:
            self.fcr = value
            if value & 2:
                self.rx_fifo.clear()
            if value & 4:
                self.tx_fifo.clear()
        elif off == 0x0C:
            self.lcr = value
        elif off == 0x1C:
            self.scr = value
        elif off == 0x28:
            mul, divadd = value >> 4 & 0xF, value & 0xF
            if divadd and (mul < 1 or divadd >= mul):
                self.sim.warn(f"{self.name}.FDR = {value:#04x}: DIVADDVAL must be below MULVAL (UM10360)")
            if divadd and self.divisor() < 3:
                self.sim.warn(f"{self.name}.FDR = {value:#04x} with DL < 3 (UM10360: DL >= 3 with the "
                              f"fractional divider)")
            self.fdr = value
        else:
            return
        self._line()
        self.reschedule()


# ------------------------------------------------------------------------------------------
# DAC, ADC, DWT, NVIC/SCB
# ------------------------------------------------------------------------------------------
class Dac(Peripheral):
    """The DAC (UM10360 ch. 30): every DACR write logged in :attr:`writes`."""

    def __init__(self, sim: "Lpc1768Sim") -> None:
        super().__init__(sim, "DAC", REGISTERS["DAC"])
        self.dacr = 0
        self.writes: list[DacWrite] = []

    def read(self, off: int) -> int | None:
        return self.dacr if off == 0 else None

    def write(self, off: int, size: int, value: int) -> None:
        if off & ~3 == 0:
            self.dacr = _merge(self.dacr, off, size, value) & 0x1FFC0
            sim = self.sim
            self.writes.append(DacWrite(sim.now_s(), sim.cycles, self.dacr, self.dacr >> 6 & _DAC_CODE_MASK,
                                        self.dacr >> 16 & 1, sim.active[-1] if sim.active else -1))

    @property
    def code(self) -> int:
        """The 10-bit code DACR holds (VALUE, bits 15:6)."""
        return self.dacr >> 6 & _DAC_CODE_MASK


class Adc(Peripheral):
    """The ADC as far as the port reads it: ADDR0 in burst mode returns DONE and
    :attr:`SimConfig.adc0_counts` (the conversion itself is not modelled)."""

    def __init__(self, sim: "Lpc1768Sim") -> None:
        super().__init__(sim, "ADC", REGISTERS["ADC"])
        self.adcr = 0

    def read(self, off: int) -> int | None:
        if off == 0x00:
            return self.adcr
        if off == 0x10:
            running = self.sim.sc.powered(12) and self.adcr & (1 << 21) and self.adcr & (1 << 16) and self.adcr & 1
            return (1 << 31 | (self.sim.config.adc0_counts & _ADC_RESULT_MASK) << 4) if running else 0
        return None

    def write(self, off: int, size: int, value: int) -> None:
        if off & ~3 == 0:
            self.adcr = _merge(self.adcr, off, size, value)


class Dwt(Peripheral):
    """DWT CTRL and CYCCNT: CYCCNT counts core clock cycles (not the cycles slept in ``wfi``)
    while CTRL.CYCCNTENA and DEMCR.TRCENA are set."""

    def __init__(self, sim: "Lpc1768Sim") -> None:
        super().__init__(sim, "DWT", 0xE0001000)
        self.ctrl = 0x40000000
        self._val = 0
        self._at = 0

    def running(self) -> bool:
        """CTRL.CYCCNTENA and DEMCR.TRCENA are set."""
        return bool(self.ctrl & 1) and bool(self.sim.nvic.demcr >> 24 & 1)

    def cyccnt(self) -> int:
        """CYCCNT now (core cycles, 32 bits). Example: ``(sim.dwt.cyccnt() - c0) & 0xFFFFFFFF``."""
        if self.running():
            return (self._val + self.sim.cpu_cycles - self._at) & 0xFFFFFFFF
        return self._val

    def capture(self) -> None:
        """Freeze the count before CTRL, CYCCNT or DEMCR change."""
        self._val = self.cyccnt()
        self._at = self.sim.cpu_cycles

    def read(self, off: int) -> int | None:
        if off == 0x000:
            return self.ctrl
        if off == 0x004:
            return self.cyccnt()
        return None

    def write(self, off: int, size: int, value: int) -> None:
        off4 = off & ~3
        if off4 == 0x000:
            self.capture()
            self.ctrl = _merge(self.ctrl, off, size, value)
        elif off4 == 0x004:
            self._val = _merge(self.cyccnt(), off, size, value)
            self._at = self.sim.cpu_cycles


class Nvic(Peripheral):
    """The system control space page 0xE000E000: NVIC (35 interrupts, 5 priority bits), SCB
    (ICSR, VTOR, AIRCR, SCR, CCR, SHPR, DEMCR) and SysTick (plain, not modelled)."""

    def __init__(self, sim: "Lpc1768Sim") -> None:
        super().__init__(sim, "NVIC/SCB", 0xE000E000)
        self.enabled = self.pending = self.active = self.lines = 0
        self.cand = 0                      #: pending and enabled
        self.prio = [0] * NUM_IRQS
        self.vtor = 0
        self.prigroup = 0
        self.scr = 0
        self.ccr = 0x200                   # STKALIGN
        self.demcr = 0
        self.shpr = [0] * 12
        self.shcsr = 0                     #: SHCSR (MEMFAULTENA bit 16)
        self.cfsr = 0                      #: CFSR (the MMFSR byte: IACCVIOL, DACCVIOL, MSTKERR, MMARVALID)
        self.hfsr = 0                      #: HFSR (FORCED bit 30)
        self.mmfar = 0                     #: MMFAR
        self.mpu_ctrl = 0                  #: MPU_CTRL (ENABLE bit 0, PRIVDEFENA bit 2)
        self.mpu_rnr = 0
        self.mpu_rbar = [0] * MPU_REGIONS  #: each region's base (RBAR ADDR bits)
        self.mpu_rasr = [0] * MPU_REGIONS

    def _update(self) -> None:
        self.cand = self.pending & self.enabled

    def set_line(self, irq: int, level: bool) -> None:
        """A peripheral's interrupt line: pending latched while asserted (and on a new assertion
        of an active interrupt)."""
        bit = 1 << irq
        was = self.lines & bit
        if level:
            self.lines |= bit
            if not self.active & bit or not was:
                self.pending |= bit
        else:
            self.lines &= ~bit
        self._update()

    def exc_prio(self, irq: int) -> int:
        """The priority byte of exception ``16 + irq``: an interrupt's IPR byte, a configurable
        system exception's SHPR byte (MemManage, BusFault, UsageFault, ...), HardFault -1."""
        if irq >= 0:
            return self.prio[irq]
        if irq == EXC_HARDFAULT:
            return -1
        return self.shpr[16 + irq - 4]

    def group(self, prio: int) -> int:
        """The group (preemption) priority of a priority byte under AIRCR.PRIGROUP. Example: with
        PRIGROUP 0, ``sim.nvic.group(0x10) == 0x10``."""
        if prio < 0:                               # HardFault's fixed priority
            return prio
        return prio & (0xFF << (self.prigroup + 1)) & 0xFF

    def best(self) -> int:
        """The pending enabled interrupt to take first: best group priority, then number."""
        c, best, key = self.cand, -1, None
        irq = 0
        while c:
            if c & 1:
                k = (self.group(self.prio[irq]), self.prio[irq], irq)
                if key is None or k < key:
                    best, key = irq, k
            c >>= 1
            irq += 1
        return best

    def read(self, off: int) -> int | None:
        if 0x100 <= off < 0x108 or 0x180 <= off < 0x188:
            return self.enabled >> (32 * ((off & 7) // 4)) & 0xFFFFFFFF
        if 0x200 <= off < 0x208 or 0x280 <= off < 0x288:
            return self.pending >> (32 * ((off & 7) // 4)) & 0xFFFFFFFF
        if 0x300 <= off < 0x308:
            return self.active >> (32 * ((off & 7) // 4)) & 0xFFFFFFFF
        if 0x400 <= off < 0x400 + 36:
            i = off - 0x400
            return sum((self.prio[i + k] if i + k < NUM_IRQS else 0) << (8 * k) for k in range(4))
        if off == 0xD00:
            return 0x412FC230                        # Cortex-M3 r2p0
        if off == 0xD04:
            sim = self.sim
            v = (16 + sim.active[-1]) if sim.active else 0
            if self.cand:
                v |= (16 + self.best()) << 12 | 1 << 22
            return v
        if off == 0xD08:
            return self.vtor
        if off == 0xD0C:
            return 0xFA050000 | self.prigroup << 8
        if off == 0xD10:
            return self.scr
        if off == 0xD14:
            return self.ccr
        if 0xD18 <= off < 0xD24:
            i = off - 0xD18
            return sum(self.shpr[i + k] << (8 * k) for k in range(4))
        if off == 0xD24:
            v = self.shcsr & ~1
            if EXC_MEMMANAGE in self.sim.active:
                v |= 1                               # MEMFAULTACT
            return v
        if off == 0xD28:
            return self.cfsr
        if off == 0xD2C:
            return self.hfsr
        if off == 0xD34:
            return self.mmfar
        if off == 0xD90:
            return MPU_REGIONS << 8                 # MPU_TYPE: DREGION, unified
        if off == 0xD94:
            return self.mpu_ctrl
        if off == 0xD98:
            return self.mpu_rnr
        if off == 0xD9C:
            return self.mpu_rbar[self.mpu_rnr] | self.mpu_rnr
        if off == 0xDA0:
            return self.mpu_rasr[self.mpu_rnr]
        if off == 0xDFC:
            return self.demcr
        return None

    def write(self, off: int, size: int, value: int) -> None:
        sim = self.sim
        off4 = off & ~3
        word = 32 * ((off4 & 7) // 4)
        if 0x100 <= off4 < 0x108:
            self.enabled |= (value & 0xFFFFFFFF) << word
        elif 0x180 <= off4 < 0x188:
            self.enabled &= ~((value & 0xFFFFFFFF) << word)
        elif 0x200 <= off4 < 0x208:
            self.pending |= (value & 0xFFFFFFFF) << word
        elif 0x280 <= off4 < 0x288:
            self.pending &= ~((value & 0xFFFFFFFF) << word)
        elif 0x400 <= off4 < 0x400 + 36:
            for k in range(size):
                i = off - 0x400 + k
                if i < NUM_IRQS:
                    self.prio[i] = (value >> (8 * k)) & _PRIO_BITS_MASK
        elif off4 == 0xF00:
            if (value & 0x1FF) < NUM_IRQS:
                self.pending |= 1 << (value & 0x1FF)
        elif off4 == 0xD04:
            if value & 0xFE000000 or value & (1 << 31):
                sim.warn(f"ICSR = {value:#x}: NMI/PendSV/SysTick pending bits are not modelled")
        elif off4 == 0xD08:
            self.vtor = value & 0x3FFFFF80
        elif off4 == 0xD0C:
            if value >> 16 == 0x05FA:
                self.prigroup = value >> 8 & 7
                if value & 4:
                    sim.fault("AIRCR.SYSRESETREQ: the image asked for a system reset")
        elif off4 == 0xD10:
            self.scr = value
            if value & 4:
                sim.warn("SCR.SLEEPDEEP set: deep sleep is not modelled (wfi sleeps)")
        elif off4 == 0xD14:
            self.ccr = value
        elif 0xD18 <= off4 < 0xD24:
            for k in range(size):
                self.shpr[off - 0xD18 + k] = (value >> (8 * k)) & _PRIO_BITS_MASK
        elif off4 == 0xD24:
            self.shcsr = _merge(self.shcsr, off, size, value) & 0x70000
        elif off4 == 0xD28:
            self.cfsr &= ~_merge(0, off, size, value)  # write 1 to clear
        elif off4 == 0xD2C:
            self.hfsr &= ~_merge(0, off, size, value)
        elif off4 == 0xD34:
            self.mmfar = _merge(self.mmfar, off, size, value)
        elif off4 in (0xD94, 0xD98, 0xD9C, 0xDA0):
            if size != 4:
                sim.warn(f"MPU register {0xE000E000 + off4:#x} written with {size} bytes: not modelled")
            if off4 == 0xD94:
                self.mpu_ctrl = value & 7
            elif off4 == 0xD98:
                self.mpu_rnr = value & (MPU_REGIONS - 1)
            elif off4 == 0xD9C:
                if value & 0x10:                    # VALID: REGION selects the region (and RNR)
                    self.mpu_rnr = value & (MPU_REGIONS - 1)
                self.mpu_rbar[self.mpu_rnr] = value & ~0x1F & 0xFFFFFFFF
            else:
                self.mpu_rasr[self.mpu_rnr] = value & 0xFFFFFFFF
            sim.mpu_changed()
        elif off4 == 0xDFC:
            sim.dwt.capture()
            self.demcr = _merge(self.demcr, off, size, value)
        elif off4 == 0x010:
            if value & 1:
                sim.warn("SysTick enabled: SysTick is not modelled")
        self._update()


# ------------------------------------------------------------------------------------------
# The machine
# ------------------------------------------------------------------------------------------
_FLASH = (0x00000000, 512 * 1024)
_SRAM = (0x10000000, 32 * 1024)
_BOOT_ROM = (0x1FFF0000, 8 * 1024)
_AHB_SRAM = (0x2007C000, 32 * 1024)
_GPIO = (0x2009C000, 16 * 1024)
_APB = (0x40000000, 1024 * 1024)
_AHB_PERIPH = (0x50000000, 2 * 1024 * 1024)
_PPB = (0xE0000000, 1024 * 1024)


class Lpc1768Sim:
    """The LPC1768 image running from reset (see the module's docstring for what is modelled).

    ``elf``: the image; ``config``: :class:`SimConfig`. Time: :meth:`now_s`, :attr:`cycles` (CCLK
    cycles since reset), :attr:`cpu_cycles` (those the core was clocked: not asleep),
    :attr:`cclk_hz`. Run with :meth:`run_for_s` / :meth:`run_until_s`. Peripherals:
    :attr:`sc`, :attr:`timer0`, :attr:`timer1`, :attr:`uart0`, :attr:`uart1`, :attr:`dac`,
    :attr:`pwm1`, :attr:`nvic`, :attr:`dwt`. Logs: :attr:`exceptions` (with
    ``trace_exceptions``), :attr:`iap_calls`, :attr:`warnings`, :attr:`irq_counts`.
    """

    def __init__(self, elf: str | Path, config: SimConfig | None = None) -> None:
        self.config = config or SimConfig()
        self.image = read_elf(elf)
        self.symbols = self.image.symbols
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB, cpu=UC_CPU_ARM_CORTEX_M3)
        self.warnings: list[str] = []
        self.exceptions: list[ExceptionEvent] = []
        self.iap_calls: list[IapCall] = []
        self.irq_counts: dict[int, int] = {}
        self.active: list[int] = []           #: the active interrupts, innermost last
        self.cycles = 0
        self.cpu_cycles = 0
        self.sleep_cycles = 0
        self.instructions = 0
        self.wfi_count = 0
        self.sleeping = False
        self.cclk_hz = float(IRC_HZ)
        self._seg_c0 = 0
        self._seg_t0 = 0.0
        self._seg_id = 0
        self._target_s = 0.0
        self._stop_at = 0
        self._next_event = NEVER
        self._mark = 0
        self._prev_end = -1
        self._prev_extra = 0
        self._stop_reason: str | None = None
        self._error: str | None = None
        self._bcost: dict[int, tuple[int, int, int, int, int]] = {}
        self._md = Cs(CS_ARCH_ARM, CS_MODE_THUMB | CS_MODE_MCLASS)
        self._map_memory()
        self.sc = SystemControl(self)
        self.timer0 = Timer(self, "TIMER0", REGISTERS["TIMER0"], IRQ_TIMER0, 1, 2)
        self.timer1 = Timer(self, "TIMER1", REGISTERS["TIMER1"], IRQ_TIMER1, 2, 4)
        self.uart0 = Uart(self, "UART0", REGISTERS["UART0"], IRQ_UART0, 3, 6)
        self.uart1 = Uart(self, "UART1", REGISTERS["UART1"], IRQ_UART1, 4, 8)
        self.pwm1 = Pwm1(self)
        self.dac = Dac(self)
        self.adc = Adc(self)
        self.nvic = Nvic(self)
        self.dwt = Dwt(self)
        self._timed: list[Peripheral] = [self.timer0, self.timer1, self.uart0, self.uart1, self.pwm1]
        for p in (self.sc, self.timer0, self.timer1, self.uart0, self.uart1, self.pwm1, self.dac,
                  self.adc, self.nvic, self.dwt):
            self.uc.hook_add(UC_HOOK_MEM_READ, self._on_read, p, p.base, p.base + _PAGE_MASK)
            self.uc.hook_add(UC_HOOK_MEM_WRITE, self._on_write, p, p.base, p.base + _PAGE_MASK)
        self._load()
        self.uc.hook_add(UC_HOOK_BLOCK, self._on_block)
        self.uc.hook_add(UC_HOOK_INTR, self._on_intr)
        self.uc.hook_add(UC_HOOK_MEM_UNMAPPED, self._on_unmapped)
        self._mpu_regions: list[tuple[int, int, int, int]] = []
        self._mpu_hooks: list[int] = []
        self._mpu_fault: tuple[int, int, int] | None = None
        self.default_handler_entries = 0
        self._special = {IAP_ENTRY}
        self._default_handler = -1
        if "Default_Handler" in self.symbols:
            self._default_handler = self.symbols["Default_Handler"][0] & ~1
            self._special.add(self._default_handler)
        self._reset()

    # --- set-up --------------------------------------------------------------------------------
    def _map_memory(self) -> None:
        fill = self.config.ram_fill
        for base, size in (_FLASH, _SRAM, _BOOT_ROM, _AHB_SRAM, _GPIO, _APB, _AHB_PERIPH, _PPB):
            self.uc.mem_map(base, size)
        if fill is not None:
            for base, size in (_SRAM, _AHB_SRAM):
                self.uc.mem_write(base, bytes([fill & 0xFF]) * size)
        self.uc.mem_write(IAP_ENTRY, b"\x70\x47")          # bx lr; the work is in the block hook

    def _load(self) -> None:
        for paddr, _vaddr, data in self.image.segments:
            try:
                self.uc.mem_write(paddr, data)
            except UcError as exc:
                raise EmulationError(f"segment at {paddr:#010x} ({len(data)} bytes) outside the "
                                     f"LPC1768's memory") from exc
        words = struct.unpack("<8I", bytes(self.uc.mem_read(0, 32)))
        if sum(words) & 0xFFFFFFFF:
            raise EmulationError(f"{self.image.path.name}: vector words 0..7 sum to "
                                 f"{sum(words) & 0xFFFFFFFF:#x}, not 0: the boot ROM would not start "
                                 f"it (mbed_checksum.py writes word 7)")

    def _reset(self) -> None:
        sp, pc = struct.unpack("<2I", bytes(self.uc.mem_read(0, 8)))
        self.uc.reg_write(UC_ARM_REG_SP, sp)
        self.uc.reg_write(UC_ARM_REG_LR, 0xFFFFFFFF)
        self.uc.reg_write(UC_ARM_REG_XPSR, 0x01000000)
        self._pc = pc & ~1
        if self.config.warm_start:
            sc = self.sc
            sc.scs, sc.osc_on_at, sc.clksrcsel = 0x20, 0.0, 1
            sc.pll_cfg = sc.cfg_written = 11
            sc.pll_con = sc.con_written = 3
            sc.connected, sc.pll_lock_at, sc.cclkcfg = True, 0.0, 2
            sc.flashcfg = 0x403A
            self.cclk_hz = sc.cclk_hz()
        if not pc & 1:
            raise EmulationError(f"reset vector {pc:#010x} without the Thumb bit: the core would fault")
        for p in self._timed:
            p.reschedule()

    # --- time ----------------------------------------------------------------------------------
    def now_s(self) -> float:
        """Emulated time since reset (s). Example: ``sim.run_for_s(0.01); sim.now_s()`` -> 0.01."""
        return self._seg_t0 + (self.cycles - self._seg_c0) / self.cclk_hz

    def time_at(self, cycle: int) -> float:
        """The time (s) of CCLK cycle ``cycle`` at the present clock. Example: the DAC write ``w``
        at ``sim.time_at(w.cycles)`` = ``w.t_s``."""
        return self._seg_t0 + (cycle - self._seg_c0) / self.cclk_hz

    def cycles_at(self, t_s: float) -> int:
        """The first CCLK cycle at or after ``t_s`` (s) at the present clock. Example: at 96 MHz
        ``sim.cycles_at(sim.now_s() + 0.005) - sim.cycles`` = 480000."""
        if t_s == math.inf:
            return NEVER
        return self._seg_c0 + max(0, math.ceil((t_s - self._seg_t0) * self.cclk_hz - 1e-6))

    def clock_change(self, apply: Callable[[], None]) -> None:
        """Run ``apply`` (an SC register's effect) with every counter brought up to now under
        the old clocks first, then start a new clock segment and reschedule the events."""
        self.run_events()
        for p in self._timed:
            p.sync(self.cycles)
        t = self.now_s()
        apply()
        cclk = self.sc.cclk_hz()
        if cclk <= 0:
            self.fault("CCLK stopped: its source (CLKSRCSEL / PLL0) is not running")
            cclk = self.cclk_hz
        if cclk != self.cclk_hz:
            self._seg_t0, self._seg_c0 = t, self.cycles
            self.cclk_hz = cclk
            self._seg_id += 1
            self.sc._check_flash()
        self._stop_at = self.cycles_at(self._target_s)
        for p in self._timed:
            p.reschedule()

    def events_changed(self) -> None:
        """A peripheral's next event moved: recompute the next mark."""
        self._next_event = min(p.next_cycle for p in self._timed)
        self._mark = min(self._next_event, self._stop_at)

    def run_events(self) -> None:
        """Handle every peripheral event due at or before the present cycle, in time order."""
        same = 0
        last: tuple[Peripheral, int] | None = None
        while True:
            p = min(self._timed, key=lambda q: q.next_cycle)
            if p.next_cycle > self.cycles:
                break
            if last == (p, p.next_cycle):
                same += 1
                if same > 1000:
                    raise EmulationError(f"{p.name}: its event at cycle {p.next_cycle} does not go away "
                                         f"(an emulator bug)")
            last = (p, p.next_cycle)
            p.fire(p.next_cycle)
        self.events_changed()

    # --- messages --------------------------------------------------------------------------------
    def warn(self, message: str) -> None:
        """Record something the silicon would not like (kept in :attr:`warnings`, once each)."""
        text = f"{self.now_s() * 1e3:.3f} ms: {message}"
        if not any(w.endswith(message) for w in self.warnings):
            self.warnings.append(text)

    def fault(self, message: str) -> None:
        """Stop the run with an EmulationError naming ``message``."""
        if self._error is None:
            self._error = f"{message} (at {self.now_s() * 1e3:.3f} ms, pc {self.uc.reg_read(UC_ARM_REG_PC):#010x})"
        self.uc.emu_stop()

    # --- hooks -----------------------------------------------------------------------------------
    def _on_read(self, uc: Uc, access: int, address: int, size: int, value: int,
                 p: Peripheral) -> None:
        if self.cycles >= self._next_event:
            self.run_events()
        v = p.read(address & 0xFFC)
        if v is not None:
            uc.mem_write(address & ~3, struct.pack("<I", v & 0xFFFFFFFF))

    def _on_write(self, uc: Uc, access: int, address: int, size: int, value: int,
                  p: Peripheral) -> None:
        if self.cycles >= self._next_event:
            self.run_events()
        p.write(address & _PAGE_MASK, size, value)

    def _cost_block(self, addr: int, size: int) -> tuple[int, int, int, int, int]:
        code = bytes(self.uc.mem_read(addr, size))
        base = extra = n = 0
        last = None
        for insn in self._md.disasm(code, addr):
            nt = cm3_cycles.insn_cycles(insn.mnemonic, insn.op_str, taken=False)
            base += nt
            n += 1
            last = (nt, cm3_cycles.insn_cycles(insn.mnemonic, insn.op_str, taken=True))
        if last is None:
            raise EmulationError(f"cannot decode the block at {addr:#010x}: {code.hex()}")
        extra = last[1] - last[0]
        entry = (size, base, extra, addr + size, n)
        self._bcost[addr] = entry
        return entry

    def _on_block(self, uc: Uc, addr: int, size: int, _user: Any) -> None:
        # The hot path: one call per executed basic block.
        cycles = self.cycles
        if addr != self._prev_end:
            x = self._prev_extra
            cycles += x
            self.cpu_cycles += x
            self.cycles = cycles
        if cycles >= self._mark:
            if cycles >= self._next_event:
                self.run_events()
            if self.cycles >= self._stop_at:
                self._prev_end, self._prev_extra = addr, 0
                self._stop_reason = "time"
                uc.emu_stop()
                return
        if self.nvic.cand and self._try_take(addr):
            return
        e = self._bcost.get(addr)
        if e is None or e[0] != size:
            e = self._cost_block(addr, size)
        _size, b, self._prev_extra, self._prev_end, n = e
        self.cycles += b
        self.cpu_cycles += b
        self.instructions += n
        if addr in self._special:
            self._special_block(addr)

    def _special_block(self, addr: int) -> None:
        if addr == IAP_ENTRY:
            self._iap()
        elif addr == self._default_handler:
            self.default_handler_entries += 1
            if self.config.stop_at_default_handler:
                which = f"exception {16 + self.active[-1]}" if self.active else "a fault or an unhandled exception"
                self.fault(f"Default_Handler entered ({which}): the image stops with the DAC at zero speed")

    def _iap(self) -> None:
        from hil.timing import emulate_iap

        uc = self.uc
        cmd_p, res_p = uc.reg_read(UC_ARM_REG_R0), uc.reg_read(UC_ARM_REG_R1)
        words = struct.unpack("<5I", bytes(uc.mem_read(cmd_p, 20)))
        cmd, status = emulate_iap(uc, cmd_p, res_p)
        if cmd == 52 and status == 0:
            dt = IAP_ERASE_S * (words[2] - words[1] + 1)
        elif cmd == 51 and status == 0:
            dt = IAP_PAGE_S * words[3] / 256
        else:
            dt = IAP_OTHER_S
        self.iap_calls.append(IapCall(self.now_s(), words, status, dt))
        c = int(round(dt * self.cclk_hz))
        self.cycles += c
        self.cpu_cycles += c

    def _exec_priority(self, ignore_primask: bool = False) -> int:
        nv = self.nvic
        p = min((nv.group(nv.exc_prio(i)) for i in self.active), default=256)
        if not ignore_primask and self.uc.reg_read(UC_ARM_REG_PRIMASK) & 1:
            return 0
        bp = self.uc.reg_read(UC_ARM_REG_BASEPRI) & 0xFF
        if bp:
            p = min(p, nv.group(bp))
        return p

    def _try_take(self, addr: int) -> bool:
        nv = self.nvic
        irq = nv.best()
        p = nv.group(nv.prio[irq])
        if self.active and p >= min(nv.group(nv.exc_prio(i)) for i in self.active):
            return False
        if p >= self._exec_priority():
            return False
        xpsr = self.uc.reg_read(UC_ARM_REG_XPSR)
        if xpsr & 0x0600FC00:                 # inside an IT block: at the block's end
            return False
        self._enter(irq, addr, xpsr)
        return True

    def _vector(self, irq: int) -> int:
        addr = self.nvic.vtor + 4 * (16 + irq)
        vec = struct.unpack("<I", bytes(self.uc.mem_read(addr, 4)))[0]
        if not vec & 1:
            self.fault(f"vector of interrupt {irq} at {addr:#010x} is {vec:#010x} without the Thumb "
                       f"bit: the core would take a UsageFault")
        return vec

    def _enter(self, irq: int, ret_addr: int, xpsr: int) -> None:
        uc = self.uc
        if uc.reg_read(UC_ARM_REG_CONTROL) & 2:
            self.fault("exception entry from the process stack (PSP) is not modelled")
            return
        sp = uc.reg_read(UC_ARM_REG_SP)
        align = 4 if (self.nvic.ccr & 0x200) and sp & 4 else 0
        frame_sp = (sp - 32 - align) & 0xFFFFFFFF
        if not (_SRAM[0] <= frame_sp and frame_sp + 32 <= _SRAM[0] + _SRAM[1]
                or _AHB_SRAM[0] <= frame_sp and frame_sp + 32 <= _AHB_SRAM[0] + _AHB_SRAM[1]):
            self.fault(f"exception frame at {frame_sp:#010x} outside RAM (stack overflow?)")
            return
        ipsr = 16 + self.active[-1] if self.active else 0
        regs = [uc.reg_read(r) for r in (UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3,
                                         UC_ARM_REG_R12, UC_ARM_REG_LR)]
        frame = tuple(regs + [ret_addr & ~1, (xpsr & ~_XPSR_LOW) | ipsr | (0x200 if align else 0)])
        if self._mpu_denies(frame_sp, 32, write=True):
            # A stacking fault (MSTKERR): no frame is written, SP moves as if it were; the
            # exception being entered stays pending and MemManage (or HardFault) is taken instead,
            # or, when that fault handler is the one being entered, it is entered all the same.
            self.nvic.cfsr |= MMFSR_MSTKERR
            if irq not in (EXC_MEMMANAGE, EXC_HARDFAULT):
                target = self._fault_target()
                if target is None:
                    return
                irq = target
        else:
            uc.mem_write(frame_sp, struct.pack("<8I", *frame))
        uc.reg_write(UC_ARM_REG_SP, frame_sp)
        exc_return = 0xFFFFFFF1 if self.active else 0xFFFFFFF9
        uc.reg_write(UC_ARM_REG_LR, exc_return)
        self._activate(irq)
        uc.reg_write(UC_ARM_REG_PC, self._vector(irq))
        self.cycles += _EXC_ENTRY
        self.cpu_cycles += _EXC_ENTRY
        self._prev_end, self._prev_extra = -1, 0
        if self.config.trace_exceptions:
            self.exceptions.append(ExceptionEvent("entry", irq, self.cycles, self.now_s(), frame_sp,
                                                  frame, exc_return))

    def _activate(self, irq: int) -> None:
        nv = self.nvic
        if irq >= 0:                    # a system exception has no NVIC bits
            nv.pending &= ~(1 << irq)
            nv.active |= 1 << irq
            nv._update()
        self.active.append(irq)
        self.irq_counts[irq] = self.irq_counts.get(irq, 0) + 1

    def _on_intr(self, uc: Uc, intno: int, _user: Any) -> None:
        pc = uc.reg_read(UC_ARM_REG_PC)
        if intno == 3 and pc >= 0xFFFFFFE0:
            self._exc_return(pc | 1)
            return
        names = {1: "undefined instruction", 2: "SVC", 3: "prefetch abort", 4: "data abort", 7: "BKPT"}
        self.fault(f"CPU exception {intno} ({names.get(intno, '?')}) at pc {pc:#010x}: the chip would "
                   f"take a fault (Default_Handler)")

    def _exc_return(self, exc_return: int) -> None:
        uc = self.uc
        x = self._prev_extra                       # the branch to EXC_RETURN was taken
        self.cycles += x
        self.cpu_cycles += x
        if not self.active:
            self.fault(f"branch to EXC_RETURN {exc_return:#010x} in thread mode")
            return
        if exc_return not in (0xFFFFFFF9, 0xFFFFFFF1) or (exc_return == 0xFFFFFFF9) != (len(self.active) == 1):
            self.fault(f"EXC_RETURN {exc_return:#010x} does not match the {len(self.active)} active "
                       f"exception(s) (process stack returns are not modelled)")
            return
        nv = self.nvic
        irq = self.active.pop()
        if irq >= 0:
            bit = 1 << irq
            nv.active &= ~bit
            if nv.lines & bit:
                nv.pending |= bit
            nv._update()
        if self.config.trace_exceptions:
            self.exceptions.append(ExceptionEvent("exit", irq, self.cycles, self.now_s(),
                                                  uc.reg_read(UC_ARM_REG_SP), (), exc_return))
        if nv.cand:
            nxt = nv.best()
            if nv.group(nv.prio[nxt]) < self._exec_priority():
                self._activate(nxt)
                uc.reg_write(UC_ARM_REG_LR, exc_return)     # the handler's LR is EXC_RETURN again
                uc.reg_write(UC_ARM_REG_PC, self._vector(nxt))
                self.cycles += _TAIL_CHAIN
                self.cpu_cycles += _TAIL_CHAIN
                self._prev_end, self._prev_extra = -1, 0
                if self.config.trace_exceptions:
                    self.exceptions.append(ExceptionEvent("tail", nxt, self.cycles, self.now_s(),
                                                          uc.reg_read(UC_ARM_REG_SP), (), exc_return))
                return
        sp = uc.reg_read(UC_ARM_REG_SP)
        w = struct.unpack("<8I", bytes(uc.mem_read(sp, 32)))
        for reg, v in zip((UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3,
                           UC_ARM_REG_R12, UC_ARM_REG_LR), w[:6]):
            uc.reg_write(reg, v)
        if not w[7] >> 24 & 1:
            self.fault(f"stacked xPSR {w[7]:#010x} without the T bit: the core would fault")
            return
        uc.reg_write(UC_ARM_REG_XPSR, w[7] & ~_XPSR_LOW)
        uc.reg_write(UC_ARM_REG_SP, sp + 32 + (4 if w[7] & 0x200 else 0))
        uc.reg_write(UC_ARM_REG_PC, w[6] | 1)
        self.cycles += _EXC_EXIT
        self.cpu_cycles += _EXC_EXIT
        self._prev_end, self._prev_extra = -1, 0

    def _on_unmapped(self, uc: Uc, access: int, address: int, size: int, value: int,
                     _user: Any) -> bool:
        self.fault(f"access to unmapped address {address:#010x} (size {size})")
        return False

    # --- the MPU -------------------------------------------------------------------------------
    def mpu_changed(self) -> None:
        """The MPU's registers changed: recompute the regions a privileged access may not touch
        and hook exactly those addresses (a hook costs nothing elsewhere)."""
        nv = self.nvic
        for h in self._mpu_hooks:
            self.uc.hook_del(h)
        self._mpu_hooks = []
        self._mpu_regions = []
        if not nv.mpu_ctrl & 1:
            return
        if not nv.mpu_ctrl & 4:
            self.warn("MPU enabled without PRIVDEFENA: the background region is not modelled "
                      "(privileged code keeps the default map)")
        for n in range(MPU_REGIONS):
            rasr = nv.mpu_rasr[n]
            if not rasr & 1:
                continue
            size = 1 << (((rasr >> 1) & 0x1F) + 1)
            base = nv.mpu_rbar[n]
            if size < 32:
                self.warn(f"MPU region {n}: SIZE below 32 bytes is unpredictable")
                continue
            if base & (size - 1):
                self.warn(f"MPU region {n}: base {base:#010x} not aligned to its {size} bytes")
            if (rasr >> 8) & 0xFF:
                self.warn(f"MPU region {n}: subregion disable bits are not modelled")
            ap = (rasr >> 24) & 7
            self._mpu_regions.append((n, base & ~(size - 1), size, ap))
        for _n, base, size, ap in self._mpu_regions:
            if ap in (1, 2, 3):                     # privileged read/write: nothing to hook
                continue
            kinds = UC_HOOK_MEM_WRITE if ap in (5, 6, 7) else UC_HOOK_MEM_READ | UC_HOOK_MEM_WRITE
            self._mpu_hooks.append(self.uc.hook_add(kinds, self._on_mpu, None, base, base + size - 1))

    def _mpu_denies(self, addr: int, size: int, *, write: bool) -> bool:
        """Whether the MPU denies a privileged access of ``size`` bytes at ``addr``: the region
        of the highest number that holds a byte decides (AP 000 and the reserved 100: no access;
        101, 110, 111: read-only; 001..011: read/write); outside every region the default map.
        Every exception entry asks (its frame): with no region that denies anything (no hook
        installed) the answer is at once no."""
        if not self._mpu_hooks:
            return False
        for b in range(addr, addr + size):
            for _n, base, rsize, ap in reversed(self._mpu_regions):
                if base <= b < base + rsize:
                    if ap in (0, 4) or (write and ap in (5, 6, 7)):
                        return True
                    break
        return False

    def _on_mpu(self, uc: Uc, access: int, address: int, size: int, value: int, _user: Any) -> None:
        write = access == UC_MEM_WRITE
        if self._mpu_fault is None and self._mpu_denies(address, size, write=write):
            # PC and SP as the faulting instruction found them (a push writes SP back after its
            # stores): the fault abandons the instruction
            self._mpu_fault = (address, uc.reg_read(UC_ARM_REG_PC), uc.reg_read(UC_ARM_REG_SP))
            self._stop_reason = "mpu"
            uc.emu_stop()

    def _fault_target(self) -> int | None:
        """The fault handler a MemManage fault goes to now: MemManage when SHCSR.MEMFAULTENA is
        set, it is not active and its priority beats the execution priority; else HardFault
        (HFSR.FORCED), or lockup (a fault in the HardFault handler: the run stops)."""
        nv = self.nvic
        if (nv.shcsr & (1 << 16) and EXC_MEMMANAGE not in self.active
                and nv.group(nv.exc_prio(EXC_MEMMANAGE)) < self._exec_priority()):
            return EXC_MEMMANAGE
        if EXC_HARDFAULT in self.active:
            self.fault("a fault in the HardFault handler: the core locks up")
            return None
        nv.hfsr |= HFSR_FORCED
        return EXC_HARDFAULT

    def _take_mpu_fault(self) -> None:
        """The data access the MPU denied: DACCVIOL and MMFAR, then the fault's handler with the
        faulting instruction as the return address and SP as that instruction found it. The run
        stopped at the end of the access's basic block (a fault is taken one block late at most,
        as interrupts are): the block's later instructions have run, their register results are
        dropped with the frame (the handlers here never return), a store of theirs stays."""
        address, pc, sp = self._mpu_fault
        self._mpu_fault = None
        self.uc.reg_write(UC_ARM_REG_SP, sp)
        nv = self.nvic
        nv.cfsr |= MMFSR_DACCVIOL | MMFSR_MMARVALID
        nv.mmfar = address
        target = self._fault_target()
        if target is not None:
            self._enter(target, pc, self.uc.reg_read(UC_ARM_REG_XPSR))
            self._pc = self.uc.reg_read(UC_ARM_REG_PC)

    # --- running -----------------------------------------------------------------------------
    def _would_wake(self) -> bool:
        """A pending enabled interrupt that would preempt with PRIMASK clear (what ends a wfi)."""
        nv = self.nvic
        return bool(nv.cand) and nv.group(nv.prio[nv.best()]) < self._exec_priority(ignore_primask=True)

    def run_until_s(self, t_s: float) -> None:
        """Run the image until the emulated time ``t_s`` (s). Example: ``sim.run_until_s(0.05)``
        (boot, clock set-up, the first ticks).

        Raises :class:`hil.emu.EmulationError` when the image faults, reaches
        ``Default_Handler`` or does something the emulator does not model.
        """
        self._target_s = t_s
        while self.now_s() < t_s:
            self._stop_at = self.cycles_at(t_s)
            self.events_changed()
            seg = self._seg_id
            if self.cycles >= self._stop_at:
                break
            self._run_segment(seg)

    def run_for_s(self, seconds: float) -> None:
        """Run the image for ``seconds`` of emulated time. Example: ``sim.run_for_s(0.005)``."""
        self.run_until_s(self.now_s() + seconds)

    def _run_segment(self, seg: int) -> None:
        uc = self.uc
        while self.cycles < self._stop_at and seg == self._seg_id:
            if self.sleeping:
                if self._would_wake():
                    self.sleeping = False
                    continue
                nxt = min(self._next_event, self._stop_at)
                if nxt > self.cycles:
                    self.sleep_cycles += nxt - self.cycles
                    self.cycles = nxt
                self.run_events()
                continue
            self._stop_reason = None
            try:
                uc.emu_start(self._pc | 1, _UNTIL)
            except UcError as exc:
                pc = uc.reg_read(UC_ARM_REG_PC)
                raise EmulationError(f"{exc} at pc {pc:#010x}: {self._error or ''}") from exc
            if self._error:
                raise EmulationError(self._error)
            pc = uc.reg_read(UC_ARM_REG_PC)
            self._pc = pc
            if self._stop_reason == "mpu":
                self._take_mpu_fault()
                if self._error:
                    raise EmulationError(self._error)
                continue
            if self._stop_reason is None:
                if bytes(uc.mem_read(pc - 2, 2)) == _WFI:
                    self.sleeping = True
                    self.wfi_count += 1
                    self._prev_end, self._prev_extra = pc, 0
                else:
                    raise EmulationError(f"emulation stopped at pc {pc:#010x} for no known reason")

    # --- convenience ---------------------------------------------------------------------------
    def symbol(self, name: str) -> int:
        """A symbol's address (functions with their Thumb bit). Example: ``sim.symbol("g_dev")``."""
        if name not in self.symbols:
            raise KeyError(f"symbol {name!r} not in {self.image.path.name}")
        return self.symbols[name][0]

    def read_u32(self, addr: int) -> int:
        """A word of emulated memory (the bytes as stored: a peripheral register reads as its last
        read or written value, without side effect). Example: ``sim.read_u32(0)`` (the initial SP)."""
        return struct.unpack("<I", bytes(self.uc.mem_read(addr, 4)))[0]

    def dac_ticks(self) -> list[DacWrite]:
        """The DAC writes made by the tick (inside the TIMER0 interrupt), in order. Example: the
        codes of the ticks so far: ``[w.code for w in sim.dac_ticks()]``."""
        return [w for w in self.dac.writes if w.irq == IRQ_TIMER0]


class HostSerial:
    """The PC end of UART0 (the mbed interface chip's USB serial) as a byte transport for
    :class:`host.exchange.Exchange`: ``send`` puts bytes on UART0's RX line at ``baud``,
    ``receive`` runs the emulation for ``poll_s`` and returns what a receiver at ``baud`` made of
    UART0's TX line by then. Use the emulated clock for the exchange's time-outs::

        ex = Exchange(HostSerial(sim), timeout_s=0.5, clock=sim.now_s)
        ex.request("INFO").fields()
    """

    def __init__(self, sim: Lpc1768Sim, uart: Uart | None = None, baud: float = HOST_BAUD,
                 poll_s: float = 0.002) -> None:
        self.sim = sim
        self.uart = uart or sim.uart0
        self.format = SerialFormat(baud)
        self.poll_s = poll_s
        self.label = f"lpc1768-sim {self.uart.name}"
        self._rx = LineReceiver(self.uart.tx_line)
        self.framing_errors = 0

    def send(self, data: bytes) -> None:
        """Bytes from the PC to the board."""
        self.uart.feed(bytes(data), self.format)

    def take(self) -> bytes:
        """The bytes the PC has received by now (each once)."""
        chars = self._rx.take_until(self.format, self.sim.now_s())
        self.framing_errors += sum(c.framing_error for c in chars)
        return bytes(c.byte for c in chars)

    def receive(self) -> bytes:
        """Run the board for ``poll_s`` and return what arrived."""
        self.sim.run_for_s(self.poll_s)
        return self.take()


# ------------------------------------------------------------------------------------------
# Driving the image as the main job does: table over UART0, the remote over UART1
# ------------------------------------------------------------------------------------------
def radio_frame(seq: int, value_q15: int | Sequence[int], *, session: int = 1, src64: int | None = None,
                api_mode: int = 2) -> bytes:
    """The bytes an XBee puts on its serial line for one joystick sample of the remote ``src64``
    (default ``hil.firmware.REMOTE64``): an RX64 API frame (RSSI 0x28, options 0) carrying the
    wire.json joystick payload of sample ``seq`` in API mode ``api_mode`` (2: escaped), exactly
    as ``hil.firmware.Firmware.radio_sample`` feeds the native build.

    Example: ``radio_frame(0, 1000)[0] == 0x7E``.
    """
    from hil.firmware import REMOTE64
    from host import wire, xbee

    payload = wire.encode_joystick(seq, value_q15, session=session)
    frame = xbee.Rx64(src64=REMOTE64 if src64 is None else src64, rssi=0x28, options=0, data=payload)
    return xbee.encode_frame(frame.to_bytes(), api_mode=api_mode)


@dataclass
class TrapezoidRun:
    """The image driven by the trapezoid over the emulated radio, beside the native build.

    ``board_codes[k]``: the DAC code the tick that consumed sample ``k`` wrote (its own
    ``DacWrite`` in ``board_writes[k]``); ``native_codes[k]``: the code of the native build's
    output for the same sample (``(q15 + 32768) >> 6``); ``mismatches``: the samples where they
    differ. ``sample_lag_ticks``: for every tick, how many samples had arrived minus the tick's
    index (0 everywhere: each tick got exactly the next sample). Rates in bit/s; ``commit`` the
    COMMIT reply; ``wall_s`` the host seconds the emulation took.
    """

    board_codes: list[int]
    native_codes: list[int]
    board_writes: list[DacWrite]
    mismatches: list[int]
    sample_lag_ticks: list[int]
    radio_baud: float
    uart1_baud: float
    commit: dict[str, Any]
    sim: Lpc1768Sim
    emulated_s: float
    wall_s: float
    counters: dict[str, int] = field(default_factory=dict)


def board_exchange(sim: Lpc1768Sim, timeout_s: float = 0.5, retries: int = 3):
    """A :class:`host.exchange.Exchange` over UART0 of ``sim`` timed by the emulated clock
    (``timeout_s`` emulated seconds a try, ``retries`` tries). Example:
    ``board_exchange(sim).request("STATUS").fields()["overruns"]``."""
    from host.exchange import Exchange

    return Exchange(HostSerial(sim), timeout_s=timeout_s, retries=retries, clock=sim.now_s)


def load_and_pair(sim: Lpc1768Sim, table: bytes, *, radio: SerialFormat,
                  exchange: Any = None, settle_s: float = 2.0) -> dict[str, Any]:
    """Do what the main job does before a move: INFO, the table by WRITE_TABLE chunks and
    COMMIT over UART0 (the IAP erase and program happen in the image), PAIR_SET of
    ``hil.firmware.REMOTE64``, then the remote's first sample at rest (seq 0xFFFF) over UART1
    in ``radio``'s format, and wait (emulated time, at most ``settle_s``) until the image has
    written that session to its pairing record and the table is in force. Returns the COMMIT
    reply. Raises RuntimeError naming the step that failed. Example:
    ``load_and_pair(sim, table, radio=SerialFormat(XBEE_S1_BD7_BAUD))["slot"]`` -> 0."""
    from hil.firmware import REMOTE64
    from host import table as tablemod

    ex = exchange or board_exchange(sim)

    def request(name: str, **fields: Any) -> dict[str, Any]:
        return ex.request(name, **fields).fields()

    info = request("INFO")
    commit = dict(tablemod.send_table(request, table, int(info["chunk_max_bytes"])))
    rep = request("PAIR_SET", addr64=REMOTE64)
    if rep["status"] != 0:
        raise RuntimeError(f"PAIR_SET refused by the image: status {rep['status']}")
    sim.uart1.feed(radio_frame(0xFFFF, 0), radio)
    want = tablemod.image_sequence(table)
    deadline = sim.now_s() + settle_s
    while True:
        pg = request("PAIR_GET")
        st = request("STATUS")
        if pg.get("session_known") and pg.get("session") == 1 and st.get("active_sequence") == want:
            return commit
        if sim.now_s() > deadline:
            raise RuntimeError(f"after {settle_s} s the image has not taken the remote's session and "
                               f"table {want} (PAIR_GET {pg}, STATUS active_sequence "
                               f"{st.get('active_sequence')})")
        sim.run_for_s(0.02)


def native_codes(table: bytes, samples: Sequence[int]) -> list[int]:
    """The native build fed the same: table through the protocol, paired with the remote, then
    per tick one radio sample (seq 0, 1, ...) and the tick; the DAC codes of its outputs
    (``(q15 + 32768) >> 6``, 0..1023). Example: ``native_codes(table, [0] * 10)`` -> ten 512s."""
    from hil.firmware import Firmware

    fw = Firmware(api_mode=2)
    fw.load_table(table)
    fw.pair()
    out = []
    for k, v in enumerate(samples):
        fw.radio_sample(k & 0xFFFF, int(v))
        out.append((int(fw.tick()) + 32768) >> 6)
    return out


def drive_trapezoid(elf: str | Path, table: bytes, samples: Sequence[int], *,
                    radio_baud: float = XBEE_S1_BD7_BAUD, radio_stop_bits: float = 1.0,
                    phase_s: float = 0.001, config: SimConfig | None = None,
                    boot_s: float = 0.05) -> TrapezoidRun:
    """Boot the image, load ``table`` and pair the remote (:func:`load_and_pair`), then send
    ``samples`` (Q15, one per 5 ms tick) as XBee frames into UART1 at ``radio_baud``, frame ``k``
    starting ``phase_s`` after the ``k``-th TIMER0 match from the first one, and compare the DAC
    code of every tick with the native build fed the same samples (:func:`native_codes`).

    Example (``samples`` the main job's trapezoid, ``hil.e2e_run.operator_profile``)::

        run = drive_trapezoid(elf, table, samples)
        assert not run.mismatches
    """
    import time as _time

    wall0 = _time.perf_counter()
    sim = Lpc1768Sim(elf, config)
    sim.run_for_s(boot_s)
    radio = SerialFormat(radio_baud, 8, None, radio_stop_bits)
    commit = load_and_pair(sim, table, radio=radio)
    t_first = sim.timer0.next_match_s()
    period = (sim.timer0.mr[0] + 1) * (sim.timer0.pr + 1) * sim.timer0.pdiv() / sim.cclk_hz  # s
    ends = []
    for k, v in enumerate(samples):
        ends.append(sim.uart1.feed(radio_frame(k & 0xFFFF, int(v)), radio, at_s=t_first + phase_s + k * period))
    t_end = t_first + (len(samples) + 2) * period
    sim.run_until_s(t_end)
    # tick 0 is the match at t_first (before any sample); tick j > 0 should find samples
    # 0 .. j - 1 arrived and use sample j - 1
    ticks = [w for w in sim.dac_ticks() if w.t_s >= t_first][:len(samples) + 1]
    lags = [sum(1 for e in ends if e < w.t_s) - j for j, w in enumerate(ticks)]
    writes = ticks[1:]
    board = [w.code for w in writes]
    native = native_codes(table, samples)[:len(board)]
    mism = [k for k, (b, n) in enumerate(zip(board, native)) if b != n]
    counters = {"uart1_framing_errors": sim.uart1.framing_errors, "uart1_overruns": sim.uart1.rx_lost,
                "uart0_overruns": sim.uart0.rx_lost, "ticks": sim.timer0.matches}
    return TrapezoidRun(board, native, writes, mism, lags, radio_baud, sim.uart1.baud(), commit, sim,
                        sim.now_s(), _time.perf_counter() - wall0, counters)


def describe(sim: Lpc1768Sim) -> str:
    """A few lines on what the image has done so far: clocks, UART rates, the tick, the outputs,
    interrupts, sleep, warnings. Example: ``print(describe(sim))``."""
    t0 = sim.timer0
    mc = t0.match_cycles
    tick = f"{(mc[-1] - mc[-2]) / sim.cclk_hz * 1e3:.3f} ms" if len(mc) > 1 else "none"
    lines = [f"{sim.now_s():.4f} s emulated; CCLK {sim.cclk_hz / 1e6:g} MHz "
             f"(PLL0 {'connected' if sim.sc.connected else 'not connected'}); {sim.instructions:,} instructions, "
             f"CPU awake {sim.cpu_cycles:,} of {sim.cycles:,} cycles ({sim.wfi_count} wfi)",
             f"TIMER0 tick {tick} ({t0.matches} matches); TIMER1 TC {sim.timer1.read(0x08)}"]
    for u in (sim.uart0, sim.uart1):
        lines.append(f"{u.name}: DLL {u.dll} DLM {u.dlm} FDR {u.fdr:#04x} LCR {u.lcr:#04x} at PCLK "
                     f"{u.pclk_hz() / 1e6:g} MHz = {u.baud():,.1f} baud; {len(u.tx_line.frames)} bytes sent, "
                     f"{len(u.received)} received, {u.framing_errors} framing errors, {u.rx_lost} lost to a full RX FIFO")
    codes = sorted({w.code for w in sim.dac.writes})
    lines.append(f"DAC: {len(sim.dac.writes)} writes, code now {sim.dac.code}"
                 + (f" (codes {codes[0]}..{codes[-1]})" if codes else ""))
    if sim.pwm1.latches:
        last = sim.pwm1.latches[-1]
        lines.append(f"PWM1: MR0 {last.mr0}, MR1 {last.mr1}, MR2 {last.mr2}")
    lines.append(f"interrupts taken: {dict(sorted(sim.irq_counts.items()))}; IAP calls {len(sim.iap_calls)}")
    nv = sim.nvic
    if nv.cfsr or nv.hfsr:
        lines.append(f"fault status: CFSR {nv.cfsr:#010x}, HFSR {nv.hfsr:#010x}, MMFAR {nv.mmfar:#010x}")
    lines += [f"warning: {w}" for w in sim.warnings]
    return "\n".join(lines)


def boot_run(elf: str | Path, seconds: float, config: SimConfig | None = None) -> tuple[Lpc1768Sim, str | None]:
    """Boot ``elf`` from reset and run it for ``seconds`` (> 0) of emulated time. Returns the
    emulator and None, or the fault that stopped the run (the :class:`hil.emu.EmulationError`'s
    text). Raises ValueError for a non-positive time, a file that is no ARM ELF, or an image the
    boot ROM would not start (its vector checksum). Example::

        sim, fault = boot_run(ensure_lpc1768_elf(), 0.1)
        print(describe(sim)); fault is None
    """
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be a positive time, got {seconds!r}")
    try:
        sim = Lpc1768Sim(elf, config)
    except EmulationError as exc:
        raise ValueError(str(exc)) from None
    try:
        sim.run_for_s(float(seconds))
    except EmulationError as exc:
        return sim, str(exc)
    return sim, None


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hil.lpc1768_sim [--elf ELF] [--seconds S] [--crystal-fails] [--warm-start]``:
    ``python -m hil boot`` (:func:`hil.cli.main`, its options and exit codes: 0, 1 when the image
    faults under the emulator, 2 for bad input) with the image given as ``--elf``."""
    import argparse

    from hil.cli import main as hil_main

    ap = argparse.ArgumentParser(prog="python -m hil.lpc1768_sim", add_help=False)
    ap.add_argument("--elf")
    args, rest = ap.parse_known_args(argv)
    return hil_main(["boot", *([args.elf] if args.elf else []), *rest])


if __name__ == "__main__":
    raise SystemExit(main())
