"""host.wire and host.table against published check values and against the C core (shared library)."""
from __future__ import annotations

import copy
import ctypes
import json
import struct
import subprocess
import sys
import zlib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.firmware import REPO_ROOT, Firmware
from host import table as tb
from host import wire

GEN = REPO_ROOT / "firmware" / "tools" / "gen_wire.py"
SPEC = REPO_ROOT / "firmware" / "spec" / "wire.json"
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def test_crc_check_values(fwlib):
    data = b"123456789"
    assert wire.crc16(data) == 0x29B1          # CRC-16/CCITT-FALSE catalogue check value
    assert wire.crc32(data) == 0xCBF43926      # CRC-32 catalogue check value
    buf = (ctypes.c_uint8 * 9).from_buffer_copy(data)
    assert fwlib.fw_crc16(buf, 9) == 0x29B1
    assert fwlib.fw_crc32(buf, 9) == 0xCBF43926


@SETTINGS
@given(st.binary(max_size=300))
def test_crc_matches_c_and_zlib(fwlib, data):
    buf = (ctypes.c_uint8 * max(1, len(data))).from_buffer_copy(data or b"\0")
    assert fwlib.fw_crc32(buf, len(data)) == zlib.crc32(data) == wire.crc32(data)
    assert fwlib.fw_crc16(buf, len(data)) == wire.crc16(data)


def test_magic_is_taps():
    assert struct.pack("<I", tb.MAGIC) == b"TAPS"


def test_frame_round_trip_and_errors():
    f = wire.encode_frame(5, 9, b"\x01\x02")
    assert wire.decode_frame(f) == wire.Frame(5, 9, b"\x01\x02")
    with pytest.raises(wire.WireError, match="CRC16"):
        wire.decode_frame(f[:-1] + bytes([f[-1] ^ 1]))
    with pytest.raises(ValueError, match="payload"):
        wire.encode_frame(1, 0, bytes(wire.MAX_LEN - 1))
    with pytest.raises(ValueError, match="seq"):
        wire.encode_frame(1, 256)
    name, fields = wire.decode_request(wire.decode_frame(wire.encode_request("JOYSTICK", 3, value=-5)))
    assert (name, fields) == ("JOYSTICK", {"value": -5, "more_values": b""})
    with pytest.raises(ValueError, match="'value'"):
        wire.encode_request("JOYSTICK", 1, value=40000)
    with pytest.raises(ValueError, match="missing"):
        wire.encode_request("COMMIT", 1, length=3)


def test_joystick_payload():
    """Version 2: magic 0x4A, version 2, session u16, seq u16, flags (bit 0 ENABLE, bit 1 STOP),
    axes 1, value i16, check = XOR of bytes 1..9 (the numbers pinned here, not read from the spec)."""
    p = wire.encode_joystick(0x1234, -2, session=0x0A0B)
    assert len(p) == 11 == wire.SPEC["radio"]["joystick_payload_size"]
    assert p[0] == 0x4A and p[1] == 2 and p[2:4] == b"\x0b\x0a" and p[4:6] == b"\x34\x12"
    assert p[6] == 0x01 and p[7] == 1 and p[8:10] == b"\xfe\xff"
    chk = 0
    for b in p[1:10]:
        chk ^= b
    assert p[10] == chk
    assert wire.JOY_FLAGS == {"ENABLE": 1, "STOP": 2}
    assert wire.decode_joystick(p) == (0x1234, -2)
    s = wire.decode_joystick_sample(wire.encode_joystick(7, 5, flags=wire.JOY_FLAGS["STOP"]))
    assert (s.seq, s.value_q15, s.enabled, s.stop, s.session) == (7, 5, False, True, 1)
    assert wire.decode_joystick(wire.encode_joystick(70000, 1))[0] == 70000 & 0xFFFF
    with pytest.raises(wire.WireError, match="check"):
        wire.decode_joystick(p[:10] + bytes([p[10] ^ 1]))
    v1 = bytes([0x4A, 0x34, 0x12, 0xFE, 0xFF, 0x34 ^ 0x12 ^ 0xFE ^ 0xFF])
    with pytest.raises(wire.WireError, match="bytes"):
        wire.decode_joystick(v1)
    bad = bytearray(p)
    bad[1] = 1
    bad[10] = 0
    for i in range(1, 10):
        bad[10] ^= bad[i]
    with pytest.raises(wire.WireError, match="version"):
        wire.decode_joystick(bytes(bad))
    with pytest.raises(ValueError, match="value_q15"):
        wire.encode_joystick(0, -32768)
    with pytest.raises(ValueError, match="flags"):
        wire.encode_joystick(0, 0, flags=4)


frames = st.builds(lambda c, s, p: wire.encode_frame(c, s, p), st.sampled_from([1, 2, 3, 4, 5, 6, 7, 0x33]),
                   st.integers(0, 255),
                   st.binary(max_size=40))  # not RESET_COUNTERS (8): it would zero the drop count
noise = st.binary(max_size=12)


