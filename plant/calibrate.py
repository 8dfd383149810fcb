"""The calibrate workflow, one command from a recording to a flashed table
(``python -m plant calibrate RECORDING --crane FILE [--port PORT]``):

1. the recording in (a video of the markers, tracked; or a CSV of angles or of a hook IMU:
   :func:`plant.measure.load_recording`);
2. the modes out (:func:`plant.measure.identify_recording`: the free swing after the trolley
   stops, each signal's modes and their uncertainty, combined);
3. a design for the board's tick with the project's defaults (``host.design``: each
   identified mode widened by the default insensitivity, the default Vtol, its identified
   damping; the tick of wire.json, or ``tick_us``);
4. the check: the quantized table's worst V per band (``host.design`` verifies it), V at each
   identified mode +- 3 sigma, and the crane file's model driven through the paper's
   trapezoid unshaped and shaped (the residual the design predicts for that crane);
5. the plots (spectrum with the identified peaks marked, the table's sensitivity curve with
   the modes, the predicted residual swing) and ``report.md``;
6. ``design.json``: the designed shaper (``Shaper.to_dict``), which
   ``python -m host.design_and_flash --shaper design.json --port PORT`` accepts; with
   ``port`` that command is run (``--port emulated`` starts the emulated board).

host is imported only here, lazily: plant stays usable without the host tools.
"""
from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .measure import Recording, RecordingModes, identify_recording, load_recording
from .track import VIDEO_SUFFIXES, write_tracking_csv

__all__ = ["CalibrationResult", "FlashFailed", "calibrate", "predict_residual", "SIGMA_CHECK"]

#: The check of V at each identified mode spans this many standard deviations either side.
SIGMA_CHECK = 3.0
#: The predicted move: the paper's trapezoid, and this long after it (s) to see the residual.
PREDICT_AFTER_S = 6.0


