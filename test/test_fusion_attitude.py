"""Attitude: exact gyro integration against analytic rotations and scipy, drift correction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from suspension_analysis.fusion.attitude import (
    AttitudeConfig,
    AttitudeFilter,
    estimate_attitude,
    euler_to_quaternion,
    integrate_gyro,
    quaternion_multiply,
    quaternion_to_euler,
    step_rates,
    wrap_angle,
)
from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.synthetic import SyntheticTrack, Truth
from test.helpers.fusion import noisy_attitude_inputs


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    return np.asarray((Rotation.from_quat(q1).inv() * Rotation.from_quat(q2)).magnitude())


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("rate", [0.3, -2.0, 7.5])
def test_constant_rate_about_each_axis_is_exact(axis: int, rate: float) -> None:
    rng = np.random.default_rng(axis)
    t = np.cumsum(rng.uniform(0.002, 0.02, 2000))  # irregular steps: exactness must not depend on dt
    w = np.zeros((t.size, 3))
    w[:, axis] = rate
    q0 = Rotation.from_euler("ZYX", [0.4, -0.2, 0.1])
    q = integrate_gyro(t, w, q0.as_quat())
    # Body-frame constant rate: R(t) = R0 exp([w] (t - t0)).
    expected = (q0 * Rotation.from_rotvec(w * (t - t[0])[:, None])).as_quat()
    assert np.max(_angle_between(q, expected)) < 1e-9
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)


def test_constant_rate_about_oblique_axis_matches_scipy() -> None:
    t = np.linspace(0.0, 10.0, 5001)
    w = np.tile([0.5, -1.2, 2.0], (t.size, 1))
    q = integrate_gyro(t, w)
    expected = Rotation.from_rotvec(w * t[:, None]).as_quat()
    assert np.max(_angle_between(q, expected)) < 1e-9


def _coning(t: np.ndarray, big_omega: float, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Classical coning: R(t) = Rz(W t) Rx(beta) Rz(-W t); body rate W (R^T e_z - e_z)."""
    rz = Rotation.from_rotvec(np.outer(big_omega * t, [0.0, 0.0, 1.0]))
    r = rz * Rotation.from_rotvec([beta, 0.0, 0.0]) * rz.inv()
    w = big_omega * (r.inv().apply([0.0, 0.0, 1.0]) - np.array([0.0, 0.0, 1.0]))
    return r.as_quat(), w


def test_coning_motion_against_analytic_and_second_order() -> None:
    big_omega, beta = 2.0 * np.pi * 2.0, 0.1  # 2 Hz coning, 0.1 rad half-angle: a harsh vibration
    errors = []
    for rate in (200.0, 400.0, 800.0):
        t = np.arange(0.0, 10.0, 1.0 / rate)
        q_true, w = _coning(t, big_omega, beta)
        q = integrate_gyro(t, w, q_true[0])
        errors.append(float(np.max(_angle_between(q, q_true))))
        if rate == 200.0:
            # Same exponential map but the plain mean rate, without the coning (Bortz) term.
            steps = Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) / rate)
            r = Rotation.from_quat(q_true[0])
            for k in range(steps.__len__()):
                r = r * steps[k]
            error_no_coning_term = float(_angle_between(r.as_quat(), q_true[-1]))
    # Coning motion makes a secular drift about the cone axis for any scheme; with the exponential
    # map and the coning term it is second order (halving the step divides it by about 4), small
    # (under 5e-4 rad in 10 s at 200 Hz, 0.05 deg/s of coning rate here) and half of the plain one.
    assert errors[0] < 5e-4
    assert 3.5 < errors[0] / errors[1] < 4.5
    assert 3.5 < errors[1] / errors[2] < 4.5
    assert errors[0] < 0.6 * error_no_coning_term


