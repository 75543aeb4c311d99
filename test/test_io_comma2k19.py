"""A real road car's log through ``bag_to_report``: the comma2k19 segment (60 s of highway, IMU about
104 Hz, u-blox about 10 Hz with irregular steps) converted into a bag with its raw stamps
(``test.helpers.comma``; the IMU in its own forward-right-down axes, the vehicle file's mounting turns
it), checked against the dataset's own INS/GNSS/vision pose of the camera. The bench's fusion-only
figures on this segment (README accuracy table: 1.48 m position, 0.09 m/s speed, 0.92 deg heading, nearly
all a constant offset against the camera) bound what the whole tool must reach here.

Then the logger's faults on the same drive: a 0.5 s and a 3 s IMU gap, and the inputs renamed in a
sqlite3 bag (mapped back with ``--topic``), each compared with the clean run.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from suspension_analysis.chassis.vehicle import default_vehicle_path
from suspension_analysis.fusion.geodesy import Datum
from suspension_analysis.io import SessionArrays, read_session, write_input_bag
from suspension_analysis.io.contract import input_streams
from suspension_analysis.io.intake import take_rows
from suspension_analysis.io.writer import write_bag
from suspension_analysis.report.cli import main
from test.helpers.comma import IMU_MOUNTING_RPY_RAD, comma_reference, comma_session
from test.helpers.paths import shared_path

F64 = np.ndarray


@pytest.fixture(scope="module")
def base() -> Path:
    return shared_path("comma2k19_seg40")


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bundled vehicle with the comma device's IMU mounting (forward-right-down: roll pi)."""
    data = yaml.safe_load(default_vehicle_path().read_text(encoding="utf-8"))
    data["geometry"]["imu_mounting_rpy_rad"] = list(IMU_MOUNTING_RPY_RAD)
    for axle in ("front", "rear"):
        data["tyres"]["tir_file"][axle] = str(default_vehicle_path().parent / data["tyres"]["tir_file"][axle])
    path = tmp_path_factory.mktemp("vehicle") / "comma_vehicle.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def report(bag: Path, out: Path, vehicle: Path, *extra: str) -> tuple[dict[str, Any], dict[str, F64]]:
    """``bag_to_report`` on ``bag``: its summary.json and results.csv columns."""
    assert main([str(bag), "--out", str(out), "--vehicle", str(vehicle), "--no-progress", *extra]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    table = np.genfromtxt(out / "results.csv", delimiter=",", names=True)
    return summary, {name: np.asarray(table[name], np.float64) for name in table.dtype.names or ()}


def against_reference(base: Path, session: SessionArrays, summary: dict[str, Any],
                      cols: dict[str, F64]) -> dict[str, float]:
    """Horizontal position RMSE (m; and with the mean offset removed), speed RMSE (m/s), heading RMSE and
    mean (deg) of the results against the dataset's pose, inside the pose's time span."""
    d = summary["datum"]
    tf, p, v, heading = comma_reference(base, Datum(d["lat_deg"], d["lon_deg"], d["alt_m"]))
    t = cols["t_s"] + session.imu.stamp_ns[0] * 1e-9  # back to the dataset's boot clock
    m = (t >= tf[0]) & (t <= tf[-1])
    dx = cols["x_m"][m] - np.interp(t[m], tf, p[:, 0])
    dy = cols["y_m"][m] - np.interp(t[m], tf, p[:, 1])
    ds = cols["speed_mps"][m] - np.interp(t[m], tf, np.linalg.norm(v, axis=1))
    dh = np.angle(np.exp(1j * (cols["yaw_rad"][m] - np.interp(t[m], tf, np.unwrap(heading)))))
    return {
        "position_rmse_m": float(np.sqrt(np.mean(dx**2 + dy**2))),
        "position_rmse_no_offset_m": float(np.sqrt(np.mean((dx - dx.mean()) ** 2 + (dy - dy.mean()) ** 2))),
        "speed_rmse_mps": float(np.sqrt(np.mean(ds**2))),
        "heading_rmse_deg": float(np.degrees(np.sqrt(np.mean(dh**2)))),
        "heading_mean_deg": float(np.degrees(np.mean(dh))),
        "path_m": float(np.sum(np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1])))),
        "speed_max_mps": float(np.linalg.norm(v, axis=1).max()),
    }


