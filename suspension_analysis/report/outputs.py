"""The report's data files: ``results.csv``, ``summary.json`` and ``results_bag/`` (rosbag2, mcap).

The results bag holds the node graph's output topics (``io.contract.OUTPUT_TYPES``) computed offline,
so the same tools open the offline and the live results. Fixed-layout messages are encoded from columns
block by block while the file is written (:class:`suspension_analysis.io.TopicStream` ``values_for``:
the bag's memory stays bounded for a session of any length); ``nav_msgs/Path`` and ``DiagnosticArray``
have variable parts and are encoded straight to CDR (``io.writer.path_cdr``, ``diagnostic_array_cdr``).
"""

from __future__ import annotations

import json
import math
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis._jit import available as jit_available
from suspension_analysis.chassis.ride_height import attitude_gradient_deg_per_g
from suspension_analysis.io.contract import OUTPUT_TYPES
from suspension_analysis.io.writer import (
    TopicStream,
    diagnostic_array_cdr,
    path_cdr,
    stamp_columns,
    write_bag,
)
from suspension_analysis.pipeline import RESULTS_COLUMNS
from suspension_analysis.report.analysis import SessionAnalysis, ride_height_warnings
from suspension_analysis.report.csvtext import COMPILED_MIN_VALUES, format_rows_buffer
from suspension_analysis.report.errors import ReportError

F64 = npt.NDArray[np.float64]

PATH_SPACING_M = 2.0
"""Spacing of the poses of a ``/fusion/racing_line`` message, m (one message per lap)."""

DIAGNOSTICS_PERIOD_S = 1.0
"""Period of the ``/diagnostics`` messages in the results bag, s."""

CSV_CHUNK_ROWS = 1_000
"""Rows of ``results.csv`` formatted per block (about 6 MB of working memory per block and thread)."""

CSV_THREADS = 2
"""Threads formatting ``results.csv`` blocks (numpy and the compiled formatter release the GIL)."""


def write_csv(path: Path, columns: dict[str, F64]) -> Path:
    """``results.csv``: one row per IMU sample; the contract columns first (in order), then the extras.

    Numbers are written with 9 significant digits (``%.9g``: 1 ns at 1 s, 1 um at 1 km), NaN as ``nan``
    (:func:`suspension_analysis.report.csvtext.format_rows`, the same text as ``np.savetxt``; compiled
    for long tables).
    """
    missing = [c for c in RESULTS_COLUMNS if c not in columns]
    if missing:
        raise ReportError(f"results table lacks contract columns: {', '.join(missing)}")
    names = [*RESULTS_COLUMNS, *(c for c in columns if c not in RESULTS_COLUMNS)]
    cols = [np.asarray(columns[c], np.float64) for c in names]
    n = cols[0].size if cols else 0
    if any(c.shape != (n,) for c in cols):
        raise ReportError("results table columns differ in length")

    compiled = n * len(cols) >= COMPILED_MIN_VALUES and jit_available()

    def block(start: int) -> npt.NDArray[np.uint8]:
        # The (rows, columns) table is built one block at a time, never whole (an hour at 200 Hz with
        # ~100 columns would be ~0.6 GB of float64 and its text ~0.8 GB).
        return format_rows_buffer(np.column_stack([c[start : start + CSV_CHUNK_ROWS] for c in cols]), compiled)

    starts = range(0, n, CSV_CHUNK_ROWS)
    try:
        with open(path, "wb") as fh, ThreadPoolExecutor(CSV_THREADS) as pool:
            fh.write((",".join(names) + "\n").encode("utf-8"))
            # A bounded window of blocks in flight, written in order as they complete.
            window: deque[Future[npt.NDArray[np.uint8]]] = deque()
            for start in starts:  # one iteration per block of rows, not per sample
                window.append(pool.submit(block, start))
                if len(window) > 2 * CSV_THREADS:
                    fh.write(window.popleft().result().data)
            while window:
                fh.write(window.popleft().result().data)
    except OSError as exc:
        raise ReportError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path


