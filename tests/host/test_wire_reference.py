"""host.wire against frames built by hand from the rules of wire.json's text (SYNC 0x7E, LEN = bytes
from CMD to the end of PAYLOAD, CRC-16/CCITT-FALSE little-endian over LEN..PAYLOAD), a bitwise
CRC-16 written here (a second method), field sizes counted by hand from the spec's types, and the
stated limits and error messages of the codec."""
from __future__ import annotations

import struct

import pytest

from host import wire


def _crc16_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE bit by bit: poly 0x1021, init 0xFFFF, MSB first, no final xor."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def _frame(cmd: int, seq: int, payload: bytes = b"") -> bytes:
    """SYNC, LEN, CMD, SEQ, PAYLOAD, CRC16 (LE) over LEN..PAYLOAD: wire.json's serial._doc."""
    body = bytes([len(payload) + 2, cmd, seq]) + payload
    return b"\x7e" + body + struct.pack("<H", _crc16_bitwise(body))


def test_crc16_against_a_bitwise_reference():
    for data in (b"", b"\x00", b"123456789", bytes(range(256)), b"\xff" * 7):
        assert wire.crc16(data) == _crc16_bitwise(data)
    assert _crc16_bitwise(b"123456789") == 0x29B1  # the catalogue's check value


def test_framing_constants_follow_the_spec_text():
    assert (wire.SYNC, wire.MAX_LEN, wire.REPLY_BIT, wire.ASYNC_BIT) == (0x7E, 250, 0x80, 0x40)
    assert (wire.FRAME_HEADER_SIZE, wire.MIN_LEN, wire.FRAME_OVERHEAD) == (4, 2, 4)
    assert wire.field_offsets(wire.SPEC["serial"]["frame"]["header"]) == {"sync": 0, "len": 1, "cmd": 2, "seq": 3}


@pytest.mark.parametrize("cmd, seq, payload", [(5, 7, b""), (0xFF, 0, b"\x7e\x7d"), (0, 0xFF, bytes(range(248)))])
def test_frames_match_hand_built_bytes(cmd, seq, payload):
    raw = _frame(cmd, seq, payload)
    assert wire.encode_frame(cmd, seq, payload) == raw
    assert wire.decode_frame(raw) == wire.Frame(cmd, seq, payload)
    p = wire.FrameParser()
    assert p.feed(raw) == [wire.Frame(cmd, seq, payload)]
    assert (p.frames, p.dropped, p.skipped, p.pending) == (1, 0, 0, 0)


def test_encode_frame_limits_and_messages():
    with pytest.raises(ValueError, match="cmd 256 outside 0..255"):
        wire.encode_frame(256, 0)
    with pytest.raises(ValueError, match="cmd -1 outside 0..255"):
        wire.encode_frame(-1, 0)
    with pytest.raises(ValueError, match="seq -1 outside 0..255"):
        wire.encode_frame(0, -1)
    with pytest.raises(ValueError, match="seq 256 outside 0..255"):
        wire.encode_frame(0, 256)
    assert len(wire.encode_frame(1, 1, bytes(248))) == 254  # LEN 250 = max_len
    with pytest.raises(ValueError, match="payload of 249 bytes exceeds max_len 250 - 2"):
        wire.encode_frame(1, 1, bytes(249))


def test_decode_frame_names_each_problem():
    good = _frame(5, 7)
    assert wire.decode_frame(good) == wire.Frame(5, 7, b"")  # 6 bytes: the shortest frame
    with pytest.raises(wire.WireError, match="frame of 5 bytes is shorter than the minimum 6"):
        wire.decode_frame(good[:5])
    with pytest.raises(wire.WireError, match="frame starts with 0x7f, not SYNC 0x7e"):
        wire.decode_frame(b"\x7f" + good[1:])
    for ln in (1, 251):
        body = bytes([ln, 5, 7])
        with pytest.raises(wire.WireError, match=f"LEN {ln} outside 2..250"):
            wire.decode_frame(b"\x7e" + body + bytes(ln - 2 if ln > 2 else 0) + b"\x00\x00")
    body = bytes([3, 5, 7])  # LEN 3 but no payload byte
    with pytest.raises(wire.WireError, match="frame is 6 bytes, LEN 3 says 7"):
        wire.decode_frame(b"\x7e" + body + b"\x00\x00")
    with pytest.raises(wire.WireError, match="frame is 7 bytes, LEN 2 says 6"):
        wire.decode_frame(good + b"\x00")
    crc = _crc16_bitwise(good[1:4])
    with pytest.raises(wire.WireError, match=f"CRC16 {crc ^ 0x0100:#06x} != computed {crc:#06x}"):
        wire.decode_frame(good[:-1] + bytes([good[-1] ^ 0x01]))
    # LEN 250, the largest frame
    big = _frame(9, 9, bytes(248))
    assert wire.decode_frame(big).payload == bytes(248)


