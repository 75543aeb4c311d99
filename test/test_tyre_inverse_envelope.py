"""Saturated targets of the fast combined inverse: the envelope point on the target's ray.

The fast path puts a target outside the combined-slip envelope on the fold of F(kappa, alpha) along its
ray (``combined.envelope_newton``). The reference here is an independent construction of the same point: a
continuation along the ray from zero force (the stable branch, 2-D Newton from the last solution at
each of 64 scales) up to the first scale it cannot reach, then 40 bisections of that last interval.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.tyre import TyreModel, combined, kernel
from suspension_analysis.tyre import inverse as inv
from test.helpers.paths import shared_path

TIR = shared_path("tyre", "MagicFormula61_Parameters.tir")
LMP1 = Path(__file__).resolve().parents[1] / "config" / "lmp1_tyre.tir"


def _targets(model: TyreModel, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Operating points over the file's ranges and targets 1.05-2.5x the force of a random slip pair."""
    rng = np.random.default_rng(seed)
    fz = rng.uniform(0.1, 1.0, n) * model.fz_range_n[1]
    g = rng.uniform(*model.gamma_range_rad, n)
    p = rng.uniform(*model.pressure_range_pa, n)
    vx = rng.uniform(5.0, 80.0, n)
    kappa, alpha = rng.uniform(-0.12, 0.12, n), rng.uniform(-0.12, 0.12, n)
    fx, fy = model.fx_fy(fz, kappa, alpha, g, vx=vx, p=p)
    scale = rng.uniform(1.05, 2.5, n)
    return fz, g, p, vx, fx * scale, fy * scale


def _reference(model: TyreModel, fz: np.ndarray, g: np.ndarray, p: np.ndarray, vx: np.ndarray,
               tx: np.ndarray, ty: np.ndarray) -> tuple[np.ndarray, ...]:
    """(kappa, alpha, scale, interior) of the envelope point on each ray by continuation + bisection (see
    above), in the fast inverse's Newton box (1.5x the pure-slip peak slips); ``interior``: not on the
    box's edge (there the fast path falls back to the ray bisection)."""
    cs = model.coefficients(111)
    c, ok = kernel.prepare_block(cs, fz, g, vx, p)
    assert ok.all()
    spx = inv.inverse_longitudinal(model, tx, fz, g, vx, p).peak_slip
    spy = inv.inverse_lateral(model, ty, fz, g, vx, p).peak_slip
    k_lim, a_lim = 1.5 * np.abs(spx), 1.5 * np.abs(spy)
    n = tx.size
    k, a = np.zeros(n), np.zeros(n)
    s_lo, s_hi = np.zeros(n), np.ones(n)
    going = np.ones(n, bool)

    def solve(s: np.ndarray, k0: np.ndarray, a0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        kn, an, rn, _, _ = combined.newton_2d(cs, c, k0, a0, s * tx, s * ty, k_lim, a_lim, 40, False)
        return kn, an, rn <= 1e-7

    for s in np.arange(1, 65) / 64.0:
        kn, an, conv = solve(np.full(n, s), k, a)
        step = going & conv
        k, a, s_lo = np.where(step, kn, k), np.where(step, an, a), np.where(step, s, s_lo)
        s_hi = np.where(going & ~conv, s, s_hi)
        going &= conv
    for _ in range(40):
        sm = 0.5 * (s_lo + s_hi)
        kn, an, conv = solve(sm, k, a)
        k, a = np.where(conv, kn, k), np.where(conv, an, a)
        s_lo, s_hi = np.where(conv, sm, s_lo), np.where(conv, s_hi, sm)
    return k, a, s_lo, (np.abs(k) < k_lim * (1 - 1e-6)) & (np.abs(a) < a_lim * (1 - 1e-6))


@pytest.mark.parametrize("tir", [TIR, LMP1])
def test_saturated_targets_end_on_the_envelope(tir: Path) -> None:
    model = TyreModel.from_tir(tir)
    fz, g, p, vx, tx, ty = _targets(model, 300, 11)
    fast = inv.inverse_combined(model, tx, ty, fz, g, vx, p)
    scan = inv.inverse_combined(model, tx, ty, fz, g, vx, p, method="scan")  # the ray bisection
    np.testing.assert_array_equal(fast.saturated, scan.saturated)
    sat = fast.saturated
    assert sat.sum() > 150
    i = np.flatnonzero(sat)
    kr, ar, sr, interior = _reference(model, fz[i], g[i], p[i], vx[i], tx[i], ty[i])
    assert interior.mean() > 0.9
    fx, fy = model.fx_fy(fz[i], fast.kappa[i], fast.alpha_rad[i], g[i], vx=vx[i], p=p[i])
    nt = np.hypot(tx[i], ty[i])
    along = (fx * tx[i] + fy * ty[i]) / nt**2
    across = (fy * tx[i] - fx * ty[i]) / nt
    np.testing.assert_allclose(fast.residual_n[i], np.hypot(fx - tx[i], fy - ty[i]), rtol=1e-9)
    # never beyond the envelope (no solution exists there)
    assert np.all(along <= sr + 1e-9)
    # an interior envelope point: the force on the ray (to rounding) at the reference's scale, and the
    # slips the reference's (near the fold a scale error e moves them by ~sqrt(e))
    j = np.flatnonzero(interior)
    np.testing.assert_allclose(across[j], 0.0, atol=1e-6)
    # where the fold solver does not converge from either start (rare: < 2 %) the ray bisection answers,
    # to its resolution (2^-16 of the scale, Newton to 1e-3 N: ~1e-4 of the scale)
    exact = np.abs(along[j] - sr[j]) <= 1e-9
    assert exact.mean() > 0.98
    assert np.all(along[j] >= sr[j] - 1e-4)
    np.testing.assert_allclose(fast.kappa[i][j][exact], kr[j][exact], rtol=0, atol=1e-5)
    np.testing.assert_allclose(fast.alpha_rad[i][j][exact], ar[j][exact], rtol=0, atol=1e-5)
    # the ray bisection (scan method) ends short of the same point or on it (to its tolerance, 1e-3 N)
    fxo, fyo = model.fx_fy(fz[i], scan.kappa[i], scan.alpha_rad[i], g[i], vx=vx[i], p=p[i])
    assert np.all((fxo * tx[i] + fyo * ty[i]) / nt**2 <= along + 1e-3 / nt)
