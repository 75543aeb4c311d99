"""Array and float arithmetic shared by the MF 6.1 forward model, its inverse and the scalar tracker.

numpy's float64 ``sin``/``cos`` are not SIMD-vectorised (about 12 ns per element here) while ``tan`` and
``arctan`` are (about 2 ns), so on arrays sines and cosines are computed from the half-angle tangent,
``sin x = 2t/(1+t^2)``, ``cos x = (1-t^2)/(1+t^2)``, ``t = tan(x/2)`` (absolute error ~1e-16), and
``cos(atan y) = 1/sqrt(1+y^2)`` exactly.

:class:`Ops` names the handful of functions whose array and float forms differ, so that one set of
equations (:meth:`~suspension_analysis.tyre.coefficients.MF61Coefficients.point`) runs on numpy arrays
(:data:`ARRAY`) and on plain Python floats (:data:`FLOAT`, where numpy's ~1 us per call would dominate).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


def sin(x: Any) -> Any:
    """sin(x) of an array from the half-angle tangent."""
    t = np.tan(0.5 * x)
    return 2.0 * t / (1.0 + t * t)


def cos(x: Any) -> Any:
    """cos(x) of an array from the half-angle tangent."""
    t = np.tan(0.5 * x)
    t2 = t * t
    return (1.0 - t2) / (1.0 + t2)


def sincos(x: Any) -> tuple[Any, Any]:
    """(sin x, cos x) of an array from one half-angle tangent."""
    t = np.tan(0.5 * x)
    t2 = t * t
    den = 1.0 + t2
    return 2.0 * t / den, (1.0 - t2) / den


def cos_atan(y: Any) -> Any:
    """cos(atan(y)) = 1/sqrt(1 + y^2)."""
    return 1.0 / np.sqrt(1.0 + y * y)


def sgn1(x: Any) -> Any:
    """sign(x) with sign(0) = +1 (MFeval's guard against 0 denominators), arrays."""
    return np.where(x < 0, -1.0, 1.0)


def mf_argument(b: Any, c: float, e: Any, x: Any) -> Any:
    """The Magic Formula angle C atan(Bx - E(Bx - atan(Bx))) (argument of the outer sin/cos)."""
    bx = b * x
    return c * np.arctan(bx - e * (bx - np.arctan(bx)))


def mf_angle(b: Any, c: float, e: Any, x: Any) -> tuple[Any, Any]:
    """MF angle theta = C atan(u), u = Bx - E (Bx - atan Bx), and d theta / d(Bx), arrays."""
    z = b * x
    u = z - e * (z - np.arctan(z))
    z2 = z * z
    return c * np.arctan(u), c / (1.0 + u * u) * (1.0 - e * z2 / (1.0 + z2))


def all_of(conditions: tuple[Any, ...]) -> Any:
    """Elementwise logical and of boolean arrays (or scalars) that broadcast."""
    return functools.reduce(np.logical_and, conditions)


def _sgn1_float(x: float) -> float:
    return -1.0 if x < 0 else 1.0


def _where_float(cond: bool, a: float, b: float) -> float:
    return a if cond else b


def _clip_float(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@dataclass(frozen=True, slots=True)
class Ops:
    """The functions of the MF 6.1 coefficient equations that differ between arrays and floats."""

    exp: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    atan: Callable[[Any], Any]
    minimum: Callable[[Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    sgn1: Callable[[Any], Any]
    copysign: Callable[[Any, Any], Any]
    where: Callable[[Any, Any, Any], Any]
    clip: Callable[[Any, Any, Any], Any]
    isfinite: Callable[[Any], Any]
    all_of: Callable[[tuple[Any, ...]], Any]


ARRAY = Ops(np.exp, sin, np.arctan, np.minimum, np.maximum, sgn1, np.copysign, np.where, np.clip, np.isfinite, all_of)
"""numpy arrays (any shapes that broadcast), sines from the half-angle tangent."""

FLOAT = Ops(
    math.exp, math.sin, math.atan, min, max, _sgn1_float, math.copysign, _where_float, _clip_float, math.isfinite, all
)
"""Plain Python floats (the per-sample path)."""
