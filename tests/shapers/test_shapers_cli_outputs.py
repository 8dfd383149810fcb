"""CLI: what each command prints (--json and text) and exits with, checked against the library.

References: docs/cli.md (the exit-code table, the defaults I = 0.4, Vtol 5 %, max swing 25 deg,
--quantize on wire.json's tick), the library's own functions called directly (closed-form
shapers, ``convolve``, ``quantize``, ``worst_vibration``), and hand-computed bands
[(1 - I/2) f, (1 + I/2) f]. Designs are closed forms only (fast); where a slow design (SI, the
crane's amplitude bands) is wired in, a recorder stands in for it and the test checks what the
command passes to it and does with its result.
"""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from shapers import (Band, InfeasibleSpecError, ShaperError, convolve, ei, mzv, quantize,
                     worst_vibration, zv, zvd, zvdd, zvdn)
from shapers import cli
from shapers.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def _json(argv, capsys):
    code, out, err = _run(argv + ["--json"], capsys)
    assert code == 0, err
    return json.loads(out)


def _bands(d):
    return [(b["low_hz"], b["high_hz"], b["damping"]) for b in d["bands"]]


def test_exit_constants_are_the_documented_codes():
    # docs/cli.md, the table of `python -m shapers`: code | constant | meaning
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    section = text.split("## `python -m shapers`", 1)[1].split("\n## ", 1)[0]
    rows = dict((name, int(code)) for code, name in re.findall(r"^\| (\d) \| `(EXIT_\w+)` \|", section, re.M))
    assert rows == {"EXIT_OK": 0, "EXIT_CHECK_FAILED": 1, "EXIT_BAD_INPUT": 2, "EXIT_INFEASIBLE": 3,
                    "EXIT_DESIGN_FAILED": 4}
    assert {k: getattr(cli, k) for k in rows} == rows


# ---- single-mode kinds --------------------------------------------------------------------------

@pytest.mark.parametrize("argv, ref", [
    (["zv", "--freq", "1.5", "--damping", "0.1"], lambda: zv(1.5, 0.1)),
    (["zvdd", "--freq", "1.5"], lambda: zvdd(1.5, 0.0)),
    (["mzv", "--freq", "1.5", "--damping", "0.05"], lambda: mzv(1.5, 0.05)),
    (["zvdn", "--freq", "1.5"], lambda: zvdn(1.5, 0.0, 3)),  # --derivatives defaults to 3
    (["zvdn", "--freq", "1.5", "--derivatives", "2"], lambda: zvdn(1.5, 0.0, 2)),
    (["ei", "--freq", "1.5"], lambda: ei(1.5, 0.0, 0.05)),  # --vtol defaults to 0.05
    (["ei", "--freq", "1.5", "--vtol", "0.1", "--damping", "0.05"], lambda: ei(1.5, 0.05, 0.1)),
])
def test_single_mode_design_is_the_library_shaper(argv, ref, capsys):
    d = _json(["design"] + argv, capsys)
    r = ref()
    assert d["kind"] == r.kind
    assert d["amplitudes"] == pytest.approx(r.amplitudes.tolist(), abs=1e-12)
    assert d["times_s"] == pytest.approx(r.times_s.tolist(), abs=1e-12)


def test_single_mode_insensitivity_sets_the_verified_band(capsys):
    # --insensitivity 0.3 at 2 Hz: the band [1.7, 2.3] Hz with the design's damping
    d = _json(["design", "zvd", "--freq", "2", "--damping", "0.05", "--insensitivity", "0.3"], capsys)
    assert _bands(d) == [pytest.approx((1.7, 2.3, 0.05), abs=1e-12)]
    want = worst_vibration(zvd(2.0, 0.05), Band(1.7, 2.3, 0.05))
    assert d["worst_v"] == [pytest.approx(want, abs=1e-12)]


def test_design_si_passes_its_documented_defaults(monkeypatch, capsys):
    # design si: default I 0.4 and Vtol 0.05 (docs/cli.md), seed 0; the SI design itself is
    # tested in test_shapers_si.py, here a recorder stands in for it
    seen = []
    monkeypatch.setattr(cli, "si", lambda *a, **kw: seen.append((a, kw)) or zv(a[0], a[1]))
    _json(["design", "si", "--freq", "1.2"], capsys)
    _json(["design", "si", "--freq", "1.2", "--damping", "0.1", "--insensitivity", "0.3", "--vtol", "0.02",
           "--seed", "4"], capsys)
    assert seen == [((1.2, 0.0, 0.4, 0.05), {"seed": 0}), ((1.2, 0.1, 0.3, 0.02), {"seed": 4})]


