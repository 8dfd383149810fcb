"""One emulated XBee 802.15.4 (Series 1) module: its AT parameters (as data), its
AT command interpreter and the timing of its serial output.

Its UART runs at the rate its 16 MHz clock really makes (:func:`real_baud_of`): BD = 7
("115200") is 16 MHz / (16 x 9) = 111,111 baud. AT BD reports the nominal value; the
module's own characters (8N1) and its receiver (:mod:`host.link.uart`) run at the real rate.

The AT parameters are the table :data:`AT_PARAMS`: width, range, whether the host
may write it, and the :class:`AtEffect` a change has beyond the stored value. The
module knows nothing of the radio; :class:`host.link.pair.XBeePair` joins two.

Example::

    >>> from host.link.module import XBeeModule, AtEffect
    >>> m = XBeeModule("a")
    >>> m.at(b"HV")[1].hex()
    '1746'
    >>> m.at(b"AP", b"\\x01")
    (0, b'', [<AtEffect.API_MODE: 'api_mode'>])
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from host import wire, xbee
from host.link.uart import UartReceiver

BAUD_BY_BD = {0: 1200, 1: 2400, 2: 4800, 3: 9600, 4: 19200, 5: 38400, 6: 57600, 7: 115200}
#: Bits on the serial line per byte the module sends (start, 8 data, one stop bit: 8N1).
UART_BITS_PER_BYTE = 10
#: The S1 module's UART clock (Hz, wire.json ``radio.module_uart_clock_hz``: 16 MHz): its bit
#: rate is this / (16 x an integer divisor).
XBEE_UART_CLOCK_HZ: int = wire.SPEC["radio"]["module_uart_clock_hz"]
#: Clock periods per bit of the module's UART (its 16x oversampling).
XBEE_UART_OVERSAMPLING = 16
#: The BD the board's radio module runs at (docs/real-board.md: BD 7, "115200").
BOARD_RADIO_BD = 7
#: Default 64-bit addresses of the two modules (Digi OUI 0013A2).
DEFAULT_SH = 0x0013A200
DEFAULT_SL = {"a": 0x40A1B201, "b": 0x40A1B202}
#: Longest node identifier (NI), characters.
NI_MAX_CHARS = 20
#: MY at or above this: 16-bit addressing off (frames carry the 64-bit source).
MY_16BIT_OFF = xbee.MY_DISABLED
#: Largest value of the saturating error counters EC and EA.
ERROR_COUNTER_MAX = 0xFFFF


class AtEffect(enum.Enum):
    """What a module must do, after its AT response is sent, beyond storing a value.

    A BD change needs no deferred effect: the response goes out at the old rate (the
    caller passes the old BD) and every later byte is timed from the new BD.
    """

    API_MODE = "api_mode"   #: AP changed: the serial parser switches to the new API mode
    RESET = "reset"         #: FR: a watchdog-reset modem status follows
    SAMPLING = "sampling"   #: IR changed: I/O sampling restarts at the new rate (or stops, IR 0)


@dataclass(frozen=True)
class AtParam:
    """One AT parameter: value ``width`` in bytes (big-endian), allowed ``lo``..``hi``,
    ``read_only`` for the host, the :class:`AtEffect` a change has (None: none), and
    ``write_only`` (a query returns no value)."""

    width: int
    lo: int
    hi: int
    read_only: bool = False
    effect: AtEffect | None = None
    write_only: bool = False   #: a query answers OK with no value (KY: the key is never read back)


#: The numeric AT parameters of an S1 module. NI (a string) is handled on its own.
AT_PARAMS: dict[str, AtParam] = {
    "AP": AtParam(1, 1, 2, effect=AtEffect.API_MODE),
    "HV": AtParam(2, 0, 0xFFFF),
    "VR": AtParam(2, 0, 0xFFFF),
    "SH": AtParam(4, 0, 0xFFFFFFFF),
    "SL": AtParam(4, 0, 0xFFFFFFFF),
    "MY": AtParam(2, 0, 0xFFFF),
    "DH": AtParam(4, 0, 0xFFFFFFFF),
    "DL": AtParam(4, 0, 0xFFFFFFFF),
    "CE": AtParam(1, 0, 1),
    "CH": AtParam(1, 0x0B, 0x1A),
    "ID": AtParam(2, 0, 0xFFFF),
    "BD": AtParam(4, 0, 250000),
    "RR": AtParam(1, 0, 6),
    "MM": AtParam(1, 0, 3),
    "PL": AtParam(1, 0, 4),
    "EC": AtParam(2, 0, 0),
    "EA": AtParam(2, 0, 0),
    "DB": AtParam(1, 0, 0xFF, read_only=True),
    # I/O sampling: D0..D8 pin modes (0 disabled, 2 ADC (D0..D5 only), 3 digital input,
    # 4/5 digital output low/high), IR sample period (ms, 0 = off), IT samples per packet.
    **{f"D{n}": AtParam(1, 0, 5) for n in range(9)},
    "IR": AtParam(2, 0, 0xFFFF, effect=AtEffect.SAMPLING),
    "IT": AtParam(1, 1, 0xFF),
    # AES: EE 1 encrypts every frame with the 128-bit key KY (write-only).
    "EE": AtParam(1, 0, 1),
    "KY": AtParam(16, 0, (1 << 128) - 1, write_only=True),
}
#: Pin modes of Dn.
PIN_DISABLED, PIN_ADC, PIN_DIGITAL_IN, PIN_OUT_LOW, PIN_OUT_HIGH = 0, 2, 3, 4, 5
#: Pins with an ADC (D0..D5 = AD0..AD5).
ADC_PINS = 6
#: AT commands that execute rather than read or set a parameter.
AT_EXECUTE = ("WR", "AC", "FR", "RE")
#: Parameters RE (restore defaults) leaves as they are: counters and the last RSSI.
KEPT_ON_RESTORE = ("EC", "EA", "DB")


def default_params(side: str, api_mode: int, bd: int) -> dict[str, Any]:
    """The factory parameters of module ``side`` ("a"/"b") with the given AP and BD.

    Example: ``default_params("a", 2, 7)["SL"] == 0x40A1B201``.
    """
    return {"AP": api_mode, "HV": 0x1746, "VR": 0x10EF, "SH": DEFAULT_SH, "SL": DEFAULT_SL[side],
            "MY": xbee.MY_DISABLED, "DH": 0, "DL": 0, "CE": 0, "CH": 0x0C, "ID": 0x3332,
            "BD": bd, "RR": 0, "MM": 0, "PL": 4, "EC": 0, "EA": 0, "DB": 0,
            **{f"D{n}": 0 for n in range(9)}, "IR": 0, "IT": 1, "EE": 0, "KY": 0,
            "NI": f"XBEE-{side.upper()}".encode()}


def baud_of(bd: int) -> int:
    """Serial rate in bit/s for a BD value: 0..7 index the standard table
    (7 = 115200), 0x80..250000 are the rate itself. Example: ``baud_of(3) == 9600``."""
    if bd in BAUD_BY_BD:
        return BAUD_BY_BD[bd]
    if 0x80 <= bd <= 250000:
        return bd
    raise ValueError(f"BD: {bd!r} is neither 0..7 nor a rate 0x80..250000")


def real_baud_of(bd: int) -> float:
    """The rate (bit/s) the module's UART really runs at for a BD value: its 16 MHz clock
    divided by 16 x the divisor nearest the nominal rate R (:func:`baud_of`),
    16e6 / (16 x round(1e6 / R)), halves rounded up. Standard rates: 1200 -> 1200.5,
    2400 -> 2398.1, 4800 -> 4807.7, 9600 -> 9615.4, 19200 -> 19230.8, 38400 -> 38461.5,
    57600 -> 58823.5 (+2.1 %), 115200 -> 111111.1 (-3.5 %). The non-standard values
    0x80..250000 are assumed to take the same nearest divisor (0x1C200 -> 111111.1, 250000
    exactly); AT BD still reports the value sent (a real S1 stores the rate it makes, which
    this emulator does not model). Example: ``round(real_baud_of(7))`` is 111111."""
    ticks_per_bit = XBEE_UART_CLOCK_HZ / XBEE_UART_OVERSAMPLING
    divisor = max(1, math.floor(ticks_per_bit / baud_of(bd) + 0.5))
    return ticks_per_bit / divisor


#: The board's radio UART (LPC1768 UART1) rate, bit/s, the default host side of module B:
#: wire.json's ``radio.module_uart_clock_hz / (16 x module_uart_divisor)`` (``host.wire.RADIO_UART_BAUD``),
#: 111,111 baud, which UART1's fractional divider makes exactly (24 MHz / (16 x 9 x 1.5)).
BOARD_RADIO_BAUD: float = wire.RADIO_UART_BAUD


@dataclass
class ModuleCounters:
    """Per-module counts (frames unless the name says bytes)."""

    bytes_in: int = 0            #: bytes the host sent to the module
    bytes_out: int = 0           #: bytes the module sent to the host
    framing_errors: int = 0      #: of bytes_in, characters its UART did not receive intact (dropped)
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
    rx_frames: int = 0           #: RX16/RX64 (and I/O sample) frames handed to the host
    rx_bytes: int = 0            #: RF data bytes handed to the host
    io_samples: int = 0          #: I/O samples this module took of its own pins
    io_packets: int = 0          #: I/O sample packets it sent (IT samples each)
    io_busy_dropped: int = 0     #: I/O packets not sent: the radio still busy with the last one
    aes_dropped: int = 0         #: frames heard on air but not delivered: EE or KY differ

    def as_dict(self) -> dict[str, Any]:
        """The counters as a plain dict."""
        d = dict(self.__dict__)
        d["tx_status"] = dict(self.tx_status)
        return d


class XBeeModule:
    """One emulated S1 module: AT parameters, its API parser and its serial timing.

    Created by :class:`host.link.pair.XBeePair`; ``side`` is "a" or "b". Times are seconds.
    """

    def __init__(self, side: str, api_mode: int = 2, bd: int = 7) -> None:
        if side not in ("a", "b"):
            raise ValueError(f"side must be 'a' or 'b', got {side!r}")
        if api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {api_mode!r}")
        baud_of(bd)
        self.side = side
        self._defaults = default_params(side, api_mode, bd)
        self.params: dict[str, Any] = dict(self._defaults)
        self.parser = xbee.FrameParser(api_mode=api_mode)
        self.counters = ModuleCounters()
        self._queued: dict[str, Any] = {}
        #: The module's UART receiver (input from its host), at :attr:`real_baud`.
        self.uart_rx = UartReceiver()
        self.uart_out_free_s = 0.0
        self.radio_free_s = 0.0
        # output segments: [t_start_s, byte_time_s, data, bytes already on the line]
        self.out: list[list[Any]] = []

    # -------------------------------------------------------------- properties

    @property
    def api_mode(self) -> int:
        """Current API mode (AP), 1 or 2."""
        return int(self.params["AP"])

    @property
    def baud(self) -> int:
        """Nominal serial rate in bit/s from BD (what AT BD stands for)."""
        return baud_of(int(self.params["BD"]))

    @property
    def real_baud(self) -> float:
        """The rate its UART really runs at (bit/s, :func:`real_baud_of`)."""
        return real_baud_of(int(self.params["BD"]))

    @property
    def byte_time_s(self) -> float:
        """Seconds per byte the module sends back to back (8N1: 10 bits at :attr:`real_baud`)."""
        return UART_BITS_PER_BYTE / self.real_baud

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
        return self.my >= MY_16BIT_OFF

    # -------------------------------------------------------------- AT commands

    def at(self, command: bytes, param: bytes = b"", *, queued: bool = False,
           apply: bool = True) -> tuple[int, bytes, list[AtEffect]]:
        """Execute one AT command. Returns (status, value, effects) where effects lists
        the deferred :class:`AtEffect` for the caller to apply after the response is
        sent. Example: ``XBeeModule("a").at(b"HV")[1] == b"\\x17\\x46"``.
        """
        self.counters.at_commands += 1
        try:
            name = bytes(command).decode("ascii").upper()
        except UnicodeDecodeError:
            return self._at_fail(xbee.AT_INVALID_COMMAND)
        effects: list[AtEffect] = [] if queued else self._apply_queued()
        if name in AT_EXECUTE:
            return xbee.AT_OK, b"", effects + self._execute(name)
        if name != "NI" and name not in AT_PARAMS:
            return self._at_fail(xbee.AT_INVALID_COMMAND)
        if not param:
            return xbee.AT_OK, self._value_bytes(name), effects
        new = self._checked_value(name, bytes(param))
        if new is None:
            return self._at_fail(xbee.AT_INVALID_PARAMETER)
        if queued and not apply:
            self._queued[name] = new
            return xbee.AT_OK, b"", effects
        return xbee.AT_OK, b"", effects + self._store(name, new)

    def _execute(self, name: str) -> list[AtEffect]:
        """WR (nothing to write here), AC (apply queued), FR (reset), RE (restore defaults)."""
        effects: list[AtEffect] = []
        if name == "RE":
            self._queued.clear()
            keep = {k: self.params[k] for k in KEPT_ON_RESTORE}
            self.params = dict(self._defaults)
            self.params.update(keep)
            effects.append(AtEffect.API_MODE)
        effects += self._apply_queued()
        if name == "FR":
            effects.append(AtEffect.RESET)
        return effects

    def _value_bytes(self, name: str) -> bytes:
        value = self.params[name]
        if name == "NI":
            return bytes(value)
        if AT_PARAMS[name].write_only:
            return b""
        return int(value).to_bytes(AT_PARAMS[name].width, "big")

    @staticmethod
    def _checked_value(name: str, param: bytes) -> Any:
        """The value ``param`` sets ``name`` to, or None if the module refuses it."""
        if name == "NI":
            if len(param) > NI_MAX_CHARS or any(not 0x20 <= b < 0x7F for b in param):
                return None
            return param
        spec = AT_PARAMS[name]
        if spec.read_only or len(param) > spec.width:
            return None
        new = int.from_bytes(param, "big")
        if not spec.lo <= new <= spec.hi:
            return None
        if name[0] == "D" and name[1:].isdigit() and (new == 1 or (new == PIN_ADC and int(name[1:]) >= ADC_PINS)):
            return None  # 1 is a special function this model lacks; D6..D8 have no ADC
        if name == "BD":
            try:
                baud_of(new)
            except ValueError:
                return None
        return new

    def _store(self, name: str, value: Any) -> list[AtEffect]:
        self.params[name] = value
        spec = AT_PARAMS.get(name)
        return [spec.effect] if spec is not None and spec.effect is not None else []

    def _apply_queued(self) -> list[AtEffect]:
        effects: list[AtEffect] = []
        for k, v in self._queued.items():
            effects += self._store(k, v)
        self._queued.clear()
        return effects

    def _at_fail(self, status: int) -> tuple[int, bytes, list[AtEffect]]:
        self.counters.at_errors += 1
        return status, b"", []

    def bump(self, name: str) -> None:
        """Increment a saturating 16-bit counter parameter (EC or EA)."""
        self.params[name] = min(ERROR_COUNTER_MAX, int(self.params[name]) + 1)

    # -------------------------------------------------------------- serial output

    def emit(self, frame: Any, t_s: float, *, api_mode: int | None = None,
             bd: int | None = None) -> None:
        """Queue an API frame (object with to_bytes()) for the host, from time ``t_s``, 8N1
        back to back at the real rate of BD. ``api_mode``/``bd`` override the current AP/BD
        (for the answer to the command that changes them)."""
        data = xbee.encode_frame(frame.to_bytes(), api_mode or self.api_mode)
        start = max(t_s, self.uart_out_free_s)
        bd = int(self.params["BD"]) if bd is None else int(bd)
        bt = UART_BITS_PER_BYTE / real_baud_of(bd)
        self.uart_out_free_s = start + len(data) * bt
        self.out.append([start, bt, data, 0, bd])

    def line_output(self, t_s: float) -> list[tuple[float, int, float, int]]:
        """The characters the module has started on its serial line by ``t_s`` and not yet
        handed on, in order, for the host's receiver: ``(start edge s, byte, bit/s, BD)``
        each, BD the setting the character was sent under."""
        got: list[tuple[float, int, float, int]] = []
        while self.out:
            seg = self.out[0]
            start, bt, data, done, bd = seg
            n = min(len(data), math.floor((t_s - start) / bt + 1e-9) + 1) if t_s >= start - 1e-12 else 0
            baud = UART_BITS_PER_BYTE / bt
            for i in range(done, n):
                got.append((start + i * bt, data[i], baud, bd))
            seg[3] = max(done, n)
            if seg[3] >= len(data):
                self.out.pop(0)
            else:
                break
        self.counters.bytes_out += len(got)
        return got

    def next_output_edge_s(self) -> float | None:
        """Start edge of the next character not yet on the line, or None."""
        if not self.out:
            return None
        start, bt, _, done, _ = self.out[0]
        return start + done * bt
