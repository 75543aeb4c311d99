"""The live page in real headless Chromium through a looped replay of the bundled sample: the laps of each
pass are frozen in their own list with the simulator's lap times (not one lap accumulated over the jump
back), the diagnostics banner shows the node and its message, every axis has plain-number tick labels,
and once data stops (or the live view's server goes away) the last state stays drawn with its age in the
status line.

The state is fed the sample's simulator truth directly (no ROS graph: the node callbacks only convert
messages into these calls) and served on 127.0.0.1. With ``SUSPENSION_SCREENSHOT_DIR`` set the test also
writes ``live.png`` there (``scripts/screenshots.sh`` makes the README's).
"""

from __future__ import annotations

import html
import json
import os
import re
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from suspension_analysis.live.server import LiveServer, _Handler
from suspension_analysis.live.state import LiveState
from suspension_analysis.report.browser import dump_dom, screenshot
from test.helpers.live_drives import PERIOD, SAMPLE, circle_drive, require_chromium, sample_truth, truth_drive

PASS_ENDS_S = (1e9, 1e9, 80.0)
"""Two whole passes of the 187.5 s sample, then a third into its standing-start lap."""
STALE_S = 37.0
"""Wall seconds the test's clock moves on after the last message."""


def laptime(t: float) -> str:
    """m:ss.sss, written here rather than taken from the page."""
    ms = round(t * 1000)
    return f"{ms // 60000}:{(ms % 60000) / 1000:06.3f}"


@pytest.fixture(scope="module")
def page() -> Iterator[tuple[str, LiveServer]]:
    require_chromium()
    now = [5000.0]
    state = LiveState(clock=lambda: now[0])
    truth_drive(state, sample_truth(), PASS_ENDS_S, late_s=0.3, diag_level=1)
    now[0] += STALE_S  # the replay ended: no data for STALE_S (diagnostics would keep coming)
    server = LiveServer(state, "127.0.0.1", 0, poll_ms=250)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    try:
        assert server.server_address[0] == "127.0.0.1"
        dom = dump_dom(server.url, budget_ms=2000)
        yield dom[: dom.index("<script")], server  # the rendered document, without the page's own code
    finally:
        server.shutdown()
        server.server_close()


def tables(dom: str) -> dict[int, str]:
    return {
        int(run): body
        for run, body in re.findall(r'<table class="laps[^"]*" data-run="(\d+)">(.*?)</table>', dom, re.S)
    }


def test_looped_replay_freezes_the_laps_of_each_pass(page: tuple[str, LiveServer]) -> None:
    dom, _ = page
    assert int(re.search(r'data-updates="(\d+)"', dom).group(1)) >= 1  # type: ignore[union-attr]
    assert re.search(r'<div id="errors"></div>', dom), "the page reported a JavaScript error"
    truth = json.loads((SAMPLE / "truth_laps.json").read_text())["laps"]
    runs = tables(dom)
    assert sorted(runs) == [1, 2, 3]  # one list per pass of the replay
    # The current pass first, then the frozen ones.
    assert dom.index('data-run="3"') < dom.index('data-run="2"') < dom.index('data-run="1"')
    assert "run 3 (current)" in dom and "run 2 (frozen)" in dom and "run 1 (frozen)" in dom
    for run in (1, 2):
        times = re.findall(r'<td class="laptime">([^<]*)</td>', runs[run])
        # Lap 1 is timed from the start of motion (the first sample at 0.5 m/s, just after the truth's
        # 5.0 s), lap 2 between two crossings of that line: each pass's own laps, not accumulated.
        assert len(times) == 2, runs[run]
        assert times[1] == laptime(truth[1]["time_s"])
        assert abs(_seconds(times[0]) - truth[0]["time_s"]) < 0.15, times
    assert "no complete lap yet" in runs[3]
    # The best lap is the flying lap; the standing-start lap in progress is behind it.
    assert f"best {laptime(truth[1]['time_s'])}" in dom
    # The latest complete lap is the previous pass's flying lap: the headline and the key numbers show it.
    assert f"last {laptime(truth[1]['time_s'])}" in dom
    assert f"<th>run 2 · lap 2 ({laptime(truth[1]['time_s'])})</th>" in dom
    assert re.search(r'id="lapnow">lap 1 1:1\d\.\d<', dom), re.search(r'id="lapnow">[^<]*', dom)
    delta = re.search(r'<span class="big behind" id="delta">Δ \+(\d+\.\d\d) s</span>', dom)
    assert delta is not None and 0.5 < float(delta.group(1)) < 10.0


