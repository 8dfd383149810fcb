"""The three-dimensional two-link payload (plant.spatial) against independent computations.

- A move along one axis is the planar model (plant.lagrange's minimal equations, DOP853) to
  1e-6 deg, with and without hoisting, for the three presets (rigid rods, cable and rod, rope and
  hook with a sling).
- A straight diagonal move swings in its own vertical plane: the planar model along the
  diagonal, projected (geometry in closed form).
- Moves that are not planar (an L move with an out-of-plane swing, hoisting while travelling,
  slewing) against a second derivation: minimal angles, full rotation matrices, sympy
  (tests/plant/spatial_reference.py), to 1e-6 deg.
- Without drive or damping, energy and the angular momentum about the vertical are conserved.
- The coupling: the swing in x of a diagonal move differs from the planar response to the move's
  x part by a fraction that grows as the square of the swing.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from plant import preset
from plant.lagrange import simulate_minimal
from plant.profiles import Profile, hoist_profile, trapezoid_profile
from plant.spatial import (SlewMove, direction, projected_angles_deg, residual_swing_3d_deg, simulate_spatial,
                           spatial_accel, travel_move)

sys.path.insert(0, str(Path(__file__).parent))
import spatial_reference as ref  # noqa: E402

TOL_DEG = 1e-6
PRESETS = ("fmi", "hydraulic", "bay")


def scaled(p: Profile, k: float) -> Profile:
    return Profile(p.times_s, k * p.v0_mps, k * p.accel_mps2)


def delayed(p: Profile, t_s: float) -> Profile:
    """The same command starting t_s later (at rest before)."""
    return Profile(np.concatenate([[0.0], p.times_s + t_s]), np.concatenate([[0.0], p.v0_mps]),
                   np.concatenate([[0.0], p.accel_mps2]))


def move_for(name: str) -> Profile:
    """A move that swings each preset by several degrees."""
    return trapezoid_profile(0.8, 0.5, 0.5) if name != "bay" else trapezoid_profile(0.3, 0.63, 2.0)


@pytest.mark.parametrize("name", PRESETS)
def test_a_move_along_x_is_the_planar_model(name):
    crane = preset(name)
    p = move_for(name)
    t = np.linspace(0.0, 8.0, 401)
    planar = simulate_minimal(crane, t, (3.0, -2.0), (4.0, 0.0), profile=p)
    r = simulate_spatial(crane, t, profile_x=p, theta0_deg=((3.0, 0.0), (-2.0, 0.0)), omega0_dps=((4.0, 0.0), (0.0, 0.0)))
    for i in (1, 2):
        assert np.max(np.abs(r[f"theta{i}_x_deg"] - planar[f"theta{i}_deg"])) < TOL_DEG
        assert np.max(np.abs(r[f"theta{i}_y_deg"])) == 0.0
    assert np.max(np.abs(planar["theta1_deg"])) > 2.0                 # a real swing, not rest


def test_a_move_along_y_is_the_planar_model_in_y():
    crane = preset("fmi")
    p = move_for("fmi")
    t = np.linspace(0.0, 6.0, 301)
    planar = simulate_minimal(crane, t, profile=p)
    r = simulate_spatial(crane, t, profile_y=p)
    for i in (1, 2):
        assert np.max(np.abs(r[f"theta{i}_y_deg"] - planar[f"theta{i}_deg"])) < TOL_DEG
        assert np.max(np.abs(r[f"theta{i}_x_deg"])) == 0.0


@pytest.mark.parametrize("name, move", [("bay", (1.0, 3.0, 0.8, 0.4)), ("fmi", (0.5, 0.04, 0.05, 0.2)),
                                        ("hydraulic", (0.5, -0.6, 0.4, 0.8))])
def test_hoisting_while_travelling_along_x_is_the_planar_model(name, move):
    crane = preset(name)
    length = hoist_profile(crane.link1.length_m, [move])
    p = move_for(name)
    t = np.linspace(0.0, 8.0, 401)
    planar = simulate_minimal(crane, t, (2.0, 1.0), profile=p, length=length)
    r = simulate_spatial(crane, t, profile_x=p, theta0_deg=((2.0, 0.0), (1.0, 0.0)), length=length)
    for i in (1, 2):
        assert np.max(np.abs(r[f"theta{i}_x_deg"] - planar[f"theta{i}_deg"])) < TOL_DEG
    assert r["length_m"][-1] == pytest.approx(crane.link1.length_m + move[1])


@pytest.mark.parametrize("heading_deg", [30.0, 135.0, -60.0])
def test_a_straight_diagonal_move_swings_in_its_vertical_plane(heading_deg):
    """A move along a heading phi is the planar move along it: u = (sin th cos phi, sin th sin phi,
    -cos th), so theta_x = atan(tan th cos phi) and theta_y = atan(tan th sin phi)."""
    crane = preset("fmi")
    p = trapezoid_profile(2.0, 1.2, 0.5)                   # a large swing: about 25 deg
    phi = math.radians(heading_deg)
    t = np.linspace(0.0, 5.0, 251)
    planar = simulate_minimal(crane, t, profile=p)
    r = simulate_spatial(crane, t, profile_x=scaled(p, math.cos(phi)), profile_y=scaled(p, math.sin(phi)))
    for i in (1, 2):
        th = np.radians(planar[f"theta{i}_deg"])
        want_x = np.degrees(np.arctan(np.tan(th) * math.cos(phi)))
        want_y = np.degrees(np.arctan(np.tan(th) * math.sin(phi)))
        assert np.max(np.abs(r[f"theta{i}_x_deg"] - want_x)) < TOL_DEG
        assert np.max(np.abs(r[f"theta{i}_y_deg"] - want_y)) < TOL_DEG
    assert np.max(np.abs(planar["theta1_deg"])) > 20.0


def test_the_axes_couple_as_the_square_of_the_swing():
    """The swing in x of a move along (1, 0.6) against the planar response to its x part alone:
    at small swings the axes decouple (the planar model is the 3-D model's linearization), and the
    relative difference grows as the square of the swing (x10 swing: x100 difference)."""
    crane = preset("fmi")
    t = np.linspace(0.0, 6.0, 601)
    rel = []
    for acc in (0.02, 0.2):
        px = trapezoid_profile(acc, 0.625 * acc, 0.5)
        r = simulate_spatial(crane, t, profile_x=px, profile_y=scaled(px, 0.6))
        planar = simulate_minimal(crane, t, profile=px)
        peak = np.max(np.abs(r["theta1_x_deg"]))
        rel.append(np.max(np.abs(r["theta1_x_deg"] - planar["theta1_deg"])) / peak)
    assert rel[0] < 2e-5                                    # 0.25 deg of swing: decoupled
    assert rel[1] / rel[0] == pytest.approx(100.0, rel=0.05)


# ---- against the second derivation ----

def _reference(crane, t, *, px=None, py=None, slew=None, length=None, theta0=((0, 0), (0, 0)), omega0=((0, 0), (0, 0))):
    """plant.spatial's run and spatial_reference's, both as directions u1, u2 (n, 3)."""
    r = simulate_spatial(crane, t, profile_x=px, profile_y=py, slew=slew, length=length,
                         theta0_deg=theta0, omega0_dps=omega0)
    # initial state in the reference's angles: alpha = theta_x, beta = asin(u_y)
    q0, qd0 = [], []
    for k in (0, 1):
        u = direction(*theta0[k])
        a, b = ref.angles_of(u)
        q0 += [a, b]
        # rates: differentiate the direction numerically-free: u' from the module's helper
        h = 1e-7
        u_p = direction(theta0[k][0] + h * omega0[k][0], theta0[k][1] + h * omega0[k][1])
        ap, bp = ref.angles_of(u_p)
        qd0 += [(ap - a) / h, (bp - b) / h]
    knots = set()
    for prof in (px, py, None if slew is None else slew.profile, length):
        if prof is not None:
            knots |= set(prof.times_s.tolist())

    def inputs(t0, t1):
        mid = 0.5 * (t0 + t1)
        if slew is not None:
            acc = slew.segment_accel(t0, t1)

            def accel(tt):
                a = acc(tt)
                return float(a[0]), float(a[1])
        else:
            ax = 0.0 if px is None else float(px.acceleration(mid))
            ay = 0.0 if py is None else float(py.acceleration(mid))

            def accel(tt):
                return ax, ay
        if length is None:
            L = crane.link1.length_m

            def lfn(tt):
                return L, 0.0, 0.0
        else:
            lac = float(length.accel_mps2(mid))
            l0 = float(length.length_m(t0))
            r0 = float(length.rate_mps(mid)) - lac * 0.5 * (t1 - t0)

            def lfn(tt):
                s = tt - t0
                return l0 + r0 * s + 0.5 * lac * s * s, r0 + lac * s, lac
        return accel, lfn

    out = ref.simulate(crane, t, inputs, sorted(knots), np.array(q0), np.array(qd0))
    return r, ref.direction_of(out[:, 0], out[:, 1]), ref.direction_of(out[:, 2], out[:, 3])


def _angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("...k,...k", a, b)))


@pytest.mark.slow
def test_an_l_move_with_an_out_of_plane_swing_matches_the_second_derivation():
    """x, then y while the x swing is still on, from a swing that starts out of the plane, with
    joint damping: a motion in no vertical plane."""
    crane = preset("fmi")
    crane = crane.replace(link1=dataclasses.replace(crane.link1, damping_nms=2e-4),
                          link2=dataclasses.replace(crane.link2, damping_nms=1e-4))
    px = trapezoid_profile(1.5, 0.8, 0.3)
    py = delayed(trapezoid_profile(1.5, 0.8, 0.3), 0.9)
    t = np.linspace(0.0, 4.0, 201)
    r, u1, u2 = _reference(crane, t, px=px, py=py, theta0=((5.0, 10.0), (-8.0, 4.0)), omega0=((0.0, 20.0), (10.0, 0.0)))
    assert np.max(_angle_between_deg(r["u1"], u1)) < TOL_DEG
    assert np.max(_angle_between_deg(r["u2"], u2)) < TOL_DEG
    assert np.max(np.abs(r["theta1_y_deg"])) > 10.0 and np.max(np.abs(r["theta2_x_deg"])) > 10.0


@pytest.mark.slow
def test_hoisting_during_a_diagonal_move_matches_the_second_derivation():
    crane = preset("bay")
    length = hoist_profile(crane.link1.length_m, [(0.5, -3.0, 0.5, 0.4)])
    px = trapezoid_profile(0.3, 0.63, 2.0)
    py = delayed(scaled(px, 0.7), 1.0)
    t = np.linspace(0.0, 8.0, 201)
    r, u1, u2 = _reference(crane, t, px=px, py=py, length=length, theta0=((1.0, -2.0), (0.0, 3.0)))
    assert np.max(_angle_between_deg(r["u1"], u1)) < TOL_DEG
    assert np.max(_angle_between_deg(r["u2"], u2)) < TOL_DEG


@pytest.mark.slow
def test_slewing_matches_the_second_derivation():
    """The hydraulic preset's cable and rod under a boom tip at 3 m slewing 0.35 rad/s, with
    ramps: centripetal and tangential excitation at once."""
    crane = preset("hydraulic")
    slew = SlewMove(3.0, trapezoid_profile(0.35, 0.35, 2.0))
    t = np.linspace(0.0, 6.0, 201)
    r, u1, u2 = _reference(crane, t, slew=slew)
    assert np.max(_angle_between_deg(r["u1"], u1)) < TOL_DEG
    assert np.max(_angle_between_deg(r["u2"], u2)) < TOL_DEG
    # both directions are excited: the ramps tangentially, the rotation radially (outwards)
    assert np.max(np.abs(r["theta1_tangential_deg"])) > 1.0
    cruise = (t > 2.5) & (t < 3.0)
    assert np.all(r["theta1_radial_deg"][cruise] > 0.5)


def test_the_slewing_tip_accelerates_as_its_path_does():
    slew = SlewMove(4.0, trapezoid_profile(0.3, 0.2, 1.0))
    h = 1e-4
    for t in (0.2, 0.5, 1.3, 2.0):
        p = slew.tip_m(np.array([t - h, t, t + h]))
        fd = (p[2] - 2 * p[1] + p[0]) / h ** 2
        assert slew.accel_mps2(t)[:2] == pytest.approx(fd, abs=1e-5)
        seg = slew.segment_accel(t - 0.01, t + 0.01)(t)
        assert seg == pytest.approx(slew.accel_mps2(t), abs=1e-9)


def _energy_and_lz(crane, r, t):
    """T + V and the angular momentum about the vertical through the (fixed) pin, from the
    bodies' centres and their swing rates (finite differences of the returned directions)."""
    l1, l2 = crane.link1, crane.link2
    m1, c1, j1 = (0.0, 0.0, 0.0) if l1.cable else (l1.mass_kg, l1.com_m, l1.inertia_kgm2)
    L, m2, c2, j2, g = l1.length_m, l2.mass_kg, l2.com_m, l2.inertia_kgm2, crane.g_mps2
    dt = t[1] - t[0]
    u1, u2 = r["u1"], r["u2"]
    v1, v2 = np.gradient(u1, dt, axis=0, edge_order=2), np.gradient(u2, dt, axis=0, edge_order=2)
    r1, r2 = c1 * u1, L * u1 + c2 * u2
    w1, w2 = c1 * v1, L * v1 + c2 * v2
    e = (0.5 * m1 * np.sum(w1 ** 2, 1) + 0.5 * j1 * np.sum(v1 ** 2, 1) + 0.5 * m2 * np.sum(w2 ** 2, 1)
         + 0.5 * j2 * np.sum(v2 ** 2, 1) + g * (m1 * r1[:, 2] + m2 * r2[:, 2]))
    lz = (m1 * np.cross(r1, w1)[:, 2] + j1 * np.cross(u1, v1)[:, 2] + m2 * np.cross(r2, w2)[:, 2]
          + j2 * np.cross(u2, v2)[:, 2])
    return e[2:-2], lz[2:-2]


@pytest.mark.parametrize("name", ["fmi", "hydraulic"])
def test_a_free_conical_swing_keeps_its_energy_and_angular_momentum(name):
    crane = preset(name)
    t = np.linspace(0.0, 5.0, 20001)
    r = simulate_spatial(crane, t, theta0_deg=((20.0, 0.0), (25.0, 5.0)), omega0_dps=((0.0, 60.0), (0.0, 40.0)))
    e, lz = _energy_and_lz(crane, r, t)
    scale_e = np.max(np.abs(e - e.min())) + 1e-300
    assert abs(lz[0]) > 1e-4 * crane.link2.mass_kg             # a real precession
    assert np.ptp(lz) < 1e-6 * abs(lz[0])
    assert np.ptp(e) < 1e-6 * (abs(e[0]) + scale_e)
    # and the swing goes round: the y swing of link 1 changes sign
    assert np.min(r["theta1_y_deg"]) < -5.0 < 5.0 < np.max(r["theta1_y_deg"])


def test_a_batch_is_each_crane_on_its_own():
    crane = preset("fmi")
    rng = np.random.default_rng(3)
    u1 = direction(rng.uniform(-30, 30, 5), rng.uniform(-30, 30, 5))
    u2 = direction(rng.uniform(-30, 30, 5), rng.uniform(-30, 30, 5))
    v1 = np.cross(rng.normal(size=(5, 3)), u1)
    v2 = np.cross(rng.normal(size=(5, 3)), u2)
    a0 = np.c_[rng.normal(size=(5, 2)), np.zeros(5)]
    L = 0.165 + rng.uniform(-0.02, 0.02, 5), rng.normal(size=5) * 0.1, rng.normal(size=5)
    b1, b2 = spatial_accel(crane, u1, u2, v1, v2, a0, L)
    for k in range(5):
        s1, s2 = spatial_accel(crane, u1[k], u2[k], v1[k], v2[k], a0[k], (L[0][k], L[1][k], L[2][k]))
        assert b1[k] == pytest.approx(s1, rel=1e-12, abs=1e-12) and b2[k] == pytest.approx(s2, rel=1e-12, abs=1e-12)
        # the constraints' second derivative: u . u'' = -|v|^2
        assert float(u1[k] @ s1) == pytest.approx(-float(v1[k] @ v1[k]), rel=1e-10, abs=1e-12)


def test_angles_and_residuals():
    u = direction(np.array([10.0, -35.0]), np.array([-20.0, 5.0]))
    ax, ay = projected_angles_deg(u)
    assert ax == pytest.approx([10.0, -35.0], abs=1e-12) and ay == pytest.approx([-20.0, 5.0], abs=1e-12)
    assert np.linalg.norm(u, axis=-1) == pytest.approx([1.0, 1.0], abs=1e-15)
    # in the planes of a boom turned by 90 deg: radial is y, tangential is -x
    rad, tan = projected_angles_deg(u, (0.0, 1.0), (-1.0, 0.0))
    assert rad == pytest.approx(ay, abs=1e-12) and tan == pytest.approx(-ax, abs=1e-12)
    r = {"t": np.array([0.0, 1.0, 2.0]), "theta1_x_deg": np.array([9.0, -3.0, 2.0]),
         "theta1_y_deg": np.array([0.0, 1.0, -4.0]), "theta2_x_deg": np.zeros(3), "theta2_y_deg": np.ones(3)}
    assert residual_swing_3d_deg(r, 1.0) == {"theta1_x_deg": 3.0, "theta1_y_deg": 4.0, "theta2_x_deg": 0.0,
                                             "theta2_y_deg": 1.0}
    with pytest.raises(ValueError, match="no samples"):
        residual_swing_3d_deg(r, 3.0)


def test_bad_arguments_are_refused():
    crane = preset("fmi")
    p = trapezoid_profile(0.8, 0.5, 0.5)
    with pytest.raises(ValueError, match="either slew or"):
        simulate_spatial(crane, [0.0, 1.0], profile_x=p, slew=SlewMove(2.0, p))
    with pytest.raises(ValueError, match="increasing"):
        simulate_spatial(crane, [1.0, 0.5])
    with pytest.raises(ValueError, match="radius_m"):
        SlewMove(0.0, p)
    step = Profile(np.array([0.0, 1.0]), np.array([0.0, 0.5]), np.array([0.0, 0.0]))
    with pytest.raises(ValueError, match="profile_y steps in velocity"):
        simulate_spatial(crane, [0.0, 2.0], profile_y=step)
    # a shaped trapezoid is continuous: accepted
    simulate_spatial(crane, [0.0, 0.5], profile_x=p.shaped([0.5, 0.5], [0.0, 0.3]))


# ---- the stepped model (HIL) ----

def _commands(n_ticks: int, seed: int = 2) -> np.ndarray:
    """Per-tick (vx, vy) commands: a joystick's ramps and holds on both axes, m/s."""
    rng = np.random.default_rng(seed)
    out = np.zeros((n_ticks, 2))
    v = np.zeros(2)
    for k in range(n_ticks):
        if k % 40 == 0:
            target = rng.uniform(-0.4, 0.4, 2) if k < n_ticks - 200 else np.zeros(2)
        v = v + np.clip(target - v, -0.02, 0.02)
        out[k] = v
    return out


@pytest.mark.parametrize("name", ["fmi", "bay"])
def test_stepping_along_x_is_the_planar_stepped_model(name):
    """Per-tick commands along x (an ideal velocity loop for fmi: each tick a velocity jump, an
    impulse; the bay crane's 0.1 s loop) and a hoisting speed step: the planar MultibodyCrane."""
    from plant import MultibodyCrane
    from plant.spatial import SpatialCrane
    crane = preset(name)
    ours, planar = SpatialCrane(crane), MultibodyCrane(crane)
    planar.reset(2.0, -1.0)
    ours.reset(((2.0, 0.0), (-1.0, 0.0)))
    cmd = _commands(600)
    worst = 0.0
    for k in range(600):
        rate = 0.2 if 100 <= k < 300 else 0.0
        ours.step((cmd[k, 0], 0.0), 0.005, hoist_rate_mps=rate)
        planar.step(cmd[k, 0], 0.005, hoist_rate_mps=rate)
        worst = max(worst, float(np.max(np.abs(ours.theta_deg[:, 0] - planar.theta_deg))))
        assert np.all(ours.theta_deg[:, 1] == 0.0)
    assert worst < 1e-5                                           # measured 1e-7 (fmi), 1e-11 (bay)
    assert ours.xy_m[0] == pytest.approx(planar.trolley_x_m, abs=1e-9)
    assert ours.length_m == pytest.approx(planar.length_m, abs=1e-12)


def _stepped_reference(crane, cmd, tau, rates, theta0):
    """The same ticks by DOP853 on spatial_accel, with the velocity loop's closed form inside each
    tick and the jumps (ideal loop, hoisting speed) as plant.spatial's impulse at tick starts."""
    from scipy.integrate import solve_ivp
    from plant.spatial import _impulse, _terms
    p = _terms(crane)
    u = np.stack([direction(*theta0[0]), direction(*theta0[1])])
    v = np.zeros((2, 3))
    vxy, rate_old, L = np.zeros(2), 0.0, crane.link1.length_m
    out = []
    for k, (vc, rate) in enumerate(zip(cmd, rates)):
        jump = (rate - rate_old) * u[0]
        if tau == 0.0:
            jump = jump + np.r_[vc - vxy, 0.0]
        c1 = 0.0 if p["cable"] else L - p["e"]
        d1, d2 = _impulse(p, u[0], u[1], jump, L, c1)
        v = v + np.stack([d1, d2])
        dv = vc - vxy

        def rhs(s, y, dv=dv, L0=L, rate=rate):
            a0 = np.zeros(3) if tau == 0.0 else np.r_[dv * math.exp(-s / tau) / tau, 0.0]
            a1, a2 = spatial_accel(crane, y[0:3], y[3:6], y[6:9], y[9:12], a0, (L0 + rate * s, rate, 0.0))
            return np.concatenate([y[6:12], a1, a2])

        sol = solve_ivp(rhs, (0.0, 0.005), np.concatenate([u.ravel(), v.ravel()]), method="DOP853",
                        rtol=1e-11, atol=1e-12)
        y = sol.y[:, -1]
        u, v = y[:6].reshape(2, 3), y[6:].reshape(2, 3)
        vxy = vc.copy() if tau == 0.0 else vc - dv * math.exp(-0.005 / tau)
        rate_old, L = rate, L + rate * 0.005
        out.append(u.copy())
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fmi", "hydraulic"])
def test_stepping_in_two_axes_matches_a_tight_integration(name):
    from plant.spatial import SpatialCrane
    crane = preset(name)
    n = 300
    cmd = _commands(n, seed=5)
    rates = np.where((np.arange(n) >= 50) & (np.arange(n) < 150), -0.1 * crane.link1.length_m, 0.0)
    theta0 = ((3.0, -2.0), (1.0, 4.0))
    ref_u = _stepped_reference(crane, cmd, crane.servo_tau_s, rates, theta0)
    m = SpatialCrane(crane)
    m.reset(theta0)
    worst = 0.0
    for k in range(n):
        m.step(cmd[k], 0.005, hoist_rate_mps=rates[k])
        worst = max(worst, float(np.max(_angle_between_deg(m.u, ref_u[k]))))
    assert worst < 1e-5                                           # measured 4e-7 (fmi), 9e-9 (hydraulic)
    assert np.max(np.abs(m.theta_deg)) > 0.5                      # it swung, in both planes
    assert abs(m.theta_deg[0, 1]) > 0.0 and abs(m.theta_deg[0, 0]) > 0.0


def test_stepping_refuses_bad_input():
    from plant.spatial import SpatialCrane
    m = SpatialCrane(preset("bay"))
    with pytest.raises(ValueError, match="finite"):
        m.step((math.nan, 0.0), 0.005)
    with pytest.raises(ValueError, match="dt_s"):
        m.step((0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="hoisted length must stay within"):
        m.step((0.0, 0.0), 0.005, hoist_rate_mps=-1e4)
    with pytest.raises(ValueError, match="servo_tau_s"):
        SpatialCrane(preset("bay"), servo_tau_s=-1.0)
    with pytest.raises(ValueError, match="hoisted length"):
        m.reset(length_m=0.01)
    lo, hi = m.length_range_m()                  # the envelope's ends are lengths it may take
    m.reset(length_m=lo)
    m.reset(length_m=hi)
    assert m.length_m == hi
    with pytest.raises(ValueError, match="hoisted length"):
        m.reset(length_m=math.nextafter(lo, 0.0))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["diagonal", "l"])
def test_shaping_each_axis_with_the_planar_design_suppresses_both_directions(kind):
    """The paper's trapezoid on the Table 1 crane as a 30 deg diagonal and as an L move, each
    axis's command shaped by the committed design for its planar modes (hil/designs): the
    residual swing after the move is at most 5 % of the unshaped one per link and plane
    (measured 3.6 % to 4.4 %)."""
    import glob
    import json
    from plant import PAPER_TRAPEZOID
    from host.table import GAIN_ONE_Q15
    from host.wire import DEFAULT_TICK_US
    design = json.loads(Path(glob.glob(str(Path(__file__).parents[2] / "hil" / "designs" / "fmi-*.json"))[0]).read_text())
    amps = np.asarray(design["gains_q15"], float) / GAIN_ONE_Q15
    times = np.asarray(design["delays_ticks"], float) * DEFAULT_TICK_US * 1e-6
    crane = preset("fmi")
    t = np.linspace(0.0, 16.0, 1601)
    resid = {}
    for label, base in (("unshaped", PAPER_TRAPEZOID), ("shaped", PAPER_TRAPEZOID.shaped(amps, times))):
        px, py = travel_move(kind, base, heading_deg=30.0)
        r = simulate_spatial(crane, t, profile_x=px, profile_y=py)
        resid[label] = residual_swing_3d_deg(r, max(px.end_time_s, py.end_time_s))
    for key, unshaped in resid["unshaped"].items():
        assert unshaped > 5.0                                   # a real swing to suppress
        assert resid["shaped"][key] <= 0.05 * unshaped, key
