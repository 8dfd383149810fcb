"""plant.track's pieces on single frames and plain arrays (issue 18)."""
import numpy as np
import pytest

from plant.track import (DEFAULT_LAYOUT, MarkerLayout, TrackingFailed, link_angles_deg, marker_centres_px,
                         marker_image, read_tracking_csv, stop_time_s, track_video)


def _frame_with(markers, size=(240, 320)):
    """A white frame with cards pasted at sub-pixel centres, turned (the renderer's paste)."""
    from video_render import _paste
    canvas = np.full(size, 200.0, np.float32)
    for marker_id, (u, v), angle in markers:
        card = marker_image(marker_id, cells_px=6).astype(np.float32)
        _paste(canvas, card, (u, v), angle)
    return np.clip(canvas, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("angle", [0.0, 0.3, -0.5])
def test_centre_of_a_turned_marker_at_a_sub_pixel_place(angle):
    frame = _frame_with([(0, (80.3, 70.6), 0.0), (1, (150.7, 140.2), angle), (2, (230.45, 120.85), -angle)])
    c = marker_centres_px(frame)
    np.testing.assert_allclose(c, [[80.3, 70.6], [150.7, 140.2], [230.45, 120.85]], atol=0.05)


def test_a_missing_or_doubled_marker_is_nan():
    frame = _frame_with([(0, (60.0, 60.0), 0.0), (2, (150.0, 60.0), 0.0), (2, (240.0, 160.0), 0.0)])
    c = marker_centres_px(frame)
    assert np.isfinite(c[0]).all()
    assert np.isnan(c[1]).all()           # joint not in the frame
    assert np.isnan(c[2]).all()           # the payload's id twice: ambiguous, not guessed


def test_other_ids_are_not_taken_for_the_layout():
    frame = _frame_with([(5, (60.0, 60.0), 0.0), (6, (150.0, 60.0), 0.0), (7, (240.0, 160.0), 0.0)])
    assert np.isnan(marker_centres_px(frame)).all()
    assert np.isfinite(marker_centres_px(frame, MarkerLayout(trolley_id=5, joint_id=6, payload_id=7))).all()


def test_link_angle_signs_follow_the_plant():
    top = np.array([[100.0, 100.0]] * 3)
    bottom = np.array([[100.0, 200.0], [150.0, 150.0], [50.0, 150.0]])
    np.testing.assert_allclose(link_angles_deg(top, bottom), [0.0, 45.0, -45.0])
    np.testing.assert_allclose(link_angles_deg(top, bottom, mirror=True), [0.0, -45.0, 45.0])
    assert np.isnan(link_angles_deg([[np.nan, 1.0]], [[1.0, 2.0]])).all()


def test_stop_of_a_trolley_that_never_moves_is_none():
    t = np.arange(200) / 60.0
    rng = np.random.default_rng(0)
    assert stop_time_s(t, 300.0 + rng.normal(0, 0.1, t.size)) is None
    assert stop_time_s(t, np.full(t.size, np.nan)) is None


def test_stop_is_found_through_noise_and_lost_frames():
    t = np.arange(600) / 60.0
    rng = np.random.default_rng(1)
    u = 100.0 + 400.0 * np.clip((t - 1.0) / 2.0, 0.0, 1.0) + rng.normal(0, 0.1, t.size)
    u[200:230] = np.nan
    assert stop_time_s(t, u) == pytest.approx(3.0, abs=0.05)


def test_a_missing_file_and_a_non_video_are_value_errors(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        track_video(tmp_path / "none.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all" * 10)
    with pytest.raises(ValueError, match="cannot read"):
        track_video(junk)


def test_a_video_without_markers_fails_tracking(tmp_path):
    import cv2
    path = tmp_path / "blank.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120), isColor=False)
    for k in range(10):
        w.write(np.full((120, 160), 100 + k, np.uint8))
    w.release()
    with pytest.raises(TrackingFailed, match="no marker"):
        track_video(path)


def test_an_unknown_dictionary_is_refused():
    with pytest.raises(ValueError, match="dictionary"):
        MarkerLayout("DICT_NOPE").aruco_dictionary()
    assert DEFAULT_LAYOUT.ids == (0, 1, 2)


def test_tracking_csv_reader_errors(tmp_path):
    f = tmp_path / "a.csv"
    f.write_text("t_s,theta1_deg\n0,1\n0.1,x\n")
    with pytest.raises(ValueError, match="row 3 is not numeric"):
        read_tracking_csv(f)
    f.write_text("0,1\n0.1,2\n")
    with pytest.raises(ValueError, match="header"):
        read_tracking_csv(f)
    f.write_text("t_s,theta1_deg\n0,1,3\n")
    with pytest.raises(ValueError, match="columns"):
        read_tracking_csv(f)
    with pytest.raises(ValueError, match="cannot read"):
        read_tracking_csv(tmp_path / "none.csv")


def test_track_cli_writes_the_csv_the_preview_and_a_summary(tmp_path, capsys, fmi):
    """A 2 s free swing at 30 fps, rendered; the CLI's CSV is what plant.track gives, the
    preview frames and video exist, the summary counts the lost frames."""
    import cv2
    import json
    from plant import cli
    from plant.profiles import Profile
    from plant import MultibodyCrane
    from video_render import Imperfections, render_video
    sim = MultibodyCrane(fmi)
    sim.reset(8.0, -6.0, x_m=1.4)
    r = sim.simulate_profile(Profile(np.array([0.0]), np.array([0.0]), np.array([0.0])), 2.0, 1 / 240)
    th = np.stack([r["theta1_deg"], r["theta2_deg"]], axis=1)
    rendered = render_video(tmp_path / "swing.mp4", r["t"], r["x"], th, fmi.link1.length_m, fmi.link2.length_m,
                            fps=30.0, imp=Imperfections(n_sub=2, occluded=((10, 2),)))
    csv_path, prev, pvid = tmp_path / "t.csv", tmp_path / "prev", tmp_path / "prev.avi"
    assert cli.main(["track", str(rendered.path), "-o", str(csv_path), "--preview", str(prev),
                     "--preview-every", "20", "--preview-video", str(pvid), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 60 and summary["lost_frames"] == {"trolley": 0, "joint": 0, "payload": 1}
    assert summary["stop_s"] is None                       # a free swing: the trolley never moved
    cols = read_tracking_csv(csv_path)
    tr = track_video(rendered.path)
    np.testing.assert_allclose(cols["theta2_deg"], tr.theta2_deg, atol=1e-5)   # 5 decimals in the CSV
    assert np.isnan(cols["theta2_deg"][10]) and cols["lost"][10] == 4
    assert sorted(p.name for p in prev.glob("*.png")) == ["frame_00000.png", "frame_00020.png", "frame_00040.png"]
    cap = cv2.VideoCapture(str(pvid))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 60
    cap.release()
