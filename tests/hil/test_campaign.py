"""Campaigns (hil.campaign, issue 17): reproducibility from (seed, index), the batched path equal
to the single-run path to the bit, a real Dask LocalCluster with two worker processes against
the serial path, resume after an interruption, the report against an independent computation
from the Parquet rows, and the CLI's exit codes."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil import campaign as cp
from hil.cli import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TARGET_MISSED, main
from host import table as tb

ROOT = Path(__file__).resolve().parents[2]

#: A two-tap table (not a shaper for the bay crane: residuals of any size) through the default gate.
TABLE = {"delays_ticks": [0, 150], "gains_q15": [16384, 16384]}


def _spec(**over):
    d = {"name": "t", "crane": "bay", "runs": 12, "seed": 5, "chunk_runs": 4, "duration_s": 12.0,
         "table": TABLE,
         "factors": {"mode_scale": {"dist": "uniform", "low": 0.9, "high": 1.1},
                     "loss": {"dist": "uniform", "low": 0.0, "high": 0.3},
                     "burst_frames": {"dist": "uniform", "low": 1.0, "high": 4.0},
                     "latency_ticks": {"dist": "integers", "low": 0, "high": 2}}}
    d.update(over)
    return cp.spec_from_dict(d)


@pytest.fixture(scope="module")
def spec():
    return _spec()


@pytest.fixture(scope="module")
def design(spec):
    return cp.prepare_design(spec)


def _equal_rows(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and math.isnan(x):
            if not (isinstance(y, float) and math.isnan(y)):
                return False
        elif x != y or type(x) is not type(y):
            return False
    return True


def test_factors_from_seed_and_index_alone(spec):
    a = cp.draw_factors(spec, 7)
    assert a == cp.draw_factors(spec, 7)
    assert a != cp.draw_factors(spec, 6)
    assert a != cp.draw_factors(_spec(seed=6), 7)
    # the run's draws do not depend on how many runs the campaign has
    assert a == cp.draw_factors(_spec(runs=1000), 7)
    env = spec.crane().envelope
    for i in range(spec.runs):
        f = cp.draw_factors(spec, i)
        assert env.length_min_m <= f["length_m"] <= env.length_max_m
        assert 0.9 <= f["mode_scale"] <= 1.1 and 0.0 <= f["loss"] <= 0.3
        assert f["latency_ticks"] in (0, 1, 2) and f["profile"] in cp.PROFILES


def test_grid_factors_cover_the_product():
    s = _spec(runs=None, factors={"load": {"dist": "grid", "values": ["empty", "beam-2t"]},
                                  "latency_ticks": {"dist": "grid", "values": [0, 1, 2]}})
    assert s.runs == 6
    pts = {(cp.draw_factors(s, i)["load"], cp.draw_factors(s, i)["latency_ticks"]) for i in range(6)}
    assert pts == {(ld, lat) for ld in ("empty", "beam-2t") for lat in (0, 1, 2)}


def test_radio_losses_follow_the_spec(spec, design):
    crane = spec.crane()
    from hil.firmware import NO_SAMPLE

    for i in range(spec.runs):
        ri = cp.run_inputs(spec, design, crane, i)
        lat = ri.factors["latency_ticks"]
        got = ri.firmware_in != NO_SAMPLE
        # every delivered sample is the operator's, latency ticks late
        k = np.flatnonzero(got)
        assert np.array_equal(ri.firmware_in[k], ri.joystick_q15[k - lat])
        assert not got[:lat].any()
        assert ri.samples_lost == (spec.n_ticks - lat) - got.sum()
    # over many samples the chain loses its long-run rate (Gilbert-Elliott from_burst)
    lost = cp._lost_samples(np.random.default_rng(1), 200_000, 0.2, 3.0)
    assert abs(lost.mean() - 0.2) < 0.01
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]]))))[::2]
    assert abs(runs.mean() - 3.0) < 0.1


def test_batched_equals_single_run_to_the_bit(spec, design):
    idx = [3, 0, 9, 4]
    rows = cp.run_chunk(spec, design, idx)
    for i, row in zip(idx, rows):
        assert _equal_rows(row, cp.run_one(spec, design, i)), i
    assert any(r["samples_lost"] > 0 for r in rows)
    assert any(r["fw_link_losses"] > 0 for r in rows) or any(r["loss"] > 0.25 for r in rows)


@pytest.mark.parametrize("ideal_servo", [False, True], ids=["servo", "ideal-servo"])
def test_minimal_plant_agrees_with_the_multibody_model(ideal_servo):
    """The campaign's crane model (plant.batch at the campaign's step) against
    plant.MultibodyCrane at its own 1 ms step, on the envelope's extremes; with the crane's servo
    lag and with an ideal servo (servo_tau_s = 0: the trolley's speed jumps, and the jump's
    impulse on each link is its own path in plant.batch)."""
    import dataclasses

    from plant import MultibodyCrane, configure, preset
    from plant.batch import crane_parameters, drive_many

    bay = preset("bay")
    v = np.zeros(1600)
    v[40:400] = bay.full_speed_mps
    for length, load in ((1.0, "beam-2t"), (10.0, "empty")):
        c = configure(bay, length, load)
        if ideal_servo:
            c = dataclasses.replace(c, servo_tau_s=0.0)
        mb = MultibodyCrane(c)
        mb.reset()
        th_mb = np.zeros((v.size, 2))
        for k, u in enumerate(v):
            mb.step(float(u), 0.005)
            th_mb[k] = mb.theta_deg
        _, th = drive_many(crane_parameters([c]), v[None, :], 0.005, cp.DEFAULT_PLANT_STEP_S)
        peak = np.abs(th_mb).max()
        assert np.abs(th[0] - th_mb).max() < 1e-4 * peak


def test_local_dask_cluster_two_workers_equals_serial(tmp_path):
    """Issue 17's CI campaign: 200 runs of 20 s on a LocalCluster of two worker processes,
    every row equal to the serial path's."""
    spec = _spec(runs=200, chunk_runs=50, duration_s=20.0)
    stats = cp.run_campaign(spec, tmp_path, workers=2, log=lambda m: None)
    assert stats == {**stats, "chunks": 4, "skipped": 0, "ran": 4, "runs_ran": spec.runs}
    df = cp.read_rows(tmp_path)
    assert df["run"].tolist() == list(range(spec.runs))
    design = cp.prepare_design(spec)
    serial = cp.run_chunk(spec, design, range(spec.runs))
    for rec, ser in zip(df.to_dict("records"), serial):
        for k, v in ser.items():
            got = rec[k]
            assert (math.isnan(v) and math.isnan(got)) if isinstance(v, float) and math.isnan(v) else got == v, k
    # a second call finds every chunk on disk and runs nothing
    again = cp.run_campaign(spec, tmp_path, workers=1, log=lambda m: None)
    assert again["skipped"] == 4 and again["ran"] == 0


