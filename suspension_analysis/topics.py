"""Topic names and message types of the data contract (``../shared/docs/interfaces.md``).

A module without imports, so that the launcher and the live view can name the topics without loading
numpy or the bag reader at start-up.
"""

from __future__ import annotations

IMU_TOPIC = "/imu/data"
FIX_TOPIC = "/gps/fix"
VEL_TOPIC = "/gps/vel"
TRAVEL_TOPIC = "/suspension/travel"

IMU_TYPE = "sensor_msgs/msg/Imu"
FIX_TYPE = "sensor_msgs/msg/NavSatFix"
VEL_TYPE = "geometry_msgs/msg/TwistWithCovarianceStamped"
TRAVEL_TYPE = "sensor_msgs/msg/JointState"

INPUT_TYPES = {IMU_TOPIC: IMU_TYPE, FIX_TOPIC: FIX_TYPE, VEL_TOPIC: VEL_TYPE, TRAVEL_TOPIC: TRAVEL_TYPE}
REQUIRED_TOPICS = (IMU_TOPIC, FIX_TOPIC)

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
