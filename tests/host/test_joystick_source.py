"""Joystick source: frames, the command line through the emulated XBee pair, the
Linux joystick device (a FIFO of js_event records stands in for /dev/input/js0)."""

from __future__ import annotations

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
from host.xbee import FrameParser, parse_frame

A_ADDR = 0x0013A20040A1B201


def test_tx_frame_carries_the_wire_payload() -> None:
    for mode in (1, 2):
        [fd] = FrameParser(api_mode=mode).feed(joystick_tx_frame(65535, 32767, frame_id=3, api_mode=mode))
        f = parse_frame(fd)
        assert isinstance(f, xbee.Tx64) and f.dst64 == xbee.BROADCAST64 and f.frame_id == 3
        assert decode_joystick(f.data) == (65535, 32767)
    f = parse_frame(FrameParser(2).feed(joystick_tx_frame(1, -5, dest16=0x1234))[0])
    assert isinstance(f, xbee.Tx16) and f.dst16 == 0x1234 and decode_joystick(f.data) == (1, -5)
    with pytest.raises(ValueError):
        joystick_tx_frame(0, -32768)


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


def _run_cli(emu: LinkEmulator, *args: str) -> tuple[subprocess.CompletedProcess, list]:
    fb = _open_raw(emu.endpoints["b"])
    got: list = []
    stop = threading.Event()
    th = _reader_thread(fb, got, stop)
    try:
        r = subprocess.run([sys.executable, "-m", "host.joystick", "--port", emu.endpoints["a"], *args],
                           capture_output=True, text=True, timeout=30)
        time.sleep(0.1)
    finally:
        stop.set()
        th.join()
        os.close(fb)
    return r, got


def test_cli_sends_the_trapezoid_through_the_emulated_link() -> None:
    with LinkEmulator(channel=Channel(seed=1)) as emu:
        r, got = _run_cli(emu, "--profile", "trapezoid", "--rate-hz", "200", "--duration", "1.0")
        counters = emu.counters()
    assert r.returncode == 0, r.stderr
    assert f"module {A_ADDR:016X}" in r.stdout and "sent 200" in r.stdout
    rx = [f for f in got if isinstance(f, xbee.Rx64)]
    assert all(f.src64 == A_ADDR and f.options == xbee.RX_OPT_ADDRESS_BROADCAST for f in rx)
    decoded = [decode_joystick(f.data) for f in rx]
    assert [s for s, _ in decoded] == list(range(200))
    assert [v for _, v in decoded] == load_profile("trapezoid", 200.0)[:200].tolist()
    assert counters["a"]["tx_status"] == {0: 200}


def test_cli_csv_profile_tx16_and_api_mode_1(tmp_path: Path) -> None:
    csv = tmp_path / "rec.csv"
    csv.write_text("value_q15\n" + "\n".join(str(v) for v in (0, 1000, -2000, 32767)) + "\n")
    with LinkEmulator(channel=Channel(seed=2), api_mode=1) as emu:
        emu.set_param("b", "MY", 0x0B0B)
        fb = _open_raw(emu.endpoints["b"])
        try:
            r = subprocess.run([sys.executable, "-m", "host.joystick", "--port", emu.endpoints["a"],
                                "--profile", f"csv:{csv}", "--rate-hz", "100", "--dest16", "0B0B", "--repeat", "2",
                                "--baud", "9600"],
                               capture_output=True, text=True, timeout=30)
            time.sleep(0.1)
            data = os.read(fb, 65536)
        finally:
            os.close(fb)
    assert r.returncode == 0, r.stderr
    assert "AP 1" in r.stdout  # the sender asked the module for its API mode
    # TX16 frame: 0x7E + length 2 + (type, id, dst16 2, options, 6-byte payload) + checksum = 15 bytes;
    # 100 frames/s x 18 bytes (a 9-byte version 2 payload) x 10 bits = 18000 baud: more than a
    # 9600-baud port carries
    assert "need about 18000 baud" in r.stderr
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
                          "--duration", "0.5")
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
        return subprocess.run([sys.executable, "-m", "host.joystick", *args], capture_output=True, text=True,
                              timeout=30)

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
