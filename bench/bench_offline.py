#!/usr/bin/env python3
"""Offline speed: analysis vs plain rosbags decoding, figures, growth to one hour.

Part 1, on the simulator's two-lap bag (IMU and potentiometers 200 Hz, GPS 10 Hz; or ``--bag``):
  * plain rosbags: ``Reader.messages()`` + ``deserialize_cdr`` of every message (best of N);
  * analysis: ``read_session`` + models + ``analyse_session`` (pipeline and laps: everything
    ``bag_to_report`` does but the figures and output files; best of N);
  * the pipeline's stages (read, fusion, chassis, slip, the rest) timed apart in one extra run;
  * outputs (results.csv, summary.json, results bag: ``write_outputs``) and the page (``report_html``: the
    plotly.js figures built from the analysis and written as JSON);
  * the compiled kernels' first-call compile time (numba, cold on-disk cache) and their load time from a
    warm cache, each in a subprocess of its own, kept out of the figures above (a two-lap bag runs the
    Python paths; the one-hour session in part 2 runs the kernels from the warm cache);
  targets: analysis <= 0.5 x plain, figures <= 3 s. ``--profile`` prints the hot spots (cProfile).
Part 2, growth: 1 lap, 10, 30 and 60 minutes simulated at 200 Hz, each analysed end to end by
``make_report`` (bag_to_report without the CLI) in its own subprocess; wall time, its stage timings and
peak RSS (``ru_maxrss``) of that process; target 60 min < 30 s and < 2 GB, linear growth.
Every figure is printed with the machine's load average (``uptime``) when it was taken.

Bags are simulated once into ``--cache`` (default /tmp/suspension_bench_cache) and reused.
Usage: bench/bench_offline.py [--sizes lap,600,1800,3600] [--repeats 3] [--profile] [--bag PATH]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import platform
import pstats
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, cast

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402

DEFAULT_CACHE = Path(tempfile.gettempdir()) / "suspension_bench_cache"


def machine() -> str:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return (f"{model or platform.processor()} ({platform.machine()}), {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, numpy {np.__version__}, load average {load:.1f} at start")


def load() -> str:
    """The load averages (1, 5, 15 min) as ``uptime`` prints them."""
    one, five, fifteen = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    return f"load {one:.2f} {five:.2f} {fifteen:.2f}"


def simulated_bag(cache: Path, name: str, laps: int, duration_s: float | None, fine_rate_hz: float) -> Path:
    """A simulated contract bag (IMU/pots 200 Hz, GPS 10 Hz), made once and cached."""
    folder = cache / name / "bag"
    if (folder / "metadata.yaml").is_file():
        return folder
    from dataclasses import replace

    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.io import write_input_bag
    from suspension_analysis.sim.session import SessionConfig, simulate_session

    tick = time.perf_counter()
    cfg = replace(SessionConfig(laps=laps, duration_s=duration_s, seed=0), fine_rate_hz=fine_rate_hz)
    result = simulate_session(load_vehicle(None), cfg)
    write_input_bag(folder, result.session, overwrite=True)
    print(f"  (simulated {name}: {result.table['t_s'][-1]:.0f} s in {time.perf_counter() - tick:.1f} s)")
    return folder


def best_of(fn: Any, repeats: int) -> tuple[float, Any]:
    best, out = math.inf, None
    for _ in range(repeats):
        tick = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - tick)
    return best, out


def plain_rosbags(bag: Path) -> int:
    from rosbags.rosbag2 import Reader

    from suspension_analysis.io.typestore import project_typestore

    store, count = project_typestore(), 0
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            store.deserialize_cdr(raw, conn.msgtype)
            count += 1
    return count


def analysis(bag: Path) -> Any:
    from suspension_analysis.io.contract import read_session
    from suspension_analysis.report.analysis import analyse_session
    from suspension_analysis.report.models import load_models

    session = read_session(bag)
    return analyse_session(session, bag, *load_models(None, None))


def first_runs(bag: Path, kernels: bool) -> None:
    """Run in a subprocess: the analysis, outputs and page of ``bag`` twice, with the compiled kernels at
    any session size (``kernels``) or as sized (a two-lap bag: none); prints one JSON line with the two
    wall times (the first includes compiling the kernels, or loading them from numba's cache)."""
    if kernels:
        from suspension_analysis.fusion import attitude, kalman
        from suspension_analysis.report import outputs
        from suspension_analysis.report.plots import base

        kalman.COMPILED_MIN_EPOCHS = attitude.COMPILED_MIN_BLOCKS = outputs.COMPILED_MIN_VALUES = 0
        base.COMPILED_MIN_NUMBERS = 0
    from suspension_analysis.report.html import report_html
    from suspension_analysis.report.outputs import write_outputs

    times = []
    for _ in range(2):
        with tempfile.TemporaryDirectory() as tmp:
            tick = time.perf_counter()
            a = analysis(bag)
            write_outputs(Path(tmp), a)
            report_html(a)
            times.append(time.perf_counter() - tick)
    print(json.dumps({"first_s": times[0], "second_s": times[1]}))


def compile_times(bag: Path) -> tuple[float, float, float]:
    """(compile s, load s, first run without kernels s): :func:`first_runs` with the kernels in a process
    with an empty numba cache directory (compiling them), then again with it filled (loading them), then
    without kernels; compile = cold - warm first run, load = warm - no-kernel first run."""
    runs = []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for flag in ("--first-runs-kernels", "--first-runs-kernels", "--first-runs"):
            proc = subprocess.run([sys.executable, __file__, flag, str(bag)], capture_output=True,
                                  text=True, check=True, env=env)
            runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    cold, warm, plain = (r["first_s"] for r in runs)
    return cold - warm, warm - plain, plain


def pipeline_stages(bag: Path) -> dict[str, float]:
    """Wall time of the pipeline's stages (read, fusion, chassis, slip, the rest) in one extra run."""
    import suspension_analysis.pipeline as pipeline
    from suspension_analysis.io.contract import read_session
    from suspension_analysis.report.models import load_models

    spent: dict[str, float] = {}
    originals = {name: getattr(pipeline, name) for name in ("fuse_session", "analyse_chassis", "invert_slip")}

    def timed(name: str, fn: Any) -> Any:
        def run(*args: Any, **kwargs: Any) -> Any:
            tick = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - tick
        return run

    tick = time.perf_counter()
    session = read_session(bag)
    spent["read"] = time.perf_counter() - tick
    models = load_models(None, None)
    try:
        for name, fn in originals.items():
            setattr(pipeline, name, timed(name, fn))
        tick = time.perf_counter()
        pipeline.run_pipeline(session, *models[:3])
        total = time.perf_counter() - tick
    finally:
        for name, fn in originals.items():
            setattr(pipeline, name, fn)
    spent["rest of run_pipeline"] = total - sum(spent.get(n, 0.0) for n in originals)
    return spent


def hot_spots(fn: Any, top: int = 15) -> str:
    prof = cProfile.Profile()
    prof.enable()
    fn()
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).strip_dirs().sort_stats("tottime").print_stats(top)
    lines = buf.getvalue().splitlines()
    start = next(i for i, line in enumerate(lines) if "ncalls" in line)
    return "\n".join(lines[start - 2 : start + top + 1])


