"""Read a bag (rosbag2 folder with mcap or sqlite3 storage, or a single .mcap) into numpy columns.

The MCAP path never builds a Python object per message when the file has message indexes (every
rosbag2/rosbags/mcap writer emits them): the chunk's ``MessageIndex`` records give every message's
offset, so record headers, log times and payloads are gathered with numpy, and the payloads are
decoded by :mod:`suspension_analysis.io.cdr`. A damaged or index-less chunk is scanned record by
record instead, and a file that ends early yields every message before the damage.
"""

from __future__ import annotations

import mmap
import sqlite3
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from suspension_analysis.io.cdr import LayoutError, flatten_message, group_and_decode
from suspension_analysis.io.errors import (
    BagFormatError,
    BagMetadataError,
    BagNotFoundError,
    BagTruncatedError,
    EmptyBagError,
    MessageDecodeError,
)
from suspension_analysis.io.typestore import project_typestore, register_from_definition, store_for_definition

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
# opcode u8, record length u64, channel u16, sequence u32, log_time u64, publish_time u64
_MSG_HEADER = 1 + 8 + 2 + 4 + 8 + 8
_BATCH_BYTES = 64 << 20
# No writer makes chunks anywhere near this (rosbag2 uses about 1-4 MB); a larger claim is damage,
# refused before anything is allocated for it.
_MAX_CHUNK_BYTES = 1 << 30


@dataclass
class TopicData:
    """Every message of one topic, decoded into columns in log-time order.

    Attributes:
        topic: topic name.
        msgtype: ROS 2 type name, e.g. ``sensor_msgs/msg/Imu``.
        log_time_ns: (N,) time the bag recorded each message, ns.
        columns: leaf path (``header.stamp.sec``, ``angular_velocity.x``, ``position``) to an
            (N,) or (N, k) array; string leaves map to an (N,) numpy unicode array (a read-only broadcast
            of one element where every message has the same string).
    """

    topic: str
    msgtype: str
    log_time_ns: npt.NDArray[np.int64]
    columns: dict[str, npt.NDArray[Any]]

    def __len__(self) -> int:
        return len(self.log_time_ns)

    def stamp_ns(self) -> npt.NDArray[np.int64]:
        """``header.stamp`` in ns, the log time where the stamp is zero (contract rule)."""
        if "header.stamp.sec" not in self.columns:
            return self.log_time_ns.copy()
        stamp = self.columns["header.stamp.sec"].astype(np.int64) * 1_000_000_000 + \
            self.columns["header.stamp.nanosec"].astype(np.int64)
        return np.where(stamp == 0, self.log_time_ns, stamp)

    def vector(self, prefix: str, axes: str = "xyz") -> npt.NDArray[np.float64]:
        """Stack ``prefix.x``, ``prefix.y``, ... into an (N, len(axes)) float array."""
        return np.stack([self.columns[f"{prefix}.{a}"].astype(np.float64) for a in axes], axis=1)


@dataclass
class Bag:
    """The decoded content of a bag."""

    path: Path
    topics: dict[str, TopicData]
    warnings: list[str] = field(default_factory=list)
    n_fallback: int = 0
    """Messages that needed rosbags' per-message decoder (no shared layout)."""
    available: dict[str, str] = field(default_factory=dict)
    """Every topic the bag's files name (also those not decoded), to its message type."""

    def __getitem__(self, topic: str) -> TopicData:
        return self.topics[topic]


@dataclass
class _Raw:
    """Payloads of one topic gathered from a batch of chunks (before decoding)."""

    starts: list[npt.NDArray[np.int64]] = field(default_factory=list)
    sizes: list[npt.NDArray[np.int64]] = field(default_factory=list)
    times: list[npt.NDArray[np.int64]] = field(default_factory=list)


