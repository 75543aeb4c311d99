"""Read and write the few serialised (CDR) messages of the 1 kHz live path directly.

rclpy's conversion of a received message into Python objects costs 25-70 us (``Odometry`` 68 us,
``Imu`` 45 us) and building one to publish 10-15 us; at 1 kHz on three topics per node that is most
of a core. These helpers read the needed fields straight from the raw bytes (``raw=True``
subscriptions) and fill preallocated byte templates to publish (``Publisher.publish(bytes)``).

Layout (XCDR1, what rmw_fastrtps sends): a 4-byte encapsulation header (byte 1 is 1 for little
endian), then the fields, each aligned to its size relative to the end of that header. Only little
endian is parsed here; anything else (or a truncated buffer) raises :class:`CdrError`, which the
nodes count as a bad message. Tests check every layout against ``rclpy.serialization``.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
from numpy.typing import NDArray

from suspension_analysis.errors import SuspensionAnalysisError

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_D3 = struct.Struct("<3d")
_D4 = struct.Struct("<4d")
_D6 = struct.Struct("<6d")


class CdrError(SuspensionAnalysisError):
    """A serialised message that is truncated, big endian or otherwise not what its type says."""


def _align(pos: int, n: int) -> int:
    return 4 + ((pos - 4 + n - 1) & -n)


def header(raw: bytes) -> tuple[int, int]:
    """``(stamp_ns, offset)`` of a message starting with ``std_msgs/Header``; ``offset`` is just past the
    frame_id string."""
    if len(raw) < 16 or raw[1] != 1:
        raise CdrError("not a little-endian CDR message with a header")
    sec, nsec = _STAMP.unpack_from(raw, 4)
    (n,) = _U32.unpack_from(raw, 12)
    end = 16 + n
    if end > len(raw):
        raise CdrError("truncated frame_id")
    return sec * 1_000_000_000 + nsec, end


def _need(raw: bytes, end: int) -> None:
    if end > len(raw):
        raise CdrError("truncated message")


def imu(raw: bytes) -> tuple[int, tuple[float, float, float], tuple[float, float, float]]:
    """``sensor_msgs/Imu``: (stamp ns, angular velocity (3,) rad/s, linear acceleration (3,) m/s^2)."""
    ns, pos = header(raw)
    base = _align(pos, 8)  # orientation (4 d), its covariance (9 d), angular_velocity, ...
    _need(raw, base + 224)
    return ns, _D3.unpack_from(raw, base + 104), _D3.unpack_from(raw, base + 200)


def odometry(raw: bytes) -> tuple[int, tuple[float, float, float, float], tuple[float, ...]]:
    """``nav_msgs/Odometry``: (stamp ns, orientation xyzw, twist linear + angular (6,))."""
    ns, pos = header(raw)
    pos = _align(pos, 4)
    _need(raw, pos + 4)
    (n,) = _U32.unpack_from(raw, pos)
    base = _align(pos + 4 + n, 8)  # pose.position (3 d), orientation (4 d), covariance (36 d), twist
    _need(raw, base + 392)
    return ns, _D4.unpack_from(raw, base + 24), _D6.unpack_from(raw, base + 344)


class JointStateReader:
    """``sensor_msgs/JointState`` positions in a fixed name order (NaN for a name not present).

    The name block of a driver's messages hardly ever changes: its bytes are compared with the previous
    message's and the name -> index map reused, so a message costs one bytes comparison and one unpack.
    """

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self._key = b""
        self._index: list[int] = []  # per wanted name: index into position, or -1
        self._count = 0

    def __call__(self, raw: bytes) -> tuple[int, list[float]]:
        ns, pos = header(raw)
        pos = _align(pos, 4)
        _need(raw, pos + 4)
        (count,) = _U32.unpack_from(raw, pos)
        start, p = pos, pos + 4
        if count > 10_000:
            raise CdrError("implausible JointState name count")
        if self._key and raw.startswith(self._key, start):
            p = start + len(self._key)  # the same count and name strings, byte for byte: the same map
        else:
            # Skip the names (each: align 4, uint32 length incl. the NUL, bytes).
            offs = []
            for _ in range(count):
                p = _align(p, 4)
                _need(raw, p + 4)
                (n,) = _U32.unpack_from(raw, p)
                offs.append((p + 4, p + 3 + n))
                p += 4 + n
            _need(raw, p)
            names = [raw[a:b].decode("utf-8", "replace") for a, b in offs]
            self._key = raw[start:p]
            self._count = count
            self._index = [names.index(c) if c in names else -1 for c in self.names]
        p = _align(p, 4)
        _need(raw, p + 4)
        (npos,) = _U32.unpack_from(raw, p)
        if npos > 10_000:
            raise CdrError("implausible JointState position count")
        p = _align(p + 4, 8) if npos else p + 4
        _need(raw, p + 8 * npos)
        values = struct.unpack_from(f"<{npos}d", raw, p)
        nan = float("nan")
        return ns, [values[i] if 0 <= i < npos else nan for i in self._index]


class Template:
    """A serialised message of fixed layout, refilled per publish: stamp and a float64 view of its body.

    Args:
        sample: a message of the type with the frame ids (strings) it will always carry; every other
            field is overwritten by the caller through :attr:`body` (a float64 view starting at the
            first 8-aligned byte after the header, or after ``skip_string`` more strings).
    """

    def __init__(self, sample: Any, skip_strings: int = 0) -> None:
        from rclpy.serialization import serialize_message

        self.buf = bytearray(serialize_message(sample))
        if self.buf[1] != 1:
            raise CdrError("this host serialises big endian; the raw path assumes little endian")
        _, pos = header(bytes(self.buf))
        for _ in range(skip_strings):
            pos = _align(pos, 4)
            (n,) = _U32.unpack_from(self.buf, pos)
            pos += 4 + n
        self.base = _align(pos, 8)
        self.body: NDArray[np.float64] = np.frombuffer(
            self.buf, dtype="<f8", count=(len(self.buf) - self.base) // 8, offset=self.base
        )

    def stamp(self, stamp_ns: int) -> None:
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        _STAMP.pack_into(self.buf, 4, sec, nsec)

    def stamp_from(self, raw: bytes) -> None:
        """Copy the stamp (sec, nanosec) of another serialised message with a header."""
        self.buf[4:12] = raw[4:12]

    def bytes(self) -> bytes:
        return bytes(self.buf)
