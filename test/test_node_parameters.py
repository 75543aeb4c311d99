"""The optional-parameter rule and the vehicle resolution of the three estimator nodes, with their
``config/<node>.yaml`` as the README starts them: the same vehicle and lever arms in every node, every
key of the parameter files commented with its unit."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from suspension_analysis.chassis.vehicle import default_vehicle_path, load_vehicle, resolve_vehicle
from suspension_analysis.trackside import GRAPH_NODES, loopback_env

ROOT = Path(__file__).resolve().parents[1]
requires_ros = pytest.mark.skipif(
    not all(importlib.util.find_spec(m) for m in ("rclpy", "suspension_analysis_msgs")),
    reason="rclpy / suspension_analysis_msgs not installed (run scripts/setup.sh)",
)

OVERRIDES = {
    "imu_gps_fusion": ("gps_lever_arm_m", "gps_latency_s"),
    "load_estimator": (),
    "slip_inversion": ("tir_front", "tir_rear"),
}
"""What each node takes from the vehicle file as an optional parameter (the node modules' VEHICLE_OVERRIDES)."""


def readme_commands() -> dict[str, list[str]]:
    """node -> the ``--ros-args ...`` of the README's ``ros2 run suspension_analysis <node>`` line that starts it
    with a parameters file (the graph's commands; other lines show remaps on top of the same defaults)."""
    out = {}
    for line in (ROOT / "README.md").read_text(encoding="utf-8").splitlines():
        m = re.match(r"\s*ros2 run suspension_analysis (\w+) (--ros-args .*--params-file .*)$", line)
        if m and m.group(1) in GRAPH_NODES:
            assert m.group(1) not in out, f"two README commands start {m.group(1)} with a parameters file"
            out[m.group(1)] = m.group(2).split()
    return out


def params_of(name: str) -> dict[str, Any]:
    data = yaml.safe_load((ROOT / "config" / f"{name}.yaml").read_text(encoding="utf-8"))
    assert set(data) == {name} and set(data[name]) == {"ros__parameters"}
    return dict(data[name]["ros__parameters"])


def test_readme_starts_every_node_with_its_config() -> None:
    cmds = readme_commands()
    assert set(cmds) == set(GRAPH_NODES)
    for name, args in cmds.items():
        assert args == ["--ros-args", "--params-file", f"config/{name}.yaml"]


def test_config_files_resolve_one_vehicle_and_its_lever_arms() -> None:
    """Pure: the resolution function on what each parameter file sets."""
    setups = {}
    for name in GRAPH_NODES:
        params = params_of(name)
        setups[name] = resolve_vehicle(params.get("vehicle_file"), **{k: params.get(k) for k in OVERRIDES[name]})
    bundled = load_vehicle()
    for setup in setups.values():
        assert setup.vehicle.source == default_vehicle_path().resolve()
        assert setup.gps_lever_arm_m == tuple(bundled.geometry.gps_lever_arm_m)
        assert setup.imu_lever_arm_m == tuple(bundled.geometry.imu_lever_arm_m)
        assert setup.gps_latency_s == bundled.sensors.gps_latency_s
        assert (setup.tir_front, setup.tir_rear) == bundled.tyres.tir_files


@pytest.mark.parametrize("name", GRAPH_NODES)
def test_every_config_key_is_commented_with_a_unit_or_its_default(name: str) -> None:
    """Each set key has a comment; each optional one is a commented-out ``# key: value  # ..., unset = ...``
    line naming its default, and none is set (no sentinel values)."""
    lines = (ROOT / "config" / f"{name}.yaml").read_text(encoding="utf-8").splitlines()
    body = lines[lines.index("  ros__parameters:") + 1 :]
    keys = [ln for ln in body if re.match(r"    \w+:", ln)]
    assert keys and all("#" in ln.split(":", 1)[1] for ln in keys)
    optional = [ln for ln in body if re.match(r"    # \w+: ", ln)]
    named = {re.match(r"    # (\w+):", ln).group(1) for ln in optional}  # type: ignore[union-attr]
    assert {"vehicle_file", *OVERRIDES[name]} <= named
    assert all("unset = " in ln for ln in optional)
    assert not named & set(params_of(name))


_PROBE = """
import json, sys
import rclpy
rclpy.init(args=sys.argv[1:])
from suspension_analysis.nodes.imu_gps_fusion import ImuGpsFusion
from suspension_analysis.nodes.load_estimator import LoadEstimator
from suspension_analysis.nodes.slip_inversion import SlipInversion
from suspension_analysis.nodes import imu_gps_fusion, load_estimator, slip_inversion
out = {}
for mod, cls in ((imu_gps_fusion, ImuGpsFusion), (load_estimator, LoadEstimator), (slip_inversion, SlipInversion)):
    node = cls()
    s = node.vehicle_setup
    out[node.get_name()] = {
        "source": str(s.vehicle.source), "gps": list(s.gps_lever_arm_m), "imu": list(s.imu_lever_arm_m),
        "latency": s.gps_latency_s, "tir": [str(s.tir_front), str(s.tir_rear)],
        "overrides": list(mod.VEHICLE_OVERRIDES),
        "fusion_gps": list(node.fusion.config.gps_lever_arm_m) if hasattr(node, "fusion") else None,
        "fusion_latency": node.fusion.config.gps_latency_s if hasattr(node, "fusion") else None,
    }
    node.destroy_node()
rclpy.shutdown()
print(json.dumps(out))
"""


def _probe(*ros_args: str) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE, *ros_args], cwd=ROOT, env=loopback_env(), capture_output=True, text=True,
        timeout=120, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