class _Collector:
    """Accumulates message payloads per channel and decodes them in batches."""

    def __init__(self, path: Path, topics: set[str] | None, raw_payloads: bool = False) -> None:
        self.path = path
        self.wanted = topics
        # raw_payloads: keep each message's serialised bytes instead of decoding (bag replay).
        self.raw_payloads = raw_payloads
        # (topic, type) from metadata.yaml, to name channels a truncated file never described.
        self.listed: list[tuple[str, str]] = []
        self.payloads: dict[str, list[tuple[npt.NDArray[np.int64], list[bytes]]]] = {}
        self.store = project_typestore()
        self.schemas: dict[int, tuple[str, str]] = {}
        self.channels: dict[int, tuple[str, int]] = {}
        self.buffers: list[bytes] = []
        self.buffered = 0
        self.raw: dict[int, _Raw] = {}
        # Payloads of uncompressed chunks, addressed directly in the (memory-mapped) file.
        self.raw_direct: dict[int, _Raw] = {}
        self.parts: dict[str, list[tuple[npt.NDArray[np.int64], dict[str, Any]]]] = {}
        self.types: dict[str, str] = {}
        self.n_fallback = 0

    # -- records ---------------------------------------------------------------------------
    def schema(self, sid: int, name: str, encoding: str, data: bytes) -> None:
        self.schemas[sid] = (name, data.decode("utf-8", errors="replace") if encoding == "ros2msg" else "")

    def channel(self, cid: int, topic: str, schema_id: int) -> None:
        self.channels[cid] = (topic, schema_id)

    def adopt_metadata(self, topics: list[tuple[str, str]]) -> None:
        """Name channels the file never described from rosbag2 metadata (a truncated file).

        rosbags and rosbag2 number channels 1, 2, ... in the order metadata.yaml lists topics.
        """
        for cid in [*self.raw, *self.raw_direct]:
            if cid not in self.channels and 1 <= cid <= len(topics):
                topic, msgtype = topics[cid - 1]
                sid = -cid
                self.schemas[sid] = (msgtype, "")
                self.channels[cid] = (topic, sid)

    def add_buffer(self, data: bytes) -> int:
        """Append decompressed chunk bytes; returns the base offset of ``data`` in the batch."""
        base = self.buffered
        self.buffers.append(data)
        self.buffered += len(data)
        return base

    def add_messages(self, cid: int, starts: npt.NDArray[np.int64], sizes: npt.NDArray[np.int64],
                     times: npt.NDArray[np.int64], direct: bool = False) -> None:
        """Note messages of channel ``cid``: offsets into the batch, or into the file if ``direct``."""
        raw = (self.raw_direct if direct else self.raw).setdefault(cid, _Raw())
        raw.starts.append(starts)
        raw.sizes.append(sizes)
        raw.times.append(times)

    # -- decoding --------------------------------------------------------------------------
    def flush(self) -> None:
        """Decode everything gathered in the batch buffer and free it."""
        if self.raw:
            self._decode(np.frombuffer(b"".join(self.buffers), np.uint8), self.raw)
        self.raw.clear()
        self.buffers, self.buffered = [], 0

    def flush_direct(self, buffer: npt.NDArray[np.uint8]) -> None:
        """Decode the messages addressed directly in ``buffer`` (the file's bytes)."""
        self._decode(buffer, self.raw_direct)
        self.raw_direct.clear()

    def _decode(self, buffer: npt.NDArray[np.uint8], pending: dict[int, _Raw]) -> None:
        if self.listed and any(cid not in self.channels for cid in pending):
            self.adopt_metadata(self.listed)
        for cid, raw in pending.items():
            if cid not in self.channels:
                continue
            topic, sid = self.channels[cid]
            if self.wanted is not None and topic not in self.wanted:
                continue
            msgtype, definition = self.schemas.get(sid, ("", ""))
            if not msgtype:
                raise BagFormatError(self.path, f"topic {topic} has no schema (message type unknown)")
            self.store = store_for_definition(self.store, msgtype, definition)
            if not register_from_definition(self.store, msgtype, definition):
                raise MessageDecodeError(self.path, f"topic {topic}: message type {msgtype} is unknown "
                                                    "and the bag carries no usable definition")
            self.types[topic] = msgtype
            starts = np.concatenate(raw.starts)
            sizes = np.concatenate(raw.sizes)
            times = np.concatenate(raw.times)
            if len(starts) and (starts.min() < 0 or (starts + sizes).max() > len(buffer)):
                raise BagFormatError(self.path, f"topic {topic}: message index points outside its chunk")
            if self.raw_payloads:
                data = [buffer[a: a + n].tobytes() for a, n in zip(starts.tolist(), sizes.tolist(), strict=True)]
                self.payloads.setdefault(topic, []).append((times, data))
                continue
            try:
                groups, n_slow = group_and_decode(self.store, msgtype, buffer, starts, sizes,
                                                  fallback=self._slow(msgtype, topic))
            except (LayoutError, ValueError) as exc:
                raise MessageDecodeError(self.path, f"topic {topic} ({msgtype}): {exc}") from None
            self.n_fallback += n_slow
            for idx, cols in groups:
                cols["__log_time_ns"] = times[idx]
                self.parts.setdefault(topic, []).append((idx, cols))

    def _slow(self, msgtype: str, topic: str) -> Any:
        def decode(payload: bytes) -> dict[str, Any]:
            try:
                return flatten_message(self.store.deserialize_cdr(payload, msgtype))
            except Exception as exc:  # noqa: BLE001 - rosbags raises many types on bad bytes
                raise MessageDecodeError(self.path, f"topic {topic}: cannot decode a {msgtype} "
                                                    f"message ({exc})") from None
        return decode

    def available(self) -> dict[str, str]:
        """Every topic named by a channel (decoded or not), to its message type."""
        return {topic: self.schemas.get(sid, ("", ""))[0] for topic, sid in self.channels.values()}

    def result(self) -> dict[str, TopicData]:
        self.flush()
        out: dict[str, TopicData] = {}
        for topic, parts in self.parts.items():
            out[topic] = _merge(topic, self.types[topic], [cols for _, cols in parts])
        for topic, sid in self.channels.values():
            if topic not in out and (self.wanted is None or topic in self.wanted):
                msgtype = self.schemas.get(sid, ("", ""))[0]
                out[topic] = TopicData(topic, msgtype, np.zeros(0, np.int64), {})
        return out


