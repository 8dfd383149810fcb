"""python -m host.design_and_flash against the native board on a pty.

The board is engineer C's ``crane_fw_native`` (built here if missing). Each test
checks the outcome on the device itself: STATUS's active sequence and the bytes of
the active table, before and after. The vibration of the table that ends up on the
device is recomputed here from its bytes with the Singer-Seering formula, not with
the shapers package.
"""
from __future__ import annotations

import io
import math
import os
import re
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from host import wire
from host.design_and_flash import EXIT_CODE_DOCS, ExitCode, build_parser, main, spec_from_args
from host.design import DEFAULT_QUALIFY_MS
from host.device import TABLE_ACTIVE, Device
from host.emulated import start_native
from host.table import decode_table
from host.xbee import Rx64, encode_frame

REPO = Path(__file__).resolve().parents[2]
SPEC = ["--modes", "1.10,2.82", "--insensitivity", "0.4", "--vtol", "0.05"]


@pytest.fixture(scope="module")
def board():
    b = start_native()
    yield b
    b.close()


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def snapshot(port: str) -> tuple[int, int, bytes]:
    """(active_sequence, active_slot, active table bytes) as the device reports them."""
    with Device(port) as dev:
        st = dev.status()
        return int(st["active_sequence"]), int(st["active_slot"]), dev.read_table(TABLE_ACTIVE)


def residual_vibration(delays_s: np.ndarray, amps: np.ndarray, freq_hz: np.ndarray, zeta: float) -> np.ndarray:
    """Singer-Seering V(f, zeta), written out here independently of shapers.vibration."""
    w = 2 * np.pi * freq_hz[:, None]
    wd = w * math.sqrt(1 - zeta ** 2)
    t = delays_s[None, :]
    e = np.exp(zeta * w * t)
    c = (amps * e * np.cos(wd * t)).sum(axis=1)
    s = (amps * e * np.sin(wd * t)).sum(axis=1)
    return np.exp(-zeta * w[:, 0] * delays_s[-1]) * np.hypot(c, s)


def test_write_read_back_commit_and_confirm(board):
    seq0, _, table0 = snapshot(board.port)
    code, out, err = run_cli(*SPEC, "--port", board.port)
    assert code == ExitCode.OK, err
    seq1, slot1, table1 = snapshot(board.port)
    assert seq1 == seq0 + 1 and table1 != table0
    with Device(board.port) as dev:
        info, st = dev.info(), dev.status()
    assert not st["pending"] and slot1 in (0, 1)
    t = decode_table(table1)                      # checks magic, length and CRC-32
    assert t["sequence"] == seq1
    assert t["sample_period_us"] == info["tick_us"]
    assert 1 <= t["num_taps"] <= info["max_taps"]
    assert sum(t["gains_q15"]) == wire.SPEC["table"]["gain_one_q15"]
    assert t["qualify_ticks"] == math.ceil(DEFAULT_QUALIFY_MS * 1000 / info["tick_us"])   # default
    assert t["link_timeout_ticks"] == math.ceil(100_000 / info["tick_us"])  # 100 ms
    assert t["deadband_q15"] == 0
    # the table on the device meets the spec on both bands, recomputed from its bytes
    delays_s = np.array(t["delays_ticks"]) * info["tick_us"] * 1e-6
    amps = np.array(t["gains_q15"]) / wire.SPEC["table"]["gain_one_q15"]
    worst = []
    for f in (1.10, 2.82):
        band = np.linspace(0.8 * f, 1.2 * f, 4001)
        worst.append(residual_vibration(delays_s, amps, band, 0.0).max())
    assert max(worst) <= 0.05 + 1e-9
    # the summary reports the same worst V per band (to its printed precision)
    printed = [float(v) / 100 for v in re.findall(r"worst V ([0-9.]+)% quantized", out)]
    assert len(printed) == 2
    assert np.allclose(printed, worst, rtol=2e-3)       # 4 significant digits
    assert f"{t['num_taps']} taps" in out
    assert re.search(r"writing \[#+\] (\d+)/\1 bytes", err)                # progress reached the end
    assert f"active: sequence {seq1}" in out


