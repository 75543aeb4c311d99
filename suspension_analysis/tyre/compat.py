"""MFeval-compatible entry point: ``mfeval(tir, inputs, use_mode)`` with MFeval's (N, 30) column order.

For engineers migrating from MATLAB; the rest of the project uses
:class:`~suspension_analysis.tyre.TyreModel`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from suspension_analysis.tyre.errors import TyreInputError
from suspension_analysis.tyre.mf61 import ArrayLike, FloatArray, Mode, evaluate
from suspension_analysis.tyre.model import TyreModel
from suspension_analysis.tyre.tir import TirFile

MFEVAL_COLUMNS: tuple[str, ...] = (
    "Fx",
    "Fy",
    "Fz",
    "Mx",
    "My",
    "Mz",
    "kappa",
    "alpha",
    "gamma",
    "phit",
    "Vx",
    "P",
    "Re",
    "rho",
    "2a",
    "t",
    "mux",
    "muy",
    "omega",
    "Rl",
    "2b",
    "Mzr",
    "Cx",
    "Cy",
    "Cz",
    "Kya",
    "sigmax",
    "sigmay",
    "instKya",
    "Kxk",
)
"""Output columns of :func:`mfeval`, in MFeval's order (SI units, ISO-W)."""


def mfeval(tir: str | Path | TirFile | TyreModel, inputs: ArrayLike, use_mode: int = 111) -> FloatArray:
    """Evaluate like MFeval: ``inputs`` (N, 6 or 7) = ``[Fz, kappa, alpha, gamma, phit, Vx(, P)]``.

    ``P`` 0 (or a missing column) means the file's INFLPRES; unlike MFeval this is decided per row, and
    the rolling radius converges per row, so a row's result never depends on the other rows. The result is
    an (N, 30) array in column-major (Fortran) order, so that each output column is contiguous. ``instKya``
    (column 29) is MFeval's diff(Fy)/diff(alpha) between consecutive rows (last value repeated; 0 for a
    single row); it only means something when the rows form an alpha sweep.
    """
    model = tir if isinstance(tir, TyreModel) else TyreModel.from_tir(tir)
    arr = np.asarray(inputs)
    if arr.dtype.kind not in "biuf":
        raise TyreInputError(f"inputs must be real numbers, got dtype {arr.dtype}")
    arr = np.atleast_2d(arr.astype(np.float64, copy=False))
    if arr.ndim != 2 or not 6 <= arr.shape[1] <= 7:
        raise TyreInputError(f"inputs must be an (N, 6) or (N, 7) array, got shape {np.shape(inputs)}")
    mode = Mode.parse(use_mode)
    inflpres = model.params.values["INFLPRES"]
    n, width = arr.shape
    c = model.coefficients(mode)
    # column-major: each output column is written contiguously, block by block; the blocks keep every
    # temporary of the model in cache (each row's result is independent of the others)
    out = np.empty((n, 30), order="F")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for start in range(0, n, _BLOCK):
            sl = slice(start, min(start + _BLOCK, n))
            block = arr[sl].T.copy()  # (6 or 7, rows): each input contiguous, in cache
            p = block[6] if width == 7 else np.zeros(block.shape[1])
            p = np.where(p == 0, inflpres, p)  # 0 or no column: the file's INFLPRES
            fz, kappa, alpha, gamma, phit, vx = block[:6]
            r = evaluate(c, fz, kappa, alpha, gamma, phit, vx, p, mode=mode)
            for j, name in enumerate(_KEYS):
                if name is not None:
                    out[sl, j] = r[name]
        if n > 1:
            d = np.diff(out[:, 1]) / np.diff(out[:, 7])
            out[:-1, 28] = d
            out[-1, 28] = d[-1]
        else:
            out[:, 28] = 0.0
    return out


_BLOCK = 16384  # rows per block (the best of 2k..64k on this machine)
_KEYS = tuple(
    None if name == "instKya" else "fx" if name == "Fx" else "fy" if name == "Fy" else name for name in MFEVAL_COLUMNS
)
