"""Fixed-step filters on irregular stamps: resampling onto a uniform grid at the median step.

Savitzky-Golay, Butterworth and Welch assume a fixed step. Real loggers deliver jitter (±50 % of the
period), dropped samples and gaps. :func:`on_uniform_grid` leaves data whose steps are all within
:data:`JITTER_MAX` of the median as they are; otherwise it splits them at steps longer than
:data:`GAP_STEPS` median steps (nothing is filtered across a gap), resamples each segment linearly onto
``t0 + k * dt`` (dt the median step), applies the filter there and interpolates the result back to the
sample times.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from suspension_analysis.chassis._checks import F64

JITTER_MAX = 0.2
"""Steps within this fraction of the median are filtered as they are (20 % jitter keeps a filtered
derivative within a few per cent)."""
GAP_STEPS = 5.0
"""A step longer than this many median steps splits the data into segments, each filtered on its own."""

UniformFilter = Callable[[F64, F64, float], F64]
"""``f(t, x, dt)``: the filter of (M, ...) ``x`` sampled every ``dt`` s at times (M,) ``t``."""


def is_uniform(t: F64, dt: float) -> bool:
    """Every step of (N,) ``t`` within :data:`JITTER_MAX` of ``dt``."""
    return t.size < 2 or bool(np.max(np.abs(np.diff(t) - dt)) <= JITTER_MAX * dt)


def on_uniform_grid(t: F64, x: F64, dt: float, apply: UniformFilter) -> F64:
    """``apply`` on (N, ...) ``x`` at strictly increasing times (N,) ``t`` with median step ``dt`` (module
    docstring). A segment of one sample (or shorter than half a step) gives ``apply`` a single row."""
    if is_uniform(t, dt):
        return apply(t, x, dt)
    flat = x.reshape(x.shape[0], -1)
    out = np.empty_like(flat)
    steps = np.diff(t)
    bounds = np.concatenate([[0], np.flatnonzero(steps > GAP_STEPS * dt) + 1, [t.size]])
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):  # one pass per segment between gaps
        ts, xs = t[a:b], flat[a:b]
        m = int(round((ts[-1] - ts[0]) / dt)) + 1
        grid = ts[0] + np.arange(m) * dt
        xu = np.stack([np.interp(grid, ts, xs[:, k]) for k in range(xs.shape[1])], axis=1)
        yu = np.asarray(apply(grid, xu.reshape((m, *x.shape[1:])), dt)).reshape(m, -1)
        out[a:b] = np.stack([np.interp(ts, grid, yu[:, k]) for k in range(yu.shape[1])], axis=1)
    return out.reshape(x.shape)
