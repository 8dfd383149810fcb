"""XBee 802.15.4 (Series 1) API frame codec: API modes 1 and 2, checksums, frame
builders/parsers and a streaming parser that drops and counts bad frames.

An API frame on the serial line is::

    0x7E | length (u16 big endian, counts the frame data) | frame data | checksum

with ``checksum = 0xFF - (sum(frame data) & 0xFF)``. The frame data starts with the
frame type byte. In API mode 2 every byte after the delimiter that equals 0x7E,
0x7D, 0x11 or 0x13 is sent as ``0x7D, byte ^ 0x20``; in API mode 1 nothing is
escaped, so a 0x7E may appear inside a frame and frames are delimited by the
length field only.

Frame types handled (the ones an S1 module speaks): TX64 0x00, TX16 0x01, AT
command 0x08, queued AT command 0x09, remote AT command 0x17, RX64 0x80, RX16
0x81, RX I/O samples 0x82 (64-bit source) and 0x83 (16-bit source; their sample data
is :class:`IoSamples`), AT response 0x88, TX status 0x89, modem status 0x8A, remote AT response
0x97. Each frame class describes its layout once, as a field list (``FIELDS``, of
:class:`FrameField`), which drives its encoding (``to_bytes``), :func:`parse_frame`
and its minimum length (:func:`min_frame_data`).

Example::

    >>> from host.xbee import Tx64, encode_frame, FrameParser, parse_frame
    >>> raw = encode_frame(Tx64(frame_id=1, dst64=0x0013A20040A00002,
    ...                         options=0, data=b"\\x7e\\x11").to_bytes(), api_mode=2)
    >>> p = FrameParser(api_mode=2)
    >>> [parse_frame(f) for f in p.feed(raw)][0].data
    b'~\\x11'
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import ClassVar, Union

from host import wire as _wire

START = 0x7E
ESCAPE = 0x7D
XON = 0x11
XOFF = 0x13
ESCAPED_BYTES = frozenset((START, ESCAPE, XON, XOFF))
ESCAPE_XOR = 0x20

#: RF payload limit of an S1 module per packet (bytes).
MAX_RF_PAYLOAD = 100
#: Largest frame data (type byte included) the parser accepts. The biggest
#: legitimate S1 frame is a TX64 with 100 bytes of data (1+1+8+1+100 = 111);
#: AT parameters (NI up to 20 chars) are shorter. Longer lengths are bad frames.
MAX_FRAME_DATA = 128

BROADCAST16 = 0xFFFF
BROADCAST64 = 0x000000000000FFFF
#: MY value meaning "16-bit addressing disabled": the receiver gets RX64.
MY_DISABLED = 0xFFFE

# Frame type codes.
TX64 = 0x00
TX16 = 0x01
AT_COMMAND = 0x08
AT_COMMAND_QUEUED = 0x09
REMOTE_AT_COMMAND = 0x17
RX64 = 0x80
RX16 = 0x81
RX_IO64 = 0x82
RX_IO16 = 0x83
AT_RESPONSE = 0x88
TX_STATUS = 0x89
MODEM_STATUS = 0x8A
REMOTE_AT_RESPONSE = 0x97

# TX options.
TX_OPT_DISABLE_ACK = 0x01
TX_OPT_BROADCAST_PAN = 0x04
# RX options.
RX_OPT_ADDRESS_BROADCAST = 0x02
RX_OPT_PAN_BROADCAST = 0x04

# TX status codes (S1 manual).
TX_STATUS_OK = 0
TX_STATUS_NO_ACK = 1
TX_STATUS_CCA_FAILURE = 2
TX_STATUS_PURGED = 3
#: Not an S1 status: borrowed from later Digi firmware for "RF data too long".
TX_STATUS_PAYLOAD_TOO_LARGE = 0x74

# AT response status codes.
AT_OK = 0
AT_ERROR = 1
AT_INVALID_COMMAND = 2
AT_INVALID_PARAMETER = 3
#: Remote AT response only: the request or its answer was not delivered.
AT_TX_FAILURE = 4

# Modem status codes.
MODEM_HARDWARE_RESET = 0
MODEM_WATCHDOG_RESET = 1


def checksum(frame_data: bytes) -> int:
    """Return the API checksum of ``frame_data``: ``0xFF - (sum & 0xFF)``.

    Example: ``checksum(bytes([0x08, 0x01, 0x41, 0x50])) == 0x65``.
    """
    return 0xFF - (sum(frame_data) & 0xFF)


def escape(data: bytes) -> bytes:
    """Escape ``data`` for API mode 2 (0x7E, 0x7D, 0x11, 0x13 become 0x7D, b^0x20).

    Example: ``escape(b"\\x7e") == b"\\x7d\\x5e"``.
    """
    out = bytearray()
    for b in data:
        if b in ESCAPED_BYTES:
            out.append(ESCAPE)
            out.append(b ^ ESCAPE_XOR)
        else:
            out.append(b)
    return bytes(out)


def unescape(data: bytes) -> bytes:
    """Undo :func:`escape`. Raises ValueError on a dangling or misplaced escape.

    Example: ``unescape(b"\\x7d\\x5e") == b"\\x7e"``.
    """
    out = bytearray()
    it = iter(data)
    for b in it:
        if b == START:
            raise ValueError("data: unescaped 0x7E inside escaped data")
        if b == ESCAPE:
            try:
                nb = next(it)
            except StopIteration:
                raise ValueError("data: ends with a dangling escape byte 0x7D") from None
            out.append(nb ^ ESCAPE_XOR)
        else:
            out.append(b)
    return bytes(out)


def encode_frame(frame_data: bytes, api_mode: int = 1) -> bytes:
    """Wrap frame data (type byte first) into a serial API frame.

    ``api_mode`` is 1 (no escaping) or 2 (escaped). Example::

        >>> encode_frame(bytes([0x08, 0x01, 0x41, 0x50])).hex()
        '7e00040801415065'
    """
    if api_mode not in (1, 2):
        raise ValueError(f"api_mode must be 1 or 2, got {api_mode!r}")
    frame_data = bytes(frame_data)
    if not 1 <= len(frame_data) <= 0xFFFF:
        raise ValueError(f"frame_data: length {len(frame_data)} outside 1..65535")
    body = len(frame_data).to_bytes(2, "big") + frame_data + bytes([checksum(frame_data)])
    if api_mode == 2:
        body = escape(body)
    return bytes([START]) + body


# --------------------------------------------------------------------------- frames


class FieldKind(enum.Enum):
    """How a frame field is laid out on the wire."""

    UINT = "uint"        #: unsigned big-endian integer of ``size`` bytes
    COMMAND = "command"  #: a two-character AT command (2 bytes)
    TAIL = "tail"        #: every byte to the end of the frame (``size`` 0: may be empty)


@dataclass(frozen=True)
class FrameField:
    """One field of an API frame after the type byte: ``name`` (the frame object's
    attribute), ``kind`` and ``size`` in bytes (0 for a tail)."""

    name: str
    kind: FieldKind
    size: int

    def encode(self, value: object) -> bytes:
        """The field's bytes for ``value``; ValueError naming the field if it does not fit."""
        if self.kind is FieldKind.UINT:
            return _u(value, self.size, self.name)  # type: ignore[arg-type]
        if self.kind is FieldKind.COMMAND:
            return _cmd(value)  # type: ignore[arg-type]
        return bytes(value)  # type: ignore[call-overload]

    def decode(self, data: bytes, offset: int) -> tuple[object, int]:
        """The field's value read at ``offset`` of the frame data, and the offset after it."""
        if self.kind is FieldKind.TAIL:
            return data[offset:], len(data)
        end = offset + self.size
        raw = data[offset:end]
        return (int.from_bytes(raw, "big") if self.kind is FieldKind.UINT else raw), end