def test_parser_len_limits_are_inclusive():
    for payload in (b"", bytes(248)):
        p = wire.FrameParser()
        assert [f.payload for f in p.feed(_frame(1, 2, payload))] == [payload]
    # LEN 1 and LEN 251 are bad: the frame is dropped, its SYNC only, and the rest skipped
    for ln in (1, 251):
        p = wire.FrameParser()
        assert p.feed(bytes([0x7E, ln]) + _frame(3, 4)) == [wire.Frame(3, 4, b"")]
        assert (p.dropped, p.skipped, p.frames) == (1, 1, 1)


def test_parser_bad_crc_drops_only_the_sync_then_skips_to_the_next():
    bad = bytearray(_frame(1, 2, b"abc"))
    bad[-1] ^= 0x01
    assert 0x7E not in bad[1:]
    p = wire.FrameParser()
    assert p.feed(bytes(bad) + _frame(3, 4)) == [wire.Frame(3, 4, b"")]
    assert (p.dropped, p.skipped, p.frames) == (1, len(bad) - 1, 1)
    # a bad frame whose LEN byte is a SYNC: LEN 0x7E is valid, so the frame is read to its CRC
    # and the frame after its SYNC starts at byte 1 only if that CRC is bad
    p = wire.FrameParser()
    inner = _frame(6, 6, bytes(0x7E - 4 - 2))  # 0x7E - 2 bytes long
    outer = b"\x7e" + inner + bytes(0x7E + 4 - 1 - len(inner))
    assert len(outer) == 0x7E + 4 and _crc16_bitwise(outer[1:-2]) != struct.unpack("<H", outer[-2:])[0]
    assert p.feed(outer) == [wire.Frame(6, 6, bytes(0x7E - 6))]
    assert (p.dropped, p.frames) == (1, 1)


def test_parser_noise_is_skipped_not_dropped():
    p = wire.FrameParser()
    assert p.feed(b"\x01\x02\x03") == [] and (p.skipped, p.pending) == (3, 0)
    assert p.feed(b"\x04" + _frame(1, 1) + b"\x05\x7e") == [wire.Frame(1, 1, b"")]
    assert (p.skipped, p.dropped, p.frames, p.pending) == (5, 0, 1, 1)


# ---------------------------------------------------------------- fields


STATUS_REPLY_SIZE = 1 + 1 + 4 * 7 + 1 + 1 + 4 + 1 + 2 + 2 + 4 + 4 * 4 + 2 + 1 + 1 + 4 + 1 + 4  # wire.json STATUS reply types, counted (+ board_fault u8, clock_faults u32)


def test_field_sizes_counted_by_hand():
    c = wire.SPEC["serial"]["commands"]
    by = {x["name"]: x for x in c}
    assert wire.field_size(by["STATUS"]["reply"]) == STATUS_REPLY_SIZE == 74
    assert wire.field_size(by["INFO"]["reply"]) == 6 + 2 + 2 + 4 + 2 + 1 + 1 + 1 + 2 + 1
    assert wire.field_size(by["READ_TABLE"]["reply"]) == 3  # the data tail is not counted
    assert wire.field_offsets(by["READ_TABLE"]["reply"]) == {"status": 0, "offset": 1, "data": 3}
    assert wire.field_size([]) == 0


