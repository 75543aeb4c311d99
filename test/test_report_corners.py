"""Corners from the racing line, per-corner numbers and sector times, against known geometry.

Synthetic laps are built from straights and circular arcs (closed form: the curvature is 1/R on an arc
and 0 on a straight), and the simulator's circuit has eight known corners (sim.track._CORNERS).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.report.corner_tables import corners_html, sectors_html
from suspension_analysis.report.corners import (
    SMOOTH_M,
    TrackCorner,
    corner_index,
    corner_table,
    detect_corners,
    sector_times,
)
from suspension_analysis.report.errors import ReportError
from suspension_analysis.report.laps import Lap
from suspension_analysis.report.units import lap_time_text

ROOT = Path(__file__).resolve().parents[1]


def path_of(segments: list[tuple[str, float, float]], ds: float = 0.25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (N,), position (N, 2) and heading (N,) along straights ``("s", length, 0)`` and arcs
    ``("a", radius, signed angle rad: + left)``, starting at the origin heading east."""
    kappa, lengths = [], []
    for kind, a, b in segments:
        lengths.append(a if kind == "s" else a * abs(b))
        kappa.append(0.0 if kind == "s" else np.sign(b) / a)
    total = float(np.sum(lengths))
    s = np.arange(0.0, total, ds)
    edges = np.concatenate([[0.0], np.cumsum(lengths)])
    seg = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(lengths) - 1)
    # heading = integral of curvature (exact, piecewise linear in s)
    psi_edges = np.concatenate([[0.0], np.cumsum(np.array(kappa) * np.array(lengths))])
    psi = psi_edges[seg] + np.array(kappa)[seg] * (s - edges[seg])
    # position = integral of (cos psi, sin psi): fine trapezoid on the 0.25 m grid
    xy = np.zeros((s.size, 2))
    xy[1:, 0] = np.cumsum(0.5 * (np.cos(psi[1:]) + np.cos(psi[:-1])) * ds)
    xy[1:, 1] = np.cumsum(0.5 * (np.sin(psi[1:]) + np.sin(psi[:-1])) * ds)
    return s, xy, psi