def _uint(name: str, nbytes: int) -> FrameField:
    return FrameField(name, FieldKind.UINT, nbytes)


_COMMAND = FrameField("command", FieldKind.COMMAND, 2)


def _tail(name: str) -> FrameField:
    return FrameField(name, FieldKind.TAIL, 0)


def _u(value: int, nbytes: int, name: str) -> bytes:
    if not isinstance(value, int) or not 0 <= value < (1 << (8 * nbytes)):
        raise ValueError(f"{name}: {value!r} is not an unsigned {8 * nbytes}-bit integer")
    return value.to_bytes(nbytes, "big")


def _cmd(cmd: str | bytes) -> bytes:
    c = cmd.encode("ascii") if isinstance(cmd, str) else bytes(cmd)
    if len(c) != 2:
        raise ValueError(f"command: {cmd!r} is not a two-character AT command")
    return c


class _FieldFrame:
    """Base of the frames described by a field list: ``FIELDS`` (after the type byte)
    drives :meth:`to_bytes`, :func:`parse_frame` and :func:`min_frame_data`."""

    FIELDS: ClassVar[tuple[FrameField, ...]] = ()
    frame_type: int

    def to_bytes(self) -> bytes:
        """The frame data: type byte, then each field in order."""
        return bytes([self.frame_type]) + b"".join(f.encode(getattr(self, f.name)) for f in self.FIELDS)

    @classmethod
    def _from_fields(cls, frame_type: int, values: dict[str, object]) -> "_FieldFrame":
        return cls(**values)  # type: ignore[call-arg]


