"""Two emulated XBee 802.15.4 (Series 1) modules joined by a simulated radio channel.

Each module speaks the XBee API (mode 1 or 2, see :mod:`host.xbee`) on its serial
side and sends/receives over a shared :class:`host.channel.Channel`. It answers AT
commands (local 0x08/0x09 and remote 0x17), transmits TX16/TX64 requests with the
channel's CSMA/ACK/retry/loss model, reports TX status, and hands received frames
to its host as RX16 (sender has a 16-bit MY) or RX64 (sender's MY is 0xFFFE/0xFFFF).
The serial byte time at each module's baud rate (BD, 115200 by default; 10 bits a
byte) is modelled in both directions, since a pty has no baud rate.

Two ways to use it:

1. In-process, deterministic, no threads or ptys (the simulation's use)::

    >>> from host.link_emulator import XBeePair
    >>> from host.channel import Channel
    >>> from host.xbee import Tx64, encode_frame, FrameParser, parse_frame
    >>> pair = XBeePair(channel=Channel(seed=7), api_mode=2)
    >>> b64 = pair.b.addr64
    >>> pair.write("a", encode_frame(Tx64(1, b64, 0, b"hi").to_bytes(), 2), t_s=0.0)
    >>> rx = FrameParser(api_mode=2).feed(pair.read("b", t_s=0.010))
    >>> parse_frame(rx[0]).data
    b'hi'

   A simulation loop, one joystick sample per 5 ms tick from module A to a
   firmware whose radio UART is module B::

       from host.joystick import joystick_tx_frame
       for k, v in enumerate(profile):                 # per-tick int16 values
           t = k * 0.005
           pair.write("a", joystick_tx_frame(k, int(v), api_mode=2), t)
           fw_radio_bytes(pair.read("b", t))           # bytes due by this tick

   ``write(side, bytes, t_s)`` gives bytes the host sends to module ``side`` ("a" or
   "b") at time ``t_s``; ``read(side, t_s)`` returns the bytes that module has put
   on its serial line by ``t_s`` (a frame can be split across calls, as on a real
   UART). Call with non-decreasing times. ``next_event_s()`` is the time of the
   next thing that will happen (or None). Counters: ``pair.counters()``.

2. As a real process or background thread on new ptys, existing ttys (``open:PATH``)
   or TCP sockets::

    emu = LinkEmulator(a="pty", b="tcp-client:127.0.0.1:4444", channel=Channel(seed=1))
    emu.start(); print(emu.endpoints)      # {'a': '/dev/pts/7', 'b': 'tcp-client:...'}
    ...; emu.stop(); print(emu.counters())

   or ``python -m host.link_emulator --a pty --b pty --seed 1 --loss 0.02``, which
   prints ``module A: /dev/pts/N`` and ``module B: ...`` lines, runs until killed
   or ``--duration`` s, and prints the counters at exit.

AT parameters (values big-endian, like the module): AP (1..2), HV, VR, SH, SL, MY,
DH, DL, NI (string, up to 20 chars), CE, CH (0x0B..0x1A), ID, BD (0..7 or a
non-standard rate 0x80..250000), RR (0..6), MM (0..3), PL (0..4), EC and EA (CCA and
ACK failure counts, write 0 to clear), DB (RSSI of the last packet, read only); WR,
AC, FR, RE as commands (WR no-op, AC applies queued values, FR answers OK then a
modem status 1, RE restores defaults). Unknown commands get status 2, bad values
status 3. Unlike a real module, SH, SL, HV and VR are writable here so a test can
emulate other hardware; an AP or BD change takes effect after its response.

Not emulated: transparent (AT, AP=0) mode and the +++ escape, I/O sampling, sleep,
hardware flow control, and a limit on the module's TX buffer (frames queue for
the radio without bound).
"""

from __future__ import annotations

import argparse
import heapq
import itertools
import json
import os
import selectors
import signal
import socket
import sys
import threading
import time
import tty
from dataclasses import dataclass, field
from typing import Any, Callable

from crane_shaper import add_version_argument
from host import xbee
from host.channel import Channel, GilbertElliott

BAUD_BY_BD = {0: 1200, 1: 2400, 2: 4800, 3: 9600, 4: 19200, 5: 38400, 6: 57600, 7: 115200}
#: Bits on the serial line per byte (start, 8 data, stop).
UART_BITS_PER_BYTE = 10
#: Default 64-bit addresses of the two modules (Digi OUI 0013A2).
DEFAULT_SH = 0x0013A200
DEFAULT_SL = {"a": 0x40A1B201, "b": 0x40A1B202}