@SETTINGS
@given(st.lists(st.one_of(frames, noise, frames.map(lambda f: f[:-2]), frames.map(lambda f: f[:3])), max_size=30))
def test_parser_matches_firmware(fwlib, pieces):
    """Python FrameParser and the C framing agree on frames and drops for any byte stream."""
    stream = b"".join(pieces)
    parser = wire.FrameParser()
    got = parser.feed(stream)
    fw = Firmware()
    n = 0
    out = b""
    for i in range(0, len(stream), 200):  # within the 512-byte RX ring between polls
        fw.serial_bytes(stream[i:i + 200])
        while True:
            k = fw.poll()
            out += fw.tx_take(1 << 16)
            n += k
            if k == 0:
                break
    replies = wire.FrameParser().feed(out)
    assert n == len(got) == len(replies)
    assert [r.seq for r in replies] == [g.seq for g in got]
    assert [r.cmd & 0x7F for r in replies] == [g.cmd for g in got]
    assert fw.counters["serial_dropped"] == parser.dropped


def _valid_table(draw_delays, draw_gains, q):
    return tb.encode_table(draw_delays, draw_gains, qualify_ticks=q, sequence=1)


@st.composite
def tables(draw):
    n = draw(st.integers(1, 8))
    steps = draw(st.lists(st.integers(1, 60), min_size=n - 1, max_size=n - 1))
    delays = [0]
    for s in steps:
        delays.append(delays[-1] + s)
    cuts = sorted(draw(st.lists(st.integers(0, 32768), min_size=n - 1, max_size=n - 1)))
    edges = [0] + cuts + [32768]
    gains = [b - a for a, b in zip(edges, edges[1:])]
    q = draw(st.integers(0, 300))
    timeout = draw(st.integers(0, min(q - 1, 200) if q > 0 else 200))  # valid: <= 1 s and < q
    return tb.encode_table(delays, gains, qualify_ticks=q, deadband_q15=draw(st.integers(0, 1000)),
                           link_timeout_ticks=timeout, sequence=draw(st.integers(0, 2**32 - 1)),
                           flags=draw(st.sampled_from([0, 1, 2, 3])))


@SETTINGS
@given(tables(), st.integers(0, 200), st.integers(0, 255), st.booleans(), st.sampled_from([5000, 5000, 1000]))
def test_validate_matches_c(fwlib, table, pos, xor, reseal, tick_us):
    """validate_table == fw_table_validate on valid tables and on single-byte corruptions of them."""
    fw = Firmware()
    assert tb.validate_table(table, 5000) == 0 == fw.validate(table)
    bad = bytearray(table)
    if pos < len(bad):
        bad[pos] ^= xor
    if reseal:
        bad[-4:] = struct.pack("<I", zlib.crc32(bytes(bad[:-4])))
    fw_tick = Firmware(tick_us=tick_us)
    assert tb.validate_table(bytes(bad), tick_us) == fw_tick.validate(bytes(bad))
    for cut in (0, 3, 23, len(bad) - 1):
        assert tb.validate_table(bytes(bad[:cut]), tick_us) == fw_tick.validate(bytes(bad[:cut]))


def test_validation_codes_by_name():
    ok = tb.encode_table([0, 10, 30], [8000, 8000, 16768], qualify_ticks=30, sequence=2)
    e = wire.ERRORS
    assert tb.validate_table(ok, 5000) == e["OK"]
    assert tb.validate_table(ok, 1000) == e["BAD_PERIOD"]
    assert tb.validate_table(tb.encode_table([0, 10], [1, 2]), 5000) == e["BAD_GAIN_SUM"]
    assert tb.validate_table(tb.encode_table([0, 0], [1, 32767]), 5000) == e["BAD_DELAYS"]
    assert tb.validate_table(tb.encode_table([1], [32768]), 5000) == e["BAD_DELAYS"]
    assert tb.validate_table(tb.encode_table([0, 1024], [1, 32767], qualify_ticks=0), 5000) == e["DELAY_TOO_LONG"]
    assert tb.validate_table(tb.encode_table([0, 1023], [1, 32767], qualify_ticks=5000), 5000) == e["OK"]
    assert tb.validate_table(tb.encode_table(list(range(33)), [32768] + [0] * 32), 5000) == e["TOO_MANY_TAPS"]
    for f in (1, 2, 3):
        assert tb.validate_table(tb.encode_table([0], [32768], flags=f), 5000) == e["OK"]
    assert tb.validate_table(tb.encode_table([0], [32768], flags=4), 5000) == e["BAD_FLAGS"]
    # link timeout: <= 1 s (200 ticks of 5 ms, 1000 of 1 ms) and below a nonzero qualify time
    lt = e["BAD_LINK_TIMEOUT"]
    assert tb.validate_table(tb.encode_table([0], [32768], qualify_ticks=0, link_timeout_ticks=200), 5000) == 0
    assert tb.validate_table(tb.encode_table([0], [32768], qualify_ticks=0, link_timeout_ticks=201), 5000) == lt
    assert tb.validate_table(tb.encode_table([0], [32768], qualify_ticks=0, link_timeout_ticks=65535), 5000) == lt
    assert tb.validate_table(tb.encode_table([0], [32768], sample_period_us=1000, qualify_ticks=0,
                                             link_timeout_ticks=1000), 1000) == 0
    assert tb.validate_table(tb.encode_table([0], [32768], qualify_ticks=40, link_timeout_ticks=40), 5000) == lt
    assert tb.validate_table(tb.encode_table([0], [32768], qualify_ticks=41, link_timeout_ticks=40), 5000) == 0
    # encode_table's default qualify time keeps a short shaper valid: at least timeout + 1
    assert tb.decode_table(tb.encode_table([0, 3], [1, 32767]))["qualify_ticks"] == 21
    fw = Firmware()
    for t in (tb.encode_table([0], [32768], qualify_ticks=q, link_timeout_ticks=to) for q, to in
              ((0, 200), (0, 201), (40, 40), (41, 40), (5, 0))):
        assert fw.validate(t) == tb.validate_table(t, 5000)
    assert tb.validate_table(ok[:-1], 5000) == e["BAD_LENGTH"]
    assert tb.validate_table(ok[:-1] + bytes([ok[-1] ^ 1]), 5000) == e["BAD_CRC"]
    d = tb.decode_table(ok)
    assert d["delays_ticks"] == [0, 10, 30] and d["gains_q15"] == [8000, 8000, 16768] and d["sequence"] == 2
    with pytest.raises(tb.TableError, match="BAD_CRC"):
        tb.decode_table(ok[:-1] + bytes([ok[-1] ^ 1]))


