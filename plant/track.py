"""Video tracking of the swinging payload: printed ArUco markers on the trolley, the joint and
the payload, found in every frame with OpenCV; the two link angles from the marker centres.

The camera looks roughly perpendicular to the plane of motion, level, the trolley's travel
from left to right in the image (``mirror=True`` when it runs right to left). Three markers of
one ArUco dictionary (default ``DICT_4X4_50``), each printed with a white margin and fixed with
its centre on the line the angle is taken along (docs/measure.md):

* ``trolley`` (id 0): on the trolley, centred on the upper pin A (link 1's pivot);
* ``joint`` (id 1): on link 1, centred on the pin B between the links;
* ``payload`` (id 2): on link 2, centred on its axis (its lower end or its mass centre).

theta1 is the direction from the trolley marker to the joint marker, theta2 from the joint
marker to the payload marker, both from the image's vertical (down), positive towards +x as in
:mod:`plant` (deg). A marker not found in a frame (occluded, blurred, out of view) is *not*
invented: its position is NaN, the angles that need it are NaN, and the frame's ``lost``
column says which markers were missing (bit 1 trolley, 2 joint, 4 payload).

Arrays in, plain results out: :func:`marker_centres_px` finds the markers of one frame,
:func:`link_angles_deg` turns centres into angles, :func:`track_video` runs a whole file and
:func:`write_tracking_csv` writes the CSV ``plant identify`` reads (t_s, theta1_deg,
theta2_deg, then the flags and the pixel positions).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["MarkerLayout", "DEFAULT_LAYOUT", "Tracking", "TrackingFailed", "marker_image",
           "marker_centres_px", "link_angles_deg", "track_video", "write_tracking_csv",
           "read_tracking_csv", "stop_time_s", "LOST_TROLLEY", "LOST_JOINT", "LOST_PAYLOAD",
           "VIDEO_SUFFIXES", "MIN_TRACKED_FRACTION"]

#: The ``lost`` column's bits: which marker a frame did not show.
LOST_TROLLEY, LOST_JOINT, LOST_PAYLOAD = 1, 2, 4
#: File name endings read as video (anything else given to ``plant calibrate`` is a CSV).
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg")
#: Fewer frames than this fraction with both angles is a failed tracking (exit 3), not data.
MIN_TRACKED_FRACTION = 0.2
#: The trolley has stopped once its marker stays within :data:`STOP_DISTANCE_PX` of where it
#: rests at the end (the median of the last :data:`STOP_REST_S`), after a median filter over
#: :data:`STOP_MEDIAN_FRAMES` frames. A marker centre scatters about 0.07 px from frame to frame
#: (tests/plant/test_track_video.py); a shaped move creeps the last millimetre slowly, and its
#: swing there is still the move's, not the residual.
STOP_DISTANCE_PX = 0.25
STOP_REST_S = 1.0
STOP_MEDIAN_FRAMES = 5


class TrackingFailed(RuntimeError):
    """The video was read but does not show the markers well enough to measure (no marker of
    the layout found, or too few frames with all three): ``plant track`` exit 3."""


@dataclass(frozen=True)
class MarkerLayout:
    """Which ArUco dictionary and marker ids the crane wears.

    Example:
        >>> DEFAULT_LAYOUT.ids
        (0, 1, 2)
    """

    dictionary: str = "DICT_4X4_50"
    trolley_id: int = 0
    joint_id: int = 1
    payload_id: int = 2

    @property
    def ids(self) -> tuple[int, int, int]:
        """The marker ids in the order trolley, joint, payload."""
        return (self.trolley_id, self.joint_id, self.payload_id)

    def aruco_dictionary(self):
        """The ``cv2.aruco.Dictionary`` of :attr:`dictionary` (ValueError for an unknown name)."""
        import cv2
        code = getattr(cv2.aruco, self.dictionary, None)
        if not self.dictionary.startswith("DICT_") or not isinstance(code, int):
            raise ValueError(f"--dictionary: {self.dictionary!r} is not a cv2.aruco dictionary "
                             "(e.g. DICT_4X4_50)")
        return cv2.aruco.getPredefinedDictionary(code)


DEFAULT_LAYOUT = MarkerLayout()


def marker_image(marker_id: int, cells_px: int = 40, layout: MarkerLayout = DEFAULT_LAYOUT,
                 margin_cells: int = 1) -> np.ndarray:
    """The printable image of one marker (uint8, white margin of ``margin_cells`` cells).

    Print it at a known size (docs/measure.md: a 4x4 marker is 6 cells wide with its black
    border, so at 40 px a cell and 300 dpi the black square is 20.3 mm).

    Example:
        >>> marker_image(1, cells_px=10).shape
        (80, 80)
    """
    import cv2
    d = layout.aruco_dictionary()
    n_cells = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, int(marker_id), n_cells * int(cells_px))
    pad = int(margin_cells) * int(cells_px)
    return cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


def _detector(layout: MarkerLayout):
    import cv2
    params = cv2.aruco.DetectorParameters()
    # the angle of a 0.14 m link needs the centres to a fraction of a pixel: lines fitted to
    # each edge's contour (CONTOUR) first, then :func:`_refined` on the blurred frame. On a
    # noisy, compressed 5 px-a-cell marker that holds a centre to 0.07 px RMS; the detector's
    # own window refinement (SUBPIX) scattered 0.4 px, APRILTAG's was 25 times slower
    # (tests/plant/test_track_video.py measures the result).
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
    params.cornerRefinementMaxIterations = 50
    params.cornerRefinementMinAccuracy = 0.01
    return cv2.aruco.ArucoDetector(layout.aruco_dictionary(), params)


def _centre(corners: np.ndarray) -> np.ndarray:
    """The marker's centre: the intersection of its diagonals (exact under perspective)."""
    p0, p1, p2, p3 = (np.asarray(c, float) for c in corners.reshape(4, 2))
    d1, d2 = p2 - p0, p3 - p1
    den = d1[0] * d2[1] - d1[1] * d2[0]
    if abs(den) < 1e-9:
        return corners.reshape(4, 2).mean(axis=0)
    s = ((p1[0] - p0[0]) * d2[1] - (p1[1] - p0[1]) * d2[0]) / den
    return p0 + s * d1


