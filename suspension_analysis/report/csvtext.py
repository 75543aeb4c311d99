"""Vectorised ``%.9g`` text of float64 tables: the rows of ``results.csv``.

``np.savetxt`` formats every value through C ``printf`` one at a time (~4 M values/s here: 17 s for an
hour at 200 Hz with ~100 columns). :func:`format_rows` writes the same bytes with whole-array
operations: 9 significant digits by integer arithmetic, the characters of every value laid out in a
fixed-width 24-byte cell (six uint32 words, each looked up in a table of every case of its digits,
exponent and trailing zeros), then the padding dropped with one ``np.compress``. No library formats
numbers in bulk this way (numpy's ``astype(str)`` gives shortest round-trip digits and is slower than
``savetxt``), hence this module. Long tables go to compiled kernels instead (one pass per value,
:mod:`suspension_analysis.report.kernels`, the same bytes; :data:`COMPILED_MIN_VALUES`).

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

_DELIM = CELL - 1
_ASCII_0, _ASCII_POINT, _ASCII_MINUS, _ASCII_COMMA, _ASCII_NEWLINE = 48, 46, 45, 44, 10

# Scale to a 9-digit integer: m = |x| * 10^(8 - e) for the decimal exponent e in -5..9 (exact powers of
# ten up to 1e13, so one rounding; e = 9 divides by 10 instead of multiplying by 0.1, also one rounding).
_E_MIN, _E_MAX = -5, 9
_E = np.arange(_E_MIN, _E_MAX + 1)
_MUL = np.where(_E <= 8, 10.0 ** np.clip(8 - _E, 0, 22), 1.0)


def _word(chars: tuple[int, int, int, int]) -> int:
    return chars[0] | chars[1] << 8 | chars[2] << 16 | chars[3] << 24


def _tables() -> tuple[npt.NDArray[np.uint32], npt.NDArray[np.uint32], npt.NDArray[np.uint32]]:
    """Lookup tables of the cell's words (0 = no character), for every case of their inputs.

    ``W0[sign + 2 * c]``, c = min(-e, 2) clipped at 0: sign, and "0." and one zero for e < 0, e <= -2.
    ``W1[d0 + 10 * (tail + 2 * c)]``, c = clip(e + 4, 0, 4): the zeros of e <= -3, e <= -4, digit d0,
    the point after d0 when e = 0 and a non-zero digit follows (``tail``).
    ``PAIR[p + 100 * (tail + 2 * c)]`` for the two digits of pair p (first index a = 2g + 1), with c: 0
    for e < a, 1 for e = a, 2 for e = a + 1, 3 above: a digit is kept when it or a later digit is
    non-zero or it is in the integer part (e >= its index); the point follows the units digit when
    a non-zero digit comes after it.
    """
    zero, point, minus = _ASCII_0, _ASCII_POINT, _ASCII_MINUS
    w0 = np.zeros(6, np.uint32)
    for sign in (0, 1):
        for c in range(3):  # e >= 0, e == -1, e <= -2
            w0[sign + 2 * c] = _word((minus if sign else 0, zero if c else 0, point if c else 0, zero if c == 2 else 0))
    w1 = np.zeros(10 * 2 * (_W1_ECLS + 1), np.uint32)
    for d in range(10):
        for tail in (0, 1):
            for c in range(_W1_ECLS + 1):  # e <= -4, -3, -2..-1 (c = 2, 3), 0, > 0
                e = c - 4
                dot = point if e == 0 and tail else 0
                w1[d + 10 * (tail + 2 * c)] = _word((zero if e <= -3 else 0, zero if e <= -4 else 0, zero + d, dot))
    pair = np.zeros(100 * 2 * 4, np.uint32)
    for p in range(100):
        first, second = divmod(p, 10)
        for tail in (0, 1):
            for c in range(4):
                keep_first = c >= 1 or p != 0 or bool(tail)
                keep_second = c >= 2 or second != 0 or bool(tail)
                dot_first = c == 1 and (second != 0 or bool(tail))
                dot_second = c == 2 and bool(tail)
                pair[p + 100 * (tail + 2 * c)] = _word((zero + first if keep_first else 0, point if dot_first else 0,
                                                        zero + second if keep_second else 0,
                                                        point if dot_second else 0))
    return w0, w1, pair


_W1_ECLS = 5
_W0, _W1, _PAIR = _tables()
_EXP = np.arange(-4, 9)  # e + 4 indexes these: the table offset of each word for exponent e
_W0_OFF = 2 * np.clip(-_EXP, 0, 2)
_W1_OFF = 20 * np.clip(_EXP + 4, 0, _W1_ECLS)
_PAIR_OFF = [200 * np.clip(_EXP - 2 * g, 0, 3) for g in range(4)]

_NAN_CELL = np.zeros(CELL - 1, U8)
_NAN_CELL[:3] = np.frombuffer(b"nan", U8)


def _scaled(a: F64, e: npt.NDArray[np.intp]) -> F64:
    """``|x| * 10^(8 - e)`` before rounding (see ``_MUL``)."""
    out: F64 = a * _MUL[e - _E_MIN]
    top = e == _E_MAX
    if top.any():  # rare: |x| >= 1e9 only ends here on its way to exponential notation
        out[top] = a[top] / 10.0
    return out


def _slow_cells(values: F64) -> npt.NDArray[np.uint8]:
    """``(k, CELL - 1)`` cells of ``values`` formatted by Python (``%.9g``), NUL-padded."""
    text = b"".join(f"{f:.9g}".encode("ascii").ljust(CELL - 1, b"\0") for f in values.tolist())
    return np.frombuffer(text, U8).reshape(-1, CELL - 1)


COMPILED_MIN_VALUES = 10_000_000
"""Tables of at least this many values (in all blocks) are formatted by the compiled kernels
(:mod:`suspension_analysis.report.kernels`): importing numba and loading them costs ~0.25 s per
process, what the kernels gain on ~5 M values (~48 ns a value), so a short session keeps numpy (as
does any table where numba is not installed)."""


def format_rows(table: F64, compiled: bool = False) -> bytes:
    """CSV text of ``table`` (``(rows, columns)`` float64): ``%.9g`` values, ``,`` between, ``\\n`` after.

    Memory is about 60 bytes per value of the block (call it on row blocks of a large table).
    ``compiled``: by the kernels of :mod:`suspension_analysis.report.kernels` (the same bytes).
    """
    return format_rows_buffer(table, compiled).tobytes()


def format_rows_buffer(table: F64, compiled: bool = False) -> npt.NDArray[np.uint8]:
    """:func:`format_rows` as a uint8 array (written to a file as it is, without a copy into ``bytes``)."""
    table = np.ascontiguousarray(table, np.float64)
    if table.ndim != 2:
        raise ValueError(f"format_rows needs a (rows, columns) table, got shape {table.shape}")
    rows, cols = table.shape
    if rows == 0 or cols == 0:
        return np.full(rows, 10, U8)
    if compiled:
        from suspension_analysis.report.kernels import format_rows_compiled

        return format_rows_compiled(table)  # type: ignore[no-any-return]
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
                # stepped beyond the table (|x| just below 1e10 or 1e-5): exponential notation, Python's
                off = fix & ((e < _E_MIN) | (e > _E_MAX))
                in_range &= ~off
                fix &= ~off
                mf[fix] = _scaled(a[fix], e[fix])
                m[fix] = np.rint(mf[fix])
        half = np.abs(mf - m) == 0.5  # a tie of the float product: printf rounds the exact value
        fast = in_range & (e >= -4) & (e <= 8) & ~half & (m >= 1e8) & (m < 1e9)
        zero = v == 0  # digits 0, exponent 0: "0" (or "-0" from the sign bit)
        slow = ~(fast | zero)
        np.copyto(m, 0.0, where=~fast)  # zeros, and dummy digits for the slow cells (overwritten below)
        q = m.astype(np.uint32)
    ex = e.astype(np.int32)
    np.copyto(ex, 0, where=~fast)

    # Digits: d0, then the pairs d1d2, d3d4, d5d6, d7d8 (uint32 division by a constant is cheap).
    d0 = q // 100_000_000
    rest = q - d0 * 100_000_000
    pairs = []
    for scale in (1_000_000, 10_000, 100):
        pair = rest // scale
        rest = rest - pair * scale
        pairs.append(pair)
    pairs.append(rest)
    # tail[g]: any non-zero digit after pair g (decides trailing-zero dropping and the point).
    tail = [np.zeros(n, bool)]
    for pair in reversed(pairs[1:]):
        tail.insert(0, tail[0] | (pair != 0))

    # The cell as six little-endian uint32 words, each from a lookup table of every case (_tables):
    # [sign 0 . 0] [0 0 d0 .] [d1 . d2 .] [d3 . d4 .] [d5 . d6 .] [d7 . d8 delimiter].
    # Table offsets by exponent come from small tables indexed by e + 4 (np.clip is slow on integers).
    cell = np.empty((n, CELL // 4), np.uint32)
    ei = ex + 4
    cell[:, 0] = _W0[np.signbit(v) + _W0_OFF[ei]]
    cell[:, 1] = _W1[d0 + 10 * (tail[0] | (pairs[0] != 0)) + _W1_OFF[ei]]
    for g, pair in enumerate(pairs):  # digits 2g+1, 2g+2
        cell[:, 2 + g] = _PAIR[pair + 100 * tail[g] + _PAIR_OFF[g][ei]]
    text = cell.view(U8)
    text[:, _DELIM] = _ASCII_COMMA
    text.reshape(rows, cols, CELL)[:, -1, _DELIM] = _ASCII_NEWLINE

    other = np.flatnonzero(slow)
    if other.size:
        values = v[other]
        nan = np.isnan(values)  # the commonest of the rare cells: a template instead of Python
        text[other[nan], :_DELIM] = _NAN_CELL
        text[other[~nan], :_DELIM] = _slow_cells(values[~nan])
    flat = text.ravel()
    # np.compress is ~5x faster than boolean indexing on this irregular mask.
    return np.compress(flat != 0, flat)
