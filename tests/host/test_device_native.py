"""host.device against the native board (crane_fw_native on a pty): every command, and
rejections that leave the table in force unchanged."""
from __future__ import annotations

import time

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from host import wire
from host.device import TABLE_ACTIVE, TABLE_STAGING, Device, DeviceRejected
from host.emulated import start_native
from host.table import decode_table, encode_table, table_crc, table_size


@pytest.fixture(scope="module")
def board():
    b = start_native()
    yield b
    b.close()


@pytest.fixture
def dev(board):
    with Device(board.port) as d:
        yield d


def good_table(tick_us: int, sequence: int) -> bytes:
    return encode_table([0, 40, 80], [8192, 16384, 8192], sample_period_us=tick_us, qualify_ticks=80,
                        deadband_q15=0, link_timeout_ticks=20, sequence=sequence)


def test_info_describes_the_native_build(dev):
    info = dev.info()
    assert info["protocol_version"] == wire.SPEC["protocol_version"]
    assert info["board"] == wire.BOARDS["NATIVE"]
    assert info["tick_us"] > 0 and info["max_taps"] >= 1 and info["ring_ticks"] >= 2
    assert info["table_max_bytes"] >= table_size(info["max_taps"])
    assert 1 <= info["chunk_max_bytes"]
    assert info["radio_api_mode"] == 2      # crane_fw_native's default (--api-mode)


def test_write_read_back_commit_becomes_active(dev):
    info, st = dev.info(), dev.status()
    seq = st["active_sequence"] + 1
    table = good_table(info["tick_us"], seq)
    done: list[int] = []
    dev.write_table(table, progress=lambda d, total: done.append(d))
    assert done[-1] == len(table)
    assert dev.read_table(TABLE_STAGING, len(table)) == table
    reply = dev.commit(len(table), table_crc(table))
    assert reply["sequence"] == seq and reply["slot"] in (0, 1)
    st = _wait_in_force(dev, seq)
    assert st["active_slot"] == reply["slot"]
    assert dev.read_table(TABLE_ACTIVE) == table          # read to the end of the table
    assert decode_table(dev.read_table(TABLE_ACTIVE))["delays_ticks"] == [0, 40, 80]


def _unchanged(dev, before):
    st = dev.status()
    assert (st["active_sequence"], st["active_slot"]) == before[:2]
    assert dev.read_table(TABLE_ACTIVE) == before[2]


def _table_in_a_slot(dev) -> None:
    """Commit a good table unless one from a flash slot is in force already: the sequence check
    compares with a slot's table (the built-in default has none), so the rejections below must
    not depend on an earlier test having committed one."""
    st = dev.status()
    if st["active_slot"] in (0, 1):
        return
    seq = st["active_sequence"] + 1
    table = good_table(dev.info()["tick_us"], seq)
    dev.write_table(table)
    dev.commit(len(table), table_crc(table))
    _wait_in_force(dev, seq)


def _wait_in_force(dev, seq: int) -> dict:
    """The status once the table of sequence seq is in force and nothing is pending (5 s at most)."""
    deadline = time.monotonic() + 5
    while (st := dev.status())["active_sequence"] != seq or st["pending"]:
        assert time.monotonic() < deadline, st
        time.sleep(0.02)
    return st


def _state(dev):
    st = dev.status()
    return st["active_sequence"], st["active_slot"], dev.read_table(TABLE_ACTIVE)


@pytest.mark.parametrize("mutate, error", [
    (lambda tick, seq: encode_table([0, 40], [16384, 16384], sample_period_us=tick + 1, sequence=seq),
     "BAD_PERIOD"),
    (lambda tick, seq: encode_table([0, 40], [16384, 16383], sample_period_us=tick, sequence=seq),
     "BAD_GAIN_SUM"),
    (lambda tick, seq: encode_table([0, 40, 40], [10000, 10000, 12768], sample_period_us=tick, sequence=seq),
     "BAD_DELAYS"),
    (lambda tick, seq: encode_table([0, 40], [16384, 16384], sample_period_us=tick, sequence=seq - 1),
     "BAD_SEQUENCE"),
])
def test_commit_rejections_leave_the_table_in_force(dev, mutate, error):
    _table_in_a_slot(dev)
    before = _state(dev)
    table = mutate(dev.info()["tick_us"], before[0] + 1)
    dev.write_table(table)
    with pytest.raises(DeviceRejected) as e:
        dev.commit(len(table), table_crc(table))
    assert e.value.name == error and e.value.code == wire.ERRORS[error]
    _unchanged(dev, before)


