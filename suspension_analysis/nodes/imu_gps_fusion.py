"""``imu_gps_fusion``: live IMU/GPS fusion node.

Subscribes ``/imu/data`` (sensor_msgs/Imu), ``/gps/fix`` (sensor_msgs/NavSatFix) and ``/gps/vel``
(geometry_msgs/TwistWithCovarianceStamped, or geometry_msgs/TwistStamped with ``vel_type:=TwistStamped``:
a ROS subscription has one type, and drivers publish either; ENU in both); publishes
``/fusion/odometry`` (nav_msgs/Odometry, frame
``map`` = ENU around the datum, child ``base_link``, pose covariance and twist in ``base_link``) at
the IMU rate, ``/fusion/racing_line`` (nav_msgs/Path) at a low rate and ``/diagnostics``.

Event-driven: each IMU message is filtered and its odometry (stamped with the IMU's own stamp, byte
for byte) published in its callback. The 1 kHz path reads the IMU from the raw bytes and fills a
preallocated serialised Odometry (:mod:`suspension_analysis.nodes.cdr`): rclpy's message conversion
alone would cost more than the filter.

The node converts messages to arrays and back (including the REP-105 frame change of the published
twist into ``base_link``), declares the parameters and calls
:class:`suspension_analysis.fusion.online.FusionFilter`, which holds the estimator and drops and counts
bad messages (NaN, duplicate or out-of-order stamps, no fix) without touching its state. The GPS lever
arm and latency are the vehicle file's (``vehicle_file`` unset: the bundled vehicle) unless given
(:mod:`suspension_analysis.nodes.common`: the optional-parameter rule).
"""

from __future__ import annotations

if __name__ == "__main__":  # run as a node: DDS discovery starts while the modules below import
    from suspension_analysis.nodes.common import early_init

    early_init("imu_gps_fusion")

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from suspension_analysis.chassis.vehicle import imu_to_body
from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.fusion.attitude import AttitudeConfig
from suspension_analysis.fusion.geodesy import Datum
from suspension_analysis.fusion.kalman import FilterConfig
from suspension_analysis.fusion.laps import PathDecimator
from suspension_analysis.fusion.online import FusionFilter, FusionState
from suspension_analysis.fusion.session import FusionConfig
from suspension_analysis.nodes import cdr
from suspension_analysis.nodes.common import (
    declare_vehicle,
    ns_to_stamp,
    optional_parameter,
    publish_status,
    run_node,
    sensor_qos,
    stamp_to_ns,
)

VEHICLE_OVERRIDES: tuple[str, ...] = ("gps_lever_arm_m", "gps_latency_s")
"""The vehicle-file values this node takes as optional parameters (besides ``vehicle_file``)."""
VEL_TYPES = ("TwistWithCovarianceStamped", "TwistStamped")
"""Values of the ``vel_type`` parameter: the message type of ``/gps/vel`` (geometry_msgs)."""


