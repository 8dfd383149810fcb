"""Closed loop with the real firmware (native build) and the multibody crane."""
import dataclasses
import json
import math

import numpy as np
import pytest

from hil.closed_loop import (joystick_samples, nominal_crane, real_crane, run_scenario, simulate)
from hil.firmware import accepted_input
from hil.design import design_bands, design_for_crane, load_saved_design
from hil.scenarios import load_scenario


@pytest.fixture(scope="module")
def trap():
    return run_scenario(load_scenario("paper-trapezoid"))


def test_unshaped_trapezoid_matches_the_checked_reference(trap):
    # errata: unshaped, the Table 1 crane is left swinging ~15.1 deg (link 1), 23.6 deg (link 2)
    r = trap.unshaped.metrics.residual_deg
    assert r[0] == pytest.approx(15.1, abs=0.3)
    assert r[1] == pytest.approx(23.6, abs=0.4)


def test_paper_trapezoid_target(trap):
    m = trap.shaped.metrics
    assert max(m.residual_pct) <= 5.0
    assert trap.passed
    # travel: the accepted input's own distance (sum of samples * tick), an independent figure;
    # the gate holds back the first qualify - 1 ticks of the ramp (39 ticks up to 0.156 m/s)
    acc = accepted_input(trap.shaped.input_q15, load_scenario("paper-trapezoid").firmware.qualify_ticks)
    assert m.travel_m == pytest.approx(acc.sum() / 32767 * 0.005, abs=2e-3)
    joy = trap.shaped.joystick_q15.astype(float)
    lost = joy[np.flatnonzero(joy)[0]:][:39].sum() / 32767 * 0.005
    assert m.travel_m == pytest.approx(1.5 - lost, abs=2e-3) and 0.01 < lost < 0.02
    # delay: qualify - 1 (+1 radio tick) at the start; the shaper's duration (+1) at the end:
    # the stop does not wait for the qualify time any more
    q_s = 0.2
    assert m.delay_start_s == pytest.approx(q_s - 0.005 + 0.005, abs=1e-9)
    assert m.delay_end_s == pytest.approx(trap.design.duration_s + 0.005, abs=0.006)


def test_firmware_output_is_the_convolution_of_its_accepted_input(trap):
    # independent reference: numpy convolution of the gated input (a run passes from its
    # qualify-th tick, computed here), no delay
    run, q = trap.shaped, trap.design.quantized
    u = run.input_q15.astype(np.int64)
    Q = load_scenario("paper-trapezoid").firmware.qualify_ticks
    run_len = np.zeros(u.size, dtype=np.int64)
    for k in range(u.size):
        run_len[k] = (run_len[k - 1] + 1 if k else 1) if u[k] else 0
    u = np.where(run_len >= Q, u, 0)
    h = np.zeros(int(q.delays_ticks[-1]) + 1, dtype=np.int64)
    h[q.delays_ticks] = q.gains_q
    y = np.convolve(u, h)[:u.size]
    want = (y + (1 << 14)) >> 15
    assert np.array_equal(run.command_q15.astype(np.int64), want)


@pytest.mark.parametrize("name", ["paper-trapezoid", "hydraulic"])
def test_design_is_the_projects_for_the_cranes_modes(name):
    sc = load_scenario(name)
    crane = nominal_crane(sc)
    d = design_for_crane(crane, sc.shaper)
    assert load_saved_design(crane, sc.shaper) is not None
    assert d.quantized.delays_ticks.size <= sc.shaper.max_taps
    from plant import amplitude_bands, linear_modes
    f = linear_modes(crane).frequencies_hz
    sweeps = amplitude_bands(crane, max_amplitude_deg=sc.shaper.max_amplitude_deg)
    half_i = sc.shaper.insensitivity / 2.0
    a = d.quantized.gains_q / 32768.0                 # what the device runs, Q15
    w_t = 2j * np.pi * d.quantized.delays_ticks * 0.005
    for (lo, hi), fm, (s_lo, s_hi) in zip(d.bands_hz, f, sweeps):
        # the amplitude band (the sweep from small to max swing, holding the linear mode),
        # widened on BOTH edges by half the insensitivity
        amp_lo, amp_hi = min(s_lo, s_hi, fm), max(s_lo, s_hi, fm)
        assert amp_lo < fm                            # large swing lowers the mode
        assert lo == pytest.approx((1.0 - half_i) * amp_lo, rel=1e-9)
        assert hi == pytest.approx((1.0 + half_i) * amp_hi, rel=1e-9)
        assert lo < amp_lo < fm <= amp_hi < hi
        # undamped residual vibration of the Q15 taps, summed directly (not shapers.vibration):
        # issue 2 allows a quantized grid design at most Vtol + 0.1 percentage point
        grid_hz = np.linspace(lo, hi, 4001)
        v = np.abs(np.exp(np.outer(grid_hz, w_t)) @ a)
        assert v.max() <= sc.shaper.vtol + 0.001


