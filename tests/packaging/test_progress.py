"""Progress bars (crane_shaper.progress): on a terminal's stderr only, never in stdout/JSON."""
from __future__ import annotations

import fcntl
import json
import os
import pty
import struct
import subprocess
import sys
import termios
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _read_all(fd: int) -> bytes:
    chunks = []
    while True:
        try:
            b = os.read(fd, 65536)
        except OSError:
            break
        if not b:
            break
        chunks.append(b)
    return b"".join(chunks)


def test_plant_bands_shows_a_bar_on_a_tty_stderr_and_keeps_json_clean():
    master, slave = pty.openpty()
    # a terminal 100 columns wide (a fresh pty is 0 x 0, where a bar has no room at all)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    env = dict(os.environ)
    p = subprocess.run([sys.executable, "-m", "plant", "bands", "--preset", "fmi", "--json"], cwd=REPO,
                       stdout=subprocess.PIPE, stderr=slave, env=env, timeout=300)
    os.close(slave)
    err = _read_all(master).decode(errors="replace")
    os.close(master)
    assert p.returncode == 0
    doc = json.loads(p.stdout)                       # stdout is exactly one JSON document
    assert len(doc["bands"]) == 2 and all(b["low_hz"] < b["high_hz"] for b in doc["bands"])
    assert "amplitude bands of fmi" in err and "mode" in err
    # numba's compiled kernels are cached in the user cache directory, not the source tree
    from crane_shaper import paths
    assert any((paths.cache_dir() / "numba").rglob("*.nbi"))


def test_no_bar_when_stderr_is_not_a_terminal(capsys):
    from crane_shaper.progress import progress

    with progress(total=2, desc="invisible work") as bar:
        bar.update(2)
    assert list(progress(range(3), desc="invisible items")) == [0, 1, 2]
    out, err = capsys.readouterr()
    assert out == "" and err == ""
