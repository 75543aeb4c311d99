"""The report's tyre figure against known inputs: the loads run from the static corner load to the
session's peak (the top curve is the model's at that load, also past the .tir's FZMAX), one figure when
both axles use the same .tir and one per axle otherwise, the operating points per corner (count, colour,
values) and one unit per axis."""

from __future__ import annotations

import re
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.report.analysis import SessionAnalysis, analyse_bag
from suspension_analysis.report.plots import tyre
from suspension_analysis.report.style import CORNER_COLOURS
from suspension_analysis.tyre import curves
from suspension_analysis.tyre.model import load_tir
from test.helpers.paths import ROOT, missing_data

SAMPLE = ROOT / "bags" / "sample_lmp1" / "bag"
OTHER_TIR = ROOT / "test" / "data" / "MagicFormula62_Parameters.tir"


@pytest.fixture(scope="module")
def a() -> SessionAnalysis:
    if not (SAMPLE / "metadata.yaml").is_file():
        missing_data(f"sample bag not found at {SAMPLE}")
    return analyse_bag(SAMPLE)


def _cell(trace: dict[str, Any]) -> str:
    return str(trace.get("xaxis", "x"))


def test_curve_loads() -> None:
    np.testing.assert_allclose(tyre.curve_loads(2000.0, 6000.0, 5), [2000, 3000, 4000, 5000, 6000])
    np.testing.assert_allclose(tyre.curve_loads(2000.0, 1500.0), [2000.0])
    np.testing.assert_allclose(tyre.curve_loads(2000.0, float("nan")), [2000.0])


def test_same_tyre_once_from_static_to_the_session_peak(a: SessionAnalysis) -> None:
    (unit,) = tyre.tyre_units(a)
    assert unit.axles == "front and rear" and unit.corners == CORNER_SUFFIXES
    peak = max(float(np.nanmax(a.columns[f"fz_{s}_n"])) for s in CORNER_SUFFIXES)
    assert unit.loads_n[0] == pytest.approx(a.vehicle.static_corner_loads_n().min())
    assert unit.loads_n[-1] == pytest.approx(peak)
    assert unit.loads_n.size == tyre.LOAD_STEPS
    (plot,) = tyre.build_tyres(a)
    m = a.tyre_front
    # top Fy-alpha curve: the model's pure lateral force at the session's peak load (slip angle = -alpha_MF)
    fy_curves = [t for t in plot.data if t["name"].startswith("Fz") and _cell(t) == "x"]
    assert len(fy_curves) == tyre.LOAD_STEPS
    top = fy_curves[-1]
    assert f"Fz {peak / 1e3:.1f} kN" in top["name"]
    if peak > m.fz_range_n[1]:
        assert "FZMAX" in top["name"]
    _, fy = m.fx_fy(peak, 0.0, -np.radians(np.asarray(top["x"])), 0.0, None, None)
    np.testing.assert_allclose(top["y"], fy / 1e3, rtol=1e-9, atol=1e-9)
    # the friction ellipse at the peak load is the combined-slip envelope there
    ellipses = [t for t in plot.data if t["name"].startswith("Fz") and _cell(t) == "x3"]
    el = curves.friction_ellipse(m, peak)
    np.testing.assert_allclose(ellipses[-1]["x"][:-1], el.fy_n / 1e3)
    np.testing.assert_allclose(ellipses[-1]["y"][:-1], el.fx_n / 1e3)


def test_operating_points_per_corner(a: SessionAnalysis) -> None:
    (plot,) = tyre.build_tyres(a)
    c = a.columns
    for s in CORNER_SUFFIXES:
        pts = [t for t in plot.data if t["mode"] == "markers" and t["legendgroup"] == s]
        assert [_cell(t) for t in pts] == ["x", "x2", "x3"]
        assert all(t["marker"]["color"] == CORNER_COLOURS[s] for t in pts)
        finite = np.isfinite(c[f"slip_angle_{s}_rad"]) & np.isfinite(c[f"fy_{s}_n"])
        n = int(finite.sum())
        assert len(pts[0]["x"]) == min(n, len(range(0, n, -(-n // tyre.OPERATING_POINTS))))
        assert len(pts[0]["x"]) <= tyre.OPERATING_POINTS
        # the points are the results' own samples in the figure's units (deg, kN)
        k = np.flatnonzero(finite)[0]
        assert pts[0]["x"][0] == pytest.approx(np.degrees(c[f"slip_angle_{s}_rad"][k]))
        assert pts[0]["y"][0] == pytest.approx(c[f"fy_{s}_n"][k] / 1e3)
        # and they lie where the curves are: Fy has the sign of the slip angle where both are large
        big = np.abs(np.asarray(pts[0]["x"])) > 1.0
        assert np.mean(np.sign(pts[0]["x"][big]) == np.sign(pts[0]["y"][big])) > 0.95


def test_front_and_rear_tyres_drawn_apart(a: SessionAnalysis) -> None:
    b = replace(a, tyre_rear=load_tir(OTHER_TIR), tyre_paths=(a.tyre_paths[0], OTHER_TIR))
    front, rear = tyre.tyre_units(b)
    assert (front.axles, front.corners, rear.axles, rear.corners) == ("front", ("fl", "fr"), "rear", ("rl", "rr"))
    static = b.vehicle.static_corner_loads_n()
    assert front.loads_n[0] == pytest.approx(static[:2].mean()) and rear.loads_n[0] == pytest.approx(static[2:].mean())
    assert rear.loads_n[-1] == pytest.approx(max(np.nanmax(b.columns["fz_rl_n"]), np.nanmax(b.columns["fz_rr_n"])))
    plots = tyre.build_tyres(b)
    assert len(plots) == 2
    assert OTHER_TIR.name in plots[1].layout["title"]["text"]
    groups = [{t["legendgroup"] for t in p.data if t["mode"] == "markers"} for p in plots]
    assert groups == [{"fl", "fr"}, {"rl", "rr"}]


def test_one_unit_per_axis(a: SessionAnalysis) -> None:
    (plot,) = tyre.build_tyres(a)
    titles = [v["title"]["text"] for k, v in plot.layout.items() if re.fullmatch(r"[xy]axis\d*", k)]
    assert len(titles) == 12
    for text in titles:
        units = re.findall(r"\[([^\]]+)\]", text)
        assert len(units) == 1, text
        assert units[0] in ("kN", "deg", "%", "N·m", "kN/deg", "kN/%"), text