def _merge(topic: str, msgtype: str, parts: list[dict[str, Any]]) -> TopicData:
    """Concatenate decoded groups of one topic and sort them by log time (stable)."""
    times = np.concatenate([p["__log_time_ns"] for p in parts]).astype(np.int64)
    order: npt.NDArray[np.int64] | None = None
    if len(times) > 1 and np.any(np.diff(times) < 0):
        order = np.argsort(times, kind="stable")
        times = times[order]
    keys: list[str] = []
    for p in parts:
        keys.extend(k for k in p if k != "__log_time_ns" and k not in keys)
    columns: dict[str, npt.NDArray[Any]] = {}
    for key in keys:
        given = [p.get(key) for p in parts]
        first = given[0]
        if isinstance(first, str) and all(isinstance(v, str) and v == first for v in given):
            # the same string in every message (a frame id, a joint name): one element, broadcast
            # read-only to the N messages (an hour's JointState names would be ~120 MB of unicode)
            columns[key] = np.broadcast_to(np.array(first, dtype=f"U{max(1, len(first))}"), times.shape)
            continue
        pieces = []
        for p in parts:
            n = len(p["__log_time_ns"])
            value = p.get(key)
            if value is None:
                pieces.append(np.full(n, np.nan) if not key.endswith("frame_id") else np.full(n, "", "U1"))
            elif isinstance(value, str):
                pieces.append(np.full(n, value, dtype=f"U{max(1, len(value))}"))
            else:
                pieces.append(np.asarray(value))
        try:
            column = pieces[0] if len(pieces) == 1 else np.concatenate(pieces)
        except ValueError:  # sequences of different lengths in different groups: pad with NaN
            matrices = [np.asarray(p).reshape(len(p), -1).astype(float) for p in pieces]
            width = max(m.shape[1] for m in matrices)
            column = np.concatenate([np.pad(m, ((0, 0), (0, width - m.shape[1])), constant_values=np.nan)
                                     for m in matrices])
        columns[key] = column if order is None else column[order]
    return TopicData(topic, msgtype, times, columns)


