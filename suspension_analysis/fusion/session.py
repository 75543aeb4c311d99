"""Offline door of the fusion: a whole session of IMU and GPS arrays in, the fused state out.

:func:`fuse_session` runs, on arrays:

1. input cleaning: NaN, duplicate and out-of-order stamps dropped and counted, GPS without fix ignored;
2. the datum (configured or first valid fix) and WGS84 -> ENU (:mod:`geodesy`);
3. the attitude (:func:`attitude.estimate_attitude`, forward-backward complementary filter) with the
   GPS velocity (or the differentiated GPS track) as speed and course reference;
4. ENU acceleration with gravity removed, the forward Kalman filter (:class:`kalman.NavigationFilter`)
   and the RTS smoother;
5. optionally (``refine_passes``) the attitude again with the smoothed velocity as reference (more
   precise course and speed rate), and the filter/smoother again. The passes before the last only
   feed the next one's reference: their attitude runs on coarse blocks (``first_pass_block_s``) and
   their filter skips the IMU-rate covariances.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension_analysis.fusion.attitude import (
    AttitudeConfig,
    estimate_attitude,
    quaternion_multiply,
    quaternion_to_euler,
    rotation_matrices,
)
from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.geodesy import Datum, geodetic_to_enu, normal_gravity
from suspension_analysis.fusion.kalman import (
    DIM_X,
    FilterConfig,
    clean_covariances,
    filter_knots,
    interval_models,
    propagate_steps,
    rts_smooth_adjoint,
    smoothed_noise,
    step_model,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class FusionConfig:
    """Everything the fusion needs besides the data.

    Attributes:
        attitude: complementary attitude filter gains and gates (its ``gravity_mps2`` is replaced by
            :attr:`gravity_mps2` when that is given or by the normal gravity at the datum).
        filter: Kalman filter noise model and gates.
        datum: ENU origin; ``None`` = the first valid GPS fix.
        gravity_mps2: gravity magnitude, m/s^2; ``None`` = WGS84 normal gravity at the datum.
        gps_latency_s: the GPS measurement was taken this long before its stamp, s (vehicle file).
        gps_lever_arm_m: GPS antenna position in the body frame relative to the CoG (3,), m.
        refine_passes: extra attitude + filter passes using the smoothed velocity as reference. Off
            by default: on the accuracy bench one pass bought 0.003 deg of heading RMSE (0.069 ->
            0.066 deg on two simulated laps, 0.056 -> 0.054 on the sample bag, 0.917 -> 0.914 on
            comma2k19) and under 1 mm of position, for ~40 % of the fusion's time (issue 8).
        first_pass_block_s: block length of the offline attitude filter in the passes before the last
            one (smoothed, ``refine_passes > 0``), s. Those passes only produce the reference velocity
            of the next: the Kalman filter estimates their tilt and heading error and the last pass
            uses :attr:`AttitudeConfig.offline_block_s`; with 0.5 s blocks instead of 0.05 s the
            accuracy table (bench_fusion_accuracy) is unchanged to 1e-4 and their cost ~10x lower.
        reference_window_s: length of the Savitzky-Golay window differentiating the GPS track, s.
        max_reference_gap_s: GPS gap above which no reference velocity is interpolated, s.
    """

    attitude: AttitudeConfig = field(default_factory=AttitudeConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    datum: Datum | None = None
    gravity_mps2: float | None = None
    gps_latency_s: float = 0.0
    gps_lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    refine_passes: int = 0
    first_pass_block_s: float = 0.5
    reference_window_s: float = 1.0
    max_reference_gap_s: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.gps_latency_s) and self.gps_latency_s >= 0.0):
            raise FusionError(f"gps_latency_s must be finite and >= 0, got {self.gps_latency_s}")
        if len(self.gps_lever_arm_m) != 3 or not np.all(np.isfinite(self.gps_lever_arm_m)):
            raise FusionError(f"gps_lever_arm_m must be 3 finite numbers, got {self.gps_lever_arm_m}")
        if self.refine_passes < 0:
            raise FusionError("refine_passes must be >= 0")
        if not (np.isfinite(self.first_pass_block_s) and self.first_pass_block_s > 0.0):
            raise FusionError(f"first_pass_block_s must be finite and > 0, got {self.first_pass_block_s}")
        if self.gravity_mps2 is not None and not 9.0 < self.gravity_mps2 < 10.5:
            raise FusionError(f"gravity_mps2 must be near 9.8 m/s^2, got {self.gravity_mps2}")


@dataclass
class InputCounts:
    """What the input cleaning dropped (per stream)."""

    imu_received: int = 0
    imu_nonfinite: int = 0
    imu_out_of_order: int = 0
    gps_received: int = 0
    gps_no_fix: int = 0
    gps_nonfinite: int = 0
    gps_out_of_order: int = 0
    gps_outside_imu_span: int = 0
    vel_received: int = 0
    vel_nonfinite: int = 0
    vel_out_of_order: int = 0


@dataclass(frozen=True)
class FusionResult:
    """Fused state of a session at the (cleaned) IMU stamps. N = number of kept IMU samples.

    Attributes:
        t_s: IMU stamps (N,), s (same clock as the input; subtract ``t_s[0]`` for the report's t_s).
        position_enu_m: position of the body origin (CoG), ENU relative to ``datum`` (N, 3), m.
        velocity_enu_mps: velocity, ENU (N, 3), m/s.
        quaternion_xyzw: attitude body -> ENU (N, 4), scalar last.
        roll_rad, pitch_rad, yaw_rad: intrinsic Z-Y'-X'' angles (N,), rad; yaw 0 = east, CCW.
        accel_body_mps2: acceleration with gravity removed (and accelerometer bias), body (N, 3), m/s^2.
        accel_enu_mps2: the same in ENU (N, 3), m/s^2.
        position_cov_m2, velocity_cov_m2ps2: covariances (N, 3, 3) of position and velocity.
        accel_bias_mps2: estimated accelerometer bias, body (N, 3), m/s^2.
        gyro_bias_radps: estimated gyro bias, body (N, 3), rad/s.
        datum: ENU origin used.
        gravity_mps2: gravity magnitude used.
        gps_t_s: measurement times of the kept GPS fixes (M,), s (stamp minus latency).
        gps_enu_m: the kept raw GPS fixes in ENU (M, 3), m (antenna position).
        gps_accepted: whether the filter accepted each kept fix (M,) (innovation gate).
        counts: what the input cleaning dropped.
        smoothed: True when the RTS smoother was applied.
    """

    t_s: FloatArray
    position_enu_m: FloatArray
    velocity_enu_mps: FloatArray
    quaternion_xyzw: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray
    accel_body_mps2: FloatArray
    accel_enu_mps2: FloatArray
    position_cov_m2: FloatArray
    velocity_cov_m2ps2: FloatArray
    accel_bias_mps2: FloatArray
    gyro_bias_radps: FloatArray
    datum: Datum
    gravity_mps2: float
    gps_t_s: FloatArray
    gps_enu_m: FloatArray
    gps_accepted: BoolArray
    counts: InputCounts
    smoothed: bool

    @property
    def speed_mps(self) -> FloatArray:
        """Norm of the fused velocity (N,), m/s."""
        return np.asarray(np.linalg.norm(self.velocity_enu_mps, axis=1))


def tilt_only(eps: FloatArray) -> FloatArray:
    """The tilt part (east, north) of attitude errors (..., 3), heading component zeroed."""
    out = np.array(eps, dtype=np.float64, copy=True)
    out[..., 2] = 0.0
    return out


def _tilt_corrected(eps: FloatArray, q_xyzw: FloatArray) -> FloatArray:
    """Attitudes (N, 4) xyzw ``exp([eps_E, eps_N, 0]x) R(q)``: the estimate ``q`` (N, 4) corrected by
    the tilt part of the filter's attitude errors ``eps`` (N, 3), rad. The rotation-vector
    exponential is scipy's; the composition is :func:`attitude.quaternion_multiply` (scipy's
    ``Rotation.__mul__`` validates and re-normalises, ~10x slower on long arrays)."""
    from scipy.spatial.transform import Rotation  # imported here: node start-up time, issue 8
    dq = Rotation.from_rotvec(tilt_only(eps)).as_quat()
    out = quaternion_multiply(dq, np.asarray(q_xyzw, dtype=np.float64))
    out /= np.linalg.norm(out, axis=1)[:, None]
    return out


def monotonic_mask(t_s: FloatArray, finite: BoolArray) -> tuple[BoolArray, int, int]:
    """Keep-mask (N,) for a stream: finite and strictly later than every earlier finite stamp.

    Returns the mask, the number of non-finite samples and the number of duplicate/out-of-order ones.
    A duplicate or a stamp that goes back in time is dropped (the earlier message wins), whatever its
    position; vectorised with a running maximum.
    """
    idx = np.flatnonzero(finite)
    tf = t_s[idx]
    prev_max = np.empty_like(tf)
    if tf.size:
        prev_max[0] = -np.inf
        prev_max[1:] = np.maximum.accumulate(tf)[:-1]
    ok = tf > prev_max
    keep = np.zeros(t_s.shape, dtype=bool)
    keep[idx[ok]] = True
    return keep, int(t_s.size - idx.size), int(idx.size - np.count_nonzero(ok))


def _vec(name: str, a: ArrayLike | None, n: int, width: int | None) -> FloatArray:
    if a is None:
        raise FusionError(f"{name} is required")
    arr = np.asarray(a, dtype=np.float64)
    expect = (n,) if width is None else (n, width)
    if arr.shape != expect:
        raise FusionError(f"{name} must have shape {expect}, got {arr.shape}")
    return arr


def _segments(t: FloatArray, max_gap: float) -> list[slice]:
    """Contiguous runs of ``t`` without gaps longer than ``max_gap``."""
    breaks = np.flatnonzero(np.diff(t) > max_gap) + 1
    edges = np.concatenate([[0], breaks, [t.size]])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def _savgol_derivative(t: FloatArray, y: FloatArray, window_s: float, max_gap: float) -> FloatArray:
    """d y / d t (M, ...) of a near-uniformly sampled series, Savitzky-Golay (quadratic) per segment;
    NaN on segments too short for the window."""
    out = np.full(y.shape, np.nan)
    for seg in _segments(t, max_gap):
        ts = t[seg]
        if ts.size < 5:
            continue
        dt = float(np.median(np.diff(ts)))
        win = int(round(window_s / dt)) | 1
        win = max(5, min(win, ts.size if ts.size % 2 else ts.size - 1))
        from scipy.signal import savgol_filter  # imported here: node start-up time, issue 8
        out[seg] = savgol_filter(y[seg], win, 2, deriv=1, delta=dt, axis=0, mode="interp")
    return out


def _antenna_to_cog(v_ant: FloatArray, gyro: FloatArray, lever_m: tuple[float, float, float]) -> FloatArray:
    """Reference velocity of the body origin (N, 3) from the GPS antenna's (N, 3) ENU, m/s, before any
    attitude is known: ``v = v_ant - R (omega x l)`` with R the rotation by the course of ``v_ant``
    about up (roll and pitch neglected: the term is |omega| |l|, ~0.1 m/s, so their few degrees
    change it by < 1 mm/s). Without it the course reference of the attitude is the antenna's, off by
    ``omega_z l_x / V`` in every turn. Below 0.5 m/s (course undefined) the velocity is kept."""
    lever = np.asarray(lever_m, dtype=np.float64)
    if not np.any(lever):
        return v_ant
    wl = np.cross(gyro, lever)
    out = v_ant
    # The course of the antenna is itself off by ~|omega x l| / V: evaluated again with the corrected
    # course (a fixed point, each round multiplies the error by |omega x l| / V ~ 0.02); three rounds
    # leave < 1e-6 rad at 0.5 rad/s, 1.5 m, 30 m/s.
    for _ in range(3):
        hs = np.hypot(out[:, 0], out[:, 1])
        moving = hs > 0.5
        cs = np.where(moving, out[:, 0] / np.where(moving, hs, 1.0), 1.0)
        sn = np.where(moving, out[:, 1] / np.where(moving, hs, 1.0), 0.0)
        out = v_ant.copy()
        out[:, 0] -= np.where(moving, cs * wl[:, 0] - sn * wl[:, 1], 0.0)
        out[:, 1] -= np.where(moving, sn * wl[:, 0] + cs * wl[:, 1], 0.0)
        out[:, 2] -= np.where(moving, wl[:, 2], 0.0)
    return out


def _interp_with_gaps(t_new: FloatArray, t: FloatArray, y: FloatArray, max_gap: float) -> FloatArray:
    """Linear interpolation of y (M,) or (M, k) at t_new (N,); NaN where the bracketing samples are
    further apart than ``max_gap`` or outside [t[0], t[-1]] or a bracketing value is NaN."""
    y2 = y.reshape(y.shape[0], -1)
    out = np.full((t_new.size, y2.shape[1]), np.nan)
    if t.size < 2:
        return out.reshape((t_new.size,) + y.shape[1:])
    j = np.clip(np.searchsorted(t, t_new, side="right"), 1, t.size - 1)
    t0, t1 = t[j - 1], t[j]
    ok = (t_new >= t[0]) & (t_new <= t[-1]) & (t1 - t0 <= max_gap)
    w = np.where(ok, (t_new - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)[:, None]
    val = (1.0 - w) * y2[j - 1] + w * y2[j]
    out[ok] = val[ok]
    return out.reshape((t_new.size,) + y.shape[1:])


@dataclass(frozen=True)
class _Measurements:
    """GPS measurements for the offline filter, positions first then velocities (input order)."""

    t: FloatArray  # (M,) measurement times, s
    is_pos: NDArray[np.bool_]  # (M,) position (True) or velocity
    z: FloatArray  # (M, 3) ENU, body origin
    cov: FloatArray  # (M, 3, 3) cleaned covariances


def _knots(t: FloatArray, meas_step: NDArray[np.intp], max_knot_s: float) -> NDArray[np.intp]:
    """Epochs of the offline filter (sample indices): 0, the last sample, every sample carrying a
    measurement, and through gaps longer than ``max_knot_s`` one every ``max_knot_s``."""
    base = np.unique(np.concatenate([[0, t.size - 1], meas_step])).astype(np.intp)
    tb = t[base]
    marks = t[0] + max_knot_s * np.arange(1, int((t[-1] - t[0]) / max_knot_s) + 1)
    j = np.clip(np.searchsorted(tb, marks), 1, tb.size - 1)
    marks = marks[tb[j] - tb[j - 1] > max_knot_s]
    extra = np.clip(np.searchsorted(t, marks), 0, t.size - 1)
    return np.unique(np.concatenate([base, extra])).astype(np.intp)


def _interp_cov(
    t: FloatArray, knots: NDArray[np.intp], left: FloatArray, right: FloatArray, at_knot: FloatArray
) -> FloatArray:
    """Covariances (N, ...) at the samples, linear in time from ``left`` (K-1, ...) at the start of
    each interval to ``right`` at its end; ``at_knot`` (K, ...) at the knot samples themselves."""
    seg = np.repeat(np.arange(knots.size - 1), np.diff(knots))
    ts, te = t[knots[:-1]][seg], t[knots[1:]][seg]
    a = ((t[1:] - ts) / (te - ts)).reshape((-1,) + (1,) * (left.ndim - 1))
    out = np.empty((t.size,) + left.shape[1:])
    # left + a (right - left): the difference per interval first (K-1 rows), then two gathers, one
    # product and an in-place sum over the N samples (half the temporaries of (1 - a) L + a R).
    np.take(left, seg, axis=0, out=out[1:])
    out[1:] += a * (right - left)[seg]
    out[knots] = at_knot
    return out


def _run_filter(
    t: FloatArray,
    accel_enu: FloatArray,
    rot: FloatArray,
    meas: _Measurements,
    v0: FloatArray | None,
    p_first: tuple[float, FloatArray],
    config: FilterConfig,
    smooth: bool,
    gravity: float,
    covariances: bool = True,
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Kalman filter (and RTS smoother) over the session at the GPS rate, the trajectory at the IMU
    rate (see :mod:`kalman`, offline section). Returns states (N, 12), position and velocity
    covariances (N, 3, 3) each (empty (0, 3, 3) when not ``covariances``: a pass that only feeds the
    next pass's reference), and per measurement whether it was accepted (input order)."""
    c = config
    t_fix, p_fix = p_first
    vel0 = np.zeros(3) if v0 is None else v0
    x0 = np.zeros(DIM_X)
    x0[0:3] = p_fix - vel0 * (t_fix - t[0])
    x0[3:6] = vel0
    p0 = np.zeros((DIM_X, DIM_X))
    p0[0:3, 0:3] = (c.gps_sigma_h_m**2 + (c.initial_velocity_sigma_mps * abs(t_fix - t[0])) ** 2) * np.eye(3)
    p0[3:6, 3:6] = (
        (c.gps_vel_sigma_mps * 5.0) ** 2 if v0 is not None else c.initial_velocity_sigma_mps**2
    ) * np.eye(3)
    p0[6:9, 6:9] = c.initial_bias_sigma_mps2**2 * np.eye(3)
    p0[9:12, 9:12] = np.diag(
        [c.initial_tilt_sigma_rad**2, c.initial_tilt_sigma_rad**2, c.initial_heading_sigma_rad**2]
    )
    # Each measurement belongs to the first IMU step at or after its time (as the per-step filter).
    step_of = np.searchsorted(t, meas.t, side="left").astype(np.intp)
    knots = _knots(t, step_of, c.offline_max_knot_s)
    meas_knot = np.searchsorted(knots, step_of).astype(np.intp)
    order = np.argsort(meas_knot, kind="stable")
    model = step_model(t, accel_enu, rot, gravity)
    phi, bu, q = interval_models(model, knots, c)
    run = filter_knots(
        x0,
        p0,
        phi,
        bu,
        q,
        t[knots],
        meas_knot[order],
        meas.is_pos[order],
        meas.t[order],
        meas.z[order],
        meas.cov[order],
        c,
    )
    accepted = np.zeros(meas.t.size, dtype=bool)
    accepted[order] = run.accepted
    if smooth:
        phi_full = np.concatenate([np.eye(DIM_X)[None], phi], axis=0)
        # with the RTS adjoint at each knot: lambda_e = P_{e|s}^-1 (x^s_e - x_{e|s})
        xs_k, ps_k, lam = rts_smooth_adjoint(run.x_post, run.p_post, run.x_prior, run.p_prior, phi_full)
        x = propagate_steps(model, knots, xs_k[:-1], smoothed_noise(model, knots, lam, c))
        x[knots] = xs_k
        p_left, p_right, p_knot = ps_k[:-1], ps_k[1:], ps_k
    else:
        x = propagate_steps(model, knots, run.x_post[:-1])
        x[knots] = run.x_post
        p_left, p_right, p_knot = run.p_post[:-1], run.p_prior[1:], run.p_post
    if not covariances:
        return x, np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), accepted
    pos_cov = _interp_cov(t, knots, p_left[:, 0:3, 0:3], p_right[:, 0:3, 0:3], p_knot[:, 0:3, 0:3])
    vel_cov = _interp_cov(t, knots, p_left[:, 3:6, 3:6], p_right[:, 3:6, 3:6], p_knot[:, 3:6, 3:6])
    return x, pos_cov, vel_cov, accepted