def json_safe(value: Any) -> Any:
    """Plain JSON types: numpy scalars/arrays to Python, NaN/inf to ``None`` (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def summary_dict(a: SessionAnalysis) -> dict[str, Any]:
    """``summary.json`` content: the contract's ``duration_s``, ``distance_m``, ``laps`` and key numbers.

    ``corners`` names the four wheels (fl, fr, rl, rr: the order of every per-wheel list);
    ``track_corners`` lists the track's corners (``number``, ``start_m``, ``apex_m``, ``end_m`` in lap
    distance, ``direction`` +1 left), ``corner_table`` what each lap did in each of them and ``sectors``
    the sector boundaries and times (:mod:`suspension_analysis.report.corners`).
    """
    c = a.columns
    best = a.best_lap()
    fused = a.result.fusion
    ay = c["ay_mps2"]
    ax = c["ax_mps2"]
    out: dict[str, Any] = {
        "bag": str(a.bag),
        "vehicle": a.vehicle.name,
        "tyre_files": [str(p) for p in a.tyre_paths],
        "date_utc": a.date_utc,
        "datum": {"lat_deg": fused.datum.lat_deg, "lon_deg": fused.datum.lon_deg, "alt_m": fused.datum.alt_m},
        "duration_s": a.duration_s,
        "distance_m": float(a.distance_m[-1]) if a.distance_m.size else 0.0,
        "samples": int(c["t_s"].size),
        "laps": a.lap_numbers,
        "best_lap": None if best is None else {"lap": best.number, "time_s": best.time_s},
        "speed_max_mps": float(np.max(c["speed_mps"])),
        "ay_max_mps2": float(np.max(np.abs(ay))),
        "ax_min_mps2": float(np.min(ax)),
        "ax_max_mps2": float(np.max(ax)),
        "fz_max_n": [float(np.nanmax(c[f"fz_{s}_n"])) for s in CORNER_SUFFIXES],
        "ride_height_min_m": [float(np.nanmin(c[f"ride_height_{s}_m"])) for s in CORNER_SUFFIXES],
        "has_suspension_travel": a.has_travel,
        "session": a.result.summary,
        "notes": a.result.notes,
        "warnings": a.warnings + a.result.chassis.warnings + aero_fit_warnings(a) + ride_height_warnings(a),
        "read_warnings": a.warnings,
        "aero_fit": aero_fit_summary(a),
        "lifted_samples_percent": [float(100 * x) for x in np.mean(a.result.chassis.lifted, axis=0)]
        if a.result.chassis.lifted.size
        else [0.0] * 4,
        "static_ride_height_m": [float(x) for x in a.vehicle.geometry.static_ride_height_m],
        "ride_height_abs_min_m": [float(np.nanmin(c[f"ride_height_abs_{s}_m"])) for s in CORNER_SUFFIXES],
        "bottoming_ride_height_m": a.vehicle.geometry.bottoming_ride_height_m,
        # roll (right side down) per g of lateral acceleration; pitch (nose down) per g of braking
        "roll_gradient_deg_per_g": attitude_gradient_deg_per_g(ay, c["chassis_roll_road_rad"]),
        "pitch_gradient_deg_per_g": attitude_gradient_deg_per_g(-ax, c["chassis_pitch_road_rad"]),
        "input_repairs": a.session.repairs,
        "corners": list(CORNER_SUFFIXES),
        "track_corners": [c.as_dict() for c in a.track_corners],
        "corner_table": a.corner_table,
        "sectors": None if a.sectors is None else a.sectors.as_dict(),
    }
    return json_safe(out)  # type: ignore[no-any-return]


def aero_fit_summary(a: SessionAnalysis) -> dict[str, object] | None:
    """"Aero from the potentiometers": the joint offset / aero fit's CzA front / rear, total, aero
    balance and drag height with 1-sigma, next to the vehicle file's values (None when the offsets came
    from a standstill or static readings and no fit ran)."""
    pot = a.result.chassis.potentiometer
    fit = None if pot is None else pot.aero_fit
    if fit is None:
        return None
    veh = a.vehicle

    def row(value: float, std: float, filed: float) -> dict[str, float]:
        return {"fit": value, "std": std, "vehicle_file": filed}

    return {
        "cza_front_m2": row(fit.cza_front_m2, fit.cza_front_std_m2, float(veh.aero.cza_m2[0])),
        "cza_rear_m2": row(fit.cza_rear_m2, fit.cza_rear_std_m2, float(veh.aero.cza_m2[1])),
        "cza_m2": row(fit.cza_m2, fit.cza_std_m2, float(veh.aero.cza_m2.sum())),
        "balance_front": row(fit.balance_front, fit.balance_front_std, veh.aero.balance_front),
        "drag_height_m": row(fit.drag_height_m, fit.drag_height_std_m, veh.drag_height_m()),
        "identified": fit.identified,
        "offsets_m": [float(x) for x in fit.offsets_m],
        "offsets_std_m": [float(x) for x in fit.offsets_std_m],
        "residual_rms_n": [float(x) for x in fit.residual_rms_n],
        "chi2_reduced": fit.chi2_reduced,
        "samples_per_residual": fit.samples_per_residual,
    }


def aero_fit_warnings(a: SessionAnalysis) -> list[str]:
    """A warning per fitted aero figure more than 3 σ from the vehicle file's (only those the data
    identify: the drag height keeps its prior)."""
    fit = aero_fit_summary(a)
    out: list[str] = []
    if fit is None:
        return out
    for key in ("cza_front_m2", "cza_rear_m2", "cza_m2", "balance_front"):
        v = fit[key]
        assert isinstance(v, dict)
        if abs(v["fit"] - v["vehicle_file"]) > 3.0 * v["std"]:
            out.append(
                f"aero from the potentiometers: {key} {v['fit']:.3f} +- {v['std']:.3f} differs from the vehicle "
                f"file's {v['vehicle_file']:.3f} by more than 3 sigma"
            )
    return out


def write_summary(path: Path, a: SessionAnalysis) -> Path:
    """``summary.json`` (see :func:`summary_dict`)."""
    try:
        path.write_text(json.dumps(summary_dict(a), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    except OSError as exc:
        raise ReportError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path


def _corner(values: dict[str, Any], field: str, c: dict[str, F64], pattern: str, s: slice) -> None:
    values[field] = np.stack([c[pattern.format(k)][s] for k in CORNER_SUFFIXES], axis=1)


def _body_velocity(a: SessionAnalysis, s: slice) -> tuple[F64, F64]:
    """((n, 3, 3) rotation matrices body -> ENU, (n, 3) velocity in base_link, m/s) of rows ``s``: v_b = R^T v."""
    f = a.result.fusion
    r = Rotation.from_quat(f.quaternion_xyzw[s]).as_matrix()
    return r, np.einsum("nji,nj->ni", r, f.velocity_enu_mps[s])


def _odometry(a: SessionAnalysis, stamp: npt.NDArray[np.int64]) -> TopicStream:
    """``/fusion/odometry``: pose in ``map`` (ENU), twist in ``base_link`` (REP-105 / nav_msgs)."""
    f = a.result.fusion
    omega = np.asarray(a.result.chassis.omega_rps)  # bias-corrected body rates

    def values_for(i0: int, i1: int) -> dict[str, Any]:
        s = slice(i0, i1)
        values: dict[str, Any] = stamp_columns(stamp[s], "map")
        values["child_frame_id"] = "base_link"
        for i, axis in enumerate("xyz"):
            values[f"pose.pose.position.{axis}"] = f.position_enu_m[s, i]
        for i, axis in enumerate("xyzw"):
            values[f"pose.pose.orientation.{axis}"] = f.quaternion_xyzw[s, i]
        r, v_body = _body_velocity(a, s)
        # Velocity covariance to body axes: P_b = R^T P R.
        p_vb = np.matmul(np.matmul(r.transpose(0, 2, 1), f.velocity_cov_m2ps2[s]), r)
        for i, axis in enumerate("xyz"):
            values[f"twist.twist.linear.{axis}"] = v_body[:, i]
            values[f"twist.twist.angular.{axis}"] = omega[s, i]
        n = i1 - i0
        pose_cov = np.zeros((n, 6, 6))
        pose_cov[:, :3, :3] = f.position_cov_m2[s]
        pose_cov[:, 3:, 3:] = np.eye(3) * -1.0  # orientation covariance not estimated (ROS: -1 = unknown)
        twist_cov = np.zeros((n, 6, 6))
        twist_cov[:, :3, :3] = p_vb
        values["pose.covariance"] = pose_cov.reshape(n, 36)
        values["twist.covariance"] = twist_cov.reshape(n, 36)
        return values

    return TopicStream("/fusion/odometry", OUTPUT_TYPES["/fusion/odometry"], stamp, values_for=values_for)


def _corner_values(
    c: dict[str, F64], stamp: npt.NDArray[np.int64], s: slice, fields: tuple[tuple[str, str], ...]
) -> dict[str, Any]:
    """Header columns (frame ``base_link``) of rows ``s`` plus one (n, 4) per-corner array for each
    ``(message field, results column pattern)`` of ``fields``."""
    values: dict[str, Any] = stamp_columns(stamp[s], "base_link")
    for field, pattern in fields:
        _corner(values, field, c, pattern, s)
    return values


_CORNER_LOAD_FIELDS = (
    ("fz_n", "fz_{}_n"),
    ("fx_n", "fx_{}_n"),
    ("fy_n", "fy_{}_n"),
    ("fz_std_n", "fz_std_{}_n"),
    ("fx_std_n", "fx_std_{}_n"),
    ("fy_std_n", "fy_std_{}_n"),
    ("fz_model_n", "fz_model_{}_n"),
    ("fz_potentiometer_n", "fz_pot_{}_n"),
)
_TYRE_SLIP_FIELDS = (
    ("slip_angle_rad", "slip_angle_{}_rad"),
    ("slip_ratio", "slip_ratio_{}"),
    ("slip_angle_std_rad", "slip_angle_std_{}_rad"),
    ("slip_ratio_std", "slip_ratio_std_{}"),
    ("grip_utilisation", "grip_utilisation_{}"),
)


def _corner_loads(a: SessionAnalysis, c: dict[str, F64], stamp: npt.NDArray[np.int64]) -> TopicStream:
    """``/chassis/corner_loads`` with the motion the slip inversion reads beside the loads: the
    odometry's body twist and the roll relative to the road of the same row."""
    omega = np.asarray(a.result.chassis.omega_rps)

    def values_for(i0: int, i1: int) -> dict[str, Any]:
        s = slice(i0, i1)
        values = _corner_values(c, stamp, s, _CORNER_LOAD_FIELDS)
        values["velocity_mps"] = _body_velocity(a, s)[1]
        values["angular_velocity_radps"] = omega[s]
        values["roll_road_rad"] = c["chassis_roll_road_rad"][s]
        return values

    return TopicStream(
        "/chassis/corner_loads", OUTPUT_TYPES["/chassis/corner_loads"], stamp, values_for=values_for
    )


