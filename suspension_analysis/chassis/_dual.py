"""Elementwise operations on plain floats or numpy arrays alike, for equations written once.

The live per-sample path evaluates the chassis equations corner by corner on Python floats (a numpy call
on a (4,) row costs 0.2-1 us, a float operation ~20 ns); the offline path evaluates the same functions
on (N, 4) arrays. Arithmetic operators already work on both; these four are the rest: numpy for an
``ndarray`` argument, :mod:`math` or a conditional expression otherwise. Both give the same IEEE double
result element by element (``sqrt`` is correctly rounded in both, the selections copy values), so a
function written with them returns on one float exactly what it returns in that element of an array.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

_ND = np.ndarray


def where(cond: Any, a: Any, b: Any) -> Any:
    """``np.where(cond, a, b)``; for a scalar ``cond`` (a bool) ``a if cond else b``."""
    return np.where(cond, a, b) if isinstance(cond, _ND) else (a if cond else b)


def isfinite(x: Any) -> Any:
    """``np.isfinite(x)``; ``math.isfinite`` for a float."""
    return np.isfinite(x) if isinstance(x, _ND) else math.isfinite(x)


def sqrt(x: Any) -> Any:
    """``np.sqrt(x)``; ``math.sqrt`` for a float, NaN below 0 or NaN (as numpy, which does not raise)."""
    if isinstance(x, _ND):
        return np.sqrt(x)
    return math.sqrt(x) if x >= 0.0 else math.nan


def minimum(a: Any, b: Any) -> Any:
    """``np.minimum(a, b)``; for two floats the smaller, ``b`` when equal (the sign of a zero) and NaN if
    either is NaN, as numpy."""
    if isinstance(a, _ND) or isinstance(b, _ND):
        return np.minimum(a, b)
    return a if a < b else b if b <= a else math.nan
