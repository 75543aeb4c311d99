"""load_estimator and slip_inversion in real rclpy processes over loopback.

A test node publishes a standstill (potentiometer calibration) followed by a constant-radius steady
state on ``/imu/data``, ``/suspension/travel`` and ``/fusion/odometry``, plus a few bad messages; the
nodes must publish every corner-load, chassis-state and slip message with the closed-form loads, count
the bad input in ``/diagnostics`` and keep running.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis import CORNERS
from test.helpers.chassis import steady
from test.helpers.paths import ROOT
from test.helpers.ros import requires_ros, spin_until, start_node, stop_node

pytestmark = [requires_ros, pytest.mark.ros]


def _publish_session(node: Any, pubs: dict[str, Any]) -> tuple[np.ndarray, int, Any]:
    from nav_msgs.msg import Odometry
    from scipy.spatial.transform import Rotation
    from sensor_msgs.msg import Imu, JointState

    from suspension_analysis.nodes.common import ns_to_stamp

    veh, t, w, f, rot, vb, travel, fz = steady(n_still=200, n_turn=400)
    quat = Rotation.from_matrix(rot).as_quat()
    t0 = 1_000_000_000
    for i in range(t.size):
        ns = t0 + int(round(t[i] * 1e9))
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = ns_to_stamp(ns), "base_link"
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = (float(x) for x in w[i])
        a = imu.linear_acceleration
        a.x, a.y, a.z = (float(x) for x in f[i])
        if i == 300:  # a bad sample: NaN, must be dropped and counted
            a.x = math.nan
        js = JointState(name=list(CORNERS)[::-1], position=[float(x) for x in travel[i][::-1]])
        js.header.stamp = imu.header.stamp
        od = Odometry()
        od.header.stamp, od.header.frame_id, od.child_frame_id = imu.header.stamp, "map", "base_link"
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(x) for x in quat[i])
        od.twist.twist.linear.x = float(vb[i, 0])
        od.twist.twist.angular.z = float(w[i, 2])
        pubs["imu"].publish(imu)
        pubs["travel"].publish(js)
        pubs["odom"].publish(od)
        if i == 350:  # out of order: an old stamp again
            pubs["imu"].publish(imu)
        if i % 50 == 0:
            spin_until(node, lambda: True, timeout_s=0.01)
    return fz, t.size, veh


@pytest.fixture
def iso_node(monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """A test node on a DDS domain of its own, shared with the node processes started in the test.

    The nodes' topics are the contract's fixed names; a concurrent run of the same nodes elsewhere on the
    machine in the session's domain would otherwise mix its messages into ours.
    """
    import rclpy
    from rclpy.context import Context

    domain = 150 + os.getpid() % 80  # Fast DDS accepts 0..232
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))  # start_node copies the environment
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node(f"test_node_chassis_{os.getpid()}", context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_nodes_over_loopback(iso_node: Any, shared_data: Callable[..., Path]) -> None:
    ros_node = iso_node
    tir = shared_data("tyre", "MagicFormula61_Parameters.tir")
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState
    from suspension_analysis_msgs.msg import ChassisState, CornerLoads, TyreSlip

    from suspension_analysis.nodes.common import sensor_qos

    got: dict[str, list[Any]] = {"loads": [], "state": [], "slip": [], "diag": []}
    subs = [
        ros_node.create_subscription(CornerLoads, "/chassis/corner_loads", got["loads"].append, sensor_qos()),
        ros_node.create_subscription(ChassisState, "/chassis/state", got["state"].append, sensor_qos()),
        ros_node.create_subscription(TyreSlip, "/tyres/slip", got["slip"].append, sensor_qos()),
    ]
    ros_node.create_subscription(DiagnosticArray, "/diagnostics", got["diag"].append, 10)
    pubs = {
        "imu": ros_node.create_publisher(Imu, "/imu/data", sensor_qos()),
        "travel": ros_node.create_publisher(JointState, "/suspension/travel", sensor_qos()),
        "odom": ros_node.create_publisher(Odometry, "/fusion/odometry", sensor_qos()),
    }
    load_proc = start_node(
        "suspension_analysis.nodes.load_estimator",
        "--params-file",
        str(ROOT / "config" / "load_estimator.yaml"),
    )
    slip_proc = start_node(
        "suspension_analysis.nodes.slip_inversion",
        "--params-file",
        str(ROOT / "config" / "slip_inversion.yaml"),
        params={"tir_front": str(tir), "tir_rear": str(tir)},
    )
    def matched(name: str, wanted: dict[str, int]) -> bool:
        """The latest diagnostics of node ``name`` report at least ``wanted`` DDS matches."""
        for d in reversed(got["diag"]):
            for st_ in d.status:
                if st_.name == name:
                    kv = {k.key: k.value for k in st_.values}
                    return all(int(kv.get(k, -1)) >= v for k, v in wanted.items())
        return False

    def all_matched() -> bool:
        # Messages written before a reader is matched are lost (volatile durability), and a writer may
        # match a reader before that reader has matched the writer: its samples then arrive only with
        # the writer's next heartbeat, seconds later, after the node has gone on without them (an IMU
        # sample does not wait for a travel stream not seen yet). So wait until both ends of every
        # link have matched: our writers' counts, the nodes' reader counts from their diagnostics, and
        # the nodes' writers to each other. /fusion/odometry feeds the load estimator; slip_inversion
        # takes only the corner loads (they carry the matched twist and the road roll).
        return (
            pubs["imu"].get_subscription_count() >= 1
            and pubs["travel"].get_subscription_count() >= 1
            and pubs["odom"].get_subscription_count() >= 1
            and all(s.get_publisher_count() >= 1 for s in subs)
            and matched(
                "load_estimator",
                {
                    "imu_publishers": 1,
                    "travel_publishers": 1,
                    "odom_publishers": 1,
                    "corner_loads_subscribers": 2,
                    "state_subscribers": 1,
                },
            )
            and matched(
                "slip_inversion",
                {"loads_publishers": 1, "slip_subscribers": 1},
            )
        )

    try:
        ok = spin_until(ros_node, all_matched, timeout_s=30)
        assert ok, ("nodes did not come up or match", got["diag"][-2:])
        fz, n, veh = _publish_session(ros_node, pubs)
        expected = n - 1  # the NaN sample is dropped (the duplicate is refused)

        def ours(name: str) -> dict[str, str] | None:
            """Latest diagnostics of our node ``name``: the one that has published all our samples (a
            concurrent test run elsewhere on the machine may share the DDS domain)."""
            found = None
            for d in got["diag"]:
                for st_ in d.status:
                    kv = {k.key: k.value for k in st_.values}
                    if st_.name == name and int(kv.get("published", -1)) == expected:
                        found = kv
            return found

        done = spin_until(
            ros_node,
            lambda: (
                len(got["loads"]) >= expected
                and len(got["slip"]) >= expected
                and ours("load_estimator") is not None
                and ours("slip_inversion") is not None
            ),
            timeout_s=40,
        )
        assert load_proc.poll() is None and slip_proc.poll() is None
    finally:
        c1, _, err1 = stop_node(load_proc)
        c2, _, err2 = stop_node(slip_proc)
    diag_values = [
        (s.name, [(kv.key, kv.value) for kv in s.values]) for d in got["diag"][-4:] for s in d.status
    ]

    assert done, (
        len(got["loads"]),
        len(got["state"]),
        len(got["slip"]),
        diag_values,
        err1[-1500:],
        err2[-1500:],
    )
    assert len(got["loads"]) >= expected and len(got["state"]) >= expected
    last = got["loads"][-1]
    np.testing.assert_allclose(last.fz_n, fz, rtol=0.01)
    np.testing.assert_allclose(last.fz_potentiometer_n, fz, rtol=0.01, err_msg=str(diag_values))
    for field in (
        "fz_n",
        "fx_n",
        "fy_n",
        "fz_std_n",
        "fx_std_n",
        "fy_std_n",
        "fz_model_n",
        "fz_potentiometer_n",
    ):
        assert np.all(np.isfinite(getattr(last, field))), field
    assert sum(last.fy_n) == pytest.approx(veh.mass.total_kg * 40.0**2 / 120.0, rel=0.01)
    assert list(last.velocity_mps) == pytest.approx([40.0, 0.0, 0.0])  # the odometry's twist
    assert list(last.angular_velocity_radps) == pytest.approx([0.0, 0.0, 40.0 / 120.0])
    st = got["state"][-1]
    assert last.header.stamp == st.header.stamp and last.roll_road_rad == st.roll_rad
    assert st.speed_mps == pytest.approx(40.0) and st.ay_mps2 == pytest.approx(40.0**2 / 120.0, rel=1e-3)
    assert np.all(np.isfinite(st.ride_height_m)) and st.ride_height_m[0] > st.ride_height_m[1]
    assert st.roll_rad > 0  # left turn: the body rolls onto its right side (roll positive, REP-103)
    slip = got["slip"][-1]
    assert np.all(np.isfinite(slip.slip_angle_rad)) and np.all(np.asarray(slip.slip_angle_rad) > 0)
    assert np.all(np.isfinite(slip.grip_utilisation)) and not any(slip.saturated)
    assert np.all(np.isfinite(slip.slip_angle_std_rad)) and np.all(np.isfinite(slip.slip_ratio_std))
    status = ours("load_estimator")
    assert status is not None and int(status["imu_bad"]) == 2
    assert status["potentiometers_calibrated"] == "True"
    assert c1 == 0 and c2 == 0, (err1[-1500:], err2[-1500:])
