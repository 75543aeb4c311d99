"""Small pieces every node shares: QoS, stamps, message classes, parameters, the ``main()`` wrapper.

Optional parameters, one rule for every node: a parameter whose default comes from somewhere else (the
vehicle file, the first GPS fix, the standstill calibration, ...) is declared without a value
(:func:`optional_parameter`). Left unset (not in the parameter file, its line commented out in
``config/<node>.yaml``, not given with ``-p``) or set to the empty string, it takes that default; a value
given is used as given and checked. ``vehicle_file`` unset is the bundled vehicle, and every value the
vehicle file provides is resolved in one place, :func:`suspension_analysis.chassis.vehicle.resolve_vehicle`
(:func:`declare_vehicle`).
"""

from __future__ import annotations

import gc
import importlib
import os
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from suspension_analysis.errors import SuspensionAnalysisError

if TYPE_CHECKING:  # the vehicle module (numpy, yaml) is imported when a node declares its parameters,
    # not before early_init() has started DDS discovery
    from suspension_analysis.chassis.vehicle import VehicleSetup


def sensor_qos(depth: int = 1000, reliable: bool = True) -> QoSProfile:
    """QoS of the data topics.

    Reliable with a deep queue by default, so that a replay or a recorder loses nothing over
    loopback; a best-effort subscription (``reliable=False``) also matches drivers that publish
    with the ROS ``SensorDataQoS`` profile.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
    )


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` to integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds to ``builtin_interfaces/Time``."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name`` (imported from the ROS Python package)."""
    try:
        package, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise SuspensionAnalysisError(f"message type {msgtype!r} is not available in this ROS environment") from None


def optional_parameter(node: Node, name: str, description: str = "") -> Any:
    """Declare the optional parameter ``name`` (no value, any type) and return its value, or ``None`` when
    it is left unset or empty (see the module docstring: the one rule for every node)."""
    from suspension_analysis.chassis.vehicle import is_unset

    value = node.declare_parameter(
        name, None, ParameterDescriptor(description=description, dynamic_typing=True)
    ).value
    return None if is_unset(value) else value


VEHICLE_OVERRIDES = ("gps_lever_arm_m", "gps_latency_s", "tir_front", "tir_rear")
"""Parameters that override a vehicle-file value (the keywords of ``resolve_vehicle``)."""


def declare_vehicle(node: Node, overrides: Sequence[str] = ()) -> VehicleSetup:
    """Declare ``vehicle_file`` and the ``overrides`` (some of :data:`VEHICLE_OVERRIDES`), all optional,
    and resolve the vehicle: unset ``vehicle_file`` is the bundled one, each unset override the vehicle
    file's value.

    Raises:
        SuspensionAnalysisError: the vehicle file or an override is bad (the node then exits with one line).
    """
    from suspension_analysis.chassis.vehicle import resolve_vehicle

    unknown = sorted(set(overrides) - set(VEHICLE_OVERRIDES))
    if unknown:
        raise ValueError(f"not vehicle overrides: {unknown}")
    path = optional_parameter(node, "vehicle_file", "vehicle YAML; unset: the bundled config/vehicle_lmp1.yaml")
    values = {k: optional_parameter(node, k, "unset: the vehicle file's value") for k in overrides}
    try:
        return resolve_vehicle(path, **values)
    except SuspensionAnalysisError as exc:
        raise SuspensionAnalysisError(f"{node.get_name()}: {exc}") from exc


_early_node: Node | None = None


def mark_ready_when_matched(node: Node, subscriptions: Sequence[Any], path: str, period_s: float = 0.02) -> None:
    """Write the file ``path`` once every one of ``subscriptions`` has matched at least one publisher.

    A launcher (``trackside``) starts the replay only then: a reader in the ROS graph is seen by
    another participant before that participant's writer has matched it, so counting readers from
    the replay alone lost the first seconds of a recording on a busy machine. Only the subscriber
    itself knows its matches (``get_publisher_count``), hence the marker file written by it. The file
    is written atomically (temporary name, then rename); nothing happens when ``path`` is empty.
    """
    if not path:
        return
    target = os.fspath(path)

    def check() -> None:
        if all(sub.get_publisher_count() > 0 for sub in subscriptions):
            timer.cancel()
            tmp = f"{target}.tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(f"{node.get_name()} matched {len(subscriptions)} subscription(s)\n")
            os.replace(tmp, target)

    timer = node.create_timer(period_s, check)


def publish_status(node: Node, publisher: Any, status: Any, values: Mapping[str, object]) -> None:
    """Publish ``status`` (a ``DiagnosticStatus`` with level and message set) with ``values`` as its
    key/value pairs (``str()`` of each) in a ``DiagnosticArray`` stamped with the node's clock."""
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray(status=[status])
    arr.header.stamp = node.get_clock().now().to_msg()
    publisher.publish(arr)


