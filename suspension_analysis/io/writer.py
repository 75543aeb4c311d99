"""Write rosbag2 bags (mcap storage by default, sqlite3 on request) from column arrays.

Fixed-layout messages are serialised for a whole topic at once by
:func:`suspension_analysis.io.cdr.encode_rows`; messages with variable parts (``nav_msgs/Path``,
``DiagnosticArray``) may be given as rosbags message objects instead. rosbags' ``Writer`` does the
container (chunks, indexes, metadata.yaml), so the files open in any ROS 2 or MCAP tool.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from suspension_analysis.io.cdr import encode_rows
from suspension_analysis.io.errors import BagError
from suspension_analysis.io.mcap_writer import Channel, write_mcap, write_rosbag2_metadata
from suspension_analysis.io.typestore import project_typestore


@dataclass
class TopicStream:
    """Messages of one topic to write.

    Give either ``values`` (column arrays for :func:`encode_rows`, ``n`` messages) or
    ``messages`` (rosbags message objects, one per ``log_time_ns`` entry).
    """

    topic: str
    msgtype: str
    log_time_ns: npt.NDArray[np.int64]
    values: Mapping[str, Any] | None = None
    messages: Sequence[Any] | None = None
    qos: Sequence[Any] = field(default_factory=tuple)


def stamp_columns(stamp_ns: npt.NDArray[np.int64], frame_id: str) -> dict[str, Any]:
    """``header`` leaf columns for ``stamp_ns`` (int64 ns) and one frame."""
    stamp_ns = np.asarray(stamp_ns, np.int64)
    return {
        "header.stamp.sec": (stamp_ns // 1_000_000_000).astype(np.int32),
        "header.stamp.nanosec": (stamp_ns % 1_000_000_000).astype(np.uint32),
        "header.frame_id": frame_id,
    }


def write_bag(path: str | Path, streams: Sequence[TopicStream], storage: str = "mcap",
              overwrite: bool = False, compress: bool = True) -> Path:
    """Write ``streams`` into a new rosbag2 folder at ``path``; returns the path.

    The file is in log-time order as a recorder writes it (mcap: consecutive time windows, one
    chunk per topic each; sqlite3: rows in time order). With ``compress`` (mcap only) every chunk
    is zstd-compressed, which MCAP readers, rosbag2 and this project's reader decode
    transparently; sensor bags shrink about threefold.

    Raises:
        BagError: the target exists (and ``overwrite`` is False) or cannot be written.
    """
    path = Path(path)
    if path.exists():
        if not overwrite:
            raise BagError(path, "output bag exists already (refusing to overwrite)")
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise BagError(path, f"unknown storage {storage!r} (use 'mcap' or 'sqlite3')")
    store = project_typestore()
    payloads: list[Sequence[bytes] | npt.NDArray[np.uint8]] = []
    for stream in streams:
        n = len(stream.log_time_ns)
        if stream.messages is not None:
            if len(stream.messages) != n:
                raise ValueError(f"{stream.topic}: {len(stream.messages)} messages for {n} log times")
            payloads.append([bytes(store.serialize_cdr(m, stream.msgtype)) for m in stream.messages])
        elif stream.values is not None:
            payloads.append(encode_rows(store, stream.msgtype, n, stream.values))
        else:
            raise ValueError(f"{stream.topic}: give values or messages")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if plugin == StoragePlugin.MCAP:
            # The project's vectorised writer (rosbags' costs ~10 us a message in Python).
            channels = [Channel(st.topic, st.msgtype, store.generate_msgdef(st.msgtype, ros_version=2)[0],
                                store.hash_rihs01(st.msgtype), np.asarray(st.log_time_ns, np.int64), data)
                        for st, data in zip(streams, payloads, strict=True)]
            path.mkdir()
            write_mcap(path / f"{path.name}.mcap", channels, compress=compress)
            write_rosbag2_metadata(path, f"{path.name}.mcap", channels)
            return path
        empty = np.zeros(0, np.int64)
        times = np.concatenate([np.asarray(s.log_time_ns, np.int64) for s in streams]) if streams else empty
        which = np.concatenate([np.full(len(s.log_time_ns), i) for i, s in enumerate(streams)]) if streams else empty
        index = np.concatenate([np.arange(len(s.log_time_ns)) for s in streams]) if streams else empty
        order = np.argsort(times, kind="stable")
        with Writer(path, version=9, storage_plugin=plugin) as writer:
            conns = [writer.add_connection(s.topic, s.msgtype, typestore=store,
                                           offered_qos_profiles=list(s.qos)) for s in streams]
            for k in order.tolist():
                i = int(which[k])
                j = int(index[k])
                data = payloads[i][j]
                writer.write(conns[i], int(times[k]), data.tobytes() if isinstance(data, np.ndarray) else data)
    except (WriterError, OSError) as exc:
        raise BagError(path, f"cannot write bag ({exc})") from None
    return path
