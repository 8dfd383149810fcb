"""Campaigns: thousands of firmware-in-the-loop runs over a crane's envelope and faults (issue 17).

A campaign spec (TOML, :func:`load_spec`) names a crane file with its envelope, the design (the
scheduled family of ``host.family`` or a stored table / table set image), the factors with
their distributions, the number of runs and a seed. Run ``i`` draws its factors from
``numpy.random.SeedSequence(seed, spawn_key=(i,))`` alone, so any run is reproduced from
(seed, index) without the others (:func:`run_one`, ``python -m hil campaign SPEC --replay i``).

One run, 5 ms ticks over ``duration_s``:

1. the operator's samples: a profile of the library :data:`PROFILES` (hold, taps, reversal,
   trapezoid) with random parameters, through ``hil.profiles.profile_samples``;
2. the radio: every tick's sample is lost by a Gilbert-Elliott chain
   (``host.channel.GilbertElliott.from_burst(loss, burst_frames)``, stepped once per sample,
   drawn from the run's generator) and otherwise reaches the firmware ``latency_ticks`` ticks
   later; a tick without a sample gets none (the firmware's link watchdog holds the last one
   for the table's link timeout, then stops);
3. the real firmware core (the native library ``libcrane_fw.so``, the LPC1768's ring) runs
   the design, its rope length read from the ADC at the run's rope length (a table set);
   the same inputs drive a second device with the one-tap table through the same gate, the
   unshaped reference the residual % is of (``hil.envelope``'s convention);
4. both commands drive the crane at the run's rope length and load, its modes moved by
   ``mode_scale`` (``hil.envelope.real_crane``), in ``plant.batch``'s minimal-coordinate
   model.

The batched path (:func:`run_chunk`) runs the firmware of each run in one C call
(``fw_native_run``) and the plant of every run of the chunk in one compiled call
(``plant.batch.drive_many``); the single path (:func:`run_one`) ticks the firmware and steps
the plant one tick at a time through their one-device APIs. Both give the same row to the
last bit (tests/hil/test_campaign.py).

:func:`run_campaign` schedules the chunks on Dask (a local cluster, or an existing scheduler)
and writes one Parquet file per chunk; :func:`report` reads them back.

Example
-------
>>> spec = spec_from_dict({"name": "demo", "crane": "bay", "runs": 4, "seed": 7,
...                        "table": {"delays_ticks": [0], "gains_q15": [32768]},
...                        "factors": {"loss": {"dist": "uniform", "low": 0.0, "high": 0.3}}})
>>> row = run_one(spec, prepare_design(spec), 2)
>>> row["run"], 0.0 <= row["loss"] <= 0.3
(2, True)
>>> row == run_one(spec, prepare_design(spec), 2)        # the same (seed, index), the same row
True
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from hil.scenarios import TICK_S
from host import wire

__all__ = ["FACTORS", "PROFILES", "DISTRIBUTIONS", "CampaignSpec", "Factor", "DesignImages", "load_spec",
           "spec_from_dict", "prepare_design", "draw_factors", "run_one", "run_chunk", "chunks", "run_campaign",
           "read_rows", "report", "Report", "CampaignInterrupted", "CampaignWorkerError"]

#: The distributions a factor may take, with their parameters.
DISTRIBUTIONS = {"constant": ("value",), "uniform": ("low", "high"), "normal": ("mean", "sd"),
                 "integers": ("low", "high"), "choice": ("values",), "grid": ("values",)}

#: The factors of a run: their kind and the values they may take (checked against a spec).
FACTORS = {
    "mode_scale": "float",      # the real crane's modes are this times the design's
    "length_m": "float",        # rope (link 1) length, m, within the envelope
    "load": "str",              # a load of the envelope
    "profile": "str",           # an operator profile of PROFILES
    "loss": "float",            # long-run fraction of samples lost, 0 .. < 1
    "burst_frames": "float",    # mean length of a loss burst, samples (>= 1)
    "latency_ticks": "int",     # ticks from a sample's send to the firmware (>= 0)
}

#: The operator profiles: each parameter's uniform range (fractions of full speed for
#: ``value``/``speed``, accelerations in full speeds per second, times in s, counts as ints).
PROFILES: dict[str, dict[str, tuple[float, float]]] = {
    "hold": {"start_s": (0.2, 1.0), "hold_s": (1.0, 6.0), "value": (0.3, 1.0)},
    "taps": {"start_s": (0.2, 1.0), "taps": (2, 5), "tap_s": (0.05, 0.4), "gap_s": (0.3, 1.5),
             "value": (0.3, 1.0)},
    "reversal": {"start_s": (0.2, 1.0), "hold_s": (1.0, 3.0), "gap_s": (0.05, 0.5), "value": (0.3, 1.0)},
    "trapezoid": {"start_s": (0.2, 1.0), "accel": (0.5, 2.0), "speed": (0.3, 1.0), "cruise_s": (0.5, 4.0)},
}
#: Integer-valued profile parameters.
_INT_PARAMS = {"taps"}

#: Runs per chunk (one Dask task, one Parquet file) unless the spec says, and the most a spec
#: may ask for (a chunk's rows are held in memory and lost whole on Ctrl-C).
DEFAULT_CHUNK_RUNS = 100
MAX_CHUNK_RUNS = 10_000
#: The most runs a campaign may have.
MAX_RUNS = 10_000_000
#: A run lasts this long unless the spec says, s.
DEFAULT_DURATION_S = 20.0
#: The residual the report counts runs within, % of the unshaped reference.
DEFAULT_WITHIN_PCT = 5.0
#: Worst runs listed in the report.
WORST_LISTED = 10
#: The campaign's plant step: one RK4 step per 5 ms tick. Against the body-coordinate model at
#: its 1 ms step the angles differ by at most about 1e-7 of their peak over the bay envelope's
#: corners (docs/hil.md; tests/hil/test_campaign.py holds 1e-4), far below the 5 % counted.
DEFAULT_PLANT_STEP_S = TICK_S

_SPEC_KEYS = {"name", "description", "crane", "design", "table", "runs", "seed", "duration_s", "chunk_runs",
              "plant_step_s", "within_pct", "min_fraction", "factors", "profiles"}


class CampaignInterrupted(Exception):
    """Ctrl-C during a campaign: the chunks written so far stay on disk (``done`` of ``total``)."""

    def __init__(self, out_dir: Path, done: int, total: int) -> None:
        super().__init__(f"interrupted: {done} of {total} chunks in {out_dir}; the same command resumes")
        self.out_dir, self.done, self.total = out_dir, done, total


class CampaignWorkerError(RuntimeError):
    """A chunk failed on the cluster (e.g. a worker without the package); the chunks written
    before stay on disk."""


@dataclass(frozen=True)
class Factor:
    """One factor's distribution (see :data:`DISTRIBUTIONS`)."""

    name: str
    dist: str
    params: Mapping[str, Any]

    def draw(self, rng: np.random.Generator, grid_value: Any = None) -> Any:
        """One value from ``rng`` (a grid factor takes ``grid_value``; a constant draws nothing)."""
        p = self.params
        if self.dist == "grid":
            return grid_value
        if self.dist == "constant":
            return p["value"]
        if self.dist == "uniform":
            v: Any = float(rng.uniform(p["low"], p["high"]))
        elif self.dist == "normal":
            v = float(rng.normal(p["mean"], p["sd"]))
        elif self.dist == "integers":
            v = int(rng.integers(p["low"], p["high"], endpoint=True))
        else:
            v = p["values"][int(rng.integers(len(p["values"])))]
        return int(round(v)) if FACTORS[self.name] == "int" else v

    def support(self) -> list[Any]:
        """The values' extremes (or every value of a choice or grid), to check the ranges."""
        p = self.params
        if self.dist == "constant":
            return [p["value"]]
        if self.dist in ("uniform", "integers"):
            return [p["low"], p["high"]]
        if self.dist == "normal":   # 5 sd cover all but 6e-7 of the draws
            return [p["mean"] - 5 * p["sd"], p["mean"] + 5 * p["sd"]]
        return list(p["values"])


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed, checked campaign spec (:func:`load_spec`). ``crane_path`` is a crane file;
    ``table`` a stored image (bytes) or None for ``design = "family"``."""

    name: str
    crane_path: str
    crane_text: str
    design: str
    table: bytes | None
    runs: int
    seed: int
    duration_s: float
    chunk_runs: int
    plant_step_s: float
    within_pct: float
    min_fraction: float | None
    factors: Mapping[str, Factor]
    profiles: Mapping[str, Mapping[str, tuple[float, float]]]
    spec_path: str | None = None

    @property
    def n_ticks(self) -> int:
        """Ticks of a run."""
        return int(round(self.duration_s / TICK_S))

    @property
    def grid(self) -> list[tuple[str, list[Any]]]:
        """The grid factors and their values, in the spec's order."""
        return [(f.name, list(f.params["values"])) for f in self.factors.values() if f.dist == "grid"]

    def crane(self):
        """The nominal crane (with its envelope), from the crane file's text the spec carries
        (a worker on another machine needs no copy of the file)."""
        from plant.description import crane_from_dict

        return crane_from_dict(tomllib.loads(self.crane_text), name=Path(self.crane_path).stem)

    def digest(self) -> str:
        """A hash of everything that decides the rows (the crane file's text, the factors, ...)."""
        d = {"name": self.name, "crane": self.crane_text, "design": self.design,
             "table": None if self.table is None else self.table.hex(), "runs": self.runs, "seed": self.seed,
             "duration_s": self.duration_s, "chunk_runs": self.chunk_runs, "plant_step_s": self.plant_step_s,
             "factors": {k: [f.dist, dict(f.params)] for k, f in self.factors.items()},
             "profiles": {k: {a: list(b) for a, b in v.items()} for k, v in self.profiles.items()}}
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _num(where: str, v: Any, *, integer: bool = False) -> float:
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not math.isfinite(float(v)):
        raise ValueError(f"{where}: expected {'an integer' if integer else 'a number'}, got {v!r}")
    return int(v) if integer else float(v)


