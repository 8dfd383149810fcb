"""Hoisting and the envelope at their edges (issue 14; what the first full mutation run of plant/
left alive): which joint may be hoisted, the envelope's ends, a hoisting run that starts after
t = 0 and the state a run leaves, step() hoisting and the run after it, joint damping in the
variable-length equations, and the checks of simulate_minimal and the crane file's envelope."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plant import MultibodyCrane, configure, load_crane, preset, trapezoid_profile
from plant.description import RANGES, Crane, Link
from plant.lagrange import simulate_minimal
from plant.multibody import Body, Joint, MultibodySystem, crane_system
from plant.profiles import hoist_profile

BOB = Body("bob", 1.0, 0.1, x_m=0.0, y_m=-0.5, phi_rad=-np.pi / 2)


def test_one_hoisted_joint_a_revolute_onto_a_moving_body_or_a_distance_joint():
    # body_j is body 0 (the first moving body): a hoisted revolute may move its point on it
    assert MultibodySystem([BOB], [Joint("pin", "revolute", "ground", "bob", point_j=(-0.5, 0.0),
                                         hoisted=True)]).hoisted
    assert not MultibodySystem([BOB], [Joint("pin", "revolute", "ground", "bob", point_j=(-0.5, 0.0))]).hoisted
    assert crane_system(preset("fmi")).hoisted and crane_system(preset("hydraulic")).hoisted
    with pytest.raises(ValueError, match="only a revolute joint onto a moving body_j"):
        MultibodySystem([BOB], [Joint("pin", "revolute", "bob", "ground", point_i=(-0.5, 0.0), hoisted=True)])
    s = crane_system(preset("fmi"))
    joints = [dataclasses.replace(j, hoisted=True) if j.name == "B" else j for j in s.joints]
    with pytest.raises(ValueError, match="at most one hoisted joint"):
        MultibodySystem(s.bodies, joints, g_mps2=s.g_mps2, angle_outputs=s.angle_outputs)


def test_the_envelope_ends_are_lengths_the_crane_may_take():
    mb = MultibodyCrane(preset("bay"), servo_tau_s=0.0)
    lo, hi = mb.length_range_m()
    assert (lo, hi) == (1.0, 10.0)
    for length in (lo, hi):
        mb.reset(length_m=length)
        assert mb.length_m == pytest.approx(length, abs=1e-12)
    for length in (lo - 1e-6, hi + 1e-6):
        with pytest.raises(ValueError, match="must stay within"):
            mb.reset(length_m=length)


MOVE = trapezoid_profile(0.5, 1.0, 3.0)
HOIST = hoist_profile(3.0, [(0.5, 2.0, 1.0, 0.5)])   # 3 m -> 5 m from 0.5 s; still hoisting at 2.5 s
T_END = 2.5


def test_a_hoisting_run_that_starts_later_is_the_same_run_and_leaves_its_end_state():
    crane = configure(preset("bay"), 3.0, "empty")
    fresh = MultibodyCrane(crane, servo_tau_s=0.0).simulate_profile(MOVE, T_END, 0.01, theta0_deg=(0.0, 0.0),
                                                                    length=HOIST)
    mb = MultibodyCrane(crane, servo_tau_s=0.0)
    for _ in range(100):                       # 1 s at rest first: the run starts at t = 1 s
        mb.step(0.0, 0.01)
    later = mb.simulate_profile(MOVE, T_END, 0.01, length=HOIST)
    assert later["t"][0] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(later["length_m"], fresh["length_m"], atol=1e-12)
    for k in ("x", "v", "theta1_deg", "theta2_deg"):
        np.testing.assert_allclose(later[k], fresh[k], atol=1e-7, err_msg=k)
    assert np.max(np.abs(fresh["theta1_deg"])) > 1.0        # the comparison is not of zeros
    # the state the run leaves: the profile's length and rate at its end (still hoisting)
    assert HOIST.rate_mps(T_END) > 0.5
    assert mb.length_m == pytest.approx(float(HOIST.length_m(T_END)), abs=1e-12)
    assert mb.hoist_rate_mps == pytest.approx(float(HOIST.rate_mps(T_END)), abs=1e-12)
    # a run without a length profile stops the hoist there (an impulse, projected)
    after = mb.simulate_profile(MOVE, 1.0, 0.01)
    assert mb.hoist_rate_mps == 0.0
    np.testing.assert_allclose(after["x"][0], later["x"][-1], atol=1e-12)
    assert after["max_violation"] < 1e-9


def test_step_hoisting_holds_the_constraint_and_the_next_run_stops_the_hoist():
    crane = configure(preset("bay"), 3.0, "empty")
    mb = MultibodyCrane(crane, servo_tau_s=0.0)
    for _ in range(50):
        mb.step(0.2, 0.01, hoist_rate_mps=0.5)
    assert mb.length_m == pytest.approx(3.25, abs=1e-12)
    assert mb.hoist_rate_mps == 0.5
    assert mb.max_violation < 1e-9              # measured at the hoisted length the step ends at
    r = mb.simulate_profile(MOVE, 1.0, 0.01)    # the hoist left moving by step() stops here
    assert r["max_violation"] < 1e-9
    assert mb.length_m == pytest.approx(3.25, abs=1e-12) and mb.hoist_rate_mps == 0.0


def test_joint_damping_in_the_variable_length_equations():
    # both joints damped: the variable-length Lagrange equations (their damping terms) against
    # the multibody model's joint damping, over a hoist-and-travel move
    base = configure(preset("bay"), 3.0, "empty")
    crane = dataclasses.replace(base, link1=dataclasses.replace(base.link1, damping_nms=300.0),
                                link2=dataclasses.replace(base.link2, damping_nms=150.0))
    mb = MultibodyCrane(crane, servo_tau_s=0.0).simulate_profile(MOVE, 6.0, 0.01, theta0_deg=(0.0, 0.0),
                                                                 length=HOIST)
    ref = simulate_minimal(crane, mb["t"], profile=MOVE, length=HOIST)
    undamped = simulate_minimal(base, mb["t"], profile=MOVE, length=HOIST)
    for k in ("theta1_deg", "theta2_deg"):
        assert np.max(np.abs(mb[k] - ref[k])) < 1e-6, k
        assert np.max(np.abs(ref[k] - undamped[k])) > 0.05, k    # the damping matters here


def test_simulate_minimal_checks_its_output_times():
    crane = preset("fmi")
    one = simulate_minimal(crane, np.array([0.0]), theta0_deg=(5.0, -3.0))
    np.testing.assert_allclose([one["theta1_deg"][0], one["theta2_deg"][0]], [5.0, -3.0], atol=1e-12)
    late = simulate_minimal(crane, np.array([0.5, 1.0]), theta0_deg=(5.0, 0.0))
    assert late["t"].tolist() == [0.5, 1.0]
    for bad in (np.array([]), np.array([0.0, 1.0, 1.0]), np.array([-0.1, 1.0]), np.zeros((2, 2))):
        with pytest.raises(ValueError, match="t_out_s must be a non-empty increasing array"):
            simulate_minimal(crane, bad)


def test_range_maxima_are_accepted_and_loads_and_envelopes_are_frozen():
    hi = RANGES["damping_nms"][1]
    assert Link(length_m=1.0, com_m=0.5, mass_kg=1.0, inertia_kgm2=0.1, damping_nms=hi).damping_nms == hi
    with pytest.raises(ValueError, match="damping_nms must be in"):
        Link(length_m=1.0, com_m=0.5, mass_kg=1.0, inertia_kgm2=0.1, damping_nms=hi * 1.0001)
    env = preset("bay").envelope
    with pytest.raises(dataclasses.FrozenInstanceError):
        env.length_min_m = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        env.loads[0].mass_kg = 1.0


def test_the_envelope_may_start_at_the_hook_offset():
    bay = preset("bay")
    assert not bay.link1.cable
    env = dataclasses.replace(bay.envelope, length_min_m=bay.hook_offset_m)
    link1 = dataclasses.replace(bay.link1, length_m=max(bay.link1.length_m, bay.hook_offset_m))
    at_offset = dataclasses.replace(bay, link1=link1, envelope=env)
    assert isinstance(at_offset, Crane) and at_offset.envelope.length_min_m == bay.hook_offset_m
    with pytest.raises(ValueError, match="must not be below link 1's"):
        dataclasses.replace(bay, link1=link1,
                            envelope=dataclasses.replace(env, length_min_m=bay.hook_offset_m * 0.999))


def test_an_envelope_without_its_range_is_refused(tmp_path):
    text = """name = "t"
