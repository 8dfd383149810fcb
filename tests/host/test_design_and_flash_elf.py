"""Offline image writing: the table goes into slot A of an ELF, found by symbol.

The ELF is a small Cortex-M3 image built here with arm-none-eabi-gcc and a linker
script that places the two slots in flash and .data in RAM with its load address in
flash (so the .bin output's physical-address layout is exercised). The bytes are
checked at the symbols with pyelftools, and the .bin against objcopy's output.
"""
from __future__ import annotations

import io
import shutil
import subprocess
import zlib
from pathlib import Path

import pytest
from elftools.elf.elffile import ELFFile

from host.design import TableTooLarge
from host.design_and_flash import ExitCode, main
from host.image import ImageError, elf_to_bin, find_elf_slot, write_image
from host.device import TABLE_ACTIVE, Device
from host.emulated import ensure_qemu_elf, start_qemu
from host.table import decode_table, encode_table, table_size, validate_table

SLOT_SIZE = 512

C_SOURCE = f"""
__attribute__((section(".taps_slot_a"), used))
const unsigned char crane_taps_slot_a[{SLOT_SIZE}] = {{ [0 ... {SLOT_SIZE - 1}] = 0xA5 }};
__attribute__((section(".taps_slot_b"), used))
const unsigned char crane_taps_slot_b[{SLOT_SIZE}] = {{ [0 ... {SLOT_SIZE - 1}] = 0x5A }};
volatile int counter = 0x12345678;          /* .data: VMA in RAM, LMA in flash */
__attribute__((section(".vectors"), used)) const void *vectors[2] = {{ (void *)0x20004000, 0 }};
void _start(void) {{ for (;;) counter++; }}
"""

LINKER_SCRIPT = """
MEMORY { FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 64K
         RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 16K }
ENTRY(_start)
SECTIONS {
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) } > FLASH
  .taps_slot_a : ALIGN(256) { KEEP(*(.taps_slot_a)) } > FLASH
  .taps_slot_b : ALIGN(256) { KEEP(*(.taps_slot_b)) } > FLASH
  .data : { *(.data*) } > RAM AT > FLASH
  .bss : { *(.bss*) *(COMMON) } > RAM
}
"""


@pytest.fixture(scope="module")
def small_elf(tmp_path_factory) -> Path:
    gcc = shutil.which("arm-none-eabi-gcc")
    assert gcc, "arm-none-eabi-gcc is needed to build the test ELF (scripts/setup.sh installs it)"
    d = tmp_path_factory.mktemp("elf")
    (d / "fw.c").write_text(C_SOURCE)
    (d / "fw.ld").write_text(LINKER_SCRIPT)
    elf = d / "fw.elf"
    subprocess.run([gcc, "-mcpu=cortex-m3", "-mthumb", "-O1", "-nostdlib", "-nostartfiles",
                    "-T", str(d / "fw.ld"), str(d / "fw.c"), "-o", str(elf)], check=True)
    return elf


def symbol_bytes(elf_bytes: bytes, name: str) -> bytes:
    """Independent read of a symbol's bytes: via the segment that loads it."""
    elf = ELFFile(io.BytesIO(elf_bytes))
    sym = elf.get_section_by_name(".symtab").get_symbol_by_name(name)[0]
    sec = elf.get_section(sym["st_shndx"])
    start = sym["st_value"] - sec["sh_addr"]
    return sec.data()[start:start + sym["st_size"]]


def make_table() -> bytes:
    return encode_table([0, 70, 141], [8000, 16768, 8000], sample_period_us=5000, qualify_ticks=141,
                        deadband_q15=300, link_timeout_ticks=20, sequence=1)


def test_slot_symbol_is_found_where_pyelftools_puts_it(small_elf):
    slot = find_elf_slot(small_elf, "crane_taps_slot_a", ".taps_slot_a")
    assert slot is not None and slot.size == SLOT_SIZE
    raw = small_elf.read_bytes()
    assert raw[slot.file_offset:slot.file_offset + slot.size] == bytes([0xA5]) * SLOT_SIZE
    assert find_elf_slot(small_elf, "no_such_symbol", ".taps_slot_a") is None
    with pytest.raises(ImageError, match="is in section .taps_slot_b"):
        find_elf_slot(small_elf, "crane_taps_slot_b", ".taps_slot_a")


