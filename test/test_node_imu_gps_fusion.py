"""imu_gps_fusion in a real rclpy process over loopback.

1. bag_replay plays the bundled sample bag (from 100 s in, 5x real time); the node's odometry must
   match the offline causal estimate of the same messages (``fusion.online.replay_causal``, the same
   filter fed the same messages in stamp order) tightly, and be at least as close to the bag's truth
   as the raw GPS on the same span (its error is mostly the GPS's slowly wandering bias).
2. A test node publishes a short synthetic session with bad messages (NaN, duplicate and
   out-of-order stamps, no-fix); the node drops and counts them in /diagnostics, keeps publishing
   finite odometry, and its racing line grows.
"""

from __future__ import annotations

import gzip
import math
import time
from typing import Any

import numpy as np
import pytest

from test.helpers.paths import ROOT, missing_data
from test.helpers.ros import requires_ros, spin_until, start_node, stop_node

pytestmark = [requires_ros, pytest.mark.ros]
BAG = ROOT / "bags" / "sample_lmp1"
NODE = "suspension_analysis.nodes.imu_gps_fusion"
START_OFFSET_S = 100.0
SETTLE_S = 10.0  # start-up transient of the fusion left out of the comparisons, s


def _odometry_sink(node: Any) -> list[tuple[int, np.ndarray, np.ndarray]]:
    from nav_msgs.msg import Odometry

    from suspension_analysis.nodes.common import sensor_qos, stamp_to_ns

    got: list[tuple[int, np.ndarray, np.ndarray]] = []

    def on_odom(msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        got.append((stamp_to_ns(msg.header.stamp), np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w])))

    node.create_subscription(Odometry, "/fusion/odometry", on_odom, sensor_qos(5000))
    return got


def _wait_for_subscriber(node: Any, topic: str, timeout_s: float = 20.0) -> bool:
    return spin_until(node, lambda: node.count_publishers(topic) > 0, timeout_s)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _wrap_deg(rad: np.ndarray) -> np.ndarray:
    return np.degrees(np.angle(np.exp(1j * rad)))


