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
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:
    import plant
    from shapers import Family

#: Rope lengths on which the linear modes are tabulated (per load): bands over an interval take
#: the extremes over its grid points and its two ends, so a sub-interval's bands lie inside the
#: interval's (the monotonicity the greedy cover relies on).
GRID_POINTS = 241
#: A family's tables are at most this many times as long as the best table for their shortest
#: rope alone (``shapers.design_family`` ``max_duration_ratio``): without a bound the fewest
#: segments for a 1-10 m hoist is one 13.8 s table, which makes a 1 m rope wait as long as a
#: 10 m one; with 1.5 no rope length waits more than half as long again as its own best table.
DEFAULT_MAX_DURATION_RATIO = 1.5
#: The largest swing an envelope's family covers by default, deg (``design_and_flash`` and the
#: main job for a crane with an envelope): a step to the bay crane's 20 m/min swings a 1 m rope
#: by about v / sqrt(g L) = 6 deg, less through its drive's lag; the one-table default (25 deg,
#: for the paper's mini crane at 1 m/s) would widen a 10 m rope's bands for swings it never makes.
DEFAULT_ENVELOPE_AMPLITUDE_DEG = 10.0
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


def family_tables(family: "Family") -> list[tuple[list[int], list[int]]]:
    """Each segment's quantized table as ``(delays_ticks, gains_q15)`` lists, in rope-length order."""
    return [(list(s.quantized.delays_ticks), list(s.quantized.gains_q)) for s in family.segments]


def family_set(family: "Family", *, sample_period_us: int, qualify_ticks: int, link_timeout_ticks: int,
               robust_index: int, rope_source: str = "COMMAND", hysteresis_mm: int = 50,
               rope_stale_ticks: int = 0, sequence: int = 1, flags: int = 0,
               actuators: "Sequence[Any] | None" = None, **rope_calibration: int) -> bytes:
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
    actuators : sequence of host.table.ActuatorBlock, optional
        The output stage's compensation per axis (None: no actuator section).
    **rope_calibration : int
        For "ADC": ``rope_adc_4ma_lsb``, ``rope_adc_20ma_lsb``, ``rope_4ma_mm``, ``rope_20ma_mm``.

    Returns
    -------
    bytes
    """
    from host import table as tb

    tables = family_tables(family)
    breakpoints = [_mm(s.length_lo_m) for s in family.segments[1:]]
    return tb.encode_set(tables, breakpoints, rope_source=rope_source, robust_index=robust_index,
                         hysteresis_mm=hysteresis_mm, rope_stale_ticks=rope_stale_ticks,
                         sample_period_us=sample_period_us, qualify_ticks=qualify_ticks,
                         link_timeout_ticks=link_timeout_ticks, sequence=sequence, flags=flags,
                         actuators=None if actuators is None else list(actuators), **rope_calibration)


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


@dataclass(frozen=True)
class FamilyDesign:
    """A designed family on a target, ready to flash: the set image's fields, the family, and
    the figures a crane engineer reads (``host.flash.flash_device`` writes it through
    :meth:`encode`, as it writes a single :class:`host.design.Design`).

    Attributes
    ----------
    family : shapers.Family
    robust_index : int
        The table used on a rope fault; ``robust_worst_v`` its worst V over the envelope.
    tick_us, qualify_ticks, link_timeout_ticks : int
    rope_source : str
    set_fields : dict
        The remaining ``encode_set`` fields (hysteresis, staleness, ADC calibration, table flags).
    source : str
        What was designed for (crane, envelope, loads).
    actuators : tuple of host.table.ActuatorBlock, optional
        The output stage's compensation per axis the set carries (None: none).
    """

    family: "Family"
    robust_index: int
    robust_worst_v: float
    tick_us: int
    qualify_ticks: int
    link_timeout_ticks: int
    rope_source: str
    set_fields: dict
    source: str
    actuators: "tuple[Any, ...] | None" = None

    def encode(self, sequence: int) -> bytes:
        """The table set image with this commit ``sequence``."""
        return family_set(self.family, sample_period_us=self.tick_us, qualify_ticks=self.qualify_ticks,
                          link_timeout_ticks=self.link_timeout_ticks, robust_index=self.robust_index,
                          rope_source=self.rope_source, sequence=sequence, actuators=self.actuators,
                          **self.set_fields)

    @property
    def tables(self) -> list[tuple[list[int], list[int]]]:
        """The set's tables as ``(delays_ticks, gains_q15)`` lists (:func:`family_tables`)."""
        return family_tables(self.family)

    @property
    def table_size(self) -> int:
        """Bytes of the set image."""
        return len(self.encode(1))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the family, the set's fields, its size and the dead time."""
        from host.design import dead_time_ticks

        return {"kind": "family", "source": self.source, "family": self.family.to_dict(),
                "robust_index": self.robust_index, "robust_worst_v": self.robust_worst_v,
                "tick_us": self.tick_us, "qualify_ticks": self.qualify_ticks,
                "dead_time_ms": dead_time_ticks(self.qualify_ticks) * self.tick_us / 1e3,
                "link_timeout_ticks": self.link_timeout_ticks, "rope_source": self.rope_source,
                "set_bytes": self.table_size, **{k: int(v) for k, v in self.set_fields.items()},
                "actuators": None if self.actuators is None else [dict(b) for b in self.actuators]}


