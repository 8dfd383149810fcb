"""The numba kernel of the planar multibody model (``plant.multibody``): eq. 35 with Baumgarte
stabilization, solved through the Schur complement and integrated by fixed-step RK4.

Kept in its own module so that numba's cache (keyed by this file's stamp) survives edits of the
description classes in ``multibody.py``. Array layouts are described at the top of the kernel.
"""
from __future__ import annotations

import math
import os

import numpy as np

def _numba_cache_dir() -> None:
    """Keep numba's compiled kernels (``cache=True``) in the user cache directory, so the
    first-use compile (about 4.5 s) happens once per machine and never writes into the
    package or the source tree; ``$NUMBA_CACHE_DIR`` set by the user wins."""
    if "NUMBA_CACHE_DIR" not in os.environ:
        from crane_shaper import paths

        os.environ["NUMBA_CACHE_DIR"] = str(paths.cache_dir() / "numba")


_numba_cache_dir()
from numba import njit  # noqa: E402  (after the cache directory is set)

#: joint type codes in ``jint[k, 0]``
JT_REV, JT_TRANS, JT_DIST, JT_DRIVER = 0, 1, 2, 3


# ============================================================================ numba kernel
# bpar[b] = (mass, inertia); jint[k] = (type, body_i, body_j, first_row);
# jpar[k] = (si_xi, si_eta, sj_xi, sj_eta, p4, p5, p6, damping)
#   revolute: -; translational: p4, p5 = local axis u_i, p6 = phi0; distance: p4 = length;
#   driver: p4 = coordinate index, p5 = offset (c[idx] = xs + offset)
# fpar = (g, alpha, beta, servo_k)  with servo_k = 1/tau (0: ideal)
# state y = (c[0:n], cdot[n:2n], xs, vs)
# hoisting (a rheonomic constraint, plant.multibody): hz = (dL, dL', dL'') the hoisted length's
#   offset from the joint's reference length, m, and its rates at the time of evaluation;
#   a revolute with jpar[k, 4] = 1 moves its point on body j by -dL along body j's xi axis,
#   a distance joint with jpar[k, 5] = 1 has length jpar[k, 4] + dL.
#   hseg = (dL0, dL'0, dL'') of a command segment: dL(t) = dL0 + dL'0 s + dL'' s^2 / 2, s = t - tseg.


@njit(cache=True)
def _point(c, cd, b, sx, sy):
    """Global point, its velocity and A s of local point (sx, sy) on body b (ground: b < 0)."""
    if b < 0:
        return sx, sy, 0.0, 0.0, 0.0, 0.0, 0.0
    phi = c[3 * b + 2]
    co = math.cos(phi)
    si = math.sin(phi)
    ax = co * sx - si * sy
    ay = si * sx + co * sy
    w = cd[3 * b + 2]
    px = c[3 * b] + ax
    py = c[3 * b + 1] + ay
    vx = cd[3 * b] - ay * w
    vy = cd[3 * b + 1] + ax * w
    return px, py, vx, vy, ax, ay, w


