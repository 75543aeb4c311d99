"""The live view without ROS: lap and key-number bookkeeping against a closed-form drive, the loopback-only
HTTP server, and the page in headless Chromium (it polls, plots every panel and shows the laps)."""

from __future__ import annotations

import json
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Iterator

import pytest

from suspension_analysis.live.server import LiveServer, LiveViewError, check_loopback, live_config
from suspension_analysis.live.state import LiveConfig, LiveState
from suspension_analysis.report.browser import dump_dom, find_chromium
from test.helpers.paths import ROOT
from test.helpers.ros import node_env, requires_ros

RADIUS, SPEED, RATE = 100.0, 25.0, 50.0
PERIOD = 2 * math.pi * RADIUS / SPEED  # 25.13 s
T0_NS = 1_767_261_600_000_000_000


def drive(state: LiveState, duration_s: float, late_s: float = 0.0) -> None:
    """A counter-clockwise circle at constant speed, flying start at angle 0. Corner loads peak at
    3000 + 500 * lap number on front left; the chassis and slip messages arrive ``late_s`` after the
    odometry of the same stamp (as the real graph's later stages do)."""
    n = int(duration_s * RATE)
    pending: list[tuple[float, int, int]] = []
    for k in range(n):  # one message set per sample, as the node callbacks deliver them
        t = k / RATE
        th = SPEED / RADIUS * t
        ns = T0_NS + round(t * 1e9)
        state.on_odometry(
            ns,
            RADIUS * math.cos(th),
            RADIUS * math.sin(th),
            SPEED,
            -SPEED * math.sin(th),
            SPEED * math.cos(th),
        )
        pending.append((t, ns, int(t // PERIOD) + 1))
        while pending and pending[0][0] <= t - late_s:
            tp, nsp, lap = pending.pop(0)
            bump = 500.0 * lap * math.exp(-((((tp % PERIOD) - 10.0) / 0.2) ** 2))
            state.on_corner_loads(nsp, [3000.0 + bump, 3100.0, 2900.0, 3000.0])
            balance = 1 if (tp % PERIOD) < 5.0 else 0  # understeer for the first 5 s of each lap
            state.on_chassis_state(
                nsp, 100.0, balance, [-0.010, -0.011, -0.020, -0.021 - 0.001 * lap], 0.0, SPEED**2 / RADIUS
            )
            state.on_tyre_slip(
                nsp,
                [0.02, -0.03, 0.015, 0.016],
                [0.01, 0.0, -0.05, 0.0],
                [False, False, False, (tp % PERIOD) < 2.0],
            )


def test_laps_and_key_numbers_per_lap_with_late_messages() -> None:
    st = LiveState(LiveConfig(plot_rate_hz=10.0))
    drive(st, 2.5 * PERIOD + 1.0, late_s=0.3)
    snap = st.snapshot()
    laps = snap["laps"]
    assert len(laps) == 2
    for i, lap in enumerate(laps, start=1):
        assert lap["lap"] == i
        assert lap["time_s"] == pytest.approx(PERIOD, abs=2e-3)  # crossing interpolated on a 0.5 m step
        assert lap["fz_max_n"][0] == pytest.approx(3000.0 + 500.0 * i, rel=1e-3)  # each lap its own peak
        assert lap["fz_max_n"][1:] == [3100.0, 2900.0, 3000.0]
        assert lap["ride_height_min_m"][3] == pytest.approx(-0.021 - 0.001 * i)
        assert lap["understeer_s"] == pytest.approx(5.0, abs=0.05)
        assert lap["oversteer_s"] == 0.0
        assert lap["slip_angle_peak_rad"] == pytest.approx([0.02, 0.03, 0.015, 0.016])
        assert lap["slip_ratio_peak"] == pytest.approx([0.01, 0.0, 0.05, 0.0])
        assert lap["saturated_s"][3] == pytest.approx(2.0, abs=0.05) and lap["saturated_s"][0] == 0.0
    assert snap["current_lap"]["lap"] == 3
    # Series decimated to 10 Hz over the window; the counts are every message.
    assert snap["counts"]["/fusion/odometry"] == int((2.5 * PERIOD + 1.0) * RATE)
    t = snap["series"]["speed_mps"]["t"]
    assert all(0.099 < b - a < 0.101 for a, b in zip(t[:-1], t[1:], strict=False))
    json.dumps(snap, allow_nan=False)  # JSON-ready: no NaN


def test_only_loopback_addresses_are_served() -> None:
    assert check_loopback("127.0.0.1") == "127.0.0.1"
    assert check_loopback("localhost") == "127.0.0.1"
    for host in ("0.0.0.0", "192.168.1.10", "::", "example.org"):
        with pytest.raises(LiveViewError, match="loopback"):
            LiveServer(LiveState(), host, 0)
    with pytest.raises(LiveViewError, match="unknown key"):
        live_config({"windw_s": 10})


@pytest.fixture
def served() -> Iterator[LiveServer]:
    st = LiveState()
    drive(st, 2.2 * PERIOD)
    server = LiveServer(st, "127.0.0.1", 0, poll_ms=300)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()


def test_http_endpoints(served: LiveServer) -> None:
    assert served.server_address[0] == "127.0.0.1"
    with urllib.request.urlopen(served.url + "data.json", timeout=5) as r:  # noqa: S310 - loopback URL
        data = json.loads(r.read())
    assert len(data["laps"]) == 2 and data["track"]["position"] is not None
    with urllib.request.urlopen(served.url, timeout=5) as r:  # noqa: S310
        page = r.read().decode()
    assert "<canvas" in page and "http://" not in page and "https://" not in page  # nothing from elsewhere


@pytest.mark.skipif(find_chromium() is None, reason="chromium not installed (needed for the browser test)")
def test_page_polls_and_plots_in_headless_chromium(served: LiveServer) -> None:
    dom = dump_dom(served.url, budget_ms=2500)
    updates = int(re.search(r'data-updates="(\d+)"', dom).group(1))  # type: ignore[union-attr]
    assert updates >= 2  # polled more than once
    assert re.search(r'<div id="errors"></div>', dom), "the page reported a JavaScript error"
    points = {}
    for tag in re.findall(r"<canvas[^>]*>", dom):
        name, n = re.search(r'id="(c_\w+)"', tag), re.search(r'data-points="(\d+)"', tag)
        assert name is not None and n is not None, tag
        points[name.group(1)] = int(n.group(1))
    assert set(points) == {"c_speed", "c_track", "c_fz", "c_rh", "c_slip", "c_yaw"}
    assert all(p > 10 for p in points.values()), points
    assert (
        f"last {PERIOD:.3f} s" in dom
        or f"last {PERIOD - 0.001:.3f} s" in dom
        or f"last {PERIOD + 0.001:.3f} s" in dom
    )
    assert "lap 2 (" in dom  # key numbers of the latest complete lap


@requires_ros
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_live_view_ends_within_a_second_on_a_signal(sig: signal.Signals) -> None:
    with socket.socket() as probe:  # a free loopback port
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "suspension_analysis.live.server", "--port", str(port)],
        cwd=ROOT,
        env=node_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().startswith("live view on http://127.0.0.1:")
        time.sleep(0.5)  # serving and spinning
        assert proc.poll() is None
        sent = time.monotonic()
        proc.send_signal(sig)
        code = proc.wait(timeout=5.0)
        elapsed = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
        _, err = proc.communicate(timeout=5.0)
    assert code == 0 and elapsed < 1.0, (code, elapsed, err[-2000:])
    assert "Traceback" not in err, err[-2000:]