def test_elf_output_has_table_in_slot_a_and_slot_b_erased(small_elf, tmp_path):
    table = make_table()
    out = tmp_path / "image.elf"
    write_image(small_elf, out, table, out=io.StringIO())
    patched = out.read_bytes()
    a = symbol_bytes(patched, "crane_taps_slot_a")
    assert a[:len(table)] == table
    assert a[len(table):] == b"\xff" * (SLOT_SIZE - len(table))
    assert symbol_bytes(patched, "crane_taps_slot_b") == b"\xff" * SLOT_SIZE
    d = decode_table(a[:len(table)])
    assert d["delays_ticks"] == [0, 70, 141] and d["crc32"] == zlib.crc32(table[:-4])
    # everything outside the two slots is unchanged
    orig = small_elf.read_bytes()
    sa = find_elf_slot(small_elf, "crane_taps_slot_a", ".taps_slot_a")
    sb = find_elf_slot(small_elf, "crane_taps_slot_b", ".taps_slot_b")
    mask = [(sa.file_offset, sa.size), (sb.file_offset, sb.size)]
    diff = [i for i, (x, y) in enumerate(zip(orig, patched)) if x != y]
    assert diff and all(any(o <= i < o + n for o, n in mask) for i in diff)
    assert len(orig) == len(patched)


def test_bin_output_matches_objcopy_of_the_patched_elf(small_elf, tmp_path):
    objcopy = shutil.which("arm-none-eabi-objcopy")
    assert objcopy, "arm-none-eabi-objcopy is needed"
    table = make_table()
    write_image(small_elf, tmp_path / "image.elf", table, out=io.StringIO())
    write_image(small_elf, tmp_path / "image.bin", table, out=io.StringIO())
    subprocess.run([objcopy, "-O", "binary", str(tmp_path / "image.elf"), str(tmp_path / "ref.bin")],
                   check=True)
    ours, ref = (tmp_path / "image.bin").read_bytes(), (tmp_path / "ref.bin").read_bytes()
    assert ours == ref
    slot = find_elf_slot(tmp_path / "image.elf", "crane_taps_slot_a", ".taps_slot_a")
    assert ours[slot.address:slot.address + len(table)] == table      # flash starts at 0
    assert (0x12345678).to_bytes(4, "little") in ours                 # .data's load image
    assert elf_to_bin((tmp_path / "image.elf").read_bytes()) == ours


def test_image_errors_name_the_cause(small_elf, tmp_path):
    with pytest.raises(ValueError, match="--output"):
        write_image(small_elf, tmp_path / "image.hex", make_table(), out=io.StringIO())
    with pytest.raises(ImageError, match="no such file"):
        write_image(tmp_path / "missing.elf", tmp_path / "x.elf", make_table(), out=io.StringIO())
    junk = tmp_path / "junk.elf"
    junk.write_bytes(b"not an elf at all")
    with pytest.raises(ImageError, match="not a readable ELF"):
        write_image(junk, tmp_path / "x.elf", make_table(), out=io.StringIO())
    big = encode_table(list(range(0, 2 * 130, 2)), [32768 - 129] + [1] * 129)
    assert len(big) > SLOT_SIZE
    with pytest.raises(TableTooLarge, match="slot A holds 512"):
        write_image(small_elf, tmp_path / "x.elf", big, out=io.StringIO())
    assert not (tmp_path / "x.elf").exists()


SPEC = ["--modes", "1.10,2.82", "--insensitivity", "0.4", "--vtol", "0.05"]


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    return main(list(argv), out=out, err=err), out.getvalue(), err.getvalue()


