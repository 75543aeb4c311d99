#!/usr/bin/env python3
"""``bag_to_report`` as the engineer runs it: whole processes, start to exit, report included.

On the simulator's two-lap bag (IMU and potentiometers 200 Hz, GPS 10 Hz; or ``--bag``), side by side
in one run (the machine's speed drifts by up to 2x between runs, so only ratios within a run count):
  * plain rosbags: ``Reader.messages()`` + ``deserialize_cdr`` of every message (in this process,
    best of ``--repeats``, interleaved with the runs below);
  * ``bag_to_report BAG --out DIR`` in a fresh process (``python -m suspension_analysis.report.cli``,
    best and median of ``--repeats``); target: at most 0.5 x plain + 3 s;
  * the first run after install: the package copied without its ``__pycache__`` (every module of the
    project compiled on import, as on a fresh checkout), one run;
  * a folder of ``--bags`` copies of the bag (default 8) in one ``bag_to_report``: target at most
    1.3 x (bags x one bag / cores), one bag being the best single run above;
  * with ``--cluster``: the same folder through ``--scheduler`` on a ``dask.distributed`` cluster
    started here (a scheduler and one single-threaded worker per core, all on 127.0.0.1), its
    results.csv compared byte for byte with the local run's.
Prints the machine and the load average at the start and at the end.
Usage: bench/bench_bag_to_report.py [--repeats 3] [--bags 8] [--cluster] [--bag PATH]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_offline import DEFAULT_CACHE, machine, plain_rosbags, simulated_bag  # noqa: E402

from suspension_analysis.report.loopback_cluster import LoopbackCluster  # noqa: E402


def _env(pythonpath: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


CPU_S: list[float] = []
"""CPU seconds (user + system) of each :func:`bag_to_report` process and the processes it waited for."""


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def bag_to_report(args: list[str | Path], root: Path = ROOT) -> float:
    """Wall time of one ``bag_to_report`` process (start to exit), s; raises if it fails. Its CPU time
    (less sensitive to other jobs on the cores than the wall time) is appended to :data:`CPU_S`."""
    cpu = _children_cpu_s()
    tick = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "suspension_analysis.report.cli", *map(str, args), "--no-progress"],
                          env=_env(root), cwd=root, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - tick
    CPU_S.append(_children_cpu_s() - cpu)
    if proc.returncode != 0:
        raise RuntimeError(f"bag_to_report failed ({proc.returncode}): {proc.stderr.strip()}")
    return wall


def cold_tree(dest: Path) -> Path:
    """The package, its config and message definitions copied without any ``__pycache__``."""
    for name in ("suspension_analysis", "config", "msg_defs"):
        shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bag", type=Path, default=None, help="two-lap bag to use instead of simulating one")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--bags", type=int, default=8, help="copies of the bag in the folder (0: no batch)")
    parser.add_argument("--cluster", action="store_true", help="also run the folder through --scheduler")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    print(f"machine: {machine()}")
    args.cache.mkdir(parents=True, exist_ok=True)
    bag = args.bag or simulated_bag(args.cache, "laps2", 2, None, 1000.0)
    size_mb = sum(f.stat().st_size for f in bag.iterdir()) / 1e6 if bag.is_dir() else bag.stat().st_size / 1e6

    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        plain, e2e, e2e_cpu = [], [], []
        n_msgs = 0
        bag_to_report([bag, "--out", tmp / "warm"])  # page cache and __pycache__ warm, as after any run
        for i in range(args.repeats):
            tick = time.perf_counter()
            n_msgs = plain_rosbags(bag)
            plain.append(time.perf_counter() - tick)
            e2e.append(bag_to_report([bag, "--out", tmp / f"one{i}"]))
            e2e_cpu.append(CPU_S[-1])
        cold = bag_to_report([bag, "--out", tmp / "cold"], root=cold_tree(tmp / "fresh"))
        cold_cpu = CPU_S[-1]
        t_plain, t_one = min(plain), min(e2e)
        limit = 0.5 * t_plain + 3.0
        print(f"\n## bag_to_report end to end on {bag}\n   {n_msgs:,} messages, {size_mb:.1f} MB; "
              f"{args.repeats} interleaved repeats")
        print(f"{'plain rosbags deserialisation (best)':<46}{t_plain:>8.3f} s  (all: "
              + ", ".join(f"{t:.3f}" for t in plain) + ")")
        print(f"{'bag_to_report process, start to exit (best)':<46}{t_one:>8.3f} s  (median "
              f"{statistics.median(e2e):.3f}; target <= 0.5 x plain + 3 s = {limit:.3f} s: "
              f"{'PASS' if t_one <= limit else 'MISS'}, ratio to the target {t_one / limit:.2f}; CPU "
              f"{min(e2e_cpu):.3f} s)")
        print(f"{'first run after install (no __pycache__)':<46}{cold:>8.3f} s  (ratio to the target "
              f"{cold / limit:.2f}: {'PASS' if cold <= limit else 'MISS'}; CPU {cold_cpu:.3f} s)")

        if args.bags:
            folder = tmp / "season"
            for i in range(args.bags):
                dest = folder / f"session{i + 1}"
                if bag.is_dir():
                    shutil.copytree(bag, dest)
                else:
                    dest.mkdir(parents=True)
                    shutil.copy(bag, dest / bag.name)
            t_batch = bag_to_report([folder, "--out", tmp / "batch"])
            ideal = args.bags * t_one / cores
            print(f"{f'folder of {args.bags} bags, local processes':<46}{t_batch:>8.3f} s  ({args.bags} x one bag / "
                  f"{cores} cores = {ideal:.3f} s; ratio {t_batch / ideal:.2f}, target <= 1.3: "
                  f"{'PASS' if t_batch <= 1.3 * ideal else 'MISS'}; CPU {CPU_S[-1]:.3f} s = "
                  f"{CPU_S[-1] / (args.bags * min(e2e_cpu)):.2f} x {args.bags} x one bag's)")
            if args.cluster:
                with LoopbackCluster(tmp / "dask", workers=cores, env=_env(ROOT)) as cluster:
                    t_cluster = bag_to_report([folder, "--out", tmp / "cluster", "--scheduler", cluster.address])
                    t_again = bag_to_report([folder, "--out", tmp / "cluster2", "--scheduler", cluster.address])
                same = all((tmp / "cluster" / f"session{i + 1}" / "results.csv").read_bytes()
                           == (tmp / "batch" / f"session{i + 1}" / "results.csv").read_bytes()
                           for i in range(args.bags))
                print(f"{f'same folder, --scheduler ({cores} workers)':<46}{t_cluster:>8.3f} s  (again, workers "
                      f"warm: {t_again:.3f} s; ratio {t_cluster / ideal:.2f} / {t_again / ideal:.2f}); results.csv "
                      f"{'byte-identical to the local run' if same else 'DIFFERS from the local run'}")
    load = os.getloadavg()
    print(f"load average at the end: {load[0]:.1f} (5 min {load[1]:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
