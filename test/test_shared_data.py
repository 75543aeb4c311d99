"""The missing-data rule of the test suite: skip on a developer's machine, fail under CI (``CI=true``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from test.helpers.paths import missing_data, shared_data_dir, shared_path


def test_missing_path_skips_outside_ci(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SUSPENSION_SHARED_DATA", str(tmp_path / "absent"))
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="absent"):
        shared_path("tyre", "x.tir")


def test_missing_path_fails_under_ci(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SUSPENSION_SHARED_DATA", str(tmp_path / "absent"))
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        shared_path("tyre", "x.tir")
    with pytest.raises(pytest.fail.Exception, match="sample bag"):
        missing_data("sample bag not found")


def test_missing_file_in_present_folder_fails_under_ci(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The folder alone is not enough: the file the test needs is checked."""
    (tmp_path / "tyre").mkdir()
    monkeypatch.setenv("SUSPENSION_SHARED_DATA", str(tmp_path))
    monkeypatch.setenv("CI", "true")
    assert shared_path("tyre") == tmp_path / "tyre"
    with pytest.raises(pytest.fail.Exception, match="x.tir"):
        shared_path("tyre", "x.tir")


def test_present_path_is_returned(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "tyre").mkdir()
    (tmp_path / "tyre" / "x.tir").write_text("[MODEL]\n")
    monkeypatch.setenv("SUSPENSION_SHARED_DATA", str(tmp_path))
    monkeypatch.setenv("CI", "true")
    assert shared_data_dir() == tmp_path
    assert shared_path("tyre", "x.tir") == tmp_path / "tyre" / "x.tir"


def test_default_folder_is_beside_the_repository(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SUSPENSION_SHARED_DATA", raising=False)
    assert shared_data_dir() == Path(__file__).resolve().parents[2] / "shared" / "data"


def test_fixture_is_the_helper(shared_data: Callable[..., Path]) -> None:
    assert shared_data is shared_path
