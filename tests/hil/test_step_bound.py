"""hil.e2e_envelope.step_bound_q15, the main job's "no step above one table's" check, against the
table set's reference output (hil.firmware.reference_set_output) under random table switching."""
from __future__ import annotations

import numpy as np
import pytest

from hil.e2e_envelope import step_bound_q15
from hil.firmware import reference_set_output


def _tables(rng: np.random.Generator, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for _ in range(count):
        n = int(rng.integers(2, 8))
        delays = np.concatenate([[0], np.sort(rng.choice(np.arange(1, 60), n - 1, replace=False))])
        cuts = np.sort(rng.choice(np.arange(1, 32768), n - 1, replace=False))
        gains = np.diff(np.concatenate([[0], cuts, [32768]]))
        out.append((delays, gains))
    return out


@pytest.mark.parametrize("seed", range(20))
def test_no_switching_pattern_steps_above_the_bound(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tables = _tables(rng, 3)
    n = 400
    # a stick moved in a staircase of same-sign steps a few ticks apart (or a loaded host's late
    # samples): parts of different changes land on one tick and add up
    dx = np.zeros(n, dtype=np.int64)
    at = 5 + np.cumsum(rng.integers(1, 15, 8))
    dx[at] = rng.integers(1000, 4096, 8)
    accepted = np.cumsum(dx) * int(rng.choice([-1, 1]))
    index = np.repeat(rng.integers(0, 3, n // 20), 20)           # a switch every 20 ticks at most
    y = reference_set_output(accepted, [(d.tolist(), g.tolist()) for d, g in tables], index)
    steps = np.abs(np.diff(np.concatenate([[0], y])))
    assert steps.max() <= step_bound_q15(accepted, tables)


def test_an_isolated_change_gives_one_tables_step_and_it_is_reached() -> None:
    tables = [(np.array([0, 30]), np.array([12000, 20768])), (np.array([0, 10, 45]), np.array([8000, 22000, 2768]))]
    accepted = np.zeros(300, dtype=np.int64)
    accepted[20:150] = 30000                         # on, then off after longer than any table
    bound = step_bound_q15(accepted, tables)
    assert bound == pytest.approx(22000 * 30000 / 32768 + 1)
    y = reference_set_output(accepted, [(d.tolist(), g.tolist()) for d, g in tables], np.ones(300, dtype=int))
    assert np.abs(np.diff(y)).max() >= bound - 2     # table 1 alone reaches it within rounding
