"""load_estimator in this process (no spinning): each completed set is estimated and published in the
callback that completes it, and the published bytes carry what the vectorised chassis model gives."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from test.helpers.ros import node_in_process, requires_ros

pytestmark = [requires_ros]

G = 9.80665
T0 = 1_700_000_000_000_000_000


@pytest.fixture
def node() -> Iterator[Any]:
    from suspension_analysis.nodes.load_estimator import LoadEstimator

    yield from node_in_process(LoadEstimator)


def _messages(n: int) -> tuple[list[tuple[bytes, bytes, bytes]], dict[str, np.ndarray]]:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    from suspension_analysis import CORNERS
    from suspension_analysis.nodes.common import ns_to_stamp

    rng = np.random.default_rng(5)
    still = np.arange(n) < 150
    w = np.where(still[:, None], 0.0, rng.normal(0.0, 0.3, (n, 3)))
    f = np.where(still[:, None], [0.0, 0.0, G], rng.normal([0.0, 5.0, G], [3.0, 3.0, 1.0], (n, 3)))
    q = Rotation.from_euler("ZYX", rng.normal(0.0, [1.0, 0.05, 0.05], (n, 3))).as_quat()
    v = np.where(still[:, None], 0.0, [30.0, 0.5, 0.0])
    r = np.where(still[:, None], 0.0, rng.normal(0.0, 0.2, (n, 3)))  # the fusion's body rates
    x = 0.03 + np.where(still[:, None], 0.0, rng.normal(0.0, 0.005, (n, 4)))
    ns = T0 + np.arange(n) * 1_000_000
    out = []
    for i in range(n):
        imu, js, od = Imu(), JointState(), Odometry()
        imu.header.stamp = js.header.stamp = od.header.stamp = ns_to_stamp(int(ns[i]))
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = w[i].tolist()
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = f[i].tolist()
        js.name, js.position = list(CORNERS), x[i].tolist()
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = q[i].tolist()
        od.twist.twist.linear.x, od.twist.twist.linear.y, od.twist.twist.linear.z = v[i].tolist()
        od.twist.twist.angular.x, od.twist.twist.angular.y, od.twist.twist.angular.z = r[i].tolist()
        out.append((serialize_message(imu), serialize_message(js), serialize_message(od)))
    return out, {"t": (ns - T0) * 1e-9, "w": w, "f": f, "q": q, "v": v, "r": r, "x": x}


def test_each_set_is_published_in_its_callback_and_equals_the_vectorised_model(node: Any) -> None:
    from rclpy.serialization import deserialize_message
    from suspension_analysis_msgs.msg import ChassisState, CornerLoads

    from suspension_analysis.chassis.live import LiveChassisEstimator

    loads: list[bytes] = []
    states: list[bytes] = []
    node.pub_loads.publish = loads.append
    node.pub_state.publish = states.append
    node.batch_worker.shutdown()  # only the callbacks publish here
    n = 300
    msgs, d = _messages(n)
    for k, (imu, js, od) in enumerate(msgs):
        node.on_imu_raw(imu)
        node.on_travel_raw(js)
        assert len(loads) == k  # the set is not complete before its odometry
        node.on_odom_raw(od)
        assert len(loads) == len(states) == k + 1, "the completed set was not published at once"
    fs = float(node.get_parameter("imu_rate_hz").value)
    assert node.model.options.calibration_samples == int(node.get_parameter("calibration_samples").value)
    ref = LiveChassisEstimator(node.vehicle, node.model.options, fs)
    rot = Rotation.from_quat(d["q"])
    mat = rot.as_matrix()
    pot_seen = 0
    for i in range(n):
        want = ref.update(d["t"][i : i + 1], d["w"][i : i + 1], d["f"][i : i + 1], mat[i : i + 1],
                          d["v"][i : i + 1], d["x"][i : i + 1])
        cl = deserialize_message(loads[i], CornerLoads)
        cs = deserialize_message(states[i], ChassisState)
        assert cl.header.stamp.sec * 10**9 + cl.header.stamp.nanosec == T0 + i * 1_000_000
        assert cl.header.frame_id == cs.header.frame_id == node.frame_id
        for name in ("fz_n", "fx_n", "fy_n", "fz_std_n", "fx_std_n", "fy_std_n", "fz_model_n", "fz_potentiometer_n"):
            np.testing.assert_allclose(getattr(cl, name), getattr(want, name)[0], rtol=1e-9, atol=1e-9,
                                       err_msg=f"{name} at {i}")
        for name in ("yaw_moment_nm", "heave_m", "rake_m", "ax_mps2", "ay_mps2", "speed_mps"):
            np.testing.assert_allclose(getattr(cs, name), getattr(want, name)[0], rtol=1e-9, atol=1e-9,
                                       err_msg=f"{name} at {i}")
        np.testing.assert_allclose(cs.ride_height_m, want.ride_height_m[0], rtol=1e-9, atol=1e-9)
        assert cs.balance == int(want.balance[0])
        # road attitude as the estimator gives it: the potentiometer plane once calibrated, kinematic before
        roll, pitch = want.roll_road_rad[0], want.pitch_road_rad[0]
        assert np.isfinite(roll) and np.isfinite(pitch)
        np.testing.assert_allclose([cs.roll_rad, cs.pitch_rad], [roll, pitch], rtol=1e-9, atol=1e-9)
        # what slip_inversion needs rides along: the matched odometry's twist and the state's road roll
        np.testing.assert_array_equal(cl.velocity_mps, d["v"][i])
        np.testing.assert_array_equal(cl.angular_velocity_radps, d["r"][i])
        assert cl.roll_road_rad == cs.roll_rad
        pot_seen += int(np.all(np.isfinite(cl.fz_potentiometer_n)))
    assert pot_seen > 100  # calibrated during the standstill: the potentiometer path ran
    assert node.counts["published"] == n and node.counts["no_odometry"] == node.counts["no_travel"] == 0


def test_corner_loads_without_a_matched_odometry_carry_nan_motion(node: Any) -> None:
    """An IMU sample whose nearest odometry is beyond sync_tolerance_s: the model runs on the last
    odometry, but the corner loads say that none was matched (NaN velocity and rates; the road roll is
    the model's), so that slip_inversion leaves that sample's slip undefined as it does without odometry."""
    from rclpy.serialization import deserialize_message
    from suspension_analysis_msgs.msg import CornerLoads

    loads: list[bytes] = []
    node.pub_loads.publish = loads.append
    node.pub_state.publish = lambda raw: None
    node.batch_worker.shutdown()
    msgs, d = _messages(3)
    imu, js, od = msgs[0]
    node.on_imu_raw(imu)
    node.on_travel_raw(js)
    node.on_odom_raw(od)
    late = msgs[2][2]  # the odometry of 2 ms later: within the tolerance of sample 1 ...
    node.tol_ns = 500_000  # ... unless the tolerance is 0.5 ms
    node.on_imu_raw(msgs[1][0])
    node.on_travel_raw(msgs[1][1])
    node.on_odom_raw(late)
    assert len(loads) == 2 and node.counts["no_odometry"] == 1
    first, second = (deserialize_message(b, CornerLoads) for b in loads)
    np.testing.assert_array_equal(first.velocity_mps, d["v"][0])
    assert np.isnan(second.velocity_mps).all() and np.isnan(second.angular_velocity_radps).all()
    assert np.isfinite(second.roll_road_rad) and np.isfinite(second.fz_n).all()
