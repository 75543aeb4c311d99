"""``trackside --single-process``: the three analysis nodes in one process (one executor) on a small demo
bag publish the same topics as the separate-process graph, with the same numbers.

Tolerance: the nodes are deterministic functions of their inputs in stamp order, so a sample computed
from the same inputs is the same float in both runs (checked: at least 90 % of the samples bit for
bit). A sample can differ only where the live matching released it on wall time (``max_wait_s``,
``stream_timeout_s``: a partner message late on a loaded machine) or where slip_inversion inverted a
backlog in one vectorised call instead of the per-sample tracker; the first decays through the causal
filters, the second agrees to 1e-6 rad (test_tyre_tracking). Those are bounded by the resolution the
live-vs-offline check of the graph uses (test_trackside_graph: 0.3 m, 0.05 m/s, 50 N, 0.002 rad)."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from suspension_analysis.io import read_bag, read_session
from suspension_analysis.io.reader import read_raw
from suspension_analysis.report.demo import write_demo_bag
from suspension_analysis.trackside import ESTIMATORS_MODULE, build_parser, plan
from test.helpers.paths import ROOT
from test.helpers.ros import node_env, requires_ros

DURATION_S, IMU_HZ = 12.0, 100.0
PER_SAMPLE = ("/fusion/odometry", "/chassis/corner_loads", "/chassis/state", "/tyres/slip")
OUTPUTS = (*PER_SAMPLE, "/fusion/racing_line", "/diagnostics")
FLOORS = {
    ("/fusion/odometry", "pose.pose.position.x"): 0.3,
    ("/fusion/odometry", "pose.pose.position.y"): 0.3,
    ("/fusion/odometry", "twist.twist.linear.x"): 0.05,
    ("/chassis/corner_loads", "fz_n"): 50.0,
    ("/chassis/corner_loads", "fy_n"): 50.0,
    ("/tyres/slip", "slip_angle_rad"): 0.002,
}
"""(topic, field): the largest difference allowed on a sample (the module docstring)."""


def test_plan_runs_the_three_nodes_in_one_process_with_their_parameters(tmp_path: Path) -> None:
    ns = build_parser().parse_args(
        ["--single-process", "--set", "load_estimator.imu_rate_hz=1000.0", "--set", "slip_inversion.min_speed_mps=2.5",
         "--vehicle", str(ROOT / "config" / "vehicle_lmp1.yaml"), "--topic", "imu=/vectornav/imu"]
    )
    specs = plan(ns, params_dir=tmp_path)
    assert [s.name for s in specs] == ["estimators"]
    cmd = specs[0].command("python")
    assert cmd[:4] == ["python", "-m", ESTIMATORS_MODULE, "--ros-args"]
    files = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--params-file"]
    # each node's config file, then the per-node values (a later file overrides an earlier one)
    assert [Path(f).name for f in files] == [
        "imu_gps_fusion.yaml", "load_estimator.yaml", "slip_inversion.yaml", "estimators.params.yaml"
    ]
    doc = yaml.safe_load(Path(files[-1]).read_text())
    vehicle = str(ROOT / "config" / "vehicle_lmp1.yaml")
    assert doc == {
        "imu_gps_fusion": {"ros__parameters": {"vehicle_file": vehicle}},
        "load_estimator": {"ros__parameters": {"vehicle_file": vehicle, "imu_rate_hz": 1000.0}},
        "slip_inversion": {"ros__parameters": {"vehicle_file": vehicle, "min_speed_mps": 2.5}},
    }
    assert "-p" not in cmd  # a -p would reach all three nodes
    assert cmd[-2:] == ["-r", "/imu/data:=/vectornav/imu"]
    separate = plan(argparse.Namespace(**{**vars(ns), "single_process": False}))
    assert [s.name for s in separate] == ["imu_gps_fusion", "load_estimator", "slip_inversion"]


def run_trackside(bag: Path, record: Path, *extra: str) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "suspension_analysis.trackside", "--bag", str(bag), "--record", str(record),
           "--drain", "3", *extra]
    proc = subprocess.run(cmd, cwd=ROOT, env=node_env(), capture_output=True, text=True, timeout=180)
    return {"code": proc.returncode, "stderr": proc.stderr, "record": record}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("single")
    bag = write_demo_bag(root / "demo", DURATION_S, seed=5, imu_rate_hz=IMU_HZ)
    return {
        "bag": bag,
        "single": run_trackside(bag, root / "single", "--single-process"),
        "separate": run_trackside(bag, root / "separate"),
    }


@requires_ros
def test_single_process_graph_publishes_every_output(runs: dict[str, Any]) -> None:
    single = runs["single"]
    assert single["code"] == 0, single["stderr"][-3000:]
    assert "Traceback" not in single["stderr"], single["stderr"][-3000:]
    rec = read_bag(single["record"])
    assert set(rec.topics) == set(OUTPUTS)
    n_imu = len(read_session(runs["bag"]).imu)
    for topic in PER_SAMPLE:
        assert len(rec.topics[topic]) >= 0.95 * n_imu, (topic, len(rec.topics[topic]), n_imu)
    # each node still reports its own status (its name is the status name, a CDR string of the payload)
    diag = read_raw(single["record"], ["/diagnostics"]).payloads
    for name in ("imu_gps_fusion", "load_estimator", "slip_inversion"):
        assert sum(name.encode() + b"\x00" in raw for raw in diag) >= 0.7 * DURATION_S, name


@requires_ros
def test_single_process_numbers_equal_the_separate_processes(runs: dict[str, Any]) -> None:
    for key in ("single", "separate"):
        assert runs[key]["code"] == 0, (key, runs[key]["stderr"][-3000:])
    one, sep = read_bag(runs["single"]["record"]), read_bag(runs["separate"]["record"])
    for topic in PER_SAMPLE:
        a, b = one.topics[topic], sep.topics[topic]
        common, ia, ib = np.intersect1d(a.stamp_ns(), b.stamp_ns(), return_indices=True)
        assert common.size >= 0.99 * max(len(a), len(b)), (topic, common.size, len(a), len(b))
        same = np.ones(common.size, bool)
        for name, values in a.columns.items():
            x, y = np.asarray(values)[ia], np.asarray(b.columns[name])[ib]
            if x.dtype.kind != "f":
                continue
            eq = (x == y) | (np.isnan(x) & np.isnan(y))
            same &= eq.reshape(common.size, -1).all(axis=1)
            floor = FLOORS.get((topic, name))
            if floor is not None:
                np.testing.assert_allclose(x, y, rtol=0, atol=floor, equal_nan=True, err_msg=f"{topic} {name}")
        assert same.mean() >= 0.9, (topic, f"{same.mean():.3f} of the samples bit-identical")
