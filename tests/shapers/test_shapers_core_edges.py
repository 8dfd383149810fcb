"""Core: validation boundaries, Band and Shaper invariants, merging by hand, JSON, the refined worst V.

Each expectation is a hand computation written here, a documented rule of the function (its
docstring's range or message), or a closed form (undamped ZV: V = |cos(pi f / 2 f_d)|, ZVD its square).
"""
import dataclasses
import json
import math

import numpy as np
import pytest

from shapers import Band, Shaper, bands_from_modes, make_shaper, merge_impulses, vibration, worst_vibration
from shapers.core import (DENSE_POINTS, FREQ_MAX_HZ, FREQ_MIN_HZ, MAX_POINTS, VTOL_MIN, as_band, check_damping,
                          check_freq, check_insensitivity, check_vtol, response, s_of)


# ---- the validation helpers: the documented ranges, ends included or not ----------------------

@pytest.mark.parametrize("check, ok, bad", [
    (lambda v: check_freq("f", v), [FREQ_MIN_HZ, 2.5, "3", FREQ_MAX_HZ],
     [0.0, -1.0, 0.999 * FREQ_MIN_HZ, 1.001 * FREQ_MAX_HZ, 1e-300, math.inf, math.nan, "x", None]),
    (lambda v: check_damping("z", v), [0.0, 0.5, 0.999], [1.0, -1e-12, math.nan, math.inf, "x", None]),
    (check_vtol, [VTOL_MIN, 0.5, 0.999], [0.0, 0.999 * VTOL_MIN, 1e-9, 1.0, -0.1, math.nan, "x", None]),
    (check_insensitivity, [1e-9, 1.0, 1.999], [0.0, 2.0, -0.1, math.inf, "x", None]),
])
def test_validation_helpers_accept_their_documented_range_only(check, ok, bad):
    for v in ok:
        assert check(v) == float(v)
    for v in bad:
        with pytest.raises(ValueError):
            check(v)


@pytest.mark.parametrize("check, word", [
    (lambda v: check_freq("freq_x", v), "freq_x must be a number"),
    (lambda v: check_damping("damp_x", v), "damp_x must be a number"),
    (lambda v: check_vtol(v, "vt_x"), "vt_x must be a number"),
    (lambda v: check_insensitivity(v, "ins_x"), "ins_x must be a number"),
])
def test_validation_helpers_say_a_non_number_is_not_a_number(check, word):
    for v in ("abc", None, [1.0]):
        with pytest.raises(ValueError, match=word):
            check(v)


# ---- Band ---------------------------------------------------------------------------------------

def test_band_centre_width_and_grid():
    b = Band(1.0, 3.0, 0.1)
    assert b.center_hz == 2.0
    assert b.insensitivity == 1.0  # width 2 over centre 2
    assert b.grid(1).tolist() == [2.0]  # one point: the centre
    assert b.grid(2).tolist() == [1.0, 3.0]
    assert b.grid(5).tolist() == [1.0, 1.5, 2.0, 2.5, 3.0]
    with pytest.raises(ValueError, match="n must be >= 1"):
        b.grid(0)


