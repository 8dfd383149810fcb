"""A state that broke down (NaN) must be reported, not read as a satisfied constraint.

Reference: the stated behaviour of MultibodyCrane.step ("NaN (singular constraint Jacobian) or a
blow-up" raises RuntimeError) and of the kernel's solve (a singular D M^-1 D^T gives NaN).
"""
import math

import numpy as np
import pytest

from plant._kernel import _accel_only
from plant.multibody import Body, Joint, MultibodyCrane, MultibodySystem


def test_singular_constraints_give_nan_and_a_runtime_error():
    # a distance joint whose two points coincide has a zero Jacobian row: D M^-1 D^T is singular
    s = MultibodySystem([Body("bob", 1.0, 0.1, 0.0, -1.0, 0.0)],
                        [Joint("rope", "distance", "ground", "bob", length_m=1.0)])
    y = s.state(np.zeros(3))
    out = np.zeros_like(y)
    _accel_only(y, s.bpar, s.jint, s.jpar, MultibodyCrane(s).fpar, s.minv, s.nc, out)
    assert np.all(np.isnan(out))
    sim = MultibodyCrane(s, servo_tau_s=0.1)
    sim.y[:3] = 0.0
    with pytest.raises(RuntimeError, match="multibody simulation failed"):
        sim.step(0.0, 0.01)
    # the state that broke down is NaN, and its violation must read NaN, not 0 (max |Phi| ignoring NaN)
    assert np.all(np.isnan(sim.y)) and math.isnan(sim.constraint_violation)
