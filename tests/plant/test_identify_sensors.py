"""Identification from what a crane owner has (issue 18): one angle alone (hook or payload), a
hook IMU's acceleration, the tracked angles with lost samples; modes, damping and their
uncertainty, checked against the linearised two-link model's eigenvalue frequencies."""
import json

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from plant import MultibodyCrane, PAPER_TRAPEZOID, cli, linear_modes
from plant.identify import combine_modes, identify_modes
from plant.measure import identify_recording, load_recording
from plant.profiles import Profile

G_MPS2 = 9.81


def _free_swing(crane, theta0_deg, duration_s=20.0, rate_hz=100.0):
    rest = Profile(np.array([0.0]), np.array([0.0]), np.array([0.0]))
    sim = MultibodyCrane(crane)
    sim.reset(*theta0_deg)
    return sim.simulate_profile(rest, duration_s, 1.0 / rate_hz)


def hook_imu(res, crane, rate_hz=100.0, noise_mps2=0.0, seed=0):
    """What an accelerometer on link 1 at pin B reads (m/s^2): the specific force (acceleration
    less gravity) along the link's normal (ax, the swing direction) and along the link (ay),
    from the simulation's trolley position and angles (an independent computation: the pin's
    path differentiated twice)."""
    t = res["t"]
    th1 = np.radians(res["theta1_deg"])
    l1 = crane.link1.length_m
    bx = CubicSpline(t, res["x"] + l1 * np.sin(th1))
    by = CubicSpline(t, -l1 * np.cos(th1))
    ts = np.arange(int((t[-1] - t[0]) * rate_hz)) / rate_hz + t[0]
    a = np.stack([bx(ts, 2), by(ts, 2) + G_MPS2], axis=1)
    th = np.interp(ts, t, th1)
    ax = a[:, 0] * np.cos(th) + a[:, 1] * np.sin(th)
    ay = -a[:, 0] * np.sin(th) + a[:, 1] * np.cos(th)
    rng = np.random.default_rng(seed)
    return ts, ax + rng.normal(0, noise_mps2, ts.size), ay + rng.normal(0, noise_mps2, ts.size)


@pytest.fixture(scope="module")
def small_swing(fmi):
    # small enough for the linear model: mode 2 falls by 0.3 % already from (2, -3) deg
    return _free_swing(fmi, (0.5, -0.75), duration_s=15.0, rate_hz=50.0)


@pytest.mark.parametrize("signal", ["theta1_deg", "theta2_deg"])
def test_one_angle_alone_gives_both_modes(small_swing, fmi, signal):
    fits = identify_modes(small_swing["t"], small_swing[signal])
    np.testing.assert_allclose([m.freq_hz for m in fits], linear_modes(fmi).frequencies_hz, rtol=1e-3)
    assert all(abs(m.damping_ratio) < 1e-3 for m in fits)      # the preset's links are undamped


def test_hook_imu_in_a_recorded_move(fmi, tmp_path):
    res = MultibodyCrane(fmi).simulate_profile(PAPER_TRAPEZOID, 12.0, 1 / 200)
    t, ax, ay = hook_imu(res, fmi, noise_mps2=0.05)
    f = tmp_path / "imu.csv"
    with open(f, "w") as fh:
        fh.write("t_s,ax_mps2,ay_mps2\n")
        for row in zip(t, ax, ay):
            fh.write(",".join(f"{v:.6f}" for v in row) + "\n")
    rec = load_recording(f)
    assert rec.kind == "imu" and rec.stop_s is None
    assert list(rec.signals) == ["ax_mps2"]     # ay is second order in the swing
    modes = identify_recording(rec, start_s=PAPER_TRAPEZOID.end_time_s)
    got = [m.freq_hz for m in modes.modes]
    np.testing.assert_allclose(got, linear_modes(fmi).frequencies_hz, rtol=5e-3)
    # the same identification on the true angles of the same swing (mode 1 is weak across the
    # link at pin B, where gravity and the swing's own acceleration nearly cancel: 0.07 %)
    truth = [m.freq_hz for m in identify_modes(res["t"], res["theta2_deg"], start_s=PAPER_TRAPEZOID.end_time_s)]
    np.testing.assert_allclose(got, truth, rtol=2e-3)


