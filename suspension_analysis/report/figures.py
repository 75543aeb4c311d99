"""The report's figures, drawn with matplotlib (Agg, no display) from a :class:`SessionAnalysis`.

Curves and numbers come from the models (``tyre.curves``, the pipeline's results); this module only
draws. Every figure function takes the analysis and returns a :class:`matplotlib.figure.Figure`, or
raises :class:`Unavailable` with the reason when the bag lacks what it needs (the page then says so).
Colours are fixed across the page: one per corner (:data:`CORNER_COLOURS`, colour-blind safe
Okabe-Ito), one per balance state (:data:`BALANCE_COLOURS`), laps in viridis order.
"""

from __future__ import annotations

import base64
import io
import multiprocessing
import os
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display on a trackside laptop's batch run or in CI

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from suspension_analysis import CORNER_SUFFIXES, CORNERS  # noqa: E402
from suspension_analysis.chassis.balance import BALANCE_OVERSTEER, BALANCE_UNDERSTEER  # noqa: E402
from suspension_analysis.report.analysis import SessionAnalysis  # noqa: E402
from suspension_analysis.report.style import BALANCE_COLOURS, CORNER_COLOURS  # noqa: E402
from suspension_analysis.tyre import curves  # noqa: E402
from suspension_analysis.tyre.model import TyreModel  # noqa: E402

F64 = npt.NDArray[np.float64]

CORNER_LABELS: dict[str, str] = {
    s: n.replace("_", " ") for s, n in zip(CORNER_SUFFIXES, CORNERS, strict=True)
}
G = 9.80665
MAX_SCATTER = 20_000
"""Scatter plots draw at most this many points (evenly strided) to keep rendering fast."""
DPI = 90


class Unavailable(Exception):
    """A figure cannot be drawn from this bag; the message says why (shown in its place)."""


@dataclass(frozen=True)
class FigureSpec:
    """One figure of the page: anchor id, title, caption and the function drawing it."""

    key: str
    title: str
    caption: str
    draw: Callable[[SessionAnalysis], Figure]


MAX_LINE_POINTS = 2_000
"""Time-series lines are reduced to at most about this many points per line before drawing."""


def _envelope(x: F64, y: F64, limit: int = MAX_LINE_POINTS) -> tuple[F64, F64]:
    """``(x, y)`` reduced for drawing: the minimum and maximum of each of ``limit // 2`` buckets.

    A figure a few hundred pixels wide cannot show more; keeping each bucket's extremes (in time
    order) keeps every peak a race engineer looks for, where plain striding would lose them.
    Drawing 40k-point lines is what made the page take many seconds to render.
    """
    x = np.asarray(x)
    y = np.asarray(y)
    n = len(y)
    if n <= limit:
        return x, y
    buckets = limit // 2
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    width = int(np.max(np.diff(edges)))
    idx = np.minimum(edges[:-1, None] + np.arange(width)[None, :], edges[1:, None] - 1)
    block = y[idx]
    finite = np.isfinite(block)
    lo = np.where(finite, block, np.inf).argmin(axis=1)
    hi = np.where(finite, block, -np.inf).argmax(axis=1)
    rows = np.arange(buckets)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    pick = np.stack([idx[rows, first], idx[rows, second]], axis=1).ravel()
    return x[pick], y[pick]


def _plot(ax: plt.Axes, x: F64, y: F64, *args: Any, **kwargs: Any) -> None:
    """``ax.plot`` of a time series through :func:`_envelope`."""
    xs, ys = _envelope(x, y)
    ax.plot(xs, ys, *args, **kwargs)


MAX_TRACK_SEGMENTS = 20_000
"""The coloured track map draws at most this many segments."""
MAX_GPS_DOTS = 5_000
"""Raw GPS fixes drawn per axes of the kinematics figure (evenly strided)."""


def _stride(n: int, limit: int = MAX_SCATTER) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / limit))))


def _corner_lines(ax: plt.Axes, t: F64, cols: dict[str, F64], pattern: str, scale: float = 1.0) -> None:
    for s in CORNER_SUFFIXES:
        _plot(ax, t, cols[pattern.format(s)] * scale, color=CORNER_COLOURS[s], lw=0.8, label=CORNER_LABELS[s])


def _lap_marks(ax: plt.Axes, a: SessionAnalysis) -> None:
    """Thin vertical lines at the lap boundaries of a time axis."""
    for lap in a.laps:
        ax.axvline(lap.end_s, color="0.6", lw=0.6, ls=":")


@dataclass(frozen=True)
class Margins:
    """Fixed figure margins and gaps between axes, inches (a layout without a layout engine).

    matplotlib's constrained layout measures every tick label and title twice before the real draw
    (about a third of a figure's rendering time); the grid figures below have known text around
    their axes, so their margins are fixed instead. ``hspace``/``wspace``: gap between rows/columns.
    """

    left: float = 0.8
    right: float = 0.15
    bottom: float = 0.5
    top: float = 0.3
    hspace: float = 0.15
    wspace: float = 0.7