def _chassis_state(c: dict[str, F64], stamp: npt.NDArray[np.int64]) -> TopicStream:
    def values_for(i0: int, i1: int) -> dict[str, Any]:
        s = slice(i0, i1)
        values: dict[str, Any] = stamp_columns(stamp[s], "base_link")
        values["yaw_moment_nm"] = c["yaw_moment_nm"][s]
        values["balance"] = c["balance"][s].astype(np.uint8)
        _corner(values, "ride_height_m", c, "ride_height_{}_m", s)
        values["heave_m"], values["rake_m"] = c["heave_m"][s], c["rake_m"][s]
        values["roll_rad"], values["pitch_rad"] = c["chassis_roll_road_rad"][s], c["chassis_pitch_road_rad"][s]
        values["ax_mps2"], values["ay_mps2"] = c["ax_mps2"][s], c["ay_mps2"][s]
        values["speed_mps"] = c["speed_mps"][s]
        return values

    return TopicStream("/chassis/state", OUTPUT_TYPES["/chassis/state"], stamp, values_for=values_for)


def _tyre_slip(c: dict[str, F64], stamp: npt.NDArray[np.int64]) -> TopicStream:
    def values_for(i0: int, i1: int) -> dict[str, Any]:
        s = slice(i0, i1)
        values = _corner_values(c, stamp, s, _TYRE_SLIP_FIELDS)
        values["saturated"] = np.stack([c[f"saturated_{k}"][s] > 0.5 for k in CORNER_SUFFIXES], axis=1)
        values["understeer_rad"] = c["understeer_rad"][s]
        values["understeer_angle_rad"] = c["understeer_angle_rad"][s]
        return values

    return TopicStream("/tyres/slip", OUTPUT_TYPES["/tyres/slip"], stamp, values_for=values_for)


