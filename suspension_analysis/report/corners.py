"""Corners of the track, numbered from the racing line, and what the car did in each of them.

Detection (:func:`detect_corners`) works on the reference lap (the best) against lap distance:

1. Path curvature ``kappa = d(course)/ds`` on a uniform ``step_m`` grid, the course being the direction
   of the fused ENU velocity ``atan2(v_north, v_east)`` (the tangent of the racing line: unlike the yaw
   rate over speed it does not move with the body slip angle), unwrapped and interpolated over lap
   distance.
2. Smoothed with a Gaussian of ``smooth_m`` standard deviation (periodic: the lap is a closed loop), so
   that the fused track's noise and a steering correction do not split a corner.
3. Hysteresis on ``|kappa|``: a corner starts where it rises above ``enter_curvature_per_m`` and extends
   to where it falls below ``exit_curvature_per_m`` on either side, so a corner's curvature may dip
   between the two without ending it.
4. Consecutive corners of the same direction closer than ``merge_gap_m`` are one corner (a double apex);
   corners turning through less than ``min_turn_rad`` are dropped (a kink taken flat, or noise).

Direction is the sign of the heading change over the corner (+1 left); the apex is the point of peak
smoothed curvature; corners are numbered by their start in driving order from the start/finish line. A
corner running over the line (entered before it, left after it) has ``start_m > end_m`` and is the last.

Per-lap numbers (:func:`corner_table`): each lap's samples are put on the reference lap's distance
(``d * L_ref / L_lap``, so that laps on slightly different lines meet the corners at the same place on
track) and into corners by :func:`corner_index`. Sector times (:func:`sector_times`) are read off the
time-at-distance of :mod:`.delta` at split points on the same scaled distance.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.report.delta import lap_time_at
from suspension_analysis.report.errors import ReportError
from suspension_analysis.report.laps import Lap

F64 = npt.NDArray[np.float64]

STEP_M = 1.0
"""Grid of the curvature, m."""
SMOOTH_M = 8.0
"""Gaussian smoothing of the curvature (standard deviation), m: removes the fused track's noise and
steering corrections while keeping a 25 m hairpin (80 m of arc) and the halves of a chicane apart."""
ENTER_CURVATURE_PER_M = 1.0 / 400.0
"""A corner starts above this curvature (radius 400 m): every bend a car brakes or lifts for, and the
fast sweepers an LMP1 takes flat (150-190 m radius on the simulator's circuit), but not the drift of
the racing line across the road on a straight (curvature ~1e-4 /m)."""
EXIT_CURVATURE_PER_M = 1.0 / 800.0
"""A corner ends below this curvature (radius 800 m): half the entry threshold, so the corner includes
the transition curves at both ends and a corner does not flicker in and out on its threshold."""
MERGE_GAP_M = 40.0
"""Same-direction corners with less than this between them are one (a double apex), m."""
MIN_TURN_RAD = float(np.radians(15.0))
"""Corners turning the car through less than this are not counted (a kink taken flat), rad."""
SPEED_MIN_MPS = 2.0
"""Samples slower than this have no usable course (the direction of a near-zero velocity)."""


@dataclass(frozen=True)
class TrackCorner:
    """One corner of the track, in lap distance from the start/finish line (m).

    Attributes:
        number: 1, 2, … in driving order from the start/finish line.
        start_m, apex_m, end_m: lap distance of the corner's entry, apex (peak curvature) and exit, m;
            ``start_m > end_m`` for a corner over the start/finish line.
        direction: +1 a left-hand corner (turning towards +y of the body, ISO 8855), -1 a right-hander.
    """

    number: int
    start_m: float
    apex_m: float
    end_m: float
    direction: int

    def as_dict(self) -> dict[str, float | int]:
        """``{number, start_m, apex_m, end_m, direction}`` (``summary.json`` ``track_corners``)."""
        return {"number": self.number, "start_m": self.start_m, "apex_m": self.apex_m, "end_m": self.end_m,
                "direction": self.direction}


def _forward(d: F64) -> npt.NDArray[np.bool_]:
    """Samples that move the car forward along ``d`` (finite, strictly above the running maximum)."""
    ok = np.isfinite(d)
    run = np.maximum.accumulate(np.where(ok, d, -np.inf))
    keep = ok.copy()
    keep[1:] &= d[1:] > run[:-1]
    return keep


def lap_curvature(
    lap_distance_m: npt.ArrayLike,
    vx_mps: npt.ArrayLike,
    vy_mps: npt.ArrayLike,
    length_m: float | None = None,
    step_m: float = STEP_M,
    smooth_m: float = SMOOTH_M,
) -> tuple[F64, F64]:
    """Smoothed path curvature of one lap: ``(grid (M,) m, curvature (M,) 1/m, positive turning left)``.

    Args:
        lap_distance_m: (N,) the lap's samples' distance from the start/finish line, m.
        vx_mps, vy_mps: (N,) fused ENU velocity east and north, m/s.
        length_m: the lap length, m (None: the last distance).
        step_m: grid step, m. smooth_m: Gaussian standard deviation, m (0: none).
    """
    d = np.asarray(lap_distance_m, np.float64)
    vx = np.asarray(vx_mps, np.float64)
    vy = np.asarray(vy_mps, np.float64)
    if not d.shape == vx.shape == vy.shape or d.ndim != 1:
        raise ReportError("lap_curvature: distance and velocity must be equal-length 1-D arrays")
    if step_m <= 0 or smooth_m < 0:
        raise ReportError(f"lap_curvature: step_m must be > 0 and smooth_m >= 0, got {step_m}, {smooth_m}")
    keep = _forward(d) & (np.hypot(vx, vy) > SPEED_MIN_MPS)
    d, vx, vy = d[keep], vx[keep], vy[keep]
    if d.size < 4:
        raise ReportError("lap_curvature: fewer than four moving samples in the lap")
    length = float(d[-1]) if length_m is None or not np.isfinite(length_m) else float(length_m)
    grid = np.arange(0.0, length, step_m)
    course = np.unwrap(np.arctan2(vy, vx))
    # kappa = d(course)/ds; the lap is closed, so the grid's ends are neighbours for the smoothing.
    kappa = np.gradient(np.interp(grid, d, course), step_m)
    if smooth_m > 0:
        kappa = gaussian_filter1d(kappa, smooth_m / step_m, mode="wrap")
    return grid, kappa


def _runs(mask: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Start and end (exclusive) indices of the True runs of a 1-D mask."""
    e = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(e == 1), np.flatnonzero(e == -1)


def corners_from_curvature(
    grid_m: npt.ArrayLike,
    curvature_per_m: npt.ArrayLike,
    enter_curvature_per_m: float = ENTER_CURVATURE_PER_M,
    exit_curvature_per_m: float = EXIT_CURVATURE_PER_M,
    merge_gap_m: float = MERGE_GAP_M,
    min_turn_rad: float = MIN_TURN_RAD,
) -> list[TrackCorner]:
    """Corners of a closed lap from its curvature on a uniform grid (steps 3 and 4 of the module doc).

    Args:
        grid_m: (M,) uniform lap distance, m, from 0. curvature_per_m: (M,) smoothed curvature, 1/m.
    """
    g = np.asarray(grid_m, np.float64)
    k = np.asarray(curvature_per_m, np.float64)
    if g.ndim != 1 or g.shape != k.shape or g.size < 4:
        raise ReportError("corners_from_curvature: grid and curvature must be equal-length 1-D arrays (>= 4)")
    if not 0 < exit_curvature_per_m <= enter_curvature_per_m:
        raise ReportError("corners_from_curvature: need 0 < exit_curvature_per_m <= enter_curvature_per_m")
    step = float(g[1] - g[0])
    n = g.size
    length = float(g[-1] + step)
    above = np.abs(k) >= exit_curvature_per_m
    if not np.any(np.abs(k) >= enter_curvature_per_m):
        return []
    # Work on the lap rotated to start at a sample below the exit threshold, so that no run is cut by
    # the start/finish line; indices are mapped back modulo n at the end.
    shift = int(np.argmin(above)) if not above.all() else 0
    ka = np.roll(k, -shift)
    starts, ends = _runs(np.roll(above, -shift))
    # Hysteresis: a run counts only if it reaches the entry threshold somewhere.
    cum_enter = np.concatenate([[0], np.cumsum(np.abs(ka) >= enter_curvature_per_m)])
    hit = cum_enter[ends] > cum_enter[starts]
    # Each run split where the curvature changes sign (left into right with no straight between: the
    # halves of a chicane are two corners).
    sign = np.sign(ka)
    flips = np.flatnonzero(sign[1:] != sign[:-1]) + 1
    pieces_s, pieces_e = [], []
    for s, e in zip(starts[hit], ends[hit], strict=True):  # one iteration per corner, not per sample
        cut = flips[(flips > s) & (flips < e)]
        bounds = np.concatenate([[s], cut, [e]])
        pieces_s.extend(bounds[:-1].tolist())
        pieces_e.extend(bounds[1:].tolist())
    cum_k = np.concatenate([[0.0], np.cumsum(ka) * step])
    pieces = [(s, e, float(cum_k[e] - cum_k[s])) for s, e in zip(pieces_s, pieces_e, strict=True)]
    # Pieces without an entry-threshold sample (the low tail of a chicane half) join their neighbour
    # of the same direction or are dropped by the turn threshold below.
    merged: list[tuple[int, int, float]] = []
    for s, e, turn in pieces:  # one iteration per corner piece
        if merged and np.sign(turn) == np.sign(merged[-1][2]) and (s - merged[-1][1]) * step < merge_gap_m:
            ps, _, pt = merged.pop()
            merged.append((ps, e, float(cum_k[e] - cum_k[ps])))
        else:
            merged.append((s, e, turn))
    # The first and last corner meet over the line when the rotation put a gap of less than merge_gap_m
    # between them there.
    if (len(merged) > 1 and np.sign(merged[0][2]) == np.sign(merged[-1][2])
            and (merged[0][0] + n - merged[-1][1]) * step < merge_gap_m):
        s_last, _, _ = merged.pop()
        _, e0, _ = merged.pop(0)
        merged.append((s_last, e0 + n, float(cum_k[n] - cum_k[s_last] + cum_k[e0])))
    out = []
    for s, e, turn in merged:  # one iteration per corner
        if abs(turn) < min_turn_rad:
            continue
        idx = np.arange(s, e) % n
        seg = ka[idx]
        if not np.any(np.abs(seg) >= enter_curvature_per_m):
            continue
        apex = int(idx[int(np.argmax(np.abs(seg)))])
        out.append(((s + shift) % n, (apex + shift) % n, (e - 1 + shift) % n + 1, int(np.sign(turn))))
    out.sort(key=lambda c: c[0])
    return [
        TrackCorner(i + 1, float(g[s]), float(g[a]), float(min(g[e - 1] + step, length)), d)
        for i, (s, a, e, d) in enumerate(out)
    ]


def detect_corners(
    lap_distance_m: npt.ArrayLike,
    vx_mps: npt.ArrayLike,
    vy_mps: npt.ArrayLike,
    length_m: float | None = None,
    *,
    step_m: float = STEP_M,
    smooth_m: float = SMOOTH_M,
    enter_curvature_per_m: float = ENTER_CURVATURE_PER_M,
    exit_curvature_per_m: float = EXIT_CURVATURE_PER_M,
    merge_gap_m: float = MERGE_GAP_M,
    min_turn_rad: float = MIN_TURN_RAD,
) -> list[TrackCorner]:
    """Corners of one lap (the module docstring's method), numbered from the start/finish line.

    Args:
        lap_distance_m: (N,) distance of the lap's samples from the line, m. vx_mps, vy_mps: (N,) fused
            ENU velocity (east, north), m/s. length_m: the lap length, m (None: the last distance).
        The rest: the thresholds of the module constants of the same names.
    """
    grid, kappa = lap_curvature(lap_distance_m, vx_mps, vy_mps, length_m, step_m, smooth_m)
    return corners_from_curvature(grid, kappa, enter_curvature_per_m, exit_curvature_per_m, merge_gap_m,
                                  min_turn_rad)


def corner_index(lap_distance_m: npt.ArrayLike, corners: Sequence[TrackCorner]) -> npt.NDArray[np.intp]:
    """(N,) index into ``corners`` of each lap distance (m), -1 outside every corner (and for NaN).

    ``corners`` are in order of ``start_m`` and do not overlap (as :func:`detect_corners` returns them);
    a corner with ``start_m > end_m`` (over the start/finish line) must be the last.
    """
    d = np.asarray(lap_distance_m, np.float64)
    out = np.full(d.shape, -1, np.intp)
    if not corners:
        return out
    starts = np.array([c.start_m for c in corners])
    ends = np.array([c.end_m for c in corners])
    ok = np.isfinite(d)
    j = np.searchsorted(starts, np.where(ok, d, -np.inf), side="right") - 1
    jj = np.clip(j, 0, len(corners) - 1)
    wraps = starts[jj] > ends[jj]
    inside = ok & (j >= 0) & ((d < ends[jj]) | wraps)
    out[inside] = j[inside]
    last = corners[-1]
    if last.start_m > last.end_m:  # the part of the last corner after the line
        out[ok & (d < last.end_m) & (out < 0)] = len(corners) - 1
    return out


def lap_position_at(
    lap_distance_m: npt.ArrayLike, x_m: npt.ArrayLike, y_m: npt.ArrayLike, lap: Lap, distance_m: npt.ArrayLike
) -> F64:
    """(M, 2) ENU east, north (m) of ``lap`` at lap distances ``distance_m`` (m; NaN outside the lap):
    where to draw a corner's number on the track map (its apex on the reference lap)."""
    s = slice(lap.start_index, lap.end_index)
    d = np.asarray(lap_distance_m, np.float64)[s]
    keep = _forward(d)
    x = np.asarray(distance_m, np.float64)
    out = np.full((x.size, 2), np.nan)
    if keep.sum() < 2:
        return out
    d = d[keep]
    inside = (x >= d[0]) & (x <= d[-1])
    for j, col in enumerate((x_m, y_m)):
        out[inside, j] = np.interp(x[inside], d, np.asarray(col, np.float64)[s][keep])
    return out


def _on_reference(lap_distance_m: F64, lap: Lap, reference_length_m: float) -> F64:
    """The lap's distances scaled onto the reference lap's length (NaN outside the lap)."""
    d = lap_distance_m[lap.start_index : lap.end_index]
    if np.isfinite(lap.length_m) and lap.length_m > 0 and np.isfinite(reference_length_m):
        return d * (reference_length_m / lap.length_m)
    return d


def _time_weights(t: F64) -> F64:
    """Sample durations ``dt`` (the last one repeats the median step), s."""
    if t.size < 2:
        return np.ones_like(t)
    return np.diff(t, append=t[-1] + float(np.median(np.diff(t))))


def _at(x: F64, d: F64, v: F64) -> list[float]:
    """``v`` linearly interpolated at the distances ``x`` over the forward-moving samples (NaN outside)."""
    keep = _forward(d) & np.isfinite(v)
    if keep.sum() < 2:
        return [float("nan")] * x.size
    dk, vk = d[keep], v[keep]
    return np.where((dk[0] <= x) & (x <= dk[-1]), np.interp(x, dk, vk), np.nan).tolist()  # type: ignore[no-any-return]


def _mean(x: F64, dt: F64, m: npt.NDArray[np.bool_]) -> float:
    """Time-weighted mean of ``x`` over the samples ``m`` (NaN samples left out; NaN when none)."""
    w = m & np.isfinite(x)
    total = float(np.sum(dt[w]))
    return float(np.sum(dt[w] * x[w]) / total) if total > 0 else float("nan")


def _per_wheel(x: F64, how: Callable[[F64], Any]) -> list[float]:
    """``how`` (max or min) of each column of (M, 4) ``x`` over its finite values (NaN when none)."""
    fin = np.isfinite(x)
    return [float(how(x[fin[:, i], i])) if fin[:, i].any() else float("nan") for i in range(4)]


def corner_table(
    columns: dict[str, F64],
    laps: Sequence[Lap],
    lap_distance_m: npt.ArrayLike,
    corners: Sequence[TrackCorner],
    reference_length_m: float,
) -> list[dict[str, Any]]:
    """Per lap, per corner: what the car did there (``summary.json`` ``corner_table``).

    Args:
        columns: the results table (``t_s``, ``speed_mps``, ``understeer_rad``, ``fz_*_n``,
            ``ride_height_abs_*_m``, ``saturated_*``; ``understeer_angle_rad`` when present).
        laps: the laps. lap_distance_m: (N,) the session's lap distance, m.
        corners: the track's corners (on the reference lap's distance).
        reference_length_m: the reference lap's length, m (each lap is scaled onto it).

    Returns:
        One ``{"lap": n, "corners": [...]}`` per lap; per corner ``number``, ``time_s`` (s in the corner),
        ``entry_speed_mps``/``apex_speed_mps``/``exit_speed_mps`` (at start/apex/end), ``min_speed_mps``,
        ``understeer_mean_rad`` (time-weighted mean of ``understeer_rad``), ``understeer_angle_mean_rad``
        (of ``understeer_angle_rad``, NaN without a steering angle), and per wheel (fl, fr, rl, rr)
        ``fz_max_n``, ``ride_height_abs_min_m``, ``saturated_s``.
    """
    ld = np.asarray(lap_distance_m, np.float64)
    t_all = columns["t_s"]
    steer_angle = columns.get("understeer_angle_rad")
    rows: list[dict[str, Any]] = []
    for lap in laps:  # one iteration per lap
        s = slice(lap.start_index, lap.end_index)
        d = _on_reference(ld, lap, reference_length_m)
        k = corner_index(d, corners)
        t = t_all[s]
        dt = _time_weights(t)
        speed = columns["speed_mps"][s]
        us = columns["understeer_rad"][s]
        ua = steer_angle[s] if steer_angle is not None else np.full(t.size, np.nan)
        fz = np.stack([columns[f"fz_{c}_n"][s] for c in CORNER_SUFFIXES], axis=1)
        rh = np.stack([columns[f"ride_height_abs_{c}_m"][s] for c in CORNER_SUFFIXES], axis=1)
        sat = np.stack([columns[f"saturated_{c}"][s] for c in CORNER_SUFFIXES], axis=1) > 0.5
        # speeds at every corner's start, apex and end in one interpolation per lap
        at = np.array(_at(np.array([(c.start_m, c.apex_m, c.end_m) for c in corners], np.float64).reshape(-1),
                          d, speed)).reshape(-1, 3).tolist()
        out = []
        for j, corner in enumerate(corners):  # one iteration per corner, not per sample
            m = k == j
            out.append(
                {
                    "number": corner.number,
                    "time_s": float(np.sum(dt[m])),
                    "entry_speed_mps": at[j][0],
                    "apex_speed_mps": at[j][1],
                    "exit_speed_mps": at[j][2],
                    "min_speed_mps": float(np.min(speed[m])) if m.any() else float("nan"),
                    "understeer_mean_rad": _mean(us, dt, m),
                    "understeer_angle_mean_rad": _mean(ua, dt, m),
                    "fz_max_n": _per_wheel(fz[m], np.max),
                    "ride_height_abs_min_m": _per_wheel(rh[m], np.min),
                    "saturated_s": [float(np.sum(dt[m & sat[:, i]])) for i in range(4)],
                }
            )
        rows.append({"lap": lap.number, "corners": out})
    return rows


@dataclass(frozen=True)
class SectorTimes:
    """Sector times of every lap.

    Attributes:
        boundaries_m: (S+1,) sector boundaries on the reference lap's distance, m: 0, the splits, the
            reference lap's length.
        laps: (L,) lap numbers. times_s: (L, S) sector times, s (each row sums to the lap time).
    """

    boundaries_m: F64
    laps: tuple[int, ...]
    times_s: F64

    @property
    def best_s(self) -> F64:
        """(S,) the best time of each sector over the laps, s."""
        return np.nanmin(self.times_s, axis=0) if self.times_s.size else np.full(self.boundaries_m.size - 1,
                                                                                 np.nan)

    @property
    def best_lap(self) -> tuple[int, ...]:
        """(S,) the lap that set each sector's best."""
        if not self.times_s.size:
            return ()
        return tuple(self.laps[int(i)] for i in np.nanargmin(self.times_s, axis=0))

    @property
    def theoretical_best_s(self) -> float:
        """The sum of the best sectors, s (the lap the car showed it can do)."""
        return float(np.sum(self.best_s))

    def as_dict(self) -> dict[str, object]:
        """``summary.json`` ``sectors``."""
        return {
            "boundaries_m": [float(x) for x in self.boundaries_m],
            "laps": [{"lap": n, "times_s": [float(x) for x in row]}
                     for n, row in zip(self.laps, self.times_s, strict=True)],
            "best_s": [float(x) for x in self.best_s],
            "best_lap": list(self.best_lap),
            "theoretical_best_s": self.theoretical_best_s,
        }


def sector_times(
    lap_distance_m: npt.ArrayLike,
    t_s: npt.ArrayLike,
    laps: Sequence[Lap],
    reference_length_m: float,
    splits_m: Sequence[float] | None = None,
) -> SectorTimes:
    """Sector times of each lap.

    Args:
        lap_distance_m: (N,) the session's lap distance, m. t_s: (N,) time, s. laps: the laps.
        reference_length_m: the reference lap's length, m; each lap's splits are scaled to its length.
        splits_m: the split points on the reference lap's distance, m, increasing inside
            ``(0, reference_length_m)``; None: two splits at the thirds of the lap (three sectors).
    """
    length = float(reference_length_m)
    if not np.isfinite(length) or length <= 0:
        raise ReportError(f"sector times need a positive reference lap length, got {length}")
    splits = np.array([length / 3.0, 2.0 * length / 3.0] if splits_m is None else list(splits_m), np.float64)
    if splits.ndim != 1 or np.any(~np.isfinite(splits)) or np.any(splits <= 0) or np.any(splits >= length) \
            or np.any(np.diff(splits) <= 0):
        raise ReportError(f"sector splits must increase strictly inside (0, {length:.0f}) m, got "
                          f"{', '.join(f'{x:g}' for x in splits)}")
    bounds = np.concatenate([[0.0], splits, [length]])
    times = np.full((len(laps), splits.size + 1), np.nan)
    for i, lap in enumerate(laps):  # one iteration per lap
        scale = lap.length_m / length if np.isfinite(lap.length_m) and lap.length_m > 0 else 1.0
        at = lap_time_at(lap_distance_m, t_s, lap, splits * scale)
        times[i] = np.diff(np.concatenate([[0.0], at, [lap.time_s]]))
    return SectorTimes(bounds, tuple(lap.number for lap in laps), times)