def test_commit_with_a_wrong_crc_is_refused(dev):
    before = _state(dev)
    table = good_table(dev.info()["tick_us"], before[0] + 1)
    dev.write_table(table)
    with pytest.raises(DeviceRejected) as e:
        dev.commit(len(table), table_crc(table) ^ 1)
    assert e.value.name == "COMMIT_MISMATCH"
    _unchanged(dev, before)


def test_commit_naming_another_table_is_refused(dev):
    # COMMIT names the staged table by its own CRC: a valid CRC of a different table (the host
    # meant another one; the staged bytes are not it) must not be programmed
    before = _state(dev)
    tick = dev.info()["tick_us"]
    staged = good_table(tick, before[0] + 1)
    meant = encode_table([0, 40, 80], [16384, 8192, 8192], sample_period_us=tick, qualify_ticks=80,
                         deadband_q15=0, link_timeout_ticks=20, sequence=before[0] + 1)
    assert len(meant) == len(staged) and meant != staged
    dev.write_table(staged)
    with pytest.raises(DeviceRejected) as e:
        dev.commit(len(staged), table_crc(meant))
    assert e.value.name == "COMMIT_MISMATCH"
    _unchanged(dev, before)


def test_a_table_with_more_taps_than_the_build_is_refused(dev):
    before = _state(dev)
    info = dev.info()
    n = info["max_taps"] + 1
    gains = [32768 // n] * n
    gains[0] += 32768 - sum(gains)
    table = encode_table(list(range(0, 2 * n, 2)), gains, sample_period_us=info["tick_us"],
                         qualify_ticks=0, sequence=before[0] + 1)
    with pytest.raises(DeviceRejected) as e:
        if len(table) > info["table_max_bytes"]:
            dev.write_table(table)        # the chunk that would overflow the staging buffer
        else:                             # it fits the staging buffer of a table set: COMMIT refuses it
            dev.write_table(table)
            dev.commit(len(table), table_crc(table))
    assert (e.value.command, e.value.name) in (("WRITE_TABLE", "BAD_OFFSET"), ("COMMIT", "TOO_MANY_TAPS"))
    assert (e.value.command == "COMMIT") == (len(table) <= info["table_max_bytes"])
    _unchanged(dev, before)


def test_telemetry_stream_reaches_the_callback(board):
    samples: list[dict] = []
    with Device(board.port, on_telemetry=samples.append) as dev:
        dev.telemetry(True, decimation=2)
        dev.poll(0.3)
        dev.telemetry(False)
        dev.poll(0.05)
        n = len(samples)
        dev.poll(0.1)
        assert len(samples) == n                           # stopped
    assert n >= 5
    ticks = [s["tick"] for s in samples]
    assert all(s["frame"] == "TELEMETRY_SAMPLE" for s in samples)
    assert all(b > a for a, b in zip(ticks, ticks[1:]))


def test_joystick_and_reset_counters(dev):
    dev.joystick(0)
    dev.reset_counters()
    st = dev.status()
    assert st["spurious"] == 0 and st["link_losses"] == 0 and st["serial_dropped"] == 0
    t0 = st["tick"]
    time.sleep(0.05)
    assert dev.status()["tick"] > t0                      # the tick keeps running


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(data=st.binary(min_size=1, max_size=156), chunk=st.integers(1, 64))
def test_staging_round_trip_of_any_bytes(board, data, chunk):
    """WRITE_TABLE stores any bytes (it does not judge them) and READ_TABLE of the staging
    buffer gives them back, across chunk boundaries; the table in force does not move."""
    with Device(board.port, max_chunk_bytes=chunk) as dev:
        assume(len(data) <= dev.info()["table_max_bytes"])
        before = dev.status()["active_sequence"]
        sizes: list[int] = []
        dev.write_table(data, progress=lambda done, total: sizes.append(done))
        assert dev.read_table(TABLE_STAGING) == data
        assert dev.status()["active_sequence"] == before
    assert len(sizes) == -(-len(data) // chunk)              # ceil: one frame per chunk
