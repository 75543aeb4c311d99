"""The intake stage (``io.intake``): each repair on a small stream with a known answer, the whole stage
through a bag (``read_session``), ``summary.json``'s ``input_repairs`` and the per-message stamp rule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.io import SessionArrays, read_session, write_input_bag
from suspension_analysis.io.intake import (
    GAP_PERIODS,
    clean_fix,
    clean_imu,
    clean_travel,
    clean_vel,
    order_stream,
    take_rows,
)
from suspension_analysis.nodes.sync import StampBuffer
from suspension_analysis.stamps import ACCEPT, JUMP, JUMP_BACK_NS, LATE, REPEATED, stamp_verdict
from test.helpers.bags import T0, make_session

MS = 1_000_000


def stream(stamps_ms: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns, from T0) and a payload column equal to the stamp in ms (so each sample differs)."""
    s = T0 + np.round(np.asarray(stamps_ms) * MS).astype(np.int64)
    return s, np.asarray(stamps_ms, float).reshape(-1, 1)


def test_clean_stream_is_passed_unchanged() -> None:
    s, p = stream(list(np.arange(100) * 5.0))
    rows, rep = order_stream(s, p, np.ones(100, bool))
    np.testing.assert_array_equal(rows, np.arange(100))
    assert not rep.repaired and rep.kept == rep.received == 100
    assert rep.median_period_s == pytest.approx(0.005)


def test_out_of_order_is_sorted_by_stamp_and_counted() -> None:
    s, p = stream([0, 5, 10, 25, 15, 20, 30, 35, 12])  # 15 and 20 arrive after 25; 12 after 35
    rows, rep = order_stream(s, p, np.ones(9, bool))
    assert rep.counts["out_of_order"] == 3
    np.testing.assert_array_equal(p[rows, 0], [0, 5, 10, 12, 15, 20, 25, 30, 35])
    assert rep.kept == 9


def test_exact_duplicates_and_repeated_stamps() -> None:
    s, p = stream([0, 5, 5, 10, 15, 15, 15, 20])
    p[2] = p[1]  # an exact copy of the sample before
    p[5] = 99.0  # the same stamp with another payload: the first one is kept
    p[6] = p[4]  # a copy of the first sample of its stamp
    rows, rep = order_stream(s, p, np.ones(8, bool))
    assert rep.counts["duplicate"] == 2 and rep.counts["stamp_repeated"] == 1
    np.testing.assert_array_equal(rows, [0, 1, 3, 4, 7])
    assert np.all(np.diff(s[rows]) > 0)


def test_nonfinite_samples_dropped() -> None:
    s, p = stream([0, 5, 10, 15])
    rows, rep = order_stream(s, p, np.array([True, False, True, True]))
    assert rep.counts["nonfinite_dropped"] == 1 and list(rows) == [0, 2, 3]


def test_absurd_stamps_and_a_clock_jumping_back() -> None:
    base = list(np.arange(0, 3000, 5.0))  # 3 s at 200 Hz
    years = 3.0e12  # a stamp about 95 years later, in ms
    s, p = stream([*base[:100], years, *base[100:]])
    s, p = np.insert(s, 50, 0), np.insert(p, 50, [[-1.0]], axis=0)  # and a zero stamp (its log time too)
    rows, rep = order_stream(s, p, np.ones(s.size, bool))
    assert rep.counts["absurd_stamp"] == 2 and rep.kept == s.size - 2
    # the source restarts 2 s back after 3 s and runs 2 s more: only what lies after 3 s is kept
    s2, p2 = stream([*base, *(np.arange(1000, 3000 + 2000, 5.0))])
    rows, rep = order_stream(s2, p2, np.ones(s2.size, bool))
    assert rep.counts["clock_jump"] == int(np.count_nonzero(np.arange(1000, 5000, 5.0) <= base[-1]))
    assert np.all(np.diff(s2[rows]) > 0) and p2[rows, 0].max() == 4995.0
    assert rep.counts["out_of_order"] == 0


def test_gaps_are_flagged_not_filled() -> None:
    t = np.arange(0, 2000, 10.0)
    t = np.concatenate([t[t < 800], t[t >= 1300]])  # a 0.5 s gap at 100 Hz
    s, p = stream(list(t))
    rows, rep = order_stream(s, p, np.ones(s.size, bool))
    assert rep.counts["gaps"] == 1 and rep.longest_gap_s == pytest.approx(0.51)
    assert rep.kept == s.size  # no invented rows
    # a step of less than GAP_PERIODS median steps is jitter, not a gap
    s, p = stream([0, 10, 20, 10 * (2 + GAP_PERIODS - 0.5), 80])
    assert order_stream(s, p, np.ones(5, bool))[1].counts["gaps"] == 0


