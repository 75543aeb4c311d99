"""Arrays in, results table out: fusion -> chassis -> tyre, the offline door of the whole model.

:func:`run_pipeline` takes a :class:`~suspension_analysis.io.arrays.SessionArrays` (every contract
input topic of one bag as numpy columns), the vehicle and the two tyre models, and returns one table at
the IMU rate holding at least every ``results.csv`` column of the data contract, in its order, plus
extra columns and per-session / per-lap numbers. No rclpy, no bag reading here: the caller decodes the
bag (``io``) and writes the files (``report``).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.balance import (
    BALANCE_NAMES,
    PHASE_NAMES,
    phase_balance,
    phase_understeer,
    steer_understeer_angle,
    understeer_angle,
)
from suspension_analysis.chassis.model import ChassisOptions, ChassisResult, analyse_chassis
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.ride_height import absolute_ride_height
from suspension_analysis.chassis.slip import (
    SlipCheck,
    TyreSlip,
    invert_slip,
    kinematic_slip_angle,
    rear_slip_check,
)
from suspension_analysis.chassis.vehicle import Vehicle, imu_to_body, vehicle_setup
from suspension_analysis.chassis.wheel import WheelKinematics
from suspension_analysis.fusion.session import FusionConfig, FusionResult, fuse_session
from suspension_analysis.tyre.model import TyreModel

if TYPE_CHECKING:
    # Annotation only: importing suspension_analysis.io at run time would pull in the bag reader
    # (its package __init__ imports it), and the pipeline must not depend on it.
    from suspension_analysis.io.arrays import SessionArrays

F64 = npt.NDArray[np.float64]

RESULTS_COLUMNS: tuple[str, ...] = (
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "speed_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "ax_mps2",
    "ay_mps2",
    *(f"fz_{c}_n" for c in CORNER_SUFFIXES),
    *(f"fx_{c}_n" for c in CORNER_SUFFIXES),
    *(f"fy_{c}_n" for c in CORNER_SUFFIXES),
    "yaw_moment_nm",
    *(f"ride_height_{c}_m" for c in CORNER_SUFFIXES),
    *(f"slip_angle_{c}_rad" for c in CORNER_SUFFIXES),
    *(f"slip_ratio_{c}" for c in CORNER_SUFFIXES),
)
"""The contract's ``results.csv`` columns, in order (``interfaces.md``)."""

COVARIANCE_TYPE_UNKNOWN = 0
"""``sensor_msgs/NavSatFix`` COVARIANCE_TYPE_UNKNOWN (as in ``io.arrays``; not imported, see above)."""

TRAVEL_MAX_GAP_S = 0.05
"""Potentiometer samples further apart than this, or than :data:`TRAVEL_MAX_GAP_STEPS` of their median step
when they are logged slower, are not interpolated across (NaN in between)."""
TRAVEL_MAX_GAP_STEPS = 2.5
"""A gap in the potentiometers, in median steps: a logger at 10 Hz has 0.1 s between samples, not a gap."""