def test_prefix_scan_equals_sequential_rotation_product() -> None:
    rng = np.random.default_rng(3)
    n = 3001
    t = np.arange(n) * 0.005
    w = rng.normal(0.0, 1.0, (n, 3))
    q = integrate_gyro(t, w)
    phi = step_rates(t, w) * 0.005
    # The rotation vector per step is the trapezoid plus the coning term.
    assert np.allclose(phi[0], 0.5 * (w[0] + w[1]) * 0.005 + 0.005**2 / 12.0 * np.cross(w[0], w[1]))
    r = Rotation.identity()
    for k in range(n - 1):
        r = r * Rotation.from_rotvec(phi[k])
        if k % 1000 == 999:
            assert _angle_between(q[k + 1], r.as_quat()) < 1e-10


def test_quaternion_multiply_matches_scipy_composition() -> None:
    rng = np.random.default_rng(4)
    a = Rotation.random(50, random_state=rng)
    b = Rotation.random(50, random_state=rng)
    q = quaternion_multiply(a.as_quat(), b.as_quat())
    assert np.max(_angle_between(q, (a * b).as_quat())) < 1e-12


def test_euler_round_trip_and_convention() -> None:
    roll, pitch, yaw = np.array([0.1, -0.3]), np.array([0.2, 0.05]), np.array([1.0, -2.5])
    q = euler_to_quaternion(roll, pitch, yaw)
    r, p, y = quaternion_to_euler(q)
    assert np.allclose([r, p, y], [roll, pitch, yaw])
    # Yaw +90 deg turns body x (forward) onto ENU north.
    q90 = euler_to_quaternion(0.0, 0.0, np.pi / 2)
    assert np.allclose(Rotation.from_quat(q90).apply([1.0, 0.0, 0.0]), [[0.0, 1.0, 0.0]], atol=1e-12)


def test_bad_input_raises() -> None:
    with pytest.raises(FusionError):
        integrate_gyro(np.array([0.0, 1.0]), np.zeros((3, 3)))
    with pytest.raises(FusionError):
        integrate_gyro(np.array([0.0, 0.0]), np.zeros((2, 3)))
    with pytest.raises(FusionError):
        integrate_gyro(np.array([0.0, np.nan]), np.zeros((2, 3)))


def test_steady_turn_levels_with_centripetal_compensation() -> None:
    # Level car in a steady 6 m/s^2 turn (30 m/s, 0.2 rad/s), started 5 deg off in roll. The
    # compensated gravity reference levels it; the raw specific force would give atan(6/9.81) = 31 deg.
    cfg = AttitudeConfig(gravity_mps2=9.81)
    v, wz, dt = 30.0, 0.2, 0.01
    flt = AttitudeFilter(cfg, euler_to_quaternion(0.087, 0.0, 0.0)[0])
    for _ in range(12000):
        flt.step(dt, 0.0, 0.0, wz, 0.0, wz * v, 9.81, v, 0.0, 0.0, 0.0)
    roll, pitch, _ = quaternion_to_euler(flt.quaternion[None, :])
    # The body-frame bias integrator sees the tilt error rotate with the yaw: slow, damped
    # convergence (about a minute), to within 0.1 deg after 120 s.
    assert abs(roll[0]) < 2e-3 and abs(pitch[0]) < 2e-3
    flt_raw = AttitudeFilter(cfg, euler_to_quaternion(0.087, 0.0, 0.0)[0])
    for _ in range(3000):
        flt_raw.step(dt, 0.0, 0.0, wz, 0.0, wz * v, 9.81)  # speed unknown: no compensation
    roll_raw, _, _ = quaternion_to_euler(flt_raw.quaternion[None, :])
    # Without compensation the magnitude gate (|f| = 11.5 vs 9.81 m/s^2) shuts the correction off,
    # so the roll stays where it started instead of being pulled to 31 deg.
    assert abs(roll_raw[0] - 0.087) < 0.01


