"""Campaign throughput on one core (run by hand: `.venv/bin/python bench/campaign.py`; not CI).

Issue 17's target: one core does at least 100 runs of 20 s per second. Prints, side by side,
for the same runs of a campaign over the bay crane's envelope (every factor random: rope,
load, +-10 % modes, the operator profiles, 0-30 % loss in bursts, 0-2 ticks of latency;
each run is the design's firmware and the one-tap reference, two devices and two cranes):

- the one-run loop: ``hil.closed_loop.simulate`` as the scenarios run (the firmware ticked
  from Python, the body-coordinate crane ``plant.MultibodyCrane`` stepped per tick), for one
  device and one crane, so a campaign run costs twice that;
- the campaign's single-run path (``hil.campaign.run_one``: the firmware and the minimal
  crane ``plant.batch.MinimalCrane`` a tick at a time);
- the batched path (``hil.campaign.run_chunk``: one C call per device, every crane of the
  chunk in one compiled call), with where its time goes;
- the campaign's plant against the body-coordinate model on one run (largest angle difference).

A two-tap table stands in for the design (the cost does not depend on the taps' values; a
family costs the same per tick). ``--runs N`` sets the batch (default 200).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

# This file is named like nothing it measures, but keep bench/ off the import path as the others do.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from hil import campaign as cp  # noqa: E402

SPEC = {"name": "bench", "crane": "bay", "seed": 1, "duration_s": 20.0,
        "table": {"delays_ticks": [0, 150], "gains_q15": [16384, 16384]},
        "factors": {"mode_scale": {"dist": "uniform", "low": 0.9, "high": 1.1},
                    "loss": {"dist": "uniform", "low": 0.0, "high": 0.3},
                    "burst_frames": {"dist": "uniform", "low": 1.0, "high": 4.0},
                    "latency_ticks": {"dist": "integers", "low": 0, "high": 2}}}


def clocks() -> tuple[float, float]:
    """(wall, this process's CPU) seconds: on a shared machine the CPU time is what one core
    gave; the wall time is what the run waited."""
    return time.perf_counter(), time.process_time()


def per_run(t0: tuple[float, float], runs: int) -> tuple[float, float]:
    w, c = clocks()
    return (w - t0[0]) / runs, (c - t0[1]) / runs


def row(label: str, wall_cpu: tuple[float, float], note: str = "") -> str:
    w, c = wall_cpu
    return f"  {label:56}: {w * 1e3:8.2f} ms {1 / w:8.1f} runs/s wall | {c * 1e3:8.2f} ms {1 / c:8.1f} runs/s CPU{note}"


def one_run_loop_s() -> tuple[float, float]:
    """(wall, CPU) seconds of one 20 s hil.closed_loop.simulate (one device, the multibody crane)."""
    from hil.closed_loop import nominal_crane, simulate
    from hil.design import design_for_crane
    from hil.scenarios import load_scenario

    sc = load_scenario("paper-trapezoid").with_changes(duration_s=20.0)
    sc = sc.with_changes(radio=dataclasses.replace(sc.radio, transport="direct"))
    d = design_for_crane(nominal_crane(sc), sc.shaper)
    simulate(sc.with_changes(duration_s=4.0), d)
    t0 = clocks()
    for _ in range(3):
        simulate(sc, d)
    return per_run(t0, 3)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    args = p.parse_args()
    spec = cp.spec_from_dict({**SPEC, "runs": max(args.runs, 10)})
    design = cp.prepare_design(spec)
    cp.run_chunk(spec, design, [0])                        # compile / load the numba kernels
    loop = one_run_loop_s()
    t0 = clocks()
    single = [cp.run_one(spec, design, i) for i in range(5)]
    single_s = per_run(t0, 5)
    phases: dict[str, float] = {}
    t0 = clocks()
    rows = cp.run_chunk(spec, design, range(spec.runs), timings=phases)
    batch_s = per_run(t0, spec.runs)
    assert all(a == b or (a != a and b != b) for r, s in zip(rows, single) for a, b in zip(r.values(), s.values()))
    print(f"20 s runs on one core ({spec.runs} runs of the bay envelope, each = design + unshaped reference):")
    print(row("one-run loop, hil.closed_loop.simulate x2 (multibody)", (2 * loop[0], 2 * loop[1])))
    print(row("campaign single-run path, run_one (tick by tick)", single_s))
    print(row("campaign batched path, run_chunk", batch_s, "  (target >= 100 runs/s)"))
    total = sum(phases.values())
    print("  batched wall time per run: " + ", ".join(f"{k} {v / spec.runs * 1e3:.2f} ms ({100 * v / total:.0f} %)"
                                                      for k, v in phases.items()))
    # the campaign's plant against the body-coordinate model on run 0's commands
    from plant import MultibodyCrane
    from plant.batch import crane_parameters, drive_many

    ri = cp.run_inputs(spec, design, spec.crane(), 0)
    fw = cp._device(design, False, ri.rope_adc)
    v = fw.tick_many(ri.firmware_in).astype(float) * (ri.full_speed_mps / 32767.0)
    mb = MultibodyCrane(ri.crane)
    mb.reset()
    th_mb = np.zeros((v.size, 2))
    for k, u in enumerate(v):
        mb.step(float(u), 0.005)
        th_mb[k] = mb.theta_deg
    _, th = drive_many(crane_parameters([ri.crane]), v[None, :], 0.005, spec.plant_step_s)
    print(f"  campaign plant (step {spec.plant_step_s * 1e3:g} ms) vs multibody (1 ms): largest angle "
          f"difference {np.abs(th[0] - th_mb).max():.2e} deg of a {np.abs(th_mb).max():.2f} deg peak")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
