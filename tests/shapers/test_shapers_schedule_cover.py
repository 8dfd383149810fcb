"""The scheduled family's search and its reports (shapers.schedule), with a fast designer.

A ZVDD shaper at the bands' geometric centre, quantized, stands in for ``design_table``: it is
feasible exactly when its own V on the widened bands (from its integer gains) meets vtol, which
is monotone in the segment (a wider segment has wider bands). That makes a fine grid (many
points per segment) cheap, so the galloping-then-bisection search can be checked call by call
against the greedy cover it must find, and the reports (``to_dict``, ``lines``) field by field
against the numbers they print.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shapers import InfeasibleSpecError, design_family, envelope_report, quantize, vibration, zvdd
from shapers.schedule import ENVELOPE_POINTS, envelope_worst, widen_bands

G = 9.81
VTOL = 0.05
DT = 0.02


def f1_hz(length_m: float) -> float:
    return math.sqrt(G / length_m) / (2.0 * math.pi)


def rope(a_m: float, b_m: float):
    """One rope mode over lengths a..b, as (low, high, damping)."""
    return [(f1_hz(b_m), f1_hz(a_m), 0.01)]


def v_of(q, bands) -> float:
    """Worst V of the quantized taps on the bands, from the integers alone."""
    a = np.asarray(q.gains_q, dtype=float) / 2.0 ** q.q_bits
    t = np.asarray(q.delays_ticks, dtype=float) * q.sample_time_s
    return max(float(vibration(a, t, b.grid(801), b.damping).max()) for b in bands)


class FastDesign:
    """A ZVDD at the bands' centre; counts and remembers its calls (band sets)."""

    def __init__(self):
        self.calls = []

    def __call__(self, bands, *, vtol, sample_time_s, max_taps, max_delay_ticks, q_bits=15):
        self.calls.append(tuple(bands))
        lo = min(b.low_hz for b in bands)
        hi = max(b.high_hz for b in bands)
        q = quantize(zvdd(math.sqrt(lo * hi), 0.01), sample_time_s, q_bits)
        if q.duration_ticks > max_delay_ticks:
            raise InfeasibleSpecError("longer than the delay limit", best_v=math.nan)
        worst = v_of(q, bands)
        if worst > vtol:
            raise InfeasibleSpecError(f"worst V {worst:.4f}", best_v=worst)
        return q


INS = 0.2      # the insensitivity: a ZVDD meets 5 % on a segment's bands widened by +-10 %
KW = dict(vtol=VTOL, sample_time_s=DT, max_taps=8, max_delay_ticks=800)
FKW = dict(KW, insensitivity=INS)


def feasible(a_m: float, b_m: float) -> bool:
    try:
        FastDesign()(widen_bands(rope(a_m, b_m), INS), **KW)
    except InfeasibleSpecError:
        return False
    return True


@pytest.fixture(scope="module")
def fine():
    """1-10 m on a 0.05 m grid (181 points): the search's calls recorded through bands_over."""
    asked = []

    def over(a_m, b_m):
        asked.append((a_m, b_m))
        return rope(a_m, b_m)

    d = FastDesign()
    fam = design_family(over, 1.0, 10.0, resolution_m=0.05, design=d, **FKW)
    return fam, asked, d


def test_the_search_is_galloping_then_bisection_and_finds_the_greedy_cover(fine):
    fam, asked, d = fine
    grid = [1.0 + 0.05 * k for k in range(180)] + [10.0]
    last = len(grid) - 1
    ok = {}

    def f(i, j):
        if (i, j) not in ok:
            ok[(i, j)] = feasible(grid[i], grid[j])
        return ok[(i, j)]

    # the calls the search must make, segment by segment: j = i + 1, then i + 1 + 1, + 2, + 4, ...
    # until one fails or the end, then bisection between the last success and the failure
    want, i, ends = [], 0, []
    while i < last:
        want.append((i, i + 1))
        assert f(i, i + 1)
        j_ok, j_bad, step = i + 1, last + 1, 1
        while j_ok < last:
            j = min(j_ok + step, last)
            want.append((i, j))
            if not f(i, j):
                j_bad = j
                break
            j_ok, step = j, 2 * step
        while j_bad - j_ok > 1:
            mid = (j_ok + j_bad) // 2
            want.append((i, mid))
            if f(i, mid):
                j_ok = mid
            else:
                j_bad = mid
        ends.append(j_ok)
        i = j_ok
    got = [(grid.index(a), grid.index(b)) for a, b in asked]
    assert got == want
    assert fam.designs == len(want) == len(d.calls)
    assert [s.length_hi_m for s in fam.segments] == [grid[j] for j in ends]
    assert len(fam.segments) >= 4                     # the case is not trivial
    # greedy: no segment reaches one grid point further
    for s in fam.segments[:-1]:
        k = grid.index(s.length_hi_m)
        assert not f(grid.index(s.length_lo_m), k + 1)
    # logarithmic, not a scan: every segment's calls within 2 log2(n) + 2
    n_pts = len(grid)
    for s in fam.segments:
        i0 = grid.index(s.length_lo_m)
        assert sum(1 for a, _ in got if a == i0) <= 2 * math.ceil(math.log2(n_pts)) + 2


