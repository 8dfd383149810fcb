"""Two emulated XBee 802.15.4 (Series 1) modules joined by a simulated radio channel.

One room per part (see :mod:`host.link_emulator` for the whole story and examples):

- :mod:`host.link.module`: one module, its AT parameters as data (:data:`AT_PARAMS`),
  the :class:`AtEffect` of a change, its serial output timing;
- :mod:`host.link.pair`: :class:`XBeePair`, the deterministic discrete-event pair;
- :mod:`host.link.endpoints`: pty, existing tty and TCP endpoints;
- :mod:`host.link.realtime`: :class:`LinkEmulator`, the pair in real time on two endpoints;
- :mod:`host.link.cli`: ``python -m host.link_emulator`` (also ``python -m host.link``).

Example::

    >>> from host.link import XBeePair
    >>> XBeePair().a.baud
    115200
"""

from host.link.endpoints import make_endpoint
from host.link.module import AT_PARAMS, AtEffect, AtParam, ModuleCounters, XBeeModule, baud_of
from host.link.pair import XBeePair
from host.link.realtime import LinkEmulator

__all__ = ["AT_PARAMS", "AtEffect", "AtParam", "LinkEmulator", "ModuleCounters", "XBeeModule",
           "XBeePair", "baud_of", "make_endpoint"]
