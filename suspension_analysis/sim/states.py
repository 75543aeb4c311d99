"""Vehicle states along a session: one consistent truth from the lap simulation and the ride model.

Chain (all vectorised over a fine time grid):

1. Distance s(t): a C2 cubic spline through the QSS (time, distance) points, so speed and
   longitudinal acceleration are exact derivatives of distance.
2. Rigid path motion: CoG at the racing line plus the static CoG height, heading = course minus
   sideslip beta, road pitch from the grade; specific force in that road-aligned frame.
3. Ride: the 7-DOF model (:mod:`.ride`) forced by the quasi-static inertia and aero loads and the
   road roughness gives heave, roll, pitch and the wheel motions.
4. Final truth: position = path + heave, attitude = road attitude + rake + ride roll/pitch, all
   differentiated analytically (splines, state-space), body rates from the Euler-angle rates,
   specific force = R^T (a - g). Corner loads from the tyre deflections plus the unsprung masses'
   direct load transfer, never below 0 (a wheel whose deflection goes negative is off the ground);
   tyre forces from the rigid-body balance, split by load within each axle (so 0 on a lifted wheel).
5. Tyre slip truth, two of them. MF: the slips the vehicle file's MF 6.1 tyres (per axle) need to produce exactly those
   forces (wheel axes) at those loads, camber (static + roll relative to the road), contact-point
   speed and pressure (inverse MF, :func:`mf_slips`). The sideslip beta and the front steer are set
   by a fixed-point iteration so that the mean kinematic slip of each axle equals its mean MF slip
   (the two wheels of an axle share one kinematic slip to within r t / v, while their MF slips differ
   by load and camber: the forces are split by load, not by equal slip). A lifted wheel has no MF
   slip (NaN, ``saturated`` set, ``extra["wheel_lift"]`` = 1); the axle's other wheel alone sets it.
   Kinematic (``extra["slip_angle_kin_rad"]``, all four wheels): the angle between each wheel's heading
   (steer + toe) and its contact-point velocity in the wheel axes (:func:`kinematic_slip_angle`), no
   tyre model; the steer and sideslip it uses are those of the iteration above, so each axle's mean
   kinematic slip meets its mean MF slip, while the wheels of an axle differ by the rigid-body
   kinematics (yaw rate times the half track) where their MF slips differ by load and camber. The
   simulator has no wheel-spin model: there is no kinematic slip ratio (the MF one is the truth).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.model import ISO_CAMBER_SIGN
from suspension_analysis.chassis.vehicle import STANDARD_GRAVITY, Vehicle
from suspension_analysis.sim.errors import SimError
from suspension_analysis.sim.lapsim import SpeedProfile
from suspension_analysis.sim.ride import build_ride_model
from suspension_analysis.sim.road import RoadProfile
from suspension_analysis.sim.track import Path3D
from suspension_analysis.tyre.inverse import inverse_combined
from suspension_analysis.tyre.model import TyreModel, load_tir

F64 = npt.NDArray[np.float64]

BETA_SMOOTH_S = 0.1
"""Gaussian sigma of the sideslip, s: a car's sideslip builds over tenths of a second, and its second
derivative moves load between the axles through Izz r' (20 ms let the iteration run away in hairpins)."""


@dataclass
class MfSlips:
    """Slips that MF 6.1 needs for given tyre forces, each (N, 4), corner order fl, fr, rl, rr.

    Attributes:
        alpha_rad: slip angle in the data contract's sign (positive when the wheel points left of its
            velocity: ``-alpha_MF``, see :func:`mf_slips`), 0 where not driving, NaN where the wheel is
            off the ground (load <= 0: no force, so no slip that MF would give it).
        kappa: slip ratio (positive in traction, as MF), 0 where not driving, NaN where lifted.
        saturated: the force is outside the tyre's combined envelope (slips put at the envelope); set
            where lifted too (the unloaded tyre's envelope is the single point 0: it has no grip left).
        utilisation: friction-ellipse measure of the force against the pure-slip peaks (0 where not
            driving, NaN where lifted).
        lifted: the wheel is off the ground (load <= 0) while driving.
    """

    alpha_rad: F64
    kappa: F64
    saturated: npt.NDArray[np.bool_]
    utilisation: F64
    lifted: npt.NDArray[np.bool_]


