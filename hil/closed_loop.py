"""The closed loop: joystick -> radio -> the real firmware core -> servo -> multibody crane.

Every 5 ms tick, in this order:

1. the operator's joystick sample of this tick (``host.joystick_profiles``);
2. with ``radio.transport = "xbee"``: the sample is wrapped in the joystick
   payload (``host.wire.encode_joystick``) and sent through the in-process
   802.15.4 channel model (``host.channel.Channel.transmit``, seeded by the
   scenario); every delivery becomes an RX16 API frame (``host.xbee``, in the
   scenario's API mode) whose bytes reach the firmware's radio parser
   (``Firmware.radio_bytes``) in the first tick after their arrival time.
   A sample sent in an outage interval is not delivered. With
   ``transport = "direct"`` the sample goes in with ``Firmware.joystick``;
3. the firmware's own tick (``Firmware.tick``: the native build of the same C
   sources as the LPC1768 image) returns the shaped command, Q15 of full speed;
4. command -> velocity (``q15 / 32767 * full_speed_mps``) -> the plant's
   first-order servo -> ``MultibodyCrane.step(velocity_cmd_mps, 0.005)``.

Deterministic for a given scenario (its seed drives the only random source,
the channel). Example::

    >>> from hil.scenarios import load_scenario
    >>> from hil.closed_loop import run_scenario
    >>> res = run_scenario(load_scenario("paper-trapezoid"))
    >>> round(res.shaped.metrics.travel_m, 3)   # 1.5 m less the ramp the gate held back
    1.485
"""

from __future__ import annotations

import csv
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil.design import design_for_crane, table_bytes, unshaped_design
from host.design import Design
from hil.metrics import RunMetrics, relative_to, run_metrics
from hil.scenarios import TICK_S, FirmwareSpec, Scenario

#: 64-bit source address of the joystick's XBee (RX64 frames at the crane side): the remote the
#: simulated board is paired with.
from hil.firmware import REMOTE64  # noqa: E402  (a constant; the library loads only in Firmware())

#: A rogue transmitter of the scenarios' ``radio.rogue_s``: its 64-bit address and its session
#: (far ahead of the remote's 1: only the source check can refuse it).
ROGUE64 = 0x0013A20040BADBAD
ROGUE_SESSION = 0x4000


@dataclass
class Run:
    """Per-tick time series of one run (arrays of length n_ticks) and its metrics.

    ``rx_sent_tick[k]`` is the send tick of the newest joystick sample that reached the
    firmware in tick ``k`` (-1: none arrived); ``input_q15`` is the firmware's accepted
    input (after its link watchdog), ``command_q15`` its shaped output.
    """

    label: str
    t_s: np.ndarray
    joystick_q15: np.ndarray
    input_q15: np.ndarray
    command_q15: np.ndarray
    state: np.ndarray
    velocity_cmd_mps: np.ndarray
    trolley_x_m: np.ndarray
    trolley_v_mps: np.ndarray
    theta_deg: np.ndarray
    rx_sent_tick: np.ndarray | None = None
    counters: dict[str, int] = field(default_factory=dict)
    metrics: RunMetrics | None = None
    full_speed_mps: float = 1.0

    def write_csv(self, path: str | Path) -> None:
        """Write the time series as CSV (one row per tick, units in the column names)."""
        cols = ["t_s", "joystick_q15", "input_q15", "command_q15", "state", "velocity_cmd_mps",
                "trolley_x_m", "trolley_v_mps", "theta1_deg", "theta2_deg"]
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for k in range(self.t_s.shape[0]):
                w.writerow([f"{self.t_s[k]:.3f}", int(self.joystick_q15[k]), int(self.input_q15[k]),
                            int(self.command_q15[k]), int(self.state[k]),
                            f"{self.velocity_cmd_mps[k]:.6f}", f"{self.trolley_x_m[k]:.6f}",
                            f"{self.trolley_v_mps[k]:.6f}", f"{self.theta_deg[k, 0]:.5f}",
                            f"{self.theta_deg[k, 1]:.5f}"])


