"""What every part of crane-shaper shares outside its own subject: the version, where the
firmware sources, build trees and caches live (:mod:`crane_shaper.paths`), building the
firmware with CMake (:mod:`crane_shaper.build`), and the ``--version`` option of every
command line.

Example::

    >>> import argparse
    >>> from crane_shaper import add_version_argument, version_text
    >>> p = add_version_argument(argparse.ArgumentParser(prog="crane-plant"))
    >>> version_text("crane-plant").startswith("crane-plant (crane-shaper) ")
    True
"""
from __future__ import annotations

import argparse
import re
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["__version__", "version_text", "add_version_argument"]

DIST_NAME = "crane-shaper"


def _version() -> str:
    """The installed distribution's version; in a checkout that is not installed, pyproject's."""
    try:
        return metadata.version(DIST_NAME)
    except metadata.PackageNotFoundError:
        pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
        if pyproject.is_file():
            m = re.search(r'^version\s*=\s*"([^"]+)"', pyproject.read_text(encoding="utf-8"), re.M)
            if m:
                return m.group(1)
        return "unknown"


__version__: str = _version()


def version_text(prog: str) -> str:
    """The line ``--version`` prints: ``PROG (crane-shaper) VERSION``.

    Parameters
    ----------
    prog : str
        The command's name as the user typed it (``crane-hil``, ``python -m hil``).

    Returns
    -------
    str
        One line, no newline.

    Example: ``version_text("crane-hil")`` -> ``'crane-hil (crane-shaper) 0.1.0'``.
    """
    return f"{prog} ({DIST_NAME}) {__version__}"


def add_version_argument(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Give ``parser`` the shared ``--version`` option (prints :func:`version_text`, exits 0).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's top-level parser; its ``prog`` names the command in the output.

    Returns
    -------
    argparse.ArgumentParser
        The same parser, for chaining.

    When the program runs as one of the package's console scripts (``crane-hil``, ...), the
    parser's ``prog`` becomes that name, so usage lines and ``--version`` say what the user typed
    (call this before ``add_subparsers``, whose usage lines copy ``prog``).

    Example: ``add_version_argument(argparse.ArgumentParser(prog="crane-plant"))``.
    """
    script = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    if script.startswith("crane-"):
        parser.prog = script
    parser.add_argument("--version", action="version", version=version_text(parser.prog),
                        help="print the program's name and crane-shaper's version, then exit")
    return parser
