"""Paper audit: each entry's verdict, own designs, the 3x3 factoring and the text report.

References: /work/shared/reference/paper-errata.md (ZVD 9.5 % at +-20 %, eq 58's misprints and
exact times, eq 61 = EI(1.2 Hz) with 7.0 %, the CoSI's factors and sum 1.0011, the DSI's 29.6 / 70.2 %
and I = 0.05 at 3.75 Hz); closed forms (undamped ZVD V = cos^2(pi f / 2 f_d) so 100 cos^2(0.4 pi) =
9.549 % at +-20 %; a convolution's times are the sums of its factors' times); hand sums of the
printed amplitudes. The slow designs (SI, the direct two-mode designs) are recorders here: the test
checks what the audit asks for and what it does with the answer.
"""
import math

import numpy as np
import pytest

from shapers import InfeasibleSpecError, bands_from_modes, convolve, ei, paper, zv, zvd

ZVD_20 = 100 * math.cos(0.4 * math.pi) ** 2  # undamped ZVD, worst V over +-20 %: 9.549 %


@pytest.fixture
def fake_si(monkeypatch):
    calls = []

    def si(f, z, ins, vtol):
        calls.append((f, z, ins, vtol))
        return zv(f, z)

    monkeypatch.setattr(paper, "si", si)
    return calls


def test_audit_zvd_with_the_project_zvd_and_ei():
    e = paper.audit_zvd("56", paper.EQ56, 1.1)  # designs included by default
    assert (e["eq"], e["name"], e["claim"]) == ("56", "ZVD 1.1 Hz", "ZVD for 1.1 Hz (band +-20 %)")
    p = e["printed"]
    assert p["bands"] == [{"low_hz": 0.8 * 1.1, "high_hz": 1.2 * 1.1, "damping": 0.0}]
    assert p["worst_v_percent"][0] == pytest.approx(ZVD_20, abs=0.01)
    assert p["worst_v"][0] == pytest.approx(ZVD_20 / 100, abs=1e-4)
    assert p["n_impulses"] == 3 and p["duration_s"] == 0.9091 and p["sum_amplitudes"] == 1.0
    # the printed (rounded) times give 9.55 %, a hair above the exact ZVD's 9.549 %
    assert e["verdict"] == f"correct ZVD; worst V {p['worst_v_percent'][0]:.1f} % at +-20 % (ZVD is not a 5 % shaper)"
    assert [o["label"] for o in e["own"]] == ["ZVD(1.1 Hz)", "EI(1.1 Hz, 5 %)"]
    assert e["own"][0]["worst_v_percent"][0] == pytest.approx(ZVD_20, abs=1e-6)
    assert e["own"][1]["times_s"] == pytest.approx(ei(1.1).times_s.tolist(), abs=1e-12)
    assert all("info" not in o for o in e["own"]) and "corrected" not in e
    assert paper.audit_zvd("57", paper.EQ57, 2.4, include_designs=False)["own"] == []


def test_audit_eq58_printed_corrected_and_exact():
    e = paper.audit_eq58()
    exact = sorted(a + b for a in zvd(1.1).times_s for b in zvd(2.4).times_s)
    assert [o["label"] for o in e["own"]] == ["exact ZVD(1.1)*ZVD(2.4)"]
    assert e["own"][0]["times_s"] == pytest.approx(exact, abs=1e-12)
    assert e["printed"]["v_at_2p4_hz_percent"] == pytest.approx(6.8, abs=0.05)
    v24 = float(paper.vibration(np.asarray(paper.EQ58[0]), np.asarray(paper.EQ58[1]), 2.4))  # V in %: 100 V
    assert e["printed"]["v_at_2p4_hz_percent"] == pytest.approx(100 * v24, abs=1e-12)
    assert e["corrected"]["times_s"] == paper.EQ58_CORRECTED[1]
    assert e["verdict"] == ("times 0.8760 and 0.8080 are misprints of 0.870 and 0.908 (as printed V(2.4 Hz) = "
                            "6.8 %); exact convolution times " + ", ".join(f"{t:.4f}" for t in exact))
    assert "0.0000, 0.2083, 0.4167, 0.4545, 0.6629, 0.8712, 0.9091, 1.1174, 1.3258" in e["verdict"]


