"""Core types of the shaper toolkit: bands, shapers, residual vibration.

Residual vibration is the Singer-Seering percentage vibration (as a fraction)::

    V(w, z) = exp(-z w T_n) * sqrt(C^2 + S^2)
    C = sum_i A_i exp(z w T_i) cos(w sqrt(1 - z^2) T_i),  S = same with sin

with ``w = 2 pi f`` the (undamped) natural frequency in rad/s, ``z`` the damping
ratio and ``T_n`` the time of the last impulse.  Internally it is evaluated as
``|sum_i A_i exp(s (T_i - T_n))|`` with ``s = w (z + i sqrt(1 - z^2))``, which
never overflows.  Frequencies are in Hz at every interface.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

DENSE_POINTS = 20001
"""Default number of frequencies per band for the dense verification."""

FREQ_MIN_HZ = 1e-3
"""Lowest accepted mode or band frequency (Hz): a shaper lasts about half a period, 500 s here."""
FREQ_MAX_HZ = 1e4
"""Highest accepted mode or band frequency (Hz); far above any crane, and where the phasors
``exp(s t)`` stay finite (at 1e308 Hz they overflow to NaN)."""
VTOL_MIN = 1e-3
"""Smallest accepted tolerable vibration (fraction, 0.1 %): below it the LP margins
(``vtol * 6e-4``) fall under the solver's 1e-7 feasibility tolerance, and the rounding of a
table's gains (one Q15 LSB per tap, up to 32 taps = 0.1 %) cannot keep it anyway."""
MAX_IMPULSES = 64
"""Most impulses of a designed shaper: ``n_impulses`` of a continuous-time design, and
``n + 2`` of a ZVD^n (``zvdn``)."""
MAX_POINTS = 1_000_001
"""Most frequencies per band a worst-V check evaluates."""


class ShaperError(Exception):
    """Base class of the toolkit's own (non-ValueError) errors."""


class InfeasibleSpecError(ShaperError):
    """No shaper of the requested form meets the spec.

    Attributes:
        best_v: the best worst-case vibration found (fraction, 0.104 = 10.4 %),
            the maximum over the bands of the dense-verified worst V.
        best_shaper: the shaper that achieved ``best_v`` (or None).
    """

    def __init__(self, message: str, best_v: float, best_shaper: "Shaper | None" = None):
        super().__init__(message)
        self.best_v = float(best_v)
        self.best_shaper = best_shaper


# ---------------------------------------------------------------------------
# validation helpers (all raise ValueError naming the parameter)

def check_freq(name: str, value: Any) -> float:
    """Return ``value`` as a float frequency in Hz; ValueError unless in [FREQ_MIN_HZ, FREQ_MAX_HZ]."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number (Hz), got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite frequency in Hz, got {value!r}")
    if not FREQ_MIN_HZ <= v <= FREQ_MAX_HZ:
        raise ValueError(f"{name} must be in [{FREQ_MIN_HZ:g}, {FREQ_MAX_HZ:g}] Hz, got {value!r}")
    return v


def check_damping(name: str, value: Any) -> float:
    """Return ``value`` as a damping ratio; ValueError unless 0 <= value < 1."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [0, 1), got {value!r}") from None
    if not math.isfinite(v) or v < 0.0 or v >= 1.0:
        raise ValueError(f"{name} (damping ratio) must be in [0, 1), got {value!r}")
    return v


def check_vtol(value: Any, name: str = "vtol") -> float:
    """Return ``value`` as a vibration tolerance fraction; ValueError unless in
    ``[VTOL_MIN, 1)`` (0.001 = 0.1 % up to, not including, 1)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{VTOL_MIN:g}, 1), got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0 or v >= 1.0:
        raise ValueError(f"{name} (tolerable vibration, a fraction) must be in (0, 1), got {value!r}")
    if v < VTOL_MIN:
        raise ValueError(f"{name} (tolerable vibration, a fraction) must be at least {VTOL_MIN:g} "
                         f"({100 * VTOL_MIN:g} %), got {value!r}")
    return v


def check_insensitivity(value: Any, name: str = "insensitivity") -> float:
    """Return ``value`` as an insensitivity; ValueError unless 0 < value < 2."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in (0, 2), got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0 or v >= 2.0:
        raise ValueError(f"{name} must be in (0, 2) (band [(1-I/2)f, (1+I/2)f]), got {value!r}")
    return v


# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Band:
    """A frequency band ``[low_hz, high_hz]`` (Hz, ``0 < low_hz < high_hz``) with its damping ratio.

    A zero-width band (``high_hz == low_hz``) is rejected like a reversed one: ValueError.

    Example:
        >>> Band(0.936, 1.404).center_hz
        1.17
    """

    low_hz: float
    high_hz: float
    damping: float = 0.0

    def __post_init__(self) -> None:
        low = check_freq("band low_hz", self.low_hz)
        high = check_freq("band high_hz", self.high_hz)
        if high <= low:
            raise ValueError(f"band is empty: high_hz {high} must be above low_hz {low} (Hz); "
                             f"for V at one frequency use vibration()")
        object.__setattr__(self, "low_hz", low)
        object.__setattr__(self, "high_hz", high)
        object.__setattr__(self, "damping", check_damping("band damping", self.damping))

    @property
    def center_hz(self) -> float:
        """Band centre in Hz."""
        return 0.5 * (self.low_hz + self.high_hz)

    @property
    def insensitivity(self) -> float:
        """Width over centre (the I of ``[(1-I/2)f, (1+I/2)f]``)."""
        return (self.high_hz - self.low_hz) / self.center_hz

    def grid(self, n: int) -> np.ndarray:
        """``n`` equally spaced frequencies (Hz) covering the band, ends included."""
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        if n == 1:
            return np.array([self.center_hz])
        return np.linspace(self.low_hz, self.high_hz, n)

    def to_dict(self) -> dict:
        return {"low_hz": self.low_hz, "high_hz": self.high_hz, "damping": self.damping}

    @classmethod
    def from_dict(cls, d: dict) -> "Band":
        return cls(float(d["low_hz"]), float(d["high_hz"]), float(d.get("damping", 0.0)))

    @classmethod
    def parse(cls, text: str, damping: float = 0.0) -> "Band":
        """Parse ``"LOW:HIGH"`` (Hz), e.g. ``Band.parse("0.936:1.404")``."""
        parts = str(text).split(":")
        if len(parts) != 2:
            raise ValueError(f"band must be LOW:HIGH in Hz, got {text!r}")
        try:
            low, high = float(parts[0]), float(parts[1])
        except ValueError:
            raise ValueError(f"band must be LOW:HIGH in Hz, got {text!r}") from None
        return cls(low, high, damping)

    def __str__(self) -> str:
        return f"[{self.low_hz:.4g}, {self.high_hz:.4g}] Hz (z={self.damping:g})"


def as_band(band: "Band | Sequence[float]") -> Band:
    """Accept a Band or a ``(low_hz, high_hz[, damping])`` tuple."""
    if isinstance(band, Band):
        return band
    try:
        vals = [float(x) for x in band]  # type: ignore[union-attr]
    except TypeError:
        raise ValueError(f"band must be a Band or (low_hz, high_hz[, damping]), got {band!r}") from None
    if len(vals) not in (2, 3):
        raise ValueError(f"band must be a Band or (low_hz, high_hz[, damping]), got {band!r}")
    return Band(*vals)


def bands_from_modes(freqs_hz: "float | Sequence[float]", insensitivity: "float | Sequence[float]",
                     damping: "float | Sequence[float]" = 0.0) -> list[Band]:
    """Bands ``[(1 - I/2) f, (1 + I/2) f]`` (Hz) for each mode frequency ``f``.

    ``insensitivity`` and ``damping`` are scalars or one value per mode.

    Example:
        >>> [round(b.low_hz, 3) for b in bands_from_modes([1.17, 3.75], 0.4)]
        [0.936, 3.0]
    """
    freqs = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    if freqs.ndim != 1 or freqs.size == 0:
        raise ValueError(f"freqs_hz must be a non-empty list of frequencies, got {freqs_hz!r}")
    ins = np.broadcast_to(np.atleast_1d(np.asarray(insensitivity, dtype=float)), freqs.shape) \
        if np.size(insensitivity) in (1, freqs.size) else None
    if ins is None:
        raise ValueError(f"insensitivity must be a scalar or one value per mode, got {insensitivity!r}")
    zs = np.broadcast_to(np.atleast_1d(np.asarray(damping, dtype=float)), freqs.shape) \
        if np.size(damping) in (1, freqs.size) else None
    if zs is None:
        raise ValueError(f"damping must be a scalar or one value per mode, got {damping!r}")
    out = []
    for f, i, z in zip(freqs, ins, zs):
        f = check_freq("freqs_hz", f)
        i = check_insensitivity(i)
        out.append(Band((1.0 - i / 2.0) * f, (1.0 + i / 2.0) * f, check_damping("damping", z)))
    return out


