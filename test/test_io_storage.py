"""Every way a session is stored, through the one reader: rosbag2 folders in mcap and sqlite3, bags
split into several storage files (as ``ros2 bag record --max-bag-duration`` leaves them), a single
``.mcap`` file and a folder holding several bags. Each must give the arrays of the plain bag, message
for message; the split folder is also checked against rosbags' own reader.
"""

from __future__ import annotations

import shutil
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.io import SessionArrays, read_session, write_input_bag
from suspension_analysis.io.intake import take_rows
from suspension_analysis.report.cli import expand_bags
from suspension_analysis.sim.sensors import ImuParams
from suspension_analysis.sim.session import SessionConfig, simulate_session

PARTS = 3


@pytest.fixture(scope="module")
def session() -> SessionArrays:
    """A short simulated session (one lap at 100 Hz IMU) with every input topic."""
    return simulate_session(load_vehicle(None), SessionConfig(laps=1, seed=2, imu=ImuParams(rate_hz=100.0))).session


def window(s: SessionArrays, lo: int, hi: int) -> SessionArrays:
    """The messages of ``s`` logged in [lo, hi) ns."""
    def cut(a):  # type: ignore[no-untyped-def]
        return None if a is None else take_rows(a, np.flatnonzero((a.log_time_ns >= lo) & (a.log_time_ns < hi)))
    return replace(s, imu=cut(s.imu), fix=cut(s.fix), vel=cut(s.vel), travel=cut(s.travel))


def write_split(path: Path, s: SessionArrays, storage: str, parts: int = PARTS) -> Path:
    """``s`` as one rosbag2 folder of ``parts`` storage files in log-time order, each a time window,
    with one metadata.yaml listing them (the layout of a recorder's split bag)."""
    logs = [a.log_time_ns for a in (s.imu, s.fix, s.vel, s.travel) if a is not None]
    lo, hi = min(int(t.min()) for t in logs), max(int(t.max()) for t in logs) + 1
    edges = [lo + (hi - lo) * i // parts for i in range(parts + 1)]  # integers: ns exact
    path.mkdir()
    names: list[str] = []
    meta = None
    for i in range(parts):  # one storage file per window
        sub = write_input_bag(path.parent / f"_part{i}", window(s, int(edges[i]), int(edges[i + 1])), storage=storage)
        m = yaml.safe_load((sub / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        (src,) = m["relative_file_paths"]
        name = f"{path.name}_{i}{Path(src).suffix}"
        shutil.move(str(sub / src), path / name)
        names.append(name)
        entry = {**m["files"][0], "path": name}
        if meta is None:
            meta = m
            meta["files"] = []
        else:
            meta["message_count"] += m["message_count"]
            for a, b in zip(meta["topics_with_message_count"], m["topics_with_message_count"], strict=True):
                a["message_count"] += b["message_count"]
        meta["files"].append(entry)
        shutil.rmtree(sub)
    assert meta is not None
    meta["relative_file_paths"] = names
    (path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": meta}))
    return path


def assert_same(a: SessionArrays, b: SessionArrays) -> None:
    for stream in ("imu", "fix", "vel", "travel"):
        x, y = getattr(a, stream), getattr(b, stream)
        assert len(x) == len(y), stream
        for f in fields(x):
            vx, vy = getattr(x, f.name), getattr(y, f.name)
            if isinstance(vx, np.ndarray):
                np.testing.assert_array_equal(vx, vy, err_msg=f"{stream}.{f.name}")
    assert a.repairs == b.repairs


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_split_bag_reads_as_the_whole(tmp_path: Path, session: SessionArrays, storage: str) -> None:
    whole = read_session(write_input_bag(tmp_path / "whole", session, storage=storage))
    split = write_split(tmp_path / "split", session, storage)
    files = sorted(p.name for p in split.iterdir() if p.name != "metadata.yaml")
    assert len(files) == PARTS
    back = read_session(split)
    assert_same(back, whole)
    np.testing.assert_array_equal(back.imu.angular_velocity, session.imu.angular_velocity)
    assert session.vel is not None and session.travel is not None
    with Reader(split) as reader:  # rosbags' reader sees the same messages across the files
        assert reader.message_count == len(session.imu) + len(session.fix) + len(session.vel) + len(session.travel)
        counts: dict[str, int] = {}
        for conn, _, _ in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts["/imu/data"] == len(back.imu) and counts["/suspension/travel"] == len(back.travel or ())


def test_folder_of_bags_and_a_single_mcap(tmp_path: Path, session: SessionArrays) -> None:
    folder = tmp_path / "drives"
    folder.mkdir()
    mcap_bag = write_input_bag(folder / "a_mcap", session, storage="mcap")
    write_input_bag(folder / "b_sqlite", session, storage="sqlite3")
    write_split(folder / "c_split", session, "mcap")
    single = folder / "d_single.mcap"
    shutil.copy(next(mcap_bag.glob("*.mcap")), single)
    (folder / "notes.txt").write_text("not a bag")
    bags, batch = expand_bags([folder])
    assert batch and [b.name for b in bags] == ["a_mcap", "b_sqlite", "c_split", "d_single.mcap"]
    first = read_session(bags[0])
    for b in bags[1:]:  # every form gives the same arrays
        assert_same(read_session(b), first)
