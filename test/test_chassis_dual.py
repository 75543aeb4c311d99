"""The corner-wise chassis equations give on one corner's floats exactly what they give in that element
of an array (the live per-sample path and the offline vectorised path share them), NaN cases included."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from suspension_analysis.chassis import _dual
from suspension_analysis.chassis.loads import (
    fuse_loads,
    fuse_pair,
    model_load_std,
    offset_corner_loads,
    offset_loads,
    potentiometer_std,
)
from suspension_analysis.chassis.model import aero_map_inputs
from suspension_analysis.chassis.plausibility import lifted_loads
from suspension_analysis.chassis.ride_height import road_attitude


def _columns(
    rng: np.random.Generator, n: int, k: int, lo: float, hi: float, nan_share: float = 0.0
) -> list[np.ndarray]:
    cols = [rng.uniform(lo, hi, n) for _ in range(k)]
    for c in cols:
        c[rng.random(n) < nan_share] = np.nan
    return cols


def _same(got: Any, want: Any, what: str) -> None:
    """Bit for bit: equal values, NaN where NaN, and a float (or bool) from floats."""
    assert not isinstance(got, np.ndarray), f"{what}: an array from floats"
    g, w = float(got), float(want)
    assert (math.isnan(g) and math.isnan(w)) or g == w, f"{what}: {g!r} != {w!r}"
    assert math.copysign(1.0, g) == math.copysign(1.0, w) or math.isnan(g), f"{what}: sign of zero"


def _elementwise(fn: Callable[..., Any], arrays: list[np.ndarray], scalars: tuple[Any, ...] = ()) -> None:
    """fn on the arrays, then on each element's floats: the same result in every element."""
    vec = fn(*arrays, *scalars)
    outs = vec if isinstance(vec, tuple) else (vec,)
    for i in range(arrays[0].size):
        one = fn(*(float(a[i]) for a in arrays), *scalars)
        ones = one if isinstance(one, tuple) else (one,)
        for k, (o, v) in enumerate(zip(ones, outs, strict=True)):
            _same(o, np.asarray(v)[i], f"{fn.__name__} output {k} element {i}")


def test_dual_operations_follow_numpy_on_floats() -> None:
    vals = [0.0, -0.0, 1.5, -2.0, math.inf, -math.inf, math.nan]
    for a in vals:
        _same(_dual.sqrt(a), np.sqrt(np.array([a]))[0] if a >= 0 or math.isnan(a) else math.nan, "sqrt")
        _same(float(_dual.isfinite(a)), float(np.isfinite(a)), "isfinite")
        for b in vals:
            with np.errstate(invalid="ignore"):
                _same(_dual.minimum(a, b), np.minimum(np.array([a]), np.array([b]))[0], f"minimum({a}, {b})")
            _same(_dual.where(a > 0, a, b), np.where(np.array([a]) > 0, a, b)[0], "where")


def test_model_and_potentiometer_sigma_on_floats_equal_the_arrays() -> None:
    rng = np.random.default_rng(4)
    _elementwise(model_load_std, _columns(rng, 300, 3, -6000.0, 9000.0, 0.05), (0.01, 0.05, 0.08, 250.0))
    xw, mr, kw, var = _columns(rng, 300, 4, 0.0, 1.0, 0.05)
    xw, kw, var = (xw - 0.5) * 0.04, kw * 3e5, var * 1e4
    _elementwise(potentiometer_std, [xw, mr, kw, var][:3], (3e-5, 0.02, 40.0))
    _elementwise(lambda x, m, k, v: potentiometer_std(x, m, k, 3e-5, 0.02, 40.0, v), [xw, mr, kw, var])


def test_offset_loads_on_floats_equal_the_arrays() -> None:
    rng = np.random.default_rng(5)
    base, jx0, xd, x0, mr, kw = _columns(rng, 300, 6, 0.0, 1.0, 0.0)
    base, jx0, xd, x0, kw = base * 8000.0, jx0 * 3000.0, xd * 0.05, x0 * 0.05, kw * 3e5
    base[rng.random(300) < 0.1] = np.nan
    x0[rng.random(300) < 0.05] = np.nan

    def parts(b: Any, j: Any, x: Any, o: Any, m: Any, k: Any) -> Any:
        return offset_corner_loads(b, j, x, o, m, k, 3e-5, 0.02, 40.0, 0.0)

    _elementwise(parts, [base, jx0, xd, x0, mr, kw])
    # offset_loads is the matrix term J x0 then these parts
    jac = rng.normal(0.0, 1e5, (4, 4))
    b4, xd4, x04 = base[:40].reshape(10, 4), xd[:40].reshape(10, 4), x0[:40].reshape(10, 4)
    m4, k4 = mr[:4], kw[:4]
    total, std, w = offset_loads(b4, x04, xd4, jac, m4, k4, 3e-5, 0.02, 40.0)
    t2, s2, w2 = offset_corner_loads(b4, x04 @ jac.T, xd4, x04, m4, k4, 3e-5, 0.02, 40.0)
    np.testing.assert_array_equal(total, t2)
    np.testing.assert_array_equal(std, s2)
    np.testing.assert_array_equal(w, w2)


@pytest.mark.parametrize("shared", [0.0, 3.0e4, 1.0e9])
def test_fusion_on_floats_equals_fuse_loads(shared: float) -> None:
    """Through every branch of the fusion: a missing or non-positive potentiometer σ, a missing load,
    the shared covariance below and at its cap."""
    rng = np.random.default_rng(6)
    fm, sm, fp, sp = _columns(rng, 400, 4, 0.0, 1.0, 0.0)
    fm, sm, fp, sp = fm * 9000.0 - 500.0, 50.0 + 400.0 * sm, fp * 9000.0 - 500.0, 600.0 * sp - 50.0
    fp[rng.random(400) < 0.1] = np.nan
    sp[rng.random(400) < 0.1] = np.nan
    sp[rng.random(400) < 0.05] = np.inf
    fused, std = fuse_loads(fm.reshape(100, 4), sm.reshape(100, 4), fp.reshape(100, 4), sp.reshape(100, 4), shared)
    for i in range(400):
        f1, s1 = fuse_pair(float(fm[i]), float(sm[i]), float(fp[i]), float(sp[i]), shared)
        _same(f1, fused.ravel()[i], f"fused {i}")
        _same(s1, std.ravel()[i], f"std {i}")
    assert np.isfinite(fused).all()  # the model alone where the potentiometer is not usable


def test_lifted_attitude_and_aero_map_inputs_on_floats_equal_the_arrays() -> None:
    rng = np.random.default_rng(7)
    (fz,) = _columns(rng, 200, 1, -3000.0, 9000.0, 0.1)
    _elementwise(lifted_loads, [fz])
    _elementwise(road_attitude, _columns(rng, 200, 4, -0.1, 0.1, 0.3))
    xw, pot, static = _columns(rng, 200, 3, -0.03, 0.03, 0.2)
    _elementwise(aero_map_inputs, [xw, pot * 1e5, np.abs(static) * 1e5 + 1.0])
