"""Minimal-coordinate (Lagrangian) models of the two-link crane.

Generalized coordinates are the absolute link angles ``theta1, theta2`` from the
downward vertical (see :mod:`plant.description` for signs); the trolley position
``x(t)`` is prescribed, entering through its acceleration ``a(t)``.

Nonlinear equations (link i: mass m_i, centre c_i from the upper pin, inertia
J_i about the centre, link 1 pin-to-pin length L1; d = theta1 - theta2)::

    (m1 c1^2 + J1 + m2 L1^2) th1'' + m2 L1 c2 cos d th2'' + m2 L1 c2 sin d th2'^2
        + (m1 c1 + m2 L1)(g sin th1 + a cos th1) = -bA th1' + bB (th2' - th1')
    m2 L1 c2 cos d th1'' + (m2 c2^2 + J2) th2'' - m2 L1 c2 sin d th1'^2
        + m2 c2 (g sin th2 + a cos th2) = -bB (th2' - th1')

with bA, bB the viscous joint dampings at the upper pins of link 1 and link 2.
Linearized about rest: ``M q'' + K q = -b a`` with ``b = K [1, 1] / g``.

Hoisting (a prescribed link-1 length L(t), :class:`plant.profiles.LengthProfile`): link 1's
centre keeps its distance e = L1 - c1 to the lower pin, so c1(t) = L(t) - e and c1' = L'
(a cable: m1 = J1 = 0). With L(t) in the kinetic energy, Lagrange's equations gain, on the
left-hand sides above (L1 -> L(t))::

    + 2 (m1 c1 + m2 L) L' th1'                       (link 1: the -2 L' theta' / L term)
    + m2 c2 (L'' sin d + 2 L' th1' cos d)             (link 2)

(derived in docs/crane-file.md, "Hoisting"; a single pendulum's ``th'' + 2 L'/L th' + g/L sin th
= 0`` when m2 -> 0 and e = 0).

Frequencies are returned in Hz; rad/s is used only internally.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

from .description import Crane

__all__ = ["Modes", "linear_matrices", "linear_modes", "cable_rod_frequencies_hz",
           "cable_rod_mode_ratio", "two_rod_frequencies_hz", "two_rod_mode_ratios",
           "two_rod_matrices", "minimal_rhs", "simulate_minimal"]


@dataclass(frozen=True)
class Modes:
    """Linear normal modes of a two-link crane, lowest first.

    Attributes:
        frequencies_hz: natural frequencies, Hz, shape (2,).
        mode_ratios: chi_i = Theta2_i / Theta1_i, the ratio of the amplitude of the
            link-2 absolute angle to that of the link-1 absolute angle (both
            measured from the vertical, same sign convention) in mode i: the
            paper's eq. 48/49.  Positive: the links swing in phase.
        participation: dimensionless share p_i of mode i in the quasi-static
            link-1 tilt caused by a trolley acceleration a: the response to an
            acceleration step is theta1(t) = -(a/g) sum_i p_i (1 - cos w_i t) and
            theta2(t) = -(a/g) sum_i p_i chi_i (1 - cos w_i t); hence
            sum p_i = 1 and sum p_i chi_i = 1.
        shapes: mode shapes as columns, normalized to theta1 = 1 (shape (2, 2)).
        damping_ratios: modal damping ratios (from joint damping, proportional
            approximation phi^T C phi / (2 w phi^T M phi)).

    Example:
        >>> from plant import preset
        >>> np.round(linear_modes(preset("fmi")).frequencies_hz, 4)
        array([1.1007, 2.8163])
    """

    frequencies_hz: np.ndarray
    mode_ratios: np.ndarray
    participation: np.ndarray
    shapes: np.ndarray
    damping_ratios: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready dict of the mode data."""
        return {"frequencies_hz": self.frequencies_hz.tolist(),
                "mode_ratios": self.mode_ratios.tolist(),
                "participation": self.participation.tolist(),
                "damping_ratios": self.damping_ratios.tolist()}


def _link_terms(crane: Crane) -> tuple[float, float, float, float, float, float, float]:
    l1, l2 = crane.link1, crane.link2
    m1, c1, j1 = l1.mass_kg, l1.com_m, l1.inertia_kgm2
    m2, c2, j2 = l2.mass_kg, l2.com_m, l2.inertia_kgm2
    L1 = l1.length_m
    a11 = m1 * c1 ** 2 + j1 + m2 * L1 ** 2
    a12 = m2 * L1 * c2
    a22 = m2 * c2 ** 2 + j2
    k1 = m1 * c1 + m2 * L1
    k2 = m2 * c2
    return a11, a12, a22, k1, k2, l1.damping_nms, l2.damping_nms


