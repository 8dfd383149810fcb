"""Joystick command profiles as per-tick Q15 arrays (pure functions, no I/O but CSV).

A joystick value is a velocity command: the Q15 fraction of the crane's full speed
(``full_speed_mps``, default 1.0 m/s), -32767..32767, one value per tick of
``rate_hz`` (the sender's sample rate; default ``DEFAULT_RATE_HZ``, one per firmware tick). The HIL
simulation and ``python -m host.joystick`` both use these.

* :func:`trapezoid` - the paper's reference manoeuvre: 0.8 m/s^2 up to 1 m/s
  (1.25 s), 0.25 s cruise, 0.8 m/s^2 down to rest: 1.5 m of travel.
* :func:`taps` - spurious short taps (rectangular pulses, e.g. 50-150 ms).
* :func:`from_csv` - replay recorded values (one axis, or several).

Multi-axis profiles, ``(n_ticks, 3)`` int16 arrays whose columns are the axes
:data:`AXIS_NAMES` (bridge, trolley, hoist), built from the one-axis :func:`trapezoid`
and :func:`taps`:

* :func:`diagonal` - the trapezoid along a direction of the x-y plane (bridge ``v cos``,
  trolley ``v sin``);
* :func:`l_move` - a trapezoid on one axis, then one on another started before the first
  move's swing has died out;
* :func:`hoist_during_travel` - a travel trapezoid with a constant hoist command during part of it.

Each tick's value is the profile velocity at the middle of the tick, so holding
each value for one tick (what the firmware does) travels the exact profile
distance when the profile's corners fall on tick boundaries.

Example::

    >>> import numpy as np
    >>> v = trapezoid(rate_hz=200.0)
    >>> len(v), int(v.max())
    (550, 32767)
    >>> round(float(np.sum(v / 32767.0) / 200.0), 4)   # metres at 1 m/s full speed
    1.5
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np

from host import wire

#: Default sample rate (Hz): one sample per firmware tick (wire.json tick.default_period_us).
DEFAULT_RATE_HZ: float = 1e6 / wire.DEFAULT_TICK_US

Q15_MAX = 32767


#: Columns of a multi-axis profile: the firmware's shaped axes (wire.json ``build.axis_names``,
#: bridge, trolley, hoist), one Q15 velocity command each.
AXIS_NAMES: tuple[str, ...] = wire.AXIS_NAMES
N_AXES: int = len(AXIS_NAMES)
#: Column of each axis in a multi-axis profile.
BRIDGE, TROLLEY, HOIST = (AXIS_NAMES.index(a) for a in ("bridge", "trolley", "hoist"))


def _check_rate(rate_hz: float) -> float:
    if not (isinstance(rate_hz, (int, float)) and 1.0 <= rate_hz <= 10000.0):
        raise ValueError(f"rate_hz must be in 1..10000 Hz, got {rate_hz!r}")
    return float(rate_hz)


def velocity_to_q15(velocity_mps: np.ndarray | Sequence[float] | float,
                    full_speed_mps: float = 1.0) -> np.ndarray:
    """Velocity in m/s to Q15 joystick values (int16, rounded to nearest,
    saturated to -32767..32767). ``full_speed_mps`` maps to 32767.

    Example: ``velocity_to_q15([0.5, 2.0]).tolist() == [16384, 32767]``.
    """
    if not (isinstance(full_speed_mps, (int, float)) and full_speed_mps > 0):
        raise ValueError(f"full_speed_mps must be > 0, got {full_speed_mps!r}")
    v = np.asarray(velocity_mps, dtype=float) / float(full_speed_mps) * Q15_MAX
    if not np.all(np.isfinite(v)):
        raise ValueError("velocity_mps: contains NaN or inf")
    return np.clip(np.rint(v), -Q15_MAX, Q15_MAX).astype(np.int16)


def _check_trapezoid(accel_mps2: float, top_speed_mps: float, cruise_s: float, decel_mps2: float) -> None:
    """ValueError naming the first bad trapezoid parameter (accel, top speed, decel > 0; cruise >= 0)."""
    for name, v in (("accel_mps2", accel_mps2), ("top_speed_mps", top_speed_mps),
                    ("decel_mps2", decel_mps2)):
        if not (isinstance(v, (int, float)) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")
    if not (isinstance(cruise_s, (int, float)) and cruise_s >= 0):
        raise ValueError(f"cruise_s must be >= 0, got {cruise_s!r}")


def trapezoid_velocity_mps(t_s: np.ndarray, *, accel_mps2: float = 0.8, top_speed_mps: float = 1.0,
                           cruise_s: float = 0.25, decel_mps2: float = 0.8) -> np.ndarray:
    """Trapezoidal velocity (m/s) at times ``t_s`` (s; 0 = start of the ramp).

    Example: ``trapezoid_velocity_mps(np.array([0.625, 1.4]))`` is ``[0.5, 1.0]``.
    """
    _check_trapezoid(accel_mps2, top_speed_mps, cruise_s, decel_mps2)
    t = np.asarray(t_s, dtype=float)
    t_up = top_speed_mps / accel_mps2
    t_down = top_speed_mps / decel_mps2
    t2 = t_up + cruise_s
    v = np.where(t < t_up, accel_mps2 * t, top_speed_mps)
    v = np.where(t >= t2, top_speed_mps - decel_mps2 * (t - t2), v)
    v = np.where((t < 0) | (t >= t2 + t_down), 0.0, v)
    return np.clip(v, 0.0, top_speed_mps)


def trapezoid(rate_hz: float = DEFAULT_RATE_HZ, *, accel_mps2: float = 0.8, top_speed_mps: float = 1.0,
              cruise_s: float = 0.25, decel_mps2: float = 0.8, full_speed_mps: float = 1.0,
              lead_s: float = 0.0, tail_s: float = 0.0, direction: int = 1) -> np.ndarray:
    """The paper's trapezoid as per-tick Q15 joystick values (int16 array).

    ``lead_s``/``tail_s`` add zeros before/after (s); ``direction`` +1 or -1.
    Defaults: 0.8 m/s^2 to 1 m/s (1.25 s), 0.25 s cruise, 0.8 m/s^2 down; at
    200 Hz that is 550 ticks. Example: ``trapezoid(100.0)[0] == 131``
    (0.004 m/s at the middle of the first 10 ms tick).
    """
    rate = _check_rate(rate_hz)
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    for name, v in (("lead_s", lead_s), ("tail_s", tail_s)):
        if not (isinstance(v, (int, float)) and 0 <= v <= 3600):
            raise ValueError(f"{name} must be in 0..3600 s, got {v!r}")
    _check_trapezoid(accel_mps2, top_speed_mps, cruise_s, decel_mps2)  # before dividing by them
    move_s = top_speed_mps / accel_mps2 + cruise_s + top_speed_mps / decel_mps2
    n_lead = int(round(lead_s * rate))
    n_move = int(np.ceil(move_s * rate - 1e-9))
    n_tail = int(round(tail_s * rate))
    t_mid = (np.arange(n_move) + 0.5) / rate
    v = trapezoid_velocity_mps(t_mid, accel_mps2=accel_mps2, top_speed_mps=top_speed_mps,
                               cruise_s=cruise_s, decel_mps2=decel_mps2)
    q = velocity_to_q15(direction * v, full_speed_mps)
    return np.concatenate([np.zeros(n_lead, np.int16), q, np.zeros(n_tail, np.int16)])


def taps(rate_hz: float = DEFAULT_RATE_HZ, *, durations_s: Sequence[float] = (0.05, 0.10, 0.15),
         amplitude_q15: int = 16384, gap_s: float = 0.5, lead_s: float = 0.1,
         tail_s: float = 0.5, alternate_sign: bool = False) -> np.ndarray:
    """Spurious short taps: rectangular pulses of ``amplitude_q15`` lasting
    ``durations_s`` (each rounded to whole ticks, at least one), ``gap_s`` apart,
    as a per-tick int16 array. Example: ``int(taps(200.0, durations_s=[0.05]).sum())
    == 10 * 16384`` (one 10-tick pulse).
    """
    rate = _check_rate(rate_hz)
    if not (isinstance(amplitude_q15, (int, np.integer)) and -Q15_MAX <= amplitude_q15 <= Q15_MAX):
        raise ValueError(f"amplitude_q15 must be an int in -32767..32767, got {amplitude_q15!r}")
    durs = list(durations_s)
    if not durs or any(not (isinstance(d, (int, float)) and 0 < d <= 60) for d in durs):
        raise ValueError(f"durations_s must be a non-empty list of durations in (0, 60] s, got {durations_s!r}")
    for name, v in (("gap_s", gap_s), ("lead_s", lead_s), ("tail_s", tail_s)):
        if not (isinstance(v, (int, float)) and 0 <= v <= 3600):
            raise ValueError(f"{name} must be in 0..3600 s, got {v!r}")
    parts = [np.zeros(int(round(lead_s * rate)), np.int16)]
    for i, d in enumerate(durs):
        if i:
            parts.append(np.zeros(int(round(gap_s * rate)), np.int16))
        sign = -1 if (alternate_sign and i % 2) else 1
        parts.append(np.full(max(1, int(round(d * rate))), sign * amplitude_q15, np.int16))
    parts.append(np.zeros(int(round(tail_s * rate)), np.int16))
    return np.concatenate(parts)


def _csv_unit(header: list[str]) -> str | None:
    """``"q15"`` or ``"mps"`` for a valid timed CSV header (``t_s`` then ``value_q15``,
    ``velocity_mps``, or the first 2..3 axis names with one unit suffix), else None."""
    if len(header) < 2 or header[0] != "t_s":
        return None
    if len(header) == 2 and header[1] in ("value_q15", "velocity_mps"):
        return "q15" if header[1] == "value_q15" else "mps"
    for unit in ("q15", "mps"):
        if 2 <= len(header) - 1 <= N_AXES and header[1:] == [f"{a}_{unit}" for a in AXIS_NAMES[:len(header) - 1]]:
            return unit
    return None


def from_csv(path: str | Path, rate_hz: float = DEFAULT_RATE_HZ, *, full_speed_mps: float = 1.0) -> np.ndarray:
    """Recorded joystick values from a CSV file, as a per-tick int16 array.

    Accepted layouts (``#`` lines and blank lines ignored, header optional):

    * one column: a Q15 value per tick (at ``rate_hz``);
    * header ``t_s,value_q15`` or ``t_s,velocity_mps``: samples at times (s,
      increasing, from 0), held (zero-order hold) onto the tick grid up to the
      last time; velocities are scaled by ``full_speed_mps``;
    * header ``t_s,bridge_mps,trolley_mps[,hoist_mps]`` (or ``_q15`` columns, one unit for
      all): several axes, the first two or all three of :data:`AXIS_NAMES` in order, held the
      same way; the result is then an ``(n_ticks, 3)`` array (a missing hoist column reads 0).

    Raises ValueError naming the file and line for anything else. Example: a file
    ``t_s,value_q15 / 0,0 / 0.01,1000 / 0.02,0`` at 200 Hz gives ``[0, 0, 1000, 1000, 0]``;
    ``t_s,bridge_q15,trolley_q15 / 0,5,6 / 0.005,0,0`` gives ``[[5, 6, 0], [0, 0, 0]]``.
    """
    rate = _check_rate(rate_hz)
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"csv file {str(p)!r}: {exc.strerror}") from None
    rows: list[tuple[int, list[str]]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in row]
        if not cells or all(not c for c in cells) or cells[0].startswith("#"):
            continue
        rows.append((lineno, cells))
    if not rows:
        raise ValueError(f"csv file {str(p)!r}: no data rows")
    header: list[str] | None = None
    try:
        float(rows[0][1][0])
    except ValueError:
        header = [h.lower() for h in rows[0][1]]
        rows = rows[1:]
    if not rows:
        raise ValueError(f"csv file {str(p)!r}: header but no data rows")

    def num(lineno: int, cell: str) -> float:
        try:
            v = float(cell)
        except ValueError:
            raise ValueError(f"csv file {str(p)!r} line {lineno}: {cell!r} is not a number") from None
        if not np.isfinite(v):
            raise ValueError(f"csv file {str(p)!r} line {lineno}: {cell!r} is not finite")
        return v

    if header is None or len(header) == 1:
        if header is not None and header[0] not in ("value_q15", "q15", "value"):
            raise ValueError(f"csv file {str(p)!r}: unknown column {header[0]!r} (want value_q15)")
        vals = []
        for lineno, cells in rows:
            if len(cells) != 1:
                raise ValueError(f"csv file {str(p)!r} line {lineno}: expected 1 column, got {len(cells)}")
            vals.append(num(lineno, cells[0]))
        q = np.asarray(vals)
    else:
        unit = _csv_unit(header)
        if unit is None:
            raise ValueError(f"csv file {str(p)!r}: header {header!r}; want t_s,value_q15, t_s,velocity_mps "
                             f"or t_s,{AXIS_NAMES[0]}_mps,{AXIS_NAMES[1]}_mps[,...] (or _q15)")
        t_list, v_list = [], []
        for lineno, cells in rows:
            if len(cells) != len(header):
                raise ValueError(f"csv file {str(p)!r} line {lineno}: expected {len(header)} columns, got {len(cells)}")
            t_list.append(num(lineno, cells[0]))
            v_list.append([num(lineno, c) for c in cells[1:]])
        t = np.asarray(t_list)
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ValueError(f"csv file {str(p)!r}: t_s must start at 0 and increase strictly")
        n = int(np.floor(t[-1] * rate + 1e-9)) + 1
        grid = np.arange(n) / rate
        idx = np.searchsorted(t, grid + 1e-12, side="right") - 1
        v = np.asarray(v_list)[idx]                       # (n, value columns)
        if header[1] not in ("value_q15", "velocity_mps"):  # per-axis columns: all three axes
            v = np.concatenate([v, np.zeros((n, N_AXES - v.shape[1]))], axis=1)
        else:
            v = v[:, 0]
        if unit == "mps":
            return velocity_to_q15(v, full_speed_mps)
        q = v
    bad = np.flatnonzero((q != np.rint(q)) | (np.abs(q) > Q15_MAX))
    if bad.size:
        raise ValueError(f"csv file {str(p)!r}: value {q.flat[bad[0]]!r} is not an integer in -32767..32767")
    return q.astype(np.int16)


# --- several axes -------------------------------------------------------------------------


def _check_axis(name: str, axis: int) -> int:
    if not (isinstance(axis, (int, np.integer)) and not isinstance(axis, bool) and 0 <= axis < N_AXES):
        raise ValueError(f"{name} must be an axis 0..{N_AXES - 1} ({', '.join(AXIS_NAMES)}), got {axis!r}")
    return int(axis)


def _check_span(name: str, value: float, low: float = 0.0, high: float = 3600.0) -> float:
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and low <= value <= high):
        raise ValueError(f"{name} must be in {low:g}..{high:g} s, got {value!r}")
    return float(value)


def _columns(n_ticks: int, placed: Sequence[tuple[int, int, np.ndarray]]) -> np.ndarray:
    """An (n_ticks, N_AXES) int16 array of zeros with each ``(axis, start_tick, values)`` of
    ``placed`` written into its column from ``start_tick`` on (the values must fit)."""
    out = np.zeros((n_ticks, N_AXES), np.int16)
    for axis, start, values in placed:
        out[start:start + len(values), axis] = values
    return out


def _scaled_trapezoid(rate_hz: float, factor: float, *, accel_mps2: float, top_speed_mps: float,
                      cruise_s: float, decel_mps2: float, full_speed_mps: float) -> np.ndarray:
    """``factor`` (any sign) times the move part of :func:`trapezoid`, rounded once to Q15.

    A trapezoid whose accel, top speed and decel are all scaled by ``|factor|`` has the same
    corner times and is ``|factor|`` times the original, so this is :func:`trapezoid` itself
    with scaled parameters (and ``direction`` the sign), not a second copy of its maths; a zero
    factor gives zeros of the same length."""
    full = trapezoid(rate_hz, accel_mps2=accel_mps2, top_speed_mps=top_speed_mps, cruise_s=cruise_s,
                     decel_mps2=decel_mps2, full_speed_mps=full_speed_mps)
    if factor == 0.0:
        return np.zeros_like(full)
    g = abs(float(factor))
    q = trapezoid(rate_hz, accel_mps2=accel_mps2 * g, top_speed_mps=top_speed_mps * g, cruise_s=cruise_s,
                  decel_mps2=decel_mps2 * g, full_speed_mps=full_speed_mps, direction=1 if factor > 0 else -1)
    assert len(q) == len(full)  # same corner times
    return q


def diagonal(rate_hz: float = DEFAULT_RATE_HZ, *, angle_deg: float = 45.0, accel_mps2: float = 0.8,
             top_speed_mps: float = 1.0, cruise_s: float = 0.25, decel_mps2: float = 0.8,
             full_speed_mps: float = 1.0, lead_s: float = 0.0, tail_s: float = 0.0) -> np.ndarray:
    """The paper's trapezoid along a straight line of the x-y plane, as per-tick Q15 commands of
    the three axes.

    Parameters
    ----------
    rate_hz : float
        Sample rate (Hz, 1..10000).
    angle_deg : float
        Direction of the move (degrees from the bridge axis, x, towards the trolley axis, y;
        -360..360). The bridge column is ``v cos(angle)``, the trolley column ``v sin(angle)``.
    accel_mps2, top_speed_mps, cruise_s, decel_mps2 : float
        The trapezoid of the path speed ``v`` (m/s^2, m/s, s, m/s^2), as :func:`trapezoid`.
    full_speed_mps : float
        The speed (m/s) that maps to Q15 32767, the same for both travel axes.
    lead_s, tail_s : float
        Zeros before and after the move (s).

    Returns
    -------
    numpy.ndarray
        int16 array of shape ``(n_ticks, 3)``, columns bridge, trolley, hoist (hoist 0);
        ``n_ticks`` as :func:`trapezoid`'s with the same arguments.

    Each column is :func:`trapezoid` with accel, top speed and decel scaled by the axis's
    direction cosine (same corner times), so each travels ``cos`` (``sin``) times the path
    length, and the path is straight to within a Q15 step.

    Examples
    --------
    >>> q = diagonal(200.0, angle_deg=30.0)
    >>> q.shape, [round(float(q[:, k].max()) / 32767, 3) for k in (0, 1)], int(abs(q[:, 2]).max())
    ((550, 3), [0.866, 0.5], 0)
    >>> round(float(q[:, 0].sum() / 32767 / 200.0), 4), round(float(q[:, 1].sum() / 32767 / 200.0), 4)
    (1.299, 0.75)
    """
    if not (isinstance(angle_deg, (int, float)) and not isinstance(angle_deg, bool)
            and -360.0 <= angle_deg <= 360.0):
        raise ValueError(f"angle_deg must be in -360..360 degrees, got {angle_deg!r}")
    rate = _check_rate(rate_hz)
    n_lead = int(round(_check_span("lead_s", lead_s) * rate))
    n_tail = int(round(_check_span("tail_s", tail_s) * rate))
    a = np.radians(float(angle_deg))
    # cos/sin of a multiple of 90 degrees come out as 1e-16, not 0: snap those (exact zeros)
    c, s = (0.0 if abs(x) < 1e-12 else float(x) for x in (np.cos(a), np.sin(a)))
    kw = dict(accel_mps2=accel_mps2, top_speed_mps=top_speed_mps, cruise_s=cruise_s,
              decel_mps2=decel_mps2, full_speed_mps=full_speed_mps)
    bridge, trolley = _scaled_trapezoid(rate, c, **kw), _scaled_trapezoid(rate, s, **kw)
    return _columns(n_lead + len(bridge) + n_tail, [(BRIDGE, n_lead, bridge), (TROLLEY, n_lead, trolley)])


def l_move(rate_hz: float = DEFAULT_RATE_HZ, *, first_axis: int = BRIDGE, second_axis: int = TROLLEY,
           start2_s: float = 0.5, accel_mps2: float = 0.8, top_speed_mps: float = 1.0,
           cruise_s: float = 0.25, cruise2_s: float | None = None, decel_mps2: float = 0.8,
           directions: tuple[int, int] = (1, 1), full_speed_mps: float = 1.0,
           lead_s: float = 0.0, tail_s: float = 0.0) -> np.ndarray:
    """An L-shaped move: a trapezoid on one axis, then a trapezoid on another one started
    before the first axis's swing has died out, as per-tick Q15 commands of the three axes.

    Parameters
    ----------
    rate_hz : float
        Sample rate (Hz, 1..10000).
    first_axis, second_axis : int
        The two axes (columns 0 bridge, 1 trolley, 2 hoist), different.
    start2_s : float
        Time (s) from the end of the first trapezoid (its last tick) to the start of the
        second, rounded to whole ticks. 0 starts the second on the tick after the first's
        last; a negative value (down to minus the first move's duration) overlaps the two
        (a rounded corner). The payload's swing of the first move (a pendulum period is
        2..5 s) has not died out by then, which is what this profile tests.
    accel_mps2, top_speed_mps, cruise_s, decel_mps2 : float
        Both trapezoids' shape (m/s^2, m/s, s, m/s^2), as :func:`trapezoid`.
    cruise2_s : float or None
        The second trapezoid's cruise (s); None: ``cruise_s``.
    directions : (int, int)
        Signs (+1 or -1) of the first and second move.
    full_speed_mps : float
        The speed (m/s) that maps to Q15 32767.
    lead_s, tail_s : float
        Zeros before the first and after the second move (s).

    Returns
    -------
    numpy.ndarray
        int16 array of shape ``(n_ticks, 3)``; the first axis's column is
        ``trapezoid(rate_hz, ...)`` from ``lead_s`` on, the second axis's the same with
        ``cruise2_s`` from ``lead_s + move_1 + start2_s`` on (in ticks), the third axis 0.

    Examples
    --------
    >>> q = l_move(200.0, start2_s=0.5)
    >>> q.shape, [int(np.flatnonzero(q[:, k])[0]) for k in (0, 1)], int(abs(q[:, 2]).max())
    ((1200, 3), [0, 650], 0)
    >>> [round(float(q[:, k].sum() / 32767 / 200.0), 4) for k in (0, 1)]   # metres each
    [1.5, 1.5]
    """
    a1, a2 = _check_axis("first_axis", first_axis), _check_axis("second_axis", second_axis)
    if a1 == a2:
        raise ValueError(f"first_axis and second_axis must differ, both are {a1}")
    if len(directions) != 2 or any(d not in (1, -1) for d in directions):
        raise ValueError(f"directions must be two of +1/-1, got {directions!r}")
    rate = _check_rate(rate_hz)
    n_lead = int(round(_check_span("lead_s", lead_s) * rate))
    n_tail = int(round(_check_span("tail_s", tail_s) * rate))
    kw = dict(accel_mps2=accel_mps2, top_speed_mps=top_speed_mps, decel_mps2=decel_mps2,
              full_speed_mps=full_speed_mps)
    first = trapezoid(rate, cruise_s=cruise_s, direction=directions[0], **kw)
    second = trapezoid(rate, cruise_s=cruise_s if cruise2_s is None else cruise2_s,
                       direction=directions[1], **kw)
    gap = int(round(_check_span("start2_s", start2_s, -len(first) / rate) * rate))
    start2 = n_lead + len(first) + gap
    n = max(n_lead + len(first), start2 + len(second)) + n_tail
    return _columns(n, [(a1, n_lead, first), (a2, start2, second)])


def hoist_during_travel(rate_hz: float = DEFAULT_RATE_HZ, *, travel_axis: int = BRIDGE,
                        accel_mps2: float = 0.8, top_speed_mps: float = 1.0, cruise_s: float = 0.25,
                        decel_mps2: float = 0.8, full_speed_mps: float = 1.0,
                        hoist_speed_q15: int = 16384, hoist_start_s: float = 0.5,
                        hoist_duration_s: float = 1.5, lead_s: float = 0.0,
                        tail_s: float = 0.0) -> np.ndarray:
    """A travel trapezoid with a constant hoist command during part of it, as per-tick Q15
    commands of the three axes.

    Parameters
    ----------
    rate_hz : float
        Sample rate (Hz, 1..10000).
    travel_axis : int
        The travelling axis: 0 bridge or 1 trolley.
    accel_mps2, top_speed_mps, cruise_s, decel_mps2, full_speed_mps : float
        The travel trapezoid (m/s^2, m/s, s, m/s^2; the speed that maps to 32767), as
        :func:`trapezoid`.
    hoist_speed_q15 : int
        The hoist command, Q15 of the hoist's full speed (-32767..32767, not 0; positive lowers
        the hook, docs/crane-file.md).
    hoist_start_s, hoist_duration_s : float
        When the hoist command starts (s after the start of the travel ramp) and how long it
        lasts (s); both are rounded to whole ticks (at least one tick, as :func:`taps`), and
        the window must end by the end of the profile (``tail_s`` included).
    lead_s, tail_s : float
        Zeros before and after the travel (s).

    Returns
    -------
    numpy.ndarray
        int16 array of shape ``(n_ticks, 3)``: the travel axis's column is
        ``trapezoid(rate_hz, ..., lead_s=lead_s, tail_s=tail_s)``, the hoist column
        ``hoist_speed_q15`` in its window and 0 elsewhere, the other travel axis 0.

    Examples
    --------
    >>> q = hoist_during_travel(200.0, hoist_speed_q15=-8000, hoist_start_s=0.5, hoist_duration_s=1.0)
    >>> q.shape, int(np.flatnonzero(q[:, 2])[0]), int(np.count_nonzero(q[:, 2])), int(q[:, 2].min())
    ((550, 3), 100, 200, -8000)
    """
    ax = _check_axis("travel_axis", travel_axis)
    if ax == HOIST:
        raise ValueError(f"travel_axis must be a travel axis ({BRIDGE} bridge or {TROLLEY} trolley), not the hoist")
    if not (isinstance(hoist_speed_q15, (int, np.integer)) and not isinstance(hoist_speed_q15, bool)
            and 0 < abs(hoist_speed_q15) <= Q15_MAX):
        raise ValueError(f"hoist_speed_q15 must be a nonzero int in -32767..32767, got {hoist_speed_q15!r}")
    rate = _check_rate(rate_hz)
    travel = trapezoid(rate, accel_mps2=accel_mps2, top_speed_mps=top_speed_mps, cruise_s=cruise_s,
                       decel_mps2=decel_mps2, full_speed_mps=full_speed_mps, lead_s=lead_s, tail_s=tail_s)
    if not (isinstance(hoist_duration_s, (int, float)) and 0 < hoist_duration_s <= 60):
        raise ValueError(f"hoist_duration_s must be in (0, 60] s, got {hoist_duration_s!r}")
    start = int(round(lead_s * rate)) + int(round(_check_span("hoist_start_s", hoist_start_s) * rate))
    hoist = taps(rate, durations_s=[hoist_duration_s], amplitude_q15=int(hoist_speed_q15),
                 lead_s=0.0, tail_s=0.0)
    if start + len(hoist) > len(travel):
        raise ValueError(f"the hoist window ends at {(start + len(hoist)) / rate:g} s, after the profile's "
                         f"{len(travel) / rate:g} s: shorten hoist_start_s + hoist_duration_s or add tail_s")
    return _columns(len(travel), [(ax, 0, travel), (HOIST, start, hoist)])