def part_two_lap(bag: Path, repeats: int, profile: bool) -> None:
    from suspension_analysis.report.html import report_html
    from suspension_analysis.report.outputs import write_outputs
    from suspension_analysis.report.plots import FIGURES
    from suspension_analysis.report.plots.base import Unavailable, plot_json

    size_mb = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
    at_compile = load()
    t_compile, t_load, t_plain = compile_times(bag)
    # Interleaved (plain, analysis) pairs: the machine's speed drifts between runs (plain alone ranged
    # 0.76-1.18 s in one afternoon), so each pair's ratio is taken at one moment and the median of the
    # pairs reported next to the ratio of the two bests.
    plain_times: list[float] = []
    analysis_times: list[float] = []
    n_msgs, a = 0, cast(Any, None)
    for _ in range(repeats):
        tick = time.perf_counter()
        n_msgs = plain_rosbags(bag)
        plain_times.append(time.perf_counter() - tick)
        tick = time.perf_counter()
        a = analysis(bag)
        analysis_times.append(time.perf_counter() - tick)
    t_plain, t_analysis = min(plain_times), min(analysis_times)
    pair_ratios = sorted(x / y for x, y in zip(analysis_times, plain_times, strict=True))
    pair_median = float(np.median(pair_ratios))
    n_imu = len(a.columns["t_s"])
    stages = pipeline_stages(bag)
    with tempfile.TemporaryDirectory() as tmp:
        tick = time.perf_counter()
        write_outputs(Path(tmp), a)
        t_outputs = time.perf_counter() - tick
    t_figures, _ = best_of(lambda: report_html(a), 1)
    per_fig = []
    for spec in FIGURES:
        tick = time.perf_counter()
        try:
            plots = spec.build(a)
        except Unavailable:
            continue
        t_draw = time.perf_counter() - tick
        for plot in plots:  # one JSON document per figure
            plot_json(plot)
        per_fig.append((time.perf_counter() - tick, t_draw, spec.key))
    per_fig.sort(reverse=True)

    print(f"\n## 1. Two-lap bag: {bag}\n   {n_msgs:,} messages ({n_imu:,} IMU samples, "
          f"{n_imu / 200.0:.0f} s at 200 Hz), {size_mb:.1f} MB; {load()} after the runs")
    ratio = t_analysis / t_plain
    print(f"{'stage':<44}{'time [s]':>10}  target")
    print(f"{'plain rosbags deserialisation (no arrays)':<44}{t_plain:>10.3f}")
    print(f"{'analysis: read + pipeline + laps':<44}{t_analysis:>10.3f}  <= 0.5 x plain = {0.5 * t_plain:.3f}: "
          f"{'PASS' if ratio <= 0.5 else 'MISS'} (ratio {ratio:.2f}; per interleaved pair: median "
          f"{pair_median:.2f}, range {pair_ratios[0]:.2f}-{pair_ratios[-1]:.2f} over {len(pair_ratios)})")
    for key, value in a.timings_s.items():
        print(f"{'   of which ' + key:<44}{value:>10.3f}")
    for key, value in stages.items():
        print(f"{'      pipeline stage ' + key:<44}{value:>10.3f}")
    print(f"{'outputs: results.csv, summary, results bag':<44}{t_outputs:>10.3f}")
    both = (t_analysis + t_outputs) / t_plain
    print(f"{'everything but figures (analysis + outputs)':<44}{t_analysis + t_outputs:>10.3f}  "
          f"ratio to plain {both:.2f} (the stricter reading of the target)")
    print(f"{'figures and page (report_html)':<44}{t_figures:>10.3f}  <= 3 s: "
          f"{'PASS' if t_figures <= 3.0 else 'MISS'}")
    print("   slowest figures (total = build + JSON): "
          + ", ".join(f"{k} {t:.2f} ({d:.2f} + {t - d:.2f})" for t, d, k in per_fig[:5]))
    print(f"{'compiled kernels: first-call compile (cold)':<44}{t_compile:>10.3f}  ({at_compile}; first analysis + "
          f"outputs + page of a fresh process with the kernels at any size: empty numba cache minus filled; loading "
          f"them from the filled cache: +{t_load:.2f} s over the {t_plain:.2f} s without kernels, which this "
          f"bag's size gets)")
    if profile:
        print("\n   hot spots of the analysis (cProfile, by own time):")
        print(hot_spots(lambda: analysis(bag)))
        print("\n   hot spots of the figures (cProfile, by own time):")
        print(hot_spots(lambda: report_html(a), 10))


