"""A session cut at its long IMU gaps, each segment through the pipeline, the results joined.

An IMU gap up to :data:`~suspension_analysis.io.intake.SPLIT_GAP_S` (1 s) is bridged inside one
pipeline run: the filters integrate over the real step and the results table has no rows in the gap.
A longer gap leaves nothing to integrate over (dead reckoning through seconds without an IMU is not
a measurement), so :func:`run_segments` cuts the session there
(:func:`~suspension_analysis.io.intake.split_session`), runs
:func:`~suspension_analysis.pipeline.run_pipeline` on each segment in one ENU frame (the datum of the
first valid fix of the whole session, unless one is configured) and joins the per-sample results in
time order, with ``t_s`` from the first IMU stamp of the whole session. Laps are found per segment
(:func:`suspension_analysis.report.laps.detect_laps_segments`), never across a cut. The summary also
gets the residual IMU yaw estimated from the straights (:mod:`.installation`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis.balance import BALANCE_NAMES, PHASE_NAMES, PhaseBalance
from suspension_analysis.chassis.model import ChassisOptions
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.fusion.geodesy import Datum
from suspension_analysis.fusion.session import FusionConfig, InputCounts
from suspension_analysis.io.intake import SPLIT_GAP_S, split_session
from suspension_analysis.pipeline import PipelineResult, run_pipeline, understeer_by_phase
from suspension_analysis.report.installation import imu_yaw_misalignment

if TYPE_CHECKING:
    from suspension_analysis.chassis.vehicle import Vehicle
    from suspension_analysis.io.arrays import SessionArrays
    from suspension_analysis.tyre.model import TyreModel

F64 = npt.NDArray[np.float64]

MIN_SEGMENT_S = 5.0
"""A segment shorter than this (s of IMU data) is not analysed (too short for the attitude and filter
to settle); it is named in the notes."""

_TIME_FIELDS = ("t_s", "gps_t_s")
"""Per-sample fields holding seconds since the segment's first IMU stamp (shifted when joining)."""


@dataclass(frozen=True)
class Segment:
    """One analysed stretch: ``start_s``/``end_s`` s since the session's first IMU stamp, ``start_index``/
    ``end_index`` its rows [start, end) of the joined results table."""

    start_s: float
    end_s: float
    start_index: int
    end_index: int


def session_datum(session: SessionArrays) -> Datum | None:
    """The datum the fusion would pick for the whole session: the first fix (in stamp order) with a
    solution (``status >= 0``) and a finite, in-range position; None without one."""
    f = session.fix
    ok = ((f.status >= 0) & np.isfinite(f.latitude_deg) & np.isfinite(f.longitude_deg) & np.isfinite(f.altitude_m)
          & (np.abs(f.latitude_deg) <= 90.0) & (np.abs(f.longitude_deg) <= 360.0))
    if not ok.any():
        return None
    k = int(np.flatnonzero(ok)[np.argmin(f.stamp_ns[ok])])
    return Datum(float(f.latitude_deg[k]), float(f.longitude_deg[k]), float(f.altitude_m[k]))


