"""A vectorised MCAP writer for rosbag2 folders.

rosbags' writer builds every message record in Python (about 10 µs a message here), which made
writing a one-hour session or its results bag take minutes. Here the records of a topic are laid
out as one numpy structured array per chunk (opcode, length, channel, sequence, log and publish
time, payload) and the message indexes are numpy arrays too, so writing costs a few memory copies
and zstd. The file is cut into consecutive time windows, with one chunk per topic per window (chunks
of one window overlap in time, which MCAP allows: readers order messages through the indexes).

The file follows the MCAP specification (https://mcap.dev/spec): header, schemas and channels at
the start of the data section (so a truncated file still says what it holds), chunks each
followed by their message indexes, data end, then a summary (schemas, channels, statistics,
chunk indexes) with summary offsets and the footer. CRC fields are 0 ("not computed"), which the
specification allows.
"""

from __future__ import annotations

import struct
import threading
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import BinaryIO

import numpy as np
import numpy.typing as npt
import yaml

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS = 0x06, 0x07, 0x08, 0x0B
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F
CHUNK_BYTES = 1 << 20
COMPRESS_LEVEL = -1
"""zstd level of the chunks: the fast level -1 compresses these CDR rows ~1.5x faster than level 1 to a
file 4 % larger (an hour's results bag: 0.92 against 1.38 CPU s, 586 against 565 MB; level -3: 0.72 s and
627 MB), level 1 ~1.6x faster than 3 to the same size."""
COMPRESS_THREADS = 2


LAZY_BLOCK_BYTES = 2 << 20
"""CDR bytes a :class:`LazyRows` encodes at a time (its memory, per topic; the columns it is encoded
from take a few times that while a block is made: 8 MB blocks raised the peak memory of writing an
hour's results bag by ~240 MB, 2 MB blocks by ~100 MB, at the same speed)."""


class LazyRows:
    """``n`` fixed-size CDR rows encoded on demand, block by block, for consecutive row ranges.

    ``encode(i0, i1)`` returns the ``(i1 - i0, size)`` rows ``i0:i1``. :func:`write_mcap` asks for the
    rows of each time window in order, so only one block (about :data:`LAZY_BLOCK_BYTES`) of a topic is
    held at a time instead of the whole topic (an hour of odometry is ~0.5 GB of CDR).
    """

    def __init__(self, n: int, encode: Callable[[int, int], npt.NDArray[np.uint8]]) -> None:
        self.n = n
        self.encode = encode
        first = encode(0, min(n, 1))
        self.row_bytes = int(first.shape[1])
        self.block_rows = max(1, LAZY_BLOCK_BYTES // max(self.row_bytes, 1))
        self.lo, self.block = 0, first

    def __len__(self) -> int:
        return self.n

    def rows(self, i0: int, i1: int) -> npt.NDArray[np.uint8]:
        """Rows ``i0:i1``; ``i0`` must not go back before the previous call's start."""
        if i0 < self.lo or i1 > self.lo + len(self.block):
            hi = min(self.n, max(i1, i0 + self.block_rows))
            self.lo, self.block = i0, self.encode(i0, hi)
        return self.block[i0 - self.lo : i1 - self.lo]


@dataclass
class Channel:
    """One topic to write: its payloads (``(N, size)`` CDR rows, :class:`LazyRows` or N ``bytes``) and
    log times."""

    topic: str
    msgtype: str
    msgdef: str
    rihs01: str
    log_time_ns: npt.NDArray[np.int64]
    payloads: npt.NDArray[np.uint8] | LazyRows | Sequence[bytes]


def _string(text: str) -> bytes:
    data = text.encode("utf-8")
    return struct.pack("<I", len(data)) + data


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def _message_records(channel_id: int, times: npt.NDArray[np.int64], rows: npt.NDArray[np.uint8],
                     first_sequence: int) -> bytes:
    """Message records for fixed-size ``rows`` in one buffer (packed structured array)."""
    n, size = rows.shape
    dtype = np.dtype([("op", "u1"), ("len", "<u8"), ("channel", "<u2"), ("seq", "<u4"), ("log", "<u8"),
                      ("pub", "<u8"), ("data", "u1", (size,))])  # packed: no padding, as MCAP lays it out
    rec = np.empty(n, dtype)
    rec["op"] = OP_MESSAGE
    rec["len"] = 22 + size
    rec["channel"] = channel_id
    rec["seq"] = np.arange(first_sequence, first_sequence + n, dtype=np.uint32)
    rec["log"] = times
    rec["pub"] = times
    rec["data"] = rows
    return rec.tobytes()


def _variable_records(channel_id: int, times: npt.NDArray[np.int64], payloads: Sequence[bytes],
                      first_sequence: int) -> tuple[bytes, npt.NDArray[np.int64]]:
    """Message records for payloads of different sizes; returns the bytes and record offsets."""
    parts = []
    offsets = np.zeros(len(payloads), np.int64)
    pos = 0
    for k, (stamp, data) in enumerate(zip(times.tolist(), payloads, strict=True)):
        head = struct.pack("<BQHIQQ", OP_MESSAGE, 22 + len(data), channel_id, first_sequence + k, stamp, stamp)
        parts.append(head)
        parts.append(data)
        offsets[k] = pos
        pos += len(head) + len(data)
    return b"".join(parts), offsets


class _ChunkedFile:
    """Writes records and keeps what the summary needs."""

    def __init__(self, fh: BinaryIO, compress: bool) -> None:
        self.fh = fh
        self.compress = compress
        self.chunk_indexes: list[bytes] = []
        self.pos = 0
        self._local = threading.local()  # one compressor per thread (a compressor is not thread-safe)

    def compressed(self, records: bytes) -> bytes:
        """The chunk body as stored: zstd-compressed (releases the GIL: runs on worker threads)."""
        if not self.compress:
            return records
        compressor = getattr(self._local, "compressor", None)
        if compressor is None:
            import zstandard

            compressor = self._local.compressor = zstandard.ZstdCompressor(level=COMPRESS_LEVEL)
        return compressor.compress(records)  # type: ignore[no-any-return]

    def write(self, data: bytes) -> None:
        self.fh.write(data)
        self.pos += len(data)

    def chunk(self, channel_id: int, records: bytes, offsets: npt.NDArray[np.int64],
              times: npt.NDArray[np.int64], data: bytes) -> None:
        """Write one chunk (``data``: :meth:`compressed` ``records``) and its message index; ``times`` in
        order."""
        start_t, end_t = int(times[0]), int(times[-1])
        compression = "zstd" if self.compress else ""
        body = (struct.pack("<QQQI", start_t, end_t, len(records), 0) + _string(compression)
                + struct.pack("<Q", len(data)) + data)
        chunk_start = self.pos
        self.write(_record(OP_CHUNK, body))
        chunk_length = self.pos - chunk_start
        pairs = np.empty((len(times), 2), "<u8")
        pairs[:, 0] = times
        pairs[:, 1] = offsets
        index_start = self.pos
        self.write(_record(OP_MESSAGE_INDEX, struct.pack("<HI", channel_id, pairs.nbytes) + pairs.tobytes()))
        offsets_map = struct.pack("<HQ", channel_id, index_start)
        self.chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            "<QQQQ", start_t, end_t, chunk_start, chunk_length) + struct.pack("<I", len(offsets_map)) + offsets_map
            + struct.pack("<Q", self.pos - index_start) + _string(compression)
            + struct.pack("<QQ", len(data), len(records))))