def _hwm_mb() -> float:
    """Peak RSS of this process so far (VmHWM), MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return float(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def _cpu_s() -> float:
    """CPU seconds (user + system) of this process and its finished children."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def child(bag: Path) -> None:
    """Run in a subprocess: ``make_report`` (what ``bag_to_report BAG`` does after parsing its
    arguments), timed as a whole; its own stage timings (read, pipeline, laps, figures and page) and
    the remainder (after the page: the outputs); CPU seconds and peak RSS (VmHWM). Prints one JSON line."""
    import warnings

    warnings.simplefilter("ignore")
    from suspension_analysis.report.cli import make_report

    peak = {"imports": _hwm_mb()}
    with tempfile.TemporaryDirectory() as tmp:
        cpu0 = _cpu_s()
        start = time.perf_counter()
        summary = make_report(bag, Path(tmp) / "out")
        total = time.perf_counter() - start
        cpu = _cpu_s() - cpu0
    peak["end"] = _hwm_mb()
    t = {k: float(v) for k, v in summary["timings_s"].items()}
    t["pipeline"] = t.get("pipeline", 0.0) + t.pop("laps", 0.0)
    t["outputs"] = total - sum(t.values())
    print(json.dumps({"total_s": total, "timings_s": t, "cpu_s": {"all": cpu}, "peak_mb": max(peak.values()),
                      "peak_after_mb": peak, "rows": int(summary["samples"])}))


