"""SI against a closed form: for a narrow band the minimum-duration shaper is two equal impulses.

Reference (hand derivation). Two impulses A, 1 - A at 0 and T, undamped: at every frequency
|V|^2 = A^2 + (1 - A)^2 + 2 A (1 - A) cos(w T) is smallest for A = 1/2, where V = |cos(pi f T)|.
V <= Vtol on [f_lo, f_hi] then needs pi f_lo T >= acos(Vtol) and pi f_hi T <= pi - acos(Vtol);
the shortest T is acos(Vtol) / (pi f_lo), feasible while f_hi / f_lo <= (pi - acos Vtol) / acos Vtol
(1.066 at 5 %). At 1 Hz, I = 0.05 (band [0.975, 1.025] Hz), Vtol 5 %: T = 0.496490 s. The
optimisers aim at Vtol (1 - MARGIN) (shapers.multimode.MARGIN, a documented 2e-4 safety margin), so
the design lies between the closed forms at Vtol (1 - MARGIN) and at Vtol.
"""
import math

import pytest

from shapers import si, vibration
from shapers.multimode import MARGIN

F_LO, F_HI = 0.975, 1.025
T_MIN = math.acos(0.05) / (math.pi * F_LO)
T_MARGIN = math.acos(0.05 * (1 - MARGIN)) / (math.pi * F_LO)


@pytest.fixture(scope="module")
def narrow():
    return si(1.0, 0.0, 0.05, 0.05)


def test_narrow_band_si_is_the_two_impulse_closed_form(narrow):
    assert F_HI / F_LO <= (math.pi - math.acos(0.05)) / math.acos(0.05)  # the closed form applies
    assert narrow.n_impulses == 2
    assert narrow.amplitudes.tolist() == pytest.approx([0.5, 0.5], abs=1e-6)
    assert T_MIN * (1 - 1e-9) <= narrow.duration_s <= T_MARGIN * (1 + 1e-7)
    # V reaches Vtol at the band's low end, as the derivation says, and stays below it inside
    assert float(vibration(narrow.amplitudes, narrow.times_s, F_LO)) == pytest.approx(0.05, abs=1e-4)
    assert narrow.max_worst_v <= 0.05 * (1 + 1e-6)


def test_narrow_band_si_reports_its_spec_and_the_grid_bound(narrow):
    # the shaper kept is the shorter candidate: never longer than the fine-grid LP design (whose
    # duration it reports), which is within one grid tick (period / 200 at the band top) of it
    info = narrow.info
    assert (info["freq_hz"], info["damping"], info["insensitivity"], info["vtol"]) == (1.0, 0.0, 0.05, 0.05)
    dt = 1.0 / (200.0 * F_HI)
    assert narrow.duration_s <= info["grid_duration_s"] <= narrow.duration_s + dt
    assert info["method"] == "direct" and narrow.kind == "si"
    assert [(b.low_hz, b.high_hz, b.damping) for b in narrow.bands] == [pytest.approx((F_LO, F_HI, 0.0))]
