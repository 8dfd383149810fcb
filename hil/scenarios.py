"""HIL scenarios: small TOML files in ``hil/scenarios/`` and their loader.

A scenario says which crane hangs under the trolley (a ``plant`` preset, and
how far its modes are moved from the crane the shaper was designed for), what
the operator does with the joystick, what the radio link does to the
samples, the firmware's table parameters, and the targets the suite checks.

File format (every key but ``name`` has a default; units in the key names)::

    name = "paper-trapezoid"
    description = "..."
    duration_s = 8.0          # simulated time
    seed = 1                  # every random choice (radio loss) comes from it

    [crane]
    preset = "fmi"            # plant.preset name (plant.PRESETS): the crane the shaper is
                              # designed for; or instead
    # file = "my-crane.toml"  # a crane file (docs/crane-file.md), relative to this scenario
    mode_scale = 1.0          # the real crane's modes = mode_scale * design modes
                              # (all lengths scaled by 1/mode_scale^2)

    [joystick]                # host.joystick_profiles generator and its arguments
    profile = "trapezoid"     # trapezoid | taps | hold
    start_s = 0.5             # profile-specific keys follow

    [radio]
    transport = "xbee"        # "xbee": frames through host.channel into the firmware's
                              # radio parser; "direct": Firmware.joystick each tick
    api_mode = 2
    loss = 0.0                # independent loss probability per sample
    outages_s = [[3.0, 8.0]]  # intervals with no delivery at all
    ack = true                # unicast with MAC ACK and retries; false: unicast without ACK
                              # (TX option disable-ACK: no retries); never broadcast, which a
                              # paired board drops
    stop_s = [[4.0, 9.0]]     # intervals in which the remote sends STOP (the stick as it is)
    disable_s = [[4.0, 9.0]]  # intervals in which the enable (dead-man) bit is let go
    rogue_s = [[0.0, 8.0]]    # intervals in which a rogue transmitter (its own 64-bit address,
                              # same channel and PAN) sends valid full-speed samples to the board
    rogue_broadcast = false   # the rogue broadcasts instead (RX options 0x02)
    replay_s = [[0.5, 4.5, 6.0]]  # [from_s, to_s, at_s]: the frames the board received in
                              # [from_s, to_s) sent again from at_s on (a replayed recording)

    [firmware]
    qualify_ms = 200          # activations shorter than this are spurious (ms; the old
                              # key qualify_s, in s, is read with a warning)
    link_timeout_s = 0.1      # no sample for this long: shaped stop (default: wire.json's)
    deadband_q15 = 0
    stop_immediate = false    # table flag STOP_IMMEDIATE: STOP zeroes the command at once

    [servo]                   # default: the crane preset's own values
    full_speed_mps = 1.0      # Q15 32767 = this speed
    tau_s = 0.02              # first-order velocity servo lag

    [shaper]                  # defaults: the design defaults of host.design
    max_amplitude_deg = 25.0  # amplitude band of the modes the design covers
    insensitivity = 0.4       # relative width added around each band (+-20 %)
    vtol = 0.05
    max_taps = 16

    [targets]                 # checked by `python -m hil suite`
    residual_pct_max = 5.0    # both links, % of the unshaped run
    travel_m_max = 0.0        # |travel| at most (spurious taps)
    normal_stop = true        # swing after the stop at most that of a normal shaped stop
    stop_latency_ticks_max = 1  # ticks from the stop event (release, STOP, enable lost, link
                              # timeout expired) to the first output change toward zero
    still_after_s = 5.5       # the command is exactly 0 in every tick from this time on

Example::

    >>> from hil.scenarios import load_scenario
    >>> sc = load_scenario("paper-trapezoid")
    >>> sc.n_ticks
    1600
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from crane_shaper.crane_args import PRESET_NAMES
from host import wire
from host.design import DEFAULT_INSENSITIVITY, DEFAULT_MAX_AMPLITUDE_DEG, DEFAULT_VTOL

#: The firmware tick (s) and the default link timeout (s), from wire.json.
TICK_S: float = wire.DEFAULT_TICK_US / 1e6
LINK_TIMEOUT_S: float = wire.DEFAULT_LINK_TIMEOUT_US / 1e6
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

_SECTIONS = {"crane", "joystick", "radio", "firmware", "servo", "shaper", "targets"}
_TOP = {"name", "description", "duration_s", "seed"} | _SECTIONS


@dataclass(frozen=True)
class CraneSpec:
    """Which crane: ``preset`` (plant preset name) or ``file`` (a crane TOML file, absolute
    or relative to the working directory once loaded), and ``mode_scale`` (real / design modes)."""

    preset: str = "fmi"
    mode_scale: float = 1.0
    file: Path | None = None
    #: "ideal": the command drives the velocity loop unchanged; "crane": through the crane file's
    #: [actuator] (plant.actuator: dead band, side gains, rate limit, hysteresis, lag).
    actuator: str = "ideal"

    @property
    def label(self) -> str:
        """The crane's name in reports: the preset, or the crane file's stem."""
        return self.file.stem if self.file is not None else self.preset

    def load(self):
        """The crane (``plant.Crane``) this names, through ``crane_shaper.crane_args``
        (ValueError: one line naming the file and the item)."""
        from crane_shaper.crane_args import load_crane_source

        crane, _ = load_crane_source(self.file, None if self.file is not None else self.preset,
                                     flag="scenario crane.file")
        return crane


@dataclass(frozen=True)
class RadioSpec:
    """The joystick's path to the firmware: transport, XBee API mode, loss, outages (s)."""

    transport: str = "xbee"
    api_mode: int = 2
    loss: float = 0.0
    outages_s: tuple[tuple[float, float], ...] = ()
    ack: bool = True
    stop_s: tuple[tuple[float, float], ...] = ()
    disable_s: tuple[tuple[float, float], ...] = ()
    rogue_s: tuple[tuple[float, float], ...] = ()
    rogue_broadcast: bool = False
    replay_s: tuple[tuple[float, float, float], ...] = ()

    def flags_at(self, t_s: float) -> int:
        """The joystick payload flags (wire.JOY_FLAGS) the remote sends at time ``t_s`` (s)."""
        from host import wire

        flags = 0 if any(a <= t_s < b for a, b in self.disable_s) else wire.JOY_FLAGS["ENABLE"]
        if any(a <= t_s < b for a, b in self.stop_s):
            flags |= wire.JOY_FLAGS["STOP"]
        return flags

    @property
    def broadcast(self) -> bool:
        """Samples sent without MAC ACK (no retries: each loss is a lost sample); still unicast to
        the board (a broadcast would be dropped by its pairing)."""
        return not self.ack


