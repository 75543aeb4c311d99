"""``slip_inversion`` publishes both understeer angles on ``/tyres/slip``: the axle slip difference of its
slips and, from the steering angle it subscribes, delta - L r / V: the offline equations of
``chassis.balance`` on the same inputs, per-sample and batch paths alike (needs suspension_analysis_msgs
built from this msg_defs: ``scripts/setup.sh``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from test.helpers.ros import requires_ros

pytestmark = requires_ros

N = 120


def _messages(n: int) -> tuple[list[bytes], list[bytes]]:
    """Serialised odometry and corner loads of a 1 kHz left turn (lateral forces, yaw rate 0.4 rad/s); the
    corner loads carry the odometry's twist, as the load estimator publishes them."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from suspension_analysis_msgs.msg import CornerLoads

    rng = np.random.default_rng(9)
    odom, loads = [], []
    for i in range(n):
        ns = 2_000_000_000 + i * 1_000_000
        od = Odometry()
        od.header.stamp.sec, od.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        od.header.frame_id, od.child_frame_id = "map", "base_link"
        od.pose.pose.orientation.w = 1.0
        od.twist.twist.linear.x, od.twist.twist.linear.y = 40.0 + 0.01 * i, 0.3
        od.twist.twist.angular.z = 0.4 + 0.001 * i
        cl = CornerLoads()
        cl.header.stamp, cl.header.frame_id = od.header.stamp, "base_link"
        cl.fz_n = [5000.0, 6000.0, 5500.0, 6500.0]
        cl.fx_n = (rng.normal(0, 50, 4)).tolist()
        cl.fy_n = [3000.0, 3500.0, 3600.0, 4200.0]
        cl.fz_std_n, cl.fx_std_n, cl.fy_std_n = [300.0] * 4, [40.0] * 4, [60.0] * 4
        cl.fz_model_n, cl.fz_potentiometer_n = cl.fz_n, cl.fz_n
        lin, ang = od.twist.twist.linear, od.twist.twist.angular
        cl.velocity_mps, cl.angular_velocity_radps = [lin.x, lin.y, lin.z], [ang.x, ang.y, ang.z]
        odom.append(serialize_message(od))
        loads.append(serialize_message(cl))
    return odom, loads


@pytest.mark.parametrize("batch_min", [1000, 32])
def test_tyre_slip_carries_both_understeer_angles(batch_min: int) -> None:
    import rclpy
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64
    from suspension_analysis_msgs.msg import TyreSlip

    from suspension_analysis.chassis.balance import steer_understeer_angle, understeer_angle
    from suspension_analysis.nodes.slip_inversion import SlipInversion

    if not hasattr(TyreSlip(), "understeer_angle_rad"):
        pytest.fail("suspension_analysis_msgs is older than msg_defs/msg/TyreSlip.msg: run scripts/setup.sh")
    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    odom, loads = _messages(N)
    node = SlipInversion()
    node.batch_worker.stop_event.set()  # no worker thread: everything runs in the callbacks below
    node.batch_worker.join(timeout=2.0)
    node.batch_min = batch_min
    sent: list[Any] = []
    node.pub.publish = sent.append  # type: ignore[method-assign, assignment]
    delta = 0.05
    try:
        node.on_steer(Float64(data=delta))
        # Hold the inversion while the messages arrive, so that one round takes them all: the batch path
        # with batch_min 32, the per-sample tracker with batch_min above N.
        with node._round:
            for c in loads:
                node.on_loads_raw(c)
        node.process()
    finally:
        node.destroy_node()
        if owner:
            rclpy.try_shutdown()
    msgs = [deserialize_message(b, TyreSlip) for b in sent]
    assert len(msgs) == N
    slip = np.array([list(m.slip_angle_rad) for m in msgs])
    t = np.arange(N)
    r = 0.4 + 0.001 * t
    v = np.hypot(40.0 + 0.01 * t, 0.3)
    got_u = np.array([m.understeer_rad for m in msgs])
    got_s = np.array([m.understeer_angle_rad for m in msgs])
    np.testing.assert_allclose(got_u, understeer_angle(slip, r), rtol=0, atol=1e-12)
    wheelbase = node.vehicle.geometry.wheelbase_m
    np.testing.assert_allclose(got_s, steer_understeer_angle(np.full(N, delta), r, v, wheelbase), rtol=0, atol=1e-12)
    assert np.all(np.isfinite(got_s)) and not math.isclose(float(got_s[0]), 0.0)
