"""The bay crane's envelope in the loop (run by hand: `.venv/bin/python bench/envelope.py`).

Issue 14's targets for the ``bay`` preset (1-10 m hoist rope, a 60 kg hook, the empty sling, a
1 t crate and a 2 t beam; plant/presets/bay.toml), each figure printed beside its target:

- the family (``host.family.design_crane_family`` on the LPC1768's limits from wire.json: tick,
  taps, its 4096-tick ring, 16 tables) at every point of a 5 x 3 rope-length x load grid, a
  3 m travel: residual <= 5 % of unshaped; with every mode 10 % low and 10 % high: <= 10 %;
- the one table designed at mid-envelope (5.5 m, every load) at the same points: failing at
  the envelope's ends (its residual printed);
- hoisting while travelling: lowering 2 m -> 8 m during a 10 m travel, and raising back:
  residual <= 5 %, the table following the rope, the travel within 0.5 % of each increment's
  closed form with its own table (``hil.envelope.expected_travel_m``), no output step above
  what one table makes, the final output exactly 0;
- a rope sensor fault mid-move (the 4-20 mA loop breaks at 8 s of a 10 m travel): the robust
  table's shaped stop, its residual beside the robust table's predicted V at that length.

The firmware is the native library built with the LPC1768's ring (``hil.firmware.build_library(4096)``).
``--quick`` runs 3 x 3 points without the mode errors. ``--json FILE`` writes every figure.
The design takes about 3 minutes of CPU; the runs about as long again.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != _HERE]
sys.path.insert(0, os.path.dirname(_HERE))

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402

import plant  # noqa: E402
from hil import envelope as he  # noqa: E402
from hil.firmware import build_library  # noqa: E402
from hil.e2e_envelope import HOIST_HOLD_S  # noqa: E402
from host import table as tb  # noqa: E402
from host.design import DEFAULT_INSENSITIVITY, DEFAULT_LINK_TIMEOUT_MS, DEFAULT_QUALIFY_MS, DEFAULT_VTOL  # noqa: E402
from host.family import DEFAULT_ENVELOPE_AMPLITUDE_DEG, crane_bands_over, design_crane_family  # noqa: E402
from shapers import design_table, envelope_worst, widen_bands  # noqa: E402

MAX_AMPLITUDE_DEG = DEFAULT_ENVELOPE_AMPLITUDE_DEG


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="3 x 3 points, no mode errors")
    p.add_argument("--json", help="write the figures to this file")
    args = p.parse_args()
    crane = plant.preset("bay")
    env = crane.envelope
    tick_us, max_taps, ring, max_tables = he.lpc1768_limits()
    os.environ["CRANE_FW_LIB"] = str(build_library(ring))     # hil.firmware loads this library (the board's ring)
    t0 = time.process_time()
    fd = design_crane_family(crane, tick_us=tick_us, max_taps=max_taps, ring_ticks=ring, max_tables=max_tables,
                             vtol=DEFAULT_VTOL, insensitivity=DEFAULT_INSENSITIVITY,
                             max_amplitude_deg=MAX_AMPLITUDE_DEG, qualify_ms=DEFAULT_QUALIFY_MS,
                             link_timeout_ms=DEFAULT_LINK_TIMEOUT_MS)
    design_cpu = time.process_time() - t0
    over = crane_bands_over(crane, max_amplitude_deg=MAX_AMPLITUDE_DEG)
    mid = 0.5 * (env.length_min_m + env.length_max_m)
    q_mid = design_table(widen_bands(over(mid, mid), DEFAULT_INSENSITIVITY), vtol=DEFAULT_VTOL,
                         sample_time_s=tick_us * 1e-6, max_taps=max_taps, max_delay_ticks=ring - 1)
    mid_img = tb.encode_table(q_mid.delays_ticks.tolist(), q_mid.gains_q.tolist(), qualify_ticks=fd.qualify_ticks,
                              link_timeout_ticks=fd.link_timeout_ticks, sample_period_us=tick_us, sequence=1)
    img = fd.encode(1)
    out: dict = {"family": fd.to_dict(), "design_cpu_s": design_cpu, "mid_table_s": q_mid.duration_ticks * tick_us / 1e6}
    print(f"family: {len(fd.family.segments)} tables, breakpoints {[round(b, 2) for b in fd.family.breakpoints_m]} m, "
          f"durations {[round(s.duration_s, 2) for s in fd.family.segments]} s; design {design_cpu:.0f} s CPU")
    print(f"mid-envelope table ({mid:g} m, every load): {q_mid.duration_ticks * tick_us / 1e6:.2f} s, "
          f"{q_mid.n_taps} taps")

    def compare(tables, mv, source="COMMAND", design=fd):
        return he.compare(crane, tables, mv, qualify_ticks=design.qualify_ticks,
                          link_timeout_ticks=design.link_timeout_ticks, tick_us=tick_us, rope_source=source)

    scales = (1.0,) if args.quick else (1.0, 0.9, 1.1)
    n_len = 3 if args.quick else 5
    grid = []
    t1 = time.process_time()
    print(f"\n{'point':34} {'family %':>9} {'target':>7} {'mid table %':>12}")
    for mv in he.envelope_grid(crane, n_len, travel_m=3.0, mode_scales=scales):
        c = compare({"family": img, "mid": mid_img}, mv)
        fam, mid_r = c.residual_pct("family"), c.residual_pct("mid")
        target = 5.0 if mv.mode_scale == 1.0 else 10.0
        grid.append({"label": mv.label, "length_m": mv.length_m, "load": mv.load, "mode_scale": mv.mode_scale,
                     "family_pct": fam, "mid_pct": mid_r, "target_pct": target, "ok": fam <= target})
        print(f"{mv.label:34} {fam:9.2f} {target:7.1f} {mid_r:12.2f}{'' if fam <= target else '  MISSED'}")
    out["grid"] = grid
    ends = [g["mid_pct"] for g in grid if g["mode_scale"] == 1.0 and g["length_m"] in (env.length_min_m, env.length_max_m)]
    print(f"mid-envelope table at the envelope's ends: worst {max(ends):.1f} % (the family: "
          f"{max(g['family_pct'] for g in grid if g['mode_scale'] == 1.0 and g['length_m'] in (env.length_min_m, env.length_max_m)):.1f} %)")

    mu = he.mean_delays_s(fd.family)
    gains = max(int(s.quantized.gains_q.max()) for s in fd.family.segments)
    hoists = []
    longest = max(s.duration_s for s in fd.family.segments)
    start = 0.5 + fd.qualify_ticks * tick_us * 1e-6 + longest + 0.5
    print(f"\n{'hoist move (10 m travel)':34} {'res. %':>7} {'target':>7} {'tables':>10} {'travel m':>9} "
          f"{'expected':>9} {'err %':>6} {'step/bound':>11}")
    for mv in he.hoist_moves(crane, "crate-1t", travel_m=crane.full_speed_mps * HOIST_HOLD_S, hoist_start_s=start,
                             hoist_time_s=HOIST_HOLD_S - start - 2.0):
        c = compare({"family": img}, mv)
        r = c.runs["family"]
        sw = he.switching(r)
        exp = he.expected_travel_m(r, mu, crane.full_speed_mps, fd.qualify_ticks)
        err = 100.0 * abs(r.metrics.travel_m - exp) / abs(exp)
        dx = int(np.abs(np.diff(np.concatenate([[0], r.input_q15.astype(np.int64)]))).max())
        bound = gains * dx / tb.GAIN_ONE_Q15 + 1
        lo, hi = mv.length_m, float(r.length_m[-1])
        hoists.append({"label": f"{lo:g} m -> {hi:g} m", "residual_pct": r.residual_pct(), "switching": sw,
                       "travel_m": r.metrics.travel_m, "expected_travel_m": exp, "travel_error_pct": err,
                       "step_bound_q15": bound, "final_output_q15": int(r.command_q15[-1])})
        print(f"{lo:g} m -> {hi:g} m, crate-1t{'':17} {r.residual_pct():7.2f} {5.0:7.1f} {str(sw['tables']):>10} "
              f"{r.metrics.travel_m:9.3f} {exp:9.3f} {err:6.3f} {sw['largest_step']:5d}/{bound:5.0f}")
    out["hoist"] = hoists

    fields = {**he.adc_calibration(env.length_min_m, env.length_max_m), "hysteresis_mm": 50}
    adc = dataclasses.replace(fd, rope_source="ADC", set_fields=fields)
    mv = he.Move(length_m=6.0, load="beam-2t", travel_m=10.0, fault_s=8.0)
    c = compare({"family": adc.encode(1)}, mv, source="ADC", design=adc)
    r = c.runs["family"]
    q_rob = fd.family.segments[fd.robust_index].quantized
    predicted = 100.0 * envelope_worst(q_rob, over, mv.length_m, mv.length_m)[0]
    out["fault"] = {"label": mv.label, "residual_pct": r.residual_pct(), "robust_index": fd.robust_index,
                    "predicted_v_pct": predicted, "tables": sorted(set(r.table_index.tolist()))}
    print(f"\nrope loop broken at 8 s of a 10 m travel ({mv.label}): stop with table {fd.robust_index}, "
          f"residual {r.residual_pct():.2f} % of an abrupt stop (its V at {mv.length_m:g} m: {predicted:.2f} %)")
    print(f"runs: {time.process_time() - t1:.0f} s CPU")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
