"""Scenario files and their loader; run metrics on signals with known answers."""
import math

import numpy as np
import pytest
from pathlib import Path

from hil.metrics import relative_to, run_metrics
from hil.scenarios import load_scenario, parse_scenario, scenario_names

REQUIRED = {"paper-trapezoid", "spurious-taps", "link-loss", "loss-10", "loss-30",
            "modes-minus20", "modes-plus20", "hydraulic"}


def test_every_required_scenario_ships_and_loads():
    assert REQUIRED <= set(scenario_names())
    for name in scenario_names():
        sc = load_scenario(name)
        assert sc.name == name
        assert sc.n_ticks * 0.005 == pytest.approx(sc.duration_s)


def test_scenario_parameters():
    assert load_scenario("loss-30").radio.loss == 0.3
    assert load_scenario("modes-minus20").crane.mode_scale == 0.8
    assert load_scenario("modes-plus20").crane.mode_scale == 1.2
    assert load_scenario("hydraulic").crane.preset == "hydraulic"
    ll = load_scenario("link-loss")
    assert ll.radio.outages_s and ll.targets.normal_stop
    assert load_scenario("paper-trapezoid").firmware.qualify_ticks == 40


@pytest.mark.parametrize("text,word", [
    ('name = "x"\nbogus = 1\n', "bogus"),
    ('name = "x"\n[radio]\nloss = 1.5\n', "radio.loss"),
    ('name = "x"\n[radio]\ntransport = "wire"\n', "radio.transport"),
    ('name = "x"\n[radio]\nouotages_s = []\n', "ouotages_s"),
    ('name = "x"\n[radio]\noutages_s = [[2.0, 1.0]]\n', "outages_s"),
    ('name = "x"\n[crane]\nmode_scale = -1\n', "crane.mode_scale"),
    ('name = "x"\n[joystick]\nspeed_mps = 1\n', "profile"),
    ('description = "no name"\n', "name"),
    ('name = "x"\nduration_s = 0\n', "duration_s"),
    ('name = "x"\n[firmware]\ndeadband_q15 = 40000\n', "deadband_q15"),
    ("name = [", "TOML"),
])
def test_bad_scenarios_name_the_problem(text, word):
    with pytest.raises(ValueError, match=word):
        parse_scenario(text)


def test_unknown_scenario_name():
    with pytest.raises(ValueError, match="no such scenario"):
        load_scenario("no-such-thing")


def test_metrics_of_a_known_decaying_swing():
    t = np.arange(2000) * 0.005
    cmd = np.where((t > 1.0) & (t < 3.0), 1000, 0)
    joy = np.where((t > 0.8) & (t < 2.0), 1000, 0)
    a = np.where(t < 3.0, 10.0 * np.sin(2 * np.pi * 1.1 * t), 4.0 * np.cos(2 * np.pi * 2.8 * (t - 3)))
    th = np.stack([a, -0.5 * a], axis=1)
    x = np.cumsum(cmd) * 1e-5
    m = run_metrics(t, joy, cmd, x, th, input_q15=joy)
    i_end = np.flatnonzero(cmd)[-1]
    assert m.move_end_s == pytest.approx(t[i_end])
    assert m.residual_deg[0] == pytest.approx(np.abs(a[i_end + 1:]).max())
    assert m.residual_deg[1] == pytest.approx(0.5 * np.abs(a[i_end + 1:]).max())
    assert m.peak_deg[0] == pytest.approx(np.abs(a[np.flatnonzero(cmd)[0]:i_end + 1]).max())
    assert m.travel_m == pytest.approx(x[-1])
    assert m.delay_start_s == pytest.approx(t[np.flatnonzero(cmd)[0]] - t[np.flatnonzero(joy)[0]])
    assert m.delay_end_s == pytest.approx(t[i_end] - t[np.flatnonzero(joy)[-1]])
    half = relative_to(run_metrics(t, joy, cmd, x, th / 2, input_q15=joy), m)
    assert half.residual_pct == pytest.approx((50.0, 50.0))


