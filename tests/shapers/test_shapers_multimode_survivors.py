"""The grid design's search bounds and its best-found shaper (shapers.multimode), from the
mutation run of 16 Dec: what its other tests left unchecked.

- The duration bound ``4 max_duration_s / dt + 10`` ticks is reached: a bound of the minimum
  duration finds it, with or without the coarse stage (whose bound is a few ticks longer, so its
  hint may also find it from a bound just below: then it is no proof); on the fine grid alone one
  tick less does not.
- An infeasible spec's best-found shaper is the best over every tap up to the bound: never
  worse than a two-impulse ZV that fits in it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from shapers import Band, InfeasibleSpecError, zv
from shapers.core import worst_vibration
from shapers.multimode import design_grid

DT = 0.005


@pytest.mark.parametrize("bands", [[Band(0.8, 1.2, 0.0)], [Band(1.5, 2.2, 0.0)]])
@pytest.mark.parametrize("coarse_factor", [4, 1])
def test_the_duration_bound_is_reached_exactly(bands, coarse_factor):
    ticks = design_grid(bands, 0.05, DT, coarse_factor=coarse_factor).info["ticks"][-1]
    at = design_grid(bands, 0.05, DT, max_duration_s=(ticks - 10) * DT / 4, coarse_factor=coarse_factor)
    assert at.info["ticks"][-1] == ticks
    if coarse_factor == 1:
        with pytest.raises(InfeasibleSpecError, match=f"(at most|up to) {ticks - 1} ticks"):
            design_grid(bands, 0.05, DT, max_duration_s=(ticks - 11) * DT / 4, coarse_factor=1)


@pytest.mark.parametrize("coarse_factor", [4, 1])
def test_an_infeasible_search_reports_the_best_over_every_tap_up_to_its_bound(coarse_factor):
    """0.1 % on 1 Hz +- 5 % within 100 ticks (0.5 s) is infeasible; ZV(1 Hz) fits exactly (its
    taps at 0 and 100 ticks, also on the coarse stage's grid of 4 ticks, which stops at 104), so
    the best found is at most ZV's worst V (7.85 %; the search's V is on sampled frequencies, the
    reported one dense: 3e-5 of it apart)."""
    band = Band(0.95, 1.05, 0.0)
    with pytest.raises(InfeasibleSpecError) as exc:
        design_grid([band], 0.001, DT, max_duration_s=90 * DT / 4, coarse_factor=coarse_factor)
    ref = float(worst_vibration(zv(1.0), band))
    assert 0.001 < exc.value.best_v <= ref * (1 + 1e-4)
    assert exc.value.best_shaper.times_s[-1] <= 104 * DT + 1e-12


def test_the_tap_limited_search_moves_taps_off_the_rounded_continuous_times():
    """4 taps on 0.7-1.3 Hz: the continuous 4-impulse times rounded to the grid need 276 ticks;
    moving the interior taps (the coordinate descent) meets 5 % in 275 (16 Dec). The bound keeps
    that gain; the shaper is verified."""
    band = Band(0.7, 1.3, 0.0)
    sh = design_grid([band], 0.05, DT, max_taps=4)
    assert sh.n_impulses <= 4 and sh.info["ticks"][-1] <= 275
    assert float(worst_vibration(sh, band)) <= 0.05


def test_the_min_max_optimiser_keeps_the_impulse_times_in_order():
    """SLSQP's ordering constraints t_2 <= t_3 <= ... (the matrix D of _slsqp_minmax): from 40
    random starts on 0.8-1.2 Hz no output has its times out of order (without them 2 in 40 do).
    (_slsqp_min_time's outputs may: from a start far from feasible SLSQP can stop outside its
    constraints, and the caller cleans and verifies every candidate.)"""
    from shapers.core import s_of
    from shapers.multimode import _slsqp_minmax
    rng = np.random.default_rng(0)
    f = np.linspace(0.8, 1.2, 25)
    s = s_of(f, np.zeros_like(f))
    n = 4
    for _ in range(40):
        a = rng.uniform(0.2, 1.0, n)
        x0 = np.concatenate([a / a.sum(), np.sort(rng.uniform(0.0, 1.5, n - 1))])
        x = _slsqp_minmax(x0, n, s, 2.0)
        assert np.all(np.diff(x[n:]) >= -1e-9) and x[n] >= -1e-12


@pytest.mark.parametrize("coarse_factor, words", [(1, "at most 100 ticks of 0.005 s (0.5 s) meets V <= 0.1 %"),
                                                  (4, "at most 26 ticks of 0.02 s (0.52 s) meets V <= 0.1 %")])
def test_an_infeasible_search_names_its_bound_and_target(coarse_factor, words):
    """The message of a search that reached its bound: ticks, tick, duration and the target V,
    each computed (the coarse stage's when it ran: 26 ticks of 20 ms)."""
    with pytest.raises(InfeasibleSpecError) as exc:
        design_grid([Band(0.95, 1.05, 0.0)], 0.001, DT, max_duration_s=90 * DT / 4, coarse_factor=coarse_factor)
    assert words in str(exc.value)
    assert f"best worst-case V found {100 * exc.value.best_v:.2f} %" in str(exc.value)


def test_a_tap_limit_the_continuous_design_cannot_meet_is_refused_with_its_figures():
    """Two taps cannot meet 1 % on 0.7-1.3 Hz: the tap-limited search says so at once, with the
    target and the continuous 2-impulse design's best V in percent."""
    with pytest.raises(InfeasibleSpecError) as exc:
        design_grid([Band(0.7, 1.3, 0.0)], 0.01, DT, max_taps=2)
    msg = str(exc.value)
    assert "no grid shaper with at most 2 taps meets V <= 1 % on every band" in msg
    assert f"best worst-case V found {100 * exc.value.best_v:.2f} %" in msg and exc.value.best_v > 0.01


def test_a_fine_tick_within_the_grid_bound_designs_its_minimum():
    """2.5-3.5 Hz at 0.4 ms: the search starts at the undamped bound acos(V) / (pi f_low) =
    0.194 s (484 ticks), the Nyquist-style start 0.5 / f_high = 0.143 s below it, both far under
    MAX_GRID_TICKS, and the minimum (the bisection between the last infeasible and the first
    feasible duration) is 801 ticks = 0.3204 s, checked densely. A start computed as
    0.5 f_high / dt (4375 ticks) would refuse this tick as too fine."""
    band = Band(2.5, 3.5)
    sh = design_grid([band], 0.05, 0.0004)
    assert math.floor(math.acos(0.05) / (math.pi * 2.5) / 0.0004) == 484 < sh.info["ticks"][-1] == 801
    assert float(worst_vibration(sh, band)) <= 0.05


def test_a_tick_too_fine_is_refused_with_the_bound_and_the_tick_that_would_do():
    """0.10-0.12 Hz undamped at 0.5 ms: no positive shaper is shorter than acos(V) / (pi f_low)
    = 4.841 s = 9681 ticks (floor), above MAX_GRID_TICKS = 4096, so the message gives that bound
    and the tick that would fit it in 4096 ticks: 9681 x 0.5 ms / 4096 = 1.18 ms."""
    from shapers.multimode import MAX_GRID_TICKS

    f_low, vtol, dt = 0.10, 0.05, 0.0005
    ticks = math.floor(math.acos(vtol) / (math.pi * f_low) / dt)
    assert ticks == 9681 and MAX_GRID_TICKS == 4096
    with pytest.raises(ValueError) as exc:
        design_grid([Band(f_low, 0.12)], vtol, dt)
    msg = str(exc.value)
    assert f"at least {ticks * dt:.4g} s = {ticks} ticks" in msg and "4.841 s" in msg
    assert f"use a tick of at least {ticks * dt / MAX_GRID_TICKS:.3g} s" in msg and "0.00118 s" in msg