def velocity(psi: np.ndarray, speed: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    return speed * np.cos(psi), speed * np.sin(psi)


def rounded_square(direction: int, side: float = 200.0, radius: float = 30.0) -> list[tuple[str, float, float]]:
    return [("s", side, 0.0), ("a", radius, direction * np.pi / 2)] * 4


def test_constant_radius_turns_give_one_corner_each_with_their_direction() -> None:
    side, radius = 200.0, 30.0
    arc = radius * np.pi / 2
    for direction in (1, -1):
        s, _, psi = path_of(rounded_square(direction, side, radius))
        vx, vy = velocity(psi)
        length = float(s[-1] + 0.25)
        corners = detect_corners(s, vx, vy, length)
        assert [c.number for c in corners] == [1, 2, 3, 4]
        assert [c.direction for c in corners] == [direction] * 4
        for i, c in enumerate(corners):
            arc_start = (i + 1) * side + i * arc
            # apex at the middle of the arc (constant curvature, symmetric smoothing), within 2 m
            assert abs(c.apex_m - (arc_start + 0.5 * arc)) < 2.0
            # start/end: the arc's ends widened by the smoothing (a few sigma at most); the last arc ends
            # at the line, so its corner runs over it (end_m a few metres into the lap)
            assert arc_start - 3 * SMOOTH_M < c.start_m < arc_start
            assert 0 < (c.end_m - arc_start - arc) % length < 3 * SMOOTH_M
        assert corners[-1].end_m < corners[-1].start_m


def test_a_straight_and_a_kink_have_no_corner() -> None:
    rng = np.random.default_rng(3)
    s = np.arange(0.0, 2000.0, 0.2)
    psi = 0.002 * rng.standard_normal(s.size)  # course noise of a fused velocity, rad
    assert detect_corners(s, *velocity(psi)) == []
    s2, _, psi2 = path_of([("s", 500.0, 0.0), ("a", 100.0, np.radians(10.0)), ("s", 500.0, 0.0),
                           ("a", 100.0, np.radians(-10.0)), ("s", 500.0, 0.0)])
    assert detect_corners(s2, *velocity(psi2)) == []


def test_a_chicane_is_two_corners_and_a_double_apex_one() -> None:
    s, _, psi = path_of([("s", 300.0, 0.0), ("a", 40.0, np.pi / 3), ("a", 40.0, -np.pi / 3), ("s", 300.0, 0.0)])
    assert [c.direction for c in detect_corners(s, *velocity(psi))] == [1, -1]
    for gap, count in ((15.0, 1), (120.0, 2)):
        s, _, psi = path_of([("s", 300.0, 0.0), ("a", 50.0, -np.pi / 2), ("s", gap, 0.0),
                             ("a", 50.0, -np.pi / 2), ("s", 300.0, 0.0)])
        corners = detect_corners(s, *velocity(psi))
        assert len(corners) == count and all(c.direction == -1 for c in corners)


def test_a_corner_over_the_start_finish_line_is_the_last_and_maps_on_both_sides() -> None:
    side, radius = 200.0, 30.0
    arc = radius * np.pi / 2
    # the lap starts in the middle of a left turn: half an arc, then three sides and turns, a side, half an arc
    segs = [("a", radius, np.pi / 4), *rounded_square(1, side, radius)[:-1], ("s", side, 0.0),
            ("a", radius, np.pi / 4)]
    s, _, psi = path_of(segs)
    length = float(s[-1] + 0.25)
    corners = detect_corners(s, *velocity(psi), length)
    assert len(corners) == 4 and all(c.direction == 1 for c in corners)
    last = corners[-1]
    assert last.start_m > last.end_m and last.end_m < 0.5 * arc + 3 * SMOOTH_M
    k = corner_index(np.array([1.0, length - 1.0, 0.5 * arc + side / 2, np.nan]), corners)
    assert k.tolist() == [3, 3, -1, -1]


def test_the_simulator_circuit_has_its_eight_corners_in_order() -> None:
    from suspension_analysis.sim.track import _CORNERS, default_track, racing_line  # noqa: PLC0415

    line = racing_line(default_track())
    s = np.arange(0.0, line.length_m, 0.5)
    d1 = line.position(s, 1)
    corners = detect_corners(s, 50.0 * d1[:, 0], 50.0 * d1[:, 1], line.length_m)
    assert [c.direction for c in corners] == [int(d) for d in _CORNERS[:, 3]]
    assert all(c.start_m < c.apex_m < c.end_m for c in corners)
    # each apex lies on its circle's side of the track: closer to that corner's centre than to any other
    xy = line.position(np.array([c.apex_m for c in corners]))[:, :2]
    dist = np.hypot(*(xy[:, None, :] - _CORNERS[None, :, :2]).transpose(2, 0, 1)) - _CORNERS[None, :, 2]
    assert np.argmin(np.abs(dist), axis=1).tolist() == list(range(8))


def two_laps() -> tuple[dict[str, np.ndarray], list[Lap], np.ndarray, list[TrackCorner], float]:
    """Two laps of a rounded square (the line in the middle of a straight) at known speed profiles; lap 2
    is 1 % longer (a wider line)."""
    segs = rounded_square(1)
    s, _, psi = path_of([("s", 100.0, 0.0), *segs[1:], ("s", 100.0, 0.0)])
    length = float(s[-1] + 0.25)
    corners = detect_corners(s, *velocity(psi), length)
    cols: dict[str, list[np.ndarray]] = {}
    laps, t0, i0 = [], 0.0, 0
    lds = []
    for n, (scale, v0) in enumerate(((1.0, 40.0), (1.01, 38.0))):
        d = s * scale
        speed = v0 + 10.0 * np.cos(2 * np.pi * d / (length * scale))  # m/s, > 0
        t = t0 + np.concatenate([[0.0], np.cumsum(np.diff(d) / (0.5 * (speed[1:] + speed[:-1])))])
        k = corner_index(d / scale, corners)
        part = {
            "t_s": t,
            "speed_mps": speed,
            "understeer_rad": np.where(k >= 0, 0.01 * (k + 1), 0.0),
            **{f"fz_{c}_n": 1000.0 * (i + 1) + d for i, c in enumerate(CORNER_SUFFIXES)},
            **{f"ride_height_abs_{c}_m": 0.05 - 1e-5 * d for c in CORNER_SUFFIXES},
            **{f"saturated_{c}": (k == i).astype(float) for i, c in enumerate(CORNER_SUFFIXES)},
        }
        for key, x in part.items():
            cols.setdefault(key, []).append(x)
        end = t[-1] + 0.25 * scale / speed[-1]
        laps.append(Lap(n + 1, t0, float(end), i0, i0 + s.size, length * scale))
        lds.append(d)
        t0, i0 = float(end), i0 + s.size
    return {k: np.concatenate(v) for k, v in cols.items()}, laps, np.concatenate(lds), corners, length


def test_corner_table_reads_each_lap_at_the_corners() -> None:
    cols, laps, ld, corners, length = two_laps()
    table = corner_table(cols, laps, ld, corners, length)
    assert [r["lap"] for r in table] == [1, 2]
    for row, (scale, v0) in zip(table, ((1.0, 40.0), (1.01, 38.0)), strict=True):
        assert len(row["corners"]) == 4
        for j, (c, corner) in enumerate(zip(row["corners"], corners, strict=True)):
            def v(x: float, v0: float = v0) -> float:
                return v0 + 10.0 * np.cos(2 * np.pi * x / length)

            assert c["number"] == corner.number
            assert c["entry_speed_mps"] == pytest.approx(v(corner.start_m), abs=0.01)
            assert c["apex_speed_mps"] == pytest.approx(v(corner.apex_m), abs=0.01)
            assert c["exit_speed_mps"] == pytest.approx(v(corner.end_m), abs=0.01)
            assert c["understeer_mean_rad"] == pytest.approx(0.01 * (j + 1))
            assert np.isnan(c["understeer_angle_mean_rad"])
            # fz rises along the lap: the peak is at the corner's end (lap distance scaled back)
            assert c["fz_max_n"] == pytest.approx([1000.0 * (i + 1) + corner.end_m * scale for i in range(4)],
                                                  abs=0.3 * scale)
            assert c["ride_height_abs_min_m"][0] == pytest.approx(0.05 - 1e-5 * corner.end_m * scale, abs=1e-5)
            # wheel j saturated exactly in corner j: for the corner's whole duration
            assert c["saturated_s"][j] == pytest.approx(c["time_s"], rel=1e-9)
            assert sum(c["saturated_s"]) == pytest.approx(c["time_s"], rel=1e-9)
            expected_time = (corner.end_m - corner.start_m) * scale / v((corner.start_m + corner.end_m) / 2)
            assert c["time_s"] == pytest.approx(expected_time, rel=0.02)


def test_sector_times_sum_to_the_lap_and_give_the_theoretical_best() -> None:
    cols, laps, ld, _, length = two_laps()
    sec = sector_times(ld, cols["t_s"], laps, length)
    assert sec.boundaries_m.tolist() == pytest.approx([0.0, length / 3, 2 * length / 3, length])
    for row, lap in zip(sec.times_s, laps, strict=True):
        assert row.sum() == pytest.approx(lap.time_s, abs=1e-9)
    # lap 1 (40 m/s mean) is quicker everywhere except where the cosine favours nothing: compare sectors
    # with the closed-form time of each third, integral of ds / v(s)
    for i, (scale, v0) in enumerate(((1.0, 40.0), (1.01, 38.0))):
        x = np.linspace(0.0, length, 300_001)
        dt = np.diff(x) * scale / (v0 + 10.0 * np.cos(2 * np.pi * (0.5 * (x[1:] + x[:-1])) / length))
        cum = np.concatenate([[0.0], np.cumsum(dt)])
        at = np.interp([length / 3, 2 * length / 3], x, cum)
        assert sec.times_s[i, :2] == pytest.approx([at[0], at[1] - at[0]], abs=2e-3)
    assert sec.best_lap == (1, 1, 1)
    assert sec.theoretical_best_s == pytest.approx(float(np.sum(np.min(sec.times_s, axis=0))))
    custom = sector_times(ld, cols["t_s"], laps, length, [100.0, 500.0, 900.0])
    assert custom.times_s.shape == (2, 4)
    for bad in ([0.0, 500.0], [600.0, 500.0], [length + 1.0]):
        with pytest.raises(ReportError, match="sector splits"):
            sector_times(ld, cols["t_s"], laps, length, bad)


def test_sample_session_corners_tables_and_summary() -> None:
    from suspension_analysis.report.analysis import analyse_bag  # noqa: PLC0415
    from suspension_analysis.report.outputs import summary_dict  # noqa: PLC0415
    from suspension_analysis.sim.track import _CORNERS  # noqa: PLC0415

    a = analyse_bag(ROOT / "bags" / "sample_lmp1" / "bag")
    assert [c.direction for c in a.track_corners] == [int(d) for d in _CORNERS[:, 3]]
    summary = json.loads(json.dumps(summary_dict(a), allow_nan=False))
    assert summary["corners"] == list(CORNER_SUFFIXES)
    assert [c["number"] for c in summary["track_corners"]] == list(range(1, 9))
    assert [r["lap"] for r in summary["corner_table"]] == [lap.number for lap in a.laps]
    assert summary["sectors"]["theoretical_best_s"] <= a.best_lap().time_s + 1e-9  # type: ignore[union-attr]
    # the apex positions for the track map: on the simulator's corner circles (within the track width)
    xy = a.corner_apex_xy()
    assert xy.shape == (8, 2)
    gap = np.hypot(xy[:, 0] - _CORNERS[:, 0], xy[:, 1] - _CORNERS[:, 1]) - _CORNERS[:, 2]
    assert np.all(np.abs(gap) < 10.0)
    page = corners_html(a) + sectors_html(a)
    assert all(f"<td class=\"l\">T{n}</td>" in page for n in range(1, 9))
    assert lap_time_text(a.best_lap().time_s) in page  # type: ignore[union-attr]
    assert page.count('<span class="best">') == 3
