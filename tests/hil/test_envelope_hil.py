"""Firmware in the loop over an envelope (issue 14, hil/envelope.py): the native firmware runs a
scheduled family (a table set, the rope length posted as ROPE_LENGTH or read from the 4-20 mA
loop) while the multibody crane travels and hoists.

The crane is the paper's mini crane with link 1 hoisted 0.12-1.2 m (its family designs in about a
minute), travelling at 0.3 m/s so that its swing stays near the 5 deg its bands cover; the bay crane's figures are in bench/envelope.py. Checked: the residual at every
point of a 5 x 1 rope-length grid (the crane has one load) and with the modes off by +-10 %;
the one mid-envelope table failing at an end; lowering and raising while travelling, the table
following the rope; the travel against the closed form of each increment with its own table
(hil.envelope.expected_travel_m); no output step at a switch above what one table makes; a rope
sensor fault mid-move (a broken 4-20 mA loop) ending in a shaped stop with the robust table."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import plant
from hil import envelope as he
from hil.firmware import reference_output
from host import table as tb
from host import wire
from host.design import DEFAULT_LINK_TIMEOUT_MS, DEFAULT_QUALIFY_MS

CRANE_FILE = Path(__file__).resolve().parents[1] / "data" / "fmi-hoist.toml"
TICK_US = 5000
#: The native build's ring (wire.json build default): the test crane's tables fit it.
RING_TICKS = int(wire.SPEC["build"]["ring_ticks"])


@pytest.fixture(scope="module")
def crane():
    # at 0.3 m/s (the file's 1 m/s swings the crane well past the 5 deg its bands cover)
    return plant.load_crane(CRANE_FILE).replace(full_speed_mps=0.3)


@pytest.fixture(scope="module")
def fd(crane):
    from host.family import design_crane_family

    return design_crane_family(crane, tick_us=TICK_US, max_taps=32, ring_ticks=RING_TICKS, max_tables=16, vtol=0.05,
                               insensitivity=0.4, max_amplitude_deg=5.0, qualify_ms=DEFAULT_QUALIFY_MS,
                               link_timeout_ms=DEFAULT_LINK_TIMEOUT_MS,
                               resolution_m=0.1)


@pytest.fixture(scope="module")
def mid_table(crane, fd):
    """The one table designed for the middle of the envelope (its own bands only)."""
    from host.family import crane_bands_over
    from shapers import design_table, widen_bands

    env = crane.envelope
    mid = 0.5 * (env.length_min_m + env.length_max_m)
    over = crane_bands_over(crane, max_amplitude_deg=5.0)
    q = design_table(widen_bands(over(mid, mid), 0.4), vtol=0.05, sample_time_s=TICK_US * 1e-6, max_taps=32,
                     max_delay_ticks=RING_TICKS - 1)
    return tb.encode_table(q.delays_ticks.tolist(), q.gains_q.tolist(), qualify_ticks=fd.qualify_ticks,
                           link_timeout_ticks=fd.link_timeout_ticks, sample_period_us=TICK_US, sequence=1)


def _compare(crane, fd, tables, move, rope_source="COMMAND"):
    return he.compare(crane, tables, move, qualify_ticks=fd.qualify_ticks, link_timeout_ticks=fd.link_timeout_ticks,
                      tick_us=TICK_US, rope_source=rope_source)


def test_the_family_meets_5_percent_at_every_grid_point_and_10_with_the_modes_off(crane, fd, mid_table):
    assert len(fd.family.segments) >= 3
    worst = {1.0: 0.0, 0.9: 0.0, 1.1: 0.0}
    mid_ends = []
    for mv in he.envelope_grid(crane, 5, travel_m=0.5, mode_scales=(1.0, 0.9, 1.1)):
        c = _compare(crane, fd, {"family": fd.encode(1), "mid": mid_table}, mv)
        fam = c.runs["family"]
        # the table in force is the segment of the rope length (no switch: the rope is fixed)
        k = fd.family.segments.index(fd.family.segment_for(mv.length_m))
        assert set(fam.table_index.tolist()) == {k}, mv.label
        assert fam.command_q15[-1] == 0 and c.unshaped.metrics.residual_deg[0] > 1.0
        worst[mv.mode_scale] = max(worst[mv.mode_scale], fam.residual_pct())
        if mv.mode_scale == 1.0 and mv.length_m in (crane.envelope.length_min_m, crane.envelope.length_max_m):
            mid_ends.append(c.residual_pct("mid"))
    assert worst[1.0] <= 5.0, worst
    assert worst[0.9] <= 10.0 and worst[1.1] <= 10.0, worst
    # the single mid-envelope table fails at an end of the envelope
    assert max(mid_ends) > 10.0, mid_ends


def test_hoisting_while_travelling_follows_the_rope_without_a_step_or_lost_travel(crane, fd):
    mu = he.mean_delays_s(fd.family)
    gains = [s.quantized.gains_q for s in fd.family.segments]
    lowering, raising = he.hoist_moves(crane, travel_m=4.5, hoist_start_s=4.0, hoist_time_s=8.0)
    for mv in (lowering, raising):
        c = _compare(crane, fd, {"family": fd.encode(1)}, mv)
        r = c.runs["family"]
        sw = he.switching(r)
        first = fd.family.segments.index(fd.family.segment_for(mv.length_m))
        last = fd.family.segments.index(fd.family.segment_for(float(r.length_m[-1])))
        assert sw["switches"] >= 2 and r.table_index[0] == first and r.table_index[-1] == last, (mv.label, sw)
        assert r.residual_pct() <= 5.0, (mv.label, r.metrics.residual_pct)
        # final velocity exact; the travel is each increment's with its own table, to 0.5 %
        assert r.command_q15[-1] == 0
        expected = he.expected_travel_m(r, mu, crane.full_speed_mps, fd.qualify_ticks)
        assert abs(r.metrics.travel_m - expected) <= 0.005 * abs(expected), (r.metrics.travel_m, expected)
        # no output step above the largest a single table makes from these increments
        dx = np.abs(np.diff(np.concatenate([[0], r.input_q15.astype(np.int64)]))).max()
        bound = max(int(g.max()) for g in gains) * dx / tb.GAIN_ONE_Q15 + 1
        assert sw["largest_step"] <= bound, (sw, bound)
        # while the stick is held after the switches, the output is the held input exactly
        held = (r.joystick_q15 == 32767)
        k_last_switch = int(np.flatnonzero(np.diff(r.table_index.astype(int)))[-1])
        tail = np.flatnonzero(held)[-1]
        assert k_last_switch < tail and np.all(r.command_q15[k_last_switch:tail] == 32767)


@pytest.mark.parametrize("source", ["ADC", "COMMAND"])
def test_a_rope_sensor_fault_mid_move_ends_in_a_shaped_stop_with_the_robust_table(crane, fd, source):
    env = crane.envelope
    if source == "ADC":
        fields = {**he.adc_calibration(env.length_min_m, env.length_max_m), "hysteresis_mm": 50}
        design = dataclasses.replace(fd, rope_source="ADC", set_fields=fields)
    else:
        design = fd
    mv = he.Move(length_m=0.9, travel_m=6.0, fault_s=4.0)
    c = _compare(crane, design, {"family": design.encode(1)}, mv, rope_source=source)
    r = c.runs["family"]
    k_f = int(4.0 / 0.005)
    assert r.rope_fault[k_f - 1] == 0 and r.rope_fault[-1] != 0
    assert r.table_index[-1] == fd.robust_index != r.table_index[k_f - 1]
    # stopped by the fault, not by the release: the input went to 0 while the stick was held
    k0 = k_f + int(np.flatnonzero(r.input_q15[k_f:] == 0)[0])
    assert r.joystick_q15[k0] == 32767 and r.command_q15[-1] == 0
    # a shaped stop with the robust table: from the stop on, the output is that table's step
    # down (the reference convolution of hil.firmware, independent of the C code)
    q = fd.family.segments[fd.robust_index].quantized
    d = int(q.delays_ticks[-1])
    held = [32767] * (d + 1) + [0] * (d + 2)
    ref = reference_output(held, q.delays_ticks.tolist(), q.gains_q.tolist())[d + 1:]
    np.testing.assert_array_equal(r.command_q15[k0:k0 + d + 2], ref)
    # its swing: what the robust table's V at this rope length predicts (frequency domain, the
    # crane's own bands), give or take the two modes' mix in each link's swing
    from host.family import crane_bands_over
    from shapers import envelope_worst

    predicted = 100.0 * envelope_worst(q, crane_bands_over(crane, max_amplitude_deg=5.0), mv.length_m,
                                       mv.length_m)[0]
    assert 2.0 < r.residual_pct() <= 1.25 * predicted + 1.0, (r.metrics.residual_pct, predicted)
    # one fault in the run, where the signal failed (COMMAND: 100 ticks later, when the last
    # posted length goes stale); the counter also has the set's first ticks with COMMAND,
    # before the PLC's first ROPE_LENGTH (no length known yet: a fault too)
    rises = np.flatnonzero(np.diff(r.rope_fault.astype(int)) > 0) + 1
    assert rises.size == 1 and k_f <= rises[0] <= k_f + fd.set_fields.get("rope_stale_ticks", 0) + 1, rises
    assert r.counters["rope_faults"] == (1 if source == "ADC" else 2)


def test_a_replayed_table_timeline_reproduces_the_run_and_only_the_posted_rope_selects(crane, fd):
    """``run_move(rope_mm=...)``: the rope posted per tick decides the table; posting the middle
    of the segment of the table a run had in force at each tick reproduces that run's output
    exactly, and a rope held at one segment's middle keeps that table whatever the move does."""
    from hil.e2e_envelope import segment_mm

    mids = np.array(segment_mm(fd))
    lowering, _ = he.hoist_moves(crane, travel_m=4.5, hoist_start_s=4.0, hoist_time_s=8.0)
    image = fd.encode(1)
    r = he.run_move(crane, image, lowering)
    assert he.switching(r)["switches"] >= 2
    again = he.run_move(crane, image, lowering, rope_mm=mids[r.table_index.astype(np.int64)])
    np.testing.assert_array_equal(again.table_index, r.table_index)
    np.testing.assert_array_equal(again.command_q15, r.command_q15)
    np.testing.assert_allclose(again.theta_deg, r.theta_deg)       # the crane follows the move's rope
    held = he.run_move(crane, image, lowering, rope_mm=np.full(r.t_s.size, mids[1]))
    assert set(held.table_index.tolist()) == {1}
    with pytest.raises(ValueError, match="rope_mm"):
        he.run_move(crane, image, lowering, rope_mm=mids[:3])
