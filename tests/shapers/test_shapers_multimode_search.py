"""The multi-mode designers' search set-up and what they report (shapers.multimode), from the
full mutation run of 17 Dec: behaviour its other tests left unchecked.

- The figures in the "tick too fine" refusal: the shortest-shaper bound it quotes is half the
  highest mode's period (damped bands) or, undamped, the largest whole tick count T with
  cos(pi f_low T) >= vtol (positive impulses within T keep |H(f_low)| >= cos(pi f_low T)); the
  seconds are those ticks times the tick, the suggested tick the bound over MAX_GRID_TICKS.
- The specification quoted in the infeasible designs' messages is vtol in per cent.
- The tap-limited search's progress bar counts every shaper length it tries, to its last.
- A tap limit of one is a spec no shaper meets (InfeasibleSpecError), not a bad argument.
- The continuous design's starting points: the structured seeds (equally spaced, square roots of
  a binomial row, at three time scales), the random ones, the seed taken from a grid design, and
  the clean-up of an optimiser's point (amplitudes >= 0 summing to one, times from 0 upward).
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

import crane_shaper.progress
from shapers import Band, InfeasibleSpecError
from shapers.multimode import (MAX_GRID_TICKS, _clean, _grid_seed, _seeds, design_continuous,
                               design_grid)


def _too_fine(bands, vtol, dt):
    with pytest.raises(ValueError, match="too fine") as exc:
        design_grid(bands, vtol, dt)
    msg = str(exc.value)
    m = re.search(r"lasts at least (\S+) s = (\d+) ticks", msg)
    tick = re.search(r"use a tick of at least (\S+) s", msg)
    assert m and tick, msg
    return float(m.group(1)), int(m.group(2)), float(tick.group(1))


def test_a_damped_band_refused_as_too_fine_quotes_half_the_highest_period():
    band, dt = Band(1.0, 1.2, 0.05), 5e-5
    seconds, ticks, tick_s = _too_fine([band], 0.05, dt)
    # half a period of 1.2 Hz in whole ticks of 50 us (the largest k with k dt <= 1 / (2 f))
    assert ticks * dt <= 0.5 / 1.2 < (ticks + 1) * dt and ticks > MAX_GRID_TICKS
    assert seconds == pytest.approx(ticks * dt, rel=5e-4)  # printed to 4 digits
    assert tick_s == pytest.approx(ticks * dt / MAX_GRID_TICKS, rel=5e-3)


def test_an_undamped_band_refused_as_too_fine_quotes_the_cosine_bound():
    band, dt, vtol = Band(1.5, 1.8, 0.0), 2e-5, 0.05
    seconds, ticks, tick_s = _too_fine([band], vtol, dt)
    # the largest whole tick count T with cos(pi f_low T dt) >= vtol, above half 1.8 Hz's period
    assert math.cos(math.pi * 1.5 * ticks * dt) >= vtol > math.cos(math.pi * 1.5 * (ticks + 1) * dt)
    assert ticks * dt > 0.5 / 1.8
    assert seconds == pytest.approx(ticks * dt, rel=5e-4)  # printed to 4 digits
    assert tick_s == pytest.approx(ticks * dt / MAX_GRID_TICKS, rel=5e-3)


class _Bar:
    def __init__(self, total):
        self.total, self.n = total, 0

    def update(self, k):
        self.n += k

    def close(self):
        pass


def test_the_tap_limited_search_counts_every_length_it_tries(monkeypatch):
    """Two taps at 0.4 s on 1 Hz +- 0.1 %: no length meets 5 %, so the search tries every length
    from the unrestricted optimum (2 ticks) to its bound (31 ticks, see
    test_shapers_multimode_contract): 30 lengths, and the bar ends at its total. (A wall-time bound
    far above the search's: a loaded host must not stop it at the time limit instead.)"""
    bars = []

    def fake_progress(iterable=None, *, total=None, desc, unit="it"):
        bars.append(_Bar(total))
        return bars[-1]

    monkeypatch.setattr(crane_shaper.progress, "progress", fake_progress)
    with pytest.raises(InfeasibleSpecError) as exc:
        design_grid([Band(0.999, 1.001)], 0.05, 0.4, max_taps=2, max_taps_time_limit_s=600.0)
    assert "meeting V <= 5 % up to 31 ticks" in str(exc.value)
    assert len(bars) == 1 and bars[0].total == 30 and bars[0].n == 30


def test_a_single_tap_is_an_infeasible_spec_not_a_bad_argument():
    with pytest.raises(InfeasibleSpecError, match=r"at most 1 taps meets V <= 5 %"):
        design_grid([Band(0.8, 1.2)], 0.05, 0.005, max_taps=1)


def test_an_infeasible_continuous_design_quotes_the_spec_in_per_cent():
    # two impulses (a ZV family) cannot hold 2 % over 0.7 to 1.3 Hz
    with pytest.raises(InfeasibleSpecError, match=r"no 2-impulse shaper found with V <= 2 % on every band"):
        design_continuous([Band(0.7, 1.3)], 0.02, 2, n_starts=4)


def test_the_continuous_designs_seeds():
    extra = [np.array([0.5, 0.5, 0.3])]
    out = _seeds(4, 2.0, 9, 7, extra)
    assert len(out) == 9 and out[0] is extra[0]
    root3 = math.sqrt(3.0)
    for x, scale in zip(out[1:4], (1.0, 0.85, 1.15)):
        a, t = x[:4], x[4:]
        # square roots of the binomial row (1, 3, 3, 1), normalised; equally spaced up to 2 scale s
        np.testing.assert_allclose(a, np.array([1.0, root3, root3, 1.0]) / (2 + 2 * root3), rtol=1e-12)
        np.testing.assert_allclose(t, 2.0 * scale * np.array([1, 2, 3]) / 3, rtol=1e-12)
    for x in out[4:]:
        a, t = x[:4], x[4:]
        assert x.shape == (7,) and a.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(a > 0) and np.all(np.diff(t) >= 0)
        assert 0 <= t[0] and t[-1] <= 2.0 * 1.3
    # the same seed gives the same random starts
    np.testing.assert_array_equal(np.concatenate(_seeds(4, 2.0, 9, 7, extra)[4:]),
                                  np.concatenate(out[4:]))


def test_the_clean_up_of_an_optimisers_point():
    x = np.array([0.3, -0.01, 0.5, 0.4, -0.02, 0.7, 0.6])  # 4 amplitudes, then 3 times
    a, t = _clean(x, 4)
    np.testing.assert_allclose(a, np.array([0.3, 0.0, 0.5, 0.4]) / 1.2, rtol=1e-12)
    np.testing.assert_allclose(t, [0.0, 0.0, 0.7, 0.7])


def test_the_seed_from_a_grid_design():
    """On the grid of t_ref / 160 (the designer's choice for the seed), with as many impulses as
    the grid design has taps the seed is that design; fewer impulses merge taps (amplitudes
    summing to one, times inside the design's span); more impulses than taps give no seed."""
    bands, vtol = [Band(0.8, 1.2)], 0.05
    t_ref = 1 / 0.8
    g = design_grid(bands, vtol, t_ref / 160)
    n = g.n_impulses
    assert n >= 3 and g.times_s[0] == 0.0
    (seed,) = _grid_seed(bands, vtol, n, t_ref)
    np.testing.assert_allclose(seed[:n], g.amplitudes, rtol=1e-12)
    np.testing.assert_allclose(seed[n:], g.times_s[1:], rtol=1e-12)
    assert _grid_seed(bands, vtol, n + 1, t_ref) == []
    (two,) = _grid_seed(bands, vtol, 2, t_ref)
    assert two.shape == (3,) and two[:2].sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(two[:2] > 0) and 0 < two[2] <= g.duration_s