def _racing_line(a: SessionAnalysis, stamp: npt.NDArray[np.int64]) -> TopicStream:
    """One ``nav_msgs/Path`` per lap (or one of the whole session without laps), poses every 2 m."""
    f = a.result.fusion
    spans = [(lap.start_index, lap.end_index) for lap in a.laps] or [(0, stamp.size)]
    payloads, times = [], []
    for i0, i1 in spans:  # one message per lap
        d = a.distance_m[i0:i1]
        # Sample indices where the distance passes each multiple of the spacing (vectorised).
        idx = i0 + np.unique(np.searchsorted(d, np.arange(d[0], d[-1], PATH_SPACING_M)))
        end = int(stamp[i1 - 1])
        payloads.append(path_cdr(end, "map", stamp[idx], f.position_enu_m[idx], f.quaternion_xyzw[idx], "map"))
        times.append(end)
    return TopicStream(
        "/fusion/racing_line", OUTPUT_TYPES["/fusion/racing_line"], np.asarray(times, np.int64), payloads=payloads
    )


def _diagnostics(a: SessionAnalysis, stamp: npt.NDArray[np.int64]) -> TopicStream:
    """``/diagnostics`` once a second: GPS acceptance, tyre saturation, and the session's notes."""
    c = a.columns
    t = c["t_s"]
    f = a.result.fusion
    gps_t = f.gps_t_s - f.t_s[0]
    edges = np.arange(t[0], t[-1] + DIAGNOSTICS_PERIOD_S, DIAGNOSTICS_PERIOD_S)
    # Per-second counts with one histogram call per quantity (no loop over samples).
    accepted, _ = np.histogram(gps_t[f.gps_accepted], edges)
    received, _ = np.histogram(gps_t, edges)
    sat = np.stack([c[f"saturated_{s}"] for s in CORNER_SUFFIXES], axis=1)
    sat_count = np.stack([np.histogram(t, edges, weights=sat[:, i])[0] for i in range(4)], axis=1)
    samples, _ = np.histogram(t, edges)
    ends = np.clip(np.searchsorted(t, edges[1:]) - 1, 0, t.size - 1)
    note = "; ".join(a.result.notes + a.warnings)
    sat_frac = sat_count / np.maximum(samples, 1)[:, None]
    chassis = (1 if note else 0, "bag_to_report: chassis", note or "ok", "", ())
    payloads = []
    for rec, acc, frac, end in zip(  # one message per second of session
        received.tolist(), accepted.tolist(), sat_frac.tolist(), ends.tolist(), strict=True
    ):
        gps_ok = rec == 0 or acc >= 0.5 * rec
        saturated = max(frac) > 0.5
        fusion = (
            0 if gps_ok else 1,
            "bag_to_report: fusion",
            "ok" if gps_ok else "GPS fixes rejected by the filter",
            "",
            (("gps_fixes", str(int(rec))), ("gps_accepted", str(int(acc)))),
        )
        tyres = (
            1 if saturated else 0,
            "bag_to_report: tyres",
            "saturated" if saturated else "ok",
            "",
            tuple((f"saturated_fraction_{s}", f"{frac[i]:.2f}") for i, s in enumerate(CORNER_SUFFIXES)),
        )
        payloads.append(diagnostic_array_cdr(int(stamp[end]), "", [fusion, tyres, chassis]))
    return TopicStream(
        "/diagnostics", OUTPUT_TYPES["/diagnostics"], stamp[ends].astype(np.int64), payloads=payloads
    )


