"""Trolley motion: piecewise-linear velocity commands and the servo (velocity loop) model.

A :class:`Profile` is a velocity command that is linear within segments and
may jump at segment starts: segment k covers ``[times_s[k], times_s[k+1])``
(the last one extends forever), with velocity
``v0_mps[k] + accel_mps2[k] * (t - times_s[k])``.  This covers the paper's
trapezoid, any trapezoid shaped by an impulse sequence (still piecewise
linear), and a sampled command stream held for one tick each.

A :class:`LengthProfile` is a prescribed hoisted length L(t): an initial length plus the
travel of a hoisting-speed :class:`Profile` (positive speed pays rope out: the hook goes down),
so L is piecewise quadratic with L' and L'' known exactly (``plant.multibody`` hoisting, and
the variable-length equations of ``plant.lagrange``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Profile", "trapezoid_profile", "sampled_profile", "ServoModel", "PAPER_TRAPEZOID",
           "LengthProfile", "length_profile", "hoist_profile"]


@dataclass(frozen=True)
class Profile:
    """Piecewise-linear trolley velocity command (m/s, s) starting at x = 0.

    Example:
        >>> p = trapezoid_profile(0.8, 1.0, 0.25); float(p.velocity(1.3)), round(float(p.position(10.0)), 6)
        (1.0, 1.5)
    """

    times_s: np.ndarray
    v0_mps: np.ndarray
    accel_mps2: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, float)
        v = np.asarray(self.v0_mps, float)
        a = np.asarray(self.accel_mps2, float)
        if t.ndim != 1 or t.size == 0 or v.shape != t.shape or a.shape != t.shape:
            raise ValueError("times_s, v0_mps and accel_mps2 must be 1-D arrays of the same length")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
            raise ValueError("profile values must be finite")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ValueError("times_s must start at 0 and increase strictly")
        if a[-1] != 0.0:
            raise ValueError("accel_mps2 of the last segment must be 0 (the command ends constant)")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "v0_mps", v)
        object.__setattr__(self, "accel_mps2", a)

    def _seg(self, t: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, None)

    def velocity(self, t_s) -> np.ndarray:
        """Commanded velocity, m/s, at times t_s (right-continuous; 0 before t = 0)."""
        t = np.asarray(t_s, float)
        k = self._seg(t)
        v = self.v0_mps[k] + self.accel_mps2[k] * (t - self.times_s[k])
        return np.where(t < 0, 0.0, v)

    def acceleration(self, t_s) -> np.ndarray:
        """Commanded acceleration, m/s^2 (within segments; jumps are not impulses here)."""
        t = np.asarray(t_s, float)
        return np.where(t < 0, 0.0, self.accel_mps2[self._seg(t)])

    def _x0(self) -> np.ndarray:
        dt = np.diff(self.times_s)
        inc = self.v0_mps[:-1] * dt + 0.5 * self.accel_mps2[:-1] * dt ** 2
        return np.concatenate([[0.0], np.cumsum(inc)])

    def position(self, t_s) -> np.ndarray:
        """Position, m, of an ideal trolley following the command from x = 0."""
        t = np.asarray(t_s, float)
        k = self._seg(t)
        dt = t - self.times_s[k]
        x = self._x0()[k] + self.v0_mps[k] * dt + 0.5 * self.accel_mps2[k] * dt ** 2
        return np.where(t < 0, 0.0, x)

    @property
    def end_time_s(self) -> float:
        """Start of the final (constant) segment: the trolley has stopped after it if v = 0."""
        return float(self.times_s[-1])

    def shaped(self, amplitudes, times_s) -> "Profile":
        """The command convolved with an impulse sequence: sum_i A_i v(t - T_i).

        Example:
            >>> p = trapezoid_profile(0.8, 1.0, 0.25).shaped([0.5, 0.5], [0.0, 0.2])
            >>> round(float(p.position(20.0)), 9)
            1.5
        """
        amps = np.asarray(amplitudes, float)
        delays = np.asarray(times_s, float)
        if amps.ndim != 1 or amps.size == 0 or delays.shape != amps.shape:
            raise ValueError("amplitudes and times_s must be 1-D arrays of the same length")
        if delays[0] != 0.0 or np.any(np.diff(delays) <= 0):
            raise ValueError("shaper times_s must start at 0 and increase strictly")
        if not np.all(np.isfinite(amps)):
            raise ValueError("shaper amplitudes must be finite")
        knots = np.unique(np.concatenate([self.times_s + d for d in delays]))
        # evaluate inside each segment of the union (at its midpoint, away from rounding at the
        # knots) and extrapolate the linear piece back to the segment start
        mid = np.concatenate([(knots[:-1] + knots[1:]) / 2, [knots[-1] + 1.0]])
        v_mid = np.zeros_like(knots)
        acc = np.zeros_like(knots)
        for a_i, d in zip(amps, delays):
            shifted = mid - d
            inside = shifted >= 0
            v_mid += a_i * np.where(inside, self.velocity(np.where(inside, shifted, 0.0)), 0.0)
            acc += a_i * np.where(inside, self.acceleration(np.where(inside, shifted, 0.0)), 0.0)
        v0 = v_mid - acc * (mid - knots)
        acc[-1] = 0.0
        return Profile(knots, v0, acc)


def trapezoid_profile(accel_mps2: float = 0.8, top_speed_mps: float = 1.0, cruise_s: float = 0.25,
                      decel_mps2: float | None = None) -> Profile:
    """Trapezoidal velocity: accelerate to top speed, cruise, decelerate to rest.

    The paper's manoeuvre is ``trapezoid_profile(0.8, 1.0, 0.25)``: 1.25 s ramps,
    1.5 m of travel.

    Example:
        >>> trapezoid_profile(0.8, 1.0, 0.25).times_s.tolist()
        [0.0, 1.25, 1.5, 2.75]
    """
    for name, value in (("accel_mps2", accel_mps2), ("top_speed_mps", top_speed_mps)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be positive, got {value!r}")
    if not np.isfinite(cruise_s) or cruise_s < 0:
        raise ValueError(f"cruise_s must not be negative, got {cruise_s!r}")
    dec = accel_mps2 if decel_mps2 is None else decel_mps2
    if not np.isfinite(dec) or dec <= 0:
        raise ValueError(f"decel_mps2 must be positive, got {decel_mps2!r}")
    t_up = top_speed_mps / accel_mps2
    t_dn = top_speed_mps / dec
    if cruise_s > 0:
        times = [0.0, t_up, t_up + cruise_s, t_up + cruise_s + t_dn]
        v0 = [0.0, top_speed_mps, top_speed_mps, 0.0]
        acc = [accel_mps2, 0.0, -dec, 0.0]
    else:
        times = [0.0, t_up, t_up + t_dn]
        v0 = [0.0, top_speed_mps, 0.0]
        acc = [accel_mps2, -dec, 0.0]
    return Profile(np.array(times), np.array(v0), np.array(acc))


#: The paper's reference manoeuvre (section 7): 0.8 m/s^2 to 1 m/s, 0.25 s cruise, 0.8 m/s^2 to rest.
PAPER_TRAPEZOID = trapezoid_profile(0.8, 1.0, 0.25)


def sampled_profile(velocities_mps, dt_s: float) -> Profile:
    """A command stream: velocity ``velocities_mps[k]`` held over ``[k dt, (k+1) dt)``, then 0.

    Example:
        >>> float(sampled_profile([0.1, 0.2], 0.005).velocity(0.006))
        0.2
    """
    v = np.asarray(velocities_mps, float)
    if v.ndim != 1 or v.size == 0:
        raise ValueError("velocities_mps must be a non-empty 1-D array")
    if not np.isfinite(dt_s) or dt_s <= 0:
        raise ValueError(f"dt_s must be positive, got {dt_s!r}")
    times = np.arange(v.size + 1) * dt_s
    v0 = np.concatenate([v, [0.0]])
    return Profile(times, v0, np.zeros_like(times))


@dataclass(frozen=True)
class LengthProfile:
    """A prescribed hoisted length, m: ``L(t) = length0_m + rate.position(t)``.

    Attributes:
        length0_m: the length at t = 0, m.
        rate: the hoisting speed L'(t), m/s (a :class:`Profile`: piecewise linear, jumps
            allowed; positive lowers the hook).

    Calling it gives ``(L, L', L'')`` (m, m/s, m/s^2) at the times t (s), the form
    :func:`plant.lagrange.simulate_minimal` and :class:`plant.multibody.MultibodyCrane` take.

    Example:
        >>> p = hoist_profile(2.0, [(0.0, 6.0, 1.0, 0.5)])
        >>> [round(float(v), 6) for v in p(np.array([0.0, 1.0, 20.0]))[0]]
        [2.0, 2.25, 8.0]
    """

    length0_m: float
    rate: Profile

    def __post_init__(self) -> None:
        if isinstance(self.length0_m, bool) or not np.isfinite(self.length0_m) or self.length0_m <= 0:
            raise ValueError(f"length0_m must be positive, got {self.length0_m!r}")
        if not isinstance(self.rate, Profile):
            raise ValueError("rate must be a Profile (the hoisting speed)")
        object.__setattr__(self, "length0_m", float(self.length0_m))

    def length_m(self, t_s) -> np.ndarray:
        """L(t), m."""
        return self.length0_m + self.rate.position(t_s)

    def rate_mps(self, t_s) -> np.ndarray:
        """L'(t), m/s (right-continuous)."""
        return self.rate.velocity(t_s)

    def accel_mps2(self, t_s) -> np.ndarray:
        """L''(t), m/s^2 (within segments)."""
        return self.rate.acceleration(t_s)

    def __call__(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.length_m(t_s), self.rate_mps(t_s), self.accel_mps2(t_s)

    @property
    def times_s(self) -> np.ndarray:
        """The breakpoints, s, where L' or L'' may jump."""
        return self.rate.times_s

    @property
    def is_constant(self) -> bool:
        """True if the length never changes."""
        return bool(np.all(self.rate.v0_mps == 0.0) and np.all(self.rate.accel_mps2 == 0.0))

    def extrema_m(self, t_end_s: float) -> tuple[float, float]:
        """The smallest and largest L over [0, t_end_s], m (exact: knots, ends and the turning
        points inside segments).

        Example:
            >>> hoist_profile(2.0, [(0.0, 6.0, 1.0, 0.5), (10.0, -5.0, 1.0, 0.5)]).extrema_m(30.0)
            (2.0, 8.0)
        """
        r = self.rate
        t = [0.0, float(t_end_s)] + [float(k) for k in r.times_s if 0.0 < k < t_end_s]
        turn = np.where(r.accel_mps2 != 0.0, r.times_s - r.v0_mps / np.where(r.accel_mps2 != 0.0, r.accel_mps2, 1.0),
                        -1.0)
        seg_end = np.concatenate([r.times_s[1:], [np.inf]])
        inside = (turn > r.times_s) & (turn < seg_end) & (turn > 0.0) & (turn < t_end_s)
        t += [float(v) for v in turn[inside]]
        values = self.length_m(np.array(t))
        return float(values.min()), float(values.max())

    def segment(self, t0_s: float, t1_s: float):
        """``length(t) -> (L, L', L'')`` within one segment [t0, t1] of the profile (m, m/s,
        m/s^2): the quadratic with L'' constant at its midpoint value, so an integrator's stage
        at t1 does not see the next segment's acceleration."""
        mid = 0.5 * (t0_s + t1_s)
        lac = float(self.accel_mps2(mid))
        l0 = float(self.length_m(t0_s))
        r0 = float(self.rate_mps(mid)) - lac * 0.5 * (t1_s - t0_s)

        def seg(t, base=float(t0_s), l0=l0, r0=r0, lac=lac):
            s = t - base
            return l0 + r0 * s + 0.5 * lac * s * s, r0 + lac * s, lac

        return seg

    @staticmethod
    def from_callable(length_fn, t_end_s: float, dt_s: float) -> "LengthProfile":
        """Sample a callable ``length_fn(t) -> (L, L', ...)`` every dt_s over [0, t_end_s] into a
        LengthProfile whose speed is linear between the samples' L' (so L' is continuous and L
        follows the callable to O(dt^2)); the speed is held after t_end_s.

        Example:
            >>> p = LengthProfile.from_callable(lambda t: (3.0 + 0.0 * t, 0.0 * t), 1.0, 0.1)
            >>> float(p.length_m(0.55))
            3.0
        """
        if not (np.isfinite(t_end_s) and t_end_s > 0 and np.isfinite(dt_s) and dt_s > 0):
            raise ValueError("t_end_s and dt_s must be positive")
        n = int(np.ceil(t_end_s / dt_s - 1e-9))
        t = np.arange(n + 1) * dt_s
        out = length_fn(t)
        length = np.broadcast_to(np.asarray(out[0], float), t.shape)
        rate = np.broadcast_to(np.asarray(out[1], float), t.shape)
        if not (np.all(np.isfinite(length)) and np.all(np.isfinite(rate))):
            raise ValueError("the length callable must give finite lengths and rates")
        acc = np.concatenate([np.diff(rate) / dt_s, [0.0]])
        return LengthProfile(float(length[0]), Profile(t, rate.copy(), acc))


def length_profile(length_m) -> LengthProfile:
    """A LengthProfile from what a simulation may be given: a LengthProfile (as it is) or a
    constant length (m).

    Example:
        >>> length_profile(4.0).is_constant
        True
    """
    if isinstance(length_m, LengthProfile):
        return length_m
    if isinstance(length_m, bool) or not isinstance(length_m, (int, float, np.floating, np.integer)):
        raise ValueError(f"a length profile must be a LengthProfile or a length in m, got {length_m!r}")
    zero = np.zeros(1)
    return LengthProfile(float(length_m), Profile(zero, zero, zero))


def hoist_profile(length0_m: float, moves) -> LengthProfile:
    """A hoisted length from rest: trapezoidal hoisting moves, each ``(start_s, delta_m, speed_mps,
    accel_mps2)`` (delta > 0 lowers the hook; a move too short for its speed is triangular).
    Moves may overlap (their speeds add).

    Example:
        >>> p = hoist_profile(2.0, [(1.0, 6.0, 1.0, 0.5), (11.0, -5.0, 1.0, 0.5)])
        >>> [round(float(v), 9) for v in p.length_m(np.array([1.0, 9.0, 18.0]))]
        [2.0, 8.0, 3.0]
    """
    knots: list[float] = [0.0]
    parts = []
    for start, delta, speed, accel in moves:
        for name, v in (("start_s", start), ("speed_mps", speed), ("accel_mps2", accel), ("delta_m", delta)):
            if not np.isfinite(v):
                raise ValueError(f"hoist move {name} must be finite, got {v!r}")
        if start < 0 or speed <= 0 or accel <= 0 or delta == 0:
            raise ValueError("a hoist move needs start_s >= 0, speed_mps > 0, accel_mps2 > 0 and delta_m != 0")
        dist = abs(float(delta))
        peak = min(float(speed), float(np.sqrt(dist * accel)))
        cruise = (dist - peak ** 2 / accel) / peak
        p = trapezoid_profile(accel, peak, max(cruise, 0.0))
        parts.append((p, float(np.sign(delta)), float(start)))
        knots += [float(start) + float(k) for k in p.times_s]
    knots_a = np.unique(np.array(knots))
    mid = np.concatenate([(knots_a[:-1] + knots_a[1:]) / 2, [knots_a[-1] + 1.0]])
    v_mid = np.zeros_like(knots_a)
    acc = np.zeros_like(knots_a)
    for p, sign, start in parts:
        shifted = mid - start
        inside = shifted >= 0
        v_mid += sign * np.where(inside, p.velocity(np.where(inside, shifted, 0.0)), 0.0)
        acc += sign * np.where(inside, p.acceleration(np.where(inside, shifted, 0.0)), 0.0)
    v0 = v_mid - acc * (mid - knots_a)
    acc[-1] = 0.0
    v0[-1] = 0.0 if np.isclose(v0[-1], 0.0, atol=1e-12) else v0[-1]
    return LengthProfile(float(length0_m), Profile(knots_a, v0, acc))


@dataclass(frozen=True)
class ServoModel:
    """First-order velocity loop: ``tau v' = v_cmd - v`` (ideal, v = v_cmd, when tau_s = 0).

    Example:
        >>> s = ServoModel(0.1); round(float(s.velocity(trapezoid_profile(1.0, 1.0, 1.0), 0.1)), 6)
        0.036788
    """

    tau_s: float = 0.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.tau_s) or self.tau_s < 0:
            raise ValueError(f"tau_s must not be negative, got {self.tau_s!r}")

    def velocity(self, profile: Profile, t_s) -> np.ndarray:
        """Closed-form servo output velocity, m/s, for a piecewise-linear command, from rest at t = 0."""
        t = np.atleast_1d(np.asarray(t_s, float))
        if self.tau_s == 0.0:
            return profile.velocity(t).reshape(np.shape(t_s))
        tau = self.tau_s
        knots = profile.times_s
        # velocity at each knot (propagate the lag segment by segment, exactly)
        v_k = np.empty(knots.size)
        v = 0.0
        for k in range(knots.size):
            v_k[k] = v
            if k + 1 < knots.size:
                v = self._propagate(v, profile.v0_mps[k], profile.accel_mps2[k], knots[k + 1] - knots[k])
        k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, None)
        out = self._propagate(v_k[k], profile.v0_mps[k], profile.accel_mps2[k], t - knots[k])
        return np.where(t < 0, 0.0, out).reshape(np.shape(t_s))

    def _propagate(self, v_start, u0, ua, dt):
        # tau v' = u0 + ua s - v  =>  v(s) = u0 + ua (s - tau) + (v_start - u0 + ua tau) e^{-s/tau}
        tau = self.tau_s
        return u0 + ua * (dt - tau) + (v_start - u0 + ua * tau) * np.exp(-dt / tau)