def test_filter_step_is_the_causal_offline_filter() -> None:
    rng = np.random.default_rng(5)
    n = 400
    t = np.arange(n) * 0.01
    gyro = rng.normal(0.0, 0.1, (n, 3))
    f = np.tile([0.3, -0.2, 9.8], (n, 1)) + rng.normal(0.0, 0.1, (n, 3))
    vel = np.tile([10.0, 5.0, 0.0], (n, 1))
    speed = float(np.hypot(10.0, 5.0))
    est = estimate_attitude(
        t,
        gyro,
        f,
        speed_mps=np.full(n, speed),
        speed_rate_mps2=np.zeros(n),
        velocity_enu_mps=vel,
        q0_xyzw=[0, 0, 0, 1],
        smooth=False,
        method="steps",
    )
    cfg = AttitudeConfig()
    flt = AttitudeFilter(cfg, [0, 0, 0, 1])
    course = np.arctan2(5.0, 10.0)
    rates = step_rates(t, gyro)
    for k in range(1, n):
        w_c = max(0.0, 1.0 - abs(gyro[k, 2]) / cfg.course_max_yaw_rate_radps)
        r, fk = rates[k - 1], f[k]
        flt.step(0.01, r[0], r[1], r[2], fk[0], fk[1], fk[2], speed, 0.0, course, w_c)
    assert np.allclose(flt.quaternion, est.quaternion_xyzw[-1], atol=1e-12)


@pytest.fixture(scope="module")
def moving_truth() -> Truth:
    trk = SyntheticTrack()
    t = np.arange(0.0, 120.0, 0.01)
    return trk.truth(t)


