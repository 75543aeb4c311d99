"""Faults at trackside: GPS outage, clock jumping back (looped replay), NaN burst, stalled IMU, a node
killed and restarted. Each must produce the right diagnostics and no crash.

The filter-level faults drive :class:`~suspension_analysis.fusion.online.FusionFilter` (what the
``imu_gps_fusion`` node calls) with a simulated session; the node-level ones call the
``load_estimator`` callbacks in this process, and the restart test runs the node as a process over
loopback DDS.
"""

from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest

from test.helpers.ros import requires_ros, spin_until, start_node, stop_node

OUTAGE = (15.0, 30.0)  # start s, duration s: 30 s without GPS, six times the filter's max_outage_s (5 s)
IMU_HZ = 100.0


@dataclass
class Stream:
    t_imu: np.ndarray
    gyro: np.ndarray
    force: np.ndarray
    t_fix: np.ndarray
    fix: np.ndarray  # (N, 3) lat, lon, alt
    fix_status: np.ndarray
    truth_t: np.ndarray
    truth_xy: np.ndarray


@pytest.fixture(scope="module")
def stream() -> Stream:
    """60 s simulated (5 s standstill, then driving) with the GPS out from 15 s to 45 s."""
    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.sim.sensors import GpsParams, ImuParams, PotParams
    from suspension_analysis.sim.session import SessionConfig, simulate_session

    cfg = SessionConfig(laps=1, duration_s=60.0, seed=3, fine_rate_hz=200.0)
    cfg = replace(
        cfg,
        imu=ImuParams(rate_hz=IMU_HZ),
        pot=PotParams(rate_hz=IMU_HZ),
        gps=GpsParams(rate_hz=10.0, outages=(OUTAGE,)),
    )
    res = simulate_session(load_vehicle(None), cfg)
    s = res.session
    t0 = int(s.imu.stamp_ns[0])
    return Stream(
        (s.imu.stamp_ns - t0) * 1e-9,
        s.imu.angular_velocity,
        s.imu.linear_acceleration,
        (s.fix.stamp_ns - t0) * 1e-9,
        np.c_[s.fix.latitude_deg, s.fix.longitude_deg, s.fix.altitude_m],
        s.fix.status.astype(int),
        res.table["t_s"],
        np.c_[res.table["x_m"], res.table["y_m"]],
    )


def _filter() -> Any:
    from suspension_analysis.fusion.geodesy import Datum
    from suspension_analysis.fusion.online import FusionFilter
    from suspension_analysis.fusion.session import FusionConfig
    from suspension_analysis.sim.session import DEFAULT_DATUM

    return FusionFilter(FusionConfig(datum=Datum(*DEFAULT_DATUM)), max_outage_s=5.0)


def _run(
    f: Any,
    s: Stream,
    t_end: float = math.inf,
    t_offset: float = 0.0,
    every_s: float = 1.0,
    nan_window: tuple[float, float] | None = None,
) -> list[tuple[float, Any, Any]]:
    """Feed the stream (IMU and fixes merged in stamp order) up to ``t_end``; returns (t, diagnostics,
    state) once per ``every_s`` of stream time."""
    out: list[tuple[float, Any, Any]] = []
    j, next_t = 0, 0.0
    for i in range(s.t_imu.size):
        t = float(s.t_imu[i])
        if t > t_end:
            break
        while j < s.t_fix.size and s.t_fix[j] <= t:
            lat, lon, alt = s.fix[j]
            f.add_gps_fix(float(s.t_fix[j]) + t_offset, lat, lon, alt, None, int(s.fix_status[j]))
            j += 1
        w, a = s.gyro[i], s.force[i]
        if nan_window and nan_window[0] <= t < nan_window[1]:
            w = np.full(3, math.nan)
        f.add_imu(t + t_offset, w, a)
        if t >= next_t:
            out.append((t, f.diagnostics(), f.state))
            next_t += every_s
    return out


