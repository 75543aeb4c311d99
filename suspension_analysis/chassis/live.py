"""Causal, chunked chassis estimator for the live node (same physics as the offline path).

The offline :func:`~suspension_analysis.chassis.model.analyse_chassis` sees the whole session and uses
zero-phase filters; live, samples arrive in order and the estimate may only use the past. This class
keeps the causal filter states and the potentiometer calibration between calls; each call takes a
chunk of M samples and runs the same vectorised functions on it. No Python loop per sample. The
travel rates (:class:`~suspension_analysis.chassis.loads.CausalRates`) and the offset rule
(:class:`~suspension_analysis.chassis.loads.OffsetCalibration`) are the ones ``analyse_chassis(...,
causal=True)`` runs over a whole session, and ``test_chassis_causal`` pins the two equal sample by sample.

:meth:`LiveChassisEstimator.step` is the per-sample path of the 1 kHz node (~20 us instead of ~1 ms
for a one-row :meth:`~LiveChassisEstimator.update`: at M = 1 the vectorised functions cost their numpy
call overhead, not their arithmetic). It does not re-type the equations: every part of the model that
is affine in its inputs (the load-transfer model, the potentiometer loads, the ride-height plane, the
yaw moment) or, for the rigid body, affine plus a quadratic form in the rates, is applied as the matrix
obtained by evaluating the offline function itself on basis inputs once, at construction (exact to
rounding; the rigid body, the model and the potentiometer loads chained into one product); the
standard deviations, the offset loads, the fusion, the lifted wheels, the standstill test, the balance
flag, the tyre-force split, the road attitude, the aero map and the causal filters are the offline
functions themselves, called corner by corner on plain floats (written with operators and
:mod:`~suspension_analysis.chassis._dual`, they give on floats exactly what they give in an array's
element: ``test_chassis_dual``). The per-sample twins kept for
speed are the recursions of :meth:`~suspension_analysis.chassis.loads.CausalRates.step` (scipy's
``sosfilt`` on one row costs ~20 us), :meth:`~suspension_analysis.chassis.loads.OffsetCalibration.step`
and the joint offset / aero fit's :meth:`~suspension_analysis.chassis.aero_fit.AeroOffsetFit.step`
(~20 us a sample), each pinned to its vectorised ``update`` in ``test_chassis_causal`` (the last in
``test_chassis_aero_fit``); ``test_chassis_live_step`` checks that the whole per-sample path equals
:meth:`~LiveChassisEstimator.update` to 1e-9.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64
from suspension_analysis.chassis.balance import balance_flag, balance_state
from suspension_analysis.chassis.forces import (
    FORCE_REL_STD,
    FORCE_STD_FLOOR_N,
    split_tyre_forces,
    tyre_forces,
    yaw_moment,
)
from suspension_analysis.chassis.loads import (
    FRONT,
    REAR,
    CausalRates,
    FitRows,
    OffsetCalibration,
    aero_drag,
    fuse_loads,
    fuse_pair,
    hold_missing,
    is_standstill,
    model_corner_loads,
    model_load_std,
    no_aero_loads,
    offset_corner_loads,
    offset_loads,
    rate_cutoff_hz,
    standstill_mask,
    suspension_loads,
)
from suspension_analysis.chassis.model import (
    ChassisOptions,
    aero_map_inputs,
    arb_roll_stiffness,
    fit_rows,
    given_static_travel,
    load_transfer_params,
    offset_fit,
    roll_moment,
    vehicle_offset_jacobian,
)
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.plausibility import FitMonitor, lifted_loads
from suspension_analysis.chassis.ride_height import (
    CausalKinematicRideHeights,
    RideHeights,
    axle_ride_heights,
    kinematic_plane,
    ride_heights_from_potentiometers,
    road_attitude,
)
from suspension_analysis.chassis.rigid_body import (
    CausalDifferentiator,
    gravity_removed,
    newton_euler,
    point_acceleration,
)
from suspension_analysis.chassis.vehicle import Vehicle

MONITOR_BATCH = 1000
"""Per-sample rows buffered before they are added to the vehicle-fit monitor (one numpy call per batch)."""

_NAN4L = [math.nan] * 4  # shared by the per-sample results where nothing is estimable (never written)
_PITCH_SIGN = (REAR - FRONT).tolist()  # the drag's pitch transfer per corner (loads.no_aero_loads)
_ZERO12 = (0.0,) * 12  # the travel terms of LiveChassisEstimator.step's product without potentiometers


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


Quad = tuple[float, float, float, float]


@dataclass
class LiveChassisSample:
    """Estimates for one sample (:meth:`LiveChassisEstimator.step`): the fields of
    :class:`LiveChassisState` for one row, as plain floats and 4-tuples (corner order fl, fr, rl, rr)."""

    t_s: float
    fz_n: Quad
    fz_std_n: Quad
    fz_model_n: Quad
    fz_potentiometer_n: Quad
    fx_n: Quad
    fy_n: Quad
    fx_std_n: Quad
    fy_std_n: Quad
    yaw_moment_nm: float
    balance: int
    ride_height_m: Quad
    heave_m: float
    rake_m: float
    roll_road_rad: float
    pitch_road_rad: float
    ax_mps2: float
    ay_mps2: float
    speed_mps: float


class LiveChassisEstimator:
    """Chunk-by-chunk chassis estimate.

    The travel rates are :class:`~suspension_analysis.chassis.loads.CausalRates` (the causal form of the
    offline zero-phase rates) and the potentiometer offsets follow
    :class:`~suspension_analysis.chassis.loads.OffsetCalibration`: ``options.static_damper_travel_m`` if
    given, else the median reading over the first ``options.calibration_samples`` complete standstill
    samples, else (a car already running when the node starts, or a node restarted mid-session) the
    running joint fit of the offsets with the aero coefficients (:mod:`~suspension_analysis.chassis.aero_fit`,
    recursive least squares), once ``options.model_mean_after_s`` of complete readings have been seen,
    with the fit's offset variance in the potentiometer σ. Until then the potentiometer loads are NaN and
    the model alone is published. :attr:`calibration_source` says which. With a ride-height aero map in
    the vehicle file the downforce takes the map's CzA at the potentiometer ride heights, as offline (see
    :func:`~suspension_analysis.chassis.model.aero_map_inputs`). ``analyse_chassis(..., causal=True)``
    runs the same filters and rule over a whole session and gives the same loads.

    Roll and pitch relative to the road: the potentiometer ride-height plane where it is known, else
    (no readings, offsets not known yet, a missing corner) the causal kinematic ride heights'
    (:class:`~suspension_analysis.chassis.ride_height.CausalKinematicRideHeights`, high-passed: the
    road's banking and grade, which the world attitude holds, are removed); without any readings
    (``damper_travel_m`` None) the ride heights are the kinematic ones too, as in ``analyse_chassis``.
    """

    def __init__(self, vehicle: Vehicle, options: ChassisOptions | None = None, fs_hz: float = 200.0) -> None:
        self.vehicle = vehicle
        self.options = options or ChassisOptions()
        if self.options.calibration_window_s is not None:
            raise ChassisModelError("a calibration window needs the whole session: offline only")
        self.params = load_transfer_params(vehicle, self.options.include_tyre_roll_stiffness)
        self._alpha = CausalDifferentiator(fs_hz, min(self.options.alpha_cutoff_hz, 0.4 * fs_hz), 3)
        self._rates = CausalRates(fs_hz, rate_cutoff_hz(fs_hz, self.options.travel_cutoff_hz), 4)
        self.fz0 = vehicle.static_corner_loads_n()
        self._j_off = vehicle_offset_jacobian(vehicle)
        self.calibration = OffsetCalibration(
            self._j_off,
            self.options.calibration_samples,
            max(1, int(round(self.options.model_mean_after_s * fs_hz))),
            given_static_travel(vehicle, self.options),
            offset_fit(vehicle, self.options, fs_hz),
        )
        self.lifted_samples = 0
        """Samples with at least one wheel lifted (negative load estimate, published as 0)."""
        self.fit_monitor = FitMonitor(self.fz0)
        # per-sample rows (fused before lifted_loads, model, model σ, potentiometer, its σ: 5 x 4 floats
        # each), added to the monitor in batches
        self._monitor_rows: list[float] = []
        self._aero_map = vehicle.aero.ride_height_map
        self._drag_height = self.params.drag_height
        self._wheelbase = vehicle.geometry.wheelbase_m
        self._xd_hold = np.zeros(4)  # last reading of each damper (rate input through a gap)
        points = vehicle.geometry.ride_height_points_m
        self._kin = CausalKinematicRideHeights(fs_hz, points, self.options.kinematic_highpass_hz)
        self._last_t: float | None = None
        self._s_last_t: float | None = None
        self._prepare_step()

    @property
    def static_travel(self) -> F64 | None:
        """(4,) damper readings at static load (given or from a standstill), m, or None yet."""
        return self.calibration.static

    @property
    def calibration_source(self) -> str:
        """Where the potentiometer offsets come from: ``"static"`` (given or a standstill), ``"aero_fit"``
        (the running joint fit with the aero coefficients) or ``"none"`` yet (potentiometer loads NaN)."""
        return self.calibration.source

    @property
    def potentiometer_offsets_m(self) -> F64:
        """(4,) damper readings taken as static now, m (NaN while :attr:`calibration_source` is ``"none"``)."""
        return self.calibration.offsets_m

    def vehicle_fit_warnings(self) -> list[str]:
        """The vehicle file does not fit the data so far (:class:`plausibility.FitMonitor`; empty: it fits)."""
        self._flush_monitor()
        return self.fit_monitor.warnings()

    @property
    def aero_estimate(self) -> tuple[float, float, float] | None:
        """(CzA front m^2, CzA rear m^2, drag height m) of the running joint fit, or None (static offsets
        or no fit yet)."""
        cal = self.calibration
        if cal.source != "aero_fit" or cal.fit is None:
            return None
        th = cal.fit.estimate
        return float(th[4]), float(th[5]), float(th[6])

    def _flush_monitor(self) -> None:
        """Add the buffered per-sample rows to :attr:`fit_monitor` as one chunk."""
        # Swapped out first, and a sample's row is added by one extend: a flush from another thread (the
        # node's diagnostics) never sees part of a row.
        flat, self._monitor_rows = self._monitor_rows, []
        if flat:
            rows = np.array(flat).reshape(-1, 5, 4)
            self.fit_monitor.update(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4])

    def reset(self) -> None:
        """Forget the filter states (after a gap or a time jump); the calibration is kept."""
        self._alpha.reset()
        self._rates.reset()
        self._kin.reset()
        self._last_t = None
        self._s_alpha.reset()
        self._s_rates.reset()
        self._s_kin.reset()
        self._s_last_t = None

    # ------------------------------------------------------------------ per-sample path
    def _prepare_step(self) -> None:
        """Constants of :meth:`step`: the affine parts of the offline functions as matrices, found by
        evaluating those functions on basis inputs (row 0 all zero, then one unit input per row)."""
        veh = self.vehicle
        self._s_alpha = CausalDifferentiator(self._rates.fs_hz, self._alpha.cutoff_hz, 3)
        self._s_rates = CausalRates(self._rates.fs_hz, self._rates.cutoff_hz, 4)
        self._s_kin = CausalKinematicRideHeights(
            self._rates.fs_hz, veh.geometry.ride_height_points_m, self.options.kinematic_highpass_hz
        )
        self._s_last_t = None
        # Load-transfer model: affine in (f_x, f_y, f_z, v^2, v^2 ClA_front, v^2 ClA_rear) for each of its
        # three error groups (rows 4-6 at v = 1: drag alone, then with a unit ClA on one axle).
        f = np.zeros((7, 3))
        f[1:4] = np.eye(3)
        v = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
        ml = model_corner_loads(f, v, self.params, cl_a_front_m2=np.eye(7)[5], cl_a_rear_m2=np.eye(7)[6])
        groups = (ml.static_n + ml.vertical_n, ml.longitudinal_n + ml.lateral_n, ml.aero_n)
        self._m_model = np.concatenate(
            [np.column_stack([g[0], (g[1:5] - g[0]).T, (g[5:] - g[4]).T]) for g in groups]
        )  # (12, 7)
        self._cla = (self.params.cl_a_front_m2, self.params.cl_a_rear_m2)
        self._model_std_kw = self.options.model_std_kw
        # Potentiometer loads: affine in xw (4), vw (4), aw (4), f_cz (4), f_xy (2).
        basis = np.zeros((19, 18))
        basis[1:] = np.eye(18)
        xb, vb, ab, cb, fb = basis[:, 0:4], basis[:, 4:8], basis[:, 8:12], basis[:, 12:16], basis[:, 16:18]
        pb = self._suspension_loads(xb, vb, ab, cb, fb)
        self._m_pot = np.column_stack([pb[0], (pb[1:] - pb[0]).T])  # (4, 19)
        # Ride heights: affine in (xw (4), fz (4)); the roll and pitch through their tangents.
        basis = np.zeros((9, 8))
        basis[1:] = np.eye(8)
        rb = self._ride(basis[:, :4], basis[:, 4:])
        lin = np.column_stack(
            [rb.ride_height_m, rb.heave_m, rb.rake_m, np.tan(rb.roll_rad), np.tan(rb.pitch_rad)]
            + list(axle_ride_heights(rb.ride_height_m))
        )
        m_ride = np.column_stack([lin[0], (lin[1:] - lin[0]).T])  # (10, 9)
        self._m_ride, self._m_axle_rh = m_ride[:8], m_ride[8:]
        # Kinematic plane (no potentiometers): linear in the four point heights, the same way.
        kb = kinematic_plane(np.vstack([np.zeros(4), np.eye(4)]), veh.geometry.ride_height_points_m)
        lin = np.column_stack([kb.heave_m, kb.rake_m, np.tan(kb.roll_rad), np.tan(kb.pitch_rad)])
        self._m_kin = (lin[1:] - lin[0]).T  # (4, 4): no constant term
        # Rigid body: linear in the IMU specific force and the angular acceleration, a quadratic form in
        # the rates (no cross terms): columns from unit inputs, the rate products' by polarisation.
        eye = np.eye(3)
        lin = self._rigid(np.vstack([eye, np.zeros((3, 3))]), np.zeros((6, 3)), np.vstack([np.zeros((3, 3)), eye]))
        sq = self._rigid(np.zeros((3, 3)), eye, np.zeros((3, 3)))
        pairs = ((0, 1), (0, 2), (1, 2))
        both = self._rigid(np.zeros((3, 3)), np.array([eye[i] + eye[j] for i, j in pairs]), np.zeros((3, 3)))
        cross = both - np.array([sq[i] + sq[j] for i, j in pairs])
        self._m_rigid = np.vstack([lin, sq, cross]).T  # (8, 12)
        # The three chained as one product over u = (f_imu, alpha, rate products (12), 1, v^2, v^2 ClA_front,
        # v^2 ClA_rear, x_raw (4), vw (4), aw (4)): rows the rigid-body chain (8), the model's three groups
        # (12) and the zero-offset potentiometer loads (4), the last two fed the rigid body's f and f_cz.
        mr_, mm, mp = self._m_rigid, self._m_model, self._m_pot
        chain = np.zeros((24, 28))
        chain[0:8, 0:12] = mr_
        chain[8:20, 0:12] = mm[:, 1:4] @ mr_[0:3]
        chain[8:20, 12] = mm[:, 0]
        chain[8:20, 13:16] = mm[:, 4:7]
        chain[20:24, 0:12] = mp[:, 13:17] @ mr_[3:7] + mp[:, 17:19] @ mr_[0:2]
        chain[20:24, 12] = mp[:, 0]
        chain[20:24, 16:28] = mp[:, 1:13]
        self._m_chain = chain
        # Yaw moment: linear in (Fx (4), Fy (4)).
        unit = np.eye(8)
        yaw = yaw_moment(unit[:, :4], unit[:, 4:], veh.geometry.corners_m, self.options.fx_yaw_coupling)
        self._yaw_coef = tuple(yaw.tolist())
        opt = self.options
        self._mr = np.asarray(veh.suspension.motion_ratio, np.float64)
        # Per-corner constants of the float path, and the offline functions' scalar arguments in order.
        self._mr_l = self._mr.tolist()
        self._kw_l = np.asarray(veh.suspension.wheel_rate_n_per_m, np.float64).tolist()
        self._fz0_l = np.asarray(self.fz0, np.float64).tolist()
        kw = self._model_std_kw
        self._model_std_args = (kw["rel_std_static"], kw["rel_std_transfer"], kw["rel_std_aero"], kw["std_dynamic_n"])
        self._pot_std_args = (opt.pot_noise_std_m, opt.pot_rel_std_rate, opt.pot_std_damper_n)
        self._shared_var = opt.shared_load_var_n2
        self._split_args = (
            float(veh.mass.total_kg),
            np.asarray(veh.geometry.corners_m)[:, :2].tolist(),
            veh.aero.cda_m2,
            veh.aero.air_density_kg_per_m3,
            veh.drivetrain.drive_front_fraction,
            veh.drivetrain.brake_balance_front,
            FORCE_REL_STD,
            FORCE_STD_FLOOR_N,
            opt.fx_yaw_coupling,
        )
        self._s_xd_hold = [0.0] * 4  # last reading of each damper (rate input through a gap)
        self._s_static: F64 | None = None  # the static offsets self._s_offsets holds as floats
        self._s_offsets: tuple[list[float], list[float], list[float]] = ([], [], [])
        self._s_offsets_finite = False

    def _rigid(self, f_imu: F64, omega: F64, alpha: F64) -> F64:
        """(N, 8) the rigid-body chain of :meth:`update`: specific force at the CoG (3), its body-z at
        the four corners, the Newton-Euler yaw moment."""
        veh = self.vehicle
        f = f_imu - point_acceleration(np.zeros_like(f_imu), omega, alpha, veh.geometry.imu_lever_arm_m[None])[:, 0]
        f_cz = point_acceleration(f, omega, alpha, veh.geometry.corners_m, component=2)
        _, moment = newton_euler(veh.mass.total_kg, f, veh.mass.inertia_kgm2, omega, alpha)
        return np.column_stack([f, f_cz, moment[:, 2]])

    def _suspension_loads(self, xw: F64, vw: F64, aw: F64, f_cz: F64, f_xy: F64) -> F64:
        veh = self.vehicle
        return suspension_loads(
            xw,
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
            specific_force_xy=f_xy,
            wheelbase_m=veh.geometry.wheelbase_m,
        )

    def _ride(self, xw: F64, fz: F64) -> RideHeights:
        veh = self.vehicle
        return ride_heights_from_potentiometers(
            xw,
            fz,
            self.fz0,
            veh.tyres.vertical_stiffness_n_per_m,
            veh.geometry.corners_m,
            veh.geometry.ride_height_points_m,
        )

    def step(
        self,
        t_s: float,
        omega_body_rps: Sequence[float],
        specific_force_mps2: Sequence[float],
        up_body: Sequence[float],
        velocity_body_mps: Sequence[float],
        damper_travel_m: Sequence[float] | None = None,
    ) -> LiveChassisSample:
        """Estimate one sample: what :meth:`update` gives for a one-row chunk, ~50x faster.

        Args:
            t_s: time, s (later than the previous sample; a jump back resets the filters).
            omega_body_rps: (3,) body rates. specific_force_mps2: (3,) specific force at the IMU.
            up_body: (3,) the world up axis in body axes (the third row of the body-to-ENU rotation).
            velocity_body_mps: (3,) CoG velocity in body axes.
            damper_travel_m: optional (4,) damper readings (NaN = missing).

        Keep one estimator on one path: :meth:`step` and :meth:`update` keep their own filter states
        (the calibration is shared). The affine parts are the matrices of :meth:`_prepare_step` (two
        numpy products a sample: the rigid body with the model and the zero-offset loads, then the
        ride-height plane); the rest is the offline functions called corner by corner on floats.
        """
        t = float(t_s)
        if not math.isfinite(t):
            raise ChassisModelError("live sample: time must be finite")
        if self._s_last_t is not None and t <= self._s_last_t:
            self.reset()
        self._s_last_t = t
        opt = self.options
        wx, wy, wz = map(float, omega_body_rps)
        al = self._s_alpha.step(t, [wx, wy, wz])
        vx, vy, vz = map(float, velocity_body_mps)
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        v2 = speed * speed
        cla_f, cla_r = self._cla
        # One product (see _prepare_step) for the rigid-body chain (specific force moved to the CoG, at
        # the corners, the Newton-Euler yaw moment), the model's error groups and the zero-offset
        # potentiometer loads, over (f_imu, alpha, the products of the rates, the model's v^2 terms, the
        # travel terms).
        u = list(map(float, specific_force_mps2))
        u += al
        u += (wx * wx, wy * wy, wz * wz, wx * wy, wx * wz, wy * wz, 1.0, v2, v2 * cla_f, v2 * cla_r)
        xd: list[float] | None = None
        good: list[bool] = []
        if damper_travel_m is not None:
            xd = list(map(float, damper_travel_m))
            if len(xd) != 4:
                raise ChassisModelError(f"live sample: four damper readings expected, got {len(xd)}")
            good = [math.isfinite(x) for x in xd]
            # Rates from the raw readings (an offset has no rate, and offsets that change as the
            # calibration arrives then cause no jump); a missing reading holds the last.
            hold = self._s_xd_hold
            mr = self._mr_l
            xh, x_raw = [], []
            for k in range(4):
                if good[k]:
                    hold[k] = xd[k]
                    x_raw.append(xd[k] * mr[k])
                else:
                    x_raw.append(0.0 * mr[k])
                xh.append(hold[k] * mr[k])
            vw, aw = self._s_rates.step(t, xh)
            u += x_raw
            u += vw
            u += aw
        else:
            u += _ZERO12
        out = self._m_chain.dot(np.array(u)).tolist()
        fx, fy, mz_req = out[0], out[1], out[7]
        sv, tr, ae = out[8:12], out[12:16], out[16:20]
        pot, pot_std, xw = _NAN4L, _NAN4L, _NAN4L
        if xd is not None:
            pot, pot_std, xw, sv, tr, ae = self._step_potentiometers(xd, good, out, speed, v2, sv, tr, ae)
        std_args = self._model_std_args
        shared = self._shared_var
        model, model_std, fused_raw, fused_std, fused = [], [], [], [], []
        lifted = False
        for k in range(4):
            a, b, c = sv[k], tr[k], ae[k]
            m_k = a + b + c  # groups.sum(axis=0)
            s_k = model_load_std(a, b, c, *std_args)
            f_k, fs_k = fuse_pair(m_k, s_k, pot[k], pot_std[k], shared)
            f_pub, lift = lifted_loads(f_k)  # a negative load is a lifted wheel: 0, its σ kept
            model.append(m_k)
            model_std.append(s_k)
            fused_raw.append(f_k)
            fused_std.append(fs_k)
            fused.append(f_pub)
            lifted = lifted or lift
        rows = self._monitor_rows
        rows.extend(fused_raw + model + model_std + pot + pot_std)
        if len(rows) >= 20 * MONITOR_BATCH:
            self._flush_monitor()
        self.lifted_samples += lifted
        fx_t, fy_t, fx_std, fy_std = self._tyre_forces(fx, fy, mz_req, speed, fused)
        mz = sum(map(operator.mul, self._yaw_coef, fx_t + fy_t))
        flag = balance_state(mz, wz, opt.balance_threshold_nm, opt.yaw_rate_min_rps)
        ux, uy, uz = map(float, up_body)
        # Kinematic ride heights (ride_height.CausalKinematicRideHeights): ENU vertical CoG velocity
        # up . v and the point terms (R_z x omega) . r, with R_z the world up in body axes.
        up_x_w = (uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx)
        rh_kin = self._s_kin.step(t, ux * vx + uy * vy + uz * vz, up_x_w)
        if damper_travel_m is None:  # no potentiometers: the kinematic ride heights
            rh = rh_kin
            heave, rake, tan_roll, tan_pitch = self._m_kin.dot(np.array(rh_kin)).tolist()
        else:
            if all(map(math.isfinite, xw)):
                vals = self._m_ride.dot(np.array([1.0, *xw, *fused])).tolist()
            else:  # the plane fit mixes every corner: one missing travel spoils all of it
                vals = [math.nan] * 8
            rh, (heave, rake, tan_roll, tan_pitch) = vals[:4], vals[4:8]
            if not (math.isfinite(tan_roll) and math.isfinite(tan_pitch)):  # the plane unknown: kinematic
                kin = self._m_kin.dot(np.array(rh_kin)).tolist()
                tan_roll, tan_pitch = road_attitude(tan_roll, tan_pitch, kin[2], kin[3])
        roll, pitch = math.atan(tan_roll), math.atan(tan_pitch)
        return LiveChassisSample(
            t,
            (fused[0], fused[1], fused[2], fused[3]),
            (fused_std[0], fused_std[1], fused_std[2], fused_std[3]),
            (model[0], model[1], model[2], model[3]),
            (pot[0], pot[1], pot[2], pot[3]),
            fx_t,
            fy_t,
            fx_std,
            fy_std,
            float(mz),
            int(flag),
            (rh[0], rh[1], rh[2], rh[3]),
            heave,
            rake,
            roll,
            pitch,
            gravity_removed(fx, ux),
            gravity_removed(fy, uy),
            speed,
        )

    def _step_potentiometers(
        self,
        xd: list[float],
        good: list[bool],
        out: list[float],
        speed: float,
        v2: float,
        sv: list[float],
        tr: list[float],
        ae: list[float],
    ) -> tuple[list[float], list[float], list[float], list[float], list[float], list[float]]:
        """The potentiometer part of :meth:`step`: (loads, their 1-sigma, wheel travel) of the four
        corners (NaN where not estimable) and the model's three error groups (at the aero map's CzA
        with a map), from the readings ``xd`` (4,), where they are finite (``good``) and the row ``out``
        of :meth:`step`'s product (the rigid body, then the model, then the zero-offset loads)."""
        opt = self.options
        fx, fy, fz = out[0], out[1], out[2]
        still = is_standstill(speed, math.sqrt(fx * fx + fy * fy + fz * fz), opt.standstill_speed_mps)
        # suspension_loads: a missing travel spoils its own corner and, through the anti-roll bar term,
        # the other corner of its axle.
        front_ok, rear_ok = good[0] and good[1], good[2] and good[3]
        base = [
            out[20] if front_ok else math.nan,
            out[21] if front_ok else math.nan,
            out[22] if rear_ok else math.nan,
            out[23] if rear_ok else math.nan,
        ]
        static = self.calibration.static
        if static is not None:  # known offsets: the fit's rows are not needed
            if static is not self._s_static:
                self._s_static = static
                self._s_offsets = (static.tolist(), (static @ self._j_off.T).tolist(), [0.0] * 4)
                self._s_offsets_finite = bool(np.isfinite(static).all())
            offsets, offset_load, offset_var = self._s_offsets
            known = self._s_offsets_finite
        else:
            drag = aero_drag(speed, self.params.drag_area_m2, self.params.air_density_kg_m3)
            m0, s0 = [], []
            for k in range(4):  # the fit's no-aero model loads, corner by corner (model = the groups' sum)
                a, b = no_aero_loads(
                    sv[k] + tr[k] + ae[k], sv[k], tr[k], ae[k], drag, self._drag_height, self._wheelbase,
                    self._model_std_kw, _PITCH_SIGN[k],
                )  # fmt: skip
                m0.append(a)
                s0.append(b)
            rows = FitRows(
                np.array([m0]),
                np.array([s0]),
                np.array([0.5 * self.params.air_density_kg_m3 * v2]),
                np.array([drag]),
                roll_moment(self.params, np.array([fy])),
            )
            off, _, off_var = self.calibration.step(still, np.array(xd), np.array(base), rows)
            offsets, offset_load, offset_var = off.tolist(), (off @ self._j_off.T).tolist(), off_var.tolist()
            known = all(map(math.isfinite, offsets))
        if not known:
            return _NAN4L, _NAN4L, _NAN4L, sv, tr, ae
        pot: list[float] = []
        pot_std: list[float] = []
        xw: list[float] = []
        pa = self._pot_std_args
        for b, j, x, o, m, k, v in zip(base, offset_load, xd, offsets, self._mr_l, self._kw_l, offset_var, strict=True):
            p_i, ps_i, xw_i = offset_corner_loads(b, j, x, o, m, k, pa[0], pa[1], pa[2], v)
            pot.append(p_i)
            pot_std.append(ps_i)
            xw.append(xw_i)
        if self._aero_map is not None:
            # The aero map at the potentiometer ride heights (analyse_chassis), then the model at the
            # map's CzA.
            xin: list[float] = []
            fin: list[float] = []
            for x, p, s in zip(xw, pot, self._fz0_l, strict=True):
                a, b = aero_map_inputs(x, p, s)
                xin.append(a)
                fin.append(b)
            rh_f, rh_r = self._m_axle_rh.dot(np.array([1.0, *xin, *fin])).tolist()
            cza_f, cza_r = self._aero_map.cza_axles(rh_f, rh_r)
            sv, tr, ae = self._model_groups(fx, fy, fz, v2, float(cza_f), float(cza_r))
        return pot, pot_std, xw, sv, tr, ae

    def _model_groups(
        self, fx: float, fy: float, fz: float, v2: float, cla_f: float, cla_r: float
    ) -> tuple[list[float], list[float], list[float]]:
        """The three error groups of :func:`loads.model_corner_loads` for one sample (static plus
        vertical, transfers, aero; their sum is the load), four corners each, as its affine matrix."""
        g = self._m_model.dot(np.array([1.0, fx, fy, fz, v2, v2 * cla_f, v2 * cla_r])).tolist()
        return g[0:4], g[4:8], g[8:12]

    def _offset_loads(self, base: F64, offset: F64, xd: F64, offset_var: F64 | float) -> tuple[F64, F64, F64]:
        opt, veh = self.options, self.vehicle
        return offset_loads(
            base,
            offset,
            xd,
            self._j_off,
            self._mr,
            veh.suspension.wheel_rate_n_per_m,
            opt.pot_noise_std_m,
            opt.pot_rel_std_rate,
            opt.pot_std_damper_n,
            offset_var,
        )

    def _tyre_forces(
        self, fx: float, fy: float, mz_req: float, speed: float, fz: list[float]
    ) -> tuple[Quad, Quad, Quad, Quad]:
        """Per-wheel Fx, Fy and their 1-sigma for one sample: :func:`forces.split_tyre_forces`, the
        equations of :func:`forces.tyre_forces`, on plain floats."""
        fxw, fyw, fxs, fys, _, _ = split_tyre_forces(fx, fy, mz_req, speed, fz, *self._split_args)
        return _quad4(fxw), _quad4(fyw), _quad4(fxs), _quad4(fys)

    def _pot_chunk(self, offset: F64, offset_var: F64, base: F64, xd: F64) -> tuple[F64, F64, F64]:
        """(M, 4) potentiometer loads, their 1-sigma and wheel travel of a chunk from the zero-offset
        loads ``base``, the (M, 4) offsets (rows NaN while the offsets are unknown) and the (M, 4)
        variance of their load, N^2."""
        return self._offset_loads(base, offset, xd, offset_var)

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
        rigid = self._rigid(f_imu, w, alpha)
        f, f_cz, mz_req = rigid[:, :3], rigid[:, 3:7], rigid[:, 7]
        speed = np.linalg.norm(v_body, axis=1)
        model_kw = opt.model_std_kw
        model = model_corner_loads(f, speed, self.params, **model_kw)
        pot = np.full((m, 4), np.nan)
        pot_std = np.full((m, 4), np.nan)
        xw = np.full((m, 4), np.nan)
        if damper_travel_m is not None:
            xd = np.asarray(damper_travel_m, np.float64).reshape(m, 4)
            still = standstill_mask(speed, f, opt.standstill_speed_mps)
            mr = np.asarray(veh.suspension.motion_ratio, np.float64)
            # Rates from the raw readings, a missing one holding the last (see step()).
            held = hold_missing(xd, self._xd_hold)
            self._xd_hold = held[-1].copy()
            vw, aw = self._rates.update(t, held * mr)
            base = self._suspension_loads(xd * mr, vw, aw, f_cz, f[:, :2])  # zero offsets; NaN spoils its axle
            rows = fit_rows(self.params, model, speed, f[:, 1], model_kw)
            offset, _, off_var = self.calibration.update(still, xd, base, rows)
            pot, pot_std, xw = self._pot_chunk(offset, off_var, base, xd)
            if self._aero_map is not None:
                # The aero map's CzA at the potentiometer ride heights (see step()).
                rh0 = self._ride(*aero_map_inputs(xw, pot, self.fz0))
                cza_f, cza_r = self._aero_map.cza_axles(*axle_ride_heights(rh0.ride_height_m))
                model = model_corner_loads(f, speed, self.params, cl_a_front_m2=cza_f, cl_a_rear_m2=cza_r, **model_kw)
        fz, fz_std = fuse_loads(model.total_n, model.std_n, pot, pot_std, self.options.shared_load_var_n2)
        self.fit_monitor.update(fz, model.total_n, model.std_n, pot, pot_std)
        fz, lifted = lifted_loads(fz)  # a negative load is a lifted wheel: 0, its σ kept
        self.lifted_samples += int(lifted.any(axis=1).sum())
        forces = tyre_forces(
            f,
            mz_req,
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
        # body velocity to ENU: R v as three column-scaled adds
        v_enu = rot[:, :, 0] * v_body[:, 0, None] + rot[:, :, 1] * v_body[:, 1, None]
        v_enu += rot[:, :, 2] * v_body[:, 2, None]
        kin = self._kin.update(t, v_enu, w, rot)
        if damper_travel_m is None:  # no potentiometers: the kinematic ride heights
            ride = kin
        else:
            ride = self._ride(xw, fz)
            ride.roll_rad, ride.pitch_rad = road_attitude(ride.roll_rad, ride.pitch_rad, kin.roll_rad, kin.pitch_rad)
        accel = gravity_removed(f, rot[:, 2, :])  # body axes (R^T e_up is the third row of R)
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


def _quad4(x: list[float]) -> Quad:
    return (x[0], x[1], x[2], x[3])

