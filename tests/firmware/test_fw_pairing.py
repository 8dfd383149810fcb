"""Only the paired remote drives the crane (issue 13): pairing, broadcasts, replay and staleness,
the bench JOYSTICK of a paired board, the pairing record under power cuts, COMMIT after sequence
0xFFFFFFFF. Everything runs through the native board library (hil.firmware.Firmware), ticks
counted, never wall time."""
from __future__ import annotations

import numpy as np
import pytest

from hil.firmware import PAIR_SLOT_BYTES, REMOTE64, Firmware
from host import table as tb
from host import wire
from host import xbee

ONE = 32768
ROGUE64 = 0x0013A20040BADBAD
ENABLE = wire.JOY_FLAGS["ENABLE"]
PAIRED_FLAG = {f["name"]: 1 << f["bit"] for f in wire.SPEC["radio"]["pairing_flags"]}["PAIRED"]


def _board(**kw) -> Firmware:
    """A board with a one-tap table (output = input, qualify 0, link timeout 20 ticks), paired
    with REMOTE64, its session 1 started."""
    fw = Firmware(**kw)
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20)
    fw.pair()
    return fw


def test_rogue_transmitter_moves_nothing_200_of_200():
    """A second transmitter on the same channel and PAN, unicast to the board with its own
    64-bit address and a valid payload every tick (a newer session, a newer seq), moves nothing
    in 200 of 200 ticks - alone, and beside the real joystick, whose output stays in force."""
    fw = _board()
    out = []
    for k in range(200):
        fw.radio_sample(k, 30000, src64=ROGUE64, session=7)
        out.append(fw.tick())
    assert out == [0] * 200
    c = fw.counters
    assert c["radio_foreign"] == 200 and c["radio_samples"] == 0
    # beside the real joystick (8000) the rogue's 30000 never shows
    out = []
    for k in range(200):
        fw.radio_sample(k, 8000)
        fw.radio_sample(1000 + k, 30000, src64=ROGUE64, session=7)
        out.append(fw.tick())
    assert out == [8000] * 200
    assert fw.counters["radio_foreign"] == 400 and fw.counters["radio_samples"] == 200


def test_unpaired_board_takes_no_radio_input():
    """A new board (erased pairing records) is unpaired: no radio sample moves it, each counted
    foreign; the bench JOYSTICK still works (nothing claims the input)."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20)
    assert fw.pair_get()["paired"] == 0 and fw.pair_get()["record_slot"] == 0xFF
    out = []
    for k in range(50):
        fw.radio_sample(k, 20000)
        out.append(fw.tick())
    assert out == [0] * 50 and fw.counters["radio_foreign"] == 50
    assert fw.request("JOYSTICK", value=1500)[1]["status"] == 0
    assert fw.tick() == 1500


@pytest.mark.parametrize("options", [xbee.RX_OPT_ADDRESS_BROADCAST, xbee.RX_OPT_PAN_BROADCAST,
                                     xbee.RX_OPT_ADDRESS_BROADCAST | xbee.RX_OPT_PAN_BROADCAST])
def test_broadcasts_move_nothing(options):
    """Address- and PAN-broadcast frames are dropped even from the paired remote (every crane
    of the PAN would hear them), counted in radio_broadcast."""
    fw = _board()
    out = []
    for k in range(100):
        fw.radio_sample(k, 25000, options=options)
        out.append(fw.tick())
    assert out == [0] * 100
    assert fw.counters["radio_broadcast"] == 100 and fw.counters["radio_samples"] == 0
    assert wire.SPEC["radio"]["rx_options"][0]["bit"] == 1   # 0x02, pinned to the platform fact


def test_rx16_frames_move_nothing():
    """RX16 frames carry no 64-bit source (the 16-bit MY is a setting anyone can copy): foreign."""
    fw = _board()
    out = []
    for k in range(50):
        fw.radio_sample(k, 25000, rx64=False)
        out.append(fw.tick())
    assert out == [0] * 50 and fw.counters["radio_foreign"] == 50


def test_one_old_frame_repeated_does_not_hold_the_crane():
    """The audit's case: one old frame repeated every 10 ticks kept the crane at full speed for
    20,000 ticks with 0 link losses. Now the repeats are stale, do not feed the watchdog, and
    the crane stops at the link timeout (20 ticks) after the last fresh sample."""
    fw = _board()
    for k in range(10):
        fw.radio_sample(k, 32767)
        fw.tick()
    assert fw.output == 32767
    out = np.zeros(20000, dtype=np.int16)
    for n in range(20000):
        if n % 10 == 0:
            fw.radio_sample(9, 32767)          # the last frame, again
        out[n] = fw.tick()
    # the last fresh sample came before tick 0 here; the input reads 0 from the 20th tick on
    assert (out[:19] == 32767).all() and (out[19:] == 0).all()
    assert fw.counters["link_losses"] == 1 and fw.counters["radio_stale"] == 2000


def test_sequence_window_and_wrap():
    """Within a session a sample must be newer than the last (serial-number arithmetic mod
    2^16): the wrap 0xFFFF -> 0 is newer, a sample 2^15 or more behind is stale."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20)
    fw.pair(before=0xFFFE)
    fw.radio_sample(0xFFFF, 100)
    fw.radio_sample(0x0000, 200)
    fw.tick()
    assert fw.output == 200 and fw.counters["radio_stale"] == 0
    fw.radio_sample(0x8000, 300)    # exactly 2^15 ahead of 0: not newer
    fw.radio_sample(0x7FFF, 400)    # 2^15 - 1 ahead: newer (a gap)
    fw.tick()
    assert fw.output == 400 and fw.counters["radio_stale"] == 1 and fw.counters["radio_seq_gaps"] == 1


