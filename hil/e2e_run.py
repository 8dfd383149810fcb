"""End to end on the emulated board (or a real one): the project's main job.

One run does what a crane builder does, with every part running for real:

1. the Table 1 crane's modes (``plant.linear_modes``) and the band each mode
   sweeps with amplitude (``plant.amplitude_bands``) (:func:`design_phase`);
2. the board: QEMU ``mps2-an385`` running the firmware image (``--port emulated``,
   the default), the native board (``--emulator native``) or a real mbed
   (``--port /dev/ttyACM0``) (:func:`boot_board`, :func:`start_radio`);
3. the design library designs the shaper on the board's tick (``host.design``) and
   writes it over UART0, reads it back, commits and confirms it active
   (``host.flash``) (:func:`flash_phase`);
4. the paper's trapezoid as joystick samples at 200 Hz: through the link
   emulator's two XBee modules into the board's UART1 (emulated boards), through
   a real XBee (``--radio /dev/ttyUSB0``) or, with neither, as the protocol's
   bench JOYSTICK command (:func:`record_move`; phases 2 to 4 are :func:`on_board`);
   with ``--joystick adc`` (emulated boards) the paper's own wiring instead: an analog
   stick on the remote module's AD0, sampled by that module (IR 5 ms, IT 1, 10-bit, ADC
   noise) and delivered as I/O sample frames, both modules with AES (EE 1, the same KY),
   the board paired with the remote and its table calibrated from readings of the stick
   (:class:`AdcStick`, :func:`adc_calibration`);
5. the board's per-tick telemetry (state, input, output) is recorded over UART0;
   the recorded input sequence is replayed through the native build of the same
   C sources (``hil.firmware``) and the two outputs compared sample for sample
   (:func:`replay_phase`);
6. the recorded output drives the multibody crane model; residual swing shaped
   versus unshaped per link (:func:`simulate_crane`); then (with a radio) the same trapezoid at
   35 deg on the bridge and the trolley at once: every axis's telemetry, board against native
   on every axis, the payload in three dimensions (:func:`two_axis_phase`, issue 15);
7. the tick handler's cycle budget on the LPC1768 ELF (``hil.timing``)
   (:func:`timing_phase`);
8. a summary table on stdout and a report folder (Markdown, plots, CSV)
   (:func:`summarize`, :func:`check_run`, :func:`write_report_folder`).

Command line::

    python -m hil.e2e_run                      # QEMU board, report in ./report
    python -m hil.e2e_run --port /dev/ttyACM0  # a real mbed LPC1768
    python -m hil.e2e_run --emulator native -o /tmp/report
    python -m hil.e2e_run --joystick adc       # the XBee-ADC joystick of the paper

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
from typing import Any, Callable, Sequence, TextIO

import numpy as np

from crane_shaper import add_version_argument
from crane_shaper.vocab import add_flag
from crane_shaper.build import BuildError
from crane_shaper.outputs import OutputError, check_output_dir, writing
from host import joystick_profiles
from crane_shaper.crane_args import add_crane_arguments, crane_from_args
from host.design import (DEFAULT_CRANE, DEFAULT_INSENSITIVITY, DEFAULT_MAX_AMPLITUDE_DEG, Design,
                         DesignSpec, TableTooLarge, check_fits, design, limits_from_info,
                         spec_for_crane)
from host.design import summary as design_summary
from host.device import Device, DeviceError
from host.emulated import EmulatorError
from host.flash import FlashError, flash_device
from host.wire import AXIS_NAMES, BOARD_FACTS, STATE_NAMES, STATES
from hil import host_stalls
from host.family import DEFAULT_ENVELOPE_AMPLITUDE_DEG

#: Ticks per second of the board the main job runs on (QEMU mps2-an385, wire.json boards).
TICK_RATE_HZ: float = 1e6 / BOARD_FACTS["MPS2_AN385"].tick_us
#: The LPC1768 tick's cycle budget, for a timing report that lacks it.
_LPC1768_BUDGET_CYCLES: int = BOARD_FACTS["LPC1768"].cycles_per_tick

#: How long the crane is watched once the board's output is back at 0 (s): the residual swing
#: is the peak over this window. The unshaped Table 1 crane's link 2 peaks 5.0 s after the stop
#: (23.61 deg, the errata's 23.6; 23.37 within 2.5 s). The tail of a recording is the shaper's
#: duration plus this, not the qualify time: stops never wait for it (it was qualify + shaper +
#: 1 s while the qualify time defaulted to the shaper's duration, 3.42 s: 23.52 deg).
RESIDUAL_WINDOW_S = 4.5
EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_USAGE = 2
EXIT_UNAVAILABLE = 4


@dataclass
class Recording:
    """Per-tick telemetry recorded from a board: tick numbers, Q15 values, and the table of the
    set in force and the rope fault state after each tick (wire.json TELEMETRY_SAMPLE)."""

    tick: np.ndarray
    state: np.ndarray
    input_q15: np.ndarray
    output_q15: np.ndarray
    joystick_sent: np.ndarray          #: the samples the joystick source sent, one per 5 ms
    table_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))
    rope_fault: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))
    #: every axis's state, input and output per tick ((n, axes); column 0 = the fields above)
    state_axes: np.ndarray = field(default_factory=lambda: np.zeros((0, 1), dtype=np.uint8))
    input_axes: np.ndarray = field(default_factory=lambda: np.zeros((0, 1), dtype=np.int16))
    output_axes: np.ndarray = field(default_factory=lambda: np.zeros((0, 1), dtype=np.int16))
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


#: The two-axis move (issue 15): the paper's trapezoid along this heading from the bridge's x
#: axis, bridge = v cos, trolley = v sin.
TWO_AXIS_HEADING_DEG = 35.0


def two_axis_profile(full_speed_mps: float = 1.0, lead_s: float = 0.5) -> np.ndarray:
    """The paper's trapezoid along :data:`TWO_AXIS_HEADING_DEG` as (n, 3) Q15 joystick samples
    at 200 Hz (bridge, trolley, hoist 0), after ``lead_s`` seconds of zeros
    (``host.joystick_profiles.diagonal``)."""
    return np.asarray(joystick_profiles.diagonal(TICK_RATE_HZ, angle_deg=TWO_AXIS_HEADING_DEG,
                                                 full_speed_mps=full_speed_mps, lead_s=lead_s), dtype=np.int16)


#: The emulated analog stick (``--joystick adc``): its reading at rest and its travel each way as
#: fractions of VREF (a potentiometer stick whose rest is not mid-scale), the remote's ADC noise
#: (rms LSB), its sample period IR (ms, one tick) and samples per packet IT, and the AES key both
#: emulated modules share.
ADC_STICK_REST_FRAC = 0.49
ADC_STICK_TRAVEL_FRAC = 0.42
ADC_NOISE_LSB = 0.5
ADC_IR_MS = 5
ADC_IT = 1
ADC_AES_KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")
#: The deadband around the calibrated centre, in noise sigmas (plus the 1-LSB quantization).
ADC_DEADBAND_SIGMA = 4.0


@dataclass
class AdcStick:
    """The analog stick on the remote's AD0 and its enable (held) and stop (not pressed) lines,
    as a pin model of the link emulator (``XBeePair.set_pins``): at rest until :meth:`play`
    starts a Q15 profile at 200 Hz at emulator time ``t0_s``; a Q15 value q puts the stick at
    ``rest + q / 32767 x travel`` of VREF. Example: ``AdcStick()(0.0) == ([0.49], 0)``.
    """

    rest_frac: float = ADC_STICK_REST_FRAC
    travel_frac: float = ADC_STICK_TRAVEL_FRAC
    profile: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int16))
    t0_s: float = 0.0
    frac_override: float | None = None

    def play(self, profile: np.ndarray, t0_s: float) -> None:
        """Move the stick through ``profile`` (Q15 per 5 ms) from emulator time ``t0_s``."""
        self.profile, self.t0_s = np.asarray(profile, dtype=np.int16), float(t0_s)

    def __call__(self, t_s: float) -> tuple[list[float], int]:
        from host.adc_joystick import dio_word

        if self.frac_override is not None:
            return [self.frac_override], dio_word(True, False)
        k = int(np.floor((t_s - self.t0_s) * TICK_RATE_HZ))
        q = int(self.profile[k]) if 0 <= k < self.profile.size else 0
        return [self.rest_frac + q / 32767.0 * self.travel_frac], dio_word(True, False)


def adc_readings(frac: float, seconds: float = 0.5, *, seed: int = 0) -> np.ndarray:
    """The remote's own 10-bit readings of a stick held at ``frac`` of VREF for ``seconds``
    (the link emulator's sampling module in its discrete-event form, ADC noise
    :data:`ADC_NOISE_LSB`): what a technician reads with a PC-side module while calibrating."""
    from host import xbee
    from host.link.pair import XBeePair

    p = XBeePair(api_mode=2)
    for name, v in (("D0", 2), ("IT", 10), ("DH", p.b.params["SH"]), ("DL", p.b.params["SL"]), ("IR", 1)):
        p.set_param("a", name, v)
    p.set_pins("a", lambda t: ([frac], 0), noise_lsb=ADC_NOISE_LSB, seed=seed)
    parser = xbee.FrameParser(api_mode=2)
    vals: list[int] = []
    for t in np.arange(0.01, seconds + 1e-9, 0.01):
        for fd in parser.feed(p.read("b", float(t))):
            vals += xbee.IoSamples.from_bytes(xbee.parse_frame(fd).data).analog(0)
    return np.asarray(vals)


def adc_calibration(stick: AdcStick) -> tuple[Any, int]:
    """The calibration steps of ``docs/real-board.md`` on the emulated stick: readings at rest
    and held at both ends (:func:`adc_readings`), centre and span from them
    (``host.adc_joystick.calibrate``), and a deadband of :data:`ADC_DEADBAND_SIGMA` noise sigmas
    of the rest readings plus one LSB, in Q15. Returns (the calibration, deadband_q15)."""
    from host.adc_joystick import calibrate

    rest = adc_readings(stick.rest_frac, seed=1)
    low = adc_readings(stick.rest_frac - stick.travel_frac, seed=2)
    high = adc_readings(stick.rest_frac + stick.travel_frac, seed=3)
    cal = calibrate(rest, low, high)
    deadband = int(np.ceil((ADC_DEADBAND_SIGMA * float(rest.std()) + 1.0) * 32767 / cal.span_lsb))
    return cal, deadband


def _samples_to_recording(samples: list[dict[str, Any]], sent: np.ndarray) -> Recording:
    from host.wire import telemetry_axes

    tick = np.array([s["tick"] for s in samples], dtype=np.uint32)
    order = np.argsort(tick, kind="stable")
    pick = lambda key, dt: np.array([samples[i][key] for i in order], dtype=dt)  # noqa: E731
    axes = np.array([telemetry_axes(samples[i]) for i in order], dtype=np.int32).reshape(len(order), -1, 3)
    return Recording(tick=tick[order], state=pick("state", np.uint8), input_q15=pick("input", np.int16),
                     output_q15=pick("output", np.int16), joystick_sent=sent,
                     table_index=pick("table_index", np.uint8), rope_fault=pick("rope_fault", np.uint8),
                     state_axes=axes[:, :, 0].astype(np.uint8), input_axes=axes[:, :, 1].astype(np.int16),
                     output_axes=axes[:, :, 2].astype(np.int16))


def poll_board_ticks(dev: Device, samples: list[dict[str, Any]], ticks: int, timeout_s: float,
                     during: Callable[[], None] | None = None) -> int:
    """Poll ``dev`` until its telemetry (appended to ``samples``) has advanced ``ticks`` board
    ticks, or ``timeout_s`` seconds of host time have passed (a guard against a board that
    stopped); returns the ticks it advanced. ``during`` is called between polls.

    The board's ticks, not the host's seconds: an emulated board keeps the host's time and loses
    the ticks that fall due while the host keeps it waiting for a CPU, so a tail timed in host
    seconds can end before the board has finished the move (seen beside loaded test runs: the
    board ran 40 % of the ticks, the recording stopped mid-shaper).
    """
    start = samples[-1]["tick"] if samples else None
    advanced = 0
    deadline = time.monotonic() + timeout_s
    while advanced < ticks and time.monotonic() < deadline:
        dev.poll(0.02 if during is not None else 0.05)
        if during is not None:
            during()
        if samples:
            if start is None:
                start = samples[0]["tick"]
            advanced = int(samples[-1]["tick"]) - int(start)
    return advanced


def record_move(dev: Device, profile: np.ndarray, *, radio_port: str | None, api_mode: int,
                tail_s: float, out: TextIO, dest64: int | None = None,
                adc: tuple[Any, AdcStick] | None = None,
                during: Callable[[float | None], None] | None = None) -> Recording:
    """Stream telemetry from ``dev`` while ``profile`` is sent at 200 Hz, then ``tail_s`` more
    of the board's own time (its ticks, :func:`poll_board_ticks`).

    With ``adc`` = (the link emulator, its :class:`AdcStick`) the stick plays the profile on
    the sampling remote's AD0 (the board already paired with that remote). Else with
    ``radio_port`` the samples go out as XBee API frames through that module
    (``host.joystick.JoystickSender``), unicast to ``dest64`` (the board's module), and the
    board is first paired with that module's own address (SH:SL, PAIR_SET): only the paired
    remote drives. Without, as bench JOYSTICK requests on ``dev`` (an unpaired board only: a
    paired one refuses them, ValueError). ``during`` (a PLC's work, e.g. posting the rope
    length) is called between the polls, from before the move to the end of the tail, with the
    seconds since the profile's first sample went out (None before).
    """
    from host.joystick import JoystickSender

    samples: list[dict[str, Any]] = []
    dev.on_telemetry = samples.append
    t_start: list[float] = []

    def hook() -> None:
        if during is not None:
            during(time.monotonic() - t_start[0] if t_start else None)

    dev.reset_counters()
    dev.telemetry(True, 1)
    idle_end = time.monotonic() + 0.3                # a run of idle ticks before the move
    while time.monotonic() < idle_end:
        dev.poll(0.02)
        hook()
    sender_counters: dict[str, Any] = {}
    if adc is not None:
        emu, stick = adc
        t0 = emu.now_s() + 0.05
        stick.play(profile, t0)                     # read by the emulator thread from t0 on
        end = time.monotonic() + len(profile) / TICK_RATE_HZ + 0.1
        while time.monotonic() < end:
            dev.poll(0.02)
        c = emu.counters()["a"]
        sender_counters = {"sent": len(profile), "via": "XBee I/O samples (AD0)",
                           "io_samples": c["io_samples"], "io_packets": c["io_packets"],
                           "io_busy_dropped": c["io_busy_dropped"], "noise_lsb": ADC_NOISE_LSB}
    elif radio_port is not None:
        if dest64 is None:
            raise ValueError("the joystick samples need the board's XBee address (--radio-dest64)")
        sender = JoystickSender(radio_port, api_mode=api_mode, want_status=True, dest64=dest64)
        remote = int.from_bytes(sender.query("SH") + sender.query("SL"), "big")
        dev.pair_set(remote)                      # at rest, before the move: a fresh session drives
        print(f"paired the board with the joystick module {remote:016X}; samples to {dest64:016X}", file=out)
        worker = threading.Thread(target=sender.run, args=(profile.tolist(), TICK_RATE_HZ),
                                  name="joystick", daemon=True)
        hook()
        t_start.append(time.monotonic())
        worker.start()
        while worker.is_alive():
            dev.poll(0.02)
            hook()
        sender.drain(0.1)
        sender_counters = sender.counters.as_dict()
        sender.close()
    else:
        if dev.pair_get()["paired"]:
            raise ValueError("the board is paired with a remote, so it refuses the bench JOYSTICK: drive it "
                             "through --radio, or unpair it first (python -m host.pair --port ... --clear)")
        t0 = time.monotonic()
        t_start.append(t0)
        late = 0
        for k, v in enumerate(profile):
            wait = t0 + k / TICK_RATE_HZ - time.monotonic()
            if wait > 0:
                dev.poll(wait)
            elif wait < -1.0 / TICK_RATE_HZ:
                late += 1
            dev.joystick(int(v), wait=False)     # on absolute deadlines, no round trip each
            if k % 4 == 0:
                hook()
        dev.poll(0.1)
        sender_counters = {"sent": int(profile.size), "via": "JOYSTICK command", "late": late,
                           "replies": dev.unawaited_replies}
    poll_board_ticks(dev, samples, int(round(tail_s * TICK_RATE_HZ)), timeout_s=10.0 * tail_s + 5.0,
                     during=hook if during is not None else None)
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
    p.add_argument("--radio-dest64", default=None, type=lambda t: int(t, 16),
                   help="with --radio: the board's XBee module, 64-bit hex (SH:SL); the samples go "
                        "unicast to it and the board is paired with the --radio module")
    add_crane_arguments(p, default_preset=DEFAULT_CRANE, what="the crane to design for and simulate")
    add_flag(p, "insensitivity", type=float, default=DEFAULT_INSENSITIVITY,
             help="widen each mode's amplitude band to [(1-I/2) low, (1+I/2) high] "
                  f"(default {DEFAULT_INSENSITIVITY:g}, the design default of host.design)")
    add_flag(p, "max_amplitude_deg", default=None,
             help="largest swing the amplitude bands cover, deg "
                  f"(default {DEFAULT_MAX_AMPLITUDE_DEG:g}, the design default of host.design; a crane with an "
                  f"envelope: {DEFAULT_ENVELOPE_AMPLITUDE_DEG:g}, host.family)")
    add_flag(p, "full_speed_mps", default=None,
             help="trolley speed at full joystick, m/s (default 1, the paper's trapezoid; a crane with an "
                  "envelope: the crane file's)")
    p.add_argument("--joystick", choices=("frames", "adc"), default="frames",
                   help="frames: the joystick program's data frames (default); adc: the paper's analog "
                        "stick on the remote XBee's AD0, sampled by the module (I/O sample frames, AES; "
                        "emulated boards only)")
    p.add_argument("--seed", type=int, default=1, help="seed of the radio channel model")
    p.add_argument("--loss", type=float, default=0.0, help="random frame loss of the radio channel (0..1)")
    p.add_argument("--api-mode", type=int, choices=(1, 2), default=None,
                   help="API mode of the PC-side XBee module given with --radio (default: the board's, "
                        "from its INFO reply)")
    add_flag(p, "output", type=Path, default=Path("report"), help="report folder (default ./report)")
    p.add_argument("--skip-report-extras", action="store_true",
                   help="leave out the slow report figures (maps, paper audit)")
    add_flag(p, "json", help="print the summary as one JSON object on stdout")
    return p


def _mode_band_lines(modes: Any, bands: Sequence[Any]) -> list[str]:
    lines = []
    for i, f in enumerate(modes.frequencies_hz):
        lines.append(f"mode {i + 1}: {float(f):.4f} Hz (linear), ratio {float(modes.mode_ratios[i]):+.3f}")
    for b in bands:
        lines.append(f"design band: {b.low_hz:.3f}-{b.high_hz:.3f} Hz")
    return lines


@dataclass
class BoardRun:
    """What the board phases produced: the design flashed, its sequence and table bytes,
    the board's name and API mode (from INFO), the joystick samples, the tail recorded after
    them (s of board time) and the recording."""

    design: Design
    sequence: int
    table: bytes
    board_name: Any
    board_api_mode: int
    profile: np.ndarray
    tail_s: float
    rec: Recording
    overruns: dict[str, Any]
    stalls: Any  # hil.host_stalls.HostStalls | None
    profile2: np.ndarray | None = None   #: the two-axis move's samples ((n, 3)), when it ran
    rec2: Recording | None = None


@dataclass
class CraneRuns:
    """The crane driven three ways over the same ticks (see :func:`simulate_crane`): the
    commands (Q15 per tick), the responses and their swing metrics, the residual swing
    shaped as a percentage of received-unshaped per link, and the delay the shaper added."""

    shaped_cmd: np.ndarray
    unshaped_cmd: np.ndarray
    received_cmd: np.ndarray
    shaped: dict[str, np.ndarray]
    unshaped: dict[str, np.ndarray]
    received: dict[str, np.ndarray]
    m_shaped: dict[str, Any]
    m_unshaped: dict[str, Any]
    m_received: dict[str, Any]
    residual_pct: list[float]
    delay: dict[str, float | None]


def check_args(args: argparse.Namespace) -> None:
    """Reject out-of-range arguments of ``python -m hil.e2e_run`` (ValueError names the flag)."""
    if not 0.0 <= args.loss < 1.0:
        raise ValueError(f"--loss: a probability in [0, 1), got {args.loss}")
    from plant.description import RANGES   # the crane file's range of the same number

    lo, hi = RANGES["full_speed_mps"]
    if args.full_speed_mps is not None and not lo <= args.full_speed_mps <= hi:
        raise ValueError(f"--full-speed-mps: must be in [{lo:g}, {hi:g}] m/s, got {args.full_speed_mps}")
    if args.joystick == "adc" and (args.port != "emulated" or args.radio is not None):
        raise ValueError("--joystick adc: the sampling remote is emulated; it needs --port emulated "
                         "and no --radio (a real remote: docs/real-board.md)")


def design_phase(args: argparse.Namespace, crane: Any = None) -> tuple[Any, Any, DesignSpec]:
    """Phase 1, what to design for: the crane (``crane``, or the preset or TOML file ``args``
    name), its linear modes (``plant.linear_modes``) and the design spec from its amplitude bands
    (``host.design.spec_for_crane``: ``--insensitivity``, ``--max-amplitude-deg``, None:
    host.design's default). Returns (crane, modes, spec); ValueError for a bad crane or parameter."""
    import plant

    if crane is None:
        crane, _ = crane_from_args(args)
    modes = plant.linear_modes(crane)
    amp = DEFAULT_MAX_AMPLITUDE_DEG if args.max_amplitude_deg is None else args.max_amplitude_deg
    spec = spec_for_crane(crane, insensitivity=args.insensitivity, max_amplitude_deg=amp)
    return crane, modes, spec


def boot_board(args: argparse.Namespace, out: TextIO) -> tuple[Any, str]:
    """Phase 2, the board: start the emulated one (``--port emulated``) or name the real
    one. Returns (the emulated board or None, its protocol port)."""
    if args.port == "emulated":
        from host.emulated import start_emulated

        board = start_emulated(args.emulator)
        print(f"board: emulated {args.emulator}, protocol {board.port}, radio UART {board.radio_port}",
              file=out)
        return board, board.port
    print(f"board: {args.port}", file=out)
    return None, args.port


def start_radio(args: argparse.Namespace, board: Any, board_api_mode: int,
                out: TextIO) -> tuple[Any, str | None, int]:
    """Phase 2, the radio: for an emulated board with a radio UART, the link emulator's two
    XBee modules (both in the board's API mode) between a joystick pty and that UART;
    otherwise ``--radio`` (a real module, in ``--api-mode`` or the board's) or none.
    Returns (the link emulator or None, the joystick module's port or None, its API mode)."""
    api_mode = board_api_mode if args.api_mode is None else args.api_mode
    if board is None or board.radio_port is None:
        return None, args.radio, api_mode
    from host.channel import Channel
    from host.link_emulator import LinkEmulator

    # both emulated modules in the board's API mode (it reports it in INFO)
    emu = LinkEmulator(a="pty", b=f"open:{board.radio_port}",
                       channel=Channel(seed=args.seed, loss=args.loss), api_mode=board_api_mode)
    if getattr(args, "joystick", "frames") == "adc":
        configure_adc_remote(emu)
    emu.start()
    radio = emu.endpoints["a"]
    print(f"radio: link emulator (API mode {board_api_mode}), joystick module on {radio}", file=out)
    return emu, radio, board_api_mode


def configure_adc_remote(emu: Any) -> None:
    """Module "a" of the link emulator as the paper's remote: AD0 an ADC input (D0 = 2), the
    enable and stop lines digital inputs (wire.json ``radio.io_sample``), IR and IT, the board's
    module as its destination (DH:DL), and AES on both modules with one key (EE 1, KY). The
    AT settings of ``docs/real-board.md`` for a real remote."""
    from host.adc_joystick import ENABLE_DIO, STOP_DIO

    pair = emu.pair
    for side in ("a", "b"):
        pair.set_param(side, "EE", 1)
        pair.set_param(side, "KY", ADC_AES_KEY)
    for name, v in (("D0", 2), (f"D{ENABLE_DIO}", 3), (f"D{STOP_DIO}", 3), ("IT", ADC_IT),
                    ("DH", pair.b.params["SH"]), ("DL", pair.b.params["SL"]), ("IR", ADC_IR_MS)):
        pair.set_param("a", name, v)


def board_module_addr64(args: argparse.Namespace, emu: Any) -> int | None:
    """The board's XBee module address the joystick samples go to: the link emulator's module
    b (host.link.module DEFAULT_SH:DEFAULT_SL), else ``--radio-dest64``."""
    if emu is not None:
        from host.link.module import DEFAULT_SH, DEFAULT_SL

        return (DEFAULT_SH << 32) | DEFAULT_SL["b"]
    return getattr(args, "radio_dest64", None)


def flash_phase(dev: Device, info: dict[str, Any], spec: DesignSpec, out: TextIO,
                err: TextIO, *, table_fields: dict[str, int] | None = None) -> tuple[Design, int, bytes]:
    """Phase 3, design and flash: the shaper on the board's own tick and limits (its INFO),
    checked to fit, summarised on ``out``, then written, read back, committed and confirmed
    active (``host.flash.flash_device``); ``table_fields`` set other table fields
    (``Design.with_table``: the ADC calibration and deadband). Returns (design, sequence, the
    table's bytes)."""
    limits = limits_from_info(info)
    d = design(spec, limits)
    if table_fields:
        d = d.with_table(**table_fields)
    check_fits(d, limits)
    print(design_summary(d), file=out)
    sequence = flash_device(dev, d, out=out, err=err)
    return d, sequence, d.encode(sequence)


def on_board(args: argparse.Namespace, spec: DesignSpec, out: TextIO, err: TextIO) -> BoardRun:
    """Phases 2 to 5 on the board: boot it (:func:`boot_board`) and its radio
    (:func:`start_radio`), design and flash (:func:`flash_phase`), drive the paper's
    trapezoid through the radio and record the telemetry (:func:`record_move`). The board
    and the link emulator are stopped whatever happens."""
    board = None
    emu = None
    try:
        board, port = boot_board(args, out)
        with Device(port, timeout_s=1.0, retries=5) as dev:
            info = dev.info()
            board_api_mode = int(info["radio_api_mode"])
            emu, radio, api_mode = start_radio(args, board, board_api_mode, out)
            board_name = info["board"]
            adc = None
            table_fields: dict[str, int] = {}
            if getattr(args, "joystick", "frames") == "adc" and emu is not None:
                stick = AdcStick()
                cal, deadband = adc_calibration(stick)
                table_fields = {"adc_centre_lsb": cal.centre_lsb, "adc_span_lsb": cal.span_lsb,
                                "deadband_q15": deadband}
                print(f"joystick: XBee ADC on AD0, calibrated centre {cal.centre_lsb} LSB, span "
                      f"{cal.span_lsb} LSB, deadband {deadband} Q15; AES on", file=out)
                adc = (emu, stick)
            d, sequence, table = flash_phase(dev, info, spec, out, err, table_fields=table_fields)
            if adc is not None:
                dev.pair_set(emu.pair.a.addr64)                     # only the remote drives
                emu.set_pins("a", adc[1], noise_lsb=ADC_NOISE_LSB, seed=args.seed)
            tail_s = d.last_delay_ticks / TICK_RATE_HZ + RESIDUAL_WINDOW_S
            profile = operator_profile(args.full_speed_mps)
            # The emulator's CPU waits while the move runs say whose the board's overruns are
            # (hil.host_stalls); record_move resets the counters at its start. Sampled every 4
            # ticks, not every tick: the monitor shares this process with the joystick sender
            # and the link emulator, whose own lateness breaks the radio link on a busy host.
            with host_stalls.StallMonitor(board.process.pid if board is not None else None,
                                          1.0 / TICK_RATE_HZ, interval_s=4.0 / TICK_RATE_HZ) as monitor:
                rec = record_move(dev, profile, radio_port=radio, api_mode=api_mode, tail_s=tail_s, out=out,
                                  dest64=board_module_addr64(args, emu), adc=adc)
            if emu is not None:
                rec.link_counters = emu.counters()
            profile2 = rec2 = None
            if radio is not None and adc is None:     # the two-axis move, over the same radio
                profile2 = two_axis_profile(args.full_speed_mps)
                print(f"two-axis move: the trapezoid at {TWO_AXIS_HEADING_DEG:g} deg (bridge and trolley)", file=out)
                rec2 = record_move(dev, profile2, radio_port=radio, api_mode=api_mode, tail_s=tail_s, out=out,
                                   dest64=board_module_addr64(args, emu))
    finally:
        if emu is not None:
            emu.stop()
        if board is not None:
            board.close()
    stalls = monitor.result()
    overruns = host_stalls.attribute_overruns(rec.status.get("overruns"), stalls, emulated=board is not None)
    return BoardRun(design=d, sequence=sequence, table=table, board_name=board_name,
                    board_api_mode=board_api_mode, profile=profile, tail_s=tail_s, rec=rec,
                    overruns=overruns, stalls=stalls, profile2=profile2, rec2=rec2)


def two_axis_phase(br: BoardRun, crane: Any, full_speed_mps: float) -> dict[str, Any] | None:
    """The two-axis move's checks (issue 15): the board's recorded input of every axis replayed
    through the native build (``Firmware.tick_many_axes``, the same table) against the board's
    output of every axis, sample for sample; then the payload in three dimensions
    (``plant.spatial.SpatialCrane``) driven by the board's x and y outputs, and by the input it
    accepted (the unshaped run of exactly what it shaped): the residual of each link in each
    direction after the last command, in % of the unshaped. None when the move did not run."""
    from hil.axes import drive_spatial, residual_by_direction
    from hil.firmware import Firmware, accepted_input

    rec = br.rec2
    if rec is None or rec.input_axes.shape[0] == 0:
        return None
    fw = Firmware(api_mode=br.board_api_mode)
    fw.load_table(br.table)
    native = fw.tick_many_axes(rec.input_axes)
    mism = [int(np.count_nonzero(native[:, a] != rec.output_axes[:, a])) for a in range(rec.output_axes.shape[1])]
    q = br.design.qualify_ticks
    moving = np.flatnonzero(np.any(rec.output_axes[:, :2] != 0, axis=1))
    end = int(moving[-1]) + 1 if moving.size else 0
    shaped_cmd = rec.output_axes[:, :2]
    unshaped_cmd = np.stack([accepted_input(rec.input_axes[:, a], q) for a in (0, 1)], axis=1)
    residual, reference = (residual_by_direction(drive_spatial(crane, cmd, full_speed_mps=full_speed_mps)[2][end:])
                           for cmd in (shaped_cmd, unshaped_cmd))
    pct = {k.replace("_deg", "_pct"): 100.0 * residual[k] / reference[k] for k in residual if reference[k] > 0}
    return {"heading_deg": TWO_AXIS_HEADING_DEG, "ticks": int(rec.tick.size), "missing": rec.gaps,
            "axes": int(rec.output_axes.shape[1]), "native_mismatches": mism, "residual_deg": residual,
            "unshaped_deg": reference, "residual_pct": pct,
            "moved": [int(np.count_nonzero(rec.output_axes[:, a])) for a in range(rec.output_axes.shape[1])]}


def replay_phase(br: BoardRun) -> tuple[np.ndarray, int]:
    """Phase 5, replay: the recorded input through the native build of the same C sources
    with the same table (:func:`replay_native`). Returns (native outputs, the number of
    ticks whose output differs from the board's)."""
    native_out = replay_native(br.table, br.rec.input_q15, api_mode=br.board_api_mode)
    return native_out, int(np.count_nonzero(native_out != br.rec.output_q15))


def simulate_crane(crane: Any, rec: Recording, profile: np.ndarray, tail_s: float,
                   full_speed_mps: float, qualify_ticks: int) -> CraneRuns:
    """Phase 6, simulate: the multibody crane from rest, over the same number of ticks.

    ``shaped`` = the board's recorded output, tick by tick; ``unshaped`` = the operator's
    samples straight to the servo (the paper's trapezoid exactly), the reference the
    errata's 15.1 / 23.6 deg are for; ``received`` = the input as the board accepted it
    from the radio (with the emulated link's timing jitter: a sample late or twice; minus
    the runs shorter than ``qualify_ticks``, which the board zeroes: a tap, or the start of
    a move that a link dropout broke off, as a loaded host can make happen), straight to
    the servo: the unshaped run of exactly the input the shaper filtered, so the residual
    ratio measures the shaper, not the link (with the raw received input, a dropout 60
    ticks into the move took a 3.0 % ratio to 5.1 %; with the accepted input 3.6 %). Time 0 of every run is the
    first tick with input (the board's output is zero before); the runs cover the move and
    the ``tail_s`` seconds the recording was meant to hold, or the recording if longer.
    """
    nz_in = np.flatnonzero(rec.input_q15)
    start = int(nz_in[0]) if nz_in.size else 0
    # The crane runs over the move and the tail the recording was meant to hold, however many
    # ticks the host let the board run meanwhile: a loaded host loses ticks, and a shorter window
    # finds a smaller residual swing (the unshaped link 2 fell to 23.37 deg from the errata's 23.6).
    move_ticks = profile.size - int(np.flatnonzero(profile)[0])
    n = int(max(rec.output_q15.size - start, move_ticks + round(tail_s * TICK_RATE_HZ)))
    shaped_cmd = _pad(rec.output_q15[start:], n)
    unshaped_cmd = _pad(profile[np.flatnonzero(profile)[0]:], n)
    from hil.firmware import accepted_input

    received_cmd = _pad(accepted_input(rec.input_q15, qualify_ticks)[start:].astype(np.int16), n)
    nz_out = np.flatnonzero(rec.output_q15)
    delay = {"start_s": (int(nz_out[0]) - start) / TICK_RATE_HZ if nz_out.size else None,
             "end_s": (int(nz_out[-1]) - int(nz_in[-1])) / TICK_RATE_HZ if nz_out.size and nz_in.size else None}
    shaped = crane_response(crane, shaped_cmd, full_speed_mps)
    unshaped = crane_response(crane, unshaped_cmd, full_speed_mps)
    received = crane_response(crane, received_cmd, full_speed_mps)
    m_sh = swing_metrics(shaped, shaped_cmd)
    m_un = swing_metrics(unshaped, unshaped_cmd)
    m_rx = swing_metrics(received, received_cmd)
    residual_pct = [100.0 * a / b if b > 0 else float("nan")
                    for a, b in zip(m_sh["residual_deg"], m_rx["residual_deg"])]
    return CraneRuns(shaped_cmd=shaped_cmd, unshaped_cmd=unshaped_cmd, received_cmd=received_cmd,
                     shaped=shaped, unshaped=unshaped, received=received, m_shaped=m_sh,
                     m_unshaped=m_un, m_received=m_rx, residual_pct=residual_pct, delay=delay)


def timing_phase(table: bytes) -> dict[str, Any]:
    """Phase 7, timing: the tick handler's cycles on the LPC1768 ELF with the flashed
    table (``hil.timing.timing_report``)."""
    from hil import timing

    return timing.timing_report(timing.ensure_lpc1768_elf(), project_table=table)


def summarize(args: argparse.Namespace, modes: Any, br: BoardRun, native_out: np.ndarray,
              mismatches: int, c: CraneRuns, timing_rep: dict[str, Any]) -> dict[str, Any]:
    """Phase 8, the summary: every figure of the run as a JSON-ready dict."""
    d, rec, sequence, board_name = br.design, br.rec, br.sequence, br.board_name
    states = rec.state
    summary: dict[str, Any] = {
        "board": board_name if board_name is not None else "?",
        "port": args.port if args.port != "emulated" else f"emulated ({args.emulator})",
        # the one key set of every JSON output (crane_shaper.vocab): modes, bands, table
        "modes": {"frequencies_hz": [float(f) for f in modes.frequencies_hz],
                  "damping_ratios": [float(z) for z in modes.damping_ratios],
                  "mode_ratios": [float(r) for r in modes.mode_ratios]},
        "bands": [b.to_dict() for b in d.spec.bands],
        "table": {"taps": d.num_taps, "duration_s": d.last_delay_ticks * d.tick_us * 1e-6,
                  "delays_ticks": [int(t) for t in d.quantized.delays_ticks],
                  "gains_q": [int(g) for g in d.quantized.gains_q],
                  "q_bits": int(d.quantized.q_bits), "tick_us": int(d.tick_us),
                  "worst_v": list(d.worst_v_quantized),
                  "qualify_ticks": d.qualify_ticks, "sequence": sequence},
        "telemetry": {"ticks": int(rec.tick.size), "missing": rec.gaps,
                      "states_seen": [STATE_NAMES.get(int(v), str(int(v))) for v in np.unique(states)]},
        "native_replay": {"ticks": int(native_out.size), "mismatches": mismatches},
        "unshaped": c.m_unshaped, "unshaped_as_received": c.m_received, "shaped": c.m_shaped,
        "delay_added_s": c.delay,
        "residual_pct_of_unshaped": c.residual_pct,
        "board_status": {k: v for k, v in rec.status.items() if k != "frame"},
        "overruns": br.overruns,
        "host_stalls": host_stalls.as_dict(br.stalls),
        "radio": {"sender": rec.sender_counters, "link": rec.link_counters},
        "joystick": {"kind": getattr(args, "joystick", "frames"), "adc_centre_lsb": d.adc_centre_lsb,
                     "adc_span_lsb": d.adc_span_lsb, "deadband_q15": d.deadband_q15},
        "timing": {"worst_instructions": timing_rep.get("worst_instructions"),
                   "worst_cycles": timing_rep.get("worst_cycles"),
                   "budget_cycles": timing_rep.get("budget_cycles"),
                   "budget_pct": timing_rep.get("budget_share_pct"),
                   "worst_cycles_16_taps": timing_rep.get("worst_cycles_16_taps")},
    }
    return summary


def check_run(summary: dict[str, Any], rec: Recording, native_out: np.ndarray, mismatches: int,
              residual_pct: list[float]) -> dict[str, tuple[bool, str]]:
    """Phase 8, the checks: each check's name -> (passed, detail)."""
    states = rec.state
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
                                     <= 0.01 * (summary["timing"]["budget_cycles"] or _LPC1768_BUDGET_CYCLES),
                                     f"worst {summary['timing']['worst_cycles']} cycles"),
    }
    return checks


