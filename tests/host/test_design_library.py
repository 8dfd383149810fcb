"""The design library called directly (no parser): specs, limits, the one Design type.

The command line's own mapping is tested in test_design_and_flash.py; here the
library gives the same results from plain values, and its figures are checked
against independent computations (the bands formula, the verified worst V, the
table bytes).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from host.design import (DEFAULT_CRANE_INSENSITIVITY, DEFAULT_MAX_AMPLITUDE_DEG, DEFAULT_QUALIFY_MS,
                         QUALIFY_SHAPER, Design, TableTooLarge, TargetLimits, bands_for_crane,
                         check_fits, default_limits, design, design_dict, design_of, design_spec,
                         qualify_ms_arg, qualify_ticks_for, resolve_crane, spec_for_bands,
                         spec_for_crane, spec_for_modes, summary)
from host.table import decode_table, validate_table
from shapers import Band, worst_vibration


def test_modes_spec_is_the_insensitivity_formula():
    s = spec_for_modes([1.0, 2.5], 0.4, damping=[0.05], vtol=0.03)
    assert np.allclose([(b.low_hz, b.high_hz, b.damping) for b in s.bands],
                       [(0.8, 1.2, 0.05), (2.0, 3.0, 0.05)])
    assert s.vtol == 0.03
    # no insensitivity given: the design default, the same as every tool's
    assert DEFAULT_CRANE_INSENSITIVITY == 0.4
    assert np.allclose([(b.low_hz, b.high_hz) for b in spec_for_modes([1.0], None).bands], [(0.8, 1.2)])
    with pytest.raises(ValueError, match="--damping"):
        spec_for_modes([1.0, 2.0], 0.4, damping=[0.1, 0.1, 0.1])


def test_bands_spec_and_the_one_of_rule():
    s = spec_for_bands([(0.9, 1.3), (2.3, 3.2)], damping=[0.01, 0.02])
    assert [(b.low_hz, b.high_hz, b.damping) for b in s.bands] == [(0.9, 1.3, 0.01), (2.3, 3.2, 0.02)]
    with pytest.raises(ValueError, match="--band"):
        spec_for_bands([(2.0, 1.0)])
    with pytest.raises(ValueError, match="exactly one of"):
        design_spec(modes_hz=[1.0], bands_hz=[(1.0, 2.0)], insensitivity=0.4)
    with pytest.raises(ValueError, match="does not apply"):
        design_spec(bands_hz=[(1.0, 2.0)], insensitivity=0.4)


def test_crane_spec_from_a_name_and_from_the_crane_itself():
    crane, what = resolve_crane("fmi")
    assert what == "crane preset 'fmi'"
    by_name = spec_for_crane("fmi", insensitivity=0.4, max_amplitude_deg=25.0)
    by_crane = spec_for_crane(crane, insensitivity=0.4, max_amplitude_deg=25.0)
    assert by_name.bands == by_crane.bands
    # the default spec is the Table 1 crane with the default widening and swing
    assert design_spec().bands == spec_for_crane(
        "fmi", insensitivity=DEFAULT_CRANE_INSENSITIVITY, max_amplitude_deg=DEFAULT_MAX_AMPLITUDE_DEG).bands
    # widening is [(1 - I/2) lo, (1 + I/2) hi] of the unwidened bands
    plain, _ = bands_for_crane(crane, None, 25.0)
    wide = [(b.low_hz, b.high_hz) for b in by_crane.bands]
    assert np.allclose(wide, [(lo * 0.8, hi * 1.2) for lo, hi in plain], rtol=1e-12)
    with pytest.raises(ValueError, match="--crane"):
        resolve_crane("no-such-crane")


def test_design_verifies_the_quantized_table_and_encodes_it():
    spec = spec_for_modes([1.10, 2.82], 0.4, vtol=0.05)
    limits = default_limits(5000)
    d = design(spec, limits, qualify_ms=300.0, deadband=0.02, link_timeout_ms=250.0)
    assert isinstance(d, Design)
    check_fits(d, limits)
    q = d.quantized
    assert int(q.gains_q.sum()) == 32768 and int(q.delays_ticks[0]) == 0
    # worst V of the quantized taps, recomputed from the integers alone
    amps = np.asarray(q.gains_q, dtype=float) / 32768.0
    times = np.asarray(q.delays_ticks, dtype=float) * 0.005
    for band, v in zip(spec.bands, d.worst_v_quantized):
        assert v == pytest.approx(worst_vibration((amps, times), band), abs=1e-9)
        assert v <= 0.05
    table = decode_table(d.encode(sequence=7))
    assert table["delays_ticks"] == [int(t) for t in q.delays_ticks]
    assert table["qualify_ticks"] == math.ceil(300_000 / 5000)
    assert table["deadband_q15"] == round(0.02 * 32768)
    assert table["link_timeout_ticks"] == math.ceil(250_000 / 5000)
    assert d.duration_s == pytest.approx(d.last_delay_ticks * 0.005)
    other = decode_table(d.with_table(qualify_ticks=3).encode(sequence=7))
    assert other["qualify_ticks"] == 3 and other["delays_ticks"] == table["delays_ticks"]


def test_too_large_for_the_target_is_its_own_exception():
    spec = spec_for_modes([1.10, 2.82], 0.4)
    d = design(spec, default_limits(5000))
    small = TargetLimits(5000, d.num_taps - 1, 1024, 10_000, "small device")
    with pytest.raises(TableTooLarge, match="small device allows"):
        check_fits(d, small)
    with pytest.raises(TableTooLarge, match="max_taps"):
        design(spec, small, max_taps=d.num_taps)
    ring = TargetLimits(5000, 32, d.last_delay_ticks, 10_000, "device")
    with pytest.raises(TableTooLarge, match="ring"):
        check_fits(d, ring)
    # the qualify time needs no ring space (the gate counts it): last delay + 1 slots suffice
    check_fits(d, TargetLimits(5000, 32, d.last_delay_ticks + 1, 10_000, "device"))


def test_design_of_a_shaper_quantized_elsewhere():
    from shapers import quantize, zv

    sh = zv(1.0)
    q = quantize(sh, 0.005, 15)
    d = design_of(sh, q, bands=[Band(0.9, 1.1)], label="zv")
    assert d.label == "zv" and d.bands_hz == ((0.9, 1.1),) and d.tick_us == 5000
    assert d.worst_v_quantized[0] == pytest.approx(worst_vibration(q.as_shaper(), Band(0.9, 1.1)))
    # the default qualify time, not the shaper's duration (100 ticks)
    assert d.last_delay_ticks == 100 and d.link_timeout_ticks == 20
    assert d.qualify_ticks == math.ceil(DEFAULT_QUALIFY_MS * 1000 / 5000) == 30
    assert math.isnan(d.spec.vtol)


def test_the_qualify_time_is_a_design_parameter_with_a_short_default():
    spec = spec_for_modes([1.10, 2.82], 0.4, vtol=0.05)
    limits = default_limits(5000)
    d = design(spec, limits)
    # 150 ms on a 5 ms tick, above the default 100 ms link timeout (the BAD_LINK_TIMEOUT rule)
    assert DEFAULT_QUALIFY_MS == 150.0 and d.qualify_ticks == 30 > d.link_timeout_ticks == 20
    assert (d.dead_time_ticks, d.dead_time_s) == (29, pytest.approx(0.145))
    assert validate_table(d.encode(sequence=1), 5000) == 0
    assert summary(d).splitlines()[-1] == ("dead time: every start waits 29 ticks = 145 ms "
                                          "(qualify 150 ms: shorter runs are spurious)")
    assert design_dict(d)["dead_time_ms"] == pytest.approx(145.0)
    # the paper's rule by name: the shaper's duration
    paper = design(spec, limits, qualify_ms=QUALIFY_SHAPER)
    assert paper.qualify_ticks == paper.last_delay_ticks == d.last_delay_ticks
    assert paper.dead_time_ticks == paper.last_delay_ticks - 1
    # ... raised above the link timeout for a shaper shorter than it (else BAD_LINK_TIMEOUT)
    assert qualify_ticks_for(QUALIFY_SHAPER, 12, 20, 5000) == 21
    assert qualify_ticks_for(QUALIFY_SHAPER, 0, 20, 5000) == 0
    # 0: no qualify time; a nonzero one not above the link timeout is refused before designing
    assert design(spec, limits, qualify_ms=0).dead_time_ticks == 0
    with pytest.raises(ValueError, match="BAD_LINK_TIMEOUT"):
        design(spec, limits, qualify_ms=100.0)
    with pytest.raises(ValueError, match="BAD_LINK_TIMEOUT"):
        design(spec, limits, qualify_ms=200.0, link_timeout_ms=250.0)
    assert design(spec, limits, qualify_ms=101.0).qualify_ticks == 21
    with pytest.raises(ValueError, match="--qualify-ms"):
        qualify_ms_arg("later")
    with pytest.raises(ValueError, match="--qualify-ms"):
        qualify_ms_arg("-5")


def test_the_hil_designs_are_the_host_design_type():
    from hil.design import design_for_crane, unshaped_design
    from hil.scenarios import ShaperSpec

    import plant

    d = design_for_crane(plant.preset("fmi"), ShaperSpec())
    u = unshaped_design()
    assert isinstance(d, Design) and isinstance(u, Design)
    assert u.num_taps == 1 and u.worst_v_quantized == ()
    assert max(d.worst_v_quantized) <= ShaperSpec().vtol
