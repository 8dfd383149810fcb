"""Paper audit against the errata's independently computed figures; the CLI end to end."""
import json
import subprocess
import sys

import pytest

from shapers import Shaper, zvd
from shapers.cli import main
from shapers.paper import audit


@pytest.fixture(scope="module")
def report():
    return {e["eq"]: e for e in audit(include_designs=False)["entries"]}


def test_paper_zvd_9p5_percent(report):
    for eq in ("56", "57"):
        assert report[eq]["printed"]["worst_v_percent"][0] == pytest.approx(9.5, abs=0.06)


def test_paper_eq58_misprint(report):
    e = report["58"]
    assert e["printed"]["v_at_2p4_hz_percent"] == pytest.approx(6.8, abs=0.05)
    exact = e["own"][0]["times_s"]
    assert exact == pytest.approx([0, .2083, .4167, .4545, .6629, .8712, .9091, 1.1174, 1.3258], abs=1e-4)
    assert e["corrected"]["times_s"][5:7] == [0.870, 0.908]


def test_paper_eq61_is_ei_at_1p2_hz(report):
    e = report["61"]
    assert e["verdict"].startswith("exactly the undamped EI")
    assert e["printed"]["worst_v_percent"][0] == pytest.approx(7.0, abs=0.06)


def test_paper_cosi_and_dsi(report):
    cosi = report["62-65"]["printed"]
    assert cosi["sum_amplitudes"] == pytest.approx(1.0011, abs=1e-6)
    assert cosi["worst_v_percent"][1] == pytest.approx(48.7, abs=0.06)
    dsi = report["66-67"]["printed"]
    assert dsi["worst_v_percent"][0] == pytest.approx(29.6, abs=0.06)
    assert dsi["worst_v_percent"][1] == pytest.approx(70.2, abs=0.06)
    assert dsi["insensitivity_at_3p75_hz"] == pytest.approx(0.05, abs=0.005)
    assert dsi["duration_s"] == pytest.approx(1.236, abs=1e-3)


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_design_json(capsys):
    code, out, _ = _run(["design", "zvd", "--freq", "2.0", "--damping", "0.05", "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    ref = zvd(2.0, 0.05)
    assert d["amplitudes"] == pytest.approx(ref.amplitudes.tolist())
    assert d["times_s"] == pytest.approx(ref.times_s.tolist())
    assert d["duration_s"] == pytest.approx(ref.duration_s)
    assert len(d["worst_v"]) == len(d["bands"]) == 1


def test_cli_direct_grid_json_and_check(tmp_path, capsys):
    path = tmp_path / "s.json"
    code, out, _ = _run(["design", "direct", "--band", "0.9:1.1", "--band", "2.8:3.2", "--tick-us", "10000",
                         "--quantize", "--json", "-o", str(path)], capsys)
    assert code == 0
    d = json.loads(out)
    assert max(d["worst_v"]) <= 0.05 and len(d["bands"]) == 2
    assert sum(d["quantized"]["gains_q"]) == 2 ** 15
    sh = Shaper.from_json(path.read_text())
    code, out, _ = _run(["check", str(path), "--band", "0.9:1.1", "--json", "--vtol", "0.05"], capsys)
    c = json.loads(out)
    assert code == 0 and c["ok"] and c["worst_v"][0] == pytest.approx(sh.worst_v[0], abs=1e-9)
    code, out, _ = _run(["check", str(path), "--band", "0.5:0.6", "--vtol", "0.05"], capsys)
    assert code == 1 and "FAILS" in out


@pytest.mark.parametrize("argv, word", [
    (["design", "zv", "--freq", "-1"], "freq_hz"),
    (["design", "zv", "--freq", "1", "--damping", "1.0"], "damping"),
    (["design", "ei", "--freq", "1", "--vtol", "1.5"], "vtol"),
    (["design", "si", "--freq", "1", "--insensitivity", "0"], "insensitivity"),
    (["design", "direct", "--band", "2:1", "--impulses", "3"], "empty"),
    (["design", "direct", "--band", "1:1", "--impulses", "3"], "high_hz"),
    (["design", "direct", "--band", "1:1", "--tick-us", "5000"], "empty"),
    (["design", "direct", "--modes", "1,3", "--impulses", "0"], "n_impulses"),
    (["design", "direct", "--modes", "1,3"], "--impulses"),
    (["design", "zv"], "--freq"),
    (["design", "nope"], "invalid choice"),
])
def test_cli_bad_input_exit_2(argv, word, capsys):
    code, _, err = _run(argv, capsys)
    assert code == 2
    assert word in err


def test_cli_infeasible_exit_3(capsys):
    code, out, err = _run(["design", "direct", "--modes", "1.17,3.75", "--insensitivity", "0.4",
                           "--impulses", "2", "--json"], capsys)
    assert code == 3
    d = json.loads(out)
    assert d["infeasible"] and 0.05 < d["best_v"] <= 1.0
    assert "best worst-case V" in err


def test_cli_plot_png(tmp_path, capsys):
    png = tmp_path / "fig3.png"
    code, _, _ = _run(["plot", "--figure", "3", "-o", str(png)], capsys)
    assert code == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20000
    p2 = tmp_path / "surf.png"
    js = tmp_path / "z.json"
    js.write_text(zvd(1.0).to_json())
    code, _, _ = _run(["plot", str(js), "--surface", "--fmin", "0.2", "--fmax", "3", "-o", str(p2)], capsys)
    assert code == 0 and p2.stat().st_size > 20000


def test_python_dash_m_entry_point():
    r = subprocess.run([sys.executable, "-m", "shapers", "design", "zv", "--freq", "0"], capture_output=True,
                       text=True, cwd=str(__import__("pathlib").Path(__file__).resolve().parents[2]))
    assert r.returncode == 2 and "freq_hz" in r.stderr


def test_paper_cosi_factors_into_1p10_and_2p96_hz(report):
    f = report["62-65"]["printed"]["factors"]
    assert f[0]["rank1_residual"] < 1e-3  # it really is a convolution of two 3-impulse shapers
    assert f[0]["freq_hz"] == pytest.approx(1.10, abs=0.005)
    assert f[1]["freq_hz"] == pytest.approx(2.96, abs=0.005)
    assert f[0]["amplitudes"] == pytest.approx([0.2625, 0.475, 0.2625], abs=2e-3)  # undamped EI 5 %
    assert f[1]["ei_damping"] > 0.01  # the fast factor is skewed like a damped EI


def test_cli_convolve_and_human_output(capsys):
    code, out, _ = _run(["design", "convolve", "--modes", "1.17,3.75", "--insensitivity", "0.4",
                         "--factor", "ei"], capsys)
    assert code == 0
    assert "9 impulses, duration 1.12" in out and "worst V over" in out
    code, out, _ = _run(["design", "ei", "--freq", "1.2", "--json"], capsys)
    assert json.loads(out)["amplitudes"] == pytest.approx([0.2625, 0.475, 0.2625])


def test_cli_check_and_plot_use_the_bands_stored_in_the_file(tmp_path, capsys, monkeypatch):
    """A shaper JSON from ``design`` carries its bands: ``check`` and ``plot`` use them without --band."""
    from shapers import Band, plotting, worst_vibration

    path = tmp_path / "s.json"
    code, _, _ = _run(["design", "direct", "--band", "0.9:1.1", "--band", "2.8:3.2", "--damping", "0.02",
                       "--tick-us", "10000", "-o", str(path)], capsys)
    assert code == 0
    sh = Shaper.from_json(path.read_text())
    code, out, _ = _run(["check", str(path), "--json", "--vtol", "0.05"], capsys)
    c = json.loads(out)
    assert code == 0 and c["bands"] == [b.to_dict() for b in sh.bands]
    # each stored band recomputed here, with its own damping, by the library's V
    want = [worst_vibration(sh, Band(lo, hi, 0.02), n=20001) for lo, hi in ((0.9, 1.1), (2.8, 3.2))]
    assert c["worst_v"] == pytest.approx(want, abs=1e-12)
    code, _, err = _run(["check", str(path), "--damping", "0.1"], capsys)
    assert code == 2 and "--damping goes with --band" in err
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"amplitudes": [0.5, 0.5], "times_s": [0.0, 0.5]}))
    code, _, err = _run(["check", str(bare)], capsys)
    assert code == 2 and "stores no bands" in err

    seen = {}
    monkeypatch.setattr(plotting, "plot_command", lambda out, **kw: seen.update(kw))
    code, _, _ = _run(["plot", str(path), str(path), "-o", str(tmp_path / "p.png")], capsys)
    assert code == 0 and seen["bands"] == list(sh.bands)  # each band once, though two files carry it
    code, _, _ = _run(["plot", str(path), "--band", "1:2", "-o", str(tmp_path / "p.png")], capsys)
    assert code == 0 and seen["bands"] == [Band(1.0, 2.0)]
