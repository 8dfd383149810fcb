"""The serial rates of the XBee link (issue 16, defect 2): the UART receive model
(host.link.uart.receive) against hand-computed cases, the module's real rate from its 16 MHz
clock, and the link emulator with hosts whose rate or stop bits do not match the module's.

Figures used below, worked by hand:

- XBee BD 7: 16e6 / (16 x 9) = 111,111.1 baud, a character (and a receiver frame) 90.0 us.
- A PC at 115200: 8N1 86.806 us a character, 8N2 95.486 us; its receiver frame 86.806 us.
- The board's old UART1 divisor 13 from 24 MHz: 115,384.6 baud, a frame 86.667 us.
- rho = R_tx / R_rx; mid-bit sampling holds for 18/19 <= rho < 20/19 back to back at 8N1;
  the receiver takes every edge iff rho <= (9 + stop bits) / 10.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

from host import wire, xbee
from host.joystick import joystick_tx_frame
from host.link import LinkEmulator, XBeePair
from host.link.module import BOARD_RADIO_BAUD, baud_of, real_baud_of
from host.link.uart import SerialSettings, UartReceiver, char_time_s, receive, receive_char, start_edges

XBEE_115200 = 16e6 / (16 * 9)     # 111,111.1 baud
OLD_BOARD = 24e6 / (16 * 13)      # 115,384.6 baud
US = 1e-6


# --------------------------------------------------------------------------- the receive model

def test_exact_rate_stream_back_to_back_is_received_whole() -> None:
    edges = start_edges(0.0, 50, 115200, stop_bits=1)
    r = receive(edges, 115200, 115200)
    assert r.intact == (True,) * 50
    assert r.ready_s == pytest.approx(edges[-1] + 10 / 115200)


def test_115200_one_stop_bit_into_111111_loses_every_second_byte() -> None:
    """86.806 us characters into a 90.0 us receiver frame: character 1 starts at 86.8 us while
    the receiver is still in its stop bit (until 90.0 us): lost. Character 2 starts at 173.6 us,
    taken; its stop sample at 173.6 + 85.5 = 259.1 us is before character 3's edge at 260.4 us:
    intact; character 3 comes before 173.6 + 90.0 = 263.6 us: lost; and so on."""
    edges = start_edges(0.0, 10, 115200, stop_bits=1)
    assert edges[1] == pytest.approx(86.806 * US, abs=1e-9)
    r = receive(edges, 115200, XBEE_115200)
    assert r.intact == (True, False) * 5
    assert r.ready_s == pytest.approx(edges[8] + 90.0 * US)
    # the characters taken are good, the ones lost were never looked at
    taken = receive_char(edges[2], 115200, XBEE_115200, ready_s=90.0 * US, next_edge_s=edges[3])
    assert taken.looking and taken.intact and taken.ready_s == pytest.approx(263.6 * US, abs=0.02 * US)
    missed = receive_char(edges[3], 115200, XBEE_115200, ready_s=taken.ready_s)
    assert not missed.looking and missed.ready_s == taken.ready_s


def test_115200_two_stop_bits_into_111111_loses_nothing() -> None:
    """95.486 us a character >= the 90.0 us frame: every edge is taken."""
    edges = start_edges(0.0, 100, 115200, stop_bits=2)
    assert edges[1] == pytest.approx(95.486 * US, abs=1e-9)
    assert receive(edges, 115200, XBEE_115200).intact == (True,) * 100


def test_a_gap_between_characters_lets_the_slow_receiver_recover() -> None:
    """8N1 at 115200 with idle line between characters: the receiver frame outlasts the
    character by 90.0 - 86.806 = 3.194 us, so a gap of 3.3 us saves every byte, 3.0 us none."""
    assert 10 / XBEE_115200 - 10 / 115200 == pytest.approx(3.194 * US, abs=1e-9)
    assert receive(start_edges(0.0, 20, 115200, gap_s=3.3 * US), 115200, XBEE_115200).intact == (True,) * 20
    assert receive(start_edges(0.0, 20, 115200, gap_s=3.0 * US), 115200, XBEE_115200).intact == (True, False) * 10


@pytest.mark.parametrize("sign", [-1, +1])
def test_rate_ratio_just_inside_and_just_outside_one_nineteenth(sign: int) -> None:
    """Back to back at 8N1. A slower sender (rho < 1): its stop sample at 9.5 rho bit times must
    not be before its stop bit (9): rho = 1 - 0.99/19 keeps every byte, 1 - 1.01/19 none. A
    faster sender (rho > 1): the stop sample must come before the next edge (10 bit times):
    rho = 1 + 0.99/19 keeps the bytes it takes (every second one: the receiver looks again only
    after 10 of its bits), 1 + 1.01/19 none."""
    rx = 100000.0
    inside = rx * (1 + sign * 0.99 / 19)
    outside = rx * (1 + sign * 1.01 / 19)
    got_in = receive(start_edges(0.0, 10, inside), inside, rx).intact
    got_out = receive(start_edges(0.0, 10, outside), outside, rx).intact
    assert got_in == ((True,) * 10 if sign < 0 else (True, False) * 5)
    assert got_out == (False,) * 10


def test_a_lone_character_tolerates_a_faster_sender_up_to_one_seventeenth() -> None:
    """With idle line after it only the data bits bind a fast sender: bit 8's sample at 8.5 rho
    must be before 9, rho < 18/17. The slow side stays 18/19 (the stop sample)."""
    rx = 100000.0
    assert receive([0.0], rx * (1 + 1.01 / 19), rx).intact == (True,)
    assert receive([0.0], rx * (1 + 0.99 / 17), rx).intact == (True,)
    assert receive([0.0], rx * (1 + 1.01 / 17), rx).intact == (False,)
    assert receive([0.0], rx * (1 - 1.01 / 19), rx).intact == (False,)


def test_module_into_a_board_at_115385_loses_nothing_but_the_board_back_loses_every_second() -> None:
    """The module's 8N1 at 111,111 (90 us) into a receiver at 115,384.6 (3.85 % fast): rho =
    0.963 >= 18/19 = 0.947, and the receiver's 86.7 us frame ends before the next 90 us edge:
    no loss. The board sending 8N1 at 115,384.6 (86.7 us) into the module's 90 us frame:
    rho = 1.038, every second byte of a burst lost."""
    rho = XBEE_115200 / OLD_BOARD
    assert rho == pytest.approx(0.963, abs=1e-3) and rho >= 18 / 19
    assert 10 / OLD_BOARD == pytest.approx(86.667 * US, abs=1e-9)
    assert receive(start_edges(0.0, 100, XBEE_115200), XBEE_115200, OLD_BOARD).intact == (True,) * 100
    assert receive(start_edges(0.0, 10, OLD_BOARD), OLD_BOARD, XBEE_115200).intact == (True, False) * 5
    # the module at 111,111 into a PC at 115200 (3.7 % fast): no loss either
    assert receive(start_edges(0.0, 100, XBEE_115200), XBEE_115200, 115200).intact == (True,) * 100


def test_a_stream_goes_on_from_where_the_receiver_was() -> None:
    edges = start_edges(0.0, 6, 115200)
    whole = receive(edges, 115200, XBEE_115200)
    first = receive(edges[:3], 115200, XBEE_115200, next_edge_s=edges[3])
    rest = receive(edges[3:], 115200, XBEE_115200, ready_s=first.ready_s)
    assert first.intact + rest.intact == whole.intact and rest.ready_s == whole.ready_s


def test_edges_closer_than_a_character_are_refused() -> None:
    with pytest.raises(ValueError, match="character time"):
        receive([0.0, 5 * US], 115200, 115200)
    with pytest.raises(ValueError, match="stop_bits"):
        SerialSettings(115200, 3)
    with pytest.raises(ValueError, match="baud"):
        SerialSettings(0.0)
    assert SerialSettings(115200, 2).char_time_s == char_time_s(115200, 2) == pytest.approx(95.486 * US, abs=1e-9)


def test_the_incremental_receiver_is_the_model() -> None:
    """UartReceiver (what the emulator runs) gives what receive gives, on random streams of
    random rates, stop bits and gaps, pushed one character at a time."""
    rng = np.random.default_rng(16)
    for _ in range(200):
        rx = float(rng.uniform(90000, 130000))
        # a third of the streams between 20/19 and 18/17: intact only with idle line after
        tx = float(rx * rng.uniform(1.053, 1.058) if rng.random() < 1 / 3 else rng.uniform(90000, 130000))
        stop = int(rng.integers(1, 3))
        n = int(rng.integers(1, 40))
        gaps = rng.choice([0.0, 0.0, 2e-6, 5e-6, 1e-4], size=n)
        edges = list(np.cumsum(np.r_[0.0, char_time_s(tx, stop) + gaps[:-1]]))
        want = receive(edges, tx, rx).intact
        r = UartReceiver()
        got = []
        for i, e in enumerate(edges):
            got += r.push(e, i, tx, rx)
        got += r.settle_idle(math.inf)
        assert [b for _, b in got] == [i for i, ok in enumerate(want) if ok]
        assert r.framing_errors == want.count(False)
        assert all(t == pytest.approx(edges[b] + 10 / rx) for t, b in got)


# --------------------------------------------------------------------------- the module's real rate

def test_real_rates_from_the_16_mhz_clock() -> None:
    """16e6 / (16 x round(1e6 / R)) for every standard BD, and the same nearest divisor for a
    non-standard BD (the value is the rate)."""
    want = {0: 16e6 / (16 * 833), 1: 16e6 / (16 * 417), 2: 16e6 / (16 * 208), 3: 16e6 / (16 * 104),
            4: 16e6 / (16 * 52), 5: 16e6 / (16 * 26), 6: 16e6 / (16 * 17), 7: 16e6 / (16 * 9)}
    for bd, rate in want.items():
        assert real_baud_of(bd) == pytest.approx(rate, rel=1e-12)
    assert round(real_baud_of(7)) == 111111 and real_baud_of(7) / baud_of(7) - 1 == pytest.approx(-0.0355, abs=1e-4)
    assert real_baud_of(6) / baud_of(6) - 1 == pytest.approx(0.0212, abs=1e-4)
    assert real_baud_of(0x1C200) == pytest.approx(XBEE_115200)
    assert real_baud_of(250000) == 250000.0
    assert real_baud_of(0x80) == pytest.approx(16e6 / (16 * 7813))   # 7812.5 rounds up


def test_the_board_radio_rate_and_the_default_hosts() -> None:
    """Side A: the PC at the nominal rate with two stop bits; side B: the board's UART1 rate,
    wire.json's radio.module_uart_* (host.wire.RADIO_UART_BAUD), exactly the module's BD 7 rate."""
    assert BOARD_RADIO_BAUD == wire.RADIO_UART_BAUD == real_baud_of(7) == pytest.approx(XBEE_115200, rel=1e-12)
    assert wire.SPEC["radio"]["module_uart_divisor"] == round(1e6 / 115200) == 9
    pair = XBeePair()
    assert pair.a.baud == pair.b.baud == 115200 and pair.a.real_baud == pytest.approx(XBEE_115200)
    assert pair.host_settings("a") == SerialSettings(115200.0, 2)
    assert pair.host_settings("b") == SerialSettings(BOARD_RADIO_BAUD, 1)
    pair.set_host("b", baud=OLD_BOARD)
    assert pair.host_settings("b") == SerialSettings(OLD_BOARD, 1)
    with pytest.raises(ValueError, match="stop_bits"):
        pair.set_host("a", stop_bits=3)
    with pytest.raises(ValueError, match="baud"):
        XBeePair(b_baud=-1.0)


# --------------------------------------------------------------------------- the emulator

def _burst(pair: XBeePair, n: int = 20) -> bytes:
    return b"".join(joystick_tx_frame(k, 1000 + k, dest64=pair.b.addr64) for k in range(n))


def _run_burst(pair: XBeePair, n: int = 20) -> tuple[list, dict]:
    burst = _burst(pair, n)
    pair.write("a", burst, 0.0)
    frames = [xbee.parse_frame(f) for f in xbee.FrameParser(2).feed(pair.read("b", 1.0))]
    pair.read("a", 1.0)
    return frames, pair.counters()


def test_pc_at_115200_one_stop_bit_loses_frames_two_stop_bits_none() -> None:
    """A burst of 20 joystick frames (542 bytes back to back) from a PC at 115200: with one stop
    bit every second byte is lost at module A (271 framing errors) and its parser drops every
    frame; with two stop bits all 20 arrive at the board."""
    frames, c = _run_burst(XBeePair(a_stop_bits=1))
    n_bytes = len(_burst(XBeePair()))
    assert n_bytes == 542
    assert c["a"]["framing_errors"] == n_bytes // 2
    assert c["a"]["parser"]["frames"] == 0 and c["a"]["tx_requests"] == 0
    assert c["a"]["parser"]["bytes_discarded"] + c["a"]["parser"]["bad_checksum"] + c["a"]["parser"]["bad_length"] > 0
    assert frames == []
    frames, c = _run_burst(XBeePair())  # the default: two stop bits
    assert c["a"]["framing_errors"] == 0 and c["a"]["parser"]["frames"] == 20
    assert [f.data for f in frames] == [wire.encode_joystick(k, [1000 + k]) for k in range(20)]


def test_one_frame_per_tick_at_one_stop_bit_is_lost_too() -> None:
    """One frame every 5 ms is still a burst of 27 bytes or so (API mode 2 escapes some): each
    loses every second byte."""
    pair = XBeePair(a_stop_bits=1)
    n, lost = 0, 0
    for k in range(20):
        f = joystick_tx_frame(k, k, dest64=pair.b.addr64)
        lost += len(f) // 2
        pair.write("a", f, k * 0.005)
        n += len(xbee.FrameParser(2).feed(pair.read("b", k * 0.005)))
    c = pair.counters()["a"]
    assert n == 0 and c["parser"]["frames"] == 0 and c["framing_errors"] == lost


@pytest.mark.parametrize("board_baud", [None, OLD_BOARD], ids=["board-111111", "board-115385"])
def test_module_b_to_the_board_loses_nothing(board_baud: float | None) -> None:
    """Module B's RX frames (8N1 at 111,111, back to back) to a board at 111,111 (the default)
    or at the old 115,385: the board's UART gets every byte."""
    pair = XBeePair(b_baud=board_baud)
    frames, c = _run_burst(pair)
    assert len(frames) == 20 and c["b"]["host"]["framing_errors"] == 0
    assert c["b"]["host"]["bytes_received"] == c["b"]["bytes_out"] > 20 * 20


