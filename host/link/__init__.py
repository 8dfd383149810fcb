"""Two emulated XBee 802.15.4 (Series 1) modules joined by a simulated radio channel.

One room per part (see :mod:`host.link_emulator` for the whole story and examples):

- :mod:`host.link.module`: one module, its AT parameters as data (:data:`AT_PARAMS`),
  the :class:`AtEffect` of a change, its UART at the real rate of its 16 MHz clock;
- :mod:`host.link.uart`: the serial line character by character, the UART receive model
  (:func:`host.link.uart.receive`) run in both directions between each module and its host;
- :mod:`host.link.pair`: :class:`XBeePair`, the deterministic discrete-event pair;
- :mod:`host.link.endpoints`: pty, existing tty and TCP endpoints;
- :mod:`host.link.realtime`: :class:`LinkEmulator`, the pair in real time on two endpoints;
- :mod:`host.link.cli`: ``python -m host.link_emulator`` (also ``python -m host.link``).

Example::

    >>> from host.link import XBeePair
    >>> XBeePair().a.baud, round(XBeePair().a.real_baud)   # AT BD's 115200, really 111,111
    (115200, 111111)
"""

from host.link.endpoints import make_endpoint
from host.link.module import (AT_PARAMS, BOARD_RADIO_BAUD, AtEffect, AtParam, ModuleCounters, XBeeModule,
                              baud_of, real_baud_of)
from host.link.pair import HostSide, XBeePair
from host.link.realtime import LinkEmulator
from host.link.uart import SerialSettings, receive

__all__ = ["AT_PARAMS", "BOARD_RADIO_BAUD", "AtEffect", "AtParam", "HostSide", "LinkEmulator", "ModuleCounters",
           "SerialSettings", "XBeeModule", "XBeePair", "baud_of", "make_endpoint", "real_baud_of", "receive"]
