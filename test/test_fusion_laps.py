"""Laps, distance along the lap, lap comparison and the map/attitude curve data, on the analytic track."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.laps import (
    PathDecimator,
    StartFinishLine,
    attitude_view,
    compare_laps,
    detect_laps,
    track_map,
)
from suspension_analysis.fusion.synthetic import SyntheticTrack, Truth


@pytest.fixture(scope="module")
def track() -> SyntheticTrack:
    return SyntheticTrack()


@pytest.fixture(scope="module")
def truth(track: SyntheticTrack) -> Truth:
    return track.truth(np.arange(0.0, 200.0, 0.02))


def _phase_crossings(tr: Truth) -> np.ndarray:
    """Times at which the phase passes whole laps (u = 2 pi k), interpolated on the truth samples."""
    k = np.arange(1, int(tr.laps[-1]) + 1)
    return np.concatenate([[0.0], np.interp(k, tr.laps, tr.t_s)])


def test_default_line_lap_times_and_lengths(track: SyntheticTrack, truth: Truth) -> None:
    laps = detect_laps(truth.t_s, truth.position_enu_m, velocity_enu_mps=truth.velocity_enu_mps)
    expected = _phase_crossings(truth)
    # The default line passes through the first position, where u = 0: crossings at u = 2 pi k.
    assert laps.crossing_t_s.size == expected.size
    assert np.allclose(laps.crossing_t_s, expected, atol=2e-4)
    assert laps.count == expected.size - 1
    assert np.allclose(laps.lap_time_s, np.diff(expected), atol=4e-4)
    # Horizontal path length vs the 3-D arc length: the +-4 m elevation changes add < 0.01 %.
    assert np.allclose(laps.lap_length_m, track.lap_length_m(), rtol=2e-4)
    # Distance along the lap restarts at each crossing.
    first_of_lap1 = np.flatnonzero(laps.lap_of_sample == 1)[0]
    assert 0.0 <= laps.distance_m[first_of_lap1] < 80.0 * 0.02 + 1e-9
    assert np.all(np.diff(laps.distance_m[laps.lap_of_sample == 1]) >= 0.0)


def test_configured_line_elsewhere(truth: Truth) -> None:
    # A line across the track at the sample where the phase is a quarter lap.
    j = int(np.argmin(np.abs(truth.laps - 0.25)))
    line = StartFinishLine.through(truth.position_enu_m[j], truth.velocity_enu_mps[j], 20.0)
    laps = detect_laps(truth.t_s, truth.position_enu_m, line)
    lap_phase = np.interp(laps.crossing_t_s, truth.t_s, truth.laps)
    assert np.allclose(lap_phase - np.round(lap_phase - 0.25), 0.25, atol=1e-4)
    # Driving the other way never crosses "forward".
    back = StartFinishLine.from_points(line.b_m, line.a_m, -line.forward)
    assert detect_laps(truth.t_s, truth.position_enu_m, back).crossing_t_s.size == 0


def test_jitter_on_the_line_is_debounced() -> None:
    t = np.arange(0.0, 100.0, 0.1)
    x = np.where(t < 50.0, 0.02 * np.sin(40.0 * t), t - 50.0)  # dithering on the line, then away
    p = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    line = StartFinishLine.from_points([0.0, -5.0], [0.0, 5.0], [1.0, 0.0])
    laps = detect_laps(t, p, line, min_lap_time_s=20.0)
    assert laps.crossing_t_s.size == 3  # t ~ 0, then after >= 20 s, then >= 40 s


def test_compare_laps_by_distance(truth: Truth) -> None:
    one = truth.laps <= 1.0
    t1, p1 = truth.t_s[one], truth.position_enu_m[one]
    lap_time = float(np.interp(1.0, truth.laps, truth.t_s))
    # Lap b: the same path driven 5 % slower everywhere.
    t = np.concatenate([t1, lap_time + 1.05 * t1[1:], [lap_time * 2.05 + 0.02]])
    p = np.concatenate([p1, p1[1:], p1[1:2]])
    speed = np.concatenate(
        [
            np.linalg.norm(truth.velocity_enu_mps[one], axis=1),
            np.linalg.norm(truth.velocity_enu_mps[one], axis=1)[1:] / 1.05,
            [0.0],
        ]
    )
    line = StartFinishLine.through(p1[0], truth.velocity_enu_mps[0])
    laps = detect_laps(t, p, line)
    assert laps.count == 2
    assert laps.lap_time_s[1] == pytest.approx(1.05 * laps.lap_time_s[0], rel=1e-4)
    cmp = compare_laps(laps, t, 0, 1, channels={"speed": speed})
    assert np.allclose(cmp.delta_time_s, 0.05 * cmp.time_a_s, atol=0.02)
    a, b = cmp.values["speed"]
    assert np.allclose(b, a / 1.05, rtol=2e-3, atol=0.05)
    assert cmp.distance_m[0] == 0.0 and np.all(np.diff(cmp.time_a_s) >= 0.0)
    with pytest.raises(FusionError):
        compare_laps(laps, t, 0, 5)


def test_track_map_and_attitude_view(truth: Truth) -> None:
    laps = detect_laps(truth.t_s, truth.position_enu_m, velocity_enu_mps=truth.velocity_enu_mps)
    speed = np.linalg.norm(truth.velocity_enu_mps, axis=1)
    tm = track_map(truth.position_enu_m, speed, laps, lap=0, max_points=1000)
    assert tm.x_m.size <= 1000 and tm.segments_m.shape == (tm.x_m.size - 1, 2, 2)
    assert np.allclose(tm.segments_m[1:, 0], tm.segments_m[:-1, 1])
    assert tm.speed_range_mps[0] >= 19.9 and tm.speed_range_mps[1] <= 80.1
    assert tm.line_m is not None and tm.line_m.shape == (2, 2)
    view = attitude_view(
        laps, 0, truth.position_enu_m, truth.quaternion_xyzw, spacing_m=200.0, exaggeration=1.0, scale=1.0
    )
    m = view.position_m.shape[0]
    assert m == int(np.ceil(laps.lap_length_m[0] / 200.0))
    assert view.box_vertices_m.shape == (m, 8, 3) and view.box_edges.shape == (12, 2)
    assert np.allclose(np.einsum("mji,mjk->mik", view.axes, view.axes), np.eye(3), atol=1e-12)
    # With no exaggeration the box edges are the chassis dimensions along the body axes.
    edge = view.box_vertices_m[:, 4] - view.box_vertices_m[:, 0]  # +x minus -x at (-y, -z)
    assert np.allclose(np.linalg.norm(edge, axis=1), 4.65)
    assert np.allclose(edge / 4.65, view.axes[:, :, 0], atol=1e-12)
    assert np.all(np.abs(view.roll_rad) <= 0.03 + 1e-9)


def test_path_decimator_is_bounded() -> None:
    dec = PathDecimator(spacing_m=1.0, max_points=50)
    for i in range(1000):
        dec.add(i * 0.1, [0.3 * i, 0.0, 0.0])
    assert dec.add(0.0, [np.nan, 0.0, 0.0]) is False
    t, p = dec.points()
    assert len(dec) == 50 and p.shape == (50, 3)
    assert np.all(np.diff(p[:, 0]) >= 1.0 - 1e-9)
