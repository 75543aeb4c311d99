"""Live door of the fusion: a stateful filter fed one message at a time (what the node calls).

:class:`FusionFilter` combines the complementary attitude filter (:class:`attitude.AttitudeFilter`)
and the navigation Kalman filter (:class:`kalman.NavigationFilter`). Every ``add_*`` call validates
its message: NaN/inf values, a stamp equal to or older than the previous one of the same stream,
or a fix without a solution are dropped and counted, never raised, so a bad message can neither
crash the node nor corrupt the state.

The attitude references come from the filter itself: speed from the fused velocity, speed rate from
its low-passed derivative, course from the receiver velocity when fresh, else the fused velocity.

:func:`replay_causal` feeds whole arrays through the same class in stamp order: the offline causal
estimate, identical to what the node computes for the same messages.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from suspension_analysis.fusion.attitude import AttitudeConfig, AttitudeFilter, initial_attitude
from suspension_analysis.fusion.geodesy import Datum, geodetic_to_enu, normal_gravity
from suspension_analysis.fusion.kalman import Measurement, NavigationFilter, process_noise
from suspension_analysis.fusion.session import FusionConfig, tilt_only

FloatArray = NDArray[np.float64]


@dataclass
class StreamCounts:
    """Per-stream message counters."""

    received: int = 0
    used: int = 0
    nonfinite: int = 0
    out_of_order: int = 0
    no_fix: int = 0


@dataclass(frozen=True)
class FusionState:
    """Fused state at IMU stamp ``t_s`` (s): ENU position (3,) m, velocity (3,) m/s, attitude (4,)
    xyzw body -> ENU, roll/pitch/yaw rad, body acceleration without gravity (3,) m/s^2, body rate (3,)
    rad/s (bias removed), position/velocity covariances (3, 3) and the attitude-error covariance
    (3, 3) rad^2 (world-frame rotation about east, north, up)."""

    t_s: float
    position_enu_m: FloatArray
    velocity_enu_mps: FloatArray
    quaternion_xyzw: FloatArray
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    accel_body_mps2: FloatArray
    angular_velocity_radps: FloatArray
    position_cov_m2: FloatArray
    velocity_cov_m2ps2: FloatArray
    attitude_cov_rad2: FloatArray


@dataclass(frozen=True)
class FusionDiagnostics:
    """Health of the live fusion (for /diagnostics).

    Attributes:
        initialised: the navigation filter has started (first valid fix seen).
        gps_status: ``status.status`` of the last fix message (-1 no fix, 0 fix, 1 SBAS, 2 GBAS);
            -2 when none was received.
        gps_outage_s: time since the last accepted fix, s (``inf`` before the first).
        position_sigma_m, velocity_sigma_mps: sqrt of the trace of the horizontal covariance blocks.
        fixes_accepted, fixes_rejected, velocities_rejected, late_dropped: filter counters.
        imu, fix, vel: per-stream message counters.
        healthy: initialised, finite state and no outage longer than ``max_outage_s``.
        clock_resets: restarts after the IMU clock jumped back.
    """

    initialised: bool
    gps_status: int
    gps_outage_s: float
    position_sigma_m: float
    velocity_sigma_mps: float
    fixes_accepted: int
    fixes_rejected: int
    velocities_rejected: int
    late_dropped: int
    imu: StreamCounts
    fix: StreamCounts
    vel: StreamCounts
    healthy: bool
    clock_resets: int = 0


@dataclass
class _Last:
    t_imu: float = -math.inf
    t_fix: float = -math.inf
    t_vel: float = -math.inf
    gyro: FloatArray = field(default_factory=lambda: np.zeros(3))
    accel_enu: FloatArray = field(default_factory=lambda: np.zeros(3))
    vel_enu: FloatArray | None = None
    t_vel_meas: float = -math.inf
    speed: float = math.nan
    speed_rate: float = 0.0
    t_accepted_fix: float = -math.inf
    gps_status: int = -2


class FusionFilter:
    """Per-message IMU/GPS fusion; call :meth:`add_imu`, :meth:`add_gps_fix`, :meth:`add_gps_velocity`.

    Args:
        config: :class:`~suspension_analysis.fusion.session.FusionConfig` (datum, latency, lever arm,
            attitude gains, filter noise).
        max_outage_s: GPS outage beyond which :attr:`FusionDiagnostics.healthy` is False, s.
        speed_rate_tau_s: time constant of the low-pass on the speed derivative, s.
        startup_s, startup_gain_factor: after the first known speed the attitude is re-levelled and
            its proportional gains multiplied by the factor for this long, s.
        clock_jump_s: an IMU stamp this much older than the newest one means the clock jumped back
            (a looped replay, a logger restart): the estimate restarts (counted in ``clock_resets``),
            instead of refusing every later message as out of order, s.
        feedback_attitude: feed the navigation filter's attitude-error estimate back into the
            attitude filter after every step (error-state reset); this removes the start-up heading
            transient (the gyro bias is not known yet) through the turns.
    """

    def __init__(
        self,
        config: FusionConfig | None = None,
        *,
        max_outage_s: float = 5.0,
        speed_rate_tau_s: float = 0.3,
        startup_s: float = 5.0,
        startup_gain_factor: float = 4.0,
        clock_jump_s: float = 1.0,
        feedback_attitude: bool = True,
    ) -> None:
        self.config = config or FusionConfig()
        self.startup_s = startup_s
        self.startup_gain_factor = startup_gain_factor
        self.max_outage_s = max_outage_s
        self.speed_rate_tau_s = speed_rate_tau_s
        self.clock_jump_s = clock_jump_s
        self.feedback_attitude = feedback_attitude
        self.clock_resets = 0
        self.imu_counts = StreamCounts()
        self.fix_counts = StreamCounts()
        self.vel_counts = StreamCounts()
        self._lever = np.asarray(self.config.gps_lever_arm_m, dtype=np.float64)
        # Until the attitude has converged the acceleration input is off by g times the tilt error:
        # a 10x larger acceleration noise keeps the gate from rejecting good fixes meanwhile.
        self._startup_filter_cfg = dataclasses.replace(
            self.config.filter, accel_noise_mps2_rthz=10.0 * self.config.filter.accel_noise_mps2_rthz
        )
        self._reset_state()

    def _reset_state(self) -> None:
        """Forget the estimate (start-up, or the clock jumped back); the counters are kept."""
        self._levelled = False
        self.relevel_s = 0.5
        self._level_sum = np.zeros(3)
        self._level_n = 0
        self._level_t0: float | None = None
        self._startup_until: float | None = None
        self._t_nav_start = math.inf
        self._gps_speed_rate = 0.0
        self._gps_rate_valid = False
        self.datum: Datum | None = self.config.datum
        self.gravity_mps2 = self._gravity()
        self._att_cfg = dataclasses.replace(self.config.attitude, gravity_mps2=self.gravity_mps2)
        self.attitude: AttitudeFilter | None = None
        self.nav = NavigationFilter(self.config.filter)
        self._yaw_set = False
        self._last = _Last()
        self._state: FusionState | None = None
        self._fix_handles: list[Measurement] = []

    def _gravity(self) -> float:
        if self.config.gravity_mps2 is not None:
            return self.config.gravity_mps2
        if self.datum is not None:
            return normal_gravity(self.datum.lat_deg, self.datum.alt_m)
        return self.config.attitude.gravity_mps2

    # ------------------------------------------------------------------ IMU
    def add_imu(
        self, t_s: float, gyro_radps: ArrayLike, specific_force_mps2: ArrayLike
    ) -> FusionState | None:
        """One IMU sample: stamp s, body rate (3,) rad/s, specific force (3,) m/s^2 (body frame).

        Returns the new fused state once the filter is initialised (first valid fix), else ``None``;
        also ``None`` when the message is dropped (bad values or stamp).
        """
        c = self.imu_counts
        c.received += 1
        w = np.asarray(gyro_radps, dtype=np.float64).reshape(-1)
        f = np.asarray(specific_force_mps2, dtype=np.float64).reshape(-1)
        if (
            w.size != 3
            or f.size != 3
            or not (math.isfinite(t_s) and np.all(np.isfinite(w)) and np.all(np.isfinite(f)))
        ):
            c.nonfinite += 1
            return None
        last = self._last
        if t_s < last.t_imu - self.clock_jump_s:
            self.clock_resets += 1
            self._reset_state()
            last = self._last
        if not t_s > last.t_imu:
            c.out_of_order += 1
            return None
        c.used += 1
        if self.attitude is None:
            self.attitude = AttitudeFilter(self._att_cfg, initial_attitude(f))
            last.t_imu, last.gyro = float(t_s), w
            rot = Rotation.from_quat(self.attitude.quaternion).as_matrix()
            last.accel_enu = rot @ f - np.array([0.0, 0.0, self.gravity_mps2])
            return None
        att = self.attitude
        dt = float(t_s) - last.t_imu
        # Effective step rate with the coning term (as attitude.step_rates).
        wr = 0.5 * (w + last.gyro) + dt / 12.0 * np.cross(last.gyro, w)
        speed, speed_rate, rate_known, course, w_c = self._references(w, float(t_s))
        if not self._levelled and rate_known:
            # Average the compensated specific force over relevel_s (road vibration) before levelling.
            self._level_sum += f - np.array([speed_rate, w[2] * speed, -w[1] * speed])
            self._level_n += 1
            if self._level_t0 is None:
                self._level_t0 = float(t_s)
            if float(t_s) - self._level_t0 >= self.relevel_s:
                self._relevel(self._level_sum / self._level_n, float(t_s))
        if self._startup_until is not None and t_s > self._startup_until:
            att.config, self._startup_until = self._att_cfg, None
        att.step(
            dt,
            float(wr[0]),
            float(wr[1]),
            float(wr[2]),
            float(f[0]),
            float(f[1]),
            float(f[2]),
            speed,
            speed_rate,
            course,
            w_c,
        )
        rot = Rotation.from_quat(att.quaternion).as_matrix()
        a_enu = rot @ f
        a_enu[2] -= self.gravity_mps2
        if self.nav.initialised:
            q = None
            if self._startup_until is not None or not self._levelled:
                q = process_noise(dt, self._startup_filter_cfg)
            self.nav.predict(
                float(t_s), 0.5 * (a_enu + last.accel_enu), rot, q=q, gravity_mps2=self.gravity_mps2
            )
            self._update_speed(float(t_s), dt)
            if self._fix_handles:
                self._resolve_fixes()
            if self.feedback_attitude:
                self._inject_attitude_error()
        last.t_imu, last.gyro, last.accel_enu = float(t_s), w, a_enu
        if not self.nav.initialised:
            return None
        self._state = self._make_state(float(t_s), rot, f, w)
        return self._state

    def _references(self, w: FloatArray, t: float) -> tuple[float, float, bool, float, float]:
        """Speed (m/s), speed rate (m/s^2), whether the rate is known, course (rad) and course weight
        for the attitude step. The receiver velocity is preferred while fresh (it does not depend on
        the attitude), else the fused velocity."""
        last = self._last
        cfg = self._att_cfg
        v: FloatArray | None = None
        rate_known = False
        speed_rate = 0.0
        if self.nav.initialised and t - self._t_nav_start > 1.0:
            # Fused velocity: current (IMU-propagated) where the receiver's is a latency old.
            v = self.nav.x[3:6]
            speed_rate, rate_known = last.speed_rate, True
        elif last.vel_enu is not None and t - last.t_vel_meas < 0.5:
            v = last.vel_enu
            if self._gps_rate_valid:
                speed_rate, rate_known = self._gps_speed_rate, True
        elif self.nav.initialised:
            v = self.nav.x[3:6]
        if v is None:
            return 0.0, 0.0, False, 0.0, 0.0
        speed = float(np.linalg.norm(v))
        vh = math.hypot(float(v[0]), float(v[1]))
        if vh <= cfg.course_min_speed_mps:
            return speed, speed_rate, rate_known, 0.0, 0.0
        course = math.atan2(float(v[1]), float(v[0]))
        if not self._yaw_set and self.attitude is not None:
            self._set_yaw(course)
        w_c = max(0.0, 1.0 - abs(float(w[2])) / cfg.course_max_yaw_rate_radps)
        return speed, speed_rate, rate_known, course, w_c

    def _relevel(self, g_b: FloatArray, t: float) -> None:
        """Once speed and speed rate are known: tilt from the mean specific force minus the kinematic
        acceleration ``[dV/dt, w_z V, -w_y V]`` (``g_b``; the levelling from the raw specific force at
        the first sample is wrong by the whole acceleration), then boosted gains and a looser
        navigation filter for ``startup_s`` while the attitude converges."""
        assert self.attitude is not None
        yaw = float(Rotation.from_quat(self.attitude.quaternion).as_euler("ZYX")[0])
        q = initial_attitude(g_b, yaw)
        self.attitude.q = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        k = self.startup_gain_factor
        self.attitude.config = dataclasses.replace(
            self._att_cfg,
            gravity_gain_radps=k * self._att_cfg.gravity_gain_radps,
            yaw_gain_radps=k * self._att_cfg.yaw_gain_radps,
        )
        self._startup_until = t + self.startup_s
        self._levelled = True

    def _set_yaw(self, yaw: float) -> None:
        """First usable course: turn the levelled initial attitude to it (about world up)."""
        assert self.attitude is not None
        r = Rotation.from_quat(self.attitude.quaternion)
        ypr = r.as_euler("ZYX")
        q = Rotation.from_euler("ZYX", [yaw, ypr[1], ypr[2]]).as_quat()
        self.attitude.q = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        self._yaw_set = True

    def _inject_attitude_error(self) -> None:
        """Closed loop (error-state reset): the filter's attitude-error estimate ``eps`` corrects the
        attitude filter, ``q <- exp([eps]x) q``, and is zeroed in the filter (and in its rewind
        history, whose states are then errors about the corrected attitude). Live only: offline the
        correction is applied after smoothing instead. The corrected rotation is small (the filter
        sees the error a few mrad at a time), so the error-state covariance is kept as it is."""
        assert self.attitude is not None
        eps = self.nav.x[9:12]
        if not np.all(np.isfinite(eps)) or not np.any(eps):
            return
        q = (Rotation.from_rotvec(eps) * Rotation.from_quat(self.attitude.quaternion)).as_quat()
        self.attitude.q = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        self.nav.shift_state(9, -eps)

    def _update_speed(self, t: float, dt: float) -> None:
        last = self._last
        speed = float(np.linalg.norm(self.nav.x[3:6]))
        if math.isfinite(last.speed):
            # First-order low-pass of the finite-difference derivative (tau = speed_rate_tau_s).
            alpha = dt / (self.speed_rate_tau_s + dt)
            last.speed_rate += alpha * ((speed - last.speed) / dt - last.speed_rate)
        last.speed = speed

    def _make_state(self, t: float, rot: FloatArray, f: FloatArray, w: FloatArray) -> FusionState:
        x = self.nav.x
        p = self.nav.P
        assert self.attitude is not None
        # Attitude corrected by the navigation filter's tilt-error estimate (as session.fuse_session).
        r_c = Rotation.from_rotvec(tilt_only(x[9:12])) * Rotation.from_quat(self.attitude.quaternion)
        q = r_c.as_quat()
        yaw, pitch, roll = r_c.as_euler("ZYX")
        accel_body = f - x[6:9] - self.gravity_mps2 * r_c.as_matrix()[2, :]
        return FusionState(
            t,
            x[0:3],
            x[3:6],
            q,
            float(roll),
            float(pitch),
            float(yaw),
            accel_body,
            w - self.attitude.gyro_bias,
            p[0:3, 0:3],
            p[3:6, 3:6],
            p[9:12, 9:12],
        )

    # ------------------------------------------------------------------ GPS
    def add_gps_fix(
        self,
        t_s: float,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        cov_m2: ArrayLike | None = None,
        status: int = 0,
    ) -> bool:
        """One NavSatFix: stamp s, WGS84 deg/deg/m, ENU covariance (3, 3) m^2 or ``None`` (unknown),
        ``status.status``. Returns True when the fix was handed to the filter (it may still be gated)."""
        c = self.fix_counts
        c.received += 1
        last = self._last
        last.gps_status = int(status)
        if status < 0:
            c.no_fix += 1
            return False
        if not (
            math.isfinite(t_s)
            and math.isfinite(lat_deg)
            and math.isfinite(lon_deg)
            and math.isfinite(alt_m)
            and abs(lat_deg) <= 90.0
            and abs(lon_deg) <= 360.0
        ):
            c.nonfinite += 1
            return False
        if not t_s > last.t_fix:
            c.out_of_order += 1
            return False
        last.t_fix = float(t_s)
        if self.attitude is None:
            return False  # no IMU yet: nothing to attach the fix to
        if self.datum is None:
            self.datum = Datum(float(lat_deg), float(lon_deg), float(alt_m))
            self.gravity_mps2 = self._gravity()
            self._att_cfg = dataclasses.replace(self._att_cfg, gravity_mps2=self.gravity_mps2)
            self.attitude.config = self._att_cfg
        c.used += 1
        t_m = float(t_s) - self.config.gps_latency_s
        p_ant = geodetic_to_enu(np.array([lat_deg]), np.array([lon_deg]), np.array([alt_m]), self.datum)[0]
        rot = Rotation.from_quat(self.attitude.quaternion).as_matrix()
        z = p_ant - rot @ self._lever
        cov = None if cov_m2 is None else np.asarray(cov_m2, dtype=np.float64).reshape(3, 3)
        if not self.nav.initialised:
            v0 = None
            if last.vel_enu is not None and abs(last.t_vel_meas - t_m) < 0.5:
                v0 = last.vel_enu
            p0 = z + (v0 if v0 is not None else np.zeros(3)) * (last.t_imu - t_m)
            self.nav.initialise(last.t_imu, p0, v0)
            self._t_nav_start = last.t_imu
            last.t_accepted_fix = t_m
            return True
        self._fix_handles.append(self.nav.update_position(t_m, z, cov))
        self._resolve_fixes()
        return True

    def _resolve_fixes(self) -> None:
        """Track the newest accepted fix among those the filter has applied (pending ones wait)."""
        keep: list[Measurement] = []
        for m in self._fix_handles:
            if m.t_m > self.nav.t:
                keep.append(m)
            elif m.accepted:
                self._last.t_accepted_fix = max(self._last.t_accepted_fix, m.t_m)
        self._fix_handles = keep

    def add_gps_velocity(
        self, t_s: float, velocity_enu_mps: ArrayLike, cov_m2ps2: ArrayLike | None = None
    ) -> bool:
        """One receiver velocity: stamp s, ENU (3,) m/s, covariance (3, 3) (m/s)^2 or ``None``."""
        c = self.vel_counts
        c.received += 1
        v = np.asarray(velocity_enu_mps, dtype=np.float64).reshape(-1)
        last = self._last
        if v.size != 3 or not (math.isfinite(t_s) and np.all(np.isfinite(v))):
            c.nonfinite += 1
            return False
        if not t_s > last.t_vel:
            c.out_of_order += 1
            return False
        last.t_vel = float(t_s)
        c.used += 1
        t_m = float(t_s) - self.config.gps_latency_s
        if self.attitude is not None:
            rot = Rotation.from_quat(self.attitude.quaternion).as_matrix()
            v = v - rot @ np.cross(last.gyro - self.attitude.gyro_bias, self._lever)
        if last.vel_enu is not None and 0.0 < t_m - last.t_vel_meas <= 0.5:
            # Speed derivative from successive receiver velocities, low-passed (tau = speed_rate_tau_s).
            dtv = t_m - last.t_vel_meas
            raw = (float(np.linalg.norm(v)) - float(np.linalg.norm(last.vel_enu))) / dtv
            alpha = dtv / (self.speed_rate_tau_s + dtv) if self._gps_rate_valid else 1.0
            self._gps_speed_rate += alpha * (raw - self._gps_speed_rate)
            self._gps_rate_valid = True
        else:
            self._gps_rate_valid = False
        last.vel_enu, last.t_vel_meas = v, t_m
        if self.nav.initialised:
            cov = None if cov_m2ps2 is None else np.asarray(cov_m2ps2, dtype=np.float64).reshape(3, 3)
            self.nav.update_velocity(t_m, v, cov)
        return True

    # ---------------------------------------------------------------- output
    @property
    def state(self) -> FusionState | None:
        """Latest fused state (``None`` before initialisation)."""
        return self._state

    def diagnostics(self) -> FusionDiagnostics:
        """Current health and counters."""
        nav = self.nav
        last = self._last
        if nav.initialised:
            p = nav.P
            pos_sigma = float(math.sqrt(max(0.0, p[0, 0] + p[1, 1])))
            vel_sigma = float(math.sqrt(max(0.0, p[3, 3] + p[4, 4])))
            finite = bool(np.all(np.isfinite(nav.x)) and np.all(np.isfinite(p)))
        else:
            pos_sigma = vel_sigma = math.inf
            finite = False
        outage = last.t_imu - last.t_accepted_fix if math.isfinite(last.t_accepted_fix) else math.inf
        fc = nav.counters
        return FusionDiagnostics(
            initialised=nav.initialised,
            gps_status=last.gps_status,
            gps_outage_s=float(outage),
            position_sigma_m=pos_sigma,
            velocity_sigma_mps=vel_sigma,
            fixes_accepted=fc.position_accepted,
            fixes_rejected=fc.position_rejected,
            velocities_rejected=fc.velocity_rejected,
            late_dropped=fc.too_late,
            imu=dataclasses.replace(self.imu_counts),
            fix=dataclasses.replace(self.fix_counts),
            vel=dataclasses.replace(self.vel_counts),
            healthy=nav.initialised and finite and outage <= self.max_outage_s,
            clock_resets=self.clock_resets,
        )


@dataclass(frozen=True)
class CausalTrack:
    """Output of :func:`replay_causal`: one row per IMU sample that produced a state (M,)."""

    t_s: FloatArray
    position_enu_m: FloatArray
    velocity_enu_mps: FloatArray
    quaternion_xyzw: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray
    position_cov_m2: FloatArray
    diagnostics: FusionDiagnostics
    datum: Datum | None


def replay_causal(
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
    arrival_delay_s: float = 0.0,
) -> CausalTrack:
    """Feed whole arrays through :class:`FusionFilter` in arrival order (the live node's estimate).

    GPS messages arrive ``arrival_delay_s`` after their stamp (latency seen by the node); IMU
    messages arrive at their stamp. Ties go IMU first. Arrays as :func:`session.fuse_session`.
    """
    flt = FusionFilter(config)
    ti = np.asarray(imu_t_s, dtype=np.float64)
    gy = np.asarray(gyro_radps, dtype=np.float64)
    fb = np.asarray(specific_force_mps2, dtype=np.float64)
    tg = np.asarray(gps_t_s, dtype=np.float64)
    la, lo, al = (np.asarray(a, dtype=np.float64) for a in (lat_deg, lon_deg, alt_m))
    cov = None if gps_cov_m2 is None else np.asarray(gps_cov_m2, dtype=np.float64).reshape(-1, 3, 3)
    st = np.zeros(tg.size, dtype=int) if gps_status is None else np.asarray(gps_status).astype(int)
    events: list[tuple[float, int, int]] = [(float(t), 0, i) for i, t in enumerate(ti)]
    events += [(float(t) + arrival_delay_s, 1, i) for i, t in enumerate(tg)]
    tv = vv = cv = None
    if gps_vel_t_s is not None and gps_vel_enu_mps is not None:
        tv = np.asarray(gps_vel_t_s, dtype=np.float64)
        vv = np.asarray(gps_vel_enu_mps, dtype=np.float64)
        cv = None if gps_vel_cov_m2ps2 is None else np.asarray(gps_vel_cov_m2ps2, dtype=np.float64)
        events += [(float(t) + arrival_delay_s, 2, i) for i, t in enumerate(tv)]
    # NaN arrival times sort last (they are dropped by the filter anyway).
    events.sort(key=lambda e: (math.inf if math.isnan(e[0]) else e[0], e[1]))
    rows: list[FusionState] = []
    for _, kind, i in events:
        if kind == 0:
            s = flt.add_imu(float(ti[i]), gy[i], fb[i])
            if s is not None:
                rows.append(s)
        elif kind == 1:
            flt.add_gps_fix(
                float(tg[i]),
                float(la[i]),
                float(lo[i]),
                float(al[i]),
                None if cov is None else cov[i],
                int(st[i]),
            )
        else:
            assert tv is not None and vv is not None
            flt.add_gps_velocity(float(tv[i]), vv[i], None if cv is None else cv[i])
    if not rows:
        empty = np.zeros((0, 3))
        return CausalTrack(
            np.zeros(0),
            empty,
            empty,
            np.zeros((0, 4)),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0),
            np.zeros((0, 3, 3)),
            flt.diagnostics(),
            flt.datum,
        )
    return CausalTrack(
        t_s=np.array([r.t_s for r in rows]),
        position_enu_m=np.array([r.position_enu_m for r in rows]),
        velocity_enu_mps=np.array([r.velocity_enu_mps for r in rows]),
        quaternion_xyzw=np.array([r.quaternion_xyzw for r in rows]),
        roll_rad=np.array([r.roll_rad for r in rows]),
        pitch_rad=np.array([r.pitch_rad for r in rows]),
        yaw_rad=np.array([r.yaw_rad for r in rows]),
        position_cov_m2=np.array([r.position_cov_m2 for r in rows]),
        diagnostics=flt.diagnostics(),
        datum=flt.datum,
    )


__all__ = [
    "AttitudeConfig",
    "CausalTrack",
    "FusionDiagnostics",
    "FusionFilter",
    "FusionState",
    "StreamCounts",
    "replay_causal",
]
