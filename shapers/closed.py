"""Closed single-mode shapers: ZV, ZVD, ZVDD, ZVD^n, MZV, EI, two-hump EI, three-hump EI.

ZV-family shapers have closed forms for any damping (``K = exp(-z pi / sqrt(1 - z^2))``).
The EI family has closed forms only for z = 0; for z > 0 its defining equations are
solved numerically (Newton-type root finding on the exact conditions, with the
undamped closed form as the seed and continuation in z):

* EI (one hump): V = Vtol and dV/dw = 0 at the design frequency, V = 0 at two
  frequencies either side (3 impulses).
* two-hump EI: V = 0 at the design frequency and at two outer frequencies,
  V = Vtol with dV/dw = 0 at the two humps in between (4 impulses).
* three-hump EI: V = Vtol, dV/dw = 0 at the design frequency and at two outer
  humps, V = 0 at the four frequencies between and beside them (5 impulses).

Supported damping of the EI family: these shapers exist only up to a damping that
depends on Vtol.  Along the solution branch the two closest impulses move together
and the highest zero runs off to infinite frequency (their product stays about
constant); the branch ends where the spacing reaches zero.  At Vtol = 5 % that is
z = 0.6932 (EI), 0.4506 (EI2), 0.3208 (EI3); the supported range is
``z <= EI_MAX_DAMPING[kind]`` (0.693, 0.450, 0.320).  Other Vtol move it (Vtol = 2 %:
about 0.781, 0.550, 0.408; 10 %: 0.595, 0.355, 0.245).  Beyond it ``ei``/``ei2``/``ei3``
raise :class:`ShaperError` ("defining equations have no solution ... branch ends";
the CLI exits 4); use ``si`` (specified insensitivity) for more damping.  The EI family
is designed for Vtol below 0.5 (its seed looks for the undamped humps below V = 0.5):
``ei``/``ei2``/``ei3`` raise ValueError for Vtol >= ``EI_VTOL_LIMIT`` (0.5; the CLI exits 2).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.optimize import root
from scipy.special import comb

from .core import (MAX_IMPULSES, Band, Shaper, ShaperError, check_damping, check_freq, check_insensitivity,
                   check_vtol, make_shaper)

DEFAULT_VERIFY_INSENSITIVITY = 0.2

EI_MAX_DAMPING: dict[str, float] = {"ei": 0.693, "ei2": 0.450, "ei3": 0.320}
"""Largest supported damping ratio of each EI-family shaper at Vtol = 5 % (see the module doc)."""

EI_VTOL_LIMIT = 0.5
"""The EI family's Vtol must be below this: the seed looks for the undamped humps below V = 0.5."""


def _verify_band(freq_hz: float, damping: float, insensitivity: float | None) -> tuple[Band, ...]:
    i = DEFAULT_VERIFY_INSENSITIVITY if insensitivity is None else check_insensitivity(insensitivity)
    return (Band((1 - i / 2) * freq_hz, (1 + i / 2) * freq_hz, damping),)


def damped_period_s(freq_hz: float, damping: float) -> float:
    """Damped period ``1 / (f sqrt(1 - z^2))`` in seconds for ``freq_hz`` in Hz."""
    return 1.0 / (freq_hz * math.sqrt(1.0 - damping * damping))


def zvdn(freq_hz: float, damping: float = 0.0, n: int = 1, *, insensitivity: float | None = None) -> Shaper:
    """ZV with ``n`` derivative constraints: ZV for n = 0, ZVD n = 1, ZVDD n = 2, ...

    Closed form: ``A_i = C(n+1, i) K^i / (1 + K)^(n+1)``, ``T_i = i Td / 2``, with
    ``K = exp(-z pi / sqrt(1-z^2))`` and ``Td`` the damped period (s).  The shaper is
    verified on ``[(1-I/2) f, (1+I/2) f]`` (I = ``insensitivity``, default 0.2).

    Example:
        >>> zvdn(1.0, 0.0, 1).amplitudes.tolist()
        [0.25, 0.5, 0.25]
    """
    f = check_freq("freq_hz", freq_hz)
    z = check_damping("damping", damping)
    if int(n) != n or not 0 <= n <= MAX_IMPULSES - 2:
        raise ValueError(f"n (number of derivative constraints) must be an integer in "
                         f"[0, {MAX_IMPULSES - 2}], got {n!r}")
    n = int(n)
    K = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    i = np.arange(n + 2)
    a = comb(n + 1, i) * K ** i
    t = i * damped_period_s(f, z) / 2.0
    kind = {0: "zv", 1: "zvd", 2: "zvdd"}.get(n, f"zvd{n}")
    return make_shaper(a, t, kind, _verify_band(f, z, insensitivity),
                       info={"freq_hz": f, "damping": z, "derivatives": n})