@dataclass(frozen=True)
class FirmwareSpec:
    """Table parameters other than the taps: qualify time (ms), link timeout (s), deadband (Q15)."""

    qualify_ms: float = 200.0
    link_timeout_s: float = LINK_TIMEOUT_S
    deadband_q15: int = 0
    stop_immediate: bool = False
    #: The table carries the output stage's compensation of the crane file's [actuator]
    #: (host.actuator.compensation_block) and the shaper respects its rate limit.
    compensation: bool = False

    @property
    def qualify_ticks(self) -> int:
        """Qualify time in firmware ticks (TICK_S, rounded)."""
        return int(round(self.qualify_ms * 1e-3 / TICK_S))

    @property
    def link_timeout_ticks(self) -> int:
        """Link timeout in firmware ticks (TICK_S, rounded)."""
        return int(round(self.link_timeout_s / TICK_S))


@dataclass(frozen=True)
class ServoSpec:
    """Full speed (m/s per Q15 32767) and the velocity servo's first-order lag (s);
    ``None`` = the crane preset's own value."""

    full_speed_mps: float | None = None
    tau_s: float | None = None


@dataclass(frozen=True)
class ShaperSpec:
    """How the project's shaper is designed for the scenario's nominal crane (defaults: the
    design defaults of :mod:`host.design`)."""

    max_amplitude_deg: float = DEFAULT_MAX_AMPLITUDE_DEG
    insensitivity: float = DEFAULT_INSENSITIVITY
    vtol: float = DEFAULT_VTOL
    max_taps: int = 16


@dataclass(frozen=True)
class Targets:
    """Targets the suite checks; ``None`` = not checked."""

    residual_pct_max: float | None = None
    travel_m_max: float | None = None
    normal_stop: bool = False
    stop_latency_ticks_max: int | None = None
    still_after_s: float | None = None


