"""The two-module XBee emulator: AT commands, addressing, serial timing, remote AT,
malformed-frame floods (in-process and through a pty), the command line."""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import time
import tty

import numpy as np
import pytest

from host import xbee
from host.channel import Channel
from host.link_emulator import LinkEmulator, XBeeModule, XBeePair, baud_of
from host.xbee import FrameParser, encode_frame, parse_frame
from host.link.uart import RX_16550

B_ADDR = 0x0013A20040A1B202


def frames_of(data: bytes, mode: int = 2) -> list:
    return [parse_frame(f) for f in FrameParser(api_mode=mode).feed(data)]


def at(pair: XBeePair, side: str, cmd: str, param: bytes = b"", t: float = 0.0, fid: int = 1,
       queued: bool = False) -> xbee.AtResponse:
    m = pair.module(side)
    pair.write(side, encode_frame(xbee.AtCommand(fid, cmd.encode(), param, queued).to_bytes(), m.api_mode), t)
    [resp] = frames_of(pair.read(side, t + 0.05), m.api_mode)
    assert isinstance(resp, xbee.AtResponse) and resp.frame_id == fid
    return resp


def test_at_parameters_read_and_set() -> None:
    pair = XBeePair(api_mode=2)
    t = 0.0
    for name in ("AP", "HV", "VR", "SH", "SL", "MY", "DL", "NI", "CE", "CH", "ID", "BD", "RR"):
        r = at(pair, "a", name, t=t)
        assert r.status == xbee.AT_OK and r.value, name
        t += 0.1
    assert at(pair, "a", "HV", t=t).value[0] == 0x17          # S1 hardware
    assert not at(pair, "a", "VR", t=t + 0.1).value.hex().startswith("8")  # 802.15.4 firmware
    assert at(pair, "a", "AP", t=t + 0.2).value == b"\x02"
    assert at(pair, "b", "SL", t=t + 0.3).value == (B_ADDR & 0xFFFFFFFF).to_bytes(4, "big")
    assert at(pair, "a", "MY", t=t + 0.4).value == b"\xff\xfe"
    t += 1
    for name, value in (("MY", b"\x12\x34"), ("DL", b"\x00\x00\xbe\xef"), ("NI", b"CRANE"), ("CE", b"\x01"),
                        ("CH", b"\x0f"), ("ID", b"\x11\x11"), ("RR", b"\x02"), ("SH", b"\x00\x13\xa2\x01")):
        assert at(pair, "a", name, value, t=t).status == xbee.AT_OK
        assert at(pair, "a", name, t=t + 0.05, fid=2).value.lstrip(b"\x00") == value.lstrip(b"\x00"), name
        t += 0.1
    for name in ("WR", "AC"):
        assert at(pair, "a", name, t=t).status == xbee.AT_OK
        t += 0.1
    assert at(pair, "a", "ZZ", t=t).status == xbee.AT_INVALID_COMMAND
    assert at(pair, "a", "CH", b"\x05", t=t + 0.1).status == xbee.AT_INVALID_PARAMETER
    assert at(pair, "a", "AP", b"\x00", t=t + 0.2).status == xbee.AT_INVALID_PARAMETER
    assert at(pair, "a", "NI", b"x" * 21, t=t + 0.3).status == xbee.AT_INVALID_PARAMETER
    assert at(pair, "a", "DB", b"\x01", t=t + 0.4).status == xbee.AT_INVALID_PARAMETER
    assert pair.a.counters.at_errors == 5


def test_queued_at_applies_on_ac() -> None:
    pair = XBeePair()
    assert at(pair, "a", "ID", b"\x22\x22", queued=True).status == xbee.AT_OK
    assert at(pair, "a", "ID", t=0.1).value == b"\x22\x22"  # an 0x08 command applies queued values first
    pair2 = XBeePair()
    at(pair2, "a", "ID", b"\x22\x22", queued=True)
    assert at(pair2, "a", "ID", t=0.1, queued=True).value == b"\x33\x32"  # still queued
    at(pair2, "a", "AC", t=0.2, queued=True)
    assert at(pair2, "a", "ID", t=0.3, queued=True).value == b"\x22\x22"


def test_ap_change_switches_framing_after_the_response() -> None:
    pair = XBeePair(api_mode=2)
    assert at(pair, "a", "AP", b"\x01").status == xbee.AT_OK
    assert pair.a.api_mode == 1
    assert at(pair, "a", "AP", t=0.1).value == b"\x01"  # sent and answered in mode 1 now


