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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension_analysis._jit import available as jit_available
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


def segment_sums(x: FloatArray, starts: NDArray[np.intp], weights: FloatArray | None = None) -> FloatArray:
    """Sums of the rows of ``x`` (M, ...) over consecutive segments, each row times ``weights`` (M,)
    if given: (S, ...), segment i = rows ``starts[i]`` to ``starts[i+1] - 1`` (the last to M - 1).

    ``starts`` must be strictly increasing and start at 0. The result is
    ``np.add.reduceat(weights[:, None] * x, starts, axis=0)``, computed as the product of the sparse
    (S, M) segment matrix (the weights as its entries) with ``x`` flattened to (M, k): scipy's
    compiled CSR product reads ``x`` once, row after row, where ``reduceat`` along axis 0 of a 2-D
    array costs ~10x more (strided reduction, plus the weighted copy); the offline fusion sums every
    per-IMU-sample quantity over its blocks and GPS intervals this way.
    """
    m = x.shape[0]
    indptr = np.append(np.asarray(starts, dtype=np.int64), m)
    data = np.ones(m) if weights is None else np.asarray(weights, dtype=np.float64)
    from scipy.sparse import csr_array  # imported here: keeps the live node's start-up light
    mat = csr_array((data, np.arange(m, dtype=np.int64), indptr), shape=(indptr.size - 1, m))
    out = mat @ np.asarray(x, dtype=np.float64).reshape(m, -1)
    return np.asarray(out).reshape((indptr.size - 1,) + x.shape[1:])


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


def _prefix_product(q: FloatArray, chunk: int = 8192) -> FloatArray:
    """Inclusive running product ``P_k = q_0 (x) q_1 (x) ... (x) q_k`` of unit quaternions (M, 4) xyzw.

    Hillis-Steele scan: after the pass with shift ``s`` every entry holds the product of the last
    ``2 s`` factors ending at it; each pass is one vectorised composition, so the scan costs
    ``ceil(log2 M)`` array operations. It runs on chunks of ``chunk`` samples (each chunk's scan
    stays in the CPU cache; a one-hour session at 200 Hz is 23 MB per array, and a whole-array scan
    is memory-bound, ~3x slower per sample than on two laps), each chunk then prefixed with the
    product of everything before it (one composition per chunk). Rounding differs from the
    sequential product only by re-association (a few ulp per pass); the result is renormalised.
    """
    out = q.copy()
    m = out.shape[0]
    for s0 in range(0, m, chunk):
        blk = out[s0 : s0 + chunk]
        shift = 1
        while shift < blk.shape[0]:
            blk[shift:] = quaternion_multiply(blk[:-shift], blk[shift:])
            shift *= 2
        if s0:
            blk[:] = quaternion_multiply(out[s0 - 1][None, :], blk)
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
    from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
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
    from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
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
    from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
    return np.asarray(Rotation.from_euler("ZYX", np.atleast_2d(ypr)).as_quat())


def rotation_matrices(q_xyzw: ArrayLike) -> FloatArray:
    """Rotation matrices (N, 3, 3) body -> ENU from quaternions (N, 4) xyzw."""
    from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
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
        offline_block_s: length of the correction blocks of the vectorised offline filter
            (:func:`estimate_attitude` with ``method="blocks"``), s; the gains above times this must
            stay << 1 (0.3 1/s x 0.1 s = 0.03). 0.1 s rather than 0.05 s: on the accuracy bench
            (bench_fusion_accuracy) position and speed unchanged, heading 0.067 -> 0.068 deg on two
            simulated laps, sample bag unchanged; the block loop costs half (~0.04 s of 0.5 s).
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
    offline_block_s: float = 0.1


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


