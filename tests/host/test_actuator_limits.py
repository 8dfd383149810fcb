"""host.actuator's rate-limit designs at their boundaries (issue 11: the survivors of its mutation
run asked for these): the largest tap the rate admits, the boxcar's shortest length, the spread's
centring and remainders, and the build's tap and ring limits, each against a figure worked out
by hand or by brute force over every gain."""
from fractions import Fraction
import math

import numpy as np
import pytest

from host import wire
from host.actuator import RateLimitInfeasible, max_part_q15, respect_rate_limit, spread_oversize_taps

FS = 32767
ONE = 32768


def _largest_admissible_gain(rate: int, scale: int) -> int:
    """By brute force: the largest Q15 gain whose part of a full-scale step, rounded up, is within
    the rate (0 when none is)."""
    ok = [g for g in range(1, ONE + 1)
          if math.ceil(Fraction(g * scale * FS, ONE * ONE)) <= rate]
    return max(ok, default=0)


@pytest.mark.parametrize("gains,scale", [([1], 32768), ([32768], 32768), ([100, 20000, 12668], 31000),
                                         ([16384, 16384], 29491), ([7, 32761], 65535)])
def test_max_part_is_the_largest_gain_times_the_scale_rounded_up(gains, scale):
    want = math.ceil(Fraction(max(gains) * scale * FS, ONE * ONE))
    assert max_part_q15(gains, list(range(len(gains))), scale) == want


@pytest.mark.parametrize("rate,scale", [(5000, 32768), (16383, 32768), (3000, 31000), (20000, 29491),
                                        (12345, 30000)])
def test_a_tap_at_the_largest_admissible_gain_stays_and_one_more_is_spread(rate, scale):
    g_max = _largest_admissible_gain(rate, scale)
    assert 0 < g_max < ONE
    # taps far apart, the first at g_max and none above it: nothing to spread
    q, r = divmod(ONE, g_max)
    gains = [g_max] * q + ([r] if r else [])
    delays = [100 + 200 * i for i in range(len(gains))]
    assert spread_oversize_taps(delays, gains, rate, scale, max_taps=400, ring_ticks=8192) == (delays, gains)
    # one count more in the first: that tap alone is spread, over three ticks centred on it
    q, r = divmod(ONE - g_max - 1, g_max)
    gains = [g_max + 1] + [g_max] * q + ([r] if r else [])
    delays = [100 + 200 * i for i in range(len(gains))]
    d, g = spread_oversize_taps(delays, gains, rate, scale, max_taps=400, ring_ticks=8192)
    assert sum(g) == ONE and max(g) <= g_max
    assert [x for x in d if x < 200] == [99, 100, 101]
    assert sum(gi for di, gi in zip(d, g) if di < 200) == g_max + 1
    assert [x for x in d if x >= 200] == delays[1:]
    assert max_part_q15(g, d, scale) <= rate


def test_a_spread_is_the_fewest_odd_ticks_with_the_remainder_nearest_the_centre():
    # scale 1.0: a tap's part is its gain (to 32767), so the largest admissible gain is the rate
    # 32768 / 5000 -> 7 ticks (odd already): 4681 each and one count over, at the centre
    assert spread_oversize_taps([50], [ONE], 5000, 32768, max_taps=32, ring_ticks=1024) == \
        (list(range(47, 54)), [4681, 4681, 4681, 4682, 4681, 4681, 4681])
    # 32768 / 6000 -> 6 ticks, made odd: 7, the same spread
    assert spread_oversize_taps([50], [ONE], 6000, 32768, max_taps=32, ring_ticks=1024) == \
        (list(range(47, 54)), [4681, 4681, 4681, 4682, 4681, 4681, 4681])
    # 32768 / 4096 -> 8 ticks, made odd: 9 of 3640 and 8 counts over: the centre, then outward,
    # the earlier tick first at equal distance, so only the last tick has none
    assert spread_oversize_taps([50], [ONE], 4096, 32768, max_taps=32, ring_ticks=1024) == \
        (list(range(46, 55)), [3641] * 8 + [3640])
    # 32768 / 16383: 3 ticks of 10922 and 2 over: the centre and the tick before it
    assert spread_oversize_taps([50], [ONE], 16383, 32768, max_taps=32, ring_ticks=1024) == \
        ([49, 50, 51], [10923, 10923, 10922])


