"""Unit tests of the stamp matching and batch worker shared by load_estimator and slip_inversion.

Plain Python (no ROS graph): the buffer, the "stream is flowing" rule, the pop of complete sets, the
diagnostic values and the worker's wake-up / error handling.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from suspension_analysis.nodes.sync import (
    BatchWorker,
    StampBuffer,
    buffer_values,
    dds_matches,
    flowing,
    pop_ready,
    unit_quaternion,
)

MS = 1_000_000


def test_push_refuses_out_of_order_duplicate_and_non_positive_stamps() -> None:
    b = StampBuffer(10)
    assert b.newest() == -1
    assert b.push(10 * MS, "a") and b.push(20 * MS, "b")
    assert not b.push(20 * MS, "dup")
    assert not b.push(15 * MS, "late")
    assert not b.push(0, "zero") and not b.push(-5, "negative")
    assert list(b.stamps) == [10 * MS, 20 * MS] and list(b.values) == ["a", "b"]
    assert b.rejected == 4 and b.jumps_back == 0 and b.newest() == 20 * MS


def test_a_jump_back_beyond_the_limit_restarts_the_buffer() -> None:
    b = StampBuffer(10, jump_back_ns=100 * MS)
    b.push(500 * MS, 1)
    b.push(600 * MS, 2)
    assert not b.push(550 * MS, 3)  # 50 ms back: out of order, refused
    assert b.push(400 * MS, 4)  # 200 ms back: a new clock
    assert b.jumps_back == 1 and list(b.stamps) == [400 * MS] and list(b.values) == [4]


def test_buffer_is_bounded() -> None:
    b = StampBuffer(3)
    for k in range(1, 6):
        b.push(k * MS, k)
    assert list(b.stamps) == [3 * MS, 4 * MS, 5 * MS] and list(b.values) == [3, 4, 5]


def test_find_and_lookup_take_the_nearest_within_tolerance() -> None:
    b = StampBuffer(10)
    for t in (10, 20, 30):
        b.push(t * MS, t)
    assert b.find(21 * MS, 2 * MS) == 20
    assert b.find(29 * MS, 2 * MS) == 30
    assert b.find(25 * MS, 5 * MS) == 30  # a tie: the latest
    assert b.find(25 * MS, 4 * MS) is None
    assert b.find(40 * MS, 5 * MS) is None and b.find(1 * MS, 5 * MS) is None
    assert b.lookup(np.array([21, 29, 25, 40], np.int64) * MS, 2 * MS) == [20, 30, None, None]
    assert StampBuffer(4).lookup(np.array([1, 2], np.int64), 10) == [None, None]
    assert StampBuffer(4).find(5, 10) is None


def test_flowing_rule() -> None:
    assert flowing(None, 10, 5, before_first=True)
    assert not flowing(None, 10, 5, before_first=False)
    assert flowing(6, 10, 5, before_first=False)  # seen 4 ns ago, timeout 5
    assert not flowing(5, 10, 5, before_first=True)  # seen exactly the timeout ago: silent


def test_unit_quaternion() -> None:
    assert unit_quaternion((0.0, 0.0, 0.0, 1.0))
    assert unit_quaternion((0.0, 0.0, 0.0, 1.0009))
    assert not unit_quaternion((0.0, 0.0, 0.0, 1.002))
    assert not unit_quaternion((math.nan, 0.0, 0.0, 1.0))
    assert not unit_quaternion((0.0, 0.0, 0.0, 0.0))


def _primary(arrivals: list[int]) -> StampBuffer:
    """Samples at stamps 10, 20, ... ms, value (name, arrival wall time ns)."""
    b = StampBuffer(10)
    for k, arrived in enumerate(arrivals):
        b.push((k + 1) * 10 * MS, (f"s{k}", arrived))
    return b


def test_pop_ready_waits_for_every_flowing_stream() -> None:
    b = _primary([0, 0, 0])
    # stream A has reached 25 ms, B 15 ms: only the 10 ms sample is complete
    values, stamps = pop_ready(b, lambda v: v[1], [(25 * MS, True), (15 * MS, True)], 10, max_wait_ns=100)
    assert stamps == [10 * MS] and values == [("s0", 0)]
    assert list(b.stamps) == [20 * MS, 30 * MS]
    # B silent: it no longer holds the samples back; A at 25 ms still holds the 30 ms one
    values, stamps = pop_ready(b, lambda v: v[1], [(25 * MS, True), (15 * MS, False)], 10, max_wait_ns=100)
    assert stamps == [20 * MS] and [v[0] for v in values] == ["s1"]
    assert list(b.stamps) == [30 * MS]


def test_pop_ready_releases_samples_that_waited_too_long_in_order() -> None:
    b = _primary([0, 50, 0])  # the third arrived early, but the second holds it back (stamp order)
    streams = [(-1, True)]
    assert pop_ready(b, lambda v: v[1], streams, now_ns=100, max_wait_ns=100) == ([], [])
    values, stamps = pop_ready(b, lambda v: v[1], streams, now_ns=101, max_wait_ns=100)
    assert stamps == [10 * MS] and len(b.stamps) == 2
    values, stamps = pop_ready(b, lambda v: v[1], streams, now_ns=151, max_wait_ns=100)
    assert stamps == [20 * MS, 30 * MS] and not b.stamps
    assert pop_ready(b, lambda v: v[1], streams, now_ns=1000, max_wait_ns=100) == ([], [])


def test_pop_ready_with_no_stream_to_wait_for_takes_everything() -> None:
    b = _primary([0, 0])
    assert pop_ready(b, lambda v: v[1], [], now_ns=0, max_wait_ns=100)[1] == [10 * MS, 20 * MS]


class _Sub:
    def __init__(self, n: int) -> None:
        self.n = n

    def get_publisher_count(self) -> int:
        return self.n


class _Pub:
    def __init__(self, n: int) -> None:
        self.n = n

    def get_subscription_count(self) -> int:
        return self.n


def test_diagnostic_values_keys_and_order() -> None:
    a, b = StampBuffer(10, jump_back_ns=1), StampBuffer(10, jump_back_ns=1)
    a.push(10, 0)
    a.push(5, 0)  # a jump back
    b.push(10, 0)
    b.push(11, 0)
    b.push(3, 0)  # a jump back
    b.push(4, 0)
    b.push(4, 0)  # the same stamp again
    b.push(3, 0)  # older, within jump_back_ns
    assert list(buffer_values({"imu": a, "odom": b}).items()) == [
        ("clock_jumps_back", 2),
        ("imu_buffered", 1),
        ("odom_buffered", 2),
        ("imu_stamps_repeated", 0),
        ("imu_stamps_late", 0),
        ("odom_stamps_repeated", 1),
        ("odom_stamps_late", 1),
    ]
    assert list(dds_matches({"loads": _Sub(1), "odom": _Sub(0)}, {"slip": _Pub(3)}).items()) == [
        ("loads_publishers", 1),
        ("odom_publishers", 0),
        ("slip_subscribers", 3),
    ]


def test_worker_runs_when_woken_and_survives_an_error() -> None:
    calls: list[int] = []
    errors: list[Exception] = []
    ran = threading.Event()

    def process() -> None:
        calls.append(len(calls))
        ran.set()
        if len(calls) == 1:
            raise RuntimeError("bad batch")

    w = BatchWorker("test_sync", process, lambda: False, errors.append, min_interval_s=0.0, poll_s=0.05)
    w.start()
    try:
        assert w.daemon and w.name == "test_sync"
        for expected in (1, 2):
            ran.clear()
            w.wake()
            assert ran.wait(10.0), "the worker did not run after wake()"
            assert len(calls) == expected
        assert len(errors) == 1 and isinstance(errors[0], RuntimeError) and w.is_alive()
    finally:
        w.shutdown()
    assert not w.is_alive() and w.stop_event.is_set()


def test_worker_looks_without_a_wake_only_while_samples_are_pending() -> None:
    looked = threading.Event()
    pending = threading.Event()
    w = BatchWorker("test_sync", looked.set, pending.is_set, lambda exc: None, 0.0, poll_s=0.01)
    w.start()
    try:
        # idle: several polls go by without a call (pending() answers False)
        assert not looked.wait(0.1)
        pending.set()
        assert looked.wait(10.0), "the worker did not look at pending samples"
    finally:
        w.shutdown()
    assert not w.is_alive()
