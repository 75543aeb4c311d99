# Slip of each tyre, found by the slip_inversion node by inverting the Magic Formula tyre model
# for the estimated corner forces.
#
# Every array holds four values in the fixed corner order:
#   [0] front_left, [1] front_right, [2] rear_left, [3] rear_right.
# Slip conventions are ISO-W as in MF-Tyre / MFeval: slip angle positive when the wheel points
# left of its velocity; slip ratio positive in traction (-1 = locked wheel).

# stamp: IMU measurement time of the corner loads it was computed from; frame_id: base_link.
std_msgs/Header header

# Slip angle, rad.
float64[4] slip_angle_rad
# Longitudinal slip ratio, dimensionless.
float64[4] slip_ratio

# One standard deviation of slip_angle_rad (rad) and slip_ratio (-), propagated from the
# force uncertainty through the local tyre stiffness.
float64[4] slip_angle_std_rad
float64[4] slip_ratio_std

# True when the requested force is beyond what the tyre can give at that load: the slip is then
# reported at the tyre's peak and the corner is saturated (sliding).
bool[4] saturated

# Grip utilisation: |(Fx, Fy)| divided by the force available at the peak, dimensionless
# (1 = at the limit of the friction ellipse).
float64[4] grip_utilisation

# Understeer angle, rad: positive understeer, negative oversteer, in left and right turns alike; 0 on a
# straight, NaN when unknown (suspension_analysis.chassis.balance). understeer_rad: front minus rear
# axle slip angle (the mean of each axle's two slip angles above). understeer_angle_rad: from the
# logged steering angle, road-wheel angle - wheelbase * yaw rate / speed (NaN without the steer input).
float64 understeer_rad
float64 understeer_angle_rad
