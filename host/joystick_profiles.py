"""Joystick command profiles as per-tick Q15 arrays (pure functions, no I/O but CSV).

A joystick value is a velocity command: the Q15 fraction of the crane's full speed
(``full_speed_mps``, default 1.0 m/s), -32767..32767, one value per tick of
``rate_hz`` (the sender's sample rate; default ``DEFAULT_RATE_HZ``, one per firmware tick). The HIL
simulation and ``python -m host.joystick`` both use these.

* :func:`trapezoid` - the paper's reference manoeuvre: 0.8 m/s^2 up to 1 m/s
  (1.25 s), 0.25 s cruise, 0.8 m/s^2 down to rest: 1.5 m of travel.
* :func:`taps` - spurious short taps (rectangular pulses, e.g. 50-150 ms).
* :func:`from_csv` - replay recorded values.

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


def trapezoid_velocity_mps(t_s: np.ndarray, *, accel_mps2: float = 0.8, top_speed_mps: float = 1.0,
                           cruise_s: float = 0.25, decel_mps2: float = 0.8) -> np.ndarray:
    """Trapezoidal velocity (m/s) at times ``t_s`` (s; 0 = start of the ramp).

    Example: ``trapezoid_velocity_mps(np.array([0.625, 1.4]))`` is ``[0.5, 1.0]``.
    """
    for name, v in (("accel_mps2", accel_mps2), ("top_speed_mps", top_speed_mps),
                    ("decel_mps2", decel_mps2)):
        if not (isinstance(v, (int, float)) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")
    if not (isinstance(cruise_s, (int, float)) and cruise_s >= 0):
        raise ValueError(f"cruise_s must be >= 0, got {cruise_s!r}")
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


def from_csv(path: str | Path, rate_hz: float = DEFAULT_RATE_HZ, *, full_speed_mps: float = 1.0) -> np.ndarray:
    """Recorded joystick values from a CSV file, as a per-tick int16 array.

    Accepted layouts (``#`` lines and blank lines ignored, header optional):

    * one column: a Q15 value per tick (at ``rate_hz``);
    * header ``t_s,value_q15`` or ``t_s,velocity_mps``: samples at times (s,
      increasing, from 0), held (zero-order hold) onto the tick grid up to the
      last time; velocities are scaled by ``full_speed_mps``.

    Raises ValueError naming the file and line for anything else. Example: a file
    ``t_s,value_q15 / 0,0 / 0.01,1000 / 0.02,0`` at 200 Hz gives ``[0, 0, 1000, 1000, 0]``.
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
        if len(header) != 2 or header[0] != "t_s" or header[1] not in ("value_q15", "velocity_mps"):
            raise ValueError(f"csv file {str(p)!r}: header {header!r}; want t_s,value_q15 or t_s,velocity_mps")
        t_list, v_list = [], []
        for lineno, cells in rows:
            if len(cells) != 2:
                raise ValueError(f"csv file {str(p)!r} line {lineno}: expected 2 columns, got {len(cells)}")
            t_list.append(num(lineno, cells[0]))
            v_list.append(num(lineno, cells[1]))
        t = np.asarray(t_list)
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ValueError(f"csv file {str(p)!r}: t_s must start at 0 and increase strictly")
        n = int(np.floor(t[-1] * rate + 1e-9)) + 1
        grid = np.arange(n) / rate
        idx = np.searchsorted(t, grid + 1e-12, side="right") - 1
        v = np.asarray(v_list)[idx]
        if header[1] == "velocity_mps":
            return velocity_to_q15(v, full_speed_mps)
        q = v
    bad = np.flatnonzero((q != np.rint(q)) | (np.abs(q) > Q15_MAX))
    if bad.size:
        raise ValueError(f"csv file {str(p)!r}: value {q[bad[0]]!r} is not an integer in -32767..32767")
    return q.astype(np.int16)