def test_drift_correction_beats_gyro_alone(moving_truth: Truth) -> None:
    tr = moving_truth
    rng = np.random.default_rng(6)
    n = tr.t_s.size
    gyro = tr.gyro_radps + np.array([0.004, -0.003, 0.005]) + rng.normal(0.0, 0.002, (n, 3))
    f = tr.specific_force_mps2 + rng.normal(0.0, 0.05, (n, 3))
    speed = np.linalg.norm(tr.velocity_enu_mps, axis=1)
    speed_rate = np.sum(tr.velocity_enu_mps * tr.accel_enu_mps2, axis=1) / speed
    q_gyro = integrate_gyro(tr.t_s, gyro, tr.quaternion_xyzw[0])
    # Start 20 deg off in yaw and 3 deg in roll: the smoothed estimate must not show the transient.
    q0 = euler_to_quaternion(tr.roll_rad[0] + 0.05, tr.pitch_rad[0], tr.yaw_rad[0] + 0.35)[0]
    est = estimate_attitude(
        tr.t_s,
        gyro,
        f,
        speed_mps=speed,
        speed_rate_mps2=speed_rate,
        velocity_enu_mps=tr.velocity_enu_mps,
        q0_xyzw=q0,
    )
    r_g, p_g, y_g = quaternion_to_euler(q_gyro)
    r_e, p_e, y_e = quaternion_to_euler(est.quaternion_xyzw)

    def rms(e: np.ndarray) -> float:
        return float(np.degrees(np.sqrt(np.mean(wrap_angle(e) ** 2))))

    heading_gyro, heading_fused = rms(y_g - tr.yaw_rad), rms(y_e - tr.yaw_rad)
    tilt_gyro = rms(r_g - tr.roll_rad) + rms(p_g - tr.pitch_rad)
    tilt_fused = rms(r_e - tr.roll_rad) + rms(p_e - tr.pitch_rad)
    assert heading_fused < 0.3
    assert heading_fused < heading_gyro / 10.0
    assert tilt_fused < 0.3
    assert tilt_fused < tilt_gyro / 5.0
    assert float(np.degrees(np.max(np.abs(wrap_angle(y_e[:200] - tr.yaw_rad[:200]))))) < 0.5
    # The gyro bias is recovered (z: only observable through the course, on the straights).
    assert np.allclose(est.gyro_bias_radps[n // 2], [0.004, -0.003, 0.005], atol=1e-3)


@pytest.mark.parametrize("smooth", [False, True])
def test_block_filter_matches_the_per_sample_filter(moving_truth: Truth, smooth: bool) -> None:
    # The vectorised offline door (corrections per 50 ms block in error-state form) against the
    # per-sample filter on the same data: the same estimate to well within the filter's own error.
    tr = moving_truth
    n = tr.t_s.size
    gyro, f, kw = noisy_attitude_inputs(tr)
    kw["smooth"] = smooth
    steps = estimate_attitude(tr.t_s, gyro, f, method="steps", **kw)  # type: ignore[arg-type]
    blocks = estimate_attitude(tr.t_s, gyro, f, method="blocks", **kw)  # type: ignore[arg-type]
    diff = np.degrees(_angle_between(steps.quaternion_xyzw, blocks.quaternion_xyzw))
    settled = tr.t_s > 60.0
    if smooth:
        # Both within 0.03 deg of the truth in roll/pitch/yaw (test above): they agree to 0.05 deg.
        assert np.sqrt(np.mean(diff**2)) < 0.05
        assert np.allclose(blocks.gyro_bias_radps[n // 2], steps.gyro_bias_radps[n // 2], atol=2e-4)
    else:
        # The causal filters converge from the same 20 deg / 3 deg start along the same path.
        assert np.sqrt(np.mean(diff[settled] ** 2)) < 0.5
    r_s, p_s, _ = quaternion_to_euler(steps.quaternion_xyzw)
    r_b, p_b, _ = quaternion_to_euler(blocks.quaternion_xyzw)
    tilt_s = np.sqrt(np.mean((r_s - tr.roll_rad)[settled] ** 2 + (p_s - tr.pitch_rad)[settled] ** 2))
    tilt_b = np.sqrt(np.mean((r_b - tr.roll_rad)[settled] ** 2 + (p_b - tr.pitch_rad)[settled] ** 2))
    assert tilt_b < 1.2 * tilt_s


def test_unknown_method_raises() -> None:
    t = np.arange(5) * 0.01
    with pytest.raises(FusionError):
        estimate_attitude(t, np.zeros((5, 3)), np.tile([0.0, 0.0, 9.8], (5, 1)), method="fast")


def test_segment_sums_equal_explicit_segment_loops() -> None:
    # Block sums of the offline filters: every segment's (weighted) row sum, checked against a plain
    # loop over irregular segments, with 1-D, 2-D and 3-D rows and a one-row segment at the end.
    from suspension_analysis.fusion.attitude import segment_sums

    rng = np.random.default_rng(5)
    starts = np.array([0, 3, 4, 11, 29, 30, 49])
    for shape in [(50,), (50, 4), (50, 3, 6)]:
        x = rng.normal(size=shape)
        w = rng.uniform(0.5, 2.0, 50)
        bounds = np.append(starts, 50)
        for weights in (None, w):
            got = segment_sums(x, starts, weights)
            assert got.shape == (starts.size,) + shape[1:]
            wx = x if weights is None else x * weights.reshape((-1,) + (1,) * (x.ndim - 1))
            for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
                assert np.allclose(got[i], wx[a:b].sum(axis=0), rtol=1e-13, atol=1e-13)


def test_chunked_prefix_scan_equals_sequential_product() -> None:
    # The scan runs per chunk and carries the product of the earlier chunks: with chunks of 7 (and a
    # short last chunk) it must still be the sequential product.
    from suspension_analysis.fusion.attitude import _prefix_product

    rng = np.random.default_rng(12)
    steps = Rotation.from_rotvec(rng.normal(0.0, 0.3, (52, 3))).as_quat()
    seq = [Rotation.from_quat(steps[0])]
    for q in steps[1:]:
        seq.append(seq[-1] * Rotation.from_quat(q))
    for chunk in (7, 52, 8192):
        got = Rotation.from_quat(_prefix_product(steps, chunk=chunk))
        ref = Rotation.from_quat(np.array([r.as_quat() for r in seq]))
        assert np.max((got.inv() * ref).magnitude()) < 1e-12
