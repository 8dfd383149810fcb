"""Hoisting while travelling (issue 14): the multibody model with a prescribed link-1 length L(t)
(a rheonomic constraint) against an independent second formulation, the variable-length
Lagrange equations solved by solve_ivp (plant.lagrange), and against the fixed-length model.

The slow part is two 20 s / 12 s runs of each formulation (about 3 s together)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import jv, jvp, yv, yvp

from plant import Crane, Envelope, Link, MultibodyCrane, configure, preset, sampled_profile, trapezoid_profile
from plant.lagrange import minimal_rhs, simulate_minimal
from plant.profiles import LengthProfile, Profile, hoist_profile

#: The issue's move: travel 10 m (0.5 m/s^2 to 1 m/s) while lowering the hook 2 m -> 8 m, then
#: raising it to 3 m, 2 s of free swing to 20 s. The hoist is faster (1 m/s) than a bay crane's
#: (docs/crane-file.md): a hard case for the formulations.
TROLLEY = trapezoid_profile(0.5, 1.0, 8.0)
HOIST = hoist_profile(2.0, [(1.0, 6.0, 1.0, 0.5), (11.0, -5.0, 1.0, 0.5)])
AGREE_DEG = 1e-6


@pytest.fixture(scope="module")
def bay_runs():
    crane = configure(preset("bay"), 2.0, "empty")
    mb = MultibodyCrane(crane, servo_tau_s=0.0).simulate_profile(TROLLEY, 20.0, 0.01, theta0_deg=(0.0, 0.0),
                                                                 length=HOIST)
    ref = simulate_minimal(crane, mb["t"], profile=TROLLEY, length=HOIST)
    return crane, mb, ref


def test_hoist_and_travel_agrees_with_the_variable_length_equations(bay_runs):
    crane, mb, ref = bay_runs
    assert mb["x"][-1] == pytest.approx(10.0, abs=1e-9)
    np.testing.assert_allclose(mb["length_m"][[0, 900, 1800]], [2.0, 8.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(ref["length_m"], mb["length_m"], atol=1e-12)
    for k in ("theta1_deg", "theta2_deg"):
        assert np.max(np.abs(mb[k] - ref[k])) < AGREE_DEG, k
    assert mb["max_violation"] < 1e-9
    # not a vacuous agreement: the swing is large and hoisting changes it by degrees
    assert np.max(np.abs(mb["theta2_deg"])) > 20.0
    fixed = MultibodyCrane(crane, servo_tau_s=0.0).simulate_profile(TROLLEY, 20.0, 0.01, theta0_deg=(0.0, 0.0))
    assert np.max(np.abs(fixed["theta1_deg"] - mb["theta1_deg"])) > 1.0


def test_the_hoisting_terms_matter(bay_runs):
    """Without the L' and L'' terms (L(t) only in M and K) the reference misses the multibody run
    by far more than the agreement above: the comparison sees the -2 L' theta' / L term."""
    crane, mb, ref = bay_runs
    t = mb["t"][mb["t"] <= 9.0]

    def frozen(s):
        return float(HOIST.length_m(s)), 0.0, 0.0

    knots = sorted(set([0.0, 9.0] + [float(k) for k in np.union1d(TROLLEY.times_s, HOIST.times_s) if k < 9.0]))
    y = np.zeros(4)
    out = [y]
    for a, b in zip(knots[:-1], knots[1:]):
        acc = float(TROLLEY.acceleration(0.5 * (a + b)))
        sel = t[(t > a) & (t <= b)]
        sol = solve_ivp(minimal_rhs(crane, lambda s, acc=acc: acc, frozen), (a, b), y, method="DOP853",
                        rtol=1e-11, atol=1e-12, t_eval=np.union1d(sel, [b]))
        out += list(sol.y.T[:len(sel)])
        y = sol.y[:, -1]
    theta1 = np.degrees(np.array(out)[:, 0])
    assert np.max(np.abs(theta1 - mb["theta1_deg"][:t.size])) > 0.1


def test_hoisting_a_cable_agrees_with_the_variable_length_equations():
    crane = preset("hydraulic").replace(envelope=Envelope(0.5, 4.0))
    trolley = trapezoid_profile(0.4, 0.5, 3.0)
    hoist = hoist_profile(1.2, [(0.5, 2.3, 0.6, 0.8), (7.0, -2.0, 0.6, 0.8)])
    mb = MultibodyCrane(crane, servo_tau_s=0.0).simulate_profile(trolley, 12.0, 0.01, theta0_deg=(3.0, -2.0),
                                                                 length=hoist)
    ref = simulate_minimal(crane, mb["t"], theta0_deg=(3.0, -2.0), profile=trolley, length=hoist)
    for k in ("theta1_deg", "theta2_deg"):
        assert np.max(np.abs(mb[k] - ref[k])) < AGREE_DEG, k
    assert np.max(np.abs(mb["length_m"] - ref["length_m"])) < 1e-12


def test_a_constant_length_is_todays_model_exactly():
    for name in ("bay", "hydraulic"):
        crane = preset(name)
        for tau in (0.0, None):
            plain = MultibodyCrane(crane, servo_tau_s=tau).simulate_profile(TROLLEY, 6.0, 0.01, theta0_deg=(4.0, -2.0))
            held = MultibodyCrane(crane, servo_tau_s=tau).simulate_profile(
                TROLLEY, 6.0, 0.01, theta0_deg=(4.0, -2.0), length=crane.link1.length_m)
            for k in ("t", "x", "v", "theta1_deg", "theta2_deg", "violation"):
                assert np.array_equal(plain[k], held[k]), (name, tau, k)
    a, b = MultibodyCrane(preset("bay")), MultibodyCrane(preset("bay"))
    a.reset(3.0, 1.0)
    b.reset(3.0, 1.0)
    for k in range(200):
        v = 0.3 if k < 80 else 0.0
        a.step(v, 0.005)
        b.step(v, 0.005, hoist_rate_mps=0.0)
        assert np.array_equal(a.theta_deg, b.theta_deg)


def test_held_at_another_length_is_the_configured_crane():
    crane = preset("bay")
    hoisted = MultibodyCrane(crane, servo_tau_s=0.0)
    hoisted.reset(2.0, -1.0, length_m=8.5)
    r = hoisted.simulate_profile(TROLLEY, 8.0, 0.01, length=8.5)
    fixed = MultibodyCrane(configure(crane, 8.5), servo_tau_s=0.0).simulate_profile(TROLLEY, 8.0, 0.01,
                                                                                      theta0_deg=(2.0, -1.0))
    for k in ("theta1_deg", "theta2_deg"):
        assert np.max(np.abs(r[k] - fixed[k])) < 1e-9
    assert hoisted.length_m == 8.5


@pytest.mark.parametrize("tau_s", [0.0, 0.1])
def test_per_tick_hoisting_is_the_sampled_length_profile(tau_s):
    """step(v, dt, hoist_rate) per 5 ms tick (what the HIL drives) = one run with the same
    per-tick speeds as a LengthProfile (an ideal servo, and a lagging one: then only the
    hoist's speed jumps are projected)."""
    crane = configure(preset("bay"), 3.0, "beam-2t")
    n = 600
    tick = 0.005
    v = np.where(np.arange(n) < 300, 0.3, 0.0)
    rate = np.where((np.arange(n) > 50) & (np.arange(n) < 450), 0.4, 0.0)
    sim = MultibodyCrane(crane, servo_tau_s=tau_s)
    sim.reset(0.0, 0.0)
    th = np.empty((n, 2))
    for k in range(n):
        sim.step(v[k], tick, hoist_rate_mps=rate[k])
        th[k] = sim.theta_deg
    assert sim.length_m == pytest.approx(3.0 + 0.4 * 399 * tick, abs=1e-12)
    lp = LengthProfile(3.0, sampled_profile(rate, tick))
    r = MultibodyCrane(crane, servo_tau_s=tau_s).simulate_profile(sampled_profile(v, tick), n * tick, tick,
                                                                theta0_deg=(0.0, 0.0), length=lp)
    assert np.max(np.abs(r["theta1_deg"][1:] - th[:, 0])) < 1e-9
    assert np.max(np.abs(r["theta2_deg"][1:] - th[:, 1])) < 1e-9


def test_a_smooth_callable_length_follows_its_samples():
    crane = configure(preset("bay"), 4.0, "crate-1t")

    def length(t):
        t = np.asarray(t, float)
        return 4.0 + 2.0 * np.sin(0.5 * t) ** 2, np.sin(1.0 * t), np.cos(1.0 * t)

    mb = MultibodyCrane(crane, servo_tau_s=0.0).simulate_profile(TROLLEY, 10.0, 0.005, theta0_deg=(0.0, 0.0),
                                                                 length=length)
    ref = simulate_minimal(crane, mb["t"], profile=TROLLEY, length=length)
    np.testing.assert_allclose(mb["length_m"], ref["length_m"], atol=1e-5)
    assert np.max(np.abs(mb["theta1_deg"] - ref["theta1_deg"])) < 1e-3


def test_the_variable_length_pendulum_is_the_bessel_closed_form():
    """m2 -> 0 and the hook at its pin: a single pendulum lengthening at constant speed v,
    th'' + 2 (L'/L) th' + (g/L) th = 0, L = L0 + v t, is z^-1 (A J1(z) + B Y1(z)), z = 2 sqrt(g L) / v."""
    g, l0, v, th0 = 9.81, 2.0, 0.5, 1e-3
    crane = Crane(link1=Link(l0, l0, 1000.0, 0.0, name="link1"), link2=Link(0.5, 0.5, 1e-6, 0.0, name="link2"))
    lp = LengthProfile(l0, Profile(np.array([0.0]), np.array([v]), np.array([0.0])))
    t = np.linspace(0.0, 12.0, 121)
    r = simulate_minimal(crane, t, theta0_deg=(np.degrees(th0), np.degrees(th0)), length=lp)
    z = 2 * np.sqrt(g * (l0 + v * t)) / v
    z0 = z[0]
    m = np.array([[jv(1, z0) / z0, yv(1, z0) / z0],
                  [-jv(1, z0) / z0 ** 2 + jvp(1, z0) / z0, -yv(1, z0) / z0 ** 2 + yvp(1, z0) / z0]])
    a, b = np.linalg.solve(m, [th0, 0.0])
    closed = (a * jv(1, z) + b * yv(1, z)) / z
    assert np.max(np.abs(np.radians(r["theta1_deg"]) - closed)) < 1e-6 * th0
    assert abs(closed[-1]) < 0.2 * th0          # lengthening damps the swing: not a constant


def test_hoisting_stays_in_the_envelope_and_needs_a_crane():
    crane = preset("bay")
    sim = MultibodyCrane(crane)
    with pytest.raises(ValueError, match=r"hoisted length must stay within \[1, 10\] m"):
        sim.simulate_profile(TROLLEY, 20.0, 0.01, length=hoist_profile(5.5, [(0.0, 5.0, 1.0, 0.5)]))
    with pytest.raises(ValueError, match="hoisted length must stay within"):
        sim.reset(length_m=0.5)
    sim.reset(length_m=9.99)
    with pytest.raises(ValueError, match="hoisted length must stay within"):
        sim.step(0.0, 0.1, hoist_rate_mps=1.0)
    with pytest.raises(ValueError, match="the length profile starts at 5.5 m but the crane's hoisted length is 9.99 m"):
        sim.simulate_profile(TROLLEY, 5.0, 0.01, length=5.5)
    general = MultibodyCrane(sim.system)
    with pytest.raises(ValueError, match="hoisting needs a crane"):
        general.step(0.0, 0.005, hoist_rate_mps=0.1)
    # without an envelope: down to the hook's distance to its pin (hydraulic: a cable, any length)
    assert MultibodyCrane(preset("fmi")).length_range_m() == (pytest.approx(0.0825), 1000.0)


def test_plant_simulate_hoists(tmp_path, capsys):
    from plant.cli import main
    out = tmp_path / "h.csv"
    assert main(["simulate", "--preset", "bay", "--hoist", "2:8", "--hoist-speed", "1", "--hoist-accel", "0.5",
                 "--servo-tau", "0", "--t-end", "10", "--dt", "0.05", "-o", str(out)]) == 0
    capsys.readouterr()
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data.dtype.names == ("t_s", "x_m", "v_mps", "theta1_deg", "theta2_deg", "length_m")
    lp = hoist_profile(2.0, [(0.0, 6.0, 1.0, 0.5)])
    ref = MultibodyCrane(preset("bay"), servo_tau_s=0.0).simulate_profile(
        trapezoid_profile(0.8, 1.0, 0.25), 10.0, 0.05, theta0_deg=(0.0, 0.0), length=lp)
    np.testing.assert_allclose(data["length_m"], ref["length_m"], rtol=1e-8)
    np.testing.assert_allclose(data["theta2_deg"], ref["theta2_deg"], rtol=1e-8, atol=1e-8)
    for argv, needle in ((["--hoist", "2-8"], "--hoist must be FROM_M:TO_M"),
                         (["--hoist", "2:18"], "--hoist: the hoisted length must stay within [1, 10] m"),
                         (["--hoist", "2:8", "--hoist-speed", "0"], "--hoist-speed must be positive")):
        assert main(["simulate", "--preset", "bay", "--t-end", "1", *argv]) == 2
        assert needle in capsys.readouterr().err


def test_a_hoist_left_moving_by_step_stops_at_the_next_run():
    # a lagging servo: only the hoist's stop can make the run project the velocities
    sim = MultibodyCrane(configure(preset("bay"), 4.0, "empty"), servo_tau_s=0.1)
    sim.reset(0.0, 0.0)
    for _ in range(100):
        sim.step(0.2, 0.005, hoist_rate_mps=0.5)
    assert sim.length_m == pytest.approx(4.25, abs=1e-12)
    r = sim.simulate_profile(trapezoid_profile(0.5, 0.5, 0.0), 0.01, 0.01)
    assert "length_m" not in r and sim.length_m == pytest.approx(4.25, abs=1e-12)
    # 10 ms later the constraint velocity is zero: the stop was projected (Baumgarte alone would
    # leave most of the 0.5 m/s mismatch after 10 ms)
    phi, phid = sim.system.constraints(sim.y, (sim.length_m - 4.0, 0.0, 0.0))
    assert np.max(np.abs(phid)) < 1e-9 and r["max_violation"] < 1e-9


# ------------------------------------------------------------------------------ length profiles

def test_hoist_profile_moves_trapezoids_and_triangles_exactly():
    p = hoist_profile(2.0, [(1.0, 6.0, 1.0, 0.5), (11.0, -5.0, 1.0, 0.5)])
    # 6 m at 1 m/s, 0.5 m/s^2: 2 s up, 4 s cruise, 2 s down; L'' piecewise constant
    assert p.times_s.tolist() == [0.0, 1.0, 3.0, 7.0, 9.0, 11.0, 13.0, 16.0, 18.0]
    t = np.array([1.0, 2.0, 3.0, 5.0, 9.0, 12.0, 18.0, 30.0])
    np.testing.assert_allclose(p.length_m(t), [2.0, 2.25, 3.0, 5.0, 8.0, 8.0 - 0.25, 3.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(p.rate_mps(t), [0.0, 0.5, 1.0, 1.0, 0.0, -0.5, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(p.accel_mps2(np.array([2.0, 5.0, 8.0, 12.0])), [0.5, 0.0, -0.5, -0.5])
    tri = hoist_profile(5.0, [(0.0, -0.5, 1.0, 0.5)])        # too short for 1 m/s: peak 0.5 m/s
    assert float(np.max(np.abs(tri.rate_mps(np.linspace(0, 3, 301))))) == pytest.approx(0.5, abs=1e-9)
    assert float(tri.length_m(10.0)) == pytest.approx(4.5, abs=1e-12)
    assert tri.extrema_m(10.0) == (pytest.approx(4.5), 5.0)
    for bad in ([(0.0, 1.0, 0.0, 0.5)], [(-1.0, 1.0, 1.0, 0.5)], [(0.0, 0.0, 1.0, 0.5)],
                [(0.0, float("inf"), 1.0, 0.5)]):
        with pytest.raises(ValueError, match="hoist move"):
            hoist_profile(2.0, bad)


def test_length_profile_extrema_see_turning_points_inside_segments():
    # speed 1 m/s falling at 0.5 m/s^2 over [0, 5): L rises to 4 m at t = 2, falls to 1.75 m
    p = LengthProfile(3.0, Profile(np.array([0.0, 5.0]), np.array([1.0, -1.5]), np.array([-0.5, 0.0])))
    assert p.extrema_m(5.0) == (pytest.approx(1.75, abs=1e-12), pytest.approx(4.0, abs=1e-12))
    assert p.extrema_m(1.0) == (3.0, pytest.approx(3.75, abs=1e-12))


def test_length_profile_inputs_are_checked():
    zero = Profile(np.zeros(1), np.zeros(1), np.zeros(1))
    with pytest.raises(ValueError, match="length0_m must be positive"):
        LengthProfile(0.0, zero)
    with pytest.raises(ValueError, match="rate must be a Profile"):
        LengthProfile(1.0, [0.0])
    with pytest.raises(ValueError, match="a length profile must be a LengthProfile or a length in m"):
        MultibodyCrane(preset("bay")).simulate_profile(TROLLEY, 1.0, 0.1, length="long")
    with pytest.raises(ValueError, match="finite lengths"):
        LengthProfile.from_callable(lambda t: (np.nan * t, 0.0 * t), 1.0, 0.1)
    with pytest.raises(ValueError, match="t_end_s and dt_s must be positive"):
        LengthProfile.from_callable(lambda t: (t, t), 0.0, 0.1)
    assert LengthProfile(2.0, zero).is_constant and not HOIST.is_constant


def test_envelope_objects_check_their_parts():
    from plant import Load
    empty = Load("e", 1.0, 0.5, 1.0, 0.1)
    with pytest.raises(ValueError, match="envelope loads must be Load objects"):
        Envelope(1.0, 2.0, ("e",))
    with pytest.raises(ValueError, match="envelope must be an Envelope"):
        preset("bay").replace(envelope=(1.0, 10.0))
    env = Envelope(1, 2, [empty])
    assert env.loads == (empty,) and env.length_min_m == 1.0 and isinstance(env.length_min_m, float)
    assert env.contains(1.0) and env.contains(2.0) and not env.contains(2.0000001)
    assert not empty.changes_hook and Load("h", 1.0, 0.5, 1.0, 0.1, link1_inertia_kgm2=1.0).changes_hook
    with pytest.raises(ValueError, match="no load 'x' in the envelope \\(loads: none\\)"):
        Envelope(1.0, 2.0).load("x")