def _write_chunk(out: _ChunkedFile, channel_id: int, records: bytes, offsets: npt.NDArray[np.int64],
                 times: npt.NDArray[np.int64], compressed: Future[bytes]) -> None:
    """:meth:`_ChunkedFile.chunk` once the chunk's compression is done (run on the writer thread)."""
    out.chunk(channel_id, records, offsets, times, compressed.result())


def write_mcap(path: Path, channels: Sequence[Channel], compress: bool = True) -> None:
    """Write ``channels`` to a new MCAP file at ``path`` (profile ``ros2``, ``cdr`` encoding)."""
    with path.open("xb") as fh:
        out = _ChunkedFile(fh, compress)
        out.write(MAGIC)
        out.write(_record(OP_HEADER, _string("ros2") + _string(f"suspension_analysis (mcap {version('mcap')})")))
        schemas = b"".join(_record(OP_SCHEMA, struct.pack("<H", cid) + _string(ch.msgtype) + _string("ros2msg")
                                   + _string(ch.msgdef)) for cid, ch in enumerate(channels, start=1))
        topics = b"".join(_record(OP_CHANNEL, struct.pack("<HH", cid, cid) + _string(ch.topic) + _string("cdr")
                                  + struct.pack("<I", 0)) for cid, ch in enumerate(channels, start=1))
        out.write(schemas + topics)
        prepared = []
        total_bytes = 0
        for ch in channels:
            times = np.asarray(ch.log_time_ns, np.int64)
            in_order = len(times) < 2 or bool(np.all(times[1:] >= times[:-1]))
            # reorder (a copy of every payload) only when the stamps are not already in order
            order = np.arange(len(times)) if in_order else np.argsort(times, kind="stable")
            payloads: npt.NDArray[np.uint8] | LazyRows | Sequence[bytes]
            if isinstance(ch.payloads, LazyRows):
                # encoded window by window below; out-of-order stamps need the whole topic to reorder
                payloads = ch.payloads if in_order else ch.payloads.rows(0, len(times))[order]
                total_bytes += len(times) * (31 + ch.payloads.row_bytes)
            elif isinstance(ch.payloads, np.ndarray):
                payloads = ch.payloads if in_order else ch.payloads[order]
                total_bytes += len(times) * (31 + ch.payloads.shape[1])
            else:
                payloads = ch.payloads if in_order else [ch.payloads[k] for k in order.tolist()]
                total_bytes += sum(31 + len(p) for p in payloads)
            prepared.append((times if in_order else times[order], payloads))
        counts = [len(t) for t, _ in prepared]
        # Chunks cover consecutive time windows (one chunk per topic per window, about CHUNK_BYTES
        # per window in all), so the file is in time order as a recorder writes it, and a
        # truncated file keeps a time prefix of every topic.
        stamps = [t for t, _ in prepared if len(t)]
        t_lo = min(int(t[0]) for t in stamps) if stamps else 0
        t_hi = max(int(t[-1]) for t in stamps) if stamps else 0
        windows = max(1, -(-total_bytes // CHUNK_BYTES))
        # integer edges: float64 cannot hold nanosecond epoch stamps exactly
        edges = t_lo + (np.arange(windows + 1, dtype=np.int64) * (t_hi + 1 - t_lo)) // windows
        bounds = [np.searchsorted(t, edges) for t, _ in prepared]
        # Chunks are compressed on COMPRESS_THREADS threads while the next ones are laid out, and
        # written in order by one more thread (the write calls release the GIL: the laying out goes on
        # meanwhile); a few chunks (~1 MB) are in flight at a time.
        with ThreadPoolExecutor(COMPRESS_THREADS) as pool, ThreadPoolExecutor(1) as writer:
            pending: deque[Future[None]] = deque()
            for w in range(windows):
                for cid, ((times, payloads), cuts) in enumerate(zip(prepared, bounds, strict=True), start=1):
                    a, b = int(cuts[w]), int(cuts[w + 1])
                    if b <= a:
                        continue
                    if isinstance(payloads, (np.ndarray, LazyRows)):
                        rows = payloads.rows(a, b) if isinstance(payloads, LazyRows) else payloads[a:b]
                        records = _message_records(cid, times[a:b], rows, a)
                        offsets = np.arange(b - a, dtype=np.int64) * (31 + rows.shape[1])
                    else:
                        records, offsets = _variable_records(cid, times[a:b], payloads[a:b], a)
                    done = pool.submit(out.compressed, records)
                    # one writer thread: the chunks go to the file in the order they are submitted
                    pending.append(writer.submit(_write_chunk, out, cid, records, offsets, times[a:b], done))
                    while len(pending) > 4 * COMPRESS_THREADS:
                        pending.popleft().result()
            while pending:
                pending.popleft().result()
        out.write(_record(OP_DATA_END, struct.pack("<I", 0)))
        # Summary section: schemas and channels again, statistics, chunk indexes, then offsets.
        summary_start = out.pos
        out.write(schemas)
        channels_start = out.pos
        out.write(topics)
        all_times = [np.asarray(ch.log_time_ns, np.int64) for ch in channels if len(ch.log_time_ns)]
        t_min = int(min(t.min() for t in all_times)) if all_times else 0
        t_max = int(max(t.max() for t in all_times)) if all_times else 0
        per_channel = b"".join(struct.pack("<HQ", cid, n) for cid, n in enumerate(counts, start=1))
        stats_start = out.pos
        out.write(_record(OP_STATISTICS, struct.pack("<QHIIII", sum(counts), len(channels), len(channels), 0, 0,
                                                     len(out.chunk_indexes))
                          + struct.pack("<QQ", t_min, t_max) + struct.pack("<I", len(per_channel)) + per_channel))
        index_start = out.pos
        for record in out.chunk_indexes:
            out.write(record)
        offsets_start = out.pos
        groups = [(OP_SCHEMA, summary_start, channels_start - summary_start),
                  (OP_CHANNEL, channels_start, stats_start - channels_start),
                  (OP_STATISTICS, stats_start, index_start - stats_start),
                  (OP_CHUNK_INDEX, index_start, offsets_start - index_start)]
        for op, where, length in groups:
            if length:
                out.write(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, where, length)))
        out.write(_record(OP_FOOTER, struct.pack("<QQI", summary_start, offsets_start, 0)))
        out.write(MAGIC)


def write_rosbag2_metadata(folder: Path, file_name: str, channels: Sequence[Channel]) -> None:
    """``metadata.yaml`` of a rosbag2 (version 9) folder holding one mcap file."""
    stamps = [np.asarray(ch.log_time_ns, np.int64) for ch in channels if len(ch.log_time_ns)]
    start = int(min(t.min() for t in stamps)) if stamps else 0
    end = int(max(t.max() for t in stamps)) if stamps else 0
    total = int(sum(len(ch.log_time_ns) for ch in channels))
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": ch.topic, "type": ch.msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": [], "type_description_hash": ch.rihs01},
             "message_count": len(ch.log_time_ns)} for ch in channels],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": end - start}, "message_count": total}],
        "custom_data": None,
        "ros_distro": "jazzy",
    }
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