def mf_slips(tyres: tuple[TyreModel, TyreModel], fx_n: F64, fy_n: F64, fz_n: F64, gamma_rad: F64,
             vx_mps: F64, pressure_pa: F64, valid: npt.NDArray[np.bool_]) -> MfSlips:
    """Inverse MF 6.1 (combined slip, stable branch) per axle: the (kappa, alpha) giving each tyre its force.

    Sign: this tyre file (as MF 6.1 / MFeval in ISO-W) gives Fy < 0 for alpha_MF > 0, while the data
    contract's slip angle is positive when the wheel points left of its velocity, i.e.
    ``alpha = -alpha_MF`` — the same single negation as ``chassis.slip.invert_slip``, so that truth and
    estimate compare column by column.

    Args:
        tyres: (front, rear) models. fx_n, fy_n: (N, 4) forces in the wheel axes (ISO-W), N.
        fz_n: (N, 4) loads, N, as they are (the forward MF's forces use the load unclipped below the
            file's FZMIN, so the inverse must too for the slips to give back the forces there). A load
            <= 0 is a lifted wheel: slips and utilisation NaN, saturated set (its force must be 0).
        gamma_rad: (N, 4) ISO-W inclination. vx_mps: (N, 4) contact-point speed along the wheel, m/s
            (clipped at 1 m/s). pressure_pa: (4,). valid: (N,) samples to solve (the others get 0).
    """
    n = fx_n.shape[0]
    alpha, kappa, util = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
    sat = np.zeros((n, 4), bool)
    lifted = valid[:, None] & (fz_n <= 0.0)
    for j, model in enumerate(tyres):  # one vectorised call per axle
        sl = slice(2 * j, 2 * j + 2)
        on = valid[:, None] & (fz_n[:, sl] > 0.0)  # (N, 2) wheels on the ground, solved element-wise
        r = inverse_combined(model, fx_n[:, sl][on], fy_n[:, sl][on], fz_n[:, sl][on], gamma_rad[:, sl][on],
                             vx=np.maximum(vx_mps[:, sl][on], 1.0),
                             p=np.broadcast_to(pressure_pa[sl], on.shape)[on])
        for out, val in ((alpha, -r.alpha_rad), (kappa, r.kappa), (sat, r.saturated), (util, r.utilisation)):
            view = out[:, sl]  # a view: the assignment writes into ``out``
            view[on] = val  # (alpha: MF sign to the contract's)
    alpha[lifted] = np.nan
    kappa[lifted] = np.nan
    util[lifted] = np.nan
    sat[lifted] = True
    return MfSlips(alpha, kappa, sat, util, lifted)


