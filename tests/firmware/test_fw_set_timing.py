"""The scheduled tick on the LPC1768 image under Unicorn (issue 14's target): with a table set
whose rope length comes by ROPE_LENGTH every tick, the worst tick of a ramp (a change every tick:
the scatter of every tap) stays within 1.3x the same ramp under a single table with the same taps,
and a quiet tick within the budget's noise. Counted instructions and estimated cycles, no clock."""
from __future__ import annotations

import shutil

import pytest

from hil.timing import ensure_lpc1768_elf, scheduled_vs_fixed


@pytest.fixture(scope="module")
def elf():
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.fail("arm-none-eabi-gcc not found: run scripts/setup.sh (apt gcc-arm-none-eabi)")
    return ensure_lpc1768_elf()


def test_scheduled_tick_within_1_3x_of_the_fixed_table_tick(elf):
    # the figures `python -m hil timing` prints (hil.timing.scheduled_vs_fixed)
    r = scheduled_vs_fixed(elf, taps=16, tables=16)
    fixed, sched = r["fixed"], r["scheduled"]
    assert sched["ramp"] <= 1.3 * fixed["ramp"], (fixed, sched)
    assert sched["quiet"] <= 1000 and fixed["quiet"] < sched["quiet"], (fixed, sched)   # the rope step costs
