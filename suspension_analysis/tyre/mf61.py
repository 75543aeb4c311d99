"""Magic Formula 6.1 / 6.2 / 5.2 steady-state tyre model, numerically matching MFeval 4.3.1 (``Solver.m``).

Everything is vectorised over arrays that broadcast against each other (a scalar load with an array of
slips costs only the slip-dependent work). Axes and signs are ISO-W / TYDEX-W as in MF-Tyre and MFeval:
origin at the contact point, x forward along the wheel plane, z up, y left; ``Fz > 0`` is the wheel
load; ``kappa = Re*omega/Vx - 1``; ``alpha`` is positive when the wheel points left of its velocity.
Units: N, N·m, m, rad, m/s, Pa, 1/m for turn slip ``phit``.

Equation numbers ``(4.Exx)`` are Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. (2012), ch. 4; ``(Axx)``
is Besselink, Schmeitz & Pacejka (2010), *An improved Magic Formula/Swift tyre model that can handle
inflation pressure changes*. Where MFeval deliberately departs from the book to match TNO MF-Tyre, this
code follows MFeval (and says so): Dt and Bt from (A60)/(A58) with signed camber, alpha_eq from
(A54)/(A55), My from (A48), Mx from the TNO equation manual, ``t`` multiplied by LFZO, LMUY*/LMUX'
with Amu = 1, the limit checks and low-speed reductions of ``Solver.parseInputs``.

Three deliberate departures from MFeval (documented, outside the reference's own test grid):
- the effective rolling radius iteration converges each point on its own (MFeval stops the whole batch
  when any one row converges, which makes results depend on the batch); this equals MFeval row by row;
- in turn-slip mode at ``phit = 0`` MFeval's ``zeta7 = acos(Mzp90/|Drp|)`` is 0/0 = NaN; here the
  ratio's limit for ``phit -> 0`` is used, so Mz is finite and continuous (where QDZ9..QDZ11 are all 0,
  MFeval's Drp is 0 at every phit and Mz, Mzr are NaN in both);
- with ``Q_FZ2 = 0`` (e.g. MFeval's PacejkaBook_Defaults and FSAE_Defaults examples) the deflection law
  Fz = (Q_FZ1 rho/R0 + Q_FZ2 (rho/R0)^2) corr Fz0 is linear and solved as such, rho = R0 Fz / (Q_FZ1 corr Fz0)
  (the Q_FZ2 -> 0 limit of the quadratic root); MFeval's quadratic formula divides 0/0 there and reports
  rho = 0, Rl = R_omega, Cz = Inf. Only those three outputs differ.

MF 6.2 files (FITTYP = 62) are evaluated as MFeval evaluates them: the same force and moment equations,
and the MF 6.2 loaded-radius model (:func:`_rho_rl_62`: the vertical force law with the camber deflection
Q_CAM1..3, the camber/side-force asymmetry Q_FYS1..3 and Q_FCY2, solved for Rl by MFeval's secant method).
MF 5.2 / PAC2002 files (FITTYP = 6 or 21) likewise: the MF 6.1 equations with MF 5.2's forms (MF-Tyre equation
manual) where MFeval switches to them: SHy with PHY3, My, Mz = -t (Fy - SVyk) + Mzr + s Fx, the contact patch
(Q_A1, Q_A2) and the relaxation lengths (PTX1..3, PTY1..2).

The slip-independent terms of the force equations come from
:meth:`suspension_analysis.tyre.coefficients.MF61Coefficients.point` (shared with the inverse and the
per-sample tracker); sines and cosines of arrays from the half-angle tangent
(:mod:`suspension_analysis.tyre.fastmath`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.tyre.coefficients import EPS, MF61Coefficients
from suspension_analysis.tyre.errors import TyreInputError
from suspension_analysis.tyre.fastmath import cos, cos_atan, mf_argument, sgn1, sin

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike



@dataclass(frozen=True)
class Mode:
    """The reference's three-digit ``useMode``: hundreds 1/2 = limit checks on/off, tens 1/2 = alpha*
    definition off/on, units 1/2 = turn slip off/on (combined slip is always evaluated)."""

    limits: bool = True
    alpha_star: bool = False
    turn_slip: bool = False

    @classmethod
    def parse(cls, use_mode: int | Mode) -> Mode:
        """``Mode`` from a number such as 111, 121, 112, 211; raises :class:`TyreInputError` otherwise."""
        if isinstance(use_mode, Mode):
            return use_mode
        try:
            n = int(use_mode)
        except (TypeError, ValueError):
            raise TyreInputError(f"use_mode must be a three-digit number, got {use_mode!r}") from None
        if n != use_mode or not 100 <= n <= 999:
            raise TyreInputError(f"use_mode must be a three-digit integer, got {use_mode!r}")
        h, t, u = n // 100, (n // 10) % 10, n % 10
        if h not in (1, 2) or t not in (1, 2) or u not in (1, 2):
            raise TyreInputError(
                f"use_mode {n}: each digit must be 1 or 2 (hundreds: limit checks, "
                "tens: alpha*, units: turn slip)"
            )
        return cls(limits=h == 1, alpha_star=t == 2, turn_slip=u == 2)

    @property
    def number(self) -> int:
        return (100 if self.limits else 200) + (20 if self.alpha_star else 10) + (2 if self.turn_slip else 1)


def _f(a: ArrayLike) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    return arr


def evaluate(
    c: MF61Coefficients,
    fz: ArrayLike,
    kappa: ArrayLike,
    alpha: ArrayLike,
    gamma: ArrayLike,
    phit: ArrayLike,
    vx: ArrayLike,
    p: ArrayLike,
    *,
    mode: Mode,
    forces_only: bool = False,
) -> dict[str, Any]:
    """Evaluate the MF 6.1 steady state (the engine behind every public call).

    Parameters broadcast against each other: ``fz`` N, ``kappa`` -, ``alpha`` rad, ``gamma`` rad,
    ``phit`` 1/m, ``vx`` m/s, ``p`` Pa (already resolved: no 0 placeholder here). ``c``: the tyre's prepared
    coefficients for ``mode.limits`` (:meth:`~suspension_analysis.tyre.model.TyreModel.coefficients`).

    Returns a dict of arrays (possibly 0-d or not yet broadcast): always ``fx, fy``; unless
    ``forces_only`` also every output of :class:`~suspension_analysis.tyre.model.TyreOutputs` under the
    MFeval names (``Fz, Mx, My, Mz, kappa, alpha, ...``).
    """
    if c.limits != mode.limits:
        raise TyreInputError(f"coefficients prepared for limits={c.limits}, mode {mode.number} has {mode.limits}")
    k = c.values
    fz_in, kappa, alpha, gamma, phit, vx, p = _f(fz), _f(kappa), _f(alpha), _f(gamma), _f(phit), _f(vx), _f(p)
    u_kappa, u_alpha, u_gamma, u_vx = kappa, alpha, gamma, vx
    kappa_low = kappa
    vxlow = k["VXLOW"]
    red_smooth: Any = None  # low-speed reduction factors; None means 1 everywhere (fast path)
    if mode.limits:
        phit = phit * np.cos(alpha)  # MFeval: "empirically discovered"
        low = np.abs(vx) <= vxlow
        if np.any(low):
            ratio = vx / vxlow
            red_lin = np.where(low, np.abs(ratio), 1.0)
            red_smooth = np.where(low, 1.0 - 0.5 * (1.0 + np.cos(math.pi * ratio)), 1.0)
            kappa_low = kappa * red_lin
            phit = phit * red_lin
            kappa = kappa * red_lin
        phit = np.where(vx < 0, -phit, phit)
        speed_sum = np.abs(vx) + np.abs(np.tan(alpha) * vx)
        low_a = speed_sum < vxlow
        if np.any(low_a):
            alpha = np.where(low_a, alpha * speed_sum / vxlow, alpha)
        alpha = np.clip(alpha, c.a_lo, c.a_hi)
        kappa = np.clip(kappa, c.k_lo, c.k_hi)
    fz, gamma, p = (_f(x) for x in c.clip_inputs(fz_in, gamma, p))  # Fz < 0 -> 0 in every mode
    need_omega = mode.turn_slip or not forces_only
    # the load without the FZMAX limit (the forces alone do not use it)
    u_fz = np.maximum(fz_in, 0.0) if mode.limits and need_omega else fz
    fz_low = np.maximum(fz, c.fz_min) if mode.limits and not forces_only else fz  # moments, radii

    fnomin, r0, lfzo = k["FNOMIN"], k["UNLOADED_RADIUS"], k["LFZO"]
    fz0p = c.fz0p  # (4.E1)
    dfz, dpi = c.increments(fz, p)  # (4.E2a), (4.E2b)

    if need_omega:
        re, romega, omega = _rolling_radius(k, u_vx, u_fz, u_kappa, dpi)

    phi: Any = 0.0
    eps_g: Any = 0.0
    if mode.turn_slip:
        # Spin phi (4.76) with MFeval's sign convention (z up) and Vc' = |V| kept >= VXLOW
        eps_g = k["PECP1"] * (1.0 + k["PECP2"] * dfz)  # (4.90)
        v = np.sqrt(vx * vx + (np.tan(alpha) * vx) ** 2)
        vcp = np.where(np.abs(vx) < vxlow, vxlow * sgn1(vx), v)
        phi = (-phit * vcp - (1.0 - eps_g) * omega * np.sin(gamma)) / vcp

    # calculateBasic
    if mode.alpha_star:
        alpha_s = np.tan(alpha) * np.sign(vx)  # (4.E3)
        gamma_s = np.sin(gamma)  # (4.E4)
    else:
        alpha_s, gamma_s = alpha, gamma

    # ---------------- turn slip factors (4.77-4.90, 4.105, 4.106)
    zeta1: Any = 1.0
    zeta2: Any = 1.0
    zeta3: Any = 1.0
    shyp: Any = None
    zeta: tuple[Any, Any, Any] | None = None
    if mode.turn_slip:
        bxp = k["PDXP1"] * (1.0 + k["PDXP2"] * dfz) * cos_atan(k["PDXP3"] * kappa)  # (4.106)
        zeta1 = cos_atan(bxp * r0 * phi)  # (4.105)
        zeta3 = cos_atan(k["PKYP1"] * r0 * r0 * phi * phi)  # (4.79)
        byp = k["PDYP1"] * (1.0 + k["PDYP2"] * dfz) * cos_atan(k["PDYP3"] * np.tan(alpha))  # (4.78)
        rphi = r0 * np.abs(phi)
        zeta2 = cos_atan(byp * (rphi + k["PDYP4"] * np.sqrt(rphi)))  # (4.77)
        zeta = (zeta1, zeta2, zeta3)
        c0 = c.point(fz, gamma, p, gamma_s=0.0, zeta=zeta, lateral_only=True, increments=(dfz, dpi))  # Kya, Kyg0
        kya0_p, kyg0 = c0.kya + EPS * sgn1(c0.kya), c0.kyg0
        dhyp = (k["PHYP2"] + k["PHYP3"] * dfz) * np.sign(vx)  # (4.86)
        ehyp = min(k["PHYP4"], 1.0) if mode.limits else k["PHYP4"]  # (4.87)
        chyp = k["PHYP1"]
        bhyp = kyg0 / (1.0 - eps_g) / (chyp * dhyp * kya0_p)  # (4.88), (4.89)
        shyp = dhyp * sin(mf_argument(bhyp, chyp, ehyp, r0 * phi)) * np.sign(vx)  # (4.80)
    co = c.point(
        fz, gamma, p, gamma_s=gamma_s, zeta=zeta, shyp=shyp, red=red_smooth, increments=(dfz, dpi)
    )

    # ---------------- pure longitudinal Fx0 (4.E9-4.E18)
    cx = c.cx
    kx = kappa + co.shx
    fx0 = co.dx * sin(mf_argument(co.bx, cx, np.where(kx < 0, co.ex_n, co.ex_p), kx)) + co.svx
    fx0 = np.where(vx < 0, -fx0, fx0)

    # ---------------- pure lateral Fy0 (4.E19-4.E30)
    cy = c.cy

    def fy0_of(dy: Any, by: Any, ey_p: Any, ey_n: Any, shy: Any, svy: Any) -> Any:
        alphay = alpha_s + shy  # (4.E20)
        fy0 = dy * sin(mf_argument(by, cy, np.where(alphay < 0, ey_n, ey_p), alphay)) + svy
        if mode.alpha_star:
            fy0 = np.where(vx < 0, -fy0, fy0)
        return fy0

    fy0 = fy0_of(co.dy, co.by, co.ey_p, co.ey_n, co.shy, co.svy)

    # ---------------- combined Fx (4.E50-4.E57)
    shxa, cxa, exa = c.shxa, c.cxa, co.exa
    bxa = co.bxa0 * cos_atan(c.rbx2 * kappa) * c.lxal
    gxa = cos(mf_argument(bxa, cxa, exa, alpha_s + shxa))
    if shxa != 0.0:
        gxa = gxa / cos(mf_argument(bxa, cxa, exa, shxa))
    fx = gxa * fx0

    # ---------------- combined Fy (4.E58-4.E67)
    svyk = co.dvyk0 * cos_atan(c.rvy4 * alpha_s) * sin(c.rvy5 * np.arctan(c.rvy6 * kappa)) * c.lvyka
    if red_smooth is not None:
        svyk = svyk * red_smooth
    shyk, eyk, cyk = co.shyk, co.eyk, c.cyk
    byk = co.byk0 * cos_atan(c.rby2 * (alpha_s - c.rby3)) * c.lyka
    gyk = cos(mf_argument(byk, cyk, eyk, kappa + shyk)) / cos(mf_argument(byk, cyk, eyk, shyk))
    fy = gyk * fy0 + svyk

    if forces_only:
        return {"fx": fx, "fy": fy}

    # ---------------- aligning moment (4.E31-4.E47, 4.E71-4.E78 with the MFeval/TNO choices)
    if mode.limits:
        fz_m = np.where(fz <= 0, 0.0, fz_low)
    else:
        fz_m = fz
    kya, kxk, by, lmuy = co.kya, co.kxk, co.by, k["LMUY"]
    unloaded = fz == 0  # MFeval reports mux = muy = 0 there
    mux, muy = np.where(unloaded, 0.0, co.mux), np.where(unloaded, 0.0, co.muy)
    sht = k["QHZ1"] + k["QHZ2"] * dfz + (k["QHZ3"] + k["QHZ4"] * dfz) * gamma_s  # (4.E35)
    kya_p = kya + EPS * sgn1(kya)  # (4.E39)
    alphar = alpha_s + co.shy + co.svy / kya_p  # (4.E37-4.E38)
    alphat = alpha_s + sht  # (4.E34)
    zeta5: Any = 1.0
    if mode.turn_slip:
        zeta5 = cos_atan(k["QDTP1"] * r0 * phi)  # (4.91)
    dt = (
        (k["QDZ1"] + k["QDZ2"] * dfz)
        * (1.0 - k["PPZ1"] * dpi)
        * (1.0 + k["QDZ3"] * gamma + k["QDZ4"] * gamma * gamma)
        * fz_m
        * (r0 / fz0p)
        * k["LTR"]
        * zeta5
    )  # (A60)
    bt = (
        (k["QBZ1"] + k["QBZ2"] * dfz + k["QBZ3"] * dfz * dfz)
        * (1.0 + k["QBZ4"] * gamma + k["QBZ5"] * np.abs(gamma))
        * k["LKY"]
        / lmuy
    )  # (A58)
    ct = k["QCZ1"]
    et = (k["QEZ1"] + k["QEZ2"] * dfz + k["QEZ3"] * dfz * dfz) * (
        1.0 + (k["QEZ4"] + k["QEZ5"] * gamma_s) * (2.0 / math.pi) * np.arctan(bt * ct * alphat)
    )  # (4.E44)
    if mode.limits:
        et = np.minimum(et, 1.0)
    zeta6: Any = 1.0
    zeta8: Any = 1.0
    zeta0 = 1.0
    cr_real: Any = 1.0
    cr_imag: Any = None
    if mode.turn_slip:
        zeta0 = 0.0
        zeta6 = cos_atan(k["QBRP1"] * r0 * phi)  # (4.102)
        mzp_inf = k["QCRP1"] * np.abs(muy) * r0 * fz_m * np.sqrt(fz_m / fz0p) * k["LMP"]  # (4.95)
        mzp_inf = np.where(mzp_inf < 0, 1e-6, mzp_inf)
        cdrp = k["QDRP1"]  # (4.96)
        ddrp = mzp_inf / math.sin(0.5 * math.pi * cdrp)  # (4.94)
        # MFeval's Kzgr0 (its reading of 4.99, with the product QDZ8*QDZ9)
        kzgr0 = (
            fz_m
            * r0
            * (k["QDZ8"] * k["QDZ9"] * dfz + (k["QDZ10"] + k["QDZ11"] * dfz * np.abs(gamma)))
            * k["LKZC"]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            bdrp = kzgr0 / (cdrp * ddrp * (1.0 - eps_g))
            drp = ddrp * np.sin(cdrp * np.arctan(bdrp * r0 * phit))
            mzp90 = mzp_inf * (2.0 / math.pi) * np.arctan(k["QCRP2"] * r0 * np.abs(phit)) * gyk  # (4.103)
            ratio = mzp90 / np.abs(drp)
            # phit = 0: MFeval gives 0/0; use the limit of the ratio for phit -> 0 instead
            ratio0 = mzp_inf * (2.0 / math.pi) * k["QCRP2"] * gyk * np.abs(1.0 - eps_g) / np.abs(kzgr0)
        ratio = np.where(phit == 0, ratio0, ratio)
        # zeta7 = (2/pi) acos(ratio) is complex for ratio > 1 in MATLAB; only the real part of
        # cos(zeta7 * x) reaches the outputs: cos(a x) cosh(b x) with zeta7 = a + i b.
        cr_real = (2.0 / math.pi) * np.arccos(np.clip(ratio, -1.0, 1.0))
        cr_imag = np.where(
            np.abs(ratio) > 1, (2.0 / math.pi) * np.arccosh(np.maximum(np.abs(ratio), 1.0)), 0.0
        )
        zeta8 = 1.0 + drp
    dr = (
        fz_m
        * r0
        * (
            (k["QDZ6"] + k["QDZ7"] * dfz) * k["LRES"] * zeta2
            + (
                (k["QDZ8"] + k["QDZ9"] * dfz) * (1.0 + k["PPZ2"] * dpi)
                + (k["QDZ10"] + k["QDZ11"] * dfz) * np.abs(gamma_s)
            )
            * gamma_s
            * k["LKZC"]
            * zeta0
        )
        * lmuy
        * np.sign(vx)
        * np.cos(alpha_s)
        + zeta8
        - 1.0
    )  # (4.E47)
    br = (k["QBZ9"] * k["LKY"] / lmuy + k["QBZ10"] * by * cy) * zeta6  # (4.E45)

    ratio_k = (kxk / kya_p) ** 2 * kappa * kappa
    alphar_eq = np.arctan(np.sqrt(np.tan(alphar) ** 2 + ratio_k)) * np.sign(alphar)  # (A54)
    alphat_eq = np.arctan(np.sqrt(np.tan(alphat) ** 2 + ratio_k)) * np.sign(alphat)  # (A55)
    s = (
        r0 * (k["SSZ1"] + k["SSZ2"] * (fy / fnomin) + (k["SSZ3"] + k["SSZ4"] * dfz) * gamma) * k["LS"]
    )  # (A56)
    xr = np.arctan(br * alphar_eq)
    if cr_imag is None:
        mzr = dr * np.cos(cr_real * xr)  # (4.E75)
    else:
        mzr = dr * np.cos(cr_real * xr) * np.cosh(cr_imag * xr)
    if np.any(gamma_s != 0):
        c0 = c.point(
            fz, gamma, p, gamma_s=0.0, zeta=zeta, shyp=shyp, red=red_smooth, lateral_only=True, increments=(dfz, dpi)
        )
        fy0_sub0 = fy0_of(c0.dy, c0.by, c0.ey_p, c0.ey_n, c0.shy, c0.svy)
    else:
        fy0_sub0 = fy0
    fy_prime = gyk * fy0_sub0  # (4.E74): Fy0 at zero camber, Gyk with camber (as MFeval/TNO)
    cos_alpha_prime = vx / (np.sqrt(vx * vx + (np.tan(alpha) * np.abs(vx)) ** 2) + EPS)  # cos(4.E6)
    t = dt * np.cos(mf_argument(bt, ct, et, alphat_eq)) * cos_alpha_prime * lfzo  # (4.E73) x LFZO as TNO
    if red_smooth is not None:
        t = t * red_smooth
        mzr = mzr * red_smooth
    mf52 = k["FITTYP"] in (6.0, 21.0)
    if mf52:
        mz = -t * (fy - svyk) + mzr + s * fx  # MF 5.2 (MF-Tyre equation manual), as MFeval
    else:
        mz = -t * fy_prime + mzr + s * fx  # (4.E71-4.E72)

    # ---------------- overturning moment (TNO equation manual form; equals Besselink's (49))
    fz_x = fz
    fzmin = c.fz_min
    if fzmin > 0:
        fz_x = np.where(fz < fzmin, fz * (fz / fzmin) ** 2, fz)
    fyn, fzn = fy / fnomin, fz_x / fnomin
    mx = r0 * fz_x * k["LMX"] * (
        k["QSX1"] * k["LVMX"]
        - k["QSX2"] * gamma * (1.0 + k["PPMX1"] * dpi)
        + k["QSX3"] * fyn
        + k["QSX4"]
        * np.cos(k["QSX5"] * np.arctan((k["QSX6"] * fzn) ** 2))
        * np.sin(k["QSX7"] * gamma + k["QSX8"] * np.arctan(k["QSX9"] * fyn))
        + k["QSX10"] * np.arctan(k["QSX11"] * fzn) * gamma
    ) + r0 * k["LMX"] * (
        fy * (k["QSX13"] + k["QSX14"] * np.abs(gamma)) - fz_x * k["QSX12"] * gamma * np.abs(gamma)
    )

    # ---------------- rolling resistance moment (A48) with MFeval's low-speed handling
    fz_y = u_fz
    if fzmin > 0:
        fz_y = np.where(u_fz < fzmin, u_fz * (u_fz / fzmin), u_fz)
    v0 = k["LONGVL"]
    vr = u_vx / v0
    if mf52:  # MF 5.2 (MF-Tyre equation manual), as MFeval: linear in the load, no camber or pressure term
        my_v = k["QSY1"] + k["QSY2"] * (fx / fnomin) + k["QSY3"] * np.abs(vr) + k["QSY4"] * vr**4
        my = -r0 * fz_y * k["LMY"] * my_v
    else:
        my = (
            -r0
            * fnomin
            * k["LMY"]
            * (
                k["QSY1"]
                + k["QSY2"] * (fx / fnomin)
                + k["QSY3"] * np.abs(vr)
                + k["QSY4"] * vr**4
                + (k["QSY5"] + k["QSY6"] * (fz_y / fnomin)) * gamma * gamma
            )
            * ((fz_y / fnomin) ** k["QSY7"] * (p / k["NOMPRES"]) ** k["QSY8"])
        )
    my = np.where(u_vx < 0, -my, my)
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = vxlow / np.abs(u_vx) - 1.0
        lo = -1.0 - vxlow - hi
        in_band = (u_kappa >= lo) & (u_kappa <= hi)
        red = 0.5 * math.pi * (u_kappa + 1.0) / (hi + 1.0)
        my = np.where(in_band, my * np.sin(red), my)
    my = np.where(u_kappa < lo, -my, my)
    my = np.where(u_vx == 0, 0.0, my)

    # ---------------- loaded radius, deflection, vertical stiffness
    cz0 = k["VERTICAL_STIFFNESS"]
    if k["FITTYP"] == 62.0:
        rho, rl, cz = _rho_rl_62(k, u_fz, fz, fx, fy, gamma, omega, romega, dpi)
    else:
        rho, rl, cz = _rho_rl_61(k, fz_low, fx, fy, omega, romega, dpi)

    # ---------------- contact patch (Besselink (9), (10)) with MFeval's bottoming clamp
    ncz = cz0 * (1.0 + k["PFZ1"] * dpi)
    bottom = (r0 - u_fz / ncz) - (k["RIM_RADIUS"] + k["BOTTOM_OFFST"]) < 0
    fz_c = np.where(bottom, (r0 - k["RIM_RADIUS"] - k["BOTTOM_OFFST"]) * ncz, u_fz)
    if mf52:
        # MF 5.2 (MF-Tyre equation manual) as MFeval, with MFeval's fit of Q_A1, Q_A2 where the file has neither
        q_a1, q_a2 = k["Q_A1"], k["Q_A2"]
        if q_a1 == 0.0 and q_a2 == 0.0:
            y = math.log10(r0 * cz0 / fnomin)
            q_a1 = -0.0388 * y**3 + 0.2509 * y**2 - 0.6283 * y + 0.6279
            q_a2 = 1.693 * q_a1**2
        a = r0 * (q_a2 * (fz_c / fnomin) + q_a1 * np.sqrt(fz_c / fnomin))
        b = np.broadcast_to(0.5 * k["WIDTH"], np.shape(a))
    else:
        q = fz_c / (ncz * r0)
        a = r0 * (k["Q_RA2"] * q + k["Q_RA1"] * np.sqrt(q))
        b = k["WIDTH"] * (k["Q_RB2"] * q + k["Q_RB1"] * np.cbrt(q))

    # ---------------- overall stiffness and relaxation lengths (Besselink (17)-(19))
    cx_st = (
        k["LONGITUDINAL_STIFFNESS"]
        * (1.0 + k["PCFX1"] * dfz + k["PCFX2"] * dfz * dfz)
        * (1.0 + k["PCFX3"] * dpi)
    )
    cy_st = (
        k["LATERAL_STIFFNESS"] * (1.0 + k["PCFY1"] * dfz + k["PCFY2"] * dfz * dfz) * (1.0 + k["PCFY3"] * dpi)
    )
    if mf52:  # MF 5.2 relaxation lengths (MF-Tyre equation manual), as MFeval
        sigmax = (k["PTX1"] + k["PTX2"] * dfz) * np.exp(-k["PTX3"] * dfz) * k["LSGKP"] * r0 * fz / fnomin
        sigmay = (
            k["PTY1"]
            * np.sin(2.0 * np.arctan(fz / (k["PTY2"] * fz0p)))
            * (1.0 - k["PKY3"] * np.abs(gamma))
            * r0
            * lfzo
            * k["LSGAL"]
        )
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            sigmax = np.abs(kxk / cx_st)
            sigmay = np.abs(kya / cy_st)

    if mode.limits:
        muy = np.abs(muy)
    out_alpha = np.where(u_vx == 0, 0.0, u_alpha)
    return {
        "fx": fx,
        "fy": fy,
        "Fz": u_fz,
        "Mx": mx,
        "My": my,
        "Mz": mz,
        "kappa": kappa_low,
        "alpha": out_alpha,
        "gamma": u_gamma,
        "phit": phit,
        "Vx": u_vx,
        "P": p,
        "Re": re,
        "rho": rho,
        "2a": 2.0 * a,
        "t": t,
        "mux": mux,
        "muy": muy,
        "omega": omega,
        "Rl": rl,
        "2b": 2.0 * b,
        "Mzr": mzr,
        "Cx": cx_st,
        "Cy": cy_st,
        "Cz": cz,
        "Kya": kya,
        "sigmax": sigmax,
        "sigmay": sigmay,
        "Kxk": kxk,
    }


def _rolling_radius(
    k: Mapping[str, float], vx: FloatArray, fz: FloatArray, kappa: FloatArray, dpi: Any
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Effective rolling radius Re, free radius R_omega and spin omega (Besselink (1), (7)).

    omega is not an input, so Re and omega = (1 + kappa) Vx / Re are found by the fixed-point iteration
    of MFeval's ``calculateRe`` (start Re = 0.965 R0, stop when Re changes by <= 1e-9 m), but each point
    stops on its own (MFeval stops the whole batch at the first converged row).
    """
    r0, v0, fnomin = k["UNLOADED_RADIUS"], k["LONGVL"], k["FNOMIN"]
    cz = k["VERTICAL_STIFFNESS"] * (1.0 + k["PFZ1"] * dpi)
    fzn = fz / fnomin
    load_term = (fnomin / cz) * (k["DREFF"] * np.arctan(k["BREFF"] * fzn) + k["FREFF"] * fzn)
    shape = np.broadcast_shapes(np.shape(vx), np.shape(fz), np.shape(kappa), np.shape(load_term))
    spin_num = np.broadcast_to((kappa + 1.0) * vx, shape).reshape(-1)
    load_term = np.broadcast_to(load_term, shape).reshape(-1)
    re = np.full(spin_num.shape, 0.965 * r0)
    omega = spin_num / re
    romega = r0 * (k["Q_RE0"] + k["Q_V1"] * (omega * r0 / v0) ** 2)
    new = romega - load_term
    active = np.abs(re - new) > 1e-9
    re = new
    q_v1 = k["Q_V1"]
    for _ in range(200):
        if not np.any(active):
            break
        idx = np.nonzero(active)
        om = spin_num[idx] / re[idx]
        rom = r0 * (k["Q_RE0"] + q_v1 * (om * r0 / v0) ** 2)
        nre = rom - load_term[idx]
        still = np.abs(re[idx] - nre) > 1e-9
        omega[idx], romega[idx], re[idx] = om, rom, nre
        active[idx] = still
    return re.reshape(shape), romega.reshape(shape), omega.reshape(shape)


