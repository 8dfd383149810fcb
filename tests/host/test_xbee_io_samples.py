"""host.xbee.IoSamples against the XBee S1 I/O sample layout written out here by hand (count u8,
channel mask u16 big-endian with DIO0..8 in bits 0..8 and ADC0..5 in bits 9..14, then per sample
the DIO word if any DIO bit is set and one u16 big-endian per ADC channel, lowest first): every
channel combination's layout, the accepted ranges at their exact ends, malformed data refused
with the reason, and the frame classes' fixed headers."""
from __future__ import annotations

import dataclasses
import struct

import pytest

from host import xbee


def _hand_bytes(mask: int, dio: list[int], adc: list[list[int]]) -> bytes:
    """The sample data as the XBee manual lays it out (independent of IoSamples.to_bytes)."""
    out = struct.pack(">BH", len(adc), mask)
    for w, row in zip(dio, adc):
        if mask & 0x1FF:
            out += struct.pack(">H", w)
        out += struct.pack(f">{len(row)}H", *row)
    return out


@pytest.mark.parametrize("chans", [(0,), (1,), (0, 1), (0, 1, 2), (0, 3, 5), (2, 4), (5,), (0, 1, 2, 3, 4, 5)])
@pytest.mark.parametrize("lines", [(), (1, 2), (0,), (8,), (0, 1, 2, 3, 4, 5, 6, 7, 8)])
def test_every_channel_layout_round_trips_with_the_hand_layout(chans, lines):
    """Distinct values per sample and channel, 3 samples: the bytes equal the hand layout, decoding
    them gives the same samples, and each channel's and line's values are read in place."""
    mask = sum(1 << (9 + c) for c in chans) | sum(1 << d for d in lines)
    adc = [[(97 * (i + 1) + 131 * c) % 1024 for c in chans] for i in range(3)]
    dio = [sum(((i + d) % 2) << d for d in lines) for i in range(3)]
    s = xbee.IoSamples(mask=mask, dio=tuple(dio), adc=tuple(tuple(r) for r in adc))
    raw = _hand_bytes(mask, dio, adc)
    assert s.to_bytes() == raw
    back = xbee.IoSamples.from_bytes(raw)
    assert back == s
    assert back.adc_channels == list(chans)
    assert back.has_dio == bool(lines)
    for j, c in enumerate(chans):
        assert back.analog(c) == [row[j] for row in adc]
    for d in lines:
        assert back.line(d) == [(w >> d) & 1 for w in dio]
    if not lines:
        assert back.dio == (0, 0, 0)          # no DIO word on the wire: reads as 0


def test_unsampled_channels_and_lines_are_key_errors():
    s = xbee.IoSamples(mask=(1 << 9) | 0b110, dio=(0b100,), adc=((700,),))
    for ch in (1, 5):
        with pytest.raises(KeyError, match=f"ADC{ch} is not in the channel mask"):
            s.analog(ch)
    for d in (0, 3, 8, 9, 10):
        with pytest.raises(KeyError, match=f"DIO{d} is not in the channel mask"):
            s.line(d)


def test_accepted_ranges_at_their_exact_ends():
    top = (1 << 15) - 1                       # every DIO line and ADC channel
    xbee.IoSamples(mask=top, dio=(0x1FF,), adc=((0, 1, 2, 3, 4, 1023),))
    xbee.IoSamples(mask=0, dio=(0,), adc=((),))
    with pytest.raises(ValueError, match="uses a bit above ADC5"):
        xbee.IoSamples(mask=1 << 15, dio=(0,), adc=((),))
    with pytest.raises(ValueError, match="uses a bit above ADC5"):
        xbee.IoSamples(mask=-1, dio=(0,), adc=((),))
    a0 = 1 << 9
    for v in (0, 1023):
        xbee.IoSamples(mask=a0, dio=(0,), adc=((v,),))
    for v in (-1, 1024):
        with pytest.raises(ValueError, match=r"IoSamples.adc\[0\]: 1 values in 0..1023"):
            xbee.IoSamples(mask=a0, dio=(0,), adc=((v,),))
    with pytest.raises(ValueError, match=r"IoSamples.adc\[1\]"):
        xbee.IoSamples(mask=a0, dio=(0, 0), adc=((5,), (5, 6)))
    for w in (0, 0x1FF):
        xbee.IoSamples(mask=1, dio=(w,), adc=((),))
    for w in (-1, 0x200):
        with pytest.raises(ValueError, match=r"IoSamples.dio\[0\]: .* is not a 9-bit DIO word"):
            xbee.IoSamples(mask=1, dio=(w,), adc=((),))
    xbee.IoSamples(mask=a0, dio=(0,) * 255, adc=((1,),) * 255)
    for n in (0, 256):
        with pytest.raises(ValueError, match="1..255 samples with one DIO word each"):
            xbee.IoSamples(mask=a0, dio=(0,) * n, adc=((1,),) * n)
    with pytest.raises(ValueError, match="2 ADC rows and 1 DIO words"):
        xbee.IoSamples(mask=a0, dio=(0,), adc=((1,), (2,)))


def test_malformed_sample_data_names_the_problem():
    for raw in (b"", b"\x01", b"\x01\x02"):
        with pytest.raises(ValueError, match=f"{len(raw)} bytes, the count and mask need 3"):
            xbee.IoSamples.from_bytes(raw)
    xbee.IoSamples.from_bytes(bytes([1, 0, 1, 0, 0]))      # 3 + 1 x 2 bytes: one DIO word
    with pytest.raises(ValueError, match="count 0, mask 0x0201"):
        xbee.IoSamples.from_bytes(bytes([0, 2, 1]))
    with pytest.raises(ValueError, match="count 1, mask 0x8000"):
        xbee.IoSamples.from_bytes(bytes([1, 0x80, 0, 0, 0]))
    good = _hand_bytes((1 << 9) | (1 << 10) | 0b110, [0, 0], [[1, 2], [3, 4]])  # 2 samples of 6 bytes
    assert len(good) == 15
    for cut in (good[:-1], good + b"\x00"):
        with pytest.raises(ValueError, match=rf"{len(cut)} bytes, 2 samples of 6 need 15"):
            xbee.IoSamples.from_bytes(cut)


def test_io_frame_headers_and_types():
    """0x82: src64 (8 bytes), rssi, options, data; 0x83: src16 (2 bytes), rssi, options, data -
    the XBee S1 layout, written out here; the frames are immutable."""
    data = _hand_bytes(1 << 9, [0], [[512]])
    f64 = xbee.RxIo64(src64=0x0013A20040A1B2C3, rssi=0x28, options=0x02, data=data)
    assert f64.to_bytes() == bytes([0x82]) + (0x0013A20040A1B2C3).to_bytes(8, "big") + b"\x28\x02" + data
    f16 = xbee.RxIo16(src16=0x1234, rssi=0x30, options=0x04, data=data)
    assert f16.to_bytes() == b"\x83\x12\x34\x30\x04" + data
    assert (xbee.RX_IO64, xbee.RX_IO16) == (0x82, 0x83)
    assert xbee.parse_frame(f64.to_bytes()) == f64 and xbee.parse_frame(f16.to_bytes()) == f16
    for obj, field in ((f64, "rssi"), (f16, "src16"), (xbee.IoSamples.from_bytes(data), "mask")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, 0)
