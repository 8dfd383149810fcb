"""Multi-axis joystick profiles (diagonal, L move, hoisting during travel), their scenario keys,
the sender's multi-axis samples through the emulated XBee link, and several js axes read at once.

The checks are independent of the generators' code: the diagonal against cos/sin times the
one-axis trapezoid's output, every axis's travel against the trapezoid's closed-form area
(accel + cruise + decel), the L move's gap and the hoist window in ticks counted from the
arguments."""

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

from hil.profiles import profile_samples
from host import joystick_profiles as jp
from host import wire, xbee
from host.channel import Channel
from host.joystick import (JS_EVENT, JS_EVENT_AXIS, JS_EVENT_INIT, JoystickSender, JsAxisReader,
                           load_profile, parse_axes_map)
from host.link_emulator import LinkEmulator
from host.xbee import FrameParser, parse_frame

B_ADDR = 0x0013A20040A1B202
RATE = 200.0
#: A trapezoid whose corners fall on the 5 ms grid: 1.6 s up, 0.4 s cruise, 0.8 s down.
SHAPE = {"accel_mps2": 0.5, "top_speed_mps": 0.8, "cruise_s": 0.4, "decel_mps2": 1.0}


def closed_form_m(accel_mps2: float, top_speed_mps: float, cruise_s: float, decel_mps2: float) -> float:
    """A trapezoid's travel: the accel triangle, the cruise rectangle and the decel triangle."""
    v = top_speed_mps
    return v * v / (2 * accel_mps2) + v * cruise_s + v * v / (2 * decel_mps2)


def travel_m(q: np.ndarray, rate_hz: float, full_speed_mps: float = 1.0) -> np.ndarray:
    """Each column's travel: sum(v) * dt."""
    return q.astype(float).sum(axis=0) / 32767.0 * full_speed_mps / rate_hz


def rounding_m(n_ticks: int, rate_hz: float, full_speed_mps: float = 1.0) -> float:
    """The most Q15 rounding (half a step a tick) can add to a travel."""
    return n_ticks * 0.5 / 32767.0 * full_speed_mps / rate_hz


# --- profiles ---------------------------------------------------------------------------------

@pytest.mark.parametrize("make", [
    lambda: jp.diagonal(RATE, lead_s=0.3, tail_s=0.2),
    lambda: jp.l_move(RATE, lead_s=0.3, tail_s=0.2),
    lambda: jp.hoist_during_travel(RATE, lead_s=0.3, tail_s=0.2),
])
def test_multi_axis_profiles_are_n_by_3_int16_with_lead_and_tail(make) -> None:
    q = make()
    assert q.ndim == 2 and q.shape[1] == 3 == wire.BUILD_AXES and q.dtype == np.int16
    assert np.all(q[:60] == 0) and np.all(q[-40:] == 0)       # 0.3 s lead, 0.2 s tail at 200 Hz
    assert np.any(q[60] != 0)                                   # the move starts on the first tick after
    assert np.abs(q.astype(int)).max() <= 32767


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 45.0, 90.0, 135.0, -60.0, 200.0])
def test_diagonal_is_cos_and_sin_times_the_one_axis_trapezoid(angle_deg: float) -> None:
    ref = jp.trapezoid(RATE, full_speed_mps=2.0, lead_s=0.1, **SHAPE).astype(float)
    q = jp.diagonal(RATE, angle_deg=angle_deg, full_speed_mps=2.0, lead_s=0.1, **SHAPE)
    assert q.shape == (len(ref), 3)
    a = np.radians(angle_deg)
    # the trapezoid's output was rounded once already: cos times it is within one Q15 step
    assert np.abs(q[:, 0] - np.cos(a) * ref).max() <= 1.0
    assert np.abs(q[:, 1] - np.sin(a) * ref).max() <= 1.0
    assert not np.any(q[:, 2])
    if angle_deg in (0.0,):
        assert not np.any(q[:, 1])
    if angle_deg in (90.0,):
        assert not np.any(q[:, 0]) and np.array_equal(q[:, 1], ref.astype(np.int16))


