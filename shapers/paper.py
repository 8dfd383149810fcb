"""Audit of the paper's shapers (eqs 56-67): their real worst V on the bands claimed.

The printed numbers below are transcribed from the paper (the seed text); each is
evaluated with the Singer-Seering V, and the project's own design for the same
spec is put beside it.  Where the errata identifies a misprint, both the printed
and the corrected shaper are evaluated.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .closed import ei, zvd
from .core import Band, InfeasibleSpecError, Shaper, bands_from_modes, make_shaper, vibration, worst_vibration
from .multimode import convolve, design_direct
from .si import si

# ---- as printed in the paper -------------------------------------------------
EQ56 = ([0.25, 0.5, 0.25], [0.0, 0.4545, 0.9091])                     # ZVD 1.1 Hz
EQ57 = ([0.25, 0.5, 0.25], [0.0, 0.2083, 0.4167])                     # ZVD 2.4 Hz
EQ58 = ([0.0625, 0.1250, 0.0625, 0.1250, 0.25, 0.1250, 0.0625, 0.1250, 0.0625],
        [0.0, 0.2070, 0.4160, 0.4540, 0.6610, 0.8760, 0.8080, 1.1150, 1.3240])  # ZVD*ZVD (misprinted)
EQ58_CORRECTED = ([0.0625, 0.1250, 0.0625, 0.1250, 0.25, 0.1250, 0.0625, 0.1250, 0.0625],
                  [0.0, 0.2070, 0.4160, 0.4540, 0.6610, 0.8700, 0.9080, 1.1150, 1.3240])
EQ59_60 = ([0.1673, 0.1489, 0.3677, 0.1489, 0.1673], [0.0, 0.2857, 0.5714, 0.8571, 1.1429])  # direct ZVD-ZVD 1/2.5 Hz
EQ61 = ([0.262500, 0.475000, 0.262500], [0.0, 0.416667, 0.833333])    # "SI 1.17 Hz"
EQ62_65 = ([0.0742, 0.121, 0.0681, 0.1337, 0.2180, 0.1228, 0.0742, 0.121, 0.0681],
           [0.0, 0.1690, 0.3380, 0.4540, 0.6230, 0.7920, 0.9080, 1.0770, 1.2460])  # CoSI 1.17-3.75 Hz
EQ66_67 = ([0.223370, 0.2341130, 0.2843494, 0.2233707, 0.0347959],
           [0.0, 0.4164916, 0.6185118, 1.0339999, 1.2360201])         # DSI 1.17-3.75 Hz

SPEC_MODES_HZ = (1.17, 3.75)
SPEC_I = 0.4
SPEC_VTOL = 0.05


def _pm20(f: float) -> Band:
    return Band(0.8 * f, 1.2 * f)


def _eval(amps: list[float], times: list[float], bands: list[Band]) -> dict:
    a = np.asarray(amps, float)
    t = np.asarray(times, float)
    order = np.argsort(t, kind="stable")
    worst = [worst_vibration((a[order], t[order]), b) for b in bands]
    return {"amplitudes": list(map(float, amps)), "times_s": list(map(float, times)),
            "sum_amplitudes": float(a.sum()), "duration_s": float(t.max()),
            "n_impulses": int(a.size), "bands": [b.to_dict() for b in bands], "worst_v": worst,
            "worst_v_percent": [100 * v for v in worst]}


def _own(sh: Shaper, bands: list[Band], label: str) -> dict:
    d = sh.verified(bands).to_dict()
    d.pop("info", None)
    d["label"] = label
    return d


def factor_3x3(amps: list[float], times: list[float]) -> list[dict]:
    """Split a 9-impulse shaper on a {0, a, 2a} + {0, b, 2b} time lattice into two 3-impulse factors.

    The amplitude matrix is factored by its leading singular pair (rank 1 when the
    shaper really is a convolution).  Each factor is matched to the damped EI (5 %)
    whose first amplitude it has (scalar root in z), and its frequency is 1 / duration
    (Hz).  Returns one dict per factor, slow factor first.
    """
    from scipy.optimize import brentq

    t = np.sort(np.asarray(times, float))
    a = np.asarray(amps, float)[np.argsort(times)]
    slow = np.array([0.0, t[3], t[6]])
    fast = np.array([0.0, t[1], t[2]])
    M = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            k = int(np.argmin(np.abs(t - (slow[i] + fast[j]))))
            M[i, j] = a[k]
    u, sv, vt = np.linalg.svd(M)
    out = []
    for vec, tt in ((np.abs(u[:, 0]), slow), (np.abs(vt[0]), fast)):
        amp = vec / vec.sum()
        f = 1.0 / tt[-1]

        def gap(z: float) -> float:
            return float(ei(f, z).amplitudes[0]) - float(amp[0])
        try:
            z = brentq(gap, 0.0, 0.3, xtol=1e-8) if gap(0.0) * gap(0.3) < 0 else 0.0
        except ValueError:
            z = float("nan")
        ref = ei(f, z)
        out.append({"freq_hz": f, "times_s": tt.tolist(), "amplitudes": amp.tolist(), "ei_damping": z,
                    "ei_amplitudes": ref.amplitudes.tolist(), "ei_times_s": ref.times_s.tolist(),
                    "rank1_residual": float(sv[1] / sv[0])})
    return out


def _entry(eq: str, name: str, claim: str, printed: dict, verdict: str, corrected: dict | None = None,
           own: list[dict] | None = None) -> dict:
    """One audit entry: the printed shaper's evaluation, the verdict, optional corrected
    version, and the project's own designs for the same spec."""
    e = {"eq": eq, "name": name, "claim": claim, "printed": printed, "verdict": verdict}
    if corrected is not None:
        e["corrected"] = corrected
    e["own"] = own or []
    return e