def _record(fw: Firmware, k: int, value: int) -> bytes:
    """The radio bytes of sample k of the remote's session 1 (as a sniffer records them)."""
    return xbee.encode_frame(xbee.Rx64(src64=REMOTE64, rssi=0x28, options=0,
                                       data=wire.encode_joystick(k, value, session=1)).to_bytes(),
                             api_mode=2)


def test_replayed_recording_moves_nothing_also_after_reboots():
    """A recording of a real session (frames captured off the air), sent again later: while the
    session runs, after the remote restarted (a new session), and after the board rebooted, it
    moves nothing in any tick - each replayed sample counted stale."""
    fw = _board()
    rec = [_record(fw, k, 20000) for k in range(200)]
    out = []
    for frame in rec:                          # the live session, recorded
        fw.radio_bytes(frame)
        out.append(fw.tick())
    assert out == [20000] * 200
    for _ in range(40):                        # the operator lets go; the crane stops
        fw.radio_bytes(xbee.encode_frame(xbee.Rx64(src64=REMOTE64, rssi=0x28, options=0,
                                                   data=wire.encode_joystick(200, 0, session=1)).to_bytes()))
        fw.tick()
    fw.tick_many(40)
    assert fw.output == 0

    def replay(board: Firmware) -> list[int]:
        y = []
        for frame in rec:
            board.radio_bytes(frame)
            board.poll()
            y.append(board.tick())
        return y

    stale0 = fw.counters["radio_stale"]
    assert replay(fw) == [0] * 200                            # later, same boot
    assert fw.counters["radio_stale"] - stale0 == 200
    fw.radio_sample(0, 0, session=2)                          # the remote restarts: session 2
    fw.radio_sample(1, 5000, session=2)
    fw.tick()
    assert fw.output == 5000
    fw.radio_sample(2, 0, session=2)
    fw.tick_many(40)
    assert replay(fw) == [0] * 200                            # session 1 is older now
    # the board reboots on its flash: the replay of session 1 (older) and of session 2 (the
    # session in force at the reboot) both move nothing
    fw2 = Firmware(fw.flash, pair_flash=fw.pair_flash)
    assert fw2.pair_get()["session"] == 2 and fw2.pair_get()["paired"] == 1
    assert replay(fw2) == [0] * 200
    y = []
    for k in range(3, 203):
        fw2.radio_sample(k, 20000, session=2)
        y.append(fw2.tick())
    assert y == [0] * 200 and fw2.counters["radio_stale"] == 400
    # the remote's next start (session 3) drives again: the first sample is written, then it drives
    fw2.radio_sample(0, 0, session=3)
    fw2.radio_sample(1, 7000, session=3)
    assert fw2.tick() == 7000 and fw2.counters["radio_session_wait"] == 1


