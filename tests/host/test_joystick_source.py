"""Joystick source: frames, the command line through the emulated XBee pair, the
Linux joystick device (a FIFO of js_event records stands in for /dev/input/js0)."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from host import joystick_profiles as jp
from host import xbee
from host.channel import Channel
from host.joystick import (JS_EVENT, JS_EVENT_AXIS, JS_EVENT_BUTTON, JS_EVENT_INIT, JsAxisReader,
                           joystick_tx_frame, js_axis_to_q15, load_profile, parse_js_events)
from host.link_emulator import LinkEmulator
from host.wire import decode_joystick
from host import wire
from host.xbee import FrameParser, parse_frame

A_ADDR = 0x0013A20040A1B201
B_ADDR = 0x0013A20040A1B202


def test_tx_frame_carries_the_wire_payload() -> None:
    for mode in (1, 2):
        [fd] = FrameParser(api_mode=mode).feed(joystick_tx_frame(65535, 32767, dest64=B_ADDR, frame_id=3,
                                                                 api_mode=mode, session=9))
        f = parse_frame(fd)
        assert isinstance(f, xbee.Tx64) and f.dst64 == B_ADDR and f.frame_id == 3
        assert decode_joystick(f.data) == (65535, 32767)
        assert wire.decode_joystick_sample(f.data).session == 9
    with pytest.raises(ValueError, match="destination"):
        joystick_tx_frame(0, 0)                      # no default destination (never broadcast)
    f = parse_frame(FrameParser(2).feed(joystick_tx_frame(1, -5, dest16=0x1234))[0])
    assert isinstance(f, xbee.Tx16) and f.dst16 == 0x1234 and decode_joystick(f.data) == (1, -5)
    with pytest.raises(ValueError):
        joystick_tx_frame(0, -32768, dest64=B_ADDR)


def test_js_mapping_and_event_parsing() -> None:
    assert js_axis_to_q15(-32768) == -32767 and js_axis_to_q15(32767) == 32767
    assert js_axis_to_q15(123, invert=True) == -123
    with pytest.raises(ValueError, match="raw axis"):
        js_axis_to_q15(40000)
    raw = JS_EVENT.pack(10, -3, JS_EVENT_AXIS, 1) + JS_EVENT.pack(11, 1, JS_EVENT_BUTTON, 0) + b"\x01\x02"
    assert list(parse_js_events(raw)) == [(10, -3, JS_EVENT_AXIS, 1), (11, 1, JS_EVENT_BUTTON, 0)]


def _reader_thread(fd: int, out: list, stop: threading.Event) -> threading.Thread:
    def run() -> None:
        p = FrameParser(api_mode=2)
        while not stop.is_set():
            r, _, _ = select.select([fd], [], [], 0.05)
            if r:
                out.extend(parse_frame(f) for f in p.feed(os.read(fd, 65536)))
    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def _open_raw(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    return fd


def _drain(emu: LinkEmulator, fd: int) -> bytes:
    """Every byte module B puts out until the link is idle and nothing came for 0.3 s."""
    assert emu.wait_idle(30.0), "the emulated link did not go idle within 30 s"
    data = b""
    quiet_since = time.monotonic()
    while time.monotonic() - quiet_since < 0.3:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            data += os.read(fd, 65536)
            quiet_since = time.monotonic()
    return data


def _run_cli(emu: LinkEmulator, *args: str, expect_rx: int | None = None) -> tuple[subprocess.CompletedProcess, list]:
    """Run the sender; return its result and every frame module B put out. The frames still in
    flight when the sender exits are waited for (the emulator idle, then the reader quiet, and
    with ``expect_rx`` that many RX64 frames read, up to 30 s), not a fixed time: on a loaded
    host the radio's real-time thread runs late, never short."""
    fb = _open_raw(emu.endpoints["b"])
    got: list = []
    stop = threading.Event()
    th = _reader_thread(fb, got, stop)
    try:
        r = subprocess.run([sys.executable, "-m", "host.joystick", "--port", emu.endpoints["a"], *args],
                           capture_output=True, text=True, timeout=60)
        assert emu.wait_idle(30.0), "the emulated link did not go idle within 30 s"
        seen, quiet_since, deadline = -1, time.monotonic(), time.monotonic() + 30.0
        while time.monotonic() - quiet_since < 0.3 or (
                expect_rx is not None and sum(isinstance(f, xbee.Rx64) for f in got) < expect_rx
                and time.monotonic() < deadline):
            if len(got) != seen:
                seen, quiet_since = len(got), time.monotonic()
            time.sleep(0.02)
    finally:
        stop.set()
        th.join()
        os.close(fb)
    return r, got