@pytest.mark.parametrize("angle_deg", [30.0, 45.0, 120.0])
def test_diagonal_travels_the_closed_form_along_each_axis(angle_deg: float) -> None:
    q = jp.diagonal(RATE, angle_deg=angle_deg, **SHAPE)
    d = closed_form_m(**SHAPE)                                  # 0.64 + 0.32 + 0.32 = 1.28 m
    assert d == pytest.approx(1.28)
    a = np.radians(angle_deg)
    got = travel_m(q, RATE)
    tol = rounding_m(len(q), RATE)
    assert abs(got[0] - d * np.cos(a)) <= tol and abs(got[1] - d * np.sin(a)) <= tol and got[2] == 0.0
    assert np.hypot(got[0], got[1]) == pytest.approx(d, abs=2 * tol)
    # a rate whose grid misses the corners: within a tick of the top speed per corner
    q150 = jp.diagonal(150.0, angle_deg=angle_deg, **SHAPE)
    assert np.hypot(*travel_m(q150, 150.0)[:2]) == pytest.approx(d, abs=4 * 0.8 / 150.0)


def test_l_move_second_axis_starts_the_documented_gap_after_the_first() -> None:
    start2_s, lead_s = 0.5, 0.2
    q = jp.l_move(RATE, start2_s=start2_s, lead_s=lead_s, **SHAPE)
    n_move = int(round((0.8 / 0.5 + 0.4 + 0.8 / 1.0) * RATE))  # 2.8 s = 560 ticks
    first, second = np.flatnonzero(q[:, 0]), np.flatnonzero(q[:, 1])
    assert first[0] == 40 and first[-1] == 40 + n_move - 1       # 0.2 s lead
    assert second[0] == 40 + n_move + 100                        # start2_s = 100 ticks after the first's end
    assert second[0] - first[-1] - 1 == int(round(start2_s * RATE))
    assert len(q) == 40 + n_move + 100 + n_move and not np.any(q[:, 2])
    d = closed_form_m(**SHAPE)
    assert np.allclose(travel_m(q, RATE)[:2], [d, d], atol=rounding_m(len(q), RATE))
    # the second leg is the one-axis trapezoid itself, shifted
    assert np.array_equal(q[second[0]:second[0] + n_move, 1], jp.trapezoid(RATE, **SHAPE))


def test_l_move_options_overlap_axes_and_directions() -> None:
    q = jp.l_move(RATE, first_axis=1, second_axis=0, start2_s=-0.3, directions=(1, -1), cruise2_s=1.0, **SHAPE)
    n1, n2 = 560, 560 + 120                                      # the second cruises 0.6 s longer
    assert np.flatnonzero(q[:, 1])[-1] == n1 - 1
    assert np.flatnonzero(q[:, 0])[0] == n1 - 60                 # 0.3 s before the first ends: overlap
    assert np.any((q[:, 0] != 0) & (q[:, 1] != 0))
    assert len(q) == n1 - 60 + n2 and q[:, 0].max() <= 0 and q[:, 1].min() >= 0
    d2 = closed_form_m(0.5, 0.8, 1.0, 1.0)
    assert travel_m(q, RATE)[0] == pytest.approx(-d2, abs=rounding_m(len(q), RATE))


def test_hoist_during_travel_hoists_exactly_in_its_window() -> None:
    q = jp.hoist_during_travel(RATE, hoist_speed_q15=-12000, hoist_start_s=0.4, hoist_duration_s=1.25,
                               lead_s=0.5, tail_s=0.1, **SHAPE)
    window = np.zeros(len(q), bool)
    window[100 + 80:100 + 80 + 250] = True                       # lead 0.5 s + start 0.4 s, 1.25 s long
    assert np.array_equal(q[:, 2] != 0, window) and set(q[window, 2]) == {-12000}
    assert np.array_equal(q[:, 0], jp.trapezoid(RATE, lead_s=0.5, tail_s=0.1, **SHAPE))
    assert not np.any(q[:, 1])
    assert travel_m(q, RATE)[0] == pytest.approx(closed_form_m(**SHAPE), abs=rounding_m(len(q), RATE))
    tr = jp.hoist_during_travel(RATE, travel_axis=1)
    assert not np.any(tr[:, 0]) and np.any(tr[:, 1]) and np.any(tr[:, 2])


