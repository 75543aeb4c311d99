"""Boundary checks shared by the chassis functions (shapes, finiteness)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis.model_errors import ChassisModelError

F64 = npt.NDArray[np.float64]


def as_array(name: str, value: npt.ArrayLike, shape: tuple[int | None, ...]) -> F64:
    """Return ``value`` as a float64 array of ``shape`` (``None`` = any length) or raise ChassisModelError."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ChassisModelError(f"{name} has shape {arr.shape}, expected {want}")
    return arr


def same_length(**arrays: F64) -> int:
    """Common first dimension of ``arrays`` or raise ChassisModelError naming the odd one."""
    lengths = {k: v.shape[0] for k, v in arrays.items()}
    n = next(iter(lengths.values()))
    for k, m in lengths.items():
        if m != n:
            raise ChassisModelError(f"{k} has {m} rows, expected {n} like the others: {lengths}")
    return n


def check_time(t_s: F64) -> None:
    """Raise unless ``t_s`` is finite and strictly increasing."""
    if t_s.size and not np.all(np.isfinite(t_s)):
        raise ChassisModelError("time has non-finite values")
    if t_s.size > 1 and np.any(np.diff(t_s) <= 0):
        raise ChassisModelError("time is not strictly increasing")