def _new(
    rows: int,
    cols: int,
    w: float = 11.0,
    h: float = 3.0,
    sharex: bool = False,
    margins: Margins | None = None,
) -> tuple[Figure, np.ndarray]:
    """A figure of ``rows`` x ``cols`` axes (always a 2-D array), ``w`` wide and ``h`` per row, inches;
    laid out by constrained layout, or with fixed ``margins``."""
    height = h * rows
    if margins is None:
        return plt.subplots(  # type: ignore[no-any-return]
            rows, cols, figsize=(w, height), squeeze=False, constrained_layout=True, sharex=sharex
        )
    m = margins
    axes_h = (height - m.top - m.bottom - (rows - 1) * m.hspace) / rows
    axes_w = (w - m.left - m.right - (cols - 1) * m.wspace) / cols
    fig, axes = plt.subplots(rows, cols, figsize=(w, height), squeeze=False, sharex=sharex)
    fig.subplots_adjust(
        left=m.left / w,
        right=1.0 - m.right / w,
        bottom=m.bottom / height,
        top=1.0 - m.top / height,
        hspace=m.hspace / axes_h,
        wspace=m.wspace / axes_w,
    )
    return fig, axes


def _suptitle(fig: Figure, text: str, fontsize: float = 10.0) -> None:
    """A figure title in the top margin of a fixed layout (0.1 inch from the top edge)."""
    fig.suptitle(text, fontsize=fontsize, y=1.0 - 0.1 / fig.get_figheight(), va="top")


# ------------------------------------------------------------------------------------------ tyre
def _tyre_figure(model: TyreModel, fz_n: float, name: str) -> Figure:
    fig, ax = _new(2, 3, 13.0, 3.6, margins=Margins(top=0.6, hspace=0.75, wspace=0.8))
    fx = curves.fx_kappa(model, fz_n)
    for j, alpha in enumerate(fx.family):
        ax[0, 0].plot(
            fx.slip,
            fx.fx_n[j] / 1e3,
            lw=1.2 if j == 0 else 0.9,
            ls="-" if j == 0 else "--",
            label="pure" if j == 0 else f"α = {np.degrees(alpha):.0f}°",
        )
    ax[0, 0].set(xlabel="slip ratio κ [-]", ylabel="Fx [kN]", title=f"Fx–κ at Fz = {fz_n / 1e3:.1f} kN")
    fy = curves.fy_alpha(model, fz_n)
    for j, kappa in enumerate(fy.family):
        style = {
            "lw": 1.2 if j == 0 else 0.9,
            "ls": "-" if j == 0 else "--",
            "label": "pure" if j == 0 else f"κ = {kappa:+.2f}",
        }
        ax[0, 1].plot(np.degrees(fy.slip), fy.fy_n[j] / 1e3, **style)  # type: ignore[arg-type]
        ax[0, 2].plot(np.degrees(fy.slip), fy.mz_nm[j], **style)  # type: ignore[arg-type]
    ax[0, 1].set(xlabel="slip angle α [deg]", ylabel="Fy [kN]", title="Fy–α")
    ax[0, 2].set(xlabel="slip angle α [deg]", ylabel="Mz [N·m]", title="Mz–α (aligning moment)")
    st = curves.stiffness_vs_load(model)
    ax[1, 0].plot(
        st.fz_n / 1e3,
        np.abs(st.cornering_stiffness_n_per_rad) / 1e3 * np.pi / 180,
        color="C0",
        label="cornering |dFy/dα| [kN/deg]",
    )
    ax[1, 0].plot(
        st.fz_n / 1e3, st.longitudinal_stiffness_n / 1e3 / 100, color="C1", label="longitudinal dFx/dκ [kN/%]"
    )
    ax[1, 0].set(xlabel="Fz [kN]", ylabel="stiffness", title="Slip stiffness vs load")
    ls = curves.load_sweep(model)
    cmap = plt.get_cmap("viridis")
    for j, fz in enumerate(ls.family):
        ax[1, 1].plot(
            np.degrees(ls.slip),
            ls.fy_n[j] / 1e3,
            color=cmap(j / max(1, len(ls.family) - 1)),
            lw=0.9,
            label=f"{fz / 1e3:.1f} kN",
        )
    ax[1, 1].set(xlabel="slip angle α [deg]", ylabel="Fy [kN]", title="Load sweep (pure Fy–α)")
    for k, scale in enumerate((0.5, 1.0, 1.5)):
        el = curves.friction_ellipse(model, fz_n * scale)
        ax[1, 2].plot(
            np.append(el.fy_n, el.fy_n[0]) / 1e3,
            np.append(el.fx_n, el.fx_n[0]) / 1e3,
            color=cmap(k / 2),
            label=f"Fz = {fz_n * scale / 1e3:.1f} kN",
        )
    ax[1, 2].set(xlabel="Fy [kN]", ylabel="Fx [kN]", title="Friction ellipse (combined slip)")
    ax[1, 2].set_aspect("equal", adjustable="datalim")
    for a_ in ax.flat:
        a_.grid(alpha=0.3)
        a_.legend(fontsize=7, loc="best")
    _suptitle(fig, f"Tyre model: {name}", 11)
    return fig


def fig_tyre_front(a: SessionAnalysis) -> Figure:
    fz = float(np.mean(a.vehicle.static_corner_loads_n()[:2]))
    return _tyre_figure(a.tyre_front, fz, f"front, {a.tyre_paths[0].name}")


