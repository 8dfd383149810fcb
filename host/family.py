"""Scheduled families for a crane with an envelope: what each rope-length segment must cancel,
the family design, and the table set the board runs.

A crane file with an ``[envelope]`` (``plant.Envelope``) hoists its link 1 between
``length_min_m`` and ``length_max_m`` and may carry any of its loads. :func:`crane_bands_over`
turns it into the ``bands_over(a_m, b_m)`` that :func:`shapers.design_family` splits into
segments: for rope lengths in ``[a, b]`` and every load, the range each mode's frequency sweeps
between small swing and ``max_amplitude_deg`` (``plant.amplitude_bands``), not yet widened by
the insensitivity (the family design widens). :func:`design_crane_family` designs the family on
a target's tick and limits and :func:`family_set` encodes it as the board's table set
(``wire.json`` ``table_set``), with the rope-length source and the table used on a rope fault.

The load is covered by robustness, not selected: every segment's bands hold every load of the
envelope (an operator does not tell the crane what it picked up, and the second mode moves with
the load), at the price of longer shapers than a per-load table would need.

Example
-------
>>> import plant
>>> over = crane_bands_over(plant.preset("bay"), max_amplitude_deg=None)
>>> [(round(lo, 3), round(hi, 3)) for lo, hi, _ in over(9.0, 10.0)]
[(0.145, 0.167), (0.476, 1.18)]
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

if TYPE_CHECKING:
    import plant
    from shapers import Family

#: Rope lengths on which the linear modes are tabulated (per load): bands over an interval take
#: the extremes over its grid points and its two ends, so a sub-interval's bands lie inside the
#: interval's (the monotonicity the greedy cover relies on).
GRID_POINTS = 241
#: Rope lengths (log-spaced) at which the amplitude sweep of each mode is simulated; in between,
#: the sweep's ratio to the linear frequency is interpolated in log length.
AMPLITUDE_NODES = 5


def _check_envelope(crane: "plant.Crane") -> "plant.Envelope":
    env = getattr(crane, "envelope", None)
    if env is None:
        raise ValueError(f"crane {crane.name!r} has no [envelope]: a family needs the hoisted length range")
    return env


@dataclass(frozen=True)
class _Sweeps:
    """Per load, the amplitude sweep as ratios to the linear frequency at some rope lengths."""

    log_lengths: np.ndarray            # (n_nodes,)
    lo_ratio: np.ndarray               # (n_nodes, n_loads, 2), <= 1
    hi_ratio: np.ndarray               # (n_nodes, n_loads, 2), >= 1


def _amplitude_sweeps(crane: "plant.Crane", max_amplitude_deg: float | None, loads: Sequence[Any]) -> _Sweeps:
    import plant

    env = _check_envelope(crane)
    nodes = np.geomspace(env.length_min_m, env.length_max_m, AMPLITUDE_NODES)
    lo = np.ones((nodes.size, len(loads), 2))
    hi = np.ones((nodes.size, len(loads), 2))
    if max_amplitude_deg is not None:
        for i, length in enumerate(nodes):
            for k, load in enumerate(loads):
                c = plant.configure(crane, float(length), load)
                f_lin = np.asarray(plant.linear_modes(c).frequencies_hz, dtype=float)
                for m, (b_lo, b_hi) in enumerate(plant.amplitude_bands(c, max_amplitude_deg=max_amplitude_deg)):
                    lo[i, k, m] = min(b_lo, f_lin[m]) / f_lin[m]
                    hi[i, k, m] = max(b_hi, f_lin[m]) / f_lin[m]
    return _Sweeps(np.log(nodes), lo, hi)


def _interp_ratio(sw: _Sweeps, which: np.ndarray, lengths_m: np.ndarray) -> np.ndarray:
    """Ratios (n_lengths, n_loads, 2) at ``lengths_m``, linear in log length between nodes."""
    x = np.log(lengths_m)
    out = np.empty((x.size,) + which.shape[1:])
    for k in range(which.shape[1]):
        for m in range(which.shape[2]):
            out[:, k, m] = np.interp(x, sw.log_lengths, which[:, k, m])
    return out


def crane_bands_over(crane: "plant.Crane", *, max_amplitude_deg: float | None = None,
                     loads: Sequence[Any] | None = None) -> Callable[[float, float], list[tuple[float, float, float]]]:
    """The mode bands a crane with an envelope sweeps over a rope-length interval.

    Parameters
    ----------
    crane : plant.Crane
        A crane with an ``[envelope]``.
    max_amplitude_deg : float or None
        Largest swing the bands cover, deg (``plant.amplitude_bands``, simulated at
        ``AMPLITUDE_NODES`` rope lengths per load); None: the linear frequencies only.
    loads : sequence, optional
        The loads to cover (names or ``plant.Load``); default every load of the envelope.

    Returns
    -------
    callable
        ``bands_over(a_m, b_m)`` -> ``[(low_hz, high_hz, damping), ...]`` lowest mode first:
        per mode the extremes over every load at the tabulated rope lengths inside ``[a, b]``
        and at ``a`` and ``b`` themselves (frequency times the interpolated amplitude ratio),
        with the least damping ratio found. Not widened by any insensitivity.

    Raises
    ------
    ValueError
        The crane has no envelope, or an interval outside it.

    Examples
    --------
    >>> import plant
    >>> over = crane_bands_over(plant.preset("bay"))
    >>> lo1, hi1, _ = over(1.0, 10.0)[0]
    >>> round(lo1, 4), round(hi1, 4)
    (0.1452, 0.4211)
    """
    import plant

    env = _check_envelope(crane)
    if loads is None:
        loads = env.loads if env.loads else (None,)
    loads = tuple(loads)
    grid = np.linspace(env.length_min_m, env.length_max_m, GRID_POINTS)
    sweeps = _amplitude_sweeps(crane, max_amplitude_deg, loads)

    def at(lengths_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m = plant.envelope_modes(crane, lengths_m, loads)
        f = m.frequencies_hz
        return (f * _interp_ratio(sweeps, sweeps.lo_ratio, lengths_m),
                f * _interp_ratio(sweeps, sweeps.hi_ratio, lengths_m), m.damping_ratios)

    g_lo, g_hi, g_z = at(grid)

    def bands_over(a_m: float, b_m: float) -> list[tuple[float, float, float]]:
        a, b = float(a_m), float(b_m)
        if not (math.isfinite(a) and math.isfinite(b)) or not env.length_min_m <= a <= b <= env.length_max_m:
            raise ValueError(f"rope lengths [{a_m}, {b_m}] m outside the envelope "
                             f"[{env.length_min_m:g}, {env.length_max_m:g}] m")
        e_lo, e_hi, e_z = at(np.array([a, b]))
        inside = (grid >= a) & (grid <= b)
        lo = np.concatenate([e_lo, g_lo[inside]]).min(axis=(0, 1))
        hi = np.concatenate([e_hi, g_hi[inside]]).max(axis=(0, 1))
        z = np.concatenate([e_z, g_z[inside]]).min(axis=(0, 1))
        return [(float(lo[k]), float(hi[k]), float(max(z[k], 0.0))) for k in range(lo.size)]

    return bands_over


def _mm(length_m: float) -> int:
    return int(round(length_m * 1000.0))


def family_set(family: "Family", *, sample_period_us: int, qualify_ticks: int, link_timeout_ticks: int,
               robust_index: int, rope_source: str = "COMMAND", hysteresis_mm: int = 50,
               rope_stale_ticks: int = 0, sequence: int = 1, flags: int = 0, **rope_calibration: int) -> bytes:
    """The table set image (``wire.json`` ``table_set``) of a family.

    Parameters
    ----------
    family : shapers.Family
        Its segments' quantized tables, in rope-length order.
    sample_period_us, qualify_ticks, link_timeout_ticks, sequence, flags : int
        The common header fields (device tick, gate, link watchdog, commit sequence, table flags).
    robust_index : int
        The table the board uses on a rope fault (:func:`most_robust_index`).
    rope_source : str
        "COMMAND", "RADIO" or "ADC" (``host.table.ROPE_SOURCES``).
    hysteresis_mm, rope_stale_ticks : int
        Rope-length hysteresis at a breakpoint (mm) and the staleness limit of a commanded or radio
        length (ticks).
    **rope_calibration : int
        For "ADC": ``rope_adc_4ma_lsb``, ``rope_adc_20ma_lsb``, ``rope_4ma_mm``, ``rope_20ma_mm``.

    Returns
    -------
    bytes
    """
    from host import table as tb

    tables = [(list(s.quantized.delays_ticks), list(s.quantized.gains_q)) for s in family.segments]
    breakpoints = [_mm(s.length_lo_m) for s in family.segments[1:]]
    return tb.encode_set(tables, breakpoints, rope_source=rope_source, robust_index=robust_index,
                         hysteresis_mm=hysteresis_mm, rope_stale_ticks=rope_stale_ticks,
                         sample_period_us=sample_period_us, qualify_ticks=qualify_ticks,
                         link_timeout_ticks=link_timeout_ticks, sequence=sequence, flags=flags, **rope_calibration)


def most_robust_index(family: "Family", bands_over: Callable[[float, float], Sequence[Any]],
                      length_min_m: float, length_max_m: float) -> tuple[int, float]:
    """The family's table with the smallest worst residual over the whole envelope.

    On a rope fault the board no longer knows the rope length; it stops with this table
    (``table_set`` ``robust_index``), the one whose worst V over every length, load and
    amplitude of the envelope (``shapers.envelope_worst`` on the crane's own, not widened,
    bands) is least.

    Returns
    -------
    (int, float)
        The index and its worst V over the envelope (fraction).
    """
    from shapers import envelope_worst

    worst = [envelope_worst(s.quantized, bands_over, length_min_m, length_max_m)[0] for s in family.segments]
    k = int(np.argmin(worst))
    return k, float(worst[k])
