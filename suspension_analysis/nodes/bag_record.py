"""``bag_record``: write chosen topics to a rosbag2 folder with mcap storage.

Messages are received serialised (``raw=True``) and written unchanged with their receive time
as log time, so recording costs no deserialisation. Topics appearing later are picked up by a
discovery timer. The bag is closed properly (metadata.yaml, MCAP summary) on Ctrl-C, on
shutdown, after ``duration_s`` or after ``max_messages``.
"""

from __future__ import annotations

import functools
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from rclpy.node import Node
from rclpy.subscription import Subscription
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.io.contract import INPUT_TYPES, OUTPUT_TYPES
from suspension_analysis.io.typestore import project_typestore
from suspension_analysis.nodes.common import mark_ready_when_matched, message_class, run_node, sensor_qos

CONTRACT_TYPES = {**INPUT_TYPES, **OUTPUT_TYPES}


class BagRecord(Node):
    """Records ``topics`` (``name`` or ``name:pkg/msg/Type``; all topics when empty) into ``output``."""

    def __init__(self) -> None:
        super().__init__("bag_record")
        output = str(self.declare_parameter("output", "").value)
        self.topics = [t for t in (self.declare_parameter("topics", [""]).value or []) if t]
        self.duration_s = float(self.declare_parameter("duration_s", 0.0).value)
        self.max_messages = int(self.declare_parameter("max_messages", 0).value)
        self.depth = int(self.declare_parameter("qos_depth", 1000).value)
        # written once every topic given with a known type has a matched publisher (see trackside)
        ready_file = str(self.declare_parameter("ready_file", "").value)
        if not output:
            raise SuspensionAnalysisError("bag_record: parameter 'output' (folder of the new bag) is required")
        self.output = Path(output)
        if self.output.exists():
            raise SuspensionAnalysisError(f"bag_record: {self.output} exists already (refusing to overwrite)")
        self.store = project_typestore()
        self.writer = Writer(self.output, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            self.writer.open()
        except (WriterError, OSError) as exc:
            raise SuspensionAnalysisError(f"bag_record: cannot create {self.output} ({exc})") from None
        self.lock = threading.Lock()
        self.connections: dict[str, object] = {}
        self.subs: list[Subscription] = []
        self.count = 0
        self.exit_code = 0
        self.closed = False
        # Topics of known type (given as name:type, or a contract topic) are subscribed at once, so
        # that nothing published after start-up is missed; others when they appear in the graph.
        wanted = []
        for item in self.topics:
            name, _, msgtype = item.partition(":")
            wanted.append(name)
            msgtype = msgtype or CONTRACT_TYPES.get(name, "")
            if msgtype:
                self._subscribe(name, msgtype)
        self.topics = wanted
        mark_ready_when_matched(self, list(self.subs), ready_file)
        self.create_timer(0.2, self._discover)
        if self.duration_s > 0:
            self.create_timer(self.duration_s, self._finish)
        self._discover()

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.connections or (self.topics and name not in self.topics):
                continue
            if name in ("/rosout", "/parameter_events") and not self.topics:
                continue
            self._subscribe(name, types[0])

    def _subscribe(self, name: str, msgtype: str) -> None:
        if msgtype not in self.store.fielddefs:
            self.get_logger().warning(f"skipping {name}: type {msgtype} unknown to the bag writer")
            self.connections[name] = None
            return
        with self.lock:
            self.connections[name] = self.writer.add_connection(name, msgtype, typestore=self.store)
        self.subs.append(self.create_subscription(
            message_class(msgtype), name, functools.partial(self._on_message, name), sensor_qos(self.depth), raw=True))
        self.get_logger().info(f"recording {name} ({msgtype})")

    def _on_message(self, topic: str, data: bytes) -> None:
        with self.lock:
            if self.closed:
                return
            self.writer.write(self.connections[topic], self.get_clock().now().nanoseconds, data)  # type: ignore[arg-type]
            self.count += 1
        if self.max_messages and self.count >= self.max_messages:
            self._finish()

    def _finish(self) -> None:
        self.close()
        self.context.try_shutdown()

    def close(self) -> None:
        """Close the bag (idempotent)."""
        with self.lock:
            if not self.closed:
                self.closed = True
                self.writer.close()
                line = f"wrote {self.count} messages to {self.output}"
                if self.context.ok():
                    self.get_logger().info(line)
                else:  # after shutdown /rosout is gone: plain stderr
                    print(f"[bag_record] {line}", file=sys.stderr)

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run suspension_analysis bag_record --ros-args -p output:=DIR``."""
    return run_node(BagRecord, args)


if __name__ == "__main__":
    raise SystemExit(main())
