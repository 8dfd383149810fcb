"""The main job over a crane's operating envelope (issue 14): ``python -m hil.e2e_run --preset bay``.

For a crane file with an ``[envelope]`` the main job (``hil.e2e_run``) runs this instead of the
one-table run. On the board (the emulated ``mps2-an385`` under QEMU, the native build, or a real
board by its device path) it

1. designs the scheduled family on the board's own limits (its INFO: tick, taps, ring, tables
   per set; ``host.family.design_crane_family``) and flashes it as one table set (read back,
   committed, confirmed active). The rope length comes by ``ROPE_LENGTH``: this host is the PLC
   that posts the hoist encoder's reading every :data:`hil.envelope.ROPE_UPDATE_TICKS` ticks;
2. runs the scenarios of :func:`scenarios`, each a move of the joystick over the radio with the
   per-tick telemetry streaming back: travel at the shortest rope with the first load and at the
   longest with the last; lowering (2 m -> 8 m of a 1-10 m envelope) while travelling, and
   raising back; the rope signal lost mid-move (the PLC stops posting: stale after the set's
   ``rope_stale_ticks``);
3. checks each run three ways: the board's output against the table set's model of its accepted
   increments and their tables (``hil.firmware.reference_set_output``, from the telemetry's
   input and table index), against the native build replaying the same input and rope, and on
   the multibody crane (``hil.envelope.drive_crane``: the board's output drives it while it
   hoists): the residual swing as % of the accepted input sent straight to the drive (the
   issue's 5 %), the travel of a hoisting move against the closed form of each increment with its
   own table (``hil.envelope.expected_travel_m``, 0.5 %), the output steps at a switch; and for
   the rope fault that it was counted, ended in a stop to exactly 0 with the robust table;
4. writes ``summary.json``, a CSV of each scenario's telemetry and a Markdown table to the
   report folder.
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence, TextIO

import numpy as np

from hil import envelope as he
from hil.metrics import relative_to, run_metrics
from hil.scenarios import TICK_S
from host import table as tb

#: Residual target of the issue over the envelope (% of unshaped) and the travel target of a
#: move with table switches (% of the move).
RESIDUAL_TARGET_PCT = 5.0
TRAVEL_TARGET_PCT = 0.5
#: Swing window after the shaper's last part, s (the one-table main job's: hil.e2e_run).
SETTLE_AFTER_SHAPER_S = 7.0
#: The stick held in the hoisting moves, s (bench/envelope.py's: the bay crane's 10 m at 20 m/min).
HOIST_HOLD_S = 30.0


@dataclass(frozen=True)
class Scenario:
    """One move of the main job over the envelope: its name, the move, and what it checks."""

    name: str
    move: he.Move
    kind: str          # "travel", "hoist" or "fault"


def scenarios(crane, *, longest_s: float, qualify_ticks: int) -> list[Scenario]:
    """The envelope's scenarios for a family whose longest table lasts ``longest_s`` (s) behind
    a gate of ``qualify_ticks``.

    The swing is measured from the last part of the longest table (``SETTLE_AFTER_SHAPER_S``
    after it). The hoisting moves are ``bench/envelope.py``'s (the issue's "lowering 2 m -> 8 m
    during a 10 m travel, and raising back" for the bay crane at its 20 m/min): the stick held
    :data:`HOIST_HOLD_S`, the hoist from once the start is delivered (a table comes into force at
    a tick with no part due) to 2 s before the release. The rope signal is lost 1 s after the
    start is delivered, while the stick is held.
    """
    env = crane.envelope
    loads = [ld.name for ld in env.loads] or [None]
    full = float(crane.full_speed_mps)
    longest = float(longest_s)
    start_s = 0.5
    delivered = start_s + qualify_ticks * TICK_S + longest
    settle = longest + SETTLE_AFTER_SHAPER_S
    hold = max(3.0, longest + 1.0)
    hoist_start = delivered + 0.5
    out = [Scenario(f"travel, rope {env.length_min_m:g} m, {loads[0] or 'link 2'}",
                    he.Move(length_m=env.length_min_m, load=loads[0], travel_m=full * hold, settle_s=settle), "travel"),
           Scenario(f"travel, rope {env.length_max_m:g} m, {loads[-1] or 'link 2'}",
                    he.Move(length_m=env.length_max_m, load=loads[-1], travel_m=full * hold, settle_s=settle), "travel")]
    for mv in he.hoist_moves(crane, loads[-1], travel_m=full * HOIST_HOLD_S, hoist_start_s=hoist_start,
                             hoist_time_s=HOIST_HOLD_S - hoist_start - 2.0):
        lo, hi = mv.length_m, mv.length_m + mv.hoist[0][1]
        what = "lowering" if hi > lo else "raising"
        out.append(Scenario(f"{what} {lo:g} -> {hi:g} m during a {full * HOIST_HOLD_S:.3g} m travel, "
                            f"{loads[-1] or 'link 2'}", replace(mv, settle_s=settle), "hoist"))
    mid = 0.5 * (env.length_min_m + env.length_max_m)
    fault_s = delivered + 1.0
    out.append(Scenario(f"rope signal lost at {fault_s:.1f} s, rope {mid:g} m, {loads[-1] or 'link 2'}",
                        he.Move(length_m=mid, load=loads[-1], travel_m=full * (fault_s + 4.0), fault_s=fault_s,
                                settle_s=settle), "fault"))
    return out


class RopePoster:
    """The PLC: posts the nominal rope length of ``move`` (``ROPE_LENGTH``) every
    :data:`hil.envelope.ROPE_UPDATE_TICKS` ticks, on the time base of the joystick's profile
    (``t_s`` since its first sample went out; None before, when it posts the starting length),
    and no more from the move's ``fault_s``."""

    def __init__(self, dev: Any, move: he.Move):
        self.dev = dev
        self.move = move
        self.profile = he.length_profile(move)
        self.last: float | None = None
        self.posted = 0

    def __call__(self, t_s: float | None) -> None:
        now = time.monotonic()
        t = 0.0 if t_s is None else float(t_s)
        if self.move.fault_s is not None and t >= self.move.fault_s:
            return
        if self.last is not None and now - self.last < he.ROPE_UPDATE_TICKS * TICK_S:
            return
        mm = int(round(float(self.profile.length_m(t)) * 1000.0))
        self.dev.rope_length(mm)
        self.last = now
        self.posted += 1


