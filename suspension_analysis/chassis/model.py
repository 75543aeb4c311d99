"""The whole chassis model over a session: rigid body, loads, forces, balance, ride heights, dynamics.

One entry point, :func:`analyse_chassis`, takes whole arrays (the offline door; the live node calls
the same building blocks sample by sample) and a :class:`~suspension_analysis.chassis.vehicle.Vehicle`.
Body frame ISO 8855, world ENU, corner order fl, fr, rl, rr.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis import _dual
from suspension_analysis.chassis._checks import F64, as_array, check_time, same_length
from suspension_analysis.chassis.aero_fit import AeroOffsetFit, AeroPrior
from suspension_analysis.chassis.balance import (
    PhaseBalance,
    balance_flag,
    corner_phases,
    phase_balance,
)
from suspension_analysis.chassis.forces import TyreForces, tyre_forces, yaw_moment
from suspension_analysis.chassis.loads import (
    FitRows,
    LoadTransferParams,
    ModelLoads,
    PotentiometerLoads,
    aero_drag,
    fuse_loads,
    measured_downforce,
    model_corner_loads,
    no_aero_loads,
    offset_jacobian,
    potentiometer_corner_loads,
    shared_load_var,
    standstill_mask,
)
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.plausibility import lifted_loads, vehicle_fit_warnings
from suspension_analysis.chassis.ride_height import (
    CausalKinematicRideHeights,
    RideHeights,
    axle_ride_heights,
    highpass,
    ride_heights_from_potentiometers,
    ride_heights_kinematic,
    road_attitude,
)
from suspension_analysis.chassis.rigid_body import (
    CausalDifferentiator,
    angular_acceleration,
    newton_euler,
    parallel_axis,
    point_acceleration,
    point_velocity,
    rotate_inertia,
)
from suspension_analysis.chassis.transmissibility import (
    DamperHistogram,
    Transmissibility,
    corner_transmissibilities,
    damper_histograms,
    sprung_body,
)
from suspension_analysis.chassis.vehicle import Vehicle
from suspension_analysis.chassis.wheel import ISO_CAMBER_SIGN as ISO_CAMBER_SIGN  # re-exported
from suspension_analysis.chassis.wheel import WheelKinematics


@dataclass(frozen=True)
class ChassisOptions:
    """Tuning of the chassis analysis (defaults suit a 100-500 Hz IMU on a prototype).

    Attributes:
        alpha_method, alpha_window_s, alpha_cutoff_hz: filtered differentiation of the gyro
            (see :func:`rigid_body.angular_acceleration`). 80 ms quadratic fits gave the lowest yaw
            moment error against the simulator's truth (gyro noise against lag; 50 ms: +15 %, 150 ms: +40 %).
        alpha_fast_window_s: the window for point accelerations (corners, IMU lever arm), which must keep
            the ride modes.
        include_tyre_roll_stiffness: split the lateral transfer by suspension and tyre roll stiffness in
            series (what the car does in steady state) rather than by the suspension alone.
        model_rel_std_static, model_rel_std_transfer, model_rel_std_aero, model_std_dynamic_n: 1-sigma
            of the load-transfer model (see :func:`loads.model_corner_loads`).
        pot_noise_std_m, pot_rel_std_rate, pot_std_damper_n: 1-sigma of the potentiometer loads.
        pot_road_loss_fraction: share of the road-input load (the model's dynamic floor) the
            potentiometer loads lose to the rate filters, which makes the two errors correlated
            (:func:`loads.shared_load_var`; 0 fuses them as independent). The simulated car shows 0.075 at
            200 Hz (covariance 4.6e3 to 4.9e3 N^2 per corner against 250 N of floor), the independent
            F1 car less; 0.04 keeps the fusion on the safe side of both.
        standstill_speed_mps: speed below which a sample can calibrate the potentiometer offsets.
        calibration_samples: complete standstill samples whose median reading gives the offsets (the
            first that many live and causal, all of them offline, when there are that many).
        model_mean_after_s: without a standstill or static readings, the offsets come from the joint
            fit with the aero coefficients (:mod:`aero_fit`): over the whole session offline, over the
            samples so far live and causal, once this many seconds of complete readings have been seen.
        aero_fit_correlation_s: time over which the joint fit's residuals (model errors) stay
            correlated, s: the data of that many seconds count as one independent row.
        calibration_window_s: optional (start, end) in session seconds whose samples calibrate instead of
            the standstill ones (offline only; all of the window's samples count, at most
            ``calibration_samples`` of them causally). It outranks ``static_damper_travel_m``.
        static_damper_travel_m: optional damper readings at static load (e.g. zeroed on the set-up pad),
            m: the offsets, when given (no standstill or fitted offsets then); unset, the vehicle file's
            ``sensors.potentiometer_static_m`` when it has them.
        travel_cutoff_hz: low-pass cut-off of the travel rates (damping and unsprung-inertia terms of
            the potentiometer loads), Hz, at most 0.4 fs: zero-phase offline, causal live (the same
            2nd-order Butterworth, see :class:`loads.CausalRates`).
        balance_threshold_nm: yaw moment beyond which the car is flagged under/oversteering, N m.
        yaw_rate_min_rps: yaw rate below which the car is on a straight (neutral), rad/s.
        corner_ay_min_mps2, corner_min_duration_s, apex_fraction: corner phase detection.
        camber_roll_factor: change of ISO camber per radian of body roll relative to the road (1 = the
            wheels lean with the body; double wishbones recover part of it). Not in the vehicle file
            (its schema has no camber gain), hence here.
        kinematic_highpass_hz: high-pass of the kinematic ride-height cross-check, Hz.
        transmissibility_segment_s: Welch segment for the transmissibility, s.
        fx_yaw_coupling: count the yaw moment of the left/right Fx split (see :mod:`forces`).
    """

    alpha_method: str = "savgol"
    alpha_window_s: float = 0.08
    alpha_fast_window_s: float = 0.05
    alpha_cutoff_hz: float = 15.0
    include_tyre_roll_stiffness: bool = True
    model_rel_std_static: float = 0.01
    model_rel_std_transfer: float = 0.05
    model_rel_std_aero: float = 0.08
    model_std_dynamic_n: float = 250.0
    pot_noise_std_m: float = 3e-5
    pot_rel_std_rate: float = 0.02
    pot_std_damper_n: float = 40.0
    pot_road_loss_fraction: float = 0.04
    standstill_speed_mps: float = 0.3
    calibration_samples: int = 100
    model_mean_after_s: float = 2.0
    aero_fit_correlation_s: float = 0.5
    calibration_window_s: tuple[float, float] | None = None
    static_damper_travel_m: tuple[float, float, float, float] | None = None
    travel_cutoff_hz: float = 60.0
    balance_threshold_nm: float = 250.0
    yaw_rate_min_rps: float = 0.05
    corner_ay_min_mps2: float = 5.0
    corner_min_duration_s: float = 0.5
    apex_fraction: float = 0.2
    camber_roll_factor: float = 1.0
    kinematic_highpass_hz: float = 0.5
    transmissibility_segment_s: float = 4.0
    fx_yaw_coupling: bool = False

    @property
    def shared_load_var_n2(self) -> float:
        """Covariance of the model's and the potentiometers' load errors, N^2 (:func:`loads.fuse_loads`)."""
        return shared_load_var(self.model_std_dynamic_n, self.pot_road_loss_fraction)

    @property
    def model_std_kw(self) -> dict[str, float]:
        """The 1-sigma keywords of :func:`loads.model_corner_loads` and :func:`loads.model_load_std`."""
        return {
            "rel_std_static": self.model_rel_std_static,
            "rel_std_transfer": self.model_rel_std_transfer,
            "rel_std_aero": self.model_rel_std_aero,
            "std_dynamic_n": self.model_std_dynamic_n,
        }


def load_transfer_params(vehicle: Vehicle, include_tyre_roll_stiffness: bool = True) -> LoadTransferParams:
    """The numbers :func:`loads.model_corner_loads` needs, from a vehicle file."""
    k = (
        vehicle.effective_roll_stiffness_n_m_per_rad()
        if include_tyre_roll_stiffness
        else vehicle.suspension.roll_stiffness_n_m_per_rad
    )
    c = vehicle.geometry.corners_m
    fz0 = vehicle.static_corner_loads_n()
    return LoadTransferParams(
        mass_kg=vehicle.mass.total_kg,
        static_fz_n=(float(fz0[0]), float(fz0[1]), float(fz0[2]), float(fz0[3])),
        corner_xyz_m=tuple(tuple(float(v) for v in row) for row in c),
        cog_height_m=vehicle.geometry.cog_height_m,
        roll_stiffness_front_nm_per_rad=float(k[0]),
        roll_stiffness_rear_nm_per_rad=float(k[1]),
        cl_a_front_m2=float(vehicle.aero.cza_m2[0]),
        cl_a_rear_m2=float(vehicle.aero.cza_m2[1]),
        air_density_kg_m3=vehicle.aero.air_density_kg_per_m3,
        drag_area_m2=vehicle.aero.cda_m2,
        drag_height_m=vehicle.drag_height_m(),
        unsprung_axle_kg=(float(vehicle.mass.unsprung_kg[0]), float(vehicle.mass.unsprung_kg[1])),
        unsprung_height_m=(float(vehicle.tyres.loaded_radius_m[0]), float(vehicle.tyres.loaded_radius_m[1])),
    )


def given_static_travel(vehicle: Vehicle, options: ChassisOptions) -> F64 | None:
    """(4,) damper readings at static load, m: the options', else the vehicle file's, else None."""
    if options.static_damper_travel_m is not None:
        return np.asarray(options.static_damper_travel_m, np.float64)
    s = vehicle.sensors.potentiometer_static_m
    return None if s is None else np.asarray(s, np.float64)


def vehicle_offset_jacobian(vehicle: Vehicle) -> F64:
    """(4, 4) :func:`loads.offset_jacobian` of the vehicle file."""
    sus, g = vehicle.suspension, vehicle.geometry
    return offset_jacobian(
        sus.motion_ratio,
        sus.wheel_rate_n_per_m,
        (float(g.track_m[0]), float(g.track_m[1])),
        arb_roll_stiffness(vehicle),
    )


def offset_fit(vehicle: Vehicle, options: ChassisOptions, fs_hz: float) -> AeroOffsetFit:
    """A fresh joint offset / aero fit: prior at the vehicle file's CzA and drag height, residuals
    correlated over ``options.aero_fit_correlation_s``."""
    prior = AeroPrior.of(float(vehicle.aero.cza_m2[0]), float(vehicle.aero.cza_m2[1]), vehicle.drag_height_m())
    kappa = max(1.0, options.aero_fit_correlation_s * fs_hz)
    g = vehicle.geometry
    return AeroOffsetFit(
        vehicle_offset_jacobian(vehicle), g.wheelbase_m, prior, kappa, (float(g.track_m[0]), float(g.track_m[1]))
    )


def fit_rows(
    params: LoadTransferParams, model: ModelLoads, speed_mps: F64, specific_force_y: F64, std_kw: dict[str, float]
) -> FitRows:
    """The joint fit's inputs (:class:`loads.FitRows`) from the model loads, the speed, m/s, and the
    lateral specific force at the CoG, m/s^2 (each (N,))."""
    drag = np.asarray(aero_drag(speed_mps, params.drag_area_m2, params.air_density_kg_m3), np.float64)
    a, b, _, _ = params.geometry
    m0, s0 = no_aero_loads(
        model.total_n,
        model.static_n + model.vertical_n,
        model.longitudinal_n + model.lateral_n,
        model.aero_n,
        drag,
        params.drag_height,
        a + b,
        std_kw,
    )
    q = 0.5 * params.air_density_kg_m3 * np.square(speed_mps)
    systematic = (
        (model.static_n + model.vertical_n, std_kw["rel_std_static"]),
        (model.longitudinal_n + model.lateral_n, std_kw["rel_std_transfer"]),
    )
    return FitRows(m0, s0, q, drag, roll_moment(params, specific_force_y), systematic)


def roll_moment(params: LoadTransferParams, specific_force_y: F64 | float) -> F64:
    """Roll moment of the lateral inertia about the road, ``m h f_y``, N m (float or array)."""
    return np.asarray(params.mass_kg * params.cog_height_m * specific_force_y)


def aero_map_inputs(wheel_travel_m: Any, pot_fz_n: Any, static_fz_n: Any) -> tuple[Any, Any]:
    """Wheel travel and tyre loads, shaped like the inputs ((N, 4) or one (4,) row, or one corner's
    floats: the live per-sample path), at which the ride heights for the aero map are taken (before the
    map's downforce is known): the potentiometer estimate, with a missing travel at static and a missing
    potentiometer load at the static load."""
    xw = _dual.where(_dual.isfinite(wheel_travel_m), wheel_travel_m, 0.0)
    return xw, _dual.where(_dual.isfinite(pot_fz_n), pot_fz_n, static_fz_n)


def arb_roll_stiffness(vehicle: Vehicle) -> tuple[float, float]:
    """(front, rear) anti-roll-bar roll stiffness ``k_bar t^2``, N m/rad, from the vehicle file."""
    k = vehicle.anti_roll_bar_rate_n_per_m() * vehicle.geometry.track_m**2
    return float(k[0]), float(k[1])


@dataclass
class ChassisResult:
    """Everything the chassis model computes over a session (N samples). See the field docs of each part.

    Attributes:
        t_s: (N,) s. specific_force_mps2: (N, 3) at the CoG, body. omega_rps, alpha_rps2: (N, 3) body.
        force_n, moment_nm: (N, 3) Newton-Euler resultant about the CoG, body axes.
        model, potentiometer: the two load estimates (``potentiometer`` None without travel data).
        fz_n, fz_std_n: (N, 4) fused vertical loads and their 1-sigma, N.
        forces: per-wheel Fx, Fy. yaw_moment_nm: (N,). balance: (N,) uint8 flag. phase: (N,) int8.
        phase_balance: balance share per corner phase.
        ride: ride heights (potentiometer method, or the kinematic one without travel data).
        ride_kinematic: the kinematic cross-check (high-passed).
        ride_check_rms_m: (4,) RMS difference of the two methods in the kinematic band, m
            (NaN without travel).
        camber_rad: (N, 4) ISO-W inclination (static plus roll-induced), rad.
        wheel_velocity_mps: (N, 4, 3) velocity of each contact point, body axes, m/s.
        transmissibility: per corner (None without travel). damper: per corner (None without travel).
        inertia_world_kgm2: (N, 3, 3) the CoG inertia tensor rotated with the chassis, ``R I R^T`` (ENU axes).
        corner_inertia_kgm2: (4, 3, 3) the whole car's inertia about each tyre contact (parallel axis),
            body axes, as the study tabulates them.
        notes: what was assumed or left out, for the report.
        lifted: (N, 4) wheels whose load estimate was negative: published as 0 in ``fz_n`` (σ kept).
        warnings: the vehicle file does not fit the data (:func:`plausibility.vehicle_fit_warnings`).
        downforce_pot_n: (N, 2) front, rear axle downforce the potentiometers see, N
            (:func:`loads.measured_downforce`; NaN without travel data).
    """

    t_s: F64
    specific_force_mps2: F64
    omega_rps: F64
    alpha_rps2: F64
    force_n: F64
    moment_nm: F64
    model: ModelLoads
    potentiometer: PotentiometerLoads | None
    fz_n: F64
    fz_std_n: F64
    forces: TyreForces
    yaw_moment_nm: F64
    balance: npt.NDArray[np.uint8]
    phase: npt.NDArray[np.int8]
    phase_balance: PhaseBalance
    ride: RideHeights
    ride_kinematic: RideHeights
    ride_check_rms_m: F64
    camber_rad: F64
    wheel_velocity_mps: F64
    transmissibility: list[Transmissibility] | None
    damper: list[DamperHistogram] | None
    inertia_world_kgm2: F64 = field(default_factory=lambda: np.zeros((0, 3, 3)))
    corner_inertia_kgm2: F64 = field(default_factory=lambda: np.zeros((4, 3, 3)))
    notes: list[str] = field(default_factory=list)
    lifted: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 4), bool))
    warnings: list[str] = field(default_factory=list)
    downforce_pot_n: F64 = field(default_factory=lambda: np.zeros((0, 2)))


def _fill_gaps(x: F64) -> F64:
    """(N, 4) copy with NaN runs linearly interpolated per column (all-NaN columns become 0)."""
    out = x.copy()
    idx = np.arange(x.shape[0])
    for c in range(x.shape[1]):  # four columns
        good = np.isfinite(x[:, c])
        if not good.all():
            out[:, c] = np.interp(idx, idx[good], x[good, c]) if good.any() else 0.0
    return out


def _checked_inputs(
    t_s: npt.ArrayLike,
    omega_body_rps: npt.ArrayLike,
    specific_force_imu_mps2: npt.ArrayLike,
    rotation: npt.ArrayLike,
    velocity_enu_mps: npt.ArrayLike,
    damper_travel_m: npt.ArrayLike | None,
) -> tuple[F64, F64, F64, F64, F64, F64 | None]:
    """The inputs of :func:`analyse_chassis` as checked float arrays: (t, omega, specific force, rotation,
    velocity, travel); travel None when not given or all NaN.

    Raises:
        ChassisModelError: bad shapes, non-finite or non-increasing time.
    """
    t = as_array("t_s", t_s, (None,))
    check_time(t)
    w = as_array("omega_body_rps", omega_body_rps, (None, 3))
    f_imu = as_array("specific_force_imu_mps2", specific_force_imu_mps2, (None, 3))
    rot = as_array("rotation", rotation, (None, 3, 3))
    v_enu = as_array("velocity_enu_mps", velocity_enu_mps, (None, 3))
    n = same_length(
        t_s=t, omega_body_rps=w, specific_force_imu_mps2=f_imu, rotation=rot, velocity_enu_mps=v_enu
    )
    travel = None
    if damper_travel_m is not None:
        travel = as_array("damper_travel_m", damper_travel_m, (n, 4))
        if not np.any(np.isfinite(travel)):
            travel = None
    for name, arr in (
        ("omega_body_rps", w),
        ("specific_force_imu_mps2", f_imu),
        ("rotation", rot),
        ("velocity_enu_mps", v_enu),
    ):
        if not np.all(np.isfinite(arr)):
            raise ChassisModelError(f"{name} has non-finite values")
    return t, w, f_imu, rot, v_enu, travel


def _body_kinematics(
    vehicle: Vehicle, opt: ChassisOptions, t: F64, w: F64, f_imu: F64, causal: bool
) -> tuple[F64, F64, F64, F64, F64]:
    """Angular acceleration (N, 3) rad/s^2, the specific force moved to the CoG (N, 3) m/s^2, the vertical
    specific force at the four corners (N, 4) m/s^2 and the Newton-Euler force (N, 3) N and moment (N, 3)
    N m about the CoG, body axes."""
    n = t.size
    geo = vehicle.geometry
    corners = geo.corners_m
    # Two bandwidths: the body moments (yaw balance, Fy split, yaw moment) follow the path and are
    # slow, so they take the smoother derivative; point accelerations at the corners and the IMU must
    # keep the ride modes (roll/pitch at 4-8 Hz), so they take the short window.
    # Causal: the live estimator's one differentiator for both (it cannot wait for a smoother one).
    if causal:
        fs = 1.0 / float(np.median(np.diff(t))) if n > 1 else 1.0
        alpha = CausalDifferentiator(fs, min(opt.alpha_cutoff_hz, 0.4 * fs), 3).update(t, w)
        alpha_fast = alpha
    else:
        alpha = angular_acceleration(
            t, w, method=opt.alpha_method, window_s=opt.alpha_window_s, cutoff_hz=opt.alpha_cutoff_hz
        )
        alpha_fast = angular_acceleration(
            t, w, method=opt.alpha_method, window_s=opt.alpha_fast_window_s, cutoff_hz=opt.alpha_cutoff_hz
        )
    # Move the specific force from the IMU to the CoG: f_G = f_P - (alpha x r + omega x (omega x r)).
    lever = geo.imu_lever_arm_m
    f = f_imu - (point_acceleration(np.zeros_like(f_imu), w, alpha_fast, lever[None])[:, 0, :])
    # vertical specific force at the four corners (potentiometer loads)
    f_corner_z = point_acceleration(f, w, alpha_fast, corners, component=2)
    force, moment = newton_euler(vehicle.mass.total_kg, f, vehicle.mass.inertia_kgm2, w, alpha)
    return alpha, f, f_corner_z, force, moment


def _fused_loads(
    vehicle: Vehicle,
    opt: ChassisOptions,
    t: F64,
    travel: F64 | None,
    f: F64,
    f_corner_z: F64,
    speed: F64,
    params: LoadTransferParams,
    model: ModelLoads,
    causal: bool,
    notes: list[str],
) -> tuple[ModelLoads, PotentiometerLoads | None, F64, F64, F64]:
    """The potentiometer loads (offsets by the one offset rule) fused with the model's.

    Returns (model loads, redone at the potentiometer ride heights when the vehicle has an aero map;
    potentiometer loads or None without travel; (N, 4) fused Fz and its 1-sigma, N; (N, 2) axle downforce
    the potentiometers see, N). Appends what it assumed to ``notes``.
    """
    n = t.size
    geo = vehicle.geometry
    corners = geo.corners_m
    model_kw = opt.model_std_kw
    fz0 = vehicle.static_corner_loads_n()
    kt = vehicle.tyres.vertical_stiffness_n_per_m
    pot: PotentiometerLoads | None = None
    downforce_pot = np.full((n, 2), np.nan)
    if travel is not None:
        # One offset rule (loads.session_offsets, causal loads.OffsetCalibration): a calibration window
        # if given, else the static travel if given, else the standstill samples, else the model mean.
        static_travel = given_static_travel(vehicle, opt)
        n_cal = opt.calibration_samples
        if opt.calibration_window_s is not None:
            t_rel = t - t[0]
            cal = (t_rel >= opt.calibration_window_s[0]) & (t_rel <= opt.calibration_window_s[1])
            n_cal = max(1, min(n_cal, int((cal & np.all(np.isfinite(travel), axis=1)).sum())))
            static_travel = None
        else:
            cal = standstill_mask(speed, f, opt.standstill_speed_mps)

        fs_fit = 1.0 / float(np.median(np.diff(t))) if n > 1 else 1.0

        def pot_loads(rows: FitRows) -> PotentiometerLoads:
            return potentiometer_corner_loads(
                t,
                travel,
                vehicle.suspension.motion_ratio,
                vehicle.suspension.wheel_rate_n_per_m,
                fz0,
                vehicle.mass.unsprung_corner_kg(),
                f_corner_z,
                (float(geo.track_m[0]), float(geo.track_m[1])),
                arb_roll_stiffness_nm_per_rad=arb_roll_stiffness(vehicle),
                wheel_damping_n_s_per_m=vehicle.suspension.damping_n_s_per_m,
                calibration=cal,
                static_damper_travel_m=static_travel,
                unsprung_height_m=np.repeat(vehicle.tyres.loaded_radius_m, 2),
                specific_force_xy=f[:, :2],
                wheelbase_m=geo.wheelbase_m,
                fit_rows=rows,
                aero_fit=offset_fit(vehicle, opt, fs_fit),
                rate_cutoff=opt.travel_cutoff_hz,
                travel_noise_std_m=opt.pot_noise_std_m,
                rel_std_rate=opt.pot_rel_std_rate,
                std_damper_n=opt.pot_std_damper_n,
                causal=causal,
                calibration_samples=n_cal,
                fit_after_s=opt.model_mean_after_s,
            )

        # The joint fit's rows hold the model without its aero: the same with the map's CzA.
        rows = fit_rows(params, model, speed, f[:, 1], model_kw)
        pot = pot_loads(rows)
        downforce_pot = measured_downforce(pot.total_n, rows, params.drag_height, geo.wheelbase_m)
        aero_map = vehicle.aero.ride_height_map
        if aero_map is not None:
            # Downforce depends on ride height: evaluate the map at the potentiometer ride heights and
            # redo the model.
            xw0, fz_pot0 = aero_map_inputs(pot.wheel_travel_m, pot.total_n, fz0)
            rh0 = ride_heights_from_potentiometers(xw0, fz_pot0, fz0, kt, corners, geo.ride_height_points_m)
            cza_f, cza_r = aero_map.cza_axles(*axle_ride_heights(rh0.ride_height_m))
            model = model_corner_loads(f, speed, params, cl_a_front_m2=cza_f, cl_a_rear_m2=cza_r, **model_kw)
        if pot.offset_source == "aero_fit":
            notes.append(
                "no standstill and no static potentiometer readings: offsets fitted jointly with the aero "
                "coefficients over the session"
            )
        fz, fz_std = fuse_loads(model.total_n, model.std_n, pot.total_n, pot.std_n, opt.shared_load_var_n2)
    else:
        notes.append(
            "no suspension travel: loads from the rigid-body model alone, ride heights kinematic, "
            "no transmissibility"
        )
        fz, fz_std = model.total_n.copy(), model.std_n.copy()

    return model, pot, fz, fz_std, downforce_pot


def _ride_and_spectra(
    vehicle: Vehicle,
    opt: ChassisOptions,
    t: F64,
    v_enu: F64,
    w: F64,
    rot: F64,
    f: F64,
    pot: PotentiometerLoads | None,
    fz: F64,
    notes: list[str],
    causal: bool = False,
) -> tuple[RideHeights, RideHeights, F64, list[Transmissibility] | None, list[DamperHistogram] | None]:
    """Ride heights (potentiometers, or kinematic without travel), the kinematic cross-check and its
    (4,) RMS difference, m, and from the potentiometers the transmissibility (from ``f``, the (N, 3)
    specific force at the CoG, body axes, m/s^2, the body rates ``w`` and the wheel travel) and damper
    histograms.

    ``causal``: the live estimator's ride heights (:class:`~suspension_analysis.chassis.live.LiveChassisEstimator`):
    without travel the causal kinematic ones (:class:`ride_height.CausalKinematicRideHeights`), and with
    travel the roll and pitch relative to the road from them where the potentiometer plane is unknown
    (:func:`ride_height.road_attitude`). The cross-check stays the zero-phase one.

    Raises:
        ChassisModelError: no travel data and fewer than 30 samples.
    """
    n = t.size
    geo = vehicle.geometry
    corners = geo.corners_m
    fz0 = vehicle.static_corner_loads_n()
    kt = vehicle.tyres.vertical_stiffness_n_per_m
    ride_kin = (
        ride_heights_kinematic(t, v_enu, w, rot, geo.ride_height_points_m, opt.kinematic_highpass_hz)
        if n >= 30
        else None
    )
    if causal:
        # the causal kinematic ride heights, at the rate the live estimator is built with
        fs = 1.0 / float(np.median(np.diff(t))) if n > 1 else 1.0
        kin_est = CausalKinematicRideHeights(fs, geo.ride_height_points_m, opt.kinematic_highpass_hz)
        kin_c = kin_est.update(t, v_enu, w, rot)
    trans: list[Transmissibility] | None = None
    damp: list[DamperHistogram] | None = None
    check = np.full(4, np.nan)
    if pot is not None:
        # Ride heights are NaN where a corner's travel is missing (never a guess); the spectral and
        # filtered cross-checks need gap-free signals and use the travel interpolated over the gaps.
        ride = ride_heights_from_potentiometers(
            pot.wheel_travel_m, fz, fz0, kt, corners, geo.ride_height_points_m
        )
        xw = _fill_gaps(pot.wheel_travel_m)
        if ride_kin is not None:
            ride_filled = ride_heights_from_potentiometers(xw, fz, fz0, kt, corners, geo.ride_height_points_m)
            diff = highpass(t, ride_filled.ride_height_m, opt.kinematic_highpass_hz) - ride_kin.ride_height_m
            check = np.sqrt(np.mean(np.square(diff), axis=0))
            del ride_filled, diff  # (N, 4) intermediates: free them before the next stage
        damp = damper_histograms(
            pot.damper_velocity_mps, vehicle.dampers.knee_bump_mps, vehicle.dampers.knee_rebound_mps
        )
        if n >= 64:
            fs = 1.0 / float(np.median(np.diff(t)))
            # Chassis corner vertical acceleration a_c (specific force; its mean, gravity, is removed per
            # segment) and the wheel travel: the wheel's acceleration a_c + x_w'' is formed in the
            # frequency domain (corner_transmissibilities: no drift, no differencing loss).
            # The angular-acceleration term of the corners' acceleration is formed there too, from the
            # gyro, so that a_c keeps the roll and pitch motion that a time-domain derivative filters.
            a_c = point_acceleration(f, w, np.zeros_like(w), corners, component=2)
            try:
                trans = corner_transmissibilities(
                    fs, a_c, xw, w, corners, segment_s=opt.transmissibility_segment_s, body=sprung_body(vehicle)
                )
            except ChassisModelError as exc:
                notes.append(f"transmissibility: {exc}")
                trans = None
            del a_c
        del xw
        if causal:
            attitude = road_attitude(ride.roll_rad, ride.pitch_rad, kin_c.roll_rad, kin_c.pitch_rad)
            ride.roll_rad, ride.pitch_rad = attitude
    elif causal:
        ride = kin_c
    else:
        if ride_kin is None:
            raise ChassisModelError("ride heights without travel data need at least 30 samples")
        ride = ride_kin

    return ride, ride if ride_kin is None else ride_kin, check, trans, damp


def analyse_chassis(
    vehicle: Vehicle,
    t_s: npt.ArrayLike,
    omega_body_rps: npt.ArrayLike,
    specific_force_imu_mps2: npt.ArrayLike,
    rotation: npt.ArrayLike,
    velocity_enu_mps: npt.ArrayLike,
    damper_travel_m: npt.ArrayLike | None = None,
    options: ChassisOptions | None = None,
    causal: bool = False,
) -> ChassisResult:
    """Run the chassis model over a whole session.

    Offline best estimate by default: zero-phase derivatives, offsets from the whole session. With
    ``causal`` the loads are what the live estimator (:class:`~suspension_analysis.chassis.live.LiveChassisEstimator`)
    publishes sample by sample: its causal angular-acceleration and travel-rate filters and its offset
    rule as the samples arrive (``test_chassis_causal`` pins the two equal).

    Args:
        vehicle: the car.
        t_s: (N,) time, s, strictly increasing, nearly uniform (the IMU stamps).
        omega_body_rps: (N, 3) bias-corrected body rates, rad/s.
        specific_force_imu_mps2: (N, 3) bias-corrected specific force at the IMU, body frame, m/s^2; it is
            moved to the CoG with the IMU lever arm of the vehicle file.
        rotation: (N, 3, 3) body-to-ENU rotation (fused attitude).
        velocity_enu_mps: (N, 3) fused CoG velocity, ENU, m/s.
        damper_travel_m: optional (N, 4) potentiometer readings at the same stamps, m, bump positive.
        options: :class:`ChassisOptions`.
        causal: the live estimator's causal filters and offsets (see above).

    Raises:
        ChassisModelError: bad shapes, non-finite or non-increasing time.
    """
    opt = options or ChassisOptions()
    notes: list[str] = []
    t, w, f_imu, rot, v_enu, travel = _checked_inputs(
        t_s, omega_body_rps, specific_force_imu_mps2, rotation, velocity_enu_mps, damper_travel_m
    )
    geo = vehicle.geometry
    corners = geo.corners_m
    alpha, f, f_corner_z, force, moment = _body_kinematics(vehicle, opt, t, w, f_imu, causal)
    # R^T v as three row-scaled adds (einsum over the (N, 3, 3) stack is several times slower)
    v_body = v_enu[:, 0, None] * rot[:, 0, :] + v_enu[:, 1, None] * rot[:, 1, :] + v_enu[:, 2, None] * rot[:, 2, :]
    speed = np.linalg.norm(v_enu, axis=1)

    params = load_transfer_params(vehicle, opt.include_tyre_roll_stiffness)
    model_kw = opt.model_std_kw
    model = model_corner_loads(f, speed, params, **model_kw)
    fz0 = vehicle.static_corner_loads_n()
    model, pot, fz, fz_std, downforce_pot = _fused_loads(
        vehicle, opt, t, travel, f, f_corner_z, speed, params, model, causal, notes
    )
    fz_raw = fz
    warnings = vehicle_fit_warnings(
        fz_raw, model.total_n, model.std_n, None if pot is None else pot.total_n,
        None if pot is None else pot.std_n, fz0,
    )  # fmt: skip
    fz, lifted = lifted_loads(fz_raw)
    forces = tyre_forces(
        f,
        moment[:, 2],
        speed,
        fz,
        vehicle.mass.total_kg,
        corners,
        vehicle.aero.cda_m2,
        vehicle.aero.air_density_kg_per_m3,
        vehicle.drivetrain.drive_front_fraction,
        vehicle.drivetrain.brake_balance_front,
        fx_yaw_coupling=opt.fx_yaw_coupling,
    )
    mz = yaw_moment(forces.fx_n, forces.fy_n, corners, opt.fx_yaw_coupling)
    flag = balance_flag(mz, w[:, 2], opt.balance_threshold_nm, opt.yaw_rate_min_rps)
    phase = corner_phases(
        t, speed, f[:, 1], opt.corner_ay_min_mps2, opt.corner_min_duration_s, opt.apex_fraction
    )
    pb = phase_balance(t, phase, flag)

    ride, ride_kin, check, trans, damp = _ride_and_spectra(
        vehicle, opt, t, v_enu, w, rot, f, pot, fz, notes, causal
    )
    # Camber: static (automotive sign, per corner) turned into ISO-W inclination, plus body roll
    # relative to the road (wheels lean with the body by camber_roll_factor); the live node's equations.
    camber = WheelKinematics.of(vehicle, opt.camber_roll_factor).camber(ride.roll_rad)
    wheel_vel = point_velocity(v_body, w, corners)
    return ChassisResult(
        t,
        f,
        w,
        alpha,
        force,
        moment,
        model,
        pot,
        fz,
        fz_std,
        forces,
        mz,
        flag,
        phase,
        pb,
        ride,
        ride_kin,
        check,
        camber,
        wheel_vel,
        trans,
        damp,
        rotate_inertia(rot, vehicle.mass.inertia_kgm2),
        parallel_axis(vehicle.mass.inertia_kgm2, vehicle.mass.total_kg, corners),
        notes,
        lifted,
        warnings,
        downforce_pot,
    )
