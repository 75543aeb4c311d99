"""A whole simulated session: truth, sensor arrays (for the lead's bag writer), truth table and laps.

The car waits ``pre_roll_s`` on the start line (a standstill for sensor calibration), makes a
standing start, drives ``laps`` laps (the first from rest, the others flying) and the session ends
``post_roll_s`` after the last line crossing, or at ``duration_s`` when given.

World: ENU with its origin (the datum) on the start/finish line, at the road centre. The default
datum, for the fictional circuit, is 41.9500 N, 4.8500 W, 760 m above the WGS84 ellipsoid: open
farmland of the Tierra de Campos plateau (Castilla y Leon, Spain), chosen as flat, plausible land
with no circuit of its own. The datum reaches the bag only through the GPS fixes.
"""

from __future__ import annotations

import csv
import gzip
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pymap3d

from suspension_analysis import CORNER_SUFFIXES, CORNERS
from suspension_analysis.chassis.vehicle import STANDARD_GRAVITY, Vehicle
from suspension_analysis.io.arrays import (
    COVARIANCE_TYPE_DIAGONAL_KNOWN,
    COVARIANCE_TYPE_UNKNOWN,
    NAVSAT_STATUS_FIX,
    NAVSAT_STATUS_NO_FIX,
    ImuArrays,
    NavSatFixArrays,
    SessionArrays,
    TravelArrays,
    TwistArrays,
)
from suspension_analysis.sim.errors import SimError
from suspension_analysis.sim.lapsim import LapSimParams, speed_profile, tyre_grip_params
from suspension_analysis.sim.road import RoadParams, iso8608_profile
from suspension_analysis.sim.sensors import (
    GpsParams,
    ImuParams,
    PotParams,
    gps_measure,
    imu_measure,
    pot_measure,
)
from suspension_analysis.sim.states import Truth, simulate_truth
from suspension_analysis.sim.track import Path3D, default_track, racing_line
from suspension_analysis.tyre.model import load_tir

F64 = npt.NDArray[np.float64]

DEFAULT_DATUM: tuple[float, float, float] = (41.95, -4.85, 760.0)
"""Latitude (deg), longitude (deg), ellipsoidal height (m) of the start/finish line."""

RESULT_COLUMNS: tuple[str, ...] = (
    "t_s", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "speed_mps", "roll_rad", "pitch_rad", "yaw_rad",
    "ax_mps2", "ay_mps2",
    *(f"fz_{c}_n" for c in CORNER_SUFFIXES), *(f"fx_{c}_n" for c in CORNER_SUFFIXES),
    *(f"fy_{c}_n" for c in CORNER_SUFFIXES), "yaw_moment_nm",
    *(f"ride_height_{c}_m" for c in CORNER_SUFFIXES), *(f"slip_angle_{c}_rad" for c in CORNER_SUFFIXES),
    *(f"slip_ratio_{c}" for c in CORNER_SUFFIXES),
)
"""The contract's results.csv columns, in its order (../shared/docs/interfaces.md)."""


@lru_cache(maxsize=4)
def default_line() -> Path3D:
    """The racing line of the default circuit (computed once per process: the optimisation takes seconds)."""
    return racing_line(default_track())