def test_damping_is_identified(fmi):
    import dataclasses
    from plant.description import Link
    damped = dataclasses.replace(fmi, link1=dataclasses.replace(fmi.link1, damping_nms=2e-3))
    lm = linear_modes(damped)
    res = _free_swing(damped, (0.5, -0.75))
    fits = identify_modes(res["t"], res["theta2_deg"])
    np.testing.assert_allclose([m.freq_hz for m in fits],
                               lm.frequencies_hz * np.sqrt(1 - np.asarray(lm.damping_ratios) ** 2), rtol=2e-3)
    np.testing.assert_allclose([m.damping_ratio for m in fits], lm.damping_ratios, rtol=0.05, atol=2e-4)


def test_the_uncertainty_is_the_scatter_of_repeated_measurements(small_swing):
    """Ten noisy copies of one swing (at 25 Hz): the spread of the frequencies they give is what
    each reports as its 1-sigma (within a factor of two), and the combined estimate's sigma is
    smaller than either signal's."""
    rng = np.random.default_rng(5)
    t = small_swing["t"][::2]
    est, sig = [], []
    for _ in range(10):
        x = small_swing["theta2_deg"][::2] + rng.normal(0, 0.05, t.size)
        fits = identify_modes(t, x)
        est.append([m.freq_hz for m in fits])
        sig.append([m.freq_std_hz for m in fits])
    spread = np.std(est, axis=0, ddof=1)
    reported = np.mean(sig, axis=0)
    assert np.all(reported / spread < 2.0) and np.all(spread / reported < 2.0), (spread, reported)
    a = identify_modes(t, small_swing["theta1_deg"][::2] + rng.normal(0, 0.05, t.size))
    b = identify_modes(t, small_swing["theta2_deg"][::2] + rng.normal(0, 0.05, t.size))
    c = combine_modes([a, b])
    assert all(ci.freq_std_hz < min(ai.freq_std_hz, bi.freq_std_hz) for ai, bi, ci in zip(a, b, c))


def test_lost_samples_are_left_out_not_filled(small_swing, fmi):
    t, x = small_swing["t"], small_swing["theta2_deg"].copy()
    rng = np.random.default_rng(2)
    x[rng.choice(t.size, t.size // 5, replace=False)] = np.nan
    x[300:360] = np.nan
    fits = identify_modes(t, x)
    np.testing.assert_allclose([m.freq_hz for m in fits], linear_modes(fmi).frequencies_hz, rtol=1e-3)


def test_identify_cli_reads_a_tracking_csv_with_lost_frames(small_swing, tmp_path, capsys, fmi):
    f = tmp_path / "tracked.csv"
    th1, th2 = small_swing["theta1_deg"].copy(), small_swing["theta2_deg"].copy()
    th2[100:130] = np.nan
    with open(f, "w") as fh:
        fh.write("t_s,theta1_deg,theta2_deg,lost\n")
        for row in zip(small_swing["t"], th1, th2):
            fh.write(f"{row[0]:.6f},{row[1]:.5f},{row[2]:.5f},{4 if np.isnan(row[2]) else 0}\n")
    png = tmp_path / "spectra.png"
    assert cli.main(["identify", str(f), "--json", "--plot", str(png)]) == 0
    assert png.stat().st_size > 0
    out = json.loads(capsys.readouterr().out)
    for key in ("theta1_deg", "theta2_deg"):
        np.testing.assert_allclose(out[key]["frequencies_hz"], linear_modes(fmi).frequencies_hz, rtol=1e-3)
        assert all(s > 0 for s in out[key]["frequencies_std_hz"])


def test_calibrate_from_a_single_angle_csv_without_a_board(small_swing, tmp_path, capsys, fmi):
    f = tmp_path / "payload.csv"
    with open(f, "w") as fh:
        fh.write("t,theta2\n")
        for row in zip(small_swing["t"], small_swing["theta2_deg"]):
            fh.write(f"{row[0]:.6f},{row[1]:.5f}\n")
    out = tmp_path / "cal"
    assert cli.main(["calibrate", str(f), "--preset", "fmi", "-o", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["recording"]["kind"] == "angles" and rep["recording"]["signals"] == ["theta2_deg"]
    np.testing.assert_allclose(rep["modes"]["frequencies_hz"], linear_modes(fmi).frequencies_hz, rtol=1e-3)
    assert rep["flash"] is None and rep["checks"]["passed"]
    from shapers import Shaper
    Shaper.from_json((out / "design.json").read_text())
