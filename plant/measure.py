"""Recordings of a real crane and what they show: the modes (from a video, the tracked angles,
one angle alone or a hook IMU) and the paper's residual vibration of a shaped move.

A *recording* is one of

* a video of the printed markers (``plant.track``: the two link angles per frame);
* a CSV with a header row: the angles (``t_s``, ``theta1_deg`` and/or ``theta2_deg``; what
  ``plant track`` and ``plant simulate`` write, NaN for lost samples) or an IMU's
  acceleration (``t_s``, ``ax_mps2`` [, ``ay_mps2``]; ``t``, ``ax``, ``ay`` are read too).

Modes come from the free swing: a recorded move is cut where the trolley stops (the tracked
trolley marker; ``start_s`` for a CSV without one), a free-swing recording is used whole. Each
signal gives both modes (every signal the swing moves carries both, unless it sits on a node)
with their 1-sigma uncertainty; the recording's estimate is their inverse-variance mean.

Times in s, angles in deg, frequencies in Hz, accelerations in m/s^2.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .identify import ModeFit, combine_modes, identify_modes
from .track import VIDEO_SUFFIXES, Tracking, read_tracking_csv, stop_time_s, track_video

__all__ = ["Recording", "load_recording", "RecordingModes", "identify_recording", "residual_percent",
           "swing_centre_deg", "RESIDUAL_LOWPASS_HZ",
           "ANGLE_SIGNALS", "IMU_SIGNALS"]

#: The residual's low-pass (Hz): a zero-phase filter that keeps the swing and takes the frame
#: to frame scatter of a tracked angle out of the peak (the peak of |angle| is biased up by
#: noise; above the crane's highest mode, this leaves the swing itself alone). 0: none.
RESIDUAL_LOWPASS_HZ = 8.0

#: The free swing starts this long after the tracked stop: the marker settles within a
#: quarter pixel while a shaped move still creeps (the board's last command ends up to 0.08 s
#: later in the tests), and the swing of that creep is still the move's. A stop given by hand
#: (``start_s``, ``--stop-s``) is taken as it is.
SETTLE_S = 0.1

#: The signals a recording may carry, by kind: column names (a CSV's header, lower case).
ANGLE_SIGNALS = ("theta1_deg", "theta2_deg")
IMU_SIGNALS = ("ax_mps2", "ay_mps2")
#: Short spellings a CSV may use for the same columns.
_ALIASES = {"t": "t_s", "time_s": "t_s", "ax": "ax_mps2", "ay": "ay_mps2", "theta1": "theta1_deg",
            "theta2": "theta2_deg"}


@dataclass
class Recording:
    """Uniform samples ``t_s`` (s) of one or more ``signals`` (name -> array, NaN = lost),
    ``kind`` ("video", "angles" or "imu"), ``stop_s`` when the trolley stopped (s; None: not
    seen, e.g. a free swing or a CSV without the trolley), the ``tracking`` of a video."""

    t_s: np.ndarray
    signals: dict[str, np.ndarray]
    kind: str
    source: str
    stop_s: float | None = None
    tracking: Tracking | None = None

    def window_start_s(self, start_s: float | None = None) -> float:
        """Where the free swing starts: ``start_s`` if given, else :data:`SETTLE_S` after the
        trolley's tracked stop, else the first sample."""
        if start_s is not None:
            return float(start_s)
        return float(self.t_s[0]) if self.stop_s is None else float(self.stop_s) + SETTLE_S


def _csv_recording(path: Path, signals: Sequence[str] | None) -> Recording:
    cols = read_tracking_csv(path)
    cols = {_ALIASES.get(k, k): v for k, v in cols.items()}
    if "t_s" not in cols:
        raise ValueError(f"{path}: needs a time column t_s (s) in its header")
    t = cols["t_s"]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: t_s must be finite and increase strictly")
    angles = [k for k in ANGLE_SIGNALS if k in cols]
    imu = [k for k in IMU_SIGNALS if k in cols]
    if signals:
        missing = [s for s in signals if _ALIASES.get(s, s) not in cols]
        if missing:
            raise ValueError(f"--signal: {path} has no column {missing[0]!r} (it has {', '.join(cols)})")
        chosen = [_ALIASES.get(s, s) for s in signals]
    else:
        # an IMU's ay (along the link) is second order in the swing (centripetal, and gravity's
        # cos): its spectrum is 2 f1, f2 - f1, ...; the swing's modes are in ax, across the link
        chosen = angles or imu[:1]
    if not chosen:
        raise ValueError(f"{path}: no signal column: needs theta1_deg and/or theta2_deg (angles) or "
                         "ax_mps2 [, ay_mps2] (an IMU)")
    kind = "angles" if all(c in ANGLE_SIGNALS for c in chosen) else "imu" if all(c in IMU_SIGNALS for c in chosen) \
        else "signals"
    stop = stop_time_s(t, cols["trolley_u_px"]) if "trolley_u_px" in cols else None
    return Recording(t, {c: cols[c] for c in chosen}, kind, str(path), stop)