def test_a_spread_gives_plain_ints():
    for rate in (4096, 5000, 16383):
        d, g = spread_oversize_taps([50, 300], [24000, 8768], rate, 32768, max_taps=32, ring_ticks=1024)
        assert all(type(v) is int for v in d + g)


def test_a_spread_that_would_start_before_tick_0_delays_the_whole_table():
    # the tap at tick 1 needs 3 ticks either side: the table moves 2 ticks later, the other tap with it
    d, g = spread_oversize_taps([1, 400], [28000, 4768], 5000, 32768, max_taps=32, ring_ticks=1024)
    assert d == list(range(0, 7)) + [402]
    assert g[3] == max(g[:7]) and sum(g[:7]) == 28000 and g[7] == 4768
    # a tap at tick 0 itself: 3 ticks later, centred on tick 3
    d, g = spread_oversize_taps([0], [ONE], 5000, 32768, max_taps=32, ring_ticks=1024)
    assert d == list(range(7)) and g == [4681, 4681, 4681, 4682, 4681, 4681, 4681]


def test_spreads_that_meet_are_added_and_spread_again_until_every_tick_is_within_the_rate():
    d, g = spread_oversize_taps([10, 12], [16384, 16384], 6000, 32768, max_taps=32, ring_ticks=1024)
    assert sum(g) == ONE and max(g) <= 6000 and d == sorted(set(d)) and min(g) > 0
    # the two spreads overlap at tick 11; each spread is symmetric up to its remainder, so the
    # centre of mass stays at tick 11 to within a few counts' worth
    assert abs(sum(di * gi for di, gi in zip(d, g)) / ONE - 11) < 0.01
    # and the result is a fixed point: nothing left to spread
    assert spread_oversize_taps(d, g, 6000, 32768, max_taps=32, ring_ticks=1024) == (d, g)


def test_the_spread_meets_the_build_limits_exactly_or_says_which_it_exceeds():
    # 7 ticks, 47 .. 53
    assert len(spread_oversize_taps([50], [ONE], 5000, 32768, max_taps=7, ring_ticks=54)[0]) == 7
    # a spread to exactly the build's few taps (the spreading's iteration budget grows with them)
    assert spread_oversize_taps([50], [ONE], 16383, 32768, max_taps=3, ring_ticks=52) == \
        ([49, 50, 51], [10923, 10923, 10922])
    with pytest.raises(RateLimitInfeasible, match=r"needs 7 taps \(max 6\), last delay 53 \(ring 1024\)"):
        spread_oversize_taps([50], [ONE], 5000, 32768, max_taps=6, ring_ticks=1024)
    with pytest.raises(RateLimitInfeasible, match=r"needs 7 taps \(max 7\), last delay 53 \(ring 53\)"):
        spread_oversize_taps([50], [ONE], 5000, 32768, max_taps=7, ring_ticks=53)


def test_no_rate_limit_or_no_admissible_tap():
    for rate in (0, -5):
        assert spread_oversize_taps([0, 9], [20000, 12768], rate, 32768, max_taps=2, ring_ticks=10) == \
            ([0, 9], [20000, 12768])
        assert respect_rate_limit([0, 9], [20000, 12768], rate, 32768, max_taps=2, ring_ticks=10) == \
            ([0, 9], [20000, 12768], 1)
    # at a scale of 2.0 a gain of 1 count is a part of 2 counts: a rate of 1 admits no tap
    with pytest.raises(RateLimitInfeasible, match="admits no tap at the scale 65535"):
        spread_oversize_taps([0], [ONE], 1, 65535, max_taps=32, ring_ticks=1024)
    assert _largest_admissible_gain(1, 65535) == 0 and _largest_admissible_gain(2, 65535) == 1


def test_the_boxcar_is_not_used_when_the_largest_part_equals_the_rate():
    assert respect_rate_limit([0, 100], [16384, 16384], 16384, 32768, max_taps=2, ring_ticks=101) == \
        ([0, 100], [16384, 16384], 1)
    # one count below: two ticks of smoothing halve every tap
    assert respect_rate_limit([0, 100], [16384, 16384], 16383, 32768, max_taps=4, ring_ticks=102) == \
        ([0, 1, 100, 101], [8192] * 4, 2)


