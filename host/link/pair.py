"""The discrete-event core of the link emulator: two :class:`~host.link.module.XBeeModule`
on one :class:`host.channel.Channel`, deterministic, no threads, no I/O.

``write(side, bytes, t_s)`` gives the bytes a host sends to module ``side`` ("a" or "b")
at ``t_s`` s; ``read(side, t_s)`` returns the bytes that host has received from its module by
``t_s`` (a frame can be split across calls, as on a real UART). Times must not decrease.

Each serial line has two ends with their own rates. The module's UART runs at the real rate
of its BD (:func:`~host.link.module.real_baud_of`: 111,111 baud at BD 7) and sends 8N1; the
host end of each line has its own settings (:class:`HostSide`: rate and 1 or 2 stop bits, 8
data bits, no parity). By default side A (the PC) uses the nominal rate of BD with two stop
bits, as the project's host tools send, and side B (the board) the board's UART1 rate
(:data:`~host.link.module.BOARD_RADIO_BAUD`) with one. Every character in both directions
goes through the receive model :func:`host.link.uart.receive`: a character the receiver does
not get intact is dropped and counted (the module's ``framing_errors``, the host side's
``host.framing_errors``), so a rate mismatch shows up as lost bytes and broken frames.
Example::

    >>> from host.link.pair import XBeePair
    >>> from host.channel import Channel
    >>> from host.xbee import Tx64, encode_frame, FrameParser, parse_frame
    >>> pair = XBeePair(channel=Channel(seed=7), api_mode=2)
    >>> pair.write("a", encode_frame(Tx64(1, pair.b.addr64, 0, b"hi").to_bytes(), 2), t_s=0.0)
    >>> parse_frame(FrameParser(api_mode=2).feed(pair.read("b", t_s=0.010))[0]).data
    b'hi'
"""

from __future__ import annotations

import collections
import heapq
import itertools
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from host import xbee
from host.channel import Channel
from host.link.module import (ADC_PINS, AT_PARAMS, BOARD_RADIO_BAUD, BOARD_RADIO_BD, MY_16BIT_OFF,
                              PIN_ADC, PIN_DIGITAL_IN, AtEffect, XBeeModule, baud_of, real_baud_of)
from host.link.uart import RX_16550, RX_FULL_FRAME, STOP_BITS, SerialSettings, UartReceiver, check_baud

#: The analog and digital inputs of a sampling module at time t_s: the voltage of each AD pin
#: as a fraction of VREF (AD0 first; missing pins read 0) and the levels of the DIO lines as
#: a 9-bit word (bit n = DIOn).
PinInputs = Callable[[float], tuple[Sequence[float], int]]

#: Delay from an FR (software reset) answer to the module's watchdog-reset modem status, s.
RESET_DELAY_S = 0.1
#: Remote AT: a 64-bit destination of broadcast, zero or all ones means "address by dst16".
_DST64_UNKNOWN = (xbee.BROADCAST64, 0, 0xFFFFFFFFFFFFFFFF)


#: Default stop bits the host of each side sends with: the PC two (Digi's advice for a host
#: at 115200 into a module that runs at 111,111), the board one.
DEFAULT_HOST_STOP_BITS = {"a": 2, "b": 1}
#: The receiver of each side's host (:class:`~host.link.uart.RxTiming`): the PC's USB serial
#: adapter is not known, so the conservative model; the board's UART1 is the LPC17xx's
#: 16550-style receiver (the LPC1768 emulator, :mod:`hil.lpc1768_serial`, samples the same way).
HOST_RX_TIMING = {"a": RX_FULL_FRAME, "b": RX_16550}


