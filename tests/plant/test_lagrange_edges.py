"""Lagrangian models: modal damping, gravity and mass scaling of the closed forms, the small-swing
ODE against the linear modal solution, and the refused inputs.

References (independent of ``plant.lagrange``): the damping matrix written here from the
Rayleigh function D = bA th1'^2 / 2 + bB (th2' - th1')^2 / 2 and the eigenvalues of the damped
state-space matrix (a second method for the damping ratios); the modal superposition
theta(t) = sum_i phi_i (c_i cos w_i t + s_i sin w_i t), and the step response to a trolley
acceleration -(a/g) sum_i p_i phi_i (1 - cos w_i t), both exact for the linear model and close
to the nonlinear ODE at a 0.05 deg swing; dimensional analysis (w ~ sqrt(g), M and K ~ m).
"""
import dataclasses

import numpy as np
import pytest
import scipy.linalg

from plant import Crane, Link, linear_modes, preset
from plant.lagrange import (cable_rod_frequencies_hz, cable_rod_mode_ratio, linear_matrices, minimal_rhs,
                            simulate_minimal, two_rod_frequencies_hz, two_rod_matrices, two_rod_mode_ratios)
from plant.profiles import Profile, sampled_profile


def damped_fmi(bA=3e-4, bB=1.5e-4):
    c = preset("fmi")
    return c.replace(link1=dataclasses.replace(c.link1, damping_nms=bA),
                     link2=dataclasses.replace(c.link2, damping_nms=bB))


def test_damping_matrix_is_the_rayleigh_function_of_the_joints():
    bA, bB = 3e-4, 1.5e-4
    _, C, _, _ = linear_matrices(damped_fmi(bA, bB))
    np.testing.assert_array_equal(C, [[bA + bB, -bB], [-bB, bB]])


def test_modal_damping_ratios_match_the_state_space_eigenvalues():
    for bA, bB in [(3e-4, 1.5e-4), (0.0, 2e-4), (4e-4, 0.0)]:
        crane = damped_fmi(bA, bB)
        M, _, K, _ = linear_matrices(crane)
        C = np.array([[bA + bB, -bB], [-bB, bB]])
        A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
        lam = np.linalg.eigvals(A)
        lam = lam[lam.imag > 0]
        lam = lam[np.argsort(np.abs(lam))]
        zeta_ss = -lam.real / np.abs(lam)
        m = linear_modes(crane)
        assert np.all(m.damping_ratios >= 0)
        np.testing.assert_allclose(m.damping_ratios, zeta_ss, rtol=2e-3, atol=1e-9)
        # |lambda| is the undamped frequency up to the modes' (small) damping coupling
        np.testing.assert_allclose(m.frequencies_hz, np.abs(lam) / (2 * np.pi), rtol=1e-4)


def test_modes_to_dict_is_json_ready():
    m = linear_modes(damped_fmi())
    d = m.to_dict()
    assert set(d) == {"frequencies_hz", "mode_ratios", "participation", "damping_ratios"}
    for key in d:
        assert isinstance(d[key], list) and d[key] == getattr(m, key).tolist()
    assert m.shapes[0].tolist() == [1.0, 1.0] and m.shapes[1].tolist() == m.mode_ratios.tolist()


def test_an_inverted_crane_is_refused():
    # g < 0 puts the links above the pins: no restoring moment (bypassing Crane's own check)
    c = preset("fmi")
    object.__setattr__(c, "g_mps2", -9.81)
    with pytest.raises(ValueError, match="non-positive stiffness"):
        linear_modes(c)
    # without gravity there is no restoring moment at all: zero stiffness is refused too
    object.__setattr__(c, "g_mps2", 0.0)
    with pytest.raises(ValueError, match="non-positive stiffness"):
        linear_modes(c)


def test_modes_are_immutable():
    import dataclasses
    with pytest.raises(dataclasses.FrozenInstanceError):
        linear_modes(preset("fmi")).frequencies_hz = np.zeros(2)


def test_closed_forms_scale_with_gravity_and_mass():
    f1, f2 = cable_rod_frequencies_hz(0.7, 0.3)
    g1, g2 = cable_rod_frequencies_hz(0.7, 0.3, g_mps2=4 * 9.81)
    assert (g1, g2) == pytest.approx((2 * f1, 2 * f2), rel=1e-13)
    np.testing.assert_allclose(cable_rod_mode_ratio(0.7, 0.3, g_mps2=1.62), cable_rod_mode_ratio(0.7, 0.3), rtol=1e-12)
    h1, h2 = two_rod_frequencies_hz(1.3, 0.6, 0.4)
    k1, k2 = two_rod_frequencies_hz(1.3, 0.6, 0.4, g_mps2=9.81 / 4)
    assert (k1, k2) == pytest.approx((h1 / 2, h2 / 2), rel=1e-13)
    np.testing.assert_allclose(two_rod_mode_ratios(1.3, 0.6, 0.4, g_mps2=1.62), two_rod_mode_ratios(1.3, 0.6, 0.4),
                               rtol=1e-12)
    M1, K1 = two_rod_matrices(1.3, 0.6, 0.4, mass_kg=1.0)
    M3, K3 = two_rod_matrices(1.3, 0.6, 0.4, g_mps2=2 * 9.81, mass_kg=3.0)
    np.testing.assert_allclose(M3, 3 * M1, rtol=1e-14)
    np.testing.assert_allclose(K3, 6 * K1, rtol=1e-14)


