"""MF 6.1 pure-slip Magic Formula factors written out from the ``.tir`` coefficients (Pacejka, *Tyre and
Vehicle Dynamics*, 3rd ed., §4.3.2, eqs. 4.E9-4.E30), independently of ``suspension_analysis.tyre``.

Only what the characteristic-curve tests need: zero camber, no turn slip (all zeta = 1), speed-independent
friction (``LMUV`` = 0), at any load and inflation pressure. The pure-slip curve is

    F(s) = D sin(C atan(B x - E (B x - atan(B x)))) + SV,   x = s + SH,

so its peaks are SV + D and SV - D (for C > 1), its slope at the shifted origin x = 0 is B C D (the
cornering / slip stiffness K), and its slope at s = 0 is :func:`slope_at_zero`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PureSlip:
    """Magic Formula factors of one pure-slip curve, each (L,) for L loads.

    ``stiffness`` is K = B C D (N/rad or N), ``mu`` the peak friction coefficient D / Fz; ``e_pos`` and
    ``e_neg`` the curvature factor for x > 0 and x < 0 (the file's E depends on the sign of x).
    """

    b: np.ndarray
    c: float
    d: np.ndarray
    e_pos: np.ndarray
    e_neg: np.ndarray
    sh: np.ndarray
    sv: np.ndarray
    stiffness: np.ndarray
    mu: np.ndarray


def _loads(k: Mapping[str, float], fz_n: np.ndarray, p_pa: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    fz = np.asarray(fz_n, float)
    fz0 = k["FNOMIN"] * k["LFZO"]
    p = k["INFLPRES"] if p_pa is None else p_pa
    return fz, (fz - fz0) / fz0, (p - k["NOMPRES"]) / k["NOMPRES"]


def _scaled_mu(k: Mapping[str, float], name: str) -> tuple[float, float]:
    """(lambda_mu*, lambda_mu'): the friction scaling (eqs. 4.E7, 4.E8 with A_mu = 10), speed-independent.

    MFeval takes A_mu = 1 (lambda_mu' = lambda_mu*); both give 1 at LMU = 1, the value in the files tested.
    """
    if k.get("LMUV", 0.0) != 0.0:
        raise ValueError("LMUV != 0: friction depends on speed, not written out here")
    star = k[name]
    return star, 10.0 * star / (1.0 + 9.0 * star)


def lateral(k: Mapping[str, float], fz_n: np.ndarray, p_pa: float | None = None) -> PureSlip:
    """Fy(alpha) factors at zero camber (eqs. 4.E19-4.E30)."""
    fz, dfz, dpi = _loads(k, fz_n, p_pa)
    fz0 = k["FNOMIN"] * k["LFZO"]
    star, prime = _scaled_mu(k, "LMUY")
    mu = (k["PDY1"] + k["PDY2"] * dfz) * (1 + k["PPY3"] * dpi + k["PPY4"] * dpi**2) * star
    d = mu * fz
    c = k["PCY1"] * k["LCY"]
    kya = (k["PKY1"] * fz0 * (1 + k["PPY1"] * dpi)
           * np.sin(k["PKY4"] * np.arctan(fz / (k["PKY2"] * (1 + k["PPY2"] * dpi) * fz0))) * k["LKY"])
    e0 = (k["PEY1"] + k["PEY2"] * dfz) * k["LEY"]
    return PureSlip(
        b=kya / (c * d),
        c=c,
        d=d,
        e_pos=e0 * (1 - k["PEY3"]),
        e_neg=e0 * (1 + k["PEY3"]),
        sh=(k["PHY1"] + k["PHY2"] * dfz) * k["LHY"],
        sv=fz * (k["PVY1"] + k["PVY2"] * dfz) * k["LVY"] * prime,
        stiffness=kya,
        mu=mu,
    )


def longitudinal(k: Mapping[str, float], fz_n: np.ndarray, p_pa: float | None = None) -> PureSlip:
    """Fx(kappa) factors at zero camber (eqs. 4.E9-4.E18)."""
    fz, dfz, dpi = _loads(k, fz_n, p_pa)
    star, prime = _scaled_mu(k, "LMUX")
    mu = (k["PDX1"] + k["PDX2"] * dfz) * (1 + k["PPX3"] * dpi + k["PPX4"] * dpi**2) * star
    d = mu * fz
    c = k["PCX1"] * k["LCX"]
    kxk = fz * (k["PKX1"] + k["PKX2"] * dfz) * np.exp(k["PKX3"] * dfz) * (1 + k["PPX1"] * dpi + k["PPX2"] * dpi**2)
    kxk = kxk * k["LKX"]
    e0 = (k["PEX1"] + k["PEX2"] * dfz + k["PEX3"] * dfz**2) * k["LEX"]
    return PureSlip(
        b=kxk / (c * d),
        c=c,
        d=d,
        e_pos=e0 * (1 - k["PEX4"]),
        e_neg=e0 * (1 + k["PEX4"]),
        sh=(k["PHX1"] + k["PHX2"] * dfz) * k["LHX"],
        sv=fz * (k["PVX1"] + k["PVX2"] * dfz) * k["LVX"] * prime,
        stiffness=kxk,
        mu=mu,
    )


def slope_at_zero(f: PureSlip) -> np.ndarray:
    """dF/ds at s = 0, where x = SH: d/dx of the Magic Formula, D C cos(C atan u) / (1 + u^2) du/dx with
    u = B x - E (B x - atan(B x)), du/dx = B (1 - E + E / (1 + (B x)^2))."""
    e = np.where(f.sh >= 0, f.e_pos, f.e_neg)
    bx = f.b * f.sh
    u = bx - e * (bx - np.arctan(bx))
    du = f.b * (1 - e + e / (1 + bx**2))
    return f.d * f.c * np.cos(f.c * np.arctan(u)) / (1 + u**2) * du
