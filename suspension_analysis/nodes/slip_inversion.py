"""``slip_inversion``: tyre slip per corner from the estimated forces, live.

Subscribes ``/chassis/corner_loads`` and ``/fusion/odometry``; publishes ``/tyres/slip`` and
``/diagnostics``. Corner loads are buffered (bounded) and matched to the odometry by stamp. Event-driven
and per sample: the message that completes a pair (normally the CornerLoads, whose odometry came straight
from the fusion earlier) is inverted in its callback by :class:`~suspension_analysis.tyre.tracking.SlipTracker`
(warm-started Newton on the offline MF 6.1 equations, ~10-30 us per corner; the full vectorised inverse
for a corner without a warm start or with a saturated target) and published at once. When several pairs
complete together (a backlog: odometry late, a stalled callback) and they number at least
``batch_min_samples``, they are inverted in one vectorised
:func:`~suspension_analysis.chassis.slip.invert_slip` call (the tracker is seeded from its last row).
Corner loads wait for their odometry while it flows (a message within ``stream_timeout_s`` of wall time;
also before the first one) and at most ``max_wait_s`` of wall time since they arrived; a worker thread
looks every 0.1 s (and when a callback found the inversion busy), so the last loads of a session go out
even when nothing else comes; ``min_batch_interval_s`` bounds its rounds per second.
Inputs are read from the raw bytes, the output written into a preallocated serialised message
(:mod:`suspension_analysis.nodes.cdr`). Camber is the vehicle file's static camber plus the body roll
from the odometry times ``camber_roll_factor``. No physics here.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from suspension_analysis_msgs.msg import CornerLoads, TyreSlip

from suspension_analysis.chassis.model import ISO_CAMBER_SIGN
from suspension_analysis.chassis.slip import invert_slip
from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.nodes import cdr
from suspension_analysis.nodes.common import publish_status, run_node, sensor_qos, stamp_to_ns
from suspension_analysis.nodes.sync import (
    BatchNode,
    StampBuffer,
    buffer_values,
    dds_matches,
    flowing,
    pop_ready,
)
from suspension_analysis.tyre.model import load_tir
from suspension_analysis.tyre.tracking import SlipTracker, TrackedSlip

_LOADS = struct.Struct("<24d")  # CornerLoads body: fz, fx, fy, fz_std, fx_std, fy_std (4 each), then 2 more
_SLIPS = struct.Struct("<16d")  # TyreSlip body: slip angle, ratio, their std (4 each) ...
_SAT = struct.Struct("<4?")  # ... saturated (bool[4], bytes 128-131), padding ...
_GRIP = struct.Struct("<4d")  # ... grip utilisation (float64[4], bytes 136-167)
_MAX = 1.7976931348623157e308


def _clean(x: float, nan: float) -> float:
    """``np.nan_to_num`` of one float: NaN -> ``nan``, +-inf -> +-largest float (as the batch path)."""
    if x != x:
        return nan
    if x == math.inf:
        return _MAX
    if x == -math.inf:
        return -_MAX
    return x


def _odometry_ok(q: Sequence[float], v: Sequence[float], w: Sequence[float]) -> bool:
    """Every value finite and the quaternion of norm 1 within 1e-3 (nodes.sync.finite/unit_quaternion,
    on plain floats: the numpy versions cost ~70 us per message)."""
    try:
        if not all(math.isfinite(c) for c in (*q, *v, *w)):
            return False
        return len(q) == 4 and abs(math.sqrt(sum(c * c for c in q)) - 1.0) <= 1e-3
    except TypeError:
        return False


def _roll(q: Sequence[float]) -> float:
    """Roll (rad) of the body from its quaternion (x, y, z, w): the third angle of the intrinsic ZYX
    sequence, as ``Rotation.from_quat(q).as_euler("ZYX")[2]``; written out because scipy costs ~20 us per
    call. atan2(2 (w x + y z), w^2 - x^2 - y^2 + z^2) is scale invariant, like scipy's normalisation."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * x + y * z), w * w - x * x - y * y + z * z)


