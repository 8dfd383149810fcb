"""The firmware's actuator compensation from a crane file's valve, and the rate limit in the design.

Two things the host does for the output stage (docs/firmware.md "Actuator compensation"):

* :func:`compensation_block` turns the crane file's ``[actuator]`` (plant.actuator.Actuator:
  dead band and flow gain per side, spool rate limit) into the table set's block for one axis:
  the jump past the band ``D = deadband * 32767``, the scale ``S = (1 - deadband) / gain`` (so
  that a command ``y`` past the band asks for flow ``y``: the valve's flow is
  ``gain (u - deadband) / (1 - deadband)`` and ``u = deadband + y S``), and the rate limit in Q15
  per tick equal to the spool's own (the firmware then never asks faster than the spool moves,
  so what the firmware sends is what the valve does).
* :func:`respect_rate_limit` makes the shaped command of a full-scale joystick step respect that
  rate: each tap delivers ``g_k * S * 32767`` in its tick; when the largest is above the rate the
  shaper is convolved with the shortest boxcar (moving average of ``L`` ticks) that brings every
  tick's part under it. A boxcar's vibration V is at most 1 at every frequency (positive
  impulses summing to one), and V of a convolution is the product, so the worst V on every band
  can only fall; the cost is ``L - 1`` ticks of duration. If no ``L`` fits the build's taps or
  ring, :class:`RateLimitInfeasible` says so (design_and_flash: exit code INFEASIBLE).

Example
-------
>>> from plant.actuator import Actuator
>>> b = compensation_block(Actuator(deadband_pos_frac=0.1, deadband_neg_frac=0.1, rate_limit_fps=20.0), 5000)
>>> b["deadband_pos_q15"], b["scale_pos_q15"], b["rate_q15_per_tick"]
(3277, 29491, 3276)
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from host import table as tb
from host import wire

if TYPE_CHECKING:
    from plant.actuator import Actuator

__all__ = ["compensation_block", "RateLimitInfeasible", "max_part_q15", "respect_rate_limit",
           "spread_oversize_taps", "design_for_actuator", "family_for_actuator", "actuator_from_file",
           "actuator_toml", "ENGAGE_FRAC", "RELEASE_FRAC"]

FS = 32767
#: The hysteresis of the jump: engage at 1 % of full scale, release at 0.5 % (so a command that
#: rounds to a few counts around zero never toggles the jump; zero stays zero exactly).
ENGAGE_FRAC = 0.01
RELEASE_FRAC = ENGAGE_FRAC / 2


class RateLimitInfeasible(ValueError):
    """No shaper within the build's taps and ring keeps its steps within the rate limit."""


def _q15(frac: float) -> int:
    return int(round(frac * FS))


def compensation_block(actuator: "Actuator", tick_us: int) -> tb.ActuatorBlock:
    """The table set's actuator block for a valve (ValueError when the firmware cannot express it).

    Parameters
    ----------
    actuator : plant.actuator.Actuator
        The valve: dead band per side (fraction of spool travel), flow gain per side (fraction of
        full speed at full travel), spool rate limit (full scale per second; inf: none).
    tick_us : int
        The device's tick, us.

    Returns
    -------
    host.table.ActuatorBlock
        Checked against the validator's bounds (:func:`host.table.actuator_block_error`).
    """
    lim = tb.ACTUATOR_LIMITS
    fields = {"engage_q15": _q15(ENGAGE_FRAC), "release_q15": _q15(RELEASE_FRAC)}
    for side, d, g in (("pos", actuator.deadband_pos_frac, actuator.gain_pos),
                       ("neg", actuator.deadband_neg_frac, actuator.gain_neg)):
        fields[f"deadband_{side}_q15"] = _q15(d)
        fields[f"scale_{side}_q15"] = int(round(tb.GAIN_ONE_Q15 * (1.0 - d) / g))
    if math.isfinite(actuator.rate_limit_fps):
        # never faster than the spool (floor), at least one count
        r = max(1, int(math.floor(actuator.rate_limit_fps * tick_us * 1e-6 * FS)))
        fields["rate_q15_per_tick"] = 0 if r >= 2 * FS else r   # no tick changes by more than 2 FS
    else:
        fields["rate_q15_per_tick"] = 0
    b = tb.ActuatorBlock(**fields)
    err = tb.actuator_block_error(b, tick_us)
    if err is not None:
        raise ValueError(f"the crane's [actuator] cannot be compensated by the firmware: {err} "
                         f"(bounds: wire.json table_set.actuator_limits {lim})")
    return b