def linear_matrices(crane: Crane) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Linearized ``M q'' + C q' + K q = -b a`` about rest, q = (theta1, theta2) in rad.

    Returns (M [kg m^2], C [N m s/rad], K [N m/rad], b [kg m]); a is the trolley
    acceleration in m/s^2.

    Example:
        >>> from plant import preset
        >>> M, C, K, b = linear_matrices(preset("fmi")); M.shape
        (2, 2)
    """
    a11, a12, a22, k1, k2, bA, bB = _link_terms(crane)
    g = crane.g_mps2
    M = np.array([[a11, a12], [a12, a22]])
    K = np.array([[g * k1, 0.0], [0.0, g * k2]])
    C = np.array([[bA + bB, -bB], [-bB, bB]])
    b = np.array([k1, k2])
    return M, C, K, b


def linear_modes(crane: Crane) -> Modes:
    """Natural frequencies (Hz), mode ratios and participation of the linearized crane.

    Solved as the symmetric generalized eigenproblem ``K v = w^2 M v``.

    Example:
        >>> from plant import preset
        >>> m = linear_modes(preset("fmi")); np.round(m.mode_ratios, 3)
        array([ 1.476, -2.661])
    """
    M, C, K, b = linear_matrices(crane)
    w2, vecs = scipy.linalg.eigh(K, M)
    if np.any(w2 <= 0.0):
        raise ValueError("crane has a non-positive stiffness: check link com_m and masses")
    w = np.sqrt(w2)
    shapes = vecs / vecs[0]
    chi = shapes[1].copy()
    g = crane.g_mps2
    modal_m = np.einsum("ji,jk,ki->i", shapes, M, shapes)
    gamma = shapes.T @ b / modal_m
    participation = gamma * g / w2
    zeta = np.einsum("ji,jk,ki->i", shapes, C, shapes) / (2.0 * w * modal_m)
    return Modes(frequencies_hz=w / (2.0 * np.pi), mode_ratios=chi, participation=participation,
                 shapes=shapes, damping_ratios=zeta)


# ----------------------------------------------------------------------------- closed forms


def cable_rod_frequencies_hz(alpha: np.ndarray | float, rod_length_m: np.ndarray | float,
                             g_mps2: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form modes of a massless cable (length alpha*l) carrying a uniform rod (length l).

    The roots of eq. 45, with eq. 46's signs corrected:
    ``w^2 = g (3a + 2 -+ sqrt(9a^2 + 6a + 4)) / (a l)``.  Broadcasts over alpha and l.
    Returns (f1_hz, f2_hz).

    Example:
        >>> f1, f2 = cable_rod_frequencies_hz(0.5, 0.4); round(float(f1), 5)
        0.75486
    """
    a = np.asarray(alpha, dtype=float)
    length = np.asarray(rod_length_m, dtype=float)
    if np.any(a <= 0):
        raise ValueError("alpha must be positive")
    if np.any(length <= 0):
        raise ValueError("rod_length_m must be positive")
    root = np.sqrt(9 * a ** 2 + 6 * a + 4)
    w1 = np.sqrt(g_mps2 * (3 * a + 2 - root) / (a * length))
    w2 = np.sqrt(g_mps2 * (3 * a + 2 + root) / (a * length))
    return w1 / (2 * np.pi), w2 / (2 * np.pi)


