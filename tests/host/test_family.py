"""host.family: the bands a crane with an envelope sweeps over a rope-length interval (against
the linear modes point by point, and the nesting the greedy cover needs)."""
from __future__ import annotations

import numpy as np
import pytest

import plant
from host import family


@pytest.fixture(scope="module")
def bay_linear():
    return family.crane_bands_over(plant.preset("bay"))


def test_bands_over_are_the_extremes_of_the_linear_modes(bay_linear):
    """Without amplitudes, each mode's band over [a, b] is the min/max of its frequency over every
    load at a fine grid of lengths in [a, b] (computed here point by point with configure +
    linear_modes), to the grid's resolution; damping is the least found (0 for the bay crane)."""
    crane = plant.preset("bay")
    for a, b in ((1.0, 10.0), (1.0, 1.3), (4.2, 6.9), (9.5, 10.0)):
        got = bay_linear(a, b)
        ls = np.linspace(a, b, 60)
        f = np.array([[plant.linear_modes(plant.configure(crane, float(L), ld.name)).frequencies_hz
                       for ld in crane.envelope.loads] for L in ls])
        for m in range(2):
            lo, hi = f[..., m].min(), f[..., m].max()
            assert got[m][0] == pytest.approx(lo, rel=2e-3)
            assert got[m][1] == pytest.approx(hi, rel=2e-3)
            assert got[m][0] <= lo * (1 + 1e-12) and got[m][1] >= hi * (1 - 1e-3)
        assert [z for _, _, z in got] == [0.0, 0.0]


def test_one_length_is_the_spread_over_the_loads(bay_linear):
    crane = plant.preset("bay")
    (lo1, hi1, _), (lo2, hi2, _) = bay_linear(10.0, 10.0)
    f = np.array([plant.linear_modes(plant.configure(crane, 10.0, ld.name)).frequencies_hz
                  for ld in crane.envelope.loads])
    assert (lo1, hi1) == pytest.approx((f[:, 0].min(), f[:, 0].max()), rel=1e-12)
    assert (lo2, hi2) == pytest.approx((f[:, 1].min(), f[:, 1].max()), rel=1e-12)


