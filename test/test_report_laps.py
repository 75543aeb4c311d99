"""The report's laps (fusion.laps with the report's start/finish line) against closed-form tracks."""

from __future__ import annotations

import numpy as np

from suspension_analysis.fusion.laps import StartFinishLine
from suspension_analysis.report.laps import detect_laps


def circle(
    radius: float, speed: float, duration: float, rate: float = 100.0, phase0: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Counter-clockwise circle about the origin: t (N,), position (N, 3), velocity (N, 3)."""
    t = np.arange(0.0, duration, 1.0 / rate)
    w = speed / radius
    th = phase0 + w * t
    p = np.column_stack([radius * np.cos(th), radius * np.sin(th), np.zeros_like(t)])
    v = np.column_stack([-speed * np.sin(th), speed * np.cos(th), np.zeros_like(t)])
    return t, p, v


def test_lap_times_of_a_circle_match_its_period() -> None:
    radius, speed = 100.0, 25.0
    period = 2 * np.pi * radius / speed  # 25.13 s
    t, p, v = circle(radius, speed, 3.5 * period, phase0=0.3)
    laps = detect_laps(t, p, v).laps
    assert len(laps) == 3
    for lap in laps:
        # Linear interpolation of the crossing on a 0.25 m step: error well below 1 ms.
        assert abs(lap.time_s - period) < 1e-3
    assert laps[0].start_s == 0.0
    assert np.isclose(laps[1].start_s, laps[0].end_s)


def test_distance_is_the_path_length_and_lap_distance_restarts() -> None:
    t, p, v = circle(50.0, 20.0, 40.0)
    found = detect_laps(t, p, v)
    d, ld, laps = found.distance_m, found.lap_distance_m, found.laps
    assert np.isclose(d[-1], 20.0 * t[-1], rtol=1e-4)  # chords of a 0.2 m step on a 50 m circle
    assert len(laps) == 2
    assert ld[laps[1].start_index] < 0.2 + 1e-9
    assert np.nanmax(ld) < 2 * np.pi * 50.0 + 0.5
    assert np.isnan(ld[-1])  # after the last crossing: not in a complete lap


def test_crossings_far_from_the_gate_and_jitter_are_not_laps() -> None:
    radius, speed = 100.0, 25.0
    t, p, v = circle(radius, speed, 60.0)
    # Gate at (radius, 0) heading north: a second circle shifted far east crosses the same line 400 m away.
    far = p.copy()
    far[:, 0] += 400.0
    gate = StartFinishLine.through([radius, 0.0], [0.0, 1.0], 25.0)
    assert detect_laps(t, far, v, line=gate).laps == []
    # Jitter back and forth over the line counts once; driving back over it (southwards) not at all.
    tj = np.linspace(0.0, 40.0, 4001)
    y = np.select(
        [tj < 5.0, tj < 12.0, tj < 20.0], [tj - 5.0, 0.05 * np.sin(20 * tj), -(tj - 12.0)], -8.0 + (tj - 20.0)
    )
    pj = np.column_stack([np.full_like(tj, radius), y, np.zeros_like(tj)])
    laps = detect_laps(tj, pj, np.gradient(pj, tj, axis=0), line=gate, min_lap_s=15.0).laps
    assert len(laps) == 1
    # First upward crossing: at 5 s or within the first jitter period after it (0.31 s).
    assert 5.0 <= laps[0].start_s < 5.32 and abs(laps[0].end_s - 28.0) < 0.02


def test_standing_start_lap_starts_when_the_car_moves() -> None:
    # Parked 5 s on the line at angle 0 of a circle, then constant acceleration to 30 m/s, then constant.
    radius, acc, vmax, rate = 80.0, 8.0, 30.0, 100.0
    t = np.arange(0.0, 60.0, 1.0 / rate)
    tau = np.clip(t - 5.0, 0.0, None)
    t_acc = vmax / acc
    s = np.where(tau < t_acc, 0.5 * acc * tau**2, 0.5 * acc * t_acc**2 + vmax * (tau - t_acc))
    v = np.where(tau < t_acc, acc * tau, vmax)
    th = s / radius
    p = np.column_stack([radius * np.cos(th), radius * np.sin(th), np.zeros_like(t)])
    vel = np.column_stack([-v * np.sin(th), v * np.cos(th), np.zeros_like(t)])
    laps = detect_laps(t, p, vel).laps
    circumference = 2 * np.pi * radius
    # Exact: the gate is where the car first moves (s0 along, a few cm); lap 1 ends back there,
    # at s = C + s0 (after the ramp: C > 0.5 a t_acc^2); lap 2 one C / vmax later.
    s0 = s[np.argmax(v >= 0.5)]
    end1 = 5.0 + t_acc + (circumference + s0 - 0.5 * acc * t_acc**2) / vmax
    assert len(laps) == 3  # 60 s: ramp + 502.7 m laps of 16.8 s
    assert 5.0 <= laps[0].start_s <= 5.0 + 0.5 / acc + 1.0 / rate  # first sample at >= 0.5 m/s
    assert abs(laps[0].end_s - end1) < 1e-3
    assert abs(laps[1].time_s - circumference / vmax) < 1e-3


def test_no_laps_when_the_car_never_moves() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    p = np.zeros((t.size, 3))
    found = detect_laps(t, p, p)
    assert found.laps == [] and np.all(found.distance_m == 0.0)
