"""Synthetic video of the crane for the tracking tests: what a camera would see of the three
printed ArUco markers while the multibody simulation's known angles play out.

The scene is the plane of motion seen by a level camera perpendicular to it (a pinhole at a
distance: a uniform scale, ``px_per_m``). On a grey wall: the rail, the trolley, the two links
as dark bars, and the three marker cards (marker plus white margin) of ``plant.track``'s layout,
each fixed as docs/measure.md says (trolley card on pin A, not turning; joint card on pin B
turning with link 1; payload card on link 2's lower end turning with link 2). Then what a
cheap camera adds: motion blur (``n_sub`` sub-frames averaged over the exposure), uneven light
(a left-to-right gradient and a vignette), sensor noise, lossy compression (MPEG-4 part 2), and
a few frames where a hand (a dark blob) covers a marker.

This is test tooling, not the product: ``plant.track`` never sees the truth, only the file.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
from scipy.interpolate import CubicSpline

from plant.track import DEFAULT_LAYOUT, MarkerLayout, marker_image

#: Printed marker: the black square (6 cells of a 4x4 dictionary) and its card (8 cells).
MARKER_SIDE_M = 0.036
CARD_CELLS = 8


@dataclass(frozen=True)
class Camera:
    """The view: ``width_px`` x ``height_px``; world point (x, y) (m, y up) -> pixel
    u = (x - x_left_m) * px_per_m, v = (y_top_m - y) * px_per_m."""

    width_px: int = 640
    height_px: int = 360
    x_left_m: float = 1.05
    y_top_m: float = 0.06
    px_per_m: float = 800.0

    def to_px(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        return (np.asarray(x_m) - self.x_left_m) * self.px_per_m, (self.y_top_m - np.asarray(y_m)) * self.px_per_m


@dataclass(frozen=True)
class Imperfections:
    """What the camera adds. ``exposure_s`` the shutter (motion blur over it), ``noise_grey``
    the sensor noise's standard deviation (grey levels), ``light_gradient`` the brightness
    ratio from the frame's left to right edge, ``vignette`` the darkening at the corners,
    ``occluded`` (frame index, marker slot 0..2) a hand over that marker, ``codec`` the
    FourCC of the file."""

    exposure_s: float = 1 / 250
    n_sub: int = 5
    noise_grey: float = 4.0
    light_gradient: float = 0.55
    vignette: float = 0.3
    occluded: tuple[tuple[int, int], ...] = ()
    codec: str = "mp4v"


@dataclass
class Rendered:
    """The file written and the truth at each frame's mid-exposure: ``t_s``, ``theta_deg``
    (n, 2), ``centres_px`` (n, 3, 2) where each marker's centre really was, ``in_view`` (n, 3)
    whether its whole card was inside the frame, ``occluded`` (n, 3)."""

    path: Path
    fps: float
    t_s: np.ndarray
    theta_deg: np.ndarray
    centres_px: np.ndarray
    in_view: np.ndarray
    occluded: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), bool))


def _card(marker_id: int, card_px: float, layout: MarkerLayout) -> np.ndarray:
    """The card (marker and white margin) resized to ``card_px`` pixels (area filter), float."""
    src = marker_image(marker_id, cells_px=32, layout=layout, margin_cells=1).astype(np.float32)
    n = max(8, int(round(card_px)))
    return cv2.resize(src, (n, n), interpolation=cv2.INTER_AREA)


def _paste(canvas: np.ndarray, tile: np.ndarray, centre_uv: tuple[float, float], angle_rad: float) -> None:
    """Composite ``tile`` into ``canvas`` with its centre at ``centre_uv`` (px, sub-pixel),
    turned by ``angle_rad`` (the link's angle: counter-clockwise in the world, so clockwise
    in the image with v down ... the same visual sense as the link)."""
    n = tile.shape[0]
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    half = 0.5 * (n - 1)
    r = int(np.ceil(0.75 * n)) + 2
    u0, v0 = int(np.floor(centre_uv[0])) - r, int(np.floor(centre_uv[1])) - r
    h, w = canvas.shape
    if u0 >= w or v0 >= h or u0 + 2 * r <= 0 or v0 + 2 * r <= 0:
        return
    # tile pixel (a, b) -> roi pixel: rotate about the tile centre, then translate
    cu, cv_ = centre_uv[0] - u0, centre_uv[1] - v0
    m = np.array([[c, -s, cu - (c * half - s * half)],
                  [s, c, cv_ - (s * half + c * half)]], np.float32)
    size = (2 * r, 2 * r)
    warped = cv2.warpAffine(tile, m, size, flags=cv2.INTER_LINEAR, borderValue=0.0)
    mask = cv2.warpAffine(np.ones_like(tile), m, size, flags=cv2.INTER_LINEAR, borderValue=0.0)
    a0, b0 = max(0, u0), max(0, v0)
    a1, b1 = min(w, u0 + 2 * r), min(h, v0 + 2 * r)
    sub = canvas[b0:b1, a0:a1]
    ws = warped[b0 - v0:b1 - v0, a0 - u0:a1 - u0]
    ms = mask[b0 - v0:b1 - v0, a0 - u0:a1 - u0]
    sub *= 1.0 - ms
    sub += ws


def render_video(path: str | Path, t_s: Sequence[float], x_m: Sequence[float], theta_deg: np.ndarray,
                 link1_m: float, link2_m: float, *, fps: float = 60.0, duration_s: float | None = None,
                 camera: Camera = Camera(), imp: Imperfections = Imperfections(),
                 layout: MarkerLayout = DEFAULT_LAYOUT, seed: int = 0) -> Rendered:
    """Render a simulated run (``t_s``, trolley ``x_m``, ``theta_deg`` (n, 2), sampled finely)
    as a video at ``fps`` from t_s[0] for ``duration_s`` (default: to the last sample).

    The markers sit on pin A (trolley), pin B (``link1_m`` below A) and link 2's lower end
    (``link2_m`` below B). Returns the truth at each frame (:class:`Rendered`)."""
    t = np.asarray(t_s, float)
    th = np.radians(np.asarray(theta_deg, float))
    sx, s1, s2 = CubicSpline(t, np.asarray(x_m, float)), CubicSpline(t, th[:, 0]), CubicSpline(t, th[:, 1])
    dur = float(t[-1] - t[0]) if duration_s is None else float(duration_s)
    n_frames = int(np.floor(dur * fps + 1e-9))
    rng = np.random.default_rng(seed)
    W, H = camera.width_px, camera.height_px
    card_px = MARKER_SIDE_M * CARD_CELLS / 6 * camera.px_per_m
    cards = [_card(i, card_px, layout) for i in layout.ids]
    # the wall, lit unevenly: a gradient from the left edge to the right and a vignette
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
    light = imp.light_gradient + (1.0 - imp.light_gradient) * uu / (W - 1)
    rr = ((uu - W / 2) / (W / 2)) ** 2 + ((vv - H / 2) / (H / 2)) ** 2
    light = (light * (1.0 - imp.vignette * rr / 2)).astype(np.float32)
    wall = np.full((H, W), 150.0, np.float32)
    wall += rng.normal(0, 6, (H, W)).astype(np.float32)       # a textured wall
    wall = cv2.GaussianBlur(wall, (0, 0), 1.5)
    rail_v = float(camera.to_px(0.0, 0.035)[1])
    cv2.line(wall, (0, int(rail_v)), (W, int(rail_v)), 60.0, 6)
    occ = {(int(f), int(m)) for f, m in imp.occluded}
    fourcc = cv2.VideoWriter_fourcc(*imp.codec)
    out = Path(path)
    writer = cv2.VideoWriter(str(out), fourcc, fps, (W, H), isColor=False)
    if not writer.isOpened():
        raise RuntimeError(f"cannot open a {imp.codec} writer for {out}")
    t_mid = t[0] + np.arange(n_frames) / fps
    truth_c = np.zeros((n_frames, 3, 2))
    in_view = np.zeros((n_frames, 3), bool)
    occluded = np.zeros((n_frames, 3), bool)
    sub_dt = (np.arange(imp.n_sub) - (imp.n_sub - 1) / 2) * (imp.exposure_s / max(1, imp.n_sub))

    def points(tt):
        x, a1, a2 = sx(tt), s1(tt), s2(tt)
        A = np.array([x, 0.0])
        B = A + link1_m * np.array([np.sin(a1), -np.cos(a1)])
        P = B + link2_m * np.array([np.sin(a2), -np.cos(a2)])
        return (A, B, P), (0.0, float(a1), float(a2))

    cv2.setRNGSeed(int(seed))
    noise = np.empty((H, W), np.float32)
    acc = np.empty((H, W), np.float32)
    for k in range(n_frames):
        acc.fill(0.0)
        for d in sub_dt:
            tt = float(np.clip(t_mid[k] + d, t[0], t[-1]))
            pts, angs = points(tt)
            img = wall.copy()
            uvs = [camera.to_px(*p) for p in pts]
            # trolley body, links as dark bars (under the cards)
            ua, va = uvs[0]
            cv2.rectangle(img, (int(ua - 45), int(va - 35)), (int(ua + 45), int(va + 22)), 95.0, -1)
            for (p, q) in ((uvs[0], uvs[1]), (uvs[1], uvs[2])):
                cv2.line(img, (int(round(p[0] * 16)), int(round(p[1] * 16))),
                         (int(round(q[0] * 16)), int(round(q[1] * 16))), 45.0, 9, cv2.LINE_AA, 4)
            for slot, (uv, ang) in enumerate(zip(uvs, angs)):
                # world angle a (towards +x from down) turns the card clockwise on screen by -a
                _paste(img, cards[slot], (float(uv[0]), float(uv[1])), -ang)
            cv2.add(acc, img, dst=acc)
        acc *= 1.0 / len(sub_dt)
        pts, _ = points(float(t_mid[k]))
        for slot, p in enumerate(pts):
            u, v = camera.to_px(*p)
            truth_c[k, slot] = (u, v)
            half = 0.75 * card_px
            in_view[k, slot] = half <= u <= W - 1 - half and half <= v <= H - 1 - half
            if (k, slot) in occ:
                occluded[k, slot] = True
                cv2.ellipse(acc, (int(u), int(v)), (int(card_px), int(0.8 * card_px)), 30, 0, 360, 70.0, -1)
        cv2.randn(noise, 0.0, float(imp.noise_grey))
        frame = cv2.add(cv2.multiply(acc, light), noise)
        np.clip(frame, 0.0, 255.0, out=frame)
        writer.write(frame.astype(np.uint8))
    writer.release()
    truth_th = np.degrees(np.stack([s1(t_mid), s2(t_mid)], axis=1))
    return Rendered(out, fps, t_mid - t[0], truth_th, truth_c, in_view, occluded)


def simulate_move(crane, profile, duration_s: float, rate_hz: float = 240.0) -> dict:
    """The multibody crane's run of ``profile`` from rest, sampled at ``rate_hz``: t, x, theta (n, 2)."""
    from plant import MultibodyCrane
    r = MultibodyCrane(crane).simulate_profile(profile, duration_s, 1.0 / rate_hz)
    return {"t": r["t"], "x": r["x"], "theta": np.stack([r["theta1_deg"], r["theta2_deg"]], axis=1)}