def audit_zvd(eq: str, data: tuple[list[float], list[float]], freq_hz: float,
              include_designs: bool = True) -> dict:
    """Eqs 56 and 57: a printed ZVD for ``freq_hz`` (Hz) on its +-20 % band, beside the
    project's ZVD and EI (5 %) for it. Example: ``audit_zvd("56", EQ56, 1.1)["verdict"]``."""
    band = [_pm20(freq_hz)]
    pr = _eval(*data, band)
    own = [_own(zvd(freq_hz), band, f"ZVD({freq_hz} Hz)"),
           _own(ei(freq_hz), band, f"EI({freq_hz} Hz, 5 %)")] if include_designs else []
    return _entry(eq, f"ZVD {freq_hz} Hz", f"ZVD for {freq_hz} Hz (band +-20 %)", pr,
                  f"correct ZVD; worst V {pr['worst_v_percent'][0]:.1f} % at +-20 % (ZVD is not a 5 % shaper)",
                  own=own)


def audit_eq58() -> dict:
    """Eq 58: the convolved ZVD(1.1 Hz) * ZVD(2.4 Hz) as printed (two misprinted times),
    as corrected by the errata, and the exact convolution. Example: ``audit_eq58()["corrected"]``."""
    b11, b24 = _pm20(1.1), _pm20(2.4)
    exact = convolve(zvd(1.1), zvd(2.4), bands=[b11, b24])
    pr = _eval(*EQ58, [b11, b24])
    co = _eval(*EQ58_CORRECTED, [b11, b24])
    a58, t58 = np.asarray(EQ58[0]), np.asarray(EQ58[1])
    v24 = float(vibration(a58, t58, 2.4))
    pr["v_at_2p4_hz_percent"] = 100 * v24
    own = [_own(exact, [b11, b24], "exact ZVD(1.1)*ZVD(2.4)")]
    return _entry("58", "convolved ZVD-ZVD 1.1/2.4 Hz", "ZVD(1.1 Hz) * ZVD(2.4 Hz)", pr,
                  f"times 0.8760 and 0.8080 are misprints of 0.870 and 0.908 (as printed V(2.4 Hz) = "
                  f"{100 * v24:.1f} %); exact convolution times {', '.join(f'{t:.4f}' for t in exact.times_s)}",
                  corrected=co, own=own)


def audit_eq59_60(include_designs: bool = True) -> dict:
    """Eqs 59-60: the literature's direct ZVD-ZVD for 1 and 2.5 Hz, at its design points
    and on +-20 % bands. Example: ``audit_eq59_60(False)["printed"]["v_at_design_percent"]``."""
    b1, b25 = _pm20(1.0), _pm20(2.5)
    pr = _eval(*EQ59_60, [b1, b25])
    pr["v_at_design_percent"] = [100 * float(vibration(EQ59_60[0], EQ59_60[1], f)) for f in (1.0, 2.5)]
    own = [_own(convolve(zvd(1.0), zvd(2.5)), [b1, b25], "ZVD(1)*ZVD(2.5)")] if include_designs else []
    return _entry("59-60", "direct ZVD-ZVD 1/2.5 Hz", "direct two-mode ZVD-ZVD (from the literature)", pr,
                  f"amplitudes sum to {pr['sum_amplitudes']:.4f}; V at 1 / 2.5 Hz = "
                  f"{pr['v_at_design_percent'][0]:.2f} / {pr['v_at_design_percent'][1]:.2f} %", own=own)


