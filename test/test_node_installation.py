"""The vehicle file's sensor installation live: load_estimator in this process (no spinning), fed a
logger's messages (IMU in its own axes, potentiometers under the car's names, in mm, rear wired the
other way) with the matching vehicle file, publishes the loads the plain node publishes from the
contract's messages. The vehicle resolution is the nodes' (``nodes.common.declare_vehicle``)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from test.helpers.ros import requires_ros

pytestmark = [requires_ros]

G = 9.80665
T0 = 1_700_000_000_000_000_000
RPY = (np.pi, 0.02, 0.3)
NAMES = ("FL_pot", "FR_pot", "RL_pot", "RR_pot")
SIGN = np.array([1.0, 1.0, -1.0, -1.0])


def vehicle_file(tmp: Path) -> Path:
    from suspension_analysis.chassis.vehicle import default_vehicle_path

    data = yaml.safe_load(default_vehicle_path().read_text(encoding="utf-8"))
    data["geometry"]["imu_mounting_rpy_rad"] = list(RPY)
    corners = ("front_left", "front_right", "rear_left", "rear_right")
    data["sensors"]["potentiometers"] = {"joint_names": dict(zip(corners, NAMES, strict=True)),
                                         "scale_m_per_unit": {"front": 0.001, "rear": 0.001},
                                         "sign": {"front": 1, "rear": -1}}
    for axle in ("front", "rear"):
        data["tyres"]["tir_file"][axle] = str(default_vehicle_path().parent / data["tyres"]["tir_file"][axle])
    path = tmp / "vehicle.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _plain_and_mounted(node_class: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[Any, Any]]:
    """Two instances of a node: one on the bundled vehicle, one with the mounted-logger vehicle file."""
    import rclpy

    import suspension_analysis.chassis.vehicle as vehicle_module

    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    plain = node_class()
    resolve = vehicle_module.resolve_vehicle
    path = vehicle_file(tmp_path)
    # As `-p vehicle_file:=PATH` would: the node's own resolution with that file.
    monkeypatch.setattr(vehicle_module, "resolve_vehicle", lambda _file, **kw: resolve(str(path), **kw))
    mounted = node_class()
    try:
        yield plain, mounted
    finally:
        plain.destroy_node()
        mounted.destroy_node()
        if owner:
            rclpy.try_shutdown()


@pytest.fixture
def nodes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[Any, Any]]:
    from suspension_analysis.nodes.load_estimator import LoadEstimator

    yield from _plain_and_mounted(LoadEstimator, tmp_path, monkeypatch)


def test_logger_installation_gives_the_plain_loads(nodes: tuple[Any, Any]) -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    from suspension_analysis import CORNERS
    from suspension_analysis.nodes.common import ns_to_stamp

    plain, mounted = nodes
    assert mounted.vehicle_setup.potentiometers.joint_names == NAMES
    published: dict[str, list[bytes]] = {"plain": [], "mounted": []}
    for key, node in (("plain", plain), ("mounted", mounted)):
        node.pub_loads.publish = published[key].append
        node.pub_state.publish = lambda _m: None
        node.batch_worker.shutdown()
    r = Rotation.from_euler("xyz", RPY).as_matrix()
    rng = np.random.default_rng(7)
    n = 300
    still = np.arange(n) < 150
    w = np.where(still[:, None], 0.0, rng.normal(0.0, 0.3, (n, 3)))
    f = np.where(still[:, None], [0.0, 0.0, G], rng.normal([0.0, 5.0, G], [3.0, 3.0, 1.0], (n, 3)))
    q = Rotation.from_euler("ZYX", rng.normal(0.0, [1.0, 0.05, 0.05], (n, 3))).as_quat()
    x = 0.03 + np.where(still[:, None], 0.0, rng.normal(0.0, 0.005, (n, 4)))
    for i in range(n):  # one message set per sample, to both nodes
        stamp = ns_to_stamp(T0 + i * 1_000_000)
        od = Odometry()
        od.header.stamp = stamp
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = q[i].tolist()
        od.twist.twist.linear.x = 0.0 if still[i] else 30.0
        for key, node in (("plain", plain), ("mounted", mounted)):
            imu, js = Imu(), JointState()
            imu.header.stamp = js.header.stamp = stamp
            wi, fi = (w[i], f[i]) if key == "plain" else (r.T @ w[i], r.T @ f[i])  # v_imu = R^T v_body
            imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = wi.tolist()
            imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = fi.tolist()
            if key == "plain":
                js.name, js.position = list(CORNERS), x[i].tolist()
            else:
                js.name, js.position = list(NAMES[::-1]), (x[i] * 1000.0 * SIGN)[::-1].tolist()
            node.on_imu_raw(serialize_message(imu))
            node.on_travel_raw(serialize_message(js))
            node.on_odom_raw(serialize_message(od))
    from rclpy.serialization import deserialize_message
    from suspension_analysis_msgs.msg import CornerLoads

    assert len(published["plain"]) == len(published["mounted"]) == n
    pot_seen = 0
    for a, b in zip(published["plain"], published["mounted"], strict=True):
        la, lb = deserialize_message(a, CornerLoads), deserialize_message(b, CornerLoads)
        for name in ("fz_n", "fx_n", "fy_n", "fz_model_n", "fz_potentiometer_n"):
            np.testing.assert_allclose(getattr(lb, name), getattr(la, name), rtol=1e-9, atol=1e-6, err_msg=name)
        pot_seen += int(np.all(np.isfinite(la.fz_potentiometer_n)))
    assert pot_seen > 100  # the potentiometer path ran on both


@pytest.fixture
def fusion_nodes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[Any, Any]]:
    from suspension_analysis.nodes.imu_gps_fusion import ImuGpsFusion

    yield from _plain_and_mounted(ImuGpsFusion, tmp_path, monkeypatch)


def test_fusion_node_turns_the_imu_by_its_mounting(fusion_nodes: tuple[Any, Any]) -> None:
    """imu_gps_fusion on 30 s of the simulator's drive: the IMU in its own axes with the mounting in the
    vehicle file gives the plain node's odometry."""
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu, NavSatFix

    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.nodes.common import ns_to_stamp
    from suspension_analysis.sim.sensors import ImuParams
    from suspension_analysis.sim.session import SessionConfig, simulate_session

    s = simulate_session(load_vehicle(None), SessionConfig(laps=1, seed=4, imu=ImuParams(rate_hz=100.0))).session
    plain, mounted = fusion_nodes
    out: dict[str, list[bytes]] = {"plain": [], "mounted": []}
    for key, node in (("plain", plain), ("mounted", mounted)):
        node.pub_odom.publish = out[key].append
    r = Rotation.from_euler("xyz", RPY).as_matrix()
    t_end = int(s.imu.stamp_ns[0]) + 30_000_000_000
    assert s.vel is not None
    events = sorted([(int(ns), 0, i) for i, ns in enumerate(s.imu.stamp_ns) if ns < t_end]
                    + [(int(ns), 1, i) for i, ns in enumerate(s.fix.stamp_ns) if ns < t_end]
                    + [(int(ns), 2, i) for i, ns in enumerate(s.vel.stamp_ns) if ns < t_end])
    for ns, kind, i in events:  # the messages in stamp order, to both nodes
        if kind == 2:
            vel = TwistWithCovarianceStamped()
            vel.header.stamp = ns_to_stamp(ns)
            v = vel.twist.twist.linear
            v.x, v.y, v.z = s.vel.linear[i].tolist()
            plain.on_vel(vel)
            mounted.on_vel(vel)
            continue
        if kind == 1:
            fix = NavSatFix()
            fix.header.stamp = ns_to_stamp(ns)
            fix.latitude, fix.longitude = float(s.fix.latitude_deg[i]), float(s.fix.longitude_deg[i])
            fix.altitude = float(s.fix.altitude_m[i])
            fix.status.status = 0  # STATUS_FIX (the message's default is "unknown")
            plain.on_fix(fix)
            mounted.on_fix(fix)
            continue
        for key, node in (("plain", plain), ("mounted", mounted)):
            w, f = s.imu.angular_velocity[i], s.imu.linear_acceleration[i]
            if key == "mounted":
                w, f = r.T @ w, r.T @ f
            imu = Imu()
            imu.header.stamp = ns_to_stamp(ns)
            imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = w.tolist()
            imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = f.tolist()
            node.on_imu_raw(serialize_message(imu))
    assert len(out["plain"]) == len(out["mounted"]) > 2500
    pa = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in
                   (deserialize_message(b, Odometry) for b in out["plain"])])
    pb = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in
                   (deserialize_message(b, Odometry) for b in out["mounted"])])
    assert np.ptp(pa[:, 0]) > 100.0  # the car drove
    np.testing.assert_allclose(pb, pa, atol=1e-6)
