"""``python -m plant spatial``: the three-dimensional payload from the command line, and the
named two-axis moves (plant.spatial.travel_move)."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from plant import preset
from plant.cli import main
from plant.profiles import trapezoid_profile
from plant.spatial import SlewMove, residual_swing_3d_deg, simulate_spatial, travel_move


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_a_diagonal_move_is_written_as_the_library_computes_it(tmp_path, capsys):
    out = tmp_path / "d.csv"
    assert main(["spatial", "--preset", "fmi", "--move", "diagonal", "--heading", "30", "--t-end", "4",
                 "--dt", "0.05", "-o", str(out)]) == 0
    head, data = read_csv(out)
    assert head == ["t_s", "theta1_x_deg", "theta1_y_deg", "theta2_x_deg", "theta2_y_deg"]
    t = np.arange(81) * 0.05
    px, py = travel_move("diagonal", trapezoid_profile(0.8, 1.0, 0.25), heading_deg=30.0)
    ref = simulate_spatial(preset("fmi"), t, profile_x=px, profile_y=py)
    assert data[:, 0] == pytest.approx(t, abs=1e-12)
    for k, name in enumerate(head[1:], start=1):
        assert data[:, k] == pytest.approx(ref[name], abs=1e-7)
    # the summary is the residual after the move's end, from the same run
    err = capsys.readouterr().err
    resid = residual_swing_3d_deg(ref, px.end_time_s)
    for name, value in resid.items():
        assert f"{name[:-4]} {value:.3f}" in err
    assert np.max(np.abs(data[:, 2])) > 0.5 and np.max(np.abs(data[:, 1])) > np.max(np.abs(data[:, 2]))


def test_slewing_writes_radial_and_tangential_planes(tmp_path, capsys):
    out = tmp_path / "s.csv"
    assert main(["spatial", "--preset", "hydraulic", "--move", "slew", "--slew-radius", "3", "--accel", "0.4",
                 "--speed", "0.5", "--cruise", "1", "--t-end", "8", "--dt", "0.1", "-o", str(out)]) == 0
    head, data = read_csv(out)
    assert head == ["t_s", "theta1_radial_deg", "theta1_tangential_deg", "theta2_radial_deg", "theta2_tangential_deg"]
    slew = SlewMove(3.0, trapezoid_profile(0.4 / 3, 0.5 / 3, 1.0))
    ref = simulate_spatial(preset("hydraulic"), data[:, 0], slew=slew)
    assert data[:, 1] == pytest.approx(ref["theta1_radial_deg"], abs=1e-7)
    assert data[:, 4] == pytest.approx(ref["theta2_tangential_deg"], abs=1e-7)
    assert "theta1_radial" in capsys.readouterr().err


def test_hoisting_adds_the_length(tmp_path):
    out = tmp_path / "h.csv"
    assert main(["spatial", "--preset", "bay", "--move", "l", "--accel", "0.3", "--speed", "0.6", "--hoist", "5.5:4",
                 "--t-end", "30", "--dt", "0.5", "-o", str(out)]) == 0
    head, data = read_csv(out)
    assert head[-1] == "length_m" and data[0, -1] == pytest.approx(5.5) and data[-1, -1] == pytest.approx(4.0)


@pytest.mark.parametrize("argv, message", [
    (["--move", "slew"], "--slew-radius"),
    (["--move", "slew", "--slew-radius", "-1"], "--slew-radius"),
    (["--theta0", "90", "0", "0", "0"], "--theta0"),
    (["--heading", "nan"], "heading_deg"),
    (["--t-end", "0"], "--t-end"),
    (["--dt", "1e-9", "--t-end", "100"], "output samples"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(["spatial", "--preset", "fmi", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]


def test_the_named_moves():
    base = trapezoid_profile(0.8, 1.0, 0.25)
    px, py = travel_move("x", base)
    assert px is base and py is None
    px, py = travel_move("y", base)
    assert px is None and py is base
    px, py = travel_move("l", base)
    end = base.end_time_s
    assert float(py.velocity(end - 1e-9)) == 0.0 and float(py.position(end + 10.0)) == pytest.approx(1.5)
    assert float(py.velocity(end + 0.5)) == pytest.approx(float(base.velocity(0.5)))
    _, py = travel_move("l", base, y_delay_s=0.0)
    assert py is base
    px, py = travel_move("diagonal", base, heading_deg=-120.0)
    assert float(px.position(10.0)) == pytest.approx(1.5 * math.cos(math.radians(-120.0)))
    assert float(py.position(10.0)) == pytest.approx(1.5 * math.sin(math.radians(-120.0)))
    with pytest.raises(ValueError, match="move must be one of"):
        travel_move("z", base)
    with pytest.raises(ValueError, match="y_delay_s"):
        travel_move("l", base, y_delay_s=-1.0)
