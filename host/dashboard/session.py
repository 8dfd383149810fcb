"""The dashboard's connection to one board: one thread owns the :class:`host.device.Device`.

:class:`BoardSession` opens the port (or starts the emulated board, its XBee link emulator and
pairs the board with the emulated remote), switches telemetry on at every tick, and then loops:
run the queued jobs (a design, a flash, a pairing: functions of the device, one at a time, never
two requests at once on the port), read telemetry, ask STATUS about four times a second and the
pairing every two seconds. Every telemetry sample goes to the recorder when recording (nothing
is decimated there) and every ``display_every``-th to the display buffer the page reads.

Example::

    with BoardSession.open("emulated", emulator="native") as s:
        s.start()
        s.snapshot()["status"]["tick"]
"""
from __future__ import annotations

import collections
import csv
import io
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from host import wire
from host.device import TABLE_ACTIVE, Device, DeviceError

__all__ = ["BoardSession", "Job", "Recorder", "RECORD_COLUMNS"]

#: STATUS is asked this often (s), the pairing this often (s).
STATUS_PERIOD_S = 0.25
PAIR_PERIOD_S = 2.0
#: The display buffer keeps this many decimated samples.
DISPLAY_SAMPLES = 4000


def record_columns(axes: int) -> list[str]:
    """The recording's columns for a build of ``axes`` axes: tick, table_index, rope_fault, then
    state/input/output per axis (wire.json ``serial.telemetry_axis`` names).

    >>> record_columns(2)[:4]
    ['host_time_s', 'tick', 'table_index', 'rope_fault']
    """
    cols = ["host_time_s", "tick", "table_index", "rope_fault"]
    for a in range(axes):
        cols += [f"{f['name']}_{a}" for f in wire.SPEC["serial"]["telemetry_axis"]]
    return cols


RECORD_COLUMNS = record_columns(1)


def sample_row(sample: dict[str, Any], host_time_s: float) -> list[Any]:
    """One recording row of a decoded TELEMETRY_SAMPLE (every axis it carries)."""
    row: list[Any] = [round(host_time_s, 6), int(sample["tick"]), int(sample.get("table_index", 0)),
                      int(sample.get("rope_fault", 0))]
    for state, inp, out in wire.telemetry_axes(sample):
        row += [int(state), int(inp), int(out)]
    return row


class Recorder:
    """Every telemetry sample while recording, written at :meth:`stop` to CSV or Parquet.

    ``path`` ending in ``.parquet`` is written with pyarrow, anything else as CSV. Rows are kept
    in memory (a row is a few ints: an hour at 200 Hz is 720,000 rows, some 100 MB at most).
    """

    def __init__(self, path: Path, axes: int) -> None:
        self.path = Path(path)
        if self.path.suffix not in (".csv", ".parquet"):
            raise ValueError(f"record file must end in .csv or .parquet, got {self.path.name!r}")
        if not self.path.parent.is_dir():
            raise ValueError(f"record file: no such folder {self.path.parent}")
        self.columns = record_columns(axes)
        self.rows: list[list[Any]] = []
        self.started_s = time.time()

    def add(self, row: list[Any]) -> None:
        """Append one row (:func:`sample_row`)."""
        self.rows.append(row)

    def stop(self) -> dict[str, Any]:
        """Write the file; returns ``{"path", "rows", "first_tick", "last_tick"}``."""
        if self.path.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            cols = list(zip(*self.rows)) if self.rows else [[] for _ in self.columns]
            pq.write_table(pa.table({c: list(v) for c, v in zip(self.columns, cols)}), self.path)
        else:
            with open(self.path, "w", newline="", encoding="utf-8") as f:
                w = csv.writer(f)
                w.writerow(self.columns)
                w.writerows(self.rows)
        ticks = [r[1] for r in self.rows]
        return {"path": str(self.path), "rows": len(self.rows),
                "first_tick": ticks[0] if ticks else None, "last_tick": ticks[-1] if ticks else None}


class _LineStream(io.TextIOBase):
    """A text stream whose complete lines (and carriage-return progress updates) go to ``sink``."""

    def __init__(self, sink: Callable[[str], None]) -> None:
        super().__init__()
        self._sink = sink
        self._buf = ""

    def write(self, s: str) -> int:  # noqa: D401 - TextIO protocol
        self._buf += s
        while True:
            cut = min((i for i in (self._buf.find("\n"), self._buf.find("\r")) if i >= 0), default=-1)
            if cut < 0:
                break
            line, self._buf = self._buf[:cut], self._buf[cut + 1:]
            if line.strip():
                self._sink(line.rstrip())
        return len(s)


@dataclass
class Job:
    """A task on the device: its log lines, state (``queued``, ``running``, ``done``, ``failed``),
    its result (a dict) or error line."""

    id: int
    kind: str
    fn: Callable[[Device, Callable[[str], None]], dict[str, Any]]
    state: str = "queued"
    log: list[str] = field(default_factory=list)
    result: dict[str, Any] | None = None
    error: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """What the page shows of the job."""
        return {"id": self.id, "kind": self.kind, "state": self.state, "log": list(self.log),
                "result": self.result, "error": self.error}