@dataclass
class ScenarioResult:
    """The runs of one scenario: unshaped, the project's shaper, optional extra shapers,
    and (link-loss scenarios) the normal shaped stop it is compared with."""

    scenario: Scenario
    design: Design
    unshaped: Run
    shaped: Run
    extra: list[Run] = field(default_factory=list)
    normal_stop: Run | None = None
    checks: dict[str, dict] = field(default_factory=dict)
    #: The unshaped reference through the scenario's gate (its qualify time): the residual %
    #: of the shaped runs is of this run (None where the gate accepts nothing: then of
    #: ``unshaped``, the raw joystick).
    unshaped_gated: Run | None = None

    @property
    def passed(self) -> bool:
        """True when every checked target holds."""
        return all(c["ok"] for c in self.checks.values())


def real_crane(scenario: Scenario):
    """The crane under the trolley: the scenario's preset or crane file with its modes moved by
    ``crane.mode_scale`` (every length scaled by ``1/mode_scale^2``, inertias by its
    square, joint damping by its 1.5 power so damping ratios stay; the servo and full
    speed from the scenario where given)."""
    base = scenario.crane.load()
    s = 1.0 / scenario.crane.mode_scale ** 2
    return base if s == 1.0 else scaled_crane(base, s, f"{base.name}*modes{scenario.crane.mode_scale:g}")


def scaled_crane(crane, s: float, name: str):
    """``crane`` (``plant.Crane``) with every length times ``s``: inertias times ``s^2``, joint
    damping times ``s^1.5`` (the damping ratios stay), an envelope's rope range too (its loads
    dropped: a configured crane's link 2 is scaled already); the modes move by ``1/sqrt(s)``."""
    def scaled(link):
        return dataclasses.replace(link, length_m=link.length_m * s, com_m=link.com_m * s,
                                   inertia_kgm2=link.inertia_kgm2 * s * s, damping_nms=link.damping_nms * s ** 1.5)
    env = getattr(crane, "envelope", None)
    if env is not None:
        env = dataclasses.replace(env, length_min_m=env.length_min_m * s, length_max_m=env.length_max_m * s, loads=())
    return crane.replace(link1=scaled(crane.link1), link2=scaled(crane.link2), envelope=env, name=name)


def nominal_crane(scenario: Scenario):
    """The crane the shaper is designed for: the scenario's preset or crane file, unchanged."""
    return scenario.crane.load()


def full_speed_mps(scenario: Scenario) -> float:
    """Trolley speed of a full-scale command: the scenario's, else the crane preset's."""
    if scenario.servo.full_speed_mps is not None:
        return scenario.servo.full_speed_mps
    return float(nominal_crane(scenario).full_speed_mps)


def joystick_samples(scenario: Scenario) -> np.ndarray:
    """The operator's per-tick joystick samples (int16 Q15 array of n_ticks)."""
    from hil.profiles import profile_samples

    base = scenario.path.parent if scenario.path is not None else None
    return profile_samples(scenario.joystick, scenario.n_ticks, TICK_S, full_speed_mps(scenario),
                           base_dir=base)