def zv(freq_hz: float, damping: float = 0.0, *, insensitivity: float | None = None) -> Shaper:
    """Zero-vibration shaper (2 impulses, half a damped period long); see :func:`zvdn`."""
    return zvdn(freq_hz, damping, 0, insensitivity=insensitivity)


def zvd(freq_hz: float, damping: float = 0.0, *, insensitivity: float | None = None) -> Shaper:
    """ZV and derivative shaper (3 impulses, one damped period); see :func:`zvdn`."""
    return zvdn(freq_hz, damping, 1, insensitivity=insensitivity)


def zvdd(freq_hz: float, damping: float = 0.0, *, insensitivity: float | None = None) -> Shaper:
    """ZV and two derivatives (4 impulses, 1.5 damped periods); see :func:`zvdn`."""
    return zvdn(freq_hz, damping, 2, insensitivity=insensitivity)


def mzv(freq_hz: float, damping: float = 0.0, *, insensitivity: float | None = None) -> Shaper:
    """Modified ZV: 3 impulses at 0, 3Td/8, 3Td/4 (Td = damped period, s) with V = 0 at ``freq_hz``.

    The times put the impulse vectors at 0, 135 and 270 degrees; the amplitudes
    are the unique positive solution of the zero-vibration conditions:
    ``A ~ [1, sqrt(2) K, K^2]`` with ``K = exp(-0.75 z pi / sqrt(1 - z^2))``.

    Example:
        >>> mzv(1.0).amplitudes.round(4).tolist()
        [0.2929, 0.4142, 0.2929]
    """
    f = check_freq("freq_hz", freq_hz)
    z = check_damping("damping", damping)
    K = math.exp(-0.75 * z * math.pi / math.sqrt(1 - z * z))
    a = np.array([1.0, math.sqrt(2.0) * K, K * K])
    td = damped_period_s(f, z)
    t = np.array([0.0, 0.375 * td, 0.75 * td])
    return make_shaper(a, t, "mzv", _verify_band(f, z, insensitivity), info={"freq_hz": f, "damping": z})


# ---------------------------------------------------------------------------
# EI family