@dataclass(frozen=True)
class Tx64(_FieldFrame):
    """TX request, 64-bit destination (type 0x00). ``dst64`` = 0xFFFF broadcasts."""

    frame_id: int
    dst64: int
    options: int
    data: bytes
    frame_type = TX64
    FIELDS = (_uint("frame_id", 1), _uint("dst64", 8), _uint("options", 1), _tail("data"))


@dataclass(frozen=True)
class Tx16(_FieldFrame):
    """TX request, 16-bit destination (type 0x01). ``dst16`` = 0xFFFF broadcasts."""

    frame_id: int
    dst16: int
    options: int
    data: bytes
    frame_type = TX16
    FIELDS = (_uint("frame_id", 1), _uint("dst16", 2), _uint("options", 1), _tail("data"))


@dataclass(frozen=True)
class Rx64(_FieldFrame):
    """RX packet from a 64-bit source (type 0x80). ``rssi`` is -dBm (0x28 = -40 dBm)."""

    src64: int
    rssi: int
    options: int
    data: bytes
    frame_type = RX64
    FIELDS = (_uint("src64", 8), _uint("rssi", 1), _uint("options", 1), _tail("data"))


@dataclass(frozen=True)
class Rx16(_FieldFrame):
    """RX packet from a 16-bit source (type 0x81). ``rssi`` is -dBm."""

    src16: int
    rssi: int
    options: int
    data: bytes
    frame_type = RX16
    FIELDS = (_uint("src16", 2), _uint("rssi", 1), _uint("options", 1), _tail("data"))


@dataclass(frozen=True)
class RxIo64(_FieldFrame):
    """I/O sample packet from a 64-bit source (type 0x82): ``data`` is the sample data
    (:meth:`IoSamples.to_bytes`). ``rssi`` is -dBm."""

    src64: int
    rssi: int
    options: int
    data: bytes
    frame_type = RX_IO64
    FIELDS = (_uint("src64", 8), _uint("rssi", 1), _uint("options", 1), _tail("data"))


@dataclass(frozen=True)
class RxIo16(_FieldFrame):
    """I/O sample packet from a 16-bit source (type 0x83); ``data`` as :class:`RxIo64`."""

    src16: int
    rssi: int
    options: int
    data: bytes
    frame_type = RX_IO16
    FIELDS = (_uint("src16", 2), _uint("rssi", 1), _uint("options", 1), _tail("data"))


#: Channel indicator of an S1 I/O sample: bits 0..8 are DIO0..DIO8, bits 9..14 ADC0..ADC5.
IO_DIO_LINES = 9
IO_ADC_CHANNELS = 6
IO_ADC_SHIFT = 9
#: Largest 10-bit ADC value (wire.json ``radio.io_sample.adc_max_lsb``: the board checks the same).
IO_ADC_MAX: int = int(_wire.SPEC["radio"]["io_sample"]["adc_max_lsb"])


