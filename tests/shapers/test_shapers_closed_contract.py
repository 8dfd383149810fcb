"""Closed shapers: names, info, bands, closed forms with damping and the EI family's errors.

References: the closed forms of the module doc written out by hand here (ZV^n: binomial
amplitudes in K = exp(-z pi / sqrt(1 - z^2)) at multiples of half the damped period; MZV:
[1, sqrt(2) K, K^2] with K = exp(-0.75 z pi / sqrt(1 - z^2)) at 0, 3Td/8, 3Td/4), the
documented verification bands, and the documented error messages.
"""
import math

import numpy as np
import pytest

from shapers import ShaperError, ei, ei2, ei3, mzv, zvdn
from shapers.closed import _solve, damped_period_s
from shapers_reference import v_textbook


@pytest.mark.parametrize("n, kind", [(0, "zv"), (1, "zvd"), (2, "zvdd"), (3, "zvd3"), (5, "zvd5")])
def test_zvdn_kind_names_and_info(n, kind):
    # the names the CLI prints: zv, zvd, zvdd, then zvd<n>
    sh = zvdn(2.0, 0.1, n)
    assert sh.kind == kind
    assert sh.info == {"freq_hz": 2.0, "damping": 0.1, "derivatives": n}
    assert sh.n_impulses == n + 2


@pytest.mark.parametrize("n", [3, 4])
def test_zvdn_damped_closed_form_written_out(n):
    f, z = 1.3, 0.2
    K = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    a = np.array([math.comb(n + 1, i) * K ** i for i in range(n + 2)])
    td = 1.0 / (f * math.sqrt(1 - z * z))
    sh = zvdn(f, z, n)
    assert sh.amplitudes.tolist() == pytest.approx((a / a.sum()).tolist(), rel=1e-12)
    assert sh.times_s.tolist() == pytest.approx([i * td / 2 for i in range(n + 2)], rel=1e-12)
    assert v_textbook(sh.amplitudes, sh.times_s, f, z) < 1e-12


def test_zvdn_accepts_integral_float_and_rejects_fractional_n():
    assert zvdn(1.0, 0.0, 2.0).amplitudes.tolist() == pytest.approx([0.125, 0.375, 0.375, 0.125])
    with pytest.raises(ValueError, match="n .*integer"):
        zvdn(1.0, 0.0, 1.5)


def test_damped_period_by_hand():
    assert damped_period_s(2.0, 0.6) == pytest.approx(1.0 / (2.0 * 0.8), rel=1e-15)


def test_mzv_damped_closed_form_written_out():
    f, z = 0.8, 0.15
    K = math.exp(-0.75 * z * math.pi / math.sqrt(1 - z * z))
    a = np.array([1.0, math.sqrt(2.0) * K, K * K])
    td = 1.0 / (f * math.sqrt(1 - z * z))
    sh = mzv(f, z)
    assert sh.kind == "mzv" and sh.info == {"freq_hz": f, "damping": z}
    assert sh.amplitudes.tolist() == pytest.approx((a / a.sum()).tolist(), rel=1e-12)
    assert sh.times_s.tolist() == pytest.approx([0.0, 0.375 * td, 0.75 * td], rel=1e-12)
    assert v_textbook(sh.amplitudes, sh.times_s, f, z) < 1e-12


@pytest.mark.parametrize("make, kind, n_zeros, n_humps", [(ei, "ei", 2, 1), (ei2, "ei2", 3, 2), (ei3, "ei3", 4, 3)])
def test_ei_family_default_band_is_between_outer_zeros(make, kind, n_zeros, n_humps):
    # documented: verified between the outer zeros, where V <= Vtol by construction
    f, z, vtol = 2.0, 0.1, 0.05
    sh = make(f, z, vtol)
    assert sh.kind == kind
    zeros, humps = sh.info["zeros_hz"], sh.info["humps_hz"]
    assert len(zeros) == n_zeros and len(humps) == n_humps
    assert sh.info["freq_hz"] == f and sh.info["damping"] == z and sh.info["vtol"] == vtol
    # zeros and humps alternate, low to high
    feats = sorted([(x, "z") for x in zeros] + [(x, "h") for x in humps])
    assert [k for _, k in feats] == ["z"] + ["h", "z"] * n_humps
    assert len(sh.bands) == 1
    b = sh.bands[0]
    assert (b.low_hz, b.high_hz, b.damping) == (min(zeros), max(zeros), z)
    assert min(zeros) < f < max(zeros)
    assert sh.max_worst_v == pytest.approx(vtol, abs=1e-7)


def test_ei_with_insensitivity_is_verified_on_the_half_insensitivity_band():
    sh = ei(2.0, 0.1, insensitivity=0.3)
    b = sh.bands[0]
    assert (b.low_hz, b.high_hz, b.damping) == pytest.approx((1.7, 2.3, 0.1), rel=1e-12)


