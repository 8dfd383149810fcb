"""plant/multibody.py's description classes: every bad input raises a ValueError naming the item
(the stated contract of MultibodySystem, system_from_dict, load_system and MultibodyCrane), and
the poses, angles and bookkeeping against hand computations.  No long simulation here."""
from __future__ import annotations

import math

import numpy as np
import pytest

from plant import Crane, Link
from plant.multibody import (Body, Joint, MultibodyCrane, MultibodySystem, crane_system, load_system,
                             system_from_dict)
from plant.profiles import Profile

ARM = [Body("cart", 1.0, 0.1), Body("arm", 0.5, 0.01, y_m=-0.5, phi_rad=-np.pi / 2)]
PIN = Joint("pin", "revolute", "cart", "arm", point_j=(-0.5, 0.0))
GUIDE = Joint("guide", "translational", "cart", "ground")
REST = Profile(np.array([0.0]), np.array([0.0]), np.array([0.0]))


@pytest.mark.parametrize("bodies, joints, match", [
    ([Body("a", 1.0, 0.1), Body("a", 1.0, 0.1)], [], "body names must be unique"),
    ([Body("ground", 1.0, 0.1)], [], "'ground' is reserved"),
    ([], [], "at least one body"),
    ([Body("a", 0.0, 0.1)], [], "body 'a': mass_kg must be positive, got 0.0"),
    ([Body("a", -1.0, 0.1)], [], "body 'a': mass_kg must be positive"),
    ([Body("a", math.nan, 0.1)], [], "body 'a': mass_kg must be positive, got nan"),
    ([Body("a", math.inf, 0.1)], [], "body 'a': mass_kg must be positive"),
    ([Body("a", 1.0, 0.0)], [], "body 'a': inertia_kgm2 must be positive"),
    ([Body("a", 1.0, math.nan)], [], "body 'a': inertia_kgm2 must be positive"),
    (ARM, [Joint("j", "ball", "cart")], r"joint 'j': unknown kind 'ball' \(one of revolute, translational, "
                                        r"distance, driver\)"),
    (ARM, [Joint("j", "revolute", "crt")], "joint 'j': body_i names a missing body 'crt'"),
    (ARM, [Joint("j", "revolute", "cart", "armm")], "joint 'j': body_j names a missing body 'armm'"),
    (ARM, [Joint("j", "revolute", "arm", "arm")], "joint 'j': joins body 'arm' to itself"),
    (ARM, [Joint("j", "revolute", "ground", "ground")], "joint 'j': joins body 'ground' to itself"),
    (ARM, [Joint("j", "revolute", "cart", damping=-0.1)], "joint 'j': damping must not be negative"),
    (ARM, [Joint("j", "revolute", "cart", damping=math.nan)], "joint 'j': damping must not be negative"),
    (ARM, [Joint("j", "translational", "ground", "cart")],
     "joint 'j': body_i must be a moving body for a translational joint"),
    (ARM, [Joint("j", "driver", "ground", "cart")], "joint 'j': body_i must be a moving body for a driver joint"),
    (ARM, [Joint("j", "translational", "cart", axis_i=(0.0, 0.0))], "joint 'j': axis_i must not be zero"),
    (ARM, [Joint("j", "distance", "arm", length_m=0.0)], "joint 'j': length_m must be positive"),
    (ARM, [Joint("j", "distance", "arm", length_m=-1.0)], "joint 'j': length_m must be positive"),
    (ARM, [Joint("j", "distance", "arm", length_m=math.nan)], "joint 'j': length_m must be positive"),
    (ARM, [Joint("j", "distance", "arm", length_m=1.0, damping=0.1)],
     "joint 'j': damping is not supported on a distance joint"),
    (ARM, [Joint("j", "driver", "cart", coordinate="z")], "joint 'j': coordinate must be x, y or phi"),
    (ARM, [Joint("d1", "driver", "cart"), Joint("d2", "driver", "arm")], "at most one driver joint"),
    (ARM, [GUIDE, PIN], None),
    (ARM, [GUIDE, Joint("d", "driver", "cart", coordinate="x"), Joint("d2", "driver", "cart", coordinate="y")],
     "at most one driver"),
    (ARM, [GUIDE, PIN, Joint("rope", "distance", "cart", "arm", point_j=(-0.5, 0.0), length_m=1.0)],
     "'rope' over-constrains"),
])
def test_bad_descriptions_raise_naming_the_item(bodies, joints, match):
    if match is None:                  # the valid control case builds
        assert MultibodySystem(bodies, joints).dof == 2
        return
    with pytest.raises(ValueError, match=match):
        MultibodySystem(bodies, joints)


