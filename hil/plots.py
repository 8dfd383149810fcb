"""Figures like the paper's Figs. 23 and 26: link angles of the unshaped and shaped runs.

One PNG per scenario (matplotlib, Agg backend): three stacked panels sharing
the time axis - the trolley command (m/s) of each run with the operator's
joystick, link 1 angle and link 2 angle (deg) - the unshaped run dashed, the
project's shaper solid, extra shapers dash-dotted, the normal-stop reference
(link-loss scenario) dotted.

Example::

    >>> from hil.closed_loop import run_scenario
    >>> from hil.scenarios import load_scenario
    >>> _ = plot_scenario(run_scenario(load_scenario("paper-trapezoid")), "/tmp/trap.png")
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

_STYLES = {"unshaped": dict(ls="--", color="tab:red", lw=1.2),
           "shaped": dict(ls="-", color="tab:blue", lw=1.5),
           "extra": dict(ls="-.", color="tab:purple", lw=1.2),
           "normal stop": dict(ls=":", color="tab:green", lw=1.5)}


def plot_scenario(res, path: str | Path) -> Path:
    """Write the figure of a :class:`hil.closed_loop.ScenarioResult` to ``path`` (PNG)."""
    sc = res.scenario
    runs = [(res.unshaped, "unshaped"), (res.shaped, "shaped")]
    runs += [(r, "extra") for r in res.extra]
    if res.normal_stop is not None:
        runs.append((res.normal_stop, "normal stop"))
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    full = res.shaped.full_speed_mps
    axes[0].plot(res.shaped.t_s, res.shaped.joystick_q15 / 32767.0 * full, color="0.6", lw=1,
                 label="joystick")
    for run, kind in runs:
        style = _STYLES[kind]
        m = run.metrics
        if kind == "shaped":
            name = f"{res.design.label} ({res.design.quantized.delays_ticks.size} taps)"
        else:
            name = run.label
        extra = ""
        if m is not None and m.residual_pct is not None and kind != "unshaped":
            extra = f": residual {m.residual_pct[0]:.1f} % / {m.residual_pct[1]:.1f} %"
        elif m is not None:
            extra = f": residual {m.residual_deg[0]:.1f} / {m.residual_deg[1]:.1f} deg"
        axes[0].plot(run.t_s, run.velocity_cmd_mps, label=name, **style)
        axes[1].plot(run.t_s, run.theta_deg[:, 0], label=name + extra, **style)
        axes[2].plot(run.t_s, run.theta_deg[:, 1], label=name, **style)
    axes[0].set_ylabel("trolley command (m/s)")
    axes[1].set_ylabel("link 1 angle (deg)")
    axes[2].set_ylabel("link 2 angle (deg)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[1].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"{sc.name}: firmware in the loop, {sc.crane.label} crane"
                 + (f", modes x{sc.crane.mode_scale:g}" if sc.crane.mode_scale != 1 else ""))
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