def test_pack_and_unpack_by_hand():
    fields = [{"name": "a", "type": "u8"}, {"name": "b", "type": "i16"}, {"name": "c", "type": "u32"},
              {"name": "d", "type": "i8"}, {"name": "e", "type": "u16"}, {"name": "f", "type": "i32"}]
    vals = {"a": 255, "b": -2, "c": 0x01020304, "d": -128, "e": 0xBEEF, "f": -(2**31)}
    raw = b"\xff" + b"\xfe\xff" + b"\x04\x03\x02\x01" + b"\x80" + b"\xef\xbe" + b"\x00\x00\x00\x80"
    assert wire.pack_fields(fields, vals) == raw
    assert wire.unpack_fields(fields, raw) == vals
    assert wire.unpack_fields([], b"") == {}
    with pytest.raises(wire.WireError, match="payload is 1 bytes, expected 0$"):
        wire.unpack_fields([], b"\x00")
    with pytest.raises(wire.WireError, match="payload is 15 bytes, expected 14$"):
        wire.unpack_fields(fields, raw + b"\x00")
    with pytest.raises(wire.WireError, match="payload is 13 bytes, expected 14$"):
        wire.unpack_fields(fields, raw[:-1])


def test_variable_tails_pack_and_unpack():
    tail_b = [{"name": "n", "type": "u8"}, {"name": "data", "type": "bytes"}]
    assert wire.pack_fields(tail_b, {"n": 1, "data": b"xyz"}) == b"\x01xyz"
    assert wire.unpack_fields(tail_b, b"\x01xyz") == {"n": 1, "data": b"xyz"}
    assert wire.unpack_fields(tail_b, b"\x01") == {"n": 1, "data": b""}
    with pytest.raises(wire.WireError, match="payload is 0 bytes, expected 1 or more"):
        wire.unpack_fields(tail_b, b"")
    tail_s = [{"name": "n", "type": "u16"}, {"name": "name", "type": "str"}]
    assert wire.pack_fields(tail_s, {"n": 2, "name": "AB"}) == b"\x02\x00AB"
    assert wire.unpack_fields(tail_s, b"\x02\x00AB") == {"n": 2, "name": "AB"}
    assert wire.unpack_fields(tail_s, b"\x02\x00A\xff") == {"n": 2, "name": "A\ufffd"}
    assert wire.field_offsets(tail_s) == {"n": 0, "name": 2}


def test_pack_fields_errors_name_the_field():
    f = [{"name": "value", "type": "i16"}]
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['x'\]; expected \['value'\]"):
        wire.pack_fields(f, {"value": 1, "x": 2})
    with pytest.raises(ValueError, match="field 'value' missing"):
        wire.pack_fields(f, {})
    with pytest.raises(ValueError, match="field 'value' = 32768 does not fit i16"):
        wire.pack_fields(f, {"value": 32768})
    assert wire.pack_fields(f, {"value": -32768}) == b"\x00\x80"


# ---------------------------------------------------------------- requests and replies


def test_requests_by_hand():
    assert wire.encode_request("STATUS", 7) == _frame(5, 7)
    assert wire.encode_request("STATUS") == _frame(5, 0)  # SEQ defaults to 0
    assert wire.encode_request("JOYSTICK", 3, value=-2) == _frame(7, 3, b"\xfe\xff")
    assert wire.encode_request("COMMIT", 1, length=32, crc32=0x11223344) == _frame(4, 1, b"\x20\x00\x44\x33\x22\x11")
    assert wire.decode_request(wire.Frame(2, 0, b"\x01\x10\x00\x20")) == (
        "READ_TABLE", {"which": 1, "offset": 16, "length": 32})
    with pytest.raises(wire.WireError, match="unknown command code 0x63"):
        wire.decode_request(wire.Frame(0x63, 0, b""))
    with pytest.raises(ValueError, match=r"command 'NOPE' not in wire.json; known: \['COMMIT', "):
        wire.encode_request("NOPE")
    with pytest.raises(ValueError, match="command 'NOPE' not in wire.json"):
        wire.encode_reply("NOPE", 0)


