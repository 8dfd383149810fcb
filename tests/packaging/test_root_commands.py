"""The commands people type, exactly as the README gives them, from the repository root.

``cmake --build build-native && ctest`` runs the native tests (the committed top-level
``CTestTestfile.cmake``), fails when a test fails, and refuses to run nothing; after set-up and
``. .venv/bin/activate``, ``python`` is the project's and ``python -m host.design_and_flash
--port /dev/ttyACM0`` runs (here, without a board: the documented "no such port" exit, no
traceback).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CTEST_FILE = ROOT / "CTestTestfile.cmake"

needs_ctest = pytest.mark.skipif(shutil.which("ctest") is None, reason="ctest (cmake) not installed")


def _tree(root: Path, test_command: str | None) -> None:
    """A fake repository root: the committed CTestTestfile.cmake and (optionally) a native
    build tree whose only test runs ``test_command``."""
    shutil.copy2(CTEST_FILE, root / "CTestTestfile.cmake")
    if test_command is None:
        return
    tests = root / "build-native" / "firmware" / "tests"
    tests.mkdir(parents=True)
    (root / "build-native" / "CTestTestfile.cmake").write_text('subdirs("firmware")\n')
    (root / "build-native" / "firmware" / "CTestTestfile.cmake").write_text('subdirs("tests")\n')
    (tests / "CTestTestfile.cmake").write_text(f'add_test(probe "{test_command}")\n')


@needs_ctest
def test_ctest_in_root_runs_the_native_tests():
    r = subprocess.run("cmake --build build-native -j2 && ctest", shell=True, cwd=ROOT,
                       capture_output=True, text=True, timeout=900)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    m = re.search(r"100% tests passed, 0 tests failed out of (\d+)", out)
    assert m, out[-3000:]
    names = set(re.findall(r"Test +#\d+: (\S+)", out))
    # the cmocka suites of firmware/tests/CMakeLists.txt, and the executable's --help
    assert {"fw_core", "fw_store", "fw_protocol", "fw_native_help"} <= names, names
    assert int(m.group(1)) == len(names)


@needs_ctest
@pytest.mark.parametrize("command, ok", [(shutil.which("true") or "/bin/true", True),
                                         (shutil.which("false") or "/bin/false", False)])
def test_ctest_in_root_fails_when_a_test_fails(tmp_path, command, ok):
    _tree(tmp_path, command)
    r = subprocess.run(["ctest"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert (r.returncode == 0) == ok, r.stdout + r.stderr
    assert "out of 1" in r.stdout


@needs_ctest
def test_ctest_in_root_without_a_native_build_is_an_error(tmp_path):
    _tree(tmp_path, None)
    r = subprocess.run(["ctest"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert "cmake --preset native" in r.stdout + r.stderr


@pytest.mark.skipif(not (ROOT / ".venv" / "bin" / "activate").is_file(), reason="no .venv (run scripts/setup.sh)")
@pytest.mark.skipif(Path("/dev/ttyACM0").exists(), reason="a board is attached: not flashing it from a test")
def test_design_and_flash_as_written_after_activate():
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME")}
    script = (". .venv/bin/activate && python -c 'import sys; print(sys.prefix)' && "
              "python -m host.design_and_flash --port /dev/ttyACM0")
    r = subprocess.run(["bash", "-c", script], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=300)
    prefix = r.stdout.splitlines()[0]
    assert Path(prefix).resolve() == (ROOT / ".venv").resolve()
    from host.design_and_flash import ExitCode
    assert r.returncode == ExitCode.NO_SUCH_PORT, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "/dev/ttyACM0" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
