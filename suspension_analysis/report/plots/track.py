"""The report's track, lap and motion figures: track map with the corner numbers, laps overlaid by
distance with the time delta to the best lap, g-g diagram, balance (understeer by distance and per
corner phase, the transient yaw moment), attitude (against time and in 3-D), rotation matrix and the
fused position, velocity and acceleration.

Every builder takes a :class:`SessionAnalysis` and returns plotly.js specifications
(:class:`~suspension_analysis.report.plots.base.Plot`) built with numpy only. Distance plots share
``link="distance"`` (one hover cursor and x zoom), time plots ``link="time"``. Speeds are in km/h,
accelerations in g, lengths on the car in mm, angles in degrees: one unit per axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.balance import BALANCE_OVERSTEER, BALANCE_UNDERSTEER, PHASE_NAMES, phase_understeer
from suspension_analysis.report.delta import time_delta
from suspension_analysis.report.plots.base import (
    AXIS,
    KMH_PER_MPS,
    G,
    Plot,
    PlotSpec,
    Unavailable,
    axis,
    envelope,
    grid_layout,
    line,
    markers,
    stride,
    titled,
)
from suspension_analysis.report.style import BALANCE_COLOURS, BEST_LAP_COLOUR, CORNER_LABELS, lap_colours
from suspension_analysis.report.units import lap_time_text

if TYPE_CHECKING:
    from suspension_analysis.report.analysis import SessionAnalysis
    from suspension_analysis.report.corners import TrackCorner
    from suspension_analysis.report.laps import Lap

F64 = npt.NDArray[np.float64]

DEG_PER_RAD = 180.0 / math.pi
LAP_POINTS = 1_000
"""Points per lap and channel in the lap overlay (min/max envelope: 5 m buckets on a 5 km lap keep
every peak; the page carries every channel of every lap for the channel menu)."""
TRACK_POINTS = 6_000
"""Samples of the speed-coloured track map (evenly strided: a map ~700 px wide shows no more)."""
GPS_POINTS = 3_000
"""Raw GPS fixes drawn (evenly strided)."""
BEST_WIDTH = 2.2
OTHER_WIDTH = 1.0
OTHER_OPACITY = 0.65
"""Laps other than the best are thin and a little transparent: the best lap reads on top of them."""
SPEED_SCALE: list[list[Any]] = [[0.0, "#0d0887"], [0.25, "#7e03a8"], [0.5, "#cc4778"], [0.75, "#f89540"],
                                 [1.0, "#f0f921"]]
"""Colour scale of speed: matplotlib's plasma (perceptually uniform, readable in grey; plotly.js has no
named plasma scale)."""


# --------------------------------------------------------------------------------------- helpers
def _laps_or_unavailable(a: SessionAnalysis) -> tuple[list[Lap], Lap]:
    best = a.best_lap()
    if best is None:
        raise Unavailable("no complete lap was found (the car never crossed the start/finish gate again)")
    return a.laps, best


def _lap_name(lap: Lap, best: Lap) -> str:
    return f"lap {lap.number} ({lap_time_text(lap.time_s)})" + (" best" if lap.number == best.number else "")


def _lap_style(laps: list[Lap], best: Lap) -> list[tuple[str, float]]:
    """(colour, line width) of each lap: the best lap near-black and thick, the others along viridis."""
    colours = lap_colours(len(laps))
    return [(BEST_LAP_COLOUR, BEST_WIDTH) if lap.number == best.number else (c, OTHER_WIDTH)
            for c, lap in zip(colours, laps, strict=True)]


def _opacity(lap: Lap, best: Lap) -> float:
    return 1.0 if lap.number == best.number else OTHER_OPACITY


def corner_annotations(corners: list[TrackCorner], xref: str = "x") -> list[dict[str, Any]]:
    """Labels ``T1``, ``T2``… above a distance plot at each corner's apex (x in lap distance, m)."""
    return [
        {"x": c.apex_m, "y": 1.0, "xref": xref, "yref": "paper", "yanchor": "bottom", "text": f"T{c.number}",
         "showarrow": False, "font": {"size": 10, "color": "#555"}}
        for c in corners
    ]


def corner_shapes(corners: list[TrackCorner], yref: str = "paper") -> list[dict[str, Any]]:
    """Thin dotted vertical lines at each corner's apex of a distance plot."""
    return [
        {"type": "line", "x0": c.apex_m, "x1": c.apex_m, "y0": 0, "y1": 1, "xref": "x", "yref": yref,
         "line": {"color": "#bbb", "width": 1, "dash": "dot"}, "layer": "below"}
        for c in corners
    ]