def test_mode_scaling_moves_both_modes_exactly():
    from plant import linear_modes
    base = linear_modes(nominal_crane(load_scenario("paper-trapezoid"))).frequencies_hz
    for name, s in (("modes-minus20", 0.8), ("modes-plus20", 1.2)):
        f = linear_modes(real_crane(load_scenario(name))).frequencies_hz
        assert f / base == pytest.approx([s, s], rel=1e-6)


@pytest.mark.parametrize("name", ["modes-minus20", "modes-plus20"])
def test_modes_off_by_20_percent(name):
    res = run_scenario(load_scenario(name))
    assert max(res.shaped.metrics.residual_pct) <= 10.0
    assert res.passed


def test_spurious_taps_do_not_move_the_trolley():
    res = run_scenario(load_scenario("spurious-taps"))
    assert np.all(res.shaped.command_q15 == 0)
    assert abs(res.shaped.metrics.travel_m) < 1e-9
    assert res.shaped.counters["spurious"] == 3
    assert abs(res.unshaped.metrics.travel_m) > 0.05     # the taps are real motion unqualified
    assert res.passed


@pytest.fixture(scope="module")
def link_loss():
    return run_scenario(load_scenario("link-loss"))


def test_link_loss_makes_a_shaped_stop_like_a_normal_one(link_loss):
    res = link_loss
    assert res.shaped.counters["link_losses"] == 1
    assert res.passed, res.checks
    # the watchdog's stop is exactly the shaped stop of a release in the same tick
    assert np.array_equal(res.shaped.command_q15, res.normal_stop.command_q15)
    # and far gentler than the unshaped (abrupt) stop of the same link loss
    assert max(res.shaped.metrics.residual_pct) < 10.0
    # the trolley stops long before the operator's release at 7.25 s
    v = res.shaped.trolley_v_mps
    t = res.shaped.t_s
    assert np.all(np.abs(v[t > 3.1 + res.design.duration_s + 0.05]) < 1e-6)


def _first_zero_after_motion(inp):
    k = int(np.flatnonzero(inp)[0])
    return k + int(np.flatnonzero(inp[k:] == 0)[0])


def test_link_loss_reference_stop_comes_from_the_scenario(link_loss):
    # outage from 3.0 s = send tick 600; link timeout 0.1 s = 20 ticks; the last sample
    # before it (sent in tick 599) reaches the firmware one tick later, in tick 600
    sc = link_loss.scenario
    assert (sc.radio.outages_s[0][0], sc.firmware.link_timeout_s) == (3.0, 0.1)
    assert link_loss.checks["watchdog_zero_tick"]["limit"] == 600 + 20 + 1
    assert link_loss.checks["watchdog_zero_tick"]["value"] == 600 + 20
    assert int(np.flatnonzero(link_loss.shaped.rx_sent_tick >= 0)[-1]) == 600
    # the reference's operator releases (first zero sample) in send tick 600 + 20 - 1; its
    # input falls to zero one radio tick later, where an on-time watchdog zeroes it
    ref = link_loss.normal_stop
    assert int(np.flatnonzero(ref.joystick_q15)[-1]) == 600 + 20 - 2
    assert _first_zero_after_motion(ref.input_q15) == 600 + 20
    assert _first_zero_after_motion(link_loss.shaped.input_q15) == 600 + 20


def test_a_late_watchdog_fails_the_link_loss_check(link_loss):
    # the firmware's table says 0.2 s (40 ticks) while the scenario specifies 0.1 s
    sc = load_scenario("link-loss")
    late = run_scenario(sc, design=link_loss.design,
                        table_firmware=dataclasses.replace(sc.firmware, link_timeout_s=0.2, qualify_ms=205))
    assert not late.passed
    wd = late.checks["watchdog_zero_tick"]
    assert (wd["value"], wd["limit"], wd["ok"]) == (600 + 40, 600 + 20 + 1, False)
    assert late.shaped.counters["link_losses"] == 1
    # (qualify 200 ms = 40 ticks: a 40-tick timeout is refused by validation, the scenario
    # runs it with a qualify time of 41 ticks)
    # the reference does not follow the faulty firmware: it is the scenario's stop
    assert np.array_equal(late.normal_stop.command_q15, link_loss.normal_stop.command_q15)
    assert not np.array_equal(late.shaped.command_q15, link_loss.normal_stop.command_q15)


