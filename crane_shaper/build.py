"""Build the firmware with CMake on first use, or say in one line which tool is missing.

Every tool that needs a firmware binary (the HIL's ``libcrane_fw.so``, the emulated boards'
``crane_fw_native`` and ``crane_fw_mps2.elf``, the LPC1768 image the ISR timing reads) calls
:func:`ensure_built`: it checks the tools the preset needs, configures the build tree
(:func:`crane_shaper.paths.build_dir`) with the repository's CMake preset if it has no
``CMakeCache.txt`` yet, and runs ``cmake --build`` for the targets (a no-op when current).
Builds of one tree are serialized with a lock file inside it.

A missing tool raises :class:`ToolUnavailable`, whose message is one line ending in the fix
(``... is not installed: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi``); a build
that fails for another reason raises :class:`BuildFailed` with the last lines of CMake's
output. Both are :class:`BuildError`, a ``RuntimeError``; the command lines turn them into
their documented "tool unavailable" exit code.

Example::

    >>> from crane_shaper.build import ensure_built
    >>> (ensure_built("native", ["crane_fw"]) / "CMakeCache.txt").is_file()
    True
"""
from __future__ import annotations

import fcntl
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Sequence

from crane_shaper import paths

__all__ = ["BuildError", "ToolUnavailable", "BuildFailed", "TOOLS", "require_tool", "ensure_built"]


class BuildError(RuntimeError):
    """The firmware could not be built (the message says why and what to do)."""


class ToolUnavailable(BuildError):
    """A program or library the command needs is not installed; the message is one line
    naming it and the command that installs it."""


class BuildFailed(BuildError):
    """CMake ran but failed; the message holds the command and the end of its output."""


#: tool -> the one-line fix (Debian package names; ``scripts/setup.sh`` installs them all).
TOOLS: dict[str, str] = {
    "cmake": "apt-get install cmake",
    "make": "apt-get install make",
    "cc": "apt-get install gcc",
    "arm-none-eabi-gcc": "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi",
    "qemu-system-arm": "apt-get install qemu-system-arm",
    "cmocka": "apt-get install libcmocka-dev",
}

#: preset -> the programs its build runs besides cmake and make
_PRESET_TOOLS: dict[str, tuple[str, ...]] = {
    "native": ("cc",),
    "lpc1768": ("arm-none-eabi-gcc",),
    "mps2-an385": ("arm-none-eabi-gcc",),
}


def _fix(tool: str) -> str:
    where = " (or run scripts/setup.sh)" if paths.repo_root() is not None else ""
    return f"{TOOLS[tool]}{where}"


def require_tool(tool: str, purpose: str) -> str:
    """The path of program ``tool``; raise :class:`ToolUnavailable` if it is not on PATH.

    Parameters
    ----------
    tool : str
        A key of :data:`TOOLS` (``cc`` is satisfied by ``cc`` or ``gcc``).
    purpose : str
        What it is needed for, for the message (``"to build the native firmware"``).

    Returns
    -------
    str
        The program's absolute path.

    Example: ``require_tool("cmake", "to build the firmware")`` -> ``'/usr/bin/cmake'``.
    """
    names = ("cc", "gcc") if tool == "cc" else (tool,)
    for name in names:
        found = shutil.which(name)
        if found:
            return found
    label = "a C compiler (cc)" if tool == "cc" else tool
    raise ToolUnavailable(f"{label} is not installed, needed {purpose}: {_fix(tool)}")


def _run(cmd: list[str], cwd: Path, preset: str) -> None:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode == 0:
        return
    text = (proc.stdout + proc.stderr).strip()
    if "CMOCKA" in text and "NOTFOUND" in text:
        raise ToolUnavailable(f"cmocka is not installed, needed to build the {preset} firmware's "
                              f"C tests: {_fix('cmocka')}")
    tail = "\n".join(text.splitlines()[-20:])
    raise BuildFailed(f"building the {preset} firmware failed ({' '.join(cmd)}):\n{tail}")


def ensure_built(preset: str, targets: Sequence[str] = (), *, sizes: dict[str, int] | None = None) -> Path:
    """Bring the firmware build tree of ``preset`` up to date for ``targets``; return the tree.

    Parameters
    ----------
    preset : str
        ``native``, ``lpc1768`` or ``mps2-an385`` (a configure preset of ``CMakePresets.json``).
    targets : sequence of str
        CMake targets to build (empty: all).
    sizes : dict, optional
        Build sizes other than wire.json's, as CMake cache names without ``CRANE_`` and their
        values (``{"RING_TICKS": 4096}``): a tree of its own beside the preset's
        (``build-native-ring_ticks4096``), without the C tests.

    Returns
    -------
    pathlib.Path
        The build tree (:func:`crane_shaper.paths.build_dir`).

    Raises
    ------
    ToolUnavailable
        cmake, make, the preset's compiler (or, for a checkout's native tree, cmocka) is missing.
    BuildFailed
        CMake failed for another reason.

    Example: ``ensure_built("lpc1768")`` -> ``PosixPath('.../build-lpc1768')``.
    """
    if preset not in _PRESET_TOOLS:
        raise ValueError(f"preset must be one of {sorted(_PRESET_TOOLS)}, not {preset!r}")
    purpose = f"to build the {preset} firmware"
    cmake = require_tool("cmake", purpose)
    require_tool("make", purpose)
    for tool in _PRESET_TOOLS[preset]:
        require_tool(tool, purpose)
    try:
        src = paths.source_root()
    except FileNotFoundError as exc:
        raise BuildFailed(str(exc)) from None
    tree = paths.build_dir(preset)
    extra = [f"-DCRANE_{k}={int(v)}" for k, v in sorted((sizes or {}).items())]
    if sizes:
        tree = tree.with_name(tree.name + "-" + "-".join(f"{k.lower()}{int(v)}" for k, v in sorted(sizes.items())))
    tree.mkdir(parents=True, exist_ok=True)
    with open(tree / ".crane-build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (tree / "CMakeCache.txt").is_file():
            cmd = [cmake, "--preset", preset, "-B", str(tree), f"-DPython3_EXECUTABLE={sys.executable}", *extra]
            if paths.repo_root() is None or sizes:
                cmd.append("-DCRANE_NATIVE_TESTS=OFF")   # an installed package (or a variant) builds no C tests
            _run(cmd, src, preset)
        _run([cmake, "--build", str(tree), "-j2"] + (["--target", *targets] if targets else []),
             src, preset)
    return tree
