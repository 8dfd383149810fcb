"""End to end on the emulated board (or a real one): the project's main job.

One run does what a crane builder does, with every part running for real:

1. the Table 1 crane's modes (``plant.linear_modes``) and the band each mode
   sweeps with amplitude (``plant.amplitude_bands``);
2. the board: QEMU ``mps2-an385`` running the firmware image (``--port emulated``,
   the default), the native board (``--emulator native``) or a real mbed
   (``--port /dev/ttyACM0``);
3. ``host.design_and_flash``'s own functions design the shaper on the board's
   tick, write it over UART0, read it back, commit and confirm it active;
4. the paper's trapezoid as joystick samples at 200 Hz: through the link
   emulator's two XBee modules into the board's UART1 (emulated boards), through
   a real XBee (``--radio /dev/ttyUSB0``) or, with neither, as the protocol's
   bench JOYSTICK command;
5. the board's per-tick telemetry (state, input, output) is recorded over UART0;
   the recorded input sequence is replayed through the native build of the same
   C sources (``hil.firmware``) and the two outputs compared sample for sample;
6. the recorded output drives the multibody crane model; residual swing shaped
   versus unshaped per link;
7. the tick handler's cycle budget on the LPC1768 ELF (``hil.timing``);
8. a summary table on stdout and a report folder (Markdown, plots, CSV).

Command line::

    python -m hil.e2e_run                      # QEMU board, report in ./report
    python -m hil.e2e_run --port /dev/ttyACM0  # a real mbed LPC1768
    python -m hil.e2e_run --emulator native -o /tmp/report

Exit codes: 0 every check passed; 1 a check failed (the summary says which);
2 bad arguments; 4 the board or a tool could not be started or reached.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence, TextIO

import numpy as np

from crane_shaper import add_version_argument
from crane_shaper.build import BuildError
from host import design_and_flash as daf
from host import joystick_profiles
from host.device import Device, DeviceError
from host.emulated import EmulatorError
from host.wire import STATES
from hil import host_stalls

TICK_RATE_HZ = 200.0
STATE_NAMES = {v: k for k, v in STATES.items()}

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_USAGE = 2
EXIT_UNAVAILABLE = 4


@dataclass
class Recording:
    """Per-tick telemetry recorded from a board: tick numbers and Q15 values."""

    tick: np.ndarray
    state: np.ndarray
    input_q15: np.ndarray
    output_q15: np.ndarray
    joystick_sent: np.ndarray          #: the samples the joystick source sent, one per 5 ms
    status: dict[str, Any] = field(default_factory=dict)
    link_counters: dict[str, Any] = field(default_factory=dict)
    sender_counters: dict[str, Any] = field(default_factory=dict)

    @property
    def gaps(self) -> int:
        """Ticks missing between the first and the last sample (dropped telemetry)."""
        if self.tick.size < 2:
            return 0
        return int(np.sum(np.diff(self.tick.astype(np.int64)) - 1))


def operator_profile(full_speed_mps: float = 1.0, lead_s: float = 0.5) -> np.ndarray:
    """The paper's trapezoid (0.8 m/s^2 to 1 m/s, 0.25 s cruise, 0.8 m/s^2 down) as Q15
    joystick samples at 200 Hz, after ``lead_s`` seconds of zeros."""
    lead = np.zeros(int(round(lead_s * TICK_RATE_HZ)), dtype=np.int16)
    trap = joystick_profiles.trapezoid(TICK_RATE_HZ, full_speed_mps=full_speed_mps)
    return np.concatenate([lead, np.asarray(trap, dtype=np.int16)])


def _samples_to_recording(samples: list[dict[str, Any]], sent: np.ndarray) -> Recording:
    tick = np.array([s["tick"] for s in samples], dtype=np.uint32)
    order = np.argsort(tick, kind="stable")
    pick = lambda key, dt: np.array([samples[i][key] for i in order], dtype=dt)  # noqa: E731
    return Recording(tick=tick[order], state=pick("state", np.uint8), input_q15=pick("input", np.int16),
                     output_q15=pick("output", np.int16), joystick_sent=sent)


def poll_board_ticks(dev: Device, samples: list[dict[str, Any]], ticks: int, timeout_s: float) -> int:
    """Poll ``dev`` until its telemetry (appended to ``samples``) has advanced ``ticks`` board
    ticks, or ``timeout_s`` seconds of host time have passed (a guard against a board that
    stopped); returns the ticks it advanced.

    The board's ticks, not the host's seconds: an emulated board keeps the host's time and loses
    the ticks that fall due while the host keeps it waiting for a CPU, so a tail timed in host
    seconds can end before the board has finished the move (seen beside loaded test runs: the
    board ran 40 % of the ticks, the recording stopped mid-shaper).
    """
    start = samples[-1]["tick"] if samples else None
    advanced = 0
    deadline = time.monotonic() + timeout_s
    while advanced < ticks and time.monotonic() < deadline:
        dev.poll(0.05)
        if samples:
            if start is None:
                start = samples[0]["tick"]
            advanced = int(samples[-1]["tick"]) - int(start)
    return advanced


def record_move(dev: Device, profile: np.ndarray, *, radio_port: str | None, api_mode: int,
                tail_s: float, out: TextIO) -> Recording:
    """Stream telemetry from ``dev`` while ``profile`` is sent at 200 Hz, then ``tail_s`` more
    of the board's own time (its ticks, :func:`poll_board_ticks`).

    With ``radio_port`` the samples go out as XBee API frames through that module
    (``host.joystick.JoystickSender``); without, as bench JOYSTICK requests on ``dev``.
    """
    from host.joystick import JoystickSender

    samples: list[dict[str, Any]] = []
    dev.on_telemetry = samples.append
    dev.reset_counters()
    dev.telemetry(True, 1)
    dev.poll(0.3)                                  # a run of idle ticks before the move
    sender_counters: dict[str, Any] = {}
    if radio_port is not None:
        sender = JoystickSender(radio_port, api_mode=api_mode, want_status=True)
        worker = threading.Thread(target=sender.run, args=(profile.tolist(), TICK_RATE_HZ),
                                  name="joystick", daemon=True)
        worker.start()
        while worker.is_alive():
            dev.poll(0.02)
        sender.drain(0.1)
        sender_counters = sender.counters.as_dict()
        sender.close()
    else:
        t0 = time.monotonic()
        late = 0
        for k, v in enumerate(profile):
            wait = t0 + k / TICK_RATE_HZ - time.monotonic()
            if wait > 0:
                dev.poll(wait)
            elif wait < -1.0 / TICK_RATE_HZ:
                late += 1
            dev.joystick(int(v), wait=False)     # on absolute deadlines, no round trip each
        dev.poll(0.1)
        sender_counters = {"sent": int(profile.size), "via": "JOYSTICK command", "late": late,
                           "replies": dev.unawaited_replies}
    poll_board_ticks(dev, samples, int(round(tail_s * TICK_RATE_HZ)), timeout_s=10.0 * tail_s + 5.0)
    dev.telemetry(False)
    dev.poll(0.2)
    rec = _samples_to_recording(samples, profile)
    rec.status = dev.status()
    rec.sender_counters = sender_counters
    print(f"recorded {rec.tick.size} ticks of telemetry ({rec.gaps} missing), "
          f"board dropped {rec.status['telemetry_dropped']}", file=out)
    return rec


def replay_native(table: bytes, inputs_q15: np.ndarray, api_mode: int = 2) -> np.ndarray:
    """Outputs of the native build of the firmware fed ``inputs_q15`` one per tick,
    with ``table`` loaded through the serial protocol as on the board."""
    from hil.firmware import Firmware

    fw = Firmware(api_mode=api_mode)
    fw.load_table(table)
    return np.asarray(fw.tick_many(np.asarray(inputs_q15, dtype=np.int16)), dtype=np.int16)


def crane_response(crane: Any, command_q15: np.ndarray, full_speed_mps: float,
                   servo_tau_s: float | None = None) -> dict[str, np.ndarray]:
    """Drive the multibody crane with one velocity command per 5 ms tick (Q15 of full
    speed; ``hil.closed_loop.drive_crane``). Returns t_s, x_m, v_mps, theta_deg (n x 2),
    sampled at the end of each tick."""
    from hil.closed_loop import drive_crane

    tau = crane.servo_tau_s if servo_tau_s is None else servo_tau_s
    resp = drive_crane(crane, command_q15, full_speed_mps, tau)
    resp["t_s"] = np.arange(1, int(command_q15.size) + 1) / TICK_RATE_HZ
    return resp


def swing_metrics(resp: dict[str, np.ndarray], command_q15: np.ndarray) -> dict[str, Any]:
    """Peak swing during the move and residual swing after the last nonzero command, per link
    (deg) (``hil.metrics.run_metrics``), and the travel from rest at x = 0 (m)."""
    from hil.metrics import run_metrics

    m = run_metrics(resp["t_s"], command_q15, command_q15, resp["x_m"], resp["theta_deg"],
                    input_q15=command_q15)
    nz = np.flatnonzero(command_q15)
    return {"t_stop_s": float(resp["t_s"][nz[-1]]) if nz.size else 0.0,
            "travel_m": float(resp["x_m"][-1]),      # run_metrics measures from the first tick's end
            "peak_deg": [float(a) for a in m.peak_deg],
            "residual_deg": [float(a) for a in m.residual_deg]}


def _write_csv(path: Path, header: Sequence[str], columns: Sequence[np.ndarray]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([f"{c:.6g}" if isinstance(c, (float, np.floating)) else int(c) for c in row])


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n, dtype=a.dtype)
    out[:min(n, a.size)] = a[:n]
    return out


@dataclass
class E2EResult:
    """Everything a run measured; ``checks`` maps a check's name to (passed, detail)."""

    summary: dict[str, Any]
    checks: dict[str, tuple[bool, str]]

    @property
    def passed(self) -> bool:
        return all(ok for ok, _ in self.checks.values())


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m hil.e2e_run``."""
    p = argparse.ArgumentParser(prog="python -m hil.e2e_run", description=__doc__.split("\n\n")[0])
    add_version_argument(p)
    p.add_argument("--port", default="emulated",
                   help="the board's protocol port: a device path (/dev/ttyACM0) or 'emulated'")
    p.add_argument("--emulator", choices=("qemu", "native"), default="qemu",
                   help="which emulated board with --port emulated (default qemu)")
    p.add_argument("--radio", default=None,
                   help="a real XBee module's serial port for the joystick samples (real board); "
                        "emulated boards use the link emulator")
    p.add_argument("--crane", default=daf.DEFAULT_CRANE, help="plant preset or crane TOML file (default fmi)")
    p.add_argument("--insensitivity", type=float, default=daf.DEFAULT_CRANE_INSENSITIVITY,
                   help="widen each mode's amplitude band to [(1-I/2) low, (1+I/2) high] (default 0.4)")
    p.add_argument("--max-amplitude-deg", type=float, default=daf.DEFAULT_MAX_AMPLITUDE_DEG,
                   help="largest swing the amplitude bands cover, deg (default 25)")
    p.add_argument("--full-speed", type=float, default=1.0, help="trolley speed at full joystick, m/s")
    p.add_argument("--seed", type=int, default=1, help="seed of the radio channel model")
    p.add_argument("--loss", type=float, default=0.0, help="random frame loss of the radio channel (0..1)")
    p.add_argument("--api-mode", type=int, choices=(1, 2), default=None,
                   help="API mode of the PC-side XBee module given with --radio (default: the board's, "
                        "from its INFO reply)")
    p.add_argument("-o", "--out", type=Path, default=Path("report"), help="report folder (default ./report)")
    p.add_argument("--skip-report-extras", action="store_true",
                   help="leave out the slow report figures (maps, paper audit)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def _mode_band_lines(modes: Any, bands: Sequence[Any]) -> list[str]:
    lines = []
    for i, f in enumerate(modes.frequencies_hz):
        lines.append(f"mode {i + 1}: {float(f):.4f} Hz (linear), ratio {float(modes.mode_ratios[i]):+.3f}")
    for b in bands:
        lines.append(f"design band: {b.low_hz:.3f}-{b.high_hz:.3f} Hz")
    return lines


def run(args: argparse.Namespace, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> E2EResult:
    """Carry out one end-to-end run (see the module docstring)."""
    import plant
    from hil import e2e_report

    if not 0.0 <= args.loss < 1.0:
        raise ValueError(f"--loss: a probability in [0, 1), got {args.loss}")
    if args.full_speed <= 0:
        raise ValueError(f"--full-speed: must be > 0 m/s, got {args.full_speed}")
    out_dir: Path = args.out
    out_dir.mkdir(parents=True, exist_ok=True)
    crane = plant.load_crane(args.crane) if args.crane.endswith(".toml") else plant.preset(args.crane)
    modes = plant.linear_modes(crane)

    flash_args = daf.build_parser().parse_args(
        ["--port", args.port, "--crane", args.crane, "--insensitivity", str(args.insensitivity),
         "--max-amplitude-deg", str(args.max_amplitude_deg)])
    spec = daf.spec_from_args(flash_args)

    board = None
    emu = None
    port = args.port
    radio = args.radio
    try:
        if port == "emulated":
            from host.emulated import start_emulated

            board = start_emulated(args.emulator)
            port = board.port
            print(f"board: emulated {args.emulator}, protocol {port}, radio UART {board.radio_port}", file=out)
        else:
            print(f"board: {port}", file=out)

        with Device(port, timeout_s=1.0, retries=5) as dev:
            info = dev.info()
            board_api_mode = int(info["radio_api_mode"])
            api_mode = board_api_mode if args.api_mode is None else args.api_mode
            if board is not None and board.radio_port is not None:
                from host.channel import Channel
                from host.link_emulator import LinkEmulator

                # both emulated modules in the board's API mode (it reports it in INFO)
                emu = LinkEmulator(a="pty", b=f"open:{board.radio_port}",
                                   channel=Channel(seed=args.seed, loss=args.loss), api_mode=board_api_mode)
                emu.start()
                radio = emu.endpoints["a"]
                api_mode = board_api_mode
                print(f"radio: link emulator (API mode {board_api_mode}), joystick module on {radio}",
                      file=out)
            board_name = info.get("board_name", info.get("board"))
            limits = daf.limits_from_info(info)
            d = daf.design(spec, limits)
            daf.check_fits(d, limits)
            print(daf.summary(d), file=out)
            sequence = daf.flash_device(dev, d, out=out, err=err)
            table = d.encode(sequence)
            tail_s = (d.qualify_ticks + d.last_delay_ticks) / TICK_RATE_HZ + 1.0
            profile = operator_profile(args.full_speed)
            # The emulator's CPU waits while the move runs say whose the board's overruns are
            # (hil.host_stalls); record_move resets the counters at its start. Sampled every 4
            # ticks, not every tick: the monitor shares this process with the joystick sender
            # and the link emulator, whose own lateness breaks the radio link on a busy host.
            with host_stalls.StallMonitor(board.process.pid if board is not None else None,
                                          1.0 / TICK_RATE_HZ, interval_s=4.0 / TICK_RATE_HZ) as monitor:
                rec = record_move(dev, profile, radio_port=radio, api_mode=api_mode, tail_s=tail_s, out=out)
        if emu is not None:
            rec.link_counters = emu.counters()
    finally:
        if emu is not None:
            emu.stop()
        if board is not None:
            board.close()

    stalls = monitor.result()
    overruns = host_stalls.attribute_overruns(rec.status.get("overruns"), stalls, emulated=board is not None)
    from hil.firmware import accepted_input

    native_out = replay_native(table, rec.input_q15, api_mode=board_api_mode)
    mismatches = int(np.count_nonzero(native_out != rec.output_q15))

    # The crane, from rest, over the same number of ticks:
    #  shaped   = the board's recorded output, tick by tick;
    #  unshaped = the operator's samples straight to the servo (the paper's trapezoid exactly),
    #             the reference the errata's 15.1 / 23.6 deg are for;
    #  received = the input as the board accepted it from the radio (with the emulated link's
    #             timing jitter: a sample late or twice; minus the runs shorter than the qualify
    #             time, which the board zeroes: a tap, or the start of a move that a link dropout
    #             broke off, as a loaded host can make happen), straight to the servo: the unshaped
    #             run of exactly the input the shaper filtered, so the residual ratio measures the
    #             shaper, not the link. (With the raw received input, a dropout 60 ticks into the
    #             move took a 3.0 % ratio to 5.1 %; with the accepted input 3.6 %.)
    # Time 0 of every run is the first tick with input (the board's output is zero before).
    nz_in = np.flatnonzero(rec.input_q15)
    start = int(nz_in[0]) if nz_in.size else 0
    # The crane runs over the move and the tail the recording was meant to hold, however many
    # ticks the host let the board run meanwhile: a loaded host loses ticks, and a shorter window
    # finds a smaller residual swing (the unshaped link 2 fell to 23.37 deg from the errata's 23.6).
    move_ticks = profile.size - int(np.flatnonzero(profile)[0])
    n = int(max(rec.output_q15.size - start, move_ticks + round(tail_s * TICK_RATE_HZ)))
    shaped_cmd = _pad(rec.output_q15[start:], n)
    unshaped_cmd = _pad(profile[np.flatnonzero(profile)[0]:], n)
    received_cmd = _pad(accepted_input(rec.input_q15, d.qualify_ticks)[start:].astype(np.int16), n)
    nz_out = np.flatnonzero(rec.output_q15)
    delay = {"start_s": (int(nz_out[0]) - start) / TICK_RATE_HZ if nz_out.size else None,
             "end_s": (int(nz_out[-1]) - int(nz_in[-1])) / TICK_RATE_HZ if nz_out.size and nz_in.size else None}
    shaped = crane_response(crane, shaped_cmd, args.full_speed)
    unshaped = crane_response(crane, unshaped_cmd, args.full_speed)
    received = crane_response(crane, received_cmd, args.full_speed)
    m_sh = swing_metrics(shaped, shaped_cmd)
    m_un = swing_metrics(unshaped, unshaped_cmd)
    m_rx = swing_metrics(received, received_cmd)
    residual_pct = [100.0 * a / b if b > 0 else float("nan")
                    for a, b in zip(m_sh["residual_deg"], m_rx["residual_deg"])]

    from hil import timing

    timing_rep = timing.timing_report(timing.ensure_lpc1768_elf(), project_table=table)

    states = rec.state
    summary: dict[str, Any] = {
        "board": board_name if board_name is not None else "?",
        "port": args.port if args.port != "emulated" else f"emulated ({args.emulator})",
        "modes_hz": [float(f) for f in modes.frequencies_hz],
        "mode_ratios": [float(r) for r in modes.mode_ratios],
        "bands_hz": [[b.low_hz, b.high_hz] for b in d.spec.bands],
        "shaper": {"taps": d.num_taps, "duration_s": d.last_delay_ticks * d.tick_us * 1e-6,
                   "delays_ticks": [int(t) for t in d.quantized.delays_ticks],
                   "gains_q15": [int(g) for g in d.quantized.gains_q],
                   "worst_v_quantized": list(d.worst_v_quantized),
                   "qualify_ticks": d.qualify_ticks, "sequence": sequence},
        "telemetry": {"ticks": int(rec.tick.size), "missing": rec.gaps,
                      "states_seen": [STATE_NAMES.get(int(v), str(int(v))) for v in np.unique(states)]},
        "native_replay": {"ticks": int(native_out.size), "mismatches": mismatches},
        "unshaped": m_un, "unshaped_as_received": m_rx, "shaped": m_sh,
        "delay_added_s": delay,
        "residual_pct_of_unshaped": residual_pct,
        "board_status": {k: v for k, v in rec.status.items() if k != "frame"},
        "overruns": overruns,
        "host_stalls": host_stalls.as_dict(stalls),
        "radio": {"sender": rec.sender_counters, "link": rec.link_counters},
        "timing": {"worst_instructions": timing_rep.get("worst_instructions"),
                   "worst_cycles": timing_rep.get("worst_cycles"),
                   "budget_cycles": timing_rep.get("budget_cycles"),
                   "budget_pct": timing_rep.get("budget_share_pct"),
                   "worst_cycles_16_taps": timing_rep.get("worst_cycles_16_taps")},
    }
    checks: dict[str, tuple[bool, str]] = {
        "telemetry complete": (rec.gaps == 0 and rec.tick.size > 0,
                               f"{rec.tick.size} ticks, {rec.gaps} missing"),
        "board output == native output": (mismatches == 0 and native_out.size == rec.output_q15.size,
                                          f"{mismatches} of {native_out.size} samples differ"),
        "input reached the board": (bool(np.any(rec.input_q15)),
                                    f"{int(np.count_nonzero(rec.input_q15))} nonzero input ticks"),
        "residual swing <= 5 % of unshaped": (all(p <= 5.0 for p in residual_pct),
                                               ", ".join(f"link {i + 1} {p:.2f} %"
                                                         for i, p in enumerate(residual_pct))),
        "back to idle": (int(states[-1]) == STATES["QUALIFY"] if states.size else False,
                         f"last state {int(states[-1]) if states.size else '-'}"),
        "tick under 1 % of budget": ((summary["timing"]["worst_cycles"] or 1e9)
                                     <= 0.01 * (summary["timing"]["budget_cycles"] or 480000),
                                     f"worst {summary['timing']['worst_cycles']} cycles"),
    }
    result = E2EResult(summary=summary, checks=checks)

    # Report folder: CSV of the run, figures, Markdown.
    _write_csv(out_dir / "telemetry.csv", ["tick", "state", "input_q15", "output_q15", "native_output_q15"],
               [rec.tick, rec.state, rec.input_q15, rec.output_q15, native_out])
    _write_csv(out_dir / "response.csv",
               ["t_s", "shaped_cmd_q15", "shaped_x_m", "shaped_theta1_deg", "shaped_theta2_deg",
                "unshaped_cmd_q15", "unshaped_x_m", "unshaped_theta1_deg", "unshaped_theta2_deg"],
               [shaped["t_s"], shaped_cmd, shaped["x_m"], shaped["theta_deg"][:, 0], shaped["theta_deg"][:, 1],
                unshaped_cmd, unshaped["x_m"], unshaped["theta_deg"][:, 0], unshaped["theta_deg"][:, 1]])
    (out_dir / "summary.json").write_text(json.dumps({"summary": summary, "checks": {
        k: {"passed": ok, "detail": det} for k, (ok, det) in checks.items()}}, indent=2, default=float))
    e2e_report.write_report(out_dir, result, crane=crane, design=d, shaped=shaped, unshaped=unshaped,
                            timing_rep=timing_rep, extras=not args.skip_report_extras)
    return result


def format_summary(res: E2EResult) -> str:
    """The summary table printed at the end of a run."""
    s = res.summary
    sh = s["shaper"]
    rows = [
        ("board", str(s["port"])),
        ("modes (linear)", ", ".join(f"{f:.4f} Hz" for f in s["modes_hz"])),
        ("design bands", ", ".join(f"{lo:.3f}-{hi:.3f} Hz" for lo, hi in s["bands_hz"])),
        ("shaper", f"{sh['taps']} taps, {sh['duration_s']:.3f} s, worst V "
                   + ", ".join(f"{100 * v:.2f} %" for v in sh["worst_v_quantized"])),
        ("qualify time", f"{sh['qualify_ticks']} ticks"),
    ]
    for i in range(2):
        rows.append((f"link {i + 1} residual", f"unshaped {s['unshaped_as_received']['residual_deg'][i]:.2f} deg, "
                     f"shaped {s['shaped']['residual_deg'][i]:.3f} deg "
                     f"({s['residual_pct_of_unshaped'][i]:.2f} %)"))
    t = s["timing"]
    if s["delay_added_s"]["start_s"] is not None:
        rows.append(("delay added", f"{s['delay_added_s']['start_s']:.3f} s at the start (qualify), "
                     f"{s['delay_added_s']['end_s']:.3f} s at the end (qualify + shaper)"))
    rows.append(("tick handler", f"worst {t['worst_cycles']} cycles ({t['worst_instructions']} instr.) "
                 f"of {t['budget_cycles']}"))
    rows.append(("board vs native", f"{s['native_replay']['mismatches']} of {s['native_replay']['ticks']} "
                 "samples differ"))
    rows.append(("overruns", s["overruns"]["text"]))
    width = max(len(k) for k, _ in rows)
    lines = ["", "=" * 72, "Summary", "=" * 72]
    lines += [f"{k:<{width}}  {v}" for k, v in rows]
    lines.append("-" * 72)
    lines += [f"[{'PASS' if ok else 'FAIL'}] {name}: {det}" for name, (ok, det) in res.checks.items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """Entry point of ``python -m hil.e2e_run``; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        res = run(args, out=out, err=err)
    except ValueError as exc:
        print(f"error: {exc}", file=err)
        return EXIT_USAGE
    except (DeviceError, daf.FlashError, OSError, EmulatorError, BuildError) as exc:
        print(f"error: {exc}", file=err)
        return EXIT_UNAVAILABLE
    if args.json:
        print(json.dumps({"summary": res.summary, "checks": {k: {"passed": ok, "detail": d}
                                                            for k, (ok, d) in res.checks.items()}},
                         indent=2, default=float), file=out)
    else:
        print(format_summary(res), file=out)
        print(f"report: {args.out / 'README.md'}", file=out)
    return EXIT_OK if res.passed else EXIT_CHECK_FAILED


if __name__ == "__main__":
    sys.exit(main())