def _join(parts: list[Any], sizes: list[int], gps_sizes: list[int], shifts: list[float], longest: int) -> Any:
    """Per-sample arrays of ``parts`` (one result object per segment, N_i rows) concatenated, times
    shifted by ``shifts``; nested result objects joined the same way; per-session values (scalars,
    per-corner summaries, lists) taken from the longest segment, counts summed."""
    first = parts[longest]
    if first is None or any(p is None for p in parts):
        return None if all(p is None for p in parts) else first
    if isinstance(first, InputCounts):
        return InputCounts(**{f.name: sum(getattr(p, f.name) for p in parts) for f in dataclasses.fields(first)})
    if isinstance(first, PhaseBalance):
        # Time-weighted: seconds add, fractions are the seconds-weighted mean of the segments'.
        secs = np.sum([p.seconds for p in parts], axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = np.nansum([p.fractions * p.seconds[:, None] for p in parts], axis=0) / secs[:, None]
        return PhaseBalance(frac, secs)
    if dataclasses.is_dataclass(first) and not isinstance(first, type):
        changes = {}
        for f in dataclasses.fields(first):
            values = [getattr(p, f.name) for p in parts]
            v0 = values[longest]
            if isinstance(v0, np.ndarray) and v0.ndim >= 1:
                rows = gps_sizes if f.name.startswith("gps_") else sizes
                if all(isinstance(v, np.ndarray) and v.shape[:1] == (n,) for v, n in zip(values, rows, strict=True)):
                    if f.name in _TIME_FIELDS:
                        values = [v + s for v, s in zip(values, shifts, strict=True)]
                    changes[f.name] = np.concatenate(values, axis=0)
                continue
            if dataclasses.is_dataclass(v0) or v0 is None:
                changes[f.name] = _join(values, sizes, gps_sizes, shifts, longest)
        return replace(first, **changes)
    return first


def run_segments(
    session: SessionArrays,
    vehicle: Vehicle,
    tyre_front: TyreModel,
    tyre_rear: TyreModel,
    fusion_config: FusionConfig | None = None,
    chassis_options: ChassisOptions | None = None,
    smooth: bool = True,
    split_gap_s: float = SPLIT_GAP_S,
) -> tuple[PipelineResult, list[Segment]]:
    """:func:`~suspension_analysis.pipeline.run_pipeline` on each segment of ``session`` between IMU
    gaps longer than ``split_gap_s`` (module docstring), joined into one result.

    Returns the joined result (``columns`` and the stages' per-sample arrays at the kept IMU stamps of
    the analysed segments, ``t_s`` in s since the session's first IMU stamp; ``summary`` from the longest
    segment with the phase balance over all of them and ``segments``; notes of every segment) and the
    segments analysed. A session without such a gap is one segment (the plain pipeline run).

    The potentiometer offsets calibrated at a standstill in one segment are given to the segments
    without a standstill (``ChassisOptions.static_damper_travel_m``), unless options fix them.

    Raises the pipeline's errors when no segment can be analysed (the longest one's).
    """
    pieces = split_session(session, split_gap_s)
    if len(pieces) == 1:
        result = run_pipeline(session, vehicle, tyre_front, tyre_rear, fusion_config, chassis_options, smooth)
        t = result.columns["t_s"]
        _installation_check(result)
        return result, [Segment(float(t[0]), float(t[-1]), 0, int(t.size))]
    cfg = fusion_config or FusionConfig()
    if cfg.datum is None:
        cfg = replace(cfg, datum=session_datum(session))
    t0 = int(session.imu.stamp_ns[0])
    span = [(int(p.imu.stamp_ns[-1]) - int(p.imu.stamp_ns[0])) * 1e-9 for p in pieces]
    results: dict[int, PipelineResult] = {}
    errors: dict[int, SuspensionAnalysisError] = {}
    notes: list[str] = []
    opts = chassis_options or ChassisOptions()

    def run(k: int, o: ChassisOptions) -> None:
        try:
            results[k] = run_pipeline(pieces[k], vehicle, tyre_front, tyre_rear, cfg, o, smooth)
        except SuspensionAnalysisError as exc:
            errors[k] = exc

    # In time order; the potentiometer offsets of the first segment calibrated at a standstill are the
    # static readings of every segment without one (the car's static load does not change in a gap).
    static: tuple[float, float, float, float] | None = None
    uncalibrated: list[int] = []
    for k in range(len(pieces)):  # one pipeline run per segment
        if span[k] < MIN_SEGMENT_S:
            continue
        run(k, opts if static is None else replace(opts, static_damper_travel_m=static))
        pot = results[k].chassis.potentiometer if k in results else None
        if pot is not None and pot.offset_source == "model_mean":
            uncalibrated.append(k)
        elif pot is not None and static is None and opts.static_damper_travel_m is None:
            static = tuple(float(x) for x in pot.static_damper_travel_m)  # type: ignore[assignment]
    if static is not None and opts.calibration_window_s is None:
        for k in uncalibrated:  # the segments before the calibrated one
            run(k, replace(opts, static_damper_travel_m=static))
    if not results:
        raise errors[max(errors, key=lambda k: span[k])] if errors else ChassisModelError(
            f"no stretch of at least {MIN_SEGMENT_S:g} s between IMU gaps over {split_gap_s:g} s")
    for k in range(len(pieces)):  # what was left out, for the report
        start = (int(pieces[k].imu.stamp_ns[0]) - t0) * 1e-9
        label = f"segment {start:.1f}-{start + span[k]:.1f} s"
        if span[k] < MIN_SEGMENT_S:
            notes.append(f"{label} not analysed: shorter than {MIN_SEGMENT_S:g} s between IMU gaps")
        elif k in errors:
            notes.append(f"{label} not analysed: {errors[k]}")
    keys = sorted(results)
    parts = [results[k] for k in keys]
    shifts = [(int(pieces[k].imu.stamp_ns[0]) - t0) * 1e-9 for k in keys]
    sizes = [int(p.columns["t_s"].size) for p in parts]
    gps_sizes = [int(p.fusion.gps_t_s.size) for p in parts]
    longest = int(np.argmax(sizes))
    columns = type(parts[0].columns)((name, np.concatenate([p.columns[name] for p in parts]))
                                     for name in parts[0].columns)
    columns["t_s"] = np.concatenate([p.columns["t_s"] + s for p, s in zip(parts, shifts, strict=True)])
    fusion = _join([p.fusion for p in parts], sizes, gps_sizes, shifts, longest)
    chassis = _join([p.chassis for p in parts], sizes, gps_sizes, shifts, longest)
    slip = _join([p.slip for p in parts], sizes, gps_sizes, shifts, longest)
    check = parts[longest].slip_check
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    segments = [Segment(float(columns["t_s"][a]), float(columns["t_s"][b - 1]), int(a), int(b))
                for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    summary = dict(parts[longest].summary)
    pb = chassis.phase_balance
    summary["balance_by_phase"] = {PHASE_NAMES[p]: {BALANCE_NAMES[s]: float(pb.fractions[p, s]) for s in range(3)}
                                   for p in range(3)}
    summary["phase_seconds"] = {PHASE_NAMES[p]: float(pb.seconds[p]) for p in range(3)}
    summary["understeer_by_phase_rad"] = understeer_by_phase(columns["t_s"], chassis.phase,
                                                             columns["understeer_rad"])
    summary["segments"] = [{"start_s": s.start_s, "end_s": s.end_s, "samples": s.end_index - s.start_index}
                           for s in segments]
    all_notes = [f"the IMU stopped for more than {split_gap_s:g} s: analysed as {len(segments)} segments "
                 "(laps not counted across a gap)", *notes]
    for p in parts:
        all_notes.extend(n for n in p.notes if n not in all_notes)
    joined = PipelineResult(columns, fusion, chassis, slip, check, summary, [], all_notes)
    _installation_check(joined)
    return joined, segments


def _installation_check(result: PipelineResult) -> None:
    """``summary["imu_yaw_misalignment"]``: the residual IMU yaw (:mod:`.installation`) or None."""
    ch = result.chassis
    est = imu_yaw_misalignment(result.columns["t_s"], result.columns["speed_mps"], ch.omega_rps[:, 2],
                               ch.specific_force_mps2)
    result.summary["imu_yaw_misalignment"] = None if est is None else est.as_dict()

