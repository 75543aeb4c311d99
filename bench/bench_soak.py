#!/usr/bin/env python3
"""Soak: the live graph of ``bench_live.py`` for 10 minutes at 1 kHz IMU + 1 kHz
potentiometers + 20 Hz GPS: RSS of each node sampled every 10 s (``/proc/<pid>/status``), latency
(/imu/data -> /tyres/slip, as in bench_live) per minute of the session, messages lost, CPU.

Memory is "flat" when the RSS growth after start-up (first minute) is below 5 % of it; latency has
"no drift" when the per-minute medians stay within 20 ms of the first full minute's.
Usage: bench/bench_soak.py [--duration 600] [--sample 10]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from bench_live import DEFAULT_CACHE, NODES, live_bag, report, run_graph  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=600.0, help="seconds of driving replayed at 1x")
    parser.add_argument("--sample", type=float, default=10.0, help="RSS sampling period, s")
    parser.add_argument("--period", type=float, default=None, help="min_batch_interval_s of the two batch nodes")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f} at start")
    params: dict[str, dict[str, object]] = {"load_estimator": {"imu_rate_hz": 1000.0, "buffer_length": 5000},
                                            "slip_inversion": {"buffer_length": 5000}}
    if args.period is not None:
        params["load_estimator"]["min_batch_interval_s"] = args.period
        params["slip_inversion"]["min_batch_interval_s"] = args.period
    bag = live_bag(args.cache, 5.0 + args.duration)
    r = run_graph(bag, 1.0, params, sample_every_s=args.sample, label="soak")
    report(r, f"soak: {args.duration:.0f} s at 1 kHz IMU + 1 kHz potentiometers + 20 Hz GPS")
    k0 = max(1, int(round(60.0 / args.sample)))  # samples in the first minute: start-up
    print(f"\n  memory (RSS, MB), sampled every {args.sample:.0f} s:")
    for name in NODES:
        rss = np.array(r.rss_mb[name])
        if rss.size <= k0:
            print(f"    {name}: too few samples ({rss.size})")
            continue
        base, end, peak = float(rss[k0 - 1]), float(rss[-1]), float(rss.max())
        slope = np.polyfit(np.arange(rss.size - k0) * args.sample / 60.0, rss[k0:], 1)[0]
        growth = end - base
        print(f"    {name}: after start-up {base:.0f}, end {end:.0f}, peak {peak:.0f}, growth {growth:+.1f} MB "
              f"({slope:+.2f} MB/min) -> {'flat' if growth < 0.05 * base else 'GROWING'}")
    med = r.drift_per_min_ms
    if len(med) >= 2:
        ref = med[1] if len(med) > 2 else med[0]  # minute 0 holds the standstill and start-up
        worst = max(abs(m - ref) for m in med[1:])
        print("  latency median per minute, ms: " + ", ".join(f"{m:.0f}" for m in med))
        print(f"  drift: largest departure from minute 1 = {worst:.1f} ms -> "
              f"{'no drift' if worst < 20 else 'DRIFT'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
