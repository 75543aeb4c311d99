"""The report's tyre figures: the MF 6.1 curves of each axle's ``.tir`` over the loads the car saw, the
friction ellipse at those loads, and the session's operating points on top.

The loads run from the axle's static corner load up to the session's peak corner load on that axle (the
fused ``fz_*_n`` columns), :data:`LOAD_STEPS` of them. Operating points are each wheel's (slip angle,
Fy), (slip ratio, Fx) and (Fy, Fx) samples, strided, coloured by corner. Slip angles are the results'
convention (``-alpha`` of the MF model, so that a positive slip angle gives a positive Fy); every axis
carries one unit (kN, deg, %, kN/deg or kN/%).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.report.plots.base import (
    Plot,
    PlotSpec,
    Unavailable,
    grid_layout,
    line,
    markers,
    stride,
    titled,
)
from suspension_analysis.report.style import CORNER_COLOURS, CORNER_LABELS, VIRIDIS
from suspension_analysis.tyre import curves

if TYPE_CHECKING:
    from suspension_analysis.report.analysis import SessionAnalysis
    from suspension_analysis.tyre.model import TyreModel

F64 = npt.NDArray[np.float64]

LOAD_STEPS = 5
"""Loads per axle the curves are drawn at, static to the session's peak."""
OPERATING_POINTS = 2_000
"""At most this many operating points per corner and panel (evenly strided)."""


@dataclass(frozen=True)
class TyreUnit:
    """One tyre drawn: the model, its ``.tir`` file, the axle(s) it is fitted to, the corners whose
    operating points go on top and the loads its curves are drawn at (N, increasing)."""

    model: TyreModel
    path: Path
    axles: str
    corners: tuple[str, ...]
    loads_n: F64


def curve_loads(static_n: float, peak_n: float, steps: int = LOAD_STEPS) -> F64:
    """``steps`` loads from ``static_n`` to ``peak_n`` (N), evenly spaced; the static load alone when the
    peak is not above it (or not known)."""
    if not np.isfinite(peak_n) or peak_n <= static_n:
        return np.array([static_n])
    return np.linspace(static_n, peak_n, steps)


def _peak(a: SessionAnalysis, corners: tuple[str, ...]) -> float:
    c = a.columns
    vals = [float(np.nanmax(c[f"fz_{s}_n"])) for s in corners if np.isfinite(c[f"fz_{s}_n"]).any()]
    return max(vals) if vals else float("nan")


def tyre_units(a: SessionAnalysis) -> list[TyreUnit]:
    """The tyres to draw: one when both axles use the same ``.tir`` (all four corners' points, loads from
    the lower static corner load to the session's peak), else front and rear."""
    static = a.vehicle.static_corner_loads_n()
    same = a.tyre_rear is a.tyre_front or a.tyre_paths[0].resolve() == a.tyre_paths[1].resolve()
    if same:
        return [TyreUnit(a.tyre_front, a.tyre_paths[0], "front and rear", CORNER_SUFFIXES,
                         curve_loads(float(static.min()), _peak(a, CORNER_SUFFIXES)))]
    return [
        TyreUnit(a.tyre_front, a.tyre_paths[0], "front", CORNER_SUFFIXES[:2],
                 curve_loads(float(static[:2].mean()), _peak(a, CORNER_SUFFIXES[:2]))),
        TyreUnit(a.tyre_rear, a.tyre_paths[1], "rear", CORNER_SUFFIXES[2:],
                 curve_loads(float(static[2:].mean()), _peak(a, CORNER_SUFFIXES[2:]))),
    ]


def _load_colour(j: int, n: int) -> str:
    return VIRIDIS[0] if n <= 1 else VIRIDIS[round(j * (len(VIRIDIS) - 1) / (n - 1))]


def _load_label(model: TyreModel, fz: float) -> str:
    top = model.fz_range_n[1]
    over = f" (model at FZMAX {top / 1e3:.1f} kN)" if np.isfinite(top) and fz > top else ""
    return f"Fz {fz / 1e3:.1f} kN{over}"


def operating_points(a: SessionAnalysis, corner: str, x: str, y: str) -> tuple[F64, F64]:
    """One corner's finite ``(x, y)`` samples of two results columns, strided to :data:`OPERATING_POINTS`."""
    c = a.columns
    xs, ys = c[x.format(corner)], c[y.format(corner)]
    k = np.flatnonzero(np.isfinite(xs) & np.isfinite(ys))
    k = k[stride(k.size, OPERATING_POINTS)]
    return xs[k], ys[k]