@dataclass(frozen=True)
class Scenario:
    """One HIL scenario (see the module docstring for the file format)."""

    name: str
    description: str = ""
    duration_s: float = 8.0
    seed: int = 1
    crane: CraneSpec = field(default_factory=CraneSpec)
    joystick: dict[str, Any] = field(default_factory=lambda: {"profile": "trapezoid"})
    radio: RadioSpec = field(default_factory=RadioSpec)
    firmware: FirmwareSpec = field(default_factory=FirmwareSpec)
    servo: ServoSpec = field(default_factory=ServoSpec)
    shaper: ShaperSpec = field(default_factory=ShaperSpec)
    targets: Targets = field(default_factory=Targets)
    path: Path | None = None

    @property
    def n_ticks(self) -> int:
        """Number of 5 ms ticks in the run."""
        return int(round(self.duration_s / TICK_S))

    def with_changes(self, **changes: Any) -> "Scenario":
        """A copy with top-level fields replaced (dataclasses.replace)."""
        return replace(self, **changes)


def _check_keys(section: str, got: dict[str, Any], allowed: set[str]) -> None:
    unknown = set(got) - allowed
    if unknown:
        raise ValueError(f"scenario [{section}]: unknown key(s) {sorted(unknown)}; "
                         f"allowed: {sorted(allowed)}")


#: A scenario's name: it names its output folder (``hil-out/NAME``) and plot file, so it is a
#: name, never a path: letters, digits, ``.``, ``_``, ``-``, starting with a letter or digit,
#: at most 64 characters (no separator, no ``..``, nothing absolute).
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
#: Longest simulated run of a scenario (s); ``duration_s`` above it is refused.
MAX_DURATION_S = 3600.0
#: Accepted ``[crane] mode_scale`` (the true crane's modes over the nominal one's).
MODE_SCALE_RANGE = (0.01, 100.0)


def _positive(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"scenario {name} must be a number, got {value!r}") from None
    if not value > 0 or not math.isfinite(value):
        raise ValueError(f"scenario {name} must be a finite number > 0, got {value}")
    return value


def _nonneg(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"scenario {name} must be a number, got {value!r}") from None
    if not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"scenario {name} must be a finite number >= 0, got {value}")
    return value


def check_scenario_name(name: Any) -> str:
    """``name`` if it is a scenario name (:data:`NAME_PATTERN`), else ValueError.

    Parameters
    ----------
    name : Any
        The ``name`` of a scenario file.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        Not a string, empty, or with a character a name cannot have (``/``, ``\\``, ``..``
        at the start, a space...): a name is never a path.

    Examples
    --------
    >>> check_scenario_name("paper-trapezoid")
    'paper-trapezoid'
    >>> check_scenario_name("../x")
    Traceback (most recent call last):
    ...
    ValueError: scenario name: '../x' is not a name (letters, digits, '.', '_', '-', starting with a letter or digit, at most 64 characters; it names the output folder, never a path)
    """
    if not isinstance(name, str) or not name:
        raise ValueError("scenario name: missing or not a non-empty string")
    if not NAME_PATTERN.fullmatch(name):
        raise ValueError(f"scenario name: {name!r} is not a name (letters, digits, '.', '_', '-', "
                         "starting with a letter or digit, at most 64 characters; it names the "
                         "output folder, never a path)")
    return name


