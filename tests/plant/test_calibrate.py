"""Issue 18's done-when, in CI: from a synthetic 60 fps video of the Table 1 crane's unshaped
trapezoid, ``plant calibrate`` gives both modes within 0.5 %, designs, and flashes the
emulated (QEMU) board through host.design_and_flash; a second synthetic video of the move
shaped by that table (the paper's trapezoid through the firmware's C core) gives a residual
vibration of at most 5 % per link by the paper's metric, measured by ``plant residual``.

The residual's unshaped reference is the same board with the one-tap table and the same
qualify time (a third video), as the HIL defines it (docs/hil.md): the gate accepts a move
with one step, which both runs then share; against the ungated trapezoid the step's own swing
would count as the shaper's (link 1: 5.0 % instead of 4.6 %)."""
import json
from pathlib import Path

import numpy as np
import pytest

from plant import cli, linear_modes
from plant.identify import identify_modes
from plant.metrics import residual_swing_deg

#: The paper's claim (and issue 18's bound): shaped residual at most 5 % of the unshaped.
RESIDUAL_MAX_PCT = 5.0
MODE_ERROR_MAX = 0.005
SHAPED_DURATION_S = 9.0       # the move ends at 4.4 s: 4.6 s of residual swing
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def calibrated(unshaped_video_60, tmp_path_factory, fmi):
    out = tmp_path_factory.mktemp("calibrate")
    import io
    import contextlib
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli.main(["calibrate", str(unshaped_video_60.path), "--preset", "fmi", "-o", str(out),
                         "--port", "emulated", "--json"])
    assert code == 0
    return out, json.loads(buf.getvalue())


def test_modes_within_half_a_percent(calibrated, unshaped_video_60, fmi):
    _, rep = calibrated
    got = rep["modes"]["frequencies_hz"]
    np.testing.assert_allclose(got, linear_modes(fmi).frequencies_hz, rtol=MODE_ERROR_MAX)
    # independent: the same identification on the simulation's own angles, from the stop
    stop = rep["recording"]["stop_s"]
    for k in range(2):
        truth = [m.freq_hz for m in identify_modes(unshaped_video_60.t_s, unshaped_video_60.theta_deg[:, k],
                                                   start_s=stop)]
        np.testing.assert_allclose(got, truth, rtol=5e-4)
    assert all(0 < s < 1e-2 for s in rep["modes"]["frequencies_std_hz"])
    # docs/measure.md quotes these (tools/make_measure_figures.py renders the same video)
    doc = (ROOT / "docs" / "measure.md").read_text()
    assert f"{got[0]:.4f} Hz" in doc and f"{got[1]:.4f} Hz" in doc


def test_the_design_is_checked_and_flashed(calibrated):
    out, rep = calibrated
    assert rep["checks"]["passed"]
    assert max(rep["design"]["table"]["worst_v"]) <= rep["design"]["vtol"] + 1e-12
    assert rep["flash"]["written"] and rep["flash"]["target"] == "port"
    assert rep["flash"]["table"]["tick_us"] == rep["design"]["table"]["tick_us"]
    for name in ("design.json", "modes.json", "report.md", "spectrum.png", "sensitivity.png",
                 "residual_prediction.png", "tracking.csv"):
        assert (out / name).stat().st_size > 0, name
    assert any((out / "preview").glob("frame_*.png"))
    report = (out / "report.md").read_text()
    assert "Flashed to emulated" in report and "![spectrum](spectrum.png)" in report


def test_calibrate_json_speaks_the_project_vocabulary(calibrated):
    from crane_shaper.vocab import check_keys
    _, rep = calibrated
    assert check_keys(rep["modes"], "modes") == []
    for sig in rep["modes"]["signals"].values():
        assert check_keys(sig, "modes") == []
    assert all(check_keys(b, "band") == [] for b in rep["design"]["bands"])
    assert check_keys(rep["design"]["shaper"], "shaper") == []
    assert check_keys(rep["design"]["table"], "table") == []


def test_design_json_is_what_design_and_flash_takes(calibrated):
    from host import design_and_flash
    import io
    out, rep = calibrated
    buf = io.StringIO()
    code = design_and_flash.main(["--shaper", str(out / "design.json"), "--dry-run", "--json"], out=buf,
                                 err=io.StringIO())
    assert code == 0
    dry = json.loads(buf.getvalue())
    assert dry["table"]["delays_ticks"] == rep["flash"]["table"]["delays_ticks"]
    assert dry["table"]["gains_q"] == rep["flash"]["table"]["gains_q"]


def test_shaped_move_video_residual_at_most_5_percent(calibrated, fmi, tmp_path, capsys):
    from video_render import render_board_move, shaped_table, unshaped_table
    out, rep = calibrated
    shaped, move = render_board_move(tmp_path / "shaped60.mp4", shaped_table(out / "design.json"), fmi,
                                     SHAPED_DURATION_S, seed=2)
    # the firmware ran the very table the board confirmed
    assert move["design"]["table"]["delays_ticks"] == rep["flash"]["table"]["delays_ticks"]
    assert move["design"]["table"]["gains_q"] == rep["flash"]["table"]["gains_q"]
    unshaped, ref = render_board_move(tmp_path / "unshaped60.mp4", unshaped_table(), fmi, SHAPED_DURATION_S,
                                      seed=3)
    plot = tmp_path / "fig23.png"
    code = cli.main(["residual", str(unshaped.path), str(shaped.path), "--json", "--plot", str(plot)])
    assert code == 0
    res = json.loads(capsys.readouterr().out)
    assert res["signals"] == ["theta1_deg", "theta2_deg"]
    assert max(res["residual_pct"]) <= RESIDUAL_MAX_PCT, res
    doc = (ROOT / "docs" / "measure.md").read_text()
    assert "{:.2f} % (link 1)\nand {:.2f} % (link 2), tracked".format(*res["residual_pct"]) in doc
    assert plot.stat().st_size > 0
    # independent: the residual swing of the true angles after each board's last nonzero command
    for label, m in (("shaped", move), ("unshaped", ref)):
        nz = np.flatnonzero(m["command_q15"])
        t_stop = m["t"][nz[-1] + 1]
        assert res["stop_s"][label] == pytest.approx(t_stop, abs=0.1)
        truth = residual_swing_deg(m["t"], m["theta"], t_stop_s=t_stop)
        # the peak of |angle| picks the largest tracking error near it: 3x the angle RMS
        np.testing.assert_allclose(res["residual_deg"][label], truth, atol=0.1)
