"""Characteristic curves and numbers of a tyre, as arrays for the report to draw (no plotting here).

Every function returns a small frozen dataclass of numpy arrays whose field names carry the units.
Sweeps are evaluated with the steady-state model in one vectorised call (family x points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suspension_analysis.tyre.inverse import inverse_combined, inverse_lateral, inverse_longitudinal
from suspension_analysis.tyre.mf61 import ArrayLike, FloatArray, Mode
from suspension_analysis.tyre.model import DEFAULT_MODE, TyreModel


@dataclass(frozen=True)
class SlipSweep:
    """Forces and moment along a slip sweep, for a family of curves.

    ``slip`` (M,) is kappa (-) or alpha (rad) as named by ``slip_name``; ``family`` (K,) holds the value
    of the parameter that differs between curves (``family_name``: ``alpha_rad``, ``kappa`` or ``fz_n``);
    ``fx_n``, ``fy_n``, ``mz_nm`` are (K, M).
    """

    slip_name: str
    slip: FloatArray
    family_name: str
    family: FloatArray
    fx_n: FloatArray
    fy_n: FloatArray
    mz_nm: FloatArray


@dataclass(frozen=True)
class PeakTable:
    """Peak forces and the slip at the peak against load (all (L,)), signed, pure slip.

    ``*_pos``/``*_neg`` are the positive and negative force peaks (with PKY1 < 0 the positive Fy peak
    is at negative alpha).
    """

    fz_n: FloatArray
    fx_peak_pos_n: FloatArray
    kappa_at_fx_peak_pos: FloatArray
    fx_peak_neg_n: FloatArray
    kappa_at_fx_peak_neg: FloatArray
    fy_peak_pos_n: FloatArray
    alpha_at_fy_peak_pos_rad: FloatArray
    fy_peak_neg_n: FloatArray
    alpha_at_fy_peak_neg_rad: FloatArray
    mux_peak: FloatArray
    """max |Fx| / Fz."""
    muy_peak: FloatArray
    """max |Fy| / Fz."""


@dataclass(frozen=True)
class StiffnessCurve:
    """Slip stiffnesses at zero slip against load (all (L,)).

    ``cornering_stiffness_n_per_rad`` is dFy/dalpha (signed, as the file), ``longitudinal_stiffness_n``
    dFx/dkappa, ``camber_stiffness_n_per_rad`` dFy/dgamma (central differences of the full model).
    """

    fz_n: FloatArray
    cornering_stiffness_n_per_rad: FloatArray
    longitudinal_stiffness_n: FloatArray
    camber_stiffness_n_per_rad: FloatArray


@dataclass(frozen=True)
class FrictionEllipse:
    """Combined-slip force envelope at one load: the largest force along each direction (K,)."""

    fz_n: float
    direction_rad: FloatArray
    fx_n: FloatArray
    fy_n: FloatArray
    kappa: FloatArray
    alpha_rad: FloatArray


def _sweep(
    model: TyreModel,
    fz: ArrayLike,
    kappa: ArrayLike,
    alpha: ArrayLike,
    gamma: ArrayLike,
    vx: ArrayLike | None,
    p: ArrayLike | None,
    mode: int | Mode,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    out = model.steady_state(fz, kappa, alpha, gamma, 0.0, vx, p, mode)
    return out.fx_n, out.fy_n, out.mz_nm


def fx_kappa(
    model: TyreModel,
    fz_n: float,
    kappa: ArrayLike | None = None,
    alphas_rad: ArrayLike = (0.0, 0.035, 0.07),
    gamma_rad: float = 0.0,
    vx_mps: float | None = None,
    p_pa: float | None = None,
    mode: int | Mode = DEFAULT_MODE,
) -> SlipSweep:
    """Fx–kappa curves: pure (alpha = 0) and combined (each further alpha of ``alphas_rad``)."""
    k = np.linspace(*model.kappa_range, 201) if kappa is None else np.asarray(kappa, float)
    k = np.clip(k, -1.0, 1.0) if kappa is None else k
    fam = np.asarray(alphas_rad, float)
    fx, fy, mz = _sweep(model, fz_n, k[None, :], fam[:, None], gamma_rad, vx_mps, p_pa, mode)
    return SlipSweep("kappa", k, "alpha_rad", fam, fx, fy, mz)


def fy_alpha(
    model: TyreModel,
    fz_n: float,
    alpha_rad: ArrayLike | None = None,
    kappas: ArrayLike = (0.0, 0.05, -0.05),
    gamma_rad: float = 0.0,
    vx_mps: float | None = None,
    p_pa: float | None = None,
    mode: int | Mode = DEFAULT_MODE,
) -> SlipSweep:
    """Fy–alpha (and Mz–alpha) curves: pure (kappa = 0) and combined (each further kappa)."""
    lo, hi = model.alpha_range_rad
    a = np.linspace(max(lo, -0.35), min(hi, 0.35), 201) if alpha_rad is None else np.asarray(alpha_rad, float)
    fam = np.asarray(kappas, float)
    fx, fy, mz = _sweep(model, fz_n, fam[:, None], a[None, :], gamma_rad, vx_mps, p_pa, mode)
    return SlipSweep("alpha_rad", a, "kappa", fam, fx, fy, mz)


def mz_alpha(
    model: TyreModel,
    fz_n: float,
    alpha_rad: ArrayLike | None = None,
    kappas: ArrayLike = (0.0, 0.05, -0.05),
    gamma_rad: float = 0.0,
    vx_mps: float | None = None,
    p_pa: float | None = None,
    mode: int | Mode = DEFAULT_MODE,
) -> SlipSweep:
    """Mz–alpha curves (same sweep as :func:`fy_alpha`, read ``mz_nm``)."""
    return fy_alpha(model, fz_n, alpha_rad, kappas, gamma_rad, vx_mps, p_pa, mode)


def load_sweep(
    model: TyreModel,
    fz_n: ArrayLike | None = None,
    alpha_rad: ArrayLike | None = None,
    kappa: float = 0.0,
    gamma_rad: float = 0.0,
    vx_mps: float | None = None,
    p_pa: float | None = None,
    mode: int | Mode = DEFAULT_MODE,
) -> SlipSweep:
    """Fy–alpha curves for a family of loads (default 0.25..2 x FNOMIN, capped at FZMAX)."""
    fz = _loads(model, fz_n, 8)
    lo, hi = model.alpha_range_rad
    a = np.linspace(max(lo, -0.35), min(hi, 0.35), 201) if alpha_rad is None else np.asarray(alpha_rad, float)
    fx, fy, mz = _sweep(model, fz[:, None], kappa, a[None, :], gamma_rad, vx_mps, p_pa, mode)
    return SlipSweep("alpha_rad", a, "fz_n", fz, fx, fy, mz)


def _loads(model: TyreModel, fz_n: ArrayLike | None, n: int) -> FloatArray:
    if fz_n is not None:
        return np.atleast_1d(np.asarray(fz_n, float))
    return (
        np.linspace(0.25, 2.0, n) * model.fz_nominal_n
        if not np.isfinite(model.fz_range_n[1])
        else np.linspace(0.25 * model.fz_nominal_n, min(2.0 * model.fz_nominal_n, model.fz_range_n[1]), n)
    )


def peaks_vs_load(
    model: TyreModel,
    fz_n: ArrayLike | None = None,
    gamma_rad: float = 0.0,
    vx_mps: float | None = None,
    p_pa: float | None = None,
    mode: int | Mode = DEFAULT_MODE,
) -> PeakTable:
    """Pure-slip peak forces and the slip at the peak for each load (inverse model, saturated targets)."""
    fz = _loads(model, fz_n, 15)
    big = 1e3 * np.maximum(fz, 1.0)
    xp = inverse_longitudinal(model, big, fz, gamma_rad, vx_mps, p_pa, 0.0, mode)
    xn = inverse_longitudinal(model, -big, fz, gamma_rad, vx_mps, p_pa, 0.0, mode)
    yp = inverse_lateral(model, big, fz, gamma_rad, vx_mps, p_pa, 0.0, mode)
    yn = inverse_lateral(model, -big, fz, gamma_rad, vx_mps, p_pa, 0.0, mode)
    with np.errstate(divide="ignore", invalid="ignore"):
        mux = np.maximum(np.abs(xp.peak_force_n), np.abs(xn.peak_force_n)) / fz
        muy = np.maximum(np.abs(yp.peak_force_n), np.abs(yn.peak_force_n)) / fz
    return PeakTable(
        fz,
        xp.peak_force_n,
        xp.peak_slip,
        xn.peak_force_n,
        xn.peak_slip,
        yp.peak_force_n,
        yp.peak_slip,
        yn.peak_force_n,
        yn.peak_slip,
        mux,
        muy,
    )


def stiffness_vs_load(
    model: TyreModel,
    fz_n: ArrayLike | None = None,
    gamma_rad: float = 0.0,
    vx_mps: float | None = None,
    p_pa: float | None = None,
    mode: int | Mode = DEFAULT_MODE,
) -> StiffnessCurve:
    """Cornering, longitudinal and camber stiffness at zero slip against load (central differences)."""
    fz = _loads(model, fz_n, 30)
    h = 1e-6
    d = np.array([-h, h])[:, None]
    _, fy_a = model.fx_fy(fz[None, :], 0.0, d, gamma_rad, vx_mps, p_pa, mode=mode)
    fx_k, _ = model.fx_fy(fz[None, :], d, 0.0, gamma_rad, vx_mps, p_pa, mode=mode)
    _, fy_g = model.fx_fy(fz[None, :], 0.0, 0.0, gamma_rad + d, vx_mps, p_pa, mode=mode)
    return StiffnessCurve(
        fz, (fy_a[1] - fy_a[0]) / (2 * h), (fx_k[1] - fx_k[0]) / (2 * h), (fy_g[1] - fy_g[0]) / (2 * h)
    )


def friction_ellipse(
    model: TyreModel,
    fz_n: float,
    n_directions: int = 72,
    gamma_rad: float = 0.0,
    vx_mps: float | None = None,
    p_pa: float | None = None,
    mode: int | Mode = DEFAULT_MODE,
) -> FrictionEllipse:
    """Combined-slip envelope: for each direction, the force reached when a target far beyond the
    tyre's capability in that direction saturates the combined inverse."""
    ang = np.linspace(-np.pi, np.pi, n_directions, endpoint=False)
    far = 5.0 * fz_n
    r = inverse_combined(model, far * np.cos(ang), far * np.sin(ang), fz_n, gamma_rad, vx_mps, p_pa, mode)
    fx, fy = model.fx_fy(fz_n, r.kappa, r.alpha_rad, gamma_rad, vx_mps, p_pa, mode=mode)
    return FrictionEllipse(float(fz_n), ang, fx, fy, r.kappa, r.alpha_rad)
