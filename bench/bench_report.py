"""Benchmark of ``bag_to_report``'s report: analysis time against figure building and the page, on the
sample bag.

Run: ``python bench/bench_report.py [BAG] [--browser]`` (default ``bags/sample_lmp1/bag``; without it, a
120 s demo bag is written to a temporary folder). Prints the seconds of each stage (read, pipeline, laps),
of building each figure section (numpy to plotly.js specification) and writing it as JSON, the whole page
and its size, the data outputs (results.csv, summary.json, results bag) and, with ``--browser``, the time
headless Chromium takes to load the page and draw every figure (``#all``) against an empty page. The
machine is shared: compare figures within one run.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from suspension_analysis.io.contract import read_session  # noqa: E402
from suspension_analysis.report.analysis import analyse_session  # noqa: E402
from suspension_analysis.report.browser import check_page, find_chromium  # noqa: E402
from suspension_analysis.report.demo import write_demo_bag  # noqa: E402
from suspension_analysis.report.html import report_html  # noqa: E402
from suspension_analysis.report.models import load_models  # noqa: E402
from suspension_analysis.report.outputs import write_csv, write_results_bag, write_summary  # noqa: E402
from suspension_analysis.report.plots import FIGURES  # noqa: E402
from suspension_analysis.report.plots.base import Unavailable, plot_json, plotly_js  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def browser_seconds(page: Path, work: Path) -> tuple[float, float, dict[str, object]]:
    """(wall seconds for headless Chromium to load ``page`` and draw every figure, the same for an empty
    page: Chromium's own start and stop, the check's result)."""
    empty = work / "empty.html"
    empty.write_text("<!DOCTYPE html><html><head></head><body></body></html>", encoding="utf-8")
    t0 = time.perf_counter()
    result = check_page(page, work)
    full = time.perf_counter() - t0
    t0 = time.perf_counter()
    check_page(empty, work)
    return full, time.perf_counter() - t0, result


def main() -> None:
    args = [x for x in sys.argv[1:] if not x.startswith("--")]
    bag = Path(args[0]) if args else ROOT / "bags" / "sample_lmp1" / "bag"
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
        build = 0.0
        data_bytes = 0
        for spec in FIGURES:
            t0 = time.perf_counter()
            try:
                text = "".join(plot_json(p) for p in spec.build(a))
            except Unavailable as why:
                print(f"  figure {spec.key:<16s}   unavailable: {why}")
                continue
            dt = time.perf_counter() - t0
            build += dt
            data_bytes += len(text)
            print(f"  figure {spec.key:<16s} {dt:7.3f} s  {len(text) / 1e3:8.1f} kB")
        plotly_js()  # read once, as the first page of a process does
        t0 = time.perf_counter()
        html = report_html(a)  # builds every figure again, plus the tables
        page = time.perf_counter() - t0
        path = out / "report.html"
        path.write_text(html, encoding="utf-8")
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
        size = path.stat().st_size
        print(f"analysis (read + pipeline + laps): {analysis:7.3f} s  ({n / analysis:,.0f} samples/s)")
        print(f"figure building (all figures):     {build:7.3f} s  (whole page with tables {page:.3f} s)")
        print(f"page size:                         {size / 1e6:7.2f} MB  (figure data {data_bytes / 1e6:.2f} MB, "
              f"plotly.js {len(plotly_js()) / 1e6:.2f} MB)")
        print(f"writing the data outputs:          {sum(writes.values()):7.3f} s")
        print(f"figures / analysis:                {build / analysis:7.2f}")
        if "--browser" in sys.argv:
            if find_chromium() is None:
                print("chromium not installed: no browser timing (scripts/setup.sh --with-browser)")
                return
            wall, wall0, result = browser_seconds(path, Path(tmp))
            load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
            print(f"chromium, load and draw every figure: {wall:7.3f} s (an empty page {wall0:.3f} s; "
                  f"{result['plots_drawn']}/{result['plots']} figures drawn, errors {result['errors']}; "
                  f"load average {load:.1f} on {os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
