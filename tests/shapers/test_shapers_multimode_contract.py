"""Multi-mode designs on small single-mode problems with hand-derived optima, and the API contract.

References written out here:
* two undamped impulses: |H(f)| = |cos(pi f T)| at equal amplitudes, so the shortest with
  V <= vtol at f_lo is T* = acos(vtol) / (pi f_lo);
* three symmetric impulses a, 1 - 2a, a at 0, T/2, T: |H| = |2a cos(x) + 1 - 2a| with x = pi f T;
  the shortest T with V <= vtol from f_lo up (through the hump at x = pi) has a = (1 + vtol) / 4
  (the EI) and cos(pi f_lo T*) = (3 vtol - 1) / (1 + vtol);
* a damped ZV: amplitudes 1 / (1 + K), K / (1 + K), K = exp(-z pi / sqrt(1 - z^2));
* a single impulse has V = 1 at every frequency and damping (nothing precedes it).
"""
import math

import numpy as np
import pytest

from shapers import Band, InfeasibleSpecError, convolve, design_direct, ei, zv, zvd
from shapers.multimode import design_continuous, design_grid
from shapers_reference import worst_textbook

NARROW = Band(0.999, 1.001)
EI_BAND = Band(0.85, 1.15)


def _ei_optimum_s(f_lo, vtol):
    return math.acos((3 * vtol - 1) / (1 + vtol)) / (math.pi * f_lo)


# --- convolution ------------------------------------------------------------------------------

def test_convolve_kind_bands_and_factors():
    a, b = zv(1.0), ei(3.0)
    c = convolve(a, b)
    assert c.kind == "zv*ei"
    assert c.bands == a.bands + b.bands  # the union, in the factors' order
    assert [f["kind"] for f in c.info["factors"]] == ["zv", "ei"]
    assert c.info["factors"][1] == b.to_dict()


def test_convolve_same_band_listed_once_and_explicit_bands_win():
    c = convolve(zv(1.0), zv(1.0), zvd(1.0))
    assert c.bands == zv(1.0).bands
    assert len(c.worst_v) == 1
    own = [Band(0.5, 0.7), Band(2.0, 2.5)]
    c2 = convolve(zv(1.0), ei(3.0), bands=own)
    assert c2.bands == tuple(own) and len(c2.worst_v) == 2


def test_convolve_of_one_shaper_is_that_shaper():
    e = ei(1.3, 0.05)
    c = convolve(e)
    assert c.amplitudes.tolist() == pytest.approx(e.amplitudes.tolist(), abs=1e-15)
    assert c.times_s.tolist() == pytest.approx(e.times_s.tolist(), abs=1e-15)


def test_convolve_merges_within_merge_tol_only():
    # zv(1) * zv(1.000001): the middle impulses are 0.5 us apart, beyond the default 1 ns
    c = convolve(zv(1.0), zv(1.000001))
    assert c.n_impulses == 4
    c2 = convolve(zv(1.0), zv(1.000001), merge_tol_s=1e-6)
    assert c2.n_impulses == 3 and c2.amplitudes[1] == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("args, word", [((), "at least one"), ((5,), "expected Shaper, got int"),
                                        (("zv",), "expected Shaper, got str")])
def test_convolve_bad_input(args, word):
    with pytest.raises(ValueError, match=word):
        convolve(*args)


# --- bands argument ---------------------------------------------------------------------------

@pytest.mark.parametrize("bands", [NARROW, [NARROW], [(0.999, 1.001)], ((0.999, 1.001, 0.0),)])
def test_bands_accepts_a_band_or_band_tuples(bands):
    # one impulse never helps: the error carries V = 1 and the single-impulse shaper
    with pytest.raises(InfeasibleSpecError, match="single impulse") as info:
        design_continuous(bands, 0.05, 1)
    assert info.value.best_v == pytest.approx(1.0, abs=1e-12)
    sh = info.value.best_shaper
    assert sh.n_impulses == 1 and sh.bands == (NARROW,)


def test_single_impulse_damped_band_still_v_one():
    with pytest.raises(InfeasibleSpecError) as info:
        design_direct([Band(1.0, 2.0, 0.3)], n_impulses=1)
    assert info.value.best_v == pytest.approx(1.0, abs=1e-12)
    assert "V = 1 > 0.05" in str(info.value)


@pytest.mark.parametrize("bands, word", [(5, "sequence of Band"), ([], "must not be empty"),
                                         ([(1.0,)], "band must be")])
def test_bands_bad_input(bands, word):
    with pytest.raises(ValueError, match=word):
        design_continuous(bands, 0.05, 3)
    with pytest.raises(ValueError, match=word):
        design_grid(bands, 0.05, 0.01)