def build_unit(a: SessionAnalysis, unit: TyreUnit) -> Plot:
    """The 2 × 3 grid of one tyre: Fy–α, Fx–κ and the friction ellipse at the loads with the operating
    points; Mz–α at the loads; cornering and longitudinal stiffness against load."""
    m = unit.model
    layout = grid_layout(2, 3, hovermode="closest",
                         title={"text": f"Tyre {unit.path.name} ({unit.axles}): curves at the session's loads"})
    data: list[dict[str, Any]] = []
    n = unit.loads_n.size
    sweep = curves.load_sweep(m, unit.loads_n)
    alpha_deg = -np.degrees(sweep.slip)  # results convention: slip angle = -alpha of the MF model
    kappa = np.linspace(max(m.kappa_range[0], -0.3), min(m.kappa_range[1], 0.3), 201)
    for j, fz in enumerate(unit.loads_n):
        col = _load_colour(j, n)
        name = _load_label(m, float(fz))
        group: dict[str, Any] = {"legendgroup": f"fz{j}"}
        data.append(line(alpha_deg, sweep.fy_n[j] / 1e3, name, col, reduce=False, **group))
        data.append(line(alpha_deg, sweep.mz_nm[j], name, col, reduce=False, xaxis="x4", yaxis="y4",
                         showlegend=False, **group))
        fx = curves.fx_kappa(m, float(fz), kappa, alphas_rad=(0.0,))
        data.append(line(100.0 * kappa, fx.fx_n[0] / 1e3, name, col, reduce=False, xaxis="x2", yaxis="y2",
                         showlegend=False, **group))
        el = curves.friction_ellipse(m, float(fz))
        data.append(line(np.append(el.fy_n, el.fy_n[0]) / 1e3, np.append(el.fx_n, el.fx_n[0]) / 1e3, name, col,
                         reduce=False, xaxis="x3", yaxis="y3", showlegend=False, **group))
    for s in unit.corners:
        col = CORNER_COLOURS[s]
        pts: dict[str, Any] = {"opacity": 0.45, "legendgroup": s}
        sa, fy = operating_points(a, s, "slip_angle_{}_rad", "fy_{}_n")
        data.append(markers(np.degrees(sa), fy / 1e3, f"{CORNER_LABELS[s]} operating points", col, size=3, **pts))
        sr, fx_ = operating_points(a, s, "slip_ratio_{}", "fx_{}_n")
        data.append(markers(100.0 * sr, fx_ / 1e3, CORNER_LABELS[s], col, size=3, xaxis="x2", yaxis="y2",
                            showlegend=False, **pts))
        fy2, fx2 = operating_points(a, s, "fy_{}_n", "fx_{}_n")
        data.append(markers(fy2 / 1e3, fx2 / 1e3, CORNER_LABELS[s], col, size=3, xaxis="x3", yaxis="y3",
                            showlegend=False, **pts))
    st = curves.stiffness_vs_load(m, np.linspace(0.25 * float(unit.loads_n[0]), float(unit.loads_n[-1]), 40))
    data.append(line(st.fz_n / 1e3, np.abs(st.cornering_stiffness_n_per_rad) / 1e3 * np.pi / 180.0,
                     "cornering stiffness", "#333", reduce=False, xaxis="x5", yaxis="y5", showlegend=False))
    data.append(line(st.fz_n / 1e3, st.longitudinal_stiffness_n / 1e3 / 100.0, "longitudinal stiffness", "#333",
                     reduce=False, xaxis="x6", yaxis="y6", showlegend=False))
    titled(layout, xaxis="slip angle α [deg]", yaxis="Fy [kN]", xaxis2="slip ratio κ [%]", yaxis2="Fx [kN]",
           xaxis3="Fy [kN]", yaxis3="Fx [kN]", xaxis4="slip angle α [deg]", yaxis4="Mz [N·m]",
           xaxis5="Fz [kN]", yaxis5="cornering |dFy/dα| [kN/deg]", xaxis6="Fz [kN]",
           yaxis6="longitudinal dFx/dκ [kN/%]")
    layout["yaxis3"]["scaleanchor"] = "x3"  # the ellipse in true proportions
    return Plot(data, layout, height_px=760)


def build_tyres(a: SessionAnalysis) -> list[Plot]:
    """One figure per distinct tyre (:func:`tyre_units`)."""
    units = tyre_units(a)
    if not all(np.isfinite(a.columns[f"fz_{s}_n"]).any() for s in CORNER_SUFFIXES):
        raise Unavailable("no corner loads were estimated")
    return [build_unit(a, u) for u in units]


FIGURES: tuple[PlotSpec, ...] = (
    PlotSpec(
        "tyres",
        "Tyre curves at the session's loads",
        "MF 6.1 curves of each axle's .tir (one figure when both axles use the same file) at loads from the "
        "static corner load to the session's peak corner load, zero camber: pure Fy–α, Fx–κ, the combined-slip "
        "friction ellipse and Mz–α, and the slip stiffnesses against load. Dots: where each tyre worked in the "
        "session (forces the chassis model asks, slips from the inverse model), coloured by corner. Loads "
        "above the file's FZMAX are drawn as the model evaluates them, at FZMAX.",
        build_tyres,
    ),
)
"""This module's figures, in page order."""
