"""Crane descriptions (TOML), their validation, and the CLI."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plant import Crane, Link, load_crane, preset
from plant.cli import main
from plant.maps import table2, table3, write_maps

ROOT = Path(__file__).resolve().parents[2]

ISSUE_TOML = """
[link1]                  # hangs from the trolley
length_m = 0.165         # pin to pin
com_m = 0.0825           # centre of mass, from the upper pin
mass_kg = 0.09912
inertia_kgm2 = 2.26875e-4  # about the centre of mass
[link2]                  # hangs from link 1
length_m = 0.14
com_m = 0.070
mass_kg = 0.07434
inertia_kgm2 = 1.21422e-4
"""


def test_issue_example_equals_preset(tmp_path):
    p = tmp_path / "crane.toml"
    p.write_text(ISSUE_TOML)
    c = load_crane(p)
    assert c.link1 == preset("fmi").link1 and c.link2 == preset("fmi").link2
    assert preset("fmi").link1.inertia_kgm2 == pytest.approx(0.09912 * 0.1657 ** 2 / 12, rel=1e-3)


@pytest.mark.parametrize("edit, msg", [
    (("length_m = 0.165", "length_m = 0.0"), "link1.length_m must be positive"),
    (("mass_kg = 0.07434", "mass_kg = -1"), "link2.mass_kg must be positive"),
    (("com_m = 0.070", "com_m = 0.5"), "link2.com_m"),
    (("inertia_kgm2 = 1.21422e-4", "inertia_kgm2 = \"x\""), "link2.inertia_kgm2 must be a number"),
    (("[link2]", "[linkk2]"), "unknown key"),
    (("com_m = 0.0825", "comm = 0.0825"), "link1"),
])
def test_bad_descriptions_name_the_item(tmp_path, edit, msg, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(ISSUE_TOML.replace(*edit, 1))
    with pytest.raises(ValueError, match=msg):
        load_crane(p)
    assert main(["modes", str(p)]) == 2
    assert msg.split()[0] in capsys.readouterr().err


def test_general_description_errors(tmp_path, capsys):
    p = tmp_path / "mb.toml"
    p.write_text("""
[[body]]
name = "cart"
mass_kg = 1.0
inertia_kgm2 = 0.1
[[joint]]
name = "hook"
kind = "revolute"
body_i = "cart"
body_j = "hoist"
""")
    assert main(["modes", str(p)]) == 2
    err = capsys.readouterr().err
    assert "joint 'hook'" in err and "missing body 'hoist'" in err
    p.write_text("""
[[body]]
name = "cart"
mass_kg = 1.0
inertia_kgm2 = 0.1
[[joint]]
name = "guide"
kind = "translational"
body_i = "cart"
[[joint]]
name = "guide2"
kind = "translational"
body_i = "cart"
""")
    assert main(["modes", str(p)]) == 2
    assert "joint 'guide2' over-constrains" in capsys.readouterr().err


def test_general_description_modes(tmp_path, capsys, table1_bodies_toml):
    # the Table 1 crane written as bodies and joints gives the Lagrangian frequencies
    p = tmp_path / "mb.toml"
    p.write_text("g_mps2 = 9.81\n" + table1_bodies_toml)
    assert main(["modes", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["frequencies_hz"], [1.1007040279, 2.8162793871], rtol=1e-8)
    np.testing.assert_allclose(out["mode_ratios"], [1.4762743, -2.6611392], rtol=1e-6)


def test_cli_modes_json_subprocess():
    r = subprocess.run([sys.executable, "-m", "plant", "modes", "--preset", "fmi", "--json"],
                       capture_output=True, text=True, cwd=ROOT, check=True)
    d = json.loads(r.stdout)
    assert [round(f, 4) for f in d["frequencies_hz"]] == [1.1007, 2.8163]
    assert [round(c, 3) for c in d["mode_ratios"]] == [1.476, -2.661]
    assert sum(d["participation"]) == pytest.approx(1.0)


def test_cli_simulate_with_shaper_and_identify(tmp_path, capsys):
    # a ZV pair on the first mode: the shaped move leaves much less link-1 swing than the unshaped one
    f1 = 1.1007040279
    shaper = tmp_path / "zv.json"
    shaper.write_text(json.dumps({"amplitudes": [0.5, 0.5], "times_s": [0.0, 0.5 / f1]}))
    out_u, out_s = tmp_path / "u.csv", tmp_path / "s.csv"
    assert main(["simulate", "--preset", "fmi", "-o", str(out_u), "--t-end", "8"]) == 0
    assert main(["simulate", "--preset", "fmi", "--shaper", str(shaper), "-o", str(out_s), "--t-end", "8"]) == 0
    u = np.loadtxt(out_u, delimiter=",", skiprows=1)
    s = np.loadtxt(out_s, delimiter=",", skiprows=1)
    assert u[-1, 1] == pytest.approx(1.5) and s[-1, 1] == pytest.approx(1.5)
    late = u[:, 0] > 4.0
    assert np.max(np.abs(s[late, 3])) < 0.35 * np.max(np.abs(u[late, 3]))
    capsys.readouterr()
    assert main(["identify", str(out_u), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["theta1_deg"]["frequencies_hz"][0] == pytest.approx(1.1, abs=0.02)
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["simulate", "--preset", "fmi", "--shaper", str(bad), "-o", str(out_s)]) == 2
    # amplitudes that do not sum to 1 (the move would travel 1.1 x as far): not a shaper
    bad.write_text(json.dumps({"amplitudes": [0.5, 0.6], "times_s": [0.0, 0.3]}))
    capsys.readouterr()
    assert main(["simulate", "--preset", "fmi", "--shaper", str(bad), "-o", str(out_s)]) == 2
    assert "sum to 1" in capsys.readouterr().err


def test_maps_write_png_and_csv(tmp_path):
    paths = write_maps(tmp_path)
    names = {p.name for p in paths}
    for stem in ("fig11_two_rod_modes", "fig12_two_rod_mode_contribution", "fig14_cable_rod_modes",
                 "fig15_cable_rod_mode_ratios", "fig9_10_fft_fig8_condition"):
        assert f"{stem}.png" in names and f"{stem}.csv" in names
        assert (tmp_path / f"{stem}.png").read_bytes()[:4] == b"\x89PNG"
    rows = (tmp_path / "table3_second_mode_hz.csv").read_text().splitlines()
    assert rows[1].split(",")[1] == "5.70170"       # the missing alpha = 1/2 column (errata)
    assert table2()[1, 2] == pytest.approx(0.8125, abs=1e-4) and table3()[1, 2] == pytest.approx(3.2437, abs=1e-4)


def test_link_validation_direct():
    with pytest.raises(ValueError, match="link1.mass_kg must be 0 for a massless cable"):
        Link(1.0, mass_kg=1.0, cable=True, name="link1")
    with pytest.raises(ValueError, match="link2 must be a massive link"):
        Crane(link1=Link.cable_link(1.0), link2=Link.cable_link(1.0, name="link2"))
    with pytest.raises(ValueError, match="preset"):
        preset("tower")
