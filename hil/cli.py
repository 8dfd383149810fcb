"""Command line of the HIL: ``python -m hil run|suite|timing|axes|design``.

``python -m hil run SCENARIO [--crane FILE | --preset NAME] [--shaper FILE.json] [--paper] [--json] [-o DIR]``
    One scenario (name in hil/scenarios/ or a TOML path): the unshaped run,
    the project's shaper (or FILE.json, a ``Shaper.to_json`` file), optionally
    the paper's convolved ZVD(1.1 Hz)*ZVD(2.4 Hz) (``--paper``); writes one
    CSV per run, ``metrics.json`` and ``SCENARIO.png`` into DIR (default
    ``hil-out/SCENARIO``). ``--json`` prints the metrics (per link
    ``residual_deg`` and ``residual_pct`` of the unshaped run, ...) as JSON.
``python -m hil suite [-o DIR] [--json] [--paper]``
    Every scenario; a summary table with each target and PASS/FAIL. Exit 1 if
    a target is missed.
``python -m hil timing [ELF] [--json]``
    The tick ISR's instructions and estimated cycles per state under Unicorn,
    against the 480,000-cycle budget and a dense FIR (:mod:`hil.timing`).
    Without ELF: the build-lpc1768 tree's (built if missing).
``python -m hil axes [--move diagonal|l|hoist-travel|slew] [--radius M] [--json]``
    The firmware's three axes (bridge, trolley, hoist unshaped) driving the payload in three
    dimensions, shaped against unshaped (:mod:`hil.axes`): the residual swing of each link in
    each direction, in % of the unshaped run; exit 1 above 5 % (default: every move). ``slew``:
    the hydraulic crane's boom (radius M, default 3 m) driven by axis 0; its tangential residual
    is held to 5 %, the radial reported, beside the paper's 10 % / 7 %.
``python -m hil campaign SPEC.toml [-o DIR] [--scheduler tcp://HOST:8786] [--workers N] [--report-only] [--replay I] [--json]``
    Thousands of firmware-in-the-loop runs over the crane's envelope and faults
    (:mod:`hil.campaign`) on Dask: one Parquet file per chunk in DIR (default
    ``campaign-out/NAME``; a stopped campaign resumes), then the report (share of runs
    within 5 %, the worst runs with their replay commands, ``campaign.png``).
    ``--replay I`` reruns run I alone and prints its row. Exit 1 below the spec's
    ``min_fraction``; 130 on Ctrl-C (the finished chunks stay; the same command resumes).
``python -m hil design [-o DIR]``
    Re-design and store the project's shapers of every scenario's crane (default: the
    user cache; ``-o hil/designs`` refreshes the committed reference designs).

The native firmware library is built on first use (cmake); the LPC1768 image of
``timing`` too (the ARM toolchain).

Exit codes: 0 ok, 1 a target missed, 2 bad input (ValueError), 3 infeasible spec,
4 a tool is missing or the firmware cannot be built (one line with the fix), 130 a campaign
interrupted (Ctrl-C; it resumes).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from crane_shaper.outputs import check_output_dir, writing

EXIT_TARGET_MISSED = 1
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_UNAVAILABLE = 4
#: A campaign stopped by Ctrl-C (the shell's 128 + SIGINT): its finished chunks are on disk.
EXIT_INTERRUPTED = 130


def paper_design():
    """The paper's convolved ZVD-ZVD shaper (its eq. 58 is the convolution of the ZVD
    shapers of eqs. 56-57 at 1.1 and 2.4 Hz), computed here from the closed forms."""
    from shapers import convolve, quantize, zvd

    from hil.scenarios import TICK_S
    from host.design import design_of

    sh = convolve(zvd(1.1), zvd(2.4))
    return design_of(sh, quantize(sh, TICK_S, 15, improve=False), source="paper eq. 58",
                     label="paper ZVD(1.1)*ZVD(2.4)")


def _metrics_json(res) -> dict:
    from host.design import design_dict

    def one(run):
        # the run-metrics object of every JSON output (crane_shaper.vocab "run"): per-link
        # lists [link 1, link 2] under the same keys as the main job's summary
        return {"label": run.label, **run.metrics.to_dict(), "counters": run.counters}

    d = res.design
    doc = {"scenario": res.scenario.name, "description": res.scenario.description,
           # the design in the one key set of every JSON output (crane_shaper.vocab): bands
           # [{low_hz, high_hz, damping}], shaper (Shaper.to_dict), table (delays_ticks, gains_q,
           # q_bits, tick_us)
           "design": design_dict(d),
           "qualify_ms": res.scenario.firmware.qualify_ticks * d.tick_us / 1e3,
           "unshaped": one(res.unshaped),
           "unshaped_gated": one(res.unshaped_gated) if res.unshaped_gated is not None else None,
           "shaped": one(res.shaped),
           "extra": [one(r) for r in res.extra],
           "normal_stop": one(res.normal_stop) if res.normal_stop is not None else None,
           "checks": res.checks, "passed": res.passed}
    # The headline figures of the shaped run at the top level (per-link lists).
    doc.update({k: doc["shaped"][k] for k in ("travel_m", "peak_deg", "residual_deg", "residual_pct",
                                                "delay_end_s")})
    return doc


def _clean(o):
    if isinstance(o, float) and (math.isnan(o) or math.isinf(o)):
        return None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    return o


def _write_outputs(res, outdir: Path) -> dict:
    from crane_shaper.outputs import check_output_dir, writing
    from hil.plots import plot_scenario

    check_output_dir(outdir)
    doc = _clean(_metrics_json(res))
    with writing(outdir):
        res.unshaped.write_csv(outdir / "unshaped.csv")
        res.shaped.write_csv(outdir / "shaped.csv")
        for i, r in enumerate(res.extra):
            r.write_csv(outdir / f"extra{i + 1}.csv")
        if res.normal_stop is not None:
            res.normal_stop.write_csv(outdir / "normal_stop.csv")
        (outdir / "metrics.json").write_text(json.dumps(doc, indent=1) + "\n")
        plot_scenario(res, outdir / f"{res.scenario.name}.png")
    return doc


def _num(value: float, width: int, decimals: int) -> str:
    """``value`` right-aligned in ``width`` columns, '-' where it is undefined (NaN)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return f"{'-':>{width}s}"
    return f"{value:{width}.{decimals}f}"


