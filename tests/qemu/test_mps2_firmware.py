"""The mps2-an385 firmware under QEMU, through its two UARTs, as a host sees the board.

Each test boots a fresh QEMU (erased slots: the built-in default table, one tap of gain 1.0 at
delay 0, qualify 0, flags NO_DRIVE: it does not drive, the output stays 0) and talks the serial protocol of host.wire on UART0 and
XBee API frames on UART1. The XBee frames and the reference convolution are built here,
independently of the firmware and of host.xbee.
"""
from __future__ import annotations

import time

import pytest

from hil.host_stalls import StallMonitor
from host import table, wire

#: The future-output ring of this board's build (wire.json boards[].ring_ticks).
BOARD_RING_TICKS = next(b for b in wire.SPEC["boards"] if b["name"] == "MPS2_AN385")["ring_ticks"]

pytestmark = pytest.mark.qemu

TICK_S = 0.005


def xbee_frame(frame_data: bytes, api_mode: int = 2, corrupt_checksum: bool = False) -> bytes:
    """An XBee API frame: 0x7E, length (big endian), frame data, checksum; mode 2 escapes."""
    check = 0xFF - (sum(frame_data) & 0xFF)
    if corrupt_checksum:
        check ^= 0x01
    body = len(frame_data).to_bytes(2, "big") + frame_data + bytes([check])
    if api_mode == 2:
        out = bytearray()
        for b in body:
            if b in (0x7E, 0x7D, 0x11, 0x13):
                out += bytes([0x7D, b ^ 0x20])
            else:
                out.append(b)
        body = bytes(out)
    return b"\x7e" + body


def rx16(seq: int, value: int, **kw: bool) -> bytes:
    """RX16 (0x81): source 0x1234, RSSI 40, options 0, the joystick payload as RF data."""
    return xbee_frame(bytes([0x81, 0x12, 0x34, 40, 0x00]) + wire.encode_joystick(seq, value), **kw)


#: The 64-bit source of rx64's frames: the remote the board is paired with in the radio test.
REMOTE64 = 0x0013A20040A1B2C3


def rx64(seq: int, value: int, **kw: bool) -> bytes:
    """RX64 (0x80): the 64-bit source REMOTE64, RSSI 40, options 0, the joystick payload."""
    return xbee_frame(bytes([0x80]) + REMOTE64.to_bytes(8, "big") + bytes([40, 0x00])
                      + wire.encode_joystick(seq, value), **kw)


def accepted_inputs(inputs: dict[int, int], qualify: int) -> dict[int, int | None]:
    """The gate's accepted input: a nonzero run passes from its ``qualify``-th tick on, a zero at once.

    ``inputs`` maps tick -> input (telemetry); ticks before the first are 0 (the board was
    idle). A value is None when a missing tick (a dropped sample) leaves it undecided: a run
    whose start is not known and that is not yet ``qualify`` ticks long here.
    """
    first, last = min(inputs), max(inputs)
    out: dict[int, int | None] = {}
    n = first
    while n <= last:
        if n not in inputs or inputs[n] == 0:
            out[n] = inputs.get(n)
            n += 1
            continue
        start = n
        while n <= last and inputs.get(n, 0) != 0:
            n += 1
        before_known = start == first or (start - 1) in inputs
        for k in range(start, n):
            if k - start + 1 >= qualify:
                out[k] = inputs[k]
            else:
                out[k] = 0 if before_known else None
    return out


def reference_output(accepted: dict[int, int | None], n: int, delays: list[int], gains: list[int]) -> int | None:
    """y[n] = floor((sum g_i * a[n - d_i] + 2^14) / 2^15), a = accepted input (0 before the data).

    Returns None when a needed input is missing or undecided.
    """
    first = min(accepted)
    acc = 0
    for d, g in zip(delays, gains):
        k = n - d
        if k < first:
            continue
        v = accepted.get(k)
        if v is None:
            return None
        acc += g * v
    return (acc + (1 << 14)) >> 15


def test_reference_gates_runs() -> None:
    raw = {0: 0, 1: 5, 2: 5, 3: 0, 4: 7, 5: 7, 6: 7, 7: 0, 9: 3, 10: 0}
    acc = accepted_inputs(raw, qualify=3)
    assert [acc[k] for k in range(8)] == [0, 0, 0, 0, 0, 0, 7, 0]
    assert acc[8] is None and acc[9] is None  # next to a missing tick: undecided
    assert reference_output(acc, 7, [0, 1], [16384, 16384]) == 7 // 2 + 1  # (0 + 7) / 2 = 3.5 -> 4
    assert reference_output(acc, 10, [0, 1], [16384, 16384]) is None