def test_over_constraint_is_found_for_the_first_dependent_joint():
    # a second guide on the same cart repeats the first one's equations
    with pytest.raises(ValueError, match="'guide2' over-constrains"):
        MultibodySystem(ARM, [GUIDE, Joint("guide2", "translational", "cart", "ground"), PIN])
    with pytest.raises(ValueError, match="'pin2' over-constrains"):
        MultibodySystem(ARM, [GUIDE, PIN, Joint("pin2", "revolute", "arm", "cart", point_i=(-0.5, 0.0))])


def test_a_fully_determined_system_is_valid_but_has_no_modes():
    # revolute to ground + a driver on phi: 3 equations for 3 coordinates, dof 0 (not over-constrained)
    from plant.linearize import linearize
    s = MultibodySystem([Body("arm", 0.5, 0.01, y_m=-0.5, phi_rad=-np.pi / 2)],
                        [Joint("pin", "revolute", "arm", point_i=(-0.5, 0.0)),
                         Joint("d", "driver", "arm", coordinate="phi")])
    assert (s.n, s.nc, s.dof) == (3, 3, 0)
    with pytest.raises(ValueError, match="no degrees of freedom"):
        linearize(s)


def test_angle_outputs_must_name_bodies():
    with pytest.raises(ValueError, match="angle output .* names a missing body 'nope'"):
        MultibodySystem(ARM, [GUIDE, PIN], angle_outputs=[("body", "nope")])
    with pytest.raises(ValueError, match="names a missing body 'nope'"):
        MultibodySystem(ARM, [GUIDE, PIN], angle_outputs=[("line", "cart", (0.0, 0.0), "nope", (0.0, 0.0))])
    with pytest.raises(ValueError, match="names a missing body 'nope'"):
        MultibodySystem(ARM, [GUIDE, PIN], angle_outputs=[("line", "nope", (0.0, 0.0), "arm", (0.0, 0.0))])


def test_arrays_of_the_description():
    # hand-written layout: jint = (type, i, j, first row), jpar = (s_i, s_j, p4..p6, damping)
    s = MultibodySystem(ARM, [Joint("guide", "translational", "cart", "ground", axis_i=(3.0, 4.0),
                                    point_j=(0.5, 0.25), damping=0.2),
                              Joint("d", "driver", "cart", coordinate="y"),
                              Joint("rope", "distance", "ground", "arm", point_i=(0.1, 0.2), length_m=0.75),
                              Joint("pin", "revolute", "arm", "ground", point_i=(0.5, 0.0), damping=0.3)],
                        g_mps2=3.0)
    np.testing.assert_array_equal(s.jint, [[1, 0, -1, 0], [3, 0, -1, 2], [2, -1, 1, 3], [0, 1, -1, 4]])
    np.testing.assert_allclose(s.jpar, [[0, 0, 0.5, 0.25, 0.6, 0.8, 0, 0.2], [0, 0, 0, 0, 1, 0, 0, 0],
                                        [0.1, 0.2, 0, 0, 0.75, 0, 0, 0], [0.5, 0, 0, 0, 0, 0, 0, 0.3]],
                               rtol=1e-15)
    assert (s.n, s.nc, s.dof) == (6, 6, 0)
    np.testing.assert_array_equal(s.minv, [1.0, 1.0, 10.0, 2.0, 2.0, 100.0])
    np.testing.assert_array_equal(s.c0, [0, 0, 0, 0, -0.5, -np.pi / 2])
    assert s.index == {"cart": 0, "arm": 1, "ground": -1}
    y = s.state()
    assert y.shape == (14,) and np.all(y[6:] == 0) and np.all(y[:6] == s.c0)
    c = np.arange(6.0)
    np.testing.assert_array_equal(s.state(c)[:6], c)