def _rho_rl_61(
    k: Mapping[str, float], fz_low: Any, fx: Any, fy: Any, omega: Any, romega: Any, dpi: Any
) -> tuple[Any, Any, Any]:
    """MF 6.1 deflection rho, loaded radius Rl and secant vertical stiffness Cz (Besselink (A3.3), Pacejka
    (A3.2)): the quadratic load-deflection law solved for rho at the FZMIN-limited load ``fz_low``."""
    r0, fnomin, v0 = k["UNLOADED_RADIUS"], k["FNOMIN"], k["LONGVL"]
    cz0 = k["VERTICAL_STIFFNESS"]
    q_fz2 = k["Q_FZ2"]
    q_fz1 = math.sqrt((cz0 * r0 / fnomin) ** 2 - 4.0 * q_fz2)
    ext = (
        (
            1.0
            + k["Q_V2"] * (r0 / v0) * np.abs(omega)
            - (k["Q_FCX"] * fx / fnomin) ** 2
            - (k["Q_FCY"] * fy / fnomin) ** 2
        )
        * (1.0 + k["PFZ1"] * dpi)
        * fnomin
    )
    cq = -fz_low / ext
    disc = q_fz1 * q_fz1 - 4.0 * q_fz2 * cq
    if q_fz2 != 0.0:
        # MATLAB takes real() of a complex root when disc < 0: that is -B/(2A)
        xq = (-q_fz1 + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * q_fz2)
    else:
        xq = -cq / q_fz1  # linear law (MFeval would divide 0/0 here)
    # MATLAB's max(NaN, 0) is 0 (a blank VERTICAL_STIFFNESS gives rho = 0, Rl = R_omega, Cz = Inf): fmax
    rho_fr = np.fmax(xq * r0, 0.0)
    rl = np.fmax(romega - rho_fr, 0.0)
    rho = np.where(fz_low == 0, 1e-6, rho_fr)
    cz = fz_low / rho
    return rho, rl, cz


