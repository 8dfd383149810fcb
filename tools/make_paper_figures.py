"""Regenerate docs/figures/ and print every number docs/paper.md quotes.

Usage (from the repository root)::

    .venv/bin/python tools/make_paper_figures.py            # figures into docs/figures/, numbers on stdout
    .venv/bin/python tools/make_paper_figures.py --no-figures   # numbers only (about 25 s)

The figures are made by the project's own command lines (``python -m shapers
plot``, ``python -m plant maps``, ``python -m hil run``) into a temporary
folder, then scaled from their 110 dpi to 90 dpi and palette-compressed so the
folder stays small.  The numbers come from the project's functions
(``plant.linear_modes``, ``plant.maps``, ``shapers.paper.audit``, the HIL's
metrics JSON); nothing is typed in here except the paper's printed values that
the doc sets beside them, which the script does not print as results.
Frequencies are in Hz, times in s, angles in degrees, V in percent.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SOURCE_DPI = 110   # what the project's plot functions save at
TARGET_DPI = 90

# (output name, command line under `python -m`, produced file relative to the temp folder)
SHAPER_FIGURES = [
    ("fig03_sensitivity.png", "3"),
    ("fig19_zvd_zvd.png", "19"),
    ("fig20_si_1p17.png", "20"),
    ("fig21_two_mode_si.png", "21"),
    ("fig22_surface.png", "22"),
]
MAP_FIGURES = [
    ("fig09_10_fft_fig7_condition.png", "fig9_10_fft_fig7_condition.png"),
    ("fig09_10_fft_fig8_condition.png", "fig9_10_fft_fig8_condition.png"),
    ("fig11_two_rod_modes.png", "fig11_two_rod_modes.png"),
    ("fig12_two_rod_mode_contribution.png", "fig12_two_rod_mode_contribution.png"),
    ("fig14_cable_rod_modes.png", "fig14_cable_rod_modes.png"),
    ("fig15_cable_rod_mode_ratios.png", "fig15_cable_rod_mode_ratios.png"),
]
HIL_FIGURES = [
    ("fig23_paper_trapezoid.png", "paper-trapezoid", ["--paper"]),
    ("fig26_hydraulic.png", "hydraulic", []),
]


# The paper's printed Tables 2 and 3 (rows l = 0.1..0.5 m), transcribed to compare against, not results.
PAPER_TABLE2 = [[1.5097, 1.2622, 1.1491, 0.9900], [1.0675, 0.8925, 0.8125, 0.7001], [0.8716, 0.7287, 0.6634, 0.5716],
                [0.7548, 0.6311, 0.5745, 0.4950], [0.6751, 0.5645, 0.5139, 0.4428]]   # headed 1/2, 1, 4/3, 2
PAPER_TABLE3 = [[4.8224, 4.5873, 4.3473], [3.4100, 3.2437, 3.0740], [2.7842, 2.6485, 2.5099],
                [2.4112, 2.2937, 2.1737], [2.1567, 2.0515, 1.9442]]                  # headed "alpha", 1, 4/3


def _run(args: list[str]) -> str:
    """Run ``python -m ARGS`` in the repository root; return stdout, raise with stderr on failure."""
    proc = subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"python -m {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc.stdout


def _shrink(src: Path, dst: Path) -> int:
    """Scale a 110 dpi PNG to 90 dpi, quantize to a 128-colour palette, write dst; return its size in bytes."""
    from PIL import Image
    with Image.open(src) as im:
        im = im.convert("RGB")
        w, h = im.size
        scale = TARGET_DPI / SOURCE_DPI
        im = im.resize((round(w * scale), round(h * scale)), Image.LANCZOS)
        im = im.quantize(colors=128, method=Image.Quantize.MEDIANCUT)
        im.save(dst, optimize=True, dpi=(TARGET_DPI, TARGET_DPI))
    return dst.stat().st_size


def make_figures(out_dir: Path, tmp: Path) -> dict:
    """Make every figure into out_dir; return the HIL metrics JSON of each scenario (by scenario name)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    sizes = {}
    for name, fig in SHAPER_FIGURES:
        src = tmp / f"shapers_{fig}.png"
        _run(["shapers", "plot", "--figure", fig, "-o", str(src)])
        sizes[name] = _shrink(src, out_dir / name)
    _run(["plant", "maps", "-o", str(tmp / "maps")])
    for name, produced in MAP_FIGURES:
        sizes[name] = _shrink(tmp / "maps" / produced, out_dir / name)
    metrics = {}
    for name, scenario, extra in HIL_FIGURES:
        d = tmp / f"hil_{scenario}"
        metrics[scenario] = json.loads(_run(["hil", "run", scenario, "--json", *extra, "-o", str(d)]))
        sizes[name] = _shrink(d / f"{scenario}.png", out_dir / name)
    print("## figures (docs/figures/, bytes)")
    for name, size in sizes.items():
        print(f"{name}: {size}")
    print(f"total: {sum(sizes.values())} bytes")
    return metrics


def _fmt(values, digits: int = 4) -> str:
    return ", ".join(f"{float(v):.{digits}f}" for v in np.ravel(values))


