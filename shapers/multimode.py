"""Multi-mode shapers: convolution, and direct minimum-duration design.

Direct design finds the shortest shaper with ``V(f) <= vtol`` on every band:

* on a sample grid (``sample_time_s``): impulses only at multiples of the sample
  time.  For a fixed number of ticks M the constraint ``|H(w_k)| <= vtol`` is a
  second-order cone in the amplitudes; it is solved as an LP (HiGHS) with a
  polygonal *outer* approximation refined by cutting planes (a cut in the
  direction of each violating H) and extra frequencies where the dense check
  finds a violation.  Each LP is the min-max ``min t: Re(e^{-i th} H) <= t``;
  because the outer polygon relaxes the cone, an optimum t above the working
  tolerance proves that M ticks are infeasible (at the sampled frequencies and
  the working tolerance ``vtol (1 - 1e-3)``); a coarse-grid search (its optimum
  is feasible on the fine grid) and a bisection over M give the globally minimum
  duration.  ``max_taps`` limits the nonzero taps (a verified heuristic:
  tap supports from the continuous design, refined by coordinate descent).
  When the continuous ``max_taps``-impulse design already misses ``vtol`` the
  spec is reported infeasible at once (a K-tap grid shaper is a K-impulse
  shaper); otherwise the search is bounded in duration and wall time, and
  gives up with the best worst-case V it found.
* in continuous time with N impulses: multi-start SLSQP with analytic
  gradients of V^2 in amplitudes and times, minimising the last time subject
  to V^2 <= vtol^2 on a frequency grid per band, then refined on violating
  frequencies.  When no start is feasible, a min-max problem gives the best
  achievable worst-case V, reported by :class:`InfeasibleSpecError`.

Every returned shaper is verified on 20,001 frequencies per band.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Sequence

import numpy as np
from scipy.optimize import linprog, minimize

from .core import (DENSE_POINTS, MAX_IMPULSES, Band, InfeasibleSpecError, Shaper, ShaperError, as_band, check_vtol,
                   make_shaper, s_of, vibration)

MARGIN = 2e-4
MAX_GRID_TICKS = 4096
"""Most ticks (LP columns) a grid design searches: the LP of ``m`` ticks has ``m + 1``
columns and a row count set by the bands (not the tick), so this bounds every LP. A spec
whose shortest possible shaper is longer than this many ticks is refused (ValueError,
naming the tick); the upward search stops here (InfeasibleSpecError with the best V)."""
LP_ITERATIONS_PER_SIZE = 10
"""Simplex iteration bound of each grid LP, per row plus column (the designs of the test
suite need at most about 0.35); an LP that hits it ends the design with ShaperError."""
GRID_PER_CYCLE = 12.0
"""Sampled frequencies per (Hz of band width x s of duration) in the grid LP."""
"""Relative safety margin on vtol used inside the optimisers (dense check uses vtol itself)."""


def convolve(*shapers: Shaper, bands: Sequence[Band] | None = None, merge_tol_s: float = 1e-9) -> Shaper:
    """Convolution of shapers (multi-mode by convolution), merging coincident impulses.

    The result's V at any frequency is the product of the factors' V.  It is
    verified on ``bands`` (default: the union of the factors' bands).

    Example:
        >>> from shapers import zv
        >>> convolve(zv(1.0), zv(1.0)).amplitudes.tolist()  # = ZVD
        [0.25, 0.5, 0.25]
    """
    if not shapers:
        raise ValueError("shapers: need at least one shaper to convolve")
    a = np.array([1.0])
    t = np.array([0.0])
    for sh in shapers:
        if not isinstance(sh, Shaper):
            raise ValueError(f"shapers: expected Shaper, got {type(sh).__name__}")
        a = np.outer(a, sh.amplitudes).ravel()
        t = np.add.outer(t, sh.times_s).ravel()
    if bands is None:
        seen: list[Band] = []
        for sh in shapers:
            for b in sh.bands:
                if b not in seen:
                    seen.append(b)
        bands = seen
    kind = "*".join(sh.kind for sh in shapers)
    return make_shaper(a, t, kind, bands, merge_tol_s=merge_tol_s,
                       info={"factors": [sh.to_dict() for sh in shapers]})


# ---------------------------------------------------------------------------
# helpers

def _check_bands(bands: Sequence[Band]) -> list[Band]:
    if isinstance(bands, Band):
        bands = [bands]
    try:
        out = [as_band(b) for b in bands]
    except TypeError:
        raise ValueError("bands must be a sequence of Band") from None
    if not out:
        raise ValueError("bands must not be empty")
    return out


def _sample_freqs(bands: Sequence[Band], duration_s: float, per_cycle: float = 24.0,
                  min_points: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and dampings sampling each band finely enough for a shaper of ``duration_s``."""
    fs, zs = [], []
    for b in bands:
        n = max(min_points, int(math.ceil((b.high_hz - b.low_hz) * max(duration_s, 1e-3) * per_cycle)) + 1)
        g = b.grid(n) if b.high_hz > b.low_hz else np.array([b.low_hz])
        fs.append(g)
        zs.append(np.full(g.size, b.damping))
    return np.concatenate(fs), np.concatenate(zs)


def _dense_worst(a: np.ndarray, t: np.ndarray, bands: Sequence[Band], n: int = DENSE_POINTS
                 ) -> tuple[list[float], list[tuple[float, float]]]:
    """Worst V per band on ``n`` points, and the (freq, damping) of each band's maximum."""
    worst, where = [], []
    for b in bands:
        f = b.grid(n) if b.high_hz > b.low_hz else np.array([b.low_hz])
        v = vibration(a, t, f, b.damping)
        k = int(np.argmax(v))
        worst.append(float(v[k]))
        where.append((float(f[k]), b.damping))
    return worst, where


def _upper_duration(bands: Sequence[Band]) -> float:
    """A generous duration bound (s): a ZVDD per band, convolved (always feasible-ish)."""
    return sum(2.0 / b.low_hz for b in bands)


# ---------------------------------------------------------------------------
# grid design (LP / MILP)

class _GridLP:
    """Feasibility of ``|H(w)| <= r`` at sampled frequencies for taps at k*dt, k = 0..m.

    Rows use the unshifted phasors ``exp(s k dt)``; for m ticks the bound becomes
    ``r exp(z w m dt)``.  The cut directions found for one m are kept and reused
    for every other m (they stay valid outer cuts of the same cone).
    """

    def __init__(self, bands: Sequence[Band], vtol: float, dt: float, max_taps: int | None,
                 t_sample_s: float, n_dirs: int = 8, time_limit_s: float = 60.0):
        self.bands = list(bands)
        self.vtol = vtol
        self.r = vtol * (1 - 5 * MARGIN)  # cuts at r, accepted up to r_ok (Kelley overshoot)
        self.r_ok = vtol * (1 - 2 * MARGIN)
        self.dt = dt
        self.max_taps = max_taps
        self.n_dirs = n_dirs
        self.time_limit_s = time_limit_s
        self.lp_solves = 0
        f, z = _sample_freqs(self.bands, t_sample_s, per_cycle=GRID_PER_CYCLE)
        self.f = f
        self.z = z
        self.cuts: list[tuple[int, float]] = []  # (frequency index, angle)
        self._e_cache: tuple[int, np.ndarray] | None = None

    def add_freq(self, freq_hz: float, damping: float) -> None:
        self.f = np.append(self.f, freq_hz)
        self.z = np.append(self.z, damping)
        self._e_cache = None

    def _phasors(self, m: int) -> np.ndarray:
        if self._e_cache is None or self._e_cache[0] < m + 1:
            n = max(m + 1, int(1.5 * (m + 1)))
            self._e_cache = (n, np.exp(s_of(self.f, self.z)[:, None] * (np.arange(n) * self.dt)[None, :]))
        return self._e_cache[1][:, : m + 1]

    def solve(self, m: int) -> np.ndarray | None:
        """Amplitudes (length m+1) meeting the sampled constraints (|H| <= r_ok), or None.

        Solves the min-max LP ``min t: Re(exp(-i th) H(w_k)) <= t`` over the kept cut
        directions.  Its optimum is a lower bound on the true min-max V (outer
        polygon), so ``t > r`` proves infeasibility; a solution whose true |H| is
        below ``r_ok`` proves feasibility; otherwise cuts are added at the angle of
        H wherever |H| exceeds the LP's t.
        """
        E = self._phasors(m)
        sc = np.exp(2 * np.pi * self.f * self.z * m * self.dt)  # bound scale per frequency
        th = 2 * np.pi * (np.arange(self.n_dirs) + 0.5) / self.n_dirs
        base = np.vstack([(np.cos(a) * E.real + np.sin(a) * E.imag) for a in th])
        base_s = np.tile(sc, self.n_dirs)
        for _ in range(300):
            if self.cuts:
                fi = np.array([c[0] for c in self.cuts])
                an = np.array([c[1] for c in self.cuts])
                A = np.vstack([base, np.cos(an)[:, None] * E[fi].real + np.sin(an)[:, None] * E[fi].imag])
                bs = np.concatenate([base_s, sc[fi]])
            else:
                A, bs = base, base_s
            x, t_lp = self._lp(A, bs, E.shape[1])
            if t_lp > self.r * (1 + 1e-9):
                return None
            v = np.abs(E @ x) / sc
            if float(v.max()) <= self.r_ok:
                return x
            H = E @ x
            bad = np.nonzero(v > max(t_lp, 0.0) * (1 + 1e-7))[0]
            for i in bad:
                self.cuts.append((int(i), float(np.angle(H[i]))))
        raise ShaperError("grid design: cutting planes did not converge")

    def minmax(self, m: int, cols: np.ndarray, rel_tol: float = 1e-4) -> tuple[np.ndarray, float]:
        """Min-max sampled V for taps restricted to ``cols`` (ticks <= m): (taps, V_true).

        Cutting planes until the true max |H| is within ``rel_tol`` of the LP bound.
        """
        E = self._phasors(m)[:, cols]
        sc = np.exp(2 * np.pi * self.f * self.z * m * self.dt)
        th = 2 * np.pi * (np.arange(self.n_dirs) + 0.5) / self.n_dirs
        base = np.vstack([(np.cos(a) * E.real + np.sin(a) * E.imag) for a in th])
        base_s = np.tile(sc, self.n_dirs)
        cuts: list[tuple[int, float]] = []
        for _ in range(300):
            if cuts:
                fi = np.array([c[0] for c in cuts])
                an = np.array([c[1] for c in cuts])
                A = np.vstack([base, np.cos(an)[:, None] * E[fi].real + np.sin(an)[:, None] * E[fi].imag])
                bs = np.concatenate([base_s, sc[fi]])
            else:
                A, bs = base, base_s
            x, t_lp = self._lp(A, bs, E.shape[1])
            H = E @ x
            v = np.abs(H) / sc
            if float(v.max()) <= max(t_lp, 0.0) * (1 + rel_tol) + 1e-15:
                full = np.zeros(m + 1)
                full[cols] = x
                return full, float(v.max())
            for i in np.nonzero(v > t_lp * (1 + 1e-7))[0]:
                cuts.append((int(i), float(np.angle(H[i]))))
        raise ShaperError("grid design: cutting planes did not converge")

    def _lp(self, A: np.ndarray, bs: np.ndarray, nvar: int) -> tuple[np.ndarray, float]:
        """min t s.t. A x <= bs t, sum x = 1, x >= 0 (HiGHS dual simplex)."""
        self.lp_solves += 1
        n = nvar
        c = np.zeros(n + 1)
        c[-1] = 1.0
        max_iter = LP_ITERATIONS_PER_SIZE * (A.shape[0] + n + 2)
        res = linprog(c, A_ub=np.hstack([A, -bs[:, None]]), b_ub=np.zeros(A.shape[0]),
                      A_eq=np.concatenate([np.ones(n), [0.0]])[None, :], b_eq=[1.0],
                      bounds=(0, None), method="highs-ds", options={"maxiter": max_iter})
        if res.status == 1:
            raise ShaperError(f"grid design: an LP of {A.shape[0]} rows x {n} ticks did not finish "
                              f"within its bound of {max_iter} simplex iterations")
        if res.status != 0:
            raise ShaperError(f"grid design: LP failed ({res.message})")
        return np.maximum(res.x[:n], 0.0), float(res.x[-1])


def _min_ticks(lp: "_GridLP", lo: int, hi: int, x_hi: np.ndarray | None) -> tuple[int, np.ndarray]:
    """Smallest feasible m in (lo, hi] given lo infeasible (or 0) and hi feasible (x_hi)."""
    if x_hi is None:
        x_hi = lp.solve(hi)
        if x_hi is None:
            raise ShaperError("grid design: upper bound is not feasible")
    while hi - lo > 1:
        mid = (lo + hi) // 2
        x = lp.solve(mid)
        if x is None:
            lo = mid
        else:
            hi, x_hi = mid, x
    return hi, x_hi


def _upward(lp: "_GridLP", start: int, limit: int) -> tuple[int, int, np.ndarray]:
    """Exponential search from ``start`` ticks: (last infeasible m, first feasible m, its taps)."""
    lo, m = 0, max(1, min(start, limit))
    while True:
        x = lp.solve(m)
        if x is not None:
            return lo, m, x
        if m >= limit:
            x, _ = lp.minmax(m, np.arange(m + 1))
            raise _best_grid_error(f"no grid shaper of at most {m} ticks of {lp.dt:g} s ({m * lp.dt:.4g} s) "
                                   f"meets V <= {100 * lp.vtol:.3g} % (the search stops at "
                                   f"min(4 x a ZVDD per band, MAX_GRID_TICKS = {MAX_GRID_TICKS} ticks))",
                                   lp.bands, x, lp.dt)
        lo, m = m, min(2 * m, limit)


def _grid_search(lp: "_GridLP", start: int, limit: int, hint: tuple[int, np.ndarray] | None) -> tuple[int, np.ndarray]:
    """Globally minimum m for ``lp`` (monotone feasibility), using a feasible ``hint`` if given."""
    if hint is None:
        lo, hi, x = _upward(lp, start, limit)
        return _min_ticks(lp, lo, hi, x)
    hi, x = hint
    step = 2
    lo = hi - step
    while lo > 0:
        xl = lp.solve(lo)
        if xl is None:
            break
        hi, x = lo, xl
        step *= 2
        lo = hi - step
    return _min_ticks(lp, max(lo, 0), hi, x)


MAX_TAPS_TIME_LIMIT_S = 20.0
"""Default wall-time bound (s) of the tap-limited grid search before it reports infeasible."""


def _best_grid_error(message: str, bands: Sequence[Band], x: np.ndarray, dt: float) -> InfeasibleSpecError:
    """InfeasibleSpecError carrying the dense-verified worst V of grid taps ``x`` (tick k at k dt)."""
    t = np.arange(x.size) * dt
    nz = x > 1e-12
    sh = make_shaper(x[nz], t[nz], "grid", bands, merge_tol_s=0.0, drop_below=0.0,
                     info={"sample_time_s": dt})
    return InfeasibleSpecError(f"{message}; best worst-case V found {100 * sh.max_worst_v:.2f} %",
                               best_v=sh.max_worst_v, best_shaper=sh)


def _max_taps_search(bands: Sequence[Band], vtol: float, dt: float, k: int, m_free: int, x_free: np.ndarray,
                     lp_free: "_GridLP", limit: int, time_limit_s: float = MAX_TAPS_TIME_LIMIT_S,
                     ) -> tuple[int, np.ndarray]:
    """Short grid shaper with at most ``k`` taps (heuristic; feasibility is verified).

    First the continuous k-impulse design (:func:`design_continuous`): a grid shaper
    with k taps is a k-impulse continuous shaper, so when that design finds no
    k-impulse shaper meeting ``vtol``, :class:`InfeasibleSpecError` is raised at
    once with its best worst-case V (a lower bound, up to the multi-start search,
    on what any k-tap grid shaper achieves).  Otherwise its times give the tap
    structure: for m ticks they are rescaled to m and rounded, then each interior
    tap is moved by up to +-3 ticks (coordinate descent) while the exact min-max V
    of the LP on that support decreases.  m starts at the larger of the
    unrestricted grid optimum and the continuous optimum (both lower bounds) and
    increases one tick at a time until V <= vtol, for at most
    ``max(40, m_start // 2)`` ticks and ``time_limit_s`` seconds (wall time); when
    the bound is reached, InfeasibleSpecError carries the dense-verified worst V of
    the best min-max shaper tried.  The result is densely verified.
    """
    try:
        c = design_continuous(bands, vtol, k, seed=0, n_starts=12)
    except InfeasibleSpecError as e:
        raise InfeasibleSpecError(
            f"no grid shaper with at most {k} taps meets V <= {100 * vtol:.3g} % on every band: the "
            f"continuous-time {k}-impulse design already fails (a {k}-tap grid shaper is a {k}-impulse "
            f"shaper); best worst-case V found {100 * e.best_v:.2f} %",
            best_v=e.best_v, best_shaper=e.best_shaper) from None
    deadline = time.monotonic() + float(time_limit_s)
    rel = c.times_s / c.duration_s
    lp = _GridLP(bands, vtol, dt, None, m_free * dt)
    lp.f, lp.z = lp_free.f.copy(), lp_free.z.copy()
    start = max(m_free, int(math.floor(c.duration_s / dt)))
    m_stop = min(limit, start + max(40, start // 2))
    best: tuple[float, np.ndarray] | None = None  # (sampled min-max V, taps) of the best support tried
    m = start
    from crane_shaper.progress import progress

    bar = progress(total=m_stop - start + 1, desc=f"--max-taps {k}: shaper length", unit="tick")
    try:
        while True:  # at least one support is always tried, so the error carries a finite best V
            m_tried = m
            ticks = np.rint(rel * m).astype(int)
            ticks = np.unique(np.clip(ticks, 0, m))
            x, v = lp.minmax(m, ticks)
            improved = True
            while v > lp.r_ok and improved and time.monotonic() < deadline:
                improved = False
                for j in range(1, ticks.size - 1):
                    if time.monotonic() >= deadline:
                        break
                    best_d = None
                    for d in (-3, -2, -1, 1, 2, 3):
                        tt = ticks.copy()
                        tt[j] += d
                        if tt[j] <= tt[j - 1] or tt[j] >= tt[j + 1]:
                            continue
                        x2, v2 = lp.minmax(m, tt)
                        if v2 < v - 1e-12:
                            best_d, v, x = d, v2, x2
                    if best_d is not None:
                        ticks[j] += best_d
                        improved = True
            if best is None or v < best[0]:
                best = (v, x)
            if v <= lp.r_ok:
                t = np.arange(m + 1) * dt
                nz = x > 0
                worst, where = _dense_worst(x[nz], t[nz], bands)
                bad = [w for vv, w in zip(worst, where) if vv > vtol]
                if not bad:
                    lp_free.lp_solves += lp.lp_solves
                    return m, x
                for fz in bad:
                    lp.add_freq(*fz)
            else:
                m += 1
                bar.update(1)
            if m > m_stop or time.monotonic() >= deadline:
                break
        lp_free.lp_solves += lp.lp_solves
        why = "time limit" if time.monotonic() >= deadline else "duration limit"
        msg = (f"no grid shaper with at most {k} taps found meeting V <= {100 * vtol:.3g} % up to "
               f"{m_tried} ticks = {m_tried * dt:.4g} s ({why}: {time_limit_s:g} s, {m_stop} ticks)")
        assert best is not None
        raise _best_grid_error(msg, bands, best[1], dt)
    finally:
        bar.close()


def design_grid(bands: Sequence[Band], vtol: float = 0.05, sample_time_s: float = 0.005,
                max_taps: int | None = None, max_duration_s: float | None = None,
                coarse_factor: int = 4, max_taps_time_limit_s: float = MAX_TAPS_TIME_LIMIT_S) -> Shaper:
    """Globally minimum-duration shaper with impulses at multiples of ``sample_time_s`` (s).

    See :func:`design_direct`.  The search first runs on a grid ``coarse_factor``
    times coarser (its optimum is feasible on the fine grid, so it is an upper
    bound), then proves minimality on the fine grid by LP infeasibility below.
    With ``max_taps`` the tap-limited search of :func:`_max_taps_search` runs from
    the unrestricted optimum (a lower bound) upward, for at most
    ``max_taps_time_limit_s`` seconds of wall time.  Raises :class:`InfeasibleSpecError`
    (with a finite ``best_v``, the dense-verified worst V of the best shaper found)
    when no shaper is found: at once when even the continuous ``max_taps``-impulse
    design fails, else when the duration or time bound of the search is reached.
    """
    bands = _check_bands(bands)
    vtol = check_vtol(vtol)
    dt = float(sample_time_s)
    if not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"sample_time_s must be positive (s), got {sample_time_s!r}")
    if max_taps is not None:
        if int(max_taps) != max_taps or max_taps < 1:
            raise ValueError(f"max_taps must be an integer >= 1, got {max_taps!r}")
        max_taps = int(max_taps)
    if not max_taps_time_limit_s >= 0:
        raise ValueError(f"max_taps_time_limit_s must be >= 0 (s), got {max_taps_time_limit_s!r}")
    if max(b.high_hz for b in bands) >= 0.5 / dt:
        raise ValueError(f"sample_time_s {dt} s is too long for the bands (Nyquist {0.5 / dt} Hz)")
    t_max = _upper_duration(bands) if max_duration_s is None else float(max_duration_s)
    limit = min(int(math.ceil(4 * t_max / dt)) + 10, MAX_GRID_TICKS)
    start = max(1, int(0.5 / max(b.high_hz for b in bands) / dt))
    if all(b.damping == 0.0 for b in bands):
        # undamped: positive impulses within T give |H(f)| >= cos(pi f T) while 2 pi f T < pi, so
        # V(f_low) <= vtol needs T >= acos(vtol) / (pi f_low): no shorter shaper exists
        f_low = min(b.low_hz for b in bands)
        start = max(start, int(math.floor(math.acos(vtol) / (math.pi * f_low) / dt)))
    if start > MAX_GRID_TICKS:
        raise ValueError(
            f"the tick (sample_time_s) {dt:g} s is too fine for these bands: their shortest shaper lasts at least "
            f"{start * dt:.4g} s = {start} ticks, above the grid design's {MAX_GRID_TICKS} ticks "
            f"(MAX_GRID_TICKS); use a tick of at least {start * dt / MAX_GRID_TICKS:.3g} s")
    hint = None
    t_ref = sum(1.0 / b.low_hz for b in bands)
    c = int(coarse_factor)
    solves = 0
    if c > 1 and max(b.high_hz for b in bands) < 0.5 / (dt * c) and start >= 4 * c:
        lpc = _GridLP(bands, vtol, dt * c, None, t_ref)
        mc, xc = _grid_search(lpc, max(1, start // c), limit // c + 1, None)
        x = np.zeros(mc * c + 1)
        x[::c] = xc
        hint = (mc * c, x)
        solves += lpc.lp_solves
    lp = _GridLP(bands, vtol, dt, None, t_ref)
    if hint is not None:  # same sampled frequencies: the coarse cut directions are valid here too
        lp.f, lp.z, lp.cuts = lpc.f.copy(), lpc.z.copy(), list(lpc.cuts)
        lp._e_cache = None
    m, x = _grid_search(lp, start, limit, hint)
    while True:
        t = np.arange(m + 1) * dt
        nz = x > 0
        worst, where = _dense_worst(x[nz], t[nz], bands)
        bad = [w for v, w in zip(worst, where) if v > vtol]
        if not bad:
            break
        for fz in bad:  # add the violating frequency; m - 1 stays infeasible, so search upward
            lp.add_freq(*fz)
        x = lp.solve(m)
        while x is None:
            m += 1
            if m > limit:
                xb, _ = lp.minmax(limit, np.arange(limit + 1))
                raise _best_grid_error(f"grid design: no feasible duration up to {limit} ticks", bands, xb, dt)
            x = lp.solve(m)
    solves += lp.lp_solves
    m_free = m
    if max_taps is not None and np.count_nonzero(x > 1e-12) > max_taps:
        m, x = _max_taps_search(bands, vtol, dt, max_taps, m, x, lp, limit, max_taps_time_limit_s)
        solves += lp.lp_solves
    keep = x > 1e-12
    ticks = np.nonzero(keep)[0]
    ticks = ticks - ticks[0]  # a leading zero tap: the same shaper, shifted
    return make_shaper(x[keep], ticks * dt, "grid", bands,
                       info={"sample_time_s": dt, "ticks": ticks.tolist(), "vtol": vtol,
                             "max_taps": max_taps, "lp_solves": solves,
                             "searched_ticks_any_taps": int(m_free)})


# ---------------------------------------------------------------------------
# continuous N-impulse design (SLSQP with analytic gradients)

def _unpack(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    return x[:n], np.concatenate([[0.0], x[n: 2 * n - 1]])


def _v2_and_grad(x: np.ndarray, n: int, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """V^2 at each complex s (rad/s) and its gradient w.r.t. x = [a_1..a_n, t_2..t_n]."""
    a, t = _unpack(x, n)
    u = t - t[-1]
    E = np.exp(s[:, None] * u[None, :])  # (K, n)
    H = E @ a
    Hc = np.conj(H)[:, None]
    ga = 2 * (Hc * E).real  # dV2/da
    dH_dt = a[None, :] * s[:, None] * E  # (K, n), own-term part
    dH_dt[:, -1] -= s * H  # t_n shifts every exponent
    gt = 2 * (Hc * dH_dt).real
    return np.abs(H) ** 2, np.hstack([ga, gt[:, 1:]])


def _slsqp_min_time(x0: np.ndarray, n: int, s: np.ndarray, r2: float, t_cap: float, maxiter: int = 300):
    nv = 2 * n - 1
    obj_g = np.zeros(nv)
    obj_g[-1] = 1.0
    D = np.zeros((n - 1, nv))  # t_{i+1} - t_i >= 0 (t_1 = 0 handled by bounds)
    for i in range(n - 2):
        D[i + 1, n + i] = -1.0
        D[i + 1, n + i + 1] = 1.0
    D[0, n] = 1.0
    cons = [
        {"type": "eq", "fun": lambda x: np.array([x[:n].sum() - 1.0]),
         "jac": lambda x: np.concatenate([np.ones(n), np.zeros(n - 1)])[None, :]},
        {"type": "ineq", "fun": lambda x: r2 - _v2_and_grad(x, n, s)[0],
         "jac": lambda x: -_v2_and_grad(x, n, s)[1]},
        {"type": "ineq", "fun": lambda x: D @ x, "jac": lambda x: D},
    ]
    bounds = [(0.0, 1.0)] * n + [(0.0, t_cap)] * (n - 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = minimize(lambda x: x[-1], x0, jac=lambda x: obj_g, method="SLSQP", bounds=bounds,
                       constraints=cons, options={"maxiter": maxiter, "ftol": 1e-12})
    return res.x


def _slsqp_minmax(x0: np.ndarray, n: int, s: np.ndarray, t_cap: float, maxiter: int = 300) -> np.ndarray:
    """Minimise the largest V^2 over the sampled s with the last time <= t_cap; x = [..., v2]."""
    nv = 2 * n - 1
    D = np.zeros((n - 1, nv + 1))
    for i in range(n - 2):
        D[i + 1, n + i] = -1.0
        D[i + 1, n + i + 1] = 1.0
    D[0, n] = 1.0
    g = np.zeros(nv + 1)
    g[-1] = 1.0

    def vcon(y):
        return y[-1] - _v2_and_grad(y[:-1], n, s)[0]

    def vjac(y):
        J = -_v2_and_grad(y[:-1], n, s)[1]
        return np.hstack([J, np.ones((J.shape[0], 1))])

    cons = [
        {"type": "eq", "fun": lambda y: np.array([y[:n].sum() - 1.0]),
         "jac": lambda y: np.concatenate([np.ones(n), np.zeros(n)])[None, :]},
        {"type": "ineq", "fun": vcon, "jac": vjac},
        {"type": "ineq", "fun": lambda y: D @ y, "jac": lambda y: D},
    ]
    bounds = [(0.0, 1.0)] * n + [(0.0, t_cap)] * (n - 1) + [(0.0, 1.0)]
    v2_0 = float(np.max(_v2_and_grad(x0, n, s)[0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = minimize(lambda y: y[-1], np.concatenate([x0, [v2_0]]), jac=lambda y: g, method="SLSQP",
                       bounds=bounds, constraints=cons, options={"maxiter": maxiter, "ftol": 1e-14})
    return res.x[:-1]


def _clean(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    a, t = _unpack(x, n)
    a = np.maximum(a, 0.0)
    t = np.maximum.accumulate(np.maximum(t, 0.0))
    return a / a.sum(), t


def _seeds(n: int, t_guess: float, n_starts: int, seed: int, extra: list[np.ndarray]) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = list(extra)
    # symmetric structured seeds: equal spacing, binomial-like amplitudes
    for scale in (1.0, 0.85, 1.15):
        t = np.linspace(0, t_guess * scale, n)
        a = np.array([math.comb(n - 1, i) for i in range(n)], float) ** 0.5
        out.append(np.concatenate([a / a.sum(), t[1:]]))
    while len(out) < n_starts:
        t = np.sort(rng.uniform(0, t_guess * rng.uniform(0.7, 1.3), n - 1))
        a = rng.uniform(0.3, 1.0, n)
        out.append(np.concatenate([a / a.sum(), t]))
    return out


def _grid_seed(bands: Sequence[Band], vtol: float, n: int, t_ref: float) -> list[np.ndarray]:
    """Seeds from a fine-grid LP design, its taps clustered into n impulses."""
    dt = max(t_ref / 160.0, 1e-4)
    if max(b.high_hz for b in bands) >= 0.5 / dt:
        return []
    try:
        g = design_grid(bands, vtol, dt)
    except (InfeasibleSpecError, ShaperError, ValueError):
        return []
    a, t = g.amplitudes, g.times_s
    if a.size < n:
        return []
    # cluster by splitting at the n-1 largest gaps
    gaps = np.diff(t)
    cut = np.sort(np.argsort(gaps)[::-1][: n - 1]) + 1
    groups = np.split(np.arange(a.size), cut)
    aa = np.array([a[gi].sum() for gi in groups])
    tt = np.array([(a[gi] * t[gi]).sum() / a[gi].sum() for gi in groups])
    tt -= tt[0]
    return [np.concatenate([aa / aa.sum(), tt[1:]])]


def design_continuous(bands: Sequence[Band], vtol: float = 0.05, n_impulses: int = 7, seed: int = 0,
                      n_starts: int = 24, max_duration_s: float | None = None) -> Shaper:
    """Minimum-duration N-impulse shaper in continuous time; see :func:`design_direct`."""
    bands = _check_bands(bands)
    vtol = check_vtol(vtol)
    if int(n_impulses) != n_impulses or not 1 <= n_impulses <= MAX_IMPULSES:
        raise ValueError(f"n_impulses must be an integer in [1, {MAX_IMPULSES}], got {n_impulses!r}")
    n = int(n_impulses)
    t_cap = _upper_duration(bands) if max_duration_s is None else float(max_duration_s)
    if n == 1:
        sh = make_shaper([1.0], [0.0], "direct", bands)
        raise InfeasibleSpecError(f"a single impulse cannot reduce vibration (V = 1 > {vtol:.4g})",
                                  best_v=sh.max_worst_v, best_shaper=sh)
    r2 = (vtol * (1 - MARGIN)) ** 2
    t_guess = 0.5 * sum(1.0 / b.center_hz for b in bands) * max(1.0, (n - 1) / (2 * len(bands)))
    f, z = _sample_freqs(bands, t_cap * 0.5, per_cycle=10.0, min_points=16)
    s = s_of(f, z)
    extra = _grid_seed(bands, vtol, n, sum(1.0 / b.low_hz for b in bands))
    def polish(x0: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Min-time SLSQP from x0, re-solved with violating frequencies added; (worst V, a, t)."""
        x = _slsqp_min_time(x0, n, s, r2, t_cap)
        s_loc = s
        for _ in range(6):
            a, t = _clean(x, n)
            worst, where = _dense_worst(a, t, bands, n=2001)
            if max(worst) <= vtol * (1 - MARGIN / 4) or max(worst) > 2 * vtol:
                break
            s_loc = np.concatenate([s_loc, s_of(np.array([w[0] for w in where]), np.array([w[1] for w in where]))])
            x = _slsqp_min_time(np.concatenate([a, t[1:]]), n, s_loc, r2, t_cap)
        a, t = _clean(x, n)
        return max(_dense_worst(a, t, bands, n=2001)[0]), a, t

    feasible: list[tuple[float, np.ndarray, np.ndarray]] = []
    best_any: tuple[float, np.ndarray, np.ndarray] | None = None
    for x0 in _seeds(n, t_guess, n_starts, seed, extra):
        wv, a, t = polish(x0)
        if best_any is None or wv < best_any[0]:
            best_any = (wv, a, t)
        if wv <= vtol:
            feasible.append((t[-1], a, t))
    if not feasible:
        # min-max: the best achievable worst-case V with n impulses (and a route to feasibility)
        cand = []
        for x0 in _seeds(n, t_guess, n_starts, seed + 1, extra + [np.concatenate([best_any[1], best_any[2][1:]])]):
            x = _slsqp_minmax(x0, n, s, t_cap)
            a, t = _clean(x, n)
            cand.append((max(_dense_worst(a, t, bands, n=2001)[0]), a, t))
        cand.sort(key=lambda c: c[0])
        for wv, a, t in cand[:4]:
            if wv <= vtol * (1 - MARGIN / 4):
                feasible.append((t[-1], a, t))
                pw, pa, pt = polish(np.concatenate([a, t[1:]]))
                if pw <= vtol:
                    feasible.append((pt[-1], pa, pt))
        if not feasible:
            wv, a, t = cand[0]
            sh = make_shaper(a, t, "direct", bands, merge_tol_s=0.0, info={"n_impulses": n, "vtol": vtol})
            raise InfeasibleSpecError(
                f"no {n}-impulse shaper found with V <= {100 * vtol:.3g} % on every band; "
                f"best worst-case V found {100 * sh.max_worst_v:.2f} %", best_v=sh.max_worst_v, best_shaper=sh)
    feasible.sort(key=lambda c: c[0])
    for _, a, t in feasible:
        sh = make_shaper(a, t, "direct", bands, merge_tol_s=0.0, drop_below=0.0,
                         info={"n_impulses": n, "vtol": vtol, "seed": seed, "n_starts": n_starts})
        if sh.max_worst_v <= vtol * (1 + 1e-9):
            return sh
    raise ShaperError(f"continuous design: no candidate passed the dense verification (V <= {vtol})")


def design_direct(bands: Sequence[Band], *, vtol: float = 0.05, n_impulses: int | None = None,
                  sample_time_s: float | None = None, max_taps: int | None = None, seed: int = 0,
                  n_starts: int = 24) -> Shaper:
    """Direct multi-mode minimum-duration shaper with V <= ``vtol`` (fraction) on every band.

    Exactly one of ``n_impulses`` (continuous times) or ``sample_time_s`` (impulses at
    multiples of the sample time in s, e.g. 0.005; optionally at most ``max_taps``
    nonzero taps) must be given.  Raises :class:`InfeasibleSpecError` with ``best_v``
    when no shaper of that form meets the spec.

    Example:
        >>> from shapers import bands_from_modes
        >>> sh = design_direct(bands_from_modes([1.17, 3.75], 0.4), sample_time_s=0.005)
        >>> round(sh.duration_s, 3)
        0.985
    """
    if (n_impulses is None) == (sample_time_s is None):
        raise ValueError("give exactly one of n_impulses or sample_time_s")
    if n_impulses is not None:
        if max_taps is not None:
            raise ValueError("max_taps applies only with sample_time_s")
        return design_continuous(bands, vtol, n_impulses, seed=seed, n_starts=n_starts)
    return design_grid(bands, vtol, sample_time_s, max_taps)