@requires_ros
def test_nodes_started_as_the_readme_shows_use_one_vehicle(tmp_path: Path) -> None:
    """The three nodes, built with the README's parameter files, resolve the bundled vehicle and its lever
    arms; ``vehicle_file`` and an explicit override given on top reach them the same way."""
    args = [a for cmd in readme_commands().values() for a in cmd[1:]]
    got = _probe("--ros-args", *args)
    bundled = load_vehicle()
    assert set(got) == set(GRAPH_NODES)
    for name, g in got.items():
        assert g["overrides"] == list(OVERRIDES[name])
        assert Path(g["source"]) == default_vehicle_path().resolve()
        assert g["gps"] == list(bundled.geometry.gps_lever_arm_m)
        assert g["imu"] == list(bundled.geometry.imu_lever_arm_m)
        assert g["tir"] == [str(p) for p in bundled.tyres.tir_files]
    assert got["imu_gps_fusion"]["fusion_gps"] == list(bundled.geometry.gps_lever_arm_m)
    assert got["imu_gps_fusion"]["fusion_latency"] == bundled.sensors.gps_latency_s
    # another car for every node, and an explicit lever arm for the fusion
    data = yaml.safe_load(default_vehicle_path().read_text(encoding="utf-8"))
    data["geometry"]["gps_lever_arm_m"] = [0.3, 0.1, 0.8]
    folder = default_vehicle_path().parent
    data["tyres"]["tir_file"] = {k: str(folder / v) for k, v in data["tyres"]["tir_file"].items()}
    car = tmp_path / "car.yaml"
    car.write_text(yaml.safe_dump(data), encoding="utf-8")
    got = _probe("--ros-args", *args, "-p", f"vehicle_file:={car}")
    assert {g["source"] for g in got.values()} == {str(car)}
    assert all(g["gps"] == [0.3, 0.1, 0.8] for g in got.values())
    got = _probe("--ros-args", *args, "-p", "gps_lever_arm_m:=[0.0, 0.0, 0.0]", "-p", "gps_latency_s:=0.1")
    assert got["imu_gps_fusion"]["fusion_gps"] == [0.0, 0.0, 0.0] and got["imu_gps_fusion"]["fusion_latency"] == 0.1


@requires_ros
def test_a_bad_override_stops_the_node_with_one_line() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "suspension_analysis.nodes.imu_gps_fusion",
         "--ros-args", "-p", "gps_lever_arm_m:=[0.0]"],
        cwd=ROOT, env=loopback_env(), capture_output=True, text=True, timeout=120, check=False,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "gps_lever_arm_m" in lines[0], proc.stderr
