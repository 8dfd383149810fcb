"""Parameter maps and tables of the paper: every grid point against the general linear model,
the grids' documented ranges, the CSV writers, and the Fig. 8 spectrum.

References (independent of ``plant.maps``): the printed Tables 2 and 3 as corrected in the
errata; ``plant.lagrange.linear_modes`` of the crane each grid point stands for (a uniform rod
or a cable carrying a uniform rod: a second route, the general eigenproblem, instead of the
closed forms the maps use); frequencies scale as sqrt(g); the errata's 2.17 Hz second-mode peak
of free vibration from Fig. 8's initial condition.
"""
import csv

import numpy as np
import pytest

from plant import FIG8_THETA_DEG, Crane, Link, linear_modes, preset
from plant.maps import (TABLE_ALPHAS, TABLE_LENGTHS_M, _write_csv, _write_table, fig9_10_data, fig11_data,
                        fig12_data, fig14_data, fig15_data, table2, table3, write_maps)

# Tables 2 and 3 as corrected in the errata (rows l = 0.1 .. 0.5 m, columns alpha = 1/2, 1, 4/3, 2)
TABLE2 = [[1.5097, 1.2622, 1.1491, 0.9900], [1.0675, 0.8925, 0.8125, 0.7001],
          [0.8716, 0.7287, 0.6634, 0.5716], [0.75486, 0.6311, 0.5745, 0.4950],
          [0.67517, 0.5645, 0.5139, 0.4428]]
TABLE3 = [[5.7017, 4.8224, 4.5873, 4.3473], [4.0317, 3.4100, 3.2437, 3.0740],
          [3.2919, 2.7842, 2.6485, 2.5099], [2.8509, 2.4112, 2.2937, 2.1737],
          [2.5499, 2.1567, 2.0515, 1.9442]]


def two_rods(l1, l2, R, m2=0.5):
    return Crane(link1=Link.uniform_rod(l1, m2 / R, name="link1"), link2=Link.uniform_rod(l2, m2, name="link2"))


def cable_rod(alpha, length):
    return Crane(link1=Link.cable_link(alpha * length), link2=Link.uniform_rod(length, 1.0, name="link2"))


def test_tables_are_the_corrected_printed_tables():
    assert TABLE_ALPHAS.tolist() == [0.5, 1.0, 4 / 3, 2.0]
    assert TABLE_LENGTHS_M.tolist() == [0.1, 0.2, 0.3, 0.4, 0.5]
    np.testing.assert_allclose(table2(), TABLE2, atol=6e-5)
    np.testing.assert_allclose(table3(), TABLE3, atol=6e-5)
    # f ~ sqrt(g): four times the gravity, twice the frequencies
    np.testing.assert_allclose(table2(4 * 9.81), 2 * table2(), rtol=1e-12)
    np.testing.assert_allclose(table3(9.81 / 4), table3() / 2, rtol=1e-12)


def test_fig11_grid_and_values_match_the_general_model():
    d = fig11_data()
    assert d["l2_m"].shape == d["R"].shape == d["f1_hz"].shape == d["f2_hz"].shape == (61, 61)
    assert (d["l2_m"][0, 0], d["l2_m"][-1, 0], d["R"][0, 0], d["R"][0, -1]) == (0.05, 1.5, 0.05, 2.0)
    assert np.all(d["l2_m"][:, 0] == d["l2_m"][:, -1])       # l2 along the first axis, R the second
    d = fig11_data(n=3, l1_m=0.4)
    for i, j in [(0, 0), (1, 2), (2, 1)]:
        l2, R = d["l2_m"][i, j], d["R"][i, j]
        f = linear_modes(two_rods(0.4, l2, R)).frequencies_hz
        np.testing.assert_allclose([d["f1_hz"][i, j], d["f2_hz"][i, j]], f, rtol=1e-10)