@pytest.mark.parametrize("kwargs, word", [
    (dict(n_impulses=3, max_taps=3), "max_taps applies only"),
    (dict(n_impulses=2.5), "n_impulses"),
    (dict(sample_time_s=0.01, max_taps=2.5), "max_taps"),
    (dict(sample_time_s=float("nan")), "sample_time_s"),
    (dict(sample_time_s=float("inf")), "sample_time_s"),
    (dict(sample_time_s=0.0), "sample_time_s"),
])
def test_direct_bad_input_more(kwargs, word):
    with pytest.raises(ValueError, match=word):
        design_direct([NARROW], **kwargs)


def test_grid_time_limit_nan_rejected():
    with pytest.raises(ValueError, match="max_taps_time_limit_s"):
        design_grid([NARROW], 0.05, 0.01, max_taps=2, max_taps_time_limit_s=float("nan"))


def test_grid_band_at_nyquist_rejected():
    # sample time 0.1 s: Nyquist 5 Hz; a band reaching 5 Hz is rejected, one below it is not
    with pytest.raises(ValueError, match="Nyquist 5.0 Hz"):
        design_grid([Band(4.0, 5.0)], 0.05, 0.1)
    sh = design_grid([Band(4.0, 4.9)], 0.3, 0.1)
    assert sh.max_worst_v <= 0.3


# --- grid design ------------------------------------------------------------------------------

def test_grid_single_mode_info_and_ticks():
    # T* = acos(0.01) / (pi 0.999) = 0.4973 s: 50 ticks of 10 ms, two taps (see the module doc)
    sh = design_direct([NARROW], vtol=0.01, sample_time_s=0.01)
    assert sh.kind == "grid"
    info = sh.info
    assert info["ticks"] == [0, 50] and info["searched_ticks_any_taps"] == 50
    assert info["sample_time_s"] == 0.01 and info["vtol"] == 0.01 and info["max_taps"] is None
    assert info["lp_solves"] >= 2  # at least one feasible and one infeasible duration proven
    assert sh.times_s.tolist() == pytest.approx([0.0, 0.5], abs=1e-12)


def test_grid_damped_narrow_band_is_the_damped_zv():
    z = 0.05
    K = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    sh = design_grid([Band(0.999, 1.001, z)], 0.01, 0.01)
    # duration: the undamped bound acos(vtol)/(pi f) is no bound with damping, but ZV's half damped
    # period (0.5006 s) less the slack of V <= 1 % fits in 50 ticks and 49 do not
    assert sh.info["ticks"] == [0, 50]
    assert sh.amplitudes.tolist() == pytest.approx([1 / (1 + K), K / (1 + K)], abs=5e-3)
    assert worst_textbook(sh.amplitudes, sh.times_s, 0.999, 1.001, z, n=201) <= 0.01


def test_grid_two_mode_undamped_lower_bound_holds():
    # any positive shaper: V(f_low) <= vtol needs T >= acos(vtol) / (pi f_low)
    bands = [Band(0.95, 1.05), Band(2.9, 3.1)]
    sh = design_grid(bands, 0.1, 0.01)
    assert sh.duration_s >= math.acos(0.1) / (math.pi * 0.95) - 1e-12
    for b, v in zip(bands, sh.worst_v):
        assert worst_textbook(sh.amplitudes, sh.times_s, b.low_hz, b.high_hz, n=2001) <= v + 1e-12 <= 0.1 + 1e-9


def test_grid_without_coarse_stage_gives_the_same_minimum():
    # the coarse stage is only an upper bound: the fine grid's minimum is the same without it
    a = design_grid([EI_BAND], 0.05, 0.01)
    b = design_grid([EI_BAND], 0.05, 0.01, coarse_factor=1)
    assert round(a.duration_s / 0.01) == round(b.duration_s / 0.01) == math.ceil(_ei_optimum_s(0.85, 0.05) / 0.01 - 1e-6)


def test_grid_max_taps_three_on_an_ei_band():
    # a 3-tap grid shaper is a 3-impulse shaper: no shorter than the EI optimum, rounded up to the
    # grid; the search finds one within a tick of that bound here
    dt, vtol = 0.01, 0.05
    m_lo = math.ceil(_ei_optimum_s(0.85, vtol) / dt - 1e-6)
    sh = design_grid([EI_BAND], vtol, dt, max_taps=3)
    assert sh.n_impulses <= 3 and sh.info["max_taps"] == 3
    m = round(sh.duration_s / dt)
    assert m_lo <= m <= m_lo + 1
    assert sh.info["ticks"][-1] == m and sh.info["ticks"][0] == 0
    assert worst_textbook(sh.amplitudes, sh.times_s, 0.85, 1.15, n=4001) <= vtol * (1 + 1e-9)
    # unrestricted, the same duration needs more taps (LP optimum); its minimum is no longer
    assert sh.info["searched_ticks_any_taps"] <= m