#: What the modules' UART really runs at for BD 7 and BD 3 (16 MHz / (16 x 9), / (16 x 104)).
REAL_115200, REAL_9600 = 16e6 / (16 * 9), 16e6 / (16 * 104)


def test_unicast_64_serial_and_air_timing_exact() -> None:
    """Frame in from the PC at 115200 8N2 into module A's UART at its real 111,111 baud, channel
    outcome, frame out of module B (8N1 at 111,111) to the board at 111,111: bytes appear
    exactly when due (each when its receiver is done with it: the end of the module's frame,
    the board's stop-bit sample, RX_16550)."""
    pair = XBeePair(channel=Channel(seed=3), api_mode=1)
    twin = Channel(seed=3)  # same seed, same draws: an independent replay of the channel
    tx = encode_frame(xbee.Tx64(7, B_ADDR, 0, b"J12345").to_bytes(), 1)
    host_char = 11 / 115200  # the PC's character: start, 8 data, 2 stop bits
    bt = 10 / REAL_115200    # the module's character and frame: 90 us
    pair.write("a", tx, 0.0)
    t_in = (len(tx) - 1) * host_char + bt  # last byte in: the end of the module's frame of it
    o = twin.transmit(6, t_in, src_addr_len=8, dst_addr_len=8, dst="b")
    rx = encode_frame(xbee.Rx64(0x0013A20040A1B201, 40, 0, b"J12345").to_bytes(), 1)
    t_rx0 = o.deliveries_s[0]
    due = RX_16550.rearm_bits / REAL_115200  # the board's UART1 delivers at its stop sample
    assert pair.read("b", t_rx0 + due * 0.999) == b""
    got = pair.read("b", t_rx0 + 2 * bt + due * 1.0001)
    assert got == rx[:3]
    got += pair.read("b", t_rx0 + (len(rx) - 1) * bt + due + 1e-9)
    assert got == rx
    st = encode_frame(xbee.TxStatus(7, 0).to_bytes(), 1)
    pair = XBeePair(channel=Channel(seed=3), api_mode=1)  # a fresh run: time only goes forward
    pair.write("a", tx, 0.0)
    t_st = o.t_done_s + (len(st) - 1) * bt + 10 / 115200  # the PC's UART frame of the last byte
    assert pair.read("a", t_st - 1e-7) == st[:-1]
    assert pair.read("a", t_st + 1e-9) == st[-1:]
    c = pair.counters()
    assert c["a"]["framing_errors"] == 0 and c["a"]["host"]["framing_errors"] == 0


def test_baud_rate_sets_byte_time() -> None:
    assert baud_of(3) == 9600 and baud_of(7) == 115200 and baud_of(0x1C200) == 115200
    with pytest.raises(ValueError, match="BD"):
        baud_of(8)
    # A PC whose port runs at the module's real 9615 baud, 8N2 (at 9600 its receiver, slower
    # than the module, would lose every second byte of the answer: tests/host/test_link_uart_rates.py)
    pair = XBeePair(bd=3, a_baud=REAL_9600)
    assert pair.a.baud == 9600 and pair.a.real_baud == pytest.approx(9615.38, abs=0.01)
    tx = encode_frame(xbee.AtCommand(1, b"VR").to_bytes(), 2)
    pair.write("a", tx, 0.0)
    resp = encode_frame(xbee.AtResponse(1, b"VR", 0, b"\x10\xef").to_bytes(), 2)
    # the PC sends 11 bits a byte, the module answers 8N1: 10 bits, 1.04 ms a byte
    bt = 10 / REAL_9600
    t_done = (len(tx) - 1) * 11 / REAL_9600 + bt + len(resp) * bt
    assert pair.read("a", t_done - 1e-6) == resp[:-1]
    assert pair.read("a", t_done + 1e-9) == resp[-1:]

