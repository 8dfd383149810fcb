"""The one vocabulary of every command line: one flag name and one unit per concept, and
one JSON key set per reported object.

Every CLI declares a shared flag through :func:`add_flag`, so the name, unit and help of a
concept are written here once; old spellings stay as hidden deprecated aliases that warn
once on stderr (``warning: --out is deprecated, use --output``) and still work.
``tests/docs/test_cli_vocabulary.py`` walks every CLI's ``--help`` and each ``--json``
output against :data:`CONCEPTS` and :data:`JSON_SCHEMAS`; ``docs/cli.md`` ("Vocabulary")
documents the same table.

Example::

    >>> import argparse
    >>> p = argparse.ArgumentParser()
    >>> _ = add_flag(p, "tick_us")
    >>> p.parse_args(["--tick-us", "5000"]).tick_us
    5000
    >>> p.parse_args(["--sample-time", "0.005"]).tick_us  # doctest: +SKIP
    5000
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

__all__ = ["Concept", "CONCEPTS", "JSON_SCHEMAS", "DEFAULT_INSENSITIVITY", "add_flag",
           "seconds_to_tick_us", "warn_deprecated", "check_keys"]

#: The project's one insensitivity default (band [(1 - I/2) f, (1 + I/2) f] around a mode):
#: ``shapers design``, ``host.design_and_flash --modes`` and the main job use it.
DEFAULT_INSENSITIVITY = 0.4


def seconds_to_tick_us(text: str) -> int:
    """A tick given in seconds (a deprecated ``--sample-time``) as a whole number of µs.

    Parameters
    ----------
    text : str
        The value in seconds, e.g. ``"0.005"``.

    Returns
    -------
    int
        The tick in µs (``0.005`` -> ``5000``).

    Raises
    ------
    ValueError
        Not a number, not positive, or not a whole number of µs (``0.0050005``).

    Examples
    --------
    >>> seconds_to_tick_us("0.005")
    5000
    """
    s = float(text)
    if not math.isfinite(s) or s <= 0:
        raise ValueError(f"must be > 0 s, got {text}")
    us = s * 1e6
    whole = round(us)
    if abs(us - whole) > 1e-6 * max(1.0, abs(us)) or whole < 1:
        raise ValueError(f"{text} s is not a whole number of microseconds")
    return int(whole)


@dataclass(frozen=True)
class Concept:
    """One shared concept of the command lines.

    Attributes
    ----------
    key : str
        Its name here (``add_flag(parser, key)``) and the ``dest`` of its flag.
    flags : tuple of str
        The option strings, canonical long form last (``("-o", "--output")``).
    unit : str
        The unit of its value (``"deg"``, ``"us"``, ``"fraction"``; ``"-"`` for none).
    meaning : str
        What it is, for help and docs.
    json_key : str or None
        The key its value has in a ``--json`` object, when reported.
    aliases : tuple of str
        Deprecated spellings: hidden from help, warn once, still work.
    alias_type : callable or None
        How an alias's value converts to the canonical unit (None: the canonical type).
    forbidden : tuple of str
        Other spellings no CLI may offer as a live (non-deprecated) flag.
    help_must : tuple of str
        Words the help of the flag must contain, wherever it appears.
    kwargs : mapping
        ``add_argument`` keywords every use of the flag shares (its ``type``).
    """

    key: str
    flags: tuple[str, ...]
    unit: str
    meaning: str
    json_key: str | None = None
    aliases: tuple[str, ...] = ()
    alias_type: Callable[[str], Any] | None = None
    forbidden: tuple[str, ...] = ()
    help_must: tuple[str, ...] = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    @property
    def flag(self) -> str:
        """The canonical long option (``--output``)."""
        return self.flags[-1]


#: Every shared concept, by key. The order is the order of ``docs/cli.md``'s table.
CONCEPTS: dict[str, Concept] = {c.key: c for c in (
    Concept("output", ("-o", "--output"), "path", "the file or folder a command writes",
       aliases=("--out",), forbidden=("--out", "--output-dir", "--outdir")),
    Concept("json", ("--json",), "-", "print one JSON object on stdout (the report) instead of text"),
    Concept("max_amplitude_deg", ("--max-amplitude-deg",), "deg",
       "the largest swing angle the amplitude bands cover", json_key="max_amplitude_deg",
       aliases=("--max-amplitude",), forbidden=("--max-amplitude", "--amplitude"),
       kwargs={"type": float}, help_must=("deg",)),
    Concept("tick_us", ("--tick-us",), "us", "the device tick (wire.json tick_us), whole microseconds",
       json_key="tick_us", aliases=("--sample-time",), alias_type=seconds_to_tick_us,
       forbidden=("--sample-time", "--tick", "--tick-s", "--dt-s"), kwargs={"type": int},
       help_must=("us",)),
    Concept("quantize_tick_us", ("--quantize-tick-us",), "us",
       "the device tick a quantized table is made for, whole microseconds", json_key="tick_us",
       aliases=("--quantize-sample-time",), alias_type=seconds_to_tick_us,
       forbidden=("--quantize-sample-time",), kwargs={"type": int}, help_must=("us",)),
    Concept("qualify_ms", ("--qualify-ms",), "ms",
       "activations shorter than this are spurious (scenario key qualify_ms)",
       json_key="qualify_ms", forbidden=("--qualify-s", "--qualify"), kwargs={"type": float},
       help_must=("ms",)),
    Concept("full_speed_mps", ("--full-speed-mps",), "m/s", "trolley speed at full joystick",
       json_key="full_speed_mps", aliases=("--full-speed",), forbidden=("--full-speed",),
       kwargs={"type": float}, help_must=("m/s",)),
    Concept("n_modes", ("--n-modes",), "-", "how many modes to identify (a count)",
       json_key="n_modes", forbidden=("--mode-count", "--nmodes"), kwargs={"type": int}),
    Concept("modes", ("--modes",), "Hz", "mode frequencies, comma separated (a list of Hz, never a count)",
       json_key="frequencies_hz", help_must=("Hz",)),
    Concept("vtol", ("--vtol",), "fraction", "tolerable residual vibration, a fraction (0.05 = 5 %)",
       json_key="vtol", kwargs={"type": float}, help_must=("fraction", "0.05 = 5 %")),
    Concept("insensitivity", ("--insensitivity",), "-",
       "I: the band [(1 - I/2) f, (1 + I/2) f] around each mode",
       json_key="insensitivity", forbidden=("--ins", "--i"), help_must=("default",)),
)}

#: The key set of each object a ``--json`` output reports (``required``: every such object
#: has these keys; ``forbidden``: old spellings of them that no output may use).
JSON_SCHEMAS: dict[str, dict[str, tuple[str, ...]]] = {
    "modes": {"required": ("frequencies_hz", "damping_ratios", "mode_ratios"),
              "forbidden": ("freq_hz", "damping_ratio", "frequencies", "modes_hz")},
    "band": {"required": ("low_hz", "high_hz", "damping"),
             "forbidden": ("bands_hz",)},
    "shaper": {"required": ("amplitudes", "times_s", "bands", "worst_v"),
               "forbidden": ("times", "delays_s")},
    "table": {"required": ("delays_ticks", "gains_q", "q_bits", "tick_us"),
              "forbidden": ("sample_time_s", "delays", "gains")},
    # one run of the crane (hil run, hil suite, the main job's summary): per-link lists
    # [link 1, link 2], deg and m
    "run": {"required": ("travel_m", "peak_deg", "residual_deg"),
            "forbidden": ("links", "residual", "peak")},
}

#: Keys no JSON output may have anywhere (old spellings of the modes', bands' and run
#: parameters' keys; a table's ``sample_time_s`` is checked in table objects only, a grid
#: shaper's own ``sample_time_s`` being part of ``Shaper.to_dict``).
FORBIDDEN_JSON_KEYS: frozenset[str] = frozenset(
    JSON_SCHEMAS["modes"]["forbidden"] + JSON_SCHEMAS["band"]["forbidden"]
    + ("qualify_s", "full_speed", "gains_q15", "worst_v_quantized"))


def warn_deprecated(old: str, new: str) -> None:
    """Print the one deprecation line on stderr: ``warning: OLD is deprecated, use NEW``."""
    print(f"warning: {old} is deprecated, use {new}", file=sys.stderr)


class _DeprecatedAlias(argparse.Action):
    """A hidden option string that stores into the canonical flag's ``dest`` and warns."""

    def __init__(self, option_strings: Sequence[str], dest: str, canonical: str = "",
                 convert: Callable[[str], Any] | None = None, **kwargs: Any) -> None:
        self.canonical = canonical
        self.convert = convert
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        warn_deprecated(option_string or self.option_strings[0], self.canonical)
        if self.convert is not None:
            try:
                values = self.convert(values)
            except (TypeError, ValueError) as exc:
                raise argparse.ArgumentError(self, str(exc)) from None
        setattr(namespace, self.dest, values)


