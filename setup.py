"""Build step of the wheel that pyproject.toml cannot express: the firmware sources ride along.

The wheel carries a copy of the firmware sources (``CMakeLists.txt``, ``CMakePresets.json``,
``cmake/``, ``firmware/`` with ``firmware/spec/wire.json``) as ``crane_shaper/_src/``, made here
at build time, so that an installed package reads the one wire spec and can build the native
library and the emulated boards (see ``crane_shaper/paths.py``). The repository keeps the only
copy that is edited: ``firmware/spec/wire.json``. An editable install copies nothing (the
package then finds the checkout itself).
"""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
FIRMWARE_FILES = ("CMakeLists.txt", "CMakePresets.json")
FIRMWARE_DIRS = ("cmake", "firmware")


class BuildPyWithFirmware(build_py):
    """build_py, then copy the firmware sources into ``<build_lib>/crane_shaper/_src``."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        dest = Path(self.build_lib) / "crane_shaper" / "_src"
        if dest.exists():
            shutil.rmtree(dest)
        dest.mkdir(parents=True)
        for name in FIRMWARE_FILES:
            shutil.copy2(ROOT / name, dest / name)
        for name in FIRMWARE_DIRS:
            shutil.copytree(ROOT / name, dest / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": BuildPyWithFirmware})