@dataclass(frozen=True)
class IoSamples:
    """The sample data of an S1 I/O sample packet (RF data of a module sampling its pins).

    ``mask`` is the channel indicator (bits 0..8 DIO0..8, bits 9..14 ADC0..5); ``dio`` the DIO
    word of each sample (0 when no DIO line is sampled: then it is not sent); ``adc`` the
    values (0..1023) of each sample for every ADC channel in the mask, lowest channel first.
    On the wire: count (u8), mask (u16 big-endian), then per sample the DIO word (u16
    big-endian, only if any DIO bit is set) and one u16 big-endian per ADC channel.

    >>> s = IoSamples(mask=(1 << 9) | 0b110, dio=(0b100,), adc=((700,),))
    >>> s.to_bytes().hex()
    '010206000402bc'
    >>> IoSamples.from_bytes(s.to_bytes()) == s, s.analog(0), s.line(2)
    (True, [700], [1])
    """

    mask: int
    dio: tuple[int, ...]
    adc: tuple[tuple[int, ...], ...]

    def __post_init__(self) -> None:
        if not 0 <= self.mask < (1 << (IO_ADC_SHIFT + IO_ADC_CHANNELS)):
            raise ValueError(f"IoSamples.mask: {self.mask:#x} uses a bit above ADC5")
        if not 1 <= len(self.adc) <= 0xFF or len(self.dio) != len(self.adc):
            raise ValueError(f"IoSamples: 1..255 samples with one DIO word each, got {len(self.adc)} "
                             f"ADC rows and {len(self.dio)} DIO words")
        n = self.adc_channels
        for i, row in enumerate(self.adc):
            if len(row) != len(n) or any(not 0 <= int(v) <= IO_ADC_MAX for v in row):
                raise ValueError(f"IoSamples.adc[{i}]: {len(n)} values in 0..{IO_ADC_MAX} expected, got {row!r}")
        for i, w in enumerate(self.dio):
            if not 0 <= int(w) < (1 << IO_DIO_LINES):
                raise ValueError(f"IoSamples.dio[{i}]: {w!r} is not a 9-bit DIO word")

    @property
    def adc_channels(self) -> list[int]:
        """The ADC channels in the mask, lowest first."""
        return [c for c in range(IO_ADC_CHANNELS) if self.mask >> (IO_ADC_SHIFT + c) & 1]

    @property
    def has_dio(self) -> bool:
        """True when any DIO line is sampled (the DIO word is sent)."""
        return bool(self.mask & ((1 << IO_DIO_LINES) - 1))

    def analog(self, channel: int) -> list[int]:
        """The values of ADC ``channel`` (0..5), one per sample; KeyError if not sampled."""
        chans = self.adc_channels
        if channel not in chans:
            raise KeyError(f"ADC{channel} is not in the channel mask {self.mask:#06x}")
        j = chans.index(channel)
        return [int(row[j]) for row in self.adc]

    def line(self, dio: int) -> list[int]:
        """The level (0/1) of DIO line ``dio`` (0..8), one per sample; KeyError if not sampled."""
        if not self.mask >> dio & 1 or not 0 <= dio < IO_DIO_LINES:
            raise KeyError(f"DIO{dio} is not in the channel mask {self.mask:#06x}")
        return [int(w) >> dio & 1 for w in self.dio]

    def to_bytes(self) -> bytes:
        """The sample data on the wire (see the class docstring)."""
        out = bytearray([len(self.adc)]) + self.mask.to_bytes(2, "big")
        for w, row in zip(self.dio, self.adc):
            if self.has_dio:
                out += int(w).to_bytes(2, "big")
            for v in row:
                out += int(v).to_bytes(2, "big")
        return bytes(out)

    @classmethod
    def from_bytes(cls, data: bytes) -> "IoSamples":
        """Decode sample data; ValueError naming the problem if it is malformed."""
        d = bytes(data)
        if len(d) < 3:
            raise ValueError(f"I/O sample data: {len(d)} bytes, the count and mask need 3")
        count, mask = d[0], int.from_bytes(d[1:3], "big")
        if count == 0 or mask >> (IO_ADC_SHIFT + IO_ADC_CHANNELS):
            raise ValueError(f"I/O sample data: count {count}, mask {mask:#06x}")
        nadc = bin(mask >> IO_ADC_SHIFT).count("1")
        has_dio = bool(mask & ((1 << IO_DIO_LINES) - 1))
        size = 2 * has_dio + 2 * nadc
        if len(d) != 3 + count * size:
            raise ValueError(f"I/O sample data: {len(d)} bytes, {count} samples of {size} need {3 + count * size}")
        dio, adc = [], []
        for i in range(count):
            o = 3 + i * size
            dio.append(int.from_bytes(d[o:o + 2], "big") if has_dio else 0)
            o += 2 * has_dio
            adc.append(tuple(int.from_bytes(d[o + 2 * j:o + 2 * j + 2], "big") for j in range(nadc)))
        return cls(mask=mask, dio=tuple(dio), adc=tuple(adc))