# name -> (width in bytes, min, max, readable only)
_NUMERIC: dict[str, tuple[int, int, int, bool]] = {
    "AP": (1, 1, 2, False),
    "HV": (2, 0, 0xFFFF, False),
    "VR": (2, 0, 0xFFFF, False),
    "SH": (4, 0, 0xFFFFFFFF, False),
    "SL": (4, 0, 0xFFFFFFFF, False),
    "MY": (2, 0, 0xFFFF, False),
    "DH": (4, 0, 0xFFFFFFFF, False),
    "DL": (4, 0, 0xFFFFFFFF, False),
    "CE": (1, 0, 1, False),
    "CH": (1, 0x0B, 0x1A, False),
    "ID": (2, 0, 0xFFFF, False),
    "BD": (4, 0, 250000, False),
    "RR": (1, 0, 6, False),
    "MM": (1, 0, 3, False),
    "PL": (1, 0, 4, False),
    "EC": (2, 0, 0, False),
    "EA": (2, 0, 0, False),
    "DB": (1, 0, 0xFF, True),
}
_NI_MAX = 20


def _defaults(side: str, api_mode: int, bd: int) -> dict[str, Any]:
    return {"AP": api_mode, "HV": 0x1746, "VR": 0x10EF, "SH": DEFAULT_SH, "SL": DEFAULT_SL[side],
            "MY": xbee.MY_DISABLED, "DH": 0, "DL": 0, "CE": 0, "CH": 0x0C, "ID": 0x3332,
            "BD": bd, "RR": 0, "MM": 0, "PL": 4, "EC": 0, "EA": 0, "DB": 0,
            "NI": f"XBEE-{side.upper()}".encode()}


def baud_of(bd: int) -> int:
    """Serial rate in bit/s for a BD value: 0..7 index the standard table
    (7 = 115200), 0x80..250000 are the rate itself. Example: ``baud_of(3) == 9600``."""
    if bd in BAUD_BY_BD:
        return BAUD_BY_BD[bd]
    if 0x80 <= bd <= 250000:
        return bd
    raise ValueError(f"BD: {bd!r} is neither 0..7 nor a rate 0x80..250000")


@dataclass
class ModuleCounters:
    """Per-module counts (frames unless the name says bytes)."""

    bytes_in: int = 0            #: bytes received from the host
    bytes_out: int = 0           #: bytes sent to the host
    frames_in: int = 0           #: good API frames from the host
    unknown_frames: int = 0      #: good checksum, type the module does not take
    malformed_frames: int = 0    #: good checksum, too short for its type
    at_commands: int = 0
    at_errors: int = 0           #: AT responses with a non-zero status
    remote_at: int = 0           #: remote AT requests sent
    remote_at_answered: int = 0  #: of which answered by the peer
    tx_requests: int = 0
    tx_oversize: int = 0
    tx_status: dict[int, int] = field(default_factory=dict)  #: status -> count
    rx_frames: int = 0           #: RX16/RX64 frames handed to the host
    rx_bytes: int = 0            #: RF data bytes handed to the host

    def as_dict(self) -> dict[str, Any]:
        """The counters as a plain dict."""
        d = dict(self.__dict__)
        d["tx_status"] = dict(self.tx_status)
        return d


