"""``python -m host.design_and_flash``: design an input shaper and put it on the board.

The crane builder's one command. It takes the modes to cancel (from flags, from
explicit bands or from a crane description), designs a shaper on the device's
own tick and within its tap limit, quantizes it to the Q15 table the firmware
runs, prints a short summary with the verified worst residual vibration of the
*quantized* table per band, and then either

* writes it to a device over the serial protocol (``--port PATH`` or
  ``--port emulated``): write in chunks, read the staging buffer back, compare
  bytes and CRC-32, commit, and poll STATUS until the device reports the new
  sequence active;
* writes it into a firmware image (``--elf firmware.elf --output image.bin|.elf``);
* or only prints (``--dry-run``).

This module is only the command line: the flags map onto :mod:`host.design`
(spec, limits, design, fit checks, summary), :mod:`host.flash` (write, read
back, commit, confirm) and :mod:`host.image` (ELF and .bin patching), and
:data:`EXIT_CODES` maps each exception of those onto an :class:`ExitCode`.
Every failure leaves the table in force on the device as it was (the protocol
only changes it at a successful COMMIT).

Example::

    python -m host.design_and_flash --port emulated --emulator native \\
        --modes 1.10,2.82 --insensitivity 0.4 --vtol 0.05
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from enum import IntEnum
from pathlib import Path
from typing import Any, Callable, Sequence, TextIO

from crane_shaper import add_version_argument
from crane_shaper.crane_args import add_crane_arguments, load_crane_source
from crane_shaper.vocab import add_flag
from host.design import (DEFAULT_CRANE, DEFAULT_INSENSITIVITY, DEFAULT_LINK_TIMEOUT_MS,
                         DEFAULT_MAX_AMPLITUDE_DEG, DEFAULT_QUALIFY_MS, DEFAULT_VTOL, QUALIFY_SHAPER,
                         Design, DesignSpec, TableTooLarge, TargetLimits, check_fits,
                         default_limits, design_dict, design_spec,
                         limits_from_info, pct, qualify_ms_arg, summary)
from crane_shaper.outputs import OutputError, check_output_file
from host import wire
from host.actuator import RateLimitInfeasible, compensation_block
from host.device import BadDevice, Device, DeviceError, DeviceRejected, NoSuchPort, NotAnswering
from host.emulated import EmulatorError
from host.flash import FlashError, NotConfirmed, VerifyFailed, flash_device
from host.family import (DEFAULT_ENVELOPE_AMPLITUDE_DEG, DEFAULT_MAX_DURATION_RATIO, check_family_fits,
                         family_limits_from_info)
from host.image import ImageError, limits_from_elf, write_image
from host.plan import checked_design
from shapers import InfeasibleSpecError, Shaper, ShaperError


class ExitCode(IntEnum):
    """Exit status of ``python -m host.design_and_flash`` (docs/cli.md lists the same)."""

    OK = 0
    FAILED = 1
    BAD_ARGUMENTS = 2
    INFEASIBLE = 3
    NO_SUCH_PORT = 4
    NOT_ANSWERING = 5
    DEVICE_REJECTED = 6
    TOO_LARGE = 7
    VERIFY_FAILED = 8
    NOT_CONFIRMED = 9
    EMULATOR_FAILED = 10
    IMAGE_ERROR = 11
    BAD_DEVICE = 12


#: One line per exit code; docs/cli.md's table is tested against this.
EXIT_CODE_DOCS: dict[ExitCode, str] = {
    ExitCode.OK: "table designed and (unless --dry-run) written, read back, committed and confirmed active",
    ExitCode.FAILED: "an unexpected error (a bug or an I/O error not listed here)",
    ExitCode.BAD_ARGUMENTS: "a parameter is missing or out of range (the message names it)",
    ExitCode.INFEASIBLE: "no shaper within the tap and tick limits meets --vtol (prints the best worst-case V), the optimiser gave up, or no shaper keeps its steps within the crane's actuator rate limit",
    ExitCode.NO_SUCH_PORT: "the serial port does not exist or cannot be opened",
    ExitCode.NOT_ANSWERING: "the device did not answer a request after all retries",
    ExitCode.DEVICE_REJECTED: "the device refused a request (prints its wire.json error name and reason)",
    ExitCode.TOO_LARGE: "the table does not fit the device: taps, bytes, or the last delay vs. its ring",
    ExitCode.VERIFY_FAILED: "the staging buffer read back differs from the table sent, or its CRC is wrong",
    ExitCode.NOT_CONFIRMED: "the device accepted the commit but did not report the new table active in time",
    ExitCode.EMULATOR_FAILED: "--port emulated: the emulated board could not be built or started",
    ExitCode.IMAGE_ERROR: "--elf: the image lacks the table slot symbol, or the output cannot be written",
    ExitCode.BAD_DEVICE: "the device's INFO reports limits outside wire.json's info_ranges (a bad board): nothing is designed or written",
}


def _infeasible(exc: BaseException) -> str:
    best_v = exc.best_v if isinstance(exc, InfeasibleSpecError) else math.nan
    return f"spec infeasible: {exc} (best worst-case V {pct(best_v)})"


#: The one table from a library exception to the exit code and the one-line error message
#: (``error: ...`` on stderr). The first row whose class matches wins: subclasses first.
EXIT_CODES: tuple[tuple[type[Exception], ExitCode, Callable[[BaseException], str]], ...] = (
    (TableTooLarge, ExitCode.TOO_LARGE, str),
    (VerifyFailed, ExitCode.VERIFY_FAILED, str),
    (NotConfirmed, ExitCode.NOT_CONFIRMED, str),
    (FlashError, ExitCode.FAILED, str),
    (ImageError, ExitCode.IMAGE_ERROR, str),
    (EmulatorError, ExitCode.EMULATOR_FAILED, lambda e: f"emulated board: {e}"),
    (InfeasibleSpecError, ExitCode.INFEASIBLE, _infeasible),
    (RateLimitInfeasible, ExitCode.INFEASIBLE, lambda e: f"the actuator's rate limit: {e}"),
    (ShaperError, ExitCode.INFEASIBLE, lambda e: f"the design failed: {e}"),
    (NoSuchPort, ExitCode.NO_SUCH_PORT, lambda e: f"no such port: {e}"),
    (NotAnswering, ExitCode.NOT_ANSWERING, lambda e: f"device not answering: {e} (an LPC1768 whose crystal "
                                                     f"failed answers at {wire.BOARD_FACTS['LPC1768'].fault_baud} "
                                                     "baud: docs/real-board.md \"Clock fault\")"),
    (DeviceRejected, ExitCode.DEVICE_REJECTED, lambda e: f"device rejected the request: {e}"),
    (BadDevice, ExitCode.BAD_DEVICE, str),
    (DeviceError, ExitCode.FAILED, lambda e: f"device: {e}"),
    (OutputError, ExitCode.IMAGE_ERROR, str),
    (ValueError, ExitCode.BAD_ARGUMENTS, str),
)


#: Bounds of the waits (s) and tries: a silent device ends the command within
#: retries x timeout (at most 100 x 60 s), never an infinite (or NaN) wait.
MAX_TIMEOUT_S = 60.0
MAX_RETRIES = 100
MAX_CONFIRM_TIMEOUT_S = 600.0
#: The accepted --tick-us (us): the tick range a device may report (wire.json info_ranges).
_TICK_LO, _TICK_HI = wire.INFO_RANGES["tick_us"]


def _parse_floats(text: str, name: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise ValueError(f"{name}: no values given")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name}: values must be finite, got {text!r}")
    return values


def _parse_band(text: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"--band: expected LOW:HIGH in Hz, got {text!r}")
    low, high = (_parse_floats(p, "--band")[0] for p in parts)
    if not 0.0 < low <= high:
        raise ValueError(f"--band: need 0 < LOW <= HIGH (Hz), got {text!r}")
    return low, high


def _ratio_type(text: str) -> "float | None":
    if text.strip().lower() == "none":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a number >= 1 or 'none', got {text!r}") from None
    if not (math.isfinite(v) and v >= 1.0):
        raise argparse.ArgumentTypeError(f"a number >= 1 or 'none', got {text!r}")
    return v


def _qualify_type(text: str) -> "float | str":
    try:
        return qualify_ms_arg(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--qualify-ms: ")) from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m host.design_and_flash``."""
    p = argparse.ArgumentParser(
        prog="python -m host.design_and_flash",
        description="Design an input shaper for the crane and write it to the board "
                    "(or into a firmware image).",
        epilog="Exit codes: " + "; ".join(f"{c.value} {c.name}" for c in ExitCode),
    )
    add_version_argument(p)
    src = p.add_argument_group(
        "what to cancel (at most one of --modes, --band, --crane/--preset, --shaper; none: --preset "
        f"{DEFAULT_CRANE}). Design defaults, the same in every tool: --insensitivity "
        f"{DEFAULT_INSENSITIVITY:g} --max-amplitude-deg {DEFAULT_MAX_AMPLITUDE_DEG:g} --vtol {DEFAULT_VTOL:g}")
    add_flag(src, "modes", help="mode frequencies in Hz, comma separated, e.g. 1.10,2.82")
    src.add_argument("--band", action="append", metavar="LOW:HIGH",
                     help="a frequency band in Hz to suppress; repeat per band")
    src.add_argument("--shaper", type=Path, metavar="FILE",
                     help="a shaper JSON (python -m shapers design ... -o FILE) instead of a "
                          "design: quantized to the device's tick, checked to fit and against "
                          "--vtol on the bands the file stores")
    add_crane_arguments(src, default_preset=None,
                        what="the crane whose modes and amplitude bands (plant) to cancel")
    add_flag(src, "insensitivity", type=float, default=None,
             help="band width I around each mode, [(1-I/2) f, (1+I/2) f], widening the "
                  f"amplitude bands of a crane (default {DEFAULT_INSENSITIVITY:g}; not with --band)")
    add_flag(src, "max_amplitude_deg", default=None,
             help="with a crane: the largest swing (deg) the amplitude bands cover "
                  f"(default {DEFAULT_MAX_AMPLITUDE_DEG:g}; a crane with an envelope: {DEFAULT_ENVELOPE_AMPLITUDE_DEG:g})")
    src.add_argument("--damping", default=None, help="damping ratio, one value or one per mode/band "
                                                     "(default 0)")
    add_flag(src, "vtol", default=DEFAULT_VTOL,
             help=f"tolerated residual vibration, a fraction (0.05 = 5 %%; default {DEFAULT_VTOL:g})")
    des = p.add_argument_group("table")
    des.add_argument("--max-taps", type=int, default=None,
                     help="at most this many taps (default and upper bound: the device's max_taps)")
    add_flag(des, "qualify_ms", default=DEFAULT_QUALIFY_MS, type=_qualify_type, metavar="MS|shaper",
             help=f"activations shorter than this (ms) are spurious; every start waits it less one "
                  f"tick (default {DEFAULT_QUALIFY_MS:g} ms; must be above --link-timeout-ms, or 0; "
                  f"'{QUALIFY_SHAPER}': the paper's rule, the shaper's duration)")
    des.add_argument("--deadband", type=float, default=0.0,
                     help="joystick deadband, fraction of full speed (default 0)")
    des.add_argument("--adc-centre-lsb", type=int, default=0,
                     help="XBee I/O-sample joystick: the remote's 10-bit AD0 reading at rest (LSB; "
                          "docs/real-board.md; default 0 with --adc-span-lsb 0: no ADC joystick)")
    des.add_argument("--adc-span-lsb", type=int, default=0,
                     help="XBee I/O-sample joystick: AD0 counts from the centre to full speed, each side "
                          "(LSB; 0: I/O-sample frames do not drive)")
    des.add_argument("--link-timeout-ms", type=float, default=DEFAULT_LINK_TIMEOUT_MS,
                     help="no radio sample for this long (ms) stops the crane, shaped "
                          f"(default {DEFAULT_LINK_TIMEOUT_MS:g})")
    add_flag(des, "tick_us", default=None,
             help="design for this tick (us) instead of the device's; offline default "
                          "from wire.json. A device rejects a table whose tick is not its own.")
    des.add_argument("--seed", type=int, default=0, help="seed of the design's optimiser (default 0)")
    env = p.add_argument_group(
        "envelope (a crane file with [envelope]: a scheduled family of tables, one per rope-length "
        "segment, as one table set)")
    env.add_argument("--single-table", action="store_true",
                     help="design one table for the crane file's own configuration, not a family")
    env.add_argument("--rope-source", choices=["command", "radio", "adc"], default="command",
                     help="where the board reads the rope length: the ROPE_LENGTH command (default), "
                          "the joystick payload (version 3) or a 4-20 mA hoist encoder on the ADC")
    env.add_argument("--rope-adc-4ma-lsb", type=int, default=None,
                     help="with --rope-source adc: the ADC count at 4 mA (docs/real-board.md)")
    env.add_argument("--rope-adc-20ma-lsb", type=int, default=None,
                     help="with --rope-source adc: the ADC count at 20 mA")
    env.add_argument("--rope-hysteresis-mm", type=int, default=50,
                     help="rope-length hysteresis at a breakpoint, mm (default 50)")
    env.add_argument("--max-duration-ratio", type=_ratio_type, default=DEFAULT_MAX_DURATION_RATIO,
                     metavar="K|none",
                     help="each table at most K times the best table for its shortest rope (default "
                          f"{DEFAULT_MAX_DURATION_RATIO:g}; 'none': the fewest tables, however long)")
    env.add_argument("--resolution-m", type=float, default=None,
                     help="the grid the rope-length breakpoints lie on, m (default 0.05)")
    env.add_argument("--rope-stale-ms", type=float, default=500.0,
                     help="a commanded or radio rope length older than this (ms) is a rope fault "
                          "(default 500)")
    src.add_argument("--no-compensation", action="store_true",
                     help="with a crane file whose [actuator] is not ideal: leave the firmware's output "
                          "stage uncompensated (default: the table carries its dead band, side scales and "
                          "rate limit, and the shaper respects the rate limit; docs/firmware.md "
                          "\"Actuator compensation\")")
    src.add_argument("--actuator", type=Path, metavar="FILE",
                     help="compensate the actuator of this TOML file's [actuator] table (a crane file, or "
                          "a file of that table alone, as plant calibrate writes): with --shaper, --modes "
                          "or --band, which have no crane file of their own")
    tgt = p.add_argument_group("target (one of --port, --elf, --dry-run)")
    tgt.add_argument("--port", help="serial port of the board (e.g. /dev/ttyACM0, a pty) or 'emulated'")
    tgt.add_argument("--emulator", choices=["qemu", "native"], default="qemu",
                     help="with --port emulated: QEMU mps2-an385 board (default) or the native board")
    tgt.add_argument("--elf", type=Path, help="firmware ELF to put the table into (offline)")
    add_flag(tgt, "output", type=Path, help="with --elf: output image, .elf or .bin")
    tgt.add_argument("--dry-run", action="store_true", help="design and print only")
    tgt.add_argument("--timeout-s", type=float, default=0.5, help="reply timeout per try (default 0.5 s)")
    tgt.add_argument("--retries", type=int, default=3, help="tries per request (default 3)")
    tgt.add_argument("--confirm-timeout-s", type=float, default=5.0,
                     help="how long to wait for the device to report the new table active (default 5 s)")
    add_flag(p, "json", help="print one JSON object on stdout: the design (bands, shaper, "
                             "quantized table, worst V per band) and what was written where; "
                             "the text summary and errors go to stderr")
    return p