#: The synthetic recordings of the tests: the camera and its faults, and the frames a hand
#: covers (frame, marker slot 0 trolley / 1 joint / 2 payload), all in the free swing.
TEST_OCCLUSIONS = ((300, 2), (301, 2), (302, 2), (420, 1), (421, 1))
TEST_IMPERFECTIONS = Imperfections(n_sub=3, occluded=TEST_OCCLUSIONS)
#: How long each test video runs, s: the trapezoid (2.75 s) and the free swing after it.
UNSHAPED_DURATION_S = 10.0


def _test_imperfections(fps: float) -> Imperfections:
    occ = tuple((int(round(f * fps / 60.0)), m) for f, m in TEST_OCCLUSIONS)
    return Imperfections(n_sub=TEST_IMPERFECTIONS.n_sub, occluded=occ)


def render_unshaped(path: str | Path, crane, fps: float, seed: int = 0) -> Rendered:
    """The Table 1 crane's unshaped paper trapezoid (the multibody model driven by the
    trapezoid itself, from t = 0), filmed at ``fps``: the recording calibrate starts from."""
    from plant import PAPER_TRAPEZOID
    sim = simulate_move(crane, PAPER_TRAPEZOID, UNSHAPED_DURATION_S)
    return render_video(path, sim["t"], sim["x"], sim["theta"], crane.link1.length_m, crane.link2.length_m,
                        fps=fps, imp=_test_imperfections(fps), seed=seed)


