"""The report's corner and sector tables, as HTML fragments (:mod:`.corners` computes the numbers).

- :func:`corners_html`: the track's corners with the best lap's numbers in each (speeds in m/s with km/h
  beside, mean understeer, peak loads, lowest absolute ride heights and time saturated per wheel), then
  the mean understeer of every lap in every corner.
- :func:`sectors_html`: sector times per lap (m:ss.sss), each sector's best highlighted, and the
  theoretical best lap (the sum of the best sectors).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from suspension_analysis.report.analysis import SessionAnalysis
from suspension_analysis.report.corners import ENTER_CURVATURE_PER_M
from suspension_analysis.report.html import fmt, table
from suspension_analysis.report.units import KMH_PER_MPS, lap_time_text

DEG = 180.0 / math.pi


def speed_cell(mps: object) -> str:
    """A table cell's speed: ``m/s (km/h)``, one decimal in m/s and none in km/h."""
    m = fmt(mps, 1)
    return m if m == "–" else f"{m} ({fmt(mps, 0, KMH_PER_MPS)})"


def _nowrap(text: str) -> str:
    return f'<span style="white-space:nowrap">{text}</span>'


def _wheels(values: Sequence[Any], digits: int, scale: float) -> str:
    """Four per-wheel values (fl, fr, rl, rr) in one cell, on one line."""
    return _nowrap(" / ".join(fmt(v, digits, scale) for v in values))


def _direction(d: int) -> str:
    return "left" if d > 0 else "right"


def corners_html(a: SessionAnalysis) -> str:
    """The corners table of the best lap and the per-lap understeer per corner ('' without corners)."""
    best = a.best_lap()
    if best is None:
        return '<p class="unavailable">No complete lap: no corners.</p>'
    if not a.track_corners:
        return ('<p class="unavailable">No corner found on the best lap (no bend tighter than '
                f"{1.0 / ENTER_CURVATURE_PER_M:.0f} m radius).</p>")
    laps: dict[int, list[dict[str, Any]]] = {int(r["lap"]): r["corners"] for r in a.corner_table}
    steer = any(math.isfinite(float(c["understeer_angle_mean_rad"])) for r in laps.values() for c in r)
    rows = []
    for corner, c in zip(a.track_corners, laps[best.number], strict=True):
        row = [
            f"T{corner.number}",
            _direction(corner.direction),
            _nowrap(f"{corner.start_m:.0f} / {corner.apex_m:.0f} / {corner.end_m:.0f}"),
            speed_cell(c["entry_speed_mps"]),
            speed_cell(c["apex_speed_mps"]),
            speed_cell(c["exit_speed_mps"]),
            speed_cell(c["min_speed_mps"]),
            fmt(c["understeer_mean_rad"], 2, DEG),
        ]
        if steer:
            row.append(fmt(c["understeer_angle_mean_rad"], 2, DEG))
        row += [
            _wheels(c["fz_max_n"], 1, 1e-3),
            _wheels(c["ride_height_abs_min_m"], 1, 1e3),
            _wheels(c["saturated_s"], 2, 1.0),
        ]
        rows.append(row)
    head = ["corner", "direction", "start / apex / end [m]", "entry [m/s (km/h)]", "apex [m/s (km/h)]",
            "exit [m/s (km/h)]", "min [m/s (km/h)]", "understeer, axle slip [deg]"]
    if steer:
        head.append("understeer angle, steer [deg]")
    head += ["peak Fz fl/fr/rl/rr [kN]", "min ride height fl/fr/rl/rr [mm]", "saturated fl/fr/rl/rr [s]"]
    best_table = table(head, rows, left=2)
    # Every lap's mean understeer per corner, the best lap highlighted.
    per_lap, cls = [], []
    for lap in a.laps:
        per_lap.append([str(lap.number), *(fmt(c["understeer_mean_rad"], 2, DEG) for c in laps[lap.number])])
        cls.append("best" if lap.number == best.number else "")
    lap_table = table(["lap", *(f"T{c.number}" for c in a.track_corners)], per_lap, cls)
    return (
        f"<p>Corners of the best lap (lap {best.number}) from the curvature of its racing line, numbered "
        "from the start/finish line; distances from the line. Understeer: front minus rear axle slip "
        "angle, time-weighted mean over the corner, + understeer in either direction.</p>"
        f'<div style="overflow-x:auto">{best_table}</div><h3>Understeer per corner and lap [deg]</h3>{lap_table}'
    )


def sectors_html(a: SessionAnalysis) -> str:
    """Sector times per lap with each sector's best highlighted and the theoretical best lap."""
    sec = a.sectors
    if sec is None or not sec.laps:
        return '<p class="unavailable">No complete lap: no sector times.</p>'
    best = sec.best_s
    lap_time = {lap.number: lap.time_s for lap in a.laps}
    best_lap = a.best_lap()
    rows, cls = [], []
    for n, times in zip(sec.laps, sec.times_s, strict=True):
        cells = [
            f'<span class="best">{lap_time_text(x)}</span>' if x == best[i] else lap_time_text(x)
            for i, x in enumerate(times)
        ]
        rows.append([str(n), *cells, lap_time_text(lap_time[n])])
        cls.append("best" if best_lap is not None and n == best_lap.number else "")
    rows.append(["theoretical best", *(lap_time_text(x) for x in best), lap_time_text(sec.theoretical_best_s)])
    cls.append("")
    b = sec.boundaries_m
    head = ["lap", *(f"S{i + 1} ({b[i]:.0f}–{b[i + 1]:.0f} m)" for i in range(b.size - 1)), "lap time"]
    return (
        f"<p>Sector boundaries on the best lap's distance; each lap's are scaled to its length. Highlighted: "
        "the best of each sector. Theoretical best: the sum of the best sectors.</p>"
        f"{table(head, rows, cls)}"
    )
