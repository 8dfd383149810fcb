"""Regenerate the figures of docs/measure.md and print the numbers it quotes.

    .venv/bin/python tools/make_measure_figures.py      # figures into docs/figures/measure_*.png

It films the Table 1 crane with the test renderer (tests/plant/video_render.py: the unshaped
paper trapezoid at 60 fps; the board's gated unshaped and shaped moves), runs
``plant calibrate`` on the first (no board: the design is the same as the flashed one),
``plant residual`` on the other two, and copies the plots. Everything printed is computed here.
"""
from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "plant"))

from video_render import render_board_move, render_unshaped, shaped_table, unshaped_table  # noqa: E402

from plant import cli, preset  # noqa: E402
from plant.track import marker_image, track_video  # noqa: E402

FIG = ROOT / "docs" / "figures"
from test_calibrate import SHAPED_DURATION_S  # noqa: E402  (the done-when test's, so the doc quotes it)


def main() -> int:
    import cv2
    crane = preset("fmi")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rendered = render_unshaped(tmp / "unshaped.mp4", crane, 60.0)
        tr = track_video(rendered.path)
        for k in range(2):
            th = (tr.theta1_deg, tr.theta2_deg)[k]
            ok = np.isfinite(th)
            e = th[ok] - rendered.theta_deg[ok, k]
            print(f"theta{k + 1}: tracked in {ok.sum()} of {ok.size} frames, error RMS {np.sqrt(np.mean(e ** 2)):.3f} deg,"
                  f" max {np.abs(e).max():.3f} deg")
        out = tmp / "cal"
        code = cli.main(["calibrate", str(rendered.path), "--preset", "fmi", "-o", str(out)])
        assert code == 0
        rep = json.loads((out / "modes.json").read_text())
        print("modes", rep["frequencies_hz"], "sigma", rep["frequencies_std_hz"])
        frames = sorted((out / "preview").glob("frame_*.png"))
        # a frame of the free swing, with the markers found
        pick = frames[min(len(frames) - 1, 12)]
        # as JPEG: the sensor noise makes a PNG of it 350 kB
        cv2.imwrite(str(FIG / "measure_preview.jpg"), cv2.imread(str(pick)), [cv2.IMWRITE_JPEG_QUALITY, 80])
        for name in ("spectrum", "sensitivity", "residual_prediction"):
            shutil.copy(out / f"{name}.png", FIG / f"measure_{name}.png")
        shaped, _ = render_board_move(tmp / "shaped.mp4", shaped_table(out / "design.json"), crane,
                                      SHAPED_DURATION_S, seed=2)
        gated, _ = render_board_move(tmp / "gated.mp4", unshaped_table(), crane, SHAPED_DURATION_S, seed=3)
        code = cli.main(["residual", str(gated.path), str(shaped.path), "--plot", str(FIG / "measure_fig23.png")])
        assert code == 0
        # the printable sheet: the three markers with their ids
        tiles = []
        for i, name in enumerate(("trolley", "joint", "payload")):
            m = marker_image(i, cells_px=20)
            m = cv2.copyMakeBorder(m, 0, 30, 10, 10, cv2.BORDER_CONSTANT, value=255)
            cv2.putText(m, f"id {i}: {name}", (12, m.shape[0] - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, 0, 1,
                        cv2.LINE_AA)
            tiles.append(m)
        cv2.imwrite(str(FIG / "measure_markers.png"), np.hstack(tiles))
    for f in sorted(FIG.glob("measure_*.*")):
        print(f"{f.relative_to(ROOT)}: {f.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
