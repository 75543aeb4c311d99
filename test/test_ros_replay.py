"""Messages build and import; bag_replay and bag_record in real rclpy processes over loopback."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis.io import read_bag, read_session, write_input_bag
from test.helpers.bags import make_session
from test.helpers.ros import requires_ros, spin_until, start_node, stop_node

pytestmark = [requires_ros, pytest.mark.ros]


def test_messages_import_and_match_msg_files() -> None:
    from suspension_analysis_msgs.msg import ChassisState, CornerLoads, TyreSlip

    from suspension_analysis.io.typestore import project_typestore

    store = project_typestore()
    for cls in (CornerLoads, ChassisState, TyreSlip):
        msgtype = f"suspension_analysis_msgs/msg/{cls.__name__}"
        fields = [name for name, _ in store.fielddefs[msgtype][1]]
        assert fields == list(cls.get_fields_and_field_types()), msgtype
    assert ChassisState.BALANCE_OVERSTEER == 2
    loads = CornerLoads()
    assert len(loads.fz_n) == 4 and len(TyreSlip().saturated) == 4


def test_replay_to_subscriber_over_loopback(tmp_path: Path, ros_node: Any) -> None:
    from sensor_msgs.msg import Imu, JointState, NavSatFix

    from suspension_analysis.nodes.common import sensor_qos, stamp_to_ns

    session = make_session(n=400)
    bag = write_input_bag(tmp_path / "bag", session)
    got: dict[str, list[Any]] = {"imu": [], "fix": [], "travel": []}
    ros_node.create_subscription(Imu, "/imu/data", got["imu"].append, sensor_qos())
    ros_node.create_subscription(NavSatFix, "/car/fix", got["fix"].append, sensor_qos())
    ros_node.create_subscription(JointState, "/suspension/travel", got["travel"].append, sensor_qos())
    # remapped through the parameter, and the replay waits for our subscriptions before it starts
    proc = start_node("suspension_analysis.nodes.bag_replay", params={
        "bag": str(bag), "rate": 4.0, "wait_for_subscribers": 1, "topics": ["/imu/data", "/gps/fix",
                                                                            "/suspension/travel"],
        "topic_remap": ["/gps/fix:=/car/fix"]})
    try:
        complete = spin_until(ros_node, lambda: len(got["imu"]) == len(session.imu)
                              and len(got["fix"]) == len(session.fix)
                              and len(got["travel"]) == len(session.travel or []), timeout_s=30)
    finally:
        code, out, err = stop_node(proc)
    assert complete, (len(got["imu"]), len(got["fix"]), len(got["travel"]), err[-2000:])
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in got["imu"]])
    np.testing.assert_array_equal(stamps, session.imu.stamp_ns)
    gyro = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in got["imu"]])
    np.testing.assert_array_equal(gyro, session.imu.angular_velocity)
    assert [m.name for m in got["travel"][:1]] == [["front_left", "front_right", "rear_left", "rear_right"]]
    assert code == 0, err[-2000:]


def test_replay_timing_follows_rate(tmp_path: Path, ros_node: Any) -> None:
    """At rate 2 a 2 s bag takes about 1 s between its first and last message."""
    import time

    from sensor_msgs.msg import Imu

    from suspension_analysis.nodes.common import sensor_qos

    session = make_session(n=400)  # 200 Hz for 2 s
    bag = write_input_bag(tmp_path / "bag", session)
    arrivals: list[float] = []
    ros_node.create_subscription(Imu, "/imu/data", lambda _m: arrivals.append(time.monotonic()), sensor_qos())
    proc = start_node("suspension_analysis.nodes.bag_replay", params={
        "bag": str(bag), "rate": 2.0, "wait_for_subscribers": 1, "topics": ["/imu/data"]})
    try:
        assert spin_until(ros_node, lambda: len(arrivals) == len(session.imu), timeout_s=30)
    finally:
        stop_node(proc)
    span = arrivals[-1] - arrivals[0]
    assert 0.85 < span < 1.5, span


def test_record_what_replay_publishes(tmp_path: Path, ros_node: Any) -> None:
    """bag_record writes an mcap bag that reads back equal to the replayed one."""
    session = make_session(n=300)
    bag = write_input_bag(tmp_path / "bag", session)
    out = tmp_path / "recorded"
    n_expected = 2 * len(session.imu) + 2 * len(session.fix)
    recorder = start_node("suspension_analysis.nodes.bag_record", params={
        "output": str(out), "topics": ["/imu/data", "/gps/fix", "/gps/vel", "/suspension/travel"],
        "max_messages": n_expected})
    # wait until the recorder's subscriptions exist before replaying
    assert spin_until(ros_node, lambda: ros_node.count_subscribers("/suspension/travel") >= 1
                      and ros_node.count_subscribers("/imu/data") >= 1
                      and ros_node.count_subscribers("/gps/fix") >= 1
                      and ros_node.count_subscribers("/gps/vel") >= 1, timeout_s=20)
    replay = start_node("suspension_analysis.nodes.bag_replay", params={
        "bag": str(bag), "rate": 5.0, "wait_for_subscribers": 1})
    try:
        code, _, err = stop_node(recorder, timeout_s=30) if recorder.wait(timeout=30) is not None else (None, "", "")
    finally:
        stop_node(replay)
    assert code == 0, err[-2000:]
    back = read_session(out)
    np.testing.assert_array_equal(back.imu.stamp_ns, session.imu.stamp_ns)
    np.testing.assert_array_equal(back.imu.linear_acceleration, session.imu.linear_acceleration)
    assert back.travel is not None
    np.testing.assert_array_equal(back.travel.position_m, session.travel.position_m)  # type: ignore[union-attr]
    assert len(read_bag(out)["/gps/vel"]) == len(session.fix)


def test_record_ready_file_only_once_every_topic_has_a_matched_publisher(tmp_path: Path, ros_node: Any) -> None:
    """The recorder's marker (trackside starts the replay on it) waits for a publisher on each topic."""
    from nav_msgs.msg import Odometry

    from suspension_analysis.nodes.common import sensor_qos

    tag = os.getpid()
    topics = [f"/ready_test_a_{tag}", f"/ready_test_b_{tag}"]
    ready = tmp_path / "bag_record.ready"
    recorder = start_node("suspension_analysis.nodes.bag_record", params={
        "output": str(tmp_path / "rec"), "topics": [f"{t}:nav_msgs/msg/Odometry" for t in topics],
        "ready_file": str(ready)})
    try:
        pub_a = ros_node.create_publisher(Odometry, topics[0], sensor_qos())
        assert spin_until(ros_node, lambda: pub_a.get_subscription_count() >= 1, timeout_s=20)
        spin_until(ros_node, lambda: ready.exists(), timeout_s=1.0)
        assert not ready.exists()  # one of two topics matched
        pub_b = ros_node.create_publisher(Odometry, topics[1], sensor_qos())
        assert spin_until(ros_node, lambda: pub_b.get_subscription_count() >= 1, timeout_s=20)
        assert spin_until(ros_node, lambda: ready.exists(), timeout_s=10)
        assert "matched 2 subscription(s)" in ready.read_text()
    finally:
        stop_node(recorder)


