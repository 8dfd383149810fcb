"""A second derivation of the three-dimensional two-link payload, for tests/plant/test_spatial.py.

Independent of :mod:`plant.spatial`'s director equations: minimal coordinates (two angles per
link), each link a rigid body with its full rotation matrix R = Ry(-alpha) Rx(beta) (the body's
axis -z hangs along u = R (0, 0, -1) = (sin a cos b, sin b, -cos a cos b), so alpha is the link's
swing in x exactly), its kinetic energy 1/2 m |r'|^2 + 1/2 w_b^T diag(J, J, 0) w_b from the body
angular velocity w_b = vee(R^T R'), the potential g m z, Rayleigh's dissipation 1/2 bA |w1|^2 +
1/2 bB |w2 - w1|^2 (w_i = u_i x u_i', the swing's angular velocity), and Lagrange's equations
differentiated by sympy. The suspension point's position X(t), Y(t) and the hoisted length L(t)
are functions of time whose derivatives become inputs (ax, ay; L, L', L'').
"""
from __future__ import annotations

import functools

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp


@functools.lru_cache(maxsize=None)
def _derived():
    t = sp.Symbol("t")
    m1, j1, e, m2, c2, j2, g, bA, bB, cable = sp.symbols("m1 j1 e m2 c2 j2 g bA bB cable")
    q = [sp.Function(n)(t) for n in ("a1", "b1", "a2", "b2")]
    X, Y, L = (sp.Function(n)(t) for n in ("X", "Y", "L"))

    def rot(a, b):
        ry = sp.Matrix([[sp.cos(-a), 0, sp.sin(-a)], [0, 1, 0], [-sp.sin(-a), 0, sp.cos(-a)]])
        rx = sp.Matrix([[1, 0, 0], [0, sp.cos(b), -sp.sin(b)], [0, sp.sin(b), sp.cos(b)]])
        return ry * rx

    R1, R2 = rot(q[0], q[1]), rot(q[2], q[3])
    down = sp.Matrix([0, 0, -1])
    u1, u2 = R1 * down, R2 * down
    p0 = sp.Matrix([X, Y, 0])
    c1 = (1 - cable) * (L - e)          # cable = 1: no link-1 body (m1 = j1 = 0 then too)
    r1 = p0 + c1 * u1
    r2 = p0 + L * u1 + c2 * u2

    def omega_body(R):
        W = R.T * R.diff(t)
        return sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])

    w1b, w2b = omega_body(R1), omega_body(R2)
    T = (m1 * r1.diff(t).dot(r1.diff(t)) / 2 + j1 * (w1b[0] ** 2 + w1b[1] ** 2) / 2
         + m2 * r2.diff(t).dot(r2.diff(t)) / 2 + j2 * (w2b[0] ** 2 + w2b[1] ** 2) / 2)
    V = g * (m1 * r1[2] + m2 * r2[2])
    s1, s2 = u1.cross(u1.diff(t)), u2.cross(u2.diff(t))
    D = bA * s1.dot(s1) / 2 + bB * (s2 - s1).dot(s2 - s1) / 2
    qd = [x.diff(t) for x in q]
    eqs = [sp.diff(sp.diff(T, qd[k]), t) - sp.diff(T, q[k]) + sp.diff(V, q[k]) + sp.diff(D, qd[k])
           for k in range(4)]
    # functions of time -> plain symbols (highest derivatives first)
    Q, QD, QDD = sp.symbols("q0:4"), sp.symbols("qd0:4"), sp.symbols("qdd0:4")
    ax, ay, Ls, Ld, Ldd = sp.symbols("ax ay Ls Ld Ldd")
    subs = {}
    for k in range(4):
        subs[q[k].diff(t, 2)] = QDD[k]
    for k in range(4):
        subs[q[k].diff(t)] = QD[k]
    subs.update({X.diff(t, 2): ax, Y.diff(t, 2): ay, L.diff(t, 2): Ldd, L.diff(t): Ld})
    vx, vy = sp.symbols("vx vy")
    subs.update({X.diff(t): vx, Y.diff(t): vy})
    eqs = [ex.subs(subs) for ex in eqs]
    subs2 = {q[k]: Q[k] for k in range(4)}
    subs2.update({L: Ls, X: sp.Symbol("x0"), Y: sp.Symbol("y0")})
    eqs = [ex.subs(subs2) for ex in eqs]
    M = sp.Matrix([[sp.diff(ex, QDD[j]) for j in range(4)] for ex in eqs])
    F = sp.Matrix([-ex.subs({s: 0 for s in QDD}) for ex in eqs])
    # the suspension point's velocity and position cancel (Galilean invariance), up to the
    # unsimplified expressions' float residues: they are arguments, passed as 0
    args = (Q, QD, ax, ay, Ls, Ld, Ldd, m1, j1, e, m2, c2, j2, g, bA, bB, cable, vx, vy,
            sp.Symbol("x0"), sp.Symbol("y0"))
    return sp.lambdify(args, M, "numpy", cse=True), sp.lambdify(args, F, "numpy", cse=True)