def test_a_new_session_drives_only_once_written():
    """Where the port's flash stops the tick, the record write of a new session waits for rest;
    until it is written the session's samples move nothing (a reboot before the write cannot
    re-open the session for a replay). Modelled here by not running the main loop."""
    fw = _board()
    wait0 = fw.counters["radio_session_wait"]
    out = []
    for k in range(30):
        fw.radio_sample(k, 9000, session=5, poll=False)
        out.append(fw.tick())
    assert out == [0] * 30 and fw.counters["radio_session_wait"] - wait0 == 30
    assert fw.pair_get()["session"] == 5      # the main loop ran (this request): written now
    fw.radio_sample(30, 9000, session=5)
    assert fw.tick() == 9000


def test_bench_joystick_refused_on_a_paired_board():
    """The serial JOYSTICK bench command cannot drive a crane whose radio is the input: a paired
    board answers PAIRED and the output stays 0; after PAIR_CLEAR the bench works again."""
    fw = _board()
    for _ in range(20):
        assert fw.request("JOYSTICK", value=12000)[1]["status"] == wire.ERRORS["PAIRED"]
        assert fw.tick() == 0
    assert fw.request("PAIR_CLEAR")[1]["status"] == 0
    assert fw.pair_get()["paired"] == 0
    assert fw.request("JOYSTICK", value=12000)[1]["status"] == 0
    assert fw.tick() == 12000


def test_pairing_changes_only_at_rest_and_refuses_broadcast_addresses():
    fw = _board()
    fw.radio_sample(0, 10000)
    fw.tick()
    assert fw.output == 10000
    for req, fields in (("PAIR_SET", {"addr64": ROGUE64}), ("PAIR_CLEAR", {}), ("PAIR_TEACH", {"timeout_s": 5})):
        assert fw.request(req, **fields)[1]["status"] == wire.ERRORS["NOT_AT_REST"]
    assert fw.pair_get()["addr64"] == REMOTE64
    for bad in (0, 0xFFFF, 0xFFFFFFFFFFFFFFFF):
        assert fw.request("PAIR_SET", addr64=bad)[1]["status"] == wire.ERRORS["BAD_REQUEST"]
    assert fw.request("PAIR_TEACH", timeout_s=wire.SPEC["radio"]["teach_max_s"] + 1)[1]["status"] == \
        wire.ERRORS["BAD_REQUEST"]


def test_teach_in_pairs_the_next_unicast_remote():
    """PAIR_TEACH at rest: the next valid unicast sample from a 64-bit source pairs the board
    with it (and its session); broadcasts and RX16 frames do not teach; nothing moves during the
    teach-in; it ends after its timeout if nothing came, the old pairing in force."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20)
    assert fw.request("PAIR_TEACH", timeout_s=1)[1]["status"] == 0
    assert fw.pair_get()["teach"] == 1
    fw.radio_sample(5, 9000, src64=ROGUE64, options=xbee.RX_OPT_ADDRESS_BROADCAST)
    fw.radio_sample(5, 9000, rx64=False)
    assert fw.tick() == 0 and fw.pair_get()["paired"] == 0
    fw.radio_sample(5, 9000, session=4)          # the remote, unicast
    assert fw.tick() == 0
    p = fw.pair_get()
    assert (p["paired"], p["addr64"], p["session"], p["session_known"], p["teach"]) == (1, REMOTE64, 4, 1, 0)
    fw.radio_sample(6, 9000, session=4)
    assert fw.tick() == 9000
    fw.radio_sample(7, 9000, src64=ROGUE64, session=9)
    fw.radio_sample(8, 0, session=4)
    fw.tick_many(30)
    # a teach-in that times out (1 s of ticks) leaves the pairing as it was
    assert fw.request("PAIR_TEACH", timeout_s=1)[1]["status"] == 0
    fw.tick_many(1_000_000 // fw.tick_us)
    fw.poll()
    p = fw.pair_get()
    assert p["teach"] == 0 and p["addr64"] == REMOTE64
    # survives a reboot
    assert Firmware(fw.flash, pair_flash=fw.pair_flash).pair_get()["addr64"] == REMOTE64


def test_pairing_survives_a_power_cut_at_any_byte_of_its_record_write():
    """PAIR_SET of a new remote with the power cut after every possible number of programmed
    bytes: after the reboot the board is paired with the old remote or the new one, never with
    anything else and never unpaired."""
    base = _board()
    flash, pflash = bytearray(base.flash), bytearray(base.pair_flash)
    size = wire.SPEC["radio"]["pairing_record"]["size"]
    outcomes = set()
    for cut in range(size + 1):
        fw = Firmware(bytearray(flash), pair_flash=bytearray(pflash))
        fw.cut_power_after(cut)
        fw.request("PAIR_SET", addr64=ROGUE64)
        after = Firmware(fw.flash, pair_flash=fw.pair_flash).pair_get()
        assert after["paired"] == 1 and after["addr64"] in (REMOTE64, ROGUE64), (cut, after)
        outcomes.add(after["addr64"])
        if cut < size:
            assert after["addr64"] == REMOTE64, cut      # the new record is incomplete
    assert outcomes == {REMOTE64, ROGUE64}
    assert len(pflash) == 2 * PAIR_SLOT_BYTES


def test_commit_is_not_locked_out_after_sequence_0xffffffff():
    """The audit's lockout: after a COMMIT of sequence 0xFFFFFFFF every later COMMIT failed, even
    across reboots. Under serial-number arithmetic the next sequence is 0 (then 1, ...), at run
    time and after a reboot; an older one is still refused."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], sequence=0xFFFFFFFF)
    assert fw.active_sequence == 0xFFFFFFFF
    fw.load_table(delays_ticks=[0, 4], gains_q15=[16384, 16384], sequence=0)
    assert fw.active_sequence == 0
    fw2 = Firmware(fw.flash)                        # reboot: slot with 0 is newer than 0xFFFFFFFF
    assert fw2.active_sequence == 0 and fw2.active_taps()["delays_ticks"] == [0, 4]
    fw2.load_table(delays_ticks=[0], gains_q15=[ONE], sequence=1)
    assert fw2.active_sequence == 1
    with pytest.raises(RuntimeError, match="BAD_SEQUENCE"):
        fw2.load_table(tb.encode_table([0], [ONE], sequence=0xFFFFFFFF))
    with pytest.raises(RuntimeError, match="BAD_SEQUENCE"):   # 2^31 ahead: not newer either way
        fw2.load_table(tb.encode_table([0], [ONE], sequence=1 + 0x80000000))


