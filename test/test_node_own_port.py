"""nodes.common.own_data_port: the copy of the Fast DDS profile a node loads, with a user-data port of its
own on 127.0.0.1 (no rclpy started here: the function only writes the copy and points the environment at it)."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from suspension_analysis.nodes import common
from test.helpers.paths import ROOT

PROFILE = ROOT / "config" / "fastdds_localhost.xml"


@pytest.fixture()
def fresh(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(common, "_profile_copy", None)
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(PROFILE))
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(PROFILE))
    monkeypatch.delenv(common.OWN_PORT_ENV, raising=False)


def test_copy_adds_a_loopback_data_locator_and_is_removed(fresh: None) -> None:
    import os

    port = common.own_data_port()
    assert port is not None and 1024 <= port <= 65535
    copy = Path(os.environ["FASTDDS_DEFAULT_PROFILES_FILE"])
    assert copy != PROFILE and os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(copy)
    text = copy.read_text(encoding="utf-8")
    locator = f"<udpv4><address>127.0.0.1</address><port>{port}</port></udpv4>"
    assert text.count(locator) == 1
    # the rest of the profile is the project's, unchanged (the loopback whitelist included)
    original = PROFILE.read_text(encoding="utf-8")
    assert "<interfaceWhiteList>" in text and text.count("<address>") == original.count("<address>") + 1
    assert text.index("<defaultUnicastLocatorList>") > text.index("<rtps>")
    # the port is one the kernel handed out as free on 127.0.0.1
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
    assert common.own_data_port() is None  # once per process
    common._forget_profile_copy()
    assert not copy.exists()


def test_nothing_when_turned_off_or_without_rtps_section(fresh: None, monkeypatch: pytest.MonkeyPatch,
                                                          tmp_path: Path) -> None:
    import os

    monkeypatch.setenv(common.OWN_PORT_ENV, "0")
    assert common.own_data_port() is None
    assert os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] == str(PROFILE)
    monkeypatch.delenv(common.OWN_PORT_ENV)
    other = tmp_path / "other.xml"
    other.write_text("<profiles><participant profile_name='p'/></profiles>", encoding="utf-8")
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(other))
    assert common.own_data_port() is None
    assert os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] == str(other)
