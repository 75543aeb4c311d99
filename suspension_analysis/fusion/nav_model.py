"""The navigation Kalman filter's model, written once: state, F, Q, H, the gate and the Joseph update.

Both filters that run it call these functions: the live ring-buffer filter
(:class:`~suspension_analysis.fusion.live_nav.LiveNavigationFilter`, one step per IMU sample) and
the offline filter at the GPS rate (:func:`~suspension_analysis.fusion.kalman.filter_knots`, whose
interval transitions are products of the per-step ones below, in closed form).

State (15,): ``x = [p_enu (3) m, v_enu (3) m/s, b_acc (3) m/s^2, eps (3) rad, beta (3) m]``: the
accelerometer bias in the body frame (the sensor's own frame: it rotates with the car, which is what
makes it separable from a tilt error on a circuit), ``eps``, the small world-frame rotation error of
the attitude (true ``R = exp([eps]x) R_est``), and ``beta``, the receiver's slowly varying position
error (ENU). Driven at the IMU rate by the measured ENU acceleration ``a = R_est f - g e_up``; the
true one is ``a - R b + eps x f_enu = a - R b - [f_enu]x eps`` (``f_enu = R_est f``). With the
coupling ``G = [R, [f_enu]x]`` (3, 6) of ``theta = [b, eps]`` and ``d = exp(-dt / tau)``::

    p_k = p + v dt + dt^2/2 (a - G theta)     F = [[I, dt I, -dt^2/2 G, 0  ],
    v_k = v + dt (a - G theta)                     [0,    I,    -dt G,   0  ],
    theta_k = theta   (random walks)               [0,    0,      I6,    0  ],
    beta_k = d beta   (Gauss-Markov)               [0,    0,      0,     d I]]

This is the loosely coupled INS error model: a tilt error shows as a world-fixed horizontal
acceleration error (g times it), a heading error as one proportional to the horizontal acceleration;
both are observed through the GPS in the turns and braking zones. Process noise: continuous white
acceleration (PSD ``S_a``) on p/v, random walks (PSDs ``S_b``, ``S_eps``) on bias and attitude error,
and on ``beta`` the exact first-order Gauss-Markov discretisation ``sigma^2 (1 - d^2)`` per axis
(steady 1-sigma ``sigma``: ``FilterConfig.gps_slow_error_sigma_*``, correlation time
``gps_slow_error_tau_s``).

Receiver error: most of it (multipath, atmosphere, orbits) varies over minutes; modelled white, the
filter would average it as independent noise and the fused position would follow it in full. A fix
measures ``p + beta`` (white noise R on top), the receiver's Doppler velocity ``v`` (independent of
``beta``): the variation of ``beta`` about its mean shows as the difference between the fixes and
the integrated velocity and is removed; only its mean over the session is unobservable (the model
is invariant to a constant translation of the fixes, which moves ``p`` and the mean of ``beta``
together). The filter's prior on ``beta`` (its steady sigma) keeps that mean in the reported
position covariance ``P_pp`` (:func:`reported_position_cov`): the covariance of ``p``, correlated
with ``beta``, holds what the GPS cannot tell apart.

A GPS measurement carries its measurement time ``t_m`` (stamp minus the configured latency) and is
applied at the first IMU step ``k`` at or after it, mapped to it by the velocity:
``p(t_m) = p_k + (t_m - t_k) v_k`` (|t_m - t_k| < one IMU period), so ``H = [I, (t_m - t_k) I, 0, I]``
for a position and ``[0, I, 0, 0]`` for a velocity: no IMU-period quantisation (5 ms at 80 m/s is
0.4 m).

Gate: a measurement is rejected when its squared Mahalanobis distance ``y^T S^-1 y`` exceeds
``gate_chi2`` (chi-square quantile), except after ``max_consecutive_rejections`` in a row, when the
next one with a finite distance is accepted so that a filter that has lost the track re-converges.
Update: Joseph form ``P <- (I - K H) P (I - K H)^T + K R K^T`` (symmetric and positive
semi-definite whatever the rounding in K).

Pure numpy and plain floats (imported by the live node: no scipy, no filterpy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension_analysis.fusion.errors import FusionError

FloatArray = NDArray[np.float64]

DIM_X = 15
# Slices of the state: position, velocity, accelerometer bias, attitude error, receiver position error.
POS, VEL, ACC_BIAS, ATT_ERR, GPS_BIAS = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
_I3 = np.eye(3)
_IX = np.eye(DIM_X)


@dataclass(frozen=True)
class FilterConfig:
    """Noise model and gates of the navigation Kalman filter (SI units throughout).

    Attributes:
        accel_noise_mps2_rthz: white acceleration noise density on p/v (sensor noise plus the
            attitude error projected onto the acceleration), m/s^2/sqrt(Hz).
        accel_bias_walk_mps3_rthz: random-walk density of the accelerometer bias, m/s^3/sqrt(Hz).
        attitude_walk_rad_rts: random-walk density of the attitude error ``eps``, rad/sqrt(s) (how
            fast the complementary filter's error wanders).
        tilt_walk_rad_rts: random-walk density of the tilt part (east, north) of ``eps``, rad/sqrt(s);
            ``None``: ``attitude_walk_rad_rts`` on all three axes.
        initial_tilt_sigma_rad, initial_heading_sigma_rad: 1-sigma of the initial attitude error.
        gps_sigma_h_m, gps_sigma_v_m: 1-sigma horizontal/vertical GPS position noise used when a
            fix carries no covariance, m.
        gps_vel_sigma_mps: 1-sigma GPS velocity noise per axis when none is given, m/s.
        min_sigma_m, min_vel_sigma_mps: floors added to any given covariance (keeps S invertible).
        gps_slow_error_sigma_h_m, gps_slow_error_sigma_v_m, gps_slow_error_tau_s: the receiver's
            slowly varying position error ``beta`` (first-order Gauss-Markov states of the filter):
            steady 1-sigma per horizontal axis and vertically, m (> 0), and correlation time, s.
            Defaults: the bundled receiver (``sim.sensors.GpsParams``: single-antenna dual-frequency
            SBAS data-logger class, 0.5 m east/north, twice that up, correlation time 120 s); set them
            from the receiver's specification (e.g. the synthetic sessions' ``SensorSpec.gps_bias_*``).
        gate_chi2: squared Mahalanobis distance above which a measurement is rejected (3 dof:
            16.27 = 99.9 %, 21.11 = 99.99 %).
        max_consecutive_rejections: after this many rejections in a row the next one is accepted.
        initial_position_sigma_m, initial_velocity_sigma_mps, initial_bias_sigma_mps2: 1-sigma of
            the initial state.
        history_s: how far back (s) a late measurement may rewind the filter (live use).
        offline_max_knot_s: longest interval between two epochs of the offline filter, which runs at
            the GPS rate (:func:`~suspension_analysis.fusion.kalman.filter_knots`); outages get an
            epoch this often, s.
    """

    accel_noise_mps2_rthz: float = 0.08
    accel_bias_walk_mps3_rthz: float = 0.002
    attitude_walk_rad_rts: float = 0.0005
    tilt_walk_rad_rts: float | None = None
    initial_tilt_sigma_rad: float = 0.02
    initial_heading_sigma_rad: float = 0.03
    gps_sigma_h_m: float = 1.0
    gps_sigma_v_m: float = 2.0
    gps_vel_sigma_mps: float = 0.1
    min_sigma_m: float = 0.01
    min_vel_sigma_mps: float = 0.005
    gps_slow_error_sigma_h_m: float = 0.5
    gps_slow_error_sigma_v_m: float = 1.0
    gps_slow_error_tau_s: float = 120.0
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
            "gps_slow_error_sigma_h_m",
            "gps_slow_error_sigma_v_m",
            "gps_slow_error_tau_s",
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
        if self.tilt_walk_rad_rts is not None and not self.tilt_walk_rad_rts >= 0.0:
            raise FusionError(f"FilterConfig.tilt_walk_rad_rts must be >= 0, got {self.tilt_walk_rad_rts}")
        if self.max_consecutive_rejections < 1:
            raise FusionError("FilterConfig.max_consecutive_rejections must be >= 1")


# ----------------------------------------------------------------------------------------- state
def initial_covariance(
    config: FilterConfig,
    position_cov: FloatArray | None = None,
    velocity_cov: FloatArray | None = None,
) -> FloatArray:
    """Initial P (15, 15): the given position/velocity covariances (3, 3) or the configured sigmas,
    the configured bias and attitude-error sigmas (tilt on east/north, heading on up), the receiver
    error's steady covariance (:func:`slow_error_cov`)."""
    c = config
    p = np.zeros((DIM_X, DIM_X))
    p[0:3, 0:3] = position_cov if position_cov is not None else c.initial_position_sigma_m**2 * _I3
    p[3:6, 3:6] = velocity_cov if velocity_cov is not None else c.initial_velocity_sigma_mps**2 * _I3
    p[6:9, 6:9] = c.initial_bias_sigma_mps2**2 * _I3
    p[9:12, 9:12] = np.diag([c.initial_tilt_sigma_rad**2, c.initial_tilt_sigma_rad**2, c.initial_heading_sigma_rad**2])
    p[12:15, 12:15] = slow_error_cov(c)
    return p


