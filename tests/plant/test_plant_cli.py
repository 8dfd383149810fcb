"""``python -m plant``: each subcommand's text and JSON output, its documented defaults, and the
bad inputs that exit 2 with a message naming the item (docs/cli.md).

References: the errata (Table 1 crane 1.1007 / 2.8163 Hz, mode ratios +1.48 / -2.66, the
paper trapezoid's 1.5 m travel and residual swing of about 15.1 and 23.6 deg), the closed form
of two equal point masses on equal massless rods (w^2 = (g/l)(2 -+ sqrt 2), chi = +-sqrt 2), the
defaults each ``--help`` states, and the modes schema of docs/cli.md.
"""
import json
from pathlib import Path

import numpy as np
import pytest

import plant.identify
import plant.maps
from plant.cli import main

FMI_LINKS = """
[link1]
length_m = 0.165
com_m = 0.0825
mass_kg = 0.09912
inertia_kgm2 = 2.26875e-4
[link2]
length_m = 0.14
com_m = 0.070
mass_kg = 0.07434
inertia_kgm2 = 1.21422e-4
"""

POINT_MASSES = """
[link1]
length_m = 0.7
com_m = 0.7
mass_kg = 1.0
inertia_kgm2 = 0.0
[link2]
length_m = 0.7
com_m = 0.7
mass_kg = 1.0
inertia_kgm2 = 0.0
"""

def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# ----------------------------------------------------------------------------- modes


def test_modes_text_lists_frequency_ratio_and_participation(capsys):
    code, out, _ = run(capsys, ["modes"])                       # default: --preset fmi
    assert code == 0
    lines = out.splitlines()
    assert lines == ["mode 1: 1.1007 Hz  mode ratio +1.476  participation 0.8849",
                     "mode 2: 2.8163 Hz  mode ratio -2.661  participation 0.1151"]


def test_modes_json_of_a_crane_file_has_both_models_and_its_name(tmp_path, capsys):
    code, out, _ = run(capsys, ["modes", "--crane", write(tmp_path, "table1.toml", FMI_LINKS), "--json"])
    d = json.loads(out)
    assert code == 0 and d["crane"] == "table1"
    np.testing.assert_allclose(d["frequencies_hz"], [1.1007, 2.8163], atol=5e-5)
    np.testing.assert_allclose(d["multibody_frequencies_hz"], d["frequencies_hz"], rtol=1e-6)
    assert d["damping_ratios"] == [0.0, 0.0] and sum(d["participation"]) == pytest.approx(1.0)


def test_modes_of_point_masses_skip_the_multibody_model(tmp_path, capsys):
    # equal point masses on equal massless rods: w^2 = (g/l)(2 -+ sqrt 2), chi = +-sqrt 2
    code, out, _ = run(capsys, ["modes", "--crane", write(tmp_path, "pm.toml", POINT_MASSES), "--json"])
    d = json.loads(out)
    assert code == 0 and "multibody_frequencies_hz" not in d
    w = np.sqrt(9.81 / 0.7 * np.array([2 - np.sqrt(2), 2 + np.sqrt(2)]))
    np.testing.assert_allclose(d["frequencies_hz"], w / (2 * np.pi), rtol=1e-12)
    np.testing.assert_allclose(d["mode_ratios"], [np.sqrt(2), -np.sqrt(2)], rtol=1e-12)
    # one point-mass link (either one) is enough to leave the multibody model out
    rod = "length_m = 0.7\ncom_m = 0.35\nmass_kg = 1.0\ninertia_kgm2 = 0.04\n"
    point = "length_m = 0.7\ncom_m = 0.7\nmass_kg = 1.0\ninertia_kgm2 = 0.0\n"
    for name, l1, l2 in (("pm1.toml", point, rod), ("pm2.toml", rod, point)):
        code, out, _ = run(capsys, ["modes", "--crane", write(tmp_path, name, f"[link1]\n{l1}[link2]\n{l2}"), "--json"])
        assert code == 0 and "multibody_frequencies_hz" not in json.loads(out)


def test_modes_text_of_a_multibody_file_has_no_participation(tmp_path, capsys, table1_bodies_toml):
    code, out, _ = run(capsys, ["modes", "--crane", write(tmp_path, "mb.toml", table1_bodies_toml)])
    assert code == 0
    assert out.splitlines() == ["mode 1: 1.1007 Hz  mode ratio +1.476", "mode 2: 2.8163 Hz  mode ratio -2.661"]