def test_cli_sends_the_trapezoid_through_the_emulated_link(tmp_path: Path) -> None:
    """Unicast to the crane's module (--dest64), session 1 from a new pairing file, then 2."""
    pairing = tmp_path / "pairing.json"
    with LinkEmulator(channel=Channel(seed=1)) as emu:
        r, got = _run_cli(emu, "--profile", "trapezoid", "--rate-hz", "200", "--duration", "1.0",
                          "--dest64", f"{B_ADDR:016X}", "--pairing", str(pairing), expect_rx=200)
        counters = emu.counters()
    assert r.returncode == 0, r.stderr
    assert f"module {A_ADDR:016X}" in r.stdout and "sent 200" in r.stdout
    assert f"to {B_ADDR:016X}, session 1" in r.stdout and "warning" not in r.stderr
    rx = [f for f in got if isinstance(f, xbee.Rx64)]
    assert all(f.src64 == A_ADDR and f.options == 0 for f in rx)       # unicast
    samples = [wire.decode_joystick_sample(f.data) for f in rx]
    assert [s.seq for s in samples] == list(range(200)) and {s.session for s in samples} == {1}
    assert [s.value_q15 for s in samples] == load_profile("trapezoid", 200.0)[:200].tolist()
    assert counters["a"]["tx_status"] == {0: 200}
    assert json.loads(pairing.read_text()) == {"dest64": f"{B_ADDR:016X}", "session": 1}
    # the next start reads the destination from the pairing file and takes the next session
    with LinkEmulator(channel=Channel(seed=1)) as emu:
        r, got = _run_cli(emu, "--profile", "trapezoid", "--rate-hz", "200", "--duration", "0.1",
                          "--pairing", str(pairing))
    assert r.returncode == 0, r.stderr
    assert {wire.decode_joystick_sample(f.data).session for f in got if isinstance(f, xbee.Rx64)} == {2}
    assert json.loads(pairing.read_text())["session"] == 2


