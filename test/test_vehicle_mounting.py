"""Sensor installation in the vehicle file: the IMU's mounting rotation and the potentiometer map.

The simulator's session is written as a logger with a rotated IMU and its own potentiometer names, mm
and signs would log it; with the matching vehicle file the analysis reproduces the plain run, without
it the same bag gives wrong numbers (so the keys do something).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.errors import VehicleFileError
from suspension_analysis.chassis.vehicle import default_vehicle_path, imu_to_body, load_vehicle
from suspension_analysis.fusion.geodesy import Datum
from suspension_analysis.io import SessionArrays, read_session, write_input_bag
from suspension_analysis.report.analysis import SessionAnalysis, analyse_session
from suspension_analysis.report.models import load_models
from suspension_analysis.sim.sensors import ImuParams
from suspension_analysis.sim.session import DEFAULT_DATUM, SessionConfig, SimResult, simulate_session
from test.helpers.intake import errors

RPY = (0.05, -0.03, np.pi / 2)
"""The logger's IMU: x to the left of the car, tilted a little (rad)."""
NAMES = {"front_left": "damper_fl", "front_right": "damper_fr", "rear_left": "damper_rl", "rear_right": "damper_rr"}


@pytest.fixture(scope="module")
def sim() -> SimResult:
    return simulate_session(load_vehicle(None), SessionConfig(laps=1, seed=5, imu=ImuParams(rate_hz=100.0)))


def vehicle_file(tmp: Path, **changes: dict[str, Any]) -> Path:
    """The bundled vehicle file with ``changes`` merged into its sections (tyre paths made absolute)."""
    data = yaml.safe_load(default_vehicle_path().read_text(encoding="utf-8"))
    if "imu_mounting_quaternion_xyzw" in changes.get("geometry", {}):
        del data["geometry"]["imu_mounting_rpy_rad"]  # the bundled file gives the angles
    for section, values in changes.items():
        data[section] = {**data[section], **values}
    for axle in ("front", "rear"):
        data["tyres"]["tir_file"][axle] = str(default_vehicle_path().parent / data["tyres"]["tir_file"][axle])
    tmp.mkdir(parents=True, exist_ok=True)
    path = tmp / "vehicle.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def run(bag: Path, vehicle: Path | None) -> SessionAnalysis:
    models = load_models(vehicle, None)
    session = read_session(bag, potentiometers=models[0].sensors.potentiometers)
    return analyse_session(session, bag, *models, datum=Datum(*DEFAULT_DATUM))


def test_mounting_keys_parse(tmp_path: Path) -> None:
    rpy = load_vehicle(vehicle_file(tmp_path / "a", geometry={"imu_mounting_rpy_rad": list(RPY)}))
    r = rpy.geometry.imu_rotation
    # yaw pi/2 (after the small roll and pitch): the IMU's x axis points left (body +y), its y backwards.
    np.testing.assert_allclose(r @ [1, 0, 0], [0.0, np.cos(0.03), np.sin(0.03)], atol=1e-12)
    np.testing.assert_allclose(r, Rotation.from_euler("ZYX", RPY[::-1]).as_matrix(), atol=1e-12)
    q = Rotation.from_matrix(r).as_quat().tolist()
    quat = load_vehicle(vehicle_file(tmp_path / "b", geometry={"imu_mounting_quaternion_xyzw": q}))
    np.testing.assert_allclose(quat.geometry.imu_rotation, r, atol=1e-12)
    w, f = np.array([[0.1, 0.2, 0.3]]), np.array([[1.0, -2.0, 9.81]])
    wb, fb = imu_to_body(r, w, f)
    np.testing.assert_allclose(wb[0], r @ w[0])
    np.testing.assert_allclose(fb[0], r @ f[0])
    w1, f1 = imu_to_body(r, w[0], f[0])  # the live nodes' per-message call: the same numbers
    np.testing.assert_array_equal(w1, wb[0])
    np.testing.assert_array_equal(f1, fb[0])
    with pytest.raises(VehicleFileError, match="not both"):
        load_vehicle(vehicle_file(tmp_path / "c", geometry={"imu_mounting_rpy_rad": [0, 0, 0],
                                                              "imu_mounting_quaternion_xyzw": [0, 0, 0, 1]}))
    with pytest.raises(VehicleFileError, match="radians"):
        load_vehicle(vehicle_file(tmp_path / "d", geometry={"imu_mounting_rpy_rad": [0, 0, 90]}))
    pots = {"joint_names": NAMES, "scale_m_per_unit": {"front": 0.001, "rear": 0.001}, "sign": {"front": 1, "rear": -1}}
    v = load_vehicle(vehicle_file(tmp_path / "e", sensors={"potentiometers": pots}))
    pm = v.sensors.potentiometers
    assert pm.joint_names == tuple(NAMES.values()) and not pm.identity
    np.testing.assert_allclose(pm.to_travel_m([[10.0, 20.0, 30.0, 40.0]]), [[0.010, 0.020, -0.030, -0.040]])
    with pytest.raises(VehicleFileError, match="sign"):
        load_vehicle(vehicle_file(tmp_path / "f", sensors={"potentiometers": {"sign": {"front": 2, "rear": 1}}}))
    with pytest.raises(VehicleFileError, match="share a name"):
        shared = {"potentiometers": {"joint_names": {"front_left": "rear_left"}}}
        load_vehicle(vehicle_file(tmp_path / "g", sensors=shared))


