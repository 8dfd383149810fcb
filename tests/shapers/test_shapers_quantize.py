"""Quantisation: exact fixed-point sums, tick rounding, worst V of what the device runs."""
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from shapers import ei, make_shaper, quantize, zv, zvd
from shapers.quantize import QuantizedShaper, largest_remainder
from shapers_reference import worst_textbook


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(1e-4, 1.0), st.floats(0.0, 2.0)), min_size=1, max_size=9),
       st.sampled_from([15, 31]))
def test_quantized_gains_sum_exactly_to_one(imps, q):
    sh = make_shaper([p[0] for p in imps], [p[1] for p in imps])
    qs = quantize(sh, 0.005, q, improve=False)
    assert int(qs.gains_q.sum()) == 2 ** q
    assert np.all(qs.gains_q > 0)
    assert qs.delays_ticks[0] == 0 and np.all(np.diff(qs.delays_ticks) > 0)
    back = qs.as_shaper()
    assert back.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 10.0), min_size=1, max_size=12).filter(lambda w: sum(w) > 0),
       st.integers(1, 2 ** 31))
def test_largest_remainder_properties(w, total):
    g = largest_remainder(np.array(w), total)
    assert int(g.sum()) == total
    exact = np.array(w) / sum(w) * total
    assert np.all(np.abs(g - exact) < 1.0 + 1e-6)


def test_zvd_quantizes_exactly():
    qs = quantize(zvd(1.0), 0.005, 15)
    assert qs.delays_ticks.tolist() == [0, 100, 200]
    assert qs.gains_q.tolist() == [8192, 16384, 8192]


def test_grid_design_quantized_within_tolerance(grid_any, grid_k7):
    for sh in (grid_any, grid_k7):
        for q in (15, 31):
            qs = quantize(sh, 0.005, q)
            run = qs.as_shaper()
            assert len(run.worst_v) == 2
            assert run.max_worst_v <= 0.05 + 0.001
            assert np.array_equal(qs.delays_ticks, np.rint(sh.times_s / 0.005).astype(int))


def test_continuous_design_quantized_reports_worst_v(direct7):
    run = quantize(direct7, 0.005, 15).as_shaper()
    assert run.worst_v and all(v > 0 for v in run.worst_v)
    assert abs(run.max_worst_v - direct7.max_worst_v) < 0.02  # tick rounding moves V a little


def test_quantize_bad_input():
    with pytest.raises(ValueError, match="q_bits"):
        quantize(zvd(1.0), 0.005, 40)
    with pytest.raises(ValueError, match="sample_time_s"):
        quantize(zvd(1.0), 0.0)


def _nearest_tick(t_s, dt_s):
    """Nearest integer tick of ``t_s``, written out without numpy's rounding."""
    return int(math.floor(t_s / dt_s + 0.5))


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(0.05, 1.0), st.floats(0.0, 1.0)), min_size=2, max_size=6,
                unique_by=lambda imp: imp[1]),  # impulse times distinct: a shaper's times increase
       st.sampled_from([0.005, 0.01]))
def test_each_tap_is_at_the_nearest_tick_of_its_impulses(imps, dt):
    # the device applies an impulse at its nearest tick: the delay error is at most half a tick
    # (flooring would make it up to a whole tick, which lifts the residual vibration); taps whose
    # impulses round to the same tick are merged, gains added: every gain is the floor or the
    # ceiling of the exact merged amplitude in Q15
    sh = make_shaper([p[0] for p in imps], [p[1] for p in imps], merge_tol_s=0.0)
    frac = (sh.times_s / dt) % 1.0
    assume(np.all(np.abs(frac - 0.5) > 1e-6))  # no exact tie between two ticks
    qs = quantize(sh, dt, 15, improve=False)
    merged: dict[int, float] = {}
    for a, t in zip(sh.amplitudes, sh.times_s):
        tick = _nearest_tick(t, dt)
        merged[tick] = merged.get(tick, 0.0) + float(a)
    first = min(merged)
    taps = dict(zip(qs.delays_ticks.tolist(), qs.gains_q.tolist()))
    assert set(taps) <= {k - first for k in merged}, "a tap at a tick no impulse rounds to"
    for tick, amp in merged.items():
        exact = amp * 2 ** 15
        if tick - first in taps:
            assert math.floor(exact) <= taps[tick - first] <= math.ceil(exact)
        else:  # dropped: only a gain that rounds to zero may be
            assert exact < 1.0


