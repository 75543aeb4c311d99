"""Bag reading and writing: round trips, parity with rosbags, every bad-bag case."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from suspension_analysis import CORNERS
from suspension_analysis.io import (
    BagFormatError,
    BagMetadataError,
    BagNotFoundError,
    BagTruncatedError,
    EmptyBagError,
    MissingTopicError,
    SessionArrays,
    TopicStream,
    TopicTypeError,
    read_bag,
    read_session,
    write_bag,
    write_input_bag,
)
from suspension_analysis.io.reader import read_raw
from suspension_analysis.io.typestore import project_typestore
from suspension_analysis.io.writer import stamp_columns
from test.helpers.bags import T0, make_session


@pytest.fixture(scope="module")
def session() -> SessionArrays:
    return make_session()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip(tmp_path: Path, session: SessionArrays, storage: str) -> None:
    path = write_input_bag(tmp_path / "bag", session, storage=storage)
    back = read_session(path)
    np.testing.assert_array_equal(back.imu.stamp_ns, session.imu.stamp_ns)
    np.testing.assert_array_equal(back.imu.angular_velocity, session.imu.angular_velocity)
    np.testing.assert_array_equal(back.imu.linear_acceleration, session.imu.linear_acceleration)
    np.testing.assert_array_equal(back.imu.orientation_covariance[:, 0], -1.0)
    assert back.imu.frame_id == "imu_link"
    np.testing.assert_array_equal(back.fix.latitude_deg, session.fix.latitude_deg)
    np.testing.assert_array_equal(back.fix.position_covariance, session.fix.position_covariance)
    np.testing.assert_array_equal(back.fix.position_covariance_type, 2)
    assert back.vel is not None and back.travel is not None
    np.testing.assert_array_equal(back.vel.linear, session.vel.linear)  # type: ignore[union-attr]
    np.testing.assert_array_equal(back.travel.position_m, session.travel.position_m)  # type: ignore[union-attr]
    assert back.warnings == []


def test_single_mcap_file(tmp_path: Path, session: SessionArrays) -> None:
    folder = write_input_bag(tmp_path / "bag", session)
    single = tmp_path / "session.mcap"
    shutil.copy(next(folder.glob("*.mcap")), single)
    back = read_session(single)
    np.testing.assert_array_equal(back.imu.angular_velocity, session.imu.angular_velocity)


def test_decode_matches_rosbags(tmp_path: Path, session: SessionArrays) -> None:
    """Every field the fast decoder returns equals rosbags' own deserialisation."""
    path = write_input_bag(tmp_path / "bag", session)
    bag = read_bag(path)
    store = project_typestore()
    seen: dict[str, list[object]] = {}
    with Reader(path) as reader:
        for conn, _, raw in reader.messages():
            seen.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
    imu = seen["/imu/data"]
    cols = bag["/imu/data"].columns
    np.testing.assert_array_equal(cols["angular_velocity.y"], [m.angular_velocity.y for m in imu])  # type: ignore[attr-defined]
    np.testing.assert_array_equal(cols["header.stamp.nanosec"], [m.header.stamp.nanosec for m in imu])  # type: ignore[attr-defined]
    np.testing.assert_array_equal(cols["linear_acceleration_covariance"],
                                  [m.linear_acceleration_covariance for m in imu])  # type: ignore[attr-defined]
    fix = seen["/gps/fix"]
    np.testing.assert_array_equal(bag["/gps/fix"].columns["status.service"], [m.status.service for m in fix])  # type: ignore[attr-defined]
    joint = seen["/suspension/travel"]
    assert list(bag["/suspension/travel"].columns["name[2]"][:3]) == [joint[0].name[2]] * 3  # type: ignore[attr-defined]
    np.testing.assert_array_equal(bag["/suspension/travel"].columns["position"],
                                  [m.position for m in joint])  # type: ignore[attr-defined]


def test_variable_layouts_and_names_by_order(tmp_path: Path) -> None:
    """Frames of different lengths and JointState names in any order are decoded and matched by name."""
    store = project_typestore()
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    order_a = list(CORNERS)
    order_b = ["rear_right", "front_left", "rear_left", "front_right"]
    messages, times, truth = [], [], []
    for i in range(40):
        names = order_a if i % 3 else order_b
        values = np.arange(4, dtype=float) + 10 * i
        frame = "base_link" if i % 2 else "chassis"
        messages.append(JointState(Header(Time(sec=1, nanosec=i), frame), names, values,
                                   np.zeros(0), np.zeros(0)))
        times.append(1_000_000_000 + i)
        truth.append([values[names.index(c)] for c in CORNERS])
    streams = [TopicStream("/suspension/travel", "sensor_msgs/msg/JointState", np.asarray(times), messages=messages)]
    imu_values = stamp_columns(np.asarray(times), "imu")
    streams.append(TopicStream("/imu/data", "sensor_msgs/msg/Imu", np.asarray(times), values=imu_values))
    fix_values = stamp_columns(np.asarray(times), "gps")
    streams.append(TopicStream("/gps/fix", "sensor_msgs/msg/NavSatFix", np.asarray(times), values=fix_values))
    path = write_bag(tmp_path / "bag", streams)
    session = read_session(path)
    assert session.travel is not None
    np.testing.assert_array_equal(session.travel.position_m, np.asarray(truth))