def test_rx16_when_sender_has_a_16bit_address_and_tx16_unicast() -> None:
    pair = XBeePair(api_mode=2)
    pair.set_param("a", "MY", 0x0A0A)
    pair.set_param("b", "MY", 0x0B0B)
    pair.write("a", encode_frame(xbee.Tx16(1, 0x0B0B, 0, b"hey").to_bytes(), 2), 0.0)
    out_b = frames_of(pair.read("b", 0.05))
    assert out_b == [xbee.Rx16(0x0A0A, 40, 0, b"hey")]
    assert frames_of(pair.read("a", 0.05)) == [xbee.TxStatus(1, 0)]
    # broadcast TX16: RX with the address-broadcast option bit
    pair.write("a", encode_frame(xbee.Tx16(2, 0xFFFF, 0, b"all").to_bytes(), 2), 0.1)
    assert frames_of(pair.read("b", 0.2)) == [xbee.Rx16(0x0A0A, 40, xbee.RX_OPT_ADDRESS_BROADCAST, b"all")]


def test_tx_to_nobody_or_other_channel_gets_no_ack() -> None:
    pair = XBeePair()
    pair.write("a", encode_frame(xbee.Tx64(1, 0x1122334455667788, 0, b"x").to_bytes(), 2), 0.0)
    assert frames_of(pair.read("a", 0.1)) == [xbee.TxStatus(1, xbee.TX_STATUS_NO_ACK)]
    assert pair.channel.counters.attempts == 4 and pair.channel.counters.no_receiver == 4
    assert pair.read("b", 0.1) == b""
    pair.set_param("b", "CH", 0x0D)
    pair.write("a", encode_frame(xbee.Tx64(2, B_ADDR, 0, b"x").to_bytes(), 2), 0.2)
    assert frames_of(pair.read("a", 0.3)) == [xbee.TxStatus(2, xbee.TX_STATUS_NO_ACK)]
    assert int.from_bytes(at(pair, "a", "EA", t=0.4).value, "big") == 2  # ACK failures counted


def test_oversize_payload_and_frame_id_zero() -> None:
    pair = XBeePair()
    pair.write("a", encode_frame(xbee.Tx64(5, B_ADDR, 0, bytes(101)).to_bytes(), 2), 0.0)
    assert frames_of(pair.read("a", 0.1)) == [xbee.TxStatus(5, xbee.TX_STATUS_PAYLOAD_TOO_LARGE)]
    pair.write("a", encode_frame(xbee.Tx64(0, B_ADDR, 0, b"quiet").to_bytes(), 2), 0.2)
    assert pair.read("a", 0.3) == b""  # frame id 0: no status
    assert [f.data for f in frames_of(pair.read("b", 0.3))] == [b"quiet"]


def test_remote_at_to_the_peer() -> None:
    pair = XBeePair()
    req = xbee.RemoteAtCommand(9, B_ADDR, 0xFFFE, 0x02, b"SH")
    pair.write("a", encode_frame(req.to_bytes(), 2), 0.0)
    [r] = frames_of(pair.read("a", 0.1))
    assert r == xbee.RemoteAtResponse(9, B_ADDR, 0xFFFE, b"SH", 0, b"\x00\x13\xa2\x00")
    # a remote set really changes the peer
    pair.write("a", encode_frame(xbee.RemoteAtCommand(10, B_ADDR, 0xFFFE, 2, b"NI", b"PEER").to_bytes(), 2), 0.2)
    assert frames_of(pair.read("a", 0.3))[0].status == 0
    assert pair.b.params["NI"] == b"PEER"
    # unknown address: transmission failure status 4
    pair.write("a", encode_frame(xbee.RemoteAtCommand(11, 0x42, 0xFFFE, 0, b"SH").to_bytes(), 2), 0.4)
    assert frames_of(pair.read("a", 0.5))[0].status == xbee.AT_TX_FAILURE


def test_lossy_channel_tx_status_and_counters() -> None:
    pair = XBeePair(channel=Channel(seed=2, loss=0.5))
    n = 200
    for i in range(n):
        pair.write("a", encode_frame(xbee.Tx64(i % 255 + 1, B_ADDR, 0, bytes([i])).to_bytes(), 2), i * 0.02)
    st = [f.status for f in frames_of(pair.read("a", n * 0.02 + 1))]
    rx = frames_of(pair.read("b", n * 0.02 + 1))
    c = pair.counters()
    assert len(st) == n and set(st) <= {0, 1}
    assert c["a"]["tx_status"].get(0, 0) == st.count(0)
    assert c["channel"]["delivered"] == len(rx) == c["b"]["rx_frames"]
    assert c["channel"]["retries"] > 0
    # every frame that reported OK was delivered (ACK only after a delivery); dedupe keeps one copy
    assert len(rx) >= st.count(0) and len({f.data for f in rx}) == len(rx)