#: The corner refinement after detection: a Gaussian blur of this sigma (px) and a search
#: window of this fraction of a marker cell, within [2, 8] px either side.
REFINE_BLUR_PX = 1.0
REFINE_WINDOW_CELLS = 0.7


def _refined(gray: np.ndarray, corners: np.ndarray, cells: int) -> np.ndarray:
    """The four outer corners of one detected marker to a fraction of a pixel: each is an
    L-corner of the black square against the white card, found by ``cv2.cornerSubPix`` on the
    slightly blurred frame (the gradients of a sharp, pixel-snapped edge hold no sub-pixel
    information; blurred, they do)."""
    import cv2
    c = np.asarray(corners, np.float32).reshape(4, 1, 2).copy()
    side = float(np.mean(np.linalg.norm(np.roll(c[:, 0], -1, axis=0) - c[:, 0], axis=1)))
    win = int(min(8, max(2, round(REFINE_WINDOW_CELLS * side / cells))))
    cv2.cornerSubPix(gray, c, (win, win), (-1, -1),
                     (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.001))
    return c.reshape(4, 2)


def marker_centres_px(gray: np.ndarray, layout: MarkerLayout = DEFAULT_LAYOUT, detector=None) -> np.ndarray:
    """Centres (u, v in pixels, v down) of the layout's three markers in one grey frame.

    Returns shape (3, 2) in the order trolley, joint, payload; a marker not found (or found
    twice: ambiguous) is a row of NaN.

    Example:
        >>> import numpy as np
        >>> frame = np.full((120, 160), 255, np.uint8)
        >>> frame[20:84, 40:104] = marker_image(1, cells_px=8)
        >>> marker_centres_px(frame)[1].round(1).tolist()
        [71.5, 51.5]
    """
    import cv2
    det = _detector(layout) if detector is None else detector
    g = np.asarray(gray)
    if g.ndim == 3:
        g = cv2.cvtColor(g, cv2.COLOR_BGR2GRAY)
    corners, ids, _ = det.detectMarkers(g)
    out = np.full((3, 2), np.nan)
    if ids is None:
        return out
    ids = ids.ravel().tolist()
    blurred = None
    cells = layout.aruco_dictionary().markerSize + 2
    for slot, want in enumerate(layout.ids):
        hits = [k for k, i in enumerate(ids) if i == want]
        if len(hits) == 1:
            if blurred is None:
                blurred = cv2.GaussianBlur(g, (0, 0), REFINE_BLUR_PX)
            out[slot] = _centre(_refined(blurred, corners[hits[0]], cells))
    return out


