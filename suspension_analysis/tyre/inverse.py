"""Inverse MF 6.1: the slip angle / slip ratio that produces a target force, on the stable branch.

All solvers are vectorised over N points (array iterations with masks; no per-point Python loop) and
work in blocks of ``_BLOCK`` points so that temporaries stay in cache. scipy's ``brentq``/``newton``
are scalar or unbracketed, so the safeguarded solvers here are written on numpy arrays.

Default method (``method="newton"``), for the operating points it covers (no turn slip, no alpha*,
Vx > VXLOW, curvatures E < 1, non-zero peak factors D, which is every point of the default mode 111 at
speed):

1. the slip-independent coefficients of every point are computed once (:func:`_prepare`, the equations
   of :func:`suspension_analysis.tyre.mf61.evaluate` in the same order, so forces agree to rounding);
2. pure slip (the other slip is 0, so Gyk = 1, SVyk = 0, resp. Gxa = 1): F = D sin(C atan(u)) + Sv with
   u = z - E (z - atan z), z = B (s + Sh) is inverted in closed form. The peak is at
   C atan(u) = +-pi/2 (if C > 1, else or if beyond it the file's range limit), the root at
   C atan(u) = asin((F - Sv)/D); only u(z) = u needs an iteration, a Newton iteration that is
   monotone because u(z) is convex (E < 0) or concave (0 < E < 1) on each side of 0, started at z = u;
3. combined slip in a 1-D inverse (kappa != 0 for Fy, alpha != 0 for Fx): the peak by a safeguarded
   Newton iteration on dF/ds = 0 (analytic dF/ds, d2F/ds2 by a difference of it) started at the pure
   curve's peak, then the root of F = target on [zero-force slip, peak] by a safeguarded Newton
   iteration with analytic dF/ds (bisection where a step would leave the bracket);
4. :func:`inverse_combined`: 2-D Newton on (kappa, alpha) with the analytic Jacobian from the pure-slip
   inverses; points that do not converge are outside the envelope: their envelope point on the ray to
   the target is the fold of F there (:func:`_envelope_newton`: Newton on n.F = 0, det J = 0), or,
   where that finds no fold inside the Newton box, the ray bisection of the scan method.

Points outside what the fast path covers are solved by the original method (``method="scan"``, kept
for them and for comparison): a coarse scan from the zero-force slip for the first local peak, refined
by golden-section search, then the Illinois root on [zero-force slip, peak]. Both methods give the
same slips (to < 1e-9) and the same saturation flags.

Signs are handled generally (e.g. PKY1 < 0 makes Fy decrease with alpha). Targets beyond the peak on
their side are *saturated*: the peak slip is returned and flagged.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.tyre.errors import TyreInputError
from suspension_analysis.tyre.mf61 import ArrayLike, FloatArray, Mode
from suspension_analysis.tyre.model import DEFAULT_MODE, TyreModel

BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]
_GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)
_SCAN = 24  # coarse points between the zero-force slip and the range limit
_GOLDEN_ITERS = 36  # a scan cell pair (< 0.2 rad wide) shrinks by 0.618^36 = 3e-8: peak slip to < 1e-8
_ROOT_ITERS = 60
_ROOT_TOL = 1e-13
_DEFAULT_RANGE = {"alpha": (-1.2, 1.2), "kappa": (-1.0, 1.0)}  # used where the file gives no range
_EPS = 1e-6  # MFeval's singularity guard, as in mf61
_BLOCK = 16384  # points per block of the fast path: temporaries stay in L2 cache
_ZINV_ITERS = 40  # bound only: the monotone Newton iteration of _zinv needs <= 9 steps for E in [-30, 0.999]
_NEWTON_ITERS = 60  # bound only of the safeguarded 1-D iterations (bisection fallback halves the bracket)
_FD_STEP = 1e-6  # slip step of the difference quotient d2F/ds2 = (F'(s) - F'(s - h))/h in the peak search
METHODS = ("newton", "scan")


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


def _range(model: TyreModel, which: str) -> tuple[float, float]:
    lo, hi = model.alpha_range_rad if which == "alpha" else model.kappa_range
    dlo, dhi = _DEFAULT_RANGE[which]
    return (lo if np.isfinite(lo) else dlo), (hi if np.isfinite(hi) else dhi)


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


# ------------------------------------------------------------------------------------------------------
# Fast path: per-point coefficients, forces with analytic slip derivatives, closed-form pure inverse
# ------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Consts:
    """Slip-independent scalars of the fast path (file coefficients and the slip clip limits)."""

    cx: float
    cy: float
    cxa: float
    shxa: float
    cyk: float
    rbx2: float
    lxal: float
    rby2: float
    rby3: float
    lyka: float
    rvy4: float
    rvy5: float
    rvy6: float
    lvyka: float
    k_lo: float
    k_hi: float
    a_lo: float
    a_hi: float


_COEF_FIELDS = "dx bx ex_p ex_n shx svx dy by ey_p ey_n shy svy bxa0 exa byk0 eyk shyk dvyk0".split()


class _Coef:
    """Slip-independent MF 6.1 coefficients of N points (arrays of shape (N,)); see :func:`_prepare`.

    Longitudinal kernel ``dx, bx, ex_p/ex_n (E for kx >= 0 / < 0), shx, svx``; lateral kernel
    ``dy, by, ey_p/ey_n, shy, svy``; combined weights: ``bxa0`` = RBX1 + RBX3 gamma^2, ``exa``;
    ``byk0`` = RBY1 + RBY4 gamma^2, ``eyk``, ``shyk``; ``dvyk0`` = muy Fz (RVY1 + RVY2 dfz + RVY3 gamma).
    """

    __slots__ = (*_COEF_FIELDS, "flags", "data")

    dx: FloatArray
    bx: FloatArray
    ex_p: FloatArray
    ex_n: FloatArray
    shx: FloatArray
    svx: FloatArray
    dy: FloatArray
    by: FloatArray
    ey_p: FloatArray
    ey_n: FloatArray
    shy: FloatArray
    svy: FloatArray
    bxa0: FloatArray
    exa: FloatArray
    byk0: FloatArray
    eyk: FloatArray
    shyk: FloatArray
    dvyk0: FloatArray

    flags: frozenset[str]
    """Names of the fields that are exactly 0 at every point, and "ex_same" / "ey_same" where
    E(x >= 0) equals E(x < 0) everywhere: :func:`_fj` then skips those terms (exact, not approximate)."""

    data: FloatArray
    """(18, N): the fields are its rows (views), so that a subset is one gather, not eighteen."""

    def __init__(
        self, flags: frozenset[str] = frozenset(), data: FloatArray | None = None, **values: FloatArray
    ) -> None:
        if data is None:
            n = max(np.shape(values[name])[0] for name in _COEF_FIELDS)
            data = np.empty((len(_COEF_FIELDS), n))
            for i, name in enumerate(_COEF_FIELDS):
                data[i] = values[name]
        self.data = data
        for i, name in enumerate(_COEF_FIELDS):
            setattr(self, name, data[i])
        self.flags = flags

    def take(self, idx: IntArray) -> _Coef:
        # a subset keeps every flag (zeros stay zeros)
        return _Coef(self.flags, self.data[:, idx])


def _sgn1(x: FloatArray) -> FloatArray:
    return np.where(x < 0, -1.0, 1.0)


def _prepare(
    k: dict[str, float], fz: FloatArray, gamma: FloatArray, vx: FloatArray, p: FloatArray, mode: Mode
) -> tuple[_Consts, _Coef, BoolArray]:
    """Coefficients of the fast path and the mask of points it covers.

    ``fz`` N, ``gamma`` rad, ``vx`` m/s, ``p`` Pa (0 already replaced by INFLPRES), shape (N,). The
    expressions are those of :func:`suspension_analysis.tyre.mf61.evaluate` (turn slip and alpha* off,
    no low-speed reduction), written in the same order so that the forces agree to the last bits; the
    test ``test_tyre_inverse_fast`` checks them against :meth:`TyreModel.fx_fy`. Points with
    Vx <= VXLOW, Fz = 0, E >= 1 or |Sv| >= |D| are left to the scan method (mask False).
    """
    fz = np.maximum(fz, 0.0)
    inf = math.inf
    if mode.limits:
        gamma = np.clip(gamma, k["CAMMIN"], k["CAMMAX"])
        fz = np.minimum(fz, k["FZMAX"])
        p = np.clip(p, k["PRESMIN"], k["PRESMAX"])
        k_lo, k_hi, a_lo, a_hi = k["KPUMIN"], k["KPUMAX"], k["ALPMIN"], k["ALPMAX"]
    else:
        k_lo, k_hi, a_lo, a_hi = -inf, inf, -inf, inf
    g = gamma
    fz0p = k["LFZO"] * k["FNOMIN"]  # (4.E1)
    dfz = (fz - fz0p) / fz0p  # (4.E2a)
    dpi = (p - k["NOMPRES"]) / k["NOMPRES"]  # (4.E2b)
    lmux, lmuy = k["LMUX"], k["LMUY"]
    # pure longitudinal (4.E9-4.E18)
    cx = k["PCX1"] * k["LCX"]
    mux = (
        (k["PDX1"] + k["PDX2"] * dfz)
        * (1.0 + k["PPX3"] * dpi + k["PPX4"] * dpi * dpi)
        * (1.0 - k["PDX3"] * g * g)
        * lmux
    )
    mux = np.where(fz == 0, 0.0, mux)
    dx = mux * fz * 1.0
    kxk = (
        fz
        * (k["PKX1"] + k["PKX2"] * dfz)
        * np.exp(k["PKX3"] * dfz)
        * (1.0 + k["PPX1"] * dpi + k["PPX2"] * dpi * dpi)
        * k["LKX"]
    )
    bx = kxk / (cx * dx + _EPS * _sgn1(dx))
    shx = (k["PHX1"] + k["PHX2"] * dfz) * k["LHX"]
    svx = fz * (k["PVX1"] + k["PVX2"] * dfz) * k["LVX"] * lmux * 1.0
    ex0 = k["PEX1"] + k["PEX2"] * dfz + k["PEX3"] * dfz * dfz
    ex_p = ex0 * (1.0 - k["PEX4"] * 1.0) * k["LEX"]
    ex_n = ex0 * (1.0 - k["PEX4"] * -1.0) * k["LEX"]
    # pure lateral (4.E19-4.E30)
    kya = (
        k["PKY1"]
        * fz0p
        * (1.0 + k["PPY1"] * dpi)
        * (1.0 - k["PKY3"] * np.abs(g))
        * _sin(
            k["PKY4"] * np.arctan((fz / fz0p) / ((k["PKY2"] + k["PKY5"] * g * g) * (1.0 + k["PPY2"] * dpi)))
        )
        * 1.0
        * k["LKY"]
    )  # (4.E25)
    kyg0 = fz * (k["PKY6"] + k["PKY7"] * dfz) * (1.0 + k["PPY5"] * dpi) * k["LKYC"]  # (4.E30)
    cy = k["PCY1"] * k["LCY"]
    svyg = fz * (k["PVY3"] + k["PVY4"] * dfz) * g * k["LKYC"] * lmuy * 1.0  # (4.E28)
    kya_p = kya + _EPS * _sgn1(kya)
    shy = (k["PHY1"] + k["PHY2"] * dfz) * k["LHY"] + (kyg0 * g - svyg) / kya_p  # (4.E27)
    svy = fz * (k["PVY1"] + k["PVY2"] * dfz) * k["LVY"] * lmuy * 1.0 + svyg  # (4.E29)
    muy = (
        (k["PDY1"] + k["PDY2"] * dfz)
        * (1.0 + k["PPY3"] * dpi + k["PPY4"] * dpi * dpi)
        * (1.0 - k["PDY3"] * g * g)
        * lmuy
    )  # (4.E23)
    dy = muy * fz * 1.0
    ey0 = k["PEY1"] + k["PEY2"] * dfz
    ey_p = ey0 * (1.0 + k["PEY5"] * g * g - (k["PEY3"] + k["PEY4"] * g) * 1.0) * k["LEY"]  # (4.E24)
    ey_n = ey0 * (1.0 + k["PEY5"] * g * g - (k["PEY3"] + k["PEY4"] * g) * -1.0) * k["LEY"]
    by = kya / (cy * dy + _EPS * _sgn1(dy))  # (4.E26)
    muy = np.where(fz == 0, 0.0, muy)
    # combined-slip weights (4.E50-4.E67)
    exa = k["REX1"] + k["REX2"] * dfz
    eyk = k["REY1"] + k["REY2"] * dfz
    if mode.limits:
        ex_p, ex_n, ey_p, ey_n = (np.minimum(e, 1.0) for e in (ex_p, ex_n, ey_p, ey_n))
        exa, eyk = np.minimum(exa, 1.0), np.minimum(eyk, 1.0)
    n = fz.shape

    def full(v: Any) -> FloatArray:
        return np.broadcast_to(np.asarray(v, dtype=np.float64), n)

    coef = _Coef(
        dx=full(dx),
        bx=full(bx),
        ex_p=full(ex_p),
        ex_n=full(ex_n),
        shx=full(shx),
        svx=full(svx),
        dy=full(dy),
        by=full(by),
        ey_p=full(ey_p),
        ey_n=full(ey_n),
        shy=full(shy),
        svy=full(svy),
        bxa0=full(k["RBX1"] + k["RBX3"] * g * g),
        exa=full(exa),
        byk0=full(k["RBY1"] + k["RBY4"] * g * g),
        eyk=full(eyk),
        shyk=full(k["RHY1"] + k["RHY2"] * dfz),
        dvyk0=full(muy * fz * (k["RVY1"] + k["RVY2"] * dfz + k["RVY3"] * g)),
    )
    consts = _Consts(
        cx=cx,
        cy=cy,
        cxa=k["RCX1"],
        shxa=k["RHX1"],
        cyk=k["RCY1"],
        rbx2=k["RBX2"],
        lxal=k["LXAL"],
        rby2=k["RBY2"],
        rby3=k["RBY3"],
        lyka=k["LYKA"],
        rvy4=k["RVY4"],
        rvy5=k["RVY5"],
        rvy6=k["RVY6"],
        lvyka=k["LVYKA"],
        k_lo=k_lo,
        k_hi=k_hi,
        a_lo=a_lo,
        a_hi=a_hi,
    )
    with np.errstate(invalid="ignore"):
        ok = (vx > k["VXLOW"]) & (fz > 0) & (cx > 0) & (cy > 0)
        ok &= (np.abs(coef.svx) < np.abs(coef.dx)) & (np.abs(coef.svy) < np.abs(coef.dy))
        ok &= (coef.bx != 0) & (coef.by != 0)
        for e in (coef.ex_p, coef.ex_n, coef.ey_p, coef.ey_n):
            ok &= e < 1.0
        ok &= np.isfinite(coef.data).all(axis=0)
    # Terms that vanish at every point of this block (many files leave the combined-slip shifts,
    # RVY* and curvatures at 0): _fj skips them; the subset passed on is never less zero.
    flags = {name for name in _COEF_FIELDS if not np.any(getattr(coef, name))}
    if np.array_equal(coef.ex_p, coef.ex_n):
        flags.add("ex_same")
    if np.array_equal(coef.ey_p, coef.ey_n):
        flags.add("ey_same")
    coef.flags = frozenset(flags)
    return consts, coef, ok


def _sin(x: Any) -> Any:
    # sin from the half-angle tangent, exactly as mf61 (numpy's tan is SIMD-vectorised, sin is not)
    t = np.tan(0.5 * x)
    return 2.0 * t / (1.0 + t * t)


def _sincos(x: Any) -> tuple[Any, Any]:
    t = np.tan(0.5 * x)
    t2 = t * t
    den = 1.0 + t2
    return 2.0 * t / den, (1.0 - t2) / den


def _cos_atan(y: Any) -> Any:
    return 1.0 / np.sqrt(1.0 + y * y)


def _angle(b: Any, c: float, e: Any, x: Any) -> tuple[Any, Any]:
    """MF angle theta = C atan(u), u = Bx - E (Bx - atan Bx), and d theta / d(Bx)."""
    z = b * x
    u = z - e * (z - np.arctan(z))
    z2 = z * z
    return c * np.arctan(u), c / (1.0 + u * u) * (1.0 - e * z2 / (1.0 + z2))


def _kernel(d: Any, b: Any, c: float, e_p: Any, e_n: Any, sh: Any, sv: Any, s: Any) -> Any:
    """Pure-slip force D sin(theta) + Sv at slip ``s`` (E by the sign of x = s + Sh)."""
    x = s + sh
    return d * _sin(_angle(b, c, np.where(x < 0, e_n, e_p), x)[0]) + sv


def _fx_parts(cs: _Consts, c: _Coef, kappa: FloatArray, alpha: Any) -> dict[str, Any]:
    """Combined Fx (4.E50-4.E57) at (kappa, alpha) with the intermediates its derivatives need."""
    kc = np.clip(kappa, cs.k_lo, cs.k_hi)
    ac = np.clip(alpha, cs.a_lo, cs.a_hi)
    kx = kc + c.shx
    th, dth = _angle(c.bx, cs.cx, np.where(kx < 0, c.ex_n, c.ex_p), kx)
    s, co = _sincos(th)
    fx0 = c.dx * s + c.svx
    cak = _cos_atan(cs.rbx2 * kc)
    bxa = c.bxa0 * cak * cs.lxal
    xa = ac + cs.shxa
    tha, dtha = _angle(bxa, cs.cxa, c.exa, xa)
    sa, ca = _sincos(tha)
    sa0: Any = 0.0
    ca0: Any = 1.0
    dtha0: Any = 0.0
    gxa = ca
    if cs.shxa != 0.0:
        tha0, dtha0 = _angle(bxa, cs.cxa, c.exa, cs.shxa)
        sa0, ca0 = _sincos(tha0)
        gxa = ca / ca0
    fx = gxa * fx0
    return locals()


def _dfx_dk(cs: _Consts, c: _Coef, v: dict[str, Any]) -> Any:
    # Fx = Gxa(k, a) Fx0(k): Gxa through Bxa(k) = (RBX1 + RBX3 g^2) cos(atan(RBX2 k)) LXAL
    dbxa = c.bxa0 * cs.lxal * (-(v["cak"] ** 3) * cs.rbx2 * cs.rbx2 * v["kc"])
    ca0 = v["ca0"]
    dgxa = (
        (-v["sa"] * v["dtha"] * v["xa"] * ca0 + v["ca"] * v["sa0"] * v["dtha0"] * cs.shxa)
        * dbxa
        / (ca0 * ca0)
    )
    return dgxa * v["fx0"] + v["gxa"] * c.dx * v["co"] * v["dth"] * c.bx


def _dfx_da(cs: _Consts, c: _Coef, v: dict[str, Any]) -> Any:
    return -v["sa"] * v["dtha"] * v["bxa"] / v["ca0"] * v["fx0"]


def _fy_parts(cs: _Consts, c: _Coef, kappa: Any, alpha: FloatArray) -> dict[str, Any]:
    """Combined Fy (4.E58-4.E67) at (kappa, alpha) with the intermediates its derivatives need."""
    kc = np.clip(kappa, cs.k_lo, cs.k_hi)
    ac = np.clip(alpha, cs.a_lo, cs.a_hi)
    xy = ac + c.shy
    th, dth = _angle(c.by, cs.cy, np.where(xy < 0, c.ey_n, c.ey_p), xy)
    s, co = _sincos(th)
    fy0 = c.dy * s + c.svy
    w = cs.rby2 * (ac - cs.rby3)
    caw = _cos_atan(w)
    byk = c.byk0 * caw * cs.lyka
    xk = kc + c.shyk
    thk, dthk = _angle(byk, cs.cyk, c.eyk, xk)
    thk0, dthk0 = _angle(byk, cs.cyk, c.eyk, c.shyk)
    sk, ck = _sincos(thk)
    sk0, ck0 = _sincos(thk0)
    gyk = ck / ck0
    cav = _cos_atan(cs.rvy4 * ac)
    rk = cs.rvy5 * np.arctan(cs.rvy6 * kc)
    srk, crk = _sincos(rk)
    dvyk = c.dvyk0 * cav * 1.0
    fy = gyk * fy0 + dvyk * srk * cs.lvyka
    return locals()


def _dfy_da(cs: _Consts, c: _Coef, v: dict[str, Any]) -> Any:
    # Fy = Gyk(k, a) Fy0(a) + SVyk(k, a): Gyk through Byk(a), SVyk through cos(atan(RVY4 a))
    dbyk = c.byk0 * cs.lyka * (-(v["caw"] ** 3) * v["w"] * cs.rby2)
    ck0 = v["ck0"]
    dgyk = (
        (-v["sk"] * v["dthk"] * v["xk"] * ck0 + v["ck"] * v["sk0"] * v["dthk0"] * c.shyk) * dbyk / (ck0 * ck0)
    )
    dsv = c.dvyk0 * (-(v["cav"] ** 3) * cs.rvy4 * cs.rvy4 * v["ac"]) * v["srk"] * cs.lvyka
    return dgyk * v["fy0"] + v["gyk"] * c.dy * v["co"] * v["dth"] * c.by + dsv


def _dfy_dk(cs: _Consts, c: _Coef, v: dict[str, Any]) -> Any:
    rk6 = cs.rvy6 * v["kc"]
    dsv = v["dvyk"] * v["crk"] * cs.rvy5 * cs.rvy6 / (1.0 + rk6 * rk6) * cs.lvyka
    return -v["sk"] * v["dthk"] * v["byk"] / v["ck0"] * v["fy0"] + dsv


def _fx(cs: _Consts, c: _Coef, kappa: FloatArray, alpha: Any, deriv: bool) -> tuple[Any, Any]:
    """Combined Fx (N) at (kappa, alpha) and, if ``deriv``, dFx/dkappa (alpha held)."""
    v = _fx_parts(cs, c, kappa, alpha)
    if not deriv:
        return v["fx"], None
    inside = (kappa > cs.k_lo) & (kappa < cs.k_hi)  # clipped: F is flat outside the range
    return v["fx"], np.where(inside, _dfx_dk(cs, c, v), 0.0)


def _fy(cs: _Consts, c: _Coef, kappa: Any, alpha: FloatArray, deriv: bool) -> tuple[Any, Any]:
    """Combined Fy (N) at (kappa, alpha) and, if ``deriv``, dFy/dalpha (kappa held)."""
    v = _fy_parts(cs, c, kappa, alpha)
    if not deriv:
        return v["fy"], None
    inside = (alpha > cs.a_lo) & (alpha < cs.a_hi)
    return v["fy"], np.where(inside, _dfy_da(cs, c, v), 0.0)


def _forces_jac(
    cs: _Consts, c: _Coef, kappa: FloatArray, alpha: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Fx, Fy and the analytic Jacobian dFx/dkappa, dFx/dalpha, dFy/dkappa, dFy/dalpha."""
    return _fj(cs, c, kappa, alpha, False)