def test_metrics_without_motion_and_bad_shapes():
    t = np.arange(10) * 0.005
    z = np.zeros(10)
    m = run_metrics(t, z, z, z, np.zeros((10, 2)), input_q15=z)
    assert m.travel_m == 0.0 and math.isnan(m.move_end_s)
    assert math.isnan(m.delay_start_s) and math.isnan(m.delay_end_s)
    with pytest.raises(ValueError, match="theta_deg"):
        run_metrics(t, z, z, z, np.zeros((10, 3)), input_q15=z)
    with pytest.raises(ValueError, match="command_q15"):
        run_metrics(t, z, z[:5], z, np.zeros((10, 2)), input_q15=z)
    with pytest.raises(ValueError, match="input_q15"):
        run_metrics(t, z, z, z, np.zeros((10, 2)), input_q15=z[:3])


def test_end_delay_only_where_the_input_ends_with_the_release():
    t = np.arange(400) * 0.005
    th = np.zeros((400, 2))
    x = np.zeros(400)
    joy = np.where((t >= 0.1) & (t < 1.5), 5000, 0)          # released at 1.5 s
    # a release that reaches the firmware 2 ticks late (the zero sample lost once):
    # the command ends 0.3 s after the input, so 0.3 s + 2 ticks after the release
    inp = np.where((t >= 0.105) & (t < 1.51), 5000, 0)
    cmd = np.where((t >= 0.2) & (t < 1.81), 100, 0)
    m = run_metrics(t, joy, cmd, x, th, input_q15=inp)
    assert m.delay_end_s == pytest.approx(1.805 - 1.495)
    assert m.delay_start_s == pytest.approx(0.2 - 0.1)
    # the watchdog zeroed the input at 0.8 s while the stick was held to 1.5 s: the move's
    # end is not a release, so no end delay (the difference would be -0.39 s)
    inp_wd = np.where((t >= 0.105) & (t < 0.8), 5000, 0)
    cmd_wd = np.where((t >= 0.2) & (t < 1.11), 100, 0)
    m = run_metrics(t, joy, cmd_wd, x, th, input_q15=inp_wd)
    assert math.isnan(m.delay_end_s)
    assert m.to_dict()["delay_end_s"] is None
    assert m.delay_start_s == pytest.approx(0.1)


def test_scenario_crane_file_is_relative_to_the_scenario_and_bad_cranes_are_one_line(tmp_path):
    from hil.scenarios import parse_scenario

    crane_toml = Path(__file__).resolve().parents[2] / "docs" / "examples" / "hook-and-beam.toml"
    (tmp_path / "cranes").mkdir()
    (tmp_path / "cranes" / "hb.toml").write_text(crane_toml.read_text())
    sc = parse_scenario('name = "hb"\n[crane]\nfile = "cranes/hb.toml"\n', tmp_path / "hb.toml")
    assert sc.crane.file == tmp_path / "cranes" / "hb.toml" and sc.crane.label == "hb"
    import plant
    assert [round(float(f), 4) for f in plant.linear_modes(sc.crane.load()).frequencies_hz] == [0.2415, 0.679]
    # every preset of plant.PRESETS, not only two
    for name in plant.description.PRESETS:
        assert parse_scenario(f'name = "p"\n[crane]\npreset = "{name}"\n').crane.load().name == name
    for text, needle in (('[crane]\nfile = "nope.toml"\n', "no such crane file"),
                         ('[crane]\npreset = "tower"\n', "crane.preset must be one of"),
                         ('[crane]\npreset = "fmi"\nfile = "cranes/hb.toml"\n', "either preset or file")):
        with pytest.raises(ValueError, match=needle):
            parse_scenario('name = "bad"\n' + text, tmp_path / "bad.toml")