class XBeeModule:
    """One emulated S1 module: AT parameters, its API parser and its serial timing.

    Created by :class:`XBeePair`; ``side`` is "a" or "b". Times are seconds.
    """

    def __init__(self, side: str, api_mode: int = 2, bd: int = 7) -> None:
        if side not in ("a", "b"):
            raise ValueError(f"side must be 'a' or 'b', got {side!r}")
        if api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {api_mode!r}")
        baud_of(bd)
        self.side = side
        self._defaults = _defaults(side, api_mode, bd)
        self.params: dict[str, Any] = dict(self._defaults)
        self.parser = xbee.FrameParser(api_mode=api_mode)
        self.counters = ModuleCounters()
        self._queued: dict[str, Any] = {}
        self.uart_in_free_s = 0.0
        self.uart_out_free_s = 0.0
        self.radio_free_s = 0.0
        # output segments: [t_start_s, byte_time_s, data, bytes already read]
        self.out: list[list[Any]] = []

    # -------------------------------------------------------------- properties

    @property
    def api_mode(self) -> int:
        """Current API mode (AP), 1 or 2."""
        return int(self.params["AP"])

    @property
    def baud(self) -> int:
        """Serial rate in bit/s from BD."""
        return baud_of(int(self.params["BD"]))

    @property
    def byte_time_s(self) -> float:
        """Seconds per byte on the serial line (10 bits at :attr:`baud`)."""
        return UART_BITS_PER_BYTE / self.baud

    @property
    def addr64(self) -> int:
        """64-bit address SH:SL."""
        return (int(self.params["SH"]) << 32) | int(self.params["SL"])

    @property
    def my(self) -> int:
        """16-bit address MY (0xFFFE/0xFFFF: 16-bit addressing off)."""
        return int(self.params["MY"])

    @property
    def uses_64bit_source(self) -> bool:
        """True when frames from this module carry its 64-bit address (MY >= 0xFFFE)."""
        return self.my >= 0xFFFE

    # -------------------------------------------------------------- AT commands

    def at(self, command: bytes, param: bytes = b"", *, queued: bool = False,
           apply: bool = True) -> tuple[int, bytes, list[str]]:
        """Execute one AT command. Returns (status, value, actions) where actions
        lists deferred effects ("ap", "bd", "reset") for the caller to apply after
        the response is sent. Example: ``XBeeModule("a").at(b"HV")[1] == b"\\x17\\x46"``.
        """
        self.counters.at_commands += 1
        try:
            name = bytes(command).decode("ascii").upper()
        except UnicodeDecodeError:
            return self._at_fail(xbee.AT_INVALID_COMMAND)
        actions: list[str] = [] if queued else self._apply_queued()
        if name in ("WR", "AC", "FR", "RE"):
            if name == "RE":
                self._queued.clear()
                keep = {k: self.params[k] for k in ("EC", "EA", "DB")}
                self.params = dict(self._defaults)
                self.params.update(keep)
                actions += ["ap", "bd"]
            actions += self._apply_queued()
            if name == "FR":
                actions.append("reset")
            return xbee.AT_OK, b"", actions
        if name != "NI" and name not in _NUMERIC:
            return self._at_fail(xbee.AT_INVALID_COMMAND)
        if not param:
            value = self.params[name]
            if name == "NI":
                return xbee.AT_OK, bytes(value), actions
            return xbee.AT_OK, int(value).to_bytes(_NUMERIC[name][0], "big"), actions
        # set
        if name == "NI":
            if len(param) > _NI_MAX or any(not 0x20 <= b < 0x7F for b in param):
                return self._at_fail(xbee.AT_INVALID_PARAMETER)
            new: Any = bytes(param)
        else:
            width, lo, hi, read_only = _NUMERIC[name]
            if read_only or len(param) > width:
                return self._at_fail(xbee.AT_INVALID_PARAMETER)
            new = int.from_bytes(param, "big")
            if not lo <= new <= hi:
                return self._at_fail(xbee.AT_INVALID_PARAMETER)
            if name == "BD":
                try:
                    baud_of(new)
                except ValueError:
                    return self._at_fail(xbee.AT_INVALID_PARAMETER)
        if queued and not apply:
            self._queued[name] = new
            return xbee.AT_OK, b"", actions
        self.params[name] = new
        if name == "AP":
            actions.append("ap")
        if name == "BD":
            actions.append("bd")
        return xbee.AT_OK, b"", actions

    def _apply_queued(self) -> list[str]:
        acts = []
        for k, v in self._queued.items():
            self.params[k] = v
            if k == "AP":
                acts.append("ap")
            if k == "BD":
                acts.append("bd")
        self._queued.clear()
        return acts

    def _at_fail(self, status: int) -> tuple[int, bytes, list[str]]:
        self.counters.at_errors += 1
        return status, b"", []

    def bump(self, name: str) -> None:
        """Increment a saturating 16-bit counter parameter (EC or EA)."""
        self.params[name] = min(0xFFFF, int(self.params[name]) + 1)

    # -------------------------------------------------------------- serial output

    def emit(self, frame: Any, t_s: float, *, api_mode: int | None = None,
             byte_time_s: float | None = None) -> None:
        """Queue an API frame (object with to_bytes()) for the host, from time ``t_s``.
        ``api_mode``/``byte_time_s`` override the current AP/BD (for the answer to
        the command that changes them)."""
        data = xbee.encode_frame(frame.to_bytes(), api_mode or self.api_mode)
        start = max(t_s, self.uart_out_free_s)
        bt = byte_time_s or self.byte_time_s
        self.uart_out_free_s = start + len(data) * bt
        self.out.append([start, bt, data, 0])

    def take_output(self, t_s: float) -> bytes:
        """Bytes completely sent on the serial line by ``t_s`` and not yet taken."""
        got = bytearray()
        while self.out:
            seg = self.out[0]
            start, bt, data, done = seg
            n = min(len(data), int((t_s - start) / bt + 1e-9)) if t_s >= start else 0
            if n > done:
                got += data[done:n]
                seg[3] = n
            if seg[3] >= len(data):
                self.out.pop(0)
            else:
                break
        self.counters.bytes_out += len(got)
        return bytes(got)

    def next_output_s(self) -> float | None:
        """Time the next untaken output byte is complete, or None."""
        if not self.out:
            return None
        start, bt, _, done = self.out[0]
        return start + (done + 1) * bt


