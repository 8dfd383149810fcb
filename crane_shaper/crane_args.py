"""The crane flags every command line shares: ``--crane FILE`` or ``--preset NAME``.

One helper so that ``plant``, ``shapers design``, ``host.design_and_flash``, ``hil run`` and
the main job (``hil.e2e_run``) take a crane the same way, load it the same way and report a
bad one with the same one-line error (a ``ValueError`` the command turns into exit 2).
``plant`` is imported only when a crane is loaded, so a command line that never needs one
(and the ``shapers`` library) does not import it.

Example::

    >>> import argparse
    >>> from crane_shaper.crane_args import add_crane_arguments, crane_from_args
    >>> p = argparse.ArgumentParser()
    >>> _ = add_crane_arguments(p)
    >>> crane, source = crane_from_args(p.parse_args(["--preset", "hydraulic"]))
    >>> crane.name, source
    ('hydraulic', "crane preset 'hydraulic'")
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["PRESET_NAMES", "add_crane_arguments", "crane_from_args", "load_crane_source"]

#: The built-in crane names: the TOML files shipped in ``plant/presets`` (``plant.PRESETS``
#: lists the same; read from the directory here so that building a parser imports no plant).
PRESET_NAMES: tuple[str, ...] = tuple(sorted(
    p.stem for p in (Path(__file__).resolve().parent.parent / "plant" / "presets").glob("*.toml")))


def add_crane_arguments(parser: argparse.ArgumentParser | Any, *, default_preset: str | None = "fmi",
                        what: str = "the crane") -> Any:
    """Add ``--crane FILE`` and ``--preset NAME`` (mutually exclusive) to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser or argument group
    default_preset : str or None
        The preset used when neither flag is given (None: no crane unless one is given).
    what : str
        What the crane is for, in the help text.

    Returns
    -------
    the mutually exclusive group holding the two flags.
    """
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--crane", metavar="FILE",
                   help=f"{what}: a crane TOML file (docs/crane-file.md)")
    dflt = f" (default {default_preset})" if default_preset else ""
    g.add_argument("--preset", metavar="NAME", choices=PRESET_NAMES,
                   help=f"{what}: a built-in crane, one of {', '.join(PRESET_NAMES)}{dflt}")
    parser.set_defaults(_crane_default_preset=default_preset)
    return g


def load_crane_source(crane_file: str | Path | None = None, preset: str | None = None, *,
                      default_preset: str | None = "fmi", allow_multibody: bool = False,
                      flag: str = "--crane") -> tuple[Any, str] | tuple[None, None]:
    """The crane a file or a preset names, and a description of which.

    Parameters
    ----------
    crane_file : str or Path, optional
        A crane TOML file (two-link format; ``[[body]]`` too with ``allow_multibody``).
    preset : str, optional
        A built-in crane name (``plant.PRESETS``).
    default_preset : str or None
        Used when neither is given; None then returns ``(None, None)``.
    allow_multibody : bool
        Accept the general ``[[body]]``/``[[joint]]`` format (a ``plant.MultibodySystem``).
    flag : str
        The flag named in error messages.

    Returns
    -------
    (plant.Crane or plant.MultibodySystem, str)
        The crane and e.g. ``"crane preset 'fmi'"`` or ``"crane file hook.toml"``.

    Raises
    ------
    ValueError
        One line: both given, an unknown preset, an unreadable or invalid file (naming the
        file and the item).
    """
    if crane_file is not None and preset is not None:
        raise ValueError(f"give either {flag} FILE or --preset NAME, not both")
    if crane_file is None and preset is None:
        if default_preset is None:
            return None, None
        preset = default_preset
    from plant.description import PRESETS, crane_from_dict
    from plant.description import preset as load_preset
    if crane_file is None:
        if preset not in PRESETS:
            raise ValueError(f"--preset: unknown crane {preset!r} (one of {', '.join(PRESETS)})")
        return load_preset(preset), f"crane preset {preset!r}"
    path = Path(crane_file)
    if not path.is_file():
        if path.suffix != ".toml" and str(crane_file) in PRESETS:
            # the old spelling `--crane fmi`: still accepted, with a warning
            print(f"warning: {flag} {crane_file} names a preset: use --preset {crane_file} "
                  f"({flag} takes a crane file)", file=sys.stderr)
            return load_preset(str(crane_file)), f"crane preset {str(crane_file)!r}"
        raise ValueError(f"{flag}: no such crane file {str(crane_file)!r}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{flag}: cannot read crane file {path}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    try:
        if "body" in data:
            if not allow_multibody:
                raise ValueError("this command needs the two-link format ([link1]/[link2]), "
                                 "not [[body]] tables")
            from plant.multibody import system_from_dict
            return system_from_dict(data), f"multibody file {path}"
        return crane_from_dict(data, name=path.stem), f"crane file {path}"
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def crane_from_args(args: argparse.Namespace, *, allow_multibody: bool = False) -> tuple[Any, str]:
    """The crane of a command line parsed with :func:`add_crane_arguments`
    (:func:`load_crane_source` with its ``--crane``/``--preset`` and default)."""
    return load_crane_source(getattr(args, "crane", None), getattr(args, "preset", None),
                             default_preset=getattr(args, "_crane_default_preset", "fmi"),
                             allow_multibody=allow_multibody)
