"""IMU gaps and sensor rates of real loggers, on the project's simulator, through a bag and the whole
offline analysis (``read_session`` -> ``analyse_session``), against the simulator's truth.

* An IMU gap of 0.5 s is bridged: one segment, no result rows inside the gap, the clean run's position
  error (within 10 %), loads (within 1 % of the static load) and laps.
* A 3 s IMU gap splits the session: two segments analysed in one ENU frame, no rows in the gap, the
  lap that holds the gap is not counted and the other is the clean run's.
* IMU 100 Hz with GPS 4 Hz (the same simulated session's 20 Hz fixes, every fifth kept), and
  potentiometers at half the IMU rate (the 200 Hz travel, every fourth kept): close to the clean run.
* IMU at 50 and 1000 Hz: position, loads and laps against the truth.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.io import SessionArrays
from suspension_analysis.io.intake import SPLIT_GAP_S, imu_segments, split_session, take_rows
from suspension_analysis.report.outputs import summary_dict
from suspension_analysis.report.segments import session_datum
from suspension_analysis.sim.sensors import GpsParams, ImuParams
from suspension_analysis.sim.session import SessionConfig, SimResult, simulate_session
from test.helpers.intake import CORNERS, FINE_HZ, IMU_HZ, analyse, errors

GAP_START_S = 40.0
"""Where the gaps begin, s since the first IMU stamp: inside lap 1 (the standing-start lap)."""


def static_load(sim: SimResult) -> tuple[float, float]:
    """Front and rear static corner load of the simulated car (its standstill before the start), N."""
    still = sim.table["t_s"] < 4.0
    return float(sim.table["fz_fl_n"][still].mean()), float(sim.table["fz_rl_n"][still].mean())


def without_imu(session: SessionArrays, start_s: float, length_s: float) -> SessionArrays:
    """``session`` with no IMU message stamped inside (start, start + length), s since the first."""
    imu = session.imu
    t = (imu.stamp_ns - imu.stamp_ns[0]) * 1e-9
    keep = np.flatnonzero(~((t > start_s) & (t < start_s + length_s))).astype(np.int64)
    return replace(session, imu=take_rows(imu, keep))


def assert_close(clean: dict[str, Any], bad: dict[str, Any], sim: SimResult) -> None:
    """The faulty run within 10 % of the clean run's position RMSE and 1 % of the static load per corner."""
    assert bad["position_rmse_m"] <= 1.10 * clean["position_rmse_m"], (clean, bad)
    static = static_load(sim)
    for i, c in enumerate(CORNERS):
        assert bad[f"fz_{c}_rmse_n"] <= clean[f"fz_{c}_rmse_n"] + 0.01 * static[i // 2], (c, clean, bad)


@pytest.fixture(scope="module")
def sim() -> SimResult:
    """The simulator's two-lap session, IMU 100 Hz, GPS 10 Hz, potentiometers 200 Hz."""
    return simulate_session(load_vehicle(None), SessionConfig(laps=2, seed=3, imu=ImuParams(rate_hz=IMU_HZ),
                                                              fine_rate_hz=FINE_HZ))


@pytest.fixture(scope="module")
def clean(sim: SimResult, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    a, _ = analyse(sim.session, tmp_path_factory.mktemp("clean") / "bag")
    return errors(a, sim)


def test_segments_of_the_stamps() -> None:
    s = np.array([0, 10, 20, 1_020_000_000, 1_030_000_000, 3_000_000_000], np.int64)
    assert imu_segments(s) == [(0, 3), (3, 5), (5, 6)]
    assert imu_segments(s, split_gap_s=1.5) == [(0, 5), (5, 6)]
    assert imu_segments(np.zeros(0, np.int64)) == []


@pytest.mark.parametrize("length_s", [0.5, 3.0])
def test_imu_gap(sim: SimResult, clean: dict[str, Any], tmp_path: Path, length_s: float) -> None:
    session = without_imu(sim.session, GAP_START_S, length_s)
    a, back = analyse(session, tmp_path / "bag")
    rep = back.repairs["/imu/data"]
    assert rep["gaps"] == 1 and rep["longest_gap_s"] == pytest.approx(length_s, abs=0.011)
    split = length_s > SPLIT_GAP_S
    assert rep["splits"] == int(split)
    t = a.columns["t_s"]
    assert not np.any((t > GAP_START_S + 0.005) & (t < GAP_START_S + length_s - 0.005))  # no invented rows
    assert t.size == len(back.imu)  # one row per kept IMU message
    pieces = split_session(back)
    assert len(pieces) == 1 + int(split)
    assert sum(len(p.imu) for p in pieces) == len(back.imu)
    summary = summary_dict(a)
    bad = errors(a, sim)
    assert_close(clean, bad, sim)
    clean_laps: list[float] = clean["laps"]
    if not split:
        assert "segments" not in summary["session"]
        np.testing.assert_allclose(bad["laps"], clean_laps, atol=0.02)
        return
    segs = summary["session"]["segments"]
    assert len(segs) == 2
    assert segs[0]["end_s"] < GAP_START_S + 0.011 and segs[1]["start_s"] > GAP_START_S + length_s - 0.011
    assert segs[0]["samples"] + segs[1]["samples"] == t.size
    # Lap 1 holds the gap: not counted; lap 2 is the clean run's, numbered 1.
    kept = [lap for lap in sim.laps if not lap["start_s"] <= GAP_START_S <= lap["end_s"]]
    assert len(kept) == len(sim.laps) - 1
    assert [lap.number for lap in a.laps] == [1]
    np.testing.assert_allclose(bad["laps"], clean_laps[1:], atol=0.02)
    assert a.laps[0].start_s > GAP_START_S + length_s
    # Without a configured datum every segment takes the session's first valid fix (one ENU frame).
    first = session_datum(back)
    assert first is not None and first.lat_deg == back.fix.latitude_deg[0]
    assert session_datum(pieces[1]) != first
    assert any("2 segments" in n for n in summary["notes"])


def test_potentiometers_at_half_the_imu_rate(sim: SimResult, clean: dict[str, Any], tmp_path: Path) -> None:
    travel = sim.session.travel
    assert travel is not None
    step = int(round(1.0 / (np.median(np.diff(travel.stamp_ns)) * 1e-9) / (IMU_HZ / 2)))
    assert step == 4  # the simulator's 200 Hz travel down to 50 Hz
    half = replace(sim.session, travel=take_rows(travel, np.arange(0, len(travel), step, dtype=np.int64)))
    a, back = analyse(half, tmp_path / "bag")
    assert back.travel is not None
    assert back.repairs["/suspension/travel"]["median_period_s"] == pytest.approx(2.0 / IMU_HZ, rel=1e-6)
    assert a.has_travel and np.isfinite(a.columns["fz_pot_fl_n"]).mean() > 0.99  # travel on the IMU base
    bad = errors(a, sim)
    assert_close(clean, bad, sim)
    np.testing.assert_allclose(bad["laps"], clean["laps"], atol=0.02)


def test_gps_4hz_with_imu_100hz(tmp_path: Path) -> None:
    cfg = SessionConfig(laps=2, seed=3, imu=ImuParams(rate_hz=IMU_HZ), gps=GpsParams(rate_hz=20.0),
                        fine_rate_hz=FINE_HZ)
    s20 = simulate_session(load_vehicle(None), cfg)
    rows = np.arange(0, len(s20.session.fix), 5, dtype=np.int64)
    assert s20.session.vel is not None and len(s20.session.vel) == len(s20.session.fix)
    s4 = replace(s20.session, fix=take_rows(s20.session.fix, rows), vel=take_rows(s20.session.vel, rows))
    clean_a, _ = analyse(s20.session, tmp_path / "gps20")
    a, back = analyse(s4, tmp_path / "gps4")
    assert 1.0 / back.repairs["/gps/fix"]["median_period_s"] == pytest.approx(4.0, rel=1e-6)
    assert back.repairs["/gps/fix"]["gaps"] == 0
    clean_e, bad = errors(clean_a, s20), errors(a, s20)
    assert_close(clean_e, bad, s20)
    np.testing.assert_allclose(bad["laps"], clean_e["laps"], atol=0.02)


@pytest.mark.parametrize("rate_hz", [50.0, 1000.0])
def test_imu_rate(rate_hz: float, tmp_path: Path) -> None:
    cfg = SessionConfig(laps=2, seed=3, imu=ImuParams(rate_hz=rate_hz), fine_rate_hz=FINE_HZ)
    s = simulate_session(load_vehicle(None), cfg)
    a, back = analyse(s.session, tmp_path / "bag")
    assert 1.0 / back.repairs["/imu/data"]["median_period_s"] == pytest.approx(rate_hz, rel=1e-6)
    e = errors(a, s)
    assert e["position_rmse_m"] < 1.2
    static = static_load(s)
    for i, c in enumerate(CORNERS):  # 100 Hz gives 2.1 %; 50 Hz 3.8 %, 1000 Hz 1.8 %
        assert e[f"fz_{c}_rmse_n"] < 0.05 * static[i // 2], (c, e)
    truth_laps = [lap["time_s"] for lap in s.laps]
    assert len(e["laps"]) == len(truth_laps)
    # The standing start is timed from the first moving sample (0.5 m/s), the flying lap at the line.
    assert abs(e["laps"][0] - truth_laps[0]) < 0.1 and abs(e["laps"][1] - truth_laps[1]) < 0.02, (e, truth_laps)


def test_renamed_topics_in_sqlite3(sim: SimResult, tmp_path: Path) -> None:
    """A logger's own topic names in a sqlite3 bag, mapped per role: the clean run, number for number."""
    from suspension_analysis.fusion.geodesy import Datum
    from suspension_analysis.io import read_session
    from suspension_analysis.io.contract import input_streams
    from suspension_analysis.io.writer import write_bag
    from suspension_analysis.report.analysis import analyse_session
    from suspension_analysis.report.models import load_models
    from suspension_analysis.sim.session import DEFAULT_DATUM

    names = {"/imu/data": "/vectornav/imu", "/gps/fix": "/ublox/fix", "/gps/vel": "/ublox/fix_velocity",
             "/suspension/travel": "/logger/pots"}
    bag = write_bag(tmp_path / "renamed", [replace(s, topic=names[s.topic]) for s in input_streams(sim.session)],
                    storage="sqlite3")
    roles = {"imu": "/vectornav/imu", "fix": "/ublox/fix", "vel": "/ublox/fix_velocity", "travel": "/logger/pots"}
    back = read_session(bag, topics=roles)
    assert set(back.repairs) == set(names.values())
    a = analyse_session(back, bag, *load_models(None, None), datum=Datum(*DEFAULT_DATUM))
    c, _ = analyse(sim.session, tmp_path / "plain")
    for k in ("x_m", "y_m", "fz_fl_n", "fz_pot_rr_n", "slip_angle_fl_rad"):
        np.testing.assert_array_equal(a.columns[k], c.columns[k], err_msg=k)
    assert [lap.time_s for lap in a.laps] == [lap.time_s for lap in c.laps] and len(a.laps) == len(sim.laps)


def test_segments_that_cannot_be_analysed_are_named(sim: SimResult, tmp_path: Path) -> None:
    """After a 3 s IMU gap, a segment without any GPS fix is left out with a note, a stretch under 5 s
    between two gaps too; the rest is analysed."""
    from suspension_analysis.report.segments import MIN_SEGMENT_S

    s = without_imu(without_imu(sim.session, GAP_START_S, 3.0), GAP_START_S + 5.0, 2.0)  # 43-45 s: 2 s
    t_fix = (s.fix.stamp_ns - s.imu.stamp_ns[0]) * 1e-9
    late = t_fix > 100.0
    lat = s.fix.latitude_deg.copy()
    lat[late] = np.nan  # no usable fix after 100 s, from the receiver
    s = replace(s, fix=replace(s.fix, latitude_deg=lat), vel=None)
    s = without_imu(s, 100.0, 1.5)  # the last segment starts at 101.5 s, without a fix
    a, back = analyse(s, tmp_path / "bag")
    assert back.repairs["/imu/data"]["splits"] == 3
    notes = summary_dict(a)["notes"]
    assert any("analysed as 2 segments" in n for n in notes), notes
    assert any("segment 43.0-45.0 s not analysed: shorter than" in n and f"{MIN_SEGMENT_S:g} s" in n for n in notes)
    assert any(n.startswith("segment 101.5-") and "GPS" in n for n in notes), notes
    t = a.columns["t_s"]
    assert t[-1] <= 100.0 and not np.any((t > GAP_START_S) & (t < GAP_START_S + 5.0))
    assert np.all(np.isfinite(a.columns["x_m"]))
