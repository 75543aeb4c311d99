"""Laps for the report: :func:`suspension_analysis.fusion.laps.detect_laps` with the report's defaults,
turned into sample ranges of the results table.

No lap beacon is in the contract, so laps come from the fused ENU track. The start/finish line is put
where the car first moves (``moving_speed_mps``, 0.5 m/s: the grid slot of a standing start, so the
first lap is timed from the start of motion, or the first sample of a flying start), perpendicular to
the direction of travel there; a lap ends each time the car crosses that line again going forwards.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.laps import StartFinishLine
from suspension_analysis.fusion.laps import detect_laps as fusion_detect_laps

F64 = npt.NDArray[np.float64]

MOVING_SPEED_MPS = 0.5
"""Speed at which the car counts as moving (the fused speed at standstill stays below 0.1 m/s)."""


@dataclass(frozen=True)
class Lap:
    """One complete lap: ``start_s``/``end_s`` in s since the first IMU stamp, ``start_index``/
    ``end_index`` the samples [start, end) of the results table inside it, ``length_m`` its path length."""

    number: int
    start_s: float
    end_s: float
    start_index: int
    end_index: int
    length_m: float = float("nan")

    @property
    def time_s(self) -> float:
        """Lap time, s."""
        return self.end_s - self.start_s


@dataclass(frozen=True)
class SessionLaps:
    """Laps of a session and the distances of each sample (N,): ``distance_m`` from the first sample,
    ``lap_distance_m`` from the start of the sample's complete lap (NaN outside complete laps)."""

    laps: list[Lap]
    distance_m: F64
    lap_distance_m: F64
    line: StartFinishLine | None


def detect_laps(
    t_s: npt.ArrayLike,
    position_enu_m: npt.ArrayLike,
    velocity_enu_mps: npt.ArrayLike,
    *,
    line: StartFinishLine | None = None,
    half_width_m: float = 25.0,
    min_lap_s: float = 15.0,
    moving_speed_mps: float = MOVING_SPEED_MPS,
) -> SessionLaps:
    """Complete laps of a session (see the module docstring).

    Args:
        t_s: (N,) s, increasing. position_enu_m: (N, 3) ENU m. velocity_enu_mps: (N, 3) ENU m/s.
        line: the start/finish line; None = through the first moving sample.
        half_width_m: half width of that line, m. min_lap_s: crossings closer than this after the
            previous one are ignored (GPS noise at the line), s.
    """
    t = np.asarray(t_s, np.float64)
    p = np.asarray(position_enu_m, np.float64)
    n = t.size
    search = p
    if line is None and n > 0:
        # The default line passes through the car's grid slot, where it stands still before the start;
        # the fused position jitters there by mm to cm, so it "crosses" the line while standing, which
        # started lap 1 seconds before the car moved (and debounced the real start). Before the first
        # moving sample the car is on the line: hold its position there for the crossing search.
        speed0 = np.hypot(*np.asarray(velocity_enu_mps, np.float64)[:, :2].T)
        if np.any(speed0 > moving_speed_mps):
            k_move = int(np.argmax(speed0 > moving_speed_mps))
            search = p.copy()
            search[:k_move] = p[k_move]
    try:
        found = fusion_detect_laps(
            t,
            search,
            line,
            velocity_enu_mps=velocity_enu_mps,
            min_lap_time_s=min_lap_s,
            half_width_m=half_width_m,
            min_speed_mps=moving_speed_mps,
        )
    except FusionError:  # the car never moves (or too few samples): no laps, distance still defined
        dist = np.zeros(n)
        if n > 1:
            dist[1:] = np.cumsum(np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1])))
        return SessionLaps([], dist, np.full(n, np.nan), line)
    start_s, end_s, length = found.lap_start_s, found.lap_end_s, found.lap_length_m
    lap_distance = np.where(
        (found.lap_of_sample >= 0) & (found.lap_of_sample < found.count), found.distance_m, np.nan
    )
    cum = found.cumulative_distance_m
    if line is None and found.crossing_t_s.size:
        # The default line passes through the first moving sample k0: the car is on it there. A crossing
        # found within a moment of k0 is that one; otherwise (rounding put the car just past the line)
        # the lap from k0 to the first crossing is added here.
        speed = np.hypot(*np.asarray(velocity_enu_mps, np.float64)[:, :2].T)
        k0 = int(np.argmax(speed > moving_speed_mps))
        first = float(found.crossing_t_s[0])
        if first - t[k0] >= min_lap_s:
            k1 = int(np.searchsorted(t, first))
            start_s = np.concatenate([[t[k0]], start_s])
            end_s = np.concatenate([[first], end_s])
            length = np.concatenate([[float(found.crossing_distance_m[0] - cum[k0])], length])
            lap_distance[k0:k1] = cum[k0:k1] - cum[k0]
    starts = np.searchsorted(t, start_s, side="left")
    ends = np.searchsorted(t, end_s, side="left")
    laps = [
        Lap(i + 1, float(a), float(b), int(i0), int(i1), float(m))
        for i, (a, b, i0, i1, m) in enumerate(zip(start_s, end_s, starts, ends, length, strict=True))
    ]
    return SessionLaps(laps, cum, lap_distance, found.line)


def detect_laps_segments(
    t_s: npt.ArrayLike,
    position_enu_m: npt.ArrayLike,
    velocity_enu_mps: npt.ArrayLike,
    bounds: list[tuple[int, int]],
    **options: float,
) -> SessionLaps:
    """:func:`detect_laps` within each segment ``bounds`` (row ranges [start, end) of the samples, in
    order, covering them all), never across a cut between segments.

    The start/finish line is the first segment's (through its first moving sample) for every segment, so
    that lap times are measured at one line; a lap is complete only between two crossings inside one
    segment (the stretch of a segment before its first crossing is no lap). Laps are numbered through
    the session; ``distance_m`` adds up over the segments (nothing is counted across a cut).
    ``options``: ``half_width_m``, ``min_lap_s``, ``moving_speed_mps`` of :func:`detect_laps`.
    """
    t = np.asarray(t_s, np.float64)
    p = np.asarray(position_enu_m, np.float64)
    v = np.asarray(velocity_enu_mps, np.float64)
    if len(bounds) <= 1:
        return detect_laps(t, p, v, **options)  # type: ignore[arg-type]
    laps: list[Lap] = []
    distance = np.zeros(t.size)
    lap_distance = np.full(t.size, np.nan)
    line: StartFinishLine | None = None
    carried = 0.0
    for a, b in bounds:  # one lap search per segment
        found = detect_laps(t[a:b], p[a:b], v[a:b], line=line, **options)  # type: ignore[arg-type]
        line = line or found.line
        for lap in found.laps:  # renumbered and re-indexed into the session's rows
            laps.append(replace(lap, number=len(laps) + 1, start_index=lap.start_index + a,
                                end_index=lap.end_index + a))
        distance[a:b] = found.distance_m + carried
        lap_distance[a:b] = found.lap_distance_m
        carried = float(distance[b - 1]) if b > a else carried
    return SessionLaps(laps, distance, lap_distance, line)