def spec_from_args(args: argparse.Namespace) -> DesignSpec:
    """The design spec of a parsed command line: its flags mapped onto ``host.design.design_spec``
    (ValueError names a bad parameter)."""
    crane = args.preset
    if args.crane:
        crane = Path(args.crane)
        if not crane.is_file():
            load_crane_source(args.crane, default_preset=None)  # the one-line error, or the old `--crane fmi`
            crane = args.crane
    return design_spec(
        modes_hz=_parse_floats(args.modes, "--modes") if args.modes else None,
        bands_hz=[_parse_band(b) for b in args.band] if args.band else None,
        crane=crane, insensitivity=args.insensitivity,
        max_amplitude_deg=args.max_amplitude_deg,
        damping=_parse_floats(args.damping, "--damping") if args.damping is not None else None,
        vtol=args.vtol)


def _load_shaper(path: Path) -> Shaper:
    """The shaper of a ``python -m shapers design ... -o FILE`` JSON (ValueError names --shaper)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"--shaper: cannot read {path}: {exc.strerror or exc}") from None
    try:
        return Shaper.from_json(text)
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"--shaper: {path} is not a shaper JSON: {exc}") from None


def _check_shaper_args(args: argparse.Namespace) -> None:
    if args.shaper is None:
        return
    clash = [flag for flag, v in (("--modes", args.modes), ("--band", args.band),
                                  ("--crane", args.crane), ("--preset", args.preset),
                                  ("--insensitivity", args.insensitivity),
                                  ("--max-amplitude-deg", args.max_amplitude_deg),
                                  ("--damping", args.damping)) if v is not None]
    if clash:
        raise ValueError(f"--shaper: the file is the design; {', '.join(clash)} do not apply")


def _check_target_args(args: argparse.Namespace) -> None:
    if args.elf is not None and args.port is not None:
        raise ValueError("give either --port or --elf, not both")
    if args.elf is not None and args.output is None and not args.dry_run:
        raise ValueError("--elf needs --output image.bin|image.elf")
    if args.output is not None and args.elf is None:
        raise ValueError("--output needs --elf")
    if args.output is not None and not args.dry_run:
        check_output_file(args.output)   # before the design: an unwritable image fails at once
    if args.elf is None and args.port is None and not args.dry_run:
        raise ValueError("give --port PORT, --elf FILE --output FILE, or --dry-run")
    if args.tick_us is not None and not _TICK_LO <= args.tick_us <= _TICK_HI:
        raise ValueError(f"--tick-us: must be in [{_TICK_LO}, {_TICK_HI}] us (wire.json info_ranges), "
                         f"got {args.tick_us}")
    if not 0 < args.timeout_s <= MAX_TIMEOUT_S:
        raise ValueError(f"--timeout-s: must be in (0, {MAX_TIMEOUT_S:g}] s, got {args.timeout_s}")
    if not 1 <= args.retries <= MAX_RETRIES:
        raise ValueError(f"--retries: must be in 1..{MAX_RETRIES}, got {args.retries}")
    if not 0 < args.confirm_timeout_s <= MAX_CONFIRM_TIMEOUT_S:
        raise ValueError(f"--confirm-timeout-s: must be in (0, {MAX_CONFIRM_TIMEOUT_S:g}] s, "
                         f"got {args.confirm_timeout_s}")


@contextlib.contextmanager
def _open_device(args: argparse.Namespace, err: TextIO):
    """The device of --port (starting the emulated board for 'emulated'), closed afterwards."""
    board = None
    port = args.port
    if port == "emulated":
        from host.emulated import start_emulated
        board = start_emulated(args.emulator)
        port = board.port
        print(f"emulated {args.emulator} board on {port}", file=err)
    try:
        with Device(port, timeout_s=args.timeout_s, retries=args.retries) as dev:
            yield dev
    finally:
        if board is not None:
            board.close()


def _envelope_crane(args: argparse.Namespace):
    """The crane of --crane/--preset when it has an [envelope] (and --single-table is not given):
    then a family is designed; else None (one table, as for every other source)."""
    if args.single_table or args.modes or args.band or not (args.crane or args.preset):
        return None
    crane, _ = load_crane_source(args.crane, args.preset, default_preset=None)
    return crane if getattr(crane, "envelope", None) is not None else None


def _family_limits(args: argparse.Namespace, info: "dict | None") -> dict:
    """The set's target: a device's INFO, or offline the LPC1768's ring (wire.json boards: the
    board a crane builder flashes) with the build's tap and table limits."""
    from host import table as tb

    if info is not None:
        return family_limits_from_info(info)
    ring = next(int(b["ring_ticks"]) for b in wire.SPEC["boards"] if b["name"] == "LPC1768")
    return {"tick_us": int(args.tick_us or wire.DEFAULT_TICK_US), "max_taps": tb.DEFAULT_MAX_TAPS,
            "ring_ticks": ring, "max_tables": tb.DEFAULT_MAX_TABLES, "set_max_taps": tb.DEFAULT_SET_MAX_TAPS,
            # the largest set: max_tables tables sharing set_max_taps (what FW_TABLE_MAX_BYTES holds)
            "table_max_bytes": tb.set_size([tb.DEFAULT_SET_MAX_TAPS // tb.DEFAULT_MAX_TABLES] * tb.DEFAULT_MAX_TABLES),
            "source": "LPC1768 build (wire.json)"}


def _actuator_to_compensate(args: argparse.Namespace, crane):
    """The actuator the table compensates (plant.Actuator), or None: ``--actuator FILE``'s
    [actuator] table, else the crane file's (``crane``, a plant.Crane or None) when it is not
    ideal; None with ``--no-compensation``. ValueError (one line) on a clash or a bad file."""
    if args.actuator is not None:
        if args.no_compensation:
            raise ValueError("--actuator and --no-compensation contradict each other")
        if args.crane or args.preset:
            raise ValueError("--actuator: the crane file's own [actuator] is compensated; give one of them")
        from host.actuator import actuator_from_file

        return actuator_from_file(args.actuator)
    if args.no_compensation or crane is None or crane.actuator.is_ideal:
        return None
    return crane.actuator


def _run_family(args: argparse.Namespace, crane, report: dict, out: TextIO, err: TextIO) -> ExitCode:
    """design_and_flash for a crane with an envelope: the scheduled family as one table set."""
    from host.family import design_crane_family, family_summary

    json_out = bool(getattr(args, "json", False))
    text = err if json_out else out
    if args.max_taps is not None or args.deadband or args.adc_centre_lsb or args.adc_span_lsb:
        raise ValueError("--max-taps, --deadband and the ADC joystick flags apply to one table; with an "
                         "envelope give --single-table, or leave them out")
    source = args.rope_source.upper()
    cal = None
    if source == "ADC":
        if args.rope_adc_4ma_lsb is None or args.rope_adc_20ma_lsb is None:
            raise ValueError("--rope-source adc needs --rope-adc-4ma-lsb and --rope-adc-20ma-lsb")
        env = crane.envelope
        cal = {"rope_adc_4ma_lsb": args.rope_adc_4ma_lsb, "rope_adc_20ma_lsb": args.rope_adc_20ma_lsb,
               "rope_4ma_mm": int(round(env.length_min_m * 1000)), "rope_20ma_mm": int(round(env.length_max_m * 1000))}
    elif args.rope_adc_4ma_lsb is not None or args.rope_adc_20ma_lsb is not None:
        raise ValueError("--rope-adc-4ma-lsb/--rope-adc-20ma-lsb need --rope-source adc")
    if not 0 <= args.rope_hysteresis_mm <= 0xFFFF:
        raise ValueError(f"--rope-hysteresis-mm: 0..65535 mm, got {args.rope_hysteresis_mm}")
    insens = DEFAULT_INSENSITIVITY if args.insensitivity is None else args.insensitivity
    amp = DEFAULT_ENVELOPE_AMPLITUDE_DEG if args.max_amplitude_deg is None else args.max_amplitude_deg
    actuator = _actuator_to_compensate(args, crane)

    def make(lim: dict):
        block = None
        if actuator is not None:
            block = compensation_block(actuator, lim["tick_us"])
            print(f"actuator compensation (the crane's [actuator]): {dict(block)}", file=text)
        fd = design_crane_family(crane, tick_us=lim["tick_us"], max_taps=lim["max_taps"],
                                 ring_ticks=lim["ring_ticks"], max_tables=lim["max_tables"], vtol=args.vtol,
                                 insensitivity=insens, max_amplitude_deg=amp, qualify_ms=args.qualify_ms,
                                 link_timeout_ms=args.link_timeout_ms, rope_source=source,
                                 hysteresis_mm=args.rope_hysteresis_mm, rope_stale_ms=args.rope_stale_ms,
                                 rope_calibration=cal, max_duration_ratio=args.max_duration_ratio,
                                 resolution_m=args.resolution_m, actuator_block=block)
        check_family_fits(fd, lim)
        print(family_summary(fd), file=text)
        return fd

    def offline():
        lim = _family_limits(args, None)
        if args.elf is not None:
            elf_lim = limits_from_elf(args.elf, args.tick_us)
            lim.update(tick_us=elf_lim.tick_us, max_taps=elf_lim.max_taps, ring_ticks=elf_lim.ring_ticks,
                       table_max_bytes=elf_lim.table_max_bytes, source=elf_lim.source)
        return make(lim)

    return _deliver(args, report, out, err, offline, lambda dev: make(_family_limits(args, dev.info())),
                    lambda fd: fd.to_dict())


def run(args: argparse.Namespace, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> ExitCode:
    """Carry out the parsed command line; raises the exceptions :data:`EXIT_CODES` lists.

    With ``--json`` the text goes to ``err`` and one JSON object to ``out``: the design
    (:func:`host.design.design_dict`) plus ``target`` (``dry-run``, ``elf``, ``port``),
    ``port``, ``written`` and, when written, ``output`` (image) or ``sequence`` (device).
    """
    _check_target_args(args)
    _check_shaper_args(args)
    json_out = bool(getattr(args, "json", False))
    text = err if json_out else out
    report: dict = {"target": "dry-run" if args.dry_run else ("elf" if args.elf is not None else "port"),
                    "port": args.port, "written": False}
    shaper = _load_shaper(args.shaper) if args.shaper is not None else None
    fam_crane = _envelope_crane(args) if shaper is None else None
    if fam_crane is not None:
        return _run_family(args, fam_crane, report, out, err)
    spec = spec_from_args(args) if shaper is None else None

    from host.adc_joystick import check_calibration

    check_calibration(args.adc_centre_lsb, args.adc_span_lsb)   # ValueError: one line, exit 2
    # the table compensates --actuator FILE's valve, or the crane file's when it is not ideal
    crane_obj = None
    if shaper is None and (args.crane or args.preset):
        from host.design import resolve_crane

        crane_obj, _ = resolve_crane(args.crane or args.preset)
    actuator = _actuator_to_compensate(args, crane_obj)

    def checked(limits: TargetLimits) -> Design:
        d = checked_design(spec, limits, shaper=shaper, shaper_source=f"shaper file {args.shaper}",
                           vtol=args.vtol, max_taps=args.max_taps, qualify_ms=args.qualify_ms,
                           deadband=args.deadband, link_timeout_ms=args.link_timeout_ms, seed=args.seed,
                           adc_centre_lsb=args.adc_centre_lsb, adc_span_lsb=args.adc_span_lsb,
                           actuator=actuator, note=lambda line: print(line, file=text))
        print(summary(d), file=text)
        return d

    def offline() -> Design:
        return checked(limits_from_elf(args.elf, args.tick_us) if args.elf is not None
                       else default_limits(args.tick_us))

    def on_device(dev) -> Design:
        limits = limits_from_info(dev.info())
        if args.tick_us is not None and args.tick_us != limits.tick_us:
            print(f"warning: designing for --tick-us {args.tick_us}, the device ticks every "
                  f"{limits.tick_us} us; it will reject the table", file=err)
            limits = TargetLimits(args.tick_us, limits.max_taps, limits.ring_ticks,
                                  limits.table_max_bytes, limits.source)
        return checked(limits)

    return _deliver(args, report, out, err, offline, on_device, design_dict)


def _deliver(args: argparse.Namespace, report: dict, out: TextIO, err: TextIO,
             offline: Callable[[], Any], on_device: Callable[[Any], Any],
             as_dict: Callable[[Any], dict]) -> ExitCode:
    """The tail a single table and a family share: design offline (``offline()``) and, given
    ``--elf`` and no ``--dry-run``, write the image into a copy of the ELF; or design for the
    open device (``on_device(dev)``) and, without ``--dry-run``, flash it (write, read back,
    commit, confirm). With ``--json`` the report plus ``as_dict(design)`` goes to ``out``."""
    json_out = bool(getattr(args, "json", False))
    text = err if json_out else out
    if args.port is None:
        d = offline()
        if args.elf is not None and not args.dry_run:
            write_image(args.elf, args.output, d.encode(sequence=1), out=text)
            report.update(written=True, output=str(args.output))
    else:
        with _open_device(args, err) as dev:
            d = on_device(dev)
            if not args.dry_run:
                seq = flash_device(dev, d, confirm_timeout_s=args.confirm_timeout_s, out=text, err=err)
                report.update(written=True, sequence=int(seq))
    if json_out:
        report.update(as_dict(d))
        print(json.dumps(report), file=out)
    return ExitCode.OK


def main(argv: Sequence[str] | None = None, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """Entry point: parse ``argv``, run, print a one-line error naming the cause, return an ExitCode."""
    args = build_parser().parse_args(argv)
    try:
        return int(run(args, out=out, err=err))
    except tuple(cls for cls, _, _ in EXIT_CODES) as exc:
        code, message = next((code, fmt(exc)) for cls, code, fmt in EXIT_CODES if isinstance(exc, cls))
        print(f"error: {message}", file=err)
        if getattr(args, "json", False):  # still one JSON object on stdout
            doc = {"error": code.name, "exit_code": int(code), "message": message}
            if isinstance(exc, InfeasibleSpecError):
                doc["best_v"] = float(exc.best_v)
            print(json.dumps(doc), file=out)
        return int(code)


if __name__ == "__main__":
    sys.exit(main())
