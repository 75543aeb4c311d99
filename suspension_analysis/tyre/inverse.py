"""Inverse MF 6.1: the slip angle / slip ratio that produces a target force, on the stable branch.

Public API: :func:`inverse_lateral`, :func:`inverse_longitudinal` (1-D) and :func:`inverse_combined`
((kappa, alpha) for (Fx, Fy)). All solvers are vectorised over N points (array iterations with masks; no
per-point Python loop) and work in blocks of ``_BLOCK`` points so that temporaries stay in cache. scipy's
``brentq``/``newton`` are scalar or unbracketed, so the safeguarded solvers are written on numpy arrays.

Default method (``method="newton"``), for the operating points it covers (no turn slip, no alpha*,
Vx > VXLOW, curvatures E < 1, non-zero peak factors D, which is every point of the default mode 111 at
speed): the slip-independent terms of every point are computed once
(:func:`suspension_analysis.tyre.kernel.prepare_block`, the forward model's own equations, so forces agree to
rounding); the 1-D inverses are closed form in pure slip and a safeguarded Newton iteration under combined
slip (:mod:`suspension_analysis.tyre.pure_slip`); the combined inverse is a 2-D Newton iteration from the
pure-slip inverses, with the envelope point on the target's ray for targets outside the envelope
(:mod:`suspension_analysis.tyre.combined`).

Points outside what the fast path covers are solved by the scan method (``method="scan"``, for every mode,
and for comparison): a coarse scan from the zero-force slip for the first local peak, refined by
golden-section search, then the Illinois root on [zero-force slip, peak]; the combined inverse by a 2-D
Newton iteration with a finite-difference Jacobian and a bisection of the target's scale along its ray. Both
methods give the same slips (to < 1e-9) and the same saturation flags.

Signs are handled generally (e.g. PKY1 < 0 makes Fy decrease with alpha). Targets beyond the peak on
their side are *saturated*: the peak slip is returned and flagged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from suspension_analysis.tyre.combined import bisect_envelope, envelope_newton, newton_2d
from suspension_analysis.tyre.errors import TyreInputError
from suspension_analysis.tyre.kernel import BoolArray, CoefficientBlock, IntArray, prepare_block
from suspension_analysis.tyre.mf61 import ArrayLike, FloatArray, Mode
from suspension_analysis.tyre.model import DEFAULT_MODE, TyreModel
from suspension_analysis.tyre.pure_slip import solve_1d, zero_slip_stiffness

_GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)
_SCAN = 24  # coarse points between the zero-force slip and the range limit
_GOLDEN_ITERS = 36  # a scan cell pair (< 0.2 rad wide) shrinks by 0.618^36 = 3e-8: peak slip to < 1e-8
_ROOT_ITERS = 60
_ROOT_TOL = 1e-13
_BLOCK = 16384  # points per block of the fast path: temporaries stay in L2 cache
METHODS = ("newton", "scan")
STIFFNESS_FLOOR = 0.05
"""Least local stiffness used for slip uncertainties, as a share of the zero-slip stiffness."""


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
    the pure-slip peaks on the target's sides; ``residual_n`` = |F(kappa, alpha) - target|.

    Local stiffnesses (analytic on the fast path, central differences of step 1e-5 on the scan path):
    ``dfx_dkappa`` (N) and ``dfy_dalpha`` (N/rad) at the returned slips, ``dfx_dkappa_0`` and
    ``dfy_dalpha_0`` at zero slip; signed, MF sign convention."""

    kappa: FloatArray
    alpha_rad: FloatArray
    saturated: BoolArray
    utilisation: FloatArray
    residual_n: FloatArray
    dfx_dkappa: FloatArray | None = None
    dfy_dalpha: FloatArray | None = None
    dfx_dkappa_0: FloatArray | None = None
    dfy_dalpha_0: FloatArray | None = None

    def floored_stiffness(self) -> tuple[FloatArray, FloatArray]:
        """(|dFx/dkappa|, |dFy/dalpha|) at the solution, each floored at :data:`STIFFNESS_FLOOR` times its
        zero-slip value, N and N/rad: the slopes that turn a force's standard deviation into a slip's
        (sigma_slip = sigma_F / slope). The floor keeps a solution near the force peak, where the slope
        goes to zero, from reporting an unbounded slip uncertainty."""
        kk, ka, kk0, ka0 = self.dfx_dkappa, self.dfy_dalpha, self.dfx_dkappa_0, self.dfy_dalpha_0
        if kk is None or ka is None or kk0 is None or ka0 is None:
            raise TyreInputError("floored_stiffness: this result carries no stiffnesses")
        return (
            np.maximum(np.abs(kk), STIFFNESS_FLOOR * np.abs(kk0)),
            np.maximum(np.abs(ka), STIFFNESS_FLOOR * np.abs(ka0)),
        )