@dataclass(frozen=True)
class TxStatus(_FieldFrame):
    """TX status (type 0x89): 0 ok, 1 no ACK, 2 CCA failure, 3 purged."""

    frame_id: int
    status: int
    frame_type = TX_STATUS
    FIELDS = (_uint("frame_id", 1), _uint("status", 1))


@dataclass(frozen=True)
class AtCommand(_FieldFrame):
    """Local AT command (type 0x08, or 0x09 queued). Empty ``param`` is a query."""

    frame_id: int
    command: bytes
    param: bytes = b""
    queued: bool = False
    FIELDS = (_uint("frame_id", 1), _COMMAND, _tail("param"))

    @property
    def frame_type(self) -> int:  # type: ignore[override]
        return AT_COMMAND_QUEUED if self.queued else AT_COMMAND

    @classmethod
    def _from_fields(cls, frame_type: int, values: dict[str, object]) -> "AtCommand":
        return cls(**values, queued=(frame_type == AT_COMMAND_QUEUED))  # type: ignore[arg-type]


@dataclass(frozen=True)
class AtResponse(_FieldFrame):
    """AT command response (type 0x88): status 0 ok, 1 error, 2 invalid command,
    3 invalid parameter; ``value`` is the read value (empty after a set)."""

    frame_id: int
    command: bytes
    status: int
    value: bytes = b""
    frame_type = AT_RESPONSE
    FIELDS = (_uint("frame_id", 1), _COMMAND, _uint("status", 1), _tail("value"))


@dataclass(frozen=True)
class RemoteAtCommand(_FieldFrame):
    """Remote AT command request (type 0x17). ``options`` bit 0x02 = apply changes."""

    frame_id: int
    dst64: int
    dst16: int
    options: int
    command: bytes
    param: bytes = b""
    frame_type = REMOTE_AT_COMMAND
    FIELDS = (_uint("frame_id", 1), _uint("dst64", 8), _uint("dst16", 2), _uint("options", 1), _COMMAND,
              _tail("param"))


@dataclass(frozen=True)
class RemoteAtResponse(_FieldFrame):
    """Remote AT command response (type 0x97); status 4 = no response over the air."""

    frame_id: int
    src64: int
    src16: int
    command: bytes
    status: int
    value: bytes = b""
    frame_type = REMOTE_AT_RESPONSE
    FIELDS = (_uint("frame_id", 1), _uint("src64", 8), _uint("src16", 2), _COMMAND, _uint("status", 1),
              _tail("value"))


@dataclass(frozen=True)
class ModemStatus(_FieldFrame):
    """Modem status (type 0x8A): 0 hardware reset, 1 watchdog reset, ..."""

    status: int
    frame_type = MODEM_STATUS
    FIELDS = (_uint("status", 1),)