def test_report_against_the_parquet_rows(spec, tmp_path):
    import pyarrow.parquet as pq

    cp.run_campaign(spec, tmp_path, workers=1, log=lambda m: None)
    files = sorted((tmp_path / "chunks").glob("*.parquet"))
    assert len(files) == 3
    rows = [r for f in files for r in pq.read_table(f).to_pylist()]
    res = [r["residual_pct"] for r in rows if not math.isnan(r["residual_pct"])]
    lim = float(np.median(res))          # a limit that splits this campaign's runs
    rep = cp.report(_spec(within_pct=lim), tmp_path, figure=True)
    # independent: the fraction counted in plain Python from the rows, each row's % recomputed
    for r in rows:
        if not math.isnan(r["residual_pct"]):
            p1 = 100.0 * r["residual_link1_deg"] / r["unshaped_residual_link1_deg"]
            p2 = 100.0 * r["residual_link2_deg"] / r["unshaped_residual_link2_deg"]
            assert r["residual_pct"] == max(p1, p2)
    assert rep.runs == spec.runs and rep.no_motion == spec.runs - len(res)
    assert rep.fraction_within == sum(v <= lim for v in res) / len(res)
    assert 0.0 < rep.fraction_within < 1.0          # the limit splits this campaign
    assert rep.percentiles_pct["max"] == max(res)
    assert rep.worst[0]["residual_pct"] == max(res)
    assert rep.worst[0]["replay"].endswith(f"--replay {rep.worst[0]['run']}")
    assert Path(rep.figure).stat().st_size > 10_000
    assert f"within {lim:g} %" in (tmp_path / "report.txt").read_text()


def test_interrupted_campaign_resumes(tmp_path, monkeypatch):
    """Ctrl-C after the first chunk: that chunk stays on disk, the rest runs on the next call,
    and the rows are those of an uninterrupted campaign."""
    spec = _spec(runs=8, chunk_runs=4)
    real_write = cp._write_chunk
    calls = []

    def write_then_interrupt(out, k, rows):
        real_write(out, k, rows)
        calls.append(k)
        raise KeyboardInterrupt

    monkeypatch.setattr(cp, "_write_chunk", write_then_interrupt)
    with pytest.raises(cp.CampaignInterrupted) as exc:
        cp.run_campaign(spec, tmp_path, workers=1, log=lambda m: None)
    assert exc.value.done == 1 and exc.value.total == 2 and "resumes" in str(exc.value)
    monkeypatch.setattr(cp, "_write_chunk", real_write)
    stats = cp.run_campaign(spec, tmp_path, workers=1, log=lambda m: None)
    assert stats["skipped"] == 1 and stats["ran"] == 1
    df = cp.read_rows(tmp_path)
    first = cp.run_chunk(spec, cp.prepare_design(spec), range(8))
    assert df["residual_link2_deg"].tolist() == [r["residual_link2_deg"] for r in first]
    # another spec in the same folder is refused
    with pytest.raises(ValueError, match="another campaign"):
        cp.run_campaign(_spec(runs=8, chunk_runs=4, seed=99), tmp_path, workers=1, log=lambda m: None)
    with pytest.raises(ValueError, match="another campaign"):
        cp.report(_spec(runs=8, chunk_runs=4, seed=99), tmp_path)