def _sincos_atan(z: Any) -> tuple[Any, Any, Any]:
    """sin, cos of theta = atan(z) and d theta / dz (the MF angle with C = 1, E = 0), without atan:
    cos(atan z) = 1 / sqrt(1 + z^2), sin = z cos, d atan(z) / dz = cos^2."""
    r = 1.0 / np.sqrt(1.0 + z * z)
    return z * r, r, r * r


def _weighted(
    b: Any,
    c_shape: float,
    e: Any,
    x: Any,
    sh: Any,
    sh_zero: bool,
    atan_only: bool,
    f0: Any,
    df0: Any,
    db: Any | None,
) -> tuple[Any, Any, Any]:
    """Pure-slip force ``f0`` times its combined-slip weighting function, and the two Jacobian terms
    (shared by Fx = Gxa Fx0 and Fy = Gyk Fy0 of :func:`_fj`, which differ only in coefficients).

    G = cos(C atan(B x - E (B x - atan(B x)))) / cos(C atan(B sh - E (B sh - atan(B sh)))) with
    ``x`` = other slip + ``sh`` (the denominator is 1 when ``sh_zero``; ``atan_only``: C = 1, E = 0, so
    G = cos(atan(B x)) without a transcendental). ``df0``: d f0 / d own slip; ``db``: dB / d own slip,
    None where B does not depend on it.

    Returns:
        (G f0, d(G f0)/d own slip, d(G f0)/d other slip), the shape of the inputs.
    """
    if atan_only:
        s, co, dth = _sincos_atan(b * x)
    else:
        th, dth = _angle(b, c_shape, e, x)
        s, co = _sincos(th)
    if sh_zero:
        g = co  # G(other slip = 0) = cos(0) = 1
        j_other = -s * dth * b * f0
    else:
        th0, dth0 = _angle(b, c_shape, e, sh)
        s0, co0 = _sincos(th0)
        g = co / co0
        j_other = -s * dth * b / co0 * f0
    j_own = g * df0
    if db is not None:
        if sh_zero:
            j_own = j_own - s * dth * x * db * f0
        else:
            j_own = j_own + (-s * dth * x * co0 + co * s0 * dth0 * sh) * db / (co0 * co0) * f0
    return g * f0, j_own, j_other


