"""Topic names and message types of the data contract (``../shared/docs/interfaces.md``).

A module without imports, so that the launcher and the live view can name the topics without loading
numpy or the bag reader at start-up.
"""

from __future__ import annotations

IMU_TOPIC = "/imu/data"
FIX_TOPIC = "/gps/fix"
VEL_TOPIC = "/gps/vel"
TRAVEL_TOPIC = "/suspension/travel"
STEER_TOPIC = "/vehicle/steering_angle"

IMU_TYPE = "sensor_msgs/msg/Imu"
FIX_TYPE = "sensor_msgs/msg/NavSatFix"
VEL_TYPE = "geometry_msgs/msg/TwistWithCovarianceStamped"
VEL_TWIST_TYPE = "geometry_msgs/msg/TwistStamped"
"""The other type accepted for the GPS velocity (ENU, no covariance: the fusion's default sigma)."""
TRAVEL_TYPE = "sensor_msgs/msg/JointState"
STEER_TYPE = "std_msgs/msg/Float64"
STEER_JOINT_TYPE = "sensor_msgs/msg/JointState"
"""The other type accepted for the steering angle (the vehicle file's ``steering.joint_name``, else
``position[0]``; stamped, unlike Float64 whose messages take the bag's log time)."""

INPUT_TYPES = {IMU_TOPIC: IMU_TYPE, FIX_TOPIC: FIX_TYPE, VEL_TOPIC: VEL_TYPE, TRAVEL_TOPIC: TRAVEL_TYPE,
               STEER_TOPIC: STEER_TYPE}
REQUIRED_TOPICS = (IMU_TOPIC, FIX_TOPIC)

ROLE_TOPICS = {"imu": IMU_TOPIC, "fix": FIX_TOPIC, "vel": VEL_TOPIC, "travel": TRAVEL_TOPIC, "steer": STEER_TOPIC}
"""The input roles (``--topic ROLE=NAME``) and their contract topic names (``steer``: optional steering
angle, rad, positive left; the vehicle file's ``steering`` section says at the wheels or the handwheel)."""
ROLE_TYPES = {"imu": (IMU_TYPE,), "fix": (FIX_TYPE,), "vel": (VEL_TYPE, VEL_TWIST_TYPE), "travel": (TRAVEL_TYPE,),
              "steer": (STEER_TYPE, STEER_JOINT_TYPE)}
"""The message types each role accepts, the contract's first."""
REQUIRED_ROLES = ("imu", "fix")


def parse_topic_map(items: list[str] | tuple[str, ...] | None) -> dict[str, str]:
    """``["imu=/vectornav/imu", ...]`` (the ``--topic ROLE=NAME`` options) to ``{role: topic}``.

    Every role is in the result: the contract's topic where not given. A name without a leading ``/``
    gets one (ROS names are absolute here). Raises ValueError naming the bad item.
    """
    out = dict(ROLE_TOPICS)
    for item in items or ():
        role, sep, name = item.partition("=")
        role, name = role.strip(), name.strip()
        if not sep or not name:
            raise ValueError(f"--topic {item!r}: expected ROLE=NAME, e.g. imu=/vectornav/imu")
        if role not in ROLE_TOPICS:
            raise ValueError(f"--topic {item!r}: unknown role {role!r} (roles: {', '.join(ROLE_TOPICS)})")
        out[role] = name if name.startswith("/") else "/" + name
    names = list(out.values())
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"--topic: {', '.join(twice)} given for more than one role")
    return out

OUTPUT_TYPES = {
    "/fusion/odometry": "nav_msgs/msg/Odometry",
    "/fusion/racing_line": "nav_msgs/msg/Path",
    "/chassis/corner_loads": "suspension_analysis_msgs/msg/CornerLoads",
    "/chassis/state": "suspension_analysis_msgs/msg/ChassisState",
    "/tyres/slip": "suspension_analysis_msgs/msg/TyreSlip",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
OUTPUT_TOPICS = tuple(OUTPUT_TYPES)
"""The output topics, in the contract's order."""