def _summary_line(res) -> str:
    m = res.shaped.metrics
    pct = m.residual_pct or (math.nan, math.nan)
    checks = ", ".join(f"{k} {v['value']:.3g}<={v['limit']:.3g} {'ok' if v['ok'] else 'MISSED'}"
                       for k, v in res.checks.items())
    g = (res.unshaped_gated or res.unshaped).metrics.residual_deg
    return (f"{res.scenario.name:16s} {res.unshaped.metrics.residual_deg[0]:6.2f} "
            f"{res.unshaped.metrics.residual_deg[1]:6.2f} {g[0]:6.2f} {g[1]:6.2f} {m.residual_deg[0]:6.2f} "
            f"{m.residual_deg[1]:6.2f} {_num(pct[0], 6, 2)} {_num(pct[1], 6, 2)} {m.peak_deg[0]:6.2f} "
            f"{m.peak_deg[1]:6.2f} {m.travel_m:7.3f} {_num(m.delay_end_s, 6, 3)}  "
            f"{'PASS' if res.passed else 'FAIL'}  {checks}")


SUMMARY_HEADER = (f"{'scenario':16s} {'unsh1':>6s} {'unsh2':>6s} {'gate1':>6s} {'gate2':>6s} {'res1':>6s} {'res2':>6s} "
                  f"{'%1':>6s} {'%2':>6s} {'peak1':>6s} {'peak2':>6s} {'travel':>7s} "
                  f"{'delay':>6s}  result  (deg, %, m, s)")