def _radio_frames(scenario: Scenario, joy: np.ndarray) -> tuple[list[list[bytes]], np.ndarray]:
    """For every tick, the radio UART bytes that have arrived at the firmware since the
    previous tick (XBee RX64 API frames from the paired remote ``REMOTE64`` carrying joystick
    payloads of its session 1), and the send tick of the newest sample among them (-1 where
    nothing arrived)."""
    from host import wire, xbee
    from host.channel import Channel

    n = joy.shape[0]
    radio = scenario.radio
    channel = Channel(seed=scenario.seed, loss=radio.loss)
    per_tick: list[list[bytes]] = [[] for _ in range(n)]
    sent = np.full(n, -1, dtype=np.int64)
    for k in range(n):
        t = k * TICK_S
        if any(a <= t < b for a, b in radio.outages_s):
            continue
        payload = wire.encode_joystick(k & 0xFFFF, int(joy[k]), radio.flags_at(t))
        out = channel.transmit(payload, t, ack=radio.ack)
        for arrival in out.deliveries_s:
            j = int(math.floor(arrival / TICK_S)) + 1   # the first tick at or after arrival
            if j < n:
                frame = xbee.Rx64(src64=REMOTE64, rssi=0x28, options=0,
                                  data=payload).to_bytes()
                per_tick[j].append(xbee.encode_frame(frame, api_mode=radio.api_mode))
                sent[j] = max(sent[j], k)
    real = [list(f) for f in per_tick]
    # a replayed recording: the frames that arrived in [from_s, to_s), again from at_s on
    for a_s, b_s, at_s in radio.replay_s:
        shift = int(round((at_s - a_s) / TICK_S))
        for j in range(int(math.ceil(a_s / TICK_S)), min(n, int(math.ceil(b_s / TICK_S)))):
            if j + shift < n:
                per_tick[j + shift].extend(real[j])
    # a rogue transmitter: its own address, a session of its own, full speed every tick
    opts = xbee.RX_OPT_ADDRESS_BROADCAST if radio.rogue_broadcast else 0
    for k in range(n):
        if any(a <= k * TICK_S < b for a, b in radio.rogue_s) and k + 1 < n:
            payload = wire.encode_joystick(k & 0xFFFF, 32767, wire.JOY_FLAGS["ENABLE"], session=ROGUE_SESSION)
            frame = xbee.Rx64(src64=ROGUE64, rssi=0x30, options=opts, data=payload).to_bytes()
            per_tick[k + 1].append(xbee.encode_frame(frame, api_mode=radio.api_mode))
    return per_tick, sent


def drive_crane(crane, command_q15: np.ndarray, full_speed_mps: float,
                servo_tau_s: float, actuator=None) -> dict[str, np.ndarray]:
    """The multibody crane driven by one velocity command per 5 ms tick (Q15 of
    ``full_speed_mps``, m/s) through a servo of time constant ``servo_tau_s`` (s), from rest;
    with ``actuator`` (plant.actuator.Actuator) the command passes the valve model first
    (dead band, side gains, saturation, spool rate limit, hysteresis, lag).

    The firmware's command never depends on the crane (feedforward), so a run computes the
    commands first and drives the crane with them here. Returns per-tick arrays sampled at the
    end of each tick: ``velocity_cmd_mps``, ``x_m``, ``v_mps``, ``theta_deg`` (n x 2).
    """
    from plant import MultibodyCrane

    model = MultibodyCrane(crane, servo_tau_s=servo_tau_s)
    model.reset(0.0, 0.0)
    n = int(np.asarray(command_q15).shape[0])
    frac = np.asarray(command_q15, dtype=float) / 32767.0
    if actuator is not None:
        frac = actuator.respond(frac, TICK_S)
    vcmd = frac * full_speed_mps
    x = np.zeros(n)
    v = np.zeros(n)
    th = np.zeros((n, 2))
    for k in range(n):
        model.step(vcmd[k], TICK_S)
        x[k] = model.trolley_x_m
        v[k] = model.trolley_v_mps
        th[k] = model.theta_deg
    return {"velocity_cmd_mps": vcmd, "x_m": x, "v_mps": v, "theta_deg": th}


