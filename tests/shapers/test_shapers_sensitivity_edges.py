"""Sensitivity: the insensitivity interval's ends, its search span, an inclusive Vtol, bad input.

References: the undamped ZVD designed at f_d has V(f) = cos^2(pi f / (2 f_d)) and the undamped ZV
|cos(pi f / (2 f_d))| (closed forms, as in test_shapers_sensitivity.py); the interval documented
by ``insensitivity`` is the widest one containing ``freq_hz`` on which V <= vtol, searched within
``freq_hz * (1 -+ search_span)``.
"""
import math

import numpy as np
import pytest

from shapers import insensitivity, sensitivity_curve, surface, vibration, zv, zvd


def _zvd_edge(f_design: float, vtol: float) -> float:
    """Lower frequency where the undamped ZVD's V = cos^2(pi f / 2 f_d) reaches vtol."""
    return f_design * 2 / math.pi * math.acos(math.sqrt(vtol))


def test_interval_is_cut_at_the_search_span_when_vtol_holds_beyond_it():
    # ZVD at 2 Hz, 5 %: V <= 5 % on [1.712, 2.288] Hz, wider than 2 Hz * (1 -+ 0.1): both ends are
    # the span's own ends, exactly, and I is their width over 2 Hz
    got, lo, hi = insensitivity(zvd(2.0), 2.0, 0.05, search_span=0.1)
    assert (lo, hi) == pytest.approx((1.8, 2.2), abs=1e-12)
    assert got == pytest.approx(0.2, abs=1e-12)


def test_upper_end_found_by_the_default_span_is_twice_the_frequency():
    # ZVD designed at 1.5 Hz, Vtol 90 %: V <= 0.9 on [0.307, 2.693] Hz; around 1 Hz the default
    # search span (1.0) stops at 2 Hz, the lower end is the closed form's
    got, lo, hi = insensitivity(zvd(1.5), 1.0, 0.9)
    assert hi == 2.0
    assert lo == pytest.approx(_zvd_edge(1.5, 0.9), abs=1e-8)
    assert got == pytest.approx(2.0 - _zvd_edge(1.5, 0.9), abs=1e-8)


def test_both_ends_refined_to_the_closed_form_away_from_one_hz():
    # ZVD at 2.5 Hz, 5 %: ends 2.5 r and 2.5 (2 - r) with r = (2/pi) acos(sqrt(0.05)), I = 2 (1 - r)
    r = _zvd_edge(1.0, 0.05)
    got, lo, hi = insensitivity(zvd(2.5), 2.5, 0.05)
    assert lo == pytest.approx(2.5 * r, abs=1e-8)
    assert hi == pytest.approx(2.5 * (2 - r), abs=1e-8)
    assert got == pytest.approx(2 * (1 - r), abs=1e-8)


def test_frequency_where_v_equals_vtol_is_inside_its_interval():
    # ZV at 1 Hz: V(2/3 Hz) = cos(pi / 3) = 0.5 exactly (to rounding); V <= 0.5 holds on
    # [2/3, 4/3] Hz, so the interval around 2/3 Hz is that one, not empty (V <= vtol is inclusive)
    got, lo, hi = insensitivity(zv(1.0), 2.0 / 3.0, 0.5)
    assert lo == pytest.approx(2.0 / 3.0, abs=1e-8)
    assert hi == pytest.approx(4.0 / 3.0, abs=1e-8)
    assert got == pytest.approx((4.0 / 3.0 - 2.0 / 3.0) / (2.0 / 3.0), abs=1e-7)


def test_frequency_above_vtol_has_zero_insensitivity():
    # ZVD at 1 Hz, V(0.5 Hz) = cos^2(pi / 4) = 0.5 > 0.05: I = 0 and the interval is the point
    assert insensitivity(zvd(1.0), 0.5, 0.05) == (0.0, 0.5, 0.5)


def test_damped_insensitivity_uses_the_damping_given():
    # a ZVD designed for z = 0.1 has V = 0 at its own (1 Hz, z = 0.1) but not at z = 0; its damped
    # interval's ends are where the library's V at z = 0.1 crosses 5 %
    sh = zvd(1.0, 0.1)
    got, lo, hi = insensitivity(sh, 1.0, 0.05, damping=0.1)
    assert float(vibration(sh.amplitudes, sh.times_s, lo, 0.1)) == pytest.approx(0.05, abs=1e-7)
    assert float(vibration(sh.amplitudes, sh.times_s, hi, 0.1)) == pytest.approx(0.05, abs=1e-7)
    assert lo < 1.0 < hi
    undamped = insensitivity(sh, 1.0, 0.05, damping=0.0)
    assert undamped[0] != pytest.approx(got, abs=1e-3)
    with pytest.raises(ValueError, match="damping"):
        insensitivity(sh, 1.0, 0.05, damping=1.0)


def test_sensitivity_curve_is_v_at_one_damping():
    sh = zvd(1.0)
    f = np.array([0.5, 1.0, 1.5])
    want = np.cos(np.pi * f / 2) ** 2  # undamped ZVD closed form
    assert sensitivity_curve(sh, f) == pytest.approx(want, abs=1e-12)
    with pytest.raises(ValueError, match="damping"):
        sensitivity_curve(sh, f, -0.1)


def test_surface_flattens_any_grid_shape():
    # the frequency and damping grids are flattened: a (2, 2) frequency array gives 4 columns
    sh = zvd(1.0)
    s = surface(sh, [[0.5, 1.0], [1.5, 2.0]], [[0.0]])
    assert s.shape == (1, 4)
    assert s[0] == pytest.approx(np.cos(np.pi * np.array([0.5, 1.0, 1.5, 2.0]) / 2) ** 2, abs=1e-12)


def test_edges_found_when_the_interval_lies_between_two_grid_points():
    # ZV at 1 Hz, 5 %: V = |cos(pi f / 2)| <= 0.05 on [r, 2 - r], r = (2/pi) acos(0.05) = 0.968.
    # A 4-point grid over [0, 2] Hz (0, 2/3, 4/3, 2) sees V = 0.5 on both sides of 1 Hz and no point
    # inside: the ends are bracketed by 1 Hz itself and refined to the same closed form
    r = 2 / math.pi * math.acos(0.05)
    got, lo, hi = insensitivity(zv(1.0), 1.0, 0.05, n=4)
    assert lo == pytest.approx(r, abs=1e-8) and hi == pytest.approx(2 - r, abs=1e-8)
    assert got == pytest.approx(2 * (1 - r), abs=1e-8)
