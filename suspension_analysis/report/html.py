"""The report page: one self-contained HTML file (inline CSS, plotly.js and the figures' data embedded,
no network at view time).

Laid out for an engineer with ten minutes between sessions: a navigation bar, header (car, tyre, track,
date, laps and lap times), warnings, the per-lap key numbers, then the interactive figures
(:data:`suspension_analysis.report.plots.FIGURES` order; zoom, pan, hover values, linked cursors
between the distance plots, drawn when scrolled to).
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.report.analysis import SessionAnalysis, ride_height_warnings, session_name
from suspension_analysis.report.plots import FIGURES
from suspension_analysis.report.plots.base import (
    PLOT_CSS,
    Plot,
    Unavailable,
    compiled_json_for,
    pack,
    packed_plotly_js,
    page_scripts,
    plot_html,
    plot_json,
)
from suspension_analysis.report.style import CORNER_COLOURS, CORNER_LABELS
from suspension_analysis.report.units import lap_time_text

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;max-width:1400px;
padding:0 16px 40px;color:#222;background:#fff}
h1{font-size:1.5em;margin:16px 0 4px}h2{font-size:1.15em;margin:28px 0 6px;border-bottom:1px solid #ddd}
table{border-collapse:collapse;font-size:0.85em;margin:6px 0}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}th{background:#f3f3f3}
td.l,th.l{text-align:left}th.d,td.d{background:#f7f2e6}
.banner{padding:10px 14px;margin:10px 0;border-radius:4px;font-weight:600}
.warning{background:#fff3cd;border:2px solid #e0a800;color:#6a4a00}
.note{background:#eef5fb;border:1px solid #9cc3e6;font-weight:400}
.unavailable{color:#777;font-style:italic}
.head{display:grid;grid-template-columns:max-content auto;gap:2px 14px;font-size:0.95em}
.head dt{font-weight:600}.head dd{margin:0}
.sw{display:inline-block;width:12px;height:12px;margin:0 4px 0 10px;vertical-align:-1px;border-radius:2px}
nav.bar{position:sticky;top:0;z-index:10;background:#fafafa;border-bottom:1px solid #ddd;padding:6px 16px;
margin:0 -16px;font-size:0.85em;line-height:1.8}
nav.bar a{display:inline-block;margin-right:12px;white-space:nowrap;color:#0b5394;text-decoration:none}
nav.bar a:hover{text-decoration:underline}
h2[id],section.fig{scroll-margin-top:96px}
figure{margin:8px 0}figcaption{font-size:0.85em;color:#444}
.best{background:#e8f6e8;font-weight:600}
"""


def esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def fmt(x: object, digits: int = 2, scale: float = 1.0, signed: bool = False) -> str:
    """A number for a table cell (``–`` for NaN/None/a bool); ``signed``: with its sign (a change column),
    where a change that rounds to nothing reads ``0.00``, neither ``+0.00`` nor ``-0.00``."""
    if x is None or isinstance(x, bool):
        return "–"
    try:
        f = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return esc(x)
    if not math.isfinite(f):
        return "–"
    text = f"{f * scale:.{digits}f}"
    if float(text) == 0.0:
        return f"{0.0:.{digits}f}"
    return f"{f * scale:+.{digits}f}" if signed else text


def table(
    head: Sequence[str],
    rows: Sequence[Sequence[str]],
    row_class: Sequence[str] | None = None,
    left: int = 1,
    *,
    delta_from: int | None = None,
) -> str:
    """An HTML table (``head`` and cells are HTML): the first ``left`` columns left-aligned, the columns
    from ``delta_from`` on marked as change columns (class ``d``), ``row_class`` per row."""

    def cls(i: int) -> str:
        names = (["l"] if i < left else []) + (["d"] if delta_from is not None and i >= delta_from else [])
        return f' class="{" ".join(names)}"' if names else ""

    h = "".join(f"<th{cls(i)}>{c}</th>" for i, c in enumerate(head))
    body = []
    for k, row in enumerate(rows):
        rc = f' class="{row_class[k]}"' if row_class and k < len(row_class) and row_class[k] else ""
        body.append(f"<tr{rc}>" + "".join(f"<td{cls(i)}>{c}</td>" for i, c in enumerate(row)) + "</tr>")
    return f"<table><thead><tr>{h}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _corner_swatches() -> str:
    return "".join(
        f'<span class="sw" style="background:{CORNER_COLOURS[s]}"></span>{esc(CORNER_LABELS[s])}'
        for s in CORNER_SUFFIXES
    )


