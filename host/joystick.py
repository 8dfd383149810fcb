"""Joystick source: sends joystick samples through an XBee module at a set rate.

The samples come from a profile (:mod:`host.joystick_profiles`: the paper's
trapezoid, spurious taps, a CSV replay) or from a real Linux joystick
(``/dev/input/jsN``). Each sample is one TX64 (or TX16) API frame whose RF data
is the firmware's joystick payload, version 2 (``host.wire.encode_joystick``: magic,
version, seq, flags, axes, value, check) with the ENABLE flag set (the firmware drops version 1
payloads and never moves without ENABLE; ``flags`` sends STOP or no ENABLE). The module is the emulated one (a pty of ``host.link_emulator``)
or a real XBee on a serial port.

Command line::

    python -m host.joystick --port /dev/pts/5 --rate-hz 200 --profile trapezoid
    python -m host.joystick --port /dev/ttyUSB0 --device /dev/input/js0 --axis 0 --duration 60

Library::

    >>> from host.joystick import joystick_tx_frame
    >>> from host.xbee import FrameParser, parse_frame
    >>> from host.wire import decode_joystick
    >>> raw = joystick_tx_frame(seq=7, value_q15=-1200, api_mode=2)
    >>> decode_joystick(parse_frame(FrameParser(api_mode=2).feed(raw)[0]).data)
    (7, -1200)

Exit codes: 0 done, 2 bad arguments or input (CSV, device), 3 port cannot be
opened or the module does not answer in API mode.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator

import numpy as np

from crane_shaper import add_version_argument
from crane_shaper.vocab import add_flag
from host import joystick_profiles as profiles
from host import xbee
from host.wire import encode_joystick

#: struct js_event of linux/joystick.h: u32 time (ms), s16 value, u8 type, u8 number.
JS_EVENT = struct.Struct("<IhBB")
JS_EVENT_BUTTON = 0x01
JS_EVENT_AXIS = 0x02
JS_EVENT_INIT = 0x80


def joystick_tx_frame(seq: int, value_q15: int, *, dest64: int | None = xbee.BROADCAST64,
                      dest16: int | None = None, frame_id: int = 0, options: int = 0,
                      api_mode: int = 2, flags: int | None = None) -> bytes:
    """The serial API frame (bytes) that sends one joystick sample through an XBee.

    TX64 to ``dest64`` (default broadcast 0xFFFF), or TX16 to ``dest16`` if given.
    ``frame_id`` 0 asks for no TX status; ``flags`` the payload flags (``host.wire.JOY_FLAGS``,
    default ENABLE). Example: ``joystick_tx_frame(0, 0)[3] == 0x00`` (the TX64 frame type after
    delimiter and length).
    """
    payload = encode_joystick(seq, value_q15, flags)
    if dest16 is not None:
        f: Any = xbee.Tx16(frame_id, dest16, options, payload)
    else:
        if dest64 is None:
            raise ValueError("dest64 and dest16 are both None: give a destination")
        f = xbee.Tx64(frame_id, dest64, options, payload)
    return xbee.encode_frame(f.to_bytes(), api_mode)


def js_axis_to_q15(raw: int, invert: bool = False) -> int:
    """Linux joystick axis value (-32768..32767) to a Q15 command (-32767..32767).

    -32768 saturates to -32767 so the range is symmetric. Example:
    ``js_axis_to_q15(-32768) == -32767``; ``js_axis_to_q15(1000, invert=True) == -1000``.
    """
    if not -32768 <= raw <= 32767:
        raise ValueError(f"raw axis value {raw!r} outside -32768..32767")
    v = max(-32767, int(raw))
    return -v if invert else v


def parse_js_events(data: bytes) -> Iterator[tuple[int, int, int, int]]:
    """Split bytes into ``(time_ms, value, type, number)`` js_event tuples (8 bytes
    each; a trailing partial event is ignored). Example:
    ``list(parse_js_events(JS_EVENT.pack(5, -3, 2, 0))) == [(5, -3, 2, 0)]``.
    """
    for off in range(0, len(data) - JS_EVENT.size + 1, JS_EVENT.size):
        yield JS_EVENT.unpack_from(data, off)


class JsAxisReader:
    """Follows one axis of a Linux joystick device in a background thread.

    ``value_q15`` is the latest position (0 until an event arrives). Init events
    (type | 0x80, sent on open with the current state) count like axis events.
    ``eof`` is set when the device (or a FIFO standing in for it) ends.
    """

    def __init__(self, path: str, axis: int = 0, invert: bool = False) -> None:
        if not 0 <= axis <= 255:
            raise ValueError(f"axis must be 0..255, got {axis!r}")
        try:
            self._fd = os.open(path, os.O_RDONLY)
        except OSError as exc:
            raise ValueError(f"device {path!r}: {exc.strerror}") from None
        self.path, self.axis, self.invert = path, axis, invert
        self.value_q15 = 0
        self.events = 0
        self.eof = threading.Event()
        self._buf = b""
        self._thread = threading.Thread(target=self._run, name="js-reader", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while True:
                chunk = os.read(self._fd, 64 * JS_EVENT.size)
                if not chunk:
                    break
                self.feed(chunk)
        except OSError:
            pass
        finally:
            self.eof.set()

    def feed(self, chunk: bytes) -> None:
        """Take raw js_event bytes (any chunking) and update :attr:`value_q15`."""
        data = self._buf + chunk
        n = len(data) // JS_EVENT.size * JS_EVENT.size
        self._buf = data[n:]
        for _, value, etype, number in parse_js_events(data[:n]):
            if etype & ~JS_EVENT_INIT & 0xFF == JS_EVENT_AXIS and number == self.axis:
                self.value_q15 = js_axis_to_q15(value, self.invert)
                self.events += 1

    def close(self) -> None:
        """Close the device."""
        try:
            os.close(self._fd)
        except OSError:
            pass


@dataclass
class SenderCounters:
    """What a :class:`JoystickSender` did."""

    sent: int = 0
    tx_status: dict[int, int] = field(default_factory=dict)  #: status -> count
    late_ticks: int = 0           #: samples sent more than one tick late
    other_frames: int = 0

    def as_dict(self) -> dict[str, Any]:
        """The counters as a plain dict."""
        d = dict(self.__dict__)
        d["tx_status"] = dict(self.tx_status)
        return d


class JoystickSender:
    """Sends joystick samples as API frames on a serial port (pty or real XBee).

    ``port`` is a device path; ``baud`` matters only for a real serial port.
    ``want_status`` asks the module for a TX status per sample (frame ids 1..255).
    """

    def __init__(self, port: str, *, api_mode: int = 2, baud: int = 115200,
                 dest64: int | None = xbee.BROADCAST64, dest16: int | None = None,
                 want_status: bool = True) -> None:
        import serial  # pyserial

        if api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {api_mode!r}")
        try:
            self.ser = serial.Serial(port, baudrate=baud, timeout=0)
        except (serial.SerialException, OSError) as exc:
            raise OSError(f"port {port!r}: {exc}") from None
        self.api_mode = api_mode
        self.dest64, self.dest16 = dest64, dest16
        self.want_status = want_status
        self.parser = xbee.FrameParser(api_mode=api_mode)
        self.counters = SenderCounters()
        self.seq = 0
        self._frame_id = 0

    def query(self, command: str, timeout_s: float = 1.0) -> bytes:
        """Ask the module for an AT parameter; returns its value. Raises OSError if
        nothing answers within ``timeout_s`` s, ValueError if the module rejects it."""
        self.ser.write(xbee.encode_frame(xbee.AtCommand(0x52, command.encode()).to_bytes(), self.api_mode))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for fd in self.parser.feed(self.ser.read(256)):
                f = xbee.parse_frame(fd)
                if isinstance(f, xbee.AtResponse) and f.frame_id == 0x52:
                    if f.status != xbee.AT_OK:
                        raise ValueError(f"AT {command}: module answered status {f.status}")
                    return bytes(f.value)
                self._note(f)
            time.sleep(0.002)
        raise OSError(f"no XBee API answer to AT {command} within {timeout_s} s")

    def _note(self, f: Any) -> None:
        if isinstance(f, xbee.TxStatus):
            self.counters.tx_status[f.status] = self.counters.tx_status.get(f.status, 0) + 1
        else:
            self.counters.other_frames += 1

    def poll(self) -> None:
        """Read and count whatever the module sent back (TX status frames)."""
        data = self.ser.read(4096)
        if data:
            for fd in self.parser.feed(data):
                try:
                    self._note(xbee.parse_frame(fd))
                except ValueError:
                    self.counters.other_frames += 1

    def send(self, value_q15: int) -> None:
        """Send one sample with the next sequence number."""
        fid = 0
        if self.want_status:
            self._frame_id = self._frame_id % 255 + 1
            fid = self._frame_id
        self.ser.write(joystick_tx_frame(self.seq, int(value_q15), dest64=self.dest64,
                                         dest16=self.dest16, frame_id=fid, api_mode=self.api_mode))
        self.seq = (self.seq + 1) & 0xFFFF
        self.counters.sent += 1

    def run(self, values: Iterable[int], rate_hz: float) -> None:
        """Send ``values`` one per tick of ``rate_hz`` Hz, on absolute deadlines."""
        period = 1.0 / rate_hz
        t0 = time.monotonic()
        for k, v in enumerate(values):
            deadline = t0 + k * period
            now = time.monotonic()
            if now < deadline:
                time.sleep(deadline - now)
            elif now - deadline > period:
                self.counters.late_ticks += 1
            self.send(v)
            self.poll()

    def drain(self, wait_s: float = 0.2) -> None:
        """Collect TX status frames for ``wait_s`` s after the last sample."""
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            self.poll()
            time.sleep(0.005)

    def close(self) -> None:
        """Close the serial port."""
        self.ser.close()


def load_profile(spec: str, rate_hz: float, *, full_speed_mps: float = 1.0) -> np.ndarray:
    """Profile from a command-line spec: ``trapezoid``, ``taps`` or ``csv:FILE``.

    Example: ``len(load_profile("trapezoid", 200.0)) == 550 + 100`` (0.5 s of zeros after).
    """
    if spec == "trapezoid":
        return profiles.trapezoid(rate_hz, full_speed_mps=full_speed_mps, tail_s=0.5)
    if spec == "taps":
        return profiles.taps(rate_hz)
    if spec.startswith("csv:") and len(spec) > 4:
        return profiles.from_csv(spec[4:], rate_hz, full_speed_mps=full_speed_mps)
    raise ValueError(f"profile {spec!r}: want trapezoid, taps or csv:FILE")


def _hex(text: str) -> int:
    try:
        return int(text, 16)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a hex number") from None


#: Most --repeat of a profile (the repeated profile is built in memory), and the longest
#: --duration (s, a day); beyond (or inf, NaN): exit 2.
MAX_REPEAT = 10_000
MAX_DURATION_S = 24 * 3600.0


def main(argv: list[str] | None = None) -> int:
    """Command-line entry (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m host.joystick",
                                 description="Send joystick samples through an XBee module.")
    add_version_argument(ap)
    ap.add_argument("--port", required=True, help="serial device of the XBee (a pty of host.link_emulator, /dev/ttyUSB0)")
    ap.add_argument("--rate-hz", type=float, default=200.0, help="samples per second (default 200)")
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--profile", default=None, help="trapezoid | taps | csv:FILE (default trapezoid)")
    src.add_argument("--device", default=None, help="Linux joystick device, e.g. /dev/input/js0")
    ap.add_argument("--axis", type=int, default=0, help="joystick axis number (with --device)")
    ap.add_argument("--invert", action="store_true", help="invert the axis (with --device)")
    ap.add_argument("--duration", type=float, default=None, help="stop after S seconds (device: default until EOF)")
    ap.add_argument("--repeat", type=int, default=1, help="play the profile N times")
    add_flag(ap, "full_speed_mps", default=1.0, help="speed that maps to 32767 (m/s, default 1)")
    ap.add_argument("--api-mode", type=int, choices=(1, 2), default=None,
                    help="API mode of the module (default: ask it with ATAP)")
    ap.add_argument("--baud", type=int, default=115200, help="serial rate of a real port")
    ap.add_argument("--dest64", type=_hex, default=xbee.BROADCAST64, help="64-bit destination, hex (default FFFF broadcast)")
    ap.add_argument("--dest16", type=_hex, default=None, help="send TX16 to this 16-bit address (hex) instead")
    ap.add_argument("--no-status", action="store_true", help="frame id 0: no TX status frames")
    add_flag(ap, "json", help="at the end print one JSON object on stdout (module, port, "
                             "counters); the text lines go to stderr")
    args = ap.parse_args(argv)

    if not 1.0 <= args.rate_hz <= 1000.0:
        print(f"joystick: --rate-hz {args.rate_hz} outside 1..1000", file=sys.stderr)
        return 2
    if not 1 <= args.repeat <= MAX_REPEAT:
        print(f"joystick: --repeat {args.repeat} must be in 1..{MAX_REPEAT}", file=sys.stderr)
        return 2
    if args.duration is not None and not 0.0 < args.duration <= MAX_DURATION_S:
        print(f"joystick: --duration must be in (0, {MAX_DURATION_S:g}] s, got {args.duration}",
              file=sys.stderr)
        return 2
    reader = None
    values: Iterable[int]
    try:
        if args.device is not None:
            reader = JsAxisReader(args.device, args.axis, args.invert)
        else:
            prof = load_profile(args.profile or "trapezoid", args.rate_hz, full_speed_mps=args.full_speed_mps)
    except ValueError as exc:
        print(f"joystick: {exc}", file=sys.stderr)
        return 2
    try:
        sender = JoystickSender(args.port, api_mode=args.api_mode or 2, baud=args.baud,
                                dest64=args.dest64, dest16=args.dest16, want_status=not args.no_status)
    except (OSError, ValueError) as exc:
        print(f"joystick: {exc}", file=sys.stderr)
        return 3
    try:
        try:
            ap_value = sender.query("AP")
            addr = int.from_bytes(sender.query("SH") + sender.query("SL"), "big")
        except (OSError, ValueError) as exc:
            print(f"joystick: {args.port}: {exc}", file=sys.stderr)
            return 3
        if args.api_mode is None and ap_value and ap_value[-1] in (1, 2):
            sender.api_mode = ap_value[-1]
            sender.parser.set_api_mode(ap_value[-1])
        text = sys.stderr if args.json else sys.stdout
        print(f"joystick: module {addr:016X} AP {sender.api_mode} on {args.port}", file=text, flush=True)
        need_baud = args.rate_hz * len(joystick_tx_frame(0, 0, dest64=args.dest64, dest16=args.dest16,
                                                         api_mode=sender.api_mode)) * 10
        if need_baud > 0.9 * args.baud:
            print(f"joystick: warning: {args.rate_hz:g} frames/s need about {need_baud:.0f} baud, "
                  f"more than 90 % of --baud {args.baud}; samples will be late", file=sys.stderr)
        if reader is not None:
            n = None if args.duration is None else int(round(args.duration * args.rate_hz))

            def live() -> Iterator[int]:
                k = 0
                while (n is None or k < n) and not (reader.eof.is_set() and n is None):
                    yield reader.value_q15
                    k += 1
            values = live()
        else:
            seq = np.tile(prof, args.repeat)
            if args.duration is not None:
                seq = seq[: int(round(args.duration * args.rate_hz))]
            values = (int(v) for v in seq)
        try:
            sender.run(values, args.rate_hz)
        except KeyboardInterrupt:
            pass
        sender.drain()
        c = sender.counters.as_dict()
        print("joystick: sent {sent} late {late_ticks} tx_status {tx_status}".format(**c), file=text,
              flush=True)
        if args.json:
            print(json.dumps({"port": args.port, "addr64": f"{addr:016X}", "api_mode": int(sender.api_mode),
                              "rate_hz": args.rate_hz, "counters": c}), flush=True)
    finally:
        sender.close()
        if reader is not None:
            reader.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
