"""Navigation filter and session fusion on synthetic laps with exact truth (seeded)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from filterpy.kalman import rts_smoother

from suspension_analysis.fusion.attitude import wrap_angle
from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.kalman import filter_session, rts_smooth_adjoint
from suspension_analysis.fusion.live_nav import LiveNavigationFilter
from suspension_analysis.fusion.nav_model import FilterConfig
from suspension_analysis.fusion.session import FusionConfig, FusionResult, fuse_session
from suspension_analysis.fusion.synthetic import (
    SensorSpec,
    SyntheticSession,
    SyntheticTrack,
    simulate_session,
)
from test.helpers.fusion import session_messages
from test.helpers.nav import GRAVITY, FilterpyNavigation, Meas, make_scenario, scenario_measurements

TWO_LAPS_S = 125.0  # the default synthetic lap takes about 61 s


@dataclass(frozen=True)
class Errors:
    position_rmse_m: float
    gps_rmse_m: float
    speed_rmse_mps: float
    heading_rmse_deg: float
    horizontal_error_m: np.ndarray
    truth_index: np.ndarray


def _fuse(
    ses: SyntheticSession,
    *,
    with_velocity: bool = True,
    smooth: bool = True,
    config: FusionConfig | None = None,
) -> FusionResult:
    kw = session_messages(ses, with_velocity)
    return fuse_session(**kw, config=config or FusionConfig(datum=ses.sensors.datum), smooth=smooth)


def _errors(res: FusionResult, ses: SyntheticSession) -> Errors:
    """Errors against the truth at the result's rows (every IMU stamp smoothed; from the filter's start
    on causal), with the truth index of each row."""
    tr = ses.truth_imu
    k = np.searchsorted(tr.t_s, res.t_s)
    assert np.array_equal(tr.t_s[k], res.t_s)
    if res.smoothed:
        assert k.size == tr.t_s.size
    e = np.linalg.norm(res.position_enu_m[:, :2] - tr.position_enu_m[k, :2], axis=1)
    eg = np.linalg.norm(ses.gps_enu_m[:, :2] - ses.truth_gps.position_enu_m[:, :2], axis=1)
    speed = np.linalg.norm(tr.velocity_enu_mps[k], axis=1)
    return Errors(
        float(np.sqrt(np.mean(e**2))),
        float(np.sqrt(np.mean(eg**2))),
        float(np.sqrt(np.mean((res.speed_mps - speed) ** 2))),
        float(np.degrees(np.sqrt(np.mean(wrap_angle(res.yaw_rad - tr.yaw_rad[k]) ** 2)))),
        e,
        k,
    )


@pytest.fixture(scope="module")
def nominal() -> tuple[SyntheticSession, FusionResult]:
    ses = simulate_session(TWO_LAPS_S, seed=11)
    return ses, _fuse(ses)


def test_synthetic_laps_are_racing_laps() -> None:
    tr = SyntheticTrack().truth(np.arange(0.0, TWO_LAPS_S, 0.05))
    speed = np.linalg.norm(tr.velocity_enu_mps, axis=1)
    assert 19.9 < speed.min() < 21.0 and 79.0 < speed.max() < 80.1
    assert tr.laps[-1] > 2.0


def test_accuracy_targets_two_laps_default_noise(nominal: tuple[SyntheticSession, FusionResult]) -> None:
    ses, res = nominal
    err = _errors(res, ses)
    # Targets with margin: <= 60 % of raw GPS (asserted 45 %), speed < 0.05 m/s (0.035),
    # heading < 0.3 deg (0.15).
    assert err.position_rmse_m <= 0.45 * err.gps_rmse_m
    assert err.speed_rmse_mps < 0.035
    assert err.heading_rmse_deg < 0.15


def test_outputs_are_consistent(nominal: tuple[SyntheticSession, FusionResult]) -> None:
    ses, res = nominal
    tr = ses.truth_imu
    n = tr.t_s.size
    assert res.position_enu_m.shape == (n, 3) and res.quaternion_xyzw.shape == (n, 4)
    assert res.position_cov_m2.shape == (n, 3, 3) and res.velocity_cov_m2ps2.shape == (n, 3, 3)
    assert np.allclose(np.linalg.norm(res.quaternion_xyzw, axis=1), 1.0)
    # Body acceleration with gravity removed matches the truth (R^T a_true) to accelerometer noise.
    from scipy.spatial.transform import Rotation

    a_true_body = Rotation.from_quat(tr.quaternion_xyzw).inv().apply(tr.accel_enu_mps2)
    rms = np.sqrt(np.mean((res.accel_body_mps2 - a_true_body) ** 2, axis=0))
    assert np.all(rms < 0.15)
    # Roll and pitch within a few tenths of a degree (the accelerometer bias sets the floor).
    assert np.degrees(np.sqrt(np.mean((res.roll_rad - tr.roll_rad) ** 2))) < 0.5
    assert np.degrees(np.sqrt(np.mean((res.pitch_rad - tr.pitch_rad) ** 2))) < 0.5
    assert res.counts.imu_received == n and res.counts.imu_out_of_order == 0


CONSISTENCY_RUNS, CONSISTENCY_S = 20, 30.0


@pytest.mark.parametrize("smooth", [True, False], ids=["smoothed", "causal"])
def test_position_covariance_is_consistent(smooth: bool) -> None:
    """The reported horizontal covariance is honest: the average normalised estimation error squared
    (ANEES, d^T P^-1 d, chi-square with 2 degrees of freedom for a consistent filter) is 2 within its
    95 % band over independent sessions.

    The synthetic receiver's error is mostly white (0.5 m) plus a slowly varying bias (0.15 m, 60 s).
    The filter is told the receiver's specification (the ``SensorSpec`` bias as
    ``gps_slow_error_sigma_*`` and ``gps_slow_error_tau_s``, its Gauss-Markov states): the variation
    of the bias is observed through the Doppler velocity, its mean over the session is not and stays
    in the filter's position covariance. One session holds about one realisation of the bias, so the
    test runs many: the error at every 5 s of each (after the first 5 s), averaged per session. Those
    averages are treated as one sample each (the bias makes a session's errors correlated): the band
    is chi2(2 N) / N at 2.5/97.5 %. With the bias modelled as white instead (a sigma of 1 mm) the
    ANEES is 24 (smoothed) / 12 (causal)."""
    from scipy.stats import chi2

    nees = []
    for seed in range(100, 100 + CONSISTENCY_RUNS):
        ses = simulate_session(CONSISTENCY_S, seed=seed, sensors=SensorSpec(imu_rate_hz=100.0))
        sp = ses.sensors
        fc = FilterConfig(
            gps_slow_error_sigma_h_m=sp.gps_bias_h_m,
            gps_slow_error_sigma_v_m=sp.gps_bias_v_m,
            gps_slow_error_tau_s=sp.gps_bias_tau_s,
        )
        res = _fuse(ses, smooth=smooth, config=FusionConfig(datum=sp.datum, filter=fc))
        err = _errors(res, ses)
        d = res.position_enu_m[:, :2] - ses.truth_imu.position_enu_m[err.truth_index, :2]
        at = np.searchsorted(res.t_s, np.arange(5.0, CONSISTENCY_S, 5.0))
        p_inv = np.linalg.inv(res.position_cov_m2[at, :2, :2])
        nees.append(float(np.mean(np.einsum("ni,nij,nj->n", d[at], p_inv, d[at]))))
    n = CONSISTENCY_RUNS
    lo, hi = chi2.ppf(0.025, 2 * n) / n, chi2.ppf(0.975, 2 * n) / n
    anees = float(np.mean(nees))
    assert lo < anees < hi, f"ANEES {anees:.2f} outside [{lo:.2f}, {hi:.2f}]"


def test_position_only_gps() -> None:
    ses = simulate_session(65.0, seed=12, sensors=SensorSpec(imu_rate_hz=100.0))
    err = _errors(_fuse(ses, with_velocity=False), ses)
    assert err.position_rmse_m <= 0.5 * err.gps_rmse_m
    assert err.speed_rmse_mps < 0.06
    assert err.heading_rmse_deg < 0.2


def _fastest_window(duration_s: float) -> float:
    tr = SyntheticTrack().truth(np.arange(0.0, 100.0, 0.1))
    speed = np.linalg.norm(tr.velocity_enu_mps, axis=1)
    w = int(duration_s / 0.1)
    mean = np.convolve(speed, np.ones(w) / w, "valid")
    return float(tr.t_s[10 + int(np.argmax(mean[10:]))])


def test_outage_at_racing_speed() -> None:
    start = _fastest_window(10.0)
    ses = simulate_session(
        start + 25.0, seed=13, sensors=SensorSpec(imu_rate_hz=100.0, outages=((start, start + 10.0),))
    )
    tr = ses.truth_imu
    inside = (tr.t_s >= start) & (tr.t_s < start + 10.0)
    mean_speed = np.mean(np.linalg.norm(tr.velocity_enu_mps[inside], axis=1))
    assert mean_speed > 60.0  # racing speed: about 650 m covered without GPS
    smoothed = _fuse(ses)
    forward = _fuse(ses, smooth=False)
    e_s = _errors(smoothed, ses).horizontal_error_m
    err_f = _errors(forward, ses)
    e_f = err_f.horizontal_error_m
    t_f = tr.t_s[err_f.truth_index]
    inside_f = (t_f >= start) & (t_f < start + 10.0)
    last = np.flatnonzero(inside_f)[-1]
    # The smoothed estimate is GPS-anchored from both sides of the outage. The causal one (the live
    # node's filter) coasts on the IMU alone; here in the first lap, before its gyro-bias feedback has
    # settled, the coasting error is not the 3 m target, which test_fusion_outage checks after a lap of
    # driving: here only its covariance must cover it.
    assert np.max(e_s[inside]) < 1.5
    # The covariance grows while coasting and the error stays within it.
    p_pos = forward.position_cov_m2
    sig = np.sqrt(p_pos[:, 0, 0] + p_pos[:, 1, 1])
    first = np.flatnonzero(inside_f)[0]
    assert sig[last] > 10.0 * sig[first - 1]
    assert e_f[last] < 3.0 * sig[last]
    # GPS comes back and is accepted (no gate lock-out), the error collapses again.
    after = (t_f > start + 12.0) & (t_f < start + 20.0)
    assert np.max(e_f[after]) < 1.5
    back = (forward.gps_t_s > start + 10.0) & (forward.gps_t_s < start + 12.0)
    assert np.all(forward.gps_accepted[back])


def test_outliers_are_gated() -> None:
    ses = simulate_session(40.0, seed=14, sensors=SensorSpec(imu_rate_hz=100.0))
    rng = np.random.default_rng(0)
    bad = np.sort(rng.choice(np.arange(50, ses.gps_t_s.size - 50), 8, replace=False))
    lat = ses.lat_deg.copy()
    lat[bad] += 30.0 / 111_000.0  # 30 m north jumps
    ses_bad = SyntheticSession(**{**ses.__dict__, "lat_deg": lat})
    res = _fuse(ses_bad)
    assert not np.any(res.gps_accepted[bad])
    good = np.setdiff1d(np.arange(ses.gps_t_s.size), bad)
    assert np.mean(res.gps_accepted[good]) > 0.99
    err = _errors(res, ses)
    assert np.max(err.horizontal_error_m) < 1.5
    assert err.position_rmse_m < 0.5 * err.gps_rmse_m


def test_gps_latency_is_compensated() -> None:
    sensors = SensorSpec(imu_rate_hz=100.0, gps_latency_s=0.2)
    ses = simulate_session(40.0, seed=15, sensors=sensors)
    with_comp = _errors(_fuse(ses, config=FusionConfig(datum=sensors.datum, gps_latency_s=0.2)), ses)
    without = _errors(_fuse(ses, config=FusionConfig(datum=sensors.datum)), ses)
    # 0.2 s at 20-80 m/s is 4-16 m along the track if ignored.
    assert with_comp.position_rmse_m < 0.5 * with_comp.gps_rmse_m
    assert without.position_rmse_m > 5.0 * with_comp.position_rmse_m


def test_rts_matches_filterpy_without_control_input() -> None:
    # Constant-velocity model, no control input: filterpy's rts_smoother is then exact, ours must agree.
    rng = np.random.default_rng(1)
    n, dt = 200, 0.1
    f = np.array([[1.0, dt], [0.0, 1.0]])
    q = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * 0.5
    h = np.array([[1.0, 0.0]])
    r = np.array([[0.5]])
    x = np.array([0.0, 1.0])
    p = np.eye(2) * 10.0
    xs, ps, xps, pps = [x.copy()], [p.copy()], [x.copy()], [p.copy()]
    truth = np.array([0.0, 1.0])
    for _ in range(1, n):
        truth = f @ truth + rng.multivariate_normal([0, 0], q)
        x, p = f @ x, f @ p @ f.T + q
        xps.append(x.copy())
        pps.append(p.copy())
        z = truth[0] + rng.normal(0.0, np.sqrt(r[0, 0]))
        k = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
        x = x + (k @ (np.array([z]) - h @ x))
        p = (np.eye(2) - k @ h) @ p
        xs.append(x.copy())
        ps.append(p.copy())
    fs = np.broadcast_to(f, (n, 2, 2)).copy()
    ours_x, ours_p, _ = rts_smooth_adjoint(np.array(xs), np.array(ps), np.array(xps), np.array(pps), fs)
    ref_x, ref_p, _, _ = rts_smoother(np.array(xs), np.array(ps), fs, np.broadcast_to(q, (n, 2, 2)))
    assert np.allclose(ours_x, ref_x, atol=1e-10)
    assert np.allclose(ours_p, ref_p, atol=1e-10)


def _feed(
    nav: LiveNavigationFilter, t: np.ndarray, a: np.ndarray, meas: list[tuple[float, float, np.ndarray]]
) -> None:
    """IMU steps at t with acceleration a; measurements (arrival time, measurement time, z)."""
    k_meas = 0
    for k in range(1, t.size):
        while k_meas < len(meas) and meas[k_meas][0] <= t[k - 1]:
            nav.update_position(meas[k_meas][1], meas[k_meas][2])
            k_meas += 1
        nav.predict(float(t[k]), a[k], np.eye(3))


def test_late_measurements_rewind_exactly() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 20.0, 0.01)
    a = np.column_stack([np.sin(t), np.cos(0.5 * t), 0.1 * np.sin(2 * t)])
    tm = np.arange(0.05, 19.5, 0.1) + 0.003
    z = [np.array([np.sin(x), x, 0.0]) + rng.normal(0, 0.3, 3) for x in tm]
    cfg = FilterConfig(history_s=1.0)
    on_time = LiveNavigationFilter(cfg)
    on_time.initialise(0.0, np.zeros(3), np.zeros(3))
    _feed(on_time, t, a, [(m, m, zi) for m, zi in zip(tm, z, strict=True)])
    late = LiveNavigationFilter(cfg)
    late.initialise(0.0, np.zeros(3), np.zeros(3))
    _feed(late, t, a, [(m + 0.25, m, zi) for m, zi in zip(tm, z, strict=True)])  # arrive 0.25 s late
    assert late.counters.too_late == 0
    assert np.allclose(late.x, on_time.x, atol=1e-9)
    assert np.allclose(late.P, on_time.P, atol=1e-12)


def test_bad_inputs_are_dropped_and_counted() -> None:
    ses = simulate_session(30.0, seed=16, sensors=SensorSpec(imu_rate_hz=100.0))
    rng = np.random.default_rng(3)
    n = ses.imu_t_s.size
    picks = rng.choice(np.arange(10, n - 10), 12, replace=False)
    nan_at, dup_at, back_at = set(picks[:5]), set(picks[5:9]), set(picks[9:])
    rows: list[tuple[float, np.ndarray, np.ndarray]] = []
    for k in range(n):
        t, w, f = float(ses.imu_t_s[k]), ses.gyro_radps[k], ses.specific_force_mps2[k]
        if k in nan_at:  # a NaN message just before a good one
            rows.append((t - 0.001, np.array([np.nan, 0.0, 0.0]), f))
        rows.append((t, w, f))
        if k in dup_at:  # the same stamp again, other values
            rows.append((t, w + 1.0, f + 1.0))
        if k in back_at:  # a stamp going back in time
            rows.append((t - 0.5, w, f))
    t_d = np.array([r[0] for r in rows])
    g_d = np.array([r[1] for r in rows])
    f_d = np.array([r[2] for r in rows])
    m = ses.gps_t_s.size
    g_rows: list[tuple[float, float, float, float, int]] = []
    for j in range(m):
        row = (float(ses.gps_t_s[j]), float(ses.lat_deg[j]), float(ses.lon_deg[j]), float(ses.alt_m[j]), 0)
        g_rows.append(row)
        if j in (10, 20):  # no fix (valid-looking numbers)
            g_rows.append((row[0] + 0.05, row[1] + 1e-3, row[2], row[3], -1))
        if j in (30, 40):  # NaN position
            g_rows.append((row[0] + 0.05, np.nan, row[2], row[3], 0))
        if j in (50, 60):  # duplicate stamp
            g_rows.append((row[0], row[1] + 1e-3, row[2], row[3], 0))
    gt, la, lo, al, st = (np.array(c) for c in zip(*g_rows, strict=True))
    cfg = FusionConfig(datum=ses.sensors.datum)
    dirty = fuse_session(t_d, g_d, f_d, gt, la, lo, al, gps_status=st, config=cfg)
    ref = fuse_session(
        ses.imu_t_s,
        ses.gyro_radps,
        ses.specific_force_mps2,
        ses.gps_t_s,
        ses.lat_deg,
        ses.lon_deg,
        ses.alt_m,
        config=cfg,
    )
    c = dirty.counts
    assert c.imu_received == n + 12
    assert c.imu_nonfinite == 5 and c.imu_out_of_order == 7
    assert c.gps_no_fix == 2 and c.gps_nonfinite == 2 and c.gps_out_of_order == 2
    # Dropping is exact: the dirty session gives the clean result.
    assert np.array_equal(dirty.t_s, ref.t_s)
    assert np.allclose(dirty.position_enu_m, ref.position_enu_m, atol=1e-9)
    assert np.allclose(dirty.quaternion_xyzw, ref.quaternion_xyzw, atol=1e-12)


def test_wrong_shapes_raise() -> None:
    t = np.arange(10.0)
    with pytest.raises(FusionError):
        fuse_session(t, np.zeros((10, 2)), np.zeros((10, 3)), t, t, t, t)
    with pytest.raises(FusionError):
        fuse_session(t, np.zeros((10, 3)), np.zeros((10, 3)), t, np.full(10, np.nan), t, t)
    with pytest.raises(FusionError):
        fuse_session(t[:1], np.zeros((1, 3)), np.zeros((1, 3)), t, t, t, t)
    with pytest.raises(FusionError):
        FusionConfig(gps_latency_s=-1.0)


def _per_step_reference(
    t: np.ndarray,
    accel: np.ndarray,
    rot: np.ndarray,
    meas: list[Meas],
    x0: np.ndarray,
    p0: np.ndarray,
    cfg: FilterConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[bool]]:
    """The navigation filter stepped at every IMU sample (filterpy, test_fusion_nav_equivalence's
    reference) and the RTS smoother over all steps: what the GPS-rate offline filter must reproduce."""
    ref = FilterpyNavigation(cfg, float(t[0]), x0, p0)
    xs, ps, xps, pps, fs, acc = [ref.x], [ref.P], [ref.x], [ref.P], [np.eye(15)], []
    j = 0
    for k in range(1, t.size):
        here = []
        while j < len(meas) and meas[j].t_m <= t[k]:
            here.append(meas[j])
            j += 1
        acc += ref.step(float(t[k]), 0.5 * (accel[k - 1] + accel[k]), rot[k], here)
        xps.append(np.asarray(ref.kf.x_prior[:, 0]).copy())
        pps.append(np.asarray(ref.kf.P_prior).copy())
        fs.append(ref.last_f)
        xs.append(ref.x)
        ps.append(ref.P)
    x, p = np.array(xs), np.array(ps)
    x_s, p_s, _ = rts_smooth_adjoint(x, p, np.array(xps), np.array(pps), np.array(fs))
    return x, p, x_s, p_s, acc


def test_gps_rate_filter_equals_the_per_step_filter() -> None:
    # The offline filter runs at the GPS rate with closed-form interval transitions and rebuilds the
    # IMU-rate trajectory; forward and smoothed it must be the per-IMU-step filter to rounding, here
    # with irregular IMU steps, a rotating attitude, latency-shifted fixes, velocity messages, a
    # 1.5 s outage (knots through the gap) and an outlier.
    sc = make_scenario(seed=22)
    cfg = sc.cfg
    meas = scenario_measurements(sc)
    fwd = filter_session(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, cfg, GRAVITY, smooth=False)
    smo = filter_session(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, cfg, GRAVITY, smooth=True)
    x_f, p_f, x_s, p_s, acc = _per_step_reference(sc.t, sc.accel, sc.rot, sc.meas, sc.x0, sc.p0, cfg)
    assert not acc[14] and np.mean(acc) > 0.85
    assert fwd.accepted.tolist() == acc and smo.accepted.tolist() == acc
    scale = np.maximum(np.abs(x_f).max(axis=0), 1e-3)
    assert np.max(np.abs(fwd.x - x_f) / scale) < 1e-8
    assert np.max(np.abs(smo.x - x_s) / np.maximum(np.abs(x_s).max(axis=0), 1e-3)) < 1e-8
    # Covariances: exact at the filter epochs (the fix steps and every 0.1 s in the outage), linear in
    # time between them (within the range of the two neighbouring epochs).
    t = sc.t
    knots = np.unique(np.concatenate([[0, t.size - 1], np.searchsorted(t, meas.t, side="left")]))
    assert np.allclose(fwd.position_cov_m2[knots], p_f[knots, 0:3, 0:3], rtol=1e-7, atol=1e-12)
    assert np.allclose(smo.velocity_cov_m2ps2[knots], p_s[knots, 3:6, 3:6], rtol=1e-7, atol=1e-12)
    gap = (t > 2.1) & (t < 3.4)
    rel = np.abs(
        np.trace(smo.position_cov_m2[gap], axis1=1, axis2=2) / np.trace(p_s[gap, 0:3, 0:3], axis1=1, axis2=2) - 1
    )
    assert np.max(rel) < 0.05


def test_centred_gps_error_moves_only_the_unobservable_mean() -> None:
    # centre_gps_error shifts the smoothed receiver error beta to zero mean over the accepted fixes and
    # the position by the opposite constant: every predicted measurement H x (p + lag v + beta for a
    # fix, v for a velocity) and every other state component stay as the smoother had them.
    sc = make_scenario(seed=23)
    cfg = sc.cfg
    meas = scenario_measurements(sc)
    plain = filter_session(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, cfg, GRAVITY, smooth=True)
    centred = filter_session(
        sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, cfg, GRAVITY, smooth=True, centre_gps_error=True
    )
    at = np.searchsorted(sc.t, meas.t[meas.is_pos & centred.accepted], side="left")
    assert np.abs(plain.x[at, 12:15].mean(axis=0)).max() > 1e-3  # the smoother's own split is not centred
    assert np.allclose(centred.x[at, 12:15].mean(axis=0), 0.0, atol=1e-12)
    shift = centred.x[:, 0:3] - plain.x[:, 0:3]
    assert np.allclose(shift, shift[0], rtol=0.0, atol=1e-12)
    assert np.allclose(centred.x[:, 0:3] + centred.x[:, 12:15], plain.x[:, 0:3] + plain.x[:, 12:15], atol=1e-12)
    assert np.array_equal(centred.x[:, 3:12], plain.x[:, 3:12])
    assert np.array_equal(centred.position_cov_m2, plain.position_cov_m2)
    assert np.array_equal(centred.accepted, plain.accepted)


def test_antenna_velocity_to_cog_in_a_turn() -> None:
    # Rigid body turning at r about up with the antenna l ahead of the CoG: v_ant = v + R (omega x l).
    # The correction must give back the CoG velocity (its course is the heading without sideslip).
    from suspension_analysis.fusion.session import _antenna_to_cog

    psi = np.linspace(-3.0, 3.0, 13)
    speed, r, lever = 30.0, 0.5, (1.2, 0.3, 0.8)
    v = speed * np.column_stack([np.cos(psi), np.sin(psi), np.zeros(psi.size)])
    gyro = np.tile([0.0, 0.0, r], (psi.size, 1))
    wl = np.cross(gyro, np.asarray(lever))
    rz = np.stack(
        [
            np.column_stack([np.cos(psi), -np.sin(psi), np.zeros(psi.size)]),
            np.column_stack([np.sin(psi), np.cos(psi), np.zeros(psi.size)]),
            np.tile([0.0, 0.0, 1.0], (psi.size, 1)),
        ],
        axis=1,
    )
    v_ant = v + np.einsum("nij,nj->ni", rz, wl)
    assert np.max(np.abs(np.arctan2(v_ant[:, 1], v_ant[:, 0]) - psi)) > 0.005  # the uncorrected course
    got = _antenna_to_cog(v_ant, gyro, lever)
    assert np.allclose(got, v, atol=1e-5)
    # At rest (course undefined) and without a lever arm nothing changes.
    still = np.zeros((3, 3))
    assert np.array_equal(_antenna_to_cog(still, np.ones((3, 3)), lever), still)
    assert np.array_equal(_antenna_to_cog(v_ant, gyro, (0.0, 0.0, 0.0)), v_ant)


def test_inverse_of_the_innovation_covariance() -> None:
    from suspension_analysis.fusion.nav_model import inv3_sym as _inv3_sym

    rng = np.random.default_rng(8)
    for _ in range(20):
        a = rng.normal(size=(3, 3))
        s = a @ a.T + 0.1 * np.eye(3)
        i00, i01, i02, i11, i12, i22 = _inv3_sym(s.tolist())
        inv = np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])
        assert np.allclose(inv @ s, np.eye(3), atol=1e-9)
    with pytest.raises(ZeroDivisionError):
        _inv3_sym([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
