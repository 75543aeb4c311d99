"""Fast DDS's shared-memory files of participants that died without closing them, removed with Fast DDS's tool.

Every participant (rmw adds Fast DDS's shared-memory transport under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
even though this project's data locators are UDP on 127.0.0.1) creates a ~0.5 MB segment
``/dev/shm/fastrtps_<16 hex>`` with its lock file ``..._el``. A clean exit removes both; a process killed with
SIGKILL leaves them in the RAM-backed ``/dev/shm`` until the next reboot (a restart test of 50 SIGKILLs leaves
~27 MB). Fast DDS ships the cleaner itself: ``fastdds shm clean`` removes the segments and ports whose lock file
is not held, and a live participant holds its lock (``flock``) for as long as it runs, so its files are
never touched. This module only finds that tool and runs it: the wheel's ``tools/fastdds/fastdds.py``
under the interpreter's prefix (the pip-installed ROS), else ``fastdds`` on ``PATH`` (a ROS install).
No rclpy is imported here.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

_CLEANED = re.compile(r"(\d+) zombie (segments|ports) cleaned")


def fastdds_tool() -> list[str] | None:
    """The command that runs Fast DDS's ``fastdds`` tool, or None when it is not installed."""
    script = Path(sys.prefix) / "tools" / "fastdds" / "fastdds.py"
    if script.is_file():
        return [sys.executable, str(script)]
    found = shutil.which("fastdds")
    return [found] if found else None


def clean_shm_zombies(timeout_s: float = 10.0) -> dict[str, int] | None:
    """Remove the shared-memory files of dead Fast DDS participants (``fastdds shm clean``).

    Returns ``{"segments": n, "ports": m}``, the counts the tool reports as cleaned, or None when the tool
    is not installed, does not run or does not finish within ``timeout_s`` (nothing is removed by this
    function itself, so a missing tool only leaves the files where they are).
    """
    tool = fastdds_tool()
    if tool is None:
        return None
    try:
        done = subprocess.run([*tool, "shm", "clean"], capture_output=True, text=True, timeout=timeout_s, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if done.returncode != 0:
        return None
    counts = {kind: int(n) for n, kind in _CLEANED.findall(done.stdout)}
    return {"segments": counts.get("segments", 0), "ports": counts.get("ports", 0)}