def test_replies_by_hand():
    assert wire.encode_reply("JOYSTICK", 3, status=0) == _frame(0x87, 3, b"\x00")
    assert wire.decode_reply(wire.Frame(0x87, 3, b"\x00")) == ("JOYSTICK", {"status": 0})
    assert wire.decode_reply(wire.Frame(0x84, 1, b"\x00\x01\x05\x00\x00\x00")) == (
        "COMMIT", {"status": 0, "slot": 1, "sequence": 5})
    # a refusal may carry the status byte alone
    assert wire.decode_reply(wire.Frame(0x84, 1, b"\x10")) == ("COMMIT", {"status": 16})
    # ... or the whole reply, which is then decoded whole
    assert wire.decode_reply(wire.Frame(0x84, 1, b"\x10\x00\x05\x00\x00\x00")) == (
        "COMMIT", {"status": 16, "slot": 0, "sequence": 5})
    # an OK status byte alone is not a whole reply where the reply has more fields
    with pytest.raises(wire.WireError, match="payload is 1 bytes, expected 6"):
        wire.decode_reply(wire.Frame(0x84, 1, b"\x00"))
    # every command's reply comes back under its own name
    for name, code in wire.COMMANDS.items():
        assert wire.decode_reply(wire.Frame(code | 0x80, 0, b"\x0e"))[0] == name


def test_reply_decoding_errors_and_unknown_codes():
    assert wire.decode_reply(wire.Frame(0xE3, 0, b"\x0e")) == ("UNKNOWN", {"status": 14})
    with pytest.raises(wire.WireError, match="unknown reply code 0xe3"):
        wire.decode_reply(wire.Frame(0xE3, 0, b"\x0e\x00"))
    with pytest.raises(wire.WireError, match="unknown reply code 0xe3"):
        wire.decode_reply(wire.Frame(0xE3, 0, b""))
    with pytest.raises(wire.WireError, match="frame cmd 0x05 is not a reply"):
        wire.decode_reply(wire.Frame(0x05, 0, b"\x00"))
    # async: TELEMETRY_SAMPLE 0x50 = tick u32, state u8, input i16, output i16, table_index u8, rope_fault u8,
    # then per further axis state u8, input i16, output i16
    assert wire.decode_reply(wire.Frame(0x50, 0, b"\x0a\x00\x00\x00\x01\xff\x7f\x00\x80\x03\x02")) == (
        "TELEMETRY_SAMPLE", {"tick": 10, "state": 1, "input": 32767, "output": -32768, "table_index": 3,
                             "rope_fault": 2, "more_axes": b""})
    name, t = wire.decode_reply(wire.Frame(0x50, 0, b"\x0a\x00\x00\x00\x01\xff\x7f\x00\x80\x03\x02"
                                                     b"\x02\x10\x00\xf0\xff" b"\x00\x00\x00\x00\x00"))
    assert wire.telemetry_axes(t) == [(1, 32767, -32768), (2, 16, -16), (0, 0, 0)]
    with pytest.raises(wire.WireError, match="not a whole number of 5-byte axes"):
        wire.telemetry_axes(dict(t, more_axes=b"\x00\x00"))
    with pytest.raises(wire.WireError, match="unknown async code 0x41"):
        wire.decode_reply(wire.Frame(0x41, 0, b""))


def test_error_names():
    assert wire.error_name(8) == "BAD_CRC" and wire.error_name(0) == "OK"
    assert wire.error_name(99) == "UNKNOWN_99"


# ---------------------------------------------------------------- boards


def test_board_facts_by_hand():
    lpc, mps2, native = (wire.BOARD_FACTS[n] for n in ("LPC1768", "MPS2_AN385", "NATIVE"))
    # 96 MHz x 5 ms = 480 000 cycles; 25 MHz x 5 ms = 125 000 cycles; NATIVE has no clock
    assert lpc.cycles_per_tick == 480_000 and type(lpc.cycles_per_tick) is int
    assert mps2.cycles_per_tick == 125_000
    assert native.cycles_per_tick is None and native.clock_hz is None
    assert lpc.tick_s == pytest.approx(0.005) and lpc.tick_us == 5000
    assert (native.value, lpc.value, mps2.value) == (0, 1, 2)
    odd = wire.BoardFacts("X", 9, 3, 1_000_003)  # 1 000 003 Hz x 3 us = 3.000009 cycles: floor 3
    assert odd.cycles_per_tick == 3 and odd.tick_s == pytest.approx(3e-6)


# ---------------------------------------------------------------- joystick payload


def _xor(bs) -> int:
    x = 0
    for v in bs:
        x ^= v
    return x


