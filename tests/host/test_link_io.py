"""The paper's joystick on the remote XBee's ADC: the link emulator's sampling remote (IR, IT,
10-bit quantization, ADC noise, enable/stop DIO lines), checked against digi-xbee's own I/O
sample API (Digi's RX64/RX16 I/O packet classes and IOSample parse the frames we emit), the
XBee AES model (EE, KY), and the frames driving the native board through its accept path
(pairing, broadcasts) with the board's conversion checked against host.adc_joystick.

All times are the emulator's own (discrete events): no wall clock.
"""
from __future__ import annotations

import numpy as np
import pytest
from digi.xbee.io import IOLine, IOValue
from digi.xbee.models.mode import OperatingMode
from digi.xbee.packets.factory import build_frame
from digi.xbee.packets.raw import RX16IOPacket, RX64IOPacket

from hil.firmware import Firmware
from host import adc_joystick as aj
from host import xbee
from host.link.pair import XBeePair

KEY = bytes(range(16))
OTHER_KEY = bytes(range(1, 17))


def sampling_pair(*, it: int = 1, ir_ms: int = 5, api_mode: int = 2, my16: int | None = None,
                  broadcast: bool = False) -> XBeePair:
    """Module a is the joystick remote: D0 = ADC, D1/D2 digital inputs, IR/IT, sending to b."""
    p = XBeePair(api_mode=api_mode)
    for name, v in (("D0", 2), ("D1", 3), ("D2", 3), ("IT", it)):
        p.set_param("a", name, v)
    if broadcast:
        p.set_param("a", "DH", 0)
        p.set_param("a", "DL", xbee.BROADCAST16)
    else:
        p.set_param("a", "DH", p.b.params["SH"])
        p.set_param("a", "DL", p.b.params["SL"])
    if my16 is not None:
        p.set_param("a", "MY", my16)
    p.set_param("a", "IR", ir_ms)
    return p


def frames_at_b(p: XBeePair, t_end_s: float, step_s: float = 0.001) -> list[tuple[float, bytes]]:
    """(time read, frame data) of every frame module b put on its serial line in the next
    t_end_s seconds of the emulator's time."""
    parser = xbee.FrameParser(api_mode=p.b.api_mode)
    out = []
    t0 = p.now_s
    for t in t0 + np.arange(step_s, t_end_s + 1e-12, step_s):
        for fd in parser.feed(p.read("b", float(t))):
            out.append((float(t), fd))
        p.read("a", float(t))
    return out


def digi_packet(fd: bytes):
    """digi-xbee's own decoding of one frame (frame data re-wrapped in API mode 1)."""
    return build_frame(bytearray(xbee.encode_frame(fd, 1)), OperatingMode.API_MODE)


# ------------------------------------------------------------------ decoding vs digi-xbee