class BoardSession:
    """One board, its telemetry and its jobs (see the module docstring).

    Build with :meth:`open`; :meth:`start` runs the device thread, :meth:`close` stops it and
    closes what :meth:`open` started (the emulated board and link, only those).
    """

    def __init__(self, dev: Device, *, port_label: str, board: Any = None, link: Any = None,
                 remote_addr64: int | None = None, display_every: int = 4,
                 error_line: Callable[[BaseException], str] = str) -> None:
        self.dev = dev
        self.port_label = port_label
        self.board = board
        self.link = link
        self.remote_addr64 = remote_addr64
        self.display_every = max(1, int(display_every))
        self.error_line = error_line
        self.info = dev.info()
        self.axes = int(self.info.get("axes", 1) or 1)
        self._lock = threading.Lock()
        self._display: collections.deque = collections.deque(maxlen=DISPLAY_SAMPLES)
        self._display_seq = 0
        self._samples = 0
        self._recorder: Recorder | None = None
        self._status: dict[str, Any] | None = None
        self._status_time = 0.0
        self._pair: dict[str, Any] | None = None
        self._link_ok = True
        self._link_error = ""
        self._last_sample_time = 0.0
        self._jobs: dict[int, Job] = {}
        self._queue: collections.deque[Job] = collections.deque()
        self._next_job = 1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.active_table = b""
        self.table_changed = 0
        dev.on_telemetry = self._on_sample

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def open(cls, port: str, *, emulator: str = "qemu", timeout_s: float = 0.5, retries: int = 3,
             display_every: int = 4, log: Callable[[str], None] = lambda s: None) -> "BoardSession":
        """Open ``port`` (a serial path) or, for ``"emulated"``, start the emulated board
        (:func:`host.emulated.start_emulated`), an XBee link emulator on its radio UART
        (:class:`host.link_emulator.LinkEmulator`, module A on a new pty for the remote) and pair
        the board with module A. Raises what :class:`host.device.Device` and
        :func:`host.emulated.start_emulated` raise (NoSuchPort, NotAnswering, EmulatorError ...).
        """
        board = link = None
        remote = None
        try:
            if port == "emulated":
                from host.channel import Channel
                from host.emulated import start_emulated
                from host.link_emulator import LinkEmulator

                board = start_emulated(emulator)
                link = LinkEmulator(a="pty", b=f"open:{board.radio_port}", channel=Channel(seed=1))
                link.start()
                remote = int(link.pair.a.addr64)
                log(f"emulated {emulator} board on {board.port}; the remote's XBee (module A) on "
                    f"{link.endpoints['a']}")
                path = board.port
            else:
                path = port
            dev = Device(path, timeout_s=timeout_s, retries=retries)
            try:
                s = cls(dev, port_label=port if port != "emulated" else f"emulated {emulator} ({path})",
                        board=board, link=link, remote_addr64=remote, display_every=display_every)
                if remote is not None:
                    dev.pair_set(remote)
            except BaseException:
                dev.close()
                raise
            return s
        except BaseException:
            if link is not None:
                link.stop()
            if board is not None:
                board.close()
            raise

    # -- the device thread --------------------------------------------------------------------------

    def start(self) -> None:
        """Read the active table, switch telemetry on (every tick) and start the device thread."""
        self.active_table = self.dev.read_table(TABLE_ACTIVE)
        self.dev.telemetry(True, 1)
        self._thread = threading.Thread(target=self._run, name="dashboard-device", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the thread, telemetry and whatever :meth:`open` started."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        try:
            self.dev.telemetry(False)
        except (DeviceError, OSError, ValueError):
            pass
        self.dev.close()
        if self.link is not None:
            self.link.stop()
        if self.board is not None:
            self.board.close()

    def __enter__(self) -> "BoardSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_sample(self, sample: dict[str, Any]) -> None:
        if sample.get("frame") != "TELEMETRY_SAMPLE":
            return
        now = time.time()
        with self._lock:
            self._samples += 1
            self._last_sample_time = now
            if self._recorder is not None:
                self._recorder.add(sample_row(sample, now))
            if self._samples % self.display_every == 0:
                self._display_seq += 1
                axes = wire.telemetry_axes(sample)
                self._display.append((self._display_seq, int(sample["tick"]),
                                      [a[1] for a in axes], [a[2] for a in axes], [a[0] for a in axes],
                                      int(sample.get("table_index", 0))))

    def _run(self) -> None:
        next_status = next_pair = 0.0
        while not self._stop.is_set():
            job = None
            with self._lock:
                if self._queue:
                    job = self._queue.popleft()
            if job is not None:
                self._run_job(job)
                continue
            try:
                self.dev.poll(0.05)
                now = time.monotonic()
                if now >= next_status:
                    st = self.dev.status()
                    with self._lock:
                        self._status, self._status_time = st, time.time()
                        self._link_ok, self._link_error = True, ""
                    next_status = now + STATUS_PERIOD_S
                if now >= next_pair:
                    p = self.dev.pair_get()
                    with self._lock:
                        self._pair = p
                    next_pair = now + PAIR_PERIOD_S
            except (DeviceError, OSError) as exc:
                with self._lock:
                    self._link_ok, self._link_error = False, str(exc)
                time.sleep(0.2)

    def _execute(self, job: Job, *, traceback_unexpected: bool) -> None:
        """Run ``job.fn(dev, say)``, its log lines through ``say``, its outcome into the job."""
        def say(line: str) -> None:
            with self._lock:
                job.log.append(line)

        job.state = "running"
        try:
            job.result, job.state = job.fn(self.dev, say), "done"
        except Exception as exc:  # the page shows the one line; the thread carries on
            job.error, job.state = self.error_line(exc), "failed"
            if traceback_unexpected and not isinstance(exc, (DeviceError, ValueError, OSError, RuntimeError)):
                job.log.append(traceback.format_exc(limit=3))

    def _new_job(self, kind: str, fn: Callable[[Device, Callable[[str], None]], dict[str, Any]]) -> Job:
        """A new registered :class:`Job` (the caller holds the lock)."""
        job = Job(self._next_job, kind, fn)
        self._next_job += 1
        self._jobs[job.id] = job
        return job

    def _run_job(self, job: Job) -> None:
        self._execute(job, traceback_unexpected=True)
        try:
            table = self.dev.read_table(TABLE_ACTIVE)
            if table != self.active_table:
                self.active_table = table
                self.table_changed += 1
        except (DeviceError, OSError):
            pass

    # -- what the server asks -------------------------------------------------------------------------

    def submit(self, kind: str, fn: Callable[[Device, Callable[[str], None]], dict[str, Any]]) -> Job:
        """Queue ``fn(dev, say)`` for the device thread; returns its :class:`Job` at once."""
        with self._lock:
            job = self._new_job(kind, fn)
            self._queue.append(job)
        return job

    def submit_compute(self, kind: str, fn: Callable[[Callable[[str], None]], dict[str, Any]]) -> Job:
        """Run ``fn(say)``, a job that needs no request to the board (a design), in a thread of its
        own: the device thread goes on reading telemetry meanwhile. Returns its :class:`Job`."""
        with self._lock:
            job = self._new_job(kind, lambda dev, say: fn(say))
        threading.Thread(target=self._run_compute, args=(job,), name=f"dashboard-{kind}", daemon=True).start()
        return job

    def _run_compute(self, job: Job) -> None:
        self._execute(job, traceback_unexpected=False)

    def next_sequence(self) -> int:
        """The sequence a flash writes now: the active one (last STATUS) plus one, mod 2^32."""
        with self._lock:
            st = self._status
        if st is not None:
            active = int(st["active_sequence"])
        else:
            from host.table import image_sequence

            active = image_sequence(self.active_table)
        return (active + 1) & 0xFFFFFFFF

    def job(self, job_id: int) -> Job | None:
        """The job of that id, or None."""
        return self._jobs.get(job_id)

    def samples_since(self, seq: int) -> tuple[int, list[tuple]]:
        """Display samples after display sequence number ``seq``: ``(last_seq, samples)``, each
        ``(seq, tick, inputs, outputs, states, table_index)``."""
        with self._lock:
            out = [s for s in self._display if s[0] > seq]
            return self._display_seq, out

    def snapshot(self) -> dict[str, Any]:
        """STATUS, the pairing, the link and the recording, as the page shows them."""
        with self._lock:
            st = dict(self._status) if self._status else None
            radio = None
            if self.link is not None:
                c = self.link.counters()
                radio = {"rssi_dbm": int(self.link.pair.rssi_dbm), "channel": c["channel"],
                         "delivered_to_board": c["b"].get("rx_delivered", None)}
            age = time.time() - self._last_sample_time if self._last_sample_time else None
            return {"port": self.port_label, "info": self.info, "status": st,
                    "status_age_s": time.time() - self._status_time if self._status_time else None,
                    "pair": ({k: (f"{v:016X}" if k == "addr64" else v) for k, v in self._pair.items()}
                             if self._pair else None),
                    "link_ok": self._link_ok, "link_error": self._link_error,
                    "telemetry_samples": self._samples, "telemetry_age_s": age,
                    "recording": None if self._recorder is None else
                    {"path": str(self._recorder.path), "rows": len(self._recorder.rows)},
                    "radio": radio, "remote_addr64": None if self.remote_addr64 is None else f"{self.remote_addr64:016X}",
                    "malformed_async": self.dev.malformed_async, "table_changed": self.table_changed}

    def start_recording(self, path: Path) -> None:
        """Record every telemetry sample from now on into ``path`` (.csv or .parquet)."""
        rec = Recorder(path, self.axes)
        with self._lock:
            if self._recorder is not None:
                raise ValueError("already recording")
            self._recorder = rec

    def stop_recording(self) -> dict[str, Any]:
        """Stop recording and write the file (:meth:`Recorder.stop`)."""
        with self._lock:
            rec, self._recorder = self._recorder, None
        if rec is None:
            raise ValueError("not recording")
        return rec.stop()
