"""Property tests of the gate and the scattered convolution through libcrane_fw.so (hypothesis).

A model written here in Python, independent of the C code, predicts every tick. It does not
scatter into a ring: it keeps the list of accepted increments ``(tick i, dx, table)`` and sums
their shaped steps, ``Y(n) = sum_i dx_i * G_i(n - i)`` with ``G(s)`` the table's cumulative gain up
to delay ``s`` (the step response, 0 .. 32768), then ``y = sat(round(Y / 2^15))``. Around it: the
input (last sample and its flags held, zero after the link timeout, inside the deadband, with
STOP or without ENABLE), the gate (a run is accepted at its ``qualify_ticks``-th tick, a zero
passes at once, NO_DRIVE accepts nothing), the immediate stop (STOP under STOP_IMMEDIATE drops
every increment; nothing is accepted until the dropped parts would have been delivered), the
state, when a committed table comes into force (the first tick after every part of every
increment is delivered), and the counters.

The stateful test drives random holds, releases, spurious taps, radio samples with STOP or
without ENABLE, link losses and table commits and checks the device against the model after
every step; the other tests state single properties: the held output equals the held input
exactly, the changes of a staircase are delivered exactly, a run shorter than the qualify time
never moves the output, release / STOP / enable loss start the stop in their own tick and a link
loss in the tick the timeout expires, and the output never leaves full scale.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from hil.firmware import NO_SAMPLE, Firmware, accepted_input, reference_output
from host import table as tb
from host import wire

QUALIFY, SHAPE, DRAIN = (wire.STATES[n] for n in ("QUALIFY", "SHAPE", "DRAIN"))
ENABLE, STOP = wire.JOY_FLAGS["ENABLE"], wire.JOY_FLAGS["STOP"]
STOP_IMMEDIATE, NO_DRIVE = wire.TABLE_FLAGS["STOP_IMMEDIATE"], wire.TABLE_FLAGS["NO_DRIVE"]
ONE = 32768
values = st.integers(-32767, 32767).filter(lambda v: v != 0)


@st.composite
def table_params(draw, immediate: bool | None = None):
    """(delays_ticks, gains_q15, qualify_ticks, deadband_q15, link_timeout_ticks, flags), valid:
    the link timeout below a nonzero qualify time."""
    n = draw(st.integers(1, 5))
    delays = [0]
    for _ in range(n - 1):
        delays.append(delays[-1] + draw(st.integers(1, 25)))
    cuts = sorted(draw(st.lists(st.integers(0, ONE), min_size=n - 1, max_size=n - 1)))
    edges = [0] + cuts + [ONE]
    gains = [b - a for a, b in zip(edges, edges[1:])]
    q = draw(st.integers(0, 25))
    timeout = draw(st.integers(1, q - 1)) if q > 1 else draw(st.integers(1, 30)) if q == 0 else 0
    if immediate is None:
        flags = draw(st.sampled_from([0, 0, STOP_IMMEDIATE]))
    else:
        flags = STOP_IMMEDIATE if immediate else 0
    return (delays, gains, q, draw(st.sampled_from([0, 0, 200, 3000])), timeout, flags)


def _load(fw: Firmware, params, sequence: int | None = None) -> None:
    delays, gains, q, db, to, flags = params
    kw = {} if sequence is None else {"sequence": sequence}
    fw.load_table(delays_ticks=delays, gains_q15=gains, qualify_ticks=q, deadband_q15=db,
                  link_timeout_ticks=to, flags=flags, **kw)


class Table:
    """One table as the model reads it."""

    def __init__(self, params):
        self.delays, self.gains, self.q, self.deadband, self.timeout, self.flags = params
        self.dmax = self.delays[-1]
        self.step = np.cumsum([sum(g for d, g in zip(self.delays, self.gains) if d == s)
                               for s in range(self.dmax + 1)])  # G(s), G(dmax) = 32768

    def G(self, s: int) -> int:
        return int(self.step[min(s, self.dmax)])


class Model:
    """The device, tick by tick, from the definitions (see the module docstring)."""

    def __init__(self, table: Table, last_sample_age: int = 10**9):
        self.table = table
        self.pending: Table | None = None
        self.n = 0
        self.held, self.held_flags, self.age, self.link_up = 0, 0, last_sample_age, False
        self.run_len, self.accepted = 0, 0
        self.active: list[tuple[int, int, Table]] = []   # increments not yet fully delivered
        self.settled = 0                                   # Q30 sum of the delivered ones
        self.busy_until = -1                               # last tick with a part due
        self.hold_off_until = -1                           # immediate stop: no acceptance up to here
        self.link_losses = 0
        self.spurious = 0
        self.swapped = False

    def tick(self, sample: tuple[int, int] | None) -> tuple[int, int, int]:
        """One tick with an optional (value, flags) sample; returns (output, state, input)."""
        n = self.n
        self.swapped = False
        if self.pending is not None and self.busy_until < n:
            self.table, self.pending, self.swapped = self.pending, None, True
        t = self.table
        if sample is not None:
            self.held, self.held_flags = sample
            self.age, self.link_up = 0, True
        else:
            self.age += 1
        x = self.held if self.age < t.timeout else 0
        if self.age >= t.timeout and self.link_up:
            self.link_up = False
            self.link_losses += 1
        if abs(x) < t.deadband:
            x = 0
        if self.held_flags & (STOP | ENABLE) != ENABLE:
            x = 0
        # the gate
        if t.flags & NO_DRIVE:
            self.run_len, a = 0, 0
        elif x == 0:
            if self.run_len > 0 and not self.run_acc:
                self.spurious += 1
            self.run_len, a = 0, 0
        else:
            self.run_len += 1
            if self.run_len == 1:
                self.run_acc = False
            if not self.run_acc and self.run_len >= t.q and n > self.hold_off_until:
                self.run_acc = True
            a = x if self.run_acc else 0
        if self.run_len == 0:
            self.run_acc = False
        # immediate stop: every increment dropped, acceptance held off until their parts are due
        if self.held_flags & STOP and t.flags & STOP_IMMEDIATE:
            self.active, self.settled, self.accepted = [], 0, 0
            self.hold_off_until = max(self.hold_off_until, self.busy_until)
        dx = a - self.accepted
        self.accepted = a
        if dx:
            self.active.append((n, dx, t))
            self.busy_until = max(self.busy_until, n + t.dmax)
        keep = []
        for i, d, tt in self.active:
            if n - i >= tt.dmax:
                self.settled += d * ONE
            else:
                keep.append((i, d, tt))
        self.active = keep
        y_q30 = self.settled + sum(d * tt.G(n - i) for i, d, tt in self.active)
        y = min(32767, max(-32767, (y_q30 + 16384) // ONE))
        state = SHAPE if a != 0 else DRAIN if n < self.busy_until else QUALIFY
        self.n += 1
        return y, state, x

    run_acc = False


class NetMachine(RuleBasedStateMachine):
    """The device against the model, step by step."""

    @initialize(params=table_params())
    def setup(self, params):
        self.fw = Firmware()
        self.seq = 1
        _load(self.fw, params, self.seq)
        self.fw.pair()   # its radio samples come from the paired remote
        self.model = Model(Table(params))
        self.model.n = self.fw.ticks
        self.link_losses0 = self.fw.counters["link_losses"]
        self.radio_seq = 0
        self.pending_seq = None

    def _step(self, samples, via_radio=False):
        for s in samples:
            if s is not None and via_radio:
                self.fw.radio_sample(self.radio_seq, s[0], s[1])
                self.radio_seq += 1
                y = self.fw.tick()
                z, x = self.fw.state, self.fw.input
            else:
                out, st_, inp = self.fw.tick_many([NO_SAMPLE if s is None else s[0]], with_states=True)
                y, z, x = int(out[0]), int(st_[0]), int(inp[0])
            my, mz, mx = self.model.tick(s if s is None or via_radio else (s[0], ENABLE))
            assert (y, z, x) == (my, mz, mx), f"tick {self.model.n - 1}: device {(y, z, x)}, model {(my, mz, mx)}"
            if self.model.swapped:
                assert self.fw.active_sequence == self.pending_seq and self.fw.pending == 0
                self.pending_seq = None
            assert self.fw.pending == (0 if self.pending_seq is None else 1)

    # ---- rules -----------------------------------------------------------------------------
    @rule(value=values, ticks=st.integers(1, 80))
    def hold(self, value, ticks):
        self._step([(value, ENABLE)] * ticks)

    @rule(value=values, ticks=st.integers(1, 30), step=st.integers(-3000, 3000))
    def ramp(self, value, ticks, step):
        self._step([(max(-32767, min(32767, value + k * step)) or 1, ENABLE) for k in range(ticks)])

    @rule(ticks=st.integers(1, 80))
    def release(self, ticks):
        self._step([(0, ENABLE)] * ticks)

    @rule(value=values, frac=st.floats(0, 0.999))
    def spurious_tap(self, value, frac):
        q = self.model.table.q
        if q < 2:
            return
        self._step([(0, ENABLE)] * 2 + [(value, ENABLE)] * max(1, int(frac * (q - 1))) + [(0, ENABLE)])

    @rule(value=values, ticks=st.integers(1, 40), flags=st.sampled_from([ENABLE, ENABLE | STOP, STOP, 0]))
    def radio(self, value, ticks, flags):
        self._step([(value, flags)] * ticks, via_radio=True)

    @rule(ticks=st.integers(1, 60))
    def silence(self, ticks):
        self._step([None] * ticks)

    @precondition(lambda self: self.pending_seq is None)
    @rule(params=table_params())
    def commit_table(self, params):
        self.seq += 1
        delays, gains, q, db, to, flags = params
        t = tb.encode_table(delays, gains, qualify_ticks=q, deadband_q15=db, link_timeout_ticks=to,
                            flags=flags, sequence=self.seq)
        for off in range(0, len(t), 100):
            assert self.fw.request("WRITE_TABLE", offset=off, data=t[off:off + 100])[1]["status"] == 0
        assert self.fw.request("COMMIT", length=len(t), crc32=tb.table_crc(t))[1]["status"] == 0
        self.model.pending = Table(params)
        self.pending_seq = self.seq
        busy = self.fw.request("COMMIT", length=len(t), crc32=tb.table_crc(t))[1]
        assert busy["status"] == wire.ERRORS["BUSY"]

    # ---- checks ----------------------------------------------------------------------------
    @invariant()
    def counters_match(self):
        if not hasattr(self, "fw"):
            return
        c = self.fw.counters
        assert c["link_losses"] - self.link_losses0 == self.model.link_losses
        assert c["spurious"] == self.model.spurious
        assert -32767 <= self.fw.output <= 32767


NetMachine.TestCase.settings = settings(max_examples=200, stateful_step_count=15, deadline=None, derandomize=True,
                                        database=None, suppress_health_check=[HealthCheck.too_slow])
test_net_against_model = NetMachine.TestCase


def _fresh(params) -> Firmware:
    fw = Firmware()
    _load(fw, params)
    fw.pair()
    return fw


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(params=table_params(immediate=False), value=values, extra=st.integers(0, 50))
def test_held_output_equals_held_input_exactly(params, value, extra):
    """Held long enough (qualify + last delay), the output is the input, bit for bit."""
    delays, gains, q, _, _, _ = params
    q = 2 if q == 1 else q   # qualify 1 leaves only timeout 0: no sample would ever count
    fw = _fresh((delays, gains, q, 0, q - 1 if q else 30, 0))
    out, states, _ = fw.tick_many([value] * (q + delays[-1] + 1 + extra), with_states=True)
    assert out[-1] == value and states[-1] == SHAPE


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(params=table_params(immediate=False),
       steps=st.lists(st.tuples(st.integers(-32767, 32767), st.integers(1, 40)), min_size=1, max_size=12))
def test_every_increment_is_delivered_exactly(params, steps):
    """A staircase with changes at any spacing (overlapping shaped steps included): once the last
    change is older than the last delay, the output equals the input exactly - the parts of
    every increment sum to it, nothing is lost to rounding - and in between it equals the exact
    integer convolution of the accepted input."""
    delays, gains, q, _, _, _ = params
    fw = _fresh((delays, gains, 0, 0, 30, 0))
    seq = [v for v, n in steps for _ in range(n)] + [steps[-1][0]] * (delays[-1] + 1)
    out, _, inp = fw.tick_many(seq, with_states=True)
    acc = accepted_input(inp, 0)
    assert np.array_equal(out, reference_output(acc, delays, gains))
    assert out[-1] == steps[-1][0]


@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(params=table_params(),
       axes_steps=st.lists(st.lists(st.tuples(st.integers(-32767, 32767), st.integers(1, 30)), min_size=1, max_size=6),
                           min_size=wire.BUILD_AXES, max_size=wire.BUILD_AXES),
       unshaped=st.integers(0, (1 << wire.BUILD_AXES) - 1))
def test_every_axis_is_the_model_of_its_own_input(params, axes_steps, unshaped):
    """Several axes driven at once, each with its own staircase (its own runs, spurious taps and
    releases): every axis's output and state are the one-axis model's for its input alone (the
    axes share the table and the flags, nothing else), and an unshaped axis (the set's
    unshaped_axes) is the model with the table of one tap of gain 1 at delay 0."""
    delays, gains, q, db, to, flags = params
    n = max(sum(k for _, k in steps) for steps in axes_steps) + delays[-1] + 2
    inputs = np.zeros((n, wire.BUILD_AXES), dtype=np.int64)
    for a, steps in enumerate(axes_steps):
        col = [v for v, k in steps for _ in range(k)]
        inputs[:len(col), a] = col
    fw = Firmware()
    fw.load_table(tb.encode_set([(delays, gains)], qualify_ticks=q, deadband_q15=db, link_timeout_ticks=to,
                                flags=flags, unshaped_axes=unshaped, sequence=2))
    out, states = fw.tick_many_axes(inputs, with_states=True)
    for a in range(wire.BUILD_AXES):
        ref = (([0], [ONE], q, db, to, flags) if unshaped >> a & 1 else params)
        alone = _fresh(ref)
        out1, st1, _ = alone.tick_many(inputs[:, a], with_states=True)
        assert np.array_equal(out[:, a], out1), a
        assert np.array_equal(states[:, a], st1), a


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(params=table_params(), runs=st.lists(st.tuples(values, st.floats(0, 0.999), st.integers(0, 30)),
                                            min_size=1, max_size=8))
def test_runs_shorter_than_qualify_never_move(params, runs):
    """Runs shorter than the qualify time, with any gaps (zero, STOP, no ENABLE), give an output
    of exactly zero forever, and each is counted as spurious."""
    delays, gains, q, _, _, flags = params
    q = max(q, 2)
    fw = _fresh((delays, gains, q, 0, q - 1, flags))
    seq, n_runs = [], 0
    for value, frac, gap in runs:
        seq += [value] * max(1, int(frac * (q - 1))) + [0] * (gap + 1)
        n_runs += 1
    seq += [0] * (delays[-1] + 5)
    out, states, _ = fw.tick_many(seq, with_states=True)
    assert not out.any() and (states == QUALIFY).all()
    assert fw.counters["spurious"] == n_runs


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(params=table_params(immediate=False), value=values, hold=st.integers(0, 60),
       event=st.sampled_from(["release", "stop", "enable", "loss"]))
def test_stops_start_in_their_own_tick(params, value, hold, event):
    """After release, STOP or enable lost the accepted input is zero in the same tick, and after a
    link loss in the tick the timeout expires (last sample + timeout): from that tick on the
    output is the table's shaped stop of the accepted input cut there - no qualify time added.
    With a first gain that shows (g_0 |a| >= 2^15), the output moves toward zero in that tick."""
    delays, gains, q, _, timeout, _ = params
    if q > 0:
        timeout = max(1, min(timeout, q - 1)) if q > 1 else 0
    if timeout == 0:
        timeout, q = 10, 11
    fw = _fresh((delays, gains, q, 0, timeout, 0))
    n_on = max(q, 1) + hold
    for k in range(n_on):
        fw.radio_sample(k, value, ENABLE)
        fw.tick()
    assert fw.state == SHAPE
    before = fw.output
    tail = delays[-1] + timeout + 5
    ys, xs = [], []
    for k in range(tail):
        if event == "release":
            fw.radio_sample(n_on + k, 0, ENABLE)
        elif event == "stop":
            fw.radio_sample(n_on + k, value, ENABLE | STOP)
        elif event == "enable":
            fw.radio_sample(n_on + k, value, 0)
        ys.append(fw.tick())
        xs.append(fw.input)
    cut = n_on + (timeout - 1 if event == "loss" else 0)   # the tick whose accepted input is 0
    acc = accepted_input([value] * n_on + ([value] * (timeout - 1) if event == "loss" else []), q)
    acc = np.concatenate([acc, np.zeros(n_on + tail - acc.size, dtype=np.int64)])
    want = reference_output(acc, delays, gains)
    assert np.array_equal(np.array(ys), want[n_on:])
    assert xs[cut - n_on] == 0 and all(x == value for x in xs[:cut - n_on])
    prev = ys[cut - n_on - 1] if cut > n_on else before
    if gains[0] * abs(value) >= ONE and max(q - 1, 0) + delays[-1] < cut:  # the ramp-up was delivered
        assert abs(ys[cut - n_on]) < abs(prev)
    assert fw.counters["link_losses"] == (1 if event == "loss" else 0)


@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(params=table_params(), seq=st.lists(st.sampled_from([32767, -32767, 0, 1, -1, 20000]) | values,
                                           min_size=1, max_size=300), swap=st.integers(0, 299))
def test_output_never_leaves_full_scale(params, seq, swap):
    """Whatever the input, full-scale reversals and a table committed in the middle included,
    the output stays within -32767..32767 and within the range of the input."""
    delays, gains, q, db, to, flags = params
    fw = _fresh(params)
    out1 = fw.tick_many(seq[:swap])
    t = tb.encode_table([0] + [d + 3 for d in delays[1:]], gains, qualify_ticks=q,
                        deadband_q15=db, link_timeout_ticks=to, flags=flags, sequence=fw.active_sequence + 1)
    tb.send_table(lambda name, **f: fw.request(name, **f)[1], t, 100)
    out = np.concatenate([out1, fw.tick_many(seq[swap:])])
    lo, hi = min(0, min(seq)), max(0, max(seq))
    assert out.min() >= max(lo, -32767) and out.max() <= min(hi, 32767)


def test_reference_helpers():
    """accepted_input gates causally; reference_output is the plain convolution (checked against
    numpy) and saturates."""
    assert list(accepted_input([0, 5, 5, 0, 7, 7, 7, 0, 9], 3)) == [0, 0, 0, 0, 0, 0, 7, 0, 0]
    assert list(accepted_input([0, 5, 0, 9], 0)) == [0, 5, 0, 9]
    rng = np.random.default_rng(3)
    u = rng.integers(-32767, 32768, 300)
    d, g = [0, 3, 17], [100, 20000, 12668]
    full = np.zeros(300, dtype=np.int64)
    for dk, gk in zip(d, g):
        full[dk:] += gk * u[:300 - dk]
    assert np.array_equal(reference_output(u, d, g), (full + 16384) // ONE)
    assert reference_output([32767] * 3, [0, 1], [ONE, ONE]).tolist() == [32767, 32767, 32767]


def test_built_in_table_never_drives():
    """An erased board (no valid table) holds the output at 0 for any input, bench or radio: no
    unshaped step on a link loss because there is no motion to stop."""
    fw = Firmware()
    fw.pair()
    assert fw.active_slot == 0xFF
    out, states, inp = fw.tick_many([30000] * 50 + [NO_SAMPLE] * 50, with_states=True)
    for k in range(20):
        fw.radio_sample(k, -30000)
        assert fw.tick() == 0
    assert not out.any() and (states == QUALIFY).all() and inp[0] == 30000
    assert fw.counters["spurious"] == 0


def test_link_loss_gives_shaped_stop():
    """Radio silence for longer than the timeout: input goes to zero in the tick the timeout
    expires and the output ramps down through the taps from that tick (no jump), one link loss."""
    fw = Firmware()
    fw.load_table(delays_ticks=[0, 20, 40], gains_q15=[8192, 16384, 8192], qualify_ticks=21,
                  link_timeout_ticks=20)
    out, states, inp = fw.tick_many([20000] * 100 + [NO_SAMPLE] * 150, with_states=True)
    # the last sample came with tick 99; 20 ticks later (tick 119) the input reads zero
    assert (inp[100:119] == 20000).all() and (inp[119:] == 0).all()
    assert out[118] == 20000 and out[119] == 15000 and out[139] == 5000 and out[159] == 0
    assert fw.counters["link_losses"] == 1
    assert out[-1] == 0 and states[-1] == QUALIFY and states[119] == DRAIN


def test_radio_frames_drive_the_net():
    """Joystick samples of the paired remote over XBee RX64 API frames (both modes) reach the
    input; an RX16 frame (no 64-bit source) is foreign; a version 1 payload (no enable bit) is
    dropped and counted."""
    for mode in (1, 2):
        fw = Firmware(api_mode=mode)
        fw.load_table(delays_ticks=[0], gains_q15=[ONE], qualify_ticks=0)
        fw.pair(before=0x117D)
        for i, v in enumerate([1000, 0x7E7D, -0x1311, 5]):
            fw.radio_sample(0x117E + i, v)
            fw.tick()
            assert fw.input == v == fw.output
        c = fw.counters
        assert c["radio_samples"] == 4 and c["radio_dropped"] == 0 and c["radio_seq_gaps"] == 0
        fw.radio_sample(0x1182, 777, rx64=False)
        fw.tick()
        assert fw.input == 5 and fw.counters["radio_foreign"] == 1
        v1 = bytes([0x4A, 0x00, 0x01, 0x10, 0x27, 0x00 ^ 0x01 ^ 0x10 ^ 0x27])   # seq 256, 10000
        data = bytes([0x81, 0x00, 0x01, 40, 0]) + v1
        body = len(data).to_bytes(2, "big") + data + bytes([0xFF - (sum(data) & 0xFF)])
        fw.radio_bytes(b"\x7e" + body)   # no byte needs escaping
        fw.tick()
        assert fw.input == 5 and fw.counters["radio_dropped"] == 1


def test_bad_table_rejected_table_in_force_stays():
    fw = Firmware()
    fw.load_table(delays_ticks=[0, 10], gains_q15=[16384, 16384], qualify_ticks=25, sequence=4)
    bad = tb.encode_table([0, 10], [16384, 16383], qualify_ticks=25, sequence=5)
    with pytest.raises(RuntimeError, match="BAD_GAIN_SUM"):
        fw.load_table(bad)
    with pytest.raises(RuntimeError, match="BAD_LINK_TIMEOUT"):
        fw.load_table(tb.encode_table([0], [32768], qualify_ticks=20, link_timeout_ticks=20, sequence=5))
    with pytest.raises(RuntimeError, match="BAD_SEQUENCE"):
        fw.load_table(tb.encode_table([0], [32768], sequence=3))
    assert fw.active_sequence == 4 and fw.active_taps()["gains_q15"] == [16384, 16384]
    assert fw.last_error == wire.ERRORS["BAD_SEQUENCE"]
