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
