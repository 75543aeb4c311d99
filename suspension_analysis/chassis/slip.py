"""Tyre slip per corner from the inverse Magic Formula, and the kinematic rear slip cross-check.

Sign of the slip angle reported here (results columns, ``TyreSlip``): the data contract's "positive when
the wheel points left of its velocity", ``alpha = -atan(V_cy / |V_cx|)`` with the contact point's velocity
in the wheel axes; the simulator's truth uses the same. The MF 6.1 equations (and MFeval) use the opposite
sign, ``alpha_MF = atan(V_cy / |V_cx|)`` (a positive ``alpha_MF`` gives a negative Fy), so the inverse
model's angle is negated once, here, at the boundary. Forces and camber are ISO-W as MF-Tyre; the slip
ratio is positive in traction in both. Corner order fl, fr, rl, rr.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, same_length
from suspension_analysis.tyre.inverse import inverse_combined
from suspension_analysis.tyre.model import TyreModel

SLIP_CHUNK_ROWS = 65536
"""Rows inverted at a time by :func:`invert_slip` (bounds its working memory, not its results)."""

TOE_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
"""Toe-in (positive) turns a left wheel clockwise (negative yaw) and a right wheel counter-clockwise."""


@dataclass
class TyreSlip:
    """Slip of the four tyres, each (N, 4).

    Attributes:
        slip_angle_rad, slip_ratio: the inverse model's slips (NaN where undefined: too slow or unloaded).
        slip_angle_std_rad, slip_ratio_std: 1-sigma from the force 1-sigma through the local stiffness.
        saturated: the requested force is beyond the tyre's envelope (slips at the envelope).
        grip_utilisation: friction-ellipse measure of |(Fx, Fy)| against the peaks at that load.
        residual_n: |F(kappa, alpha) - target| of the inversion, N.
    """

    slip_angle_rad: F64
    slip_ratio: F64
    slip_angle_std_rad: F64
    slip_ratio_std: F64
    saturated: npt.NDArray[np.bool_]
    grip_utilisation: F64
    residual_n: F64


def invert_slip(
    tyre_front: TyreModel,
    tyre_rear: TyreModel,
    fx_n: npt.ArrayLike,
    fy_n: npt.ArrayLike,
    fz_n: npt.ArrayLike,
    gamma_rad: npt.ArrayLike,
    vx_mps: npt.ArrayLike,
    pressure_pa: npt.ArrayLike,
    fx_std_n: npt.ArrayLike | None = None,
    fy_std_n: npt.ArrayLike | None = None,
    min_speed_mps: float = 2.0,
    min_load_n: float = 100.0,
) -> TyreSlip:
    """Slip angle and ratio giving each tyre its estimated (Fx, Fy) at its Fz, camber, speed, pressure.

    One vectorised :func:`suspension_analysis.tyre.inverse.inverse_combined` call per axle, or one for all
    four corners when both axles have the same tyre coefficients (stable branch,
    saturated targets put at the envelope and flagged). The standard deviations follow the force ones
    through the local stiffnesses ``dFy/dalpha``, ``dFx/dkappa`` at the solution (analytic, from the
    inverse), floored at 5 % of the zero-slip stiffness so that a saturated tyre gets a large but finite
    value.

    Args:
        tyre_front, tyre_rear: MF 6.1 models per axle.
        fx_n, fy_n, fz_n: (N, 4) forces in the wheel axes, N. gamma_rad: (N, 4) ISO-W inclination, rad.
        vx_mps: (N, 4) forward speed of each contact point, m/s. pressure_pa: (4,) inflation pressure, Pa.
        fx_std_n, fy_std_n: optional (N, 4) 1-sigma of the forces, N (default 0: std 0).
        min_speed_mps, min_load_n: below these the slips are NaN (undefined or meaningless).
    """
    fx = as_array("fx_n", fx_n, (None, 4))
    fy = as_array("fy_n", fy_n, (None, 4))
    fz = as_array("fz_n", fz_n, (None, 4))
    gam = as_array("gamma_rad", gamma_rad, (None, 4))
    vx = as_array("vx_mps", vx_mps, (None, 4))
    n = same_length(fx_n=fx, fy_n=fy, fz_n=fz, gamma_rad=gam, vx_mps=vx)
    p = as_array("pressure_pa", pressure_pa, (4,))
    sx = np.zeros((n, 4)) if fx_std_n is None else as_array("fx_std_n", fx_std_n, (n, 4))
    sy = np.zeros((n, 4)) if fy_std_n is None else as_array("fy_std_n", fy_std_n, (n, 4))
    out = {k: np.full((n, 4), np.nan) for k in ("alpha", "kappa", "sa", "sk", "util", "res")}
    sat = np.zeros((n, 4), bool)
    # Rows in chunks: every row is solved on its own, so this changes no result, and the solver's
    # per-point arrays (~0.6 kB a row) stay bounded on a long session.
    for r0 in range(0, n, SLIP_CHUNK_ROWS):
        rows = slice(r0, min(r0 + SLIP_CHUNK_ROWS, n))
        _invert_rows(
            tyre_front, tyre_rear, fx[rows], fy[rows], fz[rows], gam[rows], vx[rows], p, sx[rows], sy[rows],
            min_speed_mps, min_load_n, {k: v[rows] for k, v in out.items()}, sat[rows],
        )
    return TyreSlip(out["alpha"], out["kappa"], out["sa"], out["sk"], sat, out["util"], out["res"])


def _invert_rows(
    tyre_front: TyreModel,
    tyre_rear: TyreModel,
    fx: F64,
    fy: F64,
    fz: F64,
    gam: F64,
    vx: F64,
    p: F64,
    sx: F64,
    sy: F64,
    min_speed_mps: float,
    min_load_n: float,
    out: dict[str, F64],
    sat: npt.NDArray[np.bool_],
) -> None:
    """:func:`invert_slip` on a chunk of rows, written into the views ``out`` and ``sat``."""
    n = fx.shape[0]
    ok = (
        (np.abs(vx) >= min_speed_mps)
        & (fz >= min_load_n)
        & np.isfinite(fx)
        & np.isfinite(fy)
        & np.isfinite(gam)
    )
    groups: tuple[tuple[tuple[int, int], TyreModel], ...]
    if tyre_front is tyre_rear or tyre_front.params.values == tyre_rear.params.values:
        groups = (((0, 4), tyre_front),)  # one tyre on both axles: one call (its fixed costs once)
    else:
        groups = (((0, 2), tyre_front), ((2, 4), tyre_rear))  # per axle
    for (c0, c1), model in groups:  # one or two groups of columns
        sl, width = slice(c0, c1), c1 - c0
        m = ok[:, sl]
        if not m.any():
            continue
        args = [a[:, sl][m] for a in (fx, fy, fz, gam, vx)]
        pp = np.broadcast_to(p[sl], (n, width))[m]
        r = inverse_combined(model, args[0], args[1], args[2], args[3], vx=args[4], p=pp)
        k_k, k_a = r.floored_stiffness()  # local stiffnesses at the solution, floored
        # scatter into the group's columns (views of the NaN / False prefilled outputs) through the mask:
        # a boolean index takes and puts in the same row-major order
        for key, val in (
            ("alpha", -r.alpha_rad),  # MF sign to the contract's (see the module docstring)
            ("kappa", r.kappa),
            ("util", r.utilisation),
            ("res", r.residual_n),
            ("sa", sy[:, sl][m] / k_a),
            ("sk", sx[:, sl][m] / k_k),
        ):
            out[key][:, sl][m] = val
        sat[:, sl][m] = r.saturated
        del r, args, k_a, k_k  # free this group's arrays before the next one is solved


def kinematic_slip_angle(
    wheel_velocity_body_mps: npt.ArrayLike, toe_rad: npt.ArrayLike, steer_rad: npt.ArrayLike | None = None
) -> F64:
    """(N, 4) slip angle from the contact points' velocities, rad (``-atan(V_cy / |V_cx|)``, wheel axes).

    The wheel plane of corner ``i`` is turned from the body x axis by ``TOE_SIGN_i * toe_i`` (+ steer);
    without a steering channel only the rear (unsteered) values are meaningful.

    Args:
        wheel_velocity_body_mps: (N, 4, 3) contact-point velocities in body axes (``v + omega x r``), m/s.
        toe_rad: (4,) static toe, positive toe-in. steer_rad: optional (N, 4) road-wheel steer angle, rad.
    """
    v = as_array("wheel_velocity_body_mps", wheel_velocity_body_mps, (None, 4, 3))
    toe = as_array("toe_rad", toe_rad, (4,))
    delta: F64 = TOE_SIGN * toe  # (4,): without steer the wheel planes are fixed, cos/sin once per corner
    if steer_rad is not None:
        delta = delta + as_array("steer_rad", steer_rad, (v.shape[0], 4))
    c, s = np.cos(delta), np.sin(delta)
    vx_w = c * v[:, :, 0] + s * v[:, :, 1]
    vy_w = -s * v[:, :, 0] + c * v[:, :, 1]
    return np.asarray(-np.arctan2(vy_w, np.abs(vx_w)))


@dataclass
class SlipCheck:
    """Inverse-model minus kinematic slip angle on the rear axle.

    Attributes:
        difference_rad: (N, 2) rear-left, rear-right difference, rad (NaN where either is NaN).
        rms_rad, mean_rad: (2,) RMS and mean of the difference over the valid samples, rad.
    """

    difference_rad: F64
    rms_rad: F64
    mean_rad: F64


def rear_slip_check(slip_angle_rad: npt.ArrayLike, kinematic_rad: npt.ArrayLike) -> SlipCheck:
    """Compare the inverse-model rear slip angles with the kinematic ones, both (N, 4)."""
    a = as_array("slip_angle_rad", slip_angle_rad, (None, 4))[:, 2:]
    k = as_array("kinematic_rad", kinematic_rad, (None, 4))[:, 2:]
    d = a - k
    with np.errstate(invalid="ignore"):
        rms = np.sqrt(np.nanmean(np.square(d), axis=0)) if np.isfinite(d).any() else np.full(2, np.nan)
        mean = np.nanmean(d, axis=0) if np.isfinite(d).any() else np.full(2, np.nan)
    return SlipCheck(d, np.asarray(rms), np.asarray(mean))