def link_angles_deg(top_px, bottom_px, mirror: bool = False) -> np.ndarray:
    """Angle from the image's vertical (down) of the line top -> bottom, deg, positive when
    ``bottom`` is to the right (+u; +x of the crane), negated with ``mirror``. NaN in, NaN out.

    Example:
        >>> link_angles_deg([[100.0, 50.0]], [[110.0, 50.0 + 10.0 * 3 ** 0.5]]).round(6).tolist()
        [30.0]
    """
    a = np.asarray(top_px, float)
    b = np.asarray(bottom_px, float)
    th = np.degrees(np.arctan2(b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]))
    return -th if mirror else th


@dataclass
class Tracking:
    """One tracked recording. Per frame: ``t_s`` (s, frame index / fps), ``centres_px``
    (n, 3, 2: trolley, joint, payload; NaN where not found), ``theta1_deg``, ``theta2_deg``
    (NaN where a marker they need is missing), ``lost`` (bit mask, :data:`LOST_TROLLEY` ...).
    ``fps`` the frame rate used (Hz), ``frame_size`` (width, height) in px."""

    t_s: np.ndarray
    centres_px: np.ndarray
    theta1_deg: np.ndarray
    theta2_deg: np.ndarray
    lost: np.ndarray
    fps: float
    frame_size: tuple[int, int] = (0, 0)
    source: str = ""
    preview: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        return int(self.t_s.size)

    @property
    def tracked_fraction(self) -> float:
        """The fraction of frames with both link angles."""
        ok = np.isfinite(self.theta1_deg) & np.isfinite(self.theta2_deg)
        return float(ok.mean()) if ok.size else 0.0

    def as_dict(self) -> dict:
        """Plain arrays: ``t``, ``theta1_deg``, ``theta2_deg``, ``lost``, ``trolley_u_px`` ...
        (the columns of :func:`write_tracking_csv`)."""
        d = {"t": self.t_s, "theta1_deg": self.theta1_deg, "theta2_deg": self.theta2_deg,
             "lost": self.lost}
        for k, name in enumerate(("trolley", "joint", "payload")):
            d[f"{name}_u_px"] = self.centres_px[:, k, 0]
            d[f"{name}_v_px"] = self.centres_px[:, k, 1]
        return d