def segment_mm(fd) -> list[int]:
    """A rope length (mm) inside each table's segment (its middle), for a replay to select it."""
    return [int(round(0.5 * (s.length_lo_m + s.length_hi_m) * 1000.0)) for s in fd.family.segments]


def replay_set_native(image: bytes, fd, input_q15: np.ndarray, table_index: np.ndarray,
                      rope_fault: np.ndarray, stale_ticks: int, api_mode: int = 2, lib: Any = None) -> np.ndarray:
    """The native build of the same C sources, fed the board's reported input one per tick and a
    rope length that selects the table the board had in force (the middle of its segment), posted
    every tick except where the board went stale: not in the ``stale_ticks`` ticks before a fault
    began, nor during it; ``lib`` the native library (``hil.firmware.load_library``; default:
    the build's). Returns its output per tick."""
    from hil.firmware import Firmware

    fw = Firmware(api_mode=api_mode, slot_size=max(512, 1 << (len(image) - 1).bit_length()), lib=lib)
    fw.load_table(image)
    mids = segment_mm(fd)
    n = int(input_q15.size)
    fault = np.asarray(rope_fault, dtype=np.int64)
    post = fault != 1
    for f in np.flatnonzero((fault == 1) & (np.concatenate([[0], fault[:-1]]) != 1)):
        post[max(0, f - stale_ticks + 1):f] = False
    first = int(table_index[0]) if n else 0
    fw.joystick(0)
    fw.rope_length(mids[first])        # at rest before the recording: the fault of a fresh set clears
    fw.tick()
    fw.tick()
    out = np.zeros(n, dtype=np.int16)
    for k in range(n):
        if post[k]:
            fw.rope_length(mids[int(table_index[k])])
        fw.joystick(int(input_q15[k]))
        out[k] = fw.tick()
    return out


