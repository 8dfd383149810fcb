#!/usr/bin/env python3
"""Print an ARM image's flash and RAM use and fail if it exceeds the budget.

Runs ``arm-none-eabi-size -A`` on the ELF and classifies its allocated sections:

- flash = everything loaded into flash: code, read-only data, the vector table and the initial
  values of ``.data`` (``.isr_vector``, ``.text``, ``.ARM.exidx``, ``.data``); sections listed with
  ``--exclude`` (the taps-table and pairing-record slots) are reported apart and not counted;
- RAM = ``.data`` + ``.bss`` (local SRAM) + ``.ahb_bss`` (the AHB SRAM: the device state with its
  future-output ring on the LPC1768); ``.stack`` is reported apart.

Usage::

    size_check.py FIRMWARE.elf --flash-max 16384 --ram-max 49152 --exclude .taps_slot_a,.taps_slot_b,.pair_slot_a,.pair_slot_b

Exit status 1 (with a message naming the budget) when over. Example output::

    size: flash 9216 / 16384 bytes (56.2 %), RAM 4312 / 8192 bytes (52.6 %) [.data 8, .bss 4304], ...
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

FLASH_SECTIONS = (".isr_vector", ".text", ".ARM.exidx", ".data")
RAM_SECTIONS = (".data", ".bss", ".ahb_bss")


def parse_size_a(text: str) -> dict[str, tuple[int, int]]:
    """Parse ``size -A`` output into {section: (size_bytes, address)}.

    >>> parse_size_a("x.elf  :\\nsection  size  addr\\n.text  120  0\\n.bss  8  268435456\\nTotal  128\\n")
    {'.text': (120, 0), '.bss': (8, 268435456)}
    """
    out: dict[str, tuple[int, int]] = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith(".") and parts[1].isdigit() and parts[2].isdigit():
            out[parts[0]] = (int(parts[1]), int(parts[2]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("elf")
    ap.add_argument("--size-tool", default="arm-none-eabi-size")
    ap.add_argument("--flash-max", type=int, required=True, help="bytes")
    ap.add_argument("--ram-max", type=int, required=True, help="bytes")
    ap.add_argument("--exclude", default="", help="comma-separated sections not counted (table slots)")
    ap.add_argument("--delete-on-fail", action="store_true",
                    help="remove the ELF when over budget, so the next build relinks and fails again")
    args = ap.parse_args(argv)
    text = subprocess.run([args.size_tool, "-A", "-d", args.elf], check=True, capture_output=True, text=True).stdout
    sections = parse_size_a(text)
    excluded = {s for s in args.exclude.split(",") if s}
    unknown = [s for s in sections if s not in FLASH_SECTIONS + RAM_SECTIONS + (".stack",) and s not in excluded
               and not s.startswith((".comment", ".debug", ".ARM.attributes"))]
    if unknown:
        print(f"size_check: {args.elf}: sections not classified: {', '.join(unknown)}", file=sys.stderr)
        return 1
    flash = sum(sections.get(s, (0, 0))[0] for s in FLASH_SECTIONS)
    ram = sum(sections.get(s, (0, 0))[0] for s in RAM_SECTIONS)
    parts = ", ".join(f"{s} {sections.get(s, (0, 0))[0]}" for s in FLASH_SECTIONS + (".bss", ".ahb_bss"))
    slots = ", ".join(f"{s} {sections[s][0]} at {sections[s][1]:#x}" for s in sorted(excluded) if s in sections)
    print(f"size: flash {flash} / {args.flash_max} bytes ({100.0 * flash / args.flash_max:.1f} %), "
          f"RAM {ram} / {args.ram_max} bytes ({100.0 * ram / args.ram_max:.1f} %) [{parts}], "
          f"stack {sections.get('.stack', (0, 0))[0]}; not counted: {slots or 'none'}")
    status = 0
    if flash > args.flash_max:
        print(f"size_check: flash use {flash} bytes exceeds the {args.flash_max}-byte budget", file=sys.stderr)
        status = 1
    if ram > args.ram_max:
        print(f"size_check: RAM use (.data + .bss + .ahb_bss) {ram} bytes exceeds the {args.ram_max}-byte budget",
              file=sys.stderr)
        status = 1
    if status and args.delete_on_fail:
        Path(args.elf).unlink(missing_ok=True)
        print(f"size_check: removed {args.elf}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
