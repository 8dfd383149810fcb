"""The report folder of an end-to-end run (``python -m hil.e2e_run``).

``write_report(out_dir, result, ...)`` writes ``README.md`` (the summary, the
checks, the shaper, the timing budget, links to every figure and CSV) and the
figures: the crane's response shaped versus unshaped (like the paper's Figs. 23
and 26), the quantized shaper's sensitivity curves over the design bands, the
spectra (FFT) of the unshaped and shaped residual swing with the linear modes
marked, and, unless ``extras`` is False, the frequency maps of ``plant.maps``
(Figs. 11, 12, 14, 15, Tables 2 and 3) and the paper audit of
``python -m shapers paper``.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _plot_response(path: Path, shaped: dict, unshaped: dict, full_speed_mps: float) -> None:
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for resp, label, style in ((unshaped, "unshaped", dict(ls="--", color="tab:red")),
                               (shaped, "shaped (board output)", dict(ls="-", color="tab:blue"))):
        axes[0].plot(resp["t_s"], resp["v_mps"], label=label, **style)
        axes[1].plot(resp["t_s"], resp["theta_deg"][:, 0], label=label, **style)
        axes[2].plot(resp["t_s"], resp["theta_deg"][:, 1], label=label, **style)
    axes[0].set_ylabel("trolley velocity (m/s)")
    axes[1].set_ylabel("link 1 angle (deg)")
    axes[2].set_ylabel("link 2 angle (deg)")
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"Paper's trapezoid on the crane model (full speed {full_speed_mps:g} m/s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_sensitivity(path: Path, design: Any) -> None:
    from shapers import vibration

    runs = design.quantized.as_shaper()
    lows = [b.low_hz for b in design.spec.bands]
    highs = [b.high_hz for b in design.spec.bands]
    f = np.linspace(0.05, 1.6 * max(highs), 4000)
    v = vibration(runs.amplitudes, runs.times_s, f, 0.0)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(f, 100 * v, color="tab:blue", label=f"quantized shaper ({len(runs.amplitudes)} taps, "
                                                f"{runs.duration_s:.3f} s)")
    for i, (lo, hi) in enumerate(zip(lows, highs)):
        ax.axvspan(lo, hi, color="tab:green", alpha=0.15, label="design bands" if i == 0 else None)
    ax.axhline(100 * design.spec.vtol, color="k", ls=":", label=f"Vtol {100 * design.spec.vtol:g} %")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("residual vibration V (%)")
    ax.set_ylim(0, 105)
    ax.set_title("Sensitivity of the table on the board (undamped)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_fft(path: Path, shaped: dict, unshaped: dict, t_stop_s: float, modes_hz: list[float]) -> list[str]:
    """Spectra of the residual swing after the stop: zero-padded Hann FFT
    (``plant.identify.padded_spectrum``), the peaks identified in the unshaped swing
    (``plant.identify.identify_signal``) marked and labelled in Hz, dotted lines at the
    linear modes, x range from the data. Returns the peak labels drawn."""
    from plant.identify import identify_signal, padded_spectrum, plot_spectrum_peaks, spectrum_xlim_hz

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    labels: list[str] = []
    xlim = None
    for link, ax in enumerate(axes):
        for resp, label, color in ((unshaped, "unshaped", "tab:red"), (shaped, "shaped", "tab:blue")):
            keep = resp["t_s"] > t_stop_s
            if np.count_nonzero(keep) < 16:
                continue
            t, x = resp["t_s"][keep], resp["theta_deg"][keep, link]
            sp = padded_spectrum(t, x)
            peaks: list[float] = []
            if label == "unshaped":
                try:
                    peaks = [e.freq_hz for e in identify_signal(t, x, n_modes=len(modes_hz) or 2)]
                except ValueError:
                    peaks = []
                xlim = spectrum_xlim_hz(list(modes_hz) + peaks, sp.sample_rate_hz, float(t[-1] - t[0]))
            labels += plot_spectrum_peaks(ax, sp, peaks, color=color, label=label)
        for f in modes_hz:
            ax.axvline(f, color="k", ls=":", lw=1)
        ax.set_ylabel(f"|FFT| link {link + 1} (deg)")
        if xlim is not None:
            ax.set_xlim(*xlim)
        ax.grid(True, alpha=0.3)
        ax.legend()
    axes[0].set_title("Spectra of the residual swing after the stop (dots: identified peaks, dotted: linear modes)")
    axes[1].set_xlabel("frequency (Hz)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return labels


def _md_table(header: list[str], rows: list[list[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def write_report(out_dir: Path, result: Any, *, crane: Any, design: Any, shaped: dict, unshaped: dict,
                 timing_rep: dict, extras: bool = True) -> Path:
    """Write the report folder; returns the path of its README.md."""
    out_dir.mkdir(parents=True, exist_ok=True)
    s = result.summary
    _plot_response(out_dir / "response.png", shaped, unshaped, 1.0)
    _plot_sensitivity(out_dir / "sensitivity.png", design)
    _plot_fft(out_dir / "fft.png", shaped, unshaped, max(s["shaped"]["t_stop_s"], s["unshaped"]["t_stop_s"]),
              s["modes"]["frequencies_hz"])
    lines = ["# End-to-end run", "",
             f"Board: {s['port']}. The firmware's per-tick output was recorded over its protocol "
             "UART and replayed through the native build; the recorded output drove the multibody "
             "crane model.", "", "## Checks", ""]
    lines += _md_table(["check", "result", "detail"],
                       [[k, "PASS" if ok else "FAIL", d] for k, (ok, d) in result.checks.items()])
    lines += ["", "## Crane and shaper", ""]
    lines += _md_table(["mode", "linear frequency (Hz)", "mode ratio", "design band (Hz)"],
                       [[i + 1, f"{f:.4f}", f"{r:+.3f}", f"{b['low_hz']:.3f} - {b['high_hz']:.3f}"]
                        for i, (f, r, b) in enumerate(zip(s["modes"]["frequencies_hz"],
                                                          s["modes"]["mode_ratios"], s["bands"]))])
    sh = s["table"]
    lines += ["", f"Shaper on the board: {sh['taps']} taps over {sh['duration_s']:.3f} s, qualify "
              f"{sh['qualify_ticks']} ticks, table sequence {sh['sequence']}; verified worst V of the "
              "quantized table per band: " + ", ".join(f"{100 * v:.2f} %" for v in sh["worst_v"]),
              ""]
    lines += _md_table(["tap", "delay (ticks)", "time (s)", "gain (Q15)", "gain"],
                       [[i + 1, t, f"{t * 0.005:.3f}", g, f"{g / 32768:.5f}"]
                        for i, (t, g) in enumerate(zip(sh["delays_ticks"], sh["gains_q"]))])
    lines += ["", "![sensitivity](sensitivity.png)", "", "## Response", ""]
    lines += ["Unshaped: the operator's trapezoid straight to the servo (the errata's reference, "
              "about 15.1 and 23.6 deg). As received: the input the board got over the radio, with "
              "the link's timing jitter, minus the runs shorter than the qualify time (which the "
              "board zeroes), straight to the servo; the shaped residual is given as a share of "
              "this one, since the shaper filtered exactly that input.", ""]
    lines += _md_table(["link", "unshaped peak / residual (deg)", "as received peak / residual (deg)",
                        "shaped peak / residual (deg)", "shaped residual (% of as received)"],
                       [[i + 1, f"{s['unshaped']['peak_deg'][i]:.2f} / {s['unshaped']['residual_deg'][i]:.2f}",
                         f"{s['unshaped_as_received']['peak_deg'][i]:.2f} / "
                         f"{s['unshaped_as_received']['residual_deg'][i]:.2f}",
                         f"{s['shaped']['peak_deg'][i]:.2f} / {s['shaped']['residual_deg'][i]:.3f}",
                         f"{s['residual_pct_of_unshaped'][i]:.2f}"] for i in range(2)])
    lines += ["", f"Travel: unshaped {s['unshaped']['travel_m']:.3f} m, shaped {s['shaped']['travel_m']:.3f} m.",
              "", "![response](response.png)", "", "![fft](fft.png)", "", "## Tick handler budget (LPC1768 ELF under Unicorn)", ""]
    t = s["timing"]
    rows = []
    for name, r in timing_rep.get("runs", {}).items():
        rows.append([name, r["num_taps"], r["worst_instructions"], r["worst_cycles"], r["worst_state"],
                     f"{r['budget_share_pct']:.3f} %", r["dense_fir"]["cycles"],
                     f"{r['dense_fir']['dense_over_sparse_x']:.1f}x"])
    lines += _md_table(["table", "taps", "worst instructions", "worst cycles (est.)", "worst state",
                        "share of 480,000", "dense FIR cycles", "sparse saves"], rows)
    lines += ["", f"Worst case: {t['worst_cycles']} estimated cycles, {t['worst_instructions']} instructions.",
              "", "## Board counters after the run", ""]
    lines += _md_table(["counter", "value"], [[k, v] for k, v in s["board_status"].items()])
    lines += ["", f"Overruns: {s['overruns']['text']} (verdict `{s['overruns']['verdict']}`, "
              "`hil/host_stalls.py`: an emulated board keeps the host's time, so a tick the host "
              "held up counts as an overrun; the emulator's CPU waits, measured during the move, "
              "bound how many of them the host can explain)."]
    lines += ["", "## Files", "",
              "- `telemetry.csv`: per tick: tick, state, input and output of the board, output of the native replay",
              "- `response.csv`: the crane model's response to the shaped and the unshaped command",
              "- `summary.json`: every figure above, machine-readable"]
    if extras:
        from plant.maps import write_maps

        maps_dir = out_dir / "maps"
        written = write_maps(maps_dir, crane)
        lines += ["", "## Frequency maps (plant.maps)", ""]
        for p in written:
            rel = p.relative_to(out_dir)
            lines.append(f"![{p.stem}]({rel})" if p.suffix == ".png" else f"- `{rel}`")
        audit = subprocess.run([sys.executable, "-m", "shapers", "paper"], capture_output=True, text=True)
        (out_dir / "paper_audit.txt").write_text(audit.stdout + audit.stderr)
        lines += ["", "## The paper's shapers audited (`python -m shapers paper`)", "", "```",
                  audit.stdout.rstrip() if audit.returncode == 0 else
                  f"shapers paper failed (exit {audit.returncode}):\n{audit.stderr}", "```"]
    path = out_dir / "README.md"
    path.write_text("\n".join(lines) + "\n")
    return path
