"""The compiled kernels' on-disk cache (``suspension_analysis/_jit.py``): it goes to the user's cache
directory (not next to the installed sources, which may be read-only), a ``NUMBA_CACHE_DIR`` set by
the user wins, and a second process loads the kernels from it instead of compiling them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = (
    "import json, os, time, numpy as np\n"
    "t = time.perf_counter()\n"
    "from suspension_analysis.report.kernels import format_rows_compiled\n"
    "text = format_rows_compiled(np.array([[1.5, -0.25], [np.nan, 1e-7]])).tobytes()\n"
    "print(json.dumps({'dir': os.environ['NUMBA_CACHE_DIR'], 'text': text.decode(), "
    "'s': time.perf_counter() - t}))\n"
)


def run_probe(env: dict[str, str]) -> dict[str, object]:
    full = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    full.update(env)
    full["PYTHONPATH"] = os.pathsep.join([str(ROOT), full.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    out = subprocess.run([sys.executable, "-c", PROBE], env=full, cwd=ROOT, capture_output=True, text=True,
                         timeout=300, check=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def test_cache_goes_to_the_user_cache_directory_and_is_reused(tmp_path: Path) -> None:
    first = run_probe({"XDG_CACHE_HOME": str(tmp_path)})
    where = tmp_path / "suspension_analysis" / "numba"
    assert first["dir"] == str(where)
    assert first["text"] == "1.5,-0.25\nnan,1e-07\n"
    assert list(where.rglob("*.nbi")) and list(where.rglob("*.nbc"))  # index and compiled code
    stamps = {p: p.stat().st_mtime_ns for p in where.rglob("*.nbc")}
    second = run_probe({"XDG_CACHE_HOME": str(tmp_path)})
    assert second["text"] == first["text"]
    assert {p: p.stat().st_mtime_ns for p in where.rglob("*.nbc")} == stamps  # loaded, not compiled again
    assert float(second["s"]) < float(first["s"])  # type: ignore[arg-type]


def test_numba_cache_dir_of_the_user_wins(tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    got = run_probe({"NUMBA_CACHE_DIR": str(mine), "XDG_CACHE_HOME": str(tmp_path / "xdg")})
    assert got["dir"] == str(mine)
    assert list(mine.rglob("*.nbi"))
    assert not (tmp_path / "xdg").exists()
