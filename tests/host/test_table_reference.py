"""host.table against independent references: table images laid out by hand from wire.json's
table text (header fields little-endian, 4-byte taps, zlib's CRC-32 over every byte before it),
the C firmware's own fw_table_validate and protocol (through libcrane_fw.so), and the codec's
stated limits and error messages."""
from __future__ import annotations

import struct
import zlib

import pytest

from hil.firmware import Firmware
from host import table as tb
from host import wire

E = wire.ERRORS


def _image(delays, gains, *, magic=0x53504154, version=2, num_taps=None, period=5000, qualify=0, deadband=0,
           timeout=20, flags=0, sequence=1, centre=0, span=0, crc=None) -> bytes:
    """A table image by hand: the 28-byte header of wire.json's table section (layout 2), the taps,
    the CRC-32."""
    n = len(delays) if num_taps is None else num_taps
    body = struct.pack("<IHHIHHHHIHH", magic, version, n, period, qualify, deadband, timeout, flags, sequence,
                       centre, span)
    body += b"".join(struct.pack("<HH", d, g) for d, g in zip(delays, gains))
    return body + struct.pack("<I", zlib.crc32(body) if crc is None else crc)


def test_encode_table_matches_the_hand_layout():
    t = tb.encode_table([0, 7, 300], [1000, 2000, 29768], sample_period_us=5000, qualify_ticks=12,
                        deadband_q15=33, link_timeout_ticks=44, sequence=0xDEADBEEF)
    assert t == _image([0, 7, 300], [1000, 2000, 29768], qualify=12, deadband=33, timeout=44,
                       sequence=0xDEADBEEF)
    assert (tb.HEADER_SIZE, tb.TAP_SIZE, tb.CRC_SIZE, tb.GAIN_ONE_Q15) == (28, 4, 4, 32768)
    assert tb.table_size(3) == len(t) == 28 + 3 * 4 + 4
    assert tb.table_size(1) == 36
    t = tb.encode_table([0], [32768], adc_centre_lsb=510, adc_span_lsb=400)
    assert t == _image([0], [32768], qualify=0, centre=510, span=400)


def test_decode_table_reads_every_field():
    t = _image([0, 9], [5, 32763], period=1000, qualify=3, deadband=4, timeout=6, sequence=77)
    d = tb.decode_table(t)
    assert d == {"magic": 0x53504154, "layout_version": 2, "num_taps": 2, "sample_period_us": 1000,
                 "qualify_ticks": 3, "deadband_q15": 4, "link_timeout_ticks": 6, "flags": 0, "sequence": 77,
                 "adc_centre_lsb": 0, "adc_span_lsb": 0,
                 "delays_ticks": [0, 9], "gains_q15": [5, 32763], "crc32": zlib.crc32(t[:-4])}


def test_table_crc_is_the_crc_of_every_byte_before_it():
    t = _image([0], [32768])
    assert tb.table_crc(t) == zlib.crc32(t[:-4]) == struct.unpack("<I", t[-4:])[0]
    assert tb.table_crc(b"\x01\x02\x03\x04") == zlib.crc32(b"") == 0
    with pytest.raises(ValueError, match="table: 3 bytes is shorter than its CRC field"):
        tb.table_crc(b"abc")


# ---------------------------------------------------------------- encode_table's arguments


def test_defaults_of_encode_table():
    d = tb.decode_table(tb.encode_table([0, 40], [1, 32767]))
    assert (d["sample_period_us"], d["qualify_ticks"], d["deadband_q15"], d["sequence"], d["flags"]) == (
        5000, 40, 0, 1, 0)
    assert d["link_timeout_ticks"] == 100000 // 5000  # wire.json's 100 ms at the default 5 ms tick
    # the default link timeout is the spec's 100 ms rounded to ticks, at least one tick
    for period, ticks in ((60000, 2), (40000, 2), (30000, 3), (150000, 1), (300000, 1), (10**6, 1), (1000, 100)):
        assert tb.decode_table(tb.encode_table([0], [32768], sample_period_us=period))["link_timeout_ticks"] == ticks