def fig_tyre_rear(a: SessionAnalysis) -> Figure:
    if a.tyre_rear is a.tyre_front:
        raise Unavailable("the rear axle uses the same tyre file as the front (curves above)")
    fz = float(np.mean(a.vehicle.static_corner_loads_n()[2:]))
    return _tyre_figure(a.tyre_rear, fz, f"rear, {a.tyre_paths[1].name}")


# ------------------------------------------------------------------------------ attitude, state
def fig_rotation(a: SessionAnalysis) -> Figure:
    t = a.columns["t_s"]
    r = Rotation.from_quat(a.result.fusion.quaternion_xyzw).as_matrix()
    fig, ax = _new(3, 3, 11.0, 1.9, sharex=True, margins=Margins(left=0.75, top=0.55, hspace=0.3, wspace=0.8))
    for i in range(3):
        for j in range(3):
            _plot(ax[i, j], t, r[:, i, j], lw=0.7, color="0.2")
            ax[i, j].set_title(f"R{i + 1}{j + 1} ({'ENU'[i]} ← body {'xyz'[j]})", fontsize=8)
            ax[i, j].grid(alpha=0.3)
    for j in range(3):
        ax[2, j].set_xlabel("t [s]")
    _suptitle(fig, "Rotation matrix body → ENU, terms against time [-]")
    return fig


def fig_attitude(a: SessionAnalysis) -> Figure:
    c = a.columns
    t = c["t_s"]
    fig, ax = _new(3, 1, 11.0, 1.9, sharex=True, margins=Margins(top=0.35))
    for k, (name, col) in enumerate((("roll", "roll_rad"), ("pitch", "pitch_rad"), ("yaw", "yaw_rad"))):
        _plot(ax[k, 0], t, np.degrees(c[col]), lw=0.8, color="C0", label=f"{name} (ENU)")
        if name in ("roll", "pitch"):
            _plot(
                ax[k, 0],
                t,
                np.degrees(c[f"chassis_{name}_road_rad"]),
                lw=0.8,
                color="C3",
                label=f"{name} relative to road (suspension)",
            )
        ax[k, 0].set_ylabel(f"{name} [deg]")
        ax[k, 0].grid(alpha=0.3)
        ax[k, 0].legend(fontsize=7, loc="upper right")
        _lap_marks(ax[k, 0], a)
    ax[2, 0].set_xlabel("t [s]")
    _suptitle(fig, "Chassis attitude (Z-Y'-X'' angles; yaw 0 = east, CCW positive)")
    return fig


def fig_kinematics(a: SessionAnalysis) -> Figure:
    f = a.result.fusion
    t = a.columns["t_s"]
    fig, ax = _new(3, 3, 11.0, 2.0, sharex=True, margins=Margins(left=0.65, top=0.55, hspace=0.3, wspace=0.6))
    rows = (
        ("position", f.position_enu_m, "m"),
        ("velocity", f.velocity_enu_mps, "m/s"),
        ("acceleration", f.accel_enu_mps2, "m/s²"),
    )
    for i, (name, arr, unit) in enumerate(rows):
        for j, axis in enumerate(("east", "north", "up")):
            _plot(ax[i, j], t, arr[:, j], lw=0.7, color=f"C{j}")
            ax[i, j].set_title(f"{name} {axis} [{unit}]", fontsize=8)
            ax[i, j].grid(alpha=0.3)
    if f.gps_enu_m.size:
        k = _stride(f.gps_t_s.size, MAX_GPS_DOTS)
        g = f.gps_t_s[k] - f.t_s[0]
        for j in range(3):
            ax[0, j].plot(g, f.gps_enu_m[k, j], ".", ms=1.5, color="0.5", label="GPS fix (antenna)")
        ax[0, 0].legend(fontsize=7)
    for j in range(3):
        ax[2, j].set_xlabel("t [s]")
    _suptitle(fig, "Fused position, velocity and acceleration (gravity removed), ENU axes")
    return fig


# ------------------------------------------------------------------------------------ track map
def _track_line(
    ax: plt.Axes,
    x: F64,
    y: F64,
    values: F64,
    cmap: str,
    label: str,
    fig: Figure,
    vmin: float | None = None,
    vmax: float | None = None,
) -> None:
    # At most MAX_TRACK_SEGMENTS segments (evenly strided): an hour at 200 Hz is 720k samples, a few
    # metres apart; a map a few hundred pixels wide shows no more, and every segment costs a path.
    k = _stride(x.size, MAX_TRACK_SEGMENTS)
    xs, ys, vs = x[k], y[k], values[k]
    if xs[-1] != x[-1]:  # keep the end of the track
        xs, ys, vs = np.append(xs, x[-1]), np.append(ys, y[-1]), np.append(vs, values[-1])
    pts = np.column_stack([xs, ys])
    seg = np.stack([pts[:-1], pts[1:]], axis=1)  # (segments, 2 ends, x/y)
    lc = LineCollection(seg, cmap=cmap, linewidths=2.5)  # type: ignore[arg-type]  # (N, 2, 2) array is accepted
    lc.set_array(vs[:-1])
    if vmin is not None and vmax is not None:
        lc.set_clim(vmin, vmax)
    ax.add_collection(lc)
    ax.set_xlim(x.min() - 20, x.max() + 20)
    ax.set_ylim(y.min() - 20, y.max() + 20)
    ax.set_aspect("equal")
    fig.colorbar(lc, ax=ax, label=label, shrink=0.8)


