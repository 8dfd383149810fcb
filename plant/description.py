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
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

__all__ = ["Link", "Crane", "load_crane", "crane_from_dict", "preset", "PRESETS", "preset_path",
           "FIG7_THETA_DEG", "FIG8_THETA_DEG"]

#: Initial link angles of the paper's Fig. 7 (first-mode-like free vibration), deg.
FIG7_THETA_DEG = (31.84, 26.39)
#: Initial link angles of the paper's Fig. 8 (second-mode-like free vibration), deg.
FIG8_THETA_DEG = (35.65, -14.42)

PRESETS = ("fmi", "hydraulic")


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


def _in_range(name: str, v: float, value: Any) -> float:
    lo, hi = RANGES[name.rsplit(".", 1)[-1]]
    if v < lo or v > hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")
    return v


def _positive(name: str, value: Any) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return _in_range(name, v, value)


def _nonneg(name: str, value: Any) -> float:
    v = _finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must not be negative, got {value!r}")
    return _in_range(name, v, value)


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

    def __post_init__(self) -> None:
        _positive("trolley.mass_kg", self.trolley_mass_kg)
        _positive("g_mps2", self.g_mps2)
        _nonneg("servo.tau_s", self.servo_tau_s)
        _positive("trolley.full_speed_mps", self.full_speed_mps)
        if self.link2.cable:
            raise ValueError("link2 must be a massive link, not a cable (the payload hangs at its end)")
        if self.link2.com_m == 0.0:
            raise ValueError("link2.com_m must be positive (a link whose centre is on its pin has no restoring moment)")

    def replace(self, **changes: Any) -> "Crane":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


_LINK_KEYS = {"length_m", "com_m", "mass_kg", "inertia_kgm2", "damping_nms", "cable"}
_TOP_KEYS = {"name", "g_mps2", "trolley", "servo", "link1", "link2"}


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
    return Crane(link1=_link_from(data["link1"], "link1"), link2=_link_from(data["link2"], "link2"),
                 trolley_mass_kg=trolley.get("mass_kg", 0.585),
                 g_mps2=data.get("g_mps2", 9.81), servo_tau_s=servo.get("tau_s", 0.0),
                 full_speed_mps=trolley.get("full_speed_mps", 1.0),
                 name=str(data.get("name", name)))


def load_crane(path_toml: str | Path) -> Crane:
    """Load a crane from a TOML file (tables [link1], [link2], optional [trolley], [servo]).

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
    """A built-in crane: ``"fmi"`` (the paper's Table 1, corrected) or ``"hydraulic"`` (cable + rod).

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