def test_replayed_bag_matches_offline_causal(ros_node: Any) -> None:
    if not (BAG / "bag").exists():
        missing_data(f"sample bag not found at {BAG}")
    import json

    from scipy.spatial.transform import Rotation

    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.fusion.geodesy import Datum, enu_to_geodetic, geodetic_to_enu
    from suspension_analysis.fusion.online import replay_causal
    from suspension_analysis.fusion.session import FusionConfig
    from suspension_analysis.io.contract import read_session

    s = read_session(BAG / "bag")
    first = int(s.imu.stamp_ns[0]) + int(START_OFFSET_S * 1e9)
    f0 = int(np.searchsorted(s.fix.stamp_ns, first))
    # One datum for both (else each takes the first fix it sees, which DDS may interleave differently).
    datum = [float(s.fix.latitude_deg[f0]), float(s.fix.longitude_deg[f0]), float(s.fix.altitude_m[f0])]
    got = _odometry_sink(ros_node)
    vehicle_file = ROOT / "config" / "vehicle_lmp1.yaml"
    vehicle = load_vehicle(vehicle_file)
    lever = np.asarray(vehicle.geometry.gps_lever_arm_m, dtype=np.float64)
    latency = float(vehicle.sensors.gps_latency_s)
    last_imu_ns = int(s.imu.stamp_ns[-1])
    fusion = start_node(NODE, params={"datum": datum, "vehicle_file": str(vehicle_file)})
    replay = None
    try:
        assert spin_until(ros_node, lambda: ros_node.count_publishers("/fusion/odometry") > 0, 60.0), (
            "imu_gps_fusion did not come up"
        )
        replay = start_node(
            "suspension_analysis.nodes.bag_replay",
            params={
                "bag": str(BAG / "bag"),
                "rate": 5.0,
                "start_offset_s": START_OFFSET_S,
                "wait_for_subscribers": 1,
                "topics": ["/imu/data", "/gps/fix", "/gps/vel"],
            },
        )
        # Collect until the odometry of the bag's last IMU message has come (the node publishes one per
        # IMU message, so this is an event, not a guess at how long a loaded CI machine needs); the
        # timeout only bounds a broken run.
        spin_until(ros_node, lambda: bool(got) and got[-1][0] >= last_imu_ns, 180.0)
        spin_until(ros_node, lambda: False, 0.2)  # anything published after it would be a fault
    finally:
        code, _, err = stop_node(fusion)
        if replay is not None:
            stop_node(replay)
    assert code == 0, err
    assert len(got) > 100, f"only {len(got)} odometry messages"

    def sel(stamps: np.ndarray) -> np.ndarray:
        return np.asarray(stamps, np.int64) >= first

    t0 = int(s.imu.stamp_ns[sel(s.imu.stamp_ns)][0])

    def rel(ns: np.ndarray) -> np.ndarray:
        return (np.asarray(ns, np.int64) - t0) * 1e-9

    mi, mf = sel(s.imu.stamp_ns), sel(s.fix.stamp_ns)
    assert s.vel is not None
    mv = sel(s.vel.stamp_ns)
    fix_cov = np.asarray(s.fix.position_covariance).reshape(-1, 3, 3)[mf]
    ref = replay_causal(
        rel(s.imu.stamp_ns[mi]),
        s.imu.angular_velocity[mi],
        s.imu.linear_acceleration[mi],
        rel(s.fix.stamp_ns[mf]),
        s.fix.latitude_deg[mf],
        s.fix.longitude_deg[mf],
        s.fix.altitude_m[mf],
        gps_cov_m2=fix_cov,
        gps_status=s.fix.status[mf],
        gps_vel_t_s=rel(s.vel.stamp_ns[mv]),
        gps_vel_enu_mps=s.vel.linear[mv],
        gps_vel_cov_m2ps2=np.asarray(s.vel.covariance).reshape(-1, 6, 6)[mv, :3, :3].copy(),
        config=FusionConfig(
            datum=Datum(*datum),
            gps_lever_arm_m=tuple(float(v) for v in lever),  # type: ignore[arg-type]
            gps_latency_s=latency,
        ),
    )
    # ---- 1. The node reproduces the offline causal filter.
    stamps = np.array([g[0] for g in got])
    # Every IMU message after initialisation gave one odometry message, in order, nothing lost or
    # doubled. The node may start a few IMU samples later (its first fix can arrive after them).
    imu_stamps = np.asarray(s.imu.stamp_ns[mi], np.int64)
    k = np.searchsorted(imu_stamps, stamps)
    assert np.array_equal(imu_stamps[np.clip(k, 0, imu_stamps.size - 1)], stamps)
    assert np.all(np.diff(k) == 1), "odometry must follow every IMU message"
    assert k[-1] == imu_stamps.size - 1 and 0 <= ref.t_s.size - len(got) <= 10
    t_node = rel(stamps)
    j = np.searchsorted(ref.t_s, t_node - 1e-7)
    assert np.allclose(ref.t_s[j], t_node, atol=1e-6)
    p_node = np.array([g[1] for g in got])
    q_node = np.array([g[2] for g in got])
    ref_p, ref_q, ref_t = ref.position_enu_m[j], ref.quaternion_xyzw[j], ref.t_s[j]
    # The start-up transient: re-levelling ~1.5 s after the first fix, then startup_s = 5 s of boosted
    # attitude gains and a looser navigation filter (FusionFilter defaults). The bench scores the whole
    # bag, whose start-up falls in the 5 s standstill before the car moves; this replay starts at racing
    # speed, so the first SETTLE_S are left out instead.
    late = ref_t > SETTLE_S
    # Same filter, same messages: only the interleaving of the topics over DDS can differ (late GPS
    # messages rewind the Kalman filter exactly; the attitude filter sees its references a few
    # samples apart), hence a small tolerance rather than equality.
    dp = np.linalg.norm(p_node - ref_p, axis=1)
    assert np.max(dp[late]) < 0.1 and _rms(dp[late]) < 0.03, (np.max(dp[late]), _rms(dp[late]))
    # The attitude filters may start from different samples (the node's first fix can come a few IMU
    # messages later); that start-up difference decays slowly, within the live attitude's own error.
    dq = np.degrees((Rotation.from_quat(q_node).inv() * Rotation.from_quat(ref_q)).magnitude())
    assert np.max(dq[ref_t > 30.0]) < 0.6 and np.median(dq[ref_t > 30.0]) < 0.25, (
        np.max(dq[ref_t > 30.0]),
        np.median(dq[ref_t > 30.0]),
    )

    # ---- 2. Its accuracy against the simulator's truth, judged against the raw GPS on the same span.
    # Truth: CoG in ENU at the simulator's datum (truth_meta.json), t_s from the bag's first stamp ->
    # geodetic -> ENU at the node's datum (the first replayed fix), so both are in the node's frame.
    meta = json.loads((BAG / "truth_meta.json").read_text())
    md = meta["datum"]
    sim_datum = Datum(md["latitude_deg"], md["longitude_deg"], md["height_m"])
    assert int(meta["start_stamp_ns"]) == int(s.imu.stamp_ns[0])
    with gzip.open(BAG / "truth.csv.gz", "rt") as fh:
        header = fh.readline().strip().split(",")
        truth = np.loadtxt(fh, delimiter=",")
    col = {h: i for i, h in enumerate(header)}
    t_truth = truth[:, col["t_s"]] - (t0 - int(s.imu.stamp_ns[0])) * 1e-9
    yaw_u = np.unwrap(truth[:, col["yaw_rad"]])
    ypr = np.stack([yaw_u, truth[:, col["pitch_rad"]], truth[:, col["roll_rad"]]], axis=1)
    cog = truth[:, [col["x_m"], col["y_m"], col["z_m"]]]
    antenna = cog + Rotation.from_euler("ZYX", ypr).apply(lever)

    def truth_at(t: np.ndarray, table: np.ndarray) -> np.ndarray:
        p_sim = np.stack([np.interp(t, t_truth, table[:, i]) for i in range(3)], axis=1)
        return geodetic_to_enu(*enu_to_geodetic(p_sim, sim_datum), Datum(*datum))

    def speed_at(t: np.ndarray) -> np.ndarray:
        return np.interp(t, t_truth, truth[:, col["speed_mps"]])

    # Raw receiver on the same span, as bench_fusion_accuracy: fix vs the truth antenna position at
    # its measurement time, receiver course vs truth heading above 5 m/s.
    ok = s.fix.status[mf] >= 0
    t_fix = rel(s.fix.stamp_ns[mf])[ok] - latency
    fix_enu = geodetic_to_enu(
        s.fix.latitude_deg[mf][ok], s.fix.longitude_deg[mf][ok], s.fix.altitude_m[mf][ok], Datum(*datum)
    )
    d_gps = (fix_enu - truth_at(t_fix, antenna))[:, :2][t_fix > SETTLE_S]
    t_vel = rel(s.vel.stamp_ns[mv]) - latency
    v_gps = np.asarray(s.vel.linear)[mv]
    course_err = _wrap_deg(np.arctan2(v_gps[:, 1], v_gps[:, 0]) - np.interp(t_vel, t_truth, yaw_u))
    gps_course_rmse = _rms(course_err[(t_vel > SETTLE_S) & (speed_at(t_vel) > 5.0)])
    d_node = (p_node - truth_at(t_node, cog))[:, :2][late]
    pos_rmse, gps_rmse = _rms(np.linalg.norm(d_node, axis=1)), _rms(np.linalg.norm(d_gps, axis=1))
    # Mean removed: the part of the error that is not one offset over the span.
    pos_sd = _rms(np.linalg.norm(d_node - d_node.mean(axis=0), axis=1))
    gps_sd = _rms(np.linalg.norm(d_gps - d_gps.mean(axis=0), axis=1))
    moving = late & (speed_at(t_node) > 5.0)
    yaw_node = Rotation.from_quat(q_node).as_euler("ZYX")[:, 0]
    heading_rmse = _rms(_wrap_deg(yaw_node - np.interp(t_node, t_truth, yaw_u))[moving])
    figures = (
        f"position RMSE {pos_rmse:.3f} m vs raw GPS {gps_rmse:.3f} m; without the mean {pos_sd:.3f} vs "
        f"{gps_sd:.3f} m; heading RMSE {heading_rmse:.3f} deg vs GPS course {gps_course_rmse:.3f} deg"
    )
    # The GPS error here is mostly a slowly wandering bias, which no IMU/GPS fusion can observe: the
    # fused position may come close to the raw error but not worse (bench_fusion_accuracy, sample bag:
    # live 1.02 vs GPS 1.11 m; this span of the causal filter 0.96 x). Its fast part must go: without
    # the mean the live error is 0.46 x the GPS's on the whole bag, 0.39 x on this span (a lever arm of
    # the wrong sign gives 0.94 x, a 50 ms latency error 5.8 x).
    assert pos_rmse <= 1.1 * gps_rmse, figures
    assert pos_sd <= 0.5 * gps_sd, figures
    # Heading: bench live 0.12 deg vs GPS course 0.89 deg on the whole bag (0.14 x), the causal filter
    # 0.23 x on this span.
    assert heading_rmse <= 0.5 * gps_course_rmse, figures