def simulate(scenario: Scenario, design: Design, label: str | None = None, *,
             qualify_ticks: int | None = None, joystick: np.ndarray | None = None,
             outages: bool = True, table_firmware: FirmwareSpec | None = None,
             actuator_block=None) -> Run:
    """One closed-loop run of ``scenario`` with the firmware running ``design``.

    ``qualify_ticks`` overrides the scenario's qualify time (the unshaped reference
    runs with 0), ``joystick`` replaces the operator's samples, ``outages`` False
    removes the radio outages (the normal-stop reference), ``table_firmware`` replaces
    the scenario's table parameters (qualify, link timeout, deadband) in the table the
    firmware loads - a firmware that does not do what the scenario specifies.
    """
    from hil.firmware import Firmware

    n = scenario.n_ticks
    joy = joystick_samples(scenario) if joystick is None else np.asarray(joystick)
    if joy.shape != (n,):
        raise ValueError(f"joystick: {joy.shape[0]} samples for {n} ticks")
    sc = scenario if outages else scenario.with_changes(
        radio=dataclasses.replace(scenario.radio, outages_s=()))
    fw = Firmware(api_mode=sc.radio.api_mode)
    if actuator_block is not None and design.actuators is None:
        design = design.with_actuators([actuator_block])
    fw.load_table(table_bytes(design, sc.firmware if table_firmware is None else table_firmware,
                              qualify_ticks=qualify_ticks))
    if sc.radio.transport == "xbee":
        fw.pair(REMOTE64)   # the remote's session 1 started at rest: its samples from seq 0 drive
    crane = real_crane(sc)
    tau_s = crane.servo_tau_s if sc.servo.tau_s is None else sc.servo.tau_s
    full_speed = full_speed_mps(sc)
    if sc.radio.transport == "xbee":
        frames, rx_sent = _radio_frames(sc, joy)
    else:
        frames, rx_sent = None, np.arange(n, dtype=np.int64)

    t = np.arange(1, n + 1) * TICK_S
    inp = np.zeros(n, dtype=np.int16)
    cmd = np.zeros(n, dtype=np.int16)
    state = np.zeros(n, dtype=np.uint8)
    for k in range(n):
        if frames is None:
            fw.joystick(int(joy[k]))
        else:
            for b in frames[k]:
                fw.radio_bytes(b)
            fw.poll()   # the main loop between ticks
        out = fw.tick()
        cmd[k] = out
        inp[k] = fw.input
        state[k] = fw.state
    resp = drive_crane(crane, cmd, full_speed, tau_s,
                       crane.actuator if sc.crane.actuator == "crane" else None)
    vcmd, x, v, th = resp["velocity_cmd_mps"], resp["x_m"], resp["v_mps"], resp["theta_deg"]
    run = Run(label=label or design.label, t_s=t, joystick_q15=joy.astype(np.int16),
              input_q15=inp, command_q15=cmd, state=state, velocity_cmd_mps=vcmd,
              trolley_x_m=x, trolley_v_mps=v, theta_deg=th, rx_sent_tick=rx_sent,
              counters=fw.counters,
              full_speed_mps=full_speed)
    run.metrics = run_metrics(t, run.joystick_q15, cmd, x, th, input_q15=inp)
    return run


def first_outage_ticks(scenario: Scenario) -> tuple[int, int]:
    """The first radio outage as send ticks ``(first lost, first sent again)``: samples
    are sent at ``k * TICK_S`` and lost for ``start_s <= t < end_s``."""
    if not scenario.radio.outages_s:
        raise ValueError(f"scenario {scenario.name}: radio.outages_s is empty (no link loss)")
    a_s, b_s = min(scenario.radio.outages_s)
    return int(math.ceil(a_s / TICK_S - 1e-9)), int(math.ceil(b_s / TICK_S - 1e-9))