@pytest.mark.parametrize("api_mode, my16", [(2, None), (1, None), (2, 0x1234)])
def test_single_sample_frames_decode_as_digi_xbee_does(api_mode, my16):
    p = sampling_pair(api_mode=api_mode, my16=my16)
    levels = lambda t: (int(t * 1000) // 7 % 2) << 1 | (int(t * 1000) // 11 % 2) << 2  # noqa: E731
    p.set_pins("a", lambda t: ([0.05 + 0.9 * t / 0.2], levels(t)), noise_lsb=0.0)
    got = frames_at_b(p, 0.2)
    assert len(got) == 40 - 1  # one packet per 5 ms sample; the last still on the air at 0.2 s
    for _, fd in got:
        ours = xbee.parse_frame(fd)
        pk = digi_packet(fd)
        samples = xbee.IoSamples.from_bytes(ours.data)
        if my16 is None:
            assert isinstance(ours, xbee.RxIo64) and isinstance(pk, RX64IOPacket)
            assert pk.x64bit_source_addr.address == p.a.addr64.to_bytes(8, "big")
        else:
            assert isinstance(ours, xbee.RxIo16) and isinstance(pk, RX16IOPacket)
            assert pk.x16bit_source_addr.address == my16.to_bytes(2, "big")
        io = pk.io_sample
        assert io.get_analog_value(IOLine.DIO0_AD0) == samples.analog(0)[0]
        for line, n in ((IOLine.DIO1_AD1, 1), (IOLine.DIO2_AD2, 2)):
            assert io.get_digital_value(line) == (IOValue.HIGH if samples.line(n)[0] else IOValue.LOW)
        assert {line.index for line in io.digital_values} == {1, 2}
        assert [line.index for line in io.analog_values] == [0]


def test_several_samples_per_frame_each_match_digi_xbee():
    """IT = 3: digi-xbee's IOSample reads the first sample of a packet; each sample cut out into
    a one-sample packet of its own decodes to our value, and they come IR apart."""
    p = sampling_pair(it=3, ir_ms=10)
    p.set_pins("a", lambda t: ([t], 0b010), noise_lsb=0.0)
    got = frames_at_b(p, 0.5)
    assert len(got) >= 15
    for _, fd in got:
        f = xbee.parse_frame(fd)
        s = xbee.IoSamples.from_bytes(f.data)
        assert len(s.adc) == 3
        for k in range(3):
            one = xbee.IoSamples(mask=s.mask, dio=(s.dio[k],), adc=(s.adc[k],))
            pk = digi_packet(xbee.RxIo64(f.src64, f.rssi, f.options, one.to_bytes()).to_bytes())
            assert pk.io_sample.get_analog_value(IOLine.DIO0_AD0) == s.analog(0)[k]
        a0 = np.array(s.analog(0))
        assert np.all(np.abs(np.diff(a0) - 10.23) <= 1)  # 10 ms of a stick moving 1 VREF/s


# ------------------------------------------------------------------ the sampling remote's model


def test_sample_rate_and_packets_follow_ir_and_it():
    p = sampling_pair(it=4, ir_ms=5)
    p.set_pins("a", lambda t: ([0.5], 0), noise_lsb=0.0)
    frames_at_b(p, 1.0025)
    c = p.counters()["a"]
    assert c["io_samples"] == 200           # every 5 ms over 1 s
    assert c["io_packets"] == 50            # one per 4 samples
    p.set_param("a", "IR", 0)               # sampling off
    frames_at_b(p, 0.2)
    assert p.counters()["a"]["io_samples"] == 200


def test_quantization_and_adc_noise():
    p = sampling_pair(it=10, ir_ms=1)
    frac = 500.3 / 1023
    p.set_pins("a", lambda t: ([frac], 0), noise_lsb=2.0, seed=5)
    vals = np.concatenate([xbee.IoSamples.from_bytes(xbee.parse_frame(fd).data).analog(0)
                           for _, fd in frames_at_b(p, 4.0)])
    assert vals.size >= 3900 and np.all(vals == np.rint(vals))
    assert abs(vals.mean() - 500.3) < 0.15
    # rms of Gaussian noise of 2 LSB after rounding: sqrt(4 + 1/12) = 2.02 LSB
    assert abs(vals.std() - np.sqrt(4 + 1 / 12)) < 0.1
    q = sampling_pair()
    q.set_pins("a", lambda t: ([frac], 0))
    clean = {xbee.IoSamples.from_bytes(xbee.parse_frame(fd).data).analog(0)[0] for _, fd in frames_at_b(q, 0.1)}
    assert clean == {500}
    q.set_pins("a", lambda t: ([1.7], 0))   # above VREF: the ADC saturates at 1023
    assert {xbee.IoSamples.from_bytes(xbee.parse_frame(fd).data).analog(0)[0]
            for _, fd in frames_at_b(q, 0.1)[2:]} == {1023}


def test_pin_modes_refused_where_the_module_has_none():
    p = XBeePair()
    for name, value in (("D6", 2), ("D8", 2), ("D0", 1), ("D0", 6), ("IT", 0)):
        with pytest.raises(ValueError):
            p.set_param("a", name, value)
    with pytest.raises(ValueError, match="noise_lsb"):
        p.set_pins("a", lambda t: ([0.5], 0), noise_lsb=-1.0)


# ------------------------------------------------------------------ AES (EE, KY)


def _data_frames(p: XBeePair, t_end_s: float) -> list[bytes]:
    p.write("a", xbee.encode_frame(xbee.Tx64(0, p.b.addr64, 0, b"hello").to_bytes(), p.a.api_mode), 0.0)
    return [fd for _, fd in frames_at_b(p, t_end_s)]


@pytest.mark.parametrize("ee_a, ky_a, ee_b, ky_b, delivered", [
    (0, None, 0, None, True),        # both plain
    (1, KEY, 1, KEY, True),          # matching keys
    (0, None, 1, KEY, False),        # a keyless node
    (1, KEY, 0, None, False),        # ciphertext to a node without encryption
    (1, KEY, 1, OTHER_KEY, False),   # another key
])
def test_aes_keys_decide_delivery(ee_a, ky_a, ee_b, ky_b, delivered):
    p = sampling_pair(ir_ms=5)
    for side, ee, ky in (("a", ee_a, ky_a), ("b", ee_b, ky_b)):
        p.set_param(side, "EE", ee)
        if ky is not None:
            p.set_param(side, "KY", ky)
    p.set_pins("a", lambda t: ([0.5], 0))
    frames = _data_frames(p, 0.1)
    io = [f for f in frames if f[0] == xbee.RX_IO64]
    data = [f for f in frames if f[0] == xbee.RX64]
    if delivered:
        assert len(io) >= 18 and len(data) == 1 and p.counters()["b"]["aes_dropped"] == 0
    else:
        assert io == [] and data == []
        c = p.counters()
        # every packet sent was heard and refused (once per try); while a refused packet's
        # retries hold the radio, the remote drops the next ones (io_busy_dropped)
        assert c["b"]["aes_dropped"] >= c["a"]["io_packets"] >= 3
        assert c["a"]["io_packets"] + c["a"]["io_busy_dropped"] >= 19


def test_the_key_is_write_only():
    p = XBeePair()
    assert p.a.at(b"KY", KEY)[0] == xbee.AT_OK
    status, value, _ = p.a.at(b"KY")
    assert (status, value) == (xbee.AT_OK, b"")
    assert p.a.at(b"KY", bytes(17))[0] == xbee.AT_INVALID_PARAMETER


# ------------------------------------------------------------------ into the native board

CAL = aj.AdcCalibration(centre_lsb=505, span_lsb=420)


def _board(p: XBeePair, *, pair_with: int | None = None, deadband_q15: int = 0) -> Firmware:
    fw = Firmware(api_mode=p.b.api_mode)
    fw.load_table(delays_ticks=[0], gains_q15=[32768], qualify_ticks=0, deadband_q15=deadband_q15,
                  adc_centre_lsb=CAL.centre_lsb, adc_span_lsb=CAL.span_lsb)
    fw.pair(p.a.addr64 if pair_with is None else pair_with)
    return fw


def _drive(p: XBeePair, fw: Firmware, t_end_s: float) -> list[tuple[int, int, int]]:
    """Every frame module b delivers in the next ``t_end_s`` s, fed to the board, one board tick
    after each; per frame: (A0 reading as digi-xbee decodes it, 1 if its enable/stop lines say
    drive, the board's input after the tick)."""
    out = []
    for _, fd in frames_at_b(p, t_end_s):
        fw.radio_bytes(xbee.encode_frame(fd, p.b.api_mode))
        fw.tick()
        io = digi_packet(fd).io_sample
        enable = io.get_digital_value(IOLine.DIO1_AD1) == IOValue.LOW
        stop = io.get_digital_value(IOLine.DIO2_AD2) == IOValue.HIGH
        out.append((io.get_analog_value(IOLine.DIO0_AD0), int(enable and not stop), fw.input))
    return out


def test_the_board_converts_every_sample_by_the_written_rule():
    p = sampling_pair(ir_ms=5)
    p.set_pins("a", lambda t: ([0.02 + 0.96 * (t % 0.5) / 0.5], aj.dio_word(True, False)), noise_lsb=0.7)
    fw = _board(p)
    rows = _drive(p, fw, 1.0)
    assert len(rows) >= 190
    raw = np.array([r[0] for r in rows])
    board = np.array([r[2] for r in rows])
    assert raw.min() < CAL.centre_lsb - CAL.span_lsb and raw.max() > CAL.centre_lsb + CAL.span_lsb
    np.testing.assert_array_equal(board, aj.adc_to_q15(raw, CAL.centre_lsb, CAL.span_lsb))
    assert board.max() == 32767 and board.min() == -32767


def test_enable_and_stop_lines_reach_the_board():
    p = sampling_pair(ir_ms=5)
    # 0.2 s each: held, released (no enable), held with STOP pressed, held again
    phase = lambda t: int(t / 0.2) % 4  # noqa: E731
    p.set_pins("a", lambda t: ([0.9], aj.dio_word(phase(t) != 1, phase(t) == 2)))
    fw = _board(p)
    rows = _drive(p, fw, 0.8)
    drive = aj.adc_to_q15(round(0.9 * 1023), CAL.centre_lsb, CAL.span_lsb)
    for _, ok, inp in rows:
        assert inp == (int(drive) if ok else 0)
    assert {ok for _, ok, _ in rows} == {0, 1}


def test_a_wrong_source_and_a_broadcast_move_nothing():
    p = sampling_pair(ir_ms=5)
    p.set_pins("a", lambda t: ([0.95], aj.dio_word(True, False)))
    fw = _board(p, pair_with=p.a.addr64 ^ 1)      # paired with another remote
    rows = _drive(p, fw, 0.5)
    assert len(rows) >= 90 and all(inp == 0 for _, _, inp in rows)
    assert fw.output == 0
    assert fw.counters["radio_foreign"] >= 90
    q = sampling_pair(ir_ms=5, broadcast=True)    # the right remote, sent to broadcast
    q.set_pins("a", lambda t: ([0.95], aj.dio_word(True, False)))
    fw = _board(q)
    rows = _drive(q, fw, 0.5)
    assert len(rows) >= 90 and all(inp == 0 for _, _, inp in rows)
    assert fw.counters["radio_broadcast"] >= 90


def test_a_keyless_node_delivers_nothing_to_the_board():
    p = sampling_pair(ir_ms=5)
    p.set_param("b", "EE", 1)
    p.set_param("b", "KY", KEY)                   # the board's module encrypts; the remote has no key
    p.set_pins("a", lambda t: ([0.95], aj.dio_word(True, False)))
    fw = _board(p)
    before = fw.counters
    assert _drive(p, fw, 0.5) == []
    after = fw.counters
    assert after["radio_samples"] == before["radio_samples"] and fw.output == 0
    p.set_param("a", "EE", 1)
    p.set_param("a", "KY", KEY)                   # the key given: it drives
    rows = _drive(p, fw, 0.5)
    assert rows and rows[-1][2] == int(aj.adc_to_q15(round(0.95 * 1023), CAL.centre_lsb, CAL.span_lsb))


def test_calibration_from_the_emulated_stick():
    """The calibration steps of docs/real-board.md on the emulated remote: readings at rest and
    held at both ends give a centre and span with which both ends reach full speed and rest
    stays inside a deadband of 4 noise sigmas."""
    readings = {}
    for name, frac in (("rest", 0.493), ("low", 0.061), ("high", 0.915)):
        p = sampling_pair(it=10, ir_ms=1)
        p.set_pins("a", lambda t, f=frac: ([f], 0), noise_lsb=1.0, seed=len(name))
        readings[name] = np.concatenate([xbee.IoSamples.from_bytes(xbee.parse_frame(fd).data).analog(0)
                                         for _, fd in frames_at_b(p, 0.5)])
    cal = aj.calibrate(readings["rest"], readings["low"], readings["high"])
    assert abs(cal.centre_lsb - 0.493 * 1023) <= 1
    assert aj.adc_to_q15(readings["low"], cal.centre_lsb, cal.span_lsb).max() == -32767
    assert aj.adc_to_q15(readings["high"], cal.centre_lsb, cal.span_lsb).min() == 32767
    rest_q15 = np.abs(aj.adc_to_q15(readings["rest"], cal.centre_lsb, cal.span_lsb).astype(int))
    assert rest_q15.max() < 4 * 1.0 * 32767 / cal.span_lsb + 32767 / cal.span_lsb
    with pytest.raises(ValueError, match="ADC calibration"):
        aj.calibrate([512] * 10, [500] * 10, [530] * 10)   # hardly any travel


def test_adc_reference_matches_the_firmware_rule_exhaustively():
    """host.adc_joystick.adc_to_q15 against an independent exact computation (fractions)."""
    from fractions import Fraction

    for centre, span in ((512, 400), (511, 511), (300, 64), (600, 333)):
        raw = np.arange(0, 1024)
        got = aj.adc_to_q15(raw, centre, span)
        for r, g in zip(raw.tolist(), got.tolist()):
            x = Fraction((r - centre) * 32767, span)
            mag = int(abs(x) + Fraction(1, 2))  # halves away from zero
            assert g == max(-32767, min(32767, mag if x >= 0 else -mag))


def test_a_third_node_needs_the_key_too():
    """pair's rogue transmitter (XBeePair.air_frame) under AES: in the clear it delivers nothing
    to an encrypting module; with another key nothing; with the stolen key it is delivered (what
    AES cannot stop)."""
    rogue = 0x0013A20040BADBAD
    for key, delivered in ((None, False), (OTHER_KEY, False), (KEY, True)):
        p = XBeePair(api_mode=2)
        p.set_param("b", "EE", 1)
        p.set_param("b", "KY", KEY)
        p.air_frame("b", rogue, b"forged", 0.01, key=key)
        got = [xbee.parse_frame(fd) for _, fd in frames_at_b(p, 0.1)]
        assert (len(got) == 1 and got[0].src64 == rogue) if delivered else got == []
        assert p.counters()["b"]["aes_dropped"] == (0 if delivered else 1)
    p = XBeePair(api_mode=2)                  # no encryption anywhere: the clear frame arrives
    p.air_frame("b", rogue, b"forged", 0.01)
    assert len(frames_at_b(p, 0.1)) == 1
    with pytest.raises(ValueError, match="16-byte"):
        p.air_frame("b", rogue, b"x", 0.2, key=b"short")
