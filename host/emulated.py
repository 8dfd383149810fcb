"""Start an emulated board and hand back its serial ports.

``--port emulated`` in :mod:`host.design_and_flash` (and the tests) use this to
run the firmware without hardware:

* ``qemu`` (default): the mps2-an385 firmware ELF under
  ``qemu-system-arm -M mps2-an385``, UART0 (protocol) and UART1 (radio) on ptys;
* ``native``: engineer C's ``crane_fw_native`` executable, which prints
  ``protocol: /dev/pts/N`` and ``radio: /dev/pts/M``.

The firmware is built first when needed, by :func:`crane_shaper.build.ensure_built`
(the CMake presets of the repository, ``cmake --preset P``, ``cmake --build build-P -j2``;
from an installed package in the user cache directory); a missing tool (cmake, a compiler,
QEMU) is an :class:`EmulatorError` whose message ends in the command that installs it.

Example::

    with start_emulated("native") as board:
        print(board.port)          # '/dev/pts/7'
"""
from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from crane_shaper import build as fwbuild
from crane_shaper import paths


#: emulator name -> (CMake preset, its build directory in a checkout; crane_shaper.paths.build_dir
#: gives the one actually used, checkout or installed)
EMULATORS: dict[str, tuple[str, str]] = {
    "qemu": ("mps2-an385", "build-mps2-an385"),
    "native": ("native", "build-native"),
}

NATIVE_EXE_NAME = "crane_fw_native"
QEMU_ELF_NAME = "crane_fw_mps2.elf"
_NATIVE_PORT_RE = re.compile(r"^(protocol|radio):\s*(\S+)\s*$")
_QEMU_PORT_RE = re.compile(r"char device redirected to (\S+) \(label (\w+)\)")


class EmulatorError(RuntimeError):
    """The emulated board could not be built or started (the message says why)."""


@dataclass
class EmulatedBoard:
    """A running emulated board.

    ``port`` is the protocol serial port (a pty path), ``radio_port`` the radio
    UART's pty. ``close()`` (or leaving the ``with`` block) kills the process
    this module started, and only that one.
    """

    kind: str
    port: str
    radio_port: str | None
    process: subprocess.Popen
    command: list[str] = field(default_factory=list)
    output: deque = field(default_factory=lambda: deque(maxlen=200))

    def start_draining(self, stream_name: str) -> None:
        """Keep reading the emulator's console in a thread (a full pipe would stall it)."""
        stream = getattr(self.process, stream_name)

        def drain() -> None:
            for line in iter(stream.readline, b""):
                self.output.append(line.decode(errors="replace").rstrip())

        threading.Thread(target=drain, name=f"{self.kind}-console", daemon=True).start()

    def alive(self) -> bool:
        """True while the emulator process runs."""
        return self.process.poll() is None

    def close(self) -> None:
        """Stop the emulator process (SIGTERM, then SIGKILL after 2 s)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=2.0)

    def __enter__(self) -> "EmulatedBoard":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _run_build(preset: str, target: str | None) -> None:
    try:
        fwbuild.ensure_built(preset, [target] if target else [])
    except fwbuild.BuildError as exc:
        raise EmulatorError(str(exc)) from None


def find_native_executable(build_dir: Path | None = None) -> Path | None:
    """Path of ``crane_fw_native`` in the native build tree, or None if not built."""
    build_dir = build_dir or paths.build_dir(EMULATORS["native"][0])
    if not build_dir.is_dir():
        return None
    hits = sorted(p for p in build_dir.rglob(NATIVE_EXE_NAME)
                  if p.is_file() and os.access(p, os.X_OK))
    return hits[0] if hits else None


def find_qemu_elf(build_dir: Path | None = None) -> Path | None:
    """The mps2-an385 firmware ELF (``crane_fw_mps2.elf`` in the build tree), or None if not built."""
    build_dir = build_dir or paths.build_dir(EMULATORS["qemu"][0])
    if not build_dir.is_dir():
        return None
    hits = sorted(p for p in build_dir.rglob(QEMU_ELF_NAME) if p.is_file())
    return hits[0] if hits else None


#: Presets brought up to date by this process: an emulated board runs the current sources (an
#: image built before wire.json changed speaks another protocol), at the cost of one no-op
#: ``cmake --build`` per process.
_BUILT: set[tuple[str, str]] = set()


def _build_once(preset: str, target: str) -> None:
    key = (preset, str(paths.build_dir(preset)))
    if key not in _BUILT:
        _run_build(preset, target)
        _BUILT.add(key)


def ensure_native_executable() -> Path:
    """Return the native board executable, built (``cmake --preset native``) from the current
    sources once per process."""
    _build_once(EMULATORS["native"][0], NATIVE_EXE_NAME)
    exe = find_native_executable()
    if exe is None:
        raise EmulatorError(f"the native build did not produce {NATIVE_EXE_NAME} under build-native/")
    return exe


def ensure_qemu_elf() -> Path:
    """Return the mps2-an385 firmware ELF, built (``cmake --preset mps2-an385``) from the current
    sources once per process."""
    _build_once(EMULATORS["qemu"][0], Path(QEMU_ELF_NAME).stem)
    elf = find_qemu_elf()
    if elf is None:
        raise EmulatorError(f"the mps2-an385 build did not produce {QEMU_ELF_NAME} under build-mps2-an385/")
    return elf


def _read_ports(proc: subprocess.Popen, stream_name: str, pattern: re.Pattern[str],
                label_group: int, path_group: int, wanted: int,
                timeout_s: float) -> dict[str, str]:
    """Read lines of proc's stdout/stderr until `wanted` port lines matched (label -> path)."""
    stream = getattr(proc, stream_name)
    fd = stream.fileno()
    found: dict[str, str] = {}
    buf = b""
    seen: list[str] = []
    deadline = time.monotonic() + timeout_s
    while len(found) < wanted:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        ready, _, _ = select.select([fd], [], [], min(left, 0.1))
        if not ready:
            if proc.poll() is not None:
                break
            continue
        chunk = os.read(fd, 4096)
        if not chunk:
            break
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            text = line.decode(errors="replace").strip()
            seen.append(text)
            m = pattern.search(text)
            if m:
                found[m.group(label_group)] = m.group(path_group)
    if len(found) < wanted:
        rc = proc.poll()
        if rc is None:
            proc.kill()
            proc.wait(timeout=2.0)
        raise EmulatorError(f"the emulator did not report its serial ports within {timeout_s:g} s "
                            f"(exit status {proc.poll()}); its output: {' | '.join(seen[-10:])!r}")
    return found