# ------------------------------------------------------------------------------------ prediction
# Generators of the cross product: [f]x = sum_i f_i E_i, as a (3, 9) map from f to the flattened [f]x.
_CROSS = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ]
)


def coupling(rot: FloatArray, f_enu: FloatArray) -> FloatArray:
    """Coupling ``G = [R, [f_enu]x]`` (..., 3, 6) of the bias and attitude error into the acceleration
    error, from the attitude R (..., 3, 3) body -> ENU and the specific force in ENU (..., 3), m/s^2
    (``[f]x eps = f x eps``)."""
    fe = np.asarray(f_enu, dtype=np.float64)
    skew = (fe @ _CROSS).reshape(fe.shape[:-1] + (3, 3))
    return np.concatenate((np.asarray(rot, dtype=np.float64), skew), axis=-1)


def gps_bias_decay(dt: FloatArray | float, config: FilterConfig) -> FloatArray:
    """Decay ``d = exp(-dt / tau)`` of the receiver error ``beta`` over ``dt`` s (a float or an array)."""
    return np.exp(-np.asarray(dt, dtype=np.float64) / config.gps_slow_error_tau_s)


def transition(dt: float, g: FloatArray, decay: float, out: FloatArray | None = None) -> FloatArray:
    """Transition F (15, 15) of one IMU step of ``dt`` s with the coupling ``g`` (3, 6) of
    :func:`coupling` and the receiver error's decay ``decay`` (:func:`gps_bias_decay`); written into
    ``out`` when given (the live ring slot)."""
    f = np.empty((DIM_X, DIM_X)) if out is None else out
    f[...] = _IX
    f[0, 3] = f[1, 4] = f[2, 5] = dt
    f[12, 12] = f[13, 13] = f[14, 14] = decay
    np.multiply(g, -0.5 * dt * dt, out=f[0:3, 6:12])
    np.multiply(g, -dt, out=f[3:6, 6:12])
    return f