def test_the_boxcar_is_the_shortest_that_meets_the_rate():
    # one tap of 1.0 at a rate of 5000 (scale 1.0): L ticks of 32768 / L, the largest rounded up,
    # within 5000 first at L = 7 (6 gives 5462)
    d, g, length = respect_rate_limit([0], [ONE], 5000, 32768, max_taps=32, ring_ticks=1024)
    assert (length, d) == (7, list(range(7)))
    assert sum(g) == ONE and sorted(set(g)) == [4681, 4682] and g.count(4682) == 32768 - 7 * 4681
    for rate in (4681, 4682, 5461, 5462, 10923, 16384):
        want = next(L for L in range(1, 100) if math.ceil(Fraction(ONE, L)) <= rate)
        if want == 1:
            continue
        assert respect_rate_limit([0], [ONE], rate, 32768, max_taps=99, ring_ticks=1024)[2] == want


def test_the_boxcar_meets_the_build_limits_exactly_or_says_which_it_exceeds():
    assert respect_rate_limit([0], [ONE], 5000, 32768, max_taps=7, ring_ticks=7)[2] == 7
    tick_fs = f"{5000 / FS * 1e6 / wire.DEFAULT_TICK_US:.1f} full scale/s"
    with pytest.raises(RateLimitInfeasible) as exc:
        respect_rate_limit([0], [ONE], 5000, 32768, max_taps=6, ring_ticks=1024)
    assert str(exc.value) == ("no shaper keeps its steps within the rate limit 5000 Q15/tick "
                              f"({tick_fs} at the default tick): the largest tap 32768/32768 needs a 7-tick "
                              "smoothing, 7 taps (max 6), last delay 6 (ring 1024)")
    with pytest.raises(RateLimitInfeasible, match=r"needs a 7-tick smoothing, 7 taps \(max 7\), last delay 6 \(ring 6\)"):
        respect_rate_limit([0], [ONE], 5000, 32768, max_taps=7, ring_ticks=6)


def test_both_designs_keep_the_sum_and_the_rate_over_random_tables():
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(1, 6))
        delays = sorted(int(v) for v in rng.choice(np.arange(0, 300), size=n, replace=False))
        cuts = sorted(int(v) for v in rng.choice(np.arange(1, ONE), size=n - 1, replace=False))
        gains = list(np.diff([0, *cuts, ONE]).astype(int))
        rate = int(rng.integers(2000, 20000))
        scale = int(rng.integers(20000, 40000))
        for d, g in (respect_rate_limit(delays, gains, rate, scale, max_taps=400, ring_ticks=4096)[:2],
                     spread_oversize_taps(delays, gains, rate, scale, max_taps=400, ring_ticks=4096)):
            assert sum(g) == ONE and min(g) > 0 and d == sorted(set(d)) and d[0] >= 0
            assert all(type(v) is int for v in d + g)      # plain ints, as documented (the table's fields)
            assert max_part_q15(g, d, scale) <= rate
            assert math.ceil(Fraction(max(g) * scale * FS, ONE * ONE)) <= rate


def test_the_block_engages_at_1_and_releases_at_half_a_per_cent_of_full_scale():
    from host.actuator import compensation_block
    from plant.actuator import Actuator
    b = compensation_block(Actuator(deadband_pos_frac=0.1, deadband_neg_frac=0.1, rate_limit_fps=20.0), 5000)
    assert (b["engage_q15"], b["release_q15"]) == (round(0.01 * FS), round(0.005 * FS)) == (328, 164)


# ---- design_for_actuator: the design's taps made to respect the rate, V verified again ----

def _zvd_design(vtol: float):
    from host.design import Design, DesignSpec
    from shapers import Band, convolve, quantize, zvd
    from shapers.core import worst_vibration
    sh = convolve(zvd(0.6), zvd(1.7))
    q = quantize(sh, 0.005, 15)
    bands = (Band(0.5, 0.7), Band(1.5, 1.9))
    worst = tuple(float(worst_vibration(q.as_shaper(), b)) for b in bands)
    return Design(DesignSpec(bands, vtol, "test"), sh, q, worst, 5000, 32, 40, 0, 20)