# ------------------------------------------------------------------------------------- track map
def track_map(a: SessionAnalysis) -> list[Plot]:
    """Fused CoG track coloured by speed, start/finish gate, corner numbers at the best lap's apexes,
    raw GPS fixes (hidden until picked in the legend)."""
    c = a.columns
    x, y = c["x_m"], c["y_m"]
    k = stride(x.size, TRACK_POINTS)
    data: list[dict[str, Any]] = [
        line(x[k], y[k], "track", "#999", width=1.0, reduce=False, hoverinfo="skip", showlegend=False),
        markers(
            x[k], y[k], "speed", size=4,
            marker={"color": c["speed_mps"][k] * KMH_PER_MPS, "colorscale": SPEED_SCALE, "showscale": True,
                    "colorbar": {"title": {"text": "speed [km/h]"}, "thickness": 14}},
            hovertemplate="east %{x:.0f} m<br>north %{y:.0f} m<br>%{marker.color:.0f} km/h<extra></extra>",
            showlegend=False,
        ),
    ]
    f = a.result.fusion
    if f.gps_enu_m.size:
        g = stride(f.gps_enu_m.shape[0], GPS_POINTS)
        data.append(markers(f.gps_enu_m[g, 0], f.gps_enu_m[g, 1], "GPS fixes (antenna)", "#444", size=2.5,
                            visible="legendonly"))
    if a.laps:
        p = f.position_enu_m[a.laps[0].start_index]
        data.append(markers([p[0]], [p[1]], "start/finish gate", "#000", size=11,
                            marker={"symbol": "square-open", "line": {"width": 2.5}}))
    best = a.best_lap()
    if a.track_corners and best is not None:
        apex = np.array([tc.apex_m for tc in a.track_corners])
        ex, ny = a.corner_apex_xy().T
        data.append(markers(
            ex, ny, "corners (apex of the best lap)", "#000", size=5, mode="markers+text",
            text=[f"T{tc.number}" for tc in a.track_corners], textposition="top center",
            textfont={"size": 12, "color": "#000"},
            customdata=apex, hovertemplate="%{text}: apex at %{customdata:.0f} m<extra></extra>",
        ))
    layout = titled(
        {"hovermode": "closest", "yaxis": {**AXIS, "scaleanchor": "x", "scaleratio": 1}},
        xaxis="east [m]", yaxis="north [m]",
    )
    return [Plot(data, layout, height_px=640)]


# ---------------------------------------------------------------------------------- laps overlay
@dataclass(frozen=True)
class Channel:
    """One channel of the lap overlay's menu: label (name and unit), results column, scale to the unit."""

    label: str
    column: str
    scale: float


def lap_channels(columns: dict[str, F64]) -> list[Channel]:
    """The channels of the lap overlay's menu that the results table has (with a finite sample)."""
    upper = {s: CORNER_LABELS[s] for s in CORNER_SUFFIXES}
    wanted = [
        Channel("speed [km/h]", "speed_mps", KMH_PER_MPS),
        Channel("longitudinal acceleration ax [g]", "ax_mps2", 1.0 / G),
        Channel("lateral acceleration ay [g]", "ay_mps2", 1.0 / G),
        Channel("heave [mm]", "heave_m", 1e3),
        Channel("rake (rear - front) [mm]", "rake_m", 1e3),
        *(Channel(f"ride height above road {upper[s]} [mm]", f"ride_height_abs_{s}_m", 1e3) for s in CORNER_SUFFIXES),
        *(Channel(f"vertical load Fz {upper[s]} [kN]", f"fz_{s}_n", 1e-3) for s in CORNER_SUFFIXES),
        Channel("understeer (front - rear axle slip) [deg]", "understeer_rad", DEG_PER_RAD),
        *(Channel(f"slip angle {upper[s]} [deg]", f"slip_angle_{s}_rad", DEG_PER_RAD) for s in CORNER_SUFFIXES),
    ]
    return [ch for ch in wanted if ch.column in columns and np.isfinite(columns[ch.column]).any()]