def test_ei_zeros_and_humps_scale_with_the_design_frequency():
    # the unit design (1 Hz) is reused: every feature and time scales with f
    one, three = ei2(1.0, 0.05), ei2(3.0, 0.05)
    assert np.allclose(three.times_s * 3.0, one.times_s, rtol=1e-12)
    assert np.allclose(np.array(three.info["zeros_hz"]) / 3.0, one.info["zeros_hz"], rtol=1e-12)
    assert np.allclose(np.array(three.info["humps_hz"]) / 3.0, one.info["humps_hz"], rtol=1e-12)


def test_ei_branch_end_message_names_shaper_vtol_and_damping():
    # documented error: "<name> (Vtol <V> %) does not exist at damping z = <z>: ... beyond z = <zk> ..."
    with pytest.raises(ShaperError) as info:
        ei3(1.0, 0.5, 0.2)
    msg = str(info.value)
    assert msg.startswith("three-hump EI (Vtol 20 %) does not exist at damping z = 0.5: ")
    zk = float(msg.split("no solution beyond z = ")[1].split(",")[0])
    assert 0.0 < zk < 0.5
    assert f"supported range z < {zk:.5f}; use si for more damping" in msg
    # the message's spacing and top zero are those of a solution: positive, finite
    gap = float(msg.split("two impulses ")[1].split(" periods")[0])
    top = float(msg.split("run off to ")[1].split(" x")[0])
    assert 0 < gap < 0.5 and top > 1.0


def test_ei_solve_reports_non_convergence():
    # a start with no finite residual, or far from any solution, is an error that says so
    with pytest.raises(ShaperError, match=r"EI \(1 hump\) equations did not converge at z=0.0 \(residual nan\)"):
        _solve(1, 0.05, 0.0, np.full(6, np.nan))
    with pytest.raises(ShaperError, match="did not converge"):
        _solve(1, 0.05, 0.0, np.array([0.1, 0.1, 5.0, 9.0, 0.1, 30.0]))


def test_ei_residual_overflow_is_the_branch_end_error_not_a_traceback():
    # ei3 at Vtol 35 % and z = 0.2: along the way a trial step makes |H| ** 2 overflow (Python's float
    # ** raises where numpy gives inf); that is a failed solve like any other, so the continuation
    # ends in the documented branch-end error, and the damping it names has a design
    with pytest.raises(ShaperError) as info:
        ei3(1.0, 0.2, 0.35)
    msg = str(info.value)
    assert msg.startswith("three-hump EI (Vtol 35 %) does not exist at damping z = 0.2: ")
    zk = float(msg.split("no solution beyond z = ")[1].split(",")[0])
    assert 0.0 < zk < 0.2
    sh = ei3(1.0, zk - 1e-4, 0.35)
    z = zk - 1e-4
    assert max(v_textbook(sh.amplitudes, sh.times_s, fz, z) for fz in sh.info["zeros_hz"]) < 1e-8
    assert max(v_textbook(sh.amplitudes, sh.times_s, fh, z) for fh in sh.info["humps_hz"]) == \
        pytest.approx(0.35, abs=1e-8)


@pytest.mark.parametrize("make", [ei, ei2, ei3])
@pytest.mark.parametrize("vtol", [0.5, 0.6, 0.8])
def test_ei_family_vtol_from_one_half_is_a_clear_value_error(make, vtol):
    # documented: the EI family is designed for Vtol < 0.5 (its seed looks for the humps below V = 0.5);
    # it used to end in a StopIteration traceback (ei, ei3 at 0.5; all three above)
    with pytest.raises(ValueError, match=r"vtol of the EI family must be below 0\.5 \(50 %\), got "):
        make(1.0, 0.0, vtol)


def test_ei_family_vtol_just_below_one_half_designs():
    # the documented range reaches up to 0.5: at 0.499 the undamped shapers are the closed forms
    from shapers.closed import ei3_undamped, ei_undamped
    for make, closed in ((ei, ei_undamped), (ei3, ei3_undamped)):
        sh = make(1.0, 0.0, 0.499)
        assert sh.amplitudes.tolist() == pytest.approx(closed(0.499)[0].tolist(), abs=1e-9)


@pytest.mark.parametrize("n_humps, vtol", [(1, 0.6), (3, 0.8)])
def test_ei_unit_seed_without_its_humps_is_a_shaper_error(n_humps, vtol):
    # hump_shaper_unit itself (no vtol check): a seed that finds too few zeros or humps says so
    from shapers.closed import hump_shaper_unit
    with pytest.raises(ShaperError, match=rf"EI \({n_humps} hump\) at Vtol {100 * vtol:.3g} %: the undamped "
                                          r"design's zeros and humps were not all found"):
        hump_shaper_unit(n_humps, vtol, 0.0)


def test_cli_ei_vtol_one_half_exits_2(capsys):
    from shapers.cli import EXIT_BAD_INPUT, main
    code = main(["design", "ei", "--freq", "1.0", "--vtol", "0.5"])
    _, err = capsys.readouterr()
    assert code == EXIT_BAD_INPUT == 2
    assert "vtol of the EI family must be below 0.5" in err and "Traceback" not in err