@dataclass(frozen=True)
class SessionConfig:
    """Everything that defines a simulated session besides the vehicle.

    Attributes:
        laps: number of timed laps (the first is a standing start).
        duration_s: if given, the session lasts exactly this long (laps are added as needed).
        seed: seed of every random draw (road, sensors).
        pre_roll_s: standstill before the start, s. post_roll_s: driving after the last lap, s.
        datum: (lat deg, lon deg, height m) of the ENU origin.
        start_stamp_ns: header stamp of the first IMU sample, ns since the Unix epoch.
        fine_rate_hz: minimum rate of the internal truth grid (rounded up to a multiple of the IMU rate).
        lapsim: grip and limits of the lap simulation; ``None`` (default): the grip of the vehicle
            file's MF 6.1 tyres (:func:`~.lapsim.tyre_grip_params`, 90 % of their peaks), so that the
            truth forces stay inside the tyres' envelope.
        camber_roll_factor: the simulated car's ISO camber change per radian of body roll relative to
            the road (1 = the wheels lean with the body, the chassis model's default).
    """

    laps: int = 2
    duration_s: float | None = None
    seed: int = 0
    imu: ImuParams = field(default_factory=ImuParams)
    gps: GpsParams = field(default_factory=GpsParams)
    pot: PotParams = field(default_factory=PotParams)
    lapsim: LapSimParams | None = None
    road: RoadParams = field(default_factory=RoadParams)
    camber_roll_factor: float = 1.0
    pre_roll_s: float = 5.0
    post_roll_s: float = 1.0
    datum: tuple[float, float, float] = DEFAULT_DATUM
    start_stamp_ns: int = 1_780_000_000_000_000_000
    fine_rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        if self.laps < 1:
            raise SimError(f"laps must be >= 1, got {self.laps}")
        if self.duration_s is not None and not self.duration_s > self.pre_roll_s:
            raise SimError(f"duration_s must be > pre_roll_s ({self.pre_roll_s} s), got {self.duration_s}")
        if self.pre_roll_s < 0 or self.post_roll_s < 0 or not self.fine_rate_hz > 0:
            raise SimError("pre_roll_s and post_roll_s must be >= 0 and fine_rate_hz > 0")
        lat, lon, _ = self.datum
        if not (-90 < lat < 90 and -180 <= lon <= 180):
            raise SimError(f"datum {self.datum} is not a valid latitude/longitude")


@dataclass
class SimResult:
    """Output of :func:`simulate_session`.

    Attributes:
        session: the sensor arrays (bag content).
        table: truth table at the IMU rate: the contract's results columns, then extra truth columns.
        laps: list of {"lap", "start_s", "end_s", "time_s"} (s since the first IMU stamp).
        truth: the fine-grid truth.
        meta: datum, rates, seed, vehicle and circuit facts (written to truth_meta.json).
    """

    session: SessionArrays
    table: dict[str, F64]
    laps: list[dict[str, Any]]
    truth: Truth
    meta: dict[str, Any]


def _nearest(t_fine: F64, rate_hz: float, t_end: float) -> npt.NDArray[np.int64]:
    """Fine-grid indices of the sensor instants k / rate (nearest sample, no duplicates)."""
    dt = t_fine[1] - t_fine[0]
    nominal = np.arange(0.0, t_end + 1e-9, 1.0 / rate_hz)
    idx = np.unique(np.clip(np.round(nominal / dt).astype(np.int64), 0, len(t_fine) - 1))
    return np.asarray(idx, np.int64)