def test_crane_preset_design_goes_onto_the_device(board):
    seq0 = snapshot(board.port)[0]
    code, out, err = run_cli("--crane", "fmi", "--max-amplitude-deg", "20", "--insensitivity", "0.1",
                             "--port", board.port)
    assert code == ExitCode.OK, err
    seq1, _, table = snapshot(board.port)
    assert seq1 == seq0 + 1
    t = decode_table(table)
    bands = [(float(lo), float(hi)) for lo, hi in re.findall(r"band ([0-9.]+)-([0-9.]+) Hz", out)]
    assert len(bands) == 2
    assert bands[0][0] < 1.1007 < bands[0][1] and bands[1][0] < 2.8163 < bands[1][1]
    delays_s = np.array(t["delays_ticks"]) * t["sample_period_us"] * 1e-6
    amps = np.array(t["gains_q15"]) / 32768
    for lo, hi in bands:     # printed to 3 decimals: check a hair inside
        assert residual_vibration(delays_s, amps, np.linspace(lo + 1e-3, hi - 1e-3, 4001), 0.0).max() <= 0.05


def test_bare_port_designs_for_the_table1_crane_and_flashes(board):
    # `python -m host.design_and_flash --port PORT` with nothing else is how people use it:
    # the Table 1 crane's amplitude bands up to 25 deg, widened by I = 0.4
    seq0 = snapshot(board.port)[0]
    code, out, err = run_cli("--port", board.port)
    assert code == ExitCode.OK, err
    assert "crane preset 'fmi'" in out and "widened by I=0.4" in out
    seq1, _, table = snapshot(board.port)
    assert seq1 == seq0 + 1
    bands = [(float(lo), float(hi)) for lo, hi in re.findall(r"band ([0-9.]+)-([0-9.]+) Hz", out)]
    # the linear modes 1.1007 and 2.8163 Hz sit inside their widened bands
    assert len(bands) == 2 and bands[0][0] < 0.9 * 1.1007 and bands[1][1] > 1.15 * 2.8163
    t = decode_table(table)
    delays_s = np.array(t["delays_ticks"]) * t["sample_period_us"] * 1e-6
    amps = np.array(t["gains_q15"]) / 32768
    for lo, hi in bands:
        assert residual_vibration(delays_s, amps, np.linspace(lo + 1e-3, hi - 1e-3, 4001), 0.0).max() <= 0.05


def test_table_parameters_reach_the_device(board):
    code, out, err = run_cli(*SPEC, "--qualify-ms", "320", "--deadband", "0.02",
                             "--link-timeout-ms", "250", "--port", board.port)
    assert code == ExitCode.OK, err
    t = decode_table(snapshot(board.port)[2])
    tick_us = t["sample_period_us"]
    assert t["qualify_ticks"] == math.ceil(320_000 / tick_us)
    assert t["deadband_q15"] == round(0.02 * 32768)
    assert t["link_timeout_ticks"] == math.ceil(250_000 / tick_us)
    # a link timeout not below the qualify time would be refused by the device (BAD_LINK_TIMEOUT):
    # the host refuses it first, one line, and the board keeps its table
    before = snapshot(board.port)
    code, out, err = run_cli(*SPEC, "--qualify-ms", "120", "--link-timeout-ms", "250", "--port", board.port)
    assert code == ExitCode.BAD_ARGUMENTS and "BAD_LINK_TIMEOUT" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and snapshot(board.port) == before


def test_the_default_qualify_time_and_the_papers_rule(board):
    # default: DEFAULT_QUALIFY_MS (150 ms = 30 ticks), and its dead time printed
    code, out, err = run_cli(*SPEC, "--port", board.port)
    assert code == ExitCode.OK, err
    t = decode_table(snapshot(board.port)[2])
    tick_us = t["sample_period_us"]
    q = math.ceil(DEFAULT_QUALIFY_MS * 1000 / tick_us)
    assert t["qualify_ticks"] == q and q > t["link_timeout_ticks"]
    assert f"dead time: every start waits {q - 1} ticks = {(q - 1) * tick_us / 1000:g} ms" in out
    # --qualify-ms shaper: the paper's rule, the shaper's duration
    code, out, err = run_cli(*SPEC, "--qualify-ms", "shaper", "--port", board.port)
    assert code == ExitCode.OK, err
    t = decode_table(snapshot(board.port)[2])
    assert t["qualify_ticks"] == t["delays_ticks"][-1] > 0
    assert f"every start waits {t['delays_ticks'][-1] - 1} ticks" in out
    # 0: no qualify time, no dead time
    code, out, err = run_cli(*SPEC, "--qualify-ms", "0", "--dry-run")
    assert code == ExitCode.OK and "every start waits 0 ticks = 0 ms" in out
    with pytest.raises(SystemExit) as exc:      # argparse's usage error: one line, exit 2
        build_parser().parse_args([*SPEC, "--qualify-ms", "soon", "--dry-run"])
    assert exc.value.code == 2


def _spec(*argv: str):
    return spec_from_args(build_parser().parse_args([*argv, "--dry-run"]))


