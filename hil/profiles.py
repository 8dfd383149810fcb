"""The scenario's ``[joystick]`` table -> per-tick Q15 samples, via host.joystick_profiles.

Profiles (keys of the scenario's ``[joystick]`` table, units in the names):

- ``trapezoid``: ``start_s`` (zeros before the ramp), ``accel_mps2``, ``speed_mps``
  (top speed), ``cruise_s``, ``decel_mps2`` (default = accel), ``direction`` (+1/-1);
  speeds are converted to Q15 with the crane's full speed;
- ``taps``: ``durations_s`` (list), ``gap_s``, ``start_s``, ``value`` (fraction of full
  speed, -1..1), ``alternate_sign``;
- ``csv``: ``path`` (relative to the scenario file), host.joystick_profiles.from_csv's
  layouts at the run's tick rate (a file with per-axis columns gives three axes).

These three give one axis (a 1-D array of ``n_ticks``). The next three give all three
axes, an ``(n_ticks, 3)`` array (columns bridge, trolley, hoist; the trapezoid keys
``accel_mps2``, ``speed_mps``, ``cruise_s``, ``decel_mps2`` as above):

- ``diagonal``: ``start_s``, the trapezoid keys, ``angle_deg`` (direction from the bridge
  axis towards the trolley axis, default 45): bridge ``v cos``, trolley ``v sin``;
- ``l``: ``start_s``, the trapezoid keys, ``first_axis``, ``second_axis`` (axis numbers,
  default 0 and 1), ``start2_s`` (s from the end of the first trapezoid to the start of the
  second, default 0.5; negative overlaps them), ``cruise2_s`` (the second's cruise, default
  ``cruise_s``), ``directions`` (two of +1/-1);
- ``hoist-travel``: ``start_s``, the trapezoid keys, ``travel_axis`` (0 or 1, default 0),
  ``hoist_value`` (the hoist command, fraction of the hoist's full speed, -1..1, not 0, +
  lowers; default 0.5), ``hoist_start_s`` (s after the start of the travel ramp, default 0.5),
  ``hoist_duration_s`` (default 1.5).

The profile generators themselves are host.joystick_profiles' (the same ones the
joystick sender uses); this module only maps keys and pads/truncates to the run.

Example::

    >>> s = profile_samples({"profile": "taps", "durations_s": [0.05], "start_s": 0.1,
    ...                      "value": 0.5}, n_ticks=100, tick_s=0.005, full_speed_mps=1.0)
    >>> int((s != 0).sum()), int(s.max())
    (10, 16384)
    >>> d = profile_samples({"profile": "diagonal", "angle_deg": 90.0, "start_s": 0.0},
    ...                     n_ticks=600, tick_s=0.005, full_speed_mps=1.0)
    >>> d.shape, int(abs(d[:, 0]).max()), int(d[:, 1].max())
    ((600, 3), 0, 32767)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: The trapezoid's shape keys, shared by the multi-axis profiles.
_TRAPEZOID = ("accel_mps2", "speed_mps", "cruise_s", "decel_mps2")

_KEYS = {
    "trapezoid": {"profile", "start_s", "accel_mps2", "speed_mps", "cruise_s", "decel_mps2",
                  "direction"},
    "taps": {"profile", "durations_s", "gap_s", "start_s", "value", "alternate_sign"},
    "csv": {"profile", "path"},
    "diagonal": {"profile", "start_s", *_TRAPEZOID, "angle_deg"},
    "l": {"profile", "start_s", *_TRAPEZOID, "first_axis", "second_axis", "start2_s", "cruise2_s",
          "directions"},
    "hoist-travel": {"profile", "start_s", *_TRAPEZOID, "travel_axis", "hoist_value", "hoist_start_s",
                     "hoist_duration_s"},
}


def profile_samples(spec: dict[str, Any], n_ticks: int, tick_s: float, full_speed_mps: float,
                    base_dir: Path | None = None) -> np.ndarray:
    """Per-tick int16 Q15 joystick samples for a ``[joystick]`` table: a 1-D array of ``n_ticks``
    for the one-axis profiles (trapezoid, taps, csv), an ``(n_ticks, 3)`` array (bridge,
    trolley, hoist) for the multi-axis ones (diagonal, l, hoist-travel). Raises ValueError
    (one line) for an unknown profile or key, or a profile longer than the run."""
    from host import joystick_profiles as jp

    name = spec.get("profile")
    if name not in _KEYS:
        raise ValueError(f"scenario joystick.profile must be one of {sorted(_KEYS)}, got {name!r}")
    unknown = set(spec) - _KEYS[name]
    if unknown:
        raise ValueError(f"scenario [joystick] ({name}): unknown key(s) {sorted(unknown)}")
    rate = 1.0 / tick_s
    accel = float(spec.get("accel_mps2", 0.8))
    shape = {"accel_mps2": accel, "top_speed_mps": float(spec.get("speed_mps", 1.0)),
             "cruise_s": float(spec.get("cruise_s", 0.25)), "decel_mps2": float(spec.get("decel_mps2", accel)),
             "full_speed_mps": float(full_speed_mps), "lead_s": float(spec.get("start_s", 0.5))}
    if name == "trapezoid":
        q = jp.trapezoid(rate, direction=int(spec.get("direction", 1)), **shape)
    elif name == "diagonal":
        q = jp.diagonal(rate, angle_deg=float(spec.get("angle_deg", 45.0)), **shape)
    elif name == "l":
        c2, dirs = spec.get("cruise2_s"), spec.get("directions", [1, 1])
        if not (isinstance(dirs, (list, tuple)) and all(isinstance(d, int) for d in dirs)):
            raise ValueError(f"scenario joystick.directions must be a list of two of +1/-1, got {dirs!r}")
        q = jp.l_move(rate, first_axis=int(spec.get("first_axis", 0)), second_axis=int(spec.get("second_axis", 1)),
                      start2_s=float(spec.get("start2_s", 0.5)), cruise2_s=None if c2 is None else float(c2),
                      directions=tuple(dirs), **shape)
    elif name == "hoist-travel":
        hoist = float(spec.get("hoist_value", 0.5))
        if not (-1.0 <= hoist <= 1.0 and hoist != 0.0):
            raise ValueError(f"scenario joystick.hoist_value must be in -1..1 (of full speed), not 0, got {hoist}")
        q = jp.hoist_during_travel(rate, travel_axis=int(spec.get("travel_axis", 0)),
                                   hoist_speed_q15=int(round(hoist * 32767)),
                                   hoist_start_s=float(spec.get("hoist_start_s", 0.5)),
                                   hoist_duration_s=float(spec.get("hoist_duration_s", 1.5)), **shape)
    elif name == "taps":
        value = float(spec.get("value", 0.5))
        if not -1.0 <= value <= 1.0:
            raise ValueError(f"scenario joystick.value must be in -1..1 (of full speed), got {value}")
        q = jp.taps(rate, durations_s=[float(d) for d in spec.get("durations_s", [0.05, 0.1, 0.15])],
                    amplitude_q15=int(round(value * 32767)), gap_s=float(spec.get("gap_s", 0.5)),
                    lead_s=float(spec.get("start_s", 0.1)), tail_s=0.0,
                    alternate_sign=bool(spec.get("alternate_sign", False)))
    else:
        if "path" not in spec:
            raise ValueError("scenario joystick.path: required for profile 'csv'")
        p = Path(spec["path"])
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        q = jp.from_csv(p, rate, full_speed_mps=float(full_speed_mps))
    q = np.asarray(q, dtype=np.int16)
    if len(q) > n_ticks:
        if np.any(q[n_ticks:] != 0):
            raise ValueError(f"scenario duration_s: the joystick profile lasts {len(q) * tick_s:.3f} s, "
                             f"longer than the run ({n_ticks * tick_s:.3f} s)")
        q = q[:n_ticks]
    return np.concatenate([q, np.zeros((n_ticks - len(q),) + q.shape[1:], np.int16)])
