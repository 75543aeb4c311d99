"""Welch spectra of the transmissibility against scipy.signal's welch / csd / coherence."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import coherence, csd, welch

from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.transmissibility import transmissibilities, transmissibility, welch_spectra


@pytest.mark.parametrize(("n", "nper"), [(4000, 800), (1000, 64), (5001, 257), (801, 800)])
def test_welch_spectra_equal_scipy(n: int, nper: int) -> None:
    rng = np.random.default_rng(n)
    x = rng.normal(size=(3, n)) + np.array([[0.0], [2.0], [-5.0]])  # offsets: the segment detrend matters
    y = 0.5 * np.roll(x, 3, axis=1) + rng.normal(size=(3, n))
    f, sxx, syy, sxy = welch_spectra(x, y, 200.0, nper)
    f_ref, pxy = csd(x, y, fs=200.0, nperseg=nper)
    np.testing.assert_array_equal(f, f_ref)
    np.testing.assert_allclose(sxy, pxy, rtol=1e-12, atol=1e-12 * np.abs(pxy).max())
    np.testing.assert_allclose(sxx, welch(x, fs=200.0, nperseg=nper)[1], rtol=1e-12)
    np.testing.assert_allclose(syy, welch(y, fs=200.0, nperseg=nper)[1], rtol=1e-12)
    coh = coherence(x, y, fs=200.0, nperseg=nper)[1]
    np.testing.assert_allclose(np.abs(sxy) ** 2 / sxx / syy, coh, rtol=1e-10, atol=1e-12)


def _sdof(rng: np.random.Generator, n: int, fs: float, fn: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Base-excited mass-spring-damper driven by white road acceleration: (input, output) accelerations."""
    from scipy.signal import lsim

    w = 2 * np.pi * fn
    t = np.arange(n) / fs
    u = rng.normal(size=n)
    # x'' = -2 z w (x' - u') - w^2 (x - u): transfer (2 z w s + w^2) / (s^2 + 2 z w s + w^2), same for accelerations
    _, y, _ = lsim(([2 * zeta * w, w * w], [1.0, 2 * zeta * w, w * w]), u, t)
    return u, y


def test_transmissibilities_equal_one_channel_calls_and_find_the_resonance() -> None:
    rng = np.random.default_rng(3)
    pairs = [_sdof(rng, 20000, 200.0, fn, 0.3) for fn in (2.0, 3.0, 4.0)]
    x = np.column_stack([p[0] for p in pairs])
    y = np.column_stack([p[1] for p in pairs])
    many = transmissibilities(200.0, x, y)
    for j, (fn, r) in enumerate(zip((2.0, 3.0, 4.0), many, strict=True)):
        one = transmissibility(200.0, x[:, j], y[:, j])
        np.testing.assert_allclose(r.magnitude, one.magnitude, rtol=1e-12)
        np.testing.assert_allclose(r.coherence, one.coherence, rtol=1e-12)
        assert r.natural_frequency_hz == pytest.approx(one.natural_frequency_hz, rel=1e-9)
        assert r.natural_frequency_hz == pytest.approx(fn, rel=0.05)
        assert r.damping_ratio == pytest.approx(0.3, rel=0.2)
    # a gap in one channel: each channel on its own finite samples
    x[100:300, 1] = np.nan
    gap = transmissibilities(200.0, x, y)
    ok = np.isfinite(x[:, 1])
    ref = transmissibility(200.0, x[ok, 1], y[ok, 1])
    np.testing.assert_allclose(gap[1].magnitude, ref.magnitude, rtol=1e-12)
    np.testing.assert_allclose(gap[0].magnitude, many[0].magnitude, rtol=1e-12)
    x[10:, 2] = np.nan
    with pytest.raises(ChassisModelError, match="channel 2"):
        transmissibilities(200.0, x, y)
