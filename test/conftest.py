"""Shared test fixtures: loopback-only DDS, rclpy contexts, the shared reference data.

NETWORK RULE: every test keeps DDS on loopback. The environment is forced here, before rclpy
is imported anywhere, so that running ``pytest`` directly is as safe as the project scripts.
Plain helper functions live in ``test/helpers``; test modules import them from there.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from test.helpers.paths import FASTDDS_PROFILE, shared_path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MPLBACKEND", "Agg")
# One DDS domain per test session, so concurrent runs on this machine never see each other.
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


@pytest.fixture(scope="session")
def shared_data() -> Callable[..., Path]:
    """``shared_data("tyre", "x.tir")``: that path under the shared reference data folder.

    Skips the test when the path is absent, and fails it under ``CI=true`` (see ``test/helpers/paths.py``).
    """
    return shared_path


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