def test_audit_eq59_60_at_its_design_points():
    e = paper.audit_eq59_60()
    p = e["printed"]
    assert p["sum_amplitudes"] == pytest.approx(1.0001, abs=1e-9)  # 2 (0.1673 + 0.1489) + 0.3677
    v = [100 * float(paper.vibration(*paper.EQ59_60, f)) for f in (1.0, 2.5)]
    assert p["v_at_design_percent"] == pytest.approx(v, abs=1e-12)
    assert max(v) < 0.1  # it does cancel both design frequencies
    assert e["verdict"] == f"amplitudes sum to 1.0001; V at 1 / 2.5 Hz = {v[0]:.2f} / {v[1]:.2f} %"
    (own,) = e["own"]
    assert own["label"] == "ZVD(1)*ZVD(2.5)" and own["n_impulses"] == 9 and own["duration_s"] == pytest.approx(1.4)
    assert paper.audit_eq59_60(False)["own"] == []


def test_audit_eq61_is_ei_at_1p2_hz(fake_si):
    e = paper.audit_eq61()
    assert e["verdict"] == "exactly the undamped EI (5 %) at 1.2 Hz; worst V over 1.17 Hz +-20 % 7.0 %"
    assert fake_si == [(1.17, 0.0, 0.4, 0.05)]
    assert [o["label"] for o in e["own"]] == ["SI(1.17 Hz, I=0.4, 5 %)", "EI(1.17 Hz, 5 %)"]
    b = bands_from_modes([1.17], 0.4)[0]
    assert e["printed"]["bands"] == [b.to_dict()]
    assert paper.audit_eq61(False)["own"] == []


def test_audit_cosi_factors_and_own_designs(fake_si):
    e = paper.audit_cosi()
    f = e["printed"]["factors"]
    assert e["verdict"] == (f"not EI(1.17)*EI(3.75): it factors into EI-like shapers at {f[0]['freq_hz']:.3f} Hz "
                            f"(z = {f[0]['ei_damping']:.3f}) and {f[1]['freq_hz']:.3f} Hz "
                            f"(z = {f[1]['ei_damping']:.3f}); amplitudes sum to 1.0011; worst V "
                            f"{e['printed']['worst_v_percent'][0]:.1f} % / 48.7 %")
    assert fake_si == [(1.17, 0, 0.4, 0.05), (3.75, 0, 0.4, 0.05)]
    assert [o["label"] for o in e["own"]] == ["EI(1.17)*EI(3.75)", "SI(1.17)*SI(3.75)"]
    # the genuine EI(1.17)*EI(3.75): 9 impulses, 1.1214 s, worst V 4.72 % (errata)
    assert e["own"][0]["duration_s"] == pytest.approx(1.1214, abs=1e-4)
    assert max(e["own"][0]["worst_v_percent"]) == pytest.approx(4.72, abs=0.005)
    assert [o["label"] for o in paper.audit_cosi(False)["own"]] == ["EI(1.17)*EI(3.75)"]


def test_factor_3x3_recovers_the_factors_of_an_exact_convolution():
    # EI(1 Hz) * EI(3 Hz), undamped: times {0, .5, 1} + {0, 1/6, 1/3}; the slow factor lasts 1 s,
    # the fast 1/3 s; amplitudes are EI's (0.2625, 0.475, 0.2625) and z = 0; rank 1 exactly
    sh = convolve(ei(1.0), ei(3.0))
    slow, fast = paper.factor_3x3(sh.amplitudes.tolist(), sh.times_s.tolist())
    assert slow["freq_hz"] == pytest.approx(1.0, abs=1e-12) and fast["freq_hz"] == pytest.approx(3.0, abs=1e-12)
    assert slow["times_s"] == pytest.approx([0.0, 0.5, 1.0], abs=1e-12)
    assert fast["times_s"] == pytest.approx([0.0, 1 / 6, 1 / 3], abs=1e-12)
    for fac in (slow, fast):
        assert fac["amplitudes"] == pytest.approx([0.2625, 0.475, 0.2625], abs=1e-9)
        assert fac["ei_damping"] == 0.0
        assert fac["rank1_residual"] == pytest.approx(0.0, abs=1e-9)
        assert fac["ei_amplitudes"] == pytest.approx(ei(fac["freq_hz"]).amplitudes.tolist(), abs=1e-12)