def _solve_1d_scan(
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
        arrs.append(np.asarray(a, np.float64))  # no copy of float64 input: the solvers only read it
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrs))
    except ValueError as exc:
        raise TyreInputError(f"inputs do not broadcast: {exc}") from None
    return shape, [np.broadcast_to(a, shape).reshape(-1) for a in arrs]


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise TyreInputError(f"method must be one of {METHODS}, got {method!r}")


def _fast_mode(m: Mode) -> bool:
    return not (m.turn_slip or m.alpha_star)


def _resolved_p(model: TyreModel, p: FloatArray) -> FloatArray:
    return np.where(p == 0, model.params["INFLPRES"], p)  # 0 = the file's INFLPRES, as fx_fy does


def _inverse_1d(
    model: TyreModel,
    which: str,
    t: FloatArray,
    fz: FloatArray,
    g: FloatArray,
    v: FloatArray,
    p: FloatArray,
    other: FloatArray,
    mode: int | Mode,
    method: str,
) -> InverseResult:
    """Flat-array 1-D inverse (``which`` "y": slip angle at slip ratio ``other``; "x": the converse)."""
    _check_method(method)
    m = Mode.parse(mode)
    cs = model.coefficients(m)
    lo, hi = cs.alpha_range if which == "y" else cs.kappa_range
    n = t.size
    slip, sat, f_pk, s_pk = np.empty(n), np.empty(n, bool), np.empty(n), np.empty(n)
    rest: list[IntArray] = [np.arange(n)]
    if method == "newton" and _fast_mode(m):
        pr = _resolved_p(model, p)
        rest = []
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for start in range(0, n, _BLOCK):
                sl = slice(start, min(start + _BLOCK, n))
                c, ok = prepare_block(cs, fz[sl], g[sl], v[sl], pr[sl])
                i = np.flatnonzero(ok)
                if i.size == ok.size:
                    r = solve_1d(cs, c, which, other[sl], t[sl], lo, hi)
                else:
                    r = solve_1d(cs, c.take(i), which, other[sl][i], t[sl][i], lo, hi)
                    rest.append(start + np.flatnonzero(~ok))
                gi = start + i
                slip[gi], sat[gi], f_pk[gi], s_pk[gi] = r
    idx = np.concatenate(rest) if rest else np.zeros(0, np.intp)
    if idx.size:
        fz_, g_, v_, p_, o_ = fz[idx], g[idx], v[idx], p[idx], other[idx]

        def force(s: FloatArray, i: np.ndarray) -> FloatArray:
            if which == "y":
                return model.fx_fy(fz_[i], o_[i], s, g_[i], vx=v_[i], p=p_[i], mode=m)[1]
            return model.fx_fy(fz_[i], s, o_[i], g_[i], vx=v_[i], p=p_[i], mode=m)[0]

        r_scan = _solve_1d_scan(force, t[idx], lo, hi)
        slip[idx], sat[idx], f_pk[idx], s_pk[idx] = (
            r_scan.slip,
            r_scan.saturated,
            r_scan.peak_force_n,
            r_scan.peak_slip,
        )
    with np.errstate(divide="ignore", invalid="ignore"):
        util = np.where(f_pk != 0, t / f_pk, np.inf)
    return InverseResult(slip, sat, f_pk, s_pk, util)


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
    *,
    method: str = "newton",
) -> InverseResult:
    """Slip angle (rad) giving lateral force ``fy`` (N) at load ``fz`` (N), camber ``gamma`` (rad),
    speed ``vx`` (m/s), pressure ``p`` (Pa) and slip ratio ``kappa``; stable branch only.

    ``method``: "newton" (default, closed form / safeguarded Newton, see the module docstring) or
    "scan" (scan + golden-section + Illinois, every mode, ~50x slower, same results)."""
    vx_ = model.params["LONGVL"] if vx is None else vx
    p_ = model.params["INFLPRES"] if p is None else p
    shape, (t, fz_, g_, v_, p2, k_) = _broadcast(
        ("fy", "fz", "gamma", "vx", "p", "kappa"), fy, fz, gamma, vx_, p_, kappa
    )
    return _reshape(_inverse_1d(model, "y", t, fz_, g_, v_, p2, k_, mode, method), shape)