[link1]
length_m = 2.0
com_m = 1.0
mass_kg = 10.0
inertia_kgm2 = 3.0
[link2]
length_m = 1.0
com_m = 0.5
mass_kg = 20.0
inertia_kgm2 = 1.5
[envelope]
length_min_m = 1.5
"""
    p = tmp_path / "c.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=r"\[envelope\] needs length_max_m"):
        load_crane(p)
    p.write_text(text.replace("length_min_m = 1.5", "length_max_m = 4.0"), encoding="utf-8")
    with pytest.raises(ValueError, match=r"\[envelope\] needs length_min_m"):
        load_crane(p)


def test_a_run_shorter_than_half_an_output_step_is_the_start_alone():
    """t_end_s below dt_out_s / 2 rounds to no output step: the run returns the state it starts
    from, one sample, and leaves the crane's clock where it was (the next run goes on from it)."""
    from plant import MultibodyCrane, preset
    from plant.profiles import trapezoid_profile

    m = MultibodyCrane(preset("fmi"), servo_tau_s=0.0)
    m.reset(5.0, -2.0)
    r = m.simulate_profile(trapezoid_profile(), 0.004, 0.01)
    assert r["t"].tolist() == [0.0] and m.t_s == 0.0
    assert (float(r["theta1_deg"][0]), float(r["theta2_deg"][0])) == pytest.approx((5.0, -2.0), abs=1e-9)
    r2 = m.simulate_profile(trapezoid_profile(), 0.02, 0.01)
    assert r2["t"].tolist() == pytest.approx([0.0, 0.01, 0.02])
    assert float(r2["theta1_deg"][0]) == pytest.approx(5.0, abs=1e-9)
