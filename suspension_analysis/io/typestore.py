"""The rosbags type store: ROS 2 Jazzy types plus this project's messages from ``msg_defs/``.

Registering the ``.msg`` files with rosbags' typesys lets the offline path decode and write
``suspension_analysis_msgs`` without a ROS runtime or the rosidl build.
"""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

from rosbags.interfaces.typing import Typesdict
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


def _parse_definition(definition: str, msgtype: str) -> Typesdict:
    """The types of an embedded ``ros2msg`` definition: ``msgtype`` first, then the dependent types that
    MCAP/rosbag2 concatenate after ``====`` separator lines with ``MSG: pkg/Type`` headers."""
    parts = definition.split("\n" + "=" * 80 + "\n")
    types: Typesdict = dict(get_types_from_msg(parts[0], msgtype))
    for part in parts[1:]:
        header, _, body = part.partition("\n")
        if header.startswith("MSG: "):
            name = header[5:].strip()
            if "/msg/" not in name:
                name = name.replace("/", "/msg/", 1)
            types.update(get_types_from_msg(body, name))
    return types


def register_from_definition(store: Typestore, msgtype: str, definition: str) -> bool:
    """Register ``msgtype`` from a bag's embedded ``ros2msg`` definition if the store lacks it.

    Returns True when the type is known afterwards.
    """
    if msgtype in store.fielddefs:
        return True
    if not definition.strip():
        return False
    try:
        types = _parse_definition(definition, msgtype)
        store.register({k: v for k, v in types.items() if k not in store.fielddefs})
    except Exception:  # noqa: BLE001 - any parse failure just means "type unknown"
        return False
    return msgtype in store.fielddefs


def store_for_definition(store: Typestore, msgtype: str, definition: str) -> Typestore:
    """``store``, or a store that decodes ``msgtype`` as the bag defines it when that differs.

    One of this project's messages in a bag recorded with another version of its ``.msg`` file (fields
    added since, say) has the bag's bytes laid out by the bag's definition, not ours: the bytes decode
    only with it. Such a store is the Jazzy store with the bag's definition of the project's types it
    carries and ours of the others. Other types (Jazzy's own) and bags without a definition keep
    ``store``.
    """
    if not msgtype.startswith(f"{MSG_PACKAGE}/") or msgtype not in store.fielddefs or not definition.strip():
        return store
    try:
        theirs = {k: v for k, v in _parse_definition(definition, msgtype).items() if k.startswith(f"{MSG_PACKAGE}/")}
    except Exception:  # noqa: BLE001 - an unreadable definition: decode with ours (errors name the topic)
        return store
    if all(store.fielddefs.get(k) == v for k, v in theirs.items()):
        return store
    other = get_typestore(Stores.ROS2_JAZZY)
    ours = {k: v for k, v in store.fielddefs.items() if k.startswith(f"{MSG_PACKAGE}/") and k not in theirs}
    other.register({**ours, **theirs})
    return other
