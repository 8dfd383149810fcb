"""``python -m host.dashboard``: the commissioning dashboard in the browser (docs/dashboard.md).

Serve::

    python -m host.dashboard --port /dev/ttyACM0            # http://127.0.0.1:8021/
    python -m host.dashboard --port emulated --emulator native
    python -m host.dashboard --port /dev/ttyACM0 --bind 0.0.0.0          # read-only on the network
    python -m host.dashboard --port /dev/ttyACM0 --bind 0.0.0.0 --allow-write   # prints a token URL

The docs figure::

    python -m host.dashboard screenshot docs/figures/dashboard.png

This module is only the command line: the flags map onto :class:`host.dashboard.session.BoardSession`,
:func:`host.dashboard.server.create_app` and :func:`host.dashboard.screenshot.take_screenshot`,
and :data:`EXIT_CODES` maps their exceptions onto an :class:`ExitCode` and one line on stderr.
"""
from __future__ import annotations

import argparse
import ipaddress
import signal
import socket
import sys
from enum import IntEnum
from pathlib import Path
from typing import Callable, Sequence, TextIO

from crane_shaper import add_version_argument
from host.device import BadDevice, DeviceError, DeviceRejected, NoSuchPort, NotAnswering
from host.dashboard.screenshot import PageTimeout
from host.emulated import EmulatorError

#: The HTTP port served by default.
DEFAULT_HTTP_PORT = 8021


class ExitCode(IntEnum):
    """Exit status of ``python -m host.dashboard`` (docs/cli.md lists the same)."""

    OK = 0
    FAILED = 1
    BAD_ARGUMENTS = 2
    NO_SUCH_PORT = 4
    NOT_ANSWERING = 5
    DEVICE_REJECTED = 6
    EMULATOR_FAILED = 10
    BAD_DEVICE = 12
    ADDRESS_IN_USE = 13
    NO_BROWSER = 14
    INTERRUPTED = 130


#: One line per exit code; docs/cli.md's table is tested against this.
EXIT_CODE_DOCS: dict[ExitCode, str] = {
    ExitCode.OK: "the screenshot was written, or serving was stopped by SIGTERM (one line; the board and link it started are stopped)",
    ExitCode.FAILED: "an unexpected error (a bug or an I/O error not listed here), or screenshot: the page did not show the move in time",
    ExitCode.BAD_ARGUMENTS: "a parameter is missing or out of range (the message names it), or an argparse usage error",
    ExitCode.NO_SUCH_PORT: "the serial port does not exist or cannot be opened",
    ExitCode.NOT_ANSWERING: "the board did not answer INFO, STATUS or the first READ_TABLE after all retries",
    ExitCode.DEVICE_REJECTED: "the board refused a request of the start-up (pairing the emulated remote, telemetry on)",
    ExitCode.EMULATOR_FAILED: "--port emulated: the emulated board could not be built or started",
    ExitCode.BAD_DEVICE: "the board's INFO reports limits outside wire.json's info_ranges, or another protocol version",
    ExitCode.ADDRESS_IN_USE: "the HTTP address cannot be bound (in use, or not an address of this host)",
    ExitCode.NO_BROWSER: "screenshot: no Chromium and chromedriver (apt-get install chromium chromium-driver), or Selenium is missing",
    ExitCode.INTERRUPTED: "stopped by Ctrl-C (one line; the board and link it started are stopped)",
}


class AddressInUse(OSError):
    """The HTTP address cannot be bound."""


class _Terminated(Exception):
    """SIGTERM arrived: stop serving and close what was started."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated()


class NoBrowser(RuntimeError):
    """No Chromium/chromedriver or no Selenium for the screenshot."""


#: Library exception -> exit code and its one line (the first matching row wins: subclasses first).
EXIT_CODES: tuple[tuple[type[BaseException], ExitCode, Callable[[BaseException], str]], ...] = (
    (KeyboardInterrupt, ExitCode.INTERRUPTED, lambda e: "interrupted (Ctrl-C): the dashboard stopped"),
    (EmulatorError, ExitCode.EMULATOR_FAILED, lambda e: f"emulated board: {e}"),
    (NoSuchPort, ExitCode.NO_SUCH_PORT, lambda e: f"no such port: {e}"),
    (NotAnswering, ExitCode.NOT_ANSWERING, lambda e: f"device not answering: {e}"),
    (DeviceRejected, ExitCode.DEVICE_REJECTED, lambda e: f"device rejected the request: {e}"),
    (BadDevice, ExitCode.BAD_DEVICE, str),
    (DeviceError, ExitCode.BAD_DEVICE, lambda e: f"device: {e}"),
    (AddressInUse, ExitCode.ADDRESS_IN_USE, str),
    (NoBrowser, ExitCode.NO_BROWSER, str),
    (PageTimeout, ExitCode.FAILED, lambda e: f"screenshot: {e}"),
    (ValueError, ExitCode.BAD_ARGUMENTS, str),
)


def is_loopback(bind: str) -> bool:
    """True for a loopback bind address (127.0.0.0/8, ::1, ``localhost``): the one kind of
    address on which the dashboard may write by default.

    >>> is_loopback("127.0.0.1"), is_loopback("localhost"), is_loopback("0.0.0.0")
    (True, True, False)
    """
    if bind == "localhost":
        return True
    try:
        return ipaddress.ip_address(bind).is_loopback
    except ValueError:
        return False


def check_bind(bind: str, port: int) -> None:
    """Raise :class:`AddressInUse` unless ``bind:port`` can be bound now, ValueError for a port
    outside 0..65535."""
    if not 0 <= port <= 65535:
        raise ValueError(f"--http-port: 0..65535, got {port}")
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((bind, port))
        except OSError as exc:
            raise AddressInUse(f"--bind {bind} --http-port {port}: cannot listen there ({exc.strerror or exc})") from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m host.dashboard`` (serving)."""
    p = argparse.ArgumentParser(
        prog="python -m host.dashboard",
        description="Serve the commissioning dashboard of a board (a real one or the emulated one) "
                    "on a local web page. `python -m host.dashboard screenshot OUT.png` writes the docs figure.",
        epilog="Exit codes: " + "; ".join(f"{c.value} {c.name}" for c in ExitCode))
    add_version_argument(p)
    p.add_argument("--port", required=True, help="the board's serial port (/dev/ttyACM0), or 'emulated'")
    p.add_argument("--emulator", choices=["qemu", "native"], default="qemu",
                   help="with --port emulated: the mps2-an385 image under QEMU (default) or the native build")
    p.add_argument("--bind", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1; any other is read-only unless --allow-write)")
    p.add_argument("--http-port", type=int, default=DEFAULT_HTTP_PORT,
                   help=f"TCP port of the page (default {DEFAULT_HTTP_PORT}; 0 picks a free one)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--read-only", action="store_true", help="watch only, on any address: no record, design, flash or pair")
    mode.add_argument("--allow-write", action="store_true",
                      help="allow writes on a non-loopback address (each needs the token printed at start)")
    p.add_argument("--token", default=None,
                   help="the write token (default: a random one per start, printed in the page's URL)")
    p.add_argument("--timeout-s", type=float, default=0.5, help="reply timeout per try (default 0.5 s)")
    p.add_argument("--display-every", type=int, default=4,
                   help="show every Nth telemetry sample (the recording keeps every one; default 4: 50 Hz at 5 ms)")
    return p


