"""Command line of the link emulator: ``python -m host.link_emulator`` (or ``python -m
host.link``). Runs a :class:`~host.link.realtime.LinkEmulator` on two endpoints, prints
``module A: PATH`` and ``module B: PATH`` lines, runs until killed or ``--duration`` s, and
prints the counters at exit. Exit codes: 0 stopped normally, 2 a bad argument.

Example: ``python -m host.link_emulator --a pty --b pty --seed 1 --loss 0.02``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from typing import Any

from crane_shaper import add_version_argument
from crane_shaper.vocab import add_flag
from host.channel import Channel, GilbertElliott
from host.link.module import baud_of
from host.link.realtime import LinkEmulator

_PROG = "python -m host.link_emulator"
_DESCRIPTION = "Two emulated XBee 802.15.4 (Series 1) modules joined by a simulated radio channel."


def _pair_floats(text: str, n_min: int, n_max: int, name: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"{name}: {text!r} is not comma-separated numbers") from None
    if not n_min <= len(vals) <= n_max:
        raise ValueError(f"{name}: expected {n_min}..{n_max} numbers, got {len(vals)}")
    return vals


def build_channel(args: argparse.Namespace) -> Channel:
    """Channel from parsed command-line arguments (raises ValueError on bad values)."""
    ge = None
    if args.burst is not None:
        rate, mean = _pair_floats(args.burst, 2, 2, "--burst")
        ge = GilbertElliott.from_burst(rate, mean)
    if args.ge is not None:
        if ge is not None:
            raise ValueError("--burst and --ge: give only one")
        ge = GilbertElliott(*_pair_floats(args.ge, 2, 4, "--ge"))
    return Channel(seed=args.seed, loss=args.loss, ge=ge, corrupt=args.corrupt,
                   latency_s=args.latency_ms / 1000.0, jitter_s=args.jitter_ms / 1000.0,
                   cca_busy=args.cca_busy)


#: Longest --duration (s): a year; longer (or inf, NaN) is refused (inf overflowed the wait).
MAX_DURATION_S = 365 * 24 * 3600.0


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: run the emulator until killed or --duration s."""
    ap = argparse.ArgumentParser(prog=_PROG, description=_DESCRIPTION)
    add_version_argument(ap)
    ap.add_argument("--a", default="pty",
                    help="module A endpoint: pty | open:PATH | tcp-server:PORT | tcp-client:HOST:PORT")
    ap.add_argument("--b", default="pty", help="module B endpoint (same forms)")
    ap.add_argument("--seed", type=int, default=0, help="seed of every random choice")
    ap.add_argument("--loss", type=float, default=0.0, help="independent frame loss probability")
    ap.add_argument("--burst", default=None, metavar="RATE,MEAN_FRAMES",
                    help="Gilbert-Elliott bursty loss: long-run loss fraction and mean burst length in frames")
    ap.add_argument("--ge", default=None, metavar="P_GB,P_BG[,LOSS_GOOD,LOSS_BAD]",
                    help="Gilbert-Elliott chain given directly (per-frame probabilities)")
    ap.add_argument("--corrupt", type=float, default=0.0, help="probability a frame fails its FCS")
    ap.add_argument("--latency-ms", type=float, default=0.0, help="extra delivery latency, ms")
    ap.add_argument("--jitter-ms", type=float, default=0.0, help="uniform extra delivery jitter 0..J ms")
    ap.add_argument("--cca-busy", type=float, default=0.0, help="probability a CCA finds outside interference")
    ap.add_argument("--api-mode", type=int, choices=(1, 2), default=2, help="AP of both modules")
    ap.add_argument("--bd", type=int, default=7, help="BD of both modules (7 = 115200 baud)")
    ap.add_argument("--my", default=None, metavar="MY_A,MY_B",
                    help="16-bit addresses in hex (default FFFE,FFFE: receivers get RX64)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    add_flag(ap, "json", help="at the end print one JSON object on stdout (endpoints, modules, "
                             "counters); the start-up lines go to stderr")
    args = ap.parse_args(argv)
    if args.duration is not None and not 0.0 < args.duration <= MAX_DURATION_S:
        print(f"link_emulator: --duration must be in (0, {MAX_DURATION_S:g}] s, got {args.duration}",
              file=sys.stderr)
        return 2
    try:
        channel = build_channel(args)
        baud_of(args.bd)
        emu = LinkEmulator(args.a, args.b, channel=channel, api_mode=args.api_mode, bd=args.bd)
    except (ValueError, OSError) as exc:
        print(f"link_emulator: {exc}", file=sys.stderr)
        return 2
    if args.my is not None:
        try:
            my_a, my_b = (int(x, 16) for x in args.my.split(","))
            emu.pair.set_param("a", "MY", my_a)
            emu.pair.set_param("b", "MY", my_b)
        except ValueError as exc:
            print(f"link_emulator: --my: {exc}", file=sys.stderr)
            emu.stop()
            return 2
    text = sys.stderr if args.json else sys.stdout
    modules = {}
    for side in ("a", "b"):
        m = emu.pair.module(side)
        modules[side] = {"endpoint": str(emu.endpoints[side]), "addr64": f"{m.addr64:016X}",
                         "my": f"{m.my:04X}", "api_mode": int(m.api_mode), "baud": int(m.baud)}
        print(f"module {side.upper()}: {emu.endpoints[side]}", file=text)
        print(f"  {side.upper()} address {m.addr64:016X} MY {m.my:04X} AP {m.api_mode} baud {m.baud}",
              file=text)
    text.flush()
    done = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        done.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    emu.start()
    done.wait(timeout=args.duration)
    emu.stop()
    if args.json:
        print(json.dumps({"modules": modules, "counters": emu.counters()}, sort_keys=True))
    else:
        print("counters " + json.dumps(emu.counters(), sort_keys=True))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