def _error_m(s: Stream, t: float, state: Any) -> float:
    k = int(np.searchsorted(s.truth_t, t))
    return float(np.hypot(*(np.asarray(state.position_enu_m)[:2] - s.truth_xy[min(k, len(s.truth_t) - 1)])))


def test_gps_outage_is_reported_and_the_filter_reconverges(stream: Stream) -> None:
    f = _filter()
    log = _run(f, stream)
    start, dur = OUTAGE
    before = [d for t, d, _ in log if 8.0 <= t < start]
    during = [d for t, d, _ in log if start + 6.0 <= t < start + dur]
    after = [(t, d, st) for t, d, st in log if t >= start + dur + 3.0]
    assert before and all(d.healthy for d in before)
    assert during and all(not d.healthy and d.gps_outage_s > 5.0 for d in during)
    assert max(d.gps_outage_s for d in during) > 20.0  # the outage is measured, not reset
    assert after and all(d.healthy and d.gps_outage_s < 1.0 for _, d, _ in after)
    assert all(np.all(np.isfinite(st.position_enu_m)) for _, _, st in log if st is not None)
    # re-convergence: after the fixes come back the position error returns to what it was before
    err_before = max(_error_m(stream, t, st) for t, _, st in log if 8.0 <= t < start)
    back = [(t, _error_m(stream, t, st)) for t, _, st in log if t >= start + dur]
    converged = [t for t, e in back if e < max(3.0 * err_before, 2.0)]
    assert converged, f"no re-convergence after the outage (errors {[round(e, 1) for _, e in back]})"
    print(
        f"re-converged {converged[0] - (start + dur):.1f} s after the fixes returned "
        f"(error before the outage <= {err_before:.2f} m; peak during {max(e for _, e in back):.1f} m)"
    )


def test_clock_jump_backwards_is_counted_and_survived(stream: Stream) -> None:
    """A looped replay: the same stamps again from the start."""
    f = _filter()
    _run(f, stream, t_end=12.0)
    first = f.diagnostics()
    log = _run(f, stream, t_end=12.0)  # loop: stamps jump back by 12 s
    d = f.diagnostics()
    assert d.imu.out_of_order + d.imu.received > first.imu.received  # every message accounted for
    assert d.imu.out_of_order > 0 or d.initialised  # refused as out of order, or the filter restarted
    assert all(np.all(np.isfinite(st.position_enu_m)) for _, _, st in log if st is not None)


def test_nan_burst_is_dropped_and_counted(stream: Stream) -> None:
    f = _filter()
    log = _run(f, stream, t_end=14.0, nan_window=(10.0, 11.0))
    d = f.diagnostics()
    n_nan = int(np.sum((stream.t_imu >= 10.0) & (stream.t_imu < 11.0)))
    assert d.imu.nonfinite == n_nan
    assert d.healthy
    assert all(np.all(np.isfinite(st.position_enu_m)) for _, _, st in log if st is not None)


@pytest.fixture
def load_estimator() -> Any:
    import rclpy

    from suspension_analysis.nodes.load_estimator import LoadEstimator

    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    node = LoadEstimator()
    try:
        yield node
    finally:
        node.destroy_node()
        if owner:
            rclpy.try_shutdown()


def _imu(ns: int, nan: bool = False) -> Any:
    from sensor_msgs.msg import Imu

    from suspension_analysis.nodes.common import ns_to_stamp

    m = Imu()
    m.header.stamp = ns_to_stamp(ns)
    m.linear_acceleration.z = math.nan if nan else 9.81
    return m


def _diag(node: Any) -> tuple[int, str, dict[str, str]]:
    got: list[Any] = []
    original = node.pub_diag.publish
    node.pub_diag.publish = got.append
    try:
        node.diagnostics()
    finally:
        node.pub_diag.publish = original
    st = got[-1].status[0]
    return (
        int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else int(st.level),
        st.message,
        {kv.key: kv.value for kv in st.values},
    )


