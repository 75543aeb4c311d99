"""Vectorised CDR (ROS 2 serialisation) decoding and encoding of many messages at once.

rosbags deserialises one message at a time in Python (about 120,000 Imu messages per second
here). Sensor messages, though, have a fixed byte layout as long as their strings (the
``header.frame_id``, JointState names) and sequence lengths do not change from one message to
the next. This module computes that layout once from the type definition and one sample message,
groups messages that share it (same size and same "structural" bytes: string and sequence length
prefixes and string contents), and then reads every numeric field of the whole group with one
numpy slice, which runs at several million messages per second. Messages whose layout cannot be
shared fall back to rosbags, one at a time.

Offsets follow XCDR1 as ROS 2 uses it: a 4-byte encapsulation header, then each primitive aligned
to its own size (at most 8) relative to the end of that header; strings are a uint32 length
(including the terminating NUL) followed by the bytes; sequences a uint32 count then the
elements; fixed arrays their elements; nested messages their fields in order.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.typesys.store import Typestore

# rosbags' node kinds in ``Typestore.fielddefs`` (rosbags.interfaces.Nodetype).
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

_PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("u1", 1), "byte": ("u1", 1), "char": ("u1", 1), "uint8": ("u1", 1), "int8": ("i1", 1),
    "uint16": ("<u2", 2), "int16": ("<i2", 2), "uint32": ("<u4", 4), "int32": ("<i4", 4),
    "uint64": ("<u8", 8), "int64": ("<i8", 8), "float32": ("<f4", 4), "float64": ("<f8", 8),
}
CDR_LE_HEADER = b"\x00\x01\x00\x00"


class LayoutError(ValueError):
    """The message cannot be given a shared fixed layout (fall back to per-message decoding)."""


@dataclass(frozen=True)
class Slot:
    """One run of bytes in a serialised message.

    ``kind`` is ``"num"`` (``count`` values of ``dtype`` at ``offset``), ``"str"`` (a uint32
    length at ``offset`` then ``nbytes - 4`` bytes) or ``"count"`` (a sequence's uint32 count).
    Offsets are from the start of the payload, encapsulation header included.
    """

    path: str
    kind: str
    offset: int
    dtype: str
    count: int
    nbytes: int
    is_bool: bool = False


@dataclass(frozen=True)
class Layout:
    """The byte layout shared by a group of messages of one type."""

    msgtype: str
    size: int
    slots: tuple[Slot, ...]

    @property
    def structural(self) -> tuple[Slot, ...]:
        """Slots whose bytes must be identical for two messages to share this layout."""
        return tuple(s for s in self.slots if s.kind != "num")


# A callback the walker asks for a string's bytes or a sequence's count at a payload offset.
ShapeSource = Callable[[str, str, int], "bytes | int"]


def _align(pos: int, size: int) -> int:
    return pos + (-pos) % size


def compute_layout(store: Typestore, msgtype: str, shape: ShapeSource) -> Layout:
    """Walk ``msgtype``'s definition and return every slot's offset.

    ``shape(kind, path, offset)`` supplies the data-dependent parts: for ``kind == "str"`` the
    string's bytes (without NUL), for ``kind == "count"`` a sequence's length. ``offset`` is the
    payload offset where that string or count starts (used when reading a sample message).
    """
    slots: list[Slot] = []
    # pos counts bytes after the 4-byte encapsulation header (alignment origin).
    pos = 0

    def base(path: str, typ: str, count: int) -> None:
        nonlocal pos
        if typ in ("string", "wstring"):
            if typ == "wstring":
                raise LayoutError(f"{msgtype}: wstring fields are not supported by the fast path")
            for i in range(count):
                pos = _align(pos, 4)
                sub = path if count == 1 else f"{path}[{i}]"
                text = shape("str", sub, pos + 4)
                assert isinstance(text, bytes)
                nbytes = 4 + len(text) + 1
                slots.append(Slot(sub, "str", pos + 4, "u1", len(text), nbytes))
                pos += nbytes
            return
        if typ not in _PRIMITIVES:
            raise LayoutError(f"{msgtype}: unknown primitive {typ}")
        dtype, size = _PRIMITIVES[typ]
        if count == 0:
            return
        pos = _align(pos, size)
        slots.append(Slot(path, "num", pos + 4, dtype, count, size * count, is_bool=typ == "bool"))
        pos += size * count

    def walk(typename: str, prefix: str) -> None:
        nonlocal pos
        if typename not in store.fielddefs:
            raise LayoutError(f"type {typename} is not in the type store")
        _, fieldlist = store.fielddefs[typename]
        for name, (node, typed_detail) in fieldlist:
            detail: Any = typed_detail  # a union per node kind in rosbags' stubs
            path = f"{prefix}{name}"
            if node == _BASE:
                base(path, detail[0], 1)
            elif node == _NAME:
                walk(detail, path + ".")
            elif node in (_ARRAY, _SEQUENCE):
                (sub_node, sub_detail), length = detail
                if node == _SEQUENCE:
                    pos = _align(pos, 4)
                    count = shape("count", path, pos + 4)
                    assert isinstance(count, int)
                    slots.append(Slot(path + "#", "count", pos + 4, "<u4", 1, 4))
                    pos += 4
                else:
                    count = int(length)
                if sub_node == _BASE:
                    base(path, sub_detail[0], count)
                elif sub_node == _NAME:
                    for i in range(count):
                        walk(sub_detail, f"{path}[{i}].")
                else:
                    raise LayoutError(f"{msgtype}: nested arrays are not supported by the fast path")
            else:  # pragma: no cover - rosbags has no other node kinds
                raise LayoutError(f"{msgtype}: unknown node kind {node}")

    walk(msgtype, "")
    return Layout(msgtype, pos + 4, tuple(slots))


def layout_from_sample(store: Typestore, msgtype: str, payload: bytes | memoryview) -> Layout:
    """The layout of one serialised message (its strings and counts read from it)."""
    data = bytes(payload)
    if data[:2] != CDR_LE_HEADER[:2]:
        raise LayoutError(f"{msgtype}: not little-endian CDR (header {data[:4]!r})")

    def shape(kind: str, path: str, offset: int) -> bytes | int:
        if offset + 4 > len(data):
            raise LayoutError(f"{msgtype}: message too short at {path}")
        (value,) = struct.unpack_from("<I", data, offset)
        if kind == "count":
            if value > len(data):
                raise LayoutError(f"{msgtype}: impossible sequence length {value} at {path}")
            return int(value)
        if value < 1 or offset + 4 + value > len(data):
            raise LayoutError(f"{msgtype}: impossible string length {value} at {path}")
        return data[offset + 4: offset + 4 + value - 1]

    layout = compute_layout(store, msgtype, shape)
    # XCDR1 may pad the end to a multiple of 4 or 8; anything else means another layout.
    if not 0 <= len(data) - layout.size < 8:
        raise LayoutError(f"{msgtype}: layout gives {layout.size} bytes, message has {len(data)}")
    return Layout(msgtype, len(data), layout.slots)


_SHIFT = 4
"""Bytes put before each payload in gathered rows, so CDR's alignment origin (payload byte 4)
falls on an 8-byte boundary of the row and every float64 is aligned."""


def gather_aligned(buffer: npt.NDArray[np.uint8], starts: npt.NDArray[np.int64], size: int) -> npt.NDArray[np.uint8]:
    """Copy each ``size``-byte payload at ``starts`` into row ``i`` of an ``(N, W)`` array.

    Payload bytes sit at columns ``[_SHIFT, _SHIFT + size)``; ``W`` is ``size + _SHIFT`` rounded up
    to 8, so the rows are whole, aligned records. A sliding-window view of the buffer makes the
    gather one fancy index over N rows (an index of N integers rather than N * W). The bytes
    outside the payload columns belong to neighbouring records and are never read.
    """
    width = _align(size + _SHIFT, 8)
    if len(starts) == 0:
        return np.zeros((0, width), np.uint8)
    if starts.min() < _SHIFT or starts.max() - _SHIFT + width > len(buffer):
        buffer = np.concatenate([np.zeros(_SHIFT, np.uint8), buffer, np.zeros(width, np.uint8)])
        starts = starts + _SHIFT
    windows = np.lib.stride_tricks.sliding_window_view(buffer, width)
    return windows[starts - _SHIFT]


def record_dtype(layout: Layout, shift: int = 0) -> np.dtype[Any]:
    """A numpy structured dtype placing every numeric slot of ``layout`` at its offset + ``shift``."""
    nums = [sl for sl in layout.slots if sl.kind == "num"]
    return np.dtype({
        "names": [sl.path for sl in nums],
        "formats": [np.dtype(sl.dtype) if sl.count == 1 else (np.dtype(sl.dtype), (sl.count,)) for sl in nums],
        "offsets": [sl.offset + shift for sl in nums],
        "itemsize": _align(layout.size + shift, 8),
    })


def decode_group(aligned: npt.NDArray[np.uint8], layout: Layout) -> dict[str, Any]:
    """Decode rows from :func:`gather_aligned` sharing ``layout`` into ``{path: (G,) or (G, k) array}``.

    The aligned records are viewed through a structured dtype: each field is a strided view into
    that one buffer (copying fields one by one would walk the whole buffer once per field).
    Values are little-endian, this machine's order. String slots become one Python ``str`` each
    (identical within a group).
    """
    dtype = record_dtype(layout, _SHIFT)
    records = np.ascontiguousarray(aligned).view(dtype)[:, 0]
    out: dict[str, Any] = {}
    for slot in layout.slots:
        if slot.kind == "num":
            values = records[slot.path]
            # A strided view into ``aligned`` (no per-field copy: one pass over memory in all).
            out[slot.path] = values.astype(bool) if slot.is_bool else values
        elif slot.kind == "str" and len(aligned):
            first = slot.offset + _SHIFT + 4
            out[slot.path] = aligned[0, first: first + slot.count].tobytes().decode(
                "utf-8", errors="replace")
    return out


def structural_key(rows: npt.NDArray[np.uint8], layout: Layout) -> npt.NDArray[np.uint8]:
    """The bytes that must match for rows to share ``layout``, as an ``(N, k)`` array."""
    parts = [rows[:, s.offset: s.offset + s.nbytes] for s in layout.structural]
    if not parts:
        return np.zeros((len(rows), 0), np.uint8)
    return np.concatenate(parts, axis=1)


def encode_rows(store: Typestore, msgtype: str, n: int, values: Mapping[str, Any]) -> npt.NDArray[np.uint8]:
    """Serialise ``n`` messages of ``msgtype`` from column arrays into ``(n, size)`` CDR rows.

    ``values`` maps leaf paths (``"header.stamp.sec"``, ``"angular_velocity.x"``,
    ``"position"``) to an ``(n,)`` / ``(n, count)`` array or a scalar; strings map to one ``str``
    (or a list of ``str`` for a sequence of strings) shared by all messages; sequence lengths come
    from the arrays' second dimension. Missing numeric paths are zero.
    """
    def shape(kind: str, path: str, offset: int) -> bytes | int:
        if kind == "count":
            value = values.get(path)
            if value is None:
                return 0
            if isinstance(value, (list, tuple)) and (not value or isinstance(value[0], str)):
                return len(value)
            arr = np.asarray(value)
            if arr.ndim == 2:
                return int(arr.shape[1])
            # one value per message, or one sequence shared by every message
            return 1 if arr.ndim == 0 or len(arr) == n else int(arr.shape[0])
        base_path, _, index = path.partition("[")
        text = values.get(path, values.get(base_path, ""))
        if isinstance(text, (list, tuple)):
            text = text[int(index.rstrip("]"))] if index else text[0]
        return str(text).encode("utf-8")

    layout = compute_layout(store, msgtype, shape)
    rows = np.zeros((n, layout.size), np.uint8)
    rows[:, :4] = np.frombuffer(CDR_LE_HEADER, np.uint8)
    for slot in layout.slots:
        if slot.kind == "num":
            value = values.get(slot.path)
            if value is None:
                continue
            arr = np.asarray(value, dtype=np.dtype(slot.dtype))
            if arr.ndim == 1 and slot.count == 1 and len(arr) == n:
                arr = arr[:, None]
            arr = np.broadcast_to(arr, (n, slot.count))
            rows[:, slot.offset: slot.offset + slot.nbytes] = np.ascontiguousarray(arr).view(np.uint8).reshape(
                n, slot.nbytes)
        elif slot.kind == "str":
            text_len = slot.count + 1
            head = struct.pack("<I", text_len)
            base_path, _, index = slot.path.partition("[")
            text = values.get(slot.path, values.get(base_path, ""))
            if isinstance(text, (list, tuple)):
                text = text[int(index.rstrip("]"))] if index else text[0]
            raw = head + str(text).encode("utf-8") + b"\x00"
            rows[:, slot.offset: slot.offset + slot.nbytes] = np.frombuffer(raw, np.uint8)
        else:  # sequence count
            seq = slot.path[:-1]
            count = shape("count", seq, slot.offset)
            rows[:, slot.offset: slot.offset + 4] = np.frombuffer(struct.pack("<I", int(count)), np.uint8)
    return rows


def group_and_decode(
    store: Typestore,
    msgtype: str,
    buffer: npt.NDArray[np.uint8],
    starts: npt.NDArray[np.int64],
    sizes: npt.NDArray[np.int64],
    fallback: Callable[[bytes], dict[str, Any]] | None = None,
) -> tuple[list[tuple[npt.NDArray[np.int64], dict[str, Any]]], int]:
    """Decode every message ``buffer[starts[i]: starts[i] + sizes[i]]`` of one type.

    Returns ``(groups, n_fallback)``: a list of ``(indices, columns)`` where ``indices`` are the
    positions in ``starts`` the columns belong to, and how many messages needed the slow path.
    """
    groups: list[tuple[npt.NDArray[np.int64], dict[str, Any]]] = []
    n_fallback = 0
    for size in np.unique(sizes):
        pending = np.flatnonzero(sizes == size)
        aligned_all = gather_aligned(buffer, starts[pending], int(size))
        while len(pending):
            rows_all = aligned_all[:, _SHIFT: _SHIFT + int(size)]
            sample = rows_all[0].tobytes()
            try:
                layout = layout_from_sample(store, msgtype, sample)
            except LayoutError:
                if fallback is None:
                    raise
                groups.append((pending[:1], _columns_from_objects([fallback(sample)])))
                n_fallback += 1
                pending, aligned_all = pending[1:], aligned_all[1:]
                continue
            key = structural_key(rows_all, layout)
            same = np.all(key == key[0], axis=1) if key.shape[1] else np.ones(len(key), bool)
            if same.all():
                groups.append((pending, decode_group(aligned_all, layout)))
                break
            groups.append((pending[same], decode_group(aligned_all[same], layout)))
            pending, aligned_all = pending[~same], aligned_all[~same]
    return groups, n_fallback


def _columns_from_objects(columns: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Turn per-message dicts of scalars/lists into one-row column arrays."""
    rows = list(columns)
    out: dict[str, Any] = {}
    for key in rows[0]:
        value = rows[0][key]
        out[key] = value if isinstance(value, str) else np.asarray([r[key] for r in rows])
    return out


def flatten_message(msg: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten a rosbags message object into the same leaf paths :func:`decode_group` produces."""
    out: dict[str, Any] = {}
    for name in getattr(msg, "__dataclass_fields__", {}):
        if name == "__msgtype__":
            continue
        value = getattr(msg, name)
        path = f"{prefix}{name}"
        if hasattr(value, "__dataclass_fields__"):
            out.update(flatten_message(value, path + "."))
        elif isinstance(value, np.ndarray):
            out[path] = value
        elif isinstance(value, list) and value and hasattr(value[0], "__dataclass_fields__"):
            for i, item in enumerate(value):
                out.update(flatten_message(item, f"{path}[{i}]."))
        elif isinstance(value, list) and value and isinstance(value[0], str):
            for i, item in enumerate(value):
                out[f"{path}[{i}]"] = item
        else:
            out[path] = value
    return out