# --------------------------------------------------------------------------------------------
# MCAP
# --------------------------------------------------------------------------------------------
_OP_FOOTER, _OP_CHUNK, _OP_MESSAGE_INDEX, _OP_DATA_END = 0x02, 0x06, 0x07, 0x0F


def _decompress(path: Path, compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    raise BagFormatError(path, f"unsupported MCAP chunk compression {compression!r}")


def _read_mcap(path: Path, col: _Collector, warnings: list[str], strict: bool) -> None:
    """Scan an MCAP file's top-level records; messages come from chunks via their indexes.

    Hand-written rather than ``mcap.reader``: that library parses message indexes and records
    one Python object per message, which caps decoding at a few hundred thousand messages per
    second; here each index becomes one numpy array.
    """
    with path.open("rb") as fh:
        # Not closed explicitly: numpy views may still point into it while an error propagates;
        # the mapping is released when the last view goes (decoding copies values out of it).
        mapped = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    _scan_mcap(path, mapped, col, warnings, strict)
    col.flush_direct(np.frombuffer(mapped, np.uint8))
    col.flush()


def _scan_mcap(path: Path, data: Any, col: _Collector, warnings: list[str], strict: bool) -> None:
    if data[:len(MCAP_MAGIC)] != MCAP_MAGIC:
        raise BagFormatError(path, "not an MCAP file (bad magic bytes)")
    file_bytes = np.frombuffer(data, np.uint8)
    unpack = struct.unpack_from
    pos, end = len(MCAP_MAGIC), len(data)
    # Writers such as rosbags put schemas and channels only in the summary section: read it
    # first when the file is complete, so batches can be decoded as they fill.
    complete = _read_summary(data, col)
    # (chunk bytes, base offset, direct): direct chunks are uncompressed and addressed in the file.
    chunk: tuple[Any, int, bool] | None = None
    indexed = False

    def finish_chunk() -> None:
        nonlocal chunk
        if chunk is not None and not indexed:
            _scan_records(chunk[0], chunk[1], col, chunk[2])
        chunk = None

    damage = ""
    clean_end = False
    while pos < end:
        if pos + 9 > end:
            damage = "file ends inside a record header"
            break
        op, length = unpack("<BQ", data, pos)
        body = pos + 9
        if body + length > end:
            damage = f"record (opcode 0x{op:02x}) runs past the end of the file"
            if op == _OP_CHUNK:
                finish_chunk()
                _salvage_chunk(data, body, end, col)
            break
        try:
            if op == _OP_CHUNK:
                finish_chunk()
                usize, = unpack("<Q", data, body + 16)
                n, = unpack("<I", data, body + 28)
                compression = data[body + 32: body + 32 + n].decode()
                rlen, = unpack("<Q", data, body + 32 + n)
                rstart = body + 40 + n
                if rstart + rlen > body + length:
                    raise ValueError("chunk records longer than the chunk")
                if usize > _MAX_CHUNK_BYTES:
                    raise ValueError(f"chunk claims {usize} bytes uncompressed (limit {_MAX_CHUNK_BYTES})")
                if compression == "":
                    raw: Any = memoryview(data)[rstart: rstart + rlen]
                    chunk = (raw, rstart, True)
                else:
                    raw = _decompress(path, compression, data[rstart: rstart + rlen], usize)
                    if complete and col.buffered + len(raw) > _BATCH_BYTES:
                        col.flush()
                    chunk = (raw, col.add_buffer(raw), False)
                indexed = False
                _scan_meta(raw, col)
            elif op == _OP_MESSAGE_INDEX:
                cid, n = unpack("<HI", data, body)
                pairs = np.frombuffer(data, "<u8", count=2 * (n // 16), offset=body + 6).reshape(-1, 2)
                if chunk is not None and len(pairs):
                    raw, base, direct = chunk
                    offsets = pairs[:, 1].astype(np.int64)
                    if offsets.max() + _MSG_HEADER > len(raw):
                        raise ValueError("message index points outside its chunk")
                    lengths = _u64_at(file_bytes, base + offsets + 1) if direct else _u64_at(
                        np.frombuffer(raw, np.uint8), offsets + 1)
                    if (offsets + 9 + lengths).max() > len(raw):
                        raise ValueError("message runs past the end of its chunk")
                    col.add_messages(cid, base + offsets + _MSG_HEADER, lengths - 22,
                                     pairs[:, 0].astype(np.int64), direct)
                indexed = indexed or chunk is not None
            else:
                finish_chunk()
                if op == _OP_SCHEMA:
                    _parse_schema(data[body: body + length], col)
                elif op == _OP_CHANNEL:
                    _parse_channel(data[body: body + length], col)
                elif op == _OP_MESSAGE and length >= 22:
                    # An unchunked message: keep its payload in the batch buffer.
                    cid, _, log_time = unpack("<HIQ", data, body)
                    base = col.add_buffer(data[body + 22: body + length])
                    col.add_messages(cid, np.array([base], np.int64), np.array([length - 22], np.int64),
                                     np.array([log_time], np.int64))
                elif op == _OP_FOOTER:
                    clean_end = True
                    break
        except BagFormatError:
            raise
        except Exception as exc:  # noqa: BLE001 - zstd/lz4/struct raise many types on bad bytes
            damage = f"unreadable record (opcode 0x{op:02x}: {exc})"
            chunk = None
            break
        pos = body + length
    finish_chunk()
    if damage or not clean_end:
        reason = damage or "file ends without an MCAP footer"
        if strict:
            raise BagTruncatedError(path, f"damaged at byte {pos}: {reason}")
        warnings.append(f"{path.name}: truncated or damaged at byte {pos} of {end} ({reason}); "
                        "kept every message before it")


def _scan_records(data: Any, base: int, col: _Collector, direct: bool = False) -> None:
    """Walk the records of a decompressed chunk one by one (a chunk without message index)."""
    pos, end = 0, len(data)
    per_channel: dict[int, tuple[list[int], list[int], list[int]]] = {}
    unpack = struct.unpack_from
    while pos + 9 <= end:
        op, length = unpack("<BQ", data, pos)
        body = pos + 9
        if body + length > end:
            break
        if op == _OP_MESSAGE and length >= 22:
            cid, _, log_time = unpack("<HIQ", data, body)
            lists = per_channel.setdefault(cid, ([], [], []))
            lists[0].append(base + body + 22)
            lists[1].append(length - 22)
            lists[2].append(log_time)
        elif op == _OP_SCHEMA:
            _parse_schema(data[body: body + length], col)
        elif op == _OP_CHANNEL:
            _parse_channel(data[body: body + length], col)
        pos = body + length
    for cid, (starts, sizes, times) in per_channel.items():
        col.add_messages(cid, np.asarray(starts, np.int64), np.asarray(sizes, np.int64),
                         np.asarray(times, np.int64), direct)


def _parse_schema(body: Any, col: _Collector) -> None:
    body = bytes(body)
    sid, n = struct.unpack_from("<HI", body, 0)
    name = body[6: 6 + n].decode()
    pos = 6 + n
    (n,) = struct.unpack_from("<I", body, pos)
    encoding = body[pos + 4: pos + 4 + n].decode()
    pos += 4 + n
    (n,) = struct.unpack_from("<I", body, pos)
    col.schema(sid, name, encoding, body[pos + 4: pos + 4 + n])


def _parse_channel(body: Any, col: _Collector) -> None:
    body = bytes(body)
    cid, sid, n = struct.unpack_from("<HHI", body, 0)
    col.channel(cid, body[8: 8 + n].decode(), sid)


def _salvage_chunk(data: Any, body: int, end: int, col: _Collector) -> None:
    """Keep the complete messages at the start of a chunk cut off by the end of the file."""
    try:
        n, = struct.unpack_from("<I", data, body + 28)
        compression = bytes(data[body + 32: body + 32 + n]).decode()
        rstart = body + 40 + n
        if rstart >= end:
            return
        part = bytes(data[rstart:end])
        if compression == "zstd":
            import zstandard

            part = zstandard.ZstdDecompressor().decompressobj().decompress(part)
        elif compression == "lz4":
            import lz4.frame

            part = lz4.frame.LZ4FrameDecompressor().decompress(part)
        elif compression != "":
            return
    except Exception:  # noqa: BLE001 - a damaged header or stream: nothing to salvage
        return
    _scan_records(part, col.add_buffer(part), col)


def _read_summary(data: Any, col: _Collector) -> bool:
    """Read schemas and channels from the summary section; False when it is absent or damaged
    (the data section is then the only source)."""
    try:
        return _parse_summary(data, col)
    except (struct.error, UnicodeDecodeError, ValueError):
        return False


def _parse_summary(data: Any, col: _Collector) -> bool:
    footer_at = len(data) - len(MCAP_MAGIC) - 29
    if footer_at < len(MCAP_MAGIC) or data[-len(MCAP_MAGIC):] != MCAP_MAGIC or data[footer_at] != _OP_FOOTER:
        return False
    summary_start, = struct.unpack_from("<Q", data, footer_at + 9)
    if summary_start == 0:
        return True
    pos = summary_start
    while len(MCAP_MAGIC) <= pos < footer_at:
        op, length = struct.unpack_from("<BQ", data, pos)
        body = pos + 9
        if body + length > footer_at:
            return False
        if op == _OP_SCHEMA:
            _parse_schema(data[body: body + length], col)
        elif op == _OP_CHANNEL:
            _parse_channel(data[body: body + length], col)
        pos = body + length
    return True


def _scan_meta(data: Any, col: _Collector) -> None:
    pos, end = 0, len(data)
    while pos + 9 <= end:
        op, length = struct.unpack_from("<BQ", data, pos)
        body = pos + 9
        if body + length > end:
            return
        if op == _OP_SCHEMA:
            _parse_schema(data[body: body + length], col)
        elif op == _OP_CHANNEL:
            _parse_channel(data[body: body + length], col)
        elif op == _OP_MESSAGE:
            return  # rosbags and rosbag2 write schemas/channels before the first message
        pos = body + length


def _u64_at(buf: npt.NDArray[np.uint8], offsets: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    rows = np.lib.stride_tricks.sliding_window_view(buf, 8)[offsets]
    return np.ascontiguousarray(rows).view("<u8")[:, 0].astype(np.int64)


# --------------------------------------------------------------------------------------------
# sqlite3 (rosbag2 default storage before Iron)
# --------------------------------------------------------------------------------------------
def _read_sqlite(path: Path, col: _Collector, warnings: list[str], strict: bool) -> None:
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    except sqlite3.Error as exc:
        raise BagFormatError(path, f"cannot open sqlite3 storage ({exc})") from None
    try:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"topics", "messages"} <= tables:
            raise BagFormatError(path, "sqlite3 file without rosbag2 'topics' and 'messages' tables")
        definitions: dict[str, str] = {}
        if "message_definitions" in tables:
            definitions = {typ: text for typ, enc, text in con.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions")
                if enc == "ros2msg"}
        for tid, name, typ in con.execute("SELECT id, name, type FROM topics"):
            col.schema(tid, typ, "ros2msg", definitions.get(typ, "").encode())
            col.channel(tid, name, tid)
        blobs: list[bytes] = []
        ids: list[int] = []
        times: list[int] = []
        bad_rows = 0
        try:
            for tid, stamp, data in con.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id"):
                # a damaged page can surface as NULLs or values of the wrong type: skip the row
                if not (isinstance(tid, int) and isinstance(stamp, int) and isinstance(data, bytes)):
                    bad_rows += 1
                    continue
                ids.append(tid)
                times.append(stamp)
                blobs.append(data)
            if bad_rows:
                if strict:
                    raise BagTruncatedError(path, f"{bad_rows} damaged message rows")
                warnings.append(f"{path.name}: skipped {bad_rows} damaged message rows")
        except sqlite3.DatabaseError as exc:
            if strict:
                raise BagTruncatedError(path, f"damaged after {len(blobs)} messages: {exc}") from None
            warnings.append(f"{path.name}: storage damaged after {len(blobs)} messages ({exc}); kept those")
    except sqlite3.DatabaseError as exc:
        raise BagFormatError(path, f"not a readable rosbag2 sqlite3 file ({exc})") from None
    finally:
        con.close()
    lengths = np.fromiter((len(b) for b in blobs), np.int64, len(blobs))
    base = col.add_buffer(b"".join(blobs))
    starts = base + np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if len(blobs) else lengths
    id_arr = np.asarray(ids, np.int64)
    time_arr = np.asarray(times, np.int64)
    for tid in np.unique(id_arr):
        sel = id_arr == tid
        col.add_messages(int(tid), starts[sel], lengths[sel], time_arr[sel])


# --------------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------------
def storage_files(path: str | Path) -> list[Path]:
    """The storage files of a bag: the file itself, or those listed in a folder's metadata."""
    path = Path(path)
    if not path.exists():
        raise BagNotFoundError(path, "no such file or folder")
    if path.is_file():
        return [path]
    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise BagMetadataError(path, "folder has no metadata.yaml (not a rosbag2 bag)")
    try:
        doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise BagMetadataError(meta, "unreadable rosbag2 metadata (not UTF-8 text)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise BagMetadataError(meta, f"unreadable rosbag2 metadata (not valid YAML{where})") from None
    # A rosbag2 metadata file is a mapping {rosbag2_bagfile_information: {relative_file_paths: [...]}};
    # anything else is named by the key that is missing, not by the Python error it would raise.
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    paths = info.get("relative_file_paths") if isinstance(info, dict) else None
    if not isinstance(paths, list):
        raise BagMetadataError(
            meta,
            "unreadable rosbag2 metadata (no rosbag2_bagfile_information.relative_file_paths list)",
        )
    files = [path / str(p) for p in paths]
    if not files:
        raise BagMetadataError(meta, "metadata lists no storage files")
    missing = [str(p.name) for p in files if not p.is_file()]
    if missing:
        raise BagMetadataError(meta, f"storage file(s) listed in metadata are missing: {', '.join(missing)}")
    return files


@dataclass
class RawMessages:
    """Serialised messages of a bag in log-time order (what a replay publishes).

    Attributes:
        log_time_ns: (N,) recording times, ns, non-decreasing.
        topic_index: (N,) index into ``topics`` of each message.
        topics: (topic, msgtype) pairs.
        payloads: N CDR payloads as ``bytes``.
    """

    log_time_ns: npt.NDArray[np.int64]
    topic_index: npt.NDArray[np.int64]
    topics: list[tuple[str, str]]
    payloads: list[bytes]
    warnings: list[str] = field(default_factory=list)


def _read_files(path: Path, col: _Collector, strict: bool = False) -> list[str]:
    """Feed every storage file of the bag at ``path`` to ``col``; returns the warnings."""
    files = storage_files(path)
    col.listed = _metadata_topics(path) if path.is_dir() else []
    warnings: list[str] = []
    for file in files:
        try:
            with file.open("rb") as fh:
                head = fh.read(16)
        except OSError as exc:
            raise BagFormatError(file, f"cannot read ({exc.strerror})") from None
        if head.startswith(MCAP_MAGIC):
            _read_mcap(file, col, warnings, strict)
        elif head.startswith(SQLITE_MAGIC):
            _read_sqlite(file, col, warnings, strict)
        elif not head:
            raise BagFormatError(file, "file is empty (0 bytes)")
        else:
            raise BagFormatError(file, "neither an MCAP nor a rosbag2 sqlite3 file (unrecognised bytes)")
    return warnings


def read_raw(path: str | Path, topics: Iterable[str] | None = None) -> RawMessages:
    """Every message of a bag (or of ``topics``) as serialised bytes, in log-time order.

    Raises the same errors as :func:`read_bag`.
    """
    path = Path(path)
    wanted = set(topics) if topics is not None else None
    col = _Collector(path, wanted, raw_payloads=True)
    warnings = _read_files(path, col)
    col.flush()
    names = sorted(col.payloads)
    times_parts, index_parts, payloads = [], [], []
    for i, topic in enumerate(names):
        for times, data in col.payloads[topic]:
            times_parts.append(times)
            index_parts.append(np.full(len(times), i, np.int64))
            payloads.extend(data)
    if not payloads:
        raise EmptyBagError(path, "bag holds no messages" + (f" on {', '.join(sorted(wanted))}" if wanted else ""))
    times = np.concatenate(times_parts)
    order = np.argsort(times, kind="stable")
    return RawMessages(times[order], np.concatenate(index_parts)[order],
                       [(t, col.types[t]) for t in names], [payloads[k] for k in order.tolist()], warnings)


def _metadata_topics(path: Path) -> list[tuple[str, str]]:
    """(topic, type) in the order metadata.yaml lists them (already validated readable)."""
    info = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    out = []
    for item in info.get("topics_with_message_count") or []:
        meta = item.get("topic_metadata", {})
        out.append((str(meta.get("name", "")), str(meta.get("type", ""))))
    return out


def topic_types(path: str | Path) -> dict[str, str]:
    """Topic name to message type of a bag, without reading its messages.

    From ``metadata.yaml`` for a rosbag2 folder, from the summary section for a single ``.mcap`` file
    (empty when the file has none or cannot be read: nothing is raised).
    """
    path = Path(path)
    try:
        if path.is_dir():
            return {t: m for t, m in _metadata_topics(path) if t}
        col = _Collector(path, None)
        with path.open("rb") as fh:
            mapped = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            if mapped[:len(MCAP_MAGIC)] == MCAP_MAGIC:
                _read_summary(mapped, col)
        finally:
            mapped.close()
        return col.available()
    except (OSError, ValueError, KeyError, TypeError, AttributeError, yaml.YAMLError):
        return {}


def read_bag(path: str | Path, topics: Iterable[str] | None = None, strict: bool = False) -> Bag:
    """Read every message (or those of ``topics``) of a bag into :class:`TopicData` columns.

    Args:
        path: rosbag2 folder (mcap or sqlite3 storage) or a single ``.mcap`` file.
        topics: topic names to decode (others are skipped); None for all.
        strict: raise :class:`BagTruncatedError` on a damaged file instead of keeping what
            was readable and adding a warning.

    Raises:
        BagNotFoundError, BagMetadataError, BagFormatError, EmptyBagError,
        MessageDecodeError (and BagTruncatedError when ``strict``).
    """
    path = Path(path)
    wanted = set(topics) if topics is not None else None
    col = _Collector(path, wanted)
    warnings = _read_files(path, col, strict)
    result = col.result()
    if not any(len(t) for t in result.values()):
        raise EmptyBagError(path, "bag holds no messages" + (f" on {', '.join(sorted(wanted))}" if wanted else ""),
                            col.available())
    return Bag(path, result, warnings, col.n_fallback, col.available())