def header_html(a: SessionAnalysis) -> str:
    best = a.best_lap()
    d = a.result.fusion.datum
    lap_len = float(np.nanmax(a.lap_distance_m[best.start_index : best.end_index])) if best else float("nan")
    tyre = (
        a.tyre_paths[0].name
        if a.tyre_paths[0] == a.tyre_paths[1]
        else f"front {a.tyre_paths[0].name}, rear {a.tyre_paths[1].name}"
    )
    items = [
        ("Session", esc(session_name(a.bag))),
        ("Car", esc(a.vehicle.name)),
        ("Tyre", esc(tyre)),
        (
            "Track",
            f"datum {d.lat_deg:.5f}°, {d.lon_deg:.5f}°, {d.alt_m:.0f} m"
            + (f"; lap length {lap_len:.0f} m" if math.isfinite(lap_len) else ""),
        ),
        ("Date", esc(a.date_utc or "unknown (stamps are not wall-clock time)")),
        ("Duration / distance", f"{a.duration_s:.1f} s / {a.distance_m[-1] / 1e3:.2f} km"),
        (
            "Laps",
            f"{len(a.laps)} complete"
            + (
                f"; best lap {best.number}: <b>{lap_time_text(best.time_s)}</b>"
                if best
                else " (no start/finish crossing found)"
            ),
        ),
        ("Lap times", esc(", ".join(lap_time_text(lap.time_s) for lap in a.laps)) if a.laps else "–"),
        (
            "Potentiometers",
            "yes"
            if a.has_travel
            else "no /suspension/travel: loads from the IMU model only, "
            "kinematic ride heights, no transmissibility",
        ),
        ("Corner colours", _corner_swatches()),
    ]
    return '<dl class="head">' + "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in items) + "</dl>"


_REPAIR_WORDS = (
    ("nonfinite_dropped", "non-finite dropped"),
    ("nonfinite_fields", "non-finite fields blanked"),
    ("absurd_stamp", "absurd stamps dropped"),
    ("clock_jump", "dropped after the clock jumped back"),
    ("out_of_order", "out of order (re-sorted)"),
    ("duplicate", "exact duplicates dropped"),
    ("stamp_repeated", "repeated stamps, other payload (first kept)"),
    ("gaps", "gaps flagged"),
    ("splits", "gaps over 1 s (the session is analysed in segments between them)"),
)


def data_needed_html(a: SessionAnalysis) -> str:
    """"What the data needed": the intake's repairs per topic (``SessionArrays.repairs``), the segments
    between long IMU gaps and the residual IMU yaw found on the straights."""
    repairs: dict[str, dict[str, Any]] = a.session.repairs
    out = _repairs_table(repairs) if repairs else "<p>The streams were used as logged.</p>"
    summary = a.result.summary
    segments = summary.get("segments")
    if isinstance(segments, list) and len(segments) > 1:
        spans = ", ".join(f"{fmt(g['start_s'], 1)}–{fmt(g['end_s'], 1)} s" for g in segments)
        out += (f"<p>The IMU stopped for more than 1 s: analysed as {len(segments)} segments ({spans}); "
                "laps are not counted across a gap.</p>")
    yaw = summary.get("imu_yaw_misalignment")
    if isinstance(yaw, dict):
        out += (f"<p>IMU yaw against the vehicle file's mounting, from the straights: "
                f"{fmt(yaw['yaw_deg'], 2)}° ± {fmt(yaw['std_deg'], 2)}° ({fmt(yaw['straight_s'], 0)} s of "
                "straights); add it to <code>geometry.imu_mounting_rpy_rad</code>'s yaw (in rad) when it "
                "is well above its uncertainty.</p>")
    return out


