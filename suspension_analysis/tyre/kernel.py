"""Combined-slip Fx, Fy of MF 6.1 with their analytic Jacobian, on blocks of prepared operating points.

The Newton kernel of the inverse (:mod:`suspension_analysis.tyre.pure_slip`,
:mod:`suspension_analysis.tyre.combined`): :func:`prepare_block` packs the slip-independent terms of N
operating points (:meth:`~suspension_analysis.tyre.coefficients.MF61Coefficients.point`, the forward model's
own) into a :class:`CoefficientBlock`; :func:`forces_jacobian` evaluates (4.E50)-(4.E67) and dF/d(kappa, alpha)
on it in one pass, :func:`force_jacobian` one force. They cover the fast path of the
inverse: no turn slip, no alpha*, Vx > VXLOW (no low-speed reduction); ``test_tyre_inverse_fast`` pins the forces
to :meth:`~suspension_analysis.tyre.model.TyreModel.fx_fy` and the Jacobian to its central differences.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.tyre.coefficients import KERNEL_FIELDS, MF61Coefficients
from suspension_analysis.tyre.fastmath import cos_atan, mf_angle, sincos

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]


class CoefficientBlock:
    """Slip-independent MF 6.1 coefficients of N points (arrays of shape (N,)); see :func:`prepare_block`.

    Longitudinal kernel ``dx, bx, ex_p/ex_n (E for kx >= 0 / < 0), shx, svx``; lateral kernel
    ``dy, by, ey_p/ey_n, shy, svy``; combined weights: ``bxa0`` = RBX1 + RBX3 gamma^2, ``exa``;
    ``byk0`` = RBY1 + RBY4 gamma^2, ``eyk``, ``shyk``; ``dvyk0`` = muy Fz (RVY1 + RVY2 dfz + RVY3 gamma).
    """

    __slots__ = (*KERNEL_FIELDS, "flags", "data")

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
    E(x >= 0) equals E(x < 0) everywhere: :func:`forces_jacobian` then skips those terms (exact, not approximate)."""

    data: FloatArray
    """(18, N): the fields are its rows (views), so that a subset is one gather, not eighteen."""

    def __init__(self, flags: frozenset[str], data: FloatArray) -> None:
        self.data = data
        for i, name in enumerate(KERNEL_FIELDS):
            setattr(self, name, data[i])
        self.flags = flags

    def take(self, idx: IntArray) -> CoefficientBlock:
        # a subset keeps every flag (zeros stay zeros)
        return CoefficientBlock(self.flags, self.data[:, idx])


def prepare_block(
    cs: MF61Coefficients, fz: FloatArray, gamma: FloatArray, vx: FloatArray, p: FloatArray
) -> tuple[CoefficientBlock, BoolArray]:
    """The coefficient block of N operating points and the mask of the points the kernels cover.

    ``fz`` N, ``gamma`` rad, ``vx`` m/s, shape (N,); ``p`` Pa (0 already replaced by INFLPRES), shape (N,) or
    (1,). ``cs`` decides the limit checks. The terms are :meth:`MF61Coefficients.point`'s (turn slip and alpha*
    off, no low-speed reduction); points outside :meth:`MF61Coefficients.fast_path` are masked False.
    """
    fz, gamma, p = cs.clip_inputs(fz, gamma, p)
    co = cs.point(fz, gamma, p)
    n = fz.shape[0]
    data = np.empty((len(KERNEL_FIELDS), n))
    for i, v in enumerate(co[: len(KERNEL_FIELDS)]):
        data[i] = v
    coef = CoefficientBlock(frozenset(), data)
    with np.errstate(invalid="ignore"):
        ok = np.asarray(cs.fast_path(co[: len(KERNEL_FIELDS)], vx, fz), bool)
    # Terms that vanish at every point of this block (many files leave the combined-slip shifts,
    # RVY* and curvatures at 0): the kernels skip them; a subset taken later is never less zero.
    flags = {name for name in KERNEL_FIELDS if not np.any(getattr(coef, name))}
    if np.array_equal(coef.ex_p, coef.ex_n):
        flags.add("ex_same")
    if np.array_equal(coef.ey_p, coef.ey_n):
        flags.add("ey_same")
    return CoefficientBlock(frozenset(flags), data), ok


def sincos_atan(z: Any) -> tuple[Any, Any, Any]:
    """sin, cos of theta = atan(z) and d theta / dz (the MF angle with C = 1, E = 0), without atan:
    cos(atan z) = 1 / sqrt(1 + z^2), sin = z cos, d atan(z) / dz = cos^2."""
    r = 1.0 / np.sqrt(1.0 + z * z)
    return z * r, r, r * r


