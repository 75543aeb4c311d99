"""Potentiometer travel onto the IMU time base: interpolated between samples at the logger's own rate,
never across a gap."""

from __future__ import annotations

import numpy as np

from suspension_analysis.pipeline import TRAVEL_MAX_GAP_S, travel_at


def _ramp(t: np.ndarray) -> np.ndarray:
    return np.column_stack([0.01 * t + 0.001 * k for k in range(4)])


def test_slow_logger_is_interpolated_and_gaps_stay_empty() -> None:
    t_pot = np.arange(0.0, 10.0, 0.1)  # a 10 Hz logger: 0.1 s steps, longer than TRAVEL_MAX_GAP_S
    assert np.median(np.diff(t_pot)) > TRAVEL_MAX_GAP_S
    t_pot = t_pot[(t_pot < 4.0) | (t_pot > 5.05)]  # a 1.1 s gap
    t_imu = np.arange(0.0, 9.9, 0.005)
    out = travel_at(t_imu, t_pot, _ramp(t_pot))
    inside = (t_imu < 3.9) | (t_imu > 5.2)
    # linear in time, so linear interpolation is exact wherever samples are close enough
    np.testing.assert_allclose(out[inside], _ramp(t_imu[inside]), rtol=0, atol=1e-12)
    in_gap = (t_imu > 4.0) & (t_imu < 5.05)
    assert np.isnan(out[in_gap]).all()


def test_fast_logger_keeps_the_absolute_gap_rule() -> None:
    t_pot = np.arange(0.0, 2.0, 0.001)  # 1 kHz: 2.5 median steps would be 2.5 ms, the floor is 50 ms
    t_pot = t_pot[(t_pot < 1.0) | (t_pot > 1.03)]  # 30 ms missing: still bridged
    t_imu = np.arange(0.0, 1.99, 0.005)
    out = travel_at(t_imu, t_pot, _ramp(t_pot))
    np.testing.assert_allclose(out, _ramp(t_imu), rtol=0, atol=1e-12)
    t_gap = t_pot[(t_pot < 1.0) | (t_pot > 1.1)]  # 100 ms missing: a gap
    out = travel_at(t_imu, t_gap, _ramp(t_gap))
    assert np.isnan(out[(t_imu > 1.0) & (t_imu < 1.1)]).all()