def _repairs_table(repairs: dict[str, dict[str, Any]]) -> str:
    rows = []
    for topic, r in repairs.items():
        done = [f"{r[k]} {words}" + (f" (longest {fmt(r.get('longest_gap_s'), 2)} s)" if k == "gaps" else "")
                for k, words in _REPAIR_WORDS if r.get(k)]
        period = r.get("median_period_s")
        rows.append([esc(topic), str(r["received"]), str(r["kept"]),
                     fmt(1.0 / period if period else None, 1), esc("; ".join(done) or "nothing")])
    return table(["topic", "messages", "used", "rate [Hz]", "repairs"], rows)


def lap_table_html(a: SessionAnalysis) -> str:
    if not a.laps:
        return (
            '<p class="unavailable">No complete lap: the car did not cross the start/finish gate twice.</p>'
        )
    best = a.best_lap()
    assert best is not None
    rows, cls = [], []
    for n in a.lap_numbers:
        t = float(n["time_s"])  # type: ignore[arg-type]
        rows.append(
            [
                str(n["lap"]),
                fmt(n["start_s"], 2),
                lap_time_text(t),
                f"{t - best.time_s:+.3f}",
                fmt(n["speed_max_mps"], 1, 3.6),
                fmt(n["speed_max_mps"], 1),
                fmt(n["understeer_s"], 1),
                fmt(n["oversteer_s"], 1),
            ]
        )
        cls.append("best" if n["lap"] == best.number else "")
    return table(
        ["lap", "start [s]", "time [m:ss.sss]", "Δ best [s]", "max speed [km/h]", "max speed [m/s]",
         "transient yaw flag: understeer [s]", "transient yaw flag: oversteer [s]"],
        rows,
        cls,
    )


def key_numbers_html(a: SessionAnalysis) -> str:
    """Per lap and corner: min/max ride height, peak load, peak slip, time saturated, natural frequency."""
    if not a.lap_numbers:
        return ""
    head = [
        "lap",
        "corner",
        "ride height min [mm]",
        "ride height max [mm]",
        "peak Fz [kN]",
        "peak |α| [deg]",
        "peak |κ| [%]",
        "saturated [s]",
        "natural freq. [Hz] (session)",
    ]
    rows = []
    for n in a.lap_numbers:
        for i, s in enumerate(CORNER_SUFFIXES):

            def v(key: str, i: int = i, n: dict[str, Any] = n) -> Any:
                return n[key][i]

            rows.append(
                [
                    str(n["lap"]) if i == 0 else "",
                    f'<span class="sw" style="background:{CORNER_COLOURS[s]}"></span>{esc(s)}',
                    fmt(v("ride_height_min_m"), 1, 1e3),
                    fmt(v("ride_height_max_m"), 1, 1e3),
                    fmt(v("fz_max_n"), 2, 1e-3),
                    fmt(v("slip_angle_peak_rad"), 2, 180 / math.pi),
                    fmt(v("slip_ratio_peak"), 1, 100.0),
                    fmt(v("saturated_s"), 2),
                    fmt(v("natural_frequency_hz"), 2),
                ]
            )
    return table(head, rows, left=2)


