"""``bag_to_report --scheduler`` on a real ``dask.distributed`` cluster (a scheduler and two worker
processes started here, listening on 127.0.0.1 only): the same results.csv bytes as the bags analysed
one by one without a cluster, and one-line errors when the scheduler cannot be used."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from suspension_analysis.report.demo import write_demo_bag
from suspension_analysis.report.loopback_cluster import LoopbackCluster
from test.helpers.paths import ROOT
from test.helpers.ros import node_env


def run_cli(*args: str | Path, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "suspension_analysis.report.cli", *map(str, args)],
        cwd=cwd,
        env=node_env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """``tcp://127.0.0.1:PORT`` of a scheduler with two single-threaded worker processes, every server
    (scheduler, workers, nannies, dashboards) bound to 127.0.0.1; torn down after the module."""
    with LoopbackCluster(tmp_path_factory.mktemp("cluster"), workers=2, env=node_env()) as c:
        assert c.address.startswith("tcp://127.0.0.1:")
        workers = c.worker_addresses()
        assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers), workers
        yield c.address


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("bags") / "season"
    root.mkdir()
    write_demo_bag(root / "fp1", 12.0, seed=1)
    write_demo_bag(root / "fp2", 8.0, seed=2)
    return root


def test_cluster_gives_the_bytes_of_the_bags_run_one_by_one(cluster: str, bags: Path, tmp_path: Path) -> None:
    # Paths relative to the CLI's working folder, which the workers do not share: made absolute.
    out = bags.parent / "out_cluster"
    proc = run_cli(bags.name, "--out", out.name, "--scheduler", cluster, "--no-progress", cwd=bags.parent)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    done = proc.stdout.strip().splitlines()
    assert len(done) == 2 and all(f"{n}/report.html" in d for d, n in zip(done, ("fp1", "fp2"), strict=True))
    assert (out / "index.html").is_file() and not (out / ".bag_to_report_probe").exists()
    for name in ("fp1", "fp2"):
        serial = tmp_path / f"serial_{name}"
        one = run_cli(bags / name, "--out", serial, "--no-progress")
        assert one.returncode == 0, one.stderr
        assert (out / name / "results.csv").read_bytes() == (serial / "results.csv").read_bytes(), name
        for f in ("report.html", "summary.json", "results_bag/metadata.yaml"):
            assert (out / name / f).is_file(), f"{name}/{f}"


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(
    ("address", "says"),
    [
        (f"tcp://127.0.0.1:{_closed_port()}", "cannot connect"),
        ("tcp://127.0.0.1:notaport", "not a scheduler address"),
    ],
)
def test_unusable_scheduler_is_one_line(bags: Path, tmp_path: Path, address: str, says: str) -> None:
    tick = time.monotonic()
    proc = run_cli(bags, "--out", tmp_path / "out", "--scheduler", address)
    assert proc.returncode == 1 and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"bag_to_report: error: --scheduler {address}: {says}"), lines[0]
    assert time.monotonic() - tick < 30  # a refused port answers at once: no connect timeout waited out


def test_a_bag_that_fails_on_the_cluster_is_its_own_error(cluster: str, bags: Path, tmp_path: Path) -> None:
    missing = tmp_path / "gone"
    proc = run_cli(bags / "fp2", missing, "--out", tmp_path / "out", "--scheduler", cluster, "--no-progress")
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bag_to_report: error:") and "gone" in lines[0], proc.stderr
    assert proc.stdout.strip().endswith("fp2/report.html")
    assert (tmp_path / "out" / "fp2" / "results.csv").is_file()