def test_fig12_ratio_is_the_modes_share_of_the_link2_swing():
    d = fig12_data()
    assert d["ratio"].shape == (41, 41)
    assert (d["l2_m"][0, 0], d["l2_m"][-1, 0], d["R"][0, 0], d["R"][0, -1]) == (0.5, 1.0, 0.5, 1.0)
    d = fig12_data(n=3, l1_m=0.6)
    for i, j in [(0, 0), (2, 1), (1, 2)]:
        m = linear_modes(two_rods(0.6, d["l2_m"][i, j], d["R"][i, j]))
        p, chi = m.participation, m.mode_ratios
        assert d["ratio"][i, j] == pytest.approx(abs(p[1] * chi[1]) / abs(p[0] * chi[0]), rel=1e-9)


def test_fig14_and_fig15_match_the_cable_rod_crane():
    d14, d15 = fig14_data(), fig15_data()
    assert d14["f1_hz"].shape == d15["chi1"].shape == (61, 61)
    assert (d14["l_m"][0, 0], d14["l_m"][-1, 0], d14["alpha"][0, 0], d14["alpha"][0, -1]) == (0.05, 1.0, 0.05, 2.0)
    assert (d15["l_m"][0, 0], d15["l_m"][-1, 0], d15["alpha"][0, 0], d15["alpha"][0, -1]) == (0.05, 1.0, 0.02, 1.0)
    d14, d15 = fig14_data(n=3), fig15_data(n=3)
    for i, j in [(0, 0), (1, 2), (2, 1)]:
        m = linear_modes(cable_rod(d14["alpha"][i, j], d14["l_m"][i, j]))
        np.testing.assert_allclose([d14["f1_hz"][i, j], d14["f2_hz"][i, j]], m.frequencies_hz, rtol=1e-10)
        m = linear_modes(cable_rod(d15["alpha"][i, j], d15["l_m"][i, j]))
        np.testing.assert_allclose([d15["chi1"][i, j], d15["chi2"][i, j]], m.mode_ratios, rtol=1e-9)


def test_fig9_10_fig8_condition_sampled_at_60_fps_peaks_at_2_17_hz():
    d = fig9_10_data(preset("fmi"), FIG8_THETA_DEG)
    assert d["t"].size == 1201 and d["t"][1] == pytest.approx(1 / 60)
    assert (d["theta1_deg"][0], d["theta2_deg"][0]) == pytest.approx(FIG8_THETA_DEG, abs=1e-9)
    assert d["freqs_hz"][1] == pytest.approx(60 / 1201) and d["freqs_hz"][-1] == pytest.approx(30.0, rel=1e-3)
    assert d["amp1_deg"].shape == d["amp2_deg"].shape == d["freqs_hz"].shape
    # errata: free vibration from Fig. 8's condition shows its second mode at 2.17 Hz; link 2
    # swings more than link 1 in it
    high = d["freqs_hz"] > 1.6
    k = np.argmax(np.where(high, d["amp2_deg"], 0.0))
    assert d["freqs_hz"][k] == pytest.approx(2.17, abs=0.05)
    assert d["amp2_deg"][k] > d["amp1_deg"][k]
    short = fig9_10_data(preset("fmi"), (5.0, 0.0), duration_s=1.0, sample_rate_hz=20.0)
    assert short["t"].size == 21 and short["t"][-1] == pytest.approx(1.0)


def test_table_csv_has_alpha_headers_and_five_decimals(tmp_path):
    p = tmp_path / "t2.csv"
    _write_table(p, table2())
    rows = list(csv.reader(p.open()))
    assert rows[0] == ["l_m", "alpha=0.5", "alpha=1", "alpha=1.33333", "alpha=2"]
    assert [r[0] for r in rows[1:]] == ["0.1", "0.2", "0.3", "0.4", "0.5"]
    assert rows[4][1] == "0.75486" and rows[5][1] == "0.67517"      # the errata's two entries
    np.testing.assert_allclose(np.array([r[1:] for r in rows[1:]], float), TABLE2, atol=6e-5)


