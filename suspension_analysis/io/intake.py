"""The intake stage: a bag's input streams made into clean, time-ordered arrays, with what was repaired.

Real loggers stamp on arrival, drop samples, repeat them and deliver them out of order. Before any model
sees a stream, :func:`clean_session` applies to each topic, in this order (pure numpy, vectorised):

1. **non-finite**: a sample whose used fields (IMU rate and specific force; fix latitude, longitude,
   altitude unless the fix says "no fix"; GPS velocity; every potentiometer; the steering angle) are NaN
   or Inf is dropped
   (``nonfinite_dropped``).
   Where the rest of the sample is usable only the bad field goes (``nonfinite_fields``): a fix or
   velocity covariance becomes "unknown" (the fusion then uses its configured sigma), one corner's
   potentiometer becomes NaN (that corner's interpolation skips it).
2. **absurd stamps**: stamps are grouped where consecutive sorted stamps lie within
   :data:`ABSURD_GAP_NS` of each other; the group holding most samples is the session, the others are a
   clock years off, zero or negative (``absurd_stamp``, dropped).
3. **clock jumps back**: in arrival (log) order, a stamp more than :data:`JUMP_BACK_NS` older than the
   previous one starts a new clock epoch (a restarted source, a looped replay, a GPS-time correction).
   Samples of a later epoch whose stamps do not lie after everything before it are dropped
   (``clock_jump``): sorting them in would interleave two clocks. A single message arriving more than
   1 s late is such an epoch of its own, and is counted here too.
4. **order**: a sample older than one that arrived before it is counted (``out_of_order``), then the
   stream is sorted by ``header.stamp`` (stable: arrival order among equal stamps).
5. **repeated stamps**: a sample with the stamp of the one before it is dropped, as ``duplicate`` when its
   payload is identical (NaN equal to NaN) and as ``stamp_repeated`` (first kept) when it differs.
6. **gaps**: after this every step is strictly positive. Steps longer than :data:`GAP_PERIODS` times the
   median step are flagged (``gaps``, ``longest_gap_s``); no rows are invented inside them. An IMU gap
   up to :data:`SPLIT_GAP_S` is bridged by the models (the filters integrate over the real step); a
   longer one (``splits``) cuts the session into segments (:func:`split_session`), each analysed on
   its own, laps not counted across a cut.

Every count is per topic and per kind (:class:`StreamRepairs`), for ``summary.json`` (``input_repairs``)
and the report. :func:`suspension_analysis.stamps.stamp_verdict` is the per-message rule of steps 3-5
for a stream that arrives one message at a time (the live nodes' stamp buffers, ``nodes.sync``), with
the same :data:`JUMP_BACK_NS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from suspension_analysis.io.arrays import (
    COVARIANCE_TYPE_UNKNOWN,
    ImuArrays,
    NavSatFixArrays,
    SessionArrays,
    SteerArrays,
    TravelArrays,
    TwistArrays,
)
from suspension_analysis.stamps import ACCEPT, JUMP, JUMP_BACK_NS, LATE, REPEATED, stamp_verdict
from suspension_analysis.topics import ROLE_TOPICS

__all__ = ["ACCEPT", "JUMP", "JUMP_BACK_NS", "LATE", "REPEATED", "SPLIT_GAP_S", "StreamRepairs",
           "clean_session", "imu_segments", "order_stream", "split_session", "stamp_verdict", "take_rows"]

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]

ABSURD_GAP_NS = 3600 * 1_000_000_000
"""Stamps further than this (1 h) from every other stamp of the session are a clock off, not data."""
GAP_PERIODS = 5.0
"""A step longer than this many median steps is a gap (flagged, never filled)."""

SPLIT_GAP_S = 1.0
"""An IMU gap longer than this (s) splits the session into segments (:func:`split_session`)."""

KINDS = ("nonfinite_dropped", "nonfinite_fields", "absurd_stamp", "clock_jump", "out_of_order",
         "duplicate", "stamp_repeated", "gaps", "splits")
"""The repair kinds, in the order of the stage."""

@dataclass
class StreamRepairs:
    """What the intake did to one topic.

    Attributes:
        received: messages in the bag. kept: messages passed on.
        counts: repair kind (:data:`KINDS`) -> number of messages (``gaps``: number of gaps).
        longest_gap_s: the longest step flagged as a gap, s (0 without gaps).
        median_period_s: median step between kept stamps, s (NaN with fewer than 2).
    """

    received: int = 0
    kept: int = 0
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(KINDS, 0))
    longest_gap_s: float = 0.0
    median_period_s: float = float("nan")

    @property
    def repaired(self) -> bool:
        """True when anything was dropped, re-sorted, blanked or flagged."""
        return any(self.counts.values())

    def as_dict(self) -> dict[str, Any]:
        """``{"received", "kept", <kind>: count ..., "longest_gap_s", "median_period_s"}`` (JSON-ready)."""
        period = self.median_period_s
        return {"received": self.received, "kept": self.kept, **self.counts,
                "longest_gap_s": self.longest_gap_s,
                "median_period_s": None if not np.isfinite(period) else period}


def _same_rows(a: F64, b: F64) -> B:
    """(N,) rows of ``a`` equal to those of ``b``, NaN equal to NaN."""
    eq = (a == b) | (np.isnan(a) & np.isnan(b))
    return np.all(eq.reshape(len(a), -1), axis=1)


def _session_cluster(stamp_ns: I64) -> B:
    """(N,) stamps in the largest group whose sorted neighbours lie within :data:`ABSURD_GAP_NS`."""
    ok = stamp_ns > 0
    if not ok.any():
        return ok
    order = np.argsort(stamp_ns, kind="stable")
    s = stamp_ns[order]
    group = np.concatenate([[0], np.cumsum(np.diff(s) > ABSURD_GAP_NS)])
    group[s <= 0] = -1
    valid = group >= 0
    best = np.bincount(group[valid]).argmax()
    out = np.zeros(stamp_ns.size, bool)
    out[order] = group == best
    return out


def order_stream(stamp_ns: I64, payload: F64, usable: B, nominal_gaps: bool = True,
                 split_gap_s: float | None = None) -> tuple[I64, StreamRepairs]:
    """Steps 1-6 of the module docstring on one stream.

    Args:
        stamp_ns: (N,) ``header.stamp`` in arrival (log) order, ns.
        payload: (N, k) the used fields, to tell exact duplicates from different samples at one stamp.
        usable: (N,) False where a used field is non-finite and the sample cannot be used.
        nominal_gaps: flag gaps (steps > :data:`GAP_PERIODS` median steps).
        split_gap_s: count the steps longer than this (s) as ``splits``; ``None``: not counted.

    Returns:
        (M,) indices into the input of the samples kept, in stamp order (strictly increasing stamps),
        and the counts.
    """
    n = int(stamp_ns.size)
    rep = StreamRepairs(received=n)
    c = rep.counts
    idx = np.flatnonzero(usable)
    c["nonfinite_dropped"] = n - idx.size
    s = stamp_ns[idx]
    # 2. absurd stamps
    cluster = _session_cluster(s)
    c["absurd_stamp"] = int(idx.size - cluster.sum())
    idx, s = idx[cluster], s[cluster]
    # 3. clock epochs in arrival order
    if s.size > 1:
        d = np.diff(s)
        jumps = np.flatnonzero(d < -JUMP_BACK_NS) + 1
        if jumps.size:
            starts = np.concatenate([[0], jumps])
            epoch = np.zeros(s.size, np.int64)
            epoch[jumps] = 1
            epoch = np.cumsum(epoch)
            emax = np.maximum.reduceat(s, starts)
            prior = np.concatenate([[np.iinfo(np.int64).min], np.maximum.accumulate(emax)[:-1]])
            keep = s > prior[epoch]
            c["clock_jump"] = int(s.size - keep.sum())
            idx, s = idx[keep], s[keep]
    # 4. order: late arrivals counted, then a stable sort by stamp
    if s.size > 1:
        running = np.maximum.accumulate(s)
        c["out_of_order"] = int(np.count_nonzero(s[1:] < running[:-1]))
        if c["out_of_order"]:
            order = np.argsort(s, kind="stable")
            idx, s = idx[order], s[order]
    # 5. repeated stamps: compare with the first sample of the stamp
    if s.size > 1:
        same = np.concatenate([[False], s[1:] == s[:-1]])
        if same.any():
            pos = np.arange(s.size)
            first = np.maximum.accumulate(np.where(same, 0, pos))
            p = payload[idx]
            exact = _same_rows(p, p[first])
            c["duplicate"] = int(np.count_nonzero(same & exact))
            c["stamp_repeated"] = int(np.count_nonzero(same & ~exact))
            idx, s = idx[~same], s[~same]
    # 6. gaps (flagged only)
    if s.size > 1:
        dt = np.diff(s)
        median = float(np.median(dt))
        rep.median_period_s = median * 1e-9
        if nominal_gaps:
            gap = dt > GAP_PERIODS * median
            c["gaps"] = int(np.count_nonzero(gap))
            rep.longest_gap_s = float(dt[gap].max()) * 1e-9 if c["gaps"] else 0.0
        if split_gap_s is not None:
            c["splits"] = int(np.count_nonzero(dt > split_gap_s * 1e9))
    rep.kept = int(idx.size)
    return idx.astype(np.int64), rep


T = TypeVar("T", ImuArrays, NavSatFixArrays, TwistArrays, TravelArrays, SteerArrays)


def take_rows(arrays: T, rows: I64) -> T:
    """A copy of ``arrays`` holding only ``rows`` (every per-message array field indexed)."""
    n = len(arrays)
    changes = {f.name: getattr(arrays, f.name)[rows] for f in fields(arrays)
               if isinstance(getattr(arrays, f.name), np.ndarray) and getattr(arrays, f.name).shape[:1] == (n,)}
    return replace(arrays, **changes)


def _finite_rows(*arrays: npt.NDArray[Any]) -> B:
    out = np.ones(len(arrays[0]), bool)
    for a in arrays:
        out &= np.all(np.isfinite(np.asarray(a, np.float64).reshape(len(a), -1)), axis=1)
    return out


def clean_imu(imu: ImuArrays) -> tuple[ImuArrays, StreamRepairs]:
    """IMU: a sample is dropped where its rate or specific force is non-finite (the orientation is not used)."""
    payload = np.concatenate([imu.angular_velocity, imu.linear_acceleration], axis=1)
    rows, rep = order_stream(imu.stamp_ns, payload, _finite_rows(payload), split_gap_s=SPLIT_GAP_S)
    return (imu if _unchanged(rows, len(imu)) else take_rows(imu, rows)), rep


def clean_fix(fix: NavSatFixArrays) -> tuple[NavSatFixArrays, StreamRepairs]:
    """Fix: dropped where latitude, longitude or altitude is non-finite in a message that claims a fix; a
    no-fix message (``status < 0``, NaN position as drivers send it) is kept as such (the fusion counts
    it and uses it for nothing else); a non-finite covariance alone becomes ``COVARIANCE_TYPE_UNKNOWN``
    (the fusion's configured sigma)."""
    payload = np.stack([fix.latitude_deg, fix.longitude_deg, fix.altitude_m, fix.status.astype(float)], axis=1)
    payload = np.concatenate([payload, fix.position_covariance], axis=1)
    usable = _finite_rows(payload[:, :3]) | (fix.status < 0)
    rows, rep = order_stream(fix.stamp_ns, payload, usable)
    out = fix if _unchanged(rows, len(fix)) else take_rows(fix, rows)
    bad_cov = ~_finite_rows(out.position_covariance) & (out.position_covariance_type != COVARIANCE_TYPE_UNKNOWN)
    if bad_cov.any():
        rep.counts["nonfinite_fields"] = int(bad_cov.sum())
        cov_type = out.position_covariance_type.copy()
        cov_type[bad_cov] = COVARIANCE_TYPE_UNKNOWN
        cov = out.position_covariance.copy()
        cov[bad_cov] = 0.0
        out = replace(out, position_covariance=cov, position_covariance_type=cov_type)
    return out, rep


def clean_vel(vel: TwistArrays) -> tuple[TwistArrays, StreamRepairs]:
    """GPS velocity: dropped where the linear velocity is non-finite; a non-finite covariance alone is
    zeroed (unknown: the fusion's ``gps_vel_sigma_mps``)."""
    payload = np.concatenate([vel.linear, vel.covariance], axis=1)
    rows, rep = order_stream(vel.stamp_ns, payload, _finite_rows(vel.linear))
    out = vel if _unchanged(rows, len(vel)) else take_rows(vel, rows)
    bad_cov = ~_finite_rows(out.covariance)
    if bad_cov.any():
        rep.counts["nonfinite_fields"] = int(bad_cov.sum())
        cov = out.covariance.copy()
        cov[bad_cov] = 0.0
        out = replace(out, covariance=cov)
    return out, rep


def clean_travel(travel: TravelArrays) -> tuple[TravelArrays, StreamRepairs]:
    """Potentiometers: a non-finite corner is NaN (that corner only; ``nonfinite_fields`` counts the
    values that were Inf, or NaN in a message that has other corners); a message without any finite
    corner is dropped."""
    pos = np.asarray(travel.position_m, np.float64)
    finite = np.isfinite(pos)
    usable: B = np.asarray(finite.any(axis=1), bool)
    rows, rep = order_stream(travel.stamp_ns, pos, usable)
    out = travel if _unchanged(rows, len(travel)) else take_rows(travel, rows)
    kept_pos = out.position_m
    bad = ~np.isfinite(kept_pos)
    rep.counts["nonfinite_fields"] = int(np.count_nonzero(bad))
    inf = np.isinf(kept_pos)
    if inf.any():
        kept_pos = kept_pos.copy()
        kept_pos[inf] = np.nan
        out = replace(out, position_m=kept_pos)
    return out, rep


def clean_steer(steer: SteerArrays) -> tuple[SteerArrays, StreamRepairs]:
    """Steering angle: dropped where the angle is non-finite (a JointState without the joint)."""
    payload = np.asarray(steer.angle_rad, np.float64).reshape(-1, 1)
    rows, rep = order_stream(steer.stamp_ns, payload, _finite_rows(payload))
    return (steer if _unchanged(rows, len(steer)) else take_rows(steer, rows)), rep


def _unchanged(rows: I64, n: int) -> bool:
    return rows.size == n and (n == 0 or (rows[0] == 0 and bool(np.all(np.diff(rows) == 1))))


def clean_session(session: SessionArrays) -> SessionArrays:
    """``session`` with every stream through the intake (module docstring) and ``repairs`` filled:
    topic name (``session.topics``, the contract's where empty) -> :meth:`StreamRepairs.as_dict`."""
    names = {**ROLE_TOPICS, **session.topics}
    repairs: dict[str, StreamRepairs] = {}
    imu, repairs[names["imu"]] = clean_imu(session.imu)
    fix, repairs[names["fix"]] = clean_fix(session.fix)
    vel = travel = None
    if session.vel is not None:
        vel, repairs[names["vel"]] = clean_vel(session.vel)
    if session.travel is not None:
        travel, repairs[names["travel"]] = clean_travel(session.travel)
    steer = None
    if session.steer is not None:
        steer, repairs[names["steer"]] = clean_steer(session.steer)
    return replace(session, imu=imu, fix=fix, vel=vel, travel=travel, steer=steer,
                   repairs={topic: r.as_dict() for topic, r in repairs.items()})


def imu_segments(stamp_ns: npt.ArrayLike, split_gap_s: float = SPLIT_GAP_S) -> list[tuple[int, int]]:
    """``[(start, end), ...]`` row ranges [start, end) of the IMU stamps (N,) (ns, increasing) between
    steps longer than ``split_gap_s`` (s); one range for a session without such a gap."""
    s = np.asarray(stamp_ns, np.int64)
    if s.size == 0:
        return []
    cuts = (np.flatnonzero(np.diff(s) > split_gap_s * 1e9) + 1).tolist()
    bounds = [0, *cuts, int(s.size)]
    return list(zip(bounds[:-1], bounds[1:], strict=True))


def _between(arrays: T | None, lo_ns: int, hi_ns: int) -> T | None:
    if arrays is None:
        return None
    st = arrays.stamp_ns
    return take_rows(arrays, np.flatnonzero((st >= lo_ns) & (st <= hi_ns)).astype(np.int64))


def split_session(session: SessionArrays, split_gap_s: float = SPLIT_GAP_S) -> list[SessionArrays]:
    """``session`` cut at every IMU gap longer than ``split_gap_s`` (s): one :class:`SessionArrays` per
    segment, holding the IMU rows of the segment and the fix, velocity and travel messages stamped
    within its first and last IMU stamp (likewise the steering angle; a message inside the gap belongs
    to no segment). The streams
    must be time-ordered (through :func:`clean_session`). ``warnings``, ``topics`` and ``repairs`` are
    the session's."""
    ranges = imu_segments(session.imu.stamp_ns, split_gap_s)
    if len(ranges) <= 1:
        return [session]
    out = []
    for a, b in ranges:  # one iteration per segment
        imu = take_rows(session.imu, np.arange(a, b, dtype=np.int64))
        lo, hi = int(imu.stamp_ns[0]), int(imu.stamp_ns[-1])
        fix = _between(session.fix, lo, hi)
        assert fix is not None
        out.append(replace(session, imu=imu, fix=fix, vel=_between(session.vel, lo, hi),
                           travel=_between(session.travel, lo, hi), steer=_between(session.steer, lo, hi)))
    return out
