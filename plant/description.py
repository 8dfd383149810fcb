"""Crane descriptions: two links hanging from a trolley, loaded from TOML and validated.

Conventions used everywhere in :mod:`plant`:

* x to the right (the trolley's positive travel), y up, g acting in -y.
* A link angle ``theta`` is measured from the downward vertical, positive
  counter-clockwise, i.e. positive when the link's lower end is displaced
  towards +x.  When the trolley accelerates towards +x the links swing back,
  to negative angles.  The paper's Figs. 7 and 8 give their initial angles as
  "clockwise"/"counter-clockwise"; free vibration is mirror symmetric, so the
  paper's "both clockwise" Fig. 7 condition is used here as
  ``theta = (+31.84, +26.39) deg`` and Fig. 8 as ``(+35.65, -14.42) deg``.
* Link 1 hangs from the trolley at its upper pin; link 2 hangs from the lower
  pin of link 1.  ``com_m`` is the distance of the centre of mass from the
  link's upper pin, ``inertia_kgm2`` the moment of inertia about the centre.
"""
from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from .actuator import IDEAL as IDEAL_ACTUATOR
from .actuator import Actuator, actuator_from_dict

__all__ = ["Link", "Crane", "Load", "Envelope", "load_crane", "crane_from_dict", "preset", "PRESETS",
           "preset_path", "FIG7_THETA_DEG", "FIG8_THETA_DEG", "LOAD_NAME_PATTERN"]

#: Initial link angles of the paper's Fig. 7 (first-mode-like free vibration), deg.
FIG7_THETA_DEG = (31.84, 26.39)
#: Initial link angles of the paper's Fig. 8 (second-mode-like free vibration), deg.
FIG8_THETA_DEG = (35.65, -14.42)

PRESETS = ("fmi", "hydraulic", "bay")

#: A load's name in ``[[envelope.load]]``: it names a column of ``plant envelope`` and may be
#: given on command lines, so letters, digits, ``.``, ``_``, ``-``, starting with a letter or
#: digit, at most 64 characters.
LOAD_NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}"


#: The accepted range of each number of a crane description, by its key (unit in the key):
#: far beyond any real crane, and small enough that the modes (f ~ sqrt(g / L)) and the
#: simulation stay finite and meaningful. A value outside is refused, naming the key
#: (docs/crane-file.md, "Errors").
RANGES: dict[str, tuple[float, float]] = {
    "length_m": (1e-3, 1e3),
    "com_m": (0.0, 1e3),
    "mass_kg": (1e-6, 1e6),
    "inertia_kgm2": (0.0, 1e6),
    "damping_nms": (0.0, 1e6),
    "g_mps2": (0.1, 100.0),
    "tau_s": (0.0, 100.0),
    "full_speed_mps": (1e-3, 100.0),
}


def _in_range(name: str, v: float, value: Any, key: str | None = None) -> float:
    lo, hi = RANGES[key or name.rsplit(".", 1)[-1]]
    if v < lo or v > hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")
    return v


def _positive(name: str, value: Any, key: str | None = None) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return _in_range(name, v, value, key)