def _worst_v(delays, gains, band, dt=0.005):
    """Worst V of undamped modes over the band, from the taps directly on a fine grid: the
    magnitude of sum g_k exp(i 2 pi f t_k) / 32768."""
    f = np.linspace(band.low_hz, band.high_hz, 20001)
    t = np.asarray(delays, dtype=float) * dt
    z = np.exp(2j * np.pi * f[:, None] * t[None, :]) @ (np.asarray(gains, dtype=float) / ONE)
    return float(np.abs(z).max())


def _block(rate):
    from host import table as tb
    return tb.ActuatorBlock(scale_pos_q15=30000, scale_neg_q15=31000, engage_q15=300, release_q15=100,
                            rate_q15_per_tick=rate)


def test_a_design_within_the_rate_keeps_its_taps_and_carries_the_block():
    from host.actuator import design_for_actuator
    d = _zvd_design(0.06)
    r = design_for_actuator(d, _block(9000))    # largest tap 8192: a part of 7750 at scale 31000
    assert r.quantized is d.quantized and r.label == d.label and r.worst_v_quantized == d.worst_v_quantized
    assert r.actuators == (dict(_block(9000)),)


def test_a_design_is_smoothed_by_the_boxcar_where_it_fits_and_its_v_verified_again():
    from host.actuator import design_for_actuator
    d = _zvd_design(0.06)
    r = design_for_actuator(d, _block(3000))
    assert r.label == "project shaper, smoothed 3 ticks for the rate limit" and r.num_taps == 27
    dl, gl = list(r.quantized.delays_ticks), list(r.quantized.gains_q)
    assert sum(gl) == ONE and max_part_q15(gl, dl, 31000) <= 3000
    for band, v in zip(d.spec.bands, r.worst_v_quantized):
        assert v == pytest.approx(_worst_v(dl, gl, band), abs=1e-6)
    assert r.actuators == (dict(_block(3000)),)


def test_where_the_boxcar_does_not_fit_the_taps_are_spread_and_v_must_stay_within_vtol():
    from host.actuator import design_for_actuator
    # at 11 taps the boxcar (18) does not fit; the spread adds two ticks around the 8192 tap
    r = design_for_actuator(_zvd_design(0.06), _block(6000), max_taps=11)
    assert r.label == "project shaper, taps spread for the rate limit" and r.num_taps == 11
    dl, gl = [int(v) for v in r.quantized.delays_ticks], [int(v) for v in r.quantized.gains_q]
    assert dl[4:7] == [224, 225, 226] and gl[4:7] == [2731, 2731, 2730]
    worst = [_worst_v(dl, gl, band) for band in r.spec.bands]
    assert r.worst_v_quantized == pytest.approx(worst, abs=1e-6)
    # the same spread against a Vtol of 5 %: refused, with the worst V it would have had
    with pytest.raises(RateLimitInfeasible) as exc:
        design_for_actuator(_zvd_design(0.05), _block(6000), max_taps=11)
    assert str(exc.value) == ("no shaper keeps its steps within the rate limit 6000 Q15/tick: spreading the taps "
                              f"raises the worst V to {100 * max(worst):.2f} % (Vtol 5 %)")
    assert f"{100 * max(worst):.2f}" == "5.57"
    # neither fits: the boxcar's reason
    with pytest.raises(RateLimitInfeasible, match=r"needs a 2-tick smoothing, 18 taps \(max 10\)"):
        design_for_actuator(_zvd_design(0.06), _block(6000), max_taps=10)


# ---- family_for_actuator: each segment within the rate, its V within the family's Vtol ----

def _one_segment_family(vtol: float):
    from shapers.schedule import Family, Segment
    d = _zvd_design(vtol)
    runs = d.quantized.as_shaper(bands=d.spec.bands)
    seg = Segment(1.0, 2.0, runs, d.spec.bands, float(runs.max_worst_v), d.quantized)
    return Family(segments=(seg,), vtol=vtol, insensitivity=0.1, sample_time_s=0.005, resolution_m=0.01)