def test_a_sub_interval_lies_inside_the_interval(bay_linear):
    """The nesting shapers.design_family's greedy cover relies on: for random [a', b'] inside
    [a, b], each band of [a', b'] lies inside the band of [a, b]."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        a, b = np.sort(rng.uniform(1.0, 10.0, 2))
        a2, b2 = np.sort(rng.uniform(a, b, 2))
        outer, inner = bay_linear(a, b), bay_linear(a2, b2)
        for (lo, hi, _), (lo2, hi2, _) in zip(outer, inner):
            assert lo <= lo2 and hi2 <= hi


def test_amplitude_bands_widen_the_linear_ones():
    """With a swing amplitude the bands contain the linear ones (the modes soften with swing)."""
    crane = plant.preset("bay")
    lin = family.crane_bands_over(crane)(2.0, 5.0)
    amp = family.crane_bands_over(crane, max_amplitude_deg=10.0)(2.0, 5.0)
    for (lo, hi, _), (alo, ahi, _) in zip(lin, amp):
        assert alo <= lo * (1 + 1e-9) and ahi >= hi * (1 - 1e-9)
    assert any(alo < lo * 0.999 for (lo, _, _), (alo, _, _) in zip(lin, amp))


def test_bad_input():
    with pytest.raises(ValueError, match="has no \\[envelope\\]"):
        family.crane_bands_over(plant.preset("fmi"))
    over = family.crane_bands_over(plant.preset("bay"))
    for a, b in ((0.5, 2.0), (2.0, 11.0), (5.0, 4.0), (float("nan"), 2.0)):
        with pytest.raises(ValueError, match="outside the envelope"):
            over(a, b)


def test_family_limits_from_info_and_the_fit_check():
    """A device's INFO gives the set's limits (an old INFO without set fields: one table of
    max_taps), and a family whose set needs more taps or bytes than they allow is refused with
    both figures in one line."""
    from host.design import TableTooLarge
    from shapers.schedule import Family, Segment

    info = {"tick_us": 5000, "max_taps": 32, "ring_ticks": 4096, "max_tables": 16, "set_max_taps": 256,
            "table_max_bytes": 1128}
    lim = family.family_limits_from_info(info)
    assert lim == {**info, "source": "device"}
    old = family.family_limits_from_info({k: info[k] for k in ("tick_us", "max_taps", "ring_ticks",
                                                                "table_max_bytes")})
    assert (old["max_tables"], old["set_max_taps"]) == (1, 32)
    from shapers import quantize
    from shapers.core import Shaper

    sh = Shaper(amplitudes=np.array([0.5, 0.5]), times_s=np.array([0.0, 0.5]))
    q = quantize(sh, sample_time_s=0.005)
    seg = Segment(length_lo_m=1.0, length_hi_m=2.0, shaper=sh, bands=(), worst_v=0.01, quantized=q)
    fd = family.FamilyDesign(family=Family(segments=(seg, seg), vtol=0.05, insensitivity=0.4, sample_time_s=0.005,
                                           resolution_m=0.05),
                             robust_index=0, robust_worst_v=0.02, tick_us=5000, qualify_ticks=30, link_timeout_ticks=20,
                             rope_source="COMMAND", set_fields={"rope_stale_ticks": 100}, source="test")
    family.check_family_fits(fd, {**lim, "set_max_taps": 4, "table_max_bytes": fd.table_size})    # exactly fits
    with pytest.raises(TableTooLarge, match=r"needs 4 taps in \d+ bytes; the target's set holds 3 taps"):
        family.check_family_fits(fd, {**lim, "set_max_taps": 3})
    with pytest.raises(TableTooLarge, match=f"holds 4 taps in {fd.table_size - 1} bytes"):
        family.check_family_fits(fd, {**lim, "set_max_taps": 4, "table_max_bytes": fd.table_size - 1})


def test_the_family_dict_reports_the_sets_dead_time_and_fields():
    """FamilyDesign.to_dict: the dead time is host.design's rule for the set's qualify count
    (a start waits qualify - 1 ticks; checked on the firmware in tests/firmware), the set's
    fields and its image size."""
    from host.design import dead_time_ticks
    from shapers import quantize
    from shapers.core import Shaper
    from shapers.schedule import Family, Segment

    sh = Shaper(amplitudes=np.array([0.5, 0.5]), times_s=np.array([0.0, 0.5]))
    seg = Segment(length_lo_m=1.0, length_hi_m=2.0, shaper=sh, bands=(), worst_v=0.01,
                  quantized=quantize(sh, sample_time_s=0.005))
    for qualify, dead_ms in ((30, 145.0), (1, 0.0), (0, 0.0)):
        fd = family.FamilyDesign(family=Family(segments=(seg, seg), vtol=0.05, insensitivity=0.4,
                                               sample_time_s=0.005, resolution_m=0.05),
                                 robust_index=1, robust_worst_v=0.02, tick_us=5000, qualify_ticks=qualify,
                                 link_timeout_ticks=20 if qualify == 30 else 0, rope_source="COMMAND",
                                 set_fields={"rope_stale_ticks": 100, "hysteresis_mm": 50}, source="test")
        d = fd.to_dict()
        assert d["dead_time_ms"] == dead_ms == dead_time_ticks(qualify) * 5.0
        assert (d["qualify_ticks"], d["robust_index"], d["rope_source"], d["rope_stale_ticks"]) == (qualify, 1, "COMMAND", 100)
        assert d["set_bytes"] == len(fd.encode(1)) and d["kind"] == "family"


def test_the_crane_family_is_designed_on_the_tick_inside_the_ring(monkeypatch):
    """design_crane_family asks the scheduler for tables on the device tick whose last delay
    fits the ring (at most ring_ticks - 1: a delay indexes the ring), over the crane's envelope."""
    import shapers

    asked = {}

    class Stop(Exception):
        pass

    def spy(over, lo, hi, **kw):
        asked.update(kw, lo=lo, hi=hi)
        raise Stop

    monkeypatch.setattr(shapers, "design_family", spy)
    with pytest.raises(Stop):
        family.design_crane_family(plant.preset("bay"), tick_us=5000, max_taps=32, ring_ticks=4096, max_tables=16,
                                   vtol=0.05, insensitivity=0.4, max_amplitude_deg=None, qualify_ms=150.0,
                                   link_timeout_ms=100.0)
    assert (asked["lo"], asked["hi"]) == (1.0, 10.0)
    assert asked["max_delay_ticks"] == 4095 and asked["sample_time_s"] == pytest.approx(0.005, rel=1e-15)
    assert (asked["max_taps"], asked["max_tables"], asked["vtol"], asked["insensitivity"]) == (32, 16, 0.05, 0.4)
