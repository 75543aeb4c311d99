"""Round-trip and saturation tests of the vectorised inverse tyre model."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.tyre import TyreModel
from suspension_analysis.tyre.inverse import (
    inverse_combined,
    inverse_lateral,
    inverse_longitudinal,
)
from test.helpers.paths import shared_path

TIR = shared_path("tyre", "MagicFormula61_Parameters.tir")


@pytest.fixture(scope="module")
def model() -> TyreModel:
    return TyreModel.from_tir(TIR)


def _conditions(model: TyreModel, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Random operating points over the file's validity range, plus its corners."""
    rng = np.random.default_rng(seed)
    fz_lo, fz_hi = 0.05 * model.fz_nominal_n, model.fz_range_n[1]
    g_lo, g_hi = model.gamma_range_rad
    p_lo, p_hi = model.pressure_range_pa
    fz = rng.uniform(fz_lo, fz_hi, n)
    gamma = rng.uniform(g_lo, g_hi, n)
    p = rng.uniform(p_lo, p_hi, n)
    vx = rng.uniform(3.0, 90.0, n)
    corners = np.array(np.meshgrid([fz_lo, fz_hi], [g_lo, g_hi], [p_lo, p_hi])).reshape(3, -1)
    fz[:8], gamma[:8], p[:8] = corners
    return fz, gamma, p, vx, rng.uniform(0.02, 0.98, n)


@pytest.mark.parametrize("kappa", [0.0, 0.04, -0.08])
def test_lateral_round_trip_on_stable_branch(model: TyreModel, kappa: float) -> None:
    fz, gamma, p, vx, u = _conditions(model, 3000, 5)
    left = inverse_lateral(model, 1e9, fz, gamma, vx, p, kappa)
    right = inverse_lateral(model, -1e9, fz, gamma, vx, p, kappa)
    assert left.saturated.all() and right.saturated.all()
    assert np.all(left.peak_force_n > 0) and np.all(right.peak_force_n < 0)
    # PKY1 < 0: the positive-force peak is at negative slip angle
    assert np.all(left.peak_slip < right.peak_slip)
    alpha = right.peak_slip + u * (left.peak_slip - right.peak_slip)
    _, fy = model.fx_fy(fz, kappa, alpha, gamma, vx=vx, p=p)
    res = inverse_lateral(model, fy, fz, gamma, vx, p, kappa)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.slip, alpha, rtol=0, atol=1e-8)
    assert np.all(res.utilisation <= 1.0)


def test_longitudinal_round_trip_on_stable_branch(model: TyreModel) -> None:
    fz, gamma, p, vx, u = _conditions(model, 3000, 6)
    alpha = np.linspace(-0.05, 0.05, fz.size)
    hi = inverse_longitudinal(model, 1e9, fz, gamma, vx, p, alpha)
    lo = inverse_longitudinal(model, -1e9, fz, gamma, vx, p, alpha)
    assert np.all(hi.peak_slip > 0) and np.all(lo.peak_slip < 0)
    kappa = lo.peak_slip + u * (hi.peak_slip - lo.peak_slip)
    fx, _ = model.fx_fy(fz, kappa, alpha, gamma, vx=vx, p=p)
    res = inverse_longitudinal(model, fx, fz, gamma, vx, p, alpha)
    np.testing.assert_allclose(res.slip, kappa, rtol=0, atol=1e-8)


def test_saturation_returns_peak(model: TyreModel) -> None:
    fz = np.array([3000.0, 6752.0, 12000.0])
    big = inverse_lateral(model, np.array([1e6, -1e6, 2e4]), fz)
    assert big.saturated.tolist() == [True, True, True]
    np.testing.assert_array_equal(big.slip, big.peak_slip)
    # the peak really is the largest force the tyre gives along a fine sweep
    sweep = np.linspace(-0.96, 0.96, 19201)
    _, fy = model.fx_fy(fz[:, None], 0.0, sweep[None, :])
    sweep_peak = np.array([fy[0].max(), fy[1].min(), fy[2].max()])
    assert np.all(np.abs(big.peak_force_n) >= np.abs(sweep_peak))  # never below a sampled value
    np.testing.assert_allclose(big.peak_force_n, sweep_peak, rtol=1e-7)
    assert np.all(big.utilisation > 1.0)
    exact = inverse_lateral(model, big.peak_force_n * (1 - 1e-9), fz)
    assert not exact.saturated.any()


def test_combined_round_trip_and_saturation(model: TyreModel) -> None:
    rng = np.random.default_rng(7)
    n = 400
    fz = rng.uniform(2000, 12000, n)
    kappa = rng.uniform(-0.04, 0.04, n)
    alpha = rng.uniform(-0.06, 0.06, n)
    fx, fy = model.fx_fy(fz, kappa, alpha, 0.0, vx=30.0)
    res = inverse_combined(model, fx, fy, fz, 0.0, 30.0)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.kappa, kappa, atol=1e-8)
    np.testing.assert_allclose(res.alpha_rad, alpha, atol=1e-8)
    # beyond the envelope: flagged, and the returned slips sit on the envelope along the ray
    angle = rng.uniform(-np.pi, np.pi, 50)
    tx, ty = 3.0 * fz[:50] * np.cos(angle), 3.0 * fz[:50] * np.sin(angle)  # |F| = 3 Fz: beyond any mu
    far = inverse_combined(model, tx, ty, fz[:50], 0.0, 30.0)
    assert far.saturated.all() and np.all(far.utilisation > 1.0)
    fxe, fye = model.fx_fy(fz[:50], far.kappa, far.alpha_rad, 0.0, vx=30.0)
    cross = fxe * ty - fye * tx
    assert np.all(np.abs(cross) / (np.hypot(fxe, fye) * np.hypot(tx, ty)) < 1e-3)  # on the ray
    assert np.all(np.hypot(fxe, fye) > 0.8 * fz[:50])  # and at the envelope, not near zero