@dataclass
class PipelineResult:
    """Everything the offline model computes for a session.

    Attributes:
        columns: ordered column name -> (N,) array at the kept IMU stamps: first :data:`RESULTS_COLUMNS`,
            then extras (``fz_std_*``, ``fz_model_*``, ``fz_pot_*``, ``lifted_*``, ``fx_std_*``, ``fy_std_*``,
            ``balance``, ``phase``, ``heave_m``, ``rake_m``, slip std, ``saturated_*``, ``grip_utilisation_*``,
            ``slip_angle_kin_rl_rad``/``_rr_rad``, ``understeer_rad``, ``steer_rad`` (front road-wheel
            angle, NaN without the ``steer`` input) and ``understeer_angle_rad``).
        fusion, chassis, slip, slip_check: the stages' own results (curves, figures, diagnostics).
        summary: per-session numbers (balance shares per corner phase, transmissibility fn/zeta, damper
            quadrants, ride-height and slip cross-checks).
        laps: per-lap numbers, one dict per lap given in ``lap_times_s``.
        notes: what was missing or assumed, for the report.
    """

    columns: OrderedDict[str, F64]
    fusion: FusionResult
    chassis: ChassisResult
    slip: TyreSlip
    slip_check: SlipCheck
    summary: dict[str, object] = field(default_factory=dict)
    laps: list[dict[str, object]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _cov3(flat: F64, unknown: npt.NDArray[np.bool_] | None = None) -> F64:
    """(M, 9) row-major covariances to (M, 3, 3); NaN where ``unknown`` (the filter uses its defaults)."""
    cov = np.asarray(flat, np.float64).reshape(-1, 3, 3).copy()
    if unknown is not None:
        cov[unknown] = np.nan
    return cov


def travel_at(t_s: F64, travel_t_s: F64, travel_m: F64, max_gap_s: float | None = None) -> F64:
    """(N, k) potentiometer travel (M, k) (k = 4; or any other sampled signal, the steering angle with
    k = 1) interpolated to ``t_s`` (linear), NaN outside the data and across gaps longer than
    ``max_gap_s`` (default: the larger of :data:`TRAVEL_MAX_GAP_S` and :data:`TRAVEL_MAX_GAP_STEPS`
    median steps of ``travel_t_s``)."""
    out = np.full((t_s.size, travel_m.shape[1]), np.nan)
    if travel_t_s.size < 2:
        return out
    if max_gap_s is None:
        max_gap_s = max(TRAVEL_MAX_GAP_S, TRAVEL_MAX_GAP_STEPS * float(np.median(np.diff(travel_t_s))))
    for c in range(travel_m.shape[1]):  # four columns (one for the steering angle)
        ok = np.isfinite(travel_m[:, c])
        tc, xc = travel_t_s[ok], travel_m[ok, c]
        if tc.size < 2:
            continue
        out[:, c] = np.interp(t_s, tc, xc, left=np.nan, right=np.nan)
        j = np.clip(np.searchsorted(tc, t_s), 1, tc.size - 1)
        out[(tc[j] - tc[j - 1]) > max_gap_s, c] = np.nan
    return out


def _add(cols: OrderedDict[str, F64], pattern: str, values: F64) -> None:
    for i, c in enumerate(CORNER_SUFFIXES):
        cols[pattern.format(c)] = np.asarray(values[:, i], np.float64)


def run_pipeline(
    session: SessionArrays,
    vehicle: Vehicle,
    tyre_front: TyreModel,
    tyre_rear: TyreModel,
    fusion_config: FusionConfig | None = None,
    chassis_options: ChassisOptions | None = None,
    smooth: bool = True,
    lap_times_s: list[tuple[float, float]] | None = None,
    *,
    gps_lever_arm_m: tuple[float, float, float] | None = None,
    gps_latency_s: float | None = None,
) -> PipelineResult:
    """Run fusion, chassis and tyre models over a session.

    Args:
        session: the bag's input topics as arrays (``/imu/data`` and ``/gps/fix`` required), the IMU in
            its own axes (the vehicle file's mounting rotation turns them into body axes).
        vehicle: the car. tyre_front, tyre_rear: MF 6.1 models of each axle.
        fusion_config: fusion settings. Its ``gps_lever_arm_m`` and ``gps_latency_s`` are replaced by the
            vehicle file's (the one rule of :func:`suspension_analysis.chassis.vehicle.resolve_vehicle`,
            as in the live nodes); set them with the two overrides below.
        chassis_options: chassis settings.
        smooth: run the RTS smoother and the zero-phase chassis filters (offline best estimate).
            ``False``: the live nodes' estimate of the same messages, offline: the fusion is the live
            node's filter fed the messages in stamp order (``fuse_session(smooth=False)``, pinned
            equal to ``FusionFilter`` by test_fusion_online), the chassis the live estimator's causal
            filters and offset rule (``analyse_chassis(causal=True)``); the table then starts at the
            first IMU sample after the first GPS fix (where the live fusion starts).
        lap_times_s: optional (start, end) of each lap, s since the first IMU stamp, for per-lap numbers.
        gps_lever_arm_m: CoG to GPS antenna, body frame, m; ``None``: the vehicle file's.
        gps_latency_s: fix stamp minus measurement time, s; ``None``: the vehicle file's.

    Raises:
        suspension_analysis.fusion.errors.FusionError, ChassisModelError: bad or insufficient input.
        suspension_analysis.chassis.errors.VehicleFileError: a bad override.
    """
    setup = vehicle_setup(vehicle, gps_lever_arm_m=gps_lever_arm_m, gps_latency_s=gps_latency_s)
    cfg = replace(
        fusion_config or FusionConfig(), gps_lever_arm_m=setup.gps_lever_arm_m, gps_latency_s=setup.gps_latency_s
    )
    imu, fix = session.imu, session.fix
    # The IMU's mounting (vehicle file): rates and specific force into body axes before any model.
    gyro_b, accel_b = imu_to_body(setup.imu_rotation, imu.angular_velocity, imu.linear_acceleration)
    if len(imu) < 2:
        raise ChassisModelError("the session has fewer than 2 IMU messages")
    t0 = int(imu.stamp_ns[0])

    def rel(ns: npt.ArrayLike) -> F64:
        return (np.asarray(ns, np.int64) - t0).astype(np.float64) * 1e-9

    vel = session.vel
    fused = fuse_session(
        rel(imu.stamp_ns),
        gyro_b,
        accel_b,
        rel(fix.stamp_ns),
        fix.latitude_deg,
        fix.longitude_deg,
        fix.altitude_m,
        gps_cov_m2=_cov3(fix.position_covariance, fix.position_covariance_type == COVARIANCE_TYPE_UNKNOWN),
        gps_status=fix.status,
        gps_vel_t_s=None if vel is None or len(vel) == 0 else rel(vel.stamp_ns),
        gps_vel_enu_mps=None if vel is None or len(vel) == 0 else vel.linear,
        gps_vel_cov_m2ps2=None
        if vel is None or len(vel) == 0
        else np.asarray(vel.covariance).reshape(-1, 6, 6)[:, :3, :3].copy(),
        config=cfg,
        smooth=smooth,
    )
    t = fused.t_s
    notes: list[str] = []
    rot = Rotation.from_quat(fused.quaternion_xyzw).as_matrix()
    # Bias-corrected specific force and rates at the kept IMU samples.
    f_body = fused.accel_body_mps2 + fused.gravity_mps2 * rot[:, 2, :]
    t_imu = rel(imu.stamp_ns)
    idx = np.clip(np.searchsorted(t_imu, t), 0, len(t_imu) - 1)
    omega = gyro_b[idx] - fused.gyro_bias_radps
    travel = None
    if session.travel is not None and len(session.travel) >= 2:
        order = np.argsort(session.travel.stamp_ns, kind="stable")
        travel = travel_at(
            t, rel(session.travel.stamp_ns)[order], np.asarray(session.travel.position_m)[order]
        )
    chassis = analyse_chassis(
        vehicle, t, omega, f_body, rot, fused.velocity_enu_mps, travel, chassis_options, causal=not smooth
    )
    # Contact-point speeds from the body velocity R^T v and rates: the live node's equations (its
    # odometry twist is R^T v too); the camber came from the same WheelKinematics in analyse_chassis.
    v_body = np.einsum("nji,nj->ni", rot, fused.velocity_enu_mps)
    wheels = WheelKinematics.of(vehicle, (chassis_options or ChassisOptions()).camber_roll_factor)
    vx_wheel = wheels.contact_speed(v_body, omega)
    del rot, omega, f_body, travel, idx, v_body  # (N, 3, 3) and (N, 3) inputs of the chassis model only
    notes.extend(chassis.notes)

    slip = invert_slip(
        tyre_front,
        tyre_rear,
        chassis.forces.fx_n,
        chassis.forces.fy_n,
        chassis.fz_n,
        chassis.camber_rad,
        vx_wheel,
        vehicle.tyres.pressure_pa,
        chassis.forces.fx_std_n,
        chassis.forces.fy_std_n,
    )
    kin = kinematic_slip_angle(chassis.wheel_velocity_mps, vehicle.suspension.static_toe_rad)
    check = rear_slip_check(slip.slip_angle_rad, kin)

    cols: OrderedDict[str, F64] = OrderedDict()
    cols["t_s"] = t - 0.0  # already relative to the first IMU stamp
    for i, k in enumerate(("x_m", "y_m", "z_m")):
        cols[k] = fused.position_enu_m[:, i]
    for i, k in enumerate(("vx_mps", "vy_mps", "vz_mps")):
        cols[k] = fused.velocity_enu_mps[:, i]
    cols["speed_mps"] = fused.speed_mps
    cols["roll_rad"], cols["pitch_rad"], cols["yaw_rad"] = fused.roll_rad, fused.pitch_rad, fused.yaw_rad
    cols["ax_mps2"], cols["ay_mps2"] = fused.accel_body_mps2[:, 0], fused.accel_body_mps2[:, 1]
    _add(cols, "fz_{}_n", chassis.fz_n)
    _add(cols, "fx_{}_n", chassis.forces.fx_n)
    _add(cols, "fy_{}_n", chassis.forces.fy_n)
    cols["yaw_moment_nm"] = chassis.yaw_moment_nm
    _add(cols, "ride_height_{}_m", chassis.ride.ride_height_m)
    _add(cols, "slip_angle_{}_rad", slip.slip_angle_rad)
    _add(cols, "slip_ratio_{}", slip.slip_ratio)
    # extras
    _add(cols, "fz_std_{}_n", chassis.fz_std_n)
    _add(cols, "fz_model_{}_n", chassis.model.total_n)
    pot = chassis.potentiometer
    _add(cols, "fz_pot_{}_n", pot.total_n if pot is not None else np.full((t.size, 4), np.nan))
    _add(cols, "fz_pot_std_{}_n", pot.std_n if pot is not None else np.full((t.size, 4), np.nan))
    _add(cols, "fz_model_std_{}_n", chassis.model.std_n)
    _add(cols, "lifted_{}", chassis.lifted.astype(np.float64))  # 1: negative estimate, fz published as 0
    _add(cols, "fx_std_{}_n", chassis.forces.fx_std_n)
    _add(cols, "fy_std_{}_n", chassis.forces.fy_std_n)
    cols["balance"] = chassis.balance.astype(np.float64)
    cols["phase"] = chassis.phase.astype(np.float64)
    cols["heave_m"], cols["rake_m"] = chassis.ride.heave_m, chassis.ride.rake_m
    cols["chassis_roll_road_rad"], cols["chassis_pitch_road_rad"] = (
        chassis.ride.roll_rad,
        chassis.ride.pitch_rad,
    )
    _add(cols, "ride_height_kin_{}_m", chassis.ride_kinematic.ride_height_m)
    _add(
        cols,
        "ride_height_abs_{}_m",
        absolute_ride_height(chassis.ride.ride_height_m, vehicle.geometry.static_ride_height_m),
    )
    _add(cols, "slip_angle_std_{}_rad", slip.slip_angle_std_rad)
    _add(cols, "slip_ratio_std_{}", slip.slip_ratio_std)
    _add(cols, "saturated_{}", slip.saturated.astype(np.float64))
    _add(cols, "grip_utilisation_{}", slip.grip_utilisation)
    _add(cols, "camber_{}_rad", chassis.camber_rad)
    cols["slip_angle_kin_rl_rad"], cols["slip_angle_kin_rr_rad"] = kin[:, 2], kin[:, 3]
    for j, axis in enumerate(("x", "y", "z")):
        cols[f"alpha_{axis}_rps2"] = chassis.alpha_rps2[:, j]
    yaw_rate_min = (chassis_options or ChassisOptions()).yaw_rate_min_rps
    cols["understeer_rad"] = understeer_angle(slip.slip_angle_rad, chassis.omega_rps[:, 2], yaw_rate_min)
    # The steering understeer angle delta - L r / V (NaN without a logged steering angle): the road-wheel
    # angle (vehicle file's steering ratio) interpolated to the IMU stamps as the potentiometers are.
    cols["steer_rad"] = np.full(t.size, np.nan)
    steer = session.steer
    if steer is not None and len(steer) >= 2:
        order = np.argsort(steer.stamp_ns, kind="stable")
        road = vehicle.steering.road_wheel_rad(np.asarray(steer.angle_rad, np.float64)[order])
        cols["steer_rad"] = travel_at(t, rel(steer.stamp_ns)[order], road[:, None])[:, 0]
    cols["understeer_angle_rad"] = steer_understeer_angle(
        cols["steer_rad"], chassis.omega_rps[:, 2], cols["speed_mps"], vehicle.geometry.wheelbase_m, yaw_rate_min
    )

    summary = _summary(chassis, check)
    summary["understeer_by_phase_rad"] = understeer_by_phase(t, chassis.phase, cols["understeer_rad"])
    laps = [] if not lap_times_s else _laps(t, chassis, slip, lap_times_s)
    return PipelineResult(cols, fused, chassis, slip, check, summary, laps, notes)


def understeer_by_phase(t: F64, phase: npt.ArrayLike, understeer_rad: F64) -> dict[str, float]:
    """``{entry|apex|exit: time-weighted mean understeer angle, rad}`` (:func:`phase_understeer`)."""
    means = phase_understeer(t, phase, understeer_rad)
    return {PHASE_NAMES[p]: float(means[p]) for p in range(3)}


def _phase_table(fractions: F64) -> dict[str, dict[str, float]]:
    return {PHASE_NAMES[p]: {BALANCE_NAMES[s]: float(fractions[p, s]) for s in range(3)} for p in range(3)}


def _summary(ch: ChassisResult, check: SlipCheck) -> dict[str, object]:
    out: dict[str, object] = {
        "balance_by_phase": _phase_table(ch.phase_balance.fractions),
        "phase_seconds": {PHASE_NAMES[p]: float(ch.phase_balance.seconds[p]) for p in range(3)},
        "yaw_moment_rms_nm": float(np.sqrt(np.mean(np.square(ch.yaw_moment_nm)))),
        "rear_slip_check_rms_rad": [float(x) for x in check.rms_rad],
        "rear_slip_check_mean_rad": [float(x) for x in check.mean_rad],
        "ride_height_check_rms_m": [float(x) for x in ch.ride_check_rms_m],
        "potentiometer_offset_source": None if ch.potentiometer is None else ch.potentiometer.offset_source,
    }
    if ch.transmissibility is not None:
        out["transmissibility"] = {
            c: {
                "natural_frequency_hz": tr.natural_frequency_hz,
                "damping_ratio": tr.damping_ratio,
                # the same fit of the vehicle file's body on its springs for the measured wheel motions
                "expected_natural_frequency_hz": tr.expected_natural_frequency_hz,
                "expected_damping_ratio": tr.expected_damping_ratio,
            }
            for c, tr in zip(CORNER_SUFFIXES, ch.transmissibility, strict=True)
        }
    if ch.damper is not None:
        out["damper_quadrants_percent"] = {
            c: {
                "bump_low": h.bump_low,
                "bump_high": h.bump_high,
                "rebound_low": h.rebound_low,
                "rebound_high": h.rebound_high,
            }
            for c, h in zip(CORNER_SUFFIXES, ch.damper, strict=True)
        }
    return out


def _laps(
    t: F64, ch: ChassisResult, slip: TyreSlip, laps: list[tuple[float, float]]
) -> list[dict[str, object]]:
    out: list[dict[str, object]] = []
    for start, end in laps:  # one iteration per lap
        m = (t >= start) & (t < end)
        if m.sum() < 2:
            continue
        pb = phase_balance(t[m], ch.phase[m], ch.balance[m])
        out.append(
            {
                "start_s": float(start),
                "end_s": float(end),
                "time_s": float(end - start),
                "balance_by_phase": _phase_table(pb.fractions),
                "fz_max_n": [float(x) for x in np.nanmax(ch.fz_n[m], axis=0)],
                "fz_min_n": [float(x) for x in np.nanmin(ch.fz_n[m], axis=0)],
                "yaw_moment_rms_nm": float(np.sqrt(np.mean(np.square(ch.yaw_moment_nm[m])))),
                "saturated_fraction": [float(x) for x in slip.saturated[m].mean(axis=0)],
                "grip_utilisation_mean": [float(x) for x in np.nanmean(slip.grip_utilisation[m], axis=0)]
                if np.isfinite(slip.grip_utilisation[m]).any()
                else [float("nan")] * 4,
            }
        )
    return out