def test_factor_3x3_matches_a_damped_factor_by_its_first_amplitude():
    # a damped EI factor: the matched z is the one whose EI has the factor's first amplitude
    slow_f = 1.0
    fast = ei(2.5, 0.1)
    sh = convolve(ei(slow_f), fast)
    t = np.sort(sh.times_s)
    _, fac = paper.factor_3x3(sh.amplitudes.tolist(), sh.times_s.tolist())
    assert fac["freq_hz"] == pytest.approx(1.0 / fast.duration_s, abs=1e-9) and fac["times_s"][1] == t[1]
    assert fac["amplitudes"] == pytest.approx(fast.amplitudes.tolist(), abs=1e-9)
    assert 0.0 < fac["ei_damping"] < 0.3
    matched = ei(fac["freq_hz"], fac["ei_damping"])
    assert matched.amplitudes[0] == pytest.approx(fac["amplitudes"][0], abs=1e-7)
    assert fac["ei_times_s"] == pytest.approx(matched.times_s.tolist(), abs=1e-12)
    # a shuffled input is sorted first: the same factors
    order = np.arange(9)[::-1]
    again = paper.factor_3x3(list(sh.amplitudes[order]), list(sh.times_s[order]))[1]
    assert again["amplitudes"] == pytest.approx(fac["amplitudes"], abs=1e-12)


def test_factor_3x3_rank1_residual_is_the_singular_value_ratio():
    # not a convolution: on the lattice {0, .5, 1} + {0, .1, .2} the amplitude matrix
    # [[2, 1, 1], [1, 2, 1], [1, 1, 2]] / 12 = (I + J) / 12 has singular values 4, 1, 1 (/ 12):
    # the residual sigma_2 / sigma_1 is 1/4, and the leading vectors are uniform (1/3 each)
    slow, fast = (0.0, 0.5, 1.0), (0.0, 0.1, 0.2)
    m = [[2, 1, 1], [1, 2, 1], [1, 1, 2]]
    amps = [m[i][j] / 12 for i in range(3) for j in range(3)]
    times = [slow[i] + fast[j] for i in range(3) for j in range(3)]
    out = paper.factor_3x3(amps, times)
    for fac in out:
        assert fac["rank1_residual"] == pytest.approx(0.25, abs=1e-12)
        assert fac["amplitudes"] == pytest.approx([1 / 3] * 3, abs=1e-12)
    assert [f["freq_hz"] for f in out] == pytest.approx([1.0, 5.0], abs=1e-12)


def test_factor_3x3_rank1_residual_of_a_rank_2_matrix():
    # (J + 0.5 a b^T) / 9 with a = (1, 0, -1) / sqrt 2 and b = (1, -2, 1) / sqrt 6, both orthogonal
    # to (1, 1, 1): singular values 3 / 9 and 0.5 / 9 and 0, so the residual is 1/6 (and the third
    # singular value, 0, plays no part)
    a = np.array([1.0, 0.0, -1.0]) / math.sqrt(2)
    b = np.array([1.0, -2.0, 1.0]) / math.sqrt(6)
    m = (np.ones((3, 3)) + 0.5 * np.outer(a, b)) / 9
    slow, fast = (0.0, 0.5, 1.0), (0.0, 0.1, 0.2)
    amps = [m[i, j] for i in range(3) for j in range(3)]
    times = [slow[i] + fast[j] for i in range(3) for j in range(3)]
    for fac in paper.factor_3x3(amps, times):
        assert fac["rank1_residual"] == pytest.approx(1 / 6, abs=1e-12)


@pytest.fixture
def fake_direct(monkeypatch):
    calls = []
    state = {"five": InfeasibleSpecError("no 5", 0.104)}

    def direct(bands, **kw):
        calls.append(kw)
        if kw.get("n_impulses") == 5 and state["five"] is not None:
            raise state["five"]
        return zvd(1.17).verified(bands)

    monkeypatch.setattr(paper, "design_direct", direct)
    return calls, state


def test_audit_dsi_and_the_direct_designs(fake_direct):
    calls, state = fake_direct
    e = paper.audit_dsi()
    p = e["printed"]
    assert p["worst_v_percent"] == pytest.approx([29.6, 70.2], abs=0.05)
    assert p["insensitivity_at_3p75_hz"] == pytest.approx(0.05, abs=0.005)
    assert e["verdict"] == (f"worst V 29.6 % around 1.17 Hz and 70.2 % around 3.75 Hz; its 5 % insensitivity "
                            f"at 3.75 Hz is I = {p['insensitivity_at_3p75_hz']:.3f}")
    assert calls == [{"vtol": 0.05, "n_impulses": 7}, {"vtol": 0.05, "sample_time_s": 0.005},
                     {"vtol": 0.05, "sample_time_s": 0.005, "max_taps": 7}, {"vtol": 0.05, "n_impulses": 5}]
    assert [o["label"] for o in e["own"]] == ["direct, 7 impulses", "direct, 5 ms grid",
                                              "direct, 5 ms grid, <= 7 taps", "direct, 5 impulses"]
    assert e["own"][3] == {"label": "direct, 5 impulses", "infeasible": True, "best_v": 0.104,
                           "best_v_percent": pytest.approx(10.4, abs=1e-12)}
    state["five"] = None
    assert paper.audit_dsi()["own"][3] == {"label": "direct, 5 impulses", "infeasible": False}
    calls.clear()
    assert paper.audit_dsi(False)["own"] == [] and calls == []


