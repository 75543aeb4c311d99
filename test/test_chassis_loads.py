"""Corner loads against closed-form cases: steady cornering, straight braking, pure heave, pure roll."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from suspension_analysis.chassis.aero_fit import AeroOffsetFit, AeroPrior
from suspension_analysis.chassis.loads import (
    FitRows,
    G,
    LoadTransferParams,
    PotentiometerLoads,
    fuse_loads,
    model_corner_loads,
    offset_jacobian,
    potentiometer_corner_loads,
    shared_load_var,
    standstill_mask,
)
from suspension_analysis.chassis.model_errors import ChassisModelError

CORNERS_XYZ = (
    (1.411, 0.5172, -0.3249),
    (1.411, -0.5172, -0.3249),
    (-1.614, 0.494, -0.3449),
    (-1.614, -0.494, -0.3449),
)
MASS = 955.5
H = 0.3349
A, B = 1.411, 1.614
W = MASS * G
STATIC = (W * B / (A + B) / 2,) * 2 + (W * A / (A + B) / 2,) * 2
PARAMS = LoadTransferParams(MASS, STATIC, CORNERS_XYZ, H, 123000.0, 96000.0, 2.726, 3.074, 1.2)
R = np.array(CORNERS_XYZ)


def test_static_loads_at_rest() -> None:
    out = model_corner_loads([[0.0, 0.0, G]], [0.0], PARAMS)
    np.testing.assert_allclose(out.total_n[0], STATIC, rtol=1e-12)
    # Static loads balance the pitch moment about the CoG.
    assert abs(out.total_n[0] @ R[:, 0]) < 1e-9 * W


def test_steady_cornering_closed_form() -> None:
    ay, v = 25.0, 50.0
    out = model_corner_loads([[0.0, ay, G]], [v], PARAMS)
    fz = out.total_n[0]
    down = 0.5 * 1.2 * v * v * (2.726 + 3.074)
    # Vertical balance: weight plus downforce.
    assert fz.sum() == pytest.approx(W + down, rel=1e-12)
    # Roll balance about the CoG: the lateral tyre forces (sum m*ay) act h below it.
    assert fz @ R[:, 1] == pytest.approx(-H * MASS * ay, rel=1e-9)
    # Axle split by roll stiffness.
    share_f = 123000.0 / (123000.0 + 96000.0)
    t_f, t_r = 2 * 0.5172, 2 * 0.494
    assert (fz[1] - fz[0]) / 2 == pytest.approx(MASS * ay * H * share_f / t_f, rel=1e-12)
    assert (fz[3] - fz[2]) / 2 == pytest.approx(MASS * ay * H * (1 - share_f) / t_r, rel=1e-12)
    assert out.lateral_n[0].sum() == pytest.approx(0.0, abs=1e-9)


def test_roll_centres_keep_roll_balance_and_move_transfer() -> None:
    p = LoadTransferParams(
        MASS,
        STATIC,
        CORNERS_XYZ,
        H,
        123000.0,
        96000.0,
        roll_centre_height_front_m=0.03,
        roll_centre_height_rear_m=0.06,
    )
    fz = model_corner_loads([[0.0, 20.0, G]], [0.0], p).total_n[0]
    assert fz @ R[:, 1] == pytest.approx(-H * MASS * 20.0, rel=1e-9)


def test_unsprung_split_and_drag_keep_the_balances() -> None:
    p = LoadTransferParams(
        MASS,
        STATIC,
        CORNERS_XYZ,
        H,
        123000.0,
        96000.0,
        2.726,
        3.074,
        1.2,
        drag_area_m2=1.3,
        unsprung_axle_kg=(72.0, 76.0),
        unsprung_height_m=(0.34, 0.345),
    )
    v, ax, ay = 60.0, -20.0, 15.0
    fz = model_corner_loads([[ax, ay, G]], [v], p).total_n[0]
    drag = 0.5 * 1.2 * 1.3 * v * v
    assert fz @ R[:, 1] == pytest.approx(-H * MASS * ay, rel=1e-9)
    # Pitch balance: the tyres push with m ax + D at the road; the downforce acts at its axles.
    down_f, down_r = 0.5 * 1.2 * v * v * 2.726, 0.5 * 1.2 * v * v * 3.074
    assert fz @ R[:, 0] == pytest.approx(-H * (MASS * ax + drag) + A * down_f - B * down_r, rel=1e-9)
    # The unsprung masses' share goes to their own axle: less front transfer than the plain split.
    plain = model_corner_loads([[ax, ay, G]], [v], PARAMS).total_n[0]
    share_f = 123000.0 / (123000.0 + 96000.0)
    ms, hs = MASS - 148.0, (MASS * H - 72.0 * 0.34 - 76.0 * 0.345) / (MASS - 148.0)
    want_f = (72.0 * 0.34 + ms * hs * share_f) * ay / (2 * 0.5172)
    assert (fz[1] - fz[0]) / 2 == pytest.approx(want_f, rel=1e-12)
    assert abs((fz[1] - fz[0]) - (plain[1] - plain[0])) < 0.05 * (plain[1] - plain[0])


def test_straight_braking_closed_form() -> None:
    ax = -30.0
    fz = model_corner_loads([[ax, 0.0, G]], [0.0], PARAMS).total_n[0]
    assert fz.sum() == pytest.approx(W, rel=1e-12)
    # Pitch balance: sum x_i Fz_i = -h * sum Fx = -h m ax.
    assert fz @ R[:, 0] == pytest.approx(-H * MASS * ax, rel=1e-9)
    assert fz[0] - STATIC[0] == pytest.approx(-MASS * ax * H / (A + B) / 2, rel=1e-12)
    assert fz[0] == pytest.approx(fz[1]) and fz[2] == pytest.approx(fz[3])


def test_pure_heave_scales_static() -> None:
    fz = model_corner_loads([[0.0, 0.0, G + 4.0]], [0.0], PARAMS).total_n[0]
    np.testing.assert_allclose(fz, np.array(STATIC) * (G + 4.0) / G, rtol=1e-12)


def test_model_rejects_bad_shapes() -> None:
    with pytest.raises(ChassisModelError):
        model_corner_loads(np.zeros((3, 2)), np.zeros(3), PARAMS)
    with pytest.raises(ChassisModelError):
        model_corner_loads(np.zeros((3, 3)), np.zeros(4), PARAMS)
    with pytest.raises(ChassisModelError):
        LoadTransferParams(-1.0, STATIC, CORNERS_XYZ, H, 1.0, 1.0)


KW = np.array([350e3, 350e3, 210e3, 210e3])
MR = np.array([1.4, 1.4, 1.3, 1.3])
MU = np.array([36.0, 36.0, 38.0, 38.0])
TRACK = (2 * 0.5172, 2 * 0.494)


def _pot(travel: np.ndarray, fc: np.ndarray | None = None, **kw: Any) -> PotentiometerLoads:
    n = travel.shape[0]
    t = np.arange(n) * 0.005
    fc = np.full((n, 4), G) if fc is None else fc
    return potentiometer_corner_loads(t, travel, MR, KW, STATIC, MU, fc, TRACK, **kw)


def test_potentiometer_pure_heave_and_calibration_window() -> None:
    n = 200
    offset = np.array([0.01, 0.011, 0.009, 0.012])
    xd = np.tile(offset, (n, 1))
    xd[100:] += 0.004  # 4 mm of damper bump on all four
    cal = np.zeros(n, bool)
    cal[:50] = True
    out = _pot(xd, calibration=cal, arb_roll_stiffness_nm_per_rad=(60e3, 40e3), calibration_samples=50)
    assert out.offset_source == "window"
    np.testing.assert_allclose(out.static_damper_travel_m, offset)
    np.testing.assert_allclose(out.total_n[10], STATIC, atol=1e-6)
    # Heave: no anti-roll bar force, wheel rate times wheel travel.
    np.testing.assert_allclose(out.total_n[-10], np.array(STATIC) + KW * MR * 0.004, rtol=1e-9)


def test_potentiometer_pure_roll_gives_roll_stiffness() -> None:
    n, phi = 100, 0.004
    k_roll = (380e3, 230e3)
    k_bar = [(k_roll[i] - KW[2 * i] * TRACK[i] ** 2 / 2) for i in range(2)]
    # Body roll phi (right side down) compresses the right wheels by phi t / 2 and extends the left ones.
    xw = np.array([-phi * TRACK[0] / 2, phi * TRACK[0] / 2, -phi * TRACK[1] / 2, phi * TRACK[1] / 2])
    xd = np.tile(xw / MR, (n, 1))
    out = _pot(xd, static_damper_travel_m=np.zeros(4), arb_roll_stiffness_nm_per_rad=tuple(k_bar))
    d = out.total_n[50] - np.array(STATIC)
    # Roll moment the axle resists: -sum y_i dFz_i = K_roll * phi.
    assert -(d[:2] @ R[:2, 1]) == pytest.approx(k_roll[0] * phi, rel=1e-9)
    assert -(d[2:] @ R[2:, 1]) == pytest.approx(k_roll[1] * phi, rel=1e-9)
    assert d.sum() == pytest.approx(0.0, abs=1e-6)


def test_potentiometer_unsprung_inertia_and_damping() -> None:
    t = np.arange(400) * 0.005
    f = 5.0
    xw = 0.002 * np.sin(2 * np.pi * f * t)
    xd = np.tile(xw[:, None] / MR[None, :], (1, 1))
    fc = np.full((400, 4), G + 3.0)
    c = np.array([4300.0, 4300.0, 3450.0, 3450.0])
    out = potentiometer_corner_loads(
        t, xd, MR, KW, STATIC, MU, fc, TRACK, static_damper_travel_m=np.zeros(4), wheel_damping_n_s_per_m=c
    )
    vw = 0.002 * 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    aw = -0.002 * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t)
    want = np.array(STATIC)[None] + KW * xw[:, None] + c * vw[:, None] + MU * (3.0 + aw[:, None])
    np.testing.assert_allclose(out.total_n[20:-20], want[20:-20], rtol=2e-3)


def test_potentiometer_fitted_offset_and_missing() -> None:
    """At zero speed the joint fit has no aero to see: its offsets make the potentiometer loads the
    no-aero model's (to the flat offset prior's 1e-9 relative pull)."""
    n = 100
    xd = np.full((n, 4), 0.02)
    xd[5, 2] = np.nan
    model = np.tile(np.array(STATIC) + 100.0, (n, 1))
    rows = FitRows(model, np.full((n, 4), 250.0), np.zeros(n), np.zeros(n), np.zeros(n))
    arb = (60e3, 40e3)
    fit = AeroOffsetFit(offset_jacobian(MR, KW, TRACK, arb), 3.0, AeroPrior.of(2.7, 3.1, 0.3), 1.0)
    out = _pot(xd, fit_rows=rows, aero_fit=fit, arb_roll_stiffness_nm_per_rad=arb)
    assert out.offset_source == "aero_fit" and out.aero_fit is not None
    np.testing.assert_allclose(np.nanmean(out.total_n, axis=0), model[0], rtol=1e-7)
    assert out.aero_fit.cza_front_m2 == pytest.approx(2.7) and not out.aero_fit.identified["cza_front"]
    assert np.isnan(out.total_n[5, 2]) and np.isnan(out.std_n[5, 2])
    with pytest.raises(ChassisModelError):
        _pot(xd)


def test_standstill_mask() -> None:
    m = standstill_mask([0.0, 0.1, 5.0, 0.0], [[0, 0, G], [0, 0.1, G], [0, 0, G], [3.0, 0, G]])
    assert m.tolist() == [True, True, False, False]


def test_fusion_inverse_variance() -> None:
    fm = np.full((3, 4), 1000.0)
    fp = np.full((3, 4), 1300.0)
    fp[2, 1] = np.nan
    f, s = fuse_loads(fm, np.full((3, 4), 100.0), fp, np.full((3, 4), 50.0))
    # weights 1/100^2 and 1/50^2: 1/5 and 4/5
    assert f[0, 0] == pytest.approx(1240.0)
    assert s[0, 0] == pytest.approx(1.0 / np.sqrt(1e-4 + 4e-4))
    assert f[2, 1] == 1000.0 and s[2, 1] == pytest.approx(100.0)
    f2, _s2 = fuse_loads(fm, np.full((3, 4), 100.0), None, None)
    # the shared covariance at 0 is the inverse-variance fusion
    f3, s3 = fuse_loads(fm, np.full((3, 4), 100.0), fp, np.full((3, 4), 50.0), 0.0)
    np.testing.assert_array_equal(f3, f)
    np.testing.assert_array_equal(s3, s)
    np.testing.assert_array_equal(f2, fm)


def test_fusion_correlated_errors_monte_carlo() -> None:
    """Errors -D + e_m and -b D + e_p: the weights and σ of fuse_loads with shared_load_var are the
    empirical minimum-variance ones (fixed seed, 2e5 draws)."""
    rng = np.random.default_rng(3)
    n, s_d, b, s_em, s_ep = 200_000, 250.0, 0.3, 100.0, 30.0
    d = rng.normal(0.0, s_d, (n, 4))
    em = -d + rng.normal(0.0, s_em, (n, 4))
    ep = -b * d + rng.normal(0.0, s_ep, (n, 4))
    sm = np.full((n, 4), np.hypot(s_d, s_em))
    sp = np.full((n, 4), np.hypot(b * s_d, s_ep))
    c = shared_load_var(s_d, b)
    f, s = fuse_loads(em, sm, ep, sp, c)  # truth 0: the fused value is its error
    assert np.std(f) == pytest.approx(s[0, 0], rel=0.01)
    # the empirical best constant weight on the potentiometers (least squares of em + w (ep - em))
    w_best = float(np.sum(em * (em - ep)) / np.sum(np.square(ep - em)))
    w = (sm[0, 0] ** 2 - c) / (sm[0, 0] ** 2 + sp[0, 0] ** 2 - 2 * c)
    assert w == pytest.approx(w_best, rel=0.01)
    assert np.std(f) < np.std(ep)  # better than either source, which independent weighting is not
    f0, _ = fuse_loads(em, sm, ep, sp, 0.0)
    assert np.std(f0) > np.std(f) * 1.05
