"""1-D inverse of MF 6.1 on the fast path: the slip angle (slip ratio) that gives a target Fy (Fx).

For N points of a :class:`~suspension_analysis.tyre.kernel.CoefficientBlock`, vectorised with masks:

- pure slip (the other slip is 0, so Gyk = 1, SVyk = 0, resp. Gxa = 1): F = D sin(C atan(u)) + Sv with
  u = z - E (z - atan z), z = B (s + Sh) is inverted in closed form. The peak is at C atan(u) = +-pi/2 (if
  C > 1, else or if beyond it the range limit), the root at C atan(u) = asin((F - Sv)/D); only u(z) = u needs
  an iteration (:func:`zinv`), a Newton iteration that is monotone because u(z) is convex (E < 0) or concave
  (0 < E < 1) on each side of 0, started at z = u;
- combined slip (the other slip != 0): the peak by a safeguarded Newton iteration on dF/ds = 0 (analytic
  dF/ds, d2F/ds2 by a difference of it) started at the pure curve's peak, then the root of F = target on
  [zero-force slip, peak] by a safeguarded Newton iteration with analytic dF/ds (bisection where a step would
  leave the bracket).

Signs are handled generally (e.g. PKY1 < 0 makes Fy decrease with alpha). Targets beyond the peak on their
side are saturated: the peak slip is returned and flagged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension_analysis.tyre.coefficients import MF61Coefficients
from suspension_analysis.tyre.fastmath import mf_angle, sin, sincos
from suspension_analysis.tyre.kernel import BoolArray, CoefficientBlock, FloatArray, IntArray, force_jacobian

ZINV_ITERS = 40
"""Bound only: the monotone Newton iteration of :func:`zinv` needs <= 9 steps for E in [-30, 0.999]."""
_NEWTON_ITERS = 60  # bound only of the safeguarded 1-D iterations (bisection fallback halves the bracket)
_FD_STEP = 1e-6  # slip step of the difference quotient d2F/ds2 = (F'(s) - F'(s - h))/h in the peak search


def zinv(u: FloatArray, e: FloatArray) -> FloatArray:
    """z with z - e (z - atan z) = u, for e < 1 (the MF curvature map is then strictly increasing).

    Newton from z = u: on z > 0 the map is convex for e < 0 (u lies right of the root) and concave
    for 0 < e < 1 (u lies left of it), odd in z, so the iteration is monotone and quadratic.
    """
    z = u.copy()
    for _ in range(ZINV_ITERS):
        z2 = z * z
        step = (z - e * (z - np.arctan(z)) - u) / (1.0 - e * z2 / (1.0 + z2))
        z -= step
        if not np.any(np.abs(step) > 1e-11 * np.abs(z)):
            break
    return z


@dataclass(frozen=True)
class PureCurve:
    """One pure-slip curve F(s) = D sin(C atan(u(B (s + Sh)))) + Sv of N points."""

    d: FloatArray
    b: FloatArray
    c: float
    e_p: FloatArray
    e_n: FloatArray
    sh: FloatArray
    sv: FloatArray

    def take(self, i: IntArray) -> PureCurve:
        return PureCurve(self.d[i], self.b[i], self.c, self.e_p[i], self.e_n[i], self.sh[i], self.sv[i])

    def force(self, s: Any) -> Any:
        """F at slip ``s`` (E by the sign of x = s + Sh)."""
        x = s + self.sh
        return self.d * sin(mf_angle(self.b, self.c, np.where(x < 0, self.e_n, self.e_p), x)[0]) + self.sv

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
            z_pk = zinv(u_pk, np.where(dirn > 0, self.e_p, self.e_n))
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
        z = zinv(u, np.where(u * self.b < 0, self.e_n, self.e_p))
        return z / self.b - self.sh


def pure_curve(cs: MF61Coefficients, c: CoefficientBlock, which: str) -> PureCurve:
    if which == "y":
        return PureCurve(c.dy, c.by, cs.cy, c.ey_p, c.ey_n, c.shy, c.svy)
    return PureCurve(c.dx, c.bx, cs.cx, c.ex_p, c.ex_n, c.shx, c.svx)


def solve_1d(
    cs: MF61Coefficients, c: CoefficientBlock, which: str, other: FloatArray, target: FloatArray, lo: float, hi: float
) -> tuple[FloatArray, BoolArray, FloatArray, FloatArray]:
    """Fast 1-D inverse of one block: (slip, saturated, peak force, peak slip) for ``which`` = "x"
    (slip ratio, ``other`` = alpha) or "y" (slip angle, ``other`` = kappa)."""
    kern = pure_curve(cs, c, which)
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
        r = _solve_combined(cs, c.take(ig), kern.take(ig), which, other[ig], target[ig], lo, hi)
        slip[ig], sat[ig], f_pk[ig], s_pk[ig] = r
    return slip, sat, f_pk, s_pk


def _solve_combined(
    cs: MF61Coefficients,
    c: CoefficientBlock,
    kern: PureCurve,
    which: str,
    other: FloatArray,
    target: FloatArray,
    lo: float,
    hi: float,
) -> tuple[FloatArray, BoolArray, FloatArray, FloatArray]:
    """1-D inverse under combined slip (Gyk, SVyk resp. Gxa vary with the slip): safeguarded Newton."""

    def f(cc: CoefficientBlock, o: FloatArray, s: FloatArray, deriv: bool) -> tuple[Any, Any]:
        # the force and its derivative along its own slip (the other slip held)
        if which == "y":
            fy, _, dfy_da = force_jacobian(cs, cc, o, s, "y")
            return fy, dfy_da
        fx, dfx_dk, _ = force_jacobian(cs, cc, s, o, "x")
        return fx, dfx_dk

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



def zero_slip_stiffness(cs: MF61Coefficients, c: CoefficientBlock) -> tuple[FloatArray, FloatArray]:
    """dFx/dkappa and dFy/dalpha at kappa = alpha = 0 (N/-, N/rad): there Gxa = Gyk = 1 with zero
    slip derivatives and SVyk = 0, so they are the pure-slip slopes D cos(theta) d theta/dx B."""
    out = []
    for kern in (pure_curve(cs, c, "x"), pure_curve(cs, c, "y")):
        x = 0.0 + kern.sh
        th, dz = mf_angle(kern.b, kern.c, np.where(x < 0, kern.e_n, kern.e_p), x)
        out.append(kern.d * sincos(th)[1] * dz * kern.b)
    return out[0], out[1]