def test_per_topic_field_rules(session: SessionArrays) -> None:
    imu = session.imu
    imu.linear_acceleration[10, 1] = np.nan
    imu.angular_velocity[20, 0] = np.inf
    cleaned, rep = clean_imu(imu)
    assert rep.counts["nonfinite_dropped"] == 2 and len(cleaned) == len(imu) - 2
    assert np.all(np.isfinite(cleaned.linear_acceleration)) and np.all(np.isfinite(cleaned.angular_velocity))
    fix = session.fix
    fix.latitude_deg[3] = np.nan
    fix.position_covariance[5, 0] = np.nan
    fix.status[8], fix.longitude_deg[8] = -1, np.nan  # a no-fix message: kept for the fusion's count
    cleaned_fix, rep = clean_fix(fix)
    assert rep.counts["nonfinite_dropped"] == 1 and rep.counts["nonfinite_fields"] == 1
    assert len(cleaned_fix) == len(fix) - 1 and cleaned_fix.status[7] == -1
    assert cleaned_fix.position_covariance_type[4] == 0 and np.all(cleaned_fix.position_covariance[4] == 0.0)
    assert session.vel is not None and session.travel is not None
    vel = session.vel
    vel.covariance[2, 0] = np.inf
    vel.linear[7, 2] = np.nan
    cleaned_vel, rep = clean_vel(vel)
    assert rep.counts["nonfinite_dropped"] == 1 and rep.counts["nonfinite_fields"] == 1
    assert np.all(np.isfinite(cleaned_vel.covariance))
    travel = session.travel
    travel.position_m[4, 2] = np.inf
    travel.position_m[9, :] = np.nan
    cleaned_travel, rep = clean_travel(travel)
    assert rep.counts["nonfinite_dropped"] == 1 and rep.counts["nonfinite_fields"] == 1
    assert np.isnan(cleaned_travel.position_m[4, 2]) and np.isfinite(cleaned_travel.position_m[4, [0, 1, 3]]).all()


@pytest.fixture()
def session() -> SessionArrays:
    return make_session()


