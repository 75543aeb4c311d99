"""The navigation filter's independent reference: filterpy's ``KalmanFilter`` stepped per IMU sample with
F, Q, H written from the equations of ``nav_model``'s docstring, and a scenario that exercises the gate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.spatial.transform import Rotation

from suspension_analysis.fusion.kalman import Measurements
from suspension_analysis.fusion.nav_model import FilterConfig

GRAVITY = 9.8


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x with [v]x e = v x e."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class Meas:
    t_m: float
    is_pos: bool
    z: np.ndarray
    cov: np.ndarray  # as given to the filter (before the floor)


class FilterpyNavigation:
    """The navigation filter on filterpy's ``KalmanFilter`` (Joseph-form update), one predict per IMU
    step; the model written out from its documented equations, the gate from its documented rule."""

    def __init__(self, cfg: FilterConfig, t0: float, x0: np.ndarray, p0: np.ndarray) -> None:
        self.cfg = cfg
        self.kf = KalmanFilter(dim_x=15, dim_z=3)
        self.kf.x = x0.reshape(15, 1).copy()
        self.kf.P = p0.copy()
        self.t = t0
        self.rejections = 0
        self.forced = 0
        self.last_f = np.eye(15)

    def step(self, t: float, a_mid: np.ndarray, rot: np.ndarray, meas: list[Meas]) -> list[bool]:
        """Predict to ``t`` with the step's mean ENU acceleration and end attitude, then gate and
        apply the measurements of this step (p(t_m) = p_k + (t_m - t_k) v_k)."""
        c, dt = self.cfg, t - self.t
        f_enu = a_mid + np.array([0.0, 0.0, GRAVITY])
        i3 = np.eye(3)
        # Receiver error: first-order Gauss-Markov, beta_k = exp(-dt / tau) beta + w,
        # var(w) = sigma^2 (1 - exp(-2 dt / tau)).
        decay = np.exp(-dt / c.gps_slow_error_tau_s)
        sig2 = np.array([c.gps_slow_error_sigma_h_m**2, c.gps_slow_error_sigma_h_m**2, c.gps_slow_error_sigma_v_m**2])
        f = np.eye(15)
        f[12:15, 12:15] = decay * i3
        f[0:3, 3:6] = dt * i3
        f[0:3, 6:9] = -0.5 * dt * dt * rot
        f[3:6, 6:9] = -dt * rot
        f[0:3, 9:12] = -0.5 * dt * dt * _skew(f_enu)
        f[3:6, 9:12] = -dt * _skew(f_enu)
        s_a = c.accel_noise_mps2_rthz**2
        tilt = c.attitude_walk_rad_rts if c.tilt_walk_rad_rts is None else c.tilt_walk_rad_rts
        q = np.zeros((15, 15))
        q[0:3, 0:3] = s_a * dt**3 / 3.0 * i3
        q[0:3, 3:6] = q[3:6, 0:3] = s_a * dt**2 / 2.0 * i3
        q[3:6, 3:6] = s_a * dt * i3
        q[6:9, 6:9] = c.accel_bias_walk_mps3_rthz**2 * dt * i3
        q[9:12, 9:12] = np.diag([tilt**2, tilt**2, c.attitude_walk_rad_rts**2]) * dt
        q[12:15, 12:15] = np.diag(sig2 * (1.0 - decay**2))
        b = np.zeros((15, 1))
        b[0:3, 0] = 0.5 * dt * dt * a_mid
        b[3:6, 0] = dt * a_mid
        self.kf.predict(u=np.ones((1, 1)), B=b, F=f, Q=q)
        self.last_f = f
        self.t = t
        out = []
        for m in meas:
            h = np.zeros((3, 15))
            h[:, 3:6] = i3
            if m.is_pos:  # the fix: p(t_m) + beta
                h[:, 0:3] = i3
                h[:, 3:6] = (m.t_m - t) * i3
                h[:, 12:15] = i3
            floor = c.min_sigma_m if m.is_pos else c.min_vel_sigma_mps
            r = 0.5 * (m.cov + m.cov.T) + floor**2 * i3
            y = m.z.reshape(3, 1) - h @ self.kf.x
            s = h @ self.kf.P @ h.T + r
            d2 = float((y.T @ np.linalg.solve(s, y))[0, 0])
            accept = d2 <= c.gate_chi2
            if not accept and self.rejections >= c.max_consecutive_rejections:
                accept, self.forced = True, self.forced + 1
            if accept:
                self.kf.update(m.z.reshape(3, 1), R=r, H=h)
            self.rejections = 0 if accept else self.rejections + 1
            out.append(accept)
        return out

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.kf.x[:, 0]).copy()

    @property
    def P(self) -> np.ndarray:  # noqa: N802
        return np.asarray(self.kf.P).copy()


@dataclass(frozen=True)
class Scenario:
    t: np.ndarray  # (N,) irregular IMU stamps
    accel: np.ndarray  # (N, 3) ENU acceleration, gravity removed
    rot: np.ndarray  # (N, 3, 3)
    meas: list[Meas]  # time order
    x0: np.ndarray
    p0: np.ndarray
    cfg: FilterConfig


def make_scenario(seed: int = 21) -> Scenario:
    """6 s of irregular 200 Hz IMU steps with a rotating attitude and a large specific force (the
    attitude-error coupling matters), 10 Hz positions and velocities taken between IMU stamps, a
    1.5 s outage, a single outlier and a run of outliers long enough for a forced accept."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.004, 0.006, 1200))
    n = t.size
    rot = Rotation.from_euler("ZYX", np.column_stack([0.7 * t, 0.05 * np.sin(t), 0.03 * np.cos(2 * t)])).as_matrix()
    accel = np.column_stack([-8.0 * np.sin(t), 6.0 * np.cos(t), np.zeros(n)]) + rng.normal(0.0, 0.05, (n, 3))
    tm = np.arange(t[0] + 0.0317, t[-1] - 0.01, 0.1)
    tm = tm[(tm < 2.0) | (tm > 3.5)]
    p_true = np.column_stack([8.0 * np.sin(tm), -6.0 * np.cos(tm), 0.1 * tm])
    v_true = np.column_stack([8.0 * np.cos(tm), 6.0 * np.sin(tm), np.full(tm.size, 0.1)])
    z_pos = p_true + rng.normal(0.0, 0.5, p_true.shape)
    z_pos[7] += [40.0, 0.0, 0.0]
    z_vel = v_true + rng.normal(0.0, 0.1, v_true.shape)
    z_pos[30:33] += [0.0, 4.0, 0.0]  # with the velocities of those epochs: three rejections in a row,
    z_vel[30:33] += [0.0, 1.0, 0.0]  # then a forced accept
    cov_p = np.diag([0.25, 0.25, 1.0])
    cov_v = 0.01 * np.eye(3)
    meas: list[Meas] = []
    for i, ti in enumerate(tm):
        meas.append(Meas(float(ti), True, z_pos[i], cov_p))
        meas.append(Meas(float(ti) + 0.0021, False, z_vel[i], cov_v))
    # A receiver-error correlation time of the order of the scenario, so that its decay matters.
    cfg = FilterConfig(tilt_walk_rad_rts=0.004, max_consecutive_rejections=3, gps_slow_error_tau_s=4.0)
    x0 = np.concatenate([z_pos[0] - v_true[0] * (tm[0] - t[0]), v_true[0], np.zeros(9)])
    p0 = np.diag([4.0, 4.0, 4.0, 0.25, 0.25, 0.25] + [cfg.initial_bias_sigma_mps2**2] * 3
                 + [cfg.initial_tilt_sigma_rad**2] * 2 + [cfg.initial_heading_sigma_rad**2]
                 + [cfg.gps_slow_error_sigma_h_m**2] * 2 + [cfg.gps_slow_error_sigma_v_m**2])
    return Scenario(t, accel, rot, meas, x0, p0, cfg)


def scenario_measurements(sc: Scenario) -> Measurements:
    """The scenario's fixes and velocities as the offline filter takes them (covariance floors added)."""
    cfg = sc.cfg
    return Measurements(
        np.array([m.t_m for m in sc.meas]),
        np.array([m.is_pos for m in sc.meas]),
        np.array([m.z for m in sc.meas]),
        np.array([m.cov + (cfg.min_sigma_m if m.is_pos else cfg.min_vel_sigma_mps) ** 2 * np.eye(3) for m in sc.meas]),
    )