# ---------------------------------------------------------------------------
# vibration

def _as_impulses(amplitudes: Any, times_s: Any) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(amplitudes, dtype=float).reshape(-1)
    t = np.asarray(times_s, dtype=float).reshape(-1)
    if a.size == 0:
        raise ValueError("amplitudes must not be empty")
    if a.shape != t.shape:
        raise ValueError(f"amplitudes and times_s must have the same length ({a.size} != {t.size})")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(t))):
        raise ValueError("amplitudes and times_s must be finite")
    return a, t


def s_of(freq_hz: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """Complex ``s = w (z + i sqrt(1 - z^2))`` in rad/s for frequencies in Hz."""
    w = 2.0 * np.pi * np.asarray(freq_hz, dtype=float)
    z = np.asarray(damping, dtype=float)
    return w * (z + 1j * np.sqrt(1.0 - z * z))


def response(amplitudes: Any, times_s: Any, freq_hz: Any, damping: Any = 0.0) -> np.ndarray:
    """Complex residual ``H = sum_i A_i exp(s (T_i - T_n))``; ``|H|`` is V (a fraction).

    Broadcasts over ``freq_hz`` (Hz) and ``damping``.
    """
    a, t = _as_impulses(amplitudes, times_s)
    f = np.asarray(freq_hz, dtype=float)
    z = np.asarray(damping, dtype=float)
    if np.any(z < 0) or np.any(z >= 1) or not np.all(np.isfinite(z)):
        raise ValueError(f"damping must be in [0, 1), got {damping!r}")
    if np.any(f < 0) or not np.all(np.isfinite(f)):
        raise ValueError(f"freq_hz must be finite and >= 0, got {freq_hz!r}")
    f, z = np.broadcast_arrays(f, z)
    s = s_of(f, z)[..., None]
    u = t - t.max()
    return np.exp(s * u) @ a


def vibration(amplitudes: Any, times_s: Any, freq_hz: Any, damping: Any = 0.0) -> np.ndarray:
    """Residual vibration V (fraction: 0.05 = 5 %) of an impulse sequence.

    Args:
        amplitudes: impulse amplitudes (sum 1 for a shaper).
        times_s: impulse times in seconds.
        freq_hz: natural frequency (Hz), any shape.
        damping: damping ratio in [0, 1), broadcast with ``freq_hz``.

    Returns:
        V with the broadcast shape of ``freq_hz`` and ``damping``.

    Example:
        >>> round(float(vibration([0.5, 0.5], [0.0, 0.5], 1.0)), 12)  # ZV at 1 Hz
        0.0
    """
    return np.abs(response(amplitudes, times_s, freq_hz, damping))


def _impulses_of(shaper_or_pair: Any) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(shaper_or_pair, Shaper):
        return shaper_or_pair.amplitudes, shaper_or_pair.times_s
    try:
        a, t = shaper_or_pair
    except (TypeError, ValueError):
        raise ValueError("expected a Shaper or an (amplitudes, times_s) pair") from None
    return _as_impulses(a, t)


def worst_vibration(shaper_or_pair: Any, band: "Band | Sequence[float]", n: int = DENSE_POINTS,
                    refine: bool = True) -> float:
    """Worst V (fraction) over ``band`` on ``n`` equally spaced frequencies (Hz).

    With ``refine`` the largest sampled peak is polished by a bounded scalar
    search between its neighbours, so the result is the band's true maximum to
    within the search tolerance (never less than the sampled maximum).

    Example:
        >>> round(worst_vibration(([0.25, 0.5, 0.25], [0, 0.5, 1.0]), Band(0.8, 1.2)), 4)  # ZVD
        0.0955
    """
    b = as_band(band)
    if int(n) < 2 or int(n) > MAX_POINTS:
        raise ValueError(f"n (points per band) must be in [2, {MAX_POINTS}], got {n}")
    a, t = _impulses_of(shaper_or_pair)
    f = b.grid(int(n))
    v = vibration(a, t, f, b.damping)
    k = int(np.argmax(v))
    best = float(v[k])
    if refine and b.high_hz > b.low_hz:
        from scipy.optimize import minimize_scalar
        lo = f[max(k - 1, 0)]
        hi = f[min(k + 1, f.size - 1)]
        if hi > lo:
            res = minimize_scalar(lambda x: -float(vibration(a, t, x, b.damping)), bounds=(lo, hi),
                                  method="bounded", options={"xatol": 1e-10 * max(1.0, hi)})
            best = max(best, -float(res.fun))
    return best


# ---------------------------------------------------------------------------

def _ro(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=float)
    x.setflags(write=False)
    return x


@dataclass(frozen=True, eq=False)
class Shaper:
    """An input shaper: positive amplitudes summing to 1 at increasing times (s), first at 0.

    ``bands`` are the bands it was verified on and ``worst_v`` the verified worst
    V (fraction) on each.  Build with :func:`make_shaper` to merge, normalise and
    verify.
    """

    amplitudes: np.ndarray
    times_s: np.ndarray
    bands: tuple[Band, ...] = ()
    worst_v: tuple[float, ...] = ()
    kind: str = "custom"
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        a, t = _as_impulses(self.amplitudes, self.times_s)
        if np.any(a <= 0.0):
            raise ValueError("amplitudes must all be positive")
        if abs(a.sum() - 1.0) > 1e-9:
            raise ValueError(f"amplitudes must sum to 1, got {a.sum()!r}")
        if abs(t[0]) > 1e-12:
            raise ValueError(f"times_s[0] must be 0, got {t[0]!r}")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("times_s must be strictly increasing")
        object.__setattr__(self, "amplitudes", _ro(a))
        object.__setattr__(self, "times_s", _ro(t))
        bands = tuple(as_band(b) for b in self.bands)
        worst = tuple(float(v) for v in self.worst_v)
        if worst and len(worst) != len(bands):
            raise ValueError("worst_v must have one value per band")
        object.__setattr__(self, "bands", bands)
        object.__setattr__(self, "worst_v", worst)
        object.__setattr__(self, "info", dict(self.info))

    @property
    def duration_s(self) -> float:
        """Time of the last impulse (s)."""
        return float(self.times_s[-1])

    @property
    def n_impulses(self) -> int:
        return int(self.amplitudes.size)

    @property
    def max_worst_v(self) -> float:
        """Largest verified worst V over the bands (fraction); 0 when no bands."""
        return max(self.worst_v) if self.worst_v else 0.0

    def vibration(self, freq_hz: Any, damping: Any = 0.0) -> np.ndarray:
        """V (fraction) at ``freq_hz`` (Hz) and ``damping``; see :func:`vibration`."""
        return vibration(self.amplitudes, self.times_s, freq_hz, damping)

    def verified(self, bands: Iterable["Band | Sequence[float]"], n: int = DENSE_POINTS) -> "Shaper":
        """A copy carrying ``bands`` and the dense-verified worst V on each."""
        bs = tuple(as_band(b) for b in bands)
        worst = tuple(worst_vibration(self, b, n=n) for b in bs)
        return Shaper(self.amplitudes, self.times_s, bs, worst, self.kind, self.info)

    def to_dict(self) -> dict:
        """JSON-ready dict: amplitudes, times_s, duration_s, bands, worst_v (fraction) and %."""
        return {
            "kind": self.kind,
            "n_impulses": self.n_impulses,
            "amplitudes": [float(x) for x in self.amplitudes],
            "times_s": [float(x) for x in self.times_s],
            "duration_s": self.duration_s,
            "bands": [b.to_dict() for b in self.bands],
            "worst_v": list(self.worst_v),
            "worst_v_percent": [100.0 * v for v in self.worst_v],
            "info": _jsonable(self.info),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Shaper":
        """Inverse of :meth:`to_dict` (re-verifies when bands are given without worst_v)."""
        try:
            a = d["amplitudes"]
            t = d["times_s"]
        except (KeyError, TypeError):
            raise ValueError("shaper JSON needs 'amplitudes' and 'times_s'") from None
        bands = tuple(Band.from_dict(b) for b in d.get("bands", []))
        worst = tuple(d.get("worst_v", ()))
        sh = cls(np.asarray(a, float), np.asarray(t, float), (), (), str(d.get("kind", "custom")),
                 dict(d.get("info", {})))
        if bands and len(worst) == len(bands):
            return cls(sh.amplitudes, sh.times_s, bands, worst, sh.kind, sh.info)
        return sh.verified(bands) if bands else sh

    def to_json(self, **kw: Any) -> str:
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_json(cls, text: str) -> "Shaper":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"shaper JSON is not valid JSON: {e}") from None
        if not isinstance(d, dict):
            raise ValueError("shaper JSON must be an object")
        return cls.from_dict(d)

    def __repr__(self) -> str:
        worst = ", ".join(f"{100 * v:.2f}%" for v in self.worst_v)
        return (f"Shaper({self.kind}, n={self.n_impulses}, duration={self.duration_s:.4f} s"
                + (f", worst V [{worst}]" if worst else "") + ")")


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, Band):
        return x.to_dict()
    return x


