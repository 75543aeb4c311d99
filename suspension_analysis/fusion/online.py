"""Live door of the fusion: a stateful filter fed one message at a time (what the node calls).

:class:`FusionFilter` combines the complementary attitude filter (:class:`attitude.AttitudeFilter`)
and the navigation Kalman filter (:class:`live_nav.LiveNavigationFilter`, the model of :mod:`nav_model`).
The rewind buffer holds one :class:`StepSnapshot` per IMU step. Every ``add_*`` call validates
its message: NaN/inf values, a stamp equal to or older than the previous one of the same stream,
or a fix without a solution are dropped and counted, never raised, so a bad message can neither
crash the node nor corrupt the state.

The attitude references come from the filter itself: speed from the fused velocity, speed rate from
its low-passed derivative, course from the receiver velocity when fresh, else the fused velocity.

:func:`replay_causal` feeds whole arrays through the same class in arrival order: the live node's
estimate for the same messages, offline; ``session.fuse_session(smooth=False)`` (the pipeline's causal
path) calls it with the cleaned messages. GPS messages that arrive before the first IMU sample are
handed over right after it (the first valid fix is the datum either way).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension_analysis.fusion.attitude import AttitudeConfig, AttitudeFilter, initial_attitude
from suspension_analysis.fusion.geodesy import Datum, geodetic_to_enu, normal_gravity
from suspension_analysis.fusion.live_nav import LiveNavigationFilter
from suspension_analysis.fusion.nav_model import Measurement
from suspension_analysis.fusion.session import FusionConfig

FloatArray = NDArray[np.float64]
Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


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
    rad/s (bias removed), position/velocity covariances (3, 3) (the position's holds the receiver's
    unobservable mean error, :func:`nav_model.reported_position_cov`), the attitude-error covariance
    (3, 3) rad^2 (world-frame rotation about east, north, up), the accelerometer bias (3,) m/s^2 and
    the gyro bias (3,) rad/s, body frame."""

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
    accel_bias_mps2: FloatArray
    gyro_bias_radps: FloatArray


@dataclass(frozen=True)
class FusionDiagnostics:
    """Health of the live fusion (for /diagnostics).

    Attributes:
        initialised: the navigation filter has started (first valid fix seen).
        gps_status: ``status.status`` of the last fix message (-1 no fix, 0 fix, 1 SBAS, 2 GBAS);
            -2 when none was received.
        gps_outage_s: time since the last accepted fix, s (``inf`` before the first).
        position_sigma_m, velocity_sigma_mps: sqrt of the trace of the horizontal covariance blocks
            (the reported position covariance, as :attr:`FusionState.position_cov_m2`).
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
    gyro_f: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_enu: FloatArray = field(default_factory=lambda: np.zeros(3))
    vel_enu: FloatArray | None = None
    t_vel_meas: float = -math.inf
    t_vel_arrival: float = -math.inf  # IMU clock (newest IMU stamp) when the velocity arrived
    speed: float = math.nan
    speed_rate: float = 0.0
    t_accepted_fix: float = -math.inf
    gps_status: int = -2


@dataclass(frozen=True, slots=True)
class _Early:
    """A validated GPS message that arrived before the first IMU sample: stamp s, lat/lon/alt (3,)
    deg/deg/m of a fix or ENU velocity (3,) m/s, covariance (3, 3) or ``None``."""

    t_s: float
    value: FloatArray
    cov: FloatArray | None
    is_fix: bool


@dataclass(frozen=True, slots=True)
class StepSnapshot:
    """One IMU step of :class:`FusionFilter`'s rewind buffer: the validated sample and everything the
    step changes outside the navigation filter, as it was before the step. A late GPS message rewinds
    both filters to its time and re-runs the buffered steps since (:meth:`FusionFilter._rewind`); the
    first fix starts the navigation filter at its own time (:meth:`FusionFilter._start_nav`).

    Attributes:
        t: IMU stamp, s.
        gyro: body rate (3,) rad/s; force: specific force (3,) m/s^2 (body frame).
        attitude_q, attitude_b, attitude_config: the attitude filter's quaternion (xyzw), gyro bias
            (rad/s) and gains.
        startup_until, levelled, level_n, level_t0, level_sum: the start-up state (end of the boosted
            gains, s; whether re-levelled; the sum of compensated specific forces (3,) m/s^2 over
            ``level_n`` samples since ``level_t0``, ``None`` once levelled).
        yaw_set: whether the first course turned the attitude.
        speed, speed_rate: the fused speed (m/s) and its low-passed rate (m/s^2).
        t_imu, accel_enu, gyro_prev: the previous sample's stamp (s), ENU acceleration (3,) m/s^2 and
            body rate.
    """

    t: float
    gyro: Vec3
    force: Vec3
    attitude_q: Quat
    attitude_b: Vec3
    attitude_config: AttitudeConfig
    startup_until: float | None
    levelled: bool
    level_n: int
    level_t0: float | None
    level_sum: FloatArray | None
    yaw_set: bool
    speed: float
    speed_rate: float
    t_imu: float
    accel_enu: FloatArray
    gyro_prev: Vec3


def _quat_matrix(x: float, y: float, z: float, w: float) -> FloatArray:
    """Rotation matrix (3, 3) of the unit quaternion xyzw (body -> ENU), plain floats: scipy's Rotation
    costs tens of microseconds per call, which at 1 kHz is most of the budget."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return np.array(
        [
            [1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)],
            [2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)],
            [2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)],
        ]
    )