OWN_PORT_ENV = "SUSPENSION_DDS_OWN_PORT"
"""``0`` turns :func:`own_data_port` off (the participant then takes Fast DDS's port of its participant id)."""
_profile_copy: str | None = None


def own_data_port() -> int | None:
    """Give this process's DDS participant a user-data port of its own, before rclpy starts it; returns
    the port (None: left to Fast DDS).

    Fast DDS derives a participant's unicast ports from its participant id, the lowest one free on the
    host, so a node restarted after a crash (SIGKILL: no goodbye) takes the dead participant's ports.
    The peers then delivered nothing to the new readers for 1.5-2.5 s after they matched: load_estimator
    respawned 0.3 s after a SIGKILL gave its first output 2.1-3.0 s after the spawn in 8 of 10 restarts,
    0.6-1.0 s in 12 of 12 with a port of its own (bench_live --restart, ~0.05 s after the node was
    built; a bare rclpy subscriber the same). So the user-data locator is set explicitly: 127.0.0.1 and a port
    the kernel has free (a UDP socket bound to port 0, closed again), in a copy of the Fast DDS profile
    this process loads instead of the file itself (``FASTDDS_DEFAULT_PROFILES_FILE``; the copy is
    removed once the participant exists, :func:`_forget_profile_copy`). Discovery keeps its well-known
    ports; peers learn the data locator from it. Nothing happens without a profile with an ``<rtps>``
    section, or with ``SUSPENSION_DDS_OWN_PORT=0``.
    """
    global _profile_copy
    source = os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE") or os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")
    if os.environ.get(OWN_PORT_ENV, "1") == "0" or not source or _profile_copy is not None:
        return None
    try:
        with open(source, encoding="utf-8") as f:
            text = f.read()
    except OSError:
        return None
    if "<rtps>" not in text or "defaultUnicastLocatorList" in text:
        return None
    import socket
    import tempfile

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:  # NETWORK RULE: 127.0.0.1 only
        sock.bind(("127.0.0.1", 0))
        port = int(sock.getsockname()[1])
    locator = (
        "<rtps>\n      <defaultUnicastLocatorList><locator><udpv4><address>127.0.0.1</address>"
        f"<port>{port}</port></udpv4></locator></defaultUnicastLocatorList>"
    )
    fd, path = tempfile.mkstemp(prefix="suspension_fastdds_", suffix=".xml")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text.replace("<rtps>", locator, 1))
    os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = path
    _profile_copy = path
    return port


def _forget_profile_copy() -> None:
    """Remove :func:`own_data_port`'s profile copy (Fast DDS has read it when the first node exists)."""
    global _profile_copy
    if _profile_copy is not None:
        try:
            os.unlink(_profile_copy)
        except OSError:
            pass
        _profile_copy = None


def early_init(name: str, args: Sequence[str] | None = None) -> None:
    """Start rclpy and the DDS participant before a node's heavy imports (numpy, scipy, the models).

    Called at the top of a node module run as ``__main__``: participant discovery then runs on the DDS
    threads while Python imports (a restarted node's first output waited for both, one after the other).
    rmw creates the participant with the first node of a context, so a placeholder node ``<name>_starting``
    exists until :func:`run_node` has built the real one. ``SUSPENSION_EARLY_INIT=0`` turns it off.
    """
    global _early_node
    if os.environ.get("SUSPENSION_EARLY_INIT", "1") == "0" or rclpy.ok():
        return
    own_data_port()
    rclpy.init(args=list(args) if args is not None else sys.argv)
    # No parameter services and no rosout: the placeholder needs no endpoints (each is one more
    # endpoint-discovery message for every peer, and its removal one more).
    _early_node = rclpy.create_node(f"{name}_starting", start_parameter_services=False, enable_rosout=False)
    _forget_profile_copy()


def make_executor(context: Any = None) -> Executor:
    """The executor the nodes spin: rclpy's C++ ``EventsExecutor`` where it exists, else the Python
    ``SingleThreadedExecutor``.

    Measured on the 1 kHz raw-CDR IMU subscription (2-core EPYC, CPU per message including Fast DDS's
    own receive threads, ~30 us of it): SingleThreadedExecutor 130-195 us, EventsExecutor 50-65 us.
    ``SUSPENSION_EXECUTOR=single`` forces the Python one (to compare, or if the experimental one
    misbehaves).
    """
    if os.environ.get("SUSPENSION_EXECUTOR", "events") != "single":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # older rclpy
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin(node: Node, executor: Executor | None = None, wake_s: float = 0.25) -> None:
    """Spin ``node`` until its context shuts down (:func:`spin_nodes` with one node)."""
    spin_nodes([node], executor, wake_s)