def _fj(
    cs: _Consts, c: _Coef, kappa: FloatArray, alpha: FloatArray, inside: bool
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Combined Fx, Fy (4.E50-4.E67) and their analytic Jacobian in one pass (the Newton kernel).

    The same equations as :func:`_fx_parts` / :func:`_fy_parts` with :func:`_dfx_dk`, :func:`_dfx_da`,
    :func:`_dfy_da`, :func:`_dfy_dk`, sharing the intermediates, and skipping terms that are exactly
    0 for the whole block (``c.flags``, zero file coefficients): e.g. RHX1 = 0 makes Gxa(alpha = 0) = 1,
    RVY* = 0 removes SVyk, and RCX1 = 1 with REX* = 0 makes Gxa = cos(atan(Bxa alpha)), which is
    1 / sqrt(1 + (Bxa alpha)^2) without a transcendental. ``inside``: the caller guarantees every slip
    strictly inside the file's range (no clipping, no flat parts), e.g. the Newton box of
    :func:`inverse_combined`.
    """
    fl = c.flags
    if inside:
        kc, ac = kappa, alpha
    else:
        kc = np.minimum(np.maximum(kappa, cs.k_lo), cs.k_hi)
        ac = np.minimum(np.maximum(alpha, cs.a_lo), cs.a_hi)
    # --- Fx = Gxa(kappa, alpha) Fx0(kappa)
    kx = kc if "shx" in fl else kc + c.shx
    th, dz = _angle(c.bx, cs.cx, c.ex_p if "ex_same" in fl else np.where(kx < 0, c.ex_n, c.ex_p), kx)
    s, co = _sincos(th)
    fx0 = c.dx * s if "svx" in fl else c.dx * s + c.svx
    dfx0 = c.dx * co * dz * c.bx  # dFx0/dkappa
    cak: Any = 1.0 if cs.rbx2 == 0.0 else _cos_atan(cs.rbx2 * kc)
    bxa = c.bxa0 * cak * cs.lxal
    # Gxa through Bxa(kappa) = (RBX1 + RBX3 g^2) cos(atan(RBX2 kappa)) LXAL
    dbxa = None if cs.rbx2 == 0.0 or "bxa0" in fl else c.bxa0 * cs.lxal * (-(cak * cak * cak) * cs.rbx2 * cs.rbx2 * kc)
    fx, j11, j12 = _weighted(
        bxa, cs.cxa, c.exa, ac + cs.shxa, cs.shxa, cs.shxa == 0.0, cs.cxa == 1.0 and "exa" in fl, fx0, dfx0, dbxa
    )
    # --- Fy = Gyk(kappa, alpha) Fy0(alpha) + SVyk(kappa, alpha)
    xy = ac if "shy" in fl else ac + c.shy
    th, dz = _angle(c.by, cs.cy, c.ey_p if "ey_same" in fl else np.where(xy < 0, c.ey_n, c.ey_p), xy)
    s, co = _sincos(th)
    fy0 = c.dy * s if "svy" in fl else c.dy * s + c.svy
    dfy0 = c.dy * co * dz * c.by  # dFy0/dalpha
    w = cs.rby2 * (ac - cs.rby3)
    caw: Any = 1.0 if cs.rby2 == 0.0 else _cos_atan(w)
    byk = c.byk0 * caw * cs.lyka
    shyk0 = "shyk" in fl
    # Gyk through Byk(alpha) = (RBY1 + RBY4 g^2) cos(atan(RBY2 (alpha - RBY3))) LYKA
    dbyk = None if cs.rby2 == 0.0 or "byk0" in fl else c.byk0 * cs.lyka * (-(caw * caw * caw) * w * cs.rby2)
    fy, j22, j21 = _weighted(
        byk, cs.cyk, c.eyk, kc if shyk0 else kc + c.shyk, c.shyk, shyk0, cs.cyk == 1.0 and "eyk" in fl, fy0, dfy0, dbyk
    )
    if "dvyk0" not in fl and cs.rvy5 != 0.0 and cs.rvy6 != 0.0 and cs.lvyka != 0.0:
        # SVyk = DVyk sin(RVY5 atan(RVY6 kappa)) LVYKA, DVyk = muy Fz (RVY1 + ...) cos(atan(RVY4 alpha))
        cav = _cos_atan(cs.rvy4 * ac)
        rk6 = cs.rvy6 * kc
        srk, crk = _sincos(cs.rvy5 * np.arctan(rk6))
        dvyk = c.dvyk0 * cav
        fy = fy + dvyk * srk * cs.lvyka
        j22 = j22 + c.dvyk0 * (-(cav * cav * cav) * cs.rvy4 * cs.rvy4 * ac) * srk * cs.lvyka
        j21 = j21 + dvyk * crk * cs.rvy5 * cs.rvy6 / (1.0 + rk6 * rk6) * cs.lvyka
    if not inside:  # clipped: F is flat outside the range
        mk = (kappa > cs.k_lo) & (kappa < cs.k_hi)
        ma = (alpha > cs.a_lo) & (alpha < cs.a_hi)
        j11, j21 = np.where(mk, j11, 0.0), np.where(mk, j21, 0.0)
        j12, j22 = np.where(ma, j12, 0.0), np.where(ma, j22, 0.0)
    return fx, fy, j11, j12, j21, j22


def _zinv(u: FloatArray, e: FloatArray) -> FloatArray:
    """z with z - e (z - atan z) = u, for e < 1 (the MF curvature map is then strictly increasing).

    Newton from z = u: on z > 0 the map is convex for e < 0 (u lies right of the root) and concave
    for 0 < e < 1 (u lies left of it), odd in z, so the iteration is monotone and quadratic.
    """
    z = u.copy()
    for _ in range(_ZINV_ITERS):
        z2 = z * z
        step = (z - e * (z - np.arctan(z)) - u) / (1.0 - e * z2 / (1.0 + z2))
        z -= step
        if not np.any(np.abs(step) > 1e-11 * np.abs(z)):
            break
    return z


@dataclass(frozen=True)
class _Kern:
    """One pure-slip curve F(s) = D sin(C atan(u(B (s + Sh)))) + Sv of N points."""

    d: FloatArray
    b: FloatArray
    c: float
    e_p: FloatArray
    e_n: FloatArray
    sh: FloatArray
    sv: FloatArray

    def take(self, i: IntArray) -> _Kern:
        return _Kern(self.d[i], self.b[i], self.c, self.e_p[i], self.e_n[i], self.sh[i], self.sv[i])

    def force(self, s: Any) -> Any:
        return _kernel(self.d, self.b, self.c, self.e_p, self.e_n, self.sh, self.sv, s)

    def peak(self, q: FloatArray, lo: float, hi: float) -> tuple[FloatArray, FloatArray]:
        """Slip and force of the maximum (q = 1) or minimum (q = -1) of F, within [lo, hi].

        Interior extremum at C atan(u) = q sign(D) pi/2 (exists for C > 1): F = Sv + q |D|;
        otherwise (or beyond the range) the range limit on that side, where F is the extremum.
        """
        qd = q * np.where(self.d > 0, 1.0, -1.0)
        dirn = qd * np.where(self.b > 0, 1.0, -1.0)  # slip direction towards the peak
        bound = np.where(dirn > 0, hi, lo)
        if self.c > 1.0:
            u_pk = qd * math.tan(0.5 * math.pi / self.c)
            z_pk = _zinv(u_pk, np.where(dirn > 0, self.e_p, self.e_n))
            s_pk = z_pk / self.b - self.sh
            f_pk = self.sv + q * np.abs(self.d)
            beyond = dirn * (s_pk - bound) >= 0
        else:
            s_pk, f_pk = bound.copy(), np.empty_like(bound)
            beyond = np.ones(bound.shape, bool)
        i = np.flatnonzero(beyond)
        if i.size:
            s_pk[i] = bound[i]
            f_pk[i] = self.take(i).force(bound[i])
        return s_pk, f_pk

    def root(self, target: FloatArray) -> FloatArray:
        """Slip of F = target on the branch between the two extrema (target within their forces)."""
        th = np.arcsin(np.clip((target - self.sv) / self.d, -1.0, 1.0))
        u = np.tan(th / self.c)
        z = _zinv(u, np.where(u * self.b < 0, self.e_n, self.e_p))
        return z / self.b - self.sh


def _kern(cs: _Consts, c: _Coef, which: str) -> _Kern:
    if which == "y":
        return _Kern(c.dy, c.by, cs.cy, c.ey_p, c.ey_n, c.shy, c.svy)
    return _Kern(c.dx, c.bx, cs.cx, c.ex_p, c.ex_n, c.shx, c.svx)


def _fast_1d(
    cs: _Consts, c: _Coef, which: str, other: FloatArray, target: FloatArray, lo: float, hi: float
) -> tuple[FloatArray, BoolArray, FloatArray, FloatArray]:
    """Fast 1-D inverse of one block: (slip, saturated, peak force, peak slip) for ``which`` = "x"
    (slip ratio, ``other`` = alpha) or "y" (slip angle, ``other`` = kappa)."""
    kern = _kern(cs, c, which)
    n = target.size
    slip = np.empty(n)
    sat = np.empty(n, bool)
    f_pk = np.empty(n)
    s_pk = np.empty(n)
    lim = (cs.a_lo, cs.a_hi) if which == "x" else (cs.k_lo, cs.k_hi)
    pure = np.clip(other, *lim) == 0  # Gyk = 1 and SVyk = 0 (resp. Gxa = 1) exactly: closed form
    ip = np.flatnonzero(pure)
    if ip.size:
        kp, tp = (kern, target) if ip.size == n else (kern.take(ip), target[ip])
        q = np.where(tp >= 0, 1.0, -1.0)  # F = 0 at the zero-force slip: the target's side
        sp, fp = kp.peak(q, lo, hi)
        st = q * (tp - fp) > 0
        slip[ip] = np.where(st, sp, kp.root(tp))
        sat[ip], f_pk[ip], s_pk[ip] = st, fp, sp
    ig = np.flatnonzero(~pure)
    if ig.size:
        r = _general_1d(cs, c.take(ig), kern.take(ig), which, other[ig], target[ig], lo, hi)
        slip[ig], sat[ig], f_pk[ig], s_pk[ig] = r
    return slip, sat, f_pk, s_pk


def _general_1d(
    cs: _Consts,
    c: _Coef,
    kern: _Kern,
    which: str,
    other: FloatArray,
    target: FloatArray,
    lo: float,
    hi: float,
) -> tuple[FloatArray, BoolArray, FloatArray, FloatArray]:
    """1-D inverse under combined slip (Gyk, SVyk resp. Gxa vary with the slip): safeguarded Newton."""

    def f(cc: _Coef, o: FloatArray, s: FloatArray, deriv: bool) -> tuple[Any, Any]:
        return _fy(cs, cc, o, s, deriv) if which == "y" else _fx(cs, cc, s, o, deriv)

    # zero-force slip from the linearisation at 0 (as the scan method): a point of the stable branch
    fa, ga = f(c, other, np.zeros(target.size), True)
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.clip(np.nan_to_num(np.where(ga != 0, -fa / ga, 0.0)), 0.5 * lo, 0.5 * hi)
    f0, g0 = f(c, other, s0, True)
    q = np.where(target >= f0, 1.0, -1.0)  # maximise q F
    dirn = q * np.where(g0 >= 0, 1.0, -1.0)  # slip direction in which q F grows
    bound = np.where(dirn > 0, hi, lo)
    # peak: phi(t) = q F(s0 + dirn t) on [0, t_b]; start at the pure curve's peak
    t_b = dirn * (bound - s0)
    guess = kern.peak(q, lo, hi)[0]
    t = np.clip(dirn * (guess - s0), 0.0, t_b)
    t_lo, t_hi = np.zeros_like(t), t_b.copy()
    # the pure peak beyond the range: the limit is the peak if F still grows there
    active = np.ones(t.size, bool)
    ib = np.flatnonzero(t >= t_b)
    if ib.size:
        # slope just inside the limit (F is flat beyond it): still rising means the limit is the peak
        gb = f(c.take(ib), other[ib], bound[ib] - dirn[ib] * _FD_STEP, True)[1]
        rising = q[ib] * dirn[ib] * gb > 0
        active[ib[rising]] = False
        t[ib[~rising]] = 0.5 * t_b[ib[~rising]]
    for _ in range(_NEWTON_ITERS):
        act = np.flatnonzero(active)
        if not act.size:
            break
        ca, oa, qd = c.take(act), other[act], q[act] * dirn[act]
        ta = t[act]
        s = s0[act] + dirn[act] * ta
        g = f(ca, oa, s, True)[1]
        gm = f(ca, oa, s - dirn[act] * _FD_STEP, True)[1]
        d1 = qd * g  # phi'(t)
        d2 = qd * (g - gm) / _FD_STEP  # phi''(t)
        up = d1 > 0
        tl = np.where(up, ta, t_lo[act])
        th = np.where(up, t_hi[act], ta)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = ta - d1 / d2
        ok = (d2 < 0) & (tn > tl) & (tn < th)
        tn = np.where(ok, tn, 0.5 * (tl + th))
        t[act], t_lo[act], t_hi[act] = tn, tl, th
        conv = (np.abs(tn - ta) < 1e-12) | (th - tl < 1e-12) | (d1 == 0)
        active[act] = ~conv
    s_pk = s0 + dirn * t
    f_pk = f(c, other, s_pk, False)[0]
    sat = q * (target - f_pk) > 0
    slip = s_pk.copy()
    iu = np.flatnonzero(~sat)
    if iu.size:
        # root of psi(t) = q (F(s0 + dirn t) - target) on [0, t_pk], psi increasing
        cu, ou, tu, qd = c.take(iu), other[iu], target[iu], q[iu] * dirn[iu]
        t_pk = t[iu]
        ku = kern.take(iu)
        y_pk = ku.sv + q[iu] * np.abs(ku.d)
        with np.errstate(divide="ignore", invalid="ignore"):
            scaled = np.nan_to_num(tu * (y_pk / f_pk[iu]))
        r = np.clip(dirn[iu] * (ku.root(scaled) - s0[iu]), 0.0, t_pk)
        rl, rh = np.zeros(iu.size), t_pk.copy()
        act_u = np.ones(iu.size, bool)
        for _ in range(_NEWTON_ITERS):
            a = np.flatnonzero(act_u)
            if not a.size:
                break
            ra = r[a]
            fv, gv = f(cu.take(a), ou[a], s0[iu[a]] + dirn[iu[a]] * ra, True)
            psi = q[iu[a]] * (fv - tu[a])
            dpsi = qd[a] * gv
            pos = psi > 0
            lo_a = np.where(pos, rl[a], ra)
            hi_a = np.where(pos, ra, rh[a])
            with np.errstate(divide="ignore", invalid="ignore"):
                rn = ra - psi / dpsi
            good = (dpsi > 0) & (rn >= lo_a) & (rn <= hi_a)
            rn = np.where(good, rn, 0.5 * (lo_a + hi_a))
            r[a], rl[a], rh[a] = rn, lo_a, hi_a
            act_u[a] = ~((np.abs(rn - ra) < 1e-13) | (psi == 0) | (hi_a - lo_a < 1e-13))
        slip[iu] = s0[iu] + dirn[iu] * r
    return slip, sat, f_pk, s_pk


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
    lo, hi = _range(model, "alpha" if which == "y" else "kappa")
    n = t.size
    slip, sat, f_pk, s_pk = np.empty(n), np.empty(n, bool), np.empty(n), np.empty(n)
    rest: list[IntArray] = [np.arange(n)]
    if method == "newton" and _fast_mode(m):
        k = dict(model.params.values)
        pr = _resolved_p(model, p)
        rest = []
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for start in range(0, n, _BLOCK):
                sl = slice(start, min(start + _BLOCK, n))
                cs, c, ok = _prepare(k, fz[sl], g[sl], v[sl], pr[sl], m)
                i = np.flatnonzero(ok)
                if i.size == ok.size:
                    r = _fast_1d(cs, c, which, other[sl], t[sl], lo, hi)
                else:
                    r = _fast_1d(cs, c.take(i), which, other[sl][i], t[sl][i], lo, hi)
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

        r_old = _solve_1d_scan(force, t[idx], lo, hi)
        slip[idx], sat[idx], f_pk[idx], s_pk[idx] = (
            r_old.slip,
            r_old.saturated,
            r_old.peak_force_n,
            r_old.peak_slip,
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
    "scan" (the original scan + golden-section + Illinois solver, ~50x slower, same results)."""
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


def _newton_2d(
    cs: _Consts,
    c: _Coef,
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
        fx, fy, j11, j12, j21, j22 = _fj(cs, cw, kw, aw, inside)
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
        dk = np.minimum(np.maximum(-(j22 * ex - j12 * ey) / det, -0.05), 0.05)
        da = np.minimum(np.maximum(-(-j21 * ex + j11 * ey) / det, -0.05), 0.05)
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


def _bisect_envelope(
    cs: _Consts,
    c: _Coef,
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
        kn, an, rn, _, _ = _newton_2d(cs, c, best_k, best_a, sc * tx, sc * ty, k_lim, a_lim, 6, inside)
        ok = rn <= max(tol_n, 1e-3)
        s_lo = np.where(ok, sc, s_lo)
        s_hi = np.where(ok, s_hi, sc)
        best_k = np.where(ok, kn, best_k)
        best_a = np.where(ok, an, best_a)
    fxv, fyv, j11, _, _, j22 = _fj(cs, c, best_k, best_a, inside)
    return best_k, best_a, np.hypot(fxv - tx, fyv - ty), j11, j22


_ENV_ITERS = 10  # bound of the envelope Newton iteration (it converges in 3-6 steps on the envelope)
_ENV_FD = 1e-6  # slip step of the forward differences of det J in the envelope Newton iteration
_ENV_TOL = 1e-10  # the envelope iteration stops after a step below this (both slips)


def _envelope_newton(
    cs: _Consts,
    c: _Coef,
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
    by Newton with dg1 = n^T J analytic and dg2 by forward differences of det J (step ``_ENV_FD``:
    the MF Hessian is not written out); steps limited to 0.05 as the 2-D Newton, started at (k0, a0).
    A point stops after a step below ``_ENV_TOL``; it is then evaluated once more (exact F and J).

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
    h = _ENV_FD
    for it in range(_ENV_ITERS + 1):
        fx, fy, j11, j12, j21, j22 = _fj(cs, cw, kw, aw, False)
        if small.any() or it == _ENV_ITERS:
            si = np.flatnonzero(small)
            r = rows[si]
            k_out[r], a_out[r], d11[r], d22[r] = kw[si], aw[si], j11[si], j22[si]
            # on the ray, on the target's side, not beyond it (the target is outside the envelope)
            sc = (fx[si] * tx[r] + fy[si] * ty[r]) / (nt[r] * nt[r])
            res[r] = np.hypot(fx[si] - tx[r], fy[si] - ty[r])
            ok[r] = (np.abs(kw[si]) <= k_lim[r]) & (np.abs(aw[si]) <= a_lim[r]) & (sc > 0) & (sc < 1)
            if it == _ENV_ITERS or si.size == rows.size:
                break
            keep = np.flatnonzero(~small)
            rows, cw = rows[keep], cw.take(keep)
            kw, aw, nxw, nyw = kw[keep], aw[keep], nxw[keep], nyw[keep]
            fx, fy, j11, j12, j21, j22 = fx[keep], fy[keep], j11[keep], j12[keep], j21[keep], j22[keep]
        det = j11 * j22 - j12 * j21
        _, _, p11, p12, p21, p22 = _fj(cs, cw, kw + h, aw, False)
        _, _, q11, q12, q21, q22 = _fj(cs, cw, kw, aw + h, False)
        b11 = nxw * j11 + nyw * j21  # d(n.F)/dkappa
        b12 = nxw * j12 + nyw * j22  # d(n.F)/dalpha
        b21 = (p11 * p22 - p12 * p21 - det) / h  # d det/dkappa
        b22 = (q11 * q22 - q12 * q21 - det) / h  # d det/dalpha
        g1 = nxw * fx + nyw * fy
        dd = b11 * b22 - b12 * b21
        dd = np.where(np.abs(dd) > 1e-300, dd, 1e-300)
        dk = np.minimum(np.maximum(-(b22 * g1 - b12 * det) / dd, -0.05), 0.05)
        da = np.minimum(np.maximum(-(-b21 * g1 + b11 * det) / dd, -0.05), 0.05)
        small = (np.abs(dk) < _ENV_TOL) & (np.abs(da) < _ENV_TOL)
        kw, aw = kw + dk, aw + da
    ok &= np.isfinite(k_out) & np.isfinite(a_out)
    return k_out, a_out, res, d11, d22, ok


def _slopes_at_zero(cs: _Consts, c: _Coef) -> tuple[FloatArray, FloatArray]:
    """dFx/dkappa and dFy/dalpha at kappa = alpha = 0 (N/-, N/rad): there Gxa = Gyk = 1 with zero
    slip derivatives and SVyk = 0, so they are the pure-slip slopes D cos(theta) d theta/dx B."""
    out = []
    for kern in (_kern(cs, c, "x"), _kern(cs, c, "y")):
        x = 0.0 + kern.sh
        th, dz = _angle(kern.b, kern.c, np.where(x < 0, kern.e_n, kern.e_p), x)
        out.append(kern.d * _sincos(th)[1] * dz * kern.b)
    return out[0], out[1]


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
    with ``method="newton"`` the fold of F on the ray (:func:`_envelope_newton`, to ~1e-10 in the slips;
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
    k = dict(model.params.values)
    pr = _resolved_p(model, p2)
    k_rng, a_rng = _range(model, "kappa"), _range(model, "alpha")
    rest: list[IntArray] = []
    # targets outside the envelope, gathered over the blocks so that their (long) bisection runs on
    # large arrays: per block there are too few of them and numpy's per-call cost would dominate
    out_i: list[IntArray] = []
    out_c: list[_Coef] = []
    out_ka: list[tuple[FloatArray, ...]] = []
    out_inside = True
    cs: _Consts | None = None
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for start in range(0, n, _BLOCK):
            sl = slice(start, min(start + _BLOCK, n))
            pb = pr[sl]
            if pb.size and pb.min() == pb.max():
                pb = pb[:1]  # one pressure (a tyre's): its terms are computed once, as scalars
            cs, c, ok = _prepare(k, fz_[sl], g_[sl], v_[sl], pb, m)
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
            sx, _, fpx, spx = _fast_1d(cs, c, "x", zeros, gx, *k_rng)
            sy, _, fpy, spy = _fast_1d(cs, c, "y", zeros, gy, *a_rng)
            k_lim, a_lim = 1.5 * np.abs(spx), 1.5 * np.abs(spy)
            util[gi] = np.hypot(gx / fpx, gy / fpy)
            dfx_dk0[gi], dfy_da0[gi] = _slopes_at_zero(cs, c)
            # the Newton box strictly inside the file's slip range: no clipping needed in _fj
            inside = bool(
                np.all(k_lim < min(cs.k_hi, -cs.k_lo)) and np.all(a_lim < min(cs.a_hi, -cs.a_lo))
            )
            kb, ab, rb, jk, ja = _newton_2d(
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
        if out_i and cs is not None:
            gb = np.concatenate(out_i)
            cb = _Coef(
                frozenset.intersection(*(x.flags for x in out_c)), np.concatenate([x.data for x in out_c], axis=1)
            )
            kb, ab, klb, alb, ke, ae = (np.concatenate([x[j] for x in out_ka]) for j in range(6))
            for s0 in range(0, gb.size, _BLOCK):
                sl = slice(s0, s0 + _BLOCK)
                gs = gb[sl]
                cbs = cb.take(np.arange(sl.start, min(sl.stop, gb.size)))
                *r5, env_ok = _envelope_newton(cs, cbs, tx[gs], ty[gs], ke[sl], ae[sl], klb[sl], alb[sl])
                kappa[gs], alpha[gs], residual[gs], dfx_dk[gs], dfy_da[gs] = r5
                fb = np.flatnonzero(~env_ok & np.isnan(r5[0]))
                if fb.size:  # no convergence from the ellipse start: again from the 2-D Newton's end
                    gf = gs[fb]
                    *r6, ok6 = _envelope_newton(
                        cs, cbs.take(fb), tx[gf], ty[gf], kb[sl][fb], ab[sl][fb], klb[sl][fb], alb[sl][fb]
                    )
                    kappa[gf], alpha[gf], residual[gf], dfx_dk[gf], dfy_da[gf] = r6
                    env_ok[fb] = ok6
                fb = np.flatnonzero(~env_ok)
                if fb.size:  # no fold in the box (or no convergence): the ray bisection
                    gf = gs[fb]
                    kappa[gf], alpha[gf], residual[gf], dfx_dk[gf], dfy_da[gf] = _bisect_envelope(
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
    """The original combined inverse (finite-difference Jacobian, scan pure-slip start), flat arrays."""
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