def _write_spec(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


GOOD = """name = "cli"
crane = "bay"
runs = 4
seed = 2
chunk_runs = 2
duration_s = 10.0
table = "t.bin"
"""


@pytest.mark.parametrize("text, msg", [
    (None, "no such file"),
    ("name = \"x\"\ncrane = \n", "bad TOML"),
    (GOOD + "[factors.wind]\ndist = \"uniform\"\nlow = 0\nhigh = 1\n", "unknown factor"),
    (GOOD + "[factors.loss]\ndist = \"uniform\"\nlow = 0.3\nhigh = 0.1\n", "low 0.3 above high 0.1"),
    (GOOD + "[factors.loss]\ndist = \"normal\"\nmean = 0.1\nsd = -1\n", "sd must be positive"),
    (GOOD + "[factors.loss]\ndist = \"beta\"\n", "dist: one of"),
    (GOOD + "[factors.length_m]\ndist = \"uniform\"\nlow = 0.5\nhigh = 4\n", "within the envelope"),
    (GOOD + "[factors.loss]\ndist = \"constant\"\nvalue = 0.7\n", "too high for this mean_burst_frames"),
    (GOOD.replace("t.bin", "missing.bin"), "no such file"),
    (GOOD + "colour = 3\n", "unknown key"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, text, msg):
    (tmp_path / "t.bin").write_bytes(tb.encode_table(**{"delays_or_quantized": [0], "gains_q15": [32768]}))
    path = tmp_path / "absent.toml" if text is None else _write_spec(tmp_path, text)
    assert main(["campaign", str(path), "-o", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and msg in err and "\n" not in err


def test_cli_campaign_report_only_and_replay(tmp_path, capsys):
    (tmp_path / "t.bin").write_bytes(tb.encode_table([0, 150], [16384, 16384], qualify_ticks=30,
                                                     link_timeout_ticks=20, sample_period_us=5000))
    p = _write_spec(tmp_path, GOOD + "min_fraction = 1.0\n")
    out = tmp_path / "out"
    # nothing on disk: the report refuses; no workers; a run the campaign does not have
    assert main(["campaign", str(p), "-o", str(out), "--report-only"]) == EXIT_BAD_INPUT
    assert main(["campaign", str(p), "-o", str(out), "--workers", "0"]) == EXIT_BAD_INPUT
    assert main(["campaign", str(p), "-o", str(out), "--replay", "4"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("error: ") for e in err)
    assert "--workers" in err[1] and "outside 0 .. 3" in err[2]
    # min_fraction 1.0 of runs within 5 %: this table misses it
    assert main(["campaign", str(p), "-o", str(out), "--workers", "1"]) == EXIT_TARGET_MISSED
    text = capsys.readouterr().out
    assert "4 of 4 runs on disk" in text and "--replay" in text
    assert main(["campaign", str(p), "-o", str(out), "--report-only", "--json"]) == EXIT_TARGET_MISSED
    rep = json.loads(capsys.readouterr().out)
    assert rep["runs"] == 4
    worst = rep["worst"][0]["run"]
    assert main(["campaign", str(p), "-o", str(out), "--replay", str(worst), "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["residual_pct"] == rep["worst"][0]["residual_pct"]
    assert "identical" in cap.err


def test_ctrl_c_exit_code_and_message(tmp_path):
    """A real SIGINT to a running campaign's process group: one line, exit 130, the finished
    chunks kept."""
    import signal
    import time

    (tmp_path / "t.bin").write_bytes(tb.encode_table([0, 150], [16384, 16384], qualify_ticks=30,
                                                     link_timeout_ticks=20, sample_period_us=5000))
    p = _write_spec(tmp_path, GOOD.replace("runs = 4", "runs = 400").replace("chunk_runs = 2", "chunk_runs = 10"))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "hil", "campaign", str(p), "-o", str(out), "--workers", "1"],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((out / "chunks").glob("*.parquet")):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)       # a terminal's Ctrl-C reaches the whole group, workers too
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_INTERRUPTED, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err                # no traceback from the client or a worker
    assert lines[0].startswith("campaign interrupted: ") and "resumes" in lines[0]
    assert 1 <= len(list((out / "chunks").glob("*.parquet"))) < 40