def test_a_grid_that_does_not_divide_the_range_ends_exactly_at_its_top():
    asked = []

    def over(a_m, b_m):
        asked.append((a_m, b_m))
        return rope(a_m, b_m)

    fam = design_family(over, 1.0, 2.0, resolution_m=0.3, design=FastDesign(), **FKW)
    assert fam.breakpoints_m[0] == 1.0 and fam.breakpoints_m[-1] == 2.0
    pts = sorted({x for pair in asked for x in pair})
    assert pts == pytest.approx([1.0, 1.3, 1.6, 1.9, 2.0])
    # a range that is a whole number of steps (up to rounding) has no sliver at the top
    asked.clear()
    # 2.1 / 0.35 = 6.000000000000001 in floating point, and 1 + 6 x 0.35 = 3.0999999999999996: a
    # seventh step would leave a 4e-16 m sliver below the top
    design_family(over, 1.0, 3.1, resolution_m=0.35, design=FastDesign(), **FKW)
    pts = sorted({x for pair in asked for x in pair})
    assert len(pts) == 7 and pts[-1] == 3.1 and pts[-2] == pytest.approx(2.75)


def test_family_and_segment_dicts_are_their_fields(fine):
    fam = fine[0]
    doc = json.loads(json.dumps(fam.to_dict()))
    assert doc["tick_us"] == 20000 and doc["vtol"] == VTOL and doc["resolution_m"] == 0.05
    assert doc["insensitivity"] == INS and doc["designs"] == fam.designs
    assert doc["breakpoints_m"] == list(fam.breakpoints_m)
    assert len(doc["segments"]) == len(fam.segments)
    for s, sd in zip(fam.segments, doc["segments"]):
        q = s.quantized
        assert (sd["length_lo_m"], sd["length_hi_m"]) == (s.length_lo_m, s.length_hi_m)
        assert sd["duration_ticks"] == int(q.delays_ticks[-1])
        assert sd["duration_s"] == pytest.approx(int(q.delays_ticks[-1]) * DT, rel=1e-12)
        assert sd["num_taps"] == len(q.delays_ticks) and sd["worst_v"] == s.worst_v
        assert sd["table"] == {"delays_ticks": [int(x) for x in q.delays_ticks],
                               "gains_q": [int(x) for x in q.gains_q], "q_bits": 15, "tick_us": 20000}
        assert sum(sd["table"]["gains_q"]) == 2 ** 15
        assert sd["bands"] == [b.to_dict() for b in s.bands]
        assert s.worst_v == pytest.approx(v_of(q, s.bands), abs=2e-4) and s.worst_v <= VTOL


@pytest.fixture(scope="module")
def report():
    return envelope_report(rope, 1.0, 6.0, resolution_m=0.25, design=FastDesign(), **FKW)