def _segment_checks(seg, rate=6000, max_taps=11):
    dl, gl = [int(v) for v in seg.quantized.delays_ticks], [int(v) for v in seg.quantized.gains_q]
    assert sum(gl) == ONE and len(dl) <= max_taps and max_part_q15(gl, dl, 31000) <= rate
    worst = max(_worst_v(dl, gl, band) for band in seg.bands)
    assert seg.worst_v == pytest.approx(worst, abs=1e-6)
    return dl, gl, worst


def test_a_family_segment_spread_within_vtol_keeps_its_bands_and_states_its_new_v():
    from host.actuator import family_for_actuator
    fam = _one_segment_family(0.06)
    (seg,) = family_for_actuator(fam, _block(6000), max_taps=11, ring_ticks=1024).segments
    dl, gl, worst = _segment_checks(seg)
    assert dl[4:7] == [224, 225, 226] and worst <= 0.06
    assert (seg.length_lo_m, seg.length_hi_m, seg.bands) == (1.0, 2.0, fam.segments[0].bands)
    # a segment already within the rate is the same object
    assert family_for_actuator(fam, _block(9000), max_taps=11, ring_ticks=1024).segments[0] is fam.segments[0]


def test_a_family_segment_whose_spread_exceeds_vtol_is_designed_again_tighter():
    from host.actuator import family_for_actuator
    fam = _one_segment_family(0.05)      # the spread gives 5.57 %: designed again for 4.5 %
    (seg,) = family_for_actuator(fam, _block(6000), max_taps=11, ring_ticks=1024).segments
    dl, gl, worst = _segment_checks(seg)
    assert worst <= 0.05 and dl != [int(v) for v in fam.segments[0].quantized.delays_ticks]


def test_a_family_segment_that_fits_no_tighter_design_is_refused_with_every_attempt():
    from host.actuator import family_for_actuator
    design = _zvd_design(0.02)
    spread = spread_oversize_taps([int(v) for v in design.quantized.delays_ticks],
                                  [int(v) for v in design.quantized.gains_q], 6000, 31000,
                                  max_taps=11, ring_ticks=1024)
    v_spread = max(_worst_v(*spread, band) for band in design.spec.bands)
    with pytest.raises(RateLimitInfeasible) as exc:
        family_for_actuator(_one_segment_family(0.02), _block(6000), max_taps=11, ring_ticks=1024)
    msg = str(exc.value)
    head = ("no shaper keeps its steps within the rate limit 6000 Q15/tick within Vtol 2 %: table 0 "
            f"(taps spread for the rate limit: {100 * v_spread:.2f} %; ")
    assert msg.startswith(head), msg
    tries = msg[len(head):-1].split("; ")
    assert [t.split(":")[0] for t in tries] == [f"Vtol {100 * 0.02 * f:.1f} %" for f in (0.9, 0.8, 0.7)]
    assert all("11-tap limit" in t for t in tries) and msg.endswith(")")


# ---- the boxcar and the block against independent computations ----

def test_the_boxcar_is_the_taps_convolved_with_a_moving_average_rounded_by_largest_remainder():
    from shapers import convolve, quantize, zvd
    from shapers.quantize import largest_remainder
    q = quantize(convolve(zvd(0.6), zvd(1.7)), 0.005, 15)
    delays, gains = [int(v) for v in q.delays_ticks], [int(v) for v in q.gains_q]
    d, g, length = respect_rate_limit(delays, gains, 3000, 31000, max_taps=32, ring_ticks=1024)
    train = np.zeros(delays[-1] + 1)
    train[delays] = gains
    smooth = np.convolve(train, np.ones(length)) / length        # the moving average of L ticks
    ticks = np.flatnonzero(smooth > 0)
    want = largest_remainder(smooth[ticks], ONE)
    assert (d, g) == ([int(t) for t in ticks[want > 0]], [int(v) for v in want[want > 0]])


def test_the_boxcar_drops_ticks_that_round_to_no_gain():
    # a 1-count tap halved over two ticks: half a count each, and both remainder units go to the
    # earlier, larger ticks (ties to the earlier index): the small tap's ticks vanish
    assert respect_rate_limit([0, 50], [32767, 1], 16384, 32768, max_taps=4, ring_ticks=1024) == \
        ([0, 1], [16384, 16384], 2)


