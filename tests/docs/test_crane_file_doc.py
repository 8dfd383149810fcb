"""docs/crane-file.md against the code: its examples, keys, mode figures and error messages.

The worked examples are parsed out of the page's TOML blocks and must be the presets (and the
example file) exactly; the mode frequencies it quotes are recomputed with the Lagrangian model and
checked against the linearised multibody model (a second formulation); the key table must list
exactly the keys the loader accepts; each error row must be the message the loader gives.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from plant import actuator, description
from plant.description import crane_from_dict, load_crane, preset
from plant.lagrange import linear_modes
from plant.linearize import linearize

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "crane-file.md"
EXAMPLE = ROOT / "docs" / "examples" / "hook-and-beam.toml"


@pytest.fixture(scope="module")
def text() -> str:
    return DOC.read_text(encoding="utf-8")


def _toml_blocks(text: str) -> list[dict]:
    return [tomllib.loads(b) for b in re.findall(r"```toml\n(.*?)```", text, flags=re.S)]


def test_worked_examples_are_the_presets_and_the_example_file(text):
    blocks = {b["name"]: crane_from_dict(b, name=b["name"]) for b in _toml_blocks(text)}
    assert set(blocks) == {"fmi", "hydraulic", "hook-and-beam", "bay"}
    assert blocks["fmi"] == preset("fmi")
    assert blocks["hydraulic"] == preset("hydraulic")
    assert blocks["bay"] == preset("bay")
    assert blocks["hook-and-beam"] == load_crane(EXAMPLE)


def _crane_for(source: str):
    m = re.fullmatch(r"--preset (\w+)", source)
    return preset(m.group(1)) if m else load_crane(ROOT / source)


def test_quoted_mode_frequencies_are_computed(text):
    quotes = re.findall(r"`plant modes ([^`]+)` gives ([\d.]+) Hz and ([\d.]+) Hz", text)
    assert len(quotes) == 4
    for source, f1, f2 in quotes:
        crane = _crane_for(source)
        lagrange = linear_modes(crane).frequencies_hz
        multibody = linearize(crane).frequencies_hz
        np.testing.assert_allclose(lagrange, multibody, rtol=1e-8)
        for quoted, computed in zip((f1, f2), lagrange):
            decimals = len(quoted.split(".")[1])
            assert float(quoted) == pytest.approx(round(float(computed), decimals), abs=0), source


def test_key_table_lists_exactly_the_accepted_keys(text):
    section = text.split("## Tables and keys", 1)[1].split("\n## ", 1)[0]
    rows = [line.split("|")[1:-1] for line in section.splitlines() if line.startswith("| ")]
    keys = {k.strip() for r in rows[1:] if r[1].strip().startswith("`")
            for k in re.sub(r"`", "", r[1]).split(",")}
    accepted = (set(description._LINK_KEYS) | set(description._TOP_KEYS) | {"mass_kg", "full_speed_mps", "tau_s"}
                | set(description._ENVELOPE_KEYS) | set(description._LOAD_KEYS) | set(actuator._KEYS))
    accepted -= {"trolley", "servo", "link1", "link2", "envelope", "load", "actuator"}
    assert keys == accepted


BAD_FILES = {
    "[link2] has unknown key(s): foo":
        "[link1]\nlength_m = 1.0\ncable = true\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\nfoo = 1\n",
    "crane description needs a [link2] table": "[link1]\nlength_m = 1.0\ncable = true\n",
    "[link1] needs com_m": "[link1]\nlength_m = 1.0\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
                           "inertia_kgm2 = 0.1\n",
    "link1.mass_kg must be 0 for a massless cable link":
        "[link1]\nlength_m = 1.0\ncable = true\nmass_kg = 2\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\n",
    "link2.com_m (1.5) must not exceed link2.length_m (1)":
        "[link1]\nlength_m = 1.0\ncable = true\n[link2]\nlength_m = 1\ncom_m = 1.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\n",
    "link2 must be a massive link, not a cable (the payload hangs at its end)":
        "[link1]\nlength_m = 1.0\ncable = true\n[link2]\nlength_m = 1\ncable = true\n",
    "not valid TOML: ...": "x = \n",
    "link1.length_m must be positive, got -1":
        "[link1]\nlength_m = -1\ncable = true\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\n",
    "link1.length_m must be in [0.001, 1000], got 1e+300":
        "[link1]\nlength_m = 1e300\ncable = true\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\n",
    "[envelope] has unknown key(s): height_m":
        "[link1]\nlength_m = 5.0\ncable = true\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\n[envelope]\nlength_min_m = 1\nlength_max_m = 10\nheight_m = 8\n",
    "link1.length_m (12) must lie in the envelope's range [1, 10]":
        "[link1]\nlength_m = 12.0\ncable = true\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\n[envelope]\nlength_min_m = 1\nlength_max_m = 10\n",
    "envelope.load[beam].mass_kg must be positive, got -2000":
        "[link1]\nlength_m = 5.0\ncable = true\n[link2]\nlength_m = 1\ncom_m = 0.5\nmass_kg = 1\n"
        "inertia_kgm2 = 0.1\n[envelope]\nlength_min_m = 1\nlength_max_m = 10\n[[envelope.load]]\n"
        "name = \"beam\"\nlength_m = 1.7\ncom_m = 1.5\nmass_kg = -2000\ninertia_kgm2 = 2700\n",
}


def test_error_rows_are_the_loaders_messages(text, tmp_path):
    rows = re.findall(r"^\| [^|]+ \| `hook\.toml: (.+)` \|$", text, flags=re.M)
    assert sorted(rows) == sorted(BAD_FILES)
    path = tmp_path / "hook.toml"
    for message, content in BAD_FILES.items():
        path.write_text(content, encoding="utf-8")
        with pytest.raises(ValueError) as err:
            load_crane(path)
        got = str(err.value)
        assert got.startswith(f"{path}: ")
        got = got[len(f"{path}: "):]
        if message.endswith("..."):
            assert got.startswith(message[:-3])
        else:
            assert got == message


def test_bay_corner_table_is_computed(text):
    """The bay crane's table of modes at the envelope's corners is envelope_modes' figures."""
    from plant import envelope_modes
    section = text.split("### A bay crane's envelope", 1)[1].split("\n## ", 1)[0].split("\n### ", 1)[0]
    rows = [r.split("|")[1:-1] for r in section.splitlines() if re.match(r"^\| \d", r)]
    assert len(rows) == 6
    c = preset("bay")
    for r in rows:
        length, load = float(r[0]), r[1].strip().strip("`")
        m = envelope_modes(c, [length], [load])
        computed = [*m.frequencies_hz[0, 0], *m.mode_ratios[0, 0], m.participation[0, 0, 1]]
        for quoted, value in zip(r[2:], computed):
            decimals = len(quoted.strip().split(".")[1])
            assert float(quoted) == pytest.approx(round(float(value), decimals), abs=0), (length, load)