def inverse_longitudinal(
    model: TyreModel,
    fx: ArrayLike,
    fz: ArrayLike,
    gamma: ArrayLike = 0.0,
    vx: ArrayLike | None = None,
    p: ArrayLike | None = None,
    alpha: ArrayLike = 0.0,
    mode: int | Mode = DEFAULT_MODE,
    *,
    method: str = "newton",
) -> InverseResult:
    """Slip ratio giving longitudinal force ``fx`` (N) at slip angle ``alpha`` (rad); stable branch only.
    ``method`` as :func:`inverse_lateral`."""
    vx_ = model.params["LONGVL"] if vx is None else vx
    p_ = model.params["INFLPRES"] if p is None else p
    shape, (t, fz_, g_, v_, p2, a_) = _broadcast(
        ("fx", "fz", "gamma", "vx", "p", "alpha"), fx, fz, gamma, vx_, p_, alpha
    )
    return _reshape(_inverse_1d(model, "x", t, fz_, g_, v_, p2, a_, mode, method), shape)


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
    *,
    method: str = "newton",
) -> CombinedInverseResult:
    """(kappa, alpha) giving both ``fx`` and ``fy`` (N) under combined slip.

    Start from the pure-slip inverses, then a vectorised 2-D Newton iteration (analytic Jacobian with
    ``method="newton"``, finite differences with ``"scan"``), steps limited to 0.05 and slips kept
    inside the pure-slip stable ranges (x1.5). Points that do not converge to ``tol_n`` lie outside
    the envelope and are flagged saturated; their slips give the envelope point on the target's ray:
    with ``method="newton"`` the fold of F on the ray (:func:`envelope_newton`, to ~1e-10 in the slips;
    the ray bisection where the fold lies beyond the Newton box or is not found), with ``"scan"`` a
    bisection on the scale (2^-16, Newton warm-started at each step, which can stop short of the fold).
    """
    _check_method(method)
    m = Mode.parse(mode)
    vx_ = model.params["LONGVL"] if vx is None else vx
    p_ = model.params["INFLPRES"] if p is None else p
    shape, (tx, ty, fz_, g_, v_, p2) = _broadcast(
        ("fx", "fy", "fz", "gamma", "vx", "p"), fx, fy, fz, gamma, vx_, p_
    )
    if method == "scan" or not _fast_mode(m):
        return _reshape_combined(_combined_scan(model, tx, ty, fz_, g_, v_, p2, m, tol_n, "scan"), shape)
    n = tx.size
    kappa, alpha, util = np.empty(n), np.empty(n), np.empty(n)
    sat = np.empty(n, bool)
    residual, dfx_dk, dfy_da, dfx_dk0, dfy_da0 = (np.empty(n) for _ in range(5))
    cs = model.coefficients(m)
    pr = _resolved_p(model, p2)
    k_rng, a_rng = cs.kappa_range, cs.alpha_range
    rest: list[IntArray] = []
    # targets outside the envelope, gathered over the blocks so that their (long) bisection runs on
    # large arrays: per block there are too few of them and numpy's per-call cost would dominate
    out_i: list[IntArray] = []
    out_c: list[CoefficientBlock] = []
    out_ka: list[tuple[FloatArray, ...]] = []
    out_inside = True
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for start in range(0, n, _BLOCK):
            sl = slice(start, min(start + _BLOCK, n))
            pb = pr[sl]
            if pb.size and pb.min() == pb.max():
                pb = pb[:1]  # one pressure (a tyre's): its terms are computed once, as scalars
            c, ok = prepare_block(cs, fz_[sl], g_[sl], v_[sl], pb)
            i = np.flatnonzero(ok)
            if i.size < ok.size:
                rest.append(start + np.flatnonzero(~ok))
                c = c.take(i)
            if not i.size:
                continue
            gi = start + i
            gx, gy = tx[gi], ty[gi]
            # pure-slip inverses (closed form) give the start and the slip bounds
            zeros = np.zeros(i.size)
            sx, _, fpx, spx = solve_1d(cs, c, "x", zeros, gx, *k_rng)
            sy, _, fpy, spy = solve_1d(cs, c, "y", zeros, gy, *a_rng)
            k_lim, a_lim = 1.5 * np.abs(spx), 1.5 * np.abs(spy)
            util[gi] = np.hypot(gx / fpx, gy / fpy)
            dfx_dk0[gi], dfy_da0[gi] = zero_slip_stiffness(cs, c)
            # the Newton box strictly inside the file's slip range: no clipping needed in the kernel
            inside = bool(
                np.all(k_lim < min(cs.k_hi, -cs.k_lo)) and np.all(a_lim < min(cs.a_hi, -cs.a_lo))
            )
            kb, ab, rb, jk, ja = newton_2d(
                cs, c, np.clip(sx, -k_lim, k_lim), np.clip(sy, -a_lim, a_lim), gx, gy, k_lim, a_lim, 12, inside
            )
            sb = ~(rb <= tol_n)
            kappa[gi], alpha[gi], sat[gi], residual[gi], dfx_dk[gi], dfy_da[gi] = kb, ab, sb, rb, jk, ja
            bad = np.flatnonzero(sb)
            if bad.size:
                out_i.append(gi[bad])
                out_c.append(c.take(bad))
                # envelope start: the target's direction on the pure-slip friction ellipse, each slip
                # that share of its pure peak slip (exact for a pure-slip target)
                ue = util[gi[bad]]
                out_ka.append((
                    kb[bad], ab[bad], k_lim[bad], a_lim[bad],
                    np.abs(gx[bad] / fpx[bad]) / ue * spx[bad], np.abs(gy[bad] / fpy[bad]) / ue * spy[bad],
                ))
                out_inside &= inside
        if out_i:
            gb = np.concatenate(out_i)
            cb = CoefficientBlock(
                frozenset.intersection(*(x.flags for x in out_c)), np.concatenate([x.data for x in out_c], axis=1)
            )
            kb, ab, klb, alb, ke, ae = (np.concatenate([x[j] for x in out_ka]) for j in range(6))
            for s0 in range(0, gb.size, _BLOCK):
                sl = slice(s0, s0 + _BLOCK)
                gs = gb[sl]
                cbs = cb.take(np.arange(sl.start, min(sl.stop, gb.size)))
                *r5, env_ok = envelope_newton(cs, cbs, tx[gs], ty[gs], ke[sl], ae[sl], klb[sl], alb[sl])
                kappa[gs], alpha[gs], residual[gs], dfx_dk[gs], dfy_da[gs] = r5
                fb = np.flatnonzero(~env_ok & np.isnan(r5[0]))
                if fb.size:  # no convergence from the ellipse start: again from the 2-D Newton's end
                    gf = gs[fb]
                    *r6, ok6 = envelope_newton(
                        cs, cbs.take(fb), tx[gf], ty[gf], kb[sl][fb], ab[sl][fb], klb[sl][fb], alb[sl][fb]
                    )
                    kappa[gf], alpha[gf], residual[gf], dfx_dk[gf], dfy_da[gf] = r6
                    env_ok[fb] = ok6
                fb = np.flatnonzero(~env_ok)
                if fb.size:  # no fold in the box (or no convergence): the ray bisection
                    gf = gs[fb]
                    kappa[gf], alpha[gf], residual[gf], dfx_dk[gf], dfy_da[gf] = bisect_envelope(
                        cs, cbs.take(fb), tx[gf], ty[gf], kb[sl][fb], ab[sl][fb], klb[sl][fb], alb[sl][fb],
                        tol_n, out_inside,
                    )
    if rest:
        idx = np.concatenate(rest)
        r = _combined_scan(model, tx[idx], ty[idx], fz_[idx], g_[idx], v_[idx], p2[idx], m, tol_n, "scan")
        kappa[idx], alpha[idx], sat[idx], residual[idx] = r.kappa, r.alpha_rad, r.saturated, r.residual_n
        util[idx] = r.utilisation
        assert r.dfx_dkappa is not None and r.dfy_dalpha is not None
        assert r.dfx_dkappa_0 is not None and r.dfy_dalpha_0 is not None
        dfx_dk[idx], dfy_da[idx], dfx_dk0[idx], dfy_da0[idx] = (
            r.dfx_dkappa, r.dfy_dalpha, r.dfx_dkappa_0, r.dfy_dalpha_0
        )
    return _reshape_combined(
        CombinedInverseResult(kappa, alpha, sat, util, residual, dfx_dk, dfy_da, dfx_dk0, dfy_da0), shape
    )


