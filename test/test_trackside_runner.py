"""The ``trackside`` runner and ``launch/trackside.launch.py``: the same graph, parameters from config/,
clean Ctrl-C shutdown, one-line errors. The launch file is read with stand-ins for ``launch``/``launch_ros``
(not installed here) that record what it asks for."""

from __future__ import annotations

import importlib.util
import re
import signal
import subprocess
import sys
import time
import types
from pathlib import Path
from typing import Any

import pytest
import yaml

from suspension_analysis.trackside import (
    GRAPH_NODES,
    OUTPUT_TOPICS,
    build_parser,
    known_parameters,
    plan,
    ready_files,
)
from test.helpers.paths import ROOT
from test.helpers.ros import node_env, requires_ros

CONTRACT_OUTPUTS = {
    "/fusion/odometry",
    "/fusion/racing_line",
    "/chassis/corner_loads",
    "/chassis/state",
    "/tyres/slip",
    "/diagnostics",
}


def run(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "suspension_analysis.trackside", *args],
        cwd=ROOT,
        env=node_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_plan_starts_the_graph_with_config_parameters(tmp_path: Path) -> None:
    ns = build_parser().parse_args(
        [
            "--bag",
            str(tmp_path / "b"),
            "--record",
            str(tmp_path / "r"),
            "--live-view",
            "--set",
            "slip_inversion.min_speed_mps=3.0",
        ]
    )
    specs = {s.name: s for s in plan(ns)}
    assert set(specs) == {*GRAPH_NODES, "bag_replay", "bag_record", "live_view"}
    for name in GRAPH_NODES:
        params_file = specs[name].params_file
        assert params_file == ROOT / "config" / f"{name}.yaml" and params_file.is_file()
        cmd = specs[name].command()
        assert cmd[1:3] == ["-m", f"suspension_analysis.nodes.{name}"] and "--params-file" in cmd
    assert specs["slip_inversion"].params["min_speed_mps"] == "3.0"
    assert set(OUTPUT_TOPICS) == CONTRACT_OUTPUTS
    assert "/fusion/odometry" in specs["bag_record"].params["topics"]
    order = [s.name for s in plan(ns)]
    assert order[0] == "bag_record" and order[-1] == "bag_replay"  # recorder first, replay last
    # The replay waits for every reader of each output: the graph nodes, the recorder and the live view
    # (counting the live view's reader as the recorder's lost the first 2.5 s of /tyres/slip in CI).
    waits = dict(e.split(":") for e in yaml.safe_load(specs["bag_replay"].params["topic_subscribers"]))
    assert waits["/tyres/slip"] == "2" and waits["/fusion/odometry"] == "3" and waits["/imu/data"] == "2"
    assert waits["/chassis/state"] == "2"  # no graph node reads it (the road roll is in the corner loads)
    # One vehicle for the graph: unset in every node (each resolves the bundled one) or --vehicle in all.
    assert all("vehicle_file" not in specs[n].params for n in GRAPH_NODES)
    car = tmp_path / "car.yaml"
    with_car = {s.name: s for s in plan(build_parser().parse_args(["--vehicle", str(car)]))}
    assert {with_car[n].params["vehicle_file"] for n in GRAPH_NODES} == {str(car)}
    only_view = {s.name: s for s in plan(build_parser().parse_args(["--bag", str(tmp_path / "b"), "--live-view"]))}
    assert "/chassis/corner_loads:2" in yaml.safe_load(only_view["bag_replay"].params["topic_subscribers"])
    # With a folder for them, the recorder and the live view write marker files the replay is started on.
    markers = ready_files(plan(ns, tmp_path / "ready"))
    assert sorted(m.name for m in markers) == ["bag_record.ready", "live_view.ready"]
    assert ready_files(plan(ns)) == []
    # Without a bag the graph listens to the live topics: no replay.
    assert "bag_replay" not in {s.name for s in plan(build_parser().parse_args([]))}


