#!/usr/bin/env python3
"""Live speed: bag_replay -> imu_gps_fusion -> load_estimator -> slip_inversion.

A bag is simulated (IMU 1 kHz, potentiometers 1 kHz, GPS fix and velocity 20 Hz; cached) and replayed
by ``bag_replay`` through the three nodes, each its own process, over loopback DDS. This process
subscribes (raw CDR, the stamp read from the bytes) to ``/imu/data`` and ``/tyres/slip`` and records
the wall time each stamp arrives. Figures:
  * messages lost: IMU stamps replayed, from the fusion's first fix on (the bag's first ``/gps/fix``
    stamp), with no ``/tyres/slip`` for them (and IMU lost to this process); ``--hop`` also
    subscribes ``/fusion/odometry`` for the IMU -> odometry hop latency (a third 1 kHz reader here,
    and one more send per sample for the fusion: off by default so the probe loads the graph less);
  * end-to-end latency: arrival of ``/tyres/slip`` with stamp s minus arrival of ``/imu/data`` with
    stamp s, both in this process (monotonic clock): the delay the graph adds after the IMU sample is
    on the wire; p50, p99, max, and its drift (median of the last fifth minus the first fifth);
  * CPU of each node: utime + stime from ``/proc/<pid>/stat`` over the replay, % of one core;
  * fall-behind: the replay is stepped up (``--rates``), each step from fresh nodes; the graph falls
    behind at the first rate where messages are lost or the latency drifts by more than 100 ms.
Targets: no loss, p50 < 2 ms, p99 < 5 ms, each node < 30 % of one core. The machine's speed at the start
and end is printed too (``speed_reference.py``: a fixed Python workload and a loopback message, CPU per
unit): this machine switches between speeds about 1.8x apart, and a CPU figure is comparable with another
only at a similar reference.

Restart (``--restart N``; target: a restarted node publishes within 1 s): load_estimator spawned N times
per variant while this process feeds it, seconds from the spawn to its first /chassis/corner_loads, the
previous instance stopped by SIGKILL
(a crash: its DDS participant is never announced gone) or SIGTERM (a clean stop), with the DDS participant
started before the heavy imports (``early_init``, the default) or after them (``SUSPENSION_EARLY_INIT=0``); per
start also when the node was built (its ``SUSPENSION_STARTUP_TRACE`` line: wall and CPU seconds) and the
node module's import alone (wall and CPU seconds; CPU is the figure to compare on a loaded machine).

With ``--single-process`` the three nodes run in one process (``trackside --single-process``); its CPU is
then one figure, to compare with the three nodes' sum.

``--relays`` replaces the three nodes by ``bench/dds_relay.py`` (their topics, types, sizes and QoS, no model):
the messaging floor, the part of each node's CPU that no change to the estimators can remove.

Usage: bench/bench_live.py [--duration 60] [--rates 2,4,8] [--period 0.05] [--record] [--single-process]
       [--relays] [--hop] [--restart 3]
Run with the loopback DDS environment (``source scripts/env.sh``; it is forced here too).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# NETWORK RULE: loopback only, as scripts/env.sh and test/conftest.py.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(ROOT / "config" / "fastdds_localhost.xml")
os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = str(ROOT / "config" / "fastdds_localhost.xml")
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

import numpy as np  # noqa: E402

from suspension_analysis.nodes.shm_files import clean_shm_zombies  # noqa: E402

DEFAULT_CACHE = Path(tempfile.gettempdir()) / "suspension_bench_cache"
NODES = ("imu_gps_fusion", "load_estimator", "slip_inversion")
CLK_TCK = os.sysconf("SC_CLK_TCK")


def live_bag(cache: Path, duration_s: float, imu_hz: float = 1000.0, gps_hz: float = 20.0) -> Path:
    """A simulated contract bag: 5 s standstill then driving, IMU and potentiometers at ``imu_hz``."""
    folder = cache / f"live_{int(duration_s)}s_{int(imu_hz)}hz" / "bag"
    if (folder / "metadata.yaml").is_file():
        return folder
    from dataclasses import replace

    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.io import write_input_bag
    from suspension_analysis.sim.sensors import GpsParams, ImuParams, PotParams
    from suspension_analysis.sim.session import SessionConfig, simulate_session

    cfg = SessionConfig(laps=1, duration_s=duration_s, seed=0)
    cfg = replace(cfg, imu=ImuParams(rate_hz=imu_hz), pot=PotParams(rate_hz=imu_hz), gps=GpsParams(rate_hz=gps_hz))
    tick = time.perf_counter()
    result = simulate_session(load_vehicle(None), cfg)
    write_input_bag(folder, result.session, overwrite=True)
    print(f"  (simulated {duration_s:.0f} s at {imu_hz:.0f} Hz in {time.perf_counter() - tick:.1f} s)", flush=True)
    return folder


def cpu_s(pid: int) -> float:
    """utime + stime of a process, s (fields 14 and 15 of /proc/<pid>/stat)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return float("nan")
    fields = text[text.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def cpu_main_s(pid: int) -> float:
    """utime + stime of the main thread (Python: executor, callbacks, models), s; the rest of a node's CPU is
    its other threads (Fast DDS receive/send/event threads, the worker)."""
    return cpu_s(pid) if not Path(f"/proc/{pid}/task/{pid}/stat").exists() else _stat_s(f"/proc/{pid}/task/{pid}/stat")


def _stat_s(path: str) -> float:
    try:
        text = Path(path).read_text()
    except OSError:
        return float("nan")
    fields = text[text.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def start(module: str, params: dict[str, Any], params_files: tuple[Path, ...] = ()) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", f"suspension_analysis.nodes.{module}", "--ros-args"]
    for path in params_files:
        cmd += ["--params-file", str(path)]
    for key, value in params.items():
        text = ("true" if value else "false") if isinstance(value, bool) else str(value)
        cmd += ["-p", f"{key}:={text}"]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    log = open(Path(tempfile.gettempdir()) / f"bench_live_{module}_{os.getpid()}.log", "wb")  # noqa: SIM115
    return subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)


def stop(proc: subprocess.Popen[bytes], timeout_s: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _stamp_ns(raw: bytes) -> int:
    """header.stamp of a serialised message (CDR: 4-byte encapsulation, then int32 sec, uint32 nanosec)."""
    sec, nsec = struct.unpack_from("<iI", raw, 4) if raw[1] == 1 else struct.unpack_from(">iI", raw, 4)
    return sec * 1_000_000_000 + nsec


@dataclass
class Probe:
    """Arrival wall times (monotonic ns) per stamp on /imu/data and /tyres/slip, and node diagnostics."""

    imu: dict[int, int] = field(default_factory=dict)
    slip: dict[int, int] = field(default_factory=dict)
    odom: dict[int, int] = field(default_factory=dict)
    diag: dict[str, dict[str, str]] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)


class Listener:
    """A node in this process that timestamps arrivals; spins on its own thread."""

    def __init__(self, probe: Probe, hop: bool = False) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import Imu
        from suspension_analysis_msgs.msg import TyreSlip

        from suspension_analysis.nodes.common import make_executor, sensor_qos

        self.rclpy = rclpy
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"bench_live_{os.getpid()}", context=self.context)
        self.probe = probe
        qos = sensor_qos(5000)
        now = time.monotonic_ns

        def on_imu(raw: bytes) -> None:
            probe.imu.setdefault(_stamp_ns(raw), now())

        def on_odom(raw: bytes) -> None:
            probe.odom.setdefault(_stamp_ns(raw), now())

        def on_slip(raw: bytes) -> None:
            probe.slip.setdefault(_stamp_ns(raw), now())

        def on_diag(msg: Any) -> None:
            for st in msg.status:
                probe.diag[st.name] = {kv.key: kv.value for kv in st.values} | {"_message": st.message}

        self.node.create_subscription(Imu, "/imu/data", on_imu, qos, raw=True)
        self.node.create_subscription(TyreSlip, "/tyres/slip", on_slip, qos, raw=True)
        self.hop = hop
        if hop:  # a third 1 kHz reader: it costs the fusion a send per sample and this process a third more
            from nav_msgs.msg import Odometry

            self.node.create_subscription(Odometry, "/fusion/odometry", on_odom, qos, raw=True)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
        # the nodes' executor (EventsExecutor): the Python one cost ~150 us a message here, and at 3 kHz the
        # probe itself fell behind (arrival times late, latencies even negative)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def graph_ready(self) -> bool:
        """Every link of the graph is matched (seen from the DDS graph)."""
        n = self.node
        return (n.count_subscribers("/imu/data") >= 3 and n.count_subscribers("/fusion/odometry") >= 1 + self.hop
                and n.count_subscribers("/chassis/corner_loads") >= 1 and n.count_publishers("/tyres/slip") >= 1
                and n.count_subscribers("/gps/fix") >= 1 and n.count_subscribers("/suspension/travel") >= 1)

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.context.try_shutdown()


