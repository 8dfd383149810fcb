"""The committed seed corpora of the libFuzzer harnesses (firmware/fuzz/corpus/) are what
firmware/fuzz/make_corpus.py writes from the host codecs, and they reach what they are for: the
serial seeds are well-formed requests whose table download is committed, the radio seeds are
XBee frames whose joystick samples move the preloaded table's output, the table seeds pass or
fail validation as named. The seeds are replayed through the native library (hil.firmware) with
the harness's own configuration byte, so a change of wire.json that makes a seed stale fails here.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from hil.firmware import Firmware
from host import adc_joystick, table, wire, xbee

ROOT = Path(__file__).resolve().parents[2]
FUZZ = ROOT / "firmware" / "fuzz"
CORPUS = FUZZ / "corpus"


def _make_corpus():
    spec = importlib.util.spec_from_file_location("make_corpus", FUZZ / "make_corpus.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


mc = _make_corpus()


def _seeds(harness: str) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((CORPUS / harness).iterdir())}


def test_committed_corpus_is_what_the_script_writes(tmp_path):
    counts = mc.write_corpus(tmp_path)
    assert set(counts) == {"serial", "radio", "table"}
    for harness in counts:
        fresh = {p.name: p.read_bytes() for p in sorted((tmp_path / harness).iterdir())}
        assert fresh == _seeds(harness), f"firmware/fuzz/corpus/{harness} is stale: run make_corpus.py"
        assert 5 <= len(fresh) <= 20 and all(len(b) < 1024 for b in fresh.values())


#: fuzz_make_table's ADC joystick calibration: mid-scale centre, 12 LSB inside each end
_ADC_MAX = int(wire.SPEC["radio"]["io_sample"]["adc_max_lsb"])
_HARNESS_ADC = {"adc_centre_lsb": (_ADC_MAX + 1) // 2, "adc_span_lsb": (_ADC_MAX + 1) // 2 - 12}


def _flash_with_preloaded(preload: bool) -> bytearray:
    """The harnesses' flash: two 1024-byte slots, slot A holding fuzz_make_table's image."""
    flash = bytearray(b"\xff" * 2048)
    if preload:
        img = mc._table(qualify_ticks=4, link_timeout_ticks=2, sequence=1, **_HARNESS_ADC)
        flash[:len(img)] = img
    return flash


def test_preloaded_table_matches_the_harness():
    """fuzz_common.h builds the same image in C (3 taps 0/3/7, qualify 4, link timeout 2)."""
    img = mc._table(qualify_ticks=4, link_timeout_ticks=2, sequence=1, **_HARNESS_ADC)
    assert table.validate_table(img, wire.DEFAULT_TICK_US) == 0
    text = (FUZZ / "fuzz_common.h").read_text()
    assert "ADC_CENTRE_LSB, (uint16_t)((WIRE_IO_ADC_MAX_LSB + 1u) / 2u))" in text
    assert "ADC_SPAN_LSB, (uint16_t)((WIRE_IO_ADC_MAX_LSB + 1u) / 2u - 12u))" in text
    assert "delays[FUZZ_TABLE_TAPS] = {0u, 3u, FUZZ_TABLE_MAX_DELAY}" in text
    assert "#define FUZZ_TABLE_QUALIFY 4u" in text and "#define FUZZ_TABLE_MAX_DELAY 7u" in text


def _replies(fw: Firmware) -> list[tuple[str, int | None]]:
    frames = wire.FrameParser().feed(fw.tx_take())
    return [(name, fields.get("status")) for name, fields in map(wire.decode_reply, frames)]


def test_serial_seeds_are_requests_and_the_download_commits(fwlib):
    seeds = _seeds("serial")
    for name, data in seeds.items():
        p = wire.FrameParser()
        frames = p.feed(data[2:])
        assert frames, name
        if name != "reset_counters.bin":          # the one with garbage in front
            assert p.dropped == 0 and p.skipped == 0 and p.pending == 0, name
    for name in ("download_commit.bin", "download_stalls.bin"):
        data = seeds[name]
        fw = Firmware(_flash_with_preloaded(bool(data[0] & mc.SERIAL_PRELOAD)), slot_size=1024, lib=fwlib)
        fw.serial_bytes(data[2:])
        seen = []
        for _ in range(50):
            fw.poll()
            fw.tick()
            seen += _replies(fw)
        assert ("COMMIT", 0) in seen, (name, seen)
        assert all(status in (0, None) for _, status in seen), (name, seen)
        assert fw.active_sequence == 2


def test_radio_seeds_are_frames_and_runs_move_the_output(fwlib):
    """Each radio seed is XBee frames; on an unpaired board (as fuzz_radio runs them without
    RADIO_PAIRED) no seed moves anything; the paired seeds, run as the harness does (PAIR_SET,
    a poll after every tick), move the output and hit every drop counter of the accept path."""
    for name, data in _seeds("radio").items():
        mode = 2 if data[0] & mc.RADIO_API2 else 1
        assert xbee.FrameParser(api_mode=mode).feed(data[1:]), name
        paired = bool(data[0] & mc.RADIO_PAIRED)
        fw = Firmware(_flash_with_preloaded(bool(data[0] & mc.RADIO_PRELOAD)), slot_size=1024, api_mode=mode,
                      lib=fwlib)
        if paired:
            fw.pair(0x0013A20040A00001, session=None)
        every = 1 << ((data[0] >> 1) & 7)
        outs = []
        for i, b in enumerate(data[1:], 1):
            fw.radio_bytes(bytes([b]))
            if i % every == 0:
                outs.append(fw.tick())
                if paired:
                    fw.poll()
        c = fw.counters
        if paired and name.startswith("io_"):
            # the ADC stick drives (at most the largest sample read without STOP, 790 LSB); the
            # broadcast and the 16-bit source are dropped
            top = int(adc_joystick.adc_to_q15(790, _HARNESS_ADC["adc_centre_lsb"], _HARNESS_ADC["adc_span_lsb"]))
            assert 0 < max(abs(v) for v in outs) <= top, (name, outs, top)
            assert c["radio_broadcast"] == 1 and c["radio_foreign"] == 1 and c["radio_dropped"] == 0, c
        elif paired and name.startswith("rx64_axes"):
            # several axes: the 1-, 2- and 3-axis samples drive (12000 on axis 0), STOP stops, the
            # sample of one axis more than the build has is dropped
            assert max(abs(v) for v in outs) == 12000, (name, outs)
            assert c["radio_dropped"] == 1 and c["radio_samples"] >= 12, c
            assert fw.axis_input(1) == 0 and fw.axis_input(2) == 0      # STOP held, then the dropped one
        elif paired:
            assert max(abs(v) for v in outs) == 12000, (name, outs)
            assert c["radio_stale"] >= 2 and c["radio_broadcast"] == 1 and c["radio_foreign"] == 1, c
            assert c["radio_session_wait"] >= 2 and c["radio_dropped"] == 0, c
        else:
            assert max(abs(v) for v in outs or [0]) == 0, name
            if name.startswith(("rx16_run", "rx64_stop")):
                assert c["radio_foreign"] > 0 and c["radio_dropped"] == 0, (name, c)
        if name.startswith("other_frames"):
            assert c["radio_dropped"] >= 2, name


@pytest.mark.parametrize("name,code", [
    ("one_tap.bin", "OK"), ("three_taps.bin", "OK"), ("max_taps.bin", "OK"), ("long_delay.bin", "OK"),
    ("flag_stop_immediate.bin", "OK"), ("flag_no_drive.bin", "OK"), ("own_tick.bin", "OK"),
    ("bad_crc.bin", "BAD_CRC"), ("bad_gain_sum.bin", "BAD_GAIN_SUM"), ("set_one_none.bin", "OK"),
    ("set_three_command.bin", "OK"), ("set_bad_breakpoints.bin", "BAD_BREAKPOINTS")])
def test_table_seeds_validate_as_named(name, code):
    data = _seeds("table")[name]
    img = bytearray(data[1:])
    tick = wire.DEFAULT_TICK_US
    if data[0] & mc.TABLE_OWN_TICK:
        off = wire.field_offsets(wire.SPEC["table"]["header"])["sample_period_us"]
        tick = int.from_bytes(img[off:off + 4], "little")
        assert tick != wire.DEFAULT_TICK_US
    # BAD_CRC with the fix-CRC bit set: the harness rewrites the CRC, so the seed reaches the
    # checks behind it; unfixed it is refused for its CRC.
    assert table.validate_table(bytes(img), tick) == wire.ERRORS[code]
