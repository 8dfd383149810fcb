"""The slewing boom stepped tick by tick (plant.spatial.SlewingCrane), as the HIL drives it.

- Against a tight integration written apart: DOP853 over each tick with the boom's angle and
  rate as states of the same ODE (psi' = w, w' = (w_cmd - w) / tau), not the loop's closed form,
  the tip's acceleration from them, and an ideal loop's rate jump as the links' impulse.
- A very long boom is travel along its tangent: SpatialCrane driven along y with the tip's speed.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from plant import preset
from plant.spatial import SlewingCrane, SpatialCrane, direction, spatial_accel


def _rate_commands(n_ticks: int, peak_rad_s: float, seed: int = 3) -> np.ndarray:
    """Per-tick slewing rate commands: a joystick's ramps and holds, rad/s, ending at rest."""
    rng = np.random.default_rng(seed)
    out = np.zeros(n_ticks)
    w, target = 0.0, 0.0
    for k in range(n_ticks):
        if k % 40 == 0:
            target = rng.uniform(-peak_rad_s, peak_rad_s) if k < n_ticks - 100 else 0.0
        w += float(np.clip(target - w, -0.05 * peak_rad_s, 0.05 * peak_rad_s))
        out[k] = w
    return out


def _angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.clip(np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)), -1, 1)
    return np.degrees(np.arccos(c))


def _reference(crane, radius_m, cmd, rates, tau, theta0):
    """Tick by tick: the boom (psi, w) integrated with the links by DOP853; an ideal loop's rate
    jump and a hoisting speed step as plant.spatial's impulse at the tick's start."""
    from scipy.integrate import solve_ivp
    from plant.spatial import _impulse, _terms
    p = _terms(crane)
    u = np.stack([direction(*theta0[0]), direction(*theta0[1])])
    v = np.zeros((2, 3))
    psi, w, rate_old, L = 0.0, 0.0, 0.0, crane.link1.length_m
    out = []
    for wc, rate in zip(cmd, rates):
        jump = (rate - rate_old) * u[0]
        if tau == 0.0:
            jump = jump + radius_m * (wc - w) * np.array([-math.sin(psi), math.cos(psi), 0.0])
            w = wc
        c1 = 0.0 if p["cable"] else L - p["e"]
        d1, d2 = _impulse(p, u[0], u[1], jump, L, c1)
        v = v + np.stack([d1, d2])

        def rhs(s, y, wc=wc, L0=L, rate=rate):
            ps, ww = y[12], y[13]
            al = 0.0 if tau == 0.0 else (wc - ww) / tau
            er = np.array([math.cos(ps), math.sin(ps), 0.0])
            et = np.array([-math.sin(ps), math.cos(ps), 0.0])
            a0 = radius_m * (-ww * ww * er + al * et)
            a1, a2 = spatial_accel(crane, y[0:3], y[3:6], y[6:9], y[9:12], a0, (L0 + rate * s, rate, 0.0))
            return np.concatenate([y[6:12], a1, a2, [ww, al]])

        sol = solve_ivp(rhs, (0.0, 0.005), np.concatenate([u.ravel(), v.ravel(), [psi, w]]), method="DOP853",
                        rtol=1e-11, atol=1e-12)
        y = sol.y[:, -1]
        u, v, psi, w = y[:6].reshape(2, 3), y[6:12].reshape(2, 3), y[12], y[13]
        rate_old, L = rate, L + rate * 0.005
        out.append((u.copy(), psi, w))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("tau", [None, 0.0])
