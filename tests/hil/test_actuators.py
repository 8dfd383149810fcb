"""Issue 19 in the closed loop: the hydraulic preset's slewing move unshaped, shaped through the
ideal actuator, shaped through the crane file's dead-band valve, and shaped with the firmware's
compensation of that valve (docs/hil.md "Actuators"). The residual % of each is also recomputed
here from the run's arrays alone: the largest swing once the trolley has come to rest, over the
unshaped run's."""
import numpy as np
import pytest

from hil.closed_loop import compensation_for, run_scenario
from hil.scenarios import load_scenario


def _rest_residual_deg(run) -> np.ndarray:
    v = np.abs(np.asarray(run.trolley_v_mps))
    moving = np.nonzero(v > 1e-6)[0]
    after = np.abs(np.asarray(run.theta_deg))[moving[-1] + 1:]
    assert after.shape[0] > 400          # at least 2 s of free swing to judge
    return after.max(axis=0)


@pytest.fixture(scope="module")
def cases():
    return {name: run_scenario(load_scenario(name))
            for name in ("hydraulic", "hydraulic-valve", "hydraulic-compensated")}


def _pct(res) -> np.ndarray:
    base = res.unshaped_gated if res.unshaped_gated is not None else res.unshaped
    return 100.0 * _rest_residual_deg(res.shaped) / _rest_residual_deg(base)


def test_the_metrics_agree_with_an_independent_residual(cases):
    for res in cases.values():
        assert np.asarray(res.shaped.metrics.residual_pct) == pytest.approx(_pct(res), rel=0.05)


def test_ideal_actuator_shaped_within_the_design_tolerance(cases):
    res = cases["hydraulic"]
    assert res.passed and max(res.shaped.metrics.residual_pct) <= 5.0


def test_dead_band_valve_brings_the_swing_back(cases):
    valve, ideal = cases["hydraulic-valve"], cases["hydraulic"]
    pct = np.asarray(valve.shaped.metrics.residual_pct)
    # the paper's crane kept about 10 % / 7 %; the valve model of the preset keeps more
    assert np.all(pct >= 10.0) and np.all(pct > 3 * np.asarray(ideal.shaped.metrics.residual_pct))
    assert valve.design.actuators is None and compensation_for(valve.scenario) is None


def test_compensation_brings_it_within_5_percent(cases):
    comp, valve = cases["hydraulic-compensated"], cases["hydraulic-valve"]
    assert comp.passed
    pct = np.asarray(comp.shaped.metrics.residual_pct)
    assert np.all(pct <= 5.0) and np.all(_pct(comp) <= 5.0)
    assert np.all(pct < np.asarray(valve.shaped.metrics.residual_pct) / 4)
    # the shaped table carries the block and respects its rate limit: its command never
    # changes by more than the rate in a tick except where the jump engages
    block = comp.design.actuators[0]
    assert dict(block) == dict(compensation_for(comp.scenario))
    out = np.asarray(comp.shaped.command_q15, dtype=np.int64)
    assert np.abs(np.diff(out)).max() <= block["rate_q15_per_tick"]
    # the same shaper as the uncompensated case, smoothed: never shorter, insensitivity kept
    assert comp.design.duration_s >= valve.design.duration_s
    assert max(comp.design.worst_v_quantized) <= max(valve.design.worst_v_quantized) + 1e-3
