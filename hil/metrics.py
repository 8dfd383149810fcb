"""Metrics of one closed-loop run: swing during and after the move, travel, delay.

Definitions (angles in degrees from vertical, times in s):

- the *move* lasts from the first tick with a nonzero firmware command to the
  last one (``move_start_s`` .. ``move_end_s``);
- ``peak_deg[i]``: the largest ``|theta_i|`` during the move;
- ``residual_deg[i]``: the largest ``|theta_i|`` after the move (from
  ``move_end_s`` to the end of the run): the swing the operator is left with;
- ``travel_m``: final minus initial trolley position;
- ``delay_start_s``: first nonzero command minus first nonzero joystick sample
  (the qualify time, plus the radio's latency);
- ``delay_end_s``: last nonzero command minus last nonzero joystick sample
  (qualify plus shaper duration, plus the radio's latency) - only where the
  firmware's accepted input really ends with the operator's release, i.e. its
  last nonzero tick is at or after the joystick's last nonzero sample. Where the
  input fell to zero while the operator still held the stick (the link
  watchdog's stop in a link loss) the stop is not a release, the difference
  would be a negative "delay", and ``delay_end_s`` is NaN (JSON null);
- both delays are NaN without motion;
- ``residual_pct[i]`` = 100 * residual / residual of the unshaped run of the
  same scenario (``relative_to``).

Example::

    >>> import numpy as np
    >>> t = np.arange(6) * 0.005
    >>> m = run_metrics(t, joystick_q15=np.array([0, 9, 9, 0, 0, 0]),
    ...                 command_q15=np.array([0, 0, 9, 9, 0, 0]),
    ...                 input_q15=np.array([0, 9, 9, 0, 0, 0]),
    ...                 trolley_x_m=np.array([0, 0, 0, 1, 2, 2.0]),
    ...                 theta_deg=np.array([[0, 0], [1, 2], [3, 1], [2, 2], [1, 0.5], [0, 0]]))
    >>> m.residual_deg, m.travel_m, round(m.delay_end_s, 9)
    ((1.0, 0.5), 2.0, 0.005)

A watchdog stop (the input zeroed at tick 2 while the stick is held to tick 4)
has no end delay::

    >>> run_metrics(t, np.array([0, 9, 9, 9, 9, 0]), np.array([0, 0, 9, 9, 0, 0]),
    ...             np.zeros(6), np.zeros((6, 2)),
    ...             input_q15=np.array([0, 9, 9, 0, 0, 0])).delay_end_s
    nan
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run (see the module docstring); per-link tuples are (link 1, link 2)."""

    peak_deg: tuple[float, float]
    residual_deg: tuple[float, float]
    travel_m: float
    move_start_s: float
    move_end_s: float
    delay_start_s: float
    delay_end_s: float
    residual_pct: tuple[float, float] | None = None
    peak_pct: tuple[float, float] | None = None

    def to_dict(self) -> dict:
        """Plain-JSON dict (NaN becomes None)."""
        def clean(v):
            if isinstance(v, tuple):
                return [clean(x) for x in v]
            if isinstance(v, float) and math.isnan(v):
                return None
            return v
        return {k: clean(v) for k, v in asdict(self).items()}


def _first_last(mask: np.ndarray) -> tuple[int, int] | None:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return None
    return int(idx[0]), int(idx[-1])


def run_metrics(t_s: np.ndarray, joystick_q15: np.ndarray, command_q15: np.ndarray,
                trolley_x_m: np.ndarray, theta_deg: np.ndarray, *,
                input_q15: np.ndarray) -> RunMetrics:
    """Compute :class:`RunMetrics` from per-tick arrays.

    ``t_s`` (n,) in s, ``joystick_q15`` (n,) the operator's samples, ``command_q15``
    (n,) the firmware's output, ``trolley_x_m`` (n,), ``theta_deg`` (n, 2) link
    angles in degrees, ``input_q15`` (n,) the firmware's accepted input (what it
    received, after the link watchdog; it decides whether the move ended with the
    operator's release). All arrays share the tick index.
    """
    t_s = np.asarray(t_s, dtype=float)
    if t_s.ndim != 1:
        raise ValueError(f"t_s: shape {t_s.shape}, expected (n,)")
    n = t_s.shape[0]
    joy = np.asarray(joystick_q15)
    cmd = np.asarray(command_q15)
    inp = np.asarray(input_q15)
    x = np.asarray(trolley_x_m, dtype=float)
    th = np.abs(np.asarray(theta_deg, dtype=float))
    for name, arr in (("joystick_q15", joy), ("command_q15", cmd), ("input_q15", inp),
                      ("trolley_x_m", x)):
        if arr.shape != (n,):
            raise ValueError(f"{name}: shape {arr.shape}, expected ({n},)")
    if th.shape != (n, 2):
        raise ValueError(f"theta_deg: shape {th.shape}, expected ({n}, 2)")
    if n == 0:
        raise ValueError("t_s: empty run")
    move = _first_last(cmd != 0)
    joy_span = _first_last(joy != 0)
    travel = float(x[-1] - x[0])
    if move is None:
        return RunMetrics(peak_deg=tuple(th.max(axis=0)), residual_deg=tuple(th.max(axis=0)),
                          travel_m=travel, move_start_s=math.nan, move_end_s=math.nan,
                          delay_start_s=math.nan, delay_end_s=math.nan)
    i0, i1 = move
    during = th[i0:i1 + 1]
    after = th[i1 + 1:] if i1 + 1 < n else th[i1:]
    d0 = d1 = math.nan
    if joy_span is not None:
        d0 = float(t_s[i0] - t_s[joy_span[0]])
        in_span = _first_last(inp != 0)
        if in_span is not None and in_span[1] >= joy_span[1]:
            d1 = float(t_s[i1] - t_s[joy_span[1]])
    return RunMetrics(peak_deg=(float(during[:, 0].max()), float(during[:, 1].max())),
                      residual_deg=(float(after[:, 0].max()), float(after[:, 1].max())),
                      travel_m=travel, move_start_s=float(t_s[i0]), move_end_s=float(t_s[i1]),
                      delay_start_s=d0, delay_end_s=d1)


def relative_to(m: RunMetrics, unshaped: RunMetrics) -> RunMetrics:
    """``m`` with ``residual_pct``/``peak_pct`` filled in as % of the unshaped run's values."""
    def pct(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
        return tuple(100.0 * ai / bi if bi > 0 else math.nan for ai, bi in zip(a, b))  # type: ignore
    return RunMetrics(**{**asdict(m), "residual_pct": pct(m.residual_deg, unshaped.residual_deg),
                         "peak_pct": pct(m.peak_deg, unshaped.peak_deg)})
