"""The design library: what to cancel, what the target allows, the shaper table itself.

From a specification (the modes, bands or crane to cancel, and the tolerated
residual vibration) and the limits of a target (its tick, taps, table bytes and
input ring), :func:`design` makes the minimum-duration shaper on the target's
tick, quantizes it to the Q15 table the firmware runs and verifies the
*quantized* table per band. :func:`check_fits` checks it against the target and
:func:`summary` describes it in a few lines. Nothing here talks to a device or
touches a file: :mod:`host.flash` puts a :class:`Design` on a device,
:mod:`host.image` into a firmware image, and ``python -m host.design_and_flash``
maps its flags onto these functions.

Example
-------
>>> spec = spec_for_modes([1.10, 2.82], insensitivity=0.4, vtol=0.05)
>>> d = design(spec, default_limits(5000))
>>> check_fits(d, default_limits(5000))
>>> d.num_taps <= DEFAULT_MAX_TAPS, max(d.worst_v_quantized) <= 0.05
(True, True)
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from crane_shaper.vocab import DEFAULT_INSENSITIVITY
from host import wire
from host.table import DEFAULT_MAX_TAPS, DEFAULT_RING_TICKS, encode_table, table_size
from shapers import Band, InfeasibleSpecError, bands_from_modes, worst_vibration

if TYPE_CHECKING:
    import plant
    from shapers import QuantizedShaper, Shaper

#: The design defaults, stated once and used by every tool that designs (``shapers design
#: direct|convolve``, ``host.design_and_flash``, ``hil`` scenarios and ``hil run``, the main
#: job ``hil.e2e_run``): a crane's modes are covered from small swing up to
#: ``DEFAULT_MAX_AMPLITUDE_DEG`` (the amplitude bands of ``plant.amplitude_bands``), each band
#: widened by the insensitivity I = ``DEFAULT_INSENSITIVITY`` to ``[(1 - I/2) lo, (1 + I/2) hi]``
#: (also the band around a mode given with ``--modes``), residual vibration at most
#: ``DEFAULT_VTOL``. Why these values: docs/crane-file.md, "Design defaults". With no crane,
#: modes or bands given, the design is for ``DEFAULT_CRANE`` (the paper's Table 1 crane).
DEFAULT_CRANE = "fmi"
#: DEFAULT_INSENSITIVITY is crane_shaper.vocab's (imported above): shapers, below host,
#: uses the same one.
DEFAULT_MAX_AMPLITUDE_DEG = 25.0
#: The old name of :data:`DEFAULT_INSENSITIVITY` (the same value).
DEFAULT_CRANE_INSENSITIVITY = DEFAULT_INSENSITIVITY
DEFAULT_VTOL = 0.05
#: The default link timeout of a designed table (ms), wire.json link.default_timeout_us.
DEFAULT_LINK_TIMEOUT_MS = wire.DEFAULT_LINK_TIMEOUT_US / 1000.0
#: The default qualify time of a designed table (ms): a nonzero run of the joystick shorter
#: than this is spurious and never reaches the output. Why 150 ms: a joystick's contact bounce
#: or a radio glitch (one frame, held for the link timeout) is shorter; an operator's deliberate
#: move is longer, and every start waits qualify - 1 ticks (145 ms at 5 ms), not the seconds of
#: the paper's rule (qualify = the shaper's duration, :data:`QUALIFY_SHAPER`) for a long rope.
#: It must stay above the link timeout (:data:`DEFAULT_LINK_TIMEOUT_MS`, 100 ms): the table's
#: BAD_LINK_TIMEOUT rule, so one frame held for the timeout stays spurious (docs/firmware.md).
DEFAULT_QUALIFY_MS = 150.0
#: The name of the paper's rule for ``qualify_ms`` (``--qualify-ms shaper``): the qualify time is
#: the shaper's duration (its last delay), at least one tick above the link timeout.
QUALIFY_SHAPER = "shaper"


class TableTooLarge(Exception):
    """The table does not fit the target: taps, bytes, or the last delay vs. its ring
    (or a firmware image's slot)."""


def pct(v: float) -> str:
    """A fraction as a percentage with 4 significant digits.

    Parameters
    ----------
    v : float
        A fraction (0.05 = 5 %); a non-finite value prints as ``unknown``.

    Returns
    -------
    str

    Examples
    --------
    >>> pct(0.04997)
    '4.997%'
    """
    return "unknown" if not math.isfinite(v) else f"{100.0 * v:.4g}%"


# --------------------------------------------------------------------------------------------
# What to design for
# --------------------------------------------------------------------------------------------


def dead_time_ticks(qualify_ticks: int) -> int:
    """Ticks every start waits before the output moves, for a table's ``qualify_ticks``: the
    gate accepts a run at its ``qualify_ticks``-th tick, so ``qualify_ticks - 1`` (0 for 0 or 1;
    docs/firmware.md). A single table and a table set alike.

    >>> dead_time_ticks(30), dead_time_ticks(1), dead_time_ticks(0)
    (29, 0, 0)
    """
    return max(int(qualify_ticks) - 1, 0)

@dataclass(frozen=True)
class DesignSpec:
    """The bands (Hz, with their damping ratios) to keep below ``vtol`` (fraction), and a
    one-line description of where they came from (``source``)."""

    bands: tuple[Band, ...]
    vtol: float
    source: str


def _check_vtol(vtol: float) -> None:
    if not 0.0 < vtol < 1.0:
        raise ValueError(f"--vtol: a fraction in (0, 1), got {vtol}")


def _check_insensitivity(insensitivity: float | None) -> None:
    if insensitivity is not None and not 0.0 <= insensitivity < 2.0:
        raise ValueError(f"--insensitivity: must be in [0, 2), got {insensitivity}")


def _damping_per_band(damping: Sequence[float] | None, n_bands: int) -> list[float]:
    if damping is None:
        return [0.0] * n_bands
    values = [float(z) for z in damping]
    if len(values) == 1:
        values = values * n_bands
    if len(values) != n_bands:
        raise ValueError(f"--damping: give one value or one per mode ({n_bands}), got {len(values)}")
    if any(not 0.0 <= z < 1.0 for z in values):
        raise ValueError(f"--damping: damping ratios must be in [0, 1), got {values}")
    return values


def spec_for_modes(modes_hz: Sequence[float], insensitivity: float | None, *,
                   damping: Sequence[float] | None = None, vtol: float = DEFAULT_VTOL) -> DesignSpec:
    """A spec for mode frequencies, each widened to ``[(1 - I/2) f, (1 + I/2) f]``.

    Parameters
    ----------
    modes_hz : sequence of float
        Mode frequencies, Hz, each > 0.
    insensitivity : float or None
        Band width I (dimensionless, in [0, 2)); None: the project's one default
        (:data:`crane_shaper.vocab.DEFAULT_INSENSITIVITY`, 0.4, as ``shapers design``).
    damping : sequence of float, optional
        Damping ratio in [0, 1), one value for all modes or one per mode (default 0).
    vtol : float
        Tolerated residual vibration, fraction in (0, 1).

    Returns
    -------
    DesignSpec

    Raises
    ------
    ValueError
        A parameter out of range; the message names its command-line flag.

    Examples
    --------
    >>> [(round(b.low_hz, 3), round(b.high_hz, 3)) for b in spec_for_modes([1.0], 0.4).bands]
    [(0.8, 1.2)]
    """
    _check_vtol(vtol)
    _check_insensitivity(insensitivity)
    freqs = [float(f) for f in modes_hz]
    if any(f <= 0 for f in freqs):
        raise ValueError(f"--modes: frequencies must be positive (Hz), got {freqs}")
    if insensitivity is None:
        insensitivity = DEFAULT_INSENSITIVITY
    zetas = _damping_per_band(damping, len(freqs))
    bands = tuple(Band(b.low_hz, b.high_hz, z) for b, z in
                  zip(bands_from_modes(freqs, insensitivity), zetas))
    return DesignSpec(bands, vtol, f"modes {freqs} Hz, insensitivity {insensitivity:g}")


def spec_for_bands(bands_hz: Sequence[tuple[float, float]], *, damping: Sequence[float] | None = None,
                   vtol: float = DEFAULT_VTOL) -> DesignSpec:
    """A spec for explicit frequency bands.

    Parameters
    ----------
    bands_hz : sequence of (float, float)
        ``(low, high)`` in Hz, ``0 < low <= high``.
    damping : sequence of float, optional
        Damping ratio in [0, 1), one value for all bands or one per band (default 0).
    vtol : float
        Tolerated residual vibration, fraction in (0, 1).

    Returns
    -------
    DesignSpec

    Raises
    ------
    ValueError
        A parameter out of range.

    Examples
    --------
    >>> spec_for_bands([(0.9, 1.3)], vtol=0.03).bands[0].high_hz
    1.3
    """
    _check_vtol(vtol)
    ranges = [(float(lo), float(hi)) for lo, hi in bands_hz]
    for lo, hi in ranges:
        if not 0.0 < lo <= hi:
            raise ValueError(f"--band: need 0 < LOW <= HIGH (Hz), got {lo:g}:{hi:g}")
    zetas = _damping_per_band(damping, len(ranges))
    return DesignSpec(tuple(Band(lo, hi, z) for (lo, hi), z in zip(ranges, zetas)), vtol,
                      "explicit bands")


def resolve_crane(name_or_path: str | Path) -> tuple["plant.Crane", str]:
    """The crane a preset name or a TOML file describes, and a description of which.

    Parameters
    ----------
    name_or_path : str or Path
        A ``plant.preset`` name (``"fmi"``) or a crane TOML file.

    Returns
    -------
    (plant.Crane, str)
        The crane and e.g. ``"crane preset 'fmi'"`` or ``"crane file my.toml"``.

    Raises
    ------
    ValueError
        Neither a preset nor a readable crane file.

    Examples
    --------
    >>> resolve_crane("fmi")[1]
    "crane preset 'fmi'"
    """
    from crane_shaper.crane_args import PRESET_NAMES, load_crane_source

    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or Path(text).exists():
        return load_crane_source(crane_file=text, default_preset=None)
    if text not in PRESET_NAMES:
        raise ValueError(f"--crane: {text!r} is neither a preset ({', '.join(PRESET_NAMES)}) "
                         f"nor a crane TOML file")
    return load_crane_source(preset=text)


def bands_for_crane(crane: "plant.Crane", insensitivity: float | None,
                    max_amplitude_deg: float | None) -> tuple[list[tuple[float, float]], np.ndarray]:
    """Design bands of a crane, and its linear mode frequencies.

    Each mode's band is the range its frequency sweeps between small and
    ``max_amplitude_deg`` swing (``plant.amplitude_bands``), extended to include the
    linearised frequency, and with insensitivity I widened to
    ``[(1 - I/2) low, (1 + I/2) high]`` (the convention of ``shapers.bands_from_modes``).
    The HIL designs with this too.

    Parameters
    ----------
    crane : plant.Crane
    insensitivity : float or None
        Widening I (dimensionless); None or 0 leaves the amplitude bands as they are.
    max_amplitude_deg : float or None
        Largest swing the bands cover, deg (None: ``plant.amplitude_bands``' default).

    Returns
    -------
    (list of (float, float), numpy.ndarray)
        The bands ``(low, high)`` in Hz, one per mode, and the linear frequencies in Hz.

    Examples
    --------
    >>> import plant
    >>> bands, f_hz = bands_for_crane(plant.preset("fmi"), 0.4, 25.0)
    >>> bool(bands[0][0] < f_hz[0] < bands[0][1])
    True
    """
    import plant

    modes = plant.linear_modes(crane)
    freqs_hz = np.asarray(modes.frequencies_hz, dtype=float)
    kwargs = {} if max_amplitude_deg is None else {"max_amplitude_deg": max_amplitude_deg}
    sweeps = plant.amplitude_bands(crane, **kwargs)
    if len(sweeps) != len(freqs_hz):
        raise ValueError(f"--crane: plant gave {len(sweeps)} amplitude bands for {len(freqs_hz)} modes")
    bands = []
    for f_hz, (lo, hi) in zip(freqs_hz, sweeps):
        lo, hi = min(lo, hi, f_hz), max(lo, hi, f_hz)
        if insensitivity:
            lo, hi = lo * (1.0 - insensitivity / 2.0), hi * (1.0 + insensitivity / 2.0)
        bands.append((float(lo), float(hi)))
    return bands, freqs_hz


def spec_for_crane(crane: "str | Path | plant.Crane", *, insensitivity: float | None = DEFAULT_INSENSITIVITY,
                   max_amplitude_deg: float | None = DEFAULT_MAX_AMPLITUDE_DEG, damping: Sequence[float] | None = None,
                   vtol: float = DEFAULT_VTOL) -> DesignSpec:
    """A spec for a crane's modes and their amplitude bands (:func:`bands_for_crane`).

    Parameters
    ----------
    crane : str, Path or plant.Crane
        A preset name or crane TOML file (:func:`resolve_crane`), or a crane.
    insensitivity : float, optional
        Widening I of the amplitude bands, in [0, 2) (default :data:`DEFAULT_INSENSITIVITY`;
        None or 0: not widened).
    max_amplitude_deg : float, optional
        Largest swing the bands cover, deg (default :data:`DEFAULT_MAX_AMPLITUDE_DEG`; None:
        ``plant.amplitude_bands``' own default).
    damping : sequence of float, optional
        Damping ratio in [0, 1), one value or one per mode (default 0).
    vtol : float
        Tolerated residual vibration, fraction in (0, 1).

    Returns
    -------
    DesignSpec

    Raises
    ------
    ValueError
        A parameter out of range, or an unknown crane.

    Examples
    --------
    >>> s = spec_for_crane("fmi", insensitivity=0.4, max_amplitude_deg=25.0)
    >>> len(s.bands), s.source.startswith("crane preset 'fmi'")
    (2, True)
    """
    _check_vtol(vtol)
    _check_insensitivity(insensitivity)
    if isinstance(crane, (str, Path)):
        crane, what = resolve_crane(crane)
    else:
        what = f"crane {crane.name}"
    ranges, freqs_hz = bands_for_crane(crane, insensitivity, max_amplitude_deg)
    zetas = _damping_per_band(damping, len(ranges))
    bands = tuple(Band(lo, hi, z) for (lo, hi), z in zip(ranges, zetas))
    source = (f"{what}: linear modes {', '.join(f'{f:.4f}' for f in freqs_hz)} Hz, "
              f"amplitude bands" + (f" widened by I={insensitivity:g}" if insensitivity else ""))
    return DesignSpec(bands, vtol, source)


def design_spec(*, modes_hz: Sequence[float] | None = None,
                bands_hz: Sequence[tuple[float, float]] | None = None,
                crane: "str | Path | plant.Crane | None" = None, insensitivity: float | None = None,
                max_amplitude_deg: float | None = None, damping: Sequence[float] | None = None,
                vtol: float = DEFAULT_VTOL) -> DesignSpec:
    """The spec from at most one of ``modes_hz``, ``bands_hz``, ``crane``.

    With none of them: ``crane=DEFAULT_CRANE``. For modes and cranes, ``insensitivity`` and
    ``max_amplitude_deg`` not given are the design defaults (:data:`DEFAULT_INSENSITIVITY`,
    :data:`DEFAULT_MAX_AMPLITUDE_DEG`), the same for a crane file as for a preset. Dispatches to :func:`spec_for_modes`,
    :func:`spec_for_bands` or :func:`spec_for_crane` (parameters as there; ``insensitivity``
    does not apply to explicit bands).

    Returns
    -------
    DesignSpec

    Raises
    ------
    ValueError
        More than one source given, or a parameter out of range.

    Examples
    --------
    >>> design_spec(bands_hz=[(0.9, 1.3), (2.3, 3.2)], damping=[0.01]).bands[1].damping
    0.01
    """
    given = [flag for flag, value in (("modes", modes_hz), ("band", bands_hz), ("crane", crane))
             if value]
    if len(given) > 1:
        raise ValueError("give exactly one of --modes, --band or --crane"
                         + f" (got {', '.join('--' + g for g in given)})")
    if not given:
        crane = DEFAULT_CRANE
    if not bands_hz:
        if insensitivity is None:
            insensitivity = DEFAULT_INSENSITIVITY
        if max_amplitude_deg is None:
            max_amplitude_deg = DEFAULT_MAX_AMPLITUDE_DEG
    if modes_hz:
        return spec_for_modes(modes_hz, insensitivity, damping=damping, vtol=vtol)
    if bands_hz:
        _check_vtol(vtol)
        _check_insensitivity(insensitivity)
        if insensitivity is not None:
            raise ValueError("--insensitivity does not apply to explicit --band ranges")
        return spec_for_bands(bands_hz, damping=damping, vtol=vtol)
    assert crane is not None
    return spec_for_crane(crane, insensitivity=insensitivity, max_amplitude_deg=max_amplitude_deg,
                          damping=damping, vtol=vtol)


# --------------------------------------------------------------------------------------------
# Limits of the target
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TargetLimits:
    """What the table must fit: the tick (us), taps, bytes and the input ring (ticks), and
    where these limits come from (the device's INFO, or the default build offline)."""

    tick_us: int
    max_taps: int
    ring_ticks: int
    table_max_bytes: int
    source: str


def default_limits(tick_us: int | None, source: str = "default build") -> TargetLimits:
    """Limits of the default firmware build, for when there is no device to ask.

    Parameters
    ----------
    tick_us : int or None
        The tick, us (None: wire.json's ``tick.default_period_us``).
    source : str
        Where the limits come from, for messages.

    Returns
    -------
    TargetLimits
        The default build's CRANE_MAX_TAPS and CRANE_RING_TICKS, and the bytes of its largest
        image (FW_TABLE_MAX_BYTES: a table of that many taps, or the largest table set, which
        a table with the actuator section is).

    Examples
    --------
    >>> default_limits(None).max_taps == DEFAULT_MAX_TAPS
    True
    """
    return TargetLimits(tick_us=tick_us or int(wire.SPEC["tick"]["default_period_us"]),
                        max_taps=DEFAULT_MAX_TAPS, ring_ticks=DEFAULT_RING_TICKS,
                        table_max_bytes=_default_max_image_bytes(), source=source)


def _default_max_image_bytes() -> int:
    """FW_TABLE_MAX_BYTES of the default build: a single table of max_taps, or a set of
    max_tables tables holding set_max_taps taps (fw_device_def.h)."""
    from host.table import DEFAULT_MAX_TABLES, DEFAULT_SET_MAX_TAPS, set_size

    n = DEFAULT_MAX_TABLES
    return max(table_size(DEFAULT_MAX_TAPS), set_size([1] * (n - 1) + [DEFAULT_SET_MAX_TAPS - (n - 1)]))


def limits_from_info(info: Mapping[str, Any]) -> TargetLimits:
    """The limits a device reports in its INFO reply.

    Parameters
    ----------
    info : mapping
        ``Device.info()``: ``tick_us`` (us), ``max_taps``, ``ring_ticks`` (ticks),
        ``table_max_bytes`` (bytes).

    Returns
    -------
    TargetLimits

    Examples
    --------
    >>> limits_from_info({"tick_us": 5000, "max_taps": 32, "ring_ticks": 1024,
    ...                   "table_max_bytes": 156}).source
    'device'
    """
    return TargetLimits(tick_us=int(info["tick_us"]), max_taps=int(info["max_taps"]),
                        ring_ticks=int(info["ring_ticks"]),
                        table_max_bytes=int(info["table_max_bytes"]), source="device")


# --------------------------------------------------------------------------------------------
# The design
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Design:
    """A designed and quantized shaper plus the table parameters, in device units.

    ``spec`` holds the bands (Hz) and vtol it was designed for (``vtol`` is NaN for a
    shaper that was not designed to one, e.g. the one-tap pass-through), ``shaper`` the
    float shaper, ``quantized`` the taps on ``tick_us`` with Q15 gains, and
    ``worst_v_quantized`` the verified worst V (fraction) of the quantized table per
    band. ``qualify_ticks``, ``deadband_q15`` and ``link_timeout_ticks`` are the other
    table fields; ``label`` names it in plots and tables; ``adc_centre_lsb`` and
    ``adc_span_lsb`` the calibration of an XBee I/O-sample joystick (10-bit ADC counts: the
    reading at rest, and the counts from it to full speed; 0 and 0: I/O-sample frames do not
    drive, ``docs/real-board.md``).
    """

    spec: DesignSpec
    shaper: "Shaper"
    quantized: "QuantizedShaper"
    worst_v_quantized: tuple[float, ...]
    tick_us: int
    max_taps: int
    qualify_ticks: int
    deadband_q15: int
    link_timeout_ticks: int
    label: str = "project shaper"
    adc_centre_lsb: int = 0
    adc_span_lsb: int = 0
    #: The output stage's compensation per axis (host.table.ActuatorBlock, axes 0 ..); None: a
    #: plain taps table, exactly as without compensation.
    actuators: "tuple[Mapping[str, int], ...] | None" = None

    @property
    def num_taps(self) -> int:
        """Taps of the quantized table."""
        return int(len(self.quantized.delays_ticks))

    @property
    def last_delay_ticks(self) -> int:
        """Delay of the last tap, ticks."""
        return int(self.quantized.delays_ticks[-1])

    @property
    def duration_s(self) -> float:
        """Time of the last tap, s."""
        return float(self.quantized.delays_ticks[-1]) * float(self.quantized.sample_time_s)

    @property
    def dead_time_ticks(self) -> int:
        """Ticks every start waits before the output moves (:func:`dead_time_ticks`)."""
        return dead_time_ticks(self.qualify_ticks)

    @property
    def dead_time_s(self) -> float:
        """:attr:`dead_time_ticks` in s."""
        return self.dead_time_ticks * self.tick_us / 1e6

    @property
    def bands_hz(self) -> tuple[tuple[float, float], ...]:
        """The design bands as ``(low, high)`` in Hz."""
        return tuple((float(b.low_hz), float(b.high_hz)) for b in self.spec.bands)

    def table_size(self) -> int:
        """Bytes of the encoded table (header + taps + CRC; with :attr:`actuators` the set's)."""
        if self.actuators is not None:
            return len(self.encode(1))
        return table_size(self.num_taps)

    def with_table(self, *, qualify_ticks: int | None = None, deadband_q15: int | None = None,
                   link_timeout_ticks: int | None = None, adc_centre_lsb: int | None = None,
                   adc_span_lsb: int | None = None) -> "Design":
        """The same taps with other table fields (ticks, Q15, ADC counts); None keeps a field.

        Example: ``d.with_table(adc_centre_lsb=512, adc_span_lsb=400).adc_span_lsb == 400``.
        """
        changes = {k: v for k, v in (("qualify_ticks", qualify_ticks), ("deadband_q15", deadband_q15),
                                     ("link_timeout_ticks", link_timeout_ticks),
                                     ("adc_centre_lsb", adc_centre_lsb), ("adc_span_lsb", adc_span_lsb))
                   if v is not None}
        return dataclasses.replace(self, **changes)

    def with_actuators(self, blocks: "Sequence[Mapping[str, int]] | None") -> "Design":
        """The same design with the output stage's compensation blocks (None: none)."""
        return dataclasses.replace(self, actuators=None if blocks is None else tuple(dict(b) for b in blocks))

    def encode(self, sequence: int) -> bytes:
        """The table bytes for ``sequence`` (``host.table.encode_table``; with :attr:`actuators`
        a table set of this one table and the actuator section, ``host.table.encode_set``)."""
        if self.actuators is not None:
            from host.table import encode_set
            return encode_set([([int(v) for v in self.quantized.delays_ticks], [int(v) for v in self.quantized.gains_q])],
                              sample_period_us=self.tick_us, qualify_ticks=self.qualify_ticks,
                              deadband_q15=self.deadband_q15, link_timeout_ticks=self.link_timeout_ticks,
                              sequence=sequence, adc_centre_lsb=self.adc_centre_lsb,
                              adc_span_lsb=self.adc_span_lsb, actuators=list(self.actuators))
        return encode_table(self.quantized, self.qualify_ticks, self.deadband_q15,
                            self.link_timeout_ticks, sequence, adc_centre_lsb=self.adc_centre_lsb,
                            adc_span_lsb=self.adc_span_lsb)


def design_of(shaper: "Shaper", quantized: "QuantizedShaper", *, bands: Sequence[Band] = (),
              vtol: float = math.nan, source: str = "given shaper", label: str = "project shaper",
              max_taps: int = DEFAULT_MAX_TAPS, qualify_ticks: int | None = None,
              deadband_q15: int = 0, link_timeout_ticks: int | None = None) -> Design:
    """A :class:`Design` for a shaper quantized elsewhere (a stored design, a closed form).

    Parameters
    ----------
    shaper, quantized : shapers.Shaper, shapers.QuantizedShaper
        The float shaper and its quantized taps (delays in ticks of
        ``quantized.sample_time_s`` seconds, Q15 gains).
    bands : sequence of shapers.Band
        Bands the quantized table is verified on (its ``worst_v_quantized``).
    vtol : float
        The tolerance it was designed for, fraction (NaN: none).
    source, label : str
        Where the bands came from; the name in plots and tables.
    max_taps : int
        The tap limit it was designed under.
    qualify_ticks, deadband_q15, link_timeout_ticks : int, optional
        Table fields (ticks, Q15); defaults as :func:`design`'s (:data:`DEFAULT_QUALIFY_MS`,
        0, :data:`DEFAULT_LINK_TIMEOUT_MS`, in ticks).

    Returns
    -------
    Design

    Examples
    --------
    >>> from shapers import quantize, zv
    >>> sh = zv(1.0)
    >>> d = design_of(sh, quantize(sh, 0.005, 15), bands=[Band(0.9, 1.1)], label="zv")
    >>> d.num_taps, d.last_delay_ticks, d.qualify_ticks
    (2, 100, 30)
    """
    tick_us = int(round(float(quantized.sample_time_s) * 1e6))
    bands = tuple(bands)
    runs = quantized.as_shaper()
    worst = tuple(float(worst_vibration(runs, band)) for band in bands)
    if link_timeout_ticks is None:
        link_timeout_ticks = _ms_to_ticks(DEFAULT_LINK_TIMEOUT_MS, tick_us, "--link-timeout-ms")
    if qualify_ticks is None:
        qualify_ticks = qualify_ticks_for(DEFAULT_QUALIFY_MS, int(quantized.delays_ticks[-1]),
                                          link_timeout_ticks, tick_us)
    return Design(spec=DesignSpec(bands, vtol, source), shaper=shaper, quantized=quantized,
                  worst_v_quantized=worst, tick_us=tick_us, max_taps=max_taps,
                  qualify_ticks=qualify_ticks, deadband_q15=deadband_q15,
                  link_timeout_ticks=link_timeout_ticks, label=label)


def _q_bits() -> int:
    one = int(wire.SPEC["table"]["gain_one_q15"])
    q_bits = one.bit_length() - 1
    if one != 1 << q_bits:
        raise ValueError(f"wire.json table.gain_one_q15 {one} is not a power of two")
    return q_bits


def _ms_to_ticks(ms: float, tick_us: int, name: str) -> int:
    if not math.isfinite(ms) or ms < 0:
        raise ValueError(f"{name}: must be >= 0 ms, got {ms}")
    ticks = int(math.ceil(ms * 1000.0 / tick_us - 1e-9))
    if ticks > 0xFFFF:
        raise ValueError(f"{name}: {ms} ms is {ticks} ticks, above the table's 65535")
    return ticks


def qualify_ms_arg(text: str) -> "float | str":
    """A ``--qualify-ms`` value: milliseconds (finite, >= 0) or :data:`QUALIFY_SHAPER`.

    Parameters
    ----------
    text : str
        ``"150"``, ``"0"`` or ``"shaper"``.

    Returns
    -------
    float or str
        The ms, or ``"shaper"``.

    Raises
    ------
    ValueError
        Neither (argparse turns it into a one-line usage error, exit 2).

    Examples
    --------
    >>> qualify_ms_arg("150"), qualify_ms_arg("shaper")
    (150.0, 'shaper')
    """
    if text.strip().lower() == QUALIFY_SHAPER:
        return QUALIFY_SHAPER
    try:
        ms = float(text)
    except ValueError:
        raise ValueError(f"--qualify-ms: milliseconds or {QUALIFY_SHAPER!r}, got {text!r}") from None
    if not (math.isfinite(ms) and ms >= 0):
        raise ValueError(f"--qualify-ms: must be finite and >= 0 ms, got {text!r}")
    return ms


def qualify_ticks_for(qualify_ms: "float | str", duration_ticks: int, link_timeout_ticks: int,
                      tick_us: int) -> int:
    """The table's qualify time in ticks, checked against the link timeout.

    Parameters
    ----------
    qualify_ms : float or str
        Milliseconds (rounded up to ticks; 0: no qualify time), or :data:`QUALIFY_SHAPER`: the
        shaper's duration ``duration_ticks``, raised to ``link_timeout_ticks + 1`` if shorter.
    duration_ticks, link_timeout_ticks : int
        The table's last delay and link timeout, ticks.
    tick_us : int
        The tick, us.

    Returns
    -------
    int
        Ticks.

    Raises
    ------
    ValueError
        A nonzero qualify time not above the link timeout (the table would be refused with
        BAD_LINK_TIMEOUT: one frame held for the timeout must stay spurious), or out of range.

    Examples
    --------
    >>> qualify_ticks_for(150.0, 242, 20, 5000), qualify_ticks_for("shaper", 242, 20, 5000)
    (30, 242)
    """
    if qualify_ms == QUALIFY_SHAPER:
        return max(int(duration_ticks), int(link_timeout_ticks) + 1) if duration_ticks > 0 else 0
    if isinstance(qualify_ms, str):
        qualify_ms = qualify_ms_arg(qualify_ms)
    ticks = _ms_to_ticks(float(qualify_ms), tick_us, "--qualify-ms")
    if 0 < ticks <= link_timeout_ticks:
        raise ValueError(
            f"--qualify-ms: {qualify_ms:g} ms = {ticks} ticks must be longer than the link timeout "
            f"({link_timeout_ticks} ticks = {link_timeout_ticks * tick_us / 1e3:g} ms), or 0: one "
            f"frame is held for the timeout and must stay spurious (the table's BAD_LINK_TIMEOUT)")
    return ticks


@functools.lru_cache(maxsize=16)
def _design_quantized(bands: tuple[Band, ...], design_vtol: float, vtol: float, tick_s: float,
                      max_taps: int, q_bits: int,
                      seed: int) -> tuple["Shaper", "QuantizedShaper", tuple[float, ...]]:
    """Design for `design_vtol` on the tick grid (shapers.design_direct), quantize, verify per band.

    Plain rounding of the gains (largest remainder) first; only if that misses `vtol`
    the slower LSB-move search of shapers.quantize. Remembered per process: a library
    caller (or a test) asking for the same design again gets it at once.
    Returns (float shaper, quantized shaper, worst V of the quantized table per band).
    """
    from shapers import design_direct, quantize

    shaper = design_direct(list(bands), vtol=design_vtol, sample_time_s=tick_s, max_taps=max_taps,
                           seed=seed)
    for improve in (False, True):
        quantized = quantize(shaper, sample_time_s=tick_s, q_bits=q_bits, improve=improve)
        runs = quantized.as_shaper()
        worst = tuple(float(worst_vibration(runs, band)) for band in bands)
        if max(worst) <= vtol:
            break
    return shaper, quantized, worst


def design(spec: DesignSpec, limits: TargetLimits, *, max_taps: int | None = None,
           qualify_ms: "float | str | None" = DEFAULT_QUALIFY_MS, deadband: float = 0.0,
           link_timeout_ms: float = DEFAULT_LINK_TIMEOUT_MS, seed: int = 0,
           label: str = "project shaper") -> Design:
    """Design on the target's tick, quantize, and verify the quantized table per band.

    Parameters
    ----------
    spec : DesignSpec
        Bands (Hz) and vtol (fraction).
    limits : TargetLimits
        The target's tick (us) and tap limit.
    max_taps : int, optional
        At most this many taps (must not exceed ``limits.max_taps``).
    qualify_ms : float or str, optional
        Qualify time, ms, rounded up to ticks (default :data:`DEFAULT_QUALIFY_MS`, also for
        None; 0: none), or :data:`QUALIFY_SHAPER` (the paper's rule: the shaper's duration).
        A nonzero value must be above the link timeout (:func:`qualify_ticks_for`).
    deadband : float
        Joystick deadband, fraction of full speed in [0, 1).
    link_timeout_ms : float
        Link timeout, ms.
    seed : int
        Seed of the optimiser.
    label : str
        The design's name in plots and tables.

    Returns
    -------
    Design

    Raises
    ------
    shapers.InfeasibleSpecError
        No shaper within the limits meets vtol (also when quantization pushes a band above it).
    TableTooLarge
        ``max_taps`` above the target's limit.
    ValueError
        A parameter out of range.

    Notes
    -----
    If plain rounding of the gains misses vtol, the design is repeated with a margin of one
    Q15 LSB per tap (the most rounding can move V) and verified again.

    Examples
    --------
    >>> d = design(spec_for_modes([1.1, 2.82], 0.4), TargetLimits(5000, 32, 1024, 156, "x"))
    >>> int(d.quantized.gains_q.sum()), d.tick_us
    (32768, 5000)
    """
    if max_taps is not None and max_taps < 1:
        raise ValueError(f"--max-taps: must be >= 1, got {max_taps}")
    if not 0.0 <= deadband < 1.0:
        raise ValueError(f"--deadband: a fraction of full speed in [0, 1), got {deadband}")
    # the qualify time against the link timeout before the design (a bad value fails at once)
    qualify_ticks_for(DEFAULT_QUALIFY_MS if qualify_ms is None else qualify_ms, 1,
                      _ms_to_ticks(link_timeout_ms, limits.tick_us, "--link-timeout-ms"), limits.tick_us)
    if max_taps is not None and max_taps > limits.max_taps:
        raise TableTooLarge(f"--max-taps {max_taps} is more than the {limits.source} "
                            f"allows (max_taps {limits.max_taps})")
    taps = limits.max_taps if max_taps is None else max_taps
    tick_s = limits.tick_us * 1e-6
    q_bits = _q_bits()
    shaper, quantized, worst_q = _design_quantized(spec.bands, spec.vtol, spec.vtol, tick_s, taps, q_bits,
                                                   seed)
    if max(worst_q) > spec.vtol:
        # Rounding the gains to Q(q_bits) moves V(f) = |sum a_i exp(s (t_i - T_n))| by at most
        # sum |gain error| (each |exp(...)| <= 1 for damping >= 0), under one LSB per tap: a
        # design with that margin meets vtol once quantized (and is verified again).
        design_vtol = spec.vtol - taps / 2.0 ** q_bits
        if design_vtol > 0:
            shaper, quantized, worst_q = _design_quantized(spec.bands, design_vtol, spec.vtol,
                                                           tick_s, taps, q_bits, seed)
    if max(worst_q) > spec.vtol:
        raise InfeasibleSpecError(
            f"quantized to the {limits.tick_us} us tick and Q{q_bits} gains, the table's worst "
            f"V is {pct(max(worst_q))} > vtol {pct(spec.vtol)}", best_v=max(worst_q),
            best_shaper=quantized.as_shaper())
    duration_ticks = int(quantized.delays_ticks[-1])
    link_timeout_ticks = _ms_to_ticks(link_timeout_ms, limits.tick_us, "--link-timeout-ms")
    qualify_ticks = qualify_ticks_for(DEFAULT_QUALIFY_MS if qualify_ms is None else qualify_ms,
                                      duration_ticks, link_timeout_ticks, limits.tick_us)
    return Design(spec=spec, shaper=shaper, quantized=quantized, worst_v_quantized=worst_q,
                  tick_us=limits.tick_us, max_taps=taps, qualify_ticks=qualify_ticks,
                  deadband_q15=min(int(round(deadband * 32768)), 32767),
                  link_timeout_ticks=link_timeout_ticks, label=label)


def design_from_shaper(shaper: "Shaper", limits: TargetLimits, *, vtol: float = DEFAULT_VTOL,
                       max_taps: int | None = None,
                       qualify_ms: "float | str | None" = DEFAULT_QUALIFY_MS,
                       deadband: float = 0.0, link_timeout_ms: float = DEFAULT_LINK_TIMEOUT_MS,
                       source: str = "shaper file", label: str = "given shaper") -> Design:
    """A table for a shaper designed elsewhere (``python -m shapers design ... -o FILE``):
    quantized to the target's tick and Q15 gains and verified, like :func:`design`'s.

    Parameters
    ----------
    shaper : shapers.Shaper
        The float shaper; its stored bands (Hz, damping) are the bands it is verified on.
    limits : TargetLimits
        The target's tick (us) and tap limit.
    vtol : float
        The quantized table's worst V must not exceed this fraction on any stored band.
    max_taps, qualify_ms, deadband, link_timeout_ms
        As :func:`design`.
    source, label : str
        Where the shaper came from; its name in tables.

    Returns
    -------
    Design
        ``worst_v_quantized``: V of the quantized taps per stored band.

    Raises
    ------
    ValueError
        The shaper stores no bands, or a parameter out of range.
    shapers.InfeasibleSpecError
        Quantized to the tick the table's worst V exceeds ``vtol`` (``best_v`` is that V).
    TableTooLarge
        More taps than ``max_taps`` or the target allows.

    Examples
    --------
    >>> from shapers import zv
    >>> d = design_from_shaper(zv(1.0, insensitivity=0.1), default_limits(5000), vtol=0.2)
    >>> d.num_taps, d.last_delay_ticks
    (2, 100)
    """
    from shapers import quantize

    _check_vtol(vtol)
    if not shaper.bands:
        raise ValueError("--shaper: the file stores no bands to verify the table on "
                         "(design it with python -m shapers design ... -o FILE)")
    if max_taps is not None and max_taps < 1:
        raise ValueError(f"--max-taps: must be >= 1, got {max_taps}")
    if not 0.0 <= deadband < 1.0:
        raise ValueError(f"--deadband: a fraction of full speed in [0, 1), got {deadband}")
    taps = limits.max_taps if max_taps is None else max_taps
    if taps > limits.max_taps:
        raise TableTooLarge(f"--max-taps {taps} is more than the {limits.source} "
                            f"allows (max_taps {limits.max_taps})")
    tick_s = limits.tick_us * 1e-6
    q_bits = _q_bits()
    d = None
    for improve in (False, True):
        q = quantize(shaper, sample_time_s=tick_s, q_bits=q_bits, improve=improve)
        d = design_of(shaper, q, bands=shaper.bands, vtol=vtol, source=source, label=label,
                      max_taps=taps, deadband_q15=min(int(round(deadband * 32768)), 32767),
                      link_timeout_ticks=_ms_to_ticks(link_timeout_ms, limits.tick_us,
                                                      "--link-timeout-ms"))
        if max(d.worst_v_quantized) <= vtol:
            break
    assert d is not None
    if d.num_taps > taps:
        raise TableTooLarge(f"table too large: the shaper quantizes to {d.num_taps} taps, "
                            f"the limit is {taps}")
    if max(d.worst_v_quantized) > vtol:
        raise InfeasibleSpecError(
            f"the shaper quantized to the {limits.tick_us} us tick and Q{q_bits} gains has worst "
            f"V {pct(max(d.worst_v_quantized))} > vtol {pct(vtol)}",
            best_v=max(d.worst_v_quantized), best_shaper=d.quantized.as_shaper())
    return d.with_table(qualify_ticks=qualify_ticks_for(
        DEFAULT_QUALIFY_MS if qualify_ms is None else qualify_ms, d.last_delay_ticks,
        d.link_timeout_ticks, limits.tick_us))


def design_dict(d: Design) -> dict[str, Any]:
    """The JSON object of a design, in the project's one key set (:mod:`crane_shaper.vocab`).

    Parameters
    ----------
    d : Design

    Returns
    -------
    dict
        ``source``, ``vtol`` (fraction, None if none), ``bands`` (``[{low_hz, high_hz,
        damping}]``), ``shaper`` (``Shaper.to_dict``), ``table`` (``delays_ticks``,
        ``gains_q``, ``q_bits``, ``tick_us``, ``worst_v`` of the quantized taps per band and
        ``bytes``), ``qualify_ms``, ``dead_time_ms`` (what every start waits:
        :attr:`Design.dead_time_ticks`), ``deadband_q15``, ``link_timeout_ms``, ``max_taps``,
        ``adc_centre_lsb``, ``adc_span_lsb`` (the XBee ADC joystick's calibration, 0 0: none),
        ``actuators`` (the output stage's compensation blocks per axis, None: none).

    Examples
    --------
    >>> d = design(spec_for_modes([1.1], 0.4), default_limits(5000))
    >>> sorted(design_dict(d)["table"])[:3]
    ['bytes', 'delays_ticks', 'gains_q']
    """
    q = d.quantized
    return {
        "source": d.spec.source, "label": d.label,
        "vtol": None if math.isnan(d.spec.vtol) else float(d.spec.vtol),
        "bands": [b.to_dict() for b in d.spec.bands],
        "shaper": d.shaper.to_dict(),
        "table": {"delays_ticks": [int(x) for x in q.delays_ticks],
                  "gains_q": [int(x) for x in q.gains_q], "q_bits": int(q.q_bits),
                  "tick_us": int(d.tick_us), "worst_v": [float(v) for v in d.worst_v_quantized],
                  "bytes": int(d.table_size())},
        "qualify_ms": d.qualify_ticks * d.tick_us / 1e3,
        "dead_time_ms": d.dead_time_ticks * d.tick_us / 1e3,
        "deadband_q15": int(d.deadband_q15),
        "link_timeout_ms": d.link_timeout_ticks * d.tick_us / 1e3,
        "max_taps": int(d.max_taps),
        "adc_centre_lsb": int(d.adc_centre_lsb), "adc_span_lsb": int(d.adc_span_lsb),
        "actuators": None if d.actuators is None else [{k: int(v) for k, v in dict(b).items()} for b in d.actuators],
    }


def check_fits(d: Design, limits: TargetLimits) -> None:
    """Check the table against the target's limits.

    Parameters
    ----------
    d : Design
    limits : TargetLimits
        Taps, bytes and the future-output ring (ticks): the last delay must stay below the
        ring (the qualify time needs no ring space).

    Raises
    ------
    TableTooLarge
        A limit is exceeded (the message says which).

    Examples
    --------
    >>> d = design(spec_for_modes([1.1], 0.4), default_limits(5000))
    >>> check_fits(d, default_limits(5000))      # fits: returns None
    """
    if d.num_taps > limits.max_taps:
        raise TableTooLarge(f"table too large for the device: {d.num_taps} taps, "
                            f"the {limits.source} allows {limits.max_taps}")
    if d.table_size() > limits.table_max_bytes:
        raise TableTooLarge(f"table too large for the device: {d.table_size()} "
                            f"bytes, the {limits.source} holds {limits.table_max_bytes}")
    if d.last_delay_ticks >= limits.ring_ticks:
        raise TableTooLarge(
            f"table too large for the device: last delay {d.last_delay_ticks} ticks must stay "
            f"below its future-output ring of {limits.ring_ticks} ticks "
            f"({limits.ring_ticks * limits.tick_us / 1e6:g} s)")


def summary(d: Design) -> str:
    """A few lines: taps, duration, and the verified worst V of the quantized table per band.

    Parameters
    ----------
    d : Design

    Returns
    -------
    str
        Lines ``design:``, ``shaper:``, one per band, ``taps ...``, ``table: ...`` and
        ``dead time: ...`` (what the qualify time adds to every start).

    Examples
    --------
    >>> d = design(spec_for_modes([1.1], 0.4), default_limits(5000))
    >>> summary(d).splitlines()[1].startswith("shaper: ")
    True
    """
    q = d.quantized
    lines = [
        f"design: {d.spec.source}; vtol {pct(d.spec.vtol)}",
        f"shaper: {d.num_taps} taps (limit {d.max_taps}), duration {d.last_delay_ticks} ticks = "
        f"{d.last_delay_ticks * d.tick_us / 1e6:.3f} s at {d.tick_us} us/tick",
    ]
    for band, v_float, v_q in zip(d.spec.bands, d.shaper.worst_v, d.worst_v_quantized):
        lines.append(f"  band {band.low_hz:.3f}-{band.high_hz:.3f} Hz, damping {band.damping:g}: "
                     f"worst V {pct(v_q)} quantized ({pct(v_float)} designed)")
    lines.append("taps (delay ticks: gain Q15): " + ", ".join(
        f"{int(t)}:{int(g)}" for t, g in zip(q.delays_ticks, q.gains_q)))
    lines.append(f"table: {d.table_size()} bytes, qualify {d.qualify_ticks} ticks, deadband "
                 f"{d.deadband_q15} Q15, link timeout {d.link_timeout_ticks} ticks"
                 + (f", ADC joystick centre {d.adc_centre_lsb} span {d.adc_span_lsb} LSB" if d.adc_span_lsb else ""))
    lines.append(f"dead time: every start waits {d.dead_time_ticks} ticks = {1e3 * d.dead_time_s:g} ms "
                 f"(qualify {d.qualify_ticks * d.tick_us / 1e3:g} ms: shorter runs are spurious)")
    return "\n".join(lines)