class XBeePair:
    """Two modules ("a", "b") on one channel; deterministic discrete-event core.

    ``channel`` defaults to a lossless ``Channel(seed=0)``. ``api_mode`` and ``bd``
    apply to both modules (change per module with AT commands or
    :meth:`set_param`). ``rssi_dbm`` is the signal strength reported in RX frames.
    See the module docstring for an example.
    """

    def __init__(self, channel: Channel | None = None, *, api_mode: int = 2, bd: int = 7,
                 rssi_dbm: int = -40) -> None:
        if not -100 <= rssi_dbm <= 0:
            raise ValueError(f"rssi_dbm must be in -100..0 dBm, got {rssi_dbm!r}")
        self.channel = channel if channel is not None else Channel(seed=0)
        self.a = XBeeModule("a", api_mode, bd)
        self.b = XBeeModule("b", api_mode, bd)
        self.rssi_dbm = rssi_dbm
        self._events: list[tuple[float, int, Callable[[float], None]]] = []
        self._seq = itertools.count()
        self.now_s = 0.0

    # -------------------------------------------------------------- public API

    def module(self, side: str) -> XBeeModule:
        """The module on ``side`` ("a" or "b")."""
        if side == "a":
            return self.a
        if side == "b":
            return self.b
        raise ValueError(f"side must be 'a' or 'b', got {side!r}")

    def peer(self, m: XBeeModule) -> XBeeModule:
        """The other module."""
        return self.b if m is self.a else self.a

    def set_param(self, side: str, name: str, value: int | bytes) -> None:
        """Set an AT parameter directly (no serial traffic). Raises ValueError if the
        module would reject it. Example: ``pair.set_param("a", "MY", 0x1234)``."""
        m = self.module(side)
        if isinstance(value, bytes):
            param = value
        else:
            width = _NUMERIC.get(name.upper(), (4,))[0]
            if not 0 <= int(value) < (1 << (8 * width)):
                raise ValueError(f"{name}: value {value!r} does not fit {width} bytes")
            param = int(value).to_bytes(width, "big")
        status, _, actions = m.at(name.encode(), param)
        if status != xbee.AT_OK or not param:
            raise ValueError(f"{name}: value {value!r} rejected (AT status {status})")
        self._apply_actions(m, actions, self.now_s)

    def write(self, side: str, data: bytes, t_s: float) -> None:
        """Bytes from the host to module ``side`` at ``t_s`` s (they arrive one serial
        byte time apart after any earlier bytes)."""
        self.advance(t_s)
        m = self.module(side)
        m.counters.bytes_in += len(data)
        bt = m.byte_time_s
        t = max(t_s, m.uart_in_free_s)
        for i, fd in m.parser.feed_positions(bytes(data)):
            self._at(t + (i + 1) * bt, lambda tt, m=m, fd=fd: self._host_frame(m, fd, tt))
        m.uart_in_free_s = t + len(data) * bt

    def advance(self, t_s: float) -> None:
        """Run every event due at or before ``t_s`` s. Time never goes back: a
        ``t_s`` before the last one raises ValueError."""
        if t_s < self.now_s - 1e-9:
            raise ValueError(f"t_s: {t_s!r} s is before the emulator's time {self.now_s!r} s")
        while self._events and self._events[0][0] <= t_s:
            t, _, fn = heapq.heappop(self._events)
            self.now_s = max(self.now_s, t)
            fn(t)
        self.now_s = max(self.now_s, t_s)

    def read(self, side: str, t_s: float) -> bytes:
        """Bytes module ``side`` has sent to its host by ``t_s`` s (advances to t_s).
        Output waits until read, so read both sides (or send with frame id 0 so
        no TX status frames pile up)."""
        self.advance(t_s)
        return self.module(side).take_output(t_s)

    def next_event_s(self) -> float | None:
        """Time of the next internal event or output byte, or None if idle."""
        times = [e[0] for e in self._events[:1]]
        for m in (self.a, self.b):
            t = m.next_output_s()
            if t is not None:
                times.append(t)
        return min(times) if times else None

    def counters(self) -> dict[str, Any]:
        """Snapshot of all counters: channel, and per module (with parser counts)."""
        out: dict[str, Any] = {"channel": self.channel.counters.as_dict()}
        for m in (self.a, self.b):
            d = m.counters.as_dict()
            d["parser"] = m.parser.counters.as_dict()
            out[m.side] = d
        return out

    # -------------------------------------------------------------- internals

    def _at(self, t: float, fn: Callable[[float], None]) -> None:
        heapq.heappush(self._events, (t, next(self._seq), fn))

    def _apply_actions(self, m: XBeeModule, actions: list[str], t: float) -> None:
        for a in actions:
            if a == "ap":
                m.parser.set_api_mode(m.api_mode)
            elif a == "reset":
                self._at(t + 0.1, lambda tt, m=m: m.emit(xbee.ModemStatus(xbee.MODEM_WATCHDOG_RESET), tt))

    def _host_frame(self, m: XBeeModule, fd: bytes, t: float) -> None:
        m.counters.frames_in += 1
        try:
            f = xbee.parse_frame(fd)
        except ValueError:
            m.counters.malformed_frames += 1
            return
        if isinstance(f, xbee.AtCommand):
            mode, bt = m.api_mode, m.byte_time_s  # an AP/BD change applies after the answer
            status, value, actions = m.at(f.command, f.param, queued=f.queued, apply=not f.queued)
            m.emit(xbee.AtResponse(f.frame_id, bytes(f.command[:2]), status, value), t,
                   api_mode=mode, byte_time_s=bt)
            self._apply_actions(m, actions, t)
        elif isinstance(f, (xbee.Tx64, xbee.Tx16)):
            self._tx(m, f, t)
        elif isinstance(f, xbee.RemoteAtCommand):
            self._remote_at(m, f, t)
        else:
            m.counters.unknown_frames += 1

    def _receiver_hears(self, src: XBeeModule, dst: XBeeModule, broadcast_pan: bool) -> bool:
        return (src.params["CH"] == dst.params["CH"]
                and (broadcast_pan or src.params["ID"] == dst.params["ID"]))

    def _tx(self, m: XBeeModule, f: xbee.Tx64 | xbee.Tx16, t: float) -> None:
        m.counters.tx_requests += 1
        peer = self.peer(m)
        if len(f.data) > xbee.MAX_RF_PAYLOAD:
            m.counters.tx_oversize += 1
            self._tx_status(m, f.frame_id, xbee.TX_STATUS_PAYLOAD_TOO_LARGE, t)
            return
        if isinstance(f, xbee.Tx64):
            broadcast = f.dst64 == xbee.BROADCAST64
            addressed = broadcast or f.dst64 == peer.addr64
            dst_len = 2 if broadcast else 8
        else:
            broadcast = f.dst16 == xbee.BROADCAST16
            addressed = broadcast or (f.dst16 == peer.my and peer.my < 0xFFFE)
            dst_len = 2
        mm = int(m.params["MM"])
        ack = not broadcast and not (f.options & xbee.TX_OPT_DISABLE_ACK) and mm in (0, 2)
        hears = addressed and self._receiver_hears(m, peer, bool(f.options & xbee.TX_OPT_BROADCAST_PAN))
        start = max(t, m.radio_free_s)
        out = self.channel.transmit(f.data, start, ack=ack, receiver=hears,
                                    src_addr_len=8 if m.uses_64bit_source else 2,
                                    dst_addr_len=dst_len, xbee_retries=int(m.params["RR"]),
                                    dedupe=mm in (0, 3), dst=peer.side)
        m.radio_free_s = out.t_done_s
        if out.status == xbee.TX_STATUS_NO_ACK:
            m.bump("EA")
        elif out.status == xbee.TX_STATUS_CCA_FAILURE:
            m.bump("EC")
        self._tx_status(m, f.frame_id, out.status, out.t_done_s)
        opts = (xbee.RX_OPT_ADDRESS_BROADCAST if broadcast else 0) | (
            xbee.RX_OPT_PAN_BROADCAST if f.options & xbee.TX_OPT_BROADCAST_PAN else 0)
        if m.uses_64bit_source:
            rx: Any = xbee.Rx64(m.addr64, -self.rssi_dbm, opts, bytes(f.data))
        else:
            rx = xbee.Rx16(m.my, -self.rssi_dbm, opts, bytes(f.data))
        for ta in out.deliveries_s:
            self._at(ta, lambda tt, rx=rx, peer=peer: self._deliver(peer, rx, tt))

    def _tx_status(self, m: XBeeModule, frame_id: int, status: int, t: float) -> None:
        m.counters.tx_status[status] = m.counters.tx_status.get(status, 0) + 1
        if frame_id:
            self._at(t, lambda tt: m.emit(xbee.TxStatus(frame_id, status), tt))

    def _deliver(self, peer: XBeeModule, rx: Any, t: float) -> None:
        peer.params["DB"] = -self.rssi_dbm
        peer.counters.rx_frames += 1
        peer.counters.rx_bytes += len(rx.data)
        peer.emit(rx, t)

    def _remote_at(self, m: XBeeModule, f: xbee.RemoteAtCommand, t: float) -> None:
        m.counters.remote_at += 1
        peer = self.peer(m)
        if f.dst64 in (xbee.BROADCAST64, 0, 0xFFFFFFFFFFFFFFFF):  # 64-bit unknown: use dst16
            addressed = f.dst16 == peer.my and peer.my < 0xFFFE
        else:
            addressed = f.dst64 == peer.addr64
        hears = addressed and self._receiver_hears(m, peer, False)
        req_len = len(f.to_bytes()) - 1
        start = max(t, m.radio_free_s)
        out = self.channel.transmit(req_len, start, ack=True, receiver=hears,
                                    src_addr_len=8 if m.uses_64bit_source else 2,
                                    dst_addr_len=8, dst=peer.side)
        m.radio_free_s = out.t_done_s
        cmd = bytes(f.command[:2])

        def fail(tt: float) -> None:
            m.emit(xbee.RemoteAtResponse(f.frame_id, f.dst64, f.dst16, cmd, xbee.AT_TX_FAILURE), tt)

        if not out.deliveries_s:
            if f.frame_id:
                self._at(out.t_done_s, fail)
            return

        def at_peer(tt: float) -> None:
            status, value, actions = peer.at(cmd, f.param)
            self._apply_actions(peer, actions, tt)
            resp = xbee.RemoteAtResponse(f.frame_id, peer.addr64, peer.my, cmd, status, value)
            back = self.channel.transmit(len(resp.to_bytes()) - 1, max(tt, peer.radio_free_s),
                                         ack=True, receiver=True,
                                         src_addr_len=8, dst_addr_len=8, dst=m.side)
            peer.radio_free_s = back.t_done_s
            if not f.frame_id:
                return
            if back.deliveries_s:
                def answered(t2: float) -> None:
                    m.counters.remote_at_answered += 1
                    m.emit(resp, t2)
                self._at(back.deliveries_s[0], answered)
            else:
                self._at(back.t_done_s, fail)

        self._at(out.deliveries_s[0], at_peer)


