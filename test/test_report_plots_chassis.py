"""The report's interactive chassis figures against known inputs: ride heights per lap with the bottoming
line, the aero-platform bins against a constructed input, the gradients of summary.json, damper histograms
at the vehicle file's knees (per lap, each summing to 100 %), the transmissibility figure's fitted and
expected frequencies, and every figure drawn by plotly.js in headless Chromium without a console error."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.errors import VehicleFileError
from suspension_analysis.chassis.vehicle import DAMPER_KNEE_MPS, Dampers, load_vehicle, vehicle_from_dict
from suspension_analysis.report import browser
from suspension_analysis.report.analysis import SessionAnalysis, analyse_bag, analyse_session
from suspension_analysis.report.outputs import summary_dict
from suspension_analysis.report.plots import base, chassis, tyre
from suspension_analysis.report.plots.base import Unavailable
from test.helpers.paths import ROOT, missing_data

SAMPLE = ROOT / "bags" / "sample_lmp1" / "bag"


@pytest.fixture(scope="module")
def a() -> SessionAnalysis:
    if not (SAMPLE / "metadata.yaml").is_file():
        missing_data(f"sample bag not found at {SAMPLE}")
    return analyse_bag(SAMPLE)


def _with_columns(a: SessionAnalysis, **cols: np.ndarray) -> SessionAnalysis:
    return replace(a, result=replace(a.result, columns={**a.columns, **cols}))


def _traces(plot: base.Plot, name_part: str) -> list[dict[str, Any]]:
    return [t for t in plot.data if name_part in str(t.get("name", ""))]


# ------------------------------------------------------------------------------------ ride heights
def test_ride_heights_per_lap_by_distance_with_the_bottoming_line(a: SessionAnalysis) -> None:
    by_distance, by_time = chassis.build_ride_heights(a)
    assert by_distance.link == "distance" and by_time.link == ""
    assert len(by_distance.data) == 4 * len(a.laps)
    best = a.best_lap()
    assert best is not None
    for k, s in enumerate(CORNER_SUFFIXES):
        traces = [t for t in by_distance.data if t["yaxis"] == ("y" if k == 0 else f"y{k + 1}")]
        assert len(traces) == len(a.laps)
        for lap, t in zip(a.laps, traces, strict=True):
            rows = slice(lap.start_index, lap.end_index)
            want = 1e3 * a.columns[f"ride_height_abs_{s}_m"][rows]
            # the envelope reduction keeps every extreme
            assert np.nanmin(t["y"]) == pytest.approx(np.nanmin(want))
            assert np.nanmax(t["y"]) == pytest.approx(np.nanmax(want))
            assert np.nanmax(t["x"]) <= lap.length_m + 1.0
            assert (t["line"]["width"] > 2.0) == (lap.number == best.number)
        # only the first row's traces are in the legend (one entry per lap)
        assert all(t["showlegend"] == (k == 0) for t in traces)
    threshold_mm = 1e3 * a.vehicle.geometry.bottoming_ride_height_m
    assert [sh["y0"] for sh in by_distance.layout["shapes"]] == [threshold_mm] * 4
    assert by_time.layout["shapes"][0]["y0"] == threshold_mm


def test_binned_mean_of_a_step_function() -> None:
    x = np.array([0.5, 1.5, 9.9, 10.0, 14.0, 19.99, 25.0, np.nan, 31.0])
    y = np.array([1.0, 3.0, 5.0, 10.0, 20.0, 30.0, 7.0, 99.0, np.nan])
    centres, means, counts = chassis.binned_mean(x, y, 10.0)
    np.testing.assert_allclose(centres, [5.0, 15.0, 25.0])
    np.testing.assert_allclose(means, [3.0, 20.0, 7.0])
    np.testing.assert_array_equal(counts, [3, 3, 1])
    centres, means, _ = chassis.binned_mean(x, y, 10.0, min_samples=2)
    np.testing.assert_allclose(centres, [5.0, 15.0])


def test_ride_height_against_speed_bins_a_constructed_platform(a: SessionAnalysis) -> None:
    """Front axle at 30 mm - 0.1 mm per whole 10 km/h bin, rear at twice that: the binned means are the
    step values at the bin centres, only where a bin holds enough samples."""
    n = a.columns["t_s"].size
    rng = np.random.default_rng(3)
    v_kmh = rng.uniform(0.0, 300.0, n)
    step_front = 30.0 - 0.1 * np.floor(v_kmh / 10.0)
    fl = rng.normal(0.0, 1.0, n)  # left/right antisymmetric: the axle mean is exactly the step
    cols = {"speed_mps": v_kmh / 3.6,
            "ride_height_abs_fl_m": 1e-3 * (step_front + fl), "ride_height_abs_fr_m": 1e-3 * (step_front - fl),
            "ride_height_abs_rl_m": 2e-3 * step_front, "ride_height_abs_rr_m": 2e-3 * step_front}
    (plot,) = chassis.build_ride_speed(_with_columns(a, **cols))
    for axle, scale, cell in (("front", 1.0, "y"), ("rear", 2.0, "y2")):
        (mean,) = _traces(plot, f"{axle} mean")
        assert mean["yaxis"] == cell
        edges = np.floor(np.asarray(mean["x"]) / 10.0)
        np.testing.assert_allclose(mean["x"], 10.0 * edges + 5.0)
        np.testing.assert_allclose(mean["y"], scale * (30.0 - 0.1 * edges), atol=1e-9)
        assert len(mean["x"]) == 30  # 300 km/h in 10 km/h bins, each with ~n/30 samples
        (dots,) = _traces(plot, f"{axle} samples")
        assert len(dots["x"]) <= base.MAX_SCATTER
    assert plot.layout["shapes"][0]["y0"] == 1e3 * a.vehicle.geometry.bottoming_ride_height_m


def test_gradient_lines_are_the_summary_gradients(a: SessionAnalysis) -> None:
    s = summary_dict(a)
    (plot,) = chassis.build_gradients(a)
    c = a.columns
    for name, key, acc, ang in (("roll", "roll_gradient_deg_per_g", c["ay_mps2"], c["chassis_roll_road_rad"]),
                                ("pitch", "pitch_gradient_deg_per_g", -c["ax_mps2"], c["chassis_pitch_road_rad"])):
        (fit,) = _traces(plot, f"{name} gradient")
        x, y = np.asarray(fit["x"]), np.asarray(fit["y"])
        assert (y[1] - y[0]) / (x[1] - x[0]) == pytest.approx(s[key], rel=1e-9)
        assert f"{s[key]:.3f} °/g" in fit["name"]
        # the intercept is the least-squares one of the same samples (numpy's own fit)
        m = np.isfinite(acc) & np.isfinite(ang) & (np.abs(acc) >= chassis.GRADIENT_MIN_ACCEL_MPS2)
        slope, icpt = np.polyfit(acc[m] / base.G, np.degrees(ang[m]), 1)
        assert y[0] == pytest.approx(icpt + slope * x[0], abs=1e-9)


# ----------------------------------------------------------------------------------------- dampers
def test_vehicle_file_dampers_section() -> None:
    import yaml

    from suspension_analysis.chassis.vehicle import default_vehicle_path

    doc = yaml.safe_load(default_vehicle_path().read_text())
    assert load_vehicle().dampers.knee_bump_mps.tolist() == [doc["dampers"]["knee_bump_mps"]] * 4
    doc["dampers"] = {"knee_bump_mps": {"front": 0.04, "rear": 0.03}, "knee_rebound_mps": 0.06}
    d = vehicle_from_dict(doc).dampers
    assert d.knee_bump_mps.tolist() == [0.04, 0.04, 0.03, 0.03] and d.knee_rebound_mps.tolist() == [0.06] * 4
    doc["dampers"] = {"knee_rebound_mps": {"front_left": 0.01, "front_right": 0.02, "rear_left": 0.03,
                                           "rear_right": 0.04}}
    d = vehicle_from_dict(doc).dampers
    assert d.knee_rebound_mps.tolist() == [0.01, 0.02, 0.03, 0.04]
    assert d.knee_bump_mps.tolist() == [DAMPER_KNEE_MPS] * 4  # missing key: the documented default
    del doc["dampers"]
    assert vehicle_from_dict(doc).dampers.knee_bump_mps.tolist() == [DAMPER_KNEE_MPS] * 4
    for bad in ({"knee_bump_mps": -0.01}, {"knee_bump_mps": 0.0}, {"knee_bmup_mps": 0.02}):
        doc["dampers"] = bad
        with pytest.raises(VehicleFileError, match="dampers"):
            vehicle_from_dict(doc)


def test_damper_histograms_at_the_vehicle_knees_per_lap(a: SessionAnalysis) -> None:
    """Knees 40/30 mm/s in bump (front/rear), 60 mm/s in rebound: the marks sit there, the session's
    quadrant shares in summary.json are counted at them, and every lap's histogram sums to 100 %."""
    veh = replace(a.vehicle, dampers=Dampers(np.array([0.04, 0.04, 0.03, 0.03]), np.full(4, 0.06)))
    b = analyse_session(a.session, a.bag, veh, a.tyre_front, a.tyre_rear, a.tyre_paths)
    (plot,) = chassis.build_dampers(b)
    knees = [sh["x0"] for sh in plot.layout["shapes"]]
    np.testing.assert_allclose(knees, [40.0, -60.0, 40.0, -60.0, 30.0, -60.0, 30.0, -60.0])
    pot = b.result.chassis.potentiometer
    assert pot is not None
    quad = summary_dict(b)["session"]["damper_quadrants_percent"]
    for k, s in enumerate(CORNER_SUFFIXES):
        v = pot.damper_velocity_mps[:, k]
        v = v[np.isfinite(v)]
        kb, kr = veh.dampers.knee_bump_mps[k], veh.dampers.knee_rebound_mps[k]
        assert quad[s]["bump_high"] == pytest.approx(100.0 * np.mean(v > kb))
        assert quad[s]["bump_low"] == pytest.approx(100.0 * np.mean((v > 0) & (v <= kb)))
        assert quad[s]["rebound_high"] == pytest.approx(100.0 * np.mean(v < -kr))
        assert f"{quad[s]['bump_high']:.0f} % high" in plot.layout["annotations"][k]["text"]
    sets = chassis.lap_damper_histograms(b)
    assert [label for label, _ in sets] == ["session"] + [f"lap {lap.number}" for lap in b.laps]
    for label, hists in sets:
        for h in hists:
            assert h.percent.sum() == pytest.approx(100.0), label
    # one trace per set in each of the four cells, the legend entries once
    assert len(plot.data) == 4 * len(sets)
    assert sum(bool(t["showlegend"]) for t in plot.data) == len(sets)


