"""Differential fuzz of the board's I/O-sample decoding (hypothesis): random I/O sample frames,
valid and broken (channel masks with and without the joystick's lines, counts 0..20, 11-bit
values, cut or padded data, other sources, broadcast options), fed to the native board; each is
accepted or dropped, and its input computed, exactly as an independent reading of the rules of
wire.json ``radio.io_sample`` written here says."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.firmware import Firmware
from host import adc_joystick as aj
from host import wire, xbee

IO = wire.SPEC["radio"]["io_sample"]
SRC = 0x0013A20040A1B201
CAL = (480, 333)
NEED = (1 << (9 + IO["adc_channel"])) | (1 << IO["enable_dio"]) | (1 << IO["stop_dio"])


@pytest.fixture(scope="module")
def fw():
    f = Firmware(api_mode=2)
    f.load_table(delays_ticks=[0], gains_q15=[32768], qualify_ticks=0, adc_centre_lsb=CAL[0],
                 adc_span_lsb=CAL[1])
    f.pair(SRC, session=None)
    return f


@st.composite
def io_frames(draw):
    shaped = draw(st.integers(0, 3)) > 0           # 3 in 4: a frame of the joystick's shape
    if shaped:
        mask = NEED | draw(st.integers(0, 0x7FFF)) & draw(st.sampled_from([0, 0x7E00, 0x7FFF]))
        count = draw(st.integers(1, 4))
    else:
        mask = draw(st.integers(0, 0xFFFF))
        count = draw(st.integers(0, 20))
    nadc = bin((mask >> 9) & 0x3F).count("1")
    dio = bool(mask & 0x1FF)
    samples = []
    for _ in range(count):
        word = draw(st.integers(0, 0x1FF)) if dio else None
        vals = [draw(st.integers(0, 1023) if shaped and draw(st.integers(0, 9)) else st.integers(0, 2047))
                for _ in range(nadc)]
        samples.append((word, vals))
    body = bytearray([count]) + mask.to_bytes(2, "big")
    for word, vals in samples:
        if word is not None:
            body += word.to_bytes(2, "big")
        for v in vals:
            body += v.to_bytes(2, "big")
    cut = draw(st.sampled_from([0] * 8 + [-1, 1]))
    body = body[:len(body) + cut] if cut < 0 else body + bytes(cut)
    src = draw(st.sampled_from([SRC, SRC, SRC, SRC ^ 0x100]))
    options = draw(st.sampled_from([0, 0, 0, xbee.RX_OPT_ADDRESS_BROADCAST, xbee.RX_OPT_PAN_BROADCAST]))
    return bytes(body[:xbee.MAX_RF_PAYLOAD]), src, options


def expected(body: bytes, src: int, options: int) -> tuple[str, int | None]:
    """('dropped' | 'broadcast' | 'foreign' | 'accepted', the input when accepted)."""
    if len(body) < 3:
        return "dropped", None
    count, mask = body[0], int.from_bytes(body[1:3], "big")
    if not 1 <= count <= IO["max_samples"] or mask & 0x8000 or mask & NEED != NEED:
        return "dropped", None
    chans = [c for c in range(6) if mask >> (9 + c) & 1]
    size = 2 + 2 * len(chans)                      # NEED has DIO lines: the DIO word is there
    if len(body) != 3 + count * size:
        return "dropped", None
    words, a0 = [], []
    for i in range(count):
        s = body[3 + i * size:3 + (i + 1) * size]
        words.append(int.from_bytes(s[:2], "big"))
        vals = [int.from_bytes(s[2 + 2 * j:4 + 2 * j], "big") for j in range(len(chans))]
        if any(v > IO["adc_max_lsb"] for v in vals):
            return "dropped", None
        a0.append(vals[chans.index(IO["adc_channel"])])
    if options & (xbee.RX_OPT_ADDRESS_BROADCAST | xbee.RX_OPT_PAN_BROADCAST):
        return "broadcast", None
    if src != SRC:
        return "foreign", None
    enable = all((w >> IO["enable_dio"] & 1) == IO["enable_active_level"] for w in words)
    stop = any((w >> IO["stop_dio"] & 1) == IO["stop_active_level"] for w in words)
    return "accepted", int(aj.adc_to_q15(a0[-1], *CAL)) if enable and not stop else 0


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(io_frames())
def test_io_frames_are_decoded_as_the_rules_say(fw, frame):
    body, src, options = frame
    before = fw.counters
    fw.radio_bytes(xbee.encode_frame(xbee.RxIo64(src, 0x28, options, body).to_bytes(), 2))
    fw.tick()
    after = fw.counters
    what, value = expected(body, src, options)
    delta = {k: after[k] - before[k] for k in ("radio_dropped", "radio_broadcast", "radio_foreign",
                                                "radio_samples")}
    want = {"radio_dropped": int(what == "dropped"), "radio_broadcast": int(what == "broadcast"),
            "radio_foreign": int(what == "foreign"), "radio_samples": int(what == "accepted")}
    assert delta == want, (body.hex(), what)
    if what == "accepted":
        assert fw.input == value
    assert fw.input != np.iinfo(np.int16).min