def test_off_grid_ei_taps_rounded_not_floored():
    # EI at 1.1007 Hz (the crane's first mode): its impulses fall at 0.85 and 0.70 of a 5 ms
    # tick, so the nearest ticks are one above the floors
    e = ei(1.1007)
    dt = 0.005
    qs = quantize(e, dt, 15)
    assert qs.delays_ticks.tolist() == [_nearest_tick(t, dt) for t in e.times_s]
    err = qs.delays_ticks * dt - e.times_s
    assert np.all(np.abs(err) <= dt / 2 + 1e-12)


def _largest_remainder_reference(w, total):
    """Hamilton's method written out: floors, then one unit each to the largest remainders."""
    exact = [x / sum(w) * total for x in w]
    out = [math.floor(e) for e in exact]
    by_remainder = sorted(range(len(w)), key=lambda i: (-(exact[i] - out[i]), i))
    for i in by_remainder[:total - sum(out)]:
        out[i] += 1
    return out


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(0, 1000), min_size=1, max_size=8).filter(lambda w: sum(w) > 0),
       st.integers(1, 2 ** 20))
def test_largest_remainder_is_hamiltons_method(w, total):
    # integer weights keep the remainders exact, so ties are real ties (to the earlier index)
    assert largest_remainder(np.array(w, dtype=float), total).tolist() == \
        _largest_remainder_reference(w, total)


@pytest.mark.parametrize("f_hz, q", [(1.17, 6), (1.17, 8), (2.6, 15), (4.3, 15)])
def test_improved_gains_stay_roundings_and_never_raise_v(f_hz, q):
    # the single-LSB swaps keep every gain the floor or the ceiling of its exact value and are
    # kept only while they lower the worst V: the result is never worse than plain rounding
    e = ei(f_hz)
    plain, better = quantize(e, 0.005, q, improve=False), quantize(e, 0.005, q)
    assert better.delays_ticks.tolist() == plain.delays_ticks.tolist()
    exact = e.amplitudes * 2 ** q
    assert np.all(better.gains_q >= np.floor(exact)) and np.all(better.gains_q <= np.ceil(exact))
    assert int(better.gains_q.sum()) == 2 ** q
    b = e.bands[0]

    def v(qs):
        return worst_textbook(qs.gains_q / 2 ** q, qs.delays_ticks * 0.005, b.low_hz, b.high_hz,
                              b.damping, n=2001)
    assert v(better) <= v(plain) + 1e-9


def test_improve_finds_the_better_rounding_at_coarse_q():
    # EI at 1.17 Hz in Q6: exact gains 16.8, 30.4, 16.8; largest remainder gives 17, 30, 17
    # (V = 6.3 % on the band), the rounding 17, 31, 16 has V = 3.3 %
    e = ei(1.17)
    b = e.bands[0]
    qs = quantize(e, 0.005, 6)
    v = worst_textbook(qs.gains_q / 64, qs.delays_ticks * 0.005, b.low_hz, b.high_hz, 0.0, n=4001)
    v_plain = worst_textbook([17 / 64, 30 / 64, 17 / 64], qs.delays_ticks * 0.005, b.low_hz,
                             b.high_hz, 0.0, n=4001)
    assert v_plain > 0.06 and v < 0.04
    assert qs.as_shaper().max_worst_v == pytest.approx(v, abs=1e-4)


def test_a_first_tap_rounded_to_zero_is_dropped_and_delays_restart_at_zero():
    # a 1e-6 first impulse is below one Q15 LSB: it is dropped, and the delays count from the
    # first tap that remains (t = 0.101 s -> tick 20; 0.6 s -> tick 120)
    sh = make_shaper([1e-6, 0.5, 0.5], [0.0, 0.101, 0.6])
    qs = quantize(sh, 0.005, 15)
    assert qs.delays_ticks.tolist() == [0, _nearest_tick(0.6, 0.005) - _nearest_tick(0.101, 0.005)]
    assert qs.gains_q.tolist() == [16384, 16384]


