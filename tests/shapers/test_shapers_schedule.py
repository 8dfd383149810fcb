"""The scheduled family (shapers.schedule) on synthetic crane-like bands.

f1 = sqrt(g / L) / 2 pi and f2 = 2.6 f1 +- 10 % (every load), damping 0.01, on a coarse tick so
that the grid designs stay small: the greedy cover is checked against brute force (every
grid cover), every segment's table densely at its ends and inside against numbers
recomputed from its integer gains, the breakpoints against the range, and the mid-envelope
table against the envelope's ends.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shapers import (Band, InfeasibleSpecError, design_family, design_table, envelope_report,
                     vibration, widen_bands)
from shapers.schedule import DEFAULT_INSENSITIVITY

G = 9.81
VTOL = 0.05


def f1_hz(length_m: float) -> float:
    return math.sqrt(G / length_m) / (2.0 * math.pi)


def two_modes(a_m: float, b_m: float):
    """Mode 1 of the rope, mode 2 at 2.6 x +- 10 % (the loads), as (low, high, damping)."""
    return [(f1_hz(b_m), f1_hz(a_m), 0.01), (2.34 * f1_hz(b_m), 2.86 * f1_hz(a_m), 0.01)]


def one_mode(a_m: float, b_m: float):
    return [(f1_hz(b_m), f1_hz(a_m), 0.01)]


class Memo:
    """design_table remembered per band set: brute force and greedy ask the same predicate."""

    def __init__(self):
        self.table = {}

    def __call__(self, bands, **kw):
        key = (tuple(bands), tuple(sorted(kw.items())))
        if key not in self.table:
            try:
                self.table[key] = design_table(bands, **kw)
            except InfeasibleSpecError as exc:
                self.table[key] = exc
        got = self.table[key]
        if isinstance(got, Exception):
            raise got
        return got


def v_of_table(q, freqs_hz, damping):
    """V of the quantized taps, from the integers alone."""
    a = np.asarray(q.gains_q, dtype=float) / 2.0 ** q.q_bits
    t = np.asarray(q.delays_ticks, dtype=float) * q.sample_time_s
    return vibration(a, t, np.asarray(freqs_hz), damping)


TWO_MEMO = Memo()     # the two-mode designs, shared by the tests below
TWO = dict(vtol=VTOL, sample_time_s=0.1, max_taps=32, max_delay_ticks=54, resolution_m=0.5,
           design=TWO_MEMO)


@pytest.fixture(scope="module")
def family():
    return design_family(two_modes, 1.0, 4.0, **TWO)


def test_greedy_is_the_fewest_segments_by_brute_force():
    # one mode, 0.05 s tick, 1-6 m on a 0.5 m grid: every pair (i, j) of grid points designed
    lo, hi, res = 1.0, 6.0, 0.5
    kw = dict(vtol=VTOL, sample_time_s=0.05, max_taps=16, max_delay_ticks=110)
    memo = Memo()
    fam = design_family(one_mode, lo, hi, resolution_m=res, design=memo, **kw)
    grid = list(np.arange(lo, hi, res)) + [hi]
    n = len(grid)

    def feasible(i, j):
        bands = widen_bands(one_mode(grid[i], grid[j]), DEFAULT_INSENSITIVITY)
        try:
            q = memo(bands, q_bits=15, **kw)
        except InfeasibleSpecError:
            return False
        return max(v_of_table(q, b.grid(2001), b.damping).max() for b in bands) <= VTOL

    ok = {(i, j): feasible(i, j) for i in range(n) for j in range(i + 1, n)}
    # the property the proof uses: a sub-interval of a feasible interval is feasible
    for (i, j), f in ok.items():
        if f:
            assert all(ok[(a, b)] for a in range(i, j) for b in range(a + 1, j + 1))
    # fewest segments over every grid cover (shortest path on the grid)
    best = [0] + [math.inf] * (n - 1)
    for j in range(1, n):
        best[j] = min(best[i] + 1 for i in range(j) if ok[(i, j)]) if any(ok[(i, j)] for i in range(j)) else math.inf
    assert len(fam.segments) == best[-1]
    assert len(fam.segments) >= 3            # the case is not trivial
    # greedy's ends are the last feasible ones
    for s in fam.segments:
        i, j = grid.index(s.length_lo_m), grid.index(s.length_hi_m)
        assert ok[(i, j)] and (j == n - 1 or not ok[(i, j + 1)])


def test_breakpoints_increase_and_cover_the_range_exactly(family):
    bp = family.breakpoints_m
    assert bp[0] == 1.0 and bp[-1] == 4.0
    assert all(b > a for a, b in zip(bp, bp[1:]))
    assert len(bp) == len(family.segments) + 1 >= 3
    for s, a, b in zip(family.segments, bp, bp[1:]):
        assert (s.length_lo_m, s.length_hi_m) == (a, b)
        assert ((a - 1.0) / 0.5) == pytest.approx(round((a - 1.0) / 0.5))    # on the grid
    assert family.segment_for(1.0) is family.segments[0]
    assert family.segment_for(4.0) is family.segments[-1]
    assert family.segment_for(bp[1]) is family.segments[1]     # a breakpoint: the longer rope's
    with pytest.raises(ValueError):
        family.segment_for(4.5)


def test_every_segment_meets_vtol_at_its_ends_and_inside(family):
    for s in family.segments:
        q = s.quantized
        assert int(q.gains_q.sum()) == 2 ** 15 and q.n_taps <= 32 and q.duration_ticks <= 54
        assert s.duration_s == pytest.approx(q.duration_ticks * 0.1)
        # the widened segment bands, recomputed from the integers
        worst = max(v_of_table(q, b.grid(20001), b.damping).max() for b in s.bands)
        assert worst == pytest.approx(s.worst_v, abs=1e-6) and worst <= VTOL
        assert s.bands == widen_bands(two_modes(s.length_lo_m, s.length_hi_m), DEFAULT_INSENSITIVITY)
        # dense in L: the crane at 41 lengths, ends included, each with its +-20 % margin
        for length_m in np.linspace(s.length_lo_m, s.length_hi_m, 41):
            for lo, hi, z in two_modes(length_m, length_m):
                f = np.linspace(lo * 0.8, hi * 1.2, 801)
                assert v_of_table(q, f, z).max() <= VTOL + 1e-9


def test_the_mid_envelope_table_fails_at_the_ends_and_the_family_does_not():
    r = envelope_report(two_modes, 1.0, 4.0, **TWO)
    assert r.family is not None and r.family_reason is None
    assert all(v <= VTOL for v, _, _ in r.family_worst)
    mid = r.mid
    assert mid.designed_for_m == (2.5, 2.5) and mid.duration_s is not None
    assert mid.worst_v > 2 * VTOL
    assert mid.worst_at_length_m in (1.0, 4.0)
    # the same figure from the mid table designed again, at the worst length, from its integers
    q = design_table(widen_bands(two_modes(2.5, 2.5), DEFAULT_INSENSITIVITY), vtol=VTOL,
                     sample_time_s=0.1, max_taps=32, max_delay_ticks=54)
    worst_end = max(v_of_table(q, np.linspace(lo, hi, 2001), z).max()
                    for L in (1.0, 4.0) for lo, hi, z in two_modes(L, L))
    assert mid.worst_v == pytest.approx(worst_end, rel=1e-3)
    # one robust table for 1-4 m needs more than the 54-tick delay limit here
    assert r.robust.duration_s is None and "delay limit" in r.robust.reason
    doc = json.loads(json.dumps(r.to_dict()))
    assert doc["family"]["breakpoints_m"] == list(r.family.breakpoints_m)
    assert doc["mid"]["worst_v"] == mid.worst_v and doc["robust"]["duration_s"] is None
    assert len(r.lines()) == 2 + len(r.family.segments) + 2


def test_too_many_tables_and_a_segment_too_short_are_infeasible(family):
    with pytest.raises(InfeasibleSpecError, match="max_tables = 1"):
        design_family(two_modes, 1.0, 4.0, max_tables=1, **TWO)
    short = dict(TWO, max_delay_ticks=40, design=design_table)
    with pytest.raises(InfeasibleSpecError, match="even one 0.5 m segment"):
        design_family(two_modes, 1.0, 4.0, **short)
    with pytest.raises(ValueError, match="length_min_m"):
        design_family(two_modes, 4.0, 1.0, **TWO)


def test_widen_bands_is_the_insensitivity_convention():
    got = widen_bands([(1.0, 1.0, 0.01), Band(2.0, 3.0)], 0.4)
    assert [(b.low_hz, b.high_hz, b.damping) for b in got] == [
        pytest.approx((0.8, 1.2, 0.01)), pytest.approx((1.6, 3.6, 0.0))]
    with pytest.raises(ValueError, match="bands_over"):
        widen_bands([(2.0, 1.0)], 0.4)


def test_a_long_table_on_a_coarser_design_grid_is_on_the_tick_and_barely_longer():
    # two wide, lightly damped bands whose shortest table lasts about 2 s on a 5 ms tick:
    # design_step_ticks picks a grid of k >= 2 ticks; the tick-grid LP optimum (step 1) is the
    # reference: the coarse-grid table can be no shorter (its taps are a tick-grid candidate)
    # and the point is that it costs little (here at most 1 %)
    from shapers.schedule import design_step_ticks
    bands = [Band(0.3, 0.45, 0.01), Band(0.9, 1.6, 0.0)]
    k = design_step_ticks(bands, 0.05, 0.005)
    assert k >= 2
    coarse = design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=64, max_delay_ticks=2000)
    fine = design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=64, max_delay_ticks=2000,
                        step_ticks=1)
    assert np.all(coarse.delays_ticks % k == 0)
    assert fine.duration_ticks <= coarse.duration_ticks <= 1.01 * fine.duration_ticks
    for q in (coarse, fine):
        a = q.gains_q / 2.0 ** q.q_bits
        t = q.delays_ticks * q.sample_time_s
        assert max(float(np.abs(vibration(a, t, np.linspace(b.low_hz, b.high_hz, 4001), b.damping)).max())
                   for b in bands) <= 0.05 + 1e-9
    with pytest.raises(ValueError, match="step_ticks"):
        design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=64, max_delay_ticks=2000, step_ticks=0)


def test_without_the_tap_limited_search_too_many_taps_is_infeasible_at_once():
    # the same wide two-band spec: its minimum-duration table has more taps than 6
    bands = [Band(0.3, 0.45, 0.01), Band(0.9, 1.6, 0.0)]
    full = design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=64, max_delay_ticks=2000)
    assert full.n_taps > 6
    with pytest.raises(InfeasibleSpecError, match="taps, above the 6-tap limit"):
        design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=6, max_delay_ticks=2000, tap_limited=False)
    fits = design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=full.n_taps, max_delay_ticks=2000,
                        tap_limited=False)
    assert fits.n_taps <= full.n_taps and fits.duration_ticks == full.duration_ticks
