"""Where the tests find the repository and the shared reference data, and what happens when data is missing.

The reference data (MFeval tables, ``.tir`` files, recorded drives) lives in ``../shared/data`` beside the
repository, or in ``$SUSPENSION_SHARED_DATA``. A developer without it gets skips; CI (``CI=true``) fails
instead, so that a run without the folder cannot go green by skipping every test that reads it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NoReturn

import pytest

ROOT = Path(__file__).resolve().parents[2]
FASTDDS_PROFILE = ROOT / "config" / "fastdds_localhost.xml"


def shared_data_dir() -> Path:
    """``$SUSPENSION_SHARED_DATA`` when set, else ``../shared/data`` beside the repository (not checked)."""
    env = os.environ.get("SUSPENSION_SHARED_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


def missing_data(message: str) -> NoReturn:
    """Skip the calling test (or, at import, its whole module) for absent data; under ``CI=true`` fail."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{message} (CI=true: missing reference data is an error, not a skip)", pytrace=False)
    pytest.skip(message, allow_module_level=True)


def shared_path(*parts: str) -> Path:
    """The file or folder ``parts`` under the shared data folder; :func:`missing_data` when it is absent.

    Fixtures reach it through the ``shared_data`` fixture; module-level code (parametrisation lists,
    constants) calls it directly.
    """
    path = shared_data_dir().joinpath(*parts)
    if not path.exists():
        missing_data(f"shared reference data not found at {path} (set SUSPENSION_SHARED_DATA)")
    return path
