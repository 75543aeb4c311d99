"""Input mapping: ``--topic ROLE=NAME`` offline (``read_session``, ``bag_to_report``) and for the live
graph (``trackside``: replay remaps or ROS remaps), GPS velocity as TwistStamped, and the one-line
message of a missing required topic (role, topic looked for, the bag's topics and types)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from suspension_analysis.io import (
    MissingTopicError,
    SessionArrays,
    TopicStream,
    TopicTypeError,
    read_session,
    write_bag,
)
from suspension_analysis.io.contract import fix_stream, imu_stream, travel_stream, vel_stream
from suspension_analysis.io.reader import topic_types
from suspension_analysis.io.writer import stamp_columns
from suspension_analysis.report.demo import demo_session
from suspension_analysis.topics import ROLE_TOPICS, parse_topic_map
from suspension_analysis.trackside import GRAPH_NODES, build_parser, plan
from test.helpers.bags import make_session
from test.helpers.paths import ROOT
from test.helpers.ros import node_env

OWN = {"imu": "/vectornav/imu", "fix": "/ublox/fix", "vel": "/ublox/fix_velocity", "travel": "/logger/pots"}
"""A logger's own names for the four inputs."""


def twist_stream(session: SessionArrays, topic: str) -> TopicStream:
    """The session's GPS velocity as ``geometry_msgs/msg/TwistStamped`` (ENU, no covariance)."""
    assert session.vel is not None
    values = stamp_columns(session.vel.stamp_ns, "enu")
    for i, axis in enumerate("xyz"):
        values[f"twist.linear.{axis}"] = session.vel.linear[:, i]
        values[f"twist.angular.{axis}"] = np.zeros(len(session.vel))
    return TopicStream(topic, "geometry_msgs/msg/TwistStamped", session.vel.stamp_ns, values)


def own_bag(path: Path, session: SessionArrays, storage: str = "mcap", twist: bool = False) -> Path:
    assert session.vel is not None and session.travel is not None
    streams = [imu_stream(session.imu, OWN["imu"]), fix_stream(session.fix, OWN["fix"]),
               twist_stream(session, OWN["vel"]) if twist else vel_stream(session.vel, OWN["vel"]),
               travel_stream(session.travel, OWN["travel"])]
    return write_bag(path, streams, storage=storage)


@pytest.fixture(scope="module")
def session() -> SessionArrays:
    return make_session()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_mapped_topics_read_as_the_contract_ones(tmp_path: Path, session: SessionArrays, storage: str) -> None:
    back = read_session(own_bag(tmp_path / "bag", session, storage), topics=OWN)
    assert back.topics == {**ROLE_TOPICS, **OWN}  # the roles not mapped (steer) keep the contract's name
    np.testing.assert_array_equal(back.imu.stamp_ns, session.imu.stamp_ns)
    np.testing.assert_array_equal(back.imu.angular_velocity, session.imu.angular_velocity)
    np.testing.assert_array_equal(back.fix.latitude_deg, session.fix.latitude_deg)
    assert back.vel is not None and back.travel is not None and session.vel is not None
    np.testing.assert_array_equal(back.vel.linear, session.vel.linear)
    np.testing.assert_array_equal(back.travel.position_m, session.travel.position_m)  # type: ignore[union-attr]


def test_twist_stamped_velocity_is_accepted(tmp_path: Path, session: SessionArrays) -> None:
    back = read_session(own_bag(tmp_path / "bag", session, twist=True), topics=OWN)
    assert back.vel is not None and session.vel is not None
    np.testing.assert_array_equal(back.vel.stamp_ns, session.vel.stamp_ns)
    np.testing.assert_array_equal(back.vel.linear, session.vel.linear)
    # no covariance in a TwistStamped: all zero, which the fusion reads as "use gps_vel_sigma_mps"
    assert not np.any(back.vel.covariance)


