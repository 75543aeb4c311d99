"""The rosbags type store: ROS 2 Jazzy types plus this project's messages from ``msg_defs/``.

Registering the ``.msg`` files with rosbags' typesys lets the offline path decode and write
``suspension_analysis_msgs`` without a ROS runtime or the rosidl build.
"""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MSG_PACKAGE = "suspension_analysis_msgs"
CUSTOM_TYPES = ("CornerLoads", "ChassisState", "TyreSlip")


def msg_dir() -> Path:
    """Folder holding this project's ``.msg`` files.

    Looked up in the source tree first (``msg_defs/msg`` beside the package), then where
    ``pip install .`` puts them (``<prefix>/share/suspension_analysis/msg_defs``).
    """
    candidates = [
        Path(__file__).resolve().parents[2] / "msg_defs" / "msg",
        Path(sys.prefix) / "share" / "suspension_analysis" / "msg_defs",
    ]
    for candidate in candidates:
        if (candidate / f"{CUSTOM_TYPES[0]}.msg").is_file():
            return candidate
    raise FileNotFoundError(f"message definitions not found in {', '.join(map(str, candidates))}")


@lru_cache(maxsize=1)
def project_typestore() -> Typestore:
    """A Jazzy type store with ``suspension_analysis_msgs/msg/*`` registered (cached)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    folder = msg_dir()
    types = {}
    for name in CUSTOM_TYPES:
        text = (folder / f"{name}.msg").read_text(encoding="utf-8")
        types.update(get_types_from_msg(text, f"{MSG_PACKAGE}/msg/{name}"))
    store.register(types)
    return store


def register_from_definition(store: Typestore, msgtype: str, definition: str) -> bool:
    """Register ``msgtype`` from a bag's embedded ``ros2msg`` definition if the store lacks it.

    Returns True when the type is known afterwards. Definitions in MCAP/rosbag2 concatenate the
    dependent types after ``====`` separator lines with ``MSG: pkg/Type`` headers.
    """
    if msgtype in store.fielddefs:
        return True
    if not definition.strip():
        return False
    types = {}
    try:
        parts = definition.split("\n" + "=" * 80 + "\n")
        types.update(get_types_from_msg(parts[0], msgtype))
        for part in parts[1:]:
            header, _, body = part.partition("\n")
            if header.startswith("MSG: "):
                name = header[5:].strip()
                if "/msg/" not in name:
                    name = name.replace("/", "/msg/", 1)
                if name not in store.fielddefs:
                    types.update(get_types_from_msg(body, name))
        store.register(types)
    except Exception:  # noqa: BLE001 - any parse failure just means "type unknown"
        return False
    return msgtype in store.fielddefs
