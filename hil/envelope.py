"""Firmware in the loop over a crane's operating envelope (issue 14).

The firmware (the native shared library, as every HIL run) runs a table set, the scheduled
family of ``host.family``, while the multibody crane (``plant.MultibodyCrane``) travels, and
hoists (the hoisted length L(t) of ``plant.hoist_profile``; the hoist drive is not shaped, the
operator works it apart). The rope length reaches the board as the set says: ``COMMAND`` (a
PLC posts ``ROPE_LENGTH`` every :data:`ROPE_UPDATE_TICKS` ticks) or ``ADC`` (the 4-20 mA
encoder loop across the shunt of ``docs/real-board.md``, read every tick). A run is one
:class:`Move`: a rope length and a load at the start, a travel, optional hoisting, optional
mode error (the real crane's modes ``mode_scale`` times the design's) and an optional rope
sensor fault (the loop breaks: below NAMUR NE 43's 3.6 mA).

Residuals are % of the same move with the one-tap table through the same gate (the
convention of ``hil.closed_loop``). :func:`envelope_grid`, :func:`hoist_moves`,
:func:`rope_fault_move` and :func:`switching` build the issue's cases; ``bench/envelope.py``
runs them for the ``bay`` preset and prints the figures beside the issue's targets, and
``tests/hil/test_envelope_hil.py`` checks them on a small envelope.

Example
-------
>>> m = Move(length_m=2.0, load="empty", travel_m=1.0)
>>> n_ticks(m, full_speed_mps=0.5)
5100
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from hil.metrics import RunMetrics, relative_to, run_metrics
from hil.scenarios import TICK_S
from host import wire

#: A PLC posts the rope length (``ROPE_LENGTH``) this often, ticks (20 ms at 5 ms).
ROPE_UPDATE_TICKS = 4
#: The rope-length loop of docs/real-board.md: 4-20 mA (wire.json ``rope``) across a 150 ohm shunt
#: into the LPC1768's 12-bit ADC with its 3.3 V reference.
SHUNT_OHM = 150.0
ADC_VREF_V = 3.3
ADC_FULL_SCALE = int(wire.SPEC["rope"]["adc_max_lsb"])
LOOP_MIN_MA = float(wire.SPEC["rope"]["loop_min_ma"])
LOOP_MAX_MA = float(wire.SPEC["rope"]["loop_max_ma"])
#: What a broken loop reads, mA (NAMUR NE 43: below 3.6 mA is a sensor fault).
BROKEN_LOOP_MA = 2.0


def lpc1768_limits() -> tuple[int, int, int, int]:
    """(tick_us, max_taps, ring_ticks, max_tables) of the LPC1768 build, from wire.json: the
    target a family is designed for.

    Example
    -------
    >>> lpc1768_limits()[2]
    4096
    """
    board = next(b for b in wire.SPEC["boards"] if b["name"] == "LPC1768")
    build = wire.SPEC["build"]
    return wire.DEFAULT_TICK_US, int(build["max_taps"]), int(board["ring_ticks"]), int(build["max_tables"])


def adc_count(current_ma: float) -> int:
    """The ADC count (0..4095) of a loop current (mA) across :data:`SHUNT_OHM`.

    Example
    -------
    >>> adc_count(4.0), adc_count(20.0)
    (745, 3723)
    """
    v = current_ma * 1e-3 * SHUNT_OHM
    return int(min(ADC_FULL_SCALE, max(0, round(v / ADC_VREF_V * ADC_FULL_SCALE))))


def adc_calibration(length_min_m: float, length_max_m: float) -> dict[str, int]:
    """``host.family.design_crane_family``'s ``rope_calibration`` for a loop that reads 4 mA at
    the shortest rope and 20 mA at the longest (m)."""
    return {"rope_adc_4ma_lsb": adc_count(LOOP_MIN_MA), "rope_adc_20ma_lsb": adc_count(LOOP_MAX_MA),
            "rope_4ma_mm": int(round(length_min_m * 1000)), "rope_20ma_mm": int(round(length_max_m * 1000))}


def loop_current_ma(length_m: float, length_min_m: float, length_max_m: float) -> float:
    """The loop current (mA) of an encoder scaled 4 mA at ``length_min_m``, 20 mA at ``length_max_m``."""
    return LOOP_MIN_MA + (LOOP_MAX_MA - LOOP_MIN_MA) * (length_m - length_min_m) / (length_max_m - length_min_m)


@dataclass(frozen=True)
class Move:
    """One run over the envelope.

    Attributes
    ----------
    length_m : float
        Hoisted length at the start, m.
    load : str or None
        A load of the crane's envelope (None: the crane file's own link 2).
    travel_m : float
        Travel commanded: full stick for ``travel_m / full_speed`` s, then released, m.
    hoist : tuple
        ``plant.hoist_profile`` moves ``(start_s, delta_m, speed_mps, accel_mps2)``.
    mode_scale : float
        The real crane's modes are this times the design's (lengths scaled by ``1/s^2``).
    fault_s : float or None
        The rope-length signal fails from this time on, s (ADC: the loop breaks; COMMAND: the
        PLC stops posting).
    start_s, settle_s : float
        Stick pushed at ``start_s``; the run lasts ``settle_s`` after the release, s.
    """

    length_m: float
    load: str | None = None
    travel_m: float = 3.0
    hoist: tuple[tuple[float, float, float, float], ...] = ()
    mode_scale: float = 1.0
    fault_s: float | None = None
    start_s: float = 0.5
    settle_s: float = 20.0

    @property
    def label(self) -> str:
        """A short name: ``L=2m empty``, ``+hoist``, ``modes x1.1``, ``fault@4s``."""
        s = f"L={self.length_m:g}m {self.load or 'link2'}"
        if self.hoist:
            s += " +hoist"
        if self.mode_scale != 1.0:
            s += f" modes x{self.mode_scale:g}"
        if self.fault_s is not None:
            s += f" fault@{self.fault_s:g}s"
        return s


def hold_ticks(move: Move, full_speed_mps: float) -> int:
    """Ticks of full stick for the move's travel."""
    return int(round(move.travel_m / full_speed_mps / TICK_S))


