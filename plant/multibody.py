"""Planar multibody dynamics in body coordinates (Nikravesh), compiled with numba.

Every body has coordinates ``c_b = (x, y, phi)`` of its centre of mass and the
angle of its local xi axis from the global x axis; the mass matrix is diagonal.
Joints add constraint equations ``Phi(c, t) = 0``:

* ``revolute``: point s_i of body i coincides with point s_j of body j (2 eqs).
* ``translational``: body i slides on body j along its local axis u_i through
  s_i, without relative rotation (2 eqs).
* ``distance`` (the composite revolute-revolute joint, a massless rigid cable):
  |P_j - P_i| = length (1 eq).
* ``driver``: coordinate ``x`` (or ``y``/``phi``) of a body equals the trolley
  servo's position xs(t) (1 eq, rheonomic).

Hoisting (``Joint(hoisted=True)``; :func:`crane_system` marks link 1's upper joint): the hoisted
length L(t) = L_ref + dL(t) is prescribed, a rheonomic constraint.  A hoisted revolute's point
on body j moves by -dL along body j's xi axis (the rope pays out of the link: the pin climbs
the link, the link's centre keeps its distance to the lower pin); a hoisted distance joint
(a cable) has length L_ref + dL.  Their Phi' and gamma gain the terms of the moving point
(-A_j s_j'; 2 w_j B_j s_j' + A_j s_j'') or length (-L L'; L'^2 + L L''), and a jump of the
hoisting speed is an impulse, projected like the ideal servo's.

Ground is body index -1 (its points are global).  The equations of motion are
eq. 35, ``[M -D^T; D 0] [c''; lambda] = [h; gamma]``, with Baumgarte
stabilization ``D c'' = gamma - 2 alpha Phi' - beta^2 Phi`` (eq. 37; alpha = beta
= 20 by default).  They are solved through the Schur complement
``(D M^-1 D^T) lambda = rhs - D M^-1 h`` (Cholesky), integrated by classical
fixed-step RK4 in a numba kernel; steps are aligned with every breakpoint of
the command.  An ideal servo (tau = 0) follows velocity jumps of the command
as impulses: the body velocities are projected onto the new velocity
constraints with the mass-weighted (impact) projection.

Joint damping: viscous torque ``-b (w_i - w_j)`` at revolute joints and force
``-b v_rel`` along a translational joint's axis.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ._kernel import (JT_DIST, JT_DRIVER, JT_REV, JT_TRANS, _accel_only, _constraints, _forces,
                      _simulate, _step_cmd, _violation)
from .description import RANGES, Crane
from .profiles import LengthProfile, Profile, length_profile

__all__ = ["Body", "Joint", "MultibodySystem", "MultibodyCrane", "crane_system", "load_system",
           "system_from_dict", "DEFAULT_STEP_S"]

_JT_NAMES = {"revolute": JT_REV, "translational": JT_TRANS, "distance": JT_DIST, "driver": JT_DRIVER}
_JT_ROWS = {JT_REV: 2, JT_TRANS: 2, JT_DIST: 1, JT_DRIVER: 1}
_COORD = {"x": 0, "y": 1, "phi": 2}

#: Default RK4 step, s (angle error ~3e-6 deg over 20 s of large swing on the Table 1 crane).
DEFAULT_STEP_S = 1.0e-3


# ============================================================================ description


@dataclass(frozen=True)
class Body:
    """A rigid body: mass (kg), inertia about its centre (kg m^2), initial pose (m, m, rad)."""

    name: str
    mass_kg: float
    inertia_kgm2: float
    x_m: float = 0.0
    y_m: float = 0.0
    phi_rad: float = 0.0


@dataclass(frozen=True)
class Joint:
    """A joint between body_i and body_j (names; "ground" for the fixed frame).

    kind: "revolute" | "translational" | "distance" | "driver".
    point_i, point_j: local points (m) on each body (global for ground).
    axis_i: local sliding axis of body_i (translational).
    length_m: distance joint length.  coordinate: "x" | "y" | "phi" (driver, on body_i).
    damping: N m s/rad (revolute) or N s/m (translational).
    hoisted: the joint follows the prescribed hoisted length (revolute: its point on body_j
        moves along body_j's xi axis; distance: its length changes); at most one joint.
    """

    name: str
    kind: str
    body_i: str
    body_j: str = "ground"
    point_i: tuple[float, float] = (0.0, 0.0)
    point_j: tuple[float, float] = (0.0, 0.0)
    axis_i: tuple[float, float] = (1.0, 0.0)
    length_m: float = 0.0
    coordinate: str = "x"
    damping: float = 0.0
    hoisted: bool = False


@dataclass
class MultibodySystem:
    """A general planar multibody system, compiled to arrays for the numba kernel.

    ``angle_outputs`` lists how each reported angle (deg, from the downward
    vertical, counter-clockwise positive) is measured: ``("body", name)`` uses
    the body's xi axis (pointing from its upper pin down the link), or
    ``("line", body_a, point_a, body_b, point_b)`` the line from point a down to b.

    Raises ValueError naming the bad body or joint (missing body, non-positive
    mass, a joint that over-constrains the system).
    """

    bodies: Sequence[Body]
    joints: Sequence[Joint]
    g_mps2: float = 9.81
    angle_outputs: Sequence[tuple] = field(default_factory=list)

    def __post_init__(self) -> None:
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            raise ValueError("body names must be unique")
        if "ground" in names:
            raise ValueError("'ground' is reserved for the fixed frame")
        if not self.bodies:
            raise ValueError("a multibody system needs at least one body")
        for b in self.bodies:
            for key in ("mass_kg", "inertia_kgm2"):
                v = getattr(b, key)
                if not np.isfinite(v) or v <= 0:
                    raise ValueError(f"body {b.name!r}: {key} must be positive, got {v!r}")
        index = {n: k for k, n in enumerate(names)}
        index["ground"] = -1
        self.index = index
        nb = len(self.bodies)
        self.n = 3 * nb
        jint = []
        jpar = []
        row = 0
        drivers = 0
        hoisted = 0
        for jt in self.joints:
            if jt.kind not in _JT_NAMES:
                raise ValueError(f"joint {jt.name!r}: unknown kind {jt.kind!r} "
                                 f"(one of {', '.join(_JT_NAMES)})")
            for which in ("body_i", "body_j"):
                bname = getattr(jt, which)
                if bname not in index:
                    raise ValueError(f"joint {jt.name!r}: {which} names a missing body {bname!r}")
            t = _JT_NAMES[jt.kind]
            i, j = index[jt.body_i], index[jt.body_j]
            if i == j:
                raise ValueError(f"joint {jt.name!r}: joins body {jt.body_i!r} to itself")
            if not np.isfinite(jt.damping) or jt.damping < 0:
                raise ValueError(f"joint {jt.name!r}: damping must not be negative")
            p = [jt.point_i[0], jt.point_i[1], jt.point_j[0], jt.point_j[1], 0.0, 0.0, 0.0, jt.damping]
            if t in (JT_TRANS, JT_DRIVER) and i < 0:
                raise ValueError(f"joint {jt.name!r}: body_i must be a moving body for a {jt.kind} joint")
            if t == JT_TRANS:
                ax = np.asarray(jt.axis_i, float)
                nrm = float(np.hypot(*ax))
                if nrm == 0:
                    raise ValueError(f"joint {jt.name!r}: axis_i must not be zero")
                p[4], p[5] = ax / nrm
            if t == JT_DIST:
                if not np.isfinite(jt.length_m) or jt.length_m <= 0:
                    raise ValueError(f"joint {jt.name!r}: length_m must be positive")
                if jt.damping:
                    raise ValueError(f"joint {jt.name!r}: damping is not supported on a distance joint")
                p[4] = jt.length_m
            if t == JT_DRIVER:
                if jt.coordinate not in _COORD:
                    raise ValueError(f"joint {jt.name!r}: coordinate must be x, y or phi")
                p[4] = _COORD[jt.coordinate]
                drivers += 1
            if jt.hoisted:
                if t == JT_REV and j >= 0:
                    p[4] = 1.0
                elif t == JT_DIST:
                    p[5] = 1.0
                else:
                    raise ValueError(f"joint {jt.name!r}: only a revolute joint onto a moving body_j or a "
                                     "distance joint can be hoisted")
                hoisted += 1
            jint.append([t, i, j, row])
            jpar.append(p)
            row += _JT_ROWS[t]
        if drivers > 1:
            raise ValueError("at most one driver joint (the trolley servo) is supported")
        if hoisted > 1:
            raise ValueError("at most one hoisted joint is supported")
        self.hoisted = hoisted == 1
        self.nc = row
        self.jint = np.array(jint, dtype=np.int64).reshape(-1, 4)
        self.jpar = np.array(jpar, dtype=float).reshape(-1, 8)
        self.bpar = np.array([[b.mass_kg, b.inertia_kgm2] for b in self.bodies], float)
        self.minv = 1.0 / np.repeat(self.bpar, [2, 1], axis=1).ravel()
        self.c0 = np.array([[b.x_m, b.y_m, b.phi_rad] for b in self.bodies], float).ravel()
        self.dof = self.n - self.nc
        self._check_rank()
        for out in self.angle_outputs:
            for name in ([out[1]] if out[0] == "body" else [out[1], out[3]]):
                if name not in index:
                    raise ValueError(f"angle output {out!r} names a missing body {name!r}")

    def _check_rank(self) -> None:
        D = self.jacobian(self.c0)
        rank = 0
        rows = 0
        for k, jt in enumerate(self.joints):
            rows += _JT_ROWS[self.jint[k, 0]]
            r = np.linalg.matrix_rank(D[:rows], tol=1e-9)
            if r < rows:
                raise ValueError(f"joint {jt.name!r} over-constrains the system "
                                 f"(its equations are dependent on the earlier joints)")
            rank = r
        if self.nc > self.n or rank > self.n:
            raise ValueError("the system is over-constrained")

    def state(self, c: np.ndarray | None = None) -> np.ndarray:
        """Full kernel state (c, cdot, xs, vs) at rest at configuration c (default: initial poses)."""
        y = np.zeros(2 * self.n + 2)
        y[:self.n] = self.c0 if c is None else c
        return y

    @staticmethod
    def _hz(hoist: Sequence[float] | None) -> np.ndarray:
        return np.zeros(3) if hoist is None else np.asarray(hoist, float).reshape(3)

    def jacobian(self, c: np.ndarray, hoist: Sequence[float] | None = None) -> np.ndarray:
        """Constraint Jacobian D (nc x 3 nb) at configuration c (hoist: (dL, dL', dL''), m, m/s, m/s^2)."""
        D = np.zeros((self.nc, self.n))
        z = np.zeros(self.nc)
        _constraints(np.asarray(c, float), np.zeros(self.n), 0.0, 0.0, self.jint, self.jpar,
                     D, z.copy(), z.copy(), z.copy(), self._hz(hoist))
        return D

    def constraints(self, y: np.ndarray, hoist: Sequence[float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Phi') at kernel state y (hoist: (dL, dL', dL''), default none)."""
        D = np.zeros((self.nc, self.n))
        phi, phid, gam = np.zeros(self.nc), np.zeros(self.nc), np.zeros(self.nc)
        _constraints(y[:self.n], y[self.n:2 * self.n], y[2 * self.n], y[2 * self.n + 1],
                     self.jint, self.jpar, D, phi, phid, gam, self._hz(hoist))
        return phi, phid

    def gamma(self, y: np.ndarray, hoist: Sequence[float] | None = None) -> np.ndarray:
        """gamma of eq. 32 (D c'' = gamma) at kernel state y; the driver's row holds 0 (its xs'' is added in the kernel)."""
        D = np.zeros((self.nc, self.n))
        phi, phid, gam = np.zeros(self.nc), np.zeros(self.nc), np.zeros(self.nc)
        _constraints(y[:self.n], y[self.n:2 * self.n], y[2 * self.n], y[2 * self.n + 1],
                     self.jint, self.jpar, D, phi, phid, gam, self._hz(hoist))
        return gam

    def forces(self, y: np.ndarray) -> np.ndarray:
        """Applied forces h of eq. 33 (gravity and joint damping) at kernel state y."""
        h = np.zeros(self.n)
        _forces(y[:self.n], y[self.n:2 * self.n], self.bpar, self.jint, self.jpar, self.g_mps2, h)
        return h

    def angles_deg(self, c: np.ndarray) -> np.ndarray:
        """The angle outputs (deg) for configurations c (shape (..., n)), vectorized."""
        c = np.asarray(c, float)
        res = []
        for out in self.angle_outputs:
            if out[0] == "body":
                b = self.index[out[1]]
                res.append(np.degrees(c[..., 3 * b + 2]) + 90.0)
            else:
                pa = self._global_point(c, self.index[out[1]], out[2])
                pb = self._global_point(c, self.index[out[3]], out[4])
                res.append(np.degrees(np.arctan2(pb[0] - pa[0], pa[1] - pb[1])))
        return np.stack(res, axis=-1) if res else np.zeros(c.shape[:-1] + (0,))

    @staticmethod
    def _global_point(c, b, s):
        if b < 0:
            return np.asarray(s[0]), np.asarray(s[1])
        x, y, f = c[..., 3 * b], c[..., 3 * b + 1], c[..., 3 * b + 2]
        return x + np.cos(f) * s[0] - np.sin(f) * s[1], y + np.sin(f) * s[0] + np.cos(f) * s[1]


def crane_system(crane: Crane) -> MultibodySystem:
    """The body-coordinate model of a two-link crane (Table 1 numbering: trolley, link 1, link 2).

    A cable link becomes a distance joint (composite revolute-revolute) instead of a body.
    Point-mass links (zero inertia) are not supported here: use the Lagrangian model.
    Link 1's upper joint (the revolute at the trolley, or the cable) is the hoisted joint, its
    reference length the crane's ``link1.length_m``.

    Example:
        >>> from plant import preset
        >>> s = crane_system(preset("fmi")); (s.n, s.nc, s.dof)
        (9, 7, 2)
    """
    bodies = [Body("trolley", crane.trolley_mass_kg, crane.trolley_mass_kg * 0.01)]
    joints = [Joint("guide", "translational", "trolley", "ground", axis_i=(1.0, 0.0)),
              Joint("drive", "driver", "trolley", coordinate="x")]
    l1, l2 = crane.link1, crane.link2
    for link in (l1, l2):
        if link.is_point_mass:
            raise ValueError(f"{link.name}: a point-mass link (inertia_kgm2 = 0) has no multibody model; "
                             "give it a positive inertia")
    if l1.cable:
        bodies.append(Body("link2", l2.mass_kg, l2.inertia_kgm2, x_m=0.0, y_m=-l1.length_m - l2.com_m,
                           phi_rad=-np.pi / 2))
        joints.append(Joint("cable", "distance", "trolley", "link2", point_i=(0.0, 0.0),
                            point_j=(-l2.com_m, 0.0), length_m=l1.length_m, hoisted=True))
        outputs = [("line", "trolley", (0.0, 0.0), "link2", (-l2.com_m, 0.0)), ("body", "link2")]
    else:
        bodies.append(Body("link1", l1.mass_kg, l1.inertia_kgm2, x_m=0.0, y_m=-l1.com_m, phi_rad=-np.pi / 2))
        bodies.append(Body("link2", l2.mass_kg, l2.inertia_kgm2, x_m=0.0, y_m=-l1.length_m - l2.com_m,
                           phi_rad=-np.pi / 2))
        joints.append(Joint("A", "revolute", "trolley", "link1", point_i=(0.0, 0.0),
                            point_j=(-l1.com_m, 0.0), damping=l1.damping_nms, hoisted=True))
        joints.append(Joint("B", "revolute", "link1", "link2", point_i=(l1.length_m - l1.com_m, 0.0),
                            point_j=(-l2.com_m, 0.0), damping=l2.damping_nms))
        outputs = [("body", "link1"), ("body", "link2")]
    return MultibodySystem(bodies, joints, g_mps2=crane.g_mps2, angle_outputs=outputs)


def system_from_dict(data: Mapping[str, Any]) -> MultibodySystem:
    """A general system from a TOML-like mapping: ``[[body]]`` and ``[[joint]]`` arrays of tables.

    Body keys: name, mass_kg, inertia_kgm2, x_m, y_m, phi_deg.  Joint keys: name,
    kind, body_i, body_j, point_i, point_j, axis_i, length_m, coordinate, damping.
    Optional ``angles = [["body", "link1"], ...]`` and g_mps2.
    """
    bodies_raw = data.get("body")
    joints_raw = data.get("joint", [])
    if not isinstance(bodies_raw, list) or not bodies_raw:
        raise ValueError("the description needs [[body]] tables")
    bodies = []
    for k, b in enumerate(bodies_raw):
        name = str(b.get("name", f"body{k}"))
        for key in ("mass_kg", "inertia_kgm2"):
            if key not in b:
                raise ValueError(f"body {name!r}: needs {key}")
        bodies.append(Body(name, float(b["mass_kg"]), float(b["inertia_kgm2"]), float(b.get("x_m", 0.0)),
                           float(b.get("y_m", 0.0)), math.radians(float(b.get("phi_deg", 0.0)))))
    joints = []
    for k, j in enumerate(joints_raw):
        name = str(j.get("name", f"joint{k}"))
        if "kind" not in j or "body_i" not in j:
            raise ValueError(f"joint {name!r}: needs kind and body_i")
        joints.append(Joint(name, str(j["kind"]), str(j["body_i"]), str(j.get("body_j", "ground")),
                            tuple(j.get("point_i", (0.0, 0.0))), tuple(j.get("point_j", (0.0, 0.0))),
                            tuple(j.get("axis_i", (1.0, 0.0))), float(j.get("length_m", 0.0)),
                            str(j.get("coordinate", "x")), float(j.get("damping", 0.0))))
    angles = [tuple(a) for a in data.get("angles", [])]
    return MultibodySystem(bodies, joints, g_mps2=float(data.get("g_mps2", 9.81)), angle_outputs=angles)


def load_system(path_toml: str | Path) -> MultibodySystem:
    """Load a general multibody description from TOML (see :func:`system_from_dict`)."""
    path = Path(path_toml)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    try:
        return system_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


# ============================================================================ the crane simulator


class MultibodyCrane:
    """Nonlinear body-coordinate simulation of a crane (or any :class:`MultibodySystem` with a driver).

    Args:
        crane: a :class:`~plant.description.Crane` or a :class:`MultibodySystem`.
        baumgarte: (alpha, beta) of eq. 37, 1/s.
        servo_tau_s: trolley velocity-loop time constant, s (0 = ideal; None = the crane's own).
        step_s: RK4 step, s.

    Hoisting (a crane built from a Crane): link 1's length follows a prescribed L(t), either
    per tick (``step(..., hoist_rate_mps=...)``, the hoist's speed held over the tick, an ideal
    hoist drive) or over a whole run (``simulate_profile(..., length=LengthProfile)``). The
    length must stay within the crane's envelope (without one: at least link 1's
    centre-to-lower-pin distance ``length_m - com_m``, and within the file's length range).

    Example:
        >>> from plant import preset
        >>> sim = MultibodyCrane(preset("fmi")); sim.reset(10.0, 10.0)
        >>> for _ in range(200): sim.step(0.0, 0.005)
        >>> round(sim.t_s, 6), sim.theta_deg.shape
        (1.0, (2,))
    """

    def __init__(self, crane: Crane | MultibodySystem, baumgarte: tuple[float, float] = (20.0, 20.0),
                 servo_tau_s: float | None = None, step_s: float = DEFAULT_STEP_S) -> None:
        if isinstance(crane, MultibodySystem):
            self.crane = None
            self.system = crane
            tau = 0.0 if servo_tau_s is None else servo_tau_s
        else:
            self.crane = crane
            self.system = crane_system(crane)
            tau = crane.servo_tau_s if servo_tau_s is None else servo_tau_s
        a, b = baumgarte
        for name, v in (("baumgarte alpha", a), ("baumgarte beta", b)):
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must not be negative, got {v!r}")
        if not np.isfinite(tau) or tau < 0:
            raise ValueError(f"servo_tau_s must not be negative, got {tau!r}")
        if not np.isfinite(step_s) or step_s <= 0:
            raise ValueError(f"step_s must be positive, got {step_s!r}")
        self.servo_tau_s = float(tau)
        self.step_s = float(step_s)
        self.fpar = np.array([self.system.g_mps2, float(a), float(b), 0.0 if tau == 0 else 1.0 / tau])
        s = self.system
        self._args = (s.bpar, s.jint, s.jpar, self.fpar, s.minv, s.nc)
        self.max_violation = 0.0
        self._length_ref_m = None if self.crane is None else float(self.crane.link1.length_m)
        self._hoist = np.zeros(3)      # (dL, dL', dL'') now: the hoisted length's offset and rates
        self.reset()

    # -- state ---------------------------------------------------------------------------
    def reset(self, theta1_deg: float = 0.0, theta2_deg: float = 0.0, x_m: float = 0.0,
              length_m: float | None = None) -> None:
        """Put the crane at rest with the given link angles (deg), trolley position (m) and
        hoisted length (m; None = the crane's own ``link1.length_m``), t = 0."""
        if length_m is not None:
            if self.crane is None:
                raise ValueError("a hoisted length needs a crane built from a Crane description")
            self._check_length_range(float(length_m), float(length_m))
            self._hoist = np.array([float(length_m) - self._length_ref_m, 0.0, 0.0])
        else:
            self._hoist = np.zeros(3)
        self.y = self.system.state(self._pose(theta1_deg, theta2_deg, x_m))
        self.y[2 * self.system.n] = x_m
        self.t_s = 0.0
        self.max_violation = self.constraint_violation

    @property
    def length_m(self) -> float:
        """The hoisted length (link 1) now, m (None for a general MultibodySystem)."""
        return None if self._length_ref_m is None else self._length_ref_m + float(self._hoist[0])

    @property
    def hoist_rate_mps(self) -> float:
        """The hoisted length's rate now, m/s (positive lowers the hook): what the last
        :meth:`step` held, or a length profile's rate at the end of the last run; 0 at rest."""
        return float(self._hoist[1])

    def length_range_m(self) -> tuple[float, float]:
        """The hoisted lengths this crane may take, m: the envelope's range, or without an
        envelope from link 1's centre-to-lower-pin distance (and RANGES' smallest length) to
        RANGES' largest length."""
        if self.crane is None:
            raise ValueError("hoisting needs a crane built from a Crane description")
        env = self.crane.envelope
        if env is not None:
            return env.length_min_m, env.length_max_m
        lo, hi = RANGES["length_m"]
        return max(lo, self.crane.hook_offset_m), hi

    def _check_length_range(self, lo_m: float, hi_m: float) -> None:
        a, b = self.length_range_m()
        if not (np.isfinite(lo_m) and np.isfinite(hi_m) and a <= lo_m and hi_m <= b):
            raise ValueError(f"the hoisted length must stay within [{a:g}, {b:g}] m, "
                             f"got {lo_m:g} .. {hi_m:g} m")

    def _pose(self, th1_deg: float, th2_deg: float, x_m: float) -> np.ndarray:
        s = self.system
        if self.crane is None:
            if th1_deg or th2_deg:
                raise ValueError("angles can only be set for a crane built from a Crane description")
            c = s.c0.copy()
            return c
        l1, l2 = self.crane.link1, self.crane.link2
        dl = float(self._hoist[0])
        length1 = l1.length_m + dl if dl else l1.length_m
        com1 = l1.com_m + dl if dl else l1.com_m
        t1, t2 = np.radians(th1_deg), np.radians(th2_deg)
        ex1, ey1 = np.sin(t1), -np.cos(t1)
        ex2, ey2 = np.sin(t2), -np.cos(t2)
        c = [x_m, 0.0, 0.0]
        if not l1.cable:
            c += [x_m + com1 * ex1, com1 * ey1, t1 - np.pi / 2]
        bx, by = x_m + length1 * ex1, length1 * ey1
        c += [bx + l2.com_m * ex2, by + l2.com_m * ey2, t2 - np.pi / 2]
        return np.array(c)

    @property
    def trolley_x_m(self) -> float:
        """Trolley position, m."""
        return float(self.y[0])

    @property
    def trolley_v_mps(self) -> float:
        """Trolley velocity, m/s."""
        return float(self.y[self.system.n])

    @property
    def theta_deg(self) -> np.ndarray:
        """Link angles from the vertical, deg, shape (2,)."""
        return self.system.angles_deg(self.y[:self.system.n])

    @property
    def constraint_violation(self) -> float:
        """max |Phi| of the current state (m for position constraints, rad for angles)."""
        return float(_violation(self.y, self.system.jint, self.system.jpar, self.system.nc, self.system.n,
                                self._hoist))

    # -- stepping ------------------------------------------------------------------------
    def step(self, velocity_cmd_mps: float, dt_s: float, hoist_rate_mps: float = 0.0) -> None:
        """Hold the servo's velocity command (m/s) and the hoisting speed (m/s, positive lowers
        the hook; an ideal hoist drive) for dt_s (s) and advance the simulation."""
        v = float(velocity_cmd_mps)
        dt = float(dt_s)
        rate = float(hoist_rate_mps)
        if not math.isfinite(v):
            raise ValueError(f"velocity_cmd_mps must be finite, got {velocity_cmd_mps!r}")
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        if not math.isfinite(rate):
            raise ValueError(f"hoist_rate_mps must be finite, got {hoist_rate_mps!r}")
        jump = rate != self._hoist[1]
        if rate != 0.0 and self.crane is None:
            raise ValueError("hoisting needs a crane built from a Crane description")
        if rate != 0.0:
            length = self.length_m + rate * dt
            self._check_length_range(min(self.length_m, length), max(self.length_m, length))
        hseg = np.array([self._hoist[0], rate, 0.0])
        viol = _step_cmd(self.y, self.t_s, dt, v, self.step_s, *self._args, hseg, jump)
        self._hoist = np.array([hseg[0] + rate * dt, rate, 0.0])
        self.t_s += dt
        if not viol < 1.0:  # NaN (singular constraint Jacobian) or a blow-up
            raise RuntimeError(f"multibody simulation failed at t = {self.t_s:.4f} s "
                               f"(constraint violation {viol}); the joints became dependent or the step is too large")
        if viol > self.max_violation:
            self.max_violation = viol

    def simulate_profile(self, profile: Profile, t_end_s: float, dt_out_s: float,
                         theta0_deg: tuple[float, float] | None = None, length=None) -> dict:
        """Run a command profile from the current state (reset first if theta0_deg is given).

        ``length`` (optional) prescribes the hoisted length over the run, its time 0 the run's
        start: a :class:`~plant.profiles.LengthProfile` (exact), or a callable
        ``length(t) -> (L, L', ...)`` (m, m/s) sampled every dt_out_s
        (:meth:`LengthProfile.from_callable`). Its start must be the crane's length now
        (with theta0_deg the crane is reset at it).

        Returns a dict of arrays: t (s), x (m), v (m/s), theta1_deg, theta2_deg,
        violation (max |Phi| at each output), and ``max_violation``; with ``length`` also
        length_m (m).

        Example:
            >>> from plant import preset, trapezoid_profile
            >>> r = MultibodyCrane(preset("fmi")).simulate_profile(trapezoid_profile(), 5.0, 0.01)
            >>> round(float(r["x"][-1]), 6)
            1.5
        """
        if not (t_end_s > 0 and math.isfinite(t_end_s)):
            raise ValueError(f"t_end_s must be positive, got {t_end_s!r}")
        if not (dt_out_s > 0 and math.isfinite(dt_out_s)):
            raise ValueError(f"dt_out_s must be positive, got {dt_out_s!r}")
        lp = None
        if length is not None:
            if self.crane is None:
                raise ValueError("hoisting needs a crane built from a Crane description")
            lp = length if isinstance(length, LengthProfile) else (
                LengthProfile.from_callable(length, t_end_s, dt_out_s) if callable(length) else length_profile(length))
            self._check_length_range(*lp.extrema_m(t_end_s))
        if theta0_deg is not None:
            self.reset(*theta0_deg, length_m=None if lp is None else float(lp.length0_m))
        elif lp is not None and abs(lp.length0_m - self.length_m) > 1e-12 * max(1.0, lp.length0_m):
            raise ValueError(f"the length profile starts at {lp.length0_m:g} m but the crane's hoisted length "
                             f"is {self.length_m:g} m (reset(length_m=...) or give theta0_deg)")
        n_out = int(round(t_end_s / dt_out_s))
        t_out = self.t_s + np.arange(n_out + 1) * dt_out_s
        s = self.system
        out_y = np.empty((t_out.size, self.y.size))
        viol = np.empty(t_out.size)
        moving = lp is not None and not lp.is_constant
        # a hoist left moving by step() stops here (an impulse): project at the segment starts
        hoisting = moving or self._hoist[1] != 0.0
        if moving:
            knots = np.union1d(profile.times_s, lp.times_s)
            seg_t = knots + self.t_s
            u0, ua = profile.velocity(knots), profile.acceleration(knots)
            seg_h = np.stack([lp.length_m(knots) - self._length_ref_m, lp.rate_mps(knots),
                              lp.accel_mps2(knots)], axis=1)
        else:
            seg_t, u0, ua = profile.times_s + self.t_s, profile.v0_mps, profile.accel_mps2
            seg_h = np.zeros((seg_t.size, 3))
            seg_h[:, 0] = self._hoist[0]
        _simulate(self.y, self.t_s, seg_t, u0, ua, t_out, self.step_s, s.bpar, s.jint, s.jpar, self.fpar,
                  s.minv, s.nc, out_y, viol, seg_h, hoisting)
        if lp is not None:
            t_rel = t_out - t_out[0]
            # the acceleration is no state: the next step() or run prescribes its own
            self._hoist = np.array([float(lp.length_m(t_rel[-1])) - self._length_ref_m,
                                    float(lp.rate_mps(t_rel[-1])), 0.0])
        else:
            self._hoist = np.array([self._hoist[0], 0.0, 0.0])
        self.t_s = float(t_out[-1])
        if not np.all(np.isfinite(out_y)) or not viol.max() < 1.0:
            raise RuntimeError("multibody simulation failed (singular constraint Jacobian or a blow-up); "
                               "check the joints or reduce step_s")
        ang = s.angles_deg(out_y[:, :s.n])
        self.max_violation = max(self.max_violation, float(viol.max()))
        res = {"t": t_out, "x": out_y[:, 0], "v": out_y[:, s.n], "violation": viol,
               "max_violation": float(viol.max())}
        for k in range(ang.shape[1]):
            res[f"theta{k + 1}_deg"] = ang[:, k]
        if lp is not None:
            res["length_m"] = lp.length_m(t_out - t_out[0])
        return res