def test_replay_bad_bag_is_one_line(tmp_path: Path) -> None:
    proc = start_node("suspension_analysis.nodes.bag_replay", params={"bag": str(tmp_path / "missing")})
    proc.wait(timeout=30)
    code, _, err = stop_node(proc)
    assert code == 2
    lines = [line for line in err.strip().splitlines() if line]
    assert lines[-1].startswith("error: ") and "no such file" in lines[-1]
    assert "Traceback" not in err


def test_replay_waits_for_per_topic_subscriber_counts(tmp_path: Path, ros_node: Any) -> None:
    """With topic_subscribers, playback starts only when each topic has its own number of readers."""
    from sensor_msgs.msg import Imu

    from suspension_analysis.nodes.common import sensor_qos

    session = make_session(n=200)
    bag = write_input_bag(tmp_path / "bag", session)
    first: list[Any] = []
    second: list[Any] = []
    ros_node.create_subscription(Imu, "/imu/data", first.append, sensor_qos())
    proc = start_node("suspension_analysis.nodes.bag_replay", params={
        "bag": str(bag), "rate": 4.0, "topics": ["/imu/data"], "topic_subscribers": ["/imu/data:2"],
        "wait_timeout_s": 30.0})
    try:
        # one reader only: nothing may be published yet
        spin_until(ros_node, lambda: False, timeout_s=1.5)
        assert first == []
        ros_node.create_subscription(Imu, "/imu/data", second.append, sensor_qos())
        assert spin_until(ros_node, lambda: len(second) == len(session.imu), timeout_s=30)
    finally:
        stop_node(proc)
    assert len(first) == len(session.imu)


def test_replay_waits_for_a_reader_of_a_topic_it_does_not_publish(tmp_path: Path, ros_node: Any) -> None:
    """A topic_subscribers entry for a topic outside the bag (an output a recorder reads) is waited for
    through the ROS graph: nothing is replayed until that reader exists."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    from suspension_analysis.nodes.common import sensor_qos

    session = make_session(n=200)
    bag = write_input_bag(tmp_path / "bag", session)
    got: list[Any] = []
    ros_node.create_subscription(Imu, "/imu/data", got.append, sensor_qos())
    topic = f"/replay_test_output_{os.getpid()}"
    proc = start_node("suspension_analysis.nodes.bag_replay", params={
        "bag": str(bag), "rate": 4.0, "topics": ["/imu/data"], "topic_subscribers": ["/imu/data:1", f"{topic}:1"],
        "wait_timeout_s": 30.0})
    try:
        spin_until(ros_node, lambda: False, timeout_s=1.5)
        assert got == []  # its own reader is there, the other topic's is not
        ros_node.create_subscription(Odometry, topic, lambda _m: None, sensor_qos())
        assert spin_until(ros_node, lambda: len(got) == len(session.imu), timeout_s=30)
    finally:
        stop_node(proc)


def test_replay_bad_topic_subscribers_entry(tmp_path: Path) -> None:
    bag = write_input_bag(tmp_path / "bag", make_session(n=50))
    proc = start_node("suspension_analysis.nodes.bag_replay", params={
        "bag": str(bag), "topic_subscribers": ["/imu/data=2"]})
    proc.wait(timeout=30)
    code, _, err = stop_node(proc)
    assert code == 2 and "topic_subscribers" in err.strip().splitlines()[-1]
