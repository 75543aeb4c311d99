"""The live per-sample slip tracker (tyre/tracking.py) against the vectorised MF 6.1 and the offline inverse.

References: :meth:`TyreModel.fx_fy` (the vectorised MF 6.1, itself checked against MFeval in
test_tyre_mf61), central differences of it for the Jacobian, the public pure-slip inverses for the peaks
and :func:`suspension_analysis.chassis.slip.invert_slip` (the offline path) for the tracked slips.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.chassis.slip import invert_slip
from suspension_analysis.tyre import TyreInputError, TyreModel, load_tir
from suspension_analysis.tyre.inverse import inverse_combined, inverse_lateral, inverse_longitudinal
from suspension_analysis.tyre.tracking import ScalarMF61, SlipTracker
from test.helpers.paths import shared_path

ROOT = Path(__file__).resolve().parents[1]
LMP1 = ROOT / "config" / "lmp1_tyre.tir"


def _shared_tir() -> Path:
    return shared_path("tyre", "MagicFormula61_Parameters.tir")


@pytest.fixture(scope="module", params=["lmp1", "mf61_reference"])
def model(request: pytest.FixtureRequest) -> TyreModel:
    return load_tir(LMP1 if request.param == "lmp1" else _shared_tir())


def _random_points(m: TyreModel, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Inputs over the file's ranges and a little beyond (the limit checks clip there)."""
    rng = np.random.default_rng(seed)
    k = m.params
    fz = rng.uniform(0.02, 1.1, n) * k["FZMAX"]
    gamma = rng.uniform(1.2 * k["CAMMIN"], 1.2 * k["CAMMAX"], n)
    vx = rng.uniform(1.05 * k["VXLOW"], 90.0, n)
    p = rng.uniform(0.9 * k["PRESMIN"], 1.1 * k["PRESMAX"], n)
    kappa = rng.uniform(1.2 * k["KPUMIN"], 1.2 * k["KPUMAX"], n)
    alpha = rng.uniform(1.2 * k["ALPMIN"], 1.2 * k["ALPMAX"], n)
    return fz, gamma, vx, p, kappa, alpha


def test_scalar_forces_equal_vectorised_mf61(model: TyreModel) -> None:
    s = ScalarMF61(model)
    fz, gamma, vx, p, kappa, alpha = _random_points(model, 3000, 1)
    fx, fy = model.fx_fy(fz, kappa, alpha, gamma, vx=vx, p=p)
    got = []
    for i in range(fz.size):
        co = s.coefficients(float(fz[i]), float(gamma[i]), float(vx[i]), float(p[i]))
        assert co is not None
        got.append(s.forces(co, float(kappa[i]), float(alpha[i])))
    g = np.array(got)
    np.testing.assert_allclose(g[:, 0], fx, rtol=1e-9, atol=1e-9 * np.abs(fx).max())
    np.testing.assert_allclose(g[:, 1], fy, rtol=1e-9, atol=1e-9 * np.abs(fy).max())


def test_pressure_zero_is_the_file_inflation_pressure(model: TyreModel) -> None:
    s = ScalarMF61(model)
    a, b = s.coefficients(4000.0, 0.01, 30.0, 0.0), s.coefficients(4000.0, 0.01, 30.0, model.params["INFLPRES"])
    assert a is not None and a == b


def test_scalar_jacobian_equals_differences_of_mf61(model: TyreModel) -> None:
    s = ScalarMF61(model)
    fz, gamma, vx, p, kappa, alpha = _random_points(model, 400, 2)
    inside = (np.abs(kappa) < 0.9 * model.params["KPUMAX"]) & (np.abs(alpha) < 0.9 * model.params["ALPMAX"])
    fz, gamma, vx, p, kappa, alpha = (a[inside] for a in (fz, gamma, vx, p, kappa, alpha))
    h = 1e-6

    def f(dk: float, da: float) -> tuple[np.ndarray, np.ndarray]:
        return model.fx_fy(fz, kappa + dk, alpha + da, gamma, vx=vx, p=p)

    (fxk, fyk), (fxkm, fykm), (fxa, fya), (fxam, fyam) = f(h, 0), f(-h, 0), f(0, h), f(0, -h)
    ref = np.stack([(fxk - fxkm), (fxa - fxam), (fyk - fykm), (fya - fyam)], axis=1) / (2 * h)
    got = []
    for i in range(fz.size):
        co = s.coefficients(float(fz[i]), float(gamma[i]), float(vx[i]), float(p[i]))
        assert co is not None
        got.append(s.forces_jac(co, float(kappa[i]), float(alpha[i]))[2:])
    scale = np.abs(ref).max(axis=0)
    np.testing.assert_allclose(np.array(got) / scale, ref / scale, rtol=1e-5, atol=1e-6)