def test_custom_messages_round_trip(tmp_path: Path) -> None:
    n = 25
    t = T0 + np.arange(n, dtype=np.int64) * 10_000_000
    rng = np.random.default_rng(3)
    values = stamp_columns(t, "base_link")
    values.update({"fz_n": rng.uniform(2000, 6000, (n, 4)), "fy_n": rng.normal(size=(n, 4))})
    slip = stamp_columns(t, "base_link")
    saturated = rng.uniform(size=(n, 4)) > 0.5
    slip.update({"slip_angle_rad": rng.normal(size=(n, 4)) * 0.05, "saturated": saturated})
    path = write_bag(tmp_path / "out", [
        TopicStream("/chassis/corner_loads", "suspension_analysis_msgs/msg/CornerLoads", t, values),
        TopicStream("/tyres/slip", "suspension_analysis_msgs/msg/TyreSlip", t, slip),
    ])
    bag = read_bag(path)
    np.testing.assert_array_equal(bag["/chassis/corner_loads"].columns["fz_n"], values["fz_n"])
    np.testing.assert_array_equal(bag["/tyres/slip"].columns["saturated"], saturated)
    np.testing.assert_array_equal(bag["/tyres/slip"].stamp_ns(), t)
    # rosbags with the same registered types agrees
    store = project_typestore()
    with Reader(path) as reader:
        first = next(store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()
                     if c.topic == "/tyres/slip")
    np.testing.assert_array_equal(first.saturated, saturated[0])


def test_raw_messages_in_time_order(tmp_path: Path, session: SessionArrays) -> None:
    path = write_input_bag(tmp_path / "bag", session)
    raw = read_raw(path)
    assert len(raw.payloads) == len(session.imu) * 2 + len(session.fix) * 2
    assert np.all(np.diff(raw.log_time_ns) >= 0)
    assert {t for t, _ in raw.topics} == {"/imu/data", "/gps/fix", "/gps/vel", "/suspension/travel"}


# ---------------------------------------------------------------------------------------------
# Bad bags: each its own error, naming the file and the problem.
# ---------------------------------------------------------------------------------------------
def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(BagNotFoundError, match="no such file"):
        read_bag(tmp_path / "nope")


def test_folder_without_metadata(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagMetadataError, match="metadata.yaml"):
        read_bag(tmp_path / "bag")


def test_metadata_lists_missing_file(tmp_path: Path, session: SessionArrays) -> None:
    path = write_input_bag(tmp_path / "bag", session)
    next(path.glob("*.mcap")).unlink()
    with pytest.raises(BagMetadataError, match="missing"):
        read_bag(path)


def test_random_bytes(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(BagFormatError, match="junk.mcap"):
        read_bag(junk)


def test_zero_byte_file(tmp_path: Path) -> None:
    empty = tmp_path / "empty.mcap"
    empty.touch()
    with pytest.raises(BagFormatError, match="empty"):
        read_bag(empty)


def test_empty_bag(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "bag", [TopicStream("/imu/data", "sensor_msgs/msg/Imu", np.zeros(0, np.int64), {})])
    with pytest.raises(EmptyBagError, match="no messages"):
        read_bag(path)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_truncated_bag_keeps_what_was_readable(tmp_path: Path, storage: str) -> None:
    session = make_session(n=20000)
    path = write_input_bag(tmp_path / "bag", session, storage=storage)
    storage_file = next(p for p in path.iterdir() if p.name != "metadata.yaml")
    data = storage_file.read_bytes()
    storage_file.write_bytes(data[: int(len(data) * 0.6)])
    if storage == "sqlite3":
        with pytest.raises((BagFormatError, BagTruncatedError, EmptyBagError)):
            read_bag(path, strict=True)
        return
    with pytest.raises(BagTruncatedError, match="damaged at byte"):
        read_bag(path, strict=True)
    back = read_session(path)
    assert back.warnings and "truncated" in back.warnings[0]
    n = len(back.imu)
    assert 0.3 * len(session.imu) < n < len(session.imu)
    # every message kept is exactly the one written, in order, from the start
    np.testing.assert_array_equal(back.imu.stamp_ns, session.imu.stamp_ns[:n])
    np.testing.assert_array_equal(back.imu.angular_velocity, session.imu.angular_velocity[:n])


def test_wrong_topic_type(tmp_path: Path, session: SessionArrays) -> None:
    t = session.imu.stamp_ns
    streams = [TopicStream("/imu/data", "sensor_msgs/msg/NavSatFix", t, stamp_columns(t, "x")),
               TopicStream("/gps/fix", "sensor_msgs/msg/NavSatFix", t, stamp_columns(t, "x"))]
    path = write_bag(tmp_path / "bag", streams)
    with pytest.raises(TopicTypeError, match="/imu/data has type sensor_msgs/msg/NavSatFix"):
        read_session(path)


def test_missing_required_topic(tmp_path: Path, session: SessionArrays) -> None:
    from suspension_analysis.io.contract import imu_stream

    path = write_bag(tmp_path / "bag", [imu_stream(session.imu)])
    with pytest.raises(MissingTopicError, match="/gps/fix"):
        read_session(path)


def test_write_refuses_existing(tmp_path: Path, session: SessionArrays) -> None:
    from suspension_analysis.io import BagError

    path = write_input_bag(tmp_path / "bag", session)
    with pytest.raises(BagError, match="exists"):
        write_input_bag(path, session)