def test_banner_shows_the_node_and_its_message(page: tuple[str, LiveServer]) -> None:
    dom, _ = page
    banner = re.search(r'<div id="banner" class="(\w+)">(.*?)</div></div>', dom, re.S)
    assert banner is not None and banner.group(1) == "warn"
    text = html.unescape(re.sub(r"<[^>]+>", "", banner.group(2)))
    assert text == "slip_inversion warning: bad or unmatched input dropped"
    assert re.search(r'id="understeer">understeer −?\d+\.\d\d deg<', dom)


def test_axes_are_plain_numbers_and_the_last_state_stays(page: tuple[str, LiveServer]) -> None:
    dom, _ = page
    labels = [html.unescape(x) for x in re.findall(r'<text class="tick"[^>]*>([^<]*)</text>', dom)]
    assert len(labels) > 60
    for label in labels:
        assert re.fullmatch(r"−?\d+(\.\d+)?", label), label  # no "e+", no "2.11e+3"
        assert not re.fullmatch(r"−0(\.0*)?", label), label  # never a negative zero
    assert "lap distance [m]" in dom and "Speed [km/h]" in dom
    # Data stopped STALE_S ago: the status says so and every plot still shows the last state.
    assert re.search(rf'<div id="status" class="stale">no data for {STALE_S:.0f} s — last state kept</div>', dom)
    points = dict(re.findall(r'<div class="plot" id="(p_\w+)" data-points="(\d+)">', dom))
    assert set(points) == {"p_speed", "p_delta", "p_track", "p_fz", "p_rh", "p_slip", "p_us", "p_yaw"}
    assert all(int(n) > 50 for n in points.values()), points


class _GoesAway(_Handler):
    """Answers ``data.json`` twice, then 503 (the live view's process has ended, as far as the page sees)."""

    served = 0

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        if self.path.startswith("/data.json"):
            type(self).served += 1
            if type(self).served > 2:
                self._send(b"gone\n", "text/plain", 503)
                return
        super().do_GET()


def test_the_last_state_stays_when_the_live_view_goes_away() -> None:
    require_chromium()
    state = LiveState()
    circle_drive(state, [2.2 * PERIOD])
    server = LiveServer(state, "127.0.0.1", 0, poll_ms=250)
    server.RequestHandlerClass = _GoesAway
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    try:
        dom = dump_dom(server.url, budget_ms=4000)
    finally:
        server.shutdown()
        server.server_close()
    dom = dom[: dom.index("<script")]
    assert _GoesAway.served > 3  # it kept asking
    assert re.search(r'data-updates="2"', dom)
    assert re.search(
        r'<div id="status" class="stale">no data for \d+ s \(live view not reachable\) — last state kept</div>', dom
    )
    points = dict(re.findall(r'<div class="plot" id="(p_\w+)" data-points="(\d+)">', dom))
    assert int(points["p_speed"]) > 50 and int(points["p_track"]) > 50
    assert len(re.findall(r'<tr class="lap', dom)) == 2


def test_screenshot_of_the_live_page(page: tuple[str, LiveServer], tmp_path: Path) -> None:
    _, server = page
    folder = os.environ.get("SUSPENSION_SCREENSHOT_DIR")
    out = Path(folder) if folder else tmp_path
    out.mkdir(parents=True, exist_ok=True)
    png = screenshot(server.url, out / "live.png", width=1400, height=1720, budget_ms=2000)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000


def _seconds(text: str) -> float:
    m, s = text.split(":")
    return 60 * int(m) + float(s)
