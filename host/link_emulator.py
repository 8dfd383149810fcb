"""Two emulated XBee 802.15.4 (Series 1) modules joined by a simulated radio channel.

Each module speaks the XBee API (mode 1 or 2, see :mod:`host.xbee`) on its serial
side and sends/receives over a shared :class:`host.channel.Channel`. It answers AT
commands (local 0x08/0x09 and remote 0x17), transmits TX16/TX64 requests with the
channel's CSMA/ACK/retry/loss model, reports TX status, and hands received frames
to its host as RX16 (sender has a 16-bit MY) or RX64 (sender's MY is 0xFFFE/0xFFFF).
The serial line is modelled character by character in both directions, since a pty has no
baud rate: each module's UART runs at the real rate its 16 MHz clock makes for BD
(:func:`~host.link.module.real_baud_of`: BD 7, "115200", is 111,111 baud; AT BD reports the
nominal value) and sends 8N1; the host end of each line has its own rate and stop bits
(``XBeePair(a_baud=, a_stop_bits=, b_baud=, b_stop_bits=)``; by default the PC on A at the
nominal rate with two stop bits, the board on B at its UART1 rate,
:data:`~host.link.module.BOARD_RADIO_BAUD`, with one). Every character goes through the UART
receive model :func:`host.link.uart.receive` (mid-bit samples of a receiver that looks for the
next start edge only after its own stop bit); one not received intact is dropped and counted
as a framing error (the module's ``framing_errors``, the host side's ``host`` counters), so a
PC sending 115200 8N1 into a module at 111,111 loses every second byte of a frame, as a real
one does. Not modelled on the line: noise, the phase of a receiver's 16x oversampling clock,
parity, breaks, flow control, and the wrong byte a real UART may make of a character it
samples wrongly (here it is dropped, never invented).

Two ways to use it:

1. In-process, deterministic, no threads or ptys (the simulation's use)::

    >>> from host.link_emulator import XBeePair
    >>> from host.channel import Channel
    >>> from host.xbee import Tx64, encode_frame, FrameParser, parse_frame
    >>> pair = XBeePair(channel=Channel(seed=7), api_mode=2)
    >>> round(pair.a.real_baud), pair.host_settings("a").describe()
    (111111, '115200 8N2')
    >>> b64 = pair.b.addr64
    >>> pair.write("a", encode_frame(Tx64(1, b64, 0, b"hi").to_bytes(), 2), t_s=0.0)
    >>> rx = FrameParser(api_mode=2).feed(pair.read("b", t_s=0.010))
    >>> parse_frame(rx[0]).data
    b'hi'

   A simulation loop, one joystick sample per 5 ms tick from module A to a
   firmware whose radio UART is module B::

       from host.joystick import joystick_tx_frame
       for k, v in enumerate(profile):                 # per-tick int16 values
           t = k * 0.005
           pair.write("a", joystick_tx_frame(k, int(v), api_mode=2), t)
           fw_radio_bytes(pair.read("b", t))           # bytes due by this tick

   ``write(side, bytes, t_s)`` gives bytes the host sends to module ``side`` ("a" or
   "b") at time ``t_s``; ``read(side, t_s)`` returns the bytes that host's UART has
   received from its module by ``t_s`` (a frame can be split across calls, as on a real
   UART). Call with non-decreasing times. ``next_event_s()`` is the time of the
   next thing that will happen (or None). Counters: ``pair.counters()``.

2. As a real process or background thread on new ptys, existing ttys (``open:PATH``)
   or TCP sockets::

    emu = LinkEmulator(a="pty", b="tcp-client:127.0.0.1:4444", channel=Channel(seed=1))
    emu.start(); print(emu.endpoints)      # {'a': '/dev/pts/7', 'b': 'tcp-client:...'}
    ...; emu.stop(); print(emu.counters())

   or ``python -m host.link_emulator --a pty --b pty --seed 1 --loss 0.02``, which
   prints ``module A: /dev/pts/N`` and ``module B: ...`` lines, runs until killed
   or ``--duration`` s, and prints the counters at exit.

The code lives in the package :mod:`host.link`, one room per part: the module model
(:mod:`host.link.module`: AT parameters as data, :class:`~host.link.module.AtEffect`),
the discrete-event pair (:mod:`host.link.pair`), the serial endpoints
(:mod:`host.link.endpoints`: pty, tty, tcp), the real-time runner
(:mod:`host.link.realtime`) and the command line (:mod:`host.link.cli`). This module
keeps the names importable from here and ``python -m host.link_emulator`` working.

AT parameters (values big-endian, like the module): AP (1..2), HV, VR, SH, SL, MY,
DH, DL, NI (string, up to 20 chars), CE, CH (0x0B..0x1A), ID, BD (0..7 or a
non-standard rate 0x80..250000), RR (0..6), MM (0..3), PL (0..4), EC and EA (CCA and
ACK failure counts, write 0 to clear), DB (RSSI of the last packet, read only); WR,
AC, FR, RE as commands (WR no-op, AC applies queued values, FR answers OK then a
modem status 1, RE restores defaults). Unknown commands get status 2, bad values
status 3. Unlike a real module, SH, SL, HV and VR are writable here so a test can
emulate other hardware; an AP or BD change takes effect after its response.

Not emulated: transparent (AT, AP=0) mode and the +++ escape, sleep, hardware flow
control, and a limit on the module's TX buffer (frames queue for the radio without
bound); a non-standard BD (0x80..250000) reads back as sent, where a real S1 stores the
rate its clock makes. (I/O sampling is emulated: ``XBeePair.set_pins``.)
"""

from __future__ import annotations

import sys

from host.link.cli import build_channel, main
from host.link.endpoints import PtyEndpoint, TcpEndpoint, TtyEndpoint, make_endpoint
from host.link.module import (AT_PARAMS, BAUD_BY_BD, BOARD_RADIO_BAUD, DEFAULT_SH, DEFAULT_SL,
                              UART_BITS_PER_BYTE, AtEffect, AtParam, ModuleCounters, XBeeModule, baud_of,
                              real_baud_of)
from host.link.pair import HostSide, XBeePair
from host.link.realtime import LinkEmulator
from host.link.uart import SerialSettings, receive

__all__ = ["AT_PARAMS", "BAUD_BY_BD", "BOARD_RADIO_BAUD", "DEFAULT_SH", "DEFAULT_SL", "UART_BITS_PER_BYTE",
           "AtEffect", "AtParam", "HostSide", "LinkEmulator", "ModuleCounters", "PtyEndpoint", "SerialSettings",
           "TcpEndpoint", "TtyEndpoint", "XBeeModule", "XBeePair", "baud_of", "build_channel", "main",
           "make_endpoint", "real_baud_of", "receive"]

if __name__ == "__main__":
    sys.exit(main())
