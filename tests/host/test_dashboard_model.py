"""host.dashboard without a browser: what the page shows of a table, checked against independent
computations (the sensitivity from the taps' closed form, the residual from the C firmware in
the HIL loop), the recorder, the access rules and the command line's exit codes."""
from __future__ import annotations

import dataclasses
import io
import json
import os
import socket
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from host import table as tb
from host import wire
from host.dashboard import cli, model
from host.dashboard.server import Access
from host.dashboard.session import Recorder, record_columns, sample_row
from host.design import default_limits, design_spec
from host.plan import checked_design


@pytest.fixture(scope="module")
def fmi_design():
    return checked_design(design_spec(crane="fmi"), default_limits(wire.DEFAULT_TICK_US))


def test_table_view_is_the_designs_table(fmi_design):
    d = fmi_design
    v = model.table_view(d.encode(7), d.tick_us)
    [t] = v["tables"]
    assert v["sequence"] == 7 and v["num_tables"] == 1
    assert t["num_taps"] == d.num_taps and t["delays_ticks"] == [int(x) for x in d.quantized.delays_ticks]
    assert t["duration_s"] == pytest.approx(d.duration_s)
    assert v["qualify_ticks"] == d.qualify_ticks and v["dead_time_ticks"] == d.dead_time_ticks
    assert v["dead_time_s"] == pytest.approx(d.dead_time_s)
    assert sum(t["gains_q15"]) == 1 << 15 and v["flags"] == []
    # the firmware's built-in default (NO_DRIVE) names its flag
    nd = tb.encode_table([0], [32768], flags=wire.TABLE_FLAGS["NO_DRIVE"])
    assert model.table_view(nd, 5000)["flags"] == ["NO_DRIVE"]
    with pytest.raises(ValueError):
        model.table_view(b"\x00" * 10, 5000)


def test_sensitivity_is_the_closed_form_of_the_taps(fmi_design):
    """V(f) = |sum_i A_i exp(j 2 pi f t_i)| for an undamped mode, from the raw table bytes,
    and at most the design's verified worst V inside the crane's bands."""
    image = fmi_design.encode(1)
    raw = tb.decode_table(image)
    a = np.array(raw["gains_q15"], float) / 32768.0
    t = np.array(raw["delays_ticks"], float) * 5e-3
    view = model.table_view(image, 5000)
    bands = model.crane_mode_bands_hz("fmi")["bands_hz"]
    f = model.frequency_grid_hz(bands)
    [v] = model.sensitivity_curves(view, f)
    expected = np.abs(np.exp(2j * np.pi * f[:, None] * t[None, :]) @ a)
    np.testing.assert_allclose(v, expected, atol=1e-9)
    for (lo, hi), worst in zip(bands, fmi_design.worst_v_quantized):
        inside = (f >= lo) & (f <= hi)
        assert np.max(np.asarray(v)[inside]) <= worst + 1e-9
    assert max(v) > 0.5          # outside the bands the shaper does not cancel


def test_crane_bands_are_the_designs(fmi_design):
    b = model.crane_mode_bands_hz("fmi")
    np.testing.assert_allclose(b["bands_hz"], fmi_design.bands_hz, rtol=1e-12)
    assert len(b["modes_hz"]) == 2


def test_predicted_residual_is_the_hil_loops_with_the_c_firmware(fmi_design):
    """The page's residual (Python reference of the gate and convolution) equals the HIL closed
    loop's run of the same table and move through the C firmware (hil.closed_loop.simulate)."""
    from hil.closed_loop import simulate
    from hil.scenarios import load_scenario
    from host import joystick_profiles as jp

    view = model.table_view(fmi_design.encode(1), 5000)
    mine = model.predicted_residual(view, "fmi", speed_fraction=0.8, cruise_s=0.5)
    sc = load_scenario("paper-trapezoid")
    sc = sc.with_changes(radio=dataclasses.replace(sc.radio, transport="direct"))
    joy = jp.trapezoid(200.0, top_speed_mps=0.8 * 1.0, cruise_s=0.5, full_speed_mps=1.0, tail_s=4.0)
    sc = sc.with_changes(duration_s=joy.size * 5e-3)
    run = simulate(sc, fmi_design, qualify_ticks=fmi_design.qualify_ticks, joystick=joy.astype(np.int16))
    assert mine["residual_deg"] == pytest.approx(list(run.metrics.residual_deg), rel=1e-9, abs=1e-12)
    assert 0 < mine["residual_pct"] < 10 and mine["unshaped_residual_deg"][1] > 5
    one_tap = model.table_view(tb.encode_table([0], [32768]), 5000)
    assert model.predicted_residual(one_tap, "fmi")["residual_pct"] == pytest.approx(100.0)
    with pytest.raises(ValueError, match="speed_fraction"):
        model.predicted_residual(view, "fmi", speed_fraction=1.5)
    with pytest.raises(ValueError, match="tick"):
        model.predicted_residual(model.table_view(tb.encode_table([0], [32768], sample_period_us=1000), 1000), "fmi")


