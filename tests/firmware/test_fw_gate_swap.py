"""The gate across table swaps (issue 13): a table change while the stick is held never lets a
run skip its qualify time. A table with NO_DRIVE accepts nothing and keeps no run: when a
driving table follows it, the held stick starts a new run that waits its full qualify time.
Everything through the native board library; ticks counted, never wall time."""
from __future__ import annotations

from hil.firmware import Firmware
from host import table as tb
from host import wire

ONE = 32768
Q = 5          # qualify ticks of every table here
TIMEOUT = 4    # link timeout ticks (< Q, as the validator requires): the stick is re-sent every tick
HELD = 1000


def _commit(fw: Firmware, sequence: int, flags: int = 0) -> None:
    """WRITE_TABLE + COMMIT of a one-tap table (output = accepted input), without ticking."""
    t = tb.encode_table([0], [ONE], qualify_ticks=Q, link_timeout_ticks=TIMEOUT, sequence=sequence,
                        sample_period_us=fw.tick_us, flags=flags)
    _, info = fw.request("INFO")
    rep = tb.send_table(lambda name, **f: fw.request(name, **f)[1], t, int(info["chunk_max_bytes"]))
    assert rep["status"] == 0, rep


def _held_ticks(fw: Firmware, n: int) -> list[int]:
    """``n`` ticks with the bench stick held at HELD (sent before every tick)."""
    out = []
    for _ in range(n):
        assert fw.request("JOYSTICK", value=HELD)[1]["status"] == 0
        out.append(fw.tick())
    return out


def _until_active(fw: Firmware, sequence: int) -> None:
    for _ in range(50):
        if fw.active_sequence == sequence and not fw.pending:
            return
        _held_ticks(fw, 1)
    raise AssertionError(f"table {sequence} not in force")


def test_a_driving_table_after_no_drive_makes_the_held_stick_wait_its_qualify_time():
    fw = Firmware()
    seq = fw.active_sequence + 1
    _commit(fw, seq)
    _until_active(fw, seq)
    assert _held_ticks(fw, Q + 3)[-1] == HELD          # the run qualified and drives

    _commit(fw, seq + 1, wire.TABLE_FLAGS["NO_DRIVE"])  # the stick still held
    _until_active(fw, seq + 1)
    assert _held_ticks(fw, 3) == [0, 0, 0]              # NO_DRIVE: nothing moves

    _commit(fw, seq + 2)                                # a driving table again, stick held
    for _ in range(50):
        if fw.active_sequence == seq + 2 and not fw.pending:
            break
        assert _held_ticks(fw, 1) == [0]
    # a new run under the new table, from the swap's tick (the last above, output 0): Q - 1
    # ticks of nothing in all, the held value from the run's Q-th tick
    assert _held_ticks(fw, Q + 2) == [0] * (Q - 2) + [HELD] * 4
