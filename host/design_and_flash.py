"""``python -m host.design_and_flash``: design an input shaper and put it on the board.

The crane builder's one command. It takes the modes to cancel (from flags, from
explicit bands or from a crane description), designs a shaper on the device's
own tick and within its tap limit, quantizes it to the Q15 table the firmware
runs, prints a short summary with the verified worst residual vibration of the
*quantized* table per band, and then either

* writes it to a device over the serial protocol (``--port PATH`` or
  ``--port emulated``): write in chunks, read the staging buffer back, compare
  bytes and CRC-32, commit, and poll STATUS until the device reports the new
  sequence active;
* writes it into a firmware image (``--elf firmware.elf --out image.bin|.elf``);
* or only prints (``--dry-run``).

Every failure maps to an :class:`ExitCode` and leaves the table in force on the
device as it was (the protocol only changes it at a successful COMMIT).

Example::

    python -m host.design_and_flash --port emulated --emulator native \\
        --modes 1.10,2.82 --insensitivity 0.4 --vtol 0.05
"""
from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence, TextIO

import numpy as np

from shapers import Band, InfeasibleSpecError, ShaperError, bands_from_modes, worst_vibration

if TYPE_CHECKING:
    from shapers import QuantizedShaper, Shaper

from crane_shaper import add_version_argument
from host import wire
from host.device import (Device, DeviceError, DeviceRejected, NoSuchPort, NotAnswering,
                         TABLE_ACTIVE, TABLE_STAGING)
from host.table import DEFAULT_MAX_TAPS, DEFAULT_RING_TICKS, encode_table, table_crc, table_size


class ExitCode(IntEnum):
    """Exit status of ``python -m host.design_and_flash`` (docs/host.md lists the same)."""

    OK = 0
    FAILED = 1
    BAD_ARGUMENTS = 2
    INFEASIBLE = 3
    NO_SUCH_PORT = 4
    NOT_ANSWERING = 5
    DEVICE_REJECTED = 6
    TOO_LARGE = 7
    VERIFY_FAILED = 8
    NOT_CONFIRMED = 9
    EMULATOR_FAILED = 10
    IMAGE_ERROR = 11


#: One line per exit code; docs/host.md's table is tested against this.
EXIT_CODE_DOCS: dict[ExitCode, str] = {
    ExitCode.OK: "table designed and (unless --dry-run) written, read back, committed and confirmed active",
    ExitCode.FAILED: "an unexpected error (a bug or an I/O error not listed here)",
    ExitCode.BAD_ARGUMENTS: "a parameter is missing or out of range (the message names it)",
    ExitCode.INFEASIBLE: "no shaper within the tap and tick limits meets --vtol (prints the best worst-case V), or the optimiser gave up",
    ExitCode.NO_SUCH_PORT: "the serial port does not exist or cannot be opened",
    ExitCode.NOT_ANSWERING: "the device did not answer a request after all retries",
    ExitCode.DEVICE_REJECTED: "the device refused a request (prints its wire.json error name and reason)",
    ExitCode.TOO_LARGE: "the table does not fit the device: taps, bytes, or delay plus qualify time vs. its ring",
    ExitCode.VERIFY_FAILED: "the staging buffer read back differs from the table sent, or its CRC is wrong",
    ExitCode.NOT_CONFIRMED: "the device accepted the commit but did not report the new table active in time",
    ExitCode.EMULATOR_FAILED: "--port emulated: the emulated board could not be built or started",
    ExitCode.IMAGE_ERROR: "--elf: the image lacks the table slot symbol, or the output cannot be written",
}

ELF_SLOT_A_SYMBOL = "crane_taps_slot_a"
ELF_SLOT_A_SECTION = ".taps_slot_a"
ELF_SLOT_B_SYMBOL = "crane_taps_slot_b"
ELF_SLOT_B_SECTION = ".taps_slot_b"
FLASH_ERASED = 0xFF


def pct(v: float) -> str:
    """A fraction as a percentage with 4 significant digits: ``pct(0.04997) == '4.997%'``."""
    return "unknown" if not math.isfinite(v) else f"{100.0 * v:.4g}%"


class FlashError(Exception):
    """A failure with its exit code and a message for the user."""

    def __init__(self, code: ExitCode, message: str) -> None:
        super().__init__(message)
        self.code = code


# --------------------------------------------------------------------------------------------
# What to design for
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DesignSpec:
    """The bands (Hz) to keep below ``vtol``, and where they came from."""

    bands: tuple[Band, ...]
    vtol: float
    source: str


def _parse_floats(text: str, name: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise ValueError(f"{name}: no values given")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name}: values must be finite, got {text!r}")
    return values


def _damping_per_mode(damping: str | None, n_modes: int) -> list[float]:
    if damping is None:
        return [0.0] * n_modes
    values = _parse_floats(damping, "--damping")
    if len(values) == 1:
        values = values * n_modes
    if len(values) != n_modes:
        raise ValueError(f"--damping: give one value or one per mode ({n_modes}), got {len(values)}")
    if any(not 0.0 <= z < 1.0 for z in values):
        raise ValueError(f"--damping: damping ratios must be in [0, 1), got {values}")
    return values