def test_the_report_samples_each_segment_on_its_share_of_the_points(monkeypatch):
    import shapers.schedule as sched
    calls = []
    real = sched.envelope_worst

    def spy(q, over, a_m, b_m, n_lengths=ENVELOPE_POINTS, n_freqs=2001):
        calls.append((a_m, b_m, n_lengths))
        return real(q, over, a_m, b_m, n_lengths, n_freqs)

    monkeypatch.setattr(sched, "envelope_worst", spy)
    r = sched.envelope_report(rope, 1.0, 6.0, resolution_m=0.25, design=FastDesign(), **FKW)
    segs = r.family.segments
    want = [(s.length_lo_m, s.length_hi_m,
             max(2, int(ENVELOPE_POINTS * (s.length_hi_m - s.length_lo_m) / (6.0 - 1.0)))) for s in segs]
    assert calls[:len(segs)] == want
    singles = sum(t.duration_s is not None for t in (r.robust, r.mid))      # the robust and mid tables
    assert singles >= 1 and calls[len(segs):] == [(1.0, 6.0, ENVELOPE_POINTS)] * singles
    assert any(n > 2 for _, _, n in want) and sum(n for _, _, n in want) <= ENVELOPE_POINTS + 2 * len(segs)


def test_the_report_takes_each_segments_worst_on_its_share_of_the_points(report):
    fam = report.family
    assert fam is not None and len(fam.segments) >= 3
    for s, worst in zip(fam.segments, report.family_worst):
        n = max(2, int(ENVELOPE_POINTS * (s.length_hi_m - s.length_lo_m) / (6.0 - 1.0)))
        assert worst == envelope_worst(s.quantized, rope, s.length_lo_m, s.length_hi_m, n_lengths=n)
        assert s.length_lo_m <= worst[1] <= s.length_hi_m
    # the single tables over the whole envelope, at ENVELOPE_POINTS lengths
    for t, (a, b) in ((report.robust, (1.0, 6.0)), (report.mid, (3.5, 3.5))):
        assert t.designed_for_m == (a, b)
        q = FastDesign()(widen_bands(rope(a, b), INS), **KW) if t.duration_s else None
        if q is None:
            assert t.reason and t.num_taps is None
            continue
        assert t.duration_s == pytest.approx(int(q.delays_ticks[-1]) * DT, rel=1e-12)
        assert t.num_taps == len(q.delays_ticks)
        assert (t.worst_v, t.worst_at_length_m, t.worst_at_hz) == envelope_worst(q, rope, 1.0, 6.0)


def test_the_report_lines_print_the_fields(report):
    lines = report.lines()
    fam = report.family
    assert lines[0] == "envelope 1-6 m, vtol 5 %"
    assert lines[1] == (f"scheduled family: {len(fam.segments)} segments, {fam.designs} designs, "
                        f"{fam.design_cpu_s:.1f} s CPU")
    for s, (v, _, _), line in zip(fam.segments, report.family_worst, lines[2:]):
        assert line == (f"  {s.length_lo_m:6.3f}-{s.length_hi_m:6.3f} m: {len(s.quantized.delays_ticks)} taps, "
                        f"{s.duration_s:.3f} s, worst V {100 * s.worst_v:.2f} % (widened bands), "
                        f"{100 * v:.2f} % on the crane's bands")
    tail = lines[2 + len(fam.segments):]
    assert len(tail) == 2
    for t, line in zip((report.robust, report.mid), tail):
        if t.duration_s is None:
            assert line == f"{t.what}: infeasible: {t.reason}"
        else:
            assert line == (f"{t.what}: {t.num_taps} taps, {t.duration_s:.3f} s, worst V over the envelope "
                            f"{100 * t.worst_v:.2f} % at {t.worst_at_length_m:.3f} m, {t.worst_at_hz:.4f} Hz")
    assert report.mid.duration_s is not None and report.mid.worst_v > VTOL    # the mid table fails
    assert "%" in tail[1] and f"{100 * report.mid.worst_v:.2f} %" in tail[1]
    doc = json.loads(json.dumps(report.to_dict()))
    for sd, (v, at_m, at_hz) in zip(doc["family"]["segments"], report.family_worst):
        assert (sd["envelope_worst_v"], sd["envelope_worst_at_length_m"], sd["envelope_worst_at_hz"]) == (v, at_m, at_hz)
    assert doc["length_min_m"] == 1.0 and doc["length_max_m"] == 6.0 and doc["vtol"] == VTOL


def test_an_infeasible_family_is_reported_with_its_reason():
    r = envelope_report(rope, 1.0, 6.0, resolution_m=0.25, design=FastDesign(), max_tables=1, robust=False,
                        **FKW)
    assert r.family is None and "max_tables = 1" in r.family_reason
    assert r.lines()[1] == f"scheduled family: infeasible: {r.family_reason}"
    assert r.robust.duration_s is None and r.robust.reason == "not designed (robust=False)"
    assert r.lines()[2] == "one robust table: infeasible: not designed (robust=False)"
    assert r.to_dict()["family"] is None and r.to_dict()["family_reason"] == r.family_reason