@dataclass
class HostSide:
    """The host end of one module's serial line: its settings and what its UART did.

    ``baud`` (bit/s) None means the side's default, which follows the module's BD: side A
    the nominal rate of BD (a PC opens its port at the rate BD names), side B the board's
    UART1 rate (:data:`~host.link.module.BOARD_RADIO_BAUD`) while the module runs the board's
    BD 7, else the module's real rate (a host that matches it exactly). ``stop_bits`` (1 or 2)
    is what the host sends with; as a receiver it checks one stop bit. 8 data bits, no parity.
    """

    baud: float | None = None
    stop_bits: int = 1
    #: Bytes the host sent to its module.
    bytes_sent: int = 0
    #: Bytes the host received intact from its module.
    bytes_received: int = 0
    #: The host's UART receiver (the module's output).
    rx: UartReceiver = field(default_factory=UartReceiver)
    #: When the host's line to its module is free for its next character (s).
    tx_free_s: float = 0.0
    #: Bytes received, not yet read: (time received s, byte).
    ready: collections.deque = field(default_factory=collections.deque)

    def counters(self) -> dict[str, int]:
        """``bytes_sent``, ``bytes_received`` and ``framing_errors`` (characters from the module
        the host's UART did not receive intact)."""
        return {"bytes_sent": self.bytes_sent, "bytes_received": self.bytes_received,
                "framing_errors": self.rx.framing_errors}