def test_dampers_and_transmissibility_unavailable_without_travel(a: SessionAnalysis) -> None:
    b = replace(a, result=replace(a.result, chassis=replace(a.result.chassis, potentiometer=None, damper=None,
                                                             transmissibility=None)))
    for build in (chassis.build_dampers, chassis.build_transmissibility):
        with pytest.raises(Unavailable, match="potentiometers"):
            build(b)


# ------------------------------------------------------------------------------ transmissibility
def test_transmissibility_figure_shows_fitted_and_expected_frequencies(a: SessionAnalysis) -> None:
    curves, table = chassis.build_transmissibility(a)
    trans = a.result.chassis.transmissibility
    assert trans is not None
    for k, (s, tr) in enumerate(zip(CORNER_SUFFIXES, trans, strict=True)):
        assert np.isfinite(tr.natural_frequency_hz) and np.isfinite(tr.expected_natural_frequency_hz)
        (main,) = [t for t in curves.data if t["name"].startswith(chassis.CORNER_LABELS[s] + " fn")]
        assert f"fn {tr.natural_frequency_hz:.1f} Hz" in main["name"]
        assert curves.layout["shapes"][k]["x0"] == tr.natural_frequency_hz
        (expected,) = _traces(curves, f"{chassis.CORNER_LABELS[s]} expected")
        np.testing.assert_allclose(expected["y"], tr.expected_magnitude[tr.frequency_hz > 0])
    cells = table.data[0]["cells"]["values"]
    assert cells[1] == [f"{tr.natural_frequency_hz:.2f}" for tr in trans]
    assert cells[3] == [f"{tr.expected_natural_frequency_hz:.2f}" for tr in trans]
    assert cells[5] == [f"{x:.2f}" for x in a.vehicle.ride_frequency_hz()]
    modes = chassis.frequency_references(a)["body_modes"]
    assert f"{modes[0]:.1f} / {modes[1]:.1f} / {modes[2]:.1f} Hz" in table.layout["title"]["text"]
    s = summary_dict(a)["session"]["transmissibility"]
    assert [s[c]["expected_natural_frequency_hz"] for c in CORNER_SUFFIXES] == [
        tr.expected_natural_frequency_hz for tr in trans]


