"""simulate_lap end to end: bag read back by the project's reader and by rosbags, truth files, bad args."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis.sim.cli import main
from suspension_analysis.sim.session import RESULT_COLUMNS


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("sim")
    rc = main(["--out", str(d), "--duration-s", "20", "--imu-rate", "100", "--gps-rate", "10",
               "--pot-rate", "50", "--seed", "4", "--outage", "12,3"])
    assert rc == 0
    return d


def test_bag_reads_back_with_project_reader(out: Path) -> None:
    from suspension_analysis.io import read_session
    s = read_session(out / "bag")
    dt_imu = np.diff(s.imu.stamp_ns) / 1e9
    np.testing.assert_allclose(dt_imu, 0.01, atol=1e-9)
    assert len(s.imu) == 2001
    assert s.travel is not None and s.vel is not None
    np.testing.assert_allclose(np.diff(s.travel.stamp_ns) / 1e9, 0.02, atol=1e-9)
    np.testing.assert_allclose(np.diff(s.fix.stamp_ns) / 1e9, 0.1, atol=1e-9)
    dark = s.fix.status < 0
    t_fix = (s.fix.stamp_ns - s.imu.stamp_ns[0]) / 1e9
    np.testing.assert_array_equal(dark, (t_fix >= 12) & (t_fix < 15))
    assert len(s.vel) == len(s.fix) - dark.sum()
    # parked for 5 s: the accelerometer reads about +g on z
    assert np.mean(s.imu.linear_acceleration[:400, 2]) == pytest.approx(9.80665, abs=0.1)
    # the fixes sit near the datum (41.95 N, 4.85 W) on the start line
    assert s.fix.latitude_deg[0] == pytest.approx(41.95, abs=1e-4)
    assert s.fix.longitude_deg[0] == pytest.approx(-4.85, abs=1e-4)


def test_bag_reads_back_with_plain_rosbags(out: Path) -> None:
    from rosbags.highlevel import AnyReader
    with AnyReader([out / "bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        conn = next(c for c in reader.connections if c.topic == "/suspension/travel")
        msg: Any = reader.deserialize(next(reader.messages(connections=[conn]))[2], conn.msgtype)
    assert types == {"/imu/data": "sensor_msgs/msg/Imu", "/gps/fix": "sensor_msgs/msg/NavSatFix",
                     "/gps/vel": "geometry_msgs/msg/TwistWithCovarianceStamped",
                     "/suspension/travel": "sensor_msgs/msg/JointState"}
    assert counts["/imu/data"] == 2001 and counts["/suspension/travel"] == 1001 and counts["/gps/fix"] == 201
    assert list(msg.name) == ["front_left", "front_right", "rear_left", "rear_right"]


def test_truth_files(out: Path) -> None:
    with open(out / "truth.csv") as fh:
        header = next(csv.reader(fh))
    assert tuple(header[:len(RESULT_COLUMNS)]) == RESULT_COLUMNS
    data = np.loadtxt(out / "truth.csv", delimiter=",", skiprows=1)
    assert data.shape == (2001, len(header))
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.01, atol=1e-9)
    laps = json.loads((out / "truth_laps.json").read_text())
    assert laps["laps"] == []  # 20 s is shorter than a lap
    meta = json.loads((out / "truth_meta.json").read_text())
    assert meta["datum"]["latitude_deg"] == 41.95


@pytest.mark.parametrize("args", [
    ["--out", "x", "--laps", "0"],
    ["--out", "x", "--outage", "5"],
    ["--out", "x", "--imu-rate", "fast"],
    ["--laps", "2"],
    ["--out", "/tmp/never_sim_out", "--vehicle", "/nonexistent/vehicle.yaml"],
])
def test_bad_arguments_one_line_no_traceback(args: list[str]) -> None:
    proc = subprocess.run([sys.executable, "-m", "suspension_analysis.sim.cli", *args], capture_output=True,
                          text=True, cwd=Path(__file__).resolve().parents[1])
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("simulate_lap: error:")
    assert "Traceback" not in proc.stderr
