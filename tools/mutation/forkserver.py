"""A test server for the mutation runner: import the heavy libraries once, fork one child per run.

Started by ``mutate_python.py`` once per private tree copy, with the tree as working directory and
``PYTHONPATH``. It imports the third-party libraries the project's tests use (numpy, scipy, numba,
matplotlib, hypothesis, pytest) and nothing of the project, then reads one JSON request per line
on stdin::

    {"tests": ["tests/shapers/test_x.py::test_y", ...], "timeout_s": 30.0}

and for each forks a child that runs ``pytest -x -q -p no:cacheprovider TESTS`` in-process, so
the project's modules (the one just mutated included) are imported fresh from the tree by the
child, while the ~1.5 s of library imports and pytest's start-up are paid once per worker instead
of once per mutant. The reply is one JSON line::

    {"status": "passed" | "failed" | "timeout", "seconds": 1.23}

A child that runs past ``timeout_s`` is killed with its process group (it counts as a hang). The
server is single-threaded, so forking is safe; each child is a fresh copy of the same parent, so
no state leaks from one mutant's run to the next.
"""
from __future__ import annotations

import importlib
import json
import os
import signal
import sys
import time

# Third-party only: a project module imported here would be the unmutated one in every child.
PRELOAD = (
    "numpy", "scipy", "scipy.linalg", "scipy.optimize", "scipy.signal", "scipy.integrate",
    "scipy.special", "scipy.interpolate", "numba", "matplotlib", "matplotlib.pyplot",
    "hypothesis", "hypothesis.strategies", "pytest", "_pytest.python", "serial", "tomllib",
    "digi.xbee.packets.factory",
)


def _preload() -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")
    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - an optional library that is absent is simply not preloaded
            pass


def _run_child(tests: list[str]) -> None:
    """In the forked child: run pytest and leave with its exit code (never returns)."""
    os.setsid()
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(devnull, fd)
    rc = 4
    try:
        import pytest

        rc = int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", *tests]))
    except BaseException:  # noqa: BLE001 - whatever happens, the child must leave here
        rc = 4
    finally:
        os._exit(rc)


def _wait(pid: int, timeout_s: float) -> tuple[str, float]:
    t0 = time.monotonic()
    delay = 0.002
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            code = os.waitstatus_to_exitcode(status)
            return ("passed" if code == 0 else "failed"), time.monotonic() - t0
        if time.monotonic() - t0 > timeout_s:
            try:
                os.killpg(pid, signal.SIGKILL)
            except OSError:
                pass
            os.waitpid(pid, 0)
            return "timeout", time.monotonic() - t0
        time.sleep(delay)
        delay = min(0.05, delay * 2)


_CHILD = 0


def _terminate(*_args) -> None:
    """SIGTERM: end the running child's process group too, then leave."""
    if _CHILD:
        try:
            os.killpg(_CHILD, signal.SIGKILL)
        except OSError:
            pass
    os._exit(1)


def main() -> int:
    global _CHILD
    signal.signal(signal.SIGTERM, _terminate)
    _preload()
    out = sys.stdout
    print(json.dumps({"ready": True}), file=out, flush=True)
    for line in sys.stdin:
        if not line.strip():
            continue
        req = json.loads(line)
        pid = os.fork()
        if pid == 0:
            _run_child(list(req["tests"]))
        _CHILD = pid
        status, seconds = _wait(pid, float(req["timeout_s"]))
        _CHILD = 0
        print(json.dumps({"status": status, "seconds": round(seconds, 3)}), file=out, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