def load_recording(path: str | Path, *, signals: Sequence[str] | None = None, fps: float | None = None,
                   mirror: bool = False, preview_dir: str | Path | None = None) -> Recording:
    """Read a recording: a video (by its suffix, :data:`plant.track.VIDEO_SUFFIXES`: tracked
    with :func:`plant.track.track_video`) or a CSV with a header (angles or IMU).

    ``signals`` picks CSV columns (e.g. ``["theta2_deg"]``: the payload's angle alone);
    default all angle columns, else the IMU's ``ax_mps2`` (the axis across the link, in the
    plane of the swing; ``ay_mps2``, along the link, is second order in the swing).

    Raises ValueError (missing or unreadable file, bad CSV) or ``plant.track.TrackingFailed``.

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "imu.csv")
        >>> t = np.arange(64) / 100.0
        >>> _ = open(f, "w").write("t,ax\\n" + "".join(f"{a},{np.sin(9 * a)}\\n" for a in t))
        >>> r = load_recording(f); r.kind, sorted(r.signals)
        ('imu', ['ax_mps2'])
    """
    p = Path(path)
    if not p.exists():
        raise ValueError(f"cannot read {p}: no such file")
    if p.suffix.lower() in VIDEO_SUFFIXES:
        tr = track_video(p, fps=fps, mirror=mirror, preview_dir=preview_dir)
        sig = {"theta1_deg": tr.theta1_deg, "theta2_deg": tr.theta2_deg}
        if signals:
            bad = [s for s in signals if _ALIASES.get(s, s) not in sig]
            if bad:
                raise ValueError(f"--signal: a video gives theta1_deg and theta2_deg, not {bad[0]!r}")
            sig = {_ALIASES.get(s, s): sig[_ALIASES.get(s, s)] for s in signals}
        return Recording(tr.t_s, sig, "video", str(p), stop_time_s(tr.t_s, tr.centres_px[:, 0, 0]), tr)
    return _csv_recording(p, signals)