def normal_stop_joystick(scenario: Scenario, joystick_q15: np.ndarray) -> np.ndarray:
    """The joystick of the normal-stop reference of a link-loss scenario, from the
    scenario alone: the operator's samples, released (zero) from send tick
    ``outage_start + link_timeout_ticks - 1`` on.

    Why: the last sample before the outage (send tick ``outage_start - 1``) reaches the
    firmware after the link's latency L; a watchdog of ``link_timeout_ticks`` T holds it
    for T ticks and zeroes the input in tick ``outage_start - 1 + L + T``. The release's
    first zero sample, sent in tick ``outage_start + T - 1``, takes effect in the same
    tick for every L (the XBee path's L = 1: tick ``outage_start + T``). The reference
    therefore stops where a firmware meeting the table's link timeout must stop; the
    link-loss run's own input is not used.

    Example::

        >>> from hil.scenarios import load_scenario
        >>> sc = load_scenario("link-loss")            # outage from 3.0 s, 100 ms timeout
        >>> ref = normal_stop_joystick(sc, joystick_samples(sc))
        >>> int(np.flatnonzero(ref)[-1]) + 1            # first released send tick
        619
    """
    joy = np.asarray(joystick_q15)
    if joy.shape != (scenario.n_ticks,):
        raise ValueError(f"joystick_q15: {joy.shape[0]} samples for {scenario.n_ticks} ticks")
    s0, _ = first_outage_ticks(scenario)
    release = s0 + scenario.firmware.link_timeout_ticks - 1
    if release >= joy.shape[0] or not np.any(joy[:release] != 0):
        raise ValueError(f"scenario {scenario.name}: no motion before the watchdog's stop "
                         f"(tick {release}), so no stop to compare")
    ref = np.array(joy, dtype=np.int16)
    ref[release:] = 0
    return ref


def watchdog_zero_tick(scenario: Scenario, run: Run) -> tuple[int, int]:
    """For a link-loss run: ``(last_rx, zeroed)``, the tick in which the last sample sent
    before the first outage reached the firmware, and the first tick after it with the
    firmware's accepted input zero (``-1`` if it never fell to zero)."""
    if run.rx_sent_tick is None:
        raise ValueError(f"run {run.label}: no record of the received samples")
    s0, _ = first_outage_ticks(scenario)
    got = np.flatnonzero((run.rx_sent_tick >= 0) & (run.rx_sent_tick < s0))
    if got.size == 0:
        raise ValueError(f"scenario {scenario.name}: no sample reached the firmware before "
                         f"the outage")
    last_rx = int(got[-1])
    zeros = np.flatnonzero(run.input_q15[last_rx:] == 0)
    return last_rx, (last_rx + int(zeros[0]) if zeros.size else -1)


def stop_event_tick(scenario: Scenario, run: Run) -> tuple[str, int]:
    """The firmware tick in which a stop must begin, from the scenario and the record of the
    received samples alone (not from the firmware's output): ``(kind, tick)``.

    * ``stop`` / ``disable``: the first tick that receives a sample sent at or after the start
      of the first ``radio.stop_s`` (``radio.disable_s``) window;
    * ``link_loss``: the tick the last sample sent before the first outage was received, plus
      the scenario's link timeout (the watchdog holds a sample for ``link_timeout_ticks`` ticks);
    * ``release``: the first tick that receives a sample sent at or after the operator's
      release (the first zero after the last nonzero joystick sample).
    """
    if run.rx_sent_tick is None:
        raise ValueError(f"run {run.label}: no record of the received samples")
    rx = run.rx_sent_tick
    windows = [("stop", scenario.radio.stop_s), ("disable", scenario.radio.disable_s)]
    for kind, win in windows:
        if win:
            k_e = int(math.ceil(min(win)[0] / TICK_S - 1e-9))
            break
    else:
        if scenario.radio.outages_s:
            last_rx, _ = watchdog_zero_tick(scenario, run)
            return "link_loss", last_rx + scenario.firmware.link_timeout_ticks
        nz = np.flatnonzero(run.joystick_q15 != 0)
        if nz.size == 0:
            raise ValueError(f"scenario {scenario.name}: the joystick never moves, no stop")
        kind, k_e = "release", int(nz[-1]) + 1
    got = np.flatnonzero(rx >= k_e)
    if got.size == 0:
        raise ValueError(f"scenario {scenario.name}: the {kind} never reached the firmware")
    return kind, int(got[0])


