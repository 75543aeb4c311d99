"""Chassis attitude from the gyro, with slow roll/pitch and yaw drift corrected.

Conventions: quaternions are scalar-last ``(x, y, z, w)`` as in ``scipy.spatial.transform.Rotation``
and rotate body vectors (ISO 8855 / REP-103: x forward, y left, z up) into the ENU world frame:
``v_enu = R(q) @ v_body``. Roll, pitch and yaw are the intrinsic Z-Y'-X'' angles (yaw 0 = east,
counter-clockwise positive, as the contract says).

Two layers:

* :func:`integrate_gyro` is the exact strapdown integration of the body rate: per step the body
  rotates by ``exp(omega * dt)`` (exponential map of the rotation vector, not per-axis products),
  ``q_{k+1} = q_k (x) exp(omega_k+1/2 dt)``. It is fully vectorised: the step rotations come from
  ``Rotation.from_rotvec`` and their running product is a parallel prefix scan (quaternion product
  is associative), ``log2(N)`` vectorised compositions instead of ``N`` Python steps.
* :class:`AttitudeFilter` / :func:`estimate_attitude` add a complementary (Mahony-type, explicit
  complementary filter on SO(3)) correction: the measured gravity direction pulls roll and pitch,
  the course over ground pulls yaw, and an integral term estimates the gyro bias. The gravity
  reference is the specific force minus the kinematic acceleration of a car moving along its x
  axis, and it is gated off when that compensation is unreliable (hard cornering) or the magnitude
  is wrong; the course is used only when the car moves and does not turn hard (sideslip small).
  Offline, the filter runs forward, backward and forward again and the two converged passes are
  averaged: a zero-phase estimate without the start-up transient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from suspension_analysis.fusion.errors import FusionError

FloatArray = NDArray[np.float64]

STANDARD_GRAVITY_MPS2 = 9.80665


def _as_stamps_and_rates(t_s: ArrayLike, rates: ArrayLike, name: str) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(t_s, dtype=np.float64)
    w = np.asarray(rates, dtype=np.float64)
    if t.ndim != 1 or w.ndim != 2 or w.shape != (t.size, 3):
        raise FusionError(f"{name}: stamps must be (N,) and vectors (N, 3); got {t.shape} and {w.shape}")
    if t.size < 1:
        raise FusionError(f"{name}: need at least one sample")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(w))):
        raise FusionError(f"{name}: stamps and vectors must be finite (clean the input first)")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise FusionError(f"{name}: stamps must be strictly increasing")
    return t, w


def quaternion_multiply(p: FloatArray, q: FloatArray) -> FloatArray:
    """Hamilton product ``p (x) q`` of quaternions (..., 4), scalar last; ``R(p (x) q) = R(p) R(q)``.

    Same result as ``Rotation * Rotation`` but written out in numpy: scipy's composition costs about
    0.6 us per element (it re-normalises and validates), ten times this, and the prefix scan below
    calls it log2(N) times on arrays of length N.
    """
    px, py, pz, pw = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qx, qy, qz, qw = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ],
        axis=-1,
    )


def _prefix_product(q: FloatArray) -> FloatArray:
    """Inclusive running product ``P_k = q_0 (x) q_1 (x) ... (x) q_k`` of unit quaternions (M, 4) xyzw.

    Hillis-Steele scan: after the pass with shift ``s`` every entry holds the product of the last
    ``2 s`` factors ending at it; each pass is one vectorised composition, so the whole scan costs
    ``ceil(log2 M)`` array operations. Rounding differs from the sequential product only by
    re-association (a few ulp per pass); the result is renormalised.
    """
    out = q.copy()
    shift = 1
    m = out.shape[0]
    while shift < m:
        out[shift:] = quaternion_multiply(out[:-shift], out[shift:])
        shift *= 2
    out /= np.linalg.norm(out, axis=1)[:, None]
    return out


def step_rates(t_s: ArrayLike, gyro_radps: ArrayLike) -> FloatArray:
    """Effective body rate (N-1, 3) of each interval: ``phi_k / dt_k`` with the rotation vector

    ``phi_k = (w_k + w_k+1) dt / 2 + dt^2 / 12 (w_k x w_k+1)``,

    the Bortz rotation-vector equation integrated for a rate varying linearly over the step; the
    cross term is the coning correction that a per-step mean rate misses (it makes the scheme fourth
    order instead of second for coning motion).
    """
    dt = np.diff(np.asarray(t_s, dtype=np.float64))[:, None]
    w = np.asarray(gyro_radps, dtype=np.float64)
    w0, w1 = w[:-1], w[1:]
    return np.asarray(0.5 * (w0 + w1) + dt / 12.0 * np.cross(w0, w1))


def integrate_gyro(t_s: ArrayLike, gyro_radps: ArrayLike, q0_xyzw: ArrayLike | None = None) -> FloatArray:
    """Exact strapdown attitude from body rates alone (no drift correction).

    Args:
        t_s: sample stamps (N,), s, strictly increasing.
        gyro_radps: body angular rate (N, 3), rad/s, body frame.
        q0_xyzw: attitude at ``t_s[0]`` (4,), xyzw, body -> ENU; identity if omitted.

    Returns:
        Unit quaternions (N, 4), xyzw, body -> ENU.

    Per interval the rotation vector comes from the two bounding rate samples with the coning
    correction (:func:`step_rates`) and the step rotation is its exact exponential map, so a constant
    rate is integrated without error whatever the step.
    """
    t, w = _as_stamps_and_rates(t_s, gyro_radps, "integrate_gyro")
    r0 = Rotation.identity() if q0_xyzw is None else Rotation.from_quat(np.asarray(q0_xyzw, dtype=np.float64))
    out = np.empty((t.size, 4))
    out[0] = r0.as_quat()
    if t.size == 1:
        return out
    steps = Rotation.from_rotvec(step_rates(t, w) * np.diff(t)[:, None]).as_quat()
    out[1:] = quaternion_multiply(r0.as_quat()[None, :], _prefix_product(steps))
    return out


def quaternion_to_euler(q_xyzw: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Roll, pitch, yaw (each (N,), rad) from quaternions (N, 4) xyzw, intrinsic Z-Y'-X'' (yaw first)."""
    ypr = Rotation.from_quat(np.asarray(q_xyzw, dtype=np.float64)).as_euler("ZYX")
    ypr = np.atleast_2d(ypr)
    return ypr[:, 2], ypr[:, 1], ypr[:, 0]