def test_band_is_immutable_and_hashable():
    # frozen: a band cannot be changed after validation, and equal bands are one dict key
    b = Band(1.0, 2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.low_hz = 0.5  # type: ignore[misc]
    assert len({b: 1, Band(1.0, 2.0): 2}) == 1


def test_band_dict_parse_and_text():
    b = Band.from_dict({"low_hz": 0.5, "high_hz": 0.75})
    assert b == Band(0.5, 0.75, 0.0) and b.to_dict() == {"low_hz": 0.5, "high_hz": 0.75, "damping": 0.0}
    assert Band.parse("0.936:1.404", 0.02) == Band(0.936, 1.404, 0.02)
    assert str(Band(0.93612, 1.4, 0.05)) == "[0.9361, 1.4] Hz (z=0.05)"
    for text in ("1:2:3", "a:2", "1:b", "12"):
        with pytest.raises(ValueError, match="LOW:HIGH"):
            Band.parse(text)


def test_as_band_accepts_pairs_and_triples_only():
    b = Band(1.0, 2.0)
    assert as_band(b) is b
    assert as_band((1.0, 2.0)) == b
    assert as_band([1.0, 2.0, 0.1]) == Band(1.0, 2.0, 0.1)
    for bad in ((1.0,), (1.0, 2.0, 0.1, 0.2), 3.0):
        with pytest.raises(ValueError, match="Band or"):
            as_band(bad)


def test_bands_from_modes_per_mode_values_and_errors():
    b = bands_from_modes([1.0, 2.0], [0.2, 0.4], [0.0, 0.1])
    assert [(x.low_hz, x.high_hz, x.damping) for x in b] == [(0.9, 1.1, 0.0), (1.6, 2.4, 0.1)]
    one = bands_from_modes(2.0, 0.5)  # a scalar frequency is one mode
    assert [(x.low_hz, x.high_hz) for x in one] == [(1.5, 2.5)]
    with pytest.raises(ValueError, match="non-empty"):
        bands_from_modes([], 0.4)
    with pytest.raises(ValueError, match="non-empty"):
        bands_from_modes([[1.0, 2.0]], 0.4)
    with pytest.raises(ValueError, match="damping must be a scalar or one value per mode"):
        bands_from_modes([1.0, 2.0], 0.4, [0.0, 0.1, 0.2])
    with pytest.raises(ValueError, match="damping"):
        bands_from_modes([1.0], 0.4, 1.0)


# ---- V ------------------------------------------------------------------------------------------

def test_s_of_is_the_damped_pole():
    # s = w (z + i sqrt(1 - z^2)), w = 2 pi f: at 1 Hz and z = 0.6, s = 2 pi (0.6 + 0.8 i)
    assert complex(s_of(1.0, 0.6)) == pytest.approx(2 * math.pi * complex(0.6, 0.8), abs=1e-12)


def test_response_is_relative_to_the_last_impulse():
    # H = sum A_i exp(s (T_i - T_n)): one impulse at any time gives H = 1; two at 0 and 0.25 s,
    # 1 Hz undamped: H = 0.5 exp(-i pi / 2) + 0.5 = 0.5 - 0.5 i
    assert complex(response([1.0], [3.0], 1.0, 0.2)) == pytest.approx(1.0)
    assert complex(response([0.5, 0.5], [0.0, 0.25], 1.0)) == pytest.approx(0.5 - 0.5j, abs=1e-12)


def test_vibration_at_zero_frequency_is_the_amplitude_sum():
    # f = 0 is allowed (V is the sum of the amplitudes there); a negative frequency is not
    assert float(vibration([0.25, 0.75], [0.0, 0.3], 0.0)) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ValueError, match="freq_hz"):
        vibration([1.0], [0.0], -0.1)
    with pytest.raises(ValueError, match="freq_hz"):
        vibration([1.0], [0.0], math.nan)
    with pytest.raises(ValueError, match="damping"):
        vibration([1.0], [0.0], 1.0, -0.01)
    with pytest.raises(ValueError, match="damping"):
        vibration([1.0], [0.0], 1.0, math.nan)
    assert float(vibration([1.0], [0.0], 1.0, 0.0)) == 1.0  # z = 0 is in range


@pytest.mark.parametrize("a, t, word", [
    ([], [], "empty"),
    ([1.0, math.nan], [0.0, 1.0], "finite"),
    ([0.5, 0.5], [0.0, math.inf], "finite"),
])
def test_bad_impulses_are_rejected(a, t, word):
    with pytest.raises(ValueError, match=word):
        vibration(a, t, 1.0)


def test_impulses_of_any_shape_are_flattened():
    # a (2, 1) column of amplitudes and times is the same two-impulse ZV
    a = np.array([[0.5], [0.5]])
    t = np.array([[0.0], [0.5]])
    assert float(vibration(a, t, 0.5)) == pytest.approx(math.cos(math.pi / 4), abs=1e-12)


def test_worst_vibration_needs_two_points_and_a_shaper_or_a_pair():
    zv = ([0.5, 0.5], [0.0, 0.5])
    assert worst_vibration(zv, Band(0.5, 1.0), n=2) == pytest.approx(math.cos(math.pi / 4), abs=1e-12)
    with pytest.raises(ValueError, match=r"n \(points per band\) must be in \[2, 1000001\], got 1"):
        worst_vibration(zv, Band(0.5, 1.0), n=1)
    with pytest.raises(ValueError, match="must be in"):
        worst_vibration(zv, Band(0.5, 1.0), n=MAX_POINTS + 1)
    with pytest.raises(ValueError, match="Shaper or an"):
        worst_vibration(3.0, Band(0.5, 1.0))
    with pytest.raises(ValueError, match="Shaper or an"):
        worst_vibration(([0.5], [0.0], [1.0]), Band(0.5, 1.0))