def _nonneg(name: str, value: Any, key: str | None = None) -> float:
    v = _finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must not be negative, got {value!r}")
    return _in_range(name, v, value, key)


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Link:
    """One link of the payload.

    Attributes:
        length_m: pin-to-pin length, m (> 0).
        com_m: centre of mass measured from the upper pin, m (0 <= com_m <= length_m).
        mass_kg: mass, kg (> 0; 0 only for a cable).
        inertia_kgm2: moment of inertia about the centre of mass, kg m^2 (>= 0;
            0 is a point mass, usable in the linear model only).
        damping_nms: viscous damping of the joint at the link's upper pin,
            N m s/rad (torque = -damping * relative angular velocity).
        cable: a massless cable (the paper's composite revolute-revolute joint);
            mass, centre and inertia must then be 0.
        name: used in error messages.

    Example:
        >>> Link(length_m=0.14, com_m=0.07, mass_kg=0.07434, inertia_kgm2=1.21422e-4).length_m
        0.14
    """

    length_m: float
    com_m: float = 0.0
    mass_kg: float = 0.0
    inertia_kgm2: float = 0.0
    damping_nms: float = 0.0
    cable: bool = False
    name: str = "link"

    def __post_init__(self) -> None:
        n = self.name
        _positive(f"{n}.length_m", self.length_m)
        _nonneg(f"{n}.damping_nms", self.damping_nms)
        if self.cable:
            for key in ("com_m", "mass_kg", "inertia_kgm2"):
                if _finite(f"{n}.{key}", getattr(self, key)) != 0.0:
                    raise ValueError(f"{n}.{key} must be 0 for a massless cable link")
            return
        _positive(f"{n}.mass_kg", self.mass_kg)
        _nonneg(f"{n}.inertia_kgm2", self.inertia_kgm2)
        com = _nonneg(f"{n}.com_m", self.com_m)
        if com > self.length_m:
            raise ValueError(f"{n}.com_m ({com}) must not exceed {n}.length_m ({self.length_m})")

    @property
    def is_point_mass(self) -> bool:
        """True for a massive link with zero inertia about its centre."""
        return (not self.cable) and self.inertia_kgm2 == 0.0

    @staticmethod
    def uniform_rod(length_m: float, mass_kg: float, name: str = "link",
                    damping_nms: float = 0.0) -> "Link":
        """A uniform slender rod: com at mid-length, inertia m l^2 / 12.

        Example:
            >>> round(Link.uniform_rod(0.14, 0.07434).inertia_kgm2, 9)
            0.000121422
        """
        return Link(length_m=length_m, com_m=length_m / 2, mass_kg=mass_kg,
                    inertia_kgm2=mass_kg * length_m ** 2 / 12.0, damping_nms=damping_nms, name=name)

    @staticmethod
    def cable_link(length_m: float, name: str = "link1") -> "Link":
        """A massless cable of the given length, m."""
        return Link(length_m=length_m, cable=True, name=name)


@dataclass(frozen=True)
class Load:
    """One payload of a crane's envelope: the link 2 it hangs (sling and load), and the hook.

    A load replaces the crane's link 2 (pinned at the hook: link 1's lower pin) and, where the
    load changes the hook, link 1's mass and inertia; everything else is the crane's own.

    Attributes:
        name: the load's name (:data:`LOAD_NAME_PATTERN`), unique in its envelope.
        length_m: link 2's pin-to-end length, m.
        com_m: link 2's centre of mass below the hook pin, m (0 < com_m <= length_m).
        mass_kg: link 2's mass (sling and payload), kg.
        inertia_kgm2: link 2's moment of inertia about its own centre of mass, kg m^2.
        damping_nms: viscous damping at the hook pin, N m s/rad (the crane file's
            ``[link2] damping_nms`` when a ``[[envelope.load]]`` leaves it out).
        link1_mass_kg: the hook's (link 1's) mass with this load, kg; None = the crane's.
        link1_inertia_kgm2: link 1's inertia about its centre with this load, kg m^2;
            None = the crane's.

    Example:
        >>> Load("empty", length_m=1.5, com_m=0.75, mass_kg=7.0, inertia_kgm2=1.3125).link2().mass_kg
        7.0
    """

    name: str
    length_m: float
    com_m: float
    mass_kg: float
    inertia_kgm2: float
    damping_nms: float = 0.0
    link1_mass_kg: float | None = None
    link1_inertia_kgm2: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not re.fullmatch(LOAD_NAME_PATTERN, self.name):
            raise ValueError(f"envelope load name must be letters, digits, '.', '_' or '-', starting "
                             f"with a letter or digit, at most 64 characters, got {self.name!r}")
        link = self.link2()
        if link.com_m == 0.0:
            raise ValueError(f"{self._label}.com_m must be positive (a link whose centre is on its pin "
                             "has no restoring moment)")
        if self.link1_mass_kg is not None:
            _positive(f"{self._label}.link1_mass_kg", self.link1_mass_kg, "mass_kg")
        if self.link1_inertia_kgm2 is not None:
            _nonneg(f"{self._label}.link1_inertia_kgm2", self.link1_inertia_kgm2, "inertia_kgm2")

    @property
    def _label(self) -> str:
        return f"envelope.load[{self.name}]"

    @property
    def changes_hook(self) -> bool:
        """True if the load sets link 1's mass or inertia."""
        return self.link1_mass_kg is not None or self.link1_inertia_kgm2 is not None

    def link2(self) -> Link:
        """The load as the crane's link 2 (validated as a link: ranges, com_m <= length_m).

        Example:
            >>> Load("box", 2.5, 2.0, 500.0, 80.0).link2().name
            'link2'
        """
        Link(length_m=self.length_m, com_m=self.com_m, mass_kg=self.mass_kg,
             inertia_kgm2=self.inertia_kgm2, damping_nms=self.damping_nms, name=self._label)
        return Link(length_m=float(self.length_m), com_m=float(self.com_m), mass_kg=float(self.mass_kg),
                    inertia_kgm2=float(self.inertia_kgm2), damping_nms=float(self.damping_nms),
                    name="link2")