def test_joystick_payload_by_hand():
    # magic 0x4A, version 2, session u16 LE, seq u16 LE, flags, axes 1, value i16 LE,
    # check = XOR of bytes 1..9
    p = wire.encode_joystick(0x0102, 0x0304, session=0x0506)
    body = [0x4A, 0x02, 0x06, 0x05, 0x02, 0x01, 0x01, 0x01, 0x04, 0x03]
    chk = 0
    for b in body[1:]:
        chk ^= b
    assert p == bytes(body + [chk])
    assert wire.decode_joystick(p) == (0x0102, 0x0304)
    assert wire.decode_joystick_sample(p).session == 0x0506
    assert wire.encode_joystick(0x1FFFF, -1)[4:6] == b"\xff\xff"
    assert wire.encode_joystick(0, 0, session=0x1FFFF)[2:4] == b"\xff\xff"
    assert wire.decode_joystick_sample(p).flags == 1  # default: ENABLE
    stop = wire.encode_joystick(7, 0, wire.JOY_FLAGS["STOP"])
    assert stop[6] == 0x02 and wire.decode_joystick_sample(stop).flags == 2
    for v in (32767, -32767):
        assert wire.decode_joystick(wire.encode_joystick(5, v)) == (5, v)
    for v in (32768, -32768):
        with pytest.raises(ValueError, match=f"value_q15 {v} outside -32767..32767"):
            wire.encode_joystick(0, v)
    with pytest.raises(ValueError, match="joystick flags 0x04 outside the known bits 0x03"):
        wire.encode_joystick(0, 0, 4)


def test_joystick_decode_errors():
    p = wire.encode_joystick(9, 100)
    with pytest.raises(wire.WireError, match=r"joystick payload is 5 bytes, at least 11 \(version 2, one axis\)"):
        wire.decode_joystick(p[:5])
    with pytest.raises(wire.WireError, match="joystick payload is 12 bytes, version 2 with 1 axes is 11"):
        wire.decode_joystick(p + b"\x00")
    with pytest.raises(wire.WireError, match="joystick magic 0x4b != 0x4a"):
        wire.decode_joystick(b"\x4b" + p[1:])
    with pytest.raises(wire.WireError, match=f"joystick check {p[10] ^ 1:#04x} != computed {p[10]:#04x}"):
        wire.decode_joystick(p[:10] + bytes([p[10] ^ 1]))
    # -32768 with a correct check byte: out of range
    body = bytes([0x4A, 0x02, 0x01, 0x00, 0x01, 0x00, 0x01, 0x01, 0x00, 0x80])
    with pytest.raises(wire.WireError, match="joystick value -32768 outside -32767..32767"):
        wire.decode_joystick(body + bytes([0x02 ^ 0x01 ^ 0x01 ^ 0x01 ^ 0x01 ^ 0x80]))
    # the magic byte is outside the check: changing it alone does not change the check
    assert wire.encode_joystick(9, 100)[10] == 0x02 ^ 0x01 ^ 0x09 ^ 0x01 ^ 0x01 ^ 0x64

    def signed(body):  # a payload (magic .. value) with a correct check byte
        return bytes([0x4A] + body + [_xor(body)])

    # version, session 1, seq 9, flags, axes, value 100
    assert p == signed([0x02, 0x01, 0x00, 0x09, 0x00, 0x01, 0x01, 0x64, 0x00])
    with pytest.raises(wire.WireError, match="joystick payload version 1: only 2 and 3 drive"):
        wire.decode_joystick(signed([0x01, 0x01, 0x00, 0x09, 0x00, 0x01, 0x01, 0x64, 0x00]))
    with pytest.raises(wire.WireError, match="joystick flags 0x04 has unknown bits"):
        wire.decode_joystick(signed([0x02, 0x01, 0x00, 0x09, 0x00, 0x04, 0x01, 0x64, 0x00]))
    with pytest.raises(wire.WireError, match="joystick payload is 11 bytes, version 2 with 2 axes is 13"):
        wire.decode_joystick(signed([0x02, 0x01, 0x00, 0x09, 0x00, 0x01, 0x02, 0x64, 0x00]))
    for axes in (0, 9):
        with pytest.raises(wire.WireError, match=f"joystick axes {axes} outside 1..8"):
            wire.decode_joystick(signed([0x02, 0x01, 0x00, 0x09, 0x00, 0x01, axes, 0x64, 0x00]))
    # three axes: 100, -2 (0xFFFE), 0x1234, after the header; version 3 puts rope_mm 0x0BB8 after them
    three = signed([0x02, 0x01, 0x00, 0x09, 0x00, 0x01, 0x03, 0x64, 0x00, 0xFE, 0xFF, 0x34, 0x12])
    assert wire.encode_joystick(9, [100, -2, 0x1234]) == three
    assert wire.decode_joystick_sample(three).values == (100, -2, 0x1234)
    rope3 = signed([0x03, 0x01, 0x00, 0x09, 0x00, 0x01, 0x03, 0x64, 0x00, 0xFE, 0xFF, 0x34, 0x12, 0xB8, 0x0B])
    assert wire.encode_joystick(9, [100, -2, 0x1234], rope_mm=3000) == rope3
    s3 = wire.decode_joystick_sample(rope3)
    assert (s3.values, s3.rope_mm) == ((100, -2, 0x1234), 3000)
    with pytest.raises(wire.WireError, match="joystick value -32768"):
        wire.decode_joystick(signed([0x02, 0x01, 0x00, 0x09, 0x00, 0x01, 0x02, 0x64, 0x00, 0x00, 0x80]))
    with pytest.raises(ValueError, match="9 axis values: a sample carries 1..8"):
        wire.encode_joystick(0, [0] * 9)


