"""crane_fw_native end to end: the serial protocol and the radio on its two ptys, flash in a file."""
from __future__ import annotations

import os
import subprocess
import time

import serial

from hil.firmware import PAIR_SLOT_BYTES
from host import table as tb
from host import wire

#: The source address of xbee_rx64's frames (01 02 .. 08).
REMOTE64 = 0x0102030405060708


class Exe:
    """crane_fw_native running with its ptys opened through pyserial."""

    def __init__(self, exe, flash, api_mode=2):
        self.p = subprocess.Popen([str(exe), "--flash", str(flash), "--api-mode", str(api_mode)],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        lines = {}
        for _ in range(2):  # printed (and flushed) at start; '' if the process died
            k, _, v = self.p.stdout.readline().strip().partition(": ")
            lines[k] = v
        assert set(lines) == {"protocol", "radio"}, lines
        self.proto = serial.Serial(lines["protocol"], 115200, timeout=0.05)
        self.radio = serial.Serial(lines["radio"], 115200, timeout=0.05)
        self.parser = wire.FrameParser()
        self.seq = 0

    def request(self, name, timeout_s=3.0, **fields):
        self.seq = (self.seq + 1) & 0xFF
        self.proto.write(wire.encode_request(name, self.seq, **fields))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for f in self.parser.feed(self.proto.read(512)):
                if f.is_reply and f.seq == self.seq:
                    return wire.decode_reply(f)[1]
        raise AssertionError(f"no reply to {name}")

    def close(self):
        self.proto.close()
        self.radio.close()
        self.p.terminate()
        _, err = self.p.communicate(timeout=10)
        assert self.p.returncode == 0, err
        return err


def xbee_rx64(payload: bytes) -> bytes:
    data = bytes([0x80]) + bytes(range(1, 9)) + bytes([0x30, 0x00]) + payload
    body = len(data).to_bytes(2, "big") + data + bytes([0xFF - (sum(data) & 0xFF)])
    out = bytearray([0x7E])
    for b in body:
        out += bytes([0x7D, b ^ 0x20]) if b in (0x7E, 0x7D, 0x11, 0x13) else bytes([b])
    return bytes(out)


def test_help_lists_options(native_exe):
    r = subprocess.run([str(native_exe), "--help"], capture_output=True, text=True, check=True)
    for opt in ("--flash", "--api-mode", "--fast", "--ticks"):
        assert opt in r.stdout
    bad = subprocess.run([str(native_exe), "--api-mode", "3"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--api-mode" in bad.stderr


def test_protocol_radio_and_flash_file(native_exe, tmp_path):
    flash = tmp_path / "flash.bin"
    dev = Exe(native_exe, flash)
    try:
        info = dev.request("INFO")
        assert info["status"] == 0 and info["board"] == wire.BOARDS["NATIVE"] and info["tick_us"] == 5000
        t = tb.encode_table([0, 30], [16384, 16384], qualify_ticks=41, link_timeout_ticks=40, sequence=11)
        for off in range(0, len(t), info["chunk_max_bytes"]):
            assert dev.request("WRITE_TABLE", offset=off, data=t[off:off + info["chunk_max_bytes"]])["status"] == 0
        rep = dev.request("COMMIT", length=len(t), crc32=tb.table_crc(t))
        assert rep["status"] == 0 and rep["sequence"] == 11
        deadline = time.monotonic() + 3
        while dev.request("STATUS")["active_sequence"] != 11:
            assert time.monotonic() < deadline
        # the remote 01..08 (xbee_rx64's source) is paired: only it drives
        assert dev.request("PAIR_SET", addr64=REMOTE64)["status"] == 0
        # joystick samples over the radio pty reach the net: the output rises 0 -> 6000 -> 12000.
        # The first sample starts the remote's session: it waits for the record's write (the main
        # loop's, after the tick) and drives nothing. It is sent alone and the write awaited, so
        # the count is 1 whatever the machine's load (a burst of frames read in one go by a
        # starved process would all wait for that one write).
        dev.radio.write(xbee_rx64(wire.encode_joystick(0, 12000)))
        deadline = time.monotonic() + 10
        while not dev.request("PAIR_GET")["session_known"]:
            assert time.monotonic() < deadline
        assert dev.request("STATUS")["radio_session_wait"] == 1
        seen = set()
        deadline = time.monotonic() + 10
        i = 1
        while True:
            dev.radio.write(xbee_rx64(wire.encode_joystick(i, 12000)))
            i += 1
            time.sleep(0.005)
            if i % 8 == 0:
                s = dev.request("STATUS")
                seen.add(s["output"])
                if s["output"] == 12000:
                    break
                assert time.monotonic() < deadline, s
        assert s["input"] == 12000 and seen <= {0, 6000, 12000}
        assert s["radio_dropped"] == 0 and s["radio_seq_gaps"] == 0 and s["radio_session_wait"] == 1
        assert s["radio_foreign"] == 0 and s["radio_stale"] == 0
        last = i
    finally:
        dev.close()
    # the table survives a restart through the flash file
    dev = Exe(native_exe, flash)
    try:
        s = dev.request("STATUS")
        assert s["active_sequence"] == 11 and s["active_slot"] == 0
        assert bytes(dev.request("READ_TABLE", which=0, offset=0, length=200)["data"]) == t
        # so does the pairing, with the session that drove: that session replayed after the
        # reboot is stale (even with newer sequence numbers), and moves nothing
        p = dev.request("PAIR_GET")
        assert p["paired"] == 1 and p["addr64"] == REMOTE64 and p["session_known"] == 1 and p["session"] == 1
        for k in range(40):
            dev.radio.write(xbee_rx64(wire.encode_joystick(last + k, 12000)))
            time.sleep(0.005)
        deadline = time.monotonic() + 5
        while (s := dev.request("STATUS"))["radio_stale"] < 40:
            assert time.monotonic() < deadline, s
        assert s["output"] == 0 and s["input"] == 0
        assert dev.request("JOYSTICK", value=1000)["status"] == wire.ERRORS["PAIRED"]
    finally:
        dev.close()
    assert os.path.getsize(flash) == 2 * 4096 + 2 * PAIR_SLOT_BYTES
