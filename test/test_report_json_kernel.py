"""The compiled figure JSON (``report/kernels.json_arrays`` through ``plot_json(compiled=True)``) against
``json`` (``plot_json(compiled=False)``): the same text, byte for byte, for float arrays of every scale
(1e-14 to 1e17, which takes each branch: fixed and exponential notation, integers, the 12-decimal
clamp, the fallback for values of 16 digits and more) with NaN, infinities, signed zeros and
round-half cases, next to non-float arrays and 2-D arrays (left to ``json``); fixed seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from suspension_analysis.report.plots import base
from suspension_analysis.report.plots.base import Plot, compiled_json_for, plot_json

SCALES = (1e-14, 1e-9, 1e-5, 3e-4, 1e-2, 0.7, 1.0, 9.99995, 123.4, 99999.4, 99999.6, 1e5, 3e7, 1e12, 9e14, 1e17)


def _array(rng: np.random.Generator, scale: float) -> np.ndarray:
    x = rng.normal(size=700) * scale
    x[::37] = np.nan
    x[5], x[6], x[7], x[8] = np.inf, -np.inf, -0.0, 0.0
    x[9], x[10] = scale * 1e-6, -scale * 1e-7  # rounds to (signed) zero
    x[11], x[12], x[13] = round(scale, 3), 1e-5, 2.5e-5  # exponential notation at small scales
    x[14:20] = np.array([0.5, 1.5, 2.5, -0.5, 1e-4, 1.5e-4]) * scale  # halves: rint's ties to even
    return x


@pytest.mark.parametrize("seed", [3, 4])
def test_compiled_figure_json_is_json_text(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for scale in SCALES:
        x = _array(rng, scale)
        plot = Plot(
            [{"x": x, "y": x[::-1].copy(), "n": 3, "f": 1.5, "i": np.arange(3), "m": np.ones((2, 2)) * scale}],
            {"title": {"text": "a</b"}, "yaxis": {"range": np.array([-scale, scale])}},
        )
        got, want = plot_json(plot, compiled=True), plot_json(plot, compiled=False)
        assert got == want, scale
        json.loads(got)  # valid JSON


def test_edge_arrays() -> None:
    for x in (np.array([]), np.array([np.nan, np.nan]), np.arange(10.0), np.linspace(-3, 3, 1001),
              np.array([1e-4, 1.5e-4, 0.00015, 99999.5, -99999.5]), np.array([2e15, 1.0])):
        plot = Plot([{"x": x}, {"y": [x, {"z": x * 2}]}])
        assert plot_json(plot, compiled=True) == plot_json(plot, compiled=False)


def test_pages_of_many_numbers_are_compiled(monkeypatch: pytest.MonkeyPatch) -> None:
    small = Plot([{"x": np.zeros(10)}, {"y": np.zeros((5, 2))}])  # 2-D arrays count too
    assert not compiled_json_for([small])
    monkeypatch.setattr(base, "COMPILED_MIN_NUMBERS", 20)
    assert compiled_json_for([small])
    assert not compiled_json_for([Plot([{"x": np.arange(30)}])])  # integers are not floats