def test_the_duration_ratio_bounds_every_segment_but_the_shortest():
    """max_duration_ratio: a segment of more than one grid step may last at most ratio x the
    point design at its shortest rope; a one-step segment is always allowed (the search needs one)."""
    d = FastDesign()
    fam = design_family(rope, 1.0, 10.0, resolution_m=0.25, design=d, max_duration_ratio=1.0, max_tables=200, **FKW)
    free = design_family(rope, 1.0, 10.0, resolution_m=0.25, design=FastDesign(), **FKW)
    assert len(fam.segments) > len(free.segments)
    for s in fam.segments:
        point = FastDesign()(widen_bands(rope(s.length_lo_m, s.length_lo_m), INS), **KW)
        if s.length_hi_m - s.length_lo_m > 0.25 + 1e-9:
            assert s.duration_ticks <= point.duration_ticks


def test_the_duration_ratio_bounds_longer_segments_at_ratio_times_the_point_design():
    fam = design_family(rope, 1.0, 10.0, resolution_m=0.25, design=FastDesign(), max_duration_ratio=1.5,
                        max_tables=200, **FKW)
    longer = [s for s in fam.segments if s.length_hi_m - s.length_lo_m > 0.25 + 1e-9]
    assert longer                                   # the bound leaves room for segments of several steps
    for s in longer:
        point = FastDesign()(widen_bands(rope(s.length_lo_m, s.length_lo_m), INS), **KW)
        assert s.duration_ticks <= math.floor(1.5 * point.duration_ticks)


def test_cpu_time_is_the_designs_own():
    import time
    t0 = time.process_time()
    fam = design_family(rope, 1.0, 4.0, resolution_m=0.25, design=FastDesign(),
                        max_duration_ratio=1.5, **FKW)
    r = envelope_report(rope, 1.0, 4.0, resolution_m=0.25, design=FastDesign(), **FKW)
    spent = time.process_time() - t0
    assert 0.0 < fam.design_cpu_s <= spent and 0.0 < r.family.design_cpu_s <= spent
    assert r.family.design_cpu_s <= r.cpu_s <= spent