# ---- bands of the multi-mode kinds (convolve of closed forms: fast) -----------------------------

def test_modes_with_per_mode_insensitivity_and_damping(capsys):
    d = _json(["design", "convolve", "--factor", "zv", "--modes", "1,3", "--insensitivity", "0.2,0.4",
               "--damping", "0,0.1"], capsys)
    assert _bands(d) == [pytest.approx((0.9, 1.1, 0.0)), pytest.approx((2.4, 3.6, 0.1))]
    ref = convolve(zv(1.0, 0.0, insensitivity=0.2), zv(3.0, 0.1, insensitivity=0.4))
    assert d["times_s"] == pytest.approx(ref.times_s.tolist(), abs=1e-12)
    assert d["amplitudes"] == pytest.approx(ref.amplitudes.tolist(), abs=1e-12)


def test_modes_with_one_insensitivity_and_one_damping_for_all(capsys):
    d = _json(["design", "convolve", "--factor", "zv", "--modes", "1,2", "--insensitivity", "0.2",
               "--damping", "0.05"], capsys)
    assert _bands(d) == [pytest.approx((0.9, 1.1, 0.05)), pytest.approx((1.8, 2.2, 0.05))]
    d = _json(["design", "convolve", "--factor", "zv", "--modes", "1,2"], capsys)  # I 0.4, z 0 by default
    assert _bands(d) == [pytest.approx((0.8, 1.2, 0.0)), pytest.approx((1.6, 2.4, 0.0))]


def test_bands_with_one_damping_or_one_per_band(capsys):
    d = _json(["design", "convolve", "--factor", "zvd", "--band", "0.8:1.2", "--band", "2:3", "--damping", "0.1"],
              capsys)
    assert _bands(d) == [(0.8, 1.2, 0.1), (2.0, 3.0, 0.1)]
    ref = convolve(zvd(1.0, 0.1, insensitivity=0.4), zvd(2.5, 0.1, insensitivity=0.4))
    assert d["times_s"] == pytest.approx(ref.times_s.tolist(), abs=1e-12)
    d = _json(["design", "convolve", "--factor", "zv", "--band", "0.8:1.2", "--band", "2:3",
               "--damping", "0.1,0.2"], capsys)
    assert _bands(d) == [(0.8, 1.2, 0.1), (2.0, 3.0, 0.2)]
    d = _json(["design", "convolve", "--factor", "zv", "--band", "0.8:1.2"], capsys)
    assert _bands(d) == [(0.8, 1.2, 0.0)]


def test_convolve_ei_factor_uses_vtol_and_the_band_centres(capsys):
    d = _json(["design", "convolve", "--factor", "ei", "--band", "0.8:1.2", "--band", "2:3", "--vtol", "0.1"],
              capsys)
    ref = convolve(ei(1.0, 0.0, 0.1, insensitivity=0.4), ei(2.5, 0.0, 0.1, insensitivity=0.4))
    assert d["amplitudes"] == pytest.approx(ref.amplitudes.tolist(), abs=1e-12)
    assert d["times_s"] == pytest.approx(ref.times_s.tolist(), abs=1e-12)