def test_a_zero_period_without_a_link_timeout_is_a_value_error():
    """The default link timeout divides by the period: a zero period needs an explicit timeout
    (it was a ZeroDivisionError); the table itself can still be built, for the device to refuse."""
    with pytest.raises(ValueError, match="sample_period_us = 0 has no default link_timeout_ticks"):
        tb.encode_table([0], [32768], sample_period_us=0)
    t = tb.encode_table([0], [32768], sample_period_us=0, link_timeout_ticks=20)
    assert tb.validate_table(t, 5000) == E["BAD_PERIOD"]
    # a 1 us period gives a 100 000-tick default, out of the u16 field; -1 us is out of range itself
    with pytest.raises(ValueError, match="link_timeout_ticks = 100000 outside 0..65535"):
        tb.encode_table([0], [32768], sample_period_us=1)
    with pytest.raises(ValueError, match="sample_period_us = -1 outside 0..4294967295"):
        tb.encode_table([0], [32768], sample_period_us=-1)


class _Quantized:
    delays_ticks = [0, 7]
    gains_q = [16384, 16384]
    sample_time_s = 0.0049999999


def test_quantized_form():
    d = tb.decode_table(tb.encode_table(_Quantized()))  # no q_bits attribute: taken as Q15
    # the default qualify is the shaper's 7 ticks raised to the default link timeout + 1 (the
    # validator needs timeout < qualify): 20 + 1
    timeout = d["link_timeout_ticks"]
    assert timeout == 20
    assert (d["delays_ticks"], d["gains_q15"], d["sample_period_us"], d["qualify_ticks"]) == ([0, 7], [16384, 16384],
                                                                                              5000, timeout + 1)
    d = tb.decode_table(tb.encode_table(_Quantized(), 3, 4, 5, 6, sample_period_us=1000))
    assert (d["qualify_ticks"], d["deadband_q15"], d["link_timeout_ticks"], d["sequence"],
            d["sample_period_us"]) == (3, 4, 5, 6, 1000)
    d = tb.decode_table(tb.encode_table(_Quantized(), 3, deadband_q15=9, sequence=8))
    assert (d["qualify_ticks"], d["deadband_q15"], d["sequence"]) == (3, 9, 8)
    with pytest.raises(ValueError, match=r"too many positional arguments: at most \['qualify_ticks', "):
        tb.encode_table(_Quantized(), 1, 2, 3, 4, 5)
    q14 = _Quantized()
    q14.q_bits = 14
    with pytest.raises(ValueError, match="quantized.q_bits is 14; the table needs Q15 gains"):
        tb.encode_table(q14)


def test_quantized_sample_time_becomes_whole_microseconds():
    q = _Quantized()
    q.sample_time_s = 2.0  # 2 s = 2 000 000 us
    assert tb.decode_table(tb.encode_table(q, link_timeout_ticks=1))["sample_period_us"] == 2_000_000
    q.sample_time_s = 0.0010004  # 1000.4 us rounds to 1000
    assert tb.decode_table(tb.encode_table(q))["sample_period_us"] == 1000


def test_a_sequence_with_a_delays_attribute_is_still_a_sequence():
    """Only an object with both delays_ticks and gains_q is a quantized shaper."""
    class Delays(list):
        delays_ticks = [5]

    d = tb.decode_table(tb.encode_table(Delays([0, 2]), [1, 32767]))
    assert d["delays_ticks"] == [0, 2]


def test_positional_form_errors():
    with pytest.raises(ValueError, match="gains_q15 is the only positional argument after delays_ticks"):
        tb.encode_table([0], [32768], [1])
    with pytest.raises(ValueError, match="gains_q15 is the only positional argument after delays_ticks"):
        tb.encode_table([0], [32768], gains_q15=[32768])
    assert tb.encode_table([0], gains_q15=[32768]) == tb.encode_table([0], [32768])
    with pytest.raises(ValueError, match="gains_q15 missing"):
        tb.encode_table([0])
    with pytest.raises(ValueError, match="delays_ticks has 2 entries, gains_q15 has 1"):
        tb.encode_table([0, 1], [1])
    with pytest.raises(ValueError, match="delays_ticks must have 1..65535 taps, got 0"):
        tb.encode_table([], [])
    with pytest.raises(ValueError, match="delays_ticks must have 1..65535 taps, got 65536"):
        tb.encode_table([0] * 65536, [0] * 65536)


