"""Shared test fixtures: loopback-only DDS, rclpy contexts, node subprocesses, data paths.

NETWORK RULE: every test keeps DDS on loopback. The environment is forced here, before rclpy
is imported anywhere, so that running ``pytest`` directly is as safe as the project scripts.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
FASTDDS_PROFILE = ROOT / "config" / "fastdds_localhost.xml"

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MPLBACKEND", "Agg")
# One DDS domain per test session, so concurrent runs on this machine never see each other.
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


def shared_data_dir() -> Path:
    """``../shared/data`` beside the repository (or ``$SUSPENSION_SHARED_DATA``)."""
    return Path(os.environ.get("SUSPENSION_SHARED_DATA", ROOT.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    path = shared_data_dir()
    if not path.is_dir():
        pytest.skip(f"shared reference data not found at {path}")
    return path


def ros_available() -> bool:
    try:
        import rclpy  # noqa: F401
        import suspension_analysis_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


requires_ros = pytest.mark.skipif(not ros_available(), reason="rclpy / suspension_analysis_msgs not installed "
                                                               "(run scripts/setup.sh)")


@pytest.fixture
def ros_node() -> Iterator[Any]:
    """An initialised rclpy context and a node in it, torn down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f"test_node_{os.getpid()}", context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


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
    import signal

    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err
