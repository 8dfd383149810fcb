"""Command line: ``python -m plant {modes,simulate,spatial,identify,maps,bands,envelope,track,
residual,calibrate}``.

Exit codes (docs/cli.md): :data:`EXIT_OK`, :data:`EXIT_BAD_INPUT` (the message names the item),
:data:`EXIT_NOT_TRACKED` (a video without the markers), :data:`EXIT_FLASH_FAILED`
(``calibrate --port``: the table was not written); 1 is an unexpected failure (a bug).
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from crane_shaper import add_version_argument
from crane_shaper.vocab import add_flag
from crane_shaper.crane_args import add_crane_arguments
from crane_shaper.outputs import check_output_dir, check_output_file, writing

__all__ = ["main", "EXIT_OK", "EXIT_BAD_INPUT", "EXIT_NOT_TRACKED", "EXIT_FLASH_FAILED"]

#: Exit codes of ``python -m plant`` (docs/cli.md lists the same).
EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NOT_TRACKED = 3
EXIT_FLASH_FAILED = 4

#: Longest simulated time (s) and most output samples of ``plant simulate`` (t_end / dt):
#: beyond, the arrays would not fit in memory (``--t-end 1e12`` asked for 437 TiB).
MAX_T_END_S = 3600.0
MAX_SAMPLES = 1e7
#: ``plant simulate --hoist`` defaults: a 5 t bay crane's main hoisting speed (8 m/min) and a
#: gentle start (docs/crane-file.md, the bay crane).
HOIST_SPEED_MPS = 0.1333
HOIST_ACCEL_MPS2 = 0.2
#: Hoisted lengths the ``plant envelope --plot`` curves are drawn through (the table's
#: ``--lengths`` grid is marked on them).
PLOT_LENGTHS = 200
from .measure import RESIDUAL_LOWPASS_HZ  # noqa: E402  (plant residual's default, defined once)


def _load_model(args):
    """A Crane (two-link description) or a general MultibodySystem ([[body]] tables), from
    ``--crane FILE`` / ``--preset NAME`` (``crane_shaper.crane_args``; default fmi) or the
    deprecated positional crane file."""
    from crane_shaper.crane_args import crane_from_args
    if getattr(args, "crane_positional", None):
        print("warning: the positional crane file is deprecated; use --crane "
              f"{args.crane_positional}", file=sys.stderr)
        if args.crane:
            raise ValueError("give the crane file once: --crane FILE (the positional is deprecated)")
        args.crane = args.crane_positional
    model, _ = crane_from_args(args, allow_multibody=True)
    return model


def _cmd_modes(args) -> int:
    from .description import Crane
    from .lagrange import linear_modes
    from .linearize import linearize
    model = _load_model(args)
    if isinstance(model, Crane):
        m = linear_modes(model)
        out = m.to_dict()
        if not model.link1.is_point_mass and not model.link2.is_point_mass:
            lin = linearize(model)
            out["multibody_frequencies_hz"] = lin.frequencies_hz.tolist()
        out["crane"] = model.name
    else:
        lin = linearize(model)
        out = {"frequencies_hz": lin.frequencies_hz.tolist(), "mode_ratios": lin.mode_ratios.tolist(),
               "damping_ratios": lin.damping_ratios.tolist(), "participation": None}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, f in enumerate(out["frequencies_hz"]):
            line = f"mode {k + 1}: {f:.4f} Hz"
            if out.get("mode_ratios") is not None:
                line += f"  mode ratio {out['mode_ratios'][k]:+.3f}"
            if out.get("participation") is not None:
                line += f"  participation {out['participation'][k]:.4f}"
            print(line)
    return 0


def _read_shaper(path: str):
    """Amplitudes and times (s) of a shaper JSON (``python -m shapers design ... --json``),
    validated as a shaper by ``shapers.Shaper.from_json``: positive amplitudes summing to 1,
    times from 0, strictly increasing."""
    from shapers import Shaper

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"--shaper: cannot read {p}: {exc.strerror}") from None
    try:
        d = json.loads(text)
        amps = np.asarray(d["amplitudes"], float)
        times = np.asarray(d["times_s"], float)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError):
        raise ValueError(f"--shaper: {p} must be JSON with 'amplitudes' and 'times_s' lists") from None
    try:
        Shaper.from_json(text)
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"--shaper: {p} is not a valid shaper: {exc}") from None
    return amps, times


def _check_time_grid(args) -> None:
    """--t-end and --dt: positive, at most MAX_T_END_S and MAX_SAMPLES output samples."""
    for opt, val in (("--t-end", args.t_end), ("--dt", args.dt)):
        if not val > 0:
            raise ValueError(f"{opt} must be positive, got {val}")
    if not args.t_end <= MAX_T_END_S:
        raise ValueError(f"--t-end must be at most {MAX_T_END_S:g} s, got {args.t_end}")
    if args.t_end / args.dt > MAX_SAMPLES:
        raise ValueError(f"--t-end / --dt is {args.t_end / args.dt:.3g} output samples, more than "
                         f"{MAX_SAMPLES:g}: use a larger --dt")


def _write_csv(output: str | None, header: list[str], columns: list) -> None:
    """One row per sample of ``columns`` (9 significant digits) to ``output`` or stdout."""
    def write(fh) -> None:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([f"{v:.9g}" for v in row])

    if output:
        with writing(output) as path, open(path, "w", newline="", encoding="utf-8") as fh:
            write(fh)
    else:
        write(sys.stdout)


def _cmd_simulate(args) -> int:
    from .description import Crane
    from .metrics import peak_swing_deg, residual_swing_deg
    from .multibody import MultibodyCrane
    from .profiles import trapezoid_profile
    _check_time_grid(args)
    if args.theta0 and not all(-180.0 <= th <= 180.0 for th in args.theta0):
        raise ValueError(f"--theta0 must be angles in [-180, 180] deg, got {args.theta0}")
    if args.servo_tau is not None and args.servo_tau < 0:
        raise ValueError(f"--servo-tau must not be negative, got {args.servo_tau}")
    if args.output:
        check_output_file(args.output)
    model = _load_model(args)
    prof = trapezoid_profile(args.accel, args.speed, args.cruise)
    if args.shaper:
        amps, times = _read_shaper(args.shaper)
        prof = prof.shaped(amps, times)
    length = _hoist_from_args(args, model)
    sim = MultibodyCrane(model, baumgarte=(args.baumgarte, args.baumgarte), servo_tau_s=args.servo_tau)
    if length is not None:
        lo, hi = sim.length_range_m()
        ends = (float(length.length_m(0.0)), float(length.length_m(length.times_s[-1])))
        if not lo <= min(ends) <= max(ends) <= hi:
            raise ValueError(f"--hoist: the hoisted length must stay within [{lo:g}, {hi:g}] m, "
                             f"got {args.hoist}")
    theta0 = tuple(args.theta0) if args.theta0 else (0.0, 0.0)
    if not isinstance(model, Crane) and any(theta0):
        raise ValueError("--theta0 needs a two-link crane description")
    try:
        res = sim.simulate_profile(prof, args.t_end, args.dt,
                                   theta0_deg=theta0 if isinstance(model, Crane) else None, length=length)
    except RuntimeError as exc:   # a blow-up of the integration: the input made it
        raise ValueError(f"simulate: {exc} (--theta0, --baumgarte, --dt or the crane)") from None
    except ValueError as exc:
        if length is not None and "hoisted length" in str(exc):
            raise ValueError(f"--hoist: {exc}") from None
        raise
    keys = ["t", "x", "v"] + sorted(k for k in res if k.startswith("theta")) + (["length_m"] if length else [])

    _write_csv(args.output, ["t_s", "x_m", "v_mps"] + keys[3:], [res[k] for k in keys])
    t_stop = prof.end_time_s
    if res["t"][-1] > t_stop:
        resid = residual_swing_deg(res, t_stop_s=t_stop)
        peak = peak_swing_deg(res, t_stop_s=t_stop)
        print("residual swing (deg): " + ", ".join(f"{v:.3f}" for v in resid)
              + "; peak during move (deg): " + ", ".join(f"{v:.3f}" for v in peak)
              + f"; max constraint violation {res['max_violation']:.2e}", file=sys.stderr)
    return 0


def _cmd_spatial(args) -> int:
    from .description import Crane
    from .profiles import trapezoid_profile
    from .spatial import SlewMove, residual_swing_3d_deg, simulate_spatial, travel_move
    _check_time_grid(args)
    if args.theta0 and not all(-80.0 <= th <= 80.0 for th in args.theta0):
        raise ValueError(f"--theta0 must be swing angles in [-80, 80] deg, got {args.theta0}")
    if args.output:
        check_output_file(args.output)
    model = _load_model(args)
    if not isinstance(model, Crane):
        raise ValueError("plant spatial needs a two-link crane description")
    slew = None
    if args.move == "slew":
        if args.slew_radius is None or not (args.slew_radius > 0 and np.isfinite(args.slew_radius)):
            raise ValueError(f"--move slew needs --slew-radius R > 0 (m), got {args.slew_radius}")
        r = float(args.slew_radius)
        # the tip's acceleration and speed as given, as a turn rate (rad/s) of the boom
        base = trapezoid_profile(args.accel / r, args.speed / r, args.cruise)
    else:
        base = trapezoid_profile(args.accel, args.speed, args.cruise)
    if args.shaper:
        amps, times = _read_shaper(args.shaper)
        base = base.shaped(amps, times)
    if args.move == "slew":
        slew, px, py = SlewMove(float(args.slew_radius), base), None, None
    else:
        px, py = travel_move(args.move, base, heading_deg=args.heading)
    length = _hoist_from_args(args, model)
    th = args.theta0 or (0.0, 0.0, 0.0, 0.0)
    t = np.arange(int(np.floor(args.t_end / args.dt + 1e-9)) + 1) * args.dt
    try:
        res = simulate_spatial(model, t, profile_x=px, profile_y=py, slew=slew, length=length,
                               theta0_deg=((th[0], th[1]), (th[2], th[3])))
    except RuntimeError as exc:
        raise ValueError(f"spatial: {exc} (--theta0, --dt or the crane)") from None
    planes = ("radial", "tangential") if slew is not None else ("x", "y")
    keys = [f"theta{i}_{p}_deg" for i in (1, 2) for p in planes] + (["length_m"] if length is not None else [])

    _write_csv(args.output, ["t_s"] + keys, [res["t"]] + [res[k] for k in keys])
    t_stop = max(p.end_time_s for p in (px, py, None if slew is None else slew.profile) if p is not None)
    if res["t"][-1] > t_stop:
        resid = residual_swing_3d_deg(res, t_stop, planes)
        print("residual swing after the move (deg): " + ", ".join(f"{k[:-4]} {v:.3f}" for k, v in resid.items()),
              file=sys.stderr)
    return 0


def _hoist_from_args(args, model):
    """The LengthProfile of ``--hoist FROM_M:TO_M`` (a trapezoidal hoist move from t = 0 at
    ``--hoist-speed`` and ``--hoist-accel``), or None."""
    from .description import Crane
    from .profiles import hoist_profile, length_profile
    if args.hoist is None:
        return None
    if not isinstance(model, Crane):
        raise ValueError("--hoist needs a two-link crane description")
    try:
        a, b = (float(v) for v in args.hoist.split(":"))
    except ValueError:
        raise ValueError(f"--hoist must be FROM_M:TO_M (hoisted lengths, m), got {args.hoist!r}") from None
    for name, v in (("--hoist-speed", args.hoist_speed), ("--hoist-accel", args.hoist_accel)):
        if not (v > 0 and np.isfinite(v)):
            raise ValueError(f"{name} must be positive, got {v}")
    if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
        raise ValueError(f"--hoist lengths must be positive, got {args.hoist!r}")
    if a == b:
        return length_profile(a)
    return hoist_profile(a, [(0.0, b - a, args.hoist_speed, args.hoist_accel)])


def _cmd_identify(args) -> int:
    from .identify import identify_modes, read_angles_csv
    if args.plot:
        check_output_file(args.plot, "--plot")
    data = read_angles_csv(args.data)
    out = {}
    for key in ("theta1_deg", "theta2_deg"):
        # lost samples (NaN, e.g. occluded frames of plant track) are left out of the fit
        est = identify_modes(data["t"], data[key], n_modes=args.n_modes, window=args.window,
                             start_s=args.start_s)
        # the modes schema of every JSON output (crane_shaper.vocab): one signal does not
        # show how the two links move together, so its mode ratios are unknown (null)
        out[key] = {"frequencies_hz": [e.freq_hz for e in est],
                    "damping_ratios": [e.damping_ratio for e in est],
                    "mode_ratios": None,
                    "amplitudes_deg": [e.amplitude for e in est],
                    "frequencies_std_hz": [e.freq_std_hz for e in est],
                    "damping_ratios_std": [e.damping_std for e in est]}
    if args.plot:
        # the spectra need uniform samples: lost ones (NaN) are bridged for the drawing only,
        # over the span where both angles were measured
        t = data["t"]
        sel = t >= (args.start_s if args.start_s is not None else -np.inf)
        both = sel & np.isfinite(data["theta1_deg"]) & np.isfinite(data["theta2_deg"])
        idx = np.flatnonzero(both)
        span = slice(idx[0], idx[-1] + 1)
        shown = {"t": t[span]}
        for key in ("theta1_deg", "theta2_deg"):
            x = data[key][span]
            ok = np.isfinite(x)
            shown[key] = np.interp(shown["t"], shown["t"][ok], x[ok])
        with writing(args.plot, "--plot"):
            plot_identified(args.plot, shown, out, args.window)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for key, est in out.items():
            # the text lines are as before issue 18 (scripts read them); the 1-sigma
            # uncertainties are in --json (frequencies_std_hz, damping_ratios_std)
            for k, (f, z, a) in enumerate(zip(est["frequencies_hz"], est["damping_ratios"],
                                              est["amplitudes_deg"])):
                print(f"{key} mode {k + 1}: {f:.4f} Hz, damping ratio {z:.4f}, amplitude {a:.3f} deg")
    return 0


def plot_identified(path: str, data: dict, estimates: dict, window: str = "hann") -> list[str]:
    """The spectra of ``plant identify --plot``: zero-padded windowed FFT of each angle
    (``plant.identify.padded_spectrum``), each identified mode marked and labelled in Hz, x
    range from the data (``spectrum_xlim_hz``). ``estimates`` is ``plant identify --json``'s
    object: per angle the modes schema (``frequencies_hz``, ...). Returns the peak labels
    drawn, per angle in order."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .identify import padded_spectrum, plot_spectrum_peaks, spectrum_xlim_hz
    fig, ax = plt.subplots(figsize=(7, 4))
    labels: list[str] = []
    peaks_all: list[float] = []
    s = None
    for key, color in (("theta1_deg", "tab:blue"), ("theta2_deg", "tab:orange")):
        s = padded_spectrum(data["t"], data[key], window)
        peaks = list(estimates[key]["frequencies_hz"])
        peaks_all += peaks
        labels += plot_spectrum_peaks(ax, s, peaks, color=color, label=f"{key} ({window} window, zero-padded)")
    record_s = float(data["t"][-1] - data["t"][0])
    ax.set_xlim(*spectrum_xlim_hz(peaks_all, s.sample_rate_hz, record_s))
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude (deg)")
    ax.set_title("identified modes (dots, in Hz)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return labels


def _cmd_maps(args) -> int:
    from .maps import write_maps
    check_output_dir(args.output)
    with writing(args.output):
        paths = write_maps(args.output)
    for p in paths:
        print(p)
    return 0


def _cmd_bands(args) -> int:
    from .description import Crane
    from .identify import amplitude_bands
    model = _load_model(args)
    if not isinstance(model, Crane):
        raise ValueError("bands needs a two-link crane description")
    from .lagrange import linear_modes
    bands = amplitude_bands(model, max_amplitude_deg=args.max_amplitude_deg)
    zetas = list(linear_modes(model).damping_ratios)
    if args.json:  # bands as everywhere: [{low_hz, high_hz, damping}], damping the mode's own
        print(json.dumps({"bands": [{"low_hz": lo, "high_hz": hi, "damping": float(z)}
                                    for (lo, hi), z in zip(bands, zetas)],
                          "max_amplitude_deg": args.max_amplitude_deg}))
    else:
        for k, (lo, hi) in enumerate(bands):
            print(f"mode {k + 1}: {lo:.4f} .. {hi:.4f} Hz")
    return 0


def _cmd_envelope(args) -> int:
    from .description import Crane
    from .envelope import MAX_GRID_LENGTHS, envelope_lengths_m, envelope_modes, plot_envelope_modes
    if not 2 <= args.lengths <= MAX_GRID_LENGTHS:
        raise ValueError(f"--lengths must be a count in [2, {MAX_GRID_LENGTHS}], got {args.lengths}")
    if args.plot:
        check_output_file(args.plot, "--plot")
    model = _load_model(args)
    if model is None:
        raise ValueError("envelope needs a crane: --crane FILE or --preset NAME (e.g. --preset bay)")
    if not isinstance(model, Crane):
        raise ValueError("envelope needs a two-link crane description")
    modes = envelope_modes(model, envelope_lengths_m(model, args.lengths))
    env = model.envelope
    if args.plot:
        dense = envelope_modes(model, envelope_lengths_m(model, PLOT_LENGTHS))
        with writing(args.plot, "--plot"):
            plot_envelope_modes(args.plot, dense, title=f"{model.name}: mode frequencies over the envelope",
                                grid=modes)
    if args.json:
        print(json.dumps({"crane": model.name, "length_min_m": env.length_min_m,
                          "length_max_m": env.length_max_m, **modes.to_dict()}, indent=2))
    else:
        print(f"{'length_m':>9}  {'load':<16} {'f1_hz':>8} {'f2_hz':>8} {'zeta1':>7} {'zeta2':>7} "
              f"{'chi1':>8} {'chi2':>8}")
        for i, length in enumerate(modes.lengths_m):
            for j, name in enumerate(modes.load_names):
                f, z, c = modes.frequencies_hz[i, j], modes.damping_ratios[i, j], modes.mode_ratios[i, j]
                print(f"{length:9.3f}  {name:<16} {f[0]:8.4f} {f[1]:8.4f} {z[0]:7.4f} {z[1]:7.4f} "
                      f"{c[0]:+8.3f} {c[1]:+8.3f}")
    return 0


def _layout_from_args(args):
    from .track import MarkerLayout
    try:
        ids = [int(v) for v in args.ids.split(",")]
    except ValueError:
        raise ValueError(f"--ids must be three marker ids, trolley,joint,payload, got {args.ids!r}") from None
    if len(ids) != 3 or len(set(ids)) != 3 or min(ids) < 0:
        raise ValueError(f"--ids must be three different marker ids >= 0, got {args.ids!r}")
    layout = MarkerLayout(args.dictionary, *ids)
    layout.aruco_dictionary()
    return layout


def _cmd_track(args) -> int:
    from .track import stop_time_s, track_video, write_tracking_csv
    if args.output:
        check_output_file(args.output)
    if args.preview_video:
        check_output_file(args.preview_video, "--preview-video")
    if args.preview:
        check_output_dir(args.preview, "--preview")
    layout = _layout_from_args(args)
    tr = track_video(args.video, layout, fps=args.fps, mirror=args.mirror, preview_dir=args.preview,
                     preview_every=args.preview_every, preview_video=args.preview_video)
    if args.output:
        with writing(args.output):
            write_tracking_csv(args.output, tr)
    elif not args.json:
        write_tracking_csv(sys.stdout, tr)
    stop = stop_time_s(tr.t_s, tr.centres_px[:, 0, 0])
    lost = {name: int(np.count_nonzero(tr.lost & bit)) for name, bit in
            (("trolley", 1), ("joint", 2), ("payload", 4))}
    summary = {"frames": tr.n_frames, "fps": tr.fps, "frame_size_px": list(tr.frame_size),
               "tracked_fraction": tr.tracked_fraction, "lost_frames": lost, "stop_s": stop,
               "output": args.output, "preview": tr.preview}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{tr.n_frames} frames at {tr.fps:g} fps: both angles in {100 * tr.tracked_fraction:.1f} %; "
              f"lost (frames without) trolley {lost['trolley']}, joint {lost['joint']}, payload {lost['payload']}"
              + ("" if stop is None else f"; the trolley stopped at {stop:.3f} s"), file=sys.stderr)
    return 0