def test_link_loss_has_no_end_delay(link_loss):
    # the watchdog stopped the move while the operator held the stick to 7.25 s: there is
    # no release to measure the shaper's delay from (it used to read -3.49 s)
    from hil.cli import _clean, _metrics_json, _summary_line
    assert math.isnan(link_loss.shaped.metrics.delay_end_s)
    doc = _clean(_metrics_json(link_loss))
    assert doc["delay_end_s"] is None and doc["shaped"]["delay_end_s"] is None
    assert _summary_line(link_loss).split()[12] == "-"
    # the normal stop is a real release: the shaper + one radio tick after it (no qualify)
    ref = link_loss.normal_stop.metrics.delay_end_s
    assert ref == pytest.approx(link_loss.design.duration_s + 0.005, abs=1e-9)
    assert doc["normal_stop"]["delay_end_s"] == pytest.approx(ref)


def test_random_loss_is_deterministic_and_still_shaped():
    sc = load_scenario("loss-30")
    sc = sc.with_changes(duration_s=6.0)
    d = design_for_crane(nominal_crane(sc), sc.shaper)
    a = simulate(sc, d)
    b = simulate(sc, d)
    assert np.array_equal(a.command_q15, b.command_q15)
    assert np.array_equal(a.theta_deg, b.theta_deg)
    # a different seed loses other samples
    c = simulate(sc.with_changes(seed=sc.seed + 1), d)
    assert not np.array_equal(a.input_q15, c.input_q15)
    # 30 % of the samples lost: the firmware saw fewer radio samples than ticks
    assert 0.6 * sc.n_ticks < a.counters["radio_samples"] < 0.8 * sc.n_ticks


def test_direct_transport_equals_radio_without_loss_up_to_one_tick():
    sc = load_scenario("paper-trapezoid").with_changes(duration_s=5.0)
    d = design_for_crane(nominal_crane(sc), sc.shaper)
    radio = simulate(sc, d)
    direct = simulate(sc.with_changes(radio=dataclasses.replace(sc.radio, transport="direct")), d)
    assert np.array_equal(radio.command_q15[1:], direct.command_q15[:-1])


def test_hydraulic_preset_runs_with_its_own_shaper():
    res = run_scenario(load_scenario("hydraulic"))
    assert res.design.bands_hz != design_bands(nominal_crane(load_scenario("paper-trapezoid")),
                                               load_scenario("paper-trapezoid").shaper)
    assert max(res.shaped.metrics.residual_pct) <= 10.0


def test_cli_run_json_and_outputs(tmp_path, capsys):
    from hil.cli import main
    rc = main(["run", "paper-trapezoid", "--json", "-o", str(tmp_path)])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert len(doc["residual_pct"]) == len(doc["residual_deg"]) == 2     # link 1, link 2
    for pct, deg in zip(doc["residual_pct"], doc["residual_deg"]):
        assert pct <= 5.0 and deg > 0
    assert doc["residual_deg"] == doc["shaped"]["residual_deg"]
    # the shaped run's percentages are of the gated unshaped run's figures, link by link
    assert doc["residual_pct"] == pytest.approx([100 * s / u for s, u in zip(doc["residual_deg"],
                                                                              doc["unshaped_gated"]["residual_deg"])])
    assert (tmp_path / "shaped.csv").read_text().splitlines()[0].startswith("t_s,")
    assert (tmp_path / "paper-trapezoid.png").stat().st_size > 10000
    assert main(["run", "no-such-scenario"]) == 2


@pytest.mark.parametrize("name", ["paper-trapezoid", "hydraulic"])
def test_stored_design_is_what_the_chain_designs_now(name):
    # hil/designs/ caches host.design.design's result; re-design and compare tap
    # for tap (if this fails after a change in plant, shapers or host, run
    # `python -m hil design`)
    from hil.design import design_fresh
    sc = load_scenario(name)
    crane = nominal_crane(sc)
    fresh = design_fresh(crane, sc.shaper)
    stored = load_saved_design(crane, sc.shaper)
    assert stored is not None
    assert np.array_equal(fresh.quantized.delays_ticks, stored.quantized.delays_ticks)
    assert np.array_equal(fresh.quantized.gains_q, stored.quantized.gains_q)
    assert np.ravel(fresh.bands_hz) == pytest.approx(np.ravel(stored.bands_hz), rel=1e-9)
    assert max(fresh.shaper.worst_v) <= sc.shaper.vtol + 1e-9


def test_cli_run_with_a_shaper_file(tmp_path, capsys):
    from shapers import zvd, convolve
    from hil.cli import main
    f = tmp_path / "zz.json"
    f.write_text(convolve(zvd(1.1007), zvd(2.8163)).to_json())
    rc = main(["run", "paper-trapezoid", "--shaper", str(f), "--json", "-o", str(tmp_path / "o")])
    doc = json.loads(capsys.readouterr().out)
    assert doc["design"]["label"] == "zz"
    assert len(doc["design"]["table"]["delays_ticks"]) == 9
    assert rc == (0 if doc["passed"] else 1)   # exit code follows the targets
    assert all(pct < 100 for pct in doc["residual_pct"])
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["run", "paper-trapezoid", "--shaper", str(bad)]) == 2
