"""``bag_to_report``: the offline report of one bag, or of many bags in parallel (Dask).

    bag_to_report BAG [BAG ...] --out DIR [--vehicle FILE] [--tyre FILE.tir] [--datum LAT,LON,ALT]
                  [--topic ROLE=NAME ...] [--scheduler ADDRESS] [--workers N] [--force] [--no-progress]
                  [--debug]

One bag writes ``DIR/report.html``, ``DIR/results.csv``, ``DIR/summary.json``, ``DIR/results_bag/`` and
the compact files the comparison of sessions reads: ``DIR/best_lap.csv`` (the best lap by lap distance)
and ``DIR/transmissibility.csv`` (the curves; see :mod:`suspension_analysis.report.compare`).
Several bags, or a folder holding bags (rosbag2 folders or ``.mcap`` files), write one such folder per
bag under ``DIR`` plus ``DIR/index.html`` comparing the sessions. ``DIR`` must be absent or empty unless
``--force`` (then the report files in it are replaced); a ``DIR`` that is a file is refused before the
analysis. Each report written prints one line on stdout: laps, best lap (m:ss.sss) and where it is.
The bags are processed as Dask tasks:
on the local process pool by default, on a ``dask.distributed`` cluster with ``--scheduler`` (every
worker needs this package at the same version, the bags at the same paths and ``--out`` on a
filesystem it shares with this machine: each is checked on every worker before the first bag).

Any bad input ends with status 1 and one line on stderr (no traceback); a truncated bag is reported
with what was readable, a warning line on stderr and a banner in the report (status 0).
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.report.errors import ReportError
from suspension_analysis.report.units import lap_time_text

if TYPE_CHECKING:
    from suspension_analysis.fusion.geodesy import Datum

PROG = "bag_to_report"
EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error on one line (not usage + error)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Analyse a rosbag2 bag of IMU, GPS and suspension potentiometers and "
        "write a self-contained HTML report, results.csv, summary.json and a results bag.",
    )
    p.add_argument(
        "bags",
        nargs="+",
        metavar="BAG",
        type=Path,
        help="rosbag2 folder (mcap or sqlite3), .mcap file, or a folder of bags",
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (created)")
    p.add_argument("--vehicle", type=Path, metavar="FILE", help="vehicle YAML (default: bundled LMP1)")
    p.add_argument(
        "--tyre",
        type=Path,
        metavar="FILE.tir",
        help="MF 6.1 .tir for all four corners (default: the vehicle file's)",
    )
    p.add_argument("--datum", metavar="LAT,LON,ALT", help="ENU origin (default: the first valid GPS fix)")
    p.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="ROLE=NAME",
        help="read input ROLE (imu, fix, vel, travel) from topic NAME, e.g. imu=/vectornav/imu (repeatable)",
    )
    p.add_argument(
        "--sectors",
        metavar="M1,M2[,...]",
        help="sector split points on the best lap's distance from the start/finish line, m "
        "(default: thirds of the lap)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="dask.distributed scheduler (e.g. tcp://host:8786) for many bags; default: local processes",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="local worker processes for many bags (default: one per CPU)",
    )
    p.add_argument(
        "--force", action="store_true", help="write into a non-empty output folder (replacing its reports)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show Python warnings and tracebacks")
    return p


# ----------------------------------------------------------------------------------- one bag
def parse_datum(text: str) -> Datum:
    """``"LAT,LON,ALT"`` (degrees, degrees, metres) to a :class:`Datum`; raises :class:`ReportError`."""
    from suspension_analysis.fusion.geodesy import Datum

    parts = [p.strip() for p in text.split(",")]
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise ReportError(f"--datum {text!r}: expected LAT,LON,ALT in degrees, degrees, metres") from None
    try:
        return Datum(lat, lon, alt)
    except SuspensionAnalysisError as exc:  # Datum checks its ranges with the fusion's error type
        raise ReportError(f"--datum {text!r}: {exc}") from None


def parse_sectors(text: str) -> tuple[float, ...]:
    """``"1200,2650"`` (m) to the sector split points; raises :class:`ReportError` unless they are finite,
    positive and strictly increasing (that they lie inside the lap is checked against the best lap)."""
    try:
        splits = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise ReportError(f"--sectors {text!r}: expected split distances in m, e.g. 1200,2650") from None
    if not all(math.isfinite(x) and x > 0 for x in splits) or any(
        b <= a for a, b in zip(splits[:-1], splits[1:], strict=True)
    ):
        raise ReportError(f"--sectors {text!r}: split distances must be positive and increasing, m")
    return splits


def expand_bags(args: Sequence[Path]) -> tuple[list[Path], bool]:
    """The bags to process and whether this is a batch (several bags or a folder of bags).

    A folder without ``metadata.yaml`` is a folder of bags when it holds rosbag2 folders or ``.mcap``
    files; otherwise it is passed on as one bag so that the reader names the problem.
    """
    out: list[Path] = []
    batch = len(args) > 1
    for p in args:
        if p.is_dir() and not (p / "metadata.yaml").is_file():
            inner = sorted(
                c
                for c in p.iterdir()
                if (c.is_dir() and (c / "metadata.yaml").is_file()) or (c.is_file() and c.suffix == ".mcap")
            )
            if inner:
                out.extend(inner)
                batch = True
                continue
        out.append(p)
    return out, batch


ANALYSIS_MODULES = (
    "scipy.interpolate",
    "tqdm",
    "suspension_analysis.report.analysis",
    "suspension_analysis.report.compare",
    "suspension_analysis.report.html",
    "suspension_analysis.report.outputs",
    "suspension_analysis.report.plots",
)
"""Modules :func:`make_report` needs after the read (scipy.interpolate: the fusion's, imported where used)."""


def _import_quietly(names: Sequence[str]) -> None:
    """Import ``names``; any error is left to the import where the module is used (one clear line there)."""
    for name in names:  # one iteration per module
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001, S112 - reported by the import that needs the module
            continue


def make_report(
    bag: Path,
    out: Path,
    vehicle: Path | None = None,
    tyre: Path | None = None,
    datum: str | None = None,
    progress: bool = False,
    topics: dict[str, str] | None = None,
    sectors: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Analyse ``bag`` and write the four outputs into ``out``; returns the summary plus timings.

    ``topics``: ``{role: topic}`` of inputs on other names than the contract's (``--topic``).
    ``sectors``: sector split points on the best lap's distance, m (``--sectors``; None: thirds).

    Raises:
        SuspensionAnalysisError: bad input (bag, vehicle, tyre, datum); OSError: output not writable.
    """
    # Read the bag before importing the tyre models (seconds): a bad bag fails at once.
    # The vehicle file (milliseconds) comes first: it maps the logger's potentiometers.
    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.io.contract import read_session
    from suspension_analysis.report.models import load_models

    d = parse_datum(datum) if datum else None
    car = load_vehicle(vehicle)
    # What the analysis and the outputs import (~0.5 s: scipy.signal alone ~0.2 s) is imported on a
    # second thread while the bag is read (its decompression and array copies release the GIL).
    later = threading.Thread(target=_import_quietly, args=(ANALYSIS_MODULES,), daemon=True)
    later.start()
    tick = time.perf_counter()
    try:
        session = read_session(bag, topics=topics, potentiometers=car.sensors.potentiometers, steering=car.steering)
    finally:
        later.join()  # also before a bad bag's error is reported
    read_s = time.perf_counter() - tick
    models = load_models(vehicle, tyre)

    from tqdm import tqdm

    from suspension_analysis.report.analysis import analyse_session
    from suspension_analysis.report.compare import write_compare_files
    from suspension_analysis.report.html import report_html
    from suspension_analysis.report.outputs import summary_dict, write_csv, write_results_bag, write_summary
    from suspension_analysis.report.plots import FIGURES

    # No tqdm monitor thread: it only tunes miniters of slow bars (one thread fewer per bag).
    tqdm.monitor_interval = 0
    bar = tqdm(
        total=2 + len(FIGURES) + 2,
        desc=bag.name,
        unit="step",
        file=sys.stderr,
        disable=not progress,
        leave=False,
    )

    def step(label: str) -> None:
        bar.set_postfix_str(label, refresh=False)
        bar.update(1)

    try:
        a = analyse_session(session, bag, *models, datum=d, step=step, sector_splits_m=sectors)
        a.timings_s = {"read": read_s, **a.timings_s}
        out.mkdir(parents=True, exist_ok=True)
        # results.csv is written on a second thread while the page is built: its text formatting (the
        # compiled formatter) releases the GIL, the page's figure building and JSON hold it, so the two
        # share the cores. The results bag follows (its encoding holds the GIL too).
        with ThreadPoolExecutor(1) as pool:
            csv = pool.submit(write_csv, out / "results.csv", a.columns)
            tick = time.perf_counter()
            page = report_html(a, on_figure=lambda key: step(f"figure {key}"))
            render_s = time.perf_counter() - tick
            step("report.html")
            (out / "report.html").write_text(page, encoding="utf-8")
            del page
            csv.result()
        step("results.csv, summary.json, results_bag")
        write_summary(out / "summary.json", a)
        write_results_bag(out / "results_bag", a)
        write_compare_files(out, a)
    finally:
        bar.close()
    summary = summary_dict(a)
    summary["timings_s"] = {**a.timings_s, "figures_and_page": render_s}
    return summary


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc mallopt parameters (malloc.h)
_NUMPY_MMAP_THRESHOLD_B = 64 << 20
_NUMPY_TRIM_THRESHOLD_B = 128 << 20


@contextmanager
def _malloc_for_arrays() -> Iterator[None]:
    """glibc's allocator tuned for numpy's large temporaries while a task runs, where the process
    environment fixed its thresholds (``MALLOC_TRIM_THRESHOLD_``: dask.distributed's nanny sets it
    to 64 kB for its workers). Any such variable turns off glibc's adaptive mmap threshold, so every
    array above 128 kB is mapped and unmapped afresh: page faults that made a report 2.3x slower on a
    worker than in a plain process. Here arrays up to 64 MB come from the heap and the heap is kept
    up to 128 MB; afterwards the environment's values are set again and the free memory returned to
    the system (``malloc_trim``), so the worker's memory accounting sees what it expects. A no-op
    without those variables or off glibc."""
    import ctypes
    import ctypes.util
    import os

    fixed = {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_")}
    libc_name = ctypes.util.find_library("c") if sys.platform.startswith("linux") else None
    if not any(fixed.values()) or not libc_name:
        yield
        return
    try:
        libc = ctypes.CDLL(libc_name)
        mallopt, malloc_trim = libc.mallopt, libc.malloc_trim
    except (OSError, AttributeError):  # not glibc (e.g. musl has no mallopt)
        yield
        return
    mallopt(_M_MMAP_THRESHOLD, _NUMPY_MMAP_THRESHOLD_B)
    mallopt(_M_TRIM_THRESHOLD, _NUMPY_TRIM_THRESHOLD_B)
    try:
        yield
    finally:
        for param, key in ((_M_TRIM_THRESHOLD, "MALLOC_TRIM_THRESHOLD_"),
                           (_M_MMAP_THRESHOLD, "MALLOC_MMAP_THRESHOLD_")):
            text = fixed[key]
            mallopt(param, int(text) if text and text.isdigit() else 128 * 1024)  # glibc's default: 128 kB
        malloc_trim(0)


def _safe_report(
    bag: Path,
    out: Path,
    vehicle: Path | None,
    tyre: Path | None,
    datum: str | None,
    topics: dict[str, str] | None = None,
    sectors: Sequence[float] | None = None,
) -> dict[str, Any]:
    """:func:`make_report` for a Dask task: errors become ``{"error": one line}`` (a batch goes on)."""
    warnings.simplefilter("ignore")
    try:
        with _malloc_for_arrays():
            return make_report(bag, out, vehicle, tyre, datum, topics=topics, sectors=sectors)
    except (SuspensionAnalysisError, OSError) as exc:
        return {"bag": str(bag), "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - one bad bag must not lose the batch; reported in the index
        return {"bag": str(bag), "error": f"internal error: {type(exc).__name__}: {exc}"}


# ----------------------------------------------------------------------------------- many bags
def _out_names(bags: Sequence[Path]) -> list[str]:
    """One output folder name per bag (the bag's name without .mcap, made unique)."""
    names: list[str] = []
    for b in bags:
        base = b.name[:-5] if b.name.endswith(".mcap") else b.name
        name, k = base, 2
        while name in names:
            name, k = f"{base}_{k}", k + 1
        names.append(name)
    return names


CONNECT_TIMEOUT_S = 10.0
"""How long ``--scheduler`` waits for the scheduler's port to answer and for a worker to be there, s."""

_PROBE = ".bag_to_report_probe"
"""File the client writes into ``--out`` and every worker reads back: the folder is shared."""


def _check_workers(paths: list[str], probe: str, token: str) -> dict[str, Any]:
    """Run on every worker of a ``--scheduler`` cluster before the bags: this package's version, the
    input paths the worker cannot see, and whether it reads the client's token from ``probe``."""
    import suspension_analysis

    try:
        shared = Path(probe).read_text(encoding="utf-8") == token
    except OSError:
        shared = False
    return {
        "version": suspension_analysis.__version__,
        "missing": [p for p in paths if not Path(p).exists()],
        "shared_out": shared,
    }


def _connect(scheduler: str) -> Any:
    """A ``dask.distributed`` client of ``scheduler``; raises :class:`ReportError` (one line) when the
    package is missing, the address is malformed, nothing answers at it, or it has no workers.

    A plain TCP connection is tried first: a failed ``Client(...)`` leaves an object whose finaliser
    waits seconds and prints a traceback at exit, which the one-line error contract forbids.
    """
    import dask

    try:
        from dask.distributed import Client
        from distributed.comm.addressing import get_address_host_port, parse_address
    except ImportError:
        raise ReportError(
            f"--scheduler {scheduler}: dask.distributed is not installed "
            f"(pip install 'distributed=={dask.__version__}'); "
            "without --scheduler the bags run on local processes"
        ) from None
    import socket

    try:
        scheme, _ = parse_address(scheduler)
        host, port = get_address_host_port(scheduler) if scheme in ("tcp", "tls") else ("", 0)
    except (ValueError, TypeError) as exc:
        raise ReportError(f"--scheduler {scheduler}: not a scheduler address ({exc}); e.g. tcp://HOST:8786") from None
    if host:
        try:
            socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
        except OSError as exc:
            raise ReportError(
                f"--scheduler {scheduler}: cannot connect ({exc.strerror or exc}); is `dask scheduler` running there?"
            ) from None
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ReportError(f"--scheduler {scheduler}: cannot connect ({str(exc).splitlines()[0]})") from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    except (TimeoutError, OSError):
        client.close()
        raise ReportError(
            f"--scheduler {scheduler}: no worker joined within {CONNECT_TIMEOUT_S:.0f} s "
            f"(start `dask worker {scheduler}`)"
        ) from None
    return client


def _on_cluster(
    scheduler: str, args: list[tuple[Any, ...]], out: Path, bags: Sequence[Path], bar: Any
) -> list[dict[str, Any]]:
    """The batch's :func:`_safe_report` calls as tasks of the cluster at ``scheduler``, one per bag,
    largest bag first (the longest tasks start first, so the last to finish is a short one).

    The workers need this package (same version), the bags at the same paths and ``--out`` on a
    filesystem they share with this machine; each is checked on every worker before the first bag,
    and a missing one ends the run with one line. A task lost on the cluster (a worker killed) is
    that bag's error; the other bags go on.
    """
    import secrets

    import suspension_analysis

    tasks = _importable()
    client = _connect(scheduler)
    with client:
        out.mkdir(parents=True, exist_ok=True)
        probe, token = out / _PROBE, secrets.token_hex(16)
        probe.write_text(token, encoding="utf-8")
        try:
            seen_here = [str(b) for b in bags if b.exists()]  # a bag missing here is that bag's own error
            checks = client.run(tasks._check_workers, seen_here, str(probe), token)
        except Exception as exc:  # noqa: BLE001 - e.g. the package missing on a worker: its unpickling error
            raise ReportError(
                f"--scheduler {scheduler}: the workers cannot run bag_to_report's tasks "
                f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                "install suspension_analysis on every worker"
            ) from None
        finally:
            probe.unlink(missing_ok=True)
        for worker, c in sorted(checks.items()):
            if c["version"] != suspension_analysis.__version__:
                raise ReportError(
                    f"--scheduler {scheduler}: worker {worker} runs suspension_analysis {c['version']}, "
                    f"this machine {suspension_analysis.__version__}"
                )
            if c["missing"]:
                raise ReportError(
                    f"--scheduler {scheduler}: worker {worker} does not see {c['missing'][0]} "
                    "(the bags must be at the same path on every worker)"
                )
            if not c["shared_out"]:
                raise ReportError(
                    f"--scheduler {scheduler}: worker {worker} does not share --out {out} with this machine "
                    "(give a folder on a filesystem every worker mounts at the same path)"
                )
        size = [_bag_bytes(b) for b in bags]
        futures = [
            client.submit(tasks._safe_report, *a, pure=False, priority=s, key=f"bag_to_report-{i}-{token[:8]}")
            for i, (a, s) in enumerate(zip(args, size, strict=True))
        ]
        from dask.distributed import as_completed

        for _ in as_completed(futures, loop=client.loop):
            bar.update(1)
        results: list[dict[str, Any]] = []
        for f, b in zip(futures, bags, strict=True):
            try:
                results.append(f.result())
            except Exception as exc:  # noqa: BLE001 - a task lost on the cluster (KilledWorker, ...)
                results.append({"bag": str(b), "error": f"on the cluster: {type(exc).__name__}: {exc}"})
    return results


def _importable() -> Any:
    """This module as importable by name, also when it runs as ``python -m ...cli`` (``__main__``):
    its functions then pickle as references that a worker resolves by importing the package, not as
    copies of ``__main__`` code."""
    import importlib

    return importlib.import_module("suspension_analysis.report.cli")


def _bag_bytes(bag: Path) -> int:
    """Size of a bag on disk (its files for a rosbag2 folder), B; 0 when it cannot be read."""
    try:
        if bag.is_dir():
            return sum(f.stat().st_size for f in bag.iterdir() if f.is_file())
        return bag.stat().st_size
    except OSError:
        return 0


def run_batch(
    bags: Sequence[Path],
    out: Path,
    vehicle: Path | None,
    tyre: Path | None,
    datum: str | None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    topics: dict[str, str] | None = None,
    sectors: Sequence[float] | None = None,
) -> list[dict[str, Any]]:
    """Process ``bags`` as Dask tasks (local processes, or the cluster at ``scheduler``).

    On a cluster the paths are made absolute first: the workers do not share this process' working
    folder. Local processes are at most one per bag (``workers``, default one per CPU).
    """
    from tqdm import tqdm

    names = _out_names(bags)
    bar = tqdm(total=len(bags), desc="sessions", unit="bag", file=sys.stderr, disable=not progress)
    try:
        if scheduler:
            bags = [b.absolute() for b in bags]
            out = out.absolute()
            v, t = (None if p is None else p.absolute() for p in (vehicle, tyre))
            args = [(b, out / n, v, t, datum, topics, sectors) for b, n in zip(bags, names, strict=True)]
            results = _on_cluster(scheduler, args, out, bags, bar)
        else:
            import os

            import dask
            from dask.callbacks import Callback

            tasks = [
                dask.delayed(_importable()._safe_report, pure=False)(
                    b, out / n, vehicle, tyre, datum, topics, sectors
                )
                for b, n in zip(bags, names, strict=True)
            ]

            class _Tick(Callback):  # type: ignore[misc]
                def _posttask(self, key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:
                    bar.update(1)

            n_workers = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
            with _Tick():
                results = list(dask.compute(*tasks, scheduler="processes", num_workers=n_workers))
    finally:
        bar.close()
    for r, n in zip(results, names, strict=True):
        r.setdefault("name", n)
        if "error" not in r:
            r["report"] = f"{n}/report.html"
    return results


def write_index(out: Path, rows: list[dict[str, Any]]) -> Path:
    """``out/index.html`` comparing the batch's sessions (:func:`compare.index_html`), read from the rows
    and each session's files under ``out``."""
    from suspension_analysis.report.compare import index_html

    out.mkdir(parents=True, exist_ok=True)
    path = out / "index.html"
    path.write_text(index_html(rows, out), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------------- entry point
def check_out_dir(out: Path, force: bool) -> None:
    """Refuse an output path that is a file, or a non-empty folder without ``force``.

    Raises :class:`ReportError` (one line) so that the check happens before seconds of analysis.
    """
    if out.exists() and not out.is_dir():
        raise ReportError(f"--out {out}: is a file, not a folder")
    if out.is_dir() and not force and any(out.iterdir()):
        raise ReportError(f"--out {out}: folder is not empty (use --force to write into it)")
    parent = next((p for p in out.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ReportError(f"--out {out}: {parent} is a file, not a folder")


def success_line(summary: dict[str, Any], report: Path) -> str:
    """The one line printed per report written: name, laps, best lap and the report's path."""
    laps = summary.get("laps") or []
    best = summary.get("best_lap")
    best_text = f"best lap {best['lap']} {lap_time_text(best['time_s'])}" if best else "no complete lap"
    name = summary.get("name") or summary.get("bag") or ""
    head = f"{Path(str(name)).name}: " if name else ""
    return f"{head}{len(laps)} lap(s), {best_text}, report {report}"


def _fail(message: str, code: int = EXIT_INPUT) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return code


def _run(ns: argparse.Namespace, progress: bool) -> int:
    bags, batch = expand_bags(ns.bags)
    topics = ns.topic_map
    sectors = parse_sectors(ns.sectors) if ns.sectors else None
    check_out_dir(ns.out, ns.force)
    if not batch:
        summary = make_report(bags[0], ns.out, ns.vehicle, ns.tyre, ns.datum, progress, topics=topics,
                              sectors=sectors)
        # reading problems on stderr; the analysis' own warnings (bottoming) are in the report and summary
        for w in summary.get("read_warnings") or []:
            print(f"{PROG}: warning: {w} (report shows what was readable)", file=sys.stderr)
        print(success_line({"bag": str(bags[0]), **summary}, ns.out / "report.html"))
        return EXIT_OK
    rows = run_batch(
        bags, ns.out, ns.vehicle, ns.tyre, ns.datum, ns.scheduler, ns.workers, progress, topics, sectors
    )
    write_index(ns.out, rows)
    failed = [r for r in rows if "error" in r]
    for r in rows:
        if "error" in r:
            print(f"{PROG}: error: {r['error']}", file=sys.stderr)
        else:
            print(success_line(r, ns.out / r["report"]))
        for w in r.get("read_warnings") or []:
            print(f"{PROG}: warning: {w}", file=sys.stderr)
    return EXIT_INPUT if failed else EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bag_to_report`` console script; returns the exit status."""
    parser = build_parser()
    ns = parser.parse_args(argv)
    from suspension_analysis.topics import parse_topic_map

    try:
        ns.topic_map = parse_topic_map(ns.topic)
    except ValueError as exc:
        parser.error(str(exc))
    progress = not ns.no_progress and sys.stderr.isatty()
    if ns.debug:
        return _run(ns, progress)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy/matplotlib warnings would break the one-line contract
        try:
            return _run(ns, progress)
        except (SuspensionAnalysisError, OSError) as exc:
            return _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        except KeyboardInterrupt:
            return _fail("interrupted", 130)
        except Exception as exc:  # noqa: BLE001 - the CLI boundary: never a traceback for the user
            return _fail(
                f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)",
                EXIT_INTERNAL,
            )


if __name__ == "__main__":
    raise SystemExit(main())
