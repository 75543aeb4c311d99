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
The filter itself is filterpy's ``KalmanFilter`` (Joseph-form update) in :class:`NavigationFilter` (the live
node); the offline door runs the same filter at the GPS rate as a tight numpy loop (:func:`filter_knots`,
where filterpy's per-call overhead would dominate).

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

import gc
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension_analysis.fusion.attitude import segment_sums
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
        offline_max_knot_s: longest interval between two epochs of the offline filter, which runs at
            the GPS rate (:func:`filter_knots`); outages get an epoch this often, s.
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
    offline_max_knot_s: float = 0.1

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
        if not (np.isfinite(self.offline_max_knot_s) and self.offline_max_knot_s > 0.0):
            raise FusionError(f"FilterConfig.offline_max_knot_s must be > 0, got {self.offline_max_knot_s}")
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
        from filterpy.kalman import KalmanFilter  # imported here: node start-up time, issue 8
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
        cov = clean_measurement_cov(cov_m2, default, c.min_sigma_m)
        m = Measurement("pos", float(t_meas), np.asarray(position_m, dtype=np.float64), cov)
        self._submit(m)
        return m

    def update_velocity(
        self, t_meas: float, velocity_mps: FloatArray, cov_m2ps2: FloatArray | None = None
    ) -> Measurement:
        """GPS velocity (3,) m/s ENU of the body origin at ``t_meas`` s; ``cov`` (3, 3) or ``None``."""
        c = self.config
        cov = clean_measurement_cov(cov_m2ps2, c.gps_vel_sigma_mps**2 * _I3, c.min_vel_sigma_mps)
        m = Measurement("vel", float(t_meas), np.asarray(velocity_mps, dtype=np.float64), cov)
        self._submit(m)
        return m


def clean_measurement_cov(cov: ArrayLike | None, default: FloatArray, floor_sigma: float) -> FloatArray:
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
    using the recorded priors is exact. All gains are computed in one batched inverse; only the
    recursion itself is a loop.
    """
    xs, ps, _ = rts_smooth_adjoint(x, p, x_prior, p_prior, f)
    return xs, ps


def rts_smooth_adjoint(
    x: FloatArray, p: FloatArray, x_prior: FloatArray, p_prior: FloatArray, f: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`rts_smooth`, plus the RTS adjoint ``lambda_k = P_{k|k-1}^-1 (x^s_k - x_{k|k-1})`` (N-1, n) for
    k = 1..N-1 (the smoothed process noise of the interval ending at k is ``Q Phi^T lambda_k``). The
    batched inverse of the priors serves both the gains and the adjoint (one LU per prior instead of two
    solves; the priors are covariances of a well-conditioned filter, test_fusion_filter compares the
    gains with filterpy's)."""
    n = x.shape[0]
    if n < 2:
        return x.copy(), p.copy(), np.zeros((0, x.shape[1]))
    p_inv = np.linalg.inv(p_prior[1:])
    # C_k^T = P_{k+1|k}^{-1} F_{k+1} P_k  (P symmetric), batched.
    ct = p_inv @ (f[1:] @ p[:-1])
    c = np.swapaxes(ct, 1, 2)
    # The recursion on lists of row views (indexing a 3-D array per step costs more than the 12x12
    # products themselves); results collected in reverse and stacked once.
    xl, pl, xpl, ppl, cl, ctl = list(x), list(p), list(x_prior), list(p_prior), list(c), list(ct)
    x_next, p_next = xl[-1], pl[-1]
    xs_rev, ps_rev = [x_next], [p_next]
    for k in range(n - 2, -1, -1):
        ck = cl[k]
        x_next = xl[k] + ck @ (x_next - xpl[k + 1])
        p_next = pl[k] + ck @ (p_next - ppl[k + 1]) @ ctl[k]
        xs_rev.append(x_next)
        ps_rev.append(p_next)
    xs = np.array(xs_rev[::-1])
    ps = np.array(ps_rev[::-1])
    ps = 0.5 * (ps + np.swapaxes(ps, 1, 2))
    lam = np.einsum("kij,kj->ki", p_inv, xs[1:] - x_prior[1:])
    return xs, ps, np.asarray(lam, np.float64)


# ------------------------------------------------------------------ offline: filter at the GPS rate
#
# Between two GPS measurements the prediction is linear with known inputs, and the state model has
# a structure that makes the product of the per-IMU-step transitions closed-form: with
# theta = [b, eps] (constant but for its random walk) and G_l = [R_l, [f_l]x] (3, 6) the coupling of
# step l,
#
#   v_l = v_{l-1} + dt_l (a_l - G_l theta),   p_l = p_{l-1} + dt_l v_{l-1} + dt_l^2/2 (a_l - G_l theta),
#
# so over the steps l = s+1..e of an interval (T = t_e - t_s, c_l = dt_l^2/2 + dt_l (t_e - t_l)):
#
#   Phi = [[I, T I, -A_p], [0, I, -A_v], [0, 0, I]],  A_v = sum dt_l G_l,  A_p = sum c_l G_l,
#   u   = [sum c_l a_l, sum dt_l a_l, 0],
#   Q   = sum_l Phi_{e<-l} Q_l Phi_{e<-l}^T
#       = Q_pv(T)  (the white-acceleration model discretises exactly, so its pieces compose)
#         + sum_l dt_l M_l D M_l^T,  M_l = [-A_p(l); -A_v(l); I6], D = diag(S_b I3, S_eps I3),
#
# A(l) the same sums over the steps after l. All are segment sums over the IMU steps (vectorised),
# and the Kalman loop runs once per GPS epoch ("knot") instead of once per IMU sample: the same
# filter, to rounding (test_fusion_filter compares it with the per-step filter). The knots are the
# IMU steps carrying measurements, plus one every ``offline_max_knot_s`` through outages.
#
# The IMU-rate trajectory is reconstructed exactly: the forward (filtered) state between knots is the
# prediction from the last knot; the smoothed one integrates the same dynamics from the smoothed knot
# state with the smoothed process noise w_l = Q_l Phi_{e<-l}^T lambda_e, lambda_e =
# P_{e|s}^{-1} (x^s_e - x_{e|s}) (the RTS recursion over steps without a measurement, unrolled: it
# reproduces x^s_e at the next knot). The covariances at the IMU stamps are interpolated linearly
# in time between knots (at most ~0.1 s apart): the exact per-sample covariance would cost a 12x12
# product chain per sample, and these covariances only feed the odometry messages and the report's
# uncertainty, for which a 0.1 s interpolation of a smooth quantity is far inside its own accuracy.


@dataclass(frozen=True)
class StepModel:
    """Per-IMU-step inputs of the navigation model. Step l goes from sample l to l+1.

    Attributes:
        t: sample stamps (N,), s.
        dt: step lengths (N-1,), s.
        a: mean ENU acceleration over each step, gravity removed (N-1, 3), m/s^2.
        g: coupling G = [R, [f_enu]x] of the bias and attitude error (N-1, 3, 6) (R at the end sample).
    """

    t: FloatArray
    dt: FloatArray
    a: FloatArray
    g: FloatArray


def step_model(t: FloatArray, accel_enu: FloatArray, rot: FloatArray, gravity_mps2: float) -> StepModel:
    """:class:`StepModel` from stamps (N,), ENU acceleration (N, 3) m/s^2 and attitude (N, 3, 3),
    the same discretisation as :func:`transition` and :meth:`NavigationFilter.predict`."""
    a = 0.5 * (accel_enu[1:] + accel_enu[:-1])
    fe = a + np.array([0.0, 0.0, gravity_mps2])
    n = a.shape[0]
    g = np.empty((n, 3, 6))
    g[:, :, 0:3] = rot[1:]
    g[:, 0, 3], g[:, 0, 4], g[:, 0, 5] = 0.0, -fe[:, 2], fe[:, 1]
    g[:, 1, 3], g[:, 1, 4], g[:, 1, 5] = fe[:, 2], 0.0, -fe[:, 0]
    g[:, 2, 3], g[:, 2, 4], g[:, 2, 5] = -fe[:, 1], fe[:, 0], 0.0
    return StepModel(t, np.diff(t), a, g)


def _segments_of(knots: NDArray[np.intp], n_steps: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Interval index of every step (N-1,) and the first step of each interval (K-1,)."""
    seg = np.repeat(np.arange(knots.size - 1), np.diff(knots))
    return seg, knots[:-1]


def _seg_cumsum(x: FloatArray, starts: NDArray[np.intp], seg: NDArray[np.intp]) -> FloatArray:
    """Inclusive cumulative sum of x (M, ...) restarting at every segment start."""
    c = np.cumsum(x, axis=0)
    off = np.zeros((starts.size,) + x.shape[1:])
    off[1:] = c[starts[1:] - 1]
    return np.asarray(c - off[seg])


def _knot_chunks(knots: NDArray[np.intp], chunk_steps: int) -> list[tuple[int, int]]:
    """Ranges (i0, i1) of intervals (knot i0 to knot i1) of about ``chunk_steps`` IMU steps each, at
    least one interval each, covering all intervals: the per-step arrays of one range stay small
    (cache, and no page-faulted temporaries of a whole session: time linear in the session length)."""
    k = knots.size - 1
    out: list[tuple[int, int]] = []
    i0 = 0
    while i0 < k:
        i1 = int(np.searchsorted(knots, knots[i0] + chunk_steps, side="right")) - 1
        i1 = min(max(i1, i0 + 1), k)
        out.append((i0, i1))
        i0 = i1
    return out


def _sub_model(model: StepModel, s0: int, s1: int) -> StepModel:
    """The steps s0..s1-1 (samples s0..s1) of ``model``."""
    return StepModel(model.t[s0 : s1 + 1], model.dt[s0:s1], model.a[s0:s1], model.g[s0:s1])


def interval_models(
    model: StepModel, knots: NDArray[np.intp], config: FilterConfig, chunk_steps: int = 65536
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Transition (K-1, 12, 12), input (K-1, 12) and process noise (K-1, 12, 12) from each knot
    (sample index, increasing, first 0) to the next; see the comment above. Computed in chunks of
    about ``chunk_steps`` IMU steps (bounded memory on long sessions)."""
    k = knots.size - 1
    phi = np.broadcast_to(np.eye(DIM_X), (k, DIM_X, DIM_X)).copy()
    bu = np.zeros((k, DIM_X))
    q = np.zeros((k, DIM_X, DIM_X))
    s_a = config.accel_noise_mps2_rthz**2
    d = np.array([config.accel_bias_walk_mps3_rthz**2] * 3 + [config.attitude_walk_rad_rts**2] * 3)
    for i0, i1 in _knot_chunks(knots, chunk_steps):
        kn = knots[i0 : i1 + 1] - knots[i0]
        sl = slice(int(knots[i0]), int(knots[i1]))
        dt, a, g, t_end = model.dt[sl], model.a[sl], model.g[sl], model.t[sl.start + 1 : sl.stop + 1]
        seg, starts = _segments_of(kn, dt.size)
        te = model.t[knots[i0 + 1 : i1 + 1]]
        c = 0.5 * dt * dt + dt * (te[seg] - t_end)
        # Rows 0:3 the position coupling c_l G_l, rows 3:6 the velocity coupling dt_l G_l, in one
        # (n, 6, 6) array so that the interval sums and prefixes are one call each.
        cdg = np.empty((dt.size, 6, 6))
        np.multiply(c[:, None, None], g, out=cdg[:, 0:3])
        np.multiply(dt[:, None, None], g, out=cdg[:, 3:6])
        tot = segment_sums(cdg, starts)  # [A_p; A_v] per interval
        big_t = model.t[knots[i0 + 1 : i1 + 1]] - model.t[knots[i0:i1]]
        ph = phi[i0:i1]
        ph[:, 0:3, 3:6] = big_t[:, None, None] * _I3
        ph[:, 0:6, 6:12] = -tot
        bu[i0:i1, 0:3] = segment_sums(a, starts, c)
        bu[i0:i1, 3:6] = segment_sums(a, starts, dt)
        # Sums over the steps after each step, within its interval: interval total - inclusive
        # prefix, the prefix a running sum restarted per interval (global cumsum minus its value
        # before the interval's first step, folded into the total).
        csum = np.cumsum(cdg, axis=0)
        base = tot.copy()
        base[1:] += csum[starts[1:] - 1]
        m = base[seg]
        m -= csum
        md = m * (dt[:, None, None] * d[None, None, :])
        qq = q[i0:i1]
        qq[:, 0:6, 0:6] = segment_sums(md @ np.swapaxes(m, 1, 2), starts)
        qq[:, 0:6, 6:12] = -segment_sums(md, starts)
        qq[:, 6:12, 0:6] = np.swapaxes(qq[:, 0:6, 6:12], 1, 2)
        tt = big_t[:, None, None]
        qq[:, 0:3, 0:3] += s_a * tt**3 / 3.0 * _I3
        qq[:, 0:3, 3:6] += s_a * tt**2 / 2.0 * _I3
        qq[:, 3:6, 0:3] += s_a * tt**2 / 2.0 * _I3
        qq[:, 3:6, 3:6] += s_a * tt * _I3
        qq[:, 6:12, 6:12] += tt * np.diag(d)
    return phi, bu, q


def propagate_steps(
    model: StepModel,
    knots: NDArray[np.intp],
    x_start: FloatArray,
    noise: FloatArray | None = None,
    chunk_steps: int = 65536,
) -> FloatArray:
    """States (N, 12) at every sample: from ``x_start`` (K-1, 12) at each knot, the model integrated
    over the steps to the next knot, with the process noise ``noise`` (N-1, 12) (the smoothed
    estimate of w_l, entering at the end of step l) or none (prediction). Sample 0 is x_start[0];
    a knot sample gets the value propagated from the previous knot. The intervals are independent:
    computed in ranges of about ``chunk_steps`` IMU steps (:func:`_knot_chunks`)."""
    out = np.empty((model.dt.size + 1, DIM_X))
    out[0] = x_start[0]
    for i0, i1 in _knot_chunks(knots, chunk_steps):
        s0, s1 = int(knots[i0]), int(knots[i1])
        sub = _sub_model(model, s0, s1)
        w = None if noise is None else noise[s0:s1]
        out[s0 + 1 : s1 + 1] = _propagate_range(sub, knots[i0 : i1 + 1] - s0, x_start[i0:i1], w)
    return out


def _propagate_range(
    model: StepModel, knots: NDArray[np.intp], x_start: FloatArray, noise: FloatArray | None
) -> FloatArray:
    """:func:`propagate_steps` over one range (knots rebased to its first sample): the states after
    each of its steps (n, 12)."""
    seg, starts = _segments_of(knots, model.dt.size)
    w = np.zeros((model.dt.size, DIM_X)) if noise is None else noise
    dt = model.dt[:, None]
    x0 = x_start[seg]
    theta_after = x0[:, 6:12] + _seg_cumsum(w[:, 6:12], starts, seg)
    theta_prev = theta_after - w[:, 6:12]
    acc = model.a - np.einsum("nij,nj->ni", model.g, theta_prev)
    dv = dt * acc + w[:, 3:6]
    v_after = x0[:, 3:6] + _seg_cumsum(dv, starts, seg)
    v_prev = v_after - dv
    dp = dt * v_prev + 0.5 * dt * dt * acc + w[:, 0:3]
    p_after = x0[:, 0:3] + _seg_cumsum(dp, starts, seg)
    out = np.empty((model.dt.size, DIM_X))
    out[:, 0:3], out[:, 3:6], out[:, 6:12] = p_after, v_after, theta_after
    return out


def smoothed_noise(
    model: StepModel, knots: NDArray[np.intp], lam: FloatArray, config: FilterConfig, chunk_steps: int = 65536
) -> FloatArray:
    """Smoothed process noise w_l = Q_l Phi_{e<-l}^T lambda_e (N-1, 12) of every step, lambda_e
    (K-1, 12) the RTS adjoint at the end knot of each interval (see the comment above); in ranges
    of about ``chunk_steps`` IMU steps as :func:`propagate_steps`."""
    w = np.empty((model.dt.size, DIM_X))
    for i0, i1 in _knot_chunks(knots, chunk_steps):
        s0, s1 = int(knots[i0]), int(knots[i1])
        w[s0:s1] = _noise_range(_sub_model(model, s0, s1), knots[i0 : i1 + 1] - s0, lam[i0:i1], config)
    return w


def _noise_range(model: StepModel, knots: NDArray[np.intp], lam: FloatArray, config: FilterConfig) -> FloatArray:
    """:func:`smoothed_noise` over one range (knots rebased to its first sample)."""
    seg, starts = _segments_of(knots, model.dt.size)
    dt = model.dt
    t_end = model.t[1:]
    te = model.t[knots[1:]][seg]
    lp, lv, lth = lam[seg, 0:3], lam[seg, 3:6], lam[seg, 6:12]
    c = 0.5 * dt * dt + dt * (te - t_end)
    gt = np.swapaxes(model.g, 1, 2)
    h = np.einsum("nij,nj->ni", gt, c[:, None] * lp + dt[:, None] * lv)
    total = segment_sums(h, starts)
    # Phi_{e<-l}^T lambda: (l_p, (t_e - t_l) l_p + l_v, l_th - A_p(l)^T l_p - A_v(l)^T l_v).
    lth_l = lth - (total[seg] - _seg_cumsum(h, starts, seg))
    lv_l = (te - t_end)[:, None] * lp + lv
    s_a = config.accel_noise_mps2_rthz**2
    d = np.array([config.accel_bias_walk_mps3_rthz**2] * 3 + [config.attitude_walk_rad_rts**2] * 3)
    w = np.empty((dt.size, DIM_X))
    d1 = dt[:, None]
    w[:, 0:3] = s_a * (d1**3 / 3.0 * lp + d1**2 / 2.0 * lv_l)
    w[:, 3:6] = s_a * (d1**2 / 2.0 * lp + d1 * lv_l)
    w[:, 6:12] = d1 * d[None, :] * lth_l
    return w


def clean_covariances(cov: FloatArray, default: FloatArray, floor_sigma: float) -> FloatArray:
    """:func:`clean_measurement_cov` for a stack (M, 3, 3) at once (one batched eigenvalue call)."""
    c = np.asarray(cov, dtype=np.float64).reshape(-1, 3, 3)
    out = np.broadcast_to(default, c.shape).copy()
    diag_ok = np.all(np.isfinite(c), axis=(1, 2)) & np.all(np.diagonal(c, axis1=1, axis2=2) > 0.0, axis=1)
    if np.any(diag_ok):
        cs = 0.5 * (c[diag_ok] + np.swapaxes(c[diag_ok], 1, 2))
        psd = np.min(np.linalg.eigvalsh(cs), axis=1) >= 0.0
        idx = np.flatnonzero(diag_ok)[psd]
        out[idx] = cs[psd] + floor_sigma**2 * _I3
    return out


@dataclass
class KnotRun:
    """Record of :func:`filter_knots`: priors and posteriors (K, 12) / (K, 12, 12) at the knots
    (entry 0 = the initial state), and for each measurement whether the gate accepted it."""

    x_prior: FloatArray
    p_prior: FloatArray
    x_post: FloatArray
    p_post: FloatArray
    accepted: NDArray[np.bool_]
    counters: FilterCounters


def _inv3_sym(s: list[list[float]]) -> tuple[float, float, float, float, float, float]:
    """Inverse of a symmetric positive definite 3x3 matrix (nested lists, as ``ndarray.tolist``):
    its six distinct entries (00, 01, 02, 11, 12, 22), by the adjugate. Plain floats: called twice
    per GPS epoch, where ``np.linalg.inv`` costs ~10 us of call overhead for nine multiplications.
    Raises ZeroDivisionError when the determinant is 0 (not positive definite)."""
    a, b, c = s[0][0], 0.5 * (s[0][1] + s[1][0]), 0.5 * (s[0][2] + s[2][0])
    d, e, f = s[1][1], 0.5 * (s[1][2] + s[2][1]), s[2][2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not det > 0.0:
        raise ZeroDivisionError("innovation covariance not positive definite")
    r = 1.0 / det
    return c00 * r, c01 * r, c02 * r, (a * f - c * c) * r, (b * c - a * e) * r, (a * d - b * b) * r


def filter_knots(
    x0: FloatArray,
    p0: FloatArray,
    phi: FloatArray,
    bu: FloatArray,
    q: FloatArray,
    knot_t: FloatArray,
    meas_knot: NDArray[np.intp],
    meas_kind_pos: NDArray[np.bool_],
    meas_t: FloatArray,
    meas_z: FloatArray,
    meas_cov: FloatArray,
    config: FilterConfig,
) -> KnotRun:
    """The forward filter over the knots: predict with the interval models, then the measurements
    of that knot in their order (``meas_knot`` (M,) knot index of each, nondecreasing), each gated
    as :meth:`NavigationFilter._apply` (Mahalanobis test, forced accept after a run of rejections).

    This is the same filter as :class:`NavigationFilter` (filterpy's ``KalmanFilter``, which the live
    node runs), written out as a tight numpy loop because it is the hot path of the offline fusion
    (one iteration per GPS epoch: 36 000 on a one-hour session). filterpy's ``predict``/``update``
    validate and reshape their arguments and ``update`` computes and inverts S again after the gate
    did; here, per epoch, ``x = Phi x + u``, ``P = Phi P Phi^T + Q``, and per measurement (H selects
    p + (t_m - t_k) v or v; all H are built beforehand, vectorised)::

        S = H P H^T + R,  d2 = y^T S^-1 y (gate),  K = P H^T S^-1,  x += K y,  P -= K (P H^T)^T

    the last the symmetric form ``P - K S K^T`` of the update (equal to filterpy's Joseph form in
    exact arithmetic; P is re-symmetrised after each epoch, and the GPS noise keeps S well
    conditioned: the result equals the per-step filterpy filter to ~1e-12, test_fusion_filter). The
    3x3 inverse of S is written out in floats (:func:`_inv3_sym`)."""
    k = knot_t.size
    x, p = np.asarray(x0, dtype=np.float64).copy(), np.asarray(p0, dtype=np.float64).copy()
    xs_p: list[FloatArray] = [x]
    ps_p: list[FloatArray] = [p]
    xs: list[FloatArray] = [x]
    ps: list[FloatArray] = [p]
    accepted = np.zeros(meas_t.size, dtype=bool)
    cnt = FilterCounters()
    bounds = np.searchsorted(meas_knot, np.arange(k + 1), side="left").tolist()
    gate, max_rej = config.gate_chi2, config.max_consecutive_rejections
    kinds = meas_kind_pos.tolist()
    # Measurement matrices of all measurements at once: H = [I, (t_m - t_k) I, 0] (position at its
    # own time from the epoch's state) or [0, I, 0] (velocity).
    lag = np.where(meas_kind_pos, np.asarray(meas_t, dtype=np.float64) - knot_t[np.minimum(meas_knot, k - 1)], 0.0)
    hs = np.zeros((meas_t.size, 3, DIM_X))
    hs[:, :, 3:6] = _I3
    hs[meas_kind_pos, :, 0:3] = _I3
    hs[meas_kind_pos, :, 3:6] *= lag[meas_kind_pos, None, None]
    h_list = list(hs)
    ht_list = list(np.swapaxes(hs, 1, 2))
    zs = list(np.asarray(meas_z, dtype=np.float64))
    rs = list(np.asarray(meas_cov, dtype=np.float64))
    inf = float("inf")
    # Short-lived lists per measurement (tolist) would trigger the cyclic garbage collector, which
    # then re-scans everything alive; nothing here forms cycles, so it is paused for the loop.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for i in range(1, k):
            ph = phi[i - 1]
            x = ph @ x + bu[i - 1]
            p = ph @ p @ ph.T + q[i - 1]
            xs_p.append(x)
            ps_p.append(p)
            j0, j1 = bounds[i], bounds[i + 1]
            for j in range(j0, j1):
                h = h_list[j]
                pht = p @ ht_list[j]
                y = zs[j] - h @ x
                try:
                    i00, i01, i02, i11, i12, i22 = _inv3_sym((h @ pht + rs[j]).tolist())
                    y0, y1, y2 = y.tolist()
                    d2 = (
                        i00 * y0 * y0
                        + i11 * y1 * y1
                        + i22 * y2 * y2
                        + 2.0 * (i01 * y0 * y1 + i02 * y0 * y2 + i12 * y1 * y2)
                    )
                    if d2 != d2:
                        d2 = inf
                except ZeroDivisionError:
                    d2 = inf
                accept = d2 <= gate
                if not accept and cnt.consecutive_rejections >= max_rej and d2 < inf:
                    accept = True
                    cnt.forced_accepts += 1
                if accept:
                    gain = pht @ np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])
                    x = x + gain @ y
                    p = p - gain @ pht.T
                    cnt.consecutive_rejections = 0
                else:
                    cnt.consecutive_rejections += 1
                if kinds[j]:
                    cnt.position_accepted += int(accept)
                    cnt.position_rejected += int(not accept)
                else:
                    cnt.velocity_accepted += int(accept)
                    cnt.velocity_rejected += int(not accept)
                accepted[j] = accept
            if j1 > j0:
                p = 0.5 * (p + p.T)
            xs.append(x)
            ps.append(p)
    finally:
        if gc_was_enabled:
            gc.enable()
    return KnotRun(np.array(xs_p), np.array(ps_p), np.array(xs), np.array(ps), accepted, cnt)