@njit(cache=True)
def _constraints(c, cd, xs, vs, jint, jpar, D, phi, phid, gam, hz):
    """Fill the Jacobian D, Phi, Phi' and gamma (without the driver's acceleration) at hoist hz."""
    D[:, :] = 0.0
    for k in range(jint.shape[0]):
        t = jint[k, 0]
        i = jint[k, 1]
        j = jint[k, 2]
        r = jint[k, 3]
        if t == JT_DRIVER:
            idx = 3 * i + int(jpar[k, 4])
            D[r, idx] = 1.0
            phi[r] = c[idx] - xs - jpar[k, 5]
            phid[r] = cd[idx] - vs
            gam[r] = 0.0
            continue
        hoisted_rev = t == JT_REV and jpar[k, 4] != 0.0
        sjx = jpar[k, 2] - hz[0] if hoisted_rev else jpar[k, 2]
        pix, piy, vix, viy, aix, aiy, wi = _point(c, cd, i, jpar[k, 0], jpar[k, 1])
        pjx, pjy, vjx, vjy, ajx, ajy, wj = _point(c, cd, j, sjx, jpar[k, 3])
        if t == JT_REV:
            if i >= 0:
                D[r, 3 * i] = 1.0
                D[r, 3 * i + 2] = -aiy
                D[r + 1, 3 * i + 1] = 1.0
                D[r + 1, 3 * i + 2] = aix
            if j >= 0:
                D[r, 3 * j] -= 1.0
                D[r, 3 * j + 2] -= -ajy
                D[r + 1, 3 * j + 1] -= 1.0
                D[r + 1, 3 * j + 2] -= ajx
            phi[r] = pix - pjx
            phi[r + 1] = piy - pjy
            phid[r] = vix - vjx
            phid[r + 1] = viy - vjy
            gam[r] = aix * wi * wi - ajx * wj * wj
            gam[r + 1] = aiy * wi * wi - ajy * wj * wj
            if hoisted_rev:
                # s_j(t) = (sj_xi - dL, sj_eta): Phi' gains -A_j s_j', gamma 2 w_j B_j s_j' + A_j s_j''
                cj = math.cos(c[3 * j + 2])
                sj = math.sin(c[3 * j + 2])
                phid[r] += cj * hz[1]
                phid[r + 1] += sj * hz[1]
                gam[r] += 2.0 * wj * sj * hz[1] - cj * hz[2]
                gam[r + 1] += -2.0 * wj * cj * hz[1] - sj * hz[2]
        elif t == JT_TRANS:
            # body i carries the axis u (local p4, p5); normal n = rot90(u)
            fi = c[3 * i + 2]
            co = math.cos(fi)
            si = math.sin(fi)
            ux = co * jpar[k, 4] - si * jpar[k, 5]
            uy = si * jpar[k, 4] + co * jpar[k, 5]
            nx = -uy
            ny = ux
            dx = pjx - pix
            dy = pjy - piy
            ddx = vjx - vix
            ddy = vjy - viy
            # d/dphi_i of n is rot90(n) = -u
            D[r, 3 * i] = -nx
            D[r, 3 * i + 1] = -ny
            D[r, 3 * i + 2] = (-ux * dx - uy * dy) - (nx * (-aiy) + ny * aix)
            if j >= 0:
                D[r, 3 * j] += nx
                D[r, 3 * j + 1] += ny
                D[r, 3 * j + 2] += nx * (-ajy) + ny * ajx
            phi[r] = nx * dx + ny * dy
            phid[r] = (-ux * wi) * dx + (-uy * wi) * dy + nx * ddx + ny * ddy
            acc_v = (-wi * wi) * (nx * dx + ny * dy) + 2.0 * wi * (-ux * ddx - uy * ddy) \
                + nx * (aix * wi * wi - ajx * wj * wj) + ny * (aiy * wi * wi - ajy * wj * wj)
            gam[r] = -acc_v
            D[r + 1, 3 * i + 2] = 1.0
            fj = 0.0
            if j >= 0:
                D[r + 1, 3 * j + 2] = -1.0
                fj = c[3 * j + 2]
            phi[r + 1] = fi - fj - jpar[k, 6]
            phid[r + 1] = wi - wj
            gam[r + 1] = 0.0
        else:  # JT_DIST
            dx = pjx - pix
            dy = pjy - piy
            ddx = vjx - vix
            ddy = vjy - viy
            if j >= 0:
                D[r, 3 * j] += dx
                D[r, 3 * j + 1] += dy
                D[r, 3 * j + 2] += dx * (-ajy) + dy * ajx
            if i >= 0:
                D[r, 3 * i] -= dx
                D[r, 3 * i + 1] -= dy
                D[r, 3 * i + 2] -= dx * (-aiy) + dy * aix
            L = jpar[k, 4]
            if jpar[k, 5] != 0.0:
                L = jpar[k, 4] + hz[0]
            phi[r] = 0.5 * (dx * dx + dy * dy - L * L)
            phid[r] = dx * ddx + dy * ddy
            gam[r] = -(ddx * ddx + ddy * ddy + dx * (aix * wi * wi - ajx * wj * wj)
                       + dy * (aiy * wi * wi - ajy * wj * wj))
            if jpar[k, 5] != 0.0:
                # Phi = (d.d - L(t)^2) / 2: Phi' gains -L L', gamma L'^2 + L L''
                phid[r] -= L * hz[1]
                gam[r] += hz[1] * hz[1] + L * hz[2]


