"""Bag writer: hand-encoded Path and DiagnosticArray CDR equal rosbags' serialiser byte for byte;
topics encoded block by block (``values_for``) give the same bag as topics encoded whole."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis.io import mcap_writer
from suspension_analysis.io.typestore import project_typestore
from suspension_analysis.io.writer import TopicStream, diagnostic_array_cdr, path_cdr, stamp_columns, write_bag

STORE = project_typestore()
TY = STORE.types


def _time(ns: int) -> Any:
    return TY["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns: int, frame: str) -> Any:
    return TY["std_msgs/msg/Header"](stamp=_time(ns), frame_id=frame)


@pytest.mark.parametrize("k", [0, 1, 2, 7])
@pytest.mark.parametrize(("frame", "pose_frame"), [("map", "map"), ("m", "odom_frame"), ("", "ab")])
def test_path_cdr_equals_rosbags(k: int, frame: str, pose_frame: str) -> None:
    rng = np.random.default_rng(k)
    stamps = rng.integers(0, 2**60, k)  # int32 seconds
    pos, quat = rng.normal(size=(k, 3)) * 1e3, rng.normal(size=(k, 4))
    poses = [
        TY["geometry_msgs/msg/PoseStamped"](
            header=_header(int(stamps[i]), pose_frame),
            pose=TY["geometry_msgs/msg/Pose"](
                position=TY["geometry_msgs/msg/Point"](x=pos[i, 0], y=pos[i, 1], z=pos[i, 2]),
                orientation=TY["geometry_msgs/msg/Quaternion"](x=quat[i, 0], y=quat[i, 1], z=quat[i, 2], w=quat[i, 3]),
            ),
        )
        for i in range(k)
    ]
    msg = TY["nav_msgs/msg/Path"](header=_header(1_716_900_000_123_456_789, frame), poses=poses)
    want = bytes(STORE.serialize_cdr(msg, "nav_msgs/msg/Path"))
    assert path_cdr(1_716_900_000_123_456_789, frame, stamps, pos, quat, pose_frame) == want


def test_diagnostic_array_cdr_equals_rosbags() -> None:
    statuses = [
        (0, "bag_to_report: fusion", "ok", "", [("gps_fixes", "10"), ("gps_accepted", "9")]),
        (2, "tyres", "saturated é", "hw", []),
        (1, "", "", "", [("k", "")]),
    ]
    status_t, kv_t = TY["diagnostic_msgs/msg/DiagnosticStatus"], TY["diagnostic_msgs/msg/KeyValue"]
    for stamp, frame, sts in ((5, "", statuses), (123_456_789_012, "base", statuses[:1]), (0, "x", [])):
        msg = TY["diagnostic_msgs/msg/DiagnosticArray"](
            header=_header(stamp, frame),
            status=[
                status_t(level=lv, name=n, message=m, hardware_id=h, values=[kv_t(key=a, value=b) for a, b in v])
                for lv, n, m, h, v in sts
            ],
        )
        want = bytes(STORE.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))
        assert diagnostic_array_cdr(stamp, frame, sts) == want


def _raw_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    from mcap.reader import make_reader

    out: dict[str, list[tuple[int, bytes]]] = {}
    with next(bag.glob("*.mcap")).open("rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def _loads(t: np.ndarray) -> dict[str, Any]:
    n = t.size
    values: dict[str, Any] = stamp_columns(t, "base_link")
    values["fz_n"] = np.arange(4 * n, dtype=float).reshape(n, 4)
    values["fy_std_n"] = np.sqrt(np.arange(4 * n, dtype=float)).reshape(n, 4)
    return values


@pytest.mark.parametrize("shuffle", [False, True])
def test_values_for_blocks_write_the_same_bag_as_whole_values(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, shuffle: bool
) -> None:
    monkeypatch.setattr(mcap_writer, "LAZY_BLOCK_BYTES", 5_000)  # many blocks of a few rows
    monkeypatch.setattr(mcap_writer, "CHUNK_BYTES", 20_000)  # many time windows
    t = 1_000_000_000 + np.arange(3001, dtype=np.int64) * 5_000_000
    if shuffle:  # stamps out of order: the writer reorders (whole topic)
        t = np.random.default_rng(3).permutation(t)
    whole = _loads(t)
    calls: list[tuple[int, int]] = []

    def values_for(i0: int, i1: int) -> dict[str, Any]:
        calls.append((i0, i1))
        return {k: (v[i0:i1] if isinstance(v, np.ndarray) else v) for k, v in whole.items()}

    msgtype = "suspension_analysis_msgs/msg/CornerLoads"
    path_w = write_bag(tmp_path / "whole", [TopicStream("/chassis/corner_loads", msgtype, t, values=whole)])
    path_b = write_bag(tmp_path / "blocks", [TopicStream("/chassis/corner_loads", msgtype, t, values_for=values_for)])
    assert _raw_messages(path_w) == _raw_messages(path_b)
    if not shuffle:  # consecutive blocks, each row encoded once (plus the first row, for its size)
        assert calls[0] == (0, 1)
        covered = calls[1:]
        assert covered[0][0] == 0 and covered[-1][1] == t.size
        assert all(b[0] == a[1] for a, b in zip(covered, covered[1:], strict=False))
        assert len(covered) > 10


def test_values_for_on_sqlite3_and_one_source_only(tmp_path: Path) -> None:
    from suspension_analysis.io import read_bag

    t = np.arange(50, dtype=np.int64) * 10_000_000
    whole = _loads(t)
    stream = TopicStream(
        "/chassis/corner_loads",
        "suspension_analysis_msgs/msg/CornerLoads",
        t,
        values_for=lambda i0, i1: {k: (v[i0:i1] if isinstance(v, np.ndarray) else v) for k, v in whole.items()},
    )
    bag = read_bag(write_bag(tmp_path / "sq", [stream], storage="sqlite3"))
    np.testing.assert_array_equal(bag.topics["/chassis/corner_loads"].columns["fz_n"], whole["fz_n"])
    with pytest.raises(ValueError, match="one of"):
        write_bag(tmp_path / "bad", [TopicStream("/x", "std_msgs/msg/Header", t, values=whole, payloads=[b""] * 50)])