def max_part_q15(gains_q15: Sequence[int], delays_ticks: Sequence[int], scale_q15: int) -> int:
    """The largest change in one tick of the compensated command for a full-scale step of the
    joystick: the sum of the gains due in one tick (one per tick here: delays are distinct),
    times the scale, of 32767 (Q15 of full scale, rounded up)."""
    g = int(max(gains_q15))
    return -(-g * int(scale_q15) * FS // (tb.GAIN_ONE_Q15 * tb.GAIN_ONE_Q15))


def _boxcar(delays: np.ndarray, gains_q15: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """The taps convolved with ``length`` taps of 1/length at consecutive ticks, Q15 rounded by
    largest remainder so that they sum to exactly 32768."""
    from shapers.quantize import largest_remainder

    span = int(delays[-1]) + length
    w = np.zeros(span)
    for d, g in zip(delays, gains_q15):
        w[int(d):int(d) + length] += float(g) / length
    ticks = np.nonzero(w > 0)[0]
    q = largest_remainder(w[ticks] / w.sum(), tb.GAIN_ONE_Q15)
    keep = q > 0
    return ticks[keep].astype(np.int64), q[keep].astype(np.int64)


def respect_rate_limit(delays_ticks: Sequence[int], gains_q15: Sequence[int], rate_q15_per_tick: int,
                       scale_q15: int, *, max_taps: int, ring_ticks: int) -> tuple[list[int], list[int], int]:
    """Taps whose full-scale step response changes by at most ``rate_q15_per_tick`` per tick.

    Parameters
    ----------
    delays_ticks, gains_q15 : sequence of int
        The designed table (ticks, Q15 summing to 32768).
    rate_q15_per_tick : int
        The firmware's rate limit (0: none, the taps are returned unchanged).
    scale_q15 : int
        The larger side's compensation scale (32768 = 1.0).
    max_taps, ring_ticks : int
        The build's limits.

    Returns
    -------
    (delays, gains, length)
        The taps, and the boxcar length used (1: unchanged).

    Raises
    ------
    RateLimitInfeasible
        No boxcar keeps the steps within the rate and the table within ``max_taps`` and the ring.

    >>> respect_rate_limit([0, 100], [16384, 16384], 4096, 32768, max_taps=32, ring_ticks=1024)
    ([0, 1, 2, 3, 100, 101, 102, 103], [4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096], 4)
    """
    d = np.asarray(delays_ticks, dtype=np.int64)
    g = np.asarray(gains_q15, dtype=np.int64)
    if rate_q15_per_tick <= 0 or max_part_q15(g, d, scale_q15) <= rate_q15_per_tick:
        return [int(v) for v in d], [int(v) for v in g], 1
    length = 2
    while True:
        nd, ng = _boxcar(d, g, length)
        if len(nd) > max_taps or int(nd[-1]) >= ring_ticks:
            raise RateLimitInfeasible(
                f"no shaper keeps its steps within the rate limit {rate_q15_per_tick} Q15/tick "
                f"({rate_q15_per_tick / FS * 1e6 / wire.DEFAULT_TICK_US:.1f} full scale/s at the default tick): "
                f"the largest tap {int(g.max())}/32768 needs a {length}-tick smoothing, "
                f"{len(nd)} taps (max {max_taps}), last delay {int(nd[-1])} (ring {ring_ticks})")
        if max_part_q15(ng, nd, scale_q15) <= rate_q15_per_tick:
            return [int(v) for v in nd], [int(v) for v in ng], length
        length += 1


def spread_oversize_taps(delays_ticks: Sequence[int], gains_q15: Sequence[int], rate_q15_per_tick: int,
                         scale_q15: int, *, max_taps: int, ring_ticks: int) -> tuple[list[int], list[int]]:
    """Taps within the rate limit by the least change: a tap whose part of a full-scale step
    (:func:`max_part_q15`) exceeds ``rate_q15_per_tick`` is spread evenly over the fewest odd
    number of consecutive ticks centred on it (its gain split by largest remainder, added to any
    tap already there), until no tick exceeds the rate. Centred, the spread moves no mass on
    average (the phase of the response changes only to second order in the tick), and where it
    would reach before tick 0 the whole table is delayed instead (a delay changes no V).

    The fallback of :func:`respect_rate_limit` when its boxcar does not fit the build: it adds a
    few taps per oversize tap instead of multiplying the count, but it changes the shaper, so the
    caller verifies V again. The gains still sum to 32768 exactly.

    Parameters and limits as :func:`respect_rate_limit`.

    Raises
    ------
    RateLimitInfeasible
        The spread taps exceed ``max_taps`` or the ring, or the spreading does not settle.

    >>> spread_oversize_taps([0, 100], [24576, 8192], 16383, 32768, max_taps=8, ring_ticks=1024)
    ([0, 1, 2, 101], [8192, 8192, 8192, 8192])
    """
    if rate_q15_per_tick <= 0:
        return [int(v) for v in delays_ticks], [int(v) for v in gains_q15]
    scale = int(scale_q15)
    # the largest gain whose part is within the rate: max_part_q15 is ceil(g * scale * FS / 2^30),
    # and for a whole number r, ceil(x / D) <= r exactly when x <= r * D, so when
    # g <= floor(r * 2^30 / (scale * FS)) (checked against every gain in the tests)
    g_max = rate_q15_per_tick * tb.GAIN_ONE_Q15 * tb.GAIN_ONE_Q15 // (scale * FS)
    if g_max <= 0:
        raise RateLimitInfeasible(f"the rate limit {rate_q15_per_tick} Q15/tick admits no tap at the scale {scale}")
    w: dict[int, int] = {}
    for d, g in zip(delays_ticks, gains_q15):
        w[int(d)] = w.get(int(d), 0) + int(g)
    for _ in range(4 * max_taps + 16):
        over = sorted(t for t, g in w.items() if g > g_max)
        if not over:
            break
        t = over[0]
        g = w.pop(t)
        k = -(-g // g_max)
        k += 1 - k % 2                               # odd: centred on t
        start = t - (k - 1) // 2
        if start < 0:                                # delay the whole table instead
            w = {d - start: v for d, v in w.items()}
            start = 0
        base, extra = divmod(g, k)
        c = (k - 1) // 2
        nearest = sorted(range(k), key=lambda j: (abs(j - c), j))   # the centre, then outward
        for r, j in enumerate(nearest):
            w[start + j] = w.get(start + j, 0) + base + (1 if r < extra else 0)
    else:
        raise RateLimitInfeasible(f"spreading the taps over ticks for the rate limit {rate_q15_per_tick} Q15/tick "
                                  "does not settle")
    delays = sorted(d for d, v in w.items() if v > 0)
    if len(delays) > max_taps or delays[-1] >= ring_ticks:
        raise RateLimitInfeasible(
            f"no shaper keeps its steps within the rate limit {rate_q15_per_tick} Q15/tick: spreading the "
            f"taps over ticks needs {len(delays)} taps (max {max_taps}), last delay {delays[-1]} (ring {ring_ticks})")
    return delays, [w[d] for d in delays]


def _taps_for_rate(delays, gains, block, *, max_taps: int, ring_ticks: int):
    """(delays, gains, how) within ``block``'s rate limit: the boxcar of :func:`respect_rate_limit`
    where it fits (it cannot raise V), else :func:`spread_oversize_taps`; ``how`` names the change
    for the label ("" when none). Raises the boxcar's RateLimitInfeasible when neither fits."""
    scale = max(block["scale_pos_q15"], block["scale_neg_q15"])
    rate = block["rate_q15_per_tick"]
    try:
        d, g, length = respect_rate_limit(delays, gains, rate, scale, max_taps=max_taps, ring_ticks=ring_ticks)
        return d, g, "" if length == 1 else f"smoothed {length} ticks for the rate limit"
    except RateLimitInfeasible as boxcar_exc:
        try:
            d, g = spread_oversize_taps(delays, gains, rate, scale, max_taps=max_taps, ring_ticks=ring_ticks)
        except RateLimitInfeasible:
            raise boxcar_exc from None
        return d, g, "taps spread for the rate limit"


def design_for_actuator(design, block: tb.ActuatorBlock, *, max_taps: int | None = None,
                        ring_ticks: int = tb.DEFAULT_RING_TICKS):
    """``design`` (host.design.Design) made to respect ``block``'s rate limit and carrying ``block``
    for axis 0; the worst V per band is verified again on the new taps. The boxcar of
    :func:`respect_rate_limit` where it fits ``max_taps`` (default: the design's) and
    ``ring_ticks``, else :func:`spread_oversize_taps` (whose V must stay within the design's Vtol).

    Raises :class:`RateLimitInfeasible` when neither fits, or the spread taps exceed Vtol.
    """
    import dataclasses

    from shapers.core import worst_vibration
    from shapers.quantize import QuantizedShaper

    q = design.quantized
    d, g, how = _taps_for_rate(q.delays_ticks, q.gains_q, block,
                               max_taps=design.max_taps if max_taps is None else max_taps, ring_ticks=ring_ticks)
    if how:
        nq = QuantizedShaper(np.asarray(d, dtype=np.int64), np.asarray(g, dtype=np.int64), q.sample_time_s,
                             q.q_bits, q.source)
        worst = tuple(float(worst_vibration(nq.as_shaper(), band)) for band in design.spec.bands)
        if how.startswith("taps spread") and max(worst) > design.spec.vtol * (1 + 1e-9):
            raise RateLimitInfeasible(f"no shaper keeps its steps within the rate limit {block['rate_q15_per_tick']} "
                                      f"Q15/tick: spreading the taps raises the worst V to {100 * max(worst):.2f} % "
                                      f"(Vtol {100 * design.spec.vtol:g} %)")
        design = dataclasses.replace(design, quantized=nq, worst_v_quantized=worst, label=f"{design.label}, {how}")
    return design.with_actuators([block])


#: Where a segment's table spread for the rate limit exceeds the family's Vtol, it is designed
#: again for these fractions of Vtol (then spread and verified against Vtol itself).
REDESIGN_VTOL_FRACTIONS = (0.9, 0.8, 0.7)


def _segment_for_rate(k: int, seg, family, block, *, max_taps: int, ring_ticks: int):
    """One segment of :func:`family_for_actuator`: its table within the rate limit and its V within
    the family's Vtol, designed again with a tighter Vtol where spreading its taps costs too much."""
    import dataclasses

    from shapers.quantize import QuantizedShaper
    from shapers.schedule import InfeasibleSpecError, design_table

    def within(q):
        d, g, how = _taps_for_rate(q.delays_ticks, q.gains_q, block, max_taps=max_taps, ring_ticks=ring_ticks)
        if not how:
            return q, how
        return QuantizedShaper(np.asarray(d, dtype=np.int64), np.asarray(g, dtype=np.int64), q.sample_time_s,
                               q.q_bits, q.source), how

    tol = family.vtol * (1 + 1e-9)
    q, how = within(seg.quantized)
    if not how:
        return seg
    runs = q.as_shaper(bands=seg.bands)
    worst, tried = float(runs.max_worst_v), [f"{how}: {100 * float(runs.max_worst_v):.2f} %"]
    for frac in (1.0,) + REDESIGN_VTOL_FRACTIONS:
        if frac < 1.0:
            try:
                q0 = design_table(seg.bands, vtol=family.vtol * frac, sample_time_s=family.sample_time_s,
                                  max_taps=max_taps, max_delay_ticks=ring_ticks - 1, tap_limited=False)
                q, how = within(q0)
            except (InfeasibleSpecError, RateLimitInfeasible) as exc:
                tried.append(f"Vtol {100 * family.vtol * frac:.1f} %: {str(exc).split(':')[0]}")
                continue
            runs = q.as_shaper(bands=seg.bands)
            worst = float(runs.max_worst_v)
            tried.append(f"Vtol {100 * family.vtol * frac:.1f} %{', ' + how if how else ''}: {100 * worst:.2f} %")
        if worst <= tol:
            return dataclasses.replace(seg, shaper=runs, quantized=q, worst_v=worst)
    raise RateLimitInfeasible(f"no shaper keeps its steps within the rate limit {block['rate_q15_per_tick']} "
                              f"Q15/tick within Vtol {100 * family.vtol:g} %: table {k} ({'; '.join(tried)})")


def family_for_actuator(family, block: tb.ActuatorBlock, *, max_taps: int, ring_ticks: int):
    """A scheduled family (``shapers.Family``) whose every table respects ``block``'s rate limit,
    each changed segment's worst V verified again on its own bands (it must stay within the
    family's Vtol). Segments already within the limit are unchanged.

    Per segment, as :func:`design_for_actuator`: the boxcar of :func:`respect_rate_limit` where
    it fits the build (it cannot raise V: a boxcar's magnitude is at most 1 at every frequency,
    up to the Q15 rounding of the new gains), else :func:`spread_oversize_taps`; where that
    exceeds Vtol, the segment's table is designed again on its own bands for a tighter Vtol
    (:data:`REDESIGN_VTOL_FRACTIONS`), then spread and verified: the table is longer, its
    rope-length range the same.

    Raises :class:`RateLimitInfeasible` when a segment fits neither way, or its V would exceed
    the family's Vtol.

    >>> from shapers.schedule import Family
    >>> fam = Family(segments=(), vtol=0.05, insensitivity=0.1, sample_time_s=0.005, resolution_m=0.01)
    >>> family_for_actuator(fam, tb.ActuatorBlock(rate_q15_per_tick=1000), max_taps=32, ring_ticks=1024).segments
    ()
    """
    import dataclasses

    from shapers.core import worst_vibration
    from shapers.quantize import QuantizedShaper

    segments = []
    for k, seg in enumerate(family.segments):
        segments.append(_segment_for_rate(k, seg, family, block, max_taps=max_taps, ring_ticks=ring_ticks))
    return dataclasses.replace(family, segments=tuple(segments))


def actuator_from_file(path) -> "Actuator":
    """The ``[actuator]`` table of a TOML file (a crane file, or a file of that table alone) as a
    ``plant.Actuator``. ValueError (one line, naming the file) when it cannot be read, has no
    ``[actuator]`` table, or a field is out of range.

    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "valve.toml"
    >>> _ = f.write_text("[actuator]\\ndeadband_pos_frac = 0.1\\ndeadband_neg_frac = 0.1\\n")
    >>> actuator_from_file(f).deadband_pos_frac
    0.1
    """
    import tomllib
    from pathlib import Path

    from plant.actuator import actuator_from_dict

    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"--actuator {p}: cannot read it ({exc.__class__.__name__}: {exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"--actuator {p}: not TOML ({exc})") from None
    table = data.get("actuator")
    if not isinstance(table, dict):
        raise ValueError(f"--actuator {p}: no [actuator] table")
    try:
        return actuator_from_dict(table)
    except ValueError as exc:
        raise ValueError(f"--actuator {p}: {exc}") from None


def actuator_toml(actuator: "Actuator") -> str:
    """The ``[actuator]`` table of a crane file for ``actuator`` (every field; infinite rate
    limit left out), readable by :func:`actuator_from_file`.

    >>> from plant.actuator import Actuator
    >>> print(actuator_toml(Actuator(deadband_pos_frac=0.12)).splitlines()[1])
    deadband_pos_frac = 0.12
    """
    import math
    from dataclasses import fields

    lines = ["[actuator]"]
    for f in fields(actuator):
        v = getattr(actuator, f.name)
        if isinstance(v, float) and not math.isfinite(v):
            continue
        lines.append(f"{f.name} = {v!r}")
    return "\n".join(lines) + "\n"