def test_angles_of_body_and_line_outputs():
    # body output: phi + 90 deg (xi axis from the downward vertical); line output: from point a down
    # to point b, atan2(dx, -dy); a ground point is global
    s = MultibodySystem(ARM, [GUIDE, PIN], angle_outputs=[
        ("body", "arm"), ("line", "cart", (0.0, 0.0), "arm", (0.5, 0.0)),
        ("line", "ground", (1.0, 2.0), "arm", (0.0, 0.0)), ("line", "cart", (0.1, -0.2), "arm", (0.3, 0.25))])
    c = np.array([[0.3, 0.0, 0.0, 0.3 + 0.5 * math.sin(0.2), -0.5 * math.cos(0.2), 0.2 - math.pi / 2]])
    ang = s.angles_deg(c)
    assert ang.shape == (1, 4)
    tip = c[0, 3:5] + 0.5 * np.array([math.cos(c[0, 5]), math.sin(c[0, 5])])
    expect = [math.degrees(0.2), math.degrees(math.atan2(tip[0] - 0.3, 0.0 - tip[1])),
              math.degrees(math.atan2(c[0, 3] - 1.0, 2.0 - c[0, 4]))]
    # points off the xi axis: s = (xi, eta) rotated by the body's angle
    f = c[0, 5]
    pa = c[0, :2] + [0.1, -0.2]                      # the cart is not rotated (phi = 0)
    pb = c[0, 3:5] + [0.3 * math.cos(f) - 0.25 * math.sin(f), 0.3 * math.sin(f) + 0.25 * math.cos(f)]
    expect.append(math.degrees(math.atan2(pb[0] - pa[0], pa[1] - pb[1])))
    np.testing.assert_allclose(ang[0], expect, rtol=1e-12)
    # no outputs: an empty last axis, whatever the leading shape ("configurations c (shape (..., n))")
    plain = MultibodySystem(ARM, [GUIDE, PIN])
    assert plain.angles_deg(np.zeros((4, 6))).shape == (4, 0)
    assert plain.angles_deg(np.zeros(6)).shape == (0,)
    assert plain.angles_deg(np.zeros((2, 3, 6))).shape == (2, 3, 0)
    assert s.angles_deg(c[0]).shape == (4,) and s.angles_deg(np.stack([c, c])).shape == (2, 1, 4)


def test_crane_system_of_a_cable_crane():
    crane = Crane(link1=Link.cable_link(1.2), link2=Link.uniform_rod(0.4, 2.0, "link2"))
    s = crane_system(crane)
    assert [b.name for b in s.bodies] == ["trolley", "link2"]
    assert [j.kind for j in s.joints] == ["translational", "driver", "distance"]
    assert (s.n, s.nc, s.dof) == (6, 4, 2)
    np.testing.assert_allclose(s.c0, [0, 0, 0, 0, -1.4, -np.pi / 2])
    sim = MultibodyCrane(crane)
    sim.reset(20.0, -10.0, 0.5)
    np.testing.assert_allclose(sim.theta_deg, [20.0, -10.0], rtol=1e-12)
    assert sim.trolley_x_m == 0.5 and sim.constraint_violation < 1e-15


def test_point_mass_links_have_no_multibody_model():
    rod = Link.uniform_rod(0.5, 1.0, "link2")
    with pytest.raises(ValueError, match="link1: a point-mass link"):
        crane_system(Crane(link1=Link(1.0, 1.0, 1.0, 0.0, name="link1"), link2=rod))
    with pytest.raises(ValueError, match="link2: a point-mass link"):
        crane_system(Crane(link1=Link.uniform_rod(1.0, 1.0, "link1"), link2=Link(1.0, 1.0, 1.0, 0.0, name="link2")))