def truth_table(truth: Truth, idx: npt.NDArray[np.int64]) -> dict[str, F64]:
    """The truth table (columns of :data:`RESULT_COLUMNS` plus extras) at fine-grid indices ``idx``."""
    tr = truth
    cols: dict[str, F64] = {"t_s": tr.t_s[idx] - tr.t_s[idx[0]]}
    for i, k in enumerate("xyz"):
        cols[f"{k}_m"] = tr.position_m[idx, i]
    for i, k in enumerate("xyz"):
        cols[f"v{k}_mps"] = tr.velocity_mps[idx, i]
    cols["speed_mps"] = tr.speed_mps[idx]
    for i, k in enumerate(("roll", "pitch", "yaw")):
        cols[f"{k}_rad"] = tr.euler_rad[idx, i]
    cols["ax_mps2"] = tr.accel_body_mps2[idx, 0]
    cols["ay_mps2"] = tr.accel_body_mps2[idx, 1]
    for name, arr in (("fz", tr.fz_n), ("fx", tr.fx_n), ("fy", tr.fy_n)):
        for i, c in enumerate(CORNER_SUFFIXES):
            cols[f"{name}_{c}_n"] = arr[idx, i]
    cols["yaw_moment_nm"] = tr.yaw_moment_nm[idx]
    for i, c in enumerate(CORNER_SUFFIXES):
        cols[f"ride_height_{c}_m"] = tr.ride_height_m[idx, i]
    for i, c in enumerate(CORNER_SUFFIXES):
        cols[f"slip_angle_{c}_rad"] = tr.slip_angle_rad[idx, i]
    for i, c in enumerate(CORNER_SUFFIXES):
        cols[f"slip_ratio_{c}"] = tr.slip_ratio[idx, i]
    # extra truth columns
    cols["az_mps2"] = tr.accel_body_mps2[idx, 2]
    for i, k in enumerate("xyz"):
        cols[f"f{k}_body_mps2"] = tr.specific_force_body_mps2[idx, i]
    for i, k in enumerate("xyz"):
        cols[f"w{k}_rps"] = tr.omega_body_rps[idx, i]
    for name, arr in (("damper", tr.damper_m), ("damper_velocity", tr.damper_velocity_mps),
                      ("wheel", tr.wheel_m),
                      ("road", tr.road_m), ("body_corner", tr.body_corner_m)):
        unit = "_mps" if name == "damper_velocity" else "_m"
        for i, c in enumerate(CORNER_SUFFIXES):
            cols[f"{name}_{c}{unit}"] = arr[idx, i]
    cols["heave_m"] = tr.heave_m[idx]
    cols["ride_roll_rad"] = tr.ride_roll_rad[idx]
    cols["ride_pitch_rad"] = tr.ride_pitch_rad[idx]
    cols["downforce_front_n"] = tr.downforce_n[idx, 0]
    cols["downforce_rear_n"] = tr.downforce_n[idx, 1]
    cols["drag_n"] = tr.drag_n[idx]
    # tyre truth beside the slips, named as the pipeline's extra columns: ISO-W camber, kinematic slip
    # angle (wheel heading minus contact-point velocity direction), MF saturation flag (0/1), wheel-lift
    # flag (0/1: load 0, forces 0, slips NaN there); the grip utilisation stays in Truth.extra (it would
    # add 0.5 MB to the bundled truth)
    for key, pattern in (("camber_rad", "camber_{}_rad"), ("slip_angle_kin_rad", "slip_angle_kin_{}_rad"),
                         ("saturated", "saturated_{}"), ("wheel_lift", "wheel_lift_{}")):
        for i, c in enumerate(CORNER_SUFFIXES):
            cols[pattern.format(c)] = tr.extra[key][idx, i]
    cols["sideslip_rad"] = tr.extra["beta_rad"][idx]
    cols["steer_rad"] = tr.steer_rad[idx]
    cols["distance_m"] = tr.s_m[idx]
    cols["lap"] = tr.lap_index[idx].astype(float)
    return cols


def lap_boundaries(truth: Truth, lap_length_m: float, t_offset: float = 0.0) -> list[dict[str, Any]]:
    """Complete laps: each crossing of the start/finish line (s = k L) to the next, s of session time."""
    s, t = truth.s_m, truth.t_s
    moving = np.flatnonzero(s > 0)
    if moving.size == 0:
        return []
    start0 = t[moving[0] - 1] if moving[0] > 0 else t[0]
    n_done = int(np.floor(s[-1] / lap_length_m + 1e-9))
    crossings = [float(start0)]
    crossings += [float(x) for x in np.interp(np.arange(1, n_done + 1) * lap_length_m, s[moving], t[moving])]
    return [{"lap": k + 1, "start_s": a - t_offset, "end_s": b - t_offset, "time_s": b - a}
            for k, (a, b) in enumerate(zip(crossings[:-1], crossings[1:], strict=True))]