@dataclass
class Truth:
    """Truth on the fine time grid (N samples). World ENU, body ISO 8855, corner order fl, fr, rl, rr.

    Attributes:
        t_s: (N,) time since the start of the session, s.
        position_m, velocity_mps, acceleration_mps2: (N, 3) CoG in ENU (datum at the start line).
        euler_rad: (N, 3) roll, pitch, yaw (ZYX: R = Rz(yaw) Ry(pitch) Rx(roll)), yaw wrapped.
        euler_rate_rps: (N, 3) their time derivatives.
        omega_body_rps: (N, 3) body angular velocity. specific_force_body_mps2: (N, 3) at the CoG.
        accel_body_mps2: (N, 3) R^T a (gravity removed).
        s_m: (N,) distance along the line since the start. speed_mps: (N,).
        fz_n, fx_n, fy_n: (N, 4) tyre forces (body axes, fz = vertical load >= 0; all 0 on a lifted wheel).
        downforce_n: (N, 2) front, rear. drag_n: (N,).
        slip_angle_rad, slip_ratio: (N, 4), NaN on a lifted wheel. steer_rad: (N,) front road-wheel steer.
        ride_height_m: (N, 4) change from static at the ride-height points.
        damper_m, damper_velocity_mps: (N, 4) damper travel from static (bump > 0) and its rate.
        wheel_m: (N, 4) wheel (unsprung) vertical displacement. road_m: (N, 4) road input.
        body_corner_m: (N, 4) body displacement above each corner.
        heave_m, ride_roll_rad, ride_pitch_rad: (N,) ride-model body motion.
        yaw_moment_nm: (N,) Izz r_dot, N m.
        lap_index: (N,) 0 before the first start, then lap number 1, 2, ...
    """

    t_s: F64
    position_m: F64
    velocity_mps: F64
    acceleration_mps2: F64
    euler_rad: F64
    euler_rate_rps: F64
    omega_body_rps: F64
    specific_force_body_mps2: F64
    accel_body_mps2: F64
    s_m: F64
    speed_mps: F64
    fz_n: F64
    fx_n: F64
    fy_n: F64
    downforce_n: F64
    drag_n: F64
    slip_angle_rad: F64
    slip_ratio: F64
    steer_rad: F64
    ride_height_m: F64
    damper_m: F64
    damper_velocity_mps: F64
    wheel_m: F64
    road_m: F64
    body_corner_m: F64
    heave_m: F64
    ride_roll_rad: F64
    ride_pitch_rad: F64
    yaw_moment_nm: F64
    lap_index: npt.NDArray[np.int64]
    extra: dict[str, F64] = field(default_factory=dict)

    def rotation(self) -> Rotation:
        """Body-to-ENU rotations (N)."""
        return Rotation.from_euler("ZYX", self.euler_rad[:, ::-1])


def nan_mean(x: F64) -> F64:
    """(N,) mean over the columns of (N, k) ``x`` ignoring NaN (lifted wheels); 0 where a row is all NaN."""
    ok = np.isfinite(x)
    cnt = ok.sum(axis=1)
    return np.where(cnt > 0, np.where(ok, x, 0.0).sum(axis=1) / np.maximum(cnt, 1), 0.0)


def kinematic_slip_angle(v_wheel_body_mps: F64, wheel_dir_rad: F64) -> F64:
    """(N, 4) slip angle of each wheel from its contact-point velocity and heading, contract sign, rad.

    The velocity (N, 4, 3) in body axes is turned into the wheel axes (x along the wheel's heading
    ``wheel_dir_rad`` (N, 4) = steer + toe, y to its left): v_x,w = c v_x + s v_y, v_y,w = -s v_x + c v_y;
    then alpha = -atan(v_y,w / |v_x,w|), positive when the wheel points left of its velocity. Pure
    kinematics: no tyre model (the velocities are the rigid body's, the heading the steer and toe).
    A wheel at rest (|v_x,w| < 1e-3 m/s) gets 0.
    """
    c, s = np.cos(wheel_dir_rad), np.sin(wheel_dir_rad)
    vxw = c * v_wheel_body_mps[..., 0] + s * v_wheel_body_mps[..., 1]
    vyw = -s * v_wheel_body_mps[..., 0] + c * v_wheel_body_mps[..., 1]
    ok = np.abs(vxw) >= 1e-3
    return np.asarray(np.where(ok, -np.arctan(vyw / np.where(ok, np.abs(vxw), 1.0)), 0.0))


def euler_rates_to_body(euler: F64, rates: F64) -> F64:
    """(N, 3) body angular velocity from ZYX Euler angles (roll, pitch, yaw) and their rates.

    omega = [phi' - psi' sin(theta), theta' cos(phi) + psi' sin(phi) cos(theta),
             -theta' sin(phi) + psi' cos(phi) cos(theta)]  (standard kinematic relation).
    """
    phi, th = euler[:, 0], euler[:, 1]
    dphi, dth, dpsi = rates.T
    return np.column_stack([
        dphi - dpsi * np.sin(th),
        dth * np.cos(phi) + dpsi * np.sin(phi) * np.cos(th),
        -dth * np.sin(phi) + dpsi * np.cos(phi) * np.cos(th),
    ])


def distance_spline(profile: SpeedProfile, t_start_s: float) -> CubicSpline:
    """s(t) as a C2 spline through the profile's (t, s) points, shifted to start at ``t_start_s``,
    with zero speed at the start (standing start) or the profile's first speed."""
    bc = ((1, float(profile.v_mps[0])), "not-a-knot")
    return CubicSpline(profile.t_s + t_start_s, profile.s_m, bc_type=bc)


