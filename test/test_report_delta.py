"""Time at lap distance and the time delta between laps, against constant-speed laps (exact answers)."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.report.delta import lap_grid, lap_time_at, time_delta
from suspension_analysis.report.errors import ReportError
from suspension_analysis.report.laps import Lap

LENGTH_M = 1000.0


def two_laps(v1: float, v2: float, rate_hz: float = 50.0) -> tuple[np.ndarray, np.ndarray, Lap, Lap]:
    """Rows of two laps of ``LENGTH_M`` at constant speeds ``v1`` then ``v2`` (m/s); the line is
    crossed between samples, as on a car."""
    t1, t2 = LENGTH_M / v1, LENGTH_M / v2
    t = np.arange(0.0, t1 + t2, 1.0 / rate_hz) + 0.007
    d = np.where(t < t1, v1 * t, v2 * (t - t1))
    n1 = int(np.searchsorted(t, t1))
    return t, d, Lap(1, 0.0, t1, 0, n1, LENGTH_M), Lap(2, t1, t1 + t2, n1, t.size, LENGTH_M)


def test_elapsed_time_at_distance_is_distance_over_speed() -> None:
    t, d, lap1, lap2 = two_laps(40.0, 50.0)
    x = np.array([0.5, 100.0, 512.3, 999.0])
    np.testing.assert_allclose(lap_time_at(d, t, lap1, x), x / 40.0, atol=1e-9)
    np.testing.assert_allclose(lap_time_at(d, t, lap2, x), x / 50.0, atol=1e-9)
    assert np.isnan(lap_time_at(d, t, lap1, np.array([-1.0, LENGTH_M + 1.0]))).all()
    assert lap_time_at(d, t, lap1, np.array([LENGTH_M]))[0] == pytest.approx(lap1.time_s)


def test_delta_grows_linearly_for_the_slower_lap() -> None:
    t, d, slow, fast = two_laps(40.0, 50.0)
    grid, delta = time_delta(d, t, slow, fast, step_m=5.0)
    assert grid[0] == 0.0 and grid[-1] == pytest.approx(LENGTH_M)
    np.testing.assert_allclose(delta[1:], grid[1:] * (1 / 40.0 - 1 / 50.0), atol=1e-9)
    assert delta[-1] == pytest.approx(slow.time_s - fast.time_s)
    _, back = time_delta(d, t, fast, slow, step_m=5.0)
    np.testing.assert_allclose(back, -delta, atol=1e-12)


def test_standing_and_reversing_samples_are_dropped() -> None:
    t, d, lap1, _ = two_laps(40.0, 50.0)
    d = d.copy()
    d[100:110] = d[100]  # standing for 10 samples
    d[200] = d[199] - 0.05  # a reversing blip
    x = np.linspace(1.0, 900.0, 50)
    assert np.all(np.diff(lap_time_at(d, t, lap1, x)) > 0)


def test_bad_step_is_refused() -> None:
    t, d, lap1, lap2 = two_laps(40.0, 50.0)
    with pytest.raises(ReportError, match="step_m"):
        time_delta(d, t, lap1, lap2, step_m=0.0)


@pytest.mark.parametrize("length", [1000.0, 1000.3, 1000.7, 999.999])
def test_the_grid_ends_at_the_lap_length(length: float) -> None:
    grid = lap_grid(length, 2.0)
    assert grid[0] == 0.0 and grid[-1] == length and np.all(np.diff(grid) > 0)
    assert np.all(np.diff(grid)[:-1] == 2.0) and 0.0 < grid[-1] - grid[-2] <= 2.0