def control_input(dt: float, accel_enu_mps2: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """Input ``b = [dt^2/2 a, dt a, 0]`` (15,) of one step (``x <- F x + b``) for the mean ENU
    acceleration ``a`` (3,) m/s^2 over the step; written into ``out`` when given."""
    b = np.empty(DIM_X) if out is None else out
    np.multiply(accel_enu_mps2, 0.5 * dt * dt, out=b[0:3])
    np.multiply(accel_enu_mps2, dt, out=b[3:6])
    b[6:] = 0.0
    return b


def walk_densities(config: FilterConfig) -> FloatArray:
    """Random-walk PSDs (6,) of ``theta = [b, eps]``: ``S_b`` (m/s^3)^2/Hz on the bias, ``S_eps``
    rad^2/s on the attitude error (the tilt axes east/north may have their own density)."""
    s_b = config.accel_bias_walk_mps3_rthz**2
    s_e = config.attitude_walk_rad_rts**2
    s_t = s_e if config.tilt_walk_rad_rts is None else config.tilt_walk_rad_rts**2
    return np.array([s_b, s_b, s_b, s_t, s_t, s_e])


def white_acceleration_noise(big_t: FloatArray | float, s_a: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-axis blocks of the white-acceleration model over ``T`` s (a float or an array): ``S_a T^3/3``
    (pp), ``S_a T^2/2`` (pv), ``S_a T`` (vv). It discretises exactly, so the blocks of consecutive
    steps compose."""
    return s_a * big_t**3 / 3.0, s_a * big_t**2 / 2.0, s_a * big_t  # type: ignore[return-value]


# Flat indices into a (15, 15) Q: the diagonal (p, v, theta, beta) and the p-v cross terms.
_Q_DIAG = np.arange(DIM_X) * (DIM_X + 1)
_Q_PV = np.concatenate([_Q_DIAG[0:3] + 3, _Q_DIAG[3:6] - 3])


def gps_bias_noise(dt: FloatArray | float, config: FilterConfig) -> FloatArray:
    """Process noise (..., 3) m^2 of the receiver error ``beta`` per axis over ``dt`` s (a float or an
    array): the exact Gauss-Markov discretisation ``sigma^2 (1 - exp(-2 dt / tau))``; it composes
    over consecutive steps (``d`` multiplies)."""
    d2 = gps_bias_decay(np.asarray(dt, dtype=np.float64)[..., None], config) ** 2
    return np.diag(slow_error_cov(config)) * (1.0 - d2)


def process_noise(dt: float, config: FilterConfig) -> FloatArray:
    """Process noise Q (15, 15) of one IMU step of ``dt`` s: white-noise acceleration on p/v, random
    walks on the bias and the attitude error, Gauss-Markov on the receiver error."""
    pp, pv, vv = white_acceleration_noise(dt, config.accel_noise_mps2_rthz**2)
    diag = np.empty(DIM_X)
    diag[0:3] = pp
    diag[3:6] = vv
    np.multiply(walk_densities(config), dt, out=diag[6:12])
    diag[12:15] = gps_bias_noise(dt, config)
    q = np.zeros(DIM_X * DIM_X)
    q[_Q_DIAG] = diag
    q[_Q_PV] = pv
    return q.reshape(DIM_X, DIM_X)


def predict(x: FloatArray, p: FloatArray, f: FloatArray, b: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``x <- F x + b``, ``P <- F P F^T + Q`` (15,), (15, 15)."""
    return f @ x + b, f @ p @ f.T + q


# ----------------------------------------------------------------------------------- measurement
@dataclass
class Measurement:
    """A GPS measurement handed to the filter; ``accepted`` tells, once applied, whether it passed
    the gate.

    Attributes:
        kind: ``"pos"`` (position of the body origin, m ENU) or ``"vel"`` (its velocity, m/s ENU).
        t_m: measurement time, s (stamp minus latency).
        z: value (3,), lever arm already removed.
        cov: covariance (3, 3), cleaned (:func:`clean_measurement_cov`).
    """

    kind: str
    t_m: float
    z: FloatArray
    cov: FloatArray
    accepted: bool = False


def measurement_matrices(is_pos: NDArray[np.bool_], lag_s: FloatArray) -> FloatArray:
    """H (M, 3, 15) per measurement: ``[I, lag I, 0, I]`` for a position (``lag = t_m - t_k`` s, the
    measurement time minus the stamp of the step it is applied at; the fix carries the receiver error
    ``beta``), ``[0, I, 0, 0]`` for a velocity."""
    pos = np.asarray(is_pos, dtype=bool)
    lag = np.asarray(lag_s, dtype=np.float64)
    hs = np.zeros((pos.size, 3, DIM_X))
    hs[:, :, 3:6] = _I3
    hs[pos, :, 0:3] = _I3
    hs[pos, :, 3:6] *= lag[pos, None, None]
    hs[pos, :, 12:15] = _I3
    return hs


def measurement_matrix(is_pos: bool, lag_s: float) -> FloatArray:
    """H (3, 15) of one measurement, as :func:`measurement_matrices`."""
    return measurement_matrices(np.array([is_pos]), np.array([lag_s]))[0]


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


def position_default_cov(config: FilterConfig) -> FloatArray:
    """GPS position covariance (3, 3) m^2 used when a fix carries none."""
    return np.diag([config.gps_sigma_h_m**2, config.gps_sigma_h_m**2, config.gps_sigma_v_m**2])


def slow_error_cov(config: FilterConfig) -> FloatArray:
    """Steady covariance (3, 3) m^2 of the receiver's slowly varying position error ``beta`` (its
    initial covariance in the filter)."""
    s_h, s_v = config.gps_slow_error_sigma_h_m, config.gps_slow_error_sigma_v_m
    return np.diag([s_h * s_h, s_h * s_h, s_v * s_v])


def reported_position_cov(p_pos: FloatArray, config: FilterConfig) -> FloatArray:
    """The position covariance to report, (3, 3) or (N, 3, 3) m^2: the filter's own ``P_pp``, which
    holds the receiver error's unobservable session mean through ``beta`` (see the module docstring)."""
    return np.asarray(p_pos, dtype=np.float64)


def velocity_default_cov(config: FilterConfig) -> FloatArray:
    """GPS velocity covariance (3, 3) (m/s)^2 used when a message carries none."""
    return config.gps_vel_sigma_mps**2 * _I3


# -------------------------------------------------------------------------------- gate and update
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


def inv3_sym(s: list[list[float]]) -> tuple[float, float, float, float, float, float]:
    """Inverse of a symmetric positive definite 3x3 matrix (nested lists, as ``ndarray.tolist``):
    its six distinct entries (00, 01, 02, 11, 12, 22), by the adjugate. Plain floats: called per GPS
    message, where ``np.linalg.inv`` costs ~10 us of call overhead for nine multiplications.
    Raises ZeroDivisionError when the determinant is not positive (not positive definite)."""
    a, b, c = s[0][0], 0.5 * (s[0][1] + s[1][0]), 0.5 * (s[0][2] + s[2][0])
    d, e, f = s[1][1], 0.5 * (s[1][2] + s[2][1]), s[2][2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not det > 0.0:
        raise ZeroDivisionError("innovation covariance not positive definite")
    r = 1.0 / det
    return c00 * r, c01 * r, c02 * r, (a * f - c * c) * r, (b * c - a * e) * r, (a * d - b * b) * r


def gate(d2: float, is_pos: bool, counters: FilterCounters, config: FilterConfig) -> bool:
    """Accept or reject a measurement of squared Mahalanobis distance ``d2`` (``inf`` when S is not
    positive definite): accepted when ``d2 <= gate_chi2``, or forced after
    ``max_consecutive_rejections`` rejections in a row when ``d2`` is finite. Counts the decision in
    ``counters`` (per kind, forced accepts, the current run of rejections)."""
    cnt = counters
    accept = d2 <= config.gate_chi2
    if not accept and cnt.consecutive_rejections >= config.max_consecutive_rejections and math.isfinite(d2):
        accept = True
        cnt.forced_accepts += 1
    cnt.consecutive_rejections = 0 if accept else cnt.consecutive_rejections + 1
    if is_pos:
        cnt.position_accepted += int(accept)
        cnt.position_rejected += int(not accept)
    else:
        cnt.velocity_accepted += int(accept)
        cnt.velocity_rejected += int(not accept)
    return accept


def apply_measurement(
    x: FloatArray,
    p: FloatArray,
    h: FloatArray,
    z: FloatArray,
    r: FloatArray,
    is_pos: bool,
    counters: FilterCounters,
    config: FilterConfig,
    accepted: bool | None = None,
) -> tuple[FloatArray, FloatArray, bool]:
    """Gate and apply one measurement ``z = H x + v``, ``v ~ N(0, R)`` (H (3, 15), z (3,), R (3, 3)) to
    the state (15,) and covariance (15, 15). ``accepted``: the decision is already known (a step
    re-run after a rewind): no gate, no counting. Returns the new state, covariance and whether it
    was accepted::

        y = z - H x,  S = H P H^T + R,  d2 = y^T S^-1 y   (gate, :func:`gate`)
        K = P H^T S^-1,  x <- x + K y,  P <- (I - K H) P (I - K H)^T + K R K^T
    """
    pht = p @ h.T
    y = z - h @ x
    try:
        i00, i01, i02, i11, i12, i22 = inv3_sym((h @ pht + r).tolist())
    except ZeroDivisionError:
        if accepted is None:
            gate(math.inf, is_pos, counters, config)
        return x, p, False
    if accepted is None:
        y0, y1, y2 = y.tolist()
        d2 = i00 * y0 * y0 + i11 * y1 * y1 + i22 * y2 * y2 + 2.0 * (i01 * y0 * y1 + i02 * y0 * y2 + i12 * y1 * y2)
        accepted = gate(d2 if d2 == d2 else math.inf, is_pos, counters, config)
    if not accepted:
        return x, p, False
    k = pht @ np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])
    ikh = _IX - k @ h
    return x + k @ y, ikh @ p @ ikh.T + k @ r @ k.T, True