def test_deprecated_positional_crane_warns_and_cannot_be_doubled(tmp_path, capsys):
    path = write(tmp_path, "c.toml", FMI_LINKS)
    code, out, err = run(capsys, ["modes", path, "--json"])
    assert code == 0 and json.loads(out)["crane"] == "c"
    assert f"warning: the positional crane file is deprecated; use --crane {path}" in err
    code, _, err = run(capsys, ["modes", path, "--crane", path])
    assert code == 2 and "error: give the crane file once" in err


# ----------------------------------------------------------------------------- simulate


def test_simulate_defaults_are_the_documented_paper_move(tmp_path, capsys):
    # defaults (help): 0.8 m/s^2, 1 m/s, 0.25 s cruise, 20 s, output every 1/60 s, Baumgarte 20;
    # errata: 1.5 m of travel, then about 15.1 deg (link 1) and 23.6 deg (link 2) of residual swing
    out_d = tmp_path / "default.csv"
    code, _, err = run(capsys, ["simulate", "-o", str(out_d)])
    assert code == 0
    rows = out_d.read_text().splitlines()
    assert rows[0] == "t_s,x_m,v_mps,theta1_deg,theta2_deg"
    data = np.loadtxt(out_d, delimiter=",", skiprows=1)
    assert data.shape == (1201, 5)
    np.testing.assert_allclose(data[:, 0], np.arange(1201) / 60.0, atol=1e-7)
    assert data[-1, 1] == pytest.approx(1.5, abs=1e-9) and abs(data[-1, 2]) < 1e-9
    resid = [float(v) for v in err.split("residual swing (deg): ")[1].split(";")[0].split(",")]
    assert resid == pytest.approx([15.1, 23.6], abs=0.1)
    assert "peak during move (deg): " in err and "max constraint violation" in err
    out_e = tmp_path / "explicit.csv"
    code, _, err_e = run(capsys, ["simulate", "--preset", "fmi", "-o", str(out_e), "--accel", "0.8", "--speed", "1",
                                  "--cruise", "0.25", "--t-end", "20", "--dt", repr(1 / 60), "--baumgarte", "20"])
    assert code == 0 and out_e.read_text() == out_d.read_text() and err_e == err


def test_simulate_writes_csv_to_stdout_and_no_summary_before_the_stop(capsys):
    # --t-end at the end of the move (2.75 s): no sample after the stop, so no residual line
    code, out, err = run(capsys, ["simulate", "--t-end", "2.75", "--dt", "0.25"])
    assert code == 0 and "residual" not in err
    rows = out.splitlines()
    assert rows[0] == "t_s,x_m,v_mps,theta1_deg,theta2_deg" and len(rows) == 1 + 12
    assert rows[-1].split(",")[:2] == ["2.75", "1.5"]


def test_simulate_theta0_and_servo_are_used(tmp_path, capsys):
    # starting from 10 deg / -5 deg; a servo with a 0.2 s lag trails the ideal trolley
    out = tmp_path / "s.csv"
    assert main(["simulate", "--t-end", "1", "--dt", "0.5", "--theta0", "10", "-5", "--servo-tau", "0.2",
                 "-o", str(out)]) == 0
    d = np.loadtxt(out, delimiter=",", skiprows=1)
    assert d[0, 3:].tolist() == [10.0, -5.0]
    # a first-order lag behind a 0.8 m/s^2 ramp: v(1 s) = 0.8 (1 - 0.2 (1 - e^-5))
    assert d[-1, 2] == pytest.approx(0.8 * (1 - 0.2 * (1 - np.exp(-5.0))), rel=1e-6)


@pytest.mark.parametrize("argv, msg", [
    (["--t-end", "0"], "--t-end must be positive, got 0.0"),
    (["--dt", "-0.1"], "--dt must be positive, got -0.1"),
    (["--servo-tau", "-0.01"], "--servo-tau must not be negative, got -0.01"),
])
def test_simulate_bad_numbers_exit_2(capsys, argv, msg):
    code, out, err = run(capsys, ["simulate"] + argv)
    assert code == 2 and f"error: {msg}" in err and out == ""