def print_models() -> None:
    """Table 1 modes, Tables 2 and 3, eqs 49-53, the FFT peaks of Figs 9-10, the reference manoeuvre."""
    from plant import FIG7_THETA_DEG, FIG8_THETA_DEG, PAPER_TRAPEZOID, MultibodyCrane, linear_modes, preset
    from plant import residual_swing_deg
    from plant.identify import find_peaks_hz
    from plant.lagrange import cable_rod_frequencies_hz, cable_rod_mode_ratio
    from plant.maps import TABLE_ALPHAS, TABLE_LENGTHS_M, fig9_10_data, table2, table3

    crane = preset("fmi")
    m = linear_modes(crane)
    print("## Table 1 crane (plant.linear_modes(preset('fmi')))")
    print(f"modes_hz: {_fmt(m.frequencies_hz)}")
    print(f"mode_ratios: {_fmt(m.mode_ratios, 3)}")
    print(f"participation: {_fmt(m.participation, 4)}")
    for k, link in enumerate((crane.link1, crane.link2), start=1):
        print(f"link{k}: length {link.length_m} m, com {link.com_m} m, mass {link.mass_kg} kg, "
              f"Izz {link.inertia_kgm2} kg m^2; uniform-rod Izz would need length "
              f"{(12 * link.inertia_kgm2 / link.mass_kg) ** 0.5:.4f} m")
    print(f"trolley mass {crane.trolley_mass_kg} kg")

    print("## Tables 2 and 3 (plant.maps.table2/table3), rows l = "
          f"{_fmt(TABLE_LENGTHS_M, 1)} m, columns alpha = {_fmt(TABLE_ALPHAS, 4)}")
    for title, tab in (("table2_f1_hz", table2()), ("table3_f2_hz", table3())):
        for length, row in zip(TABLE_LENGTHS_M, tab):
            print(f"{title} l={length:.1f}: {_fmt(row, 5)}")
        print(f"{title} population std of the 20 entries: {np.std(tab):.4f} Hz; "
              f"of the alpha=1,4/3,2 columns: {np.std(tab[:, 1:]):.4f} Hz")

    t2, t3 = table2(), table3()
    p2, p3 = np.array(PAPER_TABLE2), np.array(PAPER_TABLE3)
    bad = [(TABLE_LENGTHS_M[i], TABLE_ALPHAS[j], p2[i, j], t2[i, j]) for i in range(5) for j in range(4)
           if abs(p2[i, j] - round(t2[i, j], 4)) > 1e-9]
    print("table2 printed entries that differ from the computed value rounded to 4 decimals: "
          + "; ".join(f"l={a:.1f} alpha={b:.4g}: printed {c:.4f}, computed {d:.6f}" for a, b, c, d in bad))
    for k, col in enumerate(("alpha=1", "alpha=4/3", "alpha=2")):
        dev = np.max(np.abs(p3[:, k] - t3[:, k + 1]))
        print(f"table3 printed column {k + 1} vs computed {col}: max |difference| {dev:.6f} Hz")
    print("## eqs 49-53 (plant.lagrange)")
    c1, c2 = cable_rod_mode_ratio(7 / 12)
    f1, f2 = cable_rod_frequencies_hz(7 / 12, 6 / 7)
    print(f"alpha=7/12: chi1 = {float(c1):.6f}, chi2 = {float(c2):.6f}")
    print(f"alpha=7/12, l=6/7 m: f1 = {float(f1):.4f} Hz, f2 = {float(f2):.4f} Hz")
    a = np.geomspace(1e-4, 1e4, 4001)
    c1s, _ = cable_rod_mode_ratio(a)
    print(f"chi1 over alpha in [1e-4, 1e4]: min {float(np.min(c1s)):.6f}, max {float(np.max(c1s)):.6f}")

    print("## Figs 9-10: free vibration of the multibody model at 60 fps, FFT peaks (plant.identify.find_peaks_hz)")
    for label, theta0 in (("fig7_condition", FIG7_THETA_DEG), ("fig8_condition", FIG8_THETA_DEG)):
        d = fig9_10_data(crane, theta0)
        for sig in ("theta1_deg", "theta2_deg"):
            peaks = find_peaks_hz(d["t"], d[sig], 2)
            print(f"{label} theta0={theta0} {sig}: peaks " + ", ".join(f"{f:.3f} Hz (amp {a_:.2f} deg)"
                                                                      for f, a_ in peaks))

    print("## reference manoeuvre, plant only (MultibodyCrane.simulate_profile(PAPER_TRAPEZOID))")
    r = MultibodyCrane(crane).simulate_profile(PAPER_TRAPEZOID, 12.0, 0.005)
    t_stop = float(PAPER_TRAPEZOID.times_s[-1])
    res = residual_swing_deg(r, t_stop_s=t_stop)
    print(f"travel_m: {float(r['x'][-1]):.4f}; stop at {t_stop:.3f} s; unshaped residual swing deg: {_fmt(res, 2)}")


