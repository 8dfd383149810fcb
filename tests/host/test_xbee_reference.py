"""host.xbee against independent references: Digi's own digi-xbee library (its packet classes build
and parse the same frames), the XBee API rules written out by hand in the tests (start 0x7E, a
big-endian length, checksum 0xFF - sum, API 2 escapes of 0x7E 0x7D 0x11 0x13), and stated
properties of the stream parser (its limits, its resync rule, its counters)."""
from __future__ import annotations

import pytest
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.models.mode import OperatingMode
from digi.xbee.models.options import ReceiveOptions, TransmitOptions
from digi.xbee.models.status import ATCommandStatus, ModemStatus, TransmitStatus
from digi.xbee.packets.aft import ApiFrameType
from digi.xbee.packets.common import (ATCommPacket, ATCommQueuePacket, ATCommResponsePacket, ModemStatusPacket,
                                      RemoteATCommandPacket, RemoteATCommandResponsePacket)
from digi.xbee.packets.raw import RX16Packet, RX64Packet, TX16Packet, TX64Packet, TXStatusPacket
from hypothesis import given, settings, strategies as st

from host import xbee
from host.xbee import FrameParser, encode_frame, parse_frame

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True, database=None)


def _a64(v: int) -> XBee64BitAddress:
    return XBee64BitAddress.from_hex_string(f"{v:016X}")


def _a16(v: int) -> XBee16BitAddress:
    return XBee16BitAddress.from_hex_string(f"{v:04X}")


def _enum(cls, code: int):
    return next(e for e in cls if e.code == code)


# ---------------------------------------------------------------- constants against digi-xbee


def test_frame_type_codes_are_digis():
    assert (xbee.TX64, xbee.TX16, xbee.AT_COMMAND, xbee.AT_COMMAND_QUEUED, xbee.REMOTE_AT_COMMAND, xbee.RX64,
            xbee.RX16, xbee.AT_RESPONSE, xbee.TX_STATUS, xbee.MODEM_STATUS, xbee.REMOTE_AT_RESPONSE) == tuple(
        t.code for t in (ApiFrameType.TX_64, ApiFrameType.TX_16, ApiFrameType.AT_COMMAND,
                         ApiFrameType.AT_COMMAND_QUEUE, ApiFrameType.REMOTE_AT_COMMAND_REQUEST, ApiFrameType.RX_64,
                         ApiFrameType.RX_16, ApiFrameType.AT_COMMAND_RESPONSE, ApiFrameType.TX_STATUS,
                         ApiFrameType.MODEM_STATUS, ApiFrameType.REMOTE_AT_COMMAND_RESPONSE))


def test_status_option_and_address_codes_are_digis():
    assert (xbee.TX_STATUS_OK, xbee.TX_STATUS_NO_ACK, xbee.TX_STATUS_CCA_FAILURE, xbee.TX_STATUS_PURGED,
            xbee.TX_STATUS_PAYLOAD_TOO_LARGE) == (TransmitStatus.SUCCESS.code, TransmitStatus.NO_ACK.code,
                                                  TransmitStatus.CCA_FAILURE.code, TransmitStatus.PURGED.code,
                                                  TransmitStatus.PAYLOAD_TOO_LARGE.code)
    assert (xbee.AT_OK, xbee.AT_ERROR, xbee.AT_INVALID_COMMAND, xbee.AT_INVALID_PARAMETER, xbee.AT_TX_FAILURE) == (
        ATCommandStatus.OK.code, ATCommandStatus.ERROR.code, ATCommandStatus.INVALID_COMMAND.code,
        ATCommandStatus.INVALID_PARAMETER.code, ATCommandStatus.TX_FAILURE.code)
    assert (xbee.MODEM_HARDWARE_RESET, xbee.MODEM_WATCHDOG_RESET) == (ModemStatus.HARDWARE_RESET.code,
                                                                      ModemStatus.WATCHDOG_TIMER_RESET.code)
    # 802.15.4 TX options: 0x01 disable ACK, 0x04 send with the broadcast PAN ID
    assert (xbee.TX_OPT_DISABLE_ACK, xbee.TX_OPT_BROADCAST_PAN) == (TransmitOptions.DISABLE_ACK.value,
                                                                    TransmitOptions.USE_BROADCAST_PAN_ID.value)
    assert (xbee.RX_OPT_ADDRESS_BROADCAST, xbee.RX_OPT_PAN_BROADCAST) == (ReceiveOptions.BROADCAST_PACKET.value,
                                                                          ReceiveOptions.BROADCAST_PANS_PACKET.value)
    assert xbee.BROADCAST16.to_bytes(2, "big") == bytes(XBee16BitAddress.BROADCAST_ADDRESS.address)
    assert xbee.MY_DISABLED.to_bytes(2, "big") == bytes(XBee16BitAddress.UNKNOWN_ADDRESS.address)
    assert xbee.BROADCAST64.to_bytes(8, "big") == bytes(XBee64BitAddress.BROADCAST_ADDRESS.address)


