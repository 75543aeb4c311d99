"""``slip_inversion``: tyre slip per corner from the estimated forces, live.

Subscribes ``/chassis/corner_loads`` (the one 1 kHz stream: each message carries, besides the forces,
the body velocity and angular velocity of the odometry the load estimator matched to its stamp and the
roll relative to the road of its chassis state) and (optional) the steering angle
``/vehicle/steering_angle`` (``std_msgs/Float64``, or ``sensor_msgs/JointState`` with
``steer_type:=JointState``: the vehicle file's ``steering.joint_name``, else ``position[0]``); publishes
``/tyres/slip`` (with the understeer angles of :mod:`suspension_analysis.chassis.balance`: the axle slip
difference and, while the steering angle flows, ``delta - L r / V`` from the latest one) and
``/diagnostics``. Event-driven and per sample: each corner-loads message is inverted in its callback by
:class:`~suspension_analysis.tyre.tracking.SlipTracker` (warm-started Newton on the offline MF 6.1
equations, ~10-30 us per corner; the full vectorised inverse for a corner without a warm start or with
a saturated target) and published at once. Messages that arrive while an inversion runs on the worker
thread are buffered (bounded) and taken together by its next round; at least ``batch_min_samples`` of
them go through one vectorised :func:`~suspension_analysis.chassis.slip.invert_slip` call (the tracker
is seeded from its last row). The worker looks every 0.1 s (and when a callback found the inversion
busy); ``min_batch_interval_s`` bounds its rounds per second.

Inputs are read from the raw bytes, the output written into a preallocated serialised message
(:mod:`suspension_analysis.nodes.cdr`). The contact-point speeds and the camber are the offline
pipeline's equations (:class:`~suspension_analysis.chassis.wheel.WheelKinematics`): static camber plus
``camber_roll_factor`` times the message's roll relative to the road (the ride-height plane of the
potentiometers, without them the kinematic one, :mod:`suspension_analysis.chassis.ride_height`); a
sample with a NaN roll has the static camber, one with a NaN velocity (no odometry matched) an
undefined slip. The node converts, parameterises and publishes;
``vehicle_file``, ``tir_front`` and ``tir_rear`` unset are the bundled vehicle and its tyres
(:mod:`suspension_analysis.nodes.common`).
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
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from suspension_analysis_msgs.msg import CornerLoads, TyreSlip

from suspension_analysis.chassis.balance import (
    STRAIGHT_YAW_RATE_RPS,
    steer_understeer_angle,
    steer_understeer_state,
    understeer_angle,
    understeer_state,
)
from suspension_analysis.chassis.slip import invert_slip
from suspension_analysis.chassis.wheel import WheelKinematics
from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.nodes import cdr
from suspension_analysis.nodes.common import declare_vehicle, publish_status, run_node, sensor_qos, stamp_to_ns
from suspension_analysis.nodes.sync import (
    BatchNode,
    StampBuffer,
    buffer_values,
    dds_matches,
    flowing,
)
from suspension_analysis.topics import STEER_TOPIC
from suspension_analysis.tyre.model import load_tir
from suspension_analysis.tyre.tracking import SlipTracker, TrackedSlip

# CornerLoads body: fz, fx, fy, fz_std, fx_std, fy_std, fz_model, fz_potentiometer (4 each), then the
# velocity (3), angular velocity (3) and the road roll
_LOADS = struct.Struct("<39d")
_SLIPS = struct.Struct("<16d")  # TyreSlip body: slip angle, ratio, their std (4 each) ...
_SAT = struct.Struct("<4?")  # ... saturated (bool[4], bytes 128-131), padding ...
_GRIP = struct.Struct("<4d")  # ... grip utilisation (float64[4], bytes 136-167)
_UNDERSTEER = struct.Struct("<2d")  # ... understeer_rad, understeer_angle_rad (bytes 168-183)
STEER_TYPES = ("Float64", "JointState")
"""Values of the ``steer_type`` parameter: the message type of the steering angle."""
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


def _motion(vel: Sequence[float], rate: Sequence[float]) -> tuple[None, Sequence[float], Sequence[float]] | None:
    """A CornerLoads message's body velocity (3,) m/s and angular velocity (3,) rad/s as the (None,
    velocity, angular velocity) of a matched odometry, or None when any is not finite (the load
    estimator matched no odometry: the slip is undefined)."""
    if all(math.isfinite(c) for c in (*vel, *rate)):
        return None, vel, rate
    return None


VEHICLE_OVERRIDES: tuple[str, ...] = ("tir_front", "tir_rear")
"""The vehicle-file values this node takes as optional parameters (besides ``vehicle_file``)."""


class SlipInversion(BatchNode, Node):
    """The live slip-inversion node."""

    def __init__(self) -> None:
        super().__init__("slip_inversion")
        p = self.declare_parameter
        # vehicle_file, tir_front, tir_rear: the bundled vehicle and its tyres unless given (nodes.common)
        self.vehicle_setup = declare_vehicle(self, VEHICLE_OVERRIDES)
        self.vehicle = self.vehicle_setup.vehicle
        period = float(p("min_batch_interval_s", 0.05).value)
        self.stream_timeout_ns = int(float(p("stream_timeout_s", 0.5).value) * 1e9)  # wall time
        camber_roll_factor = float(p("camber_roll_factor", 1.0).value)
        self.min_speed = float(p("min_speed_mps", 2.0).value)
        depth = int(p("buffer_length", 2000).value)
        self.batch_min = int(p("batch_min_samples", 32).value)
        if period < 0:
            raise SuspensionAnalysisError("slip_inversion: min_batch_interval_s must be >= 0")
        if self.batch_min < 2:
            raise SuspensionAnalysisError("slip_inversion: batch_min_samples must be >= 2")
        self.tyre_front = load_tir(self.vehicle_setup.tir_front)
        self.tyre_rear = load_tir(self.vehicle_setup.tir_rear)
        self.tracker = SlipTracker(
            self.tyre_front,
            self.tyre_rear,
            [float(x) for x in self.vehicle.tyres.pressure_pa],
            min_speed_mps=self.min_speed,
        )
        # contact-point speeds and camber: the offline pipeline's equations
        self.wheels = WheelKinematics.of(self.vehicle, camber_roll_factor)
        self._wheelbase_m = self.vehicle.geometry.wheelbase_m  # a numpy mean per call: once, not per sample
        # (forces, odometry-like motion or None, road roll) per stamp, waiting for the inversion
        self.loads = StampBuffer(depth)
        self.counts = {
            "loads_bad": 0,
            "published": 0,
            "no_odometry": 0,
            "no_road_roll": 0,
            "saturated": 0,
            "worker_errors": 0,
        }
        steer_type = str(p("steer_type", STEER_TYPES[0]).value)
        if steer_type not in STEER_TYPES:
            raise SuspensionAnalysisError(
                f"slip_inversion: steer_type must be one of {', '.join(STEER_TYPES)}, got {steer_type!r}"
            )
        qos = sensor_qos(int(p("qos_depth", 1000).value))
        self.sub_loads = self.create_subscription(
            CornerLoads, "/chassis/corner_loads", self.on_loads_raw, qos, raw=True
        )
        sample = TyreSlip()
        sample.header.frame_id = "base_link"
        self._out = cdr.Template(sample)
        self._frame_id = "base_link"
        # The understeer fields of TyreSlip (bytes 168-183 of the body) are written when the message
        # has them (a build of suspension_analysis_msgs from this msg_defs).
        self._understeer_fields = self._out.body.size >= 23
        # The latest road-wheel angle (rad) and its wall arrival time: held while it flows.
        self._steer: tuple[float, int | None] = (math.nan, None)
        self.sub_steer = self.create_subscription(
            JointState if steer_type == "JointState" else Float64, STEER_TOPIC, self.on_steer, qos
        )
        self.pub = self.create_publisher(TyreSlip, "/tyres/slip", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self.diagnostics)
        # Understeer angle (chassis.balance, the offline equation) of the samples since the last
        # diagnostics: /chassis/state has no field for it, so it is published there.
        self._understeer_last = math.nan
        self._understeer_sum, self._understeer_n = 0.0, 0
        self._lock = threading.Lock()
        self._round = threading.Lock()
        self.start_batch_worker(lambda: bool(self.loads.stamps), period, "worker_errors", "slip batch")

    def destroy_node(self) -> None:
        self.batch_worker.shutdown()
        super().destroy_node()

    def _push_loads(
        self, ns: int, rows: tuple[Sequence[float], ...], motion: tuple[None, Any, Any] | None, roll: float
    ) -> None:
        """Buffer (fx, fy, fz, fx_std, fy_std), each 4 floats, with the motion (:func:`_motion`) and the
        road roll (rad, NaN: unknown) of the sample, and invert it."""
        with self._lock:
            ok = self.loads.push(ns, (rows, motion, roll))
        if not ok:
            self.counts["loads_bad"] += 1
        else:
            self._inline()

    def _inline(self) -> None:
        """Invert and publish, in this callback, whatever is buffered; if the worker is inverting a
        batch right now, leave it to the worker (woken: its next round takes it)."""
        if not self._round.acquire(blocking=False):
            self.batch_worker.wake()
            return
        try:
            with self._lock:
                items, stamps, odom, roll = self._take_ready()
            if items:
                self._invert(items, stamps, odom, roll)
        except Exception as exc:  # as the worker: a bad sample must not kill the callback
            self._batch_failed(exc)
        finally:
            self._round.release()

    def on_loads_raw(self, raw: bytes) -> None:
        try:
            ns, pos = cdr.header(raw)
            base = 4 + ((pos - 4 + 7) & -8)
            if base + _LOADS.size > len(raw):
                raise cdr.CdrError("truncated CornerLoads")
            v = _LOADS.unpack_from(raw, base)
        except cdr.CdrError:
            self.counts["loads_bad"] += 1
            return
        # keep fx, fy, fz, fx_std, fy_std (fz_model and fz_potentiometer are for the recorder)
        self._push_loads(ns, (v[4:8], v[8:12], v[0:4], v[16:20], v[20:24]), _motion(v[32:35], v[35:38]), v[38])

    def on_steer(self, msg: Float64 | JointState) -> None:
        """The steering angle (Float64 ``data``, or the JointState joint of the vehicle file), held as the
        road-wheel angle (the vehicle file's ratio, :meth:`Steering.road_wheel_rad`)."""
        if isinstance(msg, JointState):
            names, pos = list(msg.name), list(msg.position)
            joint = self.vehicle.steering.joint_name
            if joint is None:
                k = 0
            else:
                k = names.index(joint) if joint in names else len(pos)  # a message without the joint: NaN
            angle = float(pos[k]) if k < len(pos) else math.nan
        else:
            angle = float(msg.data)
        self._steer = (float(self.vehicle.steering.road_wheel_rad(angle)), time.monotonic_ns())

    def _steer_now(self) -> float:
        """The held road-wheel angle, rad, NaN when none arrived within ``stream_timeout_s`` of wall time."""
        angle, seen = self._steer
        return angle if flowing(seen, time.monotonic_ns(), self.stream_timeout_ns, before_first=False) else math.nan

    def on_loads(self, msg: CornerLoads) -> None:
        """Deserialised variant of the callback (tests, tools); the node subscribes the raw one."""
        rows = tuple(
            tuple(float(x) for x in a) for a in (msg.fx_n, msg.fy_n, msg.fz_n, msg.fx_std_n, msg.fy_std_n)
        )
        vel, rate = [float(x) for x in msg.velocity_mps], [float(x) for x in msg.angular_velocity_radps]
        if any(len(r) != 4 for r in rows) or len(vel) != 3 or len(rate) != 3:
            self.counts["loads_bad"] += 1
            return
        self._push_loads(stamp_to_ns(msg.header.stamp), rows, _motion(vel, rate), float(msg.roll_road_rad))

    def _take_ready(self) -> tuple[list[Any], list[int], list[Any], list[float | None]]:
        """Pop every buffered sample, in stamp order: (forces, stamps, motion or None, road roll or None
        for NaN); call with the lock held."""
        loads = self.loads
        if not loads.stamps:
            return [], [], [], []
        values, ts = list(loads.values), list(loads.stamps)
        loads.values.clear()
        loads.stamps.clear()
        items = [rows for rows, _, _ in values]
        od = [m for _, m, _ in values]
        roll = [None if r != r else r for _, _, r in values]
        return items, ts, od, roll

    def process(self) -> None:
        """Invert and publish every buffered corner-loads message."""
        with self._round:
            with self._lock:  # take the batch out under the lock; the inversion runs without it
                items, stamps, odom, roll = self._take_ready()
            if items:
                self._invert(items, stamps, odom, roll)

    def _invert(self, items: list[Any], stamps: list[int], odom: list[Any], roll: list[float | None]) -> None:
        """Per sample with the tracker, or (``batch_min_samples`` or more at once) one vectorised call."""
        if len(items) >= self.batch_min:
            self._invert_batch(items, stamps, odom, roll)
            return
        out, pub = self._out, self.pub
        buf, base = out.buf, out.base
        delta = self._steer_now()
        wheelbase = self._wheelbase_m
        for rows, stamp, od, phi in zip(items, stamps, odom, roll, strict=True):
            try:
                r = self._track(rows, stamp, od, phi)
            except Exception as exc:  # one bad sample must not take the rest of the round with it
                self._batch_failed(exc)
                continue
            if any(r.saturated):
                self.counts["saturated"] += 1
            yaw_rate = od[2][2] if od is not None else math.nan
            a = r.slip_angle_rad
            u = understeer_state(a[0], a[1], a[2], a[3], yaw_rate, STRAIGHT_YAW_RATE_RPS)
            self._add_understeer(u)
            out.stamp(stamp)
            _SLIPS.pack_into(buf, base, *r.slip_angle_rad, *r.slip_ratio, *r.slip_angle_std_rad, *r.slip_ratio_std)
            _SAT.pack_into(buf, base + 128, *r.saturated)
            _GRIP.pack_into(buf, base + 136, *r.grip_utilisation)
            if self._understeer_fields:
                speed = math.sqrt(sum(c * c for c in od[1])) if od is not None else math.nan
                _UNDERSTEER.pack_into(buf, base + 168, u, steer_understeer_state(delta, yaw_rate, speed, wheelbase))
            pub.publish(bytes(buf))
            self.counts["published"] += 1

    def _track(self, rows: Sequence[Sequence[float]], stamp: int, od: Any, roll: float | None) -> TrackedSlip:
        """One sample through the tracker: contact-point speeds from the matched motion and camber from
        the road roll (:class:`WheelKinematics`; the batch path's rules: no odometry -> speed 0 ->
        undefined; no road roll -> static camber; NaN force std -> 1e3 N)."""
        fx, fy, fz, sx, sy = rows
        wheels = self.wheels
        if od is None:
            self.counts["no_odometry"] += 1
            vx: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
        else:
            _, v, w = od
            vx = [x if math.isfinite(x) else 0.0 for x in wheels.contact_speed_sample(v, w)]
        if roll is None:
            self.counts["no_road_roll"] += 1
            roll = math.nan
        gamma = [_clean(g, 0.0) for g in wheels.camber_sample(roll)]
        return self.tracker.step(
            stamp, fx, fy, fz, gamma, vx, [_clean(x, 1e3) for x in sx], [_clean(x, 1e3) for x in sy]
        )

    def _invert_batch(self, items: list[Any], stamps: list[int], odom: list[Any], roll: list[float | None]) -> None:
        k = len(items)
        have = np.array([o is not None for o in odom])
        self.counts["no_odometry"] += int((~have).sum())
        self.counts["no_road_roll"] += sum(r is None for r in roll)
        forces = np.array(items, np.float64).reshape(k, 5, 4)  # fx, fy, fz, fx_std, fy_std
        vx = np.full((k, 4), np.nan)
        if have.any():
            v = np.array([o[1] for o in odom if o is not None])
            w = np.array([o[2] for o in odom if o is not None])
            vx[have] = self.wheels.contact_speed(v, w)
        gamma = self.wheels.camber(np.array([math.nan if r is None else r for r in roll]))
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
        yaw_rate = np.array([o[2][2] if o is not None else np.nan for o in odom], np.float64)
        under = understeer_angle(slip.slip_angle_rad, yaw_rate)
        for u in under.tolist():
            self._add_understeer(u)
        speed = np.array([math.sqrt(sum(c * c for c in o[1])) if o is not None else np.nan for o in odom])
        under_steer = steer_understeer_angle(np.full(k, self._steer_now()), yaw_rate, speed,
                                             self.vehicle.geometry.wheelbase_m)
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
            if self._understeer_fields:
                body[21], body[22] = under[i], under_steer[i]
            self.pub.publish(out.bytes())
        self.counts["published"] += k

    def _add_understeer(self, value: float) -> None:
        if math.isfinite(value):
            self._understeer_last = value
            self._understeer_sum += value
            self._understeer_n += 1

    def diagnostics(self) -> None:
        status = DiagnosticStatus(name="slip_inversion", hardware_id=self.vehicle.name)
        n = self._understeer_n
        understeer = {
            "understeer_rad": self._understeer_last,
            "understeer_mean_rad": self._understeer_sum / n if n else math.nan,
        }
        self._understeer_sum, self._understeer_n = 0.0, 0
        bad = sum(self.counts[k] for k in ("loads_bad", "no_odometry", "worker_errors"))
        status.level = DiagnosticStatus.OK if not bad else DiagnosticStatus.WARN
        status.message = "ok" if not bad else "bad or unmatched input dropped"
        values = {
            **self.counts,
            **understeer,
            **buffer_values({"loads": self.loads}),
            **dds_matches(
                {"loads": self.sub_loads, "steer": self.sub_steer},
                {"slip": self.pub},
            ),
        }
        publish_status(self, self.pub_diag, status, values)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run suspension_analysis slip_inversion``."""
    return run_node(SlipInversion, args)


if __name__ == "__main__":
    raise SystemExit(main())
