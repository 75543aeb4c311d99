"""The report of the bundled sample bag in real headless Chromium: every interactive figure is drawn with
plotly's SVG, no error reaches the console, the lap overlay's channel menu swaps the lap lines, and (with
``SUSPENSION_SCREENSHOT_DIR`` set, see ``scripts/screenshots.sh``) the README's screenshot is written.

Chromium comes from ``scripts/setup.sh --with-browser``; without it the tests skip, except under
``CI=true`` where a missing browser is a failure.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from suspension_analysis.report.analysis import analyse_bag
from suspension_analysis.report.browser import check_page, dump_dom, find_chromium, screenshot
from suspension_analysis.report.plots import track
from suspension_analysis.report.plots.base import PLOT_CSS, Plot, page_scripts, plot_html, plot_json
from test.helpers.paths import ROOT, missing_data
from test.helpers.ros import node_env

SAMPLE = ROOT / "bags" / "sample_lmp1" / "bag"
MIN_PLOTS = 10
"""Figures the track and lap sections alone put on the sample's page (the chassis and tyre ones add more)."""


@pytest.fixture(scope="module")
def chromium() -> Path:
    exe = find_chromium()
    if exe is None:
        missing_data("chromium not installed (scripts/setup.sh --with-browser)")
    return exe


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``bag_to_report`` on the sample bag, run as a user would (a subprocess)."""
    if not (SAMPLE / "metadata.yaml").is_file():
        missing_data(f"sample bag not found at {SAMPLE}")
    out = tmp_path_factory.mktemp("browser") / "out"
    proc = subprocess.run([sys.executable, "-m", "suspension_analysis.report.cli", str(SAMPLE), "--out", str(out)],
                          cwd=ROOT, env=node_env(), capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    return out / "report.html"


def test_every_figure_is_drawn_without_console_errors(chromium: Path, report: Path, tmp_path: Path) -> None:
    page = report.read_text(encoding="utf-8")
    on_page = page.count('<div class="plot"')
    tick = time.perf_counter()
    result = check_page(report, tmp_path)
    took = time.perf_counter() - tick
    assert result["errors"] == []
    assert result["plots"] == on_page >= MIN_PLOTS
    assert result["plots_drawn"] == result["plots"]  # each has plotly's svg.main-svg
    assert all(n > 0 for n in result["traces"])  # and holds its traces
    assert result["images"] == 0  # no static images left
    print(f"chromium drew {result['plots']} figures in {took:.1f} s (page load included)")


def test_the_check_fails_on_a_broken_figure(chromium: Path, tmp_path: Path) -> None:
    """A figure whose data is not valid JSON is neither drawn nor silent: the check can fail."""
    good = plot_html(Plot([{"type": "scatter", "x": [0.0, 1.0], "y": [1.0, 2.0]}]), "good")
    bad = ('<div class="plot" id="bad" style="height:200px"></div>'
           '<script type="application/json" id="bad-spec">{</script>')
    path = tmp_path / "broken.html"
    path.write_text(f'<!DOCTYPE html><html><head><meta charset="utf-8"><style>{PLOT_CSS}</style>{page_scripts()}'
                    f"</head><body>{good}{bad}</body></html>", encoding="utf-8")
    result = check_page(path, tmp_path)
    assert result["plots"] == 2
    assert result["plots_drawn"] == 1
    assert result["errors"], "the JSON error must be reported"


FIGURES_FIRST = ("<style>body>h2,body>h3,body>dl,body>div.banner,body>table,body>p,body>section:not(.fig)"
                 "{display:none}</style>")
"""Injected into the screenshot's copy of the page: the title, navigation bar, header and the figures only
(the README shows the interactive part). Named elements only: plotly measures text in an element of its
own under ``<body>``, which must stay displayed."""


def test_screenshot_for_the_readme(chromium: Path, report: Path, tmp_path: Path) -> None:
    """Writes ``report.png`` (title, header, track map, laps by distance) into SUSPENSION_SCREENSHOT_DIR
    when it is set (scripts/screenshots.sh: the README's), else into the test's own folder."""
    target = os.environ.get("SUSPENSION_SCREENSHOT_DIR")
    folder = tmp_path / "shots" if not target else Path(target) if Path(target).is_absolute() else ROOT / target
    folder.mkdir(parents=True, exist_ok=True)
    copy = tmp_path / "report_figures.html"
    copy.write_text(report.read_text(encoding="utf-8").replace("</head>", FIGURES_FIRST + "</head>", 1),
                    encoding="utf-8")
    # Without "#all" the page draws only the figures near the window (those in the picture).
    png = screenshot(copy.resolve().as_uri(), folder / "report.png", width=1300, height=1500,
                     budget_ms=8000, timeout_s=240.0)
    data = png.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 50_000  # a drawn page, not a blank one


MENU_SCRIPT = """<script>
document.addEventListener("DOMContentLoaded", function () {
  var div = document.getElementById("laps-0");
  function pick() {
    if (div.getAttribute("data-rendered") !== "1") { setTimeout(pick, 50); return; }
    var menu = div.layout.updatemenus[0].buttons, i = menu.length - 1, args = menu[i].args;
    Plotly.update(div, args[0], args[1], args[2]).then(function () {
      var out = document.createElement("pre");
      out.id = "menu-check";
      out.textContent = JSON.stringify({label: menu[i].label, title: div._fullLayout.yaxis.title.text,
        y: div.data.map(function (t) { return Array.prototype.slice.call(t.y, 0, 3); }),
        traces: div.data.length});
      document.body.appendChild(out);
    });
  }
  pick();
});
</script>"""
"""Picks the last item of the lap overlay's channel menu the way plotly's dropdown does (``Plotly.update``
with the item's arguments) and writes what the figure then shows."""


def test_channel_menu_swaps_the_lap_lines_in_plotly(chromium: Path, tmp_path: Path) -> None:
    if not (SAMPLE / "metadata.yaml").is_file():
        missing_data(f"sample bag not found at {SAMPLE}")
    a = analyse_bag(SAMPLE)
    (plot,) = track.laps_by_distance(a)
    spec = json.loads(plot_json(plot))
    last = spec["layout"]["updatemenus"][0]["buttons"][-1]
    page = tmp_path / "menu.html"
    page.write_text(f'<!DOCTYPE html><html><head><meta charset="utf-8"><style>{PLOT_CSS}</style>{page_scripts()}'
                    f"{MENU_SCRIPT}</head><body>{plot_html(plot, 'laps-0')}</body></html>", encoding="utf-8")
    dom = dump_dom(page.resolve().as_uri() + "#all", 8000)
    m = re.search(r'<pre id="menu-check">(.*?)</pre>', dom, re.S)
    assert m is not None, "the menu item was not applied"
    got = json.loads(m.group(1).replace("&quot;", '"'))
    assert got["title"] == got["label"] == last["label"]
    assert got["traces"] == 2 * len(a.laps)  # the delta lines stay
    for i in range(len(a.laps)):  # the lap lines now hold the picked channel
        assert got["y"][i] == last["args"][0]["y"][i][:3]
    delta = [t for t in spec["data"] if t.get("xaxis") == "x2"]
    assert got["y"][len(a.laps)] == delta[0]["y"][:3]