def _flood(rng: np.random.Generator, mode: int) -> bytes:
    parts = [rng.integers(0, 256, 20000, dtype=np.uint8).tobytes()]
    good = encode_frame(xbee.Tx64(1, B_ADDR, 0, b"\x7e\x7dzz").to_bytes(), mode)
    for _ in range(200):
        kind = int(rng.integers(0, 4))
        if kind == 0:  # truncated
            parts.append(good[: int(rng.integers(1, len(good)))])
        elif kind == 1:  # bad checksum
            b = bytearray(good)
            b[-1] ^= 0x5A
            parts.append(bytes(b))
        elif kind == 2:  # huge length
            parts.append(bytes([0x7E, int(rng.integers(0x81, 256)), int(rng.integers(0, 256))]))
        else:
            parts.append(rng.integers(0, 256, int(rng.integers(1, 50)), dtype=np.uint8).tobytes())
    return b"".join(parts)


@pytest.mark.parametrize("mode", [1, 2])
def test_malformed_flood_in_process(mode: int) -> None:
    pair = XBeePair(channel=Channel(seed=1), api_mode=mode)
    pair.write("a", _flood(np.random.default_rng(mode), mode), 0.0)
    t = 5.0
    pair.read("a", t), pair.read("b", t)
    before = pair.counters()["a"]["parser"]
    assert before["bytes_discarded"] > 10000
    assert before["bad_checksum"] > 50 and before["bad_length"] > 10
    # valid frames after the flood still go through (a short idle line first in mode 1 is not needed)
    payloads = [bytes([0x4A, i, 0x7E, 0x11]) for i in range(20)]
    for i, p in enumerate(payloads):
        pair.write("a", encode_frame(xbee.Tx64(0, B_ADDR, 0, p).to_bytes(), mode), t + i * 0.01)
    got = [f.data for f in frames_of(pair.read("b", t + 1.0), mode) if isinstance(f, xbee.Rx64)]
    assert got[-20:] == payloads


