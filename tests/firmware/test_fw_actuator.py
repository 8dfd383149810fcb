"""Property tests of the output stage's actuator compensation through libcrane_fw.so (hypothesis).

The device runs a table set of one tap (gain 1.0 at delay 0, qualify 0), so the shaped command
y of each tick is the bench input of that tick; the block under test sits on axis 0. A model
written here from docs/firmware.md "Actuator compensation" (exact integer arithmetic in Python,
not the C expressions) predicts every output. The properties the issue asks for are also stated
on their own: zero input gives zero output, the map is monotonic (no rate limit), the output
never exceeds full scale, the rate limit holds; and a STOP under STOP_IMMEDIATE is not delayed by
the rate limit. The validator's bounds are checked field by field on both sides (host and C).
"""
from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.firmware import Firmware
from host import table as tb
from host import wire

FS = 32767
LIM = tb.ACTUATOR_LIMITS
ENABLE, STOP = wire.JOY_FLAGS["ENABLE"], wire.JOY_FLAGS["STOP"]


@st.composite
def blocks(draw, rate: bool | None = None) -> tb.ActuatorBlock:
    engage = draw(st.integers(1, LIM["engage_max_q15"]))
    travel_ticks = LIM["max_full_travel_us"] // wire.DEFAULT_TICK_US
    min_rate = -(-FS // travel_ticks)
    r = 0
    if rate is None:
        rate = draw(st.booleans())
    if rate:
        r = draw(st.integers(min_rate, 40000))
    return tb.ActuatorBlock(
        deadband_pos_q15=draw(st.integers(0, LIM["deadband_max_q15"])),
        deadband_neg_q15=draw(st.integers(0, LIM["deadband_max_q15"])),
        scale_pos_q15=draw(st.integers(LIM["scale_min_q15"], LIM["scale_max_q15"])),
        scale_neg_q15=draw(st.integers(LIM["scale_min_q15"], LIM["scale_max_q15"])),
        engage_q15=engage, release_q15=draw(st.integers(0, engage - 1)), rate_q15_per_tick=r)


def model(b: tb.ActuatorBlock, ys: list[int], stops: list[bool] | None = None) -> list[int]:
    """The compensation as docs/firmware.md states it, from rest."""
    out, prev, engaged = [], 0, 0
    for n, y in enumerate(ys):
        if stops is not None and stops[n]:
            engaged, prev = 0, 0
            out.append(0)
            continue
        sign = (y > 0) - (y < 0)
        mag = abs(y)
        side = "pos" if y > 0 else "neg"
        if sign == 0:
            engaged = 0
        elif (engaged == sign and mag > b["release_q15"]) or mag >= b["engage_q15"]:
            engaged = sign
        else:
            engaged = 0
        m = 0
        if sign:
            m = (2 * mag * b[f"scale_{side}_q15"] + 32768) // 65536     # round half up of |y| S / 2^15
            m = min(FS, m + (b[f"deadband_{side}_q15"] if engaged else 0))
        target = sign * m
        r = b["rate_q15_per_tick"]
        if r:
            target = prev + max(-r, min(r, target - prev))
        out.append(target)
        prev = target
    return out


def device(block: tb.ActuatorBlock, *, flags: int = 0, axes: int = 1) -> Firmware:
    fw = Firmware()
    fw.load_table(tb.encode_set([([0], [32768])], qualify_ticks=0, sequence=fw.active_sequence + 1,
                                flags=flags, actuators=[block] * axes))
    return fw


def run(fw: Firmware, ys: list[int]) -> tuple[list[int], list[int]]:
    out, cmd = [], []
    for y in ys:
        fw.joystick(int(y))
        fw.tick()
        out.append(fw.axis_output(0))
        cmd.append(fw.axis_command(0))
    return out, cmd


inputs = st.lists(st.integers(-FS, FS) | st.integers(-4000, 4000) | st.sampled_from([0, 1, -1, 2, -2]),
                  min_size=1, max_size=60)   # the middle range: around engage and release
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(blocks(), inputs)
def test_device_matches_the_model_and_stays_within_full_scale(b, ys):
    fw = device(b)
    out, cmd = run(fw, ys)
    assert cmd == ys                      # one tap of 1.0: the shaped command is the input
    assert out == model(b, ys)
    assert all(-FS <= v <= FS for v in out)


@SETTINGS
@given(blocks(), st.integers(1, 200))
def test_zero_input_gives_zero_output(b, n):
    fw = device(b)
    out, _ = run(fw, [0] * n)
    assert out == [0] * n
    # and after motion, zero again: at once without a rate limit, else within |prev| / rate ticks
    out, _ = run(fw, [FS, -FS, 0])
    r = b["rate_q15_per_tick"]
    settle = 1 if r == 0 else -(-2 * FS // r) + 1
    out, _ = run(fw, [0] * settle)
    assert out[-1] == 0
    if r == 0:
        assert out == [0] * settle


@SETTINGS
@given(blocks(rate=False), inputs)
def test_compensation_is_monotonic(b, ys):
    fw = device(b)
    out, _ = run(fw, ys)
    for (y0, u0), (y1, u1) in zip(zip(ys, out), zip(ys[1:], out[1:])):
        assert (u1 - u0) * (y1 - y0) >= 0, (y0, u0, y1, u1)
        if y1 == y0:
            assert u1 == u0


@SETTINGS
@given(blocks(rate=True), inputs)
def test_rate_limit_holds(b, ys):
    fw = device(b)
    out, _ = run(fw, ys)
    prev = 0
    for u in out:
        assert abs(u - prev) <= b["rate_q15_per_tick"]
        prev = u


def test_jump_past_the_band_in_the_direction_of_motion():
    b = tb.ActuatorBlock(deadband_pos_q15=4915, deadband_neg_q15=3277, scale_pos_q15=30000,
                         scale_neg_q15=36000, engage_q15=300, release_q15=100)
    fw = device(b)
    out, _ = run(fw, [299, 300, 101, 100, 0, -300, -101, -100])
    assert out[0] == round(299 * 30000 / 32768)                       # not engaged yet: scaled only
    assert out[1] == 4915 + round(300 * 30000 / 32768)                # engaged: the jump
    assert out[2] == 4915 + round(101 * 30000 / 32768)                # hysteresis: still engaged
    assert out[3] == round(100 * 30000 / 32768)                       # released at release_q15
    assert out[4] == 0
    assert out[5] == -(3277 + round(300 * 36000 / 32768))
    assert out[6] == -(3277 + round(101 * 36000 / 32768))
    assert out[7] == -round(100 * 36000 / 32768)


@pytest.mark.parametrize("rate", [700, 745, 1000, 3001])   # ramps of 47, 44, 33 and 11 ticks
def test_stop_immediate_is_not_delayed_by_the_rate_limit(rate):
    b = tb.ActuatorBlock(deadband_pos_q15=3000, engage_q15=10, rate_q15_per_tick=rate)
    for immediate in (True, False):
        fw = device(b, flags=wire.TABLE_FLAGS["STOP_IMMEDIATE"] if immediate else 0)
        fw.pair()
        out = []
        for k in range(80):
            fw.radio_sample(k, FS, ENABLE)
            fw.tick()
            out.append(fw.axis_output(0))
        assert out[0] == rate and out[-1] == FS                      # ramped up at the rate limit
        fw.radio_sample(80, FS, ENABLE | STOP)
        fw.tick()
        if immediate:
            assert fw.axis_output(0) == 0 and fw.axis_command(0) == 0   # zero in the same tick
        else:   # the shaped stop: the one-tap command drops at once, the output at the rate limit
            assert fw.axis_command(0) == 0 and fw.axis_output(0) == FS - rate
            assert fw.state == wire.STATES["DRAIN"]
            n = 1
            while fw.axis_output(0) != 0:
                assert fw.state == wire.STATES["DRAIN"]                # ramping: not at rest
                fw.radio_sample(80 + n, 0, ENABLE)
                fw.tick()
                n += 1
            assert n == -(-FS // rate)
            assert fw.state == wire.STATES["QUALIFY"]                  # at rest the tick it reaches 0
            for k in range(3):
                fw.radio_sample(80 + n + k, 0, ENABLE)
                fw.tick()
                assert fw.state == wire.STATES["QUALIFY"] and fw.axis_output(0) == 0


def test_a_table_swap_waits_for_the_ramp_to_rest():
    # a pending table comes into force only at an idle tick: while the output still ramps to 0
    # under the rate limit the old table (its block, its rate) stays, so the ramp is never cut
    b = tb.ActuatorBlock(engage_q15=10, rate_q15_per_tick=1000)
    fw = device(b)
    run(fw, [FS] * 40)
    assert fw.axis_output(0) == FS
    seq = fw.active_sequence
    _, info = fw.request("INFO")      # the new table sent while the axis moves: it waits, pending
    tb.send_table(lambda name, **f: fw.request(name, **f)[1],
                  tb.encode_set([([0], [32768])], qualify_ticks=0, sequence=seq + 1), int(info["chunk_max_bytes"]))
    assert fw.pending and fw.active_sequence == seq
    out, n = [], 0
    while True:
        fw.joystick(0)
        fw.tick()
        n += 1
        out.append(fw.axis_output(0))
        if fw.active_sequence != seq:
            break
        assert n < 100
    ramp = -(-FS // 1000)
    assert out[:ramp] == [max(0, FS - 1000 * (k + 1)) for k in range(ramp)]   # the whole ramp ...
    assert n == ramp + 1                                                       # ... then the swap


def test_every_axis_runs_its_own_block():
    axes = wire.BUILD_AXES
    bs = [tb.ActuatorBlock(deadband_pos_q15=1000 * (i + 1), deadband_neg_q15=700 * (i + 1),
                           scale_pos_q15=30000 + 1000 * i, engage_q15=20 + i, release_q15=5,
                           rate_q15_per_tick=(0, 4000, 9000)[i % 3]) for i in range(axes)]
    fw = Firmware()
    fw.load_table(tb.encode_set([([0], [32768])], qualify_ticks=0, sequence=fw.active_sequence + 1,
                                actuators=bs))
    ys = [0, 100, 5000, 30000, 30000, -200, -30000, 0, 0, 0]
    outs = [[] for _ in range(axes)]
    for y in ys:
        fw.joystick_axes([y * (1 if i % 2 == 0 else -1) for i in range(axes)])
        fw.tick()
        for i in range(axes):
            outs[i].append(fw.axis_output(i))
    for i in range(axes):
        assert outs[i] == model(bs[i], [y * (1 if i % 2 == 0 else -1) for y in ys]), i


def test_no_actuator_section_is_unchanged_and_other_axes_pass_through():
    b = tb.ActuatorBlock(deadband_pos_q15=5000, deadband_neg_q15=5000)
    fw = device(b)                        # a block for axis 0 only
    fw.joystick_axes([1000, 1000, 1000])
    fw.tick()
    assert fw.axis_output(0) == 6000 and fw.axis_output(1) == 1000 == fw.axis_command(1)


@pytest.mark.parametrize("field,value", [
    ("deadband_pos_q15", LIM["deadband_max_q15"] + 1), ("deadband_neg_q15", LIM["deadband_max_q15"] + 1),
    ("scale_pos_q15", LIM["scale_min_q15"] - 1), ("scale_neg_q15", LIM["scale_max_q15"] + 1),
    ("engage_q15", 0), ("engage_q15", LIM["engage_max_q15"] + 1), ("release_q15", 1),
    ("rate_q15_per_tick", -(-FS // (LIM["max_full_travel_us"] // wire.DEFAULT_TICK_US)) - 1),
])
def test_validator_refuses_out_of_range_fields(field, value):
    ok = {"engage_q15": 1}
    img_ok = tb.encode_set([([0], [32768])], qualify_ticks=0, actuators=[tb.ActuatorBlock(**ok)])
    img = tb.encode_set([([0], [32768])], qualify_ticks=0, actuators=[tb.ActuatorBlock(**{**ok, field: value})])
    fw = Firmware()
    assert fw.validate(img_ok) == tb.validate_table(img_ok, 5000) == wire.ERRORS["OK"]
    assert fw.validate(img) == tb.validate_table(img, 5000) == wire.ERRORS["BAD_ACTUATOR"]


def test_validator_bounds_are_inclusive():
    b = tb.ActuatorBlock(deadband_pos_q15=LIM["deadband_max_q15"], deadband_neg_q15=0,
                         scale_pos_q15=LIM["scale_min_q15"], scale_neg_q15=LIM["scale_max_q15"],
                         engage_q15=LIM["engage_max_q15"], release_q15=LIM["engage_max_q15"] - 1,
                         rate_q15_per_tick=-(-FS // (LIM["max_full_travel_us"] // wire.DEFAULT_TICK_US)))
    img = tb.encode_set([([0], [32768])], qualify_ticks=0, actuators=[b])
    assert Firmware().validate(img) == tb.validate_table(img, 5000) == wire.ERRORS["OK"]


@pytest.mark.parametrize("axes,code", [(0, "BAD_ACTUATOR"), (wire.BUILD_AXES + 1, "BAD_ACTUATOR")])
def test_section_axes_out_of_range(axes, code):
    img = bytearray(tb.encode_set([([0], [32768])], qualify_ticks=0, actuators=[tb.ActuatorBlock()] * max(axes, 1)))
    pos = len(img) - 4 - tb._ACT_SIZE * max(axes, 1) - tb._ACT_HEAD_SIZE
    img[pos:pos + 2] = axes.to_bytes(2, "little")
    img[-4:] = wire.crc32(bytes(img[:-4])).to_bytes(4, "little")
    assert Firmware().validate(bytes(img)) == tb.validate_table(bytes(img), 5000) == wire.ERRORS[code]


def test_a_taps_table_with_the_actuator_flag_is_bad_flags():
    img = tb.encode_table([0], [32768], flags=wire.TABLE_FLAGS["ACTUATOR"])
    assert Firmware().validate(img) == tb.validate_table(img, 5000) == wire.ERRORS["BAD_FLAGS"]


def test_round_trip_decode():
    b = tb.ActuatorBlock(deadband_pos_q15=10, rate_q15_per_tick=2000)
    d = tb.decode_set(tb.encode_set([([0], [32768])], qualify_ticks=0, actuators=[b, tb.ActuatorBlock()]))
    assert d["actuators"] == [b, tb.ActuatorBlock()] and d["flags"] & wire.TABLE_FLAGS["ACTUATOR"]
    assert tb.decode_set(tb.encode_set([([0], [32768])], qualify_ticks=0))["actuators"] is None
