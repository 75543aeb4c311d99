"""The fast inverse (closed form / Newton, the default) against the forward model and the scan method.

The scan method (coarse scan + golden section + Illinois, ``method="scan"``) is an independent solver:
agreement of slips, peaks and saturation flags between the two is a real check of both.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.tyre import TyreInputError, TyreModel, kernel
from suspension_analysis.tyre import inverse as inv
from test.helpers.paths import shared_path

TIR = shared_path("tyre", "MagicFormula61_Parameters.tir")


@pytest.fixture(scope="module")
def model() -> TyreModel:
    return TyreModel.from_tir(TIR)


def _points(
    model: TyreModel, n: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.random.Generator]:
    """Operating points over the file's whole range, its corners first (load, camber, pressure)."""
    rng = np.random.default_rng(seed)
    fz_lo, fz_hi = 0.02 * model.fz_nominal_n, model.fz_range_n[1]
    (g_lo, g_hi), (p_lo, p_hi) = model.gamma_range_rad, model.pressure_range_pa
    fz, g, p = rng.uniform(fz_lo, fz_hi, n), rng.uniform(g_lo, g_hi, n), rng.uniform(p_lo, p_hi, n)
    fz[:8], g[:8], p[:8] = np.array(np.meshgrid([fz_lo, fz_hi], [g_lo, g_hi], [p_lo, p_hi])).reshape(3, -1)
    return fz, g, p, rng.uniform(1.5, 90.0, n), rng


