"""Trolley profiles: the closed forms of trapezoids, triangles and held samples, the servo's
step and ramp responses, the segment boundaries, and every refused input.

References (independent of ``plant.profiles``): a trapezoid's kinematics by hand (travel =
v^2 / (2 a) + v t_cruise + v^2 / (2 d), i.e. v (T - t_acc) for equal ramps); a held sample stream
travels sum(v) dt; the first-order lag's step response V (1 - e^{-t/tau}) and ramp response
a (t - tau + tau e^{-t/tau}); a numerical integration (scipy solve_ivp) of tau v' = u - v.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant.profiles import PAPER_TRAPEZOID, Profile, ServoModel, sampled_profile, trapezoid_profile


def test_trapezoid_kinematics_by_hand():
    # 0.5 m/s^2 up to 1 m/s (2 s), 1.5 s cruise, 2 m/s^2 down (0.5 s): travel 1 + 1.5 + 0.25 m
    p = trapezoid_profile(0.5, 1.0, 1.5, decel_mps2=2.0)
    assert p.times_s.tolist() == [0.0, 2.0, 3.5, 4.0]
    assert p.end_time_s == 4.0
    t = np.array([0.0, 1.0, 2.0, 3.0, 3.75, 4.0, 9.0])
    np.testing.assert_allclose(p.velocity(t), [0.0, 0.5, 1.0, 1.0, 0.5, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(p.acceleration(t), [0.5, 0.5, 0.0, 0.0, -2.0, 0.0, 0.0])
    # ramp: a t^2 / 2; cruise: 1 m + 1 m/s (t - 2 s); braking: 2.5 m + v s - d s^2 / 2
    x_hand = [0.0, 0.25, 1.0, 2.0, 2.5 + 1.0 * 0.25 - 0.5 * 2.0 * 0.25 ** 2, 2.75, 2.75]
    np.testing.assert_allclose(p.position(t), x_hand, atol=1e-15)


def test_equal_ramps_travel_v_times_t_minus_t_acc():
    for a, v, cruise in [(0.8, 1.0, 0.25), (0.3, 0.6, 2.0), (2.0, 0.5, 0.0)]:
        p = trapezoid_profile(a, v, cruise)
        assert p.end_time_s == pytest.approx(2 * v / a + cruise, abs=1e-15)
        assert p.position(p.end_time_s + 5.0) == pytest.approx(v * (p.end_time_s - v / a), rel=1e-14)


def test_no_cruise_is_a_triangle():
    p = trapezoid_profile(0.5, 1.0, 0.0, decel_mps2=1.0)
    assert p.times_s.tolist() == [0.0, 2.0, 3.0]
    assert p.v0_mps.tolist() == [0.0, 1.0, 0.0] and p.accel_mps2.tolist() == [0.5, -1.0, 0.0]
    assert p.velocity(2.0) == 1.0 and p.velocity(2.5) == 0.5
    assert p.position(10.0) == pytest.approx(1.5, abs=1e-15)   # area of the triangle: 3 s x 1 m/s / 2


def test_paper_trapezoid_is_the_reference_manoeuvre():
    # errata "A reference manoeuvre": 0.8 m/s^2 to 1 m/s (1.25 s), 0.25 s cruise, 1.5 m of travel
    assert PAPER_TRAPEZOID.times_s.tolist() == [0.0, 1.25, 1.5, 2.75]
    assert PAPER_TRAPEZOID.end_time_s == 2.75
    assert PAPER_TRAPEZOID.position(1.25) == pytest.approx(0.625, abs=1e-15)
    assert PAPER_TRAPEZOID.position(1.5) == pytest.approx(0.875, abs=1e-15)


def test_position_is_the_integral_of_velocity_everywhere():
    # a numerical integral (trapezoid rule on a fine grid) of the velocity at every time, for a
    # profile with jumps (held samples) and ramps (an asymmetric trapezoid shaped by two impulses)
    profiles = [sampled_profile([0.3, -0.1, 0.4, 0.0, 0.2], 0.1),
                trapezoid_profile(0.6, 0.9, 0.4, decel_mps2=1.5).shaped([0.3, 0.7], [0.0, 0.37])]
    tt = np.linspace(0.0, 5.0, 500001)
    for p in profiles:
        v = p.velocity(tt)
        x_num = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2 * np.diff(tt))])
        np.testing.assert_allclose(p.position(tt), x_num, atol=2e-6)


def test_right_continuous_at_segment_starts_and_zero_before_start():
    p = sampled_profile([0.3, -0.1], 0.5)
    assert p.velocity(0.0) == 0.3 and p.velocity(0.5) == -0.1 and p.velocity(1.0) == 0.0
    assert p.velocity(-1e-9) == 0.0 and p.position(-1.0) == 0.0 and p.acceleration(-1e-9) == 0.0
    assert p.position(1.0) == pytest.approx(0.1, abs=1e-16) and p.position(0.25) == pytest.approx(0.075)
    # acceleration at t = 0 belongs to the first segment
    assert PAPER_TRAPEZOID.acceleration(0.0) == 0.8 and PAPER_TRAPEZOID.acceleration(1.25) == 0.0
    assert PAPER_TRAPEZOID.acceleration(2.75) == 0.0 and PAPER_TRAPEZOID.acceleration(1.5) == -0.8


def test_sampled_profile_holds_each_sample_then_stops():
    v = np.array([0.1, 0.25, -0.05, 0.4])
    p = sampled_profile(v, 0.02)
    np.testing.assert_allclose(p.times_s, [0.0, 0.02, 0.04, 0.06, 0.08], atol=1e-17)
    assert p.v0_mps.tolist() == [0.1, 0.25, -0.05, 0.4, 0.0] and not p.accel_mps2.any()
    np.testing.assert_allclose(p.velocity([0.01, 0.03, 0.05, 0.07, 0.09]), [0.1, 0.25, -0.05, 0.4, 0.0])
    assert p.position(1.0) == pytest.approx(v.sum() * 0.02, abs=1e-16)
    assert p.end_time_s == pytest.approx(0.08)


def test_shaping_a_sample_stream_ends_at_rest_despite_rounding():
    # 0.01 + 0.1 - 0.1 rounds below 0.01: the last segment must still be the stopped command
    p = sampled_profile([0.2], 0.01).shaped([0.5, 0.5], [0.0, 0.1])
    assert p.velocity(0.2) == 0.0 and p.accel_mps2[-1] == 0.0
    np.testing.assert_allclose(p.velocity([0.005, 0.05, 0.105, 0.111]), [0.1, 0.0, 0.1, 0.0], atol=1e-15)
    assert p.position(1.0) == pytest.approx(0.002, abs=1e-15)


def test_one_impulse_of_one_leaves_the_profile_unchanged():
    p = PAPER_TRAPEZOID.shaped([1.0], [0.0])
    np.testing.assert_allclose(p.times_s, PAPER_TRAPEZOID.times_s)
    t = np.linspace(0, 4, 81)
    np.testing.assert_allclose(p.velocity(t), PAPER_TRAPEZOID.velocity(t), atol=1e-15)
    np.testing.assert_allclose(p.acceleration(t), PAPER_TRAPEZOID.acceleration(t), atol=1e-15)


@pytest.mark.parametrize("args, msg", [
    (([[0.0, 1.0]], [[0.0, 0.0]], [[0.0, 0.0]]), "1-D arrays of the same length"),
    (([], [], []), "1-D arrays of the same length"),
    (([0.0, 1.0], [0.0], [0.0, 0.0]), "1-D arrays of the same length"),
    (([0.0, 1.0], [0.0, 0.0], [0.0]), "1-D arrays of the same length"),
    (([0.0, np.nan], [0.0, 0.0], [0.0, 0.0]), "finite"),
    (([0.0, 1.0], [0.0, np.inf], [0.0, 0.0]), "finite"),
    (([0.0, 1.0], [0.0, 0.0], [np.nan, 0.0]), "finite"),
    (([0.1, 1.0], [0.0, 0.0], [0.0, 0.0]), "start at 0"),
    (([0.0, 1.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), "increase strictly"),
    (([0.0, 1.0, 0.5], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), "increase strictly"),
    (([0.0, 1.0], [0.0, 0.0], [1.0, 0.5]), "last segment must be 0"),
])
def test_bad_profiles_are_refused(args, msg):
    with pytest.raises(ValueError, match=msg):
        Profile(*(np.array(a, float) for a in args))


def test_profile_stores_float_arrays():
    p = Profile([0, 1], [0, 2], [1, 0])
    assert all(isinstance(a, np.ndarray) and a.dtype == float for a in (p.times_s, p.v0_mps, p.accel_mps2))
    assert p.velocity(0.5) == 0.5


@pytest.mark.parametrize("amps, times, msg", [
    ([[0.5, 0.5]], [[0.0, 0.1]], "1-D arrays of the same length"),
    ([], [], "1-D arrays of the same length"),
    ([0.5, 0.5], [0.0], "1-D arrays of the same length"),
    ([0.5, 0.5], [0.1, 0.2], "start at 0"),
    ([0.5, 0.5], [0.0, 0.0], "increase strictly"),
    ([0.3, 0.3, 0.4], [0.0, 0.2, 0.1], "increase strictly"),
    ([0.5, np.nan], [0.0, 0.1], "amplitudes must be finite"),
    ([np.inf, 0.5], [0.0, 0.1], "amplitudes must be finite"),
])
def test_bad_shapers_are_refused(amps, times, msg):
    with pytest.raises(ValueError, match=msg):
        PAPER_TRAPEZOID.shaped(amps, times)


@pytest.mark.parametrize("kw, msg", [
    ({"accel_mps2": 0.0}, "accel_mps2 must be positive"),
    ({"accel_mps2": np.nan}, "accel_mps2 must be positive"),
    ({"top_speed_mps": 0.0}, "top_speed_mps must be positive"),
    ({"top_speed_mps": np.inf}, "top_speed_mps must be positive"),
    ({"cruise_s": -1e-12}, "cruise_s must not be negative"),
    ({"cruise_s": np.nan}, "cruise_s must not be negative"),
    ({"decel_mps2": 0.0}, "decel_mps2 must be positive"),
    ({"decel_mps2": -1.0}, "decel_mps2 must be positive"),
    ({"decel_mps2": np.inf}, "decel_mps2 must be positive"),
])
def test_bad_trapezoids_name_the_parameter(kw, msg):
    args = dict(accel_mps2=0.8, top_speed_mps=1.0, cruise_s=0.25)
    args.update(kw)
    with pytest.raises(ValueError, match=msg):
        trapezoid_profile(**args)


@pytest.mark.parametrize("v, dt, msg", [
    ([[0.1, 0.2]], 0.01, "non-empty 1-D"),
    ([], 0.01, "non-empty 1-D"),
    ([0.1], 0.0, "dt_s must be positive"),
    ([0.1], -0.01, "dt_s must be positive"),
    ([0.1], np.nan, "dt_s must be positive"),
])
def test_bad_sample_streams_are_refused(v, dt, msg):
    with pytest.raises(ValueError, match=msg):
        sampled_profile(v, dt)


# ----------------------------------------------------------------------------- servo


def test_servo_step_response_is_one_minus_exponential():
    tau, V = 0.2, 0.6
    p = sampled_profile(np.full(10, V), 0.5)            # a step of V for 5 s, then 0
    t = np.array([0.0, 0.1, 0.2, 1.0, 4.9])
    np.testing.assert_allclose(ServoModel(tau).velocity(p, t), V * (1 - np.exp(-t / tau)), rtol=1e-12, atol=1e-15)
    # after the command drops to 0 at 5 s the output decays from its value then
    v5 = V * (1 - np.exp(-5.0 / tau))
    np.testing.assert_allclose(ServoModel(tau).velocity(p, 5.3), v5 * np.exp(-0.3 / tau), rtol=1e-12)


def test_servo_ramp_response_lags_by_tau():
    tau, a = 0.1, 0.8
    t = np.array([0.05, 0.3, 1.0, 1.25])
    hand = a * (t - tau + tau * np.exp(-t / tau))
    np.testing.assert_allclose(ServoModel(tau).velocity(PAPER_TRAPEZOID, t), hand, rtol=1e-12)


def test_servo_matches_numerical_integration_over_ramps_and_jumps():
    tau = 0.07
    prof = trapezoid_profile(0.5, 0.4, 0.3, decel_mps2=1.0).shaped([0.4, 0.6], [0.0, 0.23])
    t_eval = np.linspace(0.0, 3.0, 61)
    sol = solve_ivp(lambda t, v: (prof.velocity(t) - v) / tau, (0.0, 3.0), [0.0], t_eval=t_eval,
                    rtol=1e-10, atol=1e-12, max_step=0.01)
    np.testing.assert_allclose(ServoModel(tau).velocity(prof, t_eval), sol.y[0], atol=1e-7)


def test_servo_shapes_and_ideal_limit():
    s = ServoModel(0.1)
    assert s.velocity(PAPER_TRAPEZOID, -0.5) == 0.0
    assert np.shape(s.velocity(PAPER_TRAPEZOID, 0.5)) == ()
    assert s.velocity(PAPER_TRAPEZOID, np.ones((2, 3))).shape == (2, 3)
    ideal = ServoModel()
    assert ideal.tau_s == 0.0
    t = np.array([[0.5, 1.4], [2.0, 3.0]])
    np.testing.assert_array_equal(ideal.velocity(PAPER_TRAPEZOID, t), PAPER_TRAPEZOID.velocity(t))
    assert np.shape(ideal.velocity(PAPER_TRAPEZOID, 0.5)) == ()
    for bad in (-1e-12, np.nan, -np.inf):
        with pytest.raises(ValueError, match="tau_s must not be negative"):
            ServoModel(bad)


def test_profiles_and_servos_are_immutable():
    # frozen dataclasses: the shared PAPER_TRAPEZOID (and any profile handed to a simulator)
    # cannot be changed behind its users' backs
    import dataclasses
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER_TRAPEZOID.times_s = np.array([0.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        ServoModel(0.1).tau_s = 0.0


def test_nothing_moves_before_t_zero():
    t = np.array([-2.0, -1.0, -0.5, -1e-9])
    for p in (PAPER_TRAPEZOID, sampled_profile([0.3, 0.2], 0.5)):
        assert not p.velocity(t).any() and not p.acceleration(t).any() and not p.position(t).any()
        assert not ServoModel(0.1).velocity(p, t).any()


def test_shaping_a_slow_sample_stream_ends_at_rest():
    # samples held 1.5 s each: the command drops to 0 at 3 s, and so does its shaped version
    p = sampled_profile([0.3, 0.2], 1.5).shaped([0.5, 0.5], [0.0, 0.25])
    assert p.velocity(10.0) == 0.0 and p.position(10.0) == pytest.approx(0.75, abs=1e-15)
    np.testing.assert_allclose(p.velocity([0.1, 1.6, 1.8, 3.1, 3.3]), [0.15, 0.25, 0.2, 0.1, 0.0], atol=1e-15)
    # one impulse: the last knots are 1.5 s apart
    q = sampled_profile([0.3, 0.2], 1.5).shaped([1.0], [0.0])
    assert q.velocity(10.0) == 0.0 and q.position(10.0) == pytest.approx(0.75, abs=1e-15)