def laps_by_distance(a: SessionAnalysis) -> list[Plot]:
    """Every lap overlaid by lap distance, one channel at a time (menu), and each lap's time delta to
    the best lap below (positive = behind)."""
    laps, best = _laps_or_unavailable(a)
    c = a.columns
    channels = lap_channels(c)
    styles = _lap_style(laps, best)
    per_channel: list[tuple[list[F64], list[F64]]] = []
    for ch in channels:  # one entry per menu item
        xs, ys = [], []
        for lap in laps:  # one line per lap
            s = slice(lap.start_index, lap.end_index)
            ex, ey = envelope(a.lap_distance_m[s], c[ch.column][s] * ch.scale, LAP_POINTS)
            xs.append(ex)
            ys.append(ey)
        per_channel.append((xs, ys))
    data: list[dict[str, Any]] = []
    for i, (lap, (colour, width)) in enumerate(zip(laps, styles, strict=True)):  # channel lines
        data.append(line(per_channel[0][0][i], per_channel[0][1][i], _lap_name(lap, best), colour, width=width,
                         reduce=False, legendgroup=f"lap{lap.number}", opacity=_opacity(lap, best)))
    for lap, (colour, width) in zip(laps, styles, strict=True):  # delta lines, second row
        grid, delta = time_delta(a.lap_distance_m, c["t_s"], lap, best)
        data.append(line(grid, delta, _lap_name(lap, best), colour, width=width, legendgroup=f"lap{lap.number}",
                         opacity=_opacity(lap, best),
                         showlegend=False, xaxis="x2", yaxis="y2", hovertemplate="%{y:+.3f} s"))
    lap_traces = list(range(len(laps)))
    buttons = [
        {"label": ch.label, "method": "update",
         "args": [{"x": xs, "y": ys}, {"yaxis.title.text": ch.label}, lap_traces]}
        for ch, (xs, ys) in zip(channels, per_channel, strict=True)
    ]
    layout: dict[str, Any] = {
        "xaxis": {**AXIS, "anchor": "y", "showticklabels": False},
        "yaxis": axis(channels[0].label, domain=[0.34, 1.0]),
        "xaxis2": axis("lap distance [m]", anchor="y2", matches="x"),
        "yaxis2": axis(f"Δt to best lap {best.number} [s]", domain=[0.0, 0.27]),
        "updatemenus": [{"buttons": buttons, "type": "dropdown", "direction": "down", "active": 0,
                         "x": 0.0, "xanchor": "left", "y": 1.13, "yanchor": "bottom", "showactive": True}],
        "annotations": corner_annotations(a.track_corners),
        "shapes": corner_shapes(a.track_corners),
        "margin": {"t": 70},
    }
    return [Plot(data, layout, link="distance", height_px=620)]


# --------------------------------------------------------------------------------------- g-g
def gg_diagram(a: SessionAnalysis) -> list[Plot]:
    """Body-frame lateral against longitudinal acceleration (g), coloured by speed, with 1/2/3 g circles."""
    c = a.columns
    k = stride(c["t_s"].size)
    th = np.linspace(0.0, 2.0 * np.pi, 121)
    data: list[dict[str, Any]] = [
        line(r * np.cos(th), r * np.sin(th), f"{r:.0f} g", "#ccc", width=0.8, reduce=False, hoverinfo="skip",
             showlegend=False)
        for r in (1.0, 2.0, 3.0)
    ]
    data.append(markers(
        c["ay_mps2"][k] / G, c["ax_mps2"][k] / G, "samples", size=3,
        marker={"color": c["speed_mps"][k] * KMH_PER_MPS, "colorscale": SPEED_SCALE, "showscale": True,
                "colorbar": {"title": {"text": "speed [km/h]"}, "thickness": 14}},
        hovertemplate="ay %{x:.2f} g<br>ax %{y:.2f} g<br>%{marker.color:.0f} km/h<extra></extra>",
        showlegend=False,
    ))
    layout = titled({"hovermode": "closest", "yaxis": {**AXIS, "scaleanchor": "x", "scaleratio": 1}},
                    xaxis="lateral ay [g] (left +)", yaxis="longitudinal ax [g] (accelerating +)")
    return [Plot(data, layout, height_px=560)]


# ------------------------------------------------------------------------------------ balance
def phase_understeer_per_lap(a: SessionAnalysis) -> list[tuple[Lap, F64]]:
    """(lap, (3,) time-weighted mean understeer angle of its entry/apex/exit samples, rad) per lap."""
    c = a.columns
    out = []
    for lap in a.laps:  # one row per lap
        s = slice(lap.start_index, lap.end_index)
        out.append((lap, phase_understeer(c["t_s"][s], c["phase"][s], c["understeer_rad"][s])))
    return out


