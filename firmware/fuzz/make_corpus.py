"""Write the seed corpora of the libFuzzer harnesses (firmware/fuzz/corpus/<harness>/).

Every seed is built with the host's own codecs (:mod:`host.wire`, :mod:`host.xbee`,
:mod:`host.table`), never by hand, so the seeds follow ``firmware/spec/wire.json``;
``tests/firmware/test_fuzz_corpus.py`` checks that the committed files are what this script
writes. Each seed starts with the harness's configuration byte(s) (see the comment at the top
of each ``fuzz_*.c``).

Usage::

    python firmware/fuzz/make_corpus.py            # rewrite firmware/fuzz/corpus
    python firmware/fuzz/make_corpus.py --out DIR  # somewhere else

Example::

    >>> seeds = serial_seeds()
    >>> all(name.endswith(".bin") for name in seeds)
    True
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from host import adc_joystick, table, wire, xbee  # noqa: E402

#: Configuration bytes (fuzz_serial.c): bit 2 preloads the harness's table in slot A; bits 3-4
#: poll after every 1/4/32/256 bytes; bits 5-7 tick after every 2**k bytes. The second byte:
#: the tx_take size (bits 0-4: 8 k + 1 bytes) and how often (bits 5-7: every 2**k bytes).
SERIAL_PRELOAD = 0x04
SERIAL_STALLS = 0x01


def _tx(size_k: int, every_k: int) -> int:
    """fuzz_serial's second byte: tx_take of 8 size_k + 1 bytes after every 2**every_k bytes."""
    return size_k | every_k << 5
#: fuzz_radio.c: bit 0 API mode 2, bit 4 preloaded table, bit 5 paired with the seeds' RX64 source.
RADIO_API2 = 0x01
RADIO_PRELOAD = 0x10
RADIO_PAIRED = 0x20
#: fuzz_table.c: bit 0 fix the CRC, bit 1 device tick = the image's period, bit 2 prefixes too.
TABLE_FIX_CRC = 0x01
TABLE_OWN_TICK = 0x02
TABLE_PREFIXES = 0x04


ONE = table.GAIN_ONE_Q15


