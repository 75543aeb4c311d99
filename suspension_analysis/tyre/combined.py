"""Combined-slip inverse of MF 6.1 on the fast path: (kappa, alpha) for a target (Fx, Fy), and the envelope.

On a :class:`~suspension_analysis.tyre.kernel.CoefficientBlock`, vectorised over N points (rows still iterating
are compacted as the others finish):

- :func:`newton_2d`: Newton on F(kappa, alpha) = target with the analytic Jacobian, steps limited to
  :data:`STEP_LIMIT`, slips kept in the box of 1.5x the pure-slip peak slips;
- targets it does not reach lie outside the envelope; their envelope point on the ray to the target is the fold
  of F there (:func:`envelope_newton`: Newton on n.F = 0, det J = 0), or, where that finds no fold inside the
  box, the ray bisection (:func:`bisect_envelope`).
"""

from __future__ import annotations

import numpy as np

from suspension_analysis.tyre.coefficients import MF61Coefficients
from suspension_analysis.tyre.kernel import BoolArray, CoefficientBlock, FloatArray, forces_jacobian

STEP_LIMIT = 0.05
"""Largest Newton step on either slip (rad, -) of the combined-slip iterations."""
ENV_ITERS = 10
"""Bound of the envelope Newton iteration (it converges in 3-6 steps on the envelope)."""
ENV_FD = 1e-6
"""Slip step of the forward differences of det J in the envelope Newton iteration."""
ENV_TOL = 1e-10
"""The envelope iteration stops after a step below this (both slips)."""