def _turn(x: float, y: float, z: float, w: float, dx: float, dy: float, dz: float, dw: float) -> Quat:
    """q (x) dq (Hamilton product, scalar last), renormalised: the attitude update of the scalar loops
    of :func:`_complementary_steps` and :func:`_run_pass` (plain floats, as those loops)."""
    nx = w * dx + x * dw + y * dz - z * dy
    ny = w * dy - x * dz + y * dw + z * dx
    nz = w * dz + x * dy - y * dx + z * dw
    nw = w * dw - x * dx - y * dy - z * dz
    inv = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
    return nx * inv, ny * inv, nz * inv, nw * inv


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
    sin, cos, sqrt, atan2, turn = math.sin, math.cos, math.sqrt, math.atan2, _turn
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
        x, y, z, w = turn(x, y, z, w, dx, dy, dz, dw)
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


# ----------------------------------------------------------------------------- offline block filter
#
# The per-sample loop above costs ~40 us per IMU sample in Python, three passes per estimate. The
# offline door instead runs the same complementary filter in error-state form on blocks of
# ``offline_block_s`` (default 100 ms, 10 Hz):
#
#   q_k = E_k (x) Q_k,   Q_k = exact gyro-only attitude from the raw rates (prefix scan, vectorised),
#
# E the slowly varying drift of the gyro-only solution, expressed as a rotation of the gyro frame G
# (the frame Q maps the body into). Per step, q (x) exp((w - b + c) dt) = E Q_{k+1} exp((c - b) dt)
# up to the commutator 1/2 (w dt) x ((c - b) dt), i.e. E_{k+1} = E_k (x) exp(R(Q_{k+1}) (c - b) dt):
# the correction and the bias act on E after a rotation into G by the (known) gyro attitude. The
# correction c is linear in the few G-frame vectors the references give (measured up m_G = R(Q) m,
# course weights), so over a block with E and b held their sums are block aggregates computed once,
# vectorised, and the Python loop runs per block (~2 us of float arithmetic each) instead of per
# sample. The commutator term amounts to a rate error of w x (c - b) dt / 2 (1e-5 rad/s at 1.5 rad/s
# of yaw rate and 0.01 rad/s of correction), which the bias integrator absorbs; the block
# discretisation (gain x block = 0.03) differs from the per-sample one by well under the filter's
# own error (see test_fusion_attitude). Between block edges E is interpolated (normalised linear
# interpolation of two rotations ~1e-3 rad apart, exact to ~1e-10 rad).
#
# The gravity reference depends on the bias through the centripetal compensation (lat = (w_z - b_z) V,
# m_z = f_z + (w_y - b_y) V): linear in b, so that part is exact (MGb below); only the gating weights
# and the reference in the slow bias integrator use the bias of the previous pass (``b_prev``).

_J_BIAS = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # m(b) = m(0) + V J b


COMPILED_MIN_BLOCKS = 20_000
"""Blocks (per pass) from which :func:`_block_pass` runs compiled
(:func:`suspension_analysis.fusion.kernels.attitude_block_loop`): ~2.6 us of Python floats a block
against ~0.1 us compiled, and importing numba and loading the kernel costs ~0.25 s per process, so a
short session (a few laps: ~4000 blocks) keeps the Python loop (as does any session where numba is not
installed)."""

_G_COLS = np.r_[0:21, 46:64]  # aggregate columns weighted by the gravity weight (the rest are fixed)


@dataclass(frozen=True)
class _BlockReferences:
    """Per-step references of the block filter that do not depend on the bias (computed once)."""

    dt: FloatArray  # (N-1,) step lengths, s
    w_mid: FloatArray  # (N-1, 3) effective step rates, rad/s
    m0: FloatArray  # (N-1, 3) gravity reference with b = 0 (body), m/s^2
    v0: FloatArray  # (N-1,) speed, 0 where unknown, m/s
    known: NDArray[np.bool_]  # (N-1,) speed and its rate known
    feat_g: FloatArray  # (N-1, 39) per-step terms of the gravity-weighted aggregate columns
    fixed: FloatArray  # (B, 25) block sums of the columns 21:46 (bias rotation, course terms)
    starts: NDArray[np.intp]  # (B,) first step of each block


