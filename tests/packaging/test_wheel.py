"""``pip install .`` then every command works outside the repository: the wheel in a fresh venv.

Offline and without touching the checkout: the project's files (``git ls-files``) are copied to a
temporary directory, the wheel is built there (``pip wheel --no-build-isolation --no-deps``), a
new venv gets the dependencies through a ``.pth`` line naming ``.venv``'s site-packages (a path a
.pth adds is not scanned for .pth files, so the editable install's finder stays out), and the
wheel is installed ``--no-deps``. Then, from an empty directory, with the user cache in a
temporary directory: every console script's ``--help`` and ``--version``, and one real command
each - the HIL and ``crane-flash --port emulated`` build the native firmware from the sources
the wheel carries, into that cache.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ("crane-shapers", "crane-plant", "crane-flash", "crane-hil", "crane-e2e", "crane-link",
           "crane-joystick", "crane-pair", "crane-flash-firmware", "crane-dashboard")

pytestmark = pytest.mark.slow


def _project_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [f for f in out.split("\0") if f and (ROOT / f).is_file()]


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """(venv python, environment, run directory, wheel path) of the installed wheel."""
    if shutil.which("git") is None:
        pytest.skip("git is needed to list the project's files")
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    for rel in _project_files():
        dest = src / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dest)
    dist = base / "dist"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-build-isolation", "--no-deps",
                        "--no-index", "-q", "-w", str(dist), str(src)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    (wheel,) = dist.glob("crane_shaper-*.whl")

    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    vsite = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                capture_output=True, text=True, check=True).stdout.strip())
    deps = [p for p in site.getsitepackages() if Path(p).is_dir()]
    (vsite / "crane-shaper-deps.pth").write_text("\n".join(deps) + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
                        "--no-index", "-q", str(wheel)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr

    env = {k: v for k, v in os.environ.items()
           if k not in ("CRANE_FW_LIB", "CRANE_WIRE_JSON", "PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["CRANE_SHAPER_CACHE"] = str(base / "cache")
    env["MPLBACKEND"] = "Agg"
    run_dir = base / "elsewhere"
    run_dir.mkdir()
    return py, env, run_dir, wheel


def _run(cmd, env, cwd, timeout=600):
    return subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_wheel_carries_the_spec_and_no_cache(wheel_env):
    _, _, _, wheel = wheel_env
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "crane_shaper/_src/firmware/spec/wire.json" in names
    assert "crane_shaper/_src/CMakePresets.json" in names
    assert "plant/presets/fmi.toml" in names and "hil/scenarios/paper-trapezoid.toml" in names
    # the only designs in the wheel are the committed references
    committed = {f"hil/designs/{p.name}" for p in (ROOT / "hil" / "designs").glob("*.json")}
    assert {n for n in names if n.startswith("hil/designs/")} == committed
    spec = json.loads(zipfile.ZipFile(wheel).read("crane_shaper/_src/firmware/spec/wire.json"))
    assert spec == json.loads((ROOT / "firmware" / "spec" / "wire.json").read_text())


def test_imports_come_from_the_venv(wheel_env):
    py, env, cwd, _ = wheel_env
    code = ("import host, hil, shapers, plant, crane_shaper.paths as p, host.wire as w; "
            "print(host.__file__); print(w.SPEC_PATH); print(p.repo_root()); print(p.build_dir('native'))")
    r = _run([str(py), "-c", code], env, cwd)
    assert r.returncode == 0, r.stderr
    host_file, spec_path, repo, build = r.stdout.splitlines()
    venv = py.parent.parent
    assert Path(host_file).is_relative_to(venv) and not Path(host_file).is_relative_to(ROOT)
    assert Path(spec_path).is_relative_to(venv) and Path(spec_path).is_file()
    assert repo == "None"
    assert Path(build).is_relative_to(env["CRANE_SHAPER_CACHE"])


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_and_version(wheel_env, script):
    py, env, cwd, _ = wheel_env
    r = _run([script, "--help"], env, cwd)
    assert r.returncode == 0 and r.stdout.startswith(f"usage: {script}"), r.stdout + r.stderr
    r = _run([script, "--version"], env, cwd)
    from crane_shaper import __version__
    assert r.returncode == 0 and r.stdout.strip() == f"{script} (crane-shaper) {__version__}", r.stdout


def test_python_m_forms_work_too(wheel_env):
    py, env, cwd, _ = wheel_env
    for mod in ("shapers", "hil", "host.design_and_flash"):  # the console scripts cover all
        r = _run([str(py), "-m", mod, "--version"], env, cwd)
        assert r.returncode == 0 and "(crane-shaper)" in r.stdout, (mod, r.stderr)


def test_shapers_and_plant_real_commands(wheel_env):
    py, env, cwd, _ = wheel_env
    r = _run(["crane-shapers", "design", "zv", "--freq", "1.17", "--json"], env, cwd)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    # ZV: two impulses of 1/2, half a damped period apart
    times = doc.get("times_s") or doc["shaper"]["times_s"]
    assert times[1] - times[0] == pytest.approx(0.5 / 1.17, rel=1e-9)
    r = _run(["crane-plant", "modes", "--preset", "fmi", "--json"], env, cwd)
    assert r.returncode == 0, r.stderr
    modes = json.loads(r.stdout)
    # the preset shipped in the wheel is the Table 1 crane: its modes are the paper's 1.10 / 2.82 Hz
    assert modes["crane"] == "fmi"
    assert modes["frequencies_hz"] == pytest.approx([1.10, 2.82], abs=0.01)


def test_flash_emulated_and_hil_build_the_firmware_from_the_wheel(wheel_env):
    py, env, cwd, _ = wheel_env
    r = _run(["crane-flash", "--port", "emulated", "--emulator", "native", "--modes", "1.17,3.75",
              "--insensitivity", "0.4"], env, cwd)
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.search(r"active", r.stdout + r.stderr)
    cache = Path(env["CRANE_SHAPER_CACHE"])
    assert list(cache.rglob("crane_fw_native")), "the native board was not built in the cache"
    r = _run(["crane-hil", "run", "paper-trapezoid", "--json", "-o", str(cwd / "out")], env, cwd)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    doc = json.loads(r.stdout)
    assert doc["passed"] is True and doc["scenario"] == "paper-trapezoid"
    assert list(cache.rglob("libcrane_fw.so"))
    assert not list(cache.glob("designs/*")), "the shipped reference design should have been used"


def test_link_e2e_and_joystick_real_commands(wheel_env):
    py, env, cwd, _ = wheel_env
    r = _run(["crane-link", "--duration", "0.2"], env, cwd)
    assert r.returncode == 0, r.stderr
    r = _run(["crane-e2e", "--port", str(cwd / "no-such-tty"), "-o", str(cwd / "report")], env, cwd)
    assert r.returncode == 4 and "Traceback" not in r.stderr, r.stderr
    r = _run(["crane-joystick", "--port", str(cwd / "no-such-tty"), "--profile", "trapezoid",
              "--dest64", "0013A20040A1B202"], env, cwd)
    assert r.returncode == 3 and "Traceback" not in r.stderr, r.stderr
    r = _run(["crane-pair", "--port", str(cwd / "no-such-tty"), "--get"], env, cwd)
    assert r.returncode == 3 and "no such port" in r.stderr and "Traceback" not in r.stderr, r.stderr