def cmd_run(args) -> int:
    from hil.closed_loop import run_scenario
    from hil.design import design_from_json
    from hil.scenarios import load_scenario

    sc = load_scenario(args.scenario)
    if args.crane or args.preset:
        from dataclasses import replace

        from crane_shaper.crane_args import load_crane_source

        load_crane_source(args.crane, args.preset, default_preset=None)   # a bad crane: one line
        crane_file = Path(args.crane) if args.crane and Path(args.crane).is_file() else None
        crane = replace(sc.crane, file=crane_file,
                        preset=args.preset or (args.crane if crane_file is None else sc.crane.preset))
        sc = sc.with_changes(crane=crane)
    design = design_from_json(args.shaper) if args.shaper else None
    extra = [paper_design()] if args.paper else []
    outdir = Path(args.output) if args.output else Path("hil-out") / sc.name
    check_output_dir(outdir)   # before the run: an unwritable folder fails at once
    try:
        res = run_scenario(sc, design=design, extra=extra)
    except RuntimeError as exc:
        if "refused" not in str(exc):
            raise
        raise ValueError(f"the firmware refused the table for {sc.crane.label}: {exc} (a shaper "
                         "longer than the firmware's input ring; see docs/crane-file.md)") from None
    doc = _write_outputs(res, outdir)
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        print(SUMMARY_HEADER)
        print(_summary_line(res))
        print(f"outputs in {outdir}/")
    return 0 if res.passed else EXIT_TARGET_MISSED


def cmd_suite(args) -> int:
    from hil.closed_loop import run_scenario
    from hil.scenarios import load_scenario, scenario_names

    root = check_output_dir(Path(args.output) if args.output else Path("hil-out"))
    lines, docs, ok = [], {}, True
    if not args.json:
        print(SUMMARY_HEADER, flush=True)
    extra = [paper_design()] if args.paper else []
    for name in scenario_names():
        res = run_scenario(load_scenario(name), extra=extra)
        docs[name] = _write_outputs(res, root / name)
        ok &= res.passed
        line = _summary_line(res)
        lines.append(line)
        if not args.json:
            print(line, flush=True)
    if args.json:
        print(json.dumps({"passed": ok, "scenarios": docs}, indent=1))
    else:
        print(f"\n{'all targets met' if ok else 'some targets MISSED'}; outputs in {root}/")
    with writing(root / "summary.txt") as path:
        path.write_text(SUMMARY_HEADER + "\n" + "\n".join(lines) + "\n")
    return 0 if ok else EXIT_TARGET_MISSED


def cmd_timing(args) -> int:
    from hil.closed_loop import nominal_crane
    from hil.design import design_for_crane, table_bytes
    from hil.scenarios import load_scenario
    from hil.timing import ensure_lpc1768_elf, format_report, timing_report

    elf = Path(args.elf) if args.elf else ensure_lpc1768_elf()
    if not elf.is_file():
        raise ValueError(f"ELF: no such file {elf}")
    project = None
    if not args.synthetic_16:
        sc = load_scenario("paper-trapezoid")
        project = table_bytes(design_for_crane(nominal_crane(sc), sc.shaper), sc.firmware)
    one_axis = ensure_lpc1768_elf(axes=1) if not args.elf else None   # for the several-axes bound
    rep = timing_report(elf, project_table=project, one_axis_elf=one_axis)
    if args.json:
        print(json.dumps(rep, indent=1))
    else:
        print(format_report(rep))
    return 0


def cmd_boot(args) -> int:
    from hil.lpc1768_sim import SimConfig, boot_run, describe
    from hil.timing import ensure_lpc1768_elf

    elf = Path(args.elf) if args.elf else ensure_lpc1768_elf()
    if not elf.is_file():
        raise ValueError(f"ELF: no such file {elf}")
    sim, fault = boot_run(elf, args.seconds,
                          SimConfig(crystal_starts=not args.crystal_fails, warm_start=args.warm_start))
    print(describe(sim))
    if fault is not None:
        print(f"fault: {fault}")
        return EXIT_TARGET_MISSED
    return 0


def cmd_axes(args) -> int:
    from hil.axes import MOVES, TARGET_PCT, format_result, meets_target, run_move

    moves = MOVES if args.move is None else (args.move,)
    if args.radius is not None and moves != ("slew",):
        raise ValueError("--radius is the slewing move's: give --move slew")
    results = [run_move(m, **({"radius_m": args.radius} if args.radius is not None else {})) for m in moves]
    ok = all(meets_target(r) for r in results)
    if args.json:
        print(json.dumps({r.move: {"residual_deg": r.residual_deg, "unshaped_deg": r.reference_deg,
                                   "residual_pct": r.residual_pct, "t_end_s": r.t_end_s, "params": r.params}
                          for r in results}, indent=1))
    else:
        print("\n".join(format_result(r) for r in results))
        print(f"PASS: every residual held to {TARGET_PCT:g} % is within it" if ok
              else f"FAIL: a residual above {TARGET_PCT:g} % of unshaped")
    return 0 if ok else EXIT_TARGET_MISSED