def _gate(ax: plt.Axes, a: SessionAnalysis) -> None:
    if a.laps:
        k = a.laps[0].start_index
        p = a.result.fusion.position_enu_m[k]
        ax.plot(p[0], p[1], marker="s", color="k", ms=7, label="start/finish gate")
        ax.legend(fontsize=7, loc="lower right")


def fig_track_speed(a: SessionAnalysis) -> Figure:
    c = a.columns
    fig, ax = _new(1, 1, 9.0, 6.5)
    _track_line(ax[0, 0], c["x_m"], c["y_m"], c["speed_mps"], "plasma", "speed [m/s]", fig)
    _gate(ax[0, 0], a)
    ax[0, 0].set(xlabel="east [m]", ylabel="north [m]", title="Track map coloured by speed")
    ax[0, 0].grid(alpha=0.3)
    return fig


def _box_polys(centres: F64, rot: F64, half_l: float, half_w: float, exaggerate: float) -> list[F64]:
    """Car footprints (rectangles in the body x-y plane) with roll and pitch exaggerated."""
    e = Rotation.from_matrix(rot).as_euler("ZYX")
    e[:, 1:] *= exaggerate
    r = Rotation.from_euler("ZYX", e).as_matrix()
    corners = np.array(
        [[half_l, half_w, 0.0], [half_l, -half_w, 0.0], [-half_l, -half_w, 0.0], [-half_l, half_w, 0.0]]
    )
    world = centres[:, None, :] + np.einsum("nij,kj->nki", r, corners)
    return list(world)


def fig_attitude_3d(a: SessionAnalysis) -> Figure:
    lap = a.best_lap()
    i0, i1 = (lap.start_index, lap.end_index) if lap else (0, a.columns["t_s"].size)
    f = a.result.fusion
    p = f.position_enu_m[i0:i1]
    # distance made non-decreasing (NaN-free) for the search: a lap's distance may restart or hold NaN
    # where the fusion had no estimate, and searchsorted needs a sorted array
    d = np.maximum.accumulate(np.nan_to_num(a.distance_m[i0:i1], nan=0.0))
    idx = np.unique(np.searchsorted(d, np.arange(d[0], d[-1], max(10.0, (d[-1] - d[0]) / 60.0))))
    idx = idx[idx < len(d)]
    rot = Rotation.from_quat(f.quaternion_xyzw[i0:i1][idx]).as_matrix()
    span = float(np.ptp(p[:, :2], axis=0).max())
    scale = max(span / 50.0, 4.0)
    exaggerate = 5.0
    fig = plt.figure(figsize=(10.0, 7.0), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="0.5", lw=0.8)
    roll = np.degrees(a.columns["roll_rad"][i0:i1][idx])
    polys = _box_polys(p[idx], rot, 2.4 * scale / 2.5, 1.0 * scale / 2.5, exaggerate)
    lim = max(float(np.max(np.abs(roll))), 0.1)
    cmap = plt.get_cmap("coolwarm")
    coll = Poly3DCollection(
        polys, facecolors=[cmap(0.5 + 0.5 * r / lim) for r in roll], edgecolors="k", linewidths=0.3
    )
    ax.add_collection3d(coll)
    z_mid = float(p[:, 2].mean())
    ax.set_zlim(z_mid - span / 8, z_mid + span / 8)
    ext = np.ptp(p[:, :2], axis=0)
    ax.set_box_aspect((float(ext[0]), float(ext[1]), span / 4))
    ax.set(xlabel="east [m]", ylabel="north [m]", zlabel="up [m]")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(-lim, lim))
    fig.colorbar(sm, ax=ax, label="roll [deg]", shrink=0.6)
    name = f"lap {lap.number}" if lap else "whole session"
    ax.set_title(f"3-D chassis attitude along {name} (roll and pitch × {exaggerate:.0f}, car enlarged)")
    return fig


def _balance_spans(ax: plt.Axes, x: F64, flag: F64) -> None:
    """Shade the x-ranges where the car under- or oversteers."""
    for value, name in ((BALANCE_UNDERSTEER, "understeer"), (BALANCE_OVERSTEER, "oversteer")):
        m = (flag == value).astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], m, [0]])))
        starts, ends = edges[::2], edges[1::2] - 1
        for s, e in zip(starts.tolist(), ends.tolist(), strict=True):  # one span per run
            ax.axvspan(x[s], x[e], color=BALANCE_COLOURS[name], alpha=0.35, lw=0)
        ax.plot([], [], color=BALANCE_COLOURS[name], lw=6, alpha=0.6, label=name)


