"""Quantisation of a shaper for the firmware: delays in ticks, gains in Q15 or Q31.

Delays are rounded to the nearest integer number of ticks (coincident taps are
merged, gains added).  Gains are rounded to ``q_bits`` fractional bits with the
largest-remainder method so they sum to exactly ``2**q_bits`` (1.0 in fixed
point); then, among the other roundings (each gain the floor or the ceiling of
its exact value, sum unchanged), single-LSB swaps are kept while they lower the
worst V over the shaper's bands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .core import DENSE_POINTS, Band, Shaper, make_shaper, s_of, vibration


@dataclass(frozen=True, eq=False)
class QuantizedShaper:
    """A shaper as the firmware runs it.

    Attributes:
        delays_ticks: tap delays in sample ticks, strictly increasing, first 0.
        gains_q: tap gains as integers in Q``q_bits`` (value / 2**q_bits), sum exactly 2**q_bits.
        sample_time_s: tick length in seconds (0.005 for the firmware).
        q_bits: fractional bits (15 for Q15, 31 for Q31).
        source: the float shaper it came from.
    """

    delays_ticks: np.ndarray
    gains_q: np.ndarray
    sample_time_s: float
    q_bits: int
    source: Shaper | None = None

    @property
    def n_taps(self) -> int:
        return int(self.delays_ticks.size)

    @property
    def duration_ticks(self) -> int:
        return int(self.delays_ticks[-1])

    def as_shaper(self, bands: tuple[Band, ...] | None = None, n: int = DENSE_POINTS) -> Shaper:
        """The float shaper the device really runs (gains / 2**q, ticks * dt), re-verified.

        Verified on ``bands`` (default: the source shaper's bands).
        """
        a = self.gains_q.astype(float) / float(2 ** self.q_bits)
        t = self.delays_ticks.astype(float) * self.sample_time_s
        bs = bands if bands is not None else (self.source.bands if self.source is not None else ())
        kind = (self.source.kind if self.source is not None else "shaper") + f"@q{self.q_bits}"
        return make_shaper(a, t, kind, bs, merge_tol_s=0.0, drop_below=0.0, n=n,
                           info={"sample_time_s": self.sample_time_s, "q_bits": self.q_bits,
                                 "delays_ticks": self.delays_ticks.tolist(),
                                 "gains_q": self.gains_q.tolist()})

    def to_dict(self) -> dict:
        return {"delays_ticks": self.delays_ticks.tolist(), "gains_q": self.gains_q.tolist(),
                "sample_time_s": self.sample_time_s, "q_bits": self.q_bits}


def largest_remainder(weights: np.ndarray, total: int) -> np.ndarray:
    """Integers proportional to ``weights`` (>= 0) summing exactly to ``total``.

    Floors ``weights / sum * total`` and gives the remaining units to the largest
    fractional parts (ties to the earlier index).

    Example:
        >>> largest_remainder(np.array([1.0, 1.0, 1.0]), 32768).tolist()
        [10923, 10923, 10922]
    """
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.size == 0 or np.any(w < 0) or not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise ValueError("weights must be a non-empty vector of non-negative finite numbers")
    exact = w / w.sum() * total
    base = np.floor(exact).astype(np.int64)
    rest = int(total - base.sum())
    order = np.argsort(-(exact - base), kind="stable")
    base[order[:rest]] += 1
    return base


def _worst(gains: np.ndarray, q: int, ticks: np.ndarray, dt: float, bands: tuple[Band, ...], n: int) -> float:
    a = gains / float(2 ** q)
    t = ticks * dt
    out = 0.0
    for b in bands:
        f = b.grid(n) if b.high_hz > b.low_hz else np.array([b.low_hz])
        out = max(out, float(vibration(a, t, f, b.damping).max()))
    return out


def _phasor_rows(ticks: np.ndarray, dt: float, bands: tuple[Band, ...], n: int) -> list[np.ndarray]:
    """Per band, ``P[k, i] = exp(s_k (t_i - t_max))`` on ``n`` frequencies (``core.response``'s
    terms): ``|P @ a|`` is V of amplitudes ``a`` at the band's sample frequencies."""
    t = ticks * dt
    u = t - t.max()
    rows = []
    for b in bands:
        f = b.grid(n) if b.high_hz > b.low_hz else np.array([b.low_hz])
        rows.append(np.exp(s_of(f, np.full(f.shape, b.damping))[:, None] * u[None, :]))
    return rows


def _best_swap(gains: np.ndarray, q: int, rows: list[np.ndarray], ups: np.ndarray, downs: np.ndarray,
               best: float) -> tuple[float, tuple[int, int] | None]:
    """The single-LSB swap (gain ``i`` up one, gain ``j`` down one) the scan of every pair in
    order (``ups`` outer, ``downs`` inner, ``i != j``) keeps: each pair whose worst V is below
    the running best by more than 1e-12 becomes the best. V of every pair from one matrix
    product per band, as H changes by ``(P[:, i] - P[:, j]) / 2**q``."""
    scale = float(2 ** q)
    a = gains / scale
    w = np.zeros((ups.size, downs.size))
    for P in rows:
        h = P @ a                                          # (n,)
        down = P[:, downs] / scale                         # (n, len(downs))
        for r, i in enumerate(ups):                        # one row of pairs at a time: bounded memory
            w[r] = np.maximum(w[r], np.abs((h + P[:, i] / scale)[:, None] - down).max(axis=0))
    move = None
    for (r, c), v in np.ndenumerate(w):
        if ups[r] != downs[c] and v < best - 1e-12:
            best, move = float(v), (int(ups[r]), int(downs[c]))
    return best, move


def quantize(shaper: Shaper, sample_time_s: float = 0.005, q_bits: int = 15, *,
             improve: bool = True, search_points: int = 2001) -> QuantizedShaper:
    """Quantise ``shaper`` to integer tick delays (``sample_time_s`` in s) and Q``q_bits`` gains.

    Gains sum to exactly ``2**q_bits``; taps whose gain rounds to zero are dropped.
    With ``improve``, other roundings (each gain floor or ceil of its exact value)
    are tried by single-LSB swaps, kept while they lower the worst V (checked on ``search_points`` per band; :meth:`QuantizedShaper.as_shaper`
    re-verifies densely).

    Example:
        >>> from shapers import zvd
        >>> qs = quantize(zvd(1.0), 0.005, 15)
        >>> qs.delays_ticks.tolist(), qs.gains_q.tolist()
        ([0, 100, 200], [8192, 16384, 8192])
    """
    if not isinstance(shaper, Shaper):
        raise ValueError("shaper must be a Shaper")
    dt = float(sample_time_s)
    if not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"sample_time_s must be positive (s), got {sample_time_s!r}")
    if int(q_bits) != q_bits or not 1 <= q_bits <= 31:
        raise ValueError(f"q_bits must be an integer in [1, 31], got {q_bits!r}")
    q = int(q_bits)
    total = 2 ** q
    ticks = np.rint(shaper.times_s / dt).astype(np.int64)
    uniq, inv = np.unique(ticks, return_inverse=True)
    amps = np.zeros(uniq.size)
    np.add.at(amps, inv, shaper.amplitudes)
    gains = largest_remainder(amps, total)
    bands = shaper.bands
    if improve and bands and gains.size > 1:
        # only roundings: every gain stays floor or ceil of its exact value
        exact = amps / amps.sum() * total
        lo_g, hi_g = np.floor(exact).astype(np.int64), np.ceil(exact).astype(np.int64)
        best = _worst(gains, q, uniq, dt, bands, search_points)
        rows = _phasor_rows(uniq, dt, bands, search_points)
        for _ in range(gains.size):
            ups = np.nonzero(gains < hi_g)[0]
            downs = np.nonzero((gains > lo_g) & (gains > 1))[0]
            if ups.size == 0 or downs.size == 0:
                break
            best, move = _best_swap(gains, q, rows, ups, downs, best)
            if move is None:
                break
            gains = gains.copy()
            gains[move[0]] += 1
            gains[move[1]] -= 1
    keep = gains > 0
    if not np.all(keep):  # a zero gain tap is dropped; the sum is unchanged
        uniq, gains = uniq[keep], gains[keep]
    uniq = uniq - uniq[0]
    assert int(gains.sum()) == total
    return QuantizedShaper(uniq.astype(np.int64), gains.astype(np.int64), dt, q, shaper)