def test_module_b_bytes_reach_the_board_when_due() -> None:
    """At 111,111 into 111,111 a byte is the board's at its UART's stop-bit sample, (1/32 + 9.5)
    bit times = 85.78 us after the module starts it (the LPC17xx's 16550-style receiver,
    RX_16550), the next ones 90 us apart."""
    pair = XBeePair()
    pair.write("a", joystick_tx_frame(0, 5, dest64=pair.b.addr64), 0.0)
    t = 0.0
    while pair.b.next_output_edge_s() is None:
        t += 1e-4
        pair.advance(t)
    e0 = pair.b.next_output_edge_s()
    assert (1 / 32 + 9.5) / XBEE_115200 == pytest.approx(85.78 * US, abs=0.005 * US)
    assert pair.read("b", e0 + 85.7 * US) == b""
    assert len(pair.read("b", e0 + 85.9 * US)) == 1
    assert len(pair.read("b", e0 + 2 * 90.0 * US + 85.9 * US)) == 2


@pytest.mark.parametrize("board_baud, lost", [(OLD_BOARD, True), (None, False)],
                         ids=["board-115385", "board-111111"])
def test_a_burst_from_the_board_back_to_module_b(board_baud: float | None, lost: bool) -> None:
    """The firmware sends nothing on its radio UART today; if it sent a burst 8N1 at the old
    115,385 the module would lose every second byte (rho = 1.038); at 111,111 none."""
    pair = XBeePair(b_baud=board_baud)
    burst = b"".join(joystick_tx_frame(k, k, dest64=pair.a.addr64) for k in range(10))
    pair.write("b", burst, 0.0)
    got = xbee.FrameParser(2).feed(pair.read("a", 1.0))
    c = pair.counters()["b"]
    assert c["framing_errors"] == (len(burst) // 2 if lost else 0)
    assert len(got) == (0 if lost else 10)


def test_writes_split_anywhere_give_what_one_write_gives() -> None:
    """A burst written in pieces (each as soon as the host's line is free) is the same stream:
    the last character of a piece waits for the next piece's first edge before its verdict.
    (At rho = 1.055, between 20/19 and 18/17, a character is intact with idle line after it but
    not with the next one back to back: every byte of the burst but the last is lost, split or
    not.)"""
    for stop, tx in ((1, 115200.0), (1, XBEE_115200 * 1.055), (2, 115200.0)):
        whole = XBeePair(a_baud=tx, a_stop_bits=stop)
        burst = _burst(whole, 5)
        whole.write("a", burst, 0.0)
        whole.advance(1.0)
        split = XBeePair(a_baud=tx, a_stop_bits=stop)
        rng = np.random.default_rng(stop)
        i, t = 0, 0.0
        while i < len(burst):
            j = min(len(burst), i + int(rng.integers(1, 9)))
            split.write("a", burst[i:j], t)
            if rng.random() < 0.5:  # the next piece now, or just as the line frees
                t = split.hosts["a"].tx_free_s
            i = j
        split.advance(1.0)
        assert split.counters()["a"]["framing_errors"] == whole.counters()["a"]["framing_errors"]
        if tx > 116000:
            assert whole.counters()["a"]["framing_errors"] == len(burst) - 1
        assert split.counters()["a"]["parser"] == whole.counters()["a"]["parser"]


def test_a_pc_at_exactly_9600_reading_a_module_at_bd_3() -> None:
    """What the conservative receiver gives when the module is the faster one: at BD 3 the
    module really runs at 9615.4 (+0.16 %), so a PC at exactly 9600 takes only every second
    byte of each answer (a receiver that looks again at its stop sample would take them all);
    a PC at the module's real rate takes every byte. At BD 7 the module is the slower one."""
    for a_baud, lost in ((None, True), (real_baud_of(3), False)):
        pair = XBeePair(bd=3, a_baud=a_baud)
        req = xbee.encode_frame(xbee.AtCommand(1, b"VR").to_bytes(), 2)
        pair.write("a", req, 0.0)
        got = pair.read("a", 1.0)
        resp = xbee.encode_frame(xbee.AtResponse(1, b"VR", 0, b"\x10\xef").to_bytes(), 2)
        assert pair.counters()["a"]["framing_errors"] == 0       # 9600 8N2 into 9615: fine
        assert pair.counters()["a"]["host"]["framing_errors"] == (len(resp) // 2 if lost else 0)
        assert (got == resp) is not lost


def test_real_time_emulator_counts_framing_errors_of_a_pc_at_one_stop_bit() -> None:
    """Through a pty: a PC whose UART sends 8N1 (--a-stop-bits 1) loses bytes at module A."""
    with LinkEmulator(a_stop_bits=1) as emu:
        fa = os.open(emu.endpoints["a"], os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(fa, _burst(emu.pair, 5))
            deadline = time.monotonic() + 5.0
            while emu.counters()["a"]["host"]["bytes_sent"] == 0 and time.monotonic() < deadline:
                time.sleep(0.005)
            assert emu.wait_idle(10.0)
            c = emu.counters()["a"]
            assert c["framing_errors"] > 0 and c["parser"]["frames"] < 5
        finally:
            os.close(fa)


# --------------------------------------------------------------------------- the host tools

def test_joystick_sender_opens_its_xbee_port_with_two_stop_bits() -> None:
    """host.joystick's port to the XBee sends 8N2 (on a pty too, which keeps the setting) and
    still talks to the emulator's module; the board's protocol port (host.device, UART0 over
    USB, no XBee) stays at one stop bit."""
    import termios

    import serial

    from host import device
    from host.joystick import XBEE_STOP_BITS, JoystickSender

    assert XBEE_STOP_BITS == serial.STOPBITS_TWO
    with LinkEmulator() as emu:
        s = JoystickSender(emu.endpoints["a"], dest64=emu.pair.b.addr64)
        try:
            assert s.ser.stopbits == serial.STOPBITS_TWO and s.ser.bytesize == 8 and s.ser.parity == "N"
            assert termios.tcgetattr(s.ser.fd)[2] & termios.CSTOPB
            assert s.query("BD", timeout_s=2.0) == b"\x00\x00\x00\x07"
        finally:
            s.close()
    master, slave = os.openpty()
    try:
        d = device.Device(os.ttyname(slave))
        assert d._ser.stopbits == serial.STOPBITS_ONE
        d._ser.close()
    finally:
        os.close(master), os.close(slave)
