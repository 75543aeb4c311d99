"""Inverse MF 6.1: the slip angle / slip ratio that produces a target force, on the stable branch.

All solvers are vectorised over N points (fixed iteration counts with masks; no per-point Python loop).
scipy's ``brentq``/``minimize_scalar`` are scalar-only, so the bracketed solvers here (golden-section
peak search, Illinois regula falsi root) are written on numpy arrays.

Method for one slip (``inverse_lateral``/``inverse_longitudinal``), per point:
1. zero-force slip ``s0`` from a linearisation at 0 (F(0) and a central-difference slope);
2. the side of ``s0`` on which F moves towards the target; a coarse scan from ``s0`` to the file's range
   limit finds the first local peak (max or min) of F, refined by golden-section search:
   ``peak_force_n``, ``peak_slip`` (a range limit is the peak when F still grows there);
3. targets beyond the peak are *saturated*: the peak slip is returned and flagged; otherwise the root
   of F(s) = target is bracketed in [s0, peak_slip] where F is monotonic (the stable branch) and found
   by the Illinois method to |ds| < 1e-13.

Signs are handled generally (e.g. PKY1 < 0 makes Fy decrease with alpha): the search follows the
slope's sign found in step 1.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.tyre.errors import TyreInputError
from suspension_analysis.tyre.mf61 import ArrayLike, FloatArray, Mode
from suspension_analysis.tyre.model import DEFAULT_MODE, TyreModel

BoolArray = npt.NDArray[np.bool_]
_GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)
_SCAN = 24  # coarse points between the zero-force slip and the range limit
_GOLDEN_ITERS = 36  # a scan cell pair (< 0.2 rad wide) shrinks by 0.618^36 = 3e-8: peak slip to < 1e-8
_ROOT_ITERS = 60
_ROOT_TOL = 1e-13
_DEFAULT_RANGE = {"alpha": (-1.2, 1.2), "kappa": (-1.0, 1.0)}  # used where the file gives no range


@dataclass(frozen=True)
class InverseResult:
    """Result of a 1-D inverse, arrays of the broadcast input shape.

    ``slip`` is the slip angle (rad) or slip ratio (-); ``saturated`` is True where the target is beyond
    the tyre's peak on that side (``slip`` is then the peak slip); ``peak_force_n`` and ``peak_slip`` are
    the signed peak on the target's side; ``utilisation`` = target / peak (1 at the limit).
    """

    slip: FloatArray
    saturated: BoolArray
    peak_force_n: FloatArray
    peak_slip: FloatArray
    utilisation: FloatArray


@dataclass(frozen=True)
class CombinedInverseResult:
    """Result of :func:`inverse_combined`: ``kappa`` (-), ``alpha_rad``; ``saturated`` where the target
    (Fx, Fy) lies outside the combined-slip envelope (slips then give the envelope point on the ray to
    the target); ``utilisation`` = friction-ellipse measure sqrt((Fx/Fx_peak)^2 + (Fy/Fy_peak)^2) with
    the pure-slip peaks on the target's sides; ``residual_n`` = |F(kappa, alpha) - target|."""

    kappa: FloatArray
    alpha_rad: FloatArray
    saturated: BoolArray
    utilisation: FloatArray
    residual_n: FloatArray


def _range(model: TyreModel, which: str) -> tuple[float, float]:
    lo, hi = model.alpha_range_rad if which == "alpha" else model.kappa_range
    dlo, dhi = _DEFAULT_RANGE[which]
    return (lo if np.isfinite(lo) else dlo), (hi if np.isfinite(hi) else dhi)