def stop_latency_ticks(scenario: Scenario, run: Run) -> tuple[str, int, int]:
    """``(kind, event_tick, latency)``: ticks from the stop event (:func:`stop_event_tick`) to
    the first tick whose command is smaller in magnitude than the tick before (-1 if the
    command never falls after the event, or was already 0)."""
    kind, e = stop_event_tick(scenario, run)
    y = np.abs(run.command_q15.astype(np.int64))
    if e < 1 or y[e - 1] == 0:
        return kind, e, -1
    falls = np.flatnonzero(y[e:] < y[e - 1:-1])
    return kind, e, (int(falls[0]) if falls.size else -1)


def check_targets(res: ScenarioResult) -> dict[str, dict]:
    """Evaluate the scenario's targets; each entry has ``value``, ``limit`` and ``ok``."""
    tg = res.scenario.targets
    m = res.shaped.metrics
    checks: dict[str, dict] = {}
    if tg.residual_pct_max is not None:
        worst = max(m.residual_pct)
        checks["residual_pct"] = {"value": worst, "limit": tg.residual_pct_max,
                                  "ok": bool(worst <= tg.residual_pct_max)}
    if tg.travel_m_max is not None:
        # The plant's integrator leaves round-off (~1e-30 m) even with a zero command:
        # travel counts as zero below 1 nm; the command itself must be exactly zero.
        checks["travel_m"] = {"value": abs(m.travel_m), "limit": tg.travel_m_max,
                              "ok": bool(abs(m.travel_m) <= tg.travel_m_max + 1e-9)}
        if tg.travel_m_max == 0.0:
            peak_cmd = int(np.abs(res.shaped.command_q15.astype(np.int32)).max())
            checks["command_q15"] = {"value": peak_cmd, "limit": 0, "ok": peak_cmd == 0}
    if tg.still_after_s is not None:
        k0 = int(round(tg.still_after_s / TICK_S))
        tail = np.abs(res.shaped.command_q15[k0:].astype(np.int32))
        peak = int(tail.max()) if tail.size else 0
        checks["still_after_s_command_q15"] = {"value": peak, "limit": 0, "ok": peak == 0}
    if tg.stop_latency_ticks_max is not None:
        kind, _, lat = stop_latency_ticks(res.scenario, res.shaped)
        checks[f"stop_latency_ticks_{kind}"] = {"value": lat, "limit": tg.stop_latency_ticks_max,
                                                "ok": bool(0 <= lat <= tg.stop_latency_ticks_max)}
    if tg.normal_stop and res.normal_stop is not None:
        # The watchdog must zero the input within the table's link timeout (+1 tick) of
        # the last sample received before the outage: the scenario's timeout, not the
        # one the firmware happened to use.
        last_rx, zeroed = watchdog_zero_tick(res.scenario, res.shaped)
        limit = last_rx + res.scenario.firmware.link_timeout_ticks + 1
        checks["watchdog_zero_tick"] = {"value": zeroed, "limit": limit,
                                        "ok": bool(0 <= zeroed <= limit)}
        # Swing from the stop on (from the tick the accepted input falls to zero to the
        # end), per link, against the normal shaped stop released where a watchdog
        # meeting the scenario's link timeout stops (normal_stop_joystick).
        a_sw = _swing_after_release(res.shaped)
        b_sw = _swing_after_release(res.normal_stop)
        for i in (0, 1):
            checks[f"stop_swing_link{i + 1}_deg"] = {
                "value": a_sw[i], "limit": b_sw[i], "ok": bool(a_sw[i] <= b_sw[i] + 1e-9)}
        v_end = abs(float(res.shaped.trolley_v_mps[-1]))
        checks["stopped_mps"] = {"value": v_end, "limit": 1e-6, "ok": bool(v_end <= 1e-6)}
    return checks


