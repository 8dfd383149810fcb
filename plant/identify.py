"""Finding modes in sampled signals: windowed FFT, sub-bin peak refinement, damping,
and the amplitude dependence of the crane's frequencies.

Frequencies in Hz, times in s, angles in degrees.
"""
from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from .description import Crane

__all__ = ["Spectrum", "spectrum", "find_peaks_hz", "refine_peak_hz", "fit_damped_modes", "ModeEstimate",
           "identify_signal", "read_angles_csv", "free_vibration_frequencies_hz", "amplitude_sweep",
           "amplitude_bands", "padded_spectrum", "spectrum_xlim_hz", "plot_spectrum_peaks", "ModeFit",
           "identify_modes", "combine_modes", "gap_filled"]


@dataclass(frozen=True)
class Spectrum:
    """One-sided amplitude spectrum of a real signal (window-gain corrected)."""

    freqs_hz: np.ndarray
    amplitude: np.ndarray
    window: str
    sample_rate_hz: float


def _uniform_rate(t_s: np.ndarray) -> float:
    t = np.asarray(t_s, float)
    if t.ndim != 1 or t.size < 8:
        raise ValueError("t_s must be a 1-D array of at least 8 samples")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValueError("t_s must increase strictly")
    mean = float(np.mean(dt))
    if np.max(np.abs(dt - mean)) > 0.01 * mean:
        raise ValueError("t_s must be uniformly sampled (within 1 %)")
    return 1.0 / mean


def spectrum(t_s, x, window: str = "hann") -> Spectrum:
    """Windowed one-sided amplitude spectrum (mean removed) of samples x at times t_s (s).

    window: "hann" or "rect".  A sinusoid of amplitude A on a bin gives a peak of height ~A.

    Example:
        >>> t = np.arange(600) / 60.0; s = spectrum(t, 2 * np.sin(2 * np.pi * 1.5 * t))
        >>> round(float(s.freqs_hz[np.argmax(s.amplitude)]), 3), round(float(s.amplitude.max()), 3)
        (1.5, 2.0)
    """
    fs, xs = _samples(t_s, x)
    return _amplitude_spectrum(xs, fs, window, xs.size)


def _samples(t_s, x) -> tuple[float, np.ndarray]:
    """The uniform sample rate (Hz) of ``t_s`` and ``x`` as floats of the same shape."""
    fs = _uniform_rate(t_s)
    xs = np.asarray(x, float)
    if xs.shape != np.shape(t_s):
        raise ValueError("x must have the same shape as t_s")
    return fs, xs


def _amplitude_spectrum(xs: np.ndarray, fs: float, window: str, nfft: int) -> Spectrum:
    """One-sided amplitude spectrum of ``xs`` (mean removed, windowed) over ``nfft`` points
    (zero-padded when ``nfft`` exceeds the record); a sinusoid of amplitude A peaks near A."""
    xs = xs - xs.mean()
    n = xs.size
    if window == "hann":
        w = np.hanning(n + 2)[1:-1]
    elif window == "rect":
        w = np.ones(n)
    else:
        raise ValueError(f"window must be 'hann' or 'rect', got {window!r}")
    X = np.fft.rfft(xs * w, nfft)
    return Spectrum(np.fft.rfftfreq(nfft, 1.0 / fs), 2.0 * np.abs(X) / np.sum(w), window, fs)


def padded_spectrum(t_s, x, window: str = "hann", pad_factor: int = 8) -> Spectrum:
    """The windowed amplitude spectrum of :func:`spectrum`, zero-padded to at least
    ``pad_factor`` times the record (a power of two) for display: the bins are
    ``pad_factor`` times finer, so two modes a few record-bins apart are drawn as two
    resolved peaks instead of a few bins joined by lines (the resolution itself is still
    the record's, about 1 / record length in Hz). Heights as :func:`spectrum`'s.

    Example:
        >>> t = np.arange(600) / 60.0; s = padded_spectrum(t, 2 * np.sin(2 * np.pi * 1.55 * t))
        >>> round(float(s.freqs_hz[np.argmax(s.amplitude)]), 2), round(float(s.amplitude.max()), 2)
        (1.55, 2.0)
    """
    fs, xs = _samples(t_s, x)
    if int(pad_factor) < 1:
        raise ValueError(f"pad_factor must be at least 1, got {pad_factor!r}")
    nfft = 1 << int(math.ceil(math.log2(max(2, xs.size * int(pad_factor)))))
    return _amplitude_spectrum(xs, fs, window, nfft)