def balance(a: SessionAnalysis) -> list[Plot]:
    """Understeer (front minus rear axle slip angle, + understeer) by lap distance per lap, its mean per
    corner phase per lap, and the study's transient yaw moment around the best lap with its flags."""
    c = a.columns
    if "understeer_rad" not in c:
        raise Unavailable("the results have no understeer angle")
    best = a.best_lap()
    plots: list[Plot] = []
    if best is not None:
        data: list[dict[str, Any]] = []
        for lap, (colour, width) in zip(a.laps, _lap_style(a.laps, best), strict=True):
            s = slice(lap.start_index, lap.end_index)
            data.append(line(a.lap_distance_m[s], c["understeer_rad"][s] * DEG_PER_RAD, _lap_name(lap, best),
                             colour, width=width, legendgroup=f"lap{lap.number}", opacity=_opacity(lap, best)))
        x_title = "lap distance [m]"
    else:
        data = [line(a.distance_m, c["understeer_rad"] * DEG_PER_RAD, "session", "#333")]
        x_title = "distance [m]"
    layout = titled({"annotations": corner_annotations(a.track_corners), "shapes": corner_shapes(a.track_corners)},
                    xaxis=x_title, yaxis="understeer [deg] (+ understeer, - oversteer)")
    plots.append(Plot(data, layout, link="distance", height_px=360))

    rows = phase_understeer_per_lap(a)
    session = a.result.summary.get("understeer_by_phase_rad")
    bars: list[dict[str, Any]] = []
    if isinstance(session, dict):
        bars.append({"type": "bar", "name": "session", "x": list(PHASE_NAMES),
                     "y": np.array([float(session[p]) for p in PHASE_NAMES]) * DEG_PER_RAD,
                     "marker": {"color": "#555"}, "texttemplate": "%{y:.2f}", "textposition": "outside"})
    if rows and best is not None:
        for (lap, means), (colour, _) in zip(rows, _lap_style(a.laps, best), strict=True):
            bars.append({"type": "bar", "name": _lap_name(lap, best), "x": list(PHASE_NAMES),
                         "y": means * DEG_PER_RAD, "marker": {"color": colour}, "legendgroup": f"lap{lap.number}",
                         "texttemplate": "%{y:.2f}", "textposition": "outside"})
    if bars:
        layout = {"barmode": "group", "hovermode": "closest", "xaxis": {**AXIS, "type": "category"}}
        plots.append(Plot(bars, titled(layout, xaxis="corner phase", yaxis="mean understeer [deg]"), height_px=320))

    s = slice(best.start_index, best.end_index) if best else slice(None)
    x = a.lap_distance_m[s] if best else a.distance_m
    yaw = c["yaw_moment_nm"][s]
    flag = c["balance"][s]
    data = [line(x, yaw, "transient yaw moment", "#222", width=0.9)]
    for value, name in ((BALANCE_UNDERSTEER, "understeer"), (BALANCE_OVERSTEER, "oversteer")):
        m = np.flatnonzero(flag == value)
        if m.size:
            m = m[stride(m.size)]
            data.append(markers(x[m], yaw[m], f"flagged {name} (transient)", BALANCE_COLOURS[name], size=4))
    which = f"lap {best.number}" if best else "the session"
    layout = titled({"annotations": corner_annotations(a.track_corners) if best else [],
                     "shapes": corner_shapes(a.track_corners) if best else []},
                    xaxis=f"distance in {which} [m]", yaxis="transient yaw moment Izz·dr/dt [N·m]")
    plots.append(Plot(data, layout, link="distance" if best else "", height_px=340))
    return plots


# --------------------------------------------------------------------------------- attitude
def attitude(a: SessionAnalysis) -> list[Plot]:
    """Roll, pitch and yaw of the fused attitude against time, roll and pitch relative to the road."""
    c = a.columns
    t = c["t_s"]
    data: list[dict[str, Any]] = []
    for k, name in enumerate(("roll", "pitch", "yaw")):
        ax = "" if k == 0 else str(k + 1)
        data.append(line(t, c[f"{name}_rad"] * DEG_PER_RAD, "fused attitude (ENU)", "#0072B2", xaxis=f"x{ax}",
                         yaxis=f"y{ax}", legendgroup="enu", showlegend=k == 0))
        road = f"chassis_{name}_road_rad"
        if road in c:
            data.append(line(t, c[road] * DEG_PER_RAD, "relative to the road (suspension)", "#D55E00",
                             xaxis=f"x{ax}", yaxis=f"y{ax}", legendgroup="road", showlegend=k == 0))
    layout = titled(grid_layout(3, 1, shared_x=True), xaxis3="t [s]", yaxis="roll [deg]", yaxis2="pitch [deg]",
                    yaxis3="yaw [deg] (0 = east)")
    return [Plot(data, layout, link="time", height_px=620)]


