"""Closed shapers: behaviours a mutation run of shapers/closed.py found unchecked (issue 11).

Each test checks a behaviour against an independent reference (closed forms derived here by
hand, the textbook V of ``shapers_reference``) or a stated property of the EI continuation:
the default derivative count of ZVD^n, the undamped EI's closed form, the solver's fallback
when Powell's hybrid method stalls, and where the continuation reports a branch end.
The mutants no test can kill are listed with their reasons in
``tools/mutation/equivalents/shapers-closed.toml``.
"""
import math

import numpy as np
import pytest
from scipy.optimize import root

from shapers import ShaperError, ei, zvdn
from shapers import closed
from shapers.closed import _residuals, _solve, ei_undamped, hump_shaper_unit
from shapers_reference import v_textbook

# the continuation's resolution at a branch end: it starts with steps of 0.02 and halves them,
# giving up below 1e-4, so the last step tried is 0.02 / 2**7
LAST_STEP = 0.02 / 2 ** 7


def branch_end_z(msg: str) -> float:
    """The damping the branch-end message names ("... no solution beyond z = <zk>, ...")."""
    return float(msg.split("no solution beyond z = ")[1].split(",")[0])


def test_zvdn_default_is_one_derivative_zvd():
    # zvdn(f, z) without n is ZVD: [1, 2K, K^2] / (1 + K)^2 at 0, Td/2, Td
    f, z = 1.5, 0.1
    K = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    td = 1.0 / (f * math.sqrt(1 - z * z))
    sh = zvdn(f, z)
    assert sh.kind == "zvd" and sh.info["derivatives"] == 1
    assert sh.amplitudes.tolist() == pytest.approx([1 / (1 + K) ** 2, 2 * K / (1 + K) ** 2, K * K / (1 + K) ** 2],
                                                   rel=1e-12)
    assert sh.times_s.tolist() == pytest.approx([0.0, td / 2, td], rel=1e-12)


@pytest.mark.parametrize("vtol", [0.02, 0.05, 0.1, 0.3])
def test_ei_undamped_closed_form_meets_its_conditions(vtol):
    # Singhose's undamped EI: symmetric impulses A1, A2, A1 at 0, T/2, T with A1 + A2 + A1 = 1 and
    # V = Vtol at the design frequency, where H = A1 - A2 + A1, so A2 = (1 - V) / 2, A1 = (1 + V) / 4
    a, t = ei_undamped(vtol)
    assert t.tolist() == [0.0, 0.5, 1.0]
    assert a.sum() == pytest.approx(1.0, abs=1e-15)
    assert a.tolist() == pytest.approx([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4], rel=1e-15)
    # checked with the textbook V (times in periods of a 1 Hz mode): V = Vtol with dV/df = 0 at 1 Hz,
    # and zeros where cos(pi r) = -(1 - V) / (1 + V)
    assert v_textbook(a, t, 1.0, 0.0) == pytest.approx(vtol, abs=1e-12)
    h = 1e-4
    assert abs(v_textbook(a, t, 1.0 + h, 0.0) - v_textbook(a, t, 1.0 - h, 0.0)) / (2 * h) < 1e-9
    r0 = math.acos(-(1 - vtol) / (1 + vtol)) / math.pi
    assert v_textbook(a, t, r0, 0.0) < 1e-12 and v_textbook(a, t, 2 - r0, 0.0) < 1e-12


def test_ei_solve_falls_back_to_levenberg_marquardt_when_hybr_stalls():
    # from this start Powell's hybrid method stalls at a residual of about 2.5e-3 (a local minimum
    # of |F|); the solve must then try Levenberg-Marquardt, which reaches the closed-form EI
    vtol = 0.05
    x0 = np.array([0.52, 0.22, 0.54, 1.09, 0.81, 1.16])  # A2, A3, T2, T3, lower zero, upper zero
    args = (3, ["z", "h", "z"], 1, vtol, 0.0)
    stalled = root(_residuals, x0, args=args, method="hybr", options={"xtol": 1e-14})
    assert np.max(np.abs(_residuals(stalled.x, *args))) > 1e-4, "hybr alone converges: pick another start"
    x = _solve(1, vtol, 0.0, x0)
    r0 = math.acos(-(1 - vtol) / (1 + vtol)) / math.pi  # the closed form's zeros (see above)
    assert x.tolist() == pytest.approx([(1 - vtol) / 2, (1 + vtol) / 4, 0.5, 1.0, r0, 2 - r0], abs=1e-9)