def _cmd_residual(args) -> int:
    from .measure import load_recording, residual_percent
    if args.plot:
        check_output_file(args.plot, "--plot")
    stops = [None, None]
    if args.stop_s:
        stops = [float(v) for v in args.stop_s.split(",")]
        if len(stops) != 2 or not all(np.isfinite(stops)):
            raise ValueError(f"--stop-s must be two times in s, unshaped,shaped, got {args.stop_s!r}")
    a = load_recording(args.unshaped, fps=args.fps, mirror=args.mirror)
    b = load_recording(args.shaped, fps=args.fps, mirror=args.mirror)
    if not (np.isfinite(args.lowpass_hz) and args.lowpass_hz >= 0):
        raise ValueError(f"--lowpass-hz must be 0 (none) or a positive frequency in Hz, got {args.lowpass_hz}")
    res = residual_percent(a, b, unshaped_stop_s=stops[0], shaped_stop_s=stops[1], lowpass_hz=args.lowpass_hz,
                           level=not args.no_level)
    if args.plot:
        with writing(args.plot, "--plot"):
            plot_residual(args.plot, a, b, res)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        for k, name in enumerate(res["signals"]):
            print(f"{name}: residual {res['residual_deg']['unshaped'][k]:.3f} deg unshaped, "
                  f"{res['residual_deg']['shaped'][k]:.3f} deg shaped: {res['residual_pct'][k]:.2f} %")
    return 0