def test_cli_broadcast_only_when_asked_with_a_warning(tmp_path: Path) -> None:
    pairing = tmp_path / "pairing.json"
    with LinkEmulator(channel=Channel(seed=1)) as emu:
        r, got = _run_cli(emu, "--profile", "trapezoid", "--rate-hz", "200", "--duration", "0.1",
                          "--broadcast", "--pairing", str(pairing))
    assert r.returncode == 0, r.stderr
    assert "warning: --broadcast" in r.stderr
    rx = [f for f in got if isinstance(f, xbee.Rx64)]
    assert rx and all(f.options == xbee.RX_OPT_ADDRESS_BROADCAST for f in rx)
    with LinkEmulator(channel=Channel(seed=1)) as emu:   # no destination at all: exit 2, one line
        r, got = _run_cli(emu, "--profile", "trapezoid", "--duration", "0.1",
                          "--pairing", str(tmp_path / "none.json"))
    assert r.returncode == 2 and "no destination" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert got == []
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    r = subprocess.run([sys.executable, "-m", "host.joystick", "--port", "/dev/null", "--pairing", str(bad)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "bad.json" in r.stderr and "Traceback" not in r.stderr


def test_cli_csv_profile_tx16_and_api_mode_1(tmp_path: Path) -> None:
    csv = tmp_path / "rec.csv"
    csv.write_text("value_q15\n" + "\n".join(str(v) for v in (0, 1000, -2000, 32767)) + "\n")
    with LinkEmulator(channel=Channel(seed=2), api_mode=1) as emu:
        emu.set_param("b", "MY", 0x0B0B)
        fb = _open_raw(emu.endpoints["b"])
        try:
            r = subprocess.run([sys.executable, "-m", "host.joystick", "--port", emu.endpoints["a"],
                                "--profile", f"csv:{csv}", "--rate-hz", "100", "--dest16", "0B0B", "--repeat", "2",
                                "--baud", "9600", "--pairing", str(tmp_path / "p.json")],
                               capture_output=True, text=True, timeout=60)
            data = _drain(emu, fb)
        finally:
            os.close(fb)
    assert r.returncode == 0, r.stderr
    assert "AP 1" in r.stdout  # the sender asked the module for its API mode
    # TX16 frame: 0x7E + length 2 + (type, id, dst16 2, options, 11-byte payload) + checksum = 20
    # bytes; 100 frames/s x 20 bytes x 11 bits (8N2) = 22000 baud: more than a 9600-baud port carries
    assert "need about 22000 baud" in r.stderr
    rx = [parse_frame(f) for f in FrameParser(api_mode=1).feed(data)]
    assert [decode_joystick(f.data)[1] for f in rx] == [0, 1000, -2000, 32767] * 2
    assert all(f.options == 0 for f in rx)  # unicast


def test_cli_device_mode_reads_a_js_axis(tmp_path: Path) -> None:
    fifo = tmp_path / "js0"
    os.mkfifo(fifo)
    events = [JS_EVENT.pack(0, 0, JS_EVENT_AXIS | JS_EVENT_INIT, 0),
              JS_EVENT.pack(0, 500, JS_EVENT_AXIS | JS_EVENT_INIT, 1),
              JS_EVENT.pack(5, 1, JS_EVENT_BUTTON, 1),
              JS_EVENT.pack(9, -32768, JS_EVENT_AXIS, 1)]

    def writer() -> None:
        with open(fifo, "wb") as f:
            f.write(b"".join(events))
            f.flush()
            time.sleep(1.0)  # keep the device open while the sender runs

    th = threading.Thread(target=writer, daemon=True)
    th.start()
    with LinkEmulator(channel=Channel(seed=3)) as emu:
        r, got = _run_cli(emu, "--device", str(fifo), "--axis", "1", "--invert", "--rate-hz", "100",
                          "--duration", "0.5", "--dest64", f"{B_ADDR:016X}", "--pairing", str(tmp_path / "p.json"))
    th.join()
    assert r.returncode == 0, r.stderr
    vals = [decode_joystick(f.data)[1] for f in got if isinstance(f, xbee.Rx64)]
    assert len(vals) == 50
    assert set(vals) <= {0, -500, 32767}  # inverted axis 1: init 500, then -32768 saturated, inverted
    assert vals[-1] == 32767


def test_js_reader_follows_only_its_axis() -> None:
    r_fd, w_fd = os.pipe()
    path = f"/proc/self/fd/{r_fd}"
    reader = JsAxisReader(path, axis=2)
    try:
        os.write(w_fd, JS_EVENT.pack(1, 111, JS_EVENT_AXIS, 0) + JS_EVENT.pack(2, 222, JS_EVENT_AXIS, 2)[:5])
        os.write(w_fd, JS_EVENT.pack(2, 222, JS_EVENT_AXIS, 2)[5:] + JS_EVENT.pack(3, 9, JS_EVENT_BUTTON, 2))
        os.close(w_fd)
        assert reader.eof.wait(2.0)
        assert reader.value_q15 == 222 and reader.events == 1
    finally:
        reader.close()
        os.close(r_fd)


def test_cli_errors() -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "host.joystick", "--dest64", f"{B_ADDR:016X}", *args],
                              capture_output=True, text=True, timeout=30)

    r = run("--port", "/dev/nonexistent-xbee")
    assert r.returncode == 3 and "nonexistent-xbee" in r.stderr
    r = run("--port", "/dev/null", "--profile", "csv:/nonexistent.csv")
    assert r.returncode == 2 and "nonexistent.csv" in r.stderr
    r = run("--port", "/dev/null", "--profile", "sine")
    assert r.returncode == 2 and "sine" in r.stderr
    r = run("--port", "/dev/null", "--device", "/nonexistent/js0")
    assert r.returncode == 2 and "js0" in r.stderr
    # a pty with no XBee behind it: no answer to ATAP
    master, slave = os.openpty()
    try:
        r = run("--port", os.ttyname(slave))
        assert r.returncode == 3 and "no XBee API answer" in r.stderr
    finally:
        os.close(master), os.close(slave)


def test_load_profile_specs() -> None:
    assert np.array_equal(load_profile("taps", 200.0), jp.taps(200.0))
    assert np.array_equal(load_profile("trapezoid", 100.0), jp.trapezoid(100.0, tail_s=0.5))
    with pytest.raises(ValueError, match="csv:FILE"):
        load_profile("csv:", 200.0)