def euler_to_quaternion(roll_rad: ArrayLike, pitch_rad: ArrayLike, yaw_rad: ArrayLike) -> FloatArray:
    """Quaternions (N, 4) xyzw from roll, pitch, yaw (N,) in rad, intrinsic Z-Y'-X''."""
    ypr = np.stack(
        np.broadcast_arrays(
            np.asarray(yaw_rad, dtype=np.float64),
            np.asarray(pitch_rad, dtype=np.float64),
            np.asarray(roll_rad, dtype=np.float64),
        ),
        axis=-1,
    )
    return np.asarray(Rotation.from_euler("ZYX", np.atleast_2d(ypr)).as_quat())


def rotation_matrices(q_xyzw: ArrayLike) -> FloatArray:
    """Rotation matrices (N, 3, 3) body -> ENU from quaternions (N, 4) xyzw."""
    return np.asarray(Rotation.from_quat(np.atleast_2d(np.asarray(q_xyzw, dtype=np.float64))).as_matrix())


def wrap_angle(a: ArrayLike) -> FloatArray:
    """Angles wrapped to [-pi, pi)."""
    return np.asarray((np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi)


@dataclass(frozen=True)
class AttitudeConfig:
    """Gains and gates of the complementary attitude filter.

    Attributes:
        gravity_gain_radps: proportional gain pulling roll/pitch to the gravity direction, 1/s
            (time constant 1/gain).
        gravity_bias_gain: integral gain for the roll/pitch gyro bias, 1/s^2.
        yaw_gain_radps: proportional gain pulling yaw to the course over ground, 1/s.
        yaw_bias_gain: integral gain for the yaw-axis gyro bias, 1/s^2.
        gravity_mps2: gravity magnitude, m/s^2.
        gravity_gate_mps2: deviation of the compensated specific-force magnitude from ``gravity_mps2``
            at which the gravity weight falls to zero (linear ramp), m/s^2.
        lateral_gate_mps2: compensated lateral (centripetal) acceleration at which the gravity weight
            falls to zero: the compensation assumes no sideslip, whose error grows with it, m/s^2.
        course_min_speed_mps: speed below which the course over ground is not used, m/s.
        course_max_yaw_rate_radps: yaw rate above which the course is not used (sideslip), rad/s.
        max_gyro_bias_radps: clamp of each estimated gyro-bias component, rad/s.
        quiet_gate_mps2, quiet_rate_radps: with the speed unknown, gravity is used only when the
            specific-force magnitude is within this of gravity (m/s^2) and the summed absolute body
            rate is below this (rad/s): a car at rest or cruising steadily.
    """

    gravity_gain_radps: float = 0.3
    gravity_bias_gain: float = 0.0225
    yaw_gain_radps: float = 0.3
    yaw_bias_gain: float = 0.0225
    gravity_mps2: float = STANDARD_GRAVITY_MPS2
    gravity_gate_mps2: float = 1.0
    lateral_gate_mps2: float = 12.0
    course_min_speed_mps: float = 5.0
    course_max_yaw_rate_radps: float = 0.15
    max_gyro_bias_radps: float = 0.05
    quiet_gate_mps2: float = 0.2
    quiet_rate_radps: float = 0.05


def course_reference(
    velocity_enu_mps: FloatArray, gyro_radps: FloatArray, config: AttitudeConfig
) -> tuple[FloatArray, FloatArray]:
    """Course over ground (N,) rad (ENU, 0 = east, CCW) and its weight (N,) in [0, 1].

    The course equals the yaw only without sideslip, so the weight ramps from 1 at zero yaw rate to 0
    at ``course_max_yaw_rate_radps`` and is 0 below ``course_min_speed_mps`` (direction undefined).
    NaN velocities get weight 0.
    """
    vx, vy = velocity_enu_mps[:, 0], velocity_enu_mps[:, 1]
    speed = np.hypot(vx, vy)
    ok = np.isfinite(speed) & (speed > config.course_min_speed_mps)
    course = np.where(ok, np.arctan2(np.where(ok, vy, 0.0), np.where(ok, vx, 1.0)), 0.0)
    w_rate = np.clip(1.0 - np.abs(gyro_radps[:, 2]) / config.course_max_yaw_rate_radps, 0.0, 1.0)
    return course, np.where(ok, w_rate, 0.0)


def initial_attitude(specific_force_mps2: FloatArray, yaw_rad: float = 0.0) -> FloatArray:
    """Quaternion (4,) xyzw levelled from a mean specific force (3,) (body at rest or steady) and a yaw."""
    fx, fy, fz = (float(c) for c in specific_force_mps2)
    roll = math.atan2(fy, fz)
    pitch = math.atan2(-fx, math.hypot(fy, fz))
    return euler_to_quaternion(roll, pitch, yaw_rad)[0]


class AttitudeFilter:
    """Stateful complementary attitude filter; one :meth:`step` per IMU sample (live node and offline).

    State: attitude quaternion ``q`` (xyzw, body -> ENU) and gyro bias ``b`` (rad/s, body frame).
    Per step (explicit complementary filter on SO(3), Mahony et al. 2008)::

        u     = R(q)^T e_up                      predicted world-up in the body frame
        e_g   = w_g (m x u)                      m: measured up; rotates u towards m (roll/pitch only)
        e_y   = w_c wrap(course - yaw) u         rotation about world up (yaw only)
        b    <- b - (ki_g e_g + ki_y e_y) dt
        omega = omega_meas - b + kp_g e_g + kp_y e_y
        q    <- q (x) exp(omega dt)              exact exponential map, then renormalised

    Written with plain floats: called once per sample, numpy's per-call overhead on 3-vectors would
    cost more than the arithmetic.
    """

    def __init__(
        self,
        config: AttitudeConfig | None = None,
        q0_xyzw: ArrayLike | None = None,
        gyro_bias_radps: ArrayLike | None = None,
    ) -> None:
        self.config = config or AttitudeConfig()
        q = np.array([0.0, 0.0, 0.0, 1.0]) if q0_xyzw is None else np.asarray(q0_xyzw, dtype=np.float64)
        q = q / np.linalg.norm(q)
        self.q: tuple[float, float, float, float] = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        b = np.zeros(3) if gyro_bias_radps is None else np.asarray(gyro_bias_radps, dtype=np.float64)
        self.b: tuple[float, float, float] = (float(b[0]), float(b[1]), float(b[2]))

    @property
    def quaternion(self) -> FloatArray:
        """Current attitude (4,) xyzw, body -> ENU."""
        return np.array(self.q)

    @property
    def gyro_bias(self) -> FloatArray:
        """Current gyro bias estimate (3,), rad/s, body frame."""
        return np.array(self.b)

    def step(
        self,
        dt: float,
        wx: float,
        wy: float,
        wz: float,
        fx: float,
        fy: float,
        fz: float,
        speed: float = 0.0,
        speed_rate: float = 0.0,
        course: float = 0.0,
        w_c: float = 0.0,
    ) -> None:
        """Advance by ``dt`` s with body rate (wx, wy, wz) rad/s (effective rate over the step).

        (fx, fy, fz) is the specific force (m/s^2, body) at the end of the step, ``speed`` (m/s) and
        ``speed_rate`` (m/s^2) the ground speed and its derivative (0 when unknown: no kinematic
        compensation); ``course`` (rad, ENU) is the course over ground with weight ``w_c`` in [0, 1].
        """
        qs, bs = _complementary_steps(
            self.config,
            self.q,
            self.b,
            [dt],
            [[wx, wy, wz]],
            [[fx, fy, fz]],
            [speed],
            [speed_rate],
            [course],
            [w_c],
        )
        self.q, self.b = qs[-1], bs[-1]


Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


def _complementary_steps(
    c: AttitudeConfig,
    q: Quat,
    b: Vec3,
    dts: list[float],
    rates: list[list[float]],
    forces: list[list[float]],
    speeds: list[float],
    speed_rates: list[float],
    courses: list[float],
    w_cs: list[float],
) -> tuple[list[Quat], list[Vec3]]:
    """The filter equations of :class:`AttitudeFilter` over a run of steps (the one implementation,
    shared by the live and offline doors). Returns the states after each step.

    Gravity reference: for a car moving along its x axis at speed V the body-frame kinematic
    acceleration is ``a_b = dv_b/dt + omega x v_b = [dV/dt, omega_z V, -omega_y V]`` (omega bias-
    corrected: a yaw-rate bias of 0.005 rad/s at 80 m/s would tilt the reference by 2 deg) and
    ``f - a_b`` points along world up. Its weight ramps to 0 when its magnitude is off by
    ``gravity_gate_mps2`` (unmodelled acceleration) or the lateral term reaches ``lateral_gate_mps2``
    (the no-sideslip assumption's error grows with it).

    Plain Python floats in one loop: per sample numpy's call overhead on 3-vectors would cost more
    than the arithmetic itself.
    """
    x, y, z, w = q
    bx, by, bz = b
    kg, ky = c.gravity_gain_radps, c.yaw_gain_radps
    ig, iy = c.gravity_bias_gain, c.yaw_bias_gain
    lim = c.max_gyro_bias_radps
    g0, inv_gate, inv_lat = c.gravity_mps2, 1.0 / c.gravity_gate_mps2, 1.0 / c.lateral_gate_mps2
    two_pi, pi = 2.0 * math.pi, math.pi
    sin, cos, sqrt, atan2 = math.sin, math.cos, math.sqrt, math.atan2
    q_out: list[Quat] = []
    b_out: list[Vec3] = []
    inv_quiet, quiet_rate = 1.0 / c.quiet_gate_mps2, c.quiet_rate_radps
    for dt, (wx, wy, wz), (fx, fy, fz), v, vd, course, w_c in zip(
        dts, rates, forces, speeds, speed_rates, courses, w_cs, strict=True
    ):
        if v == v and vd == vd:  # speed and its rate known (not NaN): compensate
            lat = (wz - bz) * v
            mx, my, mz = fx - vd, fy - lat, fz + (wy - by) * v
            mn = sqrt(mx * mx + my * my + mz * mz)
            w_mag = 1.0 - abs(mn - g0) * inv_gate
            w_lat = 1.0 - abs(lat) * inv_lat
            w_g = w_mag * w_lat if (w_mag > 0.0 and w_lat > 0.0) else 0.0
        else:
            # Speed unknown (no GPS): a moving car's acceleration cannot be removed and |f| grows only
            # with its square, so trust gravity only when quiet (tight magnitude gate, hardly rotating).
            mx, my, mz = fx, fy, fz
            mn = sqrt(mx * mx + my * my + mz * mz)
            w_g = 1.0 - abs(mn - g0) * inv_quiet
            if w_g < 0.0 or abs(wx) + abs(wy) + abs(wz) > quiet_rate:
                w_g = 0.0
        # Predicted up in body = third row of R(q).
        ux = 2.0 * (x * z - y * w)
        uy = 2.0 * (y * z + x * w)
        uz = 1.0 - 2.0 * (x * x + y * y)
        if w_g > 0.0 and mn > 0.0:
            w_g /= mn  # normalises m
            gx = w_g * (my * uz - mz * uy)
            gy = w_g * (mz * ux - mx * uz)
            gz = w_g * (mx * uy - my * ux)
        else:
            gx = gy = gz = 0.0
        if w_c > 0.0:
            yaw = atan2(2.0 * (x * y + z * w), 1.0 - 2.0 * (y * y + z * z))
            s = w_c * ((course - yaw + pi) % two_pi - pi)
            yx, yy, yz = s * ux, s * uy, s * uz
        else:
            yx = yy = yz = 0.0
        bx = min(lim, max(-lim, bx - (ig * gx + iy * yx) * dt))
        by = min(lim, max(-lim, by - (ig * gy + iy * yy) * dt))
        bz = min(lim, max(-lim, bz - (ig * gz + iy * yz) * dt))
        rx = (wx - bx + kg * gx + ky * yx) * dt
        ry = (wy - by + kg * gy + ky * yy) * dt
        rz = (wz - bz + kg * gz + ky * yz) * dt
        angle = sqrt(rx * rx + ry * ry + rz * rz)
        # exp(r) = (sin(|r|/2) r/|r|, cos(|r|/2)); the series keeps it exact to rounding near 0.
        sk = sin(0.5 * angle) / angle if angle > 1e-8 else 0.5 - angle * angle / 48.0
        dx, dy, dz, dw = rx * sk, ry * sk, rz * sk, cos(0.5 * angle)
        # Hamilton product q (x) dq, scalar last, then renormalise.
        nx = w * dx + x * dw + y * dz - z * dy
        ny = w * dy - x * dz + y * dw + z * dx
        nz = w * dz + x * dy - y * dx + z * dw
        nw = w * dw - x * dx - y * dy - z * dz
        inv = 1.0 / sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
        x, y, z, w = nx * inv, ny * inv, nz * inv, nw * inv
        q_out.append((x, y, z, w))
        b_out.append((bx, by, bz))
    return q_out, b_out


def _run_pass(
    flt: AttitudeFilter,
    dt: FloatArray,
    w_mid: FloatArray,
    f: FloatArray,
    v: FloatArray,
    vd: FloatArray,
    course: FloatArray,
    w_c: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Run ``flt`` over N-1 steps; returns quaternions (N, 4) and biases (N, 3) including the start."""
    q_out = np.empty((dt.size + 1, 4))
    b_out = np.empty((dt.size + 1, 3))
    q_out[0] = flt.q
    b_out[0] = flt.b
    qs, bs = _complementary_steps(
        flt.config,
        flt.q,
        flt.b,
        dt.tolist(),
        w_mid.tolist(),
        f.tolist(),
        v.tolist(),
        vd.tolist(),
        course.tolist(),
        w_c.tolist(),
    )
    if qs:
        q_out[1:] = qs
        b_out[1:] = bs
        flt.q, flt.b = qs[-1], bs[-1]
    return q_out, b_out


@dataclass(frozen=True)
class AttitudeEstimate:
    """Attitude along a session: quaternions (N, 4) xyzw body -> ENU and gyro bias (N, 3) rad/s."""

    quaternion_xyzw: FloatArray
    gyro_bias_radps: FloatArray


def estimate_attitude(
    t_s: ArrayLike,
    gyro_radps: ArrayLike,
    specific_force_mps2: ArrayLike,
    *,
    speed_mps: ArrayLike | None = None,
    speed_rate_mps2: ArrayLike | None = None,
    velocity_enu_mps: ArrayLike | None = None,
    config: AttitudeConfig | None = None,
    q0_xyzw: ArrayLike | None = None,
    smooth: bool = True,
) -> AttitudeEstimate:
    """Drift-corrected attitude of a whole session (offline door).

    Args:
        t_s: IMU stamps (N,), s, strictly increasing.
        gyro_radps: body rates (N, 3), rad/s.
        specific_force_mps2: accelerometer specific force (N, 3), m/s^2, body frame.
        speed_mps, speed_rate_mps2: ground speed and its derivative at the IMU stamps (N,), NaN where
            unknown (GPS outage); used to remove the kinematic acceleration from the gravity
            reference. Where unknown, gravity is used only when the car is quiet.
        velocity_enu_mps: ENU velocity (N, 3) at the IMU stamps, NaN where unknown; its course
            corrects the yaw.
        q0_xyzw: initial attitude; default levelled from the first 0.5 s of specific force with the
            first usable course as yaw.
        smooth: run forward, backward, forward and average the two converged passes (zero phase,
            no start-up transient); ``False`` gives the causal forward filter the node runs.

    Returns:
        :class:`AttitudeEstimate` at the IMU stamps.
    """
    cfg = config or AttitudeConfig()
    t, gyro = _as_stamps_and_rates(t_s, gyro_radps, "estimate_attitude gyro")
    _, f = _as_stamps_and_rates(t, specific_force_mps2, "estimate_attitude specific force")
    n = t.size
    nan = np.full(n, np.nan)
    v = nan if speed_mps is None else np.asarray(speed_mps, dtype=np.float64)
    vd = nan if speed_rate_mps2 is None else np.asarray(speed_rate_mps2, dtype=np.float64)
    vel = np.full((n, 3), np.nan) if velocity_enu_mps is None else np.asarray(velocity_enu_mps, np.float64)
    if v.shape != (n,) or vd.shape != (n,) or vel.shape != (n, 3):
        raise FusionError("estimate_attitude: speed (N,), speed rate (N,) and velocity (N, 3) must match t")
    known = np.isfinite(v) & np.isfinite(vd)
    v = np.where(known, v, np.nan)
    vd = np.where(known, vd, np.nan)
    course, w_c = course_reference(vel, gyro, cfg)
    if q0_xyzw is None:
        # Level from the first 0.5 s of specific force minus the kinematic acceleration (a car already
        # cornering at the start would otherwise start tilted by atan(a_lat / g)).
        first = t <= t[0] + 0.5
        v0, vd0 = np.nan_to_num(v), np.nan_to_num(vd)
        a_kin = np.stack([vd0, gyro[:, 2] * v0, -gyro[:, 1] * v0], axis=1)
        # Initial yaw: the first course at speed, even in a turn (off by the sideslip only); waiting
        # for a straight would leave a large yaw error whose transient winds up the z gyro bias,
        # which in turn corrupts the centripetal compensation above.
        moving = np.flatnonzero(np.hypot(vel[:, 0], vel[:, 1]) > cfg.course_min_speed_mps)
        yaw0 = float(np.arctan2(vel[moving[0], 1], vel[moving[0], 0])) if moving.size else 0.0
        q0 = initial_attitude((f - a_kin)[first].mean(axis=0), yaw0)
    else:
        q0 = np.asarray(q0_xyzw, dtype=np.float64)
    if n == 1:
        return AttitudeEstimate(q0[None, :].copy(), np.zeros((1, 3)))
    dt = np.diff(t)
    # Reference of step k -> k+1 taken at its end sample (the newest measurement the live node has).
    w_mid = step_rates(t, gyro)
    fwd_args = (dt, w_mid, f[1:], v[1:], vd[1:], course[1:], w_c[1:])
    flt = AttitudeFilter(cfg, q0)
    q_f, b_f = _run_pass(flt, *fwd_args)
    if not smooth:
        return AttitudeEstimate(q_f, b_f)
    # Backward in time: the body turns by -omega, so the reversed gyro reads -omega and its bias is -b.
    back = AttitudeFilter(cfg, q_f[-1], -b_f[-1])
    # Reversed time: the velocity reverses too (V -> -V) and so does dV/dt' (= dV/dt), keeping the
    # kinematic acceleration [dV/dt, w_z V, -w_y V] unchanged with the reversed rates.
    q_b, b_b = _run_pass(
        back, dt[::-1], -w_mid[::-1], f[-2::-1], -v[-2::-1], vd[-2::-1], course[-2::-1], w_c[-2::-1]
    )
    q_b, b_b = q_b[::-1], -b_b[::-1]
    # Second forward pass from the converged backward state at the start.
    flt2 = AttitudeFilter(cfg, q_b[0], b_b[0])
    q_f2, b_f2 = _run_pass(flt2, *fwd_args)
    # Midpoint of two close rotations: normalised sum of sign-aligned quaternions (geodesic midpoint).
    sign = np.where(np.sum(q_f2 * q_b, axis=1) < 0.0, -1.0, 1.0)
    q_m = q_f2 + sign[:, None] * q_b
    q_m /= np.linalg.norm(q_m, axis=1)[:, None]
    return AttitudeEstimate(q_m, 0.5 * (b_f2 + b_b))