def _angles_and_flags(centres: np.ndarray, mirror: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    miss = ~np.isfinite(centres).all(axis=2)              # (n, 3)
    lost = (miss[:, 0] * LOST_TROLLEY + miss[:, 1] * LOST_JOINT + miss[:, 2] * LOST_PAYLOAD).astype(int)
    th1 = link_angles_deg(centres[:, 0], centres[:, 1], mirror)
    th2 = link_angles_deg(centres[:, 1], centres[:, 2], mirror)
    return th1, th2, lost


def track_video(path: str | Path, layout: MarkerLayout = DEFAULT_LAYOUT, *, fps: float | None = None,
                mirror: bool = False, preview_dir: str | Path | None = None, preview_every: int = 30,
                preview_video: str | Path | None = None) -> Tracking:
    """Track the layout's three markers through a video file.

    Parameters
    ----------
    path : str or Path
        The video (anything OpenCV's FFmpeg reader opens: .mp4, .avi, .mov, ...).
    layout : MarkerLayout
        The marker dictionary and ids (default ``DICT_4X4_50``, ids 0, 1, 2).
    fps : float, optional
        Frame rate, Hz (default: the file's own; give a phone's nominal rate).
    mirror : bool
        The trolley runs right to left in the image (the angles are negated).
    preview_dir : str or Path, optional
        Write every ``preview_every``-th frame annotated (markers, links, angles, LOST) here as PNG.
    preview_every : int
        Frames between preview PNGs.
    preview_video : str or Path, optional
        Write the whole annotated video here (MJPG .avi).

    Returns
    -------
    Tracking
        Per frame: time (s, frame index / fps), marker centres (px), link angles (deg; NaN
        where a marker they need was not found) and the ``lost`` bit mask.

    Raises
    ------
    ValueError
        The file is missing or not a video OpenCV can read, or ``fps`` is out of range.
    TrackingFailed
        No marker of the layout found, or fewer than :data:`MIN_TRACKED_FRACTION` of the
        frames give both angles.

    Examples
    --------
    A rendered test video, docs/measure.md films a crane::

        tr = track_video("swing.mp4", preview_dir="preview")
        write_tracking_csv("swing.csv", tr)        # python -m plant identify swing.csv
    """
    import cv2
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"cannot read {p}: no such file")
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise ValueError(f"cannot read {p}: not a video OpenCV can open")
    try:
        file_fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        rate = file_fps if fps is None else float(fps)
        if not (math.isfinite(rate) and 1.0 <= rate <= 10000.0):
            raise ValueError(f"--fps: the frame rate must be in [1, 10000] Hz, got {rate:g}"
                             + (" (the file gives none: pass --fps)" if fps is None else ""))
        det = _detector(layout)
        centres: list[np.ndarray] = []
        size = (0, 0)
        writer = None
        pdir = Path(preview_dir) if preview_dir is not None else None
        if pdir is not None:
            pdir.mkdir(parents=True, exist_ok=True)
        written: list[str] = []
        from crane_shaper.progress import progress
        n_total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0) or None
        bar = progress(total=n_total, desc=f"tracking {p.name}", unit="frame")
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            bar.update(1)
            gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            size = (int(gray.shape[1]), int(gray.shape[0]))
            c = marker_centres_px(gray, layout, det)
            centres.append(c)
            k = len(centres) - 1
            want_png = pdir is not None and k % max(1, int(preview_every)) == 0
            if want_png or preview_video is not None:
                ann = annotate_frame(frame, c, k / rate, mirror)
                if want_png:
                    f = pdir / f"frame_{k:05d}.png"
                    cv2.imwrite(str(f), ann)
                    written.append(str(f))
                if preview_video is not None:
                    if writer is None:
                        writer = cv2.VideoWriter(str(preview_video), cv2.VideoWriter_fourcc(*"MJPG"),
                                                 rate, size)
                    writer.write(ann)
        bar.close()
        if writer is not None:
            writer.release()
            written.append(str(preview_video))
    finally:
        cap.release()
    if not centres:
        raise ValueError(f"cannot read {p}: no frame could be decoded")
    arr = np.array(centres)
    th1, th2, lost = _angles_and_flags(arr, mirror)
    tr = Tracking(np.arange(arr.shape[0]) / rate, arr, th1, th2, lost, rate, size, str(p), written)
    if not np.isfinite(arr).any():
        raise TrackingFailed(f"{p}: no marker of {layout.dictionary} ids {list(layout.ids)} found in "
                             f"{arr.shape[0]} frames (docs/measure.md: print and fix the markers)")
    if tr.tracked_fraction < MIN_TRACKED_FRACTION:
        raise TrackingFailed(f"{p}: both angles in only {100 * tr.tracked_fraction:.1f} % of "
                             f"{arr.shape[0]} frames (at least {100 * MIN_TRACKED_FRACTION:.0f} % needed): "
                             "light, focus, blur or markers out of view")
    return tr


