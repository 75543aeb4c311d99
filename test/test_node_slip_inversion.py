"""slip_inversion in this process (callbacks called directly, nothing spun), fed only /chassis/corner_loads
(the forces with the matched odometry's twist and the road-relative roll in the same message): the
per-sample tracker path against the vectorised batch path, the backlog path, the published bytes against
the offline inversion at the odometry's contact speeds and the road-relative camber (not the odometry's
world roll), the samples without odometry or road roll, and the plain-float helpers against the numpy
functions they replace."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from test.helpers.ros import requires_ros

pytestmark = requires_ros

N = 300


@pytest.fixture(scope="module")
def ros() -> Iterator[None]:
    import rclpy

    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    try:
        yield
    finally:
        if owner:
            rclpy.try_shutdown()


BANK = 0.1
"""rad, the road's crossfall under the car: in the odometry's world roll, not in the chassis state's."""


def _roll_road(n: int) -> np.ndarray:
    return 0.02 * np.sin(2 * np.pi * np.arange(n) * 1e-3)


def _messages(n: int, seed: int = 3) -> tuple[list[bytes], list[bytes]]:
    """Serialised odometry and corner loads of a 1 kHz sequence: smooth forces with noise, body roll on a
    banked road, pitch and yaw rate; a wheel lift and a saturated target on the way. Each corner-loads
    message carries the twist of the odometry of its stamp and the road-relative roll, as the load
    estimator publishes them; the odometry is for the independent reference (its world roll holds the
    bank)."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from scipy.spatial.transform import Rotation
    from suspension_analysis_msgs.msg import CornerLoads

    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    ph = rng.uniform(0, 2 * np.pi, (1, 4))
    fz = 5000 + 1500 * np.sin(2 * np.pi * 2 * t[:, None] + ph)
    fx = 1200 * np.sin(2 * np.pi * 1.5 * t[:, None] + ph) + rng.normal(0, 30, (n, 4))
    fy = 4000 * np.sin(2 * np.pi * 1.0 * t[:, None] + 2 * ph) + rng.normal(0, 30, (n, 4))
    fz[100:105, 3] = 20.0  # wheel lift
    fx[200:203, 0] = 5e4  # beyond the envelope
    roll = _roll_road(n)
    quat = Rotation.from_euler("ZYX", np.stack([0.3 * t, 0.01 * t, BANK + roll], 1)).as_quat()
    odom, loads = [], []
    for i in range(n):
        ns = 2_000_000_000 + i * 1_000_000
        od = Odometry()
        od.header.stamp.sec, od.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        od.header.frame_id, od.child_frame_id = "map", "base_link"
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quat[i])
        od.twist.twist.linear.x = 35.0 + 2 * math.sin(t[i])
        od.twist.twist.angular.z = 0.4 * math.sin(3 * t[i])
        od.twist.twist.angular.y = 0.05 * math.cos(5 * t[i])
        cl = CornerLoads()
        cl.header.stamp, cl.header.frame_id = od.header.stamp, "base_link"
        cl.fz_n, cl.fx_n, cl.fy_n = fz[i].tolist(), fx[i].tolist(), fy[i].tolist()
        cl.fz_std_n, cl.fx_std_n, cl.fy_std_n = [300.0] * 4, [40.0] * 4, [60.0] * 4
        cl.fz_model_n, cl.fz_potentiometer_n = fz[i].tolist(), fz[i].tolist()
        if i == 150:
            cl.fx_std_n = [math.nan, 40.0, 40.0, 40.0]  # NaN std: 1e3 N as the batch path
        lin, ang = od.twist.twist.linear, od.twist.twist.angular
        cl.velocity_mps = [lin.x, lin.y, lin.z]
        cl.angular_velocity_radps = [ang.x, ang.y, ang.z]
        cl.roll_road_rad = float(roll[i])
        odom.append(serialize_message(od))
        loads.append(serialize_message(cl))
    return odom, loads


def _node(batch_min: int) -> tuple[Any, list[bytes]]:
    from suspension_analysis.nodes.slip_inversion import SlipInversion

    node = SlipInversion()
    node.batch_worker.stop_event.set()  # no worker thread: everything below runs in the callbacks
    node.batch_worker.join(timeout=2.0)
    node.batch_min = batch_min
    sent: list[bytes] = []
    node.pub.publish = sent.append  # type: ignore[method-assign, assignment]
    return node, sent


def _decode(raw: list[bytes]) -> dict[str, np.ndarray]:
    from rclpy.serialization import deserialize_message
    from suspension_analysis_msgs.msg import TyreSlip

    msgs = [deserialize_message(b, TyreSlip) for b in raw]
    out = {
        name: np.array([np.asarray(getattr(m, name), float) for m in msgs])
        for name in ("slip_angle_rad", "slip_ratio", "slip_angle_std_rad", "slip_ratio_std", "grip_utilisation")
    }
    out["saturated"] = np.array([list(m.saturated) for m in msgs], bool)
    out["stamp"] = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs])
    assert all(m.header.frame_id == "base_link" for m in msgs)
    return out


def _same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    np.testing.assert_array_equal(a["stamp"], b["stamp"])
    np.testing.assert_array_equal(a["saturated"], b["saturated"])
    for name in ("slip_angle_rad", "slip_ratio"):
        np.testing.assert_array_equal(np.isnan(a[name]), np.isnan(b[name]))
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-6, equal_nan=True)
    np.testing.assert_allclose(a["grip_utilisation"], b["grip_utilisation"], rtol=1e-9, equal_nan=True)
    for name in ("slip_angle_std_rad", "slip_ratio_std"):
        np.testing.assert_allclose(a[name], b[name], rtol=1e-3, equal_nan=True)


@pytest.fixture(scope="module")
def batch_reference(ros: None) -> tuple[list[bytes], list[bytes], dict[str, np.ndarray]]:
    """The messages and what the vectorised inversion (the per-sample tracker's reference) publishes for them."""
    odom, loads = _messages(N)
    node, sent = _node(batch_min=1)
    try:
        for c in loads:
            node.on_loads_raw(c)
        assert node.tracker.counts["tracked"] == 0
        assert node.counts["no_road_roll"] == node.counts["no_odometry"] == 0
    finally:
        node.destroy_node()
    return odom, loads, _decode(sent)


def test_per_sample_path_equals_the_batch_path(batch_reference: Any) -> None:
    _, loads, ref = batch_reference
    node, sent = _node(batch_min=32)
    try:
        for k, c in enumerate(loads):
            node.on_loads_raw(c)
            assert len(sent) == node.counts["published"] == k + 1  # published in its own callback
        assert node.counts["published"] == N and node.counts["worker_errors"] == 0
        c = node.tracker.counts
        assert c["tracked"] > 0.9 * 4 * N and c["undefined"] == 5  # the wheel lift
        assert node.counts["saturated"] == ref["saturated"].any(axis=1).sum() > 0
    finally:
        node.destroy_node()
    got = _decode(sent)
    _same(got, ref)
    assert np.isnan(got["slip_angle_rad"][100:105, 3]).all()


def test_backlog_goes_through_the_batch_path(batch_reference: Any) -> None:
    """Loads that arrive while an inversion runs (here: the round held) wait in the buffer; the next round
    takes them together through one vectorised call, and the tracker carries on from its last row."""
    _, loads, ref = batch_reference
    node, sent = _node(batch_min=32)
    try:
        for i in range(50):
            node.on_loads_raw(loads[i])
        with node._round:  # the worker is inverting: the callbacks only buffer
            for i in range(50, 90):
                node.on_loads_raw(loads[i])
        assert len(sent) == 50 and len(node.loads.stamps) == 40
        tracked = node.tracker.counts["tracked"]
        node.process()  # the worker's next round
        assert len(sent) == 90 and node.tracker.counts["tracked"] == tracked  # the batch path
        for i in range(90, 99):
            node.on_loads_raw(loads[i])
        assert node.tracker.counts["tracked"] == tracked + 4 * 9  # warm-started from the batch's last row
    finally:
        node.destroy_node()
    _same(_decode(sent), {k: v[:99] for k, v in ref.items()})


def test_bad_loads_message_is_counted(ros: None) -> None:
    from suspension_analysis_msgs.msg import CornerLoads

    node, sent = _node(batch_min=32)
    try:
        from rclpy.serialization import serialize_message

        node.on_loads_raw(b"\x00\x01\x00\x00" + b"\x00" * 20)
        msg = CornerLoads()
        msg.header.stamp.sec = 5
        raw = serialize_message(msg)
        node.on_loads_raw(raw[:-8])  # without the road roll (a layout without the motion fields)
        assert node.counts["loads_bad"] == 2 and not sent
        with node._round:
            node.on_loads(msg)  # the deserialised variant: a valid, all-zero message is buffered
        assert node.counts["loads_bad"] == 2 and len(node.loads.stamps) == 1 and not sent
    finally:
        node.destroy_node()


def test_camber_is_the_road_roll_of_the_chassis_state(batch_reference: Any) -> None:
    """What the node publishes, fed only the corner loads, is the offline inversion at the offline camber
    and contact speed of the odometry and chassis state the load estimator matched to each stamp: static
    camber plus the roll relative to the road (not the odometry's roll, which holds the road's bank too)
    and ``(v + omega x r)_x`` of the odometry's twist, both from the vehicle file, computed here
    independently."""
    from rclpy.serialization import deserialize_message
    from suspension_analysis_msgs.msg import CornerLoads

    from suspension_analysis.chassis.slip import invert_slip
    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.nodes import cdr
    from suspension_analysis.tyre.model import load_tir

    odom, loads, ref = batch_reference
    veh = load_vehicle()
    tyre = load_tir(veh.tyres.tir_files[0])
    assert veh.tyres.tir_files[1] == veh.tyres.tir_files[0]
    cl = [deserialize_message(b, CornerLoads) for b in loads]
    f = {k: np.array([getattr(m, k) for m in cl], float) for k in ("fx_n", "fy_n", "fz_n", "fx_std_n", "fy_std_n")}
    tw = np.array([cdr.odometry(b)[2] for b in odom])
    c = veh.geometry.corners_m
    vx = tw[:, [0]] + tw[:, [4]] * c[:, 2] - tw[:, [5]] * c[:, 1]  # v_x + w_y r_z - w_z r_y
    static = np.array([-1.0, 1.0, -1.0, 1.0]) * veh.suspension.static_camber_rad
    roll = _roll_road(N)

    def expected(gamma: np.ndarray) -> np.ndarray:
        return invert_slip(
            tyre, tyre, f["fx_n"], f["fy_n"], f["fz_n"], gamma, vx, veh.tyres.pressure_pa,
            np.nan_to_num(f["fx_std_n"], nan=1e3), f["fy_std_n"],
        ).slip_angle_rad

    road = expected(static + roll[:, None])
    np.testing.assert_allclose(ref["slip_angle_rad"], road, rtol=0, atol=1e-9, equal_nan=True)
    world = expected(static + (BANK + roll)[:, None])  # what the odometry's roll would give
    assert np.nanmax(np.abs(world - road)) > 1e-3


@pytest.mark.parametrize(
    "v, w, matched",
    [
        ((1.0, 0.0, 0.0), (0.0, 0.0, 0.1), True),
        ((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), False),
        ((1.0, 0.0, 0.0), (0.0, 0.0, math.nan), False),
        ((math.inf, 0.0, 0.0), (0.0, 0.0, 0.0), False),
        ((1.0, 0.0, 0.0), (0.0, -math.inf, 0.0), False),
    ],
)
def test_motion_is_the_odometry_or_none(v: tuple[float, ...], w: tuple[float, ...], matched: bool) -> None:
    from suspension_analysis.nodes.slip_inversion import _motion
    from suspension_analysis.nodes.sync import finite

    assert finite(v, w) == matched
    assert _motion(v, w) == ((None, v, w) if matched else None)


def test_loads_without_odometry_or_road_roll(batch_reference: Any) -> None:
    """A NaN velocity (the load estimator matched no odometry) gives an undefined slip, counted as
    no_odometry, as a sample without odometry always did; a NaN road roll gives the slip at the static
    camber (the offline rule), counted as no_road_roll."""
    from rclpy.serialization import deserialize_message, serialize_message
    from suspension_analysis_msgs.msg import CornerLoads

    _, loads, ref = batch_reference
    msgs = [deserialize_message(b, CornerLoads) for b in loads[:3]]
    msgs[1].velocity_mps = [math.nan, 0.0, 0.0]
    msgs[2].roll_road_rad = math.nan
    static = deserialize_message(loads[2], CornerLoads)
    static.roll_road_rad = 0.0  # the reference: the same sample at zero road roll (static camber)
    node, sent = _node(batch_min=32)
    try:
        for m in msgs:
            node.on_loads_raw(serialize_message(m))
        assert node.counts["no_odometry"] == 1 and node.counts["no_road_roll"] == 1
    finally:
        node.destroy_node()
    check, sent_static = _node(batch_min=32)
    try:
        check.on_loads_raw(loads[0])
        check.on_loads_raw(loads[1])
        check.on_loads_raw(serialize_message(static))
    finally:
        check.destroy_node()
    got, want = _decode(sent), _decode(sent_static)
    assert np.isnan(got["slip_angle_rad"][1]).all() and np.isnan(got["slip_ratio"][1]).all()
    np.testing.assert_allclose(got["slip_angle_rad"][0], ref["slip_angle_rad"][0], atol=1e-6)
    np.testing.assert_allclose(got["slip_angle_rad"][2], want["slip_angle_rad"][2], atol=1e-6)
    assert np.abs(want["slip_angle_rad"][2] - ref["slip_angle_rad"][2]).max() > 0  # the roll mattered


def test_clean_equals_nan_to_num() -> None:
    from suspension_analysis.nodes.slip_inversion import _clean

    for x in (math.nan, math.inf, -math.inf, 0.0, -3.5, 1e308):
        assert _clean(x, 1e3) == float(np.nan_to_num(x, nan=1e3))


def test_a_failing_sample_is_counted_and_the_rest_published(batch_reference: Any) -> None:
    _, loads, _ = batch_reference
    node, sent = _node(batch_min=32)
    step = node.tracker.step
    bad = 2_000_000_000 + 5 * 1_000_000

    def flaky(stamp: int, *args: Any) -> Any:
        if stamp == bad:
            raise RuntimeError("boom")
        return step(stamp, *args)

    node.tracker.step = flaky
    try:
        for i in range(3):
            node.on_loads_raw(loads[i])
        with node._round:  # loads 3..9 wait for a busy round, then go together (7 < 32: per sample)
            for i in range(3, 10):
                node.on_loads_raw(loads[i])
        node.process()
        assert node.counts["worker_errors"] == 1 and node.counts["published"] == 9 == len(sent)
        assert bad not in _decode(sent)["stamp"]
    finally:
        node.destroy_node()


@pytest.mark.parametrize("batch_min", [1, 32])
def test_diagnostics_carry_the_understeer_angle_of_the_published_slips(batch_min: int) -> None:
    """/chassis/state has no understeer field: the node reports the offline equation's angle of the
    samples since its last diagnostics (the last one and their mean), batch and per-sample paths alike."""
    import rclpy

    from suspension_analysis.chassis.balance import understeer_angle

    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    _, loads = _messages(N)
    node, sent = _node(batch_min=batch_min)
    diags: list[Any] = []
    node.pub_diag.publish = diags.append  # type: ignore[method-assign, assignment]
    try:
        for c in loads:
            node.on_loads_raw(c)
        node.diagnostics()
        node.diagnostics()
    finally:
        node.destroy_node()
        if owner:
            rclpy.try_shutdown()
    got = _decode(sent)
    t = (got["stamp"] - 2_000_000_000) * 1e-9
    expected = understeer_angle(got["slip_angle_rad"], 0.4 * np.sin(3 * t))
    finite = expected[np.isfinite(expected)]
    first = {kv.key: kv.value for kv in diags[0].status[0].values}
    assert float(first["understeer_rad"]) == pytest.approx(finite[-1], abs=1e-6)
    assert float(first["understeer_mean_rad"]) == pytest.approx(finite.mean(), abs=1e-6)
    assert finite.size > 0.9 * N and np.abs(finite).max() > 0
    second = {kv.key: kv.value for kv in diags[1].status[0].values}
    assert math.isnan(float(second["understeer_mean_rad"]))  # no sample since the last diagnostics
