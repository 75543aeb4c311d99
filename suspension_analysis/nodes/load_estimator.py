"""``load_estimator``: corner loads, tyre forces, yaw balance and ride heights, live.

Subscribes ``/imu/data`` (master clock), ``/suspension/travel`` and ``/fusion/odometry``; publishes
``/chassis/corner_loads``, ``/chassis/state`` and ``/diagnostics``. Messages are buffered in bounded
deques and matched by stamp. Event-driven and inline: the message that completes a set (normally the
odometry the fusion publishes for an IMU stamp, the IMU and travel of that stamp being buffered
already) is followed, in its own callback, by the per-sample model
(:meth:`~suspension_analysis.chassis.live.LiveChassisEstimator.step`, ~0.02 ms) and the publish of
that sample, so the output leaves as soon as its input is complete (a thread hop would add its wake-up
latency). An IMU sample waits for the odometry and travel of its stamp only while that stream flows (a
message within ``stream_timeout_s`` of wall time) and at most ``max_wait_s`` of wall time since the
sample arrived; a worker thread looks every 0.1 s, so the last samples of a session go out even when
no further message comes (``min_batch_interval_s`` spaces its rounds). Waiting on wall time, not stamp
time: a replay faster than real time, or a reliable topic held back while DDS repeats a lost datagram,
must not cost the potentiometer loads (stamp time then runs ahead of the late stream). The 1 kHz topics
are read from the raw bytes and the outputs written into preallocated serialised messages
(:mod:`suspension_analysis.nodes.cdr`). The node converts messages, declares parameters, calls the
model and publishes; the equations (the model, the quaternion's up direction, and the roll and pitch
relative to the road of ``/chassis/state``, kinematic without potentiometers) are in
:mod:`suspension_analysis.chassis`.
``vehicle_file`` unset is the bundled vehicle (:mod:`suspension_analysis.nodes.common`).
"""

from __future__ import annotations

if __name__ == "__main__":  # run as a node: DDS discovery starts while the modules below import
    from suspension_analysis.nodes.common import early_init

    early_init("load_estimator")

import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from suspension_analysis_msgs.msg import ChassisState, CornerLoads

from suspension_analysis.chassis.frames import up_in_body
from suspension_analysis.chassis.live import LiveChassisEstimator
from suspension_analysis.chassis.model import ChassisOptions
from suspension_analysis.chassis.vehicle import imu_to_body
from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.nodes import cdr
from suspension_analysis.nodes.common import (
    declare_vehicle,
    optional_parameter,
    publish_status,
    run_node,
    sensor_qos,
    stamp_to_ns,
)
from suspension_analysis.nodes.sync import (
    BatchNode,
    StampBuffer,
    buffer_values,
    dds_matches,
    finite,
    flowing,
    pop_ready,
    unit_quaternion,
)

VEHICLE_OVERRIDES: tuple[str, ...] = ()
"""The vehicle-file values this node takes as optional parameters (besides ``vehicle_file``)."""


