#!/usr/bin/env python3
"""Bag decoding speed: this project's vectorised reader against the plain rosbags loop.

Writes one bag of N ``sensor_msgs/Imu`` messages (default 500,000 at 200 Hz, mcap storage), then
times, on the same file:
  * ``read_bag`` (suspension_analysis.io): every Imu field into numpy arrays;
  * rosbags ``Reader.messages()`` + ``Typestore.deserialize_cdr`` per message (what a plain
    rosbags script does), stopping there (no copy into arrays, which would cost more).
Prints messages per second for both. Usage: bench/bench_bag_read.py [N] [--storage sqlite3] [--uncompressed]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rosbags.rosbag2 import Reader  # noqa: E402

from suspension_analysis.io import ImuArrays, read_bag, write_bag  # noqa: E402
from suspension_analysis.io.contract import imu_stream  # noqa: E402
from suspension_analysis.io.typestore import project_typestore  # noqa: E402


def best_of(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("n", nargs="?", type=int, default=500_000, help="number of Imu messages")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--uncompressed", action="store_true", help="mcap chunks without zstd")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    n = args.n
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 5_000_000
    imu = ImuArrays(stamps, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) + [0.0, 0.0, 9.81])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "imu_bag"
        t0 = time.perf_counter()
        write_bag(path, [imu_stream(imu)], storage=args.storage, compress=not args.uncompressed)
        t_write = time.perf_counter() - t0
        size_mb = sum(f.stat().st_size for f in path.iterdir()) / 1e6

        def fast() -> None:
            bag = read_bag(path)
            assert len(bag["/imu/data"]) == n

        store = project_typestore()

        def plain() -> None:
            count = 0
            with Reader(path) as reader:
                for conn, _, raw in reader.messages():
                    store.deserialize_cdr(raw, conn.msgtype)
                    count += 1
            assert count == n

        t_fast = best_of(fast, args.repeats)
        t_plain = best_of(plain, 1)
        bag = read_bag(path)
        assert np.array_equal(bag["/imu/data"].vector("angular_velocity"), imu.angular_velocity)

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}")
    kind = "uncompressed" if args.uncompressed or args.storage != "mcap" else "zstd chunks"
    print(f"bag: {n:,} sensor_msgs/Imu messages, {args.storage} storage ({kind}), {size_mb:.1f} MB "
          f"(written in {t_write:.2f} s)")
    print(f"{'reader':<44}{'time [s]':>10}{'messages/s':>14}")
    print(f"{'suspension_analysis.io.read_bag (vectorised)':<44}{t_fast:>10.3f}{n / t_fast:>14,.0f}")
    print(f"{'rosbags Reader + deserialize_cdr loop':<44}{t_plain:>10.3f}{n / t_plain:>14,.0f}")
    print(f"speed-up: {t_plain / t_fast:.1f}x  (target: at least 1,000,000 messages/s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