def annotate_frame(frame: np.ndarray, centres_px: np.ndarray, t_s: float, mirror: bool = False) -> np.ndarray:
    """A BGR copy of ``frame`` with the found markers circled, the two links drawn, the angles
    and the time written, and LOST naming the markers not found."""
    import cv2
    img = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame.copy()
    colours = ((255, 128, 0), (0, 200, 0), (0, 0, 255))
    pts = [None if not np.isfinite(c).all() else (int(round(c[0])), int(round(c[1]))) for c in centres_px]
    for a, b in ((0, 1), (1, 2)):
        if pts[a] and pts[b]:
            cv2.line(img, pts[a], pts[b], (0, 220, 255), 2)
    for p_, col in zip(pts, colours):
        if p_:
            cv2.circle(img, p_, 6, col, 2)
    th1, th2, lost = _angles_and_flags(np.asarray(centres_px, float)[None], mirror)
    txt = f"t {t_s:6.3f} s  th1 {th1[0]:+6.2f}  th2 {th2[0]:+6.2f} deg"
    cv2.putText(img, txt, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, txt, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    if lost[0]:
        names = [n for n, bit in (("trolley", LOST_TROLLEY), ("joint", LOST_JOINT), ("payload", LOST_PAYLOAD))
                 if lost[0] & bit]
        cv2.putText(img, "LOST " + ",".join(names), (8, 42), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 2,
                    cv2.LINE_AA)
    return img


CSV_COLUMNS = ("t_s", "theta1_deg", "theta2_deg", "lost", "trolley_u_px", "trolley_v_px",
               "joint_u_px", "joint_v_px", "payload_u_px", "payload_v_px")


def write_tracking_csv(path, tracking: Tracking) -> None:
    """The tracking as CSV to ``path`` (a file name, or an open text stream): a header of
    :data:`CSV_COLUMNS`, one row per frame, ``nan`` where a marker was not found.
    ``plant identify`` reads it (t_s, theta1_deg, theta2_deg)."""
    d = tracking.as_dict()
    cols = [d["t"], d["theta1_deg"], d["theta2_deg"], d["lost"]] + [d[k] for k in CSV_COLUMNS[4:]]
    import contextlib
    with (contextlib.nullcontext(path) if hasattr(path, "write")
          else open(path, "w", newline="", encoding="utf-8")) as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for row in zip(*cols):
            w.writerow([f"{row[0]:.6f}", f"{row[1]:.5f}", f"{row[2]:.5f}", str(int(row[3]))]
                       + [f"{v:.3f}" for v in row[4:]])


def read_tracking_csv(path: str | Path) -> dict:
    """Columns of a CSV with a header row, by name, as float arrays (``nan`` kept: a lost
    frame stays lost). Raises ValueError naming the file and the row on bad data.

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "a.csv")
        >>> _ = open(f, "w").write("t_s,theta1_deg\\n0,1.5\\n0.1,nan\\n")
        >>> read_tracking_csv(f)["theta1_deg"].tolist()
        [1.5, nan]
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {p}: {getattr(exc, 'strerror', None) or exc}") from None
    if not rows:
        raise ValueError(f"{p}: empty CSV (needs a header row and data)")
    names = [h.strip().lower() for h in rows[0]]
    try:
        [float(h) for h in names]
        raise ValueError(f"{p}: the first row must be a header naming the columns (t_s, ...)")
    except ValueError as exc:
        if str(exc).startswith(str(p)):
            raise
    data = []
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != len(names):
            raise ValueError(f"{p}: row {n} has {len(row)} columns, the header {len(names)}")
        try:
            data.append([float(v) for v in row])
        except ValueError:
            raise ValueError(f"{p}: row {n} is not numeric: {row!r}") from None
    if not data:
        raise ValueError(f"{p}: no data rows")
    arr = np.array(data, float)
    return {name: arr[:, k] for k, name in enumerate(names)}


def stop_time_s(t_s: Sequence[float], trolley_u_px: Sequence[float]) -> float | None:
    """When the trolley stopped for good (s): the first sample after the last one whose
    (median-filtered) marker position is farther than :data:`STOP_DISTANCE_PX` from where the
    trolley rests at the end. None when it never moved that far (a free swing), when it still
    moves in the last :data:`STOP_REST_S`, or its marker was seen in fewer than 8 frames.

    Example:
        >>> t = np.arange(300) / 60.0; u = np.clip(t, 1.0, 2.0) * 100.0
        >>> stop_time_s(t, u)
        2.0
    """
    from scipy.ndimage import median_filter
    t = np.asarray(t_s, float)
    u = np.asarray(trolley_u_px, float)
    ok = np.isfinite(u)
    if ok.sum() < 8:
        return None
    tt, uu = t[ok], median_filter(u[ok], size=STOP_MEDIAN_FRAMES, mode="nearest")
    rest = tt >= tt[-1] - STOP_REST_S
    final = float(np.median(uu[rest]))
    if np.max(np.abs(uu[rest] - final)) > 4 * STOP_DISTANCE_PX:
        return None                         # still moving at the end of the recording
    away = np.flatnonzero(np.abs(uu - final) > STOP_DISTANCE_PX)
    if away.size == 0:
        return None
    k = int(away[-1]) + 1
    return float(tt[min(k, tt.size - 1)])