def add_flag(parser: Any, key: str, *, aliases: Sequence[str] | None = None,
             **kwargs: Any) -> argparse.Action:
    """Add the shared flag ``key`` of :data:`CONCEPTS` to ``parser`` (a parser or group).

    Parameters
    ----------
    parser : argparse.ArgumentParser or argument group
        Where to add it.
    key : str
        The concept (``"output"``, ``"tick_us"``, ...).
    aliases : sequence of str, optional
        The deprecated spellings to accept here (default: the concept's own).
    **kwargs
        ``add_argument`` keywords (``help``, ``default``, ``required``, ``type`` ...); the
        concept's own ``type`` is the default.

    Returns
    -------
    argparse.Action
        The canonical flag's action.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> _ = add_flag(p, "output", help="report folder")
    >>> p.parse_args(["-o", "x"]).output
    'x'
    """
    c = CONCEPTS[key]
    kw: dict[str, Any] = dict(c.kwargs)
    kw.update(kwargs)
    kw.setdefault("help", f"{c.meaning} ({c.unit})" if c.unit not in ("-", "path") else c.meaning)
    if key == "json":
        kw.setdefault("action", "store_true")
        kw.pop("type", None)
    dest = kw.pop("dest", key)
    action = parser.add_argument(*c.flags, dest=dest, **kw)
    alias_list = c.aliases if aliases is None else tuple(aliases)
    if alias_list:
        convert = c.alias_type if c.alias_type is not None else kw.get("type")
        nargs = kw.get("nargs")
        extra: dict[str, Any] = {"nargs": nargs} if nargs is not None else {}
        if kw.get("action") == "append":
            raise ValueError("append flags have no alias support")
        parser.add_argument(*alias_list, dest=dest, action=_DeprecatedAlias, canonical=c.flag,
                            convert=convert, help=argparse.SUPPRESS, default=argparse.SUPPRESS,
                            **extra)
    return action


def check_keys(obj: Mapping[str, Any], schema: str) -> list[str]:
    """What is wrong with ``obj`` as an object of :data:`JSON_SCHEMAS` ``[schema]``.

    Parameters
    ----------
    obj : mapping
        A decoded JSON object.
    schema : str
        ``"modes"``, ``"band"``, ``"shaper"``, ``"table"`` or ``"run"``.

    Returns
    -------
    list of str
        One message per missing required or present forbidden key; empty when it conforms.

    Examples
    --------
    >>> check_keys({"low_hz": 1.0, "high_hz": 2.0, "damping": 0.0}, "band")
    []
    """
    s = JSON_SCHEMAS[schema]
    problems = [f"{schema}: missing key {k!r}" for k in s["required"] if k not in obj]
    problems += [f"{schema}: old key {k!r}" for k in s["forbidden"] if k in obj]
    return problems
