"""The boot-level LPC1768 emulator (hil/lpc1768_sim.py) against known Cortex-M3 and LPC17xx
behaviour.

Exception semantics run on a probe image (tests/qemu/lpc1768_probe.c, built here with the ARM
toolchain and given its vector checksum as the port's post-build does): the 8-word frame with
the alignment bit, EXC_RETURN, tail-chaining, preemption by priority, an equal/lower priority
waiting, PRIMASK holding an interrupt until cpsie, and CYCCNT stopping in wfi while TIMER0 counts.
The UART's THRE timing, the clock tree and the serial line model run on the port's own image.
Every time is the emulated clock's.
"""
from __future__ import annotations

import importlib.util
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from hil.lpc1768_serial import SerialFormat
from hil.lpc1768_sim import (IRQ_TIMER0, IRQ_UART0, XBEE_S1_BD7_BAUD, HostSerial, Lpc1768Sim, SimConfig,
                             board_exchange, radio_frame)

HERE = Path(__file__).resolve().parent
PORT_DIR = HERE.parents[1] / "firmware" / "ports" / "lpc1768"
EXC_RETURN_THREAD_MSP = 0xFFFFFFF9      # ARMv7-M: return to Thread mode on the main stack
EXC_RETURN_HANDLER = 0xFFFFFFF1         # return to Handler mode
PROBE_LD = """
MEMORY { FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 16K
         RAM (rwx)  : ORIGIN = 0x10000000, LENGTH = 8K }
SECTIONS {
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : { *(.text*) *(.rodata*) KEEP(*(.probe_mode)) } > FLASH
  .bss (NOLOAD) : ALIGN(4) { __bss_start = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end = .; } > RAM
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
"""