def _rotvec_times(ex: float, ey: float, ez: float, q: tuple[float, float, float, float]) -> Quat:
    """``exp([e]x) * q`` (the small rotation ``e`` rad applied after ``q``) as a unit quaternion xyzw."""
    angle = math.sqrt(ex * ex + ey * ey + ez * ez)
    k = math.sin(0.5 * angle) / angle if angle > 1e-8 else 0.5 - angle * angle / 48.0
    ax, ay, az, aw = ex * k, ey * k, ez * k, math.cos(0.5 * angle)
    x, y, z, w = q
    # Hamilton product a (x) q, scalar last.
    nx = aw * x + ax * w + ay * z - az * y
    ny = aw * y - ax * z + ay * w + az * x
    nz = aw * z + ax * y - ay * x + az * w
    nw = aw * w - ax * x - ay * y - az * z
    inv = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
    return (nx * inv, ny * inv, nz * inv, nw * inv)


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
        gyro_bias_feedback_s: time constant (s) of the integral part of that feedback: the fed-back
            error, rotated into the body frame, also corrects the attitude filter's gyro bias
            (``b <- b - R^T eps / tau``, tau ramping up from 2 s over the first tau s of navigation);
            0 = off. Without it a gyro x/y bias residual is corrected
            step by step while GPS lasts and then integrates into tilt in an outage.
        tilt_walk_rad_rts: random-walk density of the tilt part of the navigation filter's attitude
            error, rad/sqrt(s), set as ``FilterConfig.tilt_walk_rad_rts`` of the live filter (``None``:
            the configured filter's own). The complementary
            filter's tilt error moves by ~1 deg in 10-20 s with the driving (sideslip, vibration
            gating), which the 0.0005 default cannot follow; the heading part keeps the config's value.
        navigating_attitude: attitude gains once the start-up is over and the feedback runs; ``None``:
            the configured ones with the gravity gain / 3, its bias gain / 9 (same damping) and the
            lateral gate at most 4 m/s^2. The navigation filter then observes the tilt through the GPS
            velocity; the gravity reference is biased in corners (no-sideslip model: the pitch reference
            is off by a_y beta / g, 4 deg at 15 m/s^2 and 3 deg of sideslip), so it only holds the
            tilt weakly. Ignored when ``feedback_attitude`` is False.
        course_max_sigma_rad: the fused velocity gives a course (the first yaw and the yaw
            correction) only while its horizontal standard deviation is below this times the speed
            (the course's own sigma, rad): just after the start of a fix-only session the velocity
            is known to several m/s, and a course from it would set the yaw anywhere.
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
        gyro_bias_feedback_s: float = 10.0,
        tilt_walk_rad_rts: float | None = 0.005,
        navigating_attitude: AttitudeConfig | None = None,
        course_max_sigma_rad: float = 0.1,
    ) -> None:
        self.config = config or FusionConfig()
        self.course_max_sigma_rad = course_max_sigma_rad
        self.startup_s = startup_s
        self.startup_gain_factor = startup_gain_factor
        self.max_outage_s = max_outage_s
        self.speed_rate_tau_s = speed_rate_tau_s
        self.clock_jump_s = clock_jump_s
        self.feedback_attitude = feedback_attitude
        self.gyro_bias_feedback_s = gyro_bias_feedback_s
        self.tilt_walk_rad_rts = tilt_walk_rad_rts
        self._bias_gain = 1.0 / gyro_bias_feedback_s if feedback_attitude and gyro_bias_feedback_s > 0.0 else 0.0
        if navigating_attitude is None:
            a = self.config.attitude
            navigating_attitude = dataclasses.replace(
                a,
                gravity_gain_radps=a.gravity_gain_radps / 3.0,
                gravity_bias_gain=a.gravity_bias_gain / 9.0,
                lateral_gate_mps2=min(a.lateral_gate_mps2, 4.0),
            )
        self.navigating_attitude = navigating_attitude
        self.clock_resets = 0
        self.imu_counts = StreamCounts()
        self.fix_counts = StreamCounts()
        self.vel_counts = StreamCounts()
        self._lever = np.asarray(self.config.gps_lever_arm_m, dtype=np.float64)
        # When a dict: every step's state by IMU stamp, replaced when a rewind re-runs the step (the
        # estimate once the late GPS messages are in; see replay_causal(revised=True)).
        self.revised_states: dict[float, FusionState] | None = None
        # When a list: every fix handed to the navigation filter, in call order (its ``accepted``
        # final once the filter has passed its time; the fix that starts the filter counts as
        # accepted). Off live: it grows with the session.
        self.fix_log: list[Measurement] | None = None
        # Until the attitude has converged the acceleration input is off by g times the tilt error:
        # a 10x larger acceleration noise keeps the gate from rejecting good fixes meanwhile.
        fc = self.config.filter
        if tilt_walk_rad_rts is not None:
            fc = dataclasses.replace(fc, tilt_walk_rad_rts=tilt_walk_rad_rts)
        self._filter_cfg = fc
        self._startup_filter_cfg = dataclasses.replace(fc, accel_noise_mps2_rthz=10.0 * fc.accel_noise_mps2_rthz)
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
        self._nav_att_cfg = self._navigating_cfg()
        self.attitude: AttitudeFilter | None = None
        self.nav = LiveNavigationFilter(self._filter_cfg)
        self.nav.on_late = self._queue_late
        self._late: list[Measurement] = []  # late GPS measurements waiting for _rewind
        self._ring: deque[StepSnapshot] = deque()
        self._yaw_set = False
        self._last = _Last()
        self._state: FusionState | None = None
        self._fix_handles: list[Measurement] = []
        self._init_fix: tuple[float, FloatArray] | None = None
        self._early: list[_Early] = []  # GPS messages before the first IMU sample

    BIAS_FEEDBACK_MIN_S = 2.0  # shortest time constant of the gyro-bias feedback (start of navigation), s

    def _navigating_cfg(self) -> AttitudeConfig:
        """Attitude gains after the start-up (see ``navigating_attitude``), with the session's gravity."""
        if not self.feedback_attitude:
            return self._att_cfg
        return dataclasses.replace(self.navigating_attitude, gravity_mps2=self.gravity_mps2)

    def _gravity(self) -> float:
        if self.config.gravity_mps2 is not None:
            return self.config.gravity_mps2
        if self.datum is not None:
            return normal_gravity(self.datum.lat_deg, self.datum.alt_m)
        return self.config.attitude.gravity_mps2

    # ------------------------------------------------------------------ IMU
    def add_imu(self, t_s: float, gyro_radps: ArrayLike, specific_force_mps2: ArrayLike) -> FusionState | None:
        """One IMU sample: stamp s, body rate (3,) rad/s, specific force (3,) m/s^2 (body frame).

        Returns the new fused state once the filter is initialised (first valid fix), else ``None``;
        also ``None`` when the message is dropped (bad values or stamp).
        """
        c = self.imu_counts
        c.received += 1
        # Plain floats throughout: one call per sample, numpy/scipy call overheads on 3-vectors would
        # cost more than the arithmetic (1 kHz live).
        try:
            wx, wy, wz = (float(v) for v in gyro_radps)  # type: ignore[union-attr,arg-type]
            fx, fy, fz = (float(v) for v in specific_force_mps2)  # type: ignore[union-attr,arg-type]
        except (TypeError, ValueError):
            c.nonfinite += 1
            return None
        t = float(t_s)
        isfinite = math.isfinite
        if not (
            isfinite(t)
            and isfinite(wx)
            and isfinite(wy)
            and isfinite(wz)
            and isfinite(fx)
            and isfinite(fy)
            and isfinite(fz)
        ):
            c.nonfinite += 1
            return None
        last = self._last
        if t < last.t_imu - self.clock_jump_s:
            self.clock_resets += 1
            self._reset_state()
            last = self._last
        if not t > last.t_imu:
            c.out_of_order += 1
            return None
        c.used += 1
        self.flush()
        state = self._step(t, wx, wy, wz, fx, fy, fz)
        if self._early:
            self._hand_over_early(t)
        return state

    def _hand_over_early(self, t: float) -> None:
        """The GPS messages that arrived before the first IMU sample (stamp ``t`` s), in their order,
        as if they had arrived right after it; those older than the rewind history are dropped."""
        early, self._early = self._early, []
        for e in early:
            if e.t_s - self.config.gps_latency_s < t - self.config.filter.history_s:
                self.nav.counters.too_late += 1
            elif e.is_fix:
                self._fix(e.t_s, float(e.value[0]), float(e.value[1]), float(e.value[2]), e.cov)
            else:
                self._velocity(e.t_s, e.value, e.cov)

    def _step(
        self,
        t: float,
        wx: float,
        wy: float,
        wz: float,
        fx: float,
        fy: float,
        fz: float,
        replay: tuple[list[Measurement], list[Measurement]] | None = None,
        want_state: bool = True,
    ) -> FusionState | None:
        """One IMU step (validated input). ``replay``: re-running a step after a rewind, the measurements
        it had and the late one it gets, applied right after the prediction."""
        last = self._last
        g0 = self.gravity_mps2
        if self.attitude is None:
            f = np.array([fx, fy, fz])
            self.attitude = AttitudeFilter(self._att_cfg, initial_attitude(f))
            last.t_imu, last.gyro = t, np.array([wx, wy, wz])
            rot = _quat_matrix(*self.attitude.q)
            last.accel_enu = rot @ f - np.array([0.0, 0.0, g0])
            return None
        att = self.attitude
        # Inputs and everything the step changes outside the navigation filter, as before it: a late GPS
        # message rewinds both filters to its time and re-runs the steps since (_rewind), the first fix
        # starts the navigation filter at its time (_start_nav).
        self._ring.append(
            StepSnapshot(
                t,
                (wx, wy, wz),
                (fx, fy, fz),
                att.q,
                att.b,
                att.config,
                self._startup_until,
                self._levelled,
                self._level_n,
                self._level_t0,
                None if self._levelled else self._level_sum.copy(),
                self._yaw_set,
                last.speed,
                last.speed_rate,
                last.t_imu,
                last.accel_enu,
                last.gyro_f,
            )
        )
        dt = t - last.t_imu
        px, py, pz = last.gyro_f
        # Effective step rate with the coning term (as attitude.step_rates): mean + dt/12 (w_prev x w).
        k12 = dt / 12.0
        rx = 0.5 * (wx + px) + k12 * (py * wz - pz * wy)
        ry = 0.5 * (wy + py) + k12 * (pz * wx - px * wz)
        rz = 0.5 * (wz + pz) + k12 * (px * wy - py * wx)
        speed, speed_rate, rate_known, course, w_c = self._references(wz, t)
        if not self._levelled and rate_known:
            # Average the compensated specific force over relevel_s (road vibration) before levelling.
            ls = self._level_sum
            ls[0] += fx - speed_rate
            ls[1] += fy - wz * speed
            ls[2] += fz + wy * speed
            self._level_n += 1
            if self._level_t0 is None:
                self._level_t0 = t
            if t - self._level_t0 >= self.relevel_s:
                self._relevel(self._level_sum / self._level_n, t)
        if self._startup_until is not None and t > self._startup_until:
            att.config, self._startup_until = self._nav_att_cfg, None
        att.step(dt, rx, ry, rz, fx, fy, fz, speed, speed_rate, course, w_c)
        rot = _quat_matrix(*att.q)
        a_enu = rot @ np.array([fx, fy, fz])
        a_enu[2] -= g0
        if self.nav.initialised:
            cfg = None
            if self._startup_until is not None or not self._levelled:
                cfg = self._startup_filter_cfg
            self.nav.predict(t, 0.5 * (a_enu + last.accel_enu), rot, cfg, gravity_mps2=g0)
            if replay is not None:
                self.nav.reattach(*replay)
            ring = self._ring
            while len(ring) >= self.nav.history_length:  # as many entries as steps after the oldest kept one
                ring.popleft()
            self._update_speed(t, dt)
            if self._fix_handles:
                self._resolve_fixes()
            if self.feedback_attitude:
                self._inject_attitude_error()
        else:
            ring = self._ring
            lim = t - self.config.filter.history_s
            while ring and ring[0].t < lim:
                ring.popleft()
        last.t_imu, last.accel_enu = t, a_enu
        last.gyro_f = (wx, wy, wz)
        last.gyro = np.array(last.gyro_f)
        if not self.nav.initialised:
            return None
        if self.revised_states is not None:
            state = self._make_state(t, fx, fy, fz, wx, wy, wz)
            self.revised_states[t] = state
            if want_state:
                self._state = state
            return state
        if not want_state:
            return None
        self._state = self._make_state(t, fx, fy, fz, wx, wy, wz)
        return self._state

    def _queue_late(self, m: Measurement) -> bool:
        """A GPS measurement older than the last IMU step (latency, late arrival): queued for
        :meth:`_rewind` at the next IMU sample (a fix and the velocity of its epoch, arriving together,
        then cost one rewind). Returns False when its steps are not all buffered: the navigation
        filter rewinds alone, now."""
        n = self.nav.steps_after(m.t_m)
        if n == 0 or n > len(self._ring):
            return False
        self._late.append(m)
        return True

    def _rewind(self) -> None:
        """Rewind the attitude filter with the navigation filter to the oldest queued late measurement
        and re-run the IMU steps since, each late measurement applied at its step, so that the
        attitude's speed/course references and the fed-back attitude error of those steps see them, as
        if they had arrived on time. (Rewinding the navigation filter alone leaves the attitude
        integrated with references that lacked the fix: 1.6 deg of roll and 0.3 m after 0.5 s of delay.)"""
        late = sorted(self._late, key=lambda m: m.t_m)
        self._late = []
        ring = self._ring
        n = self.nav.steps_after(late[0].t_m)
        if n == 0 or n > len(ring):  # cannot happen: no step since they were queued; kept as a guard
            self.nav.counters.too_late += len(late)
            return
        entries = [ring[i] for i in range(len(ring) - n, len(ring))]
        for _ in range(n):
            ring.pop()
        dropped = self.nav.truncate(n)
        self._restore(entries[0])
        k = 0
        for j, e in enumerate(entries):
            new: list[Measurement] = []
            while k < len(late) and late[k].t_m <= e.t:
                new.append(late[k])
                k += 1
            self._step(e.t, *e.gyro, *e.force, (dropped[j], new), j == n - 1)
        self._last.gyro = np.array(self._last.gyro_f)
        if self._fix_handles:
            self._resolve_fixes()

    def _start_nav(self, t_m: float, z: FloatArray, v0: FloatArray | None) -> None:
        """Start the navigation filter from a fix at measurement time ``t_m`` (position ``z`` (3,) m ENU,
        velocity ``v0`` (3,) m/s or ``None``): at the IMU step just before ``t_m`` when it is buffered
        (the attitude rewound with it, the steps since re-run), else at the newest step, the fix moved
        on by ``v0`` x the time in between. So a fix arriving late starts the estimate as one on time."""
        ring = self._ring
        self._late = []  # (none can be queued before the filter runs)
        j = next((i for i, e in enumerate(ring) if e.t >= t_m), None)
        entries = [ring[i] for i in range(j, len(ring))] if j is not None else []
        ring.clear()
        if entries:
            self._restore(entries[0])
        last = self._last
        t0 = last.t_imu
        p0 = z + (v0 if v0 is not None else np.zeros(3)) * (t0 - t_m)
        self.nav.initialise(t0, p0, v0)
        self._t_nav_start = t0
        n = len(entries)
        for k, e in enumerate(entries):
            self._step(e.t, *e.gyro, *e.force, None, k == n - 1)
        last.gyro = np.array(last.gyro_f)

    def _restore(self, s: StepSnapshot) -> None:
        """Put back the state buffered before a step (see :meth:`_step`)."""
        att = self.attitude
        assert att is not None
        last = self._last
        att.q, att.b, att.config = s.attitude_q, s.attitude_b, s.attitude_config
        self._startup_until, self._levelled = s.startup_until, s.levelled
        self._level_n, self._level_t0 = s.level_n, s.level_t0
        if s.level_sum is not None:
            self._level_sum = s.level_sum.copy()
        self._yaw_set = s.yaw_set
        last.speed, last.speed_rate = s.speed, s.speed_rate
        last.t_imu, last.accel_enu, last.gyro_f = s.t_imu, s.accel_enu, s.gyro_prev

    def _references(self, wz: float, t: float) -> tuple[float, float, bool, float, float]:
        """Speed (m/s), speed rate (m/s^2), whether the rate is known, course (rad) and course weight
        for the attitude step (``wz`` the measured yaw rate, rad/s). The receiver velocity is preferred
        while fresh (it does not depend on the attitude), else the fused velocity."""
        last = self._last
        cfg = self._att_cfg
        v: FloatArray | None = None
        rate_known = False
        speed_rate = 0.0
        fused = True
        if self.nav.initialised and t - self._t_nav_start > 1.0:
            # Fused velocity: current (IMU-propagated) where the receiver's is a latency old.
            v = self.nav.x
            speed_rate, rate_known = last.speed_rate, True
            vx, vy, vz = float(v[3]), float(v[4]), float(v[5])
        elif (
            last.vel_enu is not None
            and t - last.t_vel_arrival < 0.5
            and t - last.t_vel_meas <= self.config.filter.history_s
        ):
            # Fresh = arrived within the last 0.5 s of IMU time (not: stamped within 0.5 s): a GPS
            # message delayed by more than 0.5 s would otherwise never count, and the attitude would
            # take its speed and course from the zero-velocity start of the navigation filter.
            v = last.vel_enu
            fused = False
            if self._gps_rate_valid:
                speed_rate, rate_known = self._gps_speed_rate, True
            vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
        elif self.nav.initialised:
            v = self.nav.x
            vx, vy, vz = float(v[3]), float(v[4]), float(v[5])
        if v is None:
            return 0.0, 0.0, False, 0.0, 0.0
        vh = math.hypot(vx, vy)
        speed = math.sqrt(vh * vh + vz * vz)
        if vh <= cfg.course_min_speed_mps:
            return speed, speed_rate, rate_known, 0.0, 0.0
        if fused:
            # Course sigma ~ sigma_v,h / V_h: only a velocity known well against its speed.
            p = self.nav.P
            if 0.5 * (p[3, 3] + p[4, 4]) > (self.course_max_sigma_rad * vh) ** 2:
                return speed, speed_rate, rate_known, 0.0, 0.0
        course = math.atan2(vy, vx)
        if not self._yaw_set and self.attitude is not None:
            self._set_yaw(course)
        w_c = max(0.0, 1.0 - abs(wz) / cfg.course_max_yaw_rate_radps)
        return speed, speed_rate, rate_known, course, w_c

    def _relevel(self, g_b: FloatArray, t: float) -> None:
        """Once speed and speed rate are known: tilt from the mean specific force minus the kinematic
        acceleration ``[dV/dt, w_z V, -w_y V]`` (``g_b``; the levelling from the raw specific force at
        the first sample is wrong by the whole acceleration), then boosted gains and a looser
        navigation filter for ``startup_s`` while the attitude converges."""
        assert self.attitude is not None
        from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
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
        from scipy.spatial.transform import Rotation  # imported here: keeps the live node's start-up light
        r = Rotation.from_quat(self.attitude.quaternion)
        ypr = r.as_euler("ZYX")
        q = Rotation.from_euler("ZYX", [yaw, ypr[1], ypr[2]]).as_quat()
        self.attitude.q = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        self._yaw_set = True

    def _inject_attitude_error(self) -> None:
        """Closed loop (error-state reset): the filter's attitude-error estimate ``eps`` corrects the
        attitude filter, ``q <- exp([eps]x) q`` (and its gyro bias, see ``gyro_bias_feedback_s``), and is
        zeroed in the filter's newest state; older states of the rewind history keep theirs, as the
        attitude buffered with them for :meth:`_rewind` is the uncorrected one. Live only: offline the
        correction is applied after smoothing instead. The corrected rotation is small (the filter
        sees the error a few mrad at a time), so the error-state covariance is kept as it is."""
        assert self.attitude is not None
        x = self.nav.x
        ex, ey, ez = float(x[9]), float(x[10]), float(x[11])
        if not (math.isfinite(ex) and math.isfinite(ey) and math.isfinite(ez)) or not (ex or ey or ez):
            return
        att = self.attitude
        kb = self._bias_gain
        if kb > 0.0:
            # Time constant growing with the time navigated, up to tau: a running mean at first (fast
            # convergence from the unknown turn-on bias), then a moving one (less noise from eps).
            elapsed = self._last.t_imu - self._t_nav_start
            if elapsed * kb < 1.0:
                kb = 1.0 / max(elapsed, self.BIAS_FEEDBACK_MIN_S)
            # Integral part of the correction: a gyro-bias residual db (body) makes the attitude drift by
            # R db dt per step, which the filter removes as eps ~ -R db dt; so db ~ -R^T eps / dt, and a
            # first-order estimator of time constant tau updates b <- b + (dt / tau) db = b - R^T eps / tau.
            # Without it the filter keeps correcting the drift step by step and, in a GPS outage, the
            # residual integrates unchecked into tilt (gravity leaking into the horizontal acceleration).
            qx, qy, qz, qw = att.q
            # R^T e = e + 2 w (v x e) + 2 v x (v x e) with v = -(qx, qy, qz) (the conjugate rotation).
            vx, vy, vz = -qx, -qy, -qz
            cx, cy, cz = vy * ez - vz * ey, vz * ex - vx * ez, vx * ey - vy * ex
            dx, dy, dz = vy * cz - vz * cy, vz * cx - vx * cz, vx * cy - vy * cx
            lim = att.config.max_gyro_bias_radps
            bx, by, bz = att.b
            bx -= kb * (ex + 2.0 * (qw * cx + dx))
            by -= kb * (ey + 2.0 * (qw * cy + dy))
            bz -= kb * (ez + 2.0 * (qw * cz + dz))
            att.b = (min(lim, max(-lim, bx)), min(lim, max(-lim, by)), min(lim, max(-lim, bz)))
        att.q = _rotvec_times(ex, ey, ez, att.q)
        # Only the newest step: a rewind restores the attitude of its step along with the older states.
        self.nav.zero_attitude_error()

    def _update_speed(self, t: float, dt: float) -> None:
        last = self._last
        x = self.nav.x
        speed = math.sqrt(float(x[3]) ** 2 + float(x[4]) ** 2 + float(x[5]) ** 2)
        if math.isfinite(last.speed):
            # First-order low-pass of the finite-difference derivative (tau = speed_rate_tau_s).
            alpha = dt / (self.speed_rate_tau_s + dt)
            last.speed_rate += alpha * ((speed - last.speed) / dt - last.speed_rate)
        last.speed = speed

    def _make_state(self, t: float, fx: float, fy: float, fz: float, wx: float, wy: float, wz: float) -> FusionState:
        x = self.nav.x
        p = self.nav.P
        assert self.attitude is not None
        # Attitude corrected by the navigation filter's tilt-error estimate (heading part zeroed, as
        # session.fuse_session): q_c = exp([eps_e, eps_n, 0]x) q.
        qx, qy, qz, qw = _rotvec_times(float(x[9]), float(x[10]), 0.0, self.attitude.q)
        # ZYX Euler angles of q_c (yaw, pitch, roll), plain floats.
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx))))
        roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        g0 = self.gravity_mps2
        # Third row of R(q_c): world up in the body frame.
        ux, uy, uz = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
        bx, by, bz = self.attitude.b
        return FusionState(
            t,
            x[0:3].copy(),
            x[3:6].copy(),
            np.array([qx, qy, qz, qw]),
            roll,
            pitch,
            yaw,
            np.array([fx - x[6] - g0 * ux, fy - x[7] - g0 * uy, fz - x[8] - g0 * uz]),
            np.array([wx - bx, wy - by, wz - bz]),
            p[0:3, 0:3].copy(),  # nav_model.reported_position_cov: the filter's own P_pp
            p[3:6, 3:6].copy(),
            p[9:12, 9:12].copy(),
            x[6:9].copy(),
            np.array([bx, by, bz]),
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
        if self.datum is None:
            # The first valid fix is the datum whether or not an IMU sample came before it (the
            # offline door's rule: the first kept fix): a fix arriving just ahead of the first IMU
            # message must not move the ENU origin to the next one.
            self.datum = Datum(float(lat_deg), float(lon_deg), float(alt_m))
            self.gravity_mps2 = self._gravity()
            self._att_cfg = dataclasses.replace(self._att_cfg, gravity_mps2=self.gravity_mps2)
            self._nav_att_cfg = self._navigating_cfg()
            if self.attitude is not None:
                self.attitude.config = self._att_cfg
        c.used += 1
        cov = None if cov_m2 is None else np.asarray(cov_m2, dtype=np.float64).reshape(3, 3)
        if self.attitude is None:
            # No IMU sample yet (the lever arm needs an attitude): handed over right after the first
            # one, so the estimate does not depend on which of the two arrived first.
            self._early.append(_Early(float(t_s), np.array([lat_deg, lon_deg, alt_m], dtype=np.float64), cov, True))
            return True
        self._fix(float(t_s), float(lat_deg), float(lon_deg), float(alt_m), cov)
        return True

    def _fix(self, t_s: float, lat_deg: float, lon_deg: float, alt_m: float, cov: FloatArray | None) -> None:
        """A validated fix, with an attitude (see :meth:`add_gps_fix`)."""
        assert self.attitude is not None and self.datum is not None
        last = self._last
        t_m = float(t_s) - self.config.gps_latency_s
        p_ant = geodetic_to_enu(np.array([lat_deg]), np.array([lon_deg]), np.array([alt_m]), self.datum)[0]
        rot = _quat_matrix(*self.attitude.q)
        z = p_ant - rot @ self._lever
        if not self.nav.initialised:
            v0 = None
            if last.vel_enu is not None and abs(last.t_vel_meas - t_m) < 0.5:
                v0 = last.vel_enu
            self._start_nav(t_m, z, v0)
            # Started without a velocity: the receiver velocity of this epoch (it usually arrives
            # right after the fix) restarts the filter at the fix moved by velocity x lag.
            self._init_fix = None if v0 is not None else (t_m, z)
            last.t_accepted_fix = t_m
            if self.fix_log is not None:
                self.fix_log.append(Measurement("pos", t_m, z, np.zeros((3, 3)), accepted=True))
            return
        m = self.nav.update_position(t_m, z, cov)
        self._fix_handles.append(m)
        if self.fix_log is not None:
            self.fix_log.append(m)
        self._resolve_fixes()

    def _resolve_fixes(self) -> None:
        """Track the newest accepted fix among those the filter has applied (pending ones wait)."""
        keep: list[Measurement] = []
        for m in self._fix_handles:
            if m.t_m > self.nav.t or any(m is q for q in self._late):
                keep.append(m)
            elif m.accepted:
                self._last.t_accepted_fix = max(self._last.t_accepted_fix, m.t_m)
        self._fix_handles = keep

    def add_gps_velocity(self, t_s: float, velocity_enu_mps: ArrayLike, cov_m2ps2: ArrayLike | None = None) -> bool:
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
        cov = None if cov_m2ps2 is None else np.asarray(cov_m2ps2, dtype=np.float64).reshape(3, 3)
        if self.attitude is None:
            self._early.append(_Early(float(t_s), v, cov, False))  # see add_gps_fix
            return True
        self._velocity(float(t_s), v, cov)
        return True

    def _velocity(self, t_s: float, v: FloatArray, cov: FloatArray | None) -> None:
        """A validated receiver velocity, with an attitude (see :meth:`add_gps_velocity`)."""
        assert self.attitude is not None
        last = self._last
        t_m = float(t_s) - self.config.gps_latency_s
        rot = _quat_matrix(*self.attitude.q)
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
        last.vel_enu, last.t_vel_meas, last.t_vel_arrival = v, t_m, last.t_imu
        init = self._init_fix
        if init is not None and self.nav.initialised and abs(t_m - init[0]) < 0.5:
            # p(t_imu) = z(t_fix) + v (t_imu - t_fix): the car is speed x lag further on, not at z.
            self._init_fix = None
            self._start_nav(init[0], init[1], v)
            return
        if self.nav.initialised:
            self.nav.update_velocity(t_m, v, cov)

    def flush(self) -> None:
        """Apply the queued late GPS messages now (rewind and re-run), instead of at the next IMU sample."""
        if self._late:
            self._rewind()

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
    """Output of :func:`replay_causal`: one row per IMU sample that produced a state (M,), fields as
    :class:`FusionState` stacked ((M,), (M, 3), (M, 4) or (M, 3, 3)); ``gps_accepted`` (F,) per input
    fix whether the navigation filter used it (started from it or accepted it through its gate),
    ``gravity_mps2`` the gravity used."""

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
    velocity_cov_m2ps2: FloatArray
    accel_body_mps2: FloatArray
    angular_velocity_radps: FloatArray
    accel_bias_mps2: FloatArray
    gyro_bias_radps: FloatArray
    gps_accepted: NDArray[np.bool_]
    gravity_mps2: float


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
    revised: bool = False,
) -> CausalTrack:
    """Feed whole arrays through :class:`FusionFilter` in arrival order (the live node's estimate).

    GPS messages arrive ``arrival_delay_s`` after their stamp (latency seen by the node); IMU
    messages arrive at their stamp. Ties go IMU first. Arrays as :func:`session.fuse_session`.
    ``revised``: each row is the state of its IMU step as last re-run by a rewind (with the GPS
    messages that arrived late but within the filter's history), instead of the state published when
    the sample arrived (which predicts over the latency and the arrival delay).
    """
    flt = FusionFilter(config)
    if revised:
        flt.revised_states = {}
    fix_log: list[Measurement] = []
    flt.fix_log = fix_log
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
    fix_meas: list[Measurement | None] = [None] * tg.size
    for _, kind, i in events:
        if kind == 0:
            s = flt.add_imu(float(ti[i]), gy[i], fb[i])
            if s is not None:
                rows.append(s)
        elif kind == 1:
            if flt.add_gps_fix(
                float(tg[i]),
                float(la[i]),
                float(lo[i]),
                float(al[i]),
                None if cov is None else cov[i],
                int(st[i]),
            ):
                fix_meas[i] = fix_log[-1]
        else:
            assert tv is not None and vv is not None
            flt.add_gps_velocity(float(tv[i]), vv[i], None if cv is None else cv[i])
    if flt.revised_states is not None:
        flt.flush()
        rows = [flt.revised_states[t] for t in sorted(flt.revised_states)]
    # A fix still pending (after the last IMU sample) was not used.
    accepted = np.array([m is not None and m.accepted and m.t_m <= flt.nav.t for m in fix_meas], dtype=bool)

    def stack(name: str, shape: tuple[int, ...]) -> FloatArray:
        if not rows:
            return np.zeros((0, *shape))
        return np.array([getattr(r, name) for r in rows], dtype=np.float64)

    return CausalTrack(
        t_s=stack("t_s", ()),
        position_enu_m=stack("position_enu_m", (3,)),
        velocity_enu_mps=stack("velocity_enu_mps", (3,)),
        quaternion_xyzw=stack("quaternion_xyzw", (4,)),
        roll_rad=stack("roll_rad", ()),
        pitch_rad=stack("pitch_rad", ()),
        yaw_rad=stack("yaw_rad", ()),
        position_cov_m2=stack("position_cov_m2", (3, 3)),
        diagnostics=flt.diagnostics(),
        datum=flt.datum,
        velocity_cov_m2ps2=stack("velocity_cov_m2ps2", (3, 3)),
        accel_body_mps2=stack("accel_body_mps2", (3,)),
        angular_velocity_radps=stack("angular_velocity_radps", (3,)),
        accel_bias_mps2=stack("accel_bias_mps2", (3,)),
        gyro_bias_radps=stack("gyro_bias_radps", (3,)),
        gps_accepted=accepted,
        gravity_mps2=flt.gravity_mps2,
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
