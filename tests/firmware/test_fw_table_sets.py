"""Table sets through libcrane_fw.so (hypothesis): the rope length selects the table for new
increments while the crane moves, and the shaped output stays exact.

The model here is independent of the C code. It does not scatter into a ring: every accepted
increment ``dx_m`` (tick m) keeps the table ``T_m`` the device reports in force at that tick, and
``Y(n) = sum_m dx_m * G_{T_m}(n - m)`` with ``G_T(s)`` table T's cumulative gain up to delay s, then
``y = sat(floor((Y + 2^14) / 2^15))``. The hysteresis selection is modelled by a linear scan over the
breakpoints (the firmware does a binary search), and a switch is allowed only at a tick where no
part of an earlier increment is still due (docs/firmware.md "Table sets": then every slot of F
holds parts of one table, so the single-table bounds hold).

Properties, with the rope length changing at any tick while moving:
- the output equals the model at every tick (so every increment's parts sum to exactly the
  increment: a held input comes out exactly once the last part is delivered);
- the final output equals the held input exactly;
- the parts due at any tick come from one table, and the output change per tick is at most
  ceil(sum over the increments due then of g * |dx| / 2^15) <= ceil(g_max * |dx| / 2^15) for one;
- a rope fault (a stale rope length) at any tick ends in the shaped stop: the accepted input is
  0 from that tick, the output comes to exactly 0, the robust table is in force at rest, and
  driving resumes only after a release.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.firmware import Firmware, reference_set_output
from host import table as tb
from host import wire

ONE = 32768
QUALIFY = wire.STATES["QUALIFY"]
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def tap_table(draw, max_delay: int = 60):
    """A valid table: 1..5 taps, delays strictly increasing from 0, gains summing to 32768."""
    n = draw(st.integers(1, 5))
    delays = [0] + sorted(draw(st.sets(st.integers(1, max_delay), min_size=n - 1, max_size=n - 1)))
    cuts = sorted(draw(st.lists(st.integers(0, ONE), min_size=n - 1, max_size=n - 1)))
    gains = [b - a for a, b in zip([0] + cuts, cuts + [ONE])]
    return delays, gains


@st.composite
def table_sets(draw):
    """A COMMAND set of 2..5 tables with breakpoints 1000 mm apart and a hysteresis below half."""
    tables = draw(st.lists(tap_table(), min_size=2, max_size=5))
    bps = [1000 * (i + 1) for i in range(len(tables) - 1)]
    return dict(tables=tables, breakpoints_mm=bps, hysteresis_mm=draw(st.integers(0, 499)),
                robust_index=draw(st.integers(0, len(tables) - 1)))


def cumulative(delays, gains, s: int) -> int:
    return sum(g for d, g in zip(delays, gains) if d <= s)


def select(lower: list[int], h: int, cur: int | None, mm: int) -> int:
    """Reference hysteresis: walk up while mm >= next lower + h, down while mm + h < own lower."""
    if cur is None:
        return max(i for i, lo in enumerate(lower) if lo <= mm)
    while cur + 1 < len(lower) and mm >= lower[cur + 1] + h:
        cur += 1
    while cur > 0 and mm + h < lower[cur]:
        cur -= 1
    return cur


def load(fw: Firmware, spec: dict, stale_ticks: int = 100) -> None:
    img = tb.encode_set(spec["tables"], spec["breakpoints_mm"], rope_source="COMMAND",
                        rope_stale_ticks=stale_ticks, hysteresis_mm=spec["hysteresis_mm"],
                        robust_index=spec["robust_index"], qualify_ticks=0, link_timeout_ticks=20,
                        sample_period_us=fw.tick_us, sequence=fw.active_sequence + 1)
    assert tb.validate_table(img, fw.tick_us) == fw.validate(img) == 0
    fw.load_table(img)
    assert fw.rope_fault == 1 and fw.table_index == spec["robust_index"]   # no rope length yet
    fw.joystick(0)
    assert fw.rope_length(0) == 0
    fw.tick()
    assert fw.rope_fault == 0 and fw.table_index == 0


def run(fw: Firmware, joy: list[int], rope: list[int | None]):
    """Tick with a joystick value and a rope length (None: none sent) per tick; returns per tick
    (output, accepted input, table index, rope fault)."""
    out = []
    for j, r in zip(joy, rope):
        fw.joystick(j)
        if r is not None:
            assert fw.rope_length(r) == 0
        y = fw.tick()
        out.append((y, fw.input, fw.table_index, fw.rope_fault))
    return out


def model(tables, rec, a0: int = 0):
    """The model's output per tick from the recorded accepted inputs and table indices, and the
    per-tick bound of the output change; checks that the parts due at a tick share one table."""
    ys, bounds, prev, incs = [], [], a0, []
    for n, (_, a, idx, _) in enumerate(rec):
        if a != prev:
            incs.append((n, a - prev, idx))
            prev = a
        y_acc = sum(dx * cumulative(*tables[t], n - m) for m, dx, t in incs)
        ys.append(max(-32767, min(32767, (y_acc + (1 << 14)) >> 15)))
        due = [(t, dx, g) for m, dx, t in incs for d, g in zip(*tables[t]) if d == n - m]
        assert len({t for t, _, _ in due}) <= 1, f"tick {n}: parts of two tables due"
        bounds.append(-(-sum(g * abs(dx) for _, dx, g in due) // ONE))
    return ys, bounds


@pytest.fixture(scope="module")
def lib(fwlib):
    return fwlib


@SETTINGS
@given(spec=table_sets(), data=st.data())
def test_switching_while_moving_is_exact_and_bounded(lib, spec, data):
    fw = Firmware(lib=lib, slot_size=1024)
    load(fw, spec)
    n = data.draw(st.integers(20, 120))
    joy = data.draw(st.lists(st.sampled_from([0, 5000, -12000, 20000, 32767, -32767]), min_size=n, max_size=n))
    # the rope length wanders, jumps and crosses breakpoints at any tick
    rope = data.draw(st.lists(st.integers(0, 1000 * len(spec["tables"]) + 500), min_size=n, max_size=n))
    hold = data.draw(st.sampled_from([5000, -20000, 32767]))
    tail = 62
    joy += [hold] * tail
    rope += [data.draw(st.integers(0, 6000))] * tail
    rec = run(fw, joy, rope)
    ys, bounds = model(spec["tables"], rec)
    got = [r[0] for r in rec]
    assert got == ys
    # hil.firmware's vectorized model (the main job checks the board with it) agrees
    assert reference_set_output([r[1] for r in rec], spec["tables"], [r[2] for r in rec]).tolist() == got
    assert got[-1] == hold                                  # the held input, exactly
    for n_ in range(1, len(got)):
        assert abs(got[n_] - got[n_ - 1]) <= bounds[n_]
    # the table in force follows the reference hysteresis whenever it may switch
    lower = [0] + spec["breakpoints_mm"]
    want = None
    switched = 0
    for n_, (r, (_, _, idx, fault)) in enumerate(zip(rope, rec)):
        assert fault == 0
        want = select(lower, spec["hysteresis_mm"], want, r)
        if idx != (rec[n_ - 1][2] if n_ else idx):
            switched += 1
            assert idx == want
    assert rec[-1][2] == want                               # at a held speed the switch came


@SETTINGS
@given(spec=table_sets(), data=st.data())
def test_a_rope_fault_at_any_tick_ends_in_the_shaped_stop(lib, spec, data):
    fw = Firmware(lib=lib, slot_size=1024)
    stale = data.draw(st.integers(1, 20))
    load(fw, spec, stale_ticks=stale)
    move = data.draw(st.integers(1, 80))
    v = data.draw(st.sampled_from([8000, -30000, 32767]))
    mm = data.draw(st.integers(0, 5000))
    quiet = stale + 62
    joy = [v] * (move + quiet)
    rope = [mm] * move + [None] * quiet                     # the rope length stops coming at `move`
    before = fw.counters["rope_faults"]                      # 1: the set started without a rope length
    rec = run(fw, joy, rope)
    ys, _ = model(spec["tables"], rec)
    assert [r[0] for r in rec] == ys                         # the stop is the shaped one
    # the fault starts once the last value is stale_ticks old, and the input is 0 from then on
    first = next(i for i, r in enumerate(rec) if r[3] == 1)
    assert first == move - 1 + stale
    assert all(r[1] == 0 for r in rec[first:]) and all(r[1] == v for r in rec[:first])
    assert rec[-1][0] == 0 and fw.state == QUALIFY
    assert rec[-1][2] == spec["robust_index"]
    assert fw.counters["rope_faults"] == before + 1
    # the value comes back while the stick is held: no drive until a release
    rec2 = run(fw, [v] * 20, [mm] * 20)
    assert all(r[0] == 0 and r[1] == 0 and r[3] == 2 for r in rec2)
    rec3 = run(fw, [0, v], [mm, mm])
    assert rec3[0][3] == 0 and rec3[1][1] == v


@SETTINGS
@given(spec=table_sets(), rope=st.lists(st.integers(0, 6000), min_size=1, max_size=60))
def test_selection_at_rest_follows_the_reference_hysteresis(lib, spec, rope):
    fw = Firmware(lib=lib, slot_size=1024)
    load(fw, spec)
    lower = [0] + spec["breakpoints_mm"]
    want = select(lower, spec["hysteresis_mm"], None, 0)
    assert fw.table_index == want
    for r in rope:
        fw.rope_length(r)
        fw.tick()
        want = select(lower, spec["hysteresis_mm"], want, r)
        assert (fw.table_index, fw.rope_mm) == (want, r)
    _, st_ = fw.request("STATUS")
    assert (st_["table_index"], st_["rope_mm"], st_["rope_fault"]) == (want, rope[-1], 0)


def test_adc_thresholds_match_the_exact_currents(lib):
    """The firmware's integer NAMUR thresholds equal the exact-fraction ones of host.table for
    calibrations across the ADC range: the count just inside is no fault, the next is one."""
    rng = np.random.default_rng(7)
    for _ in range(25):
        c4 = int(rng.integers(60, 1500))
        c20 = int(rng.integers(c4 + 256, 3960))
        lo, hi = tb.rope_thresholds(c4, c20)
        img = tb.encode_set([([0], [ONE]), ([0, 9], [ONE // 2, ONE // 2])], [5000], rope_source="ADC",
                            rope_adc_4ma_lsb=c4, rope_adc_20ma_lsb=c20, rope_4ma_mm=1000, rope_20ma_mm=11000,
                            qualify_ticks=0, sequence=2)
        fw = Firmware(lib=lib, slot_size=1024)
        assert fw.validate(img) == tb.validate_table(img, fw.tick_us) == 0
        fw.load_table(img)
        for c, fault in ((lo - 1, 1), (lo, 0), (hi, 0), (hi + 1, 1)):
            fw.set_rope_adc(c)
            fw.tick()
            fw.tick()
            assert (fw.rope_fault != 0) == bool(fault), (c4, c20, c)
            if not fault:
                offset = Fraction((c - c4) * 10000, c20 - c4)      # exact, from the 4 mA length
                assert fw.rope_mm == 1000 + int(offset)            # the offset truncated toward zero


def test_radio_source_takes_the_rope_length_of_version_3_samples_of_the_paired_remote(lib):
    """rope_source RADIO: a version 3 sample of the paired remote selects the table and feeds the
    rope staleness; version 2 samples still drive but carry no rope length (the rope goes stale:
    a fault); a foreign remote's version 3 sample changes nothing; a version 3 payload with a bad
    check is dropped."""
    from hil.firmware import REMOTE64
    fw = Firmware(lib=lib, slot_size=1024)
    fw.pair(REMOTE64, session=1)
    img = tb.encode_set([([0], [ONE]), ([0, 10], [ONE // 2, ONE // 2])], [3000], rope_source="RADIO",
                        rope_stale_ticks=30, qualify_ticks=0, link_timeout_ticks=20, sequence=2)
    assert fw.validate(img) == tb.validate_table(img, fw.tick_us) == 0
    fw.load_table(img)
    assert fw.rope_fault == 1
    assert fw.rope_length(1234) == wire.ERRORS["WRONG_ROPE_SOURCE"]
    seq = 1
    for mm, want in ((1000, 0), (3500, 1), (2900, 0)):
        fw.radio_sample(seq, 0, session=1, rope_mm=mm)
        seq += 1
        fw.tick()
        assert (fw.rope_mm, fw.table_index, fw.rope_fault) == (mm, want, 0)
    fw.radio_sample(seq, 0, session=1, rope_mm=3500, src64=REMOTE64 ^ 1)      # foreign: dropped
    fw.tick()
    assert (fw.rope_mm, fw.table_index) == (2900, 0)
    bad = bytearray(wire.encode_joystick(seq, 0, session=1, rope_mm=3500))
    bad[-2] ^= 1                                                              # rope_mm changed, check not
    from host import xbee
    before = fw.counters["radio_dropped"]
    fw.radio_bytes(xbee.encode_frame(xbee.Rx64(src64=REMOTE64, rssi=0x28, options=0, data=bytes(bad)).to_bytes(),
                                     api_mode=2))
    fw.tick()
    assert fw.counters["radio_dropped"] == before + 1 and fw.rope_mm == 2900
    # every version 3 sample is a new length (the mailbox's count marks each one), 0 mm included
    for k in range(20):
        seq += 1
        mm = (0, 1, 3500, 2999, 3000)[k % 5]
        fw.radio_sample(seq, 0, session=1, rope_mm=mm)
        fw.tick()
        assert (fw.rope_mm, fw.rope_fault) == (mm, 0)
    seq += 1
    fw.radio_sample(seq, 0, session=1, rope_mm=2900)
    fw.tick()
    assert (fw.rope_mm, fw.table_index) == (2900, 0)
    # version 2 samples drive, carry no length (the last one stays), and the rope length goes
    # stale 30 ticks after the last version 3
    seq += 1
    fw.radio_sample(seq, 8000, session=1)
    fw.tick()
    assert fw.input == 8000
    assert (fw.rope_mm, fw.table_index, fw.rope_fault) == (2900, 0, 0)
    for _ in range(40):
        seq += 1
        fw.radio_sample(seq, 8000, session=1)
        fw.tick()
    assert fw.rope_fault == 1 and fw.input == 0 and fw.counters["rope_faults"] == 2


def test_a_radio_length_posted_before_a_swap_is_no_value_of_the_next_radio_set(lib):
    """A version 3 sample that arrives after a COMMAND set is committed but before it comes into
    force is the old RADIO set's (posted, not yet read); after a swap to COMMAND and back to a
    new RADIO set it is stale, not a fresh length: the new set waits in its fault (the robust
    table) for a sample of its own."""
    from hil.firmware import REMOTE64
    fw = Firmware(lib=lib, slot_size=1024)
    fw.pair(REMOTE64, session=1)
    tables = [([0], [ONE]), ([0, 10], [ONE // 2, ONE // 2])]

    def a_set(source: str, sequence: int) -> bytes:
        return tb.encode_set(tables, [3000], rope_source=source, rope_stale_ticks=30, qualify_ticks=0,
                             link_timeout_ticks=20, sequence=sequence)

    fw.load_table(a_set("RADIO", 2))
    seq = 1
    for mm in (1000, 3500, 3500):
        fw.radio_sample(seq, 0, session=1, rope_mm=mm)
        seq += 1
        fw.tick()
    assert (fw.rope_mm, fw.table_index, fw.rope_fault) == (3500, 1, 0)
    _, info = fw.request("INFO")
    tb.send_table(lambda name, **f: fw.request(name, **f)[1], a_set("COMMAND", 3), int(info["chunk_max_bytes"]))
    assert fw.pending
    fw.radio_sample(seq, 0, session=1, rope_mm=1000)        # still the RADIO set's: posted, unread
    seq += 1
    fw.tick()                                                # the swap to COMMAND
    assert (fw.active_sequence, fw.rope_fault, fw.table_index) == (3, 1, 0)
    fw.load_table(a_set("RADIO", 4))
    assert fw.active_sequence == 4
    for _ in range(5):
        fw.tick()
        assert (fw.rope_fault, fw.table_index) == (1, 0)    # no length of its own yet
    fw.radio_sample(seq, 0, session=1, rope_mm=3500)
    fw.tick()
    assert (fw.rope_mm, fw.table_index, fw.rope_fault) == (3500, 1, 0)