def _table(**kw: int) -> bytes:
    """A small valid three-tap table (delays 0, 3, 7 ticks; gains 1/2, 1/4, 1/4) at the default
    tick: the table fuzz_common.h's fuzz_make_table builds in C."""
    return table.encode_table([0, 3, 7], [ONE // 2, ONE // 4, ONE // 4], **kw)


def serial_seeds() -> dict[str, bytes]:
    """Seed inputs of fuzz_serial: a few frames of every request, and a table download.

    Returns file name -> bytes.
    """
    req = wire.encode_request
    img = _table(sequence=2, qualify_ticks=4, link_timeout_ticks=2)
    half = len(img) // 2
    download = (req("WRITE_TABLE", 1, offset=0, data=img[:half])
                + req("WRITE_TABLE", 2, offset=half, data=img[half:])
                + req("COMMIT", 3, length=len(img), crc32=table.table_crc(img)))
    moves = b"".join(req("JOYSTICK", 10 + i, value=v) for i, v in enumerate((12000, 12000, -32767, 0)))
    seeds = {
        "info.bin": bytes([0, _tx(31, 0)]) + req("INFO", 1),
        "status.bin": bytes([SERIAL_PRELOAD, _tx(4, 1)]) + req("STATUS", 7),
        "read_active.bin": bytes([SERIAL_PRELOAD, _tx(31, 0)]) + req("READ_TABLE", 2, which=0, offset=0, length=32),
        "read_staging.bin": bytes([0, _tx(2, 0)]) + req("READ_TABLE", 2, which=1, offset=4, length=8),
        "telemetry_joystick.bin": (bytes([SERIAL_PRELOAD | (2 << 5), _tx(0, 0)])
                                   + req("TELEMETRY", 4, enable=1, decimation=1) + moves),
        "reset_counters.bin": bytes([0, _tx(1, 0)]) + b"\x7e\x05garbage" + req("RESET_COUNTERS", 9) + req("STATUS", 10),
        "download_commit.bin": bytes([SERIAL_PRELOAD, _tx(8, 2)]) + download + req("READ_TABLE", 4, which=0, offset=0,
                                                                            length=len(img)),
        "download_stalls.bin": bytes([SERIAL_PRELOAD | SERIAL_STALLS | (1 << 3), _tx(31, 0)]) + moves + download,
        # replies taken 1 byte per 128 stream bytes: the reply queue fills and the device waits
        "status_burst.bin": bytes([0, _tx(0, 7)]) + b"".join(req("STATUS", 20 + i) for i in range(16)),
        "unknown_command.bin": bytes([0, _tx(0, 3)]) + wire.encode_frame(0x3F, 5, b"\x01\x02"),
    }
    return seeds


def _rx16(payload: bytes, api_mode: int, src16: int = 0x0001) -> bytes:
    return xbee.encode_frame(xbee.Rx16(src16=src16, rssi=40, options=0, data=payload).to_bytes(), api_mode=api_mode)


def _rx64(payload: bytes, api_mode: int, src64: int = 0x0013A20040A00001) -> bytes:
    return xbee.encode_frame(xbee.Rx64(src64=src64, rssi=40, options=0, data=payload).to_bytes(), api_mode=api_mode)


def _io(samples: list[tuple[int, bool, bool]]) -> bytes:
    """I/O sample data of the ADC joystick: (AD0 reading, enable held, STOP pressed) per sample."""
    io = wire.SPEC["radio"]["io_sample"]
    mask = (1 << (xbee.IO_ADC_SHIFT + int(io["adc_channel"]))) | (1 << int(io["enable_dio"])) | (1 << int(io["stop_dio"]))
    return xbee.IoSamples(mask=mask, dio=tuple(adc_joystick.dio_word(en, st) for _, en, st in samples),
                          adc=tuple((v,) for v, _, _ in samples)).to_bytes()


def _io64(data: bytes, api_mode: int, src64: int = 0x0013A20040A00001, options: int = 0) -> bytes:
    return xbee.encode_frame(xbee.RxIo64(src64=src64, rssi=40, options=options, data=data).to_bytes(), api_mode=api_mode)


def radio_seeds() -> dict[str, bytes]:
    """Seed inputs of fuzz_radio: joystick samples in RX16 and RX64 frames, API modes 1 and 2,
    with STOP, without ENABLE, with several axes, a version 1 payload and a frame of another type."""
    joy = wire.encode_joystick
    en, stop = wire.JOY_FLAGS["ENABLE"], wire.JOY_FLAGS["STOP"]
    seeds: dict[str, bytes] = {}
    for mode, bit in ((1, 0), (2, RADIO_API2)):
        # A tick every 16 bytes: about one per frame, inside the table's 2-tick link timeout.
        run = b"".join(_rx16(joy(i, 20000), mode) for i in range(16))
        seeds[f"rx16_run_api{mode}.bin"] = bytes([bit | RADIO_PRELOAD | (4 << 1)]) + run
        seeds[f"rx64_stop_api{mode}.bin"] = bytes([bit | RADIO_PRELOAD | (4 << 1)]) + b"".join(
            [_rx64(joy(i, -15000), mode) for i in range(1, 10)] + [
            _rx64(joy(10, -15000, en | stop), mode), _rx64(joy(11, 500, 0), mode)])
        # paired with the RX64 source: a session start, samples that drive, a replayed one, a
        # broadcast, a foreign source, an older and a newer session
        seeds[f"rx64_paired_api{mode}.bin"] = bytes([bit | RADIO_PRELOAD | RADIO_PAIRED | (4 << 1)]) + b"".join(
            [_rx64(joy(i, 12000), mode) for i in range(12)] + [
            _rx64(joy(5, 30000), mode),
            xbee.encode_frame(xbee.Rx64(src64=0x0013A20040A00001, rssi=40, options=xbee.RX_OPT_ADDRESS_BROADCAST,
                                        data=joy(12, 30000)).to_bytes(), api_mode=mode),
            _rx64(joy(13, 30000), mode, 0x0013A20040BADBAD),
            _rx64(joy(14, 30000, session=0), mode),
            _rx64(joy(0, 9000, session=2), mode), _rx64(joy(1, 9000, session=2), mode)])
        # the XBee ADC joystick (I/O sample frames 0x82/0x83, radio.io_sample), paired with the
        # RX64 source: samples that drive, STOP, no enable, two samples per packet, a broadcast,
        # a 16-bit source
        seeds[f"io_paired_api{mode}.bin"] = bytes([bit | RADIO_PRELOAD | RADIO_PAIRED | (4 << 1)]) + b"".join(
            [_io64(_io([(700 + 10 * i, True, False)]), mode) for i in range(10)] + [
            _io64(_io([(900, True, True)]), mode),
            _io64(_io([(300, False, False)]), mode),
            _io64(_io([(520, True, False), (560, True, False)]), mode),
            _io64(_io([(800, True, False)]), mode, options=xbee.RX_OPT_ADDRESS_BROADCAST),
            xbee.encode_frame(xbee.RxIo16(src16=0x0001, rssi=40, options=0, data=_io([(800, True, False)])).to_bytes(),
                              api_mode=mode)])
        # several axes (wire.json radio: 1 .. the build's axes values), version 2 and 3, paired:
        # two-axis and three-axis samples, one with STOP, one axis more than a default build has
        axes = wire.BUILD_AXES
        seeds[f"rx64_axes_api{mode}.bin"] = bytes([bit | RADIO_PRELOAD | RADIO_PAIRED | (4 << 1)]) + b"".join(
            [_rx64(joy(i, [12000, -8000 + 500 * i, 3000][:1 + i % axes]), mode) for i in range(12)] + [
            _rx64(joy(12, [9000, 9000, 9000][:axes], rope_mm=4200), mode),
            _rx64(joy(13, [20000] * axes, en | stop), mode),
            _rx64(joy(14, [1000] * min(axes + 1, wire.JOY_MAX_AXES)), mode)])
        # 0x7E, 0x7D, 0x11 and 0x13 inside the payload: escaped in mode 2, raw in mode 1.
        seeds[f"escapes_api{mode}.bin"] = bytes([bit | RADIO_PRELOAD]) + _rx16(joy(0x7E7D, 0x1113), mode, 0x7D13)
        seeds[f"other_frames_api{mode}.bin"] = bytes([bit]) + b"".join([
            xbee.encode_frame(xbee.TxStatus(frame_id=1, status=0).to_bytes(), api_mode=mode),
            _rx16(b"\x4a\x01\x00\x05\x10\x00\x5e", mode),          # a version 1 payload: dropped
            _rx16(joy(9, 100), mode)[:-3],                          # cut short
            _rx16(joy(10, 100), mode)])
    return seeds


def table_seeds() -> dict[str, bytes]:
    """Seed inputs of fuzz_table: valid tables (one tap, three taps, the build's largest, each
    flag, a long last delay) and a few that each fail one check."""
    n = wire.SPEC["build"]["max_taps"]
    ring = wire.SPEC["build"]["ring_ticks"]
    gains_n = [ONE // n] * n
    gains_n[0] += ONE - sum(gains_n)
    seeds = {
        "one_tap.bin": bytes([0]) + table.encode_table([0], [ONE]),
        "three_taps.bin": bytes([TABLE_PREFIXES]) + _table(qualify_ticks=4, link_timeout_ticks=2, deadband_q15=300),
        "max_taps.bin": bytes([0]) + table.encode_table(list(range(n)), gains_n, qualify_ticks=n + 1),
        "long_delay.bin": bytes([0]) + table.encode_table([0, ring - 1], [ONE // 2, ONE // 2], qualify_ticks=ring),
        "bad_crc.bin": bytes([TABLE_FIX_CRC]) + _table()[:-1] + b"\x00",
        "bad_gain_sum.bin": bytes([TABLE_FIX_CRC]) + table.encode_table([0, 3], [ONE // 2, ONE // 2 + 1]),
        "own_tick.bin": bytes([TABLE_OWN_TICK]) + table.encode_table([0, 1], [ONE // 2, ONE // 2], sample_period_us=1000,
                                                                   qualify_ticks=50, link_timeout_ticks=20),
    }
    for flag in wire.SPEC["table"]["flags"]:
        seeds[f"flag_{flag['name'].lower()}.bin"] = bytes([0]) + _table(flags=1 << flag["bit"])
    # the actuator section (docs/firmware.md "Actuator compensation"): a valid one on two axes, one
    # whose second block releases above its engage point
    act = table.ActuatorBlock(deadband_pos_q15=4915, deadband_neg_q15=3300, scale_pos_q15=34000,
                              scale_neg_q15=30000, engage_q15=300, release_q15=100, rate_q15_per_tick=2731)
    seeds["set_actuator.bin"] = bytes([0]) + table.encode_set(
        [([0, 3, 7], [ONE // 2, ONE // 4, ONE // 4])], qualify_ticks=8, link_timeout_ticks=2, actuators=[act, act])
    seeds["set_bad_actuator.bin"] = bytes([TABLE_FIX_CRC]) + table.encode_set(
        [([0, 5], [ONE // 2, ONE // 2])], qualify_ticks=8, link_timeout_ticks=2,
        actuators=[act, {**act, "release_q15": 400}])
    # table sets (docs/firmware.md "Table sets"): one without a rope source (driven), one with
    # three tables and a COMMAND source (booted), one whose hysteresis is too wide for its gaps
    tabs = [([0, 3, 7], [ONE // 2, ONE // 4, ONE // 4]), ([0, 5], [ONE // 2, ONE // 2]), ([0], [ONE])]
    seeds["set_one_none.bin"] = bytes([0]) + table.encode_set(tabs[:1], qualify_ticks=8, link_timeout_ticks=2)
    seeds["set_three_command.bin"] = bytes([0]) + table.encode_set(
        tabs, [2000, 4500], rope_source="COMMAND", rope_stale_ticks=40, hysteresis_mm=100, robust_index=1,
        qualify_ticks=8, link_timeout_ticks=2)
    seeds["set_bad_breakpoints.bin"] = bytes([TABLE_FIX_CRC]) + table.encode_set(
        tabs, [2000, 4500], rope_source="COMMAND", rope_stale_ticks=40, hysteresis_mm=1000, qualify_ticks=8,
        link_timeout_ticks=2)
    return seeds


HARNESSES = {"serial": serial_seeds, "radio": radio_seeds, "table": table_seeds}


def write_corpus(out: Path) -> dict[str, int]:
    """Rewrite ``out/<harness>/`` with the seeds (old files removed); returns seeds per harness."""
    counts = {}
    for harness, make in HARNESSES.items():
        d = out / harness
        if d.exists():
            shutil.rmtree(d)
        d.mkdir(parents=True)
        seeds = make()
        for name, data in seeds.items():
            (d / name).write_bytes(data)
        counts[harness] = len(seeds)
    return counts


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--out DIR`` (default firmware/fuzz/corpus)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "corpus")
    args = ap.parse_args(argv)
    counts = write_corpus(args.out)
    print(", ".join(f"{h}: {n} seeds" for h, n in counts.items()), f"in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
