"""Host codecs as values: decoded frames are immutable, and the serial frame's direction bits are
read as wire.json defines them (the reply bit and the async bit of CMD)."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from host import wire, xbee

SPEC = json.loads((Path(__file__).resolve().parents[2] / "firmware" / "spec" / "wire.json")
                  .read_text(encoding="utf-8"))


def _bits():
    """The serial section's reply and async bits, found in wire.json wherever they sit."""
    found = {}

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in ("reply_bit", "async_bit") and isinstance(v, int):
                    found[k] = v
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
    walk(SPEC)
    return found["reply_bit"], found["async_bit"]


@pytest.mark.parametrize("cmd", range(0, 256, 7))
def test_serial_frame_direction_bits_follow_wire_json(cmd):
    reply_bit, async_bit = _bits()
    f = wire.decode_frame(wire.encode_frame(cmd, 5, b"\x01\x02"))
    assert (f.cmd, f.seq, f.payload) == (cmd, 5, b"\x01\x02")
    assert f.is_reply == bool(cmd & reply_bit)
    assert f.is_async == (bool(cmd & async_bit) and not cmd & reply_bit)


def test_decoded_frames_are_immutable():
    f = wire.decode_frame(wire.encode_frame(1, 2, b"x"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.cmd = 3
    rx = xbee.parse_frame(bytes([0x81, 0x12, 0x34, 40, 0]) + b"data")
    assert (rx.src16, rx.rssi, rx.options, rx.data) == (0x1234, 40, 0, b"data")
    with pytest.raises(dataclasses.FrozenInstanceError):
        rx.rssi = 0


def test_serial_frames_split_anywhere_still_come_out_once():
    # a stream may end anywhere, even right after a SYNC byte: the parser waits for the rest
    frames = wire.encode_frame(3, 9, b"abc") + wire.encode_frame(4, 10)
    for cut in range(len(frames) + 1):
        p = wire.FrameParser()
        got = p.feed(frames[:cut]) + p.feed(frames[cut:])
        assert [(f.cmd, f.seq, f.payload) for f in got] == [(3, 9, b"abc"), (4, 10, b"")]
        assert p.pending == 0 and p.dropped == 0
    p = wire.FrameParser()
    assert p.feed(bytes([wire.SYNC])) == [] and p.pending == 1


# XBee 802.15.4 API frame data (type byte first): the fixed fields of each frame type, from the
# frame layouts (type 1, frame id 1, 64-bit address 8, 16-bit address 2, options 1, RSSI 1,
# status 1, AT command 2, remote command options 1): the shortest frame data of each type
XBEE_MIN_LEN = {0x00: 1 + 1 + 8 + 1, 0x01: 1 + 1 + 2 + 1, 0x80: 1 + 8 + 1 + 1, 0x81: 1 + 2 + 1 + 1,
                0x89: 1 + 1 + 1, 0x08: 1 + 1 + 2, 0x09: 1 + 1 + 2, 0x17: 1 + 1 + 8 + 2 + 1 + 2,
                0x88: 1 + 1 + 2 + 1, 0x97: 1 + 1 + 8 + 2 + 2 + 1, 0x8A: 1 + 1}


@pytest.mark.parametrize("frame_type, n", sorted(XBEE_MIN_LEN.items()))
def test_xbee_frames_one_byte_short_of_their_fixed_fields_are_refused(frame_type, n):
    xbee.parse_frame(bytes([frame_type]) + bytes(n - 1))  # all fixed fields present: parses
    with pytest.raises(ValueError):
        xbee.parse_frame(bytes([frame_type]) + bytes(n - 2))