def test_spec_from_bands_modes_and_damping():
    s = _spec("--band", "0.9:1.3", "--band", "2.3:3.2", "--damping", "0.01,0.02", "--vtol", "0.03")
    assert [(b.low_hz, b.high_hz, b.damping) for b in s.bands] == [(0.9, 1.3, 0.01), (2.3, 3.2, 0.02)]
    assert s.vtol == 0.03
    s = _spec("--modes", "1.0,2.5", "--insensitivity", "0.4", "--damping", "0.05")
    assert np.allclose([(b.low_hz, b.high_hz, b.damping) for b in s.bands],
                       [(0.8, 1.2, 0.05), (2.0, 3.0, 0.05)])


def test_spec_from_a_crane_preset_and_a_toml_file(tmp_path):
    import plant

    crane = plant.preset("fmi")
    f_lin = plant.linear_modes(crane).frequencies_hz
    sweeps = plant.amplitude_bands(crane, max_amplitude_deg=10.0)
    s = _spec("--preset", "fmi", "--max-amplitude-deg", "10", "--insensitivity", "0")
    # the Table 1 crane's linearised modes (paper-errata.md: 1.1007 and 2.8163 Hz) lie in the bands
    assert np.allclose(f_lin, [1.1007, 2.8163], atol=6e-5)
    assert all(b.low_hz <= f <= b.high_hz for b, f in zip(s.bands, f_lin))
    for band, f, (lo, hi) in zip(s.bands, f_lin, sweeps):
        assert band.low_hz == pytest.approx(min(lo, f)) and band.high_hz == pytest.approx(max(hi, f))
    from plant.description import preset_path

    toml = tmp_path / "my_crane.toml"
    toml.write_text(preset_path("fmi").read_text())
    from_file = _spec("--crane", str(toml), "--max-amplitude-deg", "10", "--insensitivity", "0.2")
    for band, plain in zip(from_file.bands, s.bands):       # the same crane, widened by I = 0.2
        assert band.low_hz == pytest.approx(0.9 * plain.low_hz)
        assert band.high_hz == pytest.approx(1.1 * plain.high_hz)
    assert "crane file" in from_file.source


def test_one_crane_file_gives_one_design_spec_in_every_tool():
    """design_and_flash --crane FILE, the main job's --crane FILE and a HIL scenario with
    [crane] file = FILE design on the same bands: the design defaults are host.design's."""
    import argparse

    from hil import e2e_run
    from hil.design import design_bands
    from hil.scenarios import parse_scenario
    from host.design import DEFAULT_INSENSITIVITY

    crane_file = Path(__file__).resolve().parents[2] / "docs" / "examples" / "hook-and-beam.toml"
    flash = _spec("--crane", str(crane_file))
    e2e_args = e2e_run.build_parser().parse_args(["--crane", str(crane_file)])
    # None: the tool's default, host.design's for one table (the bands below show it)
    assert (e2e_args.insensitivity, e2e_args.max_amplitude_deg) == (DEFAULT_INSENSITIVITY, None)
    _, _, e2e = e2e_run.design_phase(e2e_args)
    sc = parse_scenario(f'name = "x"\n[crane]\nfile = "{crane_file.name}"\n',
                        crane_file.parent / "x.toml")
    hil_bands = design_bands(sc.crane.load(), sc.shaper)
    for spec in (flash, e2e):
        assert np.allclose([(b.low_hz, b.high_hz) for b in spec.bands], hil_bands, rtol=1e-12)
        assert spec.vtol == sc.shaper.vtol
    # and the default is widened: I = 0.4 on the bands up to 25 deg (not I = 0, 40 deg)
    assert "widened by I=0.4" in flash.source


def test_emulated_native_port_starts_its_own_board():
    code, out, err = run_cli(*SPEC, "--port", "emulated", "--emulator", "native")
    assert code == ExitCode.OK, err
    assert "emulated native board on /dev/pts/" in err
    assert "active: sequence 1" in out                 # a fresh board: the default table had 0


@pytest.mark.qemu
def test_emulated_port_defaults_to_the_qemu_board():
    code, out, err = run_cli(*SPEC, "--port", "emulated")
    assert code == ExitCode.OK, err
    assert "emulated qemu board on /dev/pts/" in err
    assert "active: sequence 1" in out


def test_dry_run_with_a_port_changes_nothing(board):
    before = snapshot(board.port)
    code, out, _ = run_cli(*SPEC, "--port", board.port, "--dry-run")
    assert code == ExitCode.OK
    assert "worst V" in out and "committed" not in out
    assert snapshot(board.port) == before


