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
    the rolling radius converges per row, so a row's result never depends on the other rows. ``instKya``
    (column 29) is MFeval's diff(Fy)/diff(alpha) between consecutive rows (last value repeated; 0 for a
    single row); it only means something when the rows form an alpha sweep.
    """
    model = tir if isinstance(tir, TyreModel) else TyreModel.from_tir(tir)
    arr = np.asarray(inputs)
    if arr.dtype.kind not in "biuf":
        raise TyreInputError(f"inputs must be real numbers, got dtype {arr.dtype}")
    arr = np.atleast_2d(arr.astype(np.float64))
    if arr.ndim != 2 or not 6 <= arr.shape[1] <= 7:
        raise TyreInputError(f"inputs must be an (N, 6) or (N, 7) array, got shape {np.shape(inputs)}")
    mode = Mode.parse(use_mode)
    k = model.params.values
    p = arr[:, 6] if arr.shape[1] == 7 else np.zeros(arr.shape[0])
    p = np.where(p == 0, k["INFLPRES"], p)
    cols = [arr[:, i] for i in range(6)]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r = evaluate(model.coefficients(mode), cols[0], cols[1], cols[2], cols[3], cols[4], cols[5], p, mode=mode)
        out = np.empty((arr.shape[0], 30))
        for j, name in enumerate(MFEVAL_COLUMNS):
            if name == "instKya":
                continue
            out[:, j] = np.broadcast_to(
                r["fx" if name == "Fx" else "fy" if name == "Fy" else name], arr.shape[0]
            )
        if arr.shape[0] > 1:
            d = np.diff(out[:, 1]) / np.diff(out[:, 7])
            out[:, 28] = np.append(d, d[-1])
        else:
            out[:, 28] = 0.0
    return out
