"""Progress bars for anything that can take more than about two seconds (tqdm, on stderr).

One rule for every command: the bar goes to stderr, never stdout (so ``--json`` output on
stdout stays one clean document), and only when stderr is a terminal (tqdm's
``disable=None``): in a pipe, a log file, CI or a test there is no bar at all.
``CRANE_SHAPER_PROGRESS=0`` turns it off on a terminal too.

Example::

    >>> from crane_shaper.progress import progress
    >>> with progress(total=3, desc="work") as bar:   # no TTY here: silent
    ...     for _ in range(3):
    ...         bar.update(1)
    >>> list(progress(range(2), desc="items"))
    [0, 1]
"""
from __future__ import annotations

import os
import sys
from typing import Any, Iterable

__all__ = ["progress"]


def progress(iterable: Iterable[Any] | None = None, *, total: float | None = None, desc: str,
             unit: str = "it") -> Any:
    """A tqdm bar on stderr, shown only on a terminal.

    Parameters
    ----------
    iterable : iterable, optional
        Items to iterate over (the bar advances per item).
    total : float, optional
        Number of steps when updated by hand (``bar.update(n)``).
    desc : str
        What is being done, e.g. ``"amplitude bands"``.
    unit : str
        The unit of a step shown after the count.

    Returns
    -------
    tqdm.tqdm
        Usable as an iterator and as a context manager.
    """
    from tqdm import tqdm

    off = True if os.environ.get("CRANE_SHAPER_PROGRESS", "1") == "0" else None
    return tqdm(iterable, total=total, desc=desc, unit=unit, file=sys.stderr, disable=off,
                leave=False, dynamic_ncols=True)