def render_board_move(path: str | Path, design, crane, duration_s: float, fps: float = 60.0,
                      seed: int = 0) -> tuple[Rendered, dict]:
    """The paper's trapezoid through the board running ``design`` (:func:`board_move`),
    filmed at ``fps``; returns the video's truth and the move."""
    move = board_move(design, crane, duration_s)
    r = render_video(path, move["t"], move["x"], move["theta"], crane.link1.length_m, crane.link2.length_m,
                     fps=fps, imp=_test_imperfections(fps), seed=seed)
    return r, move


def unshaped_table():
    """The one-tap table (the firmware passes the joystick through) with the qualify time
    ``host.design_and_flash`` gives every table by default: the unshaped reference of a
    shaped move is the same board with the same gate (docs/hil.md)."""
    from hil.design import unshaped_design
    from host.design import DEFAULT_QUALIFY_MS, default_limits
    tick_us = default_limits(None).tick_us
    return unshaped_design().with_table(qualify_ticks=int(round(DEFAULT_QUALIFY_MS * 1000 / tick_us)))


def shaped_table(shaper_json: str | Path):
    """The table ``host.design_and_flash --shaper shaper_json`` makes for the default board."""
    from host.design import default_limits, design_from_shaper
    from shapers import Shaper
    shaper = Shaper.from_json(Path(shaper_json).read_text(encoding="utf-8"))
    return design_from_shaper(shaper, default_limits(None))


def board_move(design, crane, duration_s: float) -> dict:
    """The paper's trapezoid as joystick samples through the firmware (the native build of the
    C core, ``hil.e2e_run.replay_native``) running ``design``'s table (a ``host.design.Design``),
    and the multibody crane driven by the board's output per 5 ms tick. Returns t, x,
    theta (n, 2) per tick from rest at t = 0, the board's ``command_q15`` and the design dict."""
    from hil.e2e_run import crane_response, operator_profile, replay_native
    from host.design import design_dict
    joy = operator_profile(crane.full_speed_mps)
    n = int(round(duration_s / (design.tick_us / 1e6)))
    joy = np.concatenate([joy, np.zeros(max(0, n - joy.size), np.int16)])
    cmd = replay_native(design.encode(1), joy)
    resp = crane_response(crane, cmd, crane.full_speed_mps)
    t = np.concatenate([[0.0], resp["t_s"]])
    x = np.concatenate([[0.0], resp["x_m"]])
    th = np.vstack([[0.0, 0.0], resp["theta_deg"]])
    return {"t": t, "x": x, "theta": th, "design": design_dict(design), "command_q15": cmd}