@pytest.mark.parametrize("call, message", [
    (lambda: widen_bands([(0.0, 1.0)], INS), "0 < low_hz <= high_hz"),
    (lambda: widen_bands([(1.0, 1.0)], 2.0), "insensitivity must be in"),
    (lambda: design_family(rope, 0.0, 4.0, design=FastDesign(), **FKW), "0 < length_min_m < length_max_m"),
    (lambda: design_family(rope, 2.0, 2.0, design=FastDesign(), **FKW), "0 < length_min_m < length_max_m"),
    (lambda: design_family(rope, 1.0, 2.0, design=FastDesign(), **dict(FKW, max_taps=0)), "max_taps"),
    (lambda: design_family(rope, 1.0, 2.0, design=FastDesign(), **dict(FKW, max_delay_ticks=0)),
     "max_delay_ticks"),
])
def test_arguments_out_of_range_are_refused(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_the_smallest_limits_are_allowed():
    """One tap and a one-tick delay limit are valid limits (a designer may meet them or not)."""
    seen = []

    def one(bands, *, vtol, sample_time_s, max_taps, max_delay_ticks, q_bits=15):
        seen.append((max_taps, max_delay_ticks))
        return quantize(zvdd(1.0, 0.0), sample_time_s, q_bits)     # too long: refused by the checks

    with pytest.raises(InfeasibleSpecError, match=r"even one 0.5 m segment at 1-1.5 m: the designer's table "
                                                  r"misses the limits \(worst V [0-9.]+ %, 4 taps, [0-9]+ ticks "
                                                  r"of at most 1\)"):
        design_family(rope, 1.0, 2.0, resolution_m=0.5, design=one, **dict(FKW, max_taps=1, max_delay_ticks=1))
    assert seen == [(1, 1)]
    # the worst V it names is the table's, in percent
    import re
    try:
        design_family(rope, 1.0, 2.0, resolution_m=0.5, design=one, **dict(FKW, max_taps=1, max_delay_ticks=1))
    except InfeasibleSpecError as exc:
        named = float(re.search(r"worst V ([0-9.]+) %", str(exc)).group(1))
    q = quantize(zvdd(1.0, 0.0), DT, 15)
    assert named == pytest.approx(100 * v_of(q, widen_bands(rope(1.0, 1.5), INS)), abs=0.05)



def test_design_table_retries_tighter_when_the_quantized_table_misses(monkeypatch):
    """design_table's second attempt: when the quantized grid design misses vtol, the grid
    designer is asked again for vtol - max_taps / 2**q_bits (room for the gains' rounding),
    with the same search bound (a quarter of the delay limit, s); the table returned is verified
    from its integers."""
    import shapers.multimode as mm
    from shapers import Band, design_table, zvd
    asked = []

    def grid(bands, vtol, step_s, max_taps=None, max_duration_s=None):
        asked.append((vtol, step_s, max_taps, max_duration_s))
        return zvd(3.0 if len(asked) == 1 else 1.0)      # the first misses the band, the second meets it

    monkeypatch.setattr(mm, "design_grid", grid)
    bands = [Band(0.95, 1.05, 0.0)]
    q = design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=8, max_delay_ticks=400, step_ticks=2)
    assert asked == [(0.05, 0.01, 8, 0.5), (pytest.approx(0.05 - 8 / 2 ** 15, abs=1e-15), 0.01, 8, 0.5)]
    assert v_of(q, bands) <= 0.05 and int(q.delays_ticks[-1]) == 200
    asked.clear()
    with pytest.raises(InfeasibleSpecError, match=r"worst V is [0-9.]+ % > 5 %") as exc:
        monkeypatch.setattr(mm, "design_grid", lambda *a, **k: asked.append(1) or zvd(3.0))
        design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=8, max_delay_ticks=400, step_ticks=2)
    assert len(asked) == 2 and f"{100 * exc.value.best_v:.3f} %" in str(exc.value) and exc.value.best_v > 0.05


def test_limits_met_exactly_are_met(monkeypatch):
    """Insensitivity 0 leaves the bands as they are; a designer's table with exactly max_taps
    taps is taken; a resolution of 0 m is refused; no second design is asked for a vtol of 0
    (vtol = max_taps / 2**15 leaves no room for the gains' rounding)."""
    from shapers import Band, design_table
    assert widen_bands([Band(1.0, 2.0)], 0.0) == (Band(1.0, 2.0),)
    d = FastDesign()
    fam = design_family(rope, 1.0, 1.2, resolution_m=0.1, design=d, **dict(FKW, max_taps=4))
    assert {len(s.quantized.delays_ticks) for s in fam.segments} == {4}          # a ZVDD: 4 taps
    with pytest.raises(ValueError, match="resolution_m"):
        design_family(rope, 1.0, 2.0, resolution_m=0.0, design=FastDesign(), **FKW)
    import shapers.multimode as mm
    from shapers import zvd
    asked = []
    monkeypatch.setattr(mm, "design_grid", lambda bands, vtol, *a, **k: asked.append(vtol) or zvd(3.0))
    with pytest.raises(InfeasibleSpecError, match="worst V is"):
        design_table([Band(0.95, 1.05, 0.0)], vtol=8 / 2 ** 15, sample_time_s=0.005, max_taps=8,
                     max_delay_ticks=400, step_ticks=2)
    assert asked == [8 / 2 ** 15]


# ---- what the mutation run of 16 Dec left: frozen results, messages' numbers, exact limits ----

def test_results_are_frozen(fine, report):
    """A family, its segments and the report are values: a field cannot be reassigned."""
    import dataclasses
    fam = fine[0]
    for obj, name in ((fam, "vtol"), (fam.segments[0], "worst_v"), (report, "vtol"), (report.robust, "worst_v")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, name, 0.5)


def test_a_family_built_by_hand_counts_no_designs(fine):
    from shapers.schedule import Family
    fam = Family(fine[0].segments, vtol=VTOL, insensitivity=INS, sample_time_s=DT, resolution_m=0.05)
    assert fam.designs == 0 and fam.design_cpu_s == 0.0 and fam.to_dict()["designs"] == 0


