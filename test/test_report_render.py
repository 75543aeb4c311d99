"""Figure rendering in forked worker processes gives the page order, the same PNGs and the same
'unavailable' reasons as rendering in this process."""

from __future__ import annotations

import base64
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from suspension_analysis.report import figures
from suspension_analysis.report.figures import FigureSpec, Unavailable, plt

ROOT = Path(__file__).resolve().parents[1]


def _line(a: Any) -> Any:
    fig, ax = plt.subplots(figsize=(3.0, 2.0))
    ax.plot(a["t"], np.sin(a["t"]))
    return fig


def _fixed(a: Any) -> Any:
    fig, ax = figures._new(2, 1, 4.0, 1.5, sharex=True, margins=figures.Margins())
    ax[0, 0].plot(a["t"], a["t"] ** 2)
    ax[1, 0].plot(a["t"], -a["t"])
    figures._suptitle(fig, "fixed margins")
    return fig


def _missing(a: Any) -> Any:
    raise Unavailable("needs what this bag lacks")


SPECS = (
    FigureSpec("one", "One", "", _line),
    FigureSpec("gone", "Gone", "", _missing),
    FigureSpec("two", "Two", "", _fixed),
    FigureSpec("three", "Three", "", _line),
)


def check_workers_render_the_same_figures_in_page_order() -> None:
    """Run in a fresh single-threaded interpreter (see the test below): serial vs forked rendering."""
    figures.FIGURES = SPECS
    assert figures.fork_is_safe(), "the fresh interpreter should be allowed to fork"
    data = {"t": np.linspace(0.0, 10.0, 500)}
    done: list[str] = []
    serial = figures.render_figures(data, workers=1)  # type: ignore[arg-type]
    forked = figures.render_figures(data, workers=2, on_figure=done.append)  # type: ignore[arg-type]
    assert [r[0] for r in forked] == ["one", "gone", "two", "three"]
    assert sorted(done) == sorted(["one", "gone", "two", "three"])
    assert forked == serial
    assert forked[1] == ("gone", None, "needs what this bag lacks")
    png = base64.b64decode(forked[2][1] or "")
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    assert figures._SHARED is None  # the analysis is not kept after rendering


@pytest.mark.skipif("fork" not in __import__("multiprocessing").get_all_start_methods(), reason="needs fork")
def test_workers_render_the_same_figures_in_page_order() -> None:
    # A fresh interpreter: this test process may hold other threads (ROS nodes, servers of earlier tests),
    # and then render_figures rightly refuses to fork.
    code = "import test.test_report_render as t; t.check_workers_render_the_same_figures_in_page_order()"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_no_fork_while_another_thread_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    """A second thread makes forking unsafe: the figures are then rendered in this process, same result."""
    monkeypatch.setattr(figures, "FIGURES", SPECS)
    data = {"t": np.linspace(0.0, 10.0, 200)}
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        assert not figures.fork_is_safe()
        forked_pid: list[int] = []
        monkeypatch.setattr(figures.multiprocessing, "get_context", lambda *_: forked_pid.append(1))
        got = figures.render_figures(data, workers=2)  # type: ignore[arg-type]
    finally:
        stop.set()
        other.join()
    assert not forked_pid  # no pool was made
    assert [r[0] for r in got] == ["one", "gone", "two", "three"]
    assert got[1] == ("gone", None, "needs what this bag lacks")
