"""Actuators as they are: a proportional valve (or a drive) between the firmware's command and the
crane's velocity, described in the crane file's ``[actuator]`` table (docs/crane-file.md).

The command ``u`` is the firmware's output as a fraction of full scale (-1 .. 1). In order:

1. **hysteresis** (the spool's magnetic hysteresis / friction, a play of total width
   ``hysteresis_frac``): the effective spool position ``s`` follows ``u`` only once ``u`` has
   moved ``hysteresis_frac / 2`` past it;
2. **rate limit**: the spool moves by at most ``rate_limit_fps`` (full travel per second);
3. **dead band** (the spool's overlap): no flow for ``-deadband_neg_frac <= s <= deadband_pos_frac``;
   past it the flow rises linearly to ``gain_pos`` (``gain_neg``) of full speed at full spool
   travel: ``q = gain_pos * (s - deadband_pos_frac) / (1 - deadband_pos_frac)`` for
   ``s > deadband_pos_frac``, and the mirror image on the negative side;
4. **saturation** at ``saturation_frac`` of full speed;
5. **lag**: first order (time constant ``lag_tau_s``) or second order (natural frequency
   ``lag_hz``, damping ratio ``lag_zeta``), discretised exactly for a command held over each
   step (zero-order hold).

The result is the trolley's velocity demand as a fraction of full speed, which the multibody
crane follows through its own ``[servo]`` loop (an ideal one when the lag is modelled here).

Example
-------
>>> import numpy as np
>>> a = Actuator(deadband_pos_frac=0.1, deadband_neg_frac=0.1)
>>> np.round(a.static_flow(np.array([0.05, 0.1, 0.55, 1.0, -0.55])), 3).tolist()
[0.0, 0.0, 0.5, 1.0, -0.5]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

__all__ = ["Actuator", "actuator_from_dict", "IDEAL"]

_KEYS = ("deadband_pos_frac", "deadband_neg_frac", "gain_pos", "gain_neg", "saturation_frac", "rate_limit_fps",
         "hysteresis_frac", "lag_order", "lag_tau_s", "lag_hz", "lag_zeta")


@dataclass(frozen=True)
class Actuator:
    """A valve (or drive) model; every field a fraction of full scale, a time or a frequency.

    Attributes
    ----------
    deadband_pos_frac, deadband_neg_frac : float
        Spool travel without flow on each side (fraction of full travel, 0 .. 0.5).
    gain_pos, gain_neg : float
        Flow at full spool travel on each side (fraction of full speed, > 0).
    saturation_frac : float
        The largest flow (fraction of full speed, > 0).
    rate_limit_fps : float
        The most the spool moves per second (full travel per second); ``inf``: no limit.
    hysteresis_frac : float
        Total width of the spool's play (fraction of full travel, 0 .. 0.2).
    lag_order : int
        0 (no lag here), 1 or 2.
    lag_tau_s : float
        First-order time constant, s.
    lag_hz, lag_zeta : float
        Second-order natural frequency (Hz) and damping ratio.
    """

    deadband_pos_frac: float = 0.0
    deadband_neg_frac: float = 0.0
    gain_pos: float = 1.0
    gain_neg: float = 1.0
    saturation_frac: float = 1.0
    rate_limit_fps: float = math.inf
    hysteresis_frac: float = 0.0
    lag_order: int = 0
    lag_tau_s: float = 0.0
    lag_hz: float = 0.0
    lag_zeta: float = 1.0

    def __post_init__(self) -> None:
        for name in ("deadband_pos_frac", "deadband_neg_frac"):
            if not 0.0 <= getattr(self, name) <= 0.5:
                raise ValueError(f"actuator.{name} must be in 0 .. 0.5, got {getattr(self, name)!r}")
        for name in ("gain_pos", "gain_neg", "saturation_frac", "rate_limit_fps"):
            v = getattr(self, name)
            if not (v > 0.0) or (name != "rate_limit_fps" and not math.isfinite(v)):
                raise ValueError(f"actuator.{name} must be positive, got {v!r}")
        if not 0.0 <= self.hysteresis_frac <= 0.2:
            raise ValueError(f"actuator.hysteresis_frac must be in 0 .. 0.2, got {self.hysteresis_frac!r}")
        if self.lag_order not in (0, 1, 2):
            raise ValueError(f"actuator.lag_order must be 0, 1 or 2, got {self.lag_order!r}")
        if self.lag_order == 1 and not self.lag_tau_s > 0.0:
            raise ValueError("actuator.lag_order 1 needs lag_tau_s > 0")
        if self.lag_order == 2 and not (self.lag_hz > 0.0 and self.lag_zeta > 0.0):
            raise ValueError("actuator.lag_order 2 needs lag_hz > 0 and lag_zeta > 0")

    @property
    def is_ideal(self) -> bool:
        """True when the model passes the command unchanged (no dead band, unit gains, ...)."""
        return self == Actuator()

    def replace(self, **changes: Any) -> "Actuator":
        """A copy with some fields changed."""
        return Actuator(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})

    def static_flow(self, spool_frac: np.ndarray) -> np.ndarray:
        """The dead band, side gains and saturation of spool positions (vectorised).

        Parameters
        ----------
        spool_frac : ndarray
            Spool positions, fraction of full travel.

        Returns
        -------
        ndarray
            Flow as a fraction of full speed, within ``+-saturation_frac``.
        """
        s = np.asarray(spool_frac, dtype=float)
        dp, dn = self.deadband_pos_frac, self.deadband_neg_frac
        q = np.where(s > dp, self.gain_pos * (s - dp) / (1.0 - dp),
                     np.where(s < -dn, self.gain_neg * (s + dn) / (1.0 - dn), 0.0))
        return np.clip(q, -self.saturation_frac, self.saturation_frac)

    def respond(self, command_frac: np.ndarray, dt_s: float) -> np.ndarray:
        """The actuator's output for a command held over each step of ``dt_s`` seconds, from rest.

        Parameters
        ----------
        command_frac : ndarray, shape (n,)
            The command per step, fraction of full scale.
        dt_s : float
            Step, s (the firmware's tick).

        Returns
        -------
        ndarray, shape (n,)
            The velocity demand per step (fraction of full speed), after the lag.
        """
        u = np.asarray(command_frac, dtype=float)
        n = u.shape[0]
        s = u.copy()
        if self.hysteresis_frac > 0.0:                     # play: recursive, one pass
            h = self.hysteresis_frac / 2.0
            pos = 0.0
            for k in range(n):
                if u[k] > pos + h:
                    pos = u[k] - h
                elif u[k] < pos - h:
                    pos = u[k] + h
                s[k] = pos
        if math.isfinite(self.rate_limit_fps):             # the spool's slew: recursive
            r = self.rate_limit_fps * dt_s
            out = np.empty(n)
            prev = 0.0
            for k in range(n):
                prev += min(r, max(-r, s[k] - prev))
                out[k] = prev
            s = out
        q = self.static_flow(s)                            # vectorised
        if self.lag_order == 0:
            return q
        return _lag(q, dt_s, self.lag_order, self.lag_tau_s, self.lag_hz, self.lag_zeta)


def _lag(q: np.ndarray, dt_s: float, order: int, tau_s: float, hz: float, zeta: float) -> np.ndarray:
    """First- or second-order lag of unit DC gain, exact zero-order-hold discretisation."""
    from scipy.linalg import expm

    if order == 1:
        a_c = np.array([[-1.0 / tau_s]])
        b_c = np.array([[1.0 / tau_s]])
        c = np.array([1.0])
    else:
        w = 2.0 * math.pi * hz
        a_c = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
        b_c = np.array([[0.0], [w * w]])
        c = np.array([1.0, 0.0])
    m = a_c.shape[0]
    big = np.zeros((m + 1, m + 1))
    big[:m, :m] = a_c * dt_s
    big[:m, m:] = b_c * dt_s
    e = expm(big)
    a_d, b_d = e[:m, :m], e[:m, m]
    x = np.zeros(m)
    out = np.empty(q.shape[0])
    for k in range(q.shape[0]):
        x = a_d @ x + b_d * q[k]
        out[k] = c @ x
    return out


IDEAL = Actuator()


def actuator_from_dict(table: Mapping[str, Any]) -> Actuator:
    """An :class:`Actuator` from a crane file's ``[actuator]`` table (ValueError names a bad key).

    >>> actuator_from_dict({"deadband_pos_frac": 0.12, "deadband_neg_frac": 0.12}).deadband_pos_frac
    0.12
    """
    if not isinstance(table, Mapping):
        raise ValueError("[actuator] must be a table")
    bad = set(table) - set(_KEYS)
    if bad:
        raise ValueError(f"[actuator] has unknown key(s): {', '.join(sorted(bad))}")
    vals: dict[str, Any] = {}
    for k, v in table.items():
        if k == "lag_order":
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"[actuator] lag_order must be an integer, got {v!r}")
            vals[k] = v
        else:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"[actuator] {k} must be a number, got {v!r}")
            vals[k] = float(v)
    return Actuator(**vals)
