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
* writes it into a firmware image (``--elf firmware.elf --out image.bin|.elf``);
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
import math
import sys
from enum import IntEnum
from pathlib import Path
from typing import Callable, Sequence, TextIO

from crane_shaper import add_version_argument
from host.design import (DEFAULT_CRANE, DEFAULT_CRANE_INSENSITIVITY, DEFAULT_LINK_TIMEOUT_MS,
                         DEFAULT_MAX_AMPLITUDE_DEG, DesignSpec, TableTooLarge, TargetLimits, check_fits, default_limits,
                         design, design_spec, limits_from_info, pct, summary)
from host.device import Device, DeviceError, DeviceRejected, NoSuchPort, NotAnswering
from host.emulated import EmulatorError
from host.flash import FlashError, NotConfirmed, VerifyFailed, flash_device
from host.image import ImageError, limits_from_elf, write_image
from shapers import InfeasibleSpecError, ShaperError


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


#: One line per exit code; docs/cli.md's table is tested against this.
EXIT_CODE_DOCS: dict[ExitCode, str] = {
    ExitCode.OK: "table designed and (unless --dry-run) written, read back, committed and confirmed active",
    ExitCode.FAILED: "an unexpected error (a bug or an I/O error not listed here)",
    ExitCode.BAD_ARGUMENTS: "a parameter is missing or out of range (the message names it)",
    ExitCode.INFEASIBLE: "no shaper within the tap and tick limits meets --vtol (prints the best worst-case V), or the optimiser gave up",
    ExitCode.NO_SUCH_PORT: "the serial port does not exist or cannot be opened",
    ExitCode.NOT_ANSWERING: "the device did not answer a request after all retries",
    ExitCode.DEVICE_REJECTED: "the device refused a request (prints its wire.json error name and reason)",
    ExitCode.TOO_LARGE: "the table does not fit the device: taps, bytes, or delay plus qualify time vs. its ring",
    ExitCode.VERIFY_FAILED: "the staging buffer read back differs from the table sent, or its CRC is wrong",
    ExitCode.NOT_CONFIRMED: "the device accepted the commit but did not report the new table active in time",
    ExitCode.EMULATOR_FAILED: "--port emulated: the emulated board could not be built or started",
    ExitCode.IMAGE_ERROR: "--elf: the image lacks the table slot symbol, or the output cannot be written",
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
    (ShaperError, ExitCode.INFEASIBLE, lambda e: f"the design failed: {e}"),
    (NoSuchPort, ExitCode.NO_SUCH_PORT, lambda e: f"no such port: {e}"),
    (NotAnswering, ExitCode.NOT_ANSWERING, lambda e: f"device not answering: {e}"),
    (DeviceRejected, ExitCode.DEVICE_REJECTED, lambda e: f"device rejected the request: {e}"),
    (DeviceError, ExitCode.FAILED, lambda e: f"device: {e}"),
    (ValueError, ExitCode.BAD_ARGUMENTS, str),
)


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
        "what to cancel (at most one of --modes, --band, --crane; none: the Table 1 crane "
        f"'{DEFAULT_CRANE}' with --insensitivity {DEFAULT_CRANE_INSENSITIVITY:g} "
        f"--max-amplitude-deg {DEFAULT_MAX_AMPLITUDE_DEG:g})")
    src.add_argument("--modes", help="mode frequencies in Hz, comma separated, e.g. 1.10,2.82")
    src.add_argument("--band", action="append", metavar="LOW:HIGH",
                     help="a frequency band in Hz to suppress; repeat per band")
    src.add_argument("--crane", help="crane preset name (e.g. fmi) or TOML file: modes and their "
                                     "amplitude-dependent bands from plant")
    src.add_argument("--insensitivity", type=float, default=None,
                     help="band width I around each mode, [(1-I/2) f, (1+I/2) f]; required with "
                          "--modes, widens the amplitude bands with --crane")
    src.add_argument("--max-amplitude-deg", type=float, default=None,
                     help="--crane: the largest swing (deg) the amplitude bands cover (plant's default)")
    src.add_argument("--damping", default=None, help="damping ratio, one value or one per mode/band "
                                                     "(default 0)")
    src.add_argument("--vtol", type=float, default=0.05,
                     help="tolerated residual vibration, fraction (default 0.05)")
    des = p.add_argument_group("table")
    des.add_argument("--max-taps", type=int, default=None,
                     help="at most this many taps (default and upper bound: the device's max_taps)")
    des.add_argument("--qualify-ms", type=float, default=None,
                     help="activations shorter than this (ms) are spurious (default: the shaper's duration)")
    des.add_argument("--deadband", type=float, default=0.0,
                     help="joystick deadband, fraction of full speed (default 0)")
    des.add_argument("--link-timeout-ms", type=float, default=DEFAULT_LINK_TIMEOUT_MS,
                     help="no radio sample for this long (ms) stops the crane, shaped "
                          f"(default {DEFAULT_LINK_TIMEOUT_MS:g})")
    des.add_argument("--tick-us", type=int, default=None,
                     help="design for this tick (us) instead of the device's; offline default "
                          "from wire.json. A device rejects a table whose tick is not its own.")
    des.add_argument("--seed", type=int, default=0, help="seed of the design's optimiser (default 0)")
    tgt = p.add_argument_group("target (one of --port, --elf, --dry-run)")
    tgt.add_argument("--port", help="serial port of the board (e.g. /dev/ttyACM0, a pty) or 'emulated'")
    tgt.add_argument("--emulator", choices=["qemu", "native"], default="qemu",
                     help="with --port emulated: QEMU mps2-an385 board (default) or the native board")
    tgt.add_argument("--elf", type=Path, help="firmware ELF to put the table into (offline)")
    tgt.add_argument("--out", type=Path, help="with --elf: output image, .elf or .bin")
    tgt.add_argument("--dry-run", action="store_true", help="design and print only")
    tgt.add_argument("--timeout-s", type=float, default=0.5, help="reply timeout per try (default 0.5 s)")
    tgt.add_argument("--retries", type=int, default=3, help="tries per request (default 3)")
    tgt.add_argument("--confirm-timeout-s", type=float, default=5.0,
                     help="how long to wait for the device to report the new table active (default 5 s)")
    return p


