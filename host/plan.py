"""From a design spec (or a shaper file) and a target's limits to a checked table: the one pipeline
``python -m host.design_and_flash`` and the dashboard (:mod:`host.dashboard`) share.

:func:`checked_design` designs on the target's tick and tap limit, sets the table fields,
compensates the crane file's actuator when it is not ideal, and checks the result fits the
target (:func:`host.design.check_fits`). :func:`crane_actuator` is the actuator of a crane file
that needs compensation. Nothing here prints except through the ``note`` callback.

Example::

    from host.design import default_limits, design_spec
    d = checked_design(design_spec(crane="fmi"), default_limits(5000))
    d.num_taps          # e.g. 9
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable

from host.actuator import compensation_block, design_for_actuator
from host.design import (DEFAULT_LINK_TIMEOUT_MS, DEFAULT_QUALIFY_MS, DEFAULT_VTOL, Design, DesignSpec,
                         TargetLimits, check_fits, design, design_from_shaper)

if TYPE_CHECKING:
    from plant.actuator import Actuator
    from shapers import Shaper

__all__ = ["checked_design", "crane_actuator"]


def crane_actuator(crane: "str | Path | None") -> "Actuator | None":
    """The ``[actuator]`` of a crane file or preset name when it is not ideal (the table then
    carries its compensation), else None (no crane, or an ideal actuator).

    Example: ``crane_actuator("fmi") is None``.
    """
    if crane is None:
        return None
    from host.design import resolve_crane

    crane_obj, _ = resolve_crane(crane)
    return None if crane_obj.actuator.is_ideal else crane_obj.actuator


def checked_design(spec: DesignSpec | None, limits: TargetLimits, *, shaper: "Shaper | None" = None,
                   shaper_source: str = "shaper file", vtol: float = DEFAULT_VTOL,
                   max_taps: int | None = None, qualify_ms: "float | str" = DEFAULT_QUALIFY_MS,
                   deadband: float = 0.0, link_timeout_ms: float = DEFAULT_LINK_TIMEOUT_MS,
                   seed: int | None = None, adc_centre_lsb: int = 0, adc_span_lsb: int = 0,
                   actuator: "Actuator | None" = None,
                   note: Callable[[str], None] | None = None) -> Design:
    """Design one table for ``limits``, compensate ``actuator``, and check it fits.

    Parameters
    ----------
    spec : DesignSpec or None
        What to cancel (:func:`host.design.design_spec`); None when ``shaper`` is given.
    limits : TargetLimits
        The target's tick (us), tap limit, ring (ticks) and table bytes.
    shaper : Shaper, optional
        A shaper to quantize and check instead of a design (``--shaper FILE``).
    shaper_source : str
        How the shaper is named in the design's source line.
    vtol : float
        Tolerated residual vibration (fraction) the shaper is checked against.
    max_taps, qualify_ms, deadband, link_timeout_ms, seed
        As :func:`host.design.design` (taps, ms or ``"shaper"``, fraction of full speed, ms, RNG seed).
    adc_centre_lsb, adc_span_lsb : int
        The XBee I/O-sample joystick's calibration (10-bit ADC counts; 0, 0: none).
    actuator : plant.actuator.Actuator, optional
        A non-ideal valve (:func:`crane_actuator`): the taps are smoothed for its rate limit and the
        table carries its compensation block.
    note : callable, optional
        Receives one line describing the compensation, when there is one.

    Returns
    -------
    Design
        The checked design. Raises what :func:`host.design.design`,
        :func:`host.actuator.design_for_actuator` and :func:`host.design.check_fits` raise
        (InfeasibleSpecError, RateLimitInfeasible, TableTooLarge, ValueError).
    """
    if shaper is not None:
        d = design_from_shaper(shaper, limits, vtol=vtol, max_taps=max_taps, qualify_ms=qualify_ms,
                               deadband=deadband, link_timeout_ms=link_timeout_ms, source=shaper_source)
    else:
        if spec is None:
            raise ValueError("checked_design: give a spec or a shaper")
        d = design(spec, limits, max_taps=max_taps, qualify_ms=qualify_ms, deadband=deadband,
                   link_timeout_ms=link_timeout_ms, seed=seed)
    d = d.with_table(adc_centre_lsb=adc_centre_lsb, adc_span_lsb=adc_span_lsb)
    if actuator is not None:
        block = compensation_block(actuator, limits.tick_us)
        taps = limits.max_taps if max_taps is None else min(max_taps, limits.max_taps)
        d = design_for_actuator(d, block, max_taps=taps, ring_ticks=limits.ring_ticks)
        if note is not None:
            note(f"actuator compensation (the crane's [actuator]): {dict(block)}")
    check_fits(d, limits)
    return d