def cmd_design(args) -> int:
    from hil.closed_loop import nominal_crane
    from hil.design import design_fresh, save_design
    from hil.scenarios import load_scenario, scenario_names

    if args.output:
        check_output_dir(args.output)
    done = set()
    for name in scenario_names():
        sc = load_scenario(name)
        crane = nominal_crane(sc)
        key = (repr(crane), sc.shaper)
        if key in done:
            continue
        done.add(key)
        d = design_fresh(crane, sc.shaper)
        with writing(args.output or "the design cache"):
            p = save_design(d, crane, sc.shaper, Path(args.output) if args.output else None)
        print(f"{crane.name}: {d.quantized.delays_ticks.size} taps, {d.duration_s:.3f} s, bands "
              f"{[tuple(round(x, 3) for x in b) for b in d.bands_hz]} -> {p}")
    return 0


def cmd_campaign(args) -> int:
    from hil import campaign as cp

    spec = cp.load_spec(args.spec)
    out = Path(args.output) if args.output else Path("campaign-out") / spec.name
    if args.replay is not None:
        design = cp.prepare_design(spec, cp.design_image(spec, out, log=lambda m: print(m, file=sys.stderr)))
        row = cp.run_one(spec, design, int(args.replay))
        stored = None
        if cp.check_output(spec, out) is not None and (out / "chunks").is_dir():
            try:
                df = cp.read_rows(out)
                hit = df[df["run"] == row["run"]]
                stored = hit.iloc[0].to_dict() if len(hit) else None
            except ValueError:
                stored = None
        if args.json:
            print(json.dumps(row, default=float))
        else:
            for k, v in row.items():
                print(f"{k:32} {v}")
        if stored is not None:
            same = all(_same(stored[k], v) for k, v in row.items())
            print(f"the stored row of run {row['run']}: {'identical' if same else 'DIFFERENT'}",
                  file=sys.stderr)
            if not same:
                return EXIT_TARGET_MISSED
        return 0
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: at least 1, got {args.workers}")
    if not args.report_only:
        check_output_dir(out)
        stats = cp.run_campaign(spec, out, scheduler=args.scheduler, workers=args.workers,
                                log=lambda m: print(m, file=sys.stderr))
        if stats["ran"]:
            print(f"campaign {spec.name}: {stats['runs_ran']} runs in {stats['ran']} chunks, "
                  f"{stats['wall_s']:.1f} s ({stats['runs_ran'] / stats['wall_s']:.1f} runs/s); "
                  f"{stats['skipped']} chunks were on disk", file=sys.stderr)
    rep = cp.report(spec, out, spec_arg=args.spec)
    if args.json:
        print(json.dumps({k: v for k, v in rep.__dict__.items() if k != "text"}, default=float))
    else:
        print(rep.text)
    if rep.runs < rep.runs_expected:
        print(f"error: {rep.runs_expected - rep.runs} runs are not on disk yet (run without "
              f"--report-only to finish)", file=sys.stderr)
        return EXIT_TARGET_MISSED
    if spec.min_fraction is not None and not rep.fraction_within >= spec.min_fraction:
        return EXIT_TARGET_MISSED
    return 0


