"""Compiled ``%.9g`` text of float64 tables (numba, cached: :mod:`suspension_analysis._jit`).

:func:`suspension_analysis.report.csvtext.format_rows` in numpy makes about 30 whole-array passes
per block (digit planes, table look-ups, a compaction): 5.9 CPU s for the 82 M values of an hour at
200 Hz (results.csv). These kernels make one pass per value and write its characters straight into
the block's buffer: 2.0 CPU s for that hour (writing included). Same text semantics and the same
digit computation as the numpy path (see :mod:`~suspension_analysis.report.csvtext`): the 9 digits are
``rint(|x| * 10^(8 - e))`` with an exact power of ten; exponential notation and exact halves of the
float product (0.25 % of the values of a simulated hour) are left to Python's ``%`` operator.
test_report_csv pins the kernels to the numpy path and to ``%.9g``.

:func:`json_arrays` writes the figures' float arrays as ``json.dumps`` writes their rounded values
(:func:`suspension_analysis.report.plots.base.plot_json`): ~0.05 s for an hour's ~2.2 M numbers against
~0.7 s in ``json``; test_report_json_kernel pins its text to ``json``'s.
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
    exponent ``e`` (-4..8). Returns the count of :data:`SLOW` values (left to Python). Compiled (with
    :func:`_write`) because the numpy path needs ~30 whole-array passes per block: 5.9 CPU s for an
    hour's results.csv against 2.0 s for the two kernels and the file."""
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


def format_rows_compiled(table: F64) -> npt.NDArray[np.uint8]:
    """The CSV text of ``table`` ((rows, columns) float64, C-contiguous, neither dimension 0) as a uint8
    array (a view of the block's buffer, written to a file as it is). About 23 bytes of memory per
    value; the kernels release the GIL (blocks can be formatted on threads)."""
    rows, cols = table.shape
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


# ------------------------------------------------------------------ figure JSON: number arrays
JSON_MAX_CHARS = 24
"""Longest text of one number of :func:`json_arrays` and its delimiter (``-1.2345678901234567e-05,``)."""

JSON_MAX_DIGITS = 1e15
"""Rounded values ``rint(x 10^d)`` at or above this magnitude are not written by :func:`json_arrays`
(their exact integer text needs more care; the caller falls back to ``json``)."""


@kernel
def _json_digits(k: int, out: npt.NDArray[np.uint8]) -> int:
    """The decimal digits of ``k`` >= 1 into ``out`` (most significant first); returns their count."""
    nd = 0
    while k > 0:
        out[nd] = 48 + k % 10
        k //= 10
        nd += 1
    for j in range(nd // 2):  # written least significant first: reverse
        out[j], out[nd - 1 - j] = out[nd - 1 - j], out[j]
    return nd


@kernel
def json_arrays(values: F64, starts: npt.NDArray[np.int64], decimals: npt.NDArray[np.int64],
                out: npt.NDArray[np.uint8], ends: npt.NDArray[np.int64]) -> bool:
    """The JSON text of float arrays rounded as the figures round them, each ``[v,v,...]``.

    Array j is ``values[starts[j]:starts[j + 1]]`` with ``decimals[j]`` decimals (``d``); its text goes
    to ``out`` after array j - 1's and ends before ``ends[j]``. Each value is ``np.round(x, d)``
    (``rint(x 10^d) / 10^d``, numpy's own operations) written as Python's ``repr`` writes that float,
    which ``json.dumps`` uses: the shortest digits that give the float back (here the digits of
    ``rint(x 10^d)`` without trailing zeros: the decimal k / 10^d is the float's nearest, and no shorter
    one is within half an ulp), fixed notation for decimal exponents -4 <= p < 16 with ``.0`` after an
    integer, ``1.5e-05`` style below; NaN and infinities as ``null``. Returns False (the caller then
    uses ``json``) where a rounded value reaches :data:`JSON_MAX_DIGITS`. ``out`` must hold
    :data:`JSON_MAX_CHARS` bytes per value and 2 per array.
    """
    pos = 0
    digit = np.empty(20, np.uint8)
    for j in range(decimals.size):
        d0 = decimals[j]
        scale = 1.0
        for _ in range(d0):  # 10^d exactly (d <= 12), as numpy's round builds it
            scale *= 10.0
        out[pos] = 91  # '['
        pos += 1
        for i in range(starts[j], starts[j + 1]):
            if i > starts[j]:
                out[pos] = 44  # ','
                pos += 1
            x = values[i]
            if not math.isfinite(x):
                out[pos] = 110  # 'null'
                out[pos + 1] = 117
                out[pos + 2] = 108
                out[pos + 3] = 108
                pos += 4
                continue
            r = np.rint(x * scale) if d0 > 0 else np.rint(x)
            if r < 0.0 or (r == 0.0 and math.copysign(1.0, r) < 0.0):
                out[pos] = 45  # '-'
                pos += 1
            a = abs(r)
            if a >= JSON_MAX_DIGITS:
                return False
            k = int(a)
            d = d0
            if k == 0:  # 0.0
                out[pos] = 48
                out[pos + 1] = 46
                out[pos + 2] = 48
                pos += 3
                continue
            while d > 0 and k % 10 == 0:  # shortest digits: no trailing zeros in the fraction
                k //= 10
                d -= 1
            nd = _json_digits(k, digit)
            p = nd - d  # the value is 0.DIGITS x 10^p
            if p < -3:  # exponential, as repr: d.ddde-XX
                out[pos] = digit[0]
                pos += 1
                if nd > 1:
                    out[pos] = 46
                    pos += 1
                    for m in range(1, nd):
                        out[pos] = digit[m]
                        pos += 1
                ex = 1 - p
                out[pos] = 101  # 'e'
                out[pos + 1] = 45  # '-'
                pos += 2
                if ex < 10:
                    out[pos] = 48
                    pos += 1
                nex = _json_digits(ex, digit)
                for m in range(nex):
                    out[pos] = digit[m]
                    pos += 1
            elif p <= 0:  # 0.000ddd
                out[pos] = 48
                out[pos + 1] = 46
                pos += 2
                for _ in range(-p):
                    out[pos] = 48
                    pos += 1
                for m in range(nd):
                    out[pos] = digit[m]
                    pos += 1
            else:
                for m in range(nd):
                    if m == p:
                        out[pos] = 46
                        pos += 1
                    out[pos] = digit[m]
                    pos += 1
                if d == 0:  # an integer: repr adds ".0"
                    out[pos] = 46
                    out[pos + 1] = 48
                    pos += 2
        out[pos] = 93  # ']'
        pos += 1
        ends[j] = pos
    return True