@pytest.mark.parametrize("call, match", [
    (lambda: jp.diagonal(RATE, angle_deg=400.0), "angle_deg"),
    (lambda: jp.diagonal(RATE, lead_s=-1.0), "lead_s"),
    (lambda: jp.diagonal(RATE, accel_mps2=0.0), "accel_mps2"),
    (lambda: jp.l_move(RATE, first_axis=1, second_axis=1), "differ"),
    (lambda: jp.l_move(RATE, second_axis=3), "second_axis"),
    (lambda: jp.l_move(RATE, start2_s=-10.0), "start2_s"),
    (lambda: jp.l_move(RATE, directions=(1, 2)), "directions"),
    (lambda: jp.hoist_during_travel(RATE, travel_axis=2), "travel_axis"),
    (lambda: jp.hoist_during_travel(RATE, hoist_speed_q15=0), "hoist_speed_q15"),
    (lambda: jp.hoist_during_travel(RATE, hoist_start_s=2.0, hoist_duration_s=1.0), "hoist window ends"),
    (lambda: jp.hoist_during_travel(RATE, hoist_duration_s=0.0), "hoist_duration_s"),
])
def test_profile_errors_name_the_argument(call, match: str) -> None:
    with pytest.raises(ValueError, match=match) as exc:
        call()
    assert "\n" not in str(exc.value)


def test_csv_with_axis_columns_gives_three_axes(tmp_path: Path) -> None:
    p = tmp_path / "xy.csv"
    p.write_text("t_s,bridge_q15,trolley_q15\n0,100,-200\n0.01,0,300\n0.02,0,0\n")
    assert jp.from_csv(p, RATE).tolist() == [[100, -200, 0], [100, -200, 0], [0, 300, 0], [0, 300, 0], [0, 0, 0]]
    p.write_text("t_s,bridge_mps,trolley_mps,hoist_mps\n0,0.5,0.25,-1\n0.005,0,0,0\n")
    assert jp.from_csv(p, RATE, full_speed_mps=1.0).tolist() == [[16384, 8192, -32767], [0, 0, 0]]
    for header in ("t_s,trolley_mps,bridge_mps", "t_s,bridge_mps,trolley_q15"):
        p.write_text(header + "\n0,1,2\n")
        with pytest.raises(ValueError, match="header"):
            jp.from_csv(p, RATE)
    p.write_text("t_s,bridge_q15,trolley_q15\n0,1,2\n0.01,1\n")
    with pytest.raises(ValueError, match="line 3: expected 3 columns"):
        jp.from_csv(p, RATE)


# --- load_profile and the scenario keys -------------------------------------------------------

def test_load_profile_multi_axis_specs() -> None:
    assert np.array_equal(load_profile("diagonal", RATE), jp.diagonal(RATE, tail_s=0.5))
    assert np.array_equal(load_profile("diagonal:30", RATE), jp.diagonal(RATE, angle_deg=30.0, tail_s=0.5))
    assert np.array_equal(load_profile("l", RATE), jp.l_move(RATE, tail_s=0.5))
    assert np.array_equal(load_profile("hoist-travel", RATE), jp.hoist_during_travel(RATE, tail_s=0.5))
    assert load_profile("trapezoid", RATE).ndim == 1 and load_profile("taps", RATE).ndim == 1


@pytest.mark.parametrize("spec, match", [
    ("diagonal:abc", "angle 'abc'"), ("diagonal:999", "angle_deg"), ("l:3", "want trapezoid"),
    ("hoist", "want trapezoid"), ("", "want trapezoid"), ("Diagonal", "want trapezoid"),
])
def test_load_profile_bad_specs_are_one_line_errors(spec: str, match: str) -> None:
    with pytest.raises(ValueError, match=match) as exc:
        load_profile(spec, RATE)
    assert "\n" not in str(exc.value)


def test_scenario_multi_axis_profiles() -> None:
    n, tick = 1400, 0.005
    d = profile_samples({"profile": "diagonal", "angle_deg": 30.0, "start_s": 0.2, "accel_mps2": 0.5,
                         "speed_mps": 0.8, "cruise_s": 0.4, "decel_mps2": 1.0}, n, tick, 2.0)
    ref = jp.diagonal(RATE, angle_deg=30.0, lead_s=0.2, full_speed_mps=2.0, **SHAPE)
    assert d.shape == (n, 3) and np.array_equal(d[:len(ref)], ref) and not np.any(d[len(ref):])
    lm = profile_samples({"profile": "l", "start_s": 0.0, "start2_s": 0.25, "first_axis": 1, "second_axis": 0,
                          "directions": [-1, 1]}, n, tick, 1.0)
    ref = jp.l_move(RATE, start2_s=0.25, first_axis=1, second_axis=0, directions=(-1, 1))
    assert lm.shape == (n, 3) and len(ref) == 550 + 50 + 550
    assert np.array_equal(lm[:len(ref)], ref) and not np.any(lm[len(ref):])
    h = profile_samples({"profile": "hoist-travel", "start_s": 0.5, "hoist_value": -0.25,
                         "hoist_start_s": 0.25, "hoist_duration_s": 0.5}, n, tick, 1.0)
    assert h.shape == (n, 3) and set(np.flatnonzero(h[:, 2])) == set(range(150, 250))
    assert set(h[:, 2]) == {0, -8192}
    # the one-axis profiles keep returning 1-D arrays
    assert profile_samples({"profile": "trapezoid"}, n, tick, 1.0).shape == (n,)
    assert profile_samples({"profile": "taps"}, n, tick, 1.0).shape == (n,)