class ImuGpsFusion(Node):
    """The live fusion node (parameters: ``config/imu_gps_fusion.yaml``)."""

    def __init__(self) -> None:
        super().__init__("imu_gps_fusion")
        p = self.declare_parameter
        self.frame_id = str(p("frame_id", "map").value)
        self.child_frame_id = str(p("child_frame_id", "base_link").value)
        datum = optional_parameter(self, "datum", "[lat deg, lon deg, alt m] of the ENU origin; unset: first fix")
        gravity = optional_parameter(self, "gravity_mps2", "m/s^2; unset: WGS84 normal gravity at the datum")
        # vehicle_file, the GPS lever arm and latency: from the vehicle file unless given (nodes.common)
        self.vehicle_setup = declare_vehicle(self, VEHICLE_OVERRIDES)
        rot = self.vehicle_setup.imu_rotation  # the IMU's mounting: None when square (nothing to rotate)
        self._imu_rotation = None if np.array_equal(rot, np.eye(3)) else rot
        d = FilterConfig()
        a = AttitudeConfig()
        try:
            fcfg = replace(
                d,
                accel_noise_mps2_rthz=float(p("accel_noise_mps2_rthz", d.accel_noise_mps2_rthz).value),
                accel_bias_walk_mps3_rthz=float(
                    p("accel_bias_walk_mps3_rthz", d.accel_bias_walk_mps3_rthz).value
                ),
                gps_sigma_h_m=float(p("gps_sigma_h_m", d.gps_sigma_h_m).value),
                gps_sigma_v_m=float(p("gps_sigma_v_m", d.gps_sigma_v_m).value),
                gps_vel_sigma_mps=float(p("gps_vel_sigma_mps", d.gps_vel_sigma_mps).value),
                gps_slow_error_sigma_h_m=float(p("gps_slow_error_sigma_h_m", d.gps_slow_error_sigma_h_m).value),
                gps_slow_error_sigma_v_m=float(p("gps_slow_error_sigma_v_m", d.gps_slow_error_sigma_v_m).value),
                gps_slow_error_tau_s=float(p("gps_slow_error_tau_s", d.gps_slow_error_tau_s).value),
                gate_chi2=float(p("gate_chi2", d.gate_chi2).value),
                max_consecutive_rejections=int(
                    p("max_consecutive_rejections", d.max_consecutive_rejections).value
                ),
                history_s=float(p("history_s", d.history_s).value),
            )
            acfg = replace(
                a,
                gravity_gain_radps=float(p("gravity_gain_radps", a.gravity_gain_radps).value),
                yaw_gain_radps=float(p("yaw_gain_radps", a.yaw_gain_radps).value),
            )
            if datum is not None and len(datum) != 3:
                raise ValueError(f"datum must be [lat deg, lon deg, alt m], got {datum!r}")
            if gravity is not None and not float(gravity) > 0.0:
                raise ValueError(f"gravity_mps2 must be > 0, got {gravity!r}")
            setup = self.vehicle_setup
            cfg = FusionConfig(
                attitude=acfg,
                filter=fcfg,
                datum=None if datum is None else Datum(float(datum[0]), float(datum[1]), float(datum[2])),
                gravity_mps2=None if gravity is None else float(gravity),
                gps_latency_s=setup.gps_latency_s,
                gps_lever_arm_m=setup.gps_lever_arm_m,
            )
        except (ValueError, TypeError) as exc:
            raise SuspensionAnalysisError(f"imu_gps_fusion: bad parameter: {exc}") from exc
        self.fusion = FusionFilter(cfg, max_outage_s=float(p("max_outage_s", 5.0).value))
        self.path = PathDecimator(
            float(p("racing_line_spacing_m", 2.0).value), int(p("racing_line_max_points", 5000).value)
        )
        line_period = float(p("racing_line_period_s", 1.0).value)
        diag_period = float(p("diagnostics_period_s", 1.0).value)
        depth = int(p("qos_depth", 1000).value)
        if not (line_period > 0.0 and diag_period > 0.0):
            raise SuspensionAnalysisError(
                "imu_gps_fusion: racing_line_period_s and diagnostics_period_s must be > 0"
            )
        vel_type = str(p("vel_type", VEL_TYPES[0]).value)
        if vel_type not in VEL_TYPES:
            raise SuspensionAnalysisError(
                f"imu_gps_fusion: vel_type must be one of {', '.join(VEL_TYPES)}, got {vel_type!r}"
            )
        self._t0_ns: int | None = None
        self._zero_stamps = 0
        qos = sensor_qos(depth)
        self.create_subscription(Imu, "/imu/data", self.on_imu_raw, qos, raw=True)
        self.create_subscription(NavSatFix, "/gps/fix", self.on_fix, qos)
        if vel_type == "TwistStamped":
            self.create_subscription(TwistStamped, "/gps/vel", self.on_vel_twist, qos)
        else:
            self.create_subscription(TwistWithCovarianceStamped, "/gps/vel", self.on_vel, qos)
        self.pub_odom = self.create_publisher(Odometry, "/fusion/odometry", qos)
        self.pub_path = self.create_publisher(Path, "/fusion/racing_line", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(line_period, self.publish_path)
        self.create_timer(diag_period, self.publish_diagnostics)
        self.published = 0
        self.unparsed = 0
        self.gyro_variance = float(p("gyro_sigma_radps", 0.002).value) ** 2
        sample = Odometry()
        sample.header.frame_id, sample.child_frame_id = self.frame_id, self.child_frame_id
        self._odom = cdr.Template(sample, skip_strings=1)
        body = self._odom.body
        # Views into the serialised odometry: position, quaternion, pose covariance, twist, its covariance.
        self._o_pos, self._o_quat = body[0:3], body[3:7]
        self._o_pcov = body[7:43].reshape(6, 6)
        self._o_twist = body[43:49]
        self._o_tcov = body[49:85].reshape(6, 6)
        self._o_tcov[3:, 3:] = np.eye(3) * self.gyro_variance

    # --------------------------------------------------------------- stamps
    def _time(self, stamp: object) -> float:
        """Seconds since the first stamp seen (keeps full float precision); a zero stamp takes the
        receive time, as the contract says for bags."""
        ns = stamp_to_ns(stamp)  # type: ignore[arg-type]
        if ns == 0:
            self._zero_stamps += 1
            ns = self.get_clock().now().nanoseconds
        if self._t0_ns is None:
            self._t0_ns = ns
        return (ns - self._t0_ns) * 1e-9

    def _stamp(self, t_s: float) -> object:
        assert self._t0_ns is not None
        return ns_to_stamp(self._t0_ns + int(round(t_s * 1e9)))

    # ------------------------------------------------------------ callbacks
    def on_imu_raw(self, raw: bytes) -> None:
        """The 1 kHz path: parse, filter, publish the odometry for this stamp."""
        try:
            ns, w, f = cdr.imu(raw)
        except cdr.CdrError:
            self.unparsed += 1
            return
        if ns == 0:
            self._zero_stamps += 1
            ns = self.get_clock().now().nanoseconds
        if self._t0_ns is None:
            self._t0_ns = ns
        if self._imu_rotation is not None:  # the vehicle file's IMU mounting, as offline
            state = self.fusion.add_imu((ns - self._t0_ns) * 1e-9, *imu_to_body(self._imu_rotation, w, f))
        else:
            state = self.fusion.add_imu((ns - self._t0_ns) * 1e-9, w, f)
        if state is not None:
            self.pub_odom.publish(self._odometry_raw(state, ns))
            self.path.add(state.t_s, state.position_enu_m)
            self.published += 1

    def on_imu(self, msg: Imu) -> None:
        """The same from a deserialised message (tests, tools)."""
        w, f = msg.angular_velocity, msg.linear_acceleration
        ns = stamp_to_ns(msg.header.stamp)
        wb, fb = imu_to_body(self._imu_rotation if self._imu_rotation is not None else np.eye(3),
                             (w.x, w.y, w.z), (f.x, f.y, f.z))
        state = self.fusion.add_imu(self._time(msg.header.stamp), wb, fb)
        if state is not None:
            assert self._t0_ns is not None
            self.pub_odom.publish(self._odometry_raw(state, ns or self._t0_ns + round(state.t_s * 1e9)))
            self.path.add(state.t_s, state.position_enu_m)
            self.published += 1

    def _odometry_raw(self, s: FusionState, stamp_ns: int) -> bytes:
        """Serialised Odometry of state ``s`` stamped ``stamp_ns`` (the IMU's stamp)."""
        t = self._odom
        t.stamp(stamp_ns)
        self._o_pos[:] = s.position_enu_m
        self._o_quat[:] = s.quaternion_xyzw
        self._o_pcov[:3, :3] = s.position_cov_m2
        self._o_pcov[3:, 3:] = s.attitude_cov_rad2
        # REP-105: the twist is expressed in the child frame (base_link): v_b = R^T v, cov R^T P R.
        x, y, z, w = (float(v) for v in s.quaternion_xyzw)
        rot = _rotation(x, y, z, w)
        self._o_twist[0:3] = s.velocity_enu_mps @ rot
        self._o_twist[3:6] = s.angular_velocity_radps
        self._o_tcov[:3, :3] = rot.T @ s.velocity_cov_m2ps2 @ rot
        return t.bytes()

    def on_fix(self, msg: NavSatFix) -> None:
        cov = None
        if msg.position_covariance_type != NavSatFix.COVARIANCE_TYPE_UNKNOWN:
            cov = np.asarray(msg.position_covariance, dtype=np.float64).reshape(3, 3)
        status = int(msg.status.status)
        if status < NavSatStatus.STATUS_FIX:
            status = -1
        self.fusion.add_gps_fix(
            self._time(msg.header.stamp),
            float(msg.latitude),
            float(msg.longitude),
            float(msg.altitude),
            cov,
            status,
        )

    def on_vel(self, msg: TwistWithCovarianceStamped) -> None:
        v = msg.twist.twist.linear
        c = np.asarray(msg.twist.covariance, dtype=np.float64).reshape(6, 6)[:3, :3]
        cov = c if np.all(np.isfinite(c)) and np.all(np.diag(c) > 0.0) else None
        self.fusion.add_gps_velocity(self._time(msg.header.stamp), (v.x, v.y, v.z), cov)

    def on_vel_twist(self, msg: TwistStamped) -> None:
        """GPS velocity without covariance (TwistStamped, ENU): the filter's ``gps_vel_sigma_mps``."""
        v = msg.twist.linear
        self.fusion.add_gps_velocity(self._time(msg.header.stamp), (v.x, v.y, v.z), None)

    # -------------------------------------------------------------- outputs
    def publish_path(self) -> None:
        # imported here: keeps the node's start-up short (prefetched by main() while discovery runs)
        from suspension_analysis.io.writer import path_cdr

        t, p = self.path.points()
        if t.size == 0 or self._t0_ns is None:
            return
        # Laid out as CDR by numpy: building up to racing_line_max_points PoseStamped objects in Python
        # each period blocked the 1 kHz IMU callback for tens of ms once the line was long (the soak's
        # latency grew from 2 ms in its first minute to ~1 s).
        stamps = self._t0_ns + np.round(np.asarray(t, np.float64) * 1e9).astype(np.int64)
        orientation = np.zeros((t.size, 4))
        orientation[:, 3] = 1.0
        self.pub_path.publish(
            path_cdr(int(stamps[-1]), self.frame_id, stamps, np.asarray(p, np.float64), orientation, self.frame_id)
        )

    def publish_diagnostics(self) -> None:
        d = self.fusion.diagnostics()
        st = DiagnosticStatus(name="imu_gps_fusion", hardware_id="imu_gps")
        if d.healthy:
            st.level, st.message = DiagnosticStatus.OK, "ok"
        elif not d.initialised:
            st.level, st.message = DiagnosticStatus.WARN, "waiting for IMU and a valid GPS fix"
        elif math.isfinite(d.gps_outage_s) and d.gps_outage_s > self.fusion.max_outage_s:
            st.level, st.message = (
                DiagnosticStatus.WARN,
                f"GPS outage {d.gps_outage_s:.1f} s: coasting on the IMU",
            )
        else:
            st.level, st.message = DiagnosticStatus.ERROR, "filter state not finite"
        values = {
            "gps_status": d.gps_status,
            "gps_outage_s": f"{d.gps_outage_s:.2f}",
            "position_sigma_m": f"{d.position_sigma_m:.3f}",
            "velocity_sigma_mps": f"{d.velocity_sigma_mps:.3f}",
            "fixes_accepted": d.fixes_accepted,
            "fixes_rejected": d.fixes_rejected,
            "velocities_rejected": d.velocities_rejected,
            "late_dropped": d.late_dropped,
            "imu_received": d.imu.received,
            "imu_dropped_nonfinite": d.imu.nonfinite,
            "imu_dropped_out_of_order": d.imu.out_of_order,
            "fix_received": d.fix.received,
            "fix_no_fix": d.fix.no_fix,
            "fix_dropped_nonfinite": d.fix.nonfinite,
            "fix_dropped_out_of_order": d.fix.out_of_order,
            "vel_received": d.vel.received,
            "vel_dropped_nonfinite": d.vel.nonfinite,
            "vel_dropped_out_of_order": d.vel.out_of_order,
            "clock_resets": d.clock_resets,
            "zero_stamps": self._zero_stamps,
            "odometry_published": self.published,
            "imu_unparsed": self.unparsed,
        }
        publish_status(self, self.pub_diag, st, values)


def _rotation(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion xyzw, plain floats (scipy's Rotation costs ~20 us)."""
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


PREFETCH = ("scipy.spatial.transform", "suspension_analysis.io.writer")
"""Modules imported on a thread once the node is built: the fusion's first attitude (initial_attitude, the
first course) needs scipy's Rotation, the racing line the writer (while DDS discovery runs, not in the
first callback)."""


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run suspension_analysis imu_gps_fusion``."""
    return run_node(ImuGpsFusion, args, prefetch=PREFETCH)


if __name__ == "__main__":
    raise SystemExit(main())