def step_bound_q15(accepted_q15: np.ndarray, tables: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """The largest output step (Q15) any sequence of these tables can make from ``accepted_q15``.

    A tick's step is the sum of the parts landing on it, each an earlier change of the accepted
    input times the gain, at that distance, of the table then in force; so it is at most the
    changes' magnitudes convolved with the largest gain of any table at each delay, plus one LSB
    of rounding. For isolated changes (each further from the next than the longest table) that is
    the largest gain times the largest change, the step of one table; changes closer together (a
    loaded host's late samples, a stick moved twice) overlap and the bound grows with them.

    Example: ``step_bound_q15(np.array([0, 100, 100]), [(np.array([0, 2]), np.array([16384, 16384]))])``
    -> ``51.0``.
    """
    acc = np.asarray(accepted_q15, dtype=np.int64)
    if acc.size == 0:
        return 1.0
    longest = max(int(np.max(d)) for d, _ in tables)
    envelope = np.zeros(longest + 1)
    for d, g in tables:
        np.maximum.at(envelope, np.asarray(d, dtype=np.int64), np.asarray(g, dtype=float))
    dx = np.abs(np.diff(np.concatenate([[0], acc]))).astype(float)
    return float(np.convolve(dx, envelope)[:acc.size].max()) / tb.GAIN_ONE_Q15 + 1.0


def analyse(crane, sc: Scenario, rec, fd, full_speed_mps: float) -> dict[str, Any]:
    """The crane driven by the board's output, the reference, the figures and the checks of one
    scenario (``rec``: its ``hil.e2e_run.Recording``)."""
    from hil.firmware import accepted_input, reference_set_output

    mv = sc.move
    tau = float(crane.servo_tau_s)
    nz = np.flatnonzero(rec.input_q15)
    k_in = int(nz[0]) if nz.size else 0
    n = int(rec.output_q15.size)
    t_first = mv.start_s - k_in * TICK_S               # the profile's time at the recording's start
    lp = he.length_profile(mv)
    nominal = np.asarray(lp.length_m(np.maximum(0.0, t_first + np.arange(n + 1) * TICK_S)), dtype=float)
    shaped_cmd = rec.output_q15.astype(np.int16)
    x, th, length = he.drive_crane(crane, mv, shaped_cmd, nominal, full_speed_mps=full_speed_mps, servo_tau_s=tau)
    accepted = accepted_input(rec.input_q15, fd.qualify_ticks)
    ref_cmd = accepted.astype(np.int16)
    if sc.kind == "fault" and nz.size:                  # one abrupt step held (hil.envelope.compare)
        held = np.flatnonzero(ref_cmd)
        if held.size:
            ref_cmd = ref_cmd.copy()
            ref_cmd[held[0]:] = int(ref_cmd[held[0]:held[-1] + 1].max())
    rx, rth, _ = he.drive_crane(crane, mv, ref_cmd, nominal, full_speed_mps=full_speed_mps, servo_tau_s=tau)
    t_end = np.arange(1, n + 1) * TICK_S
    joy = rec.input_q15.astype(np.int16)
    metrics = run_metrics(t_end, joy, shaped_cmd, x, th, input_q15=rec.input_q15)
    base = run_metrics(t_end, joy, ref_cmd, rx, rth, input_q15=ref_cmd)
    if sc.kind == "fault":
        swing = np.abs(rth[t_end >= (k_in * TICK_S + 0.5)])
        base = replace(base, residual_deg=(float(swing[:, 0].max()), float(swing[:, 1].max())))
    run = he.EnvelopeRun(move=mv, label=sc.name, t_s=t_end, joystick_q15=joy, input_q15=rec.input_q15,
                         command_q15=shaped_cmd, table_index=rec.table_index, rope_fault=rec.rope_fault,
                         length_m=length, trolley_x_m=x, theta_deg=th, counters=dict(rec.status),
                         metrics=relative_to(metrics, base))
    model = reference_set_output(accepted, fd.tables, rec.table_index)
    sw = he.switching(run)
    res = {"name": sc.name, "kind": sc.kind, "ticks": n, "missing": rec.gaps,
           "residual_pct": run.residual_pct(), "residual_deg": list(run.metrics.residual_deg),
           "reference_residual_deg": list(base.residual_deg), "travel_m": run.metrics.travel_m,
           "tables": sw["tables"], "switches": sw["switches"], "largest_step_q15": sw["largest_step"],
           "largest_step_at_switch_q15": sw["largest_step_at_switch"], "final_output_q15": sw["final_output_q15"],
           "model_mismatches": int(np.count_nonzero(model != rec.output_q15)),
           "rope_faults": int(rec.status.get("rope_faults", 0)), "length_m": [float(length[0]), float(length[-1])]}
    checks: dict[str, tuple[bool, str]] = {
        "telemetry complete": (rec.gaps == 0 and n > 0, f"{n} ticks, {rec.gaps} missing"),
        "board output == set model": (res["model_mismatches"] == 0,
                                      f"{res['model_mismatches']} of {n} samples differ"),
        "back to rest": (res["final_output_q15"] == 0, f"final output {res['final_output_q15']}"),
    }
    if sc.kind != "fault":
        checks["residual <= 5 % of unshaped"] = (res["residual_pct"] <= RESIDUAL_TARGET_PCT,
                                                 f"{res['residual_pct']:.2f} %")
    if sc.kind == "hoist":
        mu = he.mean_delays_s(fd.family)
        exp = he.expected_travel_m(run, mu, full_speed_mps, fd.qualify_ticks)
        err = 100.0 * abs(run.metrics.travel_m - exp) / abs(exp) if exp else float("inf")
        bound = step_bound_q15(accepted, [(s.quantized.delays_ticks, s.quantized.gains_q)
                                          for s in fd.family.segments])
        res.update(expected_travel_m=exp, travel_error_pct=err, step_bound_q15=bound)
        checks["tables follow the rope"] = (len(sw["tables"]) >= 2, f"tables {sw['tables']}, {sw['switches']} switches")
        checks["travel within 0.5 % of the closed form"] = (err <= TRAVEL_TARGET_PCT,
                                                             f"{run.metrics.travel_m:.4f} m vs {exp:.4f} m ({err:.3f} %)")
        checks["no step above one table's"] = (sw["largest_step"] <= bound,
                                                f"largest {sw['largest_step']} Q15, bound {bound:.0f}")
    if sc.kind == "fault":
        checks["rope fault counted"] = (res["rope_faults"] >= 1, f"rope_faults {res['rope_faults']}")
        checks["stopped with the robust table"] = (int(rec.table_index[-1]) == fd.robust_index if n else False,
                                                   f"table {int(rec.table_index[-1]) if n else '-'} in force at the "
                                                   f"end, robust {fd.robust_index}; residual "
                                                   f"{res['residual_pct']:.2f} % of an abrupt stop")
    return {"result": res, "checks": checks, "run": run}


def _write_csv(path: Path, rec, native: np.ndarray, run) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["tick", "state", "input_q15", "output_q15", "native_output_q15", "table_index", "rope_fault",
                    "length_m", "x_m", "theta1_deg", "theta2_deg"])
        for k in range(rec.tick.size):
            w.writerow([int(rec.tick[k]), int(rec.state[k]), int(rec.input_q15[k]), int(rec.output_q15[k]),
                        int(native[k]), int(rec.table_index[k]), int(rec.rope_fault[k]), f"{run.length_m[k]:.4f}",
                        f"{run.trolley_x_m[k]:.5f}", f"{run.theta_deg[k, 0]:.4f}", f"{run.theta_deg[k, 1]:.4f}"])