def fig_balance(a: SessionAnalysis) -> Figure:
    c = a.columns
    lap = a.best_lap()
    fig = plt.figure(figsize=(13.0, 5.5), constrained_layout=True)
    gs = fig.add_gridspec(1, 2, width_ratios=(1.4, 1.0))
    ax0 = fig.add_subplot(gs[0])
    ax1 = fig.add_subplot(gs[1])
    if lap:
        s = slice(lap.start_index, lap.end_index)
        x, xlabel = a.lap_distance_m[s], f"distance in lap {lap.number} [m]"
    else:
        s = slice(None)
        x, xlabel = a.distance_m, "distance [m]"
    _plot(ax0, x, c["yaw_moment_nm"][s], color="k", lw=0.8, label="yaw moment")
    _balance_spans(ax0, x, c["balance"][s])
    ax0.axhline(0, color="0.5", lw=0.5)
    ax0.set(xlabel=xlabel, ylabel="yaw moment about CoG [N·m]", title="Yaw moment around the lap")
    ax0.grid(alpha=0.3)
    ax0.legend(fontsize=7)
    flag = c["balance"]
    colours = np.array(
        [BALANCE_COLOURS["neutral"], BALANCE_COLOURS["understeer"], BALANCE_COLOURS["oversteer"]]
    )
    k = _stride(flag.size)
    ax1.scatter(c["x_m"][k], c["y_m"][k], c=colours[np.clip(flag[k].astype(int), 0, 2)], s=3, lw=0)
    for name in ("neutral", "understeer", "oversteer"):
        ax1.plot([], [], "o", color=BALANCE_COLOURS[name], label=name)
    ax1.set_aspect("equal")
    ax1.set(xlabel="east [m]", ylabel="north [m]", title="Under/oversteer zones (whole session)")
    ax1.legend(fontsize=7, loc="lower right")
    ax1.grid(alpha=0.3)
    return fig


# ------------------------------------------------------------------------------- chassis, tyres
def fig_ride_heights(a: SessionAnalysis) -> Figure:
    c = a.columns
    t = c["t_s"]
    fig, ax = _new(2, 1, 11.0, 2.6, sharex=True, margins=Margins())
    _corner_lines(ax[0, 0], t, c, "ride_height_{}_m", 1e3)
    ax[0, 0].set(
        ylabel="ride height change [mm]",
        title="Ride height change from static at the four ride-height points"
        + ("" if a.has_travel else " (kinematic method: no potentiometers in the bag)"),
    )
    _plot(ax[1, 0], t, c["heave_m"] * 1e3, color="k", lw=0.8, label="heave (mean)")
    _plot(ax[1, 0], t, c["rake_m"] * 1e3, color="C4", lw=0.8, label="rake (rear − front)")
    ax[1, 0].set(xlabel="t [s]", ylabel="[mm]")
    for a_ in ax[:, 0]:
        a_.grid(alpha=0.3)
        a_.legend(fontsize=7, ncol=4, loc="upper right")
        _lap_marks(a_, a)
    return fig


def fig_loads(a: SessionAnalysis) -> Figure:
    c = a.columns
    t = c["t_s"]
    fig, ax = _new(3, 1, 11.0, 2.4, sharex=True, margins=Margins())
    for k, (name, pattern) in enumerate(
        (
            ("vertical load Fz", "fz_{}_n"),
            ("longitudinal force Fx", "fx_{}_n"),
            ("lateral force Fy", "fy_{}_n"),
        )
    ):
        _corner_lines(ax[k, 0], t, c, pattern, 1e-3)
        ax[k, 0].set_ylabel(f"{name} [kN]")
        ax[k, 0].grid(alpha=0.3)
        _lap_marks(ax[k, 0], a)
    ax[0, 0].legend(fontsize=7, ncol=4, loc="upper right")
    ax[0, 0].set_title("Corner loads and tyre forces (ISO-W axes of each wheel)")
    ax[2, 0].set_xlabel("t [s]")
    return fig


AERO_RIDE_MIN_SPEED_MPS = 30.0
"""Speed above which the CzA-against-ride-height panels use a sample (below it q is too small)."""


