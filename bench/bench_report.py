"""Benchmark of ``bag_to_report``: analysis time against figure rendering time, on the sample bag.

Run: ``python bench/bench_report.py [BAG]`` (default ``bags/sample_lmp1/bag``; without it, a 120 s demo
bag is written to a temporary folder). Prints the seconds of each stage (read, pipeline, laps, each
figure, the page, results.csv, summary.json, results bag) and the analysis / rendering split. The
machine is shared: compare figures within one run.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from suspension_analysis.io.contract import read_session  # noqa: E402
from suspension_analysis.report.analysis import analyse_session  # noqa: E402
from suspension_analysis.report.demo import write_demo_bag  # noqa: E402
from suspension_analysis.report.figures import FIGURES, Unavailable, render_png  # noqa: E402
from suspension_analysis.report.html import report_html  # noqa: E402
from suspension_analysis.report.models import load_models  # noqa: E402
from suspension_analysis.report.outputs import write_csv, write_results_bag, write_summary  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    bag = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "bags" / "sample_lmp1" / "bag"
    with tempfile.TemporaryDirectory() as tmp:
        if not bag.exists():
            print(f"{bag} not found: writing a 120 s demo bag")
            bag = write_demo_bag(Path(tmp) / "demo", 120.0)
        out = Path(tmp) / "out"
        out.mkdir()
        t0 = time.perf_counter()
        session = read_session(bag)
        t_read = time.perf_counter() - t0
        models = load_models(None, None)
        a = analyse_session(session, bag, *models)
        n = a.columns["t_s"].size
        print(f"bag {bag}: {n} IMU samples, {a.duration_s:.1f} s, {len(a.laps)} laps")
        print(f"  read bag                {t_read:7.3f} s")
        for k, v in a.timings_s.items():
            print(f"  {k:<23s} {v:7.3f} s")
        analysis = t_read + sum(a.timings_s.values())
        render = 0.0
        for spec in FIGURES:
            t0 = time.perf_counter()
            try:
                render_png(spec.draw(a))
            except Unavailable:
                continue
            dt = time.perf_counter() - t0
            render += dt
            print(f"  figure {spec.key:<16s} {dt:7.3f} s")
        t0 = time.perf_counter()
        report_html(a)  # draws every figure again, plus the tables
        page = time.perf_counter() - t0
        writes = {}
        for name, fn in (
            ("results.csv", lambda: write_csv(out / "results.csv", a.columns)),
            ("summary.json", lambda: write_summary(out / "summary.json", a)),
            ("results_bag", lambda: write_results_bag(out / "results_bag", a)),
        ):
            t0 = time.perf_counter()
            fn()
            writes[name] = time.perf_counter() - t0
            print(f"  write {name:<17s} {writes[name]:7.3f} s")
        print(f"analysis (read + pipeline + laps): {analysis:7.3f} s  ({n / analysis:,.0f} samples/s)")
        print(f"figure rendering (all figures):    {render:7.3f} s  (whole page with tables {page:.3f} s)")
        print(f"writing the data outputs:          {sum(writes.values()):7.3f} s")
        print(f"rendering / analysis:              {render / analysis:7.2f}")


if __name__ == "__main__":
    main()
