"""Fast DDS's shared-memory files: a SIGKILLed participant's are removed by ``clean_shm_zombies``, a live one's kept."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from suspension_analysis.nodes.shm_files import clean_shm_zombies, fastdds_tool

SHM = Path("/dev/shm")
SEGMENT = re.compile(r"^fastrtps_[0-9a-z]{16}$")
PARTICIPANT = (
    "import sys, time, rclpy\n"
    "rclpy.init()\n"
    "node = rclpy.create_node(sys.argv[1], start_parameter_services=False, enable_rosout=False)\n"
    "print('up', flush=True)\n"
    "deadline = time.monotonic() + 120\n"
    "while rclpy.ok() and time.monotonic() < deadline:\n"  # SIGTERM: rclpy shuts the context down
    "    time.sleep(0.05)\n"
    "node.destroy_node()\n"
    "rclpy.try_shutdown()\n"
)


def segments() -> set[str]:
    return {p.name for p in SHM.iterdir() if SEGMENT.match(p.name)}


def start_participant(name: str) -> tuple[subprocess.Popen[str], set[str]]:
    """A process with one DDS participant (the loopback environment of the tests); returns it and the
    segment files it created."""
    before = segments()
    proc = subprocess.Popen([sys.executable, "-c", PARTICIPANT, name], stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ))
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "up", "the participant process did not start"
    deadline = time.monotonic() + 10.0
    while not (segments() - before) and time.monotonic() < deadline:
        time.sleep(0.05)
    return proc, segments() - before


def test_the_tool_is_installed() -> None:
    assert fastdds_tool() is not None, "Fast DDS's fastdds tool is part of the pinned ros-fastrtps wheel"


def test_killed_participant_files_are_removed_and_live_ones_kept() -> None:
    dead, dead_files = start_participant("shm_dead")
    live, live_files = start_participant("shm_live")
    try:
        assert dead_files and live_files, "a participant created no Fast DDS segment in /dev/shm"
        os.kill(dead.pid, signal.SIGKILL)
        dead.wait(5.0)
        assert all((SHM / f).exists() and (SHM / f"{f}_el").exists() for f in dead_files), "left by SIGKILL"
        cleaned = clean_shm_zombies()
        assert cleaned is not None
        assert cleaned["segments"] >= len(dead_files)
        assert not any((SHM / f).exists() or (SHM / f"{f}_el").exists() for f in dead_files)
        assert all((SHM / f).exists() and (SHM / f"{f}_el").exists() for f in live_files), "a live one removed"
    finally:
        for proc in (dead, live):
            if proc.poll() is None:
                proc.terminate()  # a clean exit: the participant removes its own files
                try:
                    proc.wait(10.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(5.0)