def test_reset_puts_the_links_at_the_angles(fmi):
    sim = MultibodyCrane(fmi)
    sim.reset(25.0, -40.0, 0.3)
    np.testing.assert_allclose(sim.theta_deg, [25.0, -40.0], rtol=1e-12)
    assert sim.trolley_x_m == 0.3 and sim.trolley_v_mps == 0.0 and sim.t_s == 0.0
    assert sim.y[2 * sim.system.n] == 0.3          # the servo's position follows the trolley
    assert sim.constraint_violation < 1e-15 and sim.max_violation == sim.constraint_violation
    # the lower pin of link 1 is the upper pin of link 2 (hand-computed joint B)
    l1 = fmi.link1
    c = sim.y[:sim.system.n]
    b_from_1 = c[3:5] + (l1.length_m - l1.com_m) * np.array([math.cos(c[5]), math.sin(c[5])])
    b_from_2 = c[6:8] - fmi.link2.com_m * np.array([math.cos(c[8]), math.sin(c[8])])
    np.testing.assert_allclose(b_from_1, b_from_2, atol=1e-15)
    np.testing.assert_allclose(b_from_1, [0.3 + l1.length_m * math.sin(math.radians(25.0)),
                                          -l1.length_m * math.cos(math.radians(25.0))], atol=1e-15)


def test_simulator_arguments_are_checked(fmi):
    for kw, match in [({"baumgarte": (-1.0, 20.0)}, "baumgarte alpha must not be negative"),
                      ({"baumgarte": (20.0, -1.0)}, "baumgarte beta must not be negative"),
                      ({"baumgarte": (math.nan, 20.0)}, "baumgarte alpha"),
                      ({"baumgarte": (20.0, math.inf)}, "baumgarte beta"),
                      ({"servo_tau_s": -0.1}, "servo_tau_s must not be negative"),
                      ({"servo_tau_s": math.nan}, "servo_tau_s"),
                      ({"step_s": 0.0}, "step_s must be positive"),
                      ({"step_s": -1e-3}, "step_s must be positive"),
                      ({"step_s": math.inf}, "step_s must be positive")]:
        with pytest.raises(ValueError, match=match):
            MultibodyCrane(fmi, **kw)
    sim = MultibodyCrane(fmi)
    for v, dt, match in [(math.nan, 0.01, "velocity_cmd_mps must be finite"),
                         (math.inf, 0.01, "velocity_cmd_mps"),
                         (0.0, -0.01, "dt_s must be positive"), (0.0, math.nan, "dt_s"),
                         (0.0, math.inf, "dt_s")]:
        with pytest.raises(ValueError, match=match):
            sim.step(v, dt)
    for t_end, dt_out, match in [(0.0, 0.01, "t_end_s must be positive"), (math.nan, 0.01, "t_end_s"),
                                 (math.inf, 0.01, "t_end_s"), (1.0, 0.0, "dt_out_s must be positive"),
                                 (1.0, math.nan, "dt_out_s"), (1.0, math.inf, "dt_out_s")]:
        with pytest.raises(ValueError, match=match):
            sim.simulate_profile(REST, t_end, dt_out)
    assert sim.t_s == 0.0                           # nothing ran


def test_servo_time_constant_defaults():
    crane = Crane(link1=Link.uniform_rod(0.3, 0.2, "link1"), link2=Link.uniform_rod(0.2, 0.1, "link2"),
                  servo_tau_s=0.08)
    assert MultibodyCrane(crane).servo_tau_s == 0.08
    assert MultibodyCrane(crane).fpar[3] == pytest.approx(12.5, rel=1e-15)
    assert MultibodyCrane(crane, servo_tau_s=0.0).fpar[3] == 0.0
    assert MultibodyCrane(crane, servo_tau_s=0.5).fpar[3] == 2.0
    np.testing.assert_array_equal(MultibodyCrane(crane, baumgarte=(3.0, 7.0)).fpar[:3], [9.81, 3.0, 7.0])
    s = crane_system(crane)
    assert MultibodyCrane(s).servo_tau_s == 0.0 and MultibodyCrane(s).crane is None
    assert MultibodyCrane(s, servo_tau_s=0.2).servo_tau_s == 0.2