def _swing_after_release(run: Run) -> tuple[float, float]:
    """Largest |theta| per link from the first tick the accepted input falls to zero
    after having been nonzero, to the end (the stop and the residual swing)."""
    nz = np.flatnonzero(run.input_q15 != 0)
    if nz.size == 0:
        return (0.0, 0.0)
    k = int(nz[0])
    zeros_after = np.flatnonzero(run.input_q15[k:] == 0)
    k1 = k + int(zeros_after[0]) if zeros_after.size else run.t_s.shape[0] - 1
    seg = np.abs(run.theta_deg[k1:])
    return (float(seg[:, 0].max()), float(seg[:, 1].max()))


def compensation_for(scenario: Scenario):
    """The output stage's actuator block of a scenario with ``firmware.compensation`` (from the
    nominal crane's [actuator], host.actuator.compensation_block), else None. The unshaped
    references run through the same output stage, so the residual % measures the shaper."""
    if not scenario.firmware.compensation:
        return None
    from host.actuator import compensation_block

    return compensation_block(nominal_crane(scenario).actuator, int(round(TICK_S * 1e6)))


def _scenario_design(scenario: Scenario, design: Design | None) -> tuple[Design, Any]:
    """The shaped runs' design (``design``, or the project's for the nominal crane) and the
    scenario's compensation block (None without one); a design without a block gets it, its
    taps smoothed for the rate limit (``host.actuator.design_for_actuator``)."""
    if design is None:
        design = design_for_crane(nominal_crane(scenario), scenario.shaper)
    block = compensation_for(scenario)
    if block is not None and design.actuators is None:
        from host.actuator import design_for_actuator

        design = design_for_actuator(design, block)
    return design, block


def run_scenario(scenario: Scenario, design: Design | None = None,
                 extra: list[Design] | None = None, *,
                 table_firmware: FirmwareSpec | None = None) -> ScenarioResult:
    """All runs of a scenario and its checks: unshaped (one tap, no qualify: the raw
    joystick), unshaped through the same gate (the scenario's qualify time), the project's
    shaper designed for the nominal crane (or ``design``), the ``extra`` shapers, and for
    link-loss scenarios the normal-stop reference.

    Why the residual % is of the gated unshaped run: the gate accepts a run at its qualify
    time with one step of the stick's value then (docs/firmware.md), which changes the
    command the shaper gets; comparing the shaped output with that same accepted command
    unshaped measures the shaper. Where the gate accepts nothing at all (spurious-taps) the
    % is of the raw joystick's run.

    ``table_firmware`` gives the shaped run's table other parameters than the
    scenario's (e.g. a longer link timeout); the references and the checks keep the
    scenario's, so such a firmware is caught.
    """
    design, block = _scenario_design(scenario, design)
    joy = joystick_samples(scenario)
    unshaped = simulate(scenario, unshaped_design(), "unshaped", qualify_ticks=0, joystick=joy,
                        actuator_block=block)
    gated = simulate(scenario, unshaped_design(), "unshaped, gated", joystick=joy, actuator_block=block)
    if not gated.command_q15.any():
        gated = None
    base = (gated or unshaped).metrics
    unshaped.metrics = relative_to(unshaped.metrics, base)
    shaped = simulate(scenario, design, joystick=joy, table_firmware=table_firmware)
    shaped.metrics = relative_to(shaped.metrics, base)
    runs_extra = []
    for d in extra or []:
        r = simulate(scenario, d, joystick=joy, actuator_block=block)
        r.metrics = relative_to(r.metrics, base)
        runs_extra.append(r)
    ref = None
    if scenario.targets.normal_stop:
        ref = simulate(scenario, design, "normal stop",
                       joystick=normal_stop_joystick(scenario, joy), outages=False, actuator_block=block)
        ref.metrics = relative_to(ref.metrics, base)
    res = ScenarioResult(scenario=scenario, design=design, unshaped=unshaped, shaped=shaped,
                         extra=runs_extra, normal_stop=ref, unshaped_gated=gated)
    res.checks = check_targets(res)
    return res


