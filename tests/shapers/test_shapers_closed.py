"""Closed shapers: closed forms, zero vibration at the design frequency, EI defining conditions."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shapers import convolve, ei, ei2, ei3, mzv, vibration, zv, zvd, zvdd, zvdn
from shapers.closed import ei2_undamped, ei3_undamped, hump_shaper_unit
from shapers_reference import v_textbook, worst_textbook

freqs = st.floats(0.1, 20.0)
dampings = st.floats(0.0, 0.7)


@settings(max_examples=60, deadline=None)
@given(freqs, dampings)
def test_zv_zvd_zero_vibration_at_design_frequency_any_damping(f, z):
    for make in (zv, zvd, zvdd, mzv):
        sh = make(f, z)
        assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(sh.amplitudes > 0) and sh.times_s[0] == 0.0
        assert v_textbook(sh.amplitudes, sh.times_s, f, z) < 1e-9


@settings(max_examples=40, deadline=None)
@given(freqs, dampings)
def test_zvd_has_zero_derivative_at_design_frequency(f, z):
    sh = zvd(f, z)
    h = 1e-4 * f
    # V ~ c (df)^2 near a double zero: the central slope is tiny against a single zero's
    slope = (vibration(sh.amplitudes, sh.times_s, f + h, z) - vibration(sh.amplitudes, sh.times_s, f - h, z)) / (2 * h)
    zvs = zv(f, z)
    slope_zv = vibration(zvs.amplitudes, zvs.times_s, f + h, z) / h
    assert abs(float(slope)) < 1e-3 * float(slope_zv)


def test_zv_closed_form():
    z = 0.1
    K = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    sh = zv(2.0, z)
    assert sh.amplitudes.tolist() == pytest.approx([1 / (1 + K), K / (1 + K)], rel=1e-12)
    assert sh.times_s[1] == pytest.approx(0.5 / (2.0 * math.sqrt(1 - z * z)), rel=1e-12)


def test_zvd_and_zvdd_are_powers_of_zv():
    for z in (0.0, 0.15):
        two = convolve(zv(1.3, z), zv(1.3, z))
        three = convolve(zv(1.3, z), zv(1.3, z), zv(1.3, z))
        assert np.allclose(two.amplitudes, zvd(1.3, z).amplitudes) and np.allclose(two.times_s, zvd(1.3, z).times_s)
        assert np.allclose(three.amplitudes, zvdd(1.3, z).amplitudes)
    assert zvdn(1.0, 0.0, 4).amplitudes.tolist() == pytest.approx([1 / 32, 5 / 32, 10 / 32, 10 / 32, 5 / 32, 1 / 32])


def test_mzv_closed_form_undamped():
    sh = mzv(1.0)
    a1 = 1 - 1 / math.sqrt(2)
    assert sh.amplitudes.tolist() == pytest.approx([a1, math.sqrt(2) - 1, a1], rel=1e-12)
    assert sh.times_s.tolist() == pytest.approx([0, 0.375, 0.75])


@pytest.mark.parametrize("vtol", [0.02, 0.05, 0.1])
def test_ei_undamped_solver_reproduces_closed_forms(vtol):
    # the solver starts from a perturbed closed form, so agreement is a real check
    a, t, _ = hump_shaper_unit(1, vtol, 0.0)
    assert list(a) == pytest.approx([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4], abs=1e-10)
    assert list(t) == pytest.approx([0, 0.5, 1.0], abs=1e-10)
    for n, closed in ((2, ei2_undamped), (3, ei3_undamped)):
        a, t, _ = hump_shaper_unit(n, vtol, 0.0)
        ca, ct = closed(vtol)
        assert list(a) == pytest.approx(list(ca), abs=1e-9)
        assert list(t) == pytest.approx(list(ct), abs=1e-9)


def test_ei_paper_numbers():
    sh = ei(1.2)
    assert sh.amplitudes.tolist() == pytest.approx([0.2625, 0.475, 0.2625], abs=1e-12)
    assert sh.times_s.tolist() == pytest.approx([0.0, 0.416667, 0.833333], abs=1e-6)


@pytest.mark.parametrize("make, n_imp", [(ei, 3), (ei2, 4), (ei3, 5)])
@pytest.mark.parametrize("z", [0.0, 0.05, 0.15])
def test_ei_family_defining_conditions(make, n_imp, z):
    f, vtol = 1.7, 0.05
    sh = make(f, z, vtol)
    assert sh.n_impulses == n_imp
    assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-12) and np.all(sh.amplitudes > 0)
    for fz in sh.info["zeros_hz"]:
        assert v_textbook(sh.amplitudes, sh.times_s, fz, z) < 1e-9
    for fh in sh.info["humps_hz"]:
        assert v_textbook(sh.amplitudes, sh.times_s, fh, z) == pytest.approx(vtol, abs=1e-9)
        h = 1e-5 * f
        d = (v_textbook(sh.amplitudes, sh.times_s, fh + h, z) - v_textbook(sh.amplitudes, sh.times_s, fh - h, z)) / (2 * h)
        assert abs(d) < 1e-5
    # between the outer zeros V never exceeds vtol (the humps are the maxima)
    assert sh.max_worst_v == pytest.approx(vtol, abs=1e-7)


def test_ei_damped_close_to_published_curve_fit():
    # Singhose's curve fit for the damped EI (an approximation: agreement within ~1 %)
    V, z = 0.05, 0.1
    a1 = 0.24968 + 0.24961 * V + 0.80008 * z + 1.23328 * V * z + 0.49599 * z * z + 3.17316 * V * z * z
    a3 = 0.25149 + 0.21474 * V - 0.83249 * z + 1.41498 * V * z + 0.85181 * z * z - 4.90094 * V * z * z
    sh = ei(1.0, z, V)
    assert sh.amplitudes[0] == pytest.approx(a1, abs=2e-3)
    assert sh.amplitudes[2] == pytest.approx(a3, abs=2e-3)
    assert sh.duration_s == pytest.approx(1 / math.sqrt(1 - z * z), rel=1e-2)


@pytest.mark.parametrize("call, word", [
    (lambda: zv(0.0), "freq_hz"), (lambda: zvd(-1.0), "freq_hz"), (lambda: zv(1.0, 1.0), "damping"),
    (lambda: ei(1.0, 0.0, 0.0), "vtol"), (lambda: ei(1.0, 0.0, 1.0), "vtol"),
    (lambda: zvdn(1.0, 0.0, -1), "n"), (lambda: zvd(1.0, insensitivity=0.0), "insensitivity"),
])
def test_closed_bad_input(call, word):
    with pytest.raises(ValueError, match=word):
        call()


@settings(max_examples=15, deadline=None)
@given(st.sampled_from([ei, ei2, ei3]), st.floats(0.2, 10.0), st.floats(0.0, 0.12), st.floats(0.01, 0.08))
def test_ei_family_property(make, f, z, vtol):
    sh = make(f, z, vtol)
    assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-12) and np.all(sh.amplitudes > 0)
    assert sh.times_s[0] == 0.0 and np.all(np.diff(sh.times_s) > 0)
    hump = sh.info["humps_hz"]
    assert max(v_textbook(sh.amplitudes, sh.times_s, fh, z) for fh in hump) == pytest.approx(vtol, abs=1e-8)
    assert max(v_textbook(sh.amplitudes, sh.times_s, fz, z) for fz in sh.info["zeros_hz"]) < 1e-8


def test_ei_beyond_its_solution_branch_is_a_clear_error():
    from shapers import ShaperError
    with pytest.raises(ShaperError, match="no solution beyond z"):
        ei3(1.0, 0.5, 0.2)


@pytest.mark.parametrize("make", [zv, zvd])
@pytest.mark.parametrize("ins", [None, 0.3])
def test_closed_shapers_verified_on_the_half_insensitivity_band(make, ins):
    # closed shapers are verified on [(1 - I/2) f, (1 + I/2) f] (I = 0.2 by default): the worst V
    # they report is the textbook worst over exactly that band (a band from (1 + I) reports more)
    f, z = 1.5, 0.05
    i = 0.2 if ins is None else ins
    sh = make(f, z, insensitivity=ins)
    lo, hi = (1 - i / 2) * f, (1 + i / 2) * f
    assert (sh.bands[0].low_hz, sh.bands[0].high_hz) == pytest.approx((lo, hi), rel=1e-12)
    assert sh.max_worst_v == pytest.approx(worst_textbook(sh.amplitudes, sh.times_s, lo, hi, z, n=4001),
                                           abs=1e-4)