def _metadata_only_bag(folder: Path, topics: dict[str, str]) -> Path:
    """A rosbag2 folder with only its metadata.yaml (the runner's plan reads no messages)."""
    folder.mkdir()
    info = {
        "rosbag2_bagfile_information": {
            "duration": {"nanoseconds": 10_000_000_000},
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": msgtype}, "message_count": 2001}
                for name, msgtype in topics.items()
            ],
        }
    }
    (folder / "metadata.yaml").write_text(yaml.safe_dump(info), encoding="utf-8")
    return folder


def test_plan_takes_the_input_types_and_the_steering_from_the_bag(tmp_path: Path) -> None:
    base = {"/imu/data": "sensor_msgs/msg/Imu", "/gps/fix": "sensor_msgs/msg/NavSatFix"}
    joint = _metadata_only_bag(
        tmp_path / "joint",
        {**base, "/gps/vel": "geometry_msgs/msg/TwistStamped", "/car/steer": "sensor_msgs/msg/JointState"},
    )
    specs = {s.name: s for s in plan(build_parser().parse_args(["--bag", str(joint), "--topic", "steer=/car/steer"]))}
    assert specs["slip_inversion"].params["steer_type"] == "JointState"
    assert specs["imu_gps_fusion"].params["vel_type"] == "TwistStamped"
    assert specs["load_estimator"].params["imu_rate_hz"] == "200.0"
    waits = yaml.safe_load(specs["bag_replay"].params["topic_subscribers"])
    assert "/vehicle/steering_angle:1" in waits  # the replay publishes it on the contract's name
    assert specs["bag_replay"].params["topic_remap"] == "['/car/steer:=/vehicle/steering_angle']"
    # --set wins over the bag; a Float64 steering angle keeps the default type; no steering, no wait.
    given = plan(build_parser().parse_args(["--bag", str(joint), "--topic", "steer=/car/steer",
                                            "--set", "slip_inversion.steer_type=Float64"]))
    assert {s.name: s for s in given}["slip_inversion"].params["steer_type"] == "Float64"
    plain = _metadata_only_bag(tmp_path / "float", {**base, "/vehicle/steering_angle": "std_msgs/msg/Float64"})
    specs = {s.name: s for s in plan(build_parser().parse_args(["--bag", str(plain)]))}
    assert "steer_type" not in specs["slip_inversion"].params and "vel_type" not in specs["imu_gps_fusion"].params
    assert "/vehicle/steering_angle:1" in yaml.safe_load(specs["bag_replay"].params["topic_subscribers"])
    none = _metadata_only_bag(tmp_path / "none", base)
    specs = {s.name: s for s in plan(build_parser().parse_args(["--bag", str(none)]))}
    assert not any("steering" in w for w in yaml.safe_load(specs["bag_replay"].params["topic_subscribers"]))


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--set", "nonsense"], "NODE.PARAM=VALUE"),
        (["--set", "no_such_node.x=1"], "unknown node"),
        (["--bag", "/nonexistent/bag"], "no such file"),
        (["--set", "load_estimator.imu_rate=50"], "load_estimator has no parameter imu_rate"),
        (["--set", "live_view.prot=9000"], "live_view has no parameter prot"),
        (["--vehicle", "missing.yaml"], "missing.yaml"),
        (["--vehicle", "missing.yaml", "--dry-run"], "missing.yaml"),
    ],
)
def test_bad_arguments_give_one_line(args: list[str], needle: str) -> None:
    proc = run(*args)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr


@pytest.mark.parametrize("name", GRAPH_NODES)
def test_set_knows_every_parameter_of_the_config_files(name: str) -> None:
    """The parameters read from each node's source are the keys of its config file, set or commented out."""
    text = (ROOT / "config" / f"{name}.yaml").read_text(encoding="utf-8")
    in_config = set(yaml.safe_load(text)[name]["ros__parameters"])
    in_config |= {m.group(1) for m in re.finditer(r"^\s*#\s*(\w+):", text, re.MULTILINE)}
    assert in_config <= known_parameters(name)
    ns = build_parser().parse_args([a for k in sorted(in_config) for a in ("--set", f"{name}.{k}=1")])
    assert set(next(s for s in plan(ns) if s.name == name).params) >= in_config