def test_simulate_theta0_needs_a_two_link_crane(tmp_path, capsys, table1_bodies_toml):
    mb = write(tmp_path, "mb.toml", table1_bodies_toml)
    code, _, err = run(capsys, ["simulate", "--crane", mb, "--theta0", "1", "0", "--t-end", "0.1"])
    assert code == 2 and "--theta0 needs a two-link crane description" in err
    code, out, _ = run(capsys, ["simulate", "--crane", mb, "--t-end", "0.5", "--dt", "0.25"])
    assert code == 0 and len(out.splitlines()) == 4


def test_simulate_servo_tau_zero_is_allowed(capsys):
    code, out, _ = run(capsys, ["simulate", "--t-end", "0.5", "--dt", "0.25", "--servo-tau", "0"])
    assert code == 0 and out.splitlines()[-1].split(",")[2] == "0.4"   # v = 0.8 m/s^2 x 0.5 s


def test_shaper_file_errors_name_the_file(tmp_path, capsys):
    missing = tmp_path / "none.json"
    code, _, err = run(capsys, ["simulate", "--shaper", str(missing)])
    assert code == 2 and f"--shaper: cannot read {missing}" in err
    for text in ("not json", json.dumps({"amplitudes": [1.0]}), json.dumps({"amplitudes": [[1.0], [1, 2]], "times_s": [0.0]})):
        code, _, err = run(capsys, ["simulate", "--shaper", write(tmp_path, "s.json", text)])
        assert code == 2 and "must be JSON with 'amplitudes' and 'times_s' lists" in err
    code, _, err = run(capsys, ["simulate", "--shaper", write(tmp_path, "s.json", json.dumps(
        {"amplitudes": [0.5, 0.5], "times_s": [0.0, 0.0]}))])
    assert code == 2 and "is not a valid shaper" in err


# ----------------------------------------------------------------------------- identify


def swing_csv(tmp_path):
    # two damped modes: 1.1 Hz with damping ratio 0.002, 2.8 Hz with 0.004 (damped frequencies
    # f sqrt(1 - z^2), within 1e-5 of f)
    t = np.arange(1200) / 60.0
    w1, w2 = 2 * np.pi * 1.1, 2 * np.pi * 2.8
    m1 = np.exp(-0.002 * w1 * t) * np.cos(w1 * np.sqrt(1 - 0.002 ** 2) * t)
    m2 = np.exp(-0.004 * w2 * t) * np.cos(w2 * np.sqrt(1 - 0.004 ** 2) * t)
    th1 = 3.0 * m1 + 1.0 * m2
    th2 = 4.0 * m1 - 2.0 * m2
    p = tmp_path / "swing.csv"
    np.savetxt(p, np.column_stack([t, th1, th2]), delimiter=",", header="t_s,theta1_deg,theta2_deg", comments="")
    return str(p)


def test_identify_text_and_defaults(tmp_path, capsys):
    # default: 2 modes per signal (help); the known tones of the synthetic swing come back
    code, out, _ = run(capsys, ["identify", swing_csv(tmp_path)])
    assert code == 0
    lines = out.splitlines()
    assert len(lines) == 4
    assert lines[0] == "theta1_deg mode 1: 1.1000 Hz, damping ratio 0.0020, amplitude 3.000 deg"
    assert lines[1] == "theta1_deg mode 2: 2.8000 Hz, damping ratio 0.0040, amplitude 1.000 deg"
    assert lines[3] == "theta2_deg mode 2: 2.8000 Hz, damping ratio 0.0040, amplitude 2.000 deg"


def test_identify_json_one_mode_rect_window(tmp_path, capsys):
    code, out, _ = run(capsys, ["identify", swing_csv(tmp_path), "--n-modes", "1", "--window", "rect", "--json"])
    d = json.loads(out)
    assert code == 0 and set(d) == {"theta1_deg", "theta2_deg"}
    for key, amp in (("theta1_deg", 3.0), ("theta2_deg", 4.0)):
        assert d[key]["mode_ratios"] is None
        # one mode fitted to a two-tone signal: the stronger tone, slightly biased by the other
        assert d[key]["frequencies_hz"] == [pytest.approx(1.1, abs=1e-3)]
        assert d[key]["amplitudes_deg"] == [pytest.approx(amp, rel=2e-2)]
        assert len(d[key]["damping_ratios"]) == 1


def test_identify_bad_file_exits_2(tmp_path, capsys):
    code, _, err = run(capsys, ["identify", str(tmp_path / "none.csv")])
    assert code == 2 and "error: cannot read" in err


# ----------------------------------------------------------------------------- maps and bands


