"""Stamp matching and the batch worker shared by ``load_estimator`` and ``slip_inversion``.

No physics and no ROS here (plain Python, numpy and threading), so the mechanism can be unit-tested
without a graph:

* :class:`StampBuffer`: a bounded, stamp-ordered buffer with nearest-stamp lookup;
* :func:`flowing` and :func:`pop_ready`: a primary sample waits for the other streams of its stamp only
  while they flow, and at most ``max_wait_ns`` of wall time;
* :class:`BatchWorker`: the thread woken by the message that completes a set, which also looks every
  ``poll_s`` while samples are buffered (so the tail of a session goes out);
* :class:`BatchNode`: the node side of it (start, error count and log), mixed into both nodes;
* :func:`buffer_values` and :func:`dds_matches`: the diagnostic values both nodes report.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from suspension_analysis.stamps import ACCEPT, JUMP, JUMP_BACK_NS, LATE, stamp_verdict

if TYPE_CHECKING:
    from rclpy.impl.rcutils_logger import RcutilsLogger


class StampBuffer:
    """Bounded buffer of (stamp_ns, value) in stamp order; out-of-order and duplicate stamps are refused.

    The rule is :func:`suspension_analysis.stamps.stamp_verdict` (the offline intake's thresholds): a
    stamp more than ``jump_back_ns`` older than the newest is a jump of the clock backwards (a looped
    replay, a restarted source): the buffer is emptied and restarts from it (counted in ``jumps_back``),
    instead of refusing every later message. Refused messages are counted in ``rejected``, split into
    ``repeated`` (the newest stamp again) and ``late`` (older, or a stamp <= 0).
    """

    def __init__(self, maxlen: int, jump_back_ns: int = JUMP_BACK_NS) -> None:
        self.stamps: deque[int] = deque(maxlen=maxlen)
        self.values: deque[Any] = deque(maxlen=maxlen)
        self.rejected = 0
        self.repeated = 0
        self.late = 0
        self.jumps_back = 0
        self.jump_back_ns = jump_back_ns
        # Newest stamp accepted, also once popped: a node that processes each sample as it completes
        # empties the buffer, and a duplicate arriving then must still be refused.
        self.last_ns = -1

    def push(self, stamp_ns: int, value: Any) -> bool:
        last = self.stamps[-1] if self.stamps else self.last_ns
        verdict = stamp_verdict(last, stamp_ns, self.jump_back_ns)
        if verdict == JUMP:
            self.jumps_back += 1
            self.stamps.clear()
            self.values.clear()
            verdict = stamp_verdict(-1, stamp_ns, self.jump_back_ns)
        if verdict != ACCEPT:
            self.rejected += 1
            if verdict == LATE:
                self.late += 1
            else:
                self.repeated += 1
            return False
        self.stamps.append(stamp_ns)
        self.values.append(value)
        self.last_ns = stamp_ns
        return True

    def newest(self) -> int:
        """Newest stamp, ns (-1 when empty)."""
        return self.stamps[-1] if self.stamps else -1

    def find(self, stamp_ns: int, tolerance_ns: int) -> Any:
        """The value nearest to ``stamp_ns`` within ``tolerance_ns`` (the latest on a tie), else None.

        Scans back from the newest entry: the wanted stamp is nearly always among the last few."""
        stamps = self.stamps
        best, best_d = None, tolerance_ns + 1
        for k in range(len(stamps) - 1, -1, -1):
            d = stamps[k] - stamp_ns
            if d < 0:
                if -d < best_d:
                    best, best_d = k, -d
                break
            if d < best_d:
                best, best_d = k, d
        return None if best is None or best_d > tolerance_ns else self.values[best]

    def lookup(self, stamps_ns: np.ndarray, tolerance_ns: int) -> list[Any]:
        """For each stamp, the nearest value within ``tolerance_ns`` (the latest such), else None."""
        if not self.stamps:
            return [None] * len(stamps_ns)
        s = np.fromiter(self.stamps, np.int64, len(self.stamps))
        j = np.clip(np.searchsorted(s, stamps_ns + tolerance_ns, side="right") - 1, 0, len(s) - 1)
        vals = list(self.values)
        return [
            vals[k] if abs(int(s[k]) - int(t)) <= tolerance_ns else None
            for k, t in zip(j, stamps_ns, strict=True)
        ]


def finite(*arrays: Any) -> bool:
    """Every element of every argument is finite.

    Tuples and lists of numbers (what the raw-CDR readers return) are checked with ``math.isfinite``
    (~0.3 us for three values, against ~4 us for numpy on a small array); anything else with numpy."""
    for a in arrays:
        if isinstance(a, tuple | list):
            try:
                if not all(map(math.isfinite, a)):
                    return False
                continue
            except TypeError:  # nested, or not numbers: numpy decides
                pass
        if not np.all(np.isfinite(np.asarray(a, np.float64))):
            return False
    return True


def unit_quaternion(q: Sequence[float], tolerance: float = 1e-3) -> bool:
    """``q`` (4,) is finite and its norm is 1 within ``tolerance``."""
    return finite(q) and abs(math.sqrt(sum(c * c for c in q)) - 1.0) <= tolerance


def flowing(seen_ns: int | None, now_ns: int, timeout_ns: int, before_first: bool) -> bool:
    """Does a sample wait for a stream last seen at ``seen_ns`` (monotonic ns, None: never)?

    While it flows: a message within ``timeout_ns`` of ``now_ns``. A stream not seen yet counts as
    ``before_first`` (True for one that starts late but is needed, False for an optional one)."""
    if seen_ns is None:
        return before_first
    return now_ns - seen_ns < timeout_ns


def pop_ready(
    primary: StampBuffer,
    arrived_ns: Callable[[Any], int],
    streams: Sequence[tuple[int, bool]],
    now_ns: int,
    max_wait_ns: int,
) -> tuple[list[Any], list[int]]:
    """Pop from ``primary``, in stamp order, the samples whose set is complete; returns (values, stamps).

    ``streams`` holds (newest stamp ns, flowing) of each stream a sample waits for. A sample of stamp
    ``s`` is complete when, for every stream, a message at or after ``s`` has arrived (stamps only
    increase, so no nearer one can come), or the stream is not flowing, or the sample has waited more
    than ``max_wait_ns`` since ``arrived_ns(value)`` (wall time). The first incomplete sample stops it.
    """
    values: list[Any] = []
    stamps: list[int] = []
    while primary.stamps:
        s = primary.stamps[0]
        expired = now_ns - arrived_ns(primary.values[0]) > max_wait_ns
        if not all(newest >= s or not flows or expired for newest, flows in streams):
            break
        values.append(primary.values.popleft())
        stamps.append(primary.stamps.popleft())
    return values, stamps


class BatchWorker(threading.Thread):
    """Daemon thread that runs ``process()`` when woken (:meth:`wake`), or every ``poll_s`` while
    ``pending()`` says samples are buffered (their wait may have run out).

    An exception from ``process()`` goes to ``on_error`` and the thread carries on (a bad batch must
    not kill the worker). After a round it rests so that rounds start at least ``min_interval_s``
    apart; sets that complete meanwhile go into the next round together.
    """

    def __init__(
        self,
        name: str,
        process: Callable[[], None],
        pending: Callable[[], bool],
        on_error: Callable[[Exception], None],
        min_interval_s: float,
        poll_s: float = 0.1,
    ) -> None:
        super().__init__(name=name, daemon=True)
        self.wake_event = threading.Event()
        self.stop_event = threading.Event()
        self._process, self._pending, self._on_error = process, pending, on_error
        self.min_interval_s = min_interval_s
        self.poll_s = poll_s

    def start(self) -> None:
        sys.setswitchinterval(0.0005)  # the callbacks must get the GIL quickly while the worker computes
        super().start()

    def wake(self) -> None:
        self.wake_event.set()

    def run(self) -> None:
        while not self.stop_event.is_set():
            woken = self.wake_event.wait(self.poll_s)
            self.wake_event.clear()
            if not woken and not self._pending():
                continue  # idle
            started = time.monotonic()
            try:
                self._process()
            except Exception as exc:  # a bad batch must not kill the worker
                self._on_error(exc)
            rest = self.min_interval_s - (time.monotonic() - started)
            if rest > 0:
                self.stop_event.wait(rest)

    def shutdown(self, timeout_s: float = 2.0) -> None:
        """Stop the loop and join the thread (unless called from it)."""
        self.stop_event.set()
        if self.is_alive() and threading.current_thread() is not self:
            self.join(timeout=timeout_s)


class BatchNode:
    """Mixin (before ``rclpy.node.Node`` in the bases) for a node whose batches run on a
    :class:`BatchWorker`: :meth:`start_batch_worker` starts it on the node's ``process()``, a failed
    batch adds one to ``counts[error_key]`` and logs one error line. The node's ``destroy_node`` stops
    it (``self.batch_worker.shutdown()``)."""

    counts: dict[str, int]
    batch_worker: BatchWorker
    _batch_error: tuple[str, str] = ("worker_errors", "batch")

    if TYPE_CHECKING:

        def get_logger(self) -> RcutilsLogger: ...  # Node's (type checking only: no ROS import here)
        def get_name(self) -> str: ...
        def process(self) -> None: ...

    def start_batch_worker(self, pending: Callable[[], bool], min_interval_s: float, error_key: str, what: str) -> None:
        self._batch_error = (error_key, what)
        self.batch_worker = BatchWorker(self.get_name(), self.process, pending, self._batch_failed, min_interval_s)
        self.batch_worker.start()

    def _batch_failed(self, exc: Exception) -> None:
        key, what = self._batch_error
        self.counts[key] += 1
        self.get_logger().error(f"{what} dropped: {exc!r}")


class _Subscription(Protocol):
    def get_publisher_count(self) -> int: ...


class _Publisher(Protocol):
    def get_subscription_count(self) -> int: ...


def buffer_values(buffers: Mapping[str, StampBuffer]) -> dict[str, Any]:
    """``clock_jumps_back`` (summed over the buffers), ``<name>_buffered`` for each, then
    ``<name>_stamps_repeated`` and ``<name>_stamps_late`` for each, in order."""
    values: dict[str, Any] = {"clock_jumps_back": sum(b.jumps_back for b in buffers.values())}
    values.update({f"{name}_buffered": len(b.stamps) for name, b in buffers.items()})
    for name, b in buffers.items():
        values[f"{name}_stamps_repeated"] = b.repeated
        values[f"{name}_stamps_late"] = b.late
    return values


def dds_matches(inputs: Mapping[str, _Subscription], outputs: Mapping[str, _Publisher]) -> dict[str, int]:
    """DDS matches (a message published before its reader is matched is lost): ``<name>_publishers`` of
    each input's writers, then ``<name>_subscribers`` of each output's readers."""
    values = {f"{name}_publishers": sub.get_publisher_count() for name, sub in inputs.items()}
    values.update({f"{name}_subscribers": pub.get_subscription_count() for name, pub in outputs.items()})
    return values
