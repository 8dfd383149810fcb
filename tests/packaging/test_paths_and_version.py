"""Where things are written, and ``--version`` on every CLI."""
from __future__ import annotations

import dataclasses
import importlib
import io
import json
import sys
import tomllib
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from crane_shaper import paths

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT_VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
CLI_MAINS = {"shapers": "shapers.cli", "plant": "plant.cli", "hil": "hil.cli",
             "hil.e2e_run": "hil.e2e_run", "host.design_and_flash": "host.design_and_flash",
             "host.link_emulator": "host.link_emulator", "host.joystick": "host.joystick",
             "host.pair": "host.pair", "host.flash_firmware": "host.flash_firmware",
             "host.dashboard": "host.dashboard.cli"}


def test_checkout_layout():
    assert paths.repo_root() == ROOT
    assert paths.source_root() == ROOT
    assert paths.wire_spec_path() == ROOT / "firmware" / "spec" / "wire.json"
    assert paths.build_dir("native") == ROOT / "build-native"
    from host import wire
    assert wire.SPEC_PATH == ROOT / "firmware" / "spec" / "wire.json"


def test_cache_dir_env_and_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("CRANE_SHAPER_CACHE", str(tmp_path / "c"))
    assert paths.cache_dir() == tmp_path / "c"
    monkeypatch.delenv("CRANE_SHAPER_CACHE")
    if sys.platform.startswith("linux"):
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
        assert paths.cache_dir() == tmp_path / "xdg" / "crane-shaper"


def test_hil_design_cache_is_in_the_user_cache(monkeypatch, tmp_path):
    from hil import design as hd
    from hil.closed_loop import nominal_crane
    from hil.scenarios import load_scenario

    monkeypatch.setenv("CRANE_SHAPER_CACHE", str(tmp_path))
    committed = sorted(p.name for p in hd.DESIGN_DIR.iterdir())
    sc = load_scenario("paper-trapezoid")
    crane = nominal_crane(sc)
    ref = hd.load_saved_design(crane, sc.shaper)
    assert ref is not None                                   # the committed reference
    spec = dataclasses.replace(sc.shaper, vtol=sc.shaper.vtol * 0.99)
    assert hd.load_saved_design(crane, spec) is None         # another spec: nothing stored
    p = hd.save_design(ref, crane, spec)
    assert p.parent == tmp_path / "designs"
    assert sorted(p.name for p in hd.DESIGN_DIR.iterdir()) == committed
    again = hd.load_saved_design(crane, spec)
    assert again is not None and list(again.quantized.gains_q) == list(ref.quantized.gains_q)
    p.write_text("{ damaged")                                 # a damaged entry is ignored
    assert hd.load_saved_design(crane, spec) is None
    p.write_text(json.dumps({"key": "another crane"}))
    assert hd.load_saved_design(crane, spec) is None


@pytest.mark.parametrize("cli", sorted(CLI_MAINS))
def test_version_on_every_cli(cli):
    mod = importlib.import_module(CLI_MAINS[cli])
    buf = io.StringIO()
    with redirect_stdout(buf), pytest.raises(SystemExit) as exc:
        mod.main(["--version"])
    assert exc.value.code == 0
    assert buf.getvalue().strip() == f"python -m {cli} (crane-shaper) {PYPROJECT_VERSION}"


def test_console_scripts_are_the_documented_ones():
    """pyproject's [project.scripts] is exactly docs/cli.md's table: each script runs its
    command's main()."""
    import re
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    doc = (ROOT / "docs" / "cli.md").read_text()
    rows = dict(re.findall(r"^\| `python -m (\S+)` \| `(crane-[a-z0-9-]+)` \|", doc, re.M))
    assert set(rows) == set(CLI_MAINS)
    assert {script: f"{CLI_MAINS[cmd]}:main" for cmd, script in rows.items()} == scripts


def test_installed_build_dir_follows_the_sources(monkeypatch, tmp_path):
    """Installed (no checkout), the build tree is in the cache, named by version and a hash
    of the wheel's sources: changed sources never reuse a stale build."""
    src = tmp_path / "src"
    (src / "firmware" / "spec").mkdir(parents=True)
    (src / "CMakeLists.txt").write_text("project(x)\n")
    (src / "firmware" / "spec" / "wire.json").write_text("{}\n")
    monkeypatch.setattr(paths, "repo_root", lambda: None)
    monkeypatch.setattr(paths, "PACKAGED_SOURCES", src)
    monkeypatch.setenv("CRANE_SHAPER_CACHE", str(tmp_path / "cache"))
    paths._sources_digest.cache_clear()
    try:
        assert paths.source_root() == src
        assert paths.wire_spec_path() == src / "firmware" / "spec" / "wire.json"
        first = paths.build_dir("native")
        from crane_shaper import __version__
        assert first.name == "build-native" and first.parent.parent == tmp_path / "cache"
        assert first.parent.name.startswith(f"firmware-{__version__}-")
        (src / "firmware" / "spec" / "wire.json").write_text('{"changed": 1}\n')
        paths._sources_digest.cache_clear()
        assert paths.build_dir("native") != first
    finally:
        paths._sources_digest.cache_clear()
