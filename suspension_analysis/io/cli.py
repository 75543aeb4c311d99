"""``bag_info BAG``: what a bag holds (topics, types, counts, rates, span), read without ROS."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.io.reader import Bag, read_bag


def describe(bag: Bag) -> str:
    """A table of the bag's topics: type, message count, mean rate (Hz) and time span (s)."""
    rows = [f"bag: {bag.path}"]
    starts = [int(t.log_time_ns[0]) for t in bag.topics.values() if len(t)]
    ends = [int(t.log_time_ns[-1]) for t in bag.topics.values() if len(t)]
    if starts:
        rows.append(f"duration: {(max(ends) - min(starts)) / 1e9:.3f} s")
    rows.append(f"{'topic':<28}{'type':<50}{'count':>9}{'rate [Hz]':>11}")
    for name in sorted(bag.topics):
        data = bag.topics[name]
        stamps = data.stamp_ns()
        span = (stamps[-1] - stamps[0]) / 1e9 if len(stamps) > 1 else 0.0
        rate = (len(stamps) - 1) / span if span > 0 else float("nan")
        rows.append(f"{name:<28}{data.msgtype:<50}{len(data):>9}{rate:>11.1f}")
    rows.extend(f"warning: {w}" for w in bag.warnings)
    if bag.n_fallback:
        rows.append(f"note: {bag.n_fallback} messages decoded one by one (no shared layout)")
    return "\n".join(rows)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bag_info", description=__doc__)
    parser.add_argument("bag", help="rosbag2 folder (mcap or sqlite3) or a single .mcap file")
    parser.add_argument("--topic", action="append", help="only these topics (repeatable)")
    args = parser.parse_args(argv)
    try:
        bag = read_bag(args.bag, topics=args.topic)
    except SuspensionAnalysisError as exc:
        print(f"bag_info: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"bag_info: error: {args.bag}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    np.set_printoptions(precision=4)
    print(describe(bag))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