def _footprints(centres: F64, quat_xyzw: F64, half_l: float, half_w: float, exaggerate: float) -> F64:
    """(n, 4, 3) corners of car footprints (rectangles in the body x-y plane, ENU m) with roll and pitch
    multiplied by ``exaggerate`` (yaw as is)."""
    e = Rotation.from_quat(quat_xyzw).as_euler("ZYX")
    e[:, 1:] *= exaggerate
    r = Rotation.from_euler("ZYX", e).as_matrix()
    box = np.array([[half_l, half_w, 0.0], [half_l, -half_w, 0.0], [-half_l, -half_w, 0.0], [-half_l, half_w, 0.0]])
    return centres[:, None, :] + np.einsum("nij,kj->nki", r, box)


def attitude_3d(a: SessionAnalysis) -> list[Plot]:
    """The car's footprint every ~1/60 of the best lap (or the session), roll and pitch exaggerated,
    coloured by roll, over the fused 3-D path."""
    lap = a.best_lap()
    i0, i1 = (lap.start_index, lap.end_index) if lap else (0, a.columns["t_s"].size)
    f = a.result.fusion
    p = f.position_enu_m[i0:i1]
    d = np.maximum.accumulate(np.nan_to_num(a.distance_m[i0:i1], nan=0.0))
    if d[-1] - d[0] < 1.0:
        raise Unavailable("the car did not move")
    idx = np.unique(np.searchsorted(d, np.arange(d[0], d[-1], max(10.0, (d[-1] - d[0]) / 60.0))))
    idx = idx[idx < d.size]
    span = float(np.ptp(p[:, :2], axis=0).max())
    scale = max(span / 50.0, 4.0)  # the car enlarged to be seen on the whole track
    exaggerate = 5.0
    boxes = _footprints(p[idx], f.quaternion_xyzw[i0:i1][idx], 0.96 * scale, 0.4 * scale, exaggerate)
    roll = a.columns["roll_rad"][i0:i1][idx] * DEG_PER_RAD
    lim = max(float(np.max(np.abs(roll))), 0.1)
    n = idx.size
    base = 4 * np.arange(n)
    verts = boxes.reshape(-1, 3)
    mesh = {
        "type": "mesh3d", "name": "car (roll, pitch x5)", "x": verts[:, 0], "y": verts[:, 1], "z": verts[:, 2],
        "i": np.concatenate([base, base]), "j": np.concatenate([base + 1, base + 2]),
        "k": np.concatenate([base + 2, base + 3]),
        "intensity": np.repeat(roll, 4), "colorscale": "RdBu", "cmin": -lim, "cmax": lim, "reversescale": True,
        "colorbar": {"title": {"text": "roll [deg]"}, "thickness": 14}, "flatshading": True,
        "hovertemplate": "roll %{intensity:.2f} deg<extra></extra>",
    }
    k = stride(p.shape[0], 3_000)
    path = {"type": "scatter3d", "mode": "lines", "name": "CoG path", "x": p[k, 0], "y": p[k, 1], "z": p[k, 2],
            "line": {"color": "#888", "width": 2}, "hoverinfo": "skip"}
    ext = np.ptp(p[:, :2], axis=0)
    z_mid = float(np.mean(p[:, 2]))
    scene = {
        "xaxis": {**AXIS, "title": {"text": "east [m]"}}, "yaxis": {**AXIS, "title": {"text": "north [m]"}},
        "zaxis": {**AXIS, "title": {"text": "up [m]"}, "range": [z_mid - span / 8, z_mid + span / 8]},
        "aspectmode": "manual",
        "aspectratio": {"x": float(ext[0] / span), "y": float(ext[1] / span), "z": 0.25},
    }
    return [Plot([path, mesh], {"scene": scene, "hovermode": "closest", "margin": {"l": 0, "r": 0, "t": 10, "b": 0}},
                 height_px=600)]


