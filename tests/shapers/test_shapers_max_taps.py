"""Grid design with at most K taps when K is below what the spec needs: a prompt InfeasibleSpecError.

Audit finding: ``--max-taps 5`` / ``3`` on the 1.17/3.75 Hz spec stepped one tick at a time up to
thousands of ticks and never answered; it must now answer with the best achievable worst-case V.
"""
import json
import math

import numpy as np
import pytest

from shapers import Band, InfeasibleSpecError, bands_from_modes, design_direct
from shapers.cli import main
from shapers.multimode import design_grid

from shapers_reference import worst_textbook


def _two_impulse_minmax(bands, times_s):
    """Undamped 2-impulse shapers: V^2 = 1 - 4 a b sin^2(pi f T) >= cos^2(pi f T), equality at a = b = 1/2.

    So the best worst-case V of any 2-impulse shaper of duration T is max_f |cos(pi f T)|; this returns
    that value for each duration in ``times_s`` (an exhaustive, closed-form computation).
    """
    f = np.concatenate([np.linspace(b.low_hz, b.high_hz, 4001) for b in bands])
    t = np.asarray(times_s, dtype=float)
    return np.concatenate([np.abs(np.cos(np.pi * f[None, :] * t[i: i + 2000, None])).max(axis=1)
                           for i in range(0, t.size, 2000)])


@pytest.fixture(scope="module")
def grid_k_errors(spec_bands):
    out = {}
    for k in (3, 5):
        with pytest.raises(InfeasibleSpecError) as info:
            design_direct(spec_bands, vtol=0.05, sample_time_s=0.005, max_taps=k)
        out[k] = info.value
    return out


@pytest.mark.parametrize("k", [3, 5])
def test_max_taps_below_feasible_raises_with_finite_best_v(k, spec_bands, grid_k_errors):
    e = grid_k_errors[k]
    assert math.isfinite(e.best_v) and 0.05 < e.best_v < 1.0
    sh = e.best_shaper
    assert sh is not None and sh.n_impulses <= k
    indep = max(worst_textbook(sh.amplitudes, sh.times_s, b.low_hz, b.high_hz, n=4001) for b in spec_bands)
    assert indep == pytest.approx(e.best_v, abs=1e-4)
    assert f"{k} taps" in str(e)


def test_max_taps_5_best_v_is_the_5_impulse_bound(grid_k_errors, direct5_error):
    # a 5-tap grid shaper is a 5-impulse shaper: the grid error reports the continuous bound (about 10.4 %)
    e = grid_k_errors[5]
    assert e.best_v == pytest.approx(0.104, abs=0.003)
    assert e.best_v == pytest.approx(direct5_error.best_v, abs=2e-3)


def test_max_taps_2_bound_matches_exhaustive_grid_search(spec_bands):
    # the reported best V must not exceed what the best 2-tap grid shaper achieves (a sound bound),
    # and for two impulses the continuous optimum is known in closed form: min_T max_f |cos(pi f T)|
    with pytest.raises(InfeasibleSpecError) as info:
        design_direct(spec_bands, vtol=0.05, sample_time_s=0.005, max_taps=2)
    grid_best = float(_two_impulse_minmax(spec_bands, np.arange(1, 801) * 0.005).min())
    cont_best = float(_two_impulse_minmax(spec_bands, np.arange(1, 30001) * 5e-5).min())
    assert info.value.best_v <= grid_best + 1e-6
    assert info.value.best_v == pytest.approx(cont_best, abs=1e-3)


def test_max_taps_search_time_bound_reports_best_found():
    # continuous 7 impulses is feasible, so the tick-by-tick search runs; with no time allowed it
    # stops after the first duration and reports the dense-verified V of the best support it tried
    bands = bands_from_modes([1.17, 3.75], 0.4)
    with pytest.raises(InfeasibleSpecError) as info:
        design_grid(bands, 0.05, 0.02, max_taps=7, max_taps_time_limit_s=0.0)
    e = info.value
    sh = e.best_shaper
    assert "time limit" in str(e)
    assert math.isfinite(e.best_v) and e.best_v > 0.05
    assert sh.n_impulses <= 7
    ticks = sh.times_s / 0.02
    assert np.allclose(ticks, np.rint(ticks), atol=1e-9)
    indep = max(worst_textbook(sh.amplitudes, sh.times_s, b.low_hz, b.high_hz, n=4001) for b in bands)
    assert indep == pytest.approx(e.best_v, abs=1e-4)


def test_max_taps_time_limit_bad_input():
    with pytest.raises(ValueError, match="max_taps_time_limit_s"):
        design_grid([Band(1.0, 1.2)], 0.05, 0.005, max_taps=3, max_taps_time_limit_s=-1.0)


def test_cli_max_taps_3_exit_3_with_best_v(capsys):
    code = main(["design", "direct", "--modes", "1.17,3.75", "--insensitivity", "0.4", "--vtol", "0.05",
                 "--tick-us", "5000", "--max-taps", "3", "--json"])
    out, err = capsys.readouterr()
    assert code == 3
    d = json.loads(out)
    assert d["infeasible"] and math.isfinite(d["best_v"]) and 0.05 < d["best_v"] < 1.0
    assert "best worst-case V" in err and "3 taps" in err