def design_crane_family(crane: "plant.Crane", *, tick_us: int, max_taps: int, ring_ticks: int, max_tables: int,
                        vtol: float, insensitivity: float, max_amplitude_deg: float | None,
                        qualify_ms: "float | str", link_timeout_ms: float, rope_source: str = "COMMAND",
                        hysteresis_mm: int = 50, rope_stale_ms: float = 500.0,
                        rope_calibration: dict | None = None, resolution_m: float | None = None,
                        max_duration_ratio: float | None = DEFAULT_MAX_DURATION_RATIO,
                        flags: int = 0, actuator_block: "Mapping[str, int] | None" = None) -> FamilyDesign:
    """Design the scheduled family of a crane with an envelope for a target.

    Parameters
    ----------
    crane : plant.Crane
        With an ``[envelope]``; every load is covered by every segment.
    tick_us, max_taps, ring_ticks, max_tables : int
        The target: tick (us), taps per table, the future-output ring (ticks: the last delay is
        at most ``ring_ticks - 1``), tables per set.
    vtol, insensitivity, max_amplitude_deg :
        As ``host.design``: residual allowed, widening I of the bands, largest swing (deg).
    qualify_ms, link_timeout_ms :
        The gate's qualify time (ms or "shaper": the longest table's duration) and the link
        timeout (ms), as ``host.design.design``.
    rope_source, hysteresis_mm, rope_stale_ms, rope_calibration :
        Where the rope length comes from ("COMMAND", "RADIO" or "ADC"), the hysteresis at a
        breakpoint (mm), how old a commanded or radio length may get (ms), and for "ADC" the
        ``rope_adc_4ma_lsb``/``rope_adc_20ma_lsb``/``rope_4ma_mm``/``rope_20ma_mm`` fields.
    resolution_m : float, optional
        The breakpoints' grid (m); default ``shapers.schedule``'s.

    Each segment's table is ``shapers.design_table`` with ``tap_limited=False``: a segment
    whose minimum-duration table needs more than ``max_taps`` taps is infeasible (exact, and
    fast), so the family takes a shorter segment with a shorter table instead of a longer
    tap-limited one found by a heuristic.
    max_duration_ratio : float or None
        Each table at most this many times the point design at its shortest rope (default
        :data:`DEFAULT_MAX_DURATION_RATIO`; None: the fewest segments, however long).
    actuator_block : host.table.ActuatorBlock, optional
        The output stage's compensation of axis 0 (``host.actuator.compensation_block`` of the
        crane's ``[actuator]``): every table is smoothed to respect its rate limit
        (``host.actuator.family_for_actuator``) before the robust table and the qualify time are
        chosen, and the set carries the block.

    Returns
    -------
    FamilyDesign

    Raises
    ------
    shapers.InfeasibleSpecError
        No family within the limits.
    ValueError
        The crane has no envelope, or a parameter out of range.
    """
    import functools

    from host.design import _ms_to_ticks, qualify_ticks_for
    from shapers import design_family, design_table

    env = _check_envelope(crane)
    over = crane_bands_over(crane, max_amplitude_deg=max_amplitude_deg)
    kwargs = {} if resolution_m is None else {"resolution_m": float(resolution_m)}
    fam = design_family(over, env.length_min_m, env.length_max_m, vtol=vtol, sample_time_s=tick_us * 1e-6,
                        max_taps=max_taps, max_delay_ticks=ring_ticks - 1, max_tables=max_tables,
                        insensitivity=insensitivity, max_duration_ratio=max_duration_ratio,
                        design=functools.partial(design_table, tap_limited=False), **kwargs)
    if actuator_block is not None:
        from host.actuator import family_for_actuator

        fam = family_for_actuator(fam, actuator_block, max_taps=max_taps, ring_ticks=ring_ticks)
    robust, worst = most_robust_index(fam, over, env.length_min_m, env.length_max_m)
    link_ticks = max(1, _ms_to_ticks(link_timeout_ms, tick_us, "--link-timeout-ms"))
    longest = max(int(s.quantized.delays_ticks[-1]) for s in fam.segments)
    qualify = qualify_ticks_for(qualify_ms, longest, link_ticks, tick_us)
    fields: dict[str, int] = {"hysteresis_mm": int(hysteresis_mm), "flags": int(flags)}
    if rope_source in ("COMMAND", "RADIO"):
        fields["rope_stale_ticks"] = max(1, _ms_to_ticks(rope_stale_ms, tick_us, "--rope-stale-ms"))
    if rope_source == "ADC":
        fields.update({k: int(v) for k, v in (rope_calibration or {}).items()})
    loads = ", ".join(ld.name for ld in env.loads) or "its own link 2"
    source = (f"crane {crane.name}: rope {env.length_min_m:g}-{env.length_max_m:g} m, loads {loads}"
              + (f", swing up to {max_amplitude_deg:g} deg" if max_amplitude_deg else ""))
    return FamilyDesign(family=fam, robust_index=robust, robust_worst_v=worst, tick_us=int(tick_us),
                        qualify_ticks=qualify, link_timeout_ticks=link_ticks, rope_source=rope_source,
                        set_fields=fields, source=source,
                        actuators=None if actuator_block is None else (actuator_block,))