@requires_ros
def test_load_estimator_stalled_imu_is_diagnosed(load_estimator: Any) -> None:
    from diagnostic_msgs.msg import DiagnosticStatus

    node = load_estimator
    level, message, _ = _diag(node)
    assert level == int.from_bytes(DiagnosticStatus.WARN, "little") and "no /imu/data" in message
    for i in range(10):
        node.on_imu(_imu(10**9 + i * 5_000_000))
    _, message, values = _diag(node)
    assert "stalled" not in message and float(values["imu_age_s"]) < node.imu_stall_s
    node.imu_stall_s = 0.05
    time.sleep(0.1)
    level, message, values = _diag(node)
    assert level == int.from_bytes(DiagnosticStatus.WARN, "little") and message.startswith("IMU stalled")


@requires_ros
def test_load_estimator_nan_burst_and_loop(load_estimator: Any) -> None:
    node = load_estimator
    for i in range(50):
        node.on_imu(_imu(10**9 + i * 5_000_000, nan=20 <= i < 30))
    assert node.counts["imu_bad"] == 10
    for i in range(50):  # the same stamps again, less than the jump tolerance (1 s) back: duplicates
        node.on_imu(_imu(10**9 + i * 5_000_000))
    assert node.counts["imu_bad"] == 10 + 50 and node.imu.jumps_back == 0
    node.imu.jump_back_ns = 100_000_000
    for i in range(50):  # now the loop is a clear jump back (> 0.1 s): the buffer restarts from it
        node.on_imu(_imu(10**9 + i * 5_000_000))
    _, _, values = _diag(node)
    assert node.imu.jumps_back == 1 and int(values["clock_jumps_back"]) == 1
    assert list(node.imu.stamps)[-1] == 10**9 + 49 * 5_000_000


@requires_ros
@pytest.mark.ros
def test_killed_node_restarts_and_resumes_publishing(ros_node: Any) -> None:
    """load_estimator killed (SIGKILL) mid-stream and started again: it publishes again (the time from
    the spawn is printed; it is dominated by Python imports and DDS discovery)."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu
    from suspension_analysis_msgs.msg import CornerLoads

    from suspension_analysis.nodes.common import ns_to_stamp, sensor_qos

    qos = sensor_qos()
    pub_imu = ros_node.create_publisher(Imu, "/imu/data", qos)
    pub_odom = ros_node.create_publisher(Odometry, "/fusion/odometry", qos)
    got: list[float] = []
    ros_node.create_subscription(
        CornerLoads, "/chassis/corner_loads", lambda m: got.append(time.monotonic()), qos
    )
    state = {"ns": 10**9}

    def tick() -> None:
        for _ in range(2):  # 200 Hz from a 100 Hz timer
            state["ns"] += 5_000_000
            imu, od = Imu(), Odometry()
            imu.header.stamp = od.header.stamp = ns_to_stamp(state["ns"])
            imu.linear_acceleration.z = 9.81
            od.pose.pose.orientation.w = 1.0
            od.twist.twist.linear.x = 20.0
            pub_imu.publish(imu)
            pub_odom.publish(od)

    ros_node.create_timer(0.01, tick)
    proc = start_node("suspension_analysis.nodes.load_estimator")
    try:
        assert spin_until(ros_node, lambda: len(got) > 20, 20.0), "no corner loads from the first start"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(5.0)
        spin_until(ros_node, lambda: False, 1.0)  # drain what the killed process had already sent
        got.clear()
        started = time.monotonic()
        proc = start_node("suspension_analysis.nodes.load_estimator")
        assert spin_until(ros_node, lambda: len(got) > 20, 15.0), "no corner loads after the restart"
        # from the spawn: Python imports, node start-up and DDS discovery (a killed participant is
        # only forgotten when its lease expires; the new one is matched independently)
        print(f"restarted load_estimator: first corner loads {got[0] - started:.2f} s after the spawn")
        assert proc.poll() is None
    finally:
        stop_node(proc)