def run(args: argparse.Namespace, crane, out: TextIO, err: TextIO):
    """The main job over ``crane``'s envelope (the module docstring); returns an
    ``hil.e2e_run.E2EResult`` whose summary has ``kind`` "envelope"."""
    from hil import e2e_run as e2e
    from host.device import Device, DeviceError
    from host.family import (DEFAULT_ENVELOPE_AMPLITUDE_DEG, check_family_fits, design_crane_family,
                             family_limits_from_info, family_summary)
    from host.design import DEFAULT_LINK_TIMEOUT_MS, DEFAULT_QUALIFY_MS, DEFAULT_VTOL
    from hil.firmware import build_library, load_library
    from host.flash import flash_device
    from crane_shaper.outputs import writing

    if getattr(args, "joystick", "frames") != "frames":
        raise ValueError("--joystick adc: the envelope's main job drives the joystick's data frames")
    full = float(crane.full_speed_mps if args.full_speed_mps is None else args.full_speed_mps)
    crane = crane.replace(full_speed_mps=full)
    board = emu = None
    runs: list[dict[str, Any]] = []
    try:
        board, port = e2e.boot_board(args, out)
        with Device(port, timeout_s=1.0, retries=5) as dev:
            info = dev.info()
            api_mode = int(info["radio_api_mode"])
            emu, radio, radio_api = e2e.start_radio(args, board, api_mode, out)
            lim = family_limits_from_info(info)
            t0 = time.process_time()
            fd = design_crane_family(crane, tick_us=lim["tick_us"], max_taps=lim["max_taps"],
                                     ring_ticks=lim["ring_ticks"], max_tables=lim["max_tables"], vtol=DEFAULT_VTOL,
                                     insensitivity=args.insensitivity,
                                     max_amplitude_deg=(DEFAULT_ENVELOPE_AMPLITUDE_DEG if args.max_amplitude_deg is None
                                                        else args.max_amplitude_deg),
                                     qualify_ms=DEFAULT_QUALIFY_MS, link_timeout_ms=DEFAULT_LINK_TIMEOUT_MS,
                                     rope_source="COMMAND")
            design_cpu_s = time.process_time() - t0
            check_family_fits(fd, lim)
            print(family_summary(fd), file=out)
            print(f"designed in {design_cpu_s:.0f} s CPU", file=out)
            sequence = flash_device(dev, fd, out=out, err=err)
            replay_lib = load_library(build_library(lim["ring_ticks"]))   # the board's ring, once
            image = fd.encode(sequence)
            longest = max(seg.duration_ticks for seg in fd.family.segments) * fd.tick_us * 1e-6
            for sc in scenarios(crane, longest_s=longest, qualify_ticks=fd.qualify_ticks):
                print(f"scenario: {sc.name}", file=out)
                joy = he.joystick_q15(sc.move, full)
                poster = RopePoster(dev, sc.move)
                rec = e2e.record_move(dev, joy, radio_port=radio, api_mode=radio_api, tail_s=0.1, out=out,
                                      dest64=e2e.board_module_addr64(args, emu), during=poster)
                if rec.tick.size == 0:
                    raise DeviceError(f"no telemetry from the board during {sc.name!r} ({dev.malformed_async} "
                                      "unasked frames did not decode: an image built from other sources?)")
                a = analyse(crane, sc, rec, fd, full)
                native = replay_set_native(image, fd, rec.input_q15, rec.table_index, rec.rope_fault,
                                           int(fd.set_fields["rope_stale_ticks"]), api_mode=api_mode,
                                           lib=replay_lib)
                mism = int(np.count_nonzero(native != rec.output_q15))
                a["result"]["native_mismatches"] = mism
                a["result"]["rope_posts"] = poster.posted
                a["checks"]["board output == native output"] = (mism == 0, f"{mism} of {native.size} samples differ")
                a["rec"], a["native"] = rec, native
                runs.append(a)
                dev.rope_length(segment_mm(fd)[0])      # a fresh length at rest: a lost signal clears
                dev.poll(0.1)
    finally:
        if emu is not None:
            emu.stop()
        if board is not None:
            board.close()
    summary = {"kind": "envelope", "board": info.get("board", "?"),
               "port": args.port if args.port != "emulated" else f"emulated ({args.emulator})",
               "family": fd.to_dict(), "design_cpu_s": design_cpu_s, "sequence": sequence,
               "full_speed_mps": full, "scenarios": [a["result"] for a in runs]}
    checks = {f"{a['result']['name']}: {k}": v for a in runs for k, v in a["checks"].items()}
    result = e2e.E2EResult(summary=summary, checks=checks)
    with writing(args.output):
        write_report(args.output, result, runs)
    return result


