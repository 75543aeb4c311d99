"""Tyre forces, yaw moment, balance flag and corner phases against closed-form cases."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.chassis.balance import (
    BALANCE_NEUTRAL,
    BALANCE_OVERSTEER,
    BALANCE_UNDERSTEER,
    PHASE_APEX,
    PHASE_ENTRY,
    PHASE_EXIT,
    PHASE_NONE,
    balance_flag,
    corner_phases,
    phase_balance,
)
from suspension_analysis.chassis.forces import TyreForces, load_share, tyre_forces, yaw_moment
from suspension_analysis.chassis.model_errors import ChassisModelError

R = np.array(
    [(1.411, 0.5172, -0.3249), (1.411, -0.5172, -0.3249), (-1.614, 0.494, -0.3449), (-1.614, -0.494, -0.3449)]
)
M = 955.5
A, B = 1.411, 1.614


def _forces(f: list[float], mz: float, fz: list[float], v: float = 0.0, cda: float = 0.0) -> TyreForces:
    return tyre_forces([f], [mz], [v], [fz], M, R, cda, 1.2, 0.0, 0.56)


def test_steady_cornering_lateral_forces() -> None:
    fz = [2000.0, 3000.0, 1800.0, 2600.0]
    out = _forces([0.0, 20.0, 9.81], 0.0, fz)
    fy = out.fy_n[0]
    assert fy.sum() == pytest.approx(M * 20.0)
    # No yaw acceleration: the tyre forces make no yaw moment.
    assert yaw_moment(out.fx_n, out.fy_n, R)[0] == pytest.approx(0.0, abs=1e-6)
    assert fy[0] + fy[1] == pytest.approx(B / (A + B) * M * 20.0)
    assert fy[0] / fy[1] == pytest.approx(2000.0 / 3000.0)  # load share, not halves


def test_yaw_acceleration_moves_lateral_force_forwards() -> None:
    out = _forces([0.0, 0.0, 9.81], 1140.0 * 2.0, [2500.0] * 4)
    fy = out.fy_n[0]
    assert fy.sum() == pytest.approx(0.0, abs=1e-9)
    assert yaw_moment(out.fx_n, out.fy_n, R)[0] == pytest.approx(2280.0)


def test_straight_braking_and_traction_split() -> None:
    fz = [3000.0, 3000.0, 1500.0, 1500.0]
    out = _forces([-30.0, 0.0, 9.81], 0.0, fz, v=60.0, cda=1.3)
    fx = out.fx_n[0]
    drag = 0.5 * 1.2 * 1.3 * 3600.0
    assert fx.sum() == pytest.approx(-30.0 * M + drag)
    assert (fx[0] + fx[1]) / fx.sum() == pytest.approx(0.56)
    assert fx[0] == pytest.approx(fx[1])
    assert out.fy_n[0] == pytest.approx(np.zeros(4), abs=1e-9)
    trac = _forces([5.0, 0.0, 9.81], 0.0, fz).fx_n[0]
    assert trac[:2] == pytest.approx([0.0, 0.0]) and trac.sum() == pytest.approx(5.0 * M)


def test_asymmetric_traction_yaw_moment() -> None:
    fz = [2500.0, 2500.0, 1000.0, 3000.0]
    # With the coupling, the lateral forces balance the yaw moment of the uneven Fx split.
    out = tyre_forces([[5.0, 0.0, 9.81]], [0.0], [0.0], [fz], M, R, 0.0, 1.2, 0.0, 0.56, fx_yaw_coupling=True)
    assert yaw_moment(out.fx_n, out.fy_n, R, fx_yaw_coupling=True)[0] == pytest.approx(0.0, abs=1e-6)
    assert abs(out.fy_n[0].sum()) < 1e-9 and abs(out.fy_n[0, 0]) > 10.0
    # Without (default), the Fx split makes no yaw moment and needs no lateral force.
    plain = _forces([5.0, 0.0, 9.81], 0.0, fz)
    np.testing.assert_allclose(plain.fy_n[0], 0.0, atol=1e-9)
    assert yaw_moment(plain.fx_n, plain.fy_n, R)[0] == pytest.approx(0.0, abs=1e-9)


def test_forces_validate() -> None:
    with pytest.raises(ChassisModelError):
        tyre_forces([[0, 0, 9.8]], [0.0], [0.0], [[1, 1, 1, 1]], M, R, 0.0, 1.2, 1.5, 0.5)
    assert load_share(np.array([[0.0, 0.0, 1.0, 3.0]])).tolist() == [[0.5, 0.5, 0.25, 0.75]]


def test_balance_flag() -> None:
    mz = np.array([300.0, -300.0, 300.0, -300.0, 100.0, 500.0])
    r = np.array([0.5, 0.5, -0.5, -0.5, 0.5, 0.0])
    assert balance_flag(mz, r).tolist() == [
        BALANCE_OVERSTEER,
        BALANCE_UNDERSTEER,
        BALANCE_UNDERSTEER,
        BALANCE_OVERSTEER,
        BALANCE_NEUTRAL,
        BALANCE_NEUTRAL,
    ]
    assert balance_flag(mz, r, threshold_nm=400.0).tolist()[:4] == [0, 0, 0, 0]


def test_corner_phases_and_fractions() -> None:
    t = np.arange(0, 10, 0.01)
    ay = np.where((t >= 2) & (t < 6), 15.0, 0.0)
    ay[(t > 8) & (t < 8.2)] = 12.0  # too short to be a corner
    v = 60 - 10 * np.exp(-np.square(t - 4.5))
    ph = corner_phases(t, v, ay, apex_fraction=0.25)
    assert ph[t < 2].tolist() == [PHASE_NONE] * int(np.sum(t < 2))
    assert set(ph[(t > 8) & (t < 8.2)].tolist()) == {PHASE_NONE}
    inside = (t >= 2) & (t < 6)
    t_apex = t[inside][ph[inside] == PHASE_APEX]
    assert t_apex.min() == pytest.approx(4.0, abs=0.02) and t_apex.max() == pytest.approx(5.0, abs=0.02)
    assert np.all(ph[(t >= 2) & (t < 3.9)] == PHASE_ENTRY) and np.all(ph[(t > 5.1) & (t < 6)] == PHASE_EXIT)
    flag = np.where(t < 4.5, BALANCE_OVERSTEER, BALANCE_UNDERSTEER).astype(np.uint8)
    pb = phase_balance(t, ph, flag)
    np.testing.assert_allclose(pb.fractions[0], [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(pb.fractions[1], [0, 0.5, 0.5], atol=0.02)
    np.testing.assert_allclose(pb.fractions[2], [0, 1, 0], atol=1e-9)
    assert pb.seconds.sum() == pytest.approx(4.0, abs=0.02)