def test_a_bad_vehicle_file_is_one_line_before_any_node_starts(tmp_path: Path) -> None:
    car = tmp_path / "car.yaml"
    car.write_text("geometry: [1, 2\n")
    proc = run("--vehicle", str(car), "--duration", "30", timeout=20)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and "car.yaml" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and "KeyboardInterrupt" not in proc.stderr


@requires_ros
def test_ctrl_c_stops_every_node_cleanly(tmp_path: Path) -> None:
    record = tmp_path / "rec"
    proc = subprocess.Popen(
        [sys.executable, "-m", "suspension_analysis.trackside", "--record", str(record)],
        cwd=ROOT,
        env=node_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(6.0)  # live mode: the nodes wait for the car's topics
    assert proc.poll() is None, proc.communicate()[1][-2000:]
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=40)
    assert proc.returncode == 0, err[-2000:]
    assert "Traceback" not in err, err[-3000:]
    assert (record / "metadata.yaml").is_file()  # the recorder was stopped, not killed


class _Recorder:
    """Stand-in for a launch action: keeps its keyword arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs


def test_launch_file_describes_the_same_graph(monkeypatch: pytest.MonkeyPatch) -> None:
    mods = {
        name: types.ModuleType(name)
        for name in (
            "launch",
            "launch.actions",
            "launch.conditions",
            "launch.substitutions",
            "launch_ros",
            "launch_ros.actions",
            "ament_index_python",
            "ament_index_python.packages",
        )
    }
    mods["launch"].LaunchDescription = lambda items: list(items)  # type: ignore[attr-defined]
    mods["launch.actions"].DeclareLaunchArgument = _Recorder  # type: ignore[attr-defined]
    mods["launch.conditions"].IfCondition = _Recorder  # type: ignore[attr-defined]
    mods["launch.substitutions"].LaunchConfiguration = lambda name: f"$({name})"  # type: ignore[attr-defined]
    mods["launch.substitutions"].PythonExpression = _Recorder  # type: ignore[attr-defined]
    mods["launch_ros.actions"].Node = _Recorder  # type: ignore[attr-defined]
    mods["ament_index_python.packages"].get_package_share_directory = lambda pkg: str(ROOT)  # type: ignore[attr-defined]
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("trackside_launch", ROOT / "launch" / "trackside.launch.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    items = module.generate_launch_description()
    nodes = {i.kwargs["executable"]: i.kwargs for i in items if "executable" in i.kwargs}
    args = {i.args[0] for i in items if "executable" not in i.kwargs}
    assert set(nodes) == {*GRAPH_NODES, "bag_replay", "bag_record", "live_view"}
    assert {"bag", "rate", "loop", "record", "live_view", "port", "vehicle_file"} <= args
    for name in GRAPH_NODES:
        params_file = Path(nodes[name]["parameters"][0])
        assert params_file == ROOT / "config" / f"{name}.yaml" and params_file.is_file()
        assert nodes[name]["parameters"][1] == {"vehicle_file": "$(vehicle_file)"}
    vehicle_arg = next(i for i in items if "executable" not in i.kwargs and i.args[0] == "vehicle_file")
    assert vehicle_arg.kwargs["default_value"] == ""  # unset: every node resolves the bundled vehicle
    assert set(nodes["bag_record"]["parameters"][0]["topics"]) == CONTRACT_OUTPUTS
    for optional in ("bag_replay", "bag_record", "live_view"):
        assert "condition" in nodes[optional]
    assert nodes["bag_replay"]["parameters"][0]["bag"] == "$(bag)"