def spec_from_args(args: argparse.Namespace) -> DesignSpec:
    """The design spec of a parsed command line: its flags mapped onto ``host.design.design_spec``
    (ValueError names a bad parameter)."""
    return design_spec(
        modes_hz=_parse_floats(args.modes, "--modes") if args.modes else None,
        bands_hz=[_parse_band(b) for b in args.band] if args.band else None,
        crane=args.crane or None, insensitivity=args.insensitivity,
        max_amplitude_deg=args.max_amplitude_deg,
        damping=_parse_floats(args.damping, "--damping") if args.damping is not None else None,
        vtol=args.vtol)


def _check_target_args(args: argparse.Namespace) -> None:
    if args.elf is not None and args.port is not None:
        raise ValueError("give either --port or --elf, not both")
    if args.elf is not None and args.out is None and not args.dry_run:
        raise ValueError("--elf needs --out image.bin|image.elf")
    if args.out is not None and args.elf is None:
        raise ValueError("--out needs --elf")
    if args.elf is None and args.port is None and not args.dry_run:
        raise ValueError("give --port PORT, --elf FILE --out FILE, or --dry-run")
    if args.tick_us is not None and args.tick_us <= 0:
        raise ValueError(f"--tick-us: must be > 0, got {args.tick_us}")
    if args.timeout_s <= 0:
        raise ValueError(f"--timeout-s: must be > 0, got {args.timeout_s}")
    if args.retries < 1:
        raise ValueError(f"--retries: must be >= 1, got {args.retries}")


def run(args: argparse.Namespace, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> ExitCode:
    """Carry out the parsed command line; raises the exceptions :data:`EXIT_CODES` lists."""
    _check_target_args(args)
    spec = spec_from_args(args)
    knobs = dict(max_taps=args.max_taps, qualify_ms=args.qualify_ms, deadband=args.deadband,
                 link_timeout_ms=args.link_timeout_ms, seed=args.seed)
    if args.port is None:
        limits = (limits_from_elf(args.elf, args.tick_us) if args.elf is not None
                  else default_limits(args.tick_us))
        d = design(spec, limits, **knobs)
        check_fits(d, limits)
        print(summary(d), file=out)
        if args.elf is not None and not args.dry_run:
            write_image(args.elf, args.out, d.encode(sequence=1), out=out)
        return ExitCode.OK

    board = None
    port = args.port
    if port == "emulated":
        from host.emulated import start_emulated
        board = start_emulated(args.emulator)
        port = board.port
        print(f"emulated {args.emulator} board on {port}", file=err)
    try:
        with Device(port, timeout_s=args.timeout_s, retries=args.retries) as dev:
            limits = limits_from_info(dev.info())
            if args.tick_us is not None and args.tick_us != limits.tick_us:
                print(f"warning: designing for --tick-us {args.tick_us}, the device ticks every "
                      f"{limits.tick_us} us; it will reject the table", file=err)
                limits = TargetLimits(args.tick_us, limits.max_taps, limits.ring_ticks,
                                      limits.table_max_bytes, limits.source)
            d = design(spec, limits, **knobs)
            check_fits(d, limits)
            print(summary(d), file=out)
            if not args.dry_run:
                flash_device(dev, d, confirm_timeout_s=args.confirm_timeout_s, out=out, err=err)
    finally:
        if board is not None:
            board.close()
    return ExitCode.OK


def main(argv: Sequence[str] | None = None, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """Entry point: parse ``argv``, run, print a one-line error naming the cause, return an ExitCode."""
    args = build_parser().parse_args(argv)
    try:
        return int(run(args, out=out, err=err))
    except tuple(cls for cls, _, _ in EXIT_CODES) as exc:
        code, message = next((code, fmt(exc)) for cls, code, fmt in EXIT_CODES if isinstance(exc, cls))
        print(f"error: {message}", file=err)
        return int(code)


if __name__ == "__main__":
    sys.exit(main())
