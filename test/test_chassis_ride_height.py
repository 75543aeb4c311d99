"""Ride heights (both methods), transmissibility and damper histograms against analytic cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lsim
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.ride_height import (
    heave_and_rake,
    plane_operator,
    ride_heights_from_potentiometers,
    ride_heights_kinematic,
)
from suspension_analysis.chassis.transmissibility import (
    base_excitation_magnitude,
    damper_histograms,
    transmissibility,
)

C = np.array(
    [(1.411, 0.5172, -0.3249), (1.411, -0.5172, -0.3249), (-1.614, 0.494, -0.3449), (-1.614, -0.494, -0.3449)]
)
P = np.array(
    [(1.211, 0.15, -0.3145), (1.211, -0.15, -0.3145), (-1.314, 0.07, -0.2895), (-1.314, -0.07, -0.2895)]
)
FZ0 = np.array([2500.0, 2500.0, 2185.0, 2185.0])
KT = np.full(4, 340e3)


def test_pure_heave_potentiometers() -> None:
    xw = np.full((1, 4), 0.003)
    fz = FZ0 + 340.0  # 1 mm of extra tyre squash
    out = ride_heights_from_potentiometers(xw, fz[None], FZ0, KT, C, P)
    np.testing.assert_allclose(out.ride_height_m, -0.004, atol=1e-12)
    assert out.heave_m[0] == pytest.approx(-0.004) and out.rake_m[0] == pytest.approx(0.0, abs=1e-12)
    assert out.roll_rad[0] == pytest.approx(0.0, abs=1e-12) and out.pitch_rad[0] == pytest.approx(
        0.0, abs=1e-12
    )


def test_pure_roll_and_pitch_plane() -> None:
    roll, pitch = 0.01, -0.004  # right side down, nose up
    dz = C[:, 1] * roll - C[:, 0] * pitch
    out = ride_heights_from_potentiometers(-dz[None], FZ0[None], FZ0, KT, C, P)
    np.testing.assert_allclose(out.ride_height_m[0], P[:, 1] * roll - P[:, 0] * pitch, atol=1e-12)
    assert out.roll_rad[0] == pytest.approx(np.arctan(roll)) and out.pitch_rad[0] == pytest.approx(
        np.arctan(pitch)
    )
    _heave, rake = heave_and_rake(out.ride_height_m)
    assert rake[0] == pytest.approx(-(P[2, 0] - P[0, 0]) * pitch)
    op = plane_operator(C[:, :2], C[:, :2])
    np.testing.assert_allclose(op @ dz, dz, atol=1e-12)  # a true plane is reproduced exactly


def test_kinematic_method_heave_and_roll_oscillation() -> None:
    fs, f = 200.0, 2.0
    t = np.arange(0, 10, 1 / fs)
    w = 2 * np.pi * f
    heave = 0.004 * np.sin(w * t)
    roll = 0.01 * np.sin(w * t + 0.5)
    v = np.zeros((t.size, 3))
    v[:, 0] = 50.0
    v[:, 2] = 0.004 * w * np.cos(w * t)
    omega = np.zeros((t.size, 3))
    omega[:, 0] = 0.01 * w * np.cos(w * t + 0.5)
    rot = Rotation.from_euler("x", roll[:, None]).as_matrix()
    out = ride_heights_kinematic(t, v, omega, rot, P, highpass_hz=0.3)
    want = (
        heave[:, None] + np.sin(roll)[:, None] * P[None, :, 1] + (np.cos(roll)[:, None] - 1) * P[None, :, 2]
    )
    inner = slice(400, -400)
    np.testing.assert_allclose(out.ride_height_m[inner], want[inner] - want[inner].mean(axis=0), atol=2e-4)


def test_transmissibility_recovers_sdof() -> None:
    fs, fn, zeta = 200.0, 4.0, 0.3
    wn = 2 * np.pi * fn
    rng = np.random.default_rng(7)
    t = np.arange(0, 120, 1 / fs)
    x = np.cumsum(rng.normal(size=t.size)) * 1e-4  # rough road (random walk)
    x -= np.linspace(x[0], x[-1], t.size)
    _, y, _ = lsim(([2 * zeta * wn, wn * wn], [1, 2 * zeta * wn, wn * wn]), x, t)
    y = y + rng.normal(scale=1e-5, size=t.size)
    out = transmissibility(fs, x, y)
    assert out.natural_frequency_hz == pytest.approx(fn, rel=0.05)
    assert out.damping_ratio == pytest.approx(zeta, rel=0.15)
    band = (out.frequency_hz > 1) & (out.frequency_hz < 10)
    np.testing.assert_allclose(
        out.magnitude[band], base_excitation_magnitude(out.frequency_hz[band], fn, zeta), rtol=0.15
    )
    assert np.all(out.coherence[band] > 0.9)


def test_damper_histograms() -> None:
    v = np.zeros((1000, 4))
    v[:100, 0] = 0.01  # bump low
    v[100:300, 0] = 0.1  # bump high
    v[300:700, 0] = -0.01
    v[700:, 0] = -0.5  # beyond the limit: outer bin
    v[:, 1] = np.nan
    h = damper_histograms(v)
    assert (h[0].bump_low, h[0].bump_high, h[0].rebound_low, h[0].rebound_high) == pytest.approx(
        (10, 20, 40, 30)
    )
    assert h[0].percent.sum() == pytest.approx(100.0) and h[0].percent[0] == pytest.approx(30.0)
    assert h[1].percent.sum() == 0.0


def test_linear_detrend_equals_scipy() -> None:
    from scipy.signal import detrend

    from suspension_analysis.chassis.ride_height import _detrend_linear

    rng = np.random.default_rng(11)
    for shape in [(5001, 4), (64,), (300, 2, 3)]:
        ramp = 0.01 * np.arange(shape[0]).reshape((-1,) + (1,) * (len(shape) - 1))
        x = np.cumsum(rng.normal(size=shape), axis=0) + 3.0 + ramp
        ref = detrend(x, axis=0, type="linear")
        np.testing.assert_allclose(_detrend_linear(x), ref, rtol=0, atol=1e-10 * np.abs(x).max())