def test_a_general_system_cannot_be_reset_to_angles():
    s = MultibodySystem(ARM, [GUIDE, PIN, Joint("d", "driver", "cart")])
    sim = MultibodyCrane(s)
    with pytest.raises(ValueError, match="angles can only be set"):
        sim.reset(1.0, 0.0)
    with pytest.raises(ValueError, match="angles can only be set"):
        sim.reset(0.0, 1.0)
    sim.reset()
    np.testing.assert_array_equal(sim.y[:s.n], s.c0)


def test_max_violation_is_the_largest_violation_seen(fmi):
    # coarse steps and no Baumgarte: the constraint drifts; max_violation keeps the largest
    sim = MultibodyCrane(fmi, baumgarte=(0.0, 0.0), step_s=0.02)
    sim.reset(40.0, -30.0)
    seen = [sim.constraint_violation]
    for _ in range(30):
        sim.step(0.0, 0.02)
        seen.append(sim.constraint_violation)
    assert max(seen) > 1e-9 and sim.max_violation == max(seen)
    r = sim.simulate_profile(REST, 0.2, 0.02)
    assert r["max_violation"] == r["violation"].max()
    assert sim.max_violation == max(max(seen), r["max_violation"])
    assert set(r) == {"t", "x", "v", "violation", "max_violation", "theta1_deg", "theta2_deg"}
    np.testing.assert_allclose(r["t"], 0.6 + 0.02 * np.arange(11), rtol=1e-12)
    assert sim.t_s == r["t"][-1]


def test_simulate_profile_resets_when_given_angles(fmi):
    sim = MultibodyCrane(fmi)
    sim.step(0.5, 0.1)
    r = sim.simulate_profile(REST, 0.1, 0.05, theta0_deg=(5.0, -5.0))
    assert r["t"][0] == 0.0
    np.testing.assert_allclose([r["theta1_deg"][0], r["theta2_deg"][0]], [5.0, -5.0], rtol=1e-12)


def test_system_from_dict_and_its_errors(tmp_path):
    data = {"body": [{"name": "cart", "mass_kg": 1.0, "inertia_kgm2": 0.1},
                     {"mass_kg": 0.5, "inertia_kgm2": 0.01, "x_m": 0.1, "y_m": -0.5, "phi_deg": -90.0}],
            "joint": [{"kind": "translational", "body_i": "cart"},
                      {"name": "pin", "kind": "revolute", "body_i": "cart", "body_j": "body1",
                       "point_j": [-0.5, 0.0], "damping": 0.2},
                      {"kind": "driver", "body_i": "cart", "coordinate": "x"}],
            "angles": [["body", "body1"]], "g_mps2": 3.5}
    s = system_from_dict(data)
    assert [b.name for b in s.bodies] == ["cart", "body1"]
    assert [j.name for j in s.joints] == ["joint0", "pin", "joint2"]
    assert s.bodies[1].phi_rad == pytest.approx(-math.pi / 2, rel=1e-15)
    assert (s.bodies[1].x_m, s.bodies[1].y_m) == (0.1, -0.5)
    assert s.joints[1].point_j == (-0.5, 0.0) and s.joints[1].damping == 0.2 and s.joints[1].body_j == "body1"
    assert s.joints[0].body_j == "ground"
    assert s.g_mps2 == 3.5 and s.angle_outputs == [("body", "body1")] and s.dof == 1
    assert system_from_dict({"body": [{"mass_kg": 1.0, "inertia_kgm2": 1.0}]}).g_mps2 == 9.81
    for bad, match in [({}, r"needs \[\[body\]\] tables"), ({"body": []}, "needs"),
                       ({"body": {"mass_kg": 1.0}}, "needs"),
                       ({"body": [{"name": "b", "inertia_kgm2": 1.0}]}, "body 'b': needs mass_kg"),
                       ({"body": [{"mass_kg": 1.0}]}, "body 'body0': needs inertia_kgm2"),
                       ({"body": [{"mass_kg": 1.0, "inertia_kgm2": 1.0}], "joint": [{"body_i": "body0"}]},
                        "joint 'joint0': needs kind and body_i"),
                       ({"body": [{"mass_kg": 1.0, "inertia_kgm2": 1.0}], "joint": [{"kind": "driver"}]},
                        "joint 'joint0': needs kind and body_i")]:
        with pytest.raises(ValueError, match=match):
            system_from_dict(bad)
    # load_system: the file's errors and the description's errors name the path
    good = tmp_path / "good.toml"
    good.write_text('[[body]]\nname = "b"\nmass_kg = 1.0\ninertia_kgm2 = 0.5\n', encoding="utf-8")
    assert load_system(good).bodies[0] == Body("b", 1.0, 0.5)
    assert load_system(str(good)).n == 3
    bad = tmp_path / "bad.toml"
    bad.write_text("[[body]\n", encoding="utf-8")
    with pytest.raises(ValueError, match="bad.toml: "):
        load_system(bad)
    with pytest.raises(ValueError, match="missing.toml: "):
        load_system(tmp_path / "missing.toml")
    wrong = tmp_path / "wrong.toml"
    wrong.write_text('[[body]]\nname = "b"\nmass_kg = -1.0\ninertia_kgm2 = 0.5\n', encoding="utf-8")
    with pytest.raises(ValueError, match=r"wrong.toml: body 'b': mass_kg must be positive"):
        load_system(wrong)


