"""hil.host_stalls: the emulator's CPU waits, measured, and the overrun attribution built on them.

The waits are checked against a situation whose answer is known: two CPU-bound processes pinned
to one CPU share it (the kernel's fair scheduler), so each waits for the CPU about half the time.
The explainable-overrun count is checked against a count done by hand.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from hil import host_stalls
from hil.host_stalls import HostStalls, StallMonitor, attribute_overruns, explainable_overruns

TICK_S = 0.005


def _busy_on(cpu: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"],
                            preexec_fn=lambda: os.sched_setaffinity(0, {cpu}))


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs Linux CPU affinity")
def test_two_busy_processes_on_one_cpu_each_wait_about_half_the_time() -> None:
    if host_stalls.thread_waits_ns(os.getpid()) is None:
        pytest.fail("this kernel gives no /proc/PID/task/TID/schedstat: the attribution cannot work")
    cpu = min(os.sched_getaffinity(0))
    a, b = _busy_on(cpu), _busy_on(cpu)
    try:
        time.sleep(0.2)                       # both running
        with StallMonitor(a.pid, TICK_S) as mon:
            time.sleep(1.0)
        stalls = mon.result()
    finally:
        for p in (a, b):
            p.kill()
            p.wait()
    assert stalls is not None
    # A fair share of one CPU between two runnable processes: waiting ~50 % of the time. Other
    # processes on that CPU (a loaded machine) only make the wait longer, so only a lower bound.
    assert stalls.wait_s >= 0.25 * stalls.duration_s, stalls
    assert stalls.wait_s <= stalls.duration_s * 1.01 + 0.01  # one thread cannot wait longer than it lived
    assert len(stalls.windows_s) >= 10
    assert sum(stalls.windows_s) == pytest.approx(stalls.duration_s, abs=0.1)
    # the per-window waits (largest thread) add up to the total of the single-threaded process
    assert sum(stalls.windows_wait_s) == pytest.approx(stalls.wait_s, rel=0.05, abs=0.005)


def test_explainable_overruns_counted_by_hand() -> None:
    thr = TICK_S / 8                                       # 0.625 ms
    windows = [0.005, 0.005, 0.005, 0.020, 0.005]
    waits = [0.0, 0.6e-3, 2 * thr, 0.019, 0.0049]
    # by hand: 0; 0.6 ms < 0.625 ms -> 0; exactly 2 thresholds -> 2; 19 ms = 30.4 thresholds but
    # a 20 ms window holds at most 4 + 1 ticks -> 5; 4.9 ms = 7.84 thresholds, at most 2 ticks -> 2
    assert explainable_overruns(windows, waits, TICK_S) == 0 + 0 + 2 + 5 + 2
    stalls = HostStalls(tick_s=TICK_S, duration_s=sum(windows), wait_s=sum(waits), windows_s=windows,
                        windows_wait_s=waits)
    assert stalls.explainable_overruns == 9
    assert stalls.stall_windows == 3
    assert stalls.longest_wait_s == 0.019


def _stalls(explainable_waits: int) -> HostStalls:
    """One-tick windows, each with a wait of exactly one threshold: ``explainable_waits`` late ticks."""
    n = max(explainable_waits, 1)
    waits = [TICK_S / 8] * explainable_waits + [0.0] * (n - explainable_waits)
    return HostStalls(tick_s=TICK_S, duration_s=n * TICK_S, wait_s=sum(waits), windows_s=[TICK_S] * n,
                      windows_wait_s=waits)


def test_attribution_verdicts() -> None:
    assert attribute_overruns(3, None, emulated=False)["verdict"] == "board"
    assert attribute_overruns(0, None, emulated=False)["verdict"] == "none"
    assert attribute_overruns(3, None, emulated=True)["verdict"] == "unknown"
    assert attribute_overruns(None, _stalls(4), emulated=True)["verdict"] == "unknown"
    host = attribute_overruns(4, _stalls(4), emulated=True)
    assert (host["verdict"], host["explainable"], host["stall_windows"]) == ("host", 4, 4)
    assert "the host's load" in host["text"]
    fw = attribute_overruns(7, _stalls(4), emulated=True)
    assert fw["verdict"] == "firmware" and "at least 3 not explained" in fw["text"]
    assert attribute_overruns(0, _stalls(4), emulated=True)["verdict"] == "none"


def test_monitor_of_no_process_measures_nothing() -> None:
    with StallMonitor(None, TICK_S) as mon:
        pass
    assert mon.result() is None and not mon.available
    with pytest.raises(ValueError):
        StallMonitor(None, 0.0)
