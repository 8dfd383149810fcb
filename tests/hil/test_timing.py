"""The tick ISR of the LPC1768 image under Unicorn: every state, within budget (CI gate)."""
import shutil

import numpy as np
import pytest

from hil.timing import (BUDGET_CYCLES, FirmwareMachine, axes_scaling, dense_from_table, ensure_lpc1768_elf,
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
def one_axis_elf():
    # the same sources built with one shaped axis (-DCRANE_AXES=1): issue 6's targets were set on
    # it, and issue 15 bounds the several-axes tick by it
    try:
        return ensure_lpc1768_elf(axes=1)
    except RuntimeError as exc:
        pytest.fail(f"the one-axis LPC1768 image could not be built: {exc}")


@pytest.fixture(scope="module")
def report(elf):
    return timing_report(elf)


@pytest.fixture(scope="module")
def report_one(one_axis_elf):
    return timing_report(one_axis_elf)


def test_the_images_have_the_axes_they_were_built_with(report, report_one):
    import host.wire as wire
    assert report["info"]["axes"] == wire.BUILD_AXES == 3 and report_one["info"]["axes"] == 1


def test_three_axes_all_moving_within_three_times_the_one_axis_tick_plus_100(elf, one_axis_elf):
    # issue 15: worst tick with three axes <= 3 x the one-axis tick + 100 cycles, the same 16-tap
    # table, every axis qualifying, shaping, ramping and draining at once
    a = axes_scaling(elf, one_axis_elf, taps=16)
    assert a["axes"] == 3
    assert a["all_axes_worst_cycles"] <= 3 * a["one_axis_worst_cycles"] + 100, a
    assert a["within_bound"] and a["bound_cycles"] == 3 * a["one_axis_worst_cycles"] + 100
    # the axes really worked: every tap of every axis scattered on a ramp tick costs more than one
    # axis's ramp on the same image
    assert a["all_axes_worst_cycles"] > a["one_moving_worst_cycles"] > a["one_axis_worst_cycles"], a


def test_worst_tick_within_one_percent_of_budget(report):
    # the CI gate of issue 6
    assert report["worst_cycles"] <= 0.01 * BUDGET_CYCLES, report["worst_cycles"]
    assert report["worst_instructions"] > 0
    assert report["budget_cycles"] == 480_000


def test_16_tap_worst_tick_under_1000_cycles_in_every_state(report_one, report):
    # issue 6's target, on the one-axis image it was set for; the scenario's spurious tap is the
    # longest one (qualify - 1 ticks) and it swaps a table, the two ticks that once carried
    # O(qualify) and O(ring) loops
    run = report_one["runs"]["taps_16"]
    assert run["qualify_ticks"] >= 200
    assert run["worst_cycles"] < 1000, run["states"]
    # no state has a loop of its own: a tick without a change of the accepted input does no
    # tap work (idle, qualify, spurious, swap: about 200-250 instructions whatever the table),
    # and every tick that scatters costs the same within a few instructions
    st = run["states"]
    quiet = [st[k]["max_instructions"] for k in ("idle", "qualify", "spurious", "swap")]
    assert max(quiet) - min(quiet) < 60 and max(quiet) < 250, st   # the swap tick, at rest, the least
    busy = [st[k]["max_instructions"] for k in ("shape", "ramp", "drain", "link_loss")]
    assert max(busy) - min(busy) < 20, st
    big = report_one["runs"][f"max_taps_{report_one['info']['max_taps']}"]["states"]
    assert [big[k]["max_instructions"] for k in ("idle", "qualify")] == \
        [st[k]["max_instructions"] for k in ("idle", "qualify")]      # independent of the taps
    # the three-axis image, one axis moving: the same shape, the idle axes a fixed cost
    st3 = report["runs"]["taps_16"]["states"]
    quiet3 = [st3[k]["max_instructions"] for k in ("idle", "qualify", "spurious", "swap")]
    busy3 = [st3[k]["max_instructions"] for k in ("shape", "ramp", "drain", "link_loss")]
    # (busy: shape 613, link loss 591 instructions on 16 Dec: the link-loss tick takes no fresh
    # sample and tests no flags on three axes; a loop of its own would cost hundreds)
    assert max(quiet3) - min(quiet3) < 70 and max(busy3) - min(busy3) < 30, st3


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


def test_pwm_outputs_of_axes_1_and_2_are_the_axes_commands(elf):
    # the emulated LPC1768's PWM1 match registers (axes 1, 2) and DAC (axis 0) after each tick of
    # a three-axis move: the board's analog level within one count of every axis's command, the
    # counts the documented formula of docs/real-board.md, written independently here
    from host import wire

    period = wire.SPEC["boards"][wire.BOARDS["LPC1768"]]["pwm_period_counts"]
    m = FirmwareMachine(elf)
    m.setup(spread_table(4, 30, 0, 20, 5))
    m.call("lpc1768_pwm_init")                       # as lpc1768_peripherals_init does at boot
    o = m.board_outputs()
    assert o["pwm_period"] == period == 1200 and o["pwm_mr1"] == o["pwm_mr2"] == 600   # zero speed at boot
    assert o["pwm_pcr"] == (1 << 9) | (1 << 10) and o["pwm_tcr"] == 0b1001               # outputs on, running
    seen = set()
    for n in range(120):
        v = [20000, -20000 + 300 * n, 32767 if n < 60 else -32767]
        m.joystick(v)
        m.tick()
        o = m.board_outputs()
        ys = [m.axis_output(k) for k in range(3)]
        assert o["dac_code"] == (ys[0] + 32768) >> 6
        assert o["pwm_mr1"] == (ys[1] + 32768) * period // 65536
        assert o["pwm_mr2"] == (ys[2] + 32768) * period // 65536
        assert o["pwm_ler"] & 0b110                                  # latched at the next period
        analog = m.board_output_q15()
        assert abs(analog[0] - ys[0]) <= 64 and all(abs(analog[k] - ys[k]) <= 65536 / period for k in (1, 2))
        seen.add(tuple(ys))
    assert len(seen) > 50 and max(abs(y[2]) for y in seen) == 32767