def test_each_record_write_takes_the_next_sequence_in_the_other_slot():
    """Every pairing-record write (PAIR_SET, PAIR_CLEAR, a new session) is the record in force's
    sequence + 1, in the other port slot (2, 3 alternately), like a table commit; a reboot picks
    the newest."""
    fw = _board()
    first = fw.pair_get()
    seqs, slots = [first["record_sequence"]], [first["record_slot"]]
    for req, fields in (("PAIR_SET", {"addr64": ROGUE64}), ("PAIR_CLEAR", {}), ("PAIR_SET", {"addr64": REMOTE64})):
        assert fw.request(req, **fields)[1]["status"] == 0
        p = fw.pair_get()
        seqs.append(p["record_sequence"])
        slots.append(p["record_slot"])
    assert seqs == [seqs[0] + k for k in range(4)]
    assert set(slots) == {2, 3} and all(a != b for a, b in zip(slots, slots[1:]))
    assert Firmware(fw.flash, pair_flash=fw.pair_flash).pair_get()["record_sequence"] == seqs[-1]


def test_a_pairing_command_that_succeeds_keeps_the_last_error():
    """STATUS last_error is the last error, as for every command: a refused PAIR_SET records
    BAD_REQUEST, a PAIR_CLEAR that succeeds afterwards does not reset it to OK."""
    fw = _board()
    assert fw.request("PAIR_SET", addr64=0xFFFF)[1]["status"] == wire.ERRORS["BAD_REQUEST"]
    assert fw.request("STATUS")[1]["last_error"] == wire.ERRORS["BAD_REQUEST"]
    assert fw.request("PAIR_CLEAR")[1]["status"] == 0
    assert fw.request("STATUS")[1]["last_error"] == wire.ERRORS["BAD_REQUEST"]