def test_worst_vibration_refines_an_interior_peak():
    # ZVD designed at 1 Hz over [0.5, 3.2] Hz: V = cos^2(pi f / 2) peaks at exactly 1 at f = 2 Hz.
    # Four grid points (0.5, 1.4, 2.3, 3.2) see at most cos^2(1.15 pi) = 0.794 (at 2.3 Hz); the
    # refined search between its neighbours (1.4, 3.2) finds 1, the unrefined one keeps 0.794
    zvd = ([0.25, 0.5, 0.25], [0.0, 0.5, 1.0])
    assert worst_vibration(zvd, Band(0.5, 3.2), n=4) == pytest.approx(1.0, abs=1e-9)
    assert worst_vibration(zvd, Band(0.5, 3.2), n=4, refine=False) == pytest.approx(
        math.cos(1.15 * math.pi) ** 2, abs=1e-12)
    # peak just inside the upper end: [1.2, 2.05] with 2 points samples 1.2 and 2.05 only
    assert worst_vibration(zvd, Band(1.2, 2.05), n=2) == pytest.approx(1.0, abs=1e-9)
    # and just inside the lower end
    assert worst_vibration(zvd, Band(1.95, 2.8), n=2) == pytest.approx(1.0, abs=1e-9)


def test_worst_vibration_refines_a_narrow_high_frequency_band():
    # ZV designed at 100 Hz, band [199.9, 200.2] Hz, 2 points: V = |cos(pi f / 200)| = 1 at 200 Hz;
    # the search tolerance scales with the frequency (1e-10 relative), so it finds the peak
    zv = ([0.5, 0.5], [0.0, 0.005])
    got = worst_vibration(zv, Band(199.9, 200.2), n=2)
    assert got == pytest.approx(1.0, abs=1e-12)


def test_default_dense_points():
    # the documented default density: 20,001 frequencies per band
    assert DENSE_POINTS == 20001


# ---- Shaper -------------------------------------------------------------------------------------

def test_shaper_rejects_zero_amplitude_and_near_misses():
    with pytest.raises(ValueError, match="positive"):
        Shaper(np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="sum to 1"):
        Shaper(np.array([0.5, 0.5 + 2e-9]), np.array([0.0, 1.0]))
    Shaper(np.array([0.5, 0.5 + 5e-10]), np.array([0.0, 1.0]))  # within the 1e-9 tolerance
    with pytest.raises(ValueError, match=r"times_s\[0\] must be 0, got \S*0\.25\b"):  # names the first time
        Shaper(np.array([0.25, 0.5, 0.25]), np.array([0.25, 0.5, 1.0]))
    with pytest.raises(ValueError, match=r"times_s\[0\] must be 0"):
        Shaper(np.array([0.5, 0.5]), np.array([2e-12, 1.0]))
    with pytest.raises(ValueError, match=r"times_s\[0\] must be 0"):
        Shaper(np.array([0.5, 0.5]), np.array([-2e-12, 1.0]))
    Shaper(np.array([0.5, 0.5]), np.array([5e-13, 1.0]))  # within 1e-12
    Shaper(np.array([0.5, 0.5]), np.array([1e-12, 1.0]))  # the tolerance itself is accepted
    with pytest.raises(ValueError, match="increasing"):
        Shaper(np.array([0.25, 0.5, 0.25]), np.array([0.0, 1.0, 0.5]))
    with pytest.raises(ValueError, match="one value per band"):
        Shaper(np.array([1.0]), np.array([0.0]), (Band(1.0, 2.0),), (0.1, 0.2))


def test_shaper_arrays_are_read_only_and_the_shaper_frozen():
    sh = make_shaper([0.5, 0.5], [0.0, 0.5])
    with pytest.raises(ValueError):
        sh.amplitudes[0] = 0.9
    with pytest.raises(ValueError):
        sh.times_s[1] = 0.1
    with pytest.raises(dataclasses.FrozenInstanceError):
        sh.kind = "x"  # type: ignore[misc]


def test_shapers_compare_by_identity():
    # eq=False: arrays are not compared (that would be ambiguous); a shaper equals only itself
    # and can be a dict key
    a = make_shaper([0.5, 0.5], [0.0, 0.5])
    b = make_shaper([0.5, 0.5], [0.0, 0.5])
    assert a == a and a != b
    assert len({a: 1, b: 2}) == 2


