"""The live view without ROS: lap and key-number bookkeeping against a closed-form drive (a looped replay
starts new, frozen lap lists), the live delta to the best lap against the analytic one and pinned to
``report.delta.lap_time_at``, the diagnostics banner, the last state kept when data stops, the
loopback-only HTTP server, and the page in headless Chromium (it polls, plots every panel, shows the laps)."""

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
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from suspension_analysis.live.server import LiveServer, LiveViewError, check_loopback, live_config
from suspension_analysis.live.state import RUN_GAP_S, LapTrace, LiveConfig, LiveState
from suspension_analysis.report.browser import dump_dom
from suspension_analysis.report.delta import lap_time_at
from suspension_analysis.report.laps import Lap
from test.helpers.live_drives import PERIOD, RADIUS, RATE, SPEED, T0_NS, circle_drive, circle_laps, require_chromium
from test.helpers.paths import ROOT
from test.helpers.ros import node_env, requires_ros


def test_laps_and_key_numbers_per_lap_with_late_messages() -> None:
    st = LiveState(LiveConfig(plot_rate_hz=10.0))
    circle_drive(st, [2.5 * PERIOD + 1.0], late_s=0.3)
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


def test_a_jump_back_in_the_stamps_starts_a_new_run_with_its_own_frozen_laps() -> None:
    # A looped replay: the same 2.2 laps twice from the same stamps, then 1.3 laps; the end of each pass's
    # chassis and slip messages arrives 0.3 s after the next pass's first odometry.
    st = LiveState()
    circle_drive(st, [2.2 * PERIOD, 2.2 * PERIOD, 1.3 * PERIOD], late_s=0.3)
    snap = st.snapshot()
    assert [r["run"] for r in snap["runs"]] == [1, 2, 3]
    assert [len(r["laps"]) for r in snap["runs"]] == [2, 2, 1]
    for run in snap["runs"]:
        for i, lap in enumerate(run["laps"], start=1):
            assert lap["lap"] == i
            assert lap["time_s"] == pytest.approx(PERIOD, abs=2e-3)  # not a lap accumulated over the jump
            assert lap["length_m"] == pytest.approx(2 * math.pi * RADIUS, rel=1e-5)
            assert lap["fz_max_n"][0] == pytest.approx(3000.0 + 500.0 * i, rel=1e-3)
            # The late messages of a pass's third lap (-0.024 m) stayed in that pass, out of the next one.
            assert lap["ride_height_min_m"][3] == pytest.approx(-0.021 - 0.001 * i)
            assert lap["understeer_s"] == pytest.approx(5.0, abs=0.05)
    assert snap["laps"] == snap["runs"][-1]["laps"]
    cur = snap["current_lap"]
    assert (cur["run"], cur["lap"]) == (3, 2)
    assert cur["elapsed_s"] == pytest.approx(0.3 * PERIOD, abs=0.05)
    # The current lap's plots started again with the lap: lap distance from 0, lap time from 0.
    sp = snap["series"]["speed_mps"]
    assert sp["d"][0] <= SPEED * 0.1 and max(sp["d"]) == pytest.approx(0.3 * PERIOD * SPEED, abs=3.0)
    assert abs(sp["t"][0]) < 0.1 and sp["t"][-1] == pytest.approx(0.3 * PERIOD, abs=0.11)
    assert snap["best_lap"]["run"] == 1 and snap["best_lap"]["lap"] == 1  # equal laps: the first stays best