def test_not_confirmed_while_the_crane_moves(board):
    """Joystick held over the radio: the shaper never idles, so the committed table stays
    pending; the CLI says so (exit 9). Once released, the table becomes active."""
    seq0 = snapshot(board.port)[0]
    stop = threading.Event()
    with Device(board.port) as dev:
        dev.pair_set(0x0013A20040A00001)      # the remote below: only the paired one drives

    def hold_joystick() -> None:
        fd = os.open(board.radio_port, os.O_WRONLY | os.O_NOCTTY)
        try:
            n = 0
            while not stop.is_set():
                rf = wire.encode_joystick(n, 16000)
                os.write(fd, encode_frame(Rx64(0x0013A20040A00001, 40, 0, rf).to_bytes(), api_mode=2))
                n += 1
                time.sleep(0.02)
        finally:
            os.close(fd)

    holder = threading.Thread(target=hold_joystick, daemon=True)
    holder.start()
    try:
        deadline = time.monotonic() + 6.0          # held past the active table's qualify time
        with Device(board.port) as dev:
            while dev.status()["state"] != wire.STATES["SHAPE"]:
                assert time.monotonic() < deadline, "the held joystick never started a move"
                time.sleep(0.05)
        code, out, err = run_cli(*SPEC, "--port", board.port, "--confirm-timeout-s", "0.5")
    finally:
        stop.set()
        holder.join()
    assert code == ExitCode.NOT_CONFIRMED, err
    assert f"accepted sequence {seq0 + 1} but still reports active sequence {seq0}" in err
    deadline = time.monotonic() + 10
    while snapshot(board.port)[0] != seq0 + 1:
        assert time.monotonic() < deadline, "released, the pending table never became active"
        time.sleep(0.05)
    with Device(board.port) as dev:               # the module's other tests use an unpaired board
        dev.pair_clear()


def test_no_such_port():
    code, _, err = run_cli(*SPEC, "--port", "/dev/nonexistent-crane-port")
    assert code == ExitCode.NO_SUCH_PORT
    assert "no such port: /dev/nonexistent-crane-port" in err


def test_not_answering_on_a_pty_nobody_serves():
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        code, _, err = run_cli(*SPEC, "--port", os.ttyname(slave), "--timeout-s", "0.1",
                               "--retries", "2")
    finally:
        os.close(master)
        os.close(slave)
    assert code == ExitCode.NOT_ANSWERING
    assert "device not answering" in err and "no reply to INFO after 2 tries" in err


def test_device_rejects_a_table_for_another_tick(board):
    before = snapshot(board.port)
    with Device(board.port) as dev:
        tick_us = int(dev.info()["tick_us"])
    code, _, err = run_cli(*SPEC, "--port", board.port, "--tick-us", str(tick_us + 1))
    assert code == ExitCode.DEVICE_REJECTED
    assert "BAD_PERIOD" in err and "sample period differs from the device tick" in err
    assert snapshot(board.port) == before


def test_infeasible_spec_exits_3_with_best_v(board):
    """Three taps cannot hold both modes of docs/cli.md's example below 5 %: exit 3 with the best V."""
    before = snapshot(board.port)
    code, _, err = run_cli("--modes", "1.17,3.75", "--insensitivity", "0.4", "--max-taps", "3",
                           "--port", board.port)
    assert code == ExitCode.INFEASIBLE, err
    m = re.search(r"best worst-case V ([0-9.e+-]+)%", err)
    assert m and float(m.group(1)) / 100 > 0.05
    assert "spec infeasible" in err
    assert snapshot(board.port) == before


def test_vtol_below_the_accepted_range_exits_2(board):
    """0.002 % residual vibration is below shapers.core.VTOL_MIN (0.1 %): refused at once, exit 2,
    the device untouched (it used to be searched for, and at 1e-300 the search never ended)."""
    before = snapshot(board.port)
    code, _, err = run_cli("--modes", "2.0", "--insensitivity", "0.02", "--vtol", "0.00002",
                           "--port", board.port)
    assert code == ExitCode.BAD_ARGUMENTS, err
    assert "vtol" in err and "0.001" in err
    assert snapshot(board.port) == before


def test_too_many_taps_for_the_device(board):
    before = snapshot(board.port)
    with Device(board.port) as dev:
        max_taps = int(dev.info()["max_taps"])
    code, _, err = run_cli(*SPEC, "--max-taps", str(max_taps + 1), "--port", board.port)
    assert code == ExitCode.TOO_LARGE
    assert f"max_taps {max_taps}" in err
    assert snapshot(board.port) == before