def _factor(name: str, raw: Any, default: Factor) -> Factor:
    where = f"campaign factors.{name}"
    if not isinstance(raw, dict):
        raw = {"dist": "constant", "value": raw}
    dist = raw.get("dist", "constant")
    if dist not in DISTRIBUTIONS:
        raise ValueError(f"{where}.dist: one of {sorted(DISTRIBUTIONS)}, got {dist!r}")
    keys = set(raw) - {"dist"}
    want = set(DISTRIBUTIONS[dist])
    if keys != want:
        raise ValueError(f"{where} ({dist}): needs exactly {sorted(want)}, got {sorted(keys)}")
    kind = FACTORS[name]
    p: dict[str, Any] = {}
    if dist in ("choice", "grid"):
        vals = raw["values"]
        if not isinstance(vals, list) or not vals:
            raise ValueError(f"{where}.values: a non-empty list, got {vals!r}")
        p["values"] = [v if kind == "str" else _num(f"{where}.values", v, integer=kind == "int") for v in vals]
        if kind == "str" and not all(isinstance(v, str) for v in vals):
            raise ValueError(f"{where}.values: names (strings), got {vals!r}")
    elif dist == "constant":
        v = raw["value"]
        p["value"] = v if kind == "str" else _num(f"{where}.value", v, integer=kind == "int")
    else:
        if kind == "str":
            raise ValueError(f"{where}: {name} takes names: dist constant, choice or grid, not {dist}")
        for k in DISTRIBUTIONS[dist]:
            p[k] = _num(f"{where}.{k}", raw[k], integer=dist == "integers")
        if dist in ("uniform", "integers") and not p["low"] <= p["high"]:
            raise ValueError(f"{where}: low {p['low']} above high {p['high']}")
        if dist == "normal" and not p["sd"] > 0:
            raise ValueError(f"{where}: sd must be positive, got {p['sd']}")
    return Factor(name, dist, p)


def _check_ranges(factors: Mapping[str, Factor], crane, profiles: Mapping[str, Any]) -> None:
    """Refuse values a run cannot take (one line naming the factor and the range)."""
    from host.channel import GilbertElliott

    env = crane.envelope
    sup = {k: f.support() for k, f in factors.items()}
    loads = [ld.name for ld in env.loads]

    def need(name: str, ok: bool, what: str) -> None:
        if not ok:
            raise ValueError(f"campaign factors.{name}: {what}, got {sup[name]}")

    need("mode_scale", all(0.5 <= v <= 2.0 for v in sup["mode_scale"]), "within 0.5 .. 2")
    need("length_m", all(env.length_min_m <= v <= env.length_max_m for v in sup["length_m"]),
         f"within the envelope's {env.length_min_m:g} .. {env.length_max_m:g} m")
    need("load", all(v in loads for v in sup["load"]), f"loads of the envelope {loads}")
    need("profile", all(v in profiles for v in sup["profile"]), f"profiles of {sorted(profiles)}")
    need("loss", all(0.0 <= v < 1.0 for v in sup["loss"]), "a fraction in 0 .. < 1")
    need("burst_frames", all(v >= 1.0 for v in sup["burst_frames"]), "at least 1 sample")
    need("latency_ticks", all(0 <= v <= 1000 for v in sup["latency_ticks"]), "0 .. 1000 ticks")
    hi_loss, lo_burst = max(sup["loss"]), min(sup["burst_frames"])
    if hi_loss > 0.0:
        try:
            GilbertElliott.from_burst(hi_loss, lo_burst)
        except ValueError as exc:
            raise ValueError(f"campaign factors.loss/burst_frames: loss {hi_loss:g} with bursts of "
                             f"{lo_burst:g}: {exc}") from None


