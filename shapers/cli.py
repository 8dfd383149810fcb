"""Command line: ``python -m shapers design|check|plot|paper ...``.

Exit codes: 0 ok, 1 a ``check --vtol`` limit exceeded, 2 bad input (ValueError,
message names the parameter), 3 infeasible spec (prints the best achievable V),
4 other design failure (e.g. ``ei``/``ei2``/``ei3`` beyond their damping range:
at Vtol 5 % z <= 0.693 / 0.450 / 0.320, see :mod:`shapers.closed`).
The codes are the ``EXIT_*`` constants below.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from crane_shaper import add_version_argument
from crane_shaper.vocab import DEFAULT_INSENSITIVITY, add_flag
from crane_shaper.crane_args import add_crane_arguments
from crane_shaper.outputs import check_output_file, writing

from . import closed
from .closed import EI_MAX_DAMPING
from .core import Band, InfeasibleSpecError, Shaper, ShaperError, bands_from_modes, worst_vibration
from .multimode import convolve, design_direct
from .quantize import quantize
from .si import si

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_DESIGN_FAILED = 4

def _wire_ticks_us() -> tuple[int, int, int]:
    """The device's default tick and the accepted tick range (us), read from wire.json (the one
    place they are defined: ``tick.default_period_us``, ``info_ranges.tick_us``)."""
    from crane_shaper.paths import wire_spec_path
    with open(wire_spec_path(), encoding="utf-8") as fh:
        spec = json.load(fh)
    lo, hi = spec["info_ranges"]["tick_us"]
    return int(spec["tick"]["default_period_us"]), int(lo), int(hi)


_DEFAULT_TICK_US, _TICK_MIN_US, _TICK_MAX_US = _wire_ticks_us()


def _check_tick_us(flag: str, tick_us: int) -> None:
    if not _TICK_MIN_US <= tick_us <= _TICK_MAX_US:
        raise ValueError(f"{flag} must be in [{_TICK_MIN_US}, {_TICK_MAX_US}] us (a device's tick, "
                         f"wire.json info_ranges), got {tick_us}")

KINDS = ("zv", "zvd", "zvdd", "zvdn", "mzv", "ei", "ei2", "ei3", "si", "convolve", "direct")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse errors are bad input too: exit 2
        self.print_usage(sys.stderr)
        raise ValueError(message)


def _floats(text: str, name: str) -> list[float]:
    try:
        vals = [float(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{name} must be a comma-separated list of numbers, got {text!r}") from None
    if not vals:
        raise ValueError(f"{name} must not be empty")
    return vals


def _need(args: argparse.Namespace, name: str) -> float:
    v = getattr(args, name)
    if v is None:
        raise ValueError(f"--{name.replace('_', '-')} is required for design {args.kind}")
    return v


def _crane_bands(args: argparse.Namespace, damp: list[float]) -> list[Band]:
    """``--crane FILE``/``--preset NAME``: the crane's amplitude bands widened by I, the design
    of ``host.design.bands_for_crane`` with its defaults. Imported here, at the command, so
    that the shapers library never imports plant or host (they build on shapers)."""
    from crane_shaper.crane_args import crane_from_args
    from host.design import DEFAULT_INSENSITIVITY, DEFAULT_MAX_AMPLITUDE_DEG, bands_for_crane

    if args.band or args.modes:
        raise ValueError("give one of --modes, --band or --crane/--preset")
    crane, _ = crane_from_args(args)
    ins = float(args.insensitivity) if args.insensitivity is not None else DEFAULT_INSENSITIVITY
    amp = args.max_amplitude_deg if args.max_amplitude_deg is not None else DEFAULT_MAX_AMPLITUDE_DEG
    ranges, _ = bands_for_crane(crane, ins, amp)
    if len(damp) not in (1, len(ranges)):
        raise ValueError("--damping must be one value or one per mode")
    zs = damp * len(ranges) if len(damp) == 1 else damp
    return [Band(lo, hi, z) for (lo, hi), z in zip(ranges, zs)]


def _bands(args: argparse.Namespace) -> list[Band]:
    damp = _floats(args.damping, "--damping") if args.damping is not None else [0.0]
    if getattr(args, "crane", None) or getattr(args, "preset", None):
        return _crane_bands(args, damp)
    if args.band:
        if args.modes:
            raise ValueError("give either --modes or --band, not both")
        if len(damp) not in (1, len(args.band)):
            raise ValueError("--damping must be one value or one per --band")
        zs = damp * len(args.band) if len(damp) == 1 else damp
        return [Band.parse(b, z) for b, z in zip(args.band, zs)]
    if not args.modes:
        raise ValueError("--modes F1,F2,... (Hz) or --band LOW:HIGH is required")
    modes = _floats(args.modes, "--modes")
    ins = _floats(args.insensitivity, "--insensitivity") if args.insensitivity is not None else [DEFAULT_INSENSITIVITY]
    if len(damp) not in (1, len(modes)):
        raise ValueError("--damping must be one value or one per mode")
    if len(ins) not in (1, len(modes)):
        raise ValueError("--insensitivity must be one value or one per mode")
    return bands_from_modes(modes, ins if len(ins) > 1 else ins[0], damp if len(damp) > 1 else damp[0])


def _design(args: argparse.Namespace) -> Shaper:
    k = args.kind
    vtol = args.vtol if args.vtol is not None else 0.05
    if k in ("zv", "zvd", "zvdd", "zvdn", "mzv", "ei", "ei2", "ei3", "si"):
        f = _need(args, "freq")
        z = float(args.damping) if args.damping is not None else 0.0
        ins = float(args.insensitivity) if args.insensitivity is not None else None
        if k == "zvdn":
            return closed.zvdn(f, z, args.derivatives, insensitivity=ins)
        if k in ("zv", "zvd", "zvdd", "mzv"):
            return getattr(closed, k)(f, z, insensitivity=ins)
        if k in ("ei", "ei2", "ei3"):
            return getattr(closed, k)(f, z, vtol, insensitivity=ins)
        return si(f, z, ins if ins is not None else DEFAULT_INSENSITIVITY, vtol, seed=args.seed)
    bands = _bands(args)
    if k == "convolve":
        factor = args.factor
        if factor not in ("zv", "zvd", "zvdd", "mzv", "ei", "ei2", "ei3", "si"):
            raise ValueError(f"--factor must be a single-mode kind, got {factor!r}")
        parts = []
        for b in bands:
            if factor == "si":
                parts.append(si(b.center_hz, b.damping, b.insensitivity, vtol, seed=args.seed))
            elif factor.startswith("ei"):
                parts.append(getattr(closed, factor)(b.center_hz, b.damping, vtol, insensitivity=b.insensitivity))
            else:
                parts.append(getattr(closed, factor)(b.center_hz, b.damping, insensitivity=b.insensitivity))
        return convolve(*parts, bands=bands)
    if (args.impulses is None) == (args.tick_us is None):
        raise ValueError("design direct needs exactly one of --impulses N or --tick-us US")
    if args.tick_us is not None:
        _check_tick_us("--tick-us", args.tick_us)
    return design_direct(bands, vtol=vtol, n_impulses=args.impulses,
                         sample_time_s=None if args.tick_us is None else args.tick_us * 1e-6,
                         max_taps=args.max_taps, seed=args.seed)


def _infeasible_text(e: InfeasibleSpecError) -> str:
    text = f"infeasible: {e}"
    if "best worst-case V" not in text:
        text += f" (best worst-case V {100 * e.best_v:.2f} %)"
    return text


def _print_shaper(sh: Shaper, out=None) -> None:
    out = sys.stdout if out is None else out
    print(f"{sh.kind}: {sh.n_impulses} impulses, duration {sh.duration_s:.6f} s", file=out)
    print("    i   time_s        amplitude", file=out)
    for i, (t, a) in enumerate(zip(sh.times_s, sh.amplitudes)):
        print(f"  {i:3d}   {t:.6f}    {a:.8f}", file=out)
    for b, v in zip(sh.bands, sh.worst_v):
        print(f"  worst V over {b}: {100 * v:.3f} %", file=out)


def _quant_dict(sh: Shaper, tick_us: int, q_bits: int) -> dict:
    _check_tick_us("--quantize-tick-us", tick_us)
    q = quantize(sh, tick_us * 1e-6, q_bits)
    qs = q.as_shaper()
    d = q.to_dict()
    d.pop("sample_time_s", None)
    d["tick_us"] = int(tick_us)
    d["worst_v"] = list(qs.worst_v)
    d["worst_v_percent"] = [100 * v for v in qs.worst_v]
    return d


def cmd_design(args: argparse.Namespace) -> int:
    if args.output:
        check_output_file(args.output)
    try:
        sh = _design(args)
    except InfeasibleSpecError as e:
        if args.json:
            d = {"infeasible": True, "message": str(e), "best_v": e.best_v, "best_v_percent": 100 * e.best_v}
            if e.best_shaper is not None:
                d["best_shaper"] = e.best_shaper.to_dict()
            print(json.dumps(d))
        print(_infeasible_text(e), file=sys.stderr)
        return EXIT_INFEASIBLE
    d = sh.to_dict()
    if args.quantize:
        d["quantized"] = _quant_dict(sh, args.quantize_tick_us, args.q_bits)
    if args.output:
        with writing(args.output) as path, open(path, "w", encoding="utf-8") as fh:
            json.dump(d, fh, indent=1)
    if args.json:
        print(json.dumps(d))
    else:
        _print_shaper(sh)
        if args.quantize:
            q = d["quantized"]
            print(f"  quantized (Q{q['q_bits']}, {q['tick_us']} us ticks): delays {q['delays_ticks']}, "
                  f"gains {q['gains_q']}; worst V " + ", ".join(f"{v:.3f} %" for v in q["worst_v_percent"]))
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    try:
        with open(args.shaper) as fh:
            sh = Shaper.from_json(fh.read())
    except OSError as e:
        raise ValueError(f"SHAPER file cannot be read: {e}") from None
    if args.band:
        damp = _floats(args.damping, "--damping") if args.damping is not None else [0.0]
        if len(damp) not in (1, len(args.band)):
            raise ValueError("--damping must be one value or one per --band")
        zs = damp * len(args.band) if len(damp) == 1 else damp
        bands = [Band.parse(b, z) for b, z in zip(args.band, zs)]
    elif sh.bands:
        if args.damping is not None:
            raise ValueError("--damping goes with --band; the bands stored in the file carry their own damping")
        bands = list(sh.bands)
    else:
        raise ValueError(f"{args.shaper} stores no bands: give --band LOW:HIGH (repeat for several bands)")
    worst = [worst_vibration(sh, b, n=args.points) for b in bands]
    ok = args.vtol is None or all(v <= args.vtol for v in worst)
    if args.json:
        print(json.dumps({"kind": sh.kind, "duration_s": sh.duration_s, "n_impulses": sh.n_impulses,
                          "bands": [b.to_dict() for b in bands], "worst_v": worst,
                          "worst_v_percent": [100 * v for v in worst], "ok": ok}))
    else:
        print(f"{sh.kind}: {sh.n_impulses} impulses, duration {sh.duration_s:.6f} s")
        for b, v in zip(bands, worst):
            print(f"  worst V over {b}: {100 * v:.3f} %")
        if args.vtol is not None:
            print("  meets" if ok else "  FAILS", f"V <= {100 * args.vtol:g} %")
    return EXIT_OK if ok else EXIT_CHECK_FAILED


def cmd_plot(args: argparse.Namespace) -> int:
    from . import plotting
    check_output_file(args.output)
    shapers = []
    for p in args.shapers:
        try:
            with open(p) as fh:
                shapers.append(Shaper.from_json(fh.read()))
        except OSError as e:
            raise ValueError(f"SHAPER file cannot be read: {e}") from None
    if args.band:
        bands = [Band.parse(b) for b in args.band]
    else:  # the bands the shapers were designed for, each once
        bands = list(dict.fromkeys(b for sh in shapers for b in sh.bands))
    with writing(args.output):
        plotting.plot_command(args.output, shapers=shapers, figure=args.figure, bands=bands, vtol=args.vtol,
                              fmin_hz=args.fmin, fmax_hz=args.fmax, surface=args.surface)
    print(f"wrote {args.output}")
    return EXIT_OK


def cmd_paper(args: argparse.Namespace) -> int:
    from . import paper
    report = paper.audit()
    if args.json:
        print(json.dumps(report))
    else:
        print(paper.format_report(report))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m shapers", description="Input-shaper design toolkit. Frequencies in Hz, times in s; "
                "the vibration V is a fraction in options and JSON (--vtol 0.05, worst_v) and in % "
                "in text output and worst_v_percent.",
                epilog=f"exit codes: {EXIT_OK} ok, {EXIT_CHECK_FAILED} check --vtol exceeded, "
                       f"{EXIT_BAD_INPUT} bad input, {EXIT_INFEASIBLE} infeasible spec (prints the best "
                       f"worst-case V), {EXIT_DESIGN_FAILED} other design failure (e.g. ei/ei2/ei3 "
                       f"beyond their damping range)")
    add_version_argument(p)
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    d = sub.add_parser("design", help="design a shaper")
    d.add_argument("kind", choices=KINDS)
    d.add_argument("--freq", type=float, help="mode frequency (Hz), single-mode kinds")
    d.add_argument("--damping", help="damping ratio in [0, 1) (one, or one per mode/band for direct); "
                   "ei/ei2/ei3 exist only up to z = " + " / ".join(f"{EI_MAX_DAMPING[k]:.3f}" for k in
                                                                    ("ei", "ei2", "ei3"))
                   + " at --vtol 0.05 (beyond: exit 4, use si)")
    add_flag(d, "vtol", help="tolerable residual vibration, a fraction (0.05 = 5 %%; default 0.05)")
    add_flag(d, "insensitivity", help="I: band [(1-I/2)f, (1+I/2)f] (one, or one per mode; "
             f"default {DEFAULT_INSENSITIVITY:g} for direct/convolve/si, none for the other kinds)")
    d.add_argument("--derivatives", type=int, default=3, help="zvdn: number of derivative constraints")
    add_flag(d, "modes", help="direct/convolve: mode frequencies F1,F2,... (Hz)")
    d.add_argument("--band", action="append", help="direct/convolve: band LOW:HIGH (Hz), repeat")
    add_crane_arguments(d, default_preset=None,
                        what="direct/convolve: design for this crane's amplitude bands (instead of --modes/--band)")
    d.add_argument("--max-amplitude-deg", type=float, default=None,
                   help="with --crane/--preset: the largest swing the bands cover, deg (default 25, "
                        "host.design's design default)")
    d.add_argument("--factor", default="ei", help="convolve: single-mode kind per mode (default ei)")
    d.add_argument("--impulses", type=int, help="direct: continuous design with N impulses")
    add_flag(d, "tick_us", help="direct: grid design on this device tick (us, e.g. 5000)")
    d.add_argument("--max-taps", type=int, help="direct grid: at most K nonzero taps")
    d.add_argument("--seed", type=int, default=0, help="multi-start seed")
    d.add_argument("--quantize", action="store_true", help="also quantize (ticks, Q gains)")
    add_flag(d, "quantize_tick_us", default=_DEFAULT_TICK_US,
             help=f"device tick for --quantize (us, default {_DEFAULT_TICK_US}: wire.json's)")
    d.add_argument("--q-bits", type=int, default=15, help="fractional bits for --quantize (15 or 31)")
    add_flag(d, "json")
    add_flag(d, "output", help="also write the JSON to this file")
    d.set_defaults(func=cmd_design)

    c = sub.add_parser("check", help="worst V of a shaper JSON over bands")
    c.add_argument("shaper", help="shaper JSON file (python -m shapers design ... -o FILE)")
    c.add_argument("--band", action="append",
                   help="LOW:HIGH (Hz), repeat (default: the bands stored in the file)")
    c.add_argument("--damping", help="damping ratio with --band (one, or one per band)")
    add_flag(c, "vtol", help="exit 1 when any band's worst V exceeds this fraction (0.05 = 5 %%)")
    c.add_argument("--points", type=int, default=20001, help="frequencies per band")
    add_flag(c, "json")
    c.set_defaults(func=cmd_check)

    pl = sub.add_parser("plot", help="sensitivity curves / 3-D surface to a PNG")
    pl.add_argument("shapers", nargs="*", help="shaper JSON files (default: the figure's own set)")
    pl.add_argument("--figure", choices=("3", "19", "20", "21", "22", "spec"), default=None,
                    help="a figure like the paper's (3, 19, 20, 21, 22) or 'spec' (the 1.17/3.75 Hz designs)")
    pl.add_argument("--band", action="append",
                    help="shade this band LOW:HIGH (Hz), repeat (default: the shapers' stored bands)")
    add_flag(pl, "vtol", default=0.05, help="draw this tolerance, a fraction (0.05 = 5 %%; default 0.05)")
    pl.add_argument("--fmin", type=float, help="lowest frequency (Hz)")
    pl.add_argument("--fmax", type=float, help="highest frequency (Hz)")
    pl.add_argument("--surface", action="store_true", help="3-D surface over (f, z) of the first shaper")
    add_flag(pl, "output", required=True, help="PNG file")
    pl.set_defaults(func=cmd_plot)

    pa = sub.add_parser("paper", help="audit of the paper's shapers (eqs 56-67)")
    add_flag(pa, "json")
    pa.set_defaults(func=cmd_paper)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except InfeasibleSpecError as e:
        print(_infeasible_text(e), file=sys.stderr)
        return EXIT_INFEASIBLE
    except ShaperError as e:
        print(f"design failed: {e}", file=sys.stderr)
        return EXIT_DESIGN_FAILED
