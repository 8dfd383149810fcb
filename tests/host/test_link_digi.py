"""Compatibility with Digi's own digi-xbee library (the real package, on the emulator's ptys).

The modules keep MY = 0xFFFE, so receivers get RX64. (On an RX16, digi-xbee 1.5.0 asks
the sender for SH by remote AT from inside its own reader thread, so it cannot read the
answer and always waits its 4 s timeout; the emulator does answer remote AT, which
test_link_emulator checks frame by frame.)"""

from __future__ import annotations

from typing import Iterator

import pytest
from digi.xbee.devices import RemoteXBeeDevice, XBeeDevice
from digi.xbee.exception import TransmitException
from digi.xbee.models.address import XBee64BitAddress
from digi.xbee.models.protocol import XBeeProtocol

from host.channel import Channel
from host.link_emulator import LinkEmulator

A_ADDR = "0013A20040A1B201"
B_ADDR = "0013A20040A1B202"


def _open(path: str) -> XBeeDevice:
    # 8N2, as on a real S1 module at BD 7 (it runs at 111,111): the emulator times a PC's bytes so
    d = XBeeDevice(path, 115200, stop_bits=2)
    d.open()
    return d


@pytest.fixture(params=[1, 2], ids=["api1", "api2"])
def devices(request: pytest.FixtureRequest) -> Iterator[tuple[XBeeDevice, XBeeDevice, LinkEmulator]]:
    emu = LinkEmulator(channel=Channel(seed=1), api_mode=request.param)
    emu.start()
    da = db = None
    try:
        da, db = _open(emu.endpoints["a"]), _open(emu.endpoints["b"])
        yield da, db, emu
    finally:
        for d in (da, db):
            if d is not None and d.is_open():
                d.close()
        emu.stop()


def test_open_reads_s1_identity(devices: tuple) -> None:
    da, db, emu = devices
    assert da.get_protocol() == XBeeProtocol.RAW_802_15_4
    assert str(da.get_64bit_addr()) == A_ADDR and str(db.get_64bit_addr()) == B_ADDR
    assert da.get_node_id() == "XBEE-A" and db.get_node_id() == "XBEE-B"
    assert da.get_parameter("CH") == b"\x0c"


def test_data_both_ways_broadcast_and_unicast64(devices: tuple) -> None:
    da, db, emu = devices
    da.send_data_broadcast(b"hello \x7e\x7d\x11\x13")
    m = db.read_data(2)
    assert bytes(m.data) == b"hello \x7e\x7d\x11\x13" and m.is_broadcast
    assert str(m.remote_device.get_64bit_addr()) == A_ADDR
    st = da.send_data(RemoteXBeeDevice(da, XBee64BitAddress.from_hex_string(B_ADDR)), b"to B")
    assert st.transmit_status.code == 0
    m = db.read_data(2)
    assert bytes(m.data) == b"to B" and not m.is_broadcast
    db.send_data(RemoteXBeeDevice(db, XBee64BitAddress.from_hex_string(A_ADDR)), b"back to A")
    m = da.read_data(2)
    assert bytes(m.data) == b"back to A" and str(m.remote_device.get_64bit_addr()) == B_ADDR
    c = emu.counters()
    assert c["channel"]["delivered"] == 3 and c["a"]["rx_frames"] == 1 and c["b"]["rx_frames"] == 2


def test_lost_frames_raise_transmit_exception() -> None:
    with LinkEmulator(channel=Channel(seed=3, loss=1.0)) as emu:
        da = _open(emu.endpoints["a"])
        try:
            with pytest.raises(TransmitException) as exc:
                da.send_data(RemoteXBeeDevice(da, XBee64BitAddress.from_hex_string(B_ADDR)), b"lost")
            assert exc.value.status.code == 1  # no ACK after 1 + 3 retries
            assert emu.counters()["channel"]["attempts"] == 4
        finally:
            da.close()