def test_a_length_outside_the_family_names_both_ends(fine):
    fam = fine[0]
    for length_m in (0.5, 10.5):
        with pytest.raises(ValueError, match=r"^length_m [0-9.]+ outside the family's \[1\.0, 10\.0\] m$"):
            fam.segment_for(length_m)


def test_the_delay_limit_message_names_the_shapers_ticks(monkeypatch):
    """A grid design longer than the delay limit is refused at once, naming its own duration in
    s and in ticks (its last tap over the tick, rounded) and the limit."""
    import shapers.multimode as mm
    from shapers import Band, design_table, zvd
    sh = zvd(1.0 / 0.9980)                 # last tap at 0.998 s = 199.6 ticks of 5 ms (the middle one at 99.8)
    monkeypatch.setattr(mm, "design_grid", lambda *a, **k: sh)
    with pytest.raises(InfeasibleSpecError,
                       match=r"^the shortest shaper lasts 0\.998 s = 200 ticks, above the 199-tick delay "
                             r"limit$") as exc:
        design_table([Band(0.45, 0.55)], vtol=0.05, sample_time_s=0.005, max_taps=8, max_delay_ticks=199)
    assert exc.value.best_shaper is sh and math.isnan(exc.value.best_v)


def test_a_last_tap_half_a_tick_past_the_limit_is_not_refused_before_rounding(monkeypatch):
    """The delay check before quantizing allows half a tick: 198.5 ticks rounds (to even) to
    198, inside a 198-tick limit (a tick of 1/256 s makes 198.5 ticks exact in floating point)."""
    import shapers.multimode as mm
    from shapers import Band, design_table, zv
    dt = 1.0 / 256
    sh = zv(1.0 / (2 * 198.5 * dt))
    monkeypatch.setattr(mm, "design_grid", lambda *a, **k: sh)
    f_q = 1.0 / (2 * 198 * dt)             # the quantized ZV's own frequency
    q = design_table([Band(0.99 * f_q, 1.01 * f_q)], vtol=0.05, sample_time_s=dt, max_taps=8,
                     max_delay_ticks=198)
    assert q.delays_ticks.tolist() == [0, 198]


def test_the_search_is_bounded_by_a_quarter_of_the_delay_limit_and_at_least_a_quarter_tick(monkeypatch):
    import shapers.multimode as mm
    from shapers import Band, design_table, zvd
    asked = []
    monkeypatch.setattr(mm, "design_grid",
                        lambda bands, vtol, step_s, max_taps=None, max_duration_s=None:
                        asked.append(max_duration_s) or zvd(1.0))
    for limit in (0, 1, 2):
        with pytest.raises(InfeasibleSpecError, match="delay limit"):
            design_table([Band(0.95, 1.05)], vtol=0.05, sample_time_s=0.005, max_taps=8,
                         max_delay_ticks=limit, step_ticks=1)
    design_table([Band(0.95, 1.05)], vtol=0.05, sample_time_s=0.005, max_taps=8, max_delay_ticks=400,
                 step_ticks=1)                               # zvd(1 Hz) fits: one design
    assert asked == [0.005 / 4, 0.005 / 4, 2 * 0.005 / 4, 400 * 0.005 / 4]


def _ei_q4(monkeypatch):
    """An EI shaper at 0.8 Hz whose Q4 gains round plainly to [5, 7, 4] (worst V 12.5 % on
    0.72-0.88 Hz) and by the LSB search to [4, 8, 4] (2.4 %); with Q4 gains there is no second
    design (vtol - 8 / 16 <= 0)."""
    import shapers.multimode as mm
    from shapers import Band, ei, make_shaper
    bands = [Band(0.72, 0.88, 0.0)]
    e = ei(0.8, 0.05)
    sh = make_shaper(e.amplitudes, e.times_s, bands=bands)
    monkeypatch.setattr(mm, "design_grid", lambda *a, **k: sh)
    plain = quantize(sh, 0.005, 4, improve=False)
    best = quantize(sh, 0.005, 4, improve=True)
    assert plain.gains_q.tolist() == [5, 7, 4] and best.gains_q.tolist() == [4, 8, 4]
    return bands, plain, best


