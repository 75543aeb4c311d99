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
   direct load transfer; tyre forces from the rigid-body balance; slip from the kinematics.

The sideslip beta (and so the slip angles) comes from a simplified Magic Formula tyre
(:class:`SimpleTyre`), not from the project's MF 6.1 model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.vehicle import STANDARD_GRAVITY, Vehicle
from suspension_analysis.sim.errors import SimError
from suspension_analysis.sim.lapsim import SpeedProfile
from suspension_analysis.sim.ride import build_ride_model
from suspension_analysis.sim.road import RoadProfile
from suspension_analysis.sim.track import Path3D

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimpleTyre:
    """Simplified Magic Formula F = D Fz sin(C atan(B x)) for the slip truth (no load sensitivity,
    so wheels of one axle at one slip share force in proportion to load).

    Attributes:
        b_y, c_y: lateral stiffness and shape factors (peak at alpha = tan(pi / 2 C) / B, 4 deg).
        b_x, c_x: longitudinal factors (peak at slip ratio 0.10).
        mu_y, mu_x: peak friction at the static corner load (the lap simulation's mu).
        load_sensitivity: as :class:`~.lapsim.LapSimParams`, per corner load / static corner load.
    """

    b_y: float = 24.8
    c_y: float = 1.5
    b_x: float = 17.3
    c_x: float = 1.5
    mu_y: float = 1.9
    mu_x: float = 1.8
    load_sensitivity: float = 0.12

    def _mu(self, mu0: float, fz: F64, fz0: F64) -> F64:
        return np.asarray(mu0 * np.maximum(1.0 - self.load_sensitivity * (fz / fz0 - 1.0), 0.25), float)

    def slip_angle(self, fy: F64, fz: F64, fz0: F64) -> F64:
        """Slip angle (rad) giving lateral force fy at load fz (pre-peak branch, clipped at the peak)."""
        r = np.clip(fy / (self._mu(self.mu_y, fz, fz0) * np.maximum(fz, 1.0)), -0.999, 0.999)
        return np.asarray(np.tan(np.arcsin(r) / self.c_y) / self.b_y, float)

    def slip_ratio(self, fx: F64, fz: F64, fz0: F64) -> F64:
        """Slip ratio giving longitudinal force fx at load fz (pre-peak branch, clipped at the peak)."""
        r = np.clip(fx / (self._mu(self.mu_x, fz, fz0) * np.maximum(fz, 1.0)), -0.999, 0.999)
        return np.asarray(np.tan(np.arcsin(r) / self.c_x) / self.b_x, float)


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
        fz_n, fx_n, fy_n: (N, 4) tyre forces (body axes, fz = vertical load).
        downforce_n: (N, 2) front, rear. drag_n: (N,).
        slip_angle_rad, slip_ratio: (N, 4). steer_rad: (N,) front road-wheel steer angle.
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
                   t_pre_s: float, t_end_s: float, tyre: SimpleTyre | None = None,
                   g: float = STANDARD_GRAVITY) -> Truth:
    """Truth at ``fs_hz`` from t = 0 to ``t_end_s`` (car at rest on the start line until ``t_pre_s``).

    Args:
        vehicle: the car. line: racing line (its s = 0 is the start/finish line).
        profile: speed profile starting at s = 0 (distance may exceed a lap).
        road: roughness of the left/right tracks (periodic per lap).
        fs_hz: sample rate of the fine grid, Hz (>= 500 recommended for the wheel-hop mode).
        t_pre_s: standstill before the start, s. t_end_s: end of the session, s.
        tyre: slip-truth tyre (default :class:`SimpleTyre`). g: gravity, m/s^2.
    """
    if fs_hz <= 0 or t_pre_s < 0 or t_end_s <= t_pre_s:
        raise SimError("simulate_truth: need fs_hz > 0 and t_end_s > t_pre_s >= 0")
    if t_end_s - t_pre_s > profile.t_s[-1] + 1e-9:
        raise SimError(f"simulate_truth: the speed profile lasts {profile.t_s[-1]:.1f} s, "
                       f"shorter than the {t_end_s - t_pre_s:.1f} s asked for")
    tyre = tyre or SimpleTyre()
    v = vehicle
    m, ms = v.mass.total_kg, v.mass.sprung_total_kg
    mu_c = v.mass.unsprung_corner_kg()
    corners = v.geometry.corners_m
    a_f, b_r, wb = v.geometry.a_m, v.geometry.b_m, v.geometry.wheelbase_m
    track = v.geometry.track_m
    h = v.geometry.cog_height_m
    r_wheel = np.repeat(v.tyres.loaded_radius_m, 2)
    h_s = (m * h - float(np.sum(mu_c * r_wheel))) / ms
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
            -h_s * (ms * f[:, 0] + drag_n) + a_f * df_n[:, 0] - b_r * df_n[:, 1],  # pitch, nose down > 0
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

    # --- sideslip from the rear axle's lateral force (simple tyre) ----------------------------
    r_path = dchi
    rdot_path = np.gradient(r_path, t)
    fy_tot0 = m * f_road[:, 1]
    fy_r0 = (a_f * fy_tot0 - izz * rdot_path) / wb
    alpha_r = tyre.slip_angle(fy_r0, fz0[2:].sum() + df[:, 1], fz0[2:].sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        # rear-axle lateral velocity v_y - b r = -v_x tan(alpha_r)  ->  beta = atan(b r / v - tan(alpha_r))
        beta_raw = np.arctan(b_r * r_path / np.maximum(speed_h, 1.0) - np.tan(alpha_r))
        beta = np.where(speed_h > 1.0, beta_raw, 0.0)
    beta = gaussian_filter1d(beta, 0.02 * fs_hz)
    beta_dot = np.gradient(beta, t)

    # --- final attitude, rates, position and accelerations ------------------------------------
    roll = roll_s
    pitch = theta_road + v.geometry.static_pitch_rad + pitch_s
    yaw_c = chi - beta
    euler = np.column_stack([roll, pitch, yaw_c])
    euler_rate = np.column_stack([qd[:, 1], dtheta_road + qd[:, 2], dchi - beta_dot])
    omega = euler_rates_to_body(euler, euler_rate)
    up = np.array([0.0, 0.0, 1.0])
    pos = p0 + (h + heave)[:, None] * up
    vel = vel_path + qd[:, 0:1] * up
    acc = acc_path + qdd[:, 0:1] * up
    rot = Rotation.from_euler("ZYX", euler[:, ::-1])
    f_body = rot.apply(acc - gvec, inverse=True)
    a_body = rot.apply(acc, inverse=True)
    v_body = rot.apply(vel, inverse=True)

    # --- corner loads -----------------------------------------------------------------------
    kt = v.tyres.vertical_stiffness_n_per_m
    tyre_dev = kt * (z_road - q[:, 3:])
    # unsprung masses' own lateral and longitudinal inertia goes straight to the tyres
    # each wheel of an axle changes by m_u,axle f_y r / t (m_u,axle = 2 x the corner's)
    lat = (2.0 * mu_c * r_wheel)[None, :] * f_body[:, 1:2] / np.repeat(track, 2)[None, :]
    side = np.array([-1.0, 1.0, -1.0, 1.0])  # a left turn (f_y > 0) loads the right wheels
    lon_tot = float(np.sum(mu_c * r_wheel)) * f_body[:, 0] / wb
    lon = np.column_stack([-lon_tot / 2, -lon_tot / 2, lon_tot / 2, lon_tot / 2])
    fz = fz0 + tyre_dev + side * lat + lon

    # --- tyre forces: axle totals from the rigid-body balance, split by load within the axle --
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

    # --- slip: kinematic at every wheel; front steer set so the front slip matches the tyre ----
    v_wheel = v_body[:, None, :] + np.cross(omega[:, None, :], corners[None, :, :])
    toe = v.suspension.static_toe_rad * np.array([-1.0, 1.0, -1.0, 1.0])  # toe-in points inboard
    vel_angle = np.arctan2(v_wheel[:, :, 1], np.maximum(v_wheel[:, :, 0], 0.5))
    alpha_f_need = tyre.slip_angle(fy_f, fz_axle[:, 0], fz0[:2].sum())
    steer = np.where(speed_h > 1.0, alpha_f_need + vel_angle[:, :2].mean(axis=1), 0.0)
    wheel_dir = toe + np.column_stack([steer, steer, np.zeros(n), np.zeros(n)])
    alpha = np.where(speed_h[:, None] > 1.0, wheel_dir - vel_angle, 0.0)
    slip_ratio = np.where(speed_h[:, None] > 1.0, tyre.slip_ratio(fx, fz, fz0), 0.0)

    # --- ride heights, damper travel ------------------------------------------------------
    body_corner = q[:, :3] @ np.column_stack([np.ones(4), corners[:, 1], -corners[:, 0]]).T
    design = np.column_stack([np.ones(4), corners[:, 1], corners[:, 0]])
    plane = np.linalg.lstsq(design, z_road.T, rcond=None)[0].T  # road plane under the car: c0 + c1 y + c2 x
    rp = v.geometry.ride_height_points_m
    body_rp = heave[:, None] + roll_s[:, None] * rp[None, :, 1] - pitch_s[:, None] * rp[None, :, 0]
    road_rp = plane[:, 0:1] + plane[:, 1:2] * rp[None, :, 1] + plane[:, 2:3] * rp[None, :, 0]
    mr = v.suspension.motion_ratio

    lap_index = np.where(moving, np.floor(s / line.length_m).astype(np.int64) + 1, 0)
    return Truth(
        t_s=t, position_m=pos, velocity_mps=vel, acceleration_mps2=acc, euler_rad=np.column_stack(
            [roll, pitch, np.angle(np.exp(1j * yaw_c))]), euler_rate_rps=euler_rate, omega_body_rps=omega,
        specific_force_body_mps2=f_body, accel_body_mps2=a_body, s_m=s, speed_mps=np.linalg.norm(vel, axis=1),
        fz_n=fz, fx_n=fx, fy_n=fy, downforce_n=df, drag_n=drag, slip_angle_rad=alpha, slip_ratio=slip_ratio,
        steer_rad=steer, ride_height_m=body_rp - road_rp, damper_m=comp / mr, damper_velocity_mps=comp_d / mr,
        wheel_m=q[:, 3:], road_m=z_road, body_corner_m=body_corner, heave_m=heave, ride_roll_rad=roll_s,
        ride_pitch_rad=pitch_s, yaw_moment_nm=izz * rdot, lap_index=lap_index,
        extra={"beta_rad": beta, "unsprung_accel_mps2": qdd[:, 3:], "yaw_unwrapped_rad": yaw_c,
               "heave_accel_mps2": qdd[:, 0], "specific_force_road_mps2": f_road},
    )
