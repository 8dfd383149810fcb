"""Scheduled shaper families: one table per rope-length segment, the fewest segments.

A crane hoists: the rope length L sets the first mode (f1 ~ sqrt(g/L) / 2 pi), and the load
it carries moves the second. A *family* splits the hoist range ``[length_min_m,
length_max_m]`` into segments, each with its own table on the device tick that keeps the
residual vibration at or below ``vtol`` over every mode band the crane sweeps while L is in
that segment (all loads, all amplitudes), widened by the insensitivity.

What the crane sweeps comes from a callable, ``bands_over(a_m, b_m) -> Sequence[Band]``: the
bands of L in ``[a_m, b_m]`` (no widening; this module imports nothing of ``plant``). Its
contract: frequencies fall monotonically with L, so the bands of a sub-interval lie inside
the interval's. The load is covered by robustness: the bands of a segment include every
load, so no operator has to tell the crane what it picked up (mode 2 moves with the load).
It costs longer tables (the band of mode 2 is wider). A load index would be a second
argument of the callable (``bands_over`` of one load class) and a family per class.

Each segment's table comes from ``design`` (default :func:`design_table`: the project's
minimum-duration grid design on the tick, quantized and verified, as ``host.design``).

Example
-------
>>> import math
>>> f1_hz = lambda length_m: math.sqrt(9.81 / length_m) / (2 * math.pi)
>>> def bands_over(a_m, b_m):     # one mode, damping 0.01: (low_hz, high_hz, damping)
...     return [(f1_hz(b_m), f1_hz(a_m), 0.01)]
>>> fam = design_family(bands_over, 1.0, 4.0, vtol=0.05, sample_time_s=0.05, max_taps=32,
...                     max_delay_ticks=100, resolution_m=0.5)
>>> fam.breakpoints_m
(1.0, 3.5, 4.0)
>>> all(s.worst_v <= 0.05 and s.duration_ticks <= 100 for s in fam.segments)
True
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from crane_shaper.vocab import DEFAULT_INSENSITIVITY

from .core import Band, InfeasibleSpecError, Shaper, ShaperError, check_vtol, vibration, worst_vibration
from .quantize import QuantizedShaper, quantize

__all__ = ["Segment", "Family", "EnvelopeTable", "EnvelopeReport", "BandsOver", "TableDesign",
           "design_table", "design_family", "envelope_report", "widen_bands", "envelope_worst",
           "DEFAULT_RESOLUTION_M", "DEFAULT_MAX_TABLES", "ENVELOPE_POINTS",
           "DESIGN_GRID_MIN_STEPS", "design_step_ticks"]

#: Length resolution of the segment ends (m): breakpoints lie on ``length_min_m + k *
#: resolution_m`` (and ``length_max_m``). 5 cm is below a hoist encoder's useful accuracy on a
#: 1-10 m hoist and keeps the bisection at about 8 designs per segment.
DEFAULT_RESOLUTION_M = 0.05


def _build_max_tables() -> int:
    """The firmware build's default table set size, read from wire.json (``build.max_tables``,
    its one definition)."""
    from crane_shaper.paths import wire_spec_path
    with open(wire_spec_path(), encoding="utf-8") as fh:
        return int(json.load(fh)["build"]["max_tables"])


#: Most tables of a family: as many as the firmware's table set holds (wire.json's build
#: default; a board built with another CRANE_MAX_TABLES reports its own in INFO).
DEFAULT_MAX_TABLES = _build_max_tables()
#: Rope lengths at which :func:`envelope_worst` evaluates a table over the envelope.
ENVELOPE_POINTS = 91
#: :func:`design_table` designs on a grid of ``k`` ticks with ``k = max(1, m_lb //
#: DESIGN_GRID_MIN_STEPS)``, ``m_lb`` the ticks of ``acos(vtol) / (pi f_low)`` (the undamped
#: lower bound of a shaper's duration): at least this many grid steps span the shortest
#: possible table. Shapers under about 0.6 s on a 5 ms tick stay on the tick itself; a 1-10 m
#: bay crane's 5-10 s tables are designed on 15-30 ms (its LPs shrink k-fold) and come out a
#: few ticks longer than on the tick (docs/host.md has the measured figures).
DESIGN_GRID_MIN_STEPS = 128


class BandsOver(Protocol):
    """``bands_over(a_m, b_m)``: the mode bands (Hz, damping) the crane sweeps for rope lengths
    in ``[a_m, b_m]`` m, all loads and amplitudes, not widened."""

    def __call__(self, a_m: float, b_m: float) -> Sequence[Any]: ...


class TableDesign(Protocol):
    """A segment's designer: the quantized table meeting ``vtol`` on ``bands`` on the tick,
    with at most ``max_taps`` taps and a last delay of at most ``max_delay_ticks``; raises
    :class:`InfeasibleSpecError` when it finds none."""

    def __call__(self, bands: Sequence[Band], *, vtol: float, sample_time_s: float, max_taps: int,
                 max_delay_ticks: int, q_bits: int) -> QuantizedShaper: ...


SweptBand = Any
"""What ``bands_over`` returns per mode: a :class:`Band`, or ``(low_hz, high_hz[, damping])``
with ``low_hz <= high_hz`` (a tuple may have zero width: one rope length, one load)."""


def _band_parts(b: SweptBand) -> tuple[float, float, float]:
    if isinstance(b, Band):
        return b.low_hz, b.high_hz, b.damping
    vals = [float(x) for x in b]
    if len(vals) not in (2, 3) or not 0.0 < vals[0] <= vals[1]:
        raise ValueError(f"bands_over: a band is a Band or (low_hz, high_hz[, damping]) with "
                         f"0 < low_hz <= high_hz, got {b!r}")
    return vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0


def _band_grid(b: SweptBand, n: int) -> tuple[np.ndarray, float]:
    lo, hi, z = _band_parts(b)
    return (np.linspace(lo, hi, n) if hi > lo else np.array([lo])), z


def widen_bands(bands: Sequence[SweptBand], insensitivity: float) -> tuple[Band, ...]:
    """Each band ``[lo, hi]`` widened to ``[(1 - I/2) lo, (1 + I/2) hi]`` (the convention of
    ``shapers.bands_from_modes`` and ``host.design.bands_for_crane``).

    Parameters
    ----------
    bands : sequence of Band or (low_hz, high_hz[, damping])
        Hz, with their damping ratios; a tuple may have zero width.
    insensitivity : float
        I, dimensionless in [0, 2); 0 leaves the bands as they are (a zero-width band is then
        an error: a Band has width).

    Returns
    -------
    tuple of Band

    Examples
    --------
    >>> [(round(b.low_hz, 3), round(b.high_hz, 3)) for b in widen_bands([Band(1.0, 2.0)], 0.4)]
    [(0.8, 2.4)]
    """
    if not 0.0 <= insensitivity < 2.0:
        raise ValueError(f"insensitivity must be in [0, 2), got {insensitivity!r}")
    k_lo, k_hi = 1.0 - insensitivity / 2.0, 1.0 + insensitivity / 2.0
    parts = [_band_parts(b) for b in bands]
    return tuple(Band(lo * k_lo, hi * k_hi, z) for lo, hi, z in parts)


def design_step_ticks(bands: Sequence[Band], vtol: float, sample_time_s: float) -> int:
    """The grid step (ticks) :func:`design_table` designs on: ``max(1, m_lb //
    DESIGN_GRID_MIN_STEPS)`` with ``m_lb = floor(acos(vtol) / (pi f_low) / sample_time_s)``.

    Parameters
    ----------
    bands : sequence of Band
        Hz; ``f_low`` is the lowest band edge.
    vtol : float
        Fraction.
    sample_time_s : float
        The device tick, s.

    Returns
    -------
    int
        Ticks, >= 1.

    Examples
    --------
    >>> design_step_ticks([Band(0.8, 1.2)], 0.05, 0.005)      # 0.8 Hz: about 0.6 s, on the tick
    1
    >>> design_step_ticks([Band(0.116, 0.2), Band(0.38, 1.4)], 0.05, 0.005)   # a 10 m rope
    6
    """
    f_low = min(b.low_hz for b in bands)
    m_lb = int(math.floor(math.acos(vtol) / (math.pi * f_low) / float(sample_time_s)))
    return max(1, m_lb // DESIGN_GRID_MIN_STEPS)


def design_table(bands: Sequence[Band], *, vtol: float, sample_time_s: float, max_taps: int,
                 max_delay_ticks: int, q_bits: int = 15, step_ticks: int | None = None,
                 tap_limited: bool = True) -> QuantizedShaper:
    """The project's table for ``bands``: minimum-duration grid design, quantized to the tick.

    ``design_grid`` (the LP: globally minimum duration on its grid; its LP proves shorter
    durations infeasible there) on a grid of ``step_ticks`` ticks (default
    :func:`design_step_ticks`: the tick itself for short shapers; a few ticks for shapers of
    seconds, whose LPs would otherwise have thousands of columns), quantized to Q``q_bits``
    gains (plain rounding, then the LSB search) and verified per band; if the quantized table
    misses ``vtol``, designed again for ``vtol - max_taps / 2**q_bits`` (one LSB per tap: the
    most rounding can move V), as ``host.design.design`` does. On a grid of k ticks the table is
    the shortest with its taps on multiples of k ticks (never shorter than on the tick itself), and
    every tap still on the tick.

    Parameters
    ----------
    bands : sequence of Band
        Hz, damping.
    vtol : float
        Fraction.
    sample_time_s : float
        The device tick, s.
    max_taps : int
        Tap limit.
    max_delay_ticks : int
        Largest allowed last delay, ticks (a longer minimum-duration shaper is infeasible).
    q_bits : int
        Fractional bits of the gains.
    step_ticks : int, optional
        The design grid's step, ticks (>= 1); default :func:`design_step_ticks`.
    tap_limited : bool
        When the minimum-duration design needs more than ``max_taps`` taps: True runs
        ``design_grid``'s tap-limited search (a heuristic of up to 20 s and a multi-start
        continuous design, finding a longer table with fewer taps, or not); False calls the
        spec infeasible at once (exact: the LP's minimum-duration table has too many taps), as
        a family's segment search does: a shorter segment is then tried, with a shorter table.

    Returns
    -------
    QuantizedShaper
        Verified: worst V of its taps <= ``vtol`` on every band.

    Raises
    ------
    InfeasibleSpecError
        No table within the limits meets ``vtol`` (``best_v`` is the best found).

    Examples
    --------
    >>> q = design_table([Band(0.8, 1.2)], vtol=0.05, sample_time_s=0.01, max_taps=8,
    ...                  max_delay_ticks=200)
    >>> int(q.gains_q.sum()), q.n_taps <= 8
    (32768, True)
    """
    from .multimode import design_grid

    dt = float(sample_time_s)
    if step_ticks is None:
        step_ticks = design_step_ticks(bands, vtol, dt)
    if int(step_ticks) != step_ticks or step_ticks < 1:
        raise ValueError(f"step_ticks must be an integer >= 1, got {step_ticks!r}")
    step_s = int(step_ticks) * dt
    # the grid search stops near 4 x max_duration_s / step_s + 10 steps: bound it at the limit
    cap_s = max(max_delay_ticks, 1) * dt / 4.0
    worst = math.inf
    for design_vtol in (vtol, vtol - max_taps / 2.0 ** q_bits):
        if design_vtol <= 0:
            break
        try:
            sh = design_grid(list(bands), design_vtol, step_s, max_taps=max_taps if tap_limited else None,
                             max_duration_s=cap_s)
        except ValueError as exc:       # e.g. a band too low for the grid search's tick count
            raise InfeasibleSpecError(f"no grid design: {exc}", best_v=math.nan) from None
        if not tap_limited and sh.n_impulses > max_taps:
            raise InfeasibleSpecError(f"the minimum-duration table needs {sh.n_impulses} taps, above the "
                                      f"{max_taps}-tap limit", best_v=math.nan, best_shaper=sh)
        if sh.times_s[-1] / dt > max_delay_ticks + 0.5:
            raise InfeasibleSpecError(
                f"the shortest shaper lasts {sh.duration_s:.3f} s = {int(round(sh.times_s[-1] / dt))} "
                f"ticks, above the {max_delay_ticks}-tick delay limit", best_v=math.nan, best_shaper=sh)
        for improve in (False, True):
            q = quantize(sh, sample_time_s=dt, q_bits=q_bits, improve=improve)
            worst = _quantized_worst(q, bands)
            if worst <= vtol and q.n_taps <= max_taps and q.duration_ticks <= max_delay_ticks:
                return q
    raise InfeasibleSpecError(f"quantized to the tick and Q{q_bits} gains the table's worst V is "
                              f"{100 * worst:.3f} % > {100 * vtol:.3g} %", best_v=worst)


def _quantized_worst(q: QuantizedShaper, bands: Sequence[Band]) -> float:
    a = q.gains_q.astype(float) / float(2 ** q.q_bits)
    t = q.delays_ticks.astype(float) * q.sample_time_s
    return max(float(worst_vibration((a, t), b)) for b in bands)


@dataclass(frozen=True)
class Segment:
    """One table of a family: rope lengths ``[length_lo_m, length_hi_m]`` (m), the shaper the
    device runs (``quantized`` as floats, verified on ``bands``), the bands it is verified on
    (the crane's sweep over the segment widened by the insensitivity; Hz) and its worst V
    there (fraction)."""

    length_lo_m: float
    length_hi_m: float
    shaper: Shaper
    bands: tuple[Band, ...]
    worst_v: float
    quantized: QuantizedShaper

    @property
    def duration_s(self) -> float:
        """Time of the last tap, s."""
        return float(self.shaper.duration_s)

    @property
    def duration_ticks(self) -> int:
        """Last delay, ticks."""
        return int(self.quantized.duration_ticks)

    def to_dict(self) -> dict[str, Any]:
        """JSON object: lengths (m), duration (s, ticks), taps, worst V, bands and the table."""
        return {"length_lo_m": self.length_lo_m, "length_hi_m": self.length_hi_m,
                "duration_s": self.duration_s, "duration_ticks": self.duration_ticks,
                "num_taps": int(self.quantized.n_taps), "worst_v": self.worst_v,
                "bands": [b.to_dict() for b in self.bands],
                "table": {"delays_ticks": [int(x) for x in self.quantized.delays_ticks],
                          "gains_q": [int(x) for x in self.quantized.gains_q],
                          "q_bits": int(self.quantized.q_bits),
                          "tick_us": int(round(self.quantized.sample_time_s * 1e6))}}


@dataclass(frozen=True)
class Family:
    """A scheduled family: segments in increasing rope length, covering the range exactly.

    ``designs`` counts the calls of the designer (the bisection's cost), ``design_cpu_s`` their
    process CPU time (s).
    """

    segments: tuple[Segment, ...]
    vtol: float
    insensitivity: float
    sample_time_s: float
    resolution_m: float
    designs: int = 0
    design_cpu_s: float = 0.0

    @property
    def breakpoints_m(self) -> tuple[float, ...]:
        """Segment ends, m: ``length_min_m``, each boundary, ``length_max_m`` (increasing)."""
        return (self.segments[0].length_lo_m,) + tuple(s.length_hi_m for s in self.segments)

    def segment_for(self, length_m: float) -> Segment:
        """The segment whose table runs at ``length_m`` (m); a breakpoint belongs to the
        longer-rope segment, as a sensor reading would switch there."""
        bp = self.breakpoints_m
        if not bp[0] <= length_m <= bp[-1]:
            raise ValueError(f"length_m {length_m} outside the family's [{bp[0]}, {bp[-1]}] m")
        k = int(np.searchsorted(np.asarray(bp[1:-1]), length_m, side="right"))
        return self.segments[k]

    def to_dict(self) -> dict[str, Any]:
        """JSON object: parameters, breakpoints (m) and every segment."""
        return {"vtol": self.vtol, "insensitivity": self.insensitivity,
                "tick_us": int(round(self.sample_time_s * 1e6)), "resolution_m": self.resolution_m,
                "breakpoints_m": list(self.breakpoints_m), "designs": self.designs,
                "segments": [s.to_dict() for s in self.segments]}


def design_family(bands_over: BandsOver, length_min_m: float, length_max_m: float, *, vtol: float,
                  sample_time_s: float, max_taps: int, max_delay_ticks: int,
                  max_tables: int = DEFAULT_MAX_TABLES, resolution_m: float = DEFAULT_RESOLUTION_M,
                  insensitivity: float = DEFAULT_INSENSITIVITY, q_bits: int = 15,
                  design: TableDesign = design_table,
                  max_duration_ratio: float | None = None) -> Family:
    """The fewest rope-length segments whose tables each meet ``vtol`` (greedy cover).

    With ``max_duration_ratio`` k, a segment [a, b] must also have a table no longer than k
    times the point design at its shortest rope a (``bands_over(a, a)``): then no rope length
    of the envelope waits more than k times as long as the best table for that length alone
    would make it (the point design's duration grows with the rope length), and the family
    is not one long robust table stretched over short ropes. The constraint keeps the
    monotonicity below: a sub-interval [a', b'] with a' >= a has a table at most as long, and
    the point design at a' is at least as long as at a. A segment of one grid step is always
    accepted (it cannot be split).

    From ``length_min_m``, each segment is extended as far as a table still meets ``vtol``
    over ``widen_bands(bands_over(lo, hi), insensitivity)`` within the tap and delay limits:
    over the grid ``length_min_m + k * resolution_m`` (plus ``length_max_m``), a galloping
    search (ends 1, 2, 4, ... grid steps on: the short segments, cheap designs, first) and
    then bisection find the last feasible end.

    Why greedy is fewest (P(a, b): a table exists for [a, b]): bands of [a', b'] inside [a, b]
    lie inside the bands of [a, b], so P(a, b) implies P(a', b') (the same table), and
    feasibility is monotone, which the bisection needs. For any feasible grid cover with ends
    c_1 < c_2 < ..., greedy's ends satisfy b_k >= c_k by induction: b_1 >= c_1 as greedy takes
    the largest feasible end, and [b_{k-1}, c_k] inside [c_{k-1}, c_k] is feasible, so b_k >= c_k;
    hence greedy reaches ``length_max_m`` in no more segments than any grid cover.
    (Exact for a designer whose "infeasible" is a proof, as the LP's is; the tap-limited
    heuristic that runs when a design has more than ``max_taps`` taps is not, and every
    segment's table is verified whatever the designer.)

    Parameters
    ----------
    bands_over : callable
        ``bands_over(a_m, b_m) -> Sequence[Band]``: what the crane sweeps for L in [a, b] m.
    length_min_m, length_max_m : float
        The hoist range, m, ``0 < min < max``.
    vtol : float
        Tolerated residual vibration, fraction.
    sample_time_s : float
        Device tick, s.
    max_taps : int
        Taps per table.
    max_delay_ticks : int
        Largest last delay of a table, ticks (the firmware's ring length minus one).
    max_tables : int
        Most segments (the firmware's table set size).
    resolution_m : float
        Breakpoint grid, m.
    insensitivity : float
        Widening I of the swept bands, in [0, 2) (default the project's one, 0.4).
    q_bits : int
        Fractional bits of the gains (15: the firmware's Q15).
    design : callable
        The segment designer (:class:`TableDesign`; default :func:`design_table`).
    max_duration_ratio : float or None
        k >= 1 above, or None: fewest segments with no bound on their length.

    Returns
    -------
    Family

    Raises
    ------
    InfeasibleSpecError
        Even a segment of ``resolution_m`` at some length has no table, or more than
        ``max_tables`` segments are needed.
    ValueError
        A parameter out of range.

    Examples
    --------
    See the module's example.
    """
    vtol = check_vtol(vtol)
    lo_m, hi_m = float(length_min_m), float(length_max_m)
    if not (math.isfinite(lo_m) and math.isfinite(hi_m) and 0.0 < lo_m < hi_m):
        raise ValueError(f"need 0 < length_min_m < length_max_m (m), got {length_min_m}, {length_max_m}")
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise ValueError(f"resolution_m must be > 0 (m), got {resolution_m}")
    if int(max_tables) != max_tables or max_tables < 1:
        raise ValueError(f"max_tables must be an integer >= 1, got {max_tables}")
    if int(max_taps) != max_taps or max_taps < 1:
        raise ValueError(f"max_taps must be an integer >= 1, got {max_taps}")
    if int(max_delay_ticks) != max_delay_ticks or max_delay_ticks < 1:
        raise ValueError(f"max_delay_ticks must be an integer >= 1, got {max_delay_ticks}")
    n_grid = int(math.ceil((hi_m - lo_m) / resolution_m - 1e-9))
    grid = [lo_m + k * resolution_m for k in range(n_grid)] + [hi_m]   # grid[-1] = hi_m exactly
    if max_duration_ratio is not None and not (math.isfinite(max_duration_ratio) and max_duration_ratio >= 1.0):
        raise ValueError(f"max_duration_ratio must be >= 1 or None, got {max_duration_ratio}")
    cache: dict[tuple[int, int], Segment | None] = {}
    reasons: dict[tuple[int, int], str] = {}
    cpu = [0.0]
    point_ticks: dict[int, int] = {}

    def point(i: int) -> int:
        """Ticks of the point design at grid[i] (the segment's shortest rope)."""
        if i not in point_ticks:
            bands = widen_bands(bands_over(grid[i], grid[i]), insensitivity)
            t0 = time.process_time()
            try:
                point_ticks[i] = int(design(bands, vtol=vtol, sample_time_s=sample_time_s, max_taps=int(max_taps),
                                            max_delay_ticks=int(max_delay_ticks), q_bits=q_bits).duration_ticks)
            except ShaperError:
                point_ticks[i] = int(max_delay_ticks)
            finally:
                cpu[0] += time.process_time() - t0
        return point_ticks[i]

    def attempt(i: int, j: int) -> Segment | None:
        """The segment [grid[i], grid[j]] with its verified table, or None (remembered)."""
        if (i, j) not in cache:
            limit = int(max_delay_ticks)
            if max_duration_ratio is not None and j > i + 1:   # the ratio bound as a delay limit
                limit = min(limit, int(math.floor(max_duration_ratio * point(i))))
            bands = widen_bands(bands_over(grid[i], grid[j]), insensitivity)
            t0 = time.process_time()
            try:
                q = design(bands, vtol=vtol, sample_time_s=sample_time_s, max_taps=int(max_taps),
                           max_delay_ticks=limit, q_bits=q_bits)
                seg = _segment(grid[i], grid[j], q, bands)
                ok = (seg.worst_v <= vtol and q.n_taps <= max_taps
                      and q.duration_ticks <= limit)
                if not ok:
                    reasons[(i, j)] = (f"the designer's table misses the limits (worst V "
                                       f"{100 * seg.worst_v:.3f} %, {q.n_taps} taps, "
                                       f"{q.duration_ticks} ticks of at most {limit})")
                cache[(i, j)] = seg if ok else None
            except ShaperError as exc:      # InfeasibleSpecError, or the optimiser gave up
                reasons[(i, j)] = str(exc)
                cache[(i, j)] = None
            finally:
                cpu[0] += time.process_time() - t0
        return cache[(i, j)]

    segments: list[Segment] = []
    i = 0
    last = len(grid) - 1
    while i < last:
        if len(segments) == max_tables:
            raise InfeasibleSpecError(
                f"more than max_tables = {max_tables} segments are needed: the first {max_tables} "
                f"cover {lo_m:g}-{grid[i]:g} m of {lo_m:g}-{hi_m:g} m", best_v=math.nan)
        best = attempt(i, i + 1)
        if best is None:
            raise InfeasibleSpecError(
                f"no table for even one {resolution_m:g} m segment at {grid[i]:g}-{grid[i + 1]:g} m: "
                f"{reasons[(i, i + 1)]}", best_v=math.nan)
        # galloping, then bisection; invariant: [i, j_ok] feasible, [i, j_bad] not (or past the end)
        j_ok, j_bad, step = i + 1, last + 1, 1
        while j_ok < last:
            j = min(j_ok + step, last)
            seg = attempt(i, j)
            if seg is None:
                j_bad = j
                break
            j_ok, best, step = j, seg, 2 * step
        while j_bad - j_ok > 1:
            mid = (j_ok + j_bad) // 2
            seg = attempt(i, mid)
            if seg is None:
                j_bad = mid
            else:
                j_ok, best = mid, seg
        segments.append(best)
        i = j_ok
    return Family(tuple(segments), vtol=vtol, insensitivity=float(insensitivity),
                  sample_time_s=float(sample_time_s), resolution_m=float(resolution_m),
                  designs=len(cache), design_cpu_s=cpu[0])


def _segment(a_m: float, b_m: float, q: QuantizedShaper, bands: tuple[Band, ...]) -> Segment:
    runs = q.as_shaper(bands=bands)
    return Segment(a_m, b_m, runs, bands, float(runs.max_worst_v), q)


def envelope_worst(q: QuantizedShaper, bands_over: BandsOver, length_lo_m: float, length_hi_m: float,
                   n_lengths: int = ENVELOPE_POINTS, n_freqs: int = 2001) -> tuple[float, float, float]:
    """Worst V of a table over the crane's own bands (no widening) for rope lengths in a range.

    At ``n_lengths`` lengths from ``length_lo_m`` to ``length_hi_m`` (m) the bands
    ``bands_over(L, L)`` (every load and amplitude at that L) are sampled at ``n_freqs`` points.

    Returns
    -------
    (float, float, float)
        The worst V (fraction), the rope length (m) and the frequency (Hz) where it is (on a
        tie, the shortest such length and the lowest frequency).

    Examples
    --------
    >>> from shapers import zv
    >>> q = quantize(zv(1.0), 0.005, 15)
    >>> v, at_m, at_hz = envelope_worst(q, lambda a, b: [(0.9 / b, 1.1 / a)], 1.0, 1.0, 1)
    >>> round(v, 3), at_m
    (0.156, 1.0)
    """
    a = q.gains_q.astype(float) / float(2 ** q.q_bits)
    t = q.delays_ticks.astype(float) * q.sample_time_s
    worst = (-1.0, math.nan, math.nan)
    for length_m in np.linspace(length_lo_m, length_hi_m, max(int(n_lengths), 1)):
        for b in bands_over(float(length_m), float(length_m)):
            f, z = _band_grid(b, n_freqs)
            v = vibration(a, t, f, z)
            k = int(np.argmax(v))
            if v[k] > worst[0]:
                worst = (float(v[k]), float(length_m), float(f[k]))
    return worst


@dataclass(frozen=True)
class EnvelopeTable:
    """One single table for a whole envelope, or why there is none.

    ``duration_s`` is None when infeasible (``reason`` says why); ``worst_v`` is its worst V
    over the crane's own bands across the envelope (fraction), at ``worst_at_length_m`` (m)
    and ``worst_at_hz`` (Hz); ``designed_for_m``: the length range it was designed for.
    """

    what: str
    designed_for_m: tuple[float, float]
    duration_s: float | None
    num_taps: int | None
    worst_v: float | None
    worst_at_length_m: float | None
    worst_at_hz: float | None
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON object of the fields."""
        return {"what": self.what, "designed_for_m": list(self.designed_for_m),
                "duration_s": self.duration_s, "num_taps": self.num_taps, "worst_v": self.worst_v,
                "worst_at_length_m": self.worst_at_length_m, "worst_at_hz": self.worst_at_hz,
                "reason": self.reason}


@dataclass(frozen=True)
class EnvelopeReport:
    """The same envelope three ways: the scheduled family (or why not), one robust table for
    the whole range, the one table designed at mid-envelope.

    ``family_worst``: per segment (worst V, at length m, at Hz) over the crane's own bands.
    """

    length_min_m: float
    length_max_m: float
    vtol: float
    family: Family | None
    family_reason: str | None
    family_worst: tuple[tuple[float, float, float], ...]
    robust: EnvelopeTable
    mid: EnvelopeTable
    cpu_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON object: the family (``None`` with ``family_reason``), robust and mid tables."""
        fam = None if self.family is None else self.family.to_dict()
        if fam is not None:
            for seg, (v, at_m, at_hz) in zip(fam["segments"], self.family_worst):
                seg.update(envelope_worst_v=v, envelope_worst_at_length_m=at_m,
                           envelope_worst_at_hz=at_hz)
        return {"length_min_m": self.length_min_m, "length_max_m": self.length_max_m,
                "vtol": self.vtol, "family": fam, "family_reason": self.family_reason,
                "robust": self.robust.to_dict(), "mid": self.mid.to_dict(), "cpu_s": self.cpu_s}

    def lines(self) -> list[str]:
        """The side-by-side text, one line per table."""
        out = [f"envelope {self.length_min_m:g}-{self.length_max_m:g} m, vtol {100 * self.vtol:g} %"]
        if self.family is None:
            out.append(f"scheduled family: infeasible: {self.family_reason}")
        else:
            segs = self.family.segments
            out.append(f"scheduled family: {len(segs)} segments, "
                       f"{self.family.designs} designs, {self.family.design_cpu_s:.1f} s CPU")
            for s, (v, at_m, _) in zip(segs, self.family_worst):
                out.append(f"  {s.length_lo_m:6.3f}-{s.length_hi_m:6.3f} m: {s.quantized.n_taps} taps, "
                           f"{s.duration_s:.3f} s, worst V {100 * s.worst_v:.2f} % (widened bands), "
                           f"{100 * v:.2f} % on the crane's bands")
        for t in (self.robust, self.mid):
            if t.duration_s is None:
                out.append(f"{t.what}: infeasible: {t.reason}")
            else:
                out.append(f"{t.what}: {t.num_taps} taps, {t.duration_s:.3f} s, worst V over the "
                           f"envelope {100 * t.worst_v:.2f} % at {t.worst_at_length_m:.3f} m, "
                           f"{t.worst_at_hz:.4f} Hz")
        return out


def envelope_report(bands_over: BandsOver, length_min_m: float, length_max_m: float, *, vtol: float,
                    sample_time_s: float, max_taps: int, max_delay_ticks: int,
                    max_tables: int = DEFAULT_MAX_TABLES, resolution_m: float = DEFAULT_RESOLUTION_M,
                    insensitivity: float = DEFAULT_INSENSITIVITY, q_bits: int = 15,
                    design: TableDesign = design_table,
                    mid_length_m: float | None = None, robust: bool = True) -> EnvelopeReport:
    """The scheduled family, one robust table and the mid-envelope table, side by side.

    Parameters are :func:`design_family`'s; ``mid_length_m`` is where the mid-envelope table
    is designed (default the middle of the range, m), for ``bands_over(mid, mid)`` widened.
    The robust table is designed for ``bands_over(min, max)`` widened, under the same limits
    (``robust=False``: not designed, its ``reason`` says so; it is the slowest design).
    Every table's worst V over the envelope is taken on the crane's own (not widened) bands
    at :data:`ENVELOPE_POINTS` lengths (:func:`envelope_worst`).

    Returns
    -------
    EnvelopeReport

    Examples
    --------
    >>> import math
    >>> f = lambda L: math.sqrt(9.81 / L) / (2 * math.pi)
    >>> over = lambda a, b: [(f(b), f(a), 0.01)]
    >>> r = envelope_report(over, 1.0, 4.0, vtol=0.05, sample_time_s=0.02, max_taps=16,
    ...                     max_delay_ticks=400, resolution_m=1.5)
    >>> r.mid.worst_v > r.vtol, r.robust.worst_v <= r.vtol
    (True, True)
    """
    t0 = time.process_time()
    lo_m, hi_m = float(length_min_m), float(length_max_m)
    kw = dict(vtol=vtol, sample_time_s=sample_time_s, max_taps=int(max_taps),
              max_delay_ticks=int(max_delay_ticks), q_bits=q_bits)
    family, family_reason = None, None
    try:
        family = design_family(bands_over, lo_m, hi_m, max_tables=max_tables, resolution_m=resolution_m,
                               insensitivity=insensitivity, design=design, **kw)
    except InfeasibleSpecError as exc:
        family_reason = str(exc)
    family_worst: tuple[tuple[float, float, float], ...] = ()
    if family is not None:
        family_worst = tuple(envelope_worst(s.quantized, bands_over, s.length_lo_m, s.length_hi_m,
                                            n_lengths=max(2, int(ENVELOPE_POINTS * (s.length_hi_m - s.length_lo_m)
                                                                 / (hi_m - lo_m))))
                             for s in family.segments)

    def single(what: str, a_m: float, b_m: float) -> EnvelopeTable:
        try:
            q = design(widen_bands(bands_over(a_m, b_m), insensitivity), **kw)
        except ShaperError as exc:
            return EnvelopeTable(what, (a_m, b_m), None, None, None, None, None, reason=str(exc))
        v, at_m, at_hz = envelope_worst(q, bands_over, lo_m, hi_m)
        return EnvelopeTable(what, (a_m, b_m), float(q.duration_ticks * q.sample_time_s), int(q.n_taps),
                             v, at_m, at_hz)

    mid = 0.5 * (lo_m + hi_m) if mid_length_m is None else float(mid_length_m)
    robust = (single("one robust table", lo_m, hi_m) if robust else
              EnvelopeTable("one robust table", (lo_m, hi_m), None, None, None, None, None,
                            reason="not designed (robust=False)"))
    mid_table = single(f"mid-envelope table ({mid:g} m)", mid, mid)
    return EnvelopeReport(lo_m, hi_m, float(vtol), family, family_reason, family_worst, robust,
                          mid_table, cpu_s=time.process_time() - t0)