def plot_residual(path: str, unshaped, shaped, res: dict) -> None:
    """The paper's Figure 23 from two recordings: each link's angle, unshaped dashed and shaped
    solid, from each one's trolley stop, with the residual % per link."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = res["signals"]
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.6 * len(names)), sharex=True, squeeze=False)
    for k, (ax, name) in enumerate(zip(axes[:, 0], names)):
        for rec, label, style in ((unshaped, "unshaped", "--"), (shaped, "shaped", "-")):
            s = res["stop_s"][label]
            ax.plot(rec.t_s - s, rec.signals[name], style, lw=1,
                    label=f"{label} (residual {res['residual_deg'][label][k]:.2f} deg)")
        ax.axvline(0.0, color="grey", lw=0.8)
        ax.set_ylabel(name.replace("_deg", " (deg)"))
        ax.set_title(f"{name}: shaped residual {res['residual_pct'][k]:.2f} % of unshaped", fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t from the trolley's stop (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _cmd_calibrate(args) -> int:
    from crane_shaper.crane_args import crane_from_args
    from .calibrate import calibrate
    from .description import Crane
    check_output_dir(args.output)
    crane, _ = crane_from_args(args)
    if not isinstance(crane, Crane):
        raise ValueError("calibrate needs a two-link crane description")
    signals = args.signal or None
    res = calibrate(args.recording, crane, args.output, port=args.port, emulator=args.emulator,
                    tick_us=args.tick_us, n_modes=args.n_modes, start_s=args.start_s, signals=signals,
                    fps=args.fps, mirror=args.mirror, insensitivity=args.insensitivity, vtol=args.vtol,
                    compensate=not args.no_compensation)
    d = res.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        for k, m in enumerate(res.modes.modes):
            print(f"mode {k + 1}: {m.freq_hz:.4f} Hz (+- {m.freq_std_hz:.2g}), damping ratio {m.damping_ratio:.4f} "
                  f"(+- {m.damping_std:.2g}); crane model {d['checks']['model_frequencies_hz'][k]:.4f} Hz "
                  f"({d['checks']['identified_vs_model_pct'][k]:+.2f} %)")
        t = d["design"]["table"]
        print(f"design: {len(t['delays_ticks'])} taps, {t['delays_ticks'][-1] * t['tick_us'] / 1e6:.3f} s at "
              f"{t['tick_us']} us; worst V per band " + ", ".join(f"{100 * v:.2f} %" for v in t["worst_v"]))
        print("predicted residual (crane model, paper trapezoid): "
              + ", ".join(f"link {k + 1} {p:.1f} %" for k, p in enumerate(d["checks"]["predicted"]["residual_pct"])))
        if res.flash is not None:
            print(f"flashed: port {res.flash.get('port')}, sequence {res.flash.get('sequence')}")
        print(f"report: {res.files['report']}; design: {res.files['design']}")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m plant", description="Crane dynamics: modes, simulation, identification.")
    add_version_argument(p)
    sub = p.add_subparsers(dest="cmd", required=True)

    def crane_args(sp):
        sp.add_argument("crane_positional", nargs="?", metavar="CRANE",
                        help="deprecated: the same as --crane CRANE")
        add_crane_arguments(sp)

    sp = sub.add_parser("modes", help="linear natural frequencies, mode ratios, participation")
    crane_args(sp)
    add_flag(sp, "json")
    sp.set_defaults(func=_cmd_modes)

    sp = sub.add_parser("simulate", help="nonlinear multibody simulation of a trapezoid move; CSV out")
    crane_args(sp)
    sp.add_argument("--shaper", help="shaper JSON (amplitudes, times_s) to shape the profile")
    sp.add_argument("--accel", type=float, default=0.8, help="m/s^2 (default 0.8)")
    sp.add_argument("--speed", type=float, default=1.0, help="top speed m/s (default 1)")
    sp.add_argument("--cruise", type=float, default=0.25, help="cruise time s (default 0.25)")
    sp.add_argument("--t-end", type=float, default=20.0, help="s (default 20)")
    sp.add_argument("--dt", type=float, default=1 / 60, help="output interval s (default 1/60)")
    sp.add_argument("--theta0", type=float, nargs=2, metavar=("TH1", "TH2"), help="initial link angles, deg")
    sp.add_argument("--servo-tau", type=float, default=None, help="servo time constant s (default: the crane's)")
    sp.add_argument("--baumgarte", type=float, default=20.0, help="alpha = beta (default 20)")
    sp.add_argument("--hoist", metavar="FROM_M:TO_M",
                    help="hoist link 1 from FROM_M to TO_M (m) during the move, from t = 0 (a trapezoidal "
                         "hoist move; within the crane's envelope); the CSV gains length_m")
    sp.add_argument("--hoist-speed", type=float, default=HOIST_SPEED_MPS,
                    help=f"hoisting speed, m/s (default {HOIST_SPEED_MPS}: 8 m/min)")
    sp.add_argument("--hoist-accel", type=float, default=HOIST_ACCEL_MPS2,
                    help=f"hoisting acceleration, m/s^2 (default {HOIST_ACCEL_MPS2})")
    add_flag(sp, "output", help="CSV file (default stdout)")
    sp.set_defaults(func=_cmd_simulate)

    sp = sub.add_parser("spatial", help="the payload in three dimensions: a two-axis, slewing or hoisting "
                                         "move; CSV of each link's swing per plane")
    crane_args(sp)
    sp.add_argument("--move", choices=["x", "y", "diagonal", "l", "slew"], default="diagonal",
                    help="x or y alone, diagonal (both at once along --heading), l (x, then y when x has "
                         "stopped), slew (the boom tip on a circle of --slew-radius); default diagonal")
    sp.add_argument("--heading", type=float, default=45.0, help="diagonal: direction from the x axis, deg (default 45)")
    sp.add_argument("--slew-radius", type=float, default=None, help="slew: the boom tip's radius, m")
    sp.add_argument("--shaper", help="shaper JSON (amplitudes, times_s) to shape the command of every axis")
    sp.add_argument("--accel", type=float, default=0.8, help="m/s^2 (the tip's when slewing; default 0.8)")
    sp.add_argument("--speed", type=float, default=1.0, help="top speed m/s (the tip's when slewing; default 1)")
    sp.add_argument("--cruise", type=float, default=0.25, help="cruise time s (default 0.25)")
    sp.add_argument("--t-end", type=float, default=20.0, help="s (default 20)")
    sp.add_argument("--dt", type=float, default=1 / 60, help="output interval s (default 1/60)")
    sp.add_argument("--theta0", type=float, nargs=4, metavar=("TH1X", "TH1Y", "TH2X", "TH2Y"),
                    help="initial swing of each link in x and in y, deg")
    sp.add_argument("--hoist", metavar="FROM_M:TO_M", help="hoist link 1 during the move, as plant simulate")
    sp.add_argument("--hoist-speed", type=float, default=HOIST_SPEED_MPS, help="hoisting speed, m/s")
    sp.add_argument("--hoist-accel", type=float, default=HOIST_ACCEL_MPS2, help="hoisting acceleration, m/s^2")
    add_flag(sp, "output", help="CSV file (default stdout)")
    sp.set_defaults(func=_cmd_spatial)

    sp = sub.add_parser("identify", help="modes and damping from a CSV of t, theta1, theta2")
    sp.add_argument("data", help="CSV with columns t (s), theta1_deg, theta2_deg "
                                 "(python -m plant simulate writes one)")
    add_flag(sp, "n_modes", default=2, aliases=("--modes",),
             help="how many modes to identify in each signal, a count (default 2)")
    sp.add_argument("--window", choices=["hann", "rect"], default="hann",
                    help="window before the FFT (default hann)")
    sp.add_argument("--plot", help="write a PNG of the spectra (the paper's Figs. 9-10)")
    sp.add_argument("--start-s", type=float, default=None,
                    help="identify from this time on, s (a recorded move: when the trolley stops)")
    add_flag(sp, "json")
    sp.set_defaults(func=_cmd_identify)

    sp = sub.add_parser("maps", help="Figs. 9-12, 14, 15 and Tables 2-3 as PNG and CSV")
    add_flag(sp, "output", required=True, help="output directory")
    sp.set_defaults(func=_cmd_maps)

    sp = sub.add_parser("bands", help="the frequency band each mode sweeps up to a swing amplitude")
    crane_args(sp)
    add_flag(sp, "max_amplitude_deg", default=40.0,
             help="the largest swing angle the bands cover (deg, default 40)")
    add_flag(sp, "json")
    sp.set_defaults(func=_cmd_bands)

    sp = sub.add_parser("envelope", help="modes on a grid of hoisted length x load (the crane's [envelope])")
    add_crane_arguments(sp, default_preset=None)
    sp.add_argument("--lengths", type=int, default=10,
                    help="how many hoisted lengths, evenly spaced over the envelope's range, ends included "
                         "(a count, 2 .. 10000; default 10)")
    sp.add_argument("--plot", help="write a PNG of the mode frequencies vs hoisted length, one line per "
                                   "load and mode")
    add_flag(sp, "json")
    sp.set_defaults(func=_cmd_envelope)

    def recording_args(sp):
        sp.add_argument("--fps", type=float, default=None,
                        help="a video's frame rate, Hz (default: the file's own)")
        sp.add_argument("--mirror", action="store_true",
                        help="a video filmed from the other side: the trolley runs right to left")

    sp = sub.add_parser("track", help="the link angles from a video of the printed ArUco markers; CSV out")
    sp.add_argument("video", help="the video file (.mp4, .avi, .mov, ...), camera perpendicular to the swing")
    add_flag(sp, "output", help="CSV file (default stdout): t_s, theta1_deg, theta2_deg, lost, marker pixels")
    sp.add_argument("--preview", metavar="DIR", help="write every --preview-every-th frame annotated as PNG here")
    sp.add_argument("--preview-every", type=int, default=30, help="frames between preview PNGs (default 30)")
    sp.add_argument("--preview-video", metavar="FILE", help="write the whole annotated video (MJPG .avi)")
    sp.add_argument("--dictionary", default="DICT_4X4_50", help="the cv2.aruco dictionary (default DICT_4X4_50)")
    sp.add_argument("--ids", default="0,1,2", help="marker ids trolley,joint,payload (default 0,1,2)")
    recording_args(sp)
    add_flag(sp, "json", help="print a summary object (frames, lost frames per marker, the stop) on stdout")
    sp.set_defaults(func=_cmd_track)

    sp = sub.add_parser("residual", help="the paper's residual vibration (Fig. 23) from an unshaped and a "
                                         "shaped recording, %% per link")
    sp.add_argument("unshaped", help="recording of the unshaped move: a video or a CSV (plant track's)")
    sp.add_argument("shaped", help="recording of the shaped move, the same kind")
    sp.add_argument("--stop-s", help="the trolley's stop in each, s, unshaped,shaped (default: tracked)")
    sp.add_argument("--plot", help="write a PNG of both recordings' angles from their stops")
    sp.add_argument("--no-level", action="store_true",
                    help="take the angles from the image's vertical, not about each swing's centre after the "
                         "stop (which a camera turned by a degree moves by a degree)")
    sp.add_argument("--lowpass-hz", type=float, default=RESIDUAL_LOWPASS_HZ,
                    help="low-pass the angles at this frequency (Hz; above the crane's highest mode) before "
                         f"taking the peak, so frame noise does not add to it (default {RESIDUAL_LOWPASS_HZ:g}; 0: none)")
    recording_args(sp)
    add_flag(sp, "json")
    sp.set_defaults(func=_cmd_residual)

    sp = sub.add_parser("calibrate", help="one command: a recording in, modes out, a design for the board's "
                                          "tick, checks, plots, and with --port the table flashed")
    sp.add_argument("recording", help="a video of the markers, or a CSV of angles (t_s, theta1_deg, "
                                      "theta2_deg) or of a hook IMU (t_s, ax_mps2[, ay_mps2])")
    add_crane_arguments(sp)
    add_flag(sp, "output", required=True, help="folder for design.json, modes.json, the plots and report.md")
    sp.add_argument("--port", help="flash the design: a serial port, or 'emulated' (host.design_and_flash)")
    sp.add_argument("--emulator", choices=["qemu", "native"], default="qemu",
                    help="with --port emulated: the QEMU mps2-an385 board (default) or the native board")
    add_flag(sp, "tick_us", default=None, help="design for this tick (us; default wire.json's tick_us)")
    add_flag(sp, "n_modes", default=2, help="how many modes to identify, a count (default 2)")
    sp.add_argument("--start-s", type=float, default=None,
                    help="the free swing starts here, s (default: where the tracked trolley stops, else 0)")
    sp.add_argument("--signal", action="append", metavar="COLUMN",
                    help="use only this CSV column (repeat): e.g. theta2_deg alone, or ax_mps2")
    # the design defaults are host.design's (every tool the same, docs/cli.md); host is not
    # imported here: every plant command would pay for it
    from crane_shaper.vocab import DEFAULT_INSENSITIVITY
    add_flag(sp, "insensitivity", type=float, default=None,
             help=f"band width I around each identified mode (default {DEFAULT_INSENSITIVITY:g}, the project's)")
    add_flag(sp, "vtol", default=None,
             help="tolerated residual vibration, a fraction (0.05 = 5 %%; default: the project's, "
                  "host.design.DEFAULT_VTOL, docs/cli.md)")
    sp.add_argument("--no-compensation", action="store_true",
                    help="with a crane file whose [actuator] is not ideal: leave the output stage "
                         "uncompensated (default: the table compensates it; host.design_and_flash --actuator)")
    recording_args(sp)
    add_flag(sp, "json")
    sp.set_defaults(func=_cmd_calibrate)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (2 for bad input, with the reason on stderr)."""
    from .track import TrackingFailed
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except TrackingFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_NOT_TRACKED
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:          # the calibrate workflow's flash step
        from .calibrate import FlashFailed
        if isinstance(exc, FlashFailed):
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_FLASH_FAILED
        raise
