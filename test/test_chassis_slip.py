"""Slip per corner from the inverse tyre model (round trip) and the kinematic slip angle."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.chassis.slip import invert_slip, kinematic_slip_angle, rear_slip_check
from suspension_analysis.tyre.model import TyreModel, load_tir


@pytest.fixture(scope="module")
def tyre(shared_data: Callable[..., Path]) -> TyreModel:
    return load_tir(shared_data("tyre", "MagicFormula61_Parameters.tir"))


def test_round_trip_forward_inverse(tyre: TyreModel) -> None:
    rng = np.random.default_rng(11)
    n = 50
    fz = rng.uniform(2000, 6000, (n, 4))
    kappa = rng.uniform(-0.04, 0.04, (n, 4))
    alpha = rng.uniform(-0.06, 0.06, (n, 4))
    gamma = rng.uniform(-0.03, 0.03, (n, 4))
    vx = rng.uniform(20, 60, (n, 4))
    p = np.full(4, 2.2e5)
    fx, fy = tyre.fx_fy(fz, kappa, alpha, gamma, vx=vx, p=p)
    out = invert_slip(tyre, tyre, fx, fy, fz, gamma, vx, p, np.full((n, 4), 50.0), np.full((n, 4), 50.0))
    np.testing.assert_allclose(out.slip_angle_rad, -alpha, atol=1e-6)  # contract sign = -MF sign
    np.testing.assert_allclose(out.slip_ratio, kappa, atol=1e-6)
    assert not out.saturated.any()
    assert np.all((out.grip_utilisation > 0) & (out.grip_utilisation < 1))
    # std = sigma_F / stiffness: 50 N over a cornering stiffness of order 1e5 N/rad.
    assert np.all((out.slip_angle_std_rad > 1e-5) & (out.slip_angle_std_rad < 1e-2))


def test_saturation_and_undefined(tyre: TyreModel) -> None:
    fz = np.full((2, 4), 3000.0)
    fy = np.full((2, 4), 1e5)  # far beyond any tyre
    vx = np.full((2, 4), 40.0)
    vx[1, 0] = 0.5  # too slow: undefined
    out = invert_slip(tyre, tyre, np.zeros((2, 4)), fy, fz, np.zeros((2, 4)), vx, np.full(4, 2.2e5))
    assert out.saturated[0].all()
    assert np.isnan(out.slip_angle_rad[1, 0]) and np.isfinite(out.slip_angle_rad[1, 1])
    assert np.all(out.grip_utilisation[0] > 1)


def test_kinematic_slip_angle_and_check() -> None:
    v = np.zeros((1, 4, 3))
    v[0, :, 0] = 40.0
    v[0, :, 1] = 40.0 * np.tan(0.02)  # sliding left at 0.02 rad
    toe = np.array([0.0, 0.0, 0.003, 0.003])
    a = kinematic_slip_angle(v, toe)[0]
    # Velocity 0.02 rad left of the wheels: the wheels point right of it, slip angle -0.02 (contract sign).
    # Toe-in turns the rear-left wheel right (further from the velocity), the rear-right wheel left.
    np.testing.assert_allclose(a, [-0.02, -0.02, -0.023, -0.017], atol=1e-12)
    chk = rear_slip_check(a[None] + 0.001, a[None])
    np.testing.assert_allclose(chk.rms_rad, 0.001)
    np.testing.assert_allclose(chk.mean_rad, 0.001)


def test_two_tyres_one_per_axle_and_chunks(tyre: TyreModel, monkeypatch: pytest.MonkeyPatch) -> None:
    """Different tyres per axle are inverted per axle (same tyre: one call for the four corners), and the
    row chunks of the solver change nothing."""
    import suspension_analysis.chassis.slip as slip_mod

    rear = tyre.with_scaling(LMUY=0.85, LKY=1.1)
    rng = np.random.default_rng(12)
    n = 300
    fz = rng.uniform(2000, 6000, (n, 4))
    kappa, alpha = rng.uniform(-0.04, 0.04, (n, 4)), rng.uniform(-0.06, 0.06, (n, 4))
    gamma, vx = rng.uniform(-0.03, 0.03, (n, 4)), rng.uniform(20, 60, (n, 4))
    vx[:5, 1] = 0.5  # too slow: NaN
    p = np.array([2.2e5, 2.3e5, 2.0e5, 2.1e5])
    fx, fy = tyre.fx_fy(fz, kappa, alpha, gamma, vx=vx, p=p)
    fxr, fyr = rear.fx_fy(fz, kappa, alpha, gamma, vx=vx, p=p)
    fx[:, 2:], fy[:, 2:] = fxr[:, 2:], fyr[:, 2:]
    fx[::7] *= 3.0  # some beyond the envelope
    std = np.full((n, 4), 50.0)
    both = invert_slip(tyre, rear, fx, fy, fz, gamma, vx, p, std, std)
    front_only = invert_slip(tyre, tyre, fx, fy, fz, gamma, vx, p, std, std)
    rear_only = invert_slip(rear, rear, fx, fy, fz, gamma, vx, p, std, std)
    monkeypatch.setattr(slip_mod, "SLIP_CHUNK_ROWS", 64)
    chunked = invert_slip(tyre, rear, fx, fy, fz, gamma, vx, p, std, std)
    assert both.saturated.any() and np.isnan(both.slip_angle_rad[:5, 1]).all()
    for a, b in ((both.slip_angle_rad, chunked.slip_angle_rad), (both.saturated, chunked.saturated)):
        np.testing.assert_array_equal(a, b)
    for got, ref, cols in ((both, front_only, slice(0, 2)), (both, rear_only, slice(2, 4))):
        np.testing.assert_array_equal(got.saturated[:, cols], ref.saturated[:, cols])
        np.testing.assert_allclose(got.slip_angle_rad[:, cols], ref.slip_angle_rad[:, cols], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.slip_ratio[:, cols], ref.slip_ratio[:, cols], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.slip_angle_std_rad[:, cols], ref.slip_angle_std_rad[:, cols], rtol=1e-12)
    free = ~both.saturated & np.isfinite(both.slip_angle_rad)
    free[::7] = False  # the scaled targets: other slips
    np.testing.assert_allclose(both.slip_angle_rad[free], -alpha[free], atol=1e-6)
