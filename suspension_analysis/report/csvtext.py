"""Vectorised ``%.9g`` text of float64 tables: the rows of ``results.csv``.

``np.savetxt`` formats every value through C ``printf`` one at a time (~4 M values/s here: 17 s for an
hour at 200 Hz with ~100 columns). :func:`format_rows` writes the same bytes with whole-array
operations: 9 significant digits by integer arithmetic, the characters of every value laid out in a
fixed-width ``uint8`` cell, then the padding dropped with one ``np.compress``. No library formats
numbers in bulk this way (numpy's ``astype(str)`` gives shortest round-trip digits and is slower than
``savetxt``), hence this module.

Text semantics (identical to ``"%.9g" % value``, which the readers of ``results.csv`` expect):
9 significant digits, trailing zeros and a trailing point dropped, plain notation for decimal
exponents -4..8 and ``d.ddde±XX`` otherwise, ``nan``, ``inf``, ``-inf``, ``0`` and ``-0``.
Exponential notation, infinities and exact rounding ties (where the float product
below is exactly halfway and only the exact binary value decides) are rare and formatted by Python's
``%`` operator, the rest by the vectorised path.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
U8 = np.uint8

CELL = 24
"""Bytes per value in the fixed-width layout: sign, ``0.000`` prefix, 9 digits each followed by a
possible decimal point (17), delimiter. Longest ``%.9g`` text is 16 characters (``-1.23456789e-100``)."""

_SIGN, _PREFIX, _DIGITS, _DELIM = 0, 1, 6, CELL - 1
_ASCII_0, _ASCII_POINT, _ASCII_MINUS, _ASCII_COMMA, _ASCII_NEWLINE = 48, 46, 45, 44, 10

# Scale to a 9-digit integer: m = |x| * 10^(8 - e) for the decimal exponent e in -5..9 (exact powers of
# ten up to 1e13, so one rounding; e = 9 divides by 10 instead of multiplying by 0.1, also one rounding).
_E_MIN, _E_MAX = -5, 9
_E = np.arange(_E_MIN, _E_MAX + 1)
_MUL = np.where(_E <= 8, 10.0 ** np.clip(8 - _E, 0, 22), 1.0)
_DIV = np.where(_E <= 8, 1.0, 10.0)


_NAN_CELL = np.zeros(CELL - 1, U8)
_NAN_CELL[:3] = np.frombuffer(b"nan", U8)


def _scaled(a: F64, e: npt.NDArray[np.intp]) -> F64:
    """``|x| * 10^(8 - e)`` before rounding (see ``_MUL``)."""
    k = e - _E_MIN
    return a * _MUL[k] / _DIV[k]  # type: ignore[no-any-return]


def _slow_cells(values: F64) -> npt.NDArray[np.uint8]:
    """``(k, CELL - 1)`` cells of ``values`` formatted by Python (``%.9g``), NUL-padded."""
    text = b"".join(f"{f:.9g}".encode("ascii").ljust(CELL - 1, b"\0") for f in values.tolist())
    return np.frombuffer(text, U8).reshape(-1, CELL - 1)


def format_rows(table: F64) -> bytes:
    """CSV text of ``table`` (``(rows, columns)`` float64): ``%.9g`` values, ``,`` between, ``\\n`` after.

    Memory is about 60 bytes per value of the block (call it on row blocks of a large table).
    """
    table = np.ascontiguousarray(table, np.float64)
    if table.ndim != 2:
        raise ValueError(f"format_rows needs a (rows, columns) table, got shape {table.shape}")
    rows, cols = table.shape
    if rows == 0 or cols == 0:
        return b"\n" * rows
    v = table.ravel()
    n = v.size
    a = np.abs(v)
    with np.errstate(all="ignore"):  # log10(0), NaN and inf are sorted out by `fast` below
        ef = np.floor(np.log10(a))
        in_range = (ef >= _E_MIN) & (ef <= _E_MAX)  # False for 0, NaN, inf and far exponents
        e = np.fmin(np.fmax(ef, float(_E_MIN)), float(_E_MAX)).astype(np.intp)
        mf = _scaled(a, e)
        m = np.rint(mf)
        # log10 may be one off near powers of ten, and rounding may carry to 10 digits: fix e once.
        for wrong, step in ((m >= 1e9, 1), (m < 1e8, -1)):
            fix = wrong & in_range
            if fix.any():
                e[fix] += step
                mf[fix] = _scaled(a[fix], e[fix])
                m[fix] = np.rint(mf[fix])
        half = np.abs(mf - m) == 0.5  # a tie of the float product: printf rounds the exact value
        fast = in_range & (e >= -4) & (e <= 8) & ~half & (m >= 1e8) & (m < 1e9)
        zero = v == 0  # digits 0, exponent 0: "0" (or "-0" from the sign bit)
        slow = ~(fast | zero)
        np.copyto(m, 0.0, where=~fast)  # zeros, and dummy digits for the slow cells (overwritten below)
        q = m.astype(np.uint32)
    ex = e.astype(np.int8)
    np.copyto(ex, 0, where=~fast)

    # Digits d0..d8 of the 9-digit integer (uint32 floor division by a constant is cheap in numpy).
    digits = np.empty((9, n), U8)
    for j in range(8, 0, -1):  # one pass per digit, not per value
        q10 = q // 10
        digits[j] = q - q10 * 10
        q = q10
    digits[0] = q
    # Significant digits after dropping trailing zeros: 1 + index of the last non-zero digit.
    sig = np.ones(n, U8)
    for j in range(1, 9):
        np.maximum(sig, (digits[j] != 0) * U8(j + 1), out=sig)

    cell = np.empty((n, CELL), U8)
    cell[:, _SIGN] = np.signbit(v) * U8(_ASCII_MINUS)
    below_one = ex < 0  # "0." then -e - 1 zeros, then the digits
    cell[:, _PREFIX] = below_one * U8(_ASCII_0)
    cell[:, _PREFIX + 1] = below_one * U8(_ASCII_POINT)
    for i in range(3):
        cell[:, _PREFIX + 2 + i] = (ex <= -2 - i) * U8(_ASCII_0)
    for j in range(9):
        keep = (sig > j) | (ex >= j)  # integer-part digits stay even when zero (1200, not 12)
        digits[j] += _ASCII_0
        digits[j] *= keep
        cell[:, _DIGITS + 2 * j] = digits[j]
        if j < 8:  # the decimal point after the units digit, when a fraction follows
            cell[:, _DIGITS + 2 * j + 1] = ((ex == j) & (sig > j + 1)) * U8(_ASCII_POINT)
    cell[:, _DELIM] = _ASCII_COMMA
    cell.reshape(rows, cols, CELL)[:, -1, _DELIM] = _ASCII_NEWLINE

    other = np.flatnonzero(slow)
    if other.size:
        values = v[other]
        nan = np.isnan(values)  # the commonest of the rare cells: a template instead of Python
        cell[other[nan], :_DELIM] = _NAN_CELL
        cell[other[~nan], :_DELIM] = _slow_cells(values[~nan])
    flat = cell.ravel()
    # np.compress is ~5x faster than boolean indexing on this irregular mask.
    return np.compress(flat != 0, flat).tobytes()
