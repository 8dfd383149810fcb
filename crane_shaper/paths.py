"""Where the firmware sources, the firmware build trees and the caches are.

Two layouts, one rule each:

* **a checkout** (the package imported from a crane-shaper repository, e.g. the editable
  install of ``scripts/setup.sh``): the sources are the repository's own (``CMakeLists.txt``,
  ``firmware/``), the build trees are its ``build-native/``, ``build-lpc1768/`` and
  ``build-mps2-an385/`` (the ones ``cmake --preset P`` makes and the tests use);
* **an installed wheel** (``pip install .``): the wheel carries a copy of those sources made
  when it was built (``crane_shaper/_src/``, with ``firmware/spec/wire.json``), and the build
  trees go into the user cache directory, one per version and content of those sources.

Files the tools write for themselves (the HIL's design cache, firmware builds of an installed
package) go under :func:`cache_dir`: ``$CRANE_SHAPER_CACHE`` if set, else the platform's user
cache directory (``platformdirs.user_cache_dir("crane-shaper")``, on Linux
``$XDG_CACHE_HOME/crane-shaper`` or ``~/.cache/crane-shaper``). Nothing is written into the
package or the source tree except the checkout's own ``build-*`` trees.

Example::

    >>> from crane_shaper import paths
    >>> paths.wire_spec_path().name
    'wire.json'
    >>> paths.build_dir("native").name
    'build-native'
"""
from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

__all__ = ["PACKAGED_SOURCES", "repo_root", "source_root", "wire_spec_path", "cache_dir",
           "build_dir"]

_PKG_DIR = Path(__file__).resolve().parent
#: Where a wheel keeps its copy of the firmware sources (made by setup.py's build_py).
PACKAGED_SOURCES = _PKG_DIR / "_src"
_SPEC_RELATIVE = Path("firmware") / "spec" / "wire.json"


def _is_source_tree(root: Path) -> bool:
    return (root / "CMakeLists.txt").is_file() and (root / _SPEC_RELATIVE).is_file()


def repo_root() -> Path | None:
    """The crane-shaper checkout these modules were imported from, or None (installed wheel).

    Returns
    -------
    pathlib.Path or None
        The repository root (holding ``CMakeLists.txt`` and ``firmware/spec/wire.json``).

    Example: ``repo_root()`` -> ``PosixPath('/work/crane-shaper')`` in a checkout.
    """
    root = _PKG_DIR.parent
    return root if _is_source_tree(root) else None


def source_root() -> Path:
    """The firmware sources to build from: the checkout's, else the wheel's copy.

    Returns
    -------
    pathlib.Path
        A directory holding ``CMakeLists.txt``, ``CMakePresets.json``, ``cmake/`` and
        ``firmware/``.

    Raises
    ------
    FileNotFoundError
        Neither a checkout nor a wheel with its sources (a broken installation).

    Example: ``(source_root() / "CMakePresets.json").is_file()`` -> ``True``.
    """
    root = repo_root()
    if root is not None:
        return root
    if _is_source_tree(PACKAGED_SOURCES):
        return PACKAGED_SOURCES
    raise FileNotFoundError(f"crane-shaper's firmware sources are missing: no checkout at "
                            f"{_PKG_DIR.parent} and no {PACKAGED_SOURCES} (reinstall the package)")


def wire_spec_path() -> Path:
    """``firmware/spec/wire.json``: the checkout's (the one home of the spec), else the wheel's copy.

    Returns
    -------
    pathlib.Path
        The spec file (it may not exist in a broken installation; the reader says so).

    Example: ``wire_spec_path().parts[-3:]`` -> ``('firmware', 'spec', 'wire.json')``.
    """
    try:
        return source_root() / _SPEC_RELATIVE
    except FileNotFoundError:
        return _PKG_DIR.parent / _SPEC_RELATIVE


def cache_dir() -> Path:
    """The user cache directory of crane-shaper (not created here).

    ``$CRANE_SHAPER_CACHE`` if set, else ``platformdirs.user_cache_dir("crane-shaper")``.

    Returns
    -------
    pathlib.Path
        An absolute directory path.

    Example: ``cache_dir()`` -> ``PosixPath('/home/me/.cache/crane-shaper')``.
    """
    env = os.environ.get("CRANE_SHAPER_CACHE")
    if env:
        return Path(env).expanduser().resolve()
    import platformdirs

    return Path(platformdirs.user_cache_dir("crane-shaper", appauthor=False))


def build_dir(preset: str) -> Path:
    """The build tree of CMake preset ``preset`` (``native``, ``lpc1768``, ``mps2-an385``).

    In a checkout ``<repo>/build-<preset>``; from a wheel
    ``<cache>/firmware-<version>-<hash of the wheel's sources>/build-<preset>``.

    Parameters
    ----------
    preset : str
        A configure preset name of ``CMakePresets.json``.

    Returns
    -------
    pathlib.Path
        The directory (it may not exist yet).

    Example: ``build_dir("lpc1768").name`` -> ``'build-lpc1768'``.
    """
    root = repo_root()
    if root is not None:
        return root / f"build-{preset}"
    from crane_shaper import __version__

    return cache_dir() / f"firmware-{__version__}-{_sources_digest()}" / f"build-{preset}"


@functools.lru_cache(maxsize=1)
def _sources_digest() -> str:
    """12 hex digits of SHA-1 over the wheel's firmware sources (names and bytes), so a wheel
    rebuilt with changed sources under the same version never reuses a stale build."""
    h = hashlib.sha1()
    root = source_root()
    for f in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:12]