def fig_aero(a: SessionAnalysis) -> Figure:
    """Axle downforce the potentiometers see against speed (with the vehicle file's and the fitted
    ``q CzA``) and its CzA against the axle's ride-height change."""
    c = a.columns
    fig, ax = _new(2, 2, 11.0, 3.4)
    df = a.result.chassis.downforce_pot_n
    if df.shape[0] != c["t_s"].size or not np.isfinite(df).any():
        for axis in ax.ravel():
            axis.set_axis_off()
        ax[0, 0].text(0.0, 0.5, "no suspension travel: no downforce from the potentiometers", fontsize=9)
        return fig
    v = c["speed_mps"]
    rho = a.vehicle.aero.air_density_kg_per_m3
    q = 0.5 * rho * v * v
    pot = a.result.chassis.potentiometer
    fit = None if pot is None else pot.aero_fit
    k = _stride(v.size)
    vv = np.linspace(0.0, float(np.nanmax(v)), 100)
    fast = v > AERO_RIDE_MIN_SPEED_MPS
    for j, (axle, sides) in enumerate((("front", ("fl", "fr")), ("rear", ("rl", "rr")))):
        axis = ax[0, j]
        axis.scatter(v[k], 1e-3 * df[k, j], s=2, lw=0, color="C0", alpha=0.5, label="potentiometers")
        cza_file = float(a.vehicle.aero.cza_m2[j])
        axis.plot(vv, 1e-3 * 0.5 * rho * vv**2 * cza_file, "k--", lw=1, label=f"vehicle file CzA {cza_file:.2f}")
        if fit is not None:
            cz = fit.cza_front_m2 if j == 0 else fit.cza_rear_m2
            sd = fit.cza_front_std_m2 if j == 0 else fit.cza_rear_std_m2
            axis.plot(vv, 1e-3 * 0.5 * rho * vv**2 * cz, "C3", lw=1.2, label=f"fit CzA {cz:.2f} ± {sd:.2f}")
        axis.set(xlabel="speed [m/s]", ylabel=f"{axle} downforce [kN]", title=f"{axle} axle downforce")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7, loc="upper left")
        rh = 0.5 * (c[f"ride_height_{sides[0]}_m"] + c[f"ride_height_{sides[1]}_m"])
        m = fast & np.isfinite(rh) & np.isfinite(df[:, j])
        axis = ax[1, j]
        if m.any():
            kk = np.flatnonzero(m)[_stride(int(m.sum()))]
            sc = axis.scatter(1e3 * rh[kk], df[kk, j] / q[kk], c=v[kk], cmap="plasma", s=2, lw=0)
            fig.colorbar(sc, ax=axis, label="speed [m/s]")
        axis.axhline(cza_file, color="k", ls="--", lw=1)
        axis.set(
            xlabel=f"{axle} ride-height change [mm]",
            ylabel=f"{axle} CzA [m²]",
            title=f"{axle} CzA against ride height (v > {AERO_RIDE_MIN_SPEED_MPS:.0f} m/s)",
        )
        axis.grid(alpha=0.3)
    return fig


def fig_slip(a: SessionAnalysis) -> Figure:
    c = a.columns
    t = c["t_s"]
    fig, ax = _new(2, 1, 11.0, 2.8, sharex=True, margins=Margins())
    _corner_lines(ax[0, 0], t, c, "slip_angle_{}_rad", 180.0 / np.pi)
    _corner_lines(ax[1, 0], t, c, "slip_ratio_{}", 100.0)
    for s in CORNER_SUFFIXES:
        sat = c[f"saturated_{s}"] > 0.5
        if np.any(sat):
            k = np.flatnonzero(sat)[_stride(int(sat.sum()), 3000)]
            ax[0, 0].plot(t[k], np.degrees(c[f"slip_angle_{s}_rad"][k]), "x", ms=3, color=CORNER_COLOURS[s])
            ax[1, 0].plot(t[k], 100 * c[f"slip_ratio_{s}"][k], "x", ms=3, color=CORNER_COLOURS[s])
    ax[0, 0].plot([], [], "x", color="k", label="saturated (at the tyre's peak)")
    ax[0, 0].set(
        ylabel="slip angle α [deg]", title="Slip angle and slip ratio per corner (inverse tyre model)"
    )
    ax[1, 0].set(xlabel="t [s]", ylabel="slip ratio κ [%]")
    for a_ in ax[:, 0]:
        a_.grid(alpha=0.3)
        _lap_marks(a_, a)
    ax[0, 0].legend(fontsize=7, ncol=5, loc="upper right")
    return fig


def fig_transmissibility(a: SessionAnalysis) -> Figure:
    trans = a.result.chassis.transmissibility
    if trans is None:
        raise Unavailable(
            "needs /suspension/travel (potentiometers); the bag has none"
            if not a.has_travel
            else "the session is too short for a transmissibility estimate"
        )
    fig, ax = _new(1, 2, 12.0, 4.2, margins=Margins(left=0.85, wspace=0.85))
    for s, tr in zip(CORNER_SUFFIXES, trans, strict=True):
        fn = tr.natural_frequency_hz
        label = (
            f"{CORNER_LABELS[s]} (fn {fn:.1f} Hz, ζ {tr.damping_ratio:.2f})"
            if np.isfinite(fn)
            else f"{CORNER_LABELS[s]} (no coherent peak)"
        )
        ax[0, 0].loglog(tr.frequency_hz, tr.magnitude, color=CORNER_COLOURS[s], lw=1.0, label=label)
        ax[0, 1].semilogx(tr.frequency_hz, tr.coherence, color=CORNER_COLOURS[s], lw=1.0)
        if np.isfinite(fn):
            ax[0, 0].axvline(fn, color=CORNER_COLOURS[s], lw=0.6, ls="--")
    ax[0, 0].set(xlabel="frequency [Hz]", ylabel="|chassis / wheel| [-]", title="Transmissibility per corner")
    ax[0, 1].set(xlabel="frequency [Hz]", ylabel="coherence [-]", title="Coherence", ylim=(0, 1.05))
    for a_ in ax.flat:
        a_.grid(alpha=0.3, which="both")
    ax[0, 0].legend(fontsize=7)
    return fig


