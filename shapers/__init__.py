"""Input-shaper design toolkit.

Frequencies in Hz, times in seconds, residual vibration V as a fraction (0.05 = 5 %).

Example:
    >>> from shapers import bands_from_modes, design_direct
    >>> sh = design_direct(bands_from_modes([1.17, 3.75], 0.4), vtol=0.05, sample_time_s=0.005)
"""

from .core import (Band, InfeasibleSpecError, Shaper, ShaperError, as_band, bands_from_modes,
                   make_shaper, merge_impulses, vibration, worst_vibration)
from .closed import ei, ei2, ei3, mzv, zv, zvd, zvdd, zvdn
from .multimode import convolve, design_continuous, design_direct, design_grid
from .quantize import QuantizedShaper, quantize
from .schedule import (EnvelopeReport, EnvelopeTable, Family, Segment, design_family, design_table,
                       envelope_report, envelope_worst, widen_bands)
from .sensitivity import insensitivity, sensitivity_curve, surface
from .si import si

__all__ = [
    "Band", "Shaper", "ShaperError", "InfeasibleSpecError", "as_band", "bands_from_modes", "make_shaper",
    "merge_impulses", "vibration", "worst_vibration", "zv", "zvd", "zvdd", "zvdn", "mzv", "ei", "ei2", "ei3",
    "si", "convolve", "design_direct", "design_grid", "design_continuous", "insensitivity",
    "sensitivity_curve", "surface", "quantize", "QuantizedShaper",
    "design_family", "design_table", "envelope_report", "envelope_worst", "widen_bands", "Family",
    "Segment", "EnvelopeReport", "EnvelopeTable",
]
