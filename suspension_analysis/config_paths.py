"""Where the bundled configuration files (vehicle YAML, ``.tir``) live.

One lookup shared by every module so that the source tree, a ``pip install .`` and a colcon/ament
install all find the same files.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

CONFIG_ENV_VAR = "SUSPENSION_ANALYSIS_CONFIG"
"""Environment variable naming a config folder; it wins over every other location."""

PACKAGE_NAME = "suspension_analysis"


def _candidates() -> list[Path]:
    """Config folders in the order they are tried (existence not checked)."""
    out: list[Path] = []
    env = os.environ.get(CONFIG_ENV_VAR)
    if env:
        out.append(Path(env).expanduser())
    # Source tree / editable install: <repo>/suspension_analysis/config_paths.py -> <repo>/config.
    out.append(Path(__file__).resolve().parents[1] / "config")
    try:  # ROS 2 (colcon) install: share/<package>/config.
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            out.append(Path(get_package_share_directory(PACKAGE_NAME)) / "config")
        except (PackageNotFoundError, LookupError, OSError, ValueError):
            # OSError: AMENT_PREFIX_PATH unset (plain pip install); not an ament install then.
            pass
    except ImportError:
        pass
    # pip install . puts data_files under <prefix>/share/<package>/config.
    out.append(Path(sys.prefix) / "share" / PACKAGE_NAME / "config")
    return out


def config_dir() -> Path:
    """The folder holding the bundled config files.

    Order: ``$SUSPENSION_ANALYSIS_CONFIG`` (used as given, even if it does not exist, so that a
    wrong setting fails loudly instead of silently falling back), the source tree's ``config/``,
    the ament share directory, then ``sys.prefix/share/suspension_analysis/config``. When none
    exists the source-tree path is returned so the caller's error names a sensible place.
    """
    cands = _candidates()
    if os.environ.get(CONFIG_ENV_VAR):
        return cands[0]
    for c in cands:
        if c.is_dir():
            return c
    return Path(__file__).resolve().parents[1] / "config"
