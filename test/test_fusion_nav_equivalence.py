"""The navigation filter three ways on the same measurements: filterpy's ``KalmanFilter`` stepped per
IMU sample with F, Q, H written here from the equations of ``nav_model``'s docstring (the independent
reference), the live ring-buffer filter (``live_nav.LiveNavigationFilter``, on-time and late
measurements) and the offline forward pass at the GPS rate (``kalman.forward_pass``). State,
covariance and every gate decision must agree."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.spatial.transform import Rotation

from suspension_analysis.fusion.kalman import Measurements, filter_session, forward_pass
from suspension_analysis.fusion.live_nav import LiveNavigationFilter
from suspension_analysis.fusion.nav_model import FilterConfig

GRAVITY = 9.8
TOL = 1e-9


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
        self.kf = KalmanFilter(dim_x=12, dim_z=3)
        self.kf.x = x0.reshape(12, 1).copy()
        self.kf.P = p0.copy()
        self.t = t0
        self.rejections = 0
        self.forced = 0
        self.last_f = np.eye(12)

    def step(self, t: float, a_mid: np.ndarray, rot: np.ndarray, meas: list[Meas]) -> list[bool]:
        """Predict to ``t`` with the step's mean ENU acceleration and end attitude, then gate and
        apply the measurements of this step (p(t_m) = p_k + (t_m - t_k) v_k)."""
        c, dt = self.cfg, t - self.t
        f_enu = a_mid + np.array([0.0, 0.0, GRAVITY])
        i3 = np.eye(3)
        f = np.eye(12)
        f[0:3, 3:6] = dt * i3
        f[0:3, 6:9] = -0.5 * dt * dt * rot
        f[3:6, 6:9] = -dt * rot
        f[0:3, 9:12] = -0.5 * dt * dt * _skew(f_enu)
        f[3:6, 9:12] = -dt * _skew(f_enu)
        s_a = c.accel_noise_mps2_rthz**2
        tilt = c.attitude_walk_rad_rts if c.tilt_walk_rad_rts is None else c.tilt_walk_rad_rts
        q = np.zeros((12, 12))
        q[0:3, 0:3] = s_a * dt**3 / 3.0 * i3
        q[0:3, 3:6] = q[3:6, 0:3] = s_a * dt**2 / 2.0 * i3
        q[3:6, 3:6] = s_a * dt * i3
        q[6:9, 6:9] = c.accel_bias_walk_mps3_rthz**2 * dt * i3
        q[9:12, 9:12] = np.diag([tilt**2, tilt**2, c.attitude_walk_rad_rts**2]) * dt
        b = np.zeros((12, 1))
        b[0:3, 0] = 0.5 * dt * dt * a_mid
        b[3:6, 0] = dt * a_mid
        self.kf.predict(u=np.ones((1, 1)), B=b, F=f, Q=q)
        self.last_f = f
        self.t = t
        out = []
        for m in meas:
            h = np.zeros((3, 12))
            h[:, 3:6] = i3
            if m.is_pos:
                h[:, 0:3] = i3
                h[:, 3:6] = (m.t_m - t) * i3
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
    cfg = FilterConfig(tilt_walk_rad_rts=0.004, max_consecutive_rejections=3)
    x0 = np.concatenate([z_pos[0] - v_true[0] * (tm[0] - t[0]), v_true[0], np.zeros(6)])
    p0 = np.diag([4.0, 4.0, 4.0, 0.25, 0.25, 0.25] + [cfg.initial_bias_sigma_mps2**2] * 3
                 + [cfg.initial_tilt_sigma_rad**2] * 2 + [cfg.initial_heading_sigma_rad**2])
    return Scenario(t, accel, rot, meas, x0, p0, cfg)


def run_reference(sc: Scenario) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    """filterpy per IMU step: posteriors (N, 12), (N, 12, 12) after each step (0 = initial), decisions."""
    ref = FilterpyNavigation(sc.cfg, float(sc.t[0]), sc.x0, sc.p0)
    xs, ps, acc = [ref.x], [ref.P], []
    j = 0
    for k in range(1, sc.t.size):
        here = []
        while j < len(sc.meas) and sc.meas[j].t_m <= sc.t[k]:
            here.append(sc.meas[j])
            j += 1
        acc += ref.step(float(sc.t[k]), 0.5 * (sc.accel[k - 1] + sc.accel[k]), sc.rot[k], here)
        xs.append(ref.x)
        ps.append(ref.P)
    return np.array(xs), np.array(ps), acc


def run_live(sc: Scenario, delay_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, list[bool], LiveNavigationFilter]:
    """The live filter, each measurement submitted ``delay_s`` after its time (0: before the step it
    belongs to is predicted; > 0: after later steps, so it rewinds). States after each step; when
    late, the states of the history as finally re-run are only in the filter, the last one returned."""
    nav = LiveNavigationFilter(sc.cfg)
    nav.initialise(float(sc.t[0]), sc.x0[0:3], sc.x0[3:6], sc.p0[0:3, 0:3], sc.p0[3:6, 3:6])
    assert np.array_equal(nav.P, sc.p0)
    xs, ps = [nav.x], [nav.P]
    handles = []
    j = 0
    for k in range(1, sc.t.size):
        while j < len(sc.meas) and sc.meas[j].t_m + delay_s <= sc.t[k - 1 if delay_s > 0 else k]:
            m = sc.meas[j]
            upd = nav.update_position if m.is_pos else nav.update_velocity
            handles.append(upd(m.t_m, m.z, m.cov))
            j += 1
        nav.predict(float(sc.t[k]), 0.5 * (sc.accel[k - 1] + sc.accel[k]), sc.rot[k], gravity_mps2=GRAVITY)
        xs.append(nav.x)
        ps.append(nav.P)
    for m in sc.meas[j:]:
        (nav.update_position if m.is_pos else nav.update_velocity)(m.t_m, m.z, m.cov)
    return np.array(xs), np.array(ps), [h.accepted for h in handles], nav


def _offline_measurements(sc: Scenario) -> Measurements:
    cfg = sc.cfg
    return Measurements(
        np.array([m.t_m for m in sc.meas]),
        np.array([m.is_pos for m in sc.meas]),
        np.array([m.z for m in sc.meas]),
        np.array([m.cov + (cfg.min_sigma_m if m.is_pos else cfg.min_vel_sigma_mps) ** 2 * np.eye(3) for m in sc.meas]),
    )


def assert_close(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """|a - b| <= TOL (1 + |b|) elementwise (absolute near 0, relative on large values)."""
    err = np.max(np.abs(a - b) / (1.0 + np.abs(b)))
    assert err <= TOL, f"{what}: {err:.3g}"


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return make_scenario()


@pytest.fixture(scope="module")
def reference(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    return run_reference(scenario)


def test_reference_scenario_exercises_the_gate(reference: tuple[np.ndarray, np.ndarray, list[bool]]) -> None:
    _, _, acc = reference
    assert not acc[14]  # the single outlier (position 7)
    assert acc[60:64] == [False, False, False, True]  # three rejected in a row, then forced
    assert np.mean(acc) > 0.9


def test_live_filter_equals_filterpy(scenario: Scenario, reference: tuple[np.ndarray, np.ndarray, list[bool]]) -> None:
    x_ref, p_ref, acc_ref = reference
    x, p, acc, nav = run_live(scenario)
    assert acc == acc_ref
    assert nav.counters.forced_accepts >= 1
    assert_close(x, x_ref, "live state")
    assert_close(p, p_ref, "live covariance")


def test_live_filter_with_late_measurements_equals_filterpy(
    scenario: Scenario, reference: tuple[np.ndarray, np.ndarray, list[bool]]
) -> None:
    # Every measurement arrives 0.25 s (about 50 IMU steps) after its time: each one rewinds the
    # filter and re-runs the steps since; the final state is the on-time one.
    x_ref, p_ref, acc_ref = reference
    _, _, acc, nav = run_live(scenario, delay_s=0.25)
    assert nav.counters.too_late == 0
    assert acc == acc_ref[: len(acc)]
    assert_close(nav.x, x_ref[-1], "late live state")
    assert_close(nav.P, p_ref[-1], "late live covariance")


def test_offline_forward_pass_equals_filterpy(
    scenario: Scenario, reference: tuple[np.ndarray, np.ndarray, list[bool]]
) -> None:
    sc = scenario
    x_ref, p_ref, acc_ref = reference
    meas = _offline_measurements(sc)
    fp = forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    assert fp.accepted.tolist() == acc_ref
    assert fp.knots.size < sc.t.size / 5  # it does run at the GPS rate
    assert_close(fp.run.x_post, x_ref[fp.knots], "offline state at the epochs")
    assert_close(fp.run.p_post, p_ref[fp.knots], "offline covariance at the epochs")
    # Between the epochs the forward state is the prediction: the per-step filter's at every sample.
    track = filter_session(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY, smooth=False)
    assert_close(track.x, x_ref, "offline state at every sample")
