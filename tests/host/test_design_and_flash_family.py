"""design_and_flash for a crane with an envelope: a scheduled family as one table set, checked
against the firmware that runs it and against designs made independently per rope length."""
from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

import plant
from hil.firmware import Firmware
from host import design_and_flash as daf
from host import family
from host import table as tb
from shapers import design_table, widen_bands

# The paper's mini crane, its link 1 hoisted from 0.12 m to 1.2 m (f1 about 1.3 to 0.45 Hz): a
# small envelope whose family designs in seconds and fits a 1024-tick ring (the default build's).
CRANE_FILE = Path(__file__).resolve().parents[1] / "data" / "fmi-hoist.toml"


@pytest.fixture(scope="module")
def crane_file() -> Path:
    return CRANE_FILE


@pytest.fixture(scope="module")
def dry(crane_file) -> dict:
    out, err = io.StringIO(), io.StringIO()
    rc = daf.main(["--crane", str(crane_file), "--dry-run", "--json", "--max-amplitude-deg", "5",
                   "--resolution-m", "0.02"], out=out, err=err)
    assert rc == 0, err.getvalue()
    d = json.loads(out.getvalue())
    d["_text"] = err.getvalue()
    return d


def test_the_family_covers_the_hoist_in_segments_no_longer_than_allowed(dry, crane_file):
    """Several segments, breakpoints on the grid and increasing, covering 0.12-1.2 m exactly;
    every table meets Vtol and lasts at most 1.5 x the point design at its shortest rope, which
    this test designs itself (shapers.design_table on the bands at that one length)."""
    assert dry["kind"] == "family"
    segs = dry["family"]["segments"]
    assert len(segs) >= 2
    assert segs[0]["length_lo_m"] == pytest.approx(0.12) and segs[-1]["length_hi_m"] == pytest.approx(1.2)
    for a, b in zip(segs, segs[1:]):
        assert a["length_hi_m"] == pytest.approx(b["length_lo_m"]) and a["length_lo_m"] < b["length_lo_m"]
    over = family.crane_bands_over(plant.load_crane(crane_file), max_amplitude_deg=5.0)
    for s in segs:
        assert s["worst_v"] <= 0.05
        point = design_table(widen_bands(over(s["length_lo_m"], s["length_lo_m"]), 0.4), vtol=0.05,
                             sample_time_s=0.005, max_taps=32, max_delay_ticks=4095)
        assert s["duration_ticks"] <= 1.5 * point.duration_ticks
    assert "table 0: rope 0.120-" in dry["_text"] and "dead time" in dry["_text"]


def test_the_set_runs_on_the_firmware_and_follows_the_rope(dry, crane_file):
    """The set image (ELF-free: the design again, encoded) validates on the host and in the
    firmware; the board picks the table of each commanded rope length, with the hysteresis at
    every breakpoint, and drives with it."""
    crane = plant.load_crane(crane_file)
    fd = family.design_crane_family(crane, tick_us=5000, max_taps=32, ring_ticks=1024, max_tables=16,
                                    vtol=0.05, insensitivity=0.4, max_amplitude_deg=5.0, qualify_ms=150.0,
                                    link_timeout_ms=100.0, resolution_m=0.02)
    assert [s.length_lo_m for s in fd.family.segments] == pytest.approx(
        [s["length_lo_m"] for s in dry["family"]["segments"]])
    image = fd.encode(7)
    assert tb.validate_table(image, 5000) == 0
    fw = Firmware(slot_size=2048)
    fw.load_table(image)
    hyst = fd.set_fields["hysteresis_mm"]
    for k, s in enumerate(fd.family.segments):
        lo_mm = round(s.length_lo_m * 1000)
        fw.rope_length(lo_mm + hyst + 1)
        fw.tick()
        assert fw.table_index == k
    last = len(fd.family.segments) - 1
    bp = round(fd.family.segments[last].length_lo_m * 1000)
    fw.rope_length(bp - hyst + 1)        # inside the hysteresis: the table stays
    fw.tick()
    assert fw.table_index == last
    fw.rope_length(bp - hyst - 1)
    fw.tick()
    assert fw.table_index == last - 1


def test_envelope_flags_are_checked(crane_file):
    for argv, msg in ((["--rope-source", "adc"], "needs --rope-adc-4ma-lsb"),
                      (["--rope-adc-4ma-lsb", "400"], "need --rope-source adc"),
                      (["--max-taps", "8"], "apply to one table")):
        err = io.StringIO()
        assert daf.main(["--crane", str(crane_file), "--dry-run", *argv], out=io.StringIO(), err=err) == 2
        assert msg in err.getvalue()
    with pytest.raises(SystemExit) as exc:          # argparse: usage line, exit 2
        daf.main(["--crane", str(crane_file), "--dry-run", "--max-duration-ratio", "0.5"],
                 out=io.StringIO(), err=io.StringIO())
    assert exc.value.code == 2
