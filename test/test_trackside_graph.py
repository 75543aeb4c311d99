"""The live graph through the ``trackside`` runner, fed by ``bag_replay`` over loopback: every output topic
at its expected rate (recorded by ``bag_record``), the live view serving them, and the recorded results
against ``bag_to_report`` on the same bag (causal live filter vs offline smoother)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.request
from typing import Any

import numpy as np
import pytest

from suspension_analysis.io import read_bag, read_session
from suspension_analysis.report.analysis import analyse_session
from suspension_analysis.report.demo import write_demo_bag
from suspension_analysis.report.models import load_models
from test.helpers.paths import ROOT
from test.helpers.ros import node_env, requires_ros

DURATION_S, IMU_HZ = 12.0, 100.0
PER_SAMPLE = ("/fusion/odometry", "/chassis/corner_loads", "/chassis/state", "/tyres/slip")
OUTPUTS = (*PER_SAMPLE, "/fusion/racing_line", "/diagnostics")

pytestmark = requires_ros


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def get_json(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=2) as r:  # noqa: S310 - loopback URL
        return json.loads(r.read())


@pytest.fixture(scope="module")
def graph_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("graph")
    bag = write_demo_bag(root / "demo", DURATION_S, seed=5, imu_rate_hz=IMU_HZ)
    record = root / "recorded"
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "suspension_analysis.trackside",
            "--bag",
            str(bag),
            "--record",
            str(record),
            "--live-view",
            "--port",
            str(port),
            "--drain",
            "3",
        ],
        cwd=ROOT,
        env=node_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    live: dict[str, Any] = {}
    deadline = time.monotonic() + 90.0
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            try:
                snap = get_json(f"http://127.0.0.1:{port}/data.json")
            except OSError:
                snap = None
            if snap is not None:
                live = snap
            time.sleep(0.5)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            out, err = proc.communicate()
    return {"bag": bag, "record": record, "code": proc.returncode, "stderr": err, "live": live}


def test_runner_stops_cleanly_after_the_replay(graph_run: dict[str, Any]) -> None:
    assert graph_run["code"] == 0, graph_run["stderr"][-3000:]
    assert "Traceback" not in graph_run["stderr"], graph_run["stderr"][-3000:]
    assert (graph_run["record"] / "metadata.yaml").is_file()  # the recorder closed its bag


def test_every_output_topic_at_its_expected_rate(graph_run: dict[str, Any]) -> None:
    rec = read_bag(graph_run["record"])
    assert set(rec.topics) == set(OUTPUTS)
    n_imu = len(read_session(graph_run["bag"]).imu)
    for topic in PER_SAMPLE:
        data = rec.topics[topic]
        # One message per IMU sample (the fusion may skip the first samples before the first fix) ...
        assert len(data) >= 0.95 * n_imu, (topic, len(data), n_imu)
        stamps = data.stamp_ns()
        assert np.median(np.diff(stamps)) == pytest.approx(1e9 / IMU_HZ, rel=1e-3)
        # ... received in real time over loopback: the receive-time rate is the IMU rate.
        recv = data.log_time_ns
        rate = (len(data) - 1) / ((recv[-1] - recv[0]) * 1e-9)
        assert rate == pytest.approx(IMU_HZ, rel=0.15), (topic, rate)
    assert len(rec.topics["/fusion/racing_line"]) >= 0.7 * DURATION_S  # 1 Hz
    diag = rec.topics["/diagnostics"]
    assert len(diag) >= 0.7 * DURATION_S * 3  # three nodes, 1 Hz each


def test_live_view_showed_every_topic(graph_run: dict[str, Any]) -> None:
    live = graph_run["live"]
    assert live, "the live view never answered on 127.0.0.1"
    for topic in OUTPUTS:
        assert live["counts"][topic] > 0, topic
    assert live["counts"]["/fusion/odometry"] >= 0.9 * DURATION_S * IMU_HZ
    assert live["track"]["position"] is not None and len(live["series"]["fz_n"]["t"]) > 10


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(np.square(x))))


@pytest.mark.xfail(
    strict=True,
    reason="the live nodes differ from the offline door by far more than causal vs "
    "smoother: this demo bag Fz ~1250-1400 N RMS, speed 0.1 m/s, y 1.4 m; the sample bag (with a "
    "standstill) Fz 400-500 N against 1 N causal-vs-smoothed. Fz: the potentiometer loads' rate terms "
    "(damping, unsprung inertia) come from a causal 15 Hz differentiator live and a 7-sample "
    "Savitzky-Golay fit offline (they correlate only 0.4-0.66 here), and without a standstill the live "
    "offsets are the model-mean ones of the samples so far (the offline's of the whole session: "
    "+-450 N early on); remove this marker once consistent",
)
def test_live_results_agree_with_bag_to_report_within_causal_vs_smoother(graph_run: dict[str, Any]) -> None:
    """Tolerance per quantity: 3 x RMS(offline causal - offline smoothed) on the same bag, with a floor at the
    resolution that matters to the engineer (GPS-limited position, load cell class, slip gauge)."""
    bag = graph_run["bag"]
    session = read_session(bag)
    models = load_models(None, None)
    smooth = analyse_session(session, bag, *models, smooth=True)
    causal = analyse_session(session, bag, *models, smooth=False)
    rec = read_bag(graph_run["record"])
    t_off = smooth.columns["t_s"]

    def offline(a: Any, name: str, stamps_ns: np.ndarray) -> np.ndarray:
        return np.interp((stamps_ns - smooth.t0_ns) * 1e-9, t_off, a.columns[name])

    checks: list[tuple[str, np.ndarray, str, np.ndarray, float]] = []
    odo = rec.topics["/fusion/odometry"]
    s = odo.stamp_ns()
    v = np.linalg.norm(np.stack([odo.columns[f"twist.twist.linear.{a}"] for a in "xyz"], axis=1), axis=1)
    checks += [
        ("x_m", odo.columns["pose.pose.position.x"], "x_m", s, 0.3),
        ("y_m", odo.columns["pose.pose.position.y"], "y_m", s, 0.3),
        ("speed_mps", v, "speed_mps", s, 0.05),
    ]
    loads = rec.topics["/chassis/corner_loads"]
    for i, c in enumerate(("fl", "fr", "rl", "rr")):
        checks.append((f"fz_{c}_n", loads.columns["fz_n"][:, i], f"fz_{c}_n", loads.stamp_ns(), 50.0))
    slip = rec.topics["/tyres/slip"]
    for i, c in enumerate(("fl", "fr", "rl", "rr")):
        checks.append(
            (
                f"slip_angle_{c}_rad",
                slip.columns["slip_angle_rad"][:, i],
                f"slip_angle_{c}_rad",
                slip.stamp_ns(),
                0.002,
            )
        )
    failures = []
    for label, live, name, stamps, floor in checks:
        ref = offline(smooth, name, stamps)
        tol = max(3.0 * rms(offline(causal, name, stamps) - ref), floor)
        err = rms(live - ref)
        if not err <= tol:
            failures.append(f"{label}: live-offline {err:.4g} > {tol:.4g}")
    assert not failures, "; ".join(failures)
