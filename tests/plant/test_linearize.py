"""plant/linearize.py against closed forms of single pendulums (small, fast systems).

Compound pendulum (mass m, inertia J about the centre, pin at distance d): w0^2 = m g d / Jp with
Jp = J + m d^2, damping ratio zeta = b / (2 Jp w0) for a viscous pin torque -b w.  A bob hanging on
a distance joint (a rope of length L) to its centre: w0^2 = g / L, and the bob's rotation is free
(zero stiffness, a zero eigenvalue pair, which is no oscillation).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plant.linearize import linearize
from plant.multibody import Body, Joint, MultibodySystem

M, J, D = 0.5, 0.01, 0.3
JP = J + M * D * D


def compound(b: float = 0.0, g: float = 9.81, x: float = 0.0) -> MultibodySystem:
    return MultibodySystem([Body("bob", M, J, x, -D, -math.pi / 2)],
                           [Joint("pin", "revolute", "bob", "ground", point_i=(-D, 0.0), point_j=(x, 0.0),
                                  damping=b)], g_mps2=g, angle_outputs=[("body", "bob")])


def test_compound_pendulum_frequency_and_damping_ratio():
    b = 0.002
    w0 = math.sqrt(M * 9.81 * D / JP)
    lin = linearize(compound(b))
    np.testing.assert_allclose(lin.frequencies_hz, [w0 / (2 * math.pi)], rtol=1e-8)
    np.testing.assert_allclose(lin.damping_ratios, [b / (2 * JP * w0)], rtol=1e-6)
    assert lin.A.shape == (2, 2) and lin.basis.shape == (3, 1)
    s = compound(b)
    np.testing.assert_allclose(s.jacobian(s.c0) @ lin.basis, 0.0, atol=1e-12)   # N spans null(D)
    assert np.linalg.norm(lin.basis) == pytest.approx(1.0, rel=1e-12)
    # one angle output: no Theta2/Theta1 ratio
    assert lin.mode_ratios.shape == (1,) and np.isnan(lin.mode_ratios[0])


def test_slow_pendulum_reports_one_mode():
    # w0 below 1 rad/s (weak gravity): still exactly one mode, the eigenvalue with positive imaginary part
    g = 0.2
    w0 = math.sqrt(M * g * D / JP)
    assert w0 < 1.0
    np.testing.assert_allclose(linearize(compound(g=g)).frequencies_hz, [w0 / (2 * math.pi)], rtol=1e-7)


def test_overdamped_pendulum_has_no_oscillatory_mode():
    # zeta = 2 by the closed form: two real eigenvalues, no complex pair, so no frequency reported
    w0 = math.sqrt(M * 9.81 * D / JP)
    lin = linearize(compound(b=4.0 * JP * w0))
    assert lin.frequencies_hz.size == 0 and lin.damping_ratios.size == 0
    lam = np.linalg.eigvals(lin.A)
    np.testing.assert_allclose(np.sort(lam.real), np.sort([-w0 * (2 + math.sqrt(3)), -w0 * (2 - math.sqrt(3))]),
                               rtol=1e-6)


def test_bob_on_a_rope_swings_at_sqrt_g_over_l():
    # one constraint row (nc = 1); the free rotation of the bob is not a mode
    L = 0.8
    s = MultibodySystem([Body("bob", 0.7, 0.02, 0.0, -L, 0.0)], [Joint("rope", "distance", "ground", "bob", length_m=L)])
    lin = linearize(s)
    np.testing.assert_allclose(lin.frequencies_hz, [math.sqrt(9.81 / L) / (2 * math.pi)], rtol=1e-8)
    assert lin.basis.shape == (3, 2) and lin.A.shape == (4, 4)


def test_linearized_model_is_immutable():
    lin = linearize(compound())
    with pytest.raises(dataclasses.FrozenInstanceError):
        lin.A = np.eye(2)