def _block_references(
    c: AttitudeConfig,
    dt: FloatArray,
    w_mid: FloatArray,
    f: FloatArray,
    v: FloatArray,
    vd: FloatArray,
    course: FloatArray,
    w_c: FloatArray,
    rq: FloatArray,
    starts: NDArray[np.intp],
) -> _BlockReferences:
    """References of the steps k -> k+1 (arrays of length N-1, each step's reference at its end
    sample, as in the per-sample filter); ``rq`` (N-1, 3, 3) is R(Q) at the end samples.

    Aggregate columns (block sums, see :func:`_block_pass`): MG0 = sum dt w/|m| R m0 (0:3),
    MGb = sum dt w/|m| V R J (3:12), B_g0 = sum dt w/|m| [m0]x R^T (12:21), S_R = sum dt R (21:30),
    V = sum dt w_c exp(-i course) R e_x (30:36, real then imaginary), W_c = sum dt w_c (36),
    B_c = sum dt w_c R^T (37:46), K_y, K_z = sum dt w/|m| V [e_y]x R^T, [e_z]x R^T (46:55, 55:64).
    """
    known = np.isfinite(v) & np.isfinite(vd)
    v0 = np.where(known, v, 0.0)
    vd0 = np.where(known, vd, 0.0)
    m0 = np.where(
        known[:, None],
        np.stack([f[:, 0] - vd0, f[:, 1] - w_mid[:, 2] * v0, f[:, 2] + w_mid[:, 1] * v0], 1),
        f,
    )
    n = dt.size
    rqt = np.swapaxes(rq, 1, 2)
    vv = v0[:, None]
    feat = np.empty((n, 39))
    feat[:, 0:3] = np.einsum("nij,nj->ni", rq, m0)
    # V R J: J's columns are (0, -e_z, e_y), so R J = [0, -R[:, 2], R[:, 1]] (no product needed).
    rj = np.zeros((n, 3, 3))
    rj[:, :, 1] = -rq[:, :, 2]
    rj[:, :, 2] = rq[:, :, 1]
    feat[:, 3:12] = (vv[:, :, None] * rj).reshape(n, 9)
    # [m0]x R^T: its column j is m0 x (row j of R), written out per component (a batched 3x3 matmul
    # costs ~250 ns per sample, ten times these vector operations).
    mx, my, mz = m0[:, 0], m0[:, 1], m0[:, 2]
    for j in range(3):
        rx, ry, rz = rq[:, j, 0], rq[:, j, 1], rq[:, j, 2]
        feat[:, 12 + j] = my * rz - mz * ry
        feat[:, 15 + j] = mz * rx - mx * rz
        feat[:, 18 + j] = mx * ry - my * rx
    # Bias dependence of the bias integrator's reference: [m(b)]x = [m0]x + b_z [e_y]x - b_y [e_z]x;
    # [e_y]x M = rows (M_2, 0, -M_0), [e_z]x M = rows (-M_1, M_0, 0) of M = R^T.
    ky = np.zeros((n, 3, 3))
    ky[:, 0] = rqt[:, 2]
    ky[:, 2] = -rqt[:, 0]
    feat[:, 21:30] = (vv[:, :, None] * ky).reshape(n, 9)
    kz = np.zeros((n, 3, 3))
    kz[:, 0] = -rqt[:, 1]
    kz[:, 1] = rqt[:, 0]
    feat[:, 30:39] = (vv[:, :, None] * kz).reshape(n, 9)
    # Block sums of the bias- and gain-independent columns, weighted by dt or dt w_c.
    wc = dt * w_c
    fixed = np.empty((starts.size, 25))
    fixed[:, 0:9] = segment_sums(rq, starts, dt).reshape(-1, 9)
    fixed[:, 9:12] = segment_sums(rq[:, :, 0], starts, wc * np.cos(course))
    fixed[:, 12:15] = segment_sums(rq[:, :, 0], starts, -wc * np.sin(course))  # dt w_c exp(-i course)
    fixed[:, 15] = segment_sums(wc, starts)
    fixed[:, 16:25] = np.swapaxes(segment_sums(rq, starts, wc), 1, 2).reshape(-1, 9)
    return _BlockReferences(dt, w_mid, m0, v0, known, feat, fixed, starts)


