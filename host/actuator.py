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
           "ENGAGE_FRAC", "RELEASE_FRAC"]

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


def design_for_actuator(design, block: tb.ActuatorBlock, *, max_taps: int | None = None,
                        ring_ticks: int = tb.DEFAULT_RING_TICKS):
    """``design`` (host.design.Design) made to respect ``block``'s rate limit (:func:`respect_rate_limit`)
    and carrying ``block`` for axis 0; the worst V per band is verified again on the new taps.

    Raises :class:`RateLimitInfeasible` when no smoothing fits ``max_taps`` (default: the
    design's) and ``ring_ticks``.
    """
    import dataclasses

    from shapers.core import worst_vibration
    from shapers.quantize import QuantizedShaper

    q = design.quantized
    scale = max(block["scale_pos_q15"], block["scale_neg_q15"])
    d, g, length = respect_rate_limit(q.delays_ticks, q.gains_q, block["rate_q15_per_tick"], scale,
                                      max_taps=design.max_taps if max_taps is None else max_taps,
                                      ring_ticks=ring_ticks)
    if length > 1:
        nq = QuantizedShaper(np.asarray(d, dtype=np.int64), np.asarray(g, dtype=np.int64), q.sample_time_s,
                             q.q_bits, q.source)
        worst = tuple(float(worst_vibration(nq.as_shaper(), band)) for band in design.spec.bands)
        design = dataclasses.replace(design, quantized=nq, worst_v_quantized=worst,
                                     label=f"{design.label}, smoothed {length} ticks for the rate limit")
    return design.with_actuators([block])