@pytest.fixture(scope="module")
def clean(base: Path, vehicle: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("comma")
    session = comma_session(base)
    bag = write_input_bag(tmp / "bag", session)
    summary, cols = report(bag, tmp / "out", vehicle)
    return {"session": session, "bag": bag, "summary": summary, "cols": cols,
            "ref": against_reference(base, session, summary, cols)}


def test_raw_stamps_reach_the_tool(base: Path, clean: dict[str, Any]) -> None:
    back = read_session(clean["bag"], intake=False)
    t = np.load(base / "processed_log" / "IMU" / "gyro" / "t")
    np.testing.assert_array_equal(back.imu.stamp_ns, np.round(t * 1e9).astype(np.int64))  # no resampling
    tg = np.load(base / "processed_log" / "GNSS" / "live_gnss_ublox" / "t")
    np.testing.assert_array_equal(back.fix.stamp_ns, np.round(tg * 1e9).astype(np.int64))
    steps = np.diff(tg)
    assert steps.min() < 0.08 and steps.max() > 0.19  # the receiver's own irregular steps
    imu = clean["summary"]["input_repairs"]["/imu/data"]
    assert imu["received"] == imu["kept"] == t.size and imu["gaps"] == 0
    assert 1.0 / imu["median_period_s"] == pytest.approx(104.36, abs=0.05)


def test_bag_to_report_against_the_dataset_pose(clean: dict[str, Any]) -> None:
    ref, summary = clean["ref"], clean["summary"]
    # The bench's fusion alone: 1.48 m, 0.32 m without the offset, 0.093 m/s, 0.92 deg (0.9 deg of it
    # the camera's mount yaw against the car).
    assert ref["position_rmse_m"] < 1.6, ref
    assert ref["position_rmse_no_offset_m"] < 0.45, ref
    assert ref["speed_rmse_mps"] < 0.13, ref
    assert ref["heading_rmse_deg"] < 1.1 and abs(ref["heading_mean_deg"]) < 1.1, ref
    assert summary["distance_m"] == pytest.approx(ref["path_m"], rel=0.005)
    assert summary["duration_s"] == pytest.approx(60.0, abs=0.1)
    assert summary["laps"] == []  # a highway, no lap
    assert summary["speed_max_mps"] == pytest.approx(ref["speed_max_mps"], abs=0.3)


def without_imu(session: SessionArrays, start_s: float, length_s: float) -> SessionArrays:
    t = (session.imu.stamp_ns - session.imu.stamp_ns[0]) * 1e-9
    keep = np.flatnonzero(~((t > start_s) & (t < start_s + length_s))).astype(np.int64)
    return replace(session, imu=take_rows(session.imu, keep))


@pytest.mark.parametrize("length_s", [0.5, 3.0])
def test_imu_gap_on_the_road(base: Path, vehicle: Path, clean: dict[str, Any], tmp_path: Path,
                             length_s: float) -> None:
    session = without_imu(clean["session"], 30.0, length_s)
    summary, cols = report(write_input_bag(tmp_path / "bag", session), tmp_path / "out", vehicle)
    imu = summary["input_repairs"]["/imu/data"]
    assert imu["gaps"] == 1 and imu["splits"] == int(length_s > 1.0)
    assert imu["longest_gap_s"] == pytest.approx(length_s, abs=0.02)
    t = cols["t_s"]
    assert not np.any((t > 30.01) & (t < 30.0 + length_s - 0.01))  # no rows invented in the gap
    ref = against_reference(base, session, summary, cols)
    assert ref["position_rmse_m"] <= 1.10 * clean["ref"]["position_rmse_m"], (clean["ref"], ref)
    assert ref["speed_rmse_mps"] <= 1.10 * clean["ref"]["speed_rmse_mps"], (clean["ref"], ref)
    assert summary["laps"] == []


def test_renamed_topics_in_sqlite3(vehicle: Path, clean: dict[str, Any], tmp_path: Path) -> None:
    names = {"/imu/data": "/vectornav/imu", "/gps/fix": "/ublox/fix", "/gps/vel": "/ublox/fix_velocity"}
    streams = [replace(s, topic=names[s.topic]) for s in input_streams(clean["session"])]
    bag = write_bag(tmp_path / "renamed", streams, storage="sqlite3")
    assert next(bag.glob("*.db3"))
    summary, cols = report(bag, tmp_path / "out", vehicle, "--topic", "imu=/vectornav/imu",
                           "--topic", "fix=/ublox/fix", "--topic", "vel=/ublox/fix_velocity")
    assert set(summary["input_repairs"]) == set(names.values())
    for k in ("t_s", "x_m", "y_m", "speed_mps", "yaw_rad", "fz_fl_n"):
        np.testing.assert_array_equal(cols[k], clean["cols"][k], err_msg=k)
