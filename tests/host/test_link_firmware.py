"""End to end with the real firmware core: joystick source -> emulated XBee A -> radio
channel -> emulated XBee B -> the native board's radio pty (crane_fw_native), checked
through the board's own STATUS counters on its protocol pty."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from host.channel import Channel
from host.device import Device
from host.emulated import start_native
from host.link_emulator import LinkEmulator

VALUE_Q15 = 12000
#: The emulated modules' addresses (host.link.module DEFAULT_SH, DEFAULT_SL): the joystick's and the crane's.
A_ADDR = 0x0013A20040A1B201
B_ADDR = 0x0013A20040A1B202


def test_joystick_samples_reach_the_native_firmware(tmp_path: Path) -> None:
    csv = tmp_path / "hold.csv"
    csv.write_text("value_q15\n" + f"{VALUE_Q15}\n" * 300)  # 1.5 s at 200 Hz
    with start_native() as board:
        assert board.radio_port is not None
        with LinkEmulator(a="pty", b=f"open:{board.radio_port}", channel=Channel(seed=1)) as emu:
            dev = Device(board.port)
            try:
                dev.pair_set(A_ADDR)          # the board takes the joystick's module only
                dev.reset_counters()
                before = dev.status()
                joy = subprocess.Popen([sys.executable, "-m", "host.joystick", "--port", emu.endpoints["a"],
                                        "--profile", f"csv:{csv}", "--rate-hz", "200",
                                        "--dest64", f"{B_ADDR:016X}", "--pairing", str(tmp_path / "p.json")],
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                seen = []
                deadline = time.monotonic() + 10
                while joy.poll() is None and time.monotonic() < deadline:
                    seen.append(dev.status())
                    time.sleep(0.1)
                out, err = joy.communicate(timeout=10)
                assert joy.returncode == 0, err
                assert emu.wait_idle(30.0)    # what is still in flight is delivered (late under load)
                after = dev.status()
            finally:
                dev.close()
            c = emu.counters()
    assert "sent 300" in out
    assert c["b"]["rx_frames"] == 300 and c["channel"]["delivered"] == 300
    # while the stream ran, the firmware accepted the value the source sent
    assert any(s["input"] == VALUE_Q15 for s in seen)
    # every frame parsed, no sequence gaps: the bytes the emulator produced are what the firmware expects
    assert after["radio_dropped"] == before["radio_dropped"] == 0
    assert after["radio_seq_gaps"] == 0
    # the first samples of the remote's session (those before the main loop's next pass) wait for
    # its pairing record write; none is foreign or stale
    assert after["radio_session_wait"] >= 1 and after["radio_foreign"] == 0 and after["radio_stale"] == 0
