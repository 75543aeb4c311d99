"""Write rosbag2 bags (mcap storage by default, sqlite3 on request) from column arrays.

Fixed-layout messages are serialised for a whole topic at once by
:func:`suspension_analysis.io.cdr.encode_rows`; messages with variable parts (``nav_msgs/Path``,
``DiagnosticArray``) may be given as rosbags message objects instead. rosbags' ``Writer`` does the
container (chunks, indexes, metadata.yaml), so the files open in any ROS 2 or MCAP tool.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from suspension_analysis.io.cdr import encode_rows
from suspension_analysis.io.errors import BagError
from suspension_analysis.io.mcap_writer import Channel, LazyRows, write_mcap, write_rosbag2_metadata
from suspension_analysis.io.typestore import project_typestore


@dataclass
class TopicStream:
    """Messages of one topic to write.

    Give one of: ``values`` (column arrays for :func:`encode_rows`, ``n`` messages); ``values_for``
    (``values_for(i0, i1)`` gives the columns of messages ``i0:i1``, called on consecutive blocks while
    the mcap file is written, so a long topic is never encoded whole); ``messages`` (rosbags message
    objects) or ``payloads`` (CDR bytes with the encapsulation header), one per ``log_time_ns`` entry.
    """

    topic: str
    msgtype: str
    log_time_ns: npt.NDArray[np.int64]
    values: Mapping[str, Any] | None = None
    messages: Sequence[Any] | None = None
    qos: Sequence[Any] = field(default_factory=tuple)
    values_for: Callable[[int, int], Mapping[str, Any]] | None = None
    payloads: Sequence[bytes] | None = None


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
    mcap = plugin == StoragePlugin.MCAP
    payloads: list[Sequence[bytes] | npt.NDArray[np.uint8] | LazyRows] = []
    for stream in streams:
        n = len(stream.log_time_ns)
        given = [x is not None for x in (stream.values, stream.values_for, stream.messages, stream.payloads)]
        if sum(given) != 1:
            raise ValueError(f"{stream.topic}: give one of values, values_for, messages or payloads")
        if stream.messages is not None:
            if len(stream.messages) != n:
                raise ValueError(f"{stream.topic}: {len(stream.messages)} messages for {n} log times")
            payloads.append([bytes(store.serialize_cdr(m, stream.msgtype)) for m in stream.messages])
        elif stream.payloads is not None:
            if len(stream.payloads) != n:
                raise ValueError(f"{stream.topic}: {len(stream.payloads)} payloads for {n} log times")
            payloads.append(stream.payloads)
        elif stream.values is not None:
            payloads.append(encode_rows(store, stream.msgtype, n, stream.values))
        else:
            assert stream.values_for is not None
            values_for, msgtype = stream.values_for, stream.msgtype

            def encode(i0: int, i1: int, values_for: Callable[[int, int], Mapping[str, Any]] = values_for,
                       msgtype: str = msgtype) -> npt.NDArray[np.uint8]:
                return encode_rows(store, msgtype, i1 - i0, values_for(i0, i1))

            lazy = LazyRows(n, encode)
            payloads.append(lazy if mcap else lazy.rows(0, n))  # sqlite3 writes row by row anyway
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if mcap:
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
                data = payloads[i][j]  # type: ignore[index]  # not LazyRows: materialised above
                writer.write(conns[i], int(times[k]), data.tobytes() if isinstance(data, np.ndarray) else data)
    except (WriterError, OSError) as exc:
        raise BagError(path, f"cannot write bag ({exc})") from None
    return path


# ------------------------------------------------------------------ variable-size messages, hand-encoded
# rosbags builds and serialises message objects in Python (~10 us a message, ~60 us per pose of a
# nav_msgs/Path): an hour's racing line (~100k poses) and diagnostics took seconds. The two
# variable-size output types are written directly in CDR here (XCDR1 little endian, as rosbags and
# rclpy write it: primitives aligned to their size from the end of the 4-byte encapsulation header,
# strings as uint32 length incl. NUL + bytes, sequences as uint32 count + elements); the tests
# compare every byte with rosbags' serialize_cdr.
_CDR_LE = b"\x00\x01\x00\x00"


class _Cdr:
    """A little-endian CDR byte stream (alignment relative to the end of the encapsulation header)."""

    def __init__(self) -> None:
        self.buf = bytearray(_CDR_LE)

    def align(self, n: int) -> None:
        self.buf.extend(b"\0" * (-(len(self.buf) - 4) % n))

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf.extend(int(value).to_bytes(4, "little"))

    def stamp(self, ns: int) -> None:
        self.u32(ns // 1_000_000_000)  # builtin_interfaces/Time: int32 sec, uint32 nanosec
        self.u32(ns % 1_000_000_000)

    def string(self, text: str) -> None:
        raw = text.encode("utf-8")
        self.u32(len(raw) + 1)
        self.buf.extend(raw + b"\0")


def path_cdr(stamp_ns: int, frame_id: str, pose_stamp_ns: npt.NDArray[np.int64], position_m: npt.NDArray[np.float64],
             orientation_xyzw: npt.NDArray[np.float64], pose_frame_id: str) -> bytes:
    """One ``nav_msgs/msg/Path`` in CDR: header (``stamp_ns``, ``frame_id``) and ``k`` PoseStamped.

    ``pose_stamp_ns`` (k,) int64 ns, ``position_m`` (k, 3), ``orientation_xyzw`` (k, 4); every pose has
    ``pose_frame_id``. Poses are laid out by a numpy structured array (one copy per field, not per pose).
    """
    out = _Cdr()
    out.stamp(int(stamp_ns))
    out.string(frame_id)
    k = len(pose_stamp_ns)
    out.u32(k)
    if k == 0:
        return bytes(out.buf)
    frame = pose_frame_id.encode("utf-8") + b"\0"
    stamps = np.asarray(pose_stamp_ns, np.int64)

    def poses(sl: slice, start: int) -> bytes:
        """The poses ``sl``, the first starting at stream offset ``start`` (4-aligned): sec, nanosec,
        string length, string, padding to 8, 7 float64 (position, orientation)."""
        doubles = 12 + len(frame)
        doubles += -(start + doubles) % 8
        dtype = np.dtype({"names": ["sec", "nsec", "len", "frame", "pose"],
                          "formats": ["<i4", "<u4", "<u4", f"S{len(frame)}", ("<f8", (7,))],
                          "offsets": [0, 4, 8, 12, doubles], "itemsize": doubles + 56})
        rec = np.zeros(len(stamps[sl]), dtype)
        rec["sec"] = stamps[sl] // 1_000_000_000
        rec["nsec"] = stamps[sl] % 1_000_000_000
        rec["len"] = len(frame)
        rec["frame"] = frame
        rec["pose"][:, :3] = position_m[sl]
        rec["pose"][:, 3:] = orientation_xyzw[sl]
        return rec.tobytes()

    # The first pose starts where the sequence count ends; it ends with float64s, so every later pose
    # starts 8-aligned and they all share one layout.
    first = poses(slice(0, 1), len(out.buf) - 4)
    return bytes(out.buf) + first + poses(slice(1, k), 0)


DiagnosticStatusText = tuple[int, str, str, str, Sequence[tuple[str, str]]]
"""``(level, name, message, hardware_id, [(key, value), ...])`` of one ``diagnostic_msgs/DiagnosticStatus``."""


def diagnostic_array_cdr(stamp_ns: int, frame_id: str, statuses: Sequence[DiagnosticStatusText]) -> bytes:
    """One ``diagnostic_msgs/msg/DiagnosticArray`` in CDR (header and ``statuses``)."""
    out = _Cdr()
    out.stamp(int(stamp_ns))
    out.string(frame_id)
    out.u32(len(statuses))
    for level, name, message, hardware_id, values in statuses:  # a few per message
        out.buf.append(int(level) & 0xFF)  # byte: alignment 1
        out.string(name)
        out.string(message)
        out.string(hardware_id)
        out.u32(len(values))
        for key, value in values:
            out.string(key)
            out.string(value)
    return bytes(out.buf)
