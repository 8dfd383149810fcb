"""scripts/test-under-load.sh: runs a command N times beside busy processes, counts the passes,
and never leaves a busy process behind (docs/testing.md, "The suite under load")."""
from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "test-under-load.sh"


def _run(args: list[str], tmp_path: Path, procs: str = "1") -> subprocess.CompletedProcess:
    env = dict(os.environ, LOAD_PROCS=procs, LOAD_LOG_DIR=str(tmp_path / "logs"))
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True, env=env,
                          timeout=120)


def _busy_children(pid: int) -> list[int]:
    """Busy processes started by the script of process id ``pid`` (their argv names it)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                argv = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"busy" in argv and str(pid).encode() in argv:
                out.append(int(entry.name))
    return out


def test_counts_passing_and_failing_runs(tmp_path):
    ok = _run(["2", "--", "true"], tmp_path)
    assert ok.returncode == 0
    assert "2 of 2 runs passed" in ok.stdout
    assert ok.stdout.count(": pass in ") == 2 and "load average" in ok.stdout
    bad = _run(["3", "--", "sh", "-c", "exit 7"], tmp_path)
    assert bad.returncode == 1
    assert bad.stdout.count("FAIL (exit 7)") == 3 and "0 of 3 runs passed" in bad.stdout
    assert (tmp_path / "logs" / "run-3.log").is_file()


@pytest.mark.parametrize("args, procs", [(["0"], "1"), (["x"], "1"), (["2", "--"], "1"),
                                         (["2", "junk"], "1"), (["1", "--", "true"], "two")])
def test_bad_arguments_exit_2(tmp_path, args, procs):
    r = _run(args, tmp_path, procs)
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.strip().count("\n") == 0 and r.stderr.strip()


def test_busy_processes_end_even_when_the_script_is_killed(tmp_path):
    env = dict(os.environ, LOAD_PROCS="2", LOAD_LOG_DIR=str(tmp_path / "logs"))
    proc = subprocess.Popen(["bash", str(SCRIPT), "1", "--", "sleep", "60"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 30
    while len(_busy_children(proc.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(_busy_children(proc.pid)) == 2
    proc.kill()  # SIGKILL: no trap runs
    proc.wait()
    deadline = time.monotonic() + 60
    while _busy_children(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    try:
        assert _busy_children(proc.pid) == []
    finally:
        try:
            os.killpg(proc.pid, 9)  # the `sleep` the script ran
        except OSError:
            pass
