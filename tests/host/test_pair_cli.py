"""python -m host.pair against the emulated native board (crane_fw_native): set, get, clear,
teach-in, and its exit codes (docs/cli.md)."""
from __future__ import annotations

import io
import json
import os
import threading
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from host import pair, wire, xbee
from host.device import Device
from host.emulated import start_native

REMOTE = 0x0013A20040A1B201


def _run(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = pair.main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def board():
    with start_native() as b:
        yield b


def test_set_get_clear(board):
    code, out, _ = _run("--port", board.port, "--get")
    assert code == pair.EXIT_OK and "unpaired" in out
    code, out, _ = _run("--port", board.port, "--addr64", "0013A200:40A1B201")
    assert code == pair.EXIT_OK and f"paired with {REMOTE:016X} (session not yet seen)" in out
    code, out, _ = _run("--port", board.port, "--get", "--json")
    p = json.loads(out)
    assert p["paired"] == 1 and p["addr64"] == f"{REMOTE:016X}" and p["record_slot"] in (2, 3)
    code, out, _ = _run("--port", board.port, "--clear")
    assert code == pair.EXIT_OK and "unpaired" in out


def test_teach_in_pairs_the_remote_that_sends(board):
    """--teach-s 3 while a remote sends unicast RX64 frames into the board's radio UART: the
    board pairs with it; without a remote the teach-in times out (exit 6)."""
    stop = threading.Event()

    def remote() -> None:
        fd = os.open(board.radio_port, os.O_WRONLY | os.O_NOCTTY)
        try:
            n = 0
            time.sleep(0.3)
            while not stop.is_set():
                rf = wire.encode_joystick(n, 0, session=3)
                os.write(fd, xbee.encode_frame(xbee.Rx64(REMOTE, 40, 0, rf).to_bytes(), api_mode=2))
                n += 1
                time.sleep(0.02)
        finally:
            os.close(fd)

    th = threading.Thread(target=remote, daemon=True)
    th.start()
    try:
        code, out, err = _run("--port", board.port, "--teach-s", "3")
    finally:
        stop.set()
        th.join()
    assert code == pair.EXIT_OK, err
    assert f"paired with {REMOTE:016X} (last session 3)" in out
    code, out, err = _run("--port", board.port, "--teach-s", "1")
    assert code == pair.EXIT_TEACH_TIMEOUT and "no remote heard within 1 s" in err
    assert f"{REMOTE:016X}" in _run("--port", board.port, "--get")[1]      # the pairing stays
    assert _run("--port", board.port, "--clear")[0] == pair.EXIT_OK


def test_rejected_while_moving(board):
    """PAIR_SET while the crane moves (bench JOYSTICK on the unpaired board, a one-tap table):
    NOT_AT_REST, exit 5, one line."""
    from host import table as tb
    with Device(board.port) as dev:
        t = tb.encode_table([0], [32768], qualify_ticks=0, link_timeout_ticks=100,
                            sequence=dev.status()["active_sequence"] + 1)
        dev.write_table(t)
        dev.commit(len(t), tb.table_crc(t))
        deadline = time.monotonic() + 5
        while dev.status()["pending"]:
            assert time.monotonic() < deadline
        dev.joystick(5000)
        code, _, err = _run("--port", board.port, "--addr64", f"{REMOTE:X}")
        assert code == pair.EXIT_REJECTED and "NOT_AT_REST" in err and len(err.strip().splitlines()) == 1
        dev.joystick(0)


def test_bad_input_and_no_port(tmp_path: Path):
    for bad in ("0", "FFFF", "FFFFFFFFFFFFFFFF", "12345678901234567", "xyz"):
        code, _, err = _run("--port", str(tmp_path / "tty"), "--addr64", bad)
        assert code == pair.EXIT_BAD_INPUT and "--addr64" in err
    assert _run("--port", str(tmp_path / "tty"), "--teach-s", "61")[0] == pair.EXIT_BAD_INPUT
    assert _run("--port", str(tmp_path / "tty"), "--teach-s", "0")[0] == pair.EXIT_BAD_INPUT
    code, _, err = _run("--port", str(tmp_path / "no-such-tty"), "--get")
    assert code == pair.EXIT_NO_SUCH_PORT and "no such port" in err
    master, slave = os.openpty()
    try:
        code, _, err = _run("--port", os.ttyname(slave), "--get", "--timeout-s", "0.1")
        assert code == pair.EXIT_NOT_ANSWERING
    finally:
        os.close(master), os.close(slave)
    assert pair.parse_addr64("0x0013a20040a1b201") == REMOTE
