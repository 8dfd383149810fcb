"""host.table's table-set codec against independent references: a set image laid out by hand
with struct from wire.json's table_set text, and the C firmware's fw_table_validate (through
libcrane_fw.so) on valid sets and on sets broken in every field, at random (hypothesis)."""
from __future__ import annotations

import struct
import zlib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.firmware import Firmware
from host import table as tb
from host import wire

E = wire.ERRORS
ONE = 32768
# Offsets of the set header, by hand: the 28-byte table header, then u8 u8 and seven u16.
_HDR = struct.Struct("<IHHIHHHHIHHBBHHHHHHH")
FIELDS = ("magic", "layout_version", "num_tables", "sample_period_us", "qualify_ticks", "deadband_q15",
          "link_timeout_ticks", "flags", "sequence", "adc_centre_lsb", "adc_span_lsb", "rope_source", "robust_index",
          "hysteresis_mm", "rope_adc_4ma_lsb", "rope_adc_20ma_lsb", "rope_4ma_mm", "rope_20ma_mm", "rope_stale_ticks",
          "reserved")


def hand_set(tables, bps, **f) -> bytes:
    v = dict(magic=int.from_bytes(b"TSET", "little"), layout_version=1, num_tables=len(tables),
             sample_period_us=5000, qualify_ticks=0, deadband_q15=0, link_timeout_ticks=20, flags=0, sequence=1,
             adc_centre_lsb=0, adc_span_lsb=0, rope_source=2, robust_index=0, hysteresis_mm=0, rope_adc_4ma_lsb=0,
             rope_adc_20ma_lsb=0, rope_4ma_mm=0, rope_20ma_mm=0, rope_stale_ticks=10, reserved=0)
    v.update(f)
    body = _HDR.pack(*(v[k] for k in FIELDS)) + struct.pack(f"<{len(bps)}H", *bps)
    for d, g in tables:
        body += struct.pack("<H", len(d)) + b"".join(struct.pack("<HH", a, b) for a, b in zip(d, g))
    return body + struct.pack("<I", zlib.crc32(body))


def test_header_size_and_encoding_match_the_hand_layout():
    assert _HDR.size == tb.SET_HEADER_SIZE == 44
    tables = [([0, 7], [10000, 22768]), ([0, 3, 9], [1, 2, 32765])]
    assert tb.encode_set(tables, [2500], rope_source="COMMAND", rope_stale_ticks=10, qualify_ticks=0,
                         link_timeout_ticks=20) == hand_set(tables, [2500])
    assert tb.set_size([2, 3]) == len(hand_set(tables, [2500]))


def test_decode_round_trip_and_a_single_table_is_a_set_of_one():
    tables = [([0, 7], [10000, 22768]), ([0], [ONE]), ([0, 3, 9], [1, 2, 32765])]
    img = hand_set(tables, [2500, 4000], robust_index=1, hysteresis_mm=300)
    d = tb.decode_set(img)
    assert d["breakpoints_mm"] == [2500, 4000] and d["robust_index"] == 1 and d["hysteresis_mm"] == 300
    assert [(t["delays_ticks"], t["gains_q15"]) for t in d["tables"]] == [(list(a), list(b)) for a, b in tables]
    assert d["crc32"] == zlib.crc32(img[:-4])
    one = tb.decode_set(tb.encode_table([0, 4], [16384, 16384], qualify_ticks=0))
    assert one["num_tables"] == 1 and one["rope_source"] == tb.ROPE_SOURCES["NONE"]
    assert one["tables"] == [{"delays_ticks": [0, 4], "gains_q15": [16384, 16384]}]
    with pytest.raises(tb.TableError, match="BAD_CRC"):
        tb.decode_set(img[:-1] + bytes([img[-1] ^ 1]))


def test_codec_refuses_inconsistent_arguments():
    with pytest.raises(ValueError, match="breakpoints_mm has 0 entries for 2 tables"):
        tb.encode_set([([0], [ONE]), ([0], [ONE])], [])
    with pytest.raises(ValueError, match="rope_source"):
        tb.encode_set([([0], [ONE])], rope_source="LASER")
    with pytest.raises(ValueError, match="robust_index = 256"):
        tb.encode_set([([0], [ONE])], robust_index=256)


@st.composite
def sets(draw):
    n = draw(st.integers(1, 5))
    tables = []
    for _ in range(n):
        k = draw(st.integers(1, 4))
        d = [0] + sorted(draw(st.sets(st.integers(1, 900), min_size=k - 1, max_size=k - 1)))
        cuts = sorted(draw(st.lists(st.integers(0, ONE), min_size=k - 1, max_size=k - 1)))
        tables.append((d, [b - a for a, b in zip([0] + cuts, cuts + [ONE])]))
    bps = [700 * (i + 1) for i in range(n - 1)]
    src = draw(st.sampled_from(["NONE", "ADC", "COMMAND", "RADIO"] if n == 1 else ["ADC", "COMMAND", "RADIO"]))
    f = dict(rope_source=src, robust_index=draw(st.integers(0, n - 1)), qualify_ticks=0, link_timeout_ticks=20,
             hysteresis_mm=0 if src == "NONE" else draw(st.integers(0, 349)))
    if src == "ADC":
        f.update(rope_adc_4ma_lsb=745, rope_adc_20ma_lsb=3724, rope_4ma_mm=500, rope_20ma_mm=9000)
    elif src in ("COMMAND", "RADIO"):
        f.update(rope_stale_ticks=draw(st.integers(1, 200)))
    return tables, bps, f


