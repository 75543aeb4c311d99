"""``bag_replay``: publish a bag's messages with their original timing (stands in for the car).

The serialised messages are published as they are (rclpy publishes raw CDR bytes), so what the
nodes receive is byte for byte what was recorded. Timing follows the bag's log times, scaled by
``rate``; ``loop`` starts again from the beginning (the stamps then jump back, as a real looped
replay does). ROS remapping (``--ros-args -r /imu/data:=/car/imu``) works as for any node, and
the ``topic_remap`` parameter does the same from a parameter file. Playback starts once every
topic has ``wait_for_subscribers`` readers, or the per-topic counts of ``topic_subscribers``
(``["/imu/data:2", ...]``; a topic it does not publish is counted in the ROS graph, and then playback
waits ``settle_s`` more for the other nodes' writers to match those readers), or after ``wait_timeout_s``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher

from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.io.reader import read_raw
from suspension_analysis.nodes.common import message_class, run_node, sensor_qos


class BagReplay(Node):
    """Publishes every message of ``bag`` at its recorded time (scaled by ``rate``)."""

    def __init__(self) -> None:
        super().__init__("bag_replay")
        self.bag = str(self.declare_parameter("bag", "").value)
        self.rate = float(self.declare_parameter("rate", 1.0).value)
        self.start_offset_s = float(self.declare_parameter("start_offset_s", 0.0).value)
        self.loop = bool(self.declare_parameter("loop", False).value)
        topics = list(self.declare_parameter("topics", [""]).value or [])
        remaps = list(self.declare_parameter("topic_remap", [""]).value or [])
        self.wait_for_subscribers = int(self.declare_parameter("wait_for_subscribers", 0).value)
        # per-topic counts ("topic:count"), for a graph where topics have different numbers of readers
        per_topic = list(self.declare_parameter("topic_subscribers", [""]).value or [])
        self.wait_timeout_s = float(self.declare_parameter("wait_timeout_s", 10.0).value)
        # Seen from here, a reader of a topic published by another node is in the graph as soon as this
        # participant has discovered it; that node's writer matches it on its own discovery, a moment
        # later on a busy machine. settle_s gives those matches time before the first message.
        self.settle_s = float(self.declare_parameter("settle_s", 0.0).value)
        depth = int(self.declare_parameter("qos_depth", 1000).value)
        if not self.bag:
            raise SuspensionAnalysisError("bag_replay: parameter 'bag' (path of the bag to replay) is required")
        if not self.rate > 0.0:
            raise SuspensionAnalysisError(f"bag_replay: rate must be > 0, got {self.rate}")
        if not 0.0 <= self.settle_s <= 60.0:
            raise SuspensionAnalysisError(f"bag_replay: settle_s must be in [0, 60] s, got {self.settle_s}")
        wanted = [t for t in topics if t] or None
        remap = {}
        for item in (r for r in remaps if r):
            source, sep, target = item.partition(":=")
            if not sep or not source or not target:
                raise SuspensionAnalysisError(f"bag_replay: topic_remap entry {item!r} is not 'from:=to'")
            remap[source] = target

        self.messages = read_raw(self.bag, wanted)
        for warning in self.messages.warnings:
            self.get_logger().warning(warning)
        self.publishers_: list[Publisher] = [
            self.create_publisher(message_class(msgtype), remap.get(topic, topic), sensor_qos(depth))
            for topic, msgtype in self.messages.topics
        ]
        self.required: list[int] = [self.wait_for_subscribers] * len(self.publishers_)
        names = [remap.get(topic, topic) for topic, _ in self.messages.topics]
        # Entries for topics this replay does not publish (e.g. the graph's outputs, read by a recorder)
        # are waited for through the ROS graph, so a recorder misses nothing of the session's start.
        self.other_required: list[tuple[str, int]] = []
        for item in (t for t in per_topic if t):
            topic, sep, count = item.rpartition(":")
            if not sep or not topic or not count.isdigit():
                raise SuspensionAnalysisError(f"bag_replay: topic_subscribers entry {item!r} is not 'topic:count'")
            if topic not in names:
                self.other_required.append((topic, int(count)))
            for k, name in enumerate(names):
                if name == topic:
                    self.required[k] = int(count)
        self.published = 0
        self.exit_code = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name="bag_replay", daemon=True)
        self._thread.start()

    def _wait_for_subscribers(self) -> bool:
        if max(self.required, default=0) <= 0 and not self.other_required:
            return True
        deadline = time.monotonic() + self.wait_timeout_s
        while time.monotonic() < deadline and not self._stop.is_set():
            own = all(p.get_subscription_count() >= n for p, n in zip(self.publishers_, self.required, strict=True))
            if own and all(self.count_subscribers(topic) >= n for topic, n in self.other_required):
                self._stop.wait(self.settle_s if self.other_required else 0.0)
                return True
            time.sleep(0.01)
        return False

    def _play(self) -> None:
        try:
            self._play_all()
        except Exception as exc:  # noqa: BLE001 - e.g. the context shut down under our feet
            if self.context.ok():
                self.get_logger().error(f"replay stopped: {exc}")
                self.exit_code = 1
        finally:
            self.context.try_shutdown()

    def _play_all(self) -> None:
        if not self._wait_for_subscribers():
            self.get_logger().error(f"not every topic has its {self.required} subscriber(s) after "
                                    f"{self.wait_timeout_s:.1f} s; replaying anyway")
        times = self.messages.log_time_ns
        first = int(times[0]) + int(self.start_offset_s * 1e9)
        start_index = int(times.searchsorted(first))
        index = self.messages.topic_index.tolist()
        offsets = ((times - first) / (1e9 * self.rate)).tolist()
        payloads = self.messages.payloads
        started = time.monotonic()
        while not self._stop.is_set():
            t0 = time.monotonic()
            for k in range(start_index, len(payloads)):
                delay = t0 + offsets[k] - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    return
                self.publishers_[index[k]].publish(payloads[k])
                self.published += 1
            if not self.loop:
                break
        for publisher in self.publishers_:
            publisher.wait_for_all_acked(Duration(seconds=2.0))
        self.get_logger().info(f"replayed {self.published} messages on {len(self.publishers_)} topics in "
                               f"{time.monotonic() - started:.2f} s")

    def destroy_node(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run suspension_analysis bag_replay --ros-args -p bag:=PATH``."""
    return run_node(BagReplay, args)


if __name__ == "__main__":
    raise SystemExit(main())
