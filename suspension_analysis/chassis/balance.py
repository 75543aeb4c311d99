"""The car's balance: the steady-state understeer angle from the axle slip angles, and the study's
transient yaw-moment flag, with their values over the phases of each corner.

Understeer (:func:`understeer_angle`): the front axle's slip angle minus the rear axle's, each the mean
of its two wheels, signed by the turn direction so that positive is understeer in left and right turns
alike. In a steady corner of radius R the bicycle model gives ``delta = L / R + (alpha_f - alpha_r)``:
the slip difference is the steering the car needs beyond the geometric (Ackermann) angle, the balance
measure that stays non-zero in a steady corner (where the yaw moment is zero whatever the balance).
Slip angles follow the data contract: positive when the wheel points left of its velocity, so in a
left turn (yaw rate > 0) both axles' slip angles are positive.

Understeer angle from the steering (:func:`steer_understeer_angle`, when a steering angle is logged):
``sign(r) * (delta - L * r / V)`` (SAE J266: the road-wheel angle beyond the geometric steer ``L / R``
of the path the car follows, ``r / V = 1 / R`` in a steady corner), ``delta`` the front road-wheel angle
(positive steering left, ISO 8855), ``L`` the wheelbase, ``r`` the yaw rate and ``V`` the speed. With
the small-angle bicycle kinematics (``alpha_f = delta - beta - a r / V``, ``alpha_r = -beta + b r / V``)
it equals the axle slip difference above at every instant, so the two measures read alike; this one
needs no tyre model. Below :data:`STEER_SPEED_MIN_MPS` it is NaN (``L r / V`` is undefined at rest).

Transient yaw moment flag (:func:`balance_flag`, the study's method): values follow
``suspension_analysis_msgs/msg/ChassisState``: 0 neutral, 1 understeer, 2 oversteer. The yaw moment
about the CoG (``Izz`` times the yaw acceleration) is signed against the direction of the turn: a
moment turning the car further into the turn (same sign as the yaw rate) beyond ``+threshold`` is
oversteer, one resisting the turn beyond ``-threshold`` is understeer; on a straight
(``|r| < yaw_rate_min``) the car is neutral. It marks turn-in and unwind, not the steady balance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, same_length

BALANCE_NEUTRAL = 0
BALANCE_UNDERSTEER = 1
BALANCE_OVERSTEER = 2
BALANCE_NAMES: tuple[str, str, str] = ("neutral", "understeer", "oversteer")
STRAIGHT_YAW_RATE_RPS = 0.05
"""Yaw rate below which the car is on a straight, rad/s (the chassis options' default)."""
STEER_SPEED_MIN_MPS = 3.0
"""Speed below which the steering understeer angle is NaN, m/s (``L r / V`` at walking pace is noise)."""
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


def understeer_state(
    alpha_fl: Any, alpha_fr: Any, alpha_rl: Any, alpha_rr: Any, yaw_rate_rps: Any, yaw_rate_min_rps: float
) -> Any:
    """Understeer angle, rad, for plain floats (one sample, the live path) or equal-shaped arrays.

    ``sign(r) * ((alpha_fl + alpha_fr) / 2 - (alpha_rl + alpha_rr) / 2)``, 0 on a straight
    (``|r| < yaw_rate_min_rps``) and NaN where a slip angle is NaN. Written with operators only, so one
    sample costs no numpy call.
    """
    r = yaw_rate_rps
    turn = (1.0 * (r > 0) - 1.0 * (r < 0)) * (abs(r) >= yaw_rate_min_rps)
    return turn * (0.5 * (alpha_fl + alpha_fr) - 0.5 * (alpha_rl + alpha_rr))


def understeer_angle(
    slip_angle_rad: npt.ArrayLike, yaw_rate_rps: npt.ArrayLike, yaw_rate_min_rps: float = STRAIGHT_YAW_RATE_RPS
) -> F64:
    """(N,) understeer angle, rad (positive understeer, negative oversteer, either turn direction).

    Args:
        slip_angle_rad: (N, 4) slip angles fl, fr, rl, rr (contract sign: positive wheel left of its
            velocity), rad.
        yaw_rate_rps: (N,) yaw rate (body z, positive counter-clockwise seen from above), rad/s.
        yaw_rate_min_rps: below this yaw rate the car is on a straight (0), rad/s.
    """
    a = as_array("slip_angle_rad", slip_angle_rad, (None, 4))
    r = as_array("yaw_rate_rps", yaw_rate_rps, (None,))
    same_length(slip_angle_rad=a, yaw_rate_rps=r)
    return np.asarray(understeer_state(a[:, 0], a[:, 1], a[:, 2], a[:, 3], r, yaw_rate_min_rps), np.float64)


def _steer_understeer(delta: Any, r: Any, speed: Any, wheelbase_m: float, yaw_rate_min_rps: float) -> Any:
    """``sign(r) * (delta - L r / V)``, 0 on a straight: the one equation of the offline and live paths
    (operators only: plain floats or equal-shaped arrays; ``speed`` must not be 0)."""
    turn = (1.0 * (r > 0) - 1.0 * (r < 0)) * (abs(r) >= yaw_rate_min_rps)
    return turn * (delta - wheelbase_m * r / speed)


def steer_understeer_state(
    delta_road_rad: float,
    yaw_rate_rps: float,
    speed_mps: float,
    wheelbase_m: float,
    yaw_rate_min_rps: float = STRAIGHT_YAW_RATE_RPS,
    speed_min_mps: float = STEER_SPEED_MIN_MPS,
) -> float:
    """Steering understeer angle of one sample (the live path), rad: :func:`steer_understeer_angle`."""
    if not speed_mps >= speed_min_mps:  # also NaN speed
        return math.nan
    return float(_steer_understeer(delta_road_rad, yaw_rate_rps, speed_mps, wheelbase_m, yaw_rate_min_rps))


def steer_understeer_angle(
    delta_road_rad: npt.ArrayLike,
    yaw_rate_rps: npt.ArrayLike,
    speed_mps: npt.ArrayLike,
    wheelbase_m: float,
    yaw_rate_min_rps: float = STRAIGHT_YAW_RATE_RPS,
    speed_min_mps: float = STEER_SPEED_MIN_MPS,
) -> F64:
    """(N,) understeer angle from the steering, rad (positive understeer in either turn direction).

    Args:
        delta_road_rad: (N,) front road-wheel angle, rad, positive steering left (NaN: not logged).
        yaw_rate_rps: (N,) yaw rate (body z), rad/s. speed_mps: (N,) speed, m/s.
        wheelbase_m: wheelbase, m. yaw_rate_min_rps: below this the car is on a straight (0), rad/s.
        speed_min_mps: below this the angle is NaN, m/s.
    """
    d = as_array("delta_road_rad", delta_road_rad, (None,))
    r = as_array("yaw_rate_rps", yaw_rate_rps, (None,))
    v = as_array("speed_mps", speed_mps, (None,))
    same_length(delta_road_rad=d, yaw_rate_rps=r, speed_mps=v)
    fast = v >= speed_min_mps
    out = np.full(d.shape, np.nan)
    out[fast] = _steer_understeer(d[fast], r[fast], v[fast], wheelbase_m, yaw_rate_min_rps)
    return out


def phase_understeer(t_s: npt.ArrayLike, phase: npt.ArrayLike, understeer_rad: npt.ArrayLike) -> F64:
    """(3,) time-weighted mean understeer angle (rad) over the entry, apex and exit phases.

    Sample weights are ``dt``; samples with a NaN angle are left out; NaN where a phase has none.
    """
    t = as_array("t_s", t_s, (None,))
    ph = np.asarray(phase)
    u = np.asarray(understeer_rad, np.float64)
    dt = np.gradient(t) if t.size > 1 else np.ones_like(t)
    out = np.full(3, np.nan)
    for p in range(3):
        m = (ph == p) & np.isfinite(u)
        if dt[m].sum() > 0:
            out[p] = float(np.sum(dt[m] * u[m]) / dt[m].sum())
    return out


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