def test_continuation_treats_merged_impulses_as_the_branch_end(monkeypatch):
    # stated behaviour: a solve whose impulse times are not strictly increasing has jumped past the
    # branch end; the continuation halves its step and names the last damping it reached, which is
    # within its last step of where the solutions stop. Here a solver that returns two merged
    # impulses (zero spacing) above z_cut puts the end at z_cut.
    real = closed._solve
    z_cut = 0.1234

    def merging_solve(n_humps, vtol, z, x0):
        x = real(n_humps, vtol, z, x0)
        if z > z_cut:
            n_imp = n_humps + 2
            x = x.copy()
            x[2 * n_imp - 3] = x[2 * n_imp - 4]  # the last two impulse times equal
        return x

    monkeypatch.setattr(closed, "_solve", merging_solve)
    hump_shaper_unit.cache_clear()
    try:
        with pytest.raises(ShaperError, match="does not exist at damping z = 0.3") as info:
            hump_shaper_unit(1, 0.05, 0.3)
    finally:
        hump_shaper_unit.cache_clear()
    zk = branch_end_z(str(info.value))
    assert z_cut - LAST_STEP - 1e-5 <= zk <= z_cut  # 1e-5: the message prints zk with 5 decimals


def test_ei2_branch_end_is_named_within_the_last_step():
    # two-hump EI at Vtol 20 %: the error's zk is no more than the continuation's last step below a
    # damping where the design still exists (0.20314, checked here with the textbook V)
    vtol, z_exists = 0.2, 0.20314
    sh = closed.ei2(1.0, z_exists, vtol)
    assert np.all(sh.amplitudes > 0) and np.all(np.diff(sh.times_s) > 0)
    assert max(v_textbook(sh.amplitudes, sh.times_s, f, z_exists) for f in sh.info["zeros_hz"]) < 1e-8
    assert max(v_textbook(sh.amplitudes, sh.times_s, f, z_exists) for f in sh.info["humps_hz"]) == \
        pytest.approx(vtol, abs=1e-8)
    with pytest.raises(ShaperError) as info:
        closed.ei2(1.0, 0.25, vtol)
    zk = branch_end_z(str(info.value))
    assert z_exists - LAST_STEP - 1e-5 <= zk < z_exists + LAST_STEP


def test_ei_negative_amplitude_is_a_branch_end_not_a_shaper():
    # EI at Vtol 2 %: near z = 0.78 the last impulse's amplitude crosses zero (about 5e-4 at 0.77,
    # -8e-6 at 0.78) while the times are still in order; a negative amplitude is no EI shaper, so
    # the design is the documented branch-end error rather than a shaper with that impulse dropped
    with pytest.raises(ShaperError, match="EI \\(Vtol 2 %\\) does not exist at damping z = 0.78: ") as info:
        ei(1.0, 0.78, 0.02)
    assert branch_end_z(str(info.value)) <= 0.78


def test_zvdn_derivative_count_bound_is_max_impulses_minus_two():
    # documented range of n: [0, MAX_IMPULSES - 2], so that ZVD^n's n + 2 impulses fit a table;
    # the largest n designs (its amplitudes the binomial closed form C(n+1, i) / 2^(n+1), undamped),
    # one more is the ValueError that names the range
    from shapers.core import MAX_IMPULSES
    n = MAX_IMPULSES - 2
    sh = zvdn(1.0, 0.0, n)
    ref = np.array([math.comb(n + 1, i) / 2.0 ** (n + 1) for i in range(n + 2)])
    assert sh.n_impulses == MAX_IMPULSES
    assert sh.amplitudes.tolist() == pytest.approx(ref.tolist(), rel=1e-9)
    with pytest.raises(ValueError, match=rf"must be an integer in \[0, {n}\], got {n + 1}$"):
        zvdn(1.0, 0.0, n + 1)