def _from_dict(data: dict[str, Any], path: Path | None) -> Scenario:
    _check_keys("top level", data, _TOP)
    check_scenario_name(data.get("name"))
    sec = {k: dict(data.get(k, {})) for k in _SECTIONS}
    for k, v in sec.items():
        if not isinstance(data.get(k, {}), dict):
            raise ValueError(f"scenario [{k}] must be a table")

    _check_keys("crane", sec["crane"], {"preset", "file", "mode_scale", "actuator"})
    c = sec["crane"]
    if "preset" in c and "file" in c:
        raise ValueError("scenario [crane]: give either preset or file, not both")
    crane_file = None
    if "file" in c:
        if not isinstance(c["file"], str) or not c["file"]:
            raise ValueError("scenario crane.file must be a path string")
        crane_file = Path(c["file"])
        if not crane_file.is_absolute() and path is not None:
            crane_file = path.parent / crane_file
        if not crane_file.is_file():
            raise ValueError(f"scenario crane.file: no such crane file {str(crane_file)!r}")
    preset_name = str(c.get("preset", "fmi"))
    if crane_file is None and preset_name not in PRESET_NAMES:
        raise ValueError(f"scenario crane.preset must be one of {', '.join(PRESET_NAMES)}, "
                         f"got {preset_name!r}")
    actuator = c.get("actuator", "ideal")
    if actuator not in ("ideal", "crane"):
        raise ValueError(f"scenario crane.actuator must be 'ideal' or 'crane', got {actuator!r}")
    crane = CraneSpec(preset=preset_name, file=crane_file,
                      mode_scale=_positive("crane.mode_scale", c.get("mode_scale", 1.0)), actuator=actuator)
    if not MODE_SCALE_RANGE[0] <= crane.mode_scale <= MODE_SCALE_RANGE[1]:
        raise ValueError(f"scenario crane.mode_scale must be in [{MODE_SCALE_RANGE[0]:g}, "
                         f"{MODE_SCALE_RANGE[1]:g}], got {crane.mode_scale:g}")

    _check_keys("radio", sec["radio"], {"transport", "api_mode", "loss", "outages_s", "ack", "stop_s", "disable_s",
                                        "rogue_s", "rogue_broadcast", "replay_s"})
    r = sec["radio"]
    transport = str(r.get("transport", "xbee"))
    if transport not in ("xbee", "direct"):
        raise ValueError(f"scenario radio.transport must be 'xbee' or 'direct', got {transport!r}")
    api_mode = int(r.get("api_mode", 2))
    if api_mode not in (1, 2):
        raise ValueError(f"scenario radio.api_mode must be 1 or 2, got {api_mode}")
    loss = float(r.get("loss", 0.0))
    if not 0.0 <= loss < 1.0:
        raise ValueError(f"scenario radio.loss must be in [0, 1), got {loss}")
    windows = {}
    for key in ("outages_s", "stop_s", "disable_s", "rogue_s"):
        windows[key] = []
        for item in r.get(key, []):
            try:
                start_s, end_s = (_nonneg(f"radio.{key}", v) for v in item)
            except (TypeError, ValueError):
                start_s = end_s = 0.0
            if not start_s < end_s:
                raise ValueError(f"scenario radio.{key}: each entry must be [start_s, end_s] "
                                 f"with 0 <= start < end, got {item!r}")
            windows[key].append((start_s, end_s))
    replays = []
    for item in r.get("replay_s", []):
        try:
            a_s, b_s, at_s = (_nonneg("radio.replay_s", v) for v in item)
        except (TypeError, ValueError):
            a_s = b_s = at_s = 0.0
        if not a_s < b_s <= at_s:
            raise ValueError(f"scenario radio.replay_s: each entry must be [from_s, to_s, at_s] with "
                             f"0 <= from < to <= at, got {item!r}")
        replays.append((a_s, b_s, at_s))
    outages = windows["outages_s"]
    if transport == "direct" and (loss or outages or windows["stop_s"] or windows["disable_s"]
                                  or windows["rogue_s"] or replays):
        raise ValueError("scenario radio: loss/outages_s/stop_s/disable_s/rogue_s/replay_s need transport = 'xbee'")
    radio = RadioSpec(transport, api_mode, loss, tuple(outages), bool(r.get("ack", True)),
                      tuple(windows["stop_s"]), tuple(windows["disable_s"]), tuple(windows["rogue_s"]),
                      bool(r.get("rogue_broadcast", False)), tuple(replays))

    _check_keys("firmware", sec["firmware"], {"qualify_ms", "qualify_s", "link_timeout_s", "deadband_q15",
                                              "stop_immediate", "compensation"})
    f = sec["firmware"]
    if "qualify_s" in f:
        if "qualify_ms" in f:
            raise ValueError("scenario firmware: give qualify_ms, not both qualify_ms and qualify_s")
        from crane_shaper.vocab import warn_deprecated
        warn_deprecated("scenario key firmware.qualify_s", "qualify_ms")
        qualify_ms = 1e3 * float(f["qualify_s"])
    else:
        qualify_ms = float(f.get("qualify_ms", 200.0))
    if not (qualify_ms >= 0 and math.isfinite(qualify_ms)):
        raise ValueError(f"scenario firmware.qualify_ms must be finite and >= 0, got {qualify_ms:g}")
    fw = FirmwareSpec(qualify_ms, _positive("firmware.link_timeout_s", f.get("link_timeout_s", LINK_TIMEOUT_S)),
                      int(f.get("deadband_q15", 0)), bool(f.get("stop_immediate", False)),
                      bool(f.get("compensation", False)))
    if not 0 <= fw.deadband_q15 <= 32767:
        raise ValueError(f"scenario firmware.deadband_q15 must be in 0..32767, got {fw.deadband_q15}")

    _check_keys("servo", sec["servo"], {"full_speed_mps", "tau_s"})
    s = sec["servo"]
    tau_s = None if "tau_s" not in s else float(s["tau_s"])
    if tau_s is not None and tau_s < 0:
        raise ValueError(f"scenario servo.tau_s must be >= 0, got {tau_s}")
    full = None if "full_speed_mps" not in s else _positive("servo.full_speed_mps", s["full_speed_mps"])
    servo = ServoSpec(full, tau_s)

    _check_keys("shaper", sec["shaper"], {"max_amplitude_deg", "insensitivity", "vtol", "max_taps"})
    sh = sec["shaper"]
    shaper = ShaperSpec(_positive("shaper.max_amplitude_deg", sh.get("max_amplitude_deg", DEFAULT_MAX_AMPLITUDE_DEG)),
                        float(sh.get("insensitivity", DEFAULT_INSENSITIVITY)),
                        _positive("shaper.vtol", sh.get("vtol", DEFAULT_VTOL)),
                        int(sh.get("max_taps", 16)))
    if not 0 <= shaper.insensitivity < 2:
        raise ValueError(f"scenario shaper.insensitivity must be in [0, 2), got {shaper.insensitivity}")
    if shaper.max_taps < 1:
        raise ValueError(f"scenario shaper.max_taps must be >= 1, got {shaper.max_taps}")

    _check_keys("targets", sec["targets"], {"residual_pct_max", "travel_m_max", "normal_stop",
                                            "stop_latency_ticks_max", "still_after_s"})
    t = sec["targets"]
    targets = Targets(
        residual_pct_max=None if "residual_pct_max" not in t else _positive("targets.residual_pct_max",
                                                                            t["residual_pct_max"]),
        travel_m_max=None if "travel_m_max" not in t else _nonneg("targets.travel_m_max", t["travel_m_max"]),
        normal_stop=bool(t.get("normal_stop", False)),
        stop_latency_ticks_max=None if "stop_latency_ticks_max" not in t else int(
            _nonneg("targets.stop_latency_ticks_max", t["stop_latency_ticks_max"])),
        still_after_s=None if "still_after_s" not in t else _nonneg("targets.still_after_s", t["still_after_s"]))

    joystick = sec["joystick"] if "joystick" in data else {"profile": "trapezoid"}
    if "profile" not in joystick:
        raise ValueError("scenario [joystick]: 'profile' is required")

    duration_s = _positive("duration_s", data.get("duration_s", 8.0))
    if duration_s > MAX_DURATION_S:
        raise ValueError(f"scenario duration_s must be at most {MAX_DURATION_S:g} s, got {duration_s:g}")
    return Scenario(name=data["name"], description=str(data.get("description", "")),
                    duration_s=duration_s, seed=int(data.get("seed", 1)), crane=crane,
                    joystick=joystick, radio=radio, firmware=fw, servo=servo, shaper=shaper,
                    targets=targets, path=path)


def parse_scenario(text: str, path: Path | None = None) -> Scenario:
    """Parse a scenario from TOML text; raises ValueError naming the bad key."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scenario {path or '<text>'}: not valid TOML: {exc}") from exc
    try:
        return _from_dict(data, path)
    except (TypeError, OverflowError) as exc:   # a value of the wrong kind (a list for a number...)
        raise ValueError(f"scenario {path or '<text>'}: a value of the wrong type or size: {exc}") from None


def scenario_names() -> list[str]:
    """Names of the scenarios shipped in hil/scenarios/ (file stems), sorted."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``"paper-trapezoid"``) or any TOML file by path."""
    p = Path(name_or_path)
    if not p.suffix:
        p = SCENARIO_DIR / f"{name_or_path}.toml"
    if not p.is_file():
        raise ValueError(f"scenario: no such scenario {name_or_path!r} "
                         f"(known: {', '.join(scenario_names())})")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"scenario: cannot read {p}: {exc.strerror or exc}") from None
    return parse_scenario(text, p)