def test_immediate_stop_drops_every_part_still_due_and_the_next_move_starts_clean():
    """A STOP under a table with STOP_IMMEDIATE zeroes the output in its tick and keeps it 0
    while the parts already scattered fall due (they are dropped, none delivered late); a move
    after it is the fresh shaped step, exactly: 1/4, 3/4, 1 of the value at delays 0, 10, 20."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0, 10, 20], gains_q15=[ONE // 4, ONE // 2, ONE // 4], qualify_ticks=0,
                  link_timeout_ticks=20, flags=wire.TABLE_FLAGS["STOP_IMMEDIATE"])
    fw.pair()
    seq = 0
    outs = []
    for _ in range(15):                       # mid-move: parts due at +10 and +20 are in the ring
        fw.radio_sample(seq, 20000)
        outs.append(fw.tick())
        seq += 1
    assert outs[-1] == 15000
    stop = []
    for _ in range(25):                       # STOP held past every due part
        fw.radio_sample(seq, 20000, ENABLE | wire.JOY_FLAGS["STOP"])
        stop.append(fw.tick())
        seq += 1
    for _ in range(5):                        # released
        fw.radio_sample(seq, 0)
        stop.append(fw.tick())
        seq += 1
    assert stop == [0] * 30
    move = []
    for _ in range(25):
        fw.radio_sample(seq, 12000)
        move.append(fw.tick())
        seq += 1
    assert move == [3000] * 10 + [9000] * 10 + [12000] * 5


@pytest.mark.parametrize("stop_at", [1, 8, 9, 10])
def test_a_one_tick_immediate_stop_drops_the_parts_still_due(stop_at):
    """One STOP sample (table with STOP_IMMEDIATE) at tick ``stop_at`` of a step through taps at
    delays 0 and 10, then release: the output is 0 from the STOP's tick on, also when the last
    part falls due in the very next tick (stop_at 9) or in the STOP's own tick (10)."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0, 10], gains_q15=[ONE // 2, ONE // 2], qualify_ticks=0,
                  link_timeout_ticks=20, flags=wire.TABLE_FLAGS["STOP_IMMEDIATE"])
    fw.pair()
    outs = []
    for n in range(30):
        flags = ENABLE | wire.JOY_FLAGS["STOP"] if n == stop_at else ENABLE
        fw.radio_sample(n, 20000 if n < stop_at else 0, flags)
        outs.append(fw.tick())
    want_before = [10000] * min(stop_at, 10) + [20000] * max(0, stop_at - 10)
    assert outs == want_before + [0] * (30 - stop_at)


def test_during_a_teach_in_even_the_paired_remote_drives_nothing():
    """A teach-in on a paired board: every sample, the paired remote's included, is captured or
    counted foreign and drives nothing until the main loop has ended the teach-in (its poll)."""
    fw = _board()
    assert fw.request("PAIR_TEACH", timeout_s=1)[1]["status"] == 0
    before = fw.counters
    fw.radio_sample(0, 9000, poll=False)  # the paired remote, its running session 1: captured
    fw.radio_sample(1, 9000, poll=False)  # before the main loop ran: still teaching
    assert fw.tick() == 0
    after = fw.counters
    assert after["radio_foreign"] - before["radio_foreign"] == 2
    assert after["radio_samples"] == before["radio_samples"]


def test_pairing_again_starts_the_remotes_sequence_tracking_afresh():
    """PAIR_SET is a new pairing even for the same remote: its sequence tracking starts over, so
    after re-pairing the remote's session drives again from a lower seq (the operator chose it;
    before, the remote's last seq 100 of that session would have made seq 10 and 11 stale)."""
    fw = _board()
    for n in range(100):
        fw.radio_sample(n, 5000)
        fw.tick()
    assert fw.output == 5000
    fw.radio_sample(100, 0)
    fw.tick_many(30)
    assert fw.output == 0
    assert fw.request("PAIR_SET", addr64=REMOTE64)[1]["status"] == 0
    fw.radio_sample(10, 0)                    # the session's first sample after the new pairing
    fw.radio_sample(11, 7000)
    assert fw.tick() == 7000
    assert fw.counters["radio_stale"] == 0