def test_cli_writes_the_designed_table_into_an_image(small_elf, tmp_path):
    code, out, err = run_cli(*SPEC, "--elf", str(small_elf), "--output", str(tmp_path / "fw.elf"))
    assert code == ExitCode.OK, err
    a = symbol_bytes((tmp_path / "fw.elf").read_bytes(), "crane_taps_slot_a")
    n = a[6] | a[7] << 8                                  # num_taps (u16 at offset 6)
    table = a[:table_size(n)]
    assert validate_table(table, 5000) == 0             # what the firmware checks at boot
    t = decode_table(table)
    assert t["sequence"] == 1 and t["sample_period_us"] == 5000
    assert a[len(table):] == b"\xff" * (SLOT_SIZE - len(table))
    assert symbol_bytes((tmp_path / "fw.elf").read_bytes(), "crane_taps_slot_b") == b"\xff" * SLOT_SIZE
    taps = ", ".join(f"{d}:{g}" for d, g in zip(t["delays_ticks"], t["gains_q15"]))
    assert f"taps (delay ticks: gain Q15): {taps}" in out


def test_cli_image_errors(small_elf, tmp_path):
    code, _, err = run_cli(*SPEC, "--elf", str(tmp_path / "none.elf"), "--output", str(tmp_path / "x.bin"))
    assert code == ExitCode.IMAGE_ERROR and "no such file" in err
    code, _, err = run_cli(*SPEC, "--elf", str(small_elf), "--output", str(tmp_path / "x.hex"))
    assert code == ExitCode.BAD_ARGUMENTS and "--output" in err


@pytest.mark.qemu
def test_patched_mps2_image_boots_with_the_table(tmp_path):
    """The real firmware, patched offline, run under QEMU: it boots slot A with our table."""
    elf = ensure_qemu_elf()
    out_elf = tmp_path / "crane_fw_mps2_patched.elf"
    code, _, err = run_cli(*SPEC, "--elf", str(elf), "--output", str(out_elf))
    assert code == ExitCode.OK, err
    expected = symbol_bytes(out_elf.read_bytes(), "crane_taps_slot_a")
    with start_qemu(out_elf) as board, Device(board.port, timeout_s=1.0) as dev:
        st = dev.status()
        active = dev.read_table(TABLE_ACTIVE)
    assert (st["active_slot"], st["active_sequence"]) == (0, 1)
    assert active == expected[:len(active)] and validate_table(active, 5000) == 0
    # and the .bin of the same image holds the table at the slot's flash address
    code, _, err = run_cli(*SPEC, "--elf", str(elf), "--output", str(tmp_path / "fw.bin"))
    assert code == ExitCode.OK, err
    slot = find_elf_slot(out_elf, "crane_taps_slot_a", ".taps_slot_a")
    image = (tmp_path / "fw.bin").read_bytes()
    assert image[slot.address:slot.address + len(active)] == active


def lpc1768_elf() -> Path:
    """The LPC1768 firmware ELF, built with its CMake preset if missing."""
    root = Path(__file__).resolve().parents[2]
    elf = root / "build-lpc1768" / "firmware" / "ports" / "lpc1768" / "crane_fw_lpc1768.elf"
    if not elf.is_file():
        subprocess.run(["cmake", "--preset", "lpc1768"], cwd=root, check=True, capture_output=True)
        subprocess.run(["cmake", "--build", "build-lpc1768", "-j2"], cwd=root, check=True,
                       capture_output=True)
    assert elf.is_file(), f"the lpc1768 build did not produce {elf}"
    return elf


def test_lpc1768_bin_keeps_the_boot_rom_vector_checksum(tmp_path):
    """The mbed copies the .bin to flash as is: the LPC17xx boot ROM runs it only if the first
    eight vector words sum to zero, and the table must sit at slot A's flash address."""
    import struct

    elf = lpc1768_elf()
    code, _, err = run_cli(*SPEC, "--elf", str(elf), "--output", str(tmp_path / "crane.bin"))
    assert code == ExitCode.OK, err
    image = (tmp_path / "crane.bin").read_bytes()
    assert sum(struct.unpack_from("<8I", image, 0)) & 0xFFFFFFFF == 0
    slot = find_elf_slot(elf, "crane_taps_slot_a", ".taps_slot_a")
    n = image[slot.address + 6] | image[slot.address + 7] << 8
    table = image[slot.address:slot.address + table_size(n)]
    assert validate_table(table, 5000) == 0
    run_cli(*SPEC, "--elf", str(elf), "--output", str(tmp_path / "crane.elf"))
    subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", str(tmp_path / "crane.elf"),
                    str(tmp_path / "ref.bin")], check=True)
    assert (tmp_path / "ref.bin").read_bytes() == image
