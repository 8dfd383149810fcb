"""The project's two UART receivers give the same verdicts (issue 16): the link emulator's receive
model (host.link.uart.receive with RX_16550, a formula over start edges and rates) and the
LPC1768 emulator's waveform receiver (hil.lpc1768_serial.LineReceiver, which samples a line's
levels with its own clock). They are written differently on purpose; where a test here fails,
one of them is wrong.

What each can see: the model knows which bit a sample falls in; the waveform receiver sees only
levels, so a sample in a neighbouring bit of the same level goes unnoticed. The characters are
chosen so that it cannot: 0x55 alone on the line (start, data and stop alternate 0, 1, 0, ...,
so a sample in any neighbouring bit reads the wrong level), and back to back with one stop bit
0xFF from a faster sender (the start bit is the frame's only falling edge, so a receiver that
misses it finds the next frame's, as the model says; a stop sample late in the next start bit is
a framing error) and 0x7F from a slower one (its stop sample early in data bit 8, a 0, is a
framing error; a slower sender's start edges are never missed, so the falling edge into bit 8
is never taken for one).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.lpc1768_serial import Line, LineReceiver, SerialFormat
from host.link.uart import RX_16550, RX_FULL_FRAME, RxTiming, UartReceiver, receive, start_edges

RX_BAUD = 16e6 / (16 * 9)   # the module's 111,111 baud: the board's UART1 rate


def waveform_verdicts(edges: list[float], data: bytes, tx_baud: float, stop_bits: int,
                      rx_baud: float) -> tuple[list[bool], list[float]]:
    """Per character sent at ``edges``: did LineReceiver deliver it exactly (no framing error),
    and the delivery times of those it did."""
    line = Line()
    fmt_tx = SerialFormat(tx_baud, stop_bits=stop_bits)
    for e, b in zip(edges, data):
        line.add(e, b, fmt_tx)
    got = [False] * len(edges)
    times = []
    for c in LineReceiver(line).take_until(SerialFormat(rx_baud), edges[-1] + 1.0):
        # the start edge this character was taken at: its delivery is rearm bit times after it
        edge = c.t - RX_16550.rearm_bits / rx_baud
        i = int(np.argmin(np.abs(np.asarray(edges) - edge)))
        assert abs(edges[i] - edge) < 1e-9, "the waveform receiver took an edge that is no start edge"
        if c.byte == data[i] and not c.framing_error:
            got[i] = True
            times.append(c.t)
    return got, times


def test_a_lone_0x55_is_received_by_both_over_the_same_rate_ratios() -> None:
    """Sender rates from 12 % slow to 12 % fast, one character each with the line idle after
    it: both receivers accept exactly the same ratios (the 16550's window: its samples at
    (1/32 + k + 1/2) of its bits must fall in the sender's bit k, k = 0..9)."""
    accepted = []
    for rho in np.linspace(0.88, 1.12, 961):
        tx = RX_BAUD * float(rho)
        model = receive([0.0], tx, RX_BAUD, timing=RX_16550).intact[0]
        wave, _ = waveform_verdicts([0.0], b"\x55", tx, 1, RX_BAUD)
        assert model == wave[0], f"rho {rho:.5f}: model {model}, waveform {wave[0]}"
        accepted.append(model)
    acc = np.linspace(0.88, 1.12, 961)[np.asarray(accepted)]
    # the window worked by hand: slow side 9.53125 rho >= 9, fast side 8.53125 rho < 9
    assert acc.min() == pytest.approx(9 / 9.53125, abs=2.5e-4)
    assert acc.max() == pytest.approx(9 / 8.53125, abs=2.5e-4)


def test_random_lone_characters_received_whole_by_the_model_are_received_by_the_waveform() -> None:
    """Any byte: where the model says intact, the waveform receiver delivers that byte."""
    rng = np.random.default_rng(1616)
    for _ in range(400):
        tx = RX_BAUD * float(rng.uniform(0.93, 1.07))
        b = int(rng.integers(0, 256))
        if receive([0.0], tx, RX_BAUD, timing=RX_16550).intact[0]:
            wave, _ = waveform_verdicts([0.0], bytes([b]), tx, 1, RX_BAUD)
            assert wave[0], f"byte {b:#04x} at {tx:.1f} baud"


@pytest.mark.parametrize("seed", range(4))
def test_back_to_back_streams_lose_the_same_characters_at_the_same_times(seed: int) -> None:
    """Streams 8N1 with random gaps (none, under a bit, several bits) at senders 8 % slow to
    5.4 % fast (0x7F slower, 0xFF faster: see the top): the same characters are lost, and the
    received ones arrive at the same times (UartReceiver with RX_16550, what the link emulator
    runs for the board's UART1)."""
    rng = np.random.default_rng(seed)
    for _ in range(60):
        # up to 9 / 8.53125 = 1.0549 fast: beyond it the model sees data bit 8 sampled in the
        # stop bit, which 0xFF cannot show (both 1); the lone 0x55 covers it
        tx = RX_BAUD * float(rng.uniform(0.92, 1.0545))
        n = int(rng.integers(2, 30))
        gaps = rng.choice([0.0, 0.0, 0.0, 0.3 / tx, 2.5 / tx], size=n)
        edges = list(np.cumsum(np.r_[0.0, 10.0 / tx + gaps[:-1]]))
        model = list(receive(edges, tx, RX_BAUD, timing=RX_16550).intact)
        byte = b"\xff" if tx >= RX_BAUD else b"\x7f"
        wave, times = waveform_verdicts(edges, byte * n, tx, 1, RX_BAUD)
        assert model == wave, f"tx {tx:.1f} baud: model {model}, waveform {wave}"
        r = UartReceiver(RX_16550)
        got = []
        for i, e in enumerate(edges):
            got += r.push(e, i, tx, RX_BAUD)
        got += r.settle_idle(math.inf)
        assert [i for _, i in got] == [i for i, ok in enumerate(model) if ok]
        assert [t for t, _ in got] == pytest.approx(times, abs=1e-12)


def test_the_two_receivers_differ_only_in_when_they_look_again() -> None:
    """The PC's 115200 8N1 burst into 111,111: the conservative receiver (the module's,
    RX_FULL_FRAME: looks again after 10 of its bits) loses every second byte, the 16550-style
    one (looks again after 9.53) none: 10 / 115200 = 86.8 us >= 9.53 / 111,111 = 85.8 us."""
    edges = start_edges(0.0, 20, 115200, stop_bits=1)
    assert receive(edges, 115200, RX_BAUD).intact == (True, False) * 10
    assert receive(edges, 115200, RX_BAUD, timing=RX_16550).intact == (True,) * 20
    wave, _ = waveform_verdicts(edges, b"\xff" * 20, 115200, 1, RX_BAUD)
    assert wave == [True] * 20


def test_rx_timing_refuses_a_receiver_that_looks_again_before_its_stop_sample() -> None:
    with pytest.raises(ValueError, match="rearm_bits"):
        RxTiming(detect_bits=0.0, rearm_bits=9.4)
    with pytest.raises(ValueError, match="detect_bits"):
        RxTiming(detect_bits=0.6, rearm_bits=11.0)
    assert RX_FULL_FRAME.rearm_bits == 10.0 and RX_16550.rearm_bits == pytest.approx(9.53125)