def test_the_block_rounds_its_scale_and_drops_a_rate_limit_of_two_full_scales_a_tick():
    F = Fraction
    from host.actuator import compensation_block
    from plant.actuator import Actuator
    b = compensation_block(Actuator(deadband_pos_frac=0.1, deadband_neg_frac=0.1, gain_pos=0.85, gain_neg=0.9,
                                    rate_limit_fps=20.0), 5000)
    # S = (1 - deadband) / gain in Q15, rounded to nearest: 34695.53 -> 34696 (floor would give 34695)
    assert b["scale_pos_q15"] == round(F(32768) * F(9, 10) / F(85, 100)) == 34696
    assert b["scale_neg_q15"] == round(F(32768) * F(9, 10) / F(9, 10)) == 32768
    # the rate in Q15 per tick, floored (never faster than the spool): 20 FS/s x 5 ms = 0.1 FS
    assert b["rate_q15_per_tick"] == math.floor(F(20) * F(5000, 10**6) * FS) == 3276
    # 400 FS/s is 2 FS a tick: no tick can change by more, so no limit (0); just below it, a limit
    assert compensation_block(Actuator(rate_limit_fps=400.0), 5000)["rate_q15_per_tick"] == 0
    assert compensation_block(Actuator(rate_limit_fps=399.0), 5000)["rate_q15_per_tick"] == \
        math.floor(F(399) * F(5000, 10**6) * FS) == 65370


def test_the_actuator_toml_leaves_out_only_an_infinite_rate_limit():
    from dataclasses import fields

    from host.actuator import actuator_toml
    from plant.actuator import Actuator
    a = Actuator(deadband_pos_frac=0.05, lag_order=2, lag_hz=3.0, lag_zeta=0.7)   # rate_limit_fps: inf
    names = [line.split(" = ")[0] for line in actuator_toml(a).splitlines()[1:]]
    assert names == [f.name for f in fields(Actuator) if f.name != "rate_limit_fps"]


def test_the_block_asks_at_least_one_count_a_tick_and_none_for_an_infinite_rate():
    from host.actuator import compensation_block
    from plant.actuator import Actuator
    assert compensation_block(Actuator(), 5000)["rate_q15_per_tick"] == 0          # rate_limit_fps: inf
    # a spool slower than one count a tick: at a 10 us tick (50,000 ticks in the 0.5 s of travel
    # the firmware allows) one count a tick is the rate, never 0 (no limit)
    assert compensation_block(Actuator(rate_limit_fps=2.5), 10)["rate_q15_per_tick"] == 1
    # at 5 ms one count a tick crosses full scale in 164 s: refused, never taken as no limit
    with pytest.raises(ValueError, match="rate_q15_per_tick 1 crosses full scale"):
        compensation_block(Actuator(rate_limit_fps=0.001), 5000)


def test_a_rate_of_one_count_a_tick_is_smoothed_or_refused_never_ignored():
    with pytest.raises(RateLimitInfeasible, match="rate limit 1 Q15/tick"):
        respect_rate_limit([0], [ONE], 1, 32768, max_taps=32, ring_ticks=1024)


def test_the_boxcar_keeps_a_tick_of_one_count():
    assert respect_rate_limit([0, 50], [32766, 2], 16384, 32768, max_taps=4, ring_ticks=1024) == \
        ([0, 1, 50, 51], [16383, 16383, 1, 1], 2)


def test_a_spread_one_tick_before_tick_0_and_a_rate_of_one_count():
    # the tap at tick 0 over 3 ticks would start at tick -1: the table moves one tick later
    assert spread_oversize_taps([0], [ONE], 16383, 32768, max_taps=32, ring_ticks=1024) == \
        ([0, 1, 2], [10923, 10923, 10922])
    # one count a tick admits taps of one count: 32768 of them, more than the build holds
    with pytest.raises(RateLimitInfeasible, match=r"needs 32768 taps \(max 32\), last delay 32767"):
        spread_oversize_taps([0], [ONE], 1, 32768, max_taps=32, ring_ticks=1024)