def write_report_folder(args: argparse.Namespace, crane: Any, result: E2EResult, br: BoardRun,
                        native_out: np.ndarray, c: CraneRuns, timing_rep: dict[str, Any]) -> None:
    """Phase 8, the report folder ``args.output``: CSV of the run, ``summary.json``, figures,
    Markdown (``hil.e2e_report.write_report``)."""
    from hil import e2e_report

    out_dir: Path = args.output
    rec, summary, checks = br.rec, result.summary, result.checks
    shaped, unshaped, shaped_cmd, unshaped_cmd = c.shaped, c.unshaped, c.shaped_cmd, c.unshaped_cmd
    _write_csv(out_dir / "telemetry.csv", ["tick", "state", "input_q15", "output_q15", "native_output_q15"],
               [rec.tick, rec.state, rec.input_q15, rec.output_q15, native_out])
    _write_csv(out_dir / "response.csv",
               ["t_s", "shaped_cmd_q15", "shaped_x_m", "shaped_theta1_deg", "shaped_theta2_deg",
                "unshaped_cmd_q15", "unshaped_x_m", "unshaped_theta1_deg", "unshaped_theta2_deg"],
               [shaped["t_s"], shaped_cmd, shaped["x_m"], shaped["theta_deg"][:, 0], shaped["theta_deg"][:, 1],
                unshaped_cmd, unshaped["x_m"], unshaped["theta_deg"][:, 0], unshaped["theta_deg"][:, 1]])
    if br.rec2 is not None:
        r2 = br.rec2
        names = [f"{k}_{a}" for k in ("state", "input_q15", "output_q15") for a in AXIS_NAMES[:r2.output_axes.shape[1]]]
        cols = [r2.state_axes[:, a] for a in range(r2.state_axes.shape[1])] + \
               [r2.input_axes[:, a] for a in range(r2.input_axes.shape[1])] + \
               [r2.output_axes[:, a] for a in range(r2.output_axes.shape[1])]
        _write_csv(out_dir / "telemetry_two_axis.csv", ["tick"] + names, [r2.tick] + cols)
    (out_dir / "summary.json").write_text(json.dumps({"summary": summary, "checks": {
        k: {"passed": ok, "detail": det} for k, (ok, det) in checks.items()}}, indent=2, default=float))
    e2e_report.write_report(out_dir, result, crane=crane, design=br.design, shaped=shaped, unshaped=unshaped,
                            timing_rep=timing_rep, extras=not args.skip_report_extras)