@dataclass(frozen=True)
class Envelope:
    """The operating envelope of a crane: the hoisted link's length range and the loads.

    The hoisted link is always link 1 (the rope from the trolley to the hook). Hoisting moves
    link 1's lower pin (the hook) and keeps link 1's mass with it: the distance from link 1's
    centre of mass to its lower pin, ``length_m - com_m`` of the crane file, stays fixed, so
    ``com_m = length_m - (file length_m - file com_m)`` follows the length (a rope with the hook
    block at its lower end: ``com_m = length_m`` in the file, and the centre stays at the pin);
    link 1's mass and inertia about its centre do not change (the rope's own mass is left out).
    A massless cable has nothing to move: only its length changes.

    Attributes:
        length_min_m, length_max_m: the hoisted length's range, m (min < max).
        loads: the payloads, each a :class:`Load` (possibly none: then the crane's own link 2
            is the only load).

    Example:
        >>> e = Envelope(1.0, 10.0, (Load("empty", 1.5, 0.75, 7.0, 1.3125),)); e.load("empty").mass_kg
        7.0
    """

    length_min_m: float
    length_max_m: float
    loads: tuple[Load, ...] = ()

    def __post_init__(self) -> None:
        lo = _positive("envelope.length_min_m", self.length_min_m, "length_m")
        hi = _positive("envelope.length_max_m", self.length_max_m, "length_m")
        if not lo < hi:
            raise ValueError(f"envelope.length_min_m ({self.length_min_m}) must be below "
                             f"envelope.length_max_m ({self.length_max_m})")
        loads = tuple(self.loads)
        for ld in loads:
            if not isinstance(ld, Load):
                raise ValueError(f"envelope loads must be Load objects, got {ld!r}")
        names = [ld.name for ld in loads]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"envelope load names must be unique: {', '.join(dup)} repeated")
        object.__setattr__(self, "length_min_m", lo)
        object.__setattr__(self, "length_max_m", hi)
        object.__setattr__(self, "loads", loads)

    @property
    def load_names(self) -> tuple[str, ...]:
        """The loads' names, in file order."""
        return tuple(ld.name for ld in self.loads)

    def load(self, name: str) -> Load:
        """The load of that name (ValueError naming the known ones if there is none)."""
        for ld in self.loads:
            if ld.name == name:
                return ld
        known = ", ".join(self.load_names) or "none"
        raise ValueError(f"no load {name!r} in the envelope (loads: {known})")

    def contains(self, length_m: float) -> bool:
        """True if ``length_min_m <= length_m <= length_max_m``."""
        return self.length_min_m <= length_m <= self.length_max_m