def test_jacobian_is_zero_beyond_the_slip_range(model: TyreModel) -> None:
    s = ScalarMF61(model)
    co = s.coefficients(4000.0, 0.0, 30.0, 0.0)
    assert co is not None
    _, _, j11, _, j21, _ = s.forces_jac(co, 1.1 * model.params["KPUMAX"], 0.02)
    _, _, _, j12, _, j22 = s.forces_jac(co, 0.02, 1.1 * model.params["ALPMAX"])
    assert j11 == j21 == j12 == j22 == 0.0


def test_zero_slip_stiffness_and_pure_peaks(model: TyreModel) -> None:
    s = ScalarMF61(model)
    fz, gamma, vx, p, _, _ = _random_points(model, 200, 3)
    fz = np.minimum(fz, model.params["FZMAX"])
    h = 1e-6
    fxp, _ = model.fx_fy(fz, h, 0.0, gamma, vx=vx, p=p)
    fxm, _ = model.fx_fy(fz, -h, 0.0, gamma, vx=vx, p=p)
    _, fyp = model.fx_fy(fz, 0.0, h, gamma, vx=vx, p=p)
    _, fym = model.fx_fy(fz, 0.0, -h, gamma, vx=vx, p=p)
    rng = np.random.default_rng(4)
    tx = rng.uniform(-1, 1, fz.size) * fz * 2
    ty = rng.uniform(-1, 1, fz.size) * fz * 2
    rx = inverse_longitudinal(model, tx, fz, gamma, vx=vx, p=p)
    ry = inverse_lateral(model, ty, fz, gamma, vx=vx, p=p)
    for i in range(fz.size):
        co = s.coefficients(float(fz[i]), float(gamma[i]), float(vx[i]), float(p[i]))
        assert co is not None
        kk0, ka0 = s.zero_slip_stiffness(co)
        assert kk0 == pytest.approx((fxp[i] - fxm[i]) / (2 * h), rel=1e-6)
        assert ka0 == pytest.approx((fyp[i] - fym[i]) / (2 * h), rel=1e-6)
        spx, fpx, _ = s.pure_peak(co, "x", float(tx[i]))
        spy, fpy, _ = s.pure_peak(co, "y", float(ty[i]))
        assert (spx, fpx) == pytest.approx((rx.peak_slip[i], rx.peak_force_n[i]), rel=1e-9, abs=1e-12)
        assert (spy, fpy) == pytest.approx((ry.peak_slip[i], ry.peak_force_n[i]), rel=1e-9, abs=1e-12)
        # a warm start of the peak's root gives the same peak
        _, _, z = s.pure_peak(co, "y", float(ty[i]))
        assert s.pure_peak(co, "y", float(ty[i]), z * 1.01)[:2] == pytest.approx((spy, fpy), rel=1e-12, abs=1e-14)


def test_outside_the_fast_equations_no_coefficients(model: TyreModel) -> None:
    s = ScalarMF61(model)
    assert s.coefficients(4000.0, 0.0, 0.5 * model.params["VXLOW"], 0.0) is None  # low-speed reduction
    assert s.coefficients(0.0, 0.0, 30.0, 0.0) is None  # unloaded
    assert s.coefficients(math.nan, 0.0, 30.0, 0.0) is None


