"""load_estimator without potentiometers on a banked road: /chassis/state's roll and pitch are the
chassis model's kinematic ones, relative to the road, not the odometry's world attitude (which holds
the bank). In this process, no spinning (as test_node_load_estimator_inline)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from scipy.signal import butter, sosfilt

from test.helpers.drives import BANK, FS, SPRING_ROLL, banked_circle
from test.helpers.ros import node_in_process, requires_ros

pytestmark = [requires_ros]

T0 = 1_700_000_000_000_000_000


@pytest.fixture
def node() -> Iterator[Any]:
    from suspension_analysis.nodes.load_estimator import LoadEstimator

    yield from node_in_process(LoadEstimator)


def test_published_roll_without_potentiometers_is_relative_to_the_road(node: Any) -> None:
    """Tolerance against the road-relative roll high-passed by the model's 0.5 Hz causal Butterworth:
    2e-4 rad, the plane's slope being ``sin(BANK + phi)`` (derivation in test_chassis_wheel's
    ``test_live_roll_without_potentiometers_is_the_road_relative_one``); the world roll is 0.08 rad off."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu
    from suspension_analysis_msgs.msg import ChassisState

    from suspension_analysis.nodes.common import ns_to_stamp

    assert float(node.get_parameter("imu_rate_hz").value) == FS
    states: list[bytes] = []
    node.pub_loads.publish = lambda _b: None
    node.pub_state.publish = states.append
    node.batch_worker.shutdown()  # only the callbacks publish here
    n = int(6 * FS)
    s = banked_circle(n, SPRING_ROLL, wobble_rad=0.02, wobble_hz=2.0)
    v_body = np.einsum("nji,nj->ni", s["rot"], s["v"])  # the odometry twist is in body axes
    for i in range(n):
        imu, od = Imu(), Odometry()
        imu.header.stamp = od.header.stamp = ns_to_stamp(T0 + int(round(s["t"][i] * 1e9)))
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = s["w"][i].tolist()
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = s["f"][i].tolist()
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = s["quat"][i].tolist()
        od.twist.twist.linear.x, od.twist.twist.linear.y, od.twist.twist.linear.z = v_body[i].tolist()
        node.on_imu_raw(serialize_message(imu))
        node.on_odom_raw(serialize_message(od))
    assert len(states) == n and node.counts["no_travel"] == n
    roll = np.array([deserialize_message(b, ChassisState).roll_rad for b in states])
    sos = butter(2, node.model.options.kinematic_highpass_hz, "highpass", fs=FS, output="sos")
    road = sosfilt(sos, s["roll_road"] - s["roll_road"][0])
    np.testing.assert_allclose(roll, road, rtol=0, atol=2e-4)
    world = BANK + s["roll_road"]
    assert np.all(np.abs(roll - world) > 0.9 * BANK)
