"""A dask.distributed cluster on this machine, every server bound to 127.0.0.1: a scheduler and worker
processes started as ``dask scheduler`` / ``dask worker`` subprocesses (what a team runs on its own
machines), for trying ``bag_to_report --scheduler`` here, for its test and for the batch benchmark.

:class:`LoopbackCluster` is a context manager: the scheduler, the workers, their nannies and dashboards
listen on 127.0.0.1 only (dashboards on free ports), each worker has one thread (the analysis is
numpy-bound), and leaving the ``with`` stops them all (workers first) and waits for them.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from types import TracebackType

from suspension_analysis.report.errors import ReportError

START_TIMEOUT_S = 60.0
"""Longest wait for the scheduler's address file and for the workers to register, s."""


class LoopbackCluster:
    """A scheduler and ``workers`` single-threaded worker processes on 127.0.0.1.

    Args:
        folder: working folder (scheduler file, worker space, ``cluster.log``).
        workers: worker processes. env: their environment (e.g. a test's loopback DDS environment).

    Attributes:
        address: ``tcp://127.0.0.1:PORT`` of the scheduler (set once started).
    """

    def __init__(self, folder: Path, workers: int = 2, env: dict[str, str] | None = None) -> None:
        if workers < 1:
            raise ReportError(f"a cluster needs at least one worker, got {workers}")
        self.folder, self.workers, self.env = folder, workers, env
        self.address = ""
        self.log_path = folder / "cluster.log"
        self._procs: list[subprocess.Popen[bytes]] = []

    def _spawn(self, args: list[str]) -> subprocess.Popen[bytes]:
        with self.log_path.open("ab") as log:
            proc = subprocess.Popen([sys.executable, "-m", *args], env=self.env, cwd=self.folder,
                                    stdout=log, stderr=subprocess.STDOUT)
        self._procs.append(proc)
        return proc

    def start(self) -> str:
        """Start the scheduler, then the workers, and wait until every worker has registered; returns
        the scheduler's address.

        Raises:
            ReportError: the scheduler or a worker did not come up (with the cluster log's tail).
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        scheduler_file = self.folder / "scheduler.json"
        scheduler = self._spawn(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                                 "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file)])
        deadline = time.monotonic() + START_TIMEOUT_S
        address = ""
        while not address:  # the scheduler writes its address file once it listens
            if scheduler.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise ReportError(f"the local dask scheduler did not start: {self._log_tail()}")
            try:
                address = str(json.loads(scheduler_file.read_text())["address"])
            except (OSError, ValueError, KeyError):  # not written yet, or written half
                time.sleep(0.1)
        self.address = address
        self._spawn(["distributed.cli.dask_worker", address, "--host", "127.0.0.1",
                     "--nworkers", str(self.workers), "--nthreads", "1", "--dashboard-address", "127.0.0.1:0",
                     "--memory-limit", "0", "--local-directory", str(self.folder / "workers")])
        from distributed import Client  # noqa: PLC0415 - dask.distributed only where a cluster is wanted

        try:
            with Client(address, timeout=30, set_as_default=False) as client:
                client.wait_for_workers(self.workers, timeout=START_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            self.stop()
            raise ReportError(f"the local dask workers did not register ({exc}): {self._log_tail()}") from exc
        return address

    def worker_addresses(self) -> list[str]:
        """The registered workers' addresses (each ``tcp://127.0.0.1:PORT``)."""
        from distributed import Client  # noqa: PLC0415

        with Client(self.address, timeout=30, set_as_default=False) as client:
            return sorted(client.scheduler_info()["workers"])

    def stop(self) -> None:
        """Stop the workers, then the scheduler (SIGTERM, SIGKILL after 20 s), and wait for them."""
        for p in reversed(self._procs):
            if p.poll() is None:
                p.terminate()
        for p in reversed(self._procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        self._procs.clear()

    def _log_tail(self, chars: int = 400) -> str:
        try:
            return " ".join(self.log_path.read_text(errors="replace")[-chars:].split())
        except OSError:
            return "(no log)"

    def __enter__(self) -> LoopbackCluster:
        self.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.stop()
