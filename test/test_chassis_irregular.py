"""The offline chassis derivative on irregular stamps: a logger's ±50 % jitter and dropped samples are
resampled at the median step (``rigid_body.angular_acceleration``), a gap is not differentiated across."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.chassis._uniform import GAP_STEPS
from suspension_analysis.chassis.rigid_body import angular_acceleration


def sine(t: np.ndarray, f: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """Body rates (N, 3) and their exact derivative."""
    a = 2 * np.pi * f
    w = np.stack([np.sin(a * t), 0.3 * np.cos(a * t), 0.5 * t], axis=1)
    dw = np.stack([a * np.cos(a * t), -0.3 * a * np.sin(a * t), np.full_like(t, 0.5)], axis=1)
    return w, dw


@pytest.mark.parametrize("method", ["savgol", "butter"])
def test_jittered_and_dropped_stamps_give_the_uniform_accuracy(method: str) -> None:
    rng = np.random.default_rng(4)
    fs = 200.0
    t = np.arange(0, 4, 1 / fs) + rng.uniform(-0.5, 0.5, 800) / fs  # ±50 % of the period
    t = np.sort(np.delete(t, rng.choice(800, 16, replace=False)))  # and 2 % of the samples lost
    w, want = sine(t)
    got = angular_acceleration(t, w, method=method)
    inner = (t > 0.2) & (t < 3.8)
    np.testing.assert_allclose(got[inner], want[inner], atol=0.02 * 2 * np.pi * 1.5)
    # the same error as on the regular grid, within a margin
    tu = np.arange(0, 4, 1 / fs)
    wu, wantu = sine(tu)
    err_u = np.abs(angular_acceleration(tu, wu, method=method) - wantu)[(tu > 0.2) & (tu < 3.8)].max()
    assert np.abs(got[inner] - want[inner]).max() < 3 * err_u + 0.05


def test_a_gap_splits_the_derivative() -> None:
    fs = 100.0
    t = np.arange(0, 6, 1 / fs)
    t = t[(t < 2.0) | (t >= 2.5)]  # a 0.5 s gap
    w, want = sine(t)
    w[t >= 2.5, 2] += 1.0  # a step across the gap would be a huge derivative if bridged
    got = angular_acceleration(t, w)
    near = (np.abs(t - 2.0) > 0.1) & (np.abs(t - 2.5) > 0.1) & (t > 0.2) & (t < 5.8)
    np.testing.assert_allclose(got[near], want[near], atol=0.02 * 2 * np.pi * 1.5)
    assert np.all(np.isfinite(got)) and np.abs(got[:, 2]).max() < 5.0
    assert GAP_STEPS * 0.01 < 0.5


def test_highpass_on_jittered_stamps_matches_the_regular_grid() -> None:
    from suspension_analysis.chassis.ride_height import highpass

    rng = np.random.default_rng(8)
    fs = 100.0
    tu = np.arange(0, 60, 1 / fs)
    t = np.sort(tu + rng.uniform(-0.5, 0.5, tu.size) / fs)

    def signal(x: np.ndarray) -> np.ndarray:  # a 0.05 Hz drift (removed) and a 2 Hz motion (kept)
        return np.stack([0.05 * np.sin(2 * np.pi * 0.05 * x) + 0.01 * np.sin(2 * np.pi * 2.0 * x)] * 2, axis=1)

    def error(x: np.ndarray) -> float:
        inner = (x > 5) & (x < 55)
        return float(np.abs(highpass(x, signal(x), 0.5)[inner, 0] - 0.01 * np.sin(2 * np.pi * 2.0 * x[inner])).max())

    err, ref = error(t), error(tu)
    assert err < 1.5 * ref + 5e-5, (err, ref)