def _same(a, b) -> bool:
    """Two row values equal (NaN equal to NaN)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``python -m hil``."""
    from crane_shaper import add_version_argument
    from crane_shaper.vocab import add_flag

    # plain text, not the module docstring's RST markup (``...``)
    p = argparse.ArgumentParser(
        prog="python -m hil",
        description="Hardware in the loop: run the scenarios against the native firmware, time "
                    "the tick ISR under Unicorn, re-design the project's shapers.",
        epilog=f"exit codes: 0 ok, {EXIT_TARGET_MISSED} a target missed, {EXIT_BAD_INPUT} bad "
               f"input, {EXIT_INFEASIBLE} infeasible spec, {EXIT_UNAVAILABLE} a tool is missing "
               f"or the firmware cannot be built (one line with the fix), {EXIT_INTERRUPTED} "
               "interrupted by Ctrl-C (a campaign's finished chunks stay: the same command resumes)")
    add_version_argument(p)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run one scenario")
    r.add_argument("scenario", help="scenario name (hil/scenarios/*.toml) or TOML path")
    from crane_shaper.crane_args import add_crane_arguments

    add_crane_arguments(r, default_preset=None,
                        what="run with this crane instead of the scenario's (design, nominal crane)")
    r.add_argument("--shaper", help="a Shaper JSON file to use instead of the project's design")
    r.add_argument("--paper", action="store_true", help="also run the paper's ZVD*ZVD shaper")
    add_flag(r, "json", help="print the metrics as one JSON object on stdout")
    add_flag(r, "output", help="output directory (default hil-out/SCENARIO)")
    r.set_defaults(func=cmd_run)
    s = sub.add_parser("suite", help="run every scenario, print a summary table")
    add_flag(s, "output", help="output root (default hil-out)")
    add_flag(s, "json")
    s.add_argument("--paper", action="store_true", help="also run the paper's ZVD*ZVD shaper")
    s.set_defaults(func=cmd_suite)
    t = sub.add_parser("timing", help="tick ISR cost on the LPC1768 ELF under Unicorn")
    t.add_argument("elf", nargs="?", help="the LPC1768 ELF (default: build-lpc1768's, built if missing)")
    add_flag(t, "json")
    t.add_argument("--synthetic-16", action="store_true",
                   help="use an evenly spread 16-tap table instead of the project's shaper")
    t.set_defaults(func=cmd_timing)
    a = sub.add_parser("axes", help="three axes driving the 3-D payload, shaped against unshaped")
    from hil.axes import MOVES

    a.add_argument("--move", choices=MOVES, help="one move (default: every move)")
    a.add_argument("--radius", type=float, metavar="M",
                   help="the slewing boom's radius, m (--move slew; default 3)")
    add_flag(a, "json")
    a.set_defaults(func=cmd_axes)
    b = sub.add_parser("boot", help="boot the LPC1768 image from reset under the boot-level emulator")
    b.add_argument("elf", nargs="?", help="the LPC1768 ELF (default: build-lpc1768's, built if needed)")
    b.add_argument("--seconds", type=float, default=0.1, help="emulated seconds to run (default 0.1)")
    b.add_argument("--crystal-fails", action="store_true", help="the 12 MHz crystal never starts")
    b.add_argument("--warm-start", action="store_true", help="start with PLL0 connected at 96 MHz")
    b.set_defaults(func=cmd_boot)
    c = sub.add_parser("campaign", help="thousands of runs over the envelope and faults, on Dask")
    c.add_argument("spec", help="the campaign spec (TOML)")
    add_flag(c, "output", help="the campaign's folder (default campaign-out/NAME)")
    c.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="an existing Dask scheduler (default: a local cluster on this machine's cores)")
    c.add_argument("--workers", type=int, metavar="N", help="local cluster: N worker processes")
    c.add_argument("--report-only", action="store_true", help="report the rows on disk, run nothing")
    c.add_argument("--replay", type=int, metavar="I", help="rerun run I alone and print its row")
    add_flag(c, "json")
    c.set_defaults(func=cmd_campaign)
    d = sub.add_parser("design", help="re-design and store the project's shapers")
    add_flag(d, "output", help="directory to store them in (default: the user cache; "
                   "hil/designs in a checkout refreshes the committed references)")
    d.set_defaults(func=cmd_design)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    from crane_shaper.build import BuildError
    from crane_shaper.outputs import OutputError
    from shapers import InfeasibleSpecError

    from hil.campaign import CampaignInterrupted, CampaignWorkerError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except CampaignInterrupted as exc:
        print(f"campaign {exc}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except CampaignWorkerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except KeyboardInterrupt:
        if args.cmd != "campaign":
            raise
        print("campaign interrupted before its runs started; the same command starts it again",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except OutputError as exc:   # an output that cannot be written (crane_shaper.outputs)
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except BuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except InfeasibleSpecError as exc:
        print(f"error: infeasible shaper spec: {exc}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
