"""Per-sample combined-slip tracking for the live path: the offline inverse, warm-started, four corners.

At 1 kHz the slips of a tyre move little from one sample to the next, so the combined-slip inverse of
:func:`suspension_analysis.tyre.inverse.inverse_combined` (2-D Newton on (kappa, alpha) from the pure-slip
inverses, the envelope point on the force ray for saturated targets) is replaced, sample by sample, by a
Newton iteration on the same MF 6.1 equations started from a prediction (a Newton step from the last
solution for the change of the targets, or the linear extrapolation of the last two solutions, whichever
has been nearer lately): about one force + Jacobian evaluation per corner on smooth input, ~2 with force
noise of 30-100 N, to an error below ~1e-9. Where that cannot be used (no warm start: first sample, a
gap, after wheel lift or a saturated sample; no convergence within ``max_evals`` evaluations; a step
beyond the offline method's step limit, its slip limits reached, a root past a peak) the offline method
itself runs on the corner, on plain floats (:meth:`ScalarMF61.inverse`: pure-slip roots, 12-step Newton,
for a target outside the envelope the fold on its ray, else the 16-step ray bisection; ~0.01-0.1 ms); the
vectorised :func:`~suspension_analysis.tyre.inverse.inverse_combined` (~0.5-2 ms per call) only where the
scalar equations do not apply.

Why plain floats (:class:`ScalarMF61`): numpy costs ~0.5-1 us per operation whatever the array size, and
one evaluation of :func:`suspension_analysis.tyre.mf61.evaluate` on 4 or 12 rows costs ~0.1 ms here
(bench/bench_slip_tracking.py) against a budget of ~150 us for the whole sample. The slip-independent terms
of a corner are the vectorised model's own (:meth:`~suspension_analysis.tyre.coefficients.MF61Coefficients.point`
run on floats, ~3 us); the slip-dependent combined-slip forces with their analytic Jacobian
(:meth:`ScalarMF61.forces_jac`, ~2 us) are the float form of
:func:`suspension_analysis.tyre.kernel.forces_jacobian`. They cover exactly the inverse's fast path (combined
slip, no turn slip, no alpha*, Vx > VXLOW, limit checks as ``Mode.limits``); a point outside it has no
scalar coefficients and goes to the full inverse. ``test_tyre_tracking`` checks the scalar
forces against :meth:`TyreModel.fx_fy` to 1e-9 (relative) over random inputs in and beyond the
``.tir``'s ranges, the Jacobian against differences of it, the peaks against the public pure-slip
inverses, and the tracker against :func:`suspension_analysis.chassis.slip.invert_slip` over simulated
1 kHz sequences to 1e-6 (the slips agree to ~1e-9).

Signs and axes are ISO-W as MF-Tyre (forces, camber); :class:`SlipTracker` reports the slip angle in the
data contract's sign (``-alpha_MF``, as ``invert_slip``), the slip ratio positive in traction. Corner
order fl, fr, rl, rr; front corners use the front model. Plain floats in, plain floats out (tuples of 4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from suspension_analysis.tyre.coefficients import MF61Coefficients
from suspension_analysis.tyre.combined import ENV_FD, ENV_ITERS, ENV_TOL, STEP_LIMIT
from suspension_analysis.tyre.errors import TyreInputError
from suspension_analysis.tyre.fastmath import FLOAT
from suspension_analysis.tyre.inverse import STIFFNESS_FLOOR, inverse_combined
from suspension_analysis.tyre.model import TyreModel
from suspension_analysis.tyre.pure_slip import ZINV_ITERS

_C_START = 100.0  # Newton's error constant C (e_(n+1) = C e_n^2) assumed until the steps have measured it

Coef = tuple[float, ...]
"""The 18 kernel terms of :class:`~suspension_analysis.tyre.coefficients.PointCoefficients` of one point, plain
floats (a plain tuple: indexing and unpacking it is cheaper than a named tuple's)."""


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def _zinv(u: float, e: float, z0: float = 0.0) -> float:
    """z with z - e (z - atan z) = u, e < 1: Newton from z = u (monotone, as
    :func:`suspension_analysis.tyre.pure_slip.zinv`), or from ``z0`` (the previous sample's root) if it has
    the sign of u: one or two steps then."""
    z = z0 if z0 * u > 0 else u
    for _ in range(ZINV_ITERS):
        z2 = z * z
        step = (z - e * (z - math.atan(z)) - u) / (1.0 - e * z2 / (1.0 + z2))
        z -= step
        if not abs(step) > 1e-11 * abs(z):
            break
    return z


def _slope_at_zero(d: float, b: float, c: float, e_p: float, e_n: float, sh: float) -> float:
    """dF/ds of the pure curve D sin(C atan(u(B (s + Sh)))) + Sv at s = 0."""
    e = e_n if sh < 0 else e_p
    z = b * sh
    u = z - e * (z - math.atan(z))
    zz = z * z
    return d * math.cos(c * math.atan(u)) * c / (1.0 + u * u) * (1.0 - e * zz / (1.0 + zz)) * b


class ScalarMF61:
    """MF 6.1 combined-slip Fx, Fy of one tyre model on plain floats, with the analytic Jacobian.

    The equations are those of :func:`suspension_analysis.tyre.mf61.evaluate` with ``forces_only``
    (Pacejka 2012 (4.E1)-(4.E67), MFeval's choices; the slip-independent terms from the tyre's
    :class:`~suspension_analysis.tyre.coefficients.MF61Coefficients`), restricted to the inverse's fast path: mode with
    limit checks (or without: ``limits=False``), no turn slip, no alpha*, Vx > VXLOW (no low-speed
    reduction). Inputs: ``fz`` N, ``gamma`` rad (ISO-W), ``vx`` m/s, ``p`` Pa (0 = the file's INFLPRES),
    ``kappa`` -, ``alpha`` rad (MF sign).
    """

    def __init__(self, model: TyreModel, limits: bool = True) -> None:
        cs: MF61Coefficients = model.coefficients(111 if limits else 211)
        self.prepared = cs
        self.limits = limits
        self.k_lo, self.k_hi, self.a_lo, self.a_hi = cs.k_lo, cs.k_hi, cs.a_lo, cs.a_hi
        self.cx, self.cy = cs.cx, cs.cy
        self.k_rng, self.a_rng = cs.kappa_range, cs.alpha_range  # ranges of the pure-slip peak search
        # u at the interior peaks, C atan(u) = pi/2 (used for C > 1)
        self._u_peak = tuple(math.tan(0.5 * math.pi / c) if c > 1.0 else math.inf for c in (cs.cx, cs.cy))
        # combined-slip constants (4.E50-4.E67) as one tuple: unpacked into locals per evaluation
        self._consts = (
            cs.cx, cs.cy, cs.cxa, cs.shxa, cs.cyk, cs.rbx2, cs.lxal, cs.rby2, cs.rby3, cs.lyka,
            cs.rvy4, cs.rvy5, cs.rvy6, cs.lvyka, cs.k_lo, cs.k_hi, cs.a_lo, cs.a_hi,
        )  # fmt: skip

    def coefficients(self, fz: float, gamma: float, vx: float, p: float) -> Coef | None:
        """The slip-independent terms of one point (:meth:`MF61Coefficients.terms` on floats, the vectorised
        model's equations), or None where the fast equations do not apply (Vx <= VXLOW, Fz <= 0, C <= 0,
        E >= 1, |Sv| >= |D|, B = 0, anything not finite: :meth:`MF61Coefficients.fast_path`)."""
        cs = self.prepared
        if p == 0:
            p = cs.inflpres  # 0 = the file's INFLPRES, as TyreModel.fx_fy
        fz, gamma, p = cs.clip_inputs(fz, gamma, p, FLOAT)
        if not (vx > cs.vxlow and fz > 0):
            return None
        co = cs.terms(fz, gamma, p, FLOAT)[:18]
        return co if cs.fast_path(co, vx, fz, FLOAT) else None

    def forces(self, co: Coef, kappa: float, alpha: float) -> tuple[float, float]:
        """Combined (Fx, Fy), N, at (kappa, alpha) for coefficients ``co``."""
        return self.forces_jac(co, kappa, alpha)[:2]

    def forces_jac(self, co: Coef, kappa: float, alpha: float) -> tuple[float, float, float, float, float, float]:
        """Fx, Fy (N) and dFx/dkappa, dFx/dalpha, dFy/dkappa, dFy/dalpha at (kappa, alpha).

        Slips are clipped to the file's ranges as MF 6.1's limit checks (the force is flat outside:
        derivative 0 at and beyond a limit, as :func:`suspension_analysis.tyre.kernel.forces_jacobian`)."""
        dx, bx, ex_p, ex_n, shx, svx, dy, by, ey_p, ey_n, shy, svy, bxa0, exa, byk0, eyk, shyk, dvyk0 = co
        cx, cy, cxa, shxa, cyk, rbx2, lxal, rby2, rby3, lyka, rvy4, rvy5, rvy6, lvyka, k_lo, k_hi, a_lo, a_hi = (
            self._consts
        )
        atan, sin, cos, sqrt = math.atan, math.sin, math.cos, math.sqrt
        kc = k_lo if kappa < k_lo else (k_hi if kappa > k_hi else kappa)
        ac = a_lo if alpha < a_lo else (a_hi if alpha > a_hi else alpha)
        # MF angle theta = C atan(u), u = z - E (z - atan z), z = B x; d theta/dz = C (1 - E z^2/(1+z^2))/(1+u^2)
        # --- pure Fx0 (4.E9-4.E18)
        x = kc + shx
        e = ex_n if x < 0 else ex_p
        z = bx * x
        u = z - e * (z - atan(z))
        zz = z * z
        th = cx * atan(u)
        dth = cx / (1.0 + u * u) * (1.0 - e * zz / (1.0 + zz))
        fx0 = dx * sin(th) + svx
        dfx0 = dx * cos(th) * dth * bx
        # --- Gxa (4.E51-4.E57): Bxa = (RBX1 + RBX3 g^2) cos(atan(RBX2 kappa)) LXAL
        r = rbx2 * kc
        cak = 1.0 / sqrt(1.0 + r * r)
        bxa = bxa0 * cak * lxal
        xa = ac + shxa
        z = bxa * xa
        u = z - exa * (z - atan(z))
        zz = z * z
        tha = cxa * atan(u)
        dtha = cxa / (1.0 + u * u) * (1.0 - exa * zz / (1.0 + zz))
        sa, ca = sin(tha), cos(tha)
        if shxa != 0.0:
            z = bxa * shxa
            u = z - exa * (z - atan(z))
            zz = z * z
            tha0 = cxa * atan(u)
            dtha0 = cxa / (1.0 + u * u) * (1.0 - exa * zz / (1.0 + zz))
            sa0, ca0 = sin(tha0), cos(tha0)
        else:
            sa0, ca0, dtha0 = 0.0, 1.0, 0.0
        gxa = ca / ca0
        fx = gxa * fx0
        # --- pure Fy0 (4.E19-4.E30)
        x = ac + shy
        e = ey_n if x < 0 else ey_p
        z = by * x
        u = z - e * (z - atan(z))
        zz = z * z
        th = cy * atan(u)
        dth = cy / (1.0 + u * u) * (1.0 - e * zz / (1.0 + zz))
        fy0 = dy * sin(th) + svy
        dfy0 = dy * cos(th) * dth * by
        # --- Gyk (4.E58-4.E66): Byk = (RBY1 + RBY4 g^2) cos(atan(RBY2 (alpha - RBY3))) LYKA
        w = rby2 * (ac - rby3)
        caw = 1.0 / sqrt(1.0 + w * w)
        byk = byk0 * caw * lyka
        xk = kc + shyk
        z = byk * xk
        u = z - eyk * (z - atan(z))
        zz = z * z
        thk = cyk * atan(u)
        dthk = cyk / (1.0 + u * u) * (1.0 - eyk * zz / (1.0 + zz))
        z = byk * shyk
        u = z - eyk * (z - atan(z))
        zz = z * z
        thk0 = cyk * atan(u)
        dthk0 = cyk / (1.0 + u * u) * (1.0 - eyk * zz / (1.0 + zz))
        sk, ck = sin(thk), cos(thk)
        sk0, ck0 = sin(thk0), cos(thk0)
        gyk = ck / ck0
        # --- SVyk (4.E66-4.E67): DVyk cos(atan(RVY4 alpha)) sin(RVY5 atan(RVY6 kappa)) LVYKA
        r = rvy4 * ac
        cav = 1.0 / sqrt(1.0 + r * r)
        dvyk = dvyk0 * cav
        r6 = rvy6 * kc
        rk = rvy5 * atan(r6)
        srk, crk = sin(rk), cos(rk)
        fy = gyk * fy0 + dvyk * srk * lvyka
        # --- Jacobian (chain rule through the slip-dependent B of the weights)
        inside_k = k_lo < kappa < k_hi
        inside_a = a_lo < alpha < a_hi
        if inside_k:
            dbxa = -bxa0 * lxal * cak * cak * cak * rbx2 * rbx2 * kc
            dgxa = (-sa * dtha * xa * ca0 + ca * sa0 * dtha0 * shxa) * dbxa / (ca0 * ca0)
            j11 = dgxa * fx0 + gxa * dfx0
            j21 = -sk * dthk * byk / ck0 * fy0 + dvyk * crk * rvy5 * rvy6 / (1.0 + r6 * r6) * lvyka
        else:
            j11 = j21 = 0.0
        if inside_a:
            j12 = -sa * dtha * bxa / ca0 * fx0
            dbyk = -byk0 * lyka * caw * caw * caw * w * rby2
            dgyk = (-sk * dthk * xk * ck0 + ck * sk0 * dthk0 * shyk) * dbyk / (ck0 * ck0)
            dsv = -dvyk0 * cav * cav * cav * rvy4 * rvy4 * ac * srk * lvyka
            j22 = dgyk * fy0 + gyk * dfy0 + dsv
        else:
            j12 = j22 = 0.0
        return fx, fy, j11, j12, j21, j22

    def zero_slip_stiffness(self, co: Coef) -> tuple[float, float]:
        """(dFx/dkappa, dFy/dalpha) at kappa = alpha = 0: the pure curves' slopes (the combined weights
        are 1 there with zero slope, the SVyk term 0), N and N/rad."""
        dx, bx, ex_p, ex_n, shx, _, dy, by, ey_p, ey_n, shy = co[:11]
        return _slope_at_zero(dx, bx, self.cx, ex_p, ex_n, shx), _slope_at_zero(dy, by, self.cy, ey_p, ey_n, shy)

    def pure_peak(self, co: Coef, which: str, target: float, z0: float = 0.0) -> tuple[float, float, float]:
        """(peak slip, peak force, z of the peak) of the pure-slip curve on the target's side, as
        :meth:`suspension_analysis.tyre.pure_slip.PureCurve.peak` with q = sign(target): interior peak at
        C atan(u) = +-pi/2 (C > 1), F = Sv + q |D|, else (or beyond the range) the range limit, where F is
        evaluated (z 0 then). ``which`` "x" or "y"; ``z0`` a start for the root z (the previous sample's, 0: none)."""
        if which == "x":
            d, b, c, e_p, e_n, sh, sv = co[0], co[1], self.cx, co[2], co[3], co[4], co[5]
            (lo, hi), u_pk = self.k_rng, self._u_peak[0]
        else:
            d, b, c, e_p, e_n, sh, sv = co[6], co[7], self.cy, co[8], co[9], co[10], co[11]
            (lo, hi), u_pk = self.a_rng, self._u_peak[1]
        q = 1.0 if target >= 0 else -1.0
        qd = q * (1.0 if d > 0 else -1.0)
        dirn = qd * (1.0 if b > 0 else -1.0)
        bound = hi if dirn > 0 else lo
        if c > 1.0:
            z_pk = _zinv(qd * u_pk, e_p if dirn > 0 else e_n, z0)
            s_pk = z_pk / b - sh
            if dirn * (s_pk - bound) < 0:
                return s_pk, sv + q * abs(d), z_pk
        x = bound + sh
        e = e_n if x < 0 else e_p
        z = b * x
        return bound, d * math.sin(c * math.atan(z - e * (z - math.atan(z)))) + sv, 0.0

    def pure_root(self, co: Coef, which: str, target: float, s_pk: float, f_pk: float) -> float:
        """Pure-slip slip giving ``target`` on the stable branch (the peak slip ``s_pk`` if the target is
        beyond the peak force ``f_pk`` of :meth:`pure_peak`), as
        :func:`suspension_analysis.tyre.pure_slip.solve_1d` (pure slip): C atan(u) = asin((F - Sv) / D), then
        z(u)."""
        q = 1.0 if target >= 0 else -1.0
        if q * (target - f_pk) > 0:
            return s_pk
        if which == "x":
            d, b, c, e_p, e_n, sh, sv = co[0], co[1], self.cx, co[2], co[3], co[4], co[5]
        else:
            d, b, c, e_p, e_n, sh, sv = co[6], co[7], self.cy, co[8], co[9], co[10], co[11]
        u = math.tan(math.asin(_clip((target - sv) / d, -1.0, 1.0)) / c)
        return _zinv(u, e_n if u * b < 0 else e_p) / b - sh

    def newton_2d(
        self, co: Coef, k: float, a: float, gx: float, gy: float, k_lim: float, a_lim: float, iters: int
    ) -> tuple[float, float, float, float, float]:
        """:func:`suspension_analysis.tyre.combined.newton_2d` for one point: Newton on
        F(kappa, alpha) = (gx, gy), steps limited to 0.05, slips to +-(k_lim, a_lim); stops after a step below 1e-9 or
        ``iters`` steps.
        Returns kappa, alpha, residual |F - g| (N; after a last step below 1e-9 that no limit cut, the
        Newton model's), dFx/dkappa and dFy/dalpha (at the last evaluated point)."""
        small = False
        for it in range(iters + 1):
            fx, fy, j11, j12, j21, j22 = self.forces_jac(co, k, a)
            ex, ey = fx - gx, fy - gy
            if small or it == iters:
                return k, a, math.hypot(ex, ey), j11, j22
            det = j11 * j22 - j12 * j21
            if not abs(det) > 1e-30:
                det = 1e-30
            dk = min(max(-(j22 * ex - j12 * ey) / det, -STEP_LIMIT), STEP_LIMIT)
            da = min(max(-(-j21 * ex + j11 * ey) / det, -STEP_LIMIT), STEP_LIMIT)
            kr, ar = k + dk, a + da
            kn, an = min(max(kr, -k_lim), k_lim), min(max(ar, -a_lim), a_lim)
            small = abs(kn - k) < 1e-9 and abs(an - a) < 1e-9
            if small and kn == kr and an == ar:
                return kn, an, math.hypot(ex + j11 * dk + j12 * da, ey + j21 * dk + j22 * da), j11, j22
            if not (math.isfinite(kn) and math.isfinite(an)):
                raise ArithmeticError("Newton iterate not finite")
            k, a = kn, an
        raise AssertionError("unreachable")  # the loop returns at it == iters

    def envelope(
        self, co: Coef, tx: float, ty: float, k: float, a: float, k_lim: float, a_lim: float
    ) -> tuple[float, float, float, float, float, bool] | None:
        """:func:`suspension_analysis.tyre.combined.envelope_newton` for one point: Newton on
        (n . F, det J) = 0 (n across the ray to the target; dF analytic, d det J by forward differences of step 1e-6),
        steps limited to 0.05, from (k, a); stops after a step below 1e-10 and evaluates once more there. Returns
        kappa, alpha, |F - t| (N), dFx/dkappa, dFy/dalpha and whether the point is a usable envelope point
        (inside the box +-(k_lim, a_lim), at a scale 0 < s < 1 of the target), or None if it does not
        converge in 10 steps."""
        nt = math.hypot(tx, ty)
        nx, ny = -ty / nt, tx / nt
        h = ENV_FD
        small = False
        for it in range(ENV_ITERS + 1):
            fx, fy, j11, j12, j21, j22 = self.forces_jac(co, k, a)
            if small:
                sc = (fx * tx + fy * ty) / (nt * nt)
                good = abs(k) <= k_lim and abs(a) <= a_lim and 0 < sc < 1
                return k, a, math.hypot(fx - tx, fy - ty), j11, j22, good
            if it == ENV_ITERS:
                return None
            det = j11 * j22 - j12 * j21
            _, _, p11, p12, p21, p22 = self.forces_jac(co, k + h, a)
            _, _, q11, q12, q21, q22 = self.forces_jac(co, k, a + h)
            b11 = nx * j11 + ny * j21
            b12 = nx * j12 + ny * j22
            b21 = (p11 * p22 - p12 * p21 - det) / h
            b22 = (q11 * q22 - q12 * q21 - det) / h
            g1 = nx * fx + ny * fy
            dd = b11 * b22 - b12 * b21
            if not abs(dd) > 1e-300:
                dd = 1e-300
            dk = min(max(-(b22 * g1 - b12 * det) / dd, -STEP_LIMIT), STEP_LIMIT)
            da = min(max(-(-b21 * g1 + b11 * det) / dd, -STEP_LIMIT), STEP_LIMIT)
            small = abs(dk) < ENV_TOL and abs(da) < ENV_TOL
            k, a = k + dk, a + da
            if not (math.isfinite(k) and math.isfinite(a)):
                return None
        return None

    def inverse(
        self, co: Coef, tx: float, ty: float, peaks: tuple[float, float, float, float], tol_n: float = 1e-6
    ) -> tuple[float, float, bool, float, float, float]:
        """The offline combined-slip inverse of one point, as
        :func:`suspension_analysis.tyre.inverse.inverse_combined` on its fast path: Newton (12 steps) from the
        pure-slip inverses within 1.5x the pure peak slips; a target it does not reach to ``tol_n`` is outside the
        envelope: its envelope point on the ray by :meth:`envelope` (the fold of F, from the friction-ellipse start),
        or where that finds no fold in the box, 16 bisections of its scale along the ray (Newton of 6 steps from the
        last converged scale, converged = residual <= max(tol_n, 1e-3) N).

        ``peaks``: (spx, fpx, spy, fpy) of :meth:`pure_peak` for the targets. Returns kappa, alpha (MF
        sign), saturated, residual N, dFx/dkappa, dFy/dalpha."""
        spx, fpx, spy, fpy = peaks
        k_lim, a_lim = 1.5 * abs(spx), 1.5 * abs(spy)
        k0 = _clip(self.pure_root(co, "x", tx, spx, fpx), -k_lim, k_lim)
        a0 = _clip(self.pure_root(co, "y", ty, spy, fpy), -a_lim, a_lim)
        k, a, res, j11, j22 = self.newton_2d(co, k0, a0, tx, ty, k_lim, a_lim, 12)
        if res <= tol_n:
            return k, a, False, res, j11, j22
        ue = math.hypot(tx / fpx, ty / fpy)
        env = self.envelope(co, tx, ty, abs(tx / fpx) / ue * spx, abs(ty / fpy) / ue * spy, k_lim, a_lim)
        if env is None:  # no convergence from the ellipse start: again from the 2-D Newton's end
            env = self.envelope(co, tx, ty, k, a, k_lim, a_lim)
        if env is not None and env[5]:
            ke, ae, res, j11, j22, _ = env
            return ke, ae, True, res, j11, j22
        s_lo, s_hi = 0.0, 1.0
        bk, ba = k * 0.5, a * 0.5
        tol = max(tol_n, 1e-3)
        for _ in range(16):
            sc = 0.5 * (s_lo + s_hi)
            kn, an, rn, _, _ = self.newton_2d(co, bk, ba, sc * tx, sc * ty, k_lim, a_lim, 6)
            if rn <= tol:
                s_lo, bk, ba = sc, kn, an
            else:
                s_hi = sc
        fx, fy, j11, _, _, j22 = self.forces_jac(co, bk, ba)
        return bk, ba, True, math.hypot(fx - tx, fy - ty), j11, j22


@dataclass(frozen=True)
class TrackedSlip:
    """Slips of one sample, four corners (tuples of 4 floats; NaN where undefined, as ``invert_slip``).

    Attributes:
        slip_angle_rad: contract sign (positive when the wheel points left of its velocity).
        slip_ratio: positive in traction. slip_angle_std_rad, slip_ratio_std: 1-sigma from the forces'.
        saturated: target beyond the envelope (slips at the envelope). grip_utilisation: friction ellipse.
        residual_n: |F(kappa, alpha) - target| at the last evaluated iterate, N.
        solved_by: per corner "track" (warm-started Newton), "solve" (the offline method on floats),
            "full" (the vectorised inverse) or "" (NaN).
    """

    slip_angle_rad: tuple[float, ...]
    slip_ratio: tuple[float, ...]
    slip_angle_std_rad: tuple[float, ...]
    slip_ratio_std: tuple[float, ...]
    saturated: tuple[bool, ...]
    grip_utilisation: tuple[float, ...]
    residual_n: tuple[float, ...]
    solved_by: tuple[str, ...]


class _CornerState:
    """Warm start of one corner: the last two tracked solutions (MF sign) and their stamps, the inverse
    Jacobian, targets and load of the last one, the starts last predicted by both predictors."""

    __slots__ = ("k1", "a1", "t1", "k2", "a2", "t2", "c", "zx", "zy", "trend", "inv", "tx", "ty", "fz", "pred")

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.t1: int | None = None
        self.t2: int | None = None
        self.k1 = self.a1 = self.k2 = self.a2 = 0.0
        self.c = _C_START
        self.zx = self.zy = 0.0  # the pure peaks' roots z of the last sample (0: none)
        self.trend = 0.0  # running mean of |Newton-predictor error| - |extrapolation error|: > 0 extrapolates
        self.inv: tuple[float, float, float, float] | None = None  # J^-1 at the last solution
        self.tx = self.ty = self.fz = 0.0  # its targets and load
        self.pred: tuple[float, float, float, float] | None = None  # (k, a) starts of both predictors

    def push(self, t: int, k: float, a: float) -> None:
        self.t2, self.k2, self.a2 = self.t1, self.k1, self.a1
        self.t1, self.k1, self.a1 = t, k, a


class SlipTracker:
    """Slip angle and ratio of the four tyres per sample, equal to the offline ``invert_slip``.

    Per corner and sample: inputs outside the validity of ``invert_slip`` (|vx| < ``min_speed_mps``,
    Fz < ``min_load_n``, non-finite force or camber) give NaN and drop the warm start. Otherwise, with a
    warm start (the previous sample of that corner solved and not saturated, at most ``max_gap_s`` ago,
    stamps increasing), Newton on (kappa, alpha) with the analytic Jacobian and the offline limits (slips
    within 1.5x the pure-slip peak slips and inside the file's ranges, steps <= 0.05), started from the
    last solution moved by its inverse Jacobian times the change of the targets (the last targets scaled
    with the load), or, where that has been the better guess lately (smooth input), from the linear
    extrapolation of the last two solutions. It ends when the residual is below ``tol_n`` or the error left
    after a step, ``C s^2`` with Newton's constant C measured from successive steps (quadratic
    convergence), is below ``tol_rad``; the root must lie on the stable side of both peaks (local
    stiffnesses of the zero-slip ones' signs). Otherwise, or if it does not end within ``max_evals``
    evaluations, the corner is solved by the offline method on plain floats (:meth:`ScalarMF61.inverse`,
    "solve"), and where the scalar equations do not apply (Vx <= VXLOW, E >= 1, ...) by
    :func:`~suspension_analysis.tyre.inverse.inverse_combined` ("full": all such corners of an axle in
    one call): exactly the offline solution.

    The standard deviations and utilisation follow ``invert_slip``: std = force std / max(|local
    stiffness|, 5 % of the zero-slip stiffness); utilisation from the pure-slip peaks on the target's
    sides. On tracked corners the local stiffness is the analytic one at the last evaluated iterate
    (within ~sqrt(tol_rad / C) of the root): the std agree with the offline ones to a few 1e-4 relative.

    Args:
        tyre_front, tyre_rear: MF 6.1 models of the axles. pressure_pa: (4,) inflation pressure, Pa.
        min_speed_mps, min_load_n: as ``invert_slip``. tol_n: convergence residual, N (the offline one).
        tol_rad: error (rad, -) accepted on the slips of a tracked corner. max_evals: force+Jacobian
        evaluations per corner before the full inverse. max_gap_s: longest stamp gap a warm start survives.
        extrapolate: allow the extrapolated start (False: always the Newton predictor).

    ``counts``: corners "tracked" (warm-started Newton), "solved" (scalar offline method), "full"
    (vectorised inverse), "undefined" (NaN).
    """

    def __init__(
        self,
        tyre_front: TyreModel,
        tyre_rear: TyreModel,
        pressure_pa: Sequence[float],
        *,
        min_speed_mps: float = 2.0,
        min_load_n: float = 100.0,
        tol_n: float = 1e-6,
        tol_rad: float = 1e-9,
        max_evals: int = 5,
        max_gap_s: float = 0.05,
        extrapolate: bool = True,
    ) -> None:
        p = [float(v) for v in np.asarray(pressure_pa, np.float64).reshape(-1)]
        if len(p) != 4:
            raise TyreInputError(f"pressure_pa must have 4 values (one per corner), got {len(p)}")
        if max_evals < 1 or tol_rad <= 0 or tol_n <= 0 or max_gap_s <= 0:
            raise TyreInputError("max_evals must be >= 1 and tol_rad, tol_n, max_gap_s > 0")
        self.models = (tyre_front, tyre_front, tyre_rear, tyre_rear)
        front, rear = ScalarMF61(tyre_front), ScalarMF61(tyre_rear)
        self.scalar = (front, front, rear, rear)
        self.pressure = tuple(p)
        self.min_speed, self.min_load = float(min_speed_mps), float(min_load_n)
        self.tol_n, self.tol_rad, self.max_evals = float(tol_n), float(tol_rad), int(max_evals)
        self.extrapolate = bool(extrapolate)
        self.max_gap_ns = int(max_gap_s * 1e9)
        self.state = tuple(_CornerState() for _ in range(4))
        self.counts = {"tracked": 0, "solved": 0, "full": 0, "undefined": 0}

    def reset(self) -> None:
        """Forget the warm starts (the next sample is solved by the full inverse)."""
        for s in self.state:
            s.clear()

    def seed(self, stamp_ns: int, slip_ratio: Sequence[float], slip_angle_rad: Sequence[float]) -> None:
        """Warm starts from a solution found elsewhere (e.g. the last row of a vectorised batch): slip
        ratio and contract-sign slip angle per corner; NaN clears that corner's warm start."""
        for s, k, a in zip(self.state, slip_ratio, slip_angle_rad, strict=True):
            if math.isfinite(k) and math.isfinite(a):
                s.clear()
                s.push(int(stamp_ns), float(k), -float(a))
            else:
                s.clear()

    def _newton(
        self, i: int, mf: ScalarMF61, co: Coef, tx: float, ty: float, fz: float, lims: tuple[float, float], t: int
    ) -> tuple[float, float, float, float, float] | None:
        """Warm-started Newton of corner ``i`` at load ``fz``, slips within ``lims`` (|kappa|, |alpha|):
        (kappa, alpha, residual, dFx/dk, dFy/da), or None."""
        k_lim, a_lim = lims
        st = self.state[i]
        if st.t1 is None or not 0 < t - st.t1 <= self.max_gap_ns:
            return None
        # Two guesses of the root. (1) A Newton step from the last solution with its Jacobian for the change
        # of the targets, the last targets scaled with the load first (at fixed slip F ~ Fz to first
        # order): takes out most of the force noise. (2) The linear extrapolation of the last two
        # solutions: better on smooth input. The one that has been nearer lately is used.
        k, a = st.k1, st.a1
        if st.inv is not None and st.fz > 0:
            i11, i12, i21, i22 = st.inv
            r = (fz - st.fz) / st.fz
            dx, dy = tx - st.tx * (1.0 + r), ty - st.ty * (1.0 + r)
            kn, an = k + i11 * dx + i12 * dy, a + i21 * dx + i22 * dy
        else:
            kn, an = k, a
        ke, ae = kn, an
        if self.extrapolate and st.t2 is not None:
            dt1, dt0 = st.t1 - st.t2, t - st.t1
            if 0 < dt0 <= 2 * dt1:  # regular spacing
                f = dt0 / dt1
                ke, ae = k + (st.k1 - st.k2) * f, a + (st.a1 - st.a2) * f
        st.pred = (kn, an, ke, ae)
        k, a = (ke, ae) if st.trend > 0 else (kn, an)
        k_lo, k_hi, a_lo, a_hi = mf.k_lo, mf.k_hi, mf.a_lo, mf.a_hi
        c = st.c
        s_prev = 0.0
        for _ in range(self.max_evals):
            if not (abs(k) <= k_lim and abs(a) <= a_lim and k_lo < k < k_hi and a_lo < a < a_hi):
                return None  # at a limit: the offline method clips (and may saturate) there
            fx, fy, j11, j12, j21, j22 = mf.forces_jac(co, k, a)
            ex, ey = fx - tx, fy - ty
            res = math.hypot(ex, ey)
            if res <= self.tol_n:
                det = j11 * j22 - j12 * j21
                st.inv = (j22 / det, -j12 / det, -j21 / det, j11 / det) if abs(det) > 1e-30 else None
                return k, a, res, j11, j22
            det = j11 * j22 - j12 * j21
            if not abs(det) > 1e-30:
                return None
            st.inv = (j22 / det, -j12 / det, -j21 / det, j11 / det)
            dk = -(j22 * ex - j12 * ey) / det
            da = -(-j21 * ex + j11 * ey) / det
            s = max(abs(dk), abs(da))
            if not s <= STEP_LIMIT:
                return None
            k += dk
            a += da
            if s_prev > 1e-8 and s > 1e-14:  # Newton: e_(n+1) = C e_n^2, the steps measure C
                c = st.c = min(max(s / (s_prev * s_prev), 1.0), 1e8)
            # error after this step ~ C s^2 (quadratic convergence, factor 2 for safety)
            if 2.0 * c * s * s <= self.tol_rad:
                if not (abs(k) <= k_lim and abs(a) <= a_lim and k_lo < k < k_hi and a_lo < a < a_hi):
                    return None
                return k, a, res, j11, j22
            s_prev = s
        return None

    def step(
        self,
        stamp_ns: int,
        fx_n: Sequence[float],
        fy_n: Sequence[float],
        fz_n: Sequence[float],
        gamma_rad: Sequence[float],
        vx_mps: Sequence[float],
        fx_std_n: Sequence[float],
        fy_std_n: Sequence[float],
    ) -> TrackedSlip:
        """Slips of one sample from 4-sequences (corner order) of the ``invert_slip`` inputs: forces in
        the wheel axes N, ISO-W camber rad, contact-point forward speed m/s, forces' 1-sigma N."""
        nan = math.nan
        alpha, kappa, sa, sk, util, res = ([nan] * 4 for _ in range(6))
        sat = [False] * 4
        how = [""] * 4
        todo: list[int] = []
        t = int(stamp_ns)
        for i in range(4):
            tx, ty, fz, g, vx = float(fx_n[i]), float(fy_n[i]), float(fz_n[i]), float(gamma_rad[i]), float(vx_mps[i])
            if not (
                abs(vx) >= self.min_speed
                and fz >= self.min_load
                and math.isfinite(tx)
                and math.isfinite(ty)
                and math.isfinite(g)
            ):
                self.state[i].clear()
                self.counts["undefined"] += 1
                continue
            try:
                r = self._track(i, t, tx, ty, fz, g, vx, float(fx_std_n[i]), float(fy_std_n[i]))
            except (ArithmeticError, ValueError):  # a degenerate point (0 stiffness, ...): the full inverse
                r = None
            if r is None:
                todo.append(i)
                continue
            kappa[i], alpha[i], sk[i], sa[i], util[i], res[i], sat[i], how[i] = r
            self.counts["tracked" if how[i] == "track" else "solved"] += 1
        if todo:
            inputs = (fx_n, fy_n, fz_n, gamma_rad, vx_mps, fx_std_n, fy_std_n)
            self._full(t, todo, inputs, (alpha, kappa, sa, sk, util, res), sat)
            for i in todo:
                how[i] = "full"
        return TrackedSlip(
            tuple(alpha), tuple(kappa), tuple(sa), tuple(sk), tuple(sat), tuple(util), tuple(res), tuple(how)
        )

    def _track(
        self, i: int, t: int, tx: float, ty: float, fz: float, g: float, vx: float, sx: float, sy: float
    ) -> tuple[float, float, float, float, float, float, bool, str] | None:
        """Corner ``i`` by the warm-started Newton or, failing that, the offline method on plain floats:
        (kappa, contract alpha, kappa std, alpha std, utilisation, residual, saturated, "track" or
        "solve"), or None outside the fast equations."""
        mf = self.scalar[i]
        co = mf.coefficients(fz, g, vx, self.pressure[i])
        if co is None:
            return None
        st = self.state[i]
        spx, fpx, st.zx = mf.pure_peak(co, "x", tx, st.zx)
        spy, fpy, st.zy = mf.pure_peak(co, "y", ty, st.zy)
        util = math.hypot(tx / fpx, ty / fpy)
        kk0, ka0 = mf.zero_slip_stiffness(co)
        r = self._newton(i, mf, co, tx, ty, fz, (1.5 * abs(spx), 1.5 * abs(spy)), t)
        if r is not None and not (r[3] * kk0 > 0 and r[4] * ka0 > 0):
            r = None  # past a peak (the unstable branch) or a flat spot: left to the offline method
        if r is not None:
            k, a, res, kk, ka = r
            sat, how = False, "track"
            if st.pred is not None:  # which guess was nearer: running mean of the difference
                kn, an, ke, ae = st.pred
                st.trend += 0.1 * (abs(k - kn) + abs(a - an) - abs(k - ke) - abs(a - ae) - st.trend)
        else:  # the offline method itself, on plain floats
            k, a, sat, res, kk, ka = mf.inverse(co, tx, ty, (spx, fpx, spy, fpy), self.tol_n)
            how = "solve"
            zx, zy = st.zx, st.zy
            st.clear()  # the predictors restart from this solution
            st.zx, st.zy = zx, zy
        sk = sx / max(abs(kk), STIFFNESS_FLOOR * abs(kk0))
        sa = sy / max(abs(ka), STIFFNESS_FLOOR * abs(ka0))
        if sat:
            st.clear()  # a saturated solution is on the envelope: no warm start from it
        else:
            st.tx, st.ty, st.fz = tx, ty, fz
            st.push(t, k, a)
        return k, -a, sk, sa, util, res, sat, how  # MF sign of alpha to the contract's

    def _full(
        self,
        t: int,
        todo: list[int],
        inputs: tuple[Sequence[float], ...],
        out: tuple[list[float], ...],
        sat: list[bool],
    ) -> None:
        """The offline solution of the corners in ``todo`` (vectorised, one call per axle), written in place:
        ``inputs`` are :meth:`step`'s fx, fy, fz, gamma, vx, fx_std, fy_std, ``out`` its alpha, kappa, alpha
        std, kappa std, utilisation, residual lists."""
        fx_n, fy_n, fz_n, gamma_rad, vx_mps, fx_std_n, fy_std_n = inputs
        alpha, kappa, sa, sk, util, res = out
        for axle in ((0, 1), (2, 3)):
            idx = [i for i in todo if i in axle]
            if not idx:
                continue
            model = self.models[idx[0]]
            fx = np.array([float(fx_n[i]) for i in idx])
            fy = np.array([float(fy_n[i]) for i in idx])
            fz = np.array([float(fz_n[i]) for i in idx])
            g = np.array([float(gamma_rad[i]) for i in idx])
            vx = np.array([float(vx_mps[i]) for i in idx])
            p = np.array([self.pressure[i] for i in idx])
            r = inverse_combined(model, fx, fy, fz, g, vx=vx, p=p)
            k_k, k_a = r.floored_stiffness()  # the inverse's own stiffnesses, floored as invert_slip
            with np.errstate(divide="ignore", invalid="ignore"):
                std_a = np.array([float(fy_std_n[i]) for i in idx]) / k_a
                std_k = np.array([float(fx_std_n[i]) for i in idx]) / k_k
            for j, i in enumerate(idx):
                kappa[i], alpha[i] = float(r.kappa[j]), -float(r.alpha_rad[j])
                sat[i], util[i], res[i] = bool(r.saturated[j]), float(r.utilisation[j]), float(r.residual_n[j])
                sa[i], sk[i] = float(std_a[j]), float(std_k[j])
                st = self.state[i]
                st.clear()
                if not sat[i]:  # a saturated solution is on the envelope: no warm start from it
                    st.push(t, kappa[i], -alpha[i])
                self.counts["full"] += 1
