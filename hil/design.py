"""The project's shaper for a crane, and the one-tap "unshaped" table, as taps tables.

The chain is the one the host uses for the real device: the crane's own
linearised modes and the amplitude bands of those modes
(``plant.linear_modes``, ``plant.amplitude_bands``), widened by the design
insensitivity, -> ``shapers.design_direct`` on the 5 ms tick grid ->
``shapers.quantize`` (Q15 gains summing to exactly 32768) ->
``host.table.encode_table`` (the bytes the firmware loads through the serial
protocol). Every design here is a ``host.design.Design``, the one type the host
flashes too; this module adds the store of the project's designs under
``hil/designs/`` and the scenario's table parameters (:func:`table_bytes`).

Example::

    >>> from plant import preset
    >>> from hil.scenarios import ShaperSpec, FirmwareSpec
    >>> d = design_for_crane(preset("fmi"), ShaperSpec())
    >>> int(d.quantized.delays_ticks[0]), int(d.quantized.gains_q.sum())
    (0, 32768)
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from hil.scenarios import TICK_S, FirmwareSpec, ShaperSpec
from host.design import Design, design_of
from host.table import GAIN_ONE_Q15

__all__ = ["Design", "design_bands", "design_key", "design_fresh", "save_design", "load_saved_design",
           "design_for_crane", "design_from_json", "unshaped_design", "table_bytes", "DESIGN_DIR"]


def design_bands(crane, spec: ShaperSpec) -> tuple[tuple[float, float], ...]:
    """Bands (Hz) the project designs on: each mode's amplitude band up to
    ``spec.max_amplitude_deg``, widened to ``[(1 - I/2) lo, (1 + I/2) hi]``."""
    from host.design import bands_for_crane

    bands, _ = bands_for_crane(crane, spec.insensitivity, spec.max_amplitude_deg)
    return tuple(bands)


#: The committed reference designs (read-only, shipped with the package; tests/hil re-designs
#: and compares them). ``python -m hil design -o hil/designs`` refreshes them in a checkout.
DESIGN_DIR = Path(__file__).resolve().parent / "designs"


def cache_design_dir() -> Path:
    """Where designs made at run time are cached: ``<user cache>/designs``
    (:func:`crane_shaper.paths.cache_dir`), never the package or the source tree."""
    from crane_shaper import paths

    return paths.cache_dir() / "designs"


def design_key(crane, spec: ShaperSpec) -> str:
    """What a design depends on, as a string: the crane's full description and the spec."""
    return json.dumps({"crane": repr(crane), "spec": repr(spec), "tick_s": TICK_S}, sort_keys=True)


def design_fresh(crane, spec: ShaperSpec) -> Design:
    """Design the project's shaper for ``crane`` now (seconds to a minute: the amplitude
    bands need free-vibration runs, the grid design a linear programme).

    This is ``host.design.design``, the function that designs the table a crane
    builder flashes: the minimum-duration grid design, quantized to Q15 and re-verified
    (with a quantization margin where plain rounding would exceed vtol). It runs without
    a tap limit below the build's (the fast LP, not the slow tap-limited search), then
    the tap count is checked against ``spec.max_taps``.
    """
    from host.design import DesignSpec, default_limits, design
    from shapers import Band

    bands_hz = design_bands(crane, spec)
    dspec = DesignSpec(bands=tuple(Band(lo, hi) for lo, hi in bands_hz), vtol=spec.vtol,
                       source=f"crane {crane.name}")
    d = design(dspec, default_limits(int(round(TICK_S * 1e6))))
    if d.num_taps > spec.max_taps:
        raise ValueError(f"shaper.max_taps: the design for {crane.name} needs "
                         f"{d.num_taps} taps, more than {spec.max_taps}")
    return d


def _design_name(crane, spec: ShaperSpec) -> str:
    import hashlib

    h = hashlib.sha1(design_key(crane, spec).encode()).hexdigest()[:12]
    return f"{crane.name}-{h}.json"


def save_design(design: Design, crane, spec: ShaperSpec, directory: Path | None = None) -> Path:
    """Store a design as ``directory/<crane>-<hash of design_key>.json``.

    ``directory`` defaults to :func:`cache_design_dir` (created if needed); returns the file.
    """
    directory = cache_design_dir() if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    p = directory / _design_name(crane, spec)
    q = design.quantized
    p.write_text(json.dumps({"key": design_key(crane, spec), "bands_hz": design.bands_hz,
                             "shaper": json.loads(design.shaper.to_json()),
                             "delays_ticks": [int(x) for x in q.delays_ticks],
                             "gains_q15": [int(x) for x in q.gains_q]}, indent=1) + "\n")
    return p