def test_grid_max_taps_not_binding_returns_the_unrestricted_design():
    free = design_grid([NARROW], 0.01, 0.01)
    k2 = design_grid([NARROW], 0.01, 0.01, max_taps=2)
    assert k2.info["ticks"] == free.info["ticks"] == [0, 50]
    assert k2.amplitudes.tolist() == pytest.approx(free.amplitudes.tolist(), abs=1e-12)


# --- continuous design ------------------------------------------------------------------------

def test_continuous_three_impulses_is_the_ei_closed_form():
    vtol = 0.05
    sh = design_continuous([EI_BAND], vtol, 3, n_starts=6)
    assert sh.kind == "direct" and sh.info["n_impulses"] == 3 and sh.info["n_starts"] == 6
    assert sh.duration_s == pytest.approx(_ei_optimum_s(0.85, vtol), rel=2e-3)
    assert sh.amplitudes.tolist() == pytest.approx([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4], abs=3e-3)
    assert sh.times_s[1] == pytest.approx(sh.duration_s / 2, rel=3e-3)
    assert worst_textbook(sh.amplitudes, sh.times_s, 0.85, 1.15, n=4001) <= vtol * (1 + 1e-9)


def test_continuous_infeasible_reports_min_max_v():
    # two impulses cannot give 5 % on [0.85, 1.15]: with equal amplitudes the best is
    # min_T max_f |cos(pi f T)| (the band straddles the zero): at T = 1 / (f_lo + f_hi) both
    # ends give cos(pi f_lo / (f_lo + f_hi))
    best = math.cos(math.pi * 0.85 / 2.0)
    with pytest.raises(InfeasibleSpecError, match="no 2-impulse shaper found") as info:
        design_continuous([EI_BAND], 0.05, 2, n_starts=4)
    e = info.value
    assert e.best_v == pytest.approx(best, abs=2e-3)
    sh = e.best_shaper
    assert sh.n_impulses == 2 and sh.max_worst_v == pytest.approx(e.best_v)
    assert sh.duration_s == pytest.approx(1 / 2.0, rel=1e-2)
    assert f"best worst-case V found {100 * e.best_v:.2f} %" in str(e)


# --- a coarse grid: 0.4 s ticks at 1 Hz put the phasors on the fifth roots of unity ---------------

def _two_tap_best_v(m_values, dt, band):
    """Closed form: two taps m ticks apart give at best V = max_f |cos(pi f m dt)| (equal amplitudes)."""
    f = np.linspace(band.low_hz, band.high_hz, 2001)
    return min(float(np.abs(np.cos(np.pi * f * m * dt)).max()) for m in m_values)


def test_coarse_grid_three_taps_closed_form():
    # one tick (two taps 0.4 s apart) leaves V >= sin(0.1 pi) = 31 %; two ticks: taps at 0, 144 and
    # 288 degrees; V(1 Hz) = 0 with symmetric amplitudes needs a1 = -2 a0 cos(0.8 pi)
    sh = design_grid([NARROW], 0.05, 0.4)
    assert sh.info["ticks"] == [0, 1, 2]
    a0 = 1.0 / (2.0 - 2.0 * math.cos(0.8 * math.pi))
    assert sh.amplitudes.tolist() == pytest.approx([a0, -2 * a0 * math.cos(0.8 * math.pi), a0], abs=2e-3)


def test_max_taps_two_on_a_coarse_grid_hits_the_duration_limit():
    # no multiple of 0.4 s is within 0.1 s of an odd half period of 1 Hz, so no two-tap shaper meets
    # 5 %; the search runs to its duration bound, limit = ceil(4 * 2 / 0.999 / 0.4) + 10 = 31 ticks
    dt = 0.4
    with pytest.raises(InfeasibleSpecError) as info:
        design_grid([NARROW], 0.05, dt, max_taps=2, max_taps_time_limit_s=600.0)  # not the wall-time bound
    e = info.value
    msg = str(e)
    assert "at most 2 taps" in msg and "up to 31 ticks = 12.4 s" in msg and "duration limit" in msg
    # a sound bound (no 2-tap shaper of at most 31 ticks does better) and the best of the ticks tried
    # (from the unrestricted optimum, 2 ticks, up)
    assert e.best_v >= _two_tap_best_v(range(1, 32), dt, NARROW) - 1e-6
    assert e.best_v == pytest.approx(_two_tap_best_v(range(2, 32), dt, NARROW), abs=2e-4)
    sh = e.best_shaper
    assert sh.n_impulses == 2 and sh.max_worst_v == pytest.approx(e.best_v)
    assert f"best worst-case V found {100 * e.best_v:.2f} %" in msg