def merge_impulses(amplitudes: Any, times_s: Any, tol_s: float = 1e-9,
                   drop_below: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Sort by time, merge impulses closer than ``tol_s`` (s), drop amplitudes <= ``drop_below``.

    The merged impulse sits at the amplitude-weighted mean time.
    """
    a, t = _as_impulses(amplitudes, times_s)
    order = np.argsort(t, kind="stable")
    a, t = a[order], t[order]
    out_a: list[float] = []
    out_t: list[float] = []
    for ai, ti in zip(a, t):
        if out_t and ti - out_t[-1] <= tol_s:
            tot = out_a[-1] + ai
            if tot != 0:
                if out_a[-1] == 0:  # a zero weight does not hold the time: the impulse is ai's
                    out_t[-1] = float(ti)
                elif out_a[-1] > 0 and ai > 0:  # a negative part does not move it
                    out_t[-1] = (out_a[-1] * out_t[-1] + ai * ti) / tot
            out_a[-1] = tot
        else:
            out_a.append(float(ai))
            out_t.append(float(ti))
    A = np.array(out_a)
    T = np.array(out_t)
    keep = A > drop_below
    return A[keep], T[keep]


def make_shaper(amplitudes: Any, times_s: Any, kind: str = "custom",
                bands: Iterable["Band | Sequence[float]"] = (), info: dict | None = None,
                merge_tol_s: float = 1e-9, drop_below: float = 1e-12, n: int = DENSE_POINTS) -> Shaper:
    """Build a verified :class:`Shaper` from raw impulses.

    Sorts, merges impulses within ``merge_tol_s`` seconds, drops amplitudes below
    ``drop_below``, shifts the first impulse to t = 0 (V does not change),
    normalises the sum to 1 and verifies on ``bands`` with ``n`` points each.

    Example:
        >>> make_shaper([0.5, 0.5], [0.0, 0.5], bands=[(0.9, 1.1)]).worst_v[0] < 0.16
        True
    """
    a, t = merge_impulses(amplitudes, times_s, merge_tol_s, drop_below)
    if a.size == 0:
        raise ValueError("amplitudes: no positive impulse left")
    if np.any(a < 0):
        raise ValueError("amplitudes must be positive")
    t = t - t[0]
    t[0] = 0.0
    a = a / a.sum()
    sh = Shaper(a, t, (), (), kind, info or {})
    bs = tuple(bands)
    return sh.verified(bs, n=n) if bs else sh