def simulate_truth(vehicle: Vehicle, line: Path3D, profile: SpeedProfile, road: RoadProfile, fs_hz: float,
                   t_pre_s: float, t_end_s: float, tyres: tuple[TyreModel, TyreModel] | None = None,
                   g: float = STANDARD_GRAVITY, camber_roll_factor: float = 1.0, n_passes: int = 4) -> Truth:
    """Truth at ``fs_hz`` from t = 0 to ``t_end_s`` (car at rest on the start line until ``t_pre_s``).

    Args:
        vehicle: the car. line: racing line (its s = 0 is the start/finish line).
        profile: speed profile starting at s = 0 (distance may exceed a lap).
        road: roughness of the left/right tracks (periodic per lap).
        fs_hz: sample rate of the fine grid, Hz (>= 500 recommended for the wheel-hop mode).
        t_pre_s: standstill before the start, s. t_end_s: end of the session, s.
        tyres: (front, rear) MF 6.1 models (default: the vehicle file's ``.tir`` per axle). g: gravity, m/s^2.
        camber_roll_factor: ISO camber change per radian of body roll relative to the road (the sim
            car's camber gain; the vehicle file has none; 1 = wheels lean with the body, as the
            chassis model's default).
        n_passes: passes of the sideslip/steer iteration (>= 1; the last one's change is in
            ``extra["beta_last_change_rad"]``).
    """
    if fs_hz <= 0 or t_pre_s < 0 or t_end_s <= t_pre_s:
        raise SimError("simulate_truth: need fs_hz > 0 and t_end_s > t_pre_s >= 0")
    if t_end_s - t_pre_s > profile.t_s[-1] + 1e-9:
        raise SimError(f"simulate_truth: the speed profile lasts {profile.t_s[-1]:.1f} s, "
                       f"shorter than the {t_end_s - t_pre_s:.1f} s asked for")
    if n_passes < 1:
        raise SimError(f"simulate_truth: n_passes must be >= 1, got {n_passes}")
    tyres = tyres or (load_tir(vehicle.tyres.tir_files[0]), load_tir(vehicle.tyres.tir_files[1]))
    v = vehicle
    m, ms = v.mass.total_kg, v.mass.sprung_total_kg
    mu_c = v.mass.unsprung_corner_kg()
    corners = v.geometry.corners_m
    a_f, b_r, wb = v.geometry.a_m, v.geometry.b_m, v.geometry.wheelbase_m
    track = v.geometry.track_m
    h = v.geometry.cog_height_m
    r_wheel = np.repeat(v.tyres.loaded_radius_m, 2)
    h_s = (m * h - float(np.sum(mu_c * r_wheel))) / ms
    h_d = v.drag_height_m()  # the drag's line of action above the ground (default: the CoG height)
    izz = v.mass.inertia_kgm2[2, 2]

    n = int(np.floor(t_end_s * fs_hz)) + 1
    t = np.arange(n) / fs_hz
    moving = t >= t_pre_s
    spl = distance_spline(profile, t_pre_s)
    sd = np.zeros(n)
    sdd = np.zeros(n)
    s = np.zeros(n)
    s[moving], sd[moving], sdd[moving] = spl(t[moving]), spl(t[moving], 1), spl(t[moving], 2)
    sd = np.maximum(sd, 0.0)

    # --- rigid path motion --------------------------------------------------------------------
    p0, p1, p2 = line.position(s), line.position(s, 1), line.position(s, 2)
    kappa = line.curvature(s)
    grade = p1[:, 2]
    speed_h = sd * np.hypot(p1[:, 0], p1[:, 1])
    chi = np.unwrap(np.arctan2(p1[:, 1], p1[:, 0]))
    dchi = kappa * sd  # d(course)/dt, exact for a horizontal-arc-length parameter
    theta_road = -np.arctan(grade)  # ISO pitch: climbing = nose up = negative
    dtheta_road = -(p2[:, 2] * sd) / (1.0 + grade**2)
    vel_path = p1 * sd[:, None]
    acc_path = p2 * (sd**2)[:, None] + p1 * sdd[:, None]
    gvec = np.array([0.0, 0.0, -g])

    # road-aligned frame (yaw = course, pitch = road) for the quasi-static forcing; sideslip is a
    # fraction of a degree to a few degrees, its effect on the forcing is neglected here.
    r_road = Rotation.from_euler("ZYX", np.column_stack([chi, theta_road, np.zeros(n)]))
    f_road = r_road.apply(acc_path - gvec, inverse=True)
    speed = np.linalg.norm(vel_path, axis=1)
    df = v.aero.downforce_n(speed)
    drag = v.aero.drag_n(speed)
    # static loads of the parked car: the weight's road-normal part (the grade's tangential part
    # is neglected, under 0.01 % of the load on this circuit's start line)
    fz0 = v.static_corner_loads_n(float(r_road[:1].apply(-gvec, inverse=True)[0, 2]))

    # --- ride model forcing ----------------------------------------------------------------
    def ride_forcing(f: F64, df_n: F64, drag_n: F64) -> F64:
        """(N, 7) generalised forces on [z, phi, theta, zu x4] from specific force f (N, 3) in the
        road frame, downforce (N, 2) and drag (N,)."""
        return np.column_stack([
            -ms * (f[:, 2] - g) - df_n.sum(axis=1),                     # heave force
            h_s * ms * f[:, 1],                                         # roll moment (inertia at h_s)
            # pitch, nose down > 0: the sprung inertia at h_s, the drag at its line of action h_d
            -h_s * ms * f[:, 0] - h_d * drag_n + a_f * df_n[:, 0] - b_r * df_n[:, 1],
            -(f[:, 2] - g)[:, None] * mu_c[None, :],                    # unsprung inertia, each corner
        ])

    # deviations from the car parked on the start line (in equilibrium there by definition)
    f_rest = r_road[:1].apply(-gvec, inverse=True)
    forcing = ride_forcing(f_road, df, drag) - ride_forcing(f_rest, np.zeros((1, 2)), np.zeros(1))
    s_corner = s[:, None] + corners[None, :, 0] - a_f  # front wheels at s, rear a wheelbase behind
    s_corner = np.where(moving[:, None], s_corner, corners[None, :, 0] - a_f)
    z_road = np.column_stack([road.height(s_corner[:, i], 0 if i % 2 == 0 else 1) for i in range(4)])
    z_road -= z_road[0]  # static equilibrium on the road as it is under the parked car
    model = build_ride_model(v)
    q, qd, qdd = model.simulate(t, z_road, forcing)
    heave, roll_s, pitch_s = q[:, 0], q[:, 1], q[:, 2]
    comp = q @ model.d_matrix.T
    comp_d = qd @ model.d_matrix.T

    # --- road plane under the car, camber, pressure (independent of the sideslip) ---------------
    design = np.column_stack([np.ones(4), corners[:, 1], corners[:, 0]])
    plane = np.linalg.lstsq(design, z_road.T, rcond=None)[0].T  # road plane under the car: c0 + c1 y + c2 x
    # ISO-W inclination: static camber (automotive sign turned to ISO-W per corner) plus the body's
    # roll relative to the road plane times the camber gain (1: the wheels lean with the body). The
    # chassis model estimates camber the same way (chassis.model, camber_roll_factor).
    roll_road = roll_s - plane[:, 1]
    gamma = (ISO_CAMBER_SIGN * v.suspension.static_camber_rad)[None, :] + camber_roll_factor * roll_road[:, None]
    pressure = v.tyres.pressure_pa
    kt = v.tyres.vertical_stiffness_n_per_m
    tyre_dev = kt * (z_road - q[:, 3:])
    side = np.array([-1.0, 1.0, -1.0, 1.0])  # a left turn (f_y > 0) loads the right wheels
    toe = v.suspension.static_toe_rad * side  # toe-in (positive) turns a left wheel clockwise
    driving = speed_h > 1.0
    r_path = dchi
    up = np.array([0.0, 0.0, 1.0])
    pos = p0 + (h + heave)[:, None] * up
    vel = vel_path + qd[:, 0:1] * up
    acc = acc_path + qdd[:, 0:1] * up

    # --- sideslip and steer from the MF 6.1 slips: a fixed-point iteration ----------------------
    # The forces depend on the attitude (yaw = course - beta) and the slips the tyres need for them
    # set beta (rear axle) and the steer (front axle). Start at zero rear slip (beta = b r / v); each
    # pass moves beta by the gap between the rear wheels' mean kinematic and MF slip (d alpha_kin /
    # d beta = -1), and sets the steer so that the front wheels' mean kinematic slip is the MF one.
    # On the default lap the largest change falls 0.08, 0.01, 0.005, 0.003 rad over four passes (RMS
    # 2e-4 rad after the fourth): the beta feedback through the forces (f_x dbeta, Izz beta'') is weak
    # once beta is smoothed (BETA_SMOOTH_S).
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.where(driving, np.arctan(b_r * r_path / np.maximum(speed_h, 1.0)), 0.0)
    beta = gaussian_filter1d(beta, BETA_SMOOTH_S * fs_hz)
    alpha_mf = np.zeros((n, 4))
    beta_change = np.inf
    fade = np.clip((speed_h - 3.0) / 5.0, 0.0, 1.0)
    for _ in range(n_passes):
        beta_used = beta
        beta_dot = np.gradient(beta, t)
        roll = roll_s
        pitch = theta_road + v.geometry.static_pitch_rad + pitch_s
        yaw_c = chi - beta
        euler = np.column_stack([roll, pitch, yaw_c])
        euler_rate = np.column_stack([qd[:, 1], dtheta_road + qd[:, 2], dchi - beta_dot])
        omega = euler_rates_to_body(euler, euler_rate)
        rot = Rotation.from_euler("ZYX", euler[:, ::-1])
        f_body = rot.apply(acc - gvec, inverse=True)
        a_body = rot.apply(acc, inverse=True)
        v_body = rot.apply(vel, inverse=True)

        # corner loads: tyre deflections, plus the unsprung masses' own lateral and longitudinal
        # inertia, which goes straight to the tyres (each wheel of an axle by m_u,axle f_y r / t)
        lat = (2.0 * mu_c * r_wheel)[None, :] * f_body[:, 1:2] / np.repeat(track, 2)[None, :]
        lon_tot = float(np.sum(mu_c * r_wheel)) * f_body[:, 0] / wb
        lon = np.column_stack([-lon_tot / 2, -lon_tot / 2, lon_tot / 2, lon_tot / 2])
        # A tyre pushes on the road, never pulls: where the linear ride model's deflection goes
        # negative (inner front wheel in tight right-handers, by a few tens of N) the wheel is off the
        # ground, its load is 0, and with the load split below it carries no force (the other wheel
        # of the axle takes the axle's whole force). The ride model itself stays linear (the body's
        # extra roll while a wheel is in the air, under 20 N of missing load, is neglected).
        fz = np.maximum(fz0 + tyre_dev + side * lat + lon, 0.0)

        # tyre forces (body axes): axle totals from the rigid-body balance, split by load in the axle
        rdot = np.gradient(omega[:, 2], t)
        fy_tot = m * f_body[:, 1]
        fy_f = (b_r * fy_tot + izz * rdot) / wb
        fy_r = fy_tot - fy_f
        fx_tot = m * f_body[:, 0] + drag
        front_share = np.where(fx_tot >= 0, v.drivetrain.drive_front_fraction, v.drivetrain.brake_balance_front)
        fz_axle = np.column_stack([fz[:, 0] + fz[:, 1], fz[:, 2] + fz[:, 3]])
        share = fz / np.repeat(np.maximum(fz_axle, 1.0), 2, axis=1)
        fy = share * np.column_stack([fy_f, fy_f, fy_r, fy_r])
        fx_axle = np.column_stack([front_share * fx_tot, (1.0 - front_share) * fx_tot])
        fx = share * np.repeat(fx_axle, 2, axis=1)

        # contact-point velocities; steer so that the front's mean kinematic slip is its MF slip
        v_wheel = v_body[:, None, :] + np.cross(omega[:, None, :], corners[None, :, :])
        vel_angle = np.arctan2(v_wheel[:, :, 1], np.maximum(v_wheel[:, :, 0], 0.5))
        # (a lifted wheel has no MF slip: the wheel on the ground sets the steer alone; nan_mean, not
        # np.nanmean, so an axle with both wheels lifted gives 0 without a warning)
        steer = np.where(driving, nan_mean(alpha_mf[:, :2] - toe[:2] + vel_angle[:, :2]), 0.0)
        wheel_dir = toe + np.column_stack([steer, steer, np.zeros(n), np.zeros(n)])
        alpha_kin = np.where(driving[:, None], kinematic_slip_angle(v_wheel, wheel_dir), 0.0)

        # forces and speed in the wheel axes (ISO-W: x along the wheel's heading), then MF 6.1
        cw, sw = np.cos(wheel_dir), np.sin(wheel_dir)
        fx_w = cw * fx + sw * fy
        fy_w = -sw * fx + cw * fy
        vx_w = cw * v_wheel[:, :, 0] + sw * v_wheel[:, :, 1]
        slips = mf_slips(tyres, fx_w, fy_w, fz, gamma, vx_w, pressure, driving)
        alpha_mf = slips.alpha_rad

        # next beta: rear mean kinematic slip onto the rear mean MF slip
        gap = nan_mean(alpha_kin[:, 2:] - alpha_mf[:, 2:])
        # faded in from 3 to 8 m/s: at walking pace the kinematic slip is ill-conditioned (a mm/s of
        # lateral velocity is a degree) and the forces, so the MF slips, are near zero anyway
        beta_new = gaussian_filter1d(np.where(driving, beta + fade * gap, 0.0), BETA_SMOOTH_S * fs_hz)
        beta_change = float(np.max(np.abs(beta_new - beta)))
        beta = beta_new
    beta = beta_used  # the truth is the last pass's state (its forces and its MF slips)
    # --- ride heights, damper travel ------------------------------------------------------
    body_corner = q[:, :3] @ np.column_stack([np.ones(4), corners[:, 1], -corners[:, 0]]).T
    rp = v.geometry.ride_height_points_m
    body_rp = heave[:, None] + roll_s[:, None] * rp[None, :, 1] - pitch_s[:, None] * rp[None, :, 0]
    road_rp = plane[:, 0:1] + plane[:, 1:2] * rp[None, :, 1] + plane[:, 2:3] * rp[None, :, 0]
    mr = v.suspension.motion_ratio

    lap_index = np.where(moving, np.floor(s / line.length_m).astype(np.int64) + 1, 0)
    return Truth(
        t_s=t, position_m=pos, velocity_mps=vel, acceleration_mps2=acc, euler_rad=np.column_stack(
            [roll, pitch, np.angle(np.exp(1j * yaw_c))]), euler_rate_rps=euler_rate, omega_body_rps=omega,
        specific_force_body_mps2=f_body, accel_body_mps2=a_body, s_m=s, speed_mps=np.linalg.norm(vel, axis=1),
        fz_n=fz, fx_n=fx, fy_n=fy, downforce_n=df, drag_n=drag, slip_angle_rad=slips.alpha_rad,
        slip_ratio=slips.kappa,
        steer_rad=steer, ride_height_m=body_rp - road_rp, damper_m=comp / mr, damper_velocity_mps=comp_d / mr,
        wheel_m=q[:, 3:], road_m=z_road, body_corner_m=body_corner, heave_m=heave, ride_roll_rad=roll_s,
        ride_pitch_rad=pitch_s, yaw_moment_nm=izz * rdot, lap_index=lap_index,
        extra={"beta_rad": beta, "unsprung_accel_mps2": qdd[:, 3:], "yaw_unwrapped_rad": yaw_c,
               "heave_accel_mps2": qdd[:, 0], "specific_force_road_mps2": f_road,
               "camber_rad": gamma, "slip_angle_kin_rad": alpha_kin, "saturated": slips.saturated.astype(float),
               "wheel_lift": slips.lifted.astype(float),
               "grip_utilisation": slips.utilisation, "fx_wheel_n": fx_w, "fy_wheel_n": fy_w,
               "vx_wheel_mps": vx_w, "beta_last_change_rad": np.array([beta_change])},
    )
