"""The report's track and lap figures and the page that holds them, checked against the analysis they are
built from: the lap overlay's traces are the laps, the best lap's time delta is zero and the other lap's
ends at the lap-time difference, the channel menu lists the channels the results table has, corner
numbers sit at the given apexes, and unavailable sections show their reason in place.

The analysis is the bundled sample bag's (two laps of the simulator: a standing start and a flying lap).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from suspension_analysis.report import html as report_page
from suspension_analysis.report.analysis import SessionAnalysis, analyse_bag
from suspension_analysis.report.corners import TrackCorner
from suspension_analysis.report.plots import FIGURES, track
from suspension_analysis.report.plots.base import PACKED_TYPE, G, Plot, PlotSpec, Unavailable, plot_json, unpack
from suspension_analysis.report.style import BEST_LAP_COLOUR, VIRIDIS, lap_colours
from suspension_analysis.report.units import lap_time_text
from test.helpers.paths import ROOT, missing_data

SAMPLE = ROOT / "bags" / "sample_lmp1" / "bag"


@pytest.fixture(scope="module")
def a() -> SessionAnalysis:
    if not (SAMPLE / "metadata.yaml").is_file():
        missing_data(f"sample bag not found at {SAMPLE}")
    return analyse_bag(SAMPLE)


def spec_of(plot: Plot) -> dict[str, Any]:
    """The figure as the page carries it (JSON, numbers rounded)."""
    return json.loads(plot_json(plot))  # type: ignore[no-any-return]


def only(plots: Sequence[Plot]) -> dict[str, Any]:
    assert len(plots) == 1
    return spec_of(plots[0])


def test_lap_overlay_has_one_trace_per_lap_and_the_best_lap_thick(a: SessionAnalysis) -> None:
    fig = only(track.laps_by_distance(a))
    best = a.best_lap()
    assert best is not None and len(a.laps) == 2
    lines = [t for t in fig["data"] if t.get("xaxis", "x") == "x"]
    deltas = [t for t in fig["data"] if t.get("xaxis") == "x2"]
    assert len(lines) == len(deltas) == len(a.laps)
    for lap, trace, delta in zip(a.laps, lines, deltas, strict=True):
        assert f"lap {lap.number} " in trace["name"]
        assert trace["legendgroup"] == delta["legendgroup"] == f"lap{lap.number}"  # one legend click per lap
        assert trace["line"]["width"] == (track.BEST_WIDTH if lap.number == best.number else track.OTHER_WIDTH)
        s = slice(lap.start_index, lap.end_index)
        # The first channel is the speed in km/h: every drawn point is a sample of this lap.
        x, y = np.array(trace["x"]), np.array(trace["y"])
        d, v = a.lap_distance_m[s], a.columns["speed_mps"][s] * 3.6
        # x is rounded to 0.1 m on the page: the point is one of the samples within 0.05 m of it.
        lo, hi = np.searchsorted(d, x - 0.051), np.searchsorted(d, x + 0.051)
        assert np.all(hi > lo)
        assert all(np.min(np.abs(v[i:j] - yy)) <= 0.006 for i, j, yy in zip(lo, hi, y, strict=True))
        assert x.min() < 20.0 and x.max() > 0.99 * lap.length_m  # the whole lap


def test_delta_is_zero_for_the_best_lap_and_the_lap_time_difference_at_the_end(a: SessionAnalysis) -> None:
    fig = only(track.laps_by_distance(a))
    best = a.best_lap()
    assert best is not None
    deltas = {t["legendgroup"]: np.array(t["y"], dtype=float) for t in fig["data"] if t.get("xaxis") == "x2"}
    assert np.all(deltas[f"lap{best.number}"] == 0.0)
    other = next(lap for lap in a.laps if lap.number != best.number)
    dt = deltas[f"lap{other.number}"]
    # The standing start loses its seconds in the first few hundred metres; at the line it is behind by
    # the lap-time difference (the grid ends at the shorter lap's length: < 1 m, ~0.01 s at the line).
    assert dt[-1] == pytest.approx(other.time_s - best.time_s, abs=0.03)
    assert other.time_s - best.time_s > 3.0


def test_channel_menu_lists_the_channels_the_results_have(a: SessionAnalysis) -> None:
    fig = only(track.laps_by_distance(a))
    menu = fig["layout"]["updatemenus"][0]["buttons"]
    labels = [b["label"] for b in menu]
    expected = ["speed [km/h]", "longitudinal acceleration ax [g]", "lateral acceleration ay [g]", "heave [mm]",
                "rake (rear - front) [mm]"]
    assert labels[:5] == expected
    assert sum("ride height above road" in x for x in labels) == 4
    assert sum("vertical load Fz" in x for x in labels) == 4
    assert sum("slip angle" in x for x in labels) == 4
    assert any(x.startswith("understeer") for x in labels)
    assert fig["layout"]["yaxis"]["title"]["text"] == labels[0]
    # Each item swaps the data of the lap traces (0..laps-1) and the axis title.
    ay = menu[labels.index("lateral acceleration ay [g]")]
    assert ay["args"][2] == list(range(len(a.laps)))
    assert ay["args"][1] == {"yaxis.title.text": "lateral acceleration ay [g]"}
    lap = a.laps[0]
    s = slice(lap.start_index, lap.end_index)
    y = np.array(ay["args"][0]["y"][0], dtype=float)
    assert np.max(y) == pytest.approx(np.max(a.columns["ay_mps2"][s]) / G, rel=1e-4)  # peaks kept
    assert np.min(y) == pytest.approx(np.min(a.columns["ay_mps2"][s]) / G, rel=1e-4)
    # A table without absolute ride heights and understeer offers neither.
    cols = {k: v for k, v in a.columns.items() if not k.startswith("ride_height_abs_")}
    cols["understeer_rad"] = np.full_like(cols["t_s"], np.nan)
    fewer = [ch.label for ch in track.lap_channels(cols)]
    assert fewer == [x for x in labels if "ride height above road" not in x and not x.startswith("understeer")]


def test_corner_numbers_sit_at_the_apexes_of_the_best_lap(a: SessionAnalysis) -> None:
    best = a.best_lap()
    assert best is not None
    corners = [TrackCorner(1, 900.0, 1230.0, 1400.0, -1), TrackCorner(2, 1500.0, 1650.0, 1800.0, 1),
               TrackCorner(3, 3300.0, 3420.0, 3600.0, 1)]
    with_corners = replace(a, track_corners=corners)
    fig = only(track.track_map(with_corners))
    labels = next(t for t in fig["data"] if t.get("mode") == "markers+text")
    assert labels["text"] == ["T1", "T2", "T3"]
    s = slice(best.start_index, best.end_index)
    d = a.lap_distance_m[s]
    for c, x, y in zip(corners, labels["x"], labels["y"], strict=True):
        k = int(np.argmin(np.abs(d - c.apex_m)))  # the sample nearest the apex distance
        step = float(np.max(np.abs(np.diff(d[k - 1 : k + 2]))))  # metres between samples there
        assert math.hypot(x - a.columns["x_m"][s][k], y - a.columns["y_m"][s][k]) <= step
    # The distance plots mark the same apexes.
    laps = only(track.laps_by_distance(with_corners))
    assert [(n["text"], n["x"]) for n in laps["layout"]["annotations"]] == [("T1", 1230.0), ("T2", 1650.0),
                                                                           ("T3", 3420.0)]
    # Without corners: no labels.
    plain = only(track.track_map(replace(a, track_corners=[])))
    assert not any(t.get("mode") == "markers+text" for t in plain["data"])


def test_track_map_gate_and_speed_colour(a: SessionAnalysis) -> None:
    fig = only(track.track_map(a))
    gate = next(t for t in fig["data"] if t["name"] == "start/finish gate")
    p = a.result.fusion.position_enu_m[a.laps[0].start_index]
    assert gate["x"][0] == pytest.approx(p[0], abs=0.01) and gate["y"][0] == pytest.approx(p[1], abs=0.01)
    speed = next(t for t in fig["data"] if t["name"] == "speed")
    assert max(speed["marker"]["color"]) == pytest.approx(np.max(a.columns["speed_mps"]) * 3.6, rel=0.01)
    assert fig["layout"]["yaxis"]["scaleanchor"] == "x"  # metres the same both ways


def test_lap_figures_need_a_lap(a: SessionAnalysis) -> None:
    none = replace(a, laps=[])
    with pytest.raises(Unavailable, match="no complete lap"):
        track.laps_by_distance(none)
    balance = track.balance(none)  # understeer over the session's distance instead
    assert spec_of(balance[0])["layout"]["xaxis"]["title"]["text"] == "distance [m]"


def test_balance_per_phase_bars_match_the_lap_samples(a: SessionAnalysis) -> None:
    plots = track.balance(a)
    bars = spec_of(plots[1])["data"]
    session = a.result.summary["understeer_by_phase_rad"]
    assert isinstance(session, dict)
    assert bars[0]["name"] == "session"
    np.testing.assert_allclose(bars[0]["y"], np.degrees([session[p] for p in ("entry", "apex", "exit")]), rtol=1e-4)
    t, ph, u = a.columns["t_s"], a.columns["phase"], a.columns["understeer_rad"]
    for lap, bar in zip(a.laps, bars[1:], strict=True):
        s = slice(lap.start_index, lap.end_index)
        for p, value in enumerate(bar["y"]):
            m = (ph[s] == p) & np.isfinite(u[s])
            # time-weighted mean over the lap's samples in that phase (the lap's own time steps)
            mean = np.sum(np.gradient(t[s])[m] * u[s][m]) / np.sum(np.gradient(t[s])[m])
            assert value == pytest.approx(np.degrees(mean), rel=1e-3, abs=1e-4)
    yaw = spec_of(plots[2])
    assert yaw["data"][0]["name"] == "transient yaw moment"
    assert "transient" in yaw["layout"]["yaxis"]["title"]["text"]


def test_rotation_matrix_terms_are_the_fused_attitude(a: SessionAnalysis) -> None:
    fig = only(track.rotation_matrix(a))
    assert len(fig["data"]) == 9
    t = a.columns["t_s"]
    r = Rotation.from_quat(a.result.fusion.quaternion_xyzw).as_matrix()
    for trace in fig["data"]:
        i, j = int(trace["name"][1]) - 1, int(trace["name"][2]) - 1
        k = np.searchsorted(t, np.array(trace["x"]) - 1e-4)
        np.testing.assert_allclose(trace["y"], r[k, i, j], atol=1e-4)
    # R is a rotation: R31 = -sin(pitch) of the Z-Y'-X'' angles in the results.
    np.testing.assert_allclose(r[:, 2, 0], -np.sin(a.columns["pitch_rad"]), atol=1e-6)


def test_gg_points_are_the_body_accelerations_in_g(a: SessionAnalysis) -> None:
    fig = only(track.gg_diagram(a))
    pts = next(t for t in fig["data"] if t["name"] == "samples")
    k = np.arange(a.columns["t_s"].size)[track.stride(a.columns["t_s"].size)]
    np.testing.assert_allclose(pts["x"], a.columns["ay_mps2"][k] / G, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(pts["y"], a.columns["ax_mps2"][k] / G, rtol=1e-4, atol=1e-4)


def test_every_track_section_builds_with_units_on_its_axes(a: SessionAnalysis) -> None:
    for spec in track.FIGURES:
        plots = spec.build(a)
        assert plots, spec.key
        for p in plots:
            fig = spec_of(p)
            assert fig["data"]
            titles = [v["title"]["text"] for k, v in fig["layout"].items()
                      if k.startswith(("xaxis", "yaxis")) and isinstance(v, dict) and "title" in v
                      and v.get("type") != "category"]
            for text in titles:  # one unit per axis, in brackets
                assert re.search(r"\[[^\]]+\]", text), (spec.key, text)
                assert "km/h" in text or "m/s" not in text, (spec.key, text)  # speeds in km/h
            assert all(v.get("exponentformat", "none") == "none" for k, v in fig["layout"].items()
                       if k.startswith(("xaxis", "yaxis")))


def test_lap_colours_follow_viridis() -> None:
    assert lap_colours(1) == [VIRIDIS[0]]
    assert lap_colours(2) == [VIRIDIS[0], VIRIDIS[-1]]
    nine = lap_colours(9)
    assert nine == list(VIRIDIS)
    assert len(set(lap_colours(5))) == 5


def test_best_lap_is_dark_and_the_others_viridis(a: SessionAnalysis) -> None:
    fig = only(track.laps_by_distance(a))
    best = a.best_lap()
    assert best is not None
    colours = lap_colours(len(a.laps))
    for i, lap in enumerate(a.laps):
        trace = fig["data"][i]
        is_best = lap.number == best.number
        assert trace["line"]["color"] == (BEST_LAP_COLOUR if is_best else colours[i])
        assert trace["opacity"] == (1.0 if is_best else track.OTHER_OPACITY)
        assert trace["name"] == f"lap {lap.number} ({lap_time_text(lap.time_s)})" + (" best" if is_best else "")


def test_page_draws_each_section_or_says_why_in_its_place(a: SessionAnalysis, monkeypatch: pytest.MonkeyPatch) -> None:
    def two(_: SessionAnalysis) -> list[Plot]:
        return [Plot([{"type": "scatter", "x": np.arange(3.0), "y": np.ones(3)}], link="distance"),
                Plot([{"type": "bar", "x": ["a"], "y": [1.0]}])]

    def gone(_: SessionAnalysis) -> list[Plot]:
        raise Unavailable("needs what this bag lacks")

    monkeypatch.setattr(report_page, "FIGURES", (PlotSpec("one", "One", "cap one", two),
                                                 PlotSpec("gone", "Gone", "cap gone", gone)))
    done: list[str] = []
    page = report_page.report_html(a, on_figure=done.append)
    assert done == ["one", "gone"]
    assert '<div class="plot" id="one-0" data-link="distance"' in page
    assert '<div class="plot" id="one-1" style=' in page
    assert page.count('<div class="plot"') == 2
    gone_section = page[page.index('<section class="fig" id="gone">'):]
    assert "Not available: needs what this bag lacks" in gone_section.split("</section>")[0]
    nav = page[page.index('<nav class="bar">'): page.index("</nav>")]
    assert '<a href="#one">One</a>' in nav and '<a href="#gone">Gone</a>' in nav
    for key, _ in report_page.PAGE_SECTIONS:  # every link of the bar has its target
        assert f'href="#{key}"' in nav and f'id="{key}"' in page
    head = page[: page.index("</head>")]
    assert "Plotly" in head and "suspensionPlots" in head  # plotly.js and the drawing code, embedded
    body = page[page.index("</head>"):]
    assert "<img" not in body and "data:image/png" not in body  # no static images


def test_registry_pages_every_section_once() -> None:
    keys = [spec.key for spec in FIGURES]
    assert len(keys) == len(set(keys))
    assert keys[: len(track.FIGURES)] == [spec.key for spec in track.FIGURES]


def test_section_building_is_fast(a: SessionAnalysis) -> None:
    """The track figures are numpy and JSON only: well under a second together on the two-lap bag."""
    import time

    tick = time.perf_counter()
    size = sum(len(plot_json(p)) for spec in track.FIGURES for p in spec.build(a))
    took = time.perf_counter() - tick
    assert took < 2.0, took  # ~0.15 s measured; the bound leaves room for a loaded shared machine
    assert size < 3e6, size  # the figures' data stays a fraction of plotly.js itself


def test_page_writes_to_disk(a: SessionAnalysis, tmp_path: Path) -> None:
    path = tmp_path / "report.html"
    path.write_text(report_page.report_html(a), encoding="utf-8")
    text = path.read_text(encoding="utf-8")
    # Every figure spec on the page unpacks to valid JSON.
    specs = re.findall(rf'<script type="{PACKED_TYPE}" id="([^"]+)-spec">(.*?)</script>', text, re.S)
    assert len(specs) == text.count('<div class="plot"') >= 10
    for _, body in specs:
        json.loads(unpack(body).replace("<\\/", "</"))


def test_lap_times_read_as_minutes_seconds_milliseconds(a: SessionAnalysis) -> None:
    page = report_page.header_html(a) + report_page.lap_table_html(a)
    for lap in a.laps:
        assert lap_time_text(lap.time_s) in page
        assert f"{lap.time_s:.3f} s" not in page and f"<td>{lap.time_s:.3f}</td>" not in page
    assert re.search(r"\d+:\d\d\.\d\d\d", page)