def test_the_largest_tap_count_encodes():
    t = tb.encode_table([0] * 0xFFFF, [0] * 0xFFFF, qualify_ticks=0)
    assert len(t) == tb.table_size(0xFFFF) and t[6:8] == b"\xff\xff"  # num_taps at offset 6


@pytest.mark.parametrize("name, hi", [("sample_period_us", 0xFFFFFFFF), ("qualify_ticks", 0xFFFF),
                                      ("deadband_q15", 0xFFFF), ("link_timeout_ticks", 0xFFFF),
                                      ("sequence", 0xFFFFFFFF), ("flags", 0xFFFF),
                                      ("adc_centre_lsb", 0xFFFF), ("adc_span_lsb", 0xFFFF)])
def test_header_fields_at_their_limits(name, hi):
    rest = {} if name == "link_timeout_ticks" else {"link_timeout_ticks": 20}
    t = tb.encode_table([0], [32768], **rest, **{name: hi})
    assert tb.decode_table(t)[name] == hi
    assert tb.decode_table(tb.encode_table([0], [32768], **rest, **{name: 0}))[name] == 0
    for bad in (hi + 1, -1):
        with pytest.raises(ValueError, match=f"{name} = {bad} outside 0..{hi}"):
            tb.encode_table([0], [32768], **rest, **{name: bad})


def test_tap_fields_at_their_limits():
    d = tb.decode_table(tb.encode_table([0, 0xFFFF], [0xFFFF, 0], qualify_ticks=0))
    assert (d["delays_ticks"], d["gains_q15"]) == ([0, 0xFFFF], [0xFFFF, 0])
    with pytest.raises(ValueError, match=r"delays_ticks\[1\] = 65536 outside 0..65535"):
        tb.encode_table([0, 0x10000], [1, 2], qualify_ticks=0)
    with pytest.raises(ValueError, match=r"delays_ticks\[0\] = -1 outside 0..65535"):
        tb.encode_table([-1], [1], qualify_ticks=0)
    with pytest.raises(ValueError, match=r"gains_q15\[1\] = 65536 outside 0..65535"):
        tb.encode_table([0, 1], [1, 0x10000])
    with pytest.raises(ValueError, match=r"gains_q15\[0\] = -1 outside 0..65535"):
        tb.encode_table([0], [-1])


# ---------------------------------------------------------------- validate_table against the firmware