def session_numbers_html(a: SessionAnalysis) -> str:
    s = a.result.summary
    parts = []
    us = s.get("understeer_by_phase_rad")
    if isinstance(us, dict):
        parts.append(
            "<h3>Balance by corner phase: understeer angle (front minus rear axle slip; + understeer, "
            "&minus; oversteer)</h3>"
            + table(
                ["phase", "understeer [deg]", "understeer [mrad]"],
                [[esc(ph), fmt(float(v), 2, 180.0 / math.pi), fmt(float(v), 1, 1000.0)] for ph, v in us.items()],
            )
        )
    bal = s.get("balance_by_phase")
    if isinstance(bal, dict):
        rows = [
            [esc(phase), *(fmt(100 * float(v), 0) for v in shares.values())] for phase, shares in bal.items()
        ]
        names = list(next(iter(bal.values())).keys()) if bal else []
        parts.append(
            "<h3>Transient yaw moment by corner phase (the study's flag: Izz &times; yaw acceleration "
            "beyond the threshold) [% of phase time]</h3>"
            + table(["phase", *map(esc, names)], rows)
        )
    tr = s.get("transmissibility")
    if isinstance(tr, dict):
        rows = [
            [
                esc(CORNER_LABELS[c]),
                fmt(v["natural_frequency_hz"], 2),
                fmt(v.get("expected_natural_frequency_hz"), 2),
                fmt(v["damping_ratio"], 2),
                fmt(v.get("expected_damping_ratio"), 2),
            ]
            for c, v in tr.items()
        ]
        parts.append(
            "<h3>Body natural frequency on the springs (chassis over wheel transmissibility)</h3>"
            + table(
                ["corner", "measured [Hz]", "expected [Hz]", "damping ratio [-]", "expected damping [-]"], rows
            )
            + "<p>Chassis-corner over wheel vertical acceleration (the wheel is the input, so the tyre is not "
            "in the path): the sprung body on its springs and anti-roll bars relative to the wheels, fitted "
            "around the first resonance. It is not the vehicle file's ride frequency (springs and tyre in "
            "series, body relative to the road), which is lower. Expected: the same fit applied to the "
            "vehicle file's body for the measured wheel motions.</p>"
        )
    dq = s.get("damper_quadrants_percent")
    if isinstance(dq, dict):
        rows = [[esc(CORNER_LABELS[c]), *(fmt(x, 1) for x in v.values())] for c, v in dq.items()]
        parts.append(
            "<h3>Damper velocity quadrants [% of time]</h3>"
            + table(["corner", "bump low", "bump high", "rebound low", "rebound high"], rows)
        )
    return "".join(parts)


def build_plots(a: SessionAnalysis, on_figure: Callable[[str], None] | None = None) -> list[tuple[Sequence[Plot], str]]:
    """Every section of :data:`FIGURES` built: ``(plots, "")``, or ``((), reason)`` when the bag cannot
    give it (:class:`Unavailable`). ``on_figure(key)`` is called as each section is done."""
    out: list[tuple[Sequence[Plot], str]] = []
    for spec in FIGURES:  # one section per spec
        try:
            out.append((spec.build(a), ""))
        except Unavailable as why:
            out.append(((), str(why)))
        if on_figure:
            on_figure(spec.key)
    return out


def figures_html(a: SessionAnalysis, on_figure: Callable[[str], None] | None = None) -> tuple[str, str]:
    """(navigation links, figure sections): each section's interactive figures (:func:`plot_html`, drawn
    by :func:`page_scripts`'s code), or the reason it is not available in its place.

    The figures' JSON is compressed on a second thread (zlib releases the GIL) while the next figures'
    JSON is written, and plotly.js is packed there first (:func:`packed_plotly_js`, cached for
    :func:`page_scripts`). A page of many numbers (an hour's session) has its float arrays written by the
    compiled kernel (:func:`compiled_json_for`: the same text as ``json``, ~0.1 s against ~0.7 s)."""
    nav: list[str] = []
    parts: list[str | tuple[Plot, str, Future[str]]] = []
    with ThreadPoolExecutor(1) as pool:
        pool.submit(packed_plotly_js)
        built = build_plots(a, on_figure)
        compiled = compiled_json_for([p for plots, _ in built for p in plots])
        for spec, (plots, why) in zip(FIGURES, built, strict=True):
            nav.append(f'<a href="#{spec.key}">{esc(spec.title)}</a>')
            head = f'<section class="fig" id="{spec.key}"><h2>{esc(spec.title)}</h2>'
            if why:
                parts.append(f'{head}<p class="unavailable">Not available: {esc(why)}</p></section>')
                continue
            parts.append(f"{head}<figure>")
            for i, p in enumerate(plots):  # one element per figure of the section
                parts.append((p, f"{spec.key}-{i}", pool.submit(pack, plot_json(p, compiled))))
            parts.append(f"<figcaption>{esc(spec.caption)}</figcaption></figure></section>")
        sections = "".join(x if isinstance(x, str) else plot_html(x[0], x[1], x[2].result()) for x in parts)
    return "".join(nav), sections


