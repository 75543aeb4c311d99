"""Laps and distance from the fused track (numpy only).

No lap beacon is in the contract, so laps come from the fused ENU track: a start/finish *gate* is put
where the car first drives faster than ``gate_speed_mps`` (the grid or the first flying pass), as a
line through that point perpendicular to the direction of travel, ``gate_half_width_m`` to each side.
A lap ends each time the car crosses the gate line again in the same direction within the half width.
The crossing time is interpolated linearly between the two samples either side of the line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Lap:
    """One lap: ``start_s``/``end_s`` in s since the first IMU stamp, ``time_s`` their difference,
    ``start_index``/``end_index`` the samples [start, end) of the results table inside it."""

    number: int
    start_s: float
    end_s: float
    start_index: int
    end_index: int

    @property
    def time_s(self) -> float:
        """Lap time, s."""
        return self.end_s - self.start_s


@dataclass(frozen=True)
class Gate:
    """The start/finish line: a point (2,) ENU m and the unit direction of travel through it (2,)."""

    point_m: F64
    direction: F64


def cumulative_distance(t_s: npt.ArrayLike, speed_mps: npt.ArrayLike) -> F64:
    """Distance travelled (N,), m, from 0: trapezoidal integral of the speed over time."""
    t = np.asarray(t_s, np.float64)
    v = np.asarray(speed_mps, np.float64)
    out = np.zeros(t.size)
    if t.size > 1:
        out[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
    return out


def find_gate(position_enu_m: npt.ArrayLike, velocity_enu_mps: npt.ArrayLike, gate_speed_mps: float = 10.0,
              moving_speed_mps: float = 0.5) -> tuple[int, Gate] | None:
    """The start/finish gate: where the car first moves (speed >= ``moving_speed_mps``: the grid slot of
    a standing start, or the first sample of a flying one), facing the direction of travel at the first
    sample faster than ``gate_speed_mps`` (a reliable heading a few metres down the road).

    Returns the index of the first moving sample and the gate, or None when the car never reaches
    ``gate_speed_mps``.
    """
    p = np.asarray(position_enu_m, np.float64)[:, :2]
    v = np.asarray(velocity_enu_mps, np.float64)[:, :2]
    speed = np.hypot(v[:, 0], v[:, 1])
    fast = np.flatnonzero(speed >= gate_speed_mps)
    if fast.size == 0:
        return None
    g = int(fast[0])
    moving = np.flatnonzero(speed[: g + 1] >= moving_speed_mps)
    g0 = int(moving[0])
    return g0, Gate(p[g0].copy(), v[g] / speed[g])


def detect_laps(
    t_s: npt.ArrayLike,
    position_enu_m: npt.ArrayLike,
    velocity_enu_mps: npt.ArrayLike,
    *,
    gate: Gate | None = None,
    gate_speed_mps: float = 10.0,
    gate_half_width_m: float = 30.0,
    min_lap_s: float = 15.0,
) -> list[Lap]:
    """Complete laps of a session (see the module docstring).

    Args:
        t_s: (N,) s, increasing. position_enu_m: (N, 3) ENU m. velocity_enu_mps: (N, 3) ENU m/s.
        gate: the start/finish line; None = found by :func:`find_gate`.
        gate_half_width_m: a crossing further than this from the gate point (sideways) is not counted.
        min_lap_s: crossings closer than this after the previous one are ignored (GPS noise at the line).

    Returns:
        Laps in order. With the gate found here the first lap starts at the first fast sample (the car
        is at the gate then); with a given gate it starts at the first crossing. The part after the
        last crossing is not a lap.
    """
    t = np.asarray(t_s, np.float64)
    p = np.asarray(position_enu_m, np.float64)[:, :2]
    if t.size < 3:
        return []
    start_index = 0
    found_here = gate is None
    if gate is None:
        found = find_gate(position_enu_m, velocity_enu_mps, gate_speed_mps)
        if found is None:
            return []
        start_index, gate = found
    normal = np.array([-gate.direction[1], gate.direction[0]])
    rel = p - gate.point_m
    along = rel @ gate.direction
    side = rel @ normal
    # Crossing forwards between samples k-1 and k: along goes from < 0 to >= 0.
    k = np.flatnonzero((along[:-1] < 0.0) & (along[1:] >= 0.0)) + 1
    frac = along[k - 1] / (along[k - 1] - along[k])
    t_cross = t[k - 1] + frac * (t[k] - t[k - 1])
    side_cross = side[k - 1] + frac * (side[k] - side[k - 1])
    ok = (np.abs(side_cross) <= gate_half_width_m) & (k > start_index)
    k, t_cross = k[ok], t_cross[ok]
    # A gate found here is where the car is at start_index: the first lap starts there. A given gate
    # is somewhere on track: the first lap starts at its first crossing.
    bounds: list[tuple[float, int]] = [(float(t[start_index]), start_index)] if found_here else []
    # Debounce: one Python step per crossing (a handful per session), not per sample.
    for tc, kc in zip(t_cross.tolist(), k.tolist(), strict=True):
        if not bounds or tc - bounds[-1][0] >= min_lap_s:
            bounds.append((tc, int(kc)))
    return [
        Lap(i + 1, bounds[i][0], bounds[i + 1][0], bounds[i][1], bounds[i + 1][1])
        for i in range(len(bounds) - 1)
    ]


def lap_distance(distance_m: F64, laps: list[Lap]) -> F64:
    """Distance since the start of the sample's lap (N,), m; NaN outside every lap."""
    out = np.full(distance_m.size, np.nan)
    for lap in laps:  # one slice per lap
        s = slice(lap.start_index, lap.end_index)
        out[s] = distance_m[s] - distance_m[lap.start_index]
    return out