def _cases():
    """Images at each check's boundary (hand-built, so bad ones can be made)."""
    ok = dict(delays=[0, 10], gains=[16384, 16384])
    yield "ok", _image(**ok)
    yield "header only, bad magic", _image(**ok, magic=1)[:28]
    yield "header only", _image(**ok)[:28]
    yield "23 bytes", _image(**ok)[:27]
    yield "bad magic", _image(**ok, magic=0x53504155)
    yield "bad version", _image(**ok, version=1)
    yield "version 0", _image(**ok, version=0)
    yield "zero taps", _image([], [], num_taps=0)
    yield "32 taps", _image(list(range(32)), [32768 - 31] + [1] * 31)
    yield "33 taps", _image(list(range(33)), [32768 - 32] + [1] * 32)
    yield "one byte long", _image(**ok) + b"\x00"
    yield "num_taps says 3", _image(**ok, num_taps=3)
    yield "num_taps says 1", _image(**ok, num_taps=1)
    yield "bad crc", _image(**ok, crc=1)
    yield "flags", _image(**ok, flags=4)  # the first bit wire.json does not define
    yield "both flags", _image(**ok, flags=3)  # STOP_IMMEDIATE | NO_DRIVE
    yield "flags high bit", _image(**ok, flags=0x8000)
    yield "period", _image(**ok, period=5001)
    yield "period low", _image(**ok, period=4999)
    yield "first delay 1", _image([1, 10], [16384, 16384])
    yield "equal delays", _image([0, 10, 10], [16384, 16383, 1])
    yield "falling delays", _image([0, 10, 9], [16384, 16383, 1])
    yield "rising delays", _image([0, 1, 2], [16384, 16383, 1])
    # the ring holds the delays only (the gate keeps no history): 1024 ticks, any qualify time
    yield "last delay fits", _image([0, 1023], [1, 32767], qualify=23)
    yield "last delay too long", _image([0, 1024], [1, 32767], qualify=23)
    yield "single tap, qualify 65535", _image([0], [32768], qualify=65535)
    # link timeout: at most 1 s (200 ticks of 5 ms), below a nonzero qualify time
    yield "timeout 1 s", _image([0], [32768], timeout=200)
    yield "timeout above 1 s", _image([0], [32768], timeout=201)
    yield "timeout = qualify", _image([0], [32768], qualify=20, timeout=20)
    yield "timeout < qualify", _image([0], [32768], qualify=21, timeout=20)
    yield "gains 32767", _image([0, 1], [16384, 16383])
    yield "gains 32769", _image([0, 1], [16384, 16385])
    yield "one tap 32768", _image([0], [32768])
    # the ADC joystick's calibration (wire.json radio.io_sample: span_min_lsb 64, adc_max_lsb 1023)
    yield "adc off", _image([0], [32768], centre=0, span=0)
    yield "adc off, centre set", _image([0], [32768], centre=512, span=0)
    yield "adc span 63", _image([0], [32768], centre=512, span=63)
    yield "adc span 64", _image([0], [32768], centre=512, span=64)
    yield "adc low end 0", _image([0], [32768], centre=400, span=400)
    yield "adc low end -1", _image([0], [32768], centre=399, span=400)
    yield "adc high end 1023", _image([0], [32768], centre=623, span=400)
    yield "adc high end 1024", _image([0], [32768], centre=624, span=400)
    yield "adc widest", _image([0], [32768], centre=511, span=511)
    yield "adc span 512", _image([0], [32768], centre=512, span=512)


@pytest.mark.parametrize("name, image", list(_cases()))
def test_validate_table_agrees_with_the_firmware(name, image):
    assert tb.validate_table(image, 5000) == Firmware().validate(image), name


def test_validate_table_codes_at_each_boundary():
    got = {name: wire.error_name(tb.validate_table(image, 5000)) for name, image in _cases()}
    assert got == {
        "ok": "OK", "header only, bad magic": "BAD_MAGIC", "header only": "BAD_LENGTH", "23 bytes": "BAD_LENGTH",
        "bad magic": "BAD_MAGIC", "bad version": "BAD_VERSION", "version 0": "BAD_VERSION",
        "zero taps": "TOO_MANY_TAPS", "32 taps": "OK", "33 taps": "TOO_MANY_TAPS", "one byte long": "BAD_LENGTH",
        "num_taps says 3": "BAD_LENGTH", "num_taps says 1": "BAD_LENGTH", "bad crc": "BAD_CRC",
        "flags": "BAD_FLAGS", "flags high bit": "BAD_FLAGS", "period": "BAD_PERIOD", "period low": "BAD_PERIOD",
        "first delay 1": "BAD_DELAYS", "equal delays": "BAD_DELAYS", "falling delays": "BAD_DELAYS",
        "rising delays": "OK", "last delay fits": "OK", "last delay too long": "DELAY_TOO_LONG",
        "single tap, qualify 65535": "OK", "both flags": "OK", "timeout 1 s": "OK",
        "timeout above 1 s": "BAD_LINK_TIMEOUT", "timeout = qualify": "BAD_LINK_TIMEOUT", "timeout < qualify": "OK",
        "gains 32767": "BAD_GAIN_SUM", "gains 32769": "BAD_GAIN_SUM", "one tap 32768": "OK",
        "adc off": "OK", "adc off, centre set": "BAD_ADC_CAL", "adc span 63": "BAD_ADC_CAL", "adc span 64": "OK",
        "adc low end 0": "OK", "adc low end -1": "BAD_ADC_CAL", "adc high end 1023": "OK",
        "adc high end 1024": "BAD_ADC_CAL", "adc widest": "OK", "adc span 512": "BAD_ADC_CAL"}