def test_maps_prints_every_path_written(tmp_path, capsys, monkeypatch):
    seen = []

    def fake_write_maps(out_dir):
        seen.append(out_dir)
        return [Path(out_dir) / "a.csv", Path(out_dir) / "b.png"]

    monkeypatch.setattr(plant.maps, "write_maps", fake_write_maps)
    code, out, _ = run(capsys, ["maps", "-o", str(tmp_path)])
    assert code == 0 and seen == [str(tmp_path)]
    assert out.splitlines() == [str(tmp_path / "a.csv"), str(tmp_path / "b.png")]


def test_bands_json_and_text_with_each_modes_damping(tmp_path, capsys, monkeypatch):
    # the bands come from amplitude_bands (replaced here: its physics is tested in test_identify);
    # the damping of each band is the mode's own linear damping ratio
    calls = []

    def fake_bands(crane, max_amplitude_deg):
        calls.append((crane.name, max_amplitude_deg))
        return [(1.05, 1.10), (2.2, 2.8)]

    monkeypatch.setattr(plant.identify, "amplitude_bands", fake_bands)
    damped = FMI_LINKS.replace("inertia_kgm2 = 1.21422e-4", "inertia_kgm2 = 1.21422e-4\ndamping_nms = 1e-3")
    path = write(tmp_path, "damped.toml", damped)
    code, out, _ = run(capsys, ["bands", "--crane", path, "--json"])
    d = json.loads(out)
    assert code == 0 and calls == [("damped", 40.0)]          # default 40 deg (help)
    assert d["max_amplitude_deg"] == 40.0
    from plant import linear_modes, load_crane
    z = linear_modes(load_crane(path)).damping_ratios
    assert all(v > 0 for v in z)
    assert d["bands"] == [{"low_hz": 1.05, "high_hz": 1.10, "damping": pytest.approx(z[0], rel=1e-12)},
                          {"low_hz": 2.2, "high_hz": 2.8, "damping": pytest.approx(z[1], rel=1e-12)}]
    code, out, _ = run(capsys, ["bands", "--max-amplitude-deg", "12.5"])
    assert code == 0 and calls[-1] == ("fmi", 12.5)
    assert out.splitlines() == ["mode 1: 1.0500 .. 1.1000 Hz", "mode 2: 2.2000 .. 2.8000 Hz"]


def test_bands_needs_a_two_link_crane(tmp_path, capsys, table1_bodies_toml):
    code, _, err = run(capsys, ["bands", "--crane", write(tmp_path, "mb.toml", table1_bodies_toml)])
    assert code == 2 and "error: bands needs a two-link crane description" in err


def test_identify_plot_range_uses_the_record_length(tmp_path, capsys, monkeypatch):
    # a record from t = 100 s to 160 s at 100 Hz: 60 s long (the 20-bin floor of the x range is
    # 20 / 60 s), whatever its start time
    seen = []
    real = plant.identify.spectrum_xlim_hz

    def spy(peaks, fs, record_s):
        seen.append((list(peaks), fs, record_s))
        return real(peaks, fs, record_s)

    monkeypatch.setattr(plant.identify, "spectrum_xlim_hz", spy)
    t = 100.0 + np.arange(6001) * 0.01
    x = np.cos(2 * np.pi * 0.1 * (t - 100.0))
    p = tmp_path / "late.csv"
    np.savetxt(p, np.column_stack([t, x, 2 * x]), delimiter=",", header="t_s,theta1_deg,theta2_deg", comments="")
    assert main(["identify", str(p), "--n-modes", "1", "--json", "--plot", str(tmp_path / "late.png")]) == 0
    est = json.loads(capsys.readouterr().out)
    (peaks, fs, record_s), = seen
    assert record_s == pytest.approx(60.0) and fs == pytest.approx(100.0)
    assert peaks == est["theta1_deg"]["frequencies_hz"] + est["theta2_deg"]["frequencies_hz"]


@pytest.mark.parametrize("argv", [[], ["maps"]])
def test_a_missing_subcommand_or_maps_folder_is_a_usage_error(argv, capsys):
    # argparse usage errors exit 2 (docs/cli.md), never a traceback
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "required" in capsys.readouterr().err


def test_simulate_summary_from_one_sample_after_the_stop(capsys):
    # the move stops at 2.75 s; a run to 3 s in steps of 0.25 s has one sample after it
    code, _, err = run(capsys, ["simulate", "--t-end", "3", "--dt", "0.25"])
    assert code == 0 and "residual swing (deg): " in err