@dataclass
class RunResult:
    rate: float
    imu_in_bag: int
    imu_seen: int
    slip_seen: int
    latency_ms: np.ndarray
    cpu_pct: dict[str, float]
    rss_mb: dict[str, list[float]]
    wall_s: float
    diag: dict[str, dict[str, str]]
    drift_per_min_ms: list[float]
    lost_after_start: int = 0
    odom_seen: int = 0
    odom_latency_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    steady_latency_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    main_cpu_pct: dict[str, float] = field(default_factory=dict)
    others_cpu_pct: dict[str, float] = field(default_factory=dict)

    @property
    def lost(self) -> int:
        """IMU stamps from the first odometry on (the fusion waits for its first fix before it
        publishes anything: those first few samples have no output by design) with no /tyres/slip."""
        return self.lost_after_start

    def drift_ms(self) -> float:
        lat = self.latency_ms
        if lat.size < 10:
            return float("nan")
        k = max(1, lat.size // 5)
        return float(np.median(lat[-k:]) - np.median(lat[:k]))


def start_relay(name: str) -> subprocess.Popen[bytes]:
    """``bench/dds_relay.py`` standing in for node ``name``: its topics, no model (the messaging floor)."""
    env = dict(os.environ)
    log = open(Path(tempfile.gettempdir()) / f"bench_live_{name}_relay_{os.getpid()}.log", "wb")  # noqa: SIM115
    return subprocess.Popen([sys.executable, str(ROOT / "bench" / "dds_relay.py"), name, "--ros-args"], env=env,
                            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)


def start_estimators(node_params: dict[str, dict[str, Any]],
                     single_process: bool, relays: bool = False) -> dict[str, subprocess.Popen[bytes]]:
    """The three nodes, each its own process, or all in one (``estimators``: trackside --single-process;
    each node's parameters then in a file keyed by node name); with ``relays`` the model-free stand-ins."""
    if relays:
        return {name: start_relay(name) for name in NODES}
    if not single_process:
        return {name: start(name, node_params.get(name, {})) for name in NODES}
    from suspension_analysis.trackside import ros_value, write_node_params

    path = Path(tempfile.gettempdir()) / f"bench_live_estimators_{os.getpid()}.yaml"
    write_node_params(path, {n: {k: ros_value(v) for k, v in node_params.get(n, {}).items()} for n in NODES})
    return {"estimators": start("estimators", {}, (path,))}


def start_recorder(folder: Path) -> tuple[subprocess.Popen[bytes], Path]:
    """``bag_record`` of every output topic into ``folder``/bag, as ``trackside --record`` runs it; returns
    the process and its ready file (written once every topic has a matched publisher)."""
    from suspension_analysis.topics import OUTPUT_TOPICS
    from suspension_analysis.trackside import ros_value

    ready = folder / "bag_record.ready"
    proc = start("bag_record", {"output": str(folder / "bag"), "topics": ros_value(list(OUTPUT_TOPICS)),
                                "ready_file": str(ready)})
    return proc, ready


def run_graph(bag: Path, rate: float, node_params: dict[str, dict[str, Any]], sample_every_s: float = 0.0,
              label: str = "", single_process: bool = False, record: bool = False,
              relays: bool = False, hop: bool = False) -> RunResult:
    """Start the three nodes (and with ``record`` the recorder of their outputs), replay ``bag`` at
    ``rate``, and measure; every process is stopped after."""
    from suspension_analysis.io.reader import read_raw

    raw = read_raw(bag, ["/imu/data"])
    imu_in_bag = len(raw.payloads)
    probe = Probe()
    listener = Listener(probe, hop)
    procs = start_estimators(node_params, single_process, relays)
    record_dir = Path(tempfile.mkdtemp(prefix="bench_live_record_")) if record else None
    recorder, ready = start_recorder(record_dir) if record_dir is not None else (None, None)
    replay: subprocess.Popen[bytes] | None = None
    rss: dict[str, list[float]] = {name: [] for name in procs}
    try:
        deadline = time.monotonic() + 60.0
        while not listener.graph_ready() or (ready is not None and not ready.exists()):
            if time.monotonic() > deadline or any(p.poll() is not None for p in procs.values()):
                raise RuntimeError(f"graph did not come up: { {k: p.poll() for k, p in procs.items()} }")
            time.sleep(0.1)
        rec0 = cpu_s(recorder.pid) if recorder is not None else 0.0
        time.sleep(1.0)  # let every reader/writer pair finish matching
        cpu0 = {name: cpu_s(p.pid) for name, p in procs.items()}
        main0 = {name: cpu_main_s(p.pid) for name, p in procs.items()}
        t0 = time.monotonic()
        probe0 = time.process_time()
        replay = start("bag_replay", {"bag": str(bag), "rate": rate, "wait_for_subscribers": 1})
        next_sample = t0
        replay_cpu = 0.0
        while replay.poll() is None:
            replay_cpu = max(replay_cpu, cpu_s(replay.pid))  # NaN once it has exited: the last value stays
            if sample_every_s > 0 and time.monotonic() >= next_sample:
                for name, p in procs.items():
                    rss[name].append(rss_mb(p.pid))
                if label and any(rss.values()):
                    print(f"    {label} t={time.monotonic() - t0:6.0f} s  RSS MB "
                          + ", ".join(f"{n} {v[-1]:.0f}" for n, v in rss.items())
                          + f"  slip received {len(probe.slip):,}", flush=True)
                next_sample += sample_every_s
            time.sleep(0.05)
        # the tail: wait until /tyres/slip stops growing (max_wait of the nodes is 0.3 s)
        last, quiet_since = -1, time.monotonic()
        while time.monotonic() - quiet_since < 1.5:
            n = len(probe.slip)
            if n != last:
                last, quiet_since = n, time.monotonic()
            time.sleep(0.1)
        wall = time.monotonic() - t0
        probe_cpu = time.process_time() - probe0
        cpu1 = {name: cpu_s(p.pid) for name, p in procs.items()}
        main1 = {name: cpu_main_s(p.pid) for name, p in procs.items()}
        rec1 = cpu_s(recorder.pid) if recorder is not None else 0.0
        time.sleep(1.2)  # one more diagnostics period
    finally:
        if replay is not None:
            stop(replay)
        for p in procs.values():
            stop(p)
        if recorder is not None:
            stop(recorder)
        if record_dir is not None:
            shutil.rmtree(record_dir, ignore_errors=True)
        listener.close()
    replay_wall = wall - 1.5
    cpu = {name: 100.0 * (cpu1[name] - cpu0[name]) / replay_wall for name in procs}
    main = {name: 100.0 * (main1[name] - main0[name]) / replay_wall for name in procs}
    others = {"bag_replay": 100.0 * replay_cpu / replay_wall, "probe": 100.0 * probe_cpu / wall}
    if recorder is not None:
        others["bag_record"] = 100.0 * (rec1 - rec0) / replay_wall
    stamps = np.array(sorted(s for s in probe.slip if s in probe.imu), np.int64)
    lat = np.array([(probe.slip[s] - probe.imu[s]) * 1e-6 for s in stamps.tolist()])
    drift: list[float] = []
    if stamps.size:
        minute = ((stamps - stamps[0]) / (60e9 / 1.0)).astype(int)  # sim-time minutes
        drift = [float(np.median(lat[minute == m])) for m in range(int(minute.max()) + 1) if np.any(minute == m)]
    # the fusion publishes from its first fix on: the bag's first /gps/fix stamp
    bag_stamps = [_stamp_ns(b) for b in raw.payloads]
    fixes = read_raw(bag, ["/gps/fix"]).payloads
    first = min(_stamp_ns(b) for b in fixes) if fixes else min(bag_stamps)
    lost = sum(1 for s in bag_stamps if s >= first and s not in probe.slip)
    od = np.array(sorted(s for s in probe.odom if s in probe.imu), np.int64)
    od_lat = np.array([(probe.odom[s] - probe.imu[s]) * 1e-6 for s in od.tolist()])
    # from the first odometry on: the samples before it wait (max_wait_s) for a fusion that has no fix yet
    steady = lat[stamps >= first] if stamps.size else lat
    return RunResult(rate, imu_in_bag, len(probe.imu), len(probe.slip), lat, cpu, rss, replay_wall,
                     dict(probe.diag), drift, lost, len(probe.odom), od_lat, steady, main, others)


@dataclass
class RestartTimes:
    """One start of load_estimator, s: ``first`` spawn -> first /chassis/corner_loads received here;
    ``built`` spawn -> node built (rclpy, DDS participant, imports, construction; the node's
    SUSPENSION_STARTUP_TRACE line) and ``built_cpu`` its CPU seconds to then; ``import_wall`` and
    ``import_cpu``: importing the node module alone, in its own process just before; ``matched``: per
    link of this process with the node (its /imu/data and /fusion/odometry readers, its corner-loads
    writer), s from the spawn to the match event this process's endpoint reported."""

    first: float
    built: float
    built_cpu: float
    import_wall: float
    import_cpu: float
    matched: dict[str, float] = field(default_factory=dict)  # link -> s from the spawn to its DDS match


def restart_times(repeats: int, early: bool, stop_signal: int = signal.SIGKILL,
                  gap_s: float = 1.0) -> list[RestartTimes]:
    """load_estimator started ``repeats`` times (each stopped with ``stop_signal`` after its first output,
    then started again ``gap_s`` later) while this process feeds /imu/data and /fusion/odometry at 200 Hz, as
    test_robust_faults does."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu
    from suspension_analysis_msgs.msg import CornerLoads

    from suspension_analysis.nodes.common import ns_to_stamp, sensor_qos

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["SUSPENSION_EARLY_INIT"] = "1" if early else "0"
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f"bench_restart_{os.getpid()}", context=context)
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks

    qos = sensor_qos()
    matched: dict[str, float] = {}

    def on_match(link: str) -> Any:
        def record(event: Any) -> None:
            if event.current_count_change > 0:
                matched.setdefault(link, time.monotonic())
        return record

    pub_imu = node.create_publisher(Imu, "/imu/data", qos,
                                    event_callbacks=PublisherEventCallbacks(matched=on_match("imu")))
    pub_odom = node.create_publisher(Odometry, "/fusion/odometry", qos,
                                     event_callbacks=PublisherEventCallbacks(matched=on_match("odom")))
    got: list[float] = []
    node.create_subscription(CornerLoads, "/chassis/corner_loads", lambda m: got.append(time.monotonic()), qos,
                             event_callbacks=SubscriptionEventCallbacks(matched=on_match("loads")))
    state = {"ns": 10**9}

    def tick() -> None:
        for _ in range(2):
            state["ns"] += 5_000_000
            imu, od = Imu(), Odometry()
            imu.header.stamp = od.header.stamp = ns_to_stamp(state["ns"])
            imu.linear_acceleration.z = 9.81
            od.pose.pose.orientation.w = 1.0
            od.twist.twist.linear.x = 20.0
            pub_imu.publish(imu)
            pub_odom.publish(od)

    node.create_timer(0.01, tick)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    out: list[RestartTimes] = []
    module = "suspension_analysis.nodes.load_estimator"
    try:
        for _ in range(repeats):
            tick_ = time.monotonic()
            probe = f"import time; c = time.process_time(); import {module}; print(time.process_time() - c)"
            res = subprocess.run([sys.executable, "-c", probe], env=env, cwd=ROOT, check=True,
                                 capture_output=True, text=True)
            imports = time.monotonic() - tick_
            import_cpu = float(res.stdout.strip().splitlines()[-1])
            got.clear()
            matched.clear()
            started = time.monotonic()
            env["SUSPENSION_STARTUP_TRACE"] = repr(time.time())
            with tempfile.TemporaryFile("w+") as err:
                proc = subprocess.Popen([sys.executable, "-m", module], env=env, cwd=ROOT,
                                        stdout=subprocess.DEVNULL, stderr=err)
                while not got and time.monotonic() - started < 30.0:
                    executor.spin_once(timeout_sec=0.01)
                first = got[0] - started if got else float("nan")
                os.kill(proc.pid, stop_signal)
                proc.wait()
                err.seek(0)
                trace = re.search(r"built ([0-9.]+) s after the spawn, CPU ([0-9.]+) s", err.read())
            built, built_cpu = (float(trace[1]), float(trace[2])) if trace else (float("nan"), float("nan"))
            out.append(RestartTimes(first, built, built_cpu, imports, import_cpu,
                                    {k: v - started for k, v in matched.items()}))
            end = time.monotonic() + gap_s
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    return out


def pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else float("nan")


def report(r: RunResult, head: str) -> None:
    lat = r.latency_ms
    print(f"\n## {head}")
    print(f"  replayed {r.imu_in_bag:,} IMU messages in {r.wall_s:.1f} s wall ({r.rate:g}x real time)")
    odom = f"/fusion/odometry {r.odom_seen:,}, " if r.odom_latency_ms.size else ""
    print(f"  received here: /imu/data {r.imu_seen:,}, {odom}/tyres/slip "
          f"{r.slip_seen:,}  ->  lost after the fusion's first fix {r.lost:,} "
          f"({100.0 * r.lost / max(r.imu_in_bag, 1):.2f} %; target 0: {'PASS' if r.lost == 0 else 'MISS'})")
    ol = r.odom_latency_ms
    if ol.size:
        print(f"  hop latency /imu/data -> /fusion/odometry, ms: p50 {pct(ol, 50):.2f}, p99 {pct(ol, 99):.2f}")
    print(f"  latency /imu/data -> /tyres/slip, ms: p50 {pct(lat, 50):.1f} (target < 2: "
          f"{'PASS' if pct(lat, 50) < 2 else 'MISS'}), p99 {pct(lat, 99):.1f} (target < 5: "
          f"{'PASS' if pct(lat, 99) < 5 else 'MISS'}), max {lat.max() if lat.size else float('nan'):.1f}, "
          f"min {lat.min() if lat.size else float('nan'):.1f}; drift last-fifth minus first-fifth "
          f"{r.drift_ms():+.1f} ms")
    sl = r.steady_latency_ms
    print(f"  the same from the fusion's first fix on (before it, samples wait for the fusion's first fix), ms: "
          f"p50 {pct(sl, 50):.2f}, p99 {pct(sl, 99):.2f}, p99.9 {pct(sl, 99.9):.1f}, max "
          f"{sl.max() if sl.size else float('nan'):.1f} over {sl.size:,} samples")
    print("  CPU, % of one core: " + ", ".join(f"{n} {v:.0f} ({'PASS' if v < 30 else 'MISS'})"
                                             for n, v in r.cpu_pct.items()))
    print("  CPU of the rest of the bench, % of one core (not a target): "
          + ", ".join(f"{n} {v:.0f}" for n, v in r.others_cpu_pct.items())
          + " (the replay with its start-up, to its last message; the probe: this process, /imu/data and /tyres/slip"
          " at the IMU rate; the recorder with --record: every output topic)")
    per = {n: 1e4 * v * r.wall_s / max(r.imu_in_bag, 1) for n, v in r.cpu_pct.items()}
    main = {n: 1e4 * v * r.wall_s / max(r.imu_in_bag, 1) for n, v in r.main_cpu_pct.items()}
    print("  CPU per IMU sample (all of a node's input topics), us, whole process (main thread: Python executor,"
          " callbacks, models; the rest: DDS threads): "
          + ", ".join(f"{n} {v:.0f} ({main.get(n, float('nan')):.0f})" for n, v in per.items()))
    for name, values in r.diag.items():
        keys = [k for k in values if any(w in k for w in ("published", "bad", "dropped", "no_odometry",
                                                          "errors", "rejected", "late", "buffered"))]
        print(f"  diagnostics {name}: {values.get('_message', '')}; " + ", ".join(f"{k}={values[k]}" for k in keys))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of driving replayed at 1x")
    parser.add_argument("--rates", default="2,4", help="replay rates for the fall-behind steps ('' = none)")
    parser.add_argument("--step-duration", type=float, default=20.0, help="sim seconds per fall-behind step")
    parser.add_argument("--period", type=float, default=None,
                        help="min_batch_interval_s of load_estimator and slip_inversion (default: theirs)")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                        help="a node parameter for every run (repeatable), e.g. load_estimator.qos_depth=2000")
    parser.add_argument("--record", action="store_true",
                        help="also record every output topic with bag_record (as trackside --record)")
    parser.add_argument("--single-process", action="store_true",
                        help="the three nodes in one process (trackside --single-process)")
    parser.add_argument("--hop", action="store_true",
                        help="also subscribe /fusion/odometry here (the IMU -> odometry hop latency; one more reader)")
    parser.add_argument("--relays", action="store_true",
                        help="model-free stand-ins (bench/dds_relay.py) for the three nodes: the messaging floor")
    parser.add_argument("--restart", type=int, default=0,
                        help="only measure restart-to-first-output of load_estimator, this many starts per variant")
    parser.add_argument("--restart-gap", type=float, default=1.0,
                        help="s from the stop of one instance to the spawn of the next (restart mode)")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"RMW {os.environ['RMW_IMPLEMENTATION']}, load average {load:.1f} at start")
    from speed_reference import reference

    print(f"{reference()}, at the start")
    if args.restart:
        print("\n## Restart: spawn -> first /chassis/corner_loads (target 1 s), s; in brackets: spawn -> node built"
              " / its CPU s, then the module's import alone wall / CPU s (target < 0.5 s CPU); first minus built is"
              " DDS discovery + matching + the first callback")
        variants = [(True, signal.SIGKILL), (True, signal.SIGTERM), (False, signal.SIGKILL), (True, signal.SIGKILL),
                    (True, signal.SIGTERM)]
        for early, sig in variants:
            times = restart_times(args.restart, early, sig, args.restart_gap)
            print(f"  stopped by {signal.Signals(sig).name}, DDS start {'before' if early else 'after '} the imports: "
                  + ", ".join(f"{r.first:.2f} ({r.built:.2f}/{r.built_cpu:.2f}; {r.import_wall:.2f}/{r.import_cpu:.2f})"
                              for r in times)
                  + f"  [load average {os.getloadavg()[0]:.1f}]", flush=True)
            links = [max(t.matched.values(), default=float("nan")) for t in times]
            print("    every link matched (s after the spawn): " + ", ".join(f"{x:.2f}" for x in links))
            for k, t in enumerate(times):
                if not t.first <= 0.9:  # a slow start: which link matched late
                    print(f"    start {k + 1}: first output {t.first:.2f} s; matched "
                          + ", ".join(f"{n} {v:.2f}" for n, v in sorted(t.matched.items(), key=lambda kv: kv[1])))
        # Every SIGKILL left the killed participant's Fast DDS segment in /dev/shm: removed with Fast DDS's tool.
        cleaned = clean_shm_zombies()
        what = "tool not available" if cleaned is None else f"{cleaned['segments']} segments, {cleaned['ports']} ports"
        print(f"  shared-memory files of dead participants removed (fastdds shm clean): {what}")
        return 0
    params: dict[str, dict[str, Any]] = {"load_estimator": {"imu_rate_hz": 1000.0, "buffer_length": 5000},
                                         "slip_inversion": {"buffer_length": 5000}}
    if args.period is not None:
        params["load_estimator"]["min_batch_interval_s"] = args.period
        params["slip_inversion"]["min_batch_interval_s"] = args.period
    for item in args.set:
        key, _, value = item.partition("=")
        node, _, name = key.partition(".")
        params.setdefault(node, {})[name] = value
    if args.set:
        print("parameters: " + ", ".join(args.set))
    bag = live_bag(args.cache, 5.0 + args.duration)
    if args.relays:
        print("relays: the three nodes replaced by bench/dds_relay.py (same topics, types, sizes and QoS; no model)")
    r = run_graph(bag, 1.0, params, single_process=args.single_process, record=args.record, relays=args.relays,
                  hop=args.hop)
    report(r, f"{args.duration:.0f} s at 1 kHz IMU + 1 kHz potentiometers + 20 Hz GPS, real time")
    print(f"  (load average {os.getloadavg()[0]:.1f} at the end of the run: other processes share the cores)")
    print(f"  {reference()}, after the run")
    rates = [float(x) for x in args.rates.split(",") if x]
    if rates:
        step_bag = live_bag(args.cache, 5.0 + args.step_duration)
        print(f"\n## Fall-behind: {args.step_duration:.0f} s of sim per step, fresh nodes each step")
        print(f"{'rate':>6}{'IMU/s':>8}{'lost':>8}{'p50 ms':>9}{'p99 ms':>9}{'drift ms':>10}  CPU % "
              + " / ".join(("estimators",) if args.single_process else NODES))
        behind = None
        for rate in [1.0, *rates]:
            s = run_graph(step_bag, rate, params, single_process=args.single_process, record=args.record,
                          relays=args.relays, hop=args.hop)
            ok = s.lost == 0 and not s.drift_ms() > 100.0
            print(f"{rate:>6g}{1000 * rate:>8.0f}{s.lost:>8,}{pct(s.latency_ms, 50):>9.1f}"
                  f"{pct(s.latency_ms, 99):>9.1f}{s.drift_ms():>+10.1f}  "
                  + " / ".join(f"{v:.0f}" for v in s.cpu_pct.values())
                  + f"  (replay {s.others_cpu_pct['bag_replay']:.0f}, probe {s.others_cpu_pct['probe']:.0f},"
                  + (f" recorder {s.others_cpu_pct['bag_record']:.0f}," if "bag_record" in s.others_cpu_pct else "")
                  + f" load {os.getloadavg()[0]:.1f})" + ("" if ok else "  <- behind"), flush=True)
            if not ok and behind is None:
                behind = rate
        print(f"  the graph falls behind at {behind:g}x ({1000 * behind:.0f} IMU msg/s)" if behind else
              f"  no fall-behind up to {max(rates):g}x")
        print(f"  {reference()}, at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
