"""The main job end to end on the QEMU board: design, flash over UART0, trapezoid through the
emulated XBee link into UART1, telemetry recorded, native replay, crane response, timing.

The run's own checks are re-done here independently: the board's output is compared with a
reference convolution computed in Python from the recorded input (not the C code), and the
residual swing of the unshaped reference with the errata's published values.
"""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hil import e2e_run
from hil.firmware import accepted_input, reference_output


@pytest.fixture(scope="module")
def e2e_qemu(tmp_path_factory):
    if shutil.which("qemu-system-arm") is None:
        pytest.fail("qemu-system-arm is not installed: run scripts/setup.sh")
    out = tmp_path_factory.mktemp("report")
    code = e2e_run.main(["--port", "emulated", "--emulator", "qemu", "-o", str(out),
                         "--skip-report-extras"])
    data = json.loads((out / "summary.json").read_text())
    return code, data, out


def test_run_passes_all_checks(e2e_qemu):
    code, data, _ = e2e_qemu
    failed = {k: v["detail"] for k, v in data["checks"].items() if not v["passed"]}
    assert failed == {}
    assert code == e2e_run.EXIT_OK


def test_the_radio_lines_lost_no_character_at_the_default_rates(e2e_qemu):
    """The joystick sends 8N2 at 115200 into module A (really 111,111), module B sends 8N1 at
    111,111 to the board's UART at its rate: no framing error on either line, either way."""
    _, data, _ = e2e_qemu
    link = data["summary"]["radio"]["link"]
    for side in ("a", "b"):
        assert link[side]["framing_errors"] == 0 and link[side]["host"]["framing_errors"] == 0, link[side]
    assert link["a"]["bytes_in"] > 0 and link["b"]["host"]["bytes_received"] > 0


def test_board_is_the_qemu_image(e2e_qemu):
    _, data, _ = e2e_qemu
    assert data["summary"]["board"] in (2, "MPS2_AN385")


def test_board_output_is_the_exact_convolution_of_its_input(e2e_qemu):
    _, data, out = e2e_qemu
    rec = np.genfromtxt(out / "telemetry.csv", delimiter=",", names=True, dtype=np.int64)
    sh = data["summary"]["table"]
    acc = accepted_input(rec["input_q15"], sh["qualify_ticks"])
    ref = reference_output(acc, sh["delays_ticks"], sh["gains_q"])
    # The move arrived, checked without a timing tolerance: samples that fall due while the
    # board is held up (a loaded host) merge, so how many ticks show input depends on the load;
    # but every received value is one the profile sent, and the full-speed plateau (0.25 s of
    # one value) and both ramps came through.
    profile = e2e_run.operator_profile()
    got = rec["input_q15"][rec["input_q15"] != 0]
    assert set(got.tolist()) <= set(profile.tolist())
    assert got.max() == profile.max()
    peak = int(np.argmax(got))
    assert 0 < got[0] < profile.max() and 0 < got[-1] < profile.max() and 0 < peak < got.size - 1
    assert np.array_equal(ref, rec["output_q15"])
    assert np.array_equal(rec["native_output_q15"], rec["output_q15"])


def test_overrun_count_is_attributed(e2e_qemu):
    _, data, out = e2e_qemu
    s = data["summary"]
    ov = s["overruns"]
    assert ov["overruns"] == s["board_status"]["overruns"]
    # an emulated board keeps the host's time: its waits were measured (hil.host_stalls)
    assert s["host_stalls"] is not None and ov["verdict"] in ("none", "host", "firmware")
    assert ov["explainable"] == s["host_stalls"]["explainable_overruns"]
    assert (ov["verdict"] == "host") == (0 < ov["overruns"] <= ov["explainable"])
    assert ov["text"] in (out / "README.md").read_text()


def test_unshaped_reference_matches_the_errata(e2e_qemu):
    _, data, _ = e2e_qemu
    res = data["summary"]["unshaped"]["residual_deg"]
    # paper-errata.md: unshaped, the Table 1 crane is left swinging about 15.1 and 23.6 deg.
    assert res[0] == pytest.approx(15.1, abs=0.15)
    assert res[1] == pytest.approx(23.6, abs=0.15)
    assert data["summary"]["unshaped"]["travel_m"] == pytest.approx(1.5, abs=1e-6)


def test_shaped_residual_is_small_and_the_report_is_written(e2e_qemu):
    _, data, out = e2e_qemu
    pct = data["summary"]["residual_pct_of_unshaped"]
    assert max(pct) <= 5.0
    readme = (out / "README.md").read_text()
    for name in ("response.png", "sensitivity.png", "fft.png", "telemetry.csv", "response.csv"):
        assert (out / name).stat().st_size > 0
    assert "## Checks" in readme and "FAIL" not in readme


def test_two_axis_move_board_is_the_convolution_on_every_axis(e2e_qemu):
    # issue 15: after the one-axis trapezoid, the trapezoid at 35 deg through the same radio: the
    # board's output of every axis is the exact convolution (computed here, not by the C code) of
    # that axis's accepted input, the native build agrees, both travel axes moved, the hoist did
    # not, and the residual is within 5 % in x and y
    _, data, out = e2e_qemu
    two = data["summary"]["two_axis"]
    assert two["axes"] == 3 and two["native_mismatches"] == [0, 0, 0] and two["missing"] == 0
    rec = np.genfromtxt(out / "telemetry_two_axis.csv", delimiter=",", names=True, dtype=np.int64)
    sh = data["summary"]["table"]
    for axis in ("bridge", "trolley", "hoist"):
        acc = accepted_input(rec[f"input_q15_{axis}"], sh["qualify_ticks"])
        assert np.array_equal(reference_output(acc, sh["delays_ticks"], sh["gains_q"]), rec[f"output_q15_{axis}"])
    prof = e2e_run.two_axis_profile()
    for a, axis in enumerate(("bridge", "trolley")):
        got = rec[f"input_q15_{axis}"][rec[f"input_q15_{axis}"] != 0]
        assert got.size > 0 and set(got.tolist()) <= set(prof[:, a].tolist()) and got.max() == prof[:, a].max()
    assert not rec["input_q15_hoist"].any() and not rec["output_q15_hoist"].any()
    assert prof[:, 1].max() / prof[:, 0].max() == pytest.approx(np.tan(np.radians(35.0)), rel=2e-3)
    pct = two["residual_pct"]
    assert len(pct) == 4 and max(pct.values()) <= 5.0, pct
    # the percentages are of a real swing: degrees (3.95 to 9.9 deg on a loaded host, where the
    # real-time radio bunches samples and the accepted trapezoid ramps more slowly; above 5 on a
    # quiet one), against hil.axes.MIN_REFERENCE_DEG = 0.05 deg for "no swing to reduce"
    assert min(two["unshaped_deg"].values()) > 2.0, two["unshaped_deg"]