class LoadEstimator(BatchNode, Node):
    """The live chassis model node."""

    def __init__(self) -> None:
        super().__init__("load_estimator")
        p = self.declare_parameter
        # vehicle_file unset: the bundled vehicle (nodes.common: the optional-parameter rule)
        self.vehicle_setup = declare_vehicle(self, VEHICLE_OVERRIDES)
        self.vehicle = self.vehicle_setup.vehicle
        self.frame_id = str(p("frame_id", "base_link").value)
        imu_rate = float(p("imu_rate_hz", 200.0).value)
        period = float(p("min_batch_interval_s", 0.0).value)
        self.tol_ns = int(float(p("sync_tolerance_s", 0.02).value) * 1e9)
        self.travel_tol_ns = int(float(p("travel_max_age_s", 0.05).value) * 1e9)
        self.max_wait_ns = int(float(p("max_wait_s", 1.0).value) * 1e9)  # wall time
        self.stream_timeout_ns = int(float(p("stream_timeout_s", 0.5).value) * 1e9)  # wall time
        depth = int(p("buffer_length", 2000).value)
        self.imu_stall_s = float(p("imu_stall_s", 0.5).value)
        static_travel = optional_parameter(
            self, "static_damper_travel_m", "m, four damper readings at static load; unset: calibrate"
        )
        try:
            static = None if static_travel is None else [float(x) for x in static_travel]
        except (TypeError, ValueError):
            static = []
        if static is not None and len(static) != 4:
            raise SuspensionAnalysisError(
                f"load_estimator: static_damper_travel_m must be four readings in m, got {static_travel!r}"
            )
        model_mean_after_s = float(p("model_mean_after_s", 2.0).value)
        calibration_samples = int(p("calibration_samples", 100).value)
        options = ChassisOptions(
            balance_threshold_nm=float(p("balance_threshold_nm", 250.0).value),
            yaw_rate_min_rps=float(p("yaw_rate_min_rps", 0.05).value),
            alpha_cutoff_hz=float(p("alpha_cutoff_hz", 15.0).value),
            travel_cutoff_hz=float(p("travel_cutoff_hz", 60.0).value),
            standstill_speed_mps=float(p("standstill_speed_mps", 0.3).value),
            calibration_samples=calibration_samples,
            model_mean_after_s=model_mean_after_s,
            static_damper_travel_m=None if static is None else (static[0], static[1], static[2], static[3]),
        )
        if period < 0 or imu_rate <= 0:
            raise SuspensionAnalysisError("load_estimator: min_batch_interval_s must be >= 0, imu_rate_hz > 0")
        if not model_mean_after_s > 0.0 or calibration_samples < 1:
            raise SuspensionAnalysisError("load_estimator: model_mean_after_s must be > 0, calibration_samples >= 1")
        self.model = LiveChassisEstimator(self.vehicle, options, imu_rate)
        self.imu = StampBuffer(depth)
        self.travel = StampBuffer(depth)
        self.odom = StampBuffer(depth)
        self.counts = {
            "imu_bad": 0,
            "travel_bad": 0,
            "odom_bad": 0,
            "published": 0,
            "no_odometry": 0,
            "no_travel": 0,
            "model_errors": 0,
        }
        qos = sensor_qos(int(p("qos_depth", 1000).value))
        self.sub_imu = self.create_subscription(Imu, "/imu/data", self.on_imu_raw, qos, raw=True)
        self.sub_travel = self.create_subscription(
            JointState, "/suspension/travel", self.on_travel_raw, qos, raw=True
        )
        self.sub_odom = self.create_subscription(
            Odometry, "/fusion/odometry", self.on_odom_raw, qos, raw=True
        )
        # The car's own potentiometer names and the IMU mounting (vehicle file), as offline.
        self._pots = self.vehicle_setup.potentiometers
        self._read_travel = cdr.JointStateReader(tuple(self._pots.joint_names))
        self._pots_identity = self._pots.identity  # nothing to convert (a numpy check: once, not per message)
        rot = self.vehicle_setup.imu_rotation
        self._imu_rotation = None if np.array_equal(rot, np.eye(3)) else rot
        self.pub_loads = self.create_publisher(CornerLoads, "/chassis/corner_loads", qos)
        self.pub_state = self.create_publisher(ChassisState, "/chassis/state", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self.diagnostics)
        self._last_odom: tuple[Any, Any, Any] | None = None
        self._last_imu_wall: float | None = None  # monotonic time of the last /imu/data received
        # monotonic_ns of the last accepted travel / odometry message: is that stream flowing?
        self._travel_seen_ns: int | None = None
        self._odom_seen_ns: int | None = None
        # Preallocated serialised messages, refilled per publish (frame ids fixed): CornerLoads is the
        # header then 8 x float64[4], the matched velocity and angular velocity (float64[3] each) and the
        # road roll; ChassisState the header, yaw moment, the uint8 balance (7 bytes of padding), then 11
        # float64.
        loads, state = CornerLoads(), ChassisState()
        loads.header.frame_id = state.header.frame_id = self.frame_id
        self._loads_t, self._state_t = cdr.Template(loads), cdr.Template(state)
        if self._loads_t.body.size != 39 or self._state_t.body.size != 13:
            raise SuspensionAnalysisError("load_estimator: CornerLoads/ChassisState layout is not the expected one")
        self._balance_at = self._state_t.base + 8
        self._t0_ns: int | None = None  # model time is relative to the first stamp (full float precision)
        # Buffers are shared between the executor (callbacks) and the worker: one lock; a second one
        # makes a whole take-compute-publish round atomic (process() may also be called directly).
        self._lock = threading.Lock()
        self._round = threading.Lock()
        self.start_batch_worker(lambda: bool(self.imu.stamps), period, "model_errors", "chassis batch")

    def destroy_node(self) -> None:
        self.batch_worker.shutdown()
        super().destroy_node()

    # -------------------------------------------------------------- inputs
    def _flowing(self, now_ns: int) -> tuple[bool, bool]:
        """(odometry, travel): does an IMU sample wait for that stream? While it flows (a message
        within ``stream_timeout_s``). Odometry not seen yet counts as flowing (the fusion starts late, and
        without odometry no set is useful); travel not seen yet does not (a car may run without
        potentiometers)."""
        return (
            flowing(self._odom_seen_ns, now_ns, self.stream_timeout_ns, before_first=True),
            flowing(self._travel_seen_ns, now_ns, self.stream_timeout_ns, before_first=False),
        )

    def _push_imu(self, ns: int, w: Any, f: Any) -> None:
        if self._imu_rotation is not None:  # the vehicle file's IMU mounting, as offline
            w, f = imu_to_body(self._imu_rotation, w, f)
        self._last_imu_wall = time.monotonic()
        now = time.monotonic_ns()
        with self._lock:
            ok = finite(w, f) and self.imu.push(ns, (w, f, now))
        if not ok:
            self.counts["imu_bad"] += 1
        elif not all(self._flowing(now)):
            self._process_inline()  # a stream it would wait for is silent: the sample may be complete already

    def _push_travel(self, ns: int, x: list[float]) -> None:
        if not self._pots_identity:  # the logger's scale and sign (vehicle file), as offline
            x = [float(v) for v in self._pots.to_travel_m(x)]
        with self._lock:
            ok = self.travel.push(ns, x)
            if ok:
                self._travel_seen_ns = time.monotonic_ns()
        if not ok:
            self.counts["travel_bad"] += 1
        elif self._odometry_known():
            self._process_inline()

    def _odometry_known(self) -> bool:
        """Could the oldest buffered IMU sample be complete? Not while the odometry flows and none at or
        after its stamp has arrived: a travel message (normally ahead of the fusion's odometry of its
        stamp) then need not run the matching; the odometry's callback or the worker (a sample whose
        wait ran out) will."""
        stamps = self.imu.stamps
        if not stamps:
            return False
        return self.odom.newest() >= stamps[0] or not flowing(
            self._odom_seen_ns, time.monotonic_ns(), self.stream_timeout_ns, before_first=True
        )

    def _push_odom(self, ns: int, quat: Any, vel: Any, rate: Any) -> None:
        with self._lock:
            ok = finite(quat, vel, rate) and unit_quaternion(quat) and self.odom.push(ns, (quat, vel, rate))
            if ok:
                self._odom_seen_ns = time.monotonic_ns()
        if not ok:
            self.counts["odom_bad"] += 1
        else:
            self._process_inline()

    def _process_inline(self) -> None:
        """:meth:`process` in the callback that may have completed a set; an unexpected error is counted
        (as the worker does), never raised into the executor."""
        try:
            self.process()
        except Exception as exc:  # noqa: BLE001 - a bad sample must not stop the node
            self._batch_failed(exc)

    def on_imu_raw(self, raw: bytes) -> None:
        try:
            ns, w, f = cdr.imu(raw)
        except cdr.CdrError:
            self.counts["imu_bad"] += 1
            return
        self._push_imu(ns, w, f)

    def on_travel_raw(self, raw: bytes) -> None:
        try:
            ns, x = self._read_travel(raw)
        except cdr.CdrError:
            self.counts["travel_bad"] += 1
            return
        self._push_travel(ns, x)

    def on_odom_raw(self, raw: bytes) -> None:
        try:
            ns, quat, twist = cdr.odometry(raw)
        except cdr.CdrError:
            self.counts["odom_bad"] += 1
            return
        self._push_odom(ns, quat, twist[0:3], twist[3:6])

    def on_imu(self, msg: Imu) -> None:
        """Deserialised variants of the callbacks (tests, tools); the node subscribes the raw ones."""
        w = (msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z)
        f = (msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z)
        self._push_imu(stamp_to_ns(msg.header.stamp), w, f)

    def on_travel(self, msg: JointState) -> None:
        pos = dict(zip(msg.name, msg.position, strict=False))
        self._push_travel(stamp_to_ns(msg.header.stamp),
                          [float(pos.get(c, math.nan)) for c in self._pots.joint_names])

    def on_odom(self, msg: Odometry) -> None:
        q = msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        self._push_odom(stamp_to_ns(msg.header.stamp), (q.x, q.y, q.z, q.w), (v.x, v.y, v.z), (w.x, w.y, w.z))

    # ------------------------------------------------------------ matching
    def _take_ready(self) -> tuple[list[Any], list[int], list[Any], list[Any]]:
        """Pop the IMU samples, in stamp order, whose set is complete. For the odometry and the travel
        each: a message at or after the stamp has arrived (stamps only increase, so no nearer one can
        come; the nearest within ``sync_tolerance_s`` / ``travel_max_age_s`` is taken, else none), or
        the stream is not flowing (:meth:`_flowing`), or the sample has waited ``max_wait_s`` of wall
        time: then the nearest buffered one, if within tolerance. Call with the lock held."""
        imu, odom, travel = self.imu, self.odom, self.travel
        if not imu.stamps:
            return [], [], [], []
        now = time.monotonic_ns()
        odom_flowing, travel_flowing = self._flowing(now)
        streams = [(odom.newest(), odom_flowing), (travel.newest(), travel_flowing)]
        batch, ts = pop_ready(imu, lambda v: v[2], streams, now, self.max_wait_ns)
        od = [odom.find(s, self.tol_ns) for s in ts]
        tr = [travel.find(s, self.travel_tol_ns) for s in ts]
        return batch, ts, od, tr

    def process(self) -> None:
        """Estimate and publish every complete set, sample by sample."""
        with self._round:
            with self._lock:
                batch, stamps, odom, trav = self._take_ready()
            if batch:
                self._estimate(batch, stamps, odom, trav)

    def _estimate(self, batch: list[Any], stamps: list[int], odom: list[Any], trav: list[Any]) -> None:
        nan4 = [math.nan] * 4
        nan6 = (math.nan,) * 6
        for (w, f, _), ns, o, x in zip(batch, stamps, odom, trav, strict=True):
            if o is None:
                self.counts["no_odometry"] += 1
                o = self._last_odom or ((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
                motion = nan6  # CornerLoads: no odometry matched this stamp
            else:
                motion = (*o[1], *o[2])
            self._last_odom = o
            if x is None:
                self.counts["no_travel"] += 1
                x = nan4
            if self._t0_ns is None or ns < self._t0_ns:
                self._t0_ns = ns
            quat, vel, _ = o
            up = up_in_body(quat)  # world up in body axes
            try:
                st = self.model.step((ns - self._t0_ns) * 1e-9, w, f, up, vel, x)
            except SuspensionAnalysisError as exc:
                self.counts["model_errors"] += 1
                self.get_logger().warning(f"sample dropped: {exc}")
                self.model.reset()
                continue
            lt, sb = self._loads_t, self._state_t
            lt.stamp(ns)
            lt.body[:] = (
                *st.fz_n, *st.fx_n, *st.fy_n, *st.fz_std_n, *st.fx_std_n, *st.fy_std_n,
                *st.fz_model_n, *st.fz_potentiometer_n, *motion, st.roll_road_rad,
            )  # fmt: skip
            sb.stamp(ns)
            body = sb.body
            body[0] = st.yaw_moment_nm
            # roll and pitch relative to the road: the potentiometer plane, else the kinematic one
            body[2:] = (
                *st.ride_height_m, st.heave_m, st.rake_m, st.roll_road_rad, st.pitch_road_rad,
                st.ax_mps2, st.ay_mps2, st.speed_mps,
            )  # fmt: skip
            sb.buf[self._balance_at] = st.balance
            self.pub_loads.publish(lt.bytes())
            self.pub_state.publish(sb.bytes())
            self.counts["published"] += 1

    def diagnostics(self) -> None:
        status = DiagnosticStatus(name="load_estimator", hardware_id=self.vehicle.name)
        source = self.model.calibration_source  # static, aero_fit (no standstill seen) or none yet
        calibrated = source == "static"
        bad = self.counts["imu_bad"] + self.counts["model_errors"]
        imu_age = math.inf if self._last_imu_wall is None else time.monotonic() - self._last_imu_wall
        status.level = DiagnosticStatus.OK if calibrated and not bad else DiagnosticStatus.WARN
        status.message = (
            "ok"
            if status.level == DiagnosticStatus.OK
            else (
                (
                    "potentiometer offsets from the running joint fit with the aero coefficients (no standstill seen)"
                    if source == "aero_fit"
                    else "potentiometers not calibrated yet (no standstill seen)"
                )
                if not calibrated
                else "bad input dropped"
            )
        )
        fit_warnings = self.model.vehicle_fit_warnings() if self.counts["published"] > 1000 else []
        if fit_warnings:  # the vehicle file does not fit the data: the corner and the likely parameter
            status.level = DiagnosticStatus.WARN
            status.message = "; ".join(fit_warnings)
        if imu_age > self.imu_stall_s:  # a stalled (or never started) IMU outranks the other messages
            status.level = DiagnosticStatus.WARN
            status.message = (
                "no /imu/data received yet"
                if self._last_imu_wall is None
                else f"IMU stalled: no /imu/data for {imu_age:.1f} s"
            )
        values = {
            **self.counts,
            "imu_age_s": f"{imu_age:.2f}",
            **buffer_values({"imu": self.imu, "travel": self.travel, "odom": self.odom}),
            "potentiometers_calibrated": calibrated,
            "potentiometer_offsets": source,
            # CornerLoads has no lifted field: a lifted wheel is published with fz_n 0 (σ kept), counted here
            "lifted_samples": self.model.lifted_samples,
            **aero_values(self.model.aero_estimate),
            **dds_matches(
                {"imu": self.sub_imu, "travel": self.sub_travel, "odom": self.sub_odom},
                {"corner_loads": self.pub_loads, "state": self.pub_state},
            ),
        }
        publish_status(self, self.pub_diag, status, values)


def aero_values(estimate: tuple[float, float, float] | None) -> dict[str, str]:
    """Diagnostics of the running joint offset / aero fit (empty without one)."""
    if estimate is None:
        return {}
    f, r, h = estimate
    return {
        "aero_fit_cza_front_m2": f"{f:.3f}",
        "aero_fit_cza_rear_m2": f"{r:.3f}",
        "aero_fit_drag_height_m": f"{h:.3f}",
    }


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run suspension_analysis load_estimator``."""
    return run_node(LoadEstimator, args)


if __name__ == "__main__":
    raise SystemExit(main())
