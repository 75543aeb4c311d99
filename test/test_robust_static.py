"""No unsafe YAML loading and no shell between a user's path and a process, anywhere in the project.

The source is read as syntax trees (not grepped), so a call is found however it is spelt on the line.
A user path full of shell syntax given to the command-line tools must reach no shell either.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from test.helpers.paths import ROOT
from test.helpers.ros import node_env

SOURCES = sorted(
    p for folder in ("suspension_analysis", "scripts", "bench", "test") for p in (ROOT / folder).rglob("*.py")
)
SAFE_LOADERS = {"SafeLoader", "CSafeLoader", "BaseLoader"}


def _name(node: ast.AST) -> str:
    """Dotted name of a call target (``yaml.load``, ``subprocess.run``, ``os.system``), or ''."""
    if isinstance(node, ast.Attribute):
        base = _name(node.value)
        return f"{base}.{node.attr}" if base else node.attr
    if isinstance(node, ast.Name):
        return node.id
    return ""


def _calls(path: Path) -> list[tuple[str, ast.Call]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    return [(_name(n.func), n) for n in ast.walk(tree) if isinstance(n, ast.Call)]


def test_sources_found() -> None:
    assert len(SOURCES) > 20 and any(p.name == "vehicle.py" for p in SOURCES)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_yaml_is_loaded_safely(path: Path) -> None:
    for name, call in _calls(path):
        where = f"{path.relative_to(ROOT)}:{call.lineno}"
        assert name not in (
            "yaml.unsafe_load",
            "yaml.full_load",
            "yaml.unsafe_load_all",
            "yaml.full_load_all",
        ), where
        if name in ("yaml.load", "yaml.load_all"):
            loader = [k.value for k in call.keywords if k.arg == "Loader"] or call.args[1:2]
            assert loader and _name(loader[0]).split(".")[-1] in SAFE_LOADERS, (
                f"{where}: yaml.load without SafeLoader"
            )


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_shell(path: Path) -> None:
    for name, call in _calls(path):
        where = f"{path.relative_to(ROOT)}:{call.lineno}"
        assert name not in ("os.system", "os.popen", "subprocess.getoutput", "subprocess.getstatusoutput"), (
            where
        )
        if name.startswith("subprocess.") or name in ("Popen", "run", "check_output", "check_call", "call"):
            for k in call.keywords:
                if k.arg == "shell":
                    assert isinstance(k.value, ast.Constant) and k.value.value is False, (
                        f"{where}: shell=True"
                    )
            if call.args:  # the command is a list, never one string for a shell to split
                assert not isinstance(call.args[0], (ast.JoinedStr, ast.BinOp)), (
                    f"{where}: command built as a string"
                )


@pytest.mark.parametrize("module", ["suspension_analysis.report.cli", "suspension_analysis.io.cli"])
def test_hostile_path_reaches_no_shell(tmp_path: Path, module: str) -> None:
    marker = tmp_path / "pwned"
    hostile = f"{tmp_path}/bag; touch {marker} $(touch {marker}) `touch {marker}`"
    args = [hostile, "--out", str(tmp_path / "out")] if module.endswith("report.cli") else [hostile]
    proc = subprocess.run(
        [sys.executable, "-m", module, *args],
        capture_output=True,
        text=True,
        timeout=60,
        env=node_env(),
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert not marker.exists()