class _Recorder:
    """Records the ``on_*`` calls a drive makes, to replay them later with shifted stamps."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[Any, ...]]] = []

    def __getattr__(self, name: str) -> Any:
        return lambda *args: self.calls.append((name, args))


def test_two_interleaved_sources_keep_one_run_each() -> None:
    # Two streams on the same topics, one stamped 147 days before the other, message for message in turn
    # (a second replay on the same DDS domain): two runs, each with its own laps, not a run per switch.
    a, b = _Recorder(), _Recorder()
    circle_drive(a, [2.2 * PERIOD], late_s=0.3)  # type: ignore[arg-type]
    circle_drive(b, [2.2 * PERIOD], late_s=0.3)  # type: ignore[arg-type]
    st = LiveState()
    shift = -147 * 86400 * 10**9
    for (name, args), (name_b, args_b) in zip(a.calls, b.calls, strict=True):
        getattr(st, name)(*args)
        getattr(st, name_b)(args_b[0] + shift, *args_b[1:])
    snap = st.snapshot()
    assert [len(r["laps"]) for r in snap["runs"]] == [2, 2]
    for run in snap["runs"]:
        assert [lap["time_s"] for lap in run["laps"]] == pytest.approx([PERIOD, PERIOD], abs=2e-3)
        assert [lap["fz_max_n"][0] for lap in run["laps"]] == pytest.approx([3500.0, 4000.0], rel=1e-3)
    assert snap["current_run"] == 2  # the latest odometry was the second source's
    # A pause in the stamps longer than RUN_GAP_S starts a new run too (laps do not span it).
    st = LiveState()
    circle_drive(st, [1.5 * PERIOD])
    st.on_odometry(T0_NS + round((1.5 * PERIOD + RUN_GAP_S + 1.0) * 1e9), RADIUS, 0.0, SPEED, 0.0, SPEED)
    assert [r["run"] for r in st.snapshot()["runs"]] == [1, 2]


def test_heavy_lap_data_is_kept_only_for_recent_laps_and_the_best() -> None:
    st = LiveState()
    circle_drive(st, [2.2 * PERIOD] * 4)
    kept = [(r.number, lap.number) for r in st.runs for lap in r.laps if lap.series is not None]
    # The best lap, the last complete one and each run's current lap.
    assert kept == [(1, 1), (1, 3), (2, 3), (3, 3), (4, 2), (4, 3)], kept


def test_live_delta_to_the_best_lap_at_the_lap_distance() -> None:
    # Laps at 25, 24, 26 then 25 m/s: at lap distance d a lap at v behind the best at v_best by d/v - d/v_best.
    speeds = [25.0, 24.0, 26.0, 25.0]
    starts = circle_laps(speeds, 4)
    length = 2 * math.pi * RADIUS
    checked = 0
    st = LiveState()
    for lap, v, v_best in ((2, 24.0, 25.0), (4, 25.0, 26.0)):
        end = starts[lap - 1] + 0.75 * length / v
        st = LiveState()
        circle_drive(st, [end], lap_speeds=speeds)
        snap = st.snapshot()
        cur = snap["current_lap"]
        assert cur["lap"] == lap
        assert snap["best_lap"]["lap"] == (1 if lap == 2 else 3)
        d = cur["distance_m"]
        assert d == pytest.approx(0.75 * length, abs=2 * v / RATE)  # the last sample: within two steps
        assert cur["delta_s"] == pytest.approx(d / v - d / v_best, abs=2e-3)
        assert snap["latest"]["delta_s"] == cur["delta_s"]
        trace = snap["series"]["delta_s"]
        for dd, delta in zip(trace["d"], trace["v"], strict=True):
            assert delta == pytest.approx(dd / v - dd / v_best, abs=2e-3)
            checked += 1
    assert checked > 200
    # No best lap yet: no delta.
    st = LiveState()
    circle_drive(st, [0.5 * PERIOD])
    assert st.snapshot()["current_lap"]["delta_s"] is None


def test_lap_trace_is_report_delta_lap_time_at_sample_by_sample() -> None:
    # A lap with a varying speed, a stop and reversing blips in the distance (fused noise).
    rng = np.random.default_rng(7)
    n = 400
    t = 100.0 + np.cumsum(rng.uniform(0.015, 0.025, n))
    v = 30.0 + 15.0 * np.sin(np.linspace(0, 6, n))
    v[150:170] = 0.0
    d = np.cumsum(v * 0.02) + rng.normal(0.0, 0.05, n)
    start_s, end_s, length = t[0] - 0.01, t[-1] + 0.012, float(d[-1] + 0.3)
    lap = Lap(number=1, start_s=float(start_s), end_s=float(end_s), start_index=0, end_index=n, length_m=length)
    trace = LapTrace()
    trace.add(0.0, 0.0)  # the crossing that starts the lap
    for di, ti in zip(d, t, strict=True):
        trace.add(float(di), float(ti - start_s))
    trace.add(length, float(end_s - start_s))  # the crossing that ends it
    x = np.concatenate([np.linspace(d[0], length, 997), d[:50], [length]])
    expected = lap_time_at(d, t, lap, x)
    got = np.array([trace.time_at(float(xi)) for xi in x])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert math.isnan(trace.time_at(length + 0.1)) and math.isnan(trace.time_at(-0.1))
    assert trace.time_at(0.5 * d[0]) == pytest.approx(0.5 * d[0] / d[0] * (t[0] - start_s))  # from the start


def test_diagnostics_banner_lists_the_nodes_not_ok_worst_first() -> None:
    st = LiveState()
    assert st.snapshot()["banner"] == []
    st.on_diagnostics([("imu_gps_fusion", 0, "ok", {})])
    st.on_diagnostics([("slip_inversion", 1, "bad or unmatched input dropped", {"understeer_rad": "0.0125"})])
    st.on_diagnostics([("load_estimator", 2, "no odometry", {})])
    snap = st.snapshot()
    assert snap["banner"] == [
        {"name": "load_estimator", "level": 2, "message": "no odometry"},
        {"name": "slip_inversion", "level": 1, "message": "bad or unmatched input dropped"},
    ]
    assert snap["latest"]["understeer_rad"] == 0.0125
    # A node reporting OK again leaves the banner; an unreadable understeer keeps the last one.
    st.on_diagnostics(
        [("load_estimator", 0, "ok", {}), ("slip_inversion", 1, "still dropping", {"understeer_rad": "nan"})]
    )
    st.on_diagnostics([("imu_gps_fusion", 0, "ok", {"understeer_rad": "n/a"})])
    snap = st.snapshot()
    assert snap["banner"] == [{"name": "slip_inversion", "level": 1, "message": "still dropping"}]
    assert snap["latest"]["understeer_rad"] == 0.0125
    st.on_diagnostics([("slip_inversion", 0, "ok", {"understeer_rad": "-0.003"})])
    assert st.snapshot()["banner"] == [] and st.snapshot()["latest"]["understeer_rad"] == -0.003


def test_understeer_from_diagnostics_is_plotted_at_the_lap_distance() -> None:
    st = LiveState()
    circle_drive(st, [PERIOD + 4.0])
    st.on_diagnostics([("slip_inversion", 0, "ok", {"understeer_rad": "0.01"})])
    us = st.snapshot()["series"]["understeer_rad"]
    assert us["v"] == [0.01] and us["d"][0] == pytest.approx(4.0 * SPEED, abs=2 * SPEED / RATE)


def test_understeer_of_the_slip_message_is_plotted_at_its_stamp_and_wins_over_diagnostics() -> None:
    st = LiveState()
    circle_drive(st, [PERIOD + 4.0])
    st.on_diagnostics([("slip_inversion", 0, "ok", {"understeer_rad": "0.01"})])
    t_ns = T0_NS + round((PERIOD + 4.0) * 1e9)
    st.on_tyre_slip(t_ns, [0.02, -0.03, 0.015, 0.016], [0.0] * 4, [False] * 4, 0.004)
    st.on_tyre_slip(t_ns + 5_000_000, [0.02, -0.03, 0.015, 0.016], [0.0] * 4, [False] * 4, float("nan"))
    st.on_diagnostics([("slip_inversion", 0, "ok", {"understeer_rad": "0.05"})])  # ignored from now on
    snap = st.snapshot()
    us = snap["series"]["understeer_rad"]
    assert us["v"][-1] == 0.004 and 0.05 not in us["v"] and snap["latest"]["understeer_rad"] == 0.004
    assert us["d"][-1] == pytest.approx(4.0 * SPEED, abs=2 * SPEED / RATE)


def test_the_last_state_stays_and_ages_when_data_stops() -> None:
    now = [1000.0]
    st = LiveState(clock=lambda: now[0])
    assert st.snapshot()["data_age_s"] is None
    circle_drive(st, [1.2 * PERIOD])
    before = st.snapshot()
    now[0] += 42.0
    st.on_diagnostics([("slip_inversion", 0, "ok", {})])  # diagnostics keep coming: not data
    after = st.snapshot()
    assert before["data_age_s"] == 0.0 and after["data_age_s"] == 42.0
    for key in ("laps", "series", "track", "current_lap", "latest", "best_lap"):
        assert after[key] == before[key], key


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
    circle_drive(st, [2.2 * PERIOD])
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
    assert 'class="plot"' in page and "http://" not in page and "https://" not in page  # nothing from elsewhere


def test_page_polls_and_plots_in_headless_chromium(served: LiveServer) -> None:
    require_chromium()
    dom = dump_dom(served.url, budget_ms=2500)
    updates = int(re.search(r'data-updates="(\d+)"', dom).group(1))  # type: ignore[union-attr]
    assert updates >= 2  # polled more than once
    assert re.search(r'<div id="errors"></div>', dom), "the page reported a JavaScript error"
    points = {}
    for tag in re.findall(r'<div class="plot"[^>]*>', dom):
        name, n = re.search(r'id="(p_\w+)"', tag), re.search(r'data-points="(\d+)"', tag)
        assert name is not None and n is not None, tag
        points[name.group(1)] = int(n.group(1))
    assert set(points) == {"p_speed", "p_delta", "p_track", "p_fz", "p_rh", "p_slip", "p_us", "p_yaw"}
    # Every channel of the drive is drawn (the understeer comes with diagnostics, none here).
    assert all(p > 10 for k, p in points.items() if k != "p_us"), points
    assert points["p_us"] == 0
    lap = f"0:{PERIOD:06.3f}"
    assert f"last {lap}" in dom and f"best {lap}" in dom
    assert "lap 2 (" in dom  # key numbers of the latest complete lap


@requires_ros
def test_the_node_passes_diagnostics_and_their_understeer_to_the_state() -> None:
    # The live_view node in this process, a publisher beside it: a warning with an understeer_rad value
    # reaches the banner and the understeer, then the same node's OK clears the banner. The publisher
    # repeats on a timer until the state shows it (matching takes its time; other processes may share
    # the topic, hence a name of our own).
    import os

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.executors import SingleThreadedExecutor

    from suspension_analysis.live.server import make_node

    name = f"live_view_test_{os.getpid()}"
    state = LiveState()
    sent = {"level": DiagnosticStatus.WARN, "message": "bad or unmatched input dropped", "understeer": "0.0125"}
    owner = not rclpy.ok()
    if owner:
        rclpy.init()
    view = make_node(state)
    talker = rclpy.create_node(f"{name}_talker")
    pub = talker.create_publisher(DiagnosticArray, "/diagnostics", 50)

    def publish() -> None:
        status = DiagnosticStatus(name=name, level=sent["level"], message=sent["message"])
        status.values = [KeyValue(key="understeer_rad", value=sent["understeer"])]
        pub.publish(DiagnosticArray(status=[status]))

    timer = talker.create_timer(0.05, publish)
    executor = SingleThreadedExecutor()
    executor.add_node(view)
    executor.add_node(talker)

    def spin_until(predicate: Callable[[], bool]) -> bool:
        deadline = time.monotonic() + 20.0
        while not predicate() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return predicate()

    def mine() -> list[dict[str, Any]]:
        return [b for b in state.snapshot()["banner"] if b["name"] == name]

    try:
        assert spin_until(lambda: bool(mine()))
        assert mine() == [{"name": name, "level": 1, "message": "bad or unmatched input dropped"}]
        assert state.snapshot()["latest"]["understeer_rad"] == 0.0125
        sent.update(level=DiagnosticStatus.OK, message="ok", understeer="-0.004")
        assert spin_until(lambda: not mine())
        assert state.diagnostics[name] == {"level": 0, "message": "ok"}
    finally:
        timer.cancel()
        executor.shutdown(timeout_sec=1.0)
        talker.destroy_node()
        view.destroy_node()
        if owner:
            rclpy.try_shutdown()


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
