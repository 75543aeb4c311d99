"""A model-free stand-in for one of the three estimator nodes: the messaging floor of the live graph.

``python bench/dds_relay.py NODE`` (NODE: imu_gps_fusion, load_estimator or slip_inversion) subscribes
exactly the topics that node subscribes (raw CDR, as the node does), and for every message that would
make the node publish, publishes that node's 1 kHz outputs: preallocated serialised messages of the
real types (:class:`suspension_analysis.nodes.cdr.Template`) with the input's stamp copied in. No
model, no matching, no buffering: what is left is rclpy, the events executor and Fast DDS, with the
same participants (a data port of its own, the loopback profile), QoS, topics and message sizes as
the product's nodes. ``bench_live.py --relays`` runs the graph with these instead of the estimators,
so the CPU they use is the part of each node's figure that no change to the estimators can remove.

Where it triggers: the fusion on each ``/imu/data`` (the node publishes one odometry per IMU sample),
the load estimator on each ``/fusion/odometry`` (normally the message that completes an IMU sample's
set), the slip inversion on each ``/chassis/corner_loads``. Each also publishes ``/diagnostics`` once
a second, and the fusion its racing line once a second, as the nodes do.
"""

from __future__ import annotations

import sys
from typing import Any

# Run from a checkout: the package next to this folder.
sys.path.insert(0, __file__.rsplit("/bench/", 1)[0])

from suspension_analysis.nodes.common import own_data_port  # noqa: E402

TRIGGERS = {
    "imu_gps_fusion": "/imu/data",
    "load_estimator": "/fusion/odometry",
    "slip_inversion": "/chassis/corner_loads",
}


def main(argv: list[str]) -> int:
    if len(argv) < 2 or argv[1] not in TRIGGERS:
        print(f"usage: dds_relay.py {{{','.join(TRIGGERS)}}}", file=sys.stderr)
        return 2
    name = argv[1]
    own_data_port()
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, TwistStamped, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry, Path
    from sensor_msgs.msg import Imu, JointState, NavSatFix
    from suspension_analysis_msgs.msg import ChassisState, CornerLoads, TyreSlip

    from suspension_analysis.nodes import cdr
    from suspension_analysis.nodes.common import sensor_qos, spin

    rclpy.init(args=argv)
    node = rclpy.create_node(f"{name}_relay")
    qos = sensor_qos(1000)
    subs: dict[str, Any] = {
        "imu_gps_fusion": {"/imu/data": Imu, "/gps/fix": NavSatFix, "/gps/vel": TwistWithCovarianceStamped},
        "load_estimator": {"/imu/data": Imu, "/suspension/travel": JointState, "/fusion/odometry": Odometry},
        "slip_inversion": {"/chassis/corner_loads": CornerLoads},
    }[name]
    outputs: dict[str, Any] = {
        "imu_gps_fusion": {"/fusion/odometry": Odometry()},
        "load_estimator": {"/chassis/corner_loads": CornerLoads(), "/chassis/state": ChassisState()},
        "slip_inversion": {"/tyres/slip": TyreSlip()},
    }[name]
    for sample in outputs.values():
        sample.header.frame_id = "base_link"
    if name == "imu_gps_fusion":
        outputs["/fusion/odometry"].header.frame_id = "map"
        outputs["/fusion/odometry"].child_frame_id = "base_link"
    templates = [(node.create_publisher(type(s), topic, qos), cdr.Template(s)) for topic, s in outputs.items()]
    counts = {"published": 0}

    def relay(raw: bytes) -> None:
        for pub, template in templates:
            template.stamp_from(raw)
            pub.publish(template.bytes())
        counts["published"] += 1

    def ignore(raw: bytes) -> None:
        pass

    for topic, msg_type in subs.items():
        node.create_subscription(msg_type, topic, relay if topic == TRIGGERS[name] else ignore, qos, raw=True)
    if name == "imu_gps_fusion":  # the racing line: a short path once a second, as the node's timer does
        line_pub = node.create_publisher(Path, "/fusion/racing_line", 10)
        path = Path()
        path.header.frame_id = "map"
        path.poses = [PoseStamped() for _ in range(100)]
        node.create_timer(1.0, lambda: line_pub.publish(path))
        del TwistStamped  # the fusion node also accepts TwistStamped velocities; not subscribed here
    diag_pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def diagnostics() -> None:
        status = DiagnosticStatus(name=f"{name}_relay", message="relay",
                                  values=[KeyValue(key="published", value=str(counts["published"]))])
        diag_pub.publish(DiagnosticArray(status=[status]))

    node.create_timer(1.0, diagnostics)
    try:
        spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