def collect_until_stopped(board, timeout_s: float = 4.0) -> None:
    """Collect telemetry until the last sample shows the net at rest (QUALIFY, input and output 0).

    The time this takes on the guest is fixed (watchdog + qualify + shaper); on a busy host QEMU
    may deliver those ticks late, so wait for them instead of sleeping a fixed time.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        board.collect(0.1)
        last = board.telemetry[-1] if board.telemetry else None
        if last and (last["input"], last["output"], wire.STATE_NAMES[last["state"]]) == (0, 0, "QUALIFY"):
            return


def wait_status(board, done, timeout_s: float = 4.0) -> dict:
    """STATUS repeated until ``done(status)`` or the timeout; returns the last STATUS."""
    deadline = time.monotonic() + timeout_s
    status = board.request("STATUS")
    while not done(status) and time.monotonic() < deadline:
        time.sleep(0.05)
        status = board.request("STATUS")
    return status


def commit_table(board, img: bytes) -> dict:
    """WRITE_TABLE in one chunk, COMMIT, then wait until the table is in force; returns STATUS."""
    assert board.request("WRITE_TABLE", offset=0, data=img)["status"] == wire.ERRORS["OK"]
    commit = board.request("COMMIT", length=len(img), crc32=table.table_crc(img))
    assert commit["status"] == wire.ERRORS["OK"], wire.error_name(commit["status"])
    sequence = table.decode_table(img)["sequence"]
    deadline = time.monotonic() + 2.0
    status = board.request("STATUS")
    while (status["pending"] or status["active_sequence"] != sequence) and time.monotonic() < deadline:
        status = board.request("STATUS")
    assert (status["pending"], status["active_sequence"]) == (0, sequence)
    return status


def test_info_reports_the_board(board) -> None:
    info = board.request("INFO")
    assert info["status"] == wire.ERRORS["OK"]
    assert wire.BOARD_NAMES[info["board"]] == "MPS2_AN385"
    assert info["tick_us"] == 5000
    assert info["protocol_version"] == wire.SPEC["protocol_version"]
    assert info["max_taps"] == 32 and info["ring_ticks"] == BOARD_RING_TICKS
    n, taps = info["max_tables"], info["set_max_taps"]     # the largest table or table set
    assert info["table_max_bytes"] == max(table.table_size(info["max_taps"]),
                                          table.set_size([1] * (n - 1) + [taps - (n - 1)]))
    assert info["radio_api_mode"] == 2      # CRANE_XBEE_API_MODE's default


def test_status_ticks_advance_at_5_ms(board) -> None:
    with StallMonitor(board.process.pid, TICK_S) as monitor:
        t0 = time.monotonic()
        first = board.request("STATUS")
        t1 = time.monotonic()
        time.sleep(0.6)
        t2 = time.monotonic()
        second = board.request("STATUS")
        t3 = time.monotonic()
    stalls = monitor.result()
    assert stalls is not None, "the emulator's CPU waits could not be read (/proc/PID/task/*/schedstat)"
    assert first["active_slot"] == 0xFF  # erased slots: the built-in table
    assert wire.STATE_NAMES[second["state"]] == "QUALIFY"
    delta = second["tick"] - first["tick"]
    # The two device reads happened within [t2 - t1, t3 - t0] of each other, and QEMU's virtual
    # clock is the host clock (no -icount): at most one tick per 5 ms of that, plus the tick in
    # progress at the first read.
    assert delta <= (t3 - t0) / TICK_S + 1, f"{delta} ticks in at most {t3 - t0:.3f} s"
    # Fewer by the ticks the host made QEMU lose: SysTicks that fall due while QEMU waits for a
    # CPU merge into one (a wait of w loses up to w / 5 ms of them: measured, all QEMU's threads
    # summed), and SysTicks that fall due while QEMU's timer thread is late for other reasons
    # (seen on an idle 2-core host: 107 of at least 109 ticks), which no counter shows. The
    # period itself is checked exactly, in virtual time, by the -icount self-test (ctest); this
    # test checks that the tick runs in host time at all and not at a wrong period: a clock or
    # reload error is at least a factor of 2 (10 ms), so at least half the ticks the measured
    # waits leave must have come.
    lost_max = stalls.wait_s / TICK_S
    assert delta >= ((t2 - t1) / TICK_S - lost_max) / 2 - 1, (
        f"{delta} ticks in at least {t2 - t1:.3f} s, QEMU waited {stalls.wait_s:.3f} s for a CPU")


def test_malformed_frames_are_dropped_and_counted(board) -> None:
    board.request("RESET_COUNTERS")
    good = wire.encode_request("STATUS", 77)
    bad_crc = good[:-1] + bytes([good[-1] ^ 0xFF])
    bad_len = b"\x7e\x01\x05\x00\x00\x00"
    board.proto.write(bad_crc + bad_len + b"\x00\x13garbage")
    status = board.request("STATUS")
    assert status["serial_dropped"] >= 2
    assert board.request("INFO")["status"] == wire.ERRORS["OK"]


def test_joystick_input_shows_in_telemetry(board) -> None:
    assert board.request("TELEMETRY", enable=1, decimation=1)["status"] == wire.ERRORS["OK"]
    sent: list[tuple[float, float]] = []  # per JOYSTICK: host time before the request, after the reply
    with StallMonitor(board.process.pid, TICK_S) as monitor:
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            before = time.monotonic()
            assert board.request("JOYSTICK", value=10000)["status"] == wire.ERRORS["OK"]
            sent.append((before, time.monotonic()))
            board.collect(0.02)
        collect_until_stopped(board)  # the 100 ms link watchdog zeroes the input
    stalls = monitor.result()
    assert stalls is not None, "the emulator's CPU waits could not be read (/proc/PID/task/*/schedstat)"
    status = board.request("STATUS")
    board.request("TELEMETRY", enable=0, decimation=1)
    samples = board.telemetry
    moving = [s for s in samples if s["input"] == 10000]
    # How many ticks must show the input, derived from what happened: sample k reached the board
    # within [before_k, after_k], so at least before_{k+1} - after_k before sample k+1; the board
    # holds a sample for the default table's link timeout (100 ms = 20 ticks) and runs at least
    # floor(gap / 5 ms) ticks in a gap, fewer only by the ticks lost while QEMU waited for a CPU
    # (at most its measured wait / 5 ms).
    hold_ticks = 20
    gaps_s = [max(0.0, b1 - a0) for (_, a0), (b1, _) in zip(sent, sent[1:])]
    want = sum(min(int(g / TICK_S), hold_ticks) for g in gaps_s) + hold_ticks - stalls.wait_s / TICK_S
    assert len(moving) >= want, (f"only {len(moving)} samples with the joystick input, at least {want:.1f} "
                                 f"expected ({len(sent)} JOYSTICKs, QEMU waited {stalls.wait_s:.3f} s)")
    assert all(s["output"] == 0 for s in samples), "the built-in default table (NO_DRIVE) must not drive"
    ticks = [s["tick"] for s in samples]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), "telemetry must have no gaps"
    assert status["telemetry_dropped"] == 0
    assert samples[-1]["input"] == 0 and samples[-1]["output"] == 0
    assert status["link_losses"] >= 1
    assert status["output"] == 0


def test_write_commit_table_and_shape(board) -> None:
    delays, gains, qualify = [0, 7, 19], [9000, 15000, 8768], 201
    # Link timeout 200 ticks (1 s, the longest validation allows): a busy host pausing between
    # JOYSTICK requests does not break the activation into pieces; the qualify time must be
    # longer (one frame held for the timeout is no move), so the move starts after 1 s.
    img = table.encode_table(delays, gains, qualify_ticks=qualify, deadband_q15=0,
                             link_timeout_ticks=200, sequence=5)
    assert sum(gains) == 32768
    # A COMMIT whose CRC does not match the staged bytes is refused, nothing changes.
    board.request("WRITE_TABLE", offset=0, data=img)
    refused = board.request("COMMIT", length=len(img), crc32=table.table_crc(img) ^ 1)
    assert refused["status"] == wire.ERRORS["COMMIT_MISMATCH"]
    # Two chunks, then a matching COMMIT: slot A, sequence 5.
    for off in (0, 30):
        chunk = img[off:off + 30] if off == 0 else img[off:]
        rep = board.request("WRITE_TABLE", offset=off, data=chunk)
        assert rep["status"] == wire.ERRORS["OK"] and rep["offset"] == off and rep["length"] == len(chunk)
    commit = board.request("COMMIT", length=len(img), crc32=table.table_crc(img))
    assert (commit["status"], commit["slot"], commit["sequence"]) == (wire.ERRORS["OK"], 0, 5)
    deadline = time.monotonic() + 2.0
    status = board.request("STATUS")
    while (status["pending"] or status["active_sequence"] != 5) and time.monotonic() < deadline:
        status = board.request("STATUS")
    assert (status["pending"], status["active_slot"], status["active_sequence"]) == (0, 0, 5)
    back = board.request("READ_TABLE", which=0, offset=0, length=len(img))
    assert back["data"] == img

    board.request("TELEMETRY", enable=1, decimation=1)
    board.collect(0.05)
    # until the move is accepted (201 ticks) and fully delivered (+19): on a loaded host QEMU
    # runs fewer ticks than the wall clock says, so wait for them rather than a fixed time
    end = time.monotonic() + 15.0
    held_output = 0
    while time.monotonic() < end:
        board.request("JOYSTICK", value=16000)
        board.collect(0.02)
        held_output = board.request("STATUS")["output"]
        if held_output == 16000:
            for _ in range(5):   # a few more held ticks
                board.request("JOYSTICK", value=16000)
                board.collect(0.02)
            break
    board.collect(1.0)
    collect_until_stopped(board)  # release by the watchdog (1 s), then the shaper's 19 ticks
    board.request("TELEMETRY", enable=0, decimation=1)
    samples = {s["tick"]: s for s in board.telemetry}
    accepted = accepted_inputs({n: s["input"] for n, s in samples.items()}, qualify)
    checked = 0
    for n, s in samples.items():
        want = reference_output(accepted, n, delays, gains)
        if want is not None:
            assert s["output"] == want, f"tick {n}: output {s['output']}, reference {want}"
            checked += 1
    assert checked >= 100, f"only {checked} telemetry samples could be checked"
    assert held_output == 16000, "a held input must come out exactly (unity DC gain)"
    assert all(abs(s["output"]) <= 16000 for s in samples.values())
    assert max(s["output"] for s in samples.values()) == 16000
    last = samples[max(samples)]
    assert last["output"] == 0 and wire.STATE_NAMES[last["state"]] == "QUALIFY"


def test_xbee_frames_on_uart1_move_the_output(board) -> None:
    # An identity table (output = input) with a 300 ms link timeout, so that a busy host pausing
    # between radio frames does not trip the watchdog in the middle of the test.
    commit_table(board, table.encode_table([0], [32768], qualify_ticks=0, link_timeout_ticks=60, sequence=3))
    # only the paired remote drives: pair with REMOTE64 and start its session (one sample at rest,
    # seq 0, which the main loop writes to the pairing record before the session drives)
    assert board.request("PAIR_SET", addr64=REMOTE64)["status"] == wire.ERRORS["OK"]
    board.radio.write(rx64(0, 0))
    deadline = time.monotonic() + 4.0
    while not board.request("PAIR_GET")["session_known"]:
        assert time.monotonic() < deadline, "the remote's session was never written"
        time.sleep(0.05)
    board.request("RESET_COUNTERS")
    value = 0x137D  # little-endian bytes 0x7D 0x13: both need API-mode-2 escapes
    # The watchdog trips after 60 ticks without a sample. QEMU's clock is the host's, so in a
    # host gap of g seconds the board runs at most g / 5 ms + 1 ticks: a gap shorter than
    # (60 - 1) ticks between two frames cannot trip it; a longer one (a host that held this test
    # up) may. `may_trip` counts those, so the expected link losses come from what happened.
    trip_s = (60 - 1) * TICK_S
    writes: list[float] = []

    def may_trip(until: float) -> int:
        times = writes + [until]
        return sum(1 for a, b in zip(times, times[1:]) if b - a >= trip_s)

    seq = 0
    end = time.monotonic() + 0.4
    while time.monotonic() < end:
        seq += 1
        board.radio.write(rx64(seq, value))
        writes.append(time.monotonic())
        time.sleep(0.02)
    status = board.request("STATUS")
    if may_trip(time.monotonic()) == 0:
        assert (status["input"], status["output"]) == (value, value)
    else:
        assert (status["input"], status["output"]) in ((value, value), (0, 0))
    assert status["radio_dropped"] == 0 and status["radio_seq_gaps"] == 0

    board.radio.write(rx64(seq + 1, value, corrupt_checksum=True))  # dropped
    board.radio.write(rx16(seq + 1, 30000))  # an RX16 frame: no 64-bit source, foreign
    seq += 6  # a jump: seq+1 .. seq+5 never arrive as valid samples
    board.radio.write(rx64(seq, value))
    writes.append(time.monotonic())
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        seq += 1
        board.radio.write(rx64(seq, -12000))
        writes.append(time.monotonic())
        time.sleep(0.02)
    status = board.request("STATUS")
    if may_trip(time.monotonic()) == 0:
        assert (status["input"], status["output"]) == (-12000, -12000)
    else:
        assert (status["input"], status["output"]) in ((-12000, -12000), (0, 0))
    assert status["radio_dropped"] == 1
    assert status["radio_seq_gaps"] == 1
    assert status["radio_foreign"] == 1 and status["radio_stale"] == 0

    # No radio: the 300 ms watchdog stops the crane.
    status = wait_status(board, lambda st: (st["input"], st["output"]) == (0, 0))
    assert (status["input"], status["output"]) == (0, 0)
    # one loss at the end, plus at most one per host gap long enough to trip the watchdog
    assert 1 <= status["link_losses"] <= 1 + may_trip(writes[-1])
    # a paired board refuses the bench JOYSTICK; unpaired again for the other tests
    assert board.request("JOYSTICK", value=1000)["status"] == wire.ERRORS["PAIRED"]
    assert board.request("PAIR_CLEAR")["status"] == wire.ERRORS["OK"]
