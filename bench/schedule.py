"""The scheduled family for a synthetic 1-10 m hoist (run by hand: `.venv/bin/python bench/schedule.py`).

The crane: f1 = sqrt(9.81 / L) / 2 pi, f2 = 2.6 f1 +- 10 % (every load), damping 0.01, the
default tick and tap limit of wire.json (5 ms, 32), a 4096-tick ring (last delay <= 4095), the
design defaults' Vtol (5 %) and insensitivity. Prints the
side by side of ``shapers.envelope_report`` (the family, one robust table unless
``--no-robust``, the mid-envelope table) and the process CPU time; ``--json`` its object.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != _HERE]
sys.path.insert(0, os.path.dirname(_HERE))

from host import wire  # noqa: E402
from host.design import DEFAULT_VTOL  # noqa: E402
from shapers import envelope_report  # noqa: E402

G_MPS2 = 9.81
RATIO_F2, RATIO_SPREAD = 2.6, 0.10


def f1_hz(length_m: float) -> float:
    return math.sqrt(G_MPS2 / length_m) / (2.0 * math.pi)


def bands_over(a_m: float, b_m: float) -> list[tuple[float, float, float]]:
    return [(f1_hz(b_m), f1_hz(a_m), 0.01),
            (RATIO_F2 * (1 - RATIO_SPREAD) * f1_hz(b_m), RATIO_F2 * (1 + RATIO_SPREAD) * f1_hz(a_m), 0.01)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--min-m", type=float, default=1.0)
    p.add_argument("--max-m", type=float, default=10.0)
    p.add_argument("--resolution-m", type=float, default=0.05)
    lpc_ring = next(int(b["ring_ticks"]) for b in wire.SPEC["boards"] if b["name"] == "LPC1768")
    p.add_argument("--max-delay-ticks", type=int, default=lpc_ring - 1,
                   help="last delay limit (default: the LPC1768's ring, wire.json boards, less one)")
    p.add_argument("--no-robust", action="store_true", help="skip the one robust table (the slowest design)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    t0 = time.process_time()
    r = envelope_report(bands_over, a.min_m, a.max_m, vtol=DEFAULT_VTOL, sample_time_s=wire.DEFAULT_TICK_US * 1e-6,
                        max_taps=wire.BUILD_MAX_TAPS,
                        max_delay_ticks=a.max_delay_ticks, resolution_m=a.resolution_m,
                        robust=not a.no_robust)
    print("\n".join(r.lines()))
    print(f"CPU {time.process_time() - t0:.1f} s")
    if a.json:
        print(json.dumps(r.to_dict()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
