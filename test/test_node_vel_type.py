"""imu_gps_fusion's ``vel_type``: GPS velocity as geometry_msgs/TwistStamped (a ROS subscription has one
type), and a bad value stops the node with one line."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import pytest

from test.helpers.paths import ROOT
from test.helpers.ros import node_env, requires_ros, spin_until, start_node, stop_node

pytestmark = [requires_ros, pytest.mark.ros]
NODE = "suspension_analysis.nodes.imu_gps_fusion"


def test_twist_stamped_velocity_is_received_and_counted(ros_node: Any) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped

    from suspension_analysis.nodes.common import ns_to_stamp, sensor_qos

    diags: list[Any] = []
    ros_node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pub = ros_node.create_publisher(TwistStamped, "/gps/vel", sensor_qos())
    proc = start_node(NODE, params={"vel_type": "TwistStamped", "diagnostics_period_s": 0.2})
    try:
        assert spin_until(ros_node, lambda: pub.get_subscription_count() > 0 and len(diags) > 0, 30.0)
        t0 = 1_000_000_000_000_000_000
        for k in range(5):
            msg = TwistStamped()
            msg.header.stamp = ns_to_stamp(t0 + k * 100_000_000)
            msg.twist.linear.x = 10.0
            if k == 3:
                msg.twist.linear.y = float("nan")
            pub.publish(msg)

        def values() -> dict[str, str]:
            return {v.key: v.value for v in diags[-1].status[0].values} if diags else {}

        assert spin_until(ros_node, lambda: values().get("vel_received") == "5", 20.0), values()
        assert values()["vel_dropped_nonfinite"] == "1"
    finally:
        code, _, err = stop_node(proc)
    assert code == 0, err


def test_bad_vel_type_is_one_line() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", NODE, "--ros-args", "-p", "vel_type:=Twist"],
        cwd=ROOT, env=node_env(), capture_output=True, text=True, timeout=60, check=False,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "vel_type must be one of" in lines[0], proc.stderr
