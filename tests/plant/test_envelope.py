"""The crane's envelope (issue 14): the [envelope] table of the crane file, configure(), the
modes on a grid (envelope_modes) against linear_modes point by point and against closed forms,
the bay preset's numbers recomputed from its parts, and ``plant envelope``."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from plant import Crane, Envelope, Link, Load, configure, envelope_modes, linear_modes, preset
from plant.cli import main
from plant.description import crane_from_dict, load_crane
from plant.envelope import MAX_GRID_LENGTHS, envelope_lengths_m, envelope_modes_figure
from plant.lagrange import cable_rod_frequencies_hz, cable_rod_mode_ratio

G = 9.81


def _bay_dict() -> dict:
    import tomllib
    from plant.description import preset_path
    return tomllib.loads(preset_path("bay").read_text(encoding="utf-8"))


# ------------------------------------------------------------------------------ the file

def test_bay_preset_has_its_envelope_and_the_empty_load_is_the_files_link2():
    c = preset("bay")
    env = c.envelope
    assert (env.length_min_m, env.length_max_m) == (1.0, 10.0)
    assert env.load_names == ("empty", "crate-1t", "beam-2t")
    empty = env.load("empty")
    assert empty.link2() == c.link2          # a load without link-2 keys is the file's [link2]
    assert env.load("beam-2t").mass_kg == 2007.5
    assert c.hook_offset_m == pytest.approx(0.25)
    assert preset("fmi").envelope is None and preset("hydraulic").envelope is None


def _with_envelope(**env) -> dict:
    d = _bay_dict()
    d["envelope"] = {**d["envelope"], **env}
    return d


@pytest.mark.parametrize("change, message", [
    ({"foo": 1}, r"^\[envelope\] has unknown key\(s\): foo$"),
    ({"length_min_m": 10.0}, r"^envelope.length_min_m \(10.0\) must be below envelope.length_max_m \(10.0\)$"),
    ({"length_min_m": -1.0}, r"^envelope.length_min_m must be positive, got -1.0$"),
    ({"length_max_m": 1e300}, r"^envelope.length_max_m must be in \[0.001, 1000\], got 1e\+300$"),
    ({"length_max_m": "10"}, r"^envelope.length_max_m must be a number, got '10'$"),
    ({"length_max_m": 5.0}, r"^link1.length_m \(5.5\) must lie in the envelope's range \[1, 5\]$"),
    ({"length_min_m": 0.2}, r"^envelope.length_min_m \(0.2\) must not be below link 1's centre-to-lower-pin"),
    ({"load": 3}, r"^envelope.load must be an array of tables"),
])
def test_envelope_table_errors_are_one_line(change, message):
    with pytest.raises(ValueError, match=message):
        crane_from_dict(_with_envelope(**change))


def _with_load(**load) -> dict:
    d = _bay_dict()
    d["envelope"]["load"] = [dict(d["envelope"]["load"][2], **load)]
    return d


@pytest.mark.parametrize("change, message", [
    ({"colour": "red"}, r"^\[\[envelope.load\]\] number 1 has unknown key\(s\): colour$"),
    ({"name": "a b"}, r"^envelope load name must be letters"),
    ({"mass_kg": -1}, r"^envelope.load\[beam-2t\].mass_kg must be positive, got -1$"),
    ({"inertia_kgm2": 2e6}, r"^envelope.load\[beam-2t\].inertia_kgm2 must be in \[0, 1e\+06\], got 2000000.0$"),
    ({"com_m": 3.0}, r"^envelope.load\[beam-2t\].com_m \(3.0\) must not exceed envelope.load\[beam-2t\].length_m"),
    ({"com_m": 0.0}, r"^envelope.load\[beam-2t\].com_m must be positive"),
    ({"link1_mass_kg": 0.0}, r"^envelope.load\[beam-2t\].link1_mass_kg must be positive, got 0.0$"),
    ({"damping_nms": float("nan")}, r"^envelope.load\[beam-2t\].damping_nms must be finite"),
])
def test_load_errors_name_the_load_and_the_key(change, message):
    with pytest.raises(ValueError, match=message):
        crane_from_dict(_with_load(**change))


def test_a_load_gives_all_of_its_link2_values_or_none():
    d = _bay_dict()
    d["envelope"]["load"] = [{"name": "half", "mass_kg": 3.0}]
    with pytest.raises(ValueError, match=r"^\[\[envelope.load\]\] number 1 needs length_m \(or none of"):
        crane_from_dict(d)
    d["envelope"]["load"] = [{"length_m": 1.0}]
    with pytest.raises(ValueError, match=r"^\[\[envelope.load\]\] number 1 needs name$"):
        crane_from_dict(d)
    d["envelope"]["load"] = [{"name": "x"}, {"name": "x"}]
    with pytest.raises(ValueError, match="envelope load names must be unique: x repeated"):
        crane_from_dict(d)


def test_a_cable_link1_takes_no_hook_masses(tmp_path):
    text = ("[link1]\nlength_m = 1.2\ncable = true\n[link2]\nlength_m = 0.6\ncom_m = 0.3\nmass_kg = 20.0\n"
            "inertia_kgm2 = 0.6\n[envelope]\nlength_min_m = 0.5\nlength_max_m = 3.0\n"
            "[[envelope.load]]\nname = \"rod\"\nlink1_mass_kg = 5.0\n")
    f = tmp_path / "hyd.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=r"hyd.toml: envelope.load\[rod\] sets link1 mass values, but link1 is a "
                                         r"massless cable$"):
        load_crane(f)
    f.write_text(text.replace("link1_mass_kg = 5.0\n", ""))
    c = load_crane(f)
    assert c.envelope.load("rod").link2() == c.link2 and c.hook_offset_m == 0.0


def test_damping_of_a_load_defaults_to_the_files_link2():
    d = _bay_dict()
    d["link2"]["damping_nms"] = 0.5
    d["envelope"]["load"][2]["damping_nms"] = 2.0
    env = crane_from_dict(d).envelope
    assert [ld.damping_nms for ld in env.loads] == [0.5, 0.5, 2.0]


# ------------------------------------------------------------------------------ configure

def test_configure_keeps_the_hooks_distance_to_the_lower_pin():
    c = preset("bay")
    assert configure(c, c.link1.length_m) == c.replace(name="bay-5.5m-link2")
    for length in (1.0, 3.3, 10.0):
        k = configure(c, length, "crate-1t")
        assert k.link1.length_m == length
        assert k.link1.length_m - k.link1.com_m == pytest.approx(c.hook_offset_m, abs=1e-14)
        assert (k.link1.mass_kg, k.link1.inertia_kgm2) == (c.link1.mass_kg, c.link1.inertia_kgm2)
        assert k.link2 == c.envelope.load("crate-1t").link2()
        assert k.envelope == c.envelope and k.name == f"bay-{length:g}m-crate-1t"
    heavy = Load("heavy-hook", 2.0, 1.0, 100.0, 30.0, link1_mass_kg=120.0, link1_inertia_kgm2=3.0)
    k = configure(c, 4.0, heavy)
    assert (k.link1.mass_kg, k.link1.inertia_kgm2, k.link2.mass_kg) == (120.0, 3.0, 100.0)


@pytest.mark.parametrize("length, load, message", [
    (0.5, None, r"length_m must lie in the envelope's range \[1, 10\] m, got 0.5"),
    (float("nan"), None, "length_m must lie in the envelope's range"),
    ("5", None, "length_m must be a number"),
    (5.0, "piano", r"no load 'piano' in the envelope \(loads: empty, crate-1t, beam-2t\)"),
    (5.0, 3, "load must be a Load, a load's name or None"),
])
def test_configure_refuses_points_outside_the_envelope(length, load, message):
    with pytest.raises(ValueError, match=message):
        configure(preset("bay"), length, load)


def test_configure_needs_an_envelope():
    with pytest.raises(ValueError, match=r"crane 'fmi' has no \[envelope\]"):
        configure(preset("fmi"), 0.165)


# ------------------------------------------------------------------------------ modes on a grid

def test_envelope_modes_equal_linear_modes_point_by_point():
    c = preset("bay")
    lengths = np.array([1.0, 1.7, 4.2, 10.0])
    m = envelope_modes(c, lengths)
    assert m.frequencies_hz.shape == m.mode_ratios.shape == m.damping_ratios.shape == (4, 3, 2)
    for i, length in enumerate(lengths):
        for j, name in enumerate(m.load_names):
            ref = linear_modes(configure(c, length, name))
            np.testing.assert_allclose(m.frequencies_hz[i, j], ref.frequencies_hz, rtol=1e-12)
            np.testing.assert_allclose(m.mode_ratios[i, j], ref.mode_ratios, rtol=1e-9)
            np.testing.assert_allclose(m.participation[i, j], ref.participation, rtol=1e-9)
    # with damping: the modal damping ratios too
    d = _bay_dict()
    d["link1"]["damping_nms"] = 40.0
    d["envelope"]["load"][1]["damping_nms"] = 300.0
    cd = crane_from_dict(d)
    md = envelope_modes(cd, lengths, ["crate-1t", None])
    assert md.load_names == ("crate-1t", "link2")
    for i, length in enumerate(lengths):
        for j, ld in enumerate(("crate-1t", None)):
            ref = linear_modes(configure(cd, length, ld))
            np.testing.assert_allclose(md.damping_ratios[i, j], ref.damping_ratios, rtol=1e-9)
    assert np.all(md.damping_ratios > 0)


def _point_mass_double_pendulum_hz(m1, m2, l1, l2, g=G):
    """Closed form: w^2 = g [(m1+m2)(l1+l2) -+ sqrt((m1+m2)((m1+m2)(l1+l2)^2 - 4 m1 l1 l2))] / (2 m1 l1 l2)."""
    s = m1 + m2
    root = np.sqrt(s * (s * (l1 + l2) ** 2 - 4 * m1 * l1 * l2))
    w2 = g * (s * (l1 + l2) + np.array([-root, root])) / (2 * m1 * l1 * l2)
    return np.sqrt(w2) / (2 * np.pi)


def test_point_mass_hook_and_load_match_the_double_pendulum_closed_form():
    m1, m2, l2 = 60.0, 500.0, 2.0
    crane = Crane(link1=Link(5.0, 5.0, m1, 0.0, name="link1"), link2=Link(l2, l2, m2, 0.0, name="link2"),
                  envelope=Envelope(1.0, 10.0, (Load("p", l2, l2, m2, 0.0),)))
    lengths = np.linspace(1.0, 10.0, 7)
    m = envelope_modes(crane, lengths)
    for i, length in enumerate(lengths):
        np.testing.assert_allclose(m.frequencies_hz[i, 0], _point_mass_double_pendulum_hz(m1, m2, length, l2),
                                   rtol=1e-12)


def test_a_light_load_leaves_the_hook_a_single_pendulum_at_both_ends_of_the_hoist():
    crane = Crane(link1=Link(5.0, 5.0, 1000.0, 0.0, name="link1"), link2=Link(0.3, 0.3, 1e-6, 0.0, name="link2"),
                  envelope=Envelope(1.0, 10.0))
    m = envelope_modes(crane, [1.0, 10.0])
    assert m.load_names == ("link2",)
    np.testing.assert_allclose(m.frequencies_hz[:, 0, 0], np.sqrt(G / np.array([1.0, 10.0])) / (2 * np.pi),
                               rtol=1e-8)


def test_hoisting_a_cable_matches_the_cable_rod_closed_form():
    rod = Link.uniform_rod(0.6, 20.0, "link2")
    crane = Crane(link1=Link.cable_link(1.2), link2=rod, envelope=Envelope(0.3, 6.0))
    lengths = np.linspace(0.3, 6.0, 9)
    m = envelope_modes(crane, lengths)
    f1, f2 = cable_rod_frequencies_hz(lengths / 0.6, 0.6)
    np.testing.assert_allclose(m.frequencies_hz[:, 0, 0], f1, rtol=1e-12)
    np.testing.assert_allclose(m.frequencies_hz[:, 0, 1], f2, rtol=1e-12)
    c1, c2 = cable_rod_mode_ratio(lengths / 0.6)
    np.testing.assert_allclose(m.mode_ratios[:, 0, 0], c1, rtol=1e-9)
    np.testing.assert_allclose(m.mode_ratios[:, 0, 1], c2, rtol=1e-9)


def test_envelope_modes_refuse_lengths_outside_and_bad_grids():
    c = preset("bay")
    with pytest.raises(ValueError, match="must lie in the envelope's range"):
        envelope_modes(c, [1.0, 10.5])
    with pytest.raises(ValueError, match="non-empty 1-D"):
        envelope_modes(c, [])
    with pytest.raises(ValueError, match="whole number in"):
        envelope_lengths_m(c, 1)

    with pytest.raises(ValueError, match="whole number in"):
        envelope_lengths_m(c, True)               # a bool is not a count
    with pytest.raises(ValueError, match="whole number in"):
        envelope_lengths_m(c, 3.0)                # nor a float, even a whole one
    with pytest.raises(ValueError, match="whole number in"):
        envelope_lengths_m(c, MAX_GRID_LENGTHS + 1)
    top = envelope_lengths_m(c, MAX_GRID_LENGTHS)  # the bound itself is allowed
    assert top.size == MAX_GRID_LENGTHS and (top[0], top[-1]) == (1.0, 10.0)


def test_a_hoisted_cable_stays_a_cable():
    """A cable link 1 hoisted to any length is still a cable: no hook offset, no mass."""
    crane = Crane(link1=Link.cable_link(1.2), link2=Link.uniform_rod(0.6, 20.0, "link2"),
                  envelope=Envelope(0.3, 6.0))
    hoisted = configure(crane, 4.0)
    assert hoisted.link1.cable and hoisted.link1.length_m == 4.0
    assert hoisted.hook_offset_m == 0.0 and hoisted.link1.mass_kg == 0.0


def test_envelope_modes_are_a_frozen_record():
    m = envelope_modes(preset("bay"), [1.0, 10.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.lengths_m = np.array([2.0])


def test_the_envelope_figure_draws_each_loads_two_modes_and_the_grid():
    """What the plot shows is the grid's numbers: one solid (mode 1) and one dashed (mode 2) line
    per load in the load's own colour, labelled with its mode's number, the coarse grid as
    markers on the same colour, a log frequency axis, the default title and a grid."""
    import matplotlib.pyplot as plt

    c = preset("bay")
    dense = envelope_modes(c, envelope_lengths_m(c, 12))
    coarse = envelope_modes(c, envelope_lengths_m(c, 3))
    fig = envelope_modes_figure(dense, grid=coarse)
    try:
        ax = fig.axes[0]
        lines = ax.get_lines()
        assert len(lines) == 4 * len(dense.load_names)          # 2 modes + 2 marker sets per load
        solid = [ln for ln in lines if ln.get_linestyle() == "-"]
        dashed = [ln for ln in lines if ln.get_linestyle() == "--"]
        markers = [ln for ln in lines if ln.get_marker() == "o"]
        assert len(solid) == len(dashed) == len(dense.load_names)
        for j, name in enumerate(dense.load_names):
            for k, line in ((0, solid[j]), (1, dashed[j])):
                assert line.get_label() == f"{name}, mode {k + 1}"
                np.testing.assert_array_equal(line.get_xdata(), dense.lengths_m)
                np.testing.assert_array_equal(line.get_ydata(), dense.frequencies_hz[:, j, k])
                mark = markers[2 * j + k]
                assert mark.get_color() == line.get_color()
                np.testing.assert_array_equal(mark.get_xdata(), coarse.lengths_m)
                np.testing.assert_array_equal(mark.get_ydata(), coarse.frequencies_hz[:, j, k])
            assert solid[j].get_color() == dashed[j].get_color()
        assert len({ln.get_color() for ln in solid}) == len(dense.load_names)   # a colour per load
        assert ax.get_yscale() == "log"
        assert ax.get_title() == "mode frequencies over the envelope"
        fig.canvas.draw()                       # the ticks (and their grid lines) exist once drawn
        grid_lines = ax.xaxis.get_gridlines() + ax.yaxis.get_gridlines()
        assert grid_lines and all(gl.get_visible() for gl in grid_lines)
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert legend == [f"{name}, mode {k}" for name in dense.load_names for k in (1, 2)]
    finally:
        plt.close(fig)
    fig = envelope_modes_figure(dense, title="bay")
    try:
        assert fig.axes[0].get_title() == "bay" and len(fig.axes[0].get_lines()) == 2 * len(dense.load_names)
    finally:
        plt.close(fig)


# ------------------------------------------------------------------------------ the bay preset's numbers

#: The parts of the bay preset's links (docs/crane-file.md, "A bay crane's envelope"):
#: (mass kg, depth of its centre below the hook pin m, horizontal offset m, inertia about its own
#: centre kg m^2). The sling: master link 1.3 kg, two 1.5 m chain legs 2.1 kg each, two hooks 1.0 kg.
LEG_M, LEG_L = 1.5, 1.5


def _sling(half_spread_m):
    drop = math.sqrt(LEG_L ** 2 - half_spread_m ** 2)
    leg_j = 2.1 * LEG_L ** 2 / 12
    parts = [(1.3, 0.05, 0.0, 0.0)]
    for side in (-1, 1):
        parts += [(2.1, drop / 2, side * half_spread_m / 2, leg_j), (1.0, drop, side * half_spread_m, 0.0)]
    return parts, drop


def _composite(parts):
    m = sum(p[0] for p in parts)
    y = sum(p[0] * p[1] for p in parts) / m
    x = sum(p[0] * p[2] for p in parts) / m
    j = sum(p[3] + p[0] * ((p[1] - y) ** 2 + (p[2] - x) ** 2) for p in parts)
    return m, y, j


def test_the_bay_loads_are_their_parts():
    env = preset("bay").envelope
    empty = _composite([(1.3, 0.05, 0.0, 0.0), (4.2, 0.75, 0.0, 4.2 * 1.5 ** 2 / 12), (2.0, 1.45, 0.0, 0.0)])
    parts, drop = _sling(0.6)
    crate = _composite(parts + [(1000.0, drop + 0.5, 0.0, 1000.0 * (1.2 ** 2 + 1.0 ** 2) / 12)])
    crate_len = drop + 1.0
    parts, drop = _sling(0.75)
    beam = _composite(parts + [(2000.0, drop + 0.431 / 2, 0.0, 2000.0 * (4.0 ** 2 + 0.431 ** 2) / 12)])
    beam_len = drop + 0.431
    for name, (m, com, j), length in (("empty", empty, 1.5), ("crate-1t", crate, crate_len),
                                      ("beam-2t", beam, beam_len)):
        ld = env.load(name)
        assert ld.mass_kg == pytest.approx(m, rel=1e-12)
        assert ld.com_m == pytest.approx(com, abs=1e-4)
        assert ld.inertia_kgm2 == pytest.approx(j, rel=5e-4)
        assert ld.length_m == pytest.approx(length, abs=1e-4)
    hook = preset("bay").link1
    assert hook.inertia_kgm2 == pytest.approx(60.0 * (0.45 ** 2 + 0.3 ** 2) / 12, rel=1e-12)


# ------------------------------------------------------------------------------ the command line

def test_plant_envelope_json_is_the_grid(capsys):
    assert main(["envelope", "--preset", "bay", "--lengths", "4", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["crane"] == "bay" and doc["lengths_m"] == [1.0, 4.0, 7.0, 10.0]
    assert doc["load_names"] == ["empty", "crate-1t", "beam-2t"]
    f = np.array(doc["frequencies_hz"])
    assert f.shape == (4, 3, 2) and np.array(doc["mode_ratios"]).shape == (4, 3, 2)
    ref = linear_modes(configure(preset("bay"), 7.0, "beam-2t")).frequencies_hz
    np.testing.assert_allclose(f[2, 2], ref, rtol=1e-12)
    assert doc["length_min_m"] == 1.0 and doc["length_max_m"] == 10.0


def test_plant_envelope_text_and_plot(capsys, tmp_path):
    png = tmp_path / "env.png"
    assert main(["envelope", "--preset", "bay", "--lengths", "2", "--plot", str(png)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["length_m", "load", "f1_hz", "f2_hz", "zeta1", "zeta2", "chi1", "chi2"]
    assert len(out) == 1 + 2 * 3 and out[1].split()[:4] == ["1.000", "empty", "0.4211", "0.6354"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv, needle", [
    (["envelope", "--preset", "fmi"], "crane 'fmi' has no [envelope]"),
    (["envelope"], "envelope needs a crane: --crane FILE or --preset NAME"),
    (["envelope", "--preset", "bay", "--lengths", "1"], "--lengths must be a count in [2, 10000], got 1"),
    (["envelope", "--preset", "bay", "--plot", "/nonexistent/x.png"], "--plot"),
])
def test_plant_envelope_bad_input_is_one_line_exit_2(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_the_left_out_rope_mass_moves_f1_by_the_documented_1_5_percent():
    """docs/crane-file.md: 4 falls of 9 mm rope (0.33 kg/m each) along 10 m raise the empty
    hook's f1 by 1.5 %: the rope added to link 1 as a uniform rod."""
    c = configure(preset("bay"), 10.0, "empty")
    rope_kg = 4 * 0.33 * 10.0
    m, com, j = _composite([(c.link1.mass_kg, c.link1.com_m, 0.0, c.link1.inertia_kgm2),
                            (rope_kg, 5.0, 0.0, rope_kg * 10.0 ** 2 / 12)])
    with_rope = c.replace(link1=Link(10.0, com, m, j, name="link1"), envelope=None)
    ratio = linear_modes(with_rope).frequencies_hz[0] / linear_modes(c).frequencies_hz[0]
    assert round((ratio - 1) * 100, 1) == 1.5