def test_validate_table_takes_the_builds_limits():
    t = _image([0, 10, 20], [10000, 10000, 12768], qualify=25)
    assert tb.validate_table(t, 5000, max_taps=3) == E["OK"]
    assert tb.validate_table(t, 5000, max_taps=2) == E["TOO_MANY_TAPS"]
    assert tb.validate_table(t, 5000, ring_ticks=21) == E["OK"]  # last delay 20 < 21 (the qualify time needs no ring)
    assert tb.validate_table(t, 5000, ring_ticks=20) == E["DELAY_TOO_LONG"]
    assert tb.validate_table(t, 1000) == E["BAD_PERIOD"]
    assert tb.validate_table(_image([0, 10, 20], [10000, 10000, 12768], period=1000), 1000) == E["OK"]


# ---------------------------------------------------------------- decode_table's checks


def test_decode_table_names_the_failing_check():
    ok = _image([0, 10], [16384, 16384])
    with pytest.raises(tb.TableError, match=r"table invalid: BAD_LENGTH \(27 bytes, header alone is 28\)"):
        tb.decode_table(ok[:27])
    with pytest.raises(tb.TableError, match=r"table invalid: BAD_MAGIC \(magic 0x00000001\)"):
        tb.decode_table(_image([0], [32768], magic=1))
    with pytest.raises(tb.TableError, match=r"table invalid: BAD_VERSION \(layout_version 1\)"):
        tb.decode_table(_image([0], [32768], version=1))
    with pytest.raises(tb.TableError, match=r"table invalid: BAD_LENGTH \(39 bytes for 2 taps, expected 40\)"):
        tb.decode_table(ok[:-1])
    with pytest.raises(tb.TableError, match=r"BAD_LENGTH \(41 bytes for 2 taps, expected 40\)"):
        tb.decode_table(ok + b"\x00")
    with pytest.raises(tb.TableError, match=r"^table invalid: BAD_CRC$") as err:
        tb.decode_table(_image([0], [32768], crc=5))
    assert (err.value.code, err.value.name) == (E["BAD_CRC"], "BAD_CRC")
    assert isinstance(err.value, ValueError)
    # 28 bytes are a whole header: its fields are judged (here the magic) before the length
    with pytest.raises(tb.TableError, match=r"BAD_MAGIC \(magic 0x00000001\)"):
        tb.decode_table(_image([0], [32768], magic=1)[:28])
    with pytest.raises(tb.TableError, match=r"BAD_LENGTH \(28 bytes for 1 taps, expected 36\)"):
        tb.decode_table(_image([0], [32768])[:28])
    # the header alone is enough to decode an image that announces no taps
    assert tb.decode_table(_image([], [], num_taps=0), check=True)["delays_ticks"] == []


def test_decode_table_without_checks():
    t = _image([0, 10], [16384, 16384], magic=7, version=9, crc=0x01020304)
    d = tb.decode_table(t + b"junk", check=False)
    assert (d["magic"], d["layout_version"], d["delays_ticks"], d["gains_q15"], d["crc32"]) == (
        7, 9, [0, 10], [16384, 16384], 0x01020304)
    assert tb.decode_table(t, check=False)["crc32"] == 0x01020304
    with pytest.raises(tb.TableError, match=r"table invalid: BAD_LENGTH \(39 bytes for 2 taps\)$"):
        tb.decode_table(t[:-1], check=False)
    with pytest.raises(tb.TableError, match=r"BAD_LENGTH \(10 bytes, header alone is 28\)"):
        tb.decode_table(t[:10], check=False)