def test_defaults_are_the_firmware_tick_and_gain_format():
    # the firmware's taps table (firmware/spec/wire.json): 5 ms default tick, gains in Q15
    spec = json.loads((Path(__file__).resolve().parents[2] / "firmware" / "spec" / "wire.json")
                      .read_text(encoding="utf-8"))
    qs = quantize(zvd(1.0))
    assert qs.sample_time_s == spec["tick"]["default_period_us"] * 1e-6
    assert 2 ** qs.q_bits == spec["table"]["gain_one_q15"]
    assert qs.n_taps == 3 and qs.duration_ticks == int(qs.delays_ticks[-1]) == 200


def test_quantized_shaper_is_frozen_and_compared_by_identity():
    qs = quantize(zvd(1.0), 0.005, 15)
    with pytest.raises(dataclasses.FrozenInstanceError):
        qs.q_bits = 31
    assert qs == qs and qs != quantize(zvd(1.0), 0.005, 15)  # arrays: no field-wise equality


def test_as_shaper_is_what_the_device_runs():
    # gains / 2**q at ticks * dt, kind names the source and the format, verified on its bands
    e = ei(1.17)
    qs = quantize(e, 0.005, 15)
    run = qs.as_shaper()
    assert run.kind == "ei@q15"
    assert run.amplitudes.tolist() == pytest.approx((qs.gains_q / 32768).tolist(), abs=1e-15)
    assert run.times_s.tolist() == pytest.approx((qs.delays_ticks * 0.005).tolist(), abs=1e-15)
    assert run.bands == e.bands
    bare = QuantizedShaper(qs.delays_ticks, qs.gains_q, 0.005, 15)
    assert bare.as_shaper().kind == "shaper@q15" and bare.as_shaper().bands == ()


@pytest.mark.parametrize("w", [[[1.0, 2.0]], [], [1.0, -0.5], [1.0, float("nan")], [0.0, 0.0]])
def test_largest_remainder_rejects_bad_weights(w):
    with pytest.raises(ValueError, match="weights"):
        largest_remainder(np.array(w, dtype=float), 100)


def test_q_bits_range_is_1_to_31_and_single_lsb_taps_are_kept():
    sh = make_shaper([0.5, 2.0 ** -15, 0.5 - 2.0 ** -15], [0.0, 0.1, 0.3])
    assert quantize(sh, 0.005, 15).gains_q.tolist() == [16384, 1, 16383]
    assert quantize(sh, 0.005, 1).gains_q.sum() == 2 and quantize(sh, 0.005, 31).q_bits == 31
    for bad in (0, 32, 2.5):
        with pytest.raises(ValueError, match="q_bits"):
            quantize(sh, 0.005, bad)


def test_without_improve_the_gains_are_plain_largest_remainder():
    e = ei(1.17)  # has bands, so improve could act: it must not when switched off
    qs = quantize(e, 0.005, 6, improve=False)
    assert qs.gains_q.tolist() == _largest_remainder_reference(e.amplitudes.tolist(), 64)


def test_two_tap_shapers_are_improved_too():
    # ZV (0.7 Hz, z = 0.05) in Q6: exact gains 34.51, 29.49; largest remainder gives 35, 29, the
    # other rounding 34, 30 has the lower worst V on the band (textbook), and improve finds it
    sh = zv(0.7, 0.05)
    b = sh.bands[0]
    plain, better = quantize(sh, 0.005, 6, improve=False), quantize(sh, 0.005, 6)

    def v(qs):
        return worst_textbook(qs.gains_q / 64, qs.delays_ticks * 0.005, b.low_hz, b.high_hz, 0.05,
                              n=2001)
    assert plain.gains_q.tolist() == _largest_remainder_reference(sh.amplitudes.tolist(), 64)
    assert v(better) < v(plain) - 1e-3