def simulate_session(vehicle: Vehicle, config: SessionConfig | None = None,
                     line: Path3D | None = None) -> SimResult:
    """Simulate a session and return its sensor arrays, truth table and laps (see :class:`SimResult`)."""
    cfg = config or SessionConfig()
    line = line or default_line()
    rng = np.random.default_rng(cfg.seed)
    g = STANDARD_GRAVITY
    imu_rate = cfg.imu.rate_hz
    step = max(int(math.ceil(cfg.fine_rate_hz / imu_rate - 1e-9)), 1)
    fine = imu_rate * step

    tyres = (load_tir(vehicle.tyres.tir_files[0]), load_tir(vehicle.tyres.tir_files[1]))
    lapsim = cfg.lapsim or tyre_grip_params(vehicle, *tyres)
    # how many laps to drive: enough for the timed laps or for the duration
    one = speed_profile(line, vehicle, lapsim, n_laps=1)
    n_laps = cfg.laps
    if cfg.duration_s is not None:
        n_laps = max(n_laps, int(math.ceil((cfg.duration_s - cfg.pre_roll_s) / one.t_s[-1])) + 1)
    profile = speed_profile(line, vehicle, lapsim, n_laps=n_laps + 1, v_start_mps=0.0)
    t_laps = float(np.interp(n_laps * line.length_m, profile.s_m, profile.t_s))
    t_end = cfg.duration_s if cfg.duration_s is not None else cfg.pre_roll_s + t_laps + cfg.post_roll_s
    road = iso8608_profile(line.length_m, cfg.road, rng)
    truth = simulate_truth(vehicle, line, profile, road, fine, cfg.pre_roll_s, t_end, tyres, g,
                           cfg.camber_roll_factor)

    t = truth.t_s
    imu_idx = np.arange(0, len(t), step)
    t_imu_end = float(t[imu_idx[-1]])
    rot = truth.rotation()

    # IMU at its lever arm: f = f_cog + alpha x r + omega x (omega x r)
    r_imu = vehicle.geometry.imu_lever_arm_m
    omega = truth.omega_body_rps
    f_imu = truth.specific_force_body_mps2
    if np.any(r_imu != 0):
        alpha = np.gradient(omega, t, axis=0)
        f_imu = f_imu + np.cross(alpha, r_imu) + np.cross(omega, np.cross(omega, r_imu))
    gyro, acc = imu_measure(omega[imu_idx], f_imu[imu_idx], cfg.imu, rng)
    stamp0 = cfg.start_stamp_ns
    imu_stamps = stamp0 + np.round(t[imu_idx] * 1e9).astype(np.int64)
    gcov = np.zeros((len(imu_idx), 9))
    gcov[:, [0, 4, 8]] = cfg.imu.gyro_sigma**2
    acov = np.zeros((len(imu_idx), 9))
    acov[:, [0, 4, 8]] = cfg.imu.accel_sigma**2
    imu = ImuArrays(stamp_ns=imu_stamps, angular_velocity=gyro, linear_acceleration=acc,
                    angular_velocity_covariance=gcov, linear_acceleration_covariance=acov)

    # GPS: antenna position and velocity, noise, outages, latency in the stamp
    gidx = _nearest(t, cfg.gps.rate_hz, t_imu_end)
    r_gps = vehicle.geometry.gps_lever_arm_m
    ant = truth.position_m[gidx] + rot[gidx].apply(r_gps)
    ant_v = truth.velocity_mps[gidx] + rot[gidx].apply(np.cross(omega[gidx], r_gps))
    pos, vel, pcov, vvar = gps_measure(ant, ant_v, cfg.gps, rng)
    lat0, lon0, h0 = cfg.datum
    lat, lon, alt = pymap3d.enu2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], lat0, lon0, h0)
    lat, lon, alt = (np.asarray(x, float) for x in (lat, lon, alt))
    dark = cfg.gps.in_outage(t[gidx])
    status = np.where(dark, NAVSAT_STATUS_NO_FIX, NAVSAT_STATUS_FIX).astype(np.int8)
    lat[dark] = lon[dark] = alt[dark] = np.nan
    pcov[dark] = 0.0
    ctype = np.where(dark, COVARIANCE_TYPE_UNKNOWN, COVARIANCE_TYPE_DIAGONAL_KNOWN).astype(np.uint8)
    latency_ns = int(round(vehicle.sensors.gps_latency_s * 1e9))
    gps_stamps = stamp0 + np.round(t[gidx] * 1e9).astype(np.int64) + latency_ns
    fix = NavSatFixArrays(stamp_ns=gps_stamps, latitude_deg=lat, longitude_deg=lon, altitude_m=alt,
                          status=status, position_covariance=pcov, position_covariance_type=ctype)
    keep = ~dark
    vcov = np.zeros((int(keep.sum()), 36))
    vcov[:, [0, 7, 14]] = vvar
    vcov[:, [21, 28, 35]] = 1e6  # angular part not measured
    twist = TwistArrays(stamp_ns=gps_stamps[keep], linear=vel[keep], covariance=vcov)

    # potentiometers
    pidx = _nearest(t, cfg.pot.rate_hz, t_imu_end)
    pots = pot_measure(truth.damper_m[pidx], cfg.pot, rng)
    travel = TravelArrays(stamp_ns=stamp0 + np.round(t[pidx] * 1e9).astype(np.int64), position_m=pots,
                          names=CORNERS)

    session = SessionArrays(imu=imu, fix=fix, vel=twist, travel=travel)
    table = truth_table(truth, imu_idx)
    laps = [lap for lap in lap_boundaries(truth, line.length_m) if lap["end_s"] <= t_imu_end]
    meta: dict[str, Any] = {
        "datum": {"latitude_deg": lat0, "longitude_deg": lon0, "height_m": h0,
                  "note": "ENU origin of the truth: start/finish line, road centre"},
        "start_stamp_ns": stamp0, "seed": cfg.seed, "rates_hz": {"imu": imu_rate, "gps": cfg.gps.rate_hz,
                                                                  "pot": cfg.pot.rate_hz, "truth_grid": fine},
        "vehicle": vehicle.name, "vehicle_file": str(vehicle.source) if vehicle.source else None,
        "lap_length_m": line.length_m, "duration_s": t_imu_end, "gravity_mps2": g,
        "pot_offset_m": dict(zip(CORNERS, cfg.pot.offset_m, strict=True)),
        "gps_outages_s": [list(o) for o in cfg.gps.outages],
        "gps_latency_s": vehicle.sensors.gps_latency_s,
        "slip_truth_tyre": {
            "model": "inverse MF 6.1 (suspension_analysis.tyre.inverse.inverse_combined) of the truth "
                     "forces in the wheel axes; slip angle sign of the contract (-alpha_MF)",
            "tir_files": [str(p) for p in vehicle.tyres.tir_files],
            "camber": "ISO-W static + camber_roll_factor x body roll relative to the road",
            "camber_roll_factor": cfg.camber_roll_factor,
            "saturated_fraction": float(np.mean(truth.extra["saturated"][truth.speed_mps > 5.0]))
            if np.any(truth.speed_mps > 5.0) else 0.0,
            "sideslip_iteration_last_change_rad": float(truth.extra["beta_last_change_rad"][0]),
        },
        "slip_truth_kinematic": {
            "model": "slip_angle_kin_*: -atan(v_y / |v_x|) of each contact-point velocity in its wheel axes "
                     "(heading = steer + toe; suspension_analysis.sim.states.kinematic_slip_angle), no tyre "
                     "model; steer and sideslip from the MF iteration (each axle's mean kinematic slip = its "
                     "mean MF slip); no kinematic slip ratio (no wheel-spin model)",
        },
        "lapsim": {"mu_x": lapsim.mu_x, "mu_y": lapsim.mu_y, "mu_y_negative": lapsim.mu_y_negative,
                   "load_sensitivity": lapsim.load_sensitivity,
                   "source": "given" if cfg.lapsim else "MF 6.1 peaks x 0.9 (tyre_grip_params)"},
    }
    return SimResult(session, table, laps, truth, meta)


def write_truth(result: SimResult, out_dir: Path, compress: bool = False) -> Path:
    """Write ``truth.csv`` (``truth.csv.gz`` with ``compress``), ``truth_laps.json`` and
    ``truth_meta.json`` into ``out_dir``; returns the table's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(result.table)
    data = np.column_stack([result.table[k] for k in names])
    path = out_dir / ("truth.csv.gz" if compress else "truth.csv")
    # 7 significant digits: 0.1 mm on a 1 km coordinate, 0.001 N on a 5 kN load, far below every
    # estimator's error, and it keeps the bundled truth small
    with (gzip.open(path, "wt", newline="") if compress else open(path, "w", newline="")) as fh:
        csv.writer(fh).writerow(names)
        np.savetxt(fh, data, delimiter=",", fmt="%.7g")
    duration = float(result.table["t_s"][-1])
    distance = float(result.table["distance_m"][-1])
    (out_dir / "truth_laps.json").write_text(json.dumps(
        {"duration_s": duration, "distance_m": distance, "laps": result.laps}, indent=2) + "\n")
    (out_dir / "truth_meta.json").write_text(json.dumps(result.meta, indent=2) + "\n")
    return path
