"""The stack overflow guard of the LPC1768 image (issue 16) under the boot-level emulator's MPU.

The image sets MPU region 0 over the 32 bytes below the stack (``__stack_guard``, no access, XN),
PRIVDEFENA and ENABLE, and SHCSR.MEMFAULTENA (board.c ``lpc1768_stack_guard_init``). Here the
stack is made to overflow the two ways it can on this board: the tick's exception frame stacked
into the guard (a stacking fault, MSTKERR) and a push of the tick itself into it (a data access
violation, DACCVIOL, then a stacking fault on the MemManage entry too). Either way the naked
MemManage_Handler puts SP back at the top and the outputs go to zero speed in Default_Handler; the
tick never runs again. Without MEMFAULTENA the same overflow escalates to HardFault, whose
handler has nowhere to push: the core locks up with the outputs where they were, which is why
the image enables MemManage and why its handler is naked.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from unicorn.arm_const import UC_ARM_REG_SP

from hil.emu import EmulationError
from hil.lpc1768_sim import (EXC_MEMMANAGE, HFSR_FORCED, IRQ_TIMER0, MMFSR_DACCVIOL, MMFSR_MMARVALID,
                             MMFSR_MSTKERR, Lpc1768Sim, SimConfig)

GUARD_BYTES = 32
DAC_MID = 512          # the DAC's code for zero speed (mid-scale), as lpc1768_dac_zero writes it


def booted(elf: Path, **config) -> Lpc1768Sim:
    sim = Lpc1768Sim(elf, SimConfig(trace_exceptions=True, **config))
    sim.run_for_s(0.03)
    assert sim.irq_counts.get(IRQ_TIMER0, 0) >= 3, "the tick is not running"
    return sim


def guard(sim: Lpc1768Sim) -> int:
    return sim.symbol("__stack_guard")


def test_the_image_sets_the_guard_region(lpc1768_elf: Path) -> None:
    sim = booted(lpc1768_elf)
    nv = sim.nvic
    g = guard(sim)
    assert g % GUARD_BYTES == 0 and g + GUARD_BYTES == sim.symbol("__stack_limit")
    assert nv.mpu_ctrl == 0b101                                   # ENABLE, PRIVDEFENA
    rasr = nv.mpu_rasr[0]
    assert nv.mpu_rbar[0] == g
    assert rasr & 1 and 1 << (((rasr >> 1) & 0x1F) + 1) == GUARD_BYTES
    assert (rasr >> 24) & 7 == 0 and rasr >> 28 & 1                # AP no access, XN
    assert nv.shcsr & (1 << 16)                                    # MEMFAULTENA
    assert sim._mpu_denies(g, 4, write=True) and sim._mpu_denies(g + 28, 4, write=False)
    assert not sim._mpu_denies(g + GUARD_BYTES, 4, write=True) and not sim._mpu_denies(g - 4, 4, write=True)
    assert sim.warnings == [], sim.warnings


def overflow_at_the_next_tick(sim: Lpc1768Sim, above_guard: int) -> float:
    """Put SP ``above_guard`` bytes above the guard (as a stack grown that deep would) and run
    until the next tick's interrupt has met it; returns the time the SP was set (s)."""
    t0 = sim.now_s()
    sim.uc.reg_write(UC_ARM_REG_SP, guard(sim) + GUARD_BYTES + above_guard)
    return t0


def check_stopped_at_zero_speed(sim: Lpc1768Sim, t_fault: float, ticks_before: int) -> None:
    mm = [e for e in sim.exceptions if e.kind == "entry" and e.irq == EXC_MEMMANAGE]
    assert len(mm) == 1, [(e.kind, e.irq) for e in sim.exceptions[-6:]]
    assert sim.default_handler_entries == 1
    after = [w for w in sim.dac.writes if w.t_s >= mm[0].t_s]
    assert after and all(w.code == DAC_MID for w in after), after
    latch = [p for p in sim.pwm1.latches if p.t_s >= mm[0].t_s]
    assert latch and all(p.mr1 == p.mr0 // 2 and p.mr2 == p.mr0 // 2 for p in latch), latch[-1:]
    assert sim.irq_counts[IRQ_TIMER0] == ticks_before, "a tick ran after the fault"
    assert sim.nvic.pending & (1 << IRQ_TIMER0), "the tick's interrupt should stay pending"
    assert sim.uc.reg_read(UC_ARM_REG_SP) <= sim.symbol("__stack_top") and mm[0].t_s >= t_fault


def test_a_tick_frame_stacked_into_the_guard_stops_at_zero_speed(lpc1768_elf: Path) -> None:
    """SP 16 bytes above the guard: the tick's 32-byte frame would go 16 bytes into it."""
    sim = booted(lpc1768_elf, stop_at_default_handler=False)
    ticks = sim.irq_counts[IRQ_TIMER0]
    t0 = overflow_at_the_next_tick(sim, 16)
    sim.run_for_s(0.012)
    nv = sim.nvic
    assert nv.cfsr & MMFSR_MSTKERR and not nv.cfsr & MMFSR_DACCVIOL, hex(nv.cfsr)
    check_stopped_at_zero_speed(sim, t0, ticks)


def test_a_push_of_the_tick_into_the_guard_stops_at_zero_speed(lpc1768_elf: Path) -> None:
    """SP 40 bytes above the guard: the frame fits, the tick's own register saves do not."""
    sim = booted(lpc1768_elf, stop_at_default_handler=False)
    ticks = sim.irq_counts[IRQ_TIMER0]
    t0 = overflow_at_the_next_tick(sim, 40)
    sim.run_for_s(0.012)
    nv = sim.nvic
    assert nv.cfsr & MMFSR_DACCVIOL and nv.cfsr & MMFSR_MMARVALID, hex(nv.cfsr)
    assert guard(sim) <= nv.mmfar < guard(sim) + GUARD_BYTES
    # the tick was entered once more (its frame fitted), its push faulted, so it counts one more
    check_stopped_at_zero_speed(sim, t0, ticks + 1)


def test_without_memmanage_enabled_the_overflow_locks_the_core_up(lpc1768_elf: Path) -> None:
    sim = booted(lpc1768_elf, stop_at_default_handler=False)
    sim.nvic.shcsr &= ~(1 << 16)
    dac_writes = len(sim.dac.writes)
    overflow_at_the_next_tick(sim, 16)
    with pytest.raises(EmulationError, match="locks up"):
        sim.run_for_s(0.012)
    assert sim.nvic.hfsr & HFSR_FORCED
    assert len(sim.dac.writes) == dac_writes, "the outputs should have stayed where they were"


def test_the_guard_stops_the_run_in_default_handler_by_default(lpc1768_elf: Path) -> None:
    sim = booted(lpc1768_elf)
    overflow_at_the_next_tick(sim, 16)
    with pytest.raises(EmulationError, match="Default_Handler entered"):
        sim.run_for_s(0.012)