def ei_undamped(vtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form undamped EI (amplitudes, times in design periods): (1+V)/4, (1-V)/2, (1+V)/4."""
    v = check_vtol(vtol)
    return np.array([(1 + v) / 4, (1 - v) / 2, (1 + v) / 4]), np.array([0.0, 0.5, 1.0])


def ei2_undamped(vtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form undamped two-hump EI (amplitudes, times in design periods)."""
    v = check_vtol(vtol)
    x = (v * v * (math.sqrt(1 - v * v) + 1)) ** (1.0 / 3.0)
    a1 = (3 * x * x + 2 * x + 3 * v * v) / (16 * x)
    return np.array([a1, 0.5 - a1, 0.5 - a1, a1]), np.array([0.0, 0.5, 1.0, 1.5])


def ei3_undamped(vtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form undamped three-hump EI (amplitudes, times in design periods)."""
    v = check_vtol(vtol)
    a1 = (1 + 3 * v + 2 * math.sqrt(2 * v * (v + 1))) / 16
    a2 = (1 - v) / 4
    a3 = 1 - 2 * (a1 + a2)
    return np.array([a1, a2, a3, a2, a1]), np.array([0.0, 0.5, 1.0, 1.5, 2.0])


_UNDAMPED = {1: ei_undamped, 2: ei2_undamped, 3: ei3_undamped}


def _h(a: np.ndarray, t: np.ndarray, w: float, z: float) -> tuple[complex, complex]:
    """H and dH/dw at angular frequency ``w`` (rad/s) for impulses (a, t)."""
    c = z + 1j * math.sqrt(1 - z * z)
    u = t - t[-1]
    e = np.exp(w * c * u)
    return complex(e @ a), complex((a * c * u * e).sum())


def _layout(n_humps: int) -> tuple[list[str], int]:
    """Ordered list of feature kinds (low to high frequency) and the index fixed at w = 1."""
    feats = ["z"]
    for _ in range(n_humps):
        feats += ["h", "z"]
    # one hump EI: z h z (fix h); two: z h z h z (fix middle z); three: z h z h z h z (fix middle h)
    return feats, len(feats) // 2


def _unknown_seed(n_humps: int, vtol: float) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Undamped closed form and the frequencies (relative to design) of its zeros and humps."""
    a, t = _UNDAMPED[n_humps](vtol)
    feats, fixed = _layout(n_humps)
    r = np.linspace(0.3, 1.7, 28001)
    v = np.abs(np.exp(2j * np.pi * r[:, None] * (t - t[-1])) @ a)
    # local minima (zeros) and maxima (humps) around r = 1
    mins = [i for i in range(1, r.size - 1) if v[i] <= v[i - 1] and v[i] <= v[i + 1] and v[i] < 1e-3]
    maxs = [i for i in range(1, r.size - 1) if v[i] >= v[i - 1] and v[i] >= v[i + 1] and v[i] < EI_VTOL_LIMIT]
    nz = feats.count("z")
    nh = feats.count("h")
    if len(mins) < nz or len(maxs) < nh:
        raise ShaperError(f"EI ({n_humps} hump) at Vtol {100 * vtol:.3g} %: the undamped design's zeros and humps "
                          f"were not all found (the seed looks for humps below V = {EI_VTOL_LIMIT:g})")
    # pick the nz zeros and nh humps closest to 1 (they alternate around it)
    mins = sorted(sorted(mins, key=lambda i: abs(r[i] - 1))[:nz])
    maxs = sorted(sorted(maxs, key=lambda i: abs(r[i] - 1))[:nh])
    zs = iter(r[mins])
    hs = iter(r[maxs])
    freqs = [float(next(zs) if k == "z" else next(hs)) for k in feats]
    return a, t, freqs


def _residuals(x: np.ndarray, n_imp: int, feats: list[str], fixed: int, vtol: float, z: float) -> np.ndarray:
    a = np.concatenate([[1.0 - x[: n_imp - 1].sum()], x[: n_imp - 1]])
    t = np.concatenate([[0.0], x[n_imp - 1: 2 * n_imp - 2]])
    fr = list(x[2 * n_imp - 2:])
    fr.insert(fixed, 1.0)
    res = []
    for kind, r in zip(feats, fr):
        h, dh = _h(a, t, 2 * math.pi * r, z)
        if kind == "z":
            res += [h.real, h.imag]
        else:
            res += [abs(h) ** 2 - vtol * vtol, 2 * (h.conjugate() * dh).real * 2 * math.pi]
    return np.array(res)


def _solve(n_humps: int, vtol: float, z: float, x0: np.ndarray) -> np.ndarray:
    with np.errstate(all="ignore"):
        try:
            return _solve_raw(n_humps, vtol, z, x0)
        except OverflowError:  # Python's float ** and complex abs raise where numpy gives inf
            raise ShaperError(f"EI ({n_humps} hump) equations did not converge at z={z} (residual overflow)") from None


def _solve_raw(n_humps: int, vtol: float, z: float, x0: np.ndarray) -> np.ndarray:
    n_imp = n_humps + 2
    feats, fixed = _layout(n_humps)
    sol = root(_residuals, x0, args=(n_imp, feats, fixed, vtol, z), method="hybr", options={"xtol": 1e-14})
    err = float(np.max(np.abs(_residuals(sol.x, n_imp, feats, fixed, vtol, z))))
    if not np.isfinite(err) or err > 1e-10:
        sol = root(_residuals, sol.x, args=(n_imp, feats, fixed, vtol, z), method="lm",
                   options={"xtol": 1e-15, "ftol": 1e-15})
        err = float(np.max(np.abs(_residuals(sol.x, n_imp, feats, fixed, vtol, z))))
    if not np.isfinite(err) or err > 1e-10:
        raise ShaperError(f"EI ({n_humps} hump) equations did not converge at z={z} (residual {err:.2e})")
    return sol.x


@lru_cache(maxsize=256)
def hump_shaper_unit(n_humps: int, vtol: float, damping: float) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """EI-family shaper for a 1 Hz mode: (amplitudes, times in s, feature frequencies in Hz).

    Solved from the exact defining conditions; at z = 0 the solve is started from a
    perturbed closed form (so it checks the closed form rather than copying it).
    Feature frequencies are the zeros and humps from low to high, including the
    fixed one at 1 Hz.
    """
    a0, t0, freqs = _unknown_seed(n_humps, vtol)
    n_imp = n_humps + 2
    feats, fixed = _layout(n_humps)
    free = [f for i, f in enumerate(freqs) if i != fixed]
    x = np.concatenate([a0[1:], t0[1:], free])
    x = x * (1 + 1e-3 * np.cos(np.arange(x.size)))  # perturb: the solve must find the solution itself
    # continuation in z from the undamped solution, halving the step when a solve fails
    x = _solve(n_humps, vtol, 0.0, x)

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[float]]:
        a = np.concatenate([[1.0 - x[: n_imp - 1].sum()], x[: n_imp - 1]])
        t = np.concatenate([[0.0], x[n_imp - 1: 2 * n_imp - 2]])
        fr = list(x[2 * n_imp - 2:])
        fr.insert(fixed, 1.0)
        return a, t, fr

    def branch_end(zk: float, x: np.ndarray) -> ShaperError:
        a, t, fr = unpack(x)
        name = {1: "EI", 2: "two-hump EI", 3: "three-hump EI"}[n_humps]
        return ShaperError(
            f"{name} (Vtol {100 * vtol:.3g} %) does not exist at damping z = {damping:g}: its defining "
            f"equations have no solution beyond z = {zk:.5f}, where the branch ends (two impulses "
            f"{np.diff(t).min():.3g} periods apart are merging and the highest zero has run off to "
            f"{max(fr):.4g} x the design frequency); supported range z < {zk:.5f}; use si"
            f" for more damping")

    # continuation in z from the undamped solution, halving the step when a solve fails
    zk, step = 0.0, 0.02
    while zk < damping:
        znext = min(damping, zk + step)
        try:
            x_new = _solve(n_humps, vtol, znext, x)
            if np.any(np.diff(unpack(x_new)[1]) <= 0):  # jumped past the branch end (spacing < 0)
                raise ShaperError("impulse times out of order")
        except ShaperError:
            step /= 2
            if step < 1e-4:
                raise branch_end(zk, x) from None
            continue
        x, zk = x_new, znext
    a, t, fr = unpack(x)
    if np.any(a <= 0) or np.any(np.diff(t) <= 0):
        raise branch_end(zk, x)
    return tuple(a), tuple(t), tuple(fr)



def _hump(n_humps: int, kind: str, freq_hz: float, damping: float, vtol: float,
          insensitivity: float | None) -> Shaper:
    f = check_freq("freq_hz", freq_hz)
    z = check_damping("damping", damping)
    v = check_vtol(vtol)
    if v >= EI_VTOL_LIMIT:
        raise ValueError(f"vtol of the EI family must be below {EI_VTOL_LIMIT:g} ({100 * EI_VTOL_LIMIT:g} %), got {vtol!r}")
    a, t, fr = hump_shaper_unit(n_humps, v, z)
    feats, _ = _layout(n_humps)
    info = {"freq_hz": f, "damping": z, "vtol": v,
            "zeros_hz": [r * f for k, r in zip(feats, fr) if k == "z"],
            "humps_hz": [r * f for k, r in zip(feats, fr) if k == "h"]}
    if insensitivity is None:
        zeros = info["zeros_hz"]
        lo, hi = min(zeros), max(zeros)
        bands = (Band(lo, hi, z),)  # between the outer zeros, V <= Vtol by construction
    else:
        bands = _verify_band(f, z, insensitivity)
    return make_shaper(np.array(a), np.array(t) / f, kind, bands, info=info)


def ei(freq_hz: float, damping: float = 0.0, vtol: float = 0.05, *, insensitivity: float | None = None) -> Shaper:
    """Extra-insensitive shaper (3 impulses, about one period, s) with V = vtol at ``freq_hz`` (Hz).

    Undamped it equals the closed form ``[(1+V)/4, (1-V)/2, (1+V)/4]`` at ``[0, T/2, T]``.
    Verified between its outer zeros unless ``insensitivity`` gives a band.  Exists for
    ``damping <= 0.693`` at vtol = 0.05 (see the module doc; beyond: ShaperError, use si).

    Example:
        >>> ei(1.2).amplitudes.round(4).tolist()
        [0.2625, 0.475, 0.2625]
    """
    return _hump(1, "ei", freq_hz, damping, vtol, insensitivity)


def ei2(freq_hz: float, damping: float = 0.0, vtol: float = 0.05, *, insensitivity: float | None = None) -> Shaper:
    """Two-hump EI shaper (4 impulses, about 1.5 periods) for ``freq_hz`` (Hz); see module doc.

    Exists for ``damping <= 0.450`` at vtol = 0.05 (beyond: ShaperError, use si).

    Example:
        >>> round(ei2(1.0).duration_s, 6)
        1.5
    """
    return _hump(2, "ei2", freq_hz, damping, vtol, insensitivity)


def ei3(freq_hz: float, damping: float = 0.0, vtol: float = 0.05, *, insensitivity: float | None = None) -> Shaper:
    """Three-hump EI shaper (5 impulses, about 2 periods) for ``freq_hz`` (Hz); see module doc.

    Exists for ``damping <= 0.320`` at vtol = 0.05 (beyond: ShaperError, use si).

    Example:
        >>> round(ei3(1.0).duration_s, 6)
        2.0
    """
    return _hump(3, "ei3", freq_hz, damping, vtol, insensitivity)