@pytest.mark.parametrize("args", [(0.0, 1.0, 0.5), (1.0, -1.0, 0.5), (1.0, 0.0, 0.5), (1.0, -0.5, 0.5),
                                  (1.0, 1.0, 0.0), ([1.0, -2.0], 1.0, 0.5)])
def test_two_rod_frequencies_need_positive_parameters(args):
    with pytest.raises(ValueError, match="alpha, mass_ratio and rod_length_m must be positive"):
        two_rod_frequencies_hz(*args)


def test_cable_rod_bad_entries_inside_arrays_are_found():
    with pytest.raises(ValueError, match="alpha must be positive"):
        cable_rod_frequencies_hz(np.array([0.5, 0.0]), 0.2)
    with pytest.raises(ValueError, match="rod_length_m must be positive"):
        cable_rod_frequencies_hz(0.5, np.array([0.3, -0.1]))


# ----------------------------------------------------------------------------- nonlinear ODE


def modal_free_vibration(crane, t, th0_deg, om0_dps):
    m = linear_modes(crane)
    phi, w = m.shapes, 2 * np.pi * m.frequencies_hz
    c = np.linalg.solve(phi, th0_deg)
    s = np.linalg.solve(phi, om0_dps) / w
    return phi @ (c[:, None] * np.cos(np.outer(w, t)) + s[:, None] * np.sin(np.outer(w, t)))


def test_small_free_swing_is_the_modal_superposition():
    crane = preset("fmi")
    t = np.linspace(0.0, 3.0, 31)
    th0, om0 = (0.05, -0.02), (0.1, 0.3)
    r = simulate_minimal(crane, t, th0, om0)
    ref = modal_free_vibration(crane, t, np.array(th0), np.array(om0))
    # nonlinear terms ~ theta^2 (1e-6) shift the phase by ~1e-4 of the swing over 3 s
    np.testing.assert_allclose(r["theta1_deg"], ref[0], atol=1e-5)
    np.testing.assert_allclose(r["theta2_deg"], ref[1], atol=1e-5)
    assert r["t"] is t or np.array_equal(r["t"], t)
    # angular velocities: the derivative of the same superposition
    h = 1e-6
    d_ref = (modal_free_vibration(crane, t + h, np.array(th0), np.array(om0))
             - modal_free_vibration(crane, t - h, np.array(th0), np.array(om0))) / (2 * h)
    np.testing.assert_allclose(r["omega1_dps"], d_ref[0], atol=2e-4)
    np.testing.assert_allclose(r["omega2_dps"], d_ref[1], atol=2e-4)
    assert (r["theta1_deg"][0], r["theta2_deg"][0], r["omega1_dps"][0], r["omega2_dps"][0]) == (0.05, -0.02, 0.1, 0.3)


def test_output_times_need_not_start_at_zero_nor_fall_on_knots():
    crane = preset("fmi")
    t = np.array([0.35, 0.8, 1.0, 2.2])
    r = simulate_minimal(crane, t, (0.04, 0.04))
    ref = modal_free_vibration(crane, t, np.array([0.04, 0.04]), np.zeros(2))
    np.testing.assert_allclose(r["theta1_deg"], ref[0], atol=2e-7)
    np.testing.assert_allclose(r["theta2_deg"], ref[1], atol=2e-7)


def test_small_acceleration_steps_follow_the_participation_formula():
    # piecewise constant trolley acceleration a_k (a held velocity ramp): the linear response is
    # the superposition of steps -(a/g) sum_i p_i phi_i (1 - cos w_i (t - t_k)), exact for the
    # linear model; 0.005 m/s^2 keeps the swing below 0.03 deg (nonlinear terms ~1e-7 relative)
    crane = preset("fmi")
    m = linear_modes(crane)
    phi, w, p, g = m.shapes, 2 * np.pi * m.frequencies_hz, m.participation, crane.g_mps2
    steps = [(0.0, 0.005), (0.45, -0.008), (1.3, 0.003)]        # (time, change of acceleration)
    prof = Profile(np.array([0.0, 0.45, 1.3, 5.0]), np.array([0.0, 0.00225, -0.004, 0.0]),
                   np.array([0.005, -0.003, 0.0, 0.0]))
    # output times on the knots, and off them (a segment's end is then not an output time)
    # and with a knot (0.45 s) between the last two output times
    for t in (np.array([0.2, 0.45, 0.7, 1.3, 1.9, 2.6]), np.array([0.1, 0.2, 0.7, 1.9, 2.6]), np.array([0.3, 1.0])):
        r = simulate_minimal(crane, t, profile=prof)         # t_out ends before the last knot
        ref = np.zeros((2, t.size))
        for tk, da in steps:
            dt = np.clip(t - tk, 0.0, None)
            ref += -(da / g) * np.degrees(phi @ (p[:, None] * (1 - np.cos(np.outer(w, dt)))))
        np.testing.assert_allclose(r["theta1_deg"], ref[0], atol=1e-7)
        np.testing.assert_allclose(r["theta2_deg"], ref[1], atol=1e-7)


