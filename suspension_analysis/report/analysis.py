"""One bag in, everything the report shows out: read, run the pipeline, find laps, per-lap numbers.

:func:`analyse_bag` is the offline door used by ``bag_to_report`` (and by the consistency test and the
bench). It calls :func:`suspension_analysis.pipeline.run_pipeline` and adds what the pipeline leaves to
the report: laps from the fused track (:mod:`.laps`), distance, and the engineer's key numbers per lap.
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.balance import BALANCE_OVERSTEER, BALANCE_UNDERSTEER
from suspension_analysis.chassis.ride_height import bottoming_runs
from suspension_analysis.chassis.vehicle import Vehicle
from suspension_analysis.fusion.geodesy import Datum
from suspension_analysis.fusion.session import FusionConfig
from suspension_analysis.io.arrays import SessionArrays
from suspension_analysis.io.contract import read_session
from suspension_analysis.pipeline import PipelineResult
from suspension_analysis.report.corners import (
    SectorTimes,
    TrackCorner,
    corner_table,
    detect_corners,
    lap_position_at,
    sector_times,
)
from suspension_analysis.report.laps import Lap, detect_laps_segments
from suspension_analysis.report.models import load_models
from suspension_analysis.report.segments import run_segments
from suspension_analysis.tyre.model import TyreModel

F64 = npt.NDArray[np.float64]

WALL_CLOCK_MIN_NS = 946_684_800_000_000_000
"""2000-01-01 in ns since 1970: earlier stamps are taken as not wall-clock time (no date shown)."""

Step = Callable[[str], None]
"""Progress callback: called with a short label when a stage starts."""


def session_name(bag: Path) -> str:
    """A readable name for the session of ``bag``: the folder (or file stem), with the parent folder
    prepended when the bag itself has a generic name (``bag``, ``rosbag2_...``, ``results_bag``)."""
    stem = bag.stem if bag.is_file() else bag.name
    generic = stem in ("bag", "results_bag", "") or stem.startswith("rosbag2_")
    return f"{bag.resolve().parent.name}/{stem}" if generic and bag.resolve().parent.name else stem


@dataclass
class SessionAnalysis:
    """Everything the report of one bag draws and writes.

    Attributes:
        bag: path of the bag. session: its input arrays. vehicle, tyre_front, tyre_rear: the models used.
        tyre_paths: the ``.tir`` files of (front, rear). result: the pipeline's output (columns at the
        IMU rate, the stages' results, summary, notes). t0_ns: first IMU stamp, ns.
        laps: complete laps. distance_m: (N,) horizontal path length since the start, m.
        lap_distance_m: (N,) distance since the start of the sample's lap, m (NaN outside laps).
        lap_numbers: key numbers per lap.
        warnings: problems reading the bag (truncation), shown as a banner. timings_s: seconds per stage.
        track_corners: the track's corners from the best lap's racing line, numbered from the
            start/finish line (empty without a lap), :func:`.corners.detect_corners`.
        corner_table: per lap, what the car did in each corner (:func:`.corners.corner_table`).
        sectors: sector times per lap (None without a lap), :func:`.corners.sector_times`.
    """

    bag: Path
    session: SessionArrays
    vehicle: Vehicle
    tyre_front: TyreModel
    tyre_rear: TyreModel
    tyre_paths: tuple[Path, Path]
    result: PipelineResult
    t0_ns: int
    laps: list[Lap]
    distance_m: F64
    lap_distance_m: F64
    lap_numbers: list[dict[str, object]]
    warnings: list[str] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)
    track_corners: list[TrackCorner] = field(default_factory=list)
    corner_table: list[dict[str, Any]] = field(default_factory=list)
    sectors: SectorTimes | None = None

    @property
    def columns(self) -> dict[str, F64]:
        """The results table (ordered: the contract's ``results.csv`` columns first)."""
        return self.result.columns

    @property
    def has_travel(self) -> bool:
        """True when the bag had ``/suspension/travel`` (potentiometer loads, transmissibility)."""
        return self.result.chassis.potentiometer is not None

    @property
    def duration_s(self) -> float:
        t = self.columns["t_s"]
        return float(t[-1] - t[0]) if t.size else 0.0

    @property
    def date_utc(self) -> str | None:
        """ISO date and time of the first IMU stamp (UTC), or None when stamps are not wall-clock."""
        if self.t0_ns < WALL_CLOCK_MIN_NS:
            return None
        return _dt.datetime.fromtimestamp(self.t0_ns / 1e9, _dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")

    def best_lap(self) -> Lap | None:
        return min(self.laps, key=lambda lap: lap.time_s) if self.laps else None

    def corner_apex_xy(self) -> F64:
        """(K, 2) ENU east, north (m) of each track corner's apex on the best lap (the corners'
        reference), for the corner numbers on the track map; (0, 2) without corners."""
        best = self.best_lap()
        if best is None or not self.track_corners:
            return np.zeros((0, 2))
        return lap_position_at(self.lap_distance_m, self.columns["x_m"], self.columns["y_m"], best,
                               [c.apex_m for c in self.track_corners])


def lap_key_numbers(
    columns: dict[str, F64], laps: list[Lap], summary: dict[str, object]
) -> list[dict[str, object]]:
    """Key numbers of each lap (per corner in the fixed order): min/max ride height (m), peak load (N),
    time in understeer / oversteer (s), peak |slip angle| (rad) and |slip ratio|, time saturated (s),
    plus the session's natural frequency per corner (Hz; the transmissibility needs the whole session)."""
    t = columns["t_s"]
    dt = np.diff(t, append=t[-1] + (float(np.median(np.diff(t))) if t.size > 1 else 0.0))
    trans = summary.get("transmissibility")
    fn = (
        [float(trans[c]["natural_frequency_hz"]) for c in CORNER_SUFFIXES]  # type: ignore[index]
        if isinstance(trans, dict)
        else [float("nan")] * 4
    )

    def per_corner(pattern: str, s: slice, how: Callable[[F64], float]) -> list[float]:
        out = []
        for c in CORNER_SUFFIXES:  # four corners
            x = columns[pattern.format(c)][s]
            x = x[np.isfinite(x)]
            out.append(how(x) if x.size else float("nan"))
        return out

    rows: list[dict[str, object]] = []
    for lap in laps:  # one dict per lap
        s = slice(lap.start_index, lap.end_index)
        bal = columns["balance"][s]
        sat = np.stack([columns[f"saturated_{c}"][s] for c in CORNER_SUFFIXES], axis=1) > 0.5
        rows.append(
            {
                "lap": lap.number,
                "start_s": lap.start_s,
                "end_s": lap.end_s,
                "time_s": lap.time_s,
                "speed_max_mps": float(np.max(columns["speed_mps"][s])),
                "ride_height_min_m": per_corner("ride_height_{}_m", s, lambda x: float(x.min())),
                "ride_height_max_m": per_corner("ride_height_{}_m", s, lambda x: float(x.max())),
                "fz_max_n": per_corner("fz_{}_n", s, lambda x: float(x.max())),
                "understeer_s": float(np.sum(dt[s][bal == BALANCE_UNDERSTEER])),
                "oversteer_s": float(np.sum(dt[s][bal == BALANCE_OVERSTEER])),
                "slip_angle_peak_rad": per_corner("slip_angle_{}_rad", s, lambda x: float(np.abs(x).max())),
                "slip_ratio_peak": per_corner("slip_ratio_{}", s, lambda x: float(np.abs(x).max())),
                "saturated_s": [float(np.sum(dt[s][sat[:, i]])) for i in range(4)],
                "natural_frequency_hz": fn,
            }
        )
    return rows


def lap_columns(n: int, laps: list[Lap]) -> F64:
    """(n,) lap number of each results row (NaN outside complete laps)."""
    out = np.full(n, np.nan)
    for lap in laps:  # one slice per lap
        out[lap.start_index : lap.end_index] = lap.number
    return out


def ride_height_warnings(a: SessionAnalysis) -> list[str]:
    """One line per ride-height point that bottoms (absolute ride height at or below the vehicle file's
    ``geometry.bottoming_ride_height_m``): how often, the lowest height, and where (time, lap, lap
    distance, position in the ENU frame)."""
    c = a.columns
    names = [f"ride_height_abs_{s}_m" for s in CORNER_SUFFIXES]
    if not all(n in c for n in names):
        return []
    threshold = a.vehicle.geometry.bottoming_ride_height_m
    runs = bottoming_runs(np.stack([c[n] for n in names], axis=1), threshold)
    lap = c.get("lap")
    lines = []
    for corner in range(4):
        mine = [r for r in runs if r.corner == corner]
        if not mine:
            continue
        w = min(mine, key=lambda r: r.worst_m)
        k = w.worst
        seconds = float(np.sum([(c["t_s"][r.end - 1] - c["t_s"][r.start]) for r in mine]))
        where = f"t {c['t_s'][k]:.2f} s"
        if lap is not None and np.isfinite(lap[k]):
            where += f", lap {int(lap[k])} at {a.lap_distance_m[k]:.0f} m"
        else:
            where += f", {a.distance_m[k]:.0f} m into the session"
        where += f", x {c['x_m'][k]:.0f} m y {c['y_m'][k]:.0f} m"
        lines.append(
            f"bottoming at {CORNER_SUFFIXES[corner]}: {len(mine)} time(s) at or below "
            f"{1000 * threshold:.1f} mm ({seconds:.2f} s), lowest {1000 * w.worst_m:.1f} mm at {where}"
        )
    return lines


def track_corners(
    columns: dict[str, F64], laps: list[Lap], lap_distance_m: F64, sector_splits_m: Sequence[float] | None = None
) -> tuple[list[TrackCorner], list[dict[str, Any]], SectorTimes | None]:
    """The corners of the best lap's racing line, every lap's numbers per corner and the sector times
    (nothing without a complete lap)."""
    if not laps:
        return [], [], None
    best = min(laps, key=lambda lap: lap.time_s)
    s = slice(best.start_index, best.end_index)
    length = best.length_m if np.isfinite(best.length_m) else float(np.nanmax(lap_distance_m[s]))
    corners = detect_corners(lap_distance_m[s], columns["vx_mps"][s], columns["vy_mps"][s], length)
    table = corner_table(columns, laps, lap_distance_m, corners, length)
    return corners, table, sector_times(lap_distance_m, columns["t_s"], laps, length, sector_splits_m)


def analyse_session(
    session: SessionArrays,
    bag: Path,
    vehicle: Vehicle,
    tyre_front: TyreModel,
    tyre_rear: TyreModel,
    tyre_paths: tuple[Path, Path],
    datum: Datum | None = None,
    smooth: bool = True,
    step: Step | None = None,
    sector_splits_m: Sequence[float] | None = None,
) -> SessionAnalysis:
    """Run the pipeline on decoded arrays (per segment between IMU gaps over 1 s, :mod:`.segments`) and
    add laps, distances, per-lap numbers, the track's corners and sector times (``sector_splits_m``: split
    points on the best lap's distance, m; None: thirds of the lap)."""
    timings: dict[str, float] = {}
    tick = time.perf_counter()
    if step:
        step("pipeline")
    result, segments = run_segments(
        session,
        vehicle,
        tyre_front,
        tyre_rear,
        fusion_config=FusionConfig(datum=datum) if datum else None,
        smooth=smooth,
    )
    timings["pipeline"] = time.perf_counter() - tick
    tick = time.perf_counter()
    if step:
        step("laps")
    cols = result.columns
    fused = result.fusion
    found = detect_laps_segments(cols["t_s"], fused.position_enu_m, fused.velocity_enu_mps,
                                 [(g.start_index, g.end_index) for g in segments])
    cols["lap"], cols["lap_distance_m"] = lap_columns(cols["t_s"].size, found.laps), found.lap_distance_m
    numbers = lap_key_numbers(cols, found.laps, result.summary)
    timings["laps"] = time.perf_counter() - tick
    tick = time.perf_counter()
    if step:
        step("corners")
    corners, table, sectors = track_corners(cols, found.laps, found.lap_distance_m, sector_splits_m)
    timings["corners"] = time.perf_counter() - tick
    return SessionAnalysis(
        bag,
        session,
        vehicle,
        tyre_front,
        tyre_rear,
        tyre_paths,
        result,
        int(session.imu.stamp_ns[0]),  # the pipeline's t_s = 0
        found.laps,
        found.distance_m,
        found.lap_distance_m,
        numbers,
        list(session.warnings),
        timings,
        corners,
        table,
        sectors,
    )


def analyse_bag(
    bag: str | Path,
    vehicle_path: str | Path | None = None,
    tyre_path: str | Path | None = None,
    datum: Datum | None = None,
    smooth: bool = True,
    step: Step | None = None,
    sector_splits_m: Sequence[float] | None = None,
) -> SessionAnalysis:
    """Read ``bag`` and analyse it (see :func:`analyse_session`).

    Raises:
        suspension_analysis.errors.SuspensionAnalysisError: any bad input (bag, vehicle file, .tir,
            too little data), each with a one-line message naming the file.
    """
    path = Path(bag)
    tick = time.perf_counter()
    if step:
        step("read")
    vehicle, tf, tr, tyre_paths = load_models(vehicle_path, tyre_path)
    session = read_session(path, potentiometers=vehicle.sensors.potentiometers, steering=vehicle.steering)
    read_s = time.perf_counter() - tick
    out = analyse_session(session, path, vehicle, tf, tr, tyre_paths, datum, smooth, step, sector_splits_m)
    out.timings_s = {"read": read_s, **out.timings_s}
    return out
