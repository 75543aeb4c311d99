"""NETWORK RULE: DDS stays on loopback. The profile, the scripts, and the traffic itself."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from test.helpers.paths import FASTDDS_PROFILE, ROOT
from test.helpers.ros import node_env, requires_ros

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_profile_whitelists_loopback_only() -> None:
    root = ET.parse(FASTDDS_PROFILE).getroot()
    transports = root.findall("f:transport_descriptors/f:transport_descriptor", NS)
    assert transports, "no transport in the profile"
    for transport in transports:
        assert transport.findtext("f:type", namespaces=NS) == "UDPv4"
        addresses = [a.text for a in transport.findall("f:interfaceWhiteList/f:address", NS)]
        assert addresses == ["127.0.0.1"]
    participant = root.find("f:participant", NS)
    assert participant is not None and participant.get("is_default_profile") == "true"
    assert participant.findtext("f:rtps/f:useBuiltinTransports", namespaces=NS) == "false"


@pytest.mark.parametrize("script", ["scripts/env.sh", ".ci/run"])
def test_scripts_set_loopback_environment(script: str) -> None:
    text = (ROOT / script).read_text()
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in text
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" in text and "fastdds_localhost.xml" in text


def test_every_script_sources_env() -> None:
    for script in (ROOT / "scripts").glob("*.sh"):
        if script.name in ("env.sh",):
            continue
        text = script.read_text()
        assert "env.sh" in text, f"{script.name} does not source scripts/env.sh"


PROBE = """
import time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("loopback_probe")
pub = node.create_publisher(String, "/probe", 10)
got = []
node.create_subscription(String, "/probe", got.append, 10)
deadline = time.monotonic() + 10
while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
pub.publish(String(data="x"))
while not got and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
rclpy.shutdown()
print("received", len(got))
"""


@requires_ros
def test_dds_sends_only_to_loopback(tmp_path: Path) -> None:
    """Trace every send of a publishing and subscribing rclpy process: all go to 127.0.0.1."""
    assert shutil.which("strace"), "strace not installed (scripts/setup.sh --with-browser installs it)"
    log = tmp_path / "trace.log"
    result = subprocess.run(
        ["strace", "-f", "-qq", "-e", "trace=sendto,sendmsg,sendmmsg,connect", "-o", str(log), sys.executable,
         "-c", PROBE], env=node_env(), capture_output=True, text=True, timeout=60)
    assert "received 1" in result.stdout, result.stderr[-2000:]
    destinations = set(re.findall(r'sin_addr=inet_addr\("([0-9.]+)"\)', log.read_text()))
    assert destinations, "no IPv4 traffic traced"
    assert destinations == {"127.0.0.1"}, destinations
    assert "sin6_addr" not in log.read_text()
