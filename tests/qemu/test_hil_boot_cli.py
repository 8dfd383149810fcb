"""`python -m hil boot`: the boot-level LPC1768 emulator from the hil command line (issue 16)."""
from __future__ import annotations

from pathlib import Path

import pytest

from hil.cli import EXIT_BAD_INPUT, EXIT_TARGET_MISSED, main


def test_boot_prints_the_clock_tree_and_the_tick(lpc1768_elf: Path, capsys) -> None:
    assert main(["boot", str(lpc1768_elf), "--seconds", "0.03"]) == 0
    out = capsys.readouterr().out
    assert "CCLK 96 MHz (PLL0 connected)" in out
    assert "UART1: DLL 9 DLM 0 FDR 0x21" in out and "= 111,111.1 baud" in out
    assert "TIMER0 tick 5.000 ms" in out


def test_a_crystal_that_never_starts_runs_on_the_irc_at_the_fault_baud(lpc1768_elf: Path, capsys) -> None:
    """The fail-safe (defect 3): no tick, UART0 at the fault rate the IRC gives (57,692)."""
    assert main(["boot", str(lpc1768_elf), "--seconds", "0.6", "--crystal-fails"]) == 0
    out = capsys.readouterr().out
    assert "CCLK 4 MHz (PLL0 not connected)" in out and "TIMER0 tick none" in out
    assert "UART0: DLL 4 DLM 0 FDR 0xc1" in out and "57,692.3 baud" in out


def test_an_image_that_faults_exits_1(lpc1768_elf: Path, tmp_path: Path, capsys) -> None:
    """The image with its reset handler's first instruction made UDF (0xDE00): the boot ROM
    starts it (the vector checksum is untouched), the core faults at once."""
    from hil.emu import read_elf

    data = bytearray(lpc1768_elf.read_bytes())
    img = read_elf(lpc1768_elf)
    reset = img.symbols["Reset_Handler"][0] & ~1
    seg = next(seg for paddr, _v, seg in img.segments if paddr <= reset < paddr + len(seg))
    paddr = next(p for p, _v, sg in img.segments if sg is seg)
    off = data.find(bytes(seg)) + reset - paddr
    data[off:off + 2] = b"\x00\xde"
    bad = tmp_path / "bad.elf"
    bad.write_bytes(bytes(data))
    assert main(["boot", str(bad), "--seconds", "0.01"]) == EXIT_TARGET_MISSED
    out = capsys.readouterr().out
    assert "fault: " in out and "Invalid instruction" in out and f"pc {reset:#010x}" in out, out


@pytest.mark.parametrize("argv, message", [
    (["boot", "/nonexistent.elf"], "no such file"),
    (["boot", "--seconds", "0"], "positive time"),
    (["boot", __file__], "not an ELF"),
])
def test_bad_input_is_one_line_and_exit_2(lpc1768_elf: Path, argv: list[str], message: str, capsys) -> None:
    if argv[1] == "--seconds":
        argv = [argv[0], str(lpc1768_elf)] + argv[1:]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