@njit(cache=True)
def _forces(c, cd, bpar, jint, jpar, g, h):
    nb = bpar.shape[0]
    for b in range(nb):
        h[3 * b] = 0.0
        h[3 * b + 1] = -bpar[b, 0] * g
        h[3 * b + 2] = 0.0
    for k in range(jint.shape[0]):
        damp = jpar[k, 7]
        if damp == 0.0:
            continue
        t = jint[k, 0]
        i = jint[k, 1]
        j = jint[k, 2]
        if t == JT_REV:
            wi = cd[3 * i + 2] if i >= 0 else 0.0
            wj = cd[3 * j + 2] if j >= 0 else 0.0
            tq = -damp * (wi - wj)
            if i >= 0:
                h[3 * i + 2] += tq
            if j >= 0:
                h[3 * j + 2] -= tq
        elif t == JT_TRANS:
            fi = c[3 * i + 2]
            co = math.cos(fi)
            si = math.sin(fi)
            ux = co * jpar[k, 4] - si * jpar[k, 5]
            uy = si * jpar[k, 4] + co * jpar[k, 5]
            vrx = cd[3 * i]
            vry = cd[3 * i + 1]
            if j >= 0:
                vrx -= cd[3 * j]
                vry -= cd[3 * j + 1]
            f = -damp * (ux * vrx + uy * vry)
            h[3 * i] += f * ux
            h[3 * i + 1] += f * uy
            if j >= 0:
                h[3 * j] -= f * ux
                h[3 * j + 1] -= f * uy


@njit(cache=True)
def _solve_spd(G, rhs, nc):
    """In-place Cholesky solve of G x = rhs (G overwritten by its factor); returns False if not SPD."""
    for p in range(nc):
        s = G[p, p]
        for q in range(p):
            s -= G[p, q] * G[p, q]
        if s <= 1e-300:
            return False
        d = math.sqrt(s)
        G[p, p] = d
        for r in range(p + 1, nc):
            s2 = G[r, p]
            for q in range(p):
                s2 -= G[r, q] * G[p, q]
            G[r, p] = s2 / d
    for p in range(nc):
        s = rhs[p]
        for q in range(p):
            s -= G[p, q] * rhs[q]
        rhs[p] = s / G[p, p]
    for p in range(nc - 1, -1, -1):
        s = rhs[p]
        for q in range(p + 1, nc):
            s -= G[q, p] * rhs[q]
        rhs[p] = s / G[p, p]
    return True


@njit(cache=True)
def _deriv(t, y, tseg, u0, ua, bpar, jint, jpar, fpar, minv, D, G, phi, phid, gam, h, lam, dy, hseg, hz):
    n = minv.shape[0]
    nc = D.shape[0]
    c = y[0:n]
    cd = y[n:2 * n]
    xs = y[2 * n]
    vs = y[2 * n + 1]
    g = fpar[0]
    alpha = fpar[1]
    beta = fpar[2]
    k_servo = fpar[3]
    if k_servo > 0.0:
        a_s = k_servo * (u0 + ua * (t - tseg) - vs)
    else:
        a_s = ua
    sh = t - tseg
    hz[0] = hseg[0] + hseg[1] * sh + 0.5 * hseg[2] * sh * sh
    hz[1] = hseg[1] + hseg[2] * sh
    hz[2] = hseg[2]
    _constraints(c, cd, xs, vs, jint, jpar, D, phi, phid, gam, hz)
    _forces(c, cd, bpar, jint, jpar, g, h)
    for k in range(jint.shape[0]):
        if jint[k, 0] == JT_DRIVER:
            gam[jint[k, 3]] = a_s
    # G = D M^-1 D^T ; lam = rhs - D M^-1 h
    for p in range(nc):
        s = gam[p] - 2.0 * alpha * phid[p] - beta * beta * phi[p]
        for q in range(n):
            s -= D[p, q] * minv[q] * h[q]
        lam[p] = s
        for r in range(p + 1):
            s2 = 0.0
            for q in range(n):
                s2 += D[p, q] * minv[q] * D[r, q]
            G[p, r] = s2
    if not _solve_spd(G, lam, nc):
        for q in range(dy.shape[0]):
            dy[q] = np.nan
        return
    for q in range(n):
        s = h[q]
        for p in range(nc):
            s += D[p, q] * lam[p]
        dy[q] = cd[q]
        dy[n + q] = minv[q] * s
    dy[2 * n] = vs
    dy[2 * n + 1] = a_s


