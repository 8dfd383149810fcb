"""Output files of the command lines: one way to check and write them, one error.

Every command that writes a file or a folder (``-o/--output``, ``--plot``) goes through
these helpers, so a path that cannot be written (a missing folder, a directory where a
file is wanted, a full disk such as ``/dev/full``, no permission) is always the same one
line naming the flag, the path and the reason, never a traceback:

* :func:`check_output_file` / :func:`check_output_dir` before the work (a long design or
  simulation does not run only to fail at its last step),
* :func:`writing` around the write itself, turning any :class:`OSError` into
  :class:`OutputError`.

:class:`OutputError` is a :class:`ValueError` (a bad output path is bad input): each CLI
catches it once in its ``main`` and exits with its documented code (``docs/cli.md``).

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> with writing(d / "x.txt") as p:
...     _ = p.write_text("hi")
>>> check_output_file(d / "no" / "x.txt")
Traceback (most recent call last):
...
crane_shaper.outputs.OutputError: --output: cannot write .../no/x.txt: no such directory ...
"""
from __future__ import annotations

import errno
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["OutputError", "check_output_file", "check_output_dir", "writing"]


class OutputError(ValueError):
    """An output path cannot be written; the message names the flag, the path and why."""


def _fail(flag: str, path: Path, why: str) -> OutputError:
    return OutputError(f"{flag}: cannot write {path}: {why}")


def check_output_file(path: str | os.PathLike[str], flag: str = "--output") -> Path:
    """Check, before the work, that ``path`` can be written as a file.

    Parameters
    ----------
    path : str or PathLike
        The file a command is about to write.
    flag : str
        The option that named it, for the message.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        The path is a directory, or its folder does not exist, is not a folder or is not
        writable (a device file such as ``/dev/null`` passes; its write is checked by
        :func:`writing`).

    Examples
    --------
    >>> check_output_file("/")
    Traceback (most recent call last):
    ...
    crane_shaper.outputs.OutputError: --output: cannot write /: it is a directory
    """
    p = Path(path)
    if str(path) == "":
        raise OutputError(f"{flag}: an empty path")
    if p.is_dir():
        raise _fail(flag, p, "it is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise _fail(flag, p, f"no such directory {parent}")
    if not parent.is_dir():
        raise _fail(flag, p, f"{parent} is not a directory")
    if p.exists():
        if not os.access(p, os.W_OK):
            raise _fail(flag, p, "permission denied")
    elif not os.access(parent, os.W_OK | os.X_OK):
        raise _fail(flag, p, f"permission denied in {parent}")
    return p


def check_output_dir(path: str | os.PathLike[str], flag: str = "--output") -> Path:
    """Make the output folder ``path`` (and its parents) if needed, and check it is writable.

    Parameters
    ----------
    path : str or PathLike
        The folder a command writes its files into.
    flag : str
        The option that named it, for the message.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        It is a file, cannot be made, or is not writable.

    Examples
    --------
    >>> check_output_dir("/dev/null")
    Traceback (most recent call last):
    ...
    crane_shaper.outputs.OutputError: --output: cannot write /dev/null: it is not a directory
    """
    p = Path(path)
    if str(path) == "":
        raise OutputError(f"{flag}: an empty path")
    if p.exists() and not p.is_dir():
        raise _fail(flag, p, "it is not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _fail(flag, p, _reason(exc)) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise _fail(flag, p, "permission denied")
    return p


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENOENT:
        return "no such directory" + (f" {Path(exc.filename).parent}" if exc.filename else "")
    return exc.strerror or str(exc)


@contextmanager
def writing(path: str | os.PathLike[str], flag: str = "--output") -> Iterator[Path]:
    """Context of writing ``path``: any :class:`OSError` inside becomes :class:`OutputError`.

    Parameters
    ----------
    path : str or PathLike
        The file (or folder) being written.
    flag : str
        The option that named it, for the message.

    Yields
    ------
    pathlib.Path
        ``path`` as a Path.

    Raises
    ------
    OutputError
        The write failed (no such folder, a directory, disk full, permission...).

    Examples
    --------
    >>> with writing("/dev/full") as p:
    ...     with open(p, "w") as fh:
    ...         _ = fh.write("x")
    Traceback (most recent call last):
    ...
    crane_shaper.outputs.OutputError: --output: cannot write /dev/full: No space left on device
    """
    p = Path(path)
    try:
        yield p
    except OutputError:
        raise
    except IsADirectoryError:
        raise _fail(flag, p, "it is a directory") from None
    except OSError as exc:
        raise _fail(flag, p, _reason(exc)) from None
