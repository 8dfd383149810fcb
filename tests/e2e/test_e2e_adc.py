"""The main job end to end with the paper's joystick: the trapezoid played on an analog stick at
the remote XBee's AD0, sampled by that module (I/O sample frames, AES on both modules), into the
QEMU board paired with the remote and calibrated from the stick's readings; the run's checks
(native replay, residual swing, back to idle) plus independent ones here: every nonzero input
the board accepted is a value of the written ADC-to-Q15 rule for the table's calibration, the
move reached full speed, and the frames were I/O samples from the paired remote only.
No wall-clock checks (the host is loaded in CI).
"""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hil import e2e_run
from host import adc_joystick as aj


@pytest.fixture(scope="module")
def e2e_adc(tmp_path_factory):
    if shutil.which("qemu-system-arm") is None:
        pytest.fail("qemu-system-arm is not installed: run scripts/setup.sh")
    out = tmp_path_factory.mktemp("report")
    code = e2e_run.main(["--port", "emulated", "--emulator", "qemu", "--joystick", "adc", "-o", str(out),
                         "--skip-report-extras"])
    data = json.loads((out / "summary.json").read_text())
    return code, data, out


def test_adc_run_passes_all_checks(e2e_adc):
    code, data, _ = e2e_adc
    failed = {k: v["detail"] for k, v in data["checks"].items() if not v["passed"]}
    assert failed == {}
    assert code == e2e_run.EXIT_OK
    assert data["summary"]["board"] in (2, "MPS2_AN385")


def test_inputs_are_values_of_the_adc_rule(e2e_adc):
    _, data, out = e2e_adc
    j = data["summary"]["joystick"]
    assert j["kind"] == "adc"
    aj.check_calibration(j["adc_centre_lsb"], j["adc_span_lsb"])
    assert j["adc_span_lsb"] > 0
    tel = np.genfromtxt(out / "telemetry.csv", delimiter=",", names=True, dtype=np.int64)
    inp = tel["input_q15"]
    image = set(aj.adc_to_q15(np.arange(0, 1024), j["adc_centre_lsb"], j["adc_span_lsb"]).tolist())
    nz = inp[inp != 0]
    assert nz.size > 400                          # the 2.75 s trapezoid, less its ramps' deadband
    assert set(nz.tolist()) <= image
    assert np.all(np.abs(nz) >= j["deadband_q15"])
    assert nz.max() == 32767                      # the stick's end is past the calibrated span


def test_the_frames_were_io_samples_of_the_paired_remote(e2e_adc):
    _, data, _ = e2e_adc
    s = data["summary"]
    sender, st = s["radio"]["sender"], s["board_status"]
    assert sender["via"].startswith("XBee I/O samples")
    assert sender["io_packets"] >= sender["sent"] * 0.9
    assert s["radio"]["link"]["b"]["aes_dropped"] == 0            # both modules have the key
    assert st["radio_foreign"] == 0 and st["radio_broadcast"] == 0 and st["radio_dropped"] == 0