def test_board_facts_are_immutable_values():
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        wire.BOARD_FACTS["LPC1768"].tick_us = 1  # type: ignore[misc]


def test_joystick_check_defaults_to_the_bytes_between_magic_and_check(tmp_path):
    """A spec without radio.joystick_check_bytes (CRANE_WIRE_JSON may name any spec) checks the
    bytes after the magic up to the check byte, as wire.json documents: here 1..9 of 11."""
    import json
    import os
    import subprocess
    import sys

    spec = json.loads(wire.SPEC_PATH.read_text())
    del spec["radio"]["joystick_check_bytes"]
    path = tmp_path / "wire.json"
    path.write_text(json.dumps(spec))
    code = "from host import wire; print(wire._JOY_CHECK, wire.encode_joystick(0x0102, 0x0304, flags=0).hex())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "CRANE_WIRE_JSON": str(path)}).stdout.split()
    chk = 0x02 ^ 0x01 ^ 0x02 ^ 0x01 ^ 0x01 ^ 0x04 ^ 0x03  # version, session 1, seq, flags 0, axes, value
    assert out == ["(1,", "10)", "4a02" + "0100" + "0201" + "0001" + "0403" + f"{chk:02x}"]


def test_joystick_sample_flag_properties():
    en, stop = wire.JOY_FLAGS["ENABLE"], wire.JOY_FLAGS["STOP"]
    for flags, enabled, stopped in ((0, False, False), (en, True, False), (stop, False, True), (en | stop, True, True)):
        s = wire.decode_joystick_sample(wire.encode_joystick(3, 100, flags))
        assert (s.enabled, s.stop) == (enabled, stopped), flags


def test_info_ranges_include_both_ends():
    """Each INFO field of wire.json info_ranges is accepted at both ends of its range and refused
    one past either end (a missing or non-integer field is out of range)."""
    ok = {name: lo for name, (lo, hi) in wire.INFO_RANGES.items()}
    assert wire.info_out_of_range(ok) == []
    assert wire.info_out_of_range({name: hi for name, (lo, hi) in wire.INFO_RANGES.items()}) == []
    for name, (lo, hi) in wire.INFO_RANGES.items():
        for bad in (lo - 1, hi + 1, None, float(lo)):
            info = dict(ok, **{name: bad})
            if bad is None:
                del info[name]
            assert wire.info_out_of_range(info) == [f"{name} {bad} ({lo}..{hi})"], (name, bad)


def test_joystick_sample_is_an_immutable_value():
    import dataclasses

    s = wire.decode_joystick_sample(wire.encode_joystick(3, 100))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.value_q15 = 0  # type: ignore[misc]