def spectrum_xlim_hz(peaks_hz, sample_rate_hz: float, record_s: float) -> tuple[float, float]:
    """The x range of a spectrum plot, from the data: 0 to 2.5 x the highest peak (at least
    20 record bins, at most Nyquist), so a 0.24 Hz crane fills the plot as a 2.8 Hz one does.

    Example:
        >>> [round(v, 3) for v in spectrum_xlim_hz([0.24, 0.68], 200.0, 30.0)]
        [0.0, 1.7]
    """
    nyq = 0.5 * float(sample_rate_hz)
    top = 2.5 * max([float(f) for f in peaks_hz if np.isfinite(f)] or [nyq / 2.5])
    return 0.0, float(min(nyq, max(top, 20.0 / float(record_s))))


def plot_spectrum_peaks(ax, spec: Spectrum, peaks_hz, *, color: str, label: str) -> list[str]:
    """Draw ``spec`` on the matplotlib axes ``ax`` and mark each of ``peaks_hz`` on it with a
    dot and its frequency as text (``"0.242 Hz"``, 3 decimals). Returns the peak labels drawn.
    """
    ax.plot(spec.freqs_hz, spec.amplitude, color=color, label=label, lw=1.2)
    labels = []
    for f in peaks_hz:
        a = float(np.interp(f, spec.freqs_hz, spec.amplitude))
        text = f"{float(f):.3f} Hz"
        ax.plot([f], [a], "o", color=color, ms=4)
        ax.annotate(text, (f, a), textcoords="offset points", xytext=(4, 6), fontsize=8, color=color)
        labels.append(text)
    return labels


def refine_peak_hz(spec: Spectrum, k: int) -> float:
    """Sub-bin frequency (Hz) of the spectral peak at bin k.

    Hann: the two-bin ratio estimator delta = (2 r - 1) / (r + 1), r = |X_{k+-1}| / |X_k|
    (exact for one sinusoid far from others); rect: parabolic interpolation of the
    log magnitude.
    """
    a = spec.amplitude
    if not 0 < k < a.size - 1:
        return float(spec.freqs_hz[k])
    df = spec.freqs_hz[1] - spec.freqs_hz[0]
    if spec.window == "hann":
        if a[k + 1] >= a[k - 1]:
            r = a[k + 1] / a[k]
            delta = (2 * r - 1) / (r + 1)
        else:
            r = a[k - 1] / a[k]
            delta = -(2 * r - 1) / (r + 1)
    else:
        la, lb, lc = np.log(np.maximum(a[k - 1:k + 2], 1e-300))
        den = la - 2 * lb + lc
        delta = 0.5 * (la - lc) / den if den != 0 else 0.0
    return float(spec.freqs_hz[k] + delta * df)


def find_peaks_hz(t_s, x, n_peaks: int = 2, window: str = "hann", min_hz: float = 0.05,
                  min_separation_hz: float | None = None) -> list[tuple[float, float]]:
    """The n largest local maxima of the spectrum above min_hz: [(freq_hz refined, amplitude)], by frequency.

    Example:
        >>> t = np.arange(1200) / 60.0
        >>> x = np.sin(2 * np.pi * 1.1007 * t) + 0.3 * np.sin(2 * np.pi * 2.8163 * t)
        >>> [round(f, 3) for f, _ in find_peaks_hz(t, x)]
        [1.101, 2.816]
    """
    spec = spectrum(t_s, x, window)
    a = spec.amplitude
    df = spec.freqs_hz[1]
    sep = 4 * df if min_separation_hz is None else min_separation_hz
    cand = [k for k in range(1, a.size - 1) if a[k] >= a[k - 1] and a[k] > a[k + 1] and spec.freqs_hz[k] >= min_hz]
    cand.sort(key=lambda k: -a[k])
    chosen: list[int] = []
    for k in cand:
        if all(abs(spec.freqs_hz[k] - spec.freqs_hz[c]) >= sep for c in chosen):
            chosen.append(k)
        if len(chosen) == n_peaks:
            break
    peaks = [(refine_peak_hz(spec, k), float(a[k])) for k in chosen]
    return sorted(peaks)