def part_growth(cache: Path, sizes: list[str]) -> None:
    print("\n## 2. Growth, 1 lap to 1 hour (IMU and potentiometers 200 Hz, GPS 10 Hz), "
          "one subprocess per size running make_report")
    # The kernels compiled (or loaded) into this user's numba cache first: the growth runs are per-bag
    # figures, the first-call compile is printed in part 1.
    warm = simulated_bag(cache, "laps2", 2, None, 1000.0)
    subprocess.run([sys.executable, __file__, "--first-runs-kernels", str(warm)], capture_output=True, check=True)
    rows = []
    for size in sizes:
        if size == "lap":
            bag = simulated_bag(cache, "lap1", 1, None, 1000.0)
        else:
            # a coarser internal truth grid (200 Hz) keeps the simulator itself within memory for an hour
            bag = simulated_bag(cache, f"dur{int(float(size))}", 2, float(size), 200.0)
        at = load()
        proc = subprocess.run([sys.executable, __file__, "--child", str(bag)], capture_output=True, text=True,
                              check=False)
        if proc.returncode != 0:
            print(f"  {size}: child failed: {proc.stderr.strip().splitlines()[-1:]}")
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        r["size"] = size
        r["load"] = f"{at} before, {load()} after"
        rows.append(r)
        t = r["timings_s"]
        print(f"  {size:>5} ({r['load']}): {r['rows']:,} rows, total {r['total_s']:.1f} s, peak {r['peak_mb']:.0f} MB "
              f"(read {t.get('read', 0):.2f}, pipeline {t.get('pipeline', 0):.2f}, "
              f"figures {t.get('figures_and_page', 0):.2f}, outputs {t.get('outputs', 0):.2f}; CPU s "
              + ", ".join(f"{k} {v:.2f}" for k, v in r.get("cpu_s", {}).items()) + "); peak RSS after "
              + ", ".join(f"{k} {v:.0f}" for k, v in r["peak_after_mb"].items()) + " MB", flush=True)
    if not rows:
        return
    print(f"\n{'session':>9}{'rows':>10}{'read s':>8}{'pipeline s':>11}{'figures s':>10}{'outputs s':>10}"
          f"{'total s':>9}{'peak MB':>9}{'us/row':>8}{'kB/row':>8}")
    for r in rows:
        t = r["timings_s"]
        label = "1 lap" if r["size"] == "lap" else f"{float(r['size']) / 60:.0f} min"
        print(f"{label:>9}{r['rows']:>10,}{t.get('read', 0):>8.2f}{t.get('pipeline', 0):>11.2f}"
              f"{t.get('figures_and_page', 0):>10.2f}{t.get('outputs', 0):>10.2f}{r['total_s']:>9.1f}"
              f"{r['peak_mb']:>9.0f}"
              f"{1e6 * r['total_s'] / r['rows']:>8.1f}{1024 * r['peak_mb'] / r['rows']:>8.2f}")
    if len(rows) >= 2:
        n = np.array([r["rows"] for r in rows], float)
        for label, y in (("total time", np.array([r["total_s"] for r in rows])),
                         ("pipeline time", np.array([r["timings_s"].get("pipeline", 0) for r in rows])),
                         ("peak memory", np.array([r["peak_mb"] for r in rows]))):
            slope = np.polyfit(np.log(n[-2:]), np.log(np.maximum(y[-2:], 1e-9)), 1)[0]
            fit = np.polyfit(n, y, 1)
            resid = y - np.polyval(fit, n)
            r2 = 1 - (resid @ resid) / max(((y - y.mean()) @ (y - y.mean())), 1e-30)
            verdict = "linear" if 0.8 <= slope <= 1.2 else ("sub-linear" if slope < 0.8 else "SUPER-LINEAR")
            print(f"  {label:<14}: log-log slope between the two largest = {slope:.2f} ({verdict}); "
                  f"linear fit R^2 = {r2:.3f}, {fit[0] * 1e6:.1f} per 1e6 rows + {fit[1]:.1f}")
    big = rows[-1]
    if big["size"] == "3600":
        print(f"  one hour: {big['total_s']:.1f} s (target < 30 s: {'PASS' if big['total_s'] < 30 else 'MISS'}), "
              f"peak {big['peak_mb']:.0f} MB (target < 2048 MB: {'PASS' if big['peak_mb'] < 2048 else 'MISS'}); "
              f"{big['cpu_s']['all']:.1f} CPU s; {big['load']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bag", type=Path, default=None, help="two-lap bag to use instead of simulating one")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    parser.add_argument("--sizes", default="lap,600,1800,3600",
                        help="comma list: 'lap' and/or durations in s ('' skips part 2)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--profile", action="store_true", help="print cProfile hot spots of part 1")
    parser.add_argument("--skip-two-lap", action="store_true")
    parser.add_argument("--child", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--first-runs", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--first-runs-kernels", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child)
        return 0
    if args.first_runs is not None or args.first_runs_kernels is not None:
        import warnings

        warnings.simplefilter("ignore")
        first_runs(args.first_runs or args.first_runs_kernels, args.first_runs is None)
        return 0
    import warnings

    warnings.simplefilter("ignore")
    print(f"machine: {machine()}; {load()}")
    args.cache.mkdir(parents=True, exist_ok=True)
    if not args.skip_two_lap:
        bag = args.bag or simulated_bag(args.cache, "laps2", 2, None, 1000.0)
        part_two_lap(bag, args.repeats, args.profile)
    sizes = [s for s in args.sizes.split(",") if s]
    if sizes:
        part_growth(args.cache, sizes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
