"""Sensor models: noise statistics from seeded runs."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.sim.errors import SimError
from suspension_analysis.sim.sensors import (
    GpsParams,
    ImuParams,
    PotParams,
    gauss_markov,
    gps_measure,
    imu_measure,
    pot_measure,
)


def test_imu_white_noise_and_bias_statistics() -> None:
    rng = np.random.default_rng(11)
    p = ImuParams(rate_hz=200.0, gyro_bias_walk=0.0, accel_bias_walk=0.0)
    n = 100_000
    truth_w = np.tile([0.1, -0.2, 0.3], (n, 1))
    truth_f = np.tile([1.0, 2.0, 9.8], (n, 1))
    gyro, acc = imu_measure(truth_w, truth_f, p, rng)
    # white noise: sigma = density * sqrt(rate)
    expect = np.full(3, p.gyro_noise_density * np.sqrt(200))
    assert np.std(gyro - truth_w, axis=0) == pytest.approx(expect, rel=0.02)
    assert np.std(acc - truth_f, axis=0) == pytest.approx(np.full(3, p.accel_sigma), rel=0.02)
    # turn-on bias: constant per run, spread over many seeds equals bias_sigma
    biases = np.array([imu_measure(truth_w[:10], truth_f[:10], p, np.random.default_rng(s))[1][:, 0].mean()
                       - 1.0 for s in range(400)])
    assert np.std(biases) == pytest.approx(np.hypot(p.accel_bias_sigma, p.accel_sigma / np.sqrt(10)), rel=0.1)


def test_imu_bias_random_walk_grows_with_sqrt_time() -> None:
    p = ImuParams(rate_hz=100.0, gyro_noise_density=0.0, gyro_bias_sigma=0.0, gyro_bias_walk=1e-3)
    n = 1000  # 10 s
    ends = np.array([imu_measure(np.zeros((n, 3)), np.zeros((n, 3)), p, np.random.default_rng(s))[0][-1]
                     for s in range(300)])
    # var after T seconds = K^2 T
    assert np.var(ends) == pytest.approx(1e-6 * (n - 1) / 100.0, rel=0.12)


def test_gauss_markov_variance_and_correlation() -> None:
    x = gauss_markov(200_000, 0.1, 0.5, 2.0, np.random.default_rng(5), 1)[:, 0]
    assert np.std(x) == pytest.approx(0.5, rel=0.05)
    lag1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert lag1 == pytest.approx(np.exp(-0.1 / 2.0), abs=0.005)


def test_gps_noise_and_covariance() -> None:
    p = GpsParams(bias_sigma_m=0.0, horizontal_sigma_m=0.3, vertical_sigma_m=0.6, velocity_sigma_mps=0.05)
    n = 50_000
    pos, vel, cov, vvar = gps_measure(np.zeros((n, 3)), np.zeros((n, 3)), p, np.random.default_rng(2))
    np.testing.assert_allclose(np.std(pos, axis=0), [0.3, 0.3, 0.6], rtol=0.02)
    np.testing.assert_allclose(np.std(vel, axis=0), [0.05, 0.05, 0.1], rtol=0.02)
    np.testing.assert_allclose(cov[0, [0, 4, 8]], [0.09, 0.09, 0.36])
    np.testing.assert_allclose(vvar, [0.0025, 0.0025, 0.01])
    # the bias wanders slowly: fix-to-fix differences are the white noise (2 sigma^2) plus the
    # Gauss-Markov step 2 sigma_b^2 (1 - exp(-dt / tau)), much smaller than the bias itself
    p2 = GpsParams(bias_sigma_m=2.0, bias_tau_s=100.0, horizontal_sigma_m=0.1)
    pos2, _, cov2, _ = gps_measure(np.zeros((n, 3)), np.zeros((n, 3)), p2, np.random.default_rng(3))
    step_var = 2 * 0.1**2 + 2 * 2.0**2 * (1 - np.exp(-0.1 / 100.0))
    assert np.std(np.diff(pos2[:, 0])) == pytest.approx(np.sqrt(step_var), rel=0.03)
    assert cov2[0, 0] == pytest.approx(0.1**2 + 2.0**2)


def test_gps_outage_windows() -> None:
    p = GpsParams(outages=((10.0, 5.0),))
    t = np.array([9.9, 10.0, 14.9, 15.0])
    np.testing.assert_array_equal(p.in_outage(t), [False, True, True, False])
    with pytest.raises(SimError):
        GpsParams(outages=((1.0, 0.0),))


def test_pot_quantisation_and_noise() -> None:
    p = PotParams(noise_sigma_m=2e-5, resolution_m=1e-5, offset_m=(0.02, 0.02, 0.03, 0.03))
    n = 100_000
    truth = np.tile([0.001, -0.002, 0.0005, 0.0], (n, 1))
    x = pot_measure(truth, p, np.random.default_rng(9))
    steps = x / p.resolution_m
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    err = x - truth - np.array(p.offset_m)
    # noise plus uniform quantisation error: var = sigma^2 + q^2 / 12
    np.testing.assert_allclose(np.std(err, axis=0), np.sqrt(2e-5**2 + 1e-10 / 12), rtol=0.02)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=3e-7)