def test_shaper_properties_and_repr():
    sh = make_shaper([0.25, 0.5, 0.25], [0.0, 0.5, 1.0], kind="zvd", bands=[Band(0.8, 1.2)])
    assert sh.duration_s == 1.0 and sh.n_impulses == 3
    exact = math.cos(math.pi * 0.8 / 2) ** 2  # undamped ZVD at the band's low end
    assert sh.max_worst_v == pytest.approx(exact, rel=1e-9)
    assert repr(sh) == f"Shaper(zvd, n=3, duration=1.0000 s, worst V [{100 * exact:.2f}%])"
    bare = make_shaper([1.0], [0.0])
    assert bare.max_worst_v == 0.0
    assert repr(bare) == "Shaper(custom, n=1, duration=0.0000 s)"
    assert float(sh.vibration(1.0)) == pytest.approx(0.0, abs=1e-12)
    assert float(sh.vibration(2.0, 0.0)) == pytest.approx(1.0, abs=1e-12)


def test_to_dict_fields_and_json_ready_info():
    sh = make_shaper([0.5, 0.5], [0.0, 0.5], kind="zv", bands=[Band(0.9, 1.1)],
                     info={"n": np.int64(3), "x": np.float64(0.5), "arr": np.array([1, 2]),
                           "pair": (1, 2), "band": Band(1.0, 2.0), 7: {"deep": np.float32(0.25)}})
    d = sh.to_dict()
    v = abs(math.cos(math.pi * 0.9 / 2))  # undamped ZV at 0.9 Hz
    assert d["kind"] == "zv" and d["n_impulses"] == 2 and d["duration_s"] == 0.5
    assert d["worst_v"] == [pytest.approx(v, rel=1e-9)]
    assert d["worst_v_percent"] == [pytest.approx(100 * v, rel=1e-9)]
    assert d["info"] == {"n": 3, "x": 0.5, "arr": [1, 2], "pair": [1, 2],
                         "band": {"low_hz": 1.0, "high_hz": 2.0, "damping": 0.0}, "7": {"deep": 0.25}}
    assert type(d["info"]["n"]) is int and type(d["info"]["x"]) is float
    json.dumps(d)  # plain JSON, no numpy types left


def test_from_dict_verifies_bands_that_come_without_worst_v():
    d = {"amplitudes": [0.5, 0.5], "times_s": [0.0, 0.5], "bands": [{"low_hz": 0.5, "high_hz": 1.0}]}
    sh = Shaper.from_dict(d)
    assert sh.bands == (Band(0.5, 1.0),)
    assert sh.worst_v[0] == pytest.approx(math.cos(math.pi / 4), rel=1e-9)  # ZV at 0.5 Hz
    # stored worst_v kept as given when it has one value per band
    d2 = dict(d, worst_v=[0.123])
    assert Shaper.from_dict(d2).worst_v == (0.123,)
    # no bands: no worst V
    assert Shaper.from_dict({"amplitudes": [1.0], "times_s": [0.0]}).worst_v == ()
    with pytest.raises(ValueError, match="needs 'amplitudes'"):
        Shaper.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="must be an object"):
        Shaper.from_json("[1, 2]")


# ---- merging and make_shaper: hand computations -------------------------------------------------

def test_merge_uses_the_amplitude_weighted_time_of_the_last_kept_impulse():
    # tol 0.1 s: 1.05 merges into 1.0 (gap 0.05): time (0.3 * 1.0 + 0.1 * 1.05) / 0.4 = 1.0125
    a, t = merge_impulses([0.2, 0.3, 0.1, 0.4], [0.0, 1.0, 1.05, 2.0], tol_s=0.1)
    assert a.tolist() == pytest.approx([0.2, 0.4, 0.4], abs=1e-15)
    assert t.tolist() == pytest.approx([0.0, 1.0125, 2.0], abs=1e-15)


def test_merge_gap_equal_to_the_tolerance_merges():
    # gap 0.5 s, tol 0.5 s (both exact in binary): one impulse at the weighted time 0.25
    a, t = merge_impulses([0.5, 0.5], [0.0, 0.5], tol_s=0.5)
    assert a.tolist() == [1.0] and t.tolist() == [0.25]
    a, t = merge_impulses([0.5, 0.5], [0.0, 0.5], tol_s=0.25)
    assert a.tolist() == [0.5, 0.5] and t.tolist() == [0.0, 0.5]


def test_merge_chains_against_the_moving_merged_time():
    # tol 0.06: 1.05 merges into 1.0 -> (1.0 + 1.05) / 2 = 1.025; 1.1 is 0.075 after it: kept apart
    a, t = merge_impulses([0.25, 0.25, 0.5], [1.0, 1.05, 1.1], tol_s=0.06)
    assert a.tolist() == [0.5, 0.5]
    assert t.tolist() == pytest.approx([1.025, 1.1], abs=1e-15)


