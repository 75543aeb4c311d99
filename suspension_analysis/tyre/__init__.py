"""Tyre subpackage: MF 6.1 / 6.2 / 5.2 ``.tir`` reader/writer, steady-state model, inverse and characteristic curves.

Pure numpy/scipy. Typical use::

    from suspension_analysis.tyre import load_tir
    tyre = load_tir("config/lmp1_tyre.tir")
    fx, fy = tyre.fx_fy(fz, kappa, alpha, gamma)
    out = tyre.steady_state(fz, kappa, alpha)          # TyreOutputs (named arrays)

``mfeval(tir, inputs, use_mode)`` mirrors MFeval for users migrating from MATLAB. ``tyre.coefficients(mode)``
is the prepared :class:`MF61Coefficients` that the forward model, the inverse and the live tracker share.
"""

from suspension_analysis.tyre.coefficients import MF61Coefficients
from suspension_analysis.tyre.compat import MFEVAL_COLUMNS, mfeval
from suspension_analysis.tyre.errors import TirError, TyreError, TyreInputError
from suspension_analysis.tyre.mf61 import Mode
from suspension_analysis.tyre.model import (
    DEFAULT_MODE,
    TyreModel,
    TyreOutputs,
    load_tir,
)
from suspension_analysis.tyre.params import TyreParameters, load_parameters
from suspension_analysis.tyre.tir import TirFile, read_tir, write_tir

__all__ = [
    "DEFAULT_MODE",
    "MF61Coefficients",
    "MFEVAL_COLUMNS",
    "Mode",
    "TirError",
    "TirFile",
    "TyreError",
    "TyreInputError",
    "TyreModel",
    "TyreOutputs",
    "TyreParameters",
    "load_parameters",
    "load_tir",
    "mfeval",
    "read_tir",
    "write_tir",
]
