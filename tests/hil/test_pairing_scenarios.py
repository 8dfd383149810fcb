"""The HIL scenarios of issue 13's pairing: rogue-transmitter and replay, their file keys, and a
negative control showing their targets can fail (a forger copying the paired address drives)."""
from __future__ import annotations

import pytest

from hil import closed_loop
from hil.closed_loop import check_targets, run_scenario
from hil.firmware import REMOTE64
from hil.scenarios import load_scenario, parse_scenario


def test_files_parse():
    r = load_scenario("rogue-transmitter")
    assert r.radio.rogue_s == ((0.0, 4.0),) and not r.radio.rogue_broadcast and r.targets.travel_m_max == 0.0
    p = load_scenario("replay")
    assert p.radio.replay_s == ((0.5, 4.5, 6.0),) and p.targets.still_after_s == 7.0


@pytest.mark.parametrize("text,word", [
    ('name = "x"\n[radio]\nreplay_s = [[2.0, 1.0, 3.0]]\n', "replay_s"),
    ('name = "x"\n[radio]\nreplay_s = [[1.0, 2.0, 1.5]]\n', "replay_s"),
    ('name = "x"\n[radio]\nrogue_s = [[2.0, 1.0]]\n', "rogue_s"),
    ('name = "x"\n[radio]\ntransport = "direct"\nrogue_s = [[0.0, 1.0]]\n', "rogue_s"),
    ('name = "x"\n[targets]\nstill_after_s = -1\n', "still_after_s"),
])
def test_bad_keys_are_one_line(text, word):
    with pytest.raises(ValueError, match=word):
        parse_scenario(text)


def test_rogue_and_replay_scenarios_pass():
    for name in ("rogue-transmitter", "replay"):
        res = run_scenario(load_scenario(name))
        checks = check_targets(res)
        assert checks and all(c["ok"] for c in checks.values()), (name, checks)
        if name == "rogue-transmitter":
            assert res.shaped.counters["radio_foreign"] >= 790 and res.shaped.counters["radio_samples"] > 0
        else:
            assert res.shaped.counters["radio_stale"] >= 790


def test_a_forger_with_the_paired_address_is_not_stopped(monkeypatch):
    """What pairing without AES does not protect: a transmitter that copies the paired remote's
    64-bit address and sends a newer session drives the crane - the rogue scenario's target then
    fails (so the target is not vacuous)."""
    monkeypatch.setattr(closed_loop, "ROGUE64", REMOTE64)
    res = run_scenario(load_scenario("rogue-transmitter"))
    checks = check_targets(res)
    assert not checks["travel_m"]["ok"] and checks["command_q15"]["value"] > 0