def _block_aggregates(c: AttitudeConfig, ref: _BlockReferences, b_prev: FloatArray) -> FloatArray:
    """Block sums (B, 64) for a pass, the gravity weights gated with the previous pass's bias
    ``b_prev`` (N-1, 3) (the weights are coarse ramps; the reference itself is exact in b)."""
    # |m(b)| with m(b) = m0 + V J b = m0 + V (0, b_z, -b_y), per component.
    m_y = ref.m0[:, 1] + ref.v0 * b_prev[:, 2]
    m_z = ref.m0[:, 2] - ref.v0 * b_prev[:, 1]
    mn = np.sqrt(ref.m0[:, 0] ** 2 + m_y * m_y + m_z * m_z)
    lat = (ref.w_mid[:, 2] - b_prev[:, 2]) * ref.v0
    w_mag = 1.0 - np.abs(mn - c.gravity_mps2) / c.gravity_gate_mps2
    w_lat = 1.0 - np.abs(lat) / c.lateral_gate_mps2
    w_known = np.where((w_mag > 0.0) & (w_lat > 0.0), w_mag * w_lat, 0.0)
    # Speed unknown: trust gravity only when quiet (as the per-sample filter).
    w_quiet = 1.0 - np.abs(mn - c.gravity_mps2) / c.quiet_gate_mps2
    w_quiet = np.where(
        (w_quiet < 0.0) | (np.sum(np.abs(ref.w_mid), axis=1) > c.quiet_rate_radps), 0.0, w_quiet
    )
    w_g = np.where(ref.known, w_known, w_quiet)
    wn = ref.dt * np.where((w_g > 0.0) & (mn > 0.0), w_g / np.where(mn > 0.0, mn, 1.0), 0.0)  # dt w / |m|
    agg = np.empty((ref.starts.size, 64))
    agg[:, _G_COLS] = segment_sums(ref.feat_g, ref.starts, wn)
    agg[:, 21:46] = ref.fixed
    return agg