def test_a_teach_in_ends_with_pair_teach_0_pair_set_or_pair_clear():
    """PAIR_TEACH 0 cancels a teach-in (OK); PAIR_SET and PAIR_CLEAR end one too (the command's
    pairing wins); a refused PAIR_SET (a broadcast address) changes nothing, the teach-in stays."""
    fw = _board()
    for end, fields in (("PAIR_TEACH", {"timeout_s": 0}), ("PAIR_SET", {"addr64": ROGUE64}), ("PAIR_CLEAR", {})):
        assert fw.request("PAIR_TEACH", timeout_s=5)[1]["status"] == 0
        assert fw.pair_get()["teach"] == 1
        assert fw.request("PAIR_SET", addr64=0xFFFF)[1]["status"] == wire.ERRORS["BAD_REQUEST"]
        assert fw.pair_get()["teach"] == 1
        assert fw.request(end, **fields)[1]["status"] == 0
        p = fw.pair_get()
        assert p["status"] == 0 and p["teach"] == 0, end
    assert fw.pair_get()["paired"] == 0
    assert fw.request("PAIR_SET", addr64=REMOTE64)[1]["status"] == 0
    for bad in (0, 0xFFFF, 0xFFFFFFFFFFFFFFFF):          # refused: the pairing in force stays
        assert fw.request("PAIR_SET", addr64=bad)[1]["status"] == wire.ERRORS["BAD_REQUEST"]
        assert fw.pair_get()["addr64"] == REMOTE64


def _records(fw: Firmware) -> list[dict]:
    """The two pairing-record slots of the native port's flash, decoded here with struct from
    wire.json's field list (independently of the firmware): a dict per slot, or None if erased."""
    import struct
    import zlib

    spec = wire.SPEC["radio"]["pairing_record"]
    fmt = "<" + "".join({"u16": "H", "u32": "I", "u64": "Q"}[f["type"]] for f in spec["fields"])
    out = []
    for k in range(2):
        raw = bytes(fw.pair_flash[k * PAIR_SLOT_BYTES:k * PAIR_SLOT_BYTES + spec["size"]])
        if raw == b"\xff" * len(raw):
            out.append(None)
            continue
        rec = dict(zip((f["name"] for f in spec["fields"]), struct.unpack(fmt, raw)))
        rec["crc_ok"] = rec["crc32"] == zlib.crc32(raw[:-4])
        out.append(rec)
    return out


def _in_force(fw: Firmware) -> dict:
    """The record in force according to PAIR_GET (slot 2 or 3), decoded from the flash."""
    slot = fw.pair_get()["record_slot"]
    rec = _records(fw)[slot - 2]
    assert rec is not None and rec["crc_ok"]
    return rec


