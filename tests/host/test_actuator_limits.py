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
            assert max_part_q15(g, d, scale) <= rate
            assert math.ceil(Fraction(max(g) * scale * FS, ONE * ONE)) <= rate