def fig_lap_comparison(a: SessionAnalysis) -> Figure:
    if not a.laps:
        raise Unavailable("no complete lap was found (the car never crossed the start/finish gate again)")
    c = a.columns
    fig, ax = _new(3, 1, 11.0, 2.4, sharex=True, margins=Margins())
    cmap = plt.get_cmap("viridis")
    best = a.best_lap()
    for i, lap in enumerate(a.laps):
        s = slice(lap.start_index, lap.end_index)
        x = a.lap_distance_m[s]
        colour = cmap(i / max(1, len(a.laps) - 1))
        lw = 1.6 if best is not None and lap.number == best.number else 0.8
        label = f"lap {lap.number} ({lap.time_s:.2f} s)"
        _plot(ax[0, 0], x, c["speed_mps"][s], color=colour, lw=lw, label=label)
        _plot(ax[1, 0], x, c["ay_mps2"][s] / G, color=colour, lw=lw)
        _plot(ax[2, 0], x, c["heave_m"][s] * 1e3, color=colour, lw=lw)
    ax[0, 0].set(ylabel="speed [m/s]", title="Lap-by-lap comparison by distance (best lap thick)")
    ax[1, 0].set(ylabel="lateral acc. ay [g]")
    ax[2, 0].set(xlabel="distance in lap [m]", ylabel="heave [mm]")
    for a_ in ax[:, 0]:
        a_.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=7, ncol=min(6, len(a.laps)))
    return fig


def fig_damper_histograms(a: SessionAnalysis) -> Figure:
    hist = a.result.chassis.damper
    if hist is None:
        raise Unavailable("needs /suspension/travel (potentiometers); the bag has none")
    fig, ax = _new(2, 2, 11.0, 3.0, sharex=True, margins=Margins(top=0.55, hspace=0.3, wspace=0.8))
    for k, (s, h) in enumerate(zip(CORNER_SUFFIXES, hist, strict=True)):
        axk = ax[k // 2, k % 2]
        axk.stairs(h.percent, h.bin_edges_mps * 1e3, fill=True, color=CORNER_COLOURS[s], alpha=0.8)
        axk.axvline(0, color="k", lw=0.6)
        axk.set_title(
            f"{CORNER_LABELS[s]}: bump {h.bump_low + h.bump_high:.0f} % "
            f"(low {h.bump_low:.0f} / high {h.bump_high:.0f}), rebound "
            f"{h.rebound_low + h.rebound_high:.0f} %",
            fontsize=8,
        )
        axk.set_ylabel("time [%]")
        axk.grid(alpha=0.3)
    for j in range(2):
        ax[1, j].set_xlabel("damper velocity [mm/s] (bump +)")
    _suptitle(fig, "Damper velocity histograms")
    return fig


def fig_gg(a: SessionAnalysis) -> Figure:
    c = a.columns
    k = _stride(c["t_s"].size)
    fig, ax = _new(1, 1, 7.0, 6.5)
    sc = ax[0, 0].scatter(
        c["ay_mps2"][k] / G, c["ax_mps2"][k] / G, c=c["speed_mps"][k], cmap="plasma", s=2, lw=0
    )
    fig.colorbar(sc, ax=ax[0, 0], label="speed [m/s]")
    for r in (1.0, 2.0, 3.0):
        th = np.linspace(0, 2 * np.pi, 200)
        ax[0, 0].plot(r * np.cos(th), r * np.sin(th), color="0.7", lw=0.6)
    ax[0, 0].set_aspect("equal")
    ax[0, 0].set(
        xlabel="lateral ay [g] (left +)", ylabel="longitudinal ax [g] (accel +)", title="g-g diagram"
    )
    ax[0, 0].grid(alpha=0.3)
    return fig


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec(
        "track",
        "Track map",
        "Fused CoG track coloured by speed; square = start/finish gate.",
        fig_track_speed,
    ),
    FigureSpec(
        "laps",
        "Lap comparison",
        "Speed, lateral acceleration and heave of every lap against the distance from the start/finish gate.",
        fig_lap_comparison,
    ),
    FigureSpec(
        "gg",
        "g-g diagram",
        "Body-frame acceleration with gravity removed, coloured by speed; circles at 1, 2 and 3 g.",
        fig_gg,
    ),
    FigureSpec(
        "balance",
        "Balance: yaw moment and under/oversteer",
        "Yaw moment about the CoG from the tyre forces around the best lap (shaded where flagged), "
        "and where on track the car under- and oversteers.",
        fig_balance,
    ),
    FigureSpec(
        "ride",
        "Ride heights",
        "Ride-height change from static at the four ride-height points, heave and rake.",
        fig_ride_heights,
    ),
    FigureSpec(
        "loads",
        "Corner loads and tyre forces",
        "Fused vertical loads (model and potentiometers) and the "
        "tyre forces the rigid-body model asks of each corner.",
        fig_loads,
    ),
    FigureSpec(
        "aero",
        "Aero from the potentiometers",
        "Axle downforce the potentiometers see (their loads less the model's non-aero loads) against "
        "speed, with the vehicle file's and the fitted CzA, and each axle's CzA against its ride height.",
        fig_aero,
    ),
    FigureSpec(
        "slip",
        "Slip per corner",
        "Slip angle and slip ratio from the inverse MF 6.1 model; crosses mark "
        "samples where the asked force exceeds the tyre's peak (saturated).",
        fig_slip,
    ),
    FigureSpec(
        "transmissibility",
        "Transmissibility",
        "Chassis over wheel vertical acceleration per corner "
        "(H1 estimate), fitted natural frequency and damping ratio.",
        fig_transmissibility,
    ),
    FigureSpec(
        "dampers",
        "Damper velocity histograms",
        "Share of time per damper velocity; low/high speed split at the knee of the damper curve.",
        fig_damper_histograms,
    ),
    FigureSpec(
        "attitude",
        "Attitude",
        "Roll, pitch and yaw of the fused attitude, and roll/pitch relative to the "
        "road from the ride heights.",
        fig_attitude,
    ),
    FigureSpec(
        "attitude3d",
        "3-D chassis attitude",
        "The car's footprint along the best lap, roll and pitch exaggerated, coloured by roll.",
        fig_attitude_3d,
    ),
    FigureSpec(
        "rotation", "Rotation matrix", "The nine terms of the body-to-ENU rotation matrix.", fig_rotation
    ),
    FigureSpec(
        "kinematics",
        "Position, velocity, acceleration",
        "Fused state per ENU axis; grey dots are the raw GPS fixes.",
        fig_kinematics,
    ),
    FigureSpec(
        "tyre_front",
        "Tyre curves (front)",
        "MF 6.1 characteristic curves at the static front load: pure "
        "and combined slip, aligning moment, stiffness against load, load sweep, friction ellipse.",
        fig_tyre_front,
    ),
    FigureSpec("tyre_rear", "Tyre curves (rear)", "As above for the rear tyre.", fig_tyre_rear),
)
"""Every figure of the page, in page order."""


