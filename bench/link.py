"""Benchmark of the XBee link emulator: in-process cost per 5 ms tick (what the HIL
simulation pays), and the real-time path's latency through two ptys compared with
the modelled minimum. Prints figures; asserts nothing.

    .venv/bin/python bench/link.py [--ticks N] [--frames N]
"""

from __future__ import annotations

import argparse
import os
import select
import time
import tty

import numpy as np

from host import xbee
from host.channel import BYTE_S, CCA_S, TURNAROUND_S, Channel, GilbertElliott, airtime_s
from host.joystick import joystick_tx_frame
from host.link import LinkEmulator, XBeePair


def bench_in_process(ticks: int) -> None:
    pair = XBeePair(channel=Channel(seed=1, loss=0.05, ge=GilbertElliott.from_burst(0.02, 4.0)))
    t0 = time.perf_counter()
    out = 0
    for k in range(ticks):
        t = k * 0.005
        pair.write("a", joystick_tx_frame(k, k % 30000, dest64=pair.b.addr64), t)
        out += len(pair.read("b", t))
    dt = time.perf_counter() - t0
    c = pair.counters()["channel"]
    print(f"in-process: {ticks} ticks in {dt:.2f} s = {dt / ticks * 1e6:.1f} us per tick "
          f"({ticks * 0.005 / dt:.0f}x real time); delivered {c['delivered']}, "
          f"lost {c['lost_random'] + c['lost_burst']}, {out} bytes to B")
    ch = Channel(seed=2, loss=0.1)
    t0 = time.perf_counter()
    n = ticks
    for i in range(n):
        ch.transmit(6, i * 0.01)
    dt = time.perf_counter() - t0
    print(f"Channel.transmit (unicast, 10 % loss, retries): {dt / n * 1e6:.1f} us per call")


def bench_real_time(frames: int) -> None:
    with LinkEmulator(channel=Channel(seed=3)) as emu:
        fa = os.open(emu.endpoints["a"], os.O_RDWR | os.O_NOCTTY)
        fb = os.open(emu.endpoints["b"], os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(fa)
        tty.setraw(fb)
        parser = xbee.FrameParser(api_mode=2)
        lat = []
        tx = joystick_tx_frame(0, 1000, dest64=emu.pair.b.addr64)
        for _ in range(frames):
            t0 = time.monotonic()
            os.write(fa, tx)
            got = False
            while not got and time.monotonic() - t0 < 1.0:
                if select.select([fb], [], [], 0.05)[0]:
                    got = bool(parser.feed(os.read(fb, 4096)))
            lat.append(time.monotonic() - t0)
            time.sleep(0.01)
        os.close(fa)
        os.close(fb)
    # the PC's 8N2 at 115200 into module A, then module B's 8N1 at its real rate to the board
    pc = emu.pair.host_settings("a").char_time_s
    bt = emu.pair.b.byte_time_s
    rx_len = len(xbee.encode_frame(xbee.Rx64(0, 40, 0, bytes(6)).to_bytes(), 2))
    floor = (len(tx) - 1) * pc + (1 + rx_len) * bt + CCA_S + TURNAROUND_S + airtime_s(6, 8, 2)
    lat_ms = np.array(lat) * 1e3
    print(f"real time through ptys: {frames} frames, latency median {np.median(lat_ms):.2f} ms, "
          f"p95 {np.percentile(lat_ms, 95):.2f} ms, max {lat_ms.max():.2f} ms; modelled minimum "
          f"{floor * 1e3:.2f} ms (+ 0..7 backoffs of 0.32 ms); 1 air byte = {BYTE_S * 1e6:.0f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=20000)
    ap.add_argument("--frames", type=int, default=200)
    args = ap.parse_args()
    bench_in_process(args.ticks)
    bench_real_time(args.frames)


if __name__ == "__main__":
    main()
