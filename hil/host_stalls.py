"""Host stalls of an emulated board, and what they say about its overrun count.

An emulated board keeps the host's time: QEMU runs without ``-icount`` (its virtual clock is
the host clock, so the 5 ms tick runs in real time against host-paced input, docs/ports.md)
and the native executable ticks on the host clock. When the host keeps the emulator waiting
for a CPU, a tick starts late, and the firmware's overrun check (``fw_device_tick``: a tick
that started more than 1/8 period after the previous one, or ran longer than a period) counts
it although the firmware did nothing wrong. Linux accounts, per thread, the time it was
runnable but waiting for a CPU (``/proc/PID/task/TID/schedstat``, second field, ns).

:class:`StallMonitor` samples that for every thread of the emulator's process about once a
tick while the board runs; :func:`attribute_overruns` compares the board's overrun count with
the number of late ticks those waits can explain:

* a sample window in which the emulator waited ``w`` (the largest wait of its threads in the
  window: threads held up at the same time delay the board once) can make at most
  ``floor(w / (period / 8))`` ticks late, and never more than the ticks that fall in the window
  (``floor(window / period) + 1``); a wait split across two windows may go uncounted, so the
  figure errs towards blaming the firmware, never towards excusing it;
* overruns <= explainable: the count reflects the host's load (verdict ``"host"``);
* more: at least ``overruns - explainable`` of them are not the host's (``"firmware"``);
* a real board has its own clock: its overruns are the firmware's (``"board"``).

Example::

    with StallMonitor(qemu.pid, tick_s=0.005) as mon:
        ...                                   # the board runs
    verdict = attribute_overruns(status["overruns"], mon.result(), emulated=True)
    print(verdict["text"])
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

#: a tick is counted as an overrun when it starts this share of a period late (fw_device.c)
LATE_SHARE_OF_PERIOD = 1.0 / 8.0


def thread_waits_ns(pid: int, proc_root: Path = Path("/proc")) -> dict[int, int] | None:
    """Time each thread of process ``pid`` has spent runnable but waiting for a CPU, ns.

    Returns ``{tid: run_delay_ns}`` read from ``/proc/PID/task/TID/schedstat`` (its second
    field), or None when the process is gone or the kernel does not provide schedstat.

    Example: ``thread_waits_ns(os.getpid())  # {4518: 88896013}``.
    """
    out: dict[int, int] = {}
    try:
        tasks = list((proc_root / str(pid) / "task").iterdir())
    except OSError:
        return None
    for task in tasks:
        try:
            fields = (task / "schedstat").read_text().split()
            out[int(task.name)] = int(fields[1])
        except (OSError, ValueError, IndexError):
            continue                          # a thread that ended meanwhile
    return out or None


@dataclass
class HostStalls:
    """What a :class:`StallMonitor` measured.

    ``windows_wait_s`` holds, per sample window, the largest wait of one thread (s), and
    ``windows_s`` the windows' lengths (s).
    """

    tick_s: float                 #: the board's tick period, s
    duration_s: float             #: from start() to stop(), s
    wait_s: float                 #: time the emulator's threads waited for a CPU, summed, s
    windows_s: list[float]
    windows_wait_s: list[float]

    @property
    def late_threshold_s(self) -> float:
        """The lateness that makes a tick an overrun: 1/8 of the period, s."""
        return self.tick_s * LATE_SHARE_OF_PERIOD

    @property
    def stall_windows(self) -> int:
        """Sample windows in which the emulator waited at least the late threshold."""
        thr = self.late_threshold_s
        return sum(1 for w in self.windows_wait_s if w >= thr)

    @property
    def longest_wait_s(self) -> float:
        """The largest wait in one sample window, s (a lower bound of the longest stall)."""
        return max(self.windows_wait_s, default=0.0)

    @property
    def explainable_overruns(self) -> int:
        """The most overruns the measured waits can cause (see the module docstring)."""
        return explainable_overruns(self.windows_s, self.windows_wait_s, self.tick_s)


def explainable_overruns(windows_s: Sequence[float], windows_wait_s: Sequence[float], tick_s: float) -> int:
    """The most ticks that waits of ``windows_wait_s`` (s, per window of ``windows_s`` s) can make late.

    Per window: ``min(floor(wait / (tick_s / 8)), floor(window / tick_s) + 1)``, summed.

    Example: ``explainable_overruns([0.005, 0.005], [0.0013, 0.0001], 0.005)  # 2``.
    """
    thr = tick_s * LATE_SHARE_OF_PERIOD
    total = 0
    for win, wait in zip(windows_s, windows_wait_s):
        # 1e-9 s of slack: a wait of exactly k thresholds counts k despite rounding in the sum
        total += min(int(math.floor(wait / thr + 1e-9)), int(math.floor(win / tick_s + 1e-9)) + 1)
    return total


class StallMonitor:
    """Sample the CPU waits of process ``pid``'s threads every ``interval_s`` (default one tick).

    Use as a context manager, or ``start()`` / ``stop()``; ``result()`` returns
    :class:`HostStalls`, or None when the waits could not be read (``pid`` None, no schedstat).
    """

    def __init__(self, pid: int | None, tick_s: float, interval_s: float | None = None) -> None:
        if tick_s <= 0:
            raise ValueError(f"tick_s must be > 0 s, got {tick_s}")
        self.pid = pid
        self.tick_s = tick_s
        self.interval_s = tick_s if interval_s is None else interval_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._windows: list[float] = []
        self._waits: list[float] = []
        self._first: dict[int, int] | None = None
        self._last: dict[int, int] | None = None
        self._t0 = self._t1 = 0.0
        self.available = False

    def _sample(self) -> None:
        prev = self._first
        t_prev = self._t0
        while True:
            stopping = self._stop.wait(self.interval_s)
            now = time.monotonic()
            cur = thread_waits_ns(self.pid) if self.pid is not None else None
            if cur is not None and prev is not None:
                deltas = [cur[t] - prev.get(t, 0) for t in cur]
                self._windows.append(now - t_prev)
                self._waits.append(max(deltas, default=0) * 1e-9)
                self._last = cur
                prev, t_prev = cur, now
            if stopping or cur is None:
                return

    def start(self) -> "StallMonitor":
        """Take the first reading and start sampling in a daemon thread."""
        self._t0 = time.monotonic()
        self._first = thread_waits_ns(self.pid) if self.pid is not None else None
        self.available = self._first is not None
        if self.available:
            self._thread = threading.Thread(target=self._sample, name="stall-monitor", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Take the last reading and stop sampling."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._t1 = time.monotonic()

    def __enter__(self) -> "StallMonitor":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def result(self) -> HostStalls | None:
        """The measured waits, or None when they could not be read."""
        if not self.available or self._first is None:
            return None
        last = self._last or self._first
        wait_ns = sum(last[t] - self._first.get(t, 0) for t in last)
        return HostStalls(tick_s=self.tick_s, duration_s=self._t1 - self._t0, wait_s=wait_ns * 1e-9,
                          windows_s=list(self._windows), windows_wait_s=list(self._waits))


def attribute_overruns(overruns: int | None, stalls: HostStalls | None, *, emulated: bool) -> dict[str, Any]:
    """Say whose the board's overrun count is: the host's load, the firmware's, or unknown.

    ``overruns`` is the STATUS counter over the measured span, ``stalls`` what the monitor
    measured meanwhile, ``emulated`` whether the board keeps the host's time. Returns a dict:
    ``overruns``, ``verdict`` ("none", "board", "host", "firmware", "unknown"),
    ``explainable`` (late ticks the host's waits can explain, or None), ``host_wait_s``,
    ``stall_windows``, ``longest_wait_s``, ``duration_s`` and ``text`` (one line for the summary).

    Example::

        attribute_overruns(3, None, emulated=False)["verdict"]      # 'board'
    """
    out: dict[str, Any] = {"overruns": overruns, "explainable": None, "host_wait_s": None,
                           "stall_windows": None, "longest_wait_s": None, "duration_s": None}
    if overruns is None:
        out.update(verdict="unknown", text="no overrun count (STATUS not read)")
        return out
    if not emulated:
        out.update(verdict="board" if overruns else "none",
                   text=f"{overruns} on the board's own clock: the firmware's" if overruns else
                   "0 on the board's own clock")
        return out
    if stalls is None:
        out.update(verdict="unknown" if overruns else "none",
                   text=(f"{overruns}; the emulator's CPU waits could not be measured "
                         "(no /proc/PID/task/*/schedstat): cannot say whether they are the host's")
                   if overruns else "0")
        return out
    explainable = stalls.explainable_overruns
    out.update(explainable=explainable, host_wait_s=stalls.wait_s, stall_windows=stalls.stall_windows,
               longest_wait_s=stalls.longest_wait_s, duration_s=stalls.duration_s)
    waited = (f"the emulator waited {1e3 * stalls.wait_s:.0f} ms for a CPU in {stalls.duration_s:.1f} s, "
              f"{stalls.stall_windows} waits of >= 1/8 tick ({1e3 * stalls.late_threshold_s:.3f} ms), "
              f"enough for {explainable} late ticks")
    if overruns == 0:
        out.update(verdict="none", text=f"0 ({waited})")
    elif overruns <= explainable:
        out.update(verdict="host", text=f"{overruns}, the host's load, not the firmware: {waited}")
    else:
        out.update(verdict="firmware",
                   text=f"{overruns}, at least {overruns - explainable} not explained by the host: {waited}")
    return out


def as_dict(stalls: HostStalls | None) -> dict[str, Any] | None:
    """``stalls`` as plain data for summary.json (without the per-window lists)."""
    if stalls is None:
        return None
    d = asdict(stalls)
    d.pop("windows_s")
    d.pop("windows_wait_s")
    d.update(windows=len(stalls.windows_s), stall_windows=stalls.stall_windows,
             longest_wait_s=stalls.longest_wait_s, explainable_overruns=stalls.explainable_overruns)
    return d
