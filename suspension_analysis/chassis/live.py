"""Causal, chunked chassis estimator for the live node (same physics as the offline path).

The offline :func:`~suspension_analysis.chassis.model.analyse_chassis` sees the whole session and uses
zero-phase filters; live, samples arrive in order and the estimate may only use the past. This class
keeps the causal filter states and the potentiometer calibration between calls; each call takes a
chunk of M samples (a node buffers a few and calls at 10-50 Hz) and runs the same vectorised
functions on it. No Python loop per sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64
from suspension_analysis.chassis.balance import balance_flag
from suspension_analysis.chassis.forces import tyre_forces, yaw_moment
from suspension_analysis.chassis.loads import (
    G,
    fuse_loads,
    model_corner_loads,
    potentiometer_std,
    standstill_mask,
    suspension_loads,
)
from suspension_analysis.chassis.model import ChassisOptions, arb_roll_stiffness, load_transfer_params
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.ride_height import ride_heights_from_potentiometers
from suspension_analysis.chassis.rigid_body import CausalDifferentiator, newton_euler, point_acceleration
from suspension_analysis.chassis.vehicle import Vehicle


@dataclass
class LiveChassisState:
    """Estimates for a chunk of M samples (arrays (M,) or (M, 4); NaN where not estimable)."""

    t_s: F64
    fz_n: F64
    fz_std_n: F64
    fz_model_n: F64
    fz_potentiometer_n: F64
    fx_n: F64
    fy_n: F64
    fx_std_n: F64
    fy_std_n: F64
    yaw_moment_nm: F64
    balance: npt.NDArray[np.uint8]
    ride_height_m: F64
    heave_m: F64
    rake_m: F64
    roll_road_rad: F64
    pitch_road_rad: F64
    ax_mps2: F64
    ay_mps2: F64
    speed_mps: F64


class LiveChassisEstimator:
    """Chunk-by-chunk chassis estimate.

    Potentiometer offsets: ``options.static_damper_travel_m`` if given, else the median reading over the
    first ``calibration_samples`` standstill samples seen; until then the potentiometer loads are NaN and
    the model alone is published.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        options: ChassisOptions | None = None,
        fs_hz: float = 200.0,
        calibration_samples: int = 100,
    ) -> None:
        self.vehicle = vehicle
        self.options = options or ChassisOptions()
        self.params = load_transfer_params(vehicle, self.options.include_tyre_roll_stiffness)
        cutoff = min(self.options.alpha_cutoff_hz, 0.4 * fs_hz)
        self._alpha = CausalDifferentiator(fs_hz, cutoff, 3)
        self._wheel_v = CausalDifferentiator(fs_hz, cutoff, 4)
        self._wheel_a = CausalDifferentiator(fs_hz, cutoff, 4)
        self.calibration_samples = calibration_samples
        self._cal: list[F64] = []
        self.static_travel: F64 | None = (
            None
            if self.options.static_damper_travel_m is None
            else np.asarray(self.options.static_damper_travel_m, np.float64)
        )
        self.fz0 = vehicle.static_corner_loads_n()
        self._last_t: float | None = None

    def reset(self) -> None:
        """Forget the filter states (after a gap or a time jump); the calibration is kept."""
        self._alpha.reset()
        self._wheel_v.reset()
        self._wheel_a.reset()
        self._last_t = None

    def update(
        self,
        t_s: npt.ArrayLike,
        omega_body_rps: npt.ArrayLike,
        specific_force_mps2: npt.ArrayLike,
        rotation: npt.ArrayLike,
        velocity_body_mps: npt.ArrayLike,
        damper_travel_m: npt.ArrayLike | None = None,
    ) -> LiveChassisState:
        """Estimate a chunk.

        Args:
            t_s: (M,) increasing times, s (later than the previous chunk; a jump back resets the filters).
            omega_body_rps: (M, 3) body rates. specific_force_mps2: (M, 3) specific force at the IMU.
            rotation: (M, 3, 3) body-to-ENU. velocity_body_mps: (M, 3) CoG velocity in body axes.
            damper_travel_m: optional (M, 4) damper readings (NaN = missing).
        """
        t = np.atleast_1d(np.asarray(t_s, np.float64))
        m = t.size
        w = np.asarray(omega_body_rps, np.float64).reshape(m, 3)
        f_imu = np.asarray(specific_force_mps2, np.float64).reshape(m, 3)
        rot = np.asarray(rotation, np.float64).reshape(m, 3, 3)
        v_body = np.asarray(velocity_body_mps, np.float64).reshape(m, 3)
        if m == 0 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ChassisModelError("live chunk: times must be finite and increasing")
        if self._last_t is not None and t[0] <= self._last_t:
            self.reset()
        self._last_t = float(t[-1])
        veh, opt = self.vehicle, self.options
        alpha = self._alpha.update(t, w)
        f = (
            f_imu
            - point_acceleration(np.zeros_like(f_imu), w, alpha, veh.geometry.imu_lever_arm_m[None])[:, 0]
        )
        _, moment = newton_euler(veh.mass.total_kg, f, veh.mass.inertia_kgm2, w, alpha)
        speed = np.linalg.norm(v_body, axis=1)
        model = model_corner_loads(
            f,
            speed,
            self.params,
            rel_std_static=opt.model_rel_std_static,
            rel_std_transfer=opt.model_rel_std_transfer,
            rel_std_aero=opt.model_rel_std_aero,
            std_dynamic_n=opt.model_std_dynamic_n,
        )
        pot = np.full((m, 4), np.nan)
        pot_std = np.full((m, 4), np.nan)
        xw = np.full((m, 4), np.nan)
        if damper_travel_m is not None:
            xd = np.asarray(damper_travel_m, np.float64).reshape(m, 4)
            if self.static_travel is None:
                still = standstill_mask(speed, f, opt.standstill_speed_mps) & np.all(np.isfinite(xd), axis=1)
                self._cal.extend(xd[still])
                if len(self._cal) >= self.calibration_samples:
                    self.static_travel = np.median(np.asarray(self._cal), axis=0)
                    self._cal = []
            mr = veh.suspension.motion_ratio
            xw_all = (xd - (self.static_travel if self.static_travel is not None else 0.0)) * mr
            # Hold the last value through a missing reading so the filters stay sane; the output stays NaN.
            filled = np.where(np.isfinite(xw_all), xw_all, 0.0)
            vw = self._wheel_v.update(t, filled)
            aw = self._wheel_a.update(t, vw)
            if self.static_travel is not None:
                f_cz = point_acceleration(f, w, alpha, veh.geometry.corners_m)[:, :, 2]
                pot = suspension_loads(
                    xw_all,
                    vw,
                    aw,
                    self.fz0,
                    veh.suspension.wheel_rate_n_per_m,
                    veh.mass.unsprung_corner_kg(),
                    f_cz,
                    (float(veh.geometry.track_m[0]), float(veh.geometry.track_m[1])),
                    arb_roll_stiffness(veh),
                    veh.suspension.damping_n_s_per_m,
                    unsprung_height_m=np.repeat(veh.tyres.loaded_radius_m, 2),
                    specific_force_xy=f[:, :2],
                    wheelbase_m=veh.geometry.wheelbase_m,
                )
                pot_std = potentiometer_std(
                    xw_all,
                    mr,
                    veh.suspension.wheel_rate_n_per_m,
                    opt.pot_noise_std_m,
                    opt.pot_rel_std_rate,
                    opt.pot_std_damper_n,
                )
                pot_std = np.where(np.isfinite(pot), pot_std, np.nan)
                xw = xw_all
        fz, fz_std = fuse_loads(model.total_n, model.std_n, pot, pot_std)
        forces = tyre_forces(
            f,
            moment[:, 2],
            speed,
            fz,
            veh.mass.total_kg,
            veh.geometry.corners_m,
            veh.aero.cda_m2,
            veh.aero.air_density_kg_per_m3,
            veh.drivetrain.drive_front_fraction,
            veh.drivetrain.brake_balance_front,
            fx_yaw_coupling=opt.fx_yaw_coupling,
        )
        mz = yaw_moment(forces.fx_n, forces.fy_n, veh.geometry.corners_m, opt.fx_yaw_coupling)
        flag = balance_flag(mz, w[:, 2], opt.balance_threshold_nm, opt.yaw_rate_min_rps)
        ride = ride_heights_from_potentiometers(
            xw,
            fz,
            self.fz0,
            veh.tyres.vertical_stiffness_n_per_m,
            veh.geometry.corners_m,
            veh.geometry.ride_height_points_m,
        )
        accel = f - G * rot[:, 2, :]  # gravity removed, body axes (R^T e_up is the third row of R)
        return LiveChassisState(
            t,
            fz,
            fz_std,
            model.total_n,
            pot,
            forces.fx_n,
            forces.fy_n,
            forces.fx_std_n,
            forces.fy_std_n,
            mz,
            flag,
            ride.ride_height_m,
            ride.heave_m,
            ride.rake_m,
            ride.roll_rad,
            ride.pitch_rad,
            accel[:, 0],
            accel[:, 1],
            speed,
        )
