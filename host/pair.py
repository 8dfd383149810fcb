"""Pair the board with its joystick remote over the serial protocol (PAIR_* of wire.json).

Only the paired remote drives the crane: the board holds the remote's 64-bit XBee address
(SH:SL) and the last remote session allowed to drive in its pairing record
(docs/firmware.md "Pairing and replay"). This command shows, sets, clears or teaches it in.

Command line::

    python -m host.pair --port /dev/ttyACM0 --get
    python -m host.pair --port /dev/ttyACM0 --addr64 0013A20040A1B2C3
    python -m host.pair --port /dev/ttyACM0 --teach-s 30      # then switch the remote on
    python -m host.pair --port /dev/ttyACM0 --clear

Every run prints the pairing in force afterwards (one line, or ``--json``). Errors are one line
on stderr with the exit codes of :data:`EXIT_OK` .. :data:`EXIT_TEACH_TIMEOUT` (docs/cli.md).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any, Callable

from crane_shaper import add_version_argument
from crane_shaper.vocab import add_flag
from host import wire
from host.device import BadDevice, Device, DeviceError, DeviceRejected, NoSuchPort, NotAnswering

#: Exit codes (docs/cli.md).
EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NO_SUCH_PORT = 3
EXIT_NOT_ANSWERING = 4
EXIT_REJECTED = 5
EXIT_TEACH_TIMEOUT = 6

#: The addresses a remote cannot have (PAIR_SET refuses them): unknown, broadcast, all ones.
NOT_AN_ADDRESS = (0, 0xFFFF, 0xFFFFFFFFFFFFFFFF)


def parse_addr64(text: str) -> int:
    """A 64-bit XBee address from hex text (``0013A20040A1B2C3``, ``0x..``, ``0013A200:40A1B2C3``).

    Raises ValueError for anything else, and for the addresses no remote has (0, 0xFFFF
    broadcast, all ones). Example: ``parse_addr64("0013A200:40A1B2C3") == 0x0013A20040A1B2C3``.
    """
    t = text.strip().replace(":", "").replace(" ", "")
    if t.lower().startswith("0x"):
        t = t[2:]
    if not t or len(t) > 16 or any(c not in "0123456789abcdefABCDEF" for c in t):
        raise ValueError(f"--addr64 {text!r} is not a 64-bit hex address (up to 16 hex digits, SH:SL)")
    v = int(t, 16)
    if v in NOT_AN_ADDRESS:
        raise ValueError(f"--addr64 {text!r} is not a remote's address (0, FFFF broadcast and all ones are refused)")
    return v


def describe(p: dict[str, Any]) -> str:
    """One line for a PAIR_GET reply. Example: ``describe({"paired": 0, ...})`` -> ``'unpaired ...'``."""
    where = "RAM only" if p["record_slot"] == 0xFF else f"record slot {p['record_slot']} seq {p['record_sequence']}"
    if not p["paired"]:
        head = "unpaired: no radio input drives"
    else:
        sess = f"last session {p['session']}" if p["session_known"] else "session not yet seen"
        head = f"paired with {p['addr64']:016X} ({sess})"
    return f"{head}; {where}" + ("; teach-in waiting" if p["teach"] else "")


def teach(dev: Device, timeout_s: int, *, clock: Callable[[], float] = time.monotonic,
          sleep: Callable[[float], None] = time.sleep) -> dict[str, Any] | None:
    """Arm a teach-in of ``timeout_s`` s and wait for it: the PAIR_GET reply once the board
    paired, None when the teach-in ended without a remote (the old pairing stays)."""
    before = dev.pair_get()["record_sequence"]
    dev.pair_teach(timeout_s)
    deadline = clock() + timeout_s + 1.0
    while clock() < deadline:
        p = dev.pair_get()
        if not p["teach"]:   # ended: paired by a new record, or timed out with the old one
            return p if p["paired"] and p["record_sequence"] != before else None
        sleep(0.1)
    dev.pair_teach(0)
    return None


def main(argv: list[str] | None = None) -> int:
    """Command-line entry (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m host.pair",
                                 description="Show, set, clear or teach in the board's paired joystick remote.")
    add_version_argument(ap)
    ap.add_argument("--port", required=True, help="serial port of the board (/dev/ttyACM0, a pty of an emulated board)")
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--get", action="store_true", help="show the pairing in force")
    what.add_argument("--addr64", default=None, help="pair with this remote: its 64-bit XBee address, hex (SH:SL)")
    what.add_argument("--clear", action="store_true", help="unpair (no radio input drives)")
    what.add_argument("--teach-s", type=int, default=None,
                      help=f"teach-in: the next remote heard within this many s (1..{wire.SPEC['radio']['teach_max_s']}) "
                           "is paired; switch it on now")
    ap.add_argument("--timeout-s", type=float, default=0.5, help="wait for one reply, s (default 0.5)")
    add_flag(ap, "json", help="print the pairing as one JSON object on stdout")
    args = ap.parse_args(argv)

    try:
        addr = parse_addr64(args.addr64) if args.addr64 is not None else None
        tmax = wire.SPEC["radio"]["teach_max_s"]
        if args.teach_s is not None and not 1 <= args.teach_s <= tmax:
            raise ValueError(f"--teach-s {args.teach_s} outside 1..{tmax}")
        if not (math.isfinite(args.timeout_s) and 0 < args.timeout_s <= 60):
            raise ValueError(f"--timeout-s {args.timeout_s} must be in (0, 60] s")
    except ValueError as exc:
        print(f"pair: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        with Device(args.port, timeout_s=args.timeout_s) as dev:
            dev.info()
            if addr is not None:
                dev.pair_set(addr)
            elif args.clear:
                dev.pair_clear()
            elif args.teach_s is not None:
                if teach(dev, args.teach_s) is None:
                    print(f"pair: no remote heard within {args.teach_s} s (the pairing in force stays)",
                          file=sys.stderr)
                    return EXIT_TEACH_TIMEOUT
            p = dev.pair_get()
    except NoSuchPort as exc:
        print(f"pair: no such port: {exc}", file=sys.stderr)
        return EXIT_NO_SUCH_PORT
    except NotAnswering as exc:
        print(f"pair: device not answering: {exc}", file=sys.stderr)
        return EXIT_NOT_ANSWERING
    except DeviceRejected as exc:
        print(f"pair: the board refused: {exc}", file=sys.stderr)
        return EXIT_REJECTED
    except (BadDevice, DeviceError) as exc:
        print(f"pair: device: {exc}", file=sys.stderr)
        return EXIT_NOT_ANSWERING
    if args.json:
        print(json.dumps({k: v for k, v in p.items() if k != "status"} | {"addr64": f"{p['addr64']:016X}"}))
    else:
        print(f"pair: {describe(p)}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