PNG_COMPRESS_LEVEL = 3
"""zlib level of the embedded PNGs (Pillow's default 6 costs ~25 % more time for ~5 % smaller files)."""


def render_png(fig: Figure, dpi: int = DPI) -> str:
    """The figure as a base64 PNG (for a ``data:`` URI); the figure is closed."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    finally:
        plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


# ------------------------------------------------------------------------------ rendering them all
Rendered = tuple[str, str | None, str | None]
"""``(key, base64 PNG or None, reason it is unavailable or None)`` of one figure."""

_COST_ORDER = ("tyre_front", "tyre_rear", "kinematics", "rotation", "balance", "track", "laps",
               "transmissibility", "ride", "loads", "attitude", "dampers", "attitude3d", "slip", "gg")
"""Figures from the slowest to draw to the fastest (two laps), so that the workers finish together."""

_SHARED: SessionAnalysis | None = None
"""The analysis the forked workers draw from (inherited at fork: never pickled, never copied)."""


def render_one(a: SessionAnalysis, spec: FigureSpec) -> Rendered:
    """Draw and encode one figure (the reason instead when it is :class:`Unavailable`)."""
    try:
        return spec.key, render_png(spec.draw(a)), None
    except Unavailable as why:
        return spec.key, None, str(why)


def _render_shared(index: int) -> Rendered:
    assert _SHARED is not None
    return render_one(_SHARED, FIGURES[index])


def fork_is_safe() -> bool:
    """Whether this process may fork render workers. ``fork`` copies only the calling thread: a lock
    that any other thread holds at that moment (a module import, a stream or logging lock, a DDS
    library's mutex) stays locked for ever in the child, which then hangs — seen in a test session
    that had run ROS nodes and a live-view server. So: only from a single-threaded Python process
    without the ROS 2 client library loaded (``bag_to_report`` is one; a node or a test runner may
    not be)."""
    return threading.active_count() == 1 and "rclpy" not in sys.modules


def default_workers() -> int:
    """Processes to render the figures with: 2 where the CPUs allow; 1 inside a daemon process (a
    ``multiprocessing`` pool worker may not have children), where ``fork`` is unavailable, or when the
    CPUs are already busy (1-minute load average >= CPU count: measured on a shared 2-core machine at
    load 6, two workers took 1.3-1.8x the wall time of one, each redoing matplotlib's text caches)."""
    if multiprocessing.current_process().daemon or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    cpus = os.cpu_count() or 1
    busy = hasattr(os, "getloadavg") and os.getloadavg()[0] >= cpus
    return 1 if busy else max(1, min(2, cpus))


def render_figures(
    a: SessionAnalysis, workers: int | None = None, on_figure: Callable[[str], None] | None = None
) -> list[Rendered]:
    """Every figure of :data:`FIGURES`, in page order, drawn by ``workers`` processes.

    matplotlib draws in Python, one figure per core at most, so the figures are shared among forked
    worker processes: a fork inherits the analysis without pickling it (an hour's analysis is ~2 GB) and
    only the PNGs travel back. ``on_figure(key)`` is called as each figure is done.
    """
    workers = default_workers() if workers is None else workers
    done: dict[str, Rendered] = {}
    if workers <= 1 or not fork_is_safe():  # serial, also when forking could hang (fork_is_safe)
        for spec in FIGURES:  # one iteration per figure
            done[spec.key] = render_one(a, spec)
            if on_figure:
                on_figure(spec.key)
        return [done[spec.key] for spec in FIGURES]
    global _SHARED
    keys = [spec.key for spec in FIGURES]
    order = sorted(range(len(FIGURES)), key=lambda i: _COST_ORDER.index(keys[i]) if keys[i] in _COST_ORDER else -1)
    _SHARED = a
    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            for item in pool.imap_unordered(_render_shared, order):  # one iteration per figure
                done[item[0]] = item
                if on_figure:
                    on_figure(item[0])
    finally:
        _SHARED = None
    return [done[k] for k in keys]