def build_screenshot_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m host.dashboard screenshot``."""
    p = argparse.ArgumentParser(prog="python -m host.dashboard screenshot",
                                description="Start the emulated board and the dashboard, drive the paper's "
                                            "trapezoid through the emulated XBee link, and save the page as PNG.")
    p.add_argument("output", type=Path, help="the PNG to write (docs/figures/dashboard.png)")
    p.add_argument("--emulator", choices=["qemu", "native"], default="native",
                   help="the emulated board (default native: the fastest)")
    p.add_argument("--crane", default="fmi", help="crane file or preset whose bands and residual are shown (default fmi)")
    p.add_argument("--width", type=int, default=1400, help="window width, px (default 1400)")
    p.add_argument("--height", type=int, default=1500, help="window height, px (default 1500)")
    return p


def _serve(args: argparse.Namespace, out: TextIO, err: TextIO) -> ExitCode:
    from host.dashboard.server import Access

    if not (0 < args.timeout_s <= 60):
        raise ValueError(f"--timeout-s: must be in (0, 60] s, got {args.timeout_s}")
    if not 1 <= args.display_every <= 1000:
        raise ValueError(f"--display-every: 1..1000, got {args.display_every}")
    if args.token is not None and len(args.token) < 8:
        raise ValueError("--token: at least 8 characters")
    check_bind(args.bind, args.http_port)
    read_only = args.read_only or not (is_loopback(args.bind) or args.allow_write)
    access = Access(read_only=read_only) if args.token is None else Access(read_only=read_only, token=args.token)

    # SIGTERM stops the command as Ctrl-C does, closing what it started: during start-up at once,
    # while serving after uvicorn's own shutdown (it restores this handler and raises the signal again)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _serve_session(args, access, read_only, out, err)
    except _Terminated:
        print("terminated (SIGTERM): the dashboard stopped", file=err)
        return ExitCode.OK
    finally:
        signal.signal(signal.SIGTERM, previous)


def _serve_session(args: argparse.Namespace, access: "Access", read_only: bool, out: TextIO, err: TextIO) -> ExitCode:
    import uvicorn

    from host.dashboard.server import create_app
    from host.dashboard.session import BoardSession

    session = BoardSession.open(args.port, emulator=args.emulator, timeout_s=args.timeout_s,
                                display_every=args.display_every, log=lambda s: print(s, file=err))
    try:
        session.start()
        app = create_app(session, access)
        config = uvicorn.Config(app, host=args.bind, port=args.http_port, log_level="warning")
        server = uvicorn.Server(config)
        host = f"[{args.bind}]" if ":" in args.bind else args.bind
        url = f"http://{host}:{args.http_port}/"
        print(f"dashboard of {session.port_label}: {url}" + ("  (read-only)" if read_only else
              f"  write access: {url}?token={access.token}"), file=out, flush=True)
        # uvicorn handles SIGINT while it runs and raises it again after its shutdown: a
        # KeyboardInterrupt here (exit 130, one line), after which the session is closed
        server.run()
    finally:
        session.close()
    return ExitCode.OK


def main(argv: Sequence[str] | None = None, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """Entry point: parse ``argv``, serve (or take the screenshot), one line per failure, an ExitCode."""
    argv = list(sys.argv[1:] if argv is None else argv)
    screenshot = bool(argv) and argv[0] == "screenshot"
    try:
        if screenshot:
            args = build_screenshot_parser().parse_args(argv[1:])
            from host.dashboard.screenshot import take_screenshot

            take_screenshot(args.output, emulator=args.emulator, crane=args.crane,
                            window_px=(args.width, args.height), log=lambda s: print(s, file=err))
            print(f"wrote {args.output}", file=out)
            return int(ExitCode.OK)
        args = build_parser().parse_args(argv)
        return int(_serve(args, out, err))
    except tuple(cls for cls, _, _ in EXIT_CODES) as exc:
        code, message = next((code, fmt(exc)) for cls, code, fmt in EXIT_CODES if isinstance(exc, cls))
        print(f"error: {message}" if code != ExitCode.INTERRUPTED else message, file=err)
        return int(code)