@dataclass(frozen=True)
class ModeEstimate:
    """A mode found in a signal: frequency (Hz, damped), damping ratio, amplitude (signal units)."""

    freq_hz: float
    damping_ratio: float
    amplitude: float


def fit_damped_modes(t_s, x, freqs_hz: Sequence[float]) -> list[ModeEstimate]:
    """Least-squares fit of ``offset + sum_i A_i exp(-z_i w_i t) cos(w_i sqrt(1-z_i^2) t + p_i)``.

    Starts from the given frequencies (e.g. FFT peaks); returns one estimate per
    mode, with the damped frequency in Hz and the damping ratio.

    Example:
        >>> t = np.arange(1200) / 60.0; w = 2 * np.pi * 1.2
        >>> x = 3 * np.exp(-0.02 * w * t) * np.cos(w * np.sqrt(1 - 0.02 ** 2) * t)
        >>> round(fit_damped_modes(t, x, [1.2])[0].damping_ratio, 4)
        0.02
    """
    return [ModeEstimate(f.freq_hz, f.damping_ratio, f.amplitude) for f in _fit_modes(t_s, x, freqs_hz)]


@dataclass(frozen=True)
class ModeFit:
    """A mode fitted to one signal, with its 1-sigma uncertainty from the fit: frequency (Hz,
    damped) and ``freq_std_hz``, damping ratio and ``damping_std``, amplitude (signal units).

    The uncertainties are the least-squares covariance ``s^2 (J^T J)^-1`` (s^2 the residual
    variance): they count noise, not a model error such as the swing's nonlinearity."""

    freq_hz: float
    freq_std_hz: float
    damping_ratio: float
    damping_std: float
    amplitude: float

    def to_dict(self) -> dict:
        return {"freq_hz": self.freq_hz, "freq_std_hz": self.freq_std_hz, "damping_ratio": self.damping_ratio,
                "damping_std": self.damping_std, "amplitude": self.amplitude}


