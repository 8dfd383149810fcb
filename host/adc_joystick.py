"""The paper's joystick: an analog stick on the remote XBee Series 1 module's AD0 pin, sampled
by the module itself and delivered to the board as I/O sample frames (API 0x82/0x83).

The numbers (ADC channel, enable and stop DIO lines and their active levels, the smallest span,
the 10-bit range) are wire.json ``radio.io_sample``; the calibration (``adc_centre_lsb``,
``adc_span_lsb``) travels in the taps table. This module holds the host's side of it:

- :func:`adc_to_q15`: the board's conversion (``fw_radio.c`` ``adc_to_q15``) as a vectorized
  reference, for tests and for the HIL;
- :func:`q15_to_adc_fraction`: where a calibrated stick must stand to command a Q15 speed (the
  emulated remote's analog input);
- :func:`calibrate`: centre and span from readings at rest and at both ends (the procedure of
  ``docs/real-board.md``), checked with :func:`check_calibration` (the table's BAD_ADC_CAL rule);
- :func:`dio_word`: the DIO levels of the enable and stop lines for a held / released switch.

Example::

    >>> cal = calibrate(rest=[511, 512, 513, 512], low=[95, 96], high=[929, 930])
    >>> cal
    AdcCalibration(centre_lsb=512, span_lsb=413)
    >>> int(adc_to_q15(512 + 413, cal.centre_lsb, cal.span_lsb))
    32767
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from host import wire

#: wire.json ``radio.io_sample``.
IO = {k: v for k, v in wire.SPEC["radio"]["io_sample"].items() if not k.startswith("_")}
ADC_MAX_LSB: int = int(IO["adc_max_lsb"])
SPAN_MIN_LSB: int = int(IO["span_min_lsb"])
ADC_CHANNEL: int = int(IO["adc_channel"])
ENABLE_DIO: int = int(IO["enable_dio"])
STOP_DIO: int = int(IO["stop_dio"])
#: Largest Q15 speed (the radio value range is -32767..32767).
Q15_MAX = 32767
#: Readings kept off each end by :func:`calibrate`, in standard deviations of the rest readings:
#: a stick held at its end then reaches full speed despite the ADC noise.
END_MARGIN_SIGMA = 3.0


@dataclass(frozen=True)
class AdcCalibration:
    """Centre (the 10-bit reading at rest) and span (counts from it to full speed, each side)."""

    centre_lsb: int
    span_lsb: int


def check_calibration(centre_lsb: int, span_lsb: int) -> None:
    """Raise ValueError (one line) unless the table would accept this calibration: span 0 with
    centre 0 (I/O frames do not drive), or ``SPAN_MIN_LSB <= span``, ``centre - span >= 0`` and
    ``centre + span <= ADC_MAX_LSB`` (the firmware's BAD_ADC_CAL rule).

    Example: ``check_calibration(512, 400)`` returns None; ``check_calibration(512, 10)`` raises.
    """
    c, s = int(centre_lsb), int(span_lsb)
    if s == 0 and c == 0:
        return
    if s < SPAN_MIN_LSB or c - s < 0 or c + s > ADC_MAX_LSB:
        raise ValueError(f"ADC calibration centre {c}, span {s}: needs span >= {SPAN_MIN_LSB} and "
                         f"0 <= centre - span, centre + span <= {ADC_MAX_LSB} (or 0 and 0: no ADC joystick)")


def adc_to_q15(raw: "np.ndarray | int", centre_lsb: int, span_lsb: int) -> np.ndarray:
    """The board's conversion of 10-bit readings to Q15 of full speed (vectorized):
    ``round((raw - centre) * 32767 / span)`` with halves away from zero, saturated to +-32767.

    Computed in exact integers (numpy int64), the same rule as the firmware's written proof.

    Parameters
    ----------
    raw : array_like of int
        ADC readings, 0..1023 (LSB).
    centre_lsb, span_lsb : int
        The calibration (LSB), span > 0.

    Returns
    -------
    numpy.ndarray of int16

    Examples
    --------
    >>> adc_to_q15([512, 712, 312, 1023], 512, 400).tolist()
    [0, 16384, -16384, 32767]
    """
    r = np.asarray(raw, dtype=np.int64)
    if int(span_lsb) <= 0:
        raise ValueError(f"span_lsb must be > 0, got {span_lsb}")
    d = r - int(centre_lsb)
    q = (np.abs(d) * Q15_MAX + int(span_lsb) // 2) // int(span_lsb)
    q = np.minimum(q, Q15_MAX)
    return np.where(d < 0, -q, q).astype(np.int16)


def q15_to_adc_fraction(q15: "np.ndarray | float", centre_lsb: int, span_lsb: int) -> np.ndarray:
    """The stick position, as a fraction of VREF (0..1), whose ideal reading converts to
    ``q15``: ``(centre + q15 / 32767 * span) / ADC_MAX_LSB`` (the emulated remote's AD0 input).

    Example: ``float(q15_to_adc_fraction(0, 512, 400)) == 512 / 1023``.
    """
    q = np.asarray(q15, dtype=float)
    return (int(centre_lsb) + q / Q15_MAX * int(span_lsb)) / ADC_MAX_LSB


def calibrate(rest: Sequence[int], low: Sequence[int], high: Sequence[int], *,
              margin_sigma: float = END_MARGIN_SIGMA) -> AdcCalibration:
    """Centre and span from readings (LSB) with the stick at rest, held at its low end and at
    its high end.

    ``centre`` is the rounded mean at rest; ``span`` the smaller distance from the centre to the
    mean of either end, less ``margin_sigma`` standard deviations of the rest readings (at least
    one count), so that a stick held at either end reaches full speed in both directions. The
    result is checked (:func:`check_calibration`); ValueError if a reading is outside 0..1023,
    a list is empty, or the travel is too short.

    Example: see the module docstring.
    """
    arrays = [np.asarray(v, dtype=float) for v in (rest, low, high)]
    for name, a in zip(("rest", "low", "high"), arrays):
        if a.size == 0:
            raise ValueError(f"calibrate: no {name} readings")
        if np.any(a < 0) or np.any(a > ADC_MAX_LSB) or not np.all(np.isfinite(a)):
            raise ValueError(f"calibrate: {name} readings outside 0..{ADC_MAX_LSB}")
    r, lo, hi = arrays
    centre = int(np.floor(r.mean() + 0.5))
    margin = max(1, int(np.ceil(margin_sigma * float(r.std()))))
    span = int(np.floor(min(centre - lo.mean(), hi.mean() - centre))) - margin
    check_calibration(centre, span)
    return AdcCalibration(centre, span)


def dio_word(enable_held: bool, stop_pressed: bool) -> int:
    """The DIO levels the remote reads for the enable (dead-man) and stop lines, as the bits
    of an I/O sample's DIO word: enable held reads ``enable_active_level`` (0: the switch pulls
    the line to GND), STOP pressed reads ``stop_active_level`` (1: the normally closed button
    opens, the pull-up wins). Example: ``dio_word(True, False) == 0``."""
    en = int(IO["enable_active_level"]) if enable_held else 1 - int(IO["enable_active_level"])
    st = int(IO["stop_active_level"]) if stop_pressed else 1 - int(IO["stop_active_level"])
    return (en << ENABLE_DIO) | (st << STOP_DIO)