class XBeePair:
    """Two modules ("a", "b") on one channel; deterministic discrete-event core.

    ``channel`` defaults to a lossless ``Channel(seed=0)``. ``api_mode`` and ``bd``
    apply to both modules (change per module with AT commands or
    :meth:`set_param`). ``rssi_dbm`` is the signal strength reported in RX frames.
    ``a_baud``/``a_stop_bits`` and ``b_baud``/``b_stop_bits`` are the host end of each
    module's serial line (:class:`HostSide`; a baud of None: the side's default, which
    follows BD; stop bits default 2 on side A, 1 on side B); :meth:`set_host` changes them.
    See the module docstring for an example.
    """

    def __init__(self, channel: Channel | None = None, *, api_mode: int = 2, bd: int = 7,
                 rssi_dbm: int = -40, a_baud: float | None = None, a_stop_bits: int | None = None,
                 b_baud: float | None = None, b_stop_bits: int | None = None) -> None:
        if not -100 <= rssi_dbm <= 0:
            raise ValueError(f"rssi_dbm must be in -100..0 dBm, got {rssi_dbm!r}")
        self.channel = channel if channel is not None else Channel(seed=0)
        self.a = XBeeModule("a", api_mode, bd)
        self.b = XBeeModule("b", api_mode, bd)
        self.hosts: dict[str, HostSide] = {
            side: HostSide(stop_bits=DEFAULT_HOST_STOP_BITS[side], rx=UartReceiver(HOST_RX_TIMING[side]))
            for side in ("a", "b")}
        self.set_host("a", baud=a_baud, stop_bits=a_stop_bits)
        self.set_host("b", baud=b_baud, stop_bits=b_stop_bits)
        self.rssi_dbm = rssi_dbm
        self._events: list[tuple[float, int, Callable[[float], None]]] = []
        self._seq = itertools.count()
        self.now_s = 0.0
        # I/O sampling per side: the pin model, ADC noise (LSB rms), its generator, the
        # samples of the packet being filled, and a generation number that retires the
        # scheduled sample of an older IR.
        self._pins: dict[str, PinInputs] = {}
        self._noise_lsb: dict[str, float] = {}
        self._rng: dict[str, np.random.Generator] = {}
        self._io_pending: dict[str, list[tuple[int, tuple[int, ...]]]] = {"a": [], "b": []}
        self._io_gen: dict[str, int] = {"a": 0, "b": 0}
        #: Frames third nodes put on the air (:meth:`air_frame`).
        self.air_frames = 0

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
            spec = AT_PARAMS.get(name.upper())
            width = spec.width if spec is not None else 4
            if not 0 <= int(value) < (1 << (8 * width)):
                raise ValueError(f"{name}: value {value!r} does not fit {width} bytes")
            param = int(value).to_bytes(width, "big")
        status, _, effects = m.at(name.encode(), param)
        if status != xbee.AT_OK or not param:
            raise ValueError(f"{name}: value {value!r} rejected (AT status {status})")
        self._apply_effects(m, effects, self.now_s)

    def set_host(self, side: str, *, baud: float | None = None, stop_bits: int | None = None) -> None:
        """Set the host end of module ``side``'s serial line: ``baud`` in bit/s (None: the
        side's default, :class:`HostSide`) and ``stop_bits`` (1 or 2; None: unchanged).
        Raises ValueError for a rate that is not > 0 or stop bits other than 1 and 2.
        Example: ``pair.set_host("a", baud=115200, stop_bits=1)`` (a PC sending 8N1)."""
        self.module(side)
        h = self.hosts[side]
        new_baud = None if baud is None else check_baud(baud)
        new_stop = h.stop_bits if stop_bits is None else stop_bits
        if new_stop not in STOP_BITS:
            raise ValueError(f"stop_bits must be 1 or 2, got {stop_bits!r}")
        h.baud, h.stop_bits = new_baud, int(new_stop)

    def host_settings(self, side: str, bd: int | None = None) -> SerialSettings:
        """The settings of the host end of module ``side``'s line, its default rate resolved
        for ``bd`` (None: the module's BD now). Example: ``XBeePair().host_settings("a")`` is
        ``SerialSettings(baud=115200.0, stop_bits=2)``."""
        m = self.module(side)
        return SerialSettings(self._host_baud(side, int(m.params["BD"]) if bd is None else int(bd)),
                              self.hosts[side].stop_bits)

    def _host_baud(self, side: str, bd: int) -> float:
        """The host of ``side``'s rate (bit/s) while its module runs BD ``bd``."""
        h = self.hosts[side]
        if h.baud is not None:
            return h.baud
        if side == "a":
            return float(baud_of(bd))
        if baud_of(bd) == baud_of(BOARD_RADIO_BD):
            return BOARD_RADIO_BAUD
        return real_baud_of(bd)

    def set_pins(self, side: str, pins: PinInputs | None, *, noise_lsb: float = 0.0, seed: int = 0) -> None:
        """Give module ``side`` analog and digital inputs to sample (None: take them away).

        With D0..D5 = 2 (ADC), D0..D8 = 3 (digital input) and IR > 0 the module samples its
        pins every IR ms (10-bit: ``round(fraction x 1023 + noise)``, clipped to 0..1023;
        ``noise_lsb`` is the rms of Gaussian ADC noise in LSB, from a generator seeded with
        ``seed``), and every IT samples sends one I/O sample packet to DH:DL (DH 0 and DL below
        0xFFFF: 16-bit address DL; DL 0xFFFF: broadcast), which the receiver delivers as 0x82
        (the sender's MY >= 0xFFFE) or 0x83. Example::

            pair.set_param("a", "D0", 2); pair.set_param("a", "IR", 5)
            pair.set_pins("a", lambda t: ([0.5], 0), noise_lsb=0.5)
        """
        if not noise_lsb >= 0.0 or not np.isfinite(noise_lsb):
            raise ValueError(f"noise_lsb must be a finite rms >= 0 LSB, got {noise_lsb!r}")
        m = self.module(side)
        if pins is None:
            self._pins.pop(side, None)
        else:
            self._pins[side] = pins
            self._noise_lsb[side] = float(noise_lsb)
            self._rng[side] = np.random.default_rng(seed)
        self._restart_sampling(m, self.now_s)

    def write(self, side: str, data: bytes, t_s: float) -> None:
        """Bytes from the host to module ``side`` at ``t_s`` s: the host sends them back to back
        with its settings (:meth:`host_settings`) after any earlier bytes; the module's UART
        (at its real rate) receives those it gets intact (:func:`host.link.uart.receive`), each
        at the end of its frame, and drops the others (its ``framing_errors``)."""
        self.advance(t_s)
        m = self.module(side)
        h = self.hosts[side]
        data = bytes(data)
        m.counters.bytes_in += len(data)
        h.bytes_sent += len(data)
        tx = self.host_settings(side)
        step = tx.char_time_s
        t0 = max(t_s, h.tx_free_s)
        rx_baud = m.real_baud
        got: list[tuple[float, int]] = []
        for i, b in enumerate(data):
            got += m.uart_rx.push(t0 + i * step, b, tx.baud, rx_baud)
        h.tx_free_s = t0 + len(data) * step
        self._module_receives(m, got)
        p = m.uart_rx.pending
        if p is not None:  # the last character's stop sample waits for the next edge, or none
            token = p.token

            def settle(tt: float, m: XBeeModule = m, token: int = token) -> None:
                q = m.uart_rx.pending
                if q is not None and q.token == token:
                    self._module_receives(m, m.uart_rx.settle_idle(tt))
            self._at(m.uart_rx.pending_until_s, settle)

    def _module_receives(self, m: XBeeModule, got: list[tuple[float, int]]) -> None:
        """Bytes module ``m``'s UART received, (time s, byte) each: into its frame parser, each
        frame handled at the time its last byte was received."""
        m.counters.framing_errors = m.uart_rx.framing_errors
        if not got:
            return
        for i, fd in m.parser.feed_positions(bytes(b for _, b in got)):
            self._at(got[i][0], lambda tt, m=m, fd=fd: self._host_frame(m, fd, tt))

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
        """Bytes the host of module ``side`` has received by ``t_s`` s (advances to t_s): the
        module's 8N1 characters at its real rate through the host's UART at the host's rate
        (:func:`host.link.uart.receive`), each at the end of the host's frame; characters it
        does not get intact are dropped (the host side's ``framing_errors``). Output waits
        until read, so read both sides (or send with frame id 0 so no TX status frames pile up)."""
        self.advance(t_s)
        m = self.module(side)
        h = self.hosts[side]
        rx_baud: dict[int, float] = {}
        for edge, byte, tx_baud, bd in m.line_output(t_s):
            if bd not in rx_baud:
                rx_baud[bd] = self._host_baud(side, bd)
            h.ready.extend(h.rx.push(edge, byte, tx_baud, rx_baud[bd]))
        h.ready.extend(h.rx.settle_idle(t_s))
        out = bytearray()
        while h.ready and h.ready[0][0] <= t_s + 1e-12:
            out.append(h.ready.popleft()[1])
        h.bytes_received += len(out)
        return bytes(out)

    def air_frame(self, side: str, src64: int, data: bytes, t_s: float, *, broadcast: bool = False,
                  pan_broadcast: bool = False, ch: int | None = None, pan_id: int | None = None,
                  key: bytes | None = None) -> None:
        """A frame that a third node on the air sends at ``t_s`` s to module ``side``: RF data
        ``data`` from the 64-bit source ``src64`` (a node's own address, or one it copies),
        unicast to that module (with MAC ACK) or, ``broadcast``, to 0xFFFF, ``pan_broadcast`` to
        every PAN. ``ch`` / ``pan_id`` are the node's channel and PAN (default: the module's,
        i.e. a node on the same channel and PAN). The module hears it as the real link's frames
        (the same channel model) and delivers an RX64 frame with the RX options a real module
        sets (0x02 address broadcast, 0x04 PAN broadcast). :mod:`host.link.intruders` plays
        rogue transmitters and replayed recordings with it. ``key``: the node encrypts with this
        16-byte AES key (None: it sends in the clear); the module delivers the frame only if its
        own EE and KY match (EE 0 and no key, or EE 1 and the same key), as for the pair's frames.

        Example: ``pair.air_frame("b", 0x0013A20040BADBAD, payload, t_s=0.5)``.
        """
        if key is not None and len(bytes(key)) != 16:
            raise ValueError(f"key: a 16-byte AES key, got {len(bytes(key))} bytes")
        if not 0 <= int(src64) <= 0xFFFFFFFFFFFFFFFF:
            raise ValueError(f"src64 {src64!r} is not a 64-bit address")
        dst = self.module(side)
        self._at(float(t_s), lambda tt: self._foreign_tx(dst, int(src64), bytes(data), tt, broadcast,
                                                         pan_broadcast, ch, pan_id, key))

    def next_event_s(self) -> float | None:
        """Time of the next internal event or output byte, or None if idle."""
        times = [e[0] for e in self._events[:1]]
        for m in (self.a, self.b):
            h = self.hosts[m.side]
            if h.ready:
                times.append(h.ready[0][0])
            t = h.rx.pending_until_s
            if t is not None:
                times.append(t)
            t = m.next_output_edge_s()
            if t is not None:
                times.append(t + h.rx.timing.rearm_bits / self._host_baud(m.side, m.out[0][4]))
        return min(times) if times else None

    def counters(self) -> dict[str, Any]:
        """Snapshot of all counters: channel, and per module (with parser counts and, under
        ``host``, its host side's :meth:`HostSide.counters`)."""
        out: dict[str, Any] = {"channel": self.channel.counters.as_dict()}
        for m in (self.a, self.b):
            d = m.counters.as_dict()
            d["parser"] = m.parser.counters.as_dict()
            d["host"] = self.hosts[m.side].counters()
            out[m.side] = d
        return out

    # -------------------------------------------------------------- internals

    def _at(self, t: float, fn: Callable[[float], None]) -> None:
        heapq.heappush(self._events, (t, next(self._seq), fn))

    def _apply_effects(self, m: XBeeModule, effects: list[AtEffect], t: float) -> None:
        """Carry out what an AT command left to do once its response is queued."""
        for effect in effects:
            if effect is AtEffect.API_MODE:
                m.parser.set_api_mode(m.api_mode)
            elif effect is AtEffect.SAMPLING:
                self._restart_sampling(m, t)
            elif effect is AtEffect.RESET:
                self._at(t + RESET_DELAY_S,
                         lambda tt, m=m: m.emit(xbee.ModemStatus(xbee.MODEM_WATCHDOG_RESET), tt))
            else:  # a new AtEffect member must be handled here, not ignored
                raise AssertionError(f"unhandled AT effect {effect!r}")

    def _host_frame(self, m: XBeeModule, fd: bytes, t: float) -> None:
        m.counters.frames_in += 1
        try:
            f = xbee.parse_frame(fd)
        except ValueError:
            m.counters.malformed_frames += 1
            return
        if isinstance(f, xbee.AtCommand):
            mode, bd = m.api_mode, int(m.params["BD"])  # an AP/BD change applies after the answer
            status, value, effects = m.at(f.command, f.param, queued=f.queued, apply=not f.queued)
            m.emit(xbee.AtResponse(f.frame_id, bytes(f.command[:2]), status, value), t,
                   api_mode=mode, bd=bd)
            self._apply_effects(m, effects, t)
        elif isinstance(f, (xbee.Tx64, xbee.Tx16)):
            self._tx(m, f, t)
        elif isinstance(f, xbee.RemoteAtCommand):
            self._remote_at(m, f, t)
        else:
            m.counters.unknown_frames += 1

    def _receiver_hears(self, src: XBeeModule, dst: XBeeModule, broadcast_pan: bool) -> bool:
        """Same channel and PAN (or a PAN broadcast), and the same AES setting: with EE = 1
        on either side both need EE = 1 and the same KY, else the receiver delivers nothing
        (and, in this model, does not acknowledge: the sender sees what it sees of a node out
        of range). A frame on the right channel and PAN that fails the AES check counts in
        the receiver's ``aes_dropped``."""
        on_air = (src.params["CH"] == dst.params["CH"]
                  and (broadcast_pan or src.params["ID"] == dst.params["ID"]))
        if on_air and not self._aes_match(src, dst):
            dst.counters.aes_dropped += 1
            return False
        return on_air

    @staticmethod
    def _aes_match(src: XBeeModule, dst: XBeeModule) -> bool:
        if int(src.params["EE"]) == 0 and int(dst.params["EE"]) == 0:
            return True
        return (int(src.params["EE"]) == 1 and int(dst.params["EE"]) == 1
                and int(src.params["KY"]) == int(dst.params["KY"]))

    # -------------------------------------------------------------- I/O sampling

    def _restart_sampling(self, m: XBeeModule, t: float) -> None:
        """(Re)start the sampling of ``m`` from ``t`` at its IR; stop it when IR is 0 or the
        module has no pin model. A packet half filled is dropped."""
        self._io_gen[m.side] += 1
        self._io_pending[m.side] = []
        ir_s = int(m.params["IR"]) / 1000.0
        if ir_s > 0 and m.side in self._pins:
            gen = self._io_gen[m.side]
            self._at(t + ir_s, lambda tt, m=m, gen=gen: self._sample(m, gen, tt))

    def _sample(self, m: XBeeModule, gen: int, t: float) -> None:
        side = m.side
        if gen != self._io_gen[side] or side not in self._pins:
            return  # an event of an older IR or pin model
        analog, dio_levels = self._pins[side](t)
        adc_pins = [n for n in range(ADC_PINS) if int(m.params[f"D{n}"]) == PIN_ADC]
        din = [n for n in range(xbee.IO_DIO_LINES) if int(m.params[f"D{n}"]) == PIN_DIGITAL_IN]
        noise = self._rng[side].normal(0.0, self._noise_lsb[side], len(adc_pins)) if self._noise_lsb[side] else             np.zeros(len(adc_pins))
        values = []
        for k, n in enumerate(adc_pins):
            frac = float(analog[n]) if n < len(analog) else 0.0
            values.append(int(np.clip(np.rint(frac * xbee.IO_ADC_MAX + noise[k]), 0, xbee.IO_ADC_MAX)))
        word = sum(((int(dio_levels) >> n) & 1) << n for n in din)
        m.counters.io_samples += 1
        self._io_pending[side].append((word, tuple(values)))
        if len(self._io_pending[side]) >= int(m.params["IT"]):
            mask = sum(1 << n for n in din) | sum(1 << (xbee.IO_ADC_SHIFT + n) for n in adc_pins)
            pend = self._io_pending[side]
            self._io_pending[side] = []
            if mask and m.radio_free_s > t:
                m.counters.io_busy_dropped += 1  # the last packet's retries still hold the radio
            elif mask:
                data = xbee.IoSamples(mask=mask, dio=tuple(w for w, _ in pend),
                                      adc=tuple(v for _, v in pend)).to_bytes()
                m.counters.io_packets += 1
                self._tx(m, self._io_request(m, data), t, io=True)
        self._at(t + int(m.params["IR"]) / 1000.0, lambda tt: self._sample(m, gen, tt))

    @staticmethod
    def _io_request(m: XBeeModule, data: bytes) -> xbee.Tx64 | xbee.Tx16:
        """The transmission an I/O packet makes: to DH:DL, 16-bit when DH is 0 and DL < 0xFFFE
        or DL is 0xFFFF (broadcast), no TX status (frame id 0)."""
        dh, dl = int(m.params["DH"]), int(m.params["DL"])
        if dh == 0 and (dl < MY_16BIT_OFF or dl == xbee.BROADCAST16):
            return xbee.Tx16(0, dl, 0, data)
        return xbee.Tx64(0, (dh << 32) | dl, 0, data)

    def _tx(self, m: XBeeModule, f: xbee.Tx64 | xbee.Tx16, t: float, io: bool = False) -> None:
        """Send ``f``'s data to the peer; ``io``: an I/O sample packet (delivered as 0x82/0x83)."""
        if not io:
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
            addressed = broadcast or (f.dst16 == peer.my and peer.my < MY_16BIT_OFF)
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
            rx: Any = (xbee.RxIo64 if io else xbee.Rx64)(m.addr64, -self.rssi_dbm, opts, bytes(f.data))
        else:
            rx = (xbee.RxIo16 if io else xbee.Rx16)(m.my, -self.rssi_dbm, opts, bytes(f.data))
        for ta in out.deliveries_s:
            self._at(ta, lambda tt, rx=rx, peer=peer: self._deliver(peer, rx, tt))

    def _foreign_tx(self, dst: XBeeModule, src64: int, data: bytes, t: float, broadcast: bool,
                    pan_broadcast: bool, ch: int | None, pan_id: int | None,
                    key: bytes | None = None) -> None:
        """The air side of :meth:`air_frame`: one transmission of a node outside the pair."""
        self.air_frames += 1
        hears = ((ch is None or ch == dst.params["CH"])
                 and (pan_broadcast or pan_id is None or pan_id == dst.params["ID"]))
        aes_ok = (key is None and int(dst.params["EE"]) == 0) or (
            key is not None and int(dst.params["EE"]) == 1 and int.from_bytes(bytes(key), "big") == int(dst.params["KY"]))
        if hears and not aes_ok:
            dst.counters.aes_dropped += 1
            hears = False
        out = self.channel.transmit(data, t, ack=not broadcast, receiver=hears, src_addr_len=8,
                                    dst_addr_len=2 if broadcast else 8, dst=dst.side)
        opts = (xbee.RX_OPT_ADDRESS_BROADCAST if broadcast else 0) | (
            xbee.RX_OPT_PAN_BROADCAST if pan_broadcast else 0)
        rx = xbee.Rx64(src64, -self.rssi_dbm, opts, data)
        for ta in out.deliveries_s:
            self._at(ta, lambda tt, rx=rx: self._deliver(dst, rx, tt))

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
        if f.dst64 in _DST64_UNKNOWN:  # 64-bit unknown: use dst16
            addressed = f.dst16 == peer.my and peer.my < MY_16BIT_OFF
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
            status, value, effects = peer.at(cmd, f.param)
            self._apply_effects(peer, effects, tt)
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