def _session(model_f: TyreModel, model_r: TyreModel, n: int, noise_n: float, seed: int) -> dict[str, np.ndarray]:
    """A 1 kHz sequence of smooth slips, loads, camber and speed per corner, the forces they give (plus
    noise), and the events the tracker must hand to the full inverse: a saturated target, a wheel lift,
    a stretch too slow, a NaN force, a gap in the stamps."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    ph = rng.uniform(0, 2 * np.pi, (1, 4))
    kappa = 0.03 * np.sin(2 * np.pi * 0.7 * t[:, None] + ph) + 0.01
    alpha = 0.06 * np.sin(2 * np.pi * 0.5 * t[:, None] + 2 * ph)
    fz = 5000 + 2000 * np.sin(2 * np.pi * 1.3 * t[:, None] + ph)
    gamma = 0.01 * np.sin(t[:, None] + ph)
    vx = 40 + 5 * np.sin(0.3 * t[:, None]) + np.zeros((1, 4))
    fx = np.empty((n, 4))
    fy = np.empty((n, 4))
    for cols, m in (((0, 1), model_f), ((2, 3), model_r)):
        sl = slice(cols[0], cols[1] + 1)
        fx[:, sl], fy[:, sl] = m.fx_fy(fz[:, sl], kappa[:, sl], alpha[:, sl], gamma[:, sl], vx=vx[:, sl], p=1.85e5)
    fx += rng.normal(0, noise_n, fx.shape)
    fy += rng.normal(0, noise_n, fy.shape)
    fx[n // 2 : n // 2 + 20, 1] *= 10  # far beyond the envelope: saturated
    fz[int(0.6 * n) : int(0.6 * n) + 10, 2] = 50.0  # wheel lift
    vx[int(0.7 * n) : int(0.7 * n) + 10, 3] = 1.0  # too slow
    fy[int(0.75 * n), 0] = math.nan
    stamps = (1_000_000_000 + np.round(t * 1e9)).astype(np.int64)
    stamps[int(0.8 * n) :] += 200_000_000  # a gap of 0.2 s
    return {
        "fx": fx,
        "fy": fy,
        "fz": fz,
        "gamma": gamma,
        "vx": vx,
        "sx": rng.uniform(20, 80, (n, 4)),
        "sy": rng.uniform(20, 80, (n, 4)),
        "stamps": stamps,
    }


@pytest.mark.parametrize("noise_n", [0.0, 30.0])
def test_tracker_equals_offline_invert_slip(noise_n: float) -> None:
    front, rear = load_tir(_shared_tir()), load_tir(LMP1)
    d = _session(front, rear, 2500, noise_n, 5)
    p = [1.85e5] * 4
    off = invert_slip(front, rear, d["fx"], d["fy"], d["fz"], d["gamma"], d["vx"], p, d["sx"], d["sy"])
    tracker = SlipTracker(front, rear, p)
    rows = [
        tracker.step(int(d["stamps"][i]), *(d[k][i].tolist() for k in ("fx", "fy", "fz", "gamma", "vx", "sx", "sy")))
        for i in range(d["fx"].shape[0])
    ]
    alpha = np.array([r.slip_angle_rad for r in rows])
    kappa = np.array([r.slip_ratio for r in rows])
    np.testing.assert_array_equal(np.isnan(alpha), np.isnan(off.slip_angle_rad))
    np.testing.assert_allclose(alpha, off.slip_angle_rad, rtol=0, atol=1e-6, equal_nan=True)
    np.testing.assert_allclose(kappa, off.slip_ratio, rtol=0, atol=1e-6, equal_nan=True)
    np.testing.assert_array_equal(np.array([r.saturated for r in rows]), off.saturated)
    assert off.saturated.any()
    np.testing.assert_allclose(np.array([r.grip_utilisation for r in rows]), off.grip_utilisation, rtol=1e-9)
    # the std use the stiffness at the last evaluated iterate (within ~1e-6 of the root): ~1e-4 relative
    for name in ("slip_angle_std_rad", "slip_ratio_std"):
        np.testing.assert_allclose(np.array([getattr(r, name) for r in rows]), getattr(off, name), rtol=1e-3)
    how = np.array([r.solved_by for r in rows])
    assert np.array_equal(how == "", np.isnan(off.slip_angle_rad))
    # the point of the tracker: nearly every defined corner is solved by the warm-started Newton
    assert (how == "track").sum() > 0.97 * (how != "").sum()
    assert how[int(0.8 * 2500), 0] == "solve"  # after the gap: the offline method, on plain floats
    assert how[2500 // 2, 1] == "solve" and how[2500 // 2 + 20, 1] == "solve"  # saturated, and the first after
    assert tracker.counts["tracked"] == (how == "track").sum() and tracker.counts["full"] == 0


def test_scalar_inverse_equals_inverse_combined(model: TyreModel) -> None:
    """The offline method on plain floats (used where the warm start fails) against the vectorised one,
    over targets inside and outside the envelope."""
    s = ScalarMF61(model)
    rng = np.random.default_rng(6)
    n = 400
    fz = rng.uniform(0.1, 1.0, n) * model.params["FZMAX"]
    gamma = rng.uniform(model.params["CAMMIN"], model.params["CAMMAX"], n)
    vx = rng.uniform(5.0, 80.0, n)
    p = rng.uniform(model.params["PRESMIN"], model.params["PRESMAX"], n)
    tx = rng.uniform(-1.6, 1.6, n) * fz
    ty = rng.uniform(-1.8, 1.8, n) * fz
    ref = inverse_combined(model, tx, ty, fz, gamma, vx=vx, p=p)
    assert 0.1 < ref.saturated.mean() < 0.9
    for i in range(n):
        co = s.coefficients(float(fz[i]), float(gamma[i]), float(vx[i]), float(p[i]))
        assert co is not None
        spx, fpx, _ = s.pure_peak(co, "x", float(tx[i]))
        spy, fpy, _ = s.pure_peak(co, "y", float(ty[i]))
        k, a, sat, res, jk, ja = s.inverse(co, float(tx[i]), float(ty[i]), (spx, fpx, spy, fpy))
        assert sat == ref.saturated[i]
        assert (k, a) == pytest.approx((ref.kappa[i], ref.alpha_rad[i]), rel=0, abs=1e-9)
        assert ref.dfx_dkappa is not None and ref.dfy_dalpha is not None
        assert (jk, ja) == pytest.approx((ref.dfx_dkappa[i], ref.dfy_dalpha[i]), rel=1e-6)
        assert math.hypot(tx[i] / fpx, ty[i] / fpy) == pytest.approx(ref.utilisation[i], rel=1e-12)
        if not sat:
            assert res <= 1e-6


def test_outside_the_fast_equations_the_vectorised_inverse() -> None:
    """Below VXLOW MF 6.1 reduces the slips (not in the scalar copy): the vectorised inverse answers."""
    m = load_tir(LMP1)
    p = [1.85e5] * 4
    tracker = SlipTracker(m, m, p, min_speed_mps=0.5)
    fz = np.array([4000.0, 4200.0, 5000.0, 5200.0])
    vx = np.array([0.8, 0.8, 30.0, 30.0])  # VXLOW = 1 m/s
    fx, fy = m.fx_fy(fz, 0.01, 0.02, 0.0, vx=vx, p=1.85e5)
    args = [a.tolist() for a in (fx, fy, fz, np.zeros(4), vx, np.full(4, 50.0), np.full(4, 50.0))]
    r = tracker.step(10**9, *args)
    assert r.solved_by == ("full", "full", "solve", "solve")
    fx_, fy_, fz_, g_, vx_, sx_, sy_ = (np.asarray(a)[None] for a in args)
    off = invert_slip(m, m, fx_, fy_, fz_, g_, vx_, p, sx_, sy_, min_speed_mps=0.5)
    np.testing.assert_allclose(r.slip_angle_rad, off.slip_angle_rad[0], atol=1e-9)
    np.testing.assert_allclose(r.slip_ratio, off.slip_ratio[0], atol=1e-9)
    np.testing.assert_allclose(r.slip_angle_std_rad, off.slip_angle_std_rad[0], rtol=1e-9)


def test_reset_and_seed() -> None:
    m = load_tir(LMP1)
    p = [1.85e5] * 4
    tracker = SlipTracker(m, m, p)
    fz = [4000.0, 4200.0, 5000.0, 5200.0]
    kappa, alpha = 0.02, 0.03
    fx, fy = (a.tolist() for a in m.fx_fy(np.array(fz), kappa, alpha, 0.0, vx=30.0, p=1.85e5))
    args = (fx, fy, fz, [0.0] * 4, [30.0] * 4, [50.0] * 4, [50.0] * 4)
    first = tracker.step(10**9, *args)
    assert first.solved_by == ("solve",) * 4
    assert tracker.step(10**9 + 10**6, *args).solved_by == ("track",) * 4
    tracker.reset()
    assert tracker.step(10**9 + 2 * 10**6, *args).solved_by == ("solve",) * 4
    tracker.reset()
    tracker.seed(10**9 + 3 * 10**6, first.slip_ratio, first.slip_angle_rad)
    again = tracker.step(10**9 + 4 * 10**6, *args)
    assert again.solved_by == ("track",) * 4
    np.testing.assert_allclose(again.slip_ratio, kappa, atol=1e-9)
    np.testing.assert_allclose(again.slip_angle_rad, -alpha, atol=1e-9)  # the contract's sign
    # an older stamp (clock jump back) is not a warm start either
    assert tracker.step(10**9, *args).solved_by == ("solve",) * 4


def test_bad_configuration_raises() -> None:
    m = load_tir(LMP1)
    with pytest.raises(TyreInputError):
        SlipTracker(m, m, [1e5] * 3)
    with pytest.raises(TyreInputError):
        SlipTracker(m, m, [1e5] * 4, max_evals=0)