def _parse_band(text: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"--band: expected LOW:HIGH in Hz, got {text!r}")
    low, high = (_parse_floats(p, "--band")[0] for p in parts)
    if not 0.0 < low <= high:
        raise ValueError(f"--band: need 0 < LOW <= HIGH (Hz), got {text!r}")
    return low, high


def crane_bands(crane_name_or_path: str, insensitivity: float | None,
                max_amplitude_deg: float | None) -> tuple[list[tuple[float, float]], np.ndarray, str]:
    """Design bands (Hz) for a crane preset name or TOML path.

    For each linear mode the band is the range its frequency sweeps between
    small and ``max_amplitude_deg`` swing (``plant.amplitude_bands``), extended
    to include the linearised frequency; with ``insensitivity`` I it is widened
    to ``[(1 - I/2) low, (1 + I/2) high]`` (the same convention as
    ``shapers.bands_from_modes``). Returns (bands, linear frequencies in Hz, description).
    Example: ``crane_bands("fmi", None, None)``.
    """
    import plant

    path = Path(crane_name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ValueError(f"--crane: no such crane file {crane_name_or_path!r}")
        crane = plant.load_crane(path)
        what = f"crane file {path}"
    else:
        try:
            crane = plant.preset(crane_name_or_path)
        except (KeyError, ValueError) as exc:
            raise ValueError(f"--crane: {crane_name_or_path!r} is neither a preset nor a TOML file "
                             f"({exc})") from None
        what = f"crane preset {crane_name_or_path!r}"
    bands, freqs_hz = bands_for_crane(crane, insensitivity, max_amplitude_deg)
    return bands, freqs_hz, what


def bands_for_crane(crane: "plant.Crane", insensitivity: float | None,
                    max_amplitude_deg: float | None) -> tuple[list[tuple[float, float]], np.ndarray]:
    """Design bands (Hz) of a ``plant.Crane``, and its linear frequencies (Hz).

    Each mode's band is the range its frequency sweeps between small and
    ``max_amplitude_deg`` swing (``plant.amplitude_bands``; its default when None),
    extended to include the linearised frequency, and with ``insensitivity`` I widened to
    ``[(1 - I/2) low, (1 + I/2) high]``. The HIL designs with this too.
    Example: ``bands_for_crane(plant.preset("fmi"), 0.4, 25.0)[0][0]  # (0.875.., 1.32..)``.
    """
    import plant

    modes = plant.linear_modes(crane)
    freqs_hz = np.asarray(modes.frequencies_hz, dtype=float)
    kwargs = {} if max_amplitude_deg is None else {"max_amplitude_deg": max_amplitude_deg}
    sweeps = plant.amplitude_bands(crane, **kwargs)
    if len(sweeps) != len(freqs_hz):
        raise ValueError(f"--crane: plant gave {len(sweeps)} amplitude bands for {len(freqs_hz)} modes")
    bands = []
    for f_hz, (lo, hi) in zip(freqs_hz, sweeps):
        lo, hi = min(lo, hi, f_hz), max(lo, hi, f_hz)
        if insensitivity:
            lo, hi = lo * (1.0 - insensitivity / 2.0), hi * (1.0 + insensitivity / 2.0)
        bands.append((float(lo), float(hi)))
    return bands, freqs_hz


#: What a bare ``python -m host.design_and_flash --port PORT`` designs for: the Table 1 crane
#: (the project's reference crane), its amplitude bands up to this swing, widened by this
#: insensitivity - the same design the main job (``python -m hil.e2e_run``) flashes.
DEFAULT_CRANE = "fmi"
DEFAULT_CRANE_INSENSITIVITY = 0.4
DEFAULT_MAX_AMPLITUDE_DEG = 25.0
#: The default link timeout of a designed table (ms), wire.json link.default_timeout_us.
DEFAULT_LINK_TIMEOUT_MS = wire.DEFAULT_LINK_TIMEOUT_US / 1000.0


def spec_from_args(args: argparse.Namespace) -> DesignSpec:
    """Build the design spec from the parsed command line (ValueError names a bad parameter).

    With none of --modes, --band, --crane: ``--crane DEFAULT_CRANE`` with
    DEFAULT_CRANE_INSENSITIVITY and DEFAULT_MAX_AMPLITUDE_DEG where not given."""
    given = [name for name in ("modes", "band", "crane") if getattr(args, name)]
    if len(given) > 1:
        raise ValueError("give exactly one of --modes, --band or --crane"
                         + f" (got {', '.join('--' + g for g in given)})")
    if not given:
        args = argparse.Namespace(**vars(args))
        args.crane = DEFAULT_CRANE
        if args.insensitivity is None:
            args.insensitivity = DEFAULT_CRANE_INSENSITIVITY
        if args.max_amplitude_deg is None:
            args.max_amplitude_deg = DEFAULT_MAX_AMPLITUDE_DEG
    if not 0.0 < args.vtol < 1.0:
        raise ValueError(f"--vtol: a fraction in (0, 1), got {args.vtol}")
    if args.insensitivity is not None and not 0.0 <= args.insensitivity < 2.0:
        raise ValueError(f"--insensitivity: must be in [0, 2), got {args.insensitivity}")
    if args.modes:
        freqs = _parse_floats(args.modes, "--modes")
        if any(f <= 0 for f in freqs):
            raise ValueError(f"--modes: frequencies must be positive (Hz), got {freqs}")
        if args.insensitivity is None:
            raise ValueError("--insensitivity is required with --modes (e.g. 0.4 for +-20 %)")
        damping = _damping_per_mode(args.damping, len(freqs))
        bands = tuple(Band(b.low_hz, b.high_hz, z) for b, z in
                      zip(bands_from_modes(freqs, args.insensitivity), damping))
        source = f"modes {freqs} Hz, insensitivity {args.insensitivity:g}"
    elif args.band:
        ranges = [_parse_band(b) for b in args.band]
        if args.insensitivity is not None:
            raise ValueError("--insensitivity does not apply to explicit --band ranges")
        damping = _damping_per_mode(args.damping, len(ranges))
        bands = tuple(Band(lo, hi, z) for (lo, hi), z in zip(ranges, damping))
        source = "explicit bands"
    else:
        ranges, freqs_hz, what = crane_bands(args.crane, args.insensitivity, args.max_amplitude_deg)
        damping = _damping_per_mode(args.damping, len(ranges))
        bands = tuple(Band(lo, hi, z) for (lo, hi), z in zip(ranges, damping))
        source = (f"{what}: linear modes {', '.join(f'{f:.4f}' for f in freqs_hz)} Hz, "
                  f"amplitude bands" + (f" widened by I={args.insensitivity:g}"
                                        if args.insensitivity else ""))
    return DesignSpec(bands, args.vtol, source)


# --------------------------------------------------------------------------------------------
# Limits of the target and the design itself
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TargetLimits:
    """What the table must fit: the tick (us), taps, bytes and the input ring (ticks), and
    where these limits come from (the device's INFO, or the default build offline)."""

    tick_us: int
    max_taps: int
    ring_ticks: int
    table_max_bytes: int
    source: str


@dataclass(frozen=True)
class Design:
    """A designed and quantized shaper plus the table parameters, in device units."""

    spec: DesignSpec
    shaper: Shaper
    quantized: QuantizedShaper
    worst_v_quantized: tuple[float, ...]
    tick_us: int
    max_taps: int
    qualify_ticks: int
    deadband_q15: int
    link_timeout_ticks: int

    @property
    def num_taps(self) -> int:
        return int(len(self.quantized.delays_ticks))

    @property
    def last_delay_ticks(self) -> int:
        return int(self.quantized.delays_ticks[-1])

    def table_size(self) -> int:
        """Bytes of the encoded table (header + taps + CRC)."""
        return table_size(self.num_taps)

    def encode(self, sequence: int) -> bytes:
        """The table bytes for ``sequence`` (host.table.encode_table)."""
        return encode_table(self.quantized, self.qualify_ticks, self.deadband_q15,
                            self.link_timeout_ticks, sequence)


def _q_bits() -> int:
    one = int(wire.SPEC["table"]["gain_one_q15"])
    q_bits = one.bit_length() - 1
    if one != 1 << q_bits:
        raise ValueError(f"wire.json table.gain_one_q15 {one} is not a power of two")
    return q_bits


def _ms_to_ticks(ms: float, tick_us: int, name: str) -> int:
    if not math.isfinite(ms) or ms < 0:
        raise ValueError(f"{name}: must be >= 0 ms, got {ms}")
    ticks = int(math.ceil(ms * 1000.0 / tick_us - 1e-9))
    if ticks > 0xFFFF:
        raise ValueError(f"{name}: {ms} ms is {ticks} ticks, above the table's 65535")
    return ticks


@functools.lru_cache(maxsize=16)
def _design_quantized(bands: tuple[Band, ...], design_vtol: float, vtol: float, tick_s: float,
                      max_taps: int, q_bits: int,
                      seed: int) -> tuple["Shaper", "QuantizedShaper", tuple[float, ...]]:
    """Design for `design_vtol` on the tick grid (shapers.design_direct), quantize, verify per band.

    Plain rounding of the gains (largest remainder) first; only if that misses `vtol`
    the slower LSB-move search of shapers.quantize. Remembered per process: a library
    caller (or a test) asking for the same design again gets it at once.
    Returns (float shaper, quantized shaper, worst V of the quantized table per band).
    """
    from shapers import design_direct, quantize

    shaper = design_direct(list(bands), vtol=design_vtol, sample_time_s=tick_s, max_taps=max_taps,
                           seed=seed)
    for improve in (False, True):
        quantized = quantize(shaper, sample_time_s=tick_s, q_bits=q_bits, improve=improve)
        runs = quantized.as_shaper()
        worst = tuple(float(worst_vibration(runs, band)) for band in bands)
        if max(worst) <= vtol:
            break
    return shaper, quantized, worst


def design(spec: DesignSpec, limits: TargetLimits, *, max_taps: int | None = None,
           qualify_ms: float | None = None, deadband: float = 0.0,
           link_timeout_ms: float = DEFAULT_LINK_TIMEOUT_MS, seed: int = 0) -> Design:
    """Design on the target's tick, quantize, and verify the quantized table per band.

    ``max_taps`` (if smaller) tightens the target's limit; ``qualify_ms`` defaults
    to the shaper's duration; ``deadband`` is a fraction of full speed (0..1);
    ``link_timeout_ms`` is in milliseconds. Raises InfeasibleSpecError (also when
    quantization pushes a band above vtol), ValueError for bad parameters.
    Example: ``design(spec, TargetLimits(5000, 32, 1024, 156, "x"))``.
    """
    if max_taps is not None and max_taps < 1:
        raise ValueError(f"--max-taps: must be >= 1, got {max_taps}")
    if not 0.0 <= deadband < 1.0:
        raise ValueError(f"--deadband: a fraction of full speed in [0, 1), got {deadband}")
    if max_taps is not None and max_taps > limits.max_taps:
        raise FlashError(ExitCode.TOO_LARGE, f"--max-taps {max_taps} is more than the {limits.source} "
                         f"allows (max_taps {limits.max_taps})")
    taps = limits.max_taps if max_taps is None else max_taps
    tick_s = limits.tick_us * 1e-6
    q_bits = _q_bits()
    shaper, quantized, worst_q = _design_quantized(spec.bands, spec.vtol, spec.vtol, tick_s, taps, q_bits,
                                                   seed)
    if max(worst_q) > spec.vtol:
        # Rounding the gains to Q(q_bits) moves V(f) = |sum a_i exp(s (t_i - T_n))| by at most
        # sum |gain error| (each |exp(...)| <= 1 for damping >= 0), under one LSB per tap: a
        # design with that margin meets vtol once quantized (and is verified again).
        design_vtol = spec.vtol - taps / 2.0 ** q_bits
        if design_vtol > 0:
            shaper, quantized, worst_q = _design_quantized(spec.bands, design_vtol, spec.vtol,
                                                           tick_s, taps, q_bits, seed)
    if max(worst_q) > spec.vtol:
        raise InfeasibleSpecError(
            f"quantized to the {limits.tick_us} us tick and Q{q_bits} gains, the table's worst "
            f"V is {pct(max(worst_q))} > vtol {pct(spec.vtol)}", best_v=max(worst_q),
            best_shaper=quantized.as_shaper())
    duration_ticks = int(quantized.delays_ticks[-1])
    qualify_ticks = (duration_ticks if qualify_ms is None
                     else _ms_to_ticks(qualify_ms, limits.tick_us, "--qualify-ms"))
    return Design(spec=spec, shaper=shaper, quantized=quantized, worst_v_quantized=worst_q,
                  tick_us=limits.tick_us, max_taps=taps, qualify_ticks=qualify_ticks,
                  deadband_q15=min(int(round(deadband * 32768)), 32767),
                  link_timeout_ticks=_ms_to_ticks(link_timeout_ms, limits.tick_us,
                                                  "--link-timeout-ms"))


def check_fits(d: Design, limits: TargetLimits) -> None:
    """Raise FlashError(TOO_LARGE) if the table exceeds a limit of the target."""
    if d.num_taps > limits.max_taps:
        raise FlashError(ExitCode.TOO_LARGE, f"table too large for the device: {d.num_taps} taps, "
                         f"the {limits.source} allows {limits.max_taps}")
    if d.table_size() > limits.table_max_bytes:
        raise FlashError(ExitCode.TOO_LARGE, f"table too large for the device: {d.table_size()} "
                         f"bytes, the {limits.source} holds {limits.table_max_bytes}")
    if d.last_delay_ticks + d.qualify_ticks >= limits.ring_ticks:
        raise FlashError(ExitCode.TOO_LARGE, (
            f"table too large for the device: last delay {d.last_delay_ticks} + qualify "
            f"{d.qualify_ticks} ticks must stay below its ring of {limits.ring_ticks} ticks "
            f"({limits.ring_ticks * limits.tick_us / 1e6:g} s)"))


def summary(d: Design) -> str:
    """A few lines: taps, duration, and the verified worst V of the quantized table per band."""
    q = d.quantized
    lines = [
        f"design: {d.spec.source}; vtol {pct(d.spec.vtol)}",
        f"shaper: {d.num_taps} taps (limit {d.max_taps}), duration {d.last_delay_ticks} ticks = "
        f"{d.last_delay_ticks * d.tick_us / 1e6:.3f} s at {d.tick_us} us/tick",
    ]
    for band, v_float, v_q in zip(d.spec.bands, d.shaper.worst_v, d.worst_v_quantized):
        lines.append(f"  band {band.low_hz:.3f}-{band.high_hz:.3f} Hz, damping {band.damping:g}: "
                     f"worst V {pct(v_q)} quantized ({pct(v_float)} designed)")
    lines.append("taps (delay ticks: gain Q15): " + ", ".join(
        f"{int(t)}:{int(g)}" for t, g in zip(q.delays_ticks, q.gains_q)))
    lines.append(f"table: {d.table_size()} bytes, qualify {d.qualify_ticks} ticks, deadband "
                 f"{d.deadband_q15} Q15, link timeout {d.link_timeout_ticks} ticks")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Writing to a device
# --------------------------------------------------------------------------------------------

def limits_from_info(info: dict) -> TargetLimits:
    """TargetLimits from a device's INFO reply."""
    return TargetLimits(tick_us=int(info["tick_us"]), max_taps=int(info["max_taps"]),
                        ring_ticks=int(info["ring_ticks"]),
                        table_max_bytes=int(info["table_max_bytes"]), source="device")


def progress_printer(stream: TextIO, label: str = "writing") -> Callable[[int, int], None]:
    """A write_table progress callback that draws a bar on `stream` (bytes done / total)."""
    tty = hasattr(stream, "isatty") and stream.isatty()

    def show(done: int, total: int) -> None:
        width = 30
        filled = width * done // max(total, 1)
        line = f"{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} bytes"
        if tty:
            stream.write("\r" + line + ("\n" if done >= total else ""))
        else:
            stream.write(line + "\n")
        stream.flush()

    return show


def flash_device(dev: Device, d: Design, *, confirm_timeout_s: float = 5.0,
                 out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """Write, read back, commit and confirm the table on `dev`. Returns the new sequence.

    The sequence is one more than the device's active one. Raises FlashError or
    DeviceError; the table in force changes only at a successful COMMIT.
    """
    status = dev.status()
    sequence = int(status["active_sequence"]) + 1
    if sequence > 0xFFFFFFFF:
        raise FlashError(ExitCode.FAILED, "the device's active sequence is at its maximum")
    table = d.encode(sequence)
    dev.write_table(table, progress=progress_printer(err))
    back = dev.read_table(TABLE_STAGING, length=len(table))
    if back != table:
        first = next((i for i, (a, b) in enumerate(zip(back, table)) if a != b), min(len(back), len(table)))
        raise FlashError(ExitCode.VERIFY_FAILED, (
            f"staging buffer read back differs from the table sent ({len(back)} of {len(table)} "
            f"bytes, first difference at byte {first}); not committed"))
    if wire.crc32(back[:-4]) != int.from_bytes(back[-4:], "little"):
        raise FlashError(ExitCode.VERIFY_FAILED, "the staged table's CRC-32 field does not match its "
                         "bytes; not committed")
    try:
        reply = dev.commit(len(table), table_crc(table))    # COMMIT names the table by its own CRC
        print(f"committed: sequence {reply['sequence']} in slot {reply['slot']}, waiting for it to "
              f"become active", file=out)
    except DeviceRejected as exc:
        # A COMMIT sent again after its reply was lost finds its own table pending (BUSY) or
        # already in force (BAD_SEQUENCE): go on and let STATUS and the read-back decide.
        if dev.last_tries < 2 or exc.name not in ("BUSY", "BAD_SEQUENCE"):
            raise
        print(f"committed (the reply to the first try was lost; the retry got {exc.name}), "
              f"waiting for sequence {sequence} to become active", file=out)
    deadline = time.monotonic() + confirm_timeout_s
    while True:
        st = dev.status()
        if int(st["active_sequence"]) == sequence and not st["pending"]:
            break
        if time.monotonic() > deadline:
            raise FlashError(ExitCode.NOT_CONFIRMED, (
                f"the device accepted sequence {sequence} but still reports active sequence "
                f"{st['active_sequence']} (pending {st['pending']}, state {st['state']}) after "
                f"{confirm_timeout_s:g} s; it swaps tables only while the shaper is idle"))
        time.sleep(0.02)
    active = dev.read_table(TABLE_ACTIVE, length=len(table))
    if active != table:
        raise FlashError(ExitCode.VERIFY_FAILED,
                         f"sequence {sequence} is active but its bytes differ from the table sent")
    print(f"active: sequence {sequence} in slot {st['active_slot']}", file=out)
    return sequence


# --------------------------------------------------------------------------------------------
# Writing into a firmware image
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ElfSlot:
    """Where a table slot lives in an ELF: file offset and size in bytes, load address."""

    name: str
    file_offset: int
    size: int
    address: int


def find_elf_slot(elf_path: Path, symbol: str, section: str) -> ElfSlot | None:
    """Locate `symbol` in `section` of the ELF (pyelftools); None if the symbol is absent.

    Raises FlashError(IMAGE_ERROR) if it is present but not usable (wrong section,
    no file contents, zero size).
    """
    from elftools.elf.elffile import ELFFile
    from elftools.elf.sections import SymbolTableSection

    with open(elf_path, "rb") as fh:
        elf = ELFFile(fh)
        symtab = elf.get_section_by_name(".symtab")
        if not isinstance(symtab, SymbolTableSection):
            raise FlashError(ExitCode.IMAGE_ERROR, f"{elf_path}: no symbol table (stripped image?)")
        syms = symtab.get_symbol_by_name(symbol)
        if not syms:
            return None
        sym = syms[0]
        shndx = sym["st_shndx"]
        if not isinstance(shndx, int):
            raise FlashError(ExitCode.IMAGE_ERROR, f"{elf_path}: {symbol} is not in a section ({shndx})")
        sec = elf.get_section(shndx)
        if sec.name != section:
            raise FlashError(ExitCode.IMAGE_ERROR,
                             f"{elf_path}: {symbol} is in section {sec.name}, expected {section}")
        if sec["sh_type"] == "SHT_NOBITS":
            raise FlashError(ExitCode.IMAGE_ERROR, f"{elf_path}: section {section} has no file contents")
        size = int(sym["st_size"]) or int(sec["sh_size"]) - (int(sym["st_value"]) - int(sec["sh_addr"]))
        if size <= 0:
            raise FlashError(ExitCode.IMAGE_ERROR, f"{elf_path}: {symbol} has size 0")
        offset = int(sec["sh_offset"]) + int(sym["st_value"]) - int(sec["sh_addr"])
        return ElfSlot(symbol, offset, size, int(sym["st_value"]))


def _find_slot_or_fail(elf_path: Path, symbol: str, section: str) -> ElfSlot | None:
    from elftools.common.exceptions import ELFError

    try:
        return find_elf_slot(elf_path, symbol, section)
    except (ELFError, OSError) as exc:
        raise FlashError(ExitCode.IMAGE_ERROR, f"--elf: {elf_path} is not a readable ELF ({exc})") from None


def elf_to_bin(elf_bytes: bytes) -> bytes:
    """Flat binary of the loadable contents (like ``objcopy -O binary``): PT_LOAD segments with
    file contents, placed by physical (load) address from the lowest one, gaps filled with 0."""
    import io

    from elftools.elf.elffile import ELFFile

    elf = ELFFile(io.BytesIO(elf_bytes))
    segs = [s for s in elf.iter_segments() if s["p_type"] == "PT_LOAD" and s["p_filesz"] > 0]
    if not segs:
        raise FlashError(ExitCode.IMAGE_ERROR, "the ELF has no loadable contents")
    base = min(int(s["p_paddr"]) for s in segs)
    end = max(int(s["p_paddr"]) + int(s["p_filesz"]) for s in segs)
    if end - base > 64 << 20:
        raise FlashError(ExitCode.IMAGE_ERROR, f"loadable contents span {end - base} bytes; not a flash image")
    image = bytearray(end - base)
    for s in segs:
        at = int(s["p_paddr"]) - base
        image[at:at + int(s["p_filesz"])] = s.data()
    return bytes(image)


def write_image(elf_path: Path, out_path: Path, table: bytes, out: TextIO = sys.stdout) -> ElfSlot:
    """Write `table` into slot A of a copy of the ELF, erase slot B, save as .elf or .bin.

    Slot A gets the table followed by erased flash (0xFF); slot B (if the image
    has one) is erased entirely, so the board boots this table whatever slot B held.
    """
    if out_path.suffix not in (".elf", ".bin"):
        raise ValueError(f"--out: must end in .elf or .bin, got {str(out_path)!r}")
    if not elf_path.is_file():
        raise FlashError(ExitCode.IMAGE_ERROR, f"--elf: no such file {str(elf_path)!r}")
    slot_a = _find_slot_or_fail(elf_path, ELF_SLOT_A_SYMBOL, ELF_SLOT_A_SECTION)
    slot_b = _find_slot_or_fail(elf_path, ELF_SLOT_B_SYMBOL, ELF_SLOT_B_SECTION)
    if slot_a is None:
        raise FlashError(ExitCode.IMAGE_ERROR,
                         f"--elf: {elf_path} has no symbol {ELF_SLOT_A_SYMBOL} (section {ELF_SLOT_A_SECTION})")
    if len(table) > slot_a.size:
        raise FlashError(ExitCode.TOO_LARGE,
                         f"table too large for the image: {len(table)} bytes, slot A holds {slot_a.size}")
    data = bytearray(elf_path.read_bytes())
    data[slot_a.file_offset:slot_a.file_offset + slot_a.size] = (
        table + bytes([FLASH_ERASED]) * (slot_a.size - len(table)))
    if slot_b is not None:
        data[slot_b.file_offset:slot_b.file_offset + slot_b.size] = bytes([FLASH_ERASED]) * slot_b.size
    payload = bytes(data) if out_path.suffix == ".elf" else elf_to_bin(bytes(data))
    try:
        out_path.write_bytes(payload)
    except OSError as exc:
        raise FlashError(ExitCode.IMAGE_ERROR, f"--out: cannot write {out_path}: {exc}") from None
    print(f"image: table ({len(table)} bytes) at {ELF_SLOT_A_SYMBOL} 0x{slot_a.address:08x}"
          + ("" if slot_b is None else f", {ELF_SLOT_B_SYMBOL} erased") + f" -> {out_path}", file=out)
    return slot_a


def default_limits(tick_us: int | None, source: str = "default build") -> TargetLimits:
    """Limits of the default firmware build (no device to ask): wire.json's tick unless
    `tick_us` is given, and the default CRANE_MAX_TAPS / CRANE_RING_TICKS."""
    return TargetLimits(tick_us=tick_us or int(wire.SPEC["tick"]["default_period_us"]),
                        max_taps=DEFAULT_MAX_TAPS, ring_ticks=DEFAULT_RING_TICKS,
                        table_max_bytes=table_size(DEFAULT_MAX_TAPS), source=source)


def limits_from_elf(elf_path: Path, tick_us: int | None) -> TargetLimits:
    """Offline limits: the default build's (see default_limits), and no more bytes than
    slot A of the image holds (its symbol size)."""
    if not elf_path.is_file():
        raise FlashError(ExitCode.IMAGE_ERROR, f"--elf: no such file {str(elf_path)!r}")
    slot = _find_slot_or_fail(elf_path, ELF_SLOT_A_SYMBOL, ELF_SLOT_A_SECTION)
    if slot is None:
        raise FlashError(ExitCode.IMAGE_ERROR,
                         f"--elf: {elf_path} has no symbol {ELF_SLOT_A_SYMBOL} (section {ELF_SLOT_A_SECTION})")
    base = default_limits(tick_us, source=f"default build / image slot A of {slot.size} bytes")
    return TargetLimits(base.tick_us, base.max_taps, base.ring_ticks,
                        min(base.table_max_bytes, slot.size), base.source)


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m host.design_and_flash``."""
    p = argparse.ArgumentParser(
        prog="python -m host.design_and_flash",
        description="Design an input shaper for the crane and write it to the board "
                    "(or into a firmware image).",
        epilog="Exit codes: " + "; ".join(f"{c.value} {c.name}" for c in ExitCode),
    )
    add_version_argument(p)
    src = p.add_argument_group(
        "what to cancel (at most one of --modes, --band, --crane; none: the Table 1 crane "
        f"'{DEFAULT_CRANE}' with --insensitivity {DEFAULT_CRANE_INSENSITIVITY:g} "
        f"--max-amplitude-deg {DEFAULT_MAX_AMPLITUDE_DEG:g})")
    src.add_argument("--modes", help="mode frequencies in Hz, comma separated, e.g. 1.10,2.82")
    src.add_argument("--band", action="append", metavar="LOW:HIGH",
                     help="a frequency band in Hz to suppress; repeat per band")
    src.add_argument("--crane", help="crane preset name (e.g. fmi) or TOML file: modes and their "
                                     "amplitude-dependent bands from plant")
    src.add_argument("--insensitivity", type=float, default=None,
                     help="band width I around each mode, [(1-I/2) f, (1+I/2) f]; required with "
                          "--modes, widens the amplitude bands with --crane")
    src.add_argument("--max-amplitude-deg", type=float, default=None,
                     help="--crane: the largest swing (deg) the amplitude bands cover (plant's default)")
    src.add_argument("--damping", default=None, help="damping ratio, one value or one per mode/band "
                                                     "(default 0)")
    src.add_argument("--vtol", type=float, default=0.05,
                     help="tolerated residual vibration, fraction (default 0.05)")
    des = p.add_argument_group("table")
    des.add_argument("--max-taps", type=int, default=None,
                     help="at most this many taps (default and upper bound: the device's max_taps)")
    des.add_argument("--qualify-ms", type=float, default=None,
                     help="activations shorter than this (ms) are spurious (default: the shaper's duration)")
    des.add_argument("--deadband", type=float, default=0.0,
                     help="joystick deadband, fraction of full speed (default 0)")
    des.add_argument("--link-timeout-ms", type=float, default=DEFAULT_LINK_TIMEOUT_MS,
                     help="no radio sample for this long (ms) stops the crane, shaped "
                          f"(default {DEFAULT_LINK_TIMEOUT_MS:g})")
    des.add_argument("--tick-us", type=int, default=None,
                     help="design for this tick (us) instead of the device's; offline default "
                          "from wire.json. A device rejects a table whose tick is not its own.")
    des.add_argument("--seed", type=int, default=0, help="seed of the design's optimiser (default 0)")
    tgt = p.add_argument_group("target (one of --port, --elf, --dry-run)")
    tgt.add_argument("--port", help="serial port of the board (e.g. /dev/ttyACM0, a pty) or 'emulated'")
    tgt.add_argument("--emulator", choices=["qemu", "native"], default="qemu",
                     help="with --port emulated: QEMU mps2-an385 board (default) or the native board")
    tgt.add_argument("--elf", type=Path, help="firmware ELF to put the table into (offline)")
    tgt.add_argument("--out", type=Path, help="with --elf: output image, .elf or .bin")
    tgt.add_argument("--dry-run", action="store_true", help="design and print only")
    tgt.add_argument("--timeout-s", type=float, default=0.5, help="reply timeout per try (default 0.5 s)")
    tgt.add_argument("--retries", type=int, default=3, help="tries per request (default 3)")
    tgt.add_argument("--confirm-timeout-s", type=float, default=5.0,
                     help="how long to wait for the device to report the new table active (default 5 s)")
    return p


def _check_target_args(args: argparse.Namespace) -> None:
    if args.elf is not None and args.port is not None:
        raise ValueError("give either --port or --elf, not both")
    if args.elf is not None and args.out is None and not args.dry_run:
        raise ValueError("--elf needs --out image.bin|image.elf")
    if args.out is not None and args.elf is None:
        raise ValueError("--out needs --elf")
    if args.elf is None and args.port is None and not args.dry_run:
        raise ValueError("give --port PORT, --elf FILE --out FILE, or --dry-run")
    if args.tick_us is not None and args.tick_us <= 0:
        raise ValueError(f"--tick-us: must be > 0, got {args.tick_us}")
    if args.timeout_s <= 0:
        raise ValueError(f"--timeout-s: must be > 0, got {args.timeout_s}")
    if args.retries < 1:
        raise ValueError(f"--retries: must be >= 1, got {args.retries}")


def run(args: argparse.Namespace, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> ExitCode:
    """Carry out the parsed command line. Raises FlashError, DeviceError, ValueError, InfeasibleSpecError."""
    _check_target_args(args)
    spec = spec_from_args(args)
    knobs = dict(max_taps=args.max_taps, qualify_ms=args.qualify_ms, deadband=args.deadband,
                 link_timeout_ms=args.link_timeout_ms, seed=args.seed)
    if args.port is None:
        limits = (limits_from_elf(args.elf, args.tick_us) if args.elf is not None
                  else default_limits(args.tick_us))
        d = design(spec, limits, **knobs)
        check_fits(d, limits)
        print(summary(d), file=out)
        if args.elf is not None and not args.dry_run:
            write_image(args.elf, args.out, d.encode(sequence=1), out=out)
        return ExitCode.OK

    board = None
    port = args.port
    if port == "emulated":
        from host.emulated import EmulatorError, start_emulated
        try:
            board = start_emulated(args.emulator)
        except EmulatorError as exc:
            raise FlashError(ExitCode.EMULATOR_FAILED, f"emulated board: {exc}") from None
        port = board.port
        print(f"emulated {args.emulator} board on {port}", file=err)
    try:
        with Device(port, timeout_s=args.timeout_s, retries=args.retries) as dev:
            info = dev.info()
            limits = limits_from_info(info)
            if args.tick_us is not None and args.tick_us != limits.tick_us:
                print(f"warning: designing for --tick-us {args.tick_us}, the device ticks every "
                      f"{limits.tick_us} us; it will reject the table", file=err)
                limits = TargetLimits(args.tick_us, limits.max_taps, limits.ring_ticks,
                                      limits.table_max_bytes, limits.source)
            d = design(spec, limits, **knobs)
            check_fits(d, limits)
            print(summary(d), file=out)
            if not args.dry_run:
                flash_device(dev, d, confirm_timeout_s=args.confirm_timeout_s, out=out, err=err)
    finally:
        if board is not None:
            board.close()
    return ExitCode.OK


def main(argv: Sequence[str] | None = None, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """Entry point: parse `argv`, run, print an error naming the cause, return an ExitCode."""
    args = build_parser().parse_args(argv)
    try:
        return int(run(args, out=out, err=err))
    except FlashError as exc:
        print(f"error: {exc}", file=err)
        return int(exc.code)
    except InfeasibleSpecError as exc:
        print(f"error: spec infeasible: {exc} (best worst-case V {pct(exc.best_v)})", file=err)
        return int(ExitCode.INFEASIBLE)
    except ShaperError as exc:
        print(f"error: the design failed: {exc}", file=err)
        return int(ExitCode.INFEASIBLE)
    except NoSuchPort as exc:
        print(f"error: no such port: {exc}", file=err)
        return int(ExitCode.NO_SUCH_PORT)
    except NotAnswering as exc:
        print(f"error: device not answering: {exc}", file=err)
        return int(ExitCode.NOT_ANSWERING)
    except DeviceRejected as exc:
        print(f"error: device rejected the request: {exc}", file=err)
        return int(ExitCode.DEVICE_REJECTED)
    except DeviceError as exc:
        print(f"error: device: {exc}", file=err)
        return int(ExitCode.FAILED)
    except ValueError as exc:
        print(f"error: {exc}", file=err)
        return int(ExitCode.BAD_ARGUMENTS)


if __name__ == "__main__":
    sys.exit(main())