def test_surface_csv_is_one_row_per_grid_point(tmp_path):
    p = tmp_path / "s.csv"
    d = {"x": np.arange(6.0).reshape(2, 3), "y": np.pi * np.ones((2, 3)), "z": np.arange(6) / 7}
    _write_csv(p, d)
    rows = list(csv.reader(p.open()))
    assert rows[0] == ["x", "y", "z"] and len(rows) == 7
    assert rows[1] == ["0", "3.141592654", "0"]
    np.testing.assert_allclose(np.array(rows[1:], float)[:, 2], np.arange(6) / 7, rtol=1e-9)
    assert [r[0] for r in rows[1:]] == ["0", "1", "2", "3", "4", "5"]


def png_size(path):
    """Width and height (px) from a PNG's IHDR chunk."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_write_maps_into_a_new_folder_lists_every_file_it_writes(tmp_path, monkeypatch):
    # small grids and a short free swing keep it fast; the full-size data are checked above
    import plant.maps as maps
    for name in ("fig11_data", "fig12_data", "fig14_data", "fig15_data"):
        real = getattr(maps, name)
        monkeypatch.setattr(maps, name, lambda real=real: real(n=5))
    real9 = maps.fig9_10_data
    monkeypatch.setattr(maps, "fig9_10_data", lambda crane, theta0: real9(crane, theta0, duration_s=2.0))
    out = tmp_path / "new" / "maps"                 # parents are created
    paths = write_maps(out, crane=preset("fmi"))
    assert sorted(p.name for p in paths) == sorted(p.name for p in out.iterdir())
    assert len(paths) == len(set(paths)) == 2 + 2 * 6
    # each surface CSV holds its figure's data, one row per grid point
    rows = list(csv.reader((out / "fig14_cable_rod_modes.csv").open()))
    d = fig14_data(n=5)
    assert rows[0] == list(d) and len(rows) == 1 + 5 * 5
    np.testing.assert_allclose(np.array(rows[1:], float), np.column_stack([np.ravel(d[k]) for k in d]), rtol=1e-9)
    # the spectra of Figs. 9-10, one row per frequency bin
    rows = list(csv.reader((out / "fig9_10_fft_fig8_condition.csv").open()))
    d9 = real9(preset("fmi"), FIG8_THETA_DEG, duration_s=2.0)
    assert rows[0] == ["freq_hz", "amp_theta1_deg", "amp_theta2_deg"]
    np.testing.assert_allclose(np.array(rows[1:], float),
                               np.column_stack([d9["freqs_hz"], d9["amp1_deg"], d9["amp2_deg"]]), rtol=1e-9, atol=1e-12)
    # one panel per quantity, every panel the same size: a two-panel surface is twice as wide as a
    # one-panel one, of the same height
    w2, h2 = png_size(out / "fig11_two_rod_modes.png")
    w1, h1 = png_size(out / "fig12_two_rod_mode_contribution.png")
    assert (w2, h2) == (2 * w1, h1)
    assert png_size(out / "fig14_cable_rod_modes.png") == png_size(out / "fig15_cable_rod_mode_ratios.png") == (w2, h2)
    # every panel is filled with its colour map (a figure of empty axes is white and gray)
    import matplotlib.pyplot as plt
    for name in ("fig11_two_rod_modes", "fig12_two_rod_mode_contribution"):
        rgb = plt.imread(out / f"{name}.png")[..., :3]
        coloured = (rgb.max(axis=-1) - rgb.min(axis=-1)) > 0.2
        assert coloured.mean() > 0.25
    # Figs. 9-10 stack the time history over the spectrum: taller than a surface panel is
    w, h = png_size(out / "fig9_10_fft_fig7_condition.png")
    assert h > h1 and png_size(out / "fig9_10_fft_fig8_condition.png") == (w, h)