def spin_nodes(nodes: Sequence[Node], executor: Executor | None = None, wake_s: float = 0.25) -> None:
    """Spin ``nodes`` (one context) on one executor until that context shuts down (Ctrl-C, SIGTERM, or a
    node's own ``try_shutdown``).

    ``EventsExecutor.spin()`` blocks inside C++ and neither runs the callbacks reliably in this rclpy
    (7.1.6) nor returns on SIGINT; ``spin_once`` with a timeout does both: each call handles the
    ready events, and control comes back to Python at least every ``wake_s`` so a signal (rclpy's
    handlers shut the context down) ends the loop.
    """
    context = nodes[0].context
    ex = executor if executor is not None else make_executor(context)
    for node in nodes:
        ex.add_node(node)
    try:
        while context.ok():
            try:
                ex.spin_once(timeout_sec=wake_s)
            except Exception:
                if context.ok():
                    raise
                # A callback (e.g. a timer's publish) that ran while a signal shut the context down:
                # there is nothing left to publish to, so this is the normal end, not an error.
                break
    finally:
        for node in nodes:
            try:
                ex.remove_node(node)
            except Exception:  # noqa: BLE001 - the context may be gone already; nothing left to do
                pass
        ex.shutdown()


def prefetch_modules(names: Sequence[str]) -> threading.Thread | None:
    """Import ``names`` on a daemon thread; returns it (``None`` when there is nothing to import).

    For modules a node needs only at its first data (e.g. scipy.spatial.transform for the fusion's
    first attitude, ~0.3 s of CPU): started once the node is built, the import runs while DDS
    discovery matches the node's endpoints, when the main thread is idle anyway. A callback that needs
    the module first waits on Python's import lock for the rest of it, never longer than importing it
    inline (what matters: a restarted node's first output).
    """
    todo = [n for n in names if n not in sys.modules]
    if not todo:
        return None

    def work() -> None:
        for name in todo:
            try:
                importlib.import_module(name)
            except ImportError:  # the callback that needs it will raise in context
                pass

    thread = threading.Thread(target=work, name="prefetch_modules", daemon=True)
    thread.start()
    return thread


def _trace_startup(node: Node) -> None:
    """``SUSPENSION_STARTUP_TRACE=<time.time() of the spawn>`` (bench_live --restart): one stderr line when
    the node is built, wall seconds since the spawn and CPU seconds of the process so far."""
    t0 = os.environ.get("SUSPENSION_STARTUP_TRACE")
    if not t0:
        return
    try:
        wall = time.time() - float(t0)
    except ValueError:
        wall = float("nan")
    print(f"startup {node.get_name()}: built {wall:.3f} s after the spawn, CPU {time.process_time():.3f} s",
          file=sys.stderr, flush=True)


def settle_heap() -> None:
    """Collect once, then move every object alive (modules, rclpy, numpy, the node) out of the cyclic
    garbage collector's sight (``gc.freeze``).

    A full collection scans every tracked object: ~38,000 after a node's start-up (11 ms); measured in the
    graph at 1 kHz (gc callbacks, 35 s), each node had a full collection of 25-40 ms in the middle of the
    stream without this and none with it (the live latency's worst cases). Frozen objects are never scanned again;
    what the node allocates afterwards is collected as usual. The frozen ones are not garbage: that is
    collected first.
    """
    gc.collect()
    gc.freeze()


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None, prefetch: Sequence[str] = ()) -> int:
    """Init rclpy, spin the node made by ``factory`` until shutdown, and return an exit code
    (:func:`run_nodes` with one node)."""
    return run_nodes([factory], args, prefetch)


def run_nodes(
    factories: Sequence[Callable[[], Node]], args: Sequence[str] | None = None, prefetch: Sequence[str] = ()
) -> int:
    """Init rclpy, build one node per factory (in order), spin them all on one executor until shutdown,
    and return an exit code.

    Bad configuration (a :class:`SuspensionAnalysisError` while building a node) ends with one line on
    stderr and status 2, never a traceback. Ctrl-C (SIGINT) and SIGTERM end cleanly with status 0; else
    the first non-zero ``exit_code`` of a node. The executor is :func:`make_executor`'s. The nodes share
    the process's DDS participant (rmw creates one per context): between them Fast DDS delivers within
    the process, without a transport. ``prefetch``: modules imported on a thread once the nodes are
    built (:func:`prefetch_modules`).
    """
    global _early_node
    if _early_node is None or not rclpy.ok():
        own_data_port()
        rclpy.init(args=list(args) if args is not None else None)
    nodes: list[Node] = []
    try:
        for factory in factories:
            nodes.append(factory())  # noqa: PERF401 - built one by one: a failing one leaves the others to destroy
            _forget_profile_copy()
        if _early_node is not None:
            _early_node.destroy_node()  # the participant stays: the real nodes hold it now
            _early_node = None
        for node in nodes:
            _trace_startup(node)
        prefetch_modules(prefetch)
        settle_heap()
        spin_nodes(nodes)
    except SuspensionAnalysisError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        _forget_profile_copy()
        for node in reversed(nodes):
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return next((code for code in (getattr(n, "exit_code", 0) for n in nodes) if code), 0)
