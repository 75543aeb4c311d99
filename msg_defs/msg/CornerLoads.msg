# Tyre forces at the four corners, estimated by the load_estimator node.
#
# Every array holds four values in the fixed corner order:
#   [0] front_left, [1] front_right, [2] rear_left, [3] rear_right.
# Forces are in the ISO-W tyre axes of each wheel (as MF-Tyre / MFeval): z up, x forward along
# the wheel plane, y to the left. A value that could not be estimated is NaN, never a guess.

# stamp: IMU measurement time the estimate belongs to; frame_id: base_link.
std_msgs/Header header

# Vertical load on each tyre, N. Positive means the tyre is pressed onto the road (Fz > 0).
# Best estimate: the uncertainty-weighted fusion of fz_model_n and fz_potentiometer_n.
float64[4] fz_n
# Longitudinal tyre force, N. Positive drives the car forward (traction), negative brakes it.
float64[4] fx_n
# Lateral tyre force, N. Positive pushes the car to its left.
float64[4] fy_n

# One standard deviation (1-sigma) of fz_n, fx_n and fy_n, N.
float64[4] fz_std_n
float64[4] fx_std_n
float64[4] fy_std_n

# Vertical load from the rigid-body model alone (static + load transfer + aero + heave), N.
float64[4] fz_model_n
# Vertical load from the suspension potentiometers alone (wheel rate x wheel travel + unsprung
# inertia), N. NaN when no /suspension/travel is received.
float64[4] fz_potentiometer_n

# The motion these forces belong to, so that the slip inversion needs no other stream: the
# /fusion/odometry matched to this stamp (within the load estimator's sync_tolerance_s; NaN when none
# was) and the roll of /chassis/state of this stamp.
# Body velocity in base_link (x forward, y left, z up), m/s: the odometry's twist.linear.
float64[3] velocity_mps
# Body angular velocity in base_link, rad/s: the odometry's twist.angular.
float64[3] angular_velocity_radps
# Chassis roll relative to the road plane, rad, positive right side down (= /chassis/state roll_rad).
float64 roll_road_rad