@dataclass
class RecordingModes:
    """The modes of a recording: per signal (name -> [ModeFit] by frequency), and ``modes``
    combined over the signals; ``start_s`` where the free swing began."""

    per_signal: dict[str, list[ModeFit]]
    modes: list[ModeFit]
    start_s: float
    skipped: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The modes schema (``frequencies_hz``, ``damping_ratios``, ``mode_ratios`` null: the
        ratios need both angles' phases) plus the uncertainties, combined and per signal."""
        def modes_obj(ms: list[ModeFit]) -> dict:
            return {"frequencies_hz": [m.freq_hz for m in ms], "damping_ratios": [m.damping_ratio for m in ms],
                    "mode_ratios": None, "frequencies_std_hz": [m.freq_std_hz for m in ms],
                    "damping_ratios_std": [m.damping_std for m in ms], "amplitudes": [m.amplitude for m in ms]}
        return {**modes_obj(self.modes), "start_s": self.start_s,
                "signals": {k: modes_obj(v) for k, v in self.per_signal.items()}, "skipped": self.skipped}


def identify_recording(rec: Recording, n_modes: int = 2, start_s: float | None = None,
                       window: str = "hann") -> RecordingModes:
    """The modes of every signal of ``rec`` over its free swing (from
    :meth:`Recording.window_start_s`) and their combination (:func:`plant.identify.combine_modes`).

    A signal that gives fewer than ``n_modes`` peaks (a node, or too short) is skipped with the
    reason; ValueError when none is left."""
    t0 = rec.window_start_s(start_s)
    per: dict[str, list[ModeFit]] = {}
    skipped: dict[str, str] = {}
    for name, x in rec.signals.items():
        try:
            fits = identify_modes(rec.t_s, x, n_modes=n_modes, window=window, start_s=t0)
        except ValueError as exc:
            skipped[name] = str(exc)
            continue
        if len(fits) < n_modes:
            skipped[name] = f"{len(fits)} of {n_modes} modes found"
            continue
        per[name] = fits
    if not per:
        why = "; ".join(f"{k}: {v}" for k, v in skipped.items())
        raise ValueError(f"{rec.source}: no signal gives {n_modes} modes after t = {t0:g} s ({why})")
    return RecordingModes(per, combine_modes(list(per.values())), t0, skipped)


def _lowpassed(t: np.ndarray, x: np.ndarray, cutoff_hz: float) -> np.ndarray:
    """``x`` through a zero-phase 4th-order Butterworth low-pass at ``cutoff_hz``; lost samples
    stay NaN (the gaps are bridged for the filter only). Unchanged when the cutoff is 0 or not
    below the Nyquist frequency."""
    from scipy.signal import butter, sosfiltfilt
    ok = np.isfinite(x)
    if cutoff_hz <= 0 or ok.sum() < 16:
        return x
    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff_hz >= 0.45 * fs:
        return x
    filled = np.interp(t, t[ok], x[ok])
    y = sosfiltfilt(butter(4, cutoff_hz, fs=fs, output="sos"), filled)
    return np.where(ok, y, np.nan)


def swing_centre_deg(t_s, x, n_modes: int = 2) -> float:
    """Where a free swing is centred (the link's rest angle as the camera sees it, deg): the
    constant of a least-squares fit of the constant and a cosine and sine at each of the
    swing's ``n_modes`` spectral peaks, on the measured samples. A camera turned by a degree
    adds a degree here; the swing about it is what the residual measures.

    Example:
        >>> t = np.arange(600) / 60.0
        >>> round(swing_centre_deg(t, 1.5 + 3 * np.sin(6.9 * t) + np.sin(17.7 * t)), 3)
        1.5
    """
    from .identify import find_peaks_hz, gap_filled
    t = np.asarray(t_s, float)
    xs = np.asarray(x, float)
    tf, xf = gap_filled(t, xs)
    freqs = [f for f, _ in find_peaks_hz(tf, xf, n_modes)]
    ok = np.isfinite(xs)
    tt = t[ok] - t[ok][0]
    basis = [np.ones_like(tt)] + [fn(2 * np.pi * f * tt) for f in freqs for fn in (np.cos, np.sin)]
    coef, *_ = np.linalg.lstsq(np.stack(basis, axis=1), xs[ok], rcond=None)
    return float(coef[0])


def residual_percent(unshaped: Recording, shaped: Recording, *, unshaped_stop_s: float | None = None,
                     shaped_stop_s: float | None = None, lowpass_hz: float = RESIDUAL_LOWPASS_HZ,
                     level: bool = True) -> dict:
    """The paper's residual vibration of a shaped move (its Figure 23 and the 5 % claim): per
    link, the largest |angle| once the trolley has stopped in the shaped recording, as a
    percentage of the same in the unshaped one.

    Lost samples are skipped (never filled in). Each recording's stop is its trolley's
    (tracked; the residual from :data:`SETTLE_S` after it, ``from_s``) or the one given.
    The angles are low-passed at ``lowpass_hz`` first (:data:`RESIDUAL_LOWPASS_HZ`; it must
    lie above the crane's highest mode; 0: raw). With ``level`` (default) each angle is taken
    about its swing's centre after the stop (:func:`swing_centre_deg`, returned as
    ``centre_deg``) rather than the image's vertical: a camera turned by a degree would add a
    degree to a residual of one degree. Returns ``residual_deg`` {unshaped, shaped} and
    ``residual_pct``, lists per angle signal, the stops (s) and the signal names.

    Example:
        >>> t = np.arange(600) / 60.0
        >>> a = Recording(t, {"theta2_deg": 20 * np.sin(7 * t)}, "angles", "a", 0.0)
        >>> b = Recording(t, {"theta2_deg": 0.5 * np.sin(7 * t)}, "angles", "b", 0.0)
        >>> round(residual_percent(a, b)["residual_pct"][0], 3)
        2.5
    """
    names = [k for k in ANGLE_SIGNALS if k in unshaped.signals and k in shaped.signals]
    if not names:
        raise ValueError("the two recordings share no link angle (theta1_deg, theta2_deg)")
    stops, starts = [], []
    for rec, given, label in ((unshaped, unshaped_stop_s, "unshaped"), (shaped, shaped_stop_s, "shaped")):
        s = given if given is not None else rec.stop_s
        if s is None:
            raise ValueError(f"{label} recording {rec.source}: the trolley's stop is not in it "
                             "(no trolley marker seen moving): give --stop-s")
        stops.append(float(s))
        starts.append(rec.window_start_s(given))
    resid, centre = {}, {}
    for rec, s, label in ((unshaped, starts[0], "unshaped"), (shaped, starts[1], "shaped")):
        sel = rec.t_s >= s
        vals, centres = [], []
        for k in names:
            x = _lowpassed(rec.t_s, rec.signals[k], lowpass_hz)[sel]
            if np.count_nonzero(np.isfinite(x)) < 16:
                raise ValueError(f"{label} recording {rec.source}: fewer than 16 {k} samples after the stop "
                                 f"at {s:g} s")
            c = swing_centre_deg(rec.t_s[sel], x) if level else 0.0
            x = x[np.isfinite(x)]
            centres.append(c)
            vals.append(float(np.max(np.abs(x - c))))
        resid[label] = vals
        centre[label] = centres
    pct = [100.0 * s / u if u > 0 else float("nan") for u, s in zip(resid["unshaped"], resid["shaped"])]
    return {"signals": names, "residual_deg": resid, "residual_pct": pct,
            "stop_s": {"unshaped": stops[0], "shaped": stops[1]},
            "from_s": {"unshaped": starts[0], "shaped": starts[1]}, "lowpass_hz": float(lowpass_hz),
            "centre_deg": centre}
