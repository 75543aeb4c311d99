"""The live graph through the ``trackside`` runner, fed by ``bag_replay`` over loopback: every output topic
at its expected rate (recorded by ``bag_record``), the live view serving them, and the recorded results
against ``bag_to_report`` on the same bag (the live filters vs the offline smoother, within the offline
causal path's distance to it: that path runs the live filters), on a demo bag that
never stands still (model-mean potentiometer offsets) and on the bundled sample bag (standstill offsets)."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path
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


SAMPLE_BAG = ROOT / "bags" / "sample_lmp1" / "bag"
SAMPLE_RATE = 4.0
"""Replay speed of the sample bag (187 s at 50 Hz): the nodes match by stamp, so the results do not
depend on it while they keep up."""


def run_graph(bag: Path, root: Path, rate: float = 1.0, live_view: bool = False) -> dict[str, Any]:
    """Replay ``bag`` through the trackside graph, recording the outputs (and polling the live view)."""
    record = root / "recorded"
    port = free_port()
    cmd = [sys.executable, "-m", "suspension_analysis.trackside", "--bag", str(bag), "--record", str(record)]
    cmd += ["--rate", str(rate), "--drain", "3"]
    if live_view:
        cmd += ["--live-view", "--port", str(port)]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=node_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    live: dict[str, Any] = {}
    stamps = read_session(bag).imu.stamp_ns
    deadline = time.monotonic() + 90.0 + 1.5e-9 * float(stamps[-1] - stamps[0]) / rate
    kept: dict[str, Any] = {}  # the live view after the graph stopped
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            snap = None
            if live_view:
                try:
                    snap = get_json(f"http://127.0.0.1:{port}/data.json")
                except OSError:
                    snap = None
            if snap is not None:
                live = snap
                if (record / "metadata.yaml").is_file():  # the replay ended and the recorder closed its bag
                    kept = {"snapshot": snap, "alive": proc.poll() is None}
                    t_sig = time.monotonic()
                    proc.send_signal(signal.SIGINT)
                    proc.wait(timeout=30)
                    kept["stop_s"] = time.monotonic() - t_sig
                    break
            time.sleep(0.5)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            out, err = proc.communicate()
    return {"bag": bag, "record": record, "code": proc.returncode, "stderr": err, "live": live, "kept": kept}


@pytest.fixture(scope="module")
def graph_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("graph")
    bag = write_demo_bag(root / "demo", DURATION_S, seed=5, imu_rate_hz=IMU_HZ)
    return run_graph(bag, root, live_view=True)


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return run_graph(SAMPLE_BAG, tmp_path_factory.mktemp("sample"), rate=SAMPLE_RATE)


def test_runner_stops_cleanly_after_the_replay(graph_run: dict[str, Any]) -> None:
    assert graph_run["code"] == 0, graph_run["stderr"][-3000:]
    assert "Traceback" not in graph_run["stderr"], graph_run["stderr"][-3000:]
    assert (graph_run["record"] / "metadata.yaml").is_file()  # the recorder closed its bag


def test_live_view_keeps_the_last_state_after_the_replay(graph_run: dict[str, Any]) -> None:
    kept = graph_run["kept"]
    assert kept, ("the live view did not answer after the recorder closed its bag", graph_run["stderr"][-2000:])
    assert kept["alive"], "the runner exited with the replay although the live view was on"
    assert "replay finished" in graph_run["stderr"]
    snap = kept["snapshot"]
    assert snap["counts"]["/tyres/slip"] >= 0.9 * DURATION_S * IMU_HZ  # the session's state, not an empty page
    assert snap["track"]["position"] is not None
    assert kept["stop_s"] < 5.0, kept  # Ctrl-C ends it (the live view stops within its own 1 s)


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


@dataclass
class Agreement:
    """Per quantity: RMS(live - offline smoothed), RMS(live - offline causal) and the tolerance."""

    err: dict[str, float]
    err_causal: dict[str, float]
    spread: dict[str, float]
    tol: dict[str, float]
    offset_source: str

    def failures(self, prefix: tuple[str, ...]) -> list[str]:
        return [
            f"{k}: live-offline {self.err[k]:.4g} > {self.tol[k]:.4g} (live-causal {self.err_causal[k]:.4g})"
            for k in self.err
            if k.startswith(prefix) and not self.err[k] <= self.tol[k]
        ]


_AGREEMENT: dict[Path, Agreement] = {}


def agreement(run: dict[str, Any]) -> Agreement:
    """The recorded live results against ``bag_to_report``'s (smoothed and causal) on the same bag.

    Tolerance per quantity: 3 x RMS(offline causal - offline smoothed) on the same bag, with a floor at
    the resolution that matters to the engineer (GPS-limited position, load cell class, slip gauge)."""
    bag = run["bag"]
    if bag in _AGREEMENT:
        return _AGREEMENT[bag]
    assert run["code"] == 0, run["stderr"][-3000:]
    session = read_session(bag)
    models = load_models(None, None)
    smooth = analyse_session(session, bag, *models, smooth=True)
    causal = analyse_session(session, bag, *models, smooth=False)
    rec = read_bag(run["record"])
    def offline(a: Any, name: str, stamps_ns: np.ndarray) -> np.ndarray:
        # Each table on its own rows: the causal one starts where the live fusion does (first fix).
        return np.interp((stamps_ns - a.t0_ns) * 1e-9, a.columns["t_s"], a.columns[name])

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
    out = Agreement({}, {}, {}, {}, str(causal.result.summary["potentiometer_offset_source"]))
    for label, live, name, stamps, floor in checks:
        ref, ref_causal = offline(smooth, name, stamps), offline(causal, name, stamps)
        out.spread[label] = rms(ref_causal - ref)
        out.tol[label] = max(3.0 * out.spread[label], floor)
        out.err[label] = rms(live - ref)
        out.err_causal[label] = rms(live - ref_causal)
    assert out.offset_source == smooth.result.summary["potentiometer_offset_source"]
    _AGREEMENT[bag] = out
    return out


@pytest.mark.parametrize(
    ("run", "offsets"), [("graph_run", "aero_fit"), ("sample_run", "window")], ids=["no_standstill", "sample"]
)
def test_live_results_agree_with_bag_to_report_within_causal_vs_smoother(
    run: str, offsets: str, request: pytest.FixtureRequest
) -> None:
    """Corner loads and slip angles: the live nodes against the offline door, on a bag that never stands
    still (offsets fitted jointly with the aero coefficients) and on one that starts parked (standstill offsets)."""
    a = agreement(request.getfixturevalue(run))
    assert a.offset_source == offsets
    failures = a.failures(("fz_", "slip_"))
    assert not failures, "; ".join(failures)
    # Closer still to the offline causal path, which runs the live filters (fusion, chassis) and offset
    # rule: what is left comes from the inputs (the raw IMU where the offline pipeline takes the fusion's
    # bias-corrected one; the odometry's DDS delivery order). Without a standstill the running joint fit
    # of offsets and aero turns those input differences into offset differences too: 26-89 N seen against
    # a causal-vs-smoothed spread of 660-1100 N on the demo bag, 3 N against 110-140 N on the sample bag.
    for c in ("fl", "fr", "rl", "rr"):
        k = f"fz_{c}_n"
        assert a.err_causal[k] <= max(0.25 * a.spread[k], 50.0), (k, a.err_causal[k], a.spread[k])


@pytest.mark.parametrize("run", ["graph_run", "sample_run"], ids=["no_standstill", "sample"])
def test_live_fusion_agrees_with_bag_to_report_within_causal_vs_smoother(
    run: str, request: pytest.FixtureRequest
) -> None:
    """Position and speed of the live fusion against the offline door on the same bag."""
    a = agreement(request.getfixturevalue(run))
    failures = a.failures(("x_", "y_", "speed_"))
    assert not failures, "; ".join(failures)
    # The offline causal path is the live filter (fuse_session(smooth=False), GPS taken at its stamp):
    # what is left is the delivery over DDS, where the GPS messages reach the node an IMU period or so
    # after their stamp, so the states published meanwhile predict without them (replay_causal with a
    # 12 ms arrival delay gives the same difference). Well inside the tolerance.
    for k in ("x_m", "y_m", "speed_mps"):
        assert a.err_causal[k] <= a.tol[k] / 3.0, " ".join(
            f"{q}: {a.err[q]:.4f} {a.err_causal[q]:.4f} {a.tol[q]:.4f}" for q in ("x_m", "y_m", "speed_mps")
        )