def _rho_rl_62(
    k: Mapping[str, float],
    fz: Any,
    fz_lim: Any,
    fx: Any,
    fy: Any,
    gamma: Any,
    omega: Any,
    romega: Any,
    dpi: Any,
) -> tuple[Any, Any, Any]:
    """MF 6.2 deflection rho, loaded radius Rl and secant vertical stiffness Cz at the load ``fz`` (N, >= 0,
    not FZMAX-limited), as MFeval's ``calculateRhoRl62``; Cz = ``fz_lim`` / rho with the load the forces use
    (FZMAX-limited with the limit checks), as MFeval.

    The MF 6.2 vertical force (:func:`_fz_62`) is a function of Rl, so Rl is found by the secant method as
    MFeval does it (start 0.95 R0 and R0, stop where |Fz(Rl) - Fz| <= FNOMIN 1e-6, at most 18 updates,
    each point on its own; the older of the two iterates is replaced only where the newer is better).
    Arrays broadcast; the results have the broadcast shape.
    """
    r0 = k["UNLOADED_RADIUS"]
    shape = np.broadcast_shapes(*(np.shape(a) for a in (fz, fz_lim, fx, fy, gamma, omega, romega, dpi)))
    fz, fz_lim, fx, fy, gamma, omega, romega, dpi = (
        np.broadcast_to(np.asarray(a, dtype=np.float64), shape).reshape(-1)
        for a in (fz, fz_lim, fx, fy, gamma, omega, romega, dpi)
    )
    tol = k["FNOMIN"] * 1e-6

    def miss(rl: FloatArray) -> FloatArray:
        return _fz_62(k, rl, fx, fy, gamma, omega, romega, dpi)[0] - fz

    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x0 = np.full(fz.shape, 0.95 * r0)
        x1 = np.full(fz.shape, r0)
        y0, y1 = miss(x0), miss(x1)
        todo = np.ones(fz.shape, dtype=bool)
        x = x1.copy()
        for _ in range(18):
            trial = x1 - (x1 - x0) / (y1 - y0) * y1
            x[todo] = trial[todo]
            y = miss(x)
            todo &= np.abs(y) > tol
            if not todo.any():
                break
            better = np.abs(y1) < np.abs(y0)
            x0[better], y0[better] = x1[better], y1[better]
            x1, y1 = x.copy(), y
        rho = _fz_62(k, x, fx, fy, gamma, omega, romega, dpi)[1]
        rho = np.where(fz_lim == 0, 1e-6, rho)
        cz = fz_lim / rho
    return rho.reshape(shape), x.reshape(shape), cz.reshape(shape)