def test_slewing_steps_match_a_tight_integration_of_boom_and_links(tau):
    crane = preset("hydraulic")
    radius_m, n = 3.0, 300
    cmd = _rate_commands(n, 0.5 / radius_m)
    rates = np.where((np.arange(n) >= 60) & (np.arange(n) < 160), -0.1 * crane.link1.length_m, 0.0)
    theta0 = ((2.0, -1.0), (0.5, 3.0))
    loop = crane.servo_tau_s if tau is None else tau
    ref = _reference(crane, radius_m, cmd, rates, loop, theta0)
    m = SlewingCrane(crane, radius_m, servo_tau_s=tau)
    m.reset(theta0)
    worst = 0.0
    for k in range(n):
        m.step(cmd[k], 0.005, hoist_rate_mps=rates[k])
        u_ref, psi_ref, w_ref = ref[k]
        worst = max(worst, float(np.max(_angle_between_deg(m.u, u_ref))))
        assert m.slew_rad == pytest.approx(psi_ref, abs=1e-9)
        assert m.slew_rate_rad_s == pytest.approx(w_ref, abs=1e-9)
    assert worst < 1e-5                                     # measured 1.2e-6 deg at most
    assert np.max(np.abs(m.theta_rt_deg)) > 0.5             # it swung
    assert m.xy_m == pytest.approx(radius_m * np.array([math.cos(m.slew_rad), math.sin(m.slew_rad)]))


def test_a_very_long_boom_is_travel_along_its_tangent():
    """R = 10 km at a tip speed of 0.4 m/s: the centripetal acceleration is 1.6e-5 m/s^2 and the
    boom turns by 1e-4 rad, so the swing in the tangential plane is the y travel's, the radial
    the x's (zero) to well within 1e-3 deg."""
    crane = preset("hydraulic")
    radius_m = 1.0e4
    tip = 0.4 * np.clip(np.r_[np.arange(100) / 100.0, np.ones(100), 1.0 - np.arange(100) / 100.0, np.zeros(200)],
                        0.0, 1.0)
    slew, travel = SlewingCrane(crane, radius_m), SpatialCrane(crane)
    worst = 0.0
    for v in tip:
        slew.step(v / radius_m, 0.005)
        travel.step((0.0, v), 0.005)
        worst = max(worst, float(np.max(np.abs(slew.theta_rt_deg - travel.theta_deg))))   # radial = x, tangential = y
    assert np.max(np.abs(travel.theta_deg[:, 1])) > 1.0      # the travel swings by degrees
    assert worst < 1e-3                                      # measured 2.4e-4 deg: the centripetal lean
    assert slew.v_mps == pytest.approx(travel.v_mps, abs=1e-6)


def test_slewing_refuses_bad_input():
    crane = preset("hydraulic")
    with pytest.raises(ValueError, match="radius_m"):
        SlewingCrane(crane, 0.0)
    with pytest.raises(ValueError, match="radius_m"):
        SlewingCrane(crane, math.inf)
    m = SlewingCrane(crane, 2.0)
    with pytest.raises(ValueError, match="slew_rate_cmd_rad_s"):
        m.step(math.nan, 0.005)
    with pytest.raises(ValueError, match="dt_s"):
        m.step(0.1, -0.005)
    with pytest.raises(ValueError, match="hoisted length"):
        m.step(0.1, 0.005, hoist_rate_mps=-1e4)
    with pytest.raises(ValueError, match="slew_rad"):
        m.reset(slew_rad=math.nan)
    m.reset(slew_rad=1.0)
    assert m.xy_m == pytest.approx([2.0 * math.cos(1.0), 2.0 * math.sin(1.0)])
    assert m.slew_rate_rad_s == 0.0 and np.all(m.v_mps == 0.0)


@pytest.mark.parametrize("dt_s, substeps", [(0.005, 5), (0.0025, 3), (0.0001, 1), (0.0030001, 4)])
def test_a_step_is_cut_into_rk4_substeps_no_longer_than_step_s(monkeypatch, dt_s, substeps):
    """The stepped models integrate a held command by classical RK4 at step_s or finer: a step of
    dt is ceil(dt / step_s) substeps of four evaluations each (a step that is not a multiple of
    step_s gets one more, never a longer substep)."""
    import plant.spatial as sp
    calls = []
    real = sp._accel
    monkeypatch.setattr(sp, "_accel", lambda *a, **k: calls.append(1) or real(*a, **k))
    for m in (SpatialCrane(preset("fmi"), step_s=1e-3), SlewingCrane(preset("hydraulic"), 3.0, step_s=1e-3)):
        calls.clear()
        m.step(0.1 if isinstance(m, SlewingCrane) else (0.1, 0.0), dt_s)
        assert len(calls) == 4 * substeps