def params(crane) -> tuple[float, ...]:
    """(m1, j1, e, m2, c2, j2, g, bA, bB, cable) of a :class:`plant.Crane`."""
    l1, l2 = crane.link1, crane.link2
    cable = 1.0 if l1.cable else 0.0
    return (0.0 if l1.cable else l1.mass_kg, 0.0 if l1.cable else l1.inertia_kgm2,
            0.0 if l1.cable else l1.length_m - l1.com_m, l2.mass_kg, l2.com_m, l2.inertia_kgm2,
            crane.g_mps2, l1.damping_nms, l2.damping_nms, cable)


def angles_of(u: np.ndarray) -> tuple[float, float]:
    """(alpha, beta) of a unit direction (rad): u = (sin a cos b, sin b, -cos a cos b)."""
    return float(np.arctan2(u[0], -u[2])), float(np.arcsin(u[1]))


def direction_of(a, b) -> np.ndarray:
    return np.stack([np.sin(a) * np.cos(b), np.sin(b), -np.cos(a) * np.cos(b)], axis=-1)


def simulate(crane, t_out, segment_inputs, knots, q0, qd0, rtol=1e-11, atol=1e-12):
    """Integrate the minimal-angle equations piecewise over ``knots`` (s); ``segment_inputs(t0,
    t1)`` gives that segment's functions ``accel(t) -> (ax, ay)`` and ``length(t) -> (L, L', L'')``.

    Returns (n, 8): the angles (rad) and their rates at t_out."""
    Mf, Ff = _derived()
    par = params(crane)
    t_out = np.asarray(t_out, float)
    pts = sorted({0.0, float(t_out[-1])} | {float(k) for k in knots if 0.0 < k < t_out[-1]})
    y = np.concatenate([q0, qd0]).astype(float)
    out = np.empty((t_out.size, 8))
    out[0] = y
    for t0, t1 in zip(pts[:-1], pts[1:]):
        accel_fn, length_fn = segment_inputs(t0, t1)

        def rhs(t, s, accel_fn=accel_fn, length_fn=length_fn):
            ax, ay = accel_fn(t)
            L, Ld, Ldd = length_fn(t)
            a = (tuple(s[:4]), tuple(s[4:]), ax, ay, L, Ld, Ldd) + par + (0.0, 0.0, 0.0, 0.0)
            M = np.array(Mf(*a), dtype=float)
            F = np.array(Ff(*a), dtype=float).ravel()
            return np.concatenate([s[4:], np.linalg.solve(M, F)])

        sel = (t_out > t0) & (t_out <= t1)
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=rtol, atol=atol,
                        t_eval=np.union1d(t_out[sel], [t1]))
        assert sol.success, sol.message
        if sel.any():
            out[sel] = sol.y[:, :-1].T if t_out[sel][-1] != t1 else sol.y.T
        y = sol.y[:, -1]
    return out