def _block_pass(
    c: AttitudeConfig,
    e0: FloatArray,
    b0: FloatArray,
    agg: FloatArray,
    forward: bool,
    compiled: bool | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Run the error-state filter over the blocks (forward, or backward from the last block).

    Returns E (B+1, 4) xyzw and b (B+1, 3) at the block edges (edge 0 = first sample). Backward in
    time the body turns by -omega and the bias enters with the opposite sign (``sigma``), the
    corrections keep theirs (they pull towards the references either way).
    ``compiled``: :func:`block_loop` compiled (:func:`suspension_analysis.fusion.kernels.attitude_block_loop`),
    else interpreted on Python floats; None: compiled from :data:`COMPILED_MIN_BLOCKS` blocks.
    """
    sigma = 1.0 if forward else -1.0
    # The gains and the direction sign folded into the aggregate columns once (vectorised), so that
    # the loop multiplies each column by the state only: kp_g into MG0/MGb (0:12), -sigma into S_R
    # (21:30), kp_y into W_c (36), sigma ki_g into B_g0/K_y/K_z (12:21, 46:64), sigma ki_y into B_c.
    scale = np.ones(64)
    scale[0:12] = c.gravity_gain_radps
    scale[12:21] = scale[46:64] = sigma * c.gravity_bias_gain
    scale[21:30] = -sigma
    scale[36] = c.yaw_gain_radps
    scale[37:46] = sigma * c.yaw_bias_gain
    # W_c also says whether the block has a course reference at all (> 0): fold kp_y in only if > 0.
    ky_rest = 1.0
    if not c.yaw_gain_radps > 0.0:
        scale[36], ky_rest = 1.0, c.yaw_gain_radps
    lim = c.max_gyro_bias_radps
    rows_all = agg * scale if forward else agg[::-1] * scale
    if compiled is None:
        compiled = agg.shape[0] >= COMPILED_MIN_BLOCKS and jit_available()
    nb = rows_all.shape[0]
    if compiled:
        from suspension_analysis.fusion.kernels import attitude_block_loop

        e_arr, b_arr = np.empty((nb + 1, 4)), np.empty((nb + 1, 3))
        attitude_block_loop(np.ascontiguousarray(rows_all), np.asarray(e0, np.float64), np.asarray(b0, np.float64),
                            float(ky_rest), float(lim), e_arr, b_arr)
    else:  # the same function interpreted, on lists of Python floats (~10x cheaper to index than arrays)
        e_list, b_list = [[0.0] * 4 for _ in range(nb + 1)], [[0.0] * 3 for _ in range(nb + 1)]
        block_loop(rows_all.tolist(), [float(a) for a in e0], [float(a) for a in b0], float(ky_rest), float(lim),
                   e_list, b_list)
        e_arr, b_arr = np.array(e_list), np.array(b_list)
    if not forward:
        e_arr, b_arr = e_arr[::-1].copy(), b_arr[::-1].copy()
    return e_arr, b_arr


def block_loop(
    rows: Sequence[Sequence[float]] | FloatArray,
    e0: Sequence[float] | FloatArray,
    b0: Sequence[float] | FloatArray,
    ky_rest: float,
    lim: float,
    e_out: list[list[float]] | FloatArray,
    b_out: list[list[float]] | FloatArray,
) -> None:
    """The loop of :func:`_block_pass` over B blocks, interpreted or compiled
    (:func:`suspension_analysis.fusion.kernels.attitude_block_loop` is this function through numba).

    ``rows`` (B, 64): the block aggregates with the gains and direction folded in, in the order of the
    pass (lists of floats interpreted, a float64 array compiled); ``e0`` (4,) xyzw and ``b0`` (3,) at
    the first edge; ``ky_rest``, ``lim`` as in :func:`_block_pass`. Writes E (B+1, 4) into ``e_out`` and
    b (B+1, 3) into ``b_out`` at the edges in pass order. Only scalar arithmetic and the ``math``
    module, so that numba compiles it unchanged.
    """
    x, y, z, w = e0[0], e0[1], e0[2], e0[3]
    bx, by, bz = b0[0], b0[1], b0[2]
    eo, bo = e_out[0], b_out[0]
    eo[0], eo[1], eo[2], eo[3] = x, y, z, w
    bo[0], bo[1], bo[2] = bx, by, bz
    for k in range(len(rows)):
        a = rows[k]
        # Predicted up in G = third row of R(E).
        ux = 2.0 * (x * z - y * w)
        uy = 2.0 * (y * z + x * w)
        uz = 1.0 - 2.0 * (x * x + y * y)
        wc_sum = a[36]  # kp_y W_c
        if wc_sum > 0.0:
            r0x, r0y, r0z = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)
            r1x, r1y, r1z = 2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)
            ar = r0x * a[30] + r0y * a[31] + r0z * a[32]
            ai = r0x * a[33] + r0y * a[34] + r0z * a[35]
            cr = r1x * a[30] + r1y * a[31] + r1z * a[32]
            ci = r1x * a[33] + r1y * a[34] + r1z * a[35]
            s = -math.atan2(ai + cr, ar - ci)  # yaw error: weighted circular mean of course - yaw
        else:
            s = 0.0
        # Bias integrator (body): sum dt e_g = (B_g0 + b_z K_y - b_y K_z) u, sum dt e_y = s B_c u
        # (both already times sigma ki).
        dbx = (a[12] + bz * a[46] - by * a[55]) * ux + (a[13] + bz * a[47] - by * a[56]) * uy
        dbx += (a[14] + bz * a[48] - by * a[57]) * uz + s * (a[37] * ux + a[38] * uy + a[39] * uz)
        dby = (a[15] + bz * a[49] - by * a[58]) * ux + (a[16] + bz * a[50] - by * a[59]) * uy
        dby += (a[17] + bz * a[51] - by * a[60]) * uz + s * (a[40] * ux + a[41] * uy + a[42] * uz)
        dbz = (a[18] + bz * a[52] - by * a[61]) * ux + (a[19] + bz * a[53] - by * a[62]) * uy
        dbz += (a[20] + bz * a[54] - by * a[63]) * uz + s * (a[43] * ux + a[44] * uy + a[45] * uz)
        bx -= dbx
        by -= dby
        bz -= dbz
        bx = lim if bx > lim else (-lim if bx < -lim else bx)
        by = lim if by > lim else (-lim if by < -lim else by)
        bz = lim if bz > lim else (-lim if bz < -lim else bz)
        # Measured up (G, time-integrated, times kp_g) with the compensation for the current bias.
        mx = a[0] + a[3] * bx + a[4] * by + a[5] * bz
        my = a[1] + a[6] * bx + a[7] * by + a[8] * bz
        mz = a[2] + a[9] * bx + a[10] * by + a[11] * bz
        ys = ky_rest * wc_sum * s
        rx = (my * uz - mz * uy) + ys * ux + (a[21] * bx + a[22] * by + a[23] * bz)
        ry = (mz * ux - mx * uz) + ys * uy + (a[24] * bx + a[25] * by + a[26] * bz)
        rz = (mx * uy - my * ux) + ys * uz + (a[27] * bx + a[28] * by + a[29] * bz)
        a2 = rx * rx + ry * ry + rz * rz
        if a2 < 1e-6:
            # exp(r) by its series: the next terms (|r|^4/3840, |r|^6/46080) are below 3e-16.
            sk = 0.5 - a2 / 48.0
            dw = 1.0 - a2 / 8.0 + a2 * a2 / 384.0
        else:
            angle = math.sqrt(a2)
            sk = math.sin(0.5 * angle) / angle
            dw = math.cos(0.5 * angle)
        dx, dy, dz = rx * sk, ry * sk, rz * sk
        # q (x) dq (Hamilton product, scalar last), renormalised: _turn written out (numba has no
        # tuple-returning Python helper to call here without compiling it too).
        nx = w * dx + x * dw + y * dz - z * dy
        ny = w * dy - x * dz + y * dw + z * dx
        nz = w * dz + x * dy - y * dx + z * dw
        nw = w * dw - x * dx - y * dy - z * dz
        inv = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
        x, y, z, w = nx * inv, ny * inv, nz * inv, nw * inv
        eo, bo = e_out[k + 1], b_out[k + 1]
        eo[0], eo[1], eo[2], eo[3] = x, y, z, w
        bo[0], bo[1], bo[2] = bx, by, bz


def _edge_weights(edges: NDArray[np.intp], t: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
    """Block of every sample (N,) (index of its left edge) and its time fraction (N, 1) in the block."""
    j = np.clip(np.searchsorted(edges, np.arange(t.size), side="right") - 1, 0, edges.size - 2)
    t0, t1 = t[edges[j]], t[edges[j + 1]]
    return j, ((t - t0) / (t1 - t0))[:, None]


def _interp_bias(w: tuple[NDArray[np.intp], FloatArray], b: FloatArray) -> FloatArray:
    """b (N, 3) at every sample from its values at the block edges (B+1, 3), linear in time."""
    j, a = w
    return (1.0 - a) * b[j] + a * b[j + 1]


def _interp_edges(
    w: tuple[NDArray[np.intp], FloatArray], e: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """E (N, 4) and b (N, 3) at every sample from their values at the block edges (B+1, ...):
    normalised linear interpolation in time (``w`` from :func:`_edge_weights`)."""
    j, a = w
    e1 = e[j + 1] * np.where(np.sum(e[j] * e[j + 1], axis=1) < 0.0, -1.0, 1.0)[:, None]
    eq = (1.0 - a) * e[j] + a * e1
    eq /= np.linalg.norm(eq, axis=1)[:, None]
    return eq, _interp_bias(w, b)


def _estimate_blocks(
    cfg: AttitudeConfig,
    t: FloatArray,
    gyro: FloatArray,
    f: FloatArray,
    v: FloatArray,
    vd: FloatArray,
    course: FloatArray,
    w_c: FloatArray,
    q0: FloatArray,
    smooth: bool,
) -> AttitudeEstimate:
    """The block filter (see the comment above): forward, or forward-backward-forward and averaged."""
    if not (math.isfinite(cfg.offline_block_s) and cfg.offline_block_s > 0.0):
        raise FusionError(f"AttitudeConfig.offline_block_s must be finite and > 0, got {cfg.offline_block_s}")
    n = t.size
    q_gyro = integrate_gyro(t, gyro, q0)
    w_mid = step_rates(t, gyro)
    dt = np.diff(t)
    rq = rotation_matrices(q_gyro[1:])
    # Block edges (sample indices): every offline_block_s, at least one step per block.
    marks = t[0] + cfg.offline_block_s * np.arange(1, int((t[-1] - t[0]) / cfg.offline_block_s) + 1)
    edges = np.unique(np.concatenate([[0], np.searchsorted(t, marks), [n - 1]]))
    edges = edges[(edges >= 0) & (edges <= n - 1)]
    starts = edges[:-1].astype(np.intp)  # first step (index into the step arrays) of each block
    ref = _block_references(cfg, dt, w_mid, f[1:], v[1:], vd[1:], course[1:], w_c[1:], rq, starts)

    def run(
        b_prev: FloatArray, e0: FloatArray, b0: FloatArray, forward: bool
    ) -> tuple[FloatArray, FloatArray]:
        return _block_pass(cfg, e0, b0, _block_aggregates(cfg, ref, b_prev[1:]), forward)

    ident = np.array([0.0, 0.0, 0.0, 1.0])
    wts = _edge_weights(edges, t)
    e_f, b_f = run(np.zeros((n, 3)), ident, np.zeros(3), True)
    if not smooth:
        e_s, b_s = _interp_edges(wts, e_f, b_f)
        return AttitudeEstimate(quaternion_multiply(e_s, q_gyro), b_s)
    b_fs = _interp_bias(wts, b_f)
    e_b, b_b = run(b_fs, e_f[-1], b_f[-1], False)
    b_bs = _interp_bias(wts, b_b)
    e_f2, b_f2 = run(b_bs, e_b[0], b_b[0], True)
    # Midpoint of the two converged passes (as the per-sample door): q_f2 + q_b = (E_f2 + E_b) Q.
    sign = np.where(np.sum(e_f2 * e_b, axis=1) < 0.0, -1.0, 1.0)
    e_m = e_f2 + sign[:, None] * e_b
    e_m /= np.linalg.norm(e_m, axis=1)[:, None]
    e_s, b_s = _interp_edges(wts, e_m, 0.5 * (b_f2 + b_b))
    q = quaternion_multiply(e_s, q_gyro)
    q /= np.linalg.norm(q, axis=1)[:, None]
    return AttitudeEstimate(q, b_s)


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
    method: str = "blocks",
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
            no start-up transient); ``False`` gives the causal forward filter.
        method: ``"blocks"`` (default) the vectorised error-state filter with the corrections per
            ``config.offline_block_s`` block (fast, see the comment above :func:`_block_aggregates`);
            ``"steps"`` the per-sample filter, exactly what the live node's :class:`AttitudeFilter`
            computes (about 40 us per sample and pass).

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
    if method == "blocks":
        return _estimate_blocks(cfg, t, gyro, f, v, vd, course, w_c, q0, smooth)
    if method != "steps":
        raise FusionError(f"estimate_attitude: method must be 'blocks' or 'steps', got {method!r}")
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
