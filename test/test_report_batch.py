"""``bag_to_report`` on a folder of bags (Dask, local processes): one report per bag with the files the
comparison reads, an index page comparing the sessions, and a truncated bag reported with what was
readable and a visible warning."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from suspension_analysis.io import read_session
from suspension_analysis.report.demo import write_demo_bag
from test.helpers.paths import ROOT
from test.helpers.ros import node_env


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "suspension_analysis.report.cli", *map(str, args)],
        cwd=ROOT,
        env=node_env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module")
def season(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("season") / "bags"
    root.mkdir()
    write_demo_bag(root / "fp1", 66.0, seed=1)  # two laps of the demo track
    cut = write_demo_bag(root / "fp2", 20.0, seed=2)
    mcap = next(cut.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])  # cut mid-file: the summary and the later chunks are lost
    return root


def test_folder_of_bags_gives_one_report_each_and_an_index(season: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = run_cli(season, "--out", out, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    # The truncated bag: one warning line naming it, no error.
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bag_to_report: warning:") and "fp2" in lines[0]
    done = proc.stdout.strip().splitlines()  # one line per report written, naming where it is
    assert len(done) == 2 and all(d.endswith(f"{n}/report.html") for d, n in zip(done, ("fp1", "fp2"), strict=True))
    again = run_cli(season, "--out", out, "--workers", "2")
    assert again.returncode == 1 and "--force" in again.stderr and again.stdout == ""
    for name in ("fp1", "fp2"):
        for f in ("report.html", "results.csv", "summary.json", "results_bag/metadata.yaml"):
            assert (out / name / f).is_file(), f"{name}/{f}"
    index = (out / "index.html").read_text()
    assert 'href="fp1/report.html"' in index and 'href="fp2/report.html"' in index
    assert "truncated" in index
    # The comparison's files: fp1 has laps (its best lap by distance), the cut fp2 has none.
    header = (out / "fp1" / "best_lap.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["lap_distance_m", "time_s", "speed_mps"] and "ride_height_abs_fl_m" in header
    assert not (out / "fp2" / "best_lap.csv").exists()
    assert (out / "fp1" / "transmissibility.csv").read_text().startswith("frequency_hz,magnitude_fl")
    # The index is interactive (plotly.js embedded, figures as data, no PNG) and overlays fp1's best lap.
    assert "<img" not in index and 'class="plot"' in index and 'id="best-laps"' in index
    assert "no complete lap" in index  # fp2's row

    full = json.loads((out / "fp1" / "summary.json").read_text())
    cut = json.loads((out / "fp2" / "summary.json").read_text())
    # reading problems (truncation) apart from the analysis' warnings (bottoming), which both lists hold
    assert full["read_warnings"] == [] and full["duration_s"] == pytest.approx(65.99, abs=0.02)
    assert len(cut["read_warnings"]) == 1 and "fp2" in cut["read_warnings"][0]
    assert cut["read_warnings"][0] in cut["warnings"]
    # What was readable: fewer seconds than recorded, as many as the reader recovered.
    readable = read_session(season / "fp2").imu
    assert cut["duration_s"] == pytest.approx((readable.stamp_ns[-1] - readable.stamp_ns[0]) * 1e-9, abs=1e-6)
    assert 3.0 < cut["duration_s"] < 18.0
    page = (out / "fp2" / "report.html").read_text()
    assert 'class="banner warning"' in page and "only what was readable" in page
    assert 'id="warning"' not in (out / "fp1" / "report.html").read_text()  # no truncation banner


def test_scheduler_without_dask_distributed_says_so(season: Path, tmp_path: Path) -> None:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("dask.distributed is installed: the missing-package message cannot be shown")
    proc = run_cli(season, "--out", tmp_path / "out", "--scheduler", "tcp://127.0.0.1:1")
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "dask.distributed is not installed" in lines[0]