@njit(cache=True)
def _project_velocity_hz(y, bpar, jint, jpar, minv, nc, hz):
    """The projection onto Phi' = 0 at hoist hz (a jump of the hoisting speed is an impulse too)."""
    n = minv.shape[0]
    D = np.zeros((nc, n))
    G = np.zeros((nc, nc))
    phi = np.zeros(nc)
    phid = np.zeros(nc)
    gam = np.zeros(nc)
    c = y[0:n]
    cd = y[n:2 * n]
    _constraints(c, cd, y[2 * n], y[2 * n + 1], jint, jpar, D, phi, phid, gam, hz)
    for p in range(nc):
        phid[p] = -phid[p]
        for r in range(p + 1):
            s2 = 0.0
            for q in range(n):
                s2 += D[p, q] * minv[q] * D[r, q]
            G[p, r] = s2
    _solve_spd(G, phid, nc)
    for q in range(n):
        s = 0.0
        for p in range(nc):
            s += D[p, q] * phid[p]
        y[n + q] += minv[q] * s


@njit(cache=True)
def _work(n, nc, ny):
    """Scratch arrays for the integrator (allocated once per kernel call)."""
    return (np.empty((nc, n)), np.empty((nc, nc)), np.empty(nc), np.empty(nc), np.empty(nc), np.empty(n),
            np.empty(nc), np.empty(ny), np.empty(ny), np.empty(ny), np.empty(ny), np.empty(ny), np.zeros(3))


@njit(cache=True)
def _rk4(y, t0, t1, h_max, tseg, u0, ua, bpar, jint, jpar, fpar, minv, nc, work, hseg):
    """Advance y from t0 to t1 with RK4 steps of at most h_max within one command segment."""
    ny = y.shape[0]
    if t1 <= t0:
        return
    nsteps = int(math.ceil((t1 - t0) / h_max - 1e-9))
    if nsteps < 1:
        nsteps = 1
    hs = (t1 - t0) / nsteps
    D, G, phi, phid, gam, h, lam, k1, k2, k3, k4, yt, hz = work
    for s in range(nsteps):
        t = t0 + s * hs
        _deriv(t, y, tseg, u0, ua, bpar, jint, jpar, fpar, minv, D, G, phi, phid, gam, h, lam, k1, hseg, hz)
        for q in range(ny):
            yt[q] = y[q] + 0.5 * hs * k1[q]
        _deriv(t + 0.5 * hs, yt, tseg, u0, ua, bpar, jint, jpar, fpar, minv, D, G, phi, phid, gam, h, lam, k2,
               hseg, hz)
        for q in range(ny):
            yt[q] = y[q] + 0.5 * hs * k2[q]
        _deriv(t + 0.5 * hs, yt, tseg, u0, ua, bpar, jint, jpar, fpar, minv, D, G, phi, phid, gam, h, lam, k3,
               hseg, hz)
        for q in range(ny):
            yt[q] = y[q] + hs * k3[q]
        _deriv(t + hs, yt, tseg, u0, ua, bpar, jint, jpar, fpar, minv, D, G, phi, phid, gam, h, lam, k4, hseg, hz)
        for q in range(ny):
            y[q] += hs / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])


@njit(cache=True)
def _max_abs(phi, nc):
    """max |phi[0:nc]|, NaN if any entry is NaN (a broken-down state must not read as satisfied)."""
    m = 0.0
    for p in range(nc):
        a = abs(phi[p])
        if a != a:
            return a
        if a > m:
            m = a
    return m


@njit(cache=True)
def _violation_w(y, jint, jpar, n, work, hz):
    D, G, phi, phid, gam = work[0], work[1], work[2], work[3], work[4]
    _constraints(y[0:n], y[n:2 * n], y[2 * n], y[2 * n + 1], jint, jpar, D, phi, phid, gam, hz)
    return _max_abs(phi, phi.shape[0])


@njit(cache=True)
def _violation(y, jint, jpar, nc, n, hz):
    D = np.empty((nc, n))
    phi = np.zeros(nc)
    phid = np.zeros(nc)
    gam = np.zeros(nc)
    _constraints(y[0:n], y[n:2 * n], y[2 * n], y[2 * n + 1], jint, jpar, D, phi, phid, gam, hz)
    return _max_abs(phi, nc)


