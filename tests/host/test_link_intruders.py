"""The link emulator's intruders into the native board: a rogue transmitter on the same channel
and PAN (unicast and broadcast) and a replayed recording (later, and after a board reboot) move
nothing. The real joystick is module a (its SH:SL is what the board is paired with), the crane's
XBee module b; the emulator runs in event time (host.link.pair.XBeePair), one read of module b's
serial line per 5 ms tick into hil.firmware.Firmware: deterministic, no wall time."""
from __future__ import annotations

import numpy as np

from hil.firmware import Firmware
from host import wire, xbee
from host.channel import Channel
from host.joystick import joystick_tx_frame
from host.link.intruders import ROGUE64, Recording, RogueTransmitter, replay
from host.link.pair import XBeePair

TICK_S = wire.DEFAULT_TICK_US / 1e6


def _board(pair: XBeePair, **kw) -> Firmware:
    fw = Firmware(**kw)
    fw.load_table(delays_ticks=[0], gains_q15=[32768], qualify_ticks=0, link_timeout_ticks=20)
    assert fw.request("PAIR_SET", addr64=pair.a.addr64)[1]["status"] == 0
    return fw


def _run(pair: XBeePair, fw: Firmware, n: int, joystick: list[int] | None, *, t0: float = 0.0,
         seq0: int = 0, session: int = 1, rec: Recording | None = None) -> np.ndarray:
    """n ticks: the joystick (module a, unicast to b, None: silent) sends one sample per tick;
    module b's serial bytes go to the board (and to ``rec``, a sniffer at b)."""
    out = np.zeros(n, dtype=np.int16)
    parser = xbee.FrameParser(api_mode=2)
    for k in range(n):
        t = t0 + k * TICK_S
        if joystick is not None:
            pair.write("a", joystick_tx_frame(seq0 + k, joystick[k], dest64=pair.b.addr64, session=session),
                       t)
        pair.read("a", t)                     # TX status frames (frame id 0: none)
        data = pair.read("b", t + TICK_S * 0.999)
        if rec is not None:
            rec.capture(data, t, parser=parser)
        fw.radio_bytes(data)
        fw.poll()
        out[k] = fw.tick()
    return out


def test_rogue_transmitter_moves_nothing():
    """A rogue with its own address, valid payloads of a newer session at 200 Hz, unicast to
    the crane's module: 200 of 200 ticks at 0, alone; beside the real joystick the output is
    the real joystick's in every tick (the run without the rogue, but for the air time the
    rogue takes from the channel)."""
    pair = XBeePair(channel=Channel(seed=3))
    fw = _board(pair)
    n = RogueTransmitter().schedule(pair, "b", start_s=0.0, duration_s=200 * TICK_S)
    y = _run(pair, fw, 200, None)
    assert n == 200 and (y == 0).all()
    c = fw.counters
    assert c["radio_foreign"] >= 199 and c["radio_samples"] == 0 and pair.air_frames == 200

    stick = [0] * 20 + [16000] * 160 + [0] * 20
    clean_pair = XBeePair(channel=Channel(seed=4))
    clean = _run(clean_pair, _board(clean_pair), 200, stick)
    pair2 = XBeePair(channel=Channel(seed=4))
    fw2 = _board(pair2)
    RogueTransmitter(value_q15=-32767).schedule(pair2, "b", start_s=0.0025, duration_s=200 * TICK_S)
    dirty = _run(pair2, fw2, 200, stick)
    # the rogue's -32767 never shows: every output is the real joystick's (the air time it takes
    # delays real frames by a tick or two, which shifts only the two edges of the move)
    assert set(dirty.tolist()) == {0, 16000}
    diff = np.flatnonzero(clean != dirty)
    assert all(20 <= i < 24 or 180 <= i < 184 for i in diff), diff
    assert fw2.counters["radio_foreign"] >= 190   # a few collide with the real frames, the rest are heard


def test_broadcast_rogue_and_other_pan():
    """A rogue broadcasting (address or PAN) is heard and dropped as broadcast; one on another
    PAN is not heard at all."""
    pair = XBeePair()
    fw = _board(pair)
    RogueTransmitter(broadcast=True).schedule(pair, "b", start_s=0.0, duration_s=50 * TICK_S)
    RogueTransmitter(pan_broadcast=True, addr64=ROGUE64 + 1).schedule(pair, "b", start_s=0.001,
                                                                     duration_s=50 * TICK_S)
    y = _run(pair, fw, 60, None)
    assert (y == 0).all() and fw.counters["radio_broadcast"] == 100
    # the paired remote's own address copied onto a broadcast: still dropped
    for k in range(20):
        pair.air_frame("b", pair.a.addr64, wire.encode_joystick(k, 30000, session=9), 0.5 + k * TICK_S,
                       broadcast=True)
    y = _run(pair, fw, 40, None, t0=0.5)
    assert (y == 0).all() and fw.counters["radio_broadcast"] == 120


def test_replayed_recording_moves_nothing_also_after_a_reboot():
    """A real session (session 1, 1 s of 20000) is recorded at the crane's module, the operator
    lets go, and the recording is sent again from the remote's own address: later in the same
    boot and after a reboot of the board, every replayed tick stays 0 and the replays count as
    stale; a new start of the remote (session 2) drives again."""
    pair = XBeePair(channel=Channel(seed=5))
    fw = _board(pair)
    rec = Recording()
    live = _run(pair, fw, 200, [20000] * 200, rec=rec)
    assert live[10:].min() == 20000 and len(rec) >= 195
    assert all(src == pair.a.addr64 for _, src, _ in rec.frames)
    _run(pair, fw, 60, [0] * 60, t0=200 * TICK_S, seq0=200)       # released, at rest
    assert fw.output == 0
    stale0 = fw.counters["radio_stale"]
    n = replay(rec, pair, "b", start_s=2.0)
    y = _run(pair, fw, 220, None, t0=2.0)
    assert (y == 0).all() and fw.counters["radio_stale"] - stale0 == n
    # reboot the board on its flash (table and pairing record): the replay still moves nothing
    fw2 = Firmware(fw.flash, pair_flash=fw.pair_flash)
    assert fw2.pair_get()["session"] == 1
    n = replay(rec, pair, "b", start_s=4.0)
    y = _run(pair, fw2, 220, None, t0=4.0)
    assert (y == 0).all() and fw2.counters["radio_stale"] == n
    # the remote restarts: session 2, its first sample is written, then it drives
    y = _run(pair, fw2, 40, [12000] * 40, t0=6.0, session=2)
    assert y[-1] == 12000 and fw2.counters["radio_session_wait"] == 1