def run(args: argparse.Namespace, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> E2EResult:
    """Carry out one end-to-end run: the phases of the module docstring, one function each.

    ValueError for a bad argument; ``host.device.DeviceError``, ``host.flash.FlashError``,
    ``host.design.TableTooLarge`` or OSError when the board or a tool is unavailable.
    """
    check_args(args)
    check_output_dir(args.output)
    crane, _ = crane_from_args(args)
    if getattr(crane, "envelope", None) is not None:    # the envelope's main job
        from hil import e2e_envelope

        return e2e_envelope.run(args, crane, out, err)
    if args.full_speed_mps is None:
        args.full_speed_mps = 1.0
    crane, modes, spec = design_phase(args, crane)
    br = on_board(args, spec, out, err)
    native_out, mismatches = replay_phase(br)
    c = simulate_crane(crane, br.rec, br.profile, br.tail_s, args.full_speed_mps, br.design.qualify_ticks)
    timing_rep = timing_phase(br.table)
    summary = summarize(args, modes, br, native_out, mismatches, c, timing_rep)
    two = two_axis_phase(br, crane, args.full_speed_mps)
    checks = check_run(summary, br.rec, native_out, mismatches, c.residual_pct)
    if two is not None:
        summary["two_axis"] = two
        checks["two-axis move: board == native on every axis"] = (
            sum(two["native_mismatches"]) == 0 and two["missing"] == 0 and two["moved"][0] > 0 and two["moved"][1] > 0,
            f"{two['native_mismatches']} samples differ per axis over {two['ticks']} ticks, {two['missing']} missing")
        checks["two-axis residual <= 5 % in x and y"] = (
            len(two["residual_pct"]) == 4 and all(v <= 5.0 for v in two["residual_pct"].values()),
            ", ".join(f"{k[:-4]} {v:.2f} %" for k, v in sorted(two["residual_pct"].items())))
    result = E2EResult(summary=summary, checks=checks)
    with writing(args.output):
        write_report_folder(args, crane, result, br, native_out, c, timing_rep)
    return result


def format_summary(res: E2EResult) -> str:
    """The summary table printed at the end of a run."""
    s = res.summary
    if s.get("kind") == "envelope":
        from hil import e2e_envelope

        return e2e_envelope.format_summary(res)
    sh = s["table"]
    rows = [
        ("board", str(s["port"])),
        ("modes (linear)", ", ".join(f"{f:.4f} Hz" for f in s["modes"]["frequencies_hz"])),
        ("design bands", ", ".join(f"{lo:.3f}-{hi:.3f} Hz" for lo, hi in ((b["low_hz"], b["high_hz"]) for b in s["bands"]))),
        ("shaper", f"{sh['taps']} taps, {sh['duration_s']:.3f} s, worst V "
                   + ", ".join(f"{100 * v:.2f} %" for v in sh["worst_v"])),
        ("qualify time", f"{sh['qualify_ticks']} ticks"),
    ]
    for i in range(2):
        rows.append((f"link {i + 1} residual", f"unshaped {s['unshaped_as_received']['residual_deg'][i]:.2f} deg, "
                     f"shaped {s['shaped']['residual_deg'][i]:.3f} deg "
                     f"({s['residual_pct_of_unshaped'][i]:.2f} %)"))
    t = s["timing"]
    if s["delay_added_s"]["start_s"] is not None:
        rows.append(("delay added", f"{s['delay_added_s']['start_s']:.3f} s at the start (qualify), "
                     f"{s['delay_added_s']['end_s']:.3f} s at the end (the shaper: stops never wait)"))
    rows.append(("tick handler", f"worst {t['worst_cycles']} cycles ({t['worst_instructions']} instr.) "
                 f"of {t['budget_cycles']}"))
    rows.append(("board vs native", f"{s['native_replay']['mismatches']} of {s['native_replay']['ticks']} "
                 "samples differ"))
    rows.append(("overruns", s["overruns"]["text"]))
    if "two_axis" in s:
        two = s["two_axis"]
        rows.append(("two-axis move", f"the trapezoid at {two['heading_deg']:g} deg: board vs native "
                     f"{sum(two['native_mismatches'])} of {two['ticks']} samples differ on {two['axes']} axes"))
        rows.append(("two-axis residual", ", ".join(f"{k[:-4]} {v:.2f} %" for k, v in sorted(two["residual_pct"].items()))))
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
    except OutputError as exc:   # an output that cannot be written (crane_shaper.outputs)
        print(f"error: {exc}", file=err)
        return EXIT_UNAVAILABLE
    except ValueError as exc:
        print(f"error: {exc}", file=err)
        return EXIT_USAGE
    except (DeviceError, FlashError, TableTooLarge, OSError, EmulatorError, BuildError) as exc:
        print(f"error: {exc}", file=err)
        return EXIT_UNAVAILABLE
    if args.json:
        print(json.dumps({"summary": res.summary, "checks": {k: {"passed": ok, "detail": d}
                                                            for k, (ok, d) in res.checks.items()}},
                         indent=2, default=float), file=out)
    else:
        print(format_summary(res), file=out)
        print(f"report: {args.output / 'README.md'}", file=out)
    return EXIT_OK if res.passed else EXIT_CHECK_FAILED


if __name__ == "__main__":
    sys.exit(main())
