"""Fixtures that boot the mps2-an385 firmware (crane_fw_mps2.elf) under QEMU for the tests.

The QEMU command line, as host.emulated.start_qemu runs it (docs/ports.md repeats it)::

    qemu-system-arm -M mps2-an385 -display none -monitor none \\
        -kernel build-mps2-an385/firmware/ports/mps2-an385/crane_fw_mps2.elf \\
        -serial pty -serial pty

QEMU 7.2 prints ``char device redirected to /dev/pts/N (label serial0)`` (UART0, the protocol)
and the same for ``serial1`` (UART1, the XBee radio) on its stdout (with ``-monitor none``; not
stderr); both ptys are opened with pyserial. No
``-icount``: the guest's virtual clock follows the host clock, so the 5 ms tick runs in real time
and host-paced inputs (JOYSTICK every 20 ms against the 100 ms link watchdog) behave as on the
board. The firmware is (re)built with the CMake preset first (an incremental build is quick); a
failing build or a missing QEMU fails the tests with the reason, never skips them. Every QEMU
started here is killed by its fixture's finalizer.
"""
from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path
from typing import Any, Iterator

import pytest
import serial

from host import wire
from host.emulated import start_qemu
from host.exchange import Exchange, NotAnswering, SerialTransport

REPO_ROOT = Path(__file__).resolve().parents[2]
BUILD_DIR = REPO_ROOT / "build-mps2-an385"
ELF_PATH = BUILD_DIR / "firmware" / "ports" / "mps2-an385" / "crane_fw_mps2.elf"


LPC1768_BUILD_DIR = REPO_ROOT / "build-lpc1768"
LPC1768_ELF_PATH = LPC1768_BUILD_DIR / "firmware" / "ports" / "lpc1768" / "crane_fw_lpc1768.elf"


def build_preset(preset: str, build_dir: Path, target: str, product: Path) -> Path:
    """Configure (if needed) and build ``target`` with CMake preset ``preset``; fail the test on error."""
    if shutil.which("cmake") is None:
        pytest.fail(f"cmake is not installed: cannot build the {preset} firmware (run scripts/setup.sh)")
    steps = []
    if not (build_dir / "CMakeCache.txt").is_file():
        steps.append(["cmake", "--preset", preset])
    steps.append(["cmake", "--build", str(build_dir), "-j2", "--target", target])
    for cmd in steps:
        proc = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-25:])
            pytest.fail(f"building the {preset} firmware failed ({' '.join(cmd)}):\n{tail}")
    if not product.is_file():
        pytest.fail(f"the {preset} build did not produce {product}")
    return product


def _build() -> None:
    build_preset("mps2-an385", BUILD_DIR, "crane_fw_mps2", ELF_PATH)


@pytest.fixture(scope="session")
def lpc1768_elf() -> Path:
    """The freshly built crane_fw_lpc1768.elf (its .bin beside it)."""
    return build_preset("lpc1768", LPC1768_BUILD_DIR, "crane_fw_lpc1768", LPC1768_ELF_PATH)


@pytest.fixture(scope="session")
def mps2_elf() -> Path:
    """The freshly built crane_fw_mps2.elf (fails the test if QEMU or the build is missing)."""
    if shutil.which("qemu-system-arm") is None:
        pytest.fail("qemu-system-arm is not installed (apt package qemu-system-arm; run scripts/setup.sh)")
    _build()
    return ELF_PATH


#: Seconds without a reply before a request is sent again.
RESEND_S = 0.5


class QemuBoard:
    """One QEMU run of the firmware: the protocol UART and the radio UART as pyserial ports.

    ``request(name, **fields)`` sends a command (host.wire) and returns the decoded reply;
    telemetry frames that arrive meanwhile are kept in ``telemetry``.
    """

    def __init__(self, elf: Path, start_timeout_s: float = 10.0) -> None:
        # host.emulated starts QEMU exactly as design_and_flash --port emulated does
        self.emulated = start_qemu(elf, timeout_s=start_timeout_s)
        self.command = self.emulated.command
        self.process = self.emulated.process
        self.console = self.emulated.output
        self.ports = {"serial0": self.emulated.port, "serial1": self.emulated.radio_port}
        try:
            self.proto = serial.Serial(self.ports["serial0"], 115200, timeout=0.02)
            self.radio = serial.Serial(self.ports["serial1"], 115200, timeout=0.02)
        except Exception:
            self.emulated.close()
            raise
        self.telemetry: list[dict[str, Any]] = []
        # host.device.Device's loop, which returns refused statuses instead of raising
        self.exchange = Exchange(SerialTransport(self.proto, self.ports["serial0"]), timeout_s=RESEND_S,
                                 on_async=lambda f: self.telemetry.append(wire.decode_reply(f)[1]))

    def request(self, name: str, timeout_s: float = 3.0, **fields: Any) -> dict[str, Any]:
        """Send request ``name`` and return the reply's fields whatever its status; resend
        (with a fresh SEQ) every RESEND_S s until ``timeout_s``."""
        self.exchange.retries = max(1, math.ceil(timeout_s / RESEND_S))
        try:
            return self.exchange.request(name, **fields).fields()
        except NotAnswering:
            raise TimeoutError(f"no {name} reply within {timeout_s} s") from None

    def collect(self, duration_s: float) -> None:
        """Read for ``duration_s`` seconds, keeping telemetry samples."""
        self.exchange.poll(duration_s)

    def close(self) -> None:
        """Close the ports and stop QEMU (terminate, then kill)."""
        for port in (getattr(self, "proto", None), getattr(self, "radio", None)):
            if port is not None:
                port.close()
        self.emulated.close()


@pytest.fixture
def board(mps2_elf: Path) -> Iterator[QemuBoard]:
    """A freshly booted firmware (erased table slots: the built-in default table)."""
    b = QemuBoard(mps2_elf)
    try:
        yield b
    finally:
        b.close()
