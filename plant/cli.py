"""Command line: ``python -m plant {modes,simulate,spatial,identify,maps,bands,envelope}``.

Exit codes: 0 ok, 2 bad input (the message names the item), 1 unexpected failure.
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

__all__ = ["main"]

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
    from .identify import identify_signal, read_angles_csv, spectrum
    if args.plot:
        check_output_file(args.plot, "--plot")
    data = read_angles_csv(args.data)
    out = {}
    for key in ("theta1_deg", "theta2_deg"):
        est = identify_signal(data["t"], data[key], n_modes=args.n_modes, window=args.window)
        # the modes schema of every JSON output (crane_shaper.vocab): one signal does not
        # show how the two links move together, so its mode ratios are unknown (null)
        out[key] = {"frequencies_hz": [e.freq_hz for e in est],
                    "damping_ratios": [e.damping_ratio for e in est],
                    "mode_ratios": None,
                    "amplitudes_deg": [e.amplitude for e in est]}
    if args.plot:
        with writing(args.plot, "--plot"):
            plot_identified(args.plot, data, out, args.window)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for key, est in out.items():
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
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (2 for bad input, with the reason on stderr)."""
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