def _reshape_combined(r: CombinedInverseResult, shape: tuple[int, ...]) -> CombinedInverseResult:
    def rs(x: FloatArray | None) -> FloatArray | None:
        return None if x is None else np.asarray(x).reshape(shape)

    return CombinedInverseResult(
        r.kappa.reshape(shape),
        r.alpha_rad.reshape(shape),
        r.saturated.reshape(shape),
        np.asarray(r.utilisation).reshape(shape),
        r.residual_n.reshape(shape),
        rs(r.dfx_dkappa),
        rs(r.dfy_dalpha),
        rs(r.dfx_dkappa_0),
        rs(r.dfy_dalpha_0),
    )


def _combined_scan(
    model: TyreModel,
    tx: FloatArray,
    ty: FloatArray,
    fz_: FloatArray,
    g_: FloatArray,
    v_: FloatArray,
    p2: FloatArray,
    mode: Mode,
    tol_n: float,
    method: str,
) -> CombinedInverseResult:
    """The scan method's combined inverse (finite-difference Jacobian, scan pure-slip start), flat arrays."""
    n = tx.size
    rx = _inverse_1d(model, "x", tx, fz_, g_, v_, p2, np.zeros(n), mode, method)
    ry = _inverse_1d(model, "y", ty, fz_, g_, v_, p2, np.zeros(n), mode, method)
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

    def slope(k: ArrayLike, a: ArrayLike, dk: float, da: float, j: int) -> FloatArray:
        # central difference of Fx (j = 0) along kappa or of Fy (j = 1) along alpha
        hi = model.fx_fy(fz_, np.add(k, dk), np.add(a, da), g_, vx=v_, p=p2, mode=mode)[j]
        lo = model.fx_fy(fz_, np.subtract(k, dk), np.subtract(a, da), g_, vx=v_, p=p2, mode=mode)[j]
        return np.asarray((hi - lo) / (2.0 * (dk + da)))

    h = 1e-5
    return CombinedInverseResult(
        kappa,
        alpha,
        sat,
        np.asarray(util),
        residual,
        slope(kappa, alpha, h, 0.0, 0),
        slope(kappa, alpha, 0.0, h, 1),
        slope(0.0, 0.0, h, 0.0, 0),
        slope(0.0, 0.0, 0.0, h, 1),
    )
