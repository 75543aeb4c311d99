"""``trackside``: the live node graph without ``ros2 launch`` (the runner equivalent to
``launch/trackside.launch.py``).

    trackside [--bag BAG [--rate R] [--loop]] [--record DIR] [--live-view [--port P]]
              [--vehicle FILE] [--config DIR] [--set NODE.PARAM=VALUE ...] [--topic ROLE=NAME ...]
              [--duration S] [--drain S] [--exit-after-replay] [--single-process]

Starts ``imu_gps_fusion``, ``load_estimator`` and ``slip_inversion`` as subprocesses with their
parameter files from ``config/`` (``<node>.yaml``); with ``--single-process`` the three run in one
process (:mod:`suspension_analysis.nodes.estimators`: one executor, the same nodes and topics, for a small
machine; their ``--set`` values then go to it in a parameter file keyed by node name), and optionally
``bag_replay`` (``--bag``: the graph then runs on the bag's topics; without it, it subscribes to the car's live topics),
``bag_record`` (``--record``: the output topics into a new mcap bag) and the live view
(``--live-view``: http://127.0.0.1:PORT/). DDS stays on loopback (the project's Fast DDS profile).
``--topic ROLE=NAME`` (roles ``imu``, ``fix``, ``vel``, ``travel``, ``steer``) names an input's topic: with ``--bag``
the replay publishes the bag's ``NAME`` on the contract topic (its ``topic_remap``), without it the
analysis nodes get the ROS remap ``-r CONTRACT:=NAME``. A GPS velocity of type TwistStamped in the bag
sets the fusion's ``vel_type``, a steering angle of type JointState the slip inversion's ``steer_type``.
Ctrl-C (SIGINT) or SIGTERM stops every child with SIGINT, then waits, then terminates stragglers; a
finished (non-looping) replay stops the graph after ``--drain`` seconds so the recorder closes its bag;
the live view then keeps serving the session's last state until Ctrl-C (``--exit-after-replay``: exit
with the graph).
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

from suspension_analysis.config_paths import config_dir
from suspension_analysis.nodes.shm_files import clean_shm_zombies
from suspension_analysis.topics import (
    OUTPUT_TOPICS,
    ROLE_TOPICS,
    STEER_JOINT_TYPE,
    STEER_TOPIC,
    VEL_TWIST_TYPE,
    parse_topic_map,
)

PROG = "trackside"
GRAPH_NODES = ("imu_gps_fusion", "load_estimator", "slip_inversion")
"""The analysis nodes, in start order (each has ``config/<name>.yaml``)."""
OUTPUT_GRAPH_READERS = {"/fusion/odometry": 1, "/chassis/corner_loads": 1}
"""How many of the analysis nodes subscribe to an output topic (load_estimator reads the odometry,
slip_inversion the corner loads; /chassis/state is for the recorder and the live view)."""
READY_TIMEOUT_S = 20.0
"""How long the replay waits for the recorder and the live view to match every output (s)."""
VEHICLE_NODES = GRAPH_NODES
"""Nodes that take the ``vehicle_file`` parameter (unset: the bundled vehicle, in every one of them)."""


@dataclass
class NodeSpec:
    """One child process: ``python -m module --ros-args --params-file ... -p k:=v ...``."""

    name: str
    module: str
    params_file: Path | None = None
    params: dict[str, str] = field(default_factory=dict)
    extra: list[str] = field(default_factory=list)

    def command(self, python: str = sys.executable) -> list[str]:
        if self.module.startswith("suspension_analysis.nodes."):
            cmd = [python, "-m", self.module, "--ros-args"]
            if self.params_file is not None:
                cmd += ["--params-file", str(self.params_file)]
            for k, v in self.params.items():
                cmd += ["-p", f"{k}:={v}"]
            return cmd + self.extra
        return [python, "-m", self.module, *self.extra]


def ros_value(value: object) -> str:
    """A parameter value in ``-p name:=value`` syntax (YAML), lists as ``[a,b]``, strings quoted if needed."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(f"'{v}'" if isinstance(v, str) else str(v) for v in value) + "]"
    return str(value)