@dataclass(frozen=True)
class UnknownFrame:
    """A frame with a valid checksum but a type this codec does not decode."""

    frame_type: int
    body: bytes

    def to_bytes(self) -> bytes:
        return bytes([self.frame_type]) + self.body


Frame = Union[Tx64, Tx16, Rx64, Rx16, RxIo64, RxIo16, TxStatus, AtCommand, AtResponse, RemoteAtCommand,
              RemoteAtResponse, ModemStatus, UnknownFrame]

#: The frame class of each type code this codec decodes.
FRAME_CLASSES: dict[int, type[_FieldFrame]] = {
    TX64: Tx64, TX16: Tx16, RX64: Rx64, RX16: Rx16, RX_IO64: RxIo64, RX_IO16: RxIo16, TX_STATUS: TxStatus, AT_COMMAND: AtCommand,
    AT_COMMAND_QUEUED: AtCommand, REMOTE_AT_COMMAND: RemoteAtCommand, AT_RESPONSE: AtResponse,
    REMOTE_AT_RESPONSE: RemoteAtResponse, MODEM_STATUS: ModemStatus,
}


def min_frame_data(frame_type: int) -> int:
    """Shortest frame data (type byte included) of a decoded type, from its field list.

    Raises KeyError for a type this codec does not decode. Example:
    ``min_frame_data(TX64) == 11`` (type, frame id, 8-byte address, options).
    """
    return 1 + sum(f.size for f in FRAME_CLASSES[frame_type].FIELDS)


#: :func:`min_frame_data` of every decoded type (computed once, for the parser's hot path).
_MIN_FRAME_DATA = {t: min_frame_data(t) for t in FRAME_CLASSES}


def parse_frame(frame_data: bytes) -> Frame:
    """Decode frame data (type byte first, no delimiter/length/checksum) into a frame object.

    Raises ValueError naming the problem if it is too short for its type. Unknown
    types decode to :class:`UnknownFrame`. Example::

        >>> parse_frame(bytes([0x89, 0x05, 0x00]))
        TxStatus(frame_id=5, status=0)
    """
    d = bytes(frame_data)
    if not d:
        raise ValueError("frame_data: empty")
    t = d[0]
    cls = FRAME_CLASSES.get(t)
    if cls is None:
        return UnknownFrame(t, d[1:])
    need = _MIN_FRAME_DATA[t]
    if len(d) < need:
        raise ValueError(f"frame_data: type 0x{t:02X} needs at least {need} bytes, got {len(d)}")
    values: dict[str, object] = {}
    offset = 1
    for f in cls.FIELDS:
        values[f.name], offset = f.decode(d, offset)
    return cls._from_fields(t, values)  # type: ignore[return-value]


# --------------------------------------------------------------------------- stream parser


@dataclass
class ParserCounters:
    """What a :class:`FrameParser` has seen (all counts of events, not bytes unless named)."""

    frames: int = 0            #: frames with a good checksum
    bad_checksum: int = 0      #: complete frames whose checksum did not match
    bad_length: int = 0        #: length 0 or above MAX_FRAME_DATA
    truncated: int = 0         #: mode 2: a new 0x7E arrived inside a frame
    bytes_discarded: int = 0   #: bytes outside any good frame (noise, dropped frames)

    def as_dict(self) -> dict[str, int]:
        """The counters as a plain dict."""
        return dict(self.__dict__)