def n_ticks(move: Move, full_speed_mps: float) -> int:
    """Ticks of the run: the start, the hold, ``settle_s``."""
    return int(round(move.start_s / TICK_S)) + hold_ticks(move, full_speed_mps) + int(round(move.settle_s / TICK_S))


def joystick_q15(move: Move, full_speed_mps: float) -> np.ndarray:
    """The operator's samples (Q15): 0, full stick for the hold, 0."""
    n = n_ticks(move, full_speed_mps)
    joy = np.zeros(n, dtype=np.int16)
    k0 = int(round(move.start_s / TICK_S))
    joy[k0:k0 + hold_ticks(move, full_speed_mps)] = 32767
    return joy


def length_profile(move: Move):
    """The nominal hoisted length L(t) (``plant.LengthProfile``; constant without hoisting)."""
    from plant.profiles import hoist_profile, length_profile as constant

    return hoist_profile(move.length_m, list(move.hoist)) if move.hoist else constant(move.length_m)


def real_crane(crane, move: Move):
    """The crane the move runs on: ``plant.configure`` at the move's length and load, its modes
    moved by ``move.mode_scale``."""
    from hil.closed_loop import scaled_crane
    from plant import configure

    c = configure(crane, move.length_m, move.load)
    if move.mode_scale == 1.0:
        return c
    s = 1.0 / move.mode_scale ** 2
    return scaled_crane(c, s, f"{c.name}*{s:g}")


@dataclass
class EnvelopeRun:
    """Per-tick arrays of one run (tick k ends at ``t_s[k]``) and its metrics."""

    move: Move
    label: str
    t_s: np.ndarray
    joystick_q15: np.ndarray
    input_q15: np.ndarray
    command_q15: np.ndarray
    table_index: np.ndarray
    rope_fault: np.ndarray
    length_m: np.ndarray
    trolley_x_m: np.ndarray
    theta_deg: np.ndarray
    counters: dict[str, int]
    metrics: RunMetrics

    def residual_pct(self) -> float:
        """The larger link's residual swing, % of the reference the metrics are relative to."""
        m = self.metrics
        return float(max(m.residual_pct))


