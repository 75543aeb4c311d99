"""``live_view``: the trackside page on http://127.0.0.1:PORT/, fed by the node graph's output topics.

    live_view [--config config/live_view.yaml] [--port P] [--ros-args ...]

A ROS 2 node subscribes ``/fusion/odometry``, ``/fusion/racing_line``, ``/chassis/corner_loads``,
``/chassis/state``, ``/tyres/slip`` and ``/diagnostics`` into a :class:`~.state.LiveState`; a small
``http.server`` (standard library, one thread per request) serves the page (``/``), the state as JSON
(``/data.json``) and ``/health``. NETWORK RULE: the server binds a loopback address only (anything
else is refused), and the page loads nothing from elsewhere.
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import signal
import sys
import threading
from collections.abc import Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import yaml

from suspension_analysis.config_paths import config_dir
from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.live.page import page_html
from suspension_analysis.live.state import LiveConfig, LiveState

DEFAULT_PORT = 8765
CONFIG_FILE = "live_view.yaml"


class LiveViewError(SuspensionAnalysisError):
    """Bad live-view settings (a non-loopback host, an unreadable config file, a port in use)."""


def check_loopback(host: str) -> str:
    """``host`` if it is a loopback address (``localhost`` is taken as 127.0.0.1), else LiveViewError."""
    h = "127.0.0.1" if host == "localhost" else host
    try:
        if ipaddress.ip_address(h).is_loopback:
            return h
    except ValueError:
        pass
    raise LiveViewError(f"live view host {host!r} is not a loopback address (NETWORK RULE: 127.0.0.1 only)")


class LiveServer(ThreadingHTTPServer):
    """HTTP server of one :class:`LiveState` (``/``, ``/data.json``, ``/health``) on a loopback address."""

    daemon_threads = True

    def __init__(
        self, state: LiveState, host: str = "127.0.0.1", port: int = DEFAULT_PORT, poll_ms: int = 500
    ) -> None:
        self.state = state
        self.page = page_html(poll_ms).encode("utf-8")
        try:
            super().__init__((check_loopback(host), port), _Handler)
        except OSError as exc:
            raise LiveViewError(f"cannot serve on {host}:{port} ({exc.strerror or exc})") from None

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host!s}:{port}/"


class _Handler(BaseHTTPRequestHandler):
    server: LiveServer

    def _send(self, body: bytes, ctype: str, status: int = 200) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        path = self.path.split("?", 1)[0]
        if path in ("/", "/index.html"):
            self._send(self.server.page, "text/html; charset=utf-8")
        elif path == "/data.json":
            body = json.dumps(self.server.state.snapshot(), allow_nan=False).encode("utf-8")
            self._send(body, "application/json")
        elif path == "/health":
            self._send(b"ok\n", "text/plain")
        else:
            self._send(b"not found\n", "text/plain", 404)

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - http.server's signature
        pass  # no access log on the console


def load_config(path: Path | None) -> dict[str, Any]:
    """The ``live_view`` mapping of the config file (bundled ``config/live_view.yaml`` by default)."""
    p = path if path is not None else config_dir() / CONFIG_FILE
    if path is None and not p.is_file():
        return {}
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise LiveViewError(f"{p}: cannot read live view config ({exc})") from None
    section = data.get("live_view", data) if isinstance(data, dict) else None
    if not isinstance(section, dict):
        raise LiveViewError(f"{p}: expected a 'live_view' mapping")
    return section


def live_config(section: dict[str, Any]) -> LiveConfig:
    fields = LiveConfig.__dataclass_fields__
    unknown = sorted(set(section) - set(fields) - {"host", "port", "poll_period_s"})
    if unknown:
        raise LiveViewError(f"live view config: unknown key(s) {', '.join(unknown)}")
    try:
        return LiveConfig(**{k: type(getattr(LiveConfig(), k))(v) for k, v in section.items() if k in fields})
    except (TypeError, ValueError) as exc:
        raise LiveViewError(f"live view config: {exc}") from None


def make_node(state: LiveState, ready_file: str = "") -> Any:
    """The ROS 2 node feeding ``state`` (imports rclpy; its context must be initialised); it writes
    ``ready_file`` once every output topic has a matched publisher."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    from rclpy.node import Node
    from suspension_analysis_msgs.msg import ChassisState, CornerLoads, TyreSlip

    from suspension_analysis.nodes.common import mark_ready_when_matched, sensor_qos, stamp_to_ns

    class LiveViewNode(Node):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__("live_view")
            qos = sensor_qos()
            subs = [
                self.create_subscription(Odometry, "/fusion/odometry", self.on_odom, qos),
                self.create_subscription(PathMsg, "/fusion/racing_line", lambda _m: state.on_racing_line(), 10),
                self.create_subscription(CornerLoads, "/chassis/corner_loads", self.on_loads, qos),
                self.create_subscription(ChassisState, "/chassis/state", self.on_state, qos),
                self.create_subscription(TyreSlip, "/tyres/slip", self.on_slip, qos),
                self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diag, 50),
            ]
            mark_ready_when_matched(self, subs, ready_file)

        def on_odom(self, m: Odometry) -> None:
            p, v = m.pose.pose.position, m.twist.twist.linear  # twist in base_link: its norm is the speed
            q = m.pose.pose.orientation
            # Heading of the velocity in ENU: rotate the body velocity by the attitude (yaw is enough for x, y
            # up to roll/pitch, but the full rotation costs nothing).
            vx, vy = _rotate_xy(q.x, q.y, q.z, q.w, v.x, v.y, v.z)
            state.on_odometry(
                stamp_to_ns(m.header.stamp), p.x, p.y, (v.x**2 + v.y**2 + v.z**2) ** 0.5, vx, vy
            )

        def on_loads(self, m: CornerLoads) -> None:
            state.on_corner_loads(stamp_to_ns(m.header.stamp), list(m.fz_n))

        def on_state(self, m: ChassisState) -> None:
            state.on_chassis_state(
                stamp_to_ns(m.header.stamp),
                m.yaw_moment_nm,
                int(m.balance),
                list(m.ride_height_m),
                m.ax_mps2,
                m.ay_mps2,
            )

        def on_slip(self, m: TyreSlip) -> None:
            state.on_tyre_slip(
                stamp_to_ns(m.header.stamp),
                list(m.slip_angle_rad),
                list(m.slip_ratio),
                list(m.saturated),
                float(m.understeer_rad),
            )

        def on_diag(self, m: DiagnosticArray) -> None:
            state.on_diagnostics(
                [
                    (
                        s.name,
                        int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level),
                        s.message,
                        {kv.key: kv.value for kv in s.values},
                    )
                    for s in m.status
                ]
            )

    return LiveViewNode()