@pytest.fixture(scope="module")
def probe_elf(tmp_path_factory) -> Path:
    gcc = shutil.which("arm-none-eabi-gcc")
    if gcc is None:
        pytest.fail("arm-none-eabi-gcc not found: run scripts/setup.sh (apt gcc-arm-none-eabi)")
    out = tmp_path_factory.mktemp("probe")
    (out / "probe.ld").write_text(PROBE_LD)
    elf = out / "probe.elf"
    cmd = [gcc, "-O1", "-mcpu=cortex-m3", "-mthumb", "-std=c11", "-ffreestanding", "-nostdlib", "-Wall",
           "-Wextra", "-Werror", "-T", str(out / "probe.ld"), str(HERE / "lpc1768_probe.c"), "-o", str(elf)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, f"building the probe image failed:\n{proc.stderr}"
    spec = importlib.util.spec_from_file_location("mbed_checksum", PORT_DIR / "mbed_checksum.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.patch_elf(elf)
    return elf


class Probe:
    """One run of the probe image in scenario ``mode`` (see lpc1768_probe.c)."""

    def __init__(self, elf: Path, mode: int, run_s: float = 0.01) -> None:
        self.sim = Lpc1768Sim(elf, SimConfig(trace_exceptions=True))
        self.sim.uc.mem_write(self.sim.symbol("probe_mode"), struct.pack("<I", mode))
        self.sim.run_for_s(run_s)
        rd = self.sim.read_u32
        assert rd(self.sim.symbol("probe_done")) == 1, f"probe scenario {mode} did not finish"
        n = rd(self.sim.symbol("probe_n"))
        flat = [rd(self.sim.symbol("probe_log") + 4 * i) for i in range(n)]
        #: (timer 0/1, SP, LR) each handler was entered with
        self.log = [tuple(flat[i:i + 3]) for i in range(0, n, 3)]
        self.out = [rd(self.sim.symbol("probe_out") + 4 * i) for i in range(16)]
        self.events = [(e.kind, e.irq) for e in self.sim.exceptions]


def test_exception_frame_exc_return_and_return(probe_elf) -> None:
    p = Probe(probe_elf, 1)
    (timer, sp, lr), = p.log
    entry = next(e for e in p.sim.exceptions if e.kind == "entry")
    interrupted_sp = p.out[7]
    assert interrupted_sp % 8 == 4, "the scenario must interrupt with SP 4 bytes off an 8-byte boundary"
    # 8 words below SP, 4 more to align the frame to 8 bytes; xPSR bit 9 says so
    assert sp == entry.frame_sp == interrupted_sp - 32 - 4 and sp % 8 == 0
    assert lr == EXC_RETURN_THREAD_MSP
    r0, r1, r2, r3, r12, lr_stacked, ret, xpsr = p.out[8:16]
    assert (r0, r1, r2, r3, r12, lr_stacked) == (0x11111111, 0x22222222, 0x33333333, 0x44444444, 0x55555555,
                                                 0x66666667)
    assert ret == p.sim.symbol("probe_ret") & ~1, "return address: the instruction not yet executed"
    assert xpsr == 0xA0000000 | 1 << 24 | 1 << 9, f"stacked xPSR {xpsr:#x}: N, C, T and the alignment bit"
    # after the return: R0-R3, R12, LR, the flags and SP as before the interrupt
    assert p.out[:7] == [0x11111111, 0x22222222, 0x33333333, 0x44444444, 0x55555555, 0x66666667, 0xA0000000]
    assert p.events == [("entry", IRQ_TIMER0), ("exit", IRQ_TIMER0)]
    exit_ = p.sim.exceptions[1]
    assert exit_.cycles > entry.cycles


def test_tail_chaining_keeps_the_frame(probe_elf) -> None:
    p = Probe(probe_elf, 2)
    assert p.events == [("entry", 1), ("exit", 1), ("tail", 2), ("exit", 2)]
    (t0, sp0, lr0), (t1, sp1, lr1) = p.log
    assert (t0, t1) == (0, 1), "equal priority: the lower number first"
    assert sp1 == sp0 and lr0 == lr1 == EXC_RETURN_THREAD_MSP, "no unstacking between the two"
    ex = p.sim.exceptions
    assert ex[2].cycles - ex[1].cycles == 6, "tail-chaining costs 6 cycles (Cortex-M3 TRM)"


def test_a_better_priority_preempts(probe_elf) -> None:
    p = Probe(probe_elf, 3)
    (t0, sp0, lr0), (t1, sp1, lr1) = p.log
    assert (t0, t1) == (0, 1) and lr0 == EXC_RETURN_THREAD_MSP and lr1 == EXC_RETURN_HANDLER
    assert sp1 < sp0 - 32, "the nested frame is below the first handler's stack"
    assert p.out[0] == 1, "TIMER1 ran inside TIMER0's handler"
    nested = p.sim.exceptions[1]
    assert nested.frame[7] & 0x1FF == 16 + 1, "the nested frame's xPSR holds TIMER0's exception number"
    assert p.events == [("entry", 1), ("entry", 2), ("exit", 2), ("exit", 1)]


def test_a_worse_priority_waits_for_the_exit(probe_elf) -> None:
    p = Probe(probe_elf, 4)
    assert p.out[0] == 0, "TIMER0 (worse priority) must not run inside TIMER1's handler"
    assert p.events == [("entry", 2), ("exit", 2), ("tail", 1), ("exit", 1)]


def test_primask_holds_an_interrupt_until_cpsie(probe_elf) -> None:
    p = Probe(probe_elf, 5)
    assert p.out[0] == 0, "taken while PRIMASK was set"
    assert p.out[1] == 1, "not taken after cpsie"


def test_cyccnt_stops_in_wfi_while_timer0_counts(probe_elf) -> None:
    p = Probe(probe_elf, 6)
    cyc0, tc0, cyc1, tc1, cyc_isr, tc_isr = p.out[:6]
    assert (tc0, tc_isr, tc1) == (0, 999, 999), "TIMER0 counted 1000 PCLKs (1 ms at 1 MHz) and stopped"
    slept = p.sim.sleep_cycles
    assert slept > 3500, f"the CPU should have slept most of the 4000 CCLK cycles of 1 ms, slept {slept}"
    assert cyc1 - cyc0 < 400, f"CYCCNT counted {cyc1 - cyc0} cycles across a 1 ms sleep: it must stop in wfi"
    assert cyc0 < cyc_isr < cyc1


@pytest.fixture(scope="module")
def image(lpc1768_elf: Path) -> Path:
    return lpc1768_elf


def test_boot_from_reset_clock_tree_and_tick(image) -> None:
    sim = Lpc1768Sim(image)
    reset = struct.unpack("<2I", bytes(sim.uc.mem_read(0, 8)))
    assert sim._pc == sim.symbol("Reset_Handler") & ~1 == reset[1] & ~1
    sim.run_for_s(0.06)
    assert sim.cclk_hz == 96e6 and sim.sc.connected, "PLL0: 12 MHz x 2 x 12 / 3"
    for name in (".bss", ".ahb_bss"):
        addr, size = sim.image.sections[name]
        words = struct.unpack(f"<{size // 4}I", bytes(sim.uc.mem_read(addr, size)))
        assert 0xA5A5A5A5 not in words, f"{name} still holds the power-up pattern: not zeroed at reset"
    period = {b - a for a, b in zip(sim.timer0.match_cycles, sim.timer0.match_cycles[1:])}
    assert period == {480000}, f"TIMER0 periods {period} cycles, not 5 ms at 96 MHz"
    assert sim.uart1.baud() == pytest.approx(16e6 / 144, rel=1e-9), "UART1 at the XBee's 111,111 baud"
    assert sim.uart0.baud() == pytest.approx(24e6 / 208, rel=1e-9)
    assert sim.warnings == [], sim.warnings


def test_thre_after_a_16_byte_fifo_load(image) -> None:
    """16 bytes written at once: the FIFO empties (THRE, its interrupt) after 15 character times,
    the last stop bit ends after 16 (16 x 86.8 us at 115200); the 17th byte follows without a gap."""
    sim = Lpc1768Sim(image, SimConfig(trace_exceptions=True))
    sim.run_for_s(0.05)
    u = sim.uart0
    dl = u.dlm << 8 | u.dll
    mul, divadd = u.fdr >> 4, u.fdr & 0xF
    char_s = 10 * 16 * dl * (1 + divadd / mul) / (96e6 / 4)          # 8N1 from the registers
    assert char_s == pytest.approx(86.8e-6, rel=2e-3)
    reply = board_exchange(sim).request("INFO").fields()
    assert reply["status"] == 0
    frames = u.tx_line.frames
    assert len(frames) > 16, "INFO's reply fills the FIFO more than once"
    t0 = frames[0].t0
    starts = [f.t0 - t0 for f in frames[:17]]
    assert starts == pytest.approx([k * char_s for k in range(17)], abs=1e-8)
    thre_irqs = [e.t_s - t0 for e in sim.exceptions if e.kind in ("entry", "tail") and e.irq == IRQ_UART0
                 and e.t_s > t0]
    assert thre_irqs and thre_irqs[0] == pytest.approx(15 * char_s, abs=2e-6), thre_irqs[:3]
    assert frames[15].end - t0 == pytest.approx(16 * char_s, abs=1e-9)
    assert 16 * char_s == pytest.approx(16 * 86.8e-6, rel=2e-3)


def test_cyccnt_frozen_in_wfi_on_the_image(image) -> None:
    """The image's main loop sleeps between interrupts: over one 5 ms tick TIMER1's TC (the
    overrun check's clock) advances 480,000 counts, a DWT cycle counter (enabled here as a debugger
    does) only the cycles the CPU ran - issue 16's defect 1, why CYCCNT is no wall clock."""
    sim = Lpc1768Sim(image)
    sim.run_for_s(0.05)
    sim.nvic.write(0xDFC, 4, 1 << 24)                  # DEMCR.TRCENA
    sim.dwt.write(0x000, 4, 1)                         # DWT_CTRL.CYCCNTENA
    c0, t1_0 = sim.dwt.cyccnt(), sim.timer1.read(0x08)
    sim.run_for_s(0.005)
    cycles = (sim.dwt.cyccnt() - c0) & 0xFFFFFFFF
    tc = (sim.timer1.read(0x08) - t1_0) & 0xFFFFFFFF
    assert tc == 480000
    assert 0 < cycles < 5000, f"CYCCNT counted {cycles} over 5 ms with the CPU asleep nearly all of it"


def test_uart_rx_samples_with_its_own_rate(image) -> None:
    """The XBee's 111,111 baud into UART1 at 111,111: every byte; a sender 10 % slow: framing errors."""
    sim = Lpc1768Sim(image)
    sim.run_for_s(0.05)
    frame = radio_frame(0xFFFF, 0)
    sim.uart1.feed(frame, SerialFormat(XBEE_S1_BD7_BAUD))
    sim.run_for_s(0.01)
    assert bytes(c.byte for c in sim.uart1.received) == frame and sim.uart1.framing_errors == 0
    sim.uart1.feed(frame, SerialFormat(XBEE_S1_BD7_BAUD * 0.9))
    sim.run_for_s(0.01)
    assert sim.uart1.framing_errors > 0


def test_host_at_the_wrong_rate_gets_nothing(image) -> None:
    """The PC end at 57600 against UART0 at 115,385: no reply (the emulator's line model)."""
    from host.exchange import Exchange, NotAnswering

    sim = Lpc1768Sim(image)
    sim.run_for_s(0.05)
    ex = Exchange(HostSerial(sim, baud=57600), timeout_s=0.05, retries=1, clock=sim.now_s)
    with pytest.raises(NotAnswering):
        ex.request("INFO")