def test_rest_stays_at_rest_and_a_held_sample_stream_is_used():
    crane = preset("fmi")
    t = np.linspace(0, 1, 11)
    r = simulate_minimal(crane, t)
    assert not np.any(r["theta1_deg"]) and not np.any(r["omega2_dps"])
    # a held velocity stream has zero acceleration inside its segments: no swing either
    r = simulate_minimal(crane, t, profile=sampled_profile([0.1, 0.3], 0.25))
    assert not np.any(r["theta1_deg"]) and not np.any(r["theta2_deg"])


@pytest.mark.parametrize("t", [np.zeros((2, 2)), np.array([]), np.array([0.0, 0.5, 0.5]),
                               np.array([0.0, 0.5, 0.2]), np.array([-0.1, 0.5])])
def test_output_times_must_be_increasing_and_not_negative(t):
    with pytest.raises(ValueError, match="non-empty increasing array of times >= 0"):
        simulate_minimal(preset("fmi"), t)


def test_rhs_at_rest_under_acceleration_is_the_mass_matrix_solve():
    # at rest (angles and rates 0) the accelerations are -M^-1 b a: the linear model's forcing
    crane = damped_fmi()
    M, _, _, b = linear_matrices(crane)
    rhs = minimal_rhs(crane, lambda t: 0.7)
    dy = rhs(0.0, np.zeros(4))
    np.testing.assert_allclose(dy[:2], [0.0, 0.0])
    np.testing.assert_allclose(dy[2:], -np.linalg.solve(M, b) * 0.7, rtol=1e-13)
    # rates only (no angle): joint damping torques -C q' through M^-1, plus the velocity terms
    # that vanish at d = 0 (sin d = 0)
    q_dot = np.array([0.2, -0.1])
    dy = minimal_rhs(crane, lambda t: 0.0)(0.0, np.r_[0.0, 0.0, q_dot])
    C = np.array([[3e-4 + 1.5e-4, -1.5e-4], [-1.5e-4, 1.5e-4]])
    np.testing.assert_allclose(dy[:2], q_dot)
    np.testing.assert_allclose(dy[2:], -np.linalg.solve(M, C @ q_dot), rtol=1e-12)


def test_rhs_velocity_terms_of_a_bent_crane():
    # th1 = -th2 = 0.3 rad, rates (1.5, -2.0), trolley braking at 0.4 m/s^2: the two Lagrange
    # equations of the module docstring, assembled here term by term and solved with a 2x2 solve
    crane = damped_fmi()
    l1, l2 = crane.link1, crane.link2
    a11 = l1.mass_kg * l1.com_m ** 2 + l1.inertia_kgm2 + l2.mass_kg * l1.length_m ** 2
    a12 = l2.mass_kg * l1.length_m * l2.com_m
    a22 = l2.mass_kg * l2.com_m ** 2 + l2.inertia_kgm2
    k1 = l1.mass_kg * l1.com_m + l2.mass_kg * l1.length_m
    k2 = l2.mass_kg * l2.com_m
    bA, bB, g, a = l1.damping_nms, l2.damping_nms, crane.g_mps2, -0.4
    th1, th2, w1, w2 = 0.3, -0.3, 1.5, -2.0
    d = th1 - th2
    M = np.array([[a11, a12 * np.cos(d)], [a12 * np.cos(d), a22]])
    f = np.array([-a12 * np.sin(d) * w2 ** 2 - k1 * (g * np.sin(th1) + a * np.cos(th1)) - bA * w1 + bB * (w2 - w1),
                  a12 * np.sin(d) * w1 ** 2 - k2 * (g * np.sin(th2) + a * np.cos(th2)) - bB * (w2 - w1)])
    dy = minimal_rhs(crane, lambda t: a)(0.0, np.array([th1, th2, w1, w2]))
    np.testing.assert_allclose(dy, np.r_[w1, w2, scipy.linalg.solve(M, f)], rtol=1e-12)


def test_link_mass_changes_the_modes_as_the_point_mass_closed_form():
    # unequal point masses m1, m2 on equal massless rods l: w^2 = (g/l) (1 + mu -+ sqrt(mu (1 + mu)))
    # with mu = m2 / m1 (the classical double pendulum)
    for m1, m2 in [(2.0, 1.0), (1.0, 3.0)]:
        length = 0.5
        crane = Crane(link1=Link(length, length, m1, 0.0, name="link1"), link2=Link(length, length, m2, 0.0, name="link2"))
        mu = m2 / m1
        w2 = 9.81 / length * (1 + mu + np.array([-1.0, 1.0]) * np.sqrt(mu * (1 + mu)))
        np.testing.assert_allclose((2 * np.pi * linear_modes(crane).frequencies_hz) ** 2, w2, rtol=1e-12)