def audit_eq61(include_designs: bool = True) -> dict:
    """Eq 61: the "SI 1.17 Hz", compared with the undamped EI (5 %) at 1.2 Hz, on the
    spec's 1.17 Hz band. Example: ``"exactly" in audit_eq61(False)["verdict"]``."""
    b117 = bands_from_modes(SPEC_MODES_HZ, SPEC_I)[0]
    pr = _eval(*EQ61, [b117])
    e12 = ei(1.2)
    same = bool(np.allclose(e12.amplitudes, EQ61[0], atol=1e-6) and np.allclose(e12.times_s, EQ61[1], atol=1e-6))
    own = [_own(si(1.17, 0.0, SPEC_I, SPEC_VTOL), [b117], "SI(1.17 Hz, I=0.4, 5 %)"),
           _own(ei(1.17), [b117], "EI(1.17 Hz, 5 %)")] if include_designs else []
    return _entry("61", "SI 1.17 Hz", "SI shaper for 1.17 Hz, I = 0.4, 5 %", pr,
                  f"{'exactly' if same else 'not'} the undamped EI (5 %) at 1.2 Hz; worst V over 1.17 Hz +-20 % "
                  f"{pr['worst_v_percent'][0]:.1f} %", own=own)


def audit_cosi(include_designs: bool = True) -> dict:
    """Eqs 62-65: the CoSI on the two-mode spec, factored into its two 3-impulse parts
    (:func:`factor_3x3`). Example: ``audit_cosi(False)["printed"]["factors"][0]["freq_hz"]``."""
    spec_bands = bands_from_modes(SPEC_MODES_HZ, SPEC_I)
    pr = _eval(*EQ62_65, spec_bands)
    pr["factors"] = factor_3x3(*EQ62_65)
    own = [_own(convolve(ei(1.17), ei(3.75)), spec_bands, "EI(1.17)*EI(3.75)")]
    if include_designs:
        own.append(_own(convolve(si(1.17, 0, SPEC_I, SPEC_VTOL), si(3.75, 0, SPEC_I, SPEC_VTOL)), spec_bands,
                        "SI(1.17)*SI(3.75)"))
    return _entry("62-65", "CoSI 1.17-3.75 Hz", "SI(1.17) * SI(3.75), I = 0.4, 5 %", pr,
                  f"not EI(1.17)*EI(3.75): it factors into EI-like shapers at {pr['factors'][0]['freq_hz']:.3f} Hz "
                  f"(z = {pr['factors'][0]['ei_damping']:.3f}) and {pr['factors'][1]['freq_hz']:.3f} Hz "
                  f"(z = {pr['factors'][1]['ei_damping']:.3f}); amplitudes sum to {pr['sum_amplitudes']:.4f}; "
                  f"worst V {pr['worst_v_percent'][0]:.1f} % / {pr['worst_v_percent'][1]:.1f} %", own=own)


def _own_direct_designs(spec_bands: list[Band]) -> list[dict]:
    """The project's direct two-mode designs for the spec: 7 impulses, the 5 ms grid (free
    and <= 7 taps), and whether 5 impulses are feasible at all (best V if not)."""
    own = [_own(design_direct(spec_bands, vtol=SPEC_VTOL, n_impulses=7), spec_bands, "direct, 7 impulses"),
           _own(design_direct(spec_bands, vtol=SPEC_VTOL, sample_time_s=0.005), spec_bands,
                "direct, 5 ms grid"),
           _own(design_direct(spec_bands, vtol=SPEC_VTOL, sample_time_s=0.005, max_taps=7), spec_bands,
                "direct, 5 ms grid, <= 7 taps")]
    try:
        design_direct(spec_bands, vtol=SPEC_VTOL, n_impulses=5)
        own.append({"label": "direct, 5 impulses", "infeasible": False})
    except InfeasibleSpecError as e:
        own.append({"label": "direct, 5 impulses", "infeasible": True, "best_v": e.best_v,
                    "best_v_percent": 100 * e.best_v})
    return own


