"""Bad input to plant track / residual / calibrate / identify: one line naming the problem and
the documented exit code (docs/cli.md), never a traceback (issue 18)."""
import subprocess
import sys

import cv2
import numpy as np
import pytest

from plant import cli


def _blank_video(path, frames=10):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120), isColor=False)
    for k in range(frames):
        w.write(np.full((120, 160), 90 + k, np.uint8))
    w.release()
    return path


def _one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.fixture
def angles_csv(tmp_path):
    t = np.arange(600) / 60.0
    f = tmp_path / "ok.csv"
    f.write_text("t_s,theta1_deg,theta2_deg\n" + "".join(
        f"{a:.5f},{np.sin(6.9 * a):.5f},{np.sin(17.7 * a):.5f}\n" for a in t))
    return f


@pytest.mark.parametrize("command", ["track", "calibrate"])
def test_missing_video_is_bad_input(tmp_path, capsys, command):
    argv = [command, str(tmp_path / "none.mp4")] + (["-o", str(tmp_path / "o")] if command == "calibrate" else [])
    assert cli.main(argv) == cli.EXIT_BAD_INPUT
    assert "no such file" in _one_error_line(capsys)


def test_unreadable_video_is_bad_input(tmp_path, capsys):
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\x00garbage" * 100)
    assert cli.main(["track", str(junk)]) == cli.EXIT_BAD_INPUT
    assert "cannot read" in _one_error_line(capsys)


@pytest.mark.parametrize("command", ["track", "calibrate", "residual"])
def test_a_video_without_markers_exits_3(tmp_path, capsys, command):
    v = _blank_video(tmp_path / "blank.avi")
    argv = {"track": ["track", str(v)], "calibrate": ["calibrate", str(v), "-o", str(tmp_path / "o")],
            "residual": ["residual", str(v), str(v)]}[command]
    assert cli.main(argv) == cli.EXIT_NOT_TRACKED
    assert "no marker" in _one_error_line(capsys)


def test_bad_csvs_are_bad_input(tmp_path, capsys, angles_csv):
    cases = {"nohead.csv": ("0,1,2\n0.1,1,2\n", "header"),
             "text.csv": ("t_s,theta1_deg\n0,1\n0.1,abc\n", "not numeric"),
             "nosignal.csv": ("t_s,foo\n" + "".join(f"{k / 60},{k}\n" for k in range(100)), "no signal column"),
             "short.csv": ("t_s,theta1_deg\n" + "".join(f"{k / 60},{k % 3}\n" for k in range(10)), "samples"),
             "notime.csv": ("theta1_deg\n1\n2\n", "time column")}
    for name, (text, why) in cases.items():
        f = tmp_path / name
        f.write_text(text)
        assert cli.main(["calibrate", str(f), "-o", str(tmp_path / "o")]) == cli.EXIT_BAD_INPUT, name
        assert why in _one_error_line(capsys), name
    assert cli.main(["calibrate", str(angles_csv), "-o", str(tmp_path / "o"), "--signal", "ax_mps2"]) == 2
    assert "--signal" in _one_error_line(capsys)
    assert cli.main(["residual", str(angles_csv), str(angles_csv)]) == cli.EXIT_BAD_INPUT
    assert "--stop-s" in _one_error_line(capsys)
    assert cli.main(["track", str(angles_csv), "--ids", "1,1,2"]) == cli.EXIT_BAD_INPUT
    assert "--ids" in _one_error_line(capsys)


def test_residual_of_csvs_with_given_stops(tmp_path, capsys, angles_csv):
    small = tmp_path / "small.csv"
    t = np.arange(600) / 60.0
    small.write_text("t_s,theta1_deg,theta2_deg\n" + "".join(
        f"{a:.5f},{0.03 * np.sin(6.9 * a):.5f},{0.04 * np.sin(17.7 * a):.5f}\n" for a in t))
    assert cli.main(["residual", str(angles_csv), str(small), "--stop-s", "1,1", "--lowpass-hz", "0"]) == 0
    out = capsys.readouterr().out
    assert "3.00 %" in out and "4.00 %" in out


def test_a_failed_flash_exits_4_and_keeps_the_design(tmp_path, capsys, angles_csv):
    out = tmp_path / "cal"
    code = cli.main(["calibrate", str(angles_csv), "--preset", "fmi", "-o", str(out),
                     "--port", str(tmp_path / "no-such-port")])
    assert code == cli.EXIT_FLASH_FAILED
    line = _one_error_line(capsys)
    assert "design_and_flash exit 4" in line and "port" in line
    assert (out / "design.json").is_file()


def test_no_traceback_from_the_command_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "plant", "track", str(tmp_path / "none.mp4")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.startswith("error: ")


def test_a_turned_camera_does_not_change_the_residual(tmp_path, capsys):
    """The same two swings seen by a camera turned by 1.5 deg: about each swing's centre the
    residual % is the level camera's; from the image's vertical (--no-level) the 1.5 deg is
    counted as swing."""
    t = np.arange(900) / 60.0
    def write(name, a1, a2, tilt):
        f = tmp_path / name
        f.write_text("t_s,theta1_deg,theta2_deg\n" + "".join(
            f"{x:.5f},{tilt + a1 * np.sin(6.9 * x) + 0.1 * a1 * np.sin(17.7 * x):.5f},"
            f"{tilt + a2 * np.sin(6.9 * x) - 0.2 * a2 * np.sin(17.7 * x):.5f}\n" for x in t))
        return str(f)
    runs = {}
    for tilt in (0.0, 1.5):
        u, s = write(f"u{tilt}.csv", 15.0, 23.0, tilt), write(f"s{tilt}.csv", 0.6, 1.0, tilt)
        for extra in ([], ["--no-level"]):
            assert cli.main(["residual", u, s, "--stop-s", "1,1", "--json"] + extra) == 0
            runs[(tilt, bool(extra))] = __import__("json").loads(capsys.readouterr().out)
    level0, level15 = runs[(0.0, False)], runs[(1.5, False)]
    np.testing.assert_allclose(level15["residual_pct"], level0["residual_pct"], atol=0.02)
    np.testing.assert_allclose(level15["centre_deg"]["shaped"], [1.5, 1.5], atol=0.01)
    np.testing.assert_allclose(runs[(0.0, True)]["residual_pct"], level0["residual_pct"], atol=0.02)
    assert min(runs[(1.5, True)]["residual_pct"]) > level0["residual_pct"][1] + 3.0