def weighted(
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
    (shared by Fx = Gxa Fx0 and Fy = Gyk Fy0 of :func:`forces_jacobian`, which differ only in coefficients).

    G = cos(C atan(B x - E (B x - atan(B x)))) / cos(C atan(B sh - E (B sh - atan(B sh)))) with
    ``x`` = other slip + ``sh`` (the denominator is 1 when ``sh_zero``; ``atan_only``: C = 1, E = 0, so
    G = cos(atan(B x)) without a transcendental). ``df0``: d f0 / d own slip; ``db``: dB / d own slip,
    None where B does not depend on it.

    Returns:
        (G f0, d(G f0)/d own slip, d(G f0)/d other slip), the shape of the inputs.
    """
    if atan_only:
        s, co, dth = sincos_atan(b * x)
    else:
        th, dth = mf_angle(b, c_shape, e, x)
        s, co = sincos(th)
    if sh_zero:
        g = co  # G(other slip = 0) = cos(0) = 1
        j_other = -s * dth * b * f0
    else:
        th0, dth0 = mf_angle(b, c_shape, e, sh)
        s0, co0 = sincos(th0)
        g = co / co0
        j_other = -s * dth * b / co0 * f0
    j_own = g * df0
    if db is not None:
        if sh_zero:
            j_own = j_own - s * dth * x * db * f0
        else:
            j_own = j_own + (-s * dth * x * co0 + co * s0 * dth0 * sh) * db / (co0 * co0) * f0
    return g * f0, j_own, j_other


def _clip(cs: MF61Coefficients, kappa: Any, alpha: Any, inside: bool) -> tuple[Any, Any]:
    if inside:
        return kappa, alpha
    return np.minimum(np.maximum(kappa, cs.k_lo), cs.k_hi), np.minimum(np.maximum(alpha, cs.a_lo), cs.a_hi)


def _pure(
    d: Any, b: Any, c: float, e_p: Any, e_n: Any, sh: Any, sv: Any, s: Any, fl: frozenset[str], names: tuple[str, ...]
) -> tuple[Any, Any]:
    """Pure-slip force D sin(theta) + Sv at slip ``s`` (x = s + Sh, E by the sign of x) and dF/ds; ``names``:
    the flags meaning Sh = 0, Sv = 0 and E(x >= 0) = E(x < 0) for this curve."""
    sh_zero, sv_zero, e_same = (name in fl for name in names)
    x = s if sh_zero else s + sh
    th, dz = mf_angle(b, c, e_p if e_same else np.where(x < 0, e_n, e_p), x)
    sn, co = sincos(th)
    return (d * sn if sv_zero else d * sn + sv), d * co * dz * b


def _fx(cs: MF61Coefficients, c: CoefficientBlock, kc: Any, ac: Any) -> tuple[Any, Any, Any]:
    """Fx = Gxa(kappa, alpha) Fx0(kappa) and dFx/dkappa, dFx/dalpha at clipped slips."""
    fl = c.flags
    fx0, dfx0 = _pure(c.dx, c.bx, cs.cx, c.ex_p, c.ex_n, c.shx, c.svx, kc, fl, ("shx", "svx", "ex_same"))
    cak: Any = 1.0 if cs.rbx2 == 0.0 else cos_atan(cs.rbx2 * kc)
    bxa = c.bxa0 * cak * cs.lxal
    # Gxa through Bxa(kappa) = (RBX1 + RBX3 g^2) cos(atan(RBX2 kappa)) LXAL
    dbxa = None if cs.rbx2 == 0.0 or "bxa0" in fl else c.bxa0 * cs.lxal * (-(cak * cak * cak) * cs.rbx2 * cs.rbx2 * kc)
    return weighted(
        bxa, cs.cxa, c.exa, ac + cs.shxa, cs.shxa, cs.shxa == 0.0, cs.cxa == 1.0 and "exa" in fl, fx0, dfx0, dbxa
    )


def _fy(cs: MF61Coefficients, c: CoefficientBlock, kc: Any, ac: Any) -> tuple[Any, Any, Any]:
    """Fy = Gyk(kappa, alpha) Fy0(alpha) + SVyk(kappa, alpha) and dFy/dkappa, dFy/dalpha at clipped slips."""
    fl = c.flags
    fy0, dfy0 = _pure(c.dy, c.by, cs.cy, c.ey_p, c.ey_n, c.shy, c.svy, ac, fl, ("shy", "svy", "ey_same"))
    w = cs.rby2 * (ac - cs.rby3)
    caw: Any = 1.0 if cs.rby2 == 0.0 else cos_atan(w)
    byk = c.byk0 * caw * cs.lyka
    shyk0 = "shyk" in fl
    # Gyk through Byk(alpha) = (RBY1 + RBY4 g^2) cos(atan(RBY2 (alpha - RBY3))) LYKA
    dbyk = None if cs.rby2 == 0.0 or "byk0" in fl else c.byk0 * cs.lyka * (-(caw * caw * caw) * w * cs.rby2)
    fy, j22, j21 = weighted(
        byk, cs.cyk, c.eyk, kc if shyk0 else kc + c.shyk, c.shyk, shyk0, cs.cyk == 1.0 and "eyk" in fl, fy0, dfy0, dbyk
    )
    if "dvyk0" not in fl and cs.rvy5 != 0.0 and cs.rvy6 != 0.0 and cs.lvyka != 0.0:
        # SVyk = DVyk sin(RVY5 atan(RVY6 kappa)) LVYKA, DVyk = muy Fz (RVY1 + ...) cos(atan(RVY4 alpha))
        cav = cos_atan(cs.rvy4 * ac)
        rk6 = cs.rvy6 * kc
        srk, crk = sincos(cs.rvy5 * np.arctan(rk6))
        dvyk = c.dvyk0 * cav
        fy = fy + dvyk * srk * cs.lvyka
        j22 = j22 + c.dvyk0 * (-(cav * cav * cav) * cs.rvy4 * cs.rvy4 * ac) * srk * cs.lvyka
        j21 = j21 + dvyk * crk * cs.rvy5 * cs.rvy6 / (1.0 + rk6 * rk6) * cs.lvyka
    return fy, j21, j22


def _flat_outside(cs: MF61Coefficients, kappa: Any, alpha: Any, dk: Any, da: Any) -> tuple[Any, Any]:
    """Derivatives along kappa (``dk``) and alpha (``da``) set to 0 at and beyond the clip limits (F is
    flat there)."""
    return (
        np.where((kappa > cs.k_lo) & (kappa < cs.k_hi), dk, 0.0),
        np.where((alpha > cs.a_lo) & (alpha < cs.a_hi), da, 0.0),
    )


def force_jacobian(
    cs: MF61Coefficients, c: CoefficientBlock, kappa: Any, alpha: Any, which: str, inside: bool = False
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Combined Fx (``which`` "x") or Fy ("y"), N, and its derivatives along kappa and alpha at
    (kappa, alpha); the equations of :func:`forces_jacobian` for one force."""
    kc, ac = _clip(cs, kappa, alpha, inside)
    f, dk, da = (_fx if which == "x" else _fy)(cs, c, kc, ac)
    if not inside:
        dk, da = _flat_outside(cs, kappa, alpha, dk, da)
    return f, dk, da


def forces_jacobian(
    cs: MF61Coefficients, c: CoefficientBlock, kappa: FloatArray, alpha: FloatArray, inside: bool = False
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Combined Fx, Fy (4.E50-4.E67) and their analytic Jacobian dFx/dkappa, dFx/dalpha, dFy/dkappa,
    dFy/dalpha in one pass (the Newton kernel), N, N/rad.

    Slips are clipped to the file's ranges as the limit checks do (F is flat outside: derivative 0 at and
    beyond a limit). Terms that are exactly 0 for the whole block are skipped (``c.flags``, zero file
    coefficients): e.g. RHX1 = 0 makes Gxa(alpha = 0) = 1, RVY* = 0 removes SVyk, and RCX1 = 1 with REX* = 0
    makes Gxa = cos(atan(Bxa alpha)), which is 1 / sqrt(1 + (Bxa alpha)^2) without a transcendental.
    ``inside``: the caller guarantees every slip strictly inside the file's range (no clipping, no flat
    parts), e.g. the Newton box of :func:`suspension_analysis.tyre.inverse.inverse_combined`.
    """
    kc, ac = _clip(cs, kappa, alpha, inside)
    fx, j11, j12 = _fx(cs, c, kc, ac)
    fy, j21, j22 = _fy(cs, c, kc, ac)
    if not inside:  # clipped: F is flat outside the range
        mk = (kappa > cs.k_lo) & (kappa < cs.k_hi)
        ma = (alpha > cs.a_lo) & (alpha < cs.a_hi)
        j11, j21 = np.where(mk, j11, 0.0), np.where(mk, j21, 0.0)
        j12, j22 = np.where(ma, j12, 0.0), np.where(ma, j22, 0.0)
    return fx, fy, j11, j12, j21, j22