def write_results_bag(path: Path, a: SessionAnalysis, overwrite: bool = True) -> Path:
    """``results_bag/``: every output topic of the node graph, stamped with the IMU stamps of the bag."""
    c = a.columns
    stamp = (a.t0_ns + np.round(c["t_s"] * 1e9)).astype(np.int64)
    streams = [
        _odometry(a, stamp),
        _racing_line(a, stamp),
        _corner_loads(a, c, stamp),
        _chassis_state(c, stamp),
        _tyre_slip(c, stamp),
        _diagnostics(a, stamp),
    ]
    return write_bag(path, streams, storage="mcap", overwrite=overwrite)


def write_outputs(out: Path, a: SessionAnalysis) -> tuple[Path, Path, Path]:
    """``results.csv``, ``summary.json`` and ``results_bag/`` in ``out``, one after the other: each
    already spreads over the cores (:data:`CSV_THREADS` formatting threads; the bag's zstd threads), and
    the CSV and the bag written at the same time took more CPU (8.3 s against 6.9 s for an hour at
    200 Hz on two cores: the threads contend for the GIL and the caches) and more wall time.
    Returns the three paths."""
    csv = write_csv(out / "results.csv", a.columns)
    summary = write_summary(out / "summary.json", a)
    return csv, summary, write_results_bag(out / "results_bag", a)