class FlashFailed(RuntimeError):
    """``host.design_and_flash`` did not write the table: ``code`` its exit code, the message
    its error line."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = int(code)


@dataclass
class CalibrationResult:
    """What calibrate did: the recording's modes, the design (``host.design.design_dict``),
    the checks, the files written, and the flash report (None without a port)."""

    recording: Recording
    modes: RecordingModes
    design: dict
    checks: dict
    files: dict[str, str] = field(default_factory=dict)
    flash: dict | None = None

    def to_dict(self) -> dict:
        return {"recording": {"source": self.recording.source, "kind": self.recording.kind,
                              "signals": list(self.recording.signals), "stop_s": self.recording.stop_s,
                              "tracked_fraction": (None if self.recording.tracking is None
                                                   else self.recording.tracking.tracked_fraction)},
                "modes": self.modes.to_dict(), "design": self.design, "checks": self.checks,
                "files": self.files, "flash": self.flash}


def predict_residual(crane, amplitudes: Sequence[float], times_s: Sequence[float]) -> dict:
    """The crane model's swing after the paper's trapezoid, unshaped and shaped by the taps
    (amplitudes, times in s): residual swing per link (deg) and the shaped one in % of the
    unshaped (the paper's metric), and the time series for the plot."""
    from .metrics import residual_swing_deg
    from .multibody import MultibodyCrane
    from .profiles import PAPER_TRAPEZOID
    out: dict[str, Any] = {}
    series = {}
    for label, prof in (("unshaped", PAPER_TRAPEZOID),
                        ("shaped", PAPER_TRAPEZOID.shaped(np.asarray(amplitudes, float), np.asarray(times_s, float)))):
        r = MultibodyCrane(crane).simulate_profile(prof, prof.end_time_s + PREDICT_AFTER_S, 1 / 100)
        out[label] = [float(v) for v in residual_swing_deg(r, t_stop_s=prof.end_time_s)]
        series[label] = (r["t"], r["theta1_deg"], r["theta2_deg"], prof.end_time_s)
    out["residual_pct"] = [100.0 * s / u for u, s in zip(out["unshaped"], out["shaped"])]
    return {"residual_deg": {"unshaped": out["unshaped"], "shaped": out["shaped"]},
            "residual_pct": out["residual_pct"], "_series": series}


def _plots(out_dir: Path, rec: Recording, modes: RecordingModes, d, prediction: dict) -> dict[str, str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .identify import gap_filled, padded_spectrum, plot_spectrum_peaks, spectrum_xlim_hz
    files = {}
    # 1. spectrum of each signal's free swing, the identified peaks marked
    fig, ax = plt.subplots(figsize=(7, 3.8))
    sel = rec.t_s >= modes.start_s
    s = None
    peaks_all: list[float] = []
    for (name, x), colour in zip(rec.signals.items(), ("tab:blue", "tab:orange", "tab:green")):
        tf, xf = gap_filled(rec.t_s[sel], x[sel])
        s = padded_spectrum(tf, xf)
        peaks = [m.freq_hz for m in modes.per_signal.get(name, [])]
        peaks_all += peaks
        plot_spectrum_peaks(ax, s, peaks, color=colour, label=name)
    ax.set_xlim(*spectrum_xlim_hz(peaks_all, s.sample_rate_hz, float(rec.t_s[-1] - modes.start_s)))
    ax.set_ylim(bottom=0.0, top=1.15 * ax.get_ylim()[1])      # room for the peaks' labels
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude")
    ax.set_title(f"free swing after t = {modes.start_s:.2f} s: identified modes (dots)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files["spectrum"] = str(out_dir / "spectrum.png")
    fig.savefig(files["spectrum"], dpi=100)
    plt.close(fig)
    # 2. the quantized table's sensitivity curve, the bands and the identified modes
    q = d.quantized
    amps = q.gains_q / float(1 << q.q_bits)
    times = q.delays_ticks * q.sample_time_s
    f_top = 1.6 * max(b.high_hz for b in d.spec.bands)
    f = np.linspace(0.02, f_top, 1500)
    from shapers.core import vibration
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ax.plot(f, 100 * vibration(amps, times, f), color="k", lw=1.2, label="flashed table (quantized)")
    for b in d.spec.bands:
        ax.axvspan(b.low_hz, b.high_hz, color="tab:green", alpha=0.12)
    ax.axhline(100 * d.spec.vtol, color="tab:red", ls="--", lw=1, label=f"Vtol {100 * d.spec.vtol:g} %")
    for m in modes.modes:
        ax.axvline(m.freq_hz, color="tab:blue", lw=1)
        ax.annotate(f"{m.freq_hz:.3f} Hz", (m.freq_hz, 80), fontsize=8, color="tab:blue", rotation=90)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("residual vibration V (%)")
    ax.set_ylim(0, 100)
    ax.set_title("sensitivity: design bands (green), identified modes (blue)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    files["sensitivity"] = str(out_dir / "sensitivity.png")
    fig.savefig(files["sensitivity"], dpi=100)
    plt.close(fig)
    # 3. the predicted residual swing of the crane model
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for label, style in (("unshaped", "--"), ("shaped", "-")):
        t, th1, th2, stop = prediction["_series"][label]
        for k, (ax, th) in enumerate(zip(axes, (th1, th2))):
            ax.plot(t, th, style, lw=1, label=f"{label}, residual {prediction['residual_deg'][label][k]:.2f} deg")
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"theta{k + 1} (deg)")
        ax.set_title(f"link {k + 1}: shaped residual {prediction['residual_pct'][k]:.1f} % of unshaped", fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[1].set_xlabel("t (s)")
    fig.tight_layout()
    files["residual"] = str(out_dir / "residual_prediction.png")
    fig.savefig(files["residual"], dpi=100)
    plt.close(fig)
    return files


def _flash(design_json: Path, port: str, emulator: str, actuator_toml: Path | None = None) -> dict:
    """Run ``host.design_and_flash --shaper design_json --port port`` (the device quantizes to
    its own tick; with ``actuator_toml``, ``--actuator`` it: the table compensates that valve)
    and return its JSON report (raises :class:`FlashFailed` with its error line and exit code)."""
    from host import design_and_flash
    argv = ["--shaper", str(design_json), "--port", port, "--json"]
    if actuator_toml is not None:
        argv += ["--actuator", str(actuator_toml)]
    if port == "emulated":
        argv += ["--emulator", emulator]
    out, err = io.StringIO(), io.StringIO()
    code = design_and_flash.main(argv, out=out, err=err)
    if code != 0:
        lines = err.getvalue().strip().splitlines() or ["no message"]
        errors = [ln[len("error: "):] for ln in lines if ln.startswith("error: ")]
        raise FlashFailed(f"host.design_and_flash exit {code}: {(errors or lines)[-1]}", code)
    return json.loads(out.getvalue())


def calibrate(recording: str | Path, crane, out_dir: str | Path, *, port: str | None = None,
              emulator: str = "qemu", tick_us: int | None = None, n_modes: int = 2,
              start_s: float | None = None, signals: Sequence[str] | None = None, fps: float | None = None,
              mirror: bool = False, insensitivity: float | None = None, vtol: float | None = None,
              compensate: bool = True) -> CalibrationResult:
    """From a recording to a design (and, with ``port``, a flashed table).

    Parameters
    ----------
    recording : str or Path
        A video of the markers or a CSV (angles or IMU); see :mod:`plant.measure`.
    crane : plant.Crane
        The crane the recording is of: its model gives the predicted residual and the
        comparison of its modes with the identified ones.
    out_dir : str or Path
        Folder for ``design.json``, ``modes.json``, the plots and ``report.md`` (and, for a
        video, ``tracking.csv`` and ``preview/``); made if missing.
    port : str, optional
        Flash through ``host.design_and_flash`` to this serial port; "emulated": the
        emulated board, ``emulator`` "qemu" or "native".
    tick_us : int, optional
        Design for this tick, us (default wire.json's; a device re-quantizes to its own).
    n_modes, start_s, signals, fps, mirror
        As :func:`plant.measure.load_recording` and :func:`plant.measure.identify_recording`.
    insensitivity, vtol : float, optional
        The design's I and Vtol (fraction; default the project's, ``host.design``).
    compensate : bool
        With a crane whose ``[actuator]`` is not ideal (default True): the table compensates it
        (``host.actuator``: the block, and taps that respect its rate limit), the checks are of
        those taps, ``actuator.toml`` is written beside ``design.json`` and the flash passes it
        (``design_and_flash --actuator``). False: the output stage stays uncompensated.

    Returns
    -------
    CalibrationResult
        ``to_dict()`` is ``plant calibrate --json``.

    Raises
    ------
    ValueError
        Bad input (file, CSV, parameter).
    plant.track.TrackingFailed
        The video shows no markers.
    FlashFailed
        The table was not written (``code``: design_and_flash's exit code).

    Examples
    --------
    docs/measure.md::

        res = calibrate("unshaped.mp4", preset("fmi"), "calib", port="emulated")
        res.modes.modes[0].freq_hz     # 1.096 Hz for the Table 1 crane's trapezoid
    """
    from host.design import DEFAULT_INSENSITIVITY, DEFAULT_VTOL, default_limits, design, design_dict, spec_for_modes
    from .lagrange import linear_modes

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    is_video = Path(recording).suffix.lower() in VIDEO_SUFFIXES
    rec = load_recording(recording, signals=signals, fps=fps, mirror=mirror,
                         preview_dir=out / "preview" if is_video else None)
    if rec.tracking is not None:
        files["tracking"] = str(out / "tracking.csv")
        write_tracking_csv(files["tracking"], rec.tracking)
        files["preview"] = str(out / "preview")
    modes = identify_recording(rec, n_modes=n_modes, start_s=start_s)
    ins = DEFAULT_INSENSITIVITY if insensitivity is None else float(insensitivity)
    vt = DEFAULT_VTOL if vtol is None else float(vtol)
    zetas = [float(min(max(m.damping_ratio, 0.0), 0.5)) for m in modes.modes]
    spec = spec_for_modes([m.freq_hz for m in modes.modes], ins, damping=zetas, vtol=vt)
    limits = default_limits(tick_us, source="wire.json default tick" if tick_us is None else "--tick-us")
    d = design(spec, limits, label="calibrated shaper")
    actuator_file = None
    if compensate and not crane.actuator.is_ideal:
        from host.actuator import actuator_toml, compensation_block, design_for_actuator

        d = design_for_actuator(d, compensation_block(crane.actuator, limits.tick_us),
                                max_taps=limits.max_taps, ring_ticks=limits.ring_ticks)
        actuator_file = out / "actuator.toml"
        actuator_file.write_text(actuator_toml(crane.actuator), encoding="utf-8")
        files["actuator"] = str(actuator_file)
    dd = design_dict(d)
    files["design"] = str(out / "design.json")
    (out / "design.json").write_text(json.dumps(d.shaper.to_dict(), indent=2) + "\n", encoding="utf-8")
    # checks: V of the quantized table at each identified mode +- SIGMA_CHECK sigma, the bands,
    # the crane model's modes against the identified ones, and the predicted residual
    q = d.quantized
    amps = q.gains_q / float(1 << q.q_bits)
    times = q.delays_ticks * q.sample_time_s
    from shapers.core import vibration
    at_modes = []
    for m, z in zip(modes.modes, zetas):
        sd = m.freq_std_hz if np.isfinite(m.freq_std_hz) else 0.0
        fs = np.linspace(m.freq_hz - SIGMA_CHECK * sd, m.freq_hz + SIGMA_CHECK * sd, 41)
        at_modes.append(float(np.max(vibration(amps, times, fs, z))))
    model_hz = [float(f) for f in linear_modes(crane).frequencies_hz]
    prediction = predict_residual(crane, amps, times)
    checks = {"worst_v_bands": [float(v) for v in d.worst_v_quantized],
              "v_at_identified_modes": at_modes, "sigma_check": SIGMA_CHECK,
              "model_frequencies_hz": model_hz,
              "identified_vs_model_pct": [100.0 * (m.freq_hz / f - 1.0) for m, f in zip(modes.modes, model_hz)],
              "predicted": {k: v for k, v in prediction.items() if not k.startswith("_")},
              "passed": bool(all(v <= vt * (1 + 1e-9) for v in d.worst_v_quantized) and
                             all(v <= vt * (1 + 1e-9) for v in at_modes))}
    files.update(_plots(out, rec, modes, d, prediction))
    files["modes"] = str(out / "modes.json")
    (out / "modes.json").write_text(json.dumps(modes.to_dict(), indent=2) + "\n", encoding="utf-8")
    res = CalibrationResult(rec, modes, dd, checks, files)
    if port is not None:
        res.flash = _flash(out / "design.json", port, emulator, actuator_file)
    files["report"] = str(out / "report.md")
    (out / "report.md").write_text(report_markdown(res), encoding="utf-8")
    return res


def report_markdown(res: CalibrationResult) -> str:
    """The short report of a calibration (``report.md``)."""
    r, m, c = res.recording, res.modes, res.checks
    lines = [f"# Calibration of {Path(r.source).name}", "",
             f"Recording: {r.kind}, signals {', '.join(r.signals)}; free swing from t = {m.start_s:.3f} s"
             + ("" if r.stop_s is None else " (the trolley's stop, tracked)")
             + ("" if r.tracking is None else f"; both angles tracked in {100 * r.tracking.tracked_fraction:.1f} % of "
                f"{r.tracking.n_frames} frames at {r.tracking.fps:g} fps") + ".", "",
             "| mode | frequency (Hz) | 1 sigma (Hz) | damping ratio | 1 sigma | crane model (Hz) | identified vs model |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for k, (mode, fm, dev) in enumerate(zip(m.modes, c["model_frequencies_hz"], c["identified_vs_model_pct"])):
        lines.append(f"| {k + 1} | {mode.freq_hz:.4f} | {mode.freq_std_hz:.2g} | {mode.damping_ratio:.4f} | "
                     f"{mode.damping_std:.2g} | {fm:.4f} | {dev:+.2f} % |")
    t = res.design["table"]
    lines += ["", f"Design: {len(t['delays_ticks'])} taps over {t['delays_ticks'][-1]} ticks of {t['tick_us']} us "
              f"({t['delays_ticks'][-1] * t['tick_us'] / 1e6:.3f} s); bands "
              + ", ".join(f"{b['low_hz']:.3f}-{b['high_hz']:.3f} Hz" for b in res.design["bands"])
              + f"; worst V of the quantized table per band "
              + ", ".join(f"{100 * v:.2f} %" for v in c["worst_v_bands"])
              + "; at each identified mode +- "
              + f"{c['sigma_check']:g} sigma " + ", ".join(f"{100 * v:.2f} %" for v in c["v_at_identified_modes"])
              + f" (Vtol {100 * res.design['vtol']:g} %): {'passed' if c['passed'] else 'FAILED'}.", "",
              "Predicted for the crane model, the paper's trapezoid: residual swing "
              + ", ".join(f"link {k + 1} {u:.2f} -> {s:.2f} deg ({p:.1f} %)" for k, (u, s, p) in enumerate(
                  zip(c["predicted"]["residual_deg"]["unshaped"], c["predicted"]["residual_deg"]["shaped"],
                      c["predicted"]["residual_pct"]))) + ".", ""]
    if res.design.get("actuators"):
        b = res.design["actuators"][0]
        lines += [f"Actuator compensation (the crane file's [actuator], `actuator.toml`): dead band "
                  f"{b['deadband_pos_q15']} / {b['deadband_neg_q15']} Q15, scales {b['scale_pos_q15']} / "
                  f"{b['scale_neg_q15']} Q15, rate limit {b['rate_q15_per_tick']} Q15 a tick; {res.design['label']}.", ""]
    if res.flash is not None:
        lines += [f"Flashed to {res.flash.get('port')}: sequence {res.flash.get('sequence')}, "
                  f"{len(res.flash['table']['delays_ticks'])} taps at {res.flash['table']['tick_us']} us.", ""]
    else:
        lines += ["Not flashed: `python -m host.design_and_flash --shaper design.json "
                  + ("--actuator actuator.toml " if res.design.get("actuators") else "") + "--port PORT`.", ""]
    for key in ("spectrum", "sensitivity", "residual"):
        if key in res.files:
            lines.append(f"![{key}]({Path(res.files[key]).name})")
    return "\n".join(lines) + "\n"
