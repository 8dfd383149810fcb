"""Swing metrics: where the move ends, which arrays count as link angles, and the bad inputs.

References: hand-built series whose peaks are known by construction (each value written in the
test), and the stated contract of ``plant.metrics`` (residual: t >= t_stop; peak: t < t_stop).
"""
import numpy as np
import pytest

from plant.metrics import peak_swing_deg, residual_swing_deg

T = np.arange(6) * 0.5                         # 0, 0.5, ..., 2.5 s
TH = np.array([1.0, -7.0, 2.0, -4.0, 3.0, 0.5])  # |peak| -7 before t = 1.5, -4 at t = 1.5, 3 after


def test_the_sample_at_t_stop_belongs_to_the_residual_not_the_peak():
    # t_stop = 1.5 s falls on a sample (value -4): residual covers t >= 1.5, peak t < 1.5
    assert residual_swing_deg(T, TH, t_stop_s=1.5).tolist() == [4.0]
    assert peak_swing_deg(T, TH, t_stop_s=1.5).tolist() == [7.0]
    # just after that sample, -4 moves into the move
    assert residual_swing_deg(T, TH, t_stop_s=1.6).tolist() == [3.0]
    # the sample at 1.0 s (value 2) sits before 1.5: excluded from the residual, in the peak
    assert peak_swing_deg(T, np.array([1.0, 0.0, 9.0, 0.0, 0.0, 0.0]), t_stop_s=1.5).tolist() == [9.0]


def test_single_sample_windows_at_the_ends_are_allowed():
    # the last sample alone is a residual window; the first sample alone is a peak window
    assert residual_swing_deg(T, TH, t_stop_s=2.5).tolist() == [0.5]
    assert peak_swing_deg(T, TH, t_stop_s=0.5).tolist() == [1.0]


def test_empty_windows_raise_naming_t_stop():
    with pytest.raises(ValueError, match=r"t_stop_s \(3.0\) is after the last sample \(2.5\)"):
        residual_swing_deg(T, TH, t_stop_s=3.0)
    with pytest.raises(ValueError, match=r"t_stop_s \(0.0\) is before the first sample \(0.0\)"):
        peak_swing_deg(T, TH, t_stop_s=0.0)


def test_two_columns_give_one_value_per_link():
    th = np.column_stack([TH, -2 * TH])
    assert residual_swing_deg(T, th, t_stop_s=1.5).tolist() == [4.0, 8.0]
    assert peak_swing_deg(T, th, t_stop_s=1.5).tolist() == [7.0, 14.0]


def test_result_dict_uses_theta_deg_arrays_in_link_order():
    # inserted link 2 first, and with arrays that are not link angles (huge values): the result
    # is ordered theta1, theta2 and ignores keys that only start with theta or only end in _deg
    res = {"theta2_deg": -2 * TH, "t": T, "theta1_deg": TH, "theta1_rad": 1e3 * TH,
           "phi_deg": 1e4 * TH, "x": 1e5 * TH}
    assert residual_swing_deg(res, t_stop_s=1.5).tolist() == [4.0, 8.0]
    assert peak_swing_deg(res, t_stop_s=1.5).tolist() == [7.0, 14.0]


def test_result_without_angles_or_times_without_angles_raise():
    with pytest.raises(ValueError, match="no theta"):
        residual_swing_deg({"t": T, "x": TH}, t_stop_s=1.0)
    with pytest.raises(ValueError, match="theta_deg is required"):
        peak_swing_deg(T, t_stop_s=1.0)


@pytest.mark.parametrize("t, th", [
    (T, TH[:-1]),                              # one row short
    (T, np.column_stack([TH, TH])[:-1]),       # 2-D, one row short
    (np.stack([T, T]), np.stack([TH, TH])),    # times not 1-D
])
def test_angles_must_have_one_row_per_time_sample(t, th):
    with pytest.raises(ValueError, match="one row per time sample"):
        residual_swing_deg(t, th, t_stop_s=1.0)
    with pytest.raises(ValueError, match="one row per time sample"):
        peak_swing_deg(t, th, t_stop_s=1.0)
