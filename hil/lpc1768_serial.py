"""Serial lines as waveforms: what a UART transmitter puts on the wire and what a receiver with
its own clock makes of it (for the LPC1768 emulator, :mod:`hil.lpc1768_sim`).

A transmitter sends each character as one :class:`LineFrame`: a start bit (0), the data bits
LSB first, an optional parity bit and the stop bits (1), every bit ``1 / baud`` seconds long on
the *transmitter's* clock; between frames the line idles at 1. A :class:`LineReceiver` decodes
that waveform the way a 16x-oversampling UART (16550, the LPC17xx UARTs) does with *its* clock:
it waits for a falling edge, detects it half a sample clock later on average (1/32 bit), samples
the start bit in its middle (a 1 there is a false start), then every further bit one receiver
bit time later, and delivers the character at the middle of its first stop bit, with a framing
error if that sample reads 0. So a rate mismatch shows up as it does on a real line: small ones
pass (each start bit resynchronises), large ones shift the samples into the neighbouring bits.

Times are seconds (floats) of the emulated clock. Example, the XBee's real 111,111 baud into a
UART set to 115,385 (3.7 % fast), then into one at 100,000 (10 % slow)::

    >>> line = Line()
    >>> t = line.send(b"\\x7e\\x55", SerialFormat(16e6 / (16 * 9)), at_s=0.0)
    >>> [(c.byte, c.framing_error) for c in LineReceiver(line).take_until(SerialFormat(24e6 / 208), 1.0)]
    [(126, False), (85, False)]
    >>> [(c.byte, c.framing_error) for c in LineReceiver(line).take_until(SerialFormat(1e5), 1.0)][0]
    (190, True)
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from host.link.uart import RX_16550

__all__ = ["SerialFormat", "LineFrame", "Line", "RxChar", "LineReceiver"]


@dataclass(frozen=True)
class SerialFormat:
    """A character format: ``baud`` (bit/s), ``data_bits`` (5..8), ``parity`` (None, "odd",
    "even", "mark", "space") and ``stop_bits`` (1, 1.5 or 2)."""

    baud: float
    data_bits: int = 8
    parity: str | None = None
    stop_bits: float = 1.0

    def __post_init__(self) -> None:
        if not (self.baud > 0 and math.isfinite(self.baud)):
            raise ValueError(f"baud must be a positive number, got {self.baud!r}")
        if self.data_bits not in (5, 6, 7, 8):
            raise ValueError(f"data_bits must be 5..8, got {self.data_bits!r}")
        if self.parity not in (None, "odd", "even", "mark", "space"):
            raise ValueError(f"parity must be None, odd, even, mark or space, got {self.parity!r}")
        if self.stop_bits not in (1, 1.5, 2):
            raise ValueError(f"stop_bits must be 1, 1.5 or 2, got {self.stop_bits!r}")

    @property
    def frame_bits(self) -> float:
        """Bits per character on the line: start + data + parity + stop."""
        return 1 + self.data_bits + (1 if self.parity else 0) + self.stop_bits

    @property
    def char_s(self) -> float:
        """Seconds per character (one frame), e.g. 10 / 115200 = 86.8 us for 8N1 at 115200."""
        return self.frame_bits / self.baud

    def parity_bit(self, byte: int) -> int:
        """The parity bit this format sends after ``byte`` (only with a parity)."""
        ones = bin(byte & ((1 << self.data_bits) - 1)).count("1")
        return {"odd": 1 - ones % 2, "even": ones % 2, "mark": 1, "space": 0}[self.parity or "space"]


@dataclass(frozen=True)
class LineFrame:
    """One character on the line: starts at ``t0`` (s) with its start bit, ``bit_s`` seconds per
    bit, ``levels`` the line level of each bit (start, data LSB first, parity, stop bits), ending
    at ``end`` (s); ``byte`` the character sent."""

    t0: float
    bit_s: float
    levels: tuple[int, ...]
    end: float
    byte: int


class Line:
    """The waveform on one wire: the frames a transmitter sent, in time order, idle (1) between."""

    def __init__(self) -> None:
        self.frames: list[LineFrame] = []
        self._starts: list[float] = []
        #: When the transmitter is free for its next character (s).
        self.free_s = -math.inf

    def add(self, t0: float, byte: int, fmt: SerialFormat) -> LineFrame:
        """Put one character on the line at ``t0`` (s), which must not be before the end of the
        previous frame. Returns its frame."""
        if self.frames and t0 < self.frames[-1].end - 1e-15:
            raise ValueError(f"a frame at {t0!r} s overlaps the previous one (ends {self.frames[-1].end!r} s)")
        bits = [0] + [(byte >> i) & 1 for i in range(fmt.data_bits)]
        if fmt.parity:
            bits.append(fmt.parity_bit(byte))
        bits += [1] * math.ceil(fmt.stop_bits)
        bit_s = 1.0 / fmt.baud
        frame = LineFrame(t0, bit_s, tuple(bits), t0 + fmt.frame_bits * bit_s, byte & 0xFF)
        self.frames.append(frame)
        self._starts.append(t0)
        self.free_s = frame.end
        return frame

    def send(self, data: bytes, fmt: SerialFormat, at_s: float) -> float:
        """Send ``data`` back to back from ``at_s`` (s) or when the line is free, whichever is
        later; returns the end of the last frame (s)."""
        t = max(at_s, self.free_s)
        for b in bytes(data):
            t = self.add(t, b, fmt).end
        return t

    def level(self, t: float) -> int:
        """The line level at time ``t`` (s): 1 idle or a bit's level."""
        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0:
            return 1
        f = self.frames[i]
        if t >= f.end:
            return 1
        return f.levels[min(int((t - f.t0) / f.bit_s), len(f.levels) - 1)]

    def frame_at(self, t: float) -> LineFrame | None:
        """The frame on the line at time ``t`` (s), or None (idle)."""
        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0 or t >= self.frames[i].end:
            return None
        return self.frames[i]

    def next_falling_edge(self, t: float) -> float | None:
        """The first 1 -> 0 transition at or after ``t`` (s), or None if there is none (yet)."""
        i = max(bisect.bisect_right(self._starts, t) - 1, 0)
        for f in self.frames[i:]:
            if f.end <= t:
                continue
            for j, lv in enumerate(f.levels):
                tb = f.t0 + j * f.bit_s
                if tb < t or lv != 0:
                    continue
                if j == 0 or f.levels[j - 1] == 1:
                    return tb
        return None