def drive_crane(crane, move: Move, command_q15: np.ndarray, nominal_length_m: np.ndarray, *,
                full_speed_mps: float, servo_tau_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The multibody crane of ``move`` (:func:`real_crane`) from rest, driven one tick at a time
    by ``command_q15`` (Q15 of ``full_speed_mps``) while its hoisted length follows
    ``nominal_length_m`` (m, at every tick boundary: one more than the commands; scaled with the
    move's mode error).

    Returns
    -------
    (x_m, theta_deg, length_m)
        Per tick, at its end: trolley position (m), link angles (deg, n x 2), hoisted length (m).
    """
    from plant import MultibodyCrane

    cmd = np.asarray(command_q15)
    nominal = np.asarray(nominal_length_m, dtype=float)
    n = cmd.shape[0]
    if nominal.shape != (n + 1,):
        raise ValueError(f"nominal_length_m: {nominal.shape} values for {n} ticks (want {n + 1})")
    s_len = 1.0 / move.mode_scale ** 2
    model = MultibodyCrane(real_crane(crane, move), servo_tau_s=servo_tau_s)
    model.reset(0.0, 0.0)
    x = np.zeros(n)
    th = np.zeros((n, 2))
    length = np.zeros(n)
    for k in range(n):
        rate = (nominal[k + 1] - nominal[k]) / TICK_S * s_len     # the hoist over this tick, m/s
        model.step(float(cmd[k]) * (full_speed_mps / 32767.0), TICK_S, hoist_rate_mps=rate)
        x[k] = model.trolley_x_m
        th[k] = model.theta_deg
        length[k] = model.length_m
    return x, th, length


def run_move(crane, table: bytes, move: Move, *, label: str = "", rope_source: str = "COMMAND",
             full_speed_mps: float | None = None, servo_tau_s: float | None = None,
             joystick: np.ndarray | None = None, rope_mm: np.ndarray | None = None) -> EnvelopeRun:
    """One closed-loop run: the firmware with ``table`` (a set or a single table) drives the
    crane through ``move``.

    Parameters
    ----------
    crane : plant.Crane
        With an envelope (the nominal crane; the move picks the configuration).
    table : bytes
        The table or table set image the firmware loads.
    move : Move
    rope_source : str
        How the rope length reaches the board ("COMMAND" or "ADC"; ignored by a single table).
    full_speed_mps, servo_tau_s : float, optional
        Default: the crane's.
    joystick : array, optional
        The operator's samples (Q15) instead of the move's own (same length).
    rope_mm : array of int, optional
        With ``rope_source`` "COMMAND": the rope length (mm) posted before every tick (same
        length), instead of the move's nominal length every ``ROPE_UPDATE_TICKS``: replays what a
        board was told and when (a table timeline), e.g. the middle of the segment of the table it
        had in force. The crane itself still follows the move's nominal length.

    Returns
    -------
    EnvelopeRun
        Metrics absolute (not yet relative to a reference).
    """
    from hil.firmware import Firmware

    full = float(crane.full_speed_mps if full_speed_mps is None else full_speed_mps)
    tau = float(crane.servo_tau_s if servo_tau_s is None else servo_tau_s)
    joy = joystick_q15(move, full)
    if joystick is not None:
        if np.shape(joystick) != joy.shape:
            raise ValueError(f"joystick: {np.shape(joystick)} samples for {joy.shape} ticks")
        joy = np.asarray(joystick, dtype=np.int16)
    n = joy.shape[0]
    if rope_mm is not None and np.shape(rope_mm) != joy.shape:
        raise ValueError(f"rope_mm: {np.shape(rope_mm)} samples for {joy.shape} ticks")
    lp = length_profile(move)
    env = crane.envelope
    fw = Firmware(slot_size=max(512, 1 << (len(table) - 1).bit_length()))
    refused = fw.validate(table)
    if refused != 0:
        raise ValueError(f"the firmware refuses the table (error {refused})")
    t_end = np.arange(1, n + 1) * TICK_S
    nominal = np.asarray(lp.length_m(np.concatenate([[0.0], t_end])), dtype=float)
    if rope_source == "ADC":      # the loop reads the rope from power-on, also while the set loads
        fw.set_rope_adc(adc_count(loop_current_ma(nominal[0], env.length_min_m, env.length_max_m)))
    fw.load_table(table)
    if rope_source == "COMMAND":  # the PLC posts as soon as the set is in force
        fw.rope_length(int(round(nominal[0] * 1000)) if rope_mm is None else int(rope_mm[0]))
    out = {k: np.zeros(n, dtype=dt) for k, dt in (("inp", np.int16), ("cmd", np.int16), ("idx", np.uint8),
                                                   ("fault", np.uint8))}
    for k in range(n):
        t0 = k * TICK_S
        failed = move.fault_s is not None and t0 >= move.fault_s
        if rope_source == "ADC":
            ma = BROKEN_LOOP_MA if failed else loop_current_ma(nominal[k], env.length_min_m, env.length_max_m)
            fw.set_rope_adc(adc_count(ma))
        elif rope_source == "COMMAND" and rope_mm is not None:
            fw.rope_length(int(rope_mm[k]))
        elif rope_source == "COMMAND" and not failed and k % ROPE_UPDATE_TICKS == 0:
            fw.rope_length(int(round(nominal[k] * 1000)))
        fw.joystick(int(joy[k]))
        cmd = fw.tick()
        out["cmd"][k] = cmd
        out["inp"][k] = fw.input
        out["idx"][k] = fw.table_index
        out["fault"][k] = fw.rope_fault
    x, th, length = drive_crane(crane, move, out["cmd"], nominal, full_speed_mps=full, servo_tau_s=tau)
    metrics = run_metrics(t_end, joy, out["cmd"], x, th, input_q15=out["inp"])
    return EnvelopeRun(move=move, label=label, t_s=t_end, joystick_q15=joy, input_q15=out["inp"],
                       command_q15=out["cmd"], table_index=out["idx"], rope_fault=out["fault"], length_m=length,
                       trolley_x_m=x, theta_deg=th, counters=fw.counters, metrics=metrics)


def one_tap_table(qualify_ticks: int, link_timeout_ticks: int, tick_us: int) -> bytes:
    """The unshaped reference: one tap of gain 1 through the same gate."""
    from host import table as tb

    return tb.encode_table([0], [tb.GAIN_ONE_Q15], qualify_ticks=qualify_ticks, link_timeout_ticks=link_timeout_ticks,
                           sample_period_us=tick_us, sequence=1)


@dataclass
class Compared:
    """A move with the family, the other tables and the unshaped reference: residuals in %."""

    move: Move
    unshaped: EnvelopeRun
    runs: dict[str, EnvelopeRun]

    def residual_pct(self, name: str) -> float:
        """The larger link's residual of run ``name``, % of unshaped."""
        return self.runs[name].residual_pct()


def compare(crane, tables: dict[str, bytes], move: Move, *, qualify_ticks: int, link_timeout_ticks: int,
            tick_us: int, rope_source: str = "COMMAND") -> Compared:
    """``move`` with each of ``tables`` (name -> image) and unshaped; metrics relative to unshaped.

    With a rope fault the move ends in the stop the fault makes, whose swing is compared with
    what one abrupt velocity step leaves: the unshaped run of the same move with the stick held
    to the end, its swing amplitude after the start (per link, deg). (The unshaped run stopped
    at the same tick would not do: its start and stop swings add or cancel with the hold time.)"""
    runs = {}
    for name, img in tables.items():
        runs[name] = run_move(crane, img, move, label=name, rope_source=rope_source)
    one_tap = one_tap_table(qualify_ticks, link_timeout_ticks, tick_us)
    if move.fault_s is None:
        ref = run_move(crane, one_tap, move, label="unshaped", rope_source="NONE")
        base = ref.metrics
    else:
        full = float(crane.full_speed_mps)
        joy = joystick_q15(move, full)
        joy[int(round(move.start_s / TICK_S)):] = 32767
        ref = run_move(crane, one_tap, move, label="unshaped, held", rope_source="NONE", joystick=joy)
        swing = np.abs(ref.theta_deg[ref.t_s >= move.start_s + 0.5])
        base = dataclasses.replace(ref.metrics, residual_deg=(float(swing[:, 0].max()), float(swing[:, 1].max())))
    for r in runs.values():
        r.metrics = relative_to(r.metrics, base)
    ref.metrics = relative_to(ref.metrics, base)
    return Compared(move=move, unshaped=ref, runs=runs)


def expected_travel_m(run: EnvelopeRun, mean_delay_s: Sequence[float], full_speed_mps: float,
                      qualify_ticks: int) -> float:
    """The travel each accepted increment makes with its own table, m: ``sum_i dx_i (t_end - t_i
    - mu_i)`` times the Q15 scale, the increments those of the gate's accepted input
    (``hil.firmware.accepted_input``, the gate's reference model, of what the firmware received), ``mu_i`` the mean delay (sum of gain x delay, s) of the table in
    force when increment i was accepted (``run.table_index`` at that tick), ``t_end`` the run's end.

    An independent closed form of what the firmware must deliver: each increment's step response
    (with its own table) integrates to a delay of its mean delay, and the servo's lag cancels
    when the move ends at rest. A lost or doubled part, or an increment scattered with another
    table, moves the trolley elsewhere."""
    from hil.firmware import accepted_input

    x = np.asarray(accepted_input(run.input_q15, qualify_ticks), dtype=np.int64)
    dx = np.diff(np.concatenate([[0], x]))
    k = np.flatnonzero(dx)
    t_acc = (k + 1) * TICK_S - TICK_S            # the tick's start: its output is the first part
    mu = np.asarray(mean_delay_s, dtype=float)[run.table_index[k].astype(np.int64)]
    t_end = run.t_s[-1]
    return float(np.sum(dx[k] * (t_end - t_acc - mu)) * full_speed_mps / 32767.0)


def envelope_grid(crane, n_lengths: int = 5, loads: Sequence[str | None] | None = None, *,
                  travel_m: float = 3.0, mode_scales: Sequence[float] = (1.0,)) -> list[Move]:
    """Moves at every point of a rope length x load grid (lengths evenly spaced over the
    envelope, ends included; default every load of the envelope), for each mode scale."""
    from plant.envelope import envelope_lengths_m

    names = ([ld.name for ld in crane.envelope.loads] or [None]) if loads is None else list(loads)
    return [Move(length_m=float(length), load=ld, travel_m=travel_m, mode_scale=float(s))
            for s in mode_scales for length in envelope_lengths_m(crane, n_lengths) for ld in names]


def hoist_moves(crane, load: str | None = None, *, travel_m: float, hoist_start_s: float, hoist_time_s: float,
                low_m: float | None = None, high_m: float | None = None) -> list[Move]:
    """The issue's hoist-while-travelling moves: lowering from ``low_m`` to ``high_m`` while the
    trolley travels ``travel_m``, and raising back (default 2 m -> 8 m of a 1-10 m envelope,
    the same fractions of a smaller one). The hoist starts at ``hoist_start_s`` and takes
    ``hoist_time_s`` (trapezoidal, a quarter of it accelerating and decelerating).

    A table comes into force at a tick with no part due (``docs/firmware.md``): at a held speed
    once the start is delivered, so a hoist from ``start_s + qualify + the longest table`` on,
    ending before the release, follows the rope with the stick held."""
    env = crane.envelope
    span = env.length_max_m - env.length_min_m
    lo = env.length_min_m + span / 9.0 if low_m is None else low_m          # 2 m of 1-10 m
    hi = env.length_min_m + 7.0 * span / 9.0 if high_m is None else high_m  # 8 m of 1-10 m
    speed = abs(hi - lo) / (0.75 * hoist_time_s)
    accel = speed / (0.25 * hoist_time_s)
    return [Move(length_m=lo, load=load, travel_m=travel_m, hoist=((hoist_start_s, hi - lo, speed, accel),)),
            Move(length_m=hi, load=load, travel_m=travel_m, hoist=((hoist_start_s, lo - hi, speed, accel),))]


def largest_tick_change(command_q15: np.ndarray) -> int:
    """The largest |output change| between two ticks (Q15 counts)."""
    c = np.asarray(command_q15, dtype=np.int64)
    return int(np.max(np.abs(np.diff(c)))) if c.size > 1 else 0


def switching(run: EnvelopeRun) -> dict[str, Any]:
    """What table switches did to a run: how many, the largest output step at a switch and
    anywhere, the held output (the input while the stick is held is delivered exactly) and the
    final output."""
    idx = run.table_index.astype(np.int64)
    at = np.flatnonzero(np.diff(idx) != 0) + 1
    steps = np.abs(np.diff(run.command_q15.astype(np.int64)))
    at_switch = int(max((steps[k - 1] for k in at if k >= 1), default=0))
    return {"switches": int(at.size), "tables": sorted(set(idx.tolist())), "largest_step_at_switch": at_switch,
            "largest_step": int(steps.max()) if steps.size else 0, "final_output_q15": int(run.command_q15[-1])}


def mean_delays_s(family) -> list[float]:
    """Each segment's table's mean delay (sum of gain x delay over the gains' sum), s."""
    out = []
    for seg in family.segments:
        q = seg.quantized
        out.append(float(np.dot(q.gains_q, q.delays_ticks)) / float(q.gains_q.sum()) * q.sample_time_s)
    return out