# ------------------------------------------------------------------------------------ loads, slip
def test_loads_and_slip_best_lap_by_distance_then_the_session(a: SessionAnalysis) -> None:
    best = a.best_lap()
    assert best is not None
    lap_plot, session_plot = chassis.build_loads(a)
    assert lap_plot.link == "distance" and session_plot.link == ""
    rows = slice(best.start_index, best.end_index)
    for s in CORNER_SUFFIXES:
        fz, pot = [t for t in lap_plot.data if t.get("yaxis", "y") == "y" and chassis.CORNER_LABELS[s] in t["name"]]
        assert np.nanmax(fz["y"]) == pytest.approx(1e-3 * np.nanmax(a.columns[f"fz_{s}_n"][rows]))
        assert "potentiometers" in pot["name"] and pot["line"]["dash"] == "dot"
    lap_slip, _ = chassis.build_slip(a)
    sat = [t for t in lap_slip.data if "saturated" in t["name"]]
    for s in CORNER_SUFFIXES:
        n_sat = int(np.sum(a.columns[f"saturated_{s}"][rows] > 0.5))
        mine = [t for t in sat if t["name"].startswith(chassis.CORNER_LABELS[s])]
        assert len(mine) == (2 if n_sat else 0)
        for t in mine:  # every saturated sample, or an even stride of at most SATURATED_MARKS
            assert len(t["x"]) == n_sat if n_sat <= chassis.SATURATED_MARKS else len(t["x"]) <= chassis.SATURATED_MARKS


# --------------------------------------------------------------------------------- in the browser
def test_every_chassis_and_tyre_figure_draws_in_headless_chromium(a: SessionAnalysis, tmp_path: Path) -> None:
    if browser.find_chromium() is None:
        pytest.skip("chromium is not installed")
    parts, count = [], 0
    for spec in (*chassis.FIGURES, *tyre.FIGURES):
        plots = spec.build(a)
        count += len(plots)
        parts += [base.plot_html(p, f"{spec.key}-{i}") for i, p in enumerate(plots)]
    page = tmp_path / "figures.html"
    page.write_text(f"<!doctype html><html><head><meta charset='utf-8'><style>{base.PLOT_CSS}</style>"
                    f"{base.page_scripts()}</head><body>{''.join(parts)}</body></html>", encoding="utf-8")
    r = browser.check_page(page, tmp_path)
    assert r["errors"] == []
    assert r["plots"] == count and r["plots_drawn"] == count