class SlipInversion(BatchNode, Node):
    """The live slip-inversion node."""

    def __init__(self) -> None:
        super().__init__("slip_inversion")
        p = self.declare_parameter
        vehicle_file = str(p("vehicle_file", "").value)
        tir_front = str(p("tir_front", "").value)
        tir_rear = str(p("tir_rear", "").value)
        period = float(p("min_batch_interval_s", 0.05).value)
        self.tol_ns = int(float(p("sync_tolerance_s", 0.02).value) * 1e9)
        self.max_wait_ns = int(float(p("max_wait_s", 1.0).value) * 1e9)  # wall time
        self.stream_timeout_ns = int(float(p("stream_timeout_s", 0.5).value) * 1e9)  # wall time
        self.camber_roll_factor = float(p("camber_roll_factor", 1.0).value)
        self.min_speed = float(p("min_speed_mps", 2.0).value)
        depth = int(p("buffer_length", 2000).value)
        self.batch_min = int(p("batch_min_samples", 32).value)
        if period < 0:
            raise SuspensionAnalysisError("slip_inversion: min_batch_interval_s must be >= 0")
        if self.batch_min < 2:
            raise SuspensionAnalysisError("slip_inversion: batch_min_samples must be >= 2")
        self.vehicle = load_vehicle(vehicle_file or None)
        files = self.vehicle.tyres.tir_files
        self.tyre_front = load_tir(tir_front or files[0])
        self.tyre_rear = load_tir(tir_rear or files[1])
        self.tracker = SlipTracker(
            self.tyre_front,
            self.tyre_rear,
            [float(x) for x in self.vehicle.tyres.pressure_pa],
            min_speed_mps=self.min_speed,
        )
        self._corner_y = tuple(float(c) for c in self.vehicle.geometry.corners_m[:, 1])
        self._camber0 = tuple(float(c) for c in ISO_CAMBER_SIGN * self.vehicle.suspension.static_camber_rad)
        self.loads = StampBuffer(depth)
        self.odom = StampBuffer(depth)
        self.counts = {
            "loads_bad": 0,
            "odom_bad": 0,
            "published": 0,
            "no_odometry": 0,
            "saturated": 0,
            "worker_errors": 0,
        }
        qos = sensor_qos(int(p("qos_depth", 1000).value))
        self.sub_loads = self.create_subscription(
            CornerLoads, "/chassis/corner_loads", self.on_loads_raw, qos, raw=True
        )
        self.sub_odom = self.create_subscription(
            Odometry, "/fusion/odometry", self.on_odom_raw, qos, raw=True
        )
        self._odom_seen_ns: int | None = None  # monotonic_ns of the last accepted odometry
        sample = TyreSlip()
        sample.header.frame_id = "base_link"
        self._out = cdr.Template(sample)
        self._frame_id = "base_link"
        self.pub = self.create_publisher(TyreSlip, "/tyres/slip", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self.diagnostics)
        self._lock = threading.Lock()
        self._round = threading.Lock()
        self.start_batch_worker(lambda: bool(self.loads.stamps), period, "worker_errors", "slip batch")

    def destroy_node(self) -> None:
        self.batch_worker.shutdown()
        super().destroy_node()

    def _odom_flowing(self, now_ns: int) -> bool:
        """Do corner loads wait for their odometry? While it flows; before the first one too."""
        return flowing(self._odom_seen_ns, now_ns, self.stream_timeout_ns, before_first=True)

    def _push_loads(self, ns: int, rows: tuple[Sequence[float], ...]) -> None:
        """Buffer (fx, fy, fz, fx_std, fy_std), each 4 floats, and invert what is complete."""
        with self._lock:
            ok = self.loads.push(ns, (rows, time.monotonic_ns()))
        if not ok:
            self.counts["loads_bad"] += 1
        else:
            self._inline()

    def _push_odom(self, ns: int, value: tuple[Any, Any, Any]) -> None:
        ok = _odometry_ok(*value)
        if ok:
            with self._lock:
                ok = self.odom.push(ns, value)
                if ok:
                    self._odom_seen_ns = time.monotonic_ns()
        if not ok:
            self.counts["odom_bad"] += 1
        elif self.loads.stamps:  # loads waiting for this odometry
            self._inline()

    def _inline(self) -> None:
        """Invert and publish, in this callback, whatever is complete; if the worker is inverting a
        batch right now, leave it to the worker (woken: its next round takes it)."""
        if not self._round.acquire(blocking=False):
            self.batch_worker.wake()
            return
        try:
            with self._lock:
                items, stamps, odom = self._take_ready()
            if items:
                self._invert(items, stamps, odom)
        except Exception as exc:  # as the worker: a bad sample must not kill the callback
            self._batch_failed(exc)
        finally:
            self._round.release()

    def on_loads_raw(self, raw: bytes) -> None:
        try:
            ns, pos = cdr.header(raw)
            base = 4 + ((pos - 4 + 7) & -8)
            if base + 256 > len(raw):
                raise cdr.CdrError("truncated CornerLoads")
            # fz, fx, fy, fz_std, fx_std, fy_std, fz_model, fz_pot (each 4): keep fx, fy, fz, fx_std, fy_std
            v = _LOADS.unpack_from(raw, base)
        except cdr.CdrError:
            self.counts["loads_bad"] += 1
            return
        self._push_loads(ns, (v[4:8], v[8:12], v[0:4], v[16:20], v[20:24]))

    def on_odom_raw(self, raw: bytes) -> None:
        try:
            ns, quat, twist = cdr.odometry(raw)
        except cdr.CdrError:
            self.counts["odom_bad"] += 1
            return
        self._push_odom(ns, (quat, twist[0:3], twist[3:6]))

    def on_loads(self, msg: CornerLoads) -> None:
        """Deserialised variants of the callbacks (tests, tools); the node subscribes the raw ones."""
        rows = tuple(
            tuple(float(x) for x in a) for a in (msg.fx_n, msg.fy_n, msg.fz_n, msg.fx_std_n, msg.fy_std_n)
        )
        if any(len(r) != 4 for r in rows):
            self.counts["loads_bad"] += 1
            return
        self._push_loads(stamp_to_ns(msg.header.stamp), rows)

    def on_odom(self, msg: Odometry) -> None:
        q, v, w = msg.pose.pose.orientation, msg.twist.twist.linear, msg.twist.twist.angular
        self._push_odom(stamp_to_ns(msg.header.stamp), ((q.x, q.y, q.z, q.w), (v.x, v.y, v.z), (w.x, w.y, w.z)))

    def _take_ready(self) -> tuple[list[Any], list[int], list[Any]]:
        """Pop the corner loads, in stamp order, whose odometry is known: an odometry at or after the
        stamp has arrived (stamps only increase: the nearest within ``sync_tolerance_s`` is final, or
        none), or the odometry is not flowing (:meth:`_odom_flowing`), or the loads waited ``max_wait_s``
        of wall time (then the nearest buffered odometry, if within tolerance). Call with the lock held."""
        loads, odom = self.loads, self.odom
        if not loads.stamps:
            return [], [], []
        now = time.monotonic_ns()
        streams = [(odom.newest(), self._odom_flowing(now))]
        values, ts = pop_ready(loads, lambda v: v[1], streams, now, self.max_wait_ns)
        items = [rows for rows, _ in values]
        od = [odom.find(s, self.tol_ns) for s in ts]
        return items, ts, od

    def process(self) -> None:
        """Invert and publish every buffered corner-loads message whose odometry has arrived."""
        with self._round:
            with self._lock:  # take the batch out under the lock; the inversion runs without it
                items, stamps, odom = self._take_ready()
            if items:
                self._invert(items, stamps, odom)

    def _invert(self, items: list[Any], stamps: list[int], odom: list[Any]) -> None:
        """Per sample with the tracker, or (``batch_min_samples`` or more at once) one vectorised call."""
        if len(items) >= self.batch_min:
            self._invert_batch(items, stamps, odom)
            return
        out, pub = self._out, self.pub
        buf, base = out.buf, out.base
        for rows, stamp, od in zip(items, stamps, odom, strict=True):
            try:
                r = self._track(rows, stamp, od)
            except Exception as exc:  # one bad sample must not take the rest of the round with it
                self._batch_failed(exc)
                continue
            if any(r.saturated):
                self.counts["saturated"] += 1
            out.stamp(stamp)
            _SLIPS.pack_into(buf, base, *r.slip_angle_rad, *r.slip_ratio, *r.slip_angle_std_rad, *r.slip_ratio_std)
            _SAT.pack_into(buf, base + 128, *r.saturated)
            _GRIP.pack_into(buf, base + 136, *r.grip_utilisation)
            pub.publish(bytes(buf))
            self.counts["published"] += 1

    def _track(self, rows: Sequence[Sequence[float]], stamp: int, od: Any) -> TrackedSlip:
        """One sample through the tracker: contact-point speeds and camber from the odometry (the batch
        path's rules: no odometry -> speed 0 -> undefined; NaN camber -> 0; NaN force std -> 1e3 N)."""
        fx, fy, fz, sx, sy = rows
        if od is None:
            self.counts["no_odometry"] += 1
            vx: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
            gamma: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
        else:
            q, v, w = od
            vx = [v[0] - w[2] * y for y in self._corner_y]  # (v + omega x r)_x at each contact point
            vx = [x if math.isfinite(x) else 0.0 for x in vx]
            roll = _roll(q)
            gamma = [_clean(c + self.camber_roll_factor * roll, 0.0) for c in self._camber0]
        return self.tracker.step(
            stamp, fx, fy, fz, gamma, vx, [_clean(x, 1e3) for x in sx], [_clean(x, 1e3) for x in sy]
        )

    def _invert_batch(self, items: list[Any], stamps: list[int], odom: list[Any]) -> None:
        k = len(items)
        have = np.array([o is not None for o in odom])
        self.counts["no_odometry"] += int((~have).sum())
        forces = np.array(items, np.float64).reshape(k, 5, 4)  # fx, fy, fz, fx_std, fy_std
        nan4 = np.full((k, 4), np.nan)
        vx, gamma = nan4.copy(), nan4.copy()
        if have.any():
            quat = np.array([o[0] for o in odom if o is not None])
            v = np.array([o[1] for o in odom if o is not None])
            w = np.array([o[2] for o in odom if o is not None])
            corners = self.vehicle.geometry.corners_m
            vx[have] = v[:, None, 0] - w[:, None, 2] * corners[None, :, 1]  # (v + omega x r)_x
            from scipy.spatial.transform import Rotation  # imported here: node start-up time, issue 8
            roll = Rotation.from_quat(quat).as_euler("ZYX")[:, 2]
            gamma[have] = (ISO_CAMBER_SIGN * self.vehicle.suspension.static_camber_rad)[
                None, :
            ] + self.camber_roll_factor * roll[:, None]
        slip = invert_slip(
            self.tyre_front,
            self.tyre_rear,
            forces[:, 0],
            forces[:, 1],
            forces[:, 2],
            np.nan_to_num(gamma),
            np.where(np.isfinite(vx), vx, 0.0),
            self.vehicle.tyres.pressure_pa,
            np.nan_to_num(forces[:, 3], nan=1e3),
            np.nan_to_num(forces[:, 4], nan=1e3),
            min_speed_mps=self.min_speed,
        )
        self.counts["saturated"] += int(slip.saturated.any(axis=1).sum())
        # warm starts for the next samples from the last row (none from a saturated corner)
        last_k = np.where(slip.saturated[-1], np.nan, slip.slip_ratio[-1])
        self.tracker.seed(stamps[-1], last_k.tolist(), slip.slip_angle_rad[-1].tolist())
        out = self._out
        body, base = out.body, out.base
        # TyreSlip body: 4 float64[4] arrays, bool[4] (bytes 128-131), padding, float64[4] grip.
        block = np.stack([slip.slip_angle_rad, slip.slip_ratio, slip.slip_angle_std_rad, slip.slip_ratio_std], 1)
        sat = slip.saturated.astype(np.uint8)
        for i in range(k):
            out.stamp(stamps[i])
            body[0:16] = block[i].reshape(-1)
            out.buf[base + 128 : base + 132] = sat[i].tobytes()
            body[17:21] = slip.grip_utilisation[i]
            self.pub.publish(out.bytes())
        self.counts["published"] += k

    def diagnostics(self) -> None:
        status = DiagnosticStatus(name="slip_inversion", hardware_id=self.vehicle.name)
        bad = sum(self.counts[k] for k in ("loads_bad", "odom_bad", "no_odometry", "worker_errors"))
        status.level = DiagnosticStatus.OK if not bad else DiagnosticStatus.WARN
        status.message = "ok" if not bad else "bad or unmatched input dropped"
        values = {
            **self.counts,
            **buffer_values({"loads": self.loads, "odom": self.odom}),
            **dds_matches({"loads": self.sub_loads, "odom": self.sub_odom}, {"slip": self.pub}),
        }
        publish_status(self, self.pub_diag, status, values)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run suspension_analysis slip_inversion``."""
    # the batch path (a backlog) needs scipy's Rotation for the odometry roll
    # (prefetched while DDS discovery runs, not in the first callback; issue 8)
    return run_node(SlipInversion, args, prefetch=("scipy.spatial.transform",))


if __name__ == "__main__":
    raise SystemExit(main())
