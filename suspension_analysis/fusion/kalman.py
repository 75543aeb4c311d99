"""Linear Kalman filter fusing ENU acceleration with GPS position/velocity, and its RTS smoother.

State (12,): ``x = [p_enu (3) m, v_enu (3) m/s, b_acc (3) m/s^2, eps (3) rad]``: the accelerometer
bias in the body frame (the sensor's own frame: it rotates with the car, which is what makes it
separable from a tilt error on a circuit) and ``eps``, the small world-frame rotation error of the
attitude from :mod:`attitude` (true ``R = exp([eps]x) R_est``). Driven at the IMU rate by the
measured ENU acceleration ``a = R_est f - g e_up``; the true one is
``a - R b + eps x f_enu = a - R b - [f_enu]x eps`` (``f_enu = R_est f``), so::

    p_k = p + v dt + dt^2/2 (a - R b - [f]x eps)     F = [[I, dt I, -dt^2/2 R, -dt^2/2 [f]x],
    v_k = v + dt (a - R b - [f]x eps)                     [0,    I,    -dt R ,    -dt [f]x  ],
    b_k = b,  eps_k = eps   (random walks)                [0,    0,      I   ,       0      ],
                                                          [0,    0,      0   ,       I      ]]

This is the loosely coupled INS error model: a tilt error shows as a world-fixed horizontal
acceleration error (g times it), a heading error as one proportional to the horizontal acceleration;
both are observed through the GPS in the turns and braking zones, so the filter both removes their
effect on the velocity and estimates the attitude's residual error. Process noise: continuous white
acceleration (PSD ``S_a``) on p/v, random walks (PSDs ``S_b``, ``S_eps``) on bias and attitude error.
The filter itself is filterpy's ``KalmanFilter`` (Joseph-form update).

GPS measurements carry their measurement time (stamp minus the configured latency). Each is
attached to the first IMU step ``k`` at or after that time and mapped to it by the velocity:
``p(t_m) = p_k + (t_m - t_k) v_k`` (|t_m - t_k| < one IMU period), so no IMU-period quantisation
error (5 ms at 80 m/s is 0.4 m). A measurement older than the newest step (latency) rewinds the
filter to its step and re-runs the buffered steps after it: exact, and cheap for latencies of a
few IMU periods to a second.

Innovation gate: a measurement is rejected when its squared Mahalanobis distance
``y^T S^-1 y`` exceeds ``gate_chi2`` (chi-square quantile), except after ``max_consecutive_rejections``
in a row, when the next one is accepted so that a filter that has lost the track re-converges.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray

from suspension_analysis.fusion.errors import FusionError

FloatArray = NDArray[np.float64]

DIM_X = 12
_I3 = np.eye(3)
_ONE = np.ones((1, 1))  # the control input enters as B u with B = the per-step input vector


@dataclass(frozen=True)
class FilterConfig:
    """Noise model and gates of the navigation Kalman filter (SI units throughout).

    Attributes:
        accel_noise_mps2_rthz: white acceleration noise density on p/v (sensor noise plus the
            attitude error projected onto the acceleration), m/s^2/sqrt(Hz).
        accel_bias_walk_mps3_rthz: random-walk density of the accelerometer bias, m/s^3/sqrt(Hz).
        attitude_walk_rad_rts: random-walk density of the attitude error ``eps``, rad/sqrt(s) (how
            fast the complementary filter's error wanders).
        initial_tilt_sigma_rad, initial_heading_sigma_rad: 1-sigma of the initial attitude error.
        gps_sigma_h_m, gps_sigma_v_m: 1-sigma horizontal/vertical GPS position noise used when a
            fix carries no covariance, m.
        gps_vel_sigma_mps: 1-sigma GPS velocity noise per axis when none is given, m/s.
        min_sigma_m, min_vel_sigma_mps: floors added to any given covariance (keeps S invertible).
        gate_chi2: squared Mahalanobis distance above which a measurement is rejected (3 dof:
            16.27 = 99.9 %, 21.11 = 99.99 %).
        max_consecutive_rejections: after this many rejections in a row the next one is accepted.
        initial_position_sigma_m, initial_velocity_sigma_mps, initial_bias_sigma_mps2: 1-sigma of
            the initial state.
        history_s: how far back (s) a late measurement may rewind the filter (live use).
    """

    accel_noise_mps2_rthz: float = 0.08
    accel_bias_walk_mps3_rthz: float = 0.002
    attitude_walk_rad_rts: float = 0.0005
    initial_tilt_sigma_rad: float = 0.02
    initial_heading_sigma_rad: float = 0.03
    gps_sigma_h_m: float = 1.0
    gps_sigma_v_m: float = 2.0
    gps_vel_sigma_mps: float = 0.1
    min_sigma_m: float = 0.01
    min_vel_sigma_mps: float = 0.005
    gate_chi2: float = 21.11
    max_consecutive_rejections: int = 20
    initial_position_sigma_m: float = 10.0
    initial_velocity_sigma_mps: float = 30.0
    initial_bias_sigma_mps2: float = 0.3
    history_s: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "accel_noise_mps2_rthz",
            "gps_sigma_h_m",
            "gps_sigma_v_m",
            "gps_vel_sigma_mps",
            "gate_chi2",
            "initial_position_sigma_m",
            "initial_velocity_sigma_mps",
            "initial_bias_sigma_mps2",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise FusionError(f"FilterConfig.{name} must be finite and > 0, got {value}")
        if not (self.accel_bias_walk_mps3_rthz >= 0.0 and self.history_s >= 0.0):
            raise FusionError("FilterConfig: bias walk and history must be >= 0")
        if self.max_consecutive_rejections < 1:
            raise FusionError("FilterConfig.max_consecutive_rejections must be >= 1")


def transition(dt: float | FloatArray, rot: FloatArray, f_enu: FloatArray) -> FloatArray:
    """State transition F (12, 12) for one step, or (N, 12, 12) for arrays of dt (N,), R (N, 3, 3)
    body -> ENU and specific force in ENU ``f_enu = R f`` (N, 3), m/s^2."""
    dt_a = np.asarray(dt, dtype=np.float64)
    r = np.asarray(rot, dtype=np.float64)
    fe = np.asarray(f_enu, dtype=np.float64)
    shape = dt_a.shape
    f = np.broadcast_to(np.eye(DIM_X), shape + (DIM_X, DIM_X)).copy()
    d = dt_a[..., None, None]
    # Skew matrix [f]x so that [f]x eps = f x eps.
    sk = np.zeros(shape + (3, 3))
    sk[..., 0, 1], sk[..., 0, 2], sk[..., 1, 2] = -fe[..., 2], fe[..., 1], -fe[..., 0]
    sk[..., 1, 0], sk[..., 2, 0], sk[..., 2, 1] = fe[..., 2], -fe[..., 1], fe[..., 0]
    f[..., 0:3, 3:6] = d * _I3
    f[..., 0:3, 6:9] = -0.5 * d * d * r
    f[..., 3:6, 6:9] = -d * r
    f[..., 0:3, 9:12] = -0.5 * d * d * sk
    f[..., 3:6, 9:12] = -d * sk
    return f


def process_noise(dt: float, config: FilterConfig) -> FloatArray:
    """Process noise Q (9, 9) over ``dt`` s: white-noise acceleration on p/v, random walk on the bias."""
    s_a = config.accel_noise_mps2_rthz**2
    s_b = config.accel_bias_walk_mps3_rthz**2
    q = np.zeros((DIM_X, DIM_X))
    # Integral of the white-noise-acceleration model over dt (per axis):
    # [[dt^3/3, dt^2/2], [dt^2/2, dt]] * S_a.
    q[0:3, 0:3] = s_a * dt**3 / 3.0 * _I3
    q[0:3, 3:6] = q[3:6, 0:3] = s_a * dt**2 / 2.0 * _I3
    q[3:6, 3:6] = s_a * dt * _I3
    q[6:9, 6:9] = s_b * dt * _I3
    q[9:12, 9:12] = config.attitude_walk_rad_rts**2 * dt * _I3
    return q


@dataclass
class Measurement:
    """A GPS measurement handed to the filter; ``accepted`` tells, once applied, whether it passed
    the gate."""

    kind: str  # "pos" or "vel"
    t_m: float
    z: FloatArray  # (3,) already corrected for the lever arm
    cov: FloatArray  # (3, 3)
    accepted: bool = False


@dataclass
class _Step:
    t: float
    f: FloatArray
    q: FloatArray
    bu: FloatArray
    x: FloatArray
    p: FloatArray
    meas: list[Measurement] = field(default_factory=list)


@dataclass
class FilterCounters:
    """Counts of what the navigation filter did with its measurements."""

    position_accepted: int = 0
    position_rejected: int = 0
    velocity_accepted: int = 0
    velocity_rejected: int = 0
    too_late: int = 0
    forced_accepts: int = 0
    consecutive_rejections: int = 0


class NavigationFilter:
    """Stateful forward filter; :meth:`predict` per IMU sample, ``update_*`` per GPS message.

    Used by both doors: the live node calls it message by message (late GPS messages rewind), the
    offline path feeds a whole session in measurement-time order and records priors/posteriors for
    the RTS smoother (``record=True``).
    """

    def __init__(self, config: FilterConfig | None = None, *, record: bool = False) -> None:
        self.config = config or FilterConfig()
        self.kf = KalmanFilter(dim_x=DIM_X, dim_z=3)
        self.initialised = False
        self.t = float("nan")
        self.counters = FilterCounters()
        self._history: deque[_Step] = deque()
        self._pending: list[Measurement] = []
        self.record = record
        self.rec_t: list[float] = []
        self.rec_x_prior: list[FloatArray] = []
        self.rec_p_prior: list[FloatArray] = []
        self.rec_x: list[FloatArray] = []
        self.rec_p: list[FloatArray] = []

    # ------------------------------------------------------------------ state
    def initialise(
        self,
        t: float,
        position_m: FloatArray,
        velocity_mps: FloatArray | None = None,
        position_cov: FloatArray | None = None,
        velocity_cov: FloatArray | None = None,
        accel_bias_mps2: FloatArray | None = None,
    ) -> None:
        """Start the filter at time ``t`` s from a position (3,) m ENU and optionally a velocity (3,) m/s."""
        c = self.config
        x = np.zeros((DIM_X, 1))
        x[0:3, 0] = position_m
        if velocity_mps is not None:
            x[3:6, 0] = velocity_mps
        if accel_bias_mps2 is not None:
            x[6:9, 0] = accel_bias_mps2
        p = np.zeros((DIM_X, DIM_X))
        p[0:3, 0:3] = position_cov if position_cov is not None else c.initial_position_sigma_m**2 * _I3
        p[3:6, 3:6] = velocity_cov if velocity_cov is not None else c.initial_velocity_sigma_mps**2 * _I3
        p[6:9, 6:9] = c.initial_bias_sigma_mps2**2 * _I3
        p[9:12, 9:12] = np.diag(
            [c.initial_tilt_sigma_rad**2, c.initial_tilt_sigma_rad**2, c.initial_heading_sigma_rad**2]
        )
        self.kf.x = x
        self.kf.P = p
        self.t = float(t)
        self.initialised = True
        self._history.clear()
        self._history.append(
            _Step(self.t, np.eye(DIM_X), np.zeros((DIM_X, DIM_X)), np.zeros((DIM_X, 1)), x.copy(), p.copy())
        )
        if self.record:
            self._record(self.t, x, p, x, p)

    @property
    def x(self) -> FloatArray:
        """Current state (12,): p (m), v (m/s) ENU, accelerometer bias (m/s^2) body, attitude error (rad)."""
        return np.asarray(self.kf.x[:, 0], dtype=np.float64).copy()

    @property
    def P(self) -> FloatArray:  # noqa: N802 - the usual name of the covariance
        """Current state covariance (12, 12)."""
        return np.asarray(self.kf.P, dtype=np.float64).copy()

    def shift_state(self, start: int, delta: FloatArray) -> None:
        """Add ``delta`` to the state components ``start:start+len(delta)`` now and in the rewind
        history (an error-state reset after the caller moved the nominal by ``-delta``)."""
        d = np.asarray(delta, dtype=np.float64).reshape(-1, 1)
        sl = slice(start, start + d.shape[0])
        x = self.kf.x.copy()
        x[sl] += d
        self.kf.x = x
        for step in self._history:
            sx = step.x.copy()
            sx[sl] += d
            step.x = sx

    def _record(self, t: float, xp: FloatArray, pp: FloatArray, x: FloatArray, p: FloatArray) -> None:
        # filterpy's predict/update assign new arrays to kf.x and kf.P (never modify them in place),
        # so keeping references is safe and saves two 9x9 copies per step.
        self.rec_t.append(t)
        self.rec_x_prior.append(xp[:, 0])
        self.rec_p_prior.append(pp)
        self.rec_x.append(x[:, 0])
        self.rec_p.append(p)

    # --------------------------------------------------------------- predict
    def predict(
        self,
        t: float,
        accel_enu_mps2: FloatArray,
        rot_body_to_enu: FloatArray,
        f: FloatArray | None = None,
        q: FloatArray | None = None,
        gravity_mps2: float = 9.80665,
    ) -> None:
        """Propagate to IMU stamp ``t`` s with the mean ENU acceleration (3,) m/s^2 over the step and
        the attitude (3, 3) body -> ENU (multiplies the body-frame bias). Applies pending measurements
        whose time falls at or before ``t``. ``f``/``q`` may be passed precomputed (offline, batched);
        ``gravity_mps2`` turns the acceleration back into the specific force for the attitude-error
        coupling."""
        if not self.initialised:
            raise FusionError("NavigationFilter.predict called before initialise")
        dt = float(t) - self.t
        if not dt > 0.0:
            raise FusionError(f"NavigationFilter.predict: non-increasing time {t} after {self.t}")
        if f is None:
            f_enu = np.asarray(accel_enu_mps2, dtype=np.float64) + np.array([0.0, 0.0, gravity_mps2])
            f = transition(dt, rot_body_to_enu, f_enu)
        if q is None:
            q = process_noise(dt, self.config)
        bu = np.empty((DIM_X, 1))
        bu[0:3, 0] = 0.5 * dt * dt * accel_enu_mps2
        bu[3:6, 0] = dt * accel_enu_mps2
        bu[6:12, 0] = 0.0
        self.t = float(t)
        if self.record:
            # Offline: measurements come in time order, no rewinding, so no history is kept.
            kf = self.kf
            kf.predict(u=_ONE, B=bu, F=f, Q=q)
            xp, pp = kf.x, kf.P
            if self._pending:
                self._apply_due(None)
            self._record(self.t, xp, pp, kf.x, kf.P)
            return
        step = _Step(float(t), f, q, bu, np.zeros((DIM_X, 1)), np.zeros((DIM_X, DIM_X)))
        self._propagate(step)
        if self._pending:
            self._apply_due(step)
        step.x, step.p = self.kf.x.copy(), self.kf.P.copy()
        self._history.append(step)
        while len(self._history) > 2 and self._history[1].t < self.t - self.config.history_s:
            self._history.popleft()

    def _apply_due(self, step: _Step | None) -> None:
        """Apply the pending measurements whose time is at or before the current step."""
        due = [m for m in self._pending if m.t_m <= self.t]
        self._pending = [m for m in self._pending if m.t_m > self.t]
        for m in due:
            self._apply(step, m)

    def _propagate(self, step: _Step) -> None:
        self.kf.predict(u=_ONE, B=step.bu, F=step.f, Q=step.q)

    # ---------------------------------------------------------------- update
    def _apply(self, step: _Step | None, m: Measurement, *, replay: bool = False) -> bool:
        """Gate and apply measurement ``m`` to the current state (at ``self.t`` = ``step.t``); the
        measurement is remembered in ``step`` for replays after a rewind (live use only)."""
        c = self.config
        h = np.zeros((3, DIM_X))
        if m.kind == "pos":
            h[:, 0:3] = _I3
            h[:, 3:6] = (m.t_m - (self.t if step is None else step.t)) * _I3
        else:
            h[:, 3:6] = _I3
        z = m.z.reshape(3, 1)
        if replay:
            if m.accepted:
                self.kf.update(z, R=m.cov, H=h)
            return m.accepted
        y = z - h @ self.kf.x
        s = h @ self.kf.P @ h.T + m.cov
        try:
            d2 = float((y.T @ np.linalg.solve(s, y))[0, 0])
        except np.linalg.LinAlgError:
            d2 = float("inf")
        cnt = self.counters
        accept = d2 <= c.gate_chi2
        if not accept and cnt.consecutive_rejections >= c.max_consecutive_rejections and np.isfinite(d2):
            accept = True
            cnt.forced_accepts += 1
        if accept:
            self.kf.update(z, R=m.cov, H=h)
            cnt.consecutive_rejections = 0
        else:
            cnt.consecutive_rejections += 1
        if m.kind == "pos":
            cnt.position_accepted += int(accept)
            cnt.position_rejected += int(not accept)
        else:
            cnt.velocity_accepted += int(accept)
            cnt.velocity_rejected += int(not accept)
        m.accepted = accept
        if step is not None:
            step.meas.append(m)
        return accept

    def _submit(self, m: Measurement) -> None:
        if not self.initialised:
            raise FusionError("NavigationFilter: measurement before initialise")
        if m.t_m > self.t:
            self._pending.append(m)
            return
        hist = self._history
        if self.record or len(hist) < 2 or m.t_m <= hist[0].t:
            self.counters.too_late += 1
            return
        last = hist[-1]
        if m.t_m > hist[-2].t:
            # Belongs to the newest step: apply in place.
            self._apply(last, m)
            last.x, last.p = self.kf.x.copy(), self.kf.P.copy()
            return
        # Late measurement: rewind to the first step at or after t_m and re-run the later steps.
        times = np.fromiter((s.t for s in hist), dtype=np.float64, count=len(hist))
        j = int(np.searchsorted(times, m.t_m, side="left"))
        self.kf.x, self.kf.P = hist[j - 1].x.copy(), hist[j - 1].p.copy()
        for i in range(j, len(hist)):
            s = hist[i]
            self._propagate(s)
            for old in s.meas:
                self._apply(s, old, replay=True)
            if i == j:
                self._apply(s, m)
            s.x, s.p = self.kf.x.copy(), self.kf.P.copy()

    def update_position(
        self, t_meas: float, position_m: FloatArray, cov_m2: FloatArray | None = None
    ) -> Measurement:
        """GPS position (3,) m ENU of the body origin at measurement time ``t_meas`` s.

        ``cov_m2`` (3, 3) ENU covariance; ``None`` or non-finite uses the configured defaults.
        """
        c = self.config
        default = np.diag([c.gps_sigma_h_m**2, c.gps_sigma_h_m**2, c.gps_sigma_v_m**2])
        cov = _clean_cov(cov_m2, default, c.min_sigma_m)
        m = Measurement("pos", float(t_meas), np.asarray(position_m, dtype=np.float64), cov)
        self._submit(m)
        return m

    def update_velocity(
        self, t_meas: float, velocity_mps: FloatArray, cov_m2ps2: FloatArray | None = None
    ) -> Measurement:
        """GPS velocity (3,) m/s ENU of the body origin at ``t_meas`` s; ``cov`` (3, 3) or ``None``."""
        c = self.config
        cov = _clean_cov(cov_m2ps2, c.gps_vel_sigma_mps**2 * _I3, c.min_vel_sigma_mps)
        m = Measurement("vel", float(t_meas), np.asarray(velocity_mps, dtype=np.float64), cov)
        self._submit(m)
        return m


def _clean_cov(cov: FloatArray | None, default: FloatArray, floor_sigma: float) -> FloatArray:
    """Symmetrised covariance with ``floor_sigma^2`` added; ``default`` if missing, non-finite or not PSD."""
    if cov is None:
        return default
    c = np.asarray(cov, dtype=np.float64).reshape(3, 3)
    if not np.all(np.isfinite(c)) or np.any(np.diag(c) <= 0.0):
        return default
    c = 0.5 * (c + c.T)
    if np.min(np.linalg.eigvalsh(c)) < 0.0:
        return default
    return c + floor_sigma**2 * _I3


def rts_smooth(
    x: FloatArray, p: FloatArray, x_prior: FloatArray, p_prior: FloatArray, f: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Rauch-Tung-Striebel smoother over a recorded forward pass.

    Args:
        x, p: filtered states (N, n) and covariances (N, n, n) after the updates of each step.
        x_prior, p_prior: predicted states/covariances of each step before its updates
            (entry k is the prediction from k-1 to k; entry 0 is unused).
        f: transitions (N, n, n), entry k from k-1 to k.

    Returns:
        Smoothed states (N, n) and covariances (N, n, n).

    ``C_k = P_k F_{k+1}^T P_{k+1|k}^{-1}``,
    ``x^s_k = x_k + C_k (x^s_{k+1} - x_{k+1|k})``, ``P^s_k = P_k + C_k (P^s_{k+1} - P_{k+1|k}) C_k^T``.
    Written here rather than calling filterpy's ``rts_smoother`` because that one re-predicts
    ``F x_k`` without the control input (the acceleration that drives this filter) and would be wrong;
    using the recorded priors is exact. All gains are computed in one batched solve; only the
    recursion itself is a loop.
    """
    n = x.shape[0]
    xs = x.copy()
    ps = p.copy()
    if n < 2:
        return xs, ps
    # C_k^T = P_{k+1|k}^{-1} F_{k+1} P_k  (P symmetric), batched.
    ct = np.linalg.solve(p_prior[1:], f[1:] @ p[:-1])
    c = np.swapaxes(ct, 1, 2)
    for k in range(n - 2, -1, -1):
        ck = c[k]
        xs[k] = x[k] + ck @ (xs[k + 1] - x_prior[k + 1])
        ps[k] = p[k] + ck @ (ps[k + 1] - p_prior[k + 1]) @ ct[k]
    ps = 0.5 * (ps + np.swapaxes(ps, 1, 2))
    return xs, ps