def print_shapers(audit: dict) -> None:
    """The eqs 56-67 audit (shapers.paper.audit) and the shapers of Figs 3 and 22."""
    from shapers import Band, worst_vibration
    from shapers.closed import ei, zv, zvd
    from shapers.si import si

    print("## Fig 3 set: single-mode shapers at 1 Hz, worst V over 0.7-1.3 Hz (shapers.worst_vibration)")
    for sh in (zv(1.0), zvd(1.0), ei(1.0), si(1.0, 0.0, 0.6, 0.05)):
        v = worst_vibration(sh, Band(0.7, 1.3))
        print(f"{sh.kind}: {sh.n_impulses} impulses, {sh.duration_s:.4f} s, worst V {100 * v:.2f} %")

    from shapers import paper
    print("## the paper's printed shapers as transcribed in shapers/paper.py (inputs, not results)")
    for name in ("EQ56", "EQ57", "EQ58", "EQ58_CORRECTED", "EQ59_60", "EQ61", "EQ62_65", "EQ66_67"):
        amps, times = getattr(paper, name)
        print(f"{name}: amplitudes {', '.join(f'{a:g}' for a in amps)}; times_s {', '.join(f'{t:g}' for t in times)}")

    from shapers import vibration
    a61, t61 = paper.EQ61
    f = np.array([1.17, 1.2, 3.51, 3.6, 3.75])
    print("eq61 V (%) at " + ", ".join(f"{fi:g} Hz: {100 * v:.3f}" for fi, v in zip(f, vibration(a61, t61, f))))
    f_fine = np.linspace(3.0, 4.2, 120001)
    v_fine = vibration(a61, t61, f_fine)
    low = f_fine[v_fine <= 0.05]
    print(f"eq61 V <= 5 % between 3.0 and 4.2 Hz: {low.min():.4f}-{low.max():.4f} Hz, "
          f"centred at {(low.min() + low.max()) / 2:.4f} Hz")

    print("## eqs 56-67 (shapers.paper.audit, V in %)")
    for e in audit["entries"]:
        p = e["printed"]
        bands = ", ".join(f"[{b['low_hz']:.3f}, {b['high_hz']:.3f}]" for b in p["bands"])
        print(f"eq {e['eq']} {e['name']}: printed shaper {p['n_impulses']} impulses, {p['duration_s']:.4f} s, "
              f"sum {p['sum_amplitudes']:.4f}, worst V {_fmt(p['worst_v_percent'], 2)} over {bands}")
        for k in ("v_at_2p4_hz_percent", "v_at_design_percent", "insensitivity_at_3p75_hz"):
            if k in p:
                print(f"    {k}: {_fmt(p[k], 3)}")
        for f in p.get("factors", []):
            print(f"    factor: {f['freq_hz']:.4f} Hz, EI damping {f['ei_damping']:.4f}, "
                  f"times {_fmt(f['times_s'], 3)}")
        if "corrected" in e:
            c = e["corrected"]
            print(f"    corrected times: worst V {_fmt(c['worst_v_percent'], 2)}")
        for o in e["own"]:
            if o.get("infeasible"):
                print(f"    own {o['label']}: infeasible, best worst V {o['best_v_percent']:.2f} %")
            elif "duration_s" in o:
                print(f"    own {o['label']}: {o['n_impulses']} impulses, {o['duration_s']:.4f} s, "
                      f"worst V {_fmt(o['worst_v_percent'], 2)}; times {_fmt(o['times_s'], 4)}")
        print(f"    verdict: {e['verdict']}")


def print_hil(metrics: dict) -> None:
    """Figs 23 and 26: residual swing per link, unshaped vs shaped, from the HIL metrics."""
    print("## Figs 23 / 26 (python -m hil run SCENARIO --json)")
    for scenario, m in metrics.items():
        d = m["design"]
        print(f"{scenario}: project shaper {len(d['table']['delays_ticks'])} taps, "
              f"{d['shaper']['duration_s']:.3f} s, bands "
              + ", ".join(f"[{b['low_hz']:.3f}, {b['high_hz']:.3f}]" for b in d["bands"]))
        for run in [m["unshaped"], m["shaped"], *m.get("extra", [])]:
            pcts = run["residual_pct"] or [None, None]
            links = "; ".join(
                f"link {i + 1} residual {deg:.2f} deg" + (f" ({pct:.2f} %)" if pct is not None else "")
                for i, (deg, pct) in enumerate(zip(run["residual_deg"], pcts)))
            print(f"    {run['label']}: travel {run['travel_m']:.4f} m; {links}; counters {run['counters']}")


def main(argv: list[str] | None = None) -> int:
    """Command line: regenerate the figures (unless --no-figures) and print the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "figures"), help="figures folder")
    ap.add_argument("--no-figures", action="store_true", help="print the numbers only")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if args.no_figures:
            metrics = {}
            for _, scenario, extra in HIL_FIGURES:
                metrics[scenario] = json.loads(_run(["hil", "run", scenario, "--json", *extra,
                                                     "-o", str(tmp / scenario)]))
        else:
            metrics = make_figures(Path(args.output), tmp)
        print_models()
        print_shapers(json.loads(_run(["shapers", "paper", "--json"])))
        print_hil(metrics)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