@pytest.mark.parametrize("use_mode", [111, 211])
def test_prepared_forces_equal_forward_model(model: TyreModel, use_mode: int) -> None:
    fz, g, p, vx, rng = _points(model, 4000, 1)
    kappa, alpha = rng.uniform(-1.2, 1.2, fz.size), rng.uniform(-1.1, 1.1, fz.size)
    cs = model.coefficients(use_mode)
    c, ok = kernel.prepare_block(cs, fz, g, vx, p)
    assert ok.all()
    fx, fy = model.fx_fy(fz, kappa, alpha, g, vx=vx, p=p, mode=use_mode)
    np.testing.assert_allclose(kernel.force_jacobian(cs, c, kappa, alpha, "x")[0], fx, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(kernel.force_jacobian(cs, c, kappa, alpha, "y")[0], fy, rtol=1e-12, atol=1e-9)


def test_analytic_jacobian_matches_central_differences(model: TyreModel) -> None:
    fz, g, p, vx, rng = _points(model, 3000, 2)
    kappa, alpha = rng.uniform(-0.9, 0.9, fz.size), rng.uniform(-0.9, 0.9, fz.size)
    cs = model.coefficients(111)
    c, _ = kernel.prepare_block(cs, fz, g, vx, p)
    _, _, fxk, fxa, fyk, fya = kernel.forces_jacobian(cs, c, kappa, alpha)
    h = 1e-6

    def f(dk: float, da: float) -> tuple[np.ndarray, np.ndarray]:
        return model.fx_fy(fz, kappa + dk, alpha + da, g, vx=vx, p=p)

    (xk1, yk1), (xk0, yk0) = f(h, 0.0), f(-h, 0.0)
    (xa1, ya1), (xa0, ya0) = f(0.0, h), f(0.0, -h)
    for ana, num in (
        (fxk, (xk1 - xk0) / (2 * h)),
        (fxa, (xa1 - xa0) / (2 * h)),
        (fyk, (yk1 - yk0) / (2 * h)),
        (fya, (ya1 - ya0) / (2 * h)),
    ):
        np.testing.assert_allclose(ana, num, rtol=1e-5, atol=1e-3 * fz.max())


@pytest.mark.parametrize(("which", "other"), [("y", 0.0), ("y", 0.06), ("x", 0.0), ("x", -0.07)])
def test_fast_and_scan_agree_on_peaks_and_flags(model: TyreModel, which: str, other: float) -> None:
    fz, g, p, vx, rng = _points(model, 1500, 3)
    vx[8:40] = rng.uniform(0.2, 1.0, 32)  # at or below VXLOW: these points take the scan method
    target = rng.uniform(-1.6, 1.6, fz.size) * fz  # inside and beyond the peaks
    fn = inv.inverse_lateral if which == "y" else inv.inverse_longitudinal
    fast = fn(model, target, fz, g, vx, p, other)
    scan = fn(model, target, fz, g, vx, p, other, method="scan")
    assert 0 < fast.saturated.sum() < fz.size
    np.testing.assert_array_equal(fast.saturated, scan.saturated)
    np.testing.assert_allclose(fast.peak_force_n, scan.peak_force_n, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(fast.peak_slip, scan.peak_slip, rtol=0, atol=2e-7)  # scan: golden section
    free = ~fast.saturated
    np.testing.assert_allclose(fast.slip[free], scan.slip[free], rtol=0, atol=1e-9)


@pytest.mark.parametrize("kappa", [0.0, 0.05])
def test_lateral_round_trip_to_the_peaks_at_range_limits(model: TyreModel, kappa: float) -> None:
    fz, g, p, vx, rng = _points(model, 3000, 4)
    pos = inv.inverse_lateral(model, 1e9, fz, g, vx, p, kappa)
    neg = inv.inverse_lateral(model, -1e9, fz, g, vx, p, kappa)
    # up to 1e-4 rad from each peak, where the curve is flat and the slip worst conditioned
    u = np.concatenate([[0.0, 1.0] * 4, rng.uniform(0, 1, fz.size - 8)])
    lo, hi = np.minimum(pos.peak_slip, neg.peak_slip), np.maximum(pos.peak_slip, neg.peak_slip)
    alpha = lo + 1e-4 + u * (hi - lo - 2e-4)
    _, fy = model.fx_fy(fz, kappa, alpha, g, vx=vx, p=p)
    res = inv.inverse_lateral(model, fy, fz, g, vx, p, kappa)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.slip, alpha, rtol=0, atol=1e-8)


def test_peak_at_the_range_limit(model: TyreModel) -> None:
    """A low cornering stiffness puts the lateral peak beyond ALPMAX: the limit is then the peak."""
    soft = model.with_scaling(LKY=0.1)
    a_lo, a_hi = soft.alpha_range_rad
    fz = np.array([2000.0, 6752.0, 15000.0])
    big = inv.inverse_lateral(soft, np.array([1e6, -1e6, 1e6]), fz)
    assert big.saturated.all()
    np.testing.assert_array_equal(big.peak_slip, [a_lo, a_hi, a_lo])  # PKY1 < 0: Fy > 0 at alpha < 0
    np.testing.assert_allclose(big.peak_force_n, soft.fx_fy(fz, 0.0, big.peak_slip)[1], rtol=1e-12)
    scan = inv.inverse_lateral(soft, np.array([1e6, -1e6, 1e6]), fz, method="scan")
    np.testing.assert_allclose(big.peak_slip, scan.peak_slip, rtol=0, atol=1e-7)
    alpha = np.array([a_lo + 1e-6, a_hi - 1e-6, 0.7 * a_lo])
    fy = soft.fx_fy(fz, 0.0, alpha)[1]
    back = inv.inverse_lateral(soft, fy, fz)
    assert not back.saturated.any()
    np.testing.assert_allclose(back.slip, alpha, rtol=0, atol=1e-8)


def test_targets_just_inside_and_beyond_the_peak(model: TyreModel) -> None:
    fz, g, p, vx, _ = _points(model, 500, 5)
    for sign in (1.0, -1.0):
        pk = inv.inverse_longitudinal(model, sign * 1e9, fz, g, vx, p)
        inside = inv.inverse_longitudinal(model, pk.peak_force_n * (1 - 1e-9), fz, g, vx, p)
        beyond = inv.inverse_longitudinal(model, pk.peak_force_n * (1 + 1e-9), fz, g, vx, p)
        assert not inside.saturated.any() and beyond.saturated.all()
        np.testing.assert_array_equal(beyond.slip, pk.peak_slip)
        np.testing.assert_allclose(inside.slip, pk.peak_slip, rtol=0, atol=1e-3)


def test_combined_agrees_with_scan_and_round_trips(model: TyreModel) -> None:
    fz, g, p, vx, rng = _points(model, 900, 6)
    # slips up to about half the pure-slip peak slips (the combined stable region) ...
    kappa, alpha = rng.uniform(-0.03, 0.03, fz.size), rng.uniform(-0.05, 0.05, fz.size)
    # ... and a third of the points at up to 0.1 rad, 0.06, where a second (kappa, alpha) can give the
    # same forces: both methods must then find the same one
    wide = np.arange(fz.size) % 3 == 1
    kappa[wide], alpha[wide] = 2 * kappa[wide], 2 * alpha[wide]
    fx, fy = model.fx_fy(fz, kappa, alpha, g, vx=vx, p=p)
    scale = np.where(np.arange(fz.size) % 3 == 0, 2.5, 1.0)  # every third target beyond the envelope
    tx, ty = fx * scale, fy * scale
    fast = inv.inverse_combined(model, tx, ty, fz, g, vx, p)
    scan = inv.inverse_combined(model, tx, ty, fz, g, vx, p, method="scan")
    np.testing.assert_array_equal(fast.saturated, scan.saturated)
    out = scale > 1.0
    assert not fast.saturated[~out].any() and fast.saturated[out].sum() > 250
    np.testing.assert_allclose(fast.utilisation, scan.utilisation, rtol=1e-8)
    assert np.all(fast.residual_n[~out] <= 1e-6)
    np.testing.assert_allclose(fast.kappa[wide], scan.kappa[wide], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.alpha_rad[wide], scan.alpha_rad[wide], rtol=0, atol=1e-9)
    narrow = ~out & ~wide
    np.testing.assert_allclose(fast.kappa[narrow], kappa[narrow], rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.alpha_rad[narrow], alpha[narrow], rtol=0, atol=1e-8)
    # saturated: the fast path's envelope point (the fold on the ray, test_tyre_inverse_envelope) is the
    # scan's ray bisection's to its resolution (2^-16 of the scale, Newton to 1e-3 N) or beyond it where
    # the bisection stops short (its 6 Newton steps from a far start fail: e.g. a scale of 0.5 - 2^-16)
    fxe, fye = model.fx_fy(fz[out], fast.kappa[out], fast.alpha_rad[out], g[out], vx=vx[out], p=p[out])
    fxo, fyo = model.fx_fy(fz[out], scan.kappa[out], scan.alpha_rad[out], g[out], vx=vx[out], p=p[out])
    t2 = tx[out] ** 2 + ty[out] ** 2
    s_fast, s_scan = (fxe * tx[out] + fye * ty[out]) / t2, (fxo * tx[out] + fyo * ty[out]) / t2
    assert np.all(s_fast >= s_scan - 1e-6)
    assert np.mean(np.abs(s_fast - s_scan) <= 1e-4) > 0.97


def test_turn_slip_mode_uses_the_scan_method(model: TyreModel) -> None:
    fz = np.array([3000.0, 9000.0])
    a = inv.inverse_lateral(model, [2000.0, -5000.0], fz, mode=112)
    b = inv.inverse_lateral(model, [2000.0, -5000.0], fz, mode=112, method="scan")
    np.testing.assert_array_equal(a.slip, b.slip)
    with pytest.raises(TyreInputError, match="method"):
        inv.inverse_lateral(model, 0.0, 3000.0, method="brent")


LMP1 = Path(__file__).resolve().parents[1] / "config" / "lmp1_tyre.tir"


@pytest.mark.parametrize("tir", [TIR, LMP1], ids=["mf61_sample", "lmp1"])
@pytest.mark.parametrize("inside", [True, False])
def test_one_pass_kernel_equals_the_forward_model(tir: Path, inside: bool) -> None:
    """forces_jacobian (the Newton kernel, which skips terms that are 0 for the block) against the forward
    model's forces and their central differences, and against the one-force kernels. The LMP1 file has
    RHX1 = RHY* = RVY* = REX* = REY* = 0 and RCX1 = RCY1 = 1 (the skipped branches), the sample file has
    them non-zero (the general branches)."""
    mdl = TyreModel.from_tir(tir)
    fz, g, p, vx, rng = _points(mdl, 3000, 7)
    span = 0.3 if inside else 1.5  # beyond the file's slip range: clipped, flat parts
    kappa, alpha = rng.uniform(-span, span, fz.size), rng.uniform(-span, span, fz.size)
    cs = mdl.coefficients(111)
    c, ok = kernel.prepare_block(cs, fz, g, vx, p)
    assert ok.all()
    if inside:
        assert np.all(np.abs(kappa) < min(cs.k_hi, -cs.k_lo)) and np.all(np.abs(alpha) < min(cs.a_hi, -cs.a_lo))
    got = kernel.forces_jacobian(cs, c, kappa, alpha, inside)
    fx, fy = mdl.fx_fy(fz, kappa, alpha, g, vx=vx, p=p)
    np.testing.assert_allclose(got[0], fx, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(got[1], fy, rtol=1e-12, atol=1e-9)
    (fxh, j11, j12), (fyh, j21, j22) = (
        kernel.force_jacobian(cs, c, kappa, alpha, "x", inside),
        kernel.force_jacobian(cs, c, kappa, alpha, "y", inside),
    )
    for a, b in zip(got, (fxh, fyh, j11, j12, j21, j22), strict=True):
        np.testing.assert_array_equal(a, b)
    h = 1e-6
    (xk1, yk1), (xk0, yk0) = (mdl.fx_fy(fz, kappa + d, alpha, g, vx=vx, p=p) for d in (h, -h))
    (xa1, ya1), (xa0, ya0) = (mdl.fx_fy(fz, kappa, alpha + d, g, vx=vx, p=p) for d in (h, -h))
    for ana, num in zip(got[2:], ((xk1 - xk0), (xa1 - xa0), (yk1 - yk0), (ya1 - ya0)), strict=True):
        np.testing.assert_allclose(ana, num / (2 * h), rtol=1e-5, atol=1e-3 * fz.max())
    if tir == LMP1:
        assert {"shyk", "dvyk0", "exa", "eyk"} <= c.flags  # the skipped branches were taken


def test_combined_returns_the_local_and_zero_slip_stiffnesses(model: TyreModel) -> None:
    fz, g, p, vx, rng = _points(model, 600, 8)
    kappa, alpha = rng.uniform(-0.03, 0.03, fz.size), rng.uniform(-0.05, 0.05, fz.size)
    fx, fy = model.fx_fy(fz, kappa, alpha, g, vx=vx, p=p)
    scale = np.where(np.arange(fz.size) % 4 == 0, 2.5, 1.0)  # some beyond the envelope
    r = inv.inverse_combined(model, fx * scale, fy * scale, fz, g, vx, p)
    s = inv.inverse_combined(model, fx * scale, fy * scale, fz, g, vx, p, method="scan")
    assert r.saturated.any() and not r.saturated.all()
    h = 1e-6

    def d(k: np.ndarray | float, a: np.ndarray | float, dk: float, da: float, j: int) -> np.ndarray:
        hi = model.fx_fy(fz, np.add(k, dk), np.add(a, da), g, vx=vx, p=p)[j]
        lo = model.fx_fy(fz, np.subtract(k, dk), np.subtract(a, da), g, vx=vx, p=p)[j]
        return (hi - lo) / (2 * (dk + da))

    for res in (r, s):
        assert res.dfx_dkappa is not None and res.dfy_dalpha is not None
        assert res.dfx_dkappa_0 is not None and res.dfy_dalpha_0 is not None
        np.testing.assert_allclose(res.dfx_dkappa, d(res.kappa, res.alpha_rad, h, 0.0, 0), rtol=1e-5, atol=1.0)
        np.testing.assert_allclose(res.dfy_dalpha, d(res.kappa, res.alpha_rad, 0.0, h, 1), rtol=1e-5, atol=1.0)
        np.testing.assert_allclose(res.dfx_dkappa_0, d(0.0, 0.0, h, 0.0, 0), rtol=1e-6)
        np.testing.assert_allclose(res.dfy_dalpha_0, d(0.0, 0.0, 0.0, h, 1), rtol=1e-6)