def test_plain_rounding_is_kept_when_it_meets_vtol(monkeypatch):
    from shapers import design_table
    bands, plain, best = _ei_q4(monkeypatch)
    assert v_of(plain, bands) == pytest.approx(0.125, abs=1e-3)
    q = design_table(bands, vtol=0.13, sample_time_s=0.005, max_taps=8, max_delay_ticks=400, q_bits=4)
    assert q.gains_q.tolist() == plain.gains_q.tolist()


def test_the_lsb_search_rescues_a_plain_rounding_that_misses(monkeypatch):
    from shapers import design_table
    bands, plain, best = _ei_q4(monkeypatch)
    assert v_of(best, bands) < 0.05 < v_of(plain, bands)
    q = design_table(bands, vtol=0.05, sample_time_s=0.005, max_taps=8, max_delay_ticks=400, q_bits=4)
    assert q.gains_q.tolist() == best.gains_q.tolist()


def test_a_worst_v_equal_to_vtol_meets_it(monkeypatch):
    """vtol is an upper bound met with equality: in design_table and in the family's check of
    a designer's table (vtol set to exactly the table's own worst V)."""
    from shapers import design_table
    from shapers.schedule import _quantized_worst, _segment
    bands, plain, best = _ei_q4(monkeypatch)
    w = _quantized_worst(plain, bands)
    q = design_table(bands, vtol=w, sample_time_s=0.005, max_taps=8, max_delay_ticks=400, q_bits=4)
    assert q.gains_q.tolist() == plain.gains_q.tolist()
    table = FastDesign()(widen_bands(rope(1.0, 1.1), INS), **KW)
    exact = _segment(1.0, 1.1, table, widen_bands(rope(1.0, 1.1), INS)).worst_v
    fam = design_family(rope, 1.0, 1.1, resolution_m=0.1, design=lambda *a, **k: table,
                        **dict(FKW, vtol=exact))
    assert len(fam.segments) == 1 and fam.segments[0].worst_v == exact


@pytest.mark.parametrize("limit", ["taps", "delay"])
def test_a_designers_table_over_a_limit_is_refused(limit):
    """The family verifies what its designer returns: a table within vtol but with more taps
    or a longer last delay than allowed is refused, whatever the designer claims."""
    table = FastDesign()(widen_bands(rope(1.0, 1.5), INS), **KW)      # a ZVDD: 4 taps
    kw = dict(FKW, max_taps=3) if limit == "taps" else dict(FKW, max_delay_ticks=int(table.duration_ticks) - 1)
    with pytest.raises(InfeasibleSpecError, match="misses the limits"):
        design_family(rope, 1.0, 1.5, resolution_m=0.5, design=lambda *a, **k: table, **kw)


@pytest.mark.parametrize("kw, message", [
    (dict(max_tables=0), "max_tables"), (dict(max_tables=1.5), "max_tables"),
    (dict(max_duration_ratio=0.5), "max_duration_ratio"), (dict(max_duration_ratio=math.inf), "max_duration_ratio"),
    (dict(max_duration_ratio=math.nan), "max_duration_ratio"),
])
def test_family_limits_out_of_range_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        design_family(rope, 1.0, 2.0, design=FastDesign(), **dict(FKW, **kw))


def test_one_table_and_a_ratio_of_one_are_allowed():
    fam = design_family(rope, 1.0, 1.1, resolution_m=0.1, design=FastDesign(), max_tables=1,
                        max_duration_ratio=1.0, **FKW)
    assert len(fam.segments) == 1


def test_the_design_grid_step_keeps_128_steps_across_the_shortest_table():
    """design_step_ticks: k = max(1, m_lb // 128), m_lb the ticks of acos(vtol) / (pi f_low):
    256 ticks give a step of 2, 255 a step of 1 (docs/host.md's figures assume 128)."""
    from shapers import Band
    from shapers.schedule import design_step_ticks
    for m_lb, k in ((255, 1), (256, 2), (383, 2), (384, 3)):
        f_low = math.acos(0.05) / (math.pi * (m_lb + 0.5) * 0.005)
        assert design_step_ticks([Band(f_low, 2 * f_low)], 0.05, 0.005) == k