def spec_from_dict(data: Mapping[str, Any], base_dir: Path | None = None, spec_path: str | None = None) -> CampaignSpec:
    """Check a campaign spec given as a dict (a parsed TOML file) and resolve its files.

    Parameters
    ----------
    data : mapping
        The spec's keys (docs/hil.md, "Campaigns"). ``table`` may also be a dict
        ``{delays_ticks, gains_q15}`` (a single table, the gate's defaults of ``host.design``).
    base_dir : pathlib.Path, optional
        Where relative paths (crane file, table image) start; default the working directory.

    Returns
    -------
    CampaignSpec

    Raises
    ------
    ValueError
        One line naming the key: an unknown key or factor, a bad distribution, a value out of
        range, a missing file.
    """
    from plant.description import load_crane, preset_path

    base = Path(".") if base_dir is None else Path(base_dir)
    unknown = set(data) - _SPEC_KEYS
    if unknown:
        raise ValueError(f"campaign: unknown key(s) {sorted(unknown)} (known: {sorted(_SPEC_KEYS)})")
    name = data.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "._-" for c in name):
        raise ValueError(f"campaign name: letters, digits, '.', '_', '-', got {name!r}")
    crane_ref = data.get("crane")
    if not isinstance(crane_ref, str):
        raise ValueError(f"campaign crane: a preset name or a crane file path, got {crane_ref!r}")
    if crane_ref.endswith(".toml") or "/" in crane_ref:
        cpath = Path(crane_ref) if Path(crane_ref).is_absolute() else base / crane_ref
        if not cpath.is_file():
            raise ValueError(f"campaign crane: no such file {cpath}")
    else:
        try:
            cpath = preset_path(crane_ref)
        except (KeyError, ValueError, FileNotFoundError) as exc:
            raise ValueError(f"campaign crane: {exc}") from None
    crane = load_crane(cpath)
    if crane.envelope is None:
        raise ValueError(f"campaign crane: {cpath} has no [envelope] (a campaign runs over one)")
    env = crane.envelope
    design = data.get("design", "family" if "table" not in data else "table")
    table = None
    if "table" in data:
        if design != "table":
            raise ValueError("campaign: give design = \"family\" or a table, not both")
        t = data["table"]
        if isinstance(t, dict):
            from host import table as tb
            from host.design import DEFAULT_LINK_TIMEOUT_MS, DEFAULT_QUALIFY_MS

            tick_ms = wire.DEFAULT_TICK_US / 1000.0
            table = tb.encode_table(list(t.get("delays_ticks", [])), list(t.get("gains_q15", [])),
                                    qualify_ticks=int(round(DEFAULT_QUALIFY_MS / tick_ms)),
                                    link_timeout_ticks=int(round(DEFAULT_LINK_TIMEOUT_MS / tick_ms)),
                                    sample_period_us=wire.DEFAULT_TICK_US, sequence=1)
        elif isinstance(t, str):
            tpath = Path(t) if Path(t).is_absolute() else base / t
            if not tpath.is_file():
                raise ValueError(f"campaign table: no such file {tpath}")
            table = tpath.read_bytes()
        else:
            raise ValueError(f"campaign table: a table image file, got {t!r}")
    elif design != "family":
        raise ValueError(f"campaign design: \"family\" (or give a stored table), got {design!r}")
    runs_raw = data.get("runs")
    chunk = _num("campaign chunk_runs", data.get("chunk_runs", DEFAULT_CHUNK_RUNS), integer=True)
    if not 1 <= chunk <= MAX_CHUNK_RUNS:
        raise ValueError(f"campaign chunk_runs: 1 .. {MAX_CHUNK_RUNS}, got {chunk}")
    seed = _num("campaign seed", data.get("seed", 0), integer=True)
    if seed < 0:
        raise ValueError(f"campaign seed: not negative, got {seed}")
    duration = _num("campaign duration_s", data.get("duration_s", DEFAULT_DURATION_S))
    if not 1.0 <= duration <= 3600.0:
        raise ValueError(f"campaign duration_s: 1 .. 3600 s, got {duration}")
    step = _num("campaign plant_step_s", data.get("plant_step_s", DEFAULT_PLANT_STEP_S))
    if not 1e-5 <= step <= TICK_S:
        raise ValueError(f"campaign plant_step_s: 1e-5 .. {TICK_S} s, got {step}")
    within = _num("campaign within_pct", data.get("within_pct", DEFAULT_WITHIN_PCT))
    if not within > 0:
        raise ValueError(f"campaign within_pct: positive, got {within}")
    min_frac = data.get("min_fraction")
    if min_frac is not None:
        min_frac = _num("campaign min_fraction", min_frac)
        if not 0.0 <= min_frac <= 1.0:
            raise ValueError(f"campaign min_fraction: 0 .. 1, got {min_frac}")
    # the operator profiles: the library, its ranges narrowed or moved by [profiles.NAME]
    profiles = {k: dict(v) for k, v in PROFILES.items()}
    raw_prof = data.get("profiles", {})
    if not isinstance(raw_prof, dict):
        raise ValueError("campaign profiles: a table of [profiles.NAME]")
    for pname, over in raw_prof.items():
        if pname not in profiles:
            raise ValueError(f"campaign profiles.{pname}: unknown profile (known: {sorted(PROFILES)})")
        if not isinstance(over, dict):
            raise ValueError(f"campaign profiles.{pname}: a table of parameter = [low, high]")
        for k, v in over.items():
            if k not in profiles[pname]:
                raise ValueError(f"campaign profiles.{pname}.{k}: unknown parameter (known: {sorted(profiles[pname])})")
            if not (isinstance(v, list) and len(v) == 2):
                raise ValueError(f"campaign profiles.{pname}.{k}: [low, high], got {v!r}")
            lo = _num(f"campaign profiles.{pname}.{k}", v[0], integer=k in _INT_PARAMS)
            hi = _num(f"campaign profiles.{pname}.{k}", v[1], integer=k in _INT_PARAMS)
            if not 0 <= lo <= hi or (k in ("value", "speed") and hi > 1.0) or (k == "taps" and lo < 1):
                raise ValueError(f"campaign profiles.{pname}.{k}: 0 <= low <= high"
                                 f"{' <= 1' if k in ('value', 'speed') else ''}, got {v!r}")
            profiles[pname][k] = (lo, hi)
    defaults = {
        "mode_scale": Factor("mode_scale", "constant", {"value": 1.0}),
        "length_m": Factor("length_m", "uniform", {"low": env.length_min_m, "high": env.length_max_m}),
        "load": Factor("load", "choice", {"values": [ld.name for ld in env.loads]}),
        "profile": Factor("profile", "choice", {"values": sorted(PROFILES)}),
        "loss": Factor("loss", "constant", {"value": 0.0}),
        "burst_frames": Factor("burst_frames", "constant", {"value": 1.0}),
        "latency_ticks": Factor("latency_ticks", "constant", {"value": 0}),
    }
    if not env.loads:
        raise ValueError(f"campaign crane: {cpath}'s envelope has no [[envelope.load]]")
    raw_f = data.get("factors", {})
    if not isinstance(raw_f, dict):
        raise ValueError("campaign factors: a table of [factors.NAME]")
    bad = set(raw_f) - set(FACTORS)
    if bad:
        raise ValueError(f"campaign factors: unknown factor(s) {sorted(bad)} (known: {sorted(FACTORS)})")
    factors = {k: (_factor(k, raw_f[k], defaults[k]) if k in raw_f else defaults[k]) for k in FACTORS}
    _check_ranges(factors, crane, profiles)
    n_grid = math.prod(len(f.params["values"]) for f in factors.values() if f.dist == "grid")
    runs = n_grid if runs_raw is None and n_grid > 1 else runs_raw
    if runs is None:
        raise ValueError("campaign runs: required (the number of runs)")
    runs = _num("campaign runs", runs, integer=True)
    if not 1 <= runs <= MAX_RUNS:
        raise ValueError(f"campaign runs: 1 .. {MAX_RUNS}, got {runs}")
    return CampaignSpec(name=name, crane_path=str(cpath), crane_text=Path(cpath).read_text(), design=design,
                        table=table, runs=runs, seed=seed, duration_s=duration, chunk_runs=chunk,
                        plant_step_s=step, within_pct=within, min_fraction=min_frac, factors=factors,
                        profiles=profiles, spec_path=spec_path)