def audit_dsi(include_designs: bool = True) -> dict:
    """Eqs 66-67: the 5-tap DSI on the two-mode spec, its real insensitivity at 3.75 Hz,
    and the project's direct designs. Example: ``audit_dsi(False)["printed"]["worst_v"]``."""
    from .sensitivity import insensitivity

    spec_bands = bands_from_modes(SPEC_MODES_HZ, SPEC_I)
    pr = _eval(*EQ66_67, spec_bands)
    dsi = make_shaper(EQ66_67[0], EQ66_67[1], "dsi")
    i375 = insensitivity(dsi, 3.75, 0.05)
    pr["insensitivity_at_3p75_hz"] = i375[0]
    own = _own_direct_designs(spec_bands) if include_designs else []
    return _entry("66-67", "DSI 1.17-3.75 Hz, 5 taps", "V <= 5 % over both bands, I = 0.4", pr,
                  f"worst V {pr['worst_v_percent'][0]:.1f} % around 1.17 Hz and {pr['worst_v_percent'][1]:.1f} % "
                  f"around 3.75 Hz; its 5 % insensitivity at 3.75 Hz is I = {i375[0]:.3f}", own=own)


def audit(include_designs: bool = True) -> dict[str, Any]:
    """Evaluate every shaper of eqs 56-67 and the project's own designs for the same specs.

    One phase per printed shaper, in the paper's order (docs/paper.md §6): :func:`audit_zvd`
    (eqs 56, 57), :func:`audit_eq58`, :func:`audit_eq59_60`, :func:`audit_eq61`,
    :func:`audit_cosi` (eqs 62-65), :func:`audit_dsi` (eqs 66-67). Returns a JSON-ready dict
    ``{"entries": [...], "spec": {...}, "elapsed_s": s}``; V values are fractions
    (``worst_v``) and percent (``worst_v_percent``).

    Example: ``[e["eq"] for e in audit(False)["entries"]][:2] == ["56", "57"]``.
    """
    t0 = time.perf_counter()
    spec_bands = bands_from_modes(SPEC_MODES_HZ, SPEC_I)
    entries = [audit_zvd("56", EQ56, 1.1, include_designs), audit_zvd("57", EQ57, 2.4, include_designs),
               audit_eq58(), audit_eq59_60(include_designs), audit_eq61(include_designs),
               audit_cosi(include_designs), audit_dsi(include_designs)]
    return {"spec": {"modes_hz": list(SPEC_MODES_HZ), "insensitivity": SPEC_I, "vtol": SPEC_VTOL,
                     "bands": [b.to_dict() for b in spec_bands]},
            "entries": entries, "elapsed_s": time.perf_counter() - t0}


def format_report(report: dict) -> str:
    """Human-readable text of :func:`audit`'s result (V in percent)."""
    lines = ["The paper's shapers (eqs 56-67), evaluated with the Singer-Seering V", ""]
    for e in report["entries"]:
        lines.append(f"eq {e['eq']}: {e['name']}  -- claimed: {e['claim']}")
        for tag in ("printed", "corrected"):
            if tag not in e:
                continue
            p = e[tag]
            bands = ", ".join(f"[{b['low_hz']:.3f}, {b['high_hz']:.3f}] Hz" for b in p["bands"])
            worst = " / ".join(f"{v:.2f} %" for v in p["worst_v_percent"])
            lines.append(f"    {tag:9s}: {p['n_impulses']} impulses, {p['duration_s']:.4f} s, "
                         f"sum {p['sum_amplitudes']:.4f}; worst V {worst} over {bands}")
        lines.append(f"    verdict  : {e['verdict']}")
        for o in e["own"]:
            if o.get("infeasible") is not None and "times_s" not in o:
                state = (f"infeasible, best worst-case V {o['best_v_percent']:.2f} %" if o["infeasible"]
                         else "feasible")
                lines.append(f"    ours     : {o['label']}: {state}")
                continue
            worst = " / ".join(f"{v:.2f} %" for v in o["worst_v_percent"])
            lines.append(f"    ours     : {o['label']}: {o['n_impulses']} impulses, {o['duration_s']:.4f} s; "
                         f"worst V {worst}")
        lines.append("")
    lines.append(f"(computed in {report['elapsed_s']:.1f} s; V verified on 20,001 points per band)")
    return "\n".join(lines)
