"""The calibrate workflow takes the actuator from the crane file (issue 19): with a valve in the
crane's ``[actuator]`` the calibrated table compensates it (the block, taps within its rate
limit), ``actuator.toml`` is written beside ``design.json``, and the flash carries the block to
the board (``design_and_flash --actuator``); ``--no-compensation`` leaves it out. A CSV of a free
swing at the crane model's own two modes is the recording (fast: no video)."""
import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

import plant
from host.actuator import actuator_from_file, actuator_toml, compensation_block
from plant import cli, linear_modes

VALVE = plant.preset("hydraulic").actuator
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def valve_crane(tmp_path_factory):
    d = tmp_path_factory.mktemp("valve")
    crane_file = d / "fmi-valve.toml"
    crane_file.write_text((ROOT / "plant" / "presets" / "fmi.toml").read_text() + "\n" + actuator_toml(VALVE))
    f1, f2 = (float(f) for f in linear_modes(plant.load_crane(crane_file)).frequencies_hz)
    t = np.arange(0, 20, 1 / 50)
    th1 = 3.0 * np.exp(-0.01 * 2 * np.pi * f1 * t) * np.cos(2 * np.pi * f1 * t) \
        + 0.6 * np.exp(-0.01 * 2 * np.pi * f2 * t) * np.cos(2 * np.pi * f2 * t)
    th2 = 4.0 * np.exp(-0.01 * 2 * np.pi * f1 * t) * np.cos(2 * np.pi * f1 * t) \
        - 1.1 * np.exp(-0.01 * 2 * np.pi * f2 * t) * np.cos(2 * np.pi * f2 * t)
    rec = d / "swing.csv"
    rec.write_text("t_s,theta1_deg,theta2_deg\n" + "".join(f"{a:.4f},{b:.5f},{c:.5f}\n" for a, b, c in zip(t, th1, th2)))
    return crane_file, rec, (f1, f2)


def _calibrate(crane_file, rec, out, *extra):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli.main(["calibrate", str(rec), "--crane", str(crane_file), "-o", str(out), "--json", *extra])
    assert code == 0
    return json.loads(buf.getvalue())


def test_calibrate_compensates_the_crane_files_valve_and_flashes_it(valve_crane, tmp_path):
    crane_file, rec, (f1, f2) = valve_crane
    rep = _calibrate(crane_file, rec, tmp_path, "--port", "emulated", "--emulator", "native")
    modes = rep["modes"]["frequencies_hz"]
    assert modes == pytest.approx([f1, f2], rel=2e-3)
    block = dict(compensation_block(VALVE, 5000))
    assert rep["design"]["actuators"] == [block]
    assert actuator_from_file(tmp_path / "actuator.toml") == VALVE
    # the flashed table is the same design, carrying the block, within the rate limit
    assert rep["flash"]["written"] and rep["flash"]["actuators"] == [block]
    assert rep["flash"]["table"]["delays_ticks"] == rep["design"]["table"]["delays_ticks"]
    g = rep["design"]["table"]["gains_q"]
    scale = max(block["scale_pos_q15"], block["scale_neg_q15"])
    assert max(g) * scale * 32767 <= block["rate_q15_per_tick"] * 32768 * 32768
    assert rep["checks"]["passed"]
    report = (tmp_path / "report.md").read_text()
    assert "Actuator compensation" in report and "rate limit 2047 Q15" in report


def test_no_compensation_leaves_the_output_stage_alone(valve_crane, tmp_path):
    crane_file, rec, _ = valve_crane
    rep = _calibrate(crane_file, rec, tmp_path, "--no-compensation")
    assert rep["design"]["actuators"] is None and not (tmp_path / "actuator.toml").exists()
    assert "--actuator" not in (tmp_path / "report.md").read_text()