def _fz_62(
    k: Mapping[str, float],
    rl: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    gamma: FloatArray,
    omega: FloatArray,
    romega: FloatArray,
    dpi: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """MF 6.2 vertical force (N) and deflection rho (m) at loaded radius ``rl`` (m) (MF-Tyre/MF-Swift 6.2
    equation manual, as MFeval ``calculateFz62``): free-rolling deflection R_omega - Rl plus the camber
    deflection (Q_CAM1..3), the side force shifted by the camber asymmetry Sfyg (Q_FYS1..3) in the lateral
    force correction, whose influence grows with (rho/R0)^Q_FCY2."""
    r0, fz0, v0 = k["UNLOADED_RADIUS"], k["FNOMIN"], k["LONGVL"]
    q_fz2 = k["Q_FZ2"]
    q_fz1 = math.sqrt((k["VERTICAL_STIFFNESS"] * r0 / fz0) ** 2 - 4.0 * q_fz2)
    ratio = rl / romega
    sfyg = (k["Q_FYS1"] + k["Q_FYS2"] * ratio + k["Q_FYS3"] * ratio * ratio) * gamma
    rho_fr = np.fmax(romega - rl, 0.0)  # MATLAB max: NaN -> 0
    rtw = (1.075 - 0.5 * k["ASPECT_RATIO"]) * k["WIDTH"]  # reference tread width
    q1, q2 = k["Q_CAM1"], k["Q_CAM2"]
    rho_g = ((q1 * rl + q2 * rl * rl) * gamma) ** 2 * (rtw / 8.0) * np.abs(np.tan(gamma)) / (
        (q1 * romega + q2 * romega * romega) * gamma
    ) ** 2 - k["Q_CAM3"] * rho_fr * np.abs(gamma)
    rho_g = np.where(np.isnan(rho_g), 0.0, rho_g)  # 0/0 at zero camber: no camber deflection
    rho = np.fmax(rho_fr + rho_g, 1e-12)
    corr = (
        1.0
        + k["Q_V2"] * (r0 / v0) * np.abs(omega)
        - (k["Q_FCX"] * fx / fz0) ** 2
        - ((rho / r0) ** k["Q_FCY2"] * (k["Q_FCY"] * (fy - sfyg) / fz0)) ** 2
    ) * (1.0 + k["PFZ1"] * dpi)
    x = rho / r0
    return corr * (q_fz1 * x + q_fz2 * x * x) * fz0, rho
