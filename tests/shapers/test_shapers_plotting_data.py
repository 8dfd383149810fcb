"""Plots: the data each figure draws (lines, shading, limits, labels), not its pixels.

References: the undamped ZVD's closed form V = cos^2(pi f / 2 f_d) and the library's
``surface``; docs/paper.md ("Figures") for what Figs 3 and 19-22 show; plot_command's
docstring and the CLI's documented defaults for the ranges. The slow designs (SI, the direct
two-mode designs) are replaced by recorders: the test checks what each figure asks for.
"""
import sys
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from shapers import Band, bands_from_modes, convolve, ei, make_shaper, surface, zv, zvd  # noqa: E402
from shapers import paper, plotting  # noqa: E402


def _zvd_pct(f, f_design=1.0):
    return 100 * np.cos(np.pi * np.asarray(f) / (2 * f_design)) ** 2


@pytest.fixture
def ax():
    fig, a = plt.subplots()
    yield a
    plt.close(fig)


def test_curves_draw_v_in_percent_with_bands_and_vtol(ax):
    sh = zvd(1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean stderr: drawing warns about nothing
        plotting.plot_curves(ax, [sh, zv(2.0)], 0.5, 3.0, bands=[Band(0.8, 1.2), Band(2.0, 2.5)], vtol=0.05,
                             title="T")
    lines = ax.get_lines()
    assert len(lines) == 3  # two curves and the Vtol line
    x, y = lines[0].get_data()
    assert len(x) == 2000 and x[0] == 0.5 and x[-1] == 3.0
    assert y == pytest.approx(_zvd_pct(x), abs=1e-9)
    assert lines[1].get_ydata() == pytest.approx(100 * np.abs(np.cos(np.pi * x / 4)), abs=1e-9)
    assert list(lines[2].get_ydata()) == [5.0, 5.0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["zvd (3 imp., 1.000 s)", "zv (2 imp., 0.250 s)", "Vtol = 5 %"]
    spans = [p.get_x() for p in ax.patches], [p.get_x() + p.get_width() for p in ax.patches]
    assert spans == ([0.8, 2.0], [1.2, 2.5])
    assert all(p.get_zorder() < lines[0].get_zorder() for p in ax.patches)  # shading under the curves
    assert ax.get_xlim() == (0.5, 3.0) and ax.get_ylim() == (0.0, 100.0)
    assert ax.get_title() == "T"
    assert ax.get_xlabel() == "frequency (Hz)" and ax.get_ylabel() == "residual vibration V (%)"
    assert all(g.get_visible() for g in ax.xaxis.get_gridlines())


def test_curves_at_a_damping_without_vtol_or_title(ax):
    sh = zvd(1.0, 0.1)
    plotting.plot_curves(ax, [sh], 0.0, 2.0, vtol=None, damping=0.1, n=11)
    (line,) = ax.get_lines()
    x, y = line.get_data()
    assert len(x) == 11
    assert y == pytest.approx(100 * sh.vibration(x, 0.1), abs=1e-12)
    assert x[5] == 1.0 and y[5] < 1e-9  # the damped ZVD's zero at its own (1 Hz, z = 0.1)
    assert not ax.patches and ax.get_title() == ""


def test_surface_draws_v_percent_over_frequency_and_damping(monkeypatch):
    from mpl_toolkits.mplot3d.axes3d import Axes3D
    seen = {}
    real = Axes3D.plot_surface

    def spy(self, X, Y, Z, *a, **kw):
        seen.update(X=X, Y=Y, Z=Z)
        return real(self, X, Y, Z, *a, **kw)

    monkeypatch.setattr(Axes3D, "plot_surface", spy)
    fig = plt.figure()
    sh = zvd(1.0)
    plotting.plot_surface(fig, sh, 0.5, 2.5, zmax=0.2)
    X, Y, Z = seen["X"], seen["Y"], seen["Z"]
    assert X.shape == Y.shape == Z.shape == (60, 160)
    assert (X[0, 0], X[0, -1], Y[0, 0], Y[-1, 0]) == (0.5, 2.5, 0.0, 0.2)
    assert Z == pytest.approx(100 * surface(sh, X[0], Y[:, 0]), abs=1e-12)
    assert Z[0] == pytest.approx(_zvd_pct(X[0]), abs=1e-9)  # z = 0 row: the closed form
    (ax3,) = [a for a in fig.axes if a.name == "3d"]
    # the figure's one plot fills it (beside its colour bar): more than half its height and width
    _, _, width, height = ax3.get_position().bounds
    assert height > 0.5 and width > 0.5
    assert ax3.get_title() == "zvd: V over frequency and damping"
    assert (ax3.get_xlabel(), ax3.get_ylabel(), ax3.get_zlabel()) == ("frequency (Hz)", "damping ratio", "V (%)")
    plt.close(fig)
    fig = plt.figure()
    plotting.plot_surface(fig, sh, 0.5, 2.5, title="mine")
    assert [a for a in fig.axes if a.name == "3d"][0].get_title() == "mine"
    assert seen["Y"][-1, 0] == 0.3  # zmax defaults to 0.3
    plt.close(fig)


@pytest.fixture
def recorded(monkeypatch):
    """plot_curves / plot_surface replaced by recorders of their arguments."""
    calls = []
    monkeypatch.setattr(plotting, "plot_curves", lambda ax, shapers, lo, hi, bands, vtol, title="":
                        calls.append(("curves", list(shapers), lo, hi, list(bands), vtol, title)))
    monkeypatch.setattr(plotting, "plot_surface", lambda fig, sh, lo, hi, title="":
                        calls.append(("surface", [sh], lo, hi, None, None, title)))
    return calls


def test_plot_command_default_range_is_zero_to_1p5_times_the_top_band(recorded, tmp_path):
    out = tmp_path / "a.png"
    sh = zvd(1.0)
    plotting.plot_command(str(out), shapers=[sh], bands=[Band(0.8, 1.2), Band(2.0, 3.0)])
    assert recorded[-1] == ("curves", [sh], 0.0, 4.5, [Band(0.8, 1.2), Band(2.0, 3.0)], 0.05, "")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plotting.plot_command(str(out), shapers=[sh])  # no band: top is 1 Hz, so 0 .. 1.5 Hz
    assert recorded[-1][2:4] == (0.0, 1.5)
    plotting.plot_command(str(out), shapers=[sh], bands=[Band(0.1, 0.2)])  # bands below 1 Hz: still 1.5
    assert recorded[-1][2:4] == (0.0, 1.5)
    plotting.plot_command(str(out), shapers=[sh], fmin_hz=0.5)
    assert recorded[-1][2:4] == (0.5, 1.5)
    plotting.plot_command(str(out), shapers=[sh], fmax_hz=3.0, vtol=None)
    assert recorded[-1][2:6] == (0.0, 3.0, [], None)
    plotting.plot_command(str(out).replace(".png", ".PNG"), shapers=[sh], fmin_hz=0.0, fmax_hz=2.0)
    assert recorded[-1][2:4] == (0.0, 2.0)


def test_plot_command_surface_of_the_first_shaper_from_just_above_zero(recorded, tmp_path):
    a, b = zvd(1.0), zv(1.0)
    plotting.plot_command(str(tmp_path / "s.png"), shapers=[a, b], surface=True, fmin_hz=0.0, fmax_hz=3.0)
    assert recorded[-1] == ("surface", [a], 1e-3, 3.0, None, None, "")
    plotting.plot_command(str(tmp_path / "s.png"), shapers=[a], surface=True, fmin_hz=0.5, fmax_hz=3.0)
    assert recorded[-1][2:4] == (0.5, 3.0)


@pytest.mark.parametrize("kw, word", [
    ({"output": "x.pdf", "shapers": [zv(1.0)]}, "must be a .png"),
    ({"output": "x.png"}, "give shaper JSON files or --figure"),
    ({"output": "x.png", "shapers": [zv(1.0)], "fmin_hz": 2.0, "fmax_hz": 2.0}, "0 <= fmin < fmax"),
    ({"output": "x.png", "shapers": [zv(1.0)], "fmin_hz": 3.0, "fmax_hz": 2.0}, "0 <= fmin < fmax"),
    ({"output": "x.png", "shapers": [zv(1.0)], "fmin_hz": -0.1, "fmax_hz": 2.0}, "0 <= fmin < fmax"),
])
def test_plot_command_bad_input(kw, word, recorded, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=word):
        plotting.plot_command(**kw)
    assert recorded == []


# ---- the paper's figures (docs/paper.md, "Figures") -------------------------------------------

@pytest.fixture
def slow_designs(monkeypatch):
    """si and design_direct (imported by _figure_set at call time) replaced by recorders."""
    calls = []

    def fake_si(f, z, ins, vtol):
        calls.append(("si", f, z, ins, vtol))
        return zv(f, z)

    def fake_direct(bands, **kw):
        calls.append(("direct", tuple(bands), kw))
        return zvd(1.0).verified(bands)

    monkeypatch.setattr(sys.modules["shapers.si"], "si", fake_si)
    monkeypatch.setattr(sys.modules["shapers.multimode"], "design_direct", fake_direct)
    return calls


def _same(a, b):
    return np.array_equal(a.amplitudes, b.amplitudes) and np.array_equal(a.times_s, b.times_s)


def test_figure_3_is_zv_zvd_ei_and_si_at_1_hz(slow_designs):
    shapers, bands, lo, hi, title = plotting._figure_set("3")
    assert [s.kind for s in shapers] == ["zv", "zvd", "ei", "zv"]
    assert _same(shapers[0], zv(1.0)) and _same(shapers[1], zvd(1.0)) and _same(shapers[2], ei(1.0))
    assert slow_designs == [("si", 1.0, 0.0, 0.6, 0.05)]  # SI with I = 0.6 at 1 Hz
    assert bands == [Band(0.7, 1.3)] and (lo, hi) == (0.0, 2.0)
    assert "Fig. 3" in title


def test_figure_19_is_exact_zvd_zvd_and_eqs_59_60(slow_designs):
    shapers, bands, lo, hi, title = plotting._figure_set("19")
    assert _same(shapers[0], convolve(zvd(1.1), zvd(2.4)))
    assert _same(shapers[1], make_shaper(*paper.EQ59_60))
    assert bands == [Band(0.9, 1.5), Band(2.0, 3.5)] and (lo, hi) == (0.0, 5.0)
    assert "Fig. 19" in title and slow_designs == []


def test_figure_20_is_eq_61_and_si_at_1p17_hz(slow_designs):
    spec = bands_from_modes(paper.SPEC_MODES_HZ, paper.SPEC_I)
    shapers, bands, lo, hi, title = plotting._figure_set("20")
    assert _same(shapers[0], make_shaper(*paper.EQ61)) and len(shapers) == 2
    assert slow_designs == [("si", 1.17, 0.0, 0.4, 0.05)]
    assert bands == spec[:1] and (lo, hi) == (0.0, 5.0) and "Fig. 20" in title


@pytest.mark.parametrize("name", ["21", "spec"])
def test_figure_21_is_cosi_dsi_ei_ei_direct_7_and_the_5_ms_grid(name, slow_designs):
    spec = tuple(bands_from_modes(paper.SPEC_MODES_HZ, paper.SPEC_I))
    shapers, bands, lo, hi, title = plotting._figure_set(name)
    assert len(shapers) == 5
    assert _same(shapers[0], make_shaper(*paper.EQ62_65)) and _same(shapers[1], make_shaper(*paper.EQ66_67))
    assert _same(shapers[2], convolve(ei(1.17), ei(3.75)))
    assert slow_designs == [("direct", spec, {"n_impulses": 7}), ("direct", spec, {"sample_time_s": 0.005})]
    assert tuple(bands) == spec and (lo, hi) == (0.0, 5.5) and "Fig. 21" in title


def test_figure_22_is_the_surface_of_the_7_impulse_direct_shaper(slow_designs, recorded, tmp_path):
    spec = tuple(bands_from_modes(paper.SPEC_MODES_HZ, paper.SPEC_I))
    shapers, bands, lo, hi, title = plotting._figure_set("22")
    assert len(shapers) == 1 and slow_designs == [("direct", spec, {"n_impulses": 7})]
    assert tuple(bands) == spec and (lo, hi) == (0.5, 5.5) and "Fig. 22" in title
    plotting.plot_command(str(tmp_path / "f.png"), figure="22")  # drawn as a surface
    assert recorded[-1][0] == "surface" and recorded[-1][2:4] == (0.5, 5.5)
    with pytest.raises(ValueError, match="figure must be one of"):
        plotting._figure_set("4")


def test_plot_command_figure_adds_its_set_after_the_given_shapers(slow_designs, recorded, tmp_path):
    mine = zvd(2.0)
    plotting.plot_command(str(tmp_path / "f.png"), shapers=[mine], figure="19", fmax_hz=4.0)
    kind, shapers, lo, hi, bands, vtol, title = recorded[-1]
    assert kind == "curves" and shapers[0] is mine and len(shapers) == 3
    assert (lo, hi) == (0.0, 4.0) and bands == [Band(0.9, 1.5), Band(2.0, 3.5)] and "Fig. 19" in title
    plotting.plot_command(str(tmp_path / "f.png"), figure="19", bands=[Band(1.0, 2.0)], fmin_hz=0.5)
    assert recorded[-1][2:5] == (0.5, 5.0, [Band(1.0, 2.0)])  # given bands win over the figure's
