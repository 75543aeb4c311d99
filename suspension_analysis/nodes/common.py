"""Small pieces every node shares: QoS, stamps, message classes, the ``main()`` wrapper.

Nodes hold no physics: they convert messages, declare parameters, call the models and publish.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from suspension_analysis.errors import SuspensionAnalysisError


def sensor_qos(depth: int = 1000, reliable: bool = True) -> QoSProfile:
    """QoS of the data topics.

    Reliable with a deep queue by default, so that a replay or a recorder loses nothing over
    loopback; a best-effort subscription (``reliable=False``) also matches drivers that publish
    with the ROS ``SensorDataQoS`` profile.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
    )


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` to integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds to ``builtin_interfaces/Time``."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name`` (imported from the ROS Python package)."""
    try:
        package, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise SuspensionAnalysisError(f"message type {msgtype!r} is not available in this ROS environment") from None


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Init rclpy, spin the node made by ``factory`` until shutdown, and return an exit code.

    Bad configuration (a :class:`SuspensionAnalysisError` while building the node) ends with one
    line on stderr and status 2, never a traceback. Ctrl-C ends cleanly with status 0.
    """
    rclpy.init(args=list(args) if args is not None else None)
    node: Node | None = None
    try:
        node = factory()
        rclpy.spin(node)
    except SuspensionAnalysisError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return getattr(node, "exit_code", 0) if node is not None else 0