def test_delay_beyond_the_ring_is_too_large_qualify_is_not(board):
    # the ring holds the shaper's delays only: a qualify time as long as the ring fits (the
    # gate counts it), a shaper longer than the ring does not
    with Device(board.port) as dev:
        info = dev.info()
    ring_ms = info["ring_ticks"] * info["tick_us"] / 1000
    code, _, err = run_cli(*SPEC, "--qualify-ms", str(ring_ms), "--dry-run")
    assert code == ExitCode.OK, err
    before = snapshot(board.port)
    code, _, err = run_cli("--crane", str(REPO / "docs" / "examples" / "hook-and-beam.toml"), "--port", board.port)
    assert code == ExitCode.TOO_LARGE, err
    assert f"ring of {info['ring_ticks']} ticks" in err
    assert snapshot(board.port) == before


@pytest.mark.parametrize("argv, needle", [
    (["--modes", "1.1", "--insensitivity", "2.5", "--dry-run"], "--insensitivity"),
    (["--crane", "no-such-crane.toml", "--dry-run"], "no such crane file"),
    (["--modes", "1.1,x", "--insensitivity", "0.4", "--dry-run"], "--modes"),
    (["--modes", "1.1", "--band", "1:2", "--insensitivity", "0.4", "--dry-run"], "exactly one of"),
    (["--band", "2:1", "--dry-run"], "--band"),
    (["--modes", "1.1,2.8", "--insensitivity", "0.4", "--damping", "0.1,0.1,0.1", "--dry-run"], "--damping"),
    (["--modes", "1.1", "--insensitivity", "0.4", "--vtol", "5", "--dry-run"], "--vtol"),
    (["--modes", "1.1", "--insensitivity", "0.4", "--deadband", "1.5", "--dry-run"], "--deadband"),
    (["--modes", "1.1", "--insensitivity", "0.4"], "--port"),
    (["--modes", "1.1", "--insensitivity", "0.4", "--elf", "x.elf"], "--output"),
    (["--crane", "no-such-crane", "--dry-run"], "--crane"),
])
def test_bad_arguments_exit_2_naming_the_parameter(argv, needle):
    code, _, err = run_cli(*argv)
    assert code == ExitCode.BAD_ARGUMENTS
    assert needle in err


def test_offline_dry_run_designs_on_the_default_tick():
    code, out, err = run_cli(*SPEC, "--dry-run")
    assert code == ExitCode.OK, err
    assert f"at {wire.SPEC['tick']['default_period_us']} us/tick" in out


def test_module_runs_as_a_program(board):
    proc = subprocess.run([sys.executable, "-m", "host.design_and_flash", *SPEC, "--port",
                           "/dev/nonexistent-crane-port"], capture_output=True, text=True, cwd=REPO,
                          timeout=60)
    assert proc.returncode == ExitCode.NO_SUCH_PORT
    assert "no such port" in proc.stderr


def test_docs_exit_code_table_matches_the_code():
    text = (REPO / "docs" / "host.md").read_text()
    section = text.split("### Exit codes", 1)[1]
    rows = re.findall(r"^\| (\d+) \| (\w+) \| (.+?) \|$", section, flags=re.M)
    documented = {int(c): (name, desc) for c, name, desc in rows}
    expected = {int(c): (c.name, EXIT_CODE_DOCS[c]) for c in ExitCode}
    assert documented == expected


def test_an_emulator_that_exits_without_ports_is_reported(monkeypatch, tmp_path):
    from host import emulated

    fake = tmp_path / "crane_fw_native"
    fake.write_text("#!/bin/sh\necho 'cannot open a pty' >&2\nexit 7\n")
    fake.chmod(0o755)
    with pytest.raises(emulated.EmulatorError, match=r"exit status 7.*cannot open a pty"):
        emulated.start_native(exe=fake, timeout_s=5.0)
    # the CLI maps it to its own exit code, naming the cause
    monkeypatch.setattr(emulated, "ensure_native_executable", lambda: fake)
    code, _, err = run_cli(*SPEC, "--port", "emulated", "--emulator", "native")
    assert code == ExitCode.EMULATOR_FAILED
    assert "emulated board" in err and "cannot open a pty" in err


def test_the_committed_table_survives_a_restart(tmp_path):
    """Flashed, not only loaded: the native board keeps its slots in a file; restarted on the
    same file it boots the table design_and_flash committed."""
    flash = tmp_path / "flash.bin"
    with start_native(extra_args=["--flash", str(flash)]) as first:
        code, _, err = run_cli(*SPEC, "--port", first.port)
        assert code == ExitCode.OK, err
        committed = snapshot(first.port)
    with start_native(extra_args=["--flash", str(flash)]) as second:
        assert snapshot(second.port) == committed
    assert committed[0] == 1