def test_pair_set_writes_the_address_and_no_session():
    """PAIR_SET pairs with the address only: the record says PAIRED without SESSION_KNOWN and
    session 0 (so the remote's next session, whatever its number, starts); PAIR_GET says the
    same, also after a reboot."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20)
    assert fw.request("PAIR_SET", addr64=ROGUE64)[1]["status"] == 0
    for board in (fw, Firmware(fw.flash, pair_flash=fw.pair_flash)):
        p = board.pair_get()
        assert (p["paired"], p["addr64"], p["session_known"], p["session"]) == (1, ROGUE64, 0, 0)
        rec = _in_force(board)
        assert (rec["flags"], rec["addr64"], rec["session"]) == (PAIRED_FLAG, ROGUE64, 0)


def test_pair_clear_forgets_the_remote_in_flash_too():
    """PAIR_CLEAR writes a record with no flags, address 0 and session 0: the cleared board's
    flash no longer names the old remote (a board sold on or re-used keeps no trace of it)."""
    fw = _board()
    assert fw.request("PAIR_CLEAR")[1]["status"] == 0
    rec = _in_force(fw)
    assert (rec["flags"], rec["addr64"], rec["session"]) == (0, 0, 0)
    for board in (fw, Firmware(fw.flash, pair_flash=fw.pair_flash), Firmware()):
        p = board.pair_get()
        assert (p["paired"], p["addr64"]) == (0, 0)       # PAIR_GET names no address when unpaired


def test_the_record_slot_in_force_is_the_same_after_a_reboot():
    """After each write the slot PAIR_GET names is the one a reboot picks (the newer record), so
    the next write goes to the other slot and never erases the record in force."""
    fw = _board()
    for req, fields in (("PAIR_SET", {"addr64": ROGUE64}), ("PAIR_CLEAR", {}), ("PAIR_SET", {"addr64": REMOTE64})):
        assert fw.request(req, **fields)[1]["status"] == 0
        before = fw.pair_get()
        fw = Firmware(fw.flash, pair_flash=fw.pair_flash)
        after = fw.pair_get()
        assert (after["record_slot"], after["record_sequence"]) == (before["record_slot"], before["record_sequence"])
        fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20,
                      sequence=fw.active_sequence + 1)


def test_a_remote_that_restarts_mid_move_drives_again_at_once_on_a_non_stalling_port():
    """The native port's flash does not stop the tick, so a new session is written in the next
    main-loop pass even while the crane moves: when the remote restarts mid-move (session 1 to 2)
    its first sample of the new session waits and the next one drives - the output never drops."""
    fw = _board()
    out = []
    for k in range(20):
        fw.radio_sample(k, 8000)
        out.append(fw.tick())
    wait0 = fw.counters["radio_session_wait"]
    for k in range(20):
        fw.radio_sample(k, 8000, session=2)
        out.append(fw.tick())
    assert out == [8000] * 40
    assert fw.counters["radio_session_wait"] - wait0 == 1
    assert fw.pair_get()["session"] == 2


def test_pair_teach_takes_up_to_its_maximum_and_a_refused_one_arms_nothing():
    """PAIR_TEACH accepts 1 .. teach_max_s seconds; one above, or one while the crane moves, is
    refused and leaves no teach-in armed."""
    top = wire.SPEC["radio"]["teach_max_s"]
    fw = _board()
    assert fw.request("PAIR_TEACH", timeout_s=top)[1]["status"] == 0
    assert fw.pair_get()["teach"] == 1
    assert fw.request("PAIR_TEACH", timeout_s=0)[1]["status"] == 0
    assert fw.request("PAIR_TEACH", timeout_s=top + 1)[1]["status"] == wire.ERRORS["BAD_REQUEST"]
    assert fw.pair_get()["teach"] == 0
    fw.radio_sample(0, 10000)
    fw.tick()
    assert fw.request("PAIR_TEACH", timeout_s=5)[1]["status"] == wire.ERRORS["NOT_AT_REST"]
    assert fw.pair_get()["teach"] == 0
    fw.radio_sample(1, 12000)
    assert fw.tick() == 12000                 # still driving: nothing was armed


@pytest.mark.parametrize("tick_us", [5000, 9901])
def test_a_teach_in_lasts_exactly_its_seconds_in_whole_ticks(tick_us):
    """A teach-in of s seconds ends after floor(s * 10^6 / tick_us) ticks: armed until the tick
    before, over at that tick (9901 us: 1 s is 100.99 ticks, so 100; 5000 us: 200)."""
    fw = Firmware(tick_us=tick_us)
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20)
    for s in (1, 3):
        n = s * 1_000_000 // tick_us
        assert fw.request("PAIR_TEACH", timeout_s=s)[1]["status"] == 0
        fw.tick_many(n - 1)
        fw.poll()
        assert fw.pair_get()["teach"] == 1, (s, n)
        fw.tick_many(1)
        fw.poll()
        assert fw.pair_get()["teach"] == 0, (s, n)


def _stop_board() -> Firmware:
    """Taps 1/4 at 0 and 3/4 at 10 ticks (unequal, so a stray part of one LSB shows after
    rounding), STOP_IMMEDIATE, qualify 0, paired."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0, 10], gains_q15=[ONE // 4, 3 * ONE // 4], qualify_ticks=0,
                  link_timeout_ticks=20, flags=wire.TABLE_FLAGS["STOP_IMMEDIATE"])
    fw.pair()
    return fw


def test_a_one_tick_stop_after_a_steady_move_leaves_exactly_zero():
    """A steady move (longer than the last delay), one STOP tick, release: the output is 0 from
    the STOP on, exactly, for longer than the last delay (no part of the stopped input is left
    to come due, not even one LSB)."""
    fw = _stop_board()
    outs = []
    for n in range(60):
        flags = ENABLE | wire.JOY_FLAGS["STOP"] if n == 30 else ENABLE
        fw.radio_sample(n, 20000 if n < 30 else 0, flags)
        outs.append(fw.tick())
    assert outs[29] == 20000
    assert outs[30:] == [0] * 30