def _fit_modes(t_s, x, freqs_hz: Sequence[float]) -> list[ModeFit]:
    """The damped-sinusoid fit of :func:`fit_damped_modes` on the samples given (they need not
    be uniform: lost samples are simply absent), with the covariance of the parameters."""
    t = np.asarray(t_s, float)
    xs = np.asarray(x, float)
    t0 = t - t[0]
    f0 = np.asarray(freqs_hz, float)
    if f0.ndim != 1 or f0.size == 0 or np.any(f0 <= 0):
        raise ValueError("freqs_hz must be a non-empty list of positive frequencies")
    m = f0.size

    def model(p):
        out = np.full_like(t0, p[0])
        for i in range(m):
            wd, z, ac, as_ = p[1 + 4 * i:5 + 4 * i]
            env = np.exp(-z * wd * t0 / np.sqrt(max(1 - z * z, 1e-12)))
            out += env * (ac * np.cos(wd * t0) + as_ * np.sin(wd * t0))
        return out

    # linear least squares for amplitudes at the start frequencies, zero damping
    basis = [np.ones_like(t0)]
    for f in f0:
        w = 2 * np.pi * f
        basis += [np.cos(w * t0), np.sin(w * t0)]
    coef, *_ = np.linalg.lstsq(np.stack(basis, axis=1), xs, rcond=None)
    p0 = [coef[0]]
    for i, f in enumerate(f0):
        p0 += [2 * np.pi * f, 1e-3, coef[1 + 2 * i], coef[2 + 2 * i]]
    lo = [-np.inf] + [v for f in f0 for v in (2 * np.pi * f * 0.8, 0.0, -np.inf, -np.inf)]
    hi = [np.inf] + [v for f in f0 for v in (2 * np.pi * f * 1.2, 0.5, np.inf, np.inf)]
    p0 = np.clip(p0, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
    sol = least_squares(lambda p: model(p) - xs, p0, bounds=(lo, hi), x_scale="jac")
    dof = max(1, xs.size - sol.x.size)
    s2 = float(np.sum(sol.fun ** 2)) / dof
    try:
        cov = s2 * np.linalg.pinv(sol.jac.T @ sol.jac)
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        std = np.full(sol.x.size, np.nan)
    res = []
    for i in range(m):
        wd, z, ac, as_ = sol.x[1 + 4 * i:5 + 4 * i]
        res.append(ModeFit(float(wd / (2 * np.pi)), float(std[1 + 4 * i] / (2 * np.pi)), float(z),
                           float(std[2 + 4 * i]), float(np.hypot(ac, as_))))
    return res


def identify_signal(t_s, x, n_modes: int = 2, window: str = "hann") -> list[ModeEstimate]:
    """FFT peaks, refined, then a damped-sinusoid fit: frequency (Hz) and damping per mode."""
    peaks = find_peaks_hz(t_s, x, n_modes, window)
    if not peaks:
        raise ValueError("no spectral peak found in the signal")
    return fit_damped_modes(t_s, x, [f for f, _ in peaks])


def gap_filled(t_s, x) -> tuple[np.ndarray, np.ndarray]:
    """``x`` with its NaN samples (lost frames) linearly interpolated from their neighbours and
    the leading and trailing NaN cut: for a spectrum only, which needs uniform samples. The
    fits of :func:`identify_modes` use the measured samples alone.

    Example:
        >>> gap_filled(np.arange(5.0), [np.nan, 1.0, np.nan, 3.0, 4.0])[1].tolist()
        [1.0, 2.0, 3.0, 4.0]
    """
    t = np.asarray(t_s, float)
    xs = np.asarray(x, float)
    ok = np.flatnonzero(np.isfinite(xs))
    if ok.size == 0:
        return t[:0], xs[:0]
    sl = slice(ok[0], ok[-1] + 1)
    tt, xx = t[sl], xs[sl]
    good = np.isfinite(xx)
    return tt, np.interp(tt, tt[good], xx[good])


#: Fewer measured samples than this in the window is not a record to identify from.
MIN_IDENTIFY_SAMPLES = 32


def identify_modes(t_s, x, n_modes: int = 2, window: str = "hann", start_s: float | None = None,
                   end_s: float | None = None) -> list[ModeFit]:
    """Modes of one signal with their uncertainty.

    Any signal the swing moves will do: a link angle (deg), a hook accelerometer's axis
    (m/s^2), ... Within ``[start_s, end_s]`` the zero-padded FFT of the gap-filled signal finds
    the ``n_modes`` peaks, then a damped-sinusoid least-squares fit on the measured samples
    only (:func:`gap_filled` fills gaps for the FFT, never for the fit) gives the frequencies,
    damping ratios and their 1-sigma uncertainties.

    Parameters
    ----------
    t_s : array_like
        Sample times, s, uniform (within 1 %).
    x : array_like
        The signal, same length; NaN where a sample was lost.
    n_modes : int
        How many modes to look for.
    window : {"hann", "rect"}
        The FFT window of the peak search.
    start_s, end_s : float, optional
        The window, s (a recorded move: start when the trolley stops, so that the record is
        the free swing). Default: all.

    Returns
    -------
    list of ModeFit
        By frequency: ``freq_hz`` (damped, Hz), ``freq_std_hz``, ``damping_ratio``,
        ``damping_std``, ``amplitude`` (the signal's unit).

    Raises
    ------
    ValueError
        Fewer than :data:`MIN_IDENTIFY_SAMPLES` measured samples in the window, non-uniform
        times, or no spectral peak.

    Examples
    --------
    >>> t = np.arange(1200) / 60.0
    >>> x = np.sin(2 * np.pi * 1.1 * t) + 0.3 * np.sin(2 * np.pi * 2.8 * t); x[100:110] = np.nan
    >>> [round(m.freq_hz, 4) for m in identify_modes(t, x)]
    [1.1, 2.8]
    """
    t = np.asarray(t_s, float)
    xs = np.asarray(x, float)
    if t.shape != xs.shape or t.ndim != 1:
        raise ValueError("t_s and x must be 1-D arrays of the same length")
    sel = np.ones(t.size, bool)
    if start_s is not None:
        sel &= t >= start_s
    if end_s is not None:
        sel &= t <= end_s
    t, xs = t[sel], xs[sel]
    good = np.isfinite(xs)
    if good.sum() < MIN_IDENTIFY_SAMPLES:
        raise ValueError(f"only {int(good.sum())} measured samples in the window "
                         f"(at least {MIN_IDENTIFY_SAMPLES} needed)")
    tf, xf = gap_filled(t, xs)
    peaks = find_peaks_hz(tf, xf, int(n_modes), window)
    if not peaks:
        raise ValueError("no spectral peak found in the signal")
    return _fit_modes(t[good], xs[good], [f for f, _ in peaks])


def combine_modes(per_signal: Sequence[Sequence[ModeFit]]) -> list[ModeFit]:
    """One estimate per mode from several signals' (each sorted by frequency, the same count):
    the inverse-variance weighted mean of frequency and damping, with its standard deviation
    (an estimate without a finite positive uncertainty counts only when no other has one).

    Example:
        >>> a = [ModeFit(1.0, 0.01, 0.0, 0.001, 1.0)]; b = [ModeFit(1.1, 0.02, 0.0, 0.001, 1.0)]
        >>> round(combine_modes([a, b])[0].freq_hz, 4)
        1.02
    """
    sets = [list(s) for s in per_signal if len(s)]
    if not sets:
        raise ValueError("no modes to combine")
    n = min(len(s) for s in sets)
    out = []
    for k in range(n):
        fits = [s[k] for s in sets]
        def mean(vals, stds):
            vals, stds = np.asarray(vals, float), np.asarray(stds, float)
            ok = np.isfinite(stds) & (stds > 0)
            if not ok.any():
                return float(np.mean(vals)), float("nan")
            w = 1.0 / stds[ok] ** 2
            return float(np.sum(w * vals[ok]) / np.sum(w)), float(1.0 / np.sqrt(np.sum(w)))
        f, fs = mean([m.freq_hz for m in fits], [m.freq_std_hz for m in fits])
        z, zs = mean([m.damping_ratio for m in fits], [m.damping_std for m in fits])
        out.append(ModeFit(f, fs, z, zs, float(max(m.amplitude for m in fits))))
    return out


def read_angles_csv(path: str | Path) -> dict:
    """Read a CSV of ``t, theta1, theta2`` (s, deg; a header row is optional).

    Returns dict with arrays t, theta1_deg, theta2_deg.  Raises ValueError naming
    the file and row on bad data.
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ValueError(f"cannot read {p}: {exc.strerror}") from None
    cols = [0, 1, 2]
    data = []
    for n, row in enumerate(rows, start=1):
        if not row or row[0].lstrip().startswith("#"):
            continue
        try:
            vals = [float(row[c]) for c in cols]
        except ValueError:
            if not data:  # a header: find the columns by name (t..., theta1..., theta2...)
                names = [h.strip().lower() for h in row]
                pick = []
                for prefix in ("t", "theta1", "theta2"):
                    hits = [k for k, h in enumerate(names) if h == prefix or h.startswith(prefix + "_")]
                    pick.append(hits[0] if hits else None)
                if None not in pick:
                    cols = pick
                continue
            raise ValueError(f"{p}: row {n} is not numeric: {row!r}") from None
        except IndexError:
            raise ValueError(f"{p}: row {n} needs columns t, theta1, theta2") from None
        data.append(vals)
    if len(data) < 8:
        raise ValueError(f"{p}: needs at least 8 data rows, has {len(data)}")
    arr = np.array(data)
    return {"t": arr[:, 0], "theta1_deg": arr[:, 1], "theta2_deg": arr[:, 2]}


# ----------------------------------------------------------------------------- amplitude dependence


def free_vibration_frequencies_hz(crane: Crane, theta0_deg: tuple[float, float], duration_s: float = 20.0,
                                  sample_rate_hz: float = 100.0, n_modes: int = 2) -> np.ndarray:
    """Spectral peak frequencies (Hz) of link 2's free vibration from rest at theta0_deg.

    Uses the multibody model (ideal trolley held still).  Returns the n_modes
    largest peaks, by frequency.
    """
    from .multibody import MultibodyCrane
    sim = MultibodyCrane(crane, servo_tau_s=0.0, step_s=2e-3)  # ~1e-5 deg: ample for spectra
    sim.reset(*theta0_deg)
    res = sim.simulate_profile(_rest_profile(), duration_s, 1.0 / sample_rate_hz)
    peaks = find_peaks_hz(res["t"], res["theta2_deg"], n_modes)
    return np.array([f for f, _ in peaks])


def _rest_profile():
    from .profiles import Profile
    return Profile(np.array([0.0]), np.array([0.0]), np.array([0.0]))


def amplitude_sweep(crane: Crane, mode: int, amplitudes_deg: Sequence[float], duration_s: float = 20.0,
                    sample_rate_hz: float = 100.0) -> np.ndarray:
    """Dominant frequency (Hz) of free vibration started in linear mode ``mode`` (0 or 1) at each amplitude.

    The initial condition is the linear mode shape scaled so that the larger of
    the two link angles equals the amplitude (deg); the frequency is the
    refined FFT peak of the link with the larger amplitude in that mode,
    nearest the mode's linear frequency.
    """
    from .lagrange import linear_modes
    from .multibody import MultibodyCrane
    if mode not in (0, 1):
        raise ValueError(f"mode must be 0 or 1, got {mode!r}")
    modes = linear_modes(crane)
    shape = modes.shapes[:, mode] / np.max(np.abs(modes.shapes[:, mode]))
    f_lin = modes.frequencies_hz[mode]
    link = int(np.argmax(np.abs(modes.shapes[:, mode])))
    out = []
    sim = MultibodyCrane(crane, servo_tau_s=0.0, step_s=2e-3)  # ~1e-5 deg: ample for spectra
    for amp in amplitudes_deg:
        if not np.isfinite(amp) or amp <= 0 or amp >= 90:
            raise ValueError(f"amplitudes_deg must be in (0, 90), got {amp!r}")
        th = amp * shape
        sim.reset(float(th[0]), float(th[1]))
        res = sim.simulate_profile(_rest_profile(), duration_s, 1.0 / sample_rate_hz)
        sig = res[f"theta{link + 1}_deg"]
        spec = spectrum(res["t"], sig)
        a = spec.amplitude
        cand = [k for k in range(1, a.size - 1) if a[k] >= a[k - 1] and a[k] > a[k + 1]]
        # the strongest peak within the band the mode can reach (0.5..1.2 x linear)
        cand = [k for k in cand if 0.5 * f_lin <= spec.freqs_hz[k] <= 1.2 * f_lin] or cand
        k = max(cand, key=lambda k: a[k])
        out.append(refine_peak_hz(spec, k))
    return np.array(out)


def amplitude_bands(crane: Crane, max_amplitude_deg: float = 40.0, n_amplitudes: int = 6,
                    duration_s: float = 20.0) -> list[tuple[float, float]]:
    """The (low_hz, high_hz) band each mode sweeps from small swing up to max_amplitude_deg.

    Free vibration is run in each linear mode shape at n_amplitudes amplitudes
    spaced up to max_amplitude_deg (deg, the larger link angle); the band spans
    the linear frequency and every frequency measured.  For the Table 1 crane
    the second mode moves from 2.82 Hz down towards 2.2 Hz at large swing.

    Example:
        >>> from plant import preset
        >>> bands = amplitude_bands(preset("fmi"), max_amplitude_deg=10.0, n_amplitudes=2)
        >>> [round(lo, 2) for lo, hi in bands]
        [1.1, 2.76]
    """
    if not np.isfinite(max_amplitude_deg) or not 0 < max_amplitude_deg < 90:
        raise ValueError(f"max_amplitude_deg must be in (0, 90), got {max_amplitude_deg!r}")
    if int(n_amplitudes) < 1:
        raise ValueError(f"n_amplitudes must be at least 1, got {n_amplitudes!r}")
    if not np.isfinite(duration_s) or duration_s < 2.0:
        raise ValueError(f"duration_s must be at least 2 s, got {duration_s!r}")
    return [tuple(b) for b in _amplitude_bands_cached(crane, float(max_amplitude_deg), int(n_amplitudes),
                                                     float(duration_s))]


@functools.lru_cache(maxsize=32)
def _amplitude_bands_cached(crane: Crane, max_amplitude_deg: float, n_amplitudes: int,
                            duration_s: float) -> tuple[tuple[float, float], ...]:
    from .lagrange import linear_modes
    f_lin = linear_modes(crane).frequencies_hz
    amps = np.linspace(max_amplitude_deg / n_amplitudes, max_amplitude_deg, int(n_amplitudes))
    from crane_shaper.progress import progress

    bands = []
    for mode in progress((0, 1), desc=f"amplitude bands of {crane.name} (free swings)", unit="mode"):
        f = np.concatenate([[f_lin[mode]], amplitude_sweep(crane, mode, amps, duration_s)])
        bands.append((float(f.min()), float(f.max())))
    return tuple(bands)
