"""SI (specified insensitivity): verified on its documented band, damping honoured, the shortest design kept."""
import pytest

from shapers import Band, design_direct, si
from shapers_reference import worst_textbook

INS, VTOL = 0.4, 0.05


@pytest.mark.parametrize("f_hz, z", [(1.0, 0.0), (1.0, 0.1), (0.4, 0.05)])
def test_si_is_no_longer_than_an_independently_verified_design_for_its_band(f_hz, z):
    # SI is the minimum-duration shaper with V <= Vtol on [(1 - I/2) f, (1 + I/2) f] at damping z:
    # any other shaper verified (by the textbook formula) on that band at that damping bounds its
    # duration from above.  A design that ignores z (the undamped SI is 1.002 s, the damped one
    # 0.967 s at z = 0.1) or keeps the longer of its grid and continuous candidates fails this;
    # at 0.4 Hz (2.5 s periods) a search cut short in absolute seconds does too.
    lo, hi = (1 - INS / 2) * f_hz, (1 + INS / 2) * f_hz
    s = si(f_hz, z, INS, VTOL)
    assert s.bands[0].damping == z
    assert (s.bands[0].low_hz, s.bands[0].high_hz) == pytest.approx((lo, hi), rel=1e-12)
    assert worst_textbook(s.amplitudes, s.times_s, lo, hi, z, n=2001) <= VTOL * (1 + 1e-6)
    other = design_direct([Band(lo, hi, z)], vtol=VTOL, n_impulses=4, n_starts=8)
    assert worst_textbook(other.amplitudes, other.times_s, lo, hi, z, n=2001) <= VTOL * (1 + 1e-6)
    # Both are local optima of the same min-time problem, each converged to SLSQP's tolerance:
    # they may differ by that much either way (1.2e-8 s at 1 Hz, z = 0 with scipy 1.17), so the
    # bound allows 1e-6 relative (1 us at 1 s, 5000 times below a 5 ms tick), far below the
    # defects it catches (3.5 % and 0.4 %, above).
    assert s.duration_s <= other.duration_s * (1 + 1e-6)


def test_si_reported_worst_v_is_the_worst_over_the_documented_band():
    # the V the shaper reports is the textbook worst over [(1 - I/2) f, (1 + I/2) f], nothing wider
    s = si(2.0, 0.05, 0.3, VTOL)
    lo, hi = 2.0 * (1 - 0.15), 2.0 * (1 + 0.15)
    assert s.max_worst_v == pytest.approx(worst_textbook(s.amplitudes, s.times_s, lo, hi, 0.05, n=4001),
                                          abs=2e-4)
