"""Understeer/oversteer flag from the yaw moment and its share over the phases of each corner.

Flag values follow ``suspension_analysis_msgs/msg/ChassisState``: 0 neutral, 1 understeer, 2 oversteer.
The yaw moment about the CoG is signed against the direction of the turn: a moment turning the car
further into the turn (same sign as the yaw rate) beyond ``+threshold`` is oversteer, one resisting
the turn beyond ``-threshold`` is understeer; on a straight (``|r| < yaw_rate_min``) the car is neutral.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, same_length

BALANCE_NEUTRAL = 0
BALANCE_UNDERSTEER = 1
BALANCE_OVERSTEER = 2
BALANCE_NAMES: tuple[str, str, str] = ("neutral", "understeer", "oversteer")
PHASE_NONE = -1
PHASE_ENTRY = 0
PHASE_APEX = 1
PHASE_EXIT = 2
PHASE_NAMES: tuple[str, str, str] = ("entry", "apex", "exit")


def balance_flag(
    yaw_moment_nm: npt.ArrayLike,
    yaw_rate_rps: npt.ArrayLike,
    threshold_nm: float = 250.0,
    yaw_rate_min_rps: float = 0.05,
) -> npt.NDArray[np.uint8]:
    """(N,) balance flag (0 neutral, 1 understeer, 2 oversteer) from (N,) yaw moment and yaw rate."""
    mz = as_array("yaw_moment_nm", yaw_moment_nm, (None,))
    r = as_array("yaw_rate_rps", yaw_rate_rps, (None,))
    same_length(yaw_moment_nm=mz, yaw_rate_rps=r)
    return np.asarray(balance_state(mz, r, threshold_nm, yaw_rate_min_rps), np.uint8)


def balance_state(yaw_moment_nm: Any, yaw_rate_rps: Any, threshold_nm: float, yaw_rate_min_rps: float) -> Any:
    """The flag of :func:`balance_flag` for plain floats (an int) or equal-shaped arrays (ints).

    The yaw moment signed by the turn direction (``sign(r)``, 0 below ``yaw_rate_min_rps``): beyond
    ``+threshold`` oversteer, below ``-threshold`` understeer, else neutral (also where it is NaN).
    Written with operators only, so one sample costs no numpy call (the live per-sample path).
    """
    r = yaw_rate_rps
    turn = (1.0 * (r > 0) - 1.0 * (r < 0)) * (abs(r) >= yaw_rate_min_rps)
    signed = yaw_moment_nm * turn
    return BALANCE_OVERSTEER * (signed > threshold_nm) + BALANCE_UNDERSTEER * (signed < -threshold_nm)


def _runs(mask: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Start and end (exclusive) indices of the True runs of a 1-D mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def corner_phases(
    t_s: npt.ArrayLike,
    speed_mps: npt.ArrayLike,
    lateral_accel_mps2: npt.ArrayLike,
    lateral_accel_min_mps2: float = 5.0,
    min_duration_s: float = 0.5,
    apex_fraction: float = 0.2,
) -> npt.NDArray[np.int8]:
    """(N,) corner phase: -1 not in a corner, 0 entry, 1 apex, 2 exit.

    A corner is a run of at least ``min_duration_s`` with ``|a_y| >= lateral_accel_min_mps2``. Its apex
    is the slowest point; the apex phase is the ``apex_fraction`` of the corner's duration centred on it
    (clipped to the corner), entry before it and exit after it.
    """
    t = as_array("t_s", t_s, (None,))
    v = as_array("speed_mps", speed_mps, (None,))
    ay = as_array("lateral_accel_mps2", lateral_accel_mps2, (None,))
    same_length(t_s=t, speed_mps=v, lateral_accel_mps2=ay)
    phase = np.full(t.shape, PHASE_NONE, np.int8)
    starts, ends = _runs(np.abs(ay) >= lateral_accel_min_mps2)
    for s, e in zip(starts, ends, strict=True):  # one iteration per corner, not per sample
        if t[e - 1] - t[s] < min_duration_s:
            continue
        k = s + int(np.argmin(v[s:e]))
        half = 0.5 * apex_fraction * (t[e - 1] - t[s])
        seg = t[s:e]
        ph = np.where(seg < t[k] - half, PHASE_ENTRY, np.where(seg > t[k] + half, PHASE_EXIT, PHASE_APEX))
        phase[s:e] = ph
    return phase


@dataclass
class PhaseBalance:
    """Share of time in each balance state per corner phase.

    Attributes:
        fractions: (3, 3) rows entry, apex, exit; columns neutral, understeer, oversteer; rows sum to 1
            (NaN where a phase never occurs).
        seconds: (3,) time spent in each phase, s.
    """

    fractions: F64
    seconds: F64


def phase_balance(t_s: npt.ArrayLike, phase: npt.ArrayLike, flag: npt.ArrayLike) -> PhaseBalance:
    """Time-weighted fraction of each balance state in each corner phase (sample weights = dt)."""
    t = as_array("t_s", t_s, (None,))
    ph = np.asarray(phase)
    fl = np.asarray(flag)
    dt = np.gradient(t) if t.size > 1 else np.ones_like(t)
    table = np.zeros((3, 3))
    for p in range(3):
        for s in range(3):
            table[p, s] = dt[(ph == p) & (fl == s)].sum()
    secs = table.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = table / secs[:, None]
    return PhaseBalance(frac, secs)
