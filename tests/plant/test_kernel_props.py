"""The compiled multibody kernel (plant/_kernel.py) against references written here.

Every reference is computed in this file from the definitions of the joints (plant/multibody.py's
docstring), not by the kernel: Phi evaluated by hand, D and gamma by finite differences of that
hand-written Phi, the applied forces (gravity, viscous joint damping) by hand, eq. 35 with the
Baumgarte terms of eq. 37 by a dense numpy solve of the KKT system, the impact projection by its
closed form, and fixed-step RK4 by its amplification matrix on a linear system.  The systems are
small so that every test runs in a fraction of a second (each kernel mutant runs this file first).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from plant._kernel import _accel_only, _project_velocity_hz
from plant.multibody import Body, Joint, MultibodyCrane, MultibodySystem

_COORD = {"x": 0, "y": 1, "phi": 2}


def ground_system(g: float = 9.81) -> MultibodySystem:
    """Joints on ground on either side, and joints whose body_j is body 0, each with damping where
    the kind allows it; the driver acts on an angle (coordinate phi)."""
    bodies = [Body("cart", 1.5, 0.2, 0.2, 0.1, 0.4),
              Body("arm", 0.6, 0.03, 0.5, -0.6, -1.0),
              Body("bob", 0.8, 0.05, -0.3, -1.2, 0.7),
              Body("slider", 0.4, 0.01, 0.1, 0.3, 0.2)]
    joints = [Joint("hinge", "revolute", "arm", "ground", point_i=(-0.3, 0.05), point_j=(0.4, -0.2),
                    damping=0.07),
              Joint("pin", "revolute", "arm", "cart", point_i=(0.25, -0.04), point_j=(0.1, 0.15),
                    damping=0.11),
              Joint("top", "revolute", "ground", "bob", point_i=(-0.2, -0.5), point_j=(0.3, 0.1),
                    damping=0.05),
              Joint("rope", "distance", "cart", "ground", point_i=(0.05, 0.1), point_j=(1.0, 0.5),
                    length_m=0.9),
              Joint("stay", "distance", "ground", "cart", point_i=(-0.8, 0.2), point_j=(-0.1, 0.05),
                    length_m=1.1),
              Joint("slide", "translational", "slider", "cart", point_i=(0.05, -0.02), point_j=(0.2, 0.1),
                    axis_i=(0.6, 0.8), damping=0.2),
              Joint("turn", "driver", "bob", coordinate="phi")]
    return MultibodySystem(bodies, joints, g_mps2=g)


def all_kinds_system() -> MultibodySystem:
    """Every kind between moving bodies (body 0 on the i side), a damped guide to ground."""
    bodies = [Body("cart", 2.0, 0.3, 0.0, 0.0, 0.0),
              Body("slider", 0.7, 0.05, 0.4, 0.1, 0.3),
              Body("arm", 0.5, 0.02, 0.1, -0.5, -1.2),
              Body("bob", 0.9, 0.04, -0.2, -1.4, -1.0)]
    joints = [Joint("guide", "translational", "cart", "ground", point_i=(0.1, 0.0), axis_i=(1.0, 0.2),
                    damping=0.1),
              Joint("drive", "driver", "cart", coordinate="y"),
              Joint("rail", "translational", "slider", "cart", point_i=(0.05, -0.02), point_j=(0.2, 0.1),
                    axis_i=(0.3, 1.0), damping=0.3),
              Joint("pin", "revolute", "cart", "arm", point_i=(0.05, -0.1), point_j=(-0.45, 0.02),
                    damping=0.05),
              Joint("rope", "distance", "arm", "bob", point_i=(0.4, 0.0), point_j=(-0.3, 0.05), length_m=0.9)]
    return MultibodySystem(bodies, joints)


def reordered_system() -> MultibodySystem:
    """``all_kinds_system`` with its bodies in another order: every joint between moving bodies
    then has its body_j at index 1 or more (with body_j at index 0, as there, 3 j = 4 j = 2 j and
    a wrong stride into body_j's coordinates goes unseen)."""
    base = all_kinds_system()
    order = ("slider", "cart", "bob", "arm")
    bodies = sorted(base.bodies, key=lambda b: order.index(b.name))
    return MultibodySystem(bodies, list(base.joints), g_mps2=base.g_mps2)


SYSTEMS = [ground_system, all_kinds_system, reordered_system]


# ------------------------------------------------------------------ references written by hand
def _rot(f: float, s) -> np.ndarray:
    return np.array([math.cos(f) * s[0] - math.sin(f) * s[1], math.sin(f) * s[0] + math.cos(f) * s[1]])


def _point(s: MultibodySystem, c: np.ndarray, name: str, p) -> np.ndarray:
    if name == "ground":
        return np.asarray(p, float)
    b = s.index[name]
    return c[3 * b:3 * b + 2] + _rot(c[3 * b + 2], p)


def _angle(s: MultibodySystem, c: np.ndarray, name: str) -> float:
    return 0.0 if name == "ground" else float(c[3 * s.index[name] + 2])


def phi_ref(s: MultibodySystem, c: np.ndarray, xs: float) -> np.ndarray:
    """Phi(c, xs) from the joint definitions, rows in joint order."""
    rows: list[float] = []
    for jt in s.joints:
        pi = _point(s, c, jt.body_i, jt.point_i)
        pj = _point(s, c, jt.body_j, jt.point_j)
        if jt.kind == "revolute":
            rows += list(pi - pj)
        elif jt.kind == "translational":
            u = _rot(_angle(s, c, jt.body_i), np.asarray(jt.axis_i, float) / np.hypot(*jt.axis_i))
            n = np.array([-u[1], u[0]])
            rows += [float(n @ (pj - pi)), _angle(s, c, jt.body_i) - _angle(s, c, jt.body_j)]
        elif jt.kind == "distance":
            d = pj - pi
            rows.append(0.5 * (d @ d - jt.length_m ** 2))
        else:
            rows.append(c[3 * s.index[jt.body_i] + _COORD[jt.coordinate]] - xs)
    return np.array(rows)


def forces_ref(s: MultibodySystem, c: np.ndarray, cd: np.ndarray) -> np.ndarray:
    """h: gravity on every body, torque -b (w_i - w_j) at a revolute joint, force -b (u . v_rel) u
    along a translational joint's axis (on body i, the opposite on body j)."""
    h = np.zeros(s.n)
    for k, b in enumerate(s.bodies):
        h[3 * k + 1] = -b.mass_kg * s.g_mps2
    for jt in s.joints:
        i, j = s.index[jt.body_i], s.index[jt.body_j]
        if jt.kind == "revolute":
            wi = cd[3 * i + 2] if i >= 0 else 0.0
            wj = cd[3 * j + 2] if j >= 0 else 0.0
            tq = -jt.damping * (wi - wj)
            if i >= 0:
                h[3 * i + 2] += tq
            if j >= 0:
                h[3 * j + 2] -= tq
        elif jt.kind == "translational":
            u = _rot(c[3 * i + 2], np.asarray(jt.axis_i, float) / np.hypot(*jt.axis_i))
            v = cd[3 * i:3 * i + 2] - (cd[3 * j:3 * j + 2] if j >= 0 else 0.0)
            f = -jt.damping * float(u @ v) * u
            h[3 * i:3 * i + 2] += f
            if j >= 0:
                h[3 * j:3 * j + 2] -= f
    return h


def jacobian_ref(s: MultibodySystem, c: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    D = np.empty((s.nc, s.n))
    for k in range(s.n):
        e = np.zeros(s.n)
        e[k] = eps
        D[:, k] = (phi_ref(s, c + e, 0.0) - phi_ref(s, c - e, 0.0)) / (2 * eps)
    return D


def random_state(s: MultibodySystem, rng: np.random.Generator) -> np.ndarray:
    y = s.state()
    y[:s.n] += rng.normal(0, 0.3, s.n)
    y[s.n:2 * s.n] = rng.normal(0, 1.0, s.n)
    y[2 * s.n:] = rng.normal(0, 0.5, 2)
    return y


def _driver_rows(s: MultibodySystem) -> np.ndarray:
    return s.jint[s.jint[:, 0] == 3, 3]


# ------------------------------------------------------------------ constraints and forces
@pytest.mark.parametrize("make", SYSTEMS)
def test_phi_equals_the_joint_definitions(make):
    s = make()
    rng = np.random.default_rng(5)
    for _ in range(3):
        y = random_state(s, rng)
        np.testing.assert_allclose(s.constraints(y)[0], phi_ref(s, y[:s.n], y[2 * s.n]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("make", SYSTEMS)
def test_jacobian_phi_dot_and_gamma_against_differences_of_the_hand_phi(make):
    s = make()
    rng = np.random.default_rng(9)
    for _ in range(3):
        y = random_state(s, rng)
        c, cd, xs, vs = y[:s.n], y[s.n:2 * s.n], y[2 * s.n], y[2 * s.n + 1]
        np.testing.assert_allclose(s.jacobian(c), jacobian_ref(s, c), rtol=0, atol=1e-8)
        # Phi' = d/dt Phi(c + t c', xs + t vs) at t = 0 (central difference)
        e = 1e-6
        phid_fd = (phi_ref(s, c + e * cd, xs + e * vs) - phi_ref(s, c - e * cd, xs - e * vs)) / (2 * e)
        np.testing.assert_allclose(s.constraints(y)[1], phid_fd, rtol=0, atol=1e-8)
        # gamma = -d2/dt2 Phi(c + t c') (c'' = 0), the driver's row 0 (its xs'' enters in the kernel)
        e = 1e-4
        acc = (phi_ref(s, c + e * cd, 0.0) - 2 * phi_ref(s, c, 0.0) + phi_ref(s, c - e * cd, 0.0)) / e ** 2
        expect = -acc
        expect[_driver_rows(s)] = 0.0
        np.testing.assert_allclose(s.gamma(y), expect, rtol=0, atol=2e-5)


@pytest.mark.parametrize("make", SYSTEMS)
def test_forces_are_gravity_and_viscous_joint_damping(make):
    for g in (9.81, 3.7):
        s = make() if make is not ground_system else ground_system(g)
        rng = np.random.default_rng(13)
        for _ in range(3):
            y = random_state(s, rng)
            np.testing.assert_allclose(s.forces(y), forces_ref(s, y[:s.n], y[s.n:2 * s.n]), rtol=0,
                                       atol=1e-12)


def test_damping_power_is_minus_damping_times_relative_rate_squared():
    # a second, scalar reference: h . c' = -g sum(m vy) - sum_k b_k rate_k^2 (damping only dissipates)
    s = ground_system()
    rng = np.random.default_rng(17)
    y = random_state(s, rng)
    c, cd = y[:s.n], y[s.n:2 * s.n]
    p = -s.g_mps2 * sum(b.mass_kg * cd[3 * k + 1] for k, b in enumerate(s.bodies))
    for jt in s.joints:
        i, j = s.index[jt.body_i], s.index[jt.body_j]
        if jt.kind == "revolute":
            rate = (cd[3 * i + 2] if i >= 0 else 0.0) - (cd[3 * j + 2] if j >= 0 else 0.0)
        elif jt.kind == "translational":
            u = _rot(c[3 * i + 2], np.asarray(jt.axis_i, float) / np.hypot(*jt.axis_i))
            rate = float(u @ (cd[3 * i:3 * i + 2] - (cd[3 * j:3 * j + 2] if j >= 0 else 0.0)))
        else:
            continue
        p -= jt.damping * rate ** 2
    assert float(s.forces(y) @ cd) == pytest.approx(p, rel=1e-12, abs=1e-12)


# ------------------------------------------------------------------ eq. 35 with Baumgarte (eq. 37)
@pytest.mark.parametrize("make", SYSTEMS)
@pytest.mark.parametrize("tau", [0.0, 0.25])
def test_accelerations_solve_the_stabilized_equations(make, tau):
    # [M -D^T; D 0] [c''; lam] = [h; gamma - 2 alpha Phi' - beta^2 Phi], the driver's gamma row the
    # servo's acceleration: 0 for an ideal servo held still, -v_s / tau for a first-order loop at rest
    alpha, beta = 3.0, 7.0
    s = make()
    sim = MultibodyCrane(s, baumgarte=(alpha, beta), servo_tau_s=tau)
    rng = np.random.default_rng(21)
    for _ in range(3):
        y = random_state(s, rng)
        c, cd, xs, vs = y[:s.n], y[s.n:2 * s.n], y[2 * s.n], y[2 * s.n + 1]
        a_s = -vs / tau if tau else 0.0
        D = jacobian_ref(s, c)
        e = 1e-6
        phi = phi_ref(s, c, xs)
        phid = (phi_ref(s, c + e * cd, xs + e * vs) - phi_ref(s, c - e * cd, xs - e * vs)) / (2 * e)
        e = 1e-4
        gam = -(phi_ref(s, c + e * cd, 0.0) - 2 * phi_ref(s, c, 0.0) + phi_ref(s, c - e * cd, 0.0)) / e ** 2
        gam[_driver_rows(s)] = a_s
        rhs = np.concatenate([forces_ref(s, c, cd), gam - 2 * alpha * phid - beta ** 2 * phi])
        M = np.diag(np.ravel([[b.mass_kg, b.mass_kg, b.inertia_kgm2] for b in s.bodies]))
        big = np.block([[M, -D.T], [D, np.zeros((s.nc, s.nc))]])
        cdd = np.linalg.solve(big, rhs)[:s.n]
        out = np.zeros_like(y)
        _accel_only(y, s.bpar, s.jint, s.jpar, sim.fpar, s.minv, s.nc, out)
        np.testing.assert_allclose(out[:s.n], cd, rtol=0, atol=0)
        np.testing.assert_allclose(out[s.n:2 * s.n], cdd, rtol=1e-6, atol=1e-5)
        assert out[2 * s.n] == vs
        assert out[2 * s.n + 1] == pytest.approx(a_s, rel=1e-14, abs=0)


# ------------------------------------------------------------------ the ideal servo's impulse
@pytest.mark.parametrize("make", SYSTEMS)
def test_velocity_projection_is_the_mass_weighted_impact_projection(make):
    # closed form: c'+ = c' - M^-1 D^T (D M^-1 D^T)^-1 (D c' - v_s e_driver)
    s = make()
    rng = np.random.default_rng(31)
    for _ in range(3):
        y = random_state(s, rng)
        c, cd, vs = y[:s.n], y[s.n:2 * s.n].copy(), y[2 * s.n + 1]
        D = jacobian_ref(s, c)
        Minv = np.diag(s.minv)
        r = D @ cd
        r[_driver_rows(s)] -= vs
        expect = cd - Minv @ D.T @ np.linalg.solve(D @ Minv @ D.T, r)
        _project_velocity_hz(y, s.bpar, s.jint, s.jpar, s.minv, s.nc, np.zeros(3))   # no hoist
        np.testing.assert_allclose(y[s.n:2 * s.n], expect, rtol=0, atol=1e-7)
        np.testing.assert_allclose(s.constraints(y)[1], 0.0, atol=1e-10)


# ------------------------------------------------------------------ fixed-step RK4
def _damped_cart(m: float = 2.0, b: float = 8.0) -> MultibodySystem:
    return MultibodySystem([Body("cart", m, 0.1)], [Joint("guide", "translational", "cart", damping=b)])


def _rk4_matrix(A: np.ndarray, h: float) -> np.ndarray:
    """Classical RK4's one-step map of y' = A y: I + hA + (hA)^2/2 + (hA)^3/6 + (hA)^4/24."""
    Z = h * A
    return np.eye(len(A)) + Z + Z @ Z / 2 + Z @ Z @ Z / 6 + Z @ Z @ Z @ Z / 24


@pytest.mark.parametrize("dt, step, nsteps", [(0.25, 0.05, 5), (0.23, 0.05, 5), (0.1, 1.0e9, 1),
                                              (0.3, 0.1, 3)])
def test_one_tick_is_ceil_dt_over_step_equal_rk4_steps(dt, step, nsteps):
    # the cart on a damped guide: x' = v, v' = -(b/m) v, a linear ODE, so RK4 with N equal steps of
    # dt/N maps (x, v) by the N-th power of its amplification matrix (N = ceil(dt/step), at least 1)
    m, b = 2.0, 8.0
    s = _damped_cart(m, b)
    sim = MultibodyCrane(s, servo_tau_s=0.05, step_s=step)
    sim.y[s.n] = 1.0
    sim.step(0.0, dt)
    A = np.array([[0.0, 1.0], [0.0, -b / m]])
    x, v = np.linalg.matrix_power(_rk4_matrix(A, dt / nsteps), nsteps) @ [0.0, 1.0]
    assert sim.trolley_v_mps == pytest.approx(v, rel=1e-12)
    assert sim.trolley_x_m == pytest.approx(x, rel=1e-12)
    assert sim.t_s == dt


def test_simulated_profile_steps_between_outputs():
    # outputs every 0.2 s with step_s 0.08: each interval is 3 equal RK4 steps of 0.2/3 s
    m, b = 2.0, 8.0
    s = _damped_cart(m, b)
    from plant.profiles import Profile
    rest = Profile(np.array([0.0]), np.array([0.0]), np.array([0.0]))
    sim = MultibodyCrane(s, servo_tau_s=0.05, step_s=0.08)
    sim.y[s.n] = 1.0
    res = sim.simulate_profile(rest, 0.6, 0.2)
    A = np.array([[0.0, 1.0], [0.0, -b / m]])
    P = _rk4_matrix(A, 0.2 / 3)
    expect = np.array([np.linalg.matrix_power(P, 3 * k) @ [0.0, 1.0] for k in range(4)])
    np.testing.assert_allclose(res["t"], [0.0, 0.2, 0.4, 0.6], rtol=1e-15)
    np.testing.assert_allclose(res["x"], expect[:, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res["v"], expect[:, 1], rtol=1e-12)


def test_two_ticks_are_twice_the_steps_of_one():
    # the second tick starts at t0 = dt: its step count depends on (t1 - t0) only
    m, b = 2.0, 8.0
    sim = MultibodyCrane(_damped_cart(m, b), servo_tau_s=0.05, step_s=0.05)
    sim.y[3] = 1.0
    sim.step(0.0, 0.25)
    sim.step(0.0, 0.25)
    A = np.array([[0.0, 1.0], [0.0, -b / m]])
    x, v = np.linalg.matrix_power(_rk4_matrix(A, 0.05), 10) @ [0.0, 1.0]
    assert (sim.trolley_x_m, sim.trolley_v_mps) == (pytest.approx(x, rel=1e-12), pytest.approx(v, rel=1e-12))


# ------------------------------------------------------------------ the reported constraint violation
@pytest.mark.parametrize("make", SYSTEMS)
def test_violation_is_the_largest_absolute_phi(make):
    s = make()
    rng = np.random.default_rng(41)
    sim = MultibodyCrane(s, servo_tau_s=0.5, step_s=1e-3)
    for _ in range(3):
        sim.y[:] = random_state(s, rng)
        expect = np.max(np.abs(phi_ref(s, sim.y[:s.n], sim.y[2 * s.n])))
        assert sim.constraint_violation == pytest.approx(expect, rel=1e-12)
    # the violation a tick returns (kept in max_violation) is the one of the state it ends in
    # (on the damped cart, whose initial pose satisfies its joint, moved 0.01 off it)
    s = _damped_cart()
    sim = MultibodyCrane(s, servo_tau_s=0.5, step_s=1e-3)
    sim.y[:s.n] += [0.0, 0.01, -0.02]
    sim.max_violation = 0.0
    sim.step(0.0, 2e-3)
    expect = np.max(np.abs(phi_ref(s, sim.y[:s.n], sim.y[2 * s.n])))
    assert sim.max_violation == pytest.approx(expect, rel=1e-12) and expect > 1e-4


def test_first_output_is_the_state_the_run_starts_from(fmi):
    # a command that jumps to 0.5 m/s at t = 0: row 0 is the state before the run (at rest), the
    # ideal servo's velocity jump (an impulse) shows from the next output on
    from plant.profiles import Profile
    jump = Profile(np.array([0.0]), np.array([0.5]), np.array([0.0]))
    sim = MultibodyCrane(fmi)
    sim.reset(4.0, -2.0)
    r = sim.simulate_profile(jump, 0.02, 0.01)
    assert r["v"][0] == 0.0 and r["x"][0] == 0.0
    np.testing.assert_allclose([r["theta1_deg"][0], r["theta2_deg"][0]], [4.0, -2.0], rtol=1e-12)
    assert r["v"][1] == pytest.approx(0.5, rel=1e-12) and r["x"][2] == pytest.approx(0.01, rel=1e-9)


# ------------------------------------------------------------------ numba's cache directory
def test_numba_cache_directory_default_and_user_setting(monkeypatch):
    # stated in plant/_kernel.py: the user cache directory by default, $NUMBA_CACHE_DIR set by the user wins
    from crane_shaper import paths
    from plant import _kernel
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    _kernel._numba_cache_dir()
    import os
    assert os.environ["NUMBA_CACHE_DIR"] == str(paths.cache_dir() / "numba")
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/somewhere/else")
    _kernel._numba_cache_dir()
    assert os.environ["NUMBA_CACHE_DIR"] == "/somewhere/else"


def test_ideal_servo_tick_moves_the_trolley_at_the_command(fmi):
    # tau = 0: the command's velocity is taken at once (an impulse), so after one tick of dt the
    # trolley and the servo both moved v dt and move at v, and the joints still hold
    sim = MultibodyCrane(fmi, servo_tau_s=0.0)
    sim.step(0.4, 0.01)
    n = sim.system.n
    assert sim.trolley_v_mps == pytest.approx(0.4, rel=1e-9) and sim.y[2 * n + 1] == 0.4
    assert sim.trolley_x_m == pytest.approx(0.004, rel=1e-9) and sim.y[2 * n] == pytest.approx(0.004, rel=1e-12)
    assert sim.max_violation < 1e-9 and np.all(sim.theta_deg != 0)


def test_ideal_servo_follows_a_piecewise_profile(fmi):
    # ideal servo: the trolley's position and velocity are the profile's own closed forms (the
    # integral of the piecewise-linear velocity), breakpoints at output times and between them;
    # a second run later in time gives the same positions (the segments count from its start)
    from plant.profiles import Profile
    prof = Profile(np.array([0.0, 0.1, 0.25, 0.33]), np.array([0.2, 0.2, 0.5, 0.1]), np.array([0.0, 2.0, -5.0, 0.0]))
    sim = MultibodyCrane(fmi, step_s=2e-3)
    r = sim.simulate_profile(prof, 0.4, 0.05)
    np.testing.assert_allclose(r["x"], prof.position(r["t"]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(r["v"][1:], prof.velocity(r["t"][1:]), rtol=0, atol=1e-9)
    x0 = sim.trolley_x_m
    r2 = sim.simulate_profile(prof, 0.4, 0.05)
    np.testing.assert_allclose(r2["x"], x0 + prof.position(r2["t"] - 0.4), rtol=0, atol=1e-9)
