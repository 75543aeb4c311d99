"""Thin matrix products over long sessions, (N, k) x (k, m) with small k, m."""

from __future__ import annotations

import numpy as np

from suspension_analysis.chassis._checks import F64

ROW_BLOCK = 16384
"""Rows per BLAS call in :func:`rows_matmul`."""


def rows_matmul(x: F64, m: F64) -> F64:
    """``x @ m`` for (N, k) ``x`` and a small (k, j) or (k,) ``m``, computed in blocks of rows.

    numpy's matmul goes to BLAS only for contiguous operands (a transposed ``m`` view takes a loop ~300x
    slower), and OpenBLAS runs a long thin product on all its threads, which spin on a busy machine
    (0.26 s CPU instead of 0.007 s measured for (720k, 4) x (4, 4)). Blocks of :data:`ROW_BLOCK` rows
    stay single-threaded and in cache (1.6 ms for that product); einsum, the other option, is 10x slower.
    """
    x = np.asarray(x, np.float64)
    mc = np.ascontiguousarray(m, np.float64)
    out = np.empty((x.shape[0], *mc.shape[1:]))
    for i in range(0, x.shape[0], ROW_BLOCK):  # blocks of rows, not samples one by one
        np.matmul(x[i : i + ROW_BLOCK], mc, out=out[i : i + ROW_BLOCK])
    return out