def test_missing_topic_names_role_topic_and_what_the_bag_has(tmp_path: Path, session: SessionArrays) -> None:
    path = own_bag(tmp_path / "bag", session)
    with pytest.raises(MissingTopicError) as info:
        read_session(path)
    text = str(info.value)
    assert "required imu topic /imu/data" in text and "--topic imu=NAME" in text
    for topic, msgtype in (("/vectornav/imu", "sensor_msgs/msg/Imu"), ("/ublox/fix", "sensor_msgs/msg/NavSatFix"),
                           ("/logger/pots", "sensor_msgs/msg/JointState")):
        assert f"{topic} ({msgtype})" in text
    # only the IMU mapped: the fix is the one named now
    with pytest.raises(MissingTopicError, match=r"required fix topic /gps/fix .*the bag has: .*/ublox/fix"):
        read_session(path, topics={"imu": OWN["imu"]})
    # a mapped name that is not in the bag
    with pytest.raises(MissingTopicError, match=r"required fix topic /gnss/fix \(sensor_msgs/msg/NavSatFix\) is not"):
        read_session(path, topics={"imu": OWN["imu"], "fix": "/gnss/fix"})


def test_wrong_type_on_a_mapped_role(tmp_path: Path, session: SessionArrays) -> None:
    path = own_bag(tmp_path / "bag", session)
    with pytest.raises(TopicTypeError, match="imu topic /ublox/fix has type sensor_msgs/msg/NavSatFix"):
        read_session(path, topics={"imu": OWN["fix"], "fix": OWN["fix"] + "x"})


@pytest.mark.parametrize(
    ("items", "needle"),
    [(["imu"], "expected ROLE=NAME"), (["wheel=/w"], "unknown role 'wheel'"),
     (["imu=/a", "fix=/a"], "/a given for more than one role")],
)
def test_bad_topic_options(items: list[str], needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        parse_topic_map(items)


def test_topic_map_defaults_and_leading_slash() -> None:
    assert parse_topic_map(None) == ROLE_TOPICS
    assert parse_topic_map(["fix=ublox/fix"])["fix"] == "/ublox/fix"


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "suspension_analysis.report.cli", *map(str, args)], cwd=ROOT,
                          env=node_env(), capture_output=True, text=True, timeout=300, check=False)


@pytest.fixture(scope="module")
def demo_own_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return own_bag(tmp_path_factory.mktemp("own") / "bag", demo_session(40.0), storage="sqlite3", twist=True)


def test_bag_to_report_missing_topic_is_one_line(demo_own_bag: Path, tmp_path: Path) -> None:
    proc = run_cli(demo_own_bag, "--out", tmp_path / "out", "--topic", f"imu={OWN['imu']}")
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("bag_to_report: error:") and "required fix topic /gps/fix" in lines[0]
    assert "/ublox/fix (sensor_msgs/msg/NavSatFix)" in lines[0] and "Traceback" not in proc.stderr
    bad = run_cli(demo_own_bag, "--out", tmp_path / "out", "--topic", "gyro=/x")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "unknown role" in bad.stderr


def test_bag_to_report_with_mapped_topics(demo_own_bag: Path, tmp_path: Path) -> None:
    args = [a for role, name in OWN.items() for a in ("--topic", f"{role}={name}")]
    proc = run_cli(demo_own_bag, "--out", tmp_path / "out", "--no-progress", *args)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["has_suspension_travel"] is True
    assert summary["duration_s"] == pytest.approx(40.0, abs=0.1)


def test_trackside_maps_topics_for_the_replay_and_the_live_graph(tmp_path: Path, session: SessionArrays) -> None:
    bag = own_bag(tmp_path / "bag", session, twist=True)
    assert topic_types(bag)[OWN["vel"]] == "geometry_msgs/msg/TwistStamped"
    single = next(bag.glob("*.mcap"))
    assert topic_types(single)[OWN["imu"]] == "sensor_msgs/msg/Imu"  # from the MCAP summary
    args = [a for role, name in OWN.items() for a in ("--topic", f"{role}={name}")]
    specs = {s.name: s for s in plan(build_parser().parse_args(["--bag", str(bag), *args]))}
    remap = yaml.safe_load(specs["bag_replay"].params["topic_remap"])
    assert sorted(remap) == sorted(f"{OWN[r]}:={ROLE_TOPICS[r]}" for r in OWN)
    assert specs["imu_gps_fusion"].params["vel_type"] == "TwistStamped"
    assert all("-r" not in specs[n].command() for n in GRAPH_NODES)  # the replay publishes contract names
    assert float(specs["load_estimator"].params["imu_rate_hz"]) == pytest.approx(200.0, rel=0.01)
    live = {s.name: s for s in plan(build_parser().parse_args(["--topic", f"imu={OWN['imu']}"]))}
    for name in GRAPH_NODES:
        cmd = live[name].command()
        assert cmd[-2:] == ["-r", f"/imu/data:={OWN['imu']}"]
        assert "vel_type" not in live[name].params