@pytest.mark.parametrize("stop_ticks", [1, 2, 3])
@pytest.mark.parametrize("restart_after", range(0, 10))
def test_after_a_stop_of_any_length_the_next_move_is_the_fresh_shaped_step(stop_ticks, restart_after):
    """A move started at tick 0 and stopped at tick 5 by a STOP held 1..3 ticks, released, and a
    new move ``restart_after`` ticks later. Every output from the STOP until the new move is 0;
    the new move is accepted once the stopped move's last part (tick 0 + last delay 10) has
    passed, i.e. from tick max(its first tick, 11), and from there it is exactly the shaped step
    (1/4 of the value for 10 ticks, then all of it): no part of the old move delivered, none of
    the new one dropped, whatever tick the restart falls on."""
    fw = _stop_board()
    seq = 0

    def step(value, flags=ENABLE):
        nonlocal seq
        fw.radio_sample(seq, value, flags)
        seq += 1
        return fw.tick()

    for _ in range(5):
        step(20000)
    stopped = [step(20000, ENABLE | wire.JOY_FLAGS["STOP"]) for _ in range(stop_ticks)]
    stopped += [step(0) for _ in range(restart_after)]
    assert stopped == [0] * len(stopped)
    first = 5 + stop_ticks + restart_after
    wait = max(first, 11) - first
    move = [step(12000) for _ in range(wait + 25)]
    assert move == [0] * wait + [3000] * 10 + [12000] * 15


def test_qualify_state_means_the_output_is_zero_and_stays_so():
    """The state QUALIFY is reported only when the output is 0 and no part is still due: over a
    move with release, at every tick, QUALIFY implies this output and every later one (until
    the next input) are 0; the last tick with an output is reported DRAIN."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0, 10], gains_q15=[ONE // 2, ONE // 2], qualify_ticks=0, link_timeout_ticks=20)
    inputs = [15000] * 12 + [0] * 30
    out, states, _ = fw.tick_many(inputs, with_states=True)
    out, states = list(out), list(states)
    q = wire.STATES["QUALIFY"]
    for n, s in enumerate(states):
        if s == q:
            assert all(v == 0 for v in out[n:]), n
    last = max(n for n, v in enumerate(out) if v != 0)
    assert out[last] == 7500 and states[last] == wire.STATES["DRAIN"]
    assert states[last + 1] == q


def test_an_immediate_stop_leaves_the_accumulator_exactly_zero():
    """After an immediate stop the next move starts from an exact zero: a move of 1 LSB through
    gains 16383/32768 and 16385/32768 gives round(16383/32768) = 0 for 10 ticks, then 1 (any
    residue left in the accumulator, even one Q30 unit, would turn the first into a tie that
    rounds up to 1)."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0, 10], gains_q15=[16383, 16385], qualify_ticks=0, link_timeout_ticks=20,
                  flags=wire.TABLE_FLAGS["STOP_IMMEDIATE"])
    fw.pair()
    seq = 0
    for n in range(40):
        fw.radio_sample(seq, 20000 if n < 30 else 0, ENABLE | wire.JOY_FLAGS["STOP"] if n == 30 else ENABLE)
        seq += 1
        fw.tick()
    out = []
    for _ in range(15):
        fw.radio_sample(seq, 1)
        seq += 1
        out.append(fw.tick())
    assert out == [0] * 10 + [1] * 5


def test_the_state_is_drain_until_the_last_part_of_a_stopped_move_has_been_dropped():
    """A move started at tick 0 (last delay 10) stopped at tick 5 by one STOP: DRAIN is reported
    from the STOP to tick 9, while parts are still being dropped (the last at tick 10), and
    QUALIFY from tick 10, when the last one has gone."""
    fw = _stop_board()
    states = []
    for n in range(14):
        flags = ENABLE | wire.JOY_FLAGS["STOP"] if n == 5 else ENABLE
        fw.radio_sample(n, 20000 if n < 5 else 0, flags)
        fw.tick()
        states.append(fw.state)
    d, q, s = wire.STATES["DRAIN"], wire.STATES["QUALIFY"], wire.STATES["SHAPE"]
    assert states == [s] * 5 + [d] * 5 + [q] * 4


@pytest.mark.parametrize("session", [0, 1, 0x7FFF, 0x8000, 40000, 0xFFFF])
def test_after_pair_set_any_first_session_of_the_remote_starts(session):
    """PAIR_SET knows no session: the remote's first session, whatever its number (0 and those
    2^15 or more ahead of 0 included, which serial-number arithmetic would not call newer than 0),
    is written and drives."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0, link_timeout_ticks=20)
    assert fw.request("PAIR_SET", addr64=REMOTE64)[1]["status"] == 0
    fw.radio_sample(0, 0, session=session)
    assert fw.pair_get()["session"] == session
    fw.radio_sample(1, 4000, session=session)
    assert fw.tick() == 4000