def _solve_1d(
    force: Callable[[FloatArray, np.ndarray], FloatArray], target: FloatArray, lo: float, hi: float
) -> InverseResult:
    """Vectorised 1-D inverse of ``force(slip, index)`` (``index`` selects the points evaluated)."""
    n = target.size
    all_idx = np.arange(n)
    h = 1e-5
    f0 = force(np.zeros(n), all_idx)
    slope = (force(np.full(n, h), all_idx) - force(np.full(n, -h), all_idx)) / (2 * h)
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.where(slope != 0, -f0 / slope, 0.0)
    s0 = np.clip(np.nan_to_num(s0), 0.5 * lo, 0.5 * hi)
    fs0 = force(s0, all_idx)
    up = target >= fs0  # target above F(s0): look for the maximum, else the minimum
    sg = np.where(slope >= 0, 1.0, -1.0)
    direction = np.where(up, sg, -sg)  # slip direction in which F moves towards the target
    q = np.where(up, 1.0, -1.0)  # maximise q * F
    bound = np.where(direction > 0, hi, lo)
    # Coarse scan outwards from s0 (points denser near s0) for the FIRST local extremum of q*F: beyond it
    # the curve may have others (e.g. combined-slip shapes at large slip), which are not the stable peak.
    frac = (np.arange(_SCAN + 1) / _SCAN) ** 2
    grid = s0[:, None] + (bound - s0)[:, None] * frac[None, :]
    gq = np.empty_like(grid)
    gq[:, 0] = q * fs0
    gq[:, 1:] = q[:, None] * force(grid[:, 1:].reshape(-1), np.repeat(all_idx, _SCAN)).reshape(n, _SCAN)
    falls = gq[:, 1:] < gq[:, :-1]
    first = np.where(falls.any(axis=1), np.argmax(falls, axis=1), _SCAN)
    a = grid[all_idx, np.maximum(first - 1, 0)]
    b = grid[all_idx, np.minimum(first + 1, _SCAN)]
    x1 = b - _GOLDEN * (b - a)
    x2 = a + _GOLDEN * (b - a)
    g1 = q * force(x1, all_idx)
    g2 = q * force(x2, all_idx)
    for _ in range(_GOLDEN_ITERS):
        left = g1 > g2  # maximum in [a, x2]
        b = np.where(left, x2, b)
        a = np.where(left, a, x1)
        nx1 = np.where(left, b - _GOLDEN * (b - a), x2)
        nx2 = np.where(left, x1, a + _GOLDEN * (b - a))
        newx = np.where(left, nx1, nx2)
        gnew = q * force(newx, all_idx)
        g1, g2 = np.where(left, gnew, g2), np.where(left, g1, gnew)
        x1, x2 = nx1, nx2
    s_pk = np.where(g1 > g2, x1, x2)
    f_pk = force(s_pk, all_idx)
    # the end point of the range can be the extremum (F still rising at the limit)
    saturated = q * (target - f_pk) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        util = np.where(f_pk != 0, target / f_pk, np.inf)
    slip = s_pk.copy()
    # Illinois root on [s0, s_pk] for the points not saturated
    idx = np.flatnonzero(~saturated)
    if idx.size:
        xa, xb = s0[idx], s_pk[idx]
        fa, fb = fs0[idx] - target[idx], f_pk[idx] - target[idx]
        xr = xb.copy()
        side = np.zeros(idx.size)
        active = np.ones(idx.size, bool)
        done_a = fa == 0
        done_b = fb == 0
        xr[done_a] = xa[done_a]
        active &= ~(done_a | done_b)
        for _ in range(_ROOT_ITERS):
            if not active.any():
                break
            act = np.flatnonzero(active)
            den = fb[act] - fa[act]
            xn = np.where(
                den != 0,
                (xa[act] * fb[act] - xb[act] * fa[act]) / np.where(den != 0, den, 1.0),
                0.5 * (xa[act] + xb[act]),
            )
            fn = force(xn, idx[act]) - target[idx[act]]
            xr[act] = xn
            same_b = fn * fb[act] > 0  # root between xa and xn: xn replaces xb
            # Illinois modification: halve the retained end's value when the same end is kept twice
            fa_new = np.where(same_b & (side[act] == -1), 0.5 * fa[act], fa[act])
            fb_new = np.where(~same_b & (side[act] == 1), 0.5 * fb[act], fb[act])
            xa[act] = np.where(same_b, xa[act], xn)
            fa[act] = np.where(same_b, fa_new, fn)
            xb[act] = np.where(same_b, xn, xb[act])
            fb[act] = np.where(same_b, fn, fb_new)
            side[act] = np.where(same_b, -1.0, 1.0)
            conv = (np.abs(xb[act] - xa[act]) < _ROOT_TOL) | (
                np.abs(fn) <= 1e-13 * (1.0 + np.abs(target[idx[act]]))
            )
            active[act] = ~conv
        slip[idx] = xr
    return InverseResult(slip, saturated, f_pk, s_pk, util)


