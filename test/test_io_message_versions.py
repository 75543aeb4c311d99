"""A bag recorded with another version of one of this project's messages decodes by the bag's own
definition (its embedded schema), not by the current ``.msg`` file: the bytes are laid out by the former."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from suspension_analysis.io import read_bag
from suspension_analysis.io.typestore import MSG_PACKAGE, msg_dir, project_typestore, store_for_definition

LOADS = f"{MSG_PACKAGE}/msg/CornerLoads"


def _older_corner_loads() -> str:
    """CornerLoads.msg without its last three fields (a message as an older recorder wrote it)."""
    lines = (msg_dir() / "CornerLoads.msg").read_text(encoding="utf-8").splitlines()
    fields = [i for i, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")]
    kept = lines[: fields[-3]]
    assert not any("roll_road_rad" in line and not line.lstrip().startswith("#") for line in kept)
    return "\n".join(kept) + "\n"


def test_a_bag_with_an_older_message_definition_decodes_by_its_own(tmp_path: Path) -> None:
    old_store = get_typestore(Stores.ROS2_JAZZY)
    old_store.register(get_types_from_msg(_older_corner_loads(), LOADS))
    cls = old_store.types[LOADS]
    header = old_store.types["std_msgs/msg/Header"]
    stamp = old_store.types["builtin_interfaces/msg/Time"]
    bag = tmp_path / "old"
    fz = np.array([[1000.0, 2000.0, 3000.0, 4000.0], [1100.0, 2100.0, 3100.0, 4100.0]])
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/chassis/corner_loads", LOADS, typestore=old_store)
        for k in range(2):
            quad = np.full(4, float(k))
            msg = cls(
                header=header(stamp=stamp(sec=100 + k, nanosec=0), frame_id="base_link"),
                fz_n=fz[k], fx_n=quad, fy_n=quad, fz_std_n=quad, fx_std_n=quad, fy_std_n=quad,
                fz_model_n=quad, fz_potentiometer_n=fz[k] + 1.0,
            )  # fmt: skip
            writer.write(conn, (100 + k) * 10**9, old_store.serialize_cdr(msg, LOADS))
    got = read_bag(bag).topics["/chassis/corner_loads"]
    np.testing.assert_array_equal(got.columns["fz_n"], fz)
    np.testing.assert_array_equal(got.columns["fz_potentiometer_n"], fz + 1.0)
    assert "roll_road_rad" not in got.columns  # not in that bag's message


def test_the_current_definition_keeps_the_project_store() -> None:
    store = project_typestore()
    current = (msg_dir() / "CornerLoads.msg").read_text(encoding="utf-8")
    assert store_for_definition(store, LOADS, current) is store
    assert store_for_definition(store, LOADS, "") is store  # no definition in the bag: ours
    assert store_for_definition(store, "sensor_msgs/msg/Imu", "float64 x\n") is store  # Jazzy's own
    other = store_for_definition(store, LOADS, _older_corner_loads())
    assert other is not store and "roll_road_rad" not in str(other.fielddefs[LOADS])
    assert other.fielddefs[f"{MSG_PACKAGE}/msg/TyreSlip"] == store.fielddefs[f"{MSG_PACKAGE}/msg/TyreSlip"]