def test_audit_runs_every_phase_in_the_papers_order(monkeypatch):
    import time
    seen = []
    for name in ("audit_zvd", "audit_eq58", "audit_eq59_60", "audit_eq61", "audit_cosi", "audit_dsi"):
        def stub(*a, _n=name):
            seen.append((_n,) + a[:1] + a[-1:])
            return {"eq": a[0] if _n == "audit_zvd" else _n}
        monkeypatch.setattr(paper, name, stub)
    t0 = time.perf_counter()
    r = paper.audit()
    wall = time.perf_counter() - t0
    assert [e["eq"] for e in r["entries"]] == ["56", "57", "audit_eq58", "audit_eq59_60", "audit_eq61",
                                              "audit_cosi", "audit_dsi"]
    assert seen[0] == ("audit_zvd", "56", True) and seen[1] == ("audit_zvd", "57", True)
    assert all(s[-1] is True for s in seen if s[0] != "audit_eq58")  # designs included by default
    assert r["spec"] == {"modes_hz": [1.17, 3.75], "insensitivity": 0.4, "vtol": 0.05,
                         "bands": [b.to_dict() for b in bands_from_modes([1.17, 3.75], 0.4)]}
    assert 0.0 <= r["elapsed_s"] <= wall  # the time the audit took, measured around it
    seen.clear()
    paper.audit(include_designs=False)
    assert all(s[-1] is False for s in seen if s[0] != "audit_eq58")


def test_format_report_lists_every_entry_design_and_state(fake_direct):
    calls, state = fake_direct
    zvd_e = paper.audit_zvd("56", paper.EQ56, 1.1)
    eq58 = paper.audit_eq58()
    dsi = paper.audit_dsi()
    # an infeasible design first, then a feasible one and a drawn one: every one is listed
    dsi["own"] = [dsi["own"][3], {"label": "five again", "infeasible": False}, dsi["own"][0]]
    text = paper.format_report({"entries": [zvd_e, eq58, dsi], "elapsed_s": 1.25})
    lines = text.splitlines()
    assert lines[0] == "The paper's shapers (eqs 56-67), evaluated with the Singer-Seering V" and lines[1] == ""
    assert lines[2] == "eq 56: ZVD 1.1 Hz  -- claimed: ZVD for 1.1 Hz (band +-20 %)"
    w = zvd_e["printed"]["worst_v_percent"][0]
    assert lines[3] == f"    printed  : 3 impulses, 0.9091 s, sum 1.0000; worst V {w:.2f} % over [0.880, 1.320] Hz"
    assert f"{w:.2f}" == f"{ZVD_20:.2f}"
    assert lines[4] == "    verdict  : " + zvd_e["verdict"]
    assert lines[5].startswith("    ours     : ZVD(1.1 Hz): 3 impulses, 0.9091 s; worst V ")
    assert lines[6].startswith("    ours     : EI(1.1 Hz, 5 %): 3 impulses, 0.9091 s; worst V ")
    assert lines[7] == ""
    i = lines.index("eq 58: convolved ZVD-ZVD 1.1/2.4 Hz  -- claimed: ZVD(1.1 Hz) * ZVD(2.4 Hz)")
    c = eq58["corrected"]["worst_v_percent"]
    assert lines[i + 2] == (f"    corrected: 9 impulses, 1.3240 s, sum 1.0000; worst V {c[0]:.2f} % / {c[1]:.2f} % "
                            f"over [0.880, 1.320] Hz, [1.920, 2.880] Hz")
    j = lines.index("eq 66-67: DSI 1.17-3.75 Hz, 5 taps  -- claimed: V <= 5 % over both bands, I = 0.4")
    assert lines[j + 3] == "    ours     : direct, 5 impulses: infeasible, best worst-case V 10.40 %"
    assert lines[j + 4] == "    ours     : five again: feasible"
    assert lines[j + 5].startswith("    ours     : direct, 7 impulses: 3 impulses")
    assert lines[-1] == "(computed in 1.2 s; V verified on 20,001 points per band)"