# ------------------------------------------------------------------ endpoints


class _PtyEndpoint:
    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.label = os.ttyname(self.slave)
        self._pending = bytearray()
        self.dropped_bytes = 0

    def fileobjs(self) -> list[Any]:
        return [self.master]

    def on_readable(self, fobj: Any) -> bytes:
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:  # EIO when no one has the slave open
            return b""

    def write(self, data: bytes) -> None:
        self._pending += data
        if len(self._pending) > 65536:  # nobody reads: keep the newest bytes only
            cut = len(self._pending) - 65536
            self.dropped_bytes += cut
            del self._pending[:cut]
        while self._pending:
            try:
                n = os.write(self.master, self._pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.dropped_bytes += len(self._pending)
                self._pending.clear()
                return
            del self._pending[:n]

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class _TtyEndpoint(_PtyEndpoint):
    """An existing serial device or pty opened by path (e.g. the native firmware's
    radio pty, QEMU's ``-serial pty``, or a USB serial adapter)."""

    def __init__(self, path: str) -> None:
        try:
            fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise ValueError(f"endpoint open:{path}: {exc.strerror}") from None
        if os.isatty(fd):
            tty.setraw(fd)
        self.master = fd
        self.slave = -1
        self.label = f"open:{path}"
        self._pending = bytearray()
        self.dropped_bytes = 0

    def close(self) -> None:
        try:
            os.close(self.master)
        except OSError:
            pass


class _TcpEndpoint:
    """TCP server (accepts one client at a time) or client (connects, retries)."""

    def __init__(self, spec: str) -> None:
        self.dropped_bytes = 0
        self.conn: socket.socket | None = None
        self.listener: socket.socket | None = None
        parts = spec.split(":")
        if parts[0] == "tcp-server" and len(parts) in (2, 3):
            host = "127.0.0.1" if len(parts) == 2 else parts[1]
            port = _port(parts[-1], spec)
            self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.listener.bind((host, port))
            self.listener.listen(1)
            self.listener.setblocking(False)
            self.label = f"tcp-server:{host}:{self.listener.getsockname()[1]}"
        elif parts[0] == "tcp-client" and len(parts) == 3:
            self.addr = (parts[1], _port(parts[2], spec))
            self.label = f"tcp-client:{parts[1]}:{self.addr[1]}"
            self._next_try = 0.0
        else:
            raise ValueError(f"endpoint {spec!r}: expected pty, open:PATH, tcp-server:PORT, "
                             "tcp-server:HOST:PORT or tcp-client:HOST:PORT")

    def poll_connect(self) -> bool:
        """Client: try to connect if not connected. Returns True when it connected now."""
        if self.listener is not None or self.conn is not None:
            return False
        now = time.monotonic()
        if now < self._next_try:
            return False
        self._next_try = now + 0.2
        try:
            c = socket.create_connection(self.addr, timeout=0.2)
        except OSError:
            return False
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        c.setblocking(False)
        self.conn = c
        return True

    def fileobjs(self) -> list[Any]:
        out: list[Any] = []
        if self.listener is not None:
            out.append(self.listener)
        if self.conn is not None:
            out.append(self.conn)
        return out

    def on_readable(self, fobj: Any) -> bytes:
        if fobj is self.listener:
            try:
                c, _ = self.listener.accept()
            except OSError:
                return b""
            if self.conn is not None:
                self.conn.close()
            c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            c.setblocking(False)
            self.conn = c
            return b""
        try:
            data = fobj.recv(4096)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:
            self._drop_conn()
        return data

    def _drop_conn(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            except OSError:
                pass
        self.conn = None

    def write(self, data: bytes) -> None:
        if self.conn is None:
            self.dropped_bytes += len(data)
            return
        try:
            self.conn.sendall(data)
        except (BlockingIOError, InterruptedError):
            self.dropped_bytes += len(data)
        except OSError:
            self.dropped_bytes += len(data)
            self._drop_conn()

    def close(self) -> None:
        self._drop_conn()
        if self.listener is not None:
            self.listener.close()


def _port(text: str, spec: str) -> int:
    try:
        p = int(text)
    except ValueError:
        raise ValueError(f"endpoint {spec!r}: port {text!r} is not a number") from None
    if not 0 <= p <= 65535:
        raise ValueError(f"endpoint {spec!r}: port {p} outside 0..65535")
    return p


def make_endpoint(spec: str) -> "_PtyEndpoint | _TcpEndpoint":
    """Open an endpoint from a spec: "pty" (a new pty; its path is the label),
    "open:PATH" (an existing tty/pty, e.g. the native firmware's radio pty),
    "tcp-server:PORT" (PORT 0 picks a free one), "tcp-server:HOST:PORT" or
    "tcp-client:HOST:PORT" (for QEMU's ``-serial tcp:HOST:PORT,server=on``)."""
    if spec == "pty":
        return _PtyEndpoint()
    if spec.startswith("open:") and len(spec) > 5:
        return _TtyEndpoint(spec[5:])
    return _TcpEndpoint(spec)


class LinkEmulator:
    """Runs an :class:`XBeePair` in real time on two endpoints in a background thread.

    ``a``/``b`` are endpoint specs (see :func:`make_endpoint`). ``endpoints`` maps
    "a"/"b" to the pty path or TCP address once constructed. Example::

        emu = LinkEmulator(channel=Channel(seed=1, loss=0.01))
        emu.start()
        ...  # open emu.endpoints["a"] and ["b"] with any XBee API program
        emu.stop()
    """

    def __init__(self, a: str = "pty", b: str = "pty", *, channel: Channel | None = None,
                 api_mode: int = 2, bd: int = 7, pair: XBeePair | None = None) -> None:
        self.pair = pair if pair is not None else XBeePair(channel, api_mode=api_mode, bd=bd)
        self._eps = {"a": make_endpoint(a)}
        try:
            self._eps["b"] = make_endpoint(b)
        except Exception:
            self._eps["a"].close()
            raise
        self.endpoints = {k: e.label for k, e in self._eps.items()}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()

    def __enter__(self) -> "LinkEmulator":
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def start(self) -> None:
        """Start the background thread."""
        if self._thread is not None:
            raise RuntimeError("LinkEmulator already started")
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="link-emulator", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and close the endpoints (a second call does nothing)."""
        if self._stop.is_set():
            return
        self._stop.set()
        os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=5)
        for e in self._eps.values():
            e.close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def set_param(self, side: str, name: str, value: int | bytes) -> None:
        """Thread-safe :meth:`XBeePair.set_param` while the emulator runs."""
        with self._lock:
            self.pair.set_param(side, name, value)

    def counters(self) -> dict[str, Any]:
        """Snapshot of the pair's counters plus bytes dropped at each endpoint."""
        with self._lock:
            c = self.pair.counters()
            for k, e in self._eps.items():
                c[k]["endpoint_dropped_bytes"] = e.dropped_bytes
            return c

    def _now(self) -> float:
        return time.monotonic() - self._t0

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._wake_r, selectors.EVENT_READ, None)
        registered: dict[Any, str] = {}
        try:
            while not self._stop.is_set():
                for side, ep in self._eps.items():
                    if isinstance(ep, _TcpEndpoint):
                        ep.poll_connect()
                    objs = ep.fileobjs()
                    for o in list(registered):
                        if registered[o] == side and o not in objs:
                            try:
                                sel.unregister(o)
                            except (KeyError, ValueError):
                                pass
                            del registered[o]
                    for o in objs:
                        if o not in registered:
                            sel.register(o, selectors.EVENT_READ, side)
                            registered[o] = side
                with self._lock:
                    nxt = self.pair.next_event_s()
                # wake for the next due byte/event, but not more often than every
                # 0.5 ms: output is then written in small bursts, as a USB serial would
                timeout = 0.05 if nxt is None else min(0.05, max(0.0005, nxt - self._now()))
                for key, _ in sel.select(timeout):
                    if key.data is None:
                        try:
                            os.read(self._wake_r, 64)
                        except OSError:
                            pass
                        continue
                    side = key.data
                    data = self._eps[side].on_readable(key.fileobj)
                    if data:
                        with self._lock:
                            self.pair.write(side, data, self._now())
                now = self._now()
                with self._lock:
                    outs = {s: self.pair.read(s, now) for s in ("a", "b")}
                for s, data in outs.items():
                    if data:
                        self._eps[s].write(data)
                    elif isinstance(self._eps[s], _PtyEndpoint):
                        self._eps[s].write(b"")  # flush pending
        finally:
            sel.close()


# ------------------------------------------------------------------ CLI


def _pair_floats(text: str, n_min: int, n_max: int, name: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"{name}: {text!r} is not comma-separated numbers") from None
    if not n_min <= len(vals) <= n_max:
        raise ValueError(f"{name}: expected {n_min}..{n_max} numbers, got {len(vals)}")
    return vals


def build_channel(args: argparse.Namespace) -> Channel:
    """Channel from parsed command-line arguments (raises ValueError on bad values)."""
    ge = None
    if args.burst is not None:
        rate, mean = _pair_floats(args.burst, 2, 2, "--burst")
        ge = GilbertElliott.from_burst(rate, mean)
    if args.ge is not None:
        if ge is not None:
            raise ValueError("--burst and --ge: give only one")
        ge = GilbertElliott(*_pair_floats(args.ge, 2, 4, "--ge"))
    return Channel(seed=args.seed, loss=args.loss, ge=ge, corrupt=args.corrupt,
                   latency_s=args.latency_ms / 1000.0, jitter_s=args.jitter_ms / 1000.0,
                   cca_busy=args.cca_busy)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: run the emulator until killed or --duration s."""
    ap = argparse.ArgumentParser(prog="python -m host.link_emulator", description=__doc__.split("\n")[0])
    add_version_argument(ap)
    ap.add_argument("--a", default="pty",
                    help="module A endpoint: pty | open:PATH | tcp-server:PORT | tcp-client:HOST:PORT")
    ap.add_argument("--b", default="pty", help="module B endpoint (same forms)")
    ap.add_argument("--seed", type=int, default=0, help="seed of every random choice")
    ap.add_argument("--loss", type=float, default=0.0, help="independent frame loss probability")
    ap.add_argument("--burst", default=None, metavar="RATE,MEAN_FRAMES",
                    help="Gilbert-Elliott bursty loss: long-run loss fraction and mean burst length in frames")
    ap.add_argument("--ge", default=None, metavar="P_GB,P_BG[,LOSS_GOOD,LOSS_BAD]",
                    help="Gilbert-Elliott chain given directly (per-frame probabilities)")
    ap.add_argument("--corrupt", type=float, default=0.0, help="probability a frame fails its FCS")
    ap.add_argument("--latency-ms", type=float, default=0.0, help="extra delivery latency, ms")
    ap.add_argument("--jitter-ms", type=float, default=0.0, help="uniform extra delivery jitter 0..J ms")
    ap.add_argument("--cca-busy", type=float, default=0.0, help="probability a CCA finds outside interference")
    ap.add_argument("--api-mode", type=int, choices=(1, 2), default=2, help="AP of both modules")
    ap.add_argument("--bd", type=int, default=7, help="BD of both modules (7 = 115200 baud)")
    ap.add_argument("--my", default=None, metavar="MY_A,MY_B",
                    help="16-bit addresses in hex (default FFFE,FFFE: receivers get RX64)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    args = ap.parse_args(argv)
    try:
        channel = build_channel(args)
        baud_of(args.bd)
        emu = LinkEmulator(args.a, args.b, channel=channel, api_mode=args.api_mode, bd=args.bd)
    except (ValueError, OSError) as exc:
        print(f"link_emulator: {exc}", file=sys.stderr)
        return 2
    if args.my is not None:
        try:
            my_a, my_b = (int(x, 16) for x in args.my.split(","))
            emu.pair.set_param("a", "MY", my_a)
            emu.pair.set_param("b", "MY", my_b)
        except ValueError as exc:
            print(f"link_emulator: --my: {exc}", file=sys.stderr)
            emu.stop()
            return 2
    for side in ("a", "b"):
        m = emu.pair.module(side)
        print(f"module {side.upper()}: {emu.endpoints[side]}")
        print(f"  {side.upper()} address {m.addr64:016X} MY {m.my:04X} AP {m.api_mode} baud {m.baud}")
    sys.stdout.flush()
    done = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        done.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    emu.start()
    done.wait(timeout=args.duration)
    emu.stop()
    print("counters " + json.dumps(emu.counters(), sort_keys=True))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
