"""The numba set-up shared by the compiled kernels (``fusion/kernels.py``, ``report/kernels.py``).

Kernels are compiled on first call and kept in numba's on-disk cache (``cache=True``), so only the
first run after an install pays the compilation. numba's default cache sits next to the source file
(``__pycache__``), which is not writable when the package is installed into a system site-packages;
the cache goes to a user directory instead, ``$XDG_CACHE_HOME/suspension_analysis/numba`` (default
``~/.cache/...``), or to the temporary directory when that cannot be created. ``NUMBA_CACHE_DIR`` set
by the user wins. The variable must be set before numba reads its configuration (at its import), so
every kernel module compiles through :func:`kernel`, which imports numba. Importing this module does
not: the callers ask :func:`available` before they import a kernel module, and keep their Python
paths where numba is not installed.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])


def cache_dir() -> Path:
    """The directory numba's cache goes to when ``NUMBA_CACHE_DIR`` is not set."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "suspension_analysis" / "numba"


def _set_cache_dir() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    for candidate in (cache_dir(), Path(tempfile.gettempdir()) / f"suspension_analysis-numba-{os.getuid()}"):
        try:
            candidate.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(candidate, os.W_OK):
            os.environ["NUMBA_CACHE_DIR"] = str(candidate)
            break
    if "numba" in sys.modules:  # imported before us: make it read the variable again
        from numba.core import config

        config.reload_config()


@cache
def available() -> bool:
    """Whether numba is installed (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def kernel(fn: F) -> F:
    """``numba.njit`` with the on-disk cache, releasing the GIL (the CSV blocks run on threads)."""
    _set_cache_dir()
    import numba  # noqa: PLC0415  (after the cache directory is set)

    return cast(F, numba.njit(cache=True, nogil=True)(fn))