def messy(session: SessionArrays, seed: int = 3) -> SessionArrays:
    """``session``'s IMU with 1 % exact duplicates, 1 % messages late by up to 150 ms and a NaN burst,
    in arrival order (what a logger writes)."""
    rng = np.random.default_rng(seed)
    imu = session.imu
    n = len(imu)
    arrival = imu.stamp_ns.astype(float)
    late = rng.choice(n, n // 100, replace=False)
    arrival[late] += rng.uniform(10, 150, late.size) * MS
    order = np.argsort(arrival, kind="stable")
    chosen = set(rng.choice(n, n // 100, replace=False).tolist())
    seq: list[int] = []  # the arrival sequence, each chosen message twice
    for j, k in enumerate(order.tolist()):
        seq.append(k)
        if j in chosen:
            seq.append(k)
    bad = take_rows(imu, np.asarray(seq))
    bad.log_time_ns = arrival[np.asarray(seq)].astype(np.int64)  # recorded on arrival
    bad.angular_velocity = bad.angular_velocity.copy()
    bad.angular_velocity[200:205, 2] = np.nan  # a NaN burst in one field
    return SessionArrays(bad, session.fix, session.vel, session.travel)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_read_session_repairs_a_messy_bag(tmp_path: Path, session: SessionArrays, storage: str) -> None:
    bad = messy(session)
    back = read_session(write_input_bag(tmp_path / "bag", bad, storage=storage))
    rep = back.repairs["/imu/data"]
    n = len(session.imu)
    assert rep["received"] == len(bad.imu) == n + n // 100
    assert rep["duplicate"] == n // 100
    assert rep["out_of_order"] > 0 and rep["nonfinite_dropped"] == 5
    assert rep["kept"] == n - 5 == len(back.imu)
    keep = np.setdiff1d(np.arange(n), np.flatnonzero(np.isin(session.imu.stamp_ns, bad.imu.stamp_ns[200:205])))
    np.testing.assert_array_equal(back.imu.stamp_ns, session.imu.stamp_ns[keep])
    np.testing.assert_array_equal(back.imu.angular_velocity, session.imu.angular_velocity[keep])
    assert back.repairs["/gps/fix"]["kept"] == len(session.fix) and not any(
        back.repairs["/gps/fix"][k] for k in ("duplicate", "out_of_order", "nonfinite_dropped"))
    raw = read_session(tmp_path / "bag", intake=False)
    assert len(raw.imu) == len(bad.imu) and raw.repairs == {}


def test_stamp_verdict_is_the_per_message_rule() -> None:
    assert stamp_verdict(-1, 5) == ACCEPT
    assert stamp_verdict(100, 101) == ACCEPT
    assert stamp_verdict(100, 100) == REPEATED
    assert stamp_verdict(100, 99) == LATE
    assert stamp_verdict(100, 0) == LATE
    assert stamp_verdict(2 * JUMP_BACK_NS, JUMP_BACK_NS - 1) == JUMP
    assert stamp_verdict(2 * JUMP_BACK_NS, JUMP_BACK_NS) == LATE
    # the live stamp buffer follows it, and the offline stage keeps the same messages of an ordered stream
    # with repeats and a jump back (where the buffer restarts, the offline stage keeps the first clock)
    s, p = stream([0, 5, 5, 10, 8, 15, 20])
    buf = StampBuffer(100)
    accepted = [k for k in range(s.size) if buf.push(int(s[k]), k)]
    assert accepted == [0, 1, 3, 5, 6] and buf.repeated == 1 and buf.late == 1
    rows, rep = order_stream(s, p, np.ones(s.size, bool))
    assert rep.counts["duplicate"] == 1 and rep.counts["out_of_order"] == 1
    assert sorted(set(rows.tolist()) - {4}) == accepted  # offline, the late sample is sorted in


def test_report_shows_the_repairs_and_matches_the_clean_run(tmp_path: Path) -> None:
    import json

    from suspension_analysis.report.cli import make_report
    from suspension_analysis.report.demo import demo_session

    clean = demo_session(40.0)
    messy_bag = write_input_bag(tmp_path / "messy", messy(clean, seed=5))
    clean_bag = write_input_bag(tmp_path / "clean", clean)
    make_report(messy_bag, tmp_path / "out_messy")
    make_report(clean_bag, tmp_path / "out_clean")
    got = json.loads((tmp_path / "out_messy" / "summary.json").read_text())
    ref = json.loads((tmp_path / "out_clean" / "summary.json").read_text())
    imu = got["input_repairs"]["/imu/data"]
    n = len(clean.imu)
    assert imu["duplicate"] == n // 100 and imu["nonfinite_dropped"] == 5 and imu["out_of_order"] > 0
    assert not any(ref["input_repairs"]["/imu/data"][k] for k in ("duplicate", "out_of_order", "nonfinite_dropped"))
    page = (tmp_path / "out_messy" / "report.html").read_text()
    assert "What the data needed" in page and f"{n // 100} exact duplicates dropped" in page
    # five IMU samples fewer, the rest as in the clean bag: the same laps and distance
    assert [lap["time_s"] for lap in got["laps"]] == pytest.approx([lap["time_s"] for lap in ref["laps"]], abs=0.02)
    assert got["distance_m"] == pytest.approx(ref["distance_m"], rel=1e-3)
    assert got["fz_max_n"] == pytest.approx(ref["fz_max_n"], rel=0.01)


def test_absurd_stamps_and_a_clock_jump_never_crash_the_report(tmp_path: Path) -> None:
    import json

    from suspension_analysis.io import ImuArrays
    from suspension_analysis.report.cli import main
    from suspension_analysis.report.demo import demo_session

    s = demo_session(40.0)
    imu = s.imu
    stamps = imu.stamp_ns.copy()
    stamps[500] += 50 * 365 * 86400 * 1_000_000_000  # 50 years off
    stamps[800] = 1  # a clock near zero
    # the IMU clock jumps back 2 s at 30 s and runs on: its first 2 s after the jump overlap and go
    jump = int(np.searchsorted(imu.stamp_ns, imu.stamp_ns[0] + 30_000_000_000))
    stamps[jump:] -= 2_000_000_000
    bad = ImuArrays(stamps, imu.angular_velocity, imu.linear_acceleration, log_time_ns=imu.stamp_ns.copy())
    bag = write_input_bag(tmp_path / "bag", SessionArrays(bad, s.fix, s.vel, s.travel))
    assert main([str(bag), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    rep = json.loads((tmp_path / "out" / "summary.json").read_text())["input_repairs"]["/imu/data"]
    assert rep["absurd_stamp"] == 2
    assert rep["clock_jump"] == pytest.approx(200, abs=1)  # 2 s at 100 Hz
    assert rep["kept"] == len(imu) - 2 - rep["clock_jump"]