@dataclass
class MoveFamilyResult:
    """One shaper over a family of trapezoidal operator moves (:func:`residual_over_moves`).

    Arrays are per move (rows in the order of ``ramps_s`` x ``cruises_s``, ramp outer) and per
    link (columns)."""

    scenario: Scenario
    design: Design
    ramp_s: np.ndarray           #: (m,) the stick's ramp up and down, s
    cruise_s: np.ndarray         #: (m,) the time at full stick between them, s
    unshaped_deg: np.ndarray     #: (m, 2) residual of the gated unshaped run, deg
    shaped_deg: np.ndarray       #: (m, 2) residual of the shaped run, deg

    @property
    def pct_per_move(self) -> np.ndarray:
        """(m, 2) shaped residual as % of the same move's unshaped residual."""
        return 100.0 * self.shaped_deg / self.unshaped_deg

    @property
    def pct_of_family(self) -> np.ndarray:
        """(2,) the family's summed shaped residual as % of its summed unshaped residual: the
        ratio with the moves' phase effects averaged out (a single move's unshaped swing can
        nearly cancel itself between ramp up and ramp down, which makes its % meaningless)."""
        return 100.0 * self.shaped_deg.sum(axis=0) / self.unshaped_deg.sum(axis=0)


def residual_over_moves(scenario: Scenario, ramps_s, cruises_s,
                        design: Design | None = None) -> MoveFamilyResult:
    """The scenario's shaper (designed once, as :func:`run_scenario`) over a family of
    trapezoidal moves: for every ramp time (s) and cruise time (s) the stick goes to the
    scenario's ``speed_mps`` in ``ramp_s``, holds ``cruise_s`` and comes back in ``ramp_s``;
    each move runs unshaped through the gate and shaped, through the same plant and output
    stage (the scenario's actuator and compensation block).

    Why a family: the residual % of one move is the ratio of two swings, and the unshaped one
    depends on how the ramp down's excitation meets the ramp up's (it ranges over 1-16 deg
    for the hydraulic preset's moves of 0.25-1.25 s ramps and 1-3 s cruise), so a single move
    can give any % from below 1 to above 100 for the same valve. The family's summed ratio
    (:attr:`MoveFamilyResult.pct_of_family`) is what a crane's operators see on average.

    Example::

        >>> from hil.scenarios import load_scenario
        >>> fam = residual_over_moves(load_scenario("hydraulic"), [0.5, 1.0], [2.0])
        >>> fam.shaped_deg.shape
        (2, 2)
    """
    if scenario.joystick.get("profile") != "trapezoid":
        raise ValueError("residual_over_moves: the scenario's joystick profile must be 'trapezoid'")
    speed = float(scenario.joystick["speed_mps"])
    design, block = _scenario_design(scenario, design)
    ramps, cruises, unsh, shp = [], [], [], []
    for ramp in ramps_s:
        for cruise in cruises_s:
            if not (ramp > 0.0 and cruise >= 0.0):
                raise ValueError(f"residual_over_moves: ramp {ramp} s must be > 0, cruise {cruise} s >= 0")
            sc = dataclasses.replace(scenario, joystick={**scenario.joystick, "accel_mps2": speed / ramp,
                                                          "cruise_s": float(cruise)})
            joy = joystick_samples(sc)
            gated = simulate(sc, unshaped_design(), "unshaped, gated", joystick=joy, actuator_block=block)
            shaped = simulate(sc, design, joystick=joy)
            ramps.append(float(ramp))
            cruises.append(float(cruise))
            unsh.append(gated.metrics.residual_deg)
            shp.append(shaped.metrics.residual_deg)
    return MoveFamilyResult(scenario=scenario, design=design, ramp_s=np.array(ramps),
                            cruise_s=np.array(cruises), unshaped_deg=np.array(unsh, dtype=float),
                            shaped_deg=np.array(shp, dtype=float))
