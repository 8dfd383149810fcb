"""Joystick source: sends joystick samples through an XBee module at a set rate.

The samples come from a profile (:mod:`host.joystick_profiles`: the paper's
trapezoid, spurious taps, a CSV replay on one axis; a diagonal move, an L-shaped move and
hoisting during travel on the three axes bridge, trolley, hoist) or from a real Linux joystick
(``/dev/input/jsN``: one of its axes with ``--axis``, several with ``--axes``). Each sample is
one TX64 (or TX16) API frame whose RF data is the firmware's joystick payload, version 2
(``host.wire.encode_joystick``: magic, version, session, seq, flags, axes, the values of axes
0, 1, ..., check) with the ENABLE flag set (the firmware drops version 1 payloads and never moves
without ENABLE; ``flags`` sends STOP or no ENABLE). A one-axis profile sends one-axis payloads
(the board reads 0 on the other axes), a multi-axis profile one value per axis. The module is the
emulated one (a pty of ``host.link_emulator``) or a real XBee on a serial port.

The samples go unicast to the paired crane's XBee: ``--dest64`` (its SH:SL), else the
``dest64`` of the pairing file. Broadcast (every crane of the PAN hears it, and a paired board
drops it) only with ``--broadcast``, with a warning. The pairing file (``--pairing``, default
:func:`default_pairing_path`) also keeps the remote's session number: every start takes the next
one and writes it back before the first sample, so the board can refuse a recording of an
earlier session (docs/firmware.md "Pairing and replay").

Command line::

    python -m host.joystick --port /dev/pts/5 --dest64 0013A20040A1B202 --profile trapezoid
    python -m host.joystick --port /dev/pts/5 --dest64 0013A20040A1B202 --profile diagonal:30
    python -m host.joystick --port /dev/ttyUSB0 --pairing crane1.json --device /dev/input/js0 --duration 60
    python -m host.joystick --port /dev/ttyUSB0 --device /dev/input/js0 --axes 0,1i,3   # 3 axes, trolley inverted

Profiles (``--profile``, :func:`load_profile`): ``trapezoid``, ``taps``, ``csv:FILE`` (one axis,
or several with a ``t_s,bridge_mps,trolley_mps[,hoist_mps]`` header), ``diagonal[:ANGLE_DEG]``,
``l``, ``hoist-travel`` (three axes).

Library::

    >>> from host.joystick import joystick_tx_frame
    >>> from host.xbee import FrameParser, parse_frame
    >>> from host.wire import decode_joystick
    >>> raw = joystick_tx_frame(seq=7, value_q15=-1200, dest64=0x0013A20040A1B202, api_mode=2)
    >>> decode_joystick(parse_frame(FrameParser(api_mode=2).feed(raw)[0]).data)
    (7, -1200)
    >>> from host.wire import decode_joystick_sample
    >>> raw = joystick_tx_frame(seq=8, value_q15=[500, -600, 0], dest64=0x0013A20040A1B202)
    >>> decode_joystick_sample(parse_frame(FrameParser(api_mode=2).feed(raw)[0]).data).values
    (500, -600, 0)

Exit codes: 0 done, 2 bad arguments or input (CSV, device, no destination, a pairing file that
cannot be read or written), 3 port cannot be opened or the module does not answer in API mode.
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
from typing import Any, Iterable, Iterator, Sequence, Union

import numpy as np

from crane_shaper import add_version_argument
from crane_shaper.vocab import add_flag
from host import joystick_profiles as profiles
from host import xbee
from host.wire import JOY_MAX_AXES, encode_joystick

#: struct js_event of linux/joystick.h: u32 time (ms), s16 value, u8 type, u8 number.
#: Stop bits the sender puts after each character to the XBee: two. An S1 module at BD 7 really
#: runs at 16 MHz / (16 x 9) = 111,111 baud, and its receiver looks for the next start bit only
#: after its own 90 us frame: a PC's 115200 8N1 (86.8 us a character) loses every second byte of
#: a frame, 8N2 (95.5 us) none (Digi's advice; the model is host.link.uart.receive).
XBEE_STOP_BITS = 2
JS_EVENT = struct.Struct("<IhBB")
JS_EVENT_BUTTON = 0x01
JS_EVENT_AXIS = 0x02
JS_EVENT_INIT = 0x80

#: One sample's command: the Q15 value of axis 0, or the values of axes 0, 1, ... (1..8 of them).
AxisValues = Union[int, Sequence[int], np.ndarray]


def axis_values(value_q15: AxisValues) -> int | list[int]:
    """One sample's command as ``encode_joystick`` takes it: an int (axis 0) or a list of ints
    (axes 0, 1, ...; a 1-D array or any sequence of 1..8). Example:
    ``axis_values(np.array([1, -2, 0], np.int16)) == [1, -2, 0]``; ``axis_values(np.int16(5)) == 5``.
    """
    if np.ndim(value_q15) == 0:
        return int(value_q15)  # type: ignore[arg-type]
    if np.ndim(value_q15) != 1:
        raise ValueError(f"a sample's values must be an int or a 1-D sequence, got shape {np.shape(value_q15)}")
    return [int(v) for v in value_q15]  # type: ignore[union-attr]


def joystick_tx_frame(seq: int, value_q15: AxisValues, *, dest64: int | None = None,
                      dest16: int | None = None, frame_id: int = 0, options: int = 0,
                      api_mode: int = 2, flags: int | None = None, session: int = 1) -> bytes:
    """The serial API frame (bytes) that sends one joystick sample through an XBee.

    TX64 to ``dest64`` (the paired crane's XBee; ``xbee.BROADCAST64`` broadcasts, which a
    paired board drops), or TX16 to ``dest16`` if given; one of them is required.
    ``frame_id`` 0 asks for no TX status; ``flags`` the payload flags (``host.wire.JOY_FLAGS``,
    default ENABLE); ``session`` the remote's session number; ``value_q15`` one int (axis 0)
    or one value per axis (axes 0, 1, ..., 1..8 of them; see :func:`axis_values`). Example:
    ``joystick_tx_frame(0, 0, dest64=0x0013A20040A1B202)[3] == 0x00`` (the TX64 frame type
    after delimiter and length).
    """
    payload = encode_joystick(seq, axis_values(value_q15), flags, session=session)
    if dest16 is not None:
        f: Any = xbee.Tx16(frame_id, dest16, options, payload)
    else:
        if dest64 is None:
            raise ValueError("dest64 and dest16 are both None: give a destination")
        f = xbee.Tx64(frame_id, dest64, options, payload)
    return xbee.encode_frame(f.to_bytes(), api_mode)


def default_pairing_path() -> str:
    """The pairing file when ``--pairing`` is not given: ``$XDG_STATE_HOME/crane-shaper/joystick.json``
    (``~/.local/state/...`` without XDG_STATE_HOME). Example: ``default_pairing_path().endswith("joystick.json")``."""
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return os.path.join(base, "crane-shaper", "joystick.json")


def read_pairing(path: str) -> dict[str, Any]:
    """The pairing file's content: ``dest64`` (int or None) and ``session`` (the last session
    this remote used, 0 if none). A missing file is an empty pairing; a broken one raises
    ValueError naming it. Example: ``read_pairing("/nonexistent")["session"] == 0``."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        return {"dest64": None, "session": 0}
    except (OSError, ValueError) as exc:
        raise ValueError(f"pairing file {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"pairing file {path}: not a JSON object")
    dest = data.get("dest64")
    sess = data.get("session", 0)
    try:
        dest_v = None if dest is None else int(str(dest), 16)
    except ValueError:
        raise ValueError(f"pairing file {path}: dest64 {dest!r} is not hex") from None
    if not isinstance(sess, int) or isinstance(sess, bool) or not 0 <= sess <= 0xFFFF:
        raise ValueError(f"pairing file {path}: session {sess!r} is not 0..65535")
    return {"dest64": dest_v, "session": sess}


def next_session(path: str, dest64: int | None) -> int:
    """Take the remote's next session number (the file's + 1, mod 2^16) and write it, with
    ``dest64``, to the pairing file before any sample uses it (atomic replace, fsync), so a
    restart never repeats a session. Raises ValueError if the file cannot be read or written.

    Example: ``next_session(tmp / "p.json", 0x0013A20040A1B202)`` -> 1 for a new file, then 2."""
    old = read_pairing(path)
    session = (old["session"] + 1) & 0xFFFF
    dest = dest64 if dest64 is not None else old["dest64"]
    tmp = f"{path}.tmp"
    try:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump({"dest64": None if dest is None else f"{dest:016X}", "session": session}, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise ValueError(f"pairing file {path}: cannot write ({exc.strerror})") from None
    return session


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


def parse_axes_map(text: str) -> tuple[list[int], list[bool]]:
    """The ``--axes`` mapping: comma-separated joystick axis numbers (0..255) for crane axes
    0, 1, ... (bridge, trolley, hoist; 1..8 of them, no repeats), each optionally suffixed ``i``
    to invert it. Returns (js axes, inverts). Example:
    ``parse_axes_map("0,1i,3") == ([0, 1, 3], [False, True, False])``.
    """
    parts = [p.strip() for p in text.split(",")]
    axes, inverts = [], []
    for p in parts:
        inv = p.endswith("i")
        num = p[:-1] if inv else p
        if not num.isdigit() or not 0 <= int(num) <= 255:
            raise ValueError(f"--axes {text!r}: {p!r} is not a joystick axis 0..255 (optionally suffixed i)")
        axes.append(int(num))
        inverts.append(inv)
    if not 1 <= len(axes) <= JOY_MAX_AXES:
        raise ValueError(f"--axes {text!r}: {len(axes)} axes, a sample carries 1..{JOY_MAX_AXES}")
    if len(set(axes)) != len(axes):
        raise ValueError(f"--axes {text!r}: a joystick axis is mapped twice")
    return axes, inverts


class JsAxisReader:
    """Follows one or several axes of a Linux joystick device in a background thread.

    ``axis`` is one joystick axis number or a sequence of them (the crane's axes 0, 1, ...
    in order, 1..8); ``invert`` one bool for all or one per axis. ``values_q15`` is the tuple
    of the latest positions (0 until an event arrives), ``value_q15`` the first's. Init events
    (type | 0x80, sent on open with the current state) count like axis events; ``events``
    counts the events of the followed axes. ``eof`` is set when the device (or a FIFO standing
    in for it) ends.
    """

    def __init__(self, path: str, axis: int | Sequence[int] = 0, invert: bool | Sequence[bool] = False) -> None:
        axes = [axis] if isinstance(axis, (int, np.integer)) else list(axis)
        inverts = [bool(invert)] * len(axes) if isinstance(invert, (bool, int)) else [bool(i) for i in invert]
        if not 1 <= len(axes) <= JOY_MAX_AXES:
            raise ValueError(f"{len(axes)} axes: follow 1..{JOY_MAX_AXES}")
        if len(inverts) != len(axes):
            raise ValueError(f"{len(inverts)} invert flags for {len(axes)} axes")
        for a in axes:
            if not (isinstance(a, (int, np.integer)) and 0 <= a <= 255):
                raise ValueError(f"axis must be 0..255, got {a!r}")
        if len(set(axes)) != len(axes):
            raise ValueError(f"axes {axes}: an axis is followed twice")
        try:
            self._fd = os.open(path, os.O_RDONLY)
        except OSError as exc:
            raise ValueError(f"device {path!r}: {exc.strerror}") from None
        self.path, self.axes, self.inverts = path, tuple(int(a) for a in axes), tuple(inverts)
        self.axis, self.invert = self.axes[0], self.inverts[0]
        self._slot = {a: k for k, a in enumerate(self.axes)}
        self.values_q15: tuple[int, ...] = (0,) * len(self.axes)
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

    @property
    def value_q15(self) -> int:
        """The first followed axis's latest position (Q15)."""
        return self.values_q15[0]

    def feed(self, chunk: bytes) -> None:
        """Take raw js_event bytes (any chunking) and update :attr:`values_q15`."""
        data = self._buf + chunk
        n = len(data) // JS_EVENT.size * JS_EVENT.size
        self._buf = data[n:]
        vals = list(self.values_q15)
        for _, value, etype, number in parse_js_events(data[:n]):
            k = self._slot.get(number)
            if etype & ~JS_EVENT_INIT & 0xFF == JS_EVENT_AXIS and k is not None:
                vals[k] = js_axis_to_q15(value, self.inverts[k])
                self.events += 1
        self.values_q15 = tuple(vals)  # one assignment: the sender never reads a half-updated sample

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

    ``port`` is a device path; ``baud`` matters only for a real serial port. The port sends
    8 data bits, no parity and :data:`XBEE_STOP_BITS` (two) stop bits (a pty takes the setting
    and ignores it; the link emulator times a PC's bytes as 8N2 by default).
    ``want_status`` asks the module for a TX status per sample (frame ids 1..255). ``dest64``
    (or ``dest16``) is the crane's XBee, required; ``session`` the remote's session number for
    this run (:func:`next_session`).
    """

    def __init__(self, port: str, *, api_mode: int = 2, baud: int = 115200,
                 dest64: int | None = None, dest16: int | None = None,
                 want_status: bool = True, session: int = 1) -> None:
        import serial  # pyserial

        if dest64 is None and dest16 is None:
            raise ValueError("no destination: give dest64 (the crane's XBee) or dest16")
        if api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {api_mode!r}")
        try:
            self.ser = serial.Serial(port, baudrate=baud, bytesize=serial.EIGHTBITS, parity=serial.PARITY_NONE,
                                     stopbits=XBEE_STOP_BITS, timeout=0)
        except (serial.SerialException, OSError) as exc:
            raise OSError(f"port {port!r}: {exc}") from None
        self.api_mode = api_mode
        self.dest64, self.dest16 = dest64, dest16
        self.session = int(session) & 0xFFFF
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

    def send(self, value_q15: AxisValues) -> None:
        """Send one sample with the next sequence number: one int (axis 0) or one value per
        axis (axes 0, 1, ...; a sequence or 1-D array of 1..8 ints)."""
        fid = 0
        if self.want_status:
            self._frame_id = self._frame_id % 255 + 1
            fid = self._frame_id
        self.ser.write(joystick_tx_frame(self.seq, axis_values(value_q15), dest64=self.dest64,
                                         dest16=self.dest16, frame_id=fid, api_mode=self.api_mode,
                                         session=self.session))
        self.seq = (self.seq + 1) & 0xFFFF
        self.counters.sent += 1

    def run(self, values: Iterable[AxisValues] | np.ndarray, rate_hz: float) -> None:
        """Send ``values`` one per tick of ``rate_hz`` Hz, on absolute deadlines.

        ``values`` is a 1-D array (or iterable) of axis 0's values, one-axis samples, or a 2-D
        ``(n_ticks, k)`` array (or an iterable of per-axis sequences), k-axis samples of axes
        0..k-1 (k 1..8; the board reads 0 on the axes not carried)."""
        if isinstance(values, np.ndarray) and not (
                values.ndim == 1 or (values.ndim == 2 and 1 <= values.shape[1] <= JOY_MAX_AXES)):
            raise ValueError(f"values of shape {values.shape}: want (n_ticks,) or (n_ticks, 1..{JOY_MAX_AXES})")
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


#: The ``--profile`` specs :func:`load_profile` knows (for its error message and the CLI help).
PROFILE_SPECS = "trapezoid, taps, csv:FILE, diagonal[:ANGLE_DEG], l or hoist-travel"


def load_profile(spec: str, rate_hz: float, *, full_speed_mps: float = 1.0) -> np.ndarray:
    """Profile from a command-line spec, per-tick Q15 values at ``rate_hz`` Hz.

    One axis (a 1-D int16 array): ``trapezoid`` (the paper's, 0.5 s of zeros after), ``taps``,
    ``csv:FILE`` (:func:`host.joystick_profiles.from_csv`; a file with per-axis columns gives
    three axes). Three axes (an ``(n_ticks, 3)`` array, bridge, trolley, hoist), each with 0.5 s
    of zeros after: ``diagonal`` (the trapezoid at 45 degrees; ``diagonal:30`` at 30 degrees
    from the bridge axis), ``l`` (bridge trapezoid, then trolley trapezoid 0.5 s after it ends),
    ``hoist-travel`` (bridge trapezoid, hoist at half speed, lowering, from 0.5 s for 1.5 s).
    Speeds in m/s map to 32767 at ``full_speed_mps``. Raises ValueError (one line) for an
    unknown spec.

    Example: ``len(load_profile("trapezoid", 200.0)) == 550 + 100`` (0.5 s of zeros after);
    ``load_profile("diagonal:30", 200.0).shape == (650, 3)``.
    """
    tail = {"full_speed_mps": full_speed_mps, "tail_s": 0.5}
    if spec == "trapezoid":
        return profiles.trapezoid(rate_hz, **tail)
    if spec == "taps":
        return profiles.taps(rate_hz)
    if spec.startswith("csv:") and len(spec) > 4:
        return profiles.from_csv(spec[4:], rate_hz, full_speed_mps=full_speed_mps)
    if spec == "diagonal" or spec.startswith("diagonal:"):
        angle = spec.partition(":")[2] or "45"
        try:
            angle_deg = float(angle)
        except ValueError:
            raise ValueError(f"profile {spec!r}: angle {angle!r} is not a number of degrees") from None
        return profiles.diagonal(rate_hz, angle_deg=angle_deg, **tail)
    if spec == "l":
        return profiles.l_move(rate_hz, **tail)
    if spec == "hoist-travel":
        return profiles.hoist_during_travel(rate_hz, **tail)
    raise ValueError(f"profile {spec!r}: want {PROFILE_SPECS}")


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
    src.add_argument("--profile", default=None,
                     help="trapezoid | taps | csv:FILE (one axis, or bridge/trolley/hoist columns) | "
                          "diagonal[:ANGLE_DEG] | l | hoist-travel (three axes: bridge, trolley, hoist); "
                          "default trapezoid")
    src.add_argument("--device", default=None, help="Linux joystick device, e.g. /dev/input/js0")
    ap.add_argument("--axis", type=int, default=None,
                    help="joystick axis number sent as crane axis 0, one-axis samples (with --device; default 0)")
    ap.add_argument("--axes", default=None,
                    help="joystick axes sent as crane axes 0, 1, ... (bridge, trolley, hoist), e.g. 0,1 or "
                         "0,1i,3 (suffix i inverts that axis; with --device, instead of --axis)")
    ap.add_argument("--invert", action="store_true", help="invert the axis (with --device and --axis)")
    ap.add_argument("--duration", type=float, default=None, help="stop after S seconds (device: default until EOF)")
    ap.add_argument("--repeat", type=int, default=1, help="play the profile N times")
    add_flag(ap, "full_speed_mps", default=1.0, help="speed that maps to 32767 (m/s, default 1)")
    ap.add_argument("--api-mode", type=int, choices=(1, 2), default=None,
                    help="API mode of the module (default: ask it with ATAP)")
    ap.add_argument("--baud", type=int, default=115200,
                    help="serial rate of a real port, bit/s (sent 8N2: two stop bits, for an XBee S1 "
                         "that really runs at 111111 at BD 7)")
    ap.add_argument("--dest64", type=_hex, default=None,
                    help="the paired crane's XBee, 64-bit hex (SH:SL); default: the pairing file's")
    ap.add_argument("--dest16", type=_hex, default=None, help="send TX16 to this 16-bit address (hex) instead")
    ap.add_argument("--broadcast", action="store_true",
                    help="send to broadcast FFFF (every crane of the PAN hears it; a paired board drops it)")
    ap.add_argument("--pairing", default=None,
                    help="pairing file: the crane's dest64 and this remote's session number "
                         "(default $XDG_STATE_HOME/crane-shaper/joystick.json)")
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
    pairing_path = args.pairing or default_pairing_path()
    try:
        paired = read_pairing(pairing_path)
    except ValueError as exc:
        print(f"joystick: {exc}", file=sys.stderr)
        return 2
    dest64 = args.dest64 if args.dest64 is not None else paired["dest64"]
    if args.broadcast:
        if args.dest64 is not None or args.dest16 is not None:
            print("joystick: --broadcast with --dest64/--dest16: choose one", file=sys.stderr)
            return 2
        dest64 = xbee.BROADCAST64
        print("joystick: warning: --broadcast: every crane on the PAN receives these samples, and a "
              "paired crane drops them (it takes unicast from its paired remote only)", file=sys.stderr)
    if dest64 is None and args.dest16 is None:
        print(f"joystick: no destination: give --dest64 (the crane's XBee SH:SL), a --pairing file "
              f"with dest64 (none in {pairing_path}), or --broadcast", file=sys.stderr)
        return 2
    reader = None
    values: Iterable[AxisValues]
    try:
        if args.axes is not None and (args.axis is not None or args.invert):
            raise ValueError("--axes with --axis or --invert: give one (invert an --axes axis with its i suffix)")
        if args.axes is not None and args.device is None:
            raise ValueError("--axes needs --device (a profile sets its own axes)")
        if args.device is not None:
            if args.axes is not None:
                reader = JsAxisReader(args.device, *parse_axes_map(args.axes))
            else:
                reader = JsAxisReader(args.device, 0 if args.axis is None else args.axis, args.invert)
        else:
            prof = load_profile(args.profile or "trapezoid", args.rate_hz, full_speed_mps=args.full_speed_mps)
    except ValueError as exc:
        print(f"joystick: {exc}", file=sys.stderr)
        return 2
    try:
        sender = JoystickSender(args.port, api_mode=args.api_mode or 2, baud=args.baud,
                                dest64=dest64, dest16=args.dest16, want_status=not args.no_status)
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
        try:
            sender.session = next_session(pairing_path, None if args.broadcast else dest64)
        except ValueError as exc:
            print(f"joystick: {exc}", file=sys.stderr)
            return 2
        if args.api_mode is None and ap_value and ap_value[-1] in (1, 2):
            sender.api_mode = ap_value[-1]
            sender.parser.set_api_mode(ap_value[-1])
        text = sys.stderr if args.json else sys.stdout
        dest_text = f"{args.dest16:04X}" if args.dest16 is not None else f"{dest64:016X}"
        print(f"joystick: module {addr:016X} AP {sender.api_mode} on {args.port}, to {dest_text}, "
              f"session {sender.session}", file=text, flush=True)
        if reader is not None:
            n_axes = len(reader.axes) if args.axes is not None else 1
        else:
            n_axes = 1 if prof.ndim == 1 else prof.shape[1]
        need_baud = args.rate_hz * len(joystick_tx_frame(0, [0] * n_axes, dest64=dest64, dest16=args.dest16,
                                                         api_mode=sender.api_mode)) * (9 + XBEE_STOP_BITS)
        if need_baud > 0.9 * args.baud:
            print(f"joystick: warning: {args.rate_hz:g} frames/s need about {need_baud:.0f} baud, "
                  f"more than 90 % of --baud {args.baud}; samples will be late", file=sys.stderr)
        if reader is not None:
            n = None if args.duration is None else int(round(args.duration * args.rate_hz))

            def live() -> Iterator[AxisValues]:
                k = 0
                while (n is None or k < n) and not (reader.eof.is_set() and n is None):
                    yield reader.values_q15 if args.axes is not None else reader.value_q15
                    k += 1
            values = live()
        else:
            seq = np.tile(prof, (args.repeat,) + (1,) * (prof.ndim - 1))
            if args.duration is not None:
                seq = seq[: int(round(args.duration * args.rate_hz))]
            values = seq
        try:
            sender.run(values, args.rate_hz)
        except KeyboardInterrupt:
            pass
        sender.drain()
        c = sender.counters.as_dict()
        print("joystick: sent {sent} late {late_ticks} tx_status {tx_status}".format(**c), file=text,
              flush=True)
        if args.json:
            print(json.dumps({"port": args.port, "addr64": f"{addr:016X}", "dest": dest_text,
                              "session": sender.session, "api_mode": int(sender.api_mode),
                              "rate_hz": args.rate_hz, "counters": c}), flush=True)
    finally:
        sender.close()
        if reader is not None:
            reader.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
