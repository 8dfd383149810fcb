"""Crane dynamics: Lagrangian models, the planar multibody DAE, modal analysis and identification.

Public names (see docs/contracts.md, "plant"): frequencies in Hz, times in s,
angles in degrees at every interface.

Example:
    >>> from plant import preset, linear_modes
    >>> [round(float(f), 4) for f in linear_modes(preset("fmi")).frequencies_hz]
    [1.1007, 2.8163]
"""
from .description import FIG7_THETA_DEG, FIG8_THETA_DEG, Crane, Envelope, Link, Load, load_crane, preset
from .envelope import EnvelopeModes, configure, envelope_modes
from .lagrange import Modes, linear_modes
from .multibody import MultibodyCrane, MultibodySystem, crane_system
from .profiles import PAPER_TRAPEZOID, Profile, ServoModel, sampled_profile, trapezoid_profile
from .metrics import peak_swing_deg, residual_swing_deg
from .identify import amplitude_bands
from .actuator import Actuator

__all__ = ["Crane", "Link", "Load", "Envelope", "EnvelopeModes", "configure", "envelope_modes", "load_crane", "preset", "linear_modes", "Modes", "amplitude_bands",
           "MultibodyCrane", "MultibodySystem", "crane_system", "trapezoid_profile", "sampled_profile",
           "Profile", "ServoModel", "PAPER_TRAPEZOID", "residual_swing_deg", "peak_swing_deg",
           "FIG7_THETA_DEG", "FIG8_THETA_DEG", "Actuator"]