def _rotate_xy(
    qx: float, qy: float, qz: float, qw: float, x: float, y: float, z: float
) -> tuple[float, float]:
    """x, y of the body vector (x, y, z) rotated by the unit quaternion (body -> ENU)."""
    # v' = v + 2 w (q x v) + 2 q x (q x v), q = (qx, qy, qz)
    tx, ty, tz = 2 * (qy * z - qz * y), 2 * (qz * x - qx * z), 2 * (qx * y - qy * x)
    return x + qw * tx + (qy * tz - qz * ty), y + qw * ty + (qz * tx - qx * tz)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="live_view", description="Serve the trackside live view on 127.0.0.1.")
    p.add_argument("--config", type=Path, help="live view YAML (default: config/live_view.yaml)")
    p.add_argument("--port", type=int, help="TCP port (default: from the config, else 8765)")
    p.add_argument("--host", help="loopback address to bind (default 127.0.0.1; nothing else is allowed)")
    p.add_argument("--ready-file", default="", help="file to write once every output topic is matched")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``live_view`` console script; returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    ros_args = args[args.index("--ros-args") :] if "--ros-args" in args else []
    own = args[: len(args) - len(ros_args)]
    ns = build_parser().parse_args(own)
    try:
        section = load_config(ns.config)
        cfg = live_config(section)
        host = ns.host or str(section.get("host", "127.0.0.1"))
        port = ns.port if ns.port is not None else int(section.get("port", DEFAULT_PORT))
        poll_ms = int(1000 * float(section.get("poll_period_s", 0.5)))
        state = LiveState(cfg)
        server = LiveServer(state, host, port, poll_ms)
    except SuspensionAnalysisError as exc:
        print(f"live_view: error: {exc}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.exceptions import InvalidHandle
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    # The HTTP server owns the main thread: rclpy's own handlers would only shut its context down and
    # leave serve_forever running, so SIGINT and SIGTERM end serve_forever here instead (the finally
    # below then stops the executor and rclpy).
    signal.signal(signal.SIGINT, _stop_serving)
    signal.signal(signal.SIGTERM, _stop_serving)
    rclpy.init(args=["live_view", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = make_node(state, ns.ready_file)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    # InvalidHandle: the executor's shutdown destroyed its guard condition while spin_once still held it.
    stops = (ExternalShutdownException, InvalidHandle)
    spinner = threading.Thread(target=_spin, args=(executor, stops), daemon=True)
    spinner.start()
    print(f"live view on {server.url}", flush=True)
    try:
        server.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
        executor.shutdown(timeout_sec=1.0)
        # the spinner must be gone before the node and the interpreter are (else, at exit, a thread
        # still inside rclpy's wait set aborted the process: "terminate called without an active exception")
        spinner.join(timeout=2.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def _stop_serving(signum: int, _frame: object) -> None:
    """Signal handler: end ``serve_forever`` on the main thread (a clean stop, status 0)."""
    raise KeyboardInterrupt


def _spin(executor: Any, stop_exc: tuple[type[BaseException], ...]) -> None:
    stops: tuple[type[BaseException], ...] = (*stop_exc, KeyboardInterrupt)
    try:
        executor.spin()
    except stops:
        pass


if __name__ == "__main__":
    raise SystemExit(main())
