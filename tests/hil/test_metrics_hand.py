"""hil.metrics on small arrays whose answers are computed by hand in each test (the module
docstring's definitions: the move spans the first to the last nonzero command, peak during it,
residual after it, delays between first/last nonzero samples)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hil.metrics import RunMetrics, relative_to, run_metrics

DT = 0.005


def _t(n: int) -> np.ndarray:
    return np.arange(n) * DT


def test_peak_and_residual_split_at_the_last_moving_tick():
    # ticks 0..6; command nonzero on ticks 2..4 (the move); input = joystick
    cmd = np.array([0, 0, 5, -5, 5, 0, 0])
    joy = np.array([0, 7, 7, 7, 0, 0, 0])
    th = np.array([[9.0, 0.0], [8.0, 0.5], [1.0, -2.0], [-3.0, 1.0], [2.0, -6.0], [-4.0, 5.0], [0.5, 7.5]])
    m = run_metrics(_t(7), joy, cmd, np.zeros(7), th, input_q15=joy)
    # during = ticks 2..4: |link 1| max 3 (tick 3), |link 2| max 6 (tick 4, the last moving tick)
    assert m.peak_deg == (3.0, 6.0)
    # after = ticks 5..6: |link 1| max 4 (tick 5, right after the move), |link 2| max 7.5
    assert m.residual_deg == (4.0, 7.5)
    assert (m.move_start_s, m.move_end_s) == (2 * DT, 4 * DT)
    assert m.delay_start_s == pytest.approx((2 - 1) * DT)
    assert m.delay_end_s == pytest.approx((4 - 3) * DT)


def test_a_move_of_one_tick():
    cmd = np.array([0, 0, 0, 1, 0, 0])
    joy = np.array([0, 2, 2, 0, 0, 0])
    th = np.array([[0.0, 0.0], [0.0, 9.0], [0.0, 0.0], [2.0, -1.0], [3.0, 0.25], [1.0, 0.0]])
    m = run_metrics(_t(6), joy, cmd, np.zeros(6), th, input_q15=joy)
    assert (m.move_start_s, m.move_end_s) == (3 * DT, 3 * DT)
    assert m.peak_deg == (2.0, 1.0)
    assert m.residual_deg == (3.0, 0.25)
    assert m.delay_start_s == pytest.approx(2 * DT) and m.delay_end_s == pytest.approx(1 * DT)


def test_a_move_still_going_at_the_end_has_its_last_sample_as_residual():
    cmd = np.array([0, 1, 1, 1])
    th = np.array([[0.0, 0.0], [5.0, -5.0], [1.0, 2.0], [-2.0, 0.5]])
    m = run_metrics(_t(4), cmd, cmd, np.zeros(4), th, input_q15=cmd)
    assert m.peak_deg == (5.0, 5.0)
    assert m.residual_deg == (2.0, 0.5)  # |theta| of the last tick, the move's own end
    assert m.move_end_s == 3 * DT and m.delay_end_s == 0.0


def test_a_move_ending_one_tick_before_the_end_leaves_one_residual_sample():
    cmd = np.array([0, 1, 1, 0])
    th = np.array([[0.0, 0.0], [1.0, 1.0], [6.0, -6.0], [0.5, -0.25]])
    m = run_metrics(_t(4), cmd, cmd, np.zeros(4), th, input_q15=cmd)
    assert m.peak_deg == (6.0, 6.0)
    assert m.residual_deg == (0.5, 0.25)  # tick 3 only: the last moving tick 2 is not after the move


def test_without_motion_peak_and_residual_are_the_whole_runs():
    th = np.array([[1.0, -0.5], [-3.0, 0.25], [2.0, 2.0]])
    z = np.zeros(3)
    m = run_metrics(_t(3), z, z, np.array([1.0, 1.5, 0.5]), th, input_q15=z)
    assert m.peak_deg == (3.0, 2.0) and m.residual_deg == (3.0, 2.0)
    assert m.travel_m == -0.5
    assert all(math.isnan(v) for v in (m.move_start_s, m.move_end_s, m.delay_start_s, m.delay_end_s))


def test_a_one_tick_run_is_measured():
    m = run_metrics(np.array([0.0]), np.array([3]), np.array([3]), np.array([2.0]), np.array([[-1.0, 4.0]]),
                    input_q15=np.array([3]))
    assert m.peak_deg == (1.0, 4.0) and m.residual_deg == (1.0, 4.0)
    assert m.travel_m == 0.0 and m.delay_start_s == 0.0 and m.delay_end_s == 0.0


def test_a_time_axis_that_is_not_a_vector_is_refused():
    """t_s is (n,): a (1, n) row used to be read as a 1-tick run and blamed on joystick_q15, and an
    (n, 1) column was accepted with each time an array."""
    z = np.zeros(4)
    for t in (_t(4)[None, :], _t(4)[:, None]):
        with pytest.raises(ValueError, match=rf"t_s: shape \({t.shape[0]}, {t.shape[1]}\), expected \(n,\)"):
            run_metrics(t, z, z, z, np.zeros((4, 2)), input_q15=z)


def test_an_empty_run_is_refused():
    e = np.zeros(0)
    with pytest.raises(ValueError, match="t_s: empty run"):
        run_metrics(e, e, e, e, np.zeros((0, 2)), input_q15=e)


@pytest.mark.parametrize("name", ["joystick_q15", "command_q15", "input_q15", "trolley_x_m"])
def test_each_per_tick_array_must_have_the_runs_length(name):
    good = {"joystick_q15": np.zeros(4), "command_q15": np.zeros(4), "input_q15": np.zeros(4),
            "trolley_x_m": np.zeros(4)}
    good[name] = np.zeros(5)
    with pytest.raises(ValueError, match=rf"{name}: shape \(5,\), expected \(4,\)"):
        run_metrics(_t(4), good["joystick_q15"], good["command_q15"], good["trolley_x_m"], np.zeros((4, 2)),
                    input_q15=good["input_q15"])
    with pytest.raises(ValueError, match=r"theta_deg: shape \(4, 1\), expected \(4, 2\)"):
        run_metrics(_t(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros((4, 1)), input_q15=np.zeros(4))


def test_delays_need_a_joystick_and_an_input_that_ends_with_it():
    cmd = np.array([0, 0, 1, 1, 0])
    th = np.zeros((5, 2))
    z = np.zeros(5)
    # command without any joystick sample (a bench input): no delays
    m = run_metrics(_t(5), z, cmd, z, th, input_q15=cmd)
    assert math.isnan(m.delay_start_s) and math.isnan(m.delay_end_s)
    # joystick but no accepted input at all: a start delay, no end delay
    joy = np.array([1, 1, 0, 0, 0])
    m = run_metrics(_t(5), joy, cmd, z, th, input_q15=z)
    assert m.delay_start_s == pytest.approx(2 * DT) and math.isnan(m.delay_end_s)
    # input ending on the same tick as the joystick: a release, the end delay is defined
    m = run_metrics(_t(5), joy, cmd, z, th, input_q15=joy)
    assert m.delay_end_s == pytest.approx(2 * DT)
    # input ending one tick before the joystick: not a release
    m = run_metrics(_t(5), joy, cmd, z, th, input_q15=np.array([1, 0, 0, 0, 0]))
    assert math.isnan(m.delay_end_s)


def test_relative_to_is_a_percentage_of_the_unshaped_run():
    base = dict(travel_m=1.0, move_start_s=0.0, move_end_s=1.0, delay_start_s=0.0, delay_end_s=0.0)
    m = RunMetrics(peak_deg=(3.0, 1.0), residual_deg=(1.0, 3.0), **base)
    ref = RunMetrics(peak_deg=(4.0, 8.0), residual_deg=(4.0, 2.0), **base)
    r = relative_to(m, ref)
    assert r.residual_pct == (25.0, 150.0)  # 100 * 1 / 4, 100 * 3 / 2
    assert r.peak_pct == (75.0, 12.5)       # 100 * 3 / 4, 100 * 1 / 8
    assert (r.peak_deg, r.residual_deg, r.travel_m) == (m.peak_deg, m.residual_deg, m.travel_m)
    small = RunMetrics(peak_deg=(0.5, 0.25), residual_deg=(0.5, 0.25), **base)
    assert relative_to(m, small).residual_pct == (200.0, 1200.0)  # 100 * 1 / 0.5, 100 * 3 / 0.25
    # an unshaped run without swing has no percentage
    zero = RunMetrics(peak_deg=(0.0, 2.0), residual_deg=(0.0, 0.0), **base)
    r = relative_to(m, zero)
    assert math.isnan(r.residual_pct[0]) and math.isnan(r.residual_pct[1])
    assert math.isnan(r.peak_pct[0]) and r.peak_pct[1] == 50.0


def test_to_dict_turns_tuples_into_lists_and_nan_into_none():
    m = RunMetrics(peak_deg=(1.0, 2.0), residual_deg=(0.5, math.nan), travel_m=0.25, move_start_s=math.nan,
                   move_end_s=1.0, delay_start_s=0.1, delay_end_s=math.nan)
    assert m.to_dict() == {"peak_deg": [1.0, 2.0], "residual_deg": [0.5, None], "travel_m": 0.25,
                           "move_start_s": None, "move_end_s": 1.0, "delay_start_s": 0.1, "delay_end_s": None,
                           "residual_pct": None, "peak_pct": None}


def test_metrics_are_immutable_values():
    m = run_metrics(_t(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros((3, 2)), input_q15=np.zeros(3))
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.travel_m = 1.0
