"""Time against lap distance: the elapsed time of a lap at given distances and the time delta of one
lap against a reference lap (the best), as an engineer reads it on a distance plot.

The elapsed time at a distance is the linear interpolation of the lap's (distance, time) samples; the
lap distance increases with every sample the car moves forward, and samples where it does not (the car
standing, or a reversing blip inside the fused noise) are dropped so the interpolation is over a strictly
increasing distance.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from suspension_analysis.report.errors import ReportError
from suspension_analysis.report.laps import Lap

F64 = npt.NDArray[np.float64]


def lap_time_at(lap_distance_m: npt.ArrayLike, t_s: npt.ArrayLike, lap: Lap, distance_m: npt.ArrayLike) -> F64:
    """Seconds since the start of ``lap`` at each of ``distance_m`` (m from the start/finish line).

    Args:
        lap_distance_m: (N,) the session's lap distance per results row, m (NaN outside laps).
        t_s: (N,) the rows' time, s.
        lap: the lap (its rows ``[start_index, end_index)``).
        distance_m: (M,) distances to read at, m; outside ``[0, lap length]`` the result is NaN.

    Returns:
        (M,) elapsed time, s.
    """
    s = slice(lap.start_index, lap.end_index)
    d = np.asarray(lap_distance_m, np.float64)[s]
    t = np.asarray(t_s, np.float64)[s] - lap.start_s
    ok = np.isfinite(d)
    d, t = d[ok], t[ok]
    if d.size < 2:
        raise ReportError(f"lap {lap.number} has fewer than two samples with a lap distance")
    # Keep samples that move the car forward: a running maximum, strictly increasing.
    keep = np.concatenate([[True], d[1:] > np.maximum.accumulate(d)[:-1]])
    d, t = d[keep], t[keep]
    # The lap ends at its own length with its lap time (the crossing is between two samples).
    end = lap.length_m if np.isfinite(lap.length_m) and lap.length_m > d[-1] else d[-1]
    d = np.append(d, end) if end > d[-1] else d
    t = np.append(t, lap.time_s) if d.size > t.size else t
    x = np.asarray(distance_m, np.float64)
    out = np.interp(x, d, t)
    out[(x < d[0]) | (x > d[-1]) | ~np.isfinite(x)] = np.nan
    return out


def lap_grid(length_m: float, step_m: float) -> F64:
    """Lap distances 0, ``step_m``, 2 ``step_m``, … and the lap's own length last (m): the grid never
    stops short of the line nor passes it."""
    grid = np.arange(0.0, length_m, step_m)
    return grid if grid.size and grid[-1] >= length_m else np.append(grid, length_m)


def time_delta(
    lap_distance_m: npt.ArrayLike, t_s: npt.ArrayLike, lap: Lap, reference: Lap, step_m: float = 2.0
) -> tuple[F64, F64]:
    """Time delta of ``lap`` against ``reference`` along the lap: ``(distance (M,) m, delta (M,) s)``,
    positive where ``lap`` is behind (slower to that point), on a ``step_m`` grid over the shorter lap."""
    if step_m <= 0:
        raise ReportError(f"step_m must be positive, got {step_m}")
    length = float(np.nanmin([lap.length_m, reference.length_m]))
    if not np.isfinite(length) or length <= 0:
        d = np.asarray(lap_distance_m, np.float64)
        length = float(min(np.nanmax(d[lap.start_index : lap.end_index]),
                           np.nanmax(d[reference.start_index : reference.end_index])))
    grid = lap_grid(length, step_m)
    mine = lap_time_at(lap_distance_m, t_s, lap, grid)
    ref = lap_time_at(lap_distance_m, t_s, reference, grid)
    return grid, mine - ref