def rotation_matrix(a: SessionAnalysis) -> list[Plot]:
    """The nine terms of the body-to-ENU rotation matrix against time."""
    t = a.columns["t_s"]
    r = Rotation.from_quat(a.result.fusion.quaternion_xyzw).as_matrix()
    data = []
    layout = grid_layout(3, 3, shared_x=True, showlegend=False, hovermode="x")
    for i in range(3):
        for j in range(3):
            cell = 3 * i + j + 1
            ax = "" if cell == 1 else str(cell)
            name = f"R{i + 1}{j + 1} (ENU {'ENU'[i]} ← body {'xyz'[j]})"
            data.append(line(t, r[:, i, j], name, "#333", width=0.9, xaxis=f"x{ax}", yaxis=f"y{ax}"))
            layout[f"yaxis{ax}"] = axis(f"R{i + 1}{j + 1} [-]", range=[-1.05, 1.05])
    for j in range(3):
        titled(layout, **{f"xaxis{7 + j}": "t [s]"})
    return [Plot(data, layout, link="time", height_px=560)]


def kinematics(a: SessionAnalysis) -> list[Plot]:
    """Fused position, velocity and acceleration (gravity removed) per ENU axis against time, with the
    raw GPS fixes on the position row."""
    f = a.result.fusion
    t = a.columns["t_s"]
    rows = (("position", f.position_enu_m, 1.0, "m"), ("velocity", f.velocity_enu_mps, KMH_PER_MPS, "km/h"),
            ("acceleration", f.accel_enu_mps2, 1.0 / G, "g"))
    colours = ("#0072B2", "#D55E00", "#009E73")
    layout = grid_layout(3, 3, shared_x=True)
    data: list[dict[str, Any]] = []
    for i, (name, arr, scale, unit) in enumerate(rows):
        for j, direction in enumerate(("east", "north", "up")):
            cell = 3 * i + j + 1
            ax = "" if cell == 1 else str(cell)
            data.append(line(t, arr[:, j] * scale, f"{name} {direction}", colours[j], width=0.9, xaxis=f"x{ax}",
                             yaxis=f"y{ax}", showlegend=False))
            titled(layout, **{f"yaxis{ax}": f"{name} {direction} [{unit}]"})
    if f.gps_enu_m.size:
        k = stride(f.gps_t_s.size, GPS_POINTS)
        g = f.gps_t_s[k] - f.t_s[0]
        for j in range(3):
            ax = "" if j == 0 else str(j + 1)
            data.append(markers(g, f.gps_enu_m[k, j], "GPS fix (antenna)", "#777", size=2.5, xaxis=f"x{ax}",
                                yaxis=f"y{ax}", legendgroup="gps", showlegend=j == 0))
    for j in range(3):
        titled(layout, **{f"xaxis{7 + j}": "t [s]"})
    return [Plot(data, layout, link="time", height_px=640)]


FIGURES: tuple[PlotSpec, ...] = (
    PlotSpec("track", "Track map",
             "Fused CoG track coloured by speed; square = start/finish gate; T1, T2… the corners at the best "
             "lap's apexes. Scroll to zoom, drag to pan; GPS fixes in the legend.", track_map),
    PlotSpec("laps", "Laps by distance",
             "Pick the channel in the menu and the laps in the legend (best lap thick); below, each lap's time "
             "delta to the best lap (positive = behind). Cursor and zoom are shared with the other distance "
             "plots.", laps_by_distance),
    PlotSpec("gg", "g-g diagram",
             "Body-frame acceleration with gravity removed, coloured by speed; circles at 1, 2 and 3 g.", gg_diagram),
    PlotSpec("balance", "Balance",
             "Understeer angle (front minus rear axle slip angle; positive = understeer in either direction) by "
             "lap distance and its mean per corner phase; below, the study's transient yaw moment (Izz × yaw "
             "acceleration, flagged beyond its threshold: turn-in and unwinding, not steady balance).", balance),
    PlotSpec("attitude", "Attitude",
             "Roll, pitch and yaw of the fused attitude, and roll/pitch relative to the road from the ride "
             "heights.", attitude),
    PlotSpec("attitude3d", "3-D chassis attitude",
             "The car's footprint along the best lap, roll and pitch × 5, car enlarged, coloured by roll; drag "
             "to rotate.", attitude_3d),
    PlotSpec("rotation", "Rotation matrix", "The nine terms of the body-to-ENU rotation matrix.", rotation_matrix),
    PlotSpec("kinematics", "Position, velocity, acceleration",
             "Fused state per ENU axis; grey dots are the raw GPS fixes.", kinematics),
)
"""This module's figures, in page order."""
