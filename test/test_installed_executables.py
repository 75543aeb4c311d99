"""The installed package's executables: on the venv's PATH (``bin/``) and where ``ros2 run`` looks
(``<prefix>/lib/suspension_analysis``, the colcon layout), each a runnable file."""

from __future__ import annotations

import importlib.metadata as md
import os
import subprocess
import sys
from pathlib import Path


def _scripts() -> list[str]:
    dist = md.distribution("suspension_analysis")
    return sorted(ep.name for ep in dist.entry_points if ep.group == "console_scripts")


def test_every_console_script_is_on_path_and_where_ros2_run_looks() -> None:
    names = _scripts()
    assert {"bag_to_report", "bag_info", "trackside", "imu_gps_fusion", "load_estimator",
            "slip_inversion"} <= set(names)
    prefix = Path(sys.prefix)
    for name in names:
        exe = prefix / "bin" / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
        ros = prefix / "lib" / "suspension_analysis" / name
        assert ros.exists() and os.access(ros, os.X_OK), f"{ros} missing, dangling or not executable"
        assert ros.resolve() == exe.resolve()


def test_installed_bag_info_runs(tmp_path: Path) -> None:
    # From another folder, so that the installed package answers, not this checkout.
    exe = Path(sys.prefix) / "lib" / "suspension_analysis" / "bag_info"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    result = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                            env=env, check=False)
    assert result.returncode == 0, result.stderr
    assert "usage" in result.stdout.lower()