def _broadcast(names: tuple[str, ...], *values: ArrayLike) -> tuple[tuple[int, ...], list[FloatArray]]:
    arrs = []
    for name, v in zip(names, values, strict=True):
        a = np.asarray(v)
        if a.dtype.kind not in "biuf":
            raise TyreInputError(f"{name} must be real numbers, got dtype {a.dtype}")
        arrs.append(a.astype(np.float64))
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrs))
    except ValueError as exc:
        raise TyreInputError(f"inputs do not broadcast: {exc}") from None
    return shape, [np.broadcast_to(a, shape).reshape(-1) for a in arrs]


def _reshape(r: InverseResult, shape: tuple[int, ...]) -> InverseResult:
    return InverseResult(
        r.slip.reshape(shape),
        r.saturated.reshape(shape),
        r.peak_force_n.reshape(shape),
        r.peak_slip.reshape(shape),
        np.asarray(r.utilisation).reshape(shape),
    )


def inverse_lateral(
    model: TyreModel,
    fy: ArrayLike,
    fz: ArrayLike,
    gamma: ArrayLike = 0.0,
    vx: ArrayLike | None = None,
    p: ArrayLike | None = None,
    kappa: ArrayLike = 0.0,
    mode: int | Mode = DEFAULT_MODE,
) -> InverseResult:
    """Slip angle (rad) giving lateral force ``fy`` (N) at load ``fz`` (N), camber ``gamma`` (rad),
    speed ``vx`` (m/s), pressure ``p`` (Pa) and slip ratio ``kappa``; stable branch only."""
    vx_ = model.params["LONGVL"] if vx is None else vx
    p_ = model.params["INFLPRES"] if p is None else p
    shape, (t, fz_, g_, v_, p2, k_) = _broadcast(
        ("fy", "fz", "gamma", "vx", "p", "kappa"), fy, fz, gamma, vx_, p_, kappa
    )

    def force(s: FloatArray, i: np.ndarray) -> FloatArray:
        return model.fx_fy(fz_[i], k_[i], s, g_[i], vx=v_[i], p=p2[i], mode=mode)[1]

    lo, hi = _range(model, "alpha")
    return _reshape(_solve_1d(force, t, lo, hi), shape)


def inverse_longitudinal(
    model: TyreModel,
    fx: ArrayLike,
    fz: ArrayLike,
    gamma: ArrayLike = 0.0,
    vx: ArrayLike | None = None,
    p: ArrayLike | None = None,
    alpha: ArrayLike = 0.0,
    mode: int | Mode = DEFAULT_MODE,
) -> InverseResult:
    """Slip ratio giving longitudinal force ``fx`` (N) at slip angle ``alpha`` (rad); stable branch only."""
    vx_ = model.params["LONGVL"] if vx is None else vx
    p_ = model.params["INFLPRES"] if p is None else p
    shape, (t, fz_, g_, v_, p2, a_) = _broadcast(
        ("fx", "fz", "gamma", "vx", "p", "alpha"), fx, fz, gamma, vx_, p_, alpha
    )

    def force(s: FloatArray, i: np.ndarray) -> FloatArray:
        return model.fx_fy(fz_[i], s, a_[i], g_[i], vx=v_[i], p=p2[i], mode=mode)[0]

    lo, hi = _range(model, "kappa")
    return _reshape(_solve_1d(force, t, lo, hi), shape)


