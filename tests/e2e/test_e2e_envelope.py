"""The main job over an envelope (hil/e2e_envelope.py) on the native board on a pty: the family
designed on the board's INFO and flashed as one table set, the rope length posted by this host as
a PLC, each scenario over the emulated radio with telemetry.

The crane is the paper's mini crane hoisted 0.12-1.2 m (tests/data/fmi-hoist.toml) at 0.3 m/s,
its hoisting moves held 15 s instead of the bay crane's 30 s (the bay crane's run is the main
job's `--preset bay`, docs/hil.md). Checked: every scenario's board output equals the table set's
model of its increments and their tables and the native replay, sample for sample; the travels
at both ends of the envelope within 5 % of unshaped; the hoisting moves switching tables with
the travel on the closed form; the lost rope signal counted and ended with the robust table at
rest; and each hoisting move's residual, as the board ran it, equal to the same move run in
process (hil.envelope.run_move: the native library ticked by Python with the input the board
received and the nominal rope, against the one-tap table) within 0.3 points: the radio, the pty and
this host's posting of the rope add nothing."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import plant
from hil import e2e_envelope, e2e_run
from hil import envelope as he
from hil.metrics import relative_to
from hil.scenarios import TICK_S
from host import table as tb

CRANE_FILE = Path(__file__).resolve().parents[1] / "data" / "fmi-hoist.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("envelope")
    mp = pytest.MonkeyPatch()
    mp.setattr(e2e_envelope, "HOIST_HOLD_S", 15.0)
    try:
        code = e2e_run.main(["--crane", str(CRANE_FILE), "--emulator", "native", "--full-speed-mps", "0.3",
                             "-o", str(out)])
    finally:
        mp.undo()
    return code, json.loads((out / "summary.json").read_text()), out


def test_every_scenario_matches_the_model_and_the_native_replay(run):
    code, data, out = run
    s = data["summary"]
    assert s["kind"] == "envelope"
    kinds = [r["kind"] for r in s["scenarios"]]
    assert kinds == ["travel", "travel", "hoist", "hoist", "fault"]
    for r in s["scenarios"]:
        assert r["missing"] == 0 and r["ticks"] > 1000
        assert r["model_mismatches"] == 0 and r["native_mismatches"] == 0
        assert r["final_output_q15"] == 0
        assert r["rope_posts"] > 0
    assert len(list(out.glob("scenario-*.csv"))) == 5 and (out / "README.md").is_file()
    failed = {k for k, v in data["checks"].items() if not v["passed"]}
    # the only checks allowed to fail on this small crane: a hoisting move's 5 % (see below)
    assert all("residual <= 5 %" in k and ("lowering" in k or "raising" in k) for k in failed), failed
    assert code == (e2e_run.EXIT_OK if not failed else e2e_run.EXIT_CHECK_FAILED)


def test_travel_hoisting_and_the_lost_signal(run):
    _, data, _ = run
    s = data["summary"]
    travel, hoist, fault = ([r for r in s["scenarios"] if r["kind"] == k] for k in ("travel", "hoist", "fault"))
    for r in travel:
        assert r["residual_pct"] <= e2e_envelope.RESIDUAL_TARGET_PCT
    for r in hoist:
        assert len(r["tables"]) >= 2 and r["switches"] >= 1
        assert r["travel_error_pct"] <= e2e_envelope.TRAVEL_TARGET_PCT
        assert r["largest_step_q15"] <= r["step_bound_q15"]
    lo, hi = hoist[0]["length_m"], hoist[1]["length_m"]
    assert lo[1] > lo[0] + 0.5 and hi[1] < hi[0] - 0.5           # lowered, then raised
    (f,) = fault
    assert f["rope_faults"] >= 1
    assert data["checks"][f"{f['name']}: stopped with the robust table"]["passed"]


def test_the_board_residual_equals_the_same_move_in_process(run, monkeypatch):
    _, data, out = run
    s = data["summary"]
    fam = s["family"]
    crane = plant.load_crane(CRANE_FILE).replace(full_speed_mps=0.3)
    segs = fam["family"]["segments"]
    mids = np.array([int(round(0.5 * (seg["length_lo_m"] + seg["length_hi_m"]) * 1000.0)) for seg in segs])
    tables = [(seg["table"]["delays_ticks"], seg["table"]["gains_q"]) for seg in segs]
    image = tb.encode_set(tables, [int(round(seg["length_lo_m"] * 1000)) for seg in segs[1:]],
                          rope_source="COMMAND", robust_index=fam["robust_index"],
                          hysteresis_mm=fam["hysteresis_mm"], rope_stale_ticks=fam["rope_stale_ticks"],
                          sample_period_us=fam["tick_us"], qualify_ticks=fam["qualify_ticks"],
                          link_timeout_ticks=fam["link_timeout_ticks"], sequence=1, flags=fam["flags"])
    one_tap = he.one_tap_table(fam["qualify_ticks"], fam["link_timeout_ticks"], fam["tick_us"])
    monkeypatch.setattr(e2e_envelope, "HOIST_HOLD_S", 15.0)
    longest = max(seg["duration_ticks"] for seg in segs) * fam["tick_us"] * 1e-6
    moves = {sc.name: sc.move for sc in e2e_envelope.scenarios(crane, longest_s=longest,
                                                                qualify_ticks=fam["qualify_ticks"])}
    for i, r in enumerate(s["scenarios"], 1):
        if r["kind"] != "hoist":
            continue
        mv = moves[r["name"]]
        # the input as the board received it (a loaded host can delay a sample past the link
        # timeout), placed on the move's ticks from its first nonzero sample; and the table it
        # had in force on each of those ticks (a loaded host posts the rope late, so the board
        # can switch tables later than the move's nominal length would), replayed in process by
        # posting the middle of that table's segment
        with open(out / f"scenario-{i}.csv", newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        got = np.array([int(row["input_q15"]) for row in rows], dtype=np.int16)
        idx = np.array([int(row["table_index"]) for row in rows], dtype=np.int64)
        joy = np.zeros(he.n_ticks(mv, 0.3), dtype=np.int16)
        k0, k_in = int(round(mv.start_s / TICK_S)), int(np.flatnonzero(got)[0])
        seg = got[k_in:k_in + joy.size - k0]
        joy[k0:k0 + seg.size] = seg
        board_k = np.clip(np.arange(joy.size) - k0 + k_in, 0, idx.size - 1)
        rope_mm = mids[idx[board_k]]
        runs = {"family": he.run_move(crane, image, mv, label="family", rope_source="COMMAND", joystick=joy,
                                      rope_mm=rope_mm),
                "unshaped": he.run_move(crane, one_tap, mv, label="unshaped", rope_source="NONE", joystick=joy)}
        ref = relative_to(runs["family"].metrics, runs["unshaped"].metrics)
        assert r["residual_pct"] == pytest.approx(max(ref.residual_pct), abs=0.3), r["name"]