def test_convolve_si_factor_designs_one_si_per_band(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(cli, "si", lambda *a, **kw: seen.append((a, kw)) or zv(a[0], a[1]))
    d = _json(["design", "convolve", "--factor", "si", "--band", "0.8:1.2", "--band", "2:3", "--damping", "0.1",
               "--vtol", "0.03", "--seed", "2"], capsys)
    assert [kw for _, kw in seen] == [{"seed": 2}, {"seed": 2}]
    assert [a for a, _ in seen] == [pytest.approx((1.0, 0.1, 0.4, 0.03), abs=1e-12),
                                    pytest.approx((2.5, 0.1, 0.4, 0.03), abs=1e-12)]
    assert d["n_impulses"] == 4  # ZV * ZV


@pytest.mark.parametrize("argv, word", [
    (["--modes", "1,2", "--damping", "0,0.1,0.2"], "--damping must be one value or one per mode"),
    (["--modes", "1,2", "--insensitivity", "0.1,0.2,0.3"], "--insensitivity must be one value or one per mode"),
    (["--band", "1:2", "--band", "3:4", "--damping", "0,0.1,0.2"], "--damping must be one value or one per --band"),
    (["--band", "1:2", "--modes", "3"], "not both"),
    (["--modes", ","], "--modes must not be empty"),
    (["--modes", "1,x"], "comma-separated"),
    (["--factor", "zvdn", "--modes", "1"], "--factor must be a single-mode kind"),
    ([], "--modes F1,F2"),
])
def test_convolve_bad_bands_exit_2(argv, word, capsys):
    code, out, err = _run(["design", "convolve", "--factor", "zv"] + argv if "--factor" not in argv
                          else ["design", "convolve"] + argv, capsys)
    assert code == 2 and word in err and out == ""


# ---- the crane's bands (a recorder stands in for host.design.bands_for_crane) --------------------

@pytest.fixture
def crane_bands(monkeypatch):
    import host.design
    seen = []

    def fake(crane, ins, amp):
        seen.append((crane.name, ins, amp))
        return [(1.0, 1.5), (3.0, 4.0)], np.array([1.2, 3.5])

    monkeypatch.setattr(host.design, "bands_for_crane", fake)
    return seen


def test_crane_bands_with_the_design_defaults(crane_bands, capsys):
    # docs/cli.md: --insensitivity 0.4 and --max-amplitude-deg 25 by default, damping 0
    d = _json(["design", "convolve", "--factor", "zv", "--preset", "fmi"], capsys)
    assert crane_bands == [("fmi", 0.4, 25.0)]
    assert _bands(d) == [(1.0, 1.5, 0.0), (3.0, 4.0, 0.0)]


def test_crane_bands_with_given_widening_swing_and_damping(crane_bands, capsys):
    d = _json(["design", "convolve", "--factor", "zv", "--preset", "fmi", "--insensitivity", "0.2",
               "--max-amplitude-deg", "10", "--damping", "0.05"], capsys)
    assert crane_bands == [("fmi", 0.2, 10.0)]
    assert _bands(d) == [(1.0, 1.5, 0.05), (3.0, 4.0, 0.05)]
    d = _json(["design", "convolve", "--factor", "zv", "--preset", "fmi", "--damping", "0.05,0.1"], capsys)
    assert _bands(d) == [(1.0, 1.5, 0.05), (3.0, 4.0, 0.1)]


@pytest.mark.parametrize("extra, word", [
    (["--damping", "0,0.1,0.2"], "--damping must be one value or one per mode"),
    (["--modes", "1"], "give one of --modes, --band or --crane/--preset"),
    (["--band", "1:2"], "give one of --modes, --band or --crane/--preset"),
])
def test_crane_bands_bad_input_exit_2(crane_bands, extra, word, capsys):
    code, _, err = _run(["design", "convolve", "--factor", "zv", "--preset", "fmi"] + extra, capsys)
    assert code == 2 and word in err


# ---- direct: the argument checks (no design runs) -----------------------------------------------

@pytest.mark.parametrize("argv, word", [
    (["--impulses", "3", "--tick-us", "5000"], "exactly one of --impulses N or --tick-us US"),
    (["--tick-us", "0"], "--tick-us must be in [100, 500000] us"),
    (["--tick-us", "-5"], "--tick-us must be in [100, 500000] us"),
    (["--tick-us", "99"], "--tick-us must be in [100, 500000] us"),  # just below wire.json info_ranges.tick_us
    (["--tick-us", "500001"], "--tick-us must be in [100, 500000] us"),  # just above
])
def test_direct_argument_errors_exit_2(argv, word, capsys):
    code, _, err = _run(["design", "direct", "--band", "1:2"] + argv, capsys)
    assert code == 2 and word in err


def test_direct_passes_the_tick_in_seconds_and_the_seed(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(cli, "design_direct", lambda bands, **kw: seen.append(kw) or zv(1.0).verified(bands))
    _json(["design", "direct", "--band", "1:2", "--tick-us", "100"], capsys)  # the range's low end: accepted
    _json(["design", "direct", "--band", "1:2", "--tick-us", "500000"], capsys)  # and its high end
    _json(["design", "direct", "--band", "1:2", "--impulses", "4", "--max-taps", "3", "--seed", "7"], capsys)
    assert seen == [{"vtol": 0.05, "n_impulses": None, "sample_time_s": pytest.approx(1e-4, rel=1e-12),
                     "max_taps": None, "seed": 0},
                    {"vtol": 0.05, "n_impulses": None, "sample_time_s": pytest.approx(0.5, rel=1e-12),
                     "max_taps": None, "seed": 0},
                    {"vtol": 0.05, "n_impulses": 4, "sample_time_s": None, "max_taps": 3, "seed": 7}]


# ---- infeasible and failed designs --------------------------------------------------------------

def _raise(exc):
    def f(*_a, **_kw):
        raise exc
    return f


def test_infeasible_without_best_shaper_adds_the_best_v_to_the_message(monkeypatch, capsys):
    monkeypatch.setattr(cli, "design_direct", _raise(InfeasibleSpecError("no 3-impulse shaper", 0.1234)))
    code, out, err = _run(["design", "direct", "--band", "1:2", "--impulses", "3", "--json"], capsys)
    assert code == 3
    assert json.loads(out) == {"infeasible": True, "message": "no 3-impulse shaper", "best_v": 0.1234,
                               "best_v_percent": pytest.approx(12.34, abs=1e-12)}
    assert err.strip() == "infeasible: no 3-impulse shaper (best worst-case V 12.34 %)"
    code, out, err = _run(["design", "direct", "--band", "1:2", "--impulses", "3"], capsys)
    assert code == 3 and out == "" and "(best worst-case V 12.34 %)" in err


def test_infeasible_with_best_shaper_reports_it(monkeypatch, capsys):
    best = zv(1.0).verified([Band(1.0, 2.0)])
    exc = InfeasibleSpecError("too short (best worst-case V 50.00 %)", 0.5, best)
    monkeypatch.setattr(cli, "design_direct", _raise(exc))
    code, out, err = _run(["design", "direct", "--band", "1:2", "--impulses", "3", "--json"], capsys)
    d = json.loads(out)
    assert code == 3 and d["best_shaper"] == json.loads(json.dumps(best.to_dict()))
    assert err.strip() == "infeasible: too short (best worst-case V 50.00 %)"  # said once, not twice


def test_design_failure_exits_4(capsys):
    # EI beyond its damping range (z <= 0.693 at Vtol 5 %, docs/cli.md) is a design failure
    code, out, err = _run(["design", "ei", "--freq", "1", "--damping", "0.8"], capsys)
    assert code == 4 and err.startswith("design failed:")


def test_infeasible_outside_design_exits_3_and_shaper_error_4(monkeypatch, tmp_path, capsys):
    from shapers import plotting
    js = tmp_path / "z.json"
    js.write_text(zv(1.0).to_json())
    monkeypatch.setattr(plotting, "plot_command", _raise(InfeasibleSpecError("none", 0.2)))
    code, _, err = _run(["plot", str(js), "-o", str(tmp_path / "p.png")], capsys)
    assert code == 3 and "infeasible: none (best worst-case V 20.00 %)" in err
    monkeypatch.setattr(plotting, "plot_command", _raise(ShaperError("broke")))
    code, _, err = _run(["plot", str(js), "-o", str(tmp_path / "p.png")], capsys)
    assert code == 4 and "design failed: broke" in err


# ---- text output, --quantize, -o ----------------------------------------------------------------

def test_design_text_lists_every_impulse_and_band(capsys):
    code, out, _ = _run(["design", "zvd", "--freq", "1", "--insensitivity", "0.4"], capsys)
    v = worst_vibration(zvd(1.0), Band(0.8, 1.2))  # cos^2(0.4 pi) = 9.549 %
    assert code == 0
    assert out.splitlines() == ["zvd: 3 impulses, duration 1.000000 s",
                                "    i   time_s        amplitude",
                                "    0   0.000000    0.25000000",
                                "    1   0.500000    0.50000000",
                                "    2   1.000000    0.25000000",
                                f"  worst V over {Band(0.8, 1.2)}: {100 * v:.3f} %"]
    assert f"{100 * v:.3f}" == "9.549"


def test_quantize_uses_wire_json_tick_and_q15_by_default(capsys):
    spec = json.loads((ROOT / "firmware" / "spec" / "wire.json").read_text(encoding="utf-8"))
    tick_us = int(spec["tick"]["default_period_us"])
    d = _json(["design", "zvd", "--freq", "1", "--insensitivity", "0.4", "--quantize"], capsys)
    q = d["quantized"]
    ref = quantize(zvd(1.0, insensitivity=0.4), tick_us * 1e-6, 15)
    assert q["tick_us"] == tick_us and q["q_bits"] == 15 and "sample_time_s" not in q
    assert q["delays_ticks"] == [int(x) for x in ref.delays_ticks]
    assert q["gains_q"] == [int(x) for x in ref.gains_q]
    want = ref.as_shaper().worst_v
    assert q["worst_v"] == pytest.approx(list(want), abs=1e-12)
    assert q["worst_v_percent"] == pytest.approx([100 * v for v in want], abs=1e-10)


def test_quantize_text_and_explicit_tick_and_bits(capsys):
    code, out, _ = _run(["design", "zv", "--freq", "1", "--insensitivity", "0.2", "--quantize",
                         "--quantize-tick-us", "10000", "--q-bits", "31"], capsys)
    ref = quantize(zv(1.0, insensitivity=0.2), 0.01, 31)
    v = ref.as_shaper().worst_v[0]
    assert code == 0
    assert out.splitlines()[-1] == (f"  quantized (Q31, 10000 us ticks): delays {[int(x) for x in ref.delays_ticks]}, "
                                    f"gains {[int(x) for x in ref.gains_q]}; worst V {100 * v:.3f} %")


@pytest.mark.parametrize("tick", ["0", "-1", "99", "500001"])
def test_quantize_tick_must_be_in_the_device_range(tick, capsys):
    code, _, err = _run(["design", "zv", "--freq", "1", "--quantize", "--quantize-tick-us", tick], capsys)
    assert code == 2 and "--quantize-tick-us must be in [100, 500000] us" in err


def test_quantize_tick_at_the_range_ends_is_accepted(capsys):
    # ZV at 1 Hz (impulses at 0 and 0.5 s): 5000 ticks of 100 us, or 1 tick of 500000 us; Q15 halves
    q = _json(["design", "zv", "--freq", "1", "--quantize", "--quantize-tick-us", "100"], capsys)["quantized"]
    assert q["tick_us"] == 100 and q["delays_ticks"] == [0, 5000] and q["gains_q"] == [16384, 16384]
    q = _json(["design", "zv", "--freq", "1", "--quantize", "--quantize-tick-us", "500000"], capsys)["quantized"]
    assert q["tick_us"] == 500000 and q["delays_ticks"] == [0, 1] and q["gains_q"] == [16384, 16384]


def test_output_file_holds_the_same_document_as_stdout(tmp_path, capsys):
    path = tmp_path / "s.json"
    d = _json(["design", "zv", "--freq", "1", "--insensitivity", "0.2", "-o", str(path)], capsys)
    assert json.loads(path.read_text()) == d
    code, out, _ = _run(["design", "zv", "--freq", "1", "-o", str(tmp_path / "t.json")], capsys)
    assert code == 0 and out.startswith("zv: 2 impulses")  # text on stdout, JSON in the file
    assert json.loads((tmp_path / "t.json").read_text())["kind"] == "zv"


# ---- check ---------------------------------------------------------------------------------------

@pytest.fixture
def zv_file(tmp_path):
    path = tmp_path / "zv.json"
    path.write_text(zv(1.0).to_json())  # no bands stored
    return path


def test_check_reproduces_the_worst_v_design_stored(tmp_path, capsys):
    # design and check both verify on 20,001 points per band (--points default): the same figures
    path = tmp_path / "s.json"
    _json(["design", "zvd", "--freq", "1.3", "--damping", "0.02", "--insensitivity", "0.4", "-o", str(path)],
          capsys)
    stored = json.loads(path.read_text())
    c = _json(["check", str(path)], capsys)
    assert c["worst_v"] == stored["worst_v"]
    assert c["worst_v_percent"] == [100 * v for v in stored["worst_v"]]
    assert (c["kind"], c["n_impulses"], c["duration_s"]) == ("zvd", 3, stored["duration_s"])
    assert c["ok"] is True  # no --vtol: nothing to fail


def test_check_damping_per_band(zv_file, capsys):
    c = _json(["check", str(zv_file), "--band", "0.8:1.2", "--band", "1.5:2", "--damping", "0.1,0.2"], capsys)
    sh = zv(1.0)
    assert _bands(c) == [(0.8, 1.2, 0.1), (1.5, 2.0, 0.2)]
    want = [worst_vibration(sh, Band(0.8, 1.2, 0.1)), worst_vibration(sh, Band(1.5, 2.0, 0.2))]
    assert c["worst_v"] == pytest.approx(want, abs=1e-12)
    c = _json(["check", str(zv_file), "--band", "0.8:1.2", "--band", "1.5:2", "--damping", "0.1"], capsys)
    assert _bands(c) == [(0.8, 1.2, 0.1), (1.5, 2.0, 0.1)]
    c = _json(["check", str(zv_file), "--band", "0.8:1.2", "--points", "3"], capsys)
    assert c["worst_v"] == [pytest.approx(worst_vibration(sh, Band(0.8, 1.2), n=3), abs=1e-15)]
    code, _, err = _run(["check", str(zv_file), "--band", "0.8:1.2", "--damping", "0.1,0.2"], capsys)
    assert code == 2 and "--damping must be one value or one per --band" in err


def test_check_vtol_is_inclusive_and_says_so(zv_file, capsys):
    w = _json(["check", str(zv_file), "--band", "0.8:1.2"], capsys)["worst_v"][0]
    code, out, _ = _run(["check", str(zv_file), "--band", "0.8:1.2", "--vtol", repr(w)], capsys)
    assert code == 0
    assert out.splitlines() == ["zv: 2 impulses, duration 0.500000 s",
                                f"  worst V over {Band(0.8, 1.2)}: {100 * w:.3f} %",
                                f"  meets V <= {100 * w:g} %"]
    code, out, _ = _run(["check", str(zv_file), "--band", "0.8:1.2", "--vtol", "0.3"], capsys)
    assert code == 1 and out.splitlines()[-1] == "  FAILS V <= 30 %"
    code, out, _ = _run(["check", str(zv_file), "--band", "0.8:1.2", "--vtol", "0.3", "--json"], capsys)
    assert code == 1 and json.loads(out)["ok"] is False
    code, out, _ = _run(["check", str(zv_file), "--band", "0.8:1.2"], capsys)
    assert code == 0 and len(out.splitlines()) == 2  # no --vtol: no verdict line


def test_check_and_plot_unreadable_file_exit_2(tmp_path, capsys):
    missing = str(tmp_path / "none.json")
    code, _, err = _run(["check", missing, "--band", "1:2"], capsys)
    assert code == 2 and "SHAPER file cannot be read" in err
    code, _, err = _run(["plot", missing, "-o", str(tmp_path / "p.png")], capsys)
    assert code == 2 and "SHAPER file cannot be read" in err


# ---- parser, plot and paper ---------------------------------------------------------------------

def test_a_command_and_plot_output_are_required(tmp_path, zv_file, capsys):
    code, _, err = _run([], capsys)
    assert code == 2 and "required" in err
    code, _, err = _run(["plot", str(zv_file)], capsys)
    assert code == 2 and "required" in err


def test_plot_passes_every_option(monkeypatch, tmp_path, zv_file, capsys):
    from shapers import plotting
    seen = {}
    monkeypatch.setattr(plotting, "plot_command", lambda out, **kw: seen.update(kw, out=out))
    out_png = str(tmp_path / "p.png")
    code, out, _ = _run(["plot", str(zv_file), "--figure", "3", "--vtol", "0.1", "--fmin", "0.5", "--fmax", "4",
                         "--surface", "-o", out_png], capsys)
    assert code == 0 and out.strip() == f"wrote {out_png}"
    assert seen["out"] == out_png and seen["figure"] == "3" and seen["vtol"] == 0.1
    assert (seen["fmin_hz"], seen["fmax_hz"], seen["surface"]) == (0.5, 4.0, True)
    assert [s.kind for s in seen["shapers"]] == ["zv"] and seen["bands"] == list(zv(1.0).bands)
    _run(["plot", str(zv_file), "-o", out_png], capsys)
    assert seen["vtol"] == 0.05 and seen["figure"] is None and seen["surface"] is False  # the defaults


def test_paper_prints_the_audit_as_json_or_text(monkeypatch, capsys):
    from shapers import paper
    fake = {"entries": [], "spec": {}, "elapsed_s": 0.25}
    monkeypatch.setattr(paper, "audit", lambda: fake)
    code, out, _ = _run(["paper", "--json"], capsys)
    assert code == 0 and json.loads(out) == fake
    code, out, _ = _run(["paper"], capsys)
    assert code == 0 and out == paper.format_report(fake) + "\n"


def test_help_states_the_ei_damping_limits(capsys):
    from shapers.closed import EI_MAX_DAMPING
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["design", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    limits = " / ".join(f"{EI_MAX_DAMPING[k]:.3f}" for k in ("ei", "ei2", "ei3"))
    assert f"ei/ei2/ei3 exist only up to z = {limits} at --vtol 0.05 (beyond: exit 4, use si)" in text