def newton_2d(
    cs: MF61Coefficients,
    c: CoefficientBlock,
    k: FloatArray,
    a: FloatArray,
    gx: FloatArray,
    gy: FloatArray,
    k_lim: FloatArray,
    a_lim: FloatArray,
    iters: int,
    inside: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Newton on F(kappa, alpha) = (gx, gy) with the analytic Jacobian, steps limited to 0.05 and slips
    to +-(k_lim, a_lim) as the scan method; a point stops after a step below 1e-9 (or ``iters`` steps).

    Returns kappa, alpha, the residual |F - g| (N) and dFx/dkappa, dFy/dalpha at the returned point.
    A step below 1e-9 that no limit cut is taken without evaluating F again: the residual after it is
    the Newton model's, ``F + J d - g`` (rounding level; the quadratic remainder |F''| |d|^2 / 2 is
    < 1e-12 N), and the Jacobian is the one at the step's start (1e-9 rad away). Otherwise the last
    evaluation is at the returned slips. The rows still iterating are compacted as the others finish.
    """
    n = k.size
    k_out, a_out, res = np.empty(n), np.empty(n), np.empty(n)
    d11, d22 = np.empty(n), np.empty(n)
    rows = np.arange(n)  # positions of the working rows in the inputs
    cw, kw, aw, gxw, gyw, klw, alw = c, k, a, gx, gy, k_lim, a_lim
    small = np.zeros(n, bool)  # the step that led to the working row's slips was below 1e-9
    for it in range(iters + 1):
        fx, fy, j11, j12, j21, j22 = forces_jacobian(cs, cw, kw, aw, inside)
        ex, ey = fx - gxw, fy - gyw
        last = it == iters
        if last or small.any():
            stop = small if not last else np.ones(rows.size, bool)
            si = np.flatnonzero(stop)
            r = rows[si]
            k_out[r], a_out[r], res[r] = kw[si], aw[si], np.hypot(ex[si], ey[si])
            d11[r], d22[r] = j11[si], j22[si]
            if last or si.size == rows.size:
                break
            keep = np.flatnonzero(~stop)
            rows, cw = rows[keep], cw.take(keep)
            kw, aw, gxw, gyw, klw, alw = kw[keep], aw[keep], gxw[keep], gyw[keep], klw[keep], alw[keep]
            ex, ey, j11, j12, j21, j22 = ex[keep], ey[keep], j11[keep], j12[keep], j21[keep], j22[keep]
        det = j11 * j22 - j12 * j21
        det = np.where(np.abs(det) > 1e-30, det, 1e-30)
        dk = np.minimum(np.maximum(-(j22 * ex - j12 * ey) / det, -STEP_LIMIT), STEP_LIMIT)
        da = np.minimum(np.maximum(-(-j21 * ex + j11 * ey) / det, -STEP_LIMIT), STEP_LIMIT)
        kr, ar = kw + dk, aw + da
        kn = np.minimum(np.maximum(kr, -klw), klw)
        an = np.minimum(np.maximum(ar, -alw), alw)
        # quadratic convergence (exact Jacobian): after a step < 1e-9 the error is ~1e-18, stop there
        small = (np.abs(kn - kw) < 1e-9) & (np.abs(an - aw) < 1e-9)
        done = np.flatnonzero(small)
        done = done[(kn[done] == kr[done]) & (an[done] == ar[done])]  # and no limit cut the step
        if done.size:
            r = rows[done]
            k_out[r], a_out[r] = kn[done], an[done]
            dkd, dad = dk[done], da[done]
            res[r] = np.hypot(
                ex[done] + j11[done] * dkd + j12[done] * dad, ey[done] + j21[done] * dkd + j22[done] * dad
            )
            d11[r], d22[r] = j11[done], j22[done]
            if done.size == rows.size:
                break
            fin = np.zeros(rows.size, bool)
            fin[done] = True
            keep = np.flatnonzero(~fin)
            rows, cw = rows[keep], cw.take(keep)
            kn, an, gxw, gyw, klw, alw = kn[keep], an[keep], gxw[keep], gyw[keep], klw[keep], alw[keep]
            small = small[keep]
        kw, aw = kn, an
    return k_out, a_out, res, d11, d22


def bisect_envelope(
    cs: MF61Coefficients,
    c: CoefficientBlock,
    tx: FloatArray,
    ty: FloatArray,
    kappa: FloatArray,
    alpha: FloatArray,
    k_lim: FloatArray,
    a_lim: FloatArray,
    tol_n: float,
    inside: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Targets outside the envelope: bisection on the scale of the target along its ray (as the scan
    method), Newton warm-started at each step from the last scale that converged; ``kappa``, ``alpha``
    are where the first Newton iteration ended. Returns the envelope slips, residual, dFx/dkappa,
    dFy/dalpha there."""
    s_lo, s_hi = np.zeros(tx.size), np.ones(tx.size)
    best_k, best_a = kappa * 0.5, alpha * 0.5
    for _ in range(16):
        sc = 0.5 * (s_lo + s_hi)
        kn, an, rn, _, _ = newton_2d(cs, c, best_k, best_a, sc * tx, sc * ty, k_lim, a_lim, 6, inside)
        ok = rn <= max(tol_n, 1e-3)
        s_lo = np.where(ok, sc, s_lo)
        s_hi = np.where(ok, s_hi, sc)
        best_k = np.where(ok, kn, best_k)
        best_a = np.where(ok, an, best_a)
    fxv, fyv, j11, _, _, j22 = forces_jacobian(cs, c, best_k, best_a, inside)
    return best_k, best_a, np.hypot(fxv - tx, fyv - ty), j11, j22




