"""plant.actuator: the valve model against hand-computed responses."""
import math

import numpy as np
import pytest

from plant import preset
from plant.actuator import IDEAL, Actuator, actuator_from_dict
from plant.description import crane_from_dict

DT = 0.005


def test_ideal_passes_the_command_unchanged():
    u = np.linspace(-1, 1, 41)
    assert IDEAL.is_ideal and np.array_equal(IDEAL.respond(u, DT), u)


def test_dead_band_side_gains_and_saturation():
    a = Actuator(deadband_pos_frac=0.1, deadband_neg_frac=0.2, gain_pos=0.8, gain_neg=1.2, saturation_frac=0.9)
    s = np.array([0.0, 0.1, 0.1 + 0.45, 1.0, -0.2, -0.6, -1.0])
    want = [0.0, 0.0, 0.8 * 0.45 / 0.9, 0.8, 0.0, 1.2 * -0.4 / 0.8, -0.9]
    assert a.static_flow(s) == pytest.approx(want)


def test_rate_limit_on_the_spool():
    a = Actuator(rate_limit_fps=10.0)      # 0.05 of travel per 5 ms step
    out = a.respond(np.ones(30), DT)
    assert out[:20] == pytest.approx(0.05 * np.arange(1, 21))
    assert np.all(out[20:] == 1.0)


def test_hysteresis_play():
    a = Actuator(hysteresis_frac=0.1)       # the spool lags the command by 0.05 each way
    out = a.respond(np.array([0.04, 0.2, 0.2, 0.16, 0.1, 0.0]), DT)
    assert out == pytest.approx([0.0, 0.15, 0.15, 0.15, 0.15, 0.05])


def test_first_and_second_order_lag_step_responses():
    n = 200
    t = DT * np.arange(1, n + 1)
    first = Actuator(lag_order=1, lag_tau_s=0.05).respond(np.ones(n), DT)
    assert first == pytest.approx(1.0 - np.exp(-t / 0.05), abs=1e-12)
    w, z = 2 * math.pi * 4.0, 0.5
    second = Actuator(lag_order=2, lag_hz=4.0, lag_zeta=z).respond(np.ones(n), DT)
    wd = w * math.sqrt(1 - z * z)
    ref = 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    assert second == pytest.approx(ref, abs=1e-12)


@pytest.mark.parametrize("table,word", [
    ({"deadband_pos_frac": 0.6}, "deadband_pos_frac"), ({"gain_neg": 0.0}, "gain_neg"),
    ({"rate_limit_fps": -1.0}, "rate_limit_fps"), ({"hysteresis_frac": 0.5}, "hysteresis_frac"),
    ({"lag_order": 1}, "lag_tau_s"), ({"lag_order": 2, "lag_hz": 1.0, "lag_zeta": 0.0}, "lag_hz"),
    ({"lag_order": 1.0}, "lag_order"), ({"bogus": 1}, "bogus"), ({"gain_pos": "1"}, "gain_pos"),
])
def test_bad_actuator_tables_are_refused(table, word):
    with pytest.raises(ValueError, match=word):
        actuator_from_dict(table)


def test_crane_file_actuator_and_presets():
    c = crane_from_dict({"link1": {"length_m": 1.0, "cable": True},
                         "link2": {"length_m": 0.5, "com_m": 0.25, "mass_kg": 2.0, "inertia_kgm2": 0.04},
                         "actuator": {"deadband_pos_frac": 0.1, "lag_order": 1, "lag_tau_s": 0.02}})
    assert c.actuator.deadband_pos_frac == 0.1 and c.actuator.lag_tau_s == 0.02
    assert preset("fmi").actuator.is_ideal                      # stays ideal
    h = preset("hydraulic").actuator
    assert 0.05 <= h.deadband_pos_frac <= 0.2 and 0.05 <= h.deadband_neg_frac <= 0.2
    assert "actuator" not in repr(preset("hydraulic"))         # the design cache key is unchanged


def test_rate_limit_both_ways_below_saturation():
    # half travel: the spool's slew shows before the flow saturates (at full travel the clip
    # at saturation_frac hides an overshoot of the spool)
    a = Actuator(rate_limit_fps=10.0)      # 0.05 a step
    u = np.r_[np.full(20, 0.5), np.full(40, -0.5)]
    out = a.respond(u, DT)
    want = np.r_[0.05 * np.arange(1, 11), np.full(10, 0.5), 0.5 - 0.05 * np.arange(1, 21), np.full(20, -0.5)]
    assert out == pytest.approx(want, abs=1e-12)


def test_lags_of_a_varying_input_match_scipys_zoh_discretisation():
    # an independent discretisation (scipy.signal.cont2discrete, zero-order hold) of the same
    # transfer functions, driven by a command that is not a unit step
    from scipy import signal
    u = np.r_[np.linspace(0, 0.7, 40), np.full(40, 0.7), np.linspace(0.7, -0.3, 60)]
    for act, (num, den) in (
            (Actuator(lag_order=1, lag_tau_s=0.03), ([1.0], [0.03, 1.0])),
            (Actuator(lag_order=2, lag_hz=3.0, lag_zeta=0.3),
             ([(2 * math.pi * 3.0) ** 2], [1.0, 2 * 0.3 * 2 * math.pi * 3.0, (2 * math.pi * 3.0) ** 2]))):
        bd, ad, _ = signal.cont2discrete((num, den), DT, method="zoh")
        # the model's output at the end of step k includes step k's command: one step ahead of
        # the discrete filter's y[k] = f(u[k-1], ...)
        ref = signal.lfilter(np.ravel(bd), ad, np.r_[u, 0.0])[1:]
        assert act.respond(u, DT) == pytest.approx(ref, abs=1e-9), act


@pytest.mark.parametrize("table", [{"deadband_pos_frac": 0.5, "deadband_neg_frac": 0.5},
                                   {"hysteresis_frac": 0.2}])
def test_the_bounds_are_inclusive(table):
    actuator_from_dict(table)


@pytest.mark.parametrize("table,word", [
    ({"lag_order": 2, "lag_hz": 0.0, "lag_zeta": 0.5}, "lag_hz"),
    ({"lag_order": True, "lag_tau_s": 0.1}, "lag_order"),
])
def test_more_bad_actuator_tables_are_refused(table, word):
    with pytest.raises(ValueError, match=word):
        actuator_from_dict(table)