def logged(sim: SimResult) -> SessionArrays:
    """The session as the logger of this module records it: IMU in its own axes, travel in mm under
    its own names with the rear potentiometers wired the other way round."""
    r = Rotation.from_euler("xyz", RPY).as_matrix()
    imu = sim.session.imu
    # v_imu = R^T v_body, row-wise v @ R
    imu_log = replace(imu, angular_velocity=imu.angular_velocity @ r,
                      linear_acceleration=imu.linear_acceleration @ r)
    assert sim.session.travel is not None
    mm = sim.session.travel.position_m * 1000.0 * np.array([1.0, 1.0, -1.0, -1.0])
    return replace(sim.session, imu=imu_log, travel=replace(sim.session.travel, position_m=mm))


def test_mounted_imu_and_logger_potentiometers(sim: SimResult, tmp_path: Path) -> None:
    clean = run(write_input_bag(tmp_path / "clean", sim.session), None)
    # The logger's names: rewrite the JointState names as the car's logger gives them.
    from suspension_analysis.io.contract import input_streams
    from suspension_analysis.io.writer import write_bag

    streams = input_streams(logged(sim))
    streams[-1] = replace(streams[-1], values={**(streams[-1].values or {}), "name": list(NAMES.values())})
    bag = write_bag(tmp_path / "named", streams)
    pots = {"joint_names": NAMES, "scale_m_per_unit": {"front": 0.001, "rear": 0.001}, "sign": {"front": 1, "rear": -1}}
    vfile = vehicle_file(tmp_path / "v", geometry={"imu_mounting_rpy_rad": list(RPY)}, sensors={"potentiometers": pots})
    mounted = run(bag, vfile)
    e_clean, e_mounted = errors(clean, sim), errors(mounted, sim)
    assert e_mounted["position_rmse_m"] == pytest.approx(e_clean["position_rmse_m"], rel=0.01)
    for c in ("fl", "fr", "rl", "rr"):
        np.testing.assert_allclose(mounted.columns[f"fz_pot_{c}_n"], clean.columns[f"fz_pot_{c}_n"],
                                   rtol=1e-6, atol=1e-3)
        assert e_mounted[f"fz_{c}_rmse_n"] == pytest.approx(e_clean[f"fz_{c}_rmse_n"], rel=0.01)
    np.testing.assert_allclose(mounted.columns["yaw_rad"], clean.columns["yaw_rad"], atol=2e-3)
    np.testing.assert_allclose(e_mounted["laps"], e_clean["laps"], atol=0.02)
    # The same bag without the mounting key: the IMU's axes taken as the body's give nonsense loads.
    plain = vehicle_file(tmp_path / "p", sensors={"potentiometers": pots})
    wrong = errors(run(bag, plain), sim)
    assert wrong["fz_fl_rmse_n"] > 3 * e_clean["fz_fl_rmse_n"]
    # Without the potentiometer map the car's names are not found: one line naming what it has.
    from suspension_analysis.io.errors import TopicTypeError

    with pytest.raises(TopicTypeError, match="damper_fl.*sensors.potentiometers.joint_names"):
        read_session(bag)


@pytest.mark.parametrize("yaw_deg", [0.0, 1.5, -1.0])
def test_residual_imu_yaw_from_the_straights(sim: SimResult, tmp_path: Path, yaw_deg: float) -> None:
    """An IMU turned by a yaw the vehicle file does not know: estimated from the straights, reported."""
    from suspension_analysis.report.outputs import summary_dict

    r = Rotation.from_euler("z", np.radians(yaw_deg)).as_matrix()
    imu = sim.session.imu
    turned = replace(sim.session, imu=replace(imu, angular_velocity=imu.angular_velocity @ r,
                                              linear_acceleration=imu.linear_acceleration @ r))
    a = run(write_input_bag(tmp_path / "bag", turned), None)
    est = summary_dict(a)["session"]["imu_yaw_misalignment"]
    assert est is not None and est["straight_s"] > 5.0
    assert est["yaw_deg"] == pytest.approx(yaw_deg, abs=0.15), est
    assert 0.0 < est["std_deg"] < 0.15
