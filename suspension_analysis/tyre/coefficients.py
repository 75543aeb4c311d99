"""MF 6.1 coefficients prepared once: the tyre's constants and the slip-independent terms of an operating point.

:class:`MF61Coefficients` is built from a ``.tir`` coefficient set and the limit-check switch (immutable); its
:meth:`~MF61Coefficients.point` evaluates, for loads ``fz`` N, camber ``gamma`` rad and pressure ``p`` Pa, every
term of the pure-slip and combined-slip force equations that does not depend on the slips (Pacejka 2012 (4.E1)-
(4.E67), MFeval's choices: real camber in mux, Amu = 1). The forward model
(:func:`suspension_analysis.tyre.mf61.evaluate`), the inverse's Newton kernels
(:mod:`suspension_analysis.tyre.kernel`) and the per-sample tracker
(:class:`suspension_analysis.tyre.tracking.ScalarMF61`) all evaluate their forces from these terms: the same
equations on numpy arrays (:data:`~suspension_analysis.tyre.fastmath.ARRAY`) or on plain floats
(:data:`~suspension_analysis.tyre.fastmath.FLOAT`).

Axes and signs ISO-W / TYDEX-W as MF-Tyre (see :mod:`suspension_analysis.tyre.mf61`); SI units.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, NamedTuple

from suspension_analysis.tyre.fastmath import ARRAY, Ops

EPS = 1e-6
"""The epsilon of (4.E6a), MFeval's guard of every singular denominator (x + eps sgn(x)). The prepared terms
take its sign from copysign, which differs from sgn(0) = +1 only at x = -0.0, a zero load, where the terms
it guards multiply a zero force."""

DEFAULT_SLIP_RANGE = {"alpha": (-1.2, 1.2), "kappa": (-1.0, 1.0)}
"""Slip range (rad, -) searched for the pure-slip peaks where the file gives none."""

_POINT_KEYS = (
    "PDX1 PDX2 PDX3 PPX1 PPX2 PPX3 PPX4 LMUX PKX1 PKX2 PKX3 LKX PHX1 PHX2 LHX PVX1 PVX2 LVX PEX1 PEX2 PEX3 PEX4 LEX "
    "PKY1 PKY2 PKY3 PKY4 PKY5 PKY6 PKY7 PPY1 PPY2 PPY3 PPY4 PPY5 LKY LKYC PHY1 PHY2 LHY PVY1 PVY2 PVY3 PVY4 LVY "
    "LMUY PDY1 PDY2 PDY3 PEY1 PEY2 PEY3 PEY4 PEY5 LEY "
    "REX1 REX2 REY1 REY2 RBX1 RBX3 RBY1 RBY4 RHY1 RHY2 RVY1 RVY2 RVY3 PHY3"
).split()
"""The file coefficients :meth:`MF61Coefficients.point` reads, in the order it unpacks them."""


_COMBINED_KEYS = {
    "cxa": "RCX1", "shxa": "RHX1", "cyk": "RCY1", "rbx2": "RBX2", "lxal": "LXAL", "rby2": "RBY2", "rby3": "RBY3",
    "lyka": "LYKA", "rvy4": "RVY4", "rvy5": "RVY5", "rvy6": "RVY6", "lvyka": "LVYKA",
}  # fmt: skip
"""The combined-slip file coefficients that :class:`MF61Coefficients` holds as fields (field: key)."""


_RANGE_KEYS = ("PRESMIN", "PRESMAX", "FZMIN", "FZMAX", "KPUMIN", "KPUMAX", "ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX")


class PointCoefficients(NamedTuple):
    """Slip-independent terms of one or more operating points (arrays of the broadcast shape, or floats).

    The first 18 are what the force kernels need: the pure-slip curves F = D sin(C atan(B x - E (B x - atan B x)))
    + Sv, x = slip + Sh, with E for x >= 0 (``_p``) and x < 0 (``_n``); the combined-slip weights without their
    slip-dependent factors. The rest are outputs and intermediates of the forward model.
    """

    dx: Any
    """Dx = mux Fz zeta1, N (4.E12)."""
    bx: Any
    """Bx = Kxk / (Cx Dx + eps) (4.E16)."""
    ex_p: Any
    """Ex for kx >= 0 (4.E14)."""
    ex_n: Any
    """Ex for kx < 0."""
    shx: Any
    """SHx (4.E17)."""
    svx: Any
    """SVx, N (4.E18)."""
    dy: Any
    """Dy = muy Fz zeta2, N (4.E22)."""
    by: Any
    """By = Kya / (Cy Dy + eps) (4.E26)."""
    ey_p: Any
    """Ey for alpha_y >= 0 (4.E24)."""
    ey_n: Any
    """Ey for alpha_y < 0."""
    shy: Any
    """SHy, rad (4.E27)."""
    svy: Any
    """SVy, N (4.E29)."""
    bxa0: Any
    """RBX1 + RBX3 gamma*^2: Bxa (4.E54) without cos(atan(RBX2 kappa)) LXAL."""
    exa: Any
    """Exa (4.E56)."""
    byk0: Any
    """RBY1 + RBY4 gamma*^2: Byk (4.E62) without cos(atan(RBY2 (alpha* - RBY3))) LYKA."""
    eyk: Any
    """Eyk (4.E64)."""
    shyk: Any
    """SHyk (4.E65)."""
    dvyk0: Any
    """muy Fz (RVY1 + RVY2 dfz + RVY3 gamma*) zeta2: DVyk (4.E67) without cos(atan(RVY4 alpha*)), N."""
    mux: Any
    """Longitudinal friction coefficient (4.E13); every term it scales is 0 where Fz = 0."""
    muy: Any
    """Lateral friction coefficient (4.E23); every term it scales is 0 where Fz = 0."""
    kxk: Any
    """Longitudinal slip stiffness at zero slip, N (4.E15)."""
    kya: Any
    """Cornering stiffness at zero slip, N/rad (4.E25)."""
    kyg0: Any
    """Camber stiffness, N/rad (4.E30)."""
    dfz: Any
    """Normalised load change (4.E2a)."""
    dpi: Any
    """Normalised pressure change (4.E2b)."""


KERNEL_FIELDS = PointCoefficients._fields[:18]
"""Names of the terms the force kernels read (the first 18 of :class:`PointCoefficients`)."""


@dataclass(frozen=True, slots=True)
class MF61Coefficients:
    """The constants of one MF 6.1 tyre for one setting of the limit checks, prepared for evaluation.

    Build with :meth:`from_values`. ``values`` is the whole coefficient set (defaults applied, read only); the
    other fields are the scalars the force equations use directly: shape factors ``cx`` = PCX1 LCX,
    ``cy`` = PCY1 LCY, ``cxa`` = RCX1, ``cyk`` = RCY1, ``shxa`` = RHX1, the combined-slip constants
    ``rbx2 lxal rby2 rby3 lyka rvy4 rvy5 rvy6 lvyka``, the slip clip limits ``k_lo k_hi a_lo a_hi`` (the file's
    KPU*/ALP* with limit checks, +-inf without), the pure-slip peak search ranges ``kappa_range`` and
    ``alpha_range`` (the file's, :data:`DEFAULT_SLIP_RANGE` where open), ``fz0p`` = LFZO FNOMIN (4.E1), VXLOW and
    INFLPRES.
    """

    values: Mapping[str, float]
    limits: bool
    fz0p: float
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
    kappa_range: tuple[float, float]
    alpha_range: tuple[float, float]
    vxlow: float
    inflpres: float
    nompres: float
    input_limits: tuple[float, float, float, float, float]
    fz_min: float
    """FZMIN, the lower load limit of the moment and radius equations (0 where blank: the load is >= 0)."""
    point_constants: tuple[Any, ...]
    """The file coefficients :meth:`terms` reads, then fz0p, cx, cy, ``limits`` and whether the file is MF 5.2
    (FITTYP 6 or 21: SHy with PHY3 instead of (4.E27)'s camber term), in one unpack."""

    @classmethod
    def from_values(cls, values: Mapping[str, float], limits: bool = True) -> MF61Coefficients:
        """Prepared constants of the coefficient set ``values`` (every MF 6.1 key, defaults applied)."""
        k: dict[str, Any] = dict(values)
        inf = math.inf

        def lim(key: str, open_value: float) -> float:
            # a blank (NaN) limit is switched off, as MFeval's comparisons with NaN never clip
            v = float(k[key])
            return open_value if math.isnan(v) else v

        lo_hi = {key: lim(key, -inf if key.endswith("MIN") else inf) for key in _RANGE_KEYS}
        slip = (-inf, inf, -inf, inf)
        if limits:
            slip = (lo_hi["KPUMIN"], lo_hi["KPUMAX"], lo_hi["ALPMIN"], lo_hi["ALPMAX"])

        def search(lo: float, hi: float, which: str) -> tuple[float, float]:
            dlo, dhi = DEFAULT_SLIP_RANGE[which]
            return (lo if math.isfinite(lo) else dlo), (hi if math.isfinite(hi) else dhi)

        fz0p, cx, cy = k["LFZO"] * k["FNOMIN"], k["PCX1"] * k["LCX"], k["PCY1"] * k["LCY"]
        mf52 = k["FITTYP"] in (6.0, 21.0)
        return cls(
            values=MappingProxyType(k),
            limits=bool(limits),
            fz0p=fz0p,
            cx=cx,
            cy=cy,
            **{field: k[key] for field, key in _COMBINED_KEYS.items()},
            k_lo=slip[0],
            k_hi=slip[1],
            a_lo=slip[2],
            a_hi=slip[3],
            kappa_range=search(lo_hi["KPUMIN"], lo_hi["KPUMAX"], "kappa"),
            alpha_range=search(lo_hi["ALPMIN"], lo_hi["ALPMAX"], "alpha"),
            vxlow=k["VXLOW"],
            inflpres=k["INFLPRES"],
            nompres=k["NOMPRES"],
            input_limits=(lo_hi["FZMAX"], lo_hi["CAMMIN"], lo_hi["CAMMAX"], lo_hi["PRESMIN"], lo_hi["PRESMAX"]),
            fz_min=max(lo_hi["FZMIN"], 0.0),
            point_constants=(*(k[name] for name in _POINT_KEYS), fz0p, cx, cy, bool(limits), mf52),
        )

    def clip_inputs(self, fz: Any, gamma: Any, p: Any, ops: Ops = ARRAY) -> tuple[Any, Any, Any]:
        """Load, camber and pressure as the equations use them: Fz < 0 -> 0 always; with the limit checks
        Fz <= FZMAX, camber and pressure clipped to the file's ranges (MFeval ``parseInputs``)."""
        if not self.limits:
            return ops.maximum(fz, 0.0), gamma, p
        fz_max, cam_min, cam_max, p_min, p_max = self.input_limits
        return ops.clip(fz, 0.0, fz_max), ops.clip(gamma, cam_min, cam_max), ops.clip(p, p_min, p_max)

    def increments(self, fz: Any, p: Any) -> tuple[Any, Any]:
        """Normalised load and pressure changes dfz (4.E2a), dpi (4.E2b) (inputs as :meth:`clip_inputs`)."""
        fz0p, nompres = self.fz0p, self.nompres
        return (fz - fz0p) / fz0p, (p - nompres) / nompres

    def point(
        self,
        fz: Any,
        gamma: Any,
        p: Any,
        *,
        gamma_s: Any = None,
        zeta: tuple[Any, Any, Any] | None = None,
        shyp: Any = None,
        red: Any = None,
        lateral_only: bool = False,
        increments: tuple[Any, Any] | None = None,
    ) -> PointCoefficients:
        """The slip-independent terms at load ``fz`` N, camber ``gamma`` rad, pressure ``p`` Pa (arrays, as
        :meth:`clip_inputs` returns them; inputs broadcast), by name.

        ``gamma_s``: the camber of the lateral and combined equations (sin(gamma) with alpha*; default
        ``gamma``, mux always takes the real camber, as MFeval). Turn slip: ``zeta`` = (zeta1, zeta2,
        zeta3) of (4.105), (4.77), (4.79) (None: all 1) and ``shyp`` = SHyp (4.80), which replaces the camber
        term of SHy ((4.E27) with zeta0 = 0, zeta4 = 1 + SHyp - SVyg/Kya'); ``red``: the low-speed reduction
        of SHx, SVx, SHy, SVy (MFeval ``parseInputs``), None for none. ``lateral_only``: only the pure
        lateral terms (Dy, By, Ey, SHy, SVy, muy, Kya, Kyg0, dfz, dpi), the others None (the forward model's
        Fy0 at zero camber). ``increments``: (dfz, dpi) of :meth:`increments` where the caller has them.
        """
        return PointCoefficients._make(
            self.terms(fz, gamma, p, ARRAY, gamma_s, zeta, shyp, red, lateral_only, increments)
        )

    def terms(
        self,
        fz: Any,
        gamma: Any,
        p: Any,
        ops: Ops = ARRAY,
        gamma_s: Any = None,
        zeta: tuple[Any, Any, Any] | None = None,
        shyp: Any = None,
        red: Any = None,
        lateral_only: bool = False,
        increments: tuple[Any, Any] | None = None,
    ) -> tuple[Any, ...]:
        """:meth:`point` as a plain tuple in :class:`PointCoefficients`' order, on arrays (``ops`` = ``ARRAY``)
        or on floats (``ops`` = ``FLOAT``, the per-sample path, where building and indexing a named tuple would
        add a tenth to the call); :mod:`suspension_analysis.tyre.fastmath`.
        """
        (
            PDX1, PDX2, PDX3, PPX1, PPX2, PPX3, PPX4, LMUX, PKX1, PKX2, PKX3, LKX, PHX1, PHX2, LHX, PVX1, PVX2,
            LVX, PEX1, PEX2, PEX3, PEX4, LEX,
            PKY1, PKY2, PKY3, PKY4, PKY5, PKY6, PKY7, PPY1, PPY2, PPY3, PPY4, PPY5, LKY, LKYC, PHY1, PHY2, LHY,
            PVY1, PVY2, PVY3, PVY4, LVY, LMUY, PDY1, PDY2, PDY3, PEY1, PEY2, PEY3, PEY4, PEY5, LEY,
            REX1, REX2, REY1, REY2, RBX1, RBX3, RBY1, RBY4, RHY1, RHY2, RVY1, RVY2, RVY3, PHY3,
            fz0p, cx, cy, limits, mf52,
        ) = self.point_constants  # fmt: skip
        copysign, minimum = ops.copysign, ops.minimum
        gs = gamma if gamma_s is None else gamma_s
        gs2 = gs * gs
        dfz, dpi = self.increments(fz, p) if increments is None else increments
        # the turn-slip factors scale the loads of the peak and shift terms: zeta1 Fz in Fx0, zeta2 Fz in Fy0
        fz1 = fz2 = fz
        if zeta is not None:
            fz1, fz2 = fz * zeta[0], fz * zeta[1]

        # ---------------- pure lateral Fy0 (4.E19-4.E30)
        kya = (
            PKY1
            * fz0p
            * (1.0 + PPY1 * dpi)
            * (1.0 - PKY3 * abs(gs))
            * ops.sin(PKY4 * ops.atan((fz / fz0p) / ((PKY2 + PKY5 * gs2) * (1.0 + PPY2 * dpi))))
            * LKY
        )  # (4.E25)
        if zeta is not None:
            kya = kya * zeta[2]
        kyg0 = fz * (PKY6 + PKY7 * dfz) * (1.0 + PPY5 * dpi) * LKYC  # (4.E30)
        svyg = fz2 * (PVY3 + PVY4 * dfz) * gs * LKYC * LMUY  # (4.E28)
        kya_p = kya + copysign(EPS, kya)  # (4.E39)
        if mf52:
            shy = (PHY1 + PHY2 * dfz) * LHY + PHY3 * gs * LKYC  # MF 5.2 (MF-Tyre equation manual), as MFeval
        elif shyp is None:
            shy = (PHY1 + PHY2 * dfz) * LHY + (kyg0 * gs - svyg) / kya_p  # (4.E27)
        else:
            shy = (PHY1 + PHY2 * dfz) * LHY + shyp - svyg / kya_p  # (4.E27), zeta0 = 0, (4.83-4.84)
        svy = fz2 * (PVY1 + PVY2 * dfz) * LVY * LMUY + svyg  # (4.E29)
        if red is not None:
            shy, svy = shy * red, svy * red
        muy = (PDY1 + PDY2 * dfz) * (1.0 + PPY3 * dpi + PPY4 * dpi * dpi) * (1.0 - PDY3 * gs2) * LMUY  # (4.E23)
        dy = muy * fz2
        # (4.E24) Ey = (PEY1 + PEY2 dfz) (1 + PEY5 g*^2 - (PEY3 + PEY4 g*) sgn(alpha_y)) LEY, per side:
        ey0 = (PEY1 + PEY2 * dfz) * LEY
        ey_even, ey_odd = 1.0 + PEY5 * gs2, PEY3 + PEY4 * gs
        ey_p = ey0 * (ey_even - ey_odd)
        ey_n = ey0 * (ey_even + ey_odd)
        if limits:
            ey_p, ey_n = minimum(ey_p, 1.0), minimum(ey_n, 1.0)
        by = kya / (cy * dy + copysign(EPS, dy))  # (4.E26)
        if lateral_only:
            return (
                None, None, None, None, None, None, dy, by, ey_p, ey_n, shy, svy, None, None, None, None, None,
                None, None, muy, None, kya, kyg0, dfz, dpi,
            )  # fmt: skip

        # ---------------- pure longitudinal Fx0 (4.E9-4.E18)
        mux = (PDX1 + PDX2 * dfz) * (1.0 + PPX3 * dpi + PPX4 * dpi * dpi) * (1.0 - PDX3 * gamma * gamma) * LMUX
        dx = mux * fz1  # (4.E13) with the real camber
        kxk = fz * (PKX1 + PKX2 * dfz) * ops.exp(PKX3 * dfz) * (1.0 + PPX1 * dpi + PPX2 * dpi * dpi) * LKX  # (4.E15)
        bx = kxk / (cx * dx + copysign(EPS, dx))  # (4.E16)
        shx = (PHX1 + PHX2 * dfz) * LHX  # (4.E17)
        svx = fz1 * (PVX1 + PVX2 * dfz) * LVX * LMUX  # (4.E18)
        if red is not None:
            shx, svx = shx * red, svx * red
        ex0 = PEX1 + PEX2 * dfz + PEX3 * dfz * dfz  # (4.E14), its factor (1 - PEX4 sgn(kx)) LEX per side:
        ex_p = ex0 * ((1.0 - PEX4) * LEX)
        ex_n = ex0 * ((1.0 + PEX4) * LEX)

        # ---------------- combined-slip weights (4.E50-4.E67)
        exa = REX1 + REX2 * dfz  # (4.E56)
        eyk = REY1 + REY2 * dfz  # (4.E64)
        if limits:
            ex_p, ex_n, exa, eyk = minimum(ex_p, 1.0), minimum(ex_n, 1.0), minimum(exa, 1.0), minimum(eyk, 1.0)
        return (
            dx,
            bx,
            ex_p,
            ex_n,
            shx,
            svx,
            dy,
            by,
            ey_p,
            ey_n,
            shy,
            svy,
            RBX1 + RBX3 * gs2,
            exa,
            RBY1 + RBY4 * gs2,
            eyk,
            RHY1 + RHY2 * dfz,  # (4.E65)
            muy * fz2 * (RVY1 + RVY2 * dfz + RVY3 * gs),
            mux,
            muy,
            kxk,
            kya,
            kyg0,
            dfz,
            dpi,
        )

    def fast_path(self, kernel: tuple[Any, ...], vx: Any, fz: Any, ops: Ops = ARRAY) -> Any:
        """Where the inverse's Newton kernels apply (bool, or bool array): Vx > VXLOW, Fz > 0, C > 0, every
        E < 1 (the curvature map z - E (z - atan z) is then strictly increasing), |Sv| < |D|, B != 0 and
        every term finite. ``kernel``: the first 18 of :meth:`point` or :meth:`terms`; ``fz`` as
        :meth:`clip_inputs` returns it."""
        dx, bx, ex_p, ex_n, _, svx, dy, by, ey_p, ey_n, _, svy, _, _, _, _, _, _ = kernel
        return ops.all_of((
            abs(svx) < abs(dx),
            abs(svy) < abs(dy),
            bx != 0,
            by != 0,
            ex_p < 1.0,
            ex_n < 1.0,
            ey_p < 1.0,
            ey_n < 1.0,
            ops.isfinite(sum(kernel)),  # a NaN or inf anywhere (inf - inf = NaN)
            vx > self.vxlow,
            fz > 0,
            self.cx > 0,
            self.cy > 0,
        ))