def loopback_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for the children: DDS discovery on this host, the loopback Fast DDS profile, the
    source tree importable (NETWORK RULE: nothing leaves 127.0.0.1)."""
    env = dict(os.environ if base is None else base)
    profile = config_dir() / "fastdds_localhost.xml"
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if profile.is_file():
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("MPLBACKEND", "Agg")
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    return env


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Run the live trackside node graph (fusion, loads, slip) with "
        "optional bag replay, recording and the localhost live view.",
    )
    p.add_argument("--bag", type=Path, help="replay this bag into the graph (default: live topics)")
    p.add_argument("--rate", type=float, default=1.0, help="replay speed factor (default 1.0)")
    p.add_argument("--loop", action="store_true", help="replay in a loop")
    p.add_argument("--record", type=Path, metavar="DIR", help="record the output topics to this new bag")
    p.add_argument("--live-view", action="store_true", help="serve the live view on 127.0.0.1")
    p.add_argument("--port", type=int, default=None, help="live view port (default: config/live_view.yaml)")
    p.add_argument("--vehicle", type=Path, help="vehicle YAML for every node (default: the bundled LMP1)")
    p.add_argument("--config", type=Path, help="folder of the <node>.yaml parameter files (default: config/)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.PARAM=VALUE",
        help="override one node parameter, e.g. load_estimator.imu_rate_hz=50 (repeatable)",
    )
    p.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="ROLE=NAME",
        help="input ROLE (imu, fix, vel, travel, steer) is on topic NAME, e.g. imu=/vectornav/imu (repeatable)",
    )
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0 = run on)")
    p.add_argument("--drain", type=float, default=2.0, help="seconds to let the graph finish after a replay")
    p.add_argument(
        "--exit-after-replay",
        action="store_true",
        help="with --live-view: exit once a finished replay has drained (default: the live view keeps "
        "serving the last state until Ctrl-C)",
    )
    p.add_argument(
        "--single-process",
        action="store_true",
        help="run the three analysis nodes in one process (one executor; for a small machine)",
    )
    p.add_argument("--dry-run", action="store_true", help="print the commands and exit")
    return p


NODE_MODULES = {
    **{name: f"suspension_analysis.nodes.{name}" for name in (*GRAPH_NODES, "bag_replay", "bag_record")},
    "live_view": "suspension_analysis.live.server",
}
ESTIMATORS_MODULE = "suspension_analysis.nodes.estimators"
"""The module running every one of ``GRAPH_NODES`` in one process (``--single-process``)."""
"""The module each ``--set`` node name runs."""


def _declared_in_source(module: str) -> set[str]:
    """Parameter names a node module declares, read from its source (no rclpy import, milliseconds).

    Found: ``declare_parameter("name", ...)`` (also through a local alias such as ``p = self.declare_parameter``),
    ``optional_parameter(node, "name", ...)``, and for ``declare_vehicle`` ``vehicle_file`` plus the
    module's ``VEHICLE_OVERRIDES`` tuple.
    """
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        return set()
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    aliases = {"declare_parameter"}
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Assign)
            and isinstance(node.value, ast.Attribute)
            and node.value.attr == "declare_parameter"
        ):
            aliases.update(t.id for t in node.targets if isinstance(t, ast.Name))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == "VEHICLE_OVERRIDES" for t in targets) and isinstance(
                node.value, ast.Tuple
            ):
                names.update(
                    e.value for e in node.value.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)
                )
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        fname = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
        pos = 0 if fname in aliases else 1 if fname == "optional_parameter" else None
        if fname == "declare_vehicle":
            names.add("vehicle_file")
        if pos is not None and len(node.args) > pos:
            arg = node.args[pos]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                names.add(arg.value)
    return names


def known_parameters(node: str) -> set[str]:
    """The parameters ``--set`` may give ``node``: those its module declares (the live view: its options)."""
    if node == "live_view":
        from suspension_analysis.live.server import build_parser as live_parser

        return {a.dest for a in live_parser()._actions if a.dest not in ("help", "config")}
    return _declared_in_source(NODE_MODULES[node])


def imu_rate_from_metadata(bag: Path, topic: str = "/imu/data") -> float | None:
    """Mean rate of the IMU ``topic`` of a rosbag2 folder from its ``metadata.yaml`` (None when unknown)."""
    import yaml

    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))[
            "rosbag2_bagfile_information"
        ]
        duration_s = float(info["duration"]["nanoseconds"]) * 1e-9
        for item in info.get("topics_with_message_count") or []:
            if item["topic_metadata"]["name"] == topic and duration_s > 0:
                return (int(item["message_count"]) - 1) / duration_s
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return None
    return None


def plan(ns: argparse.Namespace, ready_dir: Path | None = None, params_dir: Path | None = None) -> list[NodeSpec]:
    """The children to start, in order (recorder first so it misses nothing, replay last).

    With ``ready_dir``, the recorder and the live view each write a marker file there once all their
    subscriptions are matched (:func:`ready_files` lists them); :func:`main` starts the replay after.
    With ``--single-process``, the nodes' own parameters (``--set``, ``--vehicle``) are written to a
    parameter file in ``params_dir`` (default ``ready_dir``; neither given: only named, not written).
    """
    cfg = ns.config or config_dir()
    overrides: dict[str, dict[str, str]] = {}
    for item in ns.set:
        key, sep, value = item.partition("=")
        node, dot, param = key.partition(".")
        if not sep or not dot or not node or not param:
            raise ValueError(f"--set {item!r}: expected NODE.PARAM=VALUE")
        overrides.setdefault(node, {})[param] = value
    known = {*GRAPH_NODES, "bag_replay", "bag_record", "live_view"}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"--set: unknown node(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    for node, params in overrides.items():
        declared = known_parameters(node)
        typos = sorted(set(params) - declared)
        if typos:
            raise ValueError(
                f"--set: {node} has no parameter {', '.join(typos)} (known: {', '.join(sorted(declared))})"
            )
    topics = parse_topic_map(ns.topic)
    # role -> (contract topic, the topic it is on), for the roles given another name
    moved = {role: (ROLE_TOPICS[role], name) for role, name in topics.items() if name != ROLE_TOPICS[role]}
    steer_in_bag = False
    if ns.bag is not None:
        # The bag's message types choose the nodes' input types, unless --set gave them.
        from suspension_analysis.io.reader import topic_types

        types = topic_types(ns.bag)
        if types.get(topics["vel"]) == VEL_TWIST_TYPE and "vel_type" not in overrides.get("imu_gps_fusion", {}):
            overrides.setdefault("imu_gps_fusion", {})["vel_type"] = "TwistStamped"
        steer_in_bag = topics["steer"] in types
        if types.get(topics["steer"]) == STEER_JOINT_TYPE and "steer_type" not in overrides.get("slip_inversion", {}):
            overrides.setdefault("slip_inversion", {})["steer_type"] = "JointState"
    if ns.bag is not None and "imu_rate_hz" not in overrides.get("load_estimator", {}):
        # The load estimator's causal filters are tuned to the IMU rate: take the bag's.
        rate = imu_rate_from_metadata(ns.bag, topics["imu"])
        if rate is not None:
            overrides.setdefault("load_estimator", {})["imu_rate_hz"] = f"{rate:.1f}"
    specs: list[NodeSpec] = []
    if ns.record is not None:
        specs.append(
            NodeSpec(
                "bag_record",
                "suspension_analysis.nodes.bag_record",
                None,
                {
                    "output": str(ns.record),
                    "topics": ros_value(list(OUTPUT_TOPICS)),
                    **({"ready_file": str(ready_dir / "bag_record.ready")} if ready_dir else {}),
                    **overrides.get("bag_record", {}),
                },
            )
        )
    # Live inputs on other names: ROS remaps (a replay instead publishes them on the contract's names).
    remaps = [] if ns.bag is not None else [a for c, n in moved.values() for a in ("-r", f"{c}:={n}")]
    node_params: dict[str, dict[str, str]] = {}
    for name in GRAPH_NODES:
        params = {}
        if ns.vehicle is not None and name in VEHICLE_NODES:
            # one vehicle for the whole graph; without --vehicle each node resolves the bundled one
            # (nodes.common: the optional-parameter rule), lever arms included
            params["vehicle_file"] = str(ns.vehicle)
        params.update(overrides.get(name, {}))
        node_params[name] = params
    files = {name: cfg / f"{name}.yaml" for name in GRAPH_NODES}
    if getattr(ns, "single_process", False):
        extra = [a for name in GRAPH_NODES if files[name].is_file() for a in ("--params-file", str(files[name]))]
        if any(node_params.values()):
            # after the config files: a later file overrides an earlier one, as -p overrides a file
            folder = params_dir or ready_dir
            target = (folder or Path(tempfile.gettempdir())) / "estimators.params.yaml"
            if folder is not None:
                write_node_params(target, node_params)
            extra += ["--params-file", str(target)]
        specs.append(NodeSpec("estimators", ESTIMATORS_MODULE, None, {}, extra + remaps))
    else:
        specs.extend(
            NodeSpec(
                name,
                f"suspension_analysis.nodes.{name}",
                files[name] if files[name].is_file() else None,
                node_params[name],
                list(remaps),
            )
            for name in GRAPH_NODES
        )
    if ns.live_view:
        extra = ["--config", str(cfg / "live_view.yaml")] if (cfg / "live_view.yaml").is_file() else []
        if ns.port is not None:
            extra += ["--port", str(ns.port)]
        if ready_dir is not None:
            extra += ["--ready-file", str(ready_dir / "live_view.ready")]
        for k, v in overrides.get("live_view", {}).items():
            extra += [f"--{k.replace('_', '-')}", v]
        specs.append(NodeSpec("live_view", "suspension_analysis.live.server", extra=extra))
    # With a recorder or the live view, the replay also waits until their subscriptions to the outputs
    # are in the graph (the graph nodes reading an output, plus the recorder, plus the live view): else
    # the recording can miss the first seconds of a topic on a busy machine (seen: 953 of 1200 odometry
    # messages; and 944 of 1200 /tyres/slip when the live view's reader was counted as the recorder's).
    output_readers = int(bool(ns.record)) + int(bool(ns.live_view))
    output_waits = (
        [f"{t}:{OUTPUT_GRAPH_READERS.get(t, 0) + output_readers}" for t in OUTPUT_TOPICS] if output_readers else []
    )
    if ns.bag is not None:
        specs.append(
            NodeSpec(
                "bag_replay",
                "suspension_analysis.nodes.bag_replay",
                None,
                {
                    "bag": str(ns.bag),
                    "rate": ros_value(ns.rate),
                    "loop": ros_value(ns.loop),
                    "wait_for_subscribers": "1",
                    # every node of the graph reading an input topic must be matched before the
                    # first message, or it misses the start of the session
                    "topic_subscribers": ros_value(["/imu/data:2", "/gps/fix:1", "/gps/vel:1",
                                                    "/suspension/travel:1",
                                                    *([f"{STEER_TOPIC}:1"] if steer_in_bag else []),
                                                    *output_waits]),
                    "wait_timeout_s": "15.0",
                    "settle_s": "0.5" if output_waits else "0.0",
                    **({"topic_remap": ros_value([f"{n}:={c}" for c, n in moved.values()])} if moved else {}),
                    **overrides.get("bag_replay", {}),
                },
            )
        )
    return specs


def write_node_params(path: Path, node_params: dict[str, dict[str, str]]) -> None:
    """Write ``{node: {param: value}}`` (values in ``-p`` syntax, i.e. YAML) as a ROS parameter file keyed
    by node name, the form that reaches one node of a process holding several."""
    import yaml

    doc = {
        node: {"ros__parameters": {k: yaml.safe_load(v) for k, v in params.items()}}
        for node, params in node_params.items()
        if params
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=True), encoding="utf-8")


def ready_files(specs: Sequence[NodeSpec]) -> list[Path]:
    """The marker files the children of ``specs`` will write once their subscriptions are matched."""
    files = [Path(s.params["ready_file"]) for s in specs if "ready_file" in s.params]
    files += [Path(s.extra[s.extra.index("--ready-file") + 1]) for s in specs if "--ready-file" in s.extra]
    return files


def wait_for_files(
    files: Sequence[Path], timeout_s: float, graph: Graph, stop: Callable[[], bool]
) -> list[Path]:
    """Wait until every file of ``files`` exists, a child exits, ``stop()`` is true or ``timeout_s``
    passed; returns the files still missing."""
    deadline = time.monotonic() + timeout_s
    while True:
        missing = [f for f in files if not f.exists()]
        if not missing or stop() or time.monotonic() > deadline or any(c is not None for c in graph.poll().values()):
            return missing
        time.sleep(0.02)


class Graph:
    """The running children; :meth:`stop` is idempotent and always reaps every child."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, spec: NodeSpec) -> None:
        # Own process group: a Ctrl-C in the terminal reaches only this runner, which then stops the
        # children in order (the recorder last of the graph, so it sees the final messages).
        self.procs[spec.name] = subprocess.Popen(spec.command(), env=self.env, start_new_session=True)

    def poll(self) -> dict[str, int | None]:
        return {name: p.poll() for name, p in self.procs.items()}

    def stop(self, timeout_s: float = 10.0, keep: Sequence[str] = ()) -> dict[str, int]:
        """SIGINT to each live child (replay first, recorder last) but those named in ``keep``, wait, then
        terminate/kill stragglers; the stopped children are forgotten (a later call stops the rest)."""
        order = sorted(
            (n for n in self.procs if n not in keep), key=lambda n: (n != "bag_replay", n == "bag_record")
        )
        for name in order:
            p = self.procs[name]
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                if name == "bag_replay":
                    try:
                        p.wait(timeout=timeout_s / 2)
                    except subprocess.TimeoutExpired:
                        pass
        deadline = time.monotonic() + timeout_s
        codes: dict[str, int] = {}
        for name in order:
            p = self.procs[name]
            try:
                codes[name] = p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.terminate()
                try:
                    codes[name] = p.wait(timeout=3.0)
                except subprocess.TimeoutExpired:
                    p.kill()
                    codes[name] = p.wait()
        for name in codes:
            del self.procs[name]
        return codes


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``trackside`` console script; returns the exit status."""
    ns = build_parser().parse_args(argv)
    try:
        specs = plan(ns)
    except ValueError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    if ns.bag is not None and not ns.bag.exists():
        print(f"{PROG}: error: {ns.bag}: no such file or folder", file=sys.stderr)
        return 1
    if ns.record is not None and ns.record.exists():
        print(f"{PROG}: error: {ns.record} exists already (refusing to overwrite)", file=sys.stderr)
        return 1
    if ns.vehicle is not None:
        # Checked here (milliseconds) rather than by each node after its start: a bad file is one line,
        # not three nodes failing and the rest stopped with their tracebacks.
        from suspension_analysis.chassis.vehicle import load_vehicle
        from suspension_analysis.errors import SuspensionAnalysisError

        try:
            load_vehicle(ns.vehicle)
        except (SuspensionAnalysisError, OSError) as exc:
            print(f"{PROG}: error: --vehicle {str(exc).splitlines()[0]}", file=sys.stderr)
            return 1
    if ns.dry_run:
        if ns.single_process:  # the printed command reads its parameter file: written, and kept
            specs = plan(ns, params_dir=Path(tempfile.mkdtemp(prefix="trackside-")))
        for spec in specs:
            print(" ".join(spec.command()))
        return 0
    # Nodes of an earlier run killed with SIGKILL (or a crash) left their Fast DDS segments in /dev/shm
    # (RAM): Fast DDS's own cleaner removes them and never touches a live participant's.
    cleaned = clean_shm_zombies()
    if cleaned is not None and cleaned["segments"] + cleaned["ports"] > 0:
        print(f"{PROG}: removed the shared-memory files of {cleaned['segments']} Fast DDS participant(s) and "
              f"{cleaned['ports']} port(s) of processes that had died (fastdds shm clean)", file=sys.stderr)
    graph = Graph(loopback_env())
    stopping = False

    def on_signal(signum: int, _frame: object) -> None:
        nonlocal stopping
        stopping = True

    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    status = 0
    final: dict[str, int] = {}
    ready_dir = Path(tempfile.mkdtemp(prefix="trackside-"))
    try:
        specs = plan(ns, ready_dir)
        markers = ready_files(specs)
        for spec in specs:
            if spec.name == "bag_replay" and markers:
                # The replay starts once the recorder and the live view have matched every output's
                # publisher; else they can miss the start (the replay only sees readers, not matches).
                missing = wait_for_files(markers, READY_TIMEOUT_S, graph, lambda: stopping)
                if missing:
                    names = ", ".join(m.stem for m in missing)
                    print(f"{PROG}: warning: {names} not matched to every output after "
                          f"{READY_TIMEOUT_S:.0f} s; replaying anyway", file=sys.stderr)
            graph.start(spec)
        started = time.monotonic()
        replay_done_at: float | None = None
        viewing = False  # the graph has stopped after the replay; only the live view runs on
        while not stopping:
            time.sleep(0.1)
            codes = graph.poll()
            now = time.monotonic()
            if ns.duration > 0 and now - started >= ns.duration:
                break
            if "bag_replay" in codes and codes["bag_replay"] is not None and replay_done_at is None:
                replay_done_at = now
            if replay_done_at is not None and now - replay_done_at >= ns.drain and not viewing:
                if "live_view" not in graph.procs or ns.exit_after_replay:
                    break
                # The engineer is looking at the page: the graph stops (the recorder closes its bag), the
                # live view keeps serving the session's last state until Ctrl-C or --duration.
                final.update(graph.stop(keep=("live_view",)))
                viewing = True
                print(f"{PROG}: replay finished; the live view keeps the last state (Ctrl-C to stop)",
                      file=sys.stderr, flush=True)
            died = [n for n, c in codes.items() if c is not None and n != "bag_replay"]
            if died:
                print(
                    f"{PROG}: error: {', '.join(died)} exited (status "
                    f"{', '.join(str(codes[n]) for n in died)}); stopping the graph",
                    file=sys.stderr,
                )
                status = 1
                break
    finally:
        final.update(graph.stop())
        shutil.rmtree(ready_dir, ignore_errors=True)
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    bad = {n: c for n, c in final.items() if c not in (0, -signal.SIGINT, 130)}
    if bad and status == 0:
        print(f"{PROG}: warning: exit status {bad}", file=sys.stderr)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