def load_saved_design(crane, spec: ShaperSpec) -> Design | None:
    """The stored design for exactly this crane and spec (float shaper and its stored
    quantization, whose gains must sum to 32768): the committed reference in
    :data:`DESIGN_DIR`, else the cached one in :func:`cache_design_dir`; None if absent."""
    from shapers import Band, QuantizedShaper, Shaper

    name = _design_name(crane, spec)
    for p in (DESIGN_DIR / name, cache_design_dir() / name):
        if not p.is_file():
            continue
        try:
            data = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            continue            # a damaged cache entry is designed again
        if data.get("key") == design_key(crane, spec):
            break
    else:
        return None
    shaper = Shaper.from_json(json.dumps(data["shaper"]))
    if "gains_q15" not in data:
        return None
    q = QuantizedShaper(delays_ticks=np.array(data["delays_ticks"], dtype=np.int64),
                        gains_q=np.array(data["gains_q15"], dtype=np.int64), sample_time_s=TICK_S,
                        q_bits=15, source=shaper)
    if int(q.gains_q.sum()) != GAIN_ONE_Q15 or q.delays_ticks[0] != 0 or np.any(np.diff(q.delays_ticks) <= 0):
        raise ValueError(f"stored design {p}: gains do not sum to {GAIN_ONE_Q15} or delays not increasing")
    return design_of(shaper, q, bands=[Band(float(lo), float(hi)) for lo, hi in data["bands_hz"]],
                     vtol=spec.vtol, source=f"crane {crane.name}", label="project shaper")


@functools.lru_cache(maxsize=16)
def design_for_crane(crane, spec: ShaperSpec) -> Design:
    """The project's shaper for ``crane`` (a plant.Crane) designed per ``spec``.

    Uses the design stored for exactly this crane and spec (a committed reference in
    hil/designs/, tests/hil re-designs and compares; else the user cache, which
    ``python -m hil design`` fills), else designs it now (:func:`design_fresh`) and caches it.
    """
    saved = load_saved_design(crane, spec)
    if saved is not None:
        return saved
    d = design_fresh(crane, spec)
    try:
        save_design(d, crane, spec)
    except OSError:
        pass
    return d


def design_from_json(path: str | Path, label: str | None = None) -> Design:
    """A shaper saved with ``Shaper.to_json`` (e.g. by ``python -m shapers``), quantized on
    the 5 ms grid."""
    from shapers import Shaper, quantize

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"shaper: no such file {p}")
    try:
        shaper = Shaper.from_json(p.read_text())
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"shaper: {p} is not a shaper JSON: {exc}") from exc
    q = quantize(shaper, sample_time_s=TICK_S, q_bits=15)
    return design_of(shaper, q, bands=tuple(getattr(shaper, "bands", ())), source=f"shaper file {p}",
                     label=label or p.stem)


def unshaped_design() -> Design:
    """The one-tap table (gain 1.0 at delay 0): the firmware passes the input through."""
    from shapers import Shaper, quantize

    shaper = Shaper(amplitudes=np.array([1.0]), times_s=np.array([0.0]), bands=(), worst_v=(),
                    kind="unshaped")
    return design_of(shaper, quantize(shaper, TICK_S, 15), source="one tap", label="unshaped")


def table_bytes(design: Design, fw: FirmwareSpec, qualify_ticks: int | None = None,
                sequence: int = 1) -> bytes:
    """The taps table image for ``design`` with the scenario's firmware parameters (and
    ``qualify_ticks`` instead of the scenario's if given; the flag STOP_IMMEDIATE with
    ``fw.stop_immediate``)."""
    raw = design.with_table(qualify_ticks=fw.qualify_ticks if qualify_ticks is None else qualify_ticks,
                            deadband_q15=fw.deadband_q15,
                            link_timeout_ticks=fw.link_timeout_ticks).encode(sequence)
    if not fw.stop_immediate:
        return raw
    if design.actuators is not None:   # a table set: the flag on it (ACTUATOR stays)
        from host import wire
        from host.table import decode_set, encode_set

        d = decode_set(raw)
        t = d["tables"][0]
        return encode_set([(t["delays_ticks"], t["gains_q15"])], sample_period_us=d["sample_period_us"],
                          qualify_ticks=d["qualify_ticks"], deadband_q15=d["deadband_q15"],
                          link_timeout_ticks=d["link_timeout_ticks"], sequence=d["sequence"],
                          flags=wire.TABLE_FLAGS["STOP_IMMEDIATE"], actuators=d["actuators"])
    from host import wire
    from host.table import decode_table, encode_table

    d = decode_table(raw)
    return encode_table(d["delays_ticks"], d["gains_q15"], sample_period_us=d["sample_period_us"],
                        qualify_ticks=d["qualify_ticks"], deadband_q15=d["deadband_q15"],
                        link_timeout_ticks=d["link_timeout_ticks"], sequence=d["sequence"],
                        flags=wire.TABLE_FLAGS["STOP_IMMEDIATE"])