@njit(cache=True)
def _step_cmd(y, t0, dt, v_cmd, h_max, bpar, jint, jpar, fpar, minv, nc, hseg, hoisting):
    """One command tick: hold v_cmd over dt (ideal servo: velocity jump + impulse projection) and
    the hoisting speed hseg[1] from offset hseg[0] (hoisting: its jump projected too)."""
    ideal = fpar[3] == 0.0
    if ideal:
        y[2 * minv.shape[0] + 1] = v_cmd
    if ideal or hoisting:
        _project_velocity_hz(y, bpar, jint, jpar, minv, nc, hseg)
    work = _work(minv.shape[0], nc, y.shape[0])
    _rk4(y, t0, t0 + dt, h_max, t0, v_cmd, 0.0, bpar, jint, jpar, fpar, minv, nc, work, hseg)
    hz = work[12]
    hz[0] = hseg[0] + hseg[1] * dt + 0.5 * hseg[2] * dt * dt
    hz[1] = hseg[1] + hseg[2] * dt
    hz[2] = hseg[2]
    return _violation_w(y, jint, jpar, minv.shape[0], work, hz)


@njit(cache=True)
def _hoist_at(seg_h, iseg, seg_t, t, hz):
    """hz = (dL, dL', dL'') at time t within segment iseg of the hoist table seg_h (nseg x 3)."""
    sh = t - seg_t[iseg]
    hz[0] = seg_h[iseg, 0] + seg_h[iseg, 1] * sh + 0.5 * seg_h[iseg, 2] * sh * sh
    hz[1] = seg_h[iseg, 1] + seg_h[iseg, 2] * sh
    hz[2] = seg_h[iseg, 2]


@njit(cache=True)
def _simulate(y, t_start, seg_t, seg_u0, seg_ua, t_out, h_max, bpar, jint, jpar, fpar, minv, nc,
              out_y, out_viol, seg_h, hoisting):
    """Integrate over a piecewise-linear command; record the state at each t_out (>= t_start).

    seg_h[k] = (dL0, dL'0, dL'') of segment k (the hoist; zeros without hoisting); with
    ``hoisting`` the velocities are projected at every segment start (a hoisting-speed jump)."""
    n = minv.shape[0]
    work = _work(n, nc, y.shape[0])
    hz = work[12]
    nseg = seg_t.shape[0]
    iseg = 0
    while iseg + 1 < nseg and seg_t[iseg + 1] <= t_start:
        iseg += 1
    t = t_start
    nout = t_out.shape[0]
    iout = 0
    _hoist_at(seg_h, iseg, seg_t, t, hz)
    while iout < nout and t_out[iout] <= t:
        for q in range(y.shape[0]):
            out_y[iout, q] = y[q]
        out_viol[iout] = _violation_w(y, jint, jpar, n, work, hz)
        iout += 1
    ideal = fpar[3] == 0.0
    if ideal:
        y[2 * n + 1] = seg_u0[iseg] + seg_ua[iseg] * (t - seg_t[iseg])
    if ideal or hoisting:
        _hoist_at(seg_h, iseg, seg_t, t, hz)
        _project_velocity_hz(y, bpar, jint, jpar, minv, nc, hz)
    while iout < nout:
        nxt_seg = seg_t[iseg + 1] if iseg + 1 < nseg else np.inf
        t_next = t_out[iout] if t_out[iout] < nxt_seg else nxt_seg
        _rk4(y, t, t_next, h_max, seg_t[iseg], seg_u0[iseg], seg_ua[iseg], bpar, jint, jpar, fpar, minv, nc, work,
             seg_h[iseg])
        t = t_next
        if t == nxt_seg:
            iseg += 1
            if ideal:
                y[2 * n + 1] = seg_u0[iseg]
            if ideal or hoisting:
                _hoist_at(seg_h, iseg, seg_t, t, hz)
                _project_velocity_hz(y, bpar, jint, jpar, minv, nc, hz)
        _hoist_at(seg_h, iseg, seg_t, t, hz)
        while iout < nout and t_out[iout] <= t:
            for q in range(y.shape[0]):
                out_y[iout, q] = y[q]
            out_viol[iout] = _violation_w(y, jint, jpar, n, work, hz)
            iout += 1


@njit(cache=True)
def _accel_only(y, bpar, jint, jpar, fpar, minv, nc, out):
    """Derivative of the state with the driver held (used by the linearization)."""
    n = minv.shape[0]
    D = np.empty((nc, n))
    G = np.empty((nc, nc))
    _deriv(0.0, y, 0.0, 0.0, 0.0, bpar, jint, jpar, fpar, minv, D, G, np.empty(nc), np.empty(nc),
           np.empty(nc), np.empty(n), np.empty(nc), out, np.zeros(3), np.zeros(3))
