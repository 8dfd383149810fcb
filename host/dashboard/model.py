"""What the dashboard shows of a table, computed with the project's own library functions.

* :func:`table_view`: a table (or table set) image as the page shows it: per table its taps
  (delays in ticks and s, gains as fractions), its duration, and the set's qualify time, dead
  time, link timeout, deadband, sequence and rope breakpoints (:func:`host.table.decode_set`,
  :func:`host.design.dead_time_ticks`).
* :func:`sensitivity_curves`: V (fraction) over frequency of each table's quantized taps
  (:func:`shapers.core.vibration`, the function every design is verified with).
* :func:`crane_mode_bands_hz`: the crane file's mode bands (:func:`host.design.bands_for_crane`).
* :func:`predicted_residual`: a move (the paper's trapezoid, scaled) through the table's gate and
  convolution (:func:`hil.firmware.accepted_input`, :func:`hil.firmware.reference_output`) into
  the HIL's multibody crane (:func:`hil.closed_loop.drive_crane`), its residual swing
  (:func:`hil.metrics.run_metrics`) shaped and unshaped.

Example::

    from host import table as tb
    view = table_view(tb.encode_table([0, 40], [16384, 16384], qualify_ticks=30), tick_us=5000)
    view["tables"][0]["duration_s"]      # 0.2
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from host import table as tb
from host import wire
from host.design import DEFAULT_INSENSITIVITY, DEFAULT_MAX_AMPLITUDE_DEG, bands_for_crane, dead_time_ticks, resolve_crane

__all__ = ["crane_mode_bands_hz", "predicted_residual", "sensitivity_curves", "table_view", "frequency_grid_hz"]

#: Q15 unity gain: a table's gains sum to this.
_UNITY_Q15 = 1 << 15


def _signed_q15(g: int) -> int:
    """A tap gain as stored (u16) read as the signed fraction numerator the firmware uses."""
    return g - (1 << 16) if g > _UNITY_Q15 else g


def table_view(image: bytes, tick_us: int) -> dict[str, Any]:
    """The fields of a table or table-set image, in units a person reads.

    Parameters
    ----------
    image : bytes
        The table (READ_TABLE of the active one, or ``Design.encode``).
    tick_us : int
        The device's tick, us (delays and ticks become seconds with it).

    Returns
    -------
    dict
        ``sequence``, ``num_tables``, ``qualify_ticks``, ``qualify_s``, ``dead_time_ticks``,
        ``dead_time_s``, ``link_timeout_s``, ``deadband``, ``breakpoints_mm``, ``rope_source``,
        ``flags`` (wire.json table flag names: NO_DRIVE, ...), ``actuators`` and ``tables``: per table ``delays_ticks``, ``delays_s``, ``gains_q15``,
        ``gains`` (fractions), ``num_taps``, ``duration_s``. ValueError (TableError) for an image
        that does not decode.

    Examples
    --------
    >>> v = table_view(tb.encode_table([0, 40], [16384, 16384], qualify_ticks=30), 5000)
    >>> v["tables"][0]["duration_s"], v["dead_time_s"]
    (0.2, 0.145)
    """
    if tick_us <= 0:
        raise ValueError(f"tick_us must be > 0 us, got {tick_us}")
    s = tb.decode_set(bytes(image))
    tick_s = tick_us / 1e6
    tables = []
    for t in s["tables"]:
        d = [int(x) for x in t["delays_ticks"]]
        g = [_signed_q15(int(x)) for x in t["gains_q15"]]
        tables.append({"delays_ticks": d, "delays_s": [round(x * tick_s, 9) for x in d],
                       "gains_q15": g, "gains": [x / _UNITY_Q15 for x in g], "num_taps": len(d),
                       "duration_s": round((d[-1] if d else 0) * tick_s, 9)})
    q = int(s["qualify_ticks"])
    dead = dead_time_ticks(q)
    return {"sequence": int(s["sequence"]), "num_tables": len(tables), "qualify_ticks": q,
            "qualify_s": round(q * tick_s, 9), "dead_time_ticks": dead, "dead_time_s": round(dead * tick_s, 9),
            "link_timeout_s": round(int(s["link_timeout_ticks"]) * tick_s, 9),
            "deadband": int(s["deadband_q15"]) / _UNITY_Q15, "breakpoints_mm": [int(b) for b in s["breakpoints_mm"]],
            "rope_source": int(s["rope_source"]), "actuators": s["actuators"], "tables": tables,
            "flags": [name for name, bit in wire.TABLE_FLAGS.items() if int(s["flags"]) & bit],
            "tick_us": int(tick_us)}


def frequency_grid_hz(bands_hz: Sequence[tuple[float, float]] = (), n: int = 400) -> np.ndarray:
    """The frequencies (Hz) the sensitivity curves are drawn on: 0.05 Hz to twice the highest band
    edge (at least 5 Hz), ``n`` points.

    >>> frequency_grid_hz([(1.0, 4.0)], n=3).tolist()
    [0.05, 4.025, 8.0]
    """
    top = max([5.0] + [2.0 * float(hi) for _, hi in bands_hz])
    return np.linspace(0.05, top, int(n))


def sensitivity_curves(view: dict[str, Any], freq_hz: Sequence[float], damping: float = 0.0) -> list[list[float]]:
    """V (fraction of the unshaped residual vibration) of each table of ``view`` at ``freq_hz``.

    Parameters
    ----------
    view : dict
        A :func:`table_view`.
    freq_hz : sequence of float
        Frequencies, Hz.
    damping : float
        Damping ratio of the mode (0: undamped).

    Returns
    -------
    list of list of float
        One curve per table, ``len(freq_hz)`` values each.

    Examples
    --------
    >>> v = table_view(tb.encode_table([0, 100], [16384, 16384]), 5000)   # a ZV for 1 Hz
    >>> round(sensitivity_curves(v, [1.0])[0][0], 6)
    0.0
    """
    from shapers.core import vibration

    f = np.asarray(freq_hz, dtype=float)
    return [np.asarray(vibration(np.asarray(t["gains"]), np.asarray(t["delays_s"]), f, damping), dtype=float).tolist()
            for t in view["tables"]]


def crane_mode_bands_hz(crane: "str | Path", *, insensitivity: float | None = DEFAULT_INSENSITIVITY,
                        max_amplitude_deg: float | None = DEFAULT_MAX_AMPLITUDE_DEG) -> dict[str, Any]:
    """The crane file's (or preset's) mode bands, as the design uses them.

    Returns ``{"bands_hz": [[low, high], ...], "modes_hz": [...], "name": ...}``; the bands are
    :func:`host.design.bands_for_crane`'s (amplitude bands widened by ``insensitivity``).

    Example: ``crane_mode_bands_hz("fmi")["modes_hz"]`` is the Table 1 crane's two modes.
    """
    crane_obj, name = resolve_crane(crane)
    bands, modes = bands_for_crane(crane_obj, insensitivity, max_amplitude_deg)
    return {"bands_hz": [[float(lo), float(hi)] for lo, hi in bands],
            "modes_hz": [float(m) for m in np.asarray(modes).ravel()], "name": str(name)}


def predicted_residual(view: dict[str, Any], crane: "str | Path", *, speed_fraction: float = 1.0,
                       cruise_s: float = 0.25, table: int = 0, tail_s: float = 4.0) -> dict[str, Any]:
    """The residual swing of the HIL's multibody crane after a trapezoid move, through the table
    and without it.

    The move is the paper's trapezoid (:func:`host.joystick_profiles.trapezoid`, 0.8 m/s^2 ramps)
    to ``speed_fraction`` of the crane's full speed with ``cruise_s`` s at speed, then ``tail_s``
    s at rest; it passes the table's gate (qualify ticks) and convolution exactly as the firmware
    computes them (:mod:`hil.firmware`'s reference models, one tick = the table's tick), and the
    shaped command drives :func:`hil.closed_loop.drive_crane` (the crane's own servo and actuator).

    Parameters
    ----------
    view : dict
        A :func:`table_view` (its tick must be the HIL's 5 ms tick).
    crane : str or Path
        Crane file or preset name.
    speed_fraction : float
        Top speed, fraction of full speed (0 < x <= 1).
    cruise_s : float
        Time at top speed, s (>= 0).
    table : int
        Which table of a set (0 with one table).
    tail_s : float
        Time simulated after the move, s.

    Returns
    -------
    dict
        ``residual_deg`` and ``unshaped_residual_deg`` (per link, deg), ``residual_pct`` (the
        worse link's shaped residual over the unshaped one, %), ``move_s``, ``travel_m``.

    Examples
    --------
    >>> from host import table as tb                                          # doctest: +SKIP
    >>> r = predicted_residual(table_view(tb.encode_table([0], [32768]), 5000), "fmi")  # doctest: +SKIP
    >>> round(r["residual_pct"])                                              # doctest: +SKIP
    100
    """
    from hil.closed_loop import TICK_S, drive_crane
    from hil.firmware import accepted_input, reference_output
    from hil.metrics import run_metrics
    from host import joystick_profiles as jp

    if abs(view["tick_us"] / 1e6 - TICK_S) > 1e-12:
        raise ValueError(f"the HIL model runs a {TICK_S * 1e3:g} ms tick; this table is for {view['tick_us']} us")
    if not (0.0 < speed_fraction <= 1.0):
        raise ValueError(f"speed_fraction must be in (0, 1], got {speed_fraction}")
    if not (math.isfinite(cruise_s) and 0.0 <= cruise_s <= 60.0):
        raise ValueError(f"cruise_s must be in 0..60 s, got {cruise_s}")
    if not 0 <= table < view["num_tables"]:
        raise ValueError(f"table must be 0..{view['num_tables'] - 1}, got {table}")
    crane_obj, _ = resolve_crane(crane)
    full = float(crane_obj.full_speed_mps)
    joy = jp.trapezoid(1.0 / TICK_S, top_speed_mps=speed_fraction * full, cruise_s=cruise_s,
                       full_speed_mps=full, tail_s=tail_s).astype(np.int64)
    t = view["tables"][table]
    acc = accepted_input(joy, view["qualify_ticks"])
    shaped = reference_output(acc, t["delays_ticks"], t["gains_q15"])
    actuator = None if crane_obj.actuator.is_ideal else crane_obj.actuator
    t_s = np.arange(joy.size) * TICK_S
    out = {}
    for name, cmd in (("shaped", shaped), ("unshaped", acc)):
        run = drive_crane(crane_obj, cmd, full, float(crane_obj.servo_tau_s), actuator=actuator)
        out[name] = run_metrics(t_s, joy, cmd, run["x_m"], run["theta_deg"], input_q15=acc)
    res, unres = out["shaped"].residual_deg, out["unshaped"].residual_deg
    worst = int(np.argmax(unres))
    pct = 100.0 * max(res) / unres[worst] if unres[worst] > 0 else math.nan
    return {"residual_deg": [float(x) for x in res], "unshaped_residual_deg": [float(x) for x in unres],
            "residual_pct": float(pct), "move_s": float(np.count_nonzero(joy) * TICK_S),
            "travel_m": float(out["shaped"].travel_m), "speed_fraction": float(speed_fraction),
            "cruise_s": float(cruise_s)}
