"""Putting a table into a firmware image: the ELF's table slots, patched, saved as .elf or .bin.

The firmware keeps two table slots in flash (symbols ``crane_taps_slot_a`` and
``crane_taps_slot_b`` in their own sections). :func:`write_image` puts a table
into slot A of a copy of the ELF, erases slot B, and saves it as an ELF or a
flat binary (:func:`elf_to_bin`, like ``objcopy -O binary``); the board boots
that table. :func:`limits_from_elf` gives the offline limits of such an image.

Example
-------
::

    from host.design import design, spec_for_crane
    from host.image import limits_from_elf, write_image

    elf = Path("build-lpc1768/firmware/ports/lpc1768/crane_fw_lpc1768.elf")
    limits = limits_from_elf(elf, None)
    d = design(spec_for_crane("fmi", insensitivity=0.4), limits)
    write_image(elf, Path("crane_fw_lpc1768.bin"), d.encode(sequence=1))
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from host.design import TableTooLarge, TargetLimits, default_limits

ELF_SLOT_A_SYMBOL = "crane_taps_slot_a"
ELF_SLOT_A_SECTION = ".taps_slot_a"
ELF_SLOT_B_SYMBOL = "crane_taps_slot_b"
ELF_SLOT_B_SECTION = ".taps_slot_b"
FLASH_ERASED = 0xFF


class ImageError(Exception):
    """The image is missing, unreadable, lacks a usable table slot, or cannot be written."""


@dataclass(frozen=True)
class ElfSlot:
    """Where a table slot lives in an ELF: file offset and size in bytes, load address."""

    name: str
    file_offset: int
    size: int
    address: int


def find_elf_slot(elf_path: Path, symbol: str, section: str) -> ElfSlot | None:
    """Locate ``symbol`` in ``section`` of an ELF (pyelftools).

    Parameters
    ----------
    elf_path : Path
        The ELF file.
    symbol, section : str
        The slot's symbol and the section it must be in.

    Returns
    -------
    ElfSlot or None
        File offset, size (bytes) and address; None if the symbol is absent.

    Raises
    ------
    ImageError
        The symbol is present but not usable (no symbol table, wrong section, no file
        contents, zero size).
    elftools.common.exceptions.ELFError, OSError
        Not a readable ELF.

    Examples
    --------
    >>> find_elf_slot(Path("fw.elf"), ELF_SLOT_A_SYMBOL, ELF_SLOT_A_SECTION).size  # doctest: +SKIP
    512
    """
    from elftools.elf.elffile import ELFFile
    from elftools.elf.sections import SymbolTableSection

    with open(elf_path, "rb") as fh:
        elf = ELFFile(fh)
        symtab = elf.get_section_by_name(".symtab")
        if not isinstance(symtab, SymbolTableSection):
            raise ImageError(f"{elf_path}: no symbol table (stripped image?)")
        syms = symtab.get_symbol_by_name(symbol)
        if not syms:
            return None
        sym = syms[0]
        shndx = sym["st_shndx"]
        if not isinstance(shndx, int):
            raise ImageError(f"{elf_path}: {symbol} is not in a section ({shndx})")
        sec = elf.get_section(shndx)
        if sec.name != section:
            raise ImageError(f"{elf_path}: {symbol} is in section {sec.name}, expected {section}")
        if sec["sh_type"] == "SHT_NOBITS":
            raise ImageError(f"{elf_path}: section {section} has no file contents")
        size = int(sym["st_size"]) or int(sec["sh_size"]) - (int(sym["st_value"]) - int(sec["sh_addr"]))
        if size <= 0:
            raise ImageError(f"{elf_path}: {symbol} has size 0")
        offset = int(sec["sh_offset"]) + int(sym["st_value"]) - int(sec["sh_addr"])
        return ElfSlot(symbol, offset, size, int(sym["st_value"]))


def _find_slot_or_fail(elf_path: Path, symbol: str, section: str) -> ElfSlot | None:
    from elftools.common.exceptions import ELFError

    try:
        return find_elf_slot(elf_path, symbol, section)
    except (ELFError, OSError) as exc:
        raise ImageError(f"--elf: {elf_path} is not a readable ELF ({exc})") from None


def _slot_a(elf_path: Path) -> ElfSlot:
    if not elf_path.is_file():
        raise ImageError(f"--elf: no such file {str(elf_path)!r}")
    slot = _find_slot_or_fail(elf_path, ELF_SLOT_A_SYMBOL, ELF_SLOT_A_SECTION)
    if slot is None:
        raise ImageError(f"--elf: {elf_path} has no symbol {ELF_SLOT_A_SYMBOL} (section {ELF_SLOT_A_SECTION})")
    return slot


def elf_to_bin(elf_bytes: bytes) -> bytes:
    """Flat binary of an ELF's loadable contents, like ``objcopy -O binary``.

    Parameters
    ----------
    elf_bytes : bytes
        The ELF file's contents.

    Returns
    -------
    bytes
        PT_LOAD segments with file contents, placed by physical (load) address from the
        lowest one, gaps filled with 0.

    Raises
    ------
    ImageError
        No loadable contents, or they span more than 64 MiB.

    Examples
    --------
    >>> elf_to_bin(Path("fw.elf").read_bytes())[:4]  # the initial stack pointer  # doctest: +SKIP
    b'\\x00\\x80\\x00\\x10'
    """
    import io

    from elftools.elf.elffile import ELFFile

    elf = ELFFile(io.BytesIO(elf_bytes))
    segs = [s for s in elf.iter_segments() if s["p_type"] == "PT_LOAD" and s["p_filesz"] > 0]
    if not segs:
        raise ImageError("the ELF has no loadable contents")
    base = min(int(s["p_paddr"]) for s in segs)
    end = max(int(s["p_paddr"]) + int(s["p_filesz"]) for s in segs)
    if end - base > 64 << 20:
        raise ImageError(f"loadable contents span {end - base} bytes; not a flash image")
    image = bytearray(end - base)
    for s in segs:
        at = int(s["p_paddr"]) - base
        image[at:at + int(s["p_filesz"])] = s.data()
    return bytes(image)


def write_image(elf_path: Path, out_path: Path, table: bytes, out: TextIO = sys.stdout) -> ElfSlot:
    """Write ``table`` into slot A of a copy of the ELF, erase slot B, save as .elf or .bin.

    Slot A gets the table followed by erased flash (0xFF); slot B (if the image has one)
    is erased entirely, so the board boots this table whatever slot B held.

    Parameters
    ----------
    elf_path : Path
        The firmware ELF (left unchanged).
    out_path : Path
        The output image; its suffix ``.elf`` or ``.bin`` picks the format.
    table : bytes
        An encoded table (``Design.encode``).
    out : TextIO
        Where to print the one-line result.

    Returns
    -------
    ElfSlot
        Slot A.

    Raises
    ------
    ValueError
        ``out_path`` is neither .elf nor .bin.
    ImageError
        The ELF is missing, unreadable or lacks slot A; the output cannot be written.
    host.design.TableTooLarge
        The table is larger than slot A.

    Examples
    --------
    >>> write_image(Path("fw.elf"), Path("fw.bin"), d.encode(sequence=1))  # doctest: +SKIP
    """
    if out_path.suffix not in (".elf", ".bin"):
        raise ValueError(f"--output: must end in .elf or .bin, got {str(out_path)!r}")
    if not elf_path.is_file():
        raise ImageError(f"--elf: no such file {str(elf_path)!r}")
    slot_a = _find_slot_or_fail(elf_path, ELF_SLOT_A_SYMBOL, ELF_SLOT_A_SECTION)
    slot_b = _find_slot_or_fail(elf_path, ELF_SLOT_B_SYMBOL, ELF_SLOT_B_SECTION)
    if slot_a is None:
        raise ImageError(f"--elf: {elf_path} has no symbol {ELF_SLOT_A_SYMBOL} (section {ELF_SLOT_A_SECTION})")
    if len(table) > slot_a.size:
        raise TableTooLarge(f"table too large for the image: {len(table)} bytes, slot A holds {slot_a.size}")
    data = bytearray(elf_path.read_bytes())
    data[slot_a.file_offset:slot_a.file_offset + slot_a.size] = (
        table + bytes([FLASH_ERASED]) * (slot_a.size - len(table)))
    if slot_b is not None:
        data[slot_b.file_offset:slot_b.file_offset + slot_b.size] = bytes([FLASH_ERASED]) * slot_b.size
    payload = bytes(data) if out_path.suffix == ".elf" else elf_to_bin(bytes(data))
    try:
        out_path.write_bytes(payload)
    except OSError as exc:
        raise ImageError(f"--output: cannot write {out_path}: {exc}") from None
    print(f"image: table ({len(table)} bytes) at {ELF_SLOT_A_SYMBOL} 0x{slot_a.address:08x}"
          + ("" if slot_b is None else f", {ELF_SLOT_B_SYMBOL} erased") + f" -> {out_path}", file=out)
    return slot_a


def limits_from_elf(elf_path: Path, tick_us: int | None) -> TargetLimits:
    """Offline limits of an image: the default build's, and no more bytes than its slot A.

    Parameters
    ----------
    elf_path : Path
        The firmware ELF.
    tick_us : int or None
        The tick, us (None: wire.json's default).

    Returns
    -------
    TargetLimits
        ``host.design.default_limits`` with ``table_max_bytes`` at most slot A's size.

    Raises
    ------
    ImageError
        The ELF is missing, unreadable or lacks slot A.

    Examples
    --------
    >>> limits_from_elf(Path("fw.elf"), None).table_max_bytes  # doctest: +SKIP
    156
    """
    slot = _slot_a(elf_path)
    base = default_limits(tick_us, source=f"default build / image slot A of {slot.size} bytes")
    return TargetLimits(base.tick_us, base.max_taps, base.ring_ticks,
                        min(base.table_max_bytes, slot.size), base.source)