def envelope_newton(
    cs: MF61Coefficients,
    c: CoefficientBlock,
    tx: FloatArray,
    ty: FloatArray,
    k0: FloatArray,
    a0: FloatArray,
    k_lim: FloatArray,
    a_lim: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, BoolArray]:
    """Targets outside the envelope: the envelope point on the ray to the target, directly.

    The envelope point on the ray through t = (tx, ty) is the largest scale s with F(kappa, alpha) = s t
    solvable in the Newton box; inside the box it is the fold of the map F, where dF/d(kappa, alpha) is
    singular (Lagrange: the gradient of the along-ray force t.F is then parallel to that of the
    across-ray force n.F, n = (-ty, tx)). So (kappa, alpha) solve
        g1 = n . F(kappa, alpha) = 0   (F on the ray),
        g2 = det J(kappa, alpha) = 0  (the fold),
    by Newton with dg1 = n^T J analytic and dg2 by forward differences of det J (step ``ENV_FD``:
    the MF Hessian is not written out); steps limited to 0.05 as the 2-D Newton, started at (k0, a0).
    A point stops after a step below ``ENV_TOL``; it is then evaluated once more (exact F and J).

    Returns kappa, alpha, |F - t| (N), dFx/dkappa, dFy/dalpha at the returned point and ``ok``: converged
    to a fold inside the box (|kappa| <= k_lim, |alpha| <= a_lim) with the force on the target's side of
    the ray, 0 < s < 1; the caller solves the other points by the ray bisection (a fold beyond the box,
    where the bisection's envelope is the box edge, or no convergence).
    """
    n = tx.size
    nt = np.hypot(tx, ty)
    nx, ny = -ty / nt, tx / nt
    k_out, a_out, res, d11, d22 = (np.full(n, np.nan) for _ in range(5))
    ok = np.zeros(n, bool)
    rows = np.arange(n)
    cw, kw, aw, nxw, nyw = c, k0, a0, nx, ny
    small = np.zeros(n, bool)
    h = ENV_FD
    for it in range(ENV_ITERS + 1):
        fx, fy, j11, j12, j21, j22 = forces_jacobian(cs, cw, kw, aw, False)
        if small.any() or it == ENV_ITERS:
            si = np.flatnonzero(small)
            r = rows[si]
            k_out[r], a_out[r], d11[r], d22[r] = kw[si], aw[si], j11[si], j22[si]
            # on the ray, on the target's side, not beyond it (the target is outside the envelope)
            sc = (fx[si] * tx[r] + fy[si] * ty[r]) / (nt[r] * nt[r])
            res[r] = np.hypot(fx[si] - tx[r], fy[si] - ty[r])
            ok[r] = (np.abs(kw[si]) <= k_lim[r]) & (np.abs(aw[si]) <= a_lim[r]) & (sc > 0) & (sc < 1)
            if it == ENV_ITERS or si.size == rows.size:
                break
            keep = np.flatnonzero(~small)
            rows, cw = rows[keep], cw.take(keep)
            kw, aw, nxw, nyw = kw[keep], aw[keep], nxw[keep], nyw[keep]
            fx, fy, j11, j12, j21, j22 = fx[keep], fy[keep], j11[keep], j12[keep], j21[keep], j22[keep]
        det = j11 * j22 - j12 * j21
        _, _, p11, p12, p21, p22 = forces_jacobian(cs, cw, kw + h, aw, False)
        _, _, q11, q12, q21, q22 = forces_jacobian(cs, cw, kw, aw + h, False)
        b11 = nxw * j11 + nyw * j21  # d(n.F)/dkappa
        b12 = nxw * j12 + nyw * j22  # d(n.F)/dalpha
        b21 = (p11 * p22 - p12 * p21 - det) / h  # d det/dkappa
        b22 = (q11 * q22 - q12 * q21 - det) / h  # d det/dalpha
        g1 = nxw * fx + nyw * fy
        dd = b11 * b22 - b12 * b21
        dd = np.where(np.abs(dd) > 1e-300, dd, 1e-300)
        dk = np.minimum(np.maximum(-(b22 * g1 - b12 * det) / dd, -STEP_LIMIT), STEP_LIMIT)
        da = np.minimum(np.maximum(-(-b21 * g1 + b11 * det) / dd, -STEP_LIMIT), STEP_LIMIT)
        small = (np.abs(dk) < ENV_TOL) & (np.abs(da) < ENV_TOL)
        kw, aw = kw + dk, aw + da
    ok &= np.isfinite(k_out) & np.isfinite(a_out)
    return k_out, a_out, res, d11, d22, ok
