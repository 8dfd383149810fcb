"""The tick ISR of the LPC1768 image under Unicorn: every state, within budget (CI gate)."""
import shutil

import numpy as np
import pytest

from hil.timing import (BUDGET_CYCLES, FirmwareMachine, dense_from_table, ensure_lpc1768_elf,
                        run_timing_scenario, resequenced, spread_table, timing_report)



@pytest.fixture(scope="module", autouse=True)
def _toolchain():
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.fail("arm-none-eabi-gcc not found: run scripts/setup.sh (apt gcc-arm-none-eabi)")


@pytest.fixture(scope="module")
def elf():
    try:
        return ensure_lpc1768_elf()
    except RuntimeError as exc:
        pytest.fail(f"the LPC1768 image could not be built (cmake --preset lpc1768; "
                    f"cmake --build build-lpc1768): {exc}")


@pytest.fixture(scope="module")
def report(elf):
    return timing_report(elf)


def test_worst_tick_within_one_percent_of_budget(report):
    # the CI gate of issue 6
    assert report["worst_cycles"] <= 0.01 * BUDGET_CYCLES, report["worst_cycles"]
    assert report["worst_instructions"] > 0
    assert report["budget_cycles"] == 480_000


def test_16_tap_worst_tick_under_1000_cycles_in_every_state(report):
    # issue 6's target; the scenario's spurious tap is the longest one (qualify - 1 ticks) and
    # it swaps a table, the two ticks that once carried O(qualify) and O(ring) loops
    run = report["runs"]["taps_16"]
    assert run["qualify_ticks"] >= 200
    assert run["worst_cycles"] < 1000, run["states"]
    # no state has a loop of its own: a tick without a change of the accepted input does no
    # tap work (idle, qualify, spurious, swap: the same ~200 instructions whatever the table),
    # and every tick that scatters costs the same within a few instructions
    st = run["states"]
    quiet = [st[k]["max_instructions"] for k in ("idle", "qualify", "spurious", "swap")]
    assert max(quiet) - min(quiet) < 20 and max(quiet) < 250, st
    busy = [st[k]["max_instructions"] for k in ("shape", "ramp", "drain", "link_loss")]
    assert max(busy) - min(busy) < 20, st
    big = report["runs"][f"max_taps_{report['info']['max_taps']}"]["states"]
    assert [big[k]["max_instructions"] for k in ("idle", "qualify")] == \
        [st[k]["max_instructions"] for k in ("idle", "qualify")]      # independent of the taps


def test_uses_the_builds_maximum_tap_count(report):
    mt = report["info"]["max_taps"]
    assert f"max_taps_{mt}" in report["runs"]
    assert report["runs"][f"max_taps_{mt}"]["num_taps"] == mt
    assert report["info"]["tick_us"] == 5000


def test_every_state_is_visited(report):
    for run in report["runs"].values():
        assert {"idle", "qualify", "spurious", "shape", "ramp", "drain", "link_loss", "swap"} \
            <= set(run["states"])


def test_cost_grows_with_taps_and_dense_costs_more(report):
    runs = report["runs"]
    mt = report["info"]["max_taps"]
    big = runs[f"max_taps_{mt}"]["states"]["shape"]["max_instructions"]
    small = runs["taps_16"]["states"]["shape"]["max_instructions"]
    assert big > small
    per_tap = (big - small) / (mt - 16)
    assert 4 <= per_tap <= 30          # a handful of instructions per tap, not per tick of delay
    for run in runs.values():
        assert run["dense_fir"]["coefficients"] == run["last_delay_ticks"] + 1
        assert run["dense_fir"]["cycles"] > run["worst_without_swap"]["cycles"]


def test_counts_are_exact_and_repeatable(elf):
    t = spread_table(16, 200, 21, 20, 5)
    a = FirmwareMachine(elf)
    b = FirmwareMachine(elf)
    ra = run_timing_scenario(a, t, resequenced(t, 9), 64)
    rb = run_timing_scenario(b, t, resequenced(t, 9), 64)
    assert [x.instructions for x in ra.ticks] == [x.instructions for x in rb.ticks]
    assert [x.cycles for x in ra.ticks] == [x.cycles for x in rb.ticks]


def test_arm_firmware_output_equals_the_dense_reference(elf):
    # the emulated ARM build computes the same convolution as an independent numpy one
    t = spread_table(16, 200, 21, 20, 5)
    m = FirmwareMachine(elf)
    run = run_timing_scenario(m, t, resequenced(t, 9), 64)
    out = np.array([r.output_q15 for r in run.ticks])
    h = dense_from_table(t).astype(np.int64)
    # the scripted input: qualify a long activation of 24000 after the early ticks; compare the
    # step response window with y = round(sum h * 24000) cumulated
    step = (np.cumsum(h) * 24000 + (1 << 14)) >> 15
    i0 = int(np.flatnonzero(out)[0])
    assert np.array_equal(out[i0:i0 + h.size], step)


def test_json_has_the_headline_figures_beside_the_states(report):
    import json
    doc = json.loads(json.dumps(report))
    for key in ("worst_instructions", "worst_cycles", "states", "budget_share_pct",
                "worst_cycles_16_taps", "worst_cycles_16_taps_without_swap"):
        assert key in doc
    assert doc["worst_cycles"] == max(s["max_cycles"] for s in doc["states"].values())
    assert doc["worst_instructions"] == max(s["max_instructions"] for s in doc["states"].values())


def test_cli_timing_bad_elf_is_exit_2(tmp_path):
    from hil.cli import main
    assert main(["timing", str(tmp_path / "missing.elf")]) == 2
    junk = tmp_path / "junk.elf"
    junk.write_bytes(b"not an elf")
    assert main(["timing", str(junk)]) == 2
