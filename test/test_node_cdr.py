"""The raw (CDR) readers and writers of the live path against rclpy's own serialisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from test.helpers.ros import requires_ros

pytestmark = requires_ros


def test_readers_match_rclpy() -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    from suspension_analysis.nodes import cdr

    imu = Imu()
    imu.header.stamp.sec, imu.header.stamp.nanosec, imu.header.frame_id = 12, 345, "imu_link_x"
    imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = 0.1, -0.2, 0.3
    imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = 1.5, -2.5, 9.8
    assert cdr.imu(serialize_message(imu)) == (12_000_000_345, (0.1, -0.2, 0.3), (1.5, -2.5, 9.8))
    od = Odometry()
    od.header.stamp.sec, od.header.frame_id, od.child_frame_id = 7, "map", "base"
    o = od.pose.pose.orientation
    o.x, o.y, o.z, o.w = 0.1, 0.2, 0.3, 0.9
    od.twist.twist.linear.x, od.twist.twist.angular.z = 33.0, -0.4
    ns, q, tw = cdr.odometry(serialize_message(od))
    assert ns == 7_000_000_000 and q == (0.1, 0.2, 0.3, 0.9) and tw == (33.0, 0.0, 0.0, 0.0, 0.0, -0.4)
    read = cdr.JointStateReader(("front_left", "front_right", "rear_left", "rear_right"))
    js = JointState(name=["rear_right", "x", "front_left"], position=[0.03, 9.0, 0.01])
    js.header.stamp.sec = 3
    for _ in range(2):  # the second time through the cached name map
        ns, x = read(serialize_message(js))
        assert ns == 3_000_000_000 and x[0] == 0.01 and x[3] == 0.03
        assert math.isnan(x[1]) and math.isnan(x[2])
    js.position = [0.03]  # fewer positions than names
    x = read(serialize_message(js))[1]
    assert math.isnan(x[0]) and x[3] == 0.03
    # names that change after the map is cached: same count in another order, then fewer, then more
    for names, want in (
        (["front_left", "x", "rear_right"], [0.03, math.nan, math.nan, 0.01]),
        (["rear_left", "front_right"], [math.nan, 9.0, 0.03, math.nan]),
        (["rear_left", "front_right", "front_left", "rear_right"], [0.01, 9.0, 0.03, 0.02]),
    ):
        js.name = names
        js.position = [0.03, 9.0, 0.01, 0.02][: len(names)]
        for _ in range(2):
            got = read(serialize_message(js))[1]
            assert [g if g == g else "nan" for g in got] == [w if w == w else "nan" for w in want], names
    with pytest.raises(cdr.CdrError):
        cdr.imu(serialize_message(imu)[:100])
    with pytest.raises(cdr.CdrError):
        cdr.odometry(b"\x00\x01\x00\x00" + b"\x00" * 20)


def test_templates_deserialise_to_what_was_written() -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from suspension_analysis_msgs.msg import TyreSlip

    from suspension_analysis.nodes import cdr

    sample = Odometry()
    sample.header.frame_id, sample.child_frame_id = "map", "base_link"
    t = cdr.Template(sample, skip_strings=1)
    t.stamp(5_000_000_007)
    t.body[0:7] = [1, 2, 3, 0, 0, 0.6, 0.8]
    t.body[7:43] = np.arange(36)
    t.body[43:49] = [4, 5, 6, 7, 8, 9]
    t.body[49:85] = -np.arange(36)
    m = deserialize_message(t.bytes(), Odometry)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (5, 7)
    assert (m.header.frame_id, m.child_frame_id) == ("map", "base_link")
    assert m.pose.pose.position.z == 3 and m.pose.pose.orientation.w == 0.8
    assert list(m.pose.covariance) == list(range(36)) and m.twist.covariance[35] == -35
    assert m.twist.twist.linear.x == 4 and m.twist.twist.angular.z == 9
    s = TyreSlip()
    s.header.frame_id = "base_link"
    t = cdr.Template(s)
    t.body[0:16] = np.arange(16)
    t.buf[t.base + 128 : t.base + 132] = bytes([1, 0, 0, 1])
    t.body[17:21] = [0.1, 0.2, 0.3, 0.4]
    m = deserialize_message(t.bytes(), TyreSlip)
    assert list(m.slip_angle_rad) == [0, 1, 2, 3] and list(m.slip_ratio_std) == [12, 13, 14, 15]
    assert list(m.saturated) == [True, False, False, True] and list(m.grip_utilisation) == [0.1, 0.2, 0.3, 0.4]
