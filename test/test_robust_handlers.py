"""Hostile messages into the nodes' callbacks, called directly in this process (no DDS traffic).

NaN, ±inf, huge values, zero, negative or huge stamps, out-of-order stamps, JointState with names
and positions of different lengths, empty arrays, non-unit quaternions: each node must count and
drop what it cannot use, keep its buffers bounded, and never raise — neither in the callback nor in
the batch processing and diagnostics that follow.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from test.helpers.ros import requires_ros

pytestmark = [requires_ros, pytest.mark.filterwarnings("ignore::RuntimeWarning")]

CORNER_NAMES = ("front_left", "front_right", "rear_left", "rear_right")
HOSTILE = (math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, 5e-324, 1e30, -1e30)
_SETTINGS = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

sane = st.floats(-50.0, 50.0)
value = sane | st.sampled_from(HOSTILE)
hostile_value = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(HOSTILE)


@st.composite
def quaternion(draw: st.DrawFn) -> tuple[float, float, float, float]:
    if draw(st.integers(0, 4)) == 0:  # one in five: anything at all
        return tuple(draw(hostile_value) for _ in range(4))  # type: ignore[return-value]
    yaw, roll = draw(st.floats(-math.pi, math.pi)), draw(st.floats(-0.1, 0.1))
    cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    return (cy * sr, sy * sr, sy * cr, cy * cr)  # yaw after roll (x, y, z, w)


@st.composite
def stamp_ns(draw: st.DrawFn) -> int:
    """Nanoseconds of a first stamp: usually plausible, sometimes zero, negative or near the int32 end."""
    kind = draw(st.integers(0, 5))
    if kind == 0:
        return int(draw(st.integers(-(2**31), 2**31 - 100))) * 1_000_000_000
    if kind == 1:
        return 0
    return int(draw(st.integers(1, 10_000))) * 1_000_000_000 + int(draw(st.integers(0, 999_999_999)))


def _stamp(msg: Any, ns: int, nanosec_overflow: bool = False) -> None:
    sec = max(-(2**31), min(2**31 - 1, ns // 1_000_000_000))
    msg.header.stamp.sec = int(sec)
    # nanosec is uint32: a malformed stamp may carry more than a second in it
    msg.header.stamp.nanosec = int(ns % 1_000_000_000) + (3_000_000_000 if nanosec_overflow else 0)


@st.composite
def stream(draw: st.DrawFn) -> list[tuple[str, dict[str, Any]]]:
    """A short interleaved stream of IMU, travel, odometry and corner-loads messages with hostile fields."""
    t0 = draw(stamp_ns())
    dt = draw(st.sampled_from([1_000_000, 5_000_000, 0, -5_000_000]))  # 1 kHz, 200 Hz, stuck, backwards
    n = draw(st.integers(0, 40))
    events: list[tuple[str, dict[str, Any]]] = []
    for i in range(n):
        t = t0 + i * dt + (draw(st.integers(-2_000_000, 2_000_000)) if draw(st.integers(0, 9)) == 0 else 0)
        overflow = draw(st.integers(0, 30)) == 0
        events.append(
            (
                "imu",
                {
                    "t": t,
                    "overflow": overflow,
                    "w": [draw(value) for _ in range(3)],
                    "f": [draw(value) for _ in range(3)],
                },
            )
        )
        names = draw(
            st.lists(st.sampled_from([*CORNER_NAMES, "", "FRONT_LEFT", "x"]), max_size=6)
            | st.just(list(CORNER_NAMES))
        )
        positions = draw(st.lists(st.floats(-0.05, 0.05) | st.sampled_from(HOSTILE), max_size=6))
        events.append(("travel", {"t": t, "overflow": overflow, "name": names, "position": positions}))
        events.append(
            (
                "odom",
                {
                    "t": t,
                    "overflow": overflow,
                    "q": draw(quaternion()),
                    "v": [draw(st.floats(0, 90) | st.sampled_from(HOSTILE))] + [draw(value), 0.0],
                    "w": [draw(value) for _ in range(3)],
                },
            )
        )
        events.append(
            (
                "loads",
                {
                    "t": t,
                    "overflow": overflow,
                    "rows": [
                        [draw(st.floats(-8000, 8000) | st.sampled_from(HOSTILE)) for _ in range(4)]
                        for _ in range(8)
                    ],
                    # velocity (3), angular velocity (3), road roll: the matched motion it carries
                    "motion": [draw(st.floats(0, 90) | st.sampled_from(HOSTILE))] + [draw(value) for _ in range(6)],
                },
            )
        )
    return events


@pytest.fixture(scope="module")
def nodes() -> Iterator[tuple[Any, Any]]:
    """A load_estimator and a slip_inversion node in this process (default rclpy context, no spinning)."""
    import rclpy

    from suspension_analysis.nodes.load_estimator import LoadEstimator
    from suspension_analysis.nodes.slip_inversion import SlipInversion

    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    le = LoadEstimator()
    si = SlipInversion()
    si.batch_worker.stop_event.set()  # no worker thread: an exception in process() must surface in the test
    si.batch_worker.join(timeout=2.0)
    try:
        yield le, si
    finally:
        le.destroy_node()
        si.destroy_node()
        if owner:
            rclpy.try_shutdown()


def _fresh(node: Any, names: tuple[str, ...]) -> None:
    from suspension_analysis.nodes.load_estimator import StampBuffer

    for name in names:
        setattr(node, name, StampBuffer(getattr(node, name).stamps.maxlen))


def _feed(le: Any, si: Any, events: list[tuple[str, dict[str, Any]]]) -> None:
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState
    from suspension_analysis_msgs.msg import CornerLoads

    for kind, e in events:
        if kind == "imu":
            imu = Imu()
            _stamp(imu, e["t"], e["overflow"])
            imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = e["w"]
            imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = e["f"]
            le.on_imu(imu)
        elif kind == "travel":
            js = JointState()
            _stamp(js, e["t"], e["overflow"])
            js.name, js.position = e["name"], e["position"]
            js.velocity = e["position"][:1]
            le.on_travel(js)
        elif kind == "odom":
            od = Odometry()
            _stamp(od, e["t"], e["overflow"])
            o = od.pose.pose.orientation
            o.x, o.y, o.z, o.w = e["q"]
            od.twist.twist.linear.x, od.twist.twist.linear.y, od.twist.twist.linear.z = e["v"]
            od.twist.twist.angular.x, od.twist.twist.angular.y, od.twist.twist.angular.z = e["w"]
            le.on_odom(od)
        else:
            cl = CornerLoads()
            _stamp(cl, e["t"], e["overflow"])
            rows = e["rows"]
            cl.fz_n, cl.fx_n, cl.fy_n = rows[0], rows[1], rows[2]
            cl.fz_std_n, cl.fx_std_n, cl.fy_std_n = rows[3], rows[4], rows[5]
            cl.fz_model_n, cl.fz_potentiometer_n = rows[6], rows[7]
            m = e.get("motion", [30.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0])
            cl.velocity_mps, cl.angular_velocity_radps, cl.roll_road_rad = m[0:3], m[3:6], m[6]
            si.on_loads(cl)


@_SETTINGS
@given(events=stream(), drain=st.booleans())
def test_hostile_stream_is_counted_never_raised(
    nodes: tuple[Any, Any], events: list[Any], drain: bool
) -> None:
    le, si = nodes
    _fresh(le, ("imu", "travel", "odom"))
    _fresh(si, ("loads",))
    le.model.reset()
    _feed(le, si, events)
    if drain:  # pretend every sample waited long enough: the whole buffer goes to the model
        le.max_wait_ns = -(2**62)
    try:
        le.process()
        si.process()
    finally:
        le.max_wait_ns = int(0.3e9)
    le.diagnostics()
    si.diagnostics()
    for counts in (le.counts, si.counts):
        assert all(isinstance(v, int) and v >= 0 for v in counts.values())
    assert si.counts["worker_errors"] == 0
    for buf in (le.imu, le.travel, le.odom, si.loads):
        assert len(buf.stamps) == len(buf.values) <= buf.stamps.maxlen
        s = np.fromiter(buf.stamps, np.int64)
        assert np.all(s > 0) and np.all(np.diff(s) > 0)  # only positive, increasing stamps are kept


def test_bad_imu_values_are_counted(nodes: tuple[Any, Any]) -> None:
    le, _ = nodes
    _fresh(le, ("imu", "travel", "odom"))
    before = le.counts["imu_bad"]
    published = le.counts["published"] + le.counts["model_errors"]
    events = [
        (
            "imu",
            {
                "t": 10**9 + i,
                "overflow": False,
                "w": [math.nan if i == 1 else 0.0, 0.0, 0.0],
                "f": [0.0, 0.0, math.inf if i == 2 else 9.81],
            },
        )
        for i in range(4)
    ]
    events.append(("imu", {"t": -5 * 10**9, "overflow": False, "w": [0.0] * 3, "f": [0.0] * 3}))
    events.append(("imu", {"t": 0, "overflow": False, "w": [0.0] * 3, "f": [0.0] * 3}))
    _feed(le, le, events)
    assert le.counts["imu_bad"] - before == 4  # NaN, inf, negative stamp, zero stamp
    # the two good samples are buffered, or already estimated (the node processes a sample in the
    # callback that completes it; here no odometry flows, so an accepted sample is complete at once)
    assert len(le.imu.stamps) + le.counts["published"] + le.counts["model_errors"] - published == 2


def test_bad_odometry_is_counted(nodes: tuple[Any, Any]) -> None:
    le, si = nodes
    _fresh(le, ("odom",))
    before = le.counts["odom_bad"]
    unit = (0.0, 0.0, 0.0, 1.0)
    bad = [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 2.0)]
    events = [
        ("odom", {"t": 10**9 + i, "overflow": False, "q": q, "v": [10.0, 0.0, 0.0], "w": [0.0] * 3})
        for i, q in enumerate([unit, *bad])
    ]
    _feed(le, si, events)
    assert le.counts["odom_bad"] - before == 3


def test_clean_stream_reaches_the_models(nodes: tuple[Any, Any]) -> None:
    """The hostile test above exercises the models only if a plausible stream gets through: check it does."""
    le, si = nodes
    _fresh(le, ("imu", "travel", "odom"))
    _fresh(si, ("loads",))
    le.model.reset()
    before = le.counts["published"], si.counts["published"]
    events: list[tuple[str, dict[str, Any]]] = []
    for i in range(30):
        t = 5 * 10**9 + i * 5_000_000
        events.append(("imu", {"t": t, "overflow": False, "w": [0.0, 0.0, 0.1], "f": [0.5, 2.0, 9.81]}))
        events.append(
            ("travel", {"t": t, "overflow": False, "name": list(CORNER_NAMES), "position": [0.01] * 4})
        )
        events.append(
            (
                "odom",
                {
                    "t": t,
                    "overflow": False,
                    "q": (0.0, 0.0, 0.0, 1.0),
                    "v": [30.0, 0.0, 0.0],
                    "w": [0.0, 0.0, 0.1],
                },
            )
        )
        events.append(
            (
                "loads",
                {
                    "t": t,
                    "overflow": False,
                    "rows": [[3000.0] * 4, [100.0] * 4, [500.0] * 4] + [[50.0] * 4] * 5,
                },
            )
        )
    _feed(le, si, events)
    le.process()
    si.process()
    assert (le.counts["published"] - before[0], si.counts["published"] - before[1]) == (30, 30)