@dataclass(frozen=True)
class RxChar:
    """A character as a receiver got it: delivered at ``t`` (s, its stop-bit sample), the byte,
    a framing error (stop bit sampled 0) and a parity error."""

    t: float
    byte: int
    framing_error: bool
    parity_error: bool


class LineReceiver:
    """A 16x-oversampling UART receiver reading a :class:`Line` with its own clock.

    ``next_char(fmt)`` decodes the next character from the waveform known so far (the line is
    taken as idle after its last frame, so a character whose samples reach past it is only
    tentative until that time has passed); ``commit(c)`` consumes it. ``take_until(fmt, t)``
    does both for every character delivered by ``t``.
    """

    #: Mean delay from the falling edge to its detection: half a 16x sample clock (bits), the
    #: receive model's :data:`host.link.uart.RX_16550` (which gives the same verdicts: a test).
    DETECT_BITS = RX_16550.detect_bits

    def __init__(self, line: Line, t_from: float = -math.inf) -> None:
        self.line = line
        self.t_idle = t_from
        self._memo_key: tuple | None = None
        self._memo: RxChar | None = None

    def next_char(self, fmt: SerialFormat) -> RxChar | None:
        """The next character after the receiver's idle time, or None (no start edge yet)."""
        key = (len(self.line.frames), self.t_idle, fmt)
        if key == self._memo_key:
            return self._memo
        bit = 1.0 / fmt.baud
        t = self.t_idle
        line = self.line
        while True:
            edge = line.next_falling_edge(t)
            if edge is None:
                c = None
                break
            t0 = edge + self.DETECT_BITS * bit
            n = fmt.data_bits + (2 if fmt.parity else 1) + 1     # start, data, parity, stop
            times = [t0 + (k + 0.5) * bit for k in range(n)]
            f = line.frame_at(edge)
            if f is not None and times[-1] < f.end:           # all samples inside one frame
                last = len(f.levels) - 1
                levels = [f.levels[min(int((x - f.t0) / f.bit_s), last)] for x in times]
            else:
                levels = [line.level(x) for x in times]
            if levels[0] != 0:                                # false start (a glitch): look again
                t = times[0]
                continue
            value = 0
            for k in range(fmt.data_bits):
                value |= levels[k + 1] << k
            parity_error = bool(fmt.parity) and levels[fmt.data_bits + 1] != fmt.parity_bit(value)
            c = RxChar(times[-1], value, levels[-1] == 0, parity_error)
            break
        self._memo_key, self._memo = key, c
        return c

    def commit(self, c: RxChar) -> None:
        """Consume ``c``: the receiver looks for the next start edge after its stop sample."""
        self.t_idle = c.t

    def take_until(self, fmt: SerialFormat, t: float) -> list[RxChar]:
        """Every character delivered at or before ``t`` (s), consumed."""
        out: list[RxChar] = []
        while True:
            c = self.next_char(fmt)
            if c is None or c.t > t:
                return out
            self.commit(c)
            out.append(c)
