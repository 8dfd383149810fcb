"""The design knows the actuator on every path (issue 19): a crane with an envelope and a valve
gets a table set whose every table respects the valve's rate limit and still meets Vtol, with the
compensation block in the set; and ``--actuator FILE`` brings a valve to the paths that have no
crane file (``--shaper``, ``--modes``, ``--band``: the calibrate workflow's). Checked against the
firmware that runs the set (the command it produces for a full-scale step, tick by tick) and
against V recomputed from the decoded taps."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

import plant
from hil.firmware import Firmware
from host import design_and_flash as daf
from host import table as tb
from host.actuator import (RateLimitInfeasible, actuator_from_file, actuator_toml, compensation_block,
                           spread_oversize_taps)
from shapers import Band
from shapers.core import worst_vibration
from shapers.quantize import QuantizedShaper

FS = 32767
HOIST = Path(__file__).resolve().parents[1] / "data" / "fmi-hoist.toml"
VALVE = plant.preset("hydraulic").actuator


@pytest.fixture(scope="module")
def valve_hoist(tmp_path_factory) -> Path:
    """The family tests' small hoisting crane with the hydraulic preset's valve."""
    f = tmp_path_factory.mktemp("crane") / "hoist-valve.toml"
    f.write_text(HOIST.read_text() + "\n" + actuator_toml(VALVE))
    return f


@pytest.fixture(scope="module")
def family_run(valve_hoist) -> dict:
    out, err = io.StringIO(), io.StringIO()
    rc = daf.main(["--crane", str(valve_hoist), "--dry-run", "--json", "--max-amplitude-deg", "5",
                   "--resolution-m", "0.02"], out=out, err=err)
    assert rc == 0, err.getvalue()
    d = json.loads(out.getvalue())
    d["_text"] = err.getvalue()
    return d


def test_the_actuator_toml_round_trips():
    assert actuator_from_file_text(actuator_toml(VALVE)) == VALVE


def actuator_from_file_text(text: str):
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "a.toml"
        p.write_text(text)
        return actuator_from_file(p)


def test_the_family_carries_the_block_and_every_table_meets_the_rate_and_vtol(family_run):
    block = compensation_block(VALVE, 5000)
    assert family_run["actuators"] == [dict(block)]
    assert "actuator compensation" in family_run["_text"]
    rate = block["rate_q15_per_tick"]
    scale = max(block["scale_pos_q15"], block["scale_neg_q15"])
    segs = family_run["family"]["segments"]
    assert len(segs) >= 2
    for s in segs:
        d, g = s["table"]["delays_ticks"], s["table"]["gains_q"]
        assert sum(g) == 32768 and len(d) <= 32
        # a full-scale step's largest change in a tick, times the side's scale, within the rate
        assert max(g) * scale * FS <= rate * 32768 * 32768
        # V recomputed from the taps on the segment's own bands
        q = QuantizedShaper(np.array(d), np.array(g), 0.005, 15, None)
        bands = [Band.from_dict(b) for b in s["bands"]]
        worst = max(float(worst_vibration(q.as_shaper(bands=bands), b)) for b in bands)
        assert worst == pytest.approx(s["worst_v"], abs=1e-9) and worst <= 0.05 + 1e-12


def test_the_firmware_runs_the_set_and_its_limiter_never_acts(family_run):
    """The set as the device gets it (encoded here from the report's tables and fields): for each
    table, a full-scale step of the joystick gives a command whose every change, compensated,
    is within the rate after the jump's tick, so the output stage's limiter never cuts the
    shaper's steps; and the output is the compensated command exactly."""
    block = tb.ActuatorBlock(**family_run["actuators"][0])
    segs = family_run["family"]["segments"]
    tables = [(s["table"]["delays_ticks"], s["table"]["gains_q"]) for s in segs]
    breakpoints = [int(round(1000 * s["length_lo_m"])) for s in segs[1:]]

    def image(sequence: int) -> bytes:
        return tb.encode_set(tables, breakpoints, rope_source="COMMAND", robust_index=family_run["robust_index"],
                             hysteresis_mm=family_run["hysteresis_mm"], rope_stale_ticks=family_run["rope_stale_ticks"],
                             sample_period_us=5000, qualify_ticks=0, link_timeout_ticks=family_run["link_timeout_ticks"],
                             sequence=sequence, actuators=[block])

    for k, seg in enumerate(segs):
        fw = Firmware(slot_size=2048)
        fw.load_table(image(fw.active_sequence + 1))
        mm = int(round(1000 * (seg["length_lo_m"] + seg["length_hi_m"]) / 2))
        for _ in range(3):                   # the rope length known (no rope fault) before the move
            fw.rope_length(mm)
            fw.joystick(0)
            fw.tick()
        assert fw.counters["rope_faults"] <= 1 and fw.rope_fault == 0
        cmd, out = [], []
        for _ in range(seg["duration_ticks"] + 5):
            fw.rope_length(mm)
            fw.joystick(FS)
            fw.tick()
            cmd.append(fw.axis_command(0))
            out.append(fw.axis_output(0))
        assert fw.table_index == k
        target = [0 if c == 0 else min(FS, (c * block["scale_pos_q15"] + (1 << 14)) // 32768 + block["deadband_pos_q15"])
                  for c in cmd]
        first = next(i for i, c in enumerate(cmd) if c != 0)
        steps = np.diff(target[first:])
        assert np.all(np.abs(steps) <= block["rate_q15_per_tick"]), (k, int(np.abs(steps).max()))
        # after the jump (the one change the limiter may ramp), the output is the target exactly
        settle = first + -(-target[first] // block["rate_q15_per_tick"])
        assert out[settle:] == target[settle:], k


def test_actuator_file_brings_the_valve_to_a_modes_design(tmp_path):
    f = tmp_path / "valve.toml"
    f.write_text(actuator_toml(VALVE))
    out, err = io.StringIO(), io.StringIO()
    rc = daf.main(["--modes", "0.6,1.7", "--dry-run", "--json", "--actuator", str(f)], out=out, err=err)
    assert rc == 0, err.getvalue()
    d = json.loads(out.getvalue())
    assert d["actuators"] == [dict(compensation_block(VALVE, 5000))]
    # the same design without the file has no block
    out2 = io.StringIO()
    assert daf.main(["--modes", "0.6,1.7", "--dry-run", "--json"], out=out2, err=io.StringIO()) == 0
    assert json.loads(out2.getvalue())["actuators"] is None


@pytest.mark.parametrize("extra,msg", [
    (["--no-compensation"], "contradict"),
    (["--preset", "hydraulic"], "give one of them"),
])
def test_actuator_file_clashes_are_one_line_exit_2(tmp_path, extra, msg):
    f = tmp_path / "valve.toml"
    f.write_text(actuator_toml(VALVE))
    args = ["--dry-run", "--actuator", str(f)] + (extra if "--preset" in extra else ["--modes", "0.6"] + extra)
    err = io.StringIO()
    assert daf.main(args, out=io.StringIO(), err=err) == daf.ExitCode.BAD_ARGUMENTS
    assert err.getvalue().count("\n") == 1 and msg in err.getvalue()


@pytest.mark.parametrize("text,msg", [("[crane]\nname = 'x'\n", "no [actuator] table"),
                                      ("[actuator\n", "not TOML"),
                                      ("[actuator]\ndeadband_pos_frac = 0.9\n", "deadband_pos_frac")])
def test_a_bad_actuator_file_is_one_line_exit_2(tmp_path, text, msg):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    err = io.StringIO()
    assert daf.main(["--modes", "0.6", "--dry-run", "--actuator", str(f)], out=io.StringIO(), err=err) == daf.ExitCode.BAD_ARGUMENTS
    assert err.getvalue().count("\n") == 1 and msg in err.getvalue()


def test_spreading_keeps_the_sum_centres_the_mass_and_meets_the_rate():
    d, g = spread_oversize_taps([10, 40, 90], [4000, 20000, 8768], 3000, 32768, max_taps=32, ring_ticks=1024)
    assert sum(g) == 32768 and all(x * 32768 * FS <= 3000 * 32768 * 32768 for x in g)
    assert d == sorted(set(d))
    # each spread tap's mass stays centred on its tick (to the remainder's one count)
    mass_40 = sum(gi for di, gi in zip(d, g) if 30 <= di <= 50)
    centre = sum(di * gi for di, gi in zip(d, g) if 30 <= di <= 50) / mass_40
    assert mass_40 == 20000 and abs(centre - 40) < 0.01
    with pytest.raises(RateLimitInfeasible, match="max 5"):
        spread_oversize_taps([10, 40, 90], [4000, 20000, 8768], 3000, 32768, max_taps=5, ring_ticks=1024)