def test_the_default_table_limit_is_the_firmwares():
    """A family has at most as many tables as the firmware's table set holds (wire.json's build
    default max_tables: the one definition)."""
    from crane_shaper.paths import wire_spec_path
    from shapers.schedule import DEFAULT_MAX_TABLES
    with open(wire_spec_path(), encoding="utf-8") as fh:
        assert DEFAULT_MAX_TABLES == json.load(fh)["build"]["max_tables"]


def test_envelope_worst_names_the_first_length_and_frequency_of_a_tie():
    """Bands that do not change with the rope length give the same V at every length: the worst
    is reported at the shortest rope (the first of the tie)."""
    q = quantize(zvdd(1.0, 0.0), 0.005, 15)
    v, at_m, at_hz = envelope_worst(q, lambda a, b: [(0.6, 0.7, 0.0)], 2.0, 5.0, n_lengths=7)
    assert at_m == 2.0 and at_hz == pytest.approx(0.6) and v > 0.0


def test_a_point_design_that_fails_bounds_its_segments_by_the_delay_limit():
    """With max_duration_ratio, a segment's bound is ratio x the point design at its shortest
    rope; where that point design itself fails, the bound is the delay limit."""
    point_ratio = (1 + INS / 2) / (1 - INS / 2)      # a point's widened band: nothing swept
    limits = []

    def design(bands, *, vtol, sample_time_s, max_taps, max_delay_ticks, q_bits=15):
        lo = min(b.low_hz for b in bands)
        hi = max(b.high_hz for b in bands)
        if abs(hi / lo - point_ratio) < 1e-12:
            raise InfeasibleSpecError("no point design", best_v=math.nan)
        limits.append(max_delay_ticks)
        return FastDesign()(bands, vtol=vtol, sample_time_s=sample_time_s, max_taps=max_taps,
                            max_delay_ticks=max_delay_ticks, q_bits=q_bits)

    fam = design_family(rope, 1.0, 2.0, resolution_m=0.25, design=design, max_duration_ratio=1.0, **FKW)
    assert fam.segments and len(limits) >= 2 and set(limits) == {800}


def test_the_report_gives_a_short_segment_both_its_ends(monkeypatch):
    """A segment's share of the envelope's points is at least 2 (its two ends), even one of
    0.05 m in 9 m (0.5 point)."""
    import shapers.schedule as sched
    from shapers.schedule import _segment
    q = quantize(zvdd(f1_hz(5.0), 0.01), DT, 15)
    segs = (_segment(1.0, 1.05, q, widen_bands(rope(1.0, 1.05), INS)),
            _segment(1.05, 10.0, q, widen_bands(rope(1.05, 10.0), INS)))
    fam = sched.Family(segs, vtol=VTOL, insensitivity=INS, sample_time_s=DT, resolution_m=0.05)
    monkeypatch.setattr(sched, "design_family", lambda *a, **k: fam)
    calls = []
    real = sched.envelope_worst

    def spy(q, over, a_m, b_m, n_lengths=ENVELOPE_POINTS, n_freqs=2001):
        calls.append(n_lengths)
        return real(q, over, a_m, b_m, n_lengths, n_freqs)

    monkeypatch.setattr(sched, "envelope_worst", spy)
    sched.envelope_report(rope, 1.0, 10.0, design=FastDesign(), robust=False, **FKW)
    assert calls[:2] == [2, int(ENVELOPE_POINTS * 8.95 / 9.0)]


def test_envelope_worst_takes_at_least_one_length_and_the_grid_it_is_given():
    q = quantize(zvdd(1.0, 0.0), 0.005, 15)
    over = lambda a, b: [(0.5 / a, 0.6 / a, 0.0)]                       # noqa: E731
    for n in (0, 1):
        v, at_m, at_hz = envelope_worst(q, over, 2.0, 5.0, n_lengths=n)
        assert at_m == 2.0 and v > 0.0                                     # the first length only
    # n_freqs points per band, its ends included: the worst of a 3-point grid is at an end or the middle
    v3, _, hz3 = envelope_worst(q, over, 2.0, 2.0, n_lengths=1, n_freqs=3)
    assert hz3 in (pytest.approx(0.25), pytest.approx(0.275), pytest.approx(0.3))
    f = np.array([0.25, 0.275, 0.3])
    assert v3 == pytest.approx(float(np.max(vibration(q.gains_q / 2 ** 15, q.delays_ticks * 0.005, f, 0.0))))