PAGE_SECTIONS: tuple[tuple[str, str], ...] = (
    ("data", "Data"),
    ("laps-table", "Laps"),
    ("sectors", "Sectors"),
    ("corners-table", "Corners"),
    ("key-numbers", "Key numbers"),
    ("session-numbers", "Session numbers"),
)
"""Anchors and link texts of the page's table sections (the navigation bar lists them before the figures)."""


def report_html(a: SessionAnalysis, on_figure: Callable[[str], None] | None = None) -> str:
    """The whole page of one session (``on_figure(key)``: called as each figure section is built)."""
    banners = "".join(
        f'<div class="banner warning" id="warning">Warning: {esc(w)} — this report shows only '
        f"what was readable.</div>"
        for w in a.warnings
    )
    banners += "".join(
        f'<div class="banner warning bottoming">Warning: {esc(w)}</div>' for w in ride_height_warnings(a)
    )
    notes = "".join(f'<div class="banner note">Note: {esc(n)}</div>' for n in a.result.notes)
    from suspension_analysis.report.outputs import aero_fit_summary, aero_fit_warnings  # noqa: PLC0415

    banners += "".join(
        f'<div class="banner warning">Warning: {esc(w)}</div>' for w in a.result.chassis.warnings + aero_fit_warnings(a)
    )
    fit = aero_fit_summary(a)
    if fit is not None:
        cells = "".join(
            f"<tr><td>{esc(k)}</td><td>{v['fit']:.3f} ± {v['std']:.3f}</td><td>{v['vehicle_file']:.3f}</td></tr>"
            for k, v in fit.items()
            if isinstance(v, dict) and "fit" in v
        )
        notes += (
            '<section id="aero-fit"><h2>Aero from the potentiometers</h2><table><tr><th></th><th>fit ± 1σ</th>'
            f"<th>vehicle file</th></tr>{cells}</table><p>Offsets fitted jointly with the aero coefficients "
            "(no standstill, no static readings); the drag height is not separable from the aero balance and "
            "keeps its prior.</p></section>"
        )
    from suspension_analysis.report.corner_tables import corners_html, sectors_html  # noqa: PLC0415

    fig_nav, figs = figures_html(a, on_figure)
    nav = (
        '<nav class="bar">'
        + "".join(f'<a href="#{key}">{esc(text)}</a>' for key, text in PAGE_SECTIONS)
        + fig_nav
        + "</nav>"
    )
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>Suspension report: {esc(session_name(a.bag))}</title><style>{CSS}{PLOT_CSS}</style>"
        f"{page_scripts()}</head><body>{nav}"
        f"<h1>Suspension report — {esc(session_name(a.bag))}</h1>{banners}{header_html(a)}{notes}"
        f'<h2 id="data">What the data needed</h2>{data_needed_html(a)}'
        f'<h2 id="laps-table">Laps</h2>{lap_table_html(a)}'
        f'<h2 id="sectors">Sector times</h2>{sectors_html(a)}'
        f'<h2 id="corners-table">Corners</h2>{corners_html(a)}'
        f'<h2 id="key-numbers">Key numbers per lap</h2>{key_numbers_html(a)}'
        f'<h2 id="session-numbers">Session numbers</h2>{session_numbers_html(a)}<h2>Figures</h2>{figs}'
        '<p style="font-size:0.8em;color:#777">Generated by suspension_analysis bag_to_report. SI units in '
        "the tables (angles in degrees, speeds in km/h on the figures). Body frame ISO 8855 (x forward, y "
        "left, z up); world ENU.</p>"
        "</body></html>"
    )

