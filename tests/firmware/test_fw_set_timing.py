"""The scheduled tick on the LPC1768 image under Unicorn (issue 14's target): with a table set
whose rope length comes by ROPE_LENGTH every tick, the worst tick of a ramp (a change every tick:
the scatter of every tap) stays within 1.3x the same ramp under a single table with the same taps,
and a quiet tick within the budget's noise. Counted instructions and estimated cycles, no clock."""
from __future__ import annotations

import shutil

import pytest

from hil.timing import FirmwareMachine, ensure_lpc1768_elf, spread_table
from host import table as tb


@pytest.fixture(scope="module")
def elf():
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.fail("arm-none-eabi-gcc not found: run scripts/setup.sh (apt gcc-arm-none-eabi)")
    return ensure_lpc1768_elf()


def worst_ticks(elf, image: bytes, rope: bool) -> dict[str, int]:
    """Worst estimated cycles of the quiet ticks and of a 300-tick ramp (up and down)."""
    m = FirmwareMachine(elf)
    m.setup(image)
    worst = {"quiet": 0, "ramp": 0}
    v = 0
    for n in range(500):
        if rope:
            m.request("ROPE_LENGTH", length_mm=500 + (n % 7) * 10)   # moves within table 0's band
        if 100 <= n < 400:
            v = min(30000, v + 500) if n < 250 else max(0, v - 500)
            m.joystick(v)
        elif n % 10 == 0:
            m.joystick(v)
        r = m.tick()
        k = "ramp" if 100 <= n < 400 else "quiet"
        worst[k] = max(worst[k], r.cycles)
    return worst


def test_scheduled_tick_within_1_3x_of_the_fixed_table_tick(elf):
    single = spread_table(16, 200, 0, 20, 1)
    d = tb.decode_table(single)
    taps = (d["delays_ticks"], d["gains_q15"])
    sixteen = tb.encode_set([taps] + [([0], [32768])] * 15, [1000 * (i + 1) for i in range(15)],
                            rope_source="COMMAND", rope_stale_ticks=200, hysteresis_mm=100, qualify_ticks=0,
                            link_timeout_ticks=20, sequence=1)
    fixed = worst_ticks(elf, single, rope=False)
    sched = worst_ticks(elf, sixteen, rope=True)
    assert sched["ramp"] <= 1.3 * fixed["ramp"], (fixed, sched)
    assert sched["quiet"] <= 1000 and fixed["quiet"] < sched["quiet"], (fixed, sched)   # the rope step costs