def test_table_error_carries_code_and_name():
    e = tb.TableError(E["BAD_GAIN_SUM"])
    assert (e.code, e.name, str(e)) == (7, "BAD_GAIN_SUM", "table invalid: BAD_GAIN_SUM")
    e = tb.TableError(99, "why")
    assert (e.code, e.name, str(e)) == (99, "UNKNOWN_99", "table invalid: UNKNOWN_99 (why)")


# ---------------------------------------------------------------- send_table


def test_send_table_through_the_firmware_in_odd_chunks():
    """The firmware's WRITE_TABLE/COMMIT accept the chunks, and READ_TABLE gives the table back."""
    fw = Firmware()
    seq = fw.active_sequence + 1
    t = tb.encode_table([0, 3, 11], [8192, 8192, 16384], qualify_ticks=24, sequence=seq)
    rep = tb.send_table(lambda name, **f: fw.request(name, **f)[1], t, 7)
    assert (rep["status"], rep["sequence"]) == (0, seq)
    for _ in range(100):
        if not fw.pending:
            break
        fw.tick()
    assert fw.read_table(0) == t


def test_send_table_chunks_and_refusals():
    calls = []

    def ok(name, **f):
        calls.append((name, f))
        return {"status": 0}

    t = bytes(range(10))
    assert tb.send_table(ok, t, 4) == {"status": 0}
    assert calls == [("WRITE_TABLE", {"offset": 0, "data": t[0:4]}), ("WRITE_TABLE", {"offset": 4, "data": t[4:8]}),
                     ("WRITE_TABLE", {"offset": 8, "data": t[8:10]}),
                     ("COMMIT", {"length": 10, "crc32": zlib.crc32(t[:-4])})]
    calls.clear()
    tb.send_table(ok, t, 1)
    assert [f["offset"] for n, f in calls if n == "WRITE_TABLE"] == list(range(10))
    for bad in (0, -1):
        with pytest.raises(ValueError, match=f"chunk_bytes must be >= 1, got {bad}"):
            tb.send_table(ok, t, bad)

    def refuse_at(off):
        def req(name, **f):
            if name == "WRITE_TABLE" and f["offset"] == off:
                return {"status": E["BAD_OFFSET"]}
            return {"status": 0}
        return req

    with pytest.raises(RuntimeError, match="WRITE_TABLE at 4 refused: BAD_OFFSET"):
        tb.send_table(refuse_at(4), t, 4)

    def refuse_commit(name, **f):
        return {"status": E["COMMIT_MISMATCH"] if name == "COMMIT" else 0}

    with pytest.raises(RuntimeError, match="COMMIT refused: COMMIT_MISMATCH"):
        tb.send_table(refuse_commit, t, 4)


def test_the_default_qualify_of_a_short_table_stays_above_the_link_timeout():
    """Without qualify_ticks, encode_table takes the last delay, raised to link timeout + 1 when
    it is shorter (the validator's rule: a nonzero qualify must exceed the link timeout), also for
    a last delay of 1 tick; a one-tap table keeps qualify 0."""
    for last in (1, 2, 19, 20, 21):
        d = tb.decode_table(tb.encode_table([0, last], [16384, 16384], link_timeout_ticks=20))
        assert d["qualify_ticks"] == max(last, 21), last
        assert tb.validate_table(tb.encode_table([0, last], [16384, 16384], link_timeout_ticks=20), 5000) == 0
    assert tb.decode_table(tb.encode_table([0], [32768], link_timeout_ticks=20))["qualify_ticks"] == 0


@pytest.mark.parametrize("qualify, timeout, ok", [(1, 1, False), (2, 1, True), (1, 0, True), (0, 5, True)])
def test_validate_table_link_timeout_against_the_smallest_qualify(qualify, timeout, ok):
    """A nonzero qualify must exceed the link timeout, from qualify 1 on (0 disables the gate's
    qualification and the rule); the firmware agrees."""
    image = tb.encode_table([0], [32768], qualify_ticks=qualify, link_timeout_ticks=timeout)
    code = tb.validate_table(image, 5000)
    assert code == (0 if ok else wire.ERRORS["BAD_LINK_TIMEOUT"])
    assert Firmware().validate(image) == code
