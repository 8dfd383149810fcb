"""The link emulator in real time: an :class:`~host.link.pair.XBeePair` on two serial
endpoints (:mod:`host.link.endpoints`), driven by a background thread on the monotonic
clock. Example::

    emu = LinkEmulator(a="pty", b="tcp-client:127.0.0.1:4444", channel=Channel(seed=1))
    emu.start(); print(emu.endpoints)      # {'a': '/dev/pts/7', 'b': 'tcp-client:...'}
    ...; emu.stop(); print(emu.counters())
"""

from __future__ import annotations

import os
import selectors
import threading
import time
from typing import Any

from host.channel import Channel
from host.link.endpoints import PtyEndpoint, TcpEndpoint, make_endpoint
from host.link.pair import XBeePair

#: Longest sleep of the emulator thread with nothing due, s.
IDLE_WAKE_S = 0.05
#: Shortest sleep: output is written in bursts at most this often, as a USB serial would, s.
MIN_WAKE_S = 0.0005
#: How often :meth:`LinkEmulator.wait_idle` looks whether the pair is idle (s).
WAIT_IDLE_POLL_S = 0.002


class LinkEmulator:
    """Runs an :class:`XBeePair` in real time on two endpoints in a background thread.

    ``a``/``b`` are endpoint specs (see :func:`make_endpoint`). ``endpoints`` maps
    "a"/"b" to the pty path or TCP address once constructed. ``a_baud``/``a_stop_bits`` and
    ``b_baud``/``b_stop_bits`` are the settings of the host on each endpoint
    (:class:`~host.link.pair.HostSide`: None keeps the side's default, side A the nominal rate
    of BD with 2 stop bits, side B the board's UART1 rate with 1): a pty or socket carries no
    rate, so the emulator times the bytes a host writes as that host's UART would send them.
    Example::

        emu = LinkEmulator(channel=Channel(seed=1, loss=0.01))
        emu.start()
        ...  # open emu.endpoints["a"] and ["b"] with any XBee API program
        emu.stop()
    """

    def __init__(self, a: str = "pty", b: str = "pty", *, channel: Channel | None = None,
                 api_mode: int = 2, bd: int = 7, pair: XBeePair | None = None,
                 a_baud: float | None = None, a_stop_bits: int | None = None,
                 b_baud: float | None = None, b_stop_bits: int | None = None) -> None:
        if pair is None:
            pair = XBeePair(channel, api_mode=api_mode, bd=bd, a_baud=a_baud, a_stop_bits=a_stop_bits,
                            b_baud=b_baud, b_stop_bits=b_stop_bits)
        else:  # a pair of the caller's keeps its host settings but those given here
            for side, baud, stop in (("a", a_baud, a_stop_bits), ("b", b_baud, b_stop_bits)):
                pair.set_host(side, baud=baud if baud is not None else pair.hosts[side].baud,
                              stop_bits=stop)
        self.pair = pair
        self._eps = {"a": make_endpoint(a)}
        try:
            self._eps["b"] = make_endpoint(b)
        except Exception:
            self._eps["a"].close()
            raise
        self.endpoints = {k: e.label for k, e in self._eps.items()}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()

    def __enter__(self) -> "LinkEmulator":
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def start(self) -> None:
        """Start the background thread."""
        if self._thread is not None:
            raise RuntimeError("LinkEmulator already started")
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="link-emulator", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and close the endpoints (a second call does nothing)."""
        if self._stop.is_set():
            return
        self._stop.set()
        os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=5)
        for e in self._eps.values():
            e.close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def set_param(self, side: str, name: str, value: int | bytes) -> None:
        """Thread-safe :meth:`XBeePair.set_param` while the emulator runs."""
        with self._lock:
            self.pair.set_param(side, name, value)

    def set_host(self, side: str, *, baud: float | None = None, stop_bits: int | None = None) -> None:
        """Thread-safe :meth:`XBeePair.set_host` (the settings of the host on ``side``)."""
        with self._lock:
            self.pair.set_host(side, baud=baud, stop_bits=stop_bits)

    def set_pins(self, side: str, pins: Any, *, noise_lsb: float = 0.0, seed: int = 0) -> None:
        """Thread-safe :meth:`XBeePair.set_pins` (the sampling remote's inputs) while it runs."""
        with self._lock:
            self.pair.set_pins(side, pins, noise_lsb=noise_lsb, seed=seed)
        os.write(self._wake_w, b"x")  # the thread recomputes its next event

    def now_s(self) -> float:
        """The emulator's clock (s since :meth:`start`), the time base of pin models."""
        return self._now()

    def wait_idle(self, timeout_s: float = 30.0) -> bool:
        """Wait (in real time) until the pair has nothing left in flight: no pending event and
        no byte waiting for its time on either side. True once idle, False after ``timeout_s``
        (s). A loaded host only makes this take longer; what was sent is then delivered."""
        deadline = time.monotonic() + float(timeout_s)
        while True:
            with self._lock:
                if self.pair.next_event_s() is None:
                    return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(WAIT_IDLE_POLL_S)

    def counters(self) -> dict[str, Any]:
        """Snapshot of the pair's counters plus bytes dropped at each endpoint."""
        with self._lock:
            c = self.pair.counters()
            for k, e in self._eps.items():
                c[k]["endpoint_dropped_bytes"] = e.dropped_bytes
            return c

    def _now(self) -> float:
        return time.monotonic() - self._t0

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._wake_r, selectors.EVENT_READ, None)
        registered: dict[Any, str] = {}
        try:
            while not self._stop.is_set():
                for side, ep in self._eps.items():
                    if isinstance(ep, TcpEndpoint):
                        ep.poll_connect()
                    objs = ep.fileobjs()
                    for o in list(registered):
                        if registered[o] == side and o not in objs:
                            try:
                                sel.unregister(o)
                            except (KeyError, ValueError):
                                pass
                            del registered[o]
                    for o in objs:
                        if o not in registered:
                            sel.register(o, selectors.EVENT_READ, side)
                            registered[o] = side
                with self._lock:
                    nxt = self.pair.next_event_s()
                # wake for the next due byte/event, but not more often than every
                # 0.5 ms: output is then written in small bursts, as a USB serial would
                timeout = IDLE_WAKE_S if nxt is None else min(IDLE_WAKE_S, max(MIN_WAKE_S, nxt - self._now()))
                for key, _ in sel.select(timeout):
                    if key.data is None:
                        try:
                            os.read(self._wake_r, 64)
                        except OSError:
                            pass
                        continue
                    side = key.data
                    data = self._eps[side].on_readable(key.fileobj)
                    if data:
                        with self._lock:
                            self.pair.write(side, data, self._now())
                now = self._now()
                with self._lock:
                    outs = {s: self.pair.read(s, now) for s in ("a", "b")}
                for s, data in outs.items():
                    if data:
                        self._eps[s].write(data)
                    elif isinstance(self._eps[s], PtyEndpoint):
                        self._eps[s].write(b"")  # flush pending
        finally:
            sel.close()
