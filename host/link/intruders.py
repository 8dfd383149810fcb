"""Nodes on the air besides the emulated pair: a rogue transmitter and a replayed recording.

Both put their frames on the pair's channel through :meth:`host.link.pair.XBeePair.air_frame`,
so the crane's module (side "b") hears them as a real module would: RX64 frames with the
node's 64-bit source and the RX options of a broadcast. They are what the board's pairing and
replay checks must refuse (docs/firmware.md "Pairing and replay"):

- :class:`RogueTransmitter`: a second joystick on the same channel and PAN with its own 64-bit
  address, sending valid version 2 payloads (a newer session than the real remote's, so only
  the source check can stop it), unicast to the crane's module or broadcast;
- :class:`Recording` / :func:`replay`: frames captured from a real session (the bytes the
  crane's module put on its serial line, parsed back to source, data and time), sent again
  later with their own source address and timing - also after a reboot of the board.

Example::

    >>> from host.link.pair import XBeePair
    >>> pair = XBeePair()
    >>> RogueTransmitter(addr64=0x0013A20040BADBAD).schedule(pair, "b", start_s=0.0, duration_s=0.1)
    20
"""
from __future__ import annotations

from dataclasses import dataclass, field

from host import wire, xbee
from host.link.pair import XBeePair

#: A rogue's default 64-bit address (not one of the emulated pair's).
ROGUE64 = 0x0013A20040BADBAD


@dataclass
class RogueTransmitter:
    """A second joystick on the air: ``addr64``, ``value_q15`` at ``rate_hz`` samples per second
    (default one per device tick, 200 Hz),
    payloads of its own ``session`` (default far ahead of a real remote's: newer), unicast to the
    module it is scheduled at, or ``broadcast`` (address 0xFFFF; ``pan_broadcast`` every PAN)."""

    addr64: int = ROGUE64
    value_q15: int = 32767
    rate_hz: float = 1e6 / wire.DEFAULT_TICK_US   # one sample per device tick
    session: int = 0x4000
    broadcast: bool = False
    pan_broadcast: bool = False
    flags: int | None = None

    def schedule(self, pair: XBeePair, side: str, *, start_s: float, duration_s: float) -> int:
        """Put ``duration_s`` s of samples on the air for module ``side`` from ``start_s`` s;
        returns how many frames. Example: ``RogueTransmitter().schedule(pair, "b", start_s=0,
        duration_s=1.0)`` -> 200."""
        if not (self.rate_hz > 0 and duration_s >= 0):
            raise ValueError("rate_hz must be > 0 and duration_s >= 0")
        n = int(round(duration_s * self.rate_hz))
        for k in range(n):
            data = wire.encode_joystick(k, self.value_q15, self.flags, session=self.session)
            pair.air_frame(side, self.addr64, data, start_s + k / self.rate_hz, broadcast=self.broadcast,
                           pan_broadcast=self.pan_broadcast)
        return n


@dataclass
class Recording:
    """Frames captured off the air: ``(t_s, src64, rf_data)`` per frame, in order."""

    frames: list[tuple[float, int, bytes]] = field(default_factory=list)

    def capture(self, data: bytes, t_s: float, *, api_mode: int = 2,
                parser: xbee.FrameParser | None = None) -> None:
        """Add the RX64 frames in ``data`` (bytes a module put on its serial line by ``t_s`` s) as
        a sniffer would have heard them. Pass one ``parser`` across calls (frames split between
        reads). RX16 frames carry no 64-bit source and are skipped."""
        p = parser if parser is not None else xbee.FrameParser(api_mode=api_mode)
        for fd in p.feed(data):
            try:
                f = xbee.parse_frame(fd)
            except ValueError:
                continue
            if isinstance(f, xbee.Rx64):
                self.frames.append((float(t_s), int(f.src64), bytes(f.data)))

    def __len__(self) -> int:
        return len(self.frames)


def replay(rec: Recording, pair: XBeePair, side: str, *, start_s: float) -> int:
    """Send ``rec`` again to module ``side``: every frame from its recorded source with its
    recorded data, the first at ``start_s`` s and the rest at their recorded spacing; returns
    the number of frames. Example: ``replay(rec, pair, "b", start_s=10.0)``."""
    if not rec.frames:
        return 0
    t0 = rec.frames[0][0]
    for t, src, data in rec.frames:
        pair.air_frame(side, src, data, start_s + (t - t0))
    return len(rec.frames)
