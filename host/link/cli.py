"""Command line of the link emulator: ``python -m host.link_emulator`` (or ``python -m
host.link``). Runs a :class:`~host.link.realtime.LinkEmulator` on two endpoints, prints
``module A: PATH`` and ``module B: PATH`` lines, runs until killed or ``--duration`` s, and
prints the counters at exit. Exit codes: 0 stopped normally, 2 a bad argument.

``--a-baud``/``--a-stop-bits`` and ``--b-baud``/``--b-stop-bits`` are the settings of the host
on each endpoint (a pty carries no rate: the emulator times what a host writes as its UART
would send it, and receives the module's output with that UART): by default the PC on A at the
nominal rate of BD with two stop bits, the board on B at its UART1 rate with one. The modules
themselves run at the real rate of their 16 MHz clock (111,111 baud at BD 7); characters a
receiver does not get intact are dropped and counted (``framing_errors``).

Example: ``python -m host.link_emulator --a pty --b pty --seed 1 --loss 0.02``.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
from typing import Any

from crane_shaper import add_version_argument
from crane_shaper.vocab import add_flag
from host.channel import Channel, GilbertElliott
from host.link.module import baud_of
from host.link.realtime import LinkEmulator
from host.link.uart import STOP_BITS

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
    ap.add_argument("--a-baud", type=float, default=None, metavar="BIT_S",
                    help="serial rate of the host on module A's line (the PC), bit/s (default: the "
                         "nominal rate of --bd, 115200 at BD 7; the module itself runs at its real "
                         "rate, 111111 at BD 7)")
    ap.add_argument("--a-stop-bits", type=int, choices=STOP_BITS, default=2,
                    help="stop bits the host on module A's line sends (default 2, Digi's advice for "
                         "a host at 115200)")
    ap.add_argument("--b-baud", type=float, default=None, metavar="BIT_S",
                    help="serial rate of the host on module B's line (the board), bit/s (default: the "
                         "board's UART1 rate, 111111, at BD 7; at another BD the module's real rate)")
    ap.add_argument("--b-stop-bits", type=int, choices=STOP_BITS, default=1,
                    help="stop bits the host on module B's line sends (default 1)")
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
    for flag, value in (("--a-baud", args.a_baud), ("--b-baud", args.b_baud)):
        if value is not None and not (math.isfinite(value) and value > 0):
            print(f"link_emulator: {flag} must be a finite rate > 0 bit/s, got {value}", file=sys.stderr)
            return 2
    try:
        channel = build_channel(args)
        baud_of(args.bd)
        emu = LinkEmulator(args.a, args.b, channel=channel, api_mode=args.api_mode, bd=args.bd,
                           a_baud=args.a_baud, a_stop_bits=args.a_stop_bits,
                           b_baud=args.b_baud, b_stop_bits=args.b_stop_bits)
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
        host = emu.pair.host_settings(side)
        modules[side] = {"endpoint": str(emu.endpoints[side]), "addr64": f"{m.addr64:016X}",
                         "my": f"{m.my:04X}", "api_mode": int(m.api_mode), "baud": int(m.baud),
                         "real_baud": round(m.real_baud, 1), "host_baud": round(host.baud, 1),
                         "host_stop_bits": host.stop_bits}
        print(f"module {side.upper()}: {emu.endpoints[side]}", file=text)
        print(f"  {side.upper()} address {m.addr64:016X} MY {m.my:04X} AP {m.api_mode} baud {m.baud} "
              f"(its UART {m.real_baud:.0f} 8N1), host {host.describe()}", file=text)
    text.flush()
    done = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        done.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    emu.start()
    done.wait(timeout=args.duration)
    emu.stop()
    counters = emu.counters()
    for side in ("a", "b"):
        lost_in, lost_out = counters[side]["framing_errors"], counters[side]["host"]["framing_errors"]
        if lost_in or lost_out:
            print(f"link_emulator: side {side.upper()}: {lost_in} characters from the host lost at the "
                  f"module's UART, {lost_out} from the module lost at the host's (framing errors: "
                  f"check the rates and stop bits)", file=sys.stderr)
    if args.json:
        print(json.dumps({"modules": modules, "counters": counters}, sort_keys=True))
    else:
        print("counters " + json.dumps(counters, sort_keys=True))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
