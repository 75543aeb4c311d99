"""The report's chassis figures: absolute ride heights by lap distance and time, the aero platform (ride
height against speed), roll and pitch gradients, corner loads and tyre forces, aero from the
potentiometers, slip, transmissibility and damper velocity histograms.

Each ``build_*`` takes a :class:`~suspension_analysis.report.analysis.SessionAnalysis` and returns plotly.js
figures (:class:`~suspension_analysis.report.plots.base.Plot`), or raises
:class:`~suspension_analysis.report.plots.base.Unavailable` with the reason. Numbers shown are the
pipeline's and the summary's (the same functions compute them), never recomputed another way. Colours:
one per corner (:data:`~suspension_analysis.report.style.CORNER_COLOURS`), laps in viridis order with the
best lap drawn wide and dark.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.ride_height import attitude_gradient_deg_per_g
from suspension_analysis.chassis.transmissibility import base_excitation_magnitude, damper_histograms, sprung_body
from suspension_analysis.report.plots.base import (
    AXIS,
    KMH_PER_MPS,
    G,
    Plot,
    PlotSpec,
    Unavailable,
    axis,
    grid_layout,
    line,
    markers,
    stride,
    titled,
)
from suspension_analysis.report.style import BEST_LAP_COLOUR, CORNER_COLOURS, CORNER_LABELS, lap_colours
from suspension_analysis.report.units import lap_time_text

if TYPE_CHECKING:
    from suspension_analysis.report.analysis import SessionAnalysis
    from suspension_analysis.report.laps import Lap

F64 = npt.NDArray[np.float64]

"""``"fl"`` → ``"front left"`` etc."""

GRADIENT_MIN_ACCEL_MPS2 = 2.0
"""Samples fitted for the roll and pitch gradients: ``|a| >= 2 m/s²`` (as in ``summary.json``)."""

RIDE_SPEED_BIN_KMH = 10.0
"""Width of the speed bins of the aero-platform figure, km/h."""
RIDE_SPEED_MIN_SAMPLES = 20
"""A speed bin needs at least this many samples for its mean to be drawn."""

AERO_RIDE_MIN_SPEED_MPS = 30.0
"""Speed above which the CzA-against-ride-height panels use a sample (below it q is too small)."""

SATURATED_MARKS = 3_000
"""At most this many saturated-sample marks per corner."""


def _lap_style(a: SessionAnalysis, i: int, lap: Lap) -> dict[str, Any]:
    """Line width, colour and opacity of a lap: the best lap wide, dark and opaque, the others thin."""
    best = a.best_lap()
    is_best = best is not None and lap.number == best.number
    return {
        "colour": BEST_LAP_COLOUR if is_best else lap_colours(len(a.laps))[i],
        "width": 2.2 if is_best else 1.0,
        "opacity": 1.0 if is_best else 0.65,
        "name": f"lap {lap.number} ({lap_time_text(lap.time_s)}){' best' if is_best else ''}",
    }


def _column(a: SessionAnalysis, name: str) -> F64:
    c = a.columns
    if name not in c:
        raise Unavailable(f"the results have no {name} column")
    return c[name]


def _best_or_session(a: SessionAnalysis) -> tuple[slice, F64, str, str]:
    """``(rows, x, x title, link)``: the best lap by lap distance (linked with the other distance plots),
    else the whole session by time."""
    lap = a.best_lap()
    if lap is None:
        return slice(None), a.columns["t_s"], "t [s]", ""
    s = slice(lap.start_index, lap.end_index)
    return s, a.lap_distance_m[s], f"distance in lap {lap.number} (best, {lap_time_text(lap.time_s)}) [m]", "distance"


def _hline(y: float, text: str, xref: str = "paper", yref: str = "y") -> dict[str, Any]:
    """A dashed horizontal line across a subplot (layout shape), labelled at its right end."""
    return {
        "type": "line", "xref": f"{xref} domain" if xref != "paper" else "paper", "yref": yref,
        "x0": 0, "x1": 1, "y0": y, "y1": y, "line": {"color": "#c00", "width": 1, "dash": "dash"},
        "label": {"text": text, "textposition": "end", "font": {"size": 10, "color": "#c00"}},
    }


def _vline(x: float, xref: str, yref: str, colour: str = "#555", text: str = "") -> dict[str, Any]:
    """A dashed vertical line over a whole subplot (layout shape), optionally labelled at its top."""
    shape: dict[str, Any] = {
        "type": "line", "xref": xref, "yref": f"{yref} domain", "x0": x, "x1": x, "y0": 0, "y1": 1,
        "line": {"color": colour, "width": 1, "dash": "dash"},
    }
    if text:
        shape["label"] = {"text": text, "textposition": "end", "font": {"size": 9, "color": colour}}
    return shape


def _lap_marks(a: SessionAnalysis) -> list[dict[str, Any]]:
    """Dotted vertical lines at the lap ends across a whole time-axis figure (layout shapes)."""
    return [
        {"type": "line", "xref": "x", "yref": "paper", "x0": lap.end_s, "x1": lap.end_s, "y0": 0, "y1": 1,
         "line": {"color": "#aaa", "width": 0.8, "dash": "dot"}}
        for lap in a.laps
    ]


def _cell(k: int) -> tuple[str, str]:
    """Axis names (``x``/``y``, ``x2``/``y2``…) of subplot ``k`` (1-based)."""
    suffix = "" if k == 1 else str(k)
    return f"x{suffix}", f"y{suffix}"


# ------------------------------------------------------------------------------------ ride heights
def build_ride_heights(a: SessionAnalysis) -> list[Plot]:
    """Absolute ride height at the four ride-height points by lap distance (every lap, one subplot per
    point) and against time (whole session, with heave and rake), the bottoming threshold drawn."""
    c = a.columns
    names = [f"ride_height_abs_{s}_m" for s in CORNER_SUFFIXES]
    rh = np.stack([_column(a, n) for n in names], axis=1) * 1e3
    if not np.isfinite(rh).any():
        raise Unavailable("no ride height was estimated")
    limit_mm = 1e3 * a.vehicle.geometry.bottoming_ride_height_m
    method = "" if a.has_travel else " (kinematic method: no potentiometers in the bag)"
    plots: list[Plot] = []
    if a.laps:
        layout = grid_layout(4, 1, shared_x=True, title={"text": "Absolute ride height by lap distance" + method})
        shapes = []
        data: list[dict[str, Any]] = []
        for k, s in enumerate(CORNER_SUFFIXES, start=1):
            xa, ya = _cell(k)
            titled(layout, **{f"yaxis{'' if k == 1 else k}": f"{s.upper()} [mm]"})
            shapes.append(_hline(limit_mm, "bottoming" if k == 1 else "", yref=ya))
            for i, lap in enumerate(a.laps):
                st = _lap_style(a, i, lap)
                rows = slice(lap.start_index, lap.end_index)
                data.append(line(
                    a.lap_distance_m[rows], rh[rows, k - 1], st["name"], st["colour"], width=st["width"],
                    opacity=st["opacity"], xaxis=xa, yaxis=ya, legendgroup=f"lap{lap.number}",
                    showlegend=k == 1,
                ))
        titled(layout, xaxis4="distance in lap [m]")
        layout["shapes"] = shapes
        plots.append(Plot(data, layout, link="distance", height_px=720))
    t = c["t_s"]
    layout = grid_layout(2, 1, shared_x=True, title={"text": "Absolute ride height and heave/rake against time"})
    data = [line(t, rh[:, k], CORNER_LABELS[s], CORNER_COLOURS[s]) for k, s in enumerate(CORNER_SUFFIXES)]
    data += [
        line(t, c["heave_m"] * 1e3, "heave (mean change)", "#222", xaxis="x2", yaxis="y2"),
        line(t, c["rake_m"] * 1e3, "rake change (rear − front)", "#8e44ad", xaxis="x2", yaxis="y2"),
    ]
    titled(layout, yaxis="ride height above road [mm]", yaxis2="change from static [mm]", xaxis2="t [s]")
    layout["shapes"] = [_hline(limit_mm, "bottoming"), *_lap_marks(a)]
    plots.append(Plot(data, layout, height_px=520))
    return plots


def binned_mean(x: npt.ArrayLike, y: npt.ArrayLike, width: float, min_samples: int = 1) -> tuple[F64, F64, F64]:
    """Mean of ``y`` in bins of ``x`` of ``width`` (edges at multiples of ``width``), NaN pairs skipped.

    Returns:
        (centres, means, counts) of the bins holding at least ``min_samples`` samples, in increasing x.
    """
    xa = np.asarray(x, np.float64)
    ya = np.asarray(y, np.float64)
    ok = np.isfinite(xa) & np.isfinite(ya)
    if not ok.any():
        return np.empty(0), np.empty(0), np.empty(0)
    idx = np.floor(xa[ok] / width).astype(np.int64)
    lo = int(idx.min())
    counts = np.bincount(idx - lo).astype(np.float64)
    sums = np.bincount(idx - lo, weights=ya[ok])
    keep = counts >= max(1, min_samples)
    centres = np.asarray((np.flatnonzero(keep) + lo + 0.5) * width, np.float64)
    return centres, sums[keep] / counts[keep], counts[keep]


def axle_ride_heights_mm(a: SessionAnalysis) -> tuple[F64, F64]:
    """(N,) front and rear axle mean absolute ride height, mm (mean of the two points of the axle)."""
    rh = [_column(a, f"ride_height_abs_{s}_m") for s in CORNER_SUFFIXES]
    return 0.5e3 * (rh[0] + rh[1]), 0.5e3 * (rh[2] + rh[3])


def build_ride_speed(a: SessionAnalysis) -> list[Plot]:
    """Front and rear axle mean absolute ride height against speed (km/h): samples and their mean per
    :data:`RIDE_SPEED_BIN_KMH` bin, with the bottoming threshold."""
    front, rear = axle_ride_heights_mm(a)
    v = a.columns["speed_mps"] * KMH_PER_MPS
    if not (np.isfinite(front).any() or np.isfinite(rear).any()):
        raise Unavailable("no ride height was estimated")
    layout = grid_layout(1, 2, title={"text": "Aero platform: axle ride height against speed"})
    data: list[dict[str, Any]] = []
    colours = (CORNER_COLOURS["fl"], CORNER_COLOURS["rl"])
    for k, (name, rh) in enumerate((("front", front), ("rear", rear)), start=1):
        xa, ya = _cell(k)
        k_ = stride(v.size)
        data.append(markers(v[k_], rh[k_], f"{name} samples", colours[k - 1], size=3, opacity=0.35,
                            xaxis=xa, yaxis=ya, hoverinfo="skip"))
        centres, means, _ = binned_mean(v, rh, RIDE_SPEED_BIN_KMH, RIDE_SPEED_MIN_SAMPLES)
        data.append(line(centres, means, f"{name} mean per {RIDE_SPEED_BIN_KMH:.0f} km/h", "#111", width=2.2,
                         reduce=False, mode="lines+markers", xaxis=xa, yaxis=ya))
        titled(layout, **{f"xaxis{'' if k == 1 else k}": "speed [km/h]",
                          f"yaxis{'' if k == 1 else k}": f"{name} axle ride height [mm]"})
    limit_mm = 1e3 * a.vehicle.geometry.bottoming_ride_height_m
    layout["shapes"] = [_hline(limit_mm, "bottoming", xref="x", yref="y"), _hline(limit_mm, "", xref="x2", yref="y2")]
    return [Plot(data, layout, height_px=420)]


def attitude_gradients(a: SessionAnalysis) -> dict[str, tuple[float, float]]:
    """``{"roll"|"pitch": (gradient deg/g, intercept deg)}`` of the road-relative roll against ``a_y`` and
    pitch against braking ``-a_x`` in g: the slope is :func:`attitude_gradient_deg_per_g` (what
    ``summary.json`` reports), the intercept the least-squares one of the same samples."""
    c = a.columns
    out: dict[str, tuple[float, float]] = {}
    for name, acc, ang in (("roll", c["ay_mps2"], c["chassis_roll_road_rad"]),
                           ("pitch", -c["ax_mps2"], c["chassis_pitch_road_rad"])):
        slope = attitude_gradient_deg_per_g(acc, ang, GRADIENT_MIN_ACCEL_MPS2)
        m = np.isfinite(acc) & np.isfinite(ang) & (np.abs(acc) >= GRADIENT_MIN_ACCEL_MPS2)
        # least-squares line with intercept: b = mean(y) - slope mean(x)
        icpt = float(np.mean(np.degrees(ang[m])) - slope * np.mean(acc[m] / G)) if np.isfinite(slope) else np.nan
        out[name] = (slope, icpt)
    return out


def build_gradients(a: SessionAnalysis) -> list[Plot]:
    """Roll (relative to the road) against lateral g and pitch against braking g, with the fitted
    gradients of ``summary.json``."""
    c = a.columns
    grads = attitude_gradients(a)
    layout = grid_layout(1, 2, hovermode="closest", title={"text": "Roll and pitch gradients"})
    data: list[dict[str, Any]] = []
    for k, (name, acc, ang, xt, yt) in enumerate((
        ("roll", c["ay_mps2"], c["chassis_roll_road_rad"], "lateral ay [g] (left +)", "roll [deg] (right down +)"),
        ("pitch", -c["ax_mps2"], c["chassis_pitch_road_rad"], "braking −ax [g]", "pitch [deg] (nose down +)"),
    ), start=1):
        xa, ya = _cell(k)
        k_ = stride(acc.size)
        g = acc / G
        data.append(markers(g[k_], np.degrees(ang[k_]), f"{name} samples", "#4477aa", size=3, opacity=0.35,
                            xaxis=xa, yaxis=ya))
        slope, icpt = grads[name]
        if np.isfinite(slope):
            fit = np.array([np.nanmin(g), np.nanmax(g)])
            data.append(line(fit, icpt + slope * fit, f"{name} gradient {slope:.3f} °/g", "#c00", width=2.0,
                             reduce=False, xaxis=xa, yaxis=ya))
        titled(layout, **{f"xaxis{'' if k == 1 else k}": xt, f"yaxis{'' if k == 1 else k}": yt})
    return [Plot(data, layout, height_px=420)]


# ------------------------------------------------------------------------------------ loads, slip
def _load_rows(a: SessionAnalysis, rows: slice, x: F64, xt: str, link: str, title: str) -> Plot:
    c = a.columns
    layout = grid_layout(3, 1, shared_x=True, title={"text": title})
    data: list[dict[str, Any]] = []
    pot = a.has_travel and all(f"fz_pot_{s}_n" in c for s in CORNER_SUFFIXES)
    for s in CORNER_SUFFIXES:
        col = CORNER_COLOURS[s]
        data.append(line(x, c[f"fz_{s}_n"][rows] * 1e-3, f"{CORNER_LABELS[s]}", col, legendgroup=s))
        if pot:
            data.append(line(x, c[f"fz_pot_{s}_n"][rows] * 1e-3, f"{CORNER_LABELS[s]} potentiometers", col,
                             width=0.8, line={"dash": "dot"}, legendgroup=s))
        data.append(line(x, c[f"fx_{s}_n"][rows] * 1e-3, CORNER_LABELS[s], col, xaxis="x2", yaxis="y2",
                         legendgroup=s, showlegend=False))
        data.append(line(x, c[f"fy_{s}_n"][rows] * 1e-3, CORNER_LABELS[s], col, xaxis="x3", yaxis="y3",
                         legendgroup=s, showlegend=False))
    titled(layout, yaxis="Fz [kN]", yaxis2="Fx [kN]", yaxis3="Fy [kN]", xaxis3=xt)
    if not link:
        layout["shapes"] = _lap_marks(a)
    return Plot(data, layout, link=link, height_px=680)


def build_loads(a: SessionAnalysis) -> list[Plot]:
    """Fused vertical load (and the potentiometers' alone, dotted), Fx and Fy per wheel: the best lap by
    distance and the whole session by time."""
    rows, x, xt, link = _best_or_session(a)
    plots = [_load_rows(a, rows, x, xt, link, "Corner loads and tyre forces (ISO-W axes of each wheel)")]
    if link:
        plots.append(_load_rows(a, slice(None), a.columns["t_s"], "t [s]", "", "Whole session against time"))
    return plots


def _slip_rows(a: SessionAnalysis, rows: slice, x: F64, xt: str, link: str, title: str) -> Plot:
    c = a.columns
    layout = grid_layout(2, 1, shared_x=True, title={"text": title})
    data: list[dict[str, Any]] = []
    for s in CORNER_SUFFIXES:
        col = CORNER_COLOURS[s]
        alpha = np.degrees(c[f"slip_angle_{s}_rad"][rows])
        kappa = 100.0 * c[f"slip_ratio_{s}"][rows]
        data.append(line(x, alpha, CORNER_LABELS[s], col, legendgroup=s))
        data.append(line(x, kappa, CORNER_LABELS[s], col, xaxis="x2", yaxis="y2", legendgroup=s, showlegend=False))
        sat = np.flatnonzero(c[f"saturated_{s}"][rows] > 0.5)
        if sat.size:
            k = sat[stride(sat.size, SATURATED_MARKS)]
            mark = {"symbol": "x", "size": 5}
            data.append(markers(x[k], alpha[k], f"{CORNER_LABELS[s]} saturated", col, marker=mark,
                                legendgroup=s, showlegend=False))
            data.append(markers(x[k], kappa[k], f"{CORNER_LABELS[s]} saturated", col, marker=mark,
                                xaxis="x2", yaxis="y2", legendgroup=s, showlegend=False))
    titled(layout, yaxis="slip angle α [deg]", yaxis2="slip ratio κ [%]", xaxis2=xt)
    if not link:
        layout["shapes"] = _lap_marks(a)
    return Plot(data, layout, link=link, height_px=520)


def build_slip(a: SessionAnalysis) -> list[Plot]:
    """Slip angle (deg) and slip ratio (%) per corner, saturated samples crossed: best lap by distance and
    the whole session by time."""
    rows, x, xt, link = _best_or_session(a)
    plots = [_slip_rows(a, rows, x, xt, link, "Slip angle and slip ratio per corner (× = saturated)")]
    if link:
        plots.append(_slip_rows(a, slice(None), a.columns["t_s"], "t [s]", "", "Whole session against time"))
    return plots


# ----------------------------------------------------------------------------------------- aero
def build_aero(a: SessionAnalysis) -> list[Plot]:
    """Axle downforce the potentiometers see against speed (km/h) with the vehicle file's and the fitted
    CzA, and each axle's CzA against its ride-height change (v > 30 m/s)."""
    c = a.columns
    df = a.result.chassis.downforce_pot_n
    if df.shape[0] != c["t_s"].size or not np.isfinite(df).any():
        raise Unavailable("needs /suspension/travel (potentiometers): no downforce without them")
    v = c["speed_mps"]
    rho = a.vehicle.aero.air_density_kg_per_m3
    q = 0.5 * rho * v * v
    pot = a.result.chassis.potentiometer
    fit = None if pot is None else pot.aero_fit
    vv = np.linspace(0.0, float(np.nanmax(v)), 100)
    fast = v > AERO_RIDE_MIN_SPEED_MPS
    layout = grid_layout(2, 2, hovermode="closest", title={"text": "Aero from the potentiometers"})
    data: list[dict[str, Any]] = []
    k = stride(v.size)
    for j, (axle, sides) in enumerate((("front", ("fl", "fr")), ("rear", ("rl", "rr")))):
        xa, ya = _cell(1 + j)
        data.append(markers(v[k] * KMH_PER_MPS, 1e-3 * df[k, j], f"{axle} potentiometers", "#4477aa", size=3,
                            opacity=0.4, xaxis=xa, yaxis=ya))
        cza_file = float(a.vehicle.aero.cza_m2[j])
        data.append(line(vv * KMH_PER_MPS, 1e-3 * 0.5 * rho * vv**2 * cza_file,
                         f"{axle} vehicle file CzA {cza_file:.2f}", "#000", reduce=False, line={"dash": "dash"},
                         xaxis=xa, yaxis=ya))
        if fit is not None:
            cz = fit.cza_front_m2 if j == 0 else fit.cza_rear_m2
            sd = fit.cza_front_std_m2 if j == 0 else fit.cza_rear_std_m2
            data.append(line(vv * KMH_PER_MPS, 1e-3 * 0.5 * rho * vv**2 * cz, f"{axle} fit CzA {cz:.2f} ± {sd:.2f}",
                             "#c00", width=1.8, reduce=False, xaxis=xa, yaxis=ya))
        suffix = "" if j == 0 else "2"
        titled(layout, **{f"xaxis{suffix}": "speed [km/h]", f"yaxis{suffix}": f"{axle} downforce [kN]"})
        rh = 0.5 * (c[f"ride_height_{sides[0]}_m"] + c[f"ride_height_{sides[1]}_m"])
        m = fast & np.isfinite(rh) & np.isfinite(df[:, j])
        xa, ya = _cell(3 + j)
        if m.any():
            kk = np.flatnonzero(m)[stride(int(m.sum()))]
            data.append(markers(1e3 * rh[kk], df[kk, j] / q[kk], f"{axle} CzA", None, size=3, xaxis=xa, yaxis=ya,
                                marker={"color": v[kk] * KMH_PER_MPS, "colorscale": "Plasma", "showscale": j == 1,
                                        "colorbar": {"title": {"text": "km/h"}, "len": 0.45, "y": 0.22}}))
        data.append(line(np.array([np.nanmin(1e3 * rh), np.nanmax(1e3 * rh)]), np.full(2, cza_file),
                         f"{axle} vehicle file CzA", "#000", reduce=False, line={"dash": "dash"}, xaxis=xa, yaxis=ya,
                         showlegend=False))
        titled(layout, **{f"xaxis{3 + j}": f"{axle} ride-height change [mm]", f"yaxis{3 + j}": f"{axle} CzA [m²]"})
    return [Plot(data, layout, height_px=700)]


# ------------------------------------------------------------------------------ transmissibility
def frequency_references(a: SessionAnalysis) -> dict[str, F64]:
    """The vehicle file's figures the fitted natural frequencies compare with, Hz: ``"body_modes"`` (3,)
    the sprung body on its springs and anti-roll bars with the wheels held (what the chassis/wheel
    transmissibility resonates at), ``"ride"`` (4,) the file's ride frequency per corner (wheel rate and
    tyre in series with the sprung corner mass: the body relative to the road)."""
    return {"body_modes": sprung_body(a.vehicle).mode_frequencies_hz(), "ride": a.vehicle.ride_frequency_hz()}


def transmissibility_table(a: SessionAnalysis) -> list[dict[str, float | str]]:
    """Per corner: the measured fit (``fn_hz``, ``zeta``), the expected one from the vehicle file for the
    same wheel motions (``expected_fn_hz``, ``expected_zeta``) and the file's ride frequency (``ride_hz``)."""
    trans = a.result.chassis.transmissibility or []
    ride = a.vehicle.ride_frequency_hz()
    return [
        {"corner": s, "fn_hz": tr.natural_frequency_hz, "zeta": tr.damping_ratio,
         "expected_fn_hz": tr.expected_natural_frequency_hz, "expected_zeta": tr.expected_damping_ratio,
         "ride_hz": float(ride[k])}
        for k, (s, tr) in enumerate(zip(CORNER_SUFFIXES, trans, strict=True))
    ]


def build_transmissibility(a: SessionAnalysis) -> list[Plot]:
    """|chassis / wheel| vertical acceleration per corner (H1) with the fitted single-degree-of-freedom
    curve and natural frequency, the curve the vehicle file expects for the same wheel motions (dotted),
    the coherence, and a table of the measured and expected natural frequencies with the file's figures."""
    trans = a.result.chassis.transmissibility
    if trans is None:
        raise Unavailable(
            "needs /suspension/travel (potentiometers); the bag has none"
            if not a.has_travel
            else "the session is too short for a transmissibility estimate"
        )
    ref = frequency_references(a)
    layout = grid_layout(1, 2, hovermode="closest", title={"text": "Transmissibility per corner"})
    layout["xaxis"] = {**AXIS, "type": "log", "title": {"text": "frequency [Hz]"}}
    layout["yaxis"] = {**AXIS, "type": "log", "title": {"text": "|chassis / wheel| [-]"},
                       "tickvals": [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10]}
    layout["xaxis2"] = {**AXIS, "type": "log", "title": {"text": "frequency [Hz]"}}
    layout["yaxis2"] = axis("coherence [-]", range=[0, 1.05])
    data: list[dict[str, Any]] = []
    shapes = []
    for s, tr in zip(CORNER_SUFFIXES, trans, strict=True):
        col = CORNER_COLOURS[s]
        f = tr.frequency_hz
        keep = f > 0
        fn = tr.natural_frequency_hz
        label = f"{CORNER_LABELS[s]} fn {fn:.1f} Hz ζ {tr.damping_ratio:.2f}" if np.isfinite(fn) \
            else f"{CORNER_LABELS[s]} (no coherent peak)"
        data.append(line(f[keep], tr.magnitude[keep], label, col, reduce=False, legendgroup=s))
        data.append(line(f[keep], tr.coherence[keep], CORNER_LABELS[s], col, reduce=False, xaxis="x2", yaxis="y2",
                         legendgroup=s, showlegend=False))
        if tr.expected_magnitude.size == f.size:
            data.append(line(f[keep], tr.expected_magnitude[keep], f"{CORNER_LABELS[s]} expected (vehicle file)", col,
                             width=1.0, reduce=False, line={"dash": "dot"}, legendgroup=s, showlegend=False))
        if np.isfinite(fn):
            ff = f[keep]
            data.append(line(ff, base_excitation_magnitude(ff, fn, tr.damping_ratio), f"{CORNER_LABELS[s]} fit",
                             col, width=0.8, reduce=False, line={"dash": "dash"}, legendgroup=s, showlegend=False))
            shapes.append(_vline(fn, "x", "y", col))
    layout["shapes"] = shapes
    plots = [Plot(data, layout, height_px=440)]
    rows = transmissibility_table(a)

    def hz(x: float | str) -> str:
        return f"{x:.2f}" if isinstance(x, float) and np.isfinite(x) else "–"

    modes = " / ".join(f"{m:.1f}" for m in ref["body_modes"])
    table = {
        "type": "table",
        "header": {"values": ["corner", "fn measured [Hz]", "ζ measured", "fn expected [Hz]", "ζ expected",
                              "ride frequency, file [Hz]"],
                   "fill": {"color": "#eee"}, "align": "left"},
        "cells": {"values": [[CORNER_LABELS[str(r["corner"])] for r in rows],
                             [hz(r["fn_hz"]) for r in rows], [hz(r["zeta"]) for r in rows],
                             [hz(r["expected_fn_hz"]) for r in rows], [hz(r["expected_zeta"]) for r in rows],
                             [hz(r["ride_hz"]) for r in rows]], "align": "left"},
    }
    plots.append(Plot([table], {"title": {"text": f"Natural frequency per corner (body modes on the wheels, file: "
                                                  f"{modes} Hz)"}, "margin": {"l": 8, "r": 8, "t": 36, "b": 8}},
                      height_px=200))
    return plots


# ----------------------------------------------------------------------------------------- dampers
def lap_damper_histograms(a: SessionAnalysis) -> list[tuple[str, list[Any]]]:
    """``[(label, one DamperHistogram per corner)]``: the whole session (the pipeline's histograms) then
    each lap's, split at the vehicle file's knees by the same function."""
    hist = a.result.chassis.damper
    pot = a.result.chassis.potentiometer
    if hist is None or pot is None:
        raise Unavailable("needs /suspension/travel (potentiometers); the bag has none")
    d = a.vehicle.dampers
    out: list[tuple[str, list[Any]]] = [("session", list(hist))]
    for lap in a.laps:
        rows = slice(lap.start_index, lap.end_index)
        out.append((f"lap {lap.number}", damper_histograms(pot.damper_velocity_mps[rows], d.knee_bump_mps,
                                                           d.knee_rebound_mps)))
    return out


def _velocity_span_mps(hists: list[Any], share: float = 99.8) -> float:
    """Half-width of the damper velocity axis, m/s: the bin edge inside which ``share`` % of every corner's
    samples lie, at least three times the largest knee (so that both knees show with the high-speed side)."""
    span = 0.0
    for h in hists:
        edges = h.bin_edges_mps
        centre = np.abs(0.5 * (edges[1:] + edges[:-1]))
        order = np.argsort(centre, kind="stable")
        inside = np.cumsum(h.percent[order])
        k = int(np.searchsorted(inside, share * inside[-1] / 100.0)) if inside[-1] > 0 else len(order) - 1
        span = max(span, float(centre[order][min(k, len(order) - 1)]) + float(np.diff(edges).max()))
        span = max(span, 3.0 * max(h.knee_bump_mps, h.knee_rebound_mps))
    return min(span, float(np.max(np.abs(hists[0].bin_edges_mps))))


def build_dampers(a: SessionAnalysis) -> list[Plot]:
    """Damper velocity histogram per corner (mm/s, bump positive), one trace per lap and the session,
    with the vehicle file's bump and rebound knees marked."""
    sets = lap_damper_histograms(a)
    session = sets[0][1]
    layout = grid_layout(2, 2, hovermode="closest",
                         title={"text": "Damper velocity histograms (share of time per bin)"})
    data: list[dict[str, Any]] = []
    shapes: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    n_laps = len(sets) - 1
    for k, s in enumerate(CORNER_SUFFIXES, start=1):
        xa, ya = _cell(k)
        for j, (label, hs) in enumerate(sets):
            h = hs[k - 1]
            centres = 0.5e3 * (h.bin_edges_mps[1:] + h.bin_edges_mps[:-1])
            is_session = j == 0
            colour = BEST_LAP_COLOUR if is_session else lap_colours(n_laps)[j - 1]
            trace = line(centres, h.percent, label, colour, width=2.0 if is_session else 1.0, reduce=False,
                         xaxis=xa, yaxis=ya, legendgroup=label, showlegend=k == 1,
                         line={"shape": "hvh"}, hovertemplate="%{x:.0f} mm/s: %{y:.1f} %<extra>" + label + "</extra>")
            if is_session:
                trace.update(fill="tozeroy", fillcolor="rgba(80,80,80,0.15)")
            data.append(trace)
        h0 = session[k - 1]
        shapes.append(_vline(1e3 * h0.knee_bump_mps, xa, ya, "#c00"))
        shapes.append(_vline(-1e3 * h0.knee_rebound_mps, xa, ya, "#c00"))
        annotations.append({
            "xref": f"{xa} domain", "yref": f"{ya} domain", "x": 0.0, "y": 1.0, "showarrow": False,
            "xanchor": "left", "yanchor": "bottom", "font": {"size": 10},
            "text": (f"<b>{CORNER_LABELS[s]}</b> (knees −{1e3 * h0.knee_rebound_mps:.0f} / +"
                     f"{1e3 * h0.knee_bump_mps:.0f} mm/s): bump {h0.bump_low:.0f} % low / {h0.bump_high:.0f} % high, "
                     f"rebound {h0.rebound_low:.0f} % low / {h0.rebound_high:.0f} % high"),
        })
        titled(layout, **{f"yaxis{'' if k == 1 else k}": "time [%]"})
    titled(layout, xaxis3="damper velocity [mm/s] (bump +)", xaxis4="damper velocity [mm/s] (bump +)")
    span = 1e3 * _velocity_span_mps(session)
    for k in range(1, 5):
        layout[f"xaxis{'' if k == 1 else k}"]["range"] = [-span, span]
    layout["shapes"] = shapes
    layout["annotations"] = annotations
    return [Plot(data, layout, height_px=640)]


FIGURES: tuple[PlotSpec, ...] = (
    PlotSpec(
        "ride",
        "Ride heights",
        "Absolute ride height (floor above the road: static from the vehicle file plus the change) at the four "
        "ride-height points, every lap by lap distance (best lap black) and the whole session against time; "
        "the dashed red line is the vehicle file's bottoming threshold (geometry.bottoming_ride_height_m).",
        build_ride_heights,
    ),
    PlotSpec(
        "ride_speed",
        "Aero platform: ride height against speed",
        f"Mean absolute ride height of each axle against speed, every sample and the mean per "
        f"{RIDE_SPEED_BIN_KMH:.0f} km/h bin (bins with at least {RIDE_SPEED_MIN_SAMPLES} samples).",
        build_ride_speed,
    ),
    PlotSpec(
        "gradients",
        "Roll and pitch gradients",
        f"Roll relative to the road against lateral acceleration and pitch against braking, in g; the red lines "
        f"are the least-squares gradients of summary.json (samples with |a| ≥ {GRADIENT_MIN_ACCEL_MPS2:.0f} m/s²).",
        build_gradients,
    ),
    PlotSpec(
        "loads",
        "Corner loads and tyre forces",
        "Fused vertical load per wheel (dotted: the potentiometers' alone), and the longitudinal and lateral "
        "tyre forces the rigid-body model asks of each corner: the best lap by distance, then the session.",
        build_loads,
    ),
    PlotSpec(
        "aero",
        "Aero from the potentiometers",
        "Axle downforce the potentiometers see (their loads less the model's non-aero loads) against speed, "
        "with the vehicle file's and the fitted CzA, and each axle's CzA against its ride-height change.",
        build_aero,
    ),
    PlotSpec(
        "slip",
        "Slip per corner",
        "Slip angle and slip ratio from the inverse MF 6.1 model; crosses mark samples where the asked force "
        "exceeds the tyre's peak (saturated). The best lap by distance, then the session.",
        build_slip,
    ),
    PlotSpec(
        "transmissibility",
        "Transmissibility",
        "Chassis-corner over wheel vertical acceleration per corner (H1 estimate: the IMU moved to each corner "
        "over the IMU plus the potentiometer travel, the travel's second derivative and the angular "
        "acceleration formed in the frequency domain), with the fitted single-degree-of-freedom curve (dashed) "
        "around the first resonance and the curve the vehicle file expects for the same wheel motions (dotted: "
        "its sprung body on the wheel rates, anti-roll bars and dampings). The wheel is the input, so the tyre "
        "is not in the path: fn is the body bouncing on its springs relative to the wheels, the first of its "
        "heave/pitch and roll modes (table title), not the file's ride frequency (last column: wheel rate and "
        "tyre in series with the sprung mass per corner, the body relative to the road), which is lower. Aero "
        "and the dampers' non-linearity are not in the expected curve.",
        build_transmissibility,
    ),
    PlotSpec(
        "dampers",
        "Damper velocity histograms",
        "Share of each lap's time (and the session's, filled) per damper velocity bin; the dashed red lines "
        "are the vehicle file's low/high-speed knees (dampers.knee_bump_mps, dampers.knee_rebound_mps) where "
        "the quadrant shares are split.",
        build_dampers,
    ),
)
"""This module's figures, in page order."""
