"""Offline door of the fusion: a whole session of IMU and GPS arrays in, the fused state out.

:func:`fuse_session` runs, on arrays:

1. input cleaning: NaN, duplicate and out-of-order stamps dropped and counted, GPS without fix ignored;
2. the datum (configured or first valid fix) and WGS84 -> ENU (:mod:`geodesy`);
3. the attitude (:func:`attitude.estimate_attitude`, forward-backward complementary filter) with the
   GPS velocity (or the differentiated GPS track) as speed and course reference;
4. ENU acceleration with gravity removed, the navigation Kalman filter at the GPS rate and the RTS
   smoother (:func:`kalman.filter_session`, the model of :mod:`nav_model`);
5. optionally (``refine_passes``) the attitude again with the smoothed velocity as reference (more
   precise course and speed rate), and the filter/smoother again. The passes before the last only
   feed the next one's reference: their attitude runs on coarse blocks (``first_pass_block_s``) and
   their filter skips the IMU-rate covariances.

``smooth=False`` gives the causal estimate instead: the live node's filter
(:class:`online.FusionFilter`) fed the cleaned messages one at a time in stamp order
(:func:`online.replay_causal`), so the offline causal path and the node are one set of equations.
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
from suspension_analysis.fusion.kalman import Measurements, SessionTrack, filter_session
from suspension_analysis.fusion.nav_model import (
    DIM_X,
    FilterConfig,
    clean_covariances,
    initial_covariance,
    position_default_cov,
    reported_position_cov,
    velocity_default_cov,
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
            comma2k19) and under 1 mm of position, for ~40 % of the fusion's time.
        first_pass_block_s: block length of the offline attitude filter in the passes before the last
            one (smoothed, ``refine_passes > 0``), s. Those passes only produce the reference velocity
            of the next: the Kalman filter estimates their tilt and heading error and the last pass
            uses :attr:`AttitudeConfig.offline_block_s`; with 0.5 s blocks instead of 0.05 s the
            accuracy table (bench_fusion_accuracy) is unchanged to 1e-4 and their cost ~10x lower.
        reference_window_s: length of the Savitzky-Golay window differentiating the GPS track and
            speed, s. A receiver too slow for five samples in it (below ~4.5 Hz at 1 s) gets no
            smoothing: the derivative of the monotone cubic (PCHIP) through its samples instead.
        max_reference_gap_s: GPS gap above which no reference velocity is interpolated, s, at least
            (see :attr:`reference_gap_periods`).
        reference_gap_periods: the gap rule relative to the receiver's rate: no reference is
            interpolated across a gap longer than ``max(max_reference_gap_s, reference_gap_periods x
            median GPS period)``; 2.5 periods bridge a single missed message of a 1 Hz receiver.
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
    reference_gap_periods: float = 2.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.gps_latency_s) and self.gps_latency_s >= 0.0):
            raise FusionError(f"gps_latency_s must be finite and >= 0, got {self.gps_latency_s}")
        if len(self.gps_lever_arm_m) != 3 or not np.all(np.isfinite(self.gps_lever_arm_m)):
            raise FusionError(f"gps_lever_arm_m must be 3 finite numbers, got {self.gps_lever_arm_m}")
        if self.refine_passes < 0:
            raise FusionError("refine_passes must be >= 0")
        if not (np.isfinite(self.first_pass_block_s) and self.first_pass_block_s > 0.0):
            raise FusionError(f"first_pass_block_s must be finite and > 0, got {self.first_pass_block_s}")
        if not (np.isfinite(self.max_reference_gap_s) and self.max_reference_gap_s > 0.0):
            raise FusionError(f"max_reference_gap_s must be finite and > 0, got {self.max_reference_gap_s}")
        if not (np.isfinite(self.reference_gap_periods) and self.reference_gap_periods >= 0.0):
            raise FusionError(f"reference_gap_periods must be finite and >= 0, got {self.reference_gap_periods}")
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
    """Fused state of a session at the (cleaned) IMU stamps. N = number of kept IMU samples (smoothed),
    or of those after the live filter's start, the first fix (causal, ``smoothed`` False).

    Attributes:
        t_s: IMU stamps (N,), s (same clock as the input; subtract ``t_s[0]`` for the report's t_s).
        position_enu_m: position of the body origin (CoG), ENU relative to ``datum`` (N, 3), m.
        velocity_enu_mps: velocity, ENU (N, 3), m/s.
        quaternion_xyzw: attitude body -> ENU (N, 4), scalar last.
        roll_rad, pitch_rad, yaw_rad: intrinsic Z-Y'-X'' angles (N,), rad; yaw 0 = east, CCW.
        accel_body_mps2: acceleration with gravity removed (and accelerometer bias), body (N, 3), m/s^2.
        accel_enu_mps2: the same in ENU (N, 3), m/s^2.
        position_cov_m2, velocity_cov_m2ps2: covariances (N, 3, 3) of position and velocity; the
            position's holds the receiver error's unobservable session mean
            (:func:`nav_model.reported_position_cov`).
        accel_bias_mps2: estimated accelerometer bias, body (N, 3), m/s^2.
        gyro_bias_radps: estimated gyro bias, body (N, 3), rad/s.
        datum: ENU origin used.
        gravity_mps2: gravity magnitude used.
        gps_t_s: measurement times of the kept GPS fixes (M,), s (stamp minus latency).
        gps_enu_m: the kept raw GPS fixes in ENU (M, 3), m (antenna position).
        gps_accepted: whether the filter used each kept fix (M,) (innovation gate; causal: the fix
            that started the filter counts as used).
        counts: what the input cleaning dropped.
        smoothed: True when the RTS smoother was applied, False for the causal (live filter) estimate.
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
    from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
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


def _window_samples(dt: float, window_s: float) -> int:
    """Odd number of samples of period ``dt`` s in a ``window_s`` s Savitzky-Golay window."""
    return int(round(window_s / dt)) | 1


def _savgol_derivative(t: FloatArray, y: FloatArray, window_s: float, max_gap: float) -> FloatArray:
    """d y / d t (M, ...) at the samples of a near-uniformly sampled series, per segment: Savitzky-Golay
    (quadratic, at least 5 samples) where the window holds 5 samples or more; on a series too sparse
    for that (a 1-2 Hz receiver: 5 samples would span 2.5-5 s, and the fit smooths a 1 s braking
    onset into a speed-rate error of several m/s^2, a pitch reference off by degrees) the derivative
    of the monotone cubic through the samples (PCHIP: no overshoot between them). NaN on segments of
    fewer than 2 samples, or of fewer than 5 when dense."""
    out = np.full(y.shape, np.nan)
    from scipy.interpolate import PchipInterpolator  # imported here: keeps the live node's start-up light
    from scipy.signal import savgol_filter

    for seg in _segments(t, max_gap):
        ts = t[seg]
        if ts.size < 2:
            continue
        dt = float(np.median(np.diff(ts)))
        win = _window_samples(dt, window_s)
        if win < 5:
            out[seg] = PchipInterpolator(ts, y[seg], axis=0).derivative()(ts)
            continue
        if ts.size < 5:
            continue
        win = max(5, min(win, ts.size if ts.size % 2 else ts.size - 1))
        out[seg] = savgol_filter(y[seg], win, 2, deriv=1, delta=dt, axis=0, mode="interp")
    return out


def _rate_at(
    t_new: FloatArray, t: FloatArray, y: FloatArray, window_s: float, max_gap: float
) -> FloatArray:
    """d y / d t (N,) of a series y (M,) at the stamps ``t_new`` (N,); NaN across gaps longer than
    ``max_gap`` and outside the series. Dense segments: the Savitzky-Golay derivative at the samples
    (:func:`_savgol_derivative`) interpolated linearly; sparse ones (fewer than 5 samples per
    window): the PCHIP derivative evaluated at ``t_new`` itself, which follows the speed change
    within each period instead of a line between derivatives a second apart."""
    out = _interp_with_gaps(t_new, t, _savgol_derivative(t, y, window_s, max_gap), max_gap)
    from scipy.interpolate import PchipInterpolator  # imported here: keeps the live node's start-up light

    for seg in _segments(t, max_gap):
        ts = t[seg]
        if ts.size < 2 or _window_samples(float(np.median(np.diff(ts))), window_s) >= 5:
            continue
        inside = (t_new >= ts[0]) & (t_new <= ts[-1])
        out[inside] = PchipInterpolator(ts, y[seg]).derivative()(t_new[inside])
    return out


def _reference_gap(t: FloatArray, cfg: FusionConfig) -> float:
    """Longest GPS gap (s) a reference is interpolated across: ``max(max_reference_gap_s,
    reference_gap_periods x median period of t)``."""
    period = float(np.median(np.diff(t))) if t.size >= 2 else 0.0
    return max(cfg.max_reference_gap_s, cfg.reference_gap_periods * period)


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
class _Imu:
    """The kept IMU samples: stamps (N,) s, body rates (N, 3) rad/s, specific force (N, 3) m/s^2."""

    t: FloatArray
    gyro: FloatArray
    f: FloatArray


@dataclass(frozen=True)
class _Gps:
    """The kept GPS messages in ENU: fixes (measurement times (M,) s, antenna positions (M, 3) m, raw
    covariances (M, 3, 3)) and receiver velocities (times (K,) s, (K, 3) m/s, covariances (K, 3, 3));
    the kept fixes as given (stamps (M,) s, WGS84 lat/lon/alt (M, 3), status (M,)) and the kept
    velocities' stamps (K,) s, for the live filter (:func:`_causal`)."""

    datum: Datum
    t_pos: FloatArray
    pos: FloatArray
    cov_pos: FloatArray
    t_vel: FloatArray
    vel: FloatArray
    cov_vel: FloatArray
    stamp_pos: FloatArray
    lla: FloatArray
    status: FloatArray
    stamp_vel: FloatArray


def _clean_imu(imu_t_s: ArrayLike, gyro_radps: ArrayLike, specific_force_mps2: ArrayLike, counts: InputCounts) -> _Imu:
    """The IMU stream without non-finite, duplicate and out-of-order samples (counted in ``counts``)."""
    t_raw = np.asarray(imu_t_s, dtype=np.float64)
    if t_raw.ndim != 1:
        raise FusionError(f"imu_t_s must be 1-D, got shape {t_raw.shape}")
    n_raw = t_raw.size
    gyro_raw = _vec("gyro_radps", gyro_radps, n_raw, 3)
    f_raw = _vec("specific_force_mps2", specific_force_mps2, n_raw, 3)
    finite = np.isfinite(t_raw) & np.all(np.isfinite(gyro_raw), axis=1) & np.all(np.isfinite(f_raw), axis=1)
    keep, counts.imu_nonfinite, counts.imu_out_of_order = monotonic_mask(t_raw, finite)
    counts.imu_received = n_raw
    if np.count_nonzero(keep) < 2:
        raise FusionError(f"need at least 2 valid IMU samples, got {np.count_nonzero(keep)}")
    return _Imu(t_raw[keep], gyro_raw[keep], f_raw[keep])


def _clean_gps(
    gps_t_s: ArrayLike,
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike,
    gps_cov_m2: ArrayLike | None,
    gps_status: ArrayLike | None,
    gps_vel_t_s: ArrayLike | None,
    gps_vel_enu_mps: ArrayLike | None,
    gps_vel_cov_m2ps2: ArrayLike | None,
    cfg: FusionConfig,
    counts: InputCounts,
) -> _Gps:
    """The GPS streams without fixes lacking a solution, non-finite, duplicate and out-of-order
    messages (counted in ``counts``), at their measurement times (stamp minus latency), in ENU of the
    datum (configured, or the first kept fix)."""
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
        stamp_v = tv_raw[vkeep]
    else:
        stamp_v = np.zeros(0)
    return _Gps(
        datum,
        tg_raw[gkeep] - cfg.gps_latency_s,
        geodetic_to_enu(lat[gkeep], lon[gkeep], alt[gkeep], datum),
        cov_raw[gkeep],
        tv,
        v_gps,
        cov_v,
        tg_raw[gkeep],
        np.stack([lat[gkeep], lon[gkeep], alt[gkeep]], axis=1),
        status[gkeep],
        stamp_v,
    )


def _gps_reference(imu: _Imu, gps: _Gps, cfg: FusionConfig) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Reference velocity (N, 3) m/s of the body origin at the IMU stamps, its speed (N,) m/s and speed
    rate (N,) m/s^2 for the attitude: the receiver's velocity if given, else the GPS track
    differentiated (Savitzky-Golay over about 1 s: noise ~sigma_p / 1 s; PCHIP on a sparse track,
    :func:`_savgol_derivative`); NaN across gaps longer than :func:`_reference_gap` (relative to the
    receiver's median period)."""
    if gps.t_vel.size >= 2:
        src_t, src = gps.t_vel, gps.vel
        gap = _reference_gap(src_t, cfg)
    else:
        gap = _reference_gap(gps.t_pos, cfg)
        src_t, src = gps.t_pos, _savgol_derivative(gps.t_pos, gps.pos, cfg.reference_window_s, gap)
    speed_rate = _rate_at(imu.t, src_t, np.linalg.norm(src, axis=1), cfg.reference_window_s, gap)
    v_ref = _antenna_to_cog(_interp_with_gaps(imu.t, src_t, src, gap), imu.gyro, cfg.gps_lever_arm_m)
    return v_ref, np.linalg.norm(v_ref, axis=1), speed_rate


def _initial_state(
    t0: float, t_fix: float, p_fix: FloatArray, v0: FloatArray | None, config: FilterConfig
) -> tuple[FloatArray, FloatArray]:
    """State (15,) and covariance (15, 15) at the first IMU stamp ``t0`` s: the first fix (time
    ``t_fix`` s, body-origin position (3,) m) moved back by the initial velocity ``v0`` (3,) m/s (zero
    when unknown), its uncertainty grown by the velocity's over the time in between."""
    c = config
    vel0 = np.zeros(3) if v0 is None else v0
    x0 = np.zeros(DIM_X)
    x0[0:3] = p_fix - vel0 * (t_fix - t0)
    x0[3:6] = vel0
    sigma_v = c.gps_vel_sigma_mps * 5.0 if v0 is not None else c.initial_velocity_sigma_mps
    pos_var = c.gps_sigma_h_m**2 + (c.initial_velocity_sigma_mps * abs(t_fix - t0)) ** 2
    return x0, initial_covariance(c, pos_var * np.eye(3), sigma_v**2 * np.eye(3))


def _measurements(
    imu: _Imu,
    gps: _Gps,
    rot: FloatArray,
    lever: FloatArray,
    pos_in: BoolArray,
    vel_in: BoolArray,
    cov_pos: FloatArray,
    cov_vel: FloatArray,
) -> Measurements:
    """The filter's measurements (positions, then velocities) of the body origin, from the antenna's:
    ``p = p_ant - R l``, ``v = v_ant - R (omega x l)`` with R and omega at the nearest IMU sample."""
    t = imu.t
    ig = np.clip(np.searchsorted(t, gps.t_pos[pos_in]), 0, t.size - 1)
    z_pos = gps.pos[pos_in] - rot[ig] @ lever
    iv = np.clip(np.searchsorted(t, gps.t_vel[vel_in]), 0, t.size - 1)
    z_vel = gps.vel[vel_in] - np.einsum("nij,nj->ni", rot[iv], np.cross(imu.gyro[iv], lever))
    return Measurements(
        np.concatenate([gps.t_pos[pos_in], gps.t_vel[vel_in]]),
        np.concatenate([np.ones(z_pos.shape[0], dtype=bool), np.zeros(z_vel.shape[0], dtype=bool)]),
        np.concatenate([z_pos, z_vel]),
        np.concatenate([cov_pos, cov_vel]),
    )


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
        smooth: apply the RTS smoother and the forward-backward attitude (default). ``False``: the
            causal estimate, the live node's: :class:`online.FusionFilter` fed the kept messages in
            stamp order (GPS arriving at its stamp, an IMU sample before a GPS message of the same
            stamp; :func:`online.replay_causal`), its state published at each IMU sample. Rows start
            at the first IMU sample after the filter started (the first fix); ``refine_passes`` does
            not apply. About 50-80 us per IMU sample (the per-message Python filter), against a few
            us for the smoothed path.

    Returns:
        :class:`FusionResult` at the kept IMU stamps (causal: from the filter's start on).

    Raises:
        FusionError: wrong shapes, fewer than 2 valid IMU samples or no valid GPS fix.
    """
    cfg = config or FusionConfig()
    counts = InputCounts()
    imu = _clean_imu(imu_t_s, gyro_radps, specific_force_mps2, counts)
    gps = _clean_gps(
        gps_t_s,
        lat_deg,
        lon_deg,
        alt_m,
        gps_cov_m2,
        gps_status,
        gps_vel_t_s,
        gps_vel_enu_mps,
        gps_vel_cov_m2ps2,
        cfg,
        counts,
    )
    if not smooth:
        return _causal(imu, gps, cfg, counts)
    t, gyro, fb = imu.t, imu.gyro, imu.f
    datum = gps.datum
    g = cfg.gravity_mps2 if cfg.gravity_mps2 is not None else normal_gravity(datum.lat_deg, datum.alt_m)
    att_cfg = dataclasses.replace(cfg.attitude, gravity_mps2=g)
    v_ref, speed_ref, speed_rate_ref = _gps_reference(imu, gps, cfg)

    lever = np.asarray(cfg.gps_lever_arm_m, dtype=np.float64)
    inside = (gps.t_pos > t[0]) & (gps.t_pos <= t[-1])
    counts.gps_outside_imu_span = int(np.count_nonzero(~inside))
    if not np.any(inside):
        raise FusionError("no valid GPS fix inside the span of the IMU stamps")
    vin = (gps.t_vel > t[0]) & (gps.t_vel <= t[-1])
    fc = cfg.filter
    cov_pos = clean_covariances(gps.cov_pos[inside], position_default_cov(fc), fc.min_sigma_m)
    cov_vel = clean_covariances(gps.cov_vel[vin], velocity_default_cov(fc), fc.min_vel_sigma_mps)
    n_pos = int(np.count_nonzero(inside))
    first = int(np.argmax(inside))
    x = np.zeros(0)
    track = None
    att = None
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
            smooth=True,
            method="blocks",
        )
        rot = rotation_matrices(att.quaternion_xyzw)
        accel_enu = np.einsum("nij,nj->ni", rot, fb)
        accel_enu[:, 2] -= g
        meas = _measurements(imu, gps, rot, lever, inside, vin, cov_pos, cov_vel)
        if pass_index == 0:
            # First known reference velocity (the IMU may start before the GPS), taken as the initial one.
            known_v = np.flatnonzero(np.all(np.isfinite(v_ref), axis=1) & (t <= t[0] + 2.0))
            v0 = v_ref[known_v[0]] if known_v.size else None
        else:
            v0 = x[0, 3:6]
        x0, p0 = _initial_state(float(t[0]), float(gps.t_pos[first]), meas.z[0], v0, fc)
        track = filter_session(
            t,
            accel_enu,
            rot,
            meas,
            x0,
            p0,
            fc,
            g,
            smooth=True,
            covariances=pass_index == cfg.refine_passes,
            centre_gps_error=True,
        )
        x = track.x
        if pass_index < cfg.refine_passes:
            # Next pass: reference from the smoothed state (course, speed and its rate), GPS-anchored
            # from both sides through an outage.
            v_ref = x[:, 3:6]
            speed_ref = np.linalg.norm(v_ref, axis=1)
            rot_c = rotation_matrices(_tilt_corrected(x[:, 9:12], att.quaternion_xyzw))
            a_true = np.einsum("nij,nj->ni", rot_c, fb - x[:, 6:9])
            a_true[:, 2] -= g
            speed_rate_ref = np.sum(v_ref * a_true, axis=1) / np.maximum(speed_ref, 1e-3)
    assert att is not None and track is not None
    gps_accepted = np.zeros(gps.t_pos.size, dtype=bool)
    gps_accepted[np.flatnonzero(inside)] = track.accepted[:n_pos]
    return _result(imu, gps, att.quaternion_xyzw, att.gyro_bias_radps, track, g, gps_accepted, counts, fc)


def _result(
    imu: _Imu,
    gps: _Gps,
    q_est: FloatArray,
    gyro_bias: FloatArray,
    track: SessionTrack,
    g: float,
    gps_accepted: BoolArray,
    counts: InputCounts,
    config: FilterConfig,
) -> FusionResult:
    """The :class:`FusionResult` of the last pass: attitude ``q_est`` (N, 4) corrected by the filter's
    tilt-error estimate, body and ENU acceleration with gravity and accelerometer bias removed, the
    reported position covariance (:func:`nav_model.reported_position_cov`)."""
    x = track.x
    # R = exp([eps_E, eps_N, 0]x) R_est. The heading part of eps absorbs a little of the accelerometer
    # bias and GPS bias walk (a constant 0.03-0.1 deg offset on the synthetic laps), so the heading
    # stays the attitude filter's, which the course keeps unbiased.
    quat = _tilt_corrected(x[:, 9:12], q_est)
    rot = rotation_matrices(quat)
    roll, pitch, yaw = quaternion_to_euler(quat)
    # Body acceleration with gravity removed: a_b = f - b_acc - R^T g e_up.
    accel_body = imu.f - x[:, 6:9] - g * rot[:, 2, :]
    return FusionResult(
        t_s=imu.t,
        position_enu_m=x[:, 0:3].copy(),
        velocity_enu_mps=x[:, 3:6].copy(),
        quaternion_xyzw=quat,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        accel_body_mps2=accel_body,
        accel_enu_mps2=np.einsum("nij,nj->ni", rot, accel_body),
        position_cov_m2=reported_position_cov(track.position_cov_m2, config),
        velocity_cov_m2ps2=track.velocity_cov_m2ps2,
        accel_bias_mps2=x[:, 6:9].copy(),
        gyro_bias_radps=gyro_bias,
        datum=gps.datum,
        gravity_mps2=g,
        gps_t_s=gps.t_pos,
        gps_enu_m=gps.pos,
        gps_accepted=gps_accepted,
        counts=counts,
        smoothed=True,
    )


def _causal(imu: _Imu, gps: _Gps, cfg: FusionConfig, counts: InputCounts) -> FusionResult:
    """The causal :class:`FusionResult`: the kept messages through the live filter
    (:func:`online.replay_causal`, GPS arriving at its stamp), one row per IMU sample after its start."""
    # imported here: online imports FusionConfig from this module
    from suspension_analysis.fusion.online import replay_causal

    if not np.any((gps.t_pos > imu.t[0]) & (gps.t_pos <= imu.t[-1])):
        counts.gps_outside_imu_span = int(gps.t_pos.size)
        raise FusionError("no valid GPS fix inside the span of the IMU stamps")
    counts.gps_outside_imu_span = int(np.count_nonzero((gps.t_pos <= imu.t[0]) | (gps.t_pos > imu.t[-1])))
    # The datum: the configured one, else the first kept fix, the live filter's rule too.
    track = replay_causal(
        imu.t,
        imu.gyro,
        imu.f,
        gps.stamp_pos,
        gps.lla[:, 0],
        gps.lla[:, 1],
        gps.lla[:, 2],
        gps_cov_m2=gps.cov_pos,
        gps_status=gps.status,
        gps_vel_t_s=gps.stamp_vel if gps.stamp_vel.size else None,
        gps_vel_enu_mps=gps.vel if gps.stamp_vel.size else None,
        gps_vel_cov_m2ps2=gps.cov_vel if gps.stamp_vel.size else None,
        config=cfg,
    )
    if track.t_s.size == 0:
        raise FusionError("the causal filter never started (no fix after the first IMU sample)")
    quat = track.quaternion_xyzw
    rot = rotation_matrices(quat)
    return FusionResult(
        t_s=track.t_s,
        position_enu_m=track.position_enu_m,
        velocity_enu_mps=track.velocity_enu_mps,
        quaternion_xyzw=quat,
        roll_rad=track.roll_rad,
        pitch_rad=track.pitch_rad,
        yaw_rad=track.yaw_rad,
        accel_body_mps2=track.accel_body_mps2,
        accel_enu_mps2=np.einsum("nij,nj->ni", rot, track.accel_body_mps2),
        position_cov_m2=track.position_cov_m2,
        velocity_cov_m2ps2=track.velocity_cov_m2ps2,
        accel_bias_mps2=track.accel_bias_mps2,
        gyro_bias_radps=track.gyro_bias_radps,
        datum=gps.datum,
        gravity_mps2=track.gravity_mps2,
        gps_t_s=gps.t_pos,
        gps_enu_m=gps.pos,
        gps_accepted=track.gps_accepted,
        counts=counts,
        smoothed=False,
    )