@dataclass(frozen=True)
class Crane:
    """A trolley with a two-link payload.

    Attributes:
        link1: the link hanging from the trolley.
        link2: the link hanging from link 1 (must carry mass: not a cable).
        trolley_mass_kg: mass of the trolley body, kg (its motion is prescribed,
            so it does not change the swing).
        g_mps2: gravity, m/s^2.
        servo_tau_s: time constant of the trolley's first-order velocity loop, s
            (0 = ideal: the trolley follows the command exactly).
        full_speed_mps: trolley speed of a full-scale (Q15 32767) command, m/s.
        name: preset or file name.
        envelope: the operating envelope (hoisted length range and loads), or None for a
            crane of one fixed configuration. ``link1.length_m`` must lie inside its range.
        actuator: the valve or drive between the firmware's command and the velocity loop
            (:class:`plant.actuator.Actuator`, the file's ``[actuator]``); the ideal one when
            the file has none.

    Example:
        >>> c = preset("fmi"); c.link1.length_m, c.link2.mass_kg
        (0.165, 0.07434)
    """

    link1: Link
    link2: Link
    trolley_mass_kg: float = 0.585
    g_mps2: float = 9.81
    servo_tau_s: float = 0.0
    full_speed_mps: float = 1.0
    name: str = "crane"
    envelope: Envelope | None = None
    #: Not in the repr: the shaper's design does not depend on it (hil's design cache is keyed
    #: on the repr); the rate limit enters afterwards (host.actuator.design_for_actuator).
    actuator: Actuator = dataclasses.field(default=IDEAL_ACTUATOR, repr=False)

    def __post_init__(self) -> None:
        _positive("trolley.mass_kg", self.trolley_mass_kg)
        _positive("g_mps2", self.g_mps2)
        _nonneg("servo.tau_s", self.servo_tau_s)
        _positive("trolley.full_speed_mps", self.full_speed_mps)
        if self.link2.cable:
            raise ValueError("link2 must be a massive link, not a cable (the payload hangs at its end)")
        if self.link2.com_m == 0.0:
            raise ValueError("link2.com_m must be positive (a link whose centre is on its pin has no restoring moment)")
        if self.envelope is not None:
            self._check_envelope(self.envelope)

    def _check_envelope(self, env: Envelope) -> None:
        if not isinstance(env, Envelope):
            raise ValueError(f"envelope must be an Envelope, got {env!r}")
        l1 = self.link1
        if not env.contains(l1.length_m):
            raise ValueError(f"link1.length_m ({l1.length_m:g}) must lie in the envelope's range "
                             f"[{env.length_min_m:g}, {env.length_max_m:g}]")
        if not l1.cable and env.length_min_m < self.hook_offset_m:
            raise ValueError(f"envelope.length_min_m ({env.length_min_m:g}) must not be below link 1's "
                             f"centre-to-lower-pin distance link1.length_m - link1.com_m "
                             f"({self.hook_offset_m:g}): hoisting keeps that distance")
        for ld in env.loads:
            if l1.cable and ld.changes_hook:
                raise ValueError(f"envelope.load[{ld.name}] sets link1 mass values, but link1 is a "
                                 "massless cable")

    @property
    def hook_offset_m(self) -> float:
        """Distance from link 1's centre of mass down to its lower pin, m (``length_m - com_m``;
        0 for a cable): what hoisting keeps fixed (:class:`Envelope`)."""
        l1 = self.link1
        return 0.0 if l1.cable else l1.length_m - l1.com_m

    def replace(self, **changes: Any) -> "Crane":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


_LINK_KEYS = {"length_m", "com_m", "mass_kg", "inertia_kgm2", "damping_nms", "cable"}
_TOP_KEYS = {"name", "g_mps2", "trolley", "servo", "link1", "link2", "envelope", "actuator"}
_ENVELOPE_KEYS = {"length_min_m", "length_max_m", "load"}
_LOAD_KEYS = {"name", "length_m", "com_m", "mass_kg", "inertia_kgm2", "damping_nms", "link1_mass_kg",
              "link1_inertia_kgm2"}
_LOAD_LINK2 = ("length_m", "com_m", "mass_kg", "inertia_kgm2")


def _link_from(table: Any, name: str) -> Link:
    if not isinstance(table, Mapping):
        raise ValueError(f"[{name}] must be a table")
    unknown = set(table) - _LINK_KEYS
    if unknown:
        raise ValueError(f"[{name}] has unknown key(s): {', '.join(sorted(unknown))}")
    cable = table.get("cable", False)
    if not isinstance(cable, bool):
        raise ValueError(f"{name}.cable must be true or false")
    if "length_m" not in table:
        raise ValueError(f"[{name}] needs length_m")
    if not cable:
        for key in ("com_m", "mass_kg", "inertia_kgm2"):
            if key not in table:
                raise ValueError(f"[{name}] needs {key}")
    return Link(length_m=table["length_m"], com_m=table.get("com_m", 0.0),
                mass_kg=table.get("mass_kg", 0.0), inertia_kgm2=table.get("inertia_kgm2", 0.0),
                damping_nms=table.get("damping_nms", 0.0), cable=cable, name=name)