def load_spec(path: str | os.PathLike[str]) -> CampaignSpec:
    """Read and check a campaign spec TOML file (:func:`spec_from_dict`; ValueError for a missing
    file or bad TOML, one line)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"campaign spec: no such file {p}")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"campaign spec {p}: bad TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"campaign spec {p}: not a text file") from None
    return spec_from_dict(data, p.parent, spec_path=str(p))


# ---- the design the firmware runs -------------------------------------------------------------

@dataclass(frozen=True)
class DesignImages:
    """What every run's firmware boots: the flash of a device that loaded the design, and of one
    that loaded the one-tap reference (the same gate), with the numbers a run needs."""

    image: bytes
    flash: bytes
    reference_flash: bytes
    slot_size: int
    ring_ticks: int
    qualify_ticks: int
    link_timeout_ticks: int
    rope_source: str
    rope_calibration: Mapping[str, int]
    tables: int


def design_family(crane) -> bytes:
    """The scheduled family of ``host.family`` for the LPC1768's limits, the rope read from the
    ADC (4-20 mA over the envelope, ``hil.envelope.adc_calibration``): the set's image. Minutes
    for the bay crane (its amplitude bands); :func:`run_campaign` stores it with the results."""
    from hil import envelope as he
    from host.design import DEFAULT_INSENSITIVITY, DEFAULT_LINK_TIMEOUT_MS, DEFAULT_QUALIFY_MS, DEFAULT_VTOL
    from host.family import DEFAULT_ENVELOPE_AMPLITUDE_DEG, design_crane_family

    tick_us, max_taps, ring, max_tables = he.lpc1768_limits()
    env = crane.envelope
    fd = design_crane_family(crane, tick_us=tick_us, max_taps=max_taps, ring_ticks=ring, max_tables=max_tables,
                             vtol=DEFAULT_VTOL, insensitivity=DEFAULT_INSENSITIVITY,
                             max_amplitude_deg=DEFAULT_ENVELOPE_AMPLITUDE_DEG, qualify_ms=DEFAULT_QUALIFY_MS,
                             link_timeout_ms=DEFAULT_LINK_TIMEOUT_MS, rope_source="ADC",
                             rope_calibration=he.adc_calibration(env.length_min_m, env.length_max_m))
    return fd.encode(1)


_LIBS: dict[int, Any] = {}


def firmware_library(ring_ticks: int):
    """The native firmware library with ``ring_ticks`` (built on first use; once per process)."""
    from hil.firmware import build_library, load_library

    if ring_ticks not in _LIBS:
        _LIBS[ring_ticks] = load_library(build_library(ring_ticks))
    return _LIBS[ring_ticks]


def prepare_design(spec: CampaignSpec, image: bytes | None = None) -> DesignImages:
    """Load the design (``image``, else the spec's table; a family must be given as ``image``)
    into a firmware device and keep its flash; the same for the one-tap reference.

    Raises ValueError (one line) if the firmware refuses the image or its rope source is one a
    campaign cannot feed (COMMAND or RADIO: the rope comes from the ADC here)."""
    from hil import envelope as he
    from hil.firmware import Firmware
    from host import table as tb

    img = image if image is not None else spec.table
    if img is None:
        raise ValueError("campaign: design the family first (run_campaign does) or give a table")
    try:
        info = tb.decode_set(img)
    except ValueError as exc:
        raise ValueError(f"campaign table: not a table or table set image: {exc}") from None
    sources = {v: k for k, v in tb.ROPE_SOURCES.items()}
    source = sources.get(int(info["rope_source"]), "?")
    if source not in ("NONE", "ADC"):
        raise ValueError(f"campaign table: rope_source {source}; a campaign reads the rope from the ADC "
                         f"(design the set with rope_source ADC) or runs a single table")
    tick_us, _, ring, _ = he.lpc1768_limits()
    lib = firmware_library(ring)
    slot = max(512, 1 << (len(img) - 1).bit_length())
    cal = {k: int(info[k]) for k in ("rope_adc_4ma_lsb", "rope_adc_20ma_lsb", "rope_4ma_mm", "rope_20ma_mm")}

    def flashed(image_bytes: bytes, slot_size: int) -> bytes:
        fw = Firmware(slot_size=slot_size, lib=lib)
        refused = fw.validate(image_bytes)
        if refused != 0:
            raise ValueError(f"campaign table: the firmware refuses it ({wire.error_name(refused)})")
        if source == "ADC":
            fw.set_rope_adc(cal["rope_adc_4ma_lsb"])
        fw.load_table(image_bytes)
        return bytes(fw.flash)

    one_tap = he.one_tap_table(int(info["qualify_ticks"]), int(info["link_timeout_ticks"]), tick_us)
    return DesignImages(image=bytes(img), flash=flashed(img, slot), reference_flash=flashed(one_tap, 512),
                        slot_size=slot, ring_ticks=ring, qualify_ticks=int(info["qualify_ticks"]),
                        link_timeout_ticks=int(info["link_timeout_ticks"]), rope_source=source,
                        rope_calibration=cal, tables=int(info["num_tables"]))


# ---- one run's inputs ---------------------------------------------------------------------------

def _rngs(seed: int, index: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The run's two generators (factors and profile; radio), from (seed, index) alone."""
    ss = np.random.SeedSequence(seed, spawn_key=(int(index),))
    a, b = ss.spawn(2)
    return np.random.default_rng(a), np.random.default_rng(b)


def draw_factors(spec: CampaignSpec, index: int) -> dict[str, Any]:
    """The factors of run ``index`` and its profile's parameters (``profile_params``, a dict).

    Example
    -------
    >>> spec = spec_from_dict({"name": "d", "crane": "bay", "runs": 3, "seed": 1,
    ...                        "table": {"delays_ticks": [0], "gains_q15": [32768]}})
    >>> draw_factors(spec, 1) == draw_factors(spec, 1)
    True
    """
    if not 0 <= index < spec.runs:
        raise ValueError(f"run index {index} outside 0 .. {spec.runs - 1}")
    rng, _ = _rngs(spec.seed, index)
    grid = spec.grid
    point: dict[str, Any] = {}
    if grid:
        sizes = [len(v) for _, v in grid]
        rest = index % math.prod(sizes)
        for (name, vals), size in zip(reversed(grid), reversed(sizes)):
            point[name] = vals[rest % size]
            rest //= size
    out = {name: f.draw(rng, point.get(name)) for name, f in spec.factors.items()}
    ranges = spec.profiles[out["profile"]]
    params = {}
    for k, (lo, hi) in ranges.items():
        params[k] = int(rng.integers(lo, hi, endpoint=True)) if k in _INT_PARAMS else float(rng.uniform(lo, hi))
    out["profile_params"] = params
    return out


def joystick_q15(profile: str, params: Mapping[str, Any], n_ticks: int, full_speed_mps: float) -> np.ndarray:
    """The operator's samples (int16 Q15, ``n_ticks``) of a profile of :data:`PROFILES`, through
    ``hil.profiles.profile_samples`` (``value``/``speed`` are fractions of full speed, ``accel``
    full speeds per second)."""
    from hil.profiles import profile_samples

    p = params
    if profile == "hold":
        table = {"profile": "taps", "durations_s": [p["hold_s"]], "start_s": p["start_s"], "value": p["value"]}
    elif profile == "taps":
        table = {"profile": "taps", "durations_s": [p["tap_s"]] * int(p["taps"]), "gap_s": p["gap_s"],
                 "start_s": p["start_s"], "value": p["value"]}
    elif profile == "reversal":
        table = {"profile": "taps", "durations_s": [p["hold_s"], p["hold_s"]], "gap_s": p["gap_s"],
                 "start_s": p["start_s"], "value": p["value"], "alternate_sign": True}
    elif profile == "trapezoid":
        table = {"profile": "trapezoid", "start_s": p["start_s"], "accel_mps2": p["accel"] * full_speed_mps,
                 "speed_mps": p["speed"] * full_speed_mps, "cruise_s": p["cruise_s"]}
    else:
        raise ValueError(f"profile {profile!r}: one of {sorted(PROFILES)}")
    return profile_samples(table, n_ticks, TICK_S, full_speed_mps)


def _lost_samples(rng: np.random.Generator, n: int, loss: float, burst_frames: float) -> np.ndarray:
    """Which of ``n`` samples the Gilbert-Elliott chain of (loss, burst) loses (bool), the chain
    stepped once per sample from the good state, one uniform each."""
    from host.channel import GilbertElliott

    u = rng.random(n)
    if loss <= 0.0:
        return np.zeros(n, dtype=bool)
    ge = GilbertElliott.from_burst(loss, burst_frames)
    return _ge_chain(u, ge.p_good_to_bad, ge.p_bad_to_good)


def _ge_chain(u: np.ndarray, p_gb: float, p_bg: float) -> np.ndarray:
    from plant import _kernel  # noqa: F401  (numba's cache directory)

    global _GE
    if _GE is None:
        from numba import njit

        @njit(cache=True)
        def chain(u, p_gb, p_bg, out):
            bad = False
            for k in range(u.shape[0]):
                if bad:
                    if u[k] < p_bg:
                        bad = False
                elif u[k] < p_gb:
                    bad = True
                out[k] = bad
        _GE = chain
    out = np.zeros(u.shape[0], dtype=np.bool_)
    _GE(u, p_gb, p_bg, out)
    return out


_GE = None


@dataclass
class RunInputs:
    """What one run feeds its firmware and its crane."""

    index: int
    factors: dict[str, Any]
    joystick_q15: np.ndarray
    firmware_in: np.ndarray          # per tick: the sample arriving, or hil.firmware.NO_SAMPLE
    samples_lost: int
    rope_adc: int
    crane: Any
    full_speed_mps: float


def run_inputs(spec: CampaignSpec, design: DesignImages, crane, index: int) -> RunInputs:
    """Draw run ``index``'s factors and build its operator samples, radio and crane."""
    from hil import envelope as he
    from hil.firmware import NO_SAMPLE

    f = draw_factors(spec, index)
    _, radio_rng = _rngs(spec.seed, index)
    n = spec.n_ticks
    full = float(crane.full_speed_mps)
    joy = joystick_q15(f["profile"], f["profile_params"], n, full)
    lost = _lost_samples(radio_rng, n, float(f["loss"]), float(f["burst_frames"]))
    lat = int(f["latency_ticks"])
    fin = np.full(n, NO_SAMPLE, dtype=np.int64)
    sent = np.arange(n - lat) if lat < n else np.arange(0)
    ok = sent[~lost[sent]]
    fin[ok + lat] = joy[ok]
    cal = design.rope_calibration
    adc = 0
    if design.rope_source == "ADC":
        mm = f["length_m"] * 1000.0
        span = cal["rope_20ma_mm"] - cal["rope_4ma_mm"]
        adc = int(round(cal["rope_adc_4ma_lsb"] + (cal["rope_adc_20ma_lsb"] - cal["rope_adc_4ma_lsb"])
                        * (mm - cal["rope_4ma_mm"]) / span))
    real = he.real_crane(crane, he.Move(length_m=float(f["length_m"]), load=f["load"],
                                        mode_scale=float(f["mode_scale"])))
    return RunInputs(index=index, factors=f, joystick_q15=joy, firmware_in=fin, samples_lost=int(lost[sent].sum()),
                     rope_adc=adc, crane=real, full_speed_mps=full)


def _device(design: DesignImages, reference: bool, adc: int):
    from hil.firmware import Firmware

    lib = firmware_library(design.ring_ticks)
    fw = Firmware(flash=bytearray(design.reference_flash if reference else design.flash),
                  slot_size=512 if reference else design.slot_size, lib=lib)
    if design.rope_source == "ADC" and not reference:
        fw.set_rope_adc(adc)
        fw.reboot()
    return fw


def _row(spec: CampaignSpec, ri: RunInputs, shaped: dict, ref: dict, counters: Mapping[str, int]) -> dict[str, Any]:
    """The row of one run from its firmware's and crane's per-tick arrays."""
    from hil.metrics import relative_to, run_metrics

    t = np.arange(1, spec.n_ticks + 1) * TICK_S
    m_ref = run_metrics(t, ri.joystick_q15, ref["cmd"], ref["x"], ref["th"], input_q15=ref["inp"])
    m = relative_to(run_metrics(t, ri.joystick_q15, shaped["cmd"], shaped["x"], shaped["th"],
                                input_q15=shaped["inp"]), m_ref)
    f = ri.factors
    row: dict[str, Any] = {"run": ri.index}
    for k in FACTORS:
        row[k] = f[k]
    row["profile_params"] = json.dumps(f["profile_params"], sort_keys=True)
    row.update({"residual_link1_deg": m.residual_deg[0], "residual_link2_deg": m.residual_deg[1],
                "residual_link1_pct": m.residual_pct[0], "residual_link2_pct": m.residual_pct[1],
                "residual_pct": max(m.residual_pct) if not any(map(math.isnan, m.residual_pct)) else math.nan,
                "peak_link1_deg": m.peak_deg[0], "peak_link2_deg": m.peak_deg[1],
                "unshaped_residual_link1_deg": m_ref.residual_deg[0],
                "unshaped_residual_link2_deg": m_ref.residual_deg[1],
                "travel_m": m.travel_m, "unshaped_travel_m": m_ref.travel_m,
                "delay_start_s": m.delay_start_s, "delay_end_s": m.delay_end_s,
                "samples_lost": ri.samples_lost, "rope_adc_lsb": ri.rope_adc})
    for k, v in counters.items():
        row[f"fw_{k}"] = int(v)
    return row


def run_one(spec: CampaignSpec, design: DesignImages, index: int) -> dict[str, Any]:
    """Run ``index`` alone, one tick at a time: ``Firmware.joystick``/``tick`` per tick and
    ``plant.batch.MinimalCrane.step`` per tick (the single-run path).

    Returns
    -------
    dict
        The run's row (the columns of :func:`run_chunk`'s rows).
    """
    from hil.firmware import NO_SAMPLE
    from plant.batch import MinimalCrane

    ri = run_inputs(spec, design, spec.crane(), index)
    n = spec.n_ticks
    res = {}
    counters: Mapping[str, int] = {}
    for ref in (False, True):
        fw = _device(design, ref, ri.rope_adc)
        cmd = np.zeros(n, dtype=np.int16)
        inp = np.zeros(n, dtype=np.int16)
        for k in range(n):
            if ri.firmware_in[k] != NO_SAMPLE:
                fw.joystick(int(ri.firmware_in[k]))
            cmd[k] = fw.tick()
            inp[k] = fw.input
        plant = MinimalCrane(ri.crane, step_s=spec.plant_step_s)
        x = np.zeros(n)
        th = np.zeros((n, 2))
        scale = ri.full_speed_mps / 32767.0
        for k in range(n):
            plant.step(float(cmd[k]) * scale, TICK_S)
            x[k] = plant.x_m
            th[k] = plant.theta_deg
        res[ref] = {"cmd": cmd, "inp": inp, "x": x, "th": th}
        if not ref:
            counters = fw.counters
    return _row(spec, ri, res[False], res[True], counters)


def run_chunk(spec: CampaignSpec, design: DesignImages, indices: Sequence[int],
              timings: dict[str, float] | None = None) -> list[dict[str, Any]]:
    """The rows of runs ``indices``, batched: each run's firmware in one C call
    (``Firmware.tick_many``, ``fw_native_run``) and every crane of the chunk (the design's and the
    reference's) in one compiled call (``plant.batch.drive_many``).

    Parameters
    ----------
    spec : CampaignSpec
    design : DesignImages
        :func:`prepare_design`'s.
    indices : sequence of int
        Run indices (any order; the rows come in the same order).
    timings : dict, optional
        Adds the seconds spent in each phase (``inputs``, ``firmware``, ``plant``, ``rows``).

    Returns
    -------
    list of dict
        One row per run: the factors, ``residual_link{1,2}_deg`` and ``_pct`` (of the unshaped
        reference through the same gate), ``residual_pct`` (the larger), ``peak_link{1,2}_deg``,
        ``travel_m``, ``delay_start_s``/``delay_end_s`` (s), ``samples_lost`` and the firmware's
        counters ``fw_*``.
    """
    import time

    from plant.batch import crane_parameters, drive_many

    clock = [time.perf_counter()]

    def lap(phase: str) -> None:
        now = time.perf_counter()
        if timings is not None:
            timings[phase] = timings.get(phase, 0.0) + now - clock[0]
        clock[0] = now

    crane = spec.crane()
    runs = [run_inputs(spec, design, crane, int(i)) for i in indices]
    lap("inputs")
    fw_out = []
    for ri in runs:
        pair = {}
        for ref in (False, True):
            fw = _device(design, ref, ri.rope_adc)
            cmd, _, inp = fw.tick_many(ri.firmware_in, with_states=True)
            pair[ref] = {"cmd": cmd, "inp": inp}
            if not ref:
                pair["counters"] = fw.counters
        fw_out.append(pair)
    lap("firmware")
    cranes = [ri.crane for ri in runs for _ in (0, 1)]
    params = crane_parameters(cranes)
    vcmd = np.empty((len(cranes), spec.n_ticks))
    for j, (ri, pair) in enumerate(zip(runs, fw_out)):
        scale = ri.full_speed_mps / 32767.0
        vcmd[2 * j] = pair[False]["cmd"].astype(float) * scale
        vcmd[2 * j + 1] = pair[True]["cmd"].astype(float) * scale
    x, th = drive_many(params, vcmd, TICK_S, spec.plant_step_s)
    lap("plant")
    rows = []
    for j, (ri, pair) in enumerate(zip(runs, fw_out)):
        shaped = {**pair[False], "x": x[2 * j], "th": th[2 * j]}
        ref = {**pair[True], "x": x[2 * j + 1], "th": th[2 * j + 1]}
        rows.append(_row(spec, ri, shaped, ref, pair["counters"]))
    lap("rows")
    return rows


def chunks(spec: CampaignSpec) -> list[range]:
    """The runs of each chunk, in order (the last one may be shorter).

    >>> [len(c) for c in chunks(spec_from_dict({"name": "d", "crane": "bay", "runs": 250, "chunk_runs": 100,
    ...                                         "table": {"delays_ticks": [0], "gains_q15": [32768]}}))]
    [100, 100, 50]
    """
    c = spec.chunk_runs
    return [range(a, min(spec.runs, a + c)) for a in range(0, spec.runs, c)]


# ---- the campaign on Dask, its files -----------------------------------------------------------

def _chunk_path(out_dir: Path, k: int) -> Path:
    return out_dir / "chunks" / f"chunk-{k:06d}.parquet"


def _write_chunk(out_dir: Path, k: int, rows: list[dict[str, Any]]) -> None:
    """One chunk's rows as Parquet, written to a temporary name and renamed (a chunk on disk
    is whole)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = _chunk_path(out_dir, k)
    tmp = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    os.replace(tmp, path)


def check_output(spec: CampaignSpec, out_dir: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The folder's ``campaign.json`` (None if there is none); ValueError if it holds another
    campaign (another spec: its rows would not be this spec's)."""
    out = Path(out_dir)
    meta_path = out / "campaign.json"
    if not meta_path.is_file():
        return None
    try:
        old = json.loads(meta_path.read_text())
    except (ValueError, UnicodeDecodeError):
        raise ValueError(f"campaign output {out}: campaign.json is not JSON") from None
    if old.get("digest") != spec.digest():
        raise ValueError(f"campaign output {out} holds another campaign ({old.get('name')}, spec "
                         f"{old.get('digest')}, this one {spec.digest()}): use another --output")
    return old


def _open_output(spec: CampaignSpec, out_dir: Path) -> dict[str, Any]:
    """Create the output folder or check it holds this campaign (ValueError if another)."""
    meta_path = out_dir / "campaign.json"
    meta = {"name": spec.name, "digest": spec.digest(), "runs": spec.runs, "chunk_runs": spec.chunk_runs,
            "seed": spec.seed, "spec": spec.spec_path}
    old = check_output(spec, out_dir)
    if old is not None:
        return old
    (out_dir / "chunks").mkdir(parents=True, exist_ok=True)
    meta_path.write_text(json.dumps(meta, indent=1) + "\n")
    return meta


def design_image(spec: CampaignSpec, out_dir: Path, *, log=print) -> bytes:
    """The design's image: the spec's table, else the family stored in ``out_dir`` (designed
    and stored there the first time)."""
    if spec.table is not None:
        return spec.table
    stored = out_dir / "design.bin"
    if stored.is_file():
        return stored.read_bytes()
    log(f"designing the scheduled family for {Path(spec.crane_path).name} (minutes; stored in {stored})")
    img = design_family(spec.crane())
    tmp = stored.with_suffix(".tmp")
    tmp.write_bytes(img)
    os.replace(tmp, stored)
    return img


def run_campaign(spec: CampaignSpec, out_dir: str | os.PathLike[str], *, scheduler: str | None = None,
                 workers: int | None = None, log=print, show_progress: bool = True) -> dict[str, Any]:
    """Run every chunk not yet on disk on Dask and write each as Parquet in ``out_dir/chunks``.

    Parameters
    ----------
    spec : CampaignSpec
    out_dir : path-like
        The campaign's folder: ``campaign.json``, ``design.bin`` (a family), ``chunks/``.
    scheduler : str, optional
        An existing Dask scheduler (``tcp://HOST:8786``); default a ``LocalCluster`` of
        ``workers`` processes (default: this machine's cores), one thread each.
    log : callable
        Where one-line messages go.

    Returns
    -------
    dict
        ``chunks`` (total), ``skipped`` (already on disk), ``ran``, ``runs_ran``, ``wall_s``.

    Raises
    ------
    CampaignInterrupted
        On Ctrl-C: the chunks finished so far are on disk; the same call resumes.
    """
    import time

    from crane_shaper.progress import progress

    out = Path(out_dir)
    _open_output(spec, out)
    design = prepare_design(spec, design_image(spec, out, log=log))
    parts = chunks(spec)
    todo = [k for k in range(len(parts)) if not _chunk_path(out, k).is_file()]
    stats = {"chunks": len(parts), "skipped": len(parts) - len(todo), "ran": 0, "runs_ran": 0, "wall_s": 0.0}
    if not todo:
        return stats
    from dask.distributed import Client, LocalCluster, as_completed

    t0 = time.perf_counter()
    cluster = client = None
    futures: list = []
    done_runs = sum(len(parts[k]) for k in set(range(len(parts))) - set(todo))
    try:
        if scheduler is None:
            import logging

            import signal

            n = workers or os.cpu_count() or 1
            # The worker processes start with SIGINT ignored (inherited), so a terminal's Ctrl-C,
            # which reaches the whole process group, stops only this process, which then closes
            # the cluster: one line, not a traceback from every worker.
            import threading

            main_thread = threading.current_thread() is threading.main_thread()
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
            try:
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
            finally:
                if main_thread:
                    signal.signal(signal.SIGINT, previous)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError) as exc:
                raise OSError(f"--scheduler {scheduler}: no Dask scheduler answers ({exc})") from None
        sd = client.scatter((spec, design), broadcast=True)
        futures = [client.submit(_worker_chunk, sd, k, list(parts[k]), pure=False) for k in todo]
        with progress(total=spec.runs, desc=f"campaign {spec.name}", unit="run") as bar:
            bar.update(done_runs)
            for fut in as_completed(futures):
                try:
                    k, rows = fut.result()
                except (KeyboardInterrupt, CampaignInterrupted):
                    raise
                except Exception as exc:     # a worker's (or the scheduler's) failure, one line
                    first = (str(exc).strip().splitlines() or [""])[0]
                    raise CampaignWorkerError(f"a campaign task failed: {type(exc).__name__}: {first} (the "
                                              f"scheduler and every worker need this package and the "
                                              f"firmware library: docs/hil.md, \"Campaigns\")") from exc
                _write_chunk(out, k, rows)
                stats["ran"] += 1
                stats["runs_ran"] += len(rows)
                bar.update(len(rows))
    except KeyboardInterrupt:
        for f in futures:
            f.cancel()
        on_disk = sum(1 for k in range(len(parts)) if _chunk_path(out, k).is_file())
        raise CampaignInterrupted(out, on_disk, len(parts)) from None
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    stats["wall_s"] = time.perf_counter() - t0
    return stats