def test_api_bytes_and_limits_are_the_manuals():
    # XBee API: delimiter 0x7E, escape 0x7D, XON 0x11, XOFF 0x13, escaped byte = byte ^ 0x20;
    # the S1 (802.15.4) RF payload is at most 100 bytes per packet
    assert (xbee.START, xbee.ESCAPE, xbee.XON, xbee.XOFF, xbee.ESCAPE_XOR) == (0x7E, 0x7D, 0x11, 0x13, 0x20)
    assert xbee.ESCAPED_BYTES == {0x7E, 0x7D, 0x11, 0x13}
    assert xbee.MAX_RF_PAYLOAD == 100
    assert xbee.FrameParser().max_frame_data == xbee.MAX_FRAME_DATA == 128


# ---------------------------------------------------------------- frames against digi-xbee

addr64 = st.integers(0, 2**64 - 1)
addr16 = st.integers(0, 0xFFFF)
u8 = st.integers(0, 255)
rf = st.binary(max_size=xbee.MAX_RF_PAYLOAD)
param = st.binary(max_size=20)
ascii_cmd = st.text(alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789%", min_size=2, max_size=2)


def _pairs():
    """(our frame, digi's packet) strategies for every frame type, the same field values."""
    return st.one_of(
        st.builds(lambda i, a, o, d: (xbee.Tx64(i, a, o, d), TX64Packet(i, _a64(a), o, bytearray(d))),
                  u8, addr64, u8, rf),
        st.builds(lambda i, a, o, d: (xbee.Tx16(i, a, o, d), TX16Packet(i, _a16(a), o, bytearray(d))),
                  u8, addr16, u8, rf),
        st.builds(lambda a, r, o, d: (xbee.Rx64(a, r, o, d), RX64Packet(_a64(a), r, o, bytearray(d))),
                  addr64, u8, u8, rf),
        st.builds(lambda a, r, o, d: (xbee.Rx16(a, r, o, d), RX16Packet(_a16(a), r, o, bytearray(d))),
                  addr16, u8, u8, rf),
        st.builds(lambda i, s: (xbee.TxStatus(i, s), TXStatusPacket(i, _enum(TransmitStatus, s))),
                  u8, st.sampled_from([0, 1, 2, 3, 0x74])),
        st.builds(lambda i, c, p: (xbee.AtCommand(i, c.encode(), p), ATCommPacket(i, c, bytearray(p) or None)),
                  u8, ascii_cmd, param),
        st.builds(lambda i, c, p: (xbee.AtCommand(i, c.encode(), p, queued=True),
                                   ATCommQueuePacket(i, c, bytearray(p) or None)), u8, ascii_cmd, param),
        st.builds(lambda i, c, s, v: (xbee.AtResponse(i, c.encode(), s, v),
                                      ATCommResponsePacket(i, c, _enum(ATCommandStatus, s), bytearray(v) or None)),
                  u8, ascii_cmd, st.integers(0, 4), param),
        st.builds(lambda i, a, b, o, c, p: (xbee.RemoteAtCommand(i, a, b, o, c.encode(), p),
                                            RemoteATCommandPacket(i, _a64(a), _a16(b), o, c, bytearray(p) or None)),
                  u8, addr64, addr16, u8, ascii_cmd, param),
        st.builds(lambda i, a, b, c, s, v: (xbee.RemoteAtResponse(i, a, b, c.encode(), s, v),
                                            RemoteATCommandResponsePacket(i, _a64(a), _a16(b), c,
                                                                          _enum(ATCommandStatus, s),
                                                                          bytearray(v) or None)),
                  u8, addr64, addr16, ascii_cmd, st.integers(0, 4), param),
        st.builds(lambda s: (xbee.ModemStatus(s), ModemStatusPacket(_enum(ModemStatus, s))),
                  st.sampled_from([0, 1, 2, 3, 5, 6])),
    )


@SETTINGS
@given(_pairs())
def test_frames_encode_to_digis_bytes_in_both_api_modes(pair):
    ours, digi = pair
    assert encode_frame(ours.to_bytes(), 1) == bytes(digi.output(escaped=False))
    assert encode_frame(ours.to_bytes(), 2) == bytes(digi.output(escaped=True))


@SETTINGS
@given(st.lists(_pairs(), min_size=1, max_size=4), st.sampled_from([1, 2]))
def test_stream_parser_reads_digis_frames(pairs, mode):
    raw = b"".join(bytes(d.output(escaped=mode == 2)) for _, d in pairs)
    p = FrameParser(api_mode=mode)
    assert [parse_frame(f) for f in p.feed(raw)] == [o for o, _ in pairs]
    assert p.counters.as_dict() == {"frames": len(pairs), "bad_checksum": 0, "bad_length": 0, "truncated": 0,
                                    "bytes_discarded": 0}


@SETTINGS
@given(st.binary(max_size=200))
def test_escape_and_checksum_agree_with_digi(data):
    from digi.xbee.packets.base import XBeeAPIPacket

    assert xbee.escape(data) == bytes(XBeeAPIPacket._escape_data(bytearray(data)))
    if data:
        # digi's TX64 packet of this RF data: its checksum byte is ours over the same frame data
        pkt = TX64Packet(1, _a64(0x0013A20040A1B202), 0, bytearray(data[:100]))
        fd = xbee.Tx64(1, 0x0013A20040A1B202, 0, data[:100]).to_bytes()
        assert xbee.checksum(fd) == pkt.get_checksum() == bytes(pkt.output())[-1]


def test_digi_reads_our_frames_back():
    t = xbee.Tx64(0x11, 0x0013A2004012347E, 0x04, b"\x7e\x7d\x11\x13payload")
    d = TX64Packet.create_packet(bytearray(encode_frame(t.to_bytes(), 1)), OperatingMode.API_MODE)
    assert (d.frame_id, d.x64bit_dest_addr, d.transmit_options, bytes(d.rf_data)) == (
        0x11, _a64(0x0013A2004012347E), 0x04, b"\x7e\x7d\x11\x13payload")
    r = xbee.RemoteAtCommand(7, 0x0013A20040A1B202, 0xFFFE, 0x02, b"D0", b"\x05")
    d = RemoteATCommandPacket.create_packet(bytearray(encode_frame(r.to_bytes(), 1)), OperatingMode.API_MODE)
    assert (d.frame_id, d.x64bit_dest_addr, d.x16bit_dest_addr, d.transmit_options, d.command, bytes(d.parameter)) \
        == (7, _a64(0x0013A20040A1B202), _a16(0xFFFE), 0x02, "D0", b"\x05")
    q = xbee.AtCommand(3, b"NI", b"abc", queued=True)
    assert q.frame_type == 0x09 and xbee.AtCommand(3, b"NI").frame_type == 0x08
    d = ATCommQueuePacket.create_packet(bytearray(encode_frame(q.to_bytes(), 1)), OperatingMode.API_MODE)
    assert (d.frame_id, d.command, bytes(d.parameter)) == (3, "NI", b"abc")


# ---------------------------------------------------------------- hand-built frames


def test_hand_built_frames_of_each_decoded_type():
    # type byte then the fields in the manual's order, multi-byte fields big endian
    cases = [
        (b"\x01\x05\x12\x34\x01hi", xbee.Tx16(5, 0x1234, 1, b"hi")),
        (b"\x80\x00\x13\xa2\x00\x40\xa1\xb2\x02\x28\x02x", xbee.Rx64(0x0013A20040A1B202, 0x28, 2, b"x")),
        (b"\x81\xab\xcd\x30\x04", xbee.Rx16(0xABCD, 0x30, 4, b"")),
        (b"\x89\x07\x02", xbee.TxStatus(7, 2)),
        (b"\x08\x01NI", xbee.AtCommand(1, b"NI")),
        (b"\x09\x02CH\x0c", xbee.AtCommand(2, b"CH", b"\x0c", queued=True)),
        (b"\x88\x03MY\x00\xff\xfe", xbee.AtResponse(3, b"MY", 0, b"\xff\xfe")),
        (b"\x17\x04" + bytes(7) + b"\xff\xff\xfe\x02D0\x05",
         xbee.RemoteAtCommand(4, 0xFF, 0xFFFE, 2, b"D0", b"\x05")),
        (b"\x97\x05" + bytes(7) + b"\x01\x12\x34SL\x04", xbee.RemoteAtResponse(5, 1, 0x1234, b"SL", 4)),
        (b"\x8a\x01", xbee.ModemStatus(1)),
    ]
    for raw, frame in cases:
        assert frame.to_bytes() == raw
        assert parse_frame(raw) == frame
    u = parse_frame(b"\x95\x01\x02")
    assert u == xbee.UnknownFrame(0x95, b"\x01\x02") and u.to_bytes() == b"\x95\x01\x02"


def test_min_frame_data_counts_the_fixed_fields():
    # type byte + the fixed fields of the manual's layouts
    assert [xbee.min_frame_data(t) for t in (0x00, 0x01, 0x80, 0x81, 0x89, 0x08, 0x09, 0x17, 0x88, 0x97, 0x8A)] == [
        11, 5, 11, 5, 3, 4, 4, 15, 5, 15, 2]
    with pytest.raises(KeyError):
        xbee.min_frame_data(0x95)


def test_encode_frame_by_hand_and_its_length_limits():
    # 7E, length 00 02, frame data 8A 00, checksum FF - 8A = 75
    assert encode_frame(b"\x8a\x00", 1) == b"\x7e\x00\x02\x8a\x00\x75"
    assert encode_frame(b"\x8a\x00", 2) == b"\x7e\x00\x02\x8a\x00\x75"
    # checksum 0xFF - (0x13 + 0xD9) & 0xFF = 0xFF - 0xEC = 0x13: escaped in mode 2, raw in mode 1
    assert encode_frame(b"\x13\xd9", 1) == b"\x7e\x00\x02\x13\xd9\x13"
    assert encode_frame(b"\x13\xd9", 2) == b"\x7e\x00\x02\x7d\x33\xd9\x7d\x33"
    assert encode_frame(b"\x13\xd9") == encode_frame(b"\x13\xd9", 1)  # API mode 1 by default
    assert FrameParser().api_mode == 1 and FrameParser().feed(b"\x7e\x00\x02\x13\xd9\x13") == [b"\x13\xd9"]
    # a sum above 0xFF: only its low byte counts (0x80 + 0x90 = 0x110 -> 0xFF - 0x10 = 0xEF)
    assert xbee.checksum(b"\x80\x90") == 0xEF
    assert xbee.checksum(b"") == 0xFF
    assert encode_frame(b"\x42", 1) == b"\x7e\x00\x01\x42\xbd"  # the shortest frame: its type byte alone
    big = bytes(0xFFFF)
    assert encode_frame(big, 1)[:3] == b"\x7e\xff\xff" and len(encode_frame(big, 1)) == 0xFFFF + 4
    with pytest.raises(ValueError, match="length 65536 outside 1..65535"):
        encode_frame(bytes(0x10000), 1)
    with pytest.raises(ValueError, match="length 0 outside"):
        encode_frame(b"", 1)
    for bad in (0, 3):
        with pytest.raises(ValueError, match=f"api_mode must be 1 or 2, got {bad}"):
            encode_frame(b"\x8a\x00", bad)


def test_unescape_by_hand():
    assert xbee.unescape(b"\x7d\x5e\x7d\x5d\x7d\x31\x7d\x33ab") == b"\x7e\x7d\x11\x13ab"
    assert xbee.unescape(b"") == b""
    with pytest.raises(ValueError, match="dangling escape byte 0x7D"):
        xbee.unescape(b"\x7d")
    with pytest.raises(ValueError, match="unescaped 0x7E"):
        xbee.unescape(b"\x7e")


def test_unsigned_fields_at_their_limits():
    assert xbee.Tx16(255, 0xFFFF, 255, b"").to_bytes() == b"\x01\xff\xff\xff\xff"
    assert xbee.Tx64(0, 2**64 - 1, 0, b"").to_bytes() == b"\x00\x00" + b"\xff" * 8 + b"\x00"
    with pytest.raises(ValueError, match="dst16: 65536 is not an unsigned 16-bit integer"):
        xbee.Tx16(1, 0x10000, 0, b"").to_bytes()
    with pytest.raises(ValueError, match="frame_id: -1 is not an unsigned 8-bit integer"):
        xbee.Tx16(-1, 0, 0, b"").to_bytes()
    with pytest.raises(ValueError, match="dst64: 18446744073709551616 is not an unsigned 64-bit integer"):
        xbee.Tx64(0, 2**64, 0, b"").to_bytes()
    with pytest.raises(ValueError, match="options: 1.0 is not an unsigned 8-bit integer"):
        xbee.Tx16(0, 0, 1.0, b"").to_bytes()
    assert xbee.AtCommand(1, "NI").to_bytes() == b"\x08\x01NI"  # a str command is ASCII
    with pytest.raises(ValueError, match="'N' is not a two-character AT command"):
        xbee.AtCommand(1, "N").to_bytes()


# ---------------------------------------------------------------- the stream parser's rules


def _good(mode: int) -> bytes:
    return encode_frame(b"\x8a\x00", mode)  # 7E 00 02 8A 00 75


@pytest.mark.parametrize("mode", [1, 2])
def test_length_limit_is_inclusive(mode):
    """A frame of exactly max_frame_data bytes passes; one byte more is a bad length."""
    at = encode_frame(b"\x8a" + bytes(xbee.MAX_FRAME_DATA - 1), mode)
    over = encode_frame(b"\x8a" + bytes(xbee.MAX_FRAME_DATA), mode)
    p = FrameParser(api_mode=mode)
    assert p.feed(at) == [b"\x8a" + bytes(xbee.MAX_FRAME_DATA - 1)]
    assert p.feed(over + _good(mode)) == [b"\x8a\x00"]
    assert (p.counters.frames, p.counters.bad_length) == (2, 1)
    assert p.counters.bytes_discarded == len(over)
    small = FrameParser(api_mode=mode, max_frame_data=2)
    assert small.feed(_good(mode) + encode_frame(b"\x8a\x00\x00", mode)) == [b"\x8a\x00"]
    assert small.counters.bad_length == 1


@pytest.mark.parametrize("mode", [1, 2])
def test_long_frames_read_both_length_bytes(mode):
    """A length above 255 has a nonzero high byte: 0x0104 is 260 bytes, not 4."""
    data = b"\x80" + bytes(range(256)) + b"abc"
    p = FrameParser(api_mode=mode, max_frame_data=0xFFFF)
    assert p.feed(encode_frame(data, mode) + _good(mode)) == [data, b"\x8a\x00"]
    assert p.counters.as_dict() == {"frames": 2, "bad_checksum": 0, "bad_length": 0, "truncated": 0,
                                    "bytes_discarded": 0}


@pytest.mark.parametrize("mode", [1, 2])
def test_zero_length_is_refused_as_soon_as_it_is_read(mode):
    p = FrameParser(api_mode=mode)
    assert p.feed(b"\x7e\x00") == [] and p.counters.bad_length == 0  # the length is not complete yet
    assert p.feed(b"\x00") == []
    assert p.counters.bad_length == 1 and p.counters.bytes_discarded == 3


@pytest.mark.parametrize("mode", [1, 2])
def test_a_frame_comes_out_with_its_last_byte(mode):
    raw = _good(mode)
    p = FrameParser(api_mode=mode)
    assert p.feed(raw[:-1]) == []
    assert p.feed(raw[-1:]) == [b"\x8a\x00"]
    # mode 2: a frame whose checksum is escaped ends with the escape pair
    fd = b"\x13\xd9"  # checksum 0x13
    p = FrameParser(api_mode=mode)
    assert p.feed(encode_frame(fd, mode)) == [fd]


def test_mode2_waits_for_the_byte_after_an_escape():
    raw = encode_frame(b"\x8a\x7e\x01", 2)  # 7E 00 03 8A 7D 5E 01 F6
    cut = raw.index(0x7D) + 1
    p = FrameParser(api_mode=2)
    assert p.feed(raw[:cut]) == []
    assert p.feed(raw[cut:]) == [b"\x8a\x7e\x01"]
    assert p.counters.bytes_discarded == 0


def test_mode1_resyncs_on_the_byte_after_a_bad_length_delimiter():
    """A bad frame is dropped from its delimiter only: a 0x7E right after it starts the next frame."""
    p = FrameParser(api_mode=1)
    assert p.feed(b"\x7e" + _good(1)) == [b"\x8a\x00"]  # 7E 7E 00: length 0x7E00 is too long
    assert (p.counters.bad_length, p.counters.bytes_discarded) == (1, 1)


def test_mode1_resyncs_on_the_byte_after_a_bad_checksum_delimiter():
    """The same rule after a bad checksum: 7E | 7E 00 ... (length 0x7E00, a bad checksum) holds a good
    frame starting at its second byte."""
    inner = _good(1)
    n = 0x7E00
    outer = b"\x7e" + inner + bytes(n - (len(inner) - 2))  # bytes 1..2 are the length 7E 00
    body = outer[3:3 + n]
    outer += bytes([(xbee.checksum(body) + 1) & 0xFF])  # a wrong checksum
    assert len(outer) == 4 + n
    p = FrameParser(api_mode=1, max_frame_data=0xFFFF)
    assert p.feed(outer) == [b"\x8a\x00"]
    assert p.counters.bad_checksum == 1 and p.counters.frames == 1


def test_mode2_raw_delimiter_after_an_escape_starts_the_next_frame():
    p = FrameParser(api_mode=2)
    assert p.feed(b"\x7e\x7d" + _good(2)) == [b"\x8a\x00"]  # the escape right after the delimiter
    assert p.counters.truncated == 1 and p.counters.bytes_discarded == 2
    p = FrameParser(api_mode=2)
    assert p.feed(b"\x7e\x00\x7d" + _good(2)) == [b"\x8a\x00"]
    assert p.counters.truncated == 1 and p.counters.bytes_discarded == 3
    p = FrameParser(api_mode=2)
    assert p.feed(b"\x7e\x00\x02\x8a" + _good(2)) == [b"\x8a\x00"]
    assert p.counters.truncated == 1 and p.counters.bytes_discarded == 4


def test_mode2_bad_checksum_drops_the_whole_escaped_frame():
    bad = bytearray(encode_frame(b"\x8a\x7e", 2))  # 7E 00 02 8A 7D 5E F7
    bad[-1] ^= 0x01
    p = FrameParser(api_mode=2)
    assert p.feed(bytes(bad) + _good(2)) == [b"\x8a\x00"]
    assert (p.counters.bad_checksum, p.counters.bytes_discarded) == (1, len(bad))


def test_reset_discards_the_partial_frame_and_keeps_positions():
    p = FrameParser(api_mode=1)
    raw = _good(1)
    assert p.feed(raw[:4]) == []
    p.reset()
    assert p.counters.bytes_discarded == 4
    assert p.feed_positions(raw[4:] + raw) == [(len(raw) - 4 + len(raw) - 1, b"\x8a\x00")]
    assert p.counters.bytes_discarded == 4 + len(raw) - 4


def test_set_api_mode_switches_the_escaping_read():
    p = FrameParser(api_mode=1)
    fd = b"\x8a\x7e"
    p.set_api_mode(2)
    assert p.api_mode == 2
    assert p.feed(encode_frame(fd, 2)) == [fd]
    p.set_api_mode(1)
    assert p.feed(encode_frame(fd, 1)) == [fd]
    for bad in (0, 3):
        with pytest.raises(ValueError, match=f"api_mode must be 1 or 2, got {bad}"):
            p.set_api_mode(bad)


def test_parser_arguments_are_checked():
    for mode in (1, 2):
        assert FrameParser(api_mode=mode).api_mode == mode
    for bad in (0, 3):
        with pytest.raises(ValueError, match=f"api_mode must be 1 or 2, got {bad}"):
            FrameParser(api_mode=bad)
    assert FrameParser(max_frame_data=1).max_frame_data == 1
    assert FrameParser(max_frame_data=0xFFFF).max_frame_data == 0xFFFF
    for bad in (0, 0x10000):
        with pytest.raises(ValueError, match=f"max_frame_data must be in 1..65535, got {bad}"):
            FrameParser(max_frame_data=bad)


def test_noise_without_delimiter_is_counted_and_positions_follow():
    p = FrameParser(api_mode=2)
    assert p.feed(b"\x01\x02\x03") == []
    assert p.counters.bytes_discarded == 3
    assert p.feed_positions(b"\x00" + _good(2)) == [(len(_good(2)), b"\x8a\x00")]
    assert p.counters.bytes_discarded == 4


def test_frames_are_immutable_values():
    import dataclasses

    frames = [xbee.Tx64(1, 2, 0, b""), xbee.Tx16(1, 2, 0, b""), xbee.Rx64(1, 40, 0, b""), xbee.Rx16(1, 40, 0, b""),
              xbee.TxStatus(1, 0), xbee.AtCommand(1, b"NI"), xbee.AtResponse(1, b"NI", 0),
              xbee.RemoteAtCommand(1, 2, 3, 0, b"D0"), xbee.RemoteAtResponse(1, 2, 3, b"D0", 0), xbee.ModemStatus(0),
              xbee.UnknownFrame(0x95, b""), xbee.FrameField("x", xbee.FieldKind.UINT, 1)]
    for f in frames:
        with pytest.raises(dataclasses.FrozenInstanceError):
            f.frame_id = 9  # type: ignore[misc]
    assert len(set(frames)) == len(frames)  # values: hashable, and distinct here