def test_a_profile_run_later_is_the_same_motion_shifted_in_time(fmi):
    # the profile's breakpoints count from the start of the run: rest held for 0.3 s first, then the
    # same command gives the same motion as from t = 0 (the crane at rest is an equilibrium)
    from plant import PAPER_TRAPEZOID
    a = MultibodyCrane(fmi)
    for _ in range(3):
        a.step(0.0, 0.1)
    ra = a.simulate_profile(PAPER_TRAPEZOID, 1.0, 0.05)
    rb = MultibodyCrane(fmi).simulate_profile(PAPER_TRAPEZOID, 1.0, 0.05)
    np.testing.assert_allclose(ra["t"], rb["t"] + 0.3, rtol=1e-12)
    for key in ("x", "v", "theta1_deg", "theta2_deg"):
        np.testing.assert_allclose(ra[key], rb[key], rtol=0, atol=1e-9)
    assert abs(rb["theta1_deg"]).max() > 1.0                    # the command did swing the links


def test_crane_system_initial_poses_hang_at_rest_on_their_joints(fmi, hydraulic):
    # c0: the links hanging straight down from the trolley at x = 0 (hand-written), and every joint
    # equation satisfied there (Phi(c0) = 0; the servo at xs = 0)
    l1, l2 = fmi.link1, fmi.link2
    s = crane_system(fmi)
    np.testing.assert_allclose(s.c0, [0, 0, 0, 0, -l1.com_m, -np.pi / 2, 0, -l1.length_m - l2.com_m, -np.pi / 2],
                               atol=1e-15)
    for crane in (fmi, hydraulic):
        s = crane_system(crane)
        np.testing.assert_allclose(s.constraints(s.state())[0], 0.0, atol=1e-15)
        np.testing.assert_allclose(s.angles_deg(s.c0), [0.0, 0.0], atol=1e-12)


def test_a_drifting_or_singular_run_raises(fmi):
    # no Baumgarte, coarse steps, a large swing: Phi drifts past 1 (m) with every value still finite
    sim = MultibodyCrane(fmi, step_s=0.05, baumgarte=(0.0, 0.0))
    sim.reset(80.0, -80.0)
    with pytest.raises(RuntimeError, match=r"multibody simulation failed \(singular"):
        sim.simulate_profile(REST, 2.0, 0.05)
    # a zero Jacobian row (a distance joint whose points coincide): the run turns NaN
    s = MultibodySystem([Body("bob", 1.0, 0.1, 0.0, -1.0, 0.0)], [Joint("rope", "distance", "ground", "bob", length_m=1.0)])
    sim = MultibodyCrane(s, servo_tau_s=0.1)
    sim.y[:3] = 0.0
    with pytest.raises(RuntimeError, match=r"multibody simulation failed \(singular"):
        sim.simulate_profile(REST, 0.05, 0.01)


def test_bodies_and_joints_are_immutable():
    # frozen dataclasses: a system's arrays are compiled from them once, so they must not change later
    import dataclasses
    with pytest.raises(dataclasses.FrozenInstanceError):
        ARM[0].mass_kg = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        PIN.damping = 1.0