def test_merge_with_a_zero_amplitude_sits_at_the_other_impulse():
    # the amplitude-weighted mean of 0 at 1.0 s and 0.5 at 1.05 s is 1.05 s: a zero weight does not
    # hold the merged impulse at its own time (it did: the impulse moved by up to tol_s)
    a, t = merge_impulses([0.0, 0.5, 0.5], [1.0, 1.05, 2.0], tol_s=0.1)
    assert a.tolist() == [0.5, 0.5] and t.tolist() == [1.05, 2.0]
    a, t = merge_impulses([0.0, 1.0], [0.0, 0.5], tol_s=1.0)
    assert a.tolist() == [1.0] and t.tolist() == [0.5]
    a, t = merge_impulses([0.1, 0.0], [0.7, 0.75], tol_s=0.1)  # and the other way round: exactly 0.7
    assert a.tolist() == [0.1] and t.tolist() == [0.7]  # (0.1 * 0.7) / 0.1 would round to 0.6999...98
    a, t = merge_impulses([0.0, 0.0], [1.0, 1.05], tol_s=0.1, drop_below=-1.0)
    assert a.tolist() == [0.0] and t.tolist() == [1.0]  # nothing to weigh: the first time stays
    a, t = merge_impulses([0.0, -0.5, 1.0], [1.0, 1.05, 3.0], tol_s=0.1, drop_below=-1.0)
    assert a.tolist() == [-0.5, 1.0] and t.tolist() == [1.05, 3.0]  # the only nonzero part's time


def test_merge_later_in_the_sequence_uses_the_impulse_before_it():
    # the merge is with the last kept impulse, not the first: 0.5 at 1.05 joins 0.3 at 1.0 at
    # (0.3 * 1.0 + 0.5 * 1.05) / 0.8 = 1.03125, whatever comes first (here a zero at 0 s)
    a, t = merge_impulses([0.0, 0.3, 0.5], [0.0, 1.0, 1.05], tol_s=0.1, drop_below=-1.0)
    assert a.tolist() == pytest.approx([0.0, 0.8], abs=1e-15)
    assert t.tolist() == pytest.approx([0.0, 1.03125], abs=1e-15)
    # a zero second impulse hands its slot to 0.5 at 1.05; the first impulse keeps 0 s
    a, t = merge_impulses([0.3, 0.0, 0.5], [0.0, 1.0, 1.05], tol_s=0.1)
    assert a.tolist() == [0.3, 0.5] and t.tolist() == [0.0, 1.05]


def test_merge_keeps_the_time_when_an_amplitude_is_negative():
    # a negative part does not move the impulse (a weighted mean with a negative weight could
    # leave the interval): 0.5 at 1.0 plus -0.2 at 1.1 is 0.3 at 1.0
    a, t = merge_impulses([0.5, -0.2], [1.0, 1.1], tol_s=0.2)
    assert a.tolist() == pytest.approx([0.3], abs=1e-15) and t.tolist() == [1.0]
    a, t = merge_impulses([-0.2, 0.5], [1.0, 1.1], tol_s=0.2, drop_below=-1.0)
    assert a.tolist() == pytest.approx([0.3], abs=1e-15) and t.tolist() == [1.0]


def test_merge_drops_amplitudes_at_or_below_the_threshold():
    a, t = merge_impulses([0.5, 0.1, 0.4], [0.0, 1.0, 2.0], drop_below=0.1)
    assert a.tolist() == [0.5, 0.4] and t.tolist() == [0.0, 2.0]
    a, t = merge_impulses([0.5, -0.5, 0.2], [1.0, 1.0, 3.0])  # cancelled to 0: dropped
    assert a.tolist() == [0.2] and t.tolist() == [3.0]


def test_make_shaper_shifts_normalises_and_rejects_empty_or_negative():
    sh = make_shaper([2.0, 6.0], [1.5, 2.0])
    assert sh.times_s.tolist() == [0.0, 0.5]
    assert sh.amplitudes.tolist() == [0.25, 0.75]
    with pytest.raises(ValueError, match="no positive impulse left"):
        make_shaper([1e-13, 1e-14], [0.0, 1.0])
    with pytest.raises(ValueError, match="must be positive"):
        make_shaper([1.0, -0.5], [0.0, 1.0], drop_below=-1.0)
    sh = make_shaper([0.5, 0.5], [0.0, 0.5], info={"k": 1}, bands=[(0.5, 1.0)], n=2)
    assert sh.info == {"k": 1}
    assert sh.worst_v[0] == pytest.approx(math.cos(math.pi / 4), rel=1e-9)