def cable_rod_mode_ratio(alpha: np.ndarray | float, rod_length_m: np.ndarray | float = 1.0,
                         g_mps2: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """Mode ratios chi_i = Theta2/Theta1 of the cable + rod model (eq. 49).

    ``chi = (l a w^2 / 2) / (g/2 - l w^2 / 3)``; with the roots above it depends
    on alpha only (rod_length_m cancels).  Returns (chi1, chi2).

    Example:
        >>> c1, c2 = cable_rod_mode_ratio(7 / 12); round(float(c2), 12), round(float(c1), 12)
        (-1.0, 1.166666666667)
    """
    f1, f2 = cable_rod_frequencies_hz(alpha, rod_length_m, g_mps2)
    a = np.asarray(alpha, dtype=float)
    length = np.asarray(rod_length_m, dtype=float)
    out = []
    for f in (f1, f2):
        w2 = (2 * np.pi * f) ** 2
        out.append((0.5 * length * a * w2) / (0.5 * g_mps2 - length * w2 / 3.0))
    return out[0], out[1]


def two_rod_matrices(alpha: float, mass_ratio: float, rod_length_m: float,
                     g_mps2: float = 9.81, mass_kg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """M and K of eqs. 39-40: two uniform rods, l = l2, alpha = l1/l2, R = m2/m1, m = m2."""
    a, R, length, m, g = alpha, mass_ratio, rod_length_m, mass_kg, g_mps2
    M = m * length ** 2 / 24.0 * np.array([[24 * a ** 2 + 8 * a ** 2 / R, 12 * a], [12 * a, 8.0]])
    K = np.array([[m * g * a * length * (1 + 1 / (2 * R)), 0.0], [0.0, m * g * length / 2]])
    return M, K


def _quad_modes(a11, a12, a22, k1, k2):
    det = a11 * a22 - a12 ** 2
    tr = k1 * a22 + k2 * a11
    disc = np.sqrt(tr ** 2 - 4 * det * k1 * k2)
    w2_lo = (tr - disc) / (2 * det)
    w2_hi = (tr + disc) / (2 * det)
    chi = [w2 * a12 / (k2 - w2 * a22) for w2 in (w2_lo, w2_hi)]
    return w2_lo, w2_hi, chi[0], chi[1]


def two_rod_frequencies_hz(alpha, mass_ratio, rod_length_m, g_mps2: float = 9.81):
    """Modes of two uniform rods (eqs. 39-40) in closed form, broadcasting over the inputs.

    alpha = l1/l2, mass_ratio R = m2/m1, rod_length_m = l2.  Returns (f1_hz, f2_hz).

    Example:
        >>> f1, f2 = two_rod_frequencies_hz(1.0, 1.0, 0.5); bool(f1 < f2)
        True
    """
    a = np.asarray(alpha, float)
    R = np.asarray(mass_ratio, float)
    length = np.asarray(rod_length_m, float)
    if np.any(a <= 0) or np.any(R <= 0) or np.any(length <= 0):
        raise ValueError("alpha, mass_ratio and rod_length_m must be positive")
    a11 = (24 * a ** 2 + 8 * a ** 2 / R) * length ** 2 / 24
    a12 = 12 * a * length ** 2 / 24
    a22 = 8 * length ** 2 / 24
    k1 = g_mps2 * a * length * (1 + 1 / (2 * R))
    k2 = g_mps2 * length / 2
    lo, hi, _, _ = _quad_modes(a11, a12, a22, k1, k2)
    return np.sqrt(lo) / (2 * np.pi), np.sqrt(hi) / (2 * np.pi)


def two_rod_mode_ratios(alpha, mass_ratio, rod_length_m, g_mps2: float = 9.81):
    """Mode ratios (chi1, chi2) = Theta2/Theta1 of the two-rod model (eqs. 39-40)."""
    a = np.asarray(alpha, float)
    R = np.asarray(mass_ratio, float)
    length = np.asarray(rod_length_m, float)
    a11 = (24 * a ** 2 + 8 * a ** 2 / R) * length ** 2 / 24
    a12 = 12 * a * length ** 2 / 24
    a22 = 8 * length ** 2 / 24
    k1 = g_mps2 * a * length * (1 + 1 / (2 * R))
    k2 = g_mps2 * length / 2
    _, _, c1, c2 = _quad_modes(a11, a12, a22, k1, k2)
    return c1, c2


# ----------------------------------------------------------------------------- nonlinear ODE


def minimal_rhs(crane: Crane, accel_fn: Callable[[float], float],
                length_fn: Callable[[float], tuple] | None = None) -> Callable[[float, np.ndarray], np.ndarray]:
    """Right-hand side of the nonlinear minimal-coordinate ODE, state (th1, th2, th1', th2') in rad, rad/s.

    accel_fn(t_s) gives the trolley acceleration in m/s^2; length_fn(t_s) (optional) the
    hoisted length of link 1 and its rates ``(L, L', L'')`` in m, m/s, m/s^2 (the
    variable-length equations of the module docstring).
    """
    if length_fn is not None:
        return _hoisted_rhs(crane, accel_fn, length_fn)
    a11, a12, a22, k1, k2, bA, bB = _link_terms(crane)
    g = crane.g_mps2

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        th1, th2, w1, w2 = y
        a = accel_fn(t)
        d = th1 - th2
        cd, sd = np.cos(d), np.sin(d)
        m12 = a12 * cd
        f1 = -a12 * sd * w2 * w2 - k1 * (g * np.sin(th1) + a * np.cos(th1)) - bA * w1 + bB * (w2 - w1)
        f2 = a12 * sd * w1 * w1 - k2 * (g * np.sin(th2) + a * np.cos(th2)) - bB * (w2 - w1)
        det = a11 * a22 - m12 * m12
        return np.array([w1, w2, (a22 * f1 - m12 * f2) / det, (a11 * f2 - m12 * f1) / det])

    return rhs


def _hoisted_rhs(crane: Crane, accel_fn, length_fn):
    """The variable-length equations (module docstring): L(t) from length_fn, c1 = L - e."""
    l1, l2 = crane.link1, crane.link2
    m1, j1 = (0.0, 0.0) if l1.cable else (l1.mass_kg, l1.inertia_kgm2)
    e = 0.0 if l1.cable else l1.length_m - l1.com_m
    m2, c2, j2 = l2.mass_kg, l2.com_m, l2.inertia_kgm2
    bA, bB = l1.damping_nms, l2.damping_nms
    g = crane.g_mps2
    a22 = m2 * c2 ** 2 + j2
    k2 = m2 * c2

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        th1, th2, w1, w2 = y
        a = accel_fn(t)
        L, Ld, Ldd = (float(v) for v in length_fn(t)[:3])
        c1 = 0.0 if l1.cable else L - e
        a11 = m1 * c1 ** 2 + j1 + m2 * L ** 2
        a12 = m2 * L * c2
        k1 = m1 * c1 + m2 * L
        d = th1 - th2
        cd, sd = np.cos(d), np.sin(d)
        m12 = a12 * cd
        f1 = (-a12 * sd * w2 * w2 - k1 * (g * np.sin(th1) + a * np.cos(th1)) - bA * w1 + bB * (w2 - w1)
              - 2.0 * k1 * Ld * w1)
        f2 = (a12 * sd * w1 * w1 - k2 * (g * np.sin(th2) + a * np.cos(th2)) - bB * (w2 - w1)
              - k2 * (Ldd * sd + 2.0 * Ld * w1 * cd))
        det = a11 * a22 - m12 * m12
        return np.array([w1, w2, (a22 * f1 - m12 * f2) / det, (a11 * f2 - m12 * f1) / det])

    return rhs


def simulate_minimal(crane: Crane, t_out_s: np.ndarray, theta0_deg=(0.0, 0.0), omega0_dps=(0.0, 0.0),
                     profile=None, rtol: float = 1e-12, atol: float = 1e-13, length=None) -> dict:
    """Integrate the nonlinear minimal ODE (scipy DOP853, piecewise over the profile's breakpoints).

    The trolley follows ``profile`` exactly (ideal servo); ``profile`` is a
    :class:`plant.profiles.Profile` or None (trolley at rest).  ``length`` (optional)
    prescribes link 1's length: a :class:`plant.profiles.LengthProfile` (its breakpoints join
    the profile's) or any callable ``length(t) -> (L, L', L'')`` (m, m/s, m/s^2; smooth between
    the profile's breakpoints).  Returns a dict of arrays ``t``, ``theta1_deg``,
    ``theta2_deg``, ``omega1_dps``, ``omega2_dps`` (and ``length_m`` with ``length``).

    Example:
        >>> from plant import preset
        >>> r = simulate_minimal(preset("fmi"), np.linspace(0, 1, 5), (10.0, 10.0)); r["t"].shape
        (5,)
    """
    t_out = np.asarray(t_out_s, dtype=float)
    if t_out.ndim != 1 or t_out.size == 0 or np.any(np.diff(t_out) <= 0) or t_out[0] < 0:
        raise ValueError("t_out_s must be a non-empty increasing array of times >= 0")
    y = np.radians(np.array([theta0_deg[0], theta0_deg[1], omega0_dps[0], omega0_dps[1]], float))
    knots = [0.0]
    if profile is not None:
        knots += [float(t) for t in profile.times_s if 0.0 < t < t_out[-1]]
    if length is not None and hasattr(length, "times_s"):
        knots += [float(t) for t in length.times_s if 0.0 < t < t_out[-1]]
    knots.append(float(t_out[-1]))
    knots = sorted(set(knots))
    out = np.empty((t_out.size, 4))
    if t_out[0] == 0.0:
        out[0] = y
    for k in range(len(knots) - 1):
        t0, t1 = knots[k], knots[k + 1]
        if profile is None:
            acc = 0.0
        else:
            acc = float(profile.acceleration(0.5 * (t0 + t1)))
        if length is not None and hasattr(length, "times_s"):
            # within a segment of a LengthProfile: L'' constant (its value at the midpoint)
            rhs = minimal_rhs(crane, lambda t, acc=acc: acc, length.segment(t0, t1))
        elif length is not None:
            rhs = minimal_rhs(crane, lambda t, acc=acc: acc, length)
        else:
            rhs = minimal_rhs(crane, lambda t, acc=acc: acc)
        sel = (t_out > t0) & (t_out <= t1)
        t_eval = np.union1d(t_out[sel], [t1])
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
        if not sol.success:
            raise RuntimeError(f"minimal ODE failed: {sol.message}")
        if sel.any():
            out[sel] = sol.y[:, :-1].T if t_out[sel][-1] != t1 else sol.y.T
        y = sol.y[:, -1]
    deg = np.degrees(out)
    res = {"t": t_out, "theta1_deg": deg[:, 0], "theta2_deg": deg[:, 1],
           "omega1_dps": deg[:, 2], "omega2_dps": deg[:, 3]}
    if length is not None:
        res["length_m"] = np.array([float(length(t)[0]) for t in t_out])
    return res