def family_limits_from_info(info: "dict[str, Any]") -> dict[str, Any]:
    """A device's limits for a table set, from its INFO reply: the tick (us), taps per table,
    the ring (ticks), tables per set, taps of the whole set and the set's bytes.

    Example
    -------
    >>> family_limits_from_info({"tick_us": 5000, "max_taps": 32, "ring_ticks": 4096, "max_tables": 16,
    ...                          "set_max_taps": 256, "table_max_bytes": 1128})["max_tables"]
    16
    """
    return {"tick_us": int(info["tick_us"]), "max_taps": int(info["max_taps"]),
            "ring_ticks": int(info["ring_ticks"]), "max_tables": int(info.get("max_tables", 1)),
            "set_max_taps": int(info.get("set_max_taps", info["max_taps"])),
            "table_max_bytes": int(info["table_max_bytes"]), "source": "device"}


def check_family_fits(fd: FamilyDesign, lim: "dict[str, Any]") -> None:
    """Raise ``host.design.TableTooLarge`` (one line) when the family's set needs more taps or
    bytes than the target holds (``lim``: :func:`family_limits_from_info` or the offline build's)."""
    from host.design import TableTooLarge

    taps = sum(len(s.quantized.delays_ticks) for s in fd.family.segments)
    if taps > lim["set_max_taps"] or fd.table_size > lim["table_max_bytes"]:
        raise TableTooLarge(f"the family needs {taps} taps in {fd.table_size} bytes; the target's set holds "
                            f"{lim['set_max_taps']} taps in {lim['table_max_bytes']} bytes ({lim['source']})")


def family_summary(fd: FamilyDesign) -> str:
    """A few lines for the crane engineer: per segment its rope lengths, taps, duration and worst
    V; the fault table; the gate's dead time; the set's size."""
    lines = [f"family for {fd.source}: {len(fd.family.segments)} table{'s' if len(fd.family.segments) != 1 else ''} on a {fd.tick_us} us tick, "
             f"Vtol {fd.family.vtol * 100:.1f} % over bands widened by I={fd.family.insensitivity:g}"]
    for k, s in enumerate(fd.family.segments):
        mark = "  (on a rope fault)" if k == fd.robust_index else ""
        lines.append(f"  table {k}: rope {s.length_lo_m:.3f}-{s.length_hi_m:.3f} m, {len(s.quantized.delays_ticks)} "
                     f"taps, {s.duration_ticks * fd.tick_us / 1e6:.3f} s, worst V {s.worst_v * 100:.2f} %{mark}")
    lines.append(f"  rope fault: table {fd.robust_index}, worst V over the whole envelope "
                 f"{fd.robust_worst_v * 100:.1f} %")
    lines.append(f"  rope length from {fd.rope_source}; qualify {fd.qualify_ticks} ticks (dead time "
                 f"{max(fd.qualify_ticks - 1, 0) * fd.tick_us / 1e3:g} ms at every start), link timeout "
                 f"{fd.link_timeout_ticks} ticks; set {fd.table_size} bytes")
    return "\n".join(lines)
