"""suspension_analysis: trackside suspension set-up analysis from IMU, GPS and potentiometers.

Subpackages ``tyre``, ``fusion``, ``chassis`` and ``sim`` are pure numpy/scipy and never import
rclpy; ``nodes`` holds the ROS 2 nodes; ``io`` reads and writes bags without a ROS runtime.
"""

__version__ = "0.1.0"

CORNERS: tuple[str, str, str, str] = ("front_left", "front_right", "rear_left", "rear_right")
"""Fixed corner order used everywhere (arrays, messages, CSV columns)."""

CORNER_SUFFIXES: tuple[str, str, str, str] = ("fl", "fr", "rl", "rr")
"""Short corner names used in CSV column names, same order as :data:`CORNERS`."""