@pytest.mark.parametrize("spec, match", [
    ({"profile": "diagonal", "direction": 1}, "unknown key"),
    ({"profile": "l", "directions": 1}, "directions"),
    ({"profile": "hoist-travel", "hoist_value": 0.0}, "hoist_value"),
    ({"profile": "hoist-travel", "hoist_value": 1.5}, "hoist_value"),
    ({"profile": "l", "start_s": 0.5}, "longer than the run"),
])
def test_scenario_multi_axis_errors(spec: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        profile_samples(spec, 1000, 0.005, 1.0)


# --- through the emulated link ----------------------------------------------------------------

def _open_raw(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    return fd


def _collect(emu: LinkEmulator, fd: int, want_rx: int, timeout_s: float = 30.0) -> list:
    """Frames module B puts out: until ``want_rx`` RX64 frames came, the link idle and nothing
    more for 0.3 s (or ``timeout_s``)."""
    parser, got = FrameParser(api_mode=2), []
    deadline = time.monotonic() + timeout_s
    quiet_since = time.monotonic()
    while time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            got.extend(parse_frame(f) for f in parser.feed(os.read(fd, 65536)))
            quiet_since = time.monotonic()
        elif (sum(isinstance(f, xbee.Rx64) for f in got) >= want_rx and emu.wait_idle(0.0)
              and time.monotonic() - quiet_since > 0.3):
            break
    return got


def test_sender_sends_a_3_axis_profile_through_the_emulated_link() -> None:
    prof = jp.hoist_during_travel(RATE, hoist_speed_q15=-9000, hoist_start_s=0.1, hoist_duration_s=0.2)[:150]
    assert np.any(prof[:, 2]) and np.any(prof[:, 0])              # both axes move in this slice
    with LinkEmulator(channel=Channel(seed=4)) as emu:
        fb = _open_raw(emu.endpoints["b"])
        try:
            sender = JoystickSender(emu.endpoints["a"], dest64=B_ADDR, session=7)
            try:
                sender.run(prof, RATE)
                sender.run(prof[:20, :2], RATE)                  # two-axis samples
                sender.run(prof[:10, 0], RATE)                   # a 1-D array: one-axis samples
                sender.drain()
                with pytest.raises(ValueError, match="shape"):
                    sender.run(np.zeros((3, 9), np.int16), RATE)
            finally:
                sender.close()
            got = _collect(emu, fb, want_rx=180)
        finally:
            os.close(fb)
        counters = emu.counters()
    samples = [wire.decode_joystick_sample(f.data) for f in got if isinstance(f, xbee.Rx64)]
    assert [s.seq for s in samples] == list(range(180)) and {s.session for s in samples} == {7}
    assert [s.values for s in samples[:150]] == [tuple(r) for r in prof.tolist()]
    assert [s.values for s in samples[150:170]] == [tuple(r) for r in prof[:20, :2].tolist()]
    assert [s.values for s in samples[170:]] == [(int(v),) for v in prof[:10, 0]]
    assert counters["a"]["tx_status"] == {0: 180} and sender.counters.sent == 180


def test_cli_sends_the_diagonal_through_the_emulated_link(tmp_path: Path) -> None:
    with LinkEmulator(channel=Channel(seed=5)) as emu:
        fb = _open_raw(emu.endpoints["b"])
        try:
            r = subprocess.run([sys.executable, "-m", "host.joystick", "--port", emu.endpoints["a"],
                                "--profile", "diagonal:30", "--rate-hz", "200", "--duration", "0.5",
                                "--dest64", f"{B_ADDR:016X}", "--pairing", str(tmp_path / "p.json")],
                               capture_output=True, text=True, timeout=60)
            got = _collect(emu, fb, want_rx=100)
        finally:
            os.close(fb)
    assert r.returncode == 0, r.stderr
    vals = [wire.decode_joystick_sample(f.data).values for f in got if isinstance(f, xbee.Rx64)]
    assert vals == [tuple(v) for v in load_profile("diagonal:30", 200.0)[:100].tolist()]
    assert all(len(v) == 3 for v in vals) and any(v[0] and v[1] for v in vals)


# --- several axes of a js device ----------------------------------------------------------------

def test_axes_map_parsing() -> None:
    assert parse_axes_map("0,1") == ([0, 1], [False, False])
    assert parse_axes_map(" 3 ,0i,5") == ([3, 0, 5], [False, True, False])
    for bad, match in (("0,x", "'x'"), ("0,0", "twice"), ("256", "0..255"), (",".join(["1"] * 9), "1..8"), ("", "''")):
        with pytest.raises(ValueError, match=match):
            parse_axes_map(bad)


def test_js_reader_follows_several_axes() -> None:
    r_fd, w_fd = os.pipe()
    reader = JsAxisReader(f"/proc/self/fd/{r_fd}", axis=[3, 0], invert=[False, True])
    try:
        os.write(w_fd, JS_EVENT.pack(0, 50, JS_EVENT_AXIS | JS_EVENT_INIT, 0)
                 + JS_EVENT.pack(1, 111, JS_EVENT_AXIS, 1) + JS_EVENT.pack(2, -222, JS_EVENT_AXIS, 3)[:3])
        os.write(w_fd, JS_EVENT.pack(2, -222, JS_EVENT_AXIS, 3)[3:] + JS_EVENT.pack(3, -32768, JS_EVENT_AXIS, 0))
        os.close(w_fd)
        assert reader.eof.wait(2.0)
        assert reader.values_q15 == (-222, 32767) and reader.value_q15 == -222 and reader.events == 3
    finally:
        reader.close()
        os.close(r_fd)
    with pytest.raises(ValueError, match="twice"):
        JsAxisReader("/dev/null", axis=[1, 1])


def test_cli_device_with_axes_sends_several_axes(tmp_path: Path) -> None:
    fifo = tmp_path / "js0"
    os.mkfifo(fifo)
    events = [JS_EVENT.pack(0, 1000, JS_EVENT_AXIS | JS_EVENT_INIT, 0),
              JS_EVENT.pack(0, 2000, JS_EVENT_AXIS | JS_EVENT_INIT, 1),
              JS_EVENT.pack(0, 3000, JS_EVENT_AXIS | JS_EVENT_INIT, 3)]

    def writer() -> None:
        with open(fifo, "wb") as f:
            f.write(b"".join(events))
            f.flush()
            time.sleep(1.0)

    th = threading.Thread(target=writer, daemon=True)
    th.start()
    with LinkEmulator(channel=Channel(seed=6)) as emu:
        fb = _open_raw(emu.endpoints["b"])
        try:
            r = subprocess.run([sys.executable, "-m", "host.joystick", "--port", emu.endpoints["a"],
                                "--device", str(fifo), "--axes", "0,1i,3", "--rate-hz", "100", "--duration", "0.5",
                                "--dest64", f"{B_ADDR:016X}", "--pairing", str(tmp_path / "p.json")],
                               capture_output=True, text=True, timeout=60)
            got = _collect(emu, fb, want_rx=50)
        finally:
            os.close(fb)
    th.join()
    assert r.returncode == 0, r.stderr
    vals = [wire.decode_joystick_sample(f.data).values for f in got if isinstance(f, xbee.Rx64)]
    assert len(vals) == 50 and all(len(v) == 3 for v in vals)
    assert set(vals) <= {(0, 0, 0), (1000, -2000, 3000)} and vals[-1] == (1000, -2000, 3000)


def test_cli_axes_errors(tmp_path: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "host.joystick", "--port", "/dev/null", "--dest64",
                               f"{B_ADDR:016X}", "--pairing", str(tmp_path / "p.json"), *args],
                              capture_output=True, text=True, timeout=30)

    for args, match in ((("--device", "/dev/null", "--axes", "0,0"), "twice"),
                        (("--device", "/dev/null", "--axes", "0", "--axis", "1"), "--axes with --axis"),
                        (("--axes", "0,1"), "needs --device"),
                        (("--profile", "diagonal:x"), "angle")):
        r = run(*args)
        assert r.returncode == 2 and match in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)


@pytest.mark.parametrize("name", ["host.joystick_profiles", "host.joystick"])
def test_docstring_examples(name: str) -> None:
    import doctest
    import importlib

    res = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