def test_bad_messages_are_dropped_and_counted(ros_node: Any) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from nav_msgs.msg import Path as PathMsg
    from sensor_msgs.msg import Imu, NavSatFix

    from suspension_analysis.fusion.synthetic import SensorSpec, simulate_session
    from suspension_analysis.nodes.common import ns_to_stamp, sensor_qos

    ses = simulate_session(12.0, seed=21, sensors=SensorSpec(imu_rate_hz=100.0))
    got = _odometry_sink(ros_node)
    diags: list[Any] = []
    paths: list[Any] = []
    ros_node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    ros_node.create_subscription(PathMsg, "/fusion/racing_line", paths.append, 10)
    pub_imu = ros_node.create_publisher(Imu, "/imu/data", sensor_qos())
    pub_fix = ros_node.create_publisher(NavSatFix, "/gps/fix", sensor_qos())
    pub_vel = ros_node.create_publisher(TwistWithCovarianceStamped, "/gps/vel", sensor_qos())
    proc = start_node(NODE, params={"diagnostics_period_s": 0.5, "racing_line_period_s": 0.5})
    try:
        assert spin_until(
            ros_node,
            lambda: (
                pub_imu.get_subscription_count() > 0
                and pub_fix.get_subscription_count() > 0
                and pub_vel.get_subscription_count() > 0
            ),
            30.0,
        )
        # The writers see the node's readers; its first diagnostics here mean the node has discovered this
        # process too (matching is not symmetric in time: a fix sent before the node's reader knows the
        # writer is lost, and the datum would then be a later fix than the one compared with below).
        assert spin_until(ros_node, lambda: len(diags) > 0, 30.0)
        t0 = 1_000_000_000_000_000_000
        gps_every = 10
        for k in range(ses.imu_t_s.size):
            ns = t0 + int(round(ses.imu_t_s[k] * 1e9))
            imu = Imu()
            imu.header.stamp, imu.header.frame_id = ns_to_stamp(ns), "base_link"
            w, f = ses.gyro_radps[k], ses.specific_force_mps2[k]
            imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = (float(x) for x in w)
            imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (
                float(x) for x in f
            )
            if k in (300, 600):  # NaN sample
                imu.linear_acceleration.y = math.nan
            pub_imu.publish(imu)
            if k in (400, 700, 900):  # the same stamp again, then one 1 s in the past
                pub_imu.publish(imu)
                old = Imu()
                old.header.stamp = ns_to_stamp(ns - 1_000_000_000)
                old.linear_acceleration.z = 9.8
                pub_imu.publish(old)
            if k % gps_every == 0 and k // gps_every < ses.gps_t_s.size:
                j = k // gps_every
                fix = NavSatFix()
                fix.header.stamp = ns_to_stamp(t0 + int(round(ses.gps_t_s[j] * 1e9)))
                fix.latitude, fix.longitude, fix.altitude = (
                    float(ses.lat_deg[j]),
                    float(ses.lon_deg[j]),
                    float(ses.alt_m[j]),
                )
                fix.position_covariance = [float(x) for x in ses.gps_cov_m2[j].reshape(-1)]
                fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
                fix.status.status = 0  # STATUS_FIX (the message default is STATUS_UNKNOWN = -2 in Jazzy)
                if j in (30, 60):
                    fix.status.status = -1  # no fix
                if j == 45:
                    fix.latitude = math.nan
                pub_fix.publish(fix)
                vel = TwistWithCovarianceStamped()
                vel.header.stamp = fix.header.stamp
                v = ses.gps_vel_enu_mps[j]
                vel.twist.twist.linear.x, vel.twist.twist.linear.y, vel.twist.twist.linear.z = (
                    float(x) for x in v
                )
                pub_vel.publish(vel)
            time.sleep(0.002)  # pace the publisher: the reliable queues are bounded (KEEP_LAST)
            if k % 50 == 0:
                spin_until(ros_node, lambda: False, 0.02)

        def counted() -> bool:
            if not diags:
                return False
            kv = {v.key: v.value for v in diags[-1].status[0].values}
            return int(kv.get("imu_received", "0")) >= ses.imu_t_s.size + 6

        assert spin_until(ros_node, counted, 30.0), (
            "diagnostics never counted every IMU message: "
            f"{[(v.key, v.value) for v in diags[-1].status[0].values]}"
            if diags
            else "no diagnostics"
        )
        spin_until(ros_node, lambda: len(paths) > 0 and len(got) > 0.9 * ses.imu_t_s.size, 5.0)
        assert proc.poll() is None, "the node died"
    finally:
        code, _, err = stop_node(proc)
    assert code == 0, err
    kv = {v.key: v.value for v in diags[-1].status[0].values}
    assert int(kv["imu_dropped_nonfinite"]) == 2
    assert int(kv["imu_dropped_out_of_order"]) == 6
    assert int(kv["fix_no_fix"]) == 2
    assert int(kv["fix_dropped_nonfinite"]) == 1
    assert int(kv["odometry_published"]) >= len(got) > 0.9 * ses.imu_t_s.size
    p = np.array([g[1] for g in got])
    assert np.all(np.isfinite(p))
    # Positions follow the truth (relative to the first fix, which is the datum).
    first_fix = ses.gps_enu_m[0]
    t_odom = (np.array([g[0] for g in got]) - t0) * 1e-9
    truth = np.stack(
        [np.interp(t_odom, ses.truth_imu.t_s, ses.truth_imu.position_enu_m[:, i]) for i in range(2)], 1
    )
    err = np.linalg.norm(p[:, :2] - (truth - first_fix[:2]), axis=1)
    assert np.median(err[t_odom > 3.0]) < 2.0
    assert len(paths[-1].poses) > 10
