"""Racing line and laps: start/finish crossings, lap times, distance along the lap, lap comparison,
and the curve data of the track map and of the 3-D attitude view (the report draws them).

All positions are ENU (m) around the session datum; only the horizontal plane is used for the
line crossing and the distance (elevation changes add well under 0.1 % on a circuit).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension_analysis.fusion.errors import FusionError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class StartFinishLine:
    """A start/finish line segment in the ENU plane.

    Attributes:
        a_m, b_m: its end points (2,), m.
        forward: unit vector (2,) of the racing direction; a crossing counts when going along it.
    """

    a_m: FloatArray
    b_m: FloatArray
    forward: FloatArray

    @staticmethod
    def from_points(a_m: ArrayLike, b_m: ArrayLike, forward: ArrayLike | None = None) -> StartFinishLine:
        """Line from two ENU points (2,) m; ``forward`` defaults to the left normal of a -> b."""
        a = np.asarray(a_m, dtype=np.float64)[:2]
        b = np.asarray(b_m, dtype=np.float64)[:2]
        d = b - a
        if not np.all(np.isfinite(d)) or np.hypot(d[0], d[1]) < 1e-6:
            raise FusionError("start/finish line end points must be finite and distinct")
        n = np.array([-d[1], d[0]]) if forward is None else np.asarray(forward, dtype=np.float64)[:2]
        norm = np.hypot(n[0], n[1])
        if not norm > 0.0:
            raise FusionError("start/finish forward direction must be non-zero")
        return StartFinishLine(a, b, n / norm)

    @staticmethod
    def through(point_m: ArrayLike, direction: ArrayLike, half_width_m: float = 25.0) -> StartFinishLine:
        """Line through ``point_m`` perpendicular to ``direction`` (racing direction), ``half_width_m``
        either side."""
        p = np.asarray(point_m, dtype=np.float64)[:2]
        f = np.asarray(direction, dtype=np.float64)[:2]
        norm = np.hypot(f[0], f[1])
        if not norm > 0.0:
            raise FusionError("start/finish direction must be non-zero (the car must be moving)")
        f = f / norm
        side = np.array([-f[1], f[0]]) * half_width_m
        return StartFinishLine(p - side, p + side, f)


@dataclass(frozen=True)
class Laps:
    """Lap structure of a session (N samples, K crossings, L = K - 1 complete laps).

    Attributes:
        line: the start/finish line used.
        crossing_t_s: crossing times (K,), s, interpolated between samples.
        crossing_distance_m: cumulative path distance at each crossing (K,), m.
        lap_start_s, lap_end_s, lap_time_s: complete laps (L,), s.
        lap_length_m: path length of each complete lap (L,), m.
        lap_of_sample: lap index of each sample (N,): -1 before the first crossing, 0..L-1 in a
            complete lap, L after the last crossing (incomplete lap).
        distance_m: distance along the current lap (N,), m, from its start crossing (NaN before the
            first crossing).
        cumulative_distance_m: horizontal path length from the first sample (N,), m.
    """

    line: StartFinishLine
    crossing_t_s: FloatArray
    crossing_distance_m: FloatArray
    lap_start_s: FloatArray
    lap_end_s: FloatArray
    lap_time_s: FloatArray
    lap_length_m: FloatArray
    lap_of_sample: IntArray
    distance_m: FloatArray
    cumulative_distance_m: FloatArray

    @property
    def count(self) -> int:
        """Number of complete laps."""
        return int(self.lap_time_s.size)


def path_distance(position_enu_m: ArrayLike) -> FloatArray:
    """Cumulative horizontal path length (N,) m of positions (N, 3) or (N, 2)."""
    p = np.asarray(position_enu_m, dtype=np.float64)
    step = np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))
    return np.concatenate([[0.0], np.cumsum(step)])


def detect_laps(
    t_s: ArrayLike,
    position_enu_m: ArrayLike,
    line: StartFinishLine | None = None,
    *,
    velocity_enu_mps: ArrayLike | None = None,
    min_lap_time_s: float = 20.0,
    half_width_m: float = 25.0,
    min_speed_mps: float = 3.0,
) -> Laps:
    """Find the start/finish crossings and cut the session into laps.

    Args:
        t_s: sample stamps (N,), s, increasing.
        position_enu_m: fused positions (N, 3) (or (N, 2)), m ENU.
        line: the start/finish line; default the line through the first position where the car
            moves faster than ``min_speed_mps``, perpendicular to its velocity there.
        velocity_enu_mps: velocities (N, 3), m/s, for the default line (else finite differences).
        min_lap_time_s: crossings closer than this to the previous one are ignored (jitter, or the
            car stopped on the line), s.
        half_width_m: half width of the default line, m.

    A crossing between samples k and k+1 is where the signed distance along the line's forward
    normal goes from <= 0 to > 0 with the intersection inside the segment; its time is interpolated
    linearly in that distance (exact for straight motion within one sample period).
    """
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(position_enu_m, dtype=np.float64)
    if t.ndim != 1 or p.ndim != 2 or p.shape[0] != t.size or p.shape[1] < 2 or t.size < 2:
        raise FusionError(
            f"detect_laps: need t (N,) and positions (N, 2|3) with N >= 2; got {t.shape}, {p.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p[:, :2]))):
        raise FusionError("detect_laps: stamps and positions must be finite")
    if line is None:
        if velocity_enu_mps is not None:
            v = np.asarray(velocity_enu_mps, dtype=np.float64)[:, :2]
        else:
            v = np.gradient(p[:, :2], t, axis=0)
        moving = np.flatnonzero(np.hypot(v[:, 0], v[:, 1]) > min_speed_mps)
        if moving.size == 0:
            raise FusionError("detect_laps: the car never moves; cannot place a default start/finish line")
        k0 = int(moving[0])
        line = StartFinishLine.through(p[k0, :2], v[k0], half_width_m)
    rel = p[:, :2] - line.a_m
    s = rel @ line.forward
    seg = line.b_m - line.a_m
    seg_len = float(np.hypot(seg[0], seg[1]))
    d = seg / seg_len
    cand = np.flatnonzero((s[:-1] <= 0.0) & (s[1:] > 0.0))
    alpha = -s[cand] / (s[cand + 1] - s[cand])
    cross_p = rel[cand] + alpha[:, None] * (rel[cand + 1] - rel[cand])
    along = cross_p @ d
    ok = (along >= 0.0) & (along <= seg_len)
    cand, alpha = cand[ok], alpha[ok]
    tc = t[cand] + alpha * (t[cand + 1] - t[cand])
    cum = path_distance(p)
    dc = cum[cand] + alpha * (cum[cand + 1] - cum[cand])
    # Debounce: keep a crossing only if it is min_lap_time_s after the last kept one (few crossings:
    # a loop over them, not over samples).
    keep: list[int] = []
    for i, tci in enumerate(tc.tolist()):
        if not keep or tci - tc[keep[-1]] >= min_lap_time_s:
            keep.append(i)
    kk = np.asarray(keep, dtype=np.int64)
    tc, dc, cand = tc[kk], dc[kk], cand[kk]
    n_cross = tc.size
    # Sample j belongs to the lap started by the last crossing at or before it.
    lap_of = np.searchsorted(tc, t, side="right").astype(np.int64) - 1
    distance = np.full(t.size, np.nan)
    inside = lap_of >= 0
    distance[inside] = cum[inside] - dc[lap_of[inside]]
    return Laps(
        line=line,
        crossing_t_s=tc,
        crossing_distance_m=dc,
        lap_start_s=tc[:-1] if n_cross > 1 else np.zeros(0),
        lap_end_s=tc[1:] if n_cross > 1 else np.zeros(0),
        lap_time_s=np.diff(tc) if n_cross > 1 else np.zeros(0),
        lap_length_m=np.diff(dc) if n_cross > 1 else np.zeros(0),
        lap_of_sample=lap_of,
        distance_m=distance,
        cumulative_distance_m=cum,
    )


@dataclass(frozen=True)
class LapComparison:
    """Two laps on a common distance grid (M,).

    Attributes:
        distance_m: grid from 0 to the shorter lap's length, m.
        time_a_s, time_b_s: elapsed time since each lap's start at each distance, s.
        delta_time_s: ``time_b - time_a`` (positive: lap b is behind), s.
        values: for each channel given, ``(a, b)`` arrays (M,) interpolated at the grid.
    """

    lap_a: int
    lap_b: int
    distance_m: FloatArray
    time_a_s: FloatArray
    time_b_s: FloatArray
    delta_time_s: FloatArray
    values: dict[str, tuple[FloatArray, FloatArray]]


def _lap_by_distance(
    laps: Laps, t: FloatArray, lap: int, grid: FloatArray, channels: dict[str, FloatArray]
) -> tuple[FloatArray, dict[str, FloatArray]]:
    sel = laps.lap_of_sample == lap
    d = laps.distance_m[sel]
    # Distance is non-decreasing along a lap; np.interp needs increasing abscissae: drop repeats
    # (the car standing still), keeping the first sample of each.
    keep = np.concatenate([[True], np.diff(d) > 0.0])
    d = d[keep]
    # Add the exact start crossing (distance 0, time of the crossing).
    time = (
        np.interp(grid, np.concatenate([[0.0], d]), np.concatenate([[laps.lap_start_s[lap]], t[sel][keep]]))
        - laps.lap_start_s[lap]
    )
    out = {
        name: np.interp(grid, d, np.asarray(val, dtype=np.float64)[sel][keep])
        for name, val in channels.items()
    }
    return time, out


def compare_laps(
    laps: Laps,
    t_s: ArrayLike,
    lap_a: int,
    lap_b: int,
    *,
    step_m: float = 1.0,
    channels: dict[str, ArrayLike] | None = None,
) -> LapComparison:
    """Compare complete laps ``lap_a`` and ``lap_b`` by distance along the lap.

    ``channels`` maps names to per-sample arrays (N,) (speed, lateral acceleration, ...), returned for
    both laps on the same distance grid (step ``step_m`` m).
    """
    if not (0 <= lap_a < laps.count and 0 <= lap_b < laps.count):
        raise FusionError(f"compare_laps: laps {lap_a}, {lap_b} not among the {laps.count} complete laps")
    if not step_m > 0.0:
        raise FusionError("compare_laps: step_m must be > 0")
    t = np.asarray(t_s, dtype=np.float64)
    ch = {k: np.asarray(v, dtype=np.float64) for k, v in (channels or {}).items()}
    length = float(min(laps.lap_length_m[lap_a], laps.lap_length_m[lap_b]))
    grid = np.arange(0.0, length, step_m)
    ta, va = _lap_by_distance(laps, t, lap_a, grid, ch)
    tb, vb = _lap_by_distance(laps, t, lap_b, grid, ch)
    return LapComparison(lap_a, lap_b, grid, ta, tb, tb - ta, {k: (va[k], vb[k]) for k in ch})


@dataclass(frozen=True)
class TrackMap:
    """Curve data of the track map coloured by speed.

    Attributes:
        x_m, y_m: path (M,), ENU east/north, m.
        speed_mps: speed at each point (M,), m/s.
        segments_m: consecutive point pairs (M-1, 2, 2) for a line collection.
        segment_speed_mps: mean speed of each segment (M-1,), m/s (the colour).
        speed_range_mps: (min, max) of the speed, for a colour bar.
        line_m: start/finish line end points (2, 2), m, or None.
    """

    x_m: FloatArray
    y_m: FloatArray
    speed_mps: FloatArray
    segments_m: FloatArray
    segment_speed_mps: FloatArray
    speed_range_mps: tuple[float, float]
    line_m: FloatArray | None


def track_map(
    position_enu_m: ArrayLike,
    speed_mps: ArrayLike,
    laps: Laps | None = None,
    lap: int | None = None,
    *,
    max_points: int = 5000,
) -> TrackMap:
    """Track map data of the whole session, or of one complete ``lap`` (needs ``laps``), decimated to
    at most ``max_points`` points."""
    p = np.asarray(position_enu_m, dtype=np.float64)
    v = np.asarray(speed_mps, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] != v.size:
        raise FusionError("track_map: positions (N, 2|3) and speeds (N,) must match")
    sel = np.ones(v.size, dtype=bool)
    if lap is not None:
        if laps is None or not 0 <= lap < laps.count:
            raise FusionError(f"track_map: lap {lap} is not a complete lap")
        sel = laps.lap_of_sample == lap
    idx = np.flatnonzero(sel)
    if idx.size > max_points:
        idx = idx[np.linspace(0, idx.size - 1, max_points).astype(np.int64)]
    x, y, s = p[idx, 0], p[idx, 1], v[idx]
    pts = np.stack([x, y], axis=1)
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    line = None if laps is None else np.stack([laps.line.a_m, laps.line.b_m])
    rng = (float(np.min(s)), float(np.max(s))) if s.size else (0.0, 0.0)
    return TrackMap(x, y, s, segs, 0.5 * (s[:-1] + s[1:]), rng, line)


@dataclass(frozen=True)
class AttitudeView:
    """Curve data of the 3-D chassis attitude view along a lap (M poses).

    Attributes:
        distance_m: distance along the lap of each pose (M,), m.
        position_m: pose positions (M, 3), ENU m.
        axes: body axes in ENU (M, 3, 3); ``axes[:, :, 0]`` is the forward direction etc.
        roll_rad, pitch_rad, yaw_rad: the true angles at the poses (M,), rad.
        box_vertices_m: chassis box corners (M, 8, 3) ENU, drawn with roll and pitch multiplied by
            ``exaggeration`` (a race car rolls 1-2 deg: invisible at scale 1).
        box_edges: vertex index pairs (12, 2) forming the box edges.
        path_m: the lap's path (K, 3) for context.
    """

    distance_m: FloatArray
    position_m: FloatArray
    axes: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray
    box_vertices_m: FloatArray
    box_edges: IntArray
    path_m: FloatArray


_BOX_EDGES = np.array(
    [[0, 1], [1, 3], [3, 2], [2, 0], [4, 5], [5, 7], [7, 6], [6, 4], [0, 4], [1, 5], [2, 6], [3, 7]],
    dtype=np.int64,
)


def attitude_view(
    laps: Laps,
    lap: int,
    position_enu_m: ArrayLike,
    quaternion_xyzw: ArrayLike,
    *,
    spacing_m: float = 100.0,
    box_m: tuple[float, float, float] = (4.65, 1.9, 1.05),
    scale: float = 8.0,
    exaggeration: float = 5.0,
) -> AttitudeView:
    """Poses every ``spacing_m`` along complete lap ``lap``: positions, body axes, angles and a
    chassis box (length, width, height ``box_m`` m, drawn ``scale`` times larger so it shows on a
    track-sized plot) with roll and pitch exaggerated by ``exaggeration``."""
    if not 0 <= lap < laps.count:
        raise FusionError(f"attitude_view: lap {lap} is not a complete lap")
    p = np.asarray(position_enu_m, dtype=np.float64)
    q = np.asarray(quaternion_xyzw, dtype=np.float64)
    sel = np.flatnonzero(laps.lap_of_sample == lap)
    d = laps.distance_m[sel]
    targets = np.arange(0.0, float(laps.lap_length_m[lap]), spacing_m)
    k = sel[np.clip(np.searchsorted(d, targets), 0, sel.size - 1)]
    from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
    rot = Rotation.from_quat(q[k])
    ypr = rot.as_euler("ZYX")
    yaw, pitch, roll = ypr[:, 0], ypr[:, 1], ypr[:, 2]
    shown = Rotation.from_euler("ZYX", np.stack([yaw, exaggeration * pitch, exaggeration * roll], axis=1))
    lx, ly, lz = (0.5 * scale * c for c in box_m)
    corners = np.array([[sx * lx, sy * ly, sz * lz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    # corners order: index = 4*ix + 2*iy + iz over (-,+); edges above follow that order.
    mats = shown.as_matrix()
    verts = p[k][:, None, :] + np.einsum("mij,vj->mvi", mats, corners)
    return AttitudeView(
        distance_m=d[np.clip(np.searchsorted(d, targets), 0, sel.size - 1)],
        position_m=p[k],
        axes=rot.as_matrix(),
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        box_vertices_m=verts,
        box_edges=_BOX_EDGES.copy(),
        path_m=p[sel],
    )


class PathDecimator:
    """Bounded racing-line buffer for the live node: keeps a point when it is at least ``spacing_m``
    from the previous kept one, at most ``max_points`` (oldest dropped)."""

    def __init__(self, spacing_m: float = 2.0, max_points: int = 5000) -> None:
        if not (spacing_m > 0.0 and max_points > 1):
            raise FusionError("PathDecimator: spacing_m must be > 0 and max_points > 1")
        self.spacing_m = spacing_m
        self._points: deque[tuple[float, float, float, float]] = deque(maxlen=max_points)

    def add(self, t_s: float, position_m: ArrayLike) -> bool:
        """Offer a position (3,) m at ``t_s``; True when kept."""
        p = np.asarray(position_m, dtype=np.float64).reshape(-1)
        if p.size != 3 or not np.all(np.isfinite(p)):
            return False
        if self._points:
            _, x, y, z = self._points[-1]
            if (p[0] - x) ** 2 + (p[1] - y) ** 2 + (p[2] - z) ** 2 < self.spacing_m**2:
                return False
        self._points.append((float(t_s), float(p[0]), float(p[1]), float(p[2])))
        return True

    def points(self) -> tuple[FloatArray, FloatArray]:
        """Kept stamps (K,) s and positions (K, 3) m."""
        if not self._points:
            return np.zeros(0), np.zeros((0, 3))
        a = np.array(self._points)
        return a[:, 0], a[:, 1:4]

    def __len__(self) -> int:
        return len(self._points)