_SIZES = [struct.calcsize("<" + c) for c in _HDR.format.lstrip("<")]
_OFFSETS = [sum(_SIZES[:i]) for i in range(len(_SIZES))]


@pytest.fixture(scope="module")
def fwlib():
    from hil.firmware import load_library
    return load_library()


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(s=sets(), data=st.data())
def test_python_and_c_validators_agree_on_valid_and_broken_sets(fwlib, s, data):
    tables, bps, f = s
    img = tb.encode_set(tables, bps, **f)
    fw = Firmware(lib=fwlib)
    assert tb.validate_table(img, 5000) == fw.validate(img) == E["OK"]
    # one change: a header field (re-sealed or not), a breakpoint, a tap, a length, or a byte
    kind = data.draw(st.sampled_from(["field", "breakpoint", "tap", "truncate", "extend", "byte"]))
    b = bytearray(img)
    if kind == "field":
        i = data.draw(st.integers(0, len(FIELDS) - 1))
        off, size = _OFFSETS[i], _SIZES[i]
        b[off:off + size] = data.draw(st.integers(0, (1 << (8 * size)) - 1)).to_bytes(size, "little")
    elif kind == "breakpoint" and bps:
        i = data.draw(st.integers(0, len(bps) - 1))
        struct.pack_into("<H", b, 44 + 2 * i, data.draw(st.integers(0, 0xFFFF)))
    elif kind == "tap":
        pos = 44 + 2 * len(bps) + 2 + 4 * data.draw(st.integers(0, len(tables[0][0]) - 1))
        struct.pack_into("<H", b, pos + 2 * data.draw(st.integers(0, 1)), data.draw(st.integers(0, 0xFFFF)))
    elif kind == "truncate":
        del b[data.draw(st.integers(0, len(b) - 1)):]
    elif kind == "extend":
        b += bytes(data.draw(st.integers(1, 8)))
    else:
        i = data.draw(st.integers(0, len(b) - 1))
        b[i] ^= data.draw(st.integers(1, 255))
    if kind in ("field", "breakpoint", "tap") and data.draw(st.booleans()) and len(b) >= 4:
        b[-4:] = struct.pack("<I", zlib.crc32(bytes(b[:-4])))           # re-sealed: past the CRC check
    got = tb.validate_table(bytes(b), 5000)
    assert got == fw.validate(bytes(b)), (kind, wire.error_name(got))


def test_device_rope_length_against_the_native_board():
    """host.device.Device.rope_length: refused by a single table (WRONG_ROPE_SOURCE, as a
    DeviceRejected), a bad length refused before any I/O; with a COMMAND set in force the length
    reaches STATUS and selects the table."""
    import time

    from host.device import Device, DeviceRejected
    from host.emulated import start_native
    board = start_native()
    try:
        with Device(board.port) as dev:
            with pytest.raises(ValueError, match="length_mm must be 0..65535"):
                dev.rope_length(70000)
            with pytest.raises(DeviceRejected) as e:
                dev.rope_length(1000)
            assert (e.value.command, e.value.name) == ("ROPE_LENGTH", "WRONG_ROPE_SOURCE")
            info, seq = dev.info(), dev.status()["active_sequence"] + 1
            img = tb.encode_set([([0], [ONE]), ([0, 20], [ONE // 2, ONE // 2])], [3000], rope_source="COMMAND",
                                rope_stale_ticks=200, qualify_ticks=0, link_timeout_ticks=20,
                                sample_period_us=info["tick_us"], sequence=seq)
            assert len(img) <= info["table_max_bytes"]
            dev.write_table(img)
            dev.commit(len(img), tb.table_crc(img))
            deadline = time.monotonic() + 5.0
            st_ = dev.status()
            while (st_["pending"] or st_["active_sequence"] != seq) and time.monotonic() < deadline:
                st_ = dev.status()
            assert st_["active_sequence"] == seq and st_["rope_fault"] == 1      # no rope length yet
            while st_["rope_mm"] != 3500 and time.monotonic() < deadline:
                dev.rope_length(3500)                                           # refreshed: never stale
                st_ = dev.status()
            assert (st_["rope_mm"], st_["table_index"], st_["rope_fault"]) == (3500, 1, 0)
            assert st_["rope_faults"] >= 1
    finally:
        board.close()


def test_encode_set_defaults_and_decode_set_checks_by_default():
    """encode_set's set fields default to 0 (no hysteresis, no source calibration, robust table
    0); decode_set checks the image unless told not to: a broken CRC is a TableError naming
    BAD_CRC, and with check=False the fields still decode."""
    from host import table as tb

    image = tb.encode_set([([0], [32768]), ([0, 10], [16384, 16384])], [2000], rope_source="COMMAND",
                          rope_stale_ticks=50)
    d = tb.decode_set(image)
    assert (d["hysteresis_mm"], d["robust_index"], d["rope_adc_4ma_lsb"], d["rope_4ma_mm"]) == (0, 0, 0, 0)
    bad = bytearray(image)
    bad[-1] ^= 0xFF
    with pytest.raises(tb.TableError, match="BAD_CRC|CRC"):
        tb.decode_set(bytes(bad))
    assert tb.decode_set(bytes(bad), check=False)["breakpoints_mm"] == [2000]