def _worker_chunk(spec_design: tuple[CampaignSpec, DesignImages], k: int, indices: list[int]) -> tuple[int, list]:
    """A Dask task: chunk ``k``'s rows (runs on a worker)."""
    spec, design = spec_design
    return k, run_chunk(spec, design, indices)


def read_rows(out_dir: str | os.PathLike[str]):
    """Every row on disk (pandas DataFrame sorted by run)."""
    import pyarrow.parquet as pq

    files = sorted((Path(out_dir) / "chunks").glob("chunk-*.parquet"))
    if not files:
        raise ValueError(f"campaign output {out_dir}: no chunks (run the campaign first)")
    import pyarrow as pa

    df = pa.concat_tables([pq.read_table(f) for f in files]).to_pandas()
    return df.sort_values("run").reset_index(drop=True)


@dataclass
class Report:
    """The campaign's figures (all computed from the rows)."""

    runs: int
    runs_expected: int
    no_motion: int
    within_pct: float
    fraction_within: float
    fraction_within_link: tuple[float, float]
    percentiles_pct: dict[str, float]
    worst: list[dict[str, Any]]
    text: str = ""
    figure: str | None = None


def report(spec: CampaignSpec, out_dir: str | os.PathLike[str], *, spec_arg: str | None = None,
           figure: bool = True) -> Report:
    """Read the rows back and report: the share of runs within ``within_pct`` of the unshaped
    reference (of the runs with motion: a run whose gate accepted nothing has no residual %),
    the residual's percentiles, the worst runs with the command replaying each, and (``figure``)
    histograms and cumulative distributions of each link's residual (``campaign.png``).

    The text goes to ``out_dir/report.txt`` too."""
    out = Path(out_dir)
    check_output(spec, out)
    df = read_rows(out)
    lim = spec.within_pct
    moved = df[np.isfinite(df["residual_pct"])]
    n = len(moved)
    frac = float((moved["residual_pct"] <= lim).mean()) if n else math.nan
    frac_l = tuple(float((moved[f"residual_link{i}_pct"] <= lim).mean()) if n else math.nan for i in (1, 2))
    pcts = {f"p{q}": float(np.percentile(moved["residual_pct"], q)) if n else math.nan for q in (50, 90, 99)}
    pcts["max"] = float(moved["residual_pct"].max()) if n else math.nan
    cmd = f"python -m hil campaign {spec_arg or spec.spec_path or 'SPEC.toml'}"
    if spec_arg is not None and out != Path("campaign-out") / spec.name:
        cmd += f" --output {out}"
    worst = []
    for _, r in moved.sort_values("residual_pct", ascending=False).head(WORST_LISTED).iterrows():
        worst.append({"run": int(r["run"]), "residual_pct": float(r["residual_pct"]),
                      "factors": {k: (r[k].item() if hasattr(r[k], "item") else r[k]) for k in FACTORS},
                      "replay": f"{cmd} --replay {int(r['run'])}"})
    lines = [f"campaign {spec.name}: {len(df)} of {spec.runs} runs on disk ({out})",
             f"runs with motion: {n} (no accepted motion, no residual %: {len(df) - n})",
             f"within {lim:g} % of unshaped (larger link): {100 * frac:.2f} % of runs "
             f"(link 1 {100 * frac_l[0]:.2f} %, link 2 {100 * frac_l[1]:.2f} %)",
             "residual, % of unshaped: " + ", ".join(f"{k} {v:.2f}" for k, v in pcts.items()),
             f"worst {len(worst)} runs:"]
    for w in worst:
        f = w["factors"]
        lines.append(f"  run {w['run']:>7}: {w['residual_pct']:8.2f} %  L={f['length_m']:.2f} m {f['load']}, "
                     f"modes x{f['mode_scale']:.3f}, {f['profile']}, loss {100 * f['loss']:.1f} % "
                     f"(bursts {f['burst_frames']:.1f}), latency {f['latency_ticks']} ticks")
        lines.append(f"           {w['replay']}")
    fig_path = None
    if figure and n:
        fig_path = str(out / "campaign.png")
        _figure(moved, lim, fig_path, spec.name)
        lines.append(f"figure: {fig_path}")
    text = "\n".join(lines)
    (out / "report.txt").write_text(text + "\n")
    return Report(runs=len(df), runs_expected=spec.runs, no_motion=len(df) - n, within_pct=lim,
                  fraction_within=frac, fraction_within_link=frac_l, percentiles_pct=pcts, worst=worst,
                  text=text, figure=fig_path)


def _figure(df, lim: float, path: str, name: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for i, color in ((1, "C0"), (2, "C1")):
        v = np.sort(df[f"residual_link{i}_pct"].to_numpy())
        axes[0].hist(v, bins=60, alpha=0.6, color=color, label=f"link {i}")
        axes[1].step(v, np.arange(1, v.size + 1) / v.size, where="post", color=color, label=f"link {i}")
    for ax in axes:
        ax.axvline(lim, color="k", ls="--", lw=1, label=f"{lim:g} %")
        ax.set_xlabel("residual swing, % of unshaped")
        ax.legend()
    axes[0].set_ylabel("runs")
    axes[1].set_ylabel("fraction of runs")
    axes[0].set_title(f"{name}: residual swing ({len(df)} runs)")
    axes[1].set_title("cumulative distribution")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