def write_report(out_dir: Path, result, runs: Sequence[dict[str, Any]]) -> None:
    """``summary.json``, ``scenario-<i>.csv`` per scenario and ``README.md`` in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for i, a in enumerate(runs, 1):
        _write_csv(out_dir / f"scenario-{i}.csv", a["rec"], a["native"], a["run"])
    (out_dir / "summary.json").write_text(json.dumps({"summary": result.summary, "checks": {
        k: {"passed": ok, "detail": d} for k, (ok, d) in result.checks.items()}}, indent=2, default=float))
    (out_dir / "README.md").write_text(format_summary(result).replace("\n", "  \n") + "\n")


def format_summary(res) -> str:
    """The summary printed at the end of an envelope run: the family, one row per scenario, the checks."""
    s = res.summary
    fam = s["family"]
    lines = ["", "=" * 96, f"Envelope run on {s['port']}: {fam['source']}", "=" * 96]
    for k, seg in enumerate(fam["family"]["segments"]):
        lines.append(f"table {k}: rope {seg['length_lo_m']:.2f}-{seg['length_hi_m']:.2f} m, {seg['num_taps']} taps, "
                     f"{seg['duration_s']:.2f} s{'  (rope fault)' if k == fam['robust_index'] else ''}")
    lines.append(f"qualify {fam['qualify_ticks']} ticks (dead time {fam['dead_time_ms']:g} ms), set "
                 f"{fam['set_bytes']} bytes, designed in {s['design_cpu_s']:.0f} s CPU")
    lines.append("-" * 96)
    lines.append(f"{'scenario':58} {'res. %':>7} {'tables':>10} {'travel m':>9} {'native':>7}")
    for r in s["scenarios"]:
        lines.append(f"{r['name']:58} {r['residual_pct']:7.2f} {str(r['tables']):>10} {r['travel_m']:9.3f} "
                     f"{r['native_mismatches']:7d}")
    lines.append("-" * 96)
    lines += [f"[{'PASS' if ok else 'FAIL'}] {name}: {det}" for name, (ok, det) in res.checks.items()]
    return "\n".join(lines)
