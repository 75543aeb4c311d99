"""Sessions compared: the per-session files (``best_lap.csv``, ``transmissibility.csv``) and the index page.

Three demo sessions with known differences: ``A`` the baseline, ``B`` the same car on a slower speed
profile (a slower lap, known from the lap detection), ``C`` the bag of ``A`` analysed with a vehicle file
whose static ride heights are 5 mm higher (the absolute ride heights must read 5 mm higher and nothing
else change). The index is checked against those differences and drawn in headless Chromium.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis.fusion.synthetic import SyntheticTrack
from suspension_analysis.report.analysis import SessionAnalysis, analyse_session
from suspension_analysis.report.browser import check_page, dump_dom, find_chromium
from suspension_analysis.report.compare import (
    BEST_LAP_FILE,
    TRANSMISSIBILITY_FILE,
    index_html,
    line_offset_m,
    load_sessions,
    match_corners,
    read_table,
    time_delta_between,
    write_compare_files,
)
from suspension_analysis.report.delta import lap_time_at
from suspension_analysis.report.demo import demo_session, demo_track
from suspension_analysis.report.errors import ReportError
from suspension_analysis.report.models import load_models
from suspension_analysis.report.outputs import summary_dict
from suspension_analysis.report.units import lap_time_text, speed_text
from test.helpers.paths import missing_data

RAISE_M = 0.005
"""Static ride-height change of session C, m."""

Batch = tuple[Path, dict[str, SessionAnalysis], list[dict[str, Any]]]
"""The output folder, the analyses by session name and the batch rows."""


def _analyse(
    name: str, out: Path, track: SyntheticTrack | None, raise_m: float = 0.0
) -> tuple[SessionAnalysis, dict[str, Any]]:
    vehicle, tf, tr, paths = load_models(None, None)
    if raise_m:
        g = vehicle.geometry
        points = np.array(g.ride_height_points_m, np.float64)
        points[:, 2] += raise_m  # the floor's measuring points up: the static ride heights up as much
        vehicle = replace(vehicle, geometry=replace(g, ride_height_points_m=points))
        np.testing.assert_allclose(vehicle.geometry.static_ride_height_m - g.static_ride_height_m, raise_m, atol=1e-6)
    a = analyse_session(demo_session(66.0, seed=3, track=track), Path(name), vehicle, tf, tr, paths)
    (out / name).mkdir(parents=True)
    write_compare_files(out / name, a)
    row = {**summary_dict(a), "name": name, "report": f"{name}/report.html"}
    return a, row


@pytest.fixture(scope="module")
def batch(tmp_path_factory: pytest.TempPathFactory) -> Batch:
    out = tmp_path_factory.mktemp("compare")
    base = demo_track()
    slow = SyntheticTrack(replace(base.spec, speed_max_mps=28.0), *base.coefs)
    done = [_analyse("A", out, None), _analyse("B", out, slow), _analyse("C", out, None, RAISE_M)]
    analyses = {r["name"]: a for a, r in done}
    return out, analyses, [r for _, r in done]


def test_units_read_as_an_engineer_reads_them() -> None:
    assert [lap_time_text(x) for x in (83.4567, 59.9996, 7.5, 125.0)] == [
        "1:23.457",
        "1:00.000",
        "0:07.500",
        "2:05.000",
    ]
    assert lap_time_text(float("nan")) == "–" and lap_time_text(None) == "–"
    assert speed_text(100 / 3.6) == "100.0 km/h (27.8 m/s)"


def test_best_lap_file_is_the_best_lap_by_distance(batch: Batch) -> None:
    out, analyses, _ = batch
    a = analyses["A"]
    best = a.best_lap()
    assert best is not None and len(a.laps) == 2
    t = read_table(out / "A" / BEST_LAP_FILE)
    assert t is not None
    d = t["lap_distance_m"]
    assert d[0] == 0.0 and np.allclose(np.diff(d)[:-1], 1.0) and d[-1] == pytest.approx(best.length_m, abs=1e-6)
    assert t["time_s"][-1] == pytest.approx(best.time_s, abs=1e-6)  # the lap ends at its lap time
    assert t["time_s"][0] == 0.0 and np.all(np.diff(t["time_s"]) > 0)
    at = lap_time_at(a.lap_distance_m, a.columns["t_s"], best, d)
    ok = np.isfinite(at)  # from the lap's first sample on (the line is crossed between two samples)
    assert ok.sum() >= d.size - 1
    np.testing.assert_allclose(t["time_s"][ok], at[ok], atol=1e-7)
    # Elapsed time over distance is 1 / speed: the time column and the speed column agree (independent
    # channels: the time from the fused track's distance, the speed from the fused velocity).
    dtdd = np.gradient(t["time_s"], d)[5:-5]
    assert np.median(np.abs(dtdd * t["speed_mps"][5:-5] - 1.0)) < 0.01
    for c in ("fl", "fr", "rl", "rr"):
        assert f"ride_height_abs_{c}_m" in t and f"fz_{c}_n" in t
    assert {"understeer_rad", "heave_m", "rake_m"} <= set(t)
    # C is A's bag with the static ride heights raised: absolute ride heights 5 mm up, the rest equal.
    tc = read_table(out / "C" / BEST_LAP_FILE)
    assert tc is not None
    # (to 1 um: the raised points move a little differently with roll and pitch, a second-order effect)
    np.testing.assert_allclose(tc["ride_height_abs_fl_m"] - t["ride_height_abs_fl_m"], RAISE_M, atol=1e-6)
    np.testing.assert_allclose(tc["time_s"], t["time_s"], atol=1e-9)


def test_transmissibility_file_holds_the_curves(batch: Batch) -> None:
    out, analyses, _ = batch
    tr = analyses["A"].result.chassis.transmissibility
    assert tr is not None
    t = read_table(out / "A" / TRANSMISSIBILITY_FILE)
    assert t is not None
    np.testing.assert_allclose(t["frequency_hz"], tr[0].frequency_hz, rtol=1e-8)
    np.testing.assert_allclose(t["magnitude_rr"], tr[3].magnitude, rtol=1e-8)
    np.testing.assert_allclose(t["coherence_fl"], tr[0].coherence, rtol=1e-8)


def test_time_delta_against_the_fastest(batch: Batch) -> None:
    out, analyses, rows = batch
    sessions = {s.name: s for s in load_sessions(out, rows)}
    a, b = sessions["A"].best_lap, sessions["B"].best_lap
    assert a is not None and b is not None
    grid, own = time_delta_between(a, a)
    assert np.all(own == 0.0) and grid.size == a["lap_distance_m"].size
    # B drives the same line slower: behind at the end of the lap by the difference of the lap times.
    lap_a, lap_b = analyses["A"].best_lap(), analyses["B"].best_lap()
    assert lap_a is not None and lap_b is not None
    gap = lap_b.time_s - lap_a.time_s
    _, db = time_delta_between(b, a)
    assert gap > 1.0
    end = np.flatnonzero(np.isfinite(db))[-1]
    # (the fused lap lengths differ by a fraction of a metre: some hundredths of a second at the line)
    assert abs(lap_b.length_m - lap_a.length_m) < 1.0 and db[end] == pytest.approx(gap, abs=0.05)
    assert np.nanmin(db) > -0.05  # slower everywhere (never meaningfully ahead)


def test_corners_are_matched_by_apex_distance() -> None:
    ref = [
        {"number": 1, "apex_m": 100.0},
        {"number": 2, "apex_m": 330.0},
        {"number": 3, "apex_m": 350.0},
        {"number": 4, "apex_m": 600.0},
    ]
    # The other session found an extra kink before turn 1 (its numbers shift) and no turn 4.
    other = [
        {"number": 1, "apex_m": 20.0},
        {"number": 2, "apex_m": 112.0},
        {"number": 3, "apex_m": 336.0},
        {"number": 4, "apex_m": 344.0},
    ]
    assert match_corners(ref, other) == {1: 2, 2: 3, 3: 4}
    assert match_corners(ref, other, tolerance_m=7.0) == {2: 3, 3: 4}
    assert match_corners(ref, ref) == {1: 1, 2: 2, 3: 3, 4: 4}
    assert match_corners(ref, []) == {}


def _cells(page: str, section: str, header: str) -> list[list[str]]:
    """Text of the table rows after ``<h3>{header}`` in section ``section`` of the index."""
    sec = page.split(f'<section id="{section}">', 1)[1].split("</section>", 1)[0]
    tab = sec.split(header, 1)[1].split("</table>", 1)[0]
    rows = re.findall(r"<tr[^>]*>(.*?)</tr>", tab.split("<tbody>", 1)[1], re.S)
    return [[re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", r, re.S)] for r in rows]


def test_index_compares_the_sessions(batch: Batch) -> None:
    out, analyses, rows = batch
    page = index_html([*rows, {"bag": "/bags/broken", "error": "broken: not a bag"}], out)
    for name in ("A", "B", "C"):
        assert f'href="{name}/report.html"' in page
    assert "broken: not a bag" in page
    assert "start/finish line" not in page  # the three sessions started from the same place
    best_a = analyses["A"].best_lap()
    assert best_a is not None
    assert lap_time_text(best_a.time_s) in page and re.search(r"\d+\.\d km/h \(\d+\.\d m/s\)", page)
    # Changes against A: C's absolute ride heights 5.0 mm higher at every point, loads unchanged.
    rh = _cells(page, "platform", "Minimum absolute ride height")
    assert [r[0] for r in rh] == ["front left", "front right", "rear left", "rear right"]
    for r in rh:  # point, A, B, C, B − A, C − A
        assert r[5] == "+5.0"
        assert float(r[3]) - float(r[1]) == pytest.approx(5.0, abs=0.051)
    fz = _cells(page, "platform", "Peak vertical load")
    assert all(r[5] == "0.00" for r in fz)
    fn = _cells(page, "transmissibility", "Natural frequency")
    summary_fn = [rows[0]["session"]["transmissibility"][c]["natural_frequency_hz"] for c in ("fl", "fr", "rl", "rr")]
    assert [r[1] for r in fn] == ["–" if f is None else f"{f:.2f}" for f in summary_fn]
    # Without track_corners in the summaries the balance section says so.
    bare = [{k: v for k, v in r.items() if k not in ("track_corners", "corner_table")} for r in rows]
    assert "no <code>track_corners</code>" in index_html(bare, out)
    assert page.count('class="plot"') >= 8 and "plotly" in page and "matplotlib" not in page


def test_index_balance_per_corner(batch: Batch) -> None:
    out, analyses, rows = batch
    keep = ("track_corners", "corner_table")  # replaced here by known corners
    a, b = ({k: v for k, v in r.items() if k not in keep} for r in rows[:2])
    best_a, best_b = a["best_lap"]["lap"], b["best_lap"]["lap"]
    a["track_corners"] = [
        {"number": 1, "start_m": 250.0, "apex_m": 330.0, "end_m": 380.0, "direction": 1},
        {"number": 2, "start_m": 500.0, "apex_m": 560.0, "end_m": 620.0, "direction": -1},
    ]
    # B found an extra corner near the line (numbers shift by one) and its apexes 12 m later.
    b["track_corners"] = [
        {"number": 1, "start_m": 0.0, "apex_m": 10.0, "end_m": 30.0, "direction": 1},
        {"number": 2, "start_m": 262.0, "apex_m": 342.0, "end_m": 392.0, "direction": 1},
        {"number": 3, "start_m": 512.0, "apex_m": 572.0, "end_m": 632.0, "direction": -1},
    ]
    # summary.json's corner_table: per lap, per corner (only the best lap is compared)
    a["corner_table"] = [
        {
            "lap": best_a,
            "corners": [
                {"number": 1, "understeer_mean_rad": 0.010, "min_speed_mps": 20.0, "understeer_angle_mean_rad": 0.02},
                {"number": 2, "understeer_mean_rad": -0.004, "min_speed_mps": None},
            ],
        },
        {"lap": best_a + 1, "corners": [{"number": 1, "understeer_mean_rad": 0.5, "min_speed_mps": 1.0}]},
    ]
    b["corner_table"] = [
        {
            "lap": best_b,
            "corners": [{"number": 2, "understeer_mean_rad": 0.006}, {"number": 3, "understeer_mean_rad": 0.002}],
        }
    ]
    page = index_html([a, b], out)
    u = _cells(page, "balance", "Understeer per corner")
    deg = 180.0 / math.pi
    assert [r[0] for r in u] == ["T1 L", "T2 R"]
    assert u[0][2:] == [f"{0.010 * deg:.2f}", f"{0.006 * deg:.2f}", f"{(0.006 - 0.010) * deg:+.2f}"]
    assert u[1][2:] == [f"{-0.004 * deg:.2f}", f"{0.002 * deg:.2f}", f"{0.006 * deg:+.2f}"]
    # The steering-based understeer angle where a session has one (B logged no steering angle).
    ua = _cells(page, "balance", "Understeer angle from the steering")
    assert ua[0][2:] == [f"{0.02 * deg:.2f}", "–", "–"] and len(ua) == 1
    # Minimum speed: the table's where it has one, else from best_lap.csv (against the results rows of
    # the best lap directly).
    v = _cells(page, "balance", "Minimum speed per corner")
    assert v[0][2] == "72.0"
    an = analyses["A"]
    lap = an.best_lap()
    assert lap is not None
    s = slice(lap.start_index, lap.end_index)
    d, speed = an.lap_distance_m[s], an.columns["speed_mps"][s]
    direct = float(np.min(speed[(d >= 500.0) & (d <= 620.0)])) * 3.6
    assert float(v[1][2]) == pytest.approx(direct, abs=0.3)
    # Without a corner table the understeer is the best lap's mean over the corner.
    del a["corner_table"]
    page = index_html([a, b], out)
    u = _cells(page, "balance", "Understeer per corner")
    assert "Understeer angle from the steering" not in page
    us = an.columns["understeer_rad"][s][(d >= 250.0) & (d <= 380.0)]
    assert float(u[0][2]) == pytest.approx(float(np.nanmean(us)) * deg, abs=0.02)


def test_index_renders_in_headless_chromium(batch: Batch, tmp_path: Path) -> None:
    if find_chromium() is None:
        missing_data("chromium not installed (needed for the browser test)")
    out, _, rows = batch
    index = out / "index.html"
    page = index_html(rows, out)
    index.write_text(page, encoding="utf-8")
    result = check_page(index, tmp_path)
    assert result["errors"] == []
    assert result["plots"] == page.count('class="plot"') >= 8
    assert result["plots_drawn"] == result["plots"]
    assert all(n > 0 for n in result["traces"])
    dom = dump_dom(index.resolve().as_uri())
    table = dom.split('<section id="sessions">', 1)[1].split("</table>", 1)[0]
    assert all(f'<a href="{n}/report.html">{n}</a>' in table for n in ("A", "B", "C"))


@pytest.mark.parametrize("shift_m", [0.0, 120.0, -250.0])
def test_start_finish_line_offset_is_found_from_the_curvature(batch: Batch, shift_m: float) -> None:
    out, _, rows = batch
    sessions = {s.name: s for s in load_sessions(out, rows)}
    a, b = sessions["A"].best_lap, sessions["B"].best_lap
    assert a is not None and b is not None
    # B's lap as if its line were shift_m further along A's lap: the same lap, distances rotated.
    length = float(b["lap_distance_m"][-1])
    moved = {k: v.copy() for k, v in b.items()}
    moved["lap_distance_m"] = np.mod(b["lap_distance_m"] - shift_m, length)
    order = np.argsort(moved["lap_distance_m"])
    moved = {k: v[order] for k, v in moved.items()}
    assert line_offset_m(moved, a) == pytest.approx(shift_m, abs=2.0)
    assert line_offset_m(a, a) == 0.0


def test_files_of_an_earlier_session_do_not_survive_and_a_damaged_file_is_left_out(tmp_path: Path) -> None:
    vehicle, tf, tr, paths = load_models(None, None)
    short = analyse_session(demo_session(12.0, seed=5, with_travel=False), Path("short"), vehicle, tf, tr, paths)
    assert short.best_lap() is None and short.result.chassis.transmissibility is None
    folder = tmp_path / "short"
    folder.mkdir()
    for name in (BEST_LAP_FILE, TRANSMISSIBILITY_FILE):  # left by an earlier run into this folder
        (folder / name).write_text("lap_distance_m,time_s\n0,0\n1,0.05\n")
    assert write_compare_files(folder, short) == []
    assert not (folder / BEST_LAP_FILE).exists() and not (folder / TRANSMISSIBILITY_FILE).exists()
    (folder / BEST_LAP_FILE).write_text("lap_distance_m,time_s\n0,zero\n")
    with pytest.raises(ReportError, match="best_lap.csv"):
        read_table(folder / BEST_LAP_FILE)
    row = {**summary_dict(short), "name": "short", "report": "short/report.html"}
    (s,) = load_sessions(tmp_path, [row])
    assert s.best_lap is None
    page = index_html([row], tmp_path)
    assert "no complete lap" in page and "No session has a complete lap" in page