def test_encode_table_from_quantized_like_object():
    class Q:
        delays_ticks = [0, 7]
        gains_q = [16384, 16384]
        sample_time_s = 0.005
        q_bits = 15

    t = tb.encode_table(Q(), 7, 100, 20, 9)
    d = tb.decode_table(t)
    assert (d["qualify_ticks"], d["deadband_q15"], d["link_timeout_ticks"], d["sequence"]) == (7, 100, 20, 9)
    assert d["sample_period_us"] == 5000
    assert tb.decode_table(tb.encode_table([0, 40], [1, 32767]))["qualify_ticks"] == 40  # default: duration
    with pytest.raises(ValueError, match="gains_q15"):
        tb.encode_table([0, 1], [1])
    with pytest.raises(ValueError, match="qualify_ticks"):
        tb.encode_table([0], [32768], qualify_ticks=-1)


def test_protocol_md_is_generated():
    r = subprocess.run([sys.executable, str(GEN), "--markdown", str(SPEC), "-"], capture_output=True, text=True,
                       check=True)
    assert (REPO_ROOT / "docs" / "protocol.md").read_text() == r.stdout, \
        "docs/protocol.md is stale: run firmware/tools/gen_wire.py --markdown firmware/spec/wire.json docs/protocol.md"


def test_generator_rejects_inconsistent_spec(tmp_path):
    spec = json.loads(SPEC.read_text())
    sys.path.insert(0, str(GEN.parent))
    try:
        import gen_wire
    finally:
        sys.path.pop(0)
    gen_wire.check_spec(spec)
    bad = copy.deepcopy(spec)
    bad["table"]["header_size"] += 1
    with pytest.raises(ValueError, match="header_size"):
        gen_wire.check_spec(bad)
    bad = copy.deepcopy(spec)
    bad["table"]["magic"] = 1396785492  # 'TAAS'
    with pytest.raises(ValueError, match="magic"):
        gen_wire.check_spec(bad)
    bad = copy.deepcopy(spec)
    bad["serial"]["commands"][1]["code"] = bad["serial"]["commands"][0]["code"]
    with pytest.raises(ValueError, match="unique"):
        gen_wire.check_spec(bad)
    header = gen_wire.generate_header(spec)
    # every header and tap field offset equals the one computed from the spec's own types
    off = 0
    for f in spec["table"]["header"]:
        assert f"#define WIRE_TABLE_HDR_OFF_{f['name'].upper()} {off}u" in header
        off += {"u8": 1, "u16": 2, "u32": 4, "i16": 2}[f["type"]]


def test_docstring_examples(fwlib):
    import doctest

    import hil.firmware
    import host.table
    import host.wire

    for mod in (host.wire, host.table, hil.firmware):
        res = doctest.testmod(mod)
        assert res.attempted > 0 and res.failed == 0, mod.__name__


def test_telemetry_stream_through_wrapper(fwlib):
    fw = Firmware()
    fw.load_table(delays_ticks=[0], gains_q15=[32768], qualify_ticks=0)  # the built-in one does not drive
    t0 = fw.ticks
    assert fw.request("TELEMETRY", enable=1, decimation=2)[1]["status"] == 0
    fw.tick_many([3000] * 10)
    assert fw.request("STATUS")[1]["tick"] == t0 + 10
    assert [t["tick"] for t in fw.telemetry] == [t0 + 1, t0 + 3, t0 + 5, t0 + 7, t0 + 9]
    assert all(t["input"] == 3000 and t["output"] == 3000 for t in fw.telemetry)