def test_recorder_keeps_every_sample_csv_and_parquet(tmp_path):
    sample = {"frame": "TELEMETRY_SAMPLE", "tick": 5, "state": 1, "input": 100, "output": 40, "table_index": 0,
              "rope_fault": 0, "more_axes": wire.pack_fields(wire.SPEC["serial"]["telemetry_axis"] * 2,
                                                              {"state": 0, "input": -3, "output": -1})}
    rows = [sample_row(dict(sample, tick=k), float(k)) for k in range(1000)]
    assert len(rows[0]) == len(record_columns(3))
    for name in ("rec.csv", "rec.parquet"):
        rec = Recorder(tmp_path / name, 3)
        for r in rows:
            rec.add(r)
        assert rec.stop() == {"path": str(tmp_path / name), "rows": 1000, "first_tick": 0, "last_tick": 999}
    import pandas as pd
    a, b = pd.read_csv(tmp_path / "rec.csv"), pd.read_parquet(tmp_path / "rec.parquet")
    assert list(a.columns) == record_columns(3) == list(b.columns)
    assert a["tick"].tolist() == list(range(1000)) == b["tick"].tolist()
    assert a["input_0"].eq(100).all() and b["input_1"].eq(-3).all()
    with pytest.raises(ValueError, match=".csv or .parquet"):
        Recorder(tmp_path / "rec.txt", 1)


def test_access_rules():
    ro, rw = Access(read_only=True, token="t" * 12), Access(read_only=False, token="t" * 12)
    assert not ro.may_write("t" * 12)
    assert rw.may_write("t" * 12) and not rw.may_write("x" * 12) and not rw.may_write(None)
    assert Access().read_only and len(Access().token) >= 16
    assert cli.is_loopback("127.0.0.1") and cli.is_loopback("::1") and cli.is_loopback("localhost")
    assert not cli.is_loopback("0.0.0.0") and not cli.is_loopback("192.168.1.5")


def _main(*argv: str) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    code = cli.main(list(argv), out=out, err=err)
    return code, err.getvalue()


def test_bad_input_one_line_and_its_exit_code(tmp_path):
    code, err = _main("--port", str(tmp_path / "no-tty"), "--http-port", "0")
    assert code == cli.ExitCode.NO_SUCH_PORT and err.count("\n") == 1 and "no such port" in err
    code, err = _main("--port", "x", "--http-port", "70000")
    assert code == cli.ExitCode.BAD_ARGUMENTS and "--http-port" in err and "Traceback" not in err
    code, err = _main("--port", "x", "--token", "short")
    assert code == cli.ExitCode.BAD_ARGUMENTS and "--token" in err
    with socket.socket() as s:           # a port in use: exit 13, one line, before the board is opened
        s.bind(("127.0.0.1", 0))
        s.listen()
        code, err = _main("--port", str(tmp_path / "no-tty"), "--http-port", str(s.getsockname()[1]))
    assert code == cli.ExitCode.ADDRESS_IN_USE and err.count("\n") == 1
    code, err = _main("screenshot", str(tmp_path / "out.jpg"))
    assert code == cli.ExitCode.BAD_ARGUMENTS and ".png" in err
    master, slave = os.openpty()          # a port nothing answers on
    try:
        code, err = _main("--port", os.ttyname(slave), "--http-port", "0", "--timeout-s", "0.05")
        assert code == cli.ExitCode.NOT_ANSWERING and err.count("\n") == 1
    finally:
        os.close(master), os.close(slave)


def test_ctrl_c_is_130_with_one_line(monkeypatch, tmp_path):
    from host.dashboard import session as sess

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sess.BoardSession, "open", classmethod(lambda cls, *a, **k: interrupted()))
    code, err = _main("--port", "emulated", "--http-port", "0")
    assert code == cli.ExitCode.INTERRUPTED == 130 and err.strip().splitlines() == [
        "interrupted (Ctrl-C): the dashboard stopped"]


def test_sigterm_stops_serving_and_the_board_it_started(tmp_path):
    """SIGTERM while serving the emulated board: one line, exit 0, and the emulator process the
    command started is gone (it would be left running if the signal killed the command)."""
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "host.dashboard", "--port", "emulated", "--emulator", "native",
                             "--http-port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parents[2])
    try:
        line = proc.stdout.readline()            # printed once the page is about to be served
        assert line.startswith("dashboard of emulated native"), line + proc.stderr.read()
        children = [int(p) for p in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
        assert children, "the emulated board's process"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == cli.ExitCode.OK
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert err.strip().splitlines()[-1] == "terminated (SIGTERM): the dashboard stopped" and "Traceback" not in err
    for pid in children:
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
