"""``%.9g`` text of float64 tables, compiled: the rows of ``results.csv``.

``np.savetxt`` formats every value through C ``printf`` one at a time (~4 M values/s here: 17 s for an
hour at 200 Hz with ~100 columns), and whole-array numpy formatting (nine digit planes, table
look-ups, a compaction) still took ~4 s of CPU for that hour: about 30 passes over 72 M values. A
compiled loop (numba, :mod:`suspension_analysis._jit`) makes one pass per value and writes its
characters straight into the block's buffer: ~0.6 s. No library formats numbers in bulk (numpy's
``astype(str)`` gives shortest round-trip digits and is slower than ``savetxt``), hence this module.

Text semantics (identical to ``"%.9g" % value``, which the readers of ``results.csv`` expect):
9 significant digits, trailing zeros and a trailing point dropped, plain notation for decimal
exponents -4..8 and ``d.ddde±XX`` otherwise, ``nan``, ``inf``, ``-inf``, ``0`` and ``-0``.
The 9 digits are ``rint(|x| * 10^(8 - e))`` with an exact power of ten (one rounding of the product,
then the rounding to an integer: exact unless the product lands exactly on a half, where only the
exact binary value decides). Exponential notation and those exact halves are rare (0.25 % of the
values of a simulated hour) and formatted by Python's ``%`` operator, the rest by the kernels.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from suspension_analysis._jit import kernel

F64 = npt.NDArray[np.float64]
U8 = np.uint8

FAST, ZERO, NAN, INF, SLOW = 0, 1, 2, 3, 4
"""Kinds of value (:func:`_classify`): plain notation by the kernel, zero, NaN, infinity, Python."""

MAX_CHARS = 16
"""Longest plain-notation text of the kernel (``-0.000123456789``, 15) and of ``%.9g`` (16)."""

_E_MIN, _E_MAX = -5, 9
# 10^(8 - e) for the decimal exponent e in -5..8 (exact powers of ten up to 1e13, so one rounding);
# e = 9 divides by 10 instead of multiplying by 0.1 (also one rounding).
_LOG10_2 = math.log10(2.0)
_MUL = np.array([10.0 ** (8 - e) for e in range(_E_MIN, _E_MAX)])


@kernel
def _scaled(a: float, e: int) -> float:
    """``|x| * 10^(8 - e)`` before rounding, e in -5..9."""
    if e == _E_MAX:
        return a / 10.0
    return a * _MUL[e - _E_MIN]


@kernel
def _classify(v: F64, q: npt.NDArray[np.uint32], e: npt.NDArray[np.int8], kind: npt.NDArray[np.uint8]) -> int:
    """Kind of every value of ``v`` (flat) and, for :data:`FAST` ones, the 9 digits ``q`` and the decimal
    exponent ``e`` (-4..8). Returns the count of :data:`SLOW` values (left to Python)."""
    slow = 0
    for i in range(v.size):
        x = v[i]
        if x == 0.0:
            kind[i] = ZERO
            continue
        if x != x:
            kind[i] = NAN
            continue
        a = abs(x)
        if a == math.inf:
            kind[i] = INF
            continue
        # decimal exponent from the binary one: floor(log10(a)) or one less (fixed below)
        ef = math.floor((math.frexp(a)[1] - 1) * _LOG10_2)
        kind[i] = SLOW
        if ef < _E_MIN or ef > _E_MAX:
            slow += 1
            continue
        ei = int(ef)
        mf = _scaled(a, ei)
        m = np.rint(mf)
        # the exponent may be one low, and rounding may carry to 10 digits: fix e once.
        if m >= 1e9:
            ei += 1
            if ei > _E_MAX:
                slow += 1
                continue
            mf = _scaled(a, ei)
            m = np.rint(mf)
        if m < 1e8:
            ei -= 1
            if ei < _E_MIN:
                slow += 1
                continue
            mf = _scaled(a, ei)
            m = np.rint(mf)
        # a tie of the float product (printf rounds the exact value), or exponential notation
        if abs(mf - m) == 0.5 or ei < -4 or ei > 8 or m < 1e8 or m >= 1e9:
            slow += 1
            continue
        kind[i] = FAST
        q[i] = np.uint32(m)
        e[i] = ei
    return slow


@kernel
def _write(v: F64, cols: int, q: npt.NDArray[np.uint32], e: npt.NDArray[np.int8], kind: npt.NDArray[np.uint8],
           slow_text: npt.NDArray[np.uint8], slow_end: npt.NDArray[np.int64], out: npt.NDArray[np.uint8]) -> int:
    """Write the text of ``v`` (flat, ``cols`` values a row) into ``out``: ``,`` between values, ``\\n``
    after each row; :data:`SLOW` values copied in order from ``slow_text`` (ends ``slow_end``).
    Returns the bytes written."""
    pos = 0
    s = 0
    digit = np.empty(9, np.uint8)
    col = 0
    for i in range(v.size):
        k = kind[i]
        x = v[i]
        if k == FAST:
            if x < 0.0:
                out[pos] = 45  # '-'
                pos += 1
            m = q[i]
            for j in range(8, -1, -1):
                digit[j] = m % 10
                m //= 10
            last = 8  # the last non-zero digit (digit 0 is 1..9)
            while digit[last] == 0:
                last -= 1
            ei = e[i]
            if ei >= 0:  # the integer part's e + 1 digits, then the fraction without trailing zeros
                for j in range(ei + 1):
                    out[pos] = 48 + digit[j]
                    pos += 1
                if last > ei:
                    out[pos] = 46  # '.'
                    pos += 1
                    for j in range(ei + 1, last + 1):
                        out[pos] = 48 + digit[j]
                        pos += 1
            else:  # 0.000ddd: -e - 1 zeros after the point
                out[pos] = 48
                out[pos + 1] = 46
                pos += 2
                for _ in range(-ei - 1):
                    out[pos] = 48
                    pos += 1
                for j in range(last + 1):
                    out[pos] = 48 + digit[j]
                    pos += 1
        elif k == ZERO:
            if math.copysign(1.0, x) < 0.0:
                out[pos] = 45
                pos += 1
            out[pos] = 48
            pos += 1
        elif k == NAN:
            out[pos] = 110  # 'nan'
            out[pos + 1] = 97
            out[pos + 2] = 110
            pos += 3
        elif k == INF:
            if x < 0.0:
                out[pos] = 45
                pos += 1
            out[pos] = 105  # 'inf'
            out[pos + 1] = 110
            out[pos + 2] = 102
            pos += 3
        else:
            start = slow_end[s - 1] if s > 0 else 0
            for j in range(start, slow_end[s]):
                out[pos] = slow_text[j]
                pos += 1
            s += 1
        col += 1
        if col == cols:  # '\n' after a row's last value, else ','
            out[pos] = 10
            col = 0
        else:
            out[pos] = 44
        pos += 1
    return pos


def format_rows(table: F64) -> bytes:
    """CSV text of ``table`` (``(rows, columns)`` float64): ``%.9g`` values, ``,`` between, ``\\n`` after.

    Memory is about 23 bytes per value of the block (call it on row blocks of a large table); the
    kernels release the GIL, so blocks can be formatted on threads.
    """
    return format_rows_buffer(table).tobytes()


def format_rows_buffer(table: F64) -> npt.NDArray[np.uint8]:
    """:func:`format_rows` as a uint8 array (a view of the block's buffer: written to a file as it is,
    without the copy into ``bytes``)."""
    table = np.ascontiguousarray(table, np.float64)
    if table.ndim != 2:
        raise ValueError(f"format_rows needs a (rows, columns) table, got shape {table.shape}")
    rows, cols = table.shape
    if rows == 0 or cols == 0:
        return np.full(rows, 10, U8)
    v = table.ravel()
    n = v.size
    q = np.empty(n, np.uint32)
    e = np.empty(n, np.int8)
    kind = np.empty(n, np.uint8)
    slow = _classify(v, q, e, kind)
    if slow:
        texts = [f"{f:.9g}".encode("ascii") for f in v[kind == SLOW].tolist()]
        slow_text = np.frombuffer(b"".join(texts), U8)
        slow_end = np.cumsum([len(t) for t in texts], dtype=np.int64)
    else:
        slow_text, slow_end = np.empty(0, U8), np.empty(0, np.int64)
    out = np.empty(n * (MAX_CHARS + 1), U8)
    size = _write(v, cols, q, e, kind, slow_text, slow_end, out)
    return out[:size]