def fuse_session(
    imu_t_s: ArrayLike,
    gyro_radps: ArrayLike,
    specific_force_mps2: ArrayLike,
    gps_t_s: ArrayLike,
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike,
    *,
    gps_cov_m2: ArrayLike | None = None,
    gps_status: ArrayLike | None = None,
    gps_vel_t_s: ArrayLike | None = None,
    gps_vel_enu_mps: ArrayLike | None = None,
    gps_vel_cov_m2ps2: ArrayLike | None = None,
    config: FusionConfig | None = None,
    smooth: bool = True,
) -> FusionResult:
    """Fuse a whole session (offline door).

    Args:
        imu_t_s: IMU stamps (N,), s.
        gyro_radps: body rates (N, 3), rad/s, body frame (x fwd, y left, z up).
        specific_force_mps2: accelerometer specific force (N, 3), m/s^2, body frame (+9.81 on z level).
        gps_t_s: GPS fix stamps (M,), s, same clock as the IMU.
        lat_deg, lon_deg, alt_m: WGS84 fixes (M,), deg, deg, m (ellipsoidal).
        gps_cov_m2: ENU position covariance per fix (M, 3, 3), m^2; NaN entries or ``None`` use the
            configured default sigmas (NavSatFix covariance type UNKNOWN).
        gps_status: NavSatFix ``status.status`` per fix (M,); fixes with status < 0 are ignored.
        gps_vel_t_s, gps_vel_enu_mps, gps_vel_cov_m2ps2: optional GPS velocity stamps (K,), ENU
            velocity (K, 3) m/s and covariance (K, 3, 3) (m/s)^2.
        config: :class:`FusionConfig`.
        smooth: apply the RTS smoother and the forward-backward attitude (default); ``False`` gives
            the causal estimate the live node computes.

    Returns:
        :class:`FusionResult` at the kept IMU stamps.

    Raises:
        FusionError: wrong shapes, fewer than 2 valid IMU samples or no valid GPS fix.
    """
    cfg = config or FusionConfig()
    counts = InputCounts()
    t_raw = np.asarray(imu_t_s, dtype=np.float64)
    if t_raw.ndim != 1:
        raise FusionError(f"imu_t_s must be 1-D, got shape {t_raw.shape}")
    n_raw = t_raw.size
    gyro_raw = _vec("gyro_radps", gyro_radps, n_raw, 3)
    f_raw = _vec("specific_force_mps2", specific_force_mps2, n_raw, 3)
    finite = np.isfinite(t_raw) & np.all(np.isfinite(gyro_raw), axis=1) & np.all(np.isfinite(f_raw), axis=1)
    keep, counts.imu_nonfinite, counts.imu_out_of_order = monotonic_mask(t_raw, finite)
    counts.imu_received = n_raw
    t = t_raw[keep]
    gyro = gyro_raw[keep]
    fb = f_raw[keep]
    if t.size < 2:
        raise FusionError(f"need at least 2 valid IMU samples, got {t.size}")

    tg_raw = np.asarray(gps_t_s, dtype=np.float64)
    if tg_raw.ndim != 1:
        raise FusionError(f"gps_t_s must be 1-D, got shape {tg_raw.shape}")
    m_raw = tg_raw.size
    lat = _vec("lat_deg", lat_deg, m_raw, None)
    lon = _vec("lon_deg", lon_deg, m_raw, None)
    alt = _vec("alt_m", alt_m, m_raw, None)
    cov_raw = (
        np.full((m_raw, 3, 3), np.nan)
        if gps_cov_m2 is None
        else np.asarray(gps_cov_m2, dtype=np.float64).reshape(m_raw, 3, 3)
    )
    status = np.zeros(m_raw) if gps_status is None else _vec("gps_status", gps_status, m_raw, None)
    counts.gps_received = m_raw
    fix = status >= 0
    counts.gps_no_fix = int(np.count_nonzero(~fix))
    in_range = (np.abs(lat) <= 90.0) & (np.abs(lon) <= 360.0)
    gfinite = np.isfinite(tg_raw) & np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt) & in_range
    gkeep, nonfinite, counts.gps_out_of_order = monotonic_mask(tg_raw, gfinite & fix)
    counts.gps_nonfinite = nonfinite - counts.gps_no_fix + int(np.count_nonzero(~fix & ~gfinite))
    if not np.any(gkeep):
        raise FusionError("no valid GPS fix (all NaN, without fix or out of order)")
    datum = cfg.datum or Datum(float(lat[gkeep][0]), float(lon[gkeep][0]), float(alt[gkeep][0]))
    g = cfg.gravity_mps2 if cfg.gravity_mps2 is not None else normal_gravity(datum.lat_deg, datum.alt_m)
    att_cfg = dataclasses.replace(cfg.attitude, gravity_mps2=g)
    tm_gps = tg_raw[gkeep] - cfg.gps_latency_s
    p_gps = geodetic_to_enu(lat[gkeep], lon[gkeep], alt[gkeep], datum)
    cov_gps = cov_raw[gkeep]

    tv: FloatArray = np.zeros(0)
    v_gps: FloatArray = np.zeros((0, 3))
    cov_v: FloatArray = np.zeros((0, 3, 3))
    if gps_vel_t_s is not None and gps_vel_enu_mps is not None:
        tv_raw = np.asarray(gps_vel_t_s, dtype=np.float64)
        if tv_raw.ndim != 1:
            raise FusionError(f"gps_vel_t_s must be 1-D, got shape {tv_raw.shape}")
        vv = _vec("gps_vel_enu_mps", gps_vel_enu_mps, tv_raw.size, 3)
        cv = (
            np.full((tv_raw.size, 3, 3), np.nan)
            if gps_vel_cov_m2ps2 is None
            else np.asarray(gps_vel_cov_m2ps2, dtype=np.float64).reshape(tv_raw.size, 3, 3)
        )
        vkeep, counts.vel_nonfinite, counts.vel_out_of_order = monotonic_mask(
            tv_raw, np.isfinite(tv_raw) & np.all(np.isfinite(vv), axis=1)
        )
        counts.vel_received = tv_raw.size
        tv, v_gps, cov_v = tv_raw[vkeep] - cfg.gps_latency_s, vv[vkeep], cv[vkeep]

    # Reference velocity for the attitude: the receiver's velocity if given, else the GPS track
    # differentiated by a Savitzky-Golay filter (about 1 s window: noise ~sigma_p / 1 s).
    gap = cfg.max_reference_gap_s
    if tv.size >= 2:
        v_ref_src_t, v_ref_src = tv, v_gps
    else:
        v_ref_src_t, v_ref_src = tm_gps, _savgol_derivative(tm_gps, p_gps, cfg.reference_window_s, gap)
    speed_src = np.linalg.norm(v_ref_src, axis=1)
    speed_rate_src = _savgol_derivative(v_ref_src_t, speed_src, cfg.reference_window_s, gap)
    v_ref = _antenna_to_cog(_interp_with_gaps(t, v_ref_src_t, v_ref_src, gap), gyro, cfg.gps_lever_arm_m)
    speed_ref = np.linalg.norm(v_ref, axis=1)
    speed_rate_ref = _interp_with_gaps(t, v_ref_src_t, speed_rate_src, gap)

    lever = np.asarray(cfg.gps_lever_arm_m, dtype=np.float64)
    inside = (tm_gps > t[0]) & (tm_gps <= t[-1])
    counts.gps_outside_imu_span = int(np.count_nonzero(~inside))
    if not np.any(inside):
        raise FusionError("no valid GPS fix inside the span of the IMU stamps")
    vin = (tv > t[0]) & (tv <= t[-1])

    fc = cfg.filter
    cov_pos_clean = clean_covariances(
        cov_gps[inside],
        np.diag([fc.gps_sigma_h_m**2, fc.gps_sigma_h_m**2, fc.gps_sigma_v_m**2]),
        fc.min_sigma_m,
    )
    cov_vel_clean = clean_covariances(cov_v[vin], fc.gps_vel_sigma_mps**2 * np.eye(3), fc.min_vel_sigma_mps)
    x = pos_cov = vel_cov = np.zeros(0)
    att = None
    accepted_in = np.zeros(0, dtype=bool)
    att_first = dataclasses.replace(att_cfg, offline_block_s=max(cfg.first_pass_block_s, att_cfg.offline_block_s))
    for pass_index in range(cfg.refine_passes + 1):
        att = estimate_attitude(
            t,
            gyro,
            fb,
            speed_mps=speed_ref,
            speed_rate_mps2=speed_rate_ref,
            velocity_enu_mps=v_ref,
            config=att_cfg if pass_index == cfg.refine_passes else att_first,
            smooth=smooth,
            # Smoothed: the vectorised block filter. Causal: the per-sample filter, exactly the
            # attitude the live node runs (its coasting through outages is what this door shows).
            method="blocks" if smooth else "steps",
        )
        rot = rotation_matrices(att.quaternion_xyzw)
        accel_enu = np.einsum("nij,nj->ni", rot, fb)
        accel_enu[:, 2] -= g
        # Antenna -> body origin: p = p_ant - R l, v = v_ant - R (omega x l); R at the nearest sample.
        ig = np.clip(np.searchsorted(t, tm_gps[inside]), 0, t.size - 1)
        z_pos = p_gps[inside] - rot[ig] @ lever
        iv = np.clip(np.searchsorted(t, tv[vin]), 0, t.size - 1)
        z_vel = v_gps[vin] - np.einsum("nij,nj->ni", rot[iv], np.cross(gyro[iv], lever))
        meas = _Measurements(
            np.concatenate([tm_gps[inside], tv[vin]]),
            np.concatenate([np.ones(z_pos.shape[0], dtype=bool), np.zeros(z_vel.shape[0], dtype=bool)]),
            np.concatenate([z_pos, z_vel]),
            np.concatenate([cov_pos_clean, cov_vel_clean]),
        )
        if pass_index == 0:
            # First known reference velocity (the IMU may start before the GPS), taken as the initial one.
            known_v = np.flatnonzero(np.all(np.isfinite(v_ref), axis=1) & (t <= t[0] + 2.0))
            v0 = v_ref[known_v[0]] if known_v.size else None
        else:
            v0 = x[0, 3:6]
        first = int(np.argmax(inside))
        x, pos_cov, vel_cov, acc = _run_filter(
            t,
            accel_enu,
            rot,
            meas,
            v0,
            (float(tm_gps[first]), z_pos[0]),
            cfg.filter,
            smooth,
            g,
            covariances=pass_index == cfg.refine_passes,
        )
        accepted_in = acc[: int(np.count_nonzero(inside))]
        if pass_index < cfg.refine_passes:
            # Next pass: reference from the filtered/smoothed state (course, speed and its rate). The
            # smoothed state is GPS-anchored from both sides through an outage; the forward one only
            # coasts on the IMU there (circular for the attitude), so it is not used inside outages.
            valid = np.isfinite(speed_ref) if not smooth else np.ones(t.size, dtype=bool)
            v_ref = np.where(valid[:, None], x[:, 3:6], np.nan)
            speed_ref = np.linalg.norm(v_ref, axis=1)
            rot_c = rotation_matrices(_tilt_corrected(x[:, 9:12], att.quaternion_xyzw))
            a_true = np.einsum("nij,nj->ni", rot_c, fb - x[:, 6:9])
            a_true[:, 2] -= g
            speed_rate_ref = np.sum(v_ref * a_true, axis=1) / np.maximum(speed_ref, 1e-3)
    assert att is not None
    # Attitude corrected by the filter's estimate of its tilt error: R = exp([eps_E, eps_N, 0]x) R_est.
    # The heading part of eps absorbs a little of the accelerometer bias and GPS bias walk (a
    # constant 0.03-0.1 deg offset on the synthetic laps), so the heading stays the attitude
    # filter's, which the course keeps unbiased.
    quat = _tilt_corrected(x[:, 9:12], att.quaternion_xyzw)
    rot = rotation_matrices(quat)
    roll, pitch, yaw = quaternion_to_euler(quat)
    # Body acceleration with gravity removed: a_b = f - b_acc - R^T g e_up.
    accel_body = fb - x[:, 6:9] - g * rot[:, 2, :]
    accel_enu_out = np.einsum("nij,nj->ni", rot, accel_body)
    gps_accepted = np.zeros(tm_gps.size, dtype=bool)
    gps_accepted[np.flatnonzero(inside)] = np.asarray(accepted_in, dtype=bool)
    return FusionResult(
        t_s=t,
        position_enu_m=x[:, 0:3].copy(),
        velocity_enu_mps=x[:, 3:6].copy(),
        quaternion_xyzw=quat,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        accel_body_mps2=accel_body,
        accel_enu_mps2=accel_enu_out,
        position_cov_m2=pos_cov,
        velocity_cov_m2ps2=vel_cov,
        accel_bias_mps2=x[:, 6:9].copy(),
        gyro_bias_radps=att.gyro_bias_radps,
        datum=datum,
        gravity_mps2=g,
        gps_t_s=tm_gps,
        gps_enu_m=p_gps,
        gps_accepted=gps_accepted,
        counts=counts,
        smoothed=smooth,
    )