def inverse_combined(
    model: TyreModel,
    fx: ArrayLike,
    fy: ArrayLike,
    fz: ArrayLike,
    gamma: ArrayLike = 0.0,
    vx: ArrayLike | None = None,
    p: ArrayLike | None = None,
    mode: int | Mode = DEFAULT_MODE,
    tol_n: float = 1e-6,
) -> CombinedInverseResult:
    """(kappa, alpha) giving both ``fx`` and ``fy`` (N) under combined slip.

    Start from the pure-slip inverses, then a vectorised 2-D Newton iteration with a finite-difference
    Jacobian, steps limited to 0.05 and slips kept inside the pure-slip stable ranges (x1.5). Points that
    do not converge to ``tol_n`` lie outside the envelope: the target is scaled along its ray by a
    bisection on the scale (Newton warm-started at each step) to the envelope, and flagged saturated.
    """
    vx_ = model.params["LONGVL"] if vx is None else vx
    p_ = model.params["INFLPRES"] if p is None else p
    shape, (tx, ty, fz_, g_, v_, p2) = _broadcast(
        ("fx", "fy", "fz", "gamma", "vx", "p"), fx, fy, fz, gamma, vx_, p_
    )
    n = tx.size
    rx = inverse_longitudinal(model, tx, fz_, g_, v_, p2, 0.0, mode)
    ry = inverse_lateral(model, ty, fz_, g_, v_, p2, 0.0, mode)
    k_lim = 1.5 * np.abs(rx.peak_slip)
    a_lim = 1.5 * np.abs(ry.peak_slip)
    kappa = np.clip(rx.slip, -k_lim, k_lim)
    alpha = np.clip(ry.slip, -a_lim, a_lim)
    with np.errstate(divide="ignore", invalid="ignore"):
        util = np.hypot(tx / rx.peak_force_n, ty / ry.peak_force_n)

    def newton(
        k: FloatArray, a: FloatArray, gx: FloatArray, gy: FloatArray, i: np.ndarray, iters: int
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        hk, ha = 1e-7, 1e-7
        res = np.full(i.size, np.inf)
        for _ in range(iters):
            fxv, fyv = model.fx_fy(fz_[i], k, a, g_[i], vx=v_[i], p=p2[i], mode=mode)
            ex, ey = fxv - gx, fyv - gy
            res = np.hypot(ex, ey)
            fxk, fyk = model.fx_fy(fz_[i], k + hk, a, g_[i], vx=v_[i], p=p2[i], mode=mode)
            fxa, fya = model.fx_fy(fz_[i], k, a + ha, g_[i], vx=v_[i], p=p2[i], mode=mode)
            j11, j21 = (fxk - fxv) / hk, (fyk - fyv) / hk
            j12, j22 = (fxa - fxv) / ha, (fya - fyv) / ha
            det = j11 * j22 - j12 * j21
            det = np.where(np.abs(det) > 1e-30, det, 1e-30)
            dk = -(j22 * ex - j12 * ey) / det
            da = -(-j21 * ex + j11 * ey) / det
            dk = np.clip(dk, -0.05, 0.05)
            da = np.clip(da, -0.05, 0.05)
            k = np.clip(k + dk, -k_lim[i], k_lim[i])
            a = np.clip(a + da, -a_lim[i], a_lim[i])
        fxv, fyv = model.fx_fy(fz_[i], k, a, g_[i], vx=v_[i], p=p2[i], mode=mode)
        res = np.hypot(fxv - gx, fyv - gy)
        return k, a, res

    idx = np.arange(n)
    kappa, alpha, residual = newton(kappa, alpha, tx, ty, idx, 12)
    sat = ~(residual <= tol_n)
    bad = np.flatnonzero(sat)
    if bad.size:
        s_lo, s_hi = np.zeros(bad.size), np.ones(bad.size)
        kb, ab = kappa[bad] * 0.5, alpha[bad] * 0.5
        best_k, best_a = kb.copy(), ab.copy()
        for _ in range(16):
            s = 0.5 * (s_lo + s_hi)
            kn, an, rn = newton(best_k, best_a, s * tx[bad], s * ty[bad], bad, 6)
            ok = rn <= max(tol_n, 1e-3)
            s_lo = np.where(ok, s, s_lo)
            s_hi = np.where(ok, s_hi, s)
            best_k = np.where(ok, kn, best_k)
            best_a = np.where(ok, an, best_a)
        kappa[bad], alpha[bad] = best_k, best_a
        fxv, fyv = model.fx_fy(fz_[bad], best_k, best_a, g_[bad], vx=v_[bad], p=p2[bad], mode=mode)
        residual[bad] = np.hypot(fxv - tx[bad], fyv - ty[bad])
    return CombinedInverseResult(
        kappa.reshape(shape),
        alpha.reshape(shape),
        sat.reshape(shape),
        np.asarray(util).reshape(shape),
        residual.reshape(shape),
    )
