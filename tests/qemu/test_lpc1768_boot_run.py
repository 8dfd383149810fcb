"""The LPC1768 image booted from reset under the emulator (hil/lpc1768_sim.py) and driven as the
main job drives a board: the table and the pairing over UART0 with the serial protocol, the
paper's trapezoid as XBee frames into UART1 at the module's real 111,111 baud, TIMER0's interrupt
ticking every 5 ms; its DAC compared with the native build's output sample for sample. Then the
board facts of issue 16: a tick late while the CPU sleeps is an overrun, a crystal that never
starts fails safe, a warm start with PLL0 connected still sets the peripheral clocks.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.lpc1768_sim import (IRQ_TIMER0, XBEE_S1_BD7_BAUD, HostSerial, Lpc1768Sim, SimConfig, board_exchange,
                             drive_trapezoid)
from host import joystick_profiles, wire


@pytest.fixture(scope="module")
def table() -> bytes:
    """The project's shaper for the paper's crane (fmi), as the main job designs and loads it."""
    from hil.design import design_for_crane, table_bytes
    from hil.scenarios import FirmwareSpec, ShaperSpec
    from plant import preset

    return table_bytes(design_for_crane(preset("fmi"), ShaperSpec()), FirmwareSpec())


@pytest.mark.slow
def test_trapezoid_dac_equals_the_native_build(lpc1768_elf: Path, table: bytes) -> None:
    from host.table import decode_table

    last_delay = decode_table(table)["delays_ticks"][-1]
    samples = np.concatenate([np.zeros(20, np.int16), joystick_profiles.trapezoid(200.0),
                              np.zeros(last_delay + 20, np.int16)])
    run = drive_trapezoid(lpc1768_elf, table, samples)
    assert run.radio_baud == pytest.approx(XBEE_S1_BD7_BAUD) and run.uart1_baud == pytest.approx(run.radio_baud)
    assert run.commit["status"] == 0
    assert run.sample_lag_ticks == [0] * len(run.sample_lag_ticks), \
        "some tick did not get exactly the next radio sample (frames late or early)"
    assert len(run.board_codes) == len(samples), f"{len(run.board_codes)} ticks for {len(samples)} samples"
    assert max(run.board_codes) > 900 and run.board_codes[-1] == 512, "the move did not reach the DAC"
    assert run.mismatches == [], (f"{len(run.mismatches)} ticks differ from the native build, first at sample "
                                  f"{run.mismatches[0]}: board {run.board_codes[run.mismatches[0]]}, native "
                                  f"{run.native_codes[run.mismatches[0]]}")
    assert all(w.irq == IRQ_TIMER0 for w in run.board_writes), "the DAC is written by the tick"
    assert run.counters["uart1_framing_errors"] == 0 and run.counters["uart1_overruns"] == 0
    assert run.sim.warnings == [], run.sim.warnings


def test_a_tick_late_while_the_cpu_sleeps_is_an_overrun(lpc1768_elf: Path) -> None:
    """The overrun check's clock is TIMER1 (issue 16 defect 1): a tick 2 ms late while the CPU sleeps
    starts 7 ms after the one before, more than 1/8 period late, and is counted once; 0.5 ms is
    within the 1/8 and is not."""
    sim = Lpc1768Sim(lpc1768_elf)
    sim.run_for_s(0.05)
    ex = board_exchange(sim)
    overruns = lambda: ex.request("STATUS").fields()["overruns"]  # noqa: E731
    before = overruns()
    sim.timer0.delay_next_match_irq(0.0005)
    sim.run_for_s(0.02)
    assert overruns() == before, "a tick 0.5 ms late (within 1/8 period) was counted"
    sim.timer0.delay_next_match_irq(0.002)
    sim.run_for_s(0.02)
    assert overruns() == before + 1, "a tick 2 ms late while the CPU slept was not counted as an overrun"
    assert sim.sleep_cycles > 0.9 * sim.cycles, "the CPU should have slept nearly all the time"


def test_a_warm_start_with_pll0_connected_still_sets_the_peripheral_clocks(lpc1768_elf: Path) -> None:
    """PCLKSEL written while PLL0 is connected does not take (erratum PCLKSELx.1, modelled): the image
    disconnects PLL0 first, so TIMER0 still ticks every 5 ms and the emulator records no warning."""
    sim = Lpc1768Sim(lpc1768_elf, SimConfig(warm_start=True))
    sim.run_for_s(0.06)
    assert sim.warnings == [], sim.warnings
    mc = sim.timer0.match_cycles
    assert len(mc) > 2 and {b - a for a, b in zip(mc, mc[1:])} == {480000}


@pytest.mark.slow
def test_a_crystal_that_never_starts_fails_safe(lpc1768_elf: Path) -> None:
    """OSCSTAT never sets: lpc1768_clock_init gives up after its bounded wait on the 4 MHz IRC and
    the image fails safe: DAC at mid-scale (zero speed), PWM at 50 %, no tick, no radio, and STATUS
    says board_fault CLOCK over UART0 at the board's fault_baud."""
    sim = Lpc1768Sim(lpc1768_elf, SimConfig(crystal_starts=False))
    sim.run_for_s(1.0)          # the bounded wait is about 0.5 s on the IRC: failed safe by then
    assert sim.cclk_hz == 4e6 and not sim.sc.connected
    fault_baud = wire.BOARD_FACTS["LPC1768"].fault_baud
    u0 = sim.uart0
    assert u0.baud() == pytest.approx(fault_baud, rel=5e-3)
    assert sim.dac.writes and {w.code for w in sim.dac.writes} == {512}
    assert sim.pwm1.latches and all(2 * latch.mr1 == latch.mr0 == 2 * latch.mr2 for latch in sim.pwm1.latches)
    assert sim.timer0.matches == 0 and sim.nvic.enabled & (1 << IRQ_TIMER0) == 0, "no tick in the fault mode"
    from host.exchange import Exchange

    status = Exchange(HostSerial(sim, baud=fault_baud), timeout_s=0.5, retries=2,
                      clock=sim.now_s).request("STATUS").fields()
    clock_bit = next(f["bit"] for f in wire.SPEC["board_faults"] if f["name"] == "CLOCK")
    assert status["board_fault"] == 1 << clock_bit and status["clock_faults"] == 1