def test_grid_max_taps_three_on_a_damped_band():
    # with damping the tap-limited search scales its bounds by exp(z w m dt); the result must still
    # meet V <= vtol (checked with the textbook formula) and be no shorter than the continuous
    # 3-impulse design rounded up to the grid (a 3-tap grid shaper is a 3-impulse shaper)
    band, dt, vtol = Band(0.85, 1.15, 0.05), 0.01, 0.05
    cont = design_continuous([band], vtol, 3, n_starts=6)
    m_lo = math.ceil(cont.duration_s / dt - 1e-6)
    sh = design_grid([band], vtol, dt, max_taps=3)
    m = round(sh.duration_s / dt)
    assert sh.n_impulses <= 3 and m_lo <= m <= m_lo + 1
    assert worst_textbook(sh.amplitudes, sh.times_s, 0.85, 1.15, 0.05, n=4001) <= vtol * (1 + 1e-9)


def test_continuous_three_impulses_infeasible_min_max_is_the_symmetric_optimum():
    # [0.7, 1.3] at 5 % needs more than 3 impulses.  Undamped V is unchanged by time reversal, and the
    # min-max optimum here is symmetric: a brute-force search over a, 1 - 2a, a at 0, T/2, T
    # (|H| = |2a cos(pi f T) + 1 - 2a|) gives the reference
    f = np.linspace(0.7, 1.3, 401)
    T = np.linspace(0.95, 1.05, 101)
    a = np.linspace(0.26, 0.30, 81)
    x = np.cos(np.pi * f[None, :] * T[:, None])  # (T, f)
    v = np.abs(2 * a[:, None, None] * x[None] + 1 - 2 * a[:, None, None]).max(axis=2)
    ref = float(v.min())
    with pytest.raises(InfeasibleSpecError, match="no 3-impulse shaper found") as info:
        design_continuous([Band(0.7, 1.3)], 0.05, 3, n_starts=6)
    e = info.value
    assert e.best_v == pytest.approx(ref, abs=2e-3)
    sh = e.best_shaper
    assert sh.n_impulses == 3 and np.all(np.diff(sh.times_s) > 0)
    assert worst_textbook(sh.amplitudes, sh.times_s, 0.7, 1.3, n=4001) == pytest.approx(e.best_v, abs=1e-4)


def _four_equal_spaced(f, T, a):
    """V of a, 1/2 - a, 1/2 - a, a at 0, T/3, 2T/3, T (undamped): |2a cos(3 th) + (1 - 2a) cos(th)|, th = pi f T / 3."""
    th = np.pi * f[None, None, :] * T[None, :, None] / 3
    aa = a[:, None, None]
    return np.abs(2 * aa * np.cos(3 * th) + (1 - 2 * aa) * np.cos(th))


def test_continuous_four_impulses_no_longer_than_the_best_symmetric_equally_spaced_one():
    # a brute-force search over the symmetric equally spaced 4-impulse family gives a feasible
    # shaper of duration T_ref: the optimiser searches a superset, so it may not be longer
    band, vtol = Band(0.7, 1.3), 0.05
    f = np.linspace(0.7, 1.3, 301)
    T = np.linspace(1.30, 1.50, 401)
    a = np.linspace(0.12, 0.20, 161)
    ok = (_four_equal_spaced(f, T, a).max(axis=2) <= vtol).any(axis=0)
    t_ref = float(T[np.argmax(ok)])
    sh = design_continuous([band], vtol, 4, n_starts=6)
    assert sh.n_impulses <= 4 and np.all(np.diff(sh.times_s) > 0)
    assert math.acos(vtol) / (math.pi * 0.7) <= sh.duration_s <= t_ref + 1e-3
    assert worst_textbook(sh.amplitudes, sh.times_s, 0.7, 1.3, n=4001) <= vtol * (1 + 1e-9)


def test_continuous_four_impulses_infeasible_best_v_no_worse_than_the_symmetric_family():
    # [0.6, 1.4] at 5 % needs more than 4 impulses; the min-max may not do worse than the best
    # symmetric equally spaced 4-impulse shaper found by brute force
    f = np.linspace(0.6, 1.4, 301)
    T = np.linspace(1.2, 1.8, 241)
    a = np.linspace(0.10, 0.22, 121)
    ref = float(_four_equal_spaced(f, T, a).max(axis=2).min())
    with pytest.raises(InfeasibleSpecError, match="no 4-impulse shaper found") as info:
        design_continuous([Band(0.6, 1.4)], 0.05, 4, n_starts=6)
    e = info.value
    assert 0.05 < e.best_v <= ref + 1e-3
    sh = e.best_shaper
    assert np.all(np.diff(sh.times_s) > 0)
    assert worst_textbook(sh.amplitudes, sh.times_s, 0.6, 1.4, n=4001) == pytest.approx(e.best_v, abs=1e-4)