def _envelope_from(table: Any, link2: Link) -> Envelope:
    if not isinstance(table, Mapping):
        raise ValueError("[envelope] must be a table")
    unknown = set(table) - _ENVELOPE_KEYS
    if unknown:
        raise ValueError(f"[envelope] has unknown key(s): {', '.join(sorted(unknown))}")
    for key in ("length_min_m", "length_max_m"):
        if key not in table:
            raise ValueError(f"[envelope] needs {key}")
    raw = table.get("load", [])
    if not isinstance(raw, list) or not all(isinstance(t, Mapping) for t in raw):
        raise ValueError("envelope.load must be an array of tables ([[envelope.load]])")
    loads = []
    for k, t in enumerate(raw, start=1):
        where = f"[[envelope.load]] number {k}"
        unknown = set(t) - _LOAD_KEYS
        if unknown:
            raise ValueError(f"{where} has unknown key(s): {', '.join(sorted(unknown))}")
        if "name" not in t:
            raise ValueError(f"{where} needs name")
        given = [key for key in _LOAD_LINK2 if key in t]
        if not given:   # the file's own [link2]: its numbers are not repeated
            t = {**t, **{key: getattr(link2, key) for key in _LOAD_LINK2}}
        for key in _LOAD_LINK2:
            if key not in t:
                raise ValueError(f"{where} needs {key} (or none of {', '.join(_LOAD_LINK2)}: "
                                 "the file's own [link2])")
        loads.append(Load(name=t["name"], length_m=t["length_m"], com_m=t["com_m"], mass_kg=t["mass_kg"],
                          inertia_kgm2=t["inertia_kgm2"],
                          damping_nms=t.get("damping_nms", link2.damping_nms),
                          link1_mass_kg=t.get("link1_mass_kg"),
                          link1_inertia_kgm2=t.get("link1_inertia_kgm2")))
    return Envelope(length_min_m=table["length_min_m"], length_max_m=table["length_max_m"],
                    loads=tuple(loads))


def crane_from_dict(data: Mapping[str, Any], name: str = "crane") -> Crane:
    """Build a :class:`Crane` from a parsed TOML mapping (see presets/fmi.toml).

    Raises ValueError naming the offending table or key.

    Example:
        >>> crane_from_dict({"link1": {"length_m": 1.0, "cable": True},
        ...                  "link2": {"length_m": 0.5, "com_m": 0.25, "mass_kg": 2.0,
        ...                            "inertia_kgm2": 2.0 * 0.25 / 12}}).link1.cable
        True
    """
    if not isinstance(data, Mapping):
        raise ValueError("crane description must be a table")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ValueError(f"crane description has unknown key(s): {', '.join(sorted(unknown))}")
    for key in ("link1", "link2"):
        if key not in data:
            raise ValueError(f"crane description needs a [{key}] table")
    trolley = data.get("trolley", {})
    servo = data.get("servo", {})
    for tname, table, keys in (("trolley", trolley, {"mass_kg", "full_speed_mps"}),
                               ("servo", servo, {"tau_s"})):
        if not isinstance(table, Mapping):
            raise ValueError(f"[{tname}] must be a table")
        bad = set(table) - keys
        if bad:
            raise ValueError(f"[{tname}] has unknown key(s): {', '.join(sorted(bad))}")
    link1 = _link_from(data["link1"], "link1")
    link2 = _link_from(data["link2"], "link2")
    envelope = _envelope_from(data["envelope"], link2) if "envelope" in data else None
    return Crane(link1=link1, link2=link2,
                 trolley_mass_kg=trolley.get("mass_kg", 0.585),
                 g_mps2=data.get("g_mps2", 9.81), servo_tau_s=servo.get("tau_s", 0.0),
                 full_speed_mps=trolley.get("full_speed_mps", 1.0),
                 name=str(data.get("name", name)), envelope=envelope,
                 actuator=actuator_from_dict(data["actuator"]) if "actuator" in data else IDEAL_ACTUATOR)


def load_crane(path_toml: str | Path) -> Crane:
    """Load a crane from a TOML file (tables [link1], [link2], optional [trolley], [servo], [envelope]).

    Raises ValueError naming the file and the bad item.

    Example:
        >>> load_crane(preset_path("fmi")).name
        'fmi'
    """
    path = Path(str(path_toml))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read crane description {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    try:
        return crane_from_dict(data, name=path.stem)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def preset(name: str) -> Crane:
    """A built-in crane: ``"fmi"`` (the paper's Table 1, corrected), ``"hydraulic"`` (cable + rod)
    or ``"bay"`` (a 5 t single-girder bay crane with a 1-10 m hoist and three loads: its envelope).

    Example:
        >>> preset("hydraulic").link1.cable
        True
    """
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {name!r}")
    return crane_from_dict(tomllib.loads(preset_path(name).read_text(encoding="utf-8")), name=name)


def preset_path(name: str) -> Path:
    """Path of a preset's TOML file."""
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {name!r}")
    return Path(__file__).resolve().parent / "presets" / f"{name}.toml"
