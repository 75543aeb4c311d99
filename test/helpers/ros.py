"""rclpy helpers for the node tests: availability marker, node subprocesses, spinning a test node.

The loopback-only DDS environment is set in ``test/conftest.py`` before any test module (and so rclpy)
is imported; the node subprocesses inherit it through :func:`node_env`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from test.helpers.paths import ROOT


def ros_available() -> bool:
    """True when rclpy and the project's built message package import."""
    try:
        import rclpy  # noqa: F401
        import suspension_analysis_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


requires_ros = pytest.mark.skipif(not ros_available(), reason="rclpy / suspension_analysis_msgs not installed "
                                                               "(run scripts/setup.sh)")


def spin_until(node: Any, predicate: Callable[[], bool], timeout_s: float = 20.0) -> bool:
    """Spin ``node`` until ``predicate()`` holds or ``timeout_s`` passes; returns the predicate."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    try:
        while not predicate():
            if time.monotonic() > deadline:
                return False
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(node)
    return True


def node_env() -> dict[str, str]:
    """Environment for node subprocesses: this source tree first on the path, loopback DDS."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def start_node(module: str, *ros_args: str, params: dict[str, Any] | None = None) -> subprocess.Popen[str]:
    """Start ``python -m module --ros-args -p k:=v ...`` as a separate process."""
    cmd = [sys.executable, "-m", module, "--ros-args"]
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        elif isinstance(value, (list, tuple)):
            value = "[" + ",".join(f"'{v}'" if isinstance(v, str) else str(v) for v in value) + "]"
        cmd += ["-p", f"{key}:={value}"]
    cmd += list(ros_args)
    return subprocess.Popen(cmd, env=node_env(), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def stop_node(proc: subprocess.Popen[str], timeout_s: float = 10.0) -> tuple[int, str, str]:
    """Ask the process to stop (SIGINT, as Ctrl-C), wait, and return (code, stdout, stderr)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err


def node_in_process(factory: Callable[[], Any]) -> Iterator[Any]:
    """A node built in this process (rclpy initialised for it if no one else has), destroyed afterwards:
    the body of a fixture, ``yield from node_in_process(LoadEstimator)``."""
    import rclpy

    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    node = factory()
    try:
        yield node
    finally:
        node.destroy_node()
        if owner:
            rclpy.try_shutdown()