@dataclass
class FrameParser:
    """Streaming API-frame parser. Feed it serial bytes in any chunking; it returns the
    frame data (type byte first) of every frame whose checksum is good.

    Bad frames are dropped and counted (:class:`ParserCounters`). After a bad frame
    the parser resynchronises on the next 0x7E *after the delimiter that started the
    bad frame*, so in API mode 1 a valid frame swallowed by a truncated one is still
    recovered. ``max_frame_data`` bounds the accepted length field.

    Example::

        >>> p = FrameParser(api_mode=1)
        >>> p.feed(b"\\x00\\x7e\\x00\\x02\\x8a\\x00\\x75")
        [b'\\x8a\\x00']
        >>> p.counters.bytes_discarded
        1
    """

    api_mode: int = 1
    max_frame_data: int = MAX_FRAME_DATA
    counters: ParserCounters = field(default_factory=ParserCounters)

    def __post_init__(self) -> None:
        if self.api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {self.api_mode!r}")
        if not 1 <= self.max_frame_data <= 0xFFFF:
            raise ValueError(f"max_frame_data must be in 1..65535, got {self.max_frame_data!r}")
        self._buf = bytearray()
        self._pos = 0  # stream offset of _buf[0]

    def reset(self) -> None:
        """Forget any partial frame (its bytes count as discarded)."""
        self.counters.bytes_discarded += len(self._buf)
        self._pos += len(self._buf)
        self._buf.clear()

    def set_api_mode(self, api_mode: int) -> None:
        """Switch between API mode 1 and 2 for bytes fed from now on."""
        if api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {api_mode!r}")
        self.api_mode = api_mode

    def feed(self, data: bytes) -> list[bytes]:
        """Add bytes; return the frame data of each complete good frame, in order."""
        return [fd for _, fd in self.feed_positions(data)]

    def feed_positions(self, data: bytes) -> list[tuple[int, bytes]]:
        """Like :meth:`feed`, but each frame comes with the index in ``data`` of the
        byte that completed it (for timing a frame by its last byte). Example::

            >>> FrameParser(1).feed_positions(b"\\x00\\x7e\\x00\\x02\\x8a\\x00\\x75\\x00")
            [(6, b'\\x8a\\x00')]
        """
        chunk_start = self._pos + len(self._buf)
        self._buf += data
        out: list[tuple[int, bytes]] = []
        while True:
            got = self._step()
            if got is None:
                break
            if got:
                out.append((self._pos - 1 - chunk_start, got))
        return out

    def _drop(self, n: int) -> None:
        self.counters.bytes_discarded += n
        self._pos += n
        del self._buf[:n]

    def _take(self, n: int) -> None:
        self._pos += n
        del self._buf[:n]

    def _step(self) -> bytes | None:
        """Try to take one frame off the buffer. Returns frame data, b'' if something was
        dropped (call again), or None if more bytes are needed."""
        buf = self._buf
        start = buf.find(START)
        if start < 0:
            self._drop(len(buf))
            return None
        if start:
            self._drop(start)
            return b""
        if self.api_mode == 1:
            if len(buf) < 3:
                return None
            length = (buf[1] << 8) | buf[2]
            if length == 0 or length > self.max_frame_data:
                self.counters.bad_length += 1
                self._drop(1)
                return b""
            if len(buf) < 4 + length:
                return None
            data = bytes(buf[3:3 + length])
            if checksum(data) != buf[3 + length]:
                self.counters.bad_checksum += 1
                self._drop(1)
                return b""
            self._take(4 + length)
            self.counters.frames += 1
            return data
        # API mode 2: unescape as we go; a raw 0x7E always starts a frame.
        raw_i = 1
        body = bytearray()
        need = 3  # length(2) + checksum(1) until the length is known
        length = -1
        while len(body) < need:
            if raw_i >= len(buf):
                return None
            b = buf[raw_i]
            if b == START:
                self.counters.truncated += 1
                self._drop(raw_i)
                return b""
            if b == ESCAPE:
                if raw_i + 1 >= len(buf):
                    return None
                nb = buf[raw_i + 1]
                if nb == START:
                    self.counters.truncated += 1
                    self._drop(raw_i + 1)
                    return b""
                body.append(nb ^ ESCAPE_XOR)
                raw_i += 2
            else:
                body.append(b)
                raw_i += 1
            if length < 0 and len(body) == 2:
                length = (body[0] << 8) | body[1]
                if length == 0 or length > self.max_frame_data:
                    self.counters.bad_length += 1
                    self._drop(1)
                    return b""
                need = 3 + length
        data = bytes(body[2:2 + length])
        if checksum(data) != body[2 + length]:
            self.counters.bad_checksum += 1
            self._drop(raw_i)
            return b""
        self._take(raw_i)
        self.counters.frames += 1
        return data
