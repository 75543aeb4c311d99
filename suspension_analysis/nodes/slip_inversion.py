"""``slip_inversion``: tyre slip per corner from the estimated forces, live.

Subscribes ``/chassis/corner_loads`` and ``/fusion/odometry``; publishes ``/tyres/slip`` and
``/diagnostics``. Corner loads are buffered (bounded), matched to the odometry by stamp, and inverted in
batches by :func:`~suspension_analysis.chassis.slip.invert_slip` (one vectorised call per axle per
batch) on a worker thread, so that a slow inversion never holds up the reception of messages
(the executor takes one message per topic per wait). Camber is the vehicle file's static camber plus
the body roll from the odometry times ``camber_roll_factor``. No physics here.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.node import Node
from scipy.spatial.transform import Rotation
from suspension_analysis_msgs.msg import CornerLoads, TyreSlip

from suspension_analysis.chassis.model import ISO_CAMBER_SIGN
from suspension_analysis.chassis.slip import invert_slip
from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.nodes.common import run_node, sensor_qos, stamp_to_ns
from suspension_analysis.nodes.load_estimator import StampBuffer, finite
from suspension_analysis.tyre.model import load_tir


class SlipInversion(Node):
    """The live slip-inversion node."""

    def __init__(self) -> None:
        super().__init__("slip_inversion")
        p = self.declare_parameter
        vehicle_file = str(p("vehicle_file", "").value)
        tir_front = str(p("tir_front", "").value)
        tir_rear = str(p("tir_rear", "").value)
        period = float(p("process_period_s", 0.05).value)
        self.tol_ns = int(float(p("sync_tolerance_s", 0.02).value) * 1e9)
        self.max_wait_ns = int(float(p("max_wait_s", 0.3).value) * 1e9)
        self.camber_roll_factor = float(p("camber_roll_factor", 1.0).value)
        self.min_speed = float(p("min_speed_mps", 2.0).value)
        depth = int(p("buffer_length", 2000).value)
        if period <= 0:
            raise SuspensionAnalysisError("slip_inversion: process_period_s must be > 0")
        self.vehicle = load_vehicle(vehicle_file or None)
        files = self.vehicle.tyres.tir_files
        self.tyre_front = load_tir(tir_front or files[0])
        self.tyre_rear = load_tir(tir_rear or files[1])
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
        qos = sensor_qos()
        self.create_subscription(CornerLoads, "/chassis/corner_loads", self.on_loads, qos)
        self.create_subscription(Odometry, "/fusion/odometry", self.on_odom, qos)
        self.pub = self.create_publisher(TyreSlip, "/tyres/slip", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self.diagnostics)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._period = period
        self._worker = threading.Thread(target=self._work, name="slip_inversion", daemon=True)
        self._worker.start()

    def _work(self) -> None:
        while not self._stop.wait(self._period):
            try:
                self.process()
            except Exception as exc:  # a bad batch must not kill the worker
                self.counts["worker_errors"] += 1
                self.get_logger().error(f"slip batch dropped: {exc!r}")

    def destroy_node(self) -> None:
        self._stop.set()
        if self._worker.is_alive() and threading.current_thread() is not self._worker:
            self._worker.join(timeout=2.0)
        super().destroy_node()

    def on_loads(self, msg: CornerLoads) -> None:
        rows = [np.asarray(a, np.float64) for a in (msg.fx_n, msg.fy_n, msg.fz_n, msg.fx_std_n, msg.fy_std_n)]
        with self._lock:
            ok = self.loads.push(stamp_to_ns(msg.header.stamp), (np.stack(rows), msg.header))
        if not ok:
            self.counts["loads_bad"] += 1

    def on_odom(self, msg: Odometry) -> None:
        q, v, w = msg.pose.pose.orientation, msg.twist.twist.linear, msg.twist.twist.angular
        value = ((q.x, q.y, q.z, q.w), (v.x, v.y, v.z), (w.x, w.y, w.z))
        if (
            not finite(*value)
            or abs(np.linalg.norm(value[0]) - 1.0) > 1e-3
            or not self.odom.push(stamp_to_ns(msg.header.stamp), value)
        ):
            self.counts["odom_bad"] += 1

    def process(self) -> None:
        """Invert and publish every buffered corner-loads message whose odometry has arrived."""
        with self._lock:  # take the batch out under the lock; the inversion runs without it
            if not self.loads.stamps:
                return
            stamps = np.fromiter(self.loads.stamps, np.int64, len(self.loads.stamps))
            newest = self.odom.stamps[-1] if self.odom.stamps else -1
            ready = (stamps <= newest + self.tol_ns) | (stamps < stamps[-1] - self.max_wait_ns)
            k = int(np.argmin(ready)) if not ready.all() else ready.size
            if k == 0:
                return
            items = [self.loads.values.popleft() for _ in range(k)]
            ts = np.array([self.loads.stamps.popleft() for _ in range(k)], np.int64)
            odom = self.odom.lookup(ts, self.tol_ns)
        have = np.array([o is not None for o in odom])
        self.counts["no_odometry"] += int((~have).sum())
        forces = np.stack([it[0] for it in items])  # (k, 5, 4): fx, fy, fz, fx_std, fy_std
        nan4 = np.full((k, 4), np.nan)
        vx, gamma = nan4.copy(), nan4.copy()
        if have.any():
            quat = np.array([o[0] for o in odom if o is not None])
            v = np.array([o[1] for o in odom if o is not None])
            w = np.array([o[2] for o in odom if o is not None])
            corners = self.vehicle.geometry.corners_m
            vx[have] = v[:, None, 0] - w[:, None, 2] * corners[None, :, 1]  # (v + omega x r)_x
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
        for i in range(k):
            msg = TyreSlip()
            msg.header = items[i][1]
            msg.slip_angle_rad, msg.slip_ratio = slip.slip_angle_rad[i], slip.slip_ratio[i]
            msg.slip_angle_std_rad, msg.slip_ratio_std = slip.slip_angle_std_rad[i], slip.slip_ratio_std[i]
            msg.saturated = [bool(x) for x in slip.saturated[i]]
            msg.grip_utilisation = slip.grip_utilisation[i]
            self.pub.publish(msg)
        self.counts["published"] += k

    def diagnostics(self) -> None:
        status = DiagnosticStatus(name="slip_inversion", hardware_id=self.vehicle.name)
        bad = sum(self.counts[k] for k in ("loads_bad", "odom_bad", "no_odometry", "worker_errors"))
        status.level = DiagnosticStatus.OK if not bad else DiagnosticStatus.WARN
        status.message = "ok" if not bad else "bad or unmatched input dropped"
        values = {
            **self.counts,
            "clock_jumps_back": self.loads.jumps_back + self.odom.jumps_back,
            "loads_buffered": len(self.loads.stamps),
            "odom_buffered": len(self.odom.stamps),
        }
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run suspension_analysis slip_inversion``."""
    return run_node(SlipInversion, args)


if __name__ == "__main__":
    raise SystemExit(main())
