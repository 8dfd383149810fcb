"""The serial line between an XBee module and its host, character by character.

A UART character here is a start bit, 8 data bits, no parity, and 1 or 2 stop bits
(:class:`SerialSettings`). The sender puts characters on the line at its own rate; the
receiver at the other end samples them with its own clock. :func:`receive` is the receiver
model (a pure function, its docstring states it and what follows from it);
:func:`receive_char` is its step for one character and :class:`UartReceiver` its
incremental form, which the link emulator (:mod:`host.link.pair`) runs in both directions:
host -> module (the host's settings into the module's UART at its real rate) and
module -> host (the module's 8N1 at its real rate into the host's UART).

Two receivers are modelled (:class:`RxTiming`): :data:`RX_FULL_FRAME`, which looks for the next
start edge only once its own stop bit has ended (the conservative receiver Digi's two-stop-bit
advice is for; the XBee module's), and :data:`RX_16550`, a 16x-oversampling UART like the
16550 and the LPC17xx UARTs, which detects an edge half a sample clock late on average and
looks again right after its stop-bit sample (the board's UART1; the LPC1768 emulator's
:class:`hil.lpc1768_serial.LineReceiver` samples a waveform the same way, and a test holds the
two to the same verdicts).

Not modelled: noise on the line (every bit arrives as sent), the phase of a real receiver's
16x oversampling clock (it samples exactly mid-bit of its own clock, restarted at the edge),
parity, break conditions, and what a real UART makes of a character it samples wrongly (it
may deliver a wrong byte, or resynchronise on an edge inside the lost character): here such
a character is dropped and counted, no byte is ever invented.

Example (115200 baud with one stop bit into a module that really runs at 111,111 baud)::

    >>> from host.link.uart import receive, start_edges
    >>> receive(start_edges(0.0, 4, 115200, stop_bits=1), 115200, 16e6 / 144).intact
    (True, False, True, False)
    >>> receive(start_edges(0.0, 4, 115200, stop_bits=2), 115200, 16e6 / 144).intact
    (True, True, True, True)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

#: Data bits of a character (no parity bit).
DATA_BITS = 8
#: Bits of a character before its stop bits: the start bit and the data bits.
BITS_BEFORE_STOP = 1 + DATA_BITS
#: The receiver's own frame in bits: start, data, one stop bit. It samples bit k (start = 0,
#: data 1..8, stop = 9) and looks for the next start edge once this frame has ended.
RX_FRAME_BITS = BITS_BEFORE_STOP + 1
#: Stop bits a sender may use.
STOP_BITS = (1, 2)
#: Slack of every comparison, in bit times (floating-point rounding only; a bit at 250 kbit/s
#: is 4 us, so this is 4 fs there).
EPS_BITS = 1e-9


@dataclass(frozen=True)
class RxTiming:
    """When a UART receiver samples a character and when it looks for the next one, in its own
    bit times (1 / rx_baud) after the start edge: it samples bit k (start = 0, data 1..8, stop =
    9) at ``detect_bits + k + 1/2`` and looks for a start edge again from ``rearm_bits``, which
    is also when it delivers the byte (``rearm_bits >= detect_bits + 9.5``: not before its stop
    sample). Example: ``RX_16550.rearm_bits`` is 9.5 + 1/32."""

    detect_bits: float
    rearm_bits: float

    def __post_init__(self) -> None:
        if not (0.0 <= self.detect_bits < 0.5):
            raise ValueError(f"detect_bits must be in [0, 1/2) bit, got {self.detect_bits!r}")
        if not (self.rearm_bits >= self.detect_bits + BITS_BEFORE_STOP + 0.5 - EPS_BITS):
            raise ValueError(f"rearm_bits must not be before the stop sample "
                             f"({self.detect_bits + BITS_BEFORE_STOP + 0.5!r} bits), got {self.rearm_bits!r}")


#: A receiver that samples from the edge and looks again once its own frame (start, data, one
#: stop bit: :data:`RX_FRAME_BITS`) has ended: the conservative one, the XBee module's here.
RX_FULL_FRAME = RxTiming(detect_bits=0.0, rearm_bits=float(RX_FRAME_BITS))
#: A 16x-oversampling receiver (16550, the LPC17xx UARTs): the falling edge is seen at the next
#: tick of its 16x clock, half a tick (1/32 bit) late on average, and it looks for the next
#: start edge right after its stop-bit sample, as a 16550 does (the LPC17xx UARTs are
#: 16550-compatible, UM10360); the exact re-arm point of NXP's receiver is not documented.
RX_16550 = RxTiming(detect_bits=1.0 / 32.0, rearm_bits=1.0 / 32.0 + BITS_BEFORE_STOP + 0.5)


@dataclass(frozen=True)
class SerialSettings:
    """One end's UART settings: ``baud`` (bit/s, > 0) and ``stop_bits`` (1 or 2); 8 data
    bits, no parity. A sender's characters are :attr:`char_time_s` apart back to back; as a
    receiver only the first stop bit counts (as on common UARTs, which check one).
    Example: ``SerialSettings(115200, 2).char_time_s`` is 11 / 115200 s = 95.5 us."""

    baud: float
    stop_bits: int = 1

    def __post_init__(self) -> None:
        check_baud(self.baud)
        if self.stop_bits not in STOP_BITS:
            raise ValueError(f"stop_bits must be 1 or 2, got {self.stop_bits!r}")

    @property
    def char_time_s(self) -> float:
        """Seconds from one start edge to the next, back to back (start, data, stop bits)."""
        return char_time_s(self.baud, self.stop_bits)

    def describe(self) -> str:
        """Like ``115200 8N2``."""
        return f"{self.baud:.0f} 8N{self.stop_bits}"


def check_baud(baud: float) -> float:
    """``baud`` as a float, or ValueError if it is not a finite rate > 0 bit/s."""
    try:
        b = float(baud)
    except (TypeError, ValueError):
        raise ValueError(f"baud: {baud!r} is not a number") from None
    if not (math.isfinite(b) and b > 0):
        raise ValueError(f"baud must be a finite rate > 0 bit/s, got {baud!r}")
    return b


def char_time_s(baud: float, stop_bits: int = 1) -> float:
    """Seconds one character takes on the line at ``baud`` with ``stop_bits``: start, 8 data,
    stop bits. Example: ``char_time_s(115200, 1)`` is 86.8 us."""
    return (BITS_BEFORE_STOP + stop_bits) / baud


def start_edges(t0_s: float, n: int, baud: float, *, stop_bits: int = 1,
                gap_s: float = 0.0) -> list[float]:
    """Start edges (s) of ``n`` characters sent from ``t0_s`` at ``baud`` with ``stop_bits``,
    ``gap_s`` of idle line between one character's stop bits and the next start bit
    (0: back to back). Example: ``start_edges(0.0, 2, 10.0)`` is ``[0.0, 1.0]``."""
    step = char_time_s(baud, stop_bits) + gap_s
    return [t0_s + i * step for i in range(n)]


@functools.lru_cache(maxsize=256)
def samples_inside(tx_baud: float, rx_baud: float, detect_bits: float = 0.0) -> bool:
    """True when every sample of the receiver's frame but the stop bit's limit by the next edge
    falls inside the sender's bit: bit k (0..8) sampled at (``detect_bits`` + k + 1/2) /
    ``rx_baud`` after the edge lies in [k, k + 1) / ``tx_baud``, and the stop sample at
    (``detect_bits`` + 9.5) / ``rx_baud`` is not before the sender's stop bit starts
    (9 / ``tx_baud``). Depends only on the ratio of the rates and ``detect_bits``."""
    rho = tx_baud / rx_baud  # the sample times in the sender's bits are (k + 1/2) rho
    for k in range(BITS_BEFORE_STOP):
        x = (detect_bits + k + 0.5) * rho
        if not (k - EPS_BITS <= x < k + 1 - EPS_BITS):
            return False
    return (detect_bits + BITS_BEFORE_STOP + 0.5) * rho >= BITS_BEFORE_STOP - EPS_BITS


class CharReceipt(NamedTuple):
    """What the receiver made of one character: ``looking`` (it took the start edge),
    ``intact`` (received as sent) and ``ready_s`` (when it looks for a start edge again)."""

    looking: bool
    intact: bool
    ready_s: float


def receive_char(edge_s: float, tx_baud: float, rx_baud: float, *, ready_s: float = -math.inf,
                 next_edge_s: float = math.inf, timing: RxTiming = RX_FULL_FRAME) -> CharReceipt:
    """One step of :func:`receive`: the character whose start edge is at ``edge_s`` (s), sent at
    ``tx_baud``, into a receiver at ``rx_baud`` with ``timing`` that looks for a start edge from
    ``ready_s``; the sender's next start edge is ``next_edge_s`` (inf: the line stays idle). A
    receiver that is not looking ignores the edge (``looking`` False, ``ready_s`` unchanged).

    Example: ``receive_char(0.0, 115200, 111111, next_edge_s=10 / 115200).intact`` is True."""
    if (edge_s - ready_s) * rx_baud < -EPS_BITS:
        return CharReceipt(False, False, ready_s)
    stop_sample_bits = (timing.detect_bits + BITS_BEFORE_STOP + 0.5) * tx_baud / rx_baud  # sender's bits
    intact = (samples_inside(tx_baud, rx_baud, timing.detect_bits)
              and stop_sample_bits < (next_edge_s - edge_s) * tx_baud - EPS_BITS)
    return CharReceipt(True, intact, edge_s + timing.rearm_bits / rx_baud)


class Receipt(NamedTuple):
    """What :func:`receive` made of a stream: ``intact`` per character, in order, and
    ``ready_s``, when the receiver looks for a start edge after the last one."""

    intact: tuple[bool, ...]
    ready_s: float


def receive(edges_s: Sequence[float], tx_baud: float, rx_baud: float, *,
            ready_s: float = -math.inf, next_edge_s: float = math.inf,
            timing: RxTiming = RX_FULL_FRAME) -> Receipt:
    """The UART receive model: which characters of a stream a receiver gets intact.

    The sender starts character i at ``edges_s[i]`` (s, increasing, at least one character
    time apart: 10 / ``tx_baud`` for one stop bit, more with two or with idle line between)
    and sends bit k (start = 0, data 1..8, stop = 9) during [k, k + 1) / ``tx_baud`` after its
    edge; its stop bits (and any idle line, which is at the stop level) last until the next
    start edge, ``edges_s[i + 1]`` or, after the last, ``next_edge_s`` (inf: the line stays
    idle). The receiver runs at ``rx_baud`` with ``timing`` and looks for a start edge from
    ``ready_s``; with the default :data:`RX_FULL_FRAME`:

    - at a start edge it restarts its bit clock and samples bit k at (k + 1/2) / ``rx_baud``
      after the edge (``timing.detect_bits`` later with another timing);
    - it looks for the next start edge only once its own stop bit has ended, 10 / ``rx_baud``
      after the edge (the conservative receiver Digi's two-stop-bit advice is for;
      ``timing.rearm_bits`` with another timing: :data:`RX_16550` looks again right after its
      stop sample, 9.53 bit times after the edge);
    - a character is received intact iff its start edge comes while the receiver is looking
      and every sample falls inside the sender's bit k ([k, k + 1) / ``tx_baud`` after the
      edge; the stop sample inside the sender's stop bits, i.e. at or after 9 / ``tx_baud``
      and before the next character's start edge);
    - a character that starts while the receiver is still in its stop bit is lost (a framing
      error: the byte is dropped, not invented), and the receiver takes the next edge after
      that. A character taken but sampled outside the sender's bits is dropped as well.

    Returns ``Receipt(intact, ready_s)``: per character whether it arrived intact, and when
    the receiver looks again after the last edge it took (pass it on to continue a stream).

    What follows, with rho = ``tx_baud`` / ``rx_baud`` (sample k falls at (k + 1/2) rho in the
    sender's bit times):

    - Sampling: k <= (k + 1/2) rho < k + 1 for every k. The data bits (k = 8 binds) allow
      16/17 <= rho < 18/17; the stop sample must come after the sender's stop bit starts,
      9.5 rho >= 9, i.e. rho >= 18/19, and before the next start edge, which back to back at
      8N1 is 10 bit times after this one: 9.5 rho < 10, i.e. rho < 20/19. So mid-bit sampling
      tolerates |rho - 1| < 1/19 (5.3 %) for 8N1; a slower sender fails first at the stop
      sample, a faster one at the next edge (with idle line after it, a lone character
      survives up to rho < 18/17).
    - Looking: the next edge comes (9 + s) / ``tx_baud`` after this one (s stop bits, back to
      back), the receiver looks again after 10 / ``rx_baud``; it takes every edge iff
      (9 + s) / ``tx_baud`` >= 10 / ``rx_baud``, i.e. rho <= (9 + s) / 10. With one stop bit any
      sender faster than the receiver loses the character after each one received.
    - A PC at 115200 baud with one stop bit (86.8 us a character) into an XBee that really
      runs at 16 MHz / (16 x 9) = 111,111 baud (90.0 us a frame): rho = 1.037, inside 1/19, so
      each character taken is intact, but the next edge comes 3.2 us before the receiver
      looks again: every second byte of a burst is lost (characters 1, 3, 5, ...). With two
      stop bits (95.5 us a character, rho <= 1.1 allowed) none is lost; nor with a gap of
      3.2 us or more between characters.
    - The module at 111,111 (8N1, 90 us a character) into a board at 115,385 baud (24 MHz /
      (16 x 13), the receiver 3.85 % fast): rho = 0.963 >= 18/19, and its 86.7 us frame ends
      before the next 90 us edge: no loss. The other way (the board sending 8N1 at 115,385
      into the module at 111,111) rho = 1.038: every second byte of a burst is lost.
    - A 16550-style receiver (:data:`RX_16550`) looks again after 9.53 of its bit times, so
      back to back at 8N1 it takes every edge up to rho <= 10 / 9.53 = 1.049: the PC's 115200
      8N1 into 111,111 loses nothing there; that the module's receiver does lose bytes so is
      what Digi's advice of two stop bits implies, hence :data:`RX_FULL_FRAME` for the module.

    Example::

        >>> receive([0.0, 1.0, 2.0], 10.0, 10.0).intact      # exact rates, back to back
        (True, True, True)
        >>> receive([0.0, 1.0, 2.0], 10.0, 9.8).intact       # the receiver 2 % slow
        (True, False, True)
    """
    got: list[bool] = []
    ready = float(ready_s)
    n = len(edges_s)
    for i, e in enumerate(edges_s):
        nxt = edges_s[i + 1] if i + 1 < n else next_edge_s
        if (nxt - e) * tx_baud < RX_FRAME_BITS - EPS_BITS:
            raise ValueError(f"edges_s: character {i} at {e!r} s is followed at {nxt!r} s, "
                             f"less than a character time (10 bits at {tx_baud!r} bit/s)")
        r = receive_char(e, tx_baud, rx_baud, ready_s=ready, next_edge_s=nxt, timing=timing)
        got.append(r.intact)
        ready = r.ready_s
    return Receipt(tuple(got), ready)


class _Pending(NamedTuple):
    edge_s: float
    byte: int
    tx_baud: float
    rx_baud: float
    ready_before_s: float
    token: int


class UartReceiver:
    """:func:`receive` fed one character at a time, for the emulator: :meth:`push` each
    character as the sender starts it (in order of its start edges). A character's verdict is
    :func:`receive_char` once the next start edge is known (the next :meth:`push`), or once the
    receiver's frame of it has ended with no edge before (:meth:`settle_idle`): its stop sample
    then came before any next edge. Each call returns the bytes received intact as
    ``(t_s, byte)``, ``t_s`` when the receiver is done with it (``timing.rearm_bits`` /
    rx_baud after the edge: the end of its frame, 10 bit times, for the default
    :data:`RX_FULL_FRAME`), and adds the characters lost to :attr:`framing_errors`. The rates
    may change between characters; ``timing`` is the receiver's (:class:`RxTiming`).

    Example::

        >>> r = UartReceiver()
        >>> r.push(0.0, 0x41, 10.0, 10.0), r.settle_idle(1.0), r.framing_errors
        ([], [(1.0, 65)], 0)
    """

    def __init__(self, timing: RxTiming = RX_FULL_FRAME) -> None:
        #: The receiver's sample and re-arm points.
        self.timing = timing
        #: When the receiver looks for a start edge after the characters settled so far.
        self.ready_s = -math.inf
        self.framing_errors = 0
        #: The last character pushed, its verdict not yet given (or None).
        self.pending: _Pending | None = None
        self._tokens = 0

    @property
    def pending_until_s(self) -> float | None:
        """When the character waiting for its verdict can be settled if no edge comes before
        (when the receiver is done with it: ``timing.rearm_bits`` after its edge), or None."""
        p = self.pending
        return None if p is None else p.edge_s + self.timing.rearm_bits / p.rx_baud

    def push(self, edge_s: float, byte: int, tx_baud: float, rx_baud: float) -> list[tuple[float, int]]:
        """The sender starts ``byte`` at ``edge_s`` (s) at ``tx_baud``; the receiver runs at
        ``rx_baud``. Returns what this edge settles (the character before)."""
        out = self._settle(edge_s)
        self._tokens += 1
        self.pending = _Pending(edge_s, int(byte), tx_baud, rx_baud, self.ready_s, self._tokens)
        return out

    def settle_idle(self, t_s: float) -> list[tuple[float, int]]:
        """The line has had no start edge the receiver was not told of up to ``t_s``: settle the
        waiting character if the receiver's frame of it has ended by then."""
        until = self.pending_until_s
        if until is not None and until <= t_s:
            return self._settle(math.inf)
        return []

    def _settle(self, next_edge_s: float) -> list[tuple[float, int]]:
        p = self.pending
        if p is None:
            return []
        self.pending = None
        r = receive_char(p.edge_s, p.tx_baud, p.rx_baud, ready_s=p.ready_before_s,
                         next_edge_s=next_edge_s, timing=self.timing)
        self.ready_s = r.ready_s
        if r.intact:
            return [(r.ready_s, p.byte)]
        self.framing_errors += 1
        return []
