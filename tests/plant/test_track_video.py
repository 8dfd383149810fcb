"""plant.track on rendered videos (tests/plant/video_render.py): the Table 1 crane's unshaped
paper trapezoid filmed at 60 and 30 fps with motion blur, uneven light, noise, MPEG-4
compression and a hand over a marker in a few frames. The tracker sees only the file; the
truth is the multibody simulation the video was drawn from (issue 18)."""
import numpy as np
import pytest

from plant import linear_modes
from plant.identify import identify_modes
from plant.track import LOST_JOINT, LOST_PAYLOAD, LOST_TROLLEY, stop_time_s, track_video

#: Issue 18's bounds: angle error RMS, and the mode frequencies from the tracked angles.
ANGLE_RMS_MAX_DEG = 0.3
MODE_ERROR_MAX = 0.005


@pytest.fixture(scope="module", params=["unshaped_video_60", "unshaped_video_30"])
def tracked(request):
    rendered = request.getfixturevalue(request.param)
    return rendered, track_video(rendered.path)


def test_the_frames_and_their_times_are_the_videos(tracked):
    rendered, tr = tracked
    assert tr.fps == pytest.approx(rendered.fps)
    assert tr.n_frames == rendered.t_s.size
    np.testing.assert_allclose(tr.t_s, rendered.t_s, atol=1e-9)


def test_angle_error_is_within_issue_18s_bound(tracked):
    rendered, tr = tracked
    for k, th in enumerate((tr.theta1_deg, tr.theta2_deg)):
        ok = np.isfinite(th)
        err = th[ok] - rendered.theta_deg[ok, k]
        rms = float(np.sqrt(np.mean(err ** 2)))
        assert rms <= ANGLE_RMS_MAX_DEG, (k, rms)
        # most of the swing is measured: every frame where the markers are in view and not
        # covered, but for a few blurred ones during the move
        visible = rendered.in_view.all(axis=1) & ~rendered.occluded.any(axis=1)
        assert ok.sum() >= 0.95 * visible.sum()


def test_covered_and_out_of_view_markers_are_flagged_not_invented(tracked):
    rendered, tr = tracked
    bits = (LOST_TROLLEY, LOST_JOINT, LOST_PAYLOAD)
    w, h = tr.frame_size
    for slot, bit in enumerate(bits):
        u, v = rendered.centres_px[:, slot, 0], rendered.centres_px[:, slot, 1]
        outside = (u < 0) | (u > w - 1) | (v < 0) | (v > h - 1)
        gone = rendered.occluded[:, slot] | outside
        assert outside.any()
        assert np.all(tr.lost[gone] & bit), slot
        assert np.all(np.isnan(tr.centres_px[gone, slot]))
    # the hand over the payload hides theta2 only; over the joint, both angles
    cover2 = rendered.occluded[:, 2]
    assert cover2.any() and np.all(np.isnan(tr.theta2_deg[cover2]))
    assert np.all(np.isfinite(tr.theta1_deg[cover2]))
    cover1 = rendered.occluded[:, 1]
    assert cover1.any() and np.all(np.isnan(tr.theta1_deg[cover1])) and np.all(np.isnan(tr.theta2_deg[cover1]))
    # the first frames show no crane at all: the trolley enters the view during the move
    assert tr.lost[0] == LOST_TROLLEY | LOST_JOINT | LOST_PAYLOAD


def test_marker_centres_match_the_drawn_ones_to_a_fraction_of_a_pixel(tracked):
    rendered, tr = tracked
    err = tr.centres_px - rendered.centres_px
    ok = np.isfinite(err).all(axis=2)
    for slot in range(3):
        e = err[ok[:, slot], slot]
        assert np.sqrt(np.mean(np.sum(e ** 2, axis=1))) < 0.3, slot


def test_the_trolley_stop_is_found_from_its_marker(tracked, fmi):
    from plant import PAPER_TRAPEZOID
    rendered, tr = tracked
    stop = stop_time_s(tr.t_s, tr.centres_px[:, 0, 0])
    assert stop == pytest.approx(PAPER_TRAPEZOID.end_time_s, abs=0.12)


def test_modes_from_the_tracked_angles_are_the_simulations(tracked, fmi):
    """Within 0.5 % of the linearised model's eigenvalue frequencies (the swing of 15 to 24 deg
    lowers mode 1 by 0.4 %: the bound holds with the model's own nonlinearity in it) and within
    0.05 % of the same identification run on the true angles (what tracking adds)."""
    rendered, tr = tracked
    stop = stop_time_s(tr.t_s, tr.centres_px[:, 0, 0])
    f_lin = linear_modes(fmi).frequencies_hz
    for k, th in enumerate((tr.theta1_deg, tr.theta2_deg)):
        got = [m.freq_hz for m in identify_modes(tr.t_s, th, start_s=stop)]
        truth = [m.freq_hz for m in identify_modes(rendered.t_s, rendered.theta_deg[:, k], start_s=stop)]
        np.testing.assert_allclose(got, f_lin, rtol=MODE_ERROR_MAX)
        np.testing.assert_allclose(got, truth, rtol=5e-4)
