"""Issue 19 in the closed loop: the hydraulic preset's slewing move unshaped, shaped through the
ideal actuator, shaped through the crane file's dead-band valve, and shaped with the firmware's
compensation of that valve (docs/hil.md "Actuators"). The residual % of each is also recomputed
here from the run's arrays alone: the largest swing once the trolley has come to rest, over the
unshaped run's."""
import numpy as np
import pytest

from hil.closed_loop import compensation_for, residual_over_moves, run_scenario
from hil.design import table_bytes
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
    # this one move keeps more than the paper's 10 % / 7 %: its unshaped swing partly cancels
    # itself (ramp down against ramp up), so its % is of a small base; the family below is the
    # comparison with the paper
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


#: The operator's moves of the family: the stick to full in 0.25 .. 1.25 s, held 1 .. 3 s (the
#: paper's slewing move lasted "more than 3.5 s, including ramp up and ramp down phases").
RAMPS_S = (0.25, 0.5, 0.75, 1.0, 1.25)
CRUISES_S = (1.0, 2.0, 3.0)


@pytest.fixture(scope="module")
def families():
    return {name: residual_over_moves(load_scenario(name), RAMPS_S, CRUISES_S)
            for name in ("hydraulic", "hydraulic-valve", "hydraulic-compensated")}


def test_the_family_contains_the_scenarios_own_move(families, cases):
    # the scenarios' move is 0.4 m/s^2 to 0.5 m/s (a 1.25 s ramp) with 1 s cruise: the family's
    # row for it is the same two runs as run_scenario's
    for name, fam in families.items():
        row = int(np.nonzero((fam.ramp_s == 1.25) & (fam.cruise_s == 1.0))[0][0])
        res = cases[name]
        assert fam.shaped_deg[row] == pytest.approx(res.shaped.metrics.residual_deg, rel=1e-9)
        assert fam.unshaped_deg[row] == pytest.approx(res.unshaped_gated.metrics.residual_deg, rel=1e-9)
        fw = res.scenario.firmware
        assert table_bytes(fam.design, fw) == table_bytes(res.design, fw)


def test_dead_band_valve_over_the_operators_moves_is_in_the_papers_range(families):
    valve, ideal = families["hydraulic-valve"], families["hydraulic"]
    pct = valve.pct_of_family
    # the paper's hydraulic crane: about 10 % (first link) and 7 % (second) after shaping
    assert np.all((pct >= 6.0) & (pct <= 14.0)), pct
    assert np.all(pct > 1.5 * ideal.pct_of_family)
    # and the family's ratio is the summed swings' (recomputed), while single moves scatter
    # widely around it (the reason for a family)
    assert pct == pytest.approx(100 * valve.shaped_deg.sum(0) / valve.unshaped_deg.sum(0))
    per = valve.pct_per_move
    assert per.max() > 3 * pct.max() and per.min() < pct.min() / 3


def test_compensation_keeps_every_move_of_the_family_within_5_percent(families):
    comp, ideal = families["hydraulic-compensated"], families["hydraulic"]
    assert np.all(comp.pct_per_move <= 5.0), comp.pct_per_move.max(axis=0)
    assert np.all(ideal.pct_per_move <= 5.0), ideal.pct_per_move.max(axis=0)
    assert np.all(comp.pct_of_family < families["hydraulic-valve"].pct_of_family / 2)


def test_a_move_family_refuses_a_non_trapezoid_scenario():
    with pytest.raises(ValueError, match="trapezoid"):
        residual_over_moves(load_scenario("spurious-taps"), [0.5], [1.0])
