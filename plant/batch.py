"""Many two-link cranes driven at once: the nonlinear minimal-coordinate model
(``plant.lagrange``'s equations) behind a first-order servo, fixed-step RK4, compiled with numba.

A campaign (``hil.campaign``) drives thousands of cranes, each by its own per-tick velocity
command. :class:`MinimalCrane` steps one crane a tick at a time (the single-run path);
:func:`drive_many` drives a whole batch over all of its ticks in one compiled call (the batched
path). Both call the same compiled step :func:`_step`, so a crane driven alone and the same
crane inside a batch give equal results to the last bit (``tests/hil/test_campaign.py``).

State (per crane): trolley position ``x_m``, trolley speed ``v_mps``, the link angles from
the downward vertical ``theta1, theta2`` (rad) and their rates (rad/s). The servo is
``v' = (u - v) / tau_s``, its acceleration ``a`` driving the links (the trolley is prescribed,
as in ``plant.lagrange.minimal_rhs``); ``tau_s = 0`` is an ideal servo (the speed jumps to the
command at the tick's start, the links take the impulse ``M(q) dw = -(k1 cos th1, k2 cos th2) dv``).
No hoisting: the rope length is constant over a run.

Why a model of its own beside ``plant.MultibodyCrane``: the body-coordinate model solves a
9-coordinate, 7-constraint system per derivative; these equations need a 2 x 2 solve, about ten
times less work per crane-second (``bench/campaign.py``). ``tests/hil/test_campaign.py`` checks
that both models agree on a run.

Example
-------
>>> import numpy as np
>>> from plant import preset
>>> from plant.batch import MinimalCrane, crane_parameters, drive_many
>>> c = preset("bay")
>>> one = MinimalCrane(c)
>>> v = np.zeros(400); v[:200] = c.full_speed_mps
>>> for u in v: one.step(float(u), 0.005)
>>> x, th = drive_many(crane_parameters([c]), v[None, :], 0.005)
>>> bool(x[0, -1] == one.x_m and th[0, -1, 1] == one.theta_deg[1])
True
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from plant import _kernel  # noqa: F401  (sets numba's cache directory before numba is imported)
from plant.multibody import DEFAULT_STEP_S
from numba import njit  # noqa: E402

__all__ = ["PARAMETERS", "crane_parameters", "MinimalCrane", "drive_many"]

#: The columns of :func:`crane_parameters`' array, in order.
PARAMETERS = ("a11", "a12", "a22", "k1", "k2", "damping1_nms", "damping2_nms", "g_mps2", "servo_k_per_s")
_NP = len(PARAMETERS)


def crane_parameters(cranes: Sequence, servo_tau_s: Sequence[float] | None = None) -> np.ndarray:
    """The per-crane constants of the minimal model, one row per crane.

    Parameters
    ----------
    cranes : sequence of plant.Crane
        Fixed configurations (``plant.configure``'s): link 1's length is constant.
    servo_tau_s : sequence of float, optional
        Each crane's servo time constant, s (default: the crane's own ``servo_tau_s``).

    Returns
    -------
    numpy.ndarray
        Shape ``(len(cranes), 9)``, columns :data:`PARAMETERS` (kg m^2, kg m, N m s, m/s^2, 1/s;
        the servo as ``1 / tau_s``, 0 for an ideal servo).
    """
    out = np.zeros((len(cranes), _NP))
    for i, c in enumerate(cranes):
        l1, l2 = c.link1, c.link2
        tau = float(c.servo_tau_s if servo_tau_s is None else servo_tau_s[i])
        if not (math.isfinite(tau) and tau >= 0.0):
            raise ValueError(f"servo_tau_s must not be negative, got {tau!r}")
        out[i] = (l1.mass_kg * l1.com_m ** 2 + l1.inertia_kgm2 + l2.mass_kg * l1.length_m ** 2,
                  l2.mass_kg * l1.length_m * l2.com_m, l2.mass_kg * l2.com_m ** 2 + l2.inertia_kgm2,
                  l1.mass_kg * l1.com_m + l2.mass_kg * l1.length_m, l2.mass_kg * l2.com_m,
                  l1.damping_nms, l2.damping_nms, c.g_mps2, 0.0 if tau == 0.0 else 1.0 / tau)
    return out


@njit(cache=True)
def _deriv(y, u, p, dy):
    """dy = f(y) for the command u held (state x, v, th1, th2, w1, w2)."""
    v, th1, th2, w1, w2 = y[1], y[2], y[3], y[4], y[5]
    a = p[8] * (u - v) if p[8] > 0.0 else 0.0
    s1 = math.sin(th1)
    c1 = math.cos(th1)
    s2 = math.sin(th2)
    c2 = math.cos(th2)
    cd = c1 * c2 + s1 * s2          # cos(th1 - th2)
    sd = s1 * c2 - c1 * s2          # sin(th1 - th2)
    m12 = p[1] * cd
    g = p[7]
    f1 = -p[1] * sd * w2 * w2 - p[3] * (g * s1 + a * c1) - p[5] * w1 + p[6] * (w2 - w1)
    f2 = p[1] * sd * w1 * w1 - p[4] * (g * s2 + a * c2) - p[6] * (w2 - w1)
    det = p[0] * p[2] - m12 * m12
    dy[0] = v
    dy[1] = a
    dy[2] = w1
    dy[3] = w2
    dy[4] = (p[2] * f1 - m12 * f2) / det
    dy[5] = (p[0] * f2 - m12 * f1) / det


@njit(cache=True)
def _step(y, u, dt, h_max, p, k1, k2, k3, k4, yt):
    """Advance one crane's state ``y`` by one tick ``dt`` (s) with the command ``u`` (m/s) held:
    RK4 steps of at most ``h_max`` (s); an ideal servo (p[8] == 0) jumps first."""
    if p[8] == 0.0:
        dv = u - y[1]
        if dv != 0.0:
            th1, th2 = y[2], y[3]
            m12 = p[1] * math.cos(th1 - th2)
            f1 = -p[3] * math.cos(th1) * dv
            f2 = -p[4] * math.cos(th2) * dv
            det = p[0] * p[2] - m12 * m12
            y[4] += (p[2] * f1 - m12 * f2) / det
            y[5] += (p[0] * f2 - m12 * f1) / det
            y[1] = u
    n = int(math.ceil(dt / h_max - 1e-9))
    if n < 1:
        n = 1
    h = dt / n
    for _ in range(n):
        _deriv(y, u, p, k1)
        for q in range(6):
            yt[q] = y[q] + 0.5 * h * k1[q]
        _deriv(yt, u, p, k2)
        for q in range(6):
            yt[q] = y[q] + 0.5 * h * k2[q]
        _deriv(yt, u, p, k3)
        for q in range(6):
            yt[q] = y[q] + h * k3[q]
        _deriv(yt, u, p, k4)
        for q in range(6):
            y[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])


@njit(cache=True)
def _step_one(y, u, dt, h_max, p):
    """:func:`_step` with its own scratch arrays (the single-crane call)."""
    _step(y, u, dt, h_max, p, np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6))


@njit(cache=True)
def _drive_many(par, vcmd, dt, h_max, out_x, out_th):
    """Every crane r from rest through its commands vcmd[r, :]: positions and angles (rad) at
    the end of each tick."""
    y = np.zeros(6)
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    yt = np.empty(6)
    for r in range(par.shape[0]):
        for q in range(6):
            y[q] = 0.0
        p = par[r]
        for k in range(vcmd.shape[1]):
            _step(y, vcmd[r, k], dt, h_max, p, k1, k2, k3, k4, yt)
            out_x[r, k] = y[0]
            out_th[r, k, 0] = y[2]
            out_th[r, k, 1] = y[3]


def drive_many(params: np.ndarray, velocity_cmd_mps: np.ndarray, dt_s: float,
               step_s: float = DEFAULT_STEP_S) -> tuple[np.ndarray, np.ndarray]:
    """Drive a batch of cranes from rest, each by its own per-tick velocity command.

    Parameters
    ----------
    params : numpy.ndarray
        ``(R, 9)`` from :func:`crane_parameters`.
    velocity_cmd_mps : numpy.ndarray
        ``(R, n)`` commands, m/s, each held over one tick.
    dt_s : float
        The tick, s.
    step_s : float
        Largest RK4 step, s (default ``plant.multibody.DEFAULT_STEP_S``, the multibody model's).

    Returns
    -------
    (x_m, theta_deg)
        ``(R, n)`` trolley positions (m) and ``(R, n, 2)`` link angles (deg) at each tick's end.
    """
    par = np.ascontiguousarray(params, dtype=float)
    v = np.ascontiguousarray(velocity_cmd_mps, dtype=float)
    if par.ndim != 2 or par.shape[1] != _NP or v.ndim != 2 or v.shape[0] != par.shape[0]:
        raise ValueError(f"params (R, {_NP}) and velocity_cmd_mps (R, n) expected, got {par.shape} and {v.shape}")
    if not (dt_s > 0 and step_s > 0):
        raise ValueError(f"dt_s and step_s must be positive, got {dt_s!r}, {step_s!r}")
    x = np.empty(v.shape)
    th = np.empty(v.shape + (2,))
    _drive_many(par, v, float(dt_s), float(step_s), x, th)
    return x, np.degrees(th)


class MinimalCrane:
    """One crane of the minimal model, stepped a tick at a time (the single-run path).

    Parameters
    ----------
    crane : plant.Crane
        A fixed configuration.
    servo_tau_s : float, optional
        Default: the crane's.
    step_s : float
        Largest RK4 step, s.
    """

    def __init__(self, crane, servo_tau_s: float | None = None, step_s: float = DEFAULT_STEP_S) -> None:
        self.params = crane_parameters([crane], None if servo_tau_s is None else [servo_tau_s])[0]
        self.step_s = float(step_s)
        self.y = np.zeros(6)

    def step(self, velocity_cmd_mps: float, dt_s: float) -> None:
        """Hold the command (m/s) for ``dt_s`` (s)."""
        _step_one(self.y, float(velocity_cmd_mps), float(dt_s), self.step_s, self.params)

    @property
    def x_m(self) -> float:
        """Trolley position, m."""
        return float(self.y[0])

    @property
    def theta_deg(self) -> np.ndarray:
        """Link angles from the vertical, deg, shape (2,)."""
        return np.degrees(self.y[2:4])