def start_native(exe: Path | None = None, extra_args: list[str] | None = None,
                 timeout_s: float = 10.0) -> EmulatedBoard:
    """Start ``crane_fw_native`` (built if missing) and return its ports.

    ``extra_args`` are passed to the executable (see its ``--help``).
    Example: ``board = start_native(); board.port  # '/dev/pts/5'``.
    """
    exe = exe or ensure_native_executable()
    cmd = [str(exe)] + list(extra_args or [])
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    ports = _read_ports(proc, "stdout", _NATIVE_PORT_RE, 1, 2, 2, timeout_s)
    board = EmulatedBoard("native", ports["protocol"], ports.get("radio"), proc, cmd)
    board.start_draining("stdout")
    return board


def start_qemu(elf: Path | None = None, timeout_s: float = 10.0) -> EmulatedBoard:
    """Start the mps2-an385 firmware (built if missing) under QEMU with both UARTs on ptys.

    Example: ``board = start_qemu(); board.port  # '/dev/pts/6' (UART0, the protocol)``.
    """
    try:
        fwbuild.require_tool("qemu-system-arm", "to run the emulated mps2-an385 board")
    except fwbuild.ToolUnavailable as exc:
        raise EmulatorError(str(exc)) from None
    elf = elf or ensure_qemu_elf()
    cmd = ["qemu-system-arm", "-M", "mps2-an385", "-display", "none", "-monitor", "none",
           "-kernel", str(elf), "-serial", "pty", "-serial", "pty"]
    # QEMU 7.2 prints "char device redirected to ..." on stdout (older ones on stderr): read both.
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    ports = _read_ports(proc, "stdout", _QEMU_PORT_RE, 2, 1, 2, timeout_s)
    board = EmulatedBoard("qemu", ports["serial0"], ports.get("serial1"), proc, cmd)
    board.start_draining("stdout")
    return board


def start_emulated(emulator: str = "qemu", **kwargs: object) -> EmulatedBoard:
    """Start the emulated board named `emulator` ('qemu' or 'native').

    Raises ValueError for another name, EmulatorError if it cannot be built or started.
    Example: ``with start_emulated("native") as board: Device(board.port)``.
    """
    if emulator == "qemu":
        return start_qemu(**kwargs)  # type: ignore[arg-type]
    if emulator == "native":
        return start_native(**kwargs)  # type: ignore[arg-type]
    raise ValueError(f"emulator must be one of {sorted(EMULATORS)}, not {emulator!r}")