def _open_raw(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    return fd


def _read_until(fd: int, want: int, timeout_s: float = 3.0, mode: int = 2) -> list:
    p = FrameParser(api_mode=mode)
    got: list = []
    end = time.monotonic() + timeout_s
    while len(got) < want and time.monotonic() < end:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            got += [parse_frame(f) for f in p.feed(os.read(fd, 65536))]
    return got


def test_flood_through_a_pty_then_frames_still_delivered() -> None:
    with LinkEmulator(channel=Channel(seed=4)) as emu:
        fa, fb = _open_raw(emu.endpoints["a"]), _open_raw(emu.endpoints["b"])
        try:
            flood = _flood(np.random.default_rng(7), 2)
            view = memoryview(flood)
            while view:
                _, w, _ = select.select([], [fa], [], 1.0)
                n = os.write(fa, view[:4096])
                view = view[n:]
            # the module digests the flood at 115200 baud (about 2 s for ~24 kB): wait for it
            time.sleep(len(flood) * 10 / 115200 + 0.2)
            payloads = [bytes([0x4A, i]) for i in range(10)]
            for p in payloads:
                os.write(fa, encode_frame(xbee.Tx64(0, B_ADDR, 0, p).to_bytes(), 2))
            got = [f.data for f in _read_until(fb, 10) if isinstance(f, xbee.Rx64)]
            assert got[-10:] == payloads
            c = emu.counters()
            assert c["a"]["parser"]["bytes_discarded"] > 10000 and c["a"]["parser"]["bad_checksum"] > 0
        finally:
            os.close(fa), os.close(fb)


def _start_cli(*args: str) -> tuple[subprocess.Popen, dict[str, str]]:
    proc = subprocess.Popen([sys.executable, "-m", "host.link_emulator", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    eps = {}
    assert proc.stdout is not None
    while len(eps) < 2:
        line = proc.stdout.readline()
        assert line, proc.stderr.read() if proc.stderr else "no output"
        if line.startswith("module "):
            side, ep = line[len("module "):].split(": ", 1)
            eps[side.lower()] = ep.strip()
    return proc, eps


def test_cli_pty_and_tcp_server_then_counters_at_exit() -> None:
    proc, eps = _start_cli("--a", "tcp-server:0", "--b", "pty", "--seed", "5", "--api-mode", "1")
    try:
        assert eps["b"].startswith("/dev/pts/") and eps["a"].startswith("tcp-server:127.0.0.1:")
        port = int(eps["a"].rsplit(":", 1)[1])
        s = socket.create_connection(("127.0.0.1", port), timeout=2)
        fb = _open_raw(eps["b"])
        s.sendall(encode_frame(xbee.Tx64(3, B_ADDR, 0, b"over tcp").to_bytes(), 1))
        [rx] = _read_until(fb, 1, mode=1)
        assert rx == xbee.Rx64(0x0013A20040A1B201, 40, 0, b"over tcp")
        s.settimeout(2)
        st = b""
        while len(st) < 7:
            st += s.recv(64)
        assert frames_of(st, 1) == [xbee.TxStatus(3, 0)]
        s.close(), os.close(fb)
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    [line] = [ln for ln in out.splitlines() if ln.startswith("counters ")]
    c = json.loads(line[len("counters "):])
    assert c["channel"]["delivered"] == 1 and c["b"]["rx_frames"] == 1 and c["a"]["tx_requests"] == 1


def test_cli_duration_and_bad_arguments() -> None:
    r = subprocess.run([sys.executable, "-m", "host.link_emulator", "--duration", "0.2", "--burst", "0.1,3"],
                       capture_output=True, text=True, timeout=20)
    assert r.returncode == 0 and "module A: /dev/pts/" in r.stdout and "counters " in r.stdout
    r = subprocess.run([sys.executable, "-m", "host.link_emulator", "--loss", "2"],
                       capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and "loss" in r.stderr
    r = subprocess.run([sys.executable, "-m", "host.link_emulator", "--a", "serial:x"],
                       capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and "serial:x" in r.stderr
    # a TCP client's host that does not resolve is bad input at once (a server not up yet is retried)
    r = subprocess.run([sys.executable, "-m", "host.link_emulator", "--duration", "5", "--a",
                        "tcp-client:no-such-host.invalid:4444"], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and "cannot resolve host 'no-such-host.invalid'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    for bad, word in ((["--burst", "abc"], "--burst"), (["--burst", "0.1"], "--burst"),
                      (["--ge", "0.1,0.2", "--burst", "0.1,2"], "only one"), (["--my", "zz,1"], "--my")):
        r = subprocess.run([sys.executable, "-m", "host.link_emulator", "--duration", "0.1", *bad],
                           capture_output=True, text=True, timeout=20)
        assert r.returncode == 2 and word in r.stderr, (bad, r.stderr)


def test_module_rejects_bad_construction() -> None:
    with pytest.raises(ValueError, match="side"):
        XBeeModule("c")
    with pytest.raises(ValueError, match="api_mode"):
        XBeePair(api_mode=3)
    with pytest.raises(ValueError, match="MY"):
        XBeePair().set_param("a", "MY", 0x10000)


def test_fr_answers_then_modem_status_and_re_restores_defaults() -> None:
    pair = XBeePair()
    pair.write("a", encode_frame(xbee.AtCommand(1, b"FR").to_bytes(), 2), 0.0)
    assert frames_of(pair.read("a", 0.05)) == [xbee.AtResponse(1, b"FR", 0)]
    assert frames_of(pair.read("a", 0.2)) == [xbee.ModemStatus(xbee.MODEM_WATCHDOG_RESET)]
    assert at(pair, "a", "CH", b"\x14", t=0.3).status == 0
    assert at(pair, "a", "RE", t=0.4).status == 0
    assert at(pair, "a", "CH", t=0.5).value == b"\x0c"


def test_tcp_client_endpoint_connects_to_a_server_like_qemu() -> None:
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]
    with LinkEmulator(a=f"tcp-client:127.0.0.1:{port}", channel=Channel(seed=1)) as emu:
        srv.settimeout(3)
        conn, _ = srv.accept()
        fb = _open_raw(emu.endpoints["b"])
        try:
            os.write(fb, encode_frame(xbee.Tx64(0, 0x0013A20040A1B201, 0, b"to the guest").to_bytes(), 2))
            conn.settimeout(3)
            data = b""
            while not frames_of(data):
                data += conn.recv(256)
            assert frames_of(data) == [xbee.Rx64(B_ADDR, 40, 0, b"to the guest")]
        finally:
            os.close(fb), conn.close(), srv.close()


def test_open_endpoint_attaches_to_an_existing_pty() -> None:
    master, slave = os.openpty()  # stands in for a board's radio pty
    try:
        with LinkEmulator(b=f"open:{os.ttyname(slave)}", channel=Channel(seed=1)) as emu:
            assert emu.endpoints["b"] == f"open:{os.ttyname(slave)}"
            fa = _open_raw(emu.endpoints["a"])
            try:
                os.write(fa, encode_frame(xbee.Tx64(0, B_ADDR, 0, b"to the board").to_bytes(), 2))
                data = b""
                end = time.monotonic() + 3
                while not frames_of(data) and time.monotonic() < end:
                    if select.select([master], [], [], 0.05)[0]:
                        data += os.read(master, 256)
                assert frames_of(data) == [xbee.Rx64(0x0013A20040A1B201, 40, 0, b"to the board")]
            finally:
                os.close(fa)
    finally:
        os.close(master), os.close(slave)
    with pytest.raises(ValueError, match="open:/nonexistent"):
        LinkEmulator(b="open:/nonexistent/tty")


def test_bd_change_answers_at_the_old_rate_then_uses_the_new_one() -> None:
    """The answer to BD 3 goes out at the old rate (8N1 at 111,111) and the PC, which opens its
    port at the rate BD names, reads it at 115200; then the module runs at 9615 (BD 3) and the
    PC, reopened at that real rate, talks to it there."""
    pair = XBeePair(bd=7)
    req = encode_frame(xbee.AtCommand(1, b"BD", b"\x03").to_bytes(), 2)
    pair.write("a", req, 0.0)
    resp = encode_frame(xbee.AtResponse(1, b"BD", 0).to_bytes(), 2)
    fast, slow = 10 / REAL_115200, 10 / REAL_9600
    t_resp = (len(req) - 1) * 11 / 115200 + len(resp) * fast + 10 / 115200
    assert pair.read("a", t_resp + 1e-9) == resp  # the answer still at 115200 baud
    assert pair.a.baud == 9600
    pair.set_host("a", baud=REAL_9600)
    q = encode_frame(xbee.AtCommand(2, b"BD").to_bytes(), 2)
    pair.write("a", q, 1.0)
    r2 = encode_frame(xbee.AtResponse(2, b"BD", 0, b"\x00\x00\x00\x03").to_bytes(), 2)
    t2 = 1.0 + (len(q) - 1) * 11 / REAL_9600 + (len(r2) + 1) * slow
    assert pair.read("a", t2 - slow / 2) == r2[:-1]
    assert pair.read("a", t2 + 1e-9) == r2[-1:]
    c = pair.counters()["a"]
    assert c["framing_errors"] == 0 and c["host"]["framing_errors"] == 0


def test_time_must_not_go_back() -> None:
    pair = XBeePair()
    pair.read("a", 1.0)
    with pytest.raises(ValueError, match="t_s"):
        pair.write("a", b"\x00", 0.5)


def test_wait_idle_returns_once_what_was_sent_is_delivered() -> None:
    """A frame of 100 bytes written to module A at 1200 baud is in flight for about a second
    (module B's UART alone takes 0.9 s): wait_idle with no time to wait says so (False), then
    returns True once module B has put it out, and it is there to read."""
    with LinkEmulator(channel=Channel(seed=1), bd=0) as emu:      # BD 0: 1200 baud
        fa, fb = _open_raw(emu.endpoints["a"]), _open_raw(emu.endpoints["b"])
        try:
            os.write(fa, encode_frame(xbee.Tx64(0, B_ADDR, 0, b"x" * 100).to_bytes(), 2))
            deadline = time.monotonic() + 5.0
            while emu.counters()["a"]["parser"]["frames"] == 0 and time.monotonic() < deadline:
                time.sleep(0.001)
            assert emu.wait_idle(0.0) is False
            assert emu.wait_idle(30.0) is True
            data = b""
            while not frames_of(data):
                r, _, _ = select.select([fb], [], [], 5.0)
                assert r, "nothing arrived at module B"
                data += os.read(fb, 4096)
            assert [f.data for f in frames_of(data)] == [b"x" * 100]
        finally:
            os.close(fa), os.close(fb)
